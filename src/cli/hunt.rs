//! `hunt`: each design's critical speed ([`pantosweep::sweep::hunt`]), into a hunt file
//! ([`pantosweep::output::hunt`]).

use super::{EngineArg, InputError, PrecisionArg};
use anyhow::Result;
use clap::Args;
use pantosweep::engine::LinearEngine;
use pantosweep::output::hunt::{self, HuntRecord, HUNT_META};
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
    /// The hunt file (default: `results/<sweep name>-hunt.parquet`).
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    /// Engine (default: the sweep file's `engine`, else auto).
    #[arg(long, value_enum)]
    engine: Option<EngineArg>,
    /// Working precision (default: the sweep file's `precision`, else f64).
    #[arg(long, value_enum)]
    precision: Option<PrecisionArg>,
}

fn range(text: &str) -> Result<(f64, f64), InputError> {
    let bad = || InputError(format!("--speed {text}: give MIN..MAX in km/h, e.g. 36..50"));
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
    if let Some(p) = args.precision {
        plan.set_precision(p.into());
    }
    let out = args.out.unwrap_or_else(|| {
        let stem = args
            .sweep
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sweep".into());
        PathBuf::from("results").join(format!("{stem}-hunt.parquet"))
    });
    if out.exists() {
        return Err(InputError(format!(
            "{}: exists; remove it first (a hunt file is written whole)",
            out.display()
        ))
        .into());
    }
    let engine = LinearEngine::select(args.engine.map_or(plan.engine, Into::into))?;
    let started = Instant::now();
    eprintln!(
        "pantosweep: hunt over {} designs of plan {} ({}), {}..{} km/h to ±{} km/h, objective {}",
        plan.instances.len(),
        plan.hash8(),
        args.sweep.display(),
        min_kmh,
        max_kmh,
        args.tolerance,
        objective.name()
    );
    let rows = pantosweep::sweep::hunt::hunt(&plan, &engine, &spec, &|_| {})
        .map_err(super::sweep::lift)?;
    let mut metadata = plan_metadata(&plan, &engine);
    metadata.insert(
        HUNT_META.to_string(),
        serde_json::json!({
            "speed_kmh": [min_kmh, max_kmh],
            "tolerance_kmh": args.tolerance,
            "objective": objective.name(),
        })
        .to_string(),
    );
    let records: Vec<HuntRecord> = rows
        .iter()
        .map(|h| {
            let inst = &plan.instances[h.design];
            let mut p = inst.params.clone();
            p.simulation.speed_kmh = h.found.speed_kmh;
            HuntRecord {
                row: ResultRow {
                    instance_id: inst.id,
                    values: inst.values.clone(),
                    summary: RunSummary::new("linear", h.found.speed_kmh, &h.result, &modes_hz(&p)),
                },
                objective: objective.name().to_string(),
                critical_speed_kmh: h.found.speed_kmh,
                excitation: h.excitation.clone(),
                runs: h.found.runs,
            }
        })
        .collect();
    let table = ResultTable {
        axes: plan.axes.clone(),
        rows: Vec::new(),
        metadata,
    };
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    hunt::write(&out, &table, &records).map_err(super::sweep::lift)?;
    let runs: u64 = records.iter().map(|r| r.runs).sum();
    eprintln!(
        "pantosweep: wrote {} designs to {} in {:.1} s ({runs} runs)",
        records.len(),
        out.display(),
        started.elapsed().as_secs_f64()
    );
    for r in &records {
        println!(
            "design {:>5}  V* = {:8.3} km/h  σ = {:7.3} N  F_m = {:7.3} N  runs {:3}  {}",
            r.row.instance_id, r.critical_speed_kmh, r.row.summary.std_n, r.row.summary.mean_n, r.runs, r.excitation
        );
    }
    Ok(())
}
