//! Running a plan: this shard's instances cut into chunks, each chunk run on the selected
//! engine with every model of the plan, its rows handed once to the results store
//! ([`crate::output::store`], which owns the on-disk layout, the `--resume` checks, the atomic
//! part files and the merge; its module docs describe the layout).
//!
//! The engines are called in one place, [`run_instances`].

use super::plan::{Instance, Model, SweepPlan};
use super::shard::Shard;
use super::SweepError;
use crate::engine::Engine;
use crate::model::modes::collector_modes_hz;
use crate::model::BuiltModel;
use crate::output::parquet::{meta, ResultRow};
use crate::output::store::{Layout, Store, StoreSpec};
use crate::output::summary::RunSummary;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// `--out`: a `.parquet` file or a folder.
    pub out: PathBuf,
    pub shard: Shard,
    /// Keep complete parts of this plan and run the rest.
    pub resume: bool,
    /// With `resume`, keep parts written by another build too (recording every build).
    pub allow_mixed_builds: bool,
    /// Draw a progress bar on stderr.
    pub progress: bool,
    /// Set (by a SIGTERM handler) to stop before the next part: the run then ends with
    /// [`SweepError::Interrupted`], its complete parts kept for `--resume` (a signal during the
    /// last part lets the run finish).
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunOutcome {
    /// Rows (instances × models × collectors) of this shard.
    pub rows: u64,
    pub parts_written: usize,
    pub parts_skipped: usize,
    /// The folder of this shard's parts (removed after a merge).
    pub shard_dir: PathBuf,
    /// The merged file, when one was written (or found complete).
    pub merged: Option<PathBuf>,
    /// `--resume` found the merged result already complete.
    pub already_complete: bool,
    /// The time [`SweepPlan::check`] took over this shard's instances, before anything was
    /// written.
    pub checked_in: std::time::Duration,
}

/// The source revision this binary was built from, captured at build time (`build.rs`):
/// `git rev-parse HEAD`, with `+dirty` when tracked files differed from it, or the build's
/// `PANTOSWEEP_GIT_REVISION`, or `unknown`. Where the binary runs does not matter.
pub fn git_revision() -> String {
    env!("PANTOSWEEP_BUILD_REVISION").to_string()
}

/// The metadata every file of this plan carries.
pub fn plan_metadata(plan: &SweepPlan, engine: &Engine) -> BTreeMap<String, String> {
    let models: Vec<&str> = plan.models.iter().map(|m| m.name()).collect();
    let dt = if plan.axes.iter().any(|a| a == "simulation.dt") {
        "swept".to_string()
    } else {
        plan.base.simulation.dt.to_string()
    };
    BTreeMap::from([
        (
            meta::VERSION.to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
        (meta::GIT_REVISION.to_string(), git_revision()),
        (meta::PLAN_HASH.to_string(), plan.hash().to_string()),
        (
            meta::SWEEP_FILE.to_string(),
            plan.source.display().to_string(),
        ),
        (meta::ENGINE.to_string(), engine.name().to_string()),
        (
            meta::ADAPTER.to_string(),
            engine.adapter().unwrap_or_else(|| "none".into()),
        ),
        (
            meta::PRECISION.to_string(),
            plan.precision.name().to_string(),
        ),
        (meta::DT.to_string(), dt),
        (
            meta::AXES.to_string(),
            serde_json::to_string(&plan.axes).expect("strings serialise"),
        ),
        (
            meta::MODELS.to_string(),
            serde_json::to_string(&models).expect("strings serialise"),
        ),
        (meta::COMBINE.to_string(), plan.combine.name().to_string()),
        (meta::INSTANCES.to_string(), plan.len().to_string()),
        (meta::BASE_PARAMS.to_string(), plan.base_toml()),
    ])
}

/// The coupled modes of `model` on `built`, Hz: [`BuiltModel::modes_hz`] for the linear model;
/// for the nonlinear model, those of its frame linearised at its working angle (docs/model.md
/// §5, paper Eq. 6), which follow `frame.*` (empty when the frame cannot be built: that run is
/// diverged).
pub fn model_modes_hz(model: Model, built: &BuiltModel) -> Vec<f64> {
    match model {
        Model::Linear => built.modes_hz(),
        Model::Nonlinear => crate::integrate::nonlinear::NonlinearModel::new(built)
            .map(|m| collector_modes_hz(&m.linearized_params(built), built.catenary().k0))
            .unwrap_or_default(),
    }
}

/// Runs `instances` with every model of the plan: rows sorted by instance, then model, then
/// collector (a train has one row per collector, [`RunSummary::per_collector`]).
/// `progress` receives the number of rows finished in this call.
pub fn run_instances(
    plan: &SweepPlan,
    engine: &Engine,
    instances: &[Instance],
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<ResultRow>, SweepError> {
    let params: Vec<BuiltModel> = instances.iter().map(|i| i.model.clone()).collect();
    let mut per_model = Vec::with_capacity(plan.models.len());
    for (m, model) in plan.models.iter().enumerate() {
        let offset = m * instances.len();
        let results = match model {
            Model::Linear => {
                engine.run_linear(&params, plan.precision, &|n| progress(offset + n))?
            }
            // The multibody frame runs on the rayon CPU engine whatever the linear engine is.
            Model::Nonlinear => {
                crate::engine::cpu::run_nonlinear(&params, &|n| progress(offset + n))
            }
        };
        per_model.push(results);
    }
    let mut rows = Vec::with_capacity(instances.len() * plan.models.len());
    for (k, inst) in instances.iter().enumerate() {
        for (m, model) in plan.models.iter().enumerate() {
            let summaries = RunSummary::per_collector(
                model.name(),
                inst.model.simulation.speed_kmh,
                &per_model[m][k],
                &model_modes_hz(*model, &inst.model),
            );
            rows.extend(summaries.into_iter().map(|summary| ResultRow {
                instance_id: inst.id,
                values: inst.values.clone(),
                summary,
            }));
        }
    }
    Ok(rows)
}

/// Runs this shard of `plan` on `engine`, writing part files (and, unsharded in `.parquet`
/// mode, the merged file) through the results store. All checks on existing output happen
/// before anything is written ([`Store::open`]).
pub fn run(plan: &SweepPlan, engine: &Engine, opts: &RunOptions) -> Result<RunOutcome, SweepError> {
    let mine = opts.shard.ids(plan.len());
    // Every instance this shard writes is checked before anything is written.
    let checking = std::time::Instant::now();
    plan.check(mine.par_iter(), |i| engine_can_run(plan, engine, i))?;
    let checked_in = checking.elapsed();
    let rows = plan.rows_of(mine.iter());
    let chunks = mine.chunks(plan.chunk_size);
    let chunk_rows = |c: usize| plan.rows_of(mine.chunk(c, plan.chunk_size).iter()) as usize;
    let spec = StoreSpec {
        plan_hash: plan.hash().to_string(),
        shard: opts.shard.id(),
        chunk_size: plan.chunk_size,
        chunk_rows: (0..chunks).map(chunk_rows).collect(),
        axes: plan.axes.clone(),
        metadata: plan_metadata(plan, engine),
        allow_mixed_builds: opts.allow_mixed_builds,
    };
    let mut store = Store::open(&Layout::for_out(&opts.out), spec, opts.resume)?;

    let todo: Vec<usize> = (0..chunks).filter(|&c| !store.is_done(c)).collect();
    let bar = progress_bar(opts.progress && !todo.is_empty(), rows);
    bar.set_position(rows - todo.iter().map(|&c| chunk_rows(c) as u64).sum::<u64>());
    for &c in &todo {
        // A SIGTERM stops before the next part: the parts written stay, the run is resumable.
        let stopping = opts
            .stop
            .as_ref()
            .is_some_and(|s| s.load(std::sync::atomic::Ordering::SeqCst));
        if stopping {
            bar.finish_and_clear();
            let left = (0..chunks).filter(|&k| !store.is_done(k)).count();
            return Err(SweepError::Interrupted {
                shard_dir: store.shard_dir(),
                parts_left: left,
            });
        }
        let start = bar.position();
        let instances = plan.instances(mine.chunk(c, plan.chunk_size).par_iter())?;
        let rows_c = run_instances(plan, engine, &instances, &|n| {
            bar.set_position(start + n as u64)
        })?;
        store.write_part(c, rows_c)?;
        bar.set_position(start + chunk_rows(c) as u64);
    }
    bar.finish_and_clear();

    let stored = store.finish()?;
    Ok(RunOutcome {
        rows,
        parts_written: stored.parts_written,
        parts_skipped: stored.parts_skipped,
        shard_dir: stored.shard_dir,
        merged: stored.merged,
        already_complete: stored.already_complete,
        checked_in,
    })
}

/// Whether `engine` can run `instance` at the plan's precision: the CPU's coupled step (the
/// dynamic rail) is f64 only; the GPU kernel runs either precision.
fn engine_can_run(
    plan: &SweepPlan,
    engine: &Engine,
    instance: &Instance,
) -> Result<(), SweepError> {
    let coupled = instance.model.kind() == crate::engine::StepperKind::Coupled;
    if coupled && plan.precision == crate::engine::Precision::F32 && matches!(engine, Engine::Cpu) {
        return Err(SweepError::Invalid {
            file: plan.source.clone(),
            line: None,
            key: "precision".into(),
            value: "\"f32\"".into(),
            reason: format!(
                "instance {} runs on the dynamic rail, whose CPU step is f64 only: use f64 or --engine gpu",
                instance.id
            ),
        });
    }
    Ok(())
}

/// A progress bar of `rows` rows on stderr, or a hidden one.
fn progress_bar(show: bool, rows: u64) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(rows);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} rows (eta {eta})",
    ) {
        bar.set_style(style);
    }
    bar
}
