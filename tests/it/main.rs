//! The integration tests, in one binary (one link of wgpu and polars instead of one per file).
//! Each module is one topic; `common` holds the helpers they share.

mod chain;
mod commands;
mod common;
mod converge;
mod engine_cpu;
mod excitation_mass;
mod frame;
mod gpu_models;
mod gpu_parity;
mod hardening;
mod hunt;
mod input_fuzz;
mod irregularity;
mod keys;
mod layers;
mod line_models;
mod linear_physics;
mod lowpass;
mod nonlinear;
mod nonlinear_lanes;
mod params_errors;
mod plan_lazy;
mod rail_coupled;
mod rail_dynamic;
mod rail_fem;
mod rail_params;
mod readme;
mod shaders;
mod slurm;
mod store;
mod surface;
mod sweep_plan;
mod sweep_run;
mod train;
mod uplift;
