//! The GPU engine against the CPU engine, instance by instance (the determinism domains of
//! docs/reliability.md: f64 ≤ 1e-10 relative, f32 bounds below), over a
//! spread of speed, rail stiffness, finger-plate tolerance and static force that includes
//! instances losing contact; batches split at any size give identical results; full base
//! excitation with an excitation mass other than M_F loads the frame alike.
//!
//! Without an adapter these tests print `SKIPPED: no GPU adapter` and pass; with
//! `PANTOSWEEP_REQUIRE_GPU=1` (CI, on lavapipe) they fail instead (`tests/it/common.rs`).

use crate::common;

use pantosweep::engine::cpu;
use pantosweep::engine::gpu::Kernel;
use pantosweep::engine::{Precision, RunResult, RunStatus};
use pantosweep::model::BuiltModel;
use pantosweep::params::ParamsBuilder;

/// `n` instances: speed 10–120 km/h, K_max 1.21e5–2.4e5 N/m with K_min 55–98 % of it,
/// tolerance 3–50 mm, F_s 15–75 N; 3 s with 0.5 s skipped, every fifth instance 2.5 s (a second
/// timing group, so results must come back in input order across groups).
fn instances(n: usize) -> Vec<BuiltModel> {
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
    /// Where the largest force acts, m (`max_at_m`), over the instances within the tolerance.
    max_at_m: f64,
    /// Instances whose maximum moved to another (tied) peak.
    moved_max: usize,
}

/// Per-instance bounds, relative: F_m, σ, and max/min (a min of 0 is compared to the max).
#[derive(Debug, Clone, Copy)]
struct Tolerances {
    mean: f64,
    std: f64,
    extreme: f64,
    /// Loss of contact in samples.
    loss_samples: f64,
    /// Where the largest force acts, m.
    max_at_m: f64,
}

/// f64 on the GPU against f64 on the CPU: the same operations, rounded the same way except
/// where the GPU's compiler contracts or reorders (measured on lavapipe: F_m 2e-16, σ 4e-15,
/// max/min 8e-14).
const F64: Tolerances = Tolerances {
    mean: 1e-10,
    std: 1e-10,
    extreme: 1e-10,
    loss_samples: 0.0,
    max_at_m: 0.0,
};

/// f32 (GPU or CPU lanes) against the f64 CPU reference: the state is kept as deviations from
/// equilibrium and the phases are re-anchored in f64 per chunk, so f32 loses only its own
/// rounding of the vibration (measured: F_m 9e-8, σ 3.4e-6, max/min 5.7e-5).
const F32_VS_F64: Tolerances = Tolerances {
    mean: 1e-6,
    std: 1e-4,
    extreme: 2e-4,
    loss_samples: 1.0,
    max_at_m: 1.0,
};

/// f32 on the GPU against f32 on the CPU lanes (measured: F_m 1.7e-7, σ 1.0e-6, max/min 7.9e-5).
const F32_VS_F32: Tolerances = Tolerances {
    mean: 1e-6,
    std: 1e-4,
    extreme: 2e-4,
    loss_samples: 1.0,
    max_at_m: 1.0,
};

/// Checks `got` against `reference` per instance within `tol`; returns the largest deviations.
fn compare(what: &str, got: &[RunResult], reference: &[RunResult], tol: Tolerances) -> Deviations {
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
        // The rail's uplift (the spring's deflection on these stiffness rails) against its
        // largest magnitude, within the extremes' tolerance; no bracket on either side.
        let scale = r.rail_uplift_max_m.abs().max(r.rail_uplift_min_m.abs());
        let uplift = (g.rail_uplift_max_m - r.rail_uplift_max_m)
            .abs()
            .max((g.rail_uplift_min_m - r.rail_uplift_min_m).abs())
            / scale;
        assert!(
            uplift <= tol.extreme,
            "rail uplift off by {uplift:.2e} relative ({tol:?}): {}",
            ctx()
        );
        assert_eq!(g.support_uplift_max_m, r.support_uplift_max_m, "{}", ctx());
        let loss = (g.contact_loss_pct - r.contact_loss_pct).abs() * r.samples as f64 / 100.0;
        assert!(
            mean <= tol.mean,
            "mean off by {mean:.2e} relative ({tol:?}): {}",
            ctx()
        );
        assert!(
            std <= tol.std,
            "σ off by {std:.2e} relative ({tol:?}): {}",
            ctx()
        );
        assert!(
            extreme <= tol.extreme,
            "max/min off by {extreme:.2e} relative ({tol:?}): {}",
            ctx()
        );
        assert!(
            loss <= tol.loss_samples + 1e-9,
            "loss of contact off by {loss} samples ({tol:?}): {}",
            ctx()
        );
        d.mean = d.mean.max(mean);
        d.std = d.std.max(std);
        d.extreme = d.extreme.max(extreme);
        d.loss_samples = d.loss_samples.max(loss);
        // Where the maximum acts: the same step, or (where two peaks tie to the engines'
        // rounding) another whose force is the same maximum, within the extremes' tolerance,
        // checked above; such ties must stay rare.
        let max_at = (g.max_at_m - r.max_at_m).abs();
        if max_at > tol.max_at_m {
            d.moved_max += 1;
        } else {
            d.max_at_m = d.max_at_m.max(max_at);
        }
        d.losing += (r.contact_loss_pct > 0.0) as usize;
    }
    eprintln!("{what}: max relative deviations {d:?}");
    assert!(
        d.moved_max * 20 <= got.len(),
        "{what}: the largest force moved to another peak in {} of {} instances",
        d.moved_max,
        got.len()
    );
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
    let d = compare("gpu f64 vs cpu f64", &got, &reference, F64);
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
    let d = compare("gpu f32 vs cpu f64", &got, &reference, F32_VS_F64);
    assert!(
        d.losing >= 5,
        "the spread must include instances that lose contact ({} do)",
        d.losing
    );
    // The same f32 arithmetic on the CPU lanes.
    let lanes = cpu::run_linear(&ps, Precision::F32, &|_| {});
    compare("gpu f32 vs cpu f32", &got, &lanes, F32_VS_F32);
    compare("cpu f32 vs cpu f64", &lanes, &reference, F32_VS_F64);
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
    let timing = pantosweep::engine::timing::Timing::of(&ps[0]);
    let kernel = Kernel::Linear;
    let state = kernel.state_reals(&ps);
    assert!(
        gpu.batch_limit(kernel, state, timing, precision) >= ps.len(),
        "one batch holds the whole sweep"
    );
    let gpu = gpu.with_max_batch(7);
    assert_eq!(gpu.batch_limit(kernel, state, timing, precision), 7);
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
        crate::common::command()
            .args([
                "table",
                "--speed-kmh",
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
    let ps: Vec<BuiltModel> = (0..24)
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
    compare("fe profile: gpu f64 vs cpu f64", &got, &reference, F64);
}

/// Full base excitation (χ = 1) with excitation masses other than M_F
/// (`pantograph.frame_excitation_mass`, 4–16 kg; M_F = 8.5 kg) mixed with paper-mode instances in one batch:
/// the GPU loads the frame with the same −M_exc ζ as the CPU lanes.
#[test]
fn full_base_excitation_with_an_excitation_mass_matches_the_cpu() {
    let Some(gpu) = common::gpu_or_skip() else {
        return;
    };
    let ps: Vec<BuiltModel> = (0..24)
        .map(|i| {
            let mut b = ParamsBuilder::defaults();
            let f = |v: f64| toml::Value::Float(v);
            b.set(
                "simulation.full_base_excitation",
                toml::Value::Boolean(i % 4 != 3),
                "test",
            )
            .unwrap();
            b.set(
                "pantograph.frame_excitation_mass",
                f([4.0, 6.0, 10.6, 13.0, 16.0][i % 5]),
                "test",
            )
            .unwrap();
            b.set("simulation.speed_kmh", f(20.0 + 5.0 * i as f64), "test")
                .unwrap();
            b.set("track.beam_length", f(4.0), "test").unwrap();
            b.set("track.tolerance", f(0.01), "test").unwrap();
            b.set("simulation.duration", f(2.0), "test").unwrap();
            b.set("simulation.skip", f(0.5), "test").unwrap();
            pantosweep::model::validated(&b).unwrap()
        })
        .collect();
    let reference = cpu::run_linear(&ps, Precision::F64, &|_| {});
    // The excitation mass acts: with M_exc = M_F the CPU gives other σ under χ = 1.
    let with_m_frame: Vec<BuiltModel> = ps
        .iter()
        .map(|p| {
            let mut q = p.params().clone();
            q.pantograph.frame_excitation_mass = q.pantograph.m_frame;
            crate::common::built(&q)
        })
        .collect();
    let old = cpu::run_linear(&with_m_frame, Precision::F64, &|_| {});
    for (i, (r, o)) in reference.iter().zip(&old).enumerate() {
        let differs = (r.stats.std_n - o.stats.std_n).abs() > 1e-3 * o.stats.std_n;
        assert_eq!(
            differs, ps[i].simulation.full_base_excitation,
            "instance {i}"
        );
    }
    if gpu.supports_f64() {
        let got = gpu
            .run_linear(&ps, Precision::F64, &|_| {})
            .expect("gpu run");
        compare(
            "full base excitation: gpu f64 vs cpu f64",
            &got,
            &reference,
            F64,
        );
    }
    let got = gpu
        .run_linear(&ps, Precision::F32, &|_| {})
        .expect("gpu run");
    compare(
        "full base excitation: gpu f32 vs cpu f64",
        &got,
        &reference,
        F32_VS_F64,
    );
    let lanes = cpu::run_linear(&ps, Precision::F32, &|_| {});
    compare(
        "full base excitation: gpu f32 vs cpu f32",
        &got,
        &lanes,
        F32_VS_F32,
    );
}
