//! The CPU engine: instances in lockstep SIMD lanes, lane groups spread over threads.
//!
//! Each group of [`LANES`] instances is one [`Lanes`] value per state variable (structure of
//! arrays); the step of [`crate::integrate::explicit`] is generic over [`Real`], so the very
//! function that is the scalar reference runs all lanes at once, branch-free, and the compiler
//! vectorises it. Groups are independent and each is computed in a fixed order, so results do
//! not depend on the number of threads (`tests/engine_cpu.rs` checks it).
//!
//! The time loop runs in chunks of [`CHUNK_STEPS`]: at each chunk start the track phases are
//! re-anchored from the step index in f64 (in f32, x = V n Δt would lose its fraction after a
//! few hundred metres), and the chunk's statistics, summed in the working precision, are merged
//! into f64 accumulators. The GPU kernel uses the same chunking.
//!
//! Note on throughput: the machines this project is built on have 2 cores that share roughly
//! one core's floating-point throughput, so a second thread gives little; the SIMD lanes are
//! where the speed is.

use super::{Precision, RunResult, RunStatus, CHUNK_STEPS};
use crate::integrate::explicit::{initial_state, step, LinearCoefficients, LinearState, StepOutput, TrackPhase};
use crate::model::real::{Lanes, Real, Scalar};
use crate::params::Params;
use crate::stats::{report_peaks, BlockSums, StatsAccumulator};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Instances per lockstep group.
pub const LANES: usize = 8;

/// The step counts that instances in one lane group must share.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Timing {
    /// N: the last step index.
    pub steps: u64,
    /// The first step counted in the statistics.
    pub first_counted: u64,
    /// Steps averaged into one spectrum sample.
    pub decimation: u32,
}

impl Timing {
    pub fn of(p: &Params) -> Self {
        Timing {
            steps: p.simulation.steps(),
            first_counted: p.simulation.first_counted_step(),
            decimation: p.simulation.spectrum_decimation(),
        }
    }
}

/// Per-step rates of the track phases of one instance, in cycles per step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseRates {
    /// V Δt / L.
    pub span: f64,
    /// V Δt / L_b.
    pub beam: f64,
}

impl PhaseRates {
    pub fn of(p: &Params) -> Self {
        let dx = p.simulation.speed_mps() * p.simulation.dt;
        PhaseRates {
            span: dx / p.catenary.span,
            beam: dx / p.track.beam_length,
        }
    }

    /// The phases at step `n`, computed in f64: span cycles reduced to [0, 1) (K is periodic),
    /// beam cycles kept whole (the first joint is at one beam).
    pub fn at(&self, n: u64) -> (f64, f64) {
        let span = n as f64 * self.span;
        (span - span.floor(), n as f64 * self.beam)
    }
}

/// Sees every step of a lane group (for time series); [`NoObserver`] costs nothing.
pub trait Observer<L: Real> {
    fn observe(&mut self, n: u64, state: &LinearState<L>, out: &StepOutput<L>);
}

/// The observer of batch runs.
pub struct NoObserver;

impl<L: Real> Observer<L> for NoObserver {
    #[inline(always)]
    fn observe(&mut self, _: u64, _: &LinearState<L>, _: &StepOutput<L>) {}
}

/// Runs `W` instances that share `timing` in lockstep lanes of `T`.
pub fn run_lane_group<T: Scalar, const W: usize, O: Observer<Lanes<T, W>>>(
    params: &[&Params; W],
    timing: Timing,
    observer: &mut O,
) -> [RunResult; W] {
    type L<T, const W: usize> = Lanes<T, W>;
    let parts: [LinearCoefficients<f64>; W] = std::array::from_fn(|i| LinearCoefficients::new(params[i]));
    let rates: [PhaseRates; W] = std::array::from_fn(|i| PhaseRates::of(params[i]));
    let c = LinearCoefficients::lanes::<T, W>(&parts);
    let d_span = Lanes(std::array::from_fn(|i| T::of(rates[i].span)));
    let d_beam = Lanes(std::array::from_fn(|i| T::of(rates[i].beam)));
    let anchor = |n: u64| -> TrackPhase<L<T, W>> {
        let phases: [(f64, f64); W] = std::array::from_fn(|i| rates[i].at(n));
        TrackPhase {
            span_cycles: Lanes(std::array::from_fn(|i| T::of(phases[i].0))),
            beam_cycles: Lanes(std::array::from_fn(|i| T::of(phases[i].1))),
        }
    };

    let mut acc: [StatsAccumulator; W] = std::array::from_fn(|i| StatsAccumulator::new(parts[i].static_force));
    let counted = timing.steps + 1 - timing.first_counted.min(timing.steps + 1);
    let mut series: [Vec<f64>; W] =
        std::array::from_fn(|_| Vec::with_capacity((counted / timing.decimation as u64) as usize + 1));
    let mut diverged = [false; W];

    let (mut s, out0) = initial_state(&c, anchor(0));
    observer.observe(0, &s, &out0);
    let one = L::<T, W>::ONE;
    let mut prev_contact = L::<T, W>::select(out0.in_contact, one, L::ZERO);
    let mut decimated_sum = L::<T, W>::ZERO;
    let mut decimated_count = 0u32;
    let inv_decimation = T::of(1.0 / timing.decimation as f64);

    let mut chunk_start = 0u64;
    while chunk_start <= timing.steps {
        let chunk_end = (chunk_start + CHUNK_STEPS as u64 - 1).min(timing.steps);
        let base = anchor(chunk_start);
        let mut sum = L::<T, W>::ZERO;
        let mut sum2 = L::<T, W>::ZERO;
        let mut max = L::<T, W>::of(f64::NEG_INFINITY);
        let mut min = L::<T, W>::of(f64::INFINITY);
        let mut losses = L::<T, W>::ZERO;
        let mut events = L::<T, W>::ZERO;
        let mut samples = 0u64;
        for n in chunk_start..=chunk_end {
            let out = if n == 0 {
                out0
            } else {
                let k = L::<T, W>::of((n - chunk_start) as f64);
                let at = TrackPhase {
                    span_cycles: base.span_cycles + k * d_span,
                    beam_cycles: base.beam_cycles + k * d_beam,
                };
                let out = step(&c, &mut s, at);
                observer.observe(n, &s, &out);
                out
            };
            let contact = L::<T, W>::select(out.in_contact, one, L::ZERO);
            if n >= timing.first_counted {
                let force = out.contact_force;
                let dev = force - c.static_force;
                sum += dev;
                sum2 += dev * dev;
                max = max.max(force);
                min = min.min(force);
                losses += one - contact;
                events += prev_contact * (one - contact);
                samples += 1;
                decimated_sum += dev;
                decimated_count += 1;
                if decimated_count == timing.decimation {
                    for (i, lane) in series.iter_mut().enumerate() {
                        lane.push((decimated_sum.0[i] * inv_decimation).to_f64());
                    }
                    decimated_sum = L::ZERO;
                    decimated_count = 0;
                }
            }
            prev_contact = contact;
        }
        for i in 0..W {
            acc[i].merge(&BlockSums {
                samples,
                sum_dev: sum.0[i].to_f64(),
                sum_dev2: sum2.0[i].to_f64(),
                max_n: max.0[i].to_f64(),
                min_n: min.0[i].to_f64(),
                loss_samples: losses.0[i].to_f64().round() as u64,
                loss_events: events.0[i].to_f64().round() as u64,
            });
            let u = s.u_head.0[i].to_f64().abs().max(s.u_frame.0[i].to_f64().abs());
            if !(sum.0[i].is_finite() && sum2.0[i].is_finite() && u <= 1.0) {
                diverged[i] = true;
            }
        }
        chunk_start = chunk_end + 1;
    }

    std::array::from_fn(|i| {
        let rate = 1.0 / (timing.decimation as f64 * parts[i].dt);
        if diverged[i] {
            RunResult {
                status: RunStatus::Diverged,
                stats: acc[i].finish(),
                peaks: Vec::new(),
            }
        } else {
            RunResult {
                status: RunStatus::Ok,
                stats: acc[i].finish(),
                peaks: report_peaks(&series[i], rate),
            }
        }
    })
}

/// Runs every instance of `params` with the linear model, in lane groups over rayon threads.
///
/// Results come back in the order of `params`. `progress` is called with the number of
/// instances finished so far, from whichever thread finished them.
pub fn run_linear(params: &[Params], precision: Precision, progress: &(dyn Fn(usize) + Sync)) -> Vec<RunResult> {
    // Lanes must share their step counts: group by timing, keeping the input order within.
    let mut order: Vec<usize> = (0..params.len()).collect();
    order.sort_by_key(|&i| Timing::of(&params[i]));
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for &i in &order {
        match groups.last_mut() {
            Some(g) if g.len() < LANES && Timing::of(&params[g[0]]) == Timing::of(&params[i]) => g.push(i),
            _ => groups.push(vec![i]),
        }
    }
    let done = AtomicUsize::new(0);
    let results: Vec<(Vec<usize>, Vec<RunResult>)> = groups
        .into_par_iter()
        .map(|g| {
            // Pad a short group with copies of its last instance; their results are dropped.
            let lane_params: [&Params; LANES] = std::array::from_fn(|l| &params[g[l.min(g.len() - 1)]]);
            let timing = Timing::of(lane_params[0]);
            let out: Vec<RunResult> = match precision {
                Precision::F64 => run_lane_group::<f64, LANES, _>(&lane_params, timing, &mut NoObserver).into(),
                Precision::F32 => run_lane_group::<f32, LANES, _>(&lane_params, timing, &mut NoObserver).into(),
            };
            let finished = done.fetch_add(g.len(), Ordering::Relaxed) + g.len();
            progress(finished);
            (g, out)
        })
        .collect();
    let mut slots: Vec<Option<RunResult>> = vec![None; params.len()];
    for (g, out) in results {
        for (i, r) in g.into_iter().zip(out) {
            slots[i] = Some(r);
        }
    }
    slots.into_iter().map(|r| r.expect("every instance ran")).collect()
}

/// One sample of a time series: t (s), z_H and z_F (m, from the unloaded rail), F_c (N).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t: f64,
    pub z_head: f64,
    pub z_frame: f64,
    pub contact_force: f64,
}

/// Records every step of a single f64 instance.
struct Recorder {
    dt: f64,
    z_head_static: f64,
    z_frame_static: f64,
    samples: Vec<Sample>,
}

impl Observer<Lanes<f64, 1>> for Recorder {
    fn observe(&mut self, n: u64, s: &LinearState<Lanes<f64, 1>>, out: &StepOutput<Lanes<f64, 1>>) {
        self.samples.push(Sample {
            t: n as f64 * self.dt,
            z_head: self.z_head_static + s.u_head.0[0],
            z_frame: self.z_frame_static + s.u_frame.0[0],
            contact_force: out.contact_force.0[0],
        });
    }
}

/// Runs one instance in f64, returning its result and, when `record`, every step's sample.
pub fn run_single(params: &Params, record: bool) -> (RunResult, Vec<Sample>) {
    let timing = Timing::of(params);
    if record {
        let c = LinearCoefficients::new(params);
        let eq = crate::model::pantograph::LinearPantograph::new(&params.pantograph).equilibrium(c.k0);
        let mut rec = Recorder {
            dt: params.simulation.dt,
            z_head_static: eq.z_head,
            z_frame_static: eq.z_frame,
            samples: Vec::with_capacity(timing.steps as usize + 1),
        };
        let [r] = run_lane_group::<f64, 1, _>(&[params], timing, &mut rec);
        (r, rec.samples)
    } else {
        let [r] = run_lane_group::<f64, 1, _>(&[params], timing, &mut NoObserver);
        (r, Vec::new())
    }
}
