//! The CPU engine: instances in lockstep SIMD lanes, lane groups spread over threads.
//!
//! Each group of instances is one lane bundle per state variable (structure of arrays); a
//! model's [`Stepper`] is generic over [`Real`](crate::real::Real), so the very function that is the scalar
//! reference runs all lanes at once, branch-free, through the one time loop of
//! [`super::time_loop`]. The bundle is chosen at run time ([`SimdLevel`]): on x86-64-v4
//! (AVX-512) groups of 16 f64 or 32 f32 instances, on x86-64-v3 (AVX2) 8 f64 or 16 f32. In f64
//! they are the portable [`Lanes`] compiled under `pulp`'s dispatch for the level and vectorised
//! by the compiler; in f32, hand-written vector types of two registers per variable (the
//! compiler's f32 lanes are slower; docs/performance.md). Elsewhere the portable [`Lanes`] run
//! as the compiler vectorises them for the build's own target. Every level computes bitwise
//! the same results (the vector types do exactly the scalar IEEE operations;
//! `tests/it/engine_cpu.rs` checks each level), so a binary built without
//! `target-cpu=native` is both portable and fast. Groups are independent and each is computed in
//! a fixed order, so results do not depend on the number of threads (`tests/it/engine_cpu.rs`).
//!
//! The nonlinear frame ([`run_nonlinear`]) runs on the same lanes in f64
//! ([`NonlinearLanes`]); its scalar f64 reference, one instance per rayon task, is
//! [`run_nonlinear_reference`].
//!
//! Note on throughput: the machines this project is built on have 2 cores, said to share
//! roughly one core's floating-point throughput; the SIMD lanes are where the speed is.
//! docs/performance.md gives the measured figures against the machine's peak and against JAX and
//! NumPy peers (`benches/peers/run.sh`).

#[cfg(target_arch = "x86_64")]
mod x86;

use super::time_loop::{run_group, NoObserver, Observer};
use super::timing::{LaneClock, Timing};
use super::StepperKind;
use super::{Precision, RunResult};
use crate::integrate::chain::ChainCoefficients;
use crate::integrate::coupled::CoupledStepper;
use crate::integrate::explicit::LinearStepper;
use crate::integrate::nonlinear::NonlinearModel;
use crate::integrate::nonlinear_lanes::NonlinearLanes;
use crate::integrate::stepper::{StepOutput, Stepper, CHAIN_MASSES};
use crate::model::BuiltModel;
use crate::real::{LaneBundle, Lanes, Scalar};
use crate::record::{SAMPLE_MASSES, SAMPLE_TRAILING};

// A sample holds every collector of the longest train.
const _: () = assert!(SAMPLE_TRAILING + 1 == crate::params::MAX_COLLECTORS);
use crate::stats::lowpass::{Butterworth, ButterworthState};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Instances per lockstep group on the portable path ([`SimdLevel::Portable`]); the x86-64
/// vector paths use [`SimdLevel::group_width`].
pub const LANES: usize = 8;

pub use crate::real::SimdLevel;

impl SimdLevel {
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

/// A model the CPU engine runs in lockstep lanes: how a lane group's [`Stepper`] is built.
pub trait LaneModel: Sync {
    /// The model's stepper on the lane bundle `V`.
    type Stepper<V: LaneBundle>: Stepper<V>;
    /// The stepper of `params`, one instance per lane (`V::WIDTH` of them).
    fn stepper<V: LaneBundle>(&self, params: &[&BuiltModel]) -> Self::Stepper<V>;
}

/// The lumped, linearised 2-DOF model (`integrate::explicit`).
#[derive(Debug, Clone, Copy, Default)]
pub struct LinearModel;

impl LaneModel for LinearModel {
    type Stepper<V: LaneBundle> = LinearStepper<V>;
    fn stepper<V: LaneBundle>(&self, params: &[&BuiltModel]) -> LinearStepper<V> {
        LinearStepper::new(params)
    }
}

/// The chain collector on the stiffness rail (`integrate::chain`).
#[derive(Debug, Clone, Copy, Default)]
pub struct ChainModel;

impl LaneModel for ChainModel {
    type Stepper<V: LaneBundle> = ChainCoefficients<V>;
    fn stepper<V: LaneBundle>(&self, params: &[&BuiltModel]) -> ChainCoefficients<V> {
        ChainCoefficients::lane_group(params)
    }
}

/// The nonlinear frame (`integrate::nonlinear_lanes`). Its lanes must hold frames that build
/// ([`NonlinearModel::new`]); [`run_nonlinear_at`] sets the others aside as diverged.
#[derive(Debug, Clone, Copy, Default)]
pub struct NonlinearLaneModel;

impl LaneModel for NonlinearLaneModel {
    type Stepper<V: LaneBundle> = NonlinearLanes<V>;
    fn stepper<V: LaneBundle>(&self, params: &[&BuiltModel]) -> NonlinearLanes<V> {
        NonlinearLanes::new(params)
            .unwrap_or_else(|e| panic!("a nonlinear lane group of frames that build: {e}"))
    }
}

/// Runs `W` instances that share `timing` in lockstep lanes of `T` with `model`.
pub fn run_lane_group<T: Scalar, const W: usize, M: LaneModel>(
    model: &M,
    params: &[&BuiltModel; W],
    timing: Timing,
) -> [RunResult; W] {
    let out = run_portable::<Lanes<T, W>, M>(model, params, timing);
    out.try_into()
        .unwrap_or_else(|_| unreachable!("one result per lane"))
}

/// One lane group on the bundle `V`. Inlined into its caller, so that called from the x86
/// entry points (`x86.rs`) the whole step is compiled with their target features; elsewhere,
/// with the build's own.
#[inline(always)]
pub(super) fn run_portable<V: LaneBundle, M: LaneModel>(
    model: &M,
    params: &[&BuiltModel],
    timing: Timing,
) -> Vec<RunResult> {
    let mut stepper = model.stepper::<V>(params);
    let clocks: Vec<LaneClock> = params.iter().map(|p| LaneClock::of(p)).collect();
    run_group::<V, _, _>(&mut stepper, &clocks, timing, &mut NoObserver)
}

/// Runs every instance of `params` with its linear model ([`StepperKind`]): the 2-DOF and the
/// chain collector on the stiffness rail in lane groups over rayon threads, the dynamic rail one
/// instance per rayon task in f64 (whatever `precision`).
///
/// Results come back in the order of `params`. `progress` is called with the number of
/// instances finished so far, from whichever thread finished them. The groups are compiled for
/// the best [`SimdLevel`] of the processor; the results are the same on every level.
pub fn run_linear(
    params: &[BuiltModel],
    precision: Precision,
    progress: &(dyn Fn(usize) + Sync),
) -> Vec<RunResult> {
    run_linear_at(SimdLevel::detect(), params, precision, progress)
}

/// [`run_linear`] at a given SIMD level (one of [`SimdLevel::available`]).
pub fn run_linear_at(
    level: SimdLevel,
    params: &[BuiltModel],
    precision: Precision,
    progress: &(dyn Fn(usize) + Sync),
) -> Vec<RunResult> {
    super::run_by_kind(params, progress, |kind, part, progress| match kind {
        StepperKind::TwoMass => run_lanes_at(&LinearModel, level, part, precision, progress),
        StepperKind::Chain => run_lanes_at(&ChainModel, level, part, precision, progress),
        StepperKind::Coupled => run_coupled(level, part, progress),
    })
}

/// Runs every instance of `params` on the dynamic rail (`catenary.model = "dynamic"`), one
/// instance per rayon task, in f64, its modal loops vectorised over the modes at `level`
/// ([`crate::integrate::coupled::ModalNewmark`]); results in the order of `params`, the same
/// at every level.
pub fn run_coupled(
    level: SimdLevel,
    params: &[BuiltModel],
    progress: &(dyn Fn(usize) + Sync),
) -> Vec<RunResult> {
    let done = AtomicUsize::new(0);
    params
        .par_iter()
        .map(|p| {
            let r = match CoupledStepper::of(p) {
                Ok(c) => run_scalar(&mut c.at_level(level), p, None),
                Err(_) => RunResult::diverged_at_start(p),
            };
            progress(done.fetch_add(1, Ordering::Relaxed) + 1);
            r
        })
        .collect()
}

/// Runs every instance of `params` with `model` in lane groups of `level` over rayon threads.
pub fn run_lanes_at<M: LaneModel>(
    model: &M,
    level: SimdLevel,
    params: &[BuiltModel],
    precision: Precision,
    progress: &(dyn Fn(usize) + Sync),
) -> Vec<RunResult> {
    match precision {
        Precision::F64 => run_lanes_in::<f64, M>(model, level, params, progress),
        Precision::F32 => run_lanes_in::<f32, M>(model, level, params, progress),
    }
}

/// [`run_lanes_at`] in the precision `T`: a model that runs in one precision only (the
/// nonlinear frame, f64) compiles its lane groups in that one.
fn run_lanes_in<T: LanePrecision, M: LaneModel>(
    model: &M,
    level: SimdLevel,
    params: &[BuiltModel],
    progress: &(dyn Fn(usize) + Sync),
) -> Vec<RunResult> {
    assert!(
        level <= SimdLevel::detect(),
        "SIMD level {level:?} is not available on this processor"
    );
    let width = level.group_width(T::PRECISION);
    run_in_groups(params, width, progress, |lanes, timing| {
        T::run_group(model, level, lanes, timing)
    })
}

/// Runs `params` in lane groups of `width` instances that share their [`Timing`] (grouped by
/// it, input order kept within), the groups over rayon threads, each through `run_group`;
/// results in the order of `params`. A short group is padded with copies of its last instance,
/// whose results are dropped. `progress` gets the number of instances finished.
fn run_in_groups(
    params: &[BuiltModel],
    width: usize,
    progress: &(dyn Fn(usize) + Sync),
    run_group: impl Fn(&[&BuiltModel], Timing) -> Vec<RunResult> + Sync,
) -> Vec<RunResult> {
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
            let lane_params: Vec<&BuiltModel> =
                (0..width).map(|l| &params[g[l.min(g.len() - 1)]]).collect();
            let out = run_group(&lane_params, Timing::of(lane_params[0]));
            let finished = done.fetch_add(g.len(), Ordering::Relaxed) + g.len();
            progress(finished);
            (g, out)
        })
        .collect();
    in_input_order(params.len(), results)
}

/// Scatters per-group results back to the input order.
fn in_input_order(n: usize, groups: Vec<(Vec<usize>, Vec<RunResult>)>) -> Vec<RunResult> {
    let mut slots: Vec<Option<RunResult>> = vec![None; n];
    for (g, out) in groups {
        for (i, r) in g.into_iter().zip(out) {
            slots[i] = Some(r);
        }
    }
    slots
        .into_iter()
        .map(|r| r.expect("every instance ran"))
        .collect()
}

/// A precision the lanes run in, and its lane group at each [`SimdLevel`].
///
/// Each level's group is the whole time loop and step compiled for that level (inlined, for
/// its target features), once per model: the largest functions of the crate. The library's
/// unit-test build compiles the portable groups only ([`SimdLevel::detect`]).
trait LanePrecision: Scalar {
    /// The precision's name on the command line and in results.
    const PRECISION: Precision;
    /// One lane group of `level.group_width(Self::PRECISION)` instances; `level` is one the
    /// processor has (`run_lanes_in` checked).
    fn run_group<M: LaneModel>(
        model: &M,
        level: SimdLevel,
        params: &[&BuiltModel],
        timing: Timing,
    ) -> Vec<RunResult>;
}

impl LanePrecision for f64 {
    const PRECISION: Precision = Precision::F64;
    fn run_group<M: LaneModel>(
        model: &M,
        level: SimdLevel,
        params: &[&BuiltModel],
        timing: Timing,
    ) -> Vec<RunResult> {
        match level {
            #[cfg(all(target_arch = "x86_64", not(test)))]
            // The portable lanes under pulp's dispatch, vectorised by the compiler, measured
            // 1.6× faster than the hand-written vector types (docs/performance.md); both bitwise
            // equal.
            SimdLevel::Avx512 => x86::autovec_avx512_f64(model, params, timing),
            #[cfg(all(target_arch = "x86_64", not(test)))]
            // The same at AVX2, under pulp's V3 (docs/performance.md, "Build time").
            SimdLevel::Avx2 => x86::autovec_avx2_f64(model, params, timing),
            _ => run_portable::<Lanes<f64, LANES>, M>(model, params, timing),
        }
    }
}

impl LanePrecision for f32 {
    const PRECISION: Precision = Precision::F32;
    fn run_group<M: LaneModel>(
        model: &M,
        level: SimdLevel,
        params: &[&BuiltModel],
        timing: Timing,
    ) -> Vec<RunResult> {
        match level {
            #[cfg(all(target_arch = "x86_64", not(test)))]
            // SAFETY: `run_lanes_in` checked that the processor has the level's features.
            SimdLevel::Avx512 => unsafe { x86::avx512_f32(model, params, timing) },
            #[cfg(all(target_arch = "x86_64", not(test)))]
            // SAFETY: as above.
            SimdLevel::Avx2 => unsafe { x86::avx2_f32(model, params, timing) },
            _ => run_portable::<Lanes<f32, LANES>, M>(model, params, timing),
        }
    }
}

/// The linear model at AVX-512F in groups of 16 (f64) or 32 (f32), on the portable lanes
/// vectorised by the compiler (`autovectorised`: the runtime-dispatch-over-portable-code
/// alternative) or on the hand-written vector types, for `pantosweep bench --autovectorised` /
/// `--hand-vectorised`. Returns `None` below the AVX-512 level (and in the
/// library's unit-test build, which compiles no x86 entry point).
#[doc(hidden)]
pub fn run_linear_avx512_variant(
    params: &[BuiltModel],
    precision: Precision,
    autovectorised: bool,
) -> Option<Vec<RunResult>> {
    #[cfg(all(target_arch = "x86_64", not(test)))]
    if SimdLevel::detect() == SimdLevel::Avx512 {
        let width = SimdLevel::Avx512.group_width(precision);
        let model = &LinearModel;
        let run = |lanes: &[&BuiltModel], timing: Timing| {
            // SAFETY: the AVX-512 level (AVX-512F among its features) was detected above.
            unsafe {
                match (precision, autovectorised) {
                    (Precision::F64, true) => x86::autovec_avx512_f64(model, lanes, timing),
                    (Precision::F32, true) => x86::autovec_avx512_f32(model, lanes, timing),
                    (Precision::F64, false) => x86::avx512_f64(model, lanes, timing),
                    (Precision::F32, false) => x86::avx512_f32(model, lanes, timing),
                }
            }
        };
        return Some(run_in_groups(params, width, &|_| {}, run));
    }
    let _ = (params, precision, autovectorised);
    None
}

const _: () = assert!(
    SAMPLE_MASSES == CHAIN_MASSES,
    "a sample holds every chain mass"
);

/// One sample of a time series (defined in [`crate::record`], which `output` reads too).
pub use crate::record::Sample;

/// Hands every step of a single f64 instance to a sink, as it is computed.
struct Recorder<'a> {
    dt: f64,
    /// The track clock: x_n of the leading collector, as the time loop evaluates the face's
    /// h(x_n).
    rates: crate::engine::timing::PhaseRates,
    /// The run's low-pass, run over every step as the time loop runs its own (the same f64
    /// arithmetic, so the series' filtered force is the one the statistics see); `None` when off.
    filter: Option<ButterworthState<f64>>,
    sink: &'a mut dyn FnMut(Sample),
}

impl<S: Stepper<f64>> Observer<f64, S> for Recorder<'_> {
    fn observe(&mut self, n: u64, stepper: &S, s: &S::State, out: &StepOutput<f64>) {
        let z = stepper.positions(s);
        let mut masses = [f64::NAN; SAMPLE_MASSES];
        stepper.chain_positions(s, &mut masses);
        // As the time loop: settled on step 0's force, then every step through it, step 0 too.
        let filtered_force = match self.filter.as_mut() {
            Some(f) => {
                if n == 0 {
                    f.steady_state(out.contact_force);
                }
                f.process(out.contact_force)
            }
            None => f64::NAN,
        };
        let mut trailing_forces = [f64::NAN; SAMPLE_TRAILING];
        let mut trailing_uplifts = [f64::NAN; SAMPLE_TRAILING];
        for (k, t) in stepper.trailing(s).iter().take(SAMPLE_TRAILING).enumerate() {
            trailing_forces[k] = t.contact_force;
            trailing_uplifts[k] = t.rail_uplift;
        }
        (self.sink)(Sample {
            t: n as f64 * self.dt,
            x: self.rates.x_at(n),
            z_head: z.z_head,
            z_frame: z.z_frame,
            contact_force: out.contact_force,
            filtered_force,
            rail_uplift: out.rail_uplift,
            masses,
            rail_forces: stepper.rail_forces(s).unwrap_or([f64::NAN; 2]),
            trailing_forces,
            trailing_uplifts,
        });
    }
}

/// Runs one f64 instance of `stepper`, handing every step's sample to `sink` when there is one.
fn run_scalar<S: Stepper<f64>>(
    stepper: &mut S,
    p: &BuiltModel,
    sink: Option<&mut dyn FnMut(Sample)>,
) -> RunResult {
    let timing = Timing::of(p);
    let clock = [LaneClock::of(p)];
    let r = match sink {
        Some(sink) => {
            let filter = (timing.lowpass_order > 0).then(|| {
                Butterworth::new(
                    timing.lowpass_order as usize,
                    clock[0].lowpass_hz,
                    1.0 / clock[0].dt,
                )
                .unwrap_or_else(|e| panic!("the low-pass of a built model: {e}"))
                .state()
            });
            let mut rec = Recorder {
                dt: p.simulation.dt,
                rates: clock[0].rates,
                filter,
                sink,
            };
            run_group::<f64, _, _>(stepper, &clock, timing, &mut rec)
        }
        None => run_group::<f64, _, _>(stepper, &clock, timing, &mut NoObserver),
    };
    r.into_iter().next().expect("one lane")
}

/// Collects the samples [`run_single_into`] or [`run_single_nonlinear_into`] hand out, when
/// `record`.
fn collected(
    record: bool,
    run: impl FnOnce(Option<&mut dyn FnMut(Sample)>) -> RunResult,
) -> (RunResult, Vec<Sample>) {
    if !record {
        return (run(None), Vec::new());
    }
    let mut samples = Vec::new();
    let r = run(Some(&mut |s| samples.push(s)));
    (r, samples)
}

/// Runs one instance of its linear model ([`StepperKind`]) in f64, returning its result and,
/// when `record`, every step's sample (in memory: [`run_single_into`] streams them instead).
pub fn run_single(params: &BuiltModel, record: bool) -> (RunResult, Vec<Sample>) {
    collected(record, |sink| run_single_into(params, sink))
}

/// Runs one instance of the nonlinear model, returning its result and, when `record`, every
/// step's sample (z_F there is z_F,s + z_G(α) − z_G(α0)).
pub fn run_single_nonlinear(params: &BuiltModel, record: bool) -> (RunResult, Vec<Sample>) {
    collected(record, |sink| run_single_nonlinear_into(params, sink))
}

/// Runs one instance of its linear model ([`StepperKind`]) in f64, handing every step's sample
/// to `sink` as it is computed, when there is one.
pub fn run_single_into(params: &BuiltModel, sink: Option<&mut dyn FnMut(Sample)>) -> RunResult {
    match params.kind() {
        StepperKind::TwoMass => run_scalar(&mut LinearStepper::<f64>::new(&[params]), params, sink),
        StepperKind::Chain => match ChainCoefficients::of(params) {
            Ok(mut c) => run_scalar(&mut c, params, sink),
            Err(_) => RunResult::diverged_at_start(params),
        },
        StepperKind::Coupled => match CoupledStepper::of(params) {
            Ok(mut c) => run_scalar(&mut c, params, sink),
            Err(_) => RunResult::diverged_at_start(params),
        },
    }
}

/// Runs one instance of the nonlinear model, handing every step's sample to `sink` when there
/// is one: the lane stepper ([`NonlinearLanes`]) on one f64 lane, so that it is bit for bit the
/// instance's result in [`run_nonlinear`].
///
/// A model that cannot be built (a frame that does not close at its working angle) is a
/// diverged run, as is a linkage that leaves the range where it closes mid-run.
pub fn run_single_nonlinear_into(
    params: &BuiltModel,
    sink: Option<&mut dyn FnMut(Sample)>,
) -> RunResult {
    match NonlinearLanes::<f64>::new(&[params]) {
        Ok(mut stepper) => run_scalar(&mut stepper, params, sink),
        Err(_) => RunResult::diverged_at_start(params),
    }
}

/// The scalar f64 reference of the nonlinear model ([`NonlinearModel`] as a [`Stepper`], the
/// frame's own `kinematics` with `atan2`, `sin_cos` and `tanh` of the standard library): one
/// instance, its result and, when `record`, every step's sample.
pub fn run_single_nonlinear_reference(
    params: &BuiltModel,
    record: bool,
) -> (RunResult, Vec<Sample>) {
    collected(record, |sink| match NonlinearModel::new(params) {
        Ok(mut model) => run_scalar(&mut model, params, sink),
        Err(_) => RunResult::diverged_at_start(params),
    })
}

/// Runs every instance of `params` with the nonlinear model (the multibody frame of
/// `params[i].frame`, its preload calibrated to `pantograph.static_force`) in f64 lane groups
/// of the best [`SimdLevel`] over rayon threads.
///
/// Results come back in the order of `params`, are the same on every SIMD level and do not
/// depend on the number of threads; each is bit for bit [`run_single_nonlinear`]'s. `progress`
/// is called with the number of instances finished so far, from whichever thread finished them.
pub fn run_nonlinear(params: &[BuiltModel], progress: &(dyn Fn(usize) + Sync)) -> Vec<RunResult> {
    run_nonlinear_at(SimdLevel::detect(), params, progress)
}

/// [`run_nonlinear`] at a given SIMD level (one of [`SimdLevel::available`]). Instances whose
/// frame cannot be built are diverged at the start and take no lane.
pub fn run_nonlinear_at(
    level: SimdLevel,
    params: &[BuiltModel],
    progress: &(dyn Fn(usize) + Sync),
) -> Vec<RunResult> {
    let (built, failed): (Vec<usize>, Vec<usize>) =
        (0..params.len()).partition(|&i| NonlinearModel::new(&params[i]).is_ok());
    progress(failed.len());
    let runnable: Vec<BuiltModel> = built.iter().map(|&i| params[i].clone()).collect();
    let done = failed.len();
    let ran = run_lanes_in::<f64, _>(&NonlinearLaneModel, level, &runnable, &|n| {
        progress(done + n)
    });
    let mut out: Vec<Option<RunResult>> = vec![None; params.len()];
    for i in failed {
        out[i] = Some(RunResult::diverged_at_start(&params[i]));
    }
    for (i, r) in built.into_iter().zip(ran) {
        out[i] = Some(r);
    }
    out.into_iter()
        .map(|r| r.expect("every instance ran"))
        .collect()
}

/// The nonlinear model's scalar f64 reference over `params`, one instance per rayon task
/// ([`run_single_nonlinear_reference`]); results in the order of `params`, independent of the
/// thread count. For tests and `pantosweep bench --model nonlinear --scalar-reference`.
pub fn run_nonlinear_reference(
    params: &[BuiltModel],
    progress: &(dyn Fn(usize) + Sync),
) -> Vec<RunResult> {
    let done = AtomicUsize::new(0);
    params
        .par_iter()
        .map(|p| {
            let (r, _) = run_single_nonlinear_reference(p, false);
            let finished = done.fetch_add(1, Ordering::Relaxed) + 1;
            progress(finished);
            r
        })
        .collect()
}

#[cfg(test)]
mod tests;
