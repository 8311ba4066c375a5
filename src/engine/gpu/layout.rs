//! The GPU buffers' element types: `#[repr(C)]` structs of reals ([`Reals`]), written once and
//! uploaded as they are at f32 or f64 (`bytemuck::Pod`). `shaders/linear.wgsl` declares the same
//! structs; `tests/shaders.rs` checks every member's name and offset against these.

use crate::engine::timing::{PhaseRates, Timing};
use crate::engine::Precision;
use crate::integrate::explicit::{LinearCoefficients, LinearState};
use crate::params::Params;
use crate::real::{pack, Reals};
use crate::stats::Block;

/// What the kernel needs of an instance's clock beside its model coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct Clock<T> {
    /// V Δt / L, cycles per step ([`PhaseRates::span`]).
    pub d_span: T,
    /// V Δt / L_b, cycles per step ([`PhaseRates::beam`]).
    pub d_beam: T,
    /// 1 / [`Timing::decimation`].
    pub inv_decimation: T,
}

/// One element of the `instances` buffer: the shader's `Instance`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct LinearInstance<T> {
    pub c: LinearCoefficients<T>,
    pub clock: Clock<T>,
}

/// One element of the `states` buffer: the shader's `State`, what a chunk hands to the next.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct LinearCarry<T> {
    pub s: LinearState<T>,
    /// 1 in contact at the previous step, else 0.
    pub prev_contact: T,
    /// Σ (F_c − F_s) of the unfinished spectrum sample, N.
    pub decimated_sum: T,
}

// SAFETY (all three): `#[repr(C)]`, and every field is a `T` or a struct made of `T` alone.
unsafe impl<T: Copy> Reals<T> for Clock<T> {}
unsafe impl<T: Copy> Reals<T> for LinearInstance<T> {}
unsafe impl<T: Copy> Reals<T> for LinearCarry<T> {}
unsafe impl<T: bytemuck::Zeroable> bytemuck::Zeroable for LinearInstance<T> {}
unsafe impl<T: bytemuck::Pod> bytemuck::Pod for LinearInstance<T> {}
unsafe impl<T: bytemuck::Zeroable> bytemuck::Zeroable for LinearCarry<T> {}
unsafe impl<T: bytemuck::Pod> bytemuck::Pod for LinearCarry<T> {}

impl LinearInstance<f64> {
    /// The instance of `p` in a batch of `timing`, in f64.
    pub fn new(p: &Params, timing: Timing) -> Self {
        let rates = PhaseRates::of(p);
        LinearInstance {
            c: LinearCoefficients::new(p),
            clock: Clock {
                d_span: rates.span,
                d_beam: rates.beam,
                inv_decimation: 1.0 / timing.decimation as f64,
            },
        }
    }
}

/// The `instances` buffer of `params`, rounded to `precision` (as `Real::of` does on the CPU).
pub fn instance_bytes(params: &[&Params], timing: Timing, precision: Precision) -> Vec<u8> {
    let wide: Vec<LinearInstance<f64>> = params
        .iter()
        .map(|p| LinearInstance::new(p, timing))
        .collect();
    match precision {
        Precision::F64 => bytemuck::cast_slice(&wide).to_vec(),
        Precision::F32 => {
            let narrow: Vec<LinearInstance<f32>> = wide
                .iter()
                .map(|w| pack::<_, _, f32>(std::slice::from_ref(w)))
                .collect();
            bytemuck::cast_slice(&narrow).to_vec()
        }
    }
}

/// Bytes per real in `precision`.
pub fn real_bytes(precision: Precision) -> u64 {
    match precision {
        Precision::F32 => 4,
        Precision::F64 => 8,
    }
}

/// Reals per element of each buffer.
pub fn reals_per<S>(precision: Precision) -> u64 {
    std::mem::size_of::<S>() as u64 / real_bytes(precision)
}

/// Reals in one `LinearInstance`, `LinearCarry` and `Block`.
pub const INSTANCE_REALS: u64 = (std::mem::size_of::<LinearInstance<f64>>() / 8) as u64;
pub const CARRY_REALS: u64 = (std::mem::size_of::<LinearCarry<f64>>() / 8) as u64;
pub const BLOCK_REALS: u64 = (std::mem::size_of::<Block<f64>>() / 8) as u64;

/// The shader's reals (a read-back range) in f64.
pub fn reals_from_bytes(bytes: &[u8], precision: Precision) -> Vec<f64> {
    match precision {
        Precision::F64 => bytemuck::pod_collect_to_vec::<u8, f64>(bytes),
        Precision::F32 => bytemuck::pod_collect_to_vec::<u8, f32>(bytes)
            .into_iter()
            .map(f64::from)
            .collect(),
    }
}

/// Read-back blocks, widened to f64.
pub fn blocks_from_reals(reals: &[f64]) -> &[Block<f64>] {
    bytemuck::cast_slice(reals)
}

/// The shader's `Chunk` uniform (8 × u32).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ChunkUniform {
    pub first_step: u32,
    pub steps: u32,
    pub first_counted: u32,
    pub decimation: u32,
    pub decimated_count: u32,
    pub slot: u32,
    pub instances: u32,
    pub series_stride: u32,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_f32_instance_is_the_f64_one_rounded_field_by_field() {
        let p = Params::default();
        let timing = Timing::of(&p);
        let wide = LinearInstance::new(&p, timing);
        let narrow: Vec<f32> =
            bytemuck::cast_slice(&instance_bytes(&[&p], timing, Precision::F32)).to_vec();
        let reals = crate::real::reals_of(&wide);
        assert_eq!(narrow.len(), reals.len());
        for (n, w) in narrow.iter().zip(reals) {
            assert_eq!(*n, *w as f32);
        }
        assert_eq!(narrow[0], p.simulation.dt as f32, "dt is the first field");
    }
}
