//! The explicit Newmark step (β = 0, γ = ½) of the linear pantograph–catenary model.
//!
//! This is the scheme of the paper (Eq. 7–10):
//!
//! 1. positions explicitly:      q_n = q_{n−1} + Δt q̇_{n−1} + ½ Δt² q̈_{n−1}
//! 2. a predicted velocity:       q̃_n = q̇_{n−1} + ½ Δt q̈_{n−1}
//! 3. accelerations from (M + ½ Δt C_t) q̈_n = F(q_n, t_n) − C q̃_n − B s(q̃_F)
//! 4. velocities by trapezoid:   q̇_n = q̃_n + ½ Δt q̈_n
//!
//! Step 3 is exact for the viscous terms (M q̈_n + C q̇_n = F holds at step n, as the paper's
//! Eq. 10 divides by M_H + ½ C_H Δt). The regularised dry friction B s(v), s = tanh(v / v_ε),
//! is linearised about the predicted velocity, s(q̇_n) ≈ s(q̃) + s'(q̃) ½ Δt q̈_n, so its
//! tangent damping B s'(q̃) joins C in C_t: the step stays explicit in the positions, costs one
//! 2×2 solve, is second-order accurate with friction, and friction puts no limit on Δt.

//! The state is kept as deviations u = z − z_s from the static equilibrium, so that f32 carries
//! the small vibration rather than the large static deflection, and the rail stiffness is
//! written K = K0 (1 + λ c): with u_H the contact force is F_c = K (z_H,s + u_H)₊ and the head
//! equation's F_s − F_c = −λ c F_s − K u_H in contact.
//!
//! This function is the CPU twin of `shaders/linear.wgsl`; `tests/gpu_parity.rs` ties them.
//!
//! ## Stability
//!
//! For β = 0, γ = ½ the undamped limit is ω_max Δt ≤ 2, whatever the viscous damping
//! (Newmark's Ω_crit = 2 for γ = ½); ω_max is the highest natural frequency with the rail at its
//! stiffest, K_max (losing contact only lowers it). Friction, linearised implicitly, adds no
//! limit. A dynamic bogie adds ω_b Δt ≤ 2. The smaller of these is
//! [`crate::model::build::stability_limit`].

use crate::model::catenary::{penalty_contact, profile_variation, Catenary, PROFILE_TERMS};
use crate::model::pantograph::LinearPantograph;
use crate::model::real::{tanh, Lanes, Real, Scalar};
use crate::model::track::{Bogie, FingerPlates};
use crate::params::Params;

/// The per-instance constants of the step, derived once on the host in f64.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearCoefficients<T> {
    /// Δt, s.
    pub dt: T,
    pub m_head: T,
    pub k_head: T,
    pub c_head: T,
    pub m_frame: T,
    pub k_frame: T,
    pub c_frame: T,
    /// B_F, N.
    pub friction: T,
    /// 1 / v_ε, s/m.
    pub inv_friction_velocity: T,
    /// F_s, N.
    pub static_force: T,
    /// K0, N/m.
    pub k0: T,
    /// λ (for the FE profile: its first cosine coefficient a_1).
    pub lambda: T,
    /// [a_0, a_2, …, a_8] of the FE stiffness profile (zeros for Eq. 12's cosine).
    pub profile: [T; PROFILE_TERMS],
    /// Terms of `profile` evaluated: 0 (cosine) or [`PROFILE_TERMS`]; for lanes, the most any
    /// lane needs (the others' zeros leave their result bit for bit unchanged).
    pub profile_terms: usize,
    /// z_H,s = F_s / K0, m (penetration at equilibrium).
    pub z_head_static: T,
    /// χ: 1 applies −M_F ζ to the frame too (full base excitation), 0 in paper mode.
    pub chi: T,
    /// M + ½ Δt C, order (F, H), kg: the frame diagonal, the coupling and the head diagonal
    /// (friction's tangent damping is added to the frame diagonal each step).
    pub a_frame: T,
    pub a_coupling: T,
    pub a_head: T,
    /// ½ Δt B_F / v_ε, kg: the friction tangent's weight in the frame diagonal at s' = 1/v_ε.
    pub a_friction: T,
    /// V, m/s.
    pub speed: T,
    pub plates: FingerPlates<T>,
    /// K_b / M_b, 1/s².
    pub bogie_k_over_m: T,
    /// C_b / M_b, 1/s.
    pub bogie_c_over_m: T,
    /// φ: 1 for the dynamic bogie (ÿ_b feeds back), 0 in paper mode.
    pub bogie_feedback: T,
    /// 1 / (1 + φ ½ Δt C_b / M_b).
    pub bogie_inv_a: T,
}

impl LinearCoefficients<f64> {
    /// The constants of `params`, in f64.
    pub fn new(params: &Params) -> Self {
        let p = &params.pantograph;
        let catenary = Catenary::new(&params.catenary);
        let panto = LinearPantograph::new(p);
        let bogie = Bogie::new(&params.bogie);
        let dt = params.simulation.dt;
        let a = panto.mass() + panto.damping() * (0.5 * dt);
        let feedback = if bogie.dynamic { 1.0 } else { 0.0 };
        LinearCoefficients {
            dt,
            m_head: p.m_head,
            k_head: p.k_head,
            c_head: p.c_head,
            m_frame: p.m_frame,
            k_frame: p.k_frame,
            c_frame: p.c_frame,
            friction: p.friction_frame,
            inv_friction_velocity: 1.0 / p.friction_velocity,
            static_force: p.static_force,
            k0: catenary.k0,
            lambda: catenary.lambda,
            profile: catenary.profile,
            profile_terms: catenary.profile_terms,
            z_head_static: panto.equilibrium(catenary.k0).z_head,
            chi: if params.simulation.full_base_excitation {
                1.0
            } else {
                0.0
            },
            a_frame: a[(0, 0)],
            a_coupling: a[(0, 1)],
            a_head: a[(1, 1)],
            a_friction: 0.5 * dt * p.friction_frame / p.friction_velocity,
            speed: params.simulation.speed_mps(),
            plates: FingerPlates::new(&params.track),
            bogie_k_over_m: bogie.stiffness / bogie.mass,
            bogie_c_over_m: bogie.damping / bogie.mass,
            bogie_feedback: feedback,
            bogie_inv_a: 1.0 / (1.0 + feedback * 0.5 * dt * bogie.damping / bogie.mass),
        }
    }
}

impl<U> LinearCoefficients<U> {
    /// Packs the f64 constants of one or more instances into `U`: `pick` receives a field
    /// accessor and returns that field of every part packed (a scalar cast, or lockstep lanes).
    pub fn pack(
        parts: &[LinearCoefficients<f64>],
        pick: impl Fn(&dyn Fn(&LinearCoefficients<f64>) -> f64, &[LinearCoefficients<f64>]) -> U,
    ) -> Self {
        let f = |get: &dyn Fn(&LinearCoefficients<f64>) -> f64| pick(get, parts);
        LinearCoefficients {
            dt: f(&|c| c.dt),
            m_head: f(&|c| c.m_head),
            k_head: f(&|c| c.k_head),
            c_head: f(&|c| c.c_head),
            m_frame: f(&|c| c.m_frame),
            k_frame: f(&|c| c.k_frame),
            c_frame: f(&|c| c.c_frame),
            friction: f(&|c| c.friction),
            inv_friction_velocity: f(&|c| c.inv_friction_velocity),
            static_force: f(&|c| c.static_force),
            k0: f(&|c| c.k0),
            lambda: f(&|c| c.lambda),
            profile: std::array::from_fn(|m| f(&|c| c.profile[m])),
            profile_terms: parts.iter().map(|c| c.profile_terms).max().unwrap_or(0),
            z_head_static: f(&|c| c.z_head_static),
            chi: f(&|c| c.chi),
            a_frame: f(&|c| c.a_frame),
            a_coupling: f(&|c| c.a_coupling),
            a_head: f(&|c| c.a_head),
            a_friction: f(&|c| c.a_friction),
            speed: f(&|c| c.speed),
            plates: FingerPlates {
                beam_length: f(&|c| c.plates.beam_length),
                inv_plate_length: f(&|c| c.plates.inv_plate_length),
                half_tolerance: f(&|c| c.plates.half_tolerance),
            },
            bogie_k_over_m: f(&|c| c.bogie_k_over_m),
            bogie_c_over_m: f(&|c| c.bogie_c_over_m),
            bogie_feedback: f(&|c| c.bogie_feedback),
            bogie_inv_a: f(&|c| c.bogie_inv_a),
        }
    }
}

impl LinearCoefficients<f64> {
    /// The same constants rounded to the scalar `T`.
    pub fn cast<T: Scalar>(&self) -> LinearCoefficients<T> {
        LinearCoefficients::pack(std::slice::from_ref(self), |get, parts| {
            T::of(get(&parts[0]))
        })
    }

    /// The constants of `W` instances as lockstep lanes of `T`.
    pub fn lanes<T: Scalar, const W: usize>(
        parts: &[LinearCoefficients<f64>; W],
    ) -> LinearCoefficients<Lanes<T, W>> {
        LinearCoefficients::pack(parts, |get, parts| {
            Lanes(std::array::from_fn(|i| T::of(get(&parts[i]))))
        })
    }
}

/// The state of one instance: deviations from the static equilibrium and the bogie.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinearState<T> {
    /// u_H = z_H − z_H,s, m; u̇_H, m/s; ü_H, m/s².
    pub u_head: T,
    pub v_head: T,
    pub a_head: T,
    /// u_F = z_F − z_F,s and its rates.
    pub u_frame: T,
    pub v_frame: T,
    pub a_frame: T,
    /// Bogie lateral displacement y_b (m), rates; used by the dynamic bogie only.
    pub y_bogie: T,
    pub v_bogie: T,
    pub a_bogie: T,
}

/// The position of step n along the track, as phases.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPhase<T> {
    /// x / L: catenary spans travelled.
    pub span_cycles: T,
    /// x / L_b: beams travelled.
    pub beam_cycles: T,
}

/// What one step returns for statistics and output.
#[derive(Debug, Clone, Copy)]
pub struct StepOutput<T: Real> {
    /// F_c, N.
    pub contact_force: T,
    /// Whether the head touches the rail (per element).
    pub in_contact: T::Mask,
}

/// The initial accelerations at n = 0 from the equilibrium state (velocities zero).
///
/// At t = 0 the collector stands at x = 0, a support, so F_c already differs from F_s where
/// λ ≠ 0; the step at n = 0 is evaluated like every other.
pub fn initial_state<T: Real>(
    c: &LinearCoefficients<T>,
    at: TrackPhase<T>,
) -> (LinearState<T>, StepOutput<T>) {
    let mut s = LinearState::default();
    let out = accelerations(c, &mut s, at);
    (s, out)
}

/// Advances `s` from step n − 1 to step n at track position `at` (that of step n).
#[inline(always)]
pub fn step<T: Real>(
    c: &LinearCoefficients<T>,
    s: &mut LinearState<T>,
    at: TrackPhase<T>,
) -> StepOutput<T> {
    let dt = c.dt;
    let half_dt = T::of(0.5) * dt;
    let half_dt2 = half_dt * dt;
    // 1. positions; 2. the predicted velocities are formed into v_* below.
    s.u_head += dt * s.v_head + half_dt2 * s.a_head;
    s.u_frame += dt * s.v_frame + half_dt2 * s.a_frame;
    s.y_bogie += dt * s.v_bogie + half_dt2 * s.a_bogie;
    s.v_head += half_dt * s.a_head;
    s.v_frame += half_dt * s.a_frame;
    s.v_bogie += half_dt * s.a_bogie;
    // 3. accelerations at the predicted velocities.
    let out = accelerations(c, s, at);
    // 4. trapezoidal velocities.
    s.v_head += half_dt * s.a_head;
    s.v_frame += half_dt * s.a_frame;
    s.v_bogie += half_dt * s.a_bogie;
    out
}

/// Sets s.a_* from positions and (predicted) velocities in `s`; returns F_c.
#[inline(always)]
fn accelerations<T: Real>(
    c: &LinearCoefficients<T>,
    s: &mut LinearState<T>,
    at: TrackPhase<T>,
) -> StepOutput<T> {
    // Track excitation and the bogie's lateral acceleration ζ.
    let (bump, slope) = c.plates.bump(at.beam_cycles);
    let bump_rate = c.speed * slope;
    s.a_bogie = c.bogie_inv_a
        * (c.bogie_k_over_m * (bump - c.bogie_feedback * s.y_bogie)
            + c.bogie_c_over_m * (bump_rate - c.bogie_feedback * s.v_bogie));
    let zeta = s.a_bogie;
    // Contact.
    let variation = profile_variation(c.lambda, &c.profile, c.profile_terms, at.span_cycles); // (K − K0)/K0
    let contact = penalty_contact(c.k0, variation, c.z_head_static, c.static_force, s.u_head);
    let excess = contact.excess;
    // Suspension and frame forces (deviation form; the static parts cancel exactly).
    let spring = c.k_head * (s.u_frame - s.u_head) + c.c_head * (s.v_frame - s.v_head);
    let sign = tanh(s.v_frame * c.inv_friction_velocity);
    let r_head = spring + excess - c.m_head * zeta;
    let r_frame = -(c.k_frame * s.u_frame)
        - c.c_frame * s.v_frame
        - c.friction * sign
        - spring
        - c.chi * c.m_frame * zeta;
    // (M + ½Δt C_t) a = r, C_t with friction's tangent B s'(ṽ) = B (1 − s²) / v_ε.
    let a_frame = c.a_frame + c.a_friction * (T::ONE - sign * sign);
    let inv_det = T::ONE / (a_frame * c.a_head - c.a_coupling * c.a_coupling);
    s.a_frame = (c.a_head * r_frame - c.a_coupling * r_head) * inv_det;
    s.a_head = (a_frame * r_head - c.a_coupling * r_frame) * inv_det;
    StepOutput {
        contact_force: contact.force,
        in_contact: contact.in_contact,
    }
}
