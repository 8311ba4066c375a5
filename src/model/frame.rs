//! The nonlinear pantograph frame: a one-degree-of-freedom planar linkage in the lift angle α
//! (docs/model.md §5; the seed's Fig. 1 and Eq. 2–6).
//!
//! # The linkage
//!
//! Coordinates are those of the pantograph plane: `x` along the track, `z` the working direction
//! (towards the conductor rail, the paper's "vertical"). The base plate is fixed to the bogie; the
//! lower-frame hinge A is the origin. All angles are absolute, measured counter-clockwise from +x,
//! in rad.
//!
//! | body | hinges | angle | rate ratio | centre |
//! | --- | --- | --- | --- | --- |
//! | lower frame (driven) | A (base), C, carries spring eye P | α (A→C) | 1 | Q1 |
//! | upper frame | C, D (knuckle), G | γ (C→D); C→G is at γ + ε | k3 = dγ/dα | Q2 |
//! | connecting rod | B (base), D, carries E | β (B→D) | k2 = dβ/dα | Q3 |
//! | balance bar | E, F | μ (E→F) | k4 = dμ/dα | Q4 |
//! | head seat | G, F | θ (G→F) | k5 = dθ/dα | Q5 |
//!
//! Two closed loops fix everything by α, each solved in closed form as a *dyad* (two links
//! meeting at a joint whose ends are known; the joint is a circle–circle intersection):
//!
//! 1. the main four-bar A–C–D–B: ground AB (angle δ, fixed), crank AC, coupler CD (the short
//!    knuckle extension of the upper frame below the elbow C), follower BD (the connecting rod).
//!    The seed's text calls D "the hinge between connecting rod and the lower frame", but its
//!    angle list (γ the angle of CD, ε between CD and CG) only makes sense with D on the upper
//!    frame, which is the usual single-arm arrangement: the rod pulls the knuckle and opens the
//!    elbow as the lower frame rises. That is the four-bar used here.
//! 2. the head-levelling four-bar D–E–F–G carried by the upper frame (ground DG): the rod's
//!    bracket DE (E on the rod, near D), the balance bar EF running alongside the upper frame,
//!    and the head seat GF. Its proportions are chosen so that dθ/dα = 0 at the working angle: the
//!    head seat stays level to within a fraction of a degree over the working range (the seed's
//!    "balance bar ... keeping the head level"). θ is not held constant by assumption; it is
//!    computed, and its (small) rotation enters the kinetic energy and the hinge terms.
//!
//! The pantograph spring runs from K (a bracket on the base) to P (a horn on the lower frame,
//! near A). `z_G(α)`, the z coordinate of G, is the head-seat position in the working direction;
//! the head suspension (K_H, C_H) sits on the head seat over G and its force acts on the frame
//! at G along z.
//!
//! # The equation of motion (Lagrange, Eq. 2–5)
//!
//! With T = ½ J(α) α̇² and the generalised forces of the virtual work (Eq. 4):
//!
//! ```text
//! f1(α) α̈ + f2(α) α̇² + f3(α) α̇ + f4(α) s(α̇) = Q(α; F_h) + Q_b(α; ζ)
//!
//! f1 = J  = Σ_i m_i |∂r_Qi/∂α|² + I_i ω_i²             (ω_i = ∂φ_i/∂α: 1, k3, k2, k4, k5)
//! f2      = ½ dJ/dα = Σ_i m_i ∂r_Qi/∂α · ∂²r_Qi/∂α² + I_i ω_i ∂ω_i/∂α
//! f3      = Σ_h U_h r_h² + c (dl_KP/dα)²
//! f4      = Σ_h B_h |r_h|
//! Q       = M_α(α) + g_z Σ_i m_i ∂z_Qi/∂α − F_h z_G'(α)   ([`FrameParams::generalized_force`])
//! Q_b     = −ζ Σ_i m_i ∂z_Qi/∂α                            ([`FrameParams::base_excitation_force`])
//! ```
//!
//! `M_α = −dV_spring/dα = −T dl_KP/dα` is the lifting torque of the spring (tension
//! `T = k_s (l_KP − l_0)`), `g_z` the component of gravity along +z, `ζ` the bogie's acceleration
//! along +z (every body feels −m_i ζ in the bogie's frame), `s(v) = tanh(v / v_ε)` the regularised
//! sign, and `F_h = K_H (z_G − z_H) + C_H (ż_G − ż_H)` the head-suspension force: it pushes the
//! head towards the rail and the frame back, hence `−F_h z_G'`. `r_h` are the relative angular
//! rate ratios of the seven hinges (see [`Kinematics::hinge_ratios`]).
//!
//! # Linearisation (Eq. 6)
//!
//! About the static equilibrium α0 (where `Q(α0; F_s) = 0`), with `z = z_G`, `k1 = z_G'(α0)`,
//! `Δz ≈ k1 Δα`, `ż = k1 α̇`, `z̈ = k1 α̈ + z_G'' α̇²` and `F_h = F_s + ΔF_h`, dividing the frame
//! equation by k1 and keeping first-order terms gives the lumped frame of the linear model
//! (`M_F z̈ = F_s − K_F Δz − C_F ż − B_F s(ż) − F_h`), with
//!
//! ```text
//! M_F = f1/k1²,  C_F = f3/k1²,  B_F = f4/|k1|,  v_ε,z = |k1| v_ε,
//! K_F = −(1/k1²) d/dα [M_α + g_z Σ m_i z_Qi' − F_s z_G']  at α0, F_s held constant
//!     = (k_s l'² + T l'' − g_z Σ m_i z_Qi'' + F_s z_G'') / k1²
//! ```
//!
//! (the f2 α̇² term and the z_G'' α̇² term are second order and drop out). The base-excitation
//! load linearises to `−(Σ m_i z_Qi' / k1) ζ`, an "excitation mass" that is not M_F in general:
//! see [`LinearFrame::m_excitation`].

mod linkage;

use linkage::unit;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The frame's parameters are plain input values and live with the others in
/// [`crate::params::frame`]; this module gives them their mechanics.
pub use crate::params::frame::{FrameParams, DEFAULT_STATIC_FORCE};

/// 2-vector in the pantograph plane: `[x, z]`, m.
pub type Vec2 = Vector2<f64>;

/// Why a frame computation failed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FrameError {
    /// The loop cannot close at this α (the circle–circle intersection is empty).
    #[error("the {linkage} loop cannot close at alpha = {alpha} rad")]
    NoClosure {
        /// which loop: "A-C-D-B" or "D-E-F-G"
        linkage: &'static str,
        /// the lift angle, rad
        alpha: f64,
    },
    /// The loop closes but is at a toggle (dead-centre) position: velocity ratios are unbounded.
    #[error("the {linkage} loop is at a toggle position at alpha = {alpha} rad")]
    Toggle {
        /// which loop
        linkage: &'static str,
        /// the lift angle, rad
        alpha: f64,
    },
    /// z_G'(α) = dz_G/dα changes sign (or vanishes) at this α of the working range: the head
    /// would move against the frame's lift there.
    #[error("dz_G/dα changes sign inside the working range (at alpha = {alpha} rad)")]
    SignChange {
        /// the lift angle, rad
        alpha: f64,
    },
    /// α (or another input) is not a finite number.
    #[error("non-finite input: {0}")]
    NotFinite(&'static str),
    /// The parameter set is inconsistent.
    #[error("invalid frame parameters: {0}")]
    Invalid(String),
}

/// Everything the configuration at one α determines: angles, points, their first and second
/// α-derivatives (all in closed form).
///
/// Points are `[x, z]` in m in the base-plate frame; `d*` fields are ∂/∂α (m/rad, rad/rad) and
/// `d2*` fields ∂²/∂α².
#[derive(Debug, Clone, PartialEq)]
pub struct Kinematics {
    /// α, lower frame angle (A→C), rad.
    pub alpha: f64,
    /// β, connecting rod angle (B→D), rad.
    pub beta: f64,
    /// γ, upper frame knuckle angle (C→D), rad; C→G is at γ + ε.
    pub gamma: f64,
    /// δ, base link angle (A→B), rad (constant).
    pub delta: f64,
    /// μ, balance bar angle (E→F), rad.
    pub mu: f64,
    /// θ, head seat angle (G→F), rad.
    pub theta: f64,
    /// k2 = dβ/dα.
    pub k2: f64,
    /// k3 = dγ/dα.
    pub k3: f64,
    /// k4 = dμ/dα.
    pub k4: f64,
    /// k5 = dθ/dα.
    pub k5: f64,
    /// dk2/dα = d²β/dα², 1/rad.
    pub dk2: f64,
    /// dk3/dα, 1/rad.
    pub dk3: f64,
    /// dk4/dα, 1/rad.
    pub dk4: f64,
    /// dk5/dα, 1/rad.
    pub dk5: f64,
    /// Hinge A (origin).
    pub a: Vec2,
    /// Hinge B.
    pub b: Vec2,
    /// Elbow hinge C.
    pub c: Vec2,
    /// Knuckle hinge D.
    pub d: Vec2,
    /// Balance bar/rod hinge E.
    pub e: Vec2,
    /// Balance bar/head seat hinge F.
    pub f: Vec2,
    /// Head seat hinge G.
    pub g: Vec2,
    /// Spring anchor K.
    pub k: Vec2,
    /// Spring eye P.
    pub p: Vec2,
    /// dG/dα, m/rad.
    pub dg: Vec2,
    /// d²G/dα², m/rad².
    pub d2g: Vec2,
    /// Centres Q1…Q5 (lower frame, upper frame, rod, balance bar, head seat).
    pub q: [Vec2; 5],
    /// dQi/dα, m/rad.
    pub dq: [Vec2; 5],
    /// d²Qi/dα², m/rad².
    pub d2q: [Vec2; 5],
    /// ω_i = dφ_i/dα of the five bodies in the order of `q`: 1, k3, k2, k4, k5.
    pub body_rates: [f64; 5],
    /// dω_i/dα: 0, dk3, dk2, dk4, dk5.
    pub body_rate_derivs: [f64; 5],
    /// z_G, head-seat position along z (from the line of A), m.
    pub z_g: f64,
    /// z_G' = dz_G/dα (the paper's k1 at α0), m/rad.
    pub dz_g: f64,
    /// z_G'' = d²z_G/dα², m/rad².
    pub d2z_g: f64,
    /// l_KP, spring length, m.
    pub l_kp: f64,
    /// dl_KP/dα, m/rad.
    pub dl_kp: f64,
    /// d²l_KP/dα², m/rad².
    pub d2l_kp: f64,
}

/// Hinge names in the order of [`Kinematics::hinge_ratios`].
pub const HINGES: [&str; 7] = ["A", "B", "C", "D", "E", "F", "G"];

impl Kinematics {
    /// Relative angular rate ratios r_h = (dφ_one − dφ_other)/dα of hinges A…G:
    /// `[1, k2, k3 − 1, k3 − k2, k4 − k2, k5 − k4, k5 − k3]`.
    ///
    /// The seed writes them `1, k2, 1 + k3, k2 + k3, k2 + k4, k4 + k5, k3 + k5` (Eq. 4), with some
    /// angles measured clockwise; with all angles counter-clockwise, as here, the relative rate is
    /// the difference. Only r_h² and |r_h| enter the equations.
    pub fn hinge_ratios(&self) -> [f64; 7] {
        [
            1.0,
            self.k2,
            self.k3 - 1.0,
            self.k3 - self.k2,
            self.k4 - self.k2,
            self.k5 - self.k4,
            self.k5 - self.k3,
        ]
    }

    /// α-derivatives of [`Self::hinge_ratios`], 1/rad.
    pub fn hinge_ratio_derivs(&self) -> [f64; 7] {
        [
            0.0,
            self.dk2,
            self.dk3,
            self.dk3 - self.dk2,
            self.dk4 - self.dk2,
            self.dk5 - self.dk4,
            self.dk5 - self.dk3,
        ]
    }

    /// The larger of the two loop-closure residuals, m: |C + L_CD u(γ) − B − L_BD u(β)| and
    /// |E + L_EF u(μ) − G − L_GF u(θ)|, recomputed from the angles.
    pub fn closure_residual(&self, p: &FrameParams) -> f64 {
        let r1 = self.c + p.l_cd * unit(self.gamma) - self.b - p.l_bd * unit(self.beta);
        let r2 = self.e + p.l_ef * unit(self.mu) - self.g - p.l_gf * unit(self.theta);
        r1.norm().max(r2.norm())
    }
}

/// The coefficients of the frame equation at one α, plus what the generalised forces need, from
/// one kinematic evaluation.
///
/// The frame equation is
/// `f1 α̈ + f2 α̇² + f3 α̇ + f4 s(α̇) = spring_torque + gravity_torque − F_h dz_g − ζ mass_moment`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameCoefficients {
    /// α, rad.
    pub alpha: f64,
    /// f1 = J(α), effective inertia, kg·m².
    pub f1: f64,
    /// f2 = ½ dJ/dα, kg·m²/rad.
    pub f2: f64,
    /// f3 = Σ U_h r_h² + c l_KP'², N·m·s/rad.
    pub f3: f64,
    /// f4 = Σ B_h |r_h|, N·m.
    pub f4: f64,
    /// z_G, m.
    pub z_g: f64,
    /// z_G' = dz_G/dα, m/rad.
    pub dz_g: f64,
    /// z_G'', m/rad².
    pub d2z_g: f64,
    /// Spring length l_KP, m.
    pub spring_length: f64,
    /// dl_KP/dα, m/rad.
    pub dl_kp: f64,
    /// Spring tension T = k_s (l_KP − l_0), N (positive: pulling).
    pub spring_tension: f64,
    /// M_α = −T dl_KP/dα, the spring's lifting torque, N·m.
    pub spring_torque: f64,
    /// dM_α/dα = −k_s l_KP'² − T l_KP'', N·m/rad.
    pub d_spring_torque: f64,
    /// Σ m_i ∂z_Qi/∂α, kg·m/rad: the generalised "mass moment" of a uniform z acceleration.
    pub mass_moment: f64,
    /// Σ m_i ∂²z_Qi/∂α², kg·m/rad².
    pub d_mass_moment: f64,
    /// g_z · mass_moment, the generalised gravity force, N·m.
    pub gravity_torque: f64,
    /// v_ε of s(α̇), rad/s (copied from the parameters).
    pub friction_velocity: f64,
}

impl FrameCoefficients {
    /// Q(α; F_h) = M_α + g_z Σ m_i z_Qi' − F_h z_G', N·m: the position-dependent right-hand side.
    pub fn generalized_force(&self, f_head: f64) -> f64 {
        self.spring_torque + self.gravity_torque - f_head * self.dz_g
    }

    /// Q_b = −ζ Σ m_i z_Qi', N·m: the bogie's inertial load on every frame body.
    pub fn base_excitation_force(&self, zeta: f64) -> f64 {
        -zeta * self.mass_moment
    }

    /// The dissipative generalised force −f3 α̇ − f4 tanh(α̇ / v_ε), N·m.
    pub fn dissipative_force(&self, alpha_dot: f64) -> f64 {
        -self.f3 * alpha_dot - self.f4 * (alpha_dot / self.friction_velocity).tanh()
    }

    /// α̈ from the frame equation at (α, α̇) for a given head force F_h (N) and bogie
    /// acceleration ζ (m/s²), rad/s².
    pub fn acceleration(&self, alpha_dot: f64, f_head: f64, zeta: f64) -> f64 {
        (self.generalized_force(f_head) + self.base_excitation_force(zeta)
            - self.f2 * alpha_dot * alpha_dot
            + self.dissipative_force(alpha_dot))
            / self.f1
    }
}

/// The frame linearised about its static equilibrium: the equivalent lumped frame at G of the
/// linear 2-DOF model (docs/model.md §5, paper Eq. 6), in the units of the `[pantograph]`
/// section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinearFrame {
    /// M_F = f1/k1², kg.
    pub m_frame: f64,
    /// K_F = −(dQ/dα at constant F_s)/k1², N/m.
    pub k_frame: f64,
    /// C_F = f3/k1², N·s/m.
    pub c_frame: f64,
    /// B_F = f4/|k1|, N.
    pub friction_frame: f64,
    /// v_ε at G, |k1| v_ε(α), m/s (the linear model's `friction_velocity`).
    pub friction_velocity: f64,
    /// k1 = dz_G/dα at α0, m/rad.
    pub k1: f64,
    /// M_exc = Σ m_i z_Qi'(α0)/k1, kg: the base-excitation load on the linearised frame is
    /// −M_exc ζ (the linear model's `pantograph.frame_excitation_mass`). M_F weighs each body by
    /// its velocity ratio squared (an effective mass), M_exc by its velocity ratio (a
    /// participation factor): they differ in general.
    pub m_excitation: f64,
    /// α0, rad.
    pub alpha0: f64,
    /// z_G(α0), m.
    pub z_g0: f64,
    /// The static head force the linearisation was taken at, N.
    pub static_force: f64,
}

impl FrameParams {
    /// The working range (α_min, α_max), rad: the mechanical stops.
    pub fn working_range(&self) -> (f64, f64) {
        (self.alpha_min, self.alpha_max)
    }

    /// Hinge viscous damping U_A…U_G, N·m·s/rad.
    pub fn hinge_damping(&self) -> [f64; 7] {
        [
            self.damping_a,
            self.damping_b,
            self.damping_c,
            self.damping_d,
            self.damping_e,
            self.damping_f,
            self.damping_g,
        ]
    }

    /// Hinge dry friction B_A…B_G, N·m.
    pub fn hinge_friction(&self) -> [f64; 7] {
        [
            self.friction_a,
            self.friction_b,
            self.friction_c,
            self.friction_d,
            self.friction_e,
            self.friction_f,
            self.friction_g,
        ]
    }

    /// Masses m1…m5 (lower frame, upper frame, rod, balance bar, head seat), kg.
    pub fn masses(&self) -> [f64; 5] {
        [
            self.mass_lower,
            self.mass_upper,
            self.mass_rod,
            self.mass_balance,
            self.mass_seat,
        ]
    }

    /// Centroidal inertias I1…I5, kg·m².
    pub fn inertias(&self) -> [f64; 5] {
        [
            self.inertia_lower,
            self.inertia_upper,
            self.inertia_rod,
            self.inertia_balance,
            self.inertia_seat,
        ]
    }

    /// Sets every hinge damping U_h, the spring damper c and every hinge friction B_h to zero
    /// (a conservative frame, for energy checks).
    pub fn without_dissipation(mut self) -> Self {
        self.damping_a = 0.0;
        self.damping_b = 0.0;
        self.damping_c = 0.0;
        self.damping_d = 0.0;
        self.damping_e = 0.0;
        self.damping_f = 0.0;
        self.damping_g = 0.0;
        self.friction_a = 0.0;
        self.friction_b = 0.0;
        self.friction_c = 0.0;
        self.friction_d = 0.0;
        self.friction_e = 0.0;
        self.friction_f = 0.0;
        self.friction_g = 0.0;
        self.spring_damping = 0.0;
        self
    }

    /// The frame-equation coefficients from a kinematic evaluation (no recomputation).
    pub fn coefficients_from(&self, kin: &Kinematics) -> FrameCoefficients {
        let m = self.masses();
        let inertia = self.inertias();
        let (mut f1, mut f2, mut mass_moment, mut d_mass_moment) = (0.0, 0.0, 0.0, 0.0);
        for (i, (&mi, &ii)) in m.iter().zip(inertia.iter()).enumerate() {
            let (dq, d2q) = (kin.dq[i], kin.d2q[i]);
            let w = kin.body_rates[i];
            f1 += mi * dq.norm_squared() + ii * w * w;
            f2 += mi * dq.dot(&d2q) + ii * w * kin.body_rate_derivs[i];
            mass_moment += mi * dq.y;
            d_mass_moment += mi * d2q.y;
        }
        let r = kin.hinge_ratios();
        let u = self.hinge_damping();
        let bh = self.hinge_friction();
        let mut f3 = self.spring_damping * kin.dl_kp * kin.dl_kp;
        let mut f4 = 0.0;
        for ((&rh, &uh), &bf) in r.iter().zip(u.iter()).zip(bh.iter()) {
            f3 += uh * rh * rh;
            f4 += bf * rh.abs();
        }
        let tension = self.spring_stiffness * (kin.l_kp - self.spring_free_length);
        FrameCoefficients {
            alpha: kin.alpha,
            f1,
            f2,
            f3,
            f4,
            z_g: kin.z_g,
            dz_g: kin.dz_g,
            d2z_g: kin.d2z_g,
            spring_length: kin.l_kp,
            dl_kp: kin.dl_kp,
            spring_tension: tension,
            spring_torque: -tension * kin.dl_kp,
            d_spring_torque: -self.spring_stiffness * kin.dl_kp * kin.dl_kp - tension * kin.d2l_kp,
            mass_moment,
            d_mass_moment,
            gravity_torque: self.gravity_z * mass_moment,
            friction_velocity: self.friction_velocity,
        }
    }

    /// f1…f4 and the force terms at α.
    pub fn coefficients(&self, alpha: f64) -> Result<FrameCoefficients, FrameError> {
        Ok(self.coefficients_from(&self.kinematics(alpha)?))
    }

    /// Q(α; F_h) = M_α(α) + g_z Σ m_i z_Qi'(α) − F_h z_G'(α), N·m.
    ///
    /// Sign conventions: α counter-clockwise (increasing α lifts the head, z_G' > 0); Q > 0 drives
    /// α up; F_h > 0 is the head suspension pushing the frame away from the rail. The frame
    /// equation is `f1 α̈ + f2 α̇² + f3 α̇ + f4 s(α̇) = Q(α; F_h) + Q_b(α; ζ)`; the viscous and
    /// friction terms are on the left, so Q does not depend on α̇.
    pub fn generalized_force(&self, alpha: f64, f_head: f64) -> Result<f64, FrameError> {
        Ok(self.coefficients(alpha)?.generalized_force(f_head))
    }

    /// Q_b(α; ζ) = −ζ Σ m_i ∂z_Qi/∂α, N·m: the load of the bogie's acceleration ζ (m/s², along
    /// +z) on every frame body, in the bogie's frame.
    pub fn base_excitation_force(&self, alpha: f64, zeta: f64) -> Result<f64, FrameError> {
        Ok(self.coefficients(alpha)?.base_excitation_force(zeta))
    }

    /// α̈ (rad/s²) of the frame at (α, α̇) under head force F_h (N) and bogie acceleration ζ
    /// (m/s²): the right-hand side of the free frame's first-order system (α, α̇)' = (α̇, α̈).
    pub fn acceleration(
        &self,
        alpha: f64,
        alpha_dot: f64,
        f_head: f64,
        zeta: f64,
    ) -> Result<f64, FrameError> {
        Ok(self
            .coefficients(alpha)?
            .acceleration(alpha_dot, f_head, zeta))
    }

    /// T = ½ J(α) α̇², J.
    pub fn kinetic_energy(&self, alpha: f64, alpha_dot: f64) -> Result<f64, FrameError> {
        Ok(0.5 * self.coefficients(alpha)?.f1 * alpha_dot * alpha_dot)
    }

    /// V_spring = ½ k_s (l_KP − l_0)², J (so that M_α = −dV_spring/dα).
    pub fn spring_energy(&self, alpha: f64) -> Result<f64, FrameError> {
        let ext = self.kinematics(alpha)?.l_kp - self.spring_free_length;
        Ok(0.5 * self.spring_stiffness * ext * ext)
    }

    /// V_gravity = −g_z Σ m_i z_Qi, J (so that g_z Σ m_i z_Qi' = −dV_gravity/dα).
    pub fn gravity_energy(&self, alpha: f64) -> Result<f64, FrameError> {
        let kin = self.kinematics(alpha)?;
        let m = self.masses();
        Ok(-self.gravity_z
            * m.iter()
                .zip(kin.q.iter())
                .map(|(mi, q)| mi * q.y)
                .sum::<f64>())
    }

    /// z_G(α) − z_G(α0), m: the frame (G) displacement from the working height, the z_F of the
    /// head equation up to the constant z_F,s.
    pub fn frame_displacement(&self, alpha: f64) -> Result<f64, FrameError> {
        Ok(self.kinematics(alpha)?.z_g - self.kinematics(self.working_angle)?.z_g)
    }

    /// T(α0), the spring tension at the working angle, N (the preload that holds F_s).
    pub fn spring_preload(&self) -> Result<f64, FrameError> {
        Ok(self.coefficients(self.working_angle)?.spring_tension)
    }

    /// Sets the spring's free length so that the frame at rest at α0 is in equilibrium with the
    /// head force F_h = `static_force` (N): Q(α0; F_s) = 0, i.e.
    /// `T(α0) = (g_z Σ m_i z_Qi' − F_s z_G') / l_KP'` at α0.
    ///
    /// `static_force` is the force of the head suspension on the frame at rest; with gravity along
    /// z and a head of mass M_H it is `F_s − M_H g_z` (the head's own static balance), F_s
    /// otherwise.
    pub fn calibrate_preload(&mut self, static_force: f64) -> Result<(), FrameError> {
        if !static_force.is_finite() {
            return Err(FrameError::NotFinite("static_force"));
        }
        if self.spring_stiffness.is_nan() || self.spring_stiffness <= 0.0 {
            return Err(FrameError::Invalid(
                "spring_stiffness must be > 0 to calibrate".into(),
            ));
        }
        let kin = self.kinematics(self.working_angle)?;
        let co = self.coefficients_from(&kin);
        if kin.dl_kp.abs() < 1e-9 {
            return Err(FrameError::Invalid(
                "the spring has no lever about A at the working angle (dl_KP/dα = 0)".into(),
            ));
        }
        let tension = (co.gravity_torque - static_force * kin.dz_g) / kin.dl_kp;
        self.spring_free_length = kin.l_kp - tension / self.spring_stiffness;
        Ok(())
    }

    /// The lumped linear frame at the static equilibrium α0 (docs/model.md §5, paper Eq. 6), for
    /// the static head force `static_force` (N, as in [`Self::calibrate_preload`]).
    ///
    /// K_F is the α-derivative of Q(α; F_s) at constant F_s, divided by −k1²; with these
    /// definitions the linear model is the exact small-amplitude limit of the nonlinear frame
    /// (see the module docs). The frame should have been calibrated for the same force; if it was
    /// not, the linearisation is still returned, about a point that is not an equilibrium.
    pub fn linearize(&self, static_force: f64) -> Result<LinearFrame, FrameError> {
        let co = self.coefficients(self.working_angle)?;
        let k1 = co.dz_g;
        if k1.abs() < 1e-12 {
            return Err(FrameError::Invalid(
                "dz_G/dα = 0 at the working angle".into(),
            ));
        }
        let dq = co.d_spring_torque + self.gravity_z * co.d_mass_moment - static_force * co.d2z_g;
        Ok(LinearFrame {
            m_frame: co.f1 / (k1 * k1),
            k_frame: -dq / (k1 * k1),
            c_frame: co.f3 / (k1 * k1),
            friction_frame: co.f4 / k1.abs(),
            friction_velocity: k1.abs() * self.friction_velocity,
            k1,
            m_excitation: co.mass_moment / k1,
            alpha0: self.working_angle,
            z_g0: co.z_g,
            static_force,
        })
    }

    /// Checks the parameter set: positive lengths, masses and inertias, non-negative damping and
    /// friction, branches ±1, α_min < α0 < α_max, and that both loops close without a toggle and
    /// z_G' keeps its sign over the working range (checked at 201 points).
    pub fn validate(&self) -> Result<(), FrameError> {
        let bad = |s: &str| Err(FrameError::Invalid(s.to_string()));
        for (name, v) in [
            ("l_ac", self.l_ac),
            ("l_cd", self.l_cd),
            ("l_bd", self.l_bd),
            ("l_cg", self.l_cg),
            ("l_ef", self.l_ef),
            ("l_gf", self.l_gf),
            ("spring_stiffness", self.spring_stiffness),
            ("friction_velocity", self.friction_velocity),
        ] {
            if !v.is_finite() || v <= 0.0 {
                return bad(&format!("{name} must be finite and > 0 (is {v})"));
            }
        }
        for (i, (m, j)) in self.masses().iter().zip(self.inertias()).enumerate() {
            if !m.is_finite() || !j.is_finite() || *m < 0.0 || j < 0.0 {
                return bad(&format!("mass and inertia of body {} must be >= 0", i + 1));
            }
        }
        for v in self
            .hinge_damping()
            .iter()
            .chain(self.hinge_friction().iter())
            .chain(std::iter::once(&self.spring_damping))
        {
            if !v.is_finite() || *v < 0.0 {
                return bad("hinge damping, hinge friction and spring damping must be >= 0");
            }
        }
        if self.branch_rod.abs() != 1 || self.branch_seat.abs() != 1 {
            return bad("branch_rod and branch_seat must be +1 or -1");
        }
        if !(self.alpha_min < self.working_angle && self.working_angle < self.alpha_max) {
            return bad("need alpha_min < working_angle < alpha_max");
        }
        let s0 = self.kinematics(self.working_angle)?.dz_g.signum();
        let n = 200;
        for i in 0..=n {
            let a = self.alpha_min + (self.alpha_max - self.alpha_min) * i as f64 / n as f64;
            let kin = self.kinematics(a)?;
            if kin.dz_g.signum() != s0 || kin.dz_g == 0.0 {
                return Err(FrameError::SignChange { alpha: a });
            }
        }
        if self.coefficients(self.working_angle)?.f1 <= 0.0 {
            return bad("the frame has no inertia");
        }
        Ok(())
    }
}
