//! The swept values of instance i, from i alone: the product's mixed-radix digits, the zip's
//! index, the Latin hypercube's strata. Memory is the axes' value lists, and for a hypercube
//! one stratum index (`u32`) per sample and axis.

use super::super::spec::Range;
use super::design::{Morris, Saltelli};
use super::sampling::LatinHypercube;
use serde::Serialize;

/// The instances' swept values by id (the canonical expansion of the plan's module doc).
#[derive(Debug, Clone)]
pub(super) enum Space {
    /// The product of the lists, row-major: the last axis varies fastest.
    Product(Vec<Vec<toml::Value>>),
    /// Value i of every list (all of one length; no lists: one instance).
    Zip(Vec<Vec<toml::Value>>),
    Lhs(LatinHypercube),
    /// Saltelli's design over range axes, for Sobol indices.
    Saltelli(Saltelli),
    /// Morris's trajectories over range axes, for elementary effects.
    Morris(Morris),
}

impl Space {
    /// The number of instances.
    pub(super) fn len(&self) -> u64 {
        match self {
            Space::Product(lists) => lists.iter().map(|l| l.len() as u64).product(),
            Space::Zip(lists) => lists.first().map_or(1, |l| l.len() as u64),
            Space::Lhs(h) => h.samples,
            Space::Saltelli(d) => d.len(),
            Space::Morris(d) => d.len(),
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
            Space::Saltelli(d) => d.values(id).into_iter().map(toml::Value::Float).collect(),
            Space::Morris(d) => d.values(id).into_iter().map(toml::Value::Float).collect(),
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
            Space::Lhs(h) => h.extreme_samples().into_iter().map(|(_, i)| i).collect(),
            Space::Saltelli(d) => d.extreme_ids(),
            Space::Morris(d) => d.extreme_ids(),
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
            Space::Lhs(_) | Space::Saltelli(_) | Space::Morris(_) => {
                let (name, ranges, samples, seed) = self.sampled().expect("a sampled space");
                s.push_str(&format!("{name} samples={samples} seed={seed}\n"));
                for (key, r) in keys.iter().zip(ranges) {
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

impl Space {
    /// A sampled space's combination name, ranges (in axis order), sample count (base samples
    /// or trajectories) and seed; `None` for a product or zip.
    pub(super) fn sampled(&self) -> Option<(&'static str, &[Range], u64, u64)> {
        match self {
            Space::Product(_) | Space::Zip(_) => None,
            Space::Lhs(h) => Some(("lhs", &h.ranges[..], h.samples, h.seed)),
            Space::Saltelli(d) => {
                let h = d.base();
                Some(("saltelli", &h.ranges[..d.factors()], h.samples, h.seed))
            }
            Space::Morris(d) => Some(("morris", d.ranges(), d.trajectories(), d.seed())),
        }
    }
}

fn json<T: Serialize>(v: &T) -> String {
    serde_json::to_string(v).expect("plan values serialise")
}
