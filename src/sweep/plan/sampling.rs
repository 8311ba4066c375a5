//! The seeded sampling the sampled combinations share: SplitMix64, a counter-based generator,
//! and the Latin hypercube drawn from it (a plan's one point at a time, or all at once).

use super::super::spec::Range;

/// A Latin hypercube of `samples` points over `ranges` ([`latin_hypercube`], one point at a time).
#[derive(Debug, Clone)]
pub(super) struct LatinHypercube {
    pub(super) ranges: Vec<Range>,
    pub(super) samples: u64,
    pub(super) seed: u64,
    /// `strata[j][i]`: the stratum of sample i on axis j (a permutation of 0..samples).
    strata: Vec<Vec<u32>>,
}

impl LatinHypercube {
    /// The hypercube's permutations, drawn as [`latin_hypercube`] draws them. `samples` is at
    /// most [`super::MAX_INSTANCES`], below 2³².
    pub(super) fn new(ranges: Vec<Range>, samples: u64, seed: u64) -> LatinHypercube {
        let strata = (0..ranges.len())
            .map(|j| {
                let mut rng = SplitMix64::at(seed, draws_before(j, samples));
                let mut strata: Vec<u32> = (0..samples as u32).collect();
                for i in (1..samples as usize).rev() {
                    let k = rng.below(i as u64 + 1) as usize;
                    strata.swap(i, k);
                }
                strata
            })
            .collect();
        LatinHypercube {
            ranges,
            samples,
            seed,
            strata,
        }
    }

    /// For each axis, its samples in the lowest and in the highest stratum: (axis, sample).
    pub(super) fn extreme_samples(&self) -> Vec<(usize, u64)> {
        self.strata
            .iter()
            .enumerate()
            .flat_map(|(j, s)| {
                let at = |k: u32| s.iter().position(|&v| v == k).unwrap_or(0) as u64;
                [(j, at(0)), (j, at(self.samples as u32 - 1))]
            })
            .collect()
    }

    /// Sample `i` on axis `j`: its stratum plus a uniform offset, the (samples − 1 + i)-th draw
    /// of axis j's part of the stream (after its shuffle's draws).
    pub(super) fn value(&self, j: usize, i: u64) -> f64 {
        let r = self.ranges[j];
        let n = self.samples;
        let s = self.strata[j][i as usize] as f64;
        let u = SplitMix64::at(self.seed, draws_before(j, n) + (n - 1) + i).next_f64();
        let x = r.min + (r.max - r.min) * (s + u) / n as f64;
        x.min(r.max)
    }
}

/// Draws of the stream that the axes before `j` use: each draws samples − 1 for its shuffle
/// and then one per sample.
fn draws_before(j: usize, samples: u64) -> u64 {
    j as u64 * (2 * samples - 1)
}

/// SplitMix64 (Steele, Lea & Flood 2014; the seeding generator of `java.util.SplittableRandom`
/// and xoshiro): a 64-bit state advanced by the golden-ratio increment and mixed. Small,
/// reproducible on every platform, good enough for stratified sampling, and counter-based: the
/// k-th draw of a stream is one mix away ([`SplitMix64::at`]).
#[derive(Debug, Clone)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

    /// The stream seeded with `seed`, after `draws` draws.
    pub fn at(seed: u64, draws: u64) -> SplitMix64 {
        SplitMix64(seed.wrapping_add(draws.wrapping_mul(Self::GOLDEN)))
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(Self::GOLDEN);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1), 53 bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in 0..n (multiply-high; the bias is below n / 2⁶⁴).
    pub fn below(&mut self, n: u64) -> u64 {
        ((self.next_u64() as u128 * n as u128) >> 64) as u64
    }
}

/// A Latin hypercube of `samples` points over `ranges`, all at once: column j holds axis j's
/// samples. (A plan computes the same points one at a time.)
///
/// For each axis in turn (one SplitMix64 stream seeded with `seed`): a Fisher–Yates
/// permutation π of the strata 0..samples, then sample i = min + (max − min)·(π(i) + u)/samples
/// with u uniform in [0, 1). Every axis has exactly one sample in each of its `samples` equal
/// strata.
pub fn latin_hypercube(ranges: &[Range], samples: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = SplitMix64(seed);
    ranges
        .iter()
        .map(|r| {
            let mut strata: Vec<usize> = (0..samples).collect();
            for i in (1..samples).rev() {
                let j = rng.below(i as u64 + 1) as usize;
                strata.swap(i, j);
            }
            strata
                .into_iter()
                .map(|s| {
                    let u = rng.next_f64();
                    let x = r.min + (r.max - r.min) * (s as f64 + u) / samples as f64;
                    x.min(r.max)
                })
                .collect()
        })
        .collect()
}
