//! `hunt`: each design's critical speed ([`pantosweep::sweep::hunt`]), into a hunt file
//! ([`pantosweep::sweep::hunt::HuntJob`]).

use super::InputError;
use anyhow::Result;
use clap::Args;
use pantosweep::output::count_of;
use pantosweep::sweep::hunt::{HuntJob, HuntSpec, Objective};
use pantosweep::sweep::plan::SweepPlan;
use std::num::NonZeroUsize;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct HuntArgs {
    /// The sweep file whose instances are the designs (it must not sweep simulation.speed_kmh).
    sweep: PathBuf,
    /// The speed range searched, km/h, as MIN..MAX.
    #[arg(long = "speed-kmh", alias = "speed", value_name = "MIN..MAX")]
    speed: String,
    /// Half-width of the final bracket around each critical speed, km/h.
    #[arg(
        long,
        value_name = "KMH",
        default_value_t = 0.01,
        allow_negative_numbers = true
    )]
    tolerance: f64,
    /// What is hunted: `std` (largest σ), `lower-extreme` (smallest F_m − 3σ) or `loss`
    /// (largest share of the window without contact).
    #[arg(long, value_enum, default_value = "std")]
    objective: Objective,
    /// The collector of a train whose score is hunted, 0 the leading one (default: the worst
    /// of them at each speed).
    #[arg(long, value_name = "N")]
    collector: Option<usize>,
    /// The hunt file (default: `results/<sweep name>-hunt-<objective>.parquet`).
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    #[command(flatten)]
    engine: super::PlanEngineArgs,
    /// Designs hunted together in one batch; each finished batch is kept as a part file
    /// (`OUT.parts/hunt=<key>/part-<k>.parquet`) until the whole hunt is merged into OUT.
    #[arg(long, value_name = "N", default_value_t = 1024)]
    batch: usize,
    /// Keep the complete part files of this hunt (same plan, range, tolerance, objective,
    /// batch, precision, engine and build) and hunt only the rest.
    #[arg(long)]
    resume: bool,
}

fn range(text: &str) -> Result<(f64, f64), InputError> {
    let bad = || {
        InputError(format!(
            "--speed-kmh {text}: give MIN..MAX in km/h, e.g. 36..50"
        ))
    };
    let (a, b) = text.split_once("..").ok_or_else(bad)?;
    Ok((
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    ))
}

pub fn hunt(args: HuntArgs) -> Result<()> {
    let (min_kmh, max_kmh) = range(&args.speed)?;
    let objective = args.objective;
    let spec = HuntSpec {
        min_kmh,
        max_kmh,
        tolerance_kmh: args.tolerance,
        objective,
        collector: args.collector,
    };
    spec.validate().map_err(InputError)?;
    let mut plan = SweepPlan::from_file(&args.sweep).map_err(super::sweep::lift)?;
    let out = args
        .out
        .unwrap_or_else(|| super::default_out(&args.sweep, &format!("-hunt-{}", objective.name())));
    let batch = NonZeroUsize::new(args.batch)
        .ok_or_else(|| InputError("--batch 0: give at least 1 design per batch".into()))?;
    pantosweep::sweep::hunt::check_plan(&plan).map_err(super::sweep::lift)?;
    // Every design is checked before the first batch's part is written.
    plan.check_all().map_err(super::sweep::lift)?;
    super::sweep::warn_about_extremes(&plan);
    let engine = args.engine.select(&mut plan)?;
    let started = Instant::now();
    eprintln!(
        "pantosweep: hunt over {} designs of plan {} ({}), {}..{} km/h to ±{} km/h, objective {}",
        plan.len(),
        plan.hash8(),
        args.sweep.display(),
        min_kmh,
        max_kmh,
        args.tolerance,
        objective.name()
    );
    // SIGTERM or Ctrl-C stops the hunt before its next batch; a second one ends it at once.
    let signals = super::stop::StopSignals::install()?;
    let job = HuntJob {
        plan: &plan,
        engine: &engine,
        spec,
        out,
        batch,
        resume: args.resume,
        stop: Some(std::sync::Arc::clone(&signals.stop)),
    };
    let outcome = job
        .run(&|b| {
            eprintln!(
                "pantosweep: batch {}/{} ({}) done, {} so far",
                b.batch + 1,
                b.batches,
                count_of(b.designs as u64, "design"),
                count_of(b.runs, "run")
            )
        })
        .map_err(|e| signals.report(e))?;
    let out = &job.out;
    eprintln!(
        "pantosweep: wrote {} to {} in {:.1} s ({}; {} of {} resumed)",
        count_of(outcome.designs as u64, "design"),
        out.display(),
        started.elapsed().as_secs_f64(),
        count_of(outcome.runs, "run"),
        outcome.resumed,
        count_of(outcome.batches as u64, "batch"),
    );
    // The designs on stdout, as `pantosweep report` lists them.
    let table = pantosweep::output::store::read_results(out).map_err(super::sweep::lift)?;
    super::print_out(&pantosweep::output::report::render(
        &table,
        &out.display().to_string(),
    ))?;
    Ok(())
}
