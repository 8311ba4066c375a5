//! The collector chain under Newmark's average acceleration: tridiagonal, pre-factorised.

use super::CoupledError;
use crate::model::chain::{ChainSpec, MAX_MASSES as MAX_CHAIN};
use crate::real::Reals;

/// Where the bogie's lateral acceleration ζ loads the chain.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum BaseExcitation {
    /// −m_1 ζ on the head only (paper mode, Eq. 1).
    #[default]
    Head,
    /// −m_i ζ on every mass (`full_base_excitation`).
    AllMasses,
    /// −l_i ζ on mass i (kg, head first; entries beyond the chain unused): `full_base_excitation`
    /// with the 2-DOF collector's masses, [M_H, M_exc] (`pantograph.frame_excitation_mass`).
    Loads([f64; MAX_CHAIN]),
}

/// Newmark coefficients of a chain: the effective stiffness K̂ = K + 2C/Δt + 4M/Δt² as LDLᵀ
/// (`lower`, `inv_d`), and `gc = K̂⁻¹ e_1`.
///
/// A `#[repr(C)]` struct of reals ([`Reals`]): the GPU uploads it as is inside
/// [`super::CoupledConstants`] (`shaders/coupled.wgsl`, checked by `tests/it/shaders.rs`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct NewmarkChainConstants<T> {
    /// m_i, kg (0 beyond the chain).
    pub m: [T; MAX_CHAIN],
    /// k_i, N/m: k_i joins mass i to mass i + 1, the last one to the vehicle.
    pub k: [T; MAX_CHAIN],
    /// c_i, N·s/m.
    pub c: [T; MAX_CHAIN],
    /// The base-excitation load per unit ζ, kg.
    pub base: [T; MAX_CHAIN],
    /// The LDLᵀ factors of K̂: sub-diagonal multipliers and inverse pivots.
    pub lower: [T; MAX_CHAIN],
    pub inv_d: [T; MAX_CHAIN],
    /// K̂⁻¹ e_1, m/N.
    pub gc: [T; MAX_CHAIN],
    /// Static head-to-mass compliances Σ_{l ≥ i} 1/k_l, m/N.
    pub statics: [T; MAX_CHAIN],
    /// F_s, N.
    pub f_s: T,
    /// 4/Δt², 1/s²; 4/Δt, 1/s; Δt/2, s.
    pub a0: T,
    pub a1: T,
    pub half_dt: T,
}

// SAFETY: `#[repr(C)]`, and every field is a `T` or an array of `T`.
unsafe impl<T: Copy> Reals<T> for NewmarkChainConstants<T> {}

/// A chain under Newmark's average acceleration: its length and constants.
#[derive(Debug, Clone)]
pub(super) struct ChainNewmark {
    n: usize,
    pub k: NewmarkChainConstants<f64>,
}

impl ChainNewmark {
    pub fn new(spec: &ChainSpec, base: BaseExcitation, dt: f64) -> Result<Self, CoupledError> {
        spec.validate()?;
        let n = spec.masses.len();
        let (a0, a1, two_dt) = (4.0 / (dt * dt), 4.0 / dt, 2.0 / dt);
        let mut ch = ChainNewmark {
            n,
            k: NewmarkChainConstants {
                f_s: spec.static_force,
                a0,
                a1,
                half_dt: dt / 2.0,
                ..NewmarkChainConstants::default()
            },
        };
        ch.k.m[..n].copy_from_slice(&spec.masses);
        ch.k.k[..n].copy_from_slice(&spec.stiffnesses);
        ch.k.c[..n].copy_from_slice(&spec.dampings);
        match base {
            BaseExcitation::Head => ch.k.base[0] = spec.masses[0],
            BaseExcitation::AllMasses => ch.k.base[..n].copy_from_slice(&spec.masses),
            BaseExcitation::Loads(loads) => ch.k.base[..n].copy_from_slice(&loads[..n]),
        }
        let stiffness = &spec.stiffnesses;
        // Effective tridiagonal: diagonal dd, off-diagonal −eff(i) between i and i + 1 (eff(n−1)
        // goes to the vehicle).
        let eff = |i: usize| stiffness[i] + two_dt * spec.dampings[i];
        let mut dd = [0.0; MAX_CHAIN];
        for (i, d) in dd.iter_mut().enumerate().take(n) {
            *d = eff(i) + a0 * spec.masses[i] + if i > 0 { eff(i - 1) } else { 0.0 };
        }
        let mut d = dd[0];
        for i in 0..n - 1 {
            ch.k.inv_d[i] = 1.0 / d;
            ch.k.lower[i] = -eff(i) / d;
            d = dd[i + 1] + ch.k.lower[i] * eff(i);
        }
        ch.k.inv_d[n - 1] = 1.0 / d;
        let (mut e1, mut gc) = ([0.0; MAX_CHAIN], [0.0; MAX_CHAIN]);
        e1[0] = 1.0;
        ch.solve(&mut e1, &mut gc);
        ch.k.gc = gc;
        let mut acc = 0.0;
        for i in (0..n).rev() {
            acc += 1.0 / stiffness[i];
            ch.k.statics[i] = acc;
        }
        Ok(ch)
    }

    /// Number of masses.
    pub fn len(&self) -> usize {
        self.n
    }

    /// F_s, N.
    pub fn static_force(&self) -> f64 {
        self.k.f_s
    }

    /// Σ 1/k_i, m/N: the head's static deflection per unit head force.
    pub fn static_head_compliance(&self) -> f64 {
        self.k.statics[0]
    }

    /// Solves K̂ y = r (r is consumed as the work array).
    #[inline]
    fn solve(&self, r: &mut [f64; MAX_CHAIN], y: &mut [f64; MAX_CHAIN]) {
        let n = self.n;
        for i in 1..n {
            r[i] -= self.k.lower[i - 1] * r[i - 1];
        }
        y[n - 1] = r[n - 1] * self.k.inv_d[n - 1];
        for i in (0..n - 1).rev() {
            y[i] = r[i] * self.k.inv_d[i] - self.k.lower[i] * y[i + 1];
        }
    }

    /// The free increment Δ (no contact force) from t_n to t_{n+1} under base acceleration
    /// `zeta`, solved in increment form, K̂ Δ = F_s e_1 − b ζ − K u + C u̇ + M (a1 u̇ + ü) (the
    /// total form K̂ y = r subtracts K̂ u from both sides; solving for the small increment keeps
    /// the chain's stiffness against 4M/Δt² in f32 too); returns the head's compliance to the
    /// contact force, `(K̂⁻¹)_11` [m/N].
    #[inline]
    pub fn predict(
        &self,
        u: &[f64],
        v: &[f64],
        a: &[f64],
        zeta: f64,
        delta: &mut [f64; MAX_CHAIN],
    ) -> f64 {
        let n = self.n;
        let mut r = [0.0; MAX_CHAIN];
        // Spring and damper i pull mass i towards mass i + 1 (the base beyond the chain) with
        // f_i = k_i (u_{i+1} − u_i) − c_i (v_{i+1} − v_i): the C u̇ of the increment form enters
        // with the opposite sign to the K u.
        let mut below = 0.0; // f_{i−1}
        for i in 0..n {
            let (u_next, v_next) = if i + 1 < n {
                (u[i + 1], v[i + 1])
            } else {
                (0.0, 0.0)
            };
            let f = self.k.k[i] * (u_next - u[i]) - self.k.c[i] * (v_next - v[i]);
            r[i] = self.k.m[i] * (self.k.a1 * v[i] + a[i]) - self.k.base[i] * zeta + f - below;
            below = f;
        }
        r[0] += self.k.f_s;
        self.solve(&mut r, delta);
        self.k.gc[0]
    }

    /// Advances (u, v, a) to t_{n+1} from the free increment `delta` and the contact force
    /// `force`.
    #[inline]
    pub fn correct(
        &self,
        u: &mut [f64],
        v: &mut [f64],
        a: &mut [f64],
        delta: &[f64; MAX_CHAIN],
        force: f64,
    ) {
        for i in 0..self.n {
            let du = delta[i] - force * self.k.gc[i];
            let a_new = self.k.a0 * du - self.k.a1 * v[i] - a[i];
            v[i] += self.k.half_dt * (a[i] + a_new);
            u[i] += du;
            a[i] = a_new;
        }
    }

    /// The static state under contact force `force` (u_i = (F_s − F) Σ_{l≥i} 1/k_l) and the
    /// accelerations of the base excitation `zeta` alone.
    pub fn static_state(&self, force: f64, zeta: f64) -> (Vec<f64>, Vec<f64>) {
        let n = self.n;
        let u = (0..n)
            .map(|i| (self.k.f_s - force) * self.k.statics[i])
            .collect();
        let a = (0..n)
            .map(|i| -self.k.base[i] * zeta / self.k.m[i])
            .collect();
        (u, a)
    }
}
