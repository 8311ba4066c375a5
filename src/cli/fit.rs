//! `fit`: the free parameters that reproduce measured statistics ([`pantosweep::sweep::fit`]).

use super::InputError;
use anyhow::Result;
use clap::Args;
use pantosweep::output::parquet::{meta, write_frame};
use pantosweep::sweep::fit::journal::Journal;
use pantosweep::sweep::fit::{fit, FitProblem};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct FitArgs {
    /// The fit file (TOML: base, [set], [[free]] keys with their boxes, [[target]] statistics;
    /// docs/fit.md).
    fit: PathBuf,
    /// Every evaluation, as Parquet. Default: `results/<fit name>.parquet`.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// The best parameters, as a parameter file for `simulate --params`. Default:
    /// `results/<fit name>-best.toml`.
    #[arg(long, value_name = "FILE")]
    params_out: Option<PathBuf>,
    /// Also draw the best objective against the evaluations into this PNG file.
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
    /// Print one JSON object instead of the report.
    #[arg(long)]
    json: bool,
    /// Continue a fit that was stopped, from the batches its journal (`<out>.parts/fit=…/`)
    /// holds: the result is the uninterrupted fit's.
    #[arg(long)]
    resume: bool,
    #[command(flatten)]
    engine: super::EngineArgs,
}

pub fn fit_command(args: FitArgs) -> Result<()> {
    if let Some(png) = &args.plot {
        super::simulate::check_plot_path(png)?;
    }
    let problem = FitProblem::from_file(&args.fit).map_err(super::sweep::lift)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| super::default_out(&args.fit, ""));
    let params_out = args
        .params_out
        .clone()
        .unwrap_or_else(|| out.with_file_name(format!("{}-best.toml", stem(&args.fit))));
    for (path, flag) in [(&out, "--out"), (&params_out, "--params-out")] {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| {
                InputError(format!(
                    "{flag} {}: cannot create its folder: {e}",
                    path.display()
                ))
            })?;
        }
    }
    let (engine, precision) = args.engine.select()?;
    eprintln!(
        "pantosweep: fit {} ({} free, {} targets, budget {}); engine {}, precision {}",
        args.fit.display(),
        problem.free.len(),
        problem.targets.len(),
        problem.budget,
        engine.name(),
        precision.name()
    );
    let hash = problem.hash(&engine, precision);
    let mut journal = Journal::open(&out, &hash, args.resume).map_err(super::sweep::lift)?;
    for other in journal.others() {
        eprintln!(
            "pantosweep: warning: {} is the journal of another fit (another fit file, base, \
             engine, precision or build) to {}: it is left alone; remove it when it is not wanted",
            other.display(),
            out.display()
        );
    }
    let started = Instant::now();
    let tty = std::io::stderr().is_terminal();
    let outcome = fit(
        &problem,
        &engine,
        precision,
        Some(&mut journal),
        &mut |n, best| {
            if tty {
                eprint!("\rpantosweep: {n} evaluations, best objective {best:.4e}   ");
            }
        },
    )?;
    if tty {
        eprintln!();
    }
    let (replayed, recorded) = journal.replayed();
    if args.resume {
        eprintln!(
            "pantosweep: resumed {replayed} of the {recorded} batches in {}",
            journal.dir().display()
        );
    }
    if !outcome.objective.is_finite() {
        journal.finish().map_err(super::sweep::lift)?;
        return Err(InputError(format!(
            "{}: no parameter set in the free keys' box could be evaluated (each failed to \
             build against the base, or diverged): nothing written",
            args.fit.display()
        ))
        .into());
    }
    let mut df = outcome.evaluations_frame(&problem)?;
    let metadata = BTreeMap::from([
        (
            meta::VERSION.to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
        (
            meta::GIT_REVISION.to_string(),
            pantosweep::sweep::run::git_revision(),
        ),
        (
            "pantosweep.fit_file".to_string(),
            args.fit.display().to_string(),
        ),
        (meta::ENGINE.to_string(), engine.name().to_string()),
        (meta::PRECISION.to_string(), precision.name().to_string()),
    ]);
    write_frame(&out, &mut df, &metadata).map_err(super::sweep::lift)?;
    let best = problem.best_file(&outcome.best_point, outcome.objective);
    pantosweep::output::write_atomically(&params_out, |f| {
        std::io::Write::write_all(f, best.as_bytes())
    })
    .map_err(|e| anyhow::anyhow!("{}: {e}", params_out.display()))?;
    let wall = started.elapsed().as_secs_f64();
    let engine_s = problem.engine_seconds();
    eprintln!(
        "pantosweep: {} evaluations in {wall:.1} s ({engine_s:.1} s in engine batches, {:.1} % \
         outside them); wrote {} and the best parameters to {}",
        outcome.evaluations.len(),
        100.0 * (1.0 - engine_s / wall.max(1e-9)),
        out.display(),
        params_out.display()
    );
    if let Some(png) = &args.plot {
        outcome.plot_convergence(png).map_err(super::sweep::lift)?;
        eprintln!("pantosweep: wrote {}", png.display());
    }
    journal.finish().map_err(super::sweep::lift)?;
    if args.json {
        println!("{}", serde_json::to_string(&outcome.to_json(&problem))?);
    } else {
        super::print_out(&outcome.render(&problem))?;
    }
    Ok(())
}

fn stem(path: &std::path::Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "fit".into())
}
