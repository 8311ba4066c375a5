//! `converge`: a case and its refinements in one batch, and whether its statistics are
//! converged ([`pantosweep::sweep::converge`]).

use super::InputError;
use anyhow::Result;
use clap::Args;
use pantosweep::engine::cpu;
use pantosweep::params::{Params, RailModel};
use pantosweep::sweep::converge::{Choice, Report, Study, STATISTICS};
use pantosweep::sweep::plan::Model;
use std::time::Instant;

#[derive(Args)]
pub struct ConvergeArgs {
    #[command(flatten)]
    case: super::simulate::CaseArgs,
    /// Largest relative change of a statistic that counts as converged (0.01: 1 %).
    #[arg(
        long,
        value_name = "R",
        default_value_t = 0.01,
        allow_negative_numbers = true
    )]
    tolerance: f64,
    /// The choices to refine, comma-separated: modes, elements_per_span, dt (default: every one
    /// that applies).
    #[arg(long, value_delimiter = ',', value_name = "CHOICES")]
    refine: Vec<String>,
    /// Runs per choice counting the case itself (2 to 4); 3 or more also give the observed order
    /// of convergence.
    #[arg(long, value_name = "N", default_value_t = 2)]
    levels: usize,
    #[command(flatten)]
    engine: super::EngineArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn converge(args: ConvergeArgs) -> Result<()> {
    if !(args.tolerance.is_finite() && args.tolerance > 0.0) {
        return Err(InputError(format!(
            "--tolerance {}: must be a relative change > 0 (0.01 is 1 %)",
            args.tolerance
        ))
        .into());
    }
    let choices = args
        .refine
        .iter()
        .map(|name| {
            Choice::parse(name.trim()).ok_or_else(|| {
                InputError(format!(
                    "--refine {name}: unknown choice; use modes, elements_per_span or dt"
                ))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    if args.case.model == Model::Nonlinear {
        if args.engine.engine == pantosweep::engine::EngineChoice::Gpu {
            return Err(InputError(
                "--engine gpu: the nonlinear frame runs on the CPU engine; use --engine cpu or auto"
                    .into(),
            )
            .into());
        }
        if args.engine.precision == super::PrecisionArg::F32 {
            return Err(InputError(
                "--precision f32: the nonlinear frame runs on the CPU engine, in f64".into(),
            )
            .into());
        }
    }
    let base = args.case.build()?;
    if args.case.model == Model::Nonlinear {
        pantosweep::model::build::check_nonlinear(&base).map_err(|e| InputError(e.to_string()))?;
    }
    let study = Study::plan(&base, &choices, args.levels).map_err(|e| InputError(e.to_string()))?;
    super::warn_about(std::slice::from_ref(&base));
    let runs = study.runs();
    let started = Instant::now();
    let (results, engine_name) = match args.case.model {
        Model::Linear => {
            let (engine, precision) = args.engine.select()?;
            (engine.run_linear(&runs, precision, &|_| {})?, engine.name())
        }
        Model::Nonlinear => (cpu::run_nonlinear(&runs, &|_| {}), "cpu"),
    };
    let secs = started.elapsed().as_secs_f64();
    let report = study.evaluate(&results, args.tolerance);
    if args.json {
        println!("{}", serde_json::to_string(&report.to_json())?);
        return Ok(());
    }
    println!(
        "{} model at {} km/h on the {}; {} runs in one batch on engine {engine_name} in {secs:.2} s",
        args.case.model.name(),
        base.simulation.speed_kmh,
        describe(&base),
        runs.len()
    );
    let s = &results[0].stats;
    println!(
        "  the case: F_m {:.3} N, σ {:.3} N, max {:.3} N, min {:.3} N{}",
        s.mean_n,
        s.std_n,
        s.max_n,
        s.min_n,
        if report.base_ok { "" } else { " (diverged)" }
    );
    print!("{}", table(&report));
    println!("{}", verdict(&report));
    Ok(())
}

/// The rail and the numerical choices of `p`, for the heading.
fn describe(p: &Params) -> String {
    match p.catenary.model {
        RailModel::Dynamic => format!(
            "dynamic rail ({} modes, {} elements per span, dt {:e} s)",
            p.catenary.modes.unwrap_or(0),
            p.catenary.elements_per_span,
            p.simulation.dt
        ),
        RailModel::Stiffness => format!("stiffness rail K(x) (dt {:e} s)", p.simulation.dt),
    }
}

fn value(choice: Choice, v: f64) -> String {
    match choice {
        Choice::Dt => format!("{v:e}"),
        _ => format!("{v}"),
    }
}

/// The changes per refinement, in %, and the observed orders where a ladder has them.
fn table(r: &Report) -> String {
    let mut out = format!(
        "  {:<18} {:>16}   {:>9} {:>9} {:>9} {:>9}\n",
        "refined",
        "from → to",
        label("mean_n"),
        label("std_n"),
        label("max_n"),
        label("min_n")
    );
    for f in &r.refinements {
        let cells: Vec<String> = STATISTICS
            .iter()
            .map(|s| {
                let c = f
                    .changes
                    .iter()
                    .find(|(k, _)| k == s)
                    .map_or(f64::NAN, |p| p.1);
                format!("{:>8.3}%", 100.0 * c)
            })
            .collect();
        let mark = if !f.ok {
            "  diverged"
        } else if f.largest().1 > r.tolerance {
            "  > tolerance"
        } else {
            ""
        };
        out.push_str(&format!(
            "  {:<18} {:>16}   {}{mark}\n",
            f.what.name(),
            format!("{} → {}", value(f.what, f.from), value(f.what, f.to)),
            cells.join(" ")
        ));
        if let Some(order) = &f.order {
            let cells: Vec<String> = STATISTICS
                .iter()
                .map(|s| {
                    order
                        .iter()
                        .find(|(k, _)| k == s)
                        .map_or(format!("{:>9}", "-"), |p| format!("{:>9.2}", p.1))
                })
                .collect();
            out.push_str(&format!(
                "  {:<18} {:>16}   {}\n",
                "  observed order",
                "",
                cells.join(" ")
            ));
        }
    }
    out
}

/// The statistic `name` (one of [`STATISTICS`]) as the table heads it.
fn label(name: &str) -> &'static str {
    match name {
        "mean_n" => "F_m",
        "std_n" => "σ",
        "max_n" => "max",
        _ => "min",
    }
}

/// One line: converged to the tolerance, or the choices to raise.
pub(crate) fn verdict(r: &Report) -> String {
    // 0.07 prints as 7, not 7.000000000000001.
    let pct = (100.0 * r.tolerance * 1e9).round() / 1e9;
    if r.converged {
        return format!("converged to {pct} %: no statistic changed by more under any refinement");
    }
    if !r.base_ok {
        return format!(
            "not converged to {pct} %: the case itself diverged (lower simulation.dt, check the \
             parameters)"
        );
    }
    let raise: Vec<String> = r
        .to_raise()
        .iter()
        .map(|f| {
            let (stat, change) = f.largest();
            let stat = label(stat);
            if f.ok {
                format!(
                    "{} {} ({stat} changed {:.2} % from {} to {})",
                    if f.what == Choice::Dt {
                        "lower"
                    } else {
                        "raise"
                    },
                    f.what.key(),
                    100.0 * change,
                    value(f.what, f.from),
                    value(f.what, f.to)
                )
            } else {
                format!("{} diverged at {}", f.what.key(), value(f.what, f.to))
            }
        })
        .collect();
    format!("not converged to {pct} %: {}", raise.join("; "))
}

/// A sweep's `check_convergence`: every extreme instance of `plan` that `shard` owns
/// ([`SweepPlan::extreme_ids`]; the shards of a job array share the corners out) studied at 1 %
/// with each model of the plan, all in one batch per model on `engine`; a warning on stderr for
/// each instance that is not converged, and a summary line.
pub(crate) fn check_sweep(
    plan: &pantosweep::sweep::plan::SweepPlan,
    engine: &pantosweep::engine::Engine,
    shard: &pantosweep::sweep::shard::Shard,
) -> Result<()> {
    const TOLERANCE: f64 = 0.01;
    let mut ids = plan.extreme_ids();
    ids.retain(|&id| shard.owns(id));
    if ids.is_empty() {
        return Ok(());
    }
    let instances = plan.instances(pantosweep::sweep::plan::ids_of(&ids))?;
    let started = Instant::now();
    let mut checked = 0;
    let mut unconverged = 0;
    for &model in &plan.models {
        let studies: Vec<(u64, Study)> = instances
            .iter()
            .map(|i| Ok((i.id, Study::plan(&i.model, &[], 2)?)))
            .collect::<Result<_, pantosweep::sweep::converge::StudyError>>()
            .map_err(|e| InputError(format!("check_convergence: {e}")))?;
        let runs: Vec<_> = studies.iter().flat_map(|(_, s)| s.runs()).collect();
        let results = match model {
            Model::Linear => engine.run_linear(&runs, plan.precision, &|_| {})?,
            Model::Nonlinear => cpu::run_nonlinear(&runs, &|_| {}),
        };
        let mut at = 0;
        for (id, study) in &studies {
            let n = study.run_count();
            let report = study.evaluate(&results[at..at + n], TOLERANCE);
            at += n;
            checked += 1;
            if !report.converged {
                unconverged += 1;
                eprintln!(
                    "pantosweep: warning: instance {id} ({} model): {}",
                    model.name(),
                    verdict(&report)
                );
            }
        }
    }
    eprintln!(
        "pantosweep: check_convergence: {} of the {checked} extreme instance runs converged to {} % \
         ({:.1} s)",
        checked - unconverged,
        100.0 * TOLERANCE,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
