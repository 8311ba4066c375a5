//! The coupled modes of a linear collector in contact with the rail.

use super::chain::ChainSpec;
use super::kind::StepperKind;
use super::pantograph::LinearPantograph;
use crate::params::Params;

/// Modal frequencies of `p`'s collector in contact with a rail of mean stiffness `k0` (N/m),
/// Hz: the 2-DOF's or the chain's ([`ChainSpec::modes_hz`]) against K0; on the dynamic rail, the
/// chain's against K0 (the FE rail's mean point stiffness) in series with the contact stiffness
/// k_c (the rail's own modes are not in the list).
pub fn collector_modes_hz(p: &Params, k0: f64) -> Vec<f64> {
    match StepperKind::of(p) {
        StepperKind::TwoMass => LinearPantograph::new(&p.pantograph).modes_hz(k0).to_vec(),
        StepperKind::Chain => ChainSpec::of(&p.pantograph).modes_hz(k0),
        StepperKind::Coupled => {
            let kc = p.catenary.contact_stiffness.unwrap_or(f64::INFINITY);
            ChainSpec::of(&p.pantograph).modes_hz(1.0 / (1.0 / k0 + 1.0 / kc))
        }
    }
}

/// One undamped mode of the collector coupled to the dynamic rail ([`coupled_modes`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoupledMode {
    /// Its frequency, Hz.
    pub hz: f64,
    /// The share of its kinetic energy in the collector's masses (0 … 1): near 1 for a
    /// collector mode the rail barely joins, near 0 for a mode of the rail alone.
    pub collector_share: f64,
}

/// The undamped modes of a chain collector coupled to the dynamic rail with the contact at `x`
/// \[m\] (docs/model.md §6), ascending: the chain's masses and the rail's retained modes as one
/// system, joined by the contact spring k_c in series with the element's bubble compliance
/// b(x), in contact. With the collector's deviations u and the modal coordinates q, the
/// contact's energy is ½ k (u_1 − φ(x)ᵀ q)², k = k_c / (1 + k_c b(x)), so
///
/// ```text
/// M = diag(m_1 … m_n, 1 … 1),   K = diag(K_chain, ω_1² … ω_m²) + k v vᵀ,   v = (e_1, −φ(x))
/// ```
///
/// solved in the symmetric form M^{-1/2} K M^{-1/2}. The frozen contact point makes these the
/// modes of the system at one position; the rail's modes change along a span.
pub fn coupled_modes(
    chain: &ChainSpec,
    rail: &super::rail_dynamic::DynamicRail,
    contact_stiffness: f64,
    x: f64,
) -> Vec<CoupledMode> {
    use nalgebra::{DMatrix, SymmetricEigen};
    let (n, m) = (chain.len(), rail.modes());
    let mut phi = vec![0.0; m];
    rail.deflection_weights(x, &mut phi);
    let k = contact_stiffness / (1.0 + contact_stiffness * rail.bubble_compliance(x));
    let mut v = vec![0.0; n + m];
    v[0] = 1.0;
    for (j, p) in phi.iter().enumerate() {
        v[n + j] = -p;
    }
    let k_chain = chain.stiffness_matrix(0.0);
    let inv_sqrt: Vec<f64> = chain
        .masses
        .iter()
        .map(|mass| 1.0 / mass.sqrt())
        .chain(std::iter::repeat_n(1.0, m))
        .collect();
    let a = DMatrix::from_fn(n + m, n + m, |i, j| {
        let structural = match (i < n, j < n) {
            (true, true) => k_chain[(i, j)],
            (false, false) if i == j => rail.omegas()[i - n].powi(2),
            _ => 0.0,
        };
        inv_sqrt[i] * (structural + k * v[i] * v[j]) * inv_sqrt[j]
    });
    let eig = SymmetricEigen::new(a);
    let mut modes: Vec<CoupledMode> = (0..n + m)
        .map(|j| {
            // In M^{1/2} coordinates the unit eigenvector's squares are the energy shares.
            let column = eig.eigenvectors.column(j);
            CoupledMode {
                hz: eig.eigenvalues[j].max(0.0).sqrt() / std::f64::consts::TAU,
                collector_share: column.iter().take(n).map(|y| y * y).sum(),
            }
        })
        .collect();
    modes.sort_by(|a, b| a.hz.total_cmp(&b.hz));
    modes
}
