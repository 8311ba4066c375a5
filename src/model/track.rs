//! Track excitation and the bogie's lateral vibration (docs/model.md §3, paper Eq. 15–18).
//!
//! At each beam joint x_j = j · L_b (j = 1, 2, …) a finger plate displaces the guide and
//! stabilising tyres laterally by a raised-cosine bump of height e and length l_p:
//!
//! Z_b(x) = (e/2) (1 − cos(2π (x − x_j + l_p/2) / l_p)) for |x − x_j| < l_p/2, else 0.
//!
//! Paper mode (Eq. 18): ζ = (K_b Z_b + C_b Ż_b) / M_b with Ż_b = V dZ_b/dx.
//! Dynamic mode: M_b ÿ_b = K_b (Z_b − y_b) + C_b (Ż_b − ẏ_b), ζ = ÿ_b.

use crate::params::{BogieParams, TrackParams};
use crate::real::{cos_cycles, sin_cycles, Real};

/// The bogie's equivalent lateral suspension (Eq. 16–17).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bogie {
    /// M_b, kg.
    pub mass: f64,
    /// K_b = K_AS + K_OD + 4 K_RT + 2 K_GT + K_ST, N/m.
    pub stiffness: f64,
    /// C_b = C_AS + C_OD + 4 C_RT + 2 C_GT + C_ST, N·s/m.
    pub damping: f64,
    /// Whether ζ is the acceleration of a bogie mass on these springs (extension).
    pub dynamic: bool,
}

impl Bogie {
    pub fn new(p: &BogieParams) -> Self {
        Bogie {
            mass: p.mass,
            stiffness: p.k_air_spring
                + p.k_oil_damper
                + 4.0 * p.k_running_tyre
                + 2.0 * p.k_guide_tyre
                + p.k_stabilizing_tyre,
            damping: p.c_air_spring
                + p.c_oil_damper
                + 4.0 * p.c_running_tyre
                + 2.0 * p.c_guide_tyre
                + p.c_stabilizing_tyre,
            dynamic: p.dynamic,
        }
    }

    /// Natural frequency of the bogie on its lateral springs, rad/s.
    pub fn omega(&self) -> f64 {
        (self.stiffness / self.mass).sqrt()
    }

    /// Paper-mode ζ (Eq. 18), m/s², for a bump value `z` (m) and rate `z_dot` (m/s).
    pub fn zeta_paper(&self, z: f64, z_dot: f64) -> f64 {
        (self.stiffness * z + self.damping * z_dot) / self.mass
    }
}

/// The finger-plate geometry in the form the integrators evaluate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct FingerPlates<T> {
    /// L_b, m.
    pub beam_length: T,
    /// 1 / l_p, 1/m.
    pub inv_plate_length: T,
    /// e / 2, m.
    pub half_tolerance: T,
}

impl<T: Real> FingerPlates<T> {
    pub fn new(p: &TrackParams) -> Self {
        FingerPlates {
            beam_length: T::of(p.beam_length),
            inv_plate_length: T::of(1.0 / p.plate_length),
            half_tolerance: T::of(0.5 * p.tolerance),
        }
    }

    /// (Z_b in m, dZ_b/dx dimensionless) at `beam_cycles` = x / L_b.
    ///
    /// Branch-free: the bump is evaluated everywhere and masked outside the plates, so that
    /// instances in lockstep lanes do not diverge.
    #[inline(always)]
    pub fn bump(&self, beam_cycles: T) -> (T, T) {
        let joint = beam_cycles.round();
        let from_joint = (beam_cycles - joint) * self.beam_length; // m, signed
        let q = from_joint * self.inv_plate_length + T::of(0.5); // cycles of the bump
        let on_plate = T::and(
            (from_joint.abs() * self.inv_plate_length).lt(T::of(0.5)),
            joint.gt(T::of(0.5)),
        );
        let z = self.half_tolerance * (T::ONE - cos_cycles(q));
        let slope = self.half_tolerance
            * T::of(std::f64::consts::TAU)
            * self.inv_plate_length
            * sin_cycles(q);
        (
            T::select(on_plate, z, T::ZERO),
            T::select(on_plate, slope, T::ZERO),
        )
    }
}
