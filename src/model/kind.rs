//! Which stepper runs a parameter set: the one match on its collector and rail models.

use crate::params::{CollectorModel, Params, RailModel};

/// Which stepper runs an instance of the linear model, from its `pantograph.model` and
/// `catenary.model`: the one place where the pair is matched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StepperKind {
    /// The 2-DOF collector on the stiffness rail (`integrate::explicit`): CPU lanes and GPU.
    TwoMass,
    /// The chain collector on the stiffness rail (`integrate::chain`): CPU lanes and GPU.
    Chain,
    /// Any collector on the dynamic rail (`integrate::coupled`): CPU in f64, one instance per
    /// task; GPU in f32 or f64.
    Coupled,
}

impl StepperKind {
    /// The kind of `p`.
    pub fn of(p: &Params) -> Self {
        match (p.catenary.model, p.pantograph.model) {
            (RailModel::Dynamic, _) => StepperKind::Coupled,
            (RailModel::Stiffness, CollectorModel::Chain) => StepperKind::Chain,
            (RailModel::Stiffness, CollectorModel::TwoMass) => StepperKind::TwoMass,
        }
    }
}
