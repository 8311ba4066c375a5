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
//! This function is the CPU twin of `shaders/linear.wgsl`; `tests/it/gpu_parity.rs` ties them.
//!
//! ## Stability
//!
//! For β = 0, γ = ½ the undamped limit is ω_max Δt ≤ 2, whatever the viscous damping
//! (Newmark's Ω_crit = 2 for γ = ½); ω_max is the highest natural frequency with the rail at its
//! stiffest, K_max (losing contact only lowers it). Friction, linearised implicitly, adds no
//! limit. A dynamic bogie adds ω_b Δt ≤ 2. The smaller of these is
//! [`crate::model::build::stability_limit`].

use super::base_motion::{half_plates, plates_may_be_active, BaseMotion};
use super::stepper::{ChunkSpan, Positions, StepOutput, Stepper, TrackPhase, NO_SUPPORT};
use crate::model::catenary::{penalty_contact, profile_variation, PROFILE_TERMS};
use crate::model::pantograph::LinearPantograph;
use crate::model::track::Bogie;
use crate::model::BuiltModel;
use crate::params::Params;
use crate::real::{pack, tanh, LaneBundle, Real, Reals, Scalar};

/// The per-instance constants of the step, derived once on the host in f64.
///
/// One layout for every engine: a `#[repr(C)]` struct of reals ([`Reals`]), packed into lanes
/// for the CPU ([`crate::real::pack`]) and uploaded as is, at f32 or f64, to the GPU,
/// whose `shaders/linear.wgsl` declares the same struct (`tests/it/shaders.rs` checks the
/// offsets).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct LinearCoefficients<T> {
    /// Δt, s.
    pub dt: T,
    pub m_head: T,
    pub k_head: T,
    pub c_head: T,
    pub m_frame: T,
    /// M_exc, the frame's excitation mass (`pantograph.frame_excitation_mass`), kg: χ ζ loads
    /// the frame with −M_exc ζ.
    pub m_frame_excitation: T,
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
    /// Terms of `profile` evaluated: 0 (cosine) or [`PROFILE_TERMS`], as a real.
    pub profile_terms: T,
    /// z_H,s = F_s / K0, m (penetration at equilibrium).
    pub z_head_static: T,
    /// χ: 1 applies −M_exc ζ to the frame too (full base excitation), 0 in paper mode.
    pub chi: T,
    /// M + ½ Δt C, order (F, H), kg: the frame diagonal, the coupling and the head diagonal
    /// (friction's tangent damping is added to the frame diagonal each step).
    pub a_frame: T,
    pub a_coupling: T,
    pub a_head: T,
    /// ½ Δt B_F / v_ε, kg: the friction tangent's weight in the frame diagonal at s' = 1/v_ε.
    pub a_friction: T,
    /// The finger plates and the bogie (speed, plates, bogie constants).
    pub base: BaseMotion<T>,
}

impl LinearCoefficients<f64> {
    /// The constants of `model`, in f64.
    pub fn new(model: &BuiltModel) -> Self {
        let params: &Params = model;
        let p = &params.pantograph;
        let catenary = model.catenary();
        let panto = LinearPantograph::new(p);
        let bogie = Bogie::new(&params.bogie);
        let dt = params.simulation.dt;
        let a = panto.mass() + panto.damping() * (0.5 * dt);
        LinearCoefficients {
            dt,
            m_head: p.m_head,
            k_head: p.k_head,
            c_head: p.c_head,
            m_frame: p.m_frame,
            m_frame_excitation: p.frame_excitation_mass,
            k_frame: p.k_frame,
            c_frame: p.c_frame,
            friction: p.friction_frame,
            inv_friction_velocity: 1.0 / p.friction_velocity,
            static_force: p.static_force,
            k0: catenary.k0,
            lambda: catenary.lambda,
            profile: catenary.profile,
            profile_terms: catenary.profile_terms as f64,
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
            base: BaseMotion::new(&params.track, &bogie, dt, params.simulation.speed_mps()),
        }
    }
}

// SAFETY: `#[repr(C)]`, and every field is a `T` or made of `T` (`[T; 8]`, `BaseMotion<T>`).
unsafe impl<T: Copy> Reals<T> for LinearCoefficients<T> {}
unsafe impl<T: bytemuck::Zeroable> bytemuck::Zeroable for LinearCoefficients<T> {}
unsafe impl<T: bytemuck::Pod> bytemuck::Pod for LinearCoefficients<T> {}

impl LinearCoefficients<f64> {
    /// The same constants rounded to the scalar `T`.
    pub fn cast<T: Scalar + LaneBundle>(&self) -> LinearCoefficients<T> {
        pack(std::slice::from_ref(self))
    }
}

/// The state of one instance: deviations from the static equilibrium and the bogie.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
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

// SAFETY: `#[repr(C)]`, and every field is a `T`.
unsafe impl<T: Copy> Reals<T> for LinearState<T> {}
unsafe impl<T: bytemuck::Zeroable> bytemuck::Zeroable for LinearState<T> {}
unsafe impl<T: bytemuck::Pod> bytemuck::Pod for LinearState<T> {}

/// The linear model as a [`Stepper`]: the packed coefficients of one instance or one lane
/// group, and what the group's lanes share.
#[derive(Debug, Clone)]
pub struct LinearStepper<T> {
    /// The per-lane constants.
    pub c: LinearCoefficients<T>,
    /// Terms of the FE profile evaluated: the most any lane needs (the others' zero
    /// coefficients leave their result bit for bit unchanged).
    profile_terms: usize,
    /// Per lane: half a plate in beam cycles, ½ l_p / L_b, or `None` where e = 0 (no bump).
    half_plates: Vec<Option<f64>>,
    /// Whether any lane may be on a finger plate in the current chunk ([`Stepper::begin_chunk`]).
    plates_active: bool,
    /// z_H,s and z_F,s of lane 0, m, for [`Stepper::positions`] of a single instance.
    statics: Positions<T>,
}

impl<T: LaneBundle> LinearStepper<T> {
    /// The stepper of `models`, one instance per lane (`T::WIDTH` of them).
    pub fn new(models: &[&BuiltModel]) -> Self {
        let parts: Vec<LinearCoefficients<f64>> =
            models.iter().map(|m| LinearCoefficients::new(m)).collect();
        let params: Vec<&Params> = models.iter().map(|m| m.params()).collect();
        let eq = |i: usize| LinearPantograph::new(&params[i].pantograph).equilibrium(parts[i].k0);
        LinearStepper {
            c: pack(&parts),
            profile_terms: parts
                .iter()
                .map(|c| c.profile_terms as usize)
                .max()
                .unwrap_or(0),
            half_plates: half_plates(&params),
            plates_active: true,
            statics: Positions {
                z_head: T::from_fn(|i| <T::Elem>::of(eq(i).z_head)),
                z_frame: T::from_fn(|i| <T::Elem>::of(eq(i).z_frame)),
            },
        }
    }
}

impl<T: Real> Stepper<T> for LinearStepper<T> {
    type State = LinearState<T>;

    fn initial(&self, at: TrackPhase<T>) -> (LinearState<T>, StepOutput<T>) {
        let mut s = LinearState::default();
        let out = accelerations(&self.c, self.profile_terms, self.plates_active, &mut s, at);
        (s, out)
    }

    #[inline(always)]
    fn step(&self, s: &mut LinearState<T>, at: TrackPhase<T>) -> StepOutput<T> {
        advance(&self.c, self.profile_terms, self.plates_active, s, at)
    }

    #[inline(always)]
    fn excursion(&self, s: &LinearState<T>) -> T {
        s.u_head.abs().max(s.u_frame.abs())
    }

    fn positions(&self, s: &LinearState<T>) -> Positions<T> {
        Positions {
            z_head: self.statics.z_head + s.u_head,
            z_frame: self.statics.z_frame + s.u_frame,
        }
    }

    /// Skips the bump polynomials for the chunk when no lane comes within half a plate of a
    /// joint (x = k L_b, k ≥ 1): the bump is exactly zero there, so nothing changes.
    fn begin_chunk(&mut self, lanes: &[ChunkSpan]) {
        self.plates_active = plates_may_be_active(lanes, &self.half_plates);
    }
}

/// Sets s.a_* from positions and (predicted) velocities in `s`; returns F_c. `terms` of
/// the FE profile are evaluated; the finger-plate bump only where `plates_active`.
#[inline(always)]
fn accelerations<T: Real>(
    c: &LinearCoefficients<T>,
    terms: usize,
    plates_active: bool,
    s: &mut LinearState<T>,
    at: TrackPhase<T>,
) -> StepOutput<T> {
    // Track excitation and the bogie's lateral acceleration ζ.
    let (bump, slope) = if plates_active {
        c.base.plates.bump(at.beam_cycles)
    } else {
        (T::ZERO, T::ZERO)
    };
    s.a_bogie = c.base.acceleration_of(bump, slope, s.y_bogie, s.v_bogie);
    let zeta = s.a_bogie;
    // Contact: (K − K0)/K0 at the head.
    let variation = profile_variation(c.lambda, &c.profile, terms, at.span_cycles);
    let contact = penalty_contact(
        c.k0,
        variation,
        c.z_head_static,
        c.static_force,
        s.u_head,
        at.gap,
    );
    let excess = contact.excess;
    // Suspension and frame forces (deviation form; the static parts cancel exactly).
    let spring = c
        .c_head
        .mul_add(s.v_frame - s.v_head, c.k_head * (s.u_frame - s.u_head));
    let sign = tanh(s.v_frame * c.inv_friction_velocity);
    let r_head = spring + excess - c.m_head * zeta;
    let r_frame = -(c.k_frame * s.u_frame)
        - c.c_frame * s.v_frame
        - c.friction * sign
        - spring
        - c.chi * c.m_frame_excitation * zeta;
    // (M + ½Δt C_t) a = r, C_t with friction's tangent B s'(ṽ) = B (1 − s²) / v_ε.
    let a_frame = c.a_friction.mul_add(T::ONE - sign * sign, c.a_frame);
    let inv_det = T::ONE / a_frame.mul_add(c.a_head, -(c.a_coupling * c.a_coupling));
    s.a_frame = c.a_head.mul_add(r_frame, -(c.a_coupling * r_head)) * inv_det;
    s.a_head = a_frame.mul_add(r_head, -(c.a_coupling * r_frame)) * inv_det;
    StepOutput {
        contact_force: contact.force,
        in_contact: contact.in_contact,
        rail_uplift: contact.deflection,
        support_uplift: T::of(NO_SUPPORT),
    }
}

/// Advances `s` from step n − 1 to step n at track position `at` (that of step n): the
/// explicit Newmark step of the module doc.
#[inline(always)]
fn advance<T: Real>(
    c: &LinearCoefficients<T>,
    terms: usize,
    plates_active: bool,
    s: &mut LinearState<T>,
    at: TrackPhase<T>,
) -> StepOutput<T> {
    let dt = c.dt;
    let half_dt = T::of(0.5) * dt;
    let half_dt2 = half_dt * dt;
    // 1. positions; 2. the predicted velocities are formed into v_* below.
    s.u_head = dt.mul_add(s.v_head, half_dt2.mul_add(s.a_head, s.u_head));
    s.u_frame = dt.mul_add(s.v_frame, half_dt2.mul_add(s.a_frame, s.u_frame));
    s.y_bogie = dt.mul_add(s.v_bogie, half_dt2.mul_add(s.a_bogie, s.y_bogie));
    s.v_head = half_dt.mul_add(s.a_head, s.v_head);
    s.v_frame = half_dt.mul_add(s.a_frame, s.v_frame);
    s.v_bogie = half_dt.mul_add(s.a_bogie, s.v_bogie);
    // 3. accelerations at the predicted velocities.
    let out = accelerations(c, terms, plates_active, s, at);
    // 4. trapezoidal velocities.
    s.v_head = half_dt.mul_add(s.a_head, s.v_head);
    s.v_frame = half_dt.mul_add(s.a_frame, s.v_frame);
    s.v_bogie = half_dt.mul_add(s.a_bogie, s.v_bogie);
    out
}

/// The state at step 0 of one scalar instance (equilibrium, velocities zero) and its output:
/// [`Stepper::initial`] of a one-instance [`LinearStepper`], for references and tests that
/// drive the step by hand.
pub fn initial_state<T: Scalar>(
    c: &LinearCoefficients<T>,
    at: TrackPhase<T>,
) -> (LinearState<T>, StepOutput<T>) {
    let mut s = LinearState::default();
    let out = accelerations(c, c.profile_terms.to_f64() as usize, true, &mut s, at);
    (s, out)
}

/// [`Stepper::step`] of one scalar instance.
pub fn step<T: Scalar>(
    c: &LinearCoefficients<T>,
    s: &mut LinearState<T>,
    at: TrackPhase<T>,
) -> StepOutput<T> {
    advance(c, c.profile_terms.to_f64() as usize, true, s, at)
}
