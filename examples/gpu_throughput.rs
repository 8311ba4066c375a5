//! Instance-steps per second of the GPU engine (f32, f64) beside the CPU engine (f32, f64) on
//! the same instances: the default collector at N speeds spread over 20–80 km/h.
//!
//! ```text
//! cargo run --release --example gpu_throughput -- [INSTANCES] [DURATION_S]   # default 4096 2
//! ```
//!
//! Instance-steps = N × (steps + 1) per `run_linear` call, timed alone (the engine and its
//! pipelines are built, and the buffers sized by a warm-up run, before the clock starts).
//! `WGPU_BACKEND` / `WGPU_ADAPTER_NAME` choose the adapter. Not a criterion bench (that is
//! `benches/engines.rs`); a quick figure for the README.

use pantosweep::engine::gpu::GpuEngine;
use pantosweep::engine::{cpu, Precision, RunResult};
use pantosweep::model::BuiltModel;
use pantosweep::params::ParamsBuilder;
use std::time::Instant;

fn instances(n: usize, duration: f64) -> Vec<BuiltModel> {
    (0..n)
        .map(|i| {
            let mut b = ParamsBuilder::defaults();
            let v = if n > 1 {
                20.0 + 60.0 * i as f64 / (n - 1) as f64
            } else {
                20.0
            };
            b.set(
                "simulation.speed_kmh",
                toml::Value::Float(v),
                "gpu_throughput",
            )
            .unwrap();
            b.set(
                "simulation.duration",
                toml::Value::Float(duration),
                "gpu_throughput",
            )
            .unwrap();
            b.set(
                "simulation.skip",
                toml::Value::Float(duration / 4.0),
                "gpu_throughput",
            )
            .unwrap();
            pantosweep::model::validated(&b).expect("valid parameters")
        })
        .collect()
}

fn timed(label: &str, instance_steps: f64, run: impl FnOnce() -> Vec<RunResult>) -> Vec<RunResult> {
    let t = Instant::now();
    let out = run();
    let s = t.elapsed().as_secs_f64();
    println!(
        "{label:<28} {s:>9.3} s {:>12.3e} instance-steps/s",
        instance_steps / s
    );
    out
}

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args
        .next()
        .map(|a| a.parse().expect("INSTANCES"))
        .unwrap_or(4096);
    let duration: f64 = args
        .next()
        .map(|a| a.parse().expect("DURATION_S"))
        .unwrap_or(2.0);
    let ps = instances(n, duration);
    let steps = ps[0].simulation.steps() + 1;
    let work = (n as u64 * steps) as f64;
    println!(
        "{n} instances × {steps} steps = {work:.3e} instance-steps (dt = {} s)",
        ps[0].simulation.dt
    );
    println!("CPU: {} threads (rayon)", rayon::current_num_threads());

    let cpu64 = timed("cpu f64 (SIMD lanes)", work, || {
        cpu::run_linear(&ps, Precision::F64, &|_| {})
    });
    let _ = timed("cpu f32 (SIMD lanes)", work, || {
        cpu::run_linear(&ps, Precision::F32, &|_| {})
    });

    let gpu = match GpuEngine::new() {
        Ok(g) => g,
        Err(e) => {
            println!("no GPU figures: {e}");
            return;
        }
    };
    println!(
        "GPU: {} ({:?}, {:?}, driver {} {})",
        gpu.adapter_name(),
        gpu.adapter_info().backend,
        gpu.adapter_info().device_type,
        gpu.adapter_info().driver,
        gpu.adapter_info().driver_info
    );
    let mut precisions = vec![Precision::F32];
    if gpu.supports_f64() {
        precisions.push(Precision::F64);
    }
    for p in precisions {
        // Warm-up: sizes the buffers, lets the driver finish compiling.
        gpu.run_linear(&ps[..ps.len().min(64)], p, &|_| {})
            .expect("gpu warm-up");
        let out = timed(&format!("gpu {}", p.name()), work, || {
            gpu.run_linear(&ps, p, &|_| {}).expect("gpu run")
        });
        // A sanity figure: the largest relative deviation of σ from the CPU's f64.
        let worst = out
            .iter()
            .zip(&cpu64)
            .map(|(g, c)| ((g.stats.std_n - c.stats.std_n) / c.stats.std_n).abs())
            .fold(0.0, f64::max);
        println!("{:<28} max |Δσ/σ| vs cpu f64 = {worst:.2e}", "");
    }
}
