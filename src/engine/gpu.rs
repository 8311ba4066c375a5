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

use super::cpu::{PhaseRates, Timing};
use super::{Precision, RunResult, CHUNK_STEPS};
use crate::error::SimError;
use crate::integrate::explicit::LinearCoefficients;
use crate::params::Params;
use crate::stats::{BlockSums, StatsAccumulator};
use std::sync::{mpsc, Arc, Mutex};

/// The shader source, before its precision is chosen.
pub const LINEAR_WGSL: &str = include_str!("../../shaders/linear.wgsl");

/// Invocations per workgroup (`@workgroup_size` in `shaders/linear.wgsl`).
pub const WORKGROUP_SIZE: u32 = 64;

/// The fields of the shader's `Coefficients` struct, in order: [`LinearCoefficients`] field for
/// field, then the engine's per-instance chunk constants. `tests/shaders.rs` checks this list
/// against the shader.
pub const COEFFICIENT_FIELDS: [&str; 38] = [
    "dt",
    "m_head",
    "k_head",
    "c_head",
    "m_frame",
    "k_frame",
    "c_frame",
    "friction",
    "inv_friction_velocity",
    "static_force",
    "k0",
    "lambda",
    "z_head_static",
    "chi",
    "a_frame",
    "a_coupling",
    "a_head",
    "a_friction",
    "speed",
    "beam_length",
    "inv_plate_length",
    "half_tolerance",
    "bogie_k_over_m",
    "bogie_c_over_m",
    "bogie_feedback",
    "bogie_inv_a",
    "profile_terms",
    "profile_0",
    "profile_1",
    "profile_2",
    "profile_3",
    "profile_4",
    "profile_5",
    "profile_6",
    "profile_7",
    "d_span",
    "d_beam",
    "inv_decimation",
];

/// The fields of the shader's `State` struct, in order.
pub const STATE_FIELDS: [&str; 11] = [
    "u_head",
    "v_head",
    "a_head",
    "u_frame",
    "v_frame",
    "a_frame",
    "y_bogie",
    "v_bogie",
    "a_bogie",
    "prev_contact",
    "decimated_sum",
];

/// The fields of the shader's `Block` struct (one chunk's sums of one instance), in order.
pub const BLOCK_FIELDS: [&str; 8] = [
    "sum_dev",
    "sum_dev2",
    "max_n",
    "min_n",
    "loss_samples",
    "loss_events",
    "abs_u_head",
    "abs_u_frame",
];

/// Reals per `TrackPhase` (span_cycles, beam_cycles).
const PHASE_REALS: usize = 2;

/// Most chunks encoded into one submission.
const MAX_SLOTS: usize = 16;

/// Bytes of chunk outputs (blocks + series) one round may read back, at most.
const ROUND_READBACK_BUDGET: u64 = 64 << 20;

/// The shader's `Chunk` uniform (8 × u32).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct ChunkUniform {
    first_step: u32,
    steps: u32,
    first_counted: u32,
    decimation: u32,
    decimated_count: u32,
    slot: u32,
    instances: u32,
    series_stride: u32,
}

/// `shaders/linear.wgsl` in `precision`: the source with `alias real = f32;` (or `f64`)
/// prepended. Any `shaders/*.wgsl` written against `real` takes its precision this way.
pub fn shader_source(source: &str, precision: Precision) -> String {
    format!("alias real = {};\n{source}", precision.name())
}

/// What `pantosweep adapters` shows of one adapter.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AdapterSummary {
    pub name: String,
    /// `Vulkan`, `Metal`, `Dx12`, `Gl`.
    pub backend: String,
    /// `DiscreteGpu`, `IntegratedGpu`, `VirtualGpu`, `Cpu` (a software rasteriser), `Other`.
    pub device_type: String,
    /// The driver and its version, where the backend reports them.
    pub driver: String,
    /// Whether the adapter offers `SHADER_F64` (`--precision f64` on the GPU).
    pub shader_f64: bool,
    /// Whether it runs compute shaders at all.
    pub compute: bool,
}

impl AdapterSummary {
    fn of(adapter: &wgpu::Adapter) -> Self {
        let info = adapter.get_info();
        let driver = [info.driver.as_str(), info.driver_info.as_str()]
            .iter()
            .filter(|s| !s.is_empty())
            .cloned()
            .collect::<Vec<_>>()
            .join(" ");
        AdapterSummary {
            name: info.name.clone(),
            backend: format!("{:?}", info.backend),
            device_type: format!("{:?}", info.device_type),
            driver,
            shader_f64: adapter.features().contains(wgpu::Features::SHADER_F64),
            compute: has_compute(adapter),
        }
    }
}

fn has_compute(adapter: &wgpu::Adapter) -> bool {
    adapter
        .get_downlevel_capabilities()
        .flags
        .contains(wgpu::DownlevelFlags::COMPUTE_SHADERS)
}

/// A wgpu instance with its options from the environment (`WGPU_BACKEND`, …).
fn new_instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

/// Every adapter wgpu finds (within `WGPU_BACKEND`), in its enumeration order.
pub fn list_adapters() -> Vec<AdapterSummary> {
    let instance = new_instance();
    pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()))
        .iter()
        .map(AdapterSummary::of)
        .collect()
}

/// The adapter the engine uses, by wgpu's environment conventions (see the module doc).
fn choose_adapter(instance: &wgpu::Instance) -> Result<wgpu::Adapter, SimError> {
    let adapters: Vec<wgpu::Adapter> =
        pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
    if adapters.is_empty() {
        let backends = std::env::var("WGPU_BACKEND")
            .map(|b| format!(" (WGPU_BACKEND={b})"))
            .unwrap_or_default();
        return Err(SimError::Gpu(format!("no GPU adapter found{backends}")));
    }
    let names = || {
        adapters
            .iter()
            .map(|a| {
                let i = a.get_info();
                format!("{} ({:?})", i.name, i.backend)
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    if let Ok(wanted) = std::env::var("WGPU_ADAPTER_NAME") {
        let needle = wanted.to_lowercase();
        let found = adapters
            .iter()
            .find(|a| a.get_info().name.to_lowercase().contains(&needle) && has_compute(a));
        return match found {
            Some(a) => Ok(a.clone()),
            None => Err(SimError::Gpu(format!(
                "WGPU_ADAPTER_NAME={wanted} matches no adapter with compute shaders; found: {}",
                names()
            ))),
        };
    }
    let low_power = wgpu::PowerPreference::from_env() == Some(wgpu::PowerPreference::LowPower);
    let rank = |a: &wgpu::Adapter| {
        let info = a.get_info();
        let kind = match info.device_type {
            wgpu::DeviceType::DiscreteGpu => {
                if low_power {
                    1
                } else {
                    0
                }
            }
            wgpu::DeviceType::IntegratedGpu => {
                if low_power {
                    0
                } else {
                    1
                }
            }
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Other => 3,
            wgpu::DeviceType::Cpu => 4,
        };
        let backend = if info.backend == wgpu::Backend::Gl {
            1
        } else {
            0
        };
        let f64_missing = !a.features().contains(wgpu::Features::SHADER_F64) as u8;
        (kind, backend, f64_missing)
    };
    adapters
        .iter()
        .filter(|a| has_compute(a))
        .min_by_key(|a| rank(a))
        .cloned()
        .ok_or_else(|| {
            SimError::Gpu(format!(
                "no GPU adapter with compute shaders found; found: {}",
                names()
            ))
        })
}

/// Buffers sized for the largest batch so far, with their bind group.
struct Buffers {
    coefficients: wgpu::Buffer,
    phases: wgpu::Buffer,
    states: wgpu::Buffer,
    blocks: wgpu::Buffer,
    series: wgpu::Buffer,
    chunks: wgpu::Buffer,
    readback: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    size: BufferSizes,
}

/// Byte sizes of the engine's buffers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct BufferSizes {
    coefficients: u64,
    phases: u64,
    states: u64,
    blocks: u64,
    series: u64,
    chunks: u64,
    readback: u64,
}

impl BufferSizes {
    fn covers(&self, need: &BufferSizes) -> bool {
        self.coefficients >= need.coefficients
            && self.phases >= need.phases
            && self.states >= need.states
            && self.blocks >= need.blocks
            && self.series >= need.series
            && self.chunks >= need.chunks
            && self.readback >= need.readback
    }
    fn max(&self, o: &BufferSizes) -> BufferSizes {
        BufferSizes {
            coefficients: self.coefficients.max(o.coefficients),
            phases: self.phases.max(o.phases),
            states: self.states.max(o.states),
            blocks: self.blocks.max(o.blocks),
            series: self.series.max(o.series),
            chunks: self.chunks.max(o.chunks),
            readback: self.readback.max(o.readback),
        }
    }
}

/// How one batch of a timing group is laid out on the device.
#[derive(Debug, Clone, Copy)]
struct BatchPlan {
    /// Bytes per real.
    real: u64,
    /// Instances in the batch.
    instances: usize,
    /// Spectrum samples reserved per instance per chunk.
    series_stride: usize,
    /// Chunks encoded per submission.
    slots: usize,
}

impl BatchPlan {
    fn sizes(&self, chunk_align: u64) -> BufferSizes {
        let (n, r, s) = (
            self.instances as u64,
            self.slots as u64,
            self.series_stride as u64,
        );
        let blocks = r * n * BLOCK_FIELDS.len() as u64 * self.real;
        let series = r * n * s * self.real;
        BufferSizes {
            coefficients: n * COEFFICIENT_FIELDS.len() as u64 * self.real,
            phases: r * n * PHASE_REALS as u64 * self.real,
            states: n * STATE_FIELDS.len() as u64 * self.real,
            blocks,
            series,
            chunks: r * chunk_align,
            readback: blocks + series,
        }
    }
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
        let real = real_bytes(precision);
        let binding = self.binding_limit();
        let stride = series_stride(timing.decimation) as u64;
        let per_instance = [
            COEFFICIENT_FIELDS.len() as u64,
            STATE_FIELDS.len() as u64,
            BLOCK_FIELDS.len() as u64,
            PHASE_REALS as u64,
            stride,
        ]
        .into_iter()
        .max()
        .unwrap_or(1)
            * real;
        let by_memory = (binding / per_instance).max(1);
        let by_readback =
            (ROUND_READBACK_BUDGET / ((BLOCK_FIELDS.len() as u64 + stride) * real)).max(1);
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

    /// The buffers, grown to `need` where they are smaller.
    fn ensure_buffers<'a>(&self, guard: &'a mut Option<Buffers>, need: BufferSizes) -> &'a Buffers {
        let grow = match guard {
            Some(b) => !b.size.covers(&need),
            None => true,
        };
        if grow {
            let size = match guard {
                Some(b) => b.size.max(&need),
                None => need,
            };
            *guard = Some(self.create_buffers(size));
        }
        guard.as_ref().expect("buffers exist")
    }

    fn create_buffers(&self, size: BufferSizes) -> Buffers {
        let buffer = |label: &str, bytes: u64, usage: wgpu::BufferUsages| {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.max(16).next_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT),
                usage,
                mapped_at_creation: false,
            })
        };
        use wgpu::BufferUsages as U;
        let coefficients = buffer("coefficients", size.coefficients, U::STORAGE | U::COPY_DST);
        let phases = buffer("phases", size.phases, U::STORAGE | U::COPY_DST);
        let states = buffer("states", size.states, U::STORAGE | U::COPY_DST);
        let blocks = buffer("blocks", size.blocks, U::STORAGE | U::COPY_SRC);
        let series = buffer("series", size.series, U::STORAGE | U::COPY_SRC);
        let chunks = buffer("chunks", size.chunks, U::UNIFORM | U::COPY_DST);
        let readback = buffer("readback", size.readback, U::MAP_READ | U::COPY_DST);
        fn whole(binding: u32, b: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
            wgpu::BindGroupEntry {
                binding,
                resource: b.as_entire_binding(),
            }
        }
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("linear"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: &chunks,
                        offset: 0,
                        size: wgpu::BufferSize::new(std::mem::size_of::<ChunkUniform>() as u64),
                    }),
                },
                whole(1, &coefficients),
                whole(2, &phases),
                whole(3, &states),
                whole(4, &blocks),
                whole(5, &series),
            ],
        });
        Buffers {
            coefficients,
            phases,
            states,
            blocks,
            series,
            chunks,
            readback,
            bind_group,
            size,
        }
    }

    /// Runs one batch of instances that share `timing`, all chunks, and finishes their results.
    fn run_batch(
        &self,
        params: &[&Params],
        timing: Timing,
        precision: Precision,
    ) -> Result<Vec<RunResult>, SimError> {
        let n = params.len();
        let real = real_bytes(precision);
        let stride = series_stride(timing.decimation);
        let chunk_count = timing.steps / CHUNK_STEPS as u64 + 1;
        let per_slot = n as u64 * (BLOCK_FIELDS.len() + stride) as u64 * real;
        let binding = self.binding_limit();
        let slots = (ROUND_READBACK_BUDGET.min(binding) / per_slot.max(1))
            .clamp(1, MAX_SLOTS as u64)
            .min(chunk_count) as usize;
        let plan = BatchPlan {
            real,
            instances: n,
            series_stride: stride,
            slots,
        };
        let chunk_align = (self.limits.min_uniform_buffer_offset_alignment as u64)
            .max(std::mem::size_of::<ChunkUniform>() as u64);
        let sizes = plan.sizes(chunk_align);

        let parts: Vec<LinearCoefficients<f64>> =
            params.iter().map(|p| LinearCoefficients::new(p)).collect();
        let rates: Vec<PhaseRates> = params.iter().map(|p| PhaseRates::of(p)).collect();
        let inv_decimation = 1.0 / timing.decimation as f64;
        let mut coefficient_reals = Vec::with_capacity(n * COEFFICIENT_FIELDS.len());
        for (c, r) in parts.iter().zip(&rates) {
            coefficient_reals.extend_from_slice(&coefficient_values(c, r, inv_decimation));
        }

        let mut guard = self.buffers.lock().unwrap_or_else(|p| p.into_inner());
        let buffers = self.ensure_buffers(&mut guard, sizes);
        let pipeline = match precision {
            Precision::F32 => &self.pipeline_f32,
            Precision::F64 => self
                .pipeline_f64
                .as_ref()
                .expect("checked by check_precision"),
        };
        self.queue.write_buffer(
            &buffers.coefficients,
            0,
            &to_bytes(&coefficient_reals, precision),
        );
        self.queue
            .write_buffer(&buffers.states, 0, &vec![0u8; sizes.states as usize]);

        let mut acc: Vec<StatsAccumulator> = parts
            .iter()
            .map(|c| StatsAccumulator::new(c.static_force))
            .collect();
        let counted = timing.steps + 1 - timing.first_counted.min(timing.steps + 1);
        let mut series: Vec<Vec<f64>> = (0..n)
            .map(|_| Vec::with_capacity((counted / timing.decimation as u64) as usize + 1))
            .collect();
        let mut diverged = vec![false; n];
        let mut decimated_count = 0u32;
        let workgroups = (n as u32).div_ceil(WORKGROUP_SIZE);

        let mut chunk_start = 0u64;
        while chunk_start <= timing.steps {
            // One round: up to `slots` chunks in one submission.
            let mut round: Vec<(ChunkUniform, u64)> = Vec::with_capacity(slots); // (uniform, samples)
            let mut phase_reals = Vec::with_capacity(slots * n * PHASE_REALS);
            let mut chunk_bytes = vec![0u8; (slots as u64 * chunk_align) as usize];
            while round.len() < slots && chunk_start <= timing.steps {
                let chunk_end = (chunk_start + CHUNK_STEPS as u64 - 1).min(timing.steps);
                let samples = if chunk_end >= timing.first_counted {
                    chunk_end + 1 - chunk_start.max(timing.first_counted)
                } else {
                    0
                };
                let uniform = ChunkUniform {
                    first_step: chunk_start as u32,
                    steps: (chunk_end - chunk_start + 1) as u32,
                    first_counted: timing.first_counted.min(u32::MAX as u64) as u32,
                    decimation: timing.decimation,
                    decimated_count,
                    slot: round.len() as u32,
                    instances: n as u32,
                    series_stride: stride as u32,
                };
                let at = round.len() * chunk_align as usize;
                chunk_bytes[at..at + std::mem::size_of::<ChunkUniform>()]
                    .copy_from_slice(bytemuck::bytes_of(&uniform));
                for r in &rates {
                    let (span, beam) = r.at(chunk_start);
                    phase_reals.push(span);
                    phase_reals.push(beam);
                }
                decimated_count =
                    ((decimated_count as u64 + samples) % timing.decimation as u64) as u32;
                round.push((uniform, samples));
                chunk_start = chunk_end + 1;
            }
            self.queue.write_buffer(&buffers.chunks, 0, &chunk_bytes);
            self.queue
                .write_buffer(&buffers.phases, 0, &to_bytes(&phase_reals, precision));

            let mut encoder = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("linear"),
                });
            {
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("linear chunks"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(pipeline);
                for slot in 0..round.len() {
                    pass.set_bind_group(
                        0,
                        &buffers.bind_group,
                        &[(slot as u64 * chunk_align) as u32],
                    );
                    pass.dispatch_workgroups(workgroups, 1, 1);
                }
            }
            let used = round.len() as u64;
            let block_bytes = used * n as u64 * BLOCK_FIELDS.len() as u64 * real;
            let series_bytes = used * n as u64 * stride as u64 * real;
            encoder.copy_buffer_to_buffer(&buffers.blocks, 0, &buffers.readback, 0, block_bytes);
            encoder.copy_buffer_to_buffer(
                &buffers.series,
                0,
                &buffers.readback,
                block_bytes,
                series_bytes,
            );
            self.queue.submit(Some(encoder.finish()));

            let slice = buffers.readback.slice(0..block_bytes + series_bytes);
            let (tx, rx) = mpsc::channel();
            slice.map_async(wgpu::MapMode::Read, move |r| {
                let _ = tx.send(r);
            });
            self.device
                .poll(wgpu::PollType::wait_indefinitely())
                .map_err(|e| SimError::Gpu(format!("adapter {}: {e}", self.info.name)))?;
            self.device_error()?;
            rx.recv()
                .map_err(|_| SimError::Gpu("readback was never mapped".into()))?
                .map_err(|e| SimError::Gpu(format!("adapter {}: readback: {e}", self.info.name)))?;
            {
                let view = slice.get_mapped_range().map_err(|e| {
                    SimError::Gpu(format!("adapter {}: readback: {e:?}", self.info.name))
                })?;
                let values = from_bytes(&view, precision);
                let (block_values, series_values) = values.split_at((block_bytes / real) as usize);
                for (slot, (uniform, samples)) in round.iter().enumerate() {
                    let emitted =
                        (uniform.decimated_count as u64 + samples) / timing.decimation as u64;
                    for i in 0..n {
                        let b = &block_values[(slot * n + i) * BLOCK_FIELDS.len()..]
                            [..BLOCK_FIELDS.len()];
                        acc[i].merge(&BlockSums {
                            samples: *samples,
                            sum_dev: b[0],
                            sum_dev2: b[1],
                            max_n: b[2],
                            min_n: b[3],
                            loss_samples: b[4].round() as u64,
                            loss_events: b[5].round() as u64,
                        });
                        // cpu.rs: finite sums and |u| ≤ 1 m at the chunk's end.
                        let u = b[6].abs().max(b[7].abs());
                        if !(b[0].is_finite() && b[1].is_finite() && u <= 1.0) {
                            diverged[i] = true;
                        }
                        let s = &series_values[(slot * n + i) * stride..][..emitted as usize];
                        series[i].extend_from_slice(s);
                    }
                }
            }
            buffers.readback.unmap();
        }

        Ok((0..n)
            .map(|i| {
                let rate = 1.0 / (timing.decimation as f64 * parts[i].dt);
                RunResult::from_window(diverged[i], &acc[i], &series[i], rate)
            })
            .collect())
    }
}

/// Bytes per real in `precision`.
fn real_bytes(precision: Precision) -> u64 {
    match precision {
        Precision::F32 => 4,
        Precision::F64 => 8,
    }
}

/// Spectrum samples a chunk can complete: at most ⌊(decimation − 1 + CHUNK_STEPS) / decimation⌋.
fn series_stride(decimation: u32) -> usize {
    let d = decimation.max(1) as usize;
    (CHUNK_STEPS as usize).div_ceil(d)
}

/// The shader's `Coefficients` of one instance, in [`COEFFICIENT_FIELDS`] order, in f64.
pub fn coefficient_values(
    c: &LinearCoefficients<f64>,
    rates: &PhaseRates,
    inv_decimation: f64,
) -> [f64; 38] {
    [
        c.dt,
        c.m_head,
        c.k_head,
        c.c_head,
        c.m_frame,
        c.k_frame,
        c.c_frame,
        c.friction,
        c.inv_friction_velocity,
        c.static_force,
        c.k0,
        c.lambda,
        c.z_head_static,
        c.chi,
        c.a_frame,
        c.a_coupling,
        c.a_head,
        c.a_friction,
        c.speed,
        c.plates.beam_length,
        c.plates.inv_plate_length,
        c.plates.half_tolerance,
        c.bogie_k_over_m,
        c.bogie_c_over_m,
        c.bogie_feedback,
        c.bogie_inv_a,
        c.profile_terms as f64,
        c.profile[0],
        c.profile[1],
        c.profile[2],
        c.profile[3],
        c.profile[4],
        c.profile[5],
        c.profile[6],
        c.profile[7],
        rates.span,
        rates.beam,
        inv_decimation,
    ]
}

/// f64 values rounded to `precision` (as `Real::of` does) and laid out as the shader's reals.
fn to_bytes(values: &[f64], precision: Precision) -> Vec<u8> {
    match precision {
        Precision::F64 => bytemuck::cast_slice(values).to_vec(),
        Precision::F32 => {
            let v: Vec<f32> = values.iter().map(|&x| x as f32).collect();
            bytemuck::cast_slice(&v).to_vec()
        }
    }
}

/// The shader's reals back in f64.
fn from_bytes(bytes: &[u8], precision: Precision) -> Vec<f64> {
    match precision {
        Precision::F64 => bytes
            .chunks_exact(8)
            .map(|b| f64::from_ne_bytes(b.try_into().expect("8 bytes")))
            .collect(),
        Precision::F32 => bytes
            .chunks_exact(4)
            .map(|b| f32::from_ne_bytes(b.try_into().expect("4 bytes")) as f64)
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coefficient_values_follow_the_field_list() {
        let p = Params::default();
        let c = LinearCoefficients::new(&p);
        let r = PhaseRates::of(&p);
        let v = coefficient_values(&c, &r, 0.05);
        let at = |name: &str| v[COEFFICIENT_FIELDS.iter().position(|f| *f == name).unwrap()];
        assert_eq!(at("dt"), c.dt);
        assert_eq!(at("static_force"), c.static_force);
        assert_eq!(at("half_tolerance"), c.plates.half_tolerance);
        assert_eq!(at("bogie_inv_a"), c.bogie_inv_a);
        assert_eq!(at("d_beam"), r.beam);
        assert_eq!(at("inv_decimation"), 0.05);
    }

    #[test]
    fn series_stride_holds_a_chunk_of_blocks() {
        for d in [1u32, 2, 3, 7, 20, 2048, 5000] {
            let stride = series_stride(d);
            // The most a chunk can complete starts from d − 1 counted steps.
            assert!(
                stride as u64 >= (d as u64 - 1 + CHUNK_STEPS as u64) / d as u64,
                "d = {d}"
            );
        }
    }
}
