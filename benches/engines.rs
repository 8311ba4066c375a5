//! Engine throughput in instance-steps per second (criterion).
//!
//! `cargo bench --bench engines` runs the full set: the CPU linear engine in f64 and f32, the
//! GPU engine in f32 and f64 (skipped with a note where `Engine::select_for(Gpu, …)` finds
//! no adapter, or none with SHADER_F64), and the CPU nonlinear engine (f64, about 10⁶
//! instance-steps per sample), at 1, 64, 1,024 and 16,384 instances. The batch is that of `pantosweep bench`:
//! the default collector at speeds 20 + 60·i/(N−1) km/h, with a simulated duration chosen per
//! size so that one sample takes roughly 0.1–1 s, and skip = min(1 s, duration / 4). The
//! throughput counted is instances × (N_s + 1) steps per call, the same count as
//! `pantosweep bench` (N_s = round(duration / Δt); step 0 is the initial evaluation).
//!
//! Short mode, for CI: with `PANTOSWEEP_BENCH_SHORT=1`, or when criterion runs in test mode
//! (`cargo test --benches` runs each bench once, without `--bench`), the sizes are 1, 64 and
//! 1,024 instances over 0.02 s (200 steps).
//!
//! The machines this project is measured on have 2 cores sharing roughly one core's
//! floating-point throughput; see docs/performance.md for the figures.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use pantosweep::engine::{Engine, EngineChoice, Precision};
use pantosweep::model::BuiltModel;
use pantosweep::params::ParamsBuilder;
use std::hint::black_box;
use std::time::Duration;

/// Whether to run the tiny CI sizes.
fn short_mode() -> bool {
    std::env::var("PANTOSWEEP_BENCH_SHORT").is_ok_and(|v| v == "1")
        || !std::env::args().any(|a| a == "--bench")
}

/// The sizes and the simulated duration (s) of each.
fn sizes() -> Vec<(usize, f64)> {
    if short_mode() {
        vec![(1, 0.02), (64, 0.02), (1024, 0.02)]
    } else {
        // About 1e8 instance-steps per sample at the large sizes (0.1–1 s on this kind of
        // machine); the small ones are capped at 20 s of simulated time.
        [1usize, 64, 1024, 16384]
            .into_iter()
            .map(|n| (n, (1e8 / n as f64 * 1e-4).clamp(0.2, 20.0)))
            .collect()
    }
}

/// N instances of the default collector at 20 + 60·i/(N−1) km/h (as `pantosweep bench`).
fn batch(n: usize, duration: f64) -> Vec<BuiltModel> {
    let mut b = ParamsBuilder::defaults();
    let skip = b
        .build()
        .expect("defaults")
        .simulation
        .skip
        .min(0.25 * duration);
    b.set("simulation.duration", toml::Value::Float(duration), "bench")
        .unwrap();
    b.set("simulation.skip", toml::Value::Float(skip), "bench")
        .unwrap();
    let base = pantosweep::model::validated(&b).expect("bench batch");
    (0..n)
        .map(|i| {
            base.rebuilt(|p| {
                p.simulation.speed_kmh = if n <= 1 {
                    20.0
                } else {
                    20.0 + 60.0 * i as f64 / (n - 1) as f64
                }
            })
            .expect("bench batch at its speed")
        })
        .collect()
}

fn instance_steps(params: &[BuiltModel]) -> u64 {
    params.len() as u64 * (params[0].simulation.steps() + 1)
}

/// One group: `engine` in `precision` over every size.
fn linear_group(c: &mut Criterion, name: &str, engine: &Engine, precision: Precision) {
    let mut group = c.benchmark_group(name);
    for (n, duration) in sizes() {
        let params = batch(n, duration);
        group.throughput(Throughput::Elements(instance_steps(&params)));
        // criterion's minimum sample count; short warm-up and measurement for the big sizes.
        group.sample_size(10);
        group.warm_up_time(Duration::from_millis(if n >= 1024 { 500 } else { 300 }));
        group.measurement_time(Duration::from_secs(if n >= 1024 { 4 } else { 2 }));
        group.bench_with_input(BenchmarkId::from_parameter(n), &params, |b, params| {
            b.iter(|| {
                black_box(
                    engine
                        .run_linear(black_box(params), precision, &|_| {})
                        .expect("engine runs"),
                )
            })
        });
    }
    group.finish();
}

fn cpu_linear(c: &mut Criterion) {
    let engine = Engine::select(EngineChoice::Cpu).expect("the CPU engine always exists");
    eprintln!(
        "cpu_linear: SIMD level {}",
        pantosweep::engine::cpu::SimdLevel::detect().name()
    );
    linear_group(c, "cpu_linear_f64", &engine, Precision::F64);
    linear_group(c, "cpu_linear_f32", &engine, Precision::F32);
}

fn gpu_linear(c: &mut Criterion) {
    // Coded against the engine abstraction: these groups run wherever `Engine` finds a
    // GPU adapter (f64 only where it offers SHADER_F64).
    for precision in [Precision::F32, Precision::F64] {
        let name = format!("gpu_linear_{}", precision.name());
        match Engine::select_for(EngineChoice::Gpu, Some(precision)) {
            Ok(engine) => {
                let adapter = engine.adapter().unwrap_or_else(|| "unknown adapter".into());
                eprintln!("{name}: adapter {adapter}");
                linear_group(c, &name, &engine, precision);
            }
            Err(e) => eprintln!("{name}: skipped ({e})"),
        }
    }
}

fn cpu_nonlinear(c: &mut Criterion) {
    // The multibody frame model: f64 lanes of the best SIMD level, ~10× costlier per step than
    // the linear model: about 1e7 instance-steps per sample (0.01–2 s simulated).
    let mut group = c.benchmark_group("cpu_nonlinear_f64");
    for (n, duration) in sizes() {
        let duration = if short_mode() {
            duration
        } else {
            (1e7 / n as f64 * 1e-4).clamp(0.01, 2.0)
        };
        let params = batch(n, duration);
        group.throughput(Throughput::Elements(instance_steps(&params)));
        group.sample_size(10);
        group.warm_up_time(Duration::from_millis(300));
        group.measurement_time(Duration::from_secs(if n >= 1024 { 4 } else { 2 }));
        group.bench_with_input(BenchmarkId::from_parameter(n), &params, |b, params| {
            b.iter(|| {
                black_box(pantosweep::engine::cpu::run_nonlinear(
                    black_box(params),
                    &|_| {},
                ))
            })
        });
    }
    group.finish();
}

/// The metro rigid-catenary case of `sweeps/metro-rigid-ocs.toml` on the dynamic rail: a 3-mass
/// chain on a 30-span rail with 100 modes, f64, one instance per rayon task; `extra`
/// assignments after these.
fn dynamic_rail_batch(n: usize, spans: u32, extra: &[&str]) -> Vec<BuiltModel> {
    let mut b = ParamsBuilder::defaults();
    let resolution = [
        "catenary.rayleigh_alpha=0.0125",
        "catenary.rayleigh_beta=1e-4",
        "catenary.modes=100",
        "catenary.elements_per_span=8",
        "simulation.skip=0",
        "simulation.skip_spans=8",
        "simulation.end_skip_spans=8",
        "track.tolerance=0",
    ];
    for a in pantosweep::params::METRO_LINE.iter().chain(&resolution) {
        b.set_assignment(a, "bench").unwrap();
    }
    b.set_assignment(&format!("catenary.spans={spans}"), "bench")
        .unwrap();
    b.set_assignment("simulation.speed_kmh=120", "bench")
        .unwrap();
    for a in extra {
        b.set_assignment(a, "bench").unwrap();
    }
    let base = pantosweep::model::validated(&b).expect("dynamic rail bench batch");
    (0..n)
        .map(|i| {
            base.rebuilt(|p| p.simulation.speed_kmh = 120.0 + 40.0 * i as f64 / n.max(2) as f64)
                .expect("dynamic rail bench batch at its speed")
        })
        .collect()
}

/// One benchmark of `group`: the dynamic-rail instances `params` on the CPU engine in f64,
/// the throughput their steps (a train's steps count once, all its collectors advancing).
fn bench_dynamic_rail(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    id: impl std::fmt::Display,
    params: &[BuiltModel],
) {
    let steps: u64 = params
        .iter()
        .map(|p| pantosweep::engine::timing::Timing::of(p).steps + 1)
        .sum();
    group.throughput(Throughput::Elements(steps));
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(300));
    group.measurement_time(Duration::from_secs(4));
    group.bench_with_input(BenchmarkId::from_parameter(id), params, |b, params| {
        b.iter(|| {
            black_box(pantosweep::engine::cpu::run_linear(
                black_box(params),
                Precision::F64,
                &|_| {},
            ))
        })
    });
}

fn cpu_dynamic_rail(c: &mut Criterion) {
    // Short lines (2 spans: 16 m, ~0.45 s at 120–160 km/h) on the 30-span rail's reduction
    // would change the rail; keep 30 spans and few instances instead.
    let mut group = c.benchmark_group("cpu_dynamic_rail_f64_30spans_100modes");
    for n in if short_mode() { vec![2] } else { vec![16, 64] } {
        bench_dynamic_rail(&mut group, n, &dynamic_rail_batch(n, 30, &[]));
    }
    group.finish();
}

/// One collector and a train of two 20 m apart on the 30-span, 100-mode metro rail: the
/// throughput counts train steps (both collectors advance in each), so the ratio of the two is
/// what a second collector costs.
fn cpu_train(c: &mut Criterion) {
    let mut group = c.benchmark_group("cpu_train_f64_30spans_100modes");
    let n = if short_mode() { 2 } else { 16 };
    for (name, offsets) in [("1_collector", "[0.0]"), ("2_collectors", "[0.0, 20.0]")] {
        let train = format!("train.pantograph_offsets={offsets}");
        bench_dynamic_rail(&mut group, name, &dynamic_rail_batch(n, 30, &[&train]));
    }
    group.finish();
}

criterion_group!(
    benches,
    cpu_linear,
    gpu_linear,
    cpu_nonlinear,
    cpu_dynamic_rail,
    cpu_train
);
criterion_main!(benches);
