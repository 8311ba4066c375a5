//! The GPU kernels of the chain collector (`shaders/chain.wgsl`) and the dynamic rail
//! (`shaders/coupled.wgsl`), and the low-pass of the common chunk loop, against the CPU engine,
//! instance by instance, on batches that include loss of contact and mix run lengths: f64 within 1e-10 relative
//! on F_m, σ, max and min with equal loss counts; f32 within 1e-3 of the f64 CPU. Also the
//! engine's sizing (batches bounded by a storage binding forced below the adapter's) and the
//! precision fallback when the adapter has no `SHADER_F64`.
//!
//! Without an adapter these tests print `SKIPPED: no GPU adapter` and pass; with
//! `PANTOSWEEP_REQUIRE_GPU=1` (CI, on lavapipe) they fail instead (`tests/it/common.rs`).

use crate::common;
use crate::common::validated as params;

use pantosweep::engine::{cpu, Precision, RunResult, RunStatus, StepperKind};
use pantosweep::model::BuiltModel;

/// Parameters from TOML assignments (`key = value`) over the defaults.
/// The monorail's side rail of `sweeps/monorail-dynamic-rail.toml`, shortened to 30 spans
/// (25.5 m, one beam joint at 22 m) with 16 modes.
fn side_rail(model: &str) -> Vec<String> {
    [
        "pantograph.friction_frame = 0.0",
        "catenary.ei = 12000.0",
        "catenary.mass_per_m = 4.0",
        "catenary.k_support = 55000.0",
        "catenary.m_support = 1.5",
        "catenary.spans = 30",
        "catenary.rayleigh_alpha = 0.5",
        "catenary.rayleigh_beta = 1.0e-5",
        "catenary.gravity = 0.0",
        "catenary.contact_stiffness = 1.0e6",
        "catenary.modes = 16",
        "catenary.elements_per_span = 4",
        "catenary.profile = \"fem\"",
        "simulation.skip = 0.0",
        "simulation.skip_spans = 2",
        "simulation.end_skip_spans = 2",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([format!("catenary.model = \"{model}\"")])
    .collect()
}

/// A metro's overhead rail (`sweeps/metro-rigid-ocs.toml`, 6 spans of 8 m, 12 modes): gravity
/// on and busbar joints every 12 m, so that the static sag and its joint bubbles take part.
fn metro_rail() -> Vec<String> {
    [
        "catenary.model = \"dynamic\"",
        "catenary.span = 8.0",
        "catenary.spans = 6",
        "catenary.ei = 2.69e5",
        "catenary.mass_per_m = 7.25",
        "catenary.k_support = 6.0e4",
        "catenary.m_support = 7.0",
        "catenary.joint_mass = 2.84",
        "catenary.joint_spacing = 12.0",
        "catenary.rayleigh_alpha = 0.0125",
        "catenary.rayleigh_beta = 1.0e-4",
        "catenary.gravity = 9.81",
        "catenary.contact_stiffness = 82300.0",
        "catenary.modes = 12",
        "catenary.elements_per_span = 4",
        "track.tolerance = 0.0",
        "pantograph.friction_frame = 0.0",
        "simulation.skip = 0.0",
        "simulation.skip_spans = 1",
        "simulation.end_skip_spans = 1",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// The 2-DOF default collector as a chain of `masses` (1–4): the 2-mass chain is the 2-DOF
/// model without friction; 1 and 3 masses lump or split the frame.
fn chain_collector(masses: usize) -> Vec<String> {
    let (m, k, c) = match masses {
        1 => ("[10.0]", "[8000.0]", "[60.0]"),
        2 => ("[7.2, 11.0]", "[9400.0, 1300.0]", "[50.0, 24.0]"),
        _ => (
            "[4.0, 5.0, 9.0]",
            "[20000.0, 8000.0, 1500.0]",
            "[15.0, 20.0, 30.0]",
        ),
    };
    vec![
        "pantograph.model = \"chain\"".into(),
        format!("pantograph.masses = {m}"),
        format!("pantograph.stiffnesses = {k}"),
        format!("pantograph.dampings = {c}"),
    ]
}

/// A batch of every kernel: the 2-DOF and chains of 1–3 masses on the stiffness rail, and the
/// 2-DOF and a 3-mass chain on the dynamic side rail, at 20–80 km/h, tolerance 3–50 mm and
/// F_s 20–60 N (the light, fast, rough ones lose contact), every third one low-passed at 20 Hz;
/// then the metro rail (sag, joints) under chains of 3 and 4 masses at 60 km/h, light ones
/// losing contact, two of them on a stiffer rail (two rails in one batch).
fn mixed_batch() -> Vec<BuiltModel> {
    let mut out = Vec::new();
    for i in 0..6 {
        let mut a = metro_rail();
        a.extend(chain_collector(3 + i % 2));
        a.push("simulation.speed_kmh = 60.0".into());
        a.push(format!(
            "pantograph.static_force = {}",
            [110.0, 40.0, 15.0][i % 3]
        ));
        if i >= 4 {
            a.push("catenary.k_support = 1.2e5".into());
        }
        if i == 1 {
            a.push("simulation.lowpass_hz = 20.0".into());
        }
        out.push(params(&a));
    }
    for i in 0..24 {
        let rail = if i % 4 < 2 { "stiffness" } else { "dynamic" };
        let mut a = side_rail(rail);
        match i % 4 {
            0 => {}
            1 => a.extend(chain_collector(1 + (i / 4) % 3)),
            2 => {}
            _ => a.extend(chain_collector(3)),
        }
        a.push(format!(
            "simulation.speed_kmh = {}",
            20.0 + 60.0 * ((i * 7) % 12) as f64 / 11.0
        ));
        a.push(format!(
            "track.tolerance = {}",
            [0.003, 0.02, 0.05][(i / 2) % 3]
        ));
        a.push(format!(
            "pantograph.static_force = {}",
            [59.2, 20.0, 40.0][(i / 3) % 3]
        ));
        if i % 3 == 2 {
            a.push("simulation.lowpass_hz = 20.0".into());
        }
        out.push(params(&a));
    }
    out
}

/// The largest relative deviation of `got` from `reference` over F_m, σ, max and min (min
/// relative to max F_c) and the rail's uplift (relative to its largest magnitude), asserting equal sample counts and, when `exact_losses`, equal loss
/// counts; the number of reference instances that lose contact.
fn deviation(
    what: &str,
    got: &[RunResult],
    reference: &[RunResult],
    exact_losses: bool,
) -> (f64, usize) {
    assert_eq!(got.len(), reference.len());
    let mut worst = 0.0f64;
    let mut losing = 0;
    for (i, (g, r)) in got.iter().zip(reference).enumerate() {
        let ctx = || {
            format!(
                "{what}, instance {i}:\n  got       {:?}\n  reference {:?}",
                g.stats, r.stats
            )
        };
        assert_eq!(g.status, RunStatus::Ok, "{}", ctx());
        assert_eq!(r.status, RunStatus::Ok, "{}", ctx());
        let (g, r) = (&g.stats, &r.stats);
        assert_eq!(g.samples, r.samples, "{}", ctx());
        let rel = |a: f64, b: f64| if a == b { 0.0 } else { (a - b).abs() / b.abs() };
        // min against the force's scale, max F_c: a filtered force that overshoots below 0 has a
        // min near zero, where a relative error says nothing.
        let min = (g.min_n - r.min_n).abs() / r.max_n.abs();
        // The rail's uplift against its scale, the largest |uplift| (the minimum may sit near 0);
        // the bracket's maximum absent on both engines on the stiffness rail.
        let scale = r.rail_uplift_max_m.abs().max(r.rail_uplift_min_m.abs());
        let uplift = ((g.rail_uplift_max_m - r.rail_uplift_max_m).abs()
            + (g.rail_uplift_min_m - r.rail_uplift_min_m).abs())
            / scale;
        let support = match (g.support_uplift_max_m, r.support_uplift_max_m) {
            (None, None) => 0.0,
            (Some(g), Some(r)) => (g - r).abs() / scale,
            (g, r) => panic!("bracket uplift {g:?} against {r:?}: {}", ctx()),
        };
        let d = rel(g.mean_n, r.mean_n)
            .max(rel(g.std_n, r.std_n))
            .max(rel(g.max_n, r.max_n))
            .max(min)
            .max(uplift)
            .max(support);
        assert!(d.is_finite(), "{}", ctx());
        if exact_losses {
            assert_eq!(g.contact_loss_pct, r.contact_loss_pct, "{}", ctx());
            assert_eq!(g.contact_losses, r.contact_losses, "{}", ctx());
        }
        worst = worst.max(d);
        losing += (r.contact_loss_pct > 0.0) as usize;
    }
    eprintln!("{what}: largest relative deviation {worst:.2e}, {losing} instances lose contact");
    (worst, losing)
}

#[test]
fn every_kernel_matches_the_cpu_in_f64_and_f32_with_contact_loss() {
    let Some(gpu) = common::gpu_or_skip() else {
        return;
    };
    let ps = mixed_batch();
    let kinds: std::collections::HashSet<StepperKind> = ps.iter().map(|p| p.kind()).collect();
    assert_eq!(kinds.len(), 3, "the batch runs every kernel");
    let reference = cpu::run_linear(&ps, Precision::F64, &|_| {});
    // Instances of different run lengths (a line at different speeds) share a batch: one per
    // kernel and filter order (the 2-DOF unfiltered and filtered, …), not one per speed.
    let batches = gpu.batch_plan(&ps, Precision::F32);
    assert!(batches.len() <= 6, "{} batches: {batches:?}", batches.len());
    if gpu.supports_f64() {
        let got = gpu
            .run_linear(&ps, Precision::F64, &|_| {})
            .expect("f64 gpu run");
        let (worst, losing) = deviation("f64 GPU vs f64 CPU", &got, &reference, true);
        for kind in [
            StepperKind::TwoMass,
            StepperKind::Chain,
            StepperKind::Coupled,
        ] {
            assert!(
                (0..ps.len()).any(|i| StepperKind::of(&ps[i]) == kind
                    && reference[i].stats.contact_loss_pct > 0.0),
                "some {kind:?} instance loses contact"
            );
        }
        assert!(
            losing >= 3,
            "the batch loses contact somewhere ({losing} instances)"
        );
        assert!(worst <= 1e-10, "f64: {worst:.2e} > 1e-10");
    } else {
        common::skip_gpu_test("the f64 half: the adapter has no SHADER_F64");
    }
    // f32 keeps within 1e-3 on the dynamic rail too because both its parts step in increment
    // form (`integrate::coupled`; in the total form it was 1.1e-2 here).
    let got = gpu
        .run_linear(&ps, Precision::F32, &|_| {})
        .expect("f32 gpu run");
    let (worst, _) = deviation("f32 GPU vs f64 CPU", &got, &reference, false);
    assert!(worst <= 1e-3, "f32: {worst:.2e} > 1e-3");
}

/// The metro case of issue 27's figure, long and with many modes: 12 spans, 60 modes, Δt 5e-5 s
/// and the 20 Hz filter, the 3-mass metro collector at 110 N, 16 instances at 150–170 km/h
/// (40 600–46 100 steps), and the same without the filter. f32 on the GPU keeps within 1e-3 of the CPU's f64 (σ relative to σ,
/// max and min relative to F_m).
#[test]
fn a_long_many_mode_metro_run_keeps_f32_within_1e_3() {
    let Some(gpu) = common::gpu_or_skip() else {
        return;
    };
    let batch = |filtered: bool| -> Vec<BuiltModel> {
        (0..16)
            .map(|i| {
                let mut a = metro_rail();
                a.extend([
                    "pantograph.model = \"chain\"".to_string(),
                    "pantograph.masses = [10.31, 6.15, 15.30]".into(),
                    "pantograph.stiffnesses = [53415.8, 6754.2, 40687.0]".into(),
                    "pantograph.dampings = [29.6, 0.2, 1.14]".into(),
                    "catenary.spans = 12".into(),
                    "catenary.modes = 60".into(),
                    "simulation.dt = 5.0e-5".into(),
                    "simulation.skip_spans = 2".into(),
                    "simulation.end_skip_spans = 2".into(),
                    "pantograph.static_force = 110.0".into(),
                    format!("simulation.speed_kmh = {}", 150.0 + 20.0 * i as f64 / 15.0),
                ]);
                if filtered {
                    a.push("simulation.lowpass_hz = 20.0".into());
                }
                params(&a)
            })
            .collect()
    };
    for filtered in [false, true] {
        let ps = batch(filtered);
        let reference = cpu::run_linear(&ps, Precision::F64, &|_| {});
        assert!(reference[0].stats.samples > 20_000);
        let got = gpu
            .run_linear(&ps, Precision::F32, &|_| {})
            .expect("f32 gpu run");
        let (mut sigma, mut extremes) = (0.0f64, 0.0f64);
        for (g, r) in got.iter().zip(&reference) {
            let (g, r) = (&g.stats, &r.stats);
            sigma = sigma.max((g.std_n - r.std_n).abs() / r.std_n);
            extremes = extremes
                .max((g.max_n - r.max_n).abs() / r.mean_n)
                .max((g.min_n - r.min_n).abs() / r.mean_n);
        }
        eprintln!(
            "filtered {filtered}: f32 GPU against f64 CPU: σ {sigma:.2e} of σ, max/min {extremes:.2e} of F_m"
        );
        assert!(
            sigma <= 1e-3 && extremes <= 1e-3,
            "filtered {filtered}: σ {sigma:.2e}, extremes {extremes:.2e}"
        );
    }
}

/// `gpu` with its storage bindings forced down to `bytes` splits `ps` into more batches than
/// without, and gives the same results bit for bit.
fn check_forced_split(gpu: pantosweep::engine::gpu::GpuEngine, ps: &[BuiltModel], bytes: u64) {
    let precision = if gpu.supports_f64() {
        Precision::F64
    } else {
        Precision::F32
    };
    let whole = gpu.run_linear(ps, precision, &|_| {}).expect("gpu run");
    let unforced = gpu.batch_plan(ps, precision).len();
    let gpu = gpu.with_binding_limit(bytes);
    let plan = gpu.batch_plan(ps, precision);
    assert!(
        plan.len() > unforced,
        "the forced binding splits the batches ({unforced} unforced): {plan:?}"
    );
    let split = gpu.run_linear(ps, precision, &|_| {}).expect("gpu run");
    assert_eq!(split, whole, "{} batches vs {unforced}", plan.len());
}

#[test]
fn a_binding_forced_below_a_batch_splits_it_without_changing_a_result() {
    // Eight chains at one speed (one timing, one batch unforced); a 1 KiB binding holds one or
    // two instances' spectrum series.
    let Some(gpu) = common::gpu_or_skip() else {
        return;
    };
    let ps: Vec<BuiltModel> = (0..8)
        .map(|i| {
            let mut a = side_rail("stiffness");
            a.extend(chain_collector(1 + i % 4));
            a.push(format!("track.tolerance = {}", [0.003, 0.02][i % 2]));
            params(&a)
        })
        .collect();
    check_forced_split(gpu, &ps, 1024);
}

#[test]
fn rails_whose_tables_exceed_a_binding_go_to_separate_batches() {
    // The six metro instances ride two rails (two bracket stiffnesses); a binding that holds one
    // rail's tables (about 10 KB in f64) but not two puts them in two batches.
    let Some(gpu) = common::gpu_or_skip() else {
        return;
    };
    let ps: Vec<BuiltModel> = mixed_batch()
        .into_iter()
        .filter(|p| p.catenary.spans == Some(6))
        .collect();
    assert_eq!(ps.len(), 6);
    let bytes = if gpu.supports_f64() { 14_000 } else { 7_000 };
    check_forced_split(gpu, &ps, bytes);
}

#[test]
fn an_adapter_without_f64_refuses_f64_and_auto_falls_back() {
    // `PANTOSWEEP_GPU_NO_F64=1` makes any adapter look like one without SHADER_F64 (most
    // consumer GPUs, every Metal one): --engine gpu --precision f64 is exit 2 naming the adapter
    // and the feature; --engine auto runs the CPU engine in f64 saying why; --precision auto
    // runs f32 on the GPU.
    let Some(gpu) = common::gpu_or_skip() else {
        return;
    };
    // Name the adapter, so that `--engine auto` takes it even where it is a software one.
    let adapter = gpu.adapter_name().to_string();
    drop(gpu);
    let dir = common::scratch("no-f64");
    let sweep = dir.join("s.toml");
    std::fs::write(
        &sweep,
        "models = [\"linear\"]\n[set]\n\"simulation.duration\" = 0.5\n\"simulation.skip\" = 0.1\n\
         [[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [30.0, 40.0]\n",
    )
    .unwrap();
    let out = |name: &str| dir.join(name).display().to_string();
    let sweep = sweep.display().to_string();
    let env = [
        ("PANTOSWEEP_GPU_NO_F64", "1"),
        ("WGPU_ADAPTER_NAME", adapter.as_str()),
    ];
    let refused = common::pantosweep(
        &[
            "run",
            &sweep,
            "--engine",
            "gpu",
            "--precision",
            "f64",
            "--out",
            &out("a.parquet"),
        ],
        &env,
    );
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("SHADER_F64") && stderr.contains("adapter"),
        "{stderr}"
    );
    assert_eq!(stderr.trim().lines().count(), 1, "one line: {stderr}");
    assert!(!dir.join("a.parquet").exists());

    let auto = common::pantosweep(&["run", &sweep, "--out", &out("b.parquet")], &env);
    let stderr = String::from_utf8_lossy(&auto.stderr);
    assert!(auto.status.success(), "{stderr}");
    assert!(
        stderr.contains("engine cpu") && stderr.contains("SHADER_F64"),
        "{stderr}"
    );
    assert!(stderr.contains("precision f64"), "{stderr}");

    let lenient = common::pantosweep(
        &[
            "run",
            &sweep,
            "--engine",
            "gpu",
            "--precision",
            "auto",
            "--out",
            &out("c.parquet"),
        ],
        &env,
    );
    let stderr = String::from_utf8_lossy(&lenient.stderr);
    assert!(lenient.status.success(), "{stderr}");
    assert!(
        stderr.contains("engine gpu") && stderr.contains("precision f32"),
        "{stderr}"
    );
    // --engine auto with --precision auto: the GPU, in f32.
    let both_auto = common::pantosweep(
        &[
            "run",
            &sweep,
            "--precision",
            "auto",
            "--out",
            &out("d.parquet"),
        ],
        &env,
    );
    let stderr = String::from_utf8_lossy(&both_auto.stderr);
    assert!(both_auto.status.success(), "{stderr}");
    assert!(
        stderr.contains("engine gpu") && stderr.contains("precision f32"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn without_a_desktop_session_a_successful_run_prints_no_error_line() {
    // No XDG_RUNTIME_DIR (a server, a CI job, a fresh shell): Mesa's device-select Vulkan layer
    // would probe a Wayland display and print `error: XDG_RUNTIME_DIR is invalid …` two to four
    // times before runs that then succeed. The binary turns that layer off.
    let Some(gpu) = common::gpu_or_skip() else {
        return;
    };
    drop(gpu);
    let dir = common::scratch("no-runtime-dir");
    let sweep = dir.join("s.toml");
    std::fs::write(
        &sweep,
        "models = [\"linear\"]\n[set]\n\"simulation.duration\" = 0.5\n\"simulation.skip\" = 0.1\n\
         [[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [30.0, 40.0]\n",
    )
    .unwrap();
    let sweep = sweep.display().to_string();
    let out = |name: &str| dir.join(name).display().to_string();
    let (gpu_out, auto_out) = (out("gpu.parquet"), out("auto.parquet"));
    let commands: [&[&str]; 5] = [
        &["adapters"],
        &["run", &sweep, "--engine", "gpu", "--out", &gpu_out],
        &["run", &sweep, "--out", &auto_out],
        &[
            "simulate",
            "--set",
            "simulation.duration=0.5",
            "--set",
            "simulation.skip=0.1",
        ],
        &[
            "table",
            "--engine",
            "gpu",
            "--set",
            "simulation.duration=0.5",
            "--set",
            "simulation.skip=0.1",
        ],
    ];
    for args in commands {
        let mut c = common::command();
        c.args(args)
            .env_remove("XDG_RUNTIME_DIR")
            .env_remove("NODEVICE_SELECT");
        let run = c.output().unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(run.status.success(), "{args:?}: {stderr}");
        let noise: Vec<&str> = stderr
            .lines()
            .filter(|l| l.trim_start().to_lowercase().starts_with("error"))
            .collect();
        assert!(noise.is_empty(), "{args:?} printed {noise:?}");
    }
}
