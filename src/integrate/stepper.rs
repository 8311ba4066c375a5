//! The one step abstraction every model implements and every engine drives.
//!
//! A model is a [`Stepper`]: its per-instance coefficients (built once on the host in f64 and
//! packed into the working scalar: `f64`, `f32`, or a bundle of SIMD lanes with one instance
//! per lane), its state, the initial evaluation at step 0, and the step from n − 1 to n. The
//! engines' time loop (`engine::time_loop`) does everything else once for all models: chunking,
//! re-anchoring the track phases, folding the statistics, decimating the spectrum series and
//! checking for divergence. Adding a model means implementing this trait (and its WGSL twin),
//! nothing else in the engines.
//!
//! Positions along the track are phases in cycles (x / L of the catenary span, x / L_b of the
//! beams), re-anchored from the step index in f64 at each chunk start and advanced within the
//! chunk by k · (cycles per step), so f32 keeps its fraction over hundreds of metres.

use crate::real::Real;

/// The most masses a chain collector has ([`crate::model::chain::MAX_MASSES`]).
pub const CHAIN_MASSES: usize = crate::model::chain::MAX_MASSES;

/// The position of step n along the track, as phases.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPhase<T> {
    /// x / L: catenary spans travelled (the chunk anchor reduces it to [0, 1): K is periodic).
    pub span_cycles: T,
    /// x / L_b: beams travelled (kept whole: the first joint is at one beam).
    pub beam_cycles: T,
    /// h(x), m: the contact face's height above its design position at the contact point,
    /// + away from the collector (docs/model.md §7); exactly 0 on the ideal line.
    pub gap: T,
}

/// What one step returns for the statistics and the outputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput<T: Real> {
    /// F_c, N.
    pub contact_force: T,
    /// Whether the head touches the rail (per element).
    pub in_contact: T::Mask,
    /// The rail's displacement at the contact point from its design height, m, + away from
    /// the collector (docs/model.md §9): on the stiffness rail the spring's deflection
    /// F_c / K(x) (0 out of contact), on the dynamic rail w(x_c), its static sag and the
    /// brackets' installation displacement included.
    pub rail_uplift: T,
    /// The uplift of the bracket nearest the contact point, m, + away from the collector: its
    /// displacement from its static position, which the collector causes (the dynamic rail);
    /// −∞ on the stiffness rail, which has no brackets ([`NO_SUPPORT`]).
    pub support_uplift: T,
}

/// [`StepOutput::support_uplift`] of a rail without brackets: −∞, which leaves the window's
/// maximum untouched.
pub const NO_SUPPORT: f64 = f64::NEG_INFINITY;

/// Positions a time series records, m, measured like the z of docs/model.md §1 (towards the rail).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Positions<T> {
    /// z_H: the head (collector shoe).
    pub z_head: T,
    /// z_F: the frame, or the chain's lowest mass.
    pub z_frame: T,
}

/// The range of beam phases a chunk covers in one lane: [first, last] cycles (x / L_b).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChunkSpan {
    pub first_beam_cycles: f64,
    pub last_beam_cycles: f64,
}

/// One model's time step on the scalar `T` (f64, f32, or a lane bundle of either).
///
/// Invariants every implementation keeps (the tests of each model check them):
///
/// - `step` is deterministic and uses no state but `self` and `state`, so results do not depend
///   on how instances are grouped into lanes or spread over threads;
/// - the state is a deviation from the static equilibrium, so that a collector at rest with no
///   excitation gives F_c = F_s exactly;
/// - a model that fails mid-run (a linkage that no longer closes) sets a non-finite state and
///   force rather than panicking; the time loop then marks the instance diverged.
pub trait Stepper<T: Real> {
    /// Everything that evolves: positions, rates and accelerations of every degree of freedom.
    type State: Clone;

    /// The state at step 0 (the static equilibrium, velocities zero) and its evaluation at `at`.
    fn initial(&self, at: TrackPhase<T>) -> (Self::State, StepOutput<T>);

    /// Advances `state` from step n − 1 to step n, at the track position `at` of step n.
    fn step(&self, state: &mut Self::State, at: TrackPhase<T>) -> StepOutput<T>;

    /// The largest displacement of the state from equilibrium, m: the time loop marks an
    /// instance diverged when it exceeds 1 m (or is not finite) at a chunk's end.
    fn excursion(&self, state: &Self::State) -> T;

    /// The positions a time series records.
    fn positions(&self, state: &Self::State) -> Positions<T>;

    /// Every mass's position z_i (m, measured like z_H; head first) of a chain collector, into
    /// `out`; returns how many. 0 (the default) for a model whose time series records z_H and
    /// z_F alone.
    fn chain_positions(&self, _state: &Self::State, _out: &mut [T; CHAIN_MASSES]) -> usize {
        0
    }

    /// The outputs of the collectors behind the leading one (a train, docs/model.md §7, a train) at the
    /// last [`Stepper::initial`] or [`Stepper::step`], the nearest first; empty (the default)
    /// for one collector. The time loop folds each into its own statistics.
    fn trailing<'s>(&self, _state: &'s Self::State) -> &'s [StepOutput<T>] {
        &[]
    }

    /// On a line of several sections (docs/line-models.md §5.6), what the rails carry of F_c at
    /// the last step, N: the 1st, 3rd … rail's share, then the 2nd, 4th … rail's; `None` (the
    /// default) on a line of one rail.
    fn rail_forces(&self, _state: &Self::State) -> Option<[T; 2]> {
        None
    }

    /// Called before each chunk with the beam phases each lane covers in it: a model may skip
    /// work that is zero for every lane throughout the chunk (the finger-plate bumps). The
    /// results must not change by it, bit for bit.
    fn begin_chunk(&mut self, _lanes: &[ChunkSpan]) {}
}
