//! The paper's time stepping of the nonlinear collector: the multibody frame in α
//! ([`crate::model::frame`]) carrying the head, against the rigid catenary (docs/model.md
//! §8; the seed's Eq. 7–11), and a classical RK4 reference on the same ODE.
//!
//! # The equations
//!
//! The state is the lift angle α, the head deviation u_H = z_H − z_H,s from its static
//! penetration z_H,s = F_s / K0, and (used by the dynamic bogie only) the bogie's lateral
//! displacement y_b. With k = z_G'(α) and u_F = z_G(α) − z_G(α0) (the frame displacement at G):
//!
//! ```text
//! F_h   = F_h,s + K_H (u_F − u_H) + C_H (k α̇ − u̇_H)                   head suspension on the frame
//! M_H ü_H = F_h − F_c − M_H ζ + M_H g_z                                  (paper Eq. 1)
//! f1 α̈ + f2 α̇² + f3 α̇ + f4 s(α̇) = M_α + g_z Σ m_i z_Qi' − F_h k − χ ζ Σ m_i z_Qi'   (Eq. 5)
//! ```
//!
//! F_h,s = F_s − M_H g_z is the static head force (F_s with the default g_z = 0), and the frame's
//! spring preload is calibrated to it ([`FrameParams::calibrate_preload`]) when the model is
//! built, so the collector at rest at α0 with u_H = 0 is exactly in equilibrium with F_c = F_s.
//! The contact is [`penalty_contact`] with K(x) from [`Catenary::variation`], the finger plates
//! [`FingerPlates::bump`], ζ the bogie's acceleration ([`Bogie::zeta_paper`], or ÿ_b for the
//! dynamic bogie), all as in the linear step. χ = 0 in paper mode (ζ acts on the head only);
//! `simulation.full_base_excitation` sets χ = 1, which loads every frame body with −m_i ζ
//! ([`crate::model::frame::FrameCoefficients::base_excitation_force`]). The linearised frame's
//! load is then −m_excitation ζ ([`LinearFrame::m_excitation`]), not −M_F ζ: the linear model
//! loads its frame with −M_exc ζ, M_exc = `pantograph.frame_excitation_mass`, and agrees with
//! this one when M_exc is the linearised value (as in the default collector).
//!
//! # The paper scheme (Eq. 7–11)
//!
//! From step n − 1 to n, with h = ½ Δt:
//!
//! 1. positions explicitly: α_n = α + Δt α̇ + h Δt α̈, likewise u_H and y_b;
//! 2. predicted velocities α̃ = α̇_{n−1} + h α̈_{n−1}, ũ_H, ṽ_b;
//! 3. the accelerations of step n, with the trapezoidal velocities α̇_n = α̃ + h α̈_n,
//!    u̇_H,n = ũ_H + h ü_H,n substituted in every velocity term:
//!    - the head equation is implicit in C_H (Eq. 10): (M_H + h C_H) ü_H = R_H + C_H h k α̈, with
//!      R_H the head's force at the predicted velocities; so F_h = F_e + D α̈ with
//!      F_e = F_h(α̃, ũ_H) − C_H h R_H / (M_H + h C_H) and D = C_H h M_H k / (M_H + h C_H);
//!    - putting F_h and α̇_n into the frame equation, the f2 α̇² term makes it a quadratic in α̈_n
//!      (Eq. 11): A α̈² + B α̈ + C = 0 with
//!      `A = f2 h²`, `B = f1 + 2 f2 h α̃ + (f3 + f4 s'(α̃)) h + k D`,
//!      `C = f2 α̃² + f3 α̃ + f4 s(α̃) − Q(α_n; F_e) − χ Q_b(α_n; ζ)`;
//!    - dry friction s(α̇) = tanh(α̇ / v_ε) is linearised about the predicted velocity,
//!      s(α̇_n) ≈ s(α̃) + s'(α̃) h α̈_n, as in the linear step (its tangent joins B);
//!    - the root is chosen by [`continuous_root`]: of the two, the one closest to α̈_{n−1} (the
//!      other is a spurious one near −B/A, of order f1 / (f2 h²), far away); when A C is
//!      negligible against B² the linear solution −C/B is used;
//!    - then ü_H from the head equation, and ÿ_b (implicit in C_b for the dynamic bogie);
//! 4. velocities by the trapezoid: α̇_n = α̃ + h α̈_n, u̇_H = ũ_H + h ü_H, v_b likewise.
//!
//! f1…f4, z_G and z_G' are evaluated at α_n, which the explicit position step makes known: the
//! equation of motion then holds exactly at t_n with the trapezoidal velocities, and the scheme
//! is second order (the paper's printed coefficients use α_{n−1}, which would make it first
//! order). The step at n = 0 is evaluated like every other, from the state at rest with zero
//! predicted velocities, as in the linear step.
//!
//! # The reference
//!
//! [`rk4_step`] integrates the same ODE, state (α, α̇, u_H, u̇_H, y_b, ẏ_b), with classical RK4,
//! the friction unlinearised and the excitation evaluated at each stage's time. It is for tests.
//!
//! [`FrameParams::calibrate_preload`]: crate::model::frame::FrameParams::calibrate_preload

use super::stepper::{Positions, StepOutput, Stepper, TrackPhase, NO_SUPPORT};
use crate::model::catenary::{penalty_contact, Catenary};
use crate::model::frame::{FrameCoefficients, FrameError, FrameParams, LinearFrame};
use crate::model::track::{Bogie, FingerPlates};
use crate::model::BuiltModel;
use crate::params::Params;

/// The per-instance constants of the nonlinear model, derived once from [`Params`].
#[derive(Debug, Clone, PartialEq)]
pub struct NonlinearModel {
    /// The frame, its spring preload calibrated to the static head force.
    pub frame: FrameParams,
    /// Its linearisation at α0 (docs/model.md §5, paper Eq. 6).
    pub linear: LinearFrame,
    /// Δt, s.
    pub dt: f64,
    /// M_H (kg), K_H (N/m), C_H (N·s/m).
    pub m_head: f64,
    pub k_head: f64,
    pub c_head: f64,
    /// F_s, N.
    pub static_force: f64,
    /// F_h,s = F_s − M_H g_z, the static head force on the frame, N.
    pub head_static_force: f64,
    /// g_z of the frame's plane, m/s² (0 by default).
    pub gravity_z: f64,
    /// K0 (N/m) of the rail and its stiffness law.
    pub k0: f64,
    pub catenary: Catenary,
    /// z_H,s = F_s / K0, m.
    pub z_head_static: f64,
    /// z_F,s = z_H,s + F_h,s / K_H, m: the frame (G) at rest, measured like z_H.
    pub z_frame_static: f64,
    /// z_G(α0), m, in the frame's own coordinates.
    pub z_g0: f64,
    /// Whether ζ loads the frame bodies too (χ = 1).
    pub full_base_excitation: bool,
    /// V, m/s.
    pub speed: f64,
    /// L (m) and L_b (m), for the track phases at a time.
    pub span: f64,
    pub beam_length: f64,
    pub plates: FingerPlates<f64>,
    pub bogie: Bogie,
}

impl NonlinearModel {
    /// The model of `params`: the frame of `params.frame`, calibrated for F_s − M_H g_z.
    ///
    /// Fails where the frame cannot be evaluated or calibrated at its working angle (a
    /// validated [`Params`] has been checked for that).
    pub fn new(model: &BuiltModel) -> Result<Self, FrameError> {
        let params: &Params = model;
        let p = &params.pantograph;
        let mut frame = params.frame.clone();
        let head_static_force = p.static_force - p.m_head * frame.gravity_z;
        frame.calibrate_preload(head_static_force)?;
        let linear = frame.linearize(head_static_force)?;
        let catenary = *model.catenary();
        let z_head_static = p.static_force / catenary.k0;
        Ok(NonlinearModel {
            gravity_z: frame.gravity_z,
            z_g0: linear.z_g0,
            frame,
            linear,
            dt: params.simulation.dt,
            m_head: p.m_head,
            k_head: p.k_head,
            c_head: p.c_head,
            static_force: p.static_force,
            head_static_force,
            k0: catenary.k0,
            catenary,
            z_head_static,
            z_frame_static: z_head_static + head_static_force / p.k_head,
            full_base_excitation: params.simulation.full_base_excitation,
            speed: params.simulation.speed_mps(),
            span: params.catenary.span,
            beam_length: params.track.beam_length,
            plates: FingerPlates::new(&params.track),
            bogie: Bogie::new(&params.bogie),
        })
    }

    /// The track phases at time `t` (s): x / L and x / L_b with x = V t, on the ideal line (the
    /// RK4 reference has no irregularity).
    pub fn phase_at(&self, t: f64) -> TrackPhase<f64> {
        let x = self.speed * t;
        TrackPhase {
            span_cycles: x / self.span,
            beam_cycles: x / self.beam_length,
            gap: 0.0,
        }
    }

    /// The finger-plate bump Z_b (m) and its rate Ż_b = V dZ_b/dx (m/s) at `at`.
    #[inline]
    fn bump(&self, at: TrackPhase<f64>) -> (f64, f64) {
        let (z, slope) = self.plates.bump(at.beam_cycles);
        (z, self.speed * slope)
    }

    /// The contact of the head at deviation u_H: F_c (N), whether in contact, F_s − F_c formed
    /// from the deviation (as the linear step does: exactly 0 at rest) and the deflection (m).
    #[inline]
    fn contact(&self, at: TrackPhase<f64>, u_head: f64) -> crate::model::catenary::Contact<f64> {
        let variation = self.catenary.variation(at.span_cycles);
        penalty_contact(
            self.k0,
            variation,
            self.z_head_static,
            self.static_force,
            u_head,
            at.gap,
        )
    }

    /// χ ζ: the bogie acceleration felt by the frame bodies.
    #[inline]
    fn frame_zeta(&self, zeta: f64) -> f64 {
        if self.full_base_excitation {
            zeta
        } else {
            0.0
        }
    }

    /// The linear model's parameters derived from this frame: `params` with the `[pantograph]`
    /// frame keys (m_frame, k_frame, c_frame, friction_frame, friction_velocity,
    /// frame_excitation_mass) replaced by the linearisation. `--model linear` with these
    /// describes the same collector.
    pub fn linearized_params(&self, params: &Params) -> Params {
        let mut out = params.clone();
        let p = &mut out.pantograph;
        p.m_frame = self.linear.m_frame;
        p.k_frame = self.linear.k_frame;
        p.c_frame = self.linear.c_frame;
        p.friction_frame = self.linear.friction_frame;
        p.friction_velocity = self.linear.friction_velocity;
        p.frame_excitation_mass = self.linear.m_excitation;
        out
    }
}

/// The state of the paper scheme at one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NonlinearState {
    /// α (rad), α̇ (rad/s), α̈ (rad/s²).
    pub alpha: f64,
    pub alpha_dot: f64,
    pub alpha_ddot: f64,
    /// u_F = z_G(α) − z_G(α0), m (set by each step).
    pub u_frame: f64,
    /// u_H = z_H − z_H,s (m) and its rates.
    pub u_head: f64,
    pub v_head: f64,
    pub a_head: f64,
    /// Bogie lateral displacement y_b (m) and rates (the dynamic bogie's state; in paper mode
    /// ÿ_b = ζ is integrated but feeds nothing back).
    pub y_bogie: f64,
    pub v_bogie: f64,
    pub a_bogie: f64,
}

/// What one step returns for statistics and output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonlinearOutput {
    /// F_c, N.
    pub contact_force: f64,
    /// Whether the head touches the rail.
    pub in_contact: bool,
    /// The stiffness rail's deflection F_c / K(x) at the contact point, m.
    pub rail_uplift: f64,
}

/// The root of `a x² + b x + c = 0` continuous with `previous`: of the two real roots the one
/// closest to `previous` (the paper's "continuous root").
///
/// When |a c| ≤ 1e-16 b² the quadratic's small root is −c/b to rounding and the other is
/// beyond any physical value: −c/b is returned (this covers a = 0). Without real roots (which a
/// stable Δt does not meet) the linear solution −c/b is returned too.
pub fn continuous_root(a: f64, b: f64, c: f64, previous: f64) -> f64 {
    let linear = -c / b;
    if (a * c).abs() <= 1e-16 * b * b {
        return linear;
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return linear;
    }
    // Stable pair: q = −½ (b + sgn(b) √disc), roots q/a and c/q.
    let q = -0.5 * (b + b.signum() * disc.sqrt());
    let (r1, r2) = (q / a, c / q);
    if (r1 - previous).abs() < (r2 - previous).abs() {
        r1
    } else {
        r2
    }
}

/// The collector at rest at the working height (α0, u_H = 0, velocities zero) and the outputs
/// of step 0, its accelerations computed like every step's (zero predicted velocities).
pub fn initial_state(
    m: &NonlinearModel,
    at: TrackPhase<f64>,
) -> Result<(NonlinearState, NonlinearOutput), FrameError> {
    let mut s = NonlinearState {
        alpha: m.frame.working_angle,
        ..NonlinearState::default()
    };
    let out = accelerations(m, &mut s, at)?;
    Ok((s, out))
}

/// A scheme state from an ODE state at time `t`, with the exact accelerations of the ODE (for
/// starting the paper scheme from a displaced state, as the tests do).
pub fn state_from_ode(
    m: &NonlinearModel,
    y: &OdeState,
    t: f64,
) -> Result<(NonlinearState, NonlinearOutput), FrameError> {
    let (d, f_c) = derivatives(m, y, m.phase_at(t))?;
    let s = NonlinearState {
        alpha: y.alpha,
        alpha_dot: y.alpha_dot,
        alpha_ddot: d.alpha_dot,
        u_frame: m.frame.kinematics(y.alpha)?.z_g - m.z_g0,
        u_head: y.u_head,
        v_head: y.v_head,
        a_head: d.v_head,
        y_bogie: y.y_bogie,
        v_bogie: y.v_bogie,
        a_bogie: d.v_bogie,
    };
    Ok((
        s,
        NonlinearOutput {
            contact_force: f_c,
            in_contact: m.z_head_static + y.u_head > 0.0,
            rail_uplift: crate::model::catenary::positive_part(m.z_head_static + y.u_head),
        },
    ))
}

/// Advances `s` from step n − 1 to step n at track position `at` (that of step n).
///
/// Fails where α_n leaves the range in which the linkage closes; `s` is then partly updated.
pub fn step(
    m: &NonlinearModel,
    s: &mut NonlinearState,
    at: TrackPhase<f64>,
) -> Result<NonlinearOutput, FrameError> {
    let dt = m.dt;
    let half_dt = 0.5 * dt;
    let half_dt2 = half_dt * dt;
    // 1. positions; 2. predicted velocities.
    s.alpha += dt * s.alpha_dot + half_dt2 * s.alpha_ddot;
    s.u_head += dt * s.v_head + half_dt2 * s.a_head;
    s.y_bogie += dt * s.v_bogie + half_dt2 * s.a_bogie;
    s.alpha_dot += half_dt * s.alpha_ddot;
    s.v_head += half_dt * s.a_head;
    s.v_bogie += half_dt * s.a_bogie;
    // 3. accelerations at step n.
    let out = accelerations(m, s, at)?;
    // 4. trapezoidal velocities.
    s.alpha_dot += half_dt * s.alpha_ddot;
    s.v_head += half_dt * s.a_head;
    s.v_bogie += half_dt * s.a_bogie;
    Ok(out)
}

/// Sets s.*_ddot / s.a_* from the positions and predicted velocities in `s` (s.alpha_ddot on
/// entry is α̈_{n−1}, the reference of the continuous root); returns F_c.
fn accelerations(
    m: &NonlinearModel,
    s: &mut NonlinearState,
    at: TrackPhase<f64>,
) -> Result<NonlinearOutput, FrameError> {
    let h = 0.5 * m.dt;
    let co: FrameCoefficients = m.frame.coefficients(s.alpha)?;
    let k = co.dz_g;
    s.u_frame = co.z_g - m.z_g0;
    // Track excitation and the bogie (implicit in C_b when dynamic, as in the linear step).
    let (bump, bump_rate) = m.bump(at);
    s.a_bogie = if m.bogie.dynamic {
        m.bogie.zeta_paper(bump - s.y_bogie, bump_rate - s.v_bogie)
            / (1.0 + h * m.bogie.damping / m.bogie.mass)
    } else {
        m.bogie.zeta_paper(bump, bump_rate)
    };
    let zeta = s.a_bogie;
    // Contact at the explicit head position.
    let contact = m.contact(at, s.u_head);
    // Head: (M_H + h C_H) ü = R_H + C_H h k α̈ (Eq. 10).
    let spring = m.k_head * (s.u_frame - s.u_head) + m.c_head * (k * s.alpha_dot - s.v_head);
    let r_head = spring + contact.excess - m.m_head * zeta;
    let m_head_t = m.m_head + h * m.c_head;
    // F_h = F_e + D α̈.
    let f_e = m.head_static_force + spring - m.c_head * h * r_head / m_head_t;
    let d = m.c_head * h * m.m_head * k / m_head_t;
    // Frame: the quadratic in α̈ (Eq. 11), friction linearised about α̃.
    let v = s.alpha_dot;
    let sign = (v / co.friction_velocity).tanh();
    let dsign = (1.0 - sign * sign) / co.friction_velocity;
    let q = co.generalized_force(f_e) + co.base_excitation_force(m.frame_zeta(zeta));
    let qa = co.f2 * h * h;
    let qb = co.f1 + 2.0 * co.f2 * h * v + (co.f3 + co.f4 * dsign) * h + k * d;
    let qc = co.f2 * v * v + co.f3 * v + co.f4 * sign - q;
    s.alpha_ddot = continuous_root(qa, qb, qc, s.alpha_ddot);
    s.a_head = (r_head + m.c_head * h * k * s.alpha_ddot) / m_head_t;
    Ok(NonlinearOutput {
        contact_force: contact.force,
        in_contact: contact.in_contact,
        rail_uplift: contact.deflection,
    })
}

/// The nonlinear model as a scalar f64 [`Stepper`]: the paper scheme of [`step`]. A linkage
/// that leaves the range where it closes makes the state and F_c NaN (the time loop then marks
/// the run diverged) instead of an error.
impl Stepper<f64> for NonlinearModel {
    type State = NonlinearState;

    fn initial(&self, at: TrackPhase<f64>) -> (NonlinearState, StepOutput<f64>) {
        match initial_state(self, at) {
            Ok((s, out)) => (s, output(out)),
            Err(_) => (NonlinearState::failed(), failed_output()),
        }
    }

    fn step(&self, s: &mut NonlinearState, at: TrackPhase<f64>) -> StepOutput<f64> {
        if s.alpha.is_nan() {
            return failed_output();
        }
        match step(self, s, at) {
            Ok(out) => output(out),
            Err(_) => {
                *s = NonlinearState::failed();
                failed_output()
            }
        }
    }

    fn excursion(&self, s: &NonlinearState) -> f64 {
        s.u_head.abs().max(s.u_frame.abs())
    }

    fn positions(&self, s: &NonlinearState) -> Positions<f64> {
        Positions {
            z_head: self.z_head_static + s.u_head,
            z_frame: self.z_frame_static + s.u_frame,
        }
    }
}

impl NonlinearState {
    /// The state of a failed linkage: every value NaN.
    fn failed() -> Self {
        NonlinearState {
            alpha: f64::NAN,
            alpha_dot: f64::NAN,
            alpha_ddot: f64::NAN,
            u_frame: f64::NAN,
            u_head: f64::NAN,
            v_head: f64::NAN,
            a_head: f64::NAN,
            y_bogie: f64::NAN,
            v_bogie: f64::NAN,
            a_bogie: f64::NAN,
        }
    }
}

fn output(out: NonlinearOutput) -> StepOutput<f64> {
    StepOutput {
        contact_force: out.contact_force,
        in_contact: out.in_contact,
        rail_uplift: out.rail_uplift,
        support_uplift: NO_SUPPORT,
    }
}

fn failed_output() -> StepOutput<f64> {
    StepOutput {
        contact_force: f64::NAN,
        in_contact: false,
        rail_uplift: f64::NAN,
        support_uplift: NO_SUPPORT,
    }
}

/// The state of the first-order ODE the reference integrates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OdeState {
    /// α (rad), α̇ (rad/s).
    pub alpha: f64,
    pub alpha_dot: f64,
    /// u_H (m), u̇_H (m/s).
    pub u_head: f64,
    pub v_head: f64,
    /// y_b (m), ẏ_b (m/s).
    pub y_bogie: f64,
    pub v_bogie: f64,
}

impl OdeState {
    /// The collector at rest at the working height.
    pub fn at_rest(m: &NonlinearModel) -> Self {
        OdeState {
            alpha: m.frame.working_angle,
            ..OdeState::default()
        }
    }

    fn axpy(&self, a: f64, d: &OdeState) -> OdeState {
        OdeState {
            alpha: self.alpha + a * d.alpha,
            alpha_dot: self.alpha_dot + a * d.alpha_dot,
            u_head: self.u_head + a * d.u_head,
            v_head: self.v_head + a * d.v_head,
            y_bogie: self.y_bogie + a * d.y_bogie,
            v_bogie: self.v_bogie + a * d.v_bogie,
        }
    }
}

impl From<&NonlinearState> for OdeState {
    fn from(s: &NonlinearState) -> Self {
        OdeState {
            alpha: s.alpha,
            alpha_dot: s.alpha_dot,
            u_head: s.u_head,
            v_head: s.v_head,
            y_bogie: s.y_bogie,
            v_bogie: s.v_bogie,
        }
    }
}

/// The ODE's right-hand side at `y` and track position `at`, and F_c there.
pub fn derivatives(
    m: &NonlinearModel,
    y: &OdeState,
    at: TrackPhase<f64>,
) -> Result<(OdeState, f64), FrameError> {
    let co = m.frame.coefficients(y.alpha)?;
    let k = co.dz_g;
    let u_frame = co.z_g - m.z_g0;
    let (bump, bump_rate) = m.bump(at);
    let zeta = if m.bogie.dynamic {
        m.bogie.zeta_paper(bump - y.y_bogie, bump_rate - y.v_bogie)
    } else {
        m.bogie.zeta_paper(bump, bump_rate)
    };
    let contact = m.contact(at, y.u_head);
    let spring = m.k_head * (u_frame - y.u_head) + m.c_head * (k * y.alpha_dot - y.v_head);
    let a_head = (spring + contact.excess - m.m_head * zeta) / m.m_head;
    let a_alpha = co.acceleration(
        y.alpha_dot,
        m.head_static_force + spring,
        m.frame_zeta(zeta),
    );
    Ok((
        OdeState {
            alpha: y.alpha_dot,
            alpha_dot: a_alpha,
            u_head: y.v_head,
            v_head: a_head,
            y_bogie: y.v_bogie,
            v_bogie: zeta,
        },
        contact.force,
    ))
}

/// One classical RK4 step of length `dt` from `y` at time `t`; returns the new state and F_c at
/// the start of the step (at `y`, `t`).
pub fn rk4_step(
    m: &NonlinearModel,
    y: &OdeState,
    t: f64,
    dt: f64,
) -> Result<(OdeState, f64), FrameError> {
    let (k1, f_c) = derivatives(m, y, m.phase_at(t))?;
    let (k2, _) = derivatives(m, &y.axpy(0.5 * dt, &k1), m.phase_at(t + 0.5 * dt))?;
    let (k3, _) = derivatives(m, &y.axpy(0.5 * dt, &k2), m.phase_at(t + 0.5 * dt))?;
    let (k4, _) = derivatives(m, &y.axpy(dt, &k3), m.phase_at(t + dt))?;
    let next = y
        .axpy(dt / 6.0, &k1)
        .axpy(dt / 3.0, &k2)
        .axpy(dt / 3.0, &k3)
        .axpy(dt / 6.0, &k4);
    Ok((next, f_c))
}

/// F_c (N) of an ODE state at time `t`.
pub fn contact_force_at(m: &NonlinearModel, y: &OdeState, t: f64) -> f64 {
    m.contact(m.phase_at(t), y.u_head).force
}
