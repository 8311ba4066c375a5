//! Signal conditioning of the contact force as a line test's measurement chain applies it
//! (docs/model.md §9; EN 50317/50318 practice).
//!
//! # The low-pass: causal digital Butterworth
//!
//! [`Butterworth`] is the order-N (1 ≤ N ≤ [`MAX_ORDER`]) Butterworth low-pass at cut-off f_c
//! for samples at rate f_s = 1/Δt, made digital by the bilinear transform with the cut-off
//! pre-warped, so that the digital filter is −3 dB exactly at f_c:
//!
//! ```text
//! s = (1/K) (1 − z⁻¹)/(1 + z⁻¹)   (s in units of the analogue cut-off),   K = tan(π f_c / f_s)
//! |H(e^{jωT})|² = 1 / (1 + (tan(ωT/2) / tan(ω_c T/2))^{2N}),   T = 1/f_s, ω_c = 2π f_c
//! ```
//!
//! The analogue poles s_k = exp(jπ (2k + N − 1) / (2N)), k = 1 … N, pair into second-order
//! sections s² + 2 sin((2k − 1)π / (2N)) s + 1 (k = 1 … ⌊N/2⌋), plus s + 1 for odd N. Each maps to
//!
//! ```text
//! H_k(z) = K² (1 + z⁻¹)² / [(1 + b K + K²) + 2 (K² − 1) z⁻¹ + (1 − b K + K²) z⁻²],   b = 2 sin(…)
//! H_1(z) = K (1 + z⁻¹) / [(1 + K) + (K − 1) z⁻¹]                                     (odd N)
//! ```
//!
//! each with unit gain at DC (z = 1), and the filter is their cascade, run sample by sample as
//! state-variable sections ([`SectionState`], below). It is **single-pass (causal)**, as a measurement chain is, not
//! zero-phase: the filtered force lags the force by the filter's group delay, at low frequency
//! τ(0) = 1 / (Ω_c sin(π/2N)) with Ω_c = 2 f_s K the pre-warped cut-off in rad/s
//! ([`Butterworth::dc_group_delay`]: 31 ms for N = 6 at 20 Hz). That moves no statistic of a
//! stationary force but shifts where events fall against the span window.
//!
//! The filter is run over the whole F_c history from [`ButterworthState::steady_state`] of its
//! first sample, so a constant force passes unchanged from the first step on.
//!
//! ## The realisation, and precision
//!
//! Each section runs as the trapezoidal (topology-preserving) state-variable filter: with
//! g = K and k = b (the section's damping, 2 sin(…); for the first-order section its own form),
//! two registers (ic1, ic2) per section and
//!
//! ```text
//! v3 = x − ic2,   v1 = p ic1 + q v3,   v2 = ic2 + r ic1 + t v3,   y = v2
//! ic1 ← 2 v1 − ic1,   ic2 ← m (2 v2 − ic2)
//! second order:  p = 1/(1 + g(g + k)),  q = r = g p,  t = g q,   m = 1
//! first order:   p = q = r = 0,  t = g/(1 + g),                   m = 1
//! identity:      p = q = r = 0,  t = 1,  m = 0   (y = x bit for bit: the padding of lanes)
//! ```
//!
//! which is the bilinear transform of the same analogue section, H_k(z) above, exactly in exact
//! arithmetic. A constant input from the steady state (ic1 = 0, ic2 = x0) passes bit for bit in any
//! precision. The transposed direct form II that came before it amplified its registers'
//! rounding by about 1/4K² per section (4K² = 1.6e-4 for 20 Hz at Δt = 1e-4 s): ~1e-4 of the
//! signal in f32, which on the GPU's f32 metro runs took σ 1.5e-3 away from the f64 CPU
//! (`tests/it/gpu_models.rs`). The state-variable form's registers hold the output and its
//! scaled derivative, whose rounding is amplified by about 1/K instead, and the coefficients'
//! rounding moves the poles by O(ε K) rather than O(ε). `tests/it/lowpass.rs` measures both
//! precisions' floors. In f32 the engines still filter the deviation F_c − F_s, so that the
//! floor applies to the vibration rather than to the static force.

use crate::real::{Lanes, Real, Scalar};
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;

/// The highest order accepted.
pub const MAX_ORDER: usize = 10;
/// The order of a line test's filter unless the user sets one.
pub const DEFAULT_ORDER: usize = 6;
/// Second-order sections of the highest order.
pub const MAX_SECTIONS: usize = MAX_ORDER.div_ceil(2);

/// The parameter keys the filter's inputs come from.
pub const KEY_ORDER: &str = "simulation.lowpass_order";
pub const KEY_CUTOFF: &str = "simulation.lowpass_hz";
pub const KEY_SAMPLE_STEP: &str = "simulation.dt";

/// A filter that cannot be built, naming the key at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterError {
    #[error("key `{key}` = {value}: {reason}")]
    Invalid {
        key: &'static str,
        value: String,
        reason: String,
    },
}

/// The numerator of a section with denominator 1 + a1 z⁻¹ + a2 z⁻² and numerator shape `w`
/// ((1 + z⁻¹)² or 1 + z⁻¹, weights summing to `w_sum`): w · (1 + a1 + a2)/Σw, whose DC gain is 1
/// exactly (the w_i and 1/Σw are powers of two or 3 = 1 + 2, and for poles near z = 1 the sum
/// 1 + a1 + a2 is exact by Sterbenz' lemma). Analytically (1 + a1 + a2)/Σw = K²/a0 (or K/(1 + K));
/// formed so, the transfer function [`Butterworth::response`] describes has unit DC gain to the
/// last bit, as the running sections do.
fn unit_dc_numerator(w: [f64; 3], w_sum: f64, a1: f64, a2: f64) -> [f64; 3] {
    let g = (1.0 + a1 + a2) / w_sum;
    w.map(|w| w * g)
}

/// One section y_n = b0 x_n + b1 x_{n−1} + b2 x_{n−2} − a1 y_{n−1} − a2 y_{n−2} (a first-order
/// section has b2 = a2 = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    pub b0: f64,
    pub b1: f64,
    pub b2: f64,
    pub a1: f64,
    pub a2: f64,
}

impl Biquad {
    /// Whether this is a first-order section.
    pub fn is_first_order(&self) -> bool {
        self.a2 == 0.0 && self.b2 == 0.0 && self.b1 != 0.0
    }

    /// H(z) at `z_inv` = z⁻¹.
    pub fn response(&self, z_inv: Complex64) -> Complex64 {
        let num = self.b0 + z_inv * (self.b1 + z_inv * self.b2);
        let den = 1.0 + z_inv * (self.a1 + z_inv * self.a2);
        num / den
    }

    /// The section's poles: the roots of z² + a1 z + a2 (one root, −a1, for a first-order one).
    pub fn poles(&self) -> Vec<Complex64> {
        if self.is_first_order() {
            return vec![Complex64::new(-self.a1, 0.0)];
        }
        let disc = Complex64::new(self.a1 * self.a1 - 4.0 * self.a2, 0.0).sqrt();
        vec![(-self.a1 + disc) * 0.5, (-self.a1 - disc) * 0.5]
    }
}

/// An order-N Butterworth low-pass designed in f64 (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Butterworth {
    order: usize,
    cutoff_hz: f64,
    sample_hz: f64,
    sections: Vec<Biquad>,
    /// The state-variable coefficients of each section ([`SectionState`]).
    realised: Vec<Realised>,
}

/// A section's state-variable coefficients (p, q, r, t, m) of [`SectionState`], in f64.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Realised {
    p: f64,
    q: f64,
    r: f64,
    t: f64,
    m: f64,
}

impl Realised {
    /// y = x.
    const IDENTITY: Realised = Realised {
        p: 0.0,
        q: 0.0,
        r: 0.0,
        t: 1.0,
        m: 0.0,
    };
}

impl Butterworth {
    /// The order-`order` low-pass at `cutoff_hz` for samples at `sample_hz`. Fails unless
    /// 1 ≤ order ≤ [`MAX_ORDER`], f_s > 0 and 0 < f_c < f_s / 2, all finite.
    pub fn new(order: usize, cutoff_hz: f64, sample_hz: f64) -> Result<Self, FilterError> {
        if !(1..=MAX_ORDER).contains(&order) {
            return Err(FilterError::Invalid {
                key: KEY_ORDER,
                value: order.to_string(),
                reason: format!("the Butterworth order must be 1 to {MAX_ORDER}"),
            });
        }
        if !(sample_hz.is_finite() && sample_hz > 0.0) {
            return Err(FilterError::Invalid {
                key: KEY_SAMPLE_STEP,
                value: (1.0 / sample_hz).to_string(),
                reason: format!("the sample rate 1/Δt = {sample_hz} Hz must be positive"),
            });
        }
        let nyquist = 0.5 * sample_hz;
        if !(cutoff_hz.is_finite() && cutoff_hz > 0.0 && cutoff_hz < nyquist) {
            return Err(FilterError::Invalid {
                key: KEY_CUTOFF,
                value: cutoff_hz.to_string(),
                reason: format!(
                    "the cut-off must be above 0 and below the Nyquist frequency 1/(2Δt) = \
                     {nyquist} Hz"
                ),
            });
        }
        let k = (PI * cutoff_hz / sample_hz).tan();
        let k2 = k * k;
        let mut sections = Vec::with_capacity(order.div_ceil(2));
        let mut realised = Vec::with_capacity(order.div_ceil(2));
        for j in 1..=order / 2 {
            let b = 2.0 * ((2 * j - 1) as f64 * PI / (2 * order) as f64).sin();
            let a0 = 1.0 + b * k + k2;
            let (a1, a2) = (2.0 * (k2 - 1.0) / a0, (1.0 - b * k + k2) / a0);
            let [b0, b1, b2] = unit_dc_numerator([1.0, 2.0, 1.0], 4.0, a1, a2);
            sections.push(Biquad { b0, b1, b2, a1, a2 });
            let p = 1.0 / (1.0 + k * (k + b));
            let q = k * p;
            realised.push(Realised {
                p,
                q,
                r: q,
                t: k * q,
                m: 1.0,
            });
        }
        if order % 2 == 1 {
            let a1 = (k - 1.0) / (k + 1.0);
            let [b0, b1, b2] = unit_dc_numerator([1.0, 1.0, 0.0], 2.0, a1, 0.0);
            sections.push(Biquad {
                b0,
                b1,
                b2,
                a1,
                a2: 0.0,
            });
            realised.push(Realised {
                t: k / (1.0 + k),
                m: 1.0,
                ..Realised::IDENTITY
            });
        }
        Ok(Butterworth {
            order,
            cutoff_hz,
            sample_hz,
            sections,
            realised,
        })
    }

    /// N.
    pub fn order(&self) -> usize {
        self.order
    }

    /// f_c, Hz.
    pub fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }

    /// f_s, Hz.
    pub fn sample_hz(&self) -> f64 {
        self.sample_hz
    }

    /// The cascade's transfer functions, second-order sections first.
    pub fn sections(&self) -> &[Biquad] {
        &self.sections
    }

    /// H(e^{j 2π f / f_s}) from the coefficients, at `f_hz`.
    pub fn response(&self, f_hz: f64) -> Complex64 {
        let z_inv = Complex64::from_polar(1.0, -2.0 * PI * f_hz / self.sample_hz);
        self.sections.iter().map(|s| s.response(z_inv)).product()
    }

    /// The group delay at DC, s: τ(0) = 1 / (Ω_c sin(π/2N)), Ω_c = 2 f_s tan(π f_c / f_s) (the
    /// analogue prototype's Σ −Re(1/s_k) = 1/sin(π/2N), and the bilinear map has unit slope at DC).
    pub fn dc_group_delay(&self) -> f64 {
        let omega_c = 2.0 * self.sample_hz * (PI * self.cutoff_hz / self.sample_hz).tan();
        1.0 / (omega_c * (PI / (2 * self.order) as f64).sin())
    }

    /// The N poles of H(z).
    pub fn poles(&self) -> Vec<Complex64> {
        self.sections.iter().flat_map(|s| s.poles()).collect()
    }

    /// The filter with its sections' states, in `T`.
    pub fn state<T: Scalar>(&self) -> ButterworthState<T> {
        ButterworthState::pack(self.sections.len(), |get| T::of(get(self)))
    }

    /// The section `i` of the cascade as it runs, or the identity beyond it.
    fn realised(&self, i: usize) -> Realised {
        self.realised.get(i).copied().unwrap_or(Realised::IDENTITY)
    }
}

/// |H(e^{jωT})| of the order-`order` bilinear Butterworth at cut-off `cutoff_hz`, sample rate
/// `sample_hz`, at `f_hz`, in closed form: 1 / √(1 + (tan(π f/f_s) / tan(π f_c/f_s))^{2N}).
pub fn bilinear_butterworth_gain(order: usize, cutoff_hz: f64, sample_hz: f64, f_hz: f64) -> f64 {
    let ratio = (PI * f_hz / sample_hz).tan() / (PI * cutoff_hz / sample_hz).tan();
    1.0 / (1.0 + ratio.abs().powi(2 * order as i32)).sqrt()
}

/// One section as it runs: its state-variable coefficients and its two registers, in `T` (the
/// module doc, "The realisation"): v3 = x − ic2, v1 = p ic1 + q v3, v2 = ic2 + r ic1 + t v3,
/// y = v2, ic1 ← 2 v1 − ic1, ic2 ← m (2 v2 − ic2).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SectionState<T> {
    pub p: T,
    pub q: T,
    pub r: T,
    pub t: T,
    /// 1, or 0 for an identity section (whose registers stay 0).
    pub m: T,
    /// The registers: twice the section's first state (ic1) and its output's (ic2).
    pub ic1: T,
    pub ic2: T,
}

/// A running Butterworth cascade in `T` (a scalar, or lockstep [`Lanes`] of filters that may
/// differ in order and cut-off: a shorter cascade is padded with identity sections, which pass
/// their input bit for bit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ButterworthState<T> {
    pub sections: [SectionState<T>; MAX_SECTIONS],
    /// Sections in use (for lanes, the longest cascade's).
    pub len: usize,
}

impl<U: Real> ButterworthState<U> {
    /// Packs f64 filters into `U` with `len` sections in use, registers zero: `pick` receives a
    /// coefficient accessor and returns that coefficient of every filter packed (a scalar cast,
    /// or lanes).
    fn pack(len: usize, pick: impl Fn(&dyn Fn(&Butterworth) -> f64) -> U) -> Self {
        let sections = std::array::from_fn(|i| SectionState {
            p: pick(&|f| f.realised(i).p),
            q: pick(&|f| f.realised(i).q),
            r: pick(&|f| f.realised(i).r),
            t: pick(&|f| f.realised(i).t),
            m: pick(&|f| f.realised(i).m),
            ic1: U::ZERO,
            ic2: U::ZERO,
        });
        ButterworthState { sections, len }
    }
}

impl<T: Scalar, const W: usize> ButterworthState<Lanes<T, W>> {
    /// `W` filters (any orders and cut-offs) in lockstep lanes of `T`.
    pub fn lanes(filters: &[&Butterworth; W]) -> Self {
        let len = filters.iter().map(|f| f.sections.len()).max().unwrap_or(0);
        ButterworthState::pack(len, |get| {
            Lanes(std::array::from_fn(|i| T::of(get(filters[i]))))
        })
    }
}

impl<T: Real> ButterworthState<T> {
    /// Filters one sample: returns y_n for input x_n.
    #[inline(always)]
    pub fn process(&mut self, x: T) -> T {
        let mut x = x;
        for s in self.sections.iter_mut().take(self.len) {
            let v3 = x - s.ic2;
            let v1 = s.p * s.ic1 + s.q * v3;
            let v2 = s.ic2 + s.r * s.ic1 + s.t * v3;
            s.ic1 = v1 + v1 - s.ic1;
            s.ic2 = s.m * (v2 + v2 - s.ic2);
            x = v2;
        }
        x
    }

    /// Sets every section's registers to the steady state of the constant input `x0` (ic1 = 0,
    /// ic2 = m x0): each section's output is then its input, and a constant input passes
    /// unchanged, bit for bit, from the first sample on.
    pub fn steady_state(&mut self, x0: T) {
        for s in self.sections.iter_mut().take(self.len) {
            s.ic1 = T::ZERO;
            s.ic2 = s.m * x0;
        }
    }
}
