//! The search behind `fit`: a seeded Latin hypercube over the unit box, then CMA-ES (Hansen's
//! (μ/μ_w, λ) evolution strategy with covariance matrix adaptation) from its best point, each
//! generation one batch. The objective is a black box that takes a batch of points and returns
//! one value each, so that a batch is one engine call.

use crate::sweep::plan::{latin_hypercube, SplitMix64};
use crate::sweep::spec::Range;
use nalgebra::{DMatrix, DVector, SymmetricEigen};

/// Which stage of the search an evaluation belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// The seeded Latin hypercube over the box.
    Global,
    /// A CMA-ES generation.
    Local,
    /// The central differences at the best point (`fit`'s uncertainty), after the search.
    Jacobian,
}

impl Stage {
    pub fn name(self) -> &'static str {
        match self {
            Stage::Global => "global",
            Stage::Local => "cmaes",
            Stage::Jacobian => "jacobian",
        }
    }
}

/// One evaluated point.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// The point in the unit box.
    pub point: Vec<f64>,
    /// The objective (+∞ where the point could not be evaluated).
    pub objective: f64,
    pub stage: Stage,
    /// The CMA-ES generation (0 for the global stage).
    pub generation: u64,
}

/// Every evaluation, in order, and why the search stopped.
#[derive(Debug, Clone)]
pub struct Search {
    pub evaluations: Vec<Evaluation>,
    /// Whether the last CMA-ES run converged (its step size below [`CONVERGED_STEP`]), so
    /// that what remained of the budget could not start another.
    pub converged: bool,
}

impl Search {
    /// The best evaluation (the first of equals).
    pub fn best(&self) -> &Evaluation {
        self.evaluations
            .iter()
            .reduce(|a, b| if b.objective < a.objective { b } else { a })
            .expect("a search evaluates at least one point")
    }
}

/// The objective of a search: a batch of points of the box, their stage and CMA-ES generation,
/// to one value each.
pub type Objective<'a> = dyn FnMut(&[Vec<f64>], Stage, u64) -> Vec<f64> + 'a;

/// CMA-ES stops when its step size times the largest axis of its distribution is below this
/// share of the box.
pub const CONVERGED_STEP: f64 = 1e-7;

/// Minimises `objective` over the unit box [0, 1]^`dim` with at most `budget` evaluations:
/// a Latin hypercube of `global` points (seeded with `seed`), then CMA-ES from its best point
/// (step 0.2 of the box, population λ = max(4 + ⌊3 ln D⌋, 8)), one batch per generation. A
/// run that converges restarts from a random point with twice the population (IPOP-CMA-ES)
/// until the budget is spent; [`Search::converged`] says whether the last run had converged.
/// Points outside the box are reflected into it.
pub fn minimise(
    dim: usize,
    budget: usize,
    global: usize,
    seed: u64,
    objective: &mut Objective<'_>,
) -> Search {
    assert!(
        dim >= 1 && budget >= 1,
        "a search of at least one point in one dimension"
    );
    let global = global.clamp(1, budget);
    let box_ranges = vec![Range { min: 0.0, max: 1.0 }; dim];
    let columns = latin_hypercube(&box_ranges, global, seed);
    let points: Vec<Vec<f64>> = (0..global)
        .map(|i| columns.iter().map(|c| c[i]).collect())
        .collect();
    let mut evaluations = Vec::with_capacity(budget);
    record(&mut evaluations, points, Stage::Global, 0, objective);
    let start = evaluations
        .iter()
        .reduce(|a, b| if b.objective < a.objective { b } else { a })
        .expect("one point at least")
        .point
        .clone();
    let mut restarts = SplitMix64::at(seed, 1 << 40);
    let mut cma = CmaEs::new(
        start,
        0.2,
        default_population(dim),
        seed ^ 0xC3A5_C85C_97CB_3127,
    );
    let mut converged = false;
    let mut generation = 0;
    while evaluations.len() + cma.lambda <= budget {
        generation += 1;
        let points = cma.ask();
        let values = record(
            &mut evaluations,
            points.clone(),
            Stage::Local,
            generation,
            objective,
        );
        cma.tell(&points, &values);
        converged = cma.spread() < CONVERGED_STEP;
        if converged {
            // IPOP: a converged run may sit in a local minimum; while the budget lasts, start
            // again from a random point with twice the population (Auger & Hansen 2005).
            let lambda = 2 * cma.lambda;
            let start: Vec<f64> = (0..dim).map(|_| restarts.next_f64()).collect();
            cma = CmaEs::new(start, 0.3, lambda, restarts.next_u64());
        }
    }
    Search {
        evaluations,
        converged,
    }
}

fn record(
    evaluations: &mut Vec<Evaluation>,
    points: Vec<Vec<f64>>,
    stage: Stage,
    generation: u64,
    objective: &mut Objective<'_>,
) -> Vec<f64> {
    let values: Vec<f64> = objective(&points, stage, generation)
        .into_iter()
        .map(|v| if v.is_nan() { f64::INFINITY } else { v })
        .collect();
    assert_eq!(values.len(), points.len(), "one objective value per point");
    for (point, &objective) in points.into_iter().zip(&values) {
        evaluations.push(Evaluation {
            point,
            objective,
            stage,
            generation,
        });
    }
    values
}

/// CMA-ES in the unit box, after Hansen's tutorial (2016): default weights and learning rates.
struct CmaEs {
    lambda: usize,
    mu: usize,
    weights: Vec<f64>,
    mueff: f64,
    cc: f64,
    cs: f64,
    c1: f64,
    cmu: f64,
    damps: f64,
    chi_n: f64,
    mean: DVector<f64>,
    sigma: f64,
    c: DMatrix<f64>,
    pc: DVector<f64>,
    ps: DVector<f64>,
    b: DMatrix<f64>,
    d: DVector<f64>,
    /// The stream of the normal draws.
    rng: SplitMix64,
    spare: Option<f64>,
}

impl CmaEs {
    fn new(mean: Vec<f64>, sigma: f64, lambda: usize, seed: u64) -> CmaEs {
        let n = mean.len();
        let nf = n as f64;
        let mu = lambda / 2;
        let raw: Vec<f64> = (0..mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - ((i + 1) as f64).ln())
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mueff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let cc = (4.0 + mueff / nf) / (nf + 4.0 + 2.0 * mueff / nf);
        let cs = (mueff + 2.0) / (nf + mueff + 5.0);
        let c1 = 2.0 / ((nf + 1.3).powi(2) + mueff);
        let cmu = (1.0 - c1).min(2.0 * (mueff - 2.0 + 1.0 / mueff) / ((nf + 2.0).powi(2) + mueff));
        let damps = 1.0 + 2.0 * (((mueff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + cs;
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        CmaEs {
            lambda,
            mu,
            weights,
            mueff,
            cc,
            cs,
            c1,
            cmu,
            damps,
            chi_n,
            mean: DVector::from_vec(mean),
            sigma,
            c: DMatrix::identity(n, n),
            pc: DVector::zeros(n),
            ps: DVector::zeros(n),
            b: DMatrix::identity(n, n),
            d: DVector::from_element(n, 1.0),
            rng: SplitMix64(seed),
            spare: None,
        }
    }

    /// A standard normal draw (Box–Muller, the pair's second kept for the next call).
    fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1 = 1.0 - self.rng.next_f64();
        let u2 = self.rng.next_f64();
        let r = (-2.0 * u1.ln()).sqrt();
        let t = std::f64::consts::TAU * u2;
        self.spare = Some(r * t.sin());
        r * t.cos()
    }

    /// λ points: mean + σ B D z, reflected into the box.
    fn ask(&mut self) -> Vec<Vec<f64>> {
        let n = self.mean.len();
        (0..self.lambda)
            .map(|_| {
                let z = DVector::from_fn(n, |_, _| self.normal());
                let y = &self.b * self.d.component_mul(&z);
                let x = &self.mean + self.sigma * y;
                x.iter().map(|&v| reflect(v)).collect()
            })
            .collect()
    }

    /// Updates the distribution from the evaluated points (as evaluated, inside the box).
    fn tell(&mut self, points: &[Vec<f64>], values: &[f64]) {
        let n = self.mean.len();
        let mut order: Vec<usize> = (0..points.len()).collect();
        order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
        let old = self.mean.clone();
        let best: Vec<DVector<f64>> = order[..self.mu]
            .iter()
            .map(|&i| DVector::from_column_slice(&points[i]))
            .collect();
        self.mean = best
            .iter()
            .zip(&self.weights)
            .fold(DVector::zeros(n), |m, (x, w)| m + x * *w);
        let step = (&self.mean - &old) / self.sigma;
        // C^(−1/2) step, through the eigenbasis.
        let inv_sqrt =
            &self.b * DMatrix::from_diagonal(&self.d.map(|v| 1.0 / v)) * self.b.transpose();
        // The evolution paths (h_σ taken as 1 throughout: the box bounds σ).
        self.ps = (1.0 - self.cs) * &self.ps
            + (self.cs * (2.0 - self.cs) * self.mueff).sqrt() * (&inv_sqrt * &step);
        self.pc =
            (1.0 - self.cc) * &self.pc + (self.cc * (2.0 - self.cc) * self.mueff).sqrt() * &step;
        let mut rank_mu = DMatrix::zeros(n, n);
        for (x, w) in best.iter().zip(&self.weights) {
            let y = (x - &old) / self.sigma;
            rank_mu += *w * &y * y.transpose();
        }
        self.c = (1.0 - self.c1 - self.cmu) * &self.c
            + self.c1 * &self.pc * self.pc.transpose()
            + self.cmu * rank_mu;
        self.sigma *= ((self.cs / self.damps) * (self.ps.norm() / self.chi_n - 1.0)).exp();
        self.sigma = self.sigma.min(1.0);
        // Symmetrise and decompose.
        let c = (&self.c + self.c.transpose()) * 0.5;
        let eigen = SymmetricEigen::new(c.clone());
        self.c = c;
        self.b = eigen.eigenvectors;
        self.d = eigen.eigenvalues.map(|v| v.max(1e-300).sqrt());
    }

    /// σ times the distribution's largest axis.
    fn spread(&self) -> f64 {
        self.sigma * self.d.max()
    }
}

/// The first run's population: max(4 + ⌊3 ln D⌋, 8), at least a batch worth an engine call.
fn default_population(dim: usize) -> usize {
    (4 + (3.0 * (dim as f64).ln()).floor() as usize).max(8)
}

/// `v` reflected into [0, 1].
fn reflect(v: f64) -> f64 {
    if !v.is_finite() {
        return 0.5;
    }
    let t = v.rem_euclid(2.0);
    if t > 1.0 {
        2.0 - t
    } else {
        t
    }
}
