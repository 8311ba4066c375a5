//! The floating-point abstraction shared by the f64 reference path and the f32 lanes.
//!
//! The GPU kernel (`shaders/linear.wgsl`) cannot call `cos` or `tanh` in f64 (SPIR-V's
//! GLSL.std.450 offers them in 32 bits only, and Vulkan allows 2⁻¹¹ absolute error even there),
//! so the model evaluates its few transcendental functions with the polynomials below, in both
//! precisions, on both engines. They are accurate to about 1e-12 in f64 and to the last bits of
//! f32, branch-free, and vectorise when the CPU engine runs instances in lockstep lanes.

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub};

/// A real scalar (`f32`, `f64`) or a lockstep bundle of them ([`Lanes`]).
///
/// Comparisons give a [`Real::Mask`] and [`Real::select`] picks per element, so one generic
/// function is both the scalar reference and the SIMD lane kernel.
pub trait Real:
    Copy
    + Send
    + Sync
    + Default
    + std::fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + 'static
{
    /// A per-element truth value.
    type Mask: Copy + std::fmt::Debug;
    const ZERO: Self;
    const ONE: Self;
    /// Rounds from f64 (the host's precision) to this precision, in every element.
    fn of(x: f64) -> Self;
    /// Round to nearest, ties to even (WGSL's `round`).
    fn round(self) -> Self;
    fn abs(self) -> Self;
    fn max(self, other: Self) -> Self;
    fn min(self, other: Self) -> Self;
    /// The correctly rounded square root (IEEE-754), NaN below zero.
    fn sqrt(self) -> Self;
    /// self · a + b with one rounding (IEEE-754 fusedMultiplyAdd) on every type, so that a
    /// kernel using it gives bitwise the same result on every SIMD level.
    fn mul_add(self, a: Self, b: Self) -> Self;
    fn gt(self, other: Self) -> Self::Mask;
    fn lt(self, other: Self) -> Self::Mask;
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// `a` where `mask`, else `b`.
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self;
}

/// A real scalar with conversions to the host's f64.
pub trait Scalar: Real<Mask = bool> + PartialOrd {
    fn to_f64(self) -> f64;
    fn is_finite(self) -> bool;
}

macro_rules! impl_real {
    ($t:ty, $magic:expr) => {
        impl Real for $t {
            type Mask = bool;
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            #[inline(always)]
            fn of(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn round(self) -> Self {
                // 1.5·2^(mantissa bits) shifts the fraction out: ties to even, branch-free and
                // vectorisable on any SIMD level; exact for |x| < 2^(mantissa bits − 1).
                (self + $magic) - $magic
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn max(self, other: Self) -> Self {
                if self > other {
                    self
                } else {
                    other
                }
            }
            #[inline(always)]
            fn min(self, other: Self) -> Self {
                if self < other {
                    self
                } else {
                    other
                }
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                <$t>::mul_add(self, a, b)
            }
            #[inline(always)]
            fn gt(self, other: Self) -> bool {
                self > other
            }
            #[inline(always)]
            fn lt(self, other: Self) -> bool {
                self < other
            }
            #[inline(always)]
            fn and(a: bool, b: bool) -> bool {
                a & b
            }
            #[inline(always)]
            fn select(mask: bool, a: Self, b: Self) -> Self {
                if mask {
                    a
                } else {
                    b
                }
            }
        }
        impl Scalar for $t {
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
        }
    };
}
impl_real!(f32, 12_582_912.0_f32);
impl_real!(f64, 6_755_399_441_055_744.0_f64);

/// `W` instances of a scalar in lockstep (structure of arrays): element-wise arithmetic that the
/// compiler turns into SIMD.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub struct Lanes<T, const W: usize>(pub [T; W]);

impl<T: Scalar, const W: usize> Default for Lanes<T, W> {
    fn default() -> Self {
        Lanes([T::ZERO; W])
    }
}

impl<T: Scalar, const W: usize> Lanes<T, W> {
    /// Element-wise map.
    #[inline(always)]
    pub fn map(self, f: impl Fn(T) -> T) -> Self {
        let mut out = self.0;
        for x in out.iter_mut() {
            *x = f(*x);
        }
        Lanes(out)
    }
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // two arrays indexed alike
    fn zip(self, other: Self, f: impl Fn(T, T) -> T) -> Self {
        let mut out = self.0;
        for i in 0..W {
            out[i] = f(self.0[i], other.0[i]);
        }
        Lanes(out)
    }
}

macro_rules! lanes_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<T: Scalar, const W: usize> std::ops::$tr for Lanes<T, W> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}
lanes_op!(Add, add, +);
lanes_op!(Sub, sub, -);
lanes_op!(Mul, mul, *);
lanes_op!(Div, div, /);

impl<T: Scalar, const W: usize> Neg for Lanes<T, W> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

impl<T: Scalar, const W: usize> AddAssign for Lanes<T, W> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<T: Scalar, const W: usize> Real for Lanes<T, W> {
    type Mask = [bool; W];
    const ZERO: Self = Lanes([T::ZERO; W]);
    const ONE: Self = Lanes([T::ONE; W]);
    #[inline(always)]
    fn of(x: f64) -> Self {
        Lanes([T::of(x); W])
    }
    #[inline(always)]
    fn round(self) -> Self {
        self.map(T::round)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(T::abs)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        self.zip(o, T::max)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        self.zip(o, T::min)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(T::sqrt)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        Lanes(std::array::from_fn(|i| self.0[i].mul_add(a.0[i], b.0[i])))
    }
    #[inline(always)]
    fn gt(self, o: Self) -> [bool; W] {
        std::array::from_fn(|i| self.0[i] > o.0[i])
    }
    #[inline(always)]
    fn lt(self, o: Self) -> [bool; W] {
        std::array::from_fn(|i| self.0[i] < o.0[i])
    }
    #[inline(always)]
    fn and(a: [bool; W], b: [bool; W]) -> [bool; W] {
        std::array::from_fn(|i| a[i] & b[i])
    }
    #[inline(always)]
    fn select(mask: [bool; W], a: Self, b: Self) -> Self {
        Lanes(std::array::from_fn(
            |i| if mask[i] { a.0[i] } else { b.0[i] },
        ))
    }
}

/// A bundle of lockstep lanes the engines run a model on: a scalar (one lane), [`Lanes`], or
/// the CPU engine's x86-64 vector types. Element access is for the chunk boundaries only.
pub trait LaneBundle: Real {
    /// The scalar of each lane.
    type Elem: Scalar;
    /// Lanes in the bundle.
    const WIDTH: usize;
    /// The bundle whose lane i is `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> Self::Elem) -> Self;
    /// Lane `i`.
    fn lane(&self, i: usize) -> Self::Elem;
}

impl<T: Scalar, const W: usize> LaneBundle for Lanes<T, W> {
    type Elem = T;
    const WIDTH: usize = W;
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> T) -> Self {
        Lanes(std::array::from_fn(f))
    }
    #[inline(always)]
    fn lane(&self, i: usize) -> T {
        self.0[i]
    }
}

macro_rules! scalar_bundle {
    ($t:ty) => {
        impl LaneBundle for $t {
            type Elem = $t;
            const WIDTH: usize = 1;
            #[inline(always)]
            fn from_fn(mut f: impl FnMut(usize) -> $t) -> Self {
                f(0)
            }
            #[inline(always)]
            fn lane(&self, _: usize) -> $t {
                *self
            }
        }
    };
}
scalar_bundle!(f32);
scalar_bundle!(f64);

/// A `#[repr(C)]` struct whose every field is a `T` (or an array of `T`, or another such
/// struct of `T`): a model's coefficient, state or statistics block, written once, generic over
/// its scalar. Its layout is then exactly `[T; size_of::<Self>() / size_of::<T>()]`, so the same
/// struct is the f64 host value, the f32 or f64 GPU buffer element (`bytemuck::Pod` where `T`
/// is) and the CPU lane bundle, and [`pack`] converts between them field by field without a
/// field list.
///
/// # Safety
///
/// Implement it only for `#[repr(C)]` structs made of `T` alone, as described.
pub unsafe trait Reals<T>: Copy {}

/// The reals of `value`, in field order.
pub fn reals_of<S: Reals<f64>>(value: &S) -> &[f64] {
    let n = std::mem::size_of::<S>() / std::mem::size_of::<f64>();
    // SAFETY: `Reals<f64>` promises that `S` is laid out as `[f64; n]`.
    unsafe { std::slice::from_raw_parts((value as *const S).cast::<f64>(), n) }
}

/// Packs the f64 values of `parts` (one per lane) into the same struct on the lane bundle `V`:
/// field f of lane i is `parts[i]`'s field f rounded to `V::Elem`. With `V` = `f32` and one part
/// it is the cast to f32 that the GPU uploads; with a [`Lanes`] bundle it is the CPU's lockstep
/// group. `S` and `D` must be the same struct at f64 and at `V` (checked by their sizes).
pub fn pack<S: Reals<f64>, D: Reals<V>, V: LaneBundle>(parts: &[S]) -> D {
    let fields = std::mem::size_of::<S>() / std::mem::size_of::<f64>();
    assert_eq!(
        std::mem::size_of::<D>(),
        fields * std::mem::size_of::<V>(),
        "pack: the source and destination are not the same struct of reals"
    );
    assert_eq!(parts.len(), V::WIDTH, "pack: one part per lane");
    let reals: Vec<&[f64]> = parts.iter().map(reals_of).collect();
    let bundles: Vec<V> = (0..fields)
        .map(|f| V::from_fn(|i| <V::Elem>::of(reals[i][f])))
        .collect();
    // SAFETY: `D: Reals<V>` is laid out as `[V; fields]` (sizes checked above), and `bundles`
    // holds exactly that many initialised `V`.
    unsafe { std::ptr::read_unaligned(bundles.as_ptr().cast::<D>()) }
}

/// cos(2π p) for any real `p` (in cycles).
///
/// Range reduction to r ∈ [−¼, ¼] cycle by symmetry, then the Taylor series of cos to y¹⁶
/// (|y| ≤ π/2, truncation error < 6e-13).
#[inline(always)]
pub fn cos_cycles<T: Real>(p: T) -> T {
    let r = p - p.round(); // [−½, ½]
    let a = r.abs(); // [0, ½]
    let flip = a.gt(T::of(0.25));
    let a = T::select(flip, T::of(0.5) - a, a); // [0, ¼]
    let y = T::of(std::f64::consts::TAU) * a;
    let y2 = y * y;
    // Horner in y²: Σ (−1)^k y^{2k} / (2k)!, k = 0..8
    let mut c = T::of(1.0 / 20_922_789_888_000.0); // 1/16!
    c = c.mul_add(y2, T::of(-1.0 / 87_178_291_200.0)); // −1/14!
    c = c.mul_add(y2, T::of(1.0 / 479_001_600.0)); // 1/12!
    c = c.mul_add(y2, T::of(-1.0 / 3_628_800.0)); // −1/10!
    c = c.mul_add(y2, T::of(1.0 / 40_320.0)); // 1/8!
    c = c.mul_add(y2, T::of(-1.0 / 720.0)); // −1/6!
    c = c.mul_add(y2, T::of(1.0 / 24.0)); // 1/4!
    c = c.mul_add(y2, T::of(-0.5)); // −1/2!
    c = c.mul_add(y2, T::ONE);
    T::select(flip, -c, c)
}

/// sin(2π p) for any real `p` (in cycles): cos(2π (p − ¼)).
#[inline(always)]
pub fn sin_cycles<T: Real>(p: T) -> T {
    cos_cycles(p - T::of(0.25))
}

/// tanh(x), branch-free, for any finite x.
///
/// tanh|x| = (1 − e)/(1 + e) with e = exp(−2|x|), |x| clamped to 20 (tanh 20 = 1 − 8e-18).
/// exp(y) for y ∈ [−40, 0] is (exp(y/64))⁶⁴: the Taylor series of exp to order 12 on
/// [−0.625, 0] (error 4e-13) and six squarings (relative error × 64: 2e-11).
#[inline(always)]
pub fn tanh<T: Real>(x: T) -> T {
    let ax = x.abs().min(T::of(20.0));
    let y = ax * T::of(-2.0 / 64.0);
    let mut e = T::of(1.0 / 479_001_600.0); // 1/12!
    e = e.mul_add(y, T::of(1.0 / 39_916_800.0));
    e = e.mul_add(y, T::of(1.0 / 3_628_800.0));
    e = e.mul_add(y, T::of(1.0 / 362_880.0));
    e = e.mul_add(y, T::of(1.0 / 40_320.0));
    e = e.mul_add(y, T::of(1.0 / 5_040.0));
    e = e.mul_add(y, T::of(1.0 / 720.0));
    e = e.mul_add(y, T::of(1.0 / 120.0));
    e = e.mul_add(y, T::of(1.0 / 24.0));
    e = e.mul_add(y, T::of(1.0 / 6.0));
    e = e.mul_add(y, T::of(0.5));
    e = e.mul_add(y, T::ONE);
    e = e.mul_add(y, T::ONE);
    for _ in 0..6 {
        e = e * e;
    }
    let t = (T::ONE - e) / (T::ONE + e);
    T::select(x.lt(T::ZERO), -t, t)
}

/// (sin x, cos x) for x in rad, to about one ulp (the f64 reference path's `f64::sin_cos` to
/// a few ulp), branch-free.
///
/// Range reduction x = n π/2 + r with n = round(2x/π) and π/2 in two parts subtracted by fused
/// multiply-adds (accurate for |x| up to about 1e6 rad), then fdlibm's minimax kernels on
/// |r| ≤ π/4 (their error below 2⁻⁵⁸ there) and the quadrant by selects. For f64; in f32 it is
/// accurate to f32's rounding.
#[inline(always)]
pub fn sin_cos<T: Real>(x: T) -> (T, T) {
    const PIO2_HI: f64 = std::f64::consts::FRAC_PI_2; // π/2 rounded to f64
    const PIO2_LO: f64 = 6.123_233_995_736_766e-17; // π/2 − PIO2_HI
    let n = (x * T::of(std::f64::consts::FRAC_2_PI)).round();
    let r = (-n).mul_add(T::of(PIO2_HI), x);
    let r = (-n).mul_add(T::of(PIO2_LO), r);
    let z = r * r;
    // fdlibm __kernel_sin: r + r³ (S1 + z (S2 + … + z S6)).
    let ps = T::of(2.755_731_370_707_006_8e-6)
        + z * (T::of(-2.505_076_025_340_686_3e-8) + z * T::of(1.589_690_995_211_55e-10));
    let ps = T::of(8.333_333_333_322_49e-3) + z * (T::of(-1.984_126_982_985_795e-4) + z * ps);
    let sin_r = r + z * r * (T::of(-1.666_666_666_666_663_2e-1) + z * ps);
    // fdlibm/musl __cos: 1 − z/2 + z² (C1 + z (C2 + … + z C6)), with the rounding of 1 − z/2
    // carried.
    let w = z * z;
    let pc = z
        * (T::of(f64::from_bits(0x3FA5_5555_5555_554C)) // C1 = 4.16666666666666019037e-2
            + z * (T::of(-1.388_888_888_887_411e-3) + z * T::of(2.480_158_728_947_673e-5)))
        + w * w
            * (T::of(-2.755_731_435_139_066_3e-7)
                + z * (T::of(2.087_572_321_298_175e-9) + z * T::of(-1.135_964_755_778_819_5e-11)));
    let hz = T::of(0.5) * z;
    let one_minus = T::ONE - hz;
    let cos_r = one_minus + (((T::ONE - one_minus) - hz) + z * pc);
    // Quadrant q = n mod 4 in {−2, −1, 0, 1, 2}: (sin, cos) = (s, c), (c, −s), (−s, −c), (−c, s).
    let q = n - T::of(4.0) * (n * T::of(0.25)).round();
    let odd = T::and(q.abs().gt(T::of(0.5)), q.abs().lt(T::of(1.5)));
    let (s, c) = (T::select(odd, cos_r, sin_r), T::select(odd, sin_r, cos_r));
    let s = T::select(q.gt(T::of(1.5)), -s, s);
    let s = T::select(q.lt(T::of(-0.5)), -s, s);
    let c = T::select(q.gt(T::of(0.5)), -c, c);
    (s, T::select(q.lt(T::of(-1.5)), -c, c))
}

/// tanh x to a few ulp (the f64 reference path's `f64::tanh`), branch-free, for any x (NaN
/// gives NaN).
///
/// tanh|x| = −m / (2 + m) with m = expm1(−2|x|), |x| clamped to 20 (where tanh rounds to 1).
/// expm1(y) = 2^k (1 + p) − 1 with k = round(y / ln 2), r = y − k ln 2 (|r| ≤ ln 2 / 2, ln 2 in
/// two parts) and p = expm1(r) by its Taylor series to r¹³ (truncation below 1e-17 relative);
/// 2^k, k ∈ [−58, 0], is built exactly from the bits of −k by selects. Unlike [`tanh`] (2e-11)
/// this keeps the friction term of the nonlinear frame at the f64 reference's rounding.
#[inline(always)]
pub fn tanh_precise<T: Real>(x: T) -> T {
    const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000); // 6.93147180369123816490e-1
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let ax = T::of(20.0).min(x.abs()); // NaN stays NaN
    let y = T::of(-2.0) * ax;
    let k = (y * T::of(std::f64::consts::LOG2_E)).round();
    let r = (-k).mul_add(T::of(LN2_HI), y);
    let r = (-k).mul_add(T::of(LN2_LO), r);
    let mut p = T::of(1.0 / 6_227_020_800.0); // 1/13!
    for f in [
        479_001_600.0,
        39_916_800.0,
        3_628_800.0,
        362_880.0,
        40_320.0,
        5_040.0,
        720.0,
        120.0,
        24.0,
        6.0,
        2.0,
        1.0,
    ] {
        p = p.mul_add(r, T::of(1.0 / f));
    }
    let p = p * r; // expm1(r)
    let mut m = -k;
    let mut scale = T::ONE;
    for bit in [32.0, 16.0, 8.0, 4.0, 2.0, 1.0] {
        let set = m.gt(T::of(bit - 0.5));
        m = T::select(set, m - T::of(bit), m);
        scale = T::select(set, scale * T::of(2f64.powi(-(bit as i32))), scale);
    }
    let em1 = scale.mul_add(p, scale - T::ONE);
    let t = -em1 / (T::of(2.0) + em1);
    T::select(x.lt(T::ZERO), -t, t)
}

/// The instruction set the CPU engine's vector code is compiled for, chosen at run time: the
/// lane groups of [`crate::engine::cpu::run_linear`] and the dynamic rail's modal sums
/// ([`crate::integrate::coupled::ModalNewmark`]).
///
/// The step is the same generic function on every level, and every level gives bitwise the
/// same results (IEEE-754 add, sub, mul, div, compare, select and the fused multiply-add of
/// [`Real::mul_add`] are exactly rounded on each; nothing is reassociated), so the choice only
/// changes the speed. `PANTOSWEEP_CPU_SIMD=portable|avx2|avx512` lowers the level (for tests
/// and comparisons); it never raises it beyond what the processor has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum SimdLevel {
    /// [`Lanes`] of [`crate::engine::cpu::LANES`] elements; the compiler vectorises what it can (SSE2 on x86-64).
    Portable,
    /// x86-64-v3 (AVX2, FMA, BMI1/2, F16C, LZCNT, MOVBE: `pulp`'s V3 set): groups of 8 f64 or
    /// 16 f32 instances.
    Avx2,
    /// x86-64-v4 (the above and AVX-512F/BW/CD/DQ/VL: `pulp`'s V4 set): groups of 16 f64 or 32
    /// f32 instances.
    Avx512,
}

impl SimdLevel {
    /// The best level this processor has, lowered by `PANTOSWEEP_CPU_SIMD`.
    ///
    /// In the library's own unit-test build it is always [`SimdLevel::Portable`]: that build
    /// compiles no x86 entry point (the lane groups of `x86::entry`), so that it
    /// compiles in a fraction of the time; the levels are checked against each other in
    /// `tests/it/engine_cpu.rs`, on the library as users build it.
    pub fn detect() -> Self {
        #[cfg(all(target_arch = "x86_64", not(test)))]
        let best = if pulp::x86::V4::try_new().is_some() {
            SimdLevel::Avx512
        } else if pulp::x86::V3::try_new().is_some() {
            SimdLevel::Avx2
        } else {
            SimdLevel::Portable
        };
        #[cfg(not(all(target_arch = "x86_64", not(test))))]
        let best = SimdLevel::Portable;
        best.min(Self::asked().ok().flatten().unwrap_or(SimdLevel::Avx512))
    }

    /// The level `PANTOSWEEP_CPU_SIMD` asks for: `None` when unset; an error naming the variable
    /// and the known values for any other value (the command line checks it before it runs).
    pub fn asked() -> Result<Option<Self>, String> {
        let Some(value) = std::env::var_os("PANTOSWEEP_CPU_SIMD") else {
            return Ok(None);
        };
        let value = value.to_string_lossy();
        [SimdLevel::Portable, SimdLevel::Avx2, SimdLevel::Avx512]
            .into_iter()
            .find(|l| l.name() == value)
            .map(Some)
            .ok_or_else(|| {
                format!(
                    "PANTOSWEEP_CPU_SIMD = {value:?}: known levels are portable, avx2, avx512 \
                     (it lowers the CPU engine's SIMD level; unset it for the best one)"
                )
            })
    }

    /// Every level this processor can run, lowest first.
    pub fn available() -> Vec<Self> {
        let best = Self::detect();
        [SimdLevel::Portable, SimdLevel::Avx2, SimdLevel::Avx512]
            .into_iter()
            .filter(|l| *l <= best)
            .collect()
    }

    /// `portable`, `avx2` or `avx512`.
    pub fn name(self) -> &'static str {
        match self {
            SimdLevel::Portable => "portable",
            SimdLevel::Avx2 => "avx2",
            SimdLevel::Avx512 => "avx512",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cos_and_sin_match_std_in_f64() {
        for i in -4000..4000 {
            let p = i as f64 * 0.001_37 + 0.000_3;
            let exact = (std::f64::consts::TAU * p).cos();
            assert!((cos_cycles(p) - exact).abs() < 1e-12, "cos at p = {p}");
            let exact = (std::f64::consts::TAU * p).sin();
            assert!((sin_cycles(p) - exact).abs() < 1e-12, "sin at p = {p}");
        }
    }

    #[test]
    fn sin_cos_and_tanh_precise_are_within_a_few_ulp_of_std() {
        let ulps = |a: f64, b: f64| (a - b).abs() / (f64::EPSILON * b.abs().max(f64::MIN_POSITIVE));
        let (mut worst_sc, mut worst_t) = (0.0_f64, 0.0_f64);
        for i in -20_000..20_000 {
            let x = i as f64 * 7.31e-4 + 1.3e-7;
            let (s, c) = sin_cos(x);
            // Absolute in units of the result's scale near zeros of sin/cos.
            worst_sc = worst_sc.max((s - x.sin()).abs().max((c - x.cos()).abs()) / f64::EPSILON);
            let t = tanh_precise(x * 3.0);
            worst_t = worst_t.max(ulps(t, (x * 3.0).tanh()));
        }
        for x in [1e-300, -1e-20, 1e-9, 0.3, -0.35, 0.35, 19.5, 25.0, -700.0] {
            worst_t = worst_t.max(ulps(tanh_precise(x), x.tanh()));
        }
        assert!(worst_sc <= 2.0, "sin_cos: {worst_sc} eps");
        assert!(worst_t <= 4.0, "tanh_precise: {worst_t} ulp");
        assert!(tanh_precise(f64::NAN).is_nan() && sin_cos(f64::NAN).0.is_nan());
        assert_eq!(tanh_precise(0.0), 0.0);
        assert_eq!(tanh_precise(40.0), 1.0);
        assert_eq!(tanh_precise(-40.0), -1.0);
    }

    #[test]
    fn cos_in_f32_is_accurate_to_a_few_ulp() {
        for i in 0..2000 {
            let p = i as f32 * 0.000_61;
            let exact = (std::f64::consts::TAU * p as f64).cos();
            assert!(
                (cos_cycles(p) as f64 - exact).abs() < 5e-7,
                "cos at p = {p}"
            );
        }
    }

    #[test]
    fn tanh_matches_std() {
        for i in -3000..3000 {
            let x = i as f64 * 0.011;
            assert!((tanh(x) - x.tanh()).abs() < 1e-10, "tanh at x = {x}");
            assert!(
                (tanh(x as f32) as f64 - x.tanh()).abs() < 2e-6,
                "f32 tanh at {x}"
            );
        }
    }
}

#[cfg(test)]
mod lane_tests {
    use super::*;

    #[test]
    #[allow(clippy::needless_range_loop)] // lanes and inputs indexed alike
    fn lanes_agree_with_scalars_elementwise() {
        let xs = [-3.7_f64, -0.5, 0.25, 0.49, 0.5, 1.5, 2.5, 11.3];
        let lanes = Lanes(xs);
        let c = cos_cycles(lanes);
        let t = tanh(lanes);
        let r = lanes.round();
        for i in 0..8 {
            assert_eq!(c.0[i], cos_cycles(xs[i]));
            assert_eq!(t.0[i], tanh(xs[i]));
            assert_eq!(r.0[i], xs[i].round_ties_even());
        }
    }
}
