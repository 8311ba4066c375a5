//! # pantosweep
//!
//! Dynamics of the side-mounted pantograph (current collector) of a straddle-type monorail
//! against its rigid side catenary, after Du et al., *Mechanika* 26(3), 2020, restated in
//! `MODEL.md`, and sweeps of thousands of design variants over speed × stiffness × tolerance.
//!
//! The crate is layered so that each layer knows only the one below it:
//!
//! | layer | module | knows about |
//! | --- | --- | --- |
//! | parameters | [`params`] | the TOML file, units, validation |
//! | physics | [`model`] | catenary, track excitation, bogie, pantograph (linear and multibody) |
//! | time stepping | [`integrate`] | the paper's explicit central-difference/Newmark scheme |
//! | statistics | [`stats`] | contact-force statistics and spectra |
//! | engines | [`engine`] | many instances at once: rayon SIMD lanes on the CPU, WGSL on the GPU |
//! | sweeps | [`sweep`] | sweep files, plans, shards |
//! | output | [`output`] | Parquet, reports, plots |
//!
//! All quantities are SI (m, s, kg, N); speeds enter in km/h and are converted once, in
//! [`params::SimulationParams::speed_mps`].

pub mod engine;
pub mod error;
pub mod integrate;
pub mod model;
pub mod output;
pub mod params;
pub mod signal;
pub mod stats;
pub mod sweep;
pub mod window;
