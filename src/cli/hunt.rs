//! `hunt`: each design's critical speed ([`pantosweep::sweep::hunt`]), into a hunt file
//! ([`pantosweep::output::hunt`]).

use super::InputError;
use anyhow::Result;
use clap::Args;
use pantosweep::output::hunt::{self, HuntRecord, HUNT_KEY_META, HUNT_META};
use pantosweep::output::parquet::{ResultRow, ResultTable};
use pantosweep::output::summary::RunSummary;
use pantosweep::sweep::hunt::{HuntSpec, Objective};
use pantosweep::sweep::plan::SweepPlan;
use pantosweep::sweep::run::{modes_hz, plan_metadata};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct HuntArgs {
    /// The sweep file whose instances are the designs (it must not sweep simulation.speed_kmh).
    sweep: PathBuf,
    /// The speed range searched, km/h, as MIN..MAX.
    #[arg(long, value_name = "MIN..MAX")]
    speed: String,
    /// Half-width of the final bracket around each critical speed, km/h.
    #[arg(long, value_name = "KMH", default_value_t = 0.01)]
    tolerance: f64,
    /// What is hunted: `std` (largest σ), `lower-extreme` (smallest F_m − 3σ) or `loss`
    /// (largest share of the window without contact).
    #[arg(long, default_value = "std")]
    objective: String,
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
            "--speed {text}: give MIN..MAX in km/h, e.g. 36..50"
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
    let objective = Objective::parse(&args.objective).ok_or_else(|| {
        InputError(format!(
            "--objective {}: known objectives are std, lower-extreme, loss",
            args.objective
        ))
    })?;
    let spec = HuntSpec {
        min_kmh,
        max_kmh,
        tolerance_kmh: args.tolerance,
        objective,
    };
    spec.validate().map_err(InputError)?;
    let mut plan = SweepPlan::from_file(&args.sweep).map_err(super::sweep::lift)?;
    let out = args
        .out
        .unwrap_or_else(|| super::default_out(&args.sweep, &format!("-hunt-{}", objective.name())));
    let exists = |out: &PathBuf| -> Result<()> {
        if out.exists() {
            return Err(InputError(format!(
                "{}: exists; remove it first (a hunt file is written whole)",
                out.display()
            ))
            .into());
        }
        Ok(())
    };
    exists(&out)?;
    if args.batch == 0 {
        return Err(InputError("--batch 0: give at least 1 design per batch".into()).into());
    }
    pantosweep::sweep::hunt::check_plan(&plan).map_err(super::sweep::lift)?;
    // Every design is checked before the first batch's part is written.
    plan.check_all().map_err(super::sweep::lift)?;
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
    let mut metadata = plan_metadata(&plan, &engine);
    let settings = serde_json::json!({
        "speed_kmh": [min_kmh, max_kmh],
        "tolerance_kmh": args.tolerance,
        "objective": objective.name(),
    })
    .to_string();
    metadata.insert(HUNT_META.to_string(), settings.clone());
    // One key per hunt: the plan, the search and the batching (a part holds one batch).
    let key = {
        use sha2::{Digest, Sha256};
        let text = format!(
            "{}|{settings}|batch={}|precision={}|engine={}|adapter={}|version={}|git={}",
            plan.hash(),
            args.batch,
            plan.precision.name(),
            engine.name(),
            engine.adapter().unwrap_or_default(),
            env!("CARGO_PKG_VERSION"),
            pantosweep::sweep::run::git_revision()
        );
        let digest = Sha256::digest(text.as_bytes());
        digest
            .iter()
            .take(4)
            .map(|b| format!("{b:02x}"))
            .collect::<String>()
    };
    let parts_root = PathBuf::from(format!("{}.parts", out.display()));
    let parts_dir = parts_root.join(format!("hunt={key}"));
    if parts_dir.exists() && !args.resume {
        return Err(InputError(format!(
            "{}: parts of an earlier run of this hunt: give --resume to keep them, or remove the folder",
            parts_dir.display()
        ))
        .into());
    }
    std::fs::create_dir_all(&parts_dir)?;
    let n = plan.len() as usize;
    let batches: Vec<std::ops::Range<usize>> = (0..n)
        .step_by(args.batch)
        .map(|a| a..(a + args.batch).min(n))
        .collect();
    let (mut runs, mut resumed) = (0u64, 0usize);
    let mut parts = Vec::with_capacity(batches.len());
    for (k, designs) in batches.iter().enumerate() {
        let part = parts_dir.join(format!("part-{k:05}.parquet"));
        parts.push(part.clone());
        if args.resume && hunt::part_is_complete(&part, &key) {
            resumed += 1;
            continue;
        }
        let ids = designs.start as u64..designs.end as u64;
        let instances = plan
            .instances(pantosweep::sweep::plan::ids(ids))
            .map_err(super::sweep::lift)?;
        let rows =
            pantosweep::sweep::hunt::hunt_designs(&plan, &instances, &engine, &spec, &|_| {})
                .map_err(super::sweep::lift)?;
        let records: Vec<HuntRecord> = rows
            .iter()
            .zip(&instances)
            .map(|(h, inst)| {
                let mut p = inst.params.clone();
                p.simulation.speed_kmh = h.found.speed_kmh;
                HuntRecord {
                    row: ResultRow {
                        instance_id: inst.id,
                        values: inst.values.clone(),
                        summary: RunSummary::new(
                            "linear",
                            h.found.speed_kmh,
                            &h.result,
                            &modes_hz(&p),
                        ),
                    },
                    objective: objective.name().to_string(),
                    critical_speed_kmh: h.found.speed_kmh,
                    excitation: h.excitation.clone(),
                    runs: h.found.runs,
                }
            })
            .collect();
        runs += records.iter().map(|r| r.runs).sum::<u64>();
        let mut part_meta = metadata.clone();
        part_meta.insert(HUNT_KEY_META.to_string(), key.clone());
        let table = ResultTable {
            axes: plan.axes.clone(),
            rows: Vec::new(),
            metadata: part_meta,
        };
        hunt::write(&part, &table, &records).map_err(super::sweep::lift)?;
        eprintln!(
            "pantosweep: batch {}/{} ({} designs) done, {runs} runs so far",
            k + 1,
            batches.len(),
            records.len()
        );
    }
    exists(&out)?; // again: another process may have written it meanwhile
    hunt::merge_parts(&parts, &out, &metadata).map_err(super::sweep::lift)?;
    std::fs::remove_dir_all(&parts_dir)?;
    let _ = std::fs::remove_dir(&parts_root); // only when no other hunt's parts are there
    eprintln!(
        "pantosweep: wrote {n} designs to {} in {:.1} s ({runs} runs; {resumed} of {} batches resumed)",
        out.display(),
        started.elapsed().as_secs_f64(),
        batches.len()
    );
    eprintln!(
        "pantosweep: pantosweep report {} lists them by critical speed",
        out.display()
    );
    Ok(())
}
