//! The swept values of instance i, from i alone: the product's mixed-radix digits, the zip's
//! index, the Latin hypercube's strata. Memory is the axes' value lists, and for a hypercube
//! one stratum index (`u32`) per sample and axis.

use super::super::spec::Range;
use serde::Serialize;

/// The instances' swept values by id (the canonical expansion of the plan's module doc).
#[derive(Debug, Clone)]
pub(super) enum Space {
    /// The product of the lists, row-major: the last axis varies fastest.
    Product(Vec<Vec<toml::Value>>),
    /// Value i of every list (all of one length; no lists: one instance).
    Zip(Vec<Vec<toml::Value>>),
    Lhs(LatinHypercube),
}

impl Space {
    /// The number of instances.
    pub(super) fn len(&self) -> u64 {
        match self {
            Space::Product(lists) => lists.iter().map(|l| l.len() as u64).product(),
            Space::Zip(lists) => lists.first().map_or(1, |l| l.len() as u64),
            Space::Lhs(h) => h.samples,
        }
    }

    /// The swept values of instance `id` (< [`Space::len`]), in axis order.
    pub(super) fn values(&self, id: u64) -> Vec<toml::Value> {
        match self {
            Space::Product(lists) => {
                let mut values = vec![toml::Value::Boolean(false); lists.len()];
                let mut rest = id;
                for (j, l) in lists.iter().enumerate().rev() {
                    let n = l.len() as u64;
                    values[j] = l[(rest % n) as usize].clone();
                    rest /= n;
                }
                values
            }
            Space::Zip(lists) => lists.iter().map(|l| l[id as usize].clone()).collect(),
            Space::Lhs(h) => (0..h.ranges.len())
                .map(|j| toml::Value::Float(h.value(j, id)))
                .collect(),
        }
    }

    /// The extreme instances, ascending: a product's corners (each axis at its first or last
    /// value; at most 2⁶ of them: the corners of the first six axes of more than one value, the
    /// others at their first value), a zip's first and last instance, and for a hypercube the
    /// samples in the lowest and the highest stratum of each axis.
    pub(super) fn extreme_ids(&self) -> Vec<u64> {
        let mut ids: Vec<u64> = match self {
            Space::Product(lists) => {
                let lens: Vec<u64> = lists.iter().map(|l| l.len() as u64).collect();
                // Bit b of a corner puts the b-th varying axis at its last value.
                let varying: Vec<usize> =
                    (0..lens.len()).filter(|&j| lens[j] > 1).take(6).collect();
                (0..1u64 << varying.len())
                    .map(|corner| {
                        lens.iter().enumerate().fold(0u64, |id, (j, &n)| {
                            let last = varying
                                .iter()
                                .position(|&v| v == j)
                                .is_some_and(|b| corner >> b & 1 == 1);
                            id * n + if last { n - 1 } else { 0 }
                        })
                    })
                    .collect()
            }
            Space::Zip(_) => vec![0, self.len().saturating_sub(1)],
            Space::Lhs(h) => h
                .strata
                .iter()
                .flat_map(|s| {
                    let at = |k: u32| s.iter().position(|&v| v == k).unwrap_or(0) as u64;
                    [at(0), at(h.samples as u32 - 1)]
                })
                .collect(),
        };
        ids.sort_unstable();
        ids.dedup();
        ids
    }

    /// Appends the axes' lines of the canonical text: per axis its key and values as JSON (for
    /// the hypercube its range, after a line with the sample count and seed).
    pub(super) fn canonical(&self, keys: &[String], s: &mut String) {
        #[derive(Serialize)]
        struct RangeLine {
            min: f64,
            max: f64,
        }
        match self {
            Space::Product(lists) | Space::Zip(lists) => {
                for (key, list) in keys.iter().zip(lists) {
                    let values: Vec<_> = list
                        .iter()
                        .map(|v| super::SweptValue::of(v).expect("axis values are checked scalars"))
                        .collect();
                    s.push_str(&format!("axis {key}={}\n", json(&values)));
                }
            }
            Space::Lhs(h) => {
                s.push_str(&format!("lhs samples={} seed={}\n", h.samples, h.seed));
                for (key, r) in keys.iter().zip(&h.ranges) {
                    let line = RangeLine {
                        min: r.min,
                        max: r.max,
                    };
                    s.push_str(&format!("axis {key}={}\n", json(&line)));
                }
            }
        }
    }
}

fn json<T: Serialize>(v: &T) -> String {
    serde_json::to_string(v).expect("plan values serialise")
}

/// A Latin hypercube of `samples` points over `ranges` ([`latin_hypercube`], one point at a time).
#[derive(Debug, Clone)]
pub(super) struct LatinHypercube {
    ranges: Vec<Range>,
    samples: u64,
    seed: u64,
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

    /// Sample `i` on axis `j`: its stratum plus a uniform offset, the (samples − 1 + i)-th draw
    /// of axis j's part of the stream (after its shuffle's draws).
    fn value(&self, j: usize, i: u64) -> f64 {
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
