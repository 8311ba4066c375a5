//! The models the GPU runs: each one's kernel source and what a batch uploads for it (its
//! coefficient structs, the size of its state, and the tables its instances share: the dynamic
//! rails' and the contact faces').
//!
//! Adding a model to the GPU means a [`Kernel`] variant, its `shaders/*.wgsl` (the four hooks
//! of `shaders/common.wgsl`) and its arm in [`ModelData::new`]; the batch runner, the chunk
//! loop and the statistics are the same for all.

use super::layout::{buffer_bytes, reals_to_bytes, Face};
use crate::engine::{Precision, StepperKind};
use crate::error::SimError;
use crate::integrate::chain::{ChainCoefficients, ChainConstants, ChainState};
use crate::integrate::coupled::{CoupledConstants, CoupledStepper, RailRef};
use crate::integrate::explicit::{LinearCoefficients, LinearState};
use crate::model::irregularity::ContactFace;
use crate::model::BuiltModel;
use std::collections::HashMap;

/// The code every kernel shares: the chunk loop, the statistics, the low-pass, the excitation.
pub const COMMON_WGSL: &str = include_str!("../../../shaders/common.wgsl");

/// A rail's identity in a batch: its spec's bits and the time step's (one table per pair).
pub type RailKey = ([u64; 14], u64);

/// A shared table's identity in a batch (what [`ModelData::new`] writes once however many
/// instances use it).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TableKey {
    /// A dynamic rail's tables.
    Rail(RailKey),
    /// The dynamic rail's displacement by its brackets' heights: the rail, σ_b's bits, the seed.
    BracketShape(RailKey, u64, u32),
    /// A measured profile, by its digest.
    Profile(String),
    /// The stiffness rail's bracket heights: σ_b's bits, the seed, the count.
    BracketHeights(u64, u32, usize),
}

/// A model's kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kernel {
    /// The 2-DOF collector on the stiffness rail (`shaders/linear.wgsl`).
    Linear,
    /// The chain collector on the stiffness rail (`shaders/chain.wgsl`).
    Chain,
    /// Any collector on the dynamic rail (`shaders/coupled.wgsl`).
    Coupled,
}

impl Kernel {
    /// Every kernel, in the order the engine builds their pipelines.
    pub const ALL: [Kernel; 3] = [Kernel::Linear, Kernel::Chain, Kernel::Coupled];

    /// The kernel that runs instances of `kind`.
    pub fn of(kind: StepperKind) -> Self {
        match kind {
            StepperKind::TwoMass => Kernel::Linear,
            StepperKind::Chain => Kernel::Chain,
            StepperKind::Coupled => Kernel::Coupled,
        }
    }

    /// The model's shader file, relative to the crate.
    pub fn file(self) -> &'static str {
        match self {
            Kernel::Linear => "shaders/linear.wgsl",
            Kernel::Chain => "shaders/chain.wgsl",
            Kernel::Coupled => "shaders/coupled.wgsl",
        }
    }

    /// Reals of one instance's coefficient struct (the `instances` buffer's element).
    pub fn instance_reals(self) -> u64 {
        let bytes = match self {
            Kernel::Linear => std::mem::size_of::<LinearCoefficients<f64>>(),
            Kernel::Chain => std::mem::size_of::<ChainConstants<f64>>(),
            Kernel::Coupled => std::mem::size_of::<CoupledConstants<f64>>(),
        };
        (bytes / std::mem::size_of::<f64>()) as u64
    }

    /// Reals of state per instance in a batch of `params` (the coupled model's grows with the
    /// most modes of any rail in the batch).
    pub fn state_reals<'a>(self, params: impl IntoIterator<Item = &'a BuiltModel>) -> u64 {
        let reals = |bytes: usize| (bytes / std::mem::size_of::<f64>()) as u64;
        match self {
            Kernel::Linear => reals(std::mem::size_of::<LinearState<f64>>()),
            Kernel::Chain => reals(std::mem::size_of::<ChainState<f64>>()),
            Kernel::Coupled => {
                let modes = params
                    .into_iter()
                    .map(|p| p.catenary.modes.unwrap_or(0))
                    .max()
                    .unwrap_or(0);
                COUPLED_FIXED_SLOTS + 3 * modes as u64
            }
        }
    }

    /// An upper bound of the loop iterations one step of the kernel makes with `state_reals`
    /// reals of state (every loop of `shaders/common.wgsl` and the model's, the low-pass's and
    /// the FE profile's at their longest).
    pub fn loop_iterations_per_step(self, state_reals: u64) -> u64 {
        let shared = 5 + 8; // low-pass sections, FE profile terms
        shared
            + match self {
                Kernel::Linear => 1,
                // Five loops over the chain's masses (at most four).
                Kernel::Chain => 1 + 5 * 4,
                Kernel::Coupled => {
                    1 + 8 * 4 + 2 * state_reals.saturating_sub(COUPLED_FIXED_SLOTS) / 3 + 8
                }
            }
    }

    /// The rail an instance of this kernel shares tables with, as a key, and an upper bound of
    /// the reals its tables take in the rail buffer (`None` for the stiffness rail).
    pub fn rail_of(self, p: &BuiltModel) -> Option<(RailKey, u64)> {
        if self != Kernel::Coupled {
            return None;
        }
        let spec = crate::model::rail_dynamic::DynamicRailSpec::of(&p.catenary).ok()?;
        let elements = (spec.spans * spec.elements_per_span) as u64;
        let modes = spec.modes as u64;
        let joints = if spec.joint_spacing > 0.0 {
            (spec.length() / spec.joint_spacing) as u64 + 2
        } else {
            0
        };
        Some((
            (spec.key(), p.simulation.dt.to_bits()),
            rail_table_reals(modes, elements, joints),
        ))
    }

    /// Every shared table an instance of this kernel uses, with an upper bound of the reals it
    /// takes in the `tables` buffer: its dynamic rail's, its bracket displacement's, its
    /// profile's and its bracket heights' ([`ModelData::new`]'s layout).
    pub fn tables_of(self, p: &BuiltModel) -> Vec<(TableKey, u64)> {
        let mut out = Vec::new();
        let cat = &p.catenary;
        if let Some((rail, size)) = self.rail_of(p) {
            out.push((TableKey::Rail(rail), size));
            let spec = crate::model::rail_dynamic::DynamicRailSpec::of(cat);
            if let (true, Ok(spec)) = (cat.bracket_height_std > 0.0, spec) {
                let nodes = (spec.spans * spec.elements_per_span) as u64 + 1;
                let key = TableKey::BracketShape(
                    rail,
                    cat.bracket_height_std.to_bits(),
                    cat.irregularity_seed,
                );
                out.push((key, 2 * nodes));
            }
        }
        if let Some(face) = ContactFace::of(p) {
            if let Some(profile) = face.profile() {
                let key = TableKey::Profile(profile.digest.clone());
                out.push((key, 2 * profile.x.len() as u64));
            }
            let heights = face.bracket_heights();
            if !heights.is_empty() {
                let key = TableKey::BracketHeights(
                    cat.bracket_height_std.to_bits(),
                    cat.irregularity_seed,
                    heights.len(),
                );
                out.push((key, heights.len() as u64));
            }
        }
        out
    }

    /// The model's WGSL (before `shaders/common.wgsl` and the precision are prepended).
    pub fn source(self) -> &'static str {
        match self {
            Kernel::Linear => include_str!("../../../shaders/linear.wgsl"),
            Kernel::Chain => include_str!("../../../shaders/chain.wgsl"),
            Kernel::Coupled => include_str!("../../../shaders/coupled.wgsl"),
        }
    }
}

/// What one batch of a model uploads beside the clocks.
pub struct ModelData {
    /// The `instances` buffer: one coefficient struct per instance, in `precision`.
    pub instances: Vec<u8>,
    /// Reals of state per instance (the `states` buffer holds `instances ×` this, zeroed).
    pub state_reals: u64,
    /// The `tables` buffer, in `precision`: the tables of every distinct dynamic rail in the
    /// batch, then those of every distinct contact face (a measured profile, the stiffness
    /// rail's bracket heights, the dynamic rail's bracket displacement). Empty on the ideal
    /// stiffness rail.
    pub tables: Vec<u8>,
    /// Each instance's contact face, its offsets into `tables` (the clocks carry them).
    pub faces: Vec<Face<f64>>,
    /// Each instance's first profile segment: the one that holds its contact point at step 0
    /// (the kernel's cursor starts there; 0 without a profile).
    pub face_cursors: Vec<f64>,
    /// An upper bound of the profile points the contact point passes in one step, over the
    /// batch (0 without a profile): the kernel's profile cursor loops that often a step.
    pub face_loops: u64,
}

/// The most reals an f32 tables buffer may hold: its offsets are reals, exact up to 2²⁴.
pub const F32_EXACT_OFFSETS: usize = 1 << 24;

impl ModelData {
    /// The data of `params` (all of `kernel`'s kind, all built) in `precision`.
    pub fn new(
        kernel: Kernel,
        params: &[&BuiltModel],
        precision: Precision,
    ) -> Result<Self, SimError> {
        let state_reals = kernel.state_reals(params.iter().copied());
        let mut tables: Vec<f64> = Vec::new();
        let (instances, bracket_shapes) = match kernel {
            Kernel::Linear => {
                let c: Vec<LinearCoefficients<f64>> =
                    params.iter().map(|p| LinearCoefficients::new(p)).collect();
                (buffer_bytes(&c, precision), vec![None; params.len()])
            }
            Kernel::Chain => {
                let c = params
                    .iter()
                    .map(|p| ChainCoefficients::of(p).map(|c| c.k))
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|e| {
                        SimError::Gpu(format!("a chain that model::build accepted: {e}"))
                    })?;
                (buffer_bytes(&c, precision), vec![None; params.len()])
            }
            Kernel::Coupled => coupled(params, &mut tables, precision)?,
        };
        let (faces, face_cursors, face_loops) = faces(params, &bracket_shapes, &mut tables);
        if precision == Precision::F32 && tables.len() >= F32_EXACT_OFFSETS {
            return Err(SimError::Gpu(format!(
                "the batch's rail and face tables hold {} reals, more than f32 offsets address \
                 exactly (2^24): use --precision f64 or fewer modes or elements",
                tables.len()
            )));
        }
        Ok(ModelData {
            instances,
            state_reals,
            tables: reals_to_bytes(&tables, precision),
            faces,
            face_cursors,
            face_loops,
        })
    }
}

/// Each instance's contact face ([`ContactFace::of`], and on the dynamic rail its bracket
/// displacement at `bracket_shapes`' offset), its tables appended to `tables` once per distinct
/// profile (by its digest) and per distinct set of bracket heights; each instance's first
/// profile segment; and the most loops the profile cursor makes in a step.
fn faces(
    params: &[&BuiltModel],
    bracket_shapes: &[Option<f64>],
    tables: &mut Vec<f64>,
) -> (Vec<Face<f64>>, Vec<f64>, u64) {
    let mut profiles: HashMap<String, f64> = HashMap::new();
    let mut brackets: HashMap<(u64, u32, usize), f64> = HashMap::new();
    let mut loops = 0u64;
    let mut cursors = vec![0.0; params.len()];
    let faces = params
        .iter()
        .zip(bracket_shapes)
        .zip(&mut cursors)
        .map(|((p, &shape), cursor)| {
            let mut face = Face {
                beam_length: p.track.beam_length,
                span: p.catenary.span,
                bracket_shape: shape.unwrap_or(-1.0),
                ..Face::IDEAL
            };
            let Some(c) = ContactFace::of(p) else {
                return face;
            };
            let step_length = p.simulation.speed_mps() * p.simulation.dt;
            if c.half_wear() > 0.0 {
                face.half_wear = c.half_wear();
                face.d_wear = step_length / c.wear_wavelength();
            }
            if let Some(profile) = c.profile() {
                let at = *profiles.entry(profile.digest.clone()).or_insert_with(|| {
                    let at = tables.len() as f64;
                    tables.extend_from_slice(&profile.x);
                    tables.extend_from_slice(&profile.height);
                    at
                });
                face.profile_points = profile.x.len() as f64;
                face.profile = at;
                // The segment of x_0, as `HeightProfile::height_at` finds it.
                let x0 = crate::engine::timing::PhaseRates::of(p).x_at(0);
                let last = profile.x.len() - 2;
                *cursor =
                    (profile.x.partition_point(|&q| q <= x0).saturating_sub(1)).min(last) as f64;
                // A step passes at most the points of one step's length, then fails the test.
                loops = loops.max(most_points_within(&profile.x, step_length) + 1);
            }
            let heights = c.bracket_heights();
            if !heights.is_empty() {
                let cat = &p.catenary;
                let key = (
                    cat.bracket_height_std.to_bits(),
                    cat.irregularity_seed,
                    heights.len(),
                );
                face.brackets = heights.len() as f64;
                face.bracket_heights = *brackets.entry(key).or_insert_with(|| {
                    let at = tables.len() as f64;
                    tables.extend_from_slice(heights);
                    at
                });
            }
            face
        })
        .collect();
    (faces, cursors, loops)
}

/// The most of the increasing `x` that any interval [a, a + `length`] holds.
fn most_points_within(x: &[f64], length: f64) -> u64 {
    let mut most = 0;
    let mut end = 0;
    for (start, &a) in x.iter().enumerate() {
        end = end.max(start);
        while end < x.len() && x[end] <= a + length {
            end += 1;
        }
        most = most.max(end - start);
    }
    most as u64
}

/// State slots of a coupled instance before its modes (`shaders/coupled.wgsl` SLOT_MODES):
/// u, v, a of a chain of at most four masses and the bogie's y, ẏ, ÿ.
const COUPLED_FIXED_SLOTS: u64 = 15;

/// The coupled model's batch: each distinct (rail, Δt) once in `tables`, each instance
/// pointing at its own; and each distinct bracket displacement once (by rail and heights' std
/// and seed), at the offset returned per instance (`None`: brackets at design height).
fn coupled(
    params: &[&BuiltModel],
    tables: &mut Vec<f64>,
    precision: Precision,
) -> Result<(Vec<u8>, Vec<Option<f64>>), SimError> {
    // By the rail's value (its spec's bits, as [`Kernel::rail_of`] counts them), not by which
    // shared copy an instance holds: models built through different banks share tables too.
    let mut placed: HashMap<RailKey, RailRef<f64>> = HashMap::new();
    let mut shapes: HashMap<(RailKey, u64, u32), f64> = HashMap::new();
    let mut constants = Vec::with_capacity(params.len());
    let mut shape_at = Vec::with_capacity(params.len());
    for p in params {
        let stepper = CoupledStepper::of(p).map_err(|e| {
            SimError::Gpu(format!("a dynamic rail that model::build accepted: {e}"))
        })?;
        let c = stepper.coefficients();
        let key = (c.rail().spec().key(), c.dt().to_bits());
        let at = *placed
            .entry(key)
            .or_insert_with(|| append_rail(tables, &stepper));
        constants.push(stepper.constants(at));
        shape_at.push(c.bracket_shape().map(|shape| {
            let cat = &p.catenary;
            let shape_key = (key, cat.bracket_height_std.to_bits(), cat.irregularity_seed);
            *shapes.entry(shape_key).or_insert_with(|| {
                let at = tables.len() as f64;
                tables.extend_from_slice(shape);
                at
            })
        }));
    }
    Ok((buffer_bytes(&constants, precision), shape_at))
}

/// Reals one rail's tables take in the rail buffer ([`append_rail`]'s layout): (A − 1, B, C, ω)
/// per mode, the `[element][mode][4]` mode table, the nodal sag (w, θ), the joints' CSR starts
/// and their ξ.
fn rail_table_reals(modes: u64, elements: u64, joints: u64) -> u64 {
    4 * modes + 4 * elements * modes + 2 * (elements + 1) + (elements + 1) + joints
}

/// Appends `stepper`'s rail tables to `rail` (layout of [`RailRef`]); returns where they are.
fn append_rail(rail: &mut Vec<f64>, stepper: &CoupledStepper) -> RailRef<f64> {
    let c = stepper.coefficients();
    let dynamic = c.rail();
    let t = dynamic.tables();
    let (coef_a, coef_b, coef_c) = c.modal().coefficients();
    let offset = |values: &mut dyn Iterator<Item = f64>, rail: &mut Vec<f64>| {
        let at = rail.len() as f64;
        rail.extend(values);
        at
    };
    let coefficients = offset(
        &mut (0..dynamic.modes())
            .flat_map(|j| [coef_a[j], coef_b[j], coef_c[j], dynamic.omegas()[j]]),
        rail,
    );
    let table = offset(&mut dynamic.mode_table().iter().copied(), rail);
    let sag = offset(&mut t.sag.iter().copied(), rail);
    let joint_start = offset(&mut t.joint_start.iter().map(|&k| k as f64), rail);
    let joints = offset(&mut t.joints.iter().copied(), rail);
    debug_assert_eq!(
        rail.len() as u64 - coefficients as u64,
        rail_table_reals(
            dynamic.modes() as u64,
            t.elements as u64,
            t.joints.len() as u64
        ),
        "rail_table_reals follows the layout"
    );
    RailRef {
        modes: dynamic.modes() as f64,
        elements: t.elements as f64,
        h: t.h,
        inv_h: t.inv_h,
        bubble_scale: t.bubble_scale,
        sag_bubble: t.sag_bubble,
        joint_sag_scale: t.joint_sag_scale,
        coefficients,
        table,
        sag,
        joint_start,
        joints,
        elements_per_span: t.elements_per_span as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The side rail of `tests/it/gpu_models.rs` with `modes` modes.
    fn side_rail(modes: u32) -> BuiltModel {
        let mut b = crate::params::ParamsBuilder::defaults();
        for a in [
            "pantograph.friction_frame = 0.0",
            "catenary.model = \"dynamic\"",
            "catenary.ei = 12000.0",
            "catenary.mass_per_m = 4.0",
            "catenary.k_support = 55000.0",
            "catenary.m_support = 1.5",
            "catenary.spans = 30",
            "catenary.contact_stiffness = 1.0e6",
            "catenary.elements_per_span = 4",
            "simulation.skip_spans = 2",
            "simulation.end_skip_spans = 2",
        ] {
            b.set_assignment(a, "test").unwrap();
        }
        b.set_assignment(&format!("catenary.modes = {modes}"), "test")
            .unwrap();
        crate::model::validated(&b).unwrap()
    }

    #[test]
    fn the_cursor_bound_counts_the_most_points_one_step_passes() {
        let x = [0.0, 0.5, 1.0, 1.2, 5.0];
        assert_eq!(most_points_within(&x, 1.0), 3);
        assert_eq!(most_points_within(&x, 0.1), 1);
        assert_eq!(most_points_within(&x, 10.0), 5);
    }

    #[test]
    fn the_rail_buffer_holds_the_cpu_rails_tables_where_the_instance_points() {
        let p = side_rail(7);
        let data = ModelData::new(Kernel::Coupled, &[&p], Precision::F64).unwrap();
        let rail: Vec<f64> = bytemuck::pod_collect_to_vec(&data.tables);
        let c: Vec<CoupledConstants<f64>> = bytemuck::pod_collect_to_vec(&data.instances);
        let r = c[0].rail;
        let stepper = CoupledStepper::of(&p).unwrap();
        let dynamic = stepper.coefficients().rail().clone();
        let (ca, cb, cc) = stepper.coefficients().modal().coefficients();
        assert_eq!(r.modes as usize, dynamic.modes());
        for j in 0..dynamic.modes() {
            let at = r.coefficients as usize + 4 * j;
            assert_eq!(
                &rail[at..at + 4],
                &[ca[j], cb[j], cc[j], dynamic.omegas()[j]]
            );
        }
        for e in 0..dynamic.elements() {
            let at = r.table as usize + e * dynamic.modes() * 4;
            assert_eq!(
                &rail[at..at + 4 * dynamic.modes()],
                dynamic.element_modes(e)
            );
        }
        assert_eq!(data.state_reals, 15 + 3 * 7);
    }
}
