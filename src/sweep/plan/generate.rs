//! Instance i's model from its swept values, by one of two routes that give the same
//! [`BuiltModel`] (both build through the plan's [`RailBank`], so that instances on one rail
//! share it):
//!
//! - the builder's (the reference): the base [`ParamsBuilder`] with every axis value set, built
//!   and checked by [`crate::model::validated`], tens of microseconds;
//! - the typed one: instance 0's assembled parameters with the values written into their
//!   fields ([`set_field`]), then [`Params::check_keys`] and [`crate::model::build_in`], well under
//!   a microsecond. It is taken where every axis is a plain key of the table
//!   ([`ParamsBuilder::is_plain_key`]); any fault on it is reported through the builder's route,
//!   so a message is the same whichever route found it.

use super::super::SweepError;
use crate::model::{BuiltModel, RailBank};
use crate::params::fields::set_field;
use crate::params::{Params, ParamsBuilder};
use std::path::PathBuf;
use std::sync::Arc;

/// One swept key: its dotted name and where the sweep file sets it (for messages).
#[derive(Debug, Clone)]
pub(super) struct AxisKey {
    pub key: String,
    pub origin: String,
}

/// Makes an instance's parameters from its values ([`Generator::params`]).
#[derive(Debug, Clone)]
pub(super) struct Generator {
    /// The sweep file, for messages.
    pub file: PathBuf,
    /// The base: file, shortcuts and `[set]`, no axes.
    pub base: ParamsBuilder,
    pub axes: Vec<AxisKey>,
    /// Whether the nonlinear model runs (its needs are checked per instance), and the line of
    /// `models` that asks for it.
    pub nonlinear: Option<Option<usize>>,
    /// The typed route's starting point (instance 0 assembled, unchecked); `None`: every
    /// instance takes the builder's route.
    pub template: Option<Params>,
    /// The rails built for the plan's instances, shared by key.
    pub rails: Arc<RailBank>,
}

impl Generator {
    /// A generator that takes the typed route where it may: every axis a plain key of
    /// instance 0's table, and that table assembles.
    pub fn new(
        file: PathBuf,
        base: ParamsBuilder,
        axes: Vec<AxisKey>,
        nonlinear: Option<Option<usize>>,
        first: &[toml::Value],
    ) -> Generator {
        let mut g = Generator {
            file,
            base,
            axes,
            nonlinear,
            template: None,
            rails: Arc::new(RailBank::new()),
        };
        if let Ok(b) = g.builder(first) {
            if g.axes.iter().all(|a| b.is_plain_key(&a.key)) {
                g.template = b.assemble().ok();
            }
        }
        g
    }

    pub fn is_typed(&self) -> bool {
        self.template.is_some()
    }

    /// Instance `id`'s model from its swept `values` (in axis order).
    pub fn model(&self, id: u64, values: &[toml::Value]) -> Result<BuiltModel, SweepError> {
        if let Some(p) = self.template.as_ref().and_then(|t| self.typed(t, values)) {
            return Ok(p);
        }
        self.model_by_builder(id, values)
    }

    /// The typed route; `None` at any fault (the builder's route then names it).
    fn typed(&self, template: &Params, values: &[toml::Value]) -> Option<BuiltModel> {
        let mut p = template.clone();
        for (axis, v) in self.axes.iter().zip(values) {
            if !set_field(&mut p, &axis.key, v) {
                return None;
            }
        }
        p.check_keys().ok()?;
        let built = crate::model::build_in(&p, &self.rails).ok()?;
        if self.nonlinear.is_some() {
            crate::model::build::check_nonlinear(&built).ok()?;
        }
        Some(built)
    }

    /// The base builder with `values` set.
    fn builder(&self, values: &[toml::Value]) -> Result<ParamsBuilder, SweepError> {
        let mut b = self.base.clone();
        for (axis, v) in self.axes.iter().zip(values) {
            b.set(&axis.key, v.clone(), &axis.origin)?;
        }
        Ok(b)
    }

    /// The builder's route, and every message.
    pub fn model_by_builder(
        &self,
        id: u64,
        values: &[toml::Value],
    ) -> Result<BuiltModel, SweepError> {
        let b = self.builder(values)?;
        let params =
            crate::model::validated_in(&b, &self.rails).map_err(|source| SweepError::Instance {
                file: self.file.clone(),
                id,
                values: self
                    .axes
                    .iter()
                    .zip(values)
                    .map(|(a, v)| format!("{} = {v}", a.key))
                    .collect::<Vec<_>>()
                    .join(", "),
                source: Box::new(source),
            })?;
        if let Some(line) = self.nonlinear {
            crate::model::build::check_nonlinear(&params).map_err(|e| SweepError::Invalid {
                file: self.file.clone(),
                line,
                key: "models".into(),
                value: "\"nonlinear\"".into(),
                reason: format!("instance {id}: {e}"),
            })?;
        }
        Ok(params)
    }
}
