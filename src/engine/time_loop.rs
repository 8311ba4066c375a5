//! The one time loop: every model on every CPU path runs through [`run_group`].
//!
//! It runs in chunks of [`CHUNK_STEPS`] steps. At each chunk start the track phases are
//! re-anchored from the step index in f64 (in f32, x = V n Δt would lose its fraction after a
//! few hundred metres), the stepper is told which beam phases the chunk covers
//! ([`Stepper::begin_chunk`]), and at its end the chunk's statistics [`Block`], summed in the
//! working precision, is merged into f64 accumulators and the state is checked for divergence.
//! Inside a chunk the loop is split where the statistics window opens and at each spectrum
//! sample, so the innermost loop is the step and the folded statistics, with no branch and no
//! allocation. The GPU kernels do the same per chunk, with the same block layout.

use super::timing::{LaneClock, Timing};
use super::{RunResult, CHUNK_STEPS};
use crate::integrate::stepper::{ChunkSpan, StepOutput, Stepper, TrackPhase};
use crate::model::irregularity::FaceCursor;
use crate::real::{LaneBundle, Real, Scalar};
use crate::stats::lowpass::{Butterworth, ButterworthState};
use crate::stats::{Block, StatsAccumulator};

/// Sees every step of a lane group (time series); [`NoObserver`] costs nothing.
pub trait Observer<V: Real, S: Stepper<V>> {
    fn observe(&mut self, n: u64, stepper: &S, state: &S::State, out: &StepOutput<V>);
}

/// The observer of batch runs.
pub struct NoObserver;

impl<V: Real, S: Stepper<V>> Observer<V, S> for NoObserver {
    #[inline(always)]
    fn observe(&mut self, _: u64, _: &S, _: &S::State, _: &StepOutput<V>) {}
}

/// The accumulators of a lane group across chunks.
struct Window<V: LaneBundle> {
    acc: Vec<StatsAccumulator>,
    series: Vec<Vec<f64>>,
    diverged: Vec<bool>,
    static_force: V,
    prev_contact: V,
    decimated_sum: V,
    decimated_count: u32,
    inv_decimation: V::Elem,
    /// One low-pass per lane, in f64 whatever the working precision (its poles sit close to
    /// z = 1, where f32 registers lose ~1e-4 of the signal: `stats::lowpass`); empty when off.
    filters: Vec<ButterworthState<f64>>,
}

impl<V: LaneBundle> Window<V> {
    /// Pushes the finished spectrum sample of every lane.
    fn emit_sample(&mut self) {
        for (i, lane) in self.series.iter_mut().enumerate() {
            lane.push((self.decimated_sum.lane(i) * self.inv_decimation).to_f64());
        }
        self.decimated_sum = V::ZERO;
        self.decimated_count = 0;
    }

    /// The force the statistics see: F_c, or F_c through each lane's low-pass. Every step
    /// passes here once, counted or not, so the filters run over the whole history.
    #[inline(always)]
    fn conditioned(&mut self, force: V) -> V {
        if self.filters.is_empty() {
            return force;
        }
        let filters = &mut self.filters;
        V::from_fn(|i| <V::Elem>::of(filters[i].process(force.lane(i).to_f64())))
    }

    /// A step before the window: only the filters and the contact state advance.
    #[inline(always)]
    fn pass(&mut self, out: &StepOutput<V>) {
        self.conditioned(out.contact_force);
        self.prev_contact = V::select(out.in_contact, V::ONE, V::ZERO);
    }

    /// Folds one counted step: the statistics of the conditioned force; loss of contact from
    /// the unfiltered contact state.
    #[inline(always)]
    fn fold(&mut self, b: &mut Block<V>, out: &StepOutput<V>) {
        let contact = V::select(out.in_contact, V::ONE, V::ZERO);
        let force = self.conditioned(out.contact_force);
        self.decimated_sum += b.fold(
            force,
            contact,
            self.prev_contact,
            self.static_force,
            (out.rail_uplift, out.support_uplift),
        );
        self.prev_contact = contact;
    }
}

/// Step `n` (≥ 1) of the chunk that starts at `chunk_start`, at the phases anchored there.
///
/// A function, not a closure, so that it is inlined into the `#[target_feature]` entry points
/// of the vector paths (a closure would be compiled without their features).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn advance<V: Real, S: Stepper<V>, O: Observer<V, S>>(
    stepper: &S,
    s: &mut S::State,
    base: &TrackPhase<V>,
    rates: &TrackPhase<V>,
    (k, gap): (u64, V),
    n: u64,
    observer: &mut O,
) -> StepOutput<V> {
    let k = V::of(k as f64);
    let at = TrackPhase {
        span_cycles: k.mul_add(rates.span_cycles, base.span_cycles),
        beam_cycles: k.mul_add(rates.beam_cycles, base.beam_cycles),
        gap,
    };
    let out = stepper.step(s, at);
    observer.observe(n, stepper, s, &out);
    out
}

/// Runs `V::WIDTH` instances (one per lane of `stepper`, described by `lanes`) that share
/// `timing`, in lockstep; one result per lane.
#[inline(always)]
pub fn run_group<V: LaneBundle, S: Stepper<V>, O: Observer<V, S>>(
    stepper: &mut S,
    lanes: &[LaneClock],
    timing: Timing,
    observer: &mut O,
) -> Vec<RunResult> {
    type E<V> = <V as LaneBundle>::Elem;
    let w = V::WIDTH;
    assert_eq!(lanes.len(), w, "one clock per lane");
    let lane = |f: &dyn Fn(&LaneClock) -> f64| V::from_fn(|i| <E<V>>::of(f(&lanes[i])));
    let rates = TrackPhase {
        span_cycles: lane(&|c| c.rates.span),
        beam_cycles: lane(&|c| c.rates.beam),
        gap: V::ZERO,
    };
    let anchor = |n: u64, gap: V| TrackPhase {
        span_cycles: lane(&|c| c.rates.at(n).0),
        beam_cycles: lane(&|c| c.rates.at(n).1),
        gap,
    };
    // The contact face's h(x_n) of every step of a chunk, per lane, evaluated in f64 at
    // x_n = n V Δt before the chunk runs (only where some lane's face is irregular: the ideal
    // line's steps see an exact 0).
    let irregular = lanes.iter().any(|c| c.face.is_some());
    let mut cursors = vec![FaceCursor::default(); w];
    let mut gaps: Vec<V> = Vec::new();
    let mut fill_gaps = |first: u64, last: u64, gaps: &mut Vec<V>| {
        gaps.clear();
        gaps.extend((first..=last).map(|n| {
            V::from_fn(|i| match &lanes[i].face {
                Some(face) => {
                    let x = n as f64 * lanes[i].rates.step_length;
                    <E<V>>::of(face.height_at(x, &mut cursors[i]))
                }
                None => <E<V>>::ZERO,
            })
        }));
    };
    let per_lane_series = (timing.counted() / timing.decimation as u64) as usize + 1;
    let mut win = Window::<V> {
        acc: lanes
            .iter()
            .map(|c| StatsAccumulator::new(c.static_force))
            .collect(),
        series: (0..w)
            .map(|_| Vec::with_capacity(per_lane_series))
            .collect(),
        diverged: vec![false; w],
        static_force: lane(&|c| c.static_force),
        prev_contact: V::ZERO,
        decimated_sum: V::ZERO,
        decimated_count: 0,
        inv_decimation: <E<V>>::of(1.0 / timing.decimation as f64),
        filters: if timing.lowpass_order == 0 {
            Vec::new()
        } else {
            lanes
                .iter()
                .map(|c| {
                    Butterworth::new(timing.lowpass_order as usize, c.lowpass_hz, 1.0 / c.dt)
                        .unwrap_or_else(|e| panic!("the low-pass of a built model: {e}"))
                        .state()
                })
                .collect()
        },
    };

    let mut chunk_start = 0u64;
    let mut state: Option<S::State> = None;
    while chunk_start <= timing.steps {
        let chunk_end = (chunk_start + CHUNK_STEPS as u64 - 1).min(timing.steps);
        let spans: Vec<ChunkSpan> = lanes
            .iter()
            .map(|c| ChunkSpan {
                first_beam_cycles: c.rates.at(chunk_start).1,
                last_beam_cycles: c.rates.at(chunk_end).1,
            })
            .collect();
        stepper.begin_chunk(&spans);
        if irregular {
            fill_gaps(chunk_start, chunk_end, &mut gaps);
        }
        let gap = |n: u64| {
            if irregular {
                gaps[(n - chunk_start) as usize]
            } else {
                V::ZERO
            }
        };
        let base = anchor(chunk_start, gap(chunk_start));
        let mut b = Block::<V>::empty();
        let mut samples = 0u64;
        let mut n = chunk_start;
        // Step 0 is the initial evaluation, not a step.
        let s = state.get_or_insert_with(|| {
            let (s, out0) = stepper.initial(base);
            observer.observe(0, stepper, &s, &out0);
            for (i, f) in win.filters.iter_mut().enumerate() {
                f.steady_state(out0.contact_force.lane(i).to_f64());
            }
            if timing.first_counted == 0 {
                win.prev_contact = V::select(out0.in_contact, V::ONE, V::ZERO);
                win.fold(&mut b, &out0);
                samples += 1;
                win.decimated_count += 1;
            } else {
                win.pass(&out0);
            }
            n = 1;
            s
        });
        // Before the statistics window.
        let window = timing.first_counted.clamp(n, chunk_end + 1);
        while n < window {
            let out = advance(
                stepper,
                s,
                &base,
                &rates,
                (n - chunk_start, gap(n)),
                n,
                observer,
            );
            win.pass(&out);
            n += 1;
        }
        // Inside it, up to each spectrum sample.
        while n <= chunk_end {
            if win.decimated_count == timing.decimation {
                win.emit_sample();
            }
            let run = ((timing.decimation - win.decimated_count) as u64).min(chunk_end + 1 - n);
            for m in n..n + run {
                let out = advance(
                    stepper,
                    s,
                    &base,
                    &rates,
                    (m - chunk_start, gap(m)),
                    m,
                    observer,
                );
                win.fold(&mut b, &out);
            }
            n += run;
            samples += run;
            win.decimated_count += run as u32;
        }
        b.excursion = stepper.excursion(s);
        for i in 0..w {
            let lane_block: Block<f64> = Block {
                sum_dev: b.sum_dev.lane(i).to_f64(),
                sum_dev2: b.sum_dev2.lane(i).to_f64(),
                max_n: b.max_n.lane(i).to_f64(),
                min_n: b.min_n.lane(i).to_f64(),
                loss_samples: b.loss_samples.lane(i).to_f64(),
                loss_events: b.loss_events.lane(i).to_f64(),
                uplift_max: b.uplift_max.lane(i).to_f64(),
                uplift_min: b.uplift_min.lane(i).to_f64(),
                support_max: b.support_max.lane(i).to_f64(),
                excursion: b.excursion.lane(i).to_f64(),
            };
            win.acc[i].merge(&lane_block.sums(samples));
            win.diverged[i] |= lane_block.diverged();
        }
        chunk_start = chunk_end + 1;
        if win.diverged.iter().all(|d| *d) {
            break; // nothing left to learn: every lane's result is `diverged`
        }
    }
    if win.decimated_count == timing.decimation {
        win.emit_sample();
    }
    (0..w)
        .map(|i| {
            let rate = 1.0 / (timing.decimation as f64 * lanes[i].dt);
            RunResult::from_window(win.diverged[i], &win.acc[i], &win.series[i], rate)
        })
        .collect()
}
