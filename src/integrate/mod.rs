//! Time stepping. The schemes apply the physics of [`crate::model`] step by step; they know
//! nothing of threads, lanes or GPUs (that is [`crate::engine`]).
//!
//! - [`explicit`]: the paper's explicit central-difference / Newmark (β = 0, γ = ½) step of the
//!   linear 2-DOF model, generic over f32/f64: the CPU twin of `shaders/linear.wgsl`.

pub mod explicit;
