//! The GPU engine: the linear instances of a sweep in a WGSL compute shader, one invocation per
//! instance (`shaders/linear.wgsl`, the twin of [`crate::integrate::explicit`]).
//!
//! A [`GpuEngine`] is built once (instance, adapter, device, queue, the f32 pipeline and, when
//! the adapter has `SHADER_F64`, the f64 one) and reused for every batch; its buffers are kept and
//! grown when a batch needs more. One batch is a set of instances that share a [`Timing`]; its
//! time loop runs in chunks of [`CHUNK_STEPS`] steps exactly as the CPU engine's does:
//!
//! - the state stays in a storage buffer between chunks (and in registers inside one);
//! - the track phases of each chunk are anchored on the host in f64 ([`PhaseRates::at`]) and
//!   advanced in the kernel by k · (rate per step), in the working precision, as on the CPU;
//! - each chunk's statistics sums (working precision) come back per instance and are merged in
//!   f64 with [`StatsAccumulator::merge`], and the contact force averaged over blocks of
//!   [`Timing::decimation`] steps (blocks start at `first_counted`, as on the CPU) is appended
//!   to each instance's series; the spectral peaks are [`report_peaks`] of that series.
//!
//! Several chunks ("slots") are encoded into one submission, each dispatch reading its chunk
//! from a uniform buffer at a dynamic offset, so the host waits once per round, not per chunk.
//!
//! Memory is bounded: a batch holds at most [`GpuEngine::batch_limit`] instances (the adapter's
//! `max_storage_buffer_binding_size`, `max_buffer_size`, `max_compute_workgroups_per_dimension`
//! and [`GpuEngine::with_max_batch`]), and only that batch's series are kept on the host.
//!
//! Adapter selection follows wgpu's conventions: `WGPU_BACKEND` limits the backends,
//! `WGPU_ADAPTER_NAME` picks the first adapter whose name contains it (case-insensitive),
//! `WGPU_POWER_PREF=low` prefers an integrated GPU; otherwise hardware GPUs come before
//! software ones (llvmpipe / lavapipe), native backends before GL, `SHADER_F64` before none.

mod adapter;
mod batch;
pub mod layout;

pub use adapter::{list_adapters, AdapterSummary};

use super::timing::Timing;
use super::{Precision, RunResult};
use crate::error::SimError;
use crate::params::Params;
use adapter::{choose_adapter, has_compute, new_instance};
use batch::{series_stride, Buffers};
use layout::{ChunkUniform, BLOCK_REALS, CARRY_REALS, INSTANCE_REALS};
use std::sync::{Arc, Mutex};

/// The shader source, before its precision is chosen.
pub const LINEAR_WGSL: &str = include_str!("../../../shaders/linear.wgsl");

/// Invocations per workgroup (`@workgroup_size` in `shaders/linear.wgsl`).
pub const WORKGROUP_SIZE: u32 = 64;

/// Most chunks encoded into one submission.
const MAX_SLOTS: usize = 16;

/// Bytes of chunk outputs (blocks + series) one round may read back, at most.
const ROUND_READBACK_BUDGET: u64 = 64 << 20;

/// `shaders/linear.wgsl` in `precision`: the source with `alias real = f32;` (or `f64`)
/// prepended. Any `shaders/*.wgsl` written against `real` takes its precision this way.
pub fn shader_source(source: &str, precision: Precision) -> String {
    format!("alias real = {};\n{source}", precision.name())
}

/// The GPU engine for the linear model: one device and its pipelines, reused for every batch.
pub struct GpuEngine {
    info: wgpu::AdapterInfo,
    device: wgpu::Device,
    queue: wgpu::Queue,
    limits: wgpu::Limits,
    layout: wgpu::BindGroupLayout,
    pipeline_f32: wgpu::ComputePipeline,
    pipeline_f64: Option<wgpu::ComputePipeline>,
    buffers: Mutex<Option<Buffers>>,
    /// The first uncaptured device error, reported by the next call.
    error: Arc<Mutex<Option<String>>>,
    /// Instances per batch at most (before the adapter's limits).
    max_batch: usize,
}

impl std::fmt::Debug for GpuEngine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuEngine")
            .field("adapter", &self.info.name)
            .field("backend", &self.info.backend)
            .field("shader_f64", &self.pipeline_f64.is_some())
            .field("max_batch", &self.max_batch)
            .finish()
    }
}

impl GpuEngine {
    /// The engine on the adapter wgpu's environment conventions choose (see the module doc).
    pub fn new() -> Result<Self, SimError> {
        let instance = new_instance();
        let adapter = choose_adapter(&instance)?;
        Self::from_adapter(&adapter)
    }

    /// The engine on `adapter`: requests its device (with `SHADER_F64` where offered and the
    /// adapter's own limits) and builds the pipelines.
    pub fn from_adapter(adapter: &wgpu::Adapter) -> Result<Self, SimError> {
        let info = adapter.get_info();
        if !has_compute(adapter) {
            return Err(SimError::Gpu(format!(
                "adapter {} has no compute shaders",
                info.name
            )));
        }
        let f64_offered = adapter.features().contains(wgpu::Features::SHADER_F64);
        let required_features = if f64_offered {
            wgpu::Features::SHADER_F64
        } else {
            wgpu::Features::empty()
        };
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("pantosweep"),
            required_features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| SimError::Gpu(format!("adapter {}: cannot open a device: {e}", info.name)))?;
        let error = Arc::new(Mutex::new(None::<String>));
        {
            let error = error.clone();
            device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                let mut slot = error.lock().unwrap_or_else(|p| p.into_inner());
                slot.get_or_insert_with(|| e.to_string());
            }));
        }
        {
            let error = error.clone();
            device.set_device_lost_callback(move |reason, message| {
                let mut slot = error.lock().unwrap_or_else(|p| p.into_inner());
                slot.get_or_insert_with(|| format!("device lost ({reason:?}): {message}"));
            });
        }

        let storage = |binding: u32, read_only: bool| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("linear"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: true,
                        min_binding_size: wgpu::BufferSize::new(
                            std::mem::size_of::<ChunkUniform>() as u64,
                        ),
                    },
                    count: None,
                },
                storage(1, true),
                storage(2, true),
                storage(3, false),
                storage(4, false),
                storage(5, false),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("linear"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = |precision: Precision| -> Result<wgpu::ComputePipeline, SimError> {
            let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("shaders/linear.wgsl"),
                source: wgpu::ShaderSource::Wgsl(shader_source(LINEAR_WGSL, precision).into()),
            });
            let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some("linear"),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some("main"),
                compilation_options: Default::default(),
                cache: None,
            });
            match pollster::block_on(scope.pop()) {
                None => Ok(pipeline),
                Some(e) => Err(SimError::Gpu(format!(
                    "adapter {}: shaders/linear.wgsl ({}) does not compile: {e}",
                    info.name,
                    precision.name()
                ))),
            }
        };
        let pipeline_f32 = pipeline(Precision::F32)?;
        let pipeline_f64 = if f64_offered {
            Some(pipeline(Precision::F64)?)
        } else {
            None
        };
        Ok(GpuEngine {
            info,
            device,
            queue,
            limits,
            layout,
            pipeline_f32,
            pipeline_f64,
            buffers: Mutex::new(None),
            error,
            max_batch: usize::MAX,
        })
    }

    /// The same engine with at most `n` instances per batch (n ≥ 1); the adapter's limits still
    /// apply. Results do not depend on it (`tests/gpu_parity.rs`).
    pub fn with_max_batch(mut self, n: usize) -> Self {
        self.max_batch = n.max(1);
        self
    }

    /// The adapter's name, e.g. `llvmpipe (LLVM 15.0.6, 256 bits)`.
    pub fn adapter_name(&self) -> &str {
        &self.info.name
    }

    /// The adapter's description.
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.info
    }

    /// Whether the adapter is a software rasteriser (llvmpipe / lavapipe, WARP, SwiftShader).
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// Whether `--precision f64` can run on this adapter.
    pub fn supports_f64(&self) -> bool {
        self.pipeline_f64.is_some()
    }

    /// Checks that `precision` can run here.
    pub fn check_precision(&self, precision: Precision) -> Result<(), SimError> {
        if precision == Precision::F64 && !self.supports_f64() {
            return Err(SimError::Gpu(format!(
                "adapter {} has no SHADER_F64: use --precision f32",
                self.info.name
            )));
        }
        Ok(())
    }

    /// The largest storage buffer one binding may see, bytes.
    fn binding_limit(&self) -> u64 {
        // `as u64`: the limit is u32 in some wgpu versions, u64 in others.
        #[allow(clippy::unnecessary_cast)]
        let binding = self.limits.max_storage_buffer_binding_size as u64;
        binding.min(self.limits.max_buffer_size)
    }

    /// The most instances one batch of `timing` holds in `precision`.
    pub fn batch_limit(&self, timing: Timing, precision: Precision) -> usize {
        let real = layout::real_bytes(precision);
        let binding = self.binding_limit();
        let stride = series_stride(timing.decimation) as u64;
        let per_instance = [INSTANCE_REALS, CARRY_REALS, BLOCK_REALS, 2, stride]
            .into_iter()
            .max()
            .unwrap_or(1)
            * real;
        let by_memory = (binding / per_instance).max(1);
        let by_readback = (ROUND_READBACK_BUDGET / ((BLOCK_REALS + stride) * real)).max(1);
        let by_dispatch =
            self.limits.max_compute_workgroups_per_dimension as u64 * WORKGROUP_SIZE as u64;
        [by_memory, by_readback, by_dispatch, self.max_batch as u64]
            .into_iter()
            .min()
            .unwrap_or(1)
            .min(u32::MAX as u64) as usize
    }

    /// Runs every instance of `params` with the linear model; results in the order of `params`.
    ///
    /// Instances are grouped by [`Timing`] (as on the CPU) and each group runs in batches of at
    /// most [`GpuEngine::batch_limit`]; `progress` gets the number of instances finished.
    pub fn run_linear(
        &self,
        params: &[Params],
        precision: Precision,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<RunResult>, SimError> {
        self.check_precision(precision)?;
        let mut order: Vec<usize> = (0..params.len()).collect();
        order.sort_by_key(|&i| Timing::of(&params[i]));
        let mut slots: Vec<Option<RunResult>> = vec![None; params.len()];
        let mut done = 0usize;
        let mut start = 0usize;
        while start < order.len() {
            let timing = Timing::of(&params[order[start]]);
            let mut end = start + 1;
            while end < order.len() && Timing::of(&params[order[end]]) == timing {
                end += 1;
            }
            let limit = self.batch_limit(timing, precision);
            for batch in order[start..end].chunks(limit) {
                let batch_params: Vec<&Params> = batch.iter().map(|&i| &params[i]).collect();
                let results = self.run_batch(&batch_params, timing, precision)?;
                for (&i, r) in batch.iter().zip(results) {
                    slots[i] = Some(r);
                }
                done += batch.len();
                progress(done);
            }
            start = end;
        }
        Ok(slots
            .into_iter()
            .map(|r| r.expect("every instance ran"))
            .collect())
    }

    /// Takes the first device error since the last call, if any.
    fn device_error(&self) -> Result<(), SimError> {
        let mut slot = self.error.lock().unwrap_or_else(|p| p.into_inner());
        match slot.take() {
            Some(e) => Err(SimError::Gpu(format!("adapter {}: {e}", self.info.name))),
            None => Ok(()),
        }
    }
}
