//! The GPU buffers' element types that every model shares (`shaders/common.wgsl`):
//! `#[repr(C)]` structs of reals ([`Reals`]), written once and uploaded as they are at f32 or
//! f64. The models' own coefficient structs live with their steps (`LinearCoefficients`,
//! `ChainConstants`, `CoupledConstants`). `tests/it/shaders.rs` checks every member's name and
//! offset against the shaders' structs.

use crate::engine::timing::{PhaseRates, Timing};
use crate::engine::Precision;
#[cfg(doc)]
use crate::model::irregularity::ContactFace;
use crate::params::Params;
use crate::real::{reals_of, Reals};
use crate::stats::lowpass::{Butterworth, SectionState, MAX_SECTIONS};
use crate::stats::Block;

/// The low-pass of one instance as the kernel runs it (`shaders/common.wgsl` `Lowpass`): the
/// sections' coefficients of [`ButterworthState`](crate::stats::lowpass::ButterworthState), identity sections beyond `sections`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct Lowpass<T> {
    pub p: [T; MAX_SECTIONS],
    pub q: [T; MAX_SECTIONS],
    pub r: [T; MAX_SECTIONS],
    pub t: [T; MAX_SECTIONS],
    pub m: [T; MAX_SECTIONS],
    /// Sections in use, 0 when the force is not filtered.
    pub sections: T,
    /// Subtracted from F_c before filtering and added after, N: F_s in f32 (whose rounding is
    /// then that of the vibration, `stats::lowpass` "Precision"), 0 in f64 (as the CPU).
    pub offset: T,
}

/// What the time loop needs of an instance beside its model (`shaders/common.wgsl` `Clock`).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct Clock<T> {
    /// V Δt / L, cycles per step ([`PhaseRates::span`]).
    pub d_span: T,
    /// V Δt / L_b, cycles per step ([`PhaseRates::beam`]).
    pub d_beam: T,
    /// 1 / [`Timing::decimation`].
    pub inv_decimation: T,
    /// F_s, N.
    pub static_force: T,
    /// The instance's statistics window, [`Timing::first_counted`] … [`Timing::steps`], as
    /// reals (exact: the engine keeps f32 batches below 2²⁴ steps).
    pub first_counted: T,
    pub last_step: T,
    pub lowpass: Lowpass<T>,
    pub face: Face<T>,
}

/// The contact face's irregularity as the kernel evaluates it (`shaders/common.wgsl` `Face`,
/// the twin of [`ContactFace::height_at`]): its wear, and where its tables sit in the batch's
/// `tables` buffer. Every source is absent on the ideal line ([`Face::IDEAL`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct Face<T> {
    /// d/2 of the wave wear, m (0: no wear).
    pub half_wear: T,
    /// V Δt / λ_w, wear cycles per step (the chunk's anchor holds the cycles at its start).
    pub d_wear: T,
    /// L_b, m: the contact point is at x = (beam cycles) · L_b, as on the CPU's dynamic rail.
    pub beam_length: T,
    /// L, m: bracket j of the stiffness rail is at x = j L.
    pub span: T,
    /// The measured profile's points (0: none), and the offset of its x in `tables`, m (its
    /// heights, m, follow them).
    pub profile_points: T,
    pub profile: T,
    /// The stiffness rail's brackets (0: none), and the offset of their heights in `tables`, m.
    pub brackets: T,
    pub bracket_heights: T,
    /// The offset in `tables` of the dynamic rail's static displacement by its brackets'
    /// heights (nodal (w, θ) like the sag, m), −1 with every bracket at design height.
    pub bracket_shape: T,
}

impl Face<f64> {
    /// The paper's ideal line: no source.
    pub const IDEAL: Face<f64> = Face {
        half_wear: 0.0,
        d_wear: 0.0,
        beam_length: 1.0,
        span: 1.0,
        profile_points: 0.0,
        profile: 0.0,
        brackets: 0.0,
        bracket_heights: 0.0,
        bracket_shape: -1.0,
    };
}

impl Default for Face<f64> {
    fn default() -> Self {
        Face::IDEAL
    }
}

/// What a chunk hands to the next beside the model's state (`shaders/common.wgsl` `Carry`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct Carry<T> {
    /// 1 in contact at the previous step, else 0.
    pub prev_contact: T,
    /// Σ (F_c − F_s) of the unfinished spectrum sample, N.
    pub decimated_sum: T,
    /// Counted steps in the unfinished spectrum sample.
    pub decimated_count: T,
    /// The low-pass registers ([`SectionState`]'s ic1 and ic2).
    pub ic1: [T; MAX_SECTIONS],
    pub ic2: [T; MAX_SECTIONS],
    /// The measured profile's segment last used ([`crate::model::irregularity::FaceCursor`]).
    pub face_cursor: T,
}

// SAFETY (all four): `#[repr(C)]`, and every field is a `T` or made of `T` alone.
unsafe impl<T: Copy> Reals<T> for Lowpass<T> {}
unsafe impl<T: Copy> Reals<T> for Face<T> {}
unsafe impl<T: Copy> Reals<T> for Clock<T> {}
unsafe impl<T: Copy> Reals<T> for Carry<T> {}
unsafe impl<T: bytemuck::Zeroable> bytemuck::Zeroable for Clock<T> {}
unsafe impl<T: bytemuck::Pod> bytemuck::Pod for Clock<T> {}
unsafe impl<T: bytemuck::Zeroable> bytemuck::Zeroable for Carry<T> {}
unsafe impl<T: bytemuck::Pod> bytemuck::Pod for Carry<T> {}

impl Clock<f64> {
    /// The clock of `p`, whose own window is `window` ([`Timing::of`]), run in `precision`: its
    /// phase rates, its statistics window, its contact face `face` and, when `window` filters,
    /// its Butterworth cascade's state-variable coefficients in `precision`, as
    /// [`ButterworthState`](crate::stats::lowpass::ButterworthState) holds them.
    pub fn new(p: &Params, window: Timing, precision: Precision, face: Face<f64>) -> Self {
        let rates = PhaseRates::of(p);
        let mut lowpass = Lowpass {
            t: [1.0; MAX_SECTIONS],
            ..Lowpass::default()
        };
        if window.lowpass_order > 0 {
            let design = Butterworth::new(
                window.lowpass_order as usize,
                p.simulation.lowpass_hz,
                1.0 / p.simulation.dt,
            )
            .unwrap_or_else(|e| panic!("the low-pass of a built model: {e}"));
            let sections: Vec<SectionState<f64>> = match precision {
                Precision::F64 => design.state::<f64>().sections.to_vec(),
                Precision::F32 => design
                    .state::<f32>()
                    .sections
                    .iter()
                    .map(|s| SectionState {
                        p: s.p as f64,
                        q: s.q as f64,
                        r: s.r as f64,
                        t: s.t as f64,
                        m: s.m as f64,
                        ic1: 0.0,
                        ic2: 0.0,
                    })
                    .collect(),
            };
            for (j, s) in sections.iter().enumerate() {
                lowpass.p[j] = s.p;
                lowpass.q[j] = s.q;
                lowpass.r[j] = s.r;
                lowpass.t[j] = s.t;
                lowpass.m[j] = s.m;
            }
            lowpass.sections = design.sections().len() as f64;
            lowpass.offset = match precision {
                Precision::F64 => 0.0,
                Precision::F32 => p.pantograph.static_force,
            };
        }
        Clock {
            d_span: rates.span,
            d_beam: rates.beam,
            inv_decimation: 1.0 / window.decimation as f64,
            static_force: p.pantograph.static_force,
            first_counted: window.first_counted as f64,
            last_step: window.steps as f64,
            lowpass,
            face,
        }
    }
}

/// `values` (f64 structs of reals) as the bytes of a buffer in `precision`, each real rounded
/// as `Real::of` rounds on the CPU.
pub fn buffer_bytes<S: Reals<f64>>(values: &[S], precision: Precision) -> Vec<u8> {
    let reals: Vec<f64> = values.iter().flat_map(|v| reals_of(v).to_vec()).collect();
    reals_to_bytes(&reals, precision)
}

/// Reals as the bytes of a buffer in `precision`.
pub fn reals_to_bytes(values: &[f64], precision: Precision) -> Vec<u8> {
    match precision {
        Precision::F64 => bytemuck::cast_slice(values).to_vec(),
        Precision::F32 => {
            let v: Vec<f32> = values.iter().map(|&x| x as f32).collect();
            bytemuck::cast_slice(&v).to_vec()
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

/// Reals in one [`Clock`], [`Carry`] and [`Block`].
pub const CLOCK_REALS: u64 = (std::mem::size_of::<Clock<f64>>() / 8) as u64;
pub const CARRY_REALS: u64 = (std::mem::size_of::<Carry<f64>>() / 8) as u64;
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

/// The shader's `Chunk` uniform (12 × u32): one dispatch's steps, `first_step` … `first_step +
/// steps − 1` (each instance stops at its own last step), inside the chunk whose phases are
/// anchored `anchor_offset` steps before `first_step` (a dispatch is a whole chunk, except on software adapters, which split it:
/// [`crate::engine::gpu::GpuEngine`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ChunkUniform {
    pub first_step: u32,
    pub steps: u32,
    pub decimation: u32,
    pub slot: u32,
    pub instances: u32,
    pub series_stride: u32,
    pub anchor_offset: u32,
    pub pad: [u32; 5],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_buffers_are_the_f64_values_rounded_field_by_field() {
        let p = Params::default();
        let timing = Timing::of(&p);
        let wide = [Clock::new(&p, timing, Precision::F64, Face::IDEAL)];
        let narrow: Vec<f32> = bytemuck::cast_slice(&buffer_bytes(&wide, Precision::F32)).to_vec();
        let reals = crate::real::reals_of(&wide[0]);
        assert_eq!(narrow.len(), reals.len());
        for (n, w) in narrow.iter().zip(reals) {
            assert_eq!(*n, *w as f32);
        }
    }

    #[test]
    fn an_unfiltered_clock_has_identity_sections() {
        let p = Params::default();
        let c = Clock::new(&p, Timing::of(&p), Precision::F64, Face::IDEAL);
        assert_eq!(c.lowpass.sections, 0.0);
        assert_eq!(c.lowpass.t, [1.0; MAX_SECTIONS]);
        assert_eq!(c.lowpass.m, [0.0; MAX_SECTIONS]);
    }
}
