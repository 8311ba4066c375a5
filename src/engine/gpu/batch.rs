//! One batch on the device: buffers sized for it, its chunks encoded in rounds of slots, the
//! blocks and series read back and merged in f64 as the CPU's time loop merges them. The same
//! for every model: only the `instances`, `states` and `rail` buffers' contents differ
//! ([`ModelData`]).

use super::layout::{
    self, buffer_bytes, real_bytes, ChunkUniform, Clock, BLOCK_REALS, CARRY_REALS, CLOCK_REALS,
};
use super::model::{Kernel, ModelData};
use super::{GpuEngine, MAX_SLOTS, ROUND_READBACK_BUDGET};
use crate::engine::timing::{LaneClock, PhaseRates, Timing};
use crate::engine::{Precision, RunResult, CHUNK_STEPS};
use crate::error::SimError;
use crate::params::Params;
use crate::stats::StatsAccumulator;
use std::sync::mpsc;

/// Reals per `TrackPhase` (span_cycles, beam_cycles).
const PHASE_REALS: u64 = 2;

/// Buffers sized for the largest batch so far, with their bind group.
pub(super) struct Buffers {
    clocks: wgpu::Buffer,
    phases: wgpu::Buffer,
    carries: wgpu::Buffer,
    instances: wgpu::Buffer,
    states: wgpu::Buffer,
    rail: wgpu::Buffer,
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
    rail: u64,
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
            && self.rail >= need.rail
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
            rail: self.rail.max(o.rail),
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
    /// Bytes of the model's instances, its states and its rail tables.
    instance_bytes: u64,
    state_bytes: u64,
    rail_bytes: u64,
}

impl BatchPlan {
    fn sizes(&self, chunk_align: u64) -> BufferSizes {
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
            rail: self.rail_bytes,
            blocks,
            series,
            chunks: r * chunk_align,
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
        let rail = buffer("rail", size.rail, U::STORAGE | U::COPY_DST);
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
                whole(8, &rail),
            ],
        });
        Buffers {
            clocks,
            phases,
            carries,
            instances,
            states,
            rail,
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
    /// to the longest), all chunks, and finishes their results.
    pub(super) fn run_batch(
        &self,
        kernel: Kernel,
        params: &[&Params],
        timing: Timing,
        precision: Precision,
    ) -> Result<Vec<RunResult>, SimError> {
        let n = params.len();
        let real = real_bytes(precision);
        let stride = series_stride(timing.decimation);
        let model = ModelData::new(kernel, params, precision)?;
        // Each instance's own window (a batch may mix run lengths: instances on a line at
        // different speeds); the batch runs to the longest.
        let windows: Vec<Timing> = params.iter().map(|p| Timing::of(p)).collect();
        let last_step = windows.iter().map(|w| w.steps).max().unwrap_or(0);
        let chunk_count = last_step / self.dispatch_steps(kernel, model.state_reals) + 1;
        let per_slot = n as u64 * (BLOCK_REALS as usize + stride) as u64 * real;
        let binding = self.binding_limit();
        let slots = (ROUND_READBACK_BUDGET.min(binding) / per_slot.max(1))
            .clamp(1, MAX_SLOTS as u64)
            .min(chunk_count) as usize;
        let state_bytes = n as u64 * model.state_reals * real;
        if model.rail.len() as u64 > binding {
            return Err(SimError::Gpu(format!(
                "adapter {}: the rail tables of one batch take {} bytes, more than one storage \
                 binding holds ({binding} bytes): use fewer modes or elements",
                self.info.name,
                model.rail.len()
            )));
        }
        let plan = BatchPlan {
            real,
            instances: n,
            series_stride: stride,
            slots,
            instance_bytes: model.instances.len() as u64,
            state_bytes,
            rail_bytes: model.rail.len() as u64,
        };
        let chunk_align = (std::mem::size_of::<ChunkUniform>() as u64)
            .next_multiple_of(self.limits.min_uniform_buffer_offset_alignment.max(1) as u64);
        let sizes = plan.sizes(chunk_align);

        let rates: Vec<PhaseRates> = params.iter().map(|p| PhaseRates::of(p)).collect();
        let clocks: Vec<LaneClock> = params.iter().map(|p| LaneClock::of(p)).collect();
        let kernel_clocks: Vec<Clock<f64>> = params
            .iter()
            .zip(&windows)
            .map(|(p, &w)| Clock::new(p, w, precision))
            .collect();

        let mut guard = self.buffers.lock().unwrap_or_else(|p| p.into_inner());
        let buffers = self.ensure_buffers(&mut guard, sizes);
        let pipeline = self.pipeline(kernel, precision)?;
        self.queue
            .write_buffer(&buffers.instances, 0, &model.instances);
        self.queue
            .write_buffer(&buffers.clocks, 0, &buffer_bytes(&kernel_clocks, precision));
        if !model.rail.is_empty() {
            self.queue.write_buffer(&buffers.rail, 0, &model.rail);
        }
        {
            // Every model starts from a zero state and carry (its equilibrium, set at step 0).
            let mut encoder = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("clear"),
                });
            encoder.clear_buffer(&buffers.states, 0, Some(sizes.states.next_multiple_of(4)));
            encoder.clear_buffer(&buffers.carries, 0, Some(sizes.carries.next_multiple_of(4)));
            self.queue.submit(Some(encoder.finish()));
        }

        let mut acc: Vec<StatsAccumulator> = clocks
            .iter()
            .map(|c| StatsAccumulator::new(c.static_force))
            .collect();
        let mut series: Vec<Vec<f64>> = windows
            .iter()
            .map(|w| Vec::with_capacity((w.counted() / timing.decimation as u64) as usize + 1))
            .collect();
        let mut diverged = vec![false; n];
        // Counted steps in each instance's open spectrum sample (the kernel keeps its own in
        // `Carry`; the host follows it to know how many samples each dispatch emits).
        let mut decimated_count = vec![0u64; n];
        let workgroups = (n as u32).div_ceil(self.workgroup_size);

        // Steps per dispatch: a chunk, or less on a software adapter (see `dispatch_steps`).
        let span = self.dispatch_steps(kernel, model.state_reals);
        let mut step = 0u64;
        while step <= last_step {
            // One round: up to `slots` dispatches in one submission.
            let mut round: Vec<(u64, u64)> = Vec::with_capacity(slots); // (first step, last step)
            let mut phase_reals = Vec::with_capacity(slots * n * PHASE_REALS as usize);
            let mut chunk_bytes = vec![0u8; (slots as u64 * chunk_align) as usize];
            while round.len() < slots && step <= last_step {
                // The chunk (as the CPU's) that holds `step`, and this dispatch's part of it.
                let chunk_start = step / CHUNK_STEPS as u64 * CHUNK_STEPS as u64;
                let chunk_end = (chunk_start + CHUNK_STEPS as u64 - 1).min(last_step);
                let end = (step + span - 1).min(chunk_end);
                let uniform = ChunkUniform {
                    first_step: step as u32,
                    steps: (end - step + 1) as u32,
                    decimation: timing.decimation,
                    slot: round.len() as u32,
                    instances: n as u32,
                    series_stride: stride as u32,
                    anchor_offset: (step - chunk_start) as u32,
                    pad: [0; 5],
                };
                let at = round.len() * chunk_align as usize;
                chunk_bytes[at..at + std::mem::size_of::<ChunkUniform>()]
                    .copy_from_slice(bytemuck::bytes_of(&uniform));
                for r in &rates {
                    let (span_cycles, beam_cycles) = r.at(chunk_start);
                    phase_reals.push(span_cycles);
                    phase_reals.push(beam_cycles);
                }
                round.push((step, end));
                step = end + 1;
            }
            self.queue.write_buffer(&buffers.chunks, 0, &chunk_bytes);
            self.queue.write_buffer(
                &buffers.phases,
                0,
                &layout::reals_to_bytes(&phase_reals, precision),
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
            let block_bytes = used * n as u64 * BLOCK_REALS * real;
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
                let values = layout::reals_from_bytes(&view, precision);
                let (block_values, series_values) = values.split_at((block_bytes / real) as usize);
                let blocks = layout::blocks_from_reals(block_values);
                let d = timing.decimation as u64;
                for (slot, &(first, end)) in round.iter().enumerate() {
                    for i in 0..n {
                        // This dispatch's counted steps of instance i: [first, end] within its
                        // window [first_counted, steps].
                        let w = &windows[i];
                        let (lo, hi) = (first.max(w.first_counted), end.min(w.steps));
                        let samples = if hi >= lo { hi + 1 - lo } else { 0 };
                        let emitted = (decimated_count[i] + samples) / d;
                        decimated_count[i] = (decimated_count[i] + samples) % d;
                        let b = &blocks[slot * n + i];
                        acc[i].merge(&b.sums(samples));
                        diverged[i] |= b.diverged();
                        let s = &series_values[(slot * n + i) * stride..][..emitted as usize];
                        series[i].extend_from_slice(s);
                    }
                }
            }
            buffers.readback.unmap();
        }

        Ok((0..n)
            .map(|i| {
                let rate = 1.0 / (timing.decimation as f64 * clocks[i].dt);
                RunResult::from_window(diverged[i], &acc[i], &series[i], rate)
            })
            .collect())
    }
}

impl GpuEngine {
    /// Steps per dispatch: a whole chunk, except on a software adapter, where llvmpipe ends
    /// every loop of an invocation once all its loops have made 65 535 iterations; there a
    /// dispatch is as many steps as keep the kernel's loops below that
    /// ([`Kernel::loop_iterations_per_step`]). The phases stay anchored per chunk as on the
    /// CPU; only the statistics blocks are merged more often.
    fn dispatch_steps(&self, kernel: Kernel, state_reals: u64) -> u64 {
        const SOFTWARE_LOOP_BUDGET: u64 = 60_000;
        if self.is_software() {
            (SOFTWARE_LOOP_BUDGET / kernel.loop_iterations_per_step(state_reals))
                .clamp(1, CHUNK_STEPS as u64)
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
