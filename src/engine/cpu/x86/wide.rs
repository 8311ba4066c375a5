//! [`Wide`]: K vectors of one level as one lane bundle of K × W lanes, every operation done
//! vector by vector (the same IEEE operation in every lane as the vectors' own).
//!
//! Every operation is a plain loop over the K vectors, never `array::map` or `array::from_fn`:
//! their closures are compiled without the entry point's target features, so the vector
//! intrinsics inside would not inline into them. In the release build `map` itself was not
//! inlined either: `perf` found `array::try_map`, `_mm512_storeu_ps`, `_mm512_loadu_ps`,
//! `_mm512_xor_si512`, `_mm512_castsi512_pd` and `_mm512_castps_si512` called out of line from
//! the f32 AVX-512 lane group, 35 % of the run's samples (docs/performance.md).

use crate::real::{LaneBundle, Real};
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub};

/// `K` independent vectors side by side: each operation is issued for all `K` before the
/// next, so the out-of-order core overlaps their dependency chains.
#[derive(Clone, Copy, Debug)]
pub(in crate::engine::cpu) struct Wide<V, const K: usize>([V; K]);

impl<V: Real, const K: usize> Default for Wide<V, K> {
    fn default() -> Self {
        Wide([V::ZERO; K])
    }
}

macro_rules! wide_op {
    ($tr:ident, $f:ident) => {
        impl<V: Real, const K: usize> $tr for Wide<V, K> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut r = self.0;
                for i in 0..K {
                    r[i] = $tr::$f(self.0[i], o.0[i]);
                }
                Wide(r)
            }
        }
    };
}
wide_op!(Add, add);
wide_op!(Sub, sub);
wide_op!(Mul, mul);
wide_op!(Div, div);

impl<V: Real, const K: usize> Neg for Wide<V, K> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        let mut r = self.0;
        for x in r.iter_mut() {
            *x = -*x;
        }
        Wide(r)
    }
}

impl<V: Real, const K: usize> AddAssign for Wide<V, K> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<V: Real, const K: usize> Real for Wide<V, K> {
    type Mask = [V::Mask; K];
    const ZERO: Self = Wide([V::ZERO; K]);
    const ONE: Self = Wide([V::ONE; K]);
    #[inline(always)]
    fn of(x: f64) -> Self {
        Wide([V::of(x); K])
    }
    #[inline(always)]
    fn round(self) -> Self {
        let mut r = self.0;
        for x in r.iter_mut() {
            *x = x.round();
        }
        Wide(r)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        let mut r = self.0;
        for x in r.iter_mut() {
            *x = x.abs();
        }
        Wide(r)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        let mut r = self.0;
        for (x, y) in r.iter_mut().zip(o.0) {
            *x = x.max(y);
        }
        Wide(r)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        let mut r = self.0;
        for (x, y) in r.iter_mut().zip(o.0) {
            *x = x.min(y);
        }
        Wide(r)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let mut r = self.0;
        for x in r.iter_mut() {
            *x = x.sqrt();
        }
        Wide(r)
    }
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // three arrays indexed alike, without a closure
    fn mul_add(self, a: Self, b: Self) -> Self {
        let mut r = self.0;
        for i in 0..K {
            r[i] = self.0[i].mul_add(a.0[i], b.0[i]);
        }
        Wide(r)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self::Mask {
        let mut r = [self.0[0].gt(o.0[0]); K];
        for (i, m) in r.iter_mut().enumerate().skip(1) {
            *m = self.0[i].gt(o.0[i]);
        }
        r
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Self::Mask {
        let mut r = [self.0[0].lt(o.0[0]); K];
        for (i, m) in r.iter_mut().enumerate().skip(1) {
            *m = self.0[i].lt(o.0[i]);
        }
        r
    }
    #[inline(always)]
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask {
        let mut r = a;
        for (x, y) in r.iter_mut().zip(b) {
            *x = V::and(*x, y);
        }
        r
    }
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // three arrays indexed alike, without a closure
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self {
        let mut r = a.0;
        for i in 0..K {
            r[i] = V::select(mask[i], a.0[i], b.0[i]);
        }
        Wide(r)
    }
}

impl<V: LaneBundle, const K: usize> LaneBundle for Wide<V, K> {
    type Elem = V::Elem;
    const WIDTH: usize = V::WIDTH * K;
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> V::Elem) -> Self {
        Wide(std::array::from_fn(|k| V::from_fn(|i| f(k * V::WIDTH + i))))
    }
    #[inline(always)]
    fn lane(&self, i: usize) -> V::Elem {
        self.0[i / V::WIDTH].lane(i % V::WIDTH)
    }
}
