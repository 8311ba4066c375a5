//! A collector chain on the dynamic rail (docs/model.md §6; paper Eq. 14), stepped by Newmark's
//! average acceleration (β = ¼, γ = ½: unconditionally stable, second order, no numerical
//! damping).
//!
//! # Equations (deviations from the static equilibrium)
//!
//! The chain has masses m_1 (head) … m_n, a spring/damper (k_i, c_i) between m_i and m_{i+1} and
//! (k_n, c_n) from m_n to the vehicle; u_i \[m\] are the masses' deviations (+z, towards the rail)
//! from their static positions. With the tridiagonal chain matrices M_c, C_c, K_c:
//!
//! ```text
//! M_c ü + C_c u̇ + K_c u = −e_1 (F_c − F_s) − b ζ(t)
//! q̈_j + 2 ζ_j ω_j q̇_j + ω_j² q_j = φ_j(x_c) F_c                     (j = 1 … modes)
//! F_c = k_c · max(g, 0),
//! g = z_H0 + u_1 − w_g(x_c) − w_b(x_c) − h(x_c) − Σ_j φ_j(x_c) q_j − b(x_c) F_c
//! ```
//!
//! x_c = V t is the contact point, ζ(t) the bogie's lateral acceleration [m/s²] supplied by the
//! caller (b = m_1 e_1 in paper mode, b = (m_1 … m_n) with full base excitation), w_g the rail's
//! static sag, w_b its static displacement by the brackets' installation heights (0 at design
//! height), h the contact face's wear or measured profile (docs/model.md §7; 0 on the ideal line)
//! and b(x_c) the element's bubble compliance in series with the contact spring (see
//! [`crate::model::rail_dynamic`]). z_H0 \[m\] is the head's static position from the rail's design
//! line, where the contact force is F_s (the uplift on m_n, whose spring's reference length is set
//! so: in deviations the constant forces cancel except F_s against F_c). [`head_static_height`]
//! computes it by the definition of docs/model.md §6.
//!
//! # The step
//!
//! Newmark's displacement form makes each step one linear solve of
//! `(B + κ v vᵀ) x = r − κ g₀ v`, with x = (u, q) at t_{n+1}, B = blockdiag(K̂_c, D) (K̂_c the
//! chain's tridiagonal effective stiffness, D the diagonal modal one), v = (e_1, −φ(x_c)),
//! g₀ = z_H0 − w_g(x_c) − w_b(x_c) − h(x_c) and κ = k_c/(1 + k_c b) in contact, 0 out of it.
//! The contact is a rank-1 coupling, solved exactly (Sherman–Morrison): with the free solution y = B⁻¹ r and
//! S = vᵀ B⁻¹ v + b > 0,
//!
//! ```text
//! g_free = g₀ + vᵀ y,   F_c = k_c max(g_free, 0) / (1 + k_c S),   x = y − F_c B⁻¹ v.
//! ```
//!
//! The contact state is consistent within the step without iterating: the gap after the solve is
//! `g_free / (1 + k_c S)`, of the sign of the predicted `g_free` (1 + k_c S > 0), so predicting
//! "in contact" when g_free > 0 and "separated" otherwise never needs a flip, and the step is
//! exact for the penalty spring. Per step: O(modes) for the modal part (diagonal), O(n) for the
//! chain (a pre-factorised tridiagonal LDLᵀ), no allocation.
//!
//! Both parts are solved for the increment x − x_n rather than for x (subtracting B x_n from the
//! right-hand side): the same solution, but its rounding is that of the small increment, not of
//! the 4M/Δt²-dominated total, so that f32 (the GPU's `shaders/coupled.wgsl`) keeps the
//! stiffnesses. The arithmetic is `+ − × ÷` and one
//! `max`, ready to become generic over [`crate::real::Real`].

use crate::model::catenary::positive_part;
use crate::model::rail_dynamic::DynamicRail;
use std::sync::Arc;

mod chain;
mod modal;
mod sections;
mod stepper;
mod train;

use crate::model::chain::{ChainError, ChainSpec, MAX_MASSES as MAX_CHAIN};
pub use chain::{BaseExcitation, NewmarkChainConstants};
pub use modal::{ModalNewmark, ModalState};
pub use sections::SectionRun;
pub use stepper::{CoupledConstants, CoupledRun, CoupledStepper, RailRef};
pub use train::{contact_forces, TrailingRun};

use chain::ChainNewmark;

/// Errors of the coupled model. Each message names the offending field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoupledError {
    /// The chain collector is invalid (its error names the `pantograph.*` key).
    #[error(transparent)]
    Chain(#[from] ChainError),
    /// A scalar input is out of range.
    #[error("invalid coupled-model parameter `{field}` = {value}: {reason}")]
    Invalid {
        /// Field name, e.g. `"contact_stiffness"`.
        field: &'static str,
        /// The rejected value.
        value: f64,
        /// What was expected.
        reason: &'static str,
    },
    /// From the rail (e.g. a statistics window outside it).
    #[error(transparent)]
    Rail(#[from] crate::model::rail_dynamic::DynamicRailError),
}

/// The state of one instance: chain deviations and modal coordinates with their rates.
#[derive(Debug, Clone, PartialEq)]
pub struct CoupledState {
    /// Chain deviations u_i \[m\], velocities [m/s], accelerations [m/s²], head first.
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
    /// The rail's modal coordinates.
    pub rail: ModalState,
}

/// What one step reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput {
    /// F_c \[N\] at the end of the step (0 when separated).
    pub contact_force: f64,
    /// Whether the head presses on the rail.
    pub in_contact: bool,
    /// The rail's displacement w(x_c) at the contact point \[m\] from its design height (+ away
    /// from the collector): its static sag, the brackets' displacement, the modes and the
    /// bubble under F_c.
    pub rail_uplift: f64,
    /// The uplift of the bracket nearest the contact point \[m\]: its displacement from its
    /// static position (the rail at rest under its weight, brackets at their installed heights),
    /// Σ_j φ_j(x_b) q_j.
    pub support_uplift: f64,
}

/// The per-instance coefficients of the coupled step, all in f64.
#[derive(Debug, Clone)]
pub struct CoupledCoefficients {
    modal: Arc<ModalNewmark>,
    chain: ChainNewmark,
    /// k_c, N/m.
    contact_stiffness: f64,
    /// z_H0, m.
    head_static: f64,
    /// The rail's static displacement by its brackets' installation heights, nodal (w, θ) like
    /// the sag ([`DynamicRail::bracket_shape`]); `None` with every bracket at design height.
    bracket_shape: Option<Vec<f64>>,
}

/// The head's static position z_H0 \[m\] from the rail's design line, by the definition of F_s in
/// docs/model.md §6: the contact force in static equilibrium at the rail's mean static height
/// over the window [x0, x1]. The rail's static height under the collector is its sag plus its
/// deflection under F_s, so z_H0 = mean(w_g) + F_s · (mean(c) + 1/k_c), c(x) the reduced rail's
/// static compliance ([`DynamicRail::mean_static_compliance`]). Consequence, tested: with
/// gravity 0 the static contact forces F(x) along the window have the harmonic mean F_s.
pub fn head_static_height(
    rail: &DynamicRail,
    static_force: f64,
    contact_stiffness: f64,
    window: (f64, f64),
) -> Result<f64, CoupledError> {
    let (sag, c) = rail.window_means(window.0, window.1)?;
    Ok(sag + static_force * (c + 1.0 / contact_stiffness))
}

impl CoupledCoefficients {
    /// Coefficients for time step `dt` \[s\], contact stiffness `contact_stiffness` k_c [N/m] and
    /// the head's static position `head_static` z_H0 \[m\] (see [`head_static_height`]).
    pub fn new(
        chain: &ChainSpec,
        base: BaseExcitation,
        rail: Arc<DynamicRail>,
        contact_stiffness: f64,
        dt: f64,
        head_static: f64,
    ) -> Result<Self, CoupledError> {
        let modal = Arc::new(ModalNewmark::new(rail, dt)?);
        Self::with_modal(chain, base, modal, contact_stiffness, head_static)
    }

    /// As [`CoupledCoefficients::new`], sharing the rail's modal Newmark coefficients (one per
    /// rail and time step) between instances; the time step is `modal.dt()`.
    pub fn with_modal(
        chain: &ChainSpec,
        base: BaseExcitation,
        modal: Arc<ModalNewmark>,
        contact_stiffness: f64,
        head_static: f64,
    ) -> Result<Self, CoupledError> {
        if !(contact_stiffness.is_finite() && contact_stiffness > 0.0) {
            return Err(CoupledError::Invalid {
                field: "contact_stiffness",
                value: contact_stiffness,
                reason: "must be positive and finite (N/m)",
            });
        }
        if !head_static.is_finite() {
            return Err(CoupledError::Invalid {
                field: "head_static",
                value: head_static,
                reason: "must be finite (m)",
            });
        }
        let chain = ChainNewmark::new(chain, base, modal.dt())?;
        Ok(CoupledCoefficients {
            modal,
            chain,
            contact_stiffness,
            head_static,
            bracket_shape: None,
        })
    }

    /// These coefficients with the brackets at installation heights `heights` (m, one per
    /// bracket, + away from the collector): the rail's static shape follows them
    /// ([`DynamicRail::bracket_shape`]). The head's static position z_H0 stays that of the
    /// design heights.
    pub fn with_bracket_heights(mut self, heights: &[f64]) -> Result<Self, CoupledError> {
        self.bracket_shape = Some(self.modal.rail().bracket_shape(heights)?);
        Ok(self)
    }

    /// The rail's static height at the contact, element e at ξ with its shape functions `n`, m:
    /// its sag and the brackets' displacement.
    #[inline]
    fn static_height(&self, e: usize, xi: f64, n: &[f64; 4]) -> f64 {
        self.static_height_with(self.bracket_shape.as_deref(), e, xi, n)
    }

    /// As [`Self::static_height`], with the brackets' displacement `shape` (`None`: design
    /// heights) in place of these coefficients' own.
    #[inline]
    fn static_height_with(&self, shape: Option<&[f64]>, e: usize, xi: f64, n: &[f64; 4]) -> f64 {
        let rail = self.modal.rail();
        match shape {
            None => rail.static_sag_with(e, xi, n),
            Some(shape) => rail.static_sag_with(e, xi, n) + rail.nodal_with(shape, e, n),
        }
    }

    /// The rail's modal Newmark coefficients (shareable, see [`CoupledCoefficients::with_modal`]).
    pub fn modal(&self) -> &Arc<ModalNewmark> {
        &self.modal
    }

    /// The rail.
    pub fn rail(&self) -> &Arc<DynamicRail> {
        self.modal.rail()
    }

    /// The time step, s.
    pub fn dt(&self) -> f64 {
        self.modal.dt()
    }

    /// The rail's static displacement by its brackets' installation heights, nodal (w, θ) laid
    /// out like the sag, m; `None` with every bracket at design height.
    pub fn bracket_shape(&self) -> Option<&[f64]> {
        self.bracket_shape.as_deref()
    }

    /// z_H0, m.
    pub fn head_static(&self) -> f64 {
        self.head_static
    }

    /// Number of chain masses.
    pub fn chain_len(&self) -> usize {
        self.chain.len()
    }

    /// The static equilibrium with the contact at `x_c` \[m\] (velocities 0; accelerations those of
    /// the base excitation `zeta` [m/s²] at this instant), and its contact force, with the
    /// contact face `face` \[m\] away from its design position there (0 on the ideal line). The
    /// rail's deflection under the contact is the reduced model's static one.
    pub fn initial(&self, x_c: f64, zeta: f64, face: f64) -> (CoupledState, StepOutput) {
        let rail = self.modal.rail();
        let (e, xi) = rail.shape_at(x_c);
        let n = rail.shape_functions(xi);
        let block = rail.element_modes(e);
        let mut c_rail = rail.bubble_at(xi);
        for (b, w) in block.chunks_exact(4).zip(rail.omegas()) {
            let p = n[0] * b[0] + n[1] * b[1] + n[2] * b[2] + n[3] * b[3];
            c_rail += p * p / (w * w);
        }
        let s0 = self.chain.static_head_compliance();
        let f_s = self.chain.static_force();
        let static_height = self.static_height(e, xi, &n);
        let g_free = self.head_static - static_height - face + f_s * s0;
        let kc = self.contact_stiffness;
        let force = kc * positive_part(g_free) / (1.0 + kc * (s0 + c_rail));
        let bracket = rail.nearest_bracket(x_c);
        let at_bracket = rail.bracket_modes(bracket);
        let mut support = 0.0;
        let mut rail_state = ModalState::rest(rail.modes());
        for (((q, b), w), pb) in rail_state
            .q
            .iter_mut()
            .zip(block.chunks_exact(4))
            .zip(rail.omegas())
            .zip(at_bracket)
        {
            let p = n[0] * b[0] + n[1] * b[1] + n[2] * b[2] + n[3] * b[3];
            *q = p * force / (w * w);
            support += pb * *q;
        }
        let (u, a) = self.chain.static_state(force, zeta);
        let state = CoupledState {
            v: vec![0.0; u.len()],
            u,
            a,
            rail: rail_state,
        };
        let out = StepOutput {
            contact_force: force,
            in_contact: g_free > 0.0,
            rail_uplift: static_height + force * c_rail,
            support_uplift: support,
        };
        (state, out)
    }

    /// One Newmark step to t_{n+1}: `x_c` \[m\] is the contact point, `zeta` [m/s²] the base
    /// acceleration and `face` \[m\] the contact face's irregularity h(x_c) at t_{n+1} (0 on the
    /// ideal line). Allocation-free, O(modes + n).
    pub fn step(&self, s: &mut CoupledState, x_c: f64, zeta: f64, face: f64) -> StepOutput {
        self.step_on(s, x_c, zeta, face, self.bracket_shape.as_deref())
    }

    /// As [`Self::step`], on a rail whose brackets displace it by `shape` (`None`: design
    /// heights): one of a line's sections.
    #[inline]
    fn step_on(
        &self,
        s: &mut CoupledState,
        x_c: f64,
        zeta: f64,
        face: f64,
        shape: Option<&[f64]>,
    ) -> StepOutput {
        let rail = self.modal.rail();
        let (e, xi) = rail.shape_at(x_c);
        let n = rail.shape_functions(xi);
        let bracket = rail.nearest_bracket(x_c);
        let predicted = self.modal.predict(&s.rail, e, &n, bracket);
        let (phi_y, s_rail) = (predicted.phi_y, predicted.compliance);
        let mut delta = [0.0; MAX_CHAIN];
        let s_chain = self.chain.predict(&s.u, &s.v, &s.a, zeta, &mut delta);
        let static_height = self.static_height_with(shape, e, xi, &n);
        let g_free = self.head_static - static_height - face + (s.u[0] + delta[0]) - phi_y;
        let kc = self.contact_stiffness;
        let bubble = rail.bubble_at(xi);
        let total = s_chain + s_rail + bubble;
        let force = kc * positive_part(g_free) / (1.0 + kc * total);
        self.chain
            .correct(&mut s.u, &mut s.v, &mut s.a, &delta, force);
        self.modal.correct(&mut s.rail, e, &n, force);
        // Σ φ q after the step is Σ φ y + F Σ φ φ C (the corrector's increment), at the contact
        // point and at the bracket.
        StepOutput {
            contact_force: force,
            in_contact: g_free > 0.0,
            rail_uplift: static_height + force.mul_add(s_rail + bubble, phi_y),
            support_uplift: force.mul_add(predicted.bracket_coupling, predicted.bracket_y),
        }
    }

    /// The rail's total position w_g(x) + w_b(x) + Σ φ_j(x) q_j \[m\] at x in state `s` (w_b the
    /// brackets' static displacement).
    pub fn rail_position(&self, s: &CoupledState, x: f64) -> f64 {
        let rail = self.modal.rail();
        let (e, xi) = rail.shape_at(x);
        self.static_height(e, xi, &rail.shape_functions(xi)) + self.modal.deflection(&s.rail, x)
    }
}
