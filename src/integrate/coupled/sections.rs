//! A line of S sections (docs/line-models.md §5.6): S rails, each its own FE model of
//! `catenary.spans` spans on its own brackets, consecutive ones side by side over an overlap,
//! and the collector's head in contact with each rail it reaches.
//!
//! # Geometry
//!
//! Rail r (r = 0 … S − 1) runs over [X_r, X_r + L_s] of the line, L_s = N L, with
//! X_r = r (L_s − e) and e = ℓ_o + 2 a_o: over an overlap [X_{r+1}, X_r + L_s] the next rail
//! comes down to working height over its first a_o, both rails are at working height over ℓ_o,
//! and the ending rail rises away from the collector over its last a_o. A rising end is a
//! stress-free shape of the rail (it is bent so), which shifts its contact face by
//!
//! ```text
//! ρ(t) = r_o (1 − cos π t) / 2,   t ∈ [0, 1] from the ramp's start to the rail's end,
//! ```
//!
//! with the slope 0 at both ends of the ramp; the rail's ends sit on brackets and are free
//! to rotate.
//!
//! # The step
//!
//! Away from an overlap the collector touches one rail and the step is the single collector's.
//! Over an overlap it touches two, whose modes are independent (each rail is its own FE
//! model) and which couple only through the head: the contact forces F_a, F_b solve
//!
//! ```text
//! F_i = k_c max(g_i − Σ_l W_il F_l, 0),   W = s_c 𝟙𝟙ᵀ + diag(S_a + b_a, S_b + b_b),
//! ```
//!
//! s_c the chain's head compliance, S_i = Σ_j φ_j(x_i)² C_j the rail's modal compliance at the
//! contact and b_i the element's bubble ([`super::contact_forces`], exact), and the chain
//! takes F_c = F_a + F_b. A rail the collector has not reached is at rest, and one it has left
//! no longer acts on it, so the run carries two rails' states: the one it is on and the next.

use super::{CoupledCoefficients, CoupledState, ModalState, StepOutput, MAX_CHAIN};

/// The rails of a line of several sections (the module doc).
#[derive(Debug, Clone)]
pub(super) struct Sections {
    /// S.
    pub count: usize,
    /// L_s, m: one rail's length.
    pub length: f64,
    /// L_s − e, m: from one rail's start to the next one's.
    pub pitch: f64,
    /// a_o and r_o, m.
    pub ramp: f64,
    pub rise: f64,
    /// Each rail's static displacement by its brackets' installation heights (nodal, as
    /// [`crate::model::rail_dynamic::DynamicRail::bracket_shape`]); empty with every bracket at
    /// design height.
    pub bracket_shapes: Vec<Vec<f64>>,
}

impl Sections {
    /// X_r, m.
    pub fn start(&self, r: usize) -> f64 {
        r as f64 * self.pitch
    }

    /// Rail r's static displacement by its brackets, `None` at design height.
    pub fn bracket_shape(&self, r: usize) -> Option<&[f64]> {
        self.bracket_shapes.get(r).map(Vec::as_slice)
    }

    /// ρ \[m\]: how far rail r's contact face at its own coordinate `s` \[m\] rises away from the
    /// collector (over the last a_o of every rail but the last, the first a_o of every rail but
    /// the first; 0 elsewhere).
    pub fn rise_at(&self, r: usize, s: f64) -> f64 {
        let t = if r + 1 < self.count && s > self.length - self.ramp {
            (s - (self.length - self.ramp)) / self.ramp
        } else if r > 0 && s < self.ramp {
            1.0 - s / self.ramp
        } else {
            return 0.0;
        };
        0.5 * self.rise * (1.0 - (std::f64::consts::PI * t.clamp(0.0, 1.0)).cos())
    }
}

/// Where a run on a line of sections is.
#[derive(Debug, Clone)]
pub struct SectionRun {
    /// The rail whose modal state is the run's `coupled.rail`: the one the collector is on, the
    /// earlier of the two over an overlap.
    pub rail: usize,
    /// The next rail's modal state (at rest until the collector reaches it).
    pub next: ModalState,
    /// Each of the two rails' share of F_c in the last step, N: `rail`'s, then the next one's.
    pub shares: [f64; 2],
}

impl SectionRun {
    /// Moves on to the next rail: its state becomes the current one, and the state after it
    /// starts at rest.
    pub(super) fn advance(&mut self, current: &mut ModalState) {
        std::mem::swap(current, &mut self.next);
        for v in [&mut self.next.q, &mut self.next.qd, &mut self.next.qdd] {
            v.fill(0.0);
        }
        self.rail += 1;
    }
}

impl CoupledCoefficients {
    /// One Newmark step to t_{n+1} of the collector in contact with two rails (the module doc):
    /// the chain and the earlier rail in `s`, the later rail's modes in `next`; `x` the contact
    /// point on each rail (its own coordinate, m), `face` each rail's face shift there (m),
    /// `shapes` each one's bracket displacement. Returns each rail's contact and output.
    pub(super) fn step_two_rails(
        &self,
        (s, next): (&mut CoupledState, &mut ModalState),
        x: [f64; 2],
        zeta: f64,
        face: [f64; 2],
        shapes: [Option<&[f64]>; 2],
    ) -> [StepOutput; 2] {
        let rail = self.modal.rail();
        let located = x.map(|x| rail.shape_at(x));
        let n = located.map(|(_, xi)| rail.shape_functions(xi));
        let states = [&s.rail, &*next];
        let pred: [_; 2] = std::array::from_fn(|i| {
            let bracket = rail.nearest_bracket(x[i]);
            self.modal.predict(states[i], located[i].0, &n[i], bracket)
        });
        let mut delta = [0.0; MAX_CHAIN];
        let s_chain = self.chain.predict(&s.u, &s.v, &s.a, zeta, &mut delta);
        let head = self.head_static + (s.u[0] + delta[0]);
        let heights: [f64; 2] = std::array::from_fn(|i| {
            self.static_height_with(shapes[i], located[i].0, located[i].1, &n[i])
        });
        let bubble = located.map(|(_, xi)| rail.bubble_at(xi));
        let g: [f64; 2] = std::array::from_fn(|i| head - heights[i] - face[i] - pred[i].phi_y);
        let w = [
            [s_chain + pred[0].compliance + bubble[0], s_chain],
            [s_chain, s_chain + pred[1].compliance + bubble[1]],
        ];
        let forces = super::contact_forces(&w, &g, self.contact_stiffness);
        self.chain
            .correct(&mut s.u, &mut s.v, &mut s.a, &delta, forces[0] + forces[1]);
        self.modal
            .correct(&mut s.rail, located[0].0, &n[0], forces[0]);
        self.modal.correct(next, located[1].0, &n[1], forces[1]);
        std::array::from_fn(|i| {
            let f = forces[i];
            StepOutput {
                contact_force: f,
                in_contact: f > 0.0,
                rail_uplift: heights[i] + f.mul_add(pred[i].compliance + bubble[i], pred[i].phi_y),
                support_uplift: f.mul_add(pred[i].bracket_coupling, pred[i].bracket_y),
            }
        })
    }
}

/// The collector's output from the two rails' (`outs`, the earlier rail first): the force is
/// their sum, the rail's displacements those of the rail that carries more of it.
pub(super) fn combined(outs: [StepOutput; 2]) -> StepOutput {
    let carrier = if outs[1].contact_force > outs[0].contact_force {
        outs[1]
    } else {
        outs[0]
    };
    StepOutput {
        contact_force: outs[0].contact_force + outs[1].contact_force,
        in_contact: outs[0].in_contact || outs[1].in_contact,
        ..carrier
    }
}
