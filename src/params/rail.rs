//! The physical rail of `[catenary]` (`ei`, `k_support`, optionally `mass_per_m`, `m_support`)
//! as a value. Its finite-element stiffness is computed by [`crate::model::rail_fem`] when the
//! model is built ([`crate::model::build()`]).

use serde::{Deserialize, Serialize};

/// Physical description of a conductor rail on its brackets. SI units.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
pub struct RailSpec {
    /// Bending stiffness `EI` of the rail (profile + contact strip) about the axis about which the
    /// contact force bends it, N·m². Must be positive and finite.
    pub ei: f64,
    /// Mass per unit length of rail plus contact strip, kg/m. Does not enter the static stiffness;
    /// used for the rail's lowest natural frequency
    /// ([`crate::model::rail_fem::first_span_frequency_hz`]) and carried for the dynamic
    /// extension. Must be finite and ≥ 0.
    pub mass_per_m: f64,
    /// Support (insulator bracket) spacing `L`, m. Must be positive and finite.
    pub span: f64,
    /// Lateral stiffness of one bracket/insulator in the direction of the contact force, N/m.
    /// Must be positive; `f64::INFINITY` means a rigid support.
    pub k_support: f64,
    /// Lumped mass of one bracket/insulator moving with the rail at the support, kg. Does not
    /// enter the static stiffness; used for the rail's lowest natural frequency and carried for
    /// the dynamic extension. Must be finite and ≥ 0.
    pub m_support: f64,
}
