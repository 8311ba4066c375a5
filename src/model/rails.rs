//! Built rails, shared by key between the parameter sets that run on them.
//!
//! A rail's finite-element work is the costly part of building a model: the static stiffness
//! profile of a physical rail ([`rail_fem`](super::rail_fem)), the modal reduction of a dynamic
//! rail ([`DynamicRail`]), and the eigenvalue count behind a dynamic rail's default mode count.
//! A sweep builds thousands of parameter sets on a handful of rails, so whoever builds many of
//! them holds one [`RailBank`] and builds them all through it
//! ([`build_in`](super::build::build_in)): each distinct rail is computed once, keyed by the bits
//! of every value it depends on, and shared ([`Arc`]) by the models built on it. There is no
//! process-wide cache: a bank lives as long as its owner (a sweep plan, whose hunts build
//! through it, a fit, a convergence study) and no longer.

use super::catenary::{rail_stiffness, RailStiffness};
use super::rail_dynamic::{DynamicRail, DynamicRailError, DynamicRailSpec};
use super::rail_fem::{FemError, RailSpec};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// The rails built so far, by key; `Sync`, so that the instances of a batch can be built in
/// parallel through one bank. A rail is computed outside the lock (a reduction can take
/// seconds), so two threads that ask for the same new rail at once may both compute it; the
/// first stored is kept and both get it.
#[derive(Debug, Default)]
pub struct RailBank {
    banked: Mutex<Banked>,
}

/// The bits of every value a physical rail's FE stiffness depends on.
fn stiffness_key(rail: &RailSpec) -> [u64; 5] {
    [
        rail.ei,
        rail.mass_per_m,
        rail.span,
        rail.k_support,
        rail.m_support,
    ]
    .map(f64::to_bits)
}

#[derive(Debug, Default)]
struct Banked {
    stiffness: HashMap<[u64; 5], RailStiffness>,
    dynamic: HashMap<[u64; 14], Arc<DynamicRail>>,
    mode_counts: HashMap<([u64; 14], u64), usize>,
}

impl RailBank {
    /// An empty bank.
    pub fn new() -> Self {
        Self::default()
    }

    /// The FE stiffness of the physical rail `rail` ([`rail_stiffness`]).
    pub fn stiffness(&self, rail: &RailSpec) -> Result<RailStiffness, FemError> {
        let key = stiffness_key(rail);
        if let Some(hit) = self.lock().stiffness.get(&key) {
            return Ok(*hit);
        }
        let stiffness = rail_stiffness(rail)?;
        Ok(*self.lock().stiffness.entry(key).or_insert(stiffness))
    }

    /// The dynamic rail of `spec`, reduced to `spec.modes` modes ([`DynamicRail::new`]).
    pub fn dynamic(&self, spec: &DynamicRailSpec) -> Result<Arc<DynamicRail>, DynamicRailError> {
        let key = spec.key();
        if let Some(hit) = self.lock().dynamic.get(&key) {
            return Ok(Arc::clone(hit));
        }
        let rail = Arc::new(DynamicRail::new(spec)?);
        Ok(Arc::clone(self.lock().dynamic.entry(key).or_insert(rail)))
    }

    /// How many modes of `spec`'s rail, unreduced (its mode count aside), lie at or below
    /// `hz` ([`super::rail_dynamic::modes_at_or_below_hz`]).
    pub fn modes_at_or_below_hz(
        &self,
        spec: &DynamicRailSpec,
        hz: f64,
    ) -> Result<usize, DynamicRailError> {
        let key = (DynamicRailSpec { modes: 1, ..*spec }.key(), hz.to_bits());
        if let Some(&hit) = self.lock().mode_counts.get(&key) {
            return Ok(hit);
        }
        let count = super::rail_dynamic::modes_at_or_below_hz(spec, hz)?;
        Ok(*self.lock().mode_counts.entry(key).or_insert(count))
    }

    /// Keeps the rails `model` was built on, for the models built through this bank after it.
    pub fn keep(&self, model: &super::BuiltModel) {
        let mut banked = self.lock();
        if let (Some(spec), Some(fe)) = (model.catenary.rail(), model.rail_stiffness()) {
            banked.stiffness.insert(stiffness_key(&spec), *fe);
        }
        if let Some(rail) = model.dynamic_rail() {
            banked.dynamic.insert(rail.spec().key(), Arc::clone(rail));
        }
    }

    /// How many distinct dynamic rails the bank holds.
    pub fn dynamic_rails(&self) -> usize {
        self.lock().dynamic.len()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Banked> {
        // A panic while the lock was held cannot leave a map half written (each insert is one
        // call), so a poisoned lock's maps are still sound.
        self.banked.lock().unwrap_or_else(|e| e.into_inner())
    }
}
