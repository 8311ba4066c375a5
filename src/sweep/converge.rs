//! Convergence studies (`pantosweep converge`, a sweep's `check_convergence`): a case run as
//! given and again with each numerical choice refined on its own, every run in one engine batch,
//! each statistic's relative change per refinement, and a verdict (docs/model.md §6, "Numerical
//! resolution").
//!
//! The choices ([`Choice`]):
//!
//! - `modes`: the dynamic rail's retained modes × 2 (at most the FE model's free dofs);
//! - `elements_per_span`: the dynamic rail's mesh × 2, keeping the modes up to the base's highest
//!   retained frequency (every mode where the base keeps every one), so that the mesh alone
//!   changes;
//! - `dt`: the time step / 2 (every model).
//!
//! A ladder of `levels` runs per choice (the base and `levels − 1` refinements) also gives the
//! observed order of convergence of the halved lengths (h, Δt): `p = log2(|S₀ − S₁| / |S₁ − S₂|)`.
//!
//! A statistic's change is `|S₁ − S₀| / d`, where d is its own base value |S₀|, except that σ's
//! is at least 0.1 % of F_m (a nearly constant force is not judged on its noise) and the
//! minimum's at least 10 % of F_m (it reaches 0 at a loss of contact). On a train of several
//! collectors, each statistic's change is the largest over the collectors, and its order is
//! that collector's: a study converges when every collector's statistics do.

use crate::engine::{RunResult, RunStatus};
use crate::model::rail_dynamic::{DynamicRailSpec, MAX_ELEMENTS};
use crate::model::{BuiltModel, RailBank};
use crate::params::{Params, RailModel};

/// A numerical choice a study refines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Choice {
    Modes,
    ElementsPerSpan,
    Dt,
}

impl Choice {
    /// Every choice, in the order a study runs them.
    pub const ALL: [Choice; 3] = [Choice::Modes, Choice::ElementsPerSpan, Choice::Dt];

    /// The name in `--refine` and in `--json`'s `what`.
    pub fn name(self) -> &'static str {
        match self {
            Choice::Modes => "modes",
            Choice::ElementsPerSpan => "elements_per_span",
            Choice::Dt => "dt",
        }
    }

    /// The parameter key it sets.
    pub fn key(self) -> &'static str {
        match self {
            Choice::Modes => "catenary.modes",
            Choice::ElementsPerSpan => "catenary.elements_per_span",
            Choice::Dt => "simulation.dt",
        }
    }

    /// The choice named `name` ([`Choice::name`]).
    pub fn parse(name: &str) -> Option<Choice> {
        Choice::ALL.into_iter().find(|c| c.name() == name)
    }

    /// Whether it applies to `p`: the modes and the mesh are the dynamic rail's.
    pub fn applies_to(self, p: &Params) -> bool {
        match self {
            Choice::Modes | Choice::ElementsPerSpan => p.catenary.model == RailModel::Dynamic,
            Choice::Dt => true,
        }
    }

    /// Its value in `p`.
    pub fn value(self, p: &Params) -> f64 {
        match self {
            Choice::Modes => p.catenary.modes.map_or(f64::NAN, f64::from),
            Choice::ElementsPerSpan => f64::from(p.catenary.elements_per_span),
            Choice::Dt => p.simulation.dt,
        }
    }

    /// `p` with this choice refined once, built through `rails`; `None` where it cannot be
    /// refined further (every free dof kept, or the mesh at [`MAX_ELEMENTS`]).
    pub fn refine(
        self,
        p: &BuiltModel,
        rails: &RailBank,
    ) -> Result<Option<BuiltModel>, crate::model::ModelError> {
        let mut q = p.params().clone();
        match self {
            Choice::Modes => {
                let Some((spec, dofs)) = rail_dofs(p) else {
                    return Ok(None);
                };
                if spec.modes >= dofs {
                    return Ok(None);
                }
                q.catenary.modes = Some((2 * spec.modes).min(dofs) as u32);
            }
            Choice::ElementsPerSpan => {
                let Some((spec, dofs)) = rail_dofs(p) else {
                    return Ok(None);
                };
                let finer = DynamicRailSpec {
                    elements_per_span: 2 * spec.elements_per_span,
                    ..spec
                };
                if finer.spans * finer.elements_per_span > MAX_ELEMENTS {
                    return Ok(None);
                }
                let finer_dofs = finer.free_dofs();
                let modes = if spec.modes >= dofs {
                    finer_dofs
                } else {
                    let invalid = |count: usize| {
                        move |e: crate::model::rail_dynamic::DynamicRailError| {
                            crate::model::ModelError::invalid(
                                "catenary.elements_per_span",
                                count,
                                e.to_string(),
                            )
                        }
                    };
                    let omega_top =
                        p.dynamic_rail().expect("a built dynamic rail").omegas()[spec.modes - 1];
                    let f_top = omega_top / std::f64::consts::TAU;
                    rails
                        .modes_at_or_below_hz(&finer, f_top * (1.0 + 1e-9))
                        .map_err(invalid(finer.elements_per_span))?
                        .max(spec.modes)
                        .min(finer_dofs)
                };
                q.catenary.elements_per_span = finer.elements_per_span as u32;
                q.catenary.modes = Some(modes as u32);
            }
            Choice::Dt => q.simulation.dt = p.simulation.dt / 2.0,
        }
        crate::model::build_in(&q, rails).map(Some)
    }
}

/// The dynamic rail of `p` and its free dofs.
fn rail_dofs(p: &Params) -> Option<(DynamicRailSpec, usize)> {
    if p.catenary.model != RailModel::Dynamic {
        return None;
    }
    let spec = DynamicRailSpec::of(&p.catenary).ok()?;
    Some((spec, spec.free_dofs()))
}

/// The statistics a study compares, by their names in `simulate --json`.
pub const STATISTICS: [&str; 4] = ["mean_n", "std_n", "max_n", "min_n"];

fn statistic(r: &RunResult, name: &str) -> f64 {
    let s = &r.stats;
    match name {
        "mean_n" => s.mean_n,
        "std_n" => s.std_n,
        "max_n" => s.max_n,
        "min_n" => s.min_n,
        _ => unreachable!("one of STATISTICS"),
    }
}

/// The scale a change of `name` is divided by (the module doc).
fn scale(base: &RunResult, name: &str) -> f64 {
    let own = statistic(base, name).abs();
    let mean = base.stats.mean_n.abs();
    match name {
        "std_n" => own.max(1e-3 * mean),
        "min_n" => own.max(0.1 * mean),
        _ => own,
    }
}

/// The results of `r`'s collectors: the leading one's, then each trailing one's.
fn collectors(r: &RunResult) -> impl Iterator<Item = &RunResult> {
    std::iter::once(r).chain(r.trailing.iter())
}

/// The largest change of `name` from `from` to `to` over their collectors (a NaN first), and
/// the collector it is of.
fn worst_change(from: &RunResult, to: &RunResult, name: &str) -> (usize, f64) {
    collectors(from)
        .zip(collectors(to))
        .map(|(a, b)| (statistic(b, name) - statistic(a, name)).abs() / scale(a, name))
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |worst, (c, d)| {
            if !worst.1.is_nan() && (d.is_nan() || d > worst.1) {
                (c, d)
            } else {
                worst
            }
        })
}

/// Collector `c`'s result of `r` (0 the leading one).
fn collector(r: &RunResult, c: usize) -> &RunResult {
    collectors(r)
        .nth(c)
        .expect("the runs of a study share their train")
}

/// One choice's runs: the base's value, then each refinement's.
#[derive(Debug, Clone)]
pub struct Ladder {
    pub choice: Choice,
    /// The refined parameter sets, coarsest first (the base is not among them).
    pub levels: Vec<BuiltModel>,
}

/// A planned study: the base and a ladder per choice; [`Study::runs`] is the batch to run.
#[derive(Debug, Clone)]
pub struct Study {
    pub base: BuiltModel,
    pub ladders: Vec<Ladder>,
}

/// Why a study cannot be planned (the user's fault: exit status 2).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StudyError {
    #[error("--refine {0}: {1}")]
    NotApplicable(&'static str, String),
    #[error("nothing to refine: {0}")]
    Nothing(String),
    #[error("--levels {0}: must be 2 (the case and one refinement) to 4")]
    Levels(usize),
    #[error("{0}")]
    Model(String),
}

impl Study {
    /// The study of `base` (built) over `choices` (each once; empty: every choice that applies),
    /// with `levels` runs per choice counting the base (2 to 4).
    pub fn plan(base: &BuiltModel, choices: &[Choice], levels: usize) -> Result<Study, StudyError> {
        // The refinements are built on the base's rails where they leave them alone (Δt/2).
        let rails = RailBank::new();
        rails.keep(base);
        if !(2..=4).contains(&levels) {
            return Err(StudyError::Levels(levels));
        }
        let asked: Vec<Choice> = if choices.is_empty() {
            Choice::ALL
                .into_iter()
                .filter(|c| c.applies_to(base))
                .collect()
        } else {
            for &c in choices {
                if !c.applies_to(base) {
                    return Err(StudyError::NotApplicable(
                        c.name(),
                        format!(
                            "{} is the dynamic rail's (catenary.model = \"dynamic\"); this case \
                             runs on the stiffness rail, where only dt applies",
                            c.key()
                        ),
                    ));
                }
            }
            choices.to_vec()
        };
        let mut ladders = Vec::new();
        let mut at_limit = Vec::new();
        for choice in asked {
            let mut levels_of = Vec::new();
            let mut last = base.clone();
            while levels_of.len() + 1 < levels {
                match choice
                    .refine(&last, &rails)
                    .map_err(|e| StudyError::Model(e.to_string()))?
                {
                    Some(next) => {
                        levels_of.push(next.clone());
                        last = next;
                    }
                    None => break,
                }
            }
            if levels_of.is_empty() {
                at_limit.push(format!("{} = {}", choice.key(), choice.value(base)));
            } else {
                ladders.push(Ladder {
                    choice,
                    levels: levels_of,
                });
            }
        }
        if ladders.is_empty() {
            return Err(StudyError::Nothing(format!(
                "{} cannot be refined further (every free dof kept, or {MAX_ELEMENTS} elements)",
                at_limit.join(", ")
            )));
        }
        Ok(Study {
            base: base.clone(),
            ladders,
        })
    }

    /// The number of [`Study::runs`]: the base and every ladder's levels.
    pub fn run_count(&self) -> usize {
        1 + self.ladders.iter().map(|l| l.levels.len()).sum::<usize>()
    }

    /// Every run of the study, the base first, then each ladder's levels in order.
    pub fn runs(&self) -> Vec<BuiltModel> {
        std::iter::once(self.base.clone())
            .chain(self.ladders.iter().flat_map(|l| l.levels.iter().cloned()))
            .collect()
    }

    /// The report of the study from the results of [`Study::runs`], in its order.
    ///
    /// # Panics
    ///
    /// If `results` does not hold one result per run.
    pub fn evaluate(&self, results: &[RunResult], tolerance: f64) -> Report {
        assert_eq!(results.len(), self.run_count(), "one result per run");
        let base = &results[0];
        let mut refinements = Vec::new();
        let mut next = 1;
        for ladder in &self.ladders {
            let mut chain: Vec<(&BuiltModel, &RunResult)> = vec![(&self.base, base)];
            for p in &ladder.levels {
                chain.push((p, &results[next]));
                next += 1;
            }
            for i in 1..chain.len() {
                let (from_p, from_r) = chain[i - 1];
                let (to_p, to_r) = chain[i];
                let worst: Vec<(&'static str, (usize, f64))> = STATISTICS
                    .iter()
                    .map(|&s| (s, worst_change(from_r, to_r, s)))
                    .collect();
                let changes = worst.iter().map(|&(s, (_, d))| (s, d)).collect();
                let order = (i >= 2).then(|| {
                    let (_, before) = chain[i - 2];
                    worst
                        .iter()
                        .filter_map(|&(s, (c, _))| {
                            let (before, from, to) = (
                                collector(before, c),
                                collector(from_r, c),
                                collector(to_r, c),
                            );
                            let d1 = (statistic(from, s) - statistic(before, s)).abs();
                            let d2 = (statistic(to, s) - statistic(from, s)).abs();
                            (d1 > 0.0 && d2 > 0.0).then(|| (s, (d1 / d2).log2()))
                        })
                        .collect()
                });
                refinements.push(Refinement {
                    what: ladder.choice,
                    from: ladder.choice.value(from_p),
                    to: ladder.choice.value(to_p),
                    ok: from_r.status == RunStatus::Ok && to_r.status == RunStatus::Ok,
                    changes,
                    order,
                });
            }
        }
        let first: Vec<&Refinement> = self
            .ladders
            .iter()
            .filter_map(|l| refinements.iter().find(|r| r.what == l.choice))
            .collect();
        let converged = base.status == RunStatus::Ok
            && first
                .iter()
                .all(|r| r.ok && r.changes.iter().all(|(_, c)| *c <= tolerance));
        Report {
            converged,
            tolerance,
            base_ok: base.status == RunStatus::Ok,
            refinements,
        }
    }
}

/// One refinement's outcome: from one level of its ladder to the next.
#[derive(Debug, Clone, PartialEq)]
pub struct Refinement {
    pub what: Choice,
    /// The choice's value before and after (modes, elements per span, Δt in s).
    pub from: f64,
    pub to: f64,
    /// Both runs finished (neither diverged).
    pub ok: bool,
    /// Each statistic's relative change (the module doc), by name.
    pub changes: Vec<(&'static str, f64)>,
    /// From the second refinement of a ladder on: each statistic's observed order.
    pub order: Option<Vec<(&'static str, f64)>>,
}

impl Refinement {
    /// The statistic that changed most, and its change.
    /// (A NaN change, 0/0 of a force that is 0 throughout, comes first.)
    pub fn largest(&self) -> (&'static str, f64) {
        self.changes
            .iter()
            .copied()
            .fold(("", f64::NEG_INFINITY), |a, b| {
                if b.1.is_nan() || (!a.1.is_nan() && b.1 > a.1) {
                    b
                } else {
                    a
                }
            })
    }
}

/// What a study found.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// The base run and each choice's first refinement finished, and every statistic of those
    /// refinements changed by at most `tolerance`.
    pub converged: bool,
    pub tolerance: f64,
    /// The base run finished (did not diverge).
    pub base_ok: bool,
    /// Every step of every ladder, ladder by ladder.
    pub refinements: Vec<Refinement>,
}

impl Report {
    /// The first refinement of each choice whose change exceeds the tolerance (or whose runs
    /// diverged): the choices to raise.
    pub fn to_raise(&self) -> Vec<&Refinement> {
        let mut seen = Vec::new();
        let mut out = Vec::new();
        for r in &self.refinements {
            if seen.contains(&r.what) {
                continue;
            }
            seen.push(r.what);
            if !r.ok
                || r.changes
                    .iter()
                    .any(|(_, c)| c.is_nan() || *c > self.tolerance)
            {
                out.push(r);
            }
        }
        out
    }

    /// The `--json` object: `{"converged", "tolerance", "refinements": [{"what", "from", "to",
    /// "changes": {statistic: change}, "order"?: {statistic: p}}]}`.
    pub fn to_json(&self) -> serde_json::Value {
        let map = |pairs: &[(&str, f64)]| -> serde_json::Map<String, serde_json::Value> {
            pairs
                .iter()
                .map(|(k, v)| (k.to_string(), json_number(*v)))
                .collect()
        };
        let refinements: Vec<serde_json::Value> = self
            .refinements
            .iter()
            .map(|r| {
                let mut o = serde_json::Map::new();
                o.insert("what".into(), r.what.name().into());
                o.insert("from".into(), json_number(r.from));
                o.insert("to".into(), json_number(r.to));
                o.insert("diverged".into(), (!r.ok).into());
                o.insert("changes".into(), map(&r.changes).into());
                if let Some(order) = &r.order {
                    o.insert("order".into(), map(order).into());
                }
                o.into()
            })
            .collect();
        serde_json::json!({
            "converged": self.converged,
            "tolerance": self.tolerance,
            "refinements": refinements,
        })
    }
}

/// `v` as a JSON number; `null` where it is not finite.
fn json_number(v: f64) -> serde_json::Value {
    serde_json::Number::from_f64(v).map_or(serde_json::Value::Null, Into::into)
}
