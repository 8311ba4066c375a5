//! Engines run many independent instances at once; they know nothing of pantographs beyond the
//! step functions of [`crate::integrate`].
//!
//! - [`cpu`]: instances in lockstep SIMD lanes, lane groups spread over threads with rayon;
//! - [`gpu`]: the same step in WGSL compute shaders (`shaders/linear.wgsl`).

pub mod cpu;

use crate::stats::{ContactStats, Peak};
use serde::Serialize;

/// Working precision of an engine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, clap::ValueEnum)]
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

/// The engine chosen for the linear model, built once and reused for every batch.
pub enum LinearEngine {
    Cpu,
}

impl LinearEngine {
    /// Builds the engine `choice` asks for.
    pub fn select(choice: EngineChoice) -> Result<Self, crate::error::SimError> {
        match choice {
            EngineChoice::Cpu | EngineChoice::Auto => Ok(LinearEngine::Cpu),
            EngineChoice::Gpu => Err(crate::error::SimError::Gpu(
                "--engine gpu: this build has no GPU engine".into(),
            )),
        }
    }

    /// `cpu` or `gpu`.
    pub fn name(&self) -> &'static str {
        match self {
            LinearEngine::Cpu => "cpu",
        }
    }

    /// The adapter's name, for the GPU engine.
    pub fn adapter(&self) -> Option<String> {
        match self {
            LinearEngine::Cpu => None,
        }
    }

    /// Runs `params` with the linear model; results in the order of `params`.
    pub fn run_linear(
        &self,
        params: &[crate::params::Params],
        precision: Precision,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<RunResult>, crate::error::SimError> {
        match self {
            LinearEngine::Cpu => Ok(cpu::run_linear(params, precision, progress)),
        }
    }
}
