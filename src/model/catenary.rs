//! The rigid catenary (conductor rail) as an equivalent spring (MODEL.md, Eq. 12–13).
//!
//! K(x) = K0 (1 + λ cos(2π x / L)), maximal at a support (x = 0), and the penalty contact
//! F_c = K(x) · max(z_H − w, 0); in paper mode w = 0.

use super::real::{cos_cycles, Real};
use crate::params::CatenaryParams;

/// The cosine stiffness law of Eq. 12 with its Eq. 13 coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Catenary {
    /// K0 = (K_max + K_min) / 2, mean stiffness, N/m.
    pub k0: f64,
    /// λ = (K_max − K_min) / (K_max + K_min), non-uniformity, dimensionless.
    pub lambda: f64,
    /// L, span, m.
    pub span: f64,
}

impl Catenary {
    pub fn new(p: &CatenaryParams) -> Self {
        Catenary {
            k0: 0.5 * (p.k_max + p.k_min),
            lambda: (p.k_max - p.k_min) / (p.k_max + p.k_min),
            span: p.span,
        }
    }

    /// K(x), N/m, at distance `x` (m) from a support.
    pub fn stiffness_at(&self, x: f64) -> f64 {
        stiffness(self.k0, self.lambda, x / self.span)
    }

    /// The largest stiffness the collector meets, N/m (it bounds the stable time step).
    pub fn k_max(&self) -> f64 {
        self.k0 * (1.0 + self.lambda)
    }
}

/// K = K0 (1 + λ cos 2π p) at `span_cycles` p = x / L.
#[inline(always)]
pub fn stiffness<T: Real>(k0: T, lambda: T, span_cycles: T) -> T {
    k0 * (T::ONE + stiffness_variation(lambda, span_cycles))
}

/// The relative variation λ cos 2π p of K about K0 at `span_cycles` p = x / L.
#[inline(always)]
pub fn stiffness_variation<T: Real>(lambda: T, span_cycles: T) -> T {
    lambda * cos_cycles(span_cycles)
}

/// Penalty contact force F_c = K · max(penetration, 0), N. Zero is a loss of contact.
#[inline(always)]
pub fn contact_force<T: Real>(stiffness: T, penetration: T) -> T {
    stiffness * penetration.max(T::ZERO)
}
