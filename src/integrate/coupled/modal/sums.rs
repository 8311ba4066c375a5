//! The modal loops of one load's step, vectorised over the modes.
//!
//! [`super::ModalNewmark`]'s predictor and corrector of one load walk the modes in chunks of
//! [`WIDTH`]. Each sum keeps `WIDTH` partial sums, one per position in the chunk (the modes past
//! the last whole chunk add into the first positions), reduced at the end in a fixed pairwise
//! order ([`reduce`]). The arithmetic is fixed by the source: IEEE add, sub and mul only, nothing
//! fused and nothing reassociated by the compiler. So every [`SimdLevel`] gives bitwise the same
//! result, and the level only chooses the instructions that carry it: one AVX-512F register per chunk on
//! x86-64 (`x86`), the portable lanes (which the compiler vectorises for the baseline)
//! otherwise. Against a sum in mode order the results
//! differ by rounding only: `tests/it/rail_coupled.rs` checks the step's uplift from these sums
//! against the rail's position summed in mode order (within 1e-15 m), the corrector against
//! Newmark's update written mode by mode (bitwise) and whole runs across the levels (bitwise).
//!
//! The modal state and the tables are read at unit stride: the state per mode, the element's
//! values per dof ([`DynamicRail::element_dofs`](crate::model::rail_dynamic::DynamicRail::element_dofs))
//! and the bracket's per mode.

use super::Prediction;
use crate::real::{Lanes, SimdLevel};
use std::ops::{Add, AddAssign, Mul, Sub};

/// Modes per chunk: one AVX-512 register of f64, two AVX2 ones.
pub(super) const WIDTH: usize = 8;

/// `WIDTH` modes' values as one vector: the portable [`Lanes`], or a level's registers
/// (`x86`). Every operation is the IEEE operation on each element.
pub(super) trait Chunk:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + AddAssign
{
    fn splat(x: f64) -> Self;
    fn load(v: &[f64; WIDTH]) -> Self;
    fn store(self, v: &mut [f64; WIDTH]);
}

impl Chunk for Lanes<f64, WIDTH> {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Lanes([x; WIDTH])
    }
    #[inline(always)]
    fn load(v: &[f64; WIDTH]) -> Self {
        Lanes(*v)
    }
    #[inline(always)]
    fn store(self, v: &mut [f64; WIDTH]) {
        *v = self.0;
    }
}

/// The whole chunk of `v` from mode `j0` (`j0 + WIDTH ≤ v.len()`).
#[inline(always)]
fn chunk<V: Chunk>(v: &[f64], j0: usize) -> V {
    V::load(v[j0..j0 + WIDTH].try_into().expect("a whole chunk"))
}

/// Writes a whole chunk back from mode `j0`.
#[inline(always)]
fn store<V: Chunk>(v: &mut [f64], j0: usize, c: V) {
    c.store((&mut v[j0..j0 + WIDTH]).try_into().expect("a whole chunk"));
}

/// The sum of `WIDTH` partial sums, pairwise: ((0+4)+(2+6)) + ((1+5)+(3+7)).
#[inline(always)]
fn reduce(a: [f64; WIDTH]) -> f64 {
    ((a[0] + a[4]) + (a[2] + a[6])) + ((a[1] + a[5]) + (a[3] + a[7]))
}

/// What both loops read: the step's coefficients (A_j − 1, B_j, C_j) and the load's element.
#[derive(Clone, Copy)]
pub(super) struct Load<'a> {
    pub coef_a: &'a [f64],
    pub coef_b: &'a [f64],
    pub coef_c: &'a [f64],
    /// The element's values per dof ([`crate::model::rail_dynamic::DynamicRail::element_dofs`]).
    pub dofs: [&'a [f64]; 4],
    /// The Hermite shape functions at the load.
    pub n: [f64; 4],
}

impl Load<'_> {
    /// The number of modes, every slice's length (checked, so that the loops index without
    /// further checks).
    #[inline(always)]
    fn modes(&self, state: [usize; 3]) -> usize {
        let m = self.coef_a.len();
        let lengths = [self.coef_b.len(), self.coef_c.len()];
        let dofs = self.dofs.map(<[f64]>::len);
        assert!(lengths.iter().chain(&dofs).chain(&state).all(|&l| l == m));
        m
    }

    /// φ_j(x) of the modes of the chunk from `j0`: n · (the element's four dof values).
    #[inline(always)]
    fn shapes<V: Chunk>(&self, j0: usize) -> V {
        let n = self.n.map(V::splat);
        let d = &self.dofs;
        n[0] * chunk::<V>(d[0], j0)
            + n[1] * chunk::<V>(d[1], j0)
            + n[2] * chunk::<V>(d[2], j0)
            + n[3] * chunk::<V>(d[3], j0)
    }

    /// φ_j(x) of mode `j`, in the order of [`Self::shapes`].
    #[inline(always)]
    fn shape(&self, j: usize) -> f64 {
        let (n, d) = (&self.n, &self.dofs);
        n[0] * d[0][j] + n[1] * d[1][j] + n[2] * d[2][j] + n[3] * d[3][j]
    }
}

/// The predictor's four sums ([`Prediction`]) over the modes of state (q, q̇, q̈), watched at the
/// bracket whose modal values are `bracket`. The whole chunks run as vectors; the last
/// `m mod WIDTH` modes add into the first positions of the partial sums.
#[inline(always)]
fn predict_sums<V: Chunk>(
    l: &Load,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    bracket: &[f64],
) -> Prediction {
    let m = l.modes([q.len(), qd.len(), qdd.len()]);
    assert_eq!(bracket.len(), m);
    let whole = m - m % WIDTH;
    let mut acc = [V::splat(0.0); 4];
    for j0 in (0..whole).step_by(WIDTH) {
        let p: V = l.shapes(j0);
        let (a, b, c) = (
            chunk::<V>(l.coef_a, j0),
            chunk::<V>(l.coef_b, j0),
            chunk::<V>(l.coef_c, j0),
        );
        let (q, qd, qdd, pb) = (
            chunk::<V>(q, j0),
            chunk::<V>(qd, j0),
            chunk::<V>(qdd, j0),
            chunk::<V>(bracket, j0),
        );
        let y = q + (a * q + b * qd + c * qdd);
        let pc = p * c;
        acc[0] += p * y;
        acc[1] += p * pc;
        acc[2] += pb * y;
        acc[3] += pb * pc;
    }
    let mut acc = acc.map(|v| {
        let mut a = [0.0; WIDTH];
        v.store(&mut a);
        a
    });
    for j in whole..m {
        let (p, c, k) = (l.shape(j), l.coef_c[j], j - whole);
        let y = q[j] + (l.coef_a[j] * q[j] + l.coef_b[j] * qd[j] + c * qdd[j]);
        let pc = p * c;
        acc[0][k] += p * y;
        acc[1][k] += p * pc;
        acc[2][k] += bracket[j] * y;
        acc[3][k] += bracket[j] * pc;
    }
    Prediction {
        phi_y: reduce(acc[0]),
        compliance: reduce(acc[1]),
        bracket_y: reduce(acc[2]),
        bracket_coupling: reduce(acc[3]),
    }
}

/// The corrector: advances (q, q̇, q̈) to t_{n+1} under the force `force` \[N\] at the load
/// (a0 = 4/Δt², a1 = 4/Δt, Δt/2), each mode by the same operations in a chunk or in the tail.
#[inline(always)]
fn correct_modes<V: Chunk>(
    l: &Load,
    (a0, a1, half_dt): (f64, f64, f64),
    force: f64,
    q: &mut [f64],
    qd: &mut [f64],
    qdd: &mut [f64],
) {
    let m = l.modes([q.len(), qd.len(), qdd.len()]);
    let whole = m - m % WIDTH;
    let (va0, va1, vhalf, vforce) = (
        V::splat(a0),
        V::splat(a1),
        V::splat(half_dt),
        V::splat(force),
    );
    for j0 in (0..whole).step_by(WIDTH) {
        let p: V = l.shapes(j0);
        let (a, b, c) = (
            chunk::<V>(l.coef_a, j0),
            chunk::<V>(l.coef_b, j0),
            chunk::<V>(l.coef_c, j0),
        );
        let (qc, qdc, qddc) = (chunk::<V>(q, j0), chunk::<V>(qd, j0), chunk::<V>(qdd, j0));
        let dq = a * qc + b * qdc + c * (qddc + p * vforce);
        let a_new = va0 * dq - va1 * qdc - qddc;
        store(qd, j0, qdc + vhalf * (qddc + a_new));
        store(q, j0, qc + dq);
        store(qdd, j0, a_new);
    }
    for j in whole..m {
        let p = l.shape(j);
        let dq = l.coef_a[j] * q[j] + l.coef_b[j] * qd[j] + l.coef_c[j] * (qdd[j] + p * force);
        let a_new = a0 * dq - a1 * qd[j] - qdd[j];
        qd[j] += half_dt * (qdd[j] + a_new);
        q[j] += dq;
        qdd[j] = a_new;
    }
}

/// A loop over the modes, run on a [`Chunk`] type.
trait Kernel {
    type Output;
    fn run<V: Chunk>(self) -> Self::Output;
}

/// Runs `k` at `level`: on AVX-512F registers (`x86`) at [`SimdLevel::Avx512`] where the
/// processor has them, else on the portable [`Lanes`]. The AVX2 level runs the portable lanes
/// too: two AVX registers per chunk measured 0.42× the portable lanes on the project's 2-core
/// AMD EPYC (docs/performance.md, "The dynamic rail's modal loops").
#[inline(always)]
fn at_level<K: Kernel>(level: SimdLevel, k: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    if level >= SimdLevel::Avx512 && std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: AVX-512F was detected.
        return unsafe { x86::avx512(k) };
    }
    let _ = level;
    k.run::<Lanes<f64, WIDTH>>()
}

/// [`Chunk`] on x86-64 registers, and the loops compiled with their features. Each operation is
/// one intrinsic, the IEEE operation of the portable lanes on each element.
#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{Chunk, Kernel, WIDTH};
    use std::arch::x86_64::*;
    use std::ops::{Add, AddAssign, Mul, Sub};

    /// One `__m512d`; built only inside [`avx512`].
    #[derive(Clone, Copy)]
    pub(super) struct Z8(__m512d);

    /// The arithmetic of a register type: each operation one intrinsic on each register.
    macro_rules! ops {
        ($t:ident, $add:ident, $sub:ident, $mul:ident, $($i:tt),+) => {
            impl Add for $t {
                type Output = Self;
                #[inline(always)]
                fn add(self, o: Self) -> Self {
                    // SAFETY: the type exists only inside its level's `#[target_feature]` fn.
                    unsafe { $t($($add(self.$i, o.$i)),+) }
                }
            }
            impl Sub for $t {
                type Output = Self;
                #[inline(always)]
                fn sub(self, o: Self) -> Self {
                    // SAFETY: as for `add`.
                    unsafe { $t($($sub(self.$i, o.$i)),+) }
                }
            }
            impl Mul for $t {
                type Output = Self;
                #[inline(always)]
                fn mul(self, o: Self) -> Self {
                    // SAFETY: as for `add`.
                    unsafe { $t($($mul(self.$i, o.$i)),+) }
                }
            }
            impl AddAssign for $t {
                #[inline(always)]
                fn add_assign(&mut self, o: Self) {
                    *self = *self + o;
                }
            }
        };
    }
    ops!(Z8, _mm512_add_pd, _mm512_sub_pd, _mm512_mul_pd, 0);

    impl Chunk for Z8 {
        #[inline(always)]
        fn splat(x: f64) -> Self {
            // SAFETY: as for `add`.
            unsafe { Z8(_mm512_set1_pd(x)) }
        }
        #[inline(always)]
        fn load(v: &[f64; WIDTH]) -> Self {
            // SAFETY: `v` holds 8 f64; as for `add`.
            unsafe { Z8(_mm512_loadu_pd(v.as_ptr())) }
        }
        #[inline(always)]
        fn store(self, v: &mut [f64; WIDTH]) {
            // SAFETY: `v` holds 8 f64; as for `add`.
            unsafe { _mm512_storeu_pd(v.as_mut_ptr(), self.0) }
        }
    }

    /// `k` on [`Z8`]. Safety: the processor has AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn avx512<K: Kernel>(k: K) -> K::Output {
        k.run::<Z8>()
    }
}

/// [`predict_sums`]' arguments.
struct Predict<'a> {
    l: &'a Load<'a>,
    state: (&'a [f64], &'a [f64], &'a [f64]),
    bracket: &'a [f64],
}

impl Kernel for Predict<'_> {
    type Output = Prediction;
    #[inline(always)]
    fn run<V: Chunk>(self) -> Prediction {
        let (q, qd, qdd) = self.state;
        predict_sums::<V>(self.l, q, qd, qdd, self.bracket)
    }
}

/// [`correct_modes`]' arguments.
struct Correct<'a> {
    l: &'a Load<'a>,
    steps: (f64, f64, f64),
    force: f64,
    state: (&'a mut [f64], &'a mut [f64], &'a mut [f64]),
}

impl Kernel for Correct<'_> {
    type Output = ();
    #[inline(always)]
    fn run<V: Chunk>(self) {
        let (q, qd, qdd) = self.state;
        correct_modes::<V>(self.l, self.steps, self.force, q, qd, qdd)
    }
}

/// [`predict_sums`] at `level`.
pub(super) fn predict(
    level: SimdLevel,
    l: &Load,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    bracket: &[f64],
) -> Prediction {
    let state = (q, qd, qdd);
    at_level(level, Predict { l, state, bracket })
}

/// [`correct_modes`] at `level`.
pub(super) fn correct(
    level: SimdLevel,
    l: &Load,
    steps: (f64, f64, f64),
    force: f64,
    state: (&mut [f64], &mut [f64], &mut [f64]),
) {
    at_level(
        level,
        Correct {
            l,
            steps,
            force,
            state,
        },
    )
}
