//! The contact face's irregularity h(x) (docs/model.md §7): how far the face sits from its design
//! position at the contact point x along the line, + away from the collector, m.
//!
//! Three sources add up, each an option that is off by default (the paper's ideal line):
//!
//! - **wave wear** (`catenary.wear_depth` d, `catenary.wear_wavelength` λ_w):
//!   h_w(x) = d/2 · (1 − cos(2π x / λ_w));
//! - **a measured profile** (`catenary.profile_file`), linearly interpolated between its points
//!   ([`HeightProfile`]);
//! - **bracket installation heights** (`catenary.bracket_height_std` σ_b,
//!   `catenary.irregularity_seed`): bracket j (at x = j L) sits at a height h_j drawn from
//!   N(0, σ_b²) by a ChaCha8 generator seeded with the seed ([`bracket_heights`]). On the
//!   stiffness rail the face follows them linearly between brackets (a height profile through
//!   the brackets); on the dynamic rail the brackets are displaced and the rail's static shape
//!   follows through its FE model ([`crate::model::rail_dynamic::DynamicRail::bracket_shape`]),
//!   so they are not part of [`ContactFace`] there.
//!
//! The collector is at x = 0 at t = 0, and the face is evaluated at x_n = n V Δt in f64.

use crate::params::profile::HeightProfile;
use crate::params::{Params, RailModel};
use crate::stats::window::{span_window, WindowSpec};
use rand_chacha::rand_core::SeedableRng;
use rand_distr::Distribution;
use std::sync::Arc;

/// The irregular contact face of one instance (every source but the dynamic rail's brackets).
#[derive(Debug, Clone, PartialEq)]
pub struct ContactFace {
    /// d/2 of the wave wear, m (0: no wear).
    half_wear: f64,
    /// λ_w, m.
    wear_wavelength: f64,
    /// The measured profile.
    profile: Option<Arc<HeightProfile>>,
    /// The stiffness rail's bracket heights, m, bracket j at x = j · `span`.
    brackets: Vec<f64>,
    /// L, m.
    span: f64,
}

/// Where a run reads its face: the segment of the profile last used (the contact point moves
/// forward only).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FaceCursor(usize);

impl ContactFace {
    /// The face of `p`, `None` for the ideal line (no wear, no profile, and no bracket heights
    /// on the stiffness rail). `p` must have passed [`crate::model::build()`], which read the
    /// profile and checked that it covers the run. The stiffness rail's brackets are drawn over
    /// the run's length, [`run_length`].
    pub fn of(p: &Params) -> Option<Self> {
        let c = &p.catenary;
        let brackets = if c.model == RailModel::Stiffness && c.bracket_height_std > 0.0 {
            let count = (run_length(p) / c.span).floor() as usize + 2;
            bracket_heights(c.bracket_height_std, c.irregularity_seed, count)
        } else {
            Vec::new()
        };
        let face = ContactFace {
            half_wear: 0.5 * c.wear_depth,
            wear_wavelength: c.wear_wavelength.unwrap_or(f64::INFINITY),
            profile: c.profile_data.clone(),
            brackets,
            span: c.span,
        };
        (face.half_wear > 0.0 || face.profile.is_some() || !face.brackets.is_empty())
            .then_some(face)
    }

    /// d/2 of the wave wear, m (0: no wear).
    pub fn half_wear(&self) -> f64 {
        self.half_wear
    }

    /// λ_w, m (∞ without wear).
    pub fn wear_wavelength(&self) -> f64 {
        self.wear_wavelength
    }

    /// The measured profile, if any.
    pub fn profile(&self) -> Option<&Arc<HeightProfile>> {
        self.profile.as_ref()
    }

    /// The stiffness rail's bracket heights, m, bracket j at x = j L (empty: none).
    pub fn bracket_heights(&self) -> &[f64] {
        &self.brackets
    }

    /// L, m: the brackets' pitch.
    pub fn span(&self) -> f64 {
        self.span
    }

    /// h(x) \[m\] at the contact point `x` \[m\] (+ away from the collector).
    #[inline]
    pub fn height_at(&self, x: f64, cursor: &mut FaceCursor) -> f64 {
        let mut h = 0.0;
        if self.half_wear > 0.0 {
            h += self.half_wear * (1.0 - (std::f64::consts::TAU * x / self.wear_wavelength).cos());
        }
        if let Some(profile) = &self.profile {
            h += profile.height_at(x, &mut cursor.0);
        }
        if !self.brackets.is_empty() {
            let s = (x / self.span).max(0.0);
            let j = (s as usize).min(self.brackets.len() - 2);
            let t = s - j as f64;
            h += self.brackets[j] + t * (self.brackets[j + 1] - self.brackets[j]);
        }
        h
    }
}

/// How far the contact point travels in a run, m: n_last V Δt, n_last the last step simulated
/// (the statistics window's last step; 0 for a window that [`crate::model::build()`] rejects).
pub fn run_length(p: &Params) -> f64 {
    let last = span_window(&WindowSpec::of(p)).map_or(0, |w| w.last);
    last as f64 * p.simulation.speed_mps() * p.simulation.dt
}

/// The installation heights of `count` brackets, m: bracket j's is the j-th draw of N(0, σ²)
/// (σ = `std`) from a ChaCha8 generator seeded with `seed`, so a seed gives the same brackets
/// on every machine, in every engine and on both rail models, and a longer line extends a
/// shorter one's brackets. (ChaCha8's stream is fixed; the normal sampler is rand_distr's, at
/// the version `Cargo.lock` pins: a new major version of it may draw other heights.)
pub fn bracket_heights(std: f64, seed: u32, count: usize) -> Vec<f64> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(u64::from(seed));
    (0..count)
        .map(|_| {
            let z: f64 = rand_distr::StandardNormal.sample(&mut rng);
            std * z
        })
        .collect()
}
