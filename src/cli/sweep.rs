//! `run`, `merge` and `report`: sweeps from a sweep file to Parquet and back to a report.

use super::InputError;
use anyhow::Result;
use clap::Args;
use pantosweep::output::store::{self, Layout};
use pantosweep::output::{count_of, plot, report};
use pantosweep::sweep::plan::SweepPlan;
use pantosweep::sweep::run::{self, RunOptions};
use pantosweep::sweep::shard::Shard;
use pantosweep::sweep::SweepError;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct RunArgs {
    /// The sweep file (TOML; see `sweeps/*.toml`).
    sweep: PathBuf,
    /// A result file `FILE.parquet` (parts under `FILE.parts/`, merged when unsharded) or a
    /// folder of hive-style part files. Default: `results/<sweep name>.parquet`.
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    #[command(flatten)]
    engine: super::PlanEngineArgs,
    /// Run shard I of N (0-based, I from 0 to N − 1). Default: from SLURM_ARRAY_TASK_ID /
    /// SLURM_ARRAY_TASK_COUNT, or JOB_COMPLETION_INDEX / PANTOSWEEP_SHARD_COUNT; else all.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Keep the complete part files of this plan and run the rest.
    #[arg(long)]
    resume: bool,
    /// With --resume, keep parts that another build (version or git revision) wrote; the
    /// merged file then records every build. Without it such parts are refused.
    #[arg(long)]
    allow_mixed_builds: bool,
}

#[derive(Args)]
pub struct MergeArgs {
    /// A folder of part files of one plan (e.g. `results/ds.parts` or its `plan=…` folder).
    dir: PathBuf,
    /// The merged result file.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Join parts that different builds (version or git revision) wrote; the merged file
    /// records every build. Without it such parts are refused.
    #[arg(long)]
    allow_mixed_builds: bool,
}

#[derive(Args)]
pub struct ReportArgs {
    /// A result file, or a folder of part files.
    result: PathBuf,
    /// Also draw PNG figures into this folder.
    #[arg(long, value_name = "DIR")]
    plot: Option<PathBuf>,
}

/// Input faults become exit status 2, the machine's exit status 1.
pub(super) fn lift(e: impl Into<SweepError>) -> anyhow::Error {
    e.into().into()
}

/// The warnings ([`super::warn_about`]) of the plan's extreme instances: those at a speed or
/// filter sweep's ends, where a too-coarse mesh or mode set or a unit slip shows first.
pub(super) fn warn_about_extremes(plan: &SweepPlan) {
    let extremes = plan.instances(pantosweep::sweep::plan::ids_of(&plan.extreme_ids()));
    if let Ok(extremes) = extremes {
        let params: Vec<_> = extremes.into_iter().map(|i| i.model).collect();
        super::warn_about(&params);
    }
}

pub fn run(args: RunArgs) -> Result<()> {
    // Everything that can be wrong with the input is checked before anything is written.
    let planning = Instant::now();
    let mut plan = SweepPlan::from_file(&args.sweep).map_err(lift)?;
    let planned_in = planning.elapsed().as_secs_f64();
    let shard = Shard::resolve(args.shard.as_deref()).map_err(lift)?;
    let out = args
        .out
        .unwrap_or_else(|| super::default_out(&args.sweep, ""));
    // `select_for` says itself when `auto` falls back to the CPU engine.
    let engine = args.engine.select(&mut plan)?;
    let started = Instant::now();
    eprintln!(
        "pantosweep: plan {} ({}): {} × {} = {}; shard {}; engine {}{}, precision {}",
        plan.hash8(),
        args.sweep.display(),
        count_of(plan.len(), "instance"),
        plan.models
            .iter()
            .map(|m| m.name())
            .collect::<Vec<_>>()
            .join(", "),
        count_of(plan.rows(), "row"),
        shard.label(),
        engine.name(),
        engine
            .adapter()
            .map(|a| format!(" ({a})"))
            .unwrap_or_default(),
        plan.precision.name(),
    );
    warn_about_extremes(&plan);
    // SIGTERM or Ctrl-C stops the run after the part being written; a second one ends it at
    // once (its parts are still whole).
    let signals = super::stop::StopSignals::install()?;
    let stop = std::sync::Arc::clone(&signals.stop);
    let opts = RunOptions {
        out: out.clone(),
        shard,
        resume: args.resume,
        allow_mixed_builds: args.allow_mixed_builds,
        progress: std::io::stderr().is_terminal(),
        stop: Some(stop),
    };
    let outcome = run::run(&plan, &engine, &opts).map_err(|e| signals.report(e))?;
    let secs = started.elapsed().as_secs_f64();
    eprintln!(
        "pantosweep: planned in {planned_in:.3} s; this shard's {} checked in {:.3} s",
        count_of(opts.shard.ids(plan.len()).len(), "instance"),
        outcome.checked_in.as_secs_f64()
    );
    if outcome.already_complete {
        eprintln!(
            "pantosweep: {} already holds this plan's results: nothing to do",
            outcome
                .merged
                .as_ref()
                .map(|m| m.display().to_string())
                .unwrap_or_default()
        );
    } else if let Some(m) = &outcome.merged {
        eprintln!(
            "pantosweep: wrote {} to {} in {secs:.1} s ({} run, {} resumed)",
            count_of(outcome.rows, "row"),
            m.display(),
            count_of(outcome.parts_written as u64, "part"),
            outcome.parts_skipped
        );
    } else {
        eprintln!(
            "pantosweep: wrote shard {} ({}) to {} in {secs:.1} s ({} run, {} resumed)",
            shard.label(),
            count_of(outcome.rows, "row"),
            outcome.shard_dir.display(),
            count_of(outcome.parts_written as u64, "part"),
            outcome.parts_skipped
        );
        let layout = Layout::for_out(&out);
        if let Some(m) = &layout.merged {
            eprintln!(
                "pantosweep: when every shard is done: pantosweep merge {} --out {}",
                layout.plan_dir(plan.hash()).display(),
                m.display()
            );
        }
    }
    if plan.check_convergence && !outcome.already_complete {
        super::converge::check_sweep(&plan, &engine, &opts.shard)?;
    }
    Ok(())
}

pub fn merge(args: MergeArgs) -> Result<()> {
    let m = store::merge_builds(&args.dir, &args.out, args.allow_mixed_builds).map_err(lift)?;
    eprintln!(
        "pantosweep: merged {} of plan {} ({}) into {}",
        count_of(m.parts as u64, "part"),
        pantosweep::record::hash8(&m.plan_hash),
        count_of(m.rows as u64, "row"),
        args.out.display()
    );
    Ok(())
}

pub fn report(args: ReportArgs) -> Result<()> {
    if !args.result.exists() {
        return Err(
            InputError(format!("{}: no such file or folder", args.result.display())).into(),
        );
    }
    let table = store::read_results(&args.result).map_err(lift)?;
    // The plot folder before the report: a folder that cannot be made is the user's to fix,
    // and is better said before a long report than after it.
    if let Some(dir) = &args.plot {
        std::fs::create_dir_all(dir).map_err(|e| {
            InputError(format!(
                "--plot {}: cannot create the folder: {e}",
                dir.display()
            ))
        })?;
    }
    let text = report::render(&table, &args.result.display().to_string());
    if !super::print_out(&text)? {
        return Ok(());
    }
    if let Some(dir) = &args.plot {
        let outcome = plot::plot(&table, dir).map_err(lift)?;
        if outcome.font.is_none() {
            eprintln!(
                "pantosweep: note: no TrueType font found (set PANTOSWEEP_FONT, or install fonts-dejavu-core): figures are drawn without text"
            );
        }
        for s in &outcome.skipped {
            eprintln!("pantosweep: plot skipped: {s}");
        }
        // On stderr with the other notes: stdout is the report, and may be a closed pipe.
        for f in &outcome.files {
            eprintln!("pantosweep: wrote {}", f.display());
        }
    }
    Ok(())
}
