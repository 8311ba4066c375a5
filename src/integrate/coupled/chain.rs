//! The collector chain under Newmark's average acceleration: tridiagonal, pre-factorised.

use super::CoupledError;
use crate::model::chain::{ChainSpec, MAX_MASSES as MAX_CHAIN};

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
#[derive(Debug, Clone)]
pub(super) struct ChainNewmark {
    n: usize,
    m: [f64; MAX_CHAIN],
    c: [f64; MAX_CHAIN],
    /// The base-excitation load per unit ζ, kg.
    base: [f64; MAX_CHAIN],
    lower: [f64; MAX_CHAIN],
    inv_d: [f64; MAX_CHAIN],
    gc: [f64; MAX_CHAIN],
    /// Static head-to-mass compliances Σ_{l ≥ i} 1/k_l, m/N.
    statics: [f64; MAX_CHAIN],
    f_s: f64,
    a0: f64,
    a1: f64,
    two_dt: f64,
    half_dt: f64,
}

impl ChainNewmark {
    pub fn new(spec: &ChainSpec, base: BaseExcitation, dt: f64) -> Result<Self, CoupledError> {
        spec.validate()?;
        let n = spec.masses.len();
        let (a0, a1, two_dt) = (4.0 / (dt * dt), 4.0 / dt, 2.0 / dt);
        let mut ch = ChainNewmark {
            n,
            m: [0.0; MAX_CHAIN],
            c: [0.0; MAX_CHAIN],
            base: [0.0; MAX_CHAIN],
            lower: [0.0; MAX_CHAIN],
            inv_d: [0.0; MAX_CHAIN],
            gc: [0.0; MAX_CHAIN],
            statics: [0.0; MAX_CHAIN],
            f_s: spec.static_force,
            a0,
            a1,
            two_dt,
            half_dt: dt / 2.0,
        };
        ch.m[..n].copy_from_slice(&spec.masses);
        ch.c[..n].copy_from_slice(&spec.dampings);
        match base {
            BaseExcitation::Head => ch.base[0] = spec.masses[0],
            BaseExcitation::AllMasses => ch.base[..n].copy_from_slice(&spec.masses),
            BaseExcitation::Loads(loads) => ch.base[..n].copy_from_slice(&loads[..n]),
        }
        let k = &spec.stiffnesses;
        // Effective tridiagonal: diagonal dd, off-diagonal −eff(i) between i and i + 1 (eff(n−1)
        // goes to the vehicle).
        let eff = |i: usize| k[i] + two_dt * spec.dampings[i];
        let mut dd = [0.0; MAX_CHAIN];
        for (i, d) in dd.iter_mut().enumerate().take(n) {
            *d = eff(i) + a0 * spec.masses[i] + if i > 0 { eff(i - 1) } else { 0.0 };
        }
        let mut d = dd[0];
        for i in 0..n - 1 {
            ch.inv_d[i] = 1.0 / d;
            ch.lower[i] = -eff(i) / d;
            d = dd[i + 1] + ch.lower[i] * eff(i);
        }
        ch.inv_d[n - 1] = 1.0 / d;
        let (mut e1, mut gc) = ([0.0; MAX_CHAIN], [0.0; MAX_CHAIN]);
        e1[0] = 1.0;
        ch.solve(&mut e1, &mut gc);
        ch.gc = gc;
        let mut acc = 0.0;
        for i in (0..n).rev() {
            acc += 1.0 / k[i];
            ch.statics[i] = acc;
        }
        Ok(ch)
    }

    /// Number of masses.
    pub fn len(&self) -> usize {
        self.n
    }

    /// F_s, N.
    pub fn static_force(&self) -> f64 {
        self.f_s
    }

    /// Σ 1/k_i, m/N: the head's static deflection per unit head force.
    pub fn static_head_compliance(&self) -> f64 {
        self.statics[0]
    }

    /// Solves K̂ y = r (r is consumed as the work array).
    #[inline]
    fn solve(&self, r: &mut [f64; MAX_CHAIN], y: &mut [f64; MAX_CHAIN]) {
        let n = self.n;
        for i in 1..n {
            r[i] -= self.lower[i - 1] * r[i - 1];
        }
        y[n - 1] = r[n - 1] * self.inv_d[n - 1];
        for i in (0..n - 1).rev() {
            y[i] = r[i] * self.inv_d[i] - self.lower[i] * y[i + 1];
        }
    }

    /// The free solution y (no contact force) at t_{n+1} under base acceleration `zeta`; returns
    /// the head's compliance to the contact force, `(K̂⁻¹)_11` [m/N].
    #[inline]
    pub fn predict(
        &self,
        u: &[f64],
        v: &[f64],
        a: &[f64],
        zeta: f64,
        y: &mut [f64; MAX_CHAIN],
    ) -> f64 {
        let n = self.n;
        let mut r = [0.0; MAX_CHAIN];
        let mut w = [0.0; MAX_CHAIN];
        for i in 0..n {
            w[i] = self.two_dt * u[i] + v[i];
            r[i] = self.m[i] * (self.a0 * u[i] + self.a1 * v[i] + a[i]) - self.base[i] * zeta;
        }
        // r += C w, C tridiagonal: c_i between i and i + 1, c_n to ground.
        for i in 0..n {
            r[i] += self.c[i] * w[i];
            if i + 1 < n {
                r[i] -= self.c[i] * w[i + 1];
                r[i + 1] += self.c[i] * (w[i + 1] - w[i]);
            }
        }
        r[0] += self.f_s;
        self.solve(&mut r, y);
        self.gc[0]
    }

    /// Advances (u, v, a) to t_{n+1} from the free solution `y` and the contact force `force`.
    #[inline]
    pub fn correct(
        &self,
        u: &mut [f64],
        v: &mut [f64],
        a: &mut [f64],
        y: &[f64; MAX_CHAIN],
        force: f64,
    ) {
        for i in 0..self.n {
            let u_new = y[i] - force * self.gc[i];
            let a_new = self.a0 * (u_new - u[i]) - self.a1 * v[i] - a[i];
            v[i] += self.half_dt * (a[i] + a_new);
            u[i] = u_new;
            a[i] = a_new;
        }
    }

    /// The static state under contact force `force` (u_i = (F_s − F) Σ_{l≥i} 1/k_l) and the
    /// accelerations of the base excitation `zeta` alone.
    pub fn static_state(&self, force: f64, zeta: f64) -> (Vec<f64>, Vec<f64>) {
        let n = self.n;
        let u = (0..n)
            .map(|i| (self.f_s - force) * self.statics[i])
            .collect();
        let a = (0..n).map(|i| -self.base[i] * zeta / self.m[i]).collect();
        (u, a)
    }
}
