//! The explicit Newmark step (β = 0, γ = ½) of a chain collector ([`crate::model::chain`]) on the
//! stiffness rail K(x) = K0 (1 + λ c(x)) with the penalty contact.
//!
//! The scheme is that of [`super::explicit`] (the paper's Eq. 7–10):
//!
//! 1. positions explicitly:      u_n = u_{n−1} + Δt u̇_{n−1} + ½ Δt² ü_{n−1}
//! 2. predicted velocities:      ũ_n = u̇_{n−1} + ½ Δt ü_{n−1}
//! 3. accelerations from (M + ½ Δt C) ü_n = F(u_n, t_n) − C ũ_n − K u_n
//! 4. velocities by trapezoid:   u̇_n = ũ_n + ½ Δt ü_n
//!
//! M + ½ Δt C is tridiagonal, symmetric and diagonally dominant (M diagonal and positive, C the
//! chain's dampers), so step 3 is the Thomas algorithm without pivoting. The matrix is constant:
//! its factors (pivots and the sub- and super-diagonal multipliers) are formed once in f64 and the
//! step does only the two O(n) sweeps. The chain has no dry friction (a 2-mass chain is the 2-DOF
//! model with B_F = 0).
//!
//! The state is kept as deviations u_i = z_i − z_i,s from the static equilibrium (see
//! [`crate::model::chain`]), so that f32 carries the small vibration and, with ζ ≡ 0 and λ = 0,
//! the state stays exactly zero and F_c ≡ F_s.
//!
//! ## Lanes and chain length
//!
//! The arrays have [`MAX_MASSES`] entries; `len` masses take part. Instances of different lengths
//! can share lockstep lanes: [`ChainCoefficients::pack`] runs the group at its longest chain and a
//! shorter chain's unused entries are fixed bodies (zero inverse pivot, zero springs and loads), so
//! its last spring k_n ends on a body that never moves, which is the base, and its results are bit
//! for bit those it has alone.
//!
//! ## Stability
//!
//! For β = 0, γ = ½ the undamped limit is ω_max Δt ≤ 2 whatever the viscous damping; ω_max is the
//! chain's highest natural frequency against the stiffest rail, K_max. A dynamic bogie adds
//! ω_b Δt ≤ 2. [`stability_limit`] is the smaller of these.

use super::base_motion::BaseMotion;
use super::stepper::{Positions, StepOutput, Stepper, TrackPhase, NO_SUPPORT};
use crate::model::catenary::{penalty_contact, profile_variation, Catenary, PROFILE_TERMS};
use crate::model::chain::{ChainError, ChainSpec, MAX_MASSES};
use crate::model::track::Bogie;
use crate::model::BuiltModel;
use crate::params::{Params, TrackParams};
use crate::real::{pack, LaneBundle, Lanes, Real, Reals, Scalar};

/// How a chain is stepped: time step, speed, base excitation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainSetup {
    /// Δt, s.
    pub dt: f64,
    /// V, m/s.
    pub speed: f64,
    /// χ = 1: the bogie's inertial load −m_i ζ on every mass; false (paper mode): on the head only.
    pub full_base_excitation: bool,
}

/// The largest stable Δt, s: 2 / ω_max of the chain against K_max, and 2 / ω_b with a dynamic
/// bogie (see the module doc). `spec` must be valid.
pub fn stability_limit(spec: &ChainSpec, catenary: &Catenary, bogie: &Bogie) -> f64 {
    let omega_max = spec
        .natural_omegas(catenary.k_max())
        .into_iter()
        .fold(0.0, f64::max);
    let mut limit = 2.0 / omega_max;
    if bogie.dynamic {
        limit = limit.min(2.0 / bogie.omega());
    }
    limit
}

/// The per-instance constants of the chain step, derived once on the host in f64.
///
/// One layout for every engine: a `#[repr(C)]` struct of reals ([`Reals`]), packed into lanes
/// for the CPU ([`crate::real::pack`]) and uploaded as is, at f32 or f64, to the GPU, whose
/// `shaders/chain.wgsl` declares the same struct (`tests/it/shaders.rs` checks the offsets).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct ChainConstants<T> {
    /// Δt, s.
    pub dt: T,
    /// n, the masses that take part, as a real.
    pub len: T,
    /// k_i, N/m: k_i joins mass i to mass i + 1, the last one to the base (0 beyond the chain).
    pub stiffness: [T; MAX_MASSES],
    /// c_i, N·s/m, paired with `stiffness`.
    pub damping: [T; MAX_MASSES],
    /// The mass that multiplies ζ in each body's inertial load, kg: m_1 on the head, χ m_i on the
    /// others (0 beyond the chain).
    pub load: [T; MAX_MASSES],
    /// The Thomas factors of A = M + ½ Δt C: `lower[i]` = A_{i,i−1} (`lower[0]` = 0), kg;
    pub lower: [T; MAX_MASSES],
    /// `upper[i]` = A_{i,i+1} / p_i, dimensionless (0 for the last mass);
    pub upper: [T; MAX_MASSES],
    /// 1 / p_i, 1/kg, with the pivots p_0 = A_00, p_i = A_ii − A_{i,i−1} upper[i−1]
    /// (0 beyond the chain: a fixed body).
    pub inv_pivot: [T; MAX_MASSES],
    /// F_s, N.
    pub static_force: T,
    /// K0, N/m.
    pub k0: T,
    /// λ (for the FE profile: its first cosine coefficient a_1).
    pub lambda: T,
    /// [a_0, a_2, …, a_8] of the FE stiffness profile (zeros for Eq. 12's cosine).
    pub profile: [T; PROFILE_TERMS],
    /// Terms of `profile` evaluated: 0 (cosine) or [`PROFILE_TERMS`], as a real.
    pub profile_terms: T,
    /// z_1,s = F_s / K0, m (the head's penetration at equilibrium).
    pub z_head_static: T,
    /// z_n,s, m: the lowest mass's static position (for time series).
    pub z_last_static: T,
    /// The finger plates and the bogie.
    pub base: BaseMotion<T>,
}

// SAFETY: `#[repr(C)]`, and every field is a `T` or made of `T` (arrays, `BaseMotion<T>`).
unsafe impl<T: Copy> Reals<T> for ChainConstants<T> {}
unsafe impl<T: bytemuck::Zeroable> bytemuck::Zeroable for ChainConstants<T> {}
unsafe impl<T: bytemuck::Pod> bytemuck::Pod for ChainConstants<T> {}

/// The chain step's constants with the loop bounds the CPU lanes share.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainCoefficients<T> {
    /// The per-lane constants.
    pub k: ChainConstants<T>,
    /// n: masses that take part (for lanes, the group's longest chain).
    pub len: usize,
    /// Terms of the FE profile evaluated: for lanes, the most any lane needs (the others' zero
    /// coefficients leave their result bit for bit unchanged).
    pub profile_terms: usize,
}

impl ChainCoefficients<f64> {
    /// The constants of chain `spec` on `catenary`, excited through `track` and `bogie`, stepped
    /// as `setup` says. Fails if `spec` is invalid.
    pub fn new(
        spec: &ChainSpec,
        catenary: &Catenary,
        track: &TrackParams,
        bogie: &Bogie,
        setup: &ChainSetup,
    ) -> Result<Self, ChainError> {
        spec.validate()?;
        let n = spec.len();
        let dt = setup.dt;
        let chi = if setup.full_base_excitation { 1.0 } else { 0.0 };
        let mut c = ChainConstants {
            dt,
            len: n as f64,
            stiffness: [0.0; MAX_MASSES],
            damping: [0.0; MAX_MASSES],
            load: [0.0; MAX_MASSES],
            lower: [0.0; MAX_MASSES],
            upper: [0.0; MAX_MASSES],
            inv_pivot: [0.0; MAX_MASSES],
            static_force: spec.static_force,
            k0: catenary.k0,
            lambda: catenary.lambda,
            profile: catenary.profile,
            profile_terms: catenary.profile_terms as f64,
            z_head_static: spec.static_force / catenary.k0,
            z_last_static: spec.static_force / catenary.k0 + spec.static_offset(n - 1),
            base: BaseMotion::new(track, bogie, dt, setup.speed),
        };
        // A = M + ½Δt C: diagonal m_i + ½Δt (c_{i−1} + c_i), off-diagonal −½Δt c_i.
        let half_dt = 0.5 * dt;
        let diagonal = |i: usize| {
            let below = if i > 0 { spec.dampings[i - 1] } else { 0.0 };
            spec.masses[i] + half_dt * (below + spec.dampings[i])
        };
        let off = |i: usize| -half_dt * spec.dampings[i]; // A_{i,i+1}, i < n − 1
        for i in 0..n {
            c.stiffness[i] = spec.stiffnesses[i];
            c.damping[i] = spec.dampings[i];
            c.load[i] = if i == 0 {
                spec.masses[0]
            } else {
                chi * spec.masses[i]
            };
            let pivot = if i == 0 {
                diagonal(0)
            } else {
                c.lower[i] = off(i - 1);
                diagonal(i) - c.lower[i] * c.upper[i - 1]
            };
            c.inv_pivot[i] = 1.0 / pivot;
            if i + 1 < n {
                c.upper[i] = off(i) / pivot;
            }
        }
        Ok(ChainCoefficients {
            k: c,
            len: n,
            profile_terms: catenary.profile_terms,
        })
    }

    /// The constants of parameter set `p` (its chain, [`ChainSpec::of`], on its stiffness rail).
    /// Fails if the chain is invalid.
    pub fn of(model: &BuiltModel) -> Result<Self, ChainError> {
        let p: &Params = model;
        let setup = ChainSetup {
            dt: p.simulation.dt,
            speed: p.simulation.speed_mps(),
            full_base_excitation: p.simulation.full_base_excitation,
        };
        Self::new(
            &ChainSpec::of(&p.pantograph),
            model.catenary(),
            &p.track,
            &Bogie::new(&p.bogie),
            &setup,
        )
    }

    /// The constants of one lane group, one built model per lane of `V` (the build checked
    /// each chain).
    pub fn lane_group<V: LaneBundle>(models: &[&BuiltModel]) -> ChainCoefficients<V> {
        let parts: Vec<ChainCoefficients<f64>> = models
            .iter()
            .map(|p| {
                Self::of(p).unwrap_or_else(|e| panic!("a chain that model::build accepted: {e}"))
            })
            .collect();
        ChainCoefficients::pack(&parts)
    }

    /// The same constants rounded to the scalar `T`.
    pub fn cast<T: Scalar + LaneBundle>(&self) -> ChainCoefficients<T> {
        ChainCoefficients::pack(std::slice::from_ref(self))
    }

    /// The constants of `W` instances (of any chain lengths) as lockstep lanes of `T`.
    pub fn lanes<T: Scalar, const W: usize>(
        parts: &[ChainCoefficients<f64>; W],
    ) -> ChainCoefficients<Lanes<T, W>> {
        ChainCoefficients::pack(parts)
    }
}

impl<V: LaneBundle> ChainCoefficients<V> {
    /// One part per lane of `V`, packed; the group runs at its longest chain (see the module
    /// doc).
    pub fn pack(parts: &[ChainCoefficients<f64>]) -> Self {
        let constants: Vec<ChainConstants<f64>> = parts.iter().map(|c| c.k).collect();
        ChainCoefficients {
            k: pack(&constants),
            len: parts.iter().map(|c| c.len).max().unwrap_or(0),
            profile_terms: parts.iter().map(|c| c.profile_terms).max().unwrap_or(0),
        }
    }
}

/// The state of one instance: deviations from the static equilibrium and the bogie
/// (`#[repr(C)]`: the GPU keeps it as is between chunks, `shaders/chain.wgsl` `ChainState`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct ChainState<T> {
    /// u_i = z_i − z_i,s, m, head first (entries beyond the chain stay 0).
    pub u: [T; MAX_MASSES],
    /// u̇_i, m/s.
    pub v: [T; MAX_MASSES],
    /// ü_i, m/s².
    pub a: [T; MAX_MASSES],
    /// Bogie lateral displacement y_b (m) and rates; used by the dynamic bogie only.
    pub y_bogie: T,
    pub v_bogie: T,
    /// ÿ_b = ζ, m/s² (in paper mode too: ζ of the last step).
    pub a_bogie: T,
}

// SAFETY: `#[repr(C)]`, and every field is a `T` or an array of `T`.
unsafe impl<T: Copy> Reals<T> for ChainState<T> {}
unsafe impl<T: bytemuck::Zeroable> bytemuck::Zeroable for ChainState<T> {}
unsafe impl<T: bytemuck::Pod> bytemuck::Pod for ChainState<T> {}

/// The state at n = 0: the static equilibrium (deviations and velocities zero) with its
/// accelerations at track position `at`.
///
/// At t = 0 the collector stands at x = 0, a support, so F_c already differs from F_s where
/// λ ≠ 0; the step at n = 0 is evaluated like every other.
pub fn initial_state<T: Real>(
    c: &ChainCoefficients<T>,
    at: TrackPhase<T>,
) -> (ChainState<T>, StepOutput<T>) {
    let mut s = ChainState::default();
    let out = accelerations(c, &mut s, at);
    (s, out)
}

/// Advances `s` from step n − 1 to step n at track position `at` (that of step n).
#[inline(always)]
pub fn step<T: Real>(
    c: &ChainCoefficients<T>,
    s: &mut ChainState<T>,
    at: TrackPhase<T>,
) -> StepOutput<T> {
    let n = c.len.min(MAX_MASSES);
    let dt = c.k.dt;
    let half_dt = T::of(0.5) * dt;
    let half_dt2 = half_dt * dt;
    // 1. positions; 2. predicted velocities.
    for i in 0..n {
        s.u[i] += dt * s.v[i] + half_dt2 * s.a[i];
        s.v[i] += half_dt * s.a[i];
    }
    s.y_bogie += dt * s.v_bogie + half_dt2 * s.a_bogie;
    s.v_bogie += half_dt * s.a_bogie;
    // 3. accelerations at the predicted velocities.
    let out = accelerations(c, s, at);
    // 4. trapezoidal velocities.
    for i in 0..n {
        s.v[i] += half_dt * s.a[i];
    }
    s.v_bogie += half_dt * s.a_bogie;
    out
}

/// Sets `s.a` and `s.a_bogie` from the positions and velocities in `s` at track position `at`
/// (in [`step`], the predicted velocities); returns F_c. Use it to start from a state other than
/// the equilibrium: set `s.u`, `s.v` and call this once before stepping.
#[inline(always)]
#[allow(clippy::needless_range_loop)] // the sweeps read neighbours (i ± 1) of several arrays
pub fn accelerations<T: Real>(
    c: &ChainCoefficients<T>,
    s: &mut ChainState<T>,
    at: TrackPhase<T>,
) -> StepOutput<T> {
    let n = c.len.min(MAX_MASSES);
    let zeta = c.k.base.acceleration(at.beam_cycles, s.y_bogie, s.v_bogie);
    s.a_bogie = zeta;
    let variation = profile_variation(c.k.lambda, &c.k.profile, c.profile_terms, at.span_cycles); // (K − K0)/K0
    let contact = penalty_contact(
        c.k.k0,
        variation,
        c.k.z_head_static,
        c.k.static_force,
        s.u[0],
        at.gap,
    );
    // Residuals r = F − C ũ − K u (deviation form; the static parts cancel exactly). Spring i
    // pulls mass i towards mass i + 1 (the base, u = 0, beyond the chain) with f_i and pushes
    // mass i + 1 back with −f_i.
    let mut r = [T::ZERO; MAX_MASSES];
    let mut below = T::ZERO; // f_{i−1}
    for i in 0..n {
        let (u_next, v_next) = if i + 1 < n {
            (s.u[i + 1], s.v[i + 1])
        } else {
            (T::ZERO, T::ZERO)
        };
        let f = c.k.stiffness[i] * (u_next - s.u[i]) + c.k.damping[i] * (v_next - s.v[i]);
        let contact_load = if i == 0 { contact.excess } else { T::ZERO }; // F_s − F_c
        r[i] = f - below + contact_load - c.k.load[i] * zeta;
        below = f;
    }
    // (M + ½Δt C) a = r by the Thomas sweeps.
    let mut forward = [T::ZERO; MAX_MASSES];
    let mut prev = T::ZERO;
    for i in 0..n {
        prev = (r[i] - c.k.lower[i] * prev) * c.k.inv_pivot[i];
        forward[i] = prev;
    }
    let mut next = T::ZERO;
    for i in (0..n).rev() {
        next = forward[i] - c.k.upper[i] * next;
        s.a[i] = next;
    }
    StepOutput {
        contact_force: contact.force,
        in_contact: contact.in_contact,
        rail_uplift: contact.deflection,
        support_uplift: T::of(NO_SUPPORT),
    }
}

/// The chain on the stiffness rail is a [`Stepper`]: its coefficients are the stepper.
impl<T: Real> Stepper<T> for ChainCoefficients<T> {
    type State = ChainState<T>;

    fn initial(&self, at: TrackPhase<T>) -> (ChainState<T>, StepOutput<T>) {
        initial_state(self, at)
    }

    #[inline(always)]
    fn step(&self, state: &mut ChainState<T>, at: TrackPhase<T>) -> StepOutput<T> {
        step(self, state, at)
    }

    fn excursion(&self, s: &ChainState<T>) -> T {
        s.u.iter().fold(T::ZERO, |m, u| m.max(u.abs()))
    }

    fn positions(&self, s: &ChainState<T>) -> Positions<T> {
        let last = self.len.clamp(1, MAX_MASSES) - 1;
        Positions {
            z_head: self.k.z_head_static + s.u[0],
            z_frame: self.k.z_last_static + s.u[last],
        }
    }

    /// z_i = z_1,s + F_s Σ_{l<i} 1/k_l + u_i ([`ChainSpec::static_offset`]).
    fn chain_positions(&self, s: &ChainState<T>, out: &mut [T; MAX_MASSES]) -> usize {
        let n = self.len.clamp(1, MAX_MASSES);
        let mut offset = T::ZERO;
        for (i, (z, u)) in out.iter_mut().zip(&s.u).take(n).enumerate() {
            if i > 0 {
                offset += self.k.static_force / self.k.stiffness[i - 1];
            }
            *z = self.k.z_head_static + offset + *u;
        }
        n
    }
}
