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

/// The accumulators of one collector of a lane group across chunks (a train has one per
/// collector, the leading one first).
struct Track<V: LaneBundle> {
    acc: Vec<StatsAccumulator>,
    series: Vec<Vec<f64>>,
    prev_contact: V,
    decimated_sum: V,
    /// One low-pass per lane, in f64 whatever the working precision (its poles sit close to
    /// z = 1, where f32 registers lose ~1e-4 of the signal: `stats::lowpass`); empty when off.
    filters: Vec<ButterworthState<f64>>,
}

impl<V: LaneBundle> Track<V> {
    /// Pushes the finished spectrum sample of every lane.
    fn emit_sample(&mut self, inv_decimation: V::Elem) {
        for (i, lane) in self.series.iter_mut().enumerate() {
            lane.push((self.decimated_sum.lane(i) * inv_decimation).to_f64());
        }
        self.decimated_sum = V::ZERO;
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
    fn fold(&mut self, b: &mut Block<V>, (k, out): (V, &StepOutput<V>), static_force: V) {
        let contact = V::select(out.in_contact, V::ONE, V::ZERO);
        let force = self.conditioned(out.contact_force);
        self.decimated_sum += b.fold(
            (k, force),
            contact,
            self.prev_contact,
            static_force,
            (out.rail_uplift, out.support_uplift),
        );
        self.prev_contact = contact;
    }

    /// Merges the chunk's block `b` of `samples` steps, from step `first` on, into each lane's
    /// accumulator; whether each lane diverged in it.
    fn merge(&mut self, b: &Block<V>, (samples, first): (u64, u64), diverged: &mut [bool]) {
        for (i, d) in diverged.iter_mut().enumerate() {
            let lane_block: Block<f64> = Block {
                sum_dev: b.sum_dev.lane(i).to_f64(),
                sum_dev2: b.sum_dev2.lane(i).to_f64(),
                max_n: b.max_n.lane(i).to_f64(),
                min_n: b.min_n.lane(i).to_f64(),
                max_step: b.max_step.lane(i).to_f64(),
                loss_samples: b.loss_samples.lane(i).to_f64(),
                loss_events: b.loss_events.lane(i).to_f64(),
                uplift_max: b.uplift_max.lane(i).to_f64(),
                uplift_min: b.uplift_min.lane(i).to_f64(),
                support_max: b.support_max.lane(i).to_f64(),
                excursion: b.excursion.lane(i).to_f64(),
            };
            self.acc[i].merge(&lane_block.sums(samples, first));
            *d |= lane_block.diverged();
        }
    }
}

/// The accumulators of a lane group across chunks: the leading collector's, and those of the
/// collectors behind it (a train; none for one collector), with what they share.
struct Window<V: LaneBundle> {
    lead: Track<V>,
    trailing: Vec<Track<V>>,
    /// Each trailing collector's block of the current chunk.
    trailing_blocks: Vec<Block<V>>,
    diverged: Vec<bool>,
    static_force: V,
    decimated_count: u32,
    inv_decimation: V::Elem,
}

impl<V: LaneBundle> Window<V> {
    /// Pushes every collector's finished spectrum sample.
    fn emit_sample(&mut self) {
        self.lead.emit_sample(self.inv_decimation);
        for t in &mut self.trailing {
            t.emit_sample(self.inv_decimation);
        }
        self.decimated_count = 0;
    }

    /// A step before the window, of every collector.
    #[inline(always)]
    fn pass(&mut self, out: &StepOutput<V>, trailing: &[StepOutput<V>]) {
        self.lead.pass(out);
        for (t, out) in self.trailing.iter_mut().zip(trailing) {
            t.pass(out);
        }
    }

    /// Folds one counted step, `k` steps into the chunk, of every collector, the leading one's
    /// into `b`.
    #[inline(always)]
    fn fold(
        &mut self,
        b: &mut Block<V>,
        (k, out): (V, &StepOutput<V>),
        trailing: &[StepOutput<V>],
    ) {
        self.lead.fold(b, (k, out), self.static_force);
        let blocks = self.trailing_blocks.iter_mut();
        for ((t, b), out) in self.trailing.iter_mut().zip(blocks).zip(trailing) {
            t.fold(b, (k, out), self.static_force);
        }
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
    // x_n = x_0 + n V Δt before the chunk runs (only where some lane's face is irregular: the ideal
    // line's steps see an exact 0).
    let irregular = lanes.iter().any(|c| c.face.is_some());
    let mut cursors = vec![FaceCursor::default(); w];
    let mut gaps: Vec<V> = Vec::new();
    let mut fill_gaps = |first: u64, last: u64, gaps: &mut Vec<V>| {
        gaps.clear();
        gaps.extend((first..=last).map(|n| {
            V::from_fn(|i| match &lanes[i].face {
                Some(face) => {
                    let x = lanes[i].rates.x_at(n);
                    <E<V>>::of(face.height_at(x, &mut cursors[i]))
                }
                None => <E<V>>::ZERO,
            })
        }));
    };
    let per_lane_series = (timing.counted() / timing.decimation as u64) as usize + 1;
    let new_track = || Track::<V> {
        acc: lanes
            .iter()
            .map(|c| StatsAccumulator::new(c.static_force))
            .collect(),
        series: (0..w)
            .map(|_| Vec::with_capacity(per_lane_series))
            .collect(),
        prev_contact: V::ZERO,
        decimated_sum: V::ZERO,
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
    let mut win = Window::<V> {
        lead: new_track(),
        trailing: Vec::new(),
        trailing_blocks: Vec::new(),
        diverged: vec![false; w],
        static_force: lane(&|c| c.static_force),
        decimated_count: 0,
        inv_decimation: <E<V>>::of(1.0 / timing.decimation as f64),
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
            let trailing0 = stepper.trailing(&s);
            win.trailing = trailing0.iter().map(|_| new_track()).collect();
            win.trailing_blocks = vec![Block::<V>::empty(); trailing0.len()];
            let tracks = std::iter::once(&mut win.lead).chain(win.trailing.iter_mut());
            for (t, out) in tracks.zip(std::iter::once(&out0).chain(trailing0)) {
                for (i, f) in t.filters.iter_mut().enumerate() {
                    f.steady_state(out.contact_force.lane(i).to_f64());
                }
                t.prev_contact = V::select(out.in_contact, V::ONE, V::ZERO);
            }
            if timing.first_counted == 0 {
                win.fold(&mut b, (V::ZERO, &out0), trailing0);
                samples += 1;
                win.decimated_count += 1;
            } else {
                win.pass(&out0, trailing0);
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
            win.pass(&out, stepper.trailing(s));
            n += 1;
        }
        // Inside it, up to each spectrum sample.
        while n <= chunk_end {
            if win.decimated_count == timing.decimation {
                win.emit_sample();
            }
            let run = ((timing.decimation - win.decimated_count) as u64).min(chunk_end + 1 - n);
            // The innermost loop, written twice: one collector's folds only its own force (the
            // hot loop of every lane model, free of the train's bookkeeping), a train's every
            // collector's.
            if win.trailing.is_empty() {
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
                    let k = V::of((m - chunk_start) as f64);
                    win.lead.fold(&mut b, (k, &out), win.static_force);
                }
            } else {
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
                    let k = V::of((m - chunk_start) as f64);
                    win.fold(&mut b, (k, &out), stepper.trailing(s));
                }
            }
            n += run;
            samples += run;
            win.decimated_count += run as u32;
        }
        b.excursion = stepper.excursion(s);
        win.lead
            .merge(&b, (samples, chunk_start), &mut win.diverged);
        for (t, tb) in win.trailing.iter_mut().zip(&mut win.trailing_blocks) {
            tb.excursion = b.excursion;
            t.merge(tb, (samples, chunk_start), &mut win.diverged);
            *tb = Block::empty();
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
            let result = |c: usize, t: &Track<V>| {
                let x_at = |n| lanes[i].rates.collector_x_at(c, n);
                RunResult::from_window(win.diverged[i], &t.acc[i], &t.series[i], (rate, x_at))
            };
            RunResult {
                trailing: (win.trailing.iter().enumerate())
                    .map(|(c, t)| result(c + 1, t))
                    .collect(),
                ..result(0, &win.lead)
            }
        })
        .collect()
}
