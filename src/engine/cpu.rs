//! The CPU engine: instances in lockstep SIMD lanes, lane groups spread over threads.
//!
//! Each group of instances is one lane bundle per state variable (structure of arrays); the step
//! of [`crate::integrate::explicit`] is generic over [`Real`], so the very function that is the
//! scalar reference runs all lanes at once, branch-free. The bundle is chosen at run time
//! ([`SimdLevel`]): on x86-64 with AVX-512F two 512-bit registers per variable (16 f64 or 32 f32
//! instances per group), with AVX2 two 256-bit ones, elsewhere the portable [`Lanes`] that the
//! compiler vectorises as it can. Every level computes bitwise the same results (the vector
//! types do exactly the scalar IEEE operations; `tests` below check each against the portable
//! path), so a binary built without `target-cpu=native` is both portable and fast. Groups are
//! independent and each is computed in a fixed order, so results do not depend on the number
//! of threads (`tests/engine_cpu.rs` checks it).
//!
//! The time loop runs in chunks of [`CHUNK_STEPS`]: at each chunk start the track phases are
//! re-anchored from the step index in f64 (in f32, x = V n Δt would lose its fraction after a
//! few hundred metres), and the chunk's statistics, summed in the working precision, are merged
//! into f64 accumulators. The GPU kernel uses the same chunking. Inside a chunk the loop is split
//! where the statistics window opens and at each spectrum sample, so the innermost loop is the
//! step and the folded statistics (sums of F_c − F_s and its square, max, min, loss counts),
//! with no branch and no allocation.
//!
//! Note on throughput: the machines this project is built on have 2 cores, said to share
//! roughly one core's floating-point throughput; the SIMD lanes are where the speed is (×5–6 over
//! the compiler's own vectorisation of [`Lanes`] here). Measured with this engine on an idle
//! machine a second thread gives ×1.9, but the 2 cores are often shared with builds, and then
//! it gives little. One step is ≈ 197 floating-point operations per instance (two of them
//! divisions, none fused); README "Performance" gives the measured figures against the
//! machine's peak and against JAX and NumPy peers (`benches/peers/run.sh`).

use super::{Precision, RunResult, CHUNK_STEPS};
use crate::integrate::explicit::{
    initial_state, step, LinearCoefficients, LinearState, StepOutput, TrackPhase,
};
use crate::model::real::{Lanes, Real, Scalar};
use crate::params::Params;
use crate::stats::{BlockSums, StatsAccumulator};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Instances per lockstep group on the portable path ([`SimdLevel::Portable`]); the x86-64
/// vector paths use [`SimdLevel::group_width`].
pub const LANES: usize = 8;

/// The instruction set the lane groups of [`run_linear`] are compiled for, chosen at run time.
///
/// The step is the same generic function on every level, and every level gives bitwise the
/// same results (IEEE-754 add, sub, mul, div, compare and select are exact on each; nothing is
/// fused or reassociated), so the choice only changes the speed. `PANTOSWEEP_CPU_SIMD=portable|
/// avx2|avx512` lowers the level (for tests and comparisons); it never raises it beyond what the
/// processor has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum SimdLevel {
    /// [`Lanes`] of [`LANES`] elements; the compiler vectorises what it can (SSE2 on x86-64).
    Portable,
    /// x86-64 AVX2: two 256-bit vectors per group (8 f64 or 16 f32 instances).
    Avx2,
    /// x86-64 AVX-512F: two 512-bit vectors per group (16 f64 or 32 f32 instances).
    Avx512,
}

impl SimdLevel {
    /// The best level this processor has, lowered by `PANTOSWEEP_CPU_SIMD`.
    pub fn detect() -> Self {
        let mut best = SimdLevel::Portable;
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                best = SimdLevel::Avx512;
            } else if std::arch::is_x86_feature_detected!("avx2") {
                best = SimdLevel::Avx2;
            }
        }
        let asked = match std::env::var("PANTOSWEEP_CPU_SIMD").as_deref() {
            Ok("portable") => SimdLevel::Portable,
            Ok("avx2") => SimdLevel::Avx2,
            _ => SimdLevel::Avx512,
        };
        best.min(asked)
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

    /// Instances per lockstep group at this level.
    ///
    /// Two vectors per group, not one: the step is a long chain of dependent operations (the
    /// polynomials, the 2×2 solve with its division), and two independent vectors let the
    /// out-of-order core overlap them. Measured on the project's 2-core AVX-512 machine
    /// (instance-steps per CPU-second): two vectors are ≈ 1.3× one, four are no faster than
    /// two, eight spill registers and are slower than one.
    pub fn group_width(self, precision: Precision) -> usize {
        match (self, precision) {
            (SimdLevel::Portable, _) => LANES,
            (SimdLevel::Avx2, Precision::F64) => 8,
            (SimdLevel::Avx2, Precision::F32) => 16,
            (SimdLevel::Avx512, Precision::F64) => 16,
            (SimdLevel::Avx512, Precision::F32) => 32,
        }
    }
}

/// A bundle of lockstep lanes the step runs on: [`Lanes`], or the x86-64 vectors of this
/// module's private `simd` types. Element access is for the chunk boundaries only.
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
    let out = run_group::<Lanes<T, W>, O>(params, timing, observer);
    out.try_into()
        .unwrap_or_else(|_| unreachable!("one result per lane"))
}

/// The chunk's statistics sums, in the working precision.
struct Block<V> {
    sum: V,
    sum2: V,
    max: V,
    min: V,
    losses: V,
    events: V,
}

/// Step `n` (≥ 1) of the chunk that starts at `chunk_start`, at the phases anchored there.
///
/// A function, not a closure, so that it is inlined into the `#[target_feature]` entry points
/// of the vector paths (a closure would be compiled without their features).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn advance<V: LaneBundle, O: Observer<V>>(
    c: &LinearCoefficients<V>,
    s: &mut LinearState<V>,
    base: &TrackPhase<V>,
    d_span: V,
    d_beam: V,
    chunk_start: u64,
    n: u64,
    observer: &mut O,
) -> StepOutput<V> {
    let k = V::of((n - chunk_start) as f64);
    let at = TrackPhase {
        span_cycles: base.span_cycles + k * d_span,
        beam_cycles: base.beam_cycles + k * d_beam,
    };
    let out = step(c, s, at);
    observer.observe(n, s, &out);
    out
}

/// Folds one counted step's output into the block; returns its contact state (1 or 0).
#[inline(always)]
fn fold<V: LaneBundle>(
    b: &mut Block<V>,
    out: &StepOutput<V>,
    prev_contact: V,
    decimated_sum: &mut V,
    static_force: V,
) -> V {
    let one = V::ONE;
    let contact = V::select(out.in_contact, one, V::ZERO);
    let force = out.contact_force;
    let dev = force - static_force;
    b.sum += dev;
    b.sum2 += dev * dev;
    b.max = b.max.max(force);
    b.min = b.min.min(force);
    b.losses += one - contact;
    b.events += prev_contact * (one - contact);
    *decimated_sum += dev;
    contact
}

/// Runs `V::WIDTH` instances (`params`, one per lane) that share `timing` in lockstep.
///
/// The time loop runs in chunks of [`CHUNK_STEPS`]; within a chunk it is split where the
/// statistics window opens (`timing.first_counted`) and at every spectrum sample (each
/// `timing.decimation` counted steps), so that the innermost loops are the step and the folded
/// statistics alone, without a branch. The arithmetic and its order are those of the GPU kernel.
#[inline(always)]
fn run_group<V: LaneBundle, O: Observer<V>>(
    params: &[&Params],
    timing: Timing,
    observer: &mut O,
) -> Vec<RunResult> {
    type E<V> = <V as LaneBundle>::Elem;
    let w = V::WIDTH;
    assert_eq!(params.len(), w, "one parameter set per lane");
    let parts: Vec<LinearCoefficients<f64>> =
        params.iter().map(|p| LinearCoefficients::new(p)).collect();
    let rates: Vec<PhaseRates> = params.iter().map(|p| PhaseRates::of(p)).collect();
    let c: LinearCoefficients<V> = LinearCoefficients::pack(&parts, |get, parts| {
        V::from_fn(|i| <E<V>>::of(get(&parts[i])))
    });
    let d_span = V::from_fn(|i| <E<V>>::of(rates[i].span));
    let d_beam = V::from_fn(|i| <E<V>>::of(rates[i].beam));
    let anchor = |n: u64| -> TrackPhase<V> {
        let phases: Vec<(f64, f64)> = rates.iter().map(|r| r.at(n)).collect();
        TrackPhase {
            span_cycles: V::from_fn(|i| <E<V>>::of(phases[i].0)),
            beam_cycles: V::from_fn(|i| <E<V>>::of(phases[i].1)),
        }
    };

    let mut acc: Vec<StatsAccumulator> = parts
        .iter()
        .map(|p| StatsAccumulator::new(p.static_force))
        .collect();
    let counted = timing.steps + 1 - timing.first_counted.min(timing.steps + 1);
    let mut series: Vec<Vec<f64>> = (0..w)
        .map(|_| Vec::with_capacity((counted / timing.decimation as u64) as usize + 1))
        .collect();
    let mut diverged = vec![false; w];

    let (mut s, out0) = initial_state(&c, anchor(0));
    observer.observe(0, &s, &out0);
    let one = V::ONE;
    let mut prev_contact = V::select(out0.in_contact, one, V::ZERO);
    let mut decimated_sum = V::ZERO;
    let mut decimated_count = 0u32;
    let inv_decimation = <E<V>>::of(1.0 / timing.decimation as f64);

    let mut chunk_start = 0u64;
    while chunk_start <= timing.steps {
        let chunk_end = (chunk_start + CHUNK_STEPS as u64 - 1).min(timing.steps);
        let base = anchor(chunk_start);
        let mut b = Block {
            sum: V::ZERO,
            sum2: V::ZERO,
            max: V::of(f64::NEG_INFINITY),
            min: V::of(f64::INFINITY),
            losses: V::ZERO,
            events: V::ZERO,
        };
        let mut samples = 0u64;
        let mut n = chunk_start;
        // Step 0 is the initial evaluation, not a step.
        if n == 0 {
            if timing.first_counted == 0 {
                prev_contact = fold(
                    &mut b,
                    &out0,
                    prev_contact,
                    &mut decimated_sum,
                    c.static_force,
                );
                samples += 1;
                decimated_count += 1;
            }
            n = 1;
        }
        // Before the statistics window.
        let window = timing.first_counted.clamp(n, chunk_end + 1);
        while n < window {
            let out = advance(&c, &mut s, &base, d_span, d_beam, chunk_start, n, observer);
            prev_contact = V::select(out.in_contact, one, V::ZERO);
            n += 1;
        }
        // Inside it, up to each spectrum sample.
        while n <= chunk_end {
            if decimated_count == timing.decimation {
                for (i, lane) in series.iter_mut().enumerate() {
                    lane.push((decimated_sum.lane(i) * inv_decimation).to_f64());
                }
                decimated_sum = V::ZERO;
                decimated_count = 0;
            }
            let run = ((timing.decimation - decimated_count) as u64).min(chunk_end + 1 - n);
            for m in n..n + run {
                let out = advance(&c, &mut s, &base, d_span, d_beam, chunk_start, m, observer);
                prev_contact = fold(
                    &mut b,
                    &out,
                    prev_contact,
                    &mut decimated_sum,
                    c.static_force,
                );
            }
            n += run;
            samples += run;
            decimated_count += run as u32;
        }
        for i in 0..w {
            acc[i].merge(&BlockSums {
                samples,
                sum_dev: b.sum.lane(i).to_f64(),
                sum_dev2: b.sum2.lane(i).to_f64(),
                max_n: b.max.lane(i).to_f64(),
                min_n: b.min.lane(i).to_f64(),
                loss_samples: b.losses.lane(i).to_f64().round() as u64,
                loss_events: b.events.lane(i).to_f64().round() as u64,
            });
            let u = s
                .u_head
                .lane(i)
                .to_f64()
                .abs()
                .max(s.u_frame.lane(i).to_f64().abs());
            if !(b.sum.lane(i).is_finite() && b.sum2.lane(i).is_finite() && u <= 1.0) {
                diverged[i] = true;
            }
        }
        chunk_start = chunk_end + 1;
    }
    if decimated_count == timing.decimation {
        for (i, lane) in series.iter_mut().enumerate() {
            lane.push((decimated_sum.lane(i) * inv_decimation).to_f64());
        }
    }

    (0..w)
        .map(|i| {
            let rate = 1.0 / (timing.decimation as f64 * parts[i].dt);
            RunResult::from_window(diverged[i], &acc[i], &series[i], rate)
        })
        .collect()
}

/// Runs every instance of `params` with the linear model, in lane groups over rayon threads.
///
/// Results come back in the order of `params`. `progress` is called with the number of
/// instances finished so far, from whichever thread finished them. The groups are compiled for
/// the best [`SimdLevel`] of the processor; the results are the same on every level.
pub fn run_linear(
    params: &[Params],
    precision: Precision,
    progress: &(dyn Fn(usize) + Sync),
) -> Vec<RunResult> {
    run_linear_at(SimdLevel::detect(), params, precision, progress)
}

/// [`run_linear`] at a given SIMD level (one of [`SimdLevel::available`]).
pub fn run_linear_at(
    level: SimdLevel,
    params: &[Params],
    precision: Precision,
    progress: &(dyn Fn(usize) + Sync),
) -> Vec<RunResult> {
    assert!(
        level <= SimdLevel::detect(),
        "SIMD level {level:?} is not available on this processor"
    );
    let width = level.group_width(precision);
    // Lanes must share their step counts: group by timing, keeping the input order within.
    let mut order: Vec<usize> = (0..params.len()).collect();
    order.sort_by_key(|&i| Timing::of(&params[i]));
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for &i in &order {
        match groups.last_mut() {
            Some(g) if g.len() < width && Timing::of(&params[g[0]]) == Timing::of(&params[i]) => {
                g.push(i)
            }
            _ => groups.push(vec![i]),
        }
    }
    let done = AtomicUsize::new(0);
    let results: Vec<(Vec<usize>, Vec<RunResult>)> = groups
        .into_par_iter()
        .map(|g| {
            // Pad a short group with copies of its last instance; their results are dropped.
            let lane_params: Vec<&Params> =
                (0..width).map(|l| &params[g[l.min(g.len() - 1)]]).collect();
            let timing = Timing::of(lane_params[0]);
            let out = run_group_at(level, precision, &lane_params, timing);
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
    slots
        .into_iter()
        .map(|r| r.expect("every instance ran"))
        .collect()
}

/// One lane group of `level.group_width(precision)` instances.
fn run_group_at(
    level: SimdLevel,
    precision: Precision,
    params: &[&Params],
    timing: Timing,
) -> Vec<RunResult> {
    match (level, precision) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `run_linear_at` checked that the processor has the level's features.
        (SimdLevel::Avx512, Precision::F64) => unsafe { simd::avx512_f64(params, timing) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above.
        (SimdLevel::Avx512, Precision::F32) => unsafe { simd::avx512_f32(params, timing) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above.
        (SimdLevel::Avx2, Precision::F64) => unsafe { simd::avx2_f64(params, timing) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above.
        (SimdLevel::Avx2, Precision::F32) => unsafe { simd::avx2_f32(params, timing) },
        (_, Precision::F64) => run_group::<Lanes<f64, LANES>, _>(params, timing, &mut NoObserver),
        (_, Precision::F32) => run_group::<Lanes<f32, LANES>, _>(params, timing, &mut NoObserver),
    }
}

/// One sample of a time series (defined in [`crate::record`], which `output` reads too).
pub use crate::record::Sample;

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
        let eq =
            crate::model::pantograph::LinearPantograph::new(&params.pantograph).equilibrium(c.k0);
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

// ------------------------------------------------------------------------------------------
// The nonlinear model (the multibody frame, `integrate::nonlinear`): one f64 instance per task.

/// The evaluation window of one f64 instance advanced one step at a time: the statistics of a
/// lane of the linear lane groups, formed the same way — F_c − F_s summed over each chunk of
/// [`CHUNK_STEPS`] steps and merged into a [`StatsAccumulator`] at the chunk's end, the spectrum
/// series block-averaged over `timing.decimation` counted steps, losses of contact counted
/// against the previous step's contact — ending in the same [`RunResult`] with
/// [`report_peaks`]. The nonlinear engine uses it; any scalar step can (tests drive the linear
/// f64 step through it and get the linear engine's result).
#[derive(Debug, Clone)]
pub struct InstanceWindow {
    timing: Timing,
    dt: f64,
    static_force: f64,
    acc: StatsAccumulator,
    block: BlockSums,
    losses: f64,
    events: f64,
    prev_contact: f64,
    decimated_sum: f64,
    decimated_count: u32,
    inv_decimation: f64,
    series: Vec<f64>,
    diverged: bool,
}

impl InstanceWindow {
    /// The window of an instance with `timing`, step `dt` (s) and static force F_s (N);
    /// `contact_at_start` is whether the head touches the rail at step 0.
    pub fn new(timing: Timing, dt: f64, static_force: f64, contact_at_start: bool) -> Self {
        let counted = timing.steps + 1 - timing.first_counted.min(timing.steps + 1);
        InstanceWindow {
            timing,
            dt,
            static_force,
            acc: StatsAccumulator::new(static_force),
            block: Self::empty_block(),
            losses: 0.0,
            events: 0.0,
            prev_contact: if contact_at_start { 1.0 } else { 0.0 },
            decimated_sum: 0.0,
            decimated_count: 0,
            inv_decimation: 1.0 / timing.decimation as f64,
            series: Vec::with_capacity((counted / timing.decimation as u64) as usize + 1),
            diverged: false,
        }
    }

    fn empty_block() -> BlockSums {
        BlockSums {
            max_n: f64::NEG_INFINITY,
            min_n: f64::INFINITY,
            ..BlockSums::default()
        }
    }

    /// Folds step `n`'s contact force (N) and contact state; call for n = 0, 1, …, N in order.
    /// Returns true at the end of a chunk (where the caller checks its state for divergence).
    #[inline]
    pub fn push(&mut self, n: u64, force: f64, in_contact: bool) -> bool {
        let contact = if in_contact { 1.0 } else { 0.0 };
        if n >= self.timing.first_counted {
            let dev = force - self.static_force;
            let b = &mut self.block;
            b.sum_dev += dev;
            b.sum_dev2 += dev * dev;
            b.max_n = b.max_n.max(force);
            b.min_n = b.min_n.min(force);
            b.samples += 1;
            self.losses += 1.0 - contact;
            self.events += self.prev_contact * (1.0 - contact);
            self.decimated_sum += dev;
            self.decimated_count += 1;
            if self.decimated_count == self.timing.decimation {
                self.series.push(self.decimated_sum * self.inv_decimation);
                self.decimated_sum = 0.0;
                self.decimated_count = 0;
            }
        }
        self.prev_contact = contact;
        let chunk_end = (n + 1).is_multiple_of(CHUNK_STEPS as u64) || n >= self.timing.steps;
        if chunk_end {
            self.merge_block();
        }
        chunk_end
    }

    fn merge_block(&mut self) {
        let mut b = std::mem::replace(&mut self.block, Self::empty_block());
        if !(b.sum_dev.is_finite() && b.sum_dev2.is_finite()) {
            self.diverged = true;
        }
        b.loss_samples = self.losses.round() as u64;
        b.loss_events = self.events.round() as u64;
        self.losses = 0.0;
        self.events = 0.0;
        self.acc.merge(&b);
    }

    /// Marks the run diverged (its state left the physical range or the model failed).
    pub fn mark_diverged(&mut self) {
        self.diverged = true;
    }

    /// Whether the run has been marked diverged.
    pub fn diverged(&self) -> bool {
        self.diverged
    }

    /// The run's result: statistics over the window, and the spectral peaks unless diverged.
    pub fn finish(mut self) -> RunResult {
        self.merge_block();
        let rate = 1.0 / (self.timing.decimation as f64 * self.dt);
        RunResult::from_window(self.diverged, &self.acc, &self.series, rate)
    }
}

/// Runs one instance of the nonlinear model, recording every step's [`Sample`] into `record`.
///
/// A model that cannot be built, or a linkage that leaves the range where it closes, ends the
/// run as [`RunStatus::Diverged`], as does |u_H| or |u_F| above 1 m at a chunk end.
fn run_nonlinear_instance(params: &Params, mut record: Option<&mut Vec<Sample>>) -> RunResult {
    use crate::integrate::nonlinear::{initial_state, step, NonlinearModel};
    let timing = Timing::of(params);
    let rates = PhaseRates::of(params);
    let dt = params.simulation.dt;
    let f_s = params.pantograph.static_force;
    let at = |n: u64| {
        let (span, beam) = rates.at(n);
        TrackPhase {
            span_cycles: span,
            beam_cycles: beam,
        }
    };
    let start = NonlinearModel::new(params).and_then(|m| initial_state(&m, at(0)).map(|s| (m, s)));
    let Ok((model, (mut s, out0))) = start else {
        let mut w = InstanceWindow::new(timing, dt, f_s, true);
        w.mark_diverged();
        return w.finish();
    };
    let mut window = InstanceWindow::new(timing, dt, f_s, out0.in_contact);
    let mut out = out0;
    for n in 0..=timing.steps {
        if n > 0 {
            match step(&model, &mut s, at(n)) {
                Ok(o) => out = o,
                Err(_) => {
                    window.mark_diverged();
                    break;
                }
            }
        }
        if let Some(rec) = record.as_deref_mut() {
            rec.push(Sample {
                t: n as f64 * dt,
                z_head: model.z_head_static + s.u_head,
                z_frame: model.z_frame_static + s.u_frame,
                contact_force: out.contact_force,
            });
        }
        if window.push(n, out.contact_force, out.in_contact) {
            let u = s.u_head.abs().max(s.u_frame.abs());
            if u.is_nan() || u > 1.0 {
                window.mark_diverged();
            }
            if window.diverged() {
                break;
            }
        }
    }
    window.finish()
}

/// Runs every instance of `params` with the nonlinear model (the multibody frame of
/// `params[i].frame`, its preload calibrated to `pantograph.static_force`), one instance per
/// rayon task, in f64.
///
/// Results come back in the order of `params` and do not depend on the number of threads (each
/// instance is computed alone, in a fixed order). `progress` is called with the number of
/// instances finished so far, from whichever thread finished them.
pub fn run_nonlinear(params: &[Params], progress: &(dyn Fn(usize) + Sync)) -> Vec<RunResult> {
    let done = std::sync::atomic::AtomicUsize::new(0);
    params
        .par_iter()
        .map(|p| {
            let r = run_nonlinear_instance(p, None);
            let finished = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(finished);
            r
        })
        .collect()
}

/// Runs one instance of the nonlinear model, returning its result and, when `record`, every
/// step's sample (z_F there is z_F,s + z_G(α) − z_G(α0)).
pub fn run_single_nonlinear(params: &Params, record: bool) -> (RunResult, Vec<Sample>) {
    if record {
        let mut samples = Vec::with_capacity(Timing::of(params).steps as usize + 1);
        let r = run_nonlinear_instance(params, Some(&mut samples));
        (r, samples)
    } else {
        (run_nonlinear_instance(params, None), Vec::new())
    }
}

/// x86-64 vector lane types: [`Real`] on 256- and 512-bit registers, and the lane-group entry
/// points compiled for AVX2 and AVX-512F.
///
/// The types wrap arrays (so that they cross no function boundary as SIMD registers of a feature
/// the caller may lack) and do every operation with one intrinsic, each exactly the scalar
/// operation of [`Real`]'s `f32`/`f64` implementation: IEEE add/sub/mul/div; `max`/`min` as
/// x86's `max`/`min` (which are `a > b ? a : b` and `a < b ? a : b`, NaN and ±0 included);
/// `abs` and negation on the sign bit; ordered, quiet comparisons (Rust's `>` and `<`); the
/// round of [`Real::round`] with the same magic number. Nothing is fused.
///
/// Safety: the intrinsics need the features of their level. The types are private to this
/// module and are only built inside the `#[target_feature]` entry points below, which
/// [`super::run_group_at`] calls only after [`super::SimdLevel::detect`] found the features.
#[cfg(target_arch = "x86_64")]
mod simd {
    use super::{run_group, LaneBundle, NoObserver, Timing};
    use crate::engine::RunResult;
    use crate::model::real::Real;
    use crate::params::Params;
    use std::arch::x86_64::*;
    use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub};

    /// Lane group of 16 f64 instances in two `__m512d`.
    #[target_feature(enable = "avx512f")]
    pub(super) fn avx512_f64(params: &[&Params], timing: Timing) -> Vec<RunResult> {
        run_group::<Wide<F64x8, 2>, _>(params, timing, &mut NoObserver)
    }

    /// Lane group of 32 f32 instances in two `__m512`.
    #[target_feature(enable = "avx512f")]
    pub(super) fn avx512_f32(params: &[&Params], timing: Timing) -> Vec<RunResult> {
        run_group::<Wide<F32x16, 2>, _>(params, timing, &mut NoObserver)
    }

    /// Lane group of 8 f64 instances in two `__m256d`.
    #[target_feature(enable = "avx2")]
    pub(super) fn avx2_f64(params: &[&Params], timing: Timing) -> Vec<RunResult> {
        run_group::<Wide<F64x4, 2>, _>(params, timing, &mut NoObserver)
    }

    /// Lane group of 16 f32 instances in two `__m256`.
    #[target_feature(enable = "avx2")]
    pub(super) fn avx2_f32(params: &[&Params], timing: Timing) -> Vec<RunResult> {
        run_group::<Wide<F32x8, 2>, _>(params, timing, &mut NoObserver)
    }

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
         $sub:ident, $mul:ident, $div:ident, $cmp:ident, $blend:ident, $max:ident, $min:ident, $abs:ident,
         $to_int:ident, $of_int:ident, $set1_int:ident, $sign:expr) => {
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
                fn mul_add(self, a: Self, b: Self) -> Self {
                    self * a + b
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
        _mm512_cmp_pd_mask,
        _mm512_mask_blend_pd,
        _mm512_max_pd,
        _mm512_min_pd,
        _mm512_abs_pd,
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
        _mm512_cmp_ps_mask,
        _mm512_mask_blend_ps,
        _mm512_max_ps,
        _mm512_min_ps,
        _mm512_abs_ps,
        _mm512_castps_si512,
        _mm512_castsi512_ps,
        _mm512_set1_epi32,
        i32::MIN
    );

    /// An AVX2 vector type; masks are vectors with all bits set where true, kept as integers.
    macro_rules! avx2_type {
        ($name:ident, $mname:ident, $t:ty, $it:ty, $w:expr, $v:ty, $load:ident, $store:ident, $set1:ident,
         $add:ident, $sub:ident, $mul:ident, $div:ident, $cmp:ident, $blendv:ident, $max:ident, $min:ident,
         $and:ident, $andnot:ident, $xor:ident, $to_int:ident, $of_int:ident) => {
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
                fn mul_add(self, a: Self, b: Self) -> Self {
                    self * a + b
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
        F64x4,
        M64x4,
        f64,
        i64,
        4,
        __m256d,
        _mm256_loadu_pd,
        _mm256_storeu_pd,
        _mm256_set1_pd,
        _mm256_add_pd,
        _mm256_sub_pd,
        _mm256_mul_pd,
        _mm256_div_pd,
        _mm256_cmp_pd,
        _mm256_blendv_pd,
        _mm256_max_pd,
        _mm256_min_pd,
        _mm256_and_pd,
        _mm256_andnot_pd,
        _mm256_xor_pd,
        _mm256_castpd_si256,
        _mm256_castsi256_pd
    );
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
        _mm256_cmp_ps,
        _mm256_blendv_ps,
        _mm256_max_ps,
        _mm256_min_ps,
        _mm256_and_ps,
        _mm256_andnot_ps,
        _mm256_xor_ps,
        _mm256_castps_si256,
        _mm256_castsi256_ps
    );

    /// `K` independent vectors side by side: each operation is issued for all `K` before the
    /// next, so the out-of-order core overlaps their dependency chains.
    #[derive(Clone, Copy, Debug)]
    pub(super) struct Wide<V, const K: usize>([V; K]);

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
            Wide(self.0.map(|x| -x))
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
            Wide(self.0.map(V::round))
        }
        #[inline(always)]
        fn abs(self) -> Self {
            Wide(self.0.map(V::abs))
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            Wide(std::array::from_fn(|i| self.0[i].max(o.0[i])))
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            Wide(std::array::from_fn(|i| self.0[i].min(o.0[i])))
        }
        #[inline(always)]
        fn mul_add(self, a: Self, b: Self) -> Self {
            self * a + b
        }
        #[inline(always)]
        fn gt(self, o: Self) -> Self::Mask {
            std::array::from_fn(|i| self.0[i].gt(o.0[i]))
        }
        #[inline(always)]
        fn lt(self, o: Self) -> Self::Mask {
            std::array::from_fn(|i| self.0[i].lt(o.0[i]))
        }
        #[inline(always)]
        fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask {
            std::array::from_fn(|i| V::and(a[i], b[i]))
        }
        #[inline(always)]
        fn select(mask: Self::Mask, a: Self, b: Self) -> Self {
            Wide(std::array::from_fn(|i| V::select(mask[i], a.0[i], b.0[i])))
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

    #[cfg(test)]
    mod tests {
        use super::*;
        use crate::model::real::{cos_cycles, tanh, Scalar};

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
            a.to_f64().to_bits() == b.to_f64().to_bits()
                || (a.to_f64().is_nan() && b.to_f64().is_nan())
        }

        /// Every `Real` operation of `V`, lane by lane, against the scalar's.
        fn check_against_scalar<V: LaneBundle>() {
            let xs = inputs::<V::Elem>();
            let w = V::WIDTH;
            for shift in 0..xs.len() {
                let a = V::from_fn(|i| xs[(i + shift) % xs.len()]);
                let b = V::from_fn(|i| xs[(i * 7 + shift + 3) % xs.len()]);
                let unary: [(&str, V, fn(V::Elem) -> V::Elem); 6] = [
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
                let binary: [(&str, V, fn(V::Elem, V::Elem) -> V::Elem); 7] = [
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
            if std::arch::is_x86_feature_detected!("avx2") {
                check_against_scalar::<Wide<F64x4, 2>>();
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::ParamsBuilder;

    /// Instances over speed, tolerance and stiffness, some losing contact, with uneven group fill.
    fn instances(n: usize) -> Vec<Params> {
        (0..n)
            .map(|i| {
                let mut b = ParamsBuilder::defaults();
                let mut set = |k: &str, v: f64| b.set(k, toml::Value::Float(v), "test").unwrap();
                set("simulation.speed_kmh", 10.0 + 7.0 * i as f64);
                set("track.tolerance", 0.002 * (1 + i % 7) as f64);
                set("catenary.k_max", 1.21e5 + 3e4 * (i % 3) as f64);
                set("simulation.duration", 0.5 + 0.1 * (i % 2) as f64);
                set("simulation.skip", 0.1);
                b.build().unwrap()
            })
            .collect()
    }

    #[test]
    fn every_simd_level_gives_bitwise_the_portable_result() {
        let ps = instances(45);
        for precision in [Precision::F64, Precision::F32] {
            let portable = run_linear_at(SimdLevel::Portable, &ps, precision, &|_| {});
            assert!(
                portable.iter().any(|r| r.stats.contact_losses > 0),
                "some instance loses contact"
            );
            for level in SimdLevel::available() {
                let got = run_linear_at(level, &ps, precision, &|_| {});
                assert_eq!(got, portable, "{level:?} {precision:?}");
            }
        }
    }

    #[test]
    fn the_group_loop_matches_a_plain_per_step_loop() {
        // The scalar reference written the plain way: every step, every statistic, in order.
        for p in instances(3) {
            let timing = Timing::of(&p);
            let c = LinearCoefficients::new(&p).cast::<f64>();
            let rates = PhaseRates::of(&p);
            let at = |n: u64| {
                let chunk = n - n % CHUNK_STEPS as u64;
                let (span, beam) = rates.at(chunk);
                let k = (n - chunk) as f64;
                TrackPhase {
                    span_cycles: span + k * rates.span,
                    beam_cycles: beam + k * rates.beam,
                }
            };
            let (mut s, out0) = initial_state(&c, at(0));
            let mut acc = StatsAccumulator::new(c.static_force);
            let mut prev = out0.in_contact;
            for n in 0..=timing.steps {
                let out = if n == 0 {
                    out0
                } else {
                    step(&c, &mut s, at(n))
                };
                if n >= timing.first_counted {
                    acc.push(out.contact_force, prev);
                }
                prev = out.in_contact;
            }
            let (r, _) = run_single(&p, false);
            let want = acc.finish();
            assert_eq!(r.stats.samples, want.samples);
            assert_eq!(r.stats.max_n, want.max_n);
            assert_eq!(r.stats.min_n, want.min_n);
            assert_eq!(r.stats.contact_losses, want.contact_losses);
            assert_eq!(r.stats.contact_loss_pct, want.contact_loss_pct);
            assert!((r.stats.mean_n - want.mean_n).abs() < 1e-9 * want.mean_n);
            assert!((r.stats.std_n - want.std_n).abs() < 1e-6 * want.std_n.max(1e-9));
        }
    }
}
