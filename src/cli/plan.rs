//! `plan`: what a sweep file expands to, without running it, so that a job script can name the
//! plan's folder (`OUT.parts/plan=<hash8>`) before any shard has run.

use anyhow::Result;
use clap::Args;
use pantosweep::output::store::Layout;
use pantosweep::sweep::plan::SweepPlan;
use std::path::PathBuf;

#[derive(Args)]
pub struct PlanArgs {
    /// The sweep file (TOML; see `sweeps/*.toml`).
    sweep: PathBuf,
    /// The `--out` that `pantosweep run` will be given (default: `results/<sweep name>.parquet`).
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    /// Print only the plan's parts folder (`OUT.parts/plan=<hash8>`), the folder to merge.
    #[arg(long)]
    dir: bool,
}

/// Validates the sweep (every instance, as an unsharded `run` does) and prints `key value`
/// lines: `hash`, `instances`, `models`, `rows`, `parts` (the plan's folder); with `--dir`, only
/// the folder.
pub fn plan(args: PlanArgs) -> Result<()> {
    let plan = SweepPlan::from_file(&args.sweep).map_err(super::sweep::lift)?;
    plan.check_all().map_err(super::sweep::lift)?;
    let out = args
        .out
        .unwrap_or_else(|| super::default_out(&args.sweep, ""));
    let dir = Layout::for_out(&out).plan_dir(plan.hash());
    if args.dir {
        println!("{}", dir.display());
        return Ok(());
    }
    let models: Vec<&str> = plan.models.iter().map(|m| m.name()).collect();
    println!("hash {}", plan.hash());
    println!("instances {}", plan.len());
    println!("models {}", models.join(","));
    println!("rows {}", plan.rows());
    println!("parts {}", dir.display());
    Ok(())
}
