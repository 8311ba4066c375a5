//! The hand-written AVX-512 vector types of the CPU engine against the portable lanes compiled
//! for AVX-512F and left to the compiler's vectoriser (what a runtime-dispatch crate over
//! portable code gives), in one run, on the `bench` batch (the default collector at speeds
//! 20–80 km/h, all instances sharing one timing).
//!
//! `cargo run --release --example simd_compare -- [INSTANCES] [DURATION_S]` (default 2048, 2 s).
//! Prints instance-steps/s of each, fastest of three, and checks that both agree bit for bit.

use pantosweep::engine::cpu;
use pantosweep::engine::Precision;
use pantosweep::params::{Params, ParamsBuilder};
use std::time::Instant;

fn batch(n: usize, duration: f64) -> Vec<Params> {
    (0..n)
        .map(|i| {
            let mut b = ParamsBuilder::defaults();
            let speed = 20.0 + 60.0 * i as f64 / (n.max(2) - 1) as f64;
            b.set("simulation.speed_kmh", toml::Value::Float(speed), "example")
                .unwrap();
            b.set(
                "simulation.duration",
                toml::Value::Float(duration),
                "example",
            )
            .unwrap();
            b.set(
                "simulation.skip",
                toml::Value::Float(0.25 * duration),
                "example",
            )
            .unwrap();
            b.build().expect("valid batch")
        })
        .collect()
}

fn best_of_three(f: &dyn Fn()) -> f64 {
    (0..3)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args
        .next()
        .map(|a| a.parse().expect("INSTANCES"))
        .unwrap_or(2048);
    let duration: f64 = args
        .next()
        .map(|a| a.parse().expect("DURATION_S"))
        .unwrap_or(2.0);
    let ps = batch(n, duration);
    let steps = (ps[0].simulation.steps() + 1) as f64 * n as f64;
    for precision in [Precision::F64, Precision::F32] {
        let Some(auto) = cpu::run_linear_autovectorised(&ps, precision) else {
            println!("no AVX-512F here: nothing to compare");
            return;
        };
        let hand = cpu::run_linear_at(cpu::SimdLevel::Avx512, &ps, precision, &|_| {});
        assert_eq!(auto, hand, "both paths give bitwise the same results");
        let t_hand = best_of_three(&|| {
            cpu::run_linear_at(cpu::SimdLevel::Avx512, &ps, precision, &|_| {});
        });
        let t_auto = best_of_three(&|| {
            cpu::run_linear_autovectorised(&ps, precision);
        });
        println!(
            "{}: hand-written AVX-512 {:.3e} instance-steps/s, compiler-vectorised lanes {:.3e}: hand-written is {:.2}x",
            precision.name(),
            steps / t_hand,
            steps / t_auto,
            t_auto / t_hand
        );
    }
}
