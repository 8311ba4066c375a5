//! Engines run many independent instances at once; they know nothing of pantographs beyond the
//! step functions of [`crate::integrate`].
//!
//! - [`cpu`]: instances in lockstep SIMD lanes, lane groups spread over threads with rayon;
//! - [`gpu`]: the same steps in WGSL compute shaders (`shaders/*.wgsl`).

pub mod cpu;
pub mod gpu;
pub mod time_loop;
pub mod timing;

use crate::stats::{ContactStats, Peak};
use serde::Serialize;

/// Working precision of an engine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    F32,
    F64,
}

impl Precision {
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
}

impl std::str::FromStr for Precision {
    type Err = ();
    /// `"f32"` or `"f64"` ([`Precision::name`]).
    fn from_str(s: &str) -> Result<Self, ()> {
        [Precision::F32, Precision::F64]
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or(())
    }
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    /// Finite throughout.
    Ok,
    /// The state became non-finite or left the physical range (|u| > 1 m).
    Diverged,
}

impl RunStatus {
    pub fn name(self) -> &'static str {
        match self {
            RunStatus::Ok => "ok",
            RunStatus::Diverged => "diverged",
        }
    }
}

/// What one instance's run produces.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunResult {
    pub status: RunStatus,
    pub stats: ContactStats,
    /// Strongest spectral peaks of F_c − F_m, strongest first.
    pub peaks: Vec<Peak>,
    /// The results of the collectors behind the leading one (a train, docs/model.md §7, a train), the
    /// nearest first, each with its own statistics and peaks (and none of its own behind it);
    /// empty for one collector. `status` and `stats` above are the leading collector's.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub trailing: Vec<RunResult>,
}

impl RunResult {
    /// The result of an instance whose model could not be built: diverged, with empty
    /// statistics.
    pub fn diverged_at_start(p: &crate::params::Params) -> Self {
        let one = || RunResult {
            status: RunStatus::Diverged,
            stats: crate::stats::StatsAccumulator::new(p.pantograph.static_force)
                .finish(|_| f64::NAN),
            peaks: Vec::new(),
            trailing: Vec::new(),
        };
        RunResult {
            trailing: (1..p.train.collectors()).map(|_| one()).collect(),
            ..one()
        }
    }

    /// The result of a finished window: its statistics, and the spectral peaks of its
    /// decimated series (sampled at `rate_hz`) unless the run diverged; `x_at` gives the
    /// collector's contact point at a step, m.
    pub fn from_window(
        diverged: bool,
        stats: &crate::stats::StatsAccumulator,
        series: &[f64],
        (rate_hz, x_at): (f64, impl Fn(u64) -> f64),
    ) -> Self {
        if diverged {
            RunResult {
                status: RunStatus::Diverged,
                stats: stats.finish(x_at),
                peaks: Vec::new(),
                trailing: Vec::new(),
            }
        } else {
            RunResult {
                status: RunStatus::Ok,
                stats: stats.finish(x_at),
                peaks: crate::stats::report_peaks(series, rate_hz),
                trailing: Vec::new(),
            }
        }
    }
}

pub use crate::model::StepperKind;

/// Runs `params` kind by kind ([`run_partitioned`] by [`StepperKind`]).
pub(crate) fn run_by_kind(
    params: &[crate::model::BuiltModel],
    progress: &(dyn Fn(usize) + Sync),
    run: impl Fn(StepperKind, &[crate::model::BuiltModel], &(dyn Fn(usize) + Sync)) -> Vec<RunResult>,
) -> Vec<RunResult> {
    let kinds = [
        StepperKind::TwoMass,
        StepperKind::Chain,
        StepperKind::Coupled,
    ];
    let out = run_partitioned(
        params,
        progress,
        &kinds,
        |m| m.kind(),
        |k, part, p| Ok::<_, std::convert::Infallible>(run(k, part, p)),
    );
    match out {
        Ok(r) => r,
        Err(never) => match never {},
    }
}

/// Runs `params` part by part: `run(key, part, progress)` gets the instances whose
/// `key(instance)` is `key`, for each of `keys` in turn (in input order; every instance's key
/// must be one of `keys`), with a progress callback that counts on from the parts before;
/// results in the order of `params`. A batch of one key is passed through without copying.
pub(crate) fn run_partitioned<K: Copy + PartialEq, E>(
    params: &[crate::model::BuiltModel],
    progress: &(dyn Fn(usize) + Sync),
    keys: &[K],
    key: impl Fn(&crate::model::BuiltModel) -> K,
    mut run: impl FnMut(
        K,
        &[crate::model::BuiltModel],
        &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<RunResult>, E>,
) -> Result<Vec<RunResult>, E> {
    let of: Vec<K> = params.iter().map(key).collect();
    if let Some(&first) = of.first() {
        if of.iter().all(|k| *k == first) {
            return run(first, params, progress);
        }
    }
    let mut slots: Vec<Option<RunResult>> = vec![None; params.len()];
    let mut done = 0;
    for &k in keys {
        let index: Vec<usize> = (0..params.len()).filter(|&i| of[i] == k).collect();
        if index.is_empty() {
            continue;
        }
        let part: Vec<crate::model::BuiltModel> =
            index.iter().map(|&i| params[i].clone()).collect();
        let out = run(k, &part, &|n| progress(done + n))?;
        done += index.len();
        for (i, r) in index.into_iter().zip(out) {
            slots[i] = Some(r);
        }
    }
    Ok(slots
        .into_iter()
        .map(|r| r.expect("every instance's key is one of the keys"))
        .collect())
}

/// Steps between host-side merges: statistics blocks, f32 phase re-anchoring, GPU dispatches.
pub const CHUNK_STEPS: u32 = 2048;

/// Which engine runs the linear instances (`--engine`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum EngineChoice {
    /// A GPU adapter when one exists, otherwise the CPU engine (saying so).
    Auto,
    /// A GPU adapter, or an error.
    Gpu,
    /// The CPU engine.
    Cpu,
}

impl EngineChoice {
    pub fn name(self) -> &'static str {
        match self {
            EngineChoice::Auto => "auto",
            EngineChoice::Gpu => "gpu",
            EngineChoice::Cpu => "cpu",
        }
    }
}

impl std::str::FromStr for EngineChoice {
    type Err = ();
    /// `"auto"`, `"gpu"` or `"cpu"` ([`EngineChoice::name`]).
    fn from_str(s: &str) -> Result<Self, ()> {
        [EngineChoice::Auto, EngineChoice::Gpu, EngineChoice::Cpu]
            .into_iter()
            .find(|e| e.name() == s)
            .ok_or(())
    }
}

/// The engine chosen (CPU or GPU adapter) for the linear model's instances (the two-mass or chain
/// collector, on either rail), built once and reused for every batch; the nonlinear frame runs on
/// the CPU engine ([`cpu::run_nonlinear`]).
pub enum Engine {
    Cpu,
    Gpu(Box<gpu::GpuEngine>),
}

impl Engine {
    /// Builds the engine `choice` asks for.
    ///
    /// - `Cpu`: the CPU engine.
    /// - `Gpu`: the GPU engine on the adapter wgpu's conventions choose (`WGPU_BACKEND`,
    ///   `WGPU_ADAPTER_NAME`; see [`gpu`]), software adapters (llvmpipe) included, or an error
    ///   when there is none: never a silent fallback.
    /// - `Auto`: a hardware GPU adapter when there is one (or the adapter `WGPU_ADAPTER_NAME`
    ///   names, even a software one), otherwise the CPU engine. A software rasteriser alone is
    ///   not taken: the SIMD CPU engine is faster than it on the same cores. It prints one line
    ///   to stderr saying which engine it uses and why.
    pub fn select(choice: EngineChoice) -> Result<Self, crate::error::SimError> {
        Self::select_for(choice, None)
    }

    /// [`Engine::select`] for runs in `precision`: with `Some(F64)`, `Auto` also falls
    /// back to the CPU when the adapter has no `SHADER_F64`, and `Gpu` errors.
    pub fn select_for(
        choice: EngineChoice,
        precision: Option<Precision>,
    ) -> Result<Self, crate::error::SimError> {
        match choice {
            EngineChoice::Cpu => Ok(Engine::Cpu),
            EngineChoice::Gpu => {
                let engine = gpu::GpuEngine::new()?;
                if let Some(p) = precision {
                    engine.check_precision(p)?;
                }
                Ok(Engine::Gpu(Box::new(engine)))
            }
            EngineChoice::Auto => {
                let fallback = |why: String| {
                    eprintln!("pantosweep: engine cpu ({why})");
                    Ok(Engine::Cpu)
                };
                let engine = match gpu::GpuEngine::new() {
                    Ok(e) => e,
                    Err(e) => return fallback(e.to_string()),
                };
                let named = std::env::var_os("WGPU_ADAPTER_NAME").is_some();
                if engine.is_software() && !named {
                    return fallback(format!(
                        "only the software adapter {} was found; --engine gpu uses it",
                        engine.adapter_name()
                    ));
                }
                if let Some(p) = precision {
                    if let Err(e) = engine.check_precision(p) {
                        return fallback(e.to_string());
                    }
                }
                eprintln!(
                    "pantosweep: engine gpu (adapter {}, {:?})",
                    engine.adapter_name(),
                    engine.adapter_info().backend
                );
                Ok(Engine::Gpu(Box::new(engine)))
            }
        }
    }

    /// `cpu` or `gpu`.
    pub fn name(&self) -> &'static str {
        match self {
            Engine::Cpu => "cpu",
            Engine::Gpu(_) => "gpu",
        }
    }

    /// The adapter's name, for the GPU engine.
    pub fn adapter(&self) -> Option<String> {
        match self {
            Engine::Cpu => None,
            Engine::Gpu(g) => Some(g.adapter_name().to_string()),
        }
    }

    /// Runs `params` with the linear model; results in the order of `params`.
    pub fn run_linear(
        &self,
        params: &[crate::model::BuiltModel],
        precision: Precision,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<RunResult>, crate::error::SimError> {
        match self {
            Engine::Cpu => Ok(cpu::run_linear(params, precision, progress)),
            Engine::Gpu(g) => g.run_linear(params, precision, progress),
        }
    }
}
