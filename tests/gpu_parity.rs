//! The GPU engine against the CPU engine, instance by instance (issue 4's tolerances), over a
//! spread of speed, rail stiffness, finger-plate tolerance and static force that includes
//! instances losing contact; batches split at any size give identical results.
//!
//! Without an adapter these tests print `SKIPPED: no GPU adapter` and pass; with
//! `PANTOSWEEP_REQUIRE_GPU=1` (CI, on lavapipe) they fail instead (`tests/common/mod.rs`).

mod common;

use pantosweep::engine::cpu;
use pantosweep::engine::{Precision, RunResult, RunStatus};
use pantosweep::params::{Params, ParamsBuilder};

/// `n` instances: speed 10–120 km/h, K_max 1.21e5–2.4e5 N/m with K_min 55–98 % of it,
/// tolerance 3–50 mm, F_s 15–75 N; 3 s with 0.5 s skipped, every fifth instance 2.5 s (a second
/// timing group, so results must come back in input order across groups).
fn instances(n: usize) -> Vec<Params> {
    (0..n)
        .map(|i| {
            let mut b = ParamsBuilder::defaults();
            let mut set = |k: &str, v: f64| b.set(k, toml::Value::Float(v), "test").unwrap();
            let k_max = 1.21e5 + 4.0e4 * ((i / 3) % 4) as f64;
            set(
                "simulation.speed_kmh",
                10.0 + 110.0 * (i % 12) as f64 / 11.0,
            );
            set("catenary.k_max", k_max);
            set("catenary.k_min", k_max * [0.98, 0.8, 0.55][(i / 2) % 3]);
            set("track.tolerance", [0.003, 0.01, 0.025, 0.05][(i / 5) % 4]);
            set(
                "pantograph.static_force",
                [59.2, 35.0, 15.0, 75.0][(i / 7) % 4],
            );
            set("simulation.duration", if i % 5 == 4 { 2.5 } else { 3.0 });
            set("simulation.skip", 0.5);
            pantosweep::model::validated(&b).unwrap()
        })
        .collect()
}

/// The largest deviations of one engine from the reference, over all instances.
#[derive(Debug, Default)]
struct Deviations {
    mean: f64,
    std: f64,
    extreme: f64,
    /// Loss of contact in samples.
    loss_samples: f64,
    losing: usize,
}

/// Checks `got` against `reference` per instance: mean within 1e-4 relative, σ within `std_tol`
/// relative, max/min within 1e-3 relative, loss-of-contact % within one sample's worth.
fn compare(what: &str, got: &[RunResult], reference: &[RunResult], std_tol: f64) -> Deviations {
    assert_eq!(got.len(), reference.len());
    let mut d = Deviations::default();
    for (i, (g, r)) in got.iter().zip(reference).enumerate() {
        let (g, r) = (&g.stats, &r.stats);
        let ctx = || format!("{what}, instance {i}:\n  got       {g:?}\n  reference {r:?}");
        assert_eq!(got[i].status, RunStatus::Ok, "{}", ctx());
        assert_eq!(reference[i].status, RunStatus::Ok, "{}", ctx());
        assert_eq!(g.samples, r.samples, "{}", ctx());
        let rel = |a: f64, b: f64| if a == b { 0.0 } else { (a - b).abs() / b.abs() };
        let mean = rel(g.mean_n, r.mean_n);
        let std = rel(g.std_n, r.std_n);
        let extreme = rel(g.max_n, r.max_n).max(if r.min_n == 0.0 {
            g.min_n.abs() / r.max_n
        } else {
            rel(g.min_n, r.min_n)
        });
        let loss = (g.contact_loss_pct - r.contact_loss_pct).abs() * r.samples as f64 / 100.0;
        assert!(mean <= 1e-4, "mean off by {mean:.2e} relative: {}", ctx());
        assert!(
            std <= std_tol,
            "σ off by {std:.2e} relative (tolerance {std_tol:.0e}): {}",
            ctx()
        );
        assert!(
            extreme <= 1e-3,
            "max/min off by {extreme:.2e} relative: {}",
            ctx()
        );
        assert!(
            loss <= 1.0 + 1e-9,
            "loss of contact off by {loss} samples: {}",
            ctx()
        );
        d.mean = d.mean.max(mean);
        d.std = d.std.max(std);
        d.extreme = d.extreme.max(extreme);
        d.loss_samples = d.loss_samples.max(loss);
        d.losing += (r.contact_loss_pct > 0.0) as usize;
    }
    eprintln!("{what}: max relative deviations {d:?}");
    d
}

const N: usize = 240;

#[test]
fn f64_gpu_matches_the_cpu_per_instance() {
    let Some(gpu) = common::gpu_f64_or_skip() else {
        return;
    };
    let ps = instances(N);
    let reference = cpu::run_linear(&ps, Precision::F64, &|_| {});
    let got = gpu
        .run_linear(&ps, Precision::F64, &|_| {})
        .expect("gpu run");
    let d = compare("gpu f64 vs cpu f64", &got, &reference, 1e-6);
    assert!(
        d.losing >= 5,
        "the spread must include instances that lose contact ({} do)",
        d.losing
    );
    assert!(d.losing < N, "and instances that keep it");
    // The spectra are taken from the same decimated series: the same strongest peak.
    for (g, r) in got.iter().zip(&reference) {
        if let (Some(a), Some(b)) = (g.peaks.first(), r.peaks.first()) {
            assert!(
                (a.freq_hz - b.freq_hz).abs() <= 1e-6 * b.freq_hz.max(1.0),
                "peaks {:?} vs {:?}",
                g.peaks,
                r.peaks
            );
        }
    }
}

#[test]
fn f32_gpu_matches_the_cpu_per_instance() {
    let Some(gpu) = common::gpu_or_skip() else {
        return;
    };
    let ps = instances(N);
    let reference = cpu::run_linear(&ps, Precision::F64, &|_| {});
    let got = gpu
        .run_linear(&ps, Precision::F32, &|_| {})
        .expect("gpu run");
    let d = compare("gpu f32 vs cpu f64", &got, &reference, 1e-2);
    assert!(
        d.losing >= 5,
        "the spread must include instances that lose contact ({} do)",
        d.losing
    );
    // The same f32 arithmetic on the CPU lanes.
    let lanes = cpu::run_linear(&ps, Precision::F32, &|_| {});
    compare("gpu f32 vs cpu f32", &got, &lanes, 1e-2);
}

#[test]
fn batches_split_at_any_size_give_identical_results() {
    let Some(gpu) = common::gpu_or_skip() else {
        return;
    };
    let ps = instances(53);
    let precision = if gpu.supports_f64() {
        Precision::F64
    } else {
        Precision::F32
    };
    let whole = gpu.run_linear(&ps, precision, &|_| {}).expect("gpu run");
    let timing = cpu::Timing::of(&ps[0]);
    assert!(
        gpu.batch_limit(timing, precision) >= ps.len(),
        "one batch holds the whole sweep"
    );
    let gpu = gpu.with_max_batch(7);
    assert_eq!(gpu.batch_limit(timing, precision), 7);
    let last = std::sync::atomic::AtomicUsize::new(0);
    let split = gpu
        .run_linear(&ps, precision, &|n| {
            last.fetch_max(n, std::sync::atomic::Ordering::Relaxed);
        })
        .expect("gpu run");
    assert_eq!(
        last.into_inner(),
        ps.len(),
        "progress reaches the instance count"
    );
    assert_eq!(split, whole, "batches of 7 vs one batch");
    // The reused engine (its buffers sized for 7 now) gives the same again in the other precision.
    let f32_whole = gpu
        .with_max_batch(usize::MAX)
        .run_linear(&ps, Precision::F32, &|_| {})
        .expect("gpu run");
    assert_eq!(f32_whole.len(), ps.len());
}

#[test]
fn an_empty_sweep_is_empty() {
    let Some(gpu) = common::gpu_or_skip() else {
        return;
    };
    assert!(gpu
        .run_linear(&[], Precision::F32, &|_| {})
        .expect("gpu run")
        .is_empty());
}

#[test]
fn engine_choice_without_an_adapter() {
    // No Metal adapter exists on Linux; elsewhere this may find one, so it runs on Linux only.
    if !cfg!(target_os = "linux") {
        return;
    }
    let run = |engine: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_pantosweep"))
            .args([
                "table",
                "--speeds",
                "20",
                "--set",
                "simulation.duration=1.5",
                "--engine",
                engine,
            ])
            .env("WGPU_BACKEND", "metal")
            .env_remove("WGPU_ADAPTER_NAME")
            .output()
            .expect("pantosweep runs")
    };
    let gpu = run("gpu");
    let stderr = String::from_utf8_lossy(&gpu.stderr);
    assert!(
        !gpu.status.success(),
        "--engine gpu without an adapter fails"
    );
    assert!(stderr.contains("no GPU adapter found"), "{stderr}");
    let auto = run("auto");
    let stderr = String::from_utf8_lossy(&auto.stderr);
    assert!(auto.status.success(), "{stderr}");
    assert!(
        stderr.contains("engine cpu"),
        "auto says it fell back: {stderr}"
    );
}

/// The FE stiffness profile (`catenary.profile = "fem"`, its cosine series on the GPU as on
/// the CPU) mixed with cosine-law instances in one batch.
#[test]
fn fe_profile_instances_match_the_cpu() {
    let Some(gpu) = common::gpu_f64_or_skip() else {
        return;
    };
    let ps: Vec<Params> = (0..24)
        .map(|i| {
            let mut b = pantosweep::params::ParamsBuilder::defaults();
            let f = |v: f64| toml::Value::Float(v);
            b.set("catenary.ei", f(6_000.0 + 2_000.0 * (i % 4) as f64), "test")
                .unwrap();
            b.set("catenary.k_support", f(5.5e4), "test").unwrap();
            b.set("catenary.span", f(1.6), "test").unwrap();
            if i % 2 == 0 {
                b.set(
                    "catenary.profile",
                    toml::Value::String("fem".into()),
                    "test",
                )
                .unwrap();
            }
            b.set("simulation.speed_kmh", f(20.0 + 3.0 * i as f64), "test")
                .unwrap();
            b.set("simulation.duration", f(2.0), "test").unwrap();
            b.set("simulation.skip", f(0.5), "test").unwrap();
            pantosweep::model::validated(&b).unwrap()
        })
        .collect();
    let reference = cpu::run_linear(&ps, Precision::F64, &|_| {});
    let got = gpu
        .run_linear(&ps, Precision::F64, &|_| {})
        .expect("gpu run");
    compare("fe profile: gpu f64 vs cpu f64", &got, &reference, 1e-6);
}
