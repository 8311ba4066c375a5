//! `bench`: the throughput of an engine on a reproducible batch of the default collector.
//!
//! The batch is N instances of the collector (or of `--params`/`--set`), identical except for
//! the speed, spread linearly over 20–80 km/h:
//!
//! speed_i = 20 + 60 · i / (N − 1) km/h, i = 0 … N − 1 (N = 1: 20 km/h), or all at `--speed-kmh`,
//!
//! and, when `--duration S` is given, `simulation.duration = S` and
//! `simulation.skip = min(skip of the file, S / 4)` (so a short run keeps a window to count).
//! dt, the step count N_s = round(duration / dt) and the first counted step (the smallest n with
//! n·Δt ≥ skip) are those of [`pantosweep::params::SimulationParams`]; `--json` prints them with
//! every instance's statistics, so that a peer implementation (`benches/peers/peers.py`) can run
//! the very same batch and be checked against it.
//!
//! `--model nonlinear` runs the same batch through the multibody frame model
//! (`engine::cpu::run_nonlinear`, CPU, f64 lanes; `--scalar-reference` times its scalar
//! reference, one instance per task, instead).
//!
//! Throughput is instance-steps per second: N × (N_s + 1) / wall time of the engine's
//! `run_linear` (or `run_nonlinear`) call alone (the step n = 0 is the evaluation of the initial accelerations; the
//! parameter set-up is not timed; the per-instance spectrum is). On the GPU one instance runs
//! untimed first, so that the driver's pipeline compilation is not timed either.

use super::{InputError, ParamArgs};
use anyhow::Result;
use clap::Args;
use pantosweep::engine::cpu::SimdLevel;
use pantosweep::engine::{Engine, EngineChoice, Precision, RunResult};
use pantosweep::model;
use pantosweep::model::BuiltModel;
use pantosweep::output::summary::RunSummary;
use pantosweep::params::Params;
use pantosweep::sweep::plan::Model;
use serde::Serialize;
use std::time::Instant;

#[derive(Args)]
pub struct BenchArgs {
    #[command(flatten)]
    params: ParamArgs,
    /// Number of instances (speeds spread over 20–80 km/h).
    #[arg(long, value_name = "N", default_value_t = 1024)]
    instances: usize,
    /// Simulated time per instance, s (default: the parameter file's).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Run every instance at this speed, km/h, instead of spreading them over 20–80 km/h (on a
    /// line, `catenary.spans`, the run's length depends on the speed, and the engines batch
    /// instances of equal step counts together).
    #[arg(
        long = "speed-kmh",
        alias = "speed",
        value_name = "V",
        allow_negative_numbers = true
    )]
    speed: Option<f64>,
    #[command(flatten)]
    engine: super::EngineArgs,
    /// Pantograph model.
    #[arg(long, value_enum, default_value = "linear")]
    model: Model,
    /// Print one JSON object (timing, the batch's set-up, per-instance statistics).
    #[arg(long)]
    json: bool,
    /// Measurement only: run the CPU linear engine's portable lanes compiled for AVX-512F and
    /// vectorised by the compiler instead of its hand-written vector types (docs/performance.md
    /// compares the two).
    #[arg(long, hide = true)]
    autovectorised: bool,
    /// Measurement only: the hand-written AVX-512 vector types in both precisions.
    #[arg(long, hide = true, conflicts_with = "autovectorised")]
    hand_vectorised: bool,
    /// Measurement only, `--model nonlinear`: the scalar f64 reference runner (one instance per
    /// rayon task, the frame's own kinematics) instead of the lanes.
    #[arg(long, hide = true, conflicts_with_all = ["autovectorised", "hand_vectorised"])]
    scalar_reference: bool,
}

/// What `bench --json` prints.
#[derive(Serialize)]
struct BenchReport {
    engine: String,
    adapter: Option<String>,
    /// The CPU engine's instruction set (`avx512`, `avx2`, `portable`).
    simd: Option<&'static str>,
    model: &'static str,
    precision: &'static str,
    instances: usize,
    /// rayon's worker threads.
    threads: usize,
    /// Δt, s; simulated duration and skip, s.
    dt_s: f64,
    duration_s: f64,
    skip_s: f64,
    /// N_s, the last step index; the first step counted in the statistics.
    steps: u64,
    first_counted_step: u64,
    /// Instances × (steps + 1).
    instance_steps: u64,
    wall_s: f64,
    /// CPU time of the process during the run (user + system, all threads), s; Linux only.
    cpu_s: Option<f64>,
    instance_steps_per_s: f64,
    results: Vec<RunSummary>,
}

/// The speed of instance `i` of `n`, km/h (module doc).
pub fn bench_speed_kmh(i: usize, n: usize) -> f64 {
    if n <= 1 {
        20.0
    } else {
        20.0 + 60.0 * i as f64 / (n - 1) as f64
    }
}

/// The batch of the module doc.
fn batch(args: &BenchArgs) -> Result<Vec<BuiltModel>> {
    if args.instances == 0 {
        return Err(InputError("--instances: must be at least 1".into()).into());
    }
    if let Some(v) = args.speed.filter(|v| !(v.is_finite() && *v >= 0.0)) {
        return Err(InputError(format!("--speed-kmh {v}: must be a finite speed ≥ 0 km/h")).into());
    }
    let mut base = args.params.builder()?;
    if let Some(d) = args.duration {
        let file_skip = model::validated(&base)?.simulation.skip;
        base.set("simulation.duration", toml::Value::Float(d), "--duration")?;
        base.set(
            "simulation.skip",
            toml::Value::Float(file_skip.min(0.25 * d)),
            "--duration",
        )?;
    }
    let base = model::validated(&base)?;
    (0..args.instances)
        .map(|i| {
            let speed = args
                .speed
                .unwrap_or_else(|| bench_speed_kmh(i, args.instances));
            let at_speed = base.rebuilt(|p| p.simulation.speed_kmh = speed);
            Ok(at_speed.map_err(|e| InputError(e.to_string()))?)
        })
        .collect()
}

pub fn bench(args: BenchArgs) -> Result<()> {
    let nonlinear = args.model == Model::Nonlinear;
    let (choice, asked) = (args.engine.engine, args.engine.precision.requested());
    if nonlinear && (choice == EngineChoice::Gpu || asked == Some(Precision::F32)) {
        return Err(InputError("bench --model nonlinear: the nonlinear engine is the CPU's, in f64 (use --engine cpu|auto --precision f64)".into()).into());
    }
    let params = batch(&args)?;
    let (engine, precision) = if nonlinear {
        (Engine::Cpu, Precision::F64)
    } else {
        args.engine.select()?
    };
    if let Engine::Gpu(_) = &engine {
        // Untimed: the driver compiles a pipeline at its first dispatch.
        engine.run_linear(&params[..1], precision, &|_| {})?;
    }
    let cpu0 = process_cpu_s();
    let start = Instant::now();
    let results: Vec<RunResult> = if nonlinear && args.scalar_reference {
        pantosweep::engine::cpu::run_nonlinear_reference(&params, &|_| {})
    } else if nonlinear && (args.autovectorised || args.hand_vectorised) {
        return Err(InputError(
            "bench --autovectorised/--hand-vectorised measure the linear model only (the \
             nonlinear frame always runs the compiler-vectorised lanes)"
                .into(),
        )
        .into());
    } else if nonlinear {
        pantosweep::engine::cpu::run_nonlinear(&params, &|_| {})
    } else if args.autovectorised || args.hand_vectorised {
        pantosweep::engine::cpu::run_linear_avx512_variant(&params, precision, args.autovectorised)
            .ok_or_else(|| {
                InputError("bench --autovectorised/--hand-vectorised need AVX-512F".into())
            })?
    } else {
        engine.run_linear(&params, precision, &|_| {})?
    };
    let wall_s = start.elapsed().as_secs_f64();
    let cpu_s = process_cpu_s().zip(cpu0).map(|(b, a)| b - a);

    let sim = &params[0].simulation;
    // Each instance's steps as the engine runs them (on a line of `catenary.spans` the run is
    // the line, so its length depends on the speed).
    let steps_of = |p: &Params| pantosweep::engine::timing::Timing::of(p).steps;
    let steps = steps_of(&params[0]);
    let instance_steps: u64 = params.iter().map(|p| steps_of(p) + 1).sum();
    let report = BenchReport {
        engine: engine.name().to_string(),
        adapter: engine.adapter(),
        simd: (matches!(engine, Engine::Cpu)).then(|| {
            if nonlinear && args.scalar_reference {
                "scalar-reference"
            } else if args.autovectorised {
                "avx512-autovectorised"
            } else if args.hand_vectorised {
                "avx512-hand-vectorised"
            } else {
                SimdLevel::detect().name()
            }
        }),
        model: args.model.name(),
        precision: precision.name(),
        instances: params.len(),
        threads: rayon::current_num_threads(),
        dt_s: sim.dt,
        duration_s: sim.duration,
        skip_s: sim.skip,
        steps,
        first_counted_step: pantosweep::engine::timing::Timing::of(&params[0]).first_counted,
        instance_steps,
        wall_s,
        cpu_s,
        instance_steps_per_s: instance_steps as f64 / wall_s,
        results: params
            .iter()
            .zip(&results)
            .map(|(p, r)| RunSummary::new(args.model.name(), p.simulation.speed_kmh, r, &[]))
            .collect(),
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        let adapter = report
            .adapter
            .as_deref()
            .or(report.simd)
            .map(|a| format!(" ({a})"))
            .unwrap_or_default();
        let (shortest, longest) = params.iter().fold((u64::MAX, 0), |(lo, hi), p| {
            let n = steps_of(p) + 1;
            (lo.min(n), hi.max(n))
        });
        let runs = if shortest == longest {
            format!(
                "× {longest} steps (dt {} s, {} s)",
                sim.dt,
                (longest - 1) as f64 * sim.dt
            )
        } else {
            format!(
                "× {shortest}–{longest} steps (dt {} s; each runs its line), {instance_steps} instance-steps",
                sim.dt
            )
        };
        println!(
            "engine {}{adapter}, {}, {}, {} instances {runs}, {} threads",
            report.engine, report.model, report.precision, report.instances, report.threads
        );
        match cpu_s {
            Some(cpu) => {
                println!("wall time           {wall_s:.4} s (process CPU time {cpu:.2} s)")
            }
            None => println!("wall time           {wall_s:.4} s"),
        }
        println!("instance-steps/s    {:.4e}", report.instance_steps_per_s);
    }
    Ok(())
}

/// User + system CPU time of this process so far, s (Linux `/proc/self/stat`, 100 Hz ticks).
fn process_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name: state is the 1st, utime the 12th, stime the 13th.
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}
