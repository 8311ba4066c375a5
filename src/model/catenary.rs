//! The rigid catenary (conductor rail) as an equivalent spring (docs/model.md §2, paper Eq. 12–13).
//!
//! K(x) = K0 (1 + λ cos(2π x / L)), maximal at a support (x = 0), and the penalty contact
//! F_c = K(x) · max(z_H − h, 0), h the contact face's irregularity at the contact point
//! ([`crate::model::irregularity`]; 0 on the paper's ideal line), formed once in
//! [`penalty_contact`] for every stepper.

use super::rail_fem::{stiffness_profile, FemError, FemOptions, RailSpec};
use crate::params::{CatenaryParams, StiffnessLaw};
use crate::real::{cos_cycles, Real};

/// The stiffness law of the rail along a span: Eq. 12's cosine with its Eq. 13 coefficients,
/// or (`catenary.profile = "fem"`) the cosine series of the FE profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Catenary {
    /// K0 = (K_max + K_min) / 2, mean stiffness, N/m.
    pub k0: f64,
    /// λ = (K_max − K_min) / (K_max + K_min), non-uniformity; for the FE profile its first
    /// cosine coefficient a_1.
    pub lambda: f64,
    /// [a_0, a_2, …, a_8] of the FE profile (zeros for the cosine law).
    pub profile: [f64; PROFILE_TERMS],
    /// How many of `profile` are used: 0 for the cosine law, [`PROFILE_TERMS`] for the FE one.
    pub profile_terms: usize,
    /// L, span, m.
    pub span: f64,
    /// K_max, N/m.
    pub k_max: f64,
}

impl Catenary {
    /// The law of `p` with `fe`, the FE stiffness of its physical rail (`None` without one):
    /// K_max and K_min are then the FE model's, and `catenary.profile = "fem"` takes its series.
    ///
    /// # Panics
    ///
    /// Without `fe`, if `p` does not give K_max and K_min ([`CatenaryParams::k_max`]): a
    /// checked parameter set gives them unless its rail is physical.
    /// A built model holds its own ([`crate::model::BuiltModel::catenary`]).
    pub fn with_rail(p: &CatenaryParams, fe: Option<&RailStiffness>) -> Self {
        let (k_max, k_min) = match fe {
            Some(fe) => (fe.k_max, fe.k_min),
            None => (
                p.k_max
                    .expect("K_max is given where the rail is not physical"),
                p.k_min
                    .expect("K_min is given where the rail is not physical"),
            ),
        };
        let cosine = Catenary {
            k0: 0.5 * (k_max + k_min),
            lambda: (k_max - k_min) / (k_max + k_min),
            profile: [0.0; PROFILE_TERMS],
            profile_terms: 0,
            span: p.span,
            k_max,
        };
        match (p.profile, fe) {
            (StiffnessLaw::Fem, Some(fe)) => Catenary {
                lambda: fe.first_harmonic,
                profile: fe.profile,
                profile_terms: PROFILE_TERMS,
                ..cosine
            },
            _ => cosine,
        }
    }

    /// K(x), N/m, at distance `x` (m) from a support.
    pub fn stiffness_at(&self, x: f64) -> f64 {
        self.k0 * (1.0 + self.variation(x / self.span))
    }

    /// (K − K0) / K0 at `span_cycles` = x / L.
    #[inline]
    pub fn variation(&self, span_cycles: f64) -> f64 {
        profile_variation(self.lambda, &self.profile, self.profile_terms, span_cycles)
    }

    /// The largest stiffness the collector meets, N/m (it bounds the stable time step).
    pub fn k_max(&self) -> f64 {
        self.k_max
    }
}

/// Terms of the FE stiffness profile beyond Eq. 12's first harmonic: the mean offset a_0 and
/// the harmonics a_2 … a_8 (`catenary.profile = "fem"`).
pub const PROFILE_TERMS: usize = 8;

/// The relative variation of K about K0 at `span_cycles` p = x / L: λ cos 2πp (Eq. 12), plus,
/// for the FE profile, a_0 + Σ_{m=2..8} a_m cos 2πmp with `profile` = [a_0, a_2, …, a_8].
///
/// The harmonics come from cos 2πp by the Chebyshev recurrence T_{m+1} = 2c T_m − T_{m−1}, so the
/// profile costs two multiply-adds a term and no table look-up (the lanes and the GPU stay
/// branch-free). With `terms` = 0 (the cosine law) the result is λ cos 2πp bit for bit.
#[inline(always)]
pub fn profile_variation<T: Real>(
    lambda: T,
    profile: &[T; PROFILE_TERMS],
    terms: usize,
    span_cycles: T,
) -> T {
    let c1 = cos_cycles(span_cycles);
    let first = lambda * c1;
    if terms == 0 {
        return first;
    }
    let two_c = c1 + c1;
    let (mut t_prev, mut t) = (T::ONE, c1);
    let mut extra = profile[0];
    for a in profile.iter().take(terms).skip(1) {
        let next = two_c * t - t_prev;
        t_prev = t;
        t = next;
        extra += *a * t;
    }
    first + extra
}

/// The cosine series of a sampled profile K(x) on [0, L] (samples equally spaced, both ends
/// included) relative to `k0`: (a_1, [a_0, a_2, …, a_8]) with K/K0 − 1 = a_0 + Σ a_m cos 2πmx/L.
///
/// The trapezoidal rule over one period is spectrally accurate for a periodic profile; the FE
/// profile is even about a support, so the sine terms vanish.
pub fn profile_series(k: &[f64], k0: f64) -> (f64, [f64; PROFILE_TERMS]) {
    let n = k.len() - 1; // the last sample repeats the first (x = L)
    let g: Vec<f64> = k[..n].iter().map(|k| k / k0 - 1.0).collect();
    let coefficient = |m: usize| -> f64 {
        let scale = if m == 0 { 1.0 } else { 2.0 } / n as f64;
        scale
            * g.iter()
                .enumerate()
                .map(|(j, g)| g * (std::f64::consts::TAU * (m * j) as f64 / n as f64).cos())
                .sum::<f64>()
    };
    let mut profile = [0.0; PROFILE_TERMS];
    profile[0] = coefficient(0);
    for (i, a) in profile.iter_mut().enumerate().skip(1) {
        *a = coefficient(i + 1);
    }
    (coefficient(1), profile)
}

/// What the finite-element model gives of a rail: its extremes and the cosine series of its
/// stiffness profile about K0 = (K_max + K_min)/2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RailStiffness {
    /// K_max (at a support) and K_min (at mid-span), N/m.
    pub k_max: f64,
    pub k_min: f64,
    /// a_1 and [a_0, a_2, …, a_8] of [`profile_series`].
    pub first_harmonic: f64,
    pub profile: [f64; PROFILE_TERMS],
}

/// The FE stiffness of `rail` ([`stiffness_profile`] with the default mesh): its extremes and
/// the cosine series of its profile. [`super::rails::RailBank::stiffness`] computes it once per
/// rail for the models built through the bank.
pub fn rail_stiffness(rail: &RailSpec) -> Result<RailStiffness, FemError> {
    let fe = stiffness_profile(rail, &FemOptions::default())?;
    let (first_harmonic, profile) = profile_series(&fe.k, fe.k0);
    Ok(RailStiffness {
        k_max: fe.k_max,
        k_min: fe.k_min,
        first_harmonic,
        profile,
    })
}

/// The penalty contact of the head, formed from its deviation u_H = z_H − z_H,s.
#[derive(Debug, Clone, Copy)]
pub struct Contact<T: Real> {
    /// F_c = K · max(z_H,s + u_H, 0), N.
    pub force: T,
    /// The spring's deflection max(z_H,s + u_H − h, 0) = F_c / K, m: the stiffness rail's
    /// displacement at the contact point.
    pub deflection: T,
    /// Whether the head touches the rail (per element).
    pub in_contact: T::Mask,
    /// F_s − F_c, N, written −variation · F_s − K u_H in contact so that it is exactly 0 at
    /// rest and f32 keeps its digits in the small vibration.
    pub excess: T,
}

/// The contact at relative stiffness variation `variation` = (K − K0)/K0, for a head at
/// deviation `u_head` (m) from its static penetration `z_head_static` = F_s / K0 (m), the
/// contact face `face` = h(x) (m, + away from the collector; exactly 0 on the ideal line) from
/// its design position: the penetration is z_H,s + u_H − h, the contact of the deviation
/// u_H − h ([`crate::model::irregularity`]).
#[inline(always)]
pub fn penalty_contact<T: Real>(
    k0: T,
    variation: T,
    z_head_static: T,
    static_force: T,
    u_head: T,
    face: T,
) -> Contact<T> {
    let u_head = u_head - face;
    let k = k0 + k0 * variation;
    let penetration = z_head_static + u_head;
    let in_contact = penetration.gt(T::ZERO);
    Contact {
        force: contact_force(k, penetration),
        deflection: positive_part(penetration),
        in_contact,
        excess: T::select(
            in_contact,
            -(variation * static_force) - k * u_head,
            static_force,
        ),
    }
}

/// Penalty contact force F_c = K · max(penetration, 0), N. Zero is a loss of contact.
///
/// A NaN penetration (a state that has stopped being finite) gives a NaN force, not 0: the
/// statistics of that step become non-finite and the instance is `diverged`, rather than the
/// step being counted as a loss of contact (`tests/it/hardening.rs`).
#[inline(always)]
pub fn contact_force<T: Real>(stiffness: T, penetration: T) -> T {
    stiffness * positive_part(penetration)
}

/// max(x, 0) that keeps a NaN (IEEE `max` and the SIMD max instructions drop it).
#[inline(always)]
pub fn positive_part<T: Real>(x: T) -> T {
    T::select(x.lt(T::ZERO), T::ZERO, x)
}
