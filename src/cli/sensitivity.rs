//! `sensitivity`: a sweep's range axes as factors, Saltelli's or Morris's design run on the
//! engine into Parquet, and the indices of each output ([`pantosweep::sweep::sensitivity`]).

use super::InputError;
use anyhow::Result;
use clap::Args;
use pantosweep::output::summary::RunSummary;
use pantosweep::output::{count_of, plot, store};
use pantosweep::sweep::plan::{Model, SweepPlan};
use pantosweep::sweep::run::{self, RunOptions};
use pantosweep::sweep::sensitivity::{analyse, Method};
use pantosweep::sweep::shard::Shard;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct SensitivityArgs {
    /// The sweep file: its `range = { min, max }` axes are the factors (as for combine =
    /// "lhs"); the rest (base, [set], models, engine) as in any sweep.
    sweep: PathBuf,
    /// Base samples N (sobol: N·(factors + 2) runs; N ≥ 2) or trajectories R (morris:
    /// R·(factors + 1) runs; R ≥ 2).
    #[arg(long, value_name = "N")]
    samples: u64,
    /// sobol: first-order and total indices with bootstrap intervals; morris: elementary
    /// effects (μ*, μ, σ), cheap screening of many factors.
    #[arg(long, value_enum, default_value = "sobol")]
    method: Method,
    /// The outputs: result columns that hold a number, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "COLUMNS",
        default_value = "std_n,max_n"
    )]
    output: Vec<String>,
    /// The model to analyse, where the sweep file lists several.
    #[arg(long, value_enum)]
    model: Option<Model>,
    /// The runs' result file. Default: `results/<sweep name>-<method>.parquet`.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Also draw the indices as a bar chart into this PNG file.
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Keep the complete part files of this design's runs and run the rest (a result file
    /// that holds them all is read as it is).
    #[arg(long)]
    resume: bool,
    #[command(flatten)]
    engine: super::PlanEngineArgs,
}

pub fn sensitivity(args: SensitivityArgs) -> Result<()> {
    if args.samples < 2 {
        return Err(InputError(format!(
            "--samples {}: a {} analysis needs at least 2 {}",
            args.samples,
            args.method.name(),
            match args.method {
                Method::Sobol => "base samples",
                Method::Morris => "trajectories",
            }
        ))
        .into());
    }
    let numeric = RunSummary::numeric_columns();
    for o in &args.output {
        if !numeric.contains(&o.as_str()) {
            return Err(InputError(format!(
                "--output {o}: not a result column that holds a number; use one of {}",
                numeric.join(", ")
            ))
            .into());
        }
    }
    if let Some(png) = &args.plot {
        super::simulate::check_plot_path(png)?;
    }
    let plan = SweepPlan::from_file(&args.sweep).map_err(super::sweep::lift)?;
    let model = match (args.model, plan.models.as_slice()) {
        (Some(m), models) if models.contains(&m) => m,
        (Some(m), models) => {
            return Err(InputError(format!(
                "--model {}: the sweep file {} runs {}",
                m.name(),
                args.sweep.display(),
                names(models)
            ))
            .into())
        }
        (None, [m]) => *m,
        (None, models) => {
            return Err(InputError(format!(
                "{} runs {}: choose the one to analyse with --model",
                args.sweep.display(),
                names(models)
            ))
            .into())
        }
    };
    let mut plan = plan
        .with_model(model)
        .resampled(args.method.combine(), args.samples)
        .map_err(super::sweep::lift)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| super::default_out(&args.sweep, &format!("-{}", args.method.name())));
    let engine = args.engine.select(&mut plan)?;
    eprintln!(
        "pantosweep: {} design of plan {} ({}): {} over {}, the {} model; engine {}, precision {}",
        args.method.name(),
        plan.hash8(),
        args.sweep.display(),
        count_of(plan.len(), "run"),
        count_of(plan.axes.len() as u64, "factor"),
        model.name(),
        engine.name(),
        plan.precision.name(),
    );
    super::sweep::warn_about_extremes(&plan);
    let started = Instant::now();
    let signals = super::stop::StopSignals::install()?;
    let opts = RunOptions {
        out: out.clone(),
        shard: Shard::ALL,
        resume: args.resume,
        allow_mixed_builds: false,
        progress: std::io::stderr().is_terminal(),
        stop: Some(std::sync::Arc::clone(&signals.stop)),
    };
    let outcome = run::run(&plan, &engine, &opts).map_err(|e| signals.report(e))?;
    let merged = outcome.merged.unwrap_or_else(|| out.clone());
    eprintln!(
        "pantosweep: {} {} in {:.1} s",
        if outcome.already_complete {
            "read the runs from"
        } else {
            "wrote the runs to"
        },
        merged.display(),
        started.elapsed().as_secs_f64()
    );
    let table = store::read_results(&merged).map_err(super::sweep::lift)?;
    let analysis = analyse(&plan, &table, &args.output, &merged).map_err(super::sweep::lift)?;
    if args.json {
        println!("{}", serde_json::to_string(&analysis.to_json())?);
    } else if !super::print_out(&analysis.render())? {
        return Ok(());
    }
    if let Some(png) = &args.plot {
        let panels = analysis.panels();
        if panels.is_empty() {
            eprintln!("pantosweep: plot skipped: no output has indices");
        } else {
            let text = plot::font().is_some();
            plot::bar_chart(png, &panels, text).map_err(super::sweep::lift)?;
            eprintln!("pantosweep: wrote {}", png.display());
        }
    }
    Ok(())
}

fn names(models: &[Model]) -> String {
    models
        .iter()
        .map(|m| m.name())
        .collect::<Vec<_>>()
        .join(" and ")
}
