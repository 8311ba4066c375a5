//! The physics of docs/model.md: what each body is and what forces act on it. Nothing here knows
//! about time stepping, threads or buffers.
//!
//! - [`kind`]: which stepper runs a parameter set ([`StepperKind`]);
//! - [`build`](mod@build): a parameter set made into the model: what its values imply (a physical rail's FE
//!   stiffness, the explicit scheme's stability limit, the frame linkage) computed and checked;
//! - [`catenary`]: the rail as a spring of periodic stiffness and the penalty contact;
//! - [`rail_fem`]: the finite-element model of a physical rail on its brackets;
//! - [`rails`]: built rails shared by key between the models built on them ([`RailBank`]);
//! - `band_eigen`: the lowest modes of a banded FE pencil (bisection and inverse iteration);
//! - [`track`]: finger plates at the beam joints and the bogie's lateral acceleration ζ;
//! - [`pantograph`]: the lumped, linearised 2-DOF collector, its equilibrium and modes;
//! - [`frame`]: the nonlinear multibody frame, its kinematics and linearisation;
//! - [`modes`]: the coupled modes of a linear collector in contact with the rail;
//! - [`rail_dynamic`]: the rail as a beam on mass–spring–damper brackets, reduced to its modes;
//! - [`resolution`]: a dynamic-rail run's default mode count and its too-coarse warnings;

mod band_eigen;
pub mod build;
pub mod catenary;
pub mod chain;
pub mod frame;
pub mod frame_lanes;
pub mod irregularity;
pub mod kind;
pub mod modes;
pub mod pantograph;
pub mod rail_dynamic;
pub mod rail_fem;
pub mod rails;
pub mod resolution;
pub mod track;

pub use build::{build, build_in, validated, validated_in, BuiltModel, ModelError};
pub use kind::StepperKind;
pub use rails::RailBank;
