//! The paper scheme of the nonlinear collector ([`super::nonlinear`], docs/model.md §8)
//! as a [`Stepper`] on any lane bundle: the CPU engine runs one instance per SIMD lane, like
//! the linear model, and `T = f64` is the single-instance run.
//!
//! The step is that of [`super::nonlinear::step`], term for term: the frame's coefficients at
//! the explicit α_n ([`step_terms`]), the head equation implicit in C_H, the quadratic in α̈_n
//! with friction linearised about the predicted rate, its continuous root. What the scalar
//! reference does by branches is done by selects (friction's sign by [`tanh_precise`], the
//! contact by [`penalty_contact`], the root by [`continuous_root`]), and a linkage that stops
//! closing gives NaN in its lane rather than an error: F_c is NaN and the contact off at that
//! step, as the reference's failed step, and the state stays NaN, so the time loop marks the
//! instance diverged. Divisions by constants are multiplications by their reciprocals, so the
//! results agree with the reference to rounding, not bit for bit (`tests/it/nonlinear_lanes.rs`
//! bounds the difference), and are bitwise the same on every SIMD level and lane grouping.
//!
//! Building and calibrating the frame stays scalar f64 with error returns
//! ([`NonlinearModel::new`]), once per instance.

use super::base_motion::{half_plates, plates_may_be_active, BaseMotion};
use super::nonlinear::NonlinearModel;
use super::stepper::{ChunkSpan, Positions, StepOutput, Stepper, TrackPhase, NO_SUPPORT};
use crate::model::catenary::{penalty_contact, profile_variation, PROFILE_TERMS};
use crate::model::frame::FrameError;
use crate::model::frame_lanes::{step_terms, FrameLanes};
use crate::model::BuiltModel;
use crate::params::Params;
use crate::real::{pack, tanh_precise, LaneBundle, Real, Reals};

/// The per-instance constants of the step, derived once on the host in f64 from a built
/// [`NonlinearModel`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct NonlinearCoefficients<T> {
    /// The frame.
    pub frame: FrameLanes<T>,
    /// Δt, ½ Δt, ½ Δt², s, s, s².
    pub dt: T,
    pub half_dt: T,
    pub half_dt2: T,
    /// α0, rad.
    pub working_angle: T,
    /// M_H (kg), K_H (N/m), C_H (N·s/m).
    pub m_head: T,
    pub k_head: T,
    pub c_head: T,
    /// F_h,s = F_s − M_H g_z, N.
    pub head_static_force: T,
    /// C_H h (h = ½ Δt), kg.
    pub c_head_h: T,
    /// 1 / (M_H + h C_H), 1/kg.
    pub inv_m_head_t: T,
    /// C_H h / (M_H + h C_H), dimensionless: F_e = F_h,s + spring − this · R_H.
    pub c_head_h_over_m_head_t: T,
    /// C_H h M_H / (M_H + h C_H), kg: D = this · z_G'.
    pub d_per_k: T,
    /// F_s (N), K0 (N/m), λ and the FE profile of the rail.
    pub static_force: T,
    pub k0: T,
    pub lambda: T,
    pub profile: [T; PROFILE_TERMS],
    /// z_H,s = F_s / K0, m.
    pub z_head_static: T,
    /// z_G(α0), m, as [`step_terms`] computes it.
    pub z_g0: T,
    /// χ: 1 where ζ loads the frame bodies too, else 0.
    pub chi: T,
    /// The finger plates and the bogie.
    pub base: BaseMotion<T>,
}

// SAFETY: `#[repr(C)]`, and every field is a `T` or made of `T`.
unsafe impl<T: Copy> Reals<T> for NonlinearCoefficients<T> {}

impl NonlinearCoefficients<f64> {
    /// The constants of the model `m` built from `params`.
    pub fn new(m: &NonlinearModel, params: &Params) -> Self {
        let h = 0.5 * m.dt;
        let m_head_t = m.m_head + h * m.c_head;
        let frame = FrameLanes::new(&m.frame);
        NonlinearCoefficients {
            frame,
            dt: m.dt,
            half_dt: h,
            half_dt2: h * m.dt,
            working_angle: m.frame.working_angle,
            m_head: m.m_head,
            k_head: m.k_head,
            c_head: m.c_head,
            head_static_force: m.head_static_force,
            c_head_h: m.c_head * h,
            inv_m_head_t: 1.0 / m_head_t,
            c_head_h_over_m_head_t: m.c_head * h / m_head_t,
            d_per_k: m.c_head * h * m.m_head / m_head_t,
            static_force: m.static_force,
            k0: m.k0,
            lambda: m.catenary.lambda,
            profile: m.catenary.profile,
            z_head_static: m.z_head_static,
            // z_G(α0) from the lanes' own kinematics, so that u_F = 0 exactly at rest.
            z_g0: step_terms(&frame, m.frame.working_angle).z_g,
            chi: if m.full_base_excitation { 1.0 } else { 0.0 },
            base: BaseMotion::new(&params.track, &m.bogie, m.dt, m.speed),
        }
    }
}

/// The state of the paper scheme (as [`super::nonlinear::NonlinearState`]), per lane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct LaneState<T> {
    /// α (rad), α̇ (rad/s), α̈ (rad/s²).
    pub alpha: T,
    pub alpha_dot: T,
    pub alpha_ddot: T,
    /// u_F = z_G(α) − z_G(α0), m.
    pub u_frame: T,
    /// u_H = z_H − z_H,s (m) and its rates.
    pub u_head: T,
    pub v_head: T,
    pub a_head: T,
    /// y_b (m) and its rates.
    pub y_bogie: T,
    pub v_bogie: T,
    pub a_bogie: T,
}

/// The nonlinear model as a [`Stepper`] on `T`: one instance per lane.
#[derive(Debug, Clone)]
pub struct NonlinearLanes<T> {
    /// The per-lane constants.
    pub c: NonlinearCoefficients<T>,
    /// Terms of the FE profile evaluated: the most any lane needs.
    profile_terms: usize,
    /// Per lane: half a plate in beam cycles, or `None` without plates.
    half_plates: Vec<Option<f64>>,
    /// Whether any lane may be on a finger plate in the current chunk.
    plates_active: bool,
    /// z_H,s and z_F,s per lane, m.
    statics: Positions<T>,
}

impl<T: LaneBundle> NonlinearLanes<T> {
    /// The stepper of `params`, one instance per lane (`T::WIDTH` of them); fails where a
    /// frame cannot be built ([`NonlinearModel::new`]).
    pub fn new(built: &[&BuiltModel]) -> Result<Self, FrameError> {
        let models = built
            .iter()
            .map(|m| NonlinearModel::new(m))
            .collect::<Result<Vec<_>, _>>()?;
        let params: Vec<&Params> = built.iter().map(|m| m.params()).collect();
        let parts: Vec<NonlinearCoefficients<f64>> = models
            .iter()
            .zip(&params)
            .map(|(m, p)| NonlinearCoefficients::new(m, p))
            .collect();
        let lane =
            |f: &dyn Fn(&NonlinearModel) -> f64| T::from_fn(|i| <T::Elem>::of(f(&models[i])));
        Ok(NonlinearLanes {
            c: pack(&parts),
            profile_terms: models
                .iter()
                .map(|m| m.catenary.profile_terms)
                .max()
                .unwrap_or(0),
            half_plates: half_plates(&params),
            plates_active: true,
            statics: Positions {
                z_head: lane(&|m| m.z_head_static),
                z_frame: lane(&|m| m.z_frame_static),
            },
        })
    }
}

impl<T: Real> Stepper<T> for NonlinearLanes<T> {
    type State = LaneState<T>;

    fn initial(&self, at: TrackPhase<T>) -> (LaneState<T>, StepOutput<T>) {
        let mut s = LaneState {
            alpha: self.c.working_angle,
            ..LaneState::default()
        };
        let out = accelerations(&self.c, self.profile_terms, self.plates_active, &mut s, at);
        (s, out)
    }

    #[inline(always)]
    fn step(&self, s: &mut LaneState<T>, at: TrackPhase<T>) -> StepOutput<T> {
        let c = &self.c;
        // 1. positions; 2. predicted velocities.
        s.alpha += c.dt * s.alpha_dot + c.half_dt2 * s.alpha_ddot;
        s.u_head += c.dt * s.v_head + c.half_dt2 * s.a_head;
        s.y_bogie += c.dt * s.v_bogie + c.half_dt2 * s.a_bogie;
        s.alpha_dot += c.half_dt * s.alpha_ddot;
        s.v_head += c.half_dt * s.a_head;
        s.v_bogie += c.half_dt * s.a_bogie;
        // 3. accelerations at step n.
        let out = accelerations(c, self.profile_terms, self.plates_active, s, at);
        // 4. trapezoidal velocities.
        s.alpha_dot += c.half_dt * s.alpha_ddot;
        s.v_head += c.half_dt * s.a_head;
        s.v_bogie += c.half_dt * s.a_bogie;
        out
    }

    /// max(|u_H|, |u_F|), NaN once the linkage has failed (α̈ NaN).
    #[inline(always)]
    fn excursion(&self, s: &LaneState<T>) -> T {
        s.u_head.abs().max(s.u_frame.abs()) + T::ZERO * s.alpha_ddot
    }

    fn positions(&self, s: &LaneState<T>) -> Positions<T> {
        Positions {
            z_head: self.statics.z_head + s.u_head,
            z_frame: self.statics.z_frame + s.u_frame,
        }
    }

    fn begin_chunk(&mut self, lanes: &[ChunkSpan]) {
        self.plates_active = plates_may_be_active(lanes, &self.half_plates);
    }
}

/// Sets α̈, ü_H, ÿ_b and u_F from the positions and predicted velocities in `s` (α̈ on entry
/// is α̈_{n−1}, the continuous root's reference); returns F_c (`nonlinear::accelerations`).
#[inline(always)]
fn accelerations<T: Real>(
    c: &NonlinearCoefficients<T>,
    terms: usize,
    plates_active: bool,
    s: &mut LaneState<T>,
    at: TrackPhase<T>,
) -> StepOutput<T> {
    let h = c.half_dt;
    let co = step_terms(&c.frame, s.alpha);
    let k = co.dz_g;
    s.u_frame = co.z_g - c.z_g0;
    // Track excitation and the bogie.
    let (bump, slope) = if plates_active {
        c.base.plates.bump(at.beam_cycles)
    } else {
        (T::ZERO, T::ZERO)
    };
    s.a_bogie = c.base.acceleration_of(bump, slope, s.y_bogie, s.v_bogie);
    let zeta = s.a_bogie;
    // Contact at the explicit head position.
    let variation = profile_variation(c.lambda, &c.profile, terms, at.span_cycles);
    let contact = penalty_contact(
        c.k0,
        variation,
        c.z_head_static,
        c.static_force,
        s.u_head,
        at.gap,
    );
    // Head (Eq. 10): F_h = F_e + D α̈.
    let spring = c.k_head * (s.u_frame - s.u_head) + c.c_head * (k * s.alpha_dot - s.v_head);
    let r_head = spring + contact.excess - c.m_head * zeta;
    let f_e = c.head_static_force + spring - c.c_head_h_over_m_head_t * r_head;
    let d = c.d_per_k * k;
    // Frame: the quadratic in α̈ (Eq. 11), friction linearised about α̃.
    let v = s.alpha_dot;
    let inv_fv = c.frame.inv_friction_velocity;
    let sign = tanh_precise(v * inv_fv);
    let dsign = (T::ONE - sign * sign) * inv_fv;
    let q = co.spring_torque + co.gravity_torque - f_e * k + -(c.chi * zeta) * co.mass_moment;
    let qa = co.f2 * h * h;
    let qb = co.f1 + T::of(2.0) * co.f2 * h * v + (co.f3 + co.f4 * dsign) * h + k * d;
    let qc = co.f2 * v * v + co.f3 * v + co.f4 * sign - q;
    s.alpha_ddot = continuous_root(qa, qb, qc, s.alpha_ddot);
    s.a_head = (r_head + c.c_head_h * k * s.alpha_ddot) * c.inv_m_head_t;
    // A lane whose linkage failed: F_c NaN and no contact, as the reference's failed step.
    let ok = (T::ZERO * s.alpha_ddot).lt(T::ONE);
    StepOutput {
        contact_force: T::select(ok, contact.force, T::of(f64::NAN)),
        in_contact: T::and(contact.in_contact, ok),
        rail_uplift: T::select(ok, contact.deflection, T::of(f64::NAN)),
        support_uplift: T::of(NO_SUPPORT),
    }
}

/// [`super::nonlinear::continuous_root`] by selects: of the roots of `a x² + b x + c`, the one
/// closest to `previous`; −c/b where |a c| ≤ 1e-16 b² or there is no real root.
#[inline(always)]
pub fn continuous_root<T: Real>(a: T, b: T, c: T, previous: T) -> T {
    let linear = -c / b;
    let disc = b * b - T::of(4.0) * a * c;
    let sgn_b = T::select(b.lt(T::ZERO), -T::ONE, T::ONE);
    let q = T::of(-0.5) * (b + sgn_b * disc.sqrt());
    let (r1, r2) = (q / a, c / q);
    let root = T::select((r1 - previous).abs().lt((r2 - previous).abs()), r1, r2);
    let quadratic = (a * c).abs().gt(T::of(1e-16) * b * b);
    let root = T::select(disc.lt(T::ZERO), linear, root);
    T::select(quadratic, root, linear)
}
