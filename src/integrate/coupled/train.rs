//! A train: K identical collectors on one dynamic rail (docs/model.md §7, a train), each with its own
//! penalty contact and its own bogie, coupled through the rail's modes.
//!
//! # The step
//!
//! The single collector's step (the module doc of [`super`]) with K contacts: the free solution
//! y = B⁻¹ r is the same (each chain's free increment, the modes' free prediction), and the
//! contact forces F = (F_1 … F_K) solve
//!
//! ```text
//! F_i = k_c max(g_i − Σ_l W_il F_l, 0),   W_il = Σ_j φ_j(x_i) φ_j(x_l) C_j + δ_il (s_c + b(x_i))
//! ```
//!
//! with g_i collector i's free gap, s_c the chain's head compliance (K̂⁻¹)_11 and b the
//! element's bubble: the exact solution of `(B + Σ_i κ_i v_i v_iᵀ) x = r − Σ_i κ_i g₀ᵢ v_i` over
//! the active contacts (rank K, K ≤ 4). With M = I/k_c + W (symmetric positive definite) this
//! is the linear complementarity problem `M F − g ≥ 0, F ≥ 0, Fᵀ(M F − g) = 0`, which
//! [`contact_forces`] solves exactly by principal pivoting. With one collector it is the
//! single step's F_c = k_c max(g, 0) / (1 + k_c W_11).
//!
//! The initial state is the static equilibrium with every collector at its start position: the
//! same problem with the static compliances, W_il = Σ_j φ_j(x_i) φ_j(x_l) / ω_j² + δ_il (Σ 1/k +
//! b(x_i)).

use super::modal::{LoadPoint, Predictions};
use super::{CoupledCoefficients, CoupledState, ModalState, StepOutput, MAX_CHAIN};
use crate::model::irregularity::FaceCursor;

/// The contact forces F \[N\] of K penalty contacts of stiffness `kc` \[N/m\] coupled through the
/// compliance matrix `w` \[m/N\] (symmetric positive definite), free gaps `g` \[m\]:
/// F_i = k_c max(g_i − Σ_l w_il F_l, 0) (the module doc).
///
/// Murty's least-index principal pivoting on the complementarity problem, which ends for a
/// P-matrix such as I/k_c + W, here in at most 2^K solves (one where the free gaps' signs
/// already give the contacts). Each solve is a K × K Gaussian elimination of
/// (I + k_c W_SS) F_S = k_c g_S over the contacts S assumed active.
pub fn contact_forces<const K: usize>(w: &[[f64; K]; K], g: &[f64; K], kc: f64) -> [f64; K] {
    let mut active: [bool; K] = std::array::from_fn(|i| g[i] > 0.0);
    let mut forces = [0.0; K];
    for _ in 0..(1usize << K) {
        forces = solve_active(w, g, kc, &active);
        let violated = (0..K).find(|&i| {
            if active[i] {
                forces[i] < 0.0
            } else {
                let gap = g[i] - (0..K).map(|l| w[i][l] * forces[l]).sum::<f64>();
                gap > 0.0
            }
        });
        match violated {
            Some(i) => active[i] = !active[i],
            None => return forces,
        }
    }
    forces
}

/// Solves (I + k_c W_SS) F_S = k_c g_S for the contacts S marked `active`, F = 0 elsewhere.
fn solve_active<const K: usize>(
    w: &[[f64; K]; K],
    g: &[f64; K],
    kc: f64,
    active: &[bool; K],
) -> [f64; K] {
    let mut idx = [0usize; K];
    let mut n = 0;
    for i in (0..K).filter(|&i| active[i]) {
        idx[n] = i;
        n += 1;
    }
    let idx = &idx[..n];
    let mut a = [[0.0; K]; K];
    let mut r = [0.0; K];
    for (ri, &i) in idx.iter().enumerate() {
        for (ci, &l) in idx.iter().enumerate() {
            a[ri][ci] = kc * w[i][l];
        }
        a[ri][ri] += 1.0;
        r[ri] = kc * g[i];
    }
    // Symmetric positive definite: elimination without pivoting is stable.
    for c in 0..n {
        for row in c + 1..n {
            let (pivot, f) = (a[c], a[row][c] / a[c][c]);
            for (x, p) in a[row][c..n].iter_mut().zip(&pivot[c..n]) {
                *x -= f * p;
            }
            r[row] -= f * r[c];
        }
    }
    let mut x = [0.0; K];
    for c in (0..n).rev() {
        let tail: f64 = (c + 1..n).map(|col| a[c][col] * x[col]).sum();
        x[c] = (r[c] - tail) / a[c][c];
    }
    let mut forces = [0.0; K];
    for (ri, &i) in idx.iter().enumerate() {
        forces[i] = x[ri];
    }
    forces
}

/// A collector behind the leading one: its chain's deviations and rates (as
/// [`CoupledState`]'s), its bogie's lateral motion, and where it reads the contact face.
#[derive(Debug, Clone, PartialEq)]
pub struct TrailingRun {
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
    /// Bogie lateral displacement y_b (m) and its rates (the dynamic bogie only).
    pub y_bogie: f64,
    pub v_bogie: f64,
    pub a_bogie: f64,
    pub(super) cursor: FaceCursor,
}

/// Where each of K collectors is and what it sees at t_{n+1}: the contact point x_i \[m\], the
/// base acceleration ζ_i [m/s²], the face's h(x_i) \[m\] and z_H0,i \[m\].
#[derive(Debug, Clone, Copy)]
pub(crate) struct Loads<const K: usize> {
    pub x: [f64; K],
    pub zeta: [f64; K],
    pub face: [f64; K],
    pub head_static: [f64; K],
}

/// The static equilibrium of K collectors ([`CoupledCoefficients::initial_many`]).
pub(crate) struct StaticStart<const K: usize> {
    /// The rail's modal state.
    pub rail: ModalState,
    /// Each chain's deviations u and accelerations ü.
    pub chains: [(Vec<f64>, Vec<f64>); K],
    /// Each collector's output.
    pub outputs: [StepOutput; K],
}

/// Collector i's chain state: the leading one's in `lead`, the others' in `trailing`.
fn chain_of<'a>(
    lead: &'a mut CoupledState,
    trailing: &'a mut [TrailingRun],
    i: usize,
) -> (&'a mut [f64], &'a mut [f64], &'a mut [f64]) {
    if i == 0 {
        (&mut lead.u, &mut lead.v, &mut lead.a)
    } else {
        let t = &mut trailing[i - 1];
        (&mut t.u, &mut t.v, &mut t.a)
    }
}

impl CoupledCoefficients {
    /// Where the K loads act on the rail.
    fn load_points<const K: usize>(&self, x: &[f64; K]) -> ([LoadPoint; K], [f64; K]) {
        let rail = self.modal.rail();
        let located: [(usize, f64); K] = std::array::from_fn(|i| rail.shape_at(x[i]));
        let at = std::array::from_fn(|i| LoadPoint {
            e: located[i].0,
            n: rail.shape_functions(located[i].1),
            bracket: rail.nearest_bracket(x[i]),
        });
        (at, located.map(|(_, xi)| xi))
    }

    /// The static equilibrium of K collectors (the module doc), each at its start position.
    pub(crate) fn initial_many<const K: usize>(&self, loads: &Loads<K>) -> StaticStart<K> {
        let rail = self.modal.rail();
        let (at, xis) = self.load_points(&loads.x);
        let s0 = self.chain.static_head_compliance();
        let f_s = self.chain.static_force();
        let blocks: [&[f64]; K] = std::array::from_fn(|i| rail.element_modes(at[i].e));
        let mut w = [[0.0; K]; K];
        for (j, om) in rail.omegas().iter().enumerate() {
            let p: [f64; K] = std::array::from_fn(|i| phi(blocks[i], j, &at[i].n));
            for i in 0..K {
                for l in 0..K {
                    w[i][l] += p[i] * p[l] / (om * om);
                }
            }
        }
        let bubble: [f64; K] = std::array::from_fn(|i| rail.bubble_at(xis[i]));
        let heights: [f64; K] =
            std::array::from_fn(|i| self.static_height(at[i].e, xis[i], &at[i].n));
        let g: [f64; K] = std::array::from_fn(|i| {
            w[i][i] += s0 + bubble[i];
            loads.head_static[i] - heights[i] - loads.face[i] + f_s * s0
        });
        let forces = contact_forces(&w, &g, self.contact_stiffness);
        let mut state = ModalState::rest(rail.modes());
        for (j, (q, om)) in state.q.iter_mut().zip(rail.omegas()).enumerate() {
            *q = (0..K)
                .map(|i| phi(blocks[i], j, &at[i].n) * forces[i])
                .sum::<f64>()
                / (om * om);
        }
        let outputs = std::array::from_fn(|i| {
            let at_bracket = rail.bracket_modes(at[i].bracket);
            let support = at_bracket.iter().zip(&state.q).map(|(p, q)| p * q).sum();
            let deflection: f64 = (0..rail.modes())
                .map(|j| phi(blocks[i], j, &at[i].n) * state.q[j])
                .sum();
            StepOutput {
                contact_force: forces[i],
                in_contact: forces[i] > 0.0,
                rail_uplift: heights[i] + deflection + bubble[i] * forces[i],
                support_uplift: support,
            }
        });
        StaticStart {
            rail: state,
            chains: std::array::from_fn(|i| self.chain.static_state(forces[i], loads.zeta[i])),
            outputs,
        }
    }

    /// One Newmark step of K collectors to t_{n+1} (the module doc): the leading collector's
    /// chain and the rail in `lead`, the others' chains in `trailing`, `shapes` the work space
    /// of the mode shapes at the loads (sized here). Allocation-free,
    /// O(K² modes + K n).
    pub(crate) fn step_many<const K: usize>(
        &self,
        lead: &mut CoupledState,
        trailing: &mut [TrailingRun],
        shapes: &mut Vec<f64>,
        loads: &Loads<K>,
    ) -> [StepOutput; K] {
        let rail = self.modal.rail();
        let (at, xis) = self.load_points(&loads.x);
        shapes.resize(K * rail.modes(), 0.0);
        let pred: Predictions<K> = self.modal.predict_many(&lead.rail, &at, shapes);
        let mut delta = [[0.0; MAX_CHAIN]; K];
        let mut w = pred.compliance;
        let mut g = [0.0; K];
        let mut heights = [0.0; K];
        let bubble: [f64; K] = std::array::from_fn(|i| rail.bubble_at(xis[i]));
        for i in 0..K {
            let (u, v, a) = chain_of(lead, trailing, i);
            let s_chain = self.chain.predict(u, v, a, loads.zeta[i], &mut delta[i]);
            heights[i] = self.static_height(at[i].e, xis[i], &at[i].n);
            g[i] = loads.head_static[i] - heights[i] - loads.face[i] + (u[0] + delta[i][0])
                - pred.phi_y[i];
            w[i][i] += s_chain + bubble[i];
        }
        let forces = contact_forces(&w, &g, self.contact_stiffness);
        for (i, f) in forces.iter().enumerate() {
            let (u, v, a) = chain_of(lead, trailing, i);
            self.chain.correct(u, v, a, &delta[i], *f);
        }
        let support = self
            .modal
            .correct_many(&mut lead.rail, &at, shapes, &forces);
        std::array::from_fn(|i| {
            let coupled: f64 = (0..K).map(|l| pred.compliance[i][l] * forces[l]).sum();
            StepOutput {
                contact_force: forces[i],
                in_contact: forces[i] > 0.0,
                rail_uplift: heights[i] + pred.phi_y[i] + coupled + bubble[i] * forces[i],
                support_uplift: support[i],
            }
        })
    }
}

/// φ_j at shape functions `n` of the element whose mode block is `block`.
#[inline]
fn phi(block: &[f64], j: usize, n: &[f64; 4]) -> f64 {
    let b = &block[4 * j..4 * j + 4];
    n[0] * b[0] + n[1] * b[1] + n[2] * b[2] + n[3] * b[3]
}

#[cfg(test)]
mod tests {
    use super::contact_forces;

    /// Every active set solved directly (nalgebra's LU), the consistent one kept: the forces
    /// the pivoting finds.
    fn by_enumeration<const K: usize>(w: &[[f64; K]; K], g: &[f64; K], kc: f64) -> [f64; K] {
        for mask in 0..(1u32 << K) {
            let idx: Vec<usize> = (0..K).filter(|i| mask & (1 << i) != 0).collect();
            let n = idx.len();
            let m = nalgebra::DMatrix::from_fn(n, n, |r, c| {
                w[idx[r]][idx[c]] + if r == c { 1.0 / kc } else { 0.0 }
            });
            let rhs = nalgebra::DVector::from_fn(n, |r, _| g[idx[r]]);
            let x = match n {
                0 => rhs.clone(),
                _ => match m.lu().solve(&rhs) {
                    Some(x) => x,
                    None => continue,
                },
            };
            let mut f = [0.0; K];
            for (r, &i) in idx.iter().enumerate() {
                f[i] = x[r];
            }
            let consistent = (0..K).all(|i| {
                let gap = g[i] - (0..K).map(|l| w[i][l] * f[l]).sum::<f64>();
                if mask & (1 << i) != 0 {
                    f[i] >= 0.0
                } else {
                    gap <= 0.0
                }
            });
            if consistent {
                return f;
            }
        }
        panic!("no consistent active set");
    }

    #[test]
    fn pivoting_equals_the_direct_solve_of_every_active_set() {
        // Compliances of the size a rail and a chain give (1e-6 m/N), strongly coupled, and
        // gaps of either sign, so that contacts switch on and off in the pivoting.
        let mut seed = 7u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..500 {
            let mut a = [[0.0; 4]; 4];
            for row in a.iter_mut() {
                for v in row.iter_mut() {
                    *v = next() - 0.5;
                }
            }
            let mut w = [[0.0; 4]; 4];
            for i in 0..4 {
                for l in 0..4 {
                    w[i][l] = 1e-6 * (0..4).map(|m| a[i][m] * a[l][m]).sum::<f64>();
                }
                w[i][i] += 1e-7;
            }
            let g: [f64; 4] = std::array::from_fn(|_| 1e-4 * (next() - 0.4));
            let kc = 1e5 * (1.0 + 10.0 * next());
            let f = contact_forces(&w, &g, kc);
            let direct = by_enumeration(&w, &g, kc);
            let scale = direct.iter().fold(1e-3_f64, |m, v| m.max(v.abs()));
            for i in 0..4 {
                assert!(
                    (f[i] - direct[i]).abs() <= 1e-12 * scale,
                    "{f:?} vs {direct:?} (w = {w:?}, g = {g:?}, kc = {kc})"
                );
            }
        }
    }

    /// The metro line ([`crate::params::METRO_LINE`]) on 10 spans with three collectors, as a
    /// stepper.
    fn metro_train() -> (
        crate::params::Params,
        crate::integrate::coupled::CoupledStepper,
    ) {
        let mut b = crate::params::ParamsBuilder::defaults();
        let resolution = [
            "catenary.spans=10",
            "catenary.modes=60",
            "simulation.dt=2e-4",
            "simulation.speed_kmh=100",
            "simulation.skip_spans=3",
            "simulation.end_skip_spans=3",
            "train.pantograph_offsets=[0.0, 5.3, 11.7]",
        ];
        for a in crate::params::METRO_LINE.iter().chain(&resolution) {
            b.set_assignment(a, "test").unwrap();
        }
        let p = crate::model::validated(&b).unwrap();
        let stepper = crate::integrate::coupled::CoupledStepper::of(&p).unwrap();
        (p.into_params(), stepper)
    }

    #[test]
    fn a_step_of_k_collectors_is_the_direct_solve_of_the_assembled_system() {
        use crate::integrate::stepper::{Stepper, TrackPhase};
        use nalgebra::{DMatrix, DVector};
        let (p, stepper) = metro_train();
        let (c, train) = (&stepper.c, stepper.train.as_ref().unwrap());
        let dx = p.simulation.speed_mps() * p.simulation.dt;
        let at = |n: u64| TrackPhase {
            span_cycles: 0.0,
            beam_cycles: (40.0 + n as f64 * dx) / p.track.beam_length,
            gap: 0.0,
        };
        // A moving state: 400 steps from rest at x = 40 m.
        let (mut s, _) = stepper.initial(at(0));
        for n in 1..=400 {
            stepper.step(&mut s, at(n));
        }
        let rail = c.modal.rail();
        let (n_chain, modes) = (c.chain.len(), rail.modes());
        let size = 3 * n_chain + modes;
        // B = blockdiag(K̂ of each chain, D): K̂ = K + 2C/Δt + 4M/Δt², D_j = 1/C_j.
        let k = &c.chain.k;
        let dt = c.dt();
        let eff = |i: usize| k.k[i] + 2.0 * k.c[i] / dt;
        let mut b = DMatrix::<f64>::zeros(size, size);
        for chain in 0..3 {
            let o = chain * n_chain;
            for i in 0..n_chain {
                b[(o + i, o + i)] = eff(i) + 4.0 * k.m[i] / (dt * dt);
                if i > 0 {
                    b[(o + i, o + i)] += eff(i - 1);
                    b[(o + i, o + i - 1)] = -eff(i - 1);
                    b[(o + i - 1, o + i)] = -eff(i - 1);
                }
            }
        }
        let (_, _, coef_c) = c.modal.coefficients();
        for j in 0..modes {
            b[(3 * n_chain + j, 3 * n_chain + j)] = 1.0 / coef_c[j];
        }
        let flat = |run: &crate::integrate::coupled::CoupledRun| -> DVector<f64> {
            let chains = std::iter::once(&run.coupled.u).chain(run.trailing.iter().map(|t| &t.u));
            DVector::from_iterator(size, chains.flatten().chain(&run.coupled.rail.q).copied())
        };
        // Every collector in contact, then the middle one lifted off by a face 1 cm higher.
        for lift in [0.0, 0.01] {
            let zeta = [0.0; 3];
            let mut loads = stepper.loads::<3>(train, at(401), &zeta, &mut s.trailing.clone());
            loads.face[1] = lift;
            let mut free = s.clone();
            let mut no_contact = loads;
            no_contact.face = [1.0; 3];
            let none = c.step_many(
                &mut free.coupled,
                &mut free.trailing,
                &mut free.shapes,
                &no_contact,
            );
            assert!(none.iter().all(|o| o.contact_force == 0.0));
            let mut stepped = s.clone();
            let outs = c.step_many(
                &mut stepped.coupled,
                &mut stepped.trailing,
                &mut stepped.shapes,
                &loads,
            );
            let (y, x) = (flat(&free), flat(&stepped));
            // (B + Σ κ_i v_i v_iᵀ) x = B y − Σ κ_i g₀ᵢ v_i over the contacts in force.
            let (at_points, xis) = c.load_points(&loads.x);
            let mut a = b.clone();
            let mut rhs = &b * &y;
            let mut v_of = Vec::new();
            for i in 0..3 {
                let mut v = DVector::<f64>::zeros(size);
                v[i * n_chain] = 1.0;
                let block = rail.element_modes(at_points[i].e);
                for j in 0..modes {
                    v[3 * n_chain + j] = -super::phi(block, j, &at_points[i].n);
                }
                let g0 = loads.head_static[i]
                    - c.static_height(at_points[i].e, xis[i], &at_points[i].n)
                    - loads.face[i];
                if outs[i].contact_force > 0.0 {
                    let kappa =
                        c.contact_stiffness / (1.0 + c.contact_stiffness * rail.bubble_at(xis[i]));
                    a += kappa * &v * v.transpose();
                    rhs -= kappa * g0 * &v;
                }
                v_of.push((v, g0));
            }
            let direct = a.lu().solve(&rhs).unwrap();
            let scale = x.amax();
            let err = (&x - &direct).amax();
            println!(
                "lift {lift} m: forces {:?}, |x − direct| = {err:.2e} of {scale:.2e}",
                outs.map(|o| o.contact_force)
            );
            assert!(err <= 1e-12 * scale, "lift {lift}: {err} of {scale}");
            let in_contact = outs.iter().filter(|o| o.contact_force > 0.0).count();
            assert_eq!(in_contact, if lift > 0.0 { 2 } else { 3 });
            // A collector out of contact has an open gap in the solution.
            for ((v, g0), o) in v_of.iter().zip(&outs) {
                if o.contact_force == 0.0 {
                    assert!(g0 + v.dot(&direct) < 0.0);
                }
            }
        }
    }

    #[test]
    fn one_contact_is_the_single_collectors_formula() {
        for (w, g) in [(2e-6, 3e-4), (5e-7, -1e-5), (1e-5, 0.0)] {
            let kc = 2e5;
            let f = contact_forces(&[[w]], &[g], kc)[0];
            assert_eq!(f, kc * g.max(0.0) / (1.0 + kc * w));
        }
    }
}
