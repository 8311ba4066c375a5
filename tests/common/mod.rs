//! Helpers shared by the integration tests (`mod common;`). Each test binary uses only some.
#![allow(dead_code)]

use pantosweep::engine::gpu::GpuEngine;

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
