//! The sampling designs of a sensitivity analysis over a sweep's `range` axes (the factors):
//! Saltelli's, for Sobol indices, and Morris's trajectories, for elementary effects. Like the
//! other combinations, each gives instance i's values from i alone; the estimators that read
//! the results back are [`crate::sweep::sensitivity`].

use super::super::spec::Range;
use super::sampling::{LatinHypercube, SplitMix64};

/// Which matrix of Saltelli's design a row belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SaltelliMatrix {
    /// The first independent sample.
    A,
    /// The second independent sample.
    B,
    /// A_B^(i): A with column i taken from B.
    AB(usize),
}

/// Saltelli's design (Saltelli et al. 2010) for D factors and N base samples: the matrices A
/// and B, two independent samples of the factors' box, and the D matrices A_B^(i), each A with
/// column i from B. N·(D + 2) runs in all.
///
/// Instance ids: A's rows are 0 … N − 1, B's N … 2N − 1, A_B^(i)'s (2 + i)N … (3 + i)N − 1; row
/// j of each matrix is base sample j. A and B are the two halves of one Latin hypercube of N
/// samples over 2D axes (the factors' ranges twice, seeded with the plan's `seed`), so that each
/// factor's values in A, and in B, fill its N strata once.
#[derive(Debug, Clone)]
pub struct Saltelli {
    base: LatinHypercube,
    factors: usize,
    samples: u64,
}

impl Saltelli {
    /// The design of `samples` base samples over `ranges`.
    pub fn new(ranges: &[Range], samples: u64, seed: u64) -> Saltelli {
        let doubled: Vec<Range> = ranges.iter().chain(ranges).copied().collect();
        Saltelli {
            base: LatinHypercube::new(doubled, samples, seed),
            factors: ranges.len(),
            samples,
        }
    }

    /// D, the number of factors.
    pub fn factors(&self) -> usize {
        self.factors
    }

    /// The hypercube of A (its first D axes) and B (the others).
    pub(super) fn base(&self) -> &LatinHypercube {
        &self.base
    }

    /// N, the base samples.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Runs: N·(D + 2).
    pub fn len(&self) -> u64 {
        self.samples * (self.factors as u64 + 2)
    }

    /// Whether the design has no runs (never: N ≥ 1).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The id of row `j` of `matrix`.
    pub fn id(&self, matrix: SaltelliMatrix, j: u64) -> u64 {
        let block = match matrix {
            SaltelliMatrix::A => 0,
            SaltelliMatrix::B => 1,
            SaltelliMatrix::AB(i) => 2 + i as u64,
        };
        block * self.samples + j
    }

    /// The matrix and row of instance `id`.
    pub fn locate(&self, id: u64) -> (SaltelliMatrix, u64) {
        let (block, j) = (id / self.samples, id % self.samples);
        let matrix = match block {
            0 => SaltelliMatrix::A,
            1 => SaltelliMatrix::B,
            b => SaltelliMatrix::AB(b as usize - 2),
        };
        (matrix, j)
    }

    /// The factors' values of instance `id`, in axis order.
    pub fn values(&self, id: u64) -> Vec<f64> {
        let (matrix, j) = self.locate(id);
        let d = self.factors;
        (0..d)
            .map(|f| {
                let from_b = match matrix {
                    SaltelliMatrix::A => false,
                    SaltelliMatrix::B => true,
                    SaltelliMatrix::AB(i) => i == f,
                };
                self.base.value(if from_b { d + f } else { f }, j)
            })
            .collect()
    }

    /// The rows of A and B in the lowest and the highest stratum of each factor.
    pub(super) fn extreme_ids(&self) -> Vec<u64> {
        self.base
            .extreme_samples()
            .into_iter()
            .map(|(axis, j)| match axis < self.factors {
                true => self.id(SaltelliMatrix::A, j),
                false => self.id(SaltelliMatrix::B, j),
            })
            .collect()
    }
}

/// Morris's elementary-effects design (Morris 1991; the randomised trajectories of Campolongo,
/// Cariboni & Saltelli 2007 without their optimisation): R trajectories of D + 1 points each on
/// a grid of [`Morris::LEVELS`] levels per factor, scaled to the factor's range.
///
/// Trajectory t starts at a random grid point and moves one factor at a time, in a random
/// order, by Δ = p / (2(p − 1)) of its range (2/3 at p = 4): up from the lower half of the
/// levels, down from the upper half, so that every point stays on the grid. Its draws are the
/// stream of `seed` from draw 2Dt on: D for the starting levels, D − 1 for the order's
/// Fisher–Yates shuffle. Instance id t(D + 1) + k is trajectory t after k moves.
#[derive(Debug, Clone)]
pub struct Morris {
    ranges: Vec<Range>,
    trajectories: u64,
    seed: u64,
}

/// One trajectory of a [`Morris`] design.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Trajectory {
    /// The starting level of each factor (0 … p − 1).
    pub start: Vec<u32>,
    /// The factor moved at each step, in order: a permutation of 0 … D − 1.
    pub order: Vec<usize>,
}

impl Trajectory {
    /// Whether factor `f` moves up (its starting level in the grid's lower half).
    pub fn moves_up(&self, f: usize) -> bool {
        self.start[f] < Morris::LEVELS / 2
    }

    /// The levels after `k` moves.
    pub fn levels_after(&self, k: usize) -> Vec<u32> {
        let mut levels = self.start.clone();
        for &f in &self.order[..k] {
            levels[f] = match self.moves_up(f) {
                true => levels[f] + Morris::JUMP,
                false => levels[f] - Morris::JUMP,
            };
        }
        levels
    }
}

impl Morris {
    /// p, the grid levels per factor.
    pub const LEVELS: u32 = 4;
    /// Δ in levels: p / 2.
    pub const JUMP: u32 = Self::LEVELS / 2;
    /// Δ as a share of a factor's range: p / (2(p − 1)).
    pub const DELTA: f64 = Self::JUMP as f64 / (Self::LEVELS - 1) as f64;

    /// The design of `trajectories` trajectories over `ranges`.
    pub fn new(ranges: &[Range], trajectories: u64, seed: u64) -> Morris {
        Morris {
            ranges: ranges.to_vec(),
            trajectories,
            seed,
        }
    }

    /// D, the number of factors.
    pub fn factors(&self) -> usize {
        self.ranges.len()
    }

    /// R, the trajectories.
    pub fn trajectories(&self) -> u64 {
        self.trajectories
    }

    /// Runs: R·(D + 1).
    pub fn len(&self) -> u64 {
        self.trajectories * (self.factors() as u64 + 1)
    }

    /// Whether the design has no runs (never: R ≥ 1).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Trajectory `t`.
    pub fn trajectory(&self, t: u64) -> Trajectory {
        let d = self.factors();
        let mut rng = SplitMix64::at(self.seed, 2 * d as u64 * t);
        let start = (0..d)
            .map(|_| rng.below(Self::LEVELS as u64) as u32)
            .collect();
        let mut order: Vec<usize> = (0..d).collect();
        for i in (1..d).rev() {
            let k = rng.below(i as u64 + 1) as usize;
            order.swap(i, k);
        }
        Trajectory { start, order }
    }

    /// The id of trajectory `t` after `k` moves.
    pub fn id(&self, t: u64, k: usize) -> u64 {
        t * (self.factors() as u64 + 1) + k as u64
    }

    /// The factors' values of instance `id`, in axis order: level l of p is
    /// min + (max − min)·l/(p − 1), so the grid's ends are the range's ends exactly.
    pub fn values(&self, id: u64) -> Vec<f64> {
        let steps = self.factors() as u64 + 1;
        let levels = self
            .trajectory(id / steps)
            .levels_after((id % steps) as usize);
        self.ranges
            .iter()
            .zip(levels)
            .map(|(r, l)| match l {
                0 => r.min,
                l if l == Self::LEVELS - 1 => r.max,
                l => r.min + (r.max - r.min) * l as f64 / (Self::LEVELS - 1) as f64,
            })
            .collect()
    }

    /// The points of the first trajectory: each factor is at one end of its range on one of
    /// them.
    pub(super) fn extreme_ids(&self) -> Vec<u64> {
        (0..=self.factors()).map(|k| self.id(0, k)).collect()
    }

    /// The ranges, in axis order.
    pub(super) fn ranges(&self) -> &[Range] {
        &self.ranges
    }

    /// The seed of the trajectories' stream.
    pub(super) fn seed(&self) -> u64 {
        self.seed
    }
}
