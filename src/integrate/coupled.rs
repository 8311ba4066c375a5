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

use super::base_motion::BaseMotion;
use super::stepper::{self as stepping, Positions, Stepper, TrackPhase};
use crate::model::catenary::positive_part;
use crate::model::rail_dynamic::{shared_rail, DynamicRail, DynamicRailSpec};
use crate::model::track::Bogie;
use crate::params::Params;
use crate::real::Reals;
use std::sync::Arc;

mod chain;
mod modal;
mod train;

use crate::model::chain::{ChainError, ChainSpec, MAX_MASSES as MAX_CHAIN};
pub use chain::{BaseExcitation, NewmarkChainConstants};
pub use modal::{ModalNewmark, ModalState};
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
        let rail = self.modal.rail();
        match &self.bracket_shape {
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
        let rail = self.modal.rail();
        let (e, xi) = rail.shape_at(x_c);
        let n = rail.shape_functions(xi);
        let bracket = rail.nearest_bracket(x_c);
        let predicted = self.modal.predict(&s.rail, e, &n, bracket);
        let (phi_y, s_rail) = (predicted.phi_y, predicted.compliance);
        let mut delta = [0.0; MAX_CHAIN];
        let s_chain = self.chain.predict(&s.u, &s.v, &s.a, zeta, &mut delta);
        let static_height = self.static_height(e, xi, &n);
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

/// The coupled model of a parameter set as a [`Stepper`] (f64, one instance): the chain
/// ([`ChainSpec::of`]) on the shared dynamic rail, the contact point at x_c = V t (from the
/// track phase, x / L_b, times L_b), and the bogie's ζ from the finger plates
/// ([`BaseMotion`], the dynamic bogie stepped explicitly as in the other models).
#[derive(Debug, Clone)]
pub struct CoupledStepper {
    c: CoupledCoefficients,
    base: BaseMotion<f64>,
    /// L_b, m.
    beam_length: f64,
    /// z_n,s − z_1,s, m.
    last_offset: f64,
    /// z_i,s − z_1,s of every mass, m ([`ChainSpec::static_offset`]).
    offsets: [f64; MAX_CHAIN],
    /// The collectors behind the leading one; `None` for one collector.
    train: Option<Train>,
}

/// The collectors of a train behind the leading one (docs/model.md §7, a train), the nearest first.
#[derive(Debug, Clone)]
struct Train {
    /// d_i, m behind the leading collector, and d_i / L_b, beams.
    offsets: Vec<f64>,
    beam_offsets: Vec<f64>,
    /// z_H0 of each, m (over its own statistics window).
    head_static: Vec<f64>,
    /// The contact face's irregularity, read at each one's contact point.
    face: Option<crate::model::irregularity::ContactFace>,
}

/// The state of a [`CoupledStepper`]: the coupled state and the bogie's.
#[derive(Debug, Clone)]
pub struct CoupledRun {
    pub coupled: CoupledState,
    /// Bogie lateral displacement y_b (m) and its rates (the dynamic bogie only).
    pub y_bogie: f64,
    pub v_bogie: f64,
    pub a_bogie: f64,
    /// The collectors behind the leading one, the nearest first (empty for one collector), and
    /// their outputs of the last step ([`Stepper::trailing`]).
    pub trailing: Vec<TrailingRun>,
    pub trailing_out: Vec<stepping::StepOutput<f64>>,
    /// A train's mode shapes at its contact points in the current step, the work space of its
    /// step (empty for one collector).
    pub shapes: Vec<f64>,
}

impl CoupledStepper {
    /// The stepper of `p` (`catenary.model = "dynamic"`), built on [`shared_rail`]: instances
    /// on one rail share its reduction. The head's static height z_H0 makes F_s the static
    /// contact force at the rail's mean height over the statistics window in spans
    /// ([`head_static_height`]). `p` must have passed [`crate::model::build()`].
    pub fn of(p: &Params) -> Result<Self, CoupledError> {
        let spec = DynamicRailSpec::of(&p.catenary).map_err(|key| CoupledError::Invalid {
            field: key,
            value: f64::NAN,
            reason: "the dynamic rail needs this key",
        })?;
        let rail = shared_rail(&spec)?;
        let kc = p.catenary.contact_stiffness.unwrap_or(f64::NAN);
        let s = &p.simulation;
        // Collector i's statistics window on its own path, from D − d_i to L − d_i (the train
        // of length D; d = 0 for the leading collector).
        let train_length = p.train.length();
        let window = |behind: f64| {
            (
                s.skip_spans as f64 * spec.span + (train_length - behind),
                (spec.spans as f64 - s.end_skip_spans as f64) * spec.span - behind,
            )
        };
        let chain = ChainSpec::of(&p.pantograph);
        let z0 = head_static_height(&rail, chain.static_force, kc, window(0.0))?;
        let behind = &p.train.pantograph_offsets[1..];
        let train = match behind {
            [] => None,
            _ => Some(Train {
                offsets: behind.to_vec(),
                beam_offsets: behind.iter().map(|d| d / p.track.beam_length).collect(),
                head_static: behind
                    .iter()
                    .map(|&d| head_static_height(&rail, chain.static_force, kc, window(d)))
                    .collect::<Result<_, _>>()?,
                face: crate::model::irregularity::ContactFace::of(p),
            }),
        };
        let base = match (s.full_base_excitation, p.pantograph.model) {
            (false, _) => BaseExcitation::Head,
            // The 2-DOF collector's frame takes −M_exc ζ, as in its own step.
            (true, crate::params::CollectorModel::TwoMass) => {
                let mut loads = [0.0; MAX_CHAIN];
                loads[0] = p.pantograph.m_head;
                loads[1] = p.pantograph.frame_excitation_mass;
                BaseExcitation::Loads(loads)
            }
            (true, crate::params::CollectorModel::Chain) => BaseExcitation::AllMasses,
        };
        let last_offset = chain.static_offset(chain.len().max(1) - 1);
        let mut offsets = [0.0; MAX_CHAIN];
        for (i, o) in offsets.iter_mut().enumerate().take(chain.len()) {
            *o = chain.static_offset(i);
        }
        let mut c = CoupledCoefficients::new(&chain, base, rail, kc, s.dt, z0)?;
        let cat = &p.catenary;
        if cat.bracket_height_std > 0.0 {
            let heights = crate::model::irregularity::bracket_heights(
                cat.bracket_height_std,
                cat.irregularity_seed,
                spec.spans + 1,
            );
            c = c.with_bracket_heights(&heights)?;
        }
        Ok(CoupledStepper {
            c,
            base: BaseMotion::new(&p.track, &Bogie::new(&p.bogie), s.dt, s.speed_mps()),
            beam_length: p.track.beam_length,
            last_offset,
            offsets,
            train,
        })
    }

    /// How many collectors run: 1, or a train's.
    pub fn collectors(&self) -> usize {
        1 + self.train.as_ref().map_or(0, |t| t.offsets.len())
    }

    /// The loads of a train's K collectors at the leading one's track position `at`, their
    /// bases' accelerations `zeta` given; the trailing ones' face cursors advance.
    fn loads<const K: usize>(
        &self,
        train: &Train,
        at: TrackPhase<f64>,
        zeta: &[f64; K],
        trailing: &mut [TrailingRun],
    ) -> train::Loads<K> {
        let lead = at.beam_cycles * self.beam_length;
        let x = std::array::from_fn(|i| {
            if i == 0 {
                lead
            } else {
                lead - train.offsets[i - 1]
            }
        });
        let face = std::array::from_fn(|i| match (i, &train.face) {
            (0, _) => at.gap,
            (_, Some(face)) => face.height_at(x[i], &mut trailing[i - 1].cursor),
            (_, None) => 0.0,
        });
        train::Loads {
            x,
            zeta: *zeta,
            face,
            head_static: std::array::from_fn(|i| match i {
                0 => self.c.head_static,
                _ => train.head_static[i - 1],
            }),
        }
    }

    /// A train's initial state, K collectors.
    fn initial_train<const K: usize>(
        &self,
        train: &Train,
        at: TrackPhase<f64>,
    ) -> (CoupledRun, stepping::StepOutput<f64>) {
        let zeta: [f64; K] = std::array::from_fn(|i| {
            let behind = if i == 0 {
                0.0
            } else {
                train.beam_offsets[i - 1]
            };
            self.base.acceleration(at.beam_cycles - behind, 0.0, 0.0)
        });
        let mut trailing: Vec<TrailingRun> = (1..K)
            .map(|i| TrailingRun {
                u: Vec::new(),
                v: Vec::new(),
                a: Vec::new(),
                y_bogie: 0.0,
                v_bogie: 0.0,
                a_bogie: zeta[i],
                cursor: Default::default(),
            })
            .collect();
        let loads = self.loads(train, at, &zeta, &mut trailing);
        let train::StaticStart {
            rail,
            chains,
            outputs: outs,
        } = self.c.initial_many(&loads);
        let mut chains = chains.into_iter();
        let (u, a) = chains.next().expect("K ≥ 1");
        for (t, (u, a)) in trailing.iter_mut().zip(chains) {
            t.v = vec![0.0; u.len()];
            (t.u, t.a) = (u, a);
        }
        let run = CoupledRun {
            coupled: CoupledState {
                v: vec![0.0; u.len()],
                u,
                a,
                rail,
            },
            y_bogie: 0.0,
            v_bogie: 0.0,
            a_bogie: zeta[0],
            trailing,
            trailing_out: outs[1..].iter().map(|o| output(*o)).collect(),
            shapes: vec![0.0; K * self.c.rail().modes()],
        };
        (run, output(outs[0]))
    }

    /// Advances a bogie's lateral motion (y_b m, ẏ_b m/s, ÿ_b m/s²) by one step to the beam
    /// phase `beam_cycles` (x / L_b); returns ζ there, m/s² ([`BaseMotion`], the dynamic
    /// bogie's ζ at the predicted ẏ_b).
    #[inline]
    fn bogie_step(&self, beam_cycles: f64, y: &mut f64, v: &mut f64, a: &mut f64) -> f64 {
        let dt = self.c.dt();
        *y += dt * *v + 0.5 * dt * dt * *a;
        *v += 0.5 * dt * *a;
        let zeta = self.base.acceleration(beam_cycles, *y, *v);
        *a = zeta;
        *v += 0.5 * dt * zeta;
        zeta
    }

    /// One step of a train's K collectors.
    fn step_train<const K: usize>(
        &self,
        train: &Train,
        s: &mut CoupledRun,
        at: TrackPhase<f64>,
    ) -> stepping::StepOutput<f64> {
        let mut zeta = [0.0; K];
        for (i, z) in zeta.iter_mut().enumerate() {
            let (behind, y, v, a) = match i {
                0 => (0.0, &mut s.y_bogie, &mut s.v_bogie, &mut s.a_bogie),
                _ => {
                    let t = &mut s.trailing[i - 1];
                    let behind = train.beam_offsets[i - 1];
                    (behind, &mut t.y_bogie, &mut t.v_bogie, &mut t.a_bogie)
                }
            };
            *z = self.bogie_step(at.beam_cycles - behind, y, v, a);
        }
        let loads = self.loads(train, at, &zeta, &mut s.trailing);
        let outs = self
            .c
            .step_many(&mut s.coupled, &mut s.trailing, &mut s.shapes, &loads);
        for (o, out) in s.trailing_out.iter_mut().zip(&outs[1..]) {
            *o = output(*out);
        }
        output(outs[0])
    }

    /// The coupled coefficients.
    pub fn coefficients(&self) -> &CoupledCoefficients {
        &self.c
    }
}

fn output(out: StepOutput) -> stepping::StepOutput<f64> {
    stepping::StepOutput {
        contact_force: out.contact_force,
        in_contact: out.in_contact,
        rail_uplift: out.rail_uplift,
        support_uplift: out.support_uplift,
    }
}

/// Where an instance's rail sits in a GPU batch's shared rail buffer, and the mesh's scalars
/// ([`crate::model::rail_dynamic::RailTables`]). Offsets count reals from the buffer's start:
/// `coefficients` holds (A_j − 1, B_j, C_j, ω_j) per mode ([`ModalNewmark::coefficients`]),
/// `table` the mode table ([`DynamicRail::mode_table`]), `sag` the nodal sag, `joint_start` and
/// `joints` the joints inside elements.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct RailRef<T> {
    /// Retained modes and elements, as reals.
    pub modes: T,
    pub elements: T,
    /// h, m; 1/h, 1/m.
    pub h: T,
    pub inv_h: T,
    /// h³ / (3 EI), m/N.
    pub bubble_scale: T,
    /// The uniform-load and joint sag bubble scales, m.
    pub sag_bubble: T,
    pub joint_sag_scale: T,
    /// Offsets in the rail buffer, reals.
    pub coefficients: T,
    pub table: T,
    pub sag: T,
    pub joint_start: T,
    pub joints: T,
    /// Elements per span, as a real: a bracket at every such node.
    pub elements_per_span: T,
}

/// The per-instance constants of the coupled step as the GPU uploads them (`#[repr(C)]`, reals;
/// `shaders/coupled.wgsl` declares the same struct, `tests/it/shaders.rs` checks the offsets).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct CoupledConstants<T> {
    pub chain: NewmarkChainConstants<T>,
    /// Chain masses, as a real.
    pub chain_len: T,
    /// k_c, N/m.
    pub contact_stiffness: T,
    /// z_H0, m.
    pub head_static: T,
    /// Δt, s.
    pub dt: T,
    /// L_b, m.
    pub beam_length: T,
    /// The finger plates and the bogie.
    pub base: BaseMotion<T>,
    pub rail: RailRef<T>,
}

// SAFETY (both): `#[repr(C)]`, and every field is a `T` or a struct made of `T` alone.
unsafe impl<T: Copy> Reals<T> for RailRef<T> {}
unsafe impl<T: Copy> Reals<T> for CoupledConstants<T> {}
unsafe impl<T: bytemuck::Zeroable> bytemuck::Zeroable for CoupledConstants<T> {}
unsafe impl<T: bytemuck::Pod> bytemuck::Pod for CoupledConstants<T> {}

impl CoupledStepper {
    /// This instance's constants for a GPU batch whose rail buffer holds its rail at `rail`.
    pub fn constants(&self, rail: RailRef<f64>) -> CoupledConstants<f64> {
        CoupledConstants {
            chain: self.c.chain.k,
            chain_len: self.c.chain.len() as f64,
            contact_stiffness: self.c.contact_stiffness,
            head_static: self.c.head_static,
            dt: self.c.dt(),
            beam_length: self.beam_length,
            base: self.base,
            rail,
        }
    }
}

impl Stepper<f64> for CoupledStepper {
    type State = CoupledRun;

    fn initial(&self, at: TrackPhase<f64>) -> (CoupledRun, stepping::StepOutput<f64>) {
        if let Some(train) = &self.train {
            return match self.collectors() {
                2 => self.initial_train::<2>(train, at),
                3 => self.initial_train::<3>(train, at),
                _ => self.initial_train::<4>(train, at),
            };
        }
        let zeta = self.base.acceleration(at.beam_cycles, 0.0, 0.0);
        let (coupled, out) = self
            .c
            .initial(at.beam_cycles * self.beam_length, zeta, at.gap);
        let run = CoupledRun {
            coupled,
            y_bogie: 0.0,
            v_bogie: 0.0,
            a_bogie: zeta,
            trailing: Vec::new(),
            trailing_out: Vec::new(),
            shapes: Vec::new(),
        };
        (run, output(out))
    }

    fn step(&self, s: &mut CoupledRun, at: TrackPhase<f64>) -> stepping::StepOutput<f64> {
        if let Some(train) = &self.train {
            return match self.collectors() {
                2 => self.step_train::<2>(train, s, at),
                3 => self.step_train::<3>(train, s, at),
                _ => self.step_train::<4>(train, s, at),
            };
        }
        let zeta = self.bogie_step(
            at.beam_cycles,
            &mut s.y_bogie,
            &mut s.v_bogie,
            &mut s.a_bogie,
        );
        output(self.c.step(
            &mut s.coupled,
            at.beam_cycles * self.beam_length,
            zeta,
            at.gap,
        ))
    }

    fn excursion(&self, s: &CoupledRun) -> f64 {
        let chains = std::iter::once(&s.coupled.u).chain(s.trailing.iter().map(|t| &t.u));
        chains.flatten().fold(0.0, |m, u| m.max(u.abs()))
    }

    fn trailing<'s>(&self, s: &'s CoupledRun) -> &'s [stepping::StepOutput<f64>] {
        &s.trailing_out
    }

    fn positions(&self, s: &CoupledRun) -> Positions<f64> {
        let u = &s.coupled.u;
        Positions {
            z_head: self.c.head_static() + u[0],
            z_frame: self.c.head_static() + self.last_offset + u[u.len() - 1],
        }
    }

    fn chain_positions(&self, s: &CoupledRun, out: &mut [f64; MAX_CHAIN]) -> usize {
        let u = &s.coupled.u;
        for (i, (o, u)) in out.iter_mut().zip(u).enumerate() {
            *o = self.c.head_static() + self.offsets[i] + u;
        }
        u.len().min(MAX_CHAIN)
    }
}
