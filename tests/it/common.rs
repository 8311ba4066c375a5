//! Helpers shared by the integration tests (`crate::common`). Each test binary uses only some.
#![allow(dead_code)]

use pantosweep::engine::gpu::GpuEngine;
use pantosweep::model::chain::ChainSpec;
use pantosweep::model::rail_dynamic::DynamicRailSpec;

/// Whether GPU tests must run (CI sets `PANTOSWEEP_REQUIRE_GPU=1`; `.ci/run` installs lavapipe).
pub fn gpu_required() -> bool {
    std::env::var("PANTOSWEEP_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

/// Skips a GPU test: with `PANTOSWEEP_REQUIRE_GPU=1` a failure, otherwise a printed notice.
pub fn skip_gpu_test(why: &str) {
    if gpu_required() {
        panic!("PANTOSWEEP_REQUIRE_GPU=1 but {why}");
    }
    // Written to stderr directly, not with `eprintln!`, so that the test harness's output
    // capture does not hide the notice of a passing (skipped) test.
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "SKIPPED: {why}");
}

/// The GPU engine on the adapter wgpu's conventions choose (`WGPU_BACKEND`, `WGPU_ADAPTER_NAME`),
/// or `None` after printing `SKIPPED: no GPU adapter` (a panic with `PANTOSWEEP_REQUIRE_GPU=1`).
pub fn gpu_or_skip() -> Option<GpuEngine> {
    match GpuEngine::new() {
        Ok(engine) => {
            eprintln!(
                "GPU adapter: {} ({:?}, SHADER_F64: {})",
                engine.adapter_name(),
                engine.adapter_info().backend,
                engine.supports_f64()
            );
            Some(engine)
        }
        Err(e) => {
            skip_gpu_test(&format!("no GPU adapter ({e})"));
            None
        }
    }
}

/// [`gpu_or_skip`] for tests that need `SHADER_F64`.
pub fn gpu_f64_or_skip() -> Option<GpuEngine> {
    let engine = gpu_or_skip()?;
    if engine.supports_f64() {
        Some(engine)
    } else {
        skip_gpu_test(&format!(
            "adapter {} has no SHADER_F64",
            engine.adapter_name()
        ));
        None
    }
}

/// The metro line case's rail on `spans` spans (gravity on, joints every 12 m).
pub fn metro(spans: usize, elements_per_span: usize, modes: usize) -> DynamicRailSpec {
    DynamicRailSpec {
        spans,
        span: 8.0,
        ei: 2.69e5,
        mass_per_m: 7.25,
        k_support: 6e4,
        m_support: 7.0,
        c_support: 0.0,
        joint_mass: 2.84,
        joint_spacing: 12.0,
        rayleigh_alpha: 0.0125,
        rayleigh_beta: 1e-4,
        gravity: 9.81,
        elements_per_span,
        modes,
    }
}

/// The metro line case's 3-mass collector, uplift 110 N.
pub fn metro_chain() -> ChainSpec {
    ChainSpec {
        masses: vec![10.31, 6.15, 15.30],
        stiffnesses: vec![53_415.8, 6_754.2, 40_687.0],
        dampings: vec![29.6, 0.2, 1.14],
        static_force: 110.0,
    }
}

/// A fresh scratch folder for one test, `pantosweep-test-<name>-<pid>` under the system's
/// temporary folder (removed first if a killed run left it).
pub fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("pantosweep-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The `pantosweep` binary as a command, without the job-array variables a shard could read
/// from the environment (a test's shard comes from its command line only).
pub fn command() -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_pantosweep"));
    for v in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_COUNT",
        "SLURM_ARRAY_TASK_MIN",
        "SLURM_ARRAY_TASK_STEP",
        "JOB_COMPLETION_INDEX",
        "PANTOSWEEP_SHARD_COUNT",
    ] {
        c.env_remove(v);
    }
    c
}

/// Runs the `pantosweep` binary with `args` and the extra environment `env`.
pub fn pantosweep(args: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    let mut c = command();
    c.args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("the binary runs")
}

/// `pantosweep simulate ARGS --json`, which must succeed: the object it prints.
pub fn simulate_json(args: &[&str]) -> serde_json::Value {
    let out = command()
        .arg("simulate")
        .args(args)
        .arg("--json")
        .output()
        .expect("the binary runs");
    assert!(
        out.status.success(),
        "simulate {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("simulate --json prints one JSON object")
}

/// `pantosweep ARGS` (a command with `--json`), which must succeed: the JSON object it prints,
/// and its stderr.
pub fn json_of(args: &[&str]) -> (serde_json::Value, String) {
    let out = pantosweep(args, &[]);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{args:?}: {stderr}");
    let json = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{args:?} prints one JSON object: {e}"));
    (json, stderr)
}

/// `pantosweep run SWEEP --engine cpu --out OUT` with `extra` arguments.
pub fn run_sweep(
    sweep: &std::path::Path,
    out: &std::path::Path,
    extra: &[&str],
) -> std::process::Output {
    let (sweep, out) = (sweep.to_str().unwrap(), out.to_str().unwrap());
    let mut args = vec!["run", sweep, "--engine", "cpu", "--out", out];
    args.extend_from_slice(extra);
    pantosweep(&args, &[])
}

/// [`run_sweep`], which must succeed; its stderr.
pub fn run_sweep_ok(sweep: &std::path::Path, out: &std::path::Path, extra: &[&str]) -> String {
    let run = run_sweep(sweep, out, extra);
    let stderr = String::from_utf8_lossy(&run.stderr).into_owned();
    assert!(run.status.success(), "{stderr}");
    stderr
}

/// `pantosweep merge DIR --out OUT` with `extra` arguments.
pub fn merge(dir: &std::path::Path, out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "merge",
        dir.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    pantosweep(&args, &[])
}

/// |a − b| / |b|, the relative difference of `a` from the reference `b`; 0 where they are equal
/// (also 0 against 0).
pub fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / b.abs()
    }
}

/// The default collector with `section.key=VALUE` assignments applied, before the model's checks.
pub fn builder<S: AsRef<str>>(assignments: &[S]) -> pantosweep::params::ParamsBuilder {
    let mut b = pantosweep::params::ParamsBuilder::defaults();
    for a in assignments {
        let a = a.as_ref();
        b.set_assignment(a, "test")
            .unwrap_or_else(|e| panic!("{a}: {e}"));
    }
    b
}

/// [`builder`] through the model's checks ([`pantosweep::model::validated`]), which must pass.
pub fn validated<S: AsRef<str>>(assignments: &[S]) -> pantosweep::model::BuiltModel {
    let b = builder(assignments);
    let names: Vec<&str> = assignments.iter().map(AsRef::as_ref).collect();
    pantosweep::model::validated(&b).unwrap_or_else(|e| panic!("{names:?}: {e}"))
}

/// The metro rail of `sweeps/metro-rigid-ocs.toml` ([`pantosweep::params::METRO_LINE`]),
/// shortened to 10 spans, with its 3-mass collector and 20 Hz filter, at 100 km/h.
pub static METRO: std::sync::LazyLock<Vec<&'static str>> = std::sync::LazyLock::new(|| {
    let resolution = [
        "catenary.spans=10",
        "catenary.modes=60",
        "simulation.dt=2e-4",
        "simulation.lowpass_hz=20.0",
        "simulation.skip=0",
        "simulation.skip_spans=3",
        "simulation.end_skip_spans=3",
        "simulation.speed_kmh=100",
    ];
    pantosweep::params::METRO_LINE
        .iter()
        .copied()
        .chain(resolution)
        .collect()
});

/// The metro line's FE rail (the static model of `model::rail_fem`) on `spans` spans of
/// `elements_per_span` elements.
pub fn metro_fem(spans: usize, elements_per_span: usize) -> pantosweep::model::rail_fem::RailFem {
    pantosweep::model::rail_fem::RailFem::new(
        &pantosweep::model::rail_fem::RailSpec {
            ei: 2.69e5,
            mass_per_m: 7.25,
            span: 8.0,
            k_support: 6e4,
            m_support: 7.0,
        },
        &pantosweep::model::rail_fem::FemOptions {
            spans,
            elements_per_span,
            samples_per_span: 8,
        },
    )
    .unwrap()
}

/// `--set A` for each assignment A.
pub fn set_args<'a>(assignments: &[&'a str]) -> Vec<&'a str> {
    assignments.iter().flat_map(|a| ["--set", *a]).collect()
}

/// `p` built into its model ([`pantosweep::model::build`]), which must pass: for a test that
/// changes a parameter set's fields before it runs.
pub fn built(p: &pantosweep::params::Params) -> pantosweep::model::BuiltModel {
    pantosweep::model::build(p).unwrap_or_else(|e| panic!("{e}"))
}

/// Every one of `ps` built ([`built`]), through one rail bank.
pub fn all_built(ps: &[pantosweep::params::Params]) -> Vec<pantosweep::model::BuiltModel> {
    let rails = pantosweep::model::RailBank::new();
    ps.iter()
        .map(|p| pantosweep::model::build_in(p, &rails).unwrap_or_else(|e| panic!("{e}")))
        .collect()
}
