//! The physics of MODEL.md: what each body is and what forces act on it. Nothing here knows
//! about time stepping, threads or buffers.
//!
//! - [`catenary`]: the rail as a spring of periodic stiffness and the penalty contact;
//! - [`track`]: finger plates at the beam joints and the bogie's lateral acceleration ζ;
//! - [`pantograph`]: the lumped, linearised 2-DOF collector, its equilibrium and modes;
//! - [`real`]: the scalar abstraction and branch-free elementary functions both engines use.

pub mod catenary;
pub mod chain;
pub mod frame;
pub mod pantograph;
pub mod rail_fem;
pub mod real;
pub mod track;
