//! One batch on the device: buffers sized for it, its chunks encoded in rounds of slots, the
//! blocks and series read back and merged in f64 as the CPU's time loop merges them.

use super::layout::{self, real_bytes, ChunkUniform, BLOCK_REALS, CARRY_REALS, INSTANCE_REALS};
use super::{GpuEngine, MAX_SLOTS, ROUND_READBACK_BUDGET, WORKGROUP_SIZE};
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
    instances: wgpu::Buffer,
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
    instances: u64,
    phases: u64,
    states: u64,
    blocks: u64,
    series: u64,
    chunks: u64,
    readback: u64,
}

impl BufferSizes {
    fn covers(&self, need: &BufferSizes) -> bool {
        self.instances >= need.instances
            && self.phases >= need.phases
            && self.states >= need.states
            && self.blocks >= need.blocks
            && self.series >= need.series
            && self.chunks >= need.chunks
            && self.readback >= need.readback
    }
    fn max(&self, o: &BufferSizes) -> BufferSizes {
        BufferSizes {
            instances: self.instances.max(o.instances),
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
        let blocks = r * n * BLOCK_REALS * self.real;
        let series = r * n * s * self.real;
        BufferSizes {
            instances: n * INSTANCE_REALS * self.real,
            phases: r * n * PHASE_REALS * self.real,
            states: n * CARRY_REALS * self.real,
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
        let instances = buffer("instances", size.instances, U::STORAGE | U::COPY_DST);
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
                whole(1, &instances),
                whole(2, &phases),
                whole(3, &states),
                whole(4, &blocks),
                whole(5, &series),
            ],
        });
        Buffers {
            instances,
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
    pub(super) fn run_batch(
        &self,
        params: &[&Params],
        timing: Timing,
        precision: Precision,
    ) -> Result<Vec<RunResult>, SimError> {
        let n = params.len();
        let real = real_bytes(precision);
        let stride = series_stride(timing.decimation);
        let chunk_count = timing.steps / CHUNK_STEPS as u64 + 1;
        let per_slot = n as u64 * (BLOCK_REALS as usize + stride) as u64 * real;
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

        let rates: Vec<PhaseRates> = params.iter().map(|p| PhaseRates::of(p)).collect();
        let clocks: Vec<LaneClock> = params.iter().map(|p| LaneClock::of(p)).collect();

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
            &buffers.instances,
            0,
            &layout::instance_bytes(params, timing, precision),
        );
        self.queue
            .write_buffer(&buffers.states, 0, &vec![0u8; sizes.states as usize]);

        let mut acc: Vec<StatsAccumulator> = clocks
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
            let mut phase_reals = Vec::with_capacity(slots * n * PHASE_REALS as usize);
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
                .write_buffer(&buffers.phases, 0, &phase_bytes(&phase_reals, precision));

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
                for (slot, (uniform, samples)) in round.iter().enumerate() {
                    let emitted =
                        (uniform.decimated_count as u64 + samples) / timing.decimation as u64;
                    for i in 0..n {
                        let b = &blocks[slot * n + i];
                        acc[i].merge(&b.sums(*samples));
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

/// Spectrum samples a chunk can complete: at most ⌊(decimation − 1 + CHUNK_STEPS) / decimation⌋.
pub(super) fn series_stride(decimation: u32) -> usize {
    let d = decimation.max(1) as usize;
    (CHUNK_STEPS as usize).div_ceil(d)
}

/// The chunk anchors (f64 phases) as the shader's reals.
fn phase_bytes(values: &[f64], precision: Precision) -> Vec<u8> {
    match precision {
        Precision::F64 => bytemuck::cast_slice(values).to_vec(),
        Precision::F32 => {
            let v: Vec<f32> = values.iter().map(|&x| x as f32).collect();
            bytemuck::cast_slice(&v).to_vec()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_stride_holds_a_chunk_of_blocks() {
        for d in [1u32, 2, 3, 7, 20, 2048, 5000] {
            let stride = series_stride(d);
            // The most a chunk can complete starts from d − 1 counted steps.
            assert!(
                stride as u64 >= (CHUNK_STEPS as u64).div_ceil(d as u64),
                "d = {d}"
            );
        }
    }
}
