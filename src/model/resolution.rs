//! The numerical resolution of a dynamic-rail run (docs/model.md §6, "Numerical resolution"):
//! how many rail modes it keeps by default, and when its modes or its mesh are too coarse for the
//! band the run excites and measures. `pantosweep converge` measures what these rules estimate.
//!
//! # The band
//!
//! A run's band f_b \[Hz\] is the larger of the low-pass cut-off (`simulation.lowpass_hz`, 0 when
//! off) and the collector's highest mode in contact with the rail ([`super::modes::collector_modes_hz`]): the
//! statistics see the force up to the cut-off, and the collector's modes are what the contact
//! excites whatever the filter.
//!
//! # The rules
//!
//! - **Modes.** Without `catenary.modes` the rail keeps every mode up to [`MODES_BAND_FACTOR`] ×
//!   f_b, the count rounded up to a multiple of [`MODES_ROUNDING`] (so that a sweep of collectors
//!   shares few distinct rails: each is one FE reduction) and at most the FE model's free dofs.
//!   The factor is large because the retained modes also carry the rail's *static* compliance
//!   at the moving contact, which converges slowly with the count (the dropped modes' share,
//!   Σ φ_j(x)² / ω_j², falls off as 1/ω²).
//! - **Warning, modes.** A run whose highest retained mode lies below [`MODES_WARN_FACTOR`] × f_b
//!   (and that does not keep every mode) is warned about: on the shipped metro rail the error of
//!   σ falls off roughly as f_top^−1.5 (6 % at 2.4 f_b, 0.7 % at 10 f_b) and crosses 1 % near
//!   8 f_b.
//! - **Warning, mesh.** Elements longer than [`MESH_WARN_FACTOR`] × the bending wavelength
//!   λ = 2π (EI / (ρA ω²))^¼ (the free beam's flexural wave, brackets and joints left out) at
//!   f = min(f_top, [`MODES_BAND_FACTOR`] × f_b), the highest frequency the run resolves, cannot
//!   follow the mode shapes it relies on; such a run is warned about, with the
//!   `elements_per_span` that resolves them. (Modes kept above 10 f_b, e.g. for the impacts of a
//!   loss of contact, carry static compliance more than shape.)

use super::modes::collector_modes_hz;
use super::rail_dynamic::{DynamicRailError, DynamicRailSpec};
use super::{BuiltModel, RailBank};
use crate::params::Params;

/// The default keeps the rail modes up to this multiple of the band.
pub const MODES_BAND_FACTOR: f64 = 10.0;

/// The default mode count is rounded up to a multiple of this.
pub const MODES_ROUNDING: usize = 10;

/// A run whose highest retained rail mode is below this multiple of the band is warned about.
pub const MODES_WARN_FACTOR: f64 = 8.0;

/// A run whose elements are longer than this fraction of the bending wavelength at the highest
/// frequency it resolves is warned about (one element per half wave).
pub const MESH_WARN_FACTOR: f64 = 0.5;

/// The run's band f_b, Hz (the module doc): max(low-pass cut-off, the collector's highest mode
/// against the rail's mean stiffness `k0`, N/m).
pub fn band_hz(p: &Params, k0: f64) -> f64 {
    collector_modes_hz(p, k0)
        .into_iter()
        .filter(|f| f.is_finite())
        .fold(p.simulation.lowpass_hz.max(0.0), f64::max)
}

/// The default number of rail modes of `p`'s dynamic rail (the module doc), whatever
/// `catenary.modes` says: the modes up to [`MODES_BAND_FACTOR`] × [`band_hz`], rounded up to a
/// multiple of [`MODES_ROUNDING`], between 1 and the free dofs. `p` needs its rail's keys (the
/// mode count aside); `k0` is its rail's mean stiffness, N/m; the count is kept in `bank`.
pub fn default_modes(p: &Params, k0: f64, bank: &RailBank) -> Result<usize, DefaultModesError> {
    let mut c = p.catenary.clone();
    c.modes = Some(1);
    let spec = DynamicRailSpec::of(&c).map_err(DefaultModesError::Missing)?;
    let below = bank
        .modes_at_or_below_hz(&spec, MODES_BAND_FACTOR * band_hz(p, k0))
        .map_err(DefaultModesError::Rail)?;
    Ok(rounded_count(below, spec.free_dofs()))
}

/// `below` modes rounded up to a multiple of [`MODES_ROUNDING`], between 1 and `dofs`.
fn rounded_count(below: usize, dofs: usize) -> usize {
    below
        .div_ceil(MODES_ROUNDING)
        .saturating_mul(MODES_ROUNDING)
        .clamp(1, dofs)
}

/// Why [`default_modes`] could not count.
#[derive(Debug, Clone, PartialEq)]
pub enum DefaultModesError {
    /// A key the dynamic rail needs (its name).
    Missing(&'static str),
    /// The rail's FE model is not valid.
    Rail(DynamicRailError),
}

/// A numerical choice of a run that is too coarse for its band (the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct ResolutionWarning {
    /// The key to raise: `catenary.modes` or `catenary.elements_per_span`.
    pub key: &'static str,
    /// What is wrong and what to do, one line.
    pub message: String,
}

/// The [`ResolutionWarning`]s of `model` (none off the dynamic rail).
pub fn warnings(model: &BuiltModel) -> Vec<ResolutionWarning> {
    let Some(rail) = model.dynamic_rail() else {
        return Vec::new();
    };
    let spec = *rail.spec();
    let band = band_hz(model, model.catenary().k0);
    let mut out = Vec::new();
    let top = rail.omegas().last().copied().unwrap_or(0.0) / std::f64::consts::TAU;
    if rail.modes() < spec.free_dofs() && top < MODES_WARN_FACTOR * band {
        out.push(ResolutionWarning {
            key: "catenary.modes",
            message: format!(
                "catenary.modes = {}: the highest retained rail mode, {top:.1} Hz, is below \
                 {MODES_WARN_FACTOR} × the run's band of {band:.1} Hz (the low-pass cut-off or \
                 the collector's highest mode); the statistics may be off by several %. Raise \
                 it, or leave it out (the default keeps the modes up to {MODES_BAND_FACTOR} × \
                 the band), and check with `pantosweep converge`",
                rail.modes()
            ),
        });
    }
    let h = rail.element_length();
    let resolved = top.min(MODES_BAND_FACTOR * band);
    let omega = std::f64::consts::TAU * resolved;
    let wavelength =
        std::f64::consts::TAU * (spec.ei / (spec.mass_per_m * omega * omega)).powf(0.25);
    if h > MESH_WARN_FACTOR * wavelength {
        let needed = (spec.span / (MESH_WARN_FACTOR * wavelength)).ceil();
        out.push(ResolutionWarning {
            key: "catenary.elements_per_span",
            message: format!(
                "catenary.elements_per_span = {}: the {h:.3} m elements are longer than half \
                 the rail's {wavelength:.3} m bending wavelength at {resolved:.1} Hz (the \
                 highest frequency the run resolves), whose mode shapes they cannot follow; use \
                 at least {needed} elements per span and check with `pantosweep converge`",
                spec.elements_per_span
            ),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_count_rounds_up_to_whole_tens_within_the_dofs() {
        assert_eq!(rounded_count(0, 95), 1);
        assert_eq!(rounded_count(10, 95), 10);
        assert_eq!(rounded_count(11, 95), 20);
        assert_eq!(rounded_count(91, 95), 95);
        assert_eq!(rounded_count(usize::MAX, 95), 95);
    }
}
