//! The rail's modal coordinates under Newmark's average acceleration.

use super::CoupledError;
use crate::model::rail_dynamic::{BracketRef, DynamicRail};
use crate::real::SimdLevel;
use std::sync::Arc;

mod sums;

/// The rail's modal coordinates q_j [√kg·m], q̇_j, q̈_j, one entry per retained mode.
#[derive(Debug, Clone, PartialEq)]
pub struct ModalState {
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
}

impl ModalState {
    /// The rail at rest in its static state (all deviations 0).
    pub fn rest(modes: usize) -> Self {
        ModalState {
            q: vec![0.0; modes],
            qd: vec![0.0; modes],
            qdd: vec![0.0; modes],
        }
    }
}

/// Newmark (β = ¼, γ = ½) coefficients of the decoupled modal equations
/// `q̈_j + 2ζ_jω_j q̇_j + ω_j² q_j = φ_j(x) F`, for one rail and one time step.
///
/// With `a0 = 4/Δt²`, `a1 = 4/Δt`, `c_j = 2ζ_jω_j` and `d_j = ω_j² + 2c_j/Δt + a0`, the
/// displacement at t_{n+1} is `q_j = A_j q_j,n + B_j q̇_j,n + C_j q̈_j,n + C_j φ_j F`, with
/// `A_j = (a0 + 2c_j/Δt)/d_j`, `B_j = (a1 + c_j)/d_j`, `C_j = 1/d_j`.
///
/// It is evaluated as an increment, `q_j = q_j,n + Δq_j` with
/// `Δq_j = (A_j − 1) q_j,n + B_j q̇_j,n + C_j (q̈_j,n + φ_j F)` and `A_j − 1 = −ω_j² C_j`
/// formed in f64: A_j itself is 1 − O(ω²Δt²), whose rounding in f32 would take the low modes'
/// stiffness with it (the GPU's f32 kernel evaluates the same form).
///
/// The step of one load (its `predict` and `correct`) runs over the modes in vector
/// chunks at the processor's [`SimdLevel`] (`sums`: bitwise the same result at every level).
#[derive(Debug, Clone)]
pub struct ModalNewmark {
    rail: Arc<DynamicRail>,
    /// The instructions of the one-load loops.
    level: SimdLevel,
    dt: f64,
    a0: f64,
    a1: f64,
    half_dt: f64,
    /// A_j − 1 = −ω_j² C_j.
    coef_a: Vec<f64>,
    coef_b: Vec<f64>,
    coef_c: Vec<f64>,
}

/// What the predictor of a step sums over the modes, y being the free solution (the step
/// without the new load) and C_j the modal compliance coefficient: after the corrector under
/// F_c the rail's modal deflection is `phi_y + F_c compliance` at the load and
/// `bracket_y + F_c bracket_coupling` at the bracket.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Prediction {
    /// Σ_j φ_j(x_c) y_j, m.
    pub phi_y: f64,
    /// Σ_j φ_j(x_c)² C_j, m/N.
    pub compliance: f64,
    /// Σ_j φ_j(x_b) y_j, m.
    pub bracket_y: f64,
    /// Σ_j φ_j(x_b) φ_j(x_c) C_j, m/N.
    pub bracket_coupling: f64,
}

/// Where a load of a train acts: the element `e` and its shape functions `n` at the load, and
/// the bracket `bracket` watched for its uplift ([`ModalNewmark::predict_many`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LoadPoint {
    pub e: usize,
    pub n: [f64; 4],
    pub bracket: BracketRef,
}

/// [`Prediction`] of K loads at once: load i's sums, and the couplings between loads, for the
/// rank-K contact solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Predictions<const K: usize> {
    /// Σ_j φ_j(x_i) y_j, m.
    pub phi_y: [f64; K],
    /// Σ_j φ_j(x_i) φ_j(x_l) C_j, m/N (symmetric).
    pub compliance: [[f64; K]; K],
}

impl ModalNewmark {
    /// Coefficients for `rail` at time step `dt` \[s\] (positive, finite).
    pub fn new(rail: Arc<DynamicRail>, dt: f64) -> Result<Self, CoupledError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(CoupledError::Invalid {
                field: "dt",
                value: dt,
                reason: "must be positive and finite (s)",
            });
        }
        let (a0, a1) = (4.0 / (dt * dt), 4.0 / dt);
        let m = rail.modes();
        let (mut coef_a, mut coef_b, mut coef_c) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
        for j in 0..m {
            let w = rail.omegas()[j];
            let c = 2.0 * rail.damping_ratios()[j] * w;
            let d = w * w + 2.0 * c / dt + a0;
            coef_a[j] = -(w * w) / d;
            coef_b[j] = (a1 + c) / d;
            coef_c[j] = 1.0 / d;
        }
        Ok(ModalNewmark {
            rail,
            level: SimdLevel::detect(),
            dt,
            a0,
            a1,
            half_dt: dt / 2.0,
            coef_a,
            coef_b,
            coef_c,
        })
    }

    /// These coefficients with the one-load loops at `level` (the default is
    /// [`SimdLevel::detect`]); a level the processor lacks runs the best one below it.
    pub fn at_level(mut self, level: SimdLevel) -> Self {
        self.level = level;
        self
    }

    /// The rail.
    pub fn rail(&self) -> &Arc<DynamicRail> {
        &self.rail
    }

    /// What the one-load loops read: the coefficients and element `e`'s mode values at the
    /// shape functions `n`.
    #[inline]
    fn load(&self, e: usize, n: &[f64; 4]) -> sums::Load<'_> {
        sums::Load {
            coef_a: &self.coef_a,
            coef_b: &self.coef_b,
            coef_c: &self.coef_c,
            dofs: self.rail.element_dofs(e),
            n: *n,
        }
    }

    /// The time step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The step's per-mode coefficients (A_j − 1, B_j, C_j) of the type doc, dimensionless, s
    /// and s² (C_j = 1/d_j).
    pub fn coefficients(&self) -> (&[f64], &[f64], &[f64]) {
        (&self.coef_a, &self.coef_b, &self.coef_c)
    }

    /// The predictor of a step loaded on element `e` with shape functions `n`, watched at the
    /// bracket `bracket` ([`Prediction`]).
    #[inline]
    pub(crate) fn predict(
        &self,
        s: &ModalState,
        e: usize,
        n: &[f64; 4],
        bracket: BracketRef,
    ) -> Prediction {
        let at_bracket = self.rail.bracket_modes(bracket);
        sums::predict(
            self.level,
            &self.load(e, n),
            &s.q,
            &s.qd,
            &s.qdd,
            at_bracket,
        )
    }

    /// The predictor of a step loaded at K points `at` ([`Predictions`]): what [`Self::predict`]
    /// sums at the loads, for each, and the couplings between them. `shapes` receives
    /// φ_j(x_i), mode-major (K per mode), for [`Self::correct_many`].
    #[inline]
    pub(crate) fn predict_many<const K: usize>(
        &self,
        s: &ModalState,
        at: &[LoadPoint; K],
        shapes: &mut [f64],
    ) -> Predictions<K> {
        let blocks: [&[f64]; K] = std::array::from_fn(|i| self.rail.element_modes(at[i].e));
        let mut out = Predictions {
            phi_y: [0.0; K],
            compliance: [[0.0; K]; K],
        };
        for (j, shape) in shapes.chunks_exact_mut(K).enumerate() {
            let (q, qd, qdd, cc) = (s.q[j], s.qd[j], s.qdd[j], self.coef_c[j]);
            let y = q + (self.coef_a[j] * q + self.coef_b[j] * qd + cc * qdd);
            for (i, p) in shape.iter_mut().enumerate() {
                let (b, n) = (&blocks[i][4 * j..4 * j + 4], &at[i].n);
                *p = n[0] * b[0] + n[1] * b[1] + n[2] * b[2] + n[3] * b[3];
            }
            for i in 0..K {
                out.phi_y[i] += shape[i] * y;
                for (c, pl) in out.compliance[i].iter_mut().zip(&*shape).skip(i) {
                    *c += shape[i] * pl * cc;
                }
            }
        }
        for i in 0..K {
            for l in 0..i {
                out.compliance[i][l] = out.compliance[l][i];
            }
        }
        out
    }

    /// The corrector of K loads: advances `s` to t_{n+1} under the forces `forces` \[N\] at the
    /// points `at`, whose mode shapes [`Self::predict_many`] left in `shapes`; returns each
    /// point's bracket's modal displacement Σ_j φ_j(x_b) q_j after the step, m.
    #[inline]
    pub(crate) fn correct_many<const K: usize>(
        &self,
        s: &mut ModalState,
        at: &[LoadPoint; K],
        shapes: &[f64],
        forces: &[f64; K],
    ) -> [f64; K] {
        let brackets: [&[f64]; K] = std::array::from_fn(|i| self.rail.bracket_modes(at[i].bracket));
        let mut support = [0.0; K];
        for (j, shape) in shapes.chunks_exact(K).enumerate() {
            let load: f64 = shape.iter().zip(forces).map(|(p, f)| p * f).sum();
            let (q, qd, qdd) = (&mut s.q[j], &mut s.qd[j], &mut s.qdd[j]);
            let dq = self.coef_a[j] * *q + self.coef_b[j] * *qd + self.coef_c[j] * (*qdd + load);
            let a_new = self.a0 * dq - self.a1 * *qd - *qdd;
            *qd += self.half_dt * (*qdd + a_new);
            *q += dq;
            *qdd = a_new;
            for (u, b) in support.iter_mut().zip(&brackets) {
                *u += b[j] * *q;
            }
        }
        support
    }

    /// The corrector: advances `s` to t_{n+1} under the force `force` \[N\] on element `e` at the
    /// shape functions `n`.
    #[inline]
    pub(crate) fn correct(&self, s: &mut ModalState, e: usize, n: &[f64; 4], force: f64) {
        let steps = (self.a0, self.a1, self.half_dt);
        let state = (&mut s.q[..], &mut s.qd[..], &mut s.qdd[..]);
        sums::correct(self.level, &self.load(e, n), steps, force, state);
    }

    /// One step of the rail alone under a prescribed force `force` \[N\] at `x` \[m\] at t_{n+1}: the
    /// same corrector as the coupled step (a moving load with no collector).
    pub fn step_force(&self, s: &mut ModalState, x: f64, force: f64) {
        let (e, xi) = self.rail.shape_at(x);
        let n = self.rail.shape_functions(xi);
        self.correct(s, e, &n, force);
    }

    /// The rail's deviation Σ_j φ_j(x) q_j \[m\] at `x` in state `s`.
    pub fn deflection(&self, s: &ModalState, x: f64) -> f64 {
        let (e, xi) = self.rail.shape_at(x);
        let n = self.rail.shape_functions(xi);
        let block = self.rail.element_modes(e);
        s.q.iter()
            .zip(block.chunks_exact(4))
            .map(|(q, b)| q * (n[0] * b[0] + n[1] * b[1] + n[2] * b[2] + n[3] * b[3]))
            .sum()
    }
}
