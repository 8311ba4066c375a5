//! The collector's base: the finger-plate excitation and the bogie's lateral acceleration ζ
//! (docs/model.md §3, paper Eq. 15–18), in the form the explicit steps evaluate.
//!
//! One function for every collector model: the 2-DOF step ([`super::explicit`], through
//! [`BaseMotion::acceleration_of`], which lets it skip the bump where no lane is on a plate), the
//! chain step ([`super::chain`]) and the coupled step call it, and `shaders/common.wgsl`'s
//! `base_acceleration` is its twin.
//!
//! Paper mode (φ = 0): ζ = (K_b Z_b + C_b Ż_b) / M_b. Dynamic bogie (φ = 1):
//! M_b ÿ_b = K_b (Z_b − y_b) + C_b (Ż_b − ẏ_b), ζ = ÿ_b, with the bogie's velocity taken at the
//! explicit step's predicted value ẏ_b + ½Δt ÿ_b and its damping made implicit:
//!
//! ```text
//! ÿ_b = [K_b/M_b (Z_b − φ y_b) + C_b/M_b (Ż_b − φ ỹ̇_b)] / (1 + φ ½Δt C_b / M_b)
//! ```

use super::stepper::ChunkSpan;
use crate::model::track::{Bogie, FingerPlates};
use crate::params::{Params, TrackParams};
use crate::real::Real;

/// The per-instance constants of the base excitation, derived once on the host in f64.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct BaseMotion<T> {
    /// V, m/s.
    pub speed: T,
    pub plates: FingerPlates<T>,
    /// K_b / M_b, 1/s².
    pub bogie_k_over_m: T,
    /// C_b / M_b, 1/s.
    pub bogie_c_over_m: T,
    /// φ: 1 for the dynamic bogie (ÿ_b feeds back), 0 in paper mode.
    pub bogie_feedback: T,
    /// 1 / (1 + φ ½ Δt C_b / M_b).
    pub bogie_inv_a: T,
}

// SAFETY: `#[repr(C)]`, and every field is a `T` or made of `T` (`FingerPlates<T>`).
unsafe impl<T: Copy> crate::real::Reals<T> for BaseMotion<T> {}

impl BaseMotion<f64> {
    /// The constants for `track`'s plates and `bogie`, at time step `dt` (s) and speed `speed`
    /// (m/s).
    pub fn new(track: &TrackParams, bogie: &Bogie, dt: f64, speed: f64) -> Self {
        let feedback = if bogie.dynamic { 1.0 } else { 0.0 };
        BaseMotion {
            speed,
            plates: FingerPlates::new(track),
            bogie_k_over_m: bogie.stiffness / bogie.mass,
            bogie_c_over_m: bogie.damping / bogie.mass,
            bogie_feedback: feedback,
            bogie_inv_a: 1.0 / (1.0 + feedback * 0.5 * dt * bogie.damping / bogie.mass),
        }
    }
}

impl<T: Real> BaseMotion<T> {
    /// ζ (m/s²), the bogie's lateral acceleration, at `beam_cycles` = x / L_b, for a bogie at
    /// y_b = `y` (m) moving at (predicted) ẏ_b = `v` (m/s); `y`, `v` are unused in paper mode.
    #[inline(always)]
    pub fn acceleration(&self, beam_cycles: T, y: T, v: T) -> T {
        let (bump, slope) = self.plates.bump(beam_cycles);
        self.acceleration_of(bump, slope, y, v)
    }

    /// ζ (m/s²) for the finger-plate bump `bump` Z_b (m) with slope dZ_b/dx `slope` (the 2-DOF
    /// step passes zeros where no lane is on a plate), bogie at `y`, `v` as in
    /// [`BaseMotion::acceleration`].
    #[inline(always)]
    pub fn acceleration_of(&self, bump: T, slope: T, y: T, v: T) -> T {
        let bump_rate = self.speed * slope;
        self.bogie_inv_a
            * (self.bogie_k_over_m * (bump - self.bogie_feedback * y)
                + self.bogie_c_over_m * (bump_rate - self.bogie_feedback * v))
    }
}

/// Per instance: half a finger plate in beam cycles, ½ l_p / L_b, or `None` where e = 0 (no
/// bump), for [`plates_may_be_active`].
pub fn half_plates(params: &[&Params]) -> Vec<Option<f64>> {
    params
        .iter()
        .map(|p| {
            (p.track.tolerance != 0.0).then(|| 0.5 * p.track.plate_length / p.track.beam_length)
        })
        .collect()
}

/// Whether any lane may be on a finger plate during a chunk covering `lanes`' beam phases
/// (`half_plates` from [`half_plates`]): where none comes within half a plate of a joint
/// (x = k L_b, k ≥ 1) the bump is exactly zero, and a stepper may skip its polynomials for the
/// chunk ([`super::stepper::Stepper::begin_chunk`]) without changing a bit.
pub fn plates_may_be_active(lanes: &[ChunkSpan], half_plates: &[Option<f64>]) -> bool {
    lanes.iter().zip(half_plates).any(|(span, half)| {
        half.is_some_and(|h| {
            // A margin over half a plate covers the working precision's phase rounding.
            let reach = 1.05 * h + 1e-4;
            let first_joint = (span.first_beam_cycles - reach).ceil().max(1.0);
            first_joint <= span.last_beam_cycles + reach
        })
    })
}
