//! The lane-group entry points: one lane group of a model, the whole time loop and step
//! compiled with a level's target features.
//!
//! Each entry point is `super::super::run_portable` (`#[inline(always)]`) on one bundle, and so
//! one copy of the whole step per model: the largest functions of the crate. Each sits in a
//! module of its own because rustc puts the generic instances of one module into one codegen
//! unit, which one LLVM thread compiles; one module per entry point lets the build compile them
//! side by side. The library's unit-test build leaves this file out (`SimdLevel::detect`).

use super::super::run_portable as group;
use super::super::LaneModel;
use super::{F32x16, F32x8, F64x8, Wide};
use crate::engine::timing::Timing;
use crate::engine::RunResult;
use crate::model::BuiltModel;
use crate::real::{LaneBundle, Lanes};

pub(in crate::engine::cpu) use self::autovec_f32::autovec_avx512_f32;
pub(in crate::engine::cpu) use self::autovec_f64::autovec_avx512_f64;
pub(in crate::engine::cpu) use self::autovec_f64_avx2::autovec_avx2_f64;
pub(in crate::engine::cpu) use self::avx2_f32::avx2_f32;
pub(in crate::engine::cpu) use self::avx512_f32::avx512_f32;
pub(in crate::engine::cpu) use self::avx512_f64::avx512_f64;

mod avx512_f64 {
    use super::*;

    /// Lane group of 16 f64 instances in two `__m512d`.
    #[target_feature(enable = "avx512f")]
    pub(in crate::engine::cpu) fn avx512_f64<M: LaneModel>(
        m: &M,
        p: &[&BuiltModel],
        timing: Timing,
    ) -> Vec<RunResult> {
        group::<Wide<F64x8, 2>, M>(m, p, timing)
    }
}

mod avx512_f32 {
    use super::*;

    /// Lane group of 32 f32 instances in two `__m512`.
    #[target_feature(enable = "avx512f")]
    pub(in crate::engine::cpu) fn avx512_f32<M: LaneModel>(
        m: &M,
        p: &[&BuiltModel],
        timing: Timing,
    ) -> Vec<RunResult> {
        group::<Wide<F32x16, 2>, M>(m, p, timing)
    }
}

mod avx2_f32 {
    use super::*;

    /// Lane group of 16 f32 instances in two `__m256`.
    #[target_feature(enable = "avx2,fma")]
    pub(in crate::engine::cpu) fn avx2_f32<M: LaneModel>(
        m: &M,
        p: &[&BuiltModel],
        timing: Timing,
    ) -> Vec<RunResult> {
        group::<Wide<F32x8, 2>, M>(m, p, timing)
    }
}

/// One lane group of the portable lanes `V` run under `pulp`'s dispatch token `simd`: the step
/// compiled with the token's target features and left to the compiler's vectoriser.
#[inline(always)]
fn under_pulp<V: LaneBundle, M: LaneModel>(
    simd: impl pulp::Simd,
    m: &M,
    p: &[&BuiltModel],
    timing: Timing,
) -> Vec<RunResult> {
    struct Group<'a, V, M> {
        m: &'a M,
        p: &'a [&'a BuiltModel],
        timing: Timing,
        lanes: std::marker::PhantomData<V>,
    }
    impl<V: LaneBundle, M: LaneModel> pulp::WithSimd for Group<'_, V, M> {
        type Output = Vec<RunResult>;
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _simd: S) -> Vec<RunResult> {
            group::<V, M>(self.m, self.p, self.timing)
        }
    }
    let lanes = std::marker::PhantomData::<V>;
    simd.vectorize(Group {
        m,
        p,
        timing,
        lanes,
    })
}

mod autovec_f64 {
    use super::*;

    /// Lane group of 16 f64 instances on the portable [`Lanes`](crate::real::Lanes), run under
    /// `pulp`'s runtime dispatch (its V4 token: AVX-512F/BW/CD/DQ/VL) and left to the
    /// compiler's vectoriser, which at f64 is faster than the hand-written vector types and
    /// gives the same results bit for bit (docs/performance.md has the measurements). In f32
    /// the compiler's version is slower ([`autovec_avx512_f32`](super::autovec_avx512_f32))
    /// and the hand-written types stay. The AVX-512 level requires pulp's V4 set.
    pub(in crate::engine::cpu) fn autovec_avx512_f64<M: LaneModel>(
        m: &M,
        p: &[&BuiltModel],
        timing: Timing,
    ) -> Vec<RunResult> {
        let v4 = pulp::x86::V4::try_new().expect("the AVX-512 level has pulp's V4 set");
        under_pulp::<Lanes<f64, 16>, M>(v4, m, p, timing)
    }
}

mod autovec_f64_avx2 {
    use super::*;

    /// Lane group of 8 f64 instances on the portable [`Lanes`](crate::real::Lanes), run under
    /// `pulp`'s runtime dispatch (its V3 token: AVX2, FMA, BMI1/2, F16C, LZCNT, MOVBE) and left
    /// to the compiler's vectoriser, as [`autovec_avx512_f64`](super::autovec_avx512_f64) at
    /// AVX-512. The AVX2 level requires pulp's V3 set.
    pub(in crate::engine::cpu) fn autovec_avx2_f64<M: LaneModel>(
        m: &M,
        p: &[&BuiltModel],
        timing: Timing,
    ) -> Vec<RunResult> {
        let v3 = pulp::x86::V3::try_new().expect("the AVX2 level has pulp's V3 set");
        under_pulp::<Lanes<f64, 8>, M>(v3, m, p, timing)
    }
}

mod autovec_f32 {
    use super::*;

    /// The portable lanes of 32 f32 compiled for AVX-512F and left to the compiler's
    /// vectoriser, for `bench --autovectorised` only: 8× slower than the hand-written
    /// [`avx512_f32`](super::avx512_f32).
    #[target_feature(enable = "avx512f")]
    pub(in crate::engine::cpu) fn autovec_avx512_f32<M: LaneModel>(
        m: &M,
        p: &[&BuiltModel],
        timing: Timing,
    ) -> Vec<RunResult> {
        group::<Lanes<f32, 32>, M>(m, p, timing)
    }
}
