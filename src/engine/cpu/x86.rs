//! x86-64 vector lane types: [`Real`] on 256- and 512-bit registers, and the lane-group entry
//! points compiled for AVX2 and AVX-512F (`entry`).
//!
//! The types wrap arrays (so that they cross no function boundary as SIMD registers of a feature
//! the caller may lack) and do every operation with one intrinsic, each exactly the scalar
//! operation of [`Real`]'s `f32`/`f64` implementation: IEEE add/sub/mul/div; `max`/`min` as
//! x86's `max`/`min` (which are `a > b ? a : b` and `a < b ? a : b`, NaN and ±0 included);
//! `abs` and negation on the sign bit; ordered, quiet comparisons (Rust's `>` and `<`); the
//! round of [`Real::round`] with the same magic number; `mul_add` as the fused multiply-add
//! (one rounding, as `f64::mul_add`). Nothing else is fused.
//!
//! Safety: the intrinsics need the features of their level. The types are private to this
//! module and are only built inside the `#[target_feature]` entry points of `entry`, which the
//! engine calls only after [`super::SimdLevel::detect`] found the features.

use crate::real::{LaneBundle, Real};
use std::arch::x86_64::*;
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub};

#[cfg(not(test))]
mod entry;
mod wide;

#[cfg(not(test))]
pub(super) use entry::{
    autovec_avx2_f64, autovec_avx512_f32, autovec_avx512_f64, avx2_f32, avx512_f32, avx512_f64,
};
use wide::Wide;

/// The constants of [`Real::round`]'s magic-number rounding (1.5 · 2^mantissa bits).
trait RoundMagic {
    const MAGIC: f64;
}
impl RoundMagic for f64 {
    const MAGIC: f64 = 6_755_399_441_055_744.0;
}
impl RoundMagic for f32 {
    const MAGIC: f64 = 12_582_912.0;
}

/// The ops every vector type shares; `$v`/`of_v` convert to and from the register type.
macro_rules! vector_ops {
    ($name:ident, $t:ty, $w:expr, $set1:ident, $add:ident, $sub:ident, $mul:ident, $div:ident) => {
        impl Default for $name {
            fn default() -> Self {
                $name([0.0; $w])
            }
        }
        impl std::fmt::Debug for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                self.0.fmt(f)
            }
        }
        impl Add for $name {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                Self::of_v(unsafe { $add(self.v(), o.v()) })
            }
        }
        impl Sub for $name {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                Self::of_v(unsafe { $sub(self.v(), o.v()) })
            }
        }
        impl Mul for $name {
            type Output = Self;
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                Self::of_v(unsafe { $mul(self.v(), o.v()) })
            }
        }
        impl Div for $name {
            type Output = Self;
            #[inline(always)]
            fn div(self, o: Self) -> Self {
                Self::of_v(unsafe { $div(self.v(), o.v()) })
            }
        }
        impl AddAssign for $name {
            #[inline(always)]
            fn add_assign(&mut self, o: Self) {
                *self = *self + o;
            }
        }
        impl LaneBundle for $name {
            type Elem = $t;
            const WIDTH: usize = $w;
            #[inline(always)]
            fn from_fn(f: impl FnMut(usize) -> $t) -> Self {
                $name(std::array::from_fn(f))
            }
            #[inline(always)]
            fn lane(&self, i: usize) -> $t {
                self.0[i]
            }
        }
    };
}

/// An AVX-512F vector type; masks are the k-register bit masks.
macro_rules! avx512_type {
    ($name:ident, $t:ty, $w:expr, $v:ty, $mask:ty, $load:ident, $store:ident, $set1:ident, $add:ident,
     $sub:ident, $mul:ident, $div:ident, $fmadd:ident, $cmp:ident, $blend:ident, $max:ident, $min:ident, $abs:ident,
     $sqrt:ident, $to_int:ident, $of_int:ident, $set1_int:ident, $sign:expr) => {
        #[derive(Clone, Copy)]
        #[repr(C, align(64))]
        pub(super) struct $name([$t; $w]);
        impl $name {
            #[inline(always)]
            fn v(self) -> $v {
                unsafe { $load(self.0.as_ptr()) }
            }
            #[inline(always)]
            fn of_v(v: $v) -> Self {
                let mut out = [0.0; $w];
                unsafe { $store(out.as_mut_ptr(), v) };
                $name(out)
            }
        }
        vector_ops!($name, $t, $w, $set1, $add, $sub, $mul, $div);
        impl Neg for $name {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                Self::of_v(unsafe {
                    $of_int(_mm512_xor_si512($to_int(self.v()), $set1_int($sign)))
                })
            }
        }
        impl Real for $name {
            type Mask = $mask;
            const ZERO: Self = $name([0.0; $w]);
            const ONE: Self = $name([1.0; $w]);
            #[inline(always)]
            fn of(x: f64) -> Self {
                Self::of_v(unsafe { $set1(x as $t) })
            }
            #[inline(always)]
            fn round(self) -> Self {
                let magic = Self::of(<$t as RoundMagic>::MAGIC);
                (self + magic) - magic
            }
            #[inline(always)]
            fn abs(self) -> Self {
                Self::of_v(unsafe { $abs(self.v()) })
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                Self::of_v(unsafe { $max(self.v(), o.v()) })
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                Self::of_v(unsafe { $min(self.v(), o.v()) })
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                Self::of_v(unsafe { $sqrt(self.v()) })
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                Self::of_v(unsafe { $fmadd(self.v(), a.v(), b.v()) })
            }
            #[inline(always)]
            fn gt(self, o: Self) -> $mask {
                unsafe { $cmp::<_CMP_GT_OQ>(self.v(), o.v()) }
            }
            #[inline(always)]
            fn lt(self, o: Self) -> $mask {
                unsafe { $cmp::<_CMP_LT_OQ>(self.v(), o.v()) }
            }
            #[inline(always)]
            fn and(a: $mask, b: $mask) -> $mask {
                a & b
            }
            #[inline(always)]
            fn select(mask: $mask, a: Self, b: Self) -> Self {
                // blend takes its second operand where the mask bit is set.
                Self::of_v(unsafe { $blend(mask, b.v(), a.v()) })
            }
        }
    };
}

avx512_type!(
    F64x8,
    f64,
    8,
    __m512d,
    __mmask8,
    _mm512_loadu_pd,
    _mm512_storeu_pd,
    _mm512_set1_pd,
    _mm512_add_pd,
    _mm512_sub_pd,
    _mm512_mul_pd,
    _mm512_div_pd,
    _mm512_fmadd_pd,
    _mm512_cmp_pd_mask,
    _mm512_mask_blend_pd,
    _mm512_max_pd,
    _mm512_min_pd,
    _mm512_abs_pd,
    _mm512_sqrt_pd,
    _mm512_castpd_si512,
    _mm512_castsi512_pd,
    _mm512_set1_epi64,
    i64::MIN
);
avx512_type!(
    F32x16,
    f32,
    16,
    __m512,
    __mmask16,
    _mm512_loadu_ps,
    _mm512_storeu_ps,
    _mm512_set1_ps,
    _mm512_add_ps,
    _mm512_sub_ps,
    _mm512_mul_ps,
    _mm512_div_ps,
    _mm512_fmadd_ps,
    _mm512_cmp_ps_mask,
    _mm512_mask_blend_ps,
    _mm512_max_ps,
    _mm512_min_ps,
    _mm512_abs_ps,
    _mm512_sqrt_ps,
    _mm512_castps_si512,
    _mm512_castsi512_ps,
    _mm512_set1_epi32,
    i32::MIN
);

/// An AVX2 vector type; masks are vectors with all bits set where true, kept as integers.
macro_rules! avx2_type {
    ($name:ident, $mname:ident, $t:ty, $it:ty, $w:expr, $v:ty, $load:ident, $store:ident, $set1:ident,
     $add:ident, $sub:ident, $mul:ident, $div:ident, $fmadd:ident, $cmp:ident, $blendv:ident, $max:ident, $min:ident,
     $sqrt:ident, $and:ident, $andnot:ident, $xor:ident, $to_int:ident, $of_int:ident) => {
        #[derive(Clone, Copy)]
        #[repr(C, align(32))]
        pub(super) struct $name([$t; $w]);
        /// A lane mask: all bits set where true.
        #[derive(Clone, Copy, Debug)]
        #[repr(C, align(32))]
        pub(super) struct $mname([$it; $w]);
        impl $mname {
            #[inline(always)]
            fn v(self) -> $v {
                unsafe { $of_int(_mm256_loadu_si256(self.0.as_ptr() as *const __m256i)) }
            }
            #[inline(always)]
            fn of_v(v: $v) -> Self {
                let mut out = [0; $w];
                unsafe { _mm256_storeu_si256(out.as_mut_ptr() as *mut __m256i, $to_int(v)) };
                $mname(out)
            }
        }
        impl $name {
            #[inline(always)]
            fn v(self) -> $v {
                unsafe { $load(self.0.as_ptr()) }
            }
            #[inline(always)]
            fn of_v(v: $v) -> Self {
                let mut out = [0.0; $w];
                unsafe { $store(out.as_mut_ptr(), v) };
                $name(out)
            }
        }
        vector_ops!($name, $t, $w, $set1, $add, $sub, $mul, $div);
        impl Neg for $name {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                Self::of_v(unsafe { $xor(self.v(), $set1(-0.0)) })
            }
        }
        impl Real for $name {
            type Mask = $mname;
            const ZERO: Self = $name([0.0; $w]);
            const ONE: Self = $name([1.0; $w]);
            #[inline(always)]
            fn of(x: f64) -> Self {
                Self::of_v(unsafe { $set1(x as $t) })
            }
            #[inline(always)]
            fn round(self) -> Self {
                let magic = Self::of(<$t as RoundMagic>::MAGIC);
                (self + magic) - magic
            }
            #[inline(always)]
            fn abs(self) -> Self {
                Self::of_v(unsafe { $andnot($set1(-0.0), self.v()) })
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                Self::of_v(unsafe { $max(self.v(), o.v()) })
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                Self::of_v(unsafe { $min(self.v(), o.v()) })
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                Self::of_v(unsafe { $sqrt(self.v()) })
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                Self::of_v(unsafe { $fmadd(self.v(), a.v(), b.v()) })
            }
            #[inline(always)]
            fn gt(self, o: Self) -> $mname {
                $mname::of_v(unsafe { $cmp::<_CMP_GT_OQ>(self.v(), o.v()) })
            }
            #[inline(always)]
            fn lt(self, o: Self) -> $mname {
                $mname::of_v(unsafe { $cmp::<_CMP_LT_OQ>(self.v(), o.v()) })
            }
            #[inline(always)]
            fn and(a: $mname, b: $mname) -> $mname {
                $mname::of_v(unsafe { $and(a.v(), b.v()) })
            }
            #[inline(always)]
            fn select(mask: $mname, a: Self, b: Self) -> Self {
                // blendv takes its second operand where the mask's sign bit is set.
                Self::of_v(unsafe { $blendv(b.v(), a.v(), mask.v()) })
            }
        }
    };
}

avx2_type!(
    F32x8,
    M32x8,
    f32,
    i32,
    8,
    __m256,
    _mm256_loadu_ps,
    _mm256_storeu_ps,
    _mm256_set1_ps,
    _mm256_add_ps,
    _mm256_sub_ps,
    _mm256_mul_ps,
    _mm256_div_ps,
    _mm256_fmadd_ps,
    _mm256_cmp_ps,
    _mm256_blendv_ps,
    _mm256_max_ps,
    _mm256_min_ps,
    _mm256_sqrt_ps,
    _mm256_and_ps,
    _mm256_andnot_ps,
    _mm256_xor_ps,
    _mm256_castps_si256,
    _mm256_castsi256_ps
);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::real::{cos_cycles, tanh, Scalar};

    /// Awkward inputs: ties, ±0, NaN, infinities, tiny and huge values.
    fn inputs<T: Scalar>() -> Vec<T> {
        [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            2.5,
            -2.5,
            0.49999999,
            1e-300,
            -1e-30,
            3.7,
            -11.3,
            1e7,
            -4e15,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.25,
            0.75,
            123.456,
        ]
        .iter()
        .map(|&x| T::of(x))
        .collect()
    }

    fn same<T: Scalar>(a: T, b: T) -> bool {
        a.to_f64().to_bits() == b.to_f64().to_bits() || (a.to_f64().is_nan() && b.to_f64().is_nan())
    }

    /// An operation's name, its result on the lanes and the scalar operation.
    type Unary<V> = (
        &'static str,
        V,
        fn(<V as LaneBundle>::Elem) -> <V as LaneBundle>::Elem,
    );
    type Binary<V> = (
        &'static str,
        V,
        fn(<V as LaneBundle>::Elem, <V as LaneBundle>::Elem) -> <V as LaneBundle>::Elem,
    );

    /// Every `Real` operation of `V`, lane by lane, against the scalar's.
    fn check_against_scalar<V: LaneBundle>() {
        let xs = inputs::<V::Elem>();
        let w = V::WIDTH;
        for shift in 0..xs.len() {
            let a = V::from_fn(|i| xs[(i + shift) % xs.len()]);
            let b = V::from_fn(|i| xs[(i * 7 + shift + 3) % xs.len()]);
            let unary: [Unary<V>; 7] = [
                ("sqrt", a.sqrt(), |x| x.sqrt()),
                ("round", a.round(), |x| x.round()),
                ("abs", a.abs(), |x| x.abs()),
                ("neg", -a, |x| -x),
                ("cos", cos_cycles(a), cos_cycles),
                ("tanh", tanh(a), tanh),
                ("select", V::select(a.gt(b), a, b), |x| x),
            ];
            for (name, got, f) in unary {
                for i in 0..w {
                    let want = if name == "select" {
                        let (x, y) = (a.lane(i), b.lane(i));
                        if x > y {
                            x
                        } else {
                            y
                        }
                    } else {
                        f(a.lane(i))
                    };
                    assert!(
                        same(got.lane(i), want),
                        "{name} lane {i}: {:?} vs {:?}",
                        got.lane(i),
                        want
                    );
                }
            }
            let binary: [Binary<V>; 7] = [
                ("add", a + b, |x, y| x + y),
                ("sub", a - b, |x, y| x - y),
                ("mul", a * b, |x, y| x * y),
                ("div", a / b, |x, y| x / y),
                ("max", a.max(b), |x, y| x.max(y)),
                ("min", a.min(b), |x, y| x.min(y)),
                (
                    "and",
                    V::select(V::and(a.gt(V::ZERO), b.lt(V::ONE)), a, b),
                    |x, y| {
                        if x > <V::Elem as Real>::ZERO && y < <V::Elem as Real>::ONE {
                            x
                        } else {
                            y
                        }
                    },
                ),
            ];
            for (name, got, f) in binary {
                for i in 0..w {
                    let want = f(a.lane(i), b.lane(i));
                    assert!(
                        same(got.lane(i), want),
                        "{name} lane {i}: {:?} vs {:?}",
                        got.lane(i),
                        want
                    );
                }
            }
        }
    }

    #[test]
    fn vector_types_are_the_scalar_operations_lane_by_lane() {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            check_against_scalar::<Wide<F32x8, 2>>();
        } else {
            eprintln!("no AVX2 here: its vector types are not checked");
        }
        if std::arch::is_x86_feature_detected!("avx512f") {
            check_against_scalar::<Wide<F64x8, 2>>();
            check_against_scalar::<Wide<F32x16, 2>>();
        } else {
            eprintln!("no AVX-512F here: its vector types are not checked");
        }
    }
}
