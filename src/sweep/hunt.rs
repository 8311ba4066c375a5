//! Resonance hunting: each design's critical speed, found adaptively (`pantosweep hunt`).
//!
//! σ(V) of a collector is not smooth: between 36 and 50 km/h the default collector's has 16–18
//! local maxima, a step each time another finger plate enters the statistics window, so a
//! bisection or golden-section search locks onto the wrong one. The search here cannot be
//! trapped by one local maximum:
//!
//! 1. **Seeds.** A coarse grid over the range (at least [`COARSE_POINTS`] speeds, at most
//!    [`COARSE_STEP_KMH`] apart), and the speeds the modes predict: V = f_i L (V/L = f_i),
//!    V = f_i L / 2 (2V/L = f_i), V = 2 f_i L (V/L = 2 f_i, the parametric band of the
//!    periodic stiffness) and V = f_i L_b (the finger plates) for each coupled mode f_i of the
//!    design in contact with K0 (`BuiltModel::modes_hz`).
//! 2. **Rounds.** Among everything evaluated for a design, take the [`REFINE_TOP`] best local
//!    maxima of the objective (a point no worse than both neighbours in speed); bracket each by
//!    its neighbours and evaluate [`REFINE_POINTS`] evenly spaced speeds inside every bracket
//!    wider than twice the tolerance. Each round shrinks a bracket by (REFINE_POINTS + 1)/2 = 4.5.
//! 3. **Stop** when every design's top brackets are within ±tolerance of their maximum. The
//!    answer is the best point evaluated.
//!
//! The rule is "refine the best three bracketed maxima to the tolerance and keep the best": a
//! maximum that only wins after refinement is found as long as it is among the three best
//! bracketed maxima at some round. All designs advance together: each round is one batch on the
//! engine, so a hunt over 10 000 designs is a handful of batched runs.

mod job;

pub use job::{BatchDone, HuntJob, HuntOutcome};

use super::plan::{Instance, SweepPlan};
use super::SweepError;
use crate::engine::{Engine, RunResult};
use crate::model::BuiltModel;

/// The fewest coarse grid points over the speed range.
pub const COARSE_POINTS: usize = 29;
/// The widest spacing of the coarse grid, km/h: σ(V)'s local maxima (a finger plate entering
/// the window) are about 0.8 km/h apart on the default collector near 40 km/h.
pub const COARSE_STEP_KMH: f64 = 0.5;
/// Local maxima refined per design and round.
pub const REFINE_TOP: usize = 3;
/// New speeds per refined bracket and round.
pub const REFINE_POINTS: usize = 8;

/// What a hunt maximises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Objective {
    /// The largest σ of F_c (`std`).
    #[value(name = "std")]
    MaxStd,
    /// The smallest F_m − 3σ (`lower-extreme`): the speed closest to losing contact.
    #[value(name = "lower-extreme")]
    MinLowerExtreme,
    /// The largest share of the window without contact (`loss`).
    #[value(name = "loss")]
    MaxLoss,
}

impl Objective {
    pub const ALL: [Objective; 3] = [
        Objective::MaxStd,
        Objective::MinLowerExtreme,
        Objective::MaxLoss,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Objective::MaxStd => "std",
            Objective::MinLowerExtreme => "lower-extreme",
            Objective::MaxLoss => "loss",
        }
    }

    pub fn parse(name: &str) -> Option<Objective> {
        Self::ALL.into_iter().find(|o| o.name() == name)
    }

    /// The score of collector `c` of `r` (0 the leading one), `None` where `r` has no such
    /// collector. A diverged run scores +∞: it is the worst case.
    pub fn of_collector(self, r: &RunResult, c: usize) -> Option<f64> {
        if r.status != crate::engine::RunStatus::Ok {
            return Some(f64::INFINITY);
        }
        let run = match c {
            0 => r,
            _ => r.trailing.get(c - 1)?,
        };
        Some(self.one(run))
    }

    /// The score of one collector's result.
    fn one(self, c: &RunResult) -> f64 {
        match self {
            Objective::MaxStd => c.stats.std_n,
            Objective::MinLowerExtreme => -c.stats.lower_extreme_n(),
            Objective::MaxLoss => c.stats.contact_loss_pct,
        }
    }

    /// The collector of `r` that scores highest (0 the leading one, [`RunResult::trailing`]
    /// the others; the first of equals), and its score. A diverged run scores +∞: it is the
    /// worst case.
    pub fn worst(self, r: &RunResult) -> (usize, f64) {
        if r.status != crate::engine::RunStatus::Ok {
            return (0, f64::INFINITY);
        }
        let trailing = r.trailing.iter().enumerate();
        trailing.fold((0, self.one(r)), |best, (i, c)| {
            let s = self.one(c);
            if s > best.1 {
                (i + 1, s)
            } else {
                best
            }
        })
    }
}

/// The search: speed range and tolerance, km/h.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HuntSpec {
    pub min_kmh: f64,
    pub max_kmh: f64,
    /// Half-width of the final bracket, km/h (> 0).
    pub tolerance_kmh: f64,
    pub objective: Objective,
    /// The collector scored: `None` the worst of a train's (the default), `Some(c)` collector
    /// c (0 the leading one).
    pub collector: Option<usize>,
}

impl HuntSpec {
    /// The collector of `r` the search scores ([`HuntSpec::collector`]) and its score.
    pub fn scored(&self, r: &RunResult) -> (usize, f64) {
        match self.collector {
            None => self.objective.worst(r),
            Some(c) => (
                c,
                self.objective
                    .of_collector(r, c)
                    .expect("designs are checked to run the collector scored"),
            ),
        }
    }

    /// Checks the range and tolerance; the message names the option.
    pub fn validate(&self) -> Result<(), String> {
        let (lo, hi, tol) = (self.min_kmh, self.max_kmh, self.tolerance_kmh);
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
            return Err(format!(
                "--speed-kmh {lo}..{hi}: give MIN..MAX km/h with 0 ≤ MIN < MAX"
            ));
        }
        if !(tol.is_finite() && tol > 0.0 && tol < hi - lo) {
            return Err(format!(
                "--tolerance {tol}: must be > 0 and below the range's width {} km/h",
                hi - lo
            ));
        }
        Ok(())
    }
}

/// One design's answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Found {
    /// The critical speed, km/h.
    pub speed_kmh: f64,
    /// Its objective score ([`HuntSpec::scored`]).
    pub score: f64,
    /// Runs spent on this design.
    pub runs: u64,
}

/// The search on scores alone: `designs` designs, `seeds[d]` extra starting speeds of design d
/// (km/h; outside the range they are dropped), `evaluate` scoring a batch of (design, speed)
/// pairs. Returns one [`Found`] per design.
pub fn search(
    designs: usize,
    spec: &HuntSpec,
    seeds: &[Vec<f64>],
    mut evaluate: impl FnMut(&[(usize, f64)]) -> Vec<f64>,
) -> Vec<Found> {
    let (lo, hi, tol) = (spec.min_kmh, spec.max_kmh, spec.tolerance_kmh);
    // Per design: evaluated (speed, score), kept sorted by speed.
    let mut seen: Vec<Vec<(f64, f64)>> = vec![Vec::new(); designs];
    let points = COARSE_POINTS.max(((hi - lo) / COARSE_STEP_KMH).ceil() as usize + 1);
    let coarse: Vec<f64> = (0..points)
        .map(|i| lo + (hi - lo) * i as f64 / (points - 1) as f64)
        .collect();
    let mut batch: Vec<(usize, f64)> = Vec::new();
    for d in 0..designs {
        let mut start: Vec<f64> = coarse.clone();
        start.extend(
            seeds
                .get(d)
                .into_iter()
                .flatten()
                .filter(|v| (lo..=hi).contains(*v)),
        );
        start.sort_by(f64::total_cmp);
        start.dedup_by(|a, b| (*a - *b).abs() < 0.5 * tol);
        batch.extend(start.into_iter().map(|v| (d, v)));
    }
    while !batch.is_empty() {
        let scores = evaluate(&batch);
        for (&(d, v), s) in batch.iter().zip(scores) {
            let at = seen[d].partition_point(|(u, _)| *u < v);
            seen[d].insert(at, (v, s));
        }
        batch.clear();
        for (d, points) in seen.iter().enumerate() {
            for (left, right) in top_brackets(points, lo, hi) {
                if right - left <= 2.0 * tol {
                    continue;
                }
                for k in 1..=REFINE_POINTS {
                    let v = left + (right - left) * k as f64 / (REFINE_POINTS + 1) as f64;
                    let near = points.iter().any(|(u, _)| (u - v).abs() < 0.25 * tol);
                    if !near {
                        batch.push((d, v));
                    }
                }
            }
        }
    }
    seen.iter()
        .map(|points| {
            let best = points
                .iter()
                .copied()
                .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.total_cmp(&a.0)))
                .expect("every design has its coarse grid");
            Found {
                speed_kmh: best.0,
                score: best.1,
                runs: points.len() as u64,
            }
        })
        .collect()
}

/// The brackets (left, right neighbour speeds) of the [`REFINE_TOP`] best local maxima of
/// `points` (sorted by speed); a maximum at an end of the range is bracketed by the range's end.
fn top_brackets(points: &[(f64, f64)], lo: f64, hi: f64) -> Vec<(f64, f64)> {
    let n = points.len();
    let mut maxima: Vec<usize> = (0..n)
        .filter(|&i| {
            let s = points[i].1;
            (i == 0 || s >= points[i - 1].1) && (i + 1 == n || s >= points[i + 1].1)
        })
        .collect();
    maxima.sort_by(|&a, &b| points[b].1.total_cmp(&points[a].1));
    maxima
        .into_iter()
        .take(REFINE_TOP)
        .map(|i| {
            let left = if i == 0 { lo } else { points[i - 1].0 };
            let right = if i + 1 == n { hi } else { points[i + 1].0 };
            (left, right)
        })
        .collect()
}

/// The speeds (km/h) where an excitation frequency of `p` meets one of its coupled modes:
/// V/L = f_i, 2V/L = f_i, V/L = 2 f_i and V/L_b = f_i.
pub fn mode_seeds(p: &BuiltModel) -> Vec<f64> {
    let (l, lb) = (p.catenary.span, p.track.beam_length);
    p.modes_hz()
        .into_iter()
        .flat_map(|f| [f * l, 0.5 * f * l, 2.0 * f * l, f * lb])
        .map(|v_mps| v_mps * 3.6)
        .collect()
}

/// The excitation that matches speed `speed_kmh` for `p`: of V/L = f_i, 2V/L = f_i,
/// V/L = 2 f_i and V/L_b = f_i, the nearest (relatively) to a coupled mode, as text with its
/// mismatch, e.g. `V/L = 13.07 Hz ≈ mode 1 (13.53 Hz, -3.4 %)`. Always the nearest: read the
/// mismatch before calling it the cause.
pub fn matching_excitation(p: &BuiltModel, speed_kmh: f64) -> String {
    let v = speed_kmh / 3.6;
    let excitations = [
        ("V/L", v / p.catenary.span, 1.0),
        ("2V/L", 2.0 * v / p.catenary.span, 1.0),
        ("V/L = 2 f_i: V/L", v / p.catenary.span, 2.0),
        ("V/L_b", v / p.track.beam_length, 1.0),
    ];
    let modes = p.modes_hz();
    let mut best: Option<(f64, String)> = None;
    for (name, f, times) in excitations {
        for (i, m) in modes.iter().enumerate() {
            let target = times * m;
            let mismatch = (f - target).abs() / target;
            if best.as_ref().is_none_or(|(b, _)| mismatch < *b) {
                let text = format!(
                    "{name} = {f:.2} Hz ≈ {}mode {} ({m:.2} Hz, {:+.1} %)",
                    if times == 1.0 { "" } else { "2 × " },
                    i + 1,
                    100.0 * (f - target) / target
                );
                best = Some((mismatch, text));
            }
        }
    }
    best.map(|(_, t)| t).unwrap_or_else(|| "none".into())
}

/// Whether `plan` can be hunted: it must not sweep the speed (the hunt searches it) and it runs
/// the linear model only (the hunt batches it on the chosen engine).
pub fn check_plan(plan: &SweepPlan) -> Result<(), SweepError> {
    let invalid = |key: &str, value: &str, reason: &str| SweepError::Invalid {
        file: plan.source.clone(),
        line: None,
        key: key.into(),
        value: value.into(),
        reason: reason.into(),
    };
    if plan.axes.iter().any(|a| a == "simulation.speed_kmh") {
        return Err(invalid(
            "axis",
            "simulation.speed_kmh",
            "hunt searches the speed itself: remove the speed axis (give --speed-kmh MIN..MAX)",
        ));
    }
    if plan.models.iter().any(|m| *m != super::plan::Model::Linear) {
        return Err(invalid(
            "models",
            "\"nonlinear\"",
            "hunt runs the linear model (batched on the engine): give models = [\"linear\"]",
        ));
    }
    Ok(())
}

/// One design's hunt, with the run at its critical speed.
#[derive(Debug, Clone)]
pub struct HuntRow {
    /// The design (the plan's instance) it belongs to.
    pub design: usize,
    pub found: Found,
    /// The run at the critical speed.
    pub result: RunResult,
    pub excitation: String,
}

/// Hunts every instance of `plan` (its designs: the plan must not sweep
/// `simulation.speed_kmh`) on `engine`, every design advancing together. `progress` gets the
/// runs done so far.
pub fn hunt(
    plan: &SweepPlan,
    engine: &Engine,
    spec: &HuntSpec,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<HuntRow>, SweepError> {
    hunt_designs(plan, &plan.all_instances()?, engine, spec, progress)
}

/// [`hunt`] for the designs `instances` (of `plan`) only, one [`HuntRow`] each, in their order;
/// [`HuntRow::design`] is the instance's id in the plan.
pub fn hunt_designs(
    plan: &SweepPlan,
    instances: &[Instance],
    engine: &Engine,
    spec: &HuntSpec,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<HuntRow>, SweepError> {
    check_plan(plan)?;
    // A measured profile must cover the run at every speed searched: on the stiffness rail the
    // run's length grows with the speed, up to the range's top.
    for i in instances {
        if let Some(c) = spec.collector {
            let runs = i.model.train.collectors();
            if c >= runs {
                return Err(SweepError::Invalid {
                    file: plan.source.clone(),
                    line: None,
                    key: "--collector".into(),
                    value: c.to_string(),
                    reason: format!(
                        "design {} runs {runs} collector(s), numbered from 0 (the leading one)",
                        i.id
                    ),
                });
            }
        }
        let mut fastest = i.model.params().clone();
        fastest.simulation.speed_kmh = spec.max_kmh;
        crate::model::build::check_profile_covers(&fastest).map_err(|e| SweepError::Invalid {
            file: plan.source.clone(),
            line: None,
            key: e.key().to_string(),
            value: e.value(),
            reason: format!(
                "at {} km/h, the top of --speed-kmh: {}",
                spec.max_kmh,
                e.reason()
            ),
        })?;
    }
    let designs: Vec<&BuiltModel> = instances.iter().map(|i| &i.model).collect();
    let seeds: Vec<Vec<f64>> = designs.iter().map(|p| mode_seeds(p)).collect();
    let mut runs = 0u64;
    let mut failure: Option<SweepError> = None;
    // Every result kept, to report the one at each critical speed without running it again.
    let mut results: Vec<Vec<(f64, RunResult)>> = vec![Vec::new(); designs.len()];
    let found = search(designs.len(), spec, &seeds, |batch| {
        if failure.is_some() {
            return vec![f64::NEG_INFINITY; batch.len()];
        }
        // Each design at each speed is built again through the plan's rails: nothing derived
        // from the speed is carried over, and the rails are shared.
        let params: Result<Vec<BuiltModel>, SweepError> = batch
            .iter()
            .map(|&(d, v)| {
                let mut p = designs[d].params().clone();
                p.simulation.speed_kmh = v;
                crate::model::build_in(&p, plan.rails()).map_err(|e| SweepError::Invalid {
                    file: plan.source.clone(),
                    line: None,
                    key: e.key().to_string(),
                    value: e.value(),
                    reason: format!("design {d} at {v} km/h: {}", e.reason()),
                })
            })
            .collect();
        let params = match params {
            Ok(p) => p,
            Err(e) => {
                failure = Some(e);
                return vec![f64::NEG_INFINITY; batch.len()];
            }
        };
        match engine.run_linear(&params, plan.precision, &|n| progress(runs + n as u64)) {
            Ok(out) => {
                runs += batch.len() as u64;
                batch
                    .iter()
                    .zip(out)
                    .map(|(&(d, v), r)| {
                        let s = spec.scored(&r).1;
                        results[d].push((v, r));
                        s
                    })
                    .collect()
            }
            Err(e) => {
                failure = Some(e.into());
                vec![f64::NEG_INFINITY; batch.len()]
            }
        }
    });
    if let Some(e) = failure {
        return Err(e);
    }
    Ok(found
        .into_iter()
        .enumerate()
        .map(|(d, f)| {
            let result = results[d]
                .iter()
                .find(|(v, _)| *v == f.speed_kmh)
                .map(|(_, r)| r.clone())
                .expect("the critical speed was run");
            HuntRow {
                design: instances[d].id as usize,
                excitation: matching_excitation(designs[d], f.speed_kmh),
                found: f,
                result,
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic σ(V) with steps and several local maxima: a broad bump at 38 km/h, a narrow
    /// higher spike at 46.373 km/h, and a staircase of small steps everywhere.
    fn synthetic(v: f64) -> f64 {
        let broad = 2.0 * (-((v - 38.0) / 3.0).powi(2)).exp();
        let spike = 2.6 * (-((v - 46.373) / 0.15).powi(2)).exp();
        let steps = 0.05 * (v * 1.7).floor() % 0.3;
        broad + spike + steps
    }

    #[test]
    fn the_search_finds_the_global_maximum_among_many_local_ones() {
        let spec = HuntSpec {
            min_kmh: 36.0,
            max_kmh: 50.0,
            tolerance_kmh: 0.01,
            objective: Objective::MaxStd,
            collector: None,
        };
        let found = search(1, &spec, &[vec![]], |batch| {
            batch.iter().map(|&(_, v)| synthetic(v)).collect()
        });
        // The reference: a 0.001 km/h grid.
        let grid = (0..=14_000)
            .map(|i| 36.0 + i as f64 * 0.001)
            .max_by(|a, b| synthetic(*a).total_cmp(&synthetic(*b)))
            .unwrap();
        println!(
            "found {:.4} km/h in {} runs; grid {grid:.4}",
            found[0].speed_kmh, found[0].runs
        );
        assert!(
            (found[0].speed_kmh - grid).abs() <= 0.02,
            "{found:?} vs {grid}"
        );
        assert!(found[0].runs <= 140);
    }

    #[test]
    fn bad_ranges_and_tolerances_name_the_option() {
        let ok = HuntSpec {
            min_kmh: 36.0,
            max_kmh: 50.0,
            tolerance_kmh: 0.01,
            objective: Objective::MaxStd,
            collector: None,
        };
        assert!(ok.validate().is_ok());
        for (bad, word) in [
            (
                HuntSpec {
                    max_kmh: 30.0,
                    ..ok
                },
                "--speed-kmh",
            ),
            (
                HuntSpec {
                    min_kmh: -1.0,
                    ..ok
                },
                "--speed-kmh",
            ),
            (
                HuntSpec {
                    tolerance_kmh: 0.0,
                    ..ok
                },
                "--tolerance",
            ),
            (
                HuntSpec {
                    tolerance_kmh: 20.0,
                    ..ok
                },
                "--tolerance",
            ),
        ] {
            let e = bad.validate().unwrap_err();
            assert!(e.contains(word), "{e}");
        }
        assert_eq!(Objective::parse("loss"), Some(Objective::MaxLoss));
        assert_eq!(Objective::parse("sigma"), None);
    }
}
