//! Contact-force statistics and spectra (docs/model.md §9; the seed's §3).
//!
//! Statistics are taken over the contact force at every step n with n·Δt ≥ `skip` up to
//! `duration`, with the population standard deviation. Engines accumulate sums of the deviation
//! F_c − F_s in blocks (in their working precision) and merge the blocks here in f64.

pub mod lowpass;
pub mod window;

use crate::real::Real;
use rustfft::{num_complex::Complex, Fft, FftPlanner};
use serde::Serialize;
use std::cell::RefCell;
use std::collections::HashMap;
use std::sync::Arc;

/// Running sums over the evaluation window, merged from engine blocks in f64.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StatsAccumulator {
    /// F_s, N: the reference the sums are taken about.
    pub reference_n: f64,
    /// Samples merged.
    pub samples: u64,
    /// Σ (F_c − F_s), N.
    pub sum_dev: f64,
    /// Σ (F_c − F_s)², N².
    pub sum_dev2: f64,
    /// max and min of F_c, N.
    pub max_n: f64,
    pub min_n: f64,
    /// The step n where `max_n` was first reached (0 before any sample).
    pub max_step: u64,
    /// Samples with F_c = 0.
    pub loss_samples: u64,
    /// Separate losses: contact → no contact transitions (a window that starts without contact
    /// counts as one).
    pub loss_events: u64,
    /// max and min of the rail's displacement at the contact point, m.
    pub uplift_max: f64,
    pub uplift_min: f64,
    /// max of the nearest bracket's displacement, m (−∞ without brackets).
    pub support_max: f64,
}

/// One engine block's partial sums, in the engine's precision, converted to f64.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BlockSums {
    pub samples: u64,
    pub sum_dev: f64,
    pub sum_dev2: f64,
    pub max_n: f64,
    pub min_n: f64,
    /// The step n where `max_n` was first reached in the block.
    pub max_step: u64,
    pub loss_samples: u64,
    pub loss_events: u64,
    /// max and min of the rail's displacement at the contact point, m ([`Block::uplift_max`]).
    pub uplift_max: f64,
    pub uplift_min: f64,
    /// max of the nearest bracket's displacement, m; −∞ where the rail has no brackets.
    pub support_max: f64,
}

/// One chunk's statistics sums of one instance, in the engine's working precision: the block
/// both engines fill step by step (the CPU in lanes, the GPU kernel in `shaders/*.wgsl`, whose
/// `Block` struct has this layout) and the host merges in f64 ([`Block::sums`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct Block<T> {
    /// Σ (F_c − F_s), N.
    pub sum_dev: T,
    /// Σ (F_c − F_s)², N².
    pub sum_dev2: T,
    /// max and min of F_c, N.
    pub max_n: T,
    pub min_n: T,
    /// Where `max_n` was first reached: the step's index from the block's first step (the
    /// chunk's on the CPU, the dispatch's on the GPU), a whole number below 2^24, so exact in
    /// f32.
    pub max_step: T,
    /// Steps without contact.
    pub loss_samples: T,
    /// Contact → no-contact transitions.
    pub loss_events: T,
    /// max and min of the rail's displacement at the contact point from its design height, m
    /// (+ away from the collector; [`crate::integrate::stepper::StepOutput::rail_uplift`]).
    pub uplift_max: T,
    pub uplift_min: T,
    /// max of the uplift of the bracket nearest the contact point (from its static position), m;
    /// stays −∞ on the stiffness rail, which has no brackets (−1e30 in the GPU kernels).
    pub support_max: T,
    /// The state's excursion from equilibrium at the chunk's end, m (`Stepper::excursion`).
    pub excursion: T,
}

// SAFETY: `#[repr(C)]` and every field is a `T`.
unsafe impl<T: Copy> crate::real::Reals<T> for Block<T> {}
unsafe impl<T: bytemuck::Zeroable> bytemuck::Zeroable for Block<T> {}
unsafe impl<T: bytemuck::Pod> bytemuck::Pod for Block<T> {}

impl<T: Real> Block<T> {
    /// The empty block: zero sums, max −∞, min +∞.
    pub fn empty() -> Self {
        Block {
            sum_dev: T::ZERO,
            sum_dev2: T::ZERO,
            max_n: T::of(f64::NEG_INFINITY),
            min_n: T::of(f64::INFINITY),
            max_step: T::ZERO,
            loss_samples: T::ZERO,
            loss_events: T::ZERO,
            uplift_max: T::of(f64::NEG_INFINITY),
            uplift_min: T::of(f64::INFINITY),
            support_max: T::of(f64::NEG_INFINITY),
            excursion: T::ZERO,
        }
    }

    /// Folds one counted step `step` (its index from the block's first step): `force` F_c (N),
    /// `contact` 1 or 0 at this step and `prev_contact` at the step before, about
    /// `static_force` F_s (N), and the rail's displacements `uplift` (at the contact) and
    /// `support` (at the nearest bracket), m. Returns F_c − F_s.
    #[inline(always)]
    pub fn fold(
        &mut self,
        (step, force): (T, T),
        contact: T,
        prev_contact: T,
        static_force: T,
        (uplift, support): (T, T),
    ) -> T {
        self.uplift_max = self.uplift_max.max(uplift);
        self.uplift_min = self.uplift_min.min(uplift);
        self.support_max = self.support_max.max(support);
        let dev = force - static_force;
        self.sum_dev += dev;
        self.sum_dev2 = dev.mul_add(dev, self.sum_dev2);
        // A new maximum only where F_c exceeds the old one: the first step of a tie is kept.
        let higher = force.gt(self.max_n);
        self.max_step = T::select(higher, step, self.max_step);
        self.max_n = self.max_n.max(force);
        self.min_n = self.min_n.min(force);
        self.loss_samples += T::ONE - contact;
        self.loss_events += prev_contact * (T::ONE - contact);
        dev
    }
}

impl Block<f64> {
    /// The block as f64 sums of `samples` counted steps, its first step being `first_step`.
    pub fn sums(&self, samples: u64, first_step: u64) -> BlockSums {
        BlockSums {
            samples,
            sum_dev: self.sum_dev,
            sum_dev2: self.sum_dev2,
            max_n: self.max_n,
            min_n: self.min_n,
            max_step: first_step + self.max_step.round() as u64,
            loss_samples: self.loss_samples.round() as u64,
            loss_events: self.loss_events.round() as u64,
            uplift_max: self.uplift_max,
            uplift_min: self.uplift_min,
            support_max: self.support_max,
        }
    }

    /// Whether the instance diverged by this chunk's end: non-finite sums, or a state more than
    /// 1 m from equilibrium (or not finite).
    pub fn diverged(&self) -> bool {
        !(self.sum_dev.is_finite() && self.sum_dev2.is_finite() && self.excursion <= 1.0)
    }
}

impl StatsAccumulator {
    pub fn new(reference_n: f64) -> Self {
        StatsAccumulator {
            reference_n,
            samples: 0,
            sum_dev: 0.0,
            sum_dev2: 0.0,
            max_n: f64::NEG_INFINITY,
            min_n: f64::INFINITY,
            max_step: 0,
            loss_samples: 0,
            loss_events: 0,
            uplift_max: f64::NEG_INFINITY,
            uplift_min: f64::INFINITY,
            support_max: f64::NEG_INFINITY,
        }
    }

    /// Adds step n's sample F_c (N) with the rail's displacements `uplift` at the contact and
    /// `support` at the nearest bracket (m); `previous_in_contact` is the contact state before it.
    pub fn push(
        &mut self,
        (n, force_n): (u64, f64),
        previous_in_contact: bool,
        (uplift, support): (f64, f64),
    ) {
        let dev = force_n - self.reference_n;
        self.merge(&BlockSums {
            samples: 1,
            sum_dev: dev,
            sum_dev2: dev * dev,
            max_n: force_n,
            min_n: force_n,
            max_step: n,
            loss_samples: (force_n <= 0.0) as u64,
            loss_events: (force_n <= 0.0 && previous_in_contact) as u64,
            uplift_max: uplift,
            uplift_min: uplift,
            support_max: support,
        });
    }

    pub fn merge(&mut self, b: &BlockSums) {
        if b.samples == 0 {
            return;
        }
        self.samples += b.samples;
        self.sum_dev += b.sum_dev;
        self.sum_dev2 += b.sum_dev2;
        if b.max_n > self.max_n {
            self.max_step = b.max_step;
        }
        self.max_n = self.max_n.max(b.max_n);
        self.min_n = self.min_n.min(b.min_n);
        self.loss_samples += b.loss_samples;
        self.loss_events += b.loss_events;
        self.uplift_max = self.uplift_max.max(b.uplift_max);
        self.uplift_min = self.uplift_min.min(b.uplift_min);
        self.support_max = self.support_max.max(b.support_max);
    }

    /// The statistics, `x_at` giving the contact point's position x \[m\] at a step (for
    /// [`ContactStats::max_at_m`]).
    pub fn finish(&self, x_at: impl Fn(u64) -> f64) -> ContactStats {
        let n = self.samples.max(1) as f64;
        let mean_dev = self.sum_dev / n;
        let var = (self.sum_dev2 / n - mean_dev * mean_dev).max(0.0);
        ContactStats {
            samples: self.samples,
            mean_n: self.reference_n + mean_dev,
            std_n: var.sqrt(),
            max_n: self.max_n,
            max_at_m: if self.samples > 0 {
                x_at(self.max_step)
            } else {
                f64::NAN
            },
            min_n: self.min_n,
            contact_loss_pct: 100.0 * self.loss_samples as f64 / n,
            contact_losses: self.loss_events,
            rail_uplift_max_m: self.uplift_max,
            rail_uplift_min_m: self.uplift_min,
            // The GPU kernels start the block's max at −1e30 in place of −∞.
            support_uplift_max_m: (self.support_max > -1.0e29).then_some(self.support_max),
        }
    }
}

/// The contact-force statistics of one run over its evaluation window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ContactStats {
    /// Samples in the window.
    pub samples: u64,
    /// F_m, mean contact force, N.
    pub mean_n: f64,
    /// σ, population standard deviation, N.
    pub std_n: f64,
    /// Largest and smallest contact force, N.
    pub max_n: f64,
    pub min_n: f64,
    /// Where the largest force acts: the contact point's position x along the line, m (from
    /// the line's start, as the collector travels), at the first step that reaches `max_n` (of
    /// the force the statistics see: a filtered peak lags the unfiltered one by the filter's
    /// delay); NaN for an empty window.
    pub max_at_m: f64,
    /// Share of the window without contact, %.
    pub contact_loss_pct: f64,
    /// Number of separate losses of contact.
    pub contact_losses: u64,
    /// Largest and smallest displacement of the rail at the contact point from its design
    /// height over the window, m, + away from the collector (docs/model.md §9): on the stiffness
    /// rail the spring's deflection F_c / K(x), on the dynamic rail w(x_c).
    pub rail_uplift_max_m: f64,
    pub rail_uplift_min_m: f64,
    /// Largest uplift of a bracket over the window, m: the displacement from its static position
    /// of the bracket nearest the contact point at each step (the dynamic rail); `None` on the
    /// stiffness rail, which has no brackets.
    pub support_uplift_max_m: Option<f64>,
}

impl ContactStats {
    /// F_m + 3σ, N.
    pub fn upper_extreme_n(&self) -> f64 {
        self.mean_n + 3.0 * self.std_n
    }
    /// F_m − 3σ, N.
    pub fn lower_extreme_n(&self) -> f64 {
        self.mean_n - 3.0 * self.std_n
    }
    /// EN 50367-style check σ ≤ 0.3 F_m.
    pub fn std_check_ok(&self) -> bool {
        self.std_n <= 0.3 * self.mean_n
    }
    /// EN 50367-style check F_m − 3σ > 0.
    pub fn min_check_ok(&self) -> bool {
        self.lower_extreme_n() > 0.0
    }
}

/// A spectral peak of F_c − F_m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Peak {
    /// Frequency, Hz (log-parabolic interpolation between bins).
    pub freq_hz: f64,
    /// Single-sided amplitude, N (a sine of amplitude A shows as A).
    pub amplitude_n: f64,
}

/// An FFT of one length, its Hann window and the window's gain.
type FftPlan = (Arc<dyn Fft<f64>>, Arc<Vec<f64>>, f64);

/// The FFT plan, Hann window and window gain for `n` samples, made once per thread and length:
/// every instance of a sweep has a series of the same length.
fn plan(n: usize) -> FftPlan {
    thread_local! {
        static PLANS: RefCell<(FftPlanner<f64>, HashMap<usize, FftPlan>)> =
            RefCell::new((FftPlanner::new(), HashMap::new()));
    }
    PLANS.with(|cell| {
        let (planner, plans) = &mut *cell.borrow_mut();
        plans
            .entry(n)
            .or_insert_with(|| {
                let window: Vec<f64> = (0..n)
                    .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos())
                    .collect();
                let gain = window.iter().sum();
                (planner.plan_fft_forward(n), Arc::new(window), gain)
            })
            .clone()
    })
}

/// Hann-windowed single-sided amplitude spectrum of `series` (mean removed), sampled at
/// `rate_hz`: (frequencies in Hz, amplitudes in N).
pub fn amplitude_spectrum(series: &[f64], rate_hz: f64) -> (Vec<f64>, Vec<f64>) {
    let n = series.len();
    if n < 4 {
        return (Vec::new(), Vec::new());
    }
    let mean = series.iter().sum::<f64>() / n as f64;
    let (fft, window, gain) = plan(n);
    let mut buf: Vec<Complex<f64>> = series
        .iter()
        .zip(window.iter())
        .map(|(x, w)| Complex::new((x - mean) * w, 0.0))
        .collect();
    fft.process(&mut buf);
    let half = n / 2 + 1;
    let freqs = (0..half).map(|k| k as f64 * rate_hz / n as f64).collect();
    let amps = buf[..half]
        .iter()
        .enumerate()
        .map(|(k, c)| c.norm() * if k == 0 { 1.0 } else { 2.0 } / gain)
        .collect();
    (freqs, amps)
}

/// The strongest peaks (local maxima at least `relative_floor` of the largest), strongest
/// first, at most `max_peaks`. The DC bin is excluded.
pub fn spectral_peaks(
    series: &[f64],
    rate_hz: f64,
    max_peaks: usize,
    relative_floor: f64,
) -> Vec<Peak> {
    let (freqs, amps) = amplitude_spectrum(series, rate_hz);
    if amps.len() < 3 {
        return Vec::new();
    }
    let bin = freqs[1];
    let top = amps[1..].iter().cloned().fold(0.0, f64::max);
    if top <= 0.0 {
        return Vec::new();
    }
    let mut peaks: Vec<Peak> = (2..amps.len() - 1)
        .filter(|&k| {
            amps[k] > amps[k - 1] && amps[k] >= amps[k + 1] && amps[k] >= relative_floor * top
        })
        .map(|k| {
            // Parabolic interpolation of the log amplitude (exact for a Gaussian window, within
            // about 1 % in amplitude and 0.02 bin in frequency for Hann).
            let (a, b, c) = (
                amps[k - 1].max(1e-300).ln(),
                amps[k].ln(),
                amps[k + 1].max(1e-300).ln(),
            );
            let denom = a - 2.0 * b + c;
            let offset = if denom.abs() > 0.0 {
                (0.5 * (a - c) / denom).clamp(-0.5, 0.5)
            } else {
                0.0
            };
            Peak {
                freq_hz: (k as f64 + offset) * bin,
                amplitude_n: (b - 0.25 * (a - c) * offset).exp(),
            }
        })
        .collect();
    peaks.sort_by(|x, y| y.amplitude_n.total_cmp(&x.amplitude_n));
    peaks.truncate(max_peaks);
    peaks
}

/// The peaks reported with every run: up to 4, at least 10 % of the strongest.
pub fn report_peaks(series: &[f64], rate_hz: f64) -> Vec<Peak> {
    spectral_peaks(series, rate_hz, 4, 0.1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sine_shows_its_frequency_and_amplitude() {
        let rate = 500.0;
        let series: Vec<f64> = (0..10_000)
            .map(|i| 59.0 + 0.7 * (std::f64::consts::TAU * 13.37 * i as f64 / rate).sin())
            .collect();
        let peaks = report_peaks(&series, rate);
        assert!((peaks[0].freq_hz - 13.37).abs() < 0.01, "{peaks:?}");
        assert!((peaks[0].amplitude_n - 0.7).abs() < 0.03, "{peaks:?}");
    }

    #[test]
    fn population_statistics_of_known_samples() {
        let mut acc = StatsAccumulator::new(10.0);
        for (i, f) in [8.0, 12.0, 0.0, 0.0, 10.0].iter().enumerate() {
            acc.push(
                (i as u64 + 3, *f),
                i == 0 || *f > 0.0 || i != 3,
                (*f * 1e-5, f64::NEG_INFINITY),
            );
        }
        let s = acc.finish(|n| 0.5 * n as f64);
        assert_eq!(s.max_at_m, 2.0, "the 12 N sample, step 4");
        assert_eq!(
            (s.rail_uplift_max_m, s.rail_uplift_min_m),
            (12.0 * 1e-5, 0.0)
        );
        assert_eq!(s.support_uplift_max_m, None, "no brackets");
        assert_eq!(s.mean_n, 6.0);
        assert!((s.std_n - (25.6_f64).sqrt()).abs() < 1e-12);
        assert_eq!(s.contact_loss_pct, 40.0);
        assert_eq!(s.contact_losses, 1);
    }
}
