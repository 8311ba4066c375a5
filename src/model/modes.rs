//! The coupled modes of a linear collector in contact with the rail.

use super::catenary::Catenary;
use super::chain::ChainSpec;
use super::pantograph::LinearPantograph;
use crate::params::{CollectorModel, Params, RailModel};

/// Modal frequencies of the collector in contact, Hz: the 2-DOF's or the chain's
/// ([`ChainSpec::modes_hz`]) against K0; on the dynamic rail, the chain's against K0 (the FE
/// rail's mean point stiffness) in series with the contact stiffness k_c (the rail's own modes
/// are not in the list).
pub fn modes_hz(p: &Params) -> Vec<f64> {
    let k0 = Catenary::new(&p.catenary).k0;
    match (p.catenary.model, p.pantograph.model) {
        (RailModel::Stiffness, CollectorModel::TwoMass) => {
            LinearPantograph::new(&p.pantograph).modes_hz(k0).to_vec()
        }
        (RailModel::Stiffness, CollectorModel::Chain) => ChainSpec::of(&p.pantograph).modes_hz(k0),
        (RailModel::Dynamic, _) => {
            let kc = p.catenary.contact_stiffness.unwrap_or(f64::INFINITY);
            ChainSpec::of(&p.pantograph).modes_hz(1.0 / (1.0 / k0 + 1.0 / kc))
        }
    }
}
