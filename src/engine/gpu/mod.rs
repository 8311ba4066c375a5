//! The GPU engine: every model of a sweep in WGSL compute shaders, one invocation per
//! instance. Each model's kernel is `shaders/common.wgsl` (the chunk loop, the statistics, the
//! low-pass: the twin of [`crate::engine::time_loop`]) followed by its own file
//! (`shaders/linear.wgsl`, `chain.wgsl`, `coupled.wgsl`: the twins of
//! [`crate::integrate::explicit`], [`crate::integrate::chain`], [`crate::integrate::coupled`]);
//! [`model`] says what each uploads.
//!
//! A [`GpuEngine`] is built once (instance, adapter, device, queue, a pipeline per model in f32
//! and, when the adapter has `SHADER_F64`, in f64) and reused for every batch; its buffers are
//! kept and grown when a batch needs more. One batch is a set of instances of one model that
//! share a [`Timing`]; its time loop runs in chunks of [`CHUNK_STEPS`](crate::engine::CHUNK_STEPS)
//! steps exactly as the CPU engine's does:
//!
//! - the state stays in a storage buffer between chunks (in registers inside one, except the
//!   dynamic rail's modal coordinates, kept as a structure of arrays across instances);
//! - the track phases of each chunk are anchored on the host in f64 ([`PhaseRates::at`](crate::engine::timing::PhaseRates::at)) and
//!   advanced in the kernel by k · (rate per step), in the working precision, as on the CPU;
//! - the contact face's irregularity h(x) is evaluated in the kernel at each step, from the
//!   chunk's wear phase and the profile and bracket tables shared in the `tables` buffer (the
//!   CPU evaluates the same h in f64 on the host: the two agree to rounding);
//! - each chunk's statistics sums (working precision) come back per instance and are merged in
//!   f64 with [`StatsAccumulator::merge`](crate::stats::StatsAccumulator::merge), and the
//!   contact force averaged over blocks of [`Timing::decimation`] steps is appended to each
//!   instance's series; the spectral peaks are those of that series, as on the CPU.
//!
//! Several chunks ("slots") are encoded into one submission, each dispatch reading its chunk
//! from a uniform buffer at a dynamic offset, so the host waits once per round, not per chunk.
//!
//! Sizing comes from the adapter: a batch holds at most [`GpuEngine::batch_limit`] instances
//! (`max_storage_buffer_binding_size`, `max_buffer_size`, `max_compute_workgroups_per_dimension`
//! and [`GpuEngine::with_max_batch`]), the workgroup is [`WORKGROUP_SIZE`] invocations or the
//! adapter's `max_compute_invocations_per_workgroup` if smaller, and only one batch's series are
//! held on the host at a time.
//!
//! Adapter selection follows wgpu's conventions: `WGPU_BACKEND` limits the backends,
//! `WGPU_ADAPTER_NAME` picks the first adapter whose name contains it (case-insensitive),
//! `WGPU_POWER_PREF=low` prefers an integrated GPU; otherwise hardware GPUs come before
//! software ones (llvmpipe / lavapipe), native backends before GL, `SHADER_F64` before none.
//! `PANTOSWEEP_GPU_NO_F64=1` makes the engine ignore the adapter's `SHADER_F64`, to try the
//! precision fallback on any machine.

mod adapter;
mod batch;
pub mod layout;
pub mod model;

pub use adapter::{list_adapters, AdapterSummary};

use super::timing::Timing;
use super::{Precision, RunResult};
use crate::error::SimError;
use crate::model::BuiltModel;
use adapter::{choose_adapter, has_compute, new_instance};
use batch::{series_stride, Buffers};
use layout::{ChunkUniform, BLOCK_REALS, CARRY_REALS, CLOCK_REALS};
pub use model::{Kernel, COMMON_WGSL};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// Invocations per workgroup asked for (`override WORKGROUP_SIZE` in `shaders/common.wgsl`);
/// the adapter's limits may lower it.
pub const WORKGROUP_SIZE: u32 = 64;

/// Storage buffers one kernel binds (`shaders/common.wgsl` and a model's bindings 6–8).
const STORAGE_BINDINGS: u32 = 8;

/// The environment variable that makes the engine ignore `SHADER_F64`.
pub const NO_F64_ENV: &str = "PANTOSWEEP_GPU_NO_F64";

/// Most chunks encoded into one submission.
const MAX_SLOTS: usize = 16;

/// Bytes of chunk outputs (blocks + series) one round may read back, at most.
const ROUND_READBACK_BUDGET: u64 = 64 << 20;

/// A model's kernel in `precision`: `alias real = f32;` (or `f64`), `shaders/common.wgsl`, then
/// the model's `source`. Every `shaders/*.wgsl` is written against `real` and takes its
/// precision this way.
pub fn shader_source(source: &str, precision: Precision) -> String {
    format!(
        "alias real = {};\n{COMMON_WGSL}\n{source}",
        precision.name()
    )
}

/// One batch of [`GpuEngine::batch_plan`]: instances (indices into the sweep) of one kernel,
/// decimation and filter order.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    pub kernel: Kernel,
    /// The shared decimation and filter order (`steps` and `first_counted` are 0 unless the
    /// instances share those too: each instance keeps its own window).
    pub timing: Timing,
    pub instances: Vec<usize>,
}

impl std::ops::Deref for Batch {
    type Target = [usize];
    fn deref(&self) -> &[usize] {
        &self.instances
    }
}

/// The GPU engine: one device and a pipeline per model and precision, reused for every batch.
pub struct GpuEngine {
    info: wgpu::AdapterInfo,
    device: wgpu::Device,
    queue: wgpu::Queue,
    limits: wgpu::Limits,
    layout: wgpu::BindGroupLayout,
    pipelines: HashMap<(Kernel, Precision), wgpu::ComputePipeline>,
    /// Whether the f64 pipelines exist (the adapter has `SHADER_F64`, not disabled).
    f64_supported: bool,
    /// Invocations per workgroup (`WORKGROUP_SIZE` within the adapter's limits).
    workgroup_size: u32,
    buffers: Mutex<Option<Buffers>>,
    /// The first uncaptured device error, reported by the next call.
    error: Arc<Mutex<Option<String>>>,
    /// Instances per batch at most (before the adapter's limits).
    max_batch: usize,
    /// The largest storage binding used, bytes, when lowered below the adapter's
    /// ([`GpuEngine::with_binding_limit`]).
    binding_cap: Option<u64>,
}

impl std::fmt::Debug for GpuEngine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuEngine")
            .field("adapter", &self.info.name)
            .field("backend", &self.info.backend)
            .field("shader_f64", &self.f64_supported)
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
        let f64_disabled = std::env::var_os(NO_F64_ENV).is_some_and(|v| v == "1");
        let f64_offered = adapter.features().contains(wgpu::Features::SHADER_F64) && !f64_disabled;
        let required_features = if f64_offered {
            wgpu::Features::SHADER_F64
        } else {
            wgpu::Features::empty()
        };
        let limits = adapter.limits();
        if limits.max_storage_buffers_per_shader_stage < STORAGE_BINDINGS {
            return Err(SimError::Gpu(format!(
                "adapter {} binds {} storage buffers per shader stage; the kernels need {}",
                info.name, limits.max_storage_buffers_per_shader_stage, STORAGE_BINDINGS
            )));
        }
        let workgroup_size = WORKGROUP_SIZE
            .min(limits.max_compute_invocations_per_workgroup)
            .min(limits.max_compute_workgroup_size_x)
            .max(1);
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
            label: Some("pantosweep"),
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
                storage(1, true),  // clocks
                storage(2, true),  // phases
                storage(3, false), // carries
                storage(4, false), // blocks
                storage(5, false), // series
                storage(6, true),  // instances
                storage(7, false), // states
                storage(8, true),  // tables
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("pantosweep"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let constants = [("WORKGROUP_SIZE", workgroup_size as f64)];
        let pipeline = |kernel: Kernel, precision: Precision| {
            let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(kernel.file()),
                source: wgpu::ShaderSource::Wgsl(shader_source(kernel.source(), precision).into()),
            });
            let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(kernel.file()),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some("main"),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &constants,
                    ..Default::default()
                },
                cache: None,
            });
            match pollster::block_on(scope.pop()) {
                None => Ok(pipeline),
                Some(e) => Err(SimError::Gpu(format!(
                    "adapter {}: {} ({}) does not compile: {e}",
                    info.name,
                    kernel.file(),
                    precision.name()
                ))),
            }
        };
        let mut pipelines = HashMap::new();
        for kernel in Kernel::ALL {
            for precision in [Precision::F32, Precision::F64] {
                if precision == Precision::F64 && !f64_offered {
                    continue;
                }
                pipelines.insert((kernel, precision), pipeline(kernel, precision)?);
            }
        }
        Ok(GpuEngine {
            info,
            device,
            queue,
            limits,
            layout,
            pipelines,
            f64_supported: f64_offered,
            workgroup_size,
            buffers: Mutex::new(None),
            error,
            max_batch: usize::MAX,
            binding_cap: None,
        })
    }

    /// The same engine with at most `n` instances per batch (n ≥ 1); the adapter's limits still
    /// apply. Results do not depend on it (`tests/it/gpu_parity.rs`).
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

    /// The same engine using storage bindings of at most `bytes` (≥ 1 KiB), as if the adapter's
    /// limit were lower: batches shrink to fit, results do not change (`tests/it/gpu_parity.rs`).
    pub fn with_binding_limit(mut self, bytes: u64) -> Self {
        self.binding_cap = Some(bytes.max(1024));
        self
    }

    /// Invocations per workgroup.
    pub fn workgroup_size(&self) -> u32 {
        self.workgroup_size
    }

    /// Whether `--precision f64` can run on this adapter.
    pub fn supports_f64(&self) -> bool {
        self.f64_supported
    }

    /// Checks that `precision` can run here: f64 without `SHADER_F64` is an error naming the
    /// adapter and the feature (exit status 2).
    pub fn check_precision(&self, precision: Precision) -> Result<(), SimError> {
        if precision == Precision::F64 && !self.supports_f64() {
            let why = if std::env::var_os(NO_F64_ENV).is_some() {
                format!(" ({NO_F64_ENV} is set)")
            } else {
                String::new()
            };
            return Err(SimError::GpuUnsupported(format!(
                "adapter {} ({:?}) lacks the SHADER_F64 feature{why}, so --precision f64 cannot \
                 run on it: use --precision f32 or auto, or --engine cpu",
                self.info.name, self.info.backend
            )));
        }
        Ok(())
    }

    /// The pipeline of `kernel` in `precision`.
    fn pipeline(
        &self,
        kernel: Kernel,
        precision: Precision,
    ) -> Result<&wgpu::ComputePipeline, SimError> {
        self.check_precision(precision)?;
        self.pipelines
            .get(&(kernel, precision))
            .ok_or_else(|| SimError::Gpu(format!("no pipeline for {}", kernel.file())))
    }

    /// The largest storage buffer one binding may see, bytes.
    fn binding_limit(&self) -> u64 {
        // `as u64`: the limit is u32 in some wgpu versions, u64 in others.
        #[allow(clippy::unnecessary_cast)]
        let binding = self.limits.max_storage_buffer_binding_size as u64;
        let adapter = binding.min(self.limits.max_buffer_size);
        self.binding_cap.map_or(adapter, |cap| cap.min(adapter))
    }

    /// The most instances one batch of `kernel` with `state_reals` reals of state per instance
    /// holds at `timing` in `precision`.
    pub fn batch_limit(
        &self,
        kernel: Kernel,
        state_reals: u64,
        timing: Timing,
        precision: Precision,
    ) -> usize {
        let real = layout::real_bytes(precision);
        let binding = self.binding_limit();
        let stride = series_stride(timing.decimation) as u64;
        let per_instance = [
            kernel.instance_reals(),
            state_reals,
            CLOCK_REALS,
            CARRY_REALS,
            BLOCK_REALS,
            2,
            stride,
        ]
        .into_iter()
        .max()
        .unwrap_or(1)
            * real;
        let by_memory = (binding / per_instance).max(1);
        let by_readback = (ROUND_READBACK_BUDGET / ((BLOCK_REALS + stride) * real)).max(1);
        let by_dispatch =
            self.limits.max_compute_workgroups_per_dimension as u64 * self.workgroup_size as u64;
        [by_memory, by_readback, by_dispatch, self.max_batch as u64]
            .into_iter()
            .min()
            .unwrap_or(1)
            .min(u32::MAX as u64) as usize
    }

    /// Runs every instance of `params` with its model ([`crate::model::StepperKind`]); results in the order
    /// of `params`.
    ///
    /// Instances are grouped by model and [`Timing`] (as on the CPU) and each group runs in
    /// batches of at most [`GpuEngine::batch_limit`]; `progress` gets the number of instances
    /// finished.
    pub fn run_linear(
        &self,
        params: &[BuiltModel],
        precision: Precision,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<RunResult>, SimError> {
        self.check_precision(precision)?;
        if params.iter().any(|p| cpu_only(p).is_some()) {
            return self.run_some_on_cpu(params, precision, progress);
        }
        let mut slots: Vec<Option<RunResult>> = vec![None; params.len()];
        let mut done = 0usize;
        for batch in self.batch_plan(params, precision) {
            let batch_params: Vec<&BuiltModel> = batch.iter().map(|&i| &params[i]).collect();
            let results = self.run_batch(batch.kernel, &batch_params, batch.timing, precision)?;
            for (&i, r) in batch.iter().zip(results) {
                slots[i] = Some(r);
            }
            done += batch.len();
            progress(done);
        }
        Ok(slots
            .into_iter()
            .map(|r| r.expect("every instance ran"))
            .collect())
    }

    /// [`GpuEngine::run_linear`] where some instances need what the kernels do not model yet
    /// ([`cpu_only`]): those run on the CPU engine (in f64 on the dynamic rail, in `precision`
    /// on the stiffness rail, as `--engine cpu` would run them), the others on the GPU. Says so
    /// once per process and reason, on stderr.
    fn run_some_on_cpu(
        &self,
        params: &[BuiltModel],
        precision: Precision,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<RunResult>, SimError> {
        static SAID_TRAIN: std::sync::Once = std::sync::Once::new();
        static SAID_SECTIONS: std::sync::Once = std::sync::Once::new();
        for (reason, said) in [
            (CpuOnly::Train, &SAID_TRAIN),
            (CpuOnly::Sections, &SAID_SECTIONS),
        ] {
            if params.iter().any(|p| cpu_only(p) == Some(reason)) {
                said.call_once(|| {
                    eprintln!(
                        "pantosweep: the GPU kernels do not model {} yet: those instances run \
                         on the CPU engine",
                        reason.what()
                    )
                });
            }
        }
        crate::engine::run_partitioned(
            params,
            progress,
            &[false, true],
            |p| cpu_only(p).is_some(),
            |on_cpu, part, progress| {
                if on_cpu {
                    Ok(crate::engine::cpu::run_linear(part, precision, progress))
                } else {
                    self.run_linear(part, precision, progress)
                }
            },
        )
    }

    /// How [`GpuEngine::run_linear`] batches `params` in `precision`: by model and [`Timing`],
    /// each group cut by [`GpuEngine::batch_limit`] and by its rails' tables.
    pub fn batch_plan(&self, params: &[BuiltModel], precision: Precision) -> Vec<Batch> {
        // Instances share a batch when they share a kernel, a decimation and a filter order;
        // their run lengths may differ (the kernel stops each at its own last step), except in
        // f32 beyond 2²⁴ steps, where step indices held as reals would round.
        let key = |p: &BuiltModel| {
            let t = Timing::of(p);
            let exact = precision == Precision::F64 || t.steps < (1 << 24);
            let window = if exact {
                (0, 0)
            } else {
                (t.steps, t.first_counted)
            };
            let shape = Timing {
                steps: window.0,
                first_counted: window.1,
                ..t
            };
            (Kernel::of(p.kind()), shape)
        };
        let keys: Vec<(Kernel, Timing)> = params.iter().map(key).collect();
        let mut order: Vec<usize> = (0..params.len()).collect();
        order.sort_by_key(|&i| keys[i]);
        let mut out = Vec::new();
        for group in order.chunk_by(|&a, &b| keys[a] == keys[b]) {
            let (kernel, timing) = keys[group[0]];
            let state_reals = kernel.state_reals(group.iter().map(|&i| &params[i]));
            let limit = self.batch_limit(kernel, state_reals, timing, precision);
            for instances in self.batches(kernel, params, group, limit, precision) {
                out.push(Batch {
                    kernel,
                    timing,
                    instances: instances.into_owned(),
                });
            }
        }
        out
    }

    /// `group` (indices into `params`, one kernel and timing) cut into batches of at most
    /// `limit` instances whose distinct shared tables (dynamic rails, height profiles, bracket
    /// tables: [`Kernel::tables_of`]) fit one storage binding (and, in f32, the 2²⁴ reals its
    /// offsets address): a sweep over many rail designs or seeds streams through as many
    /// batches as its tables need. Instances that share tables are kept together where they fit.
    fn batches<'a>(
        &self,
        kernel: Kernel,
        params: &[BuiltModel],
        group: &'a [usize],
        limit: usize,
        precision: Precision,
    ) -> Vec<std::borrow::Cow<'a, [usize]>> {
        let real = layout::real_bytes(precision);
        let mut budget = self.binding_limit() / real;
        if precision == Precision::F32 {
            budget = budget.min(model::F32_EXACT_OFFSETS as u64 - 1);
        }
        let tables: Vec<Vec<(model::TableKey, u64)>> = group
            .iter()
            .map(|&i| kernel.tables_of(&params[i]))
            .collect();
        if tables.iter().all(Vec::is_empty) {
            return group
                .chunks(limit)
                .map(std::borrow::Cow::Borrowed)
                .collect();
        }
        // Sorted by their tables, so that instances sharing them are adjacent.
        let mut order: Vec<usize> = (0..group.len()).collect();
        order.sort_by(|&a, &b| tables[a].cmp(&tables[b]).then(group[a].cmp(&group[b])));
        let mut out = Vec::new();
        let mut batch: Vec<usize> = Vec::new();
        let mut held: std::collections::HashSet<&model::TableKey> = Default::default();
        let mut reals = 0u64;
        for k in order {
            let new = |held: &std::collections::HashSet<&model::TableKey>| -> u64 {
                tables[k]
                    .iter()
                    .filter(|(key, _)| !held.contains(key))
                    .map(|&(_, size)| size)
                    .sum()
            };
            let full = batch.len() >= limit || reals + new(&held) > budget;
            if full && !batch.is_empty() {
                out.push(std::borrow::Cow::Owned(std::mem::take(&mut batch)));
                held.clear();
                reals = 0;
            }
            reals += new(&held);
            held.extend(tables[k].iter().map(|(key, _)| key));
            batch.push(group[k]);
        }
        if !batch.is_empty() {
            out.push(std::borrow::Cow::Owned(batch));
        }
        out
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

/// What an instance needs that the kernels do not model yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum CpuOnly {
    /// A train of several collectors (docs/model.md §7, a train).
    Train,
    /// A line of several sections with overlaps (docs/line-models.md §5.6).
    Sections,
}

impl CpuOnly {
    fn what(self) -> &'static str {
        match self {
            CpuOnly::Train => "several collectors (train.pantograph_offsets)",
            CpuOnly::Sections => "a line of several sections (catenary.sections)",
        }
    }
}

/// Why `p` runs on the CPU engine under the GPU engine, if it does.
fn cpu_only(p: &BuiltModel) -> Option<CpuOnly> {
    if p.train.collectors() > 1 {
        Some(CpuOnly::Train)
    } else if p.catenary.sections > 1 {
        Some(CpuOnly::Sections)
    } else {
        None
    }
}
