//! Time stepping. The schemes apply the physics of [`crate::model`] step by step; they know
//! nothing of threads, lanes or GPUs (that is [`crate::engine`]).
//!
//! - [`explicit`]: the paper's explicit central-difference / Newmark (β = 0, γ = ½) step of the
//!   linear 2-DOF model, generic over f32/f64: the CPU twin of `shaders/linear.wgsl`.
//! - [`nonlinear`]: the paper's scheme (Eq. 7–11) for the multibody frame in α carrying the head:
//!   explicit positions, trapezoidal velocities, the quadratic in α̈ solved on its continuous
//!   root; and a classical RK4 reference on the same ODE (f64).
//! - [`coupled`]: a collector chain on the modal dynamic rail, Newmark average acceleration with
//!   the penalty contact as an exact rank-1 coupling.

pub mod base_motion;
pub mod chain;
pub mod coupled;
pub mod explicit;
pub mod nonlinear;
pub mod nonlinear_lanes;
pub mod stepper;
