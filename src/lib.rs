//! # pantosweep
//!
//! Dynamics of the side-mounted pantograph (current collector) of a straddle-type monorail
//! against its rigid side catenary, after Du et al., *Mechanika* 26(3), 2020, restated in
//! `docs/model.md`, and sweeps of thousands of design variants over speed × stiffness × tolerance.
//!
//! The crate is layered one way: each layer uses only layers above it in this table (and
//! [`error`]), never one below or beside it. `tests/it/layers.rs` checks that on every `cargo test`.
//!
//! | layer | module | knows about |
//! | --- | --- | --- |
//! | parameters | [`params`] | the TOML file, units, each key's type and range: values only |
//! | physics | [`model`] | [`model::build()`] (a parameter set built into the [`model::BuiltModel`] the engines run: a physical rail's FE stiffness, a dynamic rail's reduction, the stability limit, the frame linkage; rails shared through a [`model::RailBank`]), catenary, track excitation, bogie, pantograph (linear and multibody) |
//! | time stepping | [`integrate`] | the paper's explicit central-difference/Newmark scheme |
//! | statistics | [`stats`] | contact-force statistics and spectra |
//! | engines | [`engine`] | many instances at once: rayon SIMD lanes on the CPU, WGSL on the GPU |
//! | output | [`output`] | the results store (Parquet parts, merge), reports, plots |
//! | sweeps | [`sweep`] | sweep files, plans, shards, the run that feeds the store |
//!
//! Below them all, [`real`] is the scalar abstraction (f32, f64, SIMD lanes) and the branch-free
//! elementary functions every layer computes with, and [`record`] holds the plain records that several layers share (a swept
//! value, a time-series sample), so that none reaches sideways or up for them. The command line
//! (`src/cli/`, in the binary) is the only place that knows clap.
//!
//! All quantities are SI (m, s, kg, N); speeds enter in km/h and are converted once, in
//! [`params::SimulationParams::speed_mps`].

pub mod engine;
pub mod error;
pub mod integrate;
pub mod model;
pub mod output;
pub mod params;
pub mod real;
pub mod record;
pub mod stats;
pub mod sweep;
