//! One batch on the device: buffers sized for it, its chunks encoded in rounds of slots, the
//! blocks and series read back and merged in f64 as the CPU's time loop merges them. The same
//! for every model: only the `instances`, `states` and `tables` buffers' contents differ
//! ([`ModelData`]).

use super::layout::{
    self, buffer_bytes, real_bytes, Carry, ChunkUniform, Clock, BLOCK_REALS, CARRY_REALS,
    CLOCK_REALS,
};
use super::model::{Kernel, ModelData};
use super::{GpuEngine, MAX_SLOTS, ROUND_READBACK_BUDGET};
use crate::engine::timing::{LaneClock, PhaseRates, Timing};
use crate::engine::{Precision, RunResult, CHUNK_STEPS};
use crate::error::SimError;
use crate::model::BuiltModel;
use crate::stats::StatsAccumulator;
use std::sync::mpsc;

/// Reals per chunk anchor (`shaders/common.wgsl` `Anchor`: span, beam and wear cycles).
const PHASE_REALS: u64 = 3;

/// Buffers sized for the largest batch so far, with their bind group.
pub(super) struct Buffers {
    clocks: wgpu::Buffer,
    phases: wgpu::Buffer,
    carries: wgpu::Buffer,
    instances: wgpu::Buffer,
    states: wgpu::Buffer,
    tables: wgpu::Buffer,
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
    clocks: u64,
    phases: u64,
    carries: u64,
    instances: u64,
    states: u64,
    tables: u64,
    blocks: u64,
    series: u64,
    chunks: u64,
    readback: u64,
}

impl BufferSizes {
    fn covers(&self, need: &BufferSizes) -> bool {
        self.clocks >= need.clocks
            && self.phases >= need.phases
            && self.carries >= need.carries
            && self.instances >= need.instances
            && self.states >= need.states
            && self.tables >= need.tables
            && self.blocks >= need.blocks
            && self.series >= need.series
            && self.chunks >= need.chunks
            && self.readback >= need.readback
    }
    fn max(&self, o: &BufferSizes) -> BufferSizes {
        BufferSizes {
            clocks: self.clocks.max(o.clocks),
            phases: self.phases.max(o.phases),
            carries: self.carries.max(o.carries),
            instances: self.instances.max(o.instances),
            states: self.states.max(o.states),
            tables: self.tables.max(o.tables),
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
    /// Bytes of the model's instances, its states and its tables.
    instance_bytes: u64,
    state_bytes: u64,
    table_bytes: u64,
    /// Bytes between two slots' chunk uniforms (the adapter's uniform offset alignment).
    chunk_align: u64,
    /// Steps per spectrum sample.
    decimation: u32,
    precision: Precision,
}

impl BatchPlan {
    fn sizes(&self) -> BufferSizes {
        let (n, r, s) = (
            self.instances as u64,
            self.slots as u64,
            self.series_stride as u64,
        );
        let blocks = r * n * BLOCK_REALS * self.real;
        let series = r * n * s * self.real;
        BufferSizes {
            clocks: n * CLOCK_REALS * self.real,
            phases: r * n * PHASE_REALS * self.real,
            carries: n * CARRY_REALS * self.real,
            instances: self.instance_bytes,
            states: self.state_bytes,
            tables: self.table_bytes,
            blocks,
            series,
            chunks: r * self.chunk_align,
            readback: blocks + series,
        }
    }
}

impl GpuEngine {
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
        let clocks = buffer("clocks", size.clocks, U::STORAGE | U::COPY_DST);
        let phases = buffer("phases", size.phases, U::STORAGE | U::COPY_DST);
        let carries = buffer("carries", size.carries, U::STORAGE | U::COPY_DST);
        let instances = buffer("instances", size.instances, U::STORAGE | U::COPY_DST);
        let states = buffer("states", size.states, U::STORAGE | U::COPY_DST);
        let tables = buffer("tables", size.tables, U::STORAGE | U::COPY_DST);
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
            label: Some("pantosweep"),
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
                whole(1, &clocks),
                whole(2, &phases),
                whole(3, &carries),
                whole(4, &blocks),
                whole(5, &series),
                whole(6, &instances),
                whole(7, &states),
                whole(8, &tables),
            ],
        });
        Buffers {
            clocks,
            phases,
            carries,
            instances,
            states,
            tables,
            blocks,
            series,
            chunks,
            readback,
            bind_group,
            size,
        }
    }

    /// Runs one batch of `kernel`'s instances that share `timing`'s decimation and filter order
    /// (their windows, [`Timing::steps`] and [`Timing::first_counted`], may differ: the batch runs
    /// to the longest), all chunks, and finishes their results: the batch is sized, its model
    /// uploaded, then each round of dispatches encoded, read back and folded into the results.
    pub(super) fn run_batch(
        &self,
        kernel: Kernel,
        params: &[&BuiltModel],
        timing: Timing,
        precision: Precision,
    ) -> Result<Vec<RunResult>, SimError> {
        let model = ModelData::new(kernel, params, precision)?;
        // Each instance's own window (a batch may mix run lengths: instances on a line at
        // different speeds); the batch runs to the longest.
        let windows: Vec<Timing> = params.iter().map(|p| Timing::of(p)).collect();
        let last_step = windows.iter().map(|w| w.steps).max().unwrap_or(0);
        // Steps per dispatch: a chunk, or less on a software adapter (see `dispatch_steps`).
        let span = self.dispatch_steps(kernel, model.state_reals, model.face_loops);
        let plan = self.size_batch(
            &model,
            params.len(),
            timing,
            last_step / span + 1,
            precision,
        )?;
        let clocks: Vec<LaneClock> = params.iter().map(|p| LaneClock::of(p)).collect();
        let anchors: Vec<AnchorRates> = clocks.iter().map(AnchorRates::of).collect();

        let mut guard = self.buffers.lock().unwrap_or_else(|p| p.into_inner());
        let buffers = self.ensure_buffers(&mut guard, plan.sizes());
        let pipeline = self.pipeline(kernel, precision)?;
        self.upload(buffers, &model, params, &windows, &plan);

        let mut fold = BatchFold::new(&clocks, &windows, timing);
        let mut step = 0u64;
        while step <= last_step {
            let round = Round::from(step, last_step, span, plan.slots);
            step = round.dispatches.last().map_or(last_step, |&(_, end)| end) + 1;
            self.encode_round(buffers, pipeline, kernel, &round, &anchors, &plan);
            let values = self.read_round(buffers, &round, &plan)?;
            fold.add(&round, &values, &plan);
        }
        Ok(fold.finish())
    }

    /// The batch's layout on the device: slots per round within the readback budget and one
    /// binding, and the model's byte sizes; an error when its tables exceed a binding.
    fn size_batch(
        &self,
        model: &ModelData,
        n: usize,
        timing: Timing,
        dispatches: u64,
        precision: Precision,
    ) -> Result<BatchPlan, SimError> {
        let real = real_bytes(precision);
        let stride = series_stride(timing.decimation);
        let per_slot = n as u64 * (BLOCK_REALS as usize + stride) as u64 * real;
        let binding = self.binding_limit();
        let slots = (ROUND_READBACK_BUDGET.min(binding) / per_slot.max(1))
            .clamp(1, MAX_SLOTS as u64)
            .min(dispatches) as usize;
        if model.tables.len() as u64 > binding {
            return Err(SimError::Gpu(format!(
                "adapter {}: the rail and face tables of one batch take {} bytes, more than one \
                 storage binding holds ({binding} bytes): use fewer modes or elements, or a \
                 coarser height profile",
                self.info.name,
                model.tables.len()
            )));
        }
        Ok(BatchPlan {
            real,
            instances: n,
            series_stride: stride,
            slots,
            instance_bytes: model.instances.len() as u64,
            state_bytes: n as u64 * model.state_reals * real,
            table_bytes: model.tables.len() as u64,
            chunk_align: (std::mem::size_of::<ChunkUniform>() as u64)
                .next_multiple_of(self.limits.min_uniform_buffer_offset_alignment.max(1) as u64),
            decimation: timing.decimation,
            precision,
        })
    }

    /// Writes the model's instances, clocks and tables, and zeroes the states and carries (but
    /// for the profile cursors): every model starts from a zero state and carry (its
    /// equilibrium, set at step 0).
    fn upload(
        &self,
        buffers: &Buffers,
        model: &ModelData,
        params: &[&BuiltModel],
        windows: &[Timing],
        plan: &BatchPlan,
    ) {
        let kernel_clocks: Vec<Clock<f64>> = params
            .iter()
            .zip(windows)
            .zip(&model.faces)
            .map(|((p, &w), &face)| Clock::new(p, w, plan.precision, face))
            .collect();
        self.queue
            .write_buffer(&buffers.instances, 0, &model.instances);
        self.queue.write_buffer(
            &buffers.clocks,
            0,
            &buffer_bytes(&kernel_clocks, plan.precision),
        );
        if !model.tables.is_empty() {
            self.queue.write_buffer(&buffers.tables, 0, &model.tables);
        }
        let sizes = plan.sizes();
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("clear"),
            });
        encoder.clear_buffer(&buffers.states, 0, Some(sizes.states.next_multiple_of(4)));
        self.queue.submit(Some(encoder.finish()));
        // Zero carries, but for each profile cursor at the segment of its first step.
        let carries: Vec<Carry<f64>> = model
            .face_cursors
            .iter()
            .map(|&face_cursor| Carry {
                face_cursor,
                ..Carry::default()
            })
            .collect();
        self.queue
            .write_buffer(&buffers.carries, 0, &buffer_bytes(&carries, plan.precision));
    }

    /// Writes the round's chunk uniforms and phase anchors, and submits its dispatches (one per
    /// slot) with the copies of their blocks and series into the readback buffer.
    fn encode_round(
        &self,
        buffers: &Buffers,
        pipeline: &wgpu::ComputePipeline,
        kernel: Kernel,
        round: &Round,
        anchors: &[AnchorRates],
        plan: &BatchPlan,
    ) {
        let n = plan.instances;
        let align = plan.chunk_align as usize;
        let mut phase_reals = Vec::with_capacity(round.dispatches.len() * n * PHASE_REALS as usize);
        let mut chunk_bytes = vec![0u8; plan.slots * align];
        for (slot, &(first, end)) in round.dispatches.iter().enumerate() {
            // The chunk (as the CPU's) that holds `first`.
            let chunk_start = first / CHUNK_STEPS as u64 * CHUNK_STEPS as u64;
            let uniform = ChunkUniform {
                first_step: first as u32,
                steps: (end - first + 1) as u32,
                decimation: plan.decimation,
                slot: slot as u32,
                instances: n as u32,
                series_stride: plan.series_stride as u32,
                anchor_offset: (first - chunk_start) as u32,
                pad: [0; 5],
            };
            chunk_bytes[slot * align..slot * align + std::mem::size_of::<ChunkUniform>()]
                .copy_from_slice(bytemuck::bytes_of(&uniform));
            for a in anchors {
                phase_reals.extend(a.at(chunk_start));
            }
        }
        self.queue.write_buffer(&buffers.chunks, 0, &chunk_bytes);
        self.queue.write_buffer(
            &buffers.phases,
            0,
            &layout::reals_to_bytes(&phase_reals, plan.precision),
        );

        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some(kernel.file()),
            });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("chunks"),
                timestamp_writes: None,
            });
            pass.set_pipeline(pipeline);
            let workgroups = (n as u32).div_ceil(self.workgroup_size);
            for slot in 0..round.dispatches.len() {
                pass.set_bind_group(0, &buffers.bind_group, &[(slot * align) as u32]);
                pass.dispatch_workgroups(workgroups, 1, 1);
            }
        }
        let (block_bytes, series_bytes) = round.readback_bytes(plan);
        encoder.copy_buffer_to_buffer(&buffers.blocks, 0, &buffers.readback, 0, block_bytes);
        encoder.copy_buffer_to_buffer(
            &buffers.series,
            0,
            &buffers.readback,
            block_bytes,
            series_bytes,
        );
        self.queue.submit(Some(encoder.finish()));
    }

    /// Waits for the round and reads its blocks and series back, as f64.
    fn read_round(
        &self,
        buffers: &Buffers,
        round: &Round,
        plan: &BatchPlan,
    ) -> Result<Vec<f64>, SimError> {
        let (block_bytes, series_bytes) = round.readback_bytes(plan);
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
        let values = {
            let view = slice.get_mapped_range().map_err(|e| {
                SimError::Gpu(format!("adapter {}: readback: {e:?}", self.info.name))
            })?;
            layout::reals_from_bytes(&view, plan.precision)
        };
        buffers.readback.unmap();
        Ok(values)
    }
}

/// How an instance's chunk anchors (`shaders/common.wgsl` `Anchor`) are computed on the host,
/// in f64: its track phases ([`PhaseRates::at`]) and its wave wear's phase.
struct AnchorRates {
    rates: PhaseRates,
    /// 1 / λ_w, 1/m (0 without wear).
    wear_per_m: f64,
}

impl AnchorRates {
    fn of(clock: &LaneClock) -> AnchorRates {
        let wear_per_m = match &clock.face {
            Some(face) if face.half_wear() > 0.0 => 1.0 / face.wear_wavelength(),
            _ => 0.0,
        };
        AnchorRates {
            rates: clock.rates,
            wear_per_m,
        }
    }

    /// The anchor of the chunk that starts at step `n`: span cycles reduced to [0, 1), beam
    /// cycles whole, and x_n / λ_w reduced to [0, 1) (the kernel adds k V Δt / λ_w at step
    /// n + k, and takes cos 2π of it: h_w's phase, exactly periodic).
    fn at(&self, n: u64) -> [f64; 3] {
        let (span, beam) = self.rates.at(n);
        let wear = self.rates.x_at(n) * self.wear_per_m;
        [span, beam, wear - wear.floor()]
    }
}

/// One submission: up to `slots` dispatches, each `(first step, last step)` inside one chunk.
struct Round {
    dispatches: Vec<(u64, u64)>,
}

impl Round {
    /// The dispatches from `step` on: `span` steps each, none crossing a chunk's end or
    /// `last_step`.
    fn from(mut step: u64, last_step: u64, span: u64, slots: usize) -> Round {
        let mut dispatches = Vec::with_capacity(slots);
        while dispatches.len() < slots && step <= last_step {
            let chunk_start = step / CHUNK_STEPS as u64 * CHUNK_STEPS as u64;
            let chunk_end = (chunk_start + CHUNK_STEPS as u64 - 1).min(last_step);
            let end = (step + span - 1).min(chunk_end);
            dispatches.push((step, end));
            step = end + 1;
        }
        Round { dispatches }
    }

    /// Bytes of the round's blocks and of its series in the readback buffer.
    fn readback_bytes(&self, plan: &BatchPlan) -> (u64, u64) {
        let used = self.dispatches.len() as u64 * plan.instances as u64;
        (
            used * BLOCK_REALS * plan.real,
            used * plan.series_stride as u64 * plan.real,
        )
    }
}

/// The host's side of a batch: each instance's statistics merged in f64 and its spectrum
/// samples, as the CPU's time loop keeps them.
struct BatchFold {
    acc: Vec<StatsAccumulator>,
    series: Vec<Vec<f64>>,
    diverged: Vec<bool>,
    /// Counted steps in each instance's open spectrum sample (the kernel keeps its own in
    /// `Carry`; the host follows it to know how many samples each dispatch emits).
    decimated_count: Vec<u64>,
    windows: Vec<Timing>,
    /// Seconds per spectrum sample of each instance.
    sample_s: Vec<f64>,
    decimation: u64,
    /// Each instance's track rates (where its contact point is at a step).
    rates: Vec<PhaseRates>,
}

impl BatchFold {
    fn new(clocks: &[LaneClock], windows: &[Timing], timing: Timing) -> BatchFold {
        BatchFold {
            rates: clocks.iter().map(|c| c.rates).collect(),
            acc: clocks
                .iter()
                .map(|c| StatsAccumulator::new(c.static_force))
                .collect(),
            series: windows
                .iter()
                .map(|w| Vec::with_capacity((w.counted() / timing.decimation as u64) as usize + 1))
                .collect(),
            diverged: vec![false; windows.len()],
            decimated_count: vec![0; windows.len()],
            windows: windows.to_vec(),
            sample_s: clocks
                .iter()
                .map(|c| timing.decimation as f64 * c.dt)
                .collect(),
            decimation: timing.decimation as u64,
        }
    }

    /// Merges one round's read-back `values` (its blocks, then its series).
    fn add(&mut self, round: &Round, values: &[f64], plan: &BatchPlan) {
        let n = plan.instances;
        let stride = plan.series_stride;
        let (block_bytes, _) = round.readback_bytes(plan);
        let (block_values, series_values) = values.split_at((block_bytes / plan.real) as usize);
        let blocks = layout::blocks_from_reals(block_values);
        let d = self.decimation;
        for (slot, &(first, end)) in round.dispatches.iter().enumerate() {
            for i in 0..n {
                // This dispatch's counted steps of instance i: [first, end] within its window
                // [first_counted, steps].
                let w = &self.windows[i];
                let (lo, hi) = (first.max(w.first_counted), end.min(w.steps));
                let samples = if hi >= lo { hi + 1 - lo } else { 0 };
                let emitted = (self.decimated_count[i] + samples) / d;
                self.decimated_count[i] = (self.decimated_count[i] + samples) % d;
                let b = &blocks[slot * n + i];
                self.acc[i].merge(&b.sums(samples, first));
                self.diverged[i] |= b.diverged();
                let s = &series_values[(slot * n + i) * stride..][..emitted as usize];
                self.series[i].extend_from_slice(s);
            }
        }
    }

    fn finish(self) -> Vec<RunResult> {
        (0..self.acc.len())
            .map(|i| {
                let x_at = |n| self.rates[i].x_at(n);
                RunResult::from_window(
                    self.diverged[i],
                    &self.acc[i],
                    &self.series[i],
                    (1.0 / self.sample_s[i], x_at),
                )
            })
            .collect()
    }
}

impl GpuEngine {
    /// Steps per dispatch: a whole chunk, except on a software adapter, where llvmpipe ends
    /// every loop of an invocation once all its loops have made 65 535 iterations; there a
    /// dispatch is as many steps as keep the kernel's loops below that
    /// ([`Kernel::loop_iterations_per_step`]). The phases stay anchored per chunk as on the
    /// CPU; only the statistics blocks are merged more often.
    fn dispatch_steps(&self, kernel: Kernel, state_reals: u64, face_loops: u64) -> u64 {
        const SOFTWARE_LOOP_BUDGET: u64 = 60_000;
        if self.is_software() {
            let per_step = kernel.loop_iterations_per_step(state_reals) + face_loops;
            (SOFTWARE_LOOP_BUDGET / per_step).clamp(1, CHUNK_STEPS as u64)
        } else {
            CHUNK_STEPS as u64
        }
    }
}

/// Spectrum samples a chunk can complete: at most ⌊(decimation − 1 + CHUNK_STEPS) / decimation⌋.
pub(super) fn series_stride(decimation: u32) -> usize {
    let d = decimation.max(1) as usize;
    (CHUNK_STEPS as usize).div_ceil(d)
}
