//! The nonlinear collector (src/integrate/nonlinear.rs, engine::cpu::run_nonlinear): the shipped
//! linear defaults are its linearisation, it rests exactly at its working height, it follows the
//! linearised model for small disturbances and leaves it for large ones, the paper scheme
//! converges to the RK4 reference at second order, and the engine's results do not depend on
//! the number of threads.

use crate::common::rel;
use pantosweep::engine::cpu::{run_linear, run_nonlinear, run_single, run_single_nonlinear};
use pantosweep::engine::time_loop::{run_group, NoObserver};
use pantosweep::engine::timing::{LaneClock, PhaseRates, Timing};
use pantosweep::engine::Precision;
use pantosweep::engine::RunResult;
use pantosweep::error::ParamError;
use pantosweep::integrate::explicit as linear;
use pantosweep::integrate::nonlinear::*;
use pantosweep::integrate::stepper::TrackPhase;
use pantosweep::model::frame::FrameParams;
use pantosweep::model::BuiltModel;
use pantosweep::params::{Params, ParamsBuilder};

fn build(sets: &[(&str, toml::Value)]) -> BuiltModel {
    let mut b = ParamsBuilder::defaults();
    for (k, v) in sets {
        b.set(k, v.clone(), "test").unwrap();
    }
    pantosweep::model::validated(&b).unwrap()
}

fn params(sets: &[(&str, f64)]) -> BuiltModel {
    let sets: Vec<(&str, toml::Value)> = sets
        .iter()
        .map(|(k, v)| (*k, toml::Value::Float(*v)))
        .collect();
    build(&sets)
}

// ------------------------------------------------------------------------------------------
// Parameters

#[test]
fn shipped_linear_defaults_are_the_linearised_default_frame() {
    let p = crate::common::built(&Params::default());
    // The [frame] section of the collector is FrameParams::default (bit for bit).
    assert_eq!(p.frame, FrameParams::default());
    let m = NonlinearModel::new(&p).unwrap();
    let lin = m.linear;
    println!("{lin:#?}");
    let ph = &p.pantograph;
    for (name, shipped, derived) in [
        ("m_frame", ph.m_frame, lin.m_frame),
        ("k_frame", ph.k_frame, lin.k_frame),
        ("c_frame", ph.c_frame, lin.c_frame),
        ("friction_frame", ph.friction_frame, lin.friction_frame),
        (
            "friction_velocity",
            ph.friction_velocity,
            lin.friction_velocity,
        ),
        (
            "frame_excitation_mass",
            ph.frame_excitation_mass,
            lin.m_excitation,
        ),
    ] {
        assert!(
            rel(shipped, derived) < 1e-3,
            "pantograph.{name} = {shipped} but frame::linearize gives {derived}"
        );
    }
    // And they are the recalibrated targets (the lead's linear default) to 1 %.
    for (got, want) in [
        (lin.m_frame, 8.5),
        (lin.k_frame, 2000.0),
        (lin.c_frame, 40.0),
        (lin.friction_frame, 0.5),
        (lin.friction_velocity, 0.002),
    ] {
        assert!(rel(got, want) < 0.01, "{got} vs {want}");
    }
    // The shipped linear model and the linearised one have the same modes.
    let derived = m.linearized_params(&p);
    let k0 = m.k0;
    let a = pantosweep::model::pantograph::LinearPantograph::new(&p.pantograph).modes_hz(k0);
    let b = pantosweep::model::pantograph::LinearPantograph::new(&derived.pantograph).modes_hz(k0);
    println!("modes: shipped {a:?}, linearised {b:?}");
    assert!(rel(a[0], b[0]) < 1e-4 && rel(a[1], b[1]) < 1e-4);
}

#[test]
fn a_file_without_the_frame_section_builds_and_frame_keys_are_checked() {
    // A file holding only the keys of the table in docs/model.md §10 (no [frame], no other
    // extension key) still builds, with the default frame.
    let full = pantosweep::params::DEFAULT_COLLECTOR_TOML;
    let cut = full
        .find("\n[frame]")
        .expect("the collector has a [frame] section");
    let text: String = full[..cut]
        .lines()
        .filter(|l| {
            let key = l.split('=').next().unwrap_or("").trim();
            !matches!(key, "dynamic" | "full_base_excitation" | "spectrum_max_hz")
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert!(!text
        .lines()
        .any(|l| l.starts_with("[frame]") || l.starts_with("spectrum_max_hz")));
    let p = ParamsBuilder::from_toml_str(&text, "model-keys-only.toml")
        .unwrap()
        .build()
        .unwrap();
    assert_eq!(p, Params::default());

    // Frame keys go through the same mechanism: arrays, integers, floats.
    let p = build(&[
        ("frame.b", pantosweep::params::parse_value("[0.15, -0.047]")),
        ("frame.mass_seat", toml::Value::Float(4.2)),
    ]);
    assert_eq!(p.frame.b, [0.15, -0.047]);
    assert_eq!(p.frame.mass_seat, 4.2);
    NonlinearModel::new(&p).unwrap();

    // Faults name their key.
    let fault = |k: &str, v: toml::Value| -> String {
        let mut b = ParamsBuilder::defaults();
        match b
            .set(k, v, "--set")
            .and_then(|_| pantosweep::model::validated(&b).map(|_| ()))
        {
            Err(ParamError::Invalid { key, reason, .. }) => {
                println!("{k}: {key}: {reason}");
                key
            }
            other => panic!("{k}: expected an invalid-key error, got {other:?}"),
        }
    };
    assert_eq!(fault("frame.l_ac", toml::Value::Float(-0.4)), "frame.l_ac");
    assert_eq!(
        fault("frame.mass_upper", toml::Value::Float(-1.0)),
        "frame.mass_upper"
    );
    assert_eq!(
        fault("frame.branch_rod", toml::Value::Integer(0)),
        "frame.branch_rod"
    );
    assert_eq!(
        fault("frame.alpha_max", toml::Value::Float(1.4)),
        "frame.alpha_max"
    );
    assert_eq!(
        fault("frame.alpha_min", toml::Value::Float(0.05)),
        "frame.alpha_min"
    );
    // Above the default alpha_max: the key the user set is blamed, not the default.
    assert_eq!(
        fault("frame.working_angle", toml::Value::Float(0.7)),
        "frame.working_angle"
    );
    assert_eq!(
        fault("frame.friction_a", toml::Value::Float(-0.1)),
        "frame.friction_a"
    );
    assert_eq!(
        fault("frame.mass_seat", toml::Value::String("heavy".into())),
        "frame.mass_seat"
    );
    let mut b = ParamsBuilder::defaults();
    assert!(matches!(
        b.set("frame.lower_length", toml::Value::Float(0.4), "--set"),
        Err(ParamError::UnknownKey { .. })
    ));
}

// ------------------------------------------------------------------------------------------
// The quadratic

#[test]
fn the_continuous_root_is_the_one_nearest_the_previous_acceleration() {
    // (x − 1)(x − 1000) = x² − 1001 x + 1000.
    assert!((continuous_root(1.0, -1001.0, 1000.0, 0.0) - 1.0).abs() < 1e-12);
    assert!((continuous_root(1.0, -1001.0, 1000.0, 900.0) - 1000.0).abs() < 1e-9);
    // Negligible quadratic coefficient: the linear solution.
    assert_eq!(continuous_root(0.0, 4.0, -2.0, 7.0), 0.5);
    assert_eq!(continuous_root(1e-30, 4.0, -2.0, 7.0), 0.5);
    // A small quadratic term is kept: the root of 1e-6 x² + x − 1 near 1 is 1 − 1e-6 + …
    let r = continuous_root(1e-6, 1.0, -1.0, 0.9);
    assert!((r - (1.0 - 1e-6 + 2e-12)).abs() < 1e-15, "{r}");
}

// ------------------------------------------------------------------------------------------
// Static equilibrium

#[test]
fn the_collector_at_rest_at_the_working_height_stays_at_rest() {
    for (speed, dynamic, full) in [
        (40.0, false, false),
        (0.0, false, false),
        (80.0, true, true),
    ] {
        let p = build(&[
            ("simulation.speed_kmh", toml::Value::Float(speed)),
            ("simulation.duration", toml::Value::Float(1.0)),
            ("simulation.skip", toml::Value::Float(0.0)),
            ("track.tolerance", toml::Value::Float(0.0)),
            ("catenary.k_min", toml::Value::Float(121000.0)), // λ = 0
            ("bogie.dynamic", toml::Value::Boolean(dynamic)),
            (
                "simulation.full_base_excitation",
                toml::Value::Boolean(full),
            ),
        ]);
        let f_s = p.pantograph.static_force;
        let (r, samples) = run_single_nonlinear(&p, true);
        assert_eq!(samples.len(), 10_001);
        let z_f0 = samples[0].z_frame;
        for s in &samples {
            assert!(
                (s.contact_force - f_s).abs() <= 1e-9,
                "F_c = {} at t = {}",
                s.contact_force,
                s.t
            );
            assert!(
                (s.z_frame - z_f0).abs() <= 1e-12,
                "z_F drifts at t = {}",
                s.t
            );
        }
        assert!(
            r.stats.std_n <= 1e-9 && (r.stats.mean_n - f_s).abs() <= 1e-9,
            "{:?}",
            r.stats
        );
        // z_F,s and z_H,s are the linear model's.
        let eq = pantosweep::model::pantograph::LinearPantograph::new(&p.pantograph)
            .equilibrium(NonlinearModel::new(&p).unwrap().k0);
        assert!((z_f0 - eq.z_frame).abs() < 1e-15 && (samples[0].z_head - eq.z_head).abs() < 1e-15);
    }
    // And the check can fail: a head force other than F_s is not an equilibrium.
    let p = params(&[
        ("track.tolerance", 0.0),
        ("catenary.k_min", 121000.0),
        ("simulation.duration", 0.5),
        ("simulation.skip", 0.0),
    ]);
    let mut m = NonlinearModel::new(&p).unwrap();
    m.head_static_force += 1.0;
    let (mut s, _) = initial_state(&m, m.phase_at(0.0)).unwrap();
    for n in 1..=1000 {
        step(&m, &mut s, m.phase_at(n as f64 * m.dt)).unwrap();
    }
    assert!((s.alpha - m.frame.working_angle).abs() > 1e-6);
}

// ------------------------------------------------------------------------------------------
// Linearisation

/// The nonlinear run of `p` and the linear run of the model derived from it by linearize().
fn both(p: &BuiltModel) -> (RunResult, RunResult) {
    let lp = NonlinearModel::new(p).unwrap().linearized_params(p);
    (
        run_single_nonlinear(p, false).0,
        run_single(&crate::common::built(&lp), false).0,
    )
}

#[test]
fn small_disturbances_follow_the_linearised_model() {
    // (a) the default rail's stiffness variation (λ = 0.0083) with a 0.1 mm finger plate, at
    //     40 km/h (span passing 13.07 Hz, near the first mode); (b) a 0.1 mm plate alone (λ = 0),
    //     the transient at the coupled modes. The first joint is at 22 m (1.98 s).
    for (what, sets) in [
        ("lambda + 0.1 mm plate", vec![("track.tolerance", 1e-4)]),
        (
            "0.1 mm plate, lambda = 0",
            vec![("track.tolerance", 1e-4), ("catenary.k_min", 121000.0)],
        ),
    ] {
        let mut sets = sets;
        sets.extend([("simulation.duration", 4.0), ("simulation.skip", 1.5)]);
        let p = params(&sets);
        let (nl, li) = both(&p);
        println!(
            "{what}: sigma nonlinear {:.6} N, linear {:.6} N ({:.2e}); peak {:.4} Hz vs {:.4} Hz",
            nl.stats.std_n,
            li.stats.std_n,
            rel(nl.stats.std_n, li.stats.std_n),
            nl.peaks[0].freq_hz,
            li.peaks[0].freq_hz
        );
        assert!(li.stats.std_n > 1e-3, "the disturbance shows");
        assert!(rel(nl.stats.std_n, li.stats.std_n) < 0.02);
        assert!(rel(nl.peaks[0].freq_hz, li.peaks[0].freq_hz) < 0.01);
        assert!(rel(nl.stats.mean_n, li.stats.mean_n) < 1e-4);
    }
}

/// A release from rest with the frame turned by `d_alpha` from α0 and the head sitting on its
/// suspension (u_H = u_F: the head 0.5 mm + |u_F| away from the rail when d_alpha < 0): the
/// nonlinear and the linearised collector, every step's (F_c, u_F) for `t_end` s.
/// Every step's (F_c in N, u_F in m).
type History = Vec<(f64, f64)>;

fn release(p: &BuiltModel, d_alpha: f64, t_end: f64) -> (History, History) {
    let m = NonlinearModel::new(p).unwrap();
    let alpha = m.frame.working_angle + d_alpha;
    let u = m.frame.frame_displacement(alpha).unwrap();
    let steps = (t_end / m.dt).round() as u64;
    let rates = PhaseRates::of(p);
    let at = |n: u64| {
        let (span_cycles, beam_cycles) = rates.at(n);
        TrackPhase {
            span_cycles,
            beam_cycles,
            gap: 0.0,
        }
    };
    // The first step from a state with zero rates evaluates the accelerations there.
    let mut s = NonlinearState {
        alpha,
        u_head: u,
        ..Default::default()
    };
    let nl: History = (0..=steps)
        .map(|n| {
            let o = step(&m, &mut s, at(n)).unwrap();
            (o.contact_force, s.u_frame)
        })
        .collect();
    let c = linear::LinearCoefficients::new(&crate::common::built(&m.linearized_params(p)));
    let mut s = linear::LinearState {
        u_frame: u,
        u_head: u,
        ..Default::default()
    };
    let li: History = (0..=steps)
        .map(|n| {
            let o = linear::step(&c, &mut s, at(n));
            (o.contact_force, s.u_frame)
        })
        .collect();
    (nl, li)
}

/// ‖a − b‖₂ / ‖b − reference‖₂ of one component of two histories.
fn history_difference(
    a: &[(f64, f64)],
    b: &[(f64, f64)],
    pick: impl Fn(&(f64, f64)) -> f64,
    reference: f64,
) -> f64 {
    let num: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| (pick(x) - pick(y)).powi(2))
        .sum();
    let den: f64 = b.iter().map(|y| (pick(y) - reference).powi(2)).sum();
    (num / den).sqrt()
}

#[test]
fn large_amplitudes_leave_the_linearised_model() {
    let p = params(&[("track.tolerance", 0.0), ("catenary.k_min", 121000.0)]);
    let f_s = p.pantograph.static_force;
    let sigma = |v: &[(f64, f64)]| {
        let n = v.len() as f64;
        let mean = v.iter().map(|x| x.0).sum::<f64>() / n;
        (v.iter().map(|x| (x.0 - mean).powi(2)).sum::<f64>() / n).sqrt()
    };
    let first_contact = |v: &[(f64, f64)]| v.iter().position(|x| x.0 > 0.0).unwrap();
    let mut diffs = Vec::new();
    // Released from 1 mrad (0.7 mm at G) and from 80 mrad (61 mm, near the lower stop) below
    // the working height: the collector rises onto the rail and strikes it.
    for d_alpha in [-1e-3, -0.08] {
        let (nl, li) = release(&p, d_alpha, 0.4);
        let df = history_difference(&nl, &li, |x| x.0, f_s);
        let dz = history_difference(&nl, &li, |x| x.1, 0.0);
        let peak = |v: &[(f64, f64)]| v.iter().map(|x| x.0).fold(0.0, f64::max);
        println!(
            "release from {d_alpha} rad: F_c history differs by {df:.4}, u_F by {dz:.4}; first contact at step {} vs {};              peak F_c {:.1} vs {:.1} N; sigma {:.2} vs {:.2} N",
            first_contact(&nl),
            first_contact(&li),
            peak(&nl),
            peak(&li),
            sigma(&nl),
            sigma(&li)
        );
        diffs.push((df, dz, rel(sigma(&nl), sigma(&li))));
    }
    // Small: the same response (to the linearisation's second-order terms).
    assert!(diffs[0].0 < 1e-2 && diffs[0].1 < 1e-2, "{diffs:?}");
    // Large: the curved lift (the spring's lift at G is not F_s + K_F Δz) and z_G(α) change
    // the flight, the impact and everything after it.
    assert!(diffs[1].0 > 0.05, "{diffs:?}");
    assert!(diffs[1].1 > 0.03, "{diffs:?}");
    assert!(diffs[1].2 > 10.0 * diffs[0].2, "{diffs:?}");
}

// ------------------------------------------------------------------------------------------
// Convergence to the RK4 reference

/// Observed orders log2(e(2Δt)/e(Δt)) of the paper scheme for the Δt list, against RK4 at
/// 1e-5 s; `error` measures the scheme's state against the reference at the end, or the
/// contact-force history on the common grid.
fn orders(
    p_of: impl Fn(f64) -> BuiltModel,
    y0: impl Fn(&NonlinearModel) -> OdeState,
    t_end: f64,
    sample_every: f64,
    dts: &[f64],
    measure: impl Fn(&[f64], &[OdeState], &[f64], &[OdeState]) -> f64,
) -> Vec<f64> {
    let dt_ref = 1e-5;
    let run_ref = || {
        let m = NonlinearModel::new(&p_of(dts[0])).unwrap();
        let every = (sample_every / dt_ref).round() as u64;
        let steps = (t_end / dt_ref).round() as u64;
        let mut y = y0(&m);
        let (mut f, mut ys) = (Vec::new(), Vec::new());
        for n in 0..=steps {
            let t = n as f64 * dt_ref;
            if n % every == 0 {
                f.push(contact_force_at(&m, &y, t));
                ys.push(y);
            }
            if n < steps {
                y = rk4_step(&m, &y, t, dt_ref).unwrap().0;
            }
        }
        (f, ys)
    };
    let (f_ref, y_ref) = run_ref();
    let mut errors = Vec::new();
    for &dt in dts {
        let m = NonlinearModel::new(&p_of(dt)).unwrap();
        let every = (sample_every / dt).round() as u64;
        assert!((every as f64 * dt - sample_every).abs() < 1e-12);
        let steps = (t_end / dt).round() as u64;
        let (mut s, out0) = state_from_ode(&m, &y0(&m), 0.0).unwrap();
        let (mut f, mut ys) = (vec![out0.contact_force], vec![OdeState::from(&s)]);
        for n in 1..=steps {
            let o = step(&m, &mut s, m.phase_at(n as f64 * dt)).unwrap();
            if n % every == 0 {
                f.push(o.contact_force);
                ys.push(OdeState::from(&s));
            }
        }
        errors.push(measure(&f, &ys, &f_ref, &y_ref));
    }
    let orders: Vec<f64> = errors.windows(2).map(|e| (e[0] / e[1]).log2()).collect();
    let shown: Vec<String> = errors.iter().map(|e| format!("{e:.3e}")).collect();
    println!(
        "dt {dts:?}: errors [{}], orders {orders:.3?}",
        shown.join(", ")
    );
    orders
}

#[test]
fn the_paper_scheme_converges_to_rk4_at_second_order() {
    let dts = [4e-4, 2e-4, 1e-4, 5e-5];
    let max_force_error = |f: &[f64], _: &[OdeState], fr: &[f64], _: &[OdeState]| {
        assert_eq!(f.len(), fr.len());
        f.iter()
            .zip(fr)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    // (a) In contact, through the rail's stiffness variation and two 10 mm finger plates (short
    //     beams put the joints at 0.18 s and 0.36 s at 40 km/h): the F_c history, 0.4 s.
    for (what, dynamic, full) in [
        ("paper mode", false, false),
        ("dynamic bogie, full base excitation", true, true),
    ] {
        let p_of = |dt: f64| {
            build(&[
                ("track.beam_length", toml::Value::Float(2.0)),
                ("track.tolerance", toml::Value::Float(0.01)),
                ("simulation.dt", toml::Value::Float(dt)),
                ("bogie.dynamic", toml::Value::Boolean(dynamic)),
                (
                    "simulation.full_base_excitation",
                    toml::Value::Boolean(full),
                ),
            ])
        };
        println!("{what}:");
        let o = orders(p_of, OdeState::at_rest, 0.4, 0.004, &dts, max_force_error);
        for order in &o[1..] {
            assert!((1.6..=2.4).contains(order), "{what}: orders {o:?}");
        }
    }
    // (b) A large free swing: released 80 mrad (61 mm) below the working height, up to just
    //     before it reaches the rail (0.096 s): friction from rest, the curved lift, f2 α̇².
    let p_of = |dt: f64| params(&[("track.tolerance", 0.0), ("simulation.dt", dt)]);
    let y0 = |m: &NonlinearModel| {
        let alpha = m.frame.working_angle - 0.08;
        OdeState {
            alpha,
            u_head: m.frame.frame_displacement(alpha).unwrap(),
            ..Default::default()
        }
    };
    let state_error = |_: &[f64], y: &[OdeState], _: &[f64], yr: &[OdeState]| {
        let (a, b) = (y.last().unwrap(), yr.last().unwrap());
        assert!(b.u_head < -0.005, "still off the rail");
        (a.alpha - b.alpha).abs() / 0.08
            + (a.alpha_dot - b.alpha_dot).abs()
            + (a.u_head - b.u_head).abs() / 0.06
    };
    println!("large swing:");
    let o = orders(p_of, y0, 0.096, 0.008, &dts, state_error);
    for order in &o[1..] {
        assert!((1.6..=2.4).contains(order), "large swing: orders {o:?}");
    }
}

// ------------------------------------------------------------------------------------------
// Engine

fn instances(n: usize) -> Vec<BuiltModel> {
    (0..n)
        .map(|i| {
            params(&[
                ("simulation.speed_kmh", 20.0 + 15.0 * i as f64),
                ("track.tolerance", 0.003 * (1 + i % 3) as f64),
                ("track.beam_length", 3.0),
                ("simulation.duration", 0.6 + 0.1 * (i % 2) as f64),
                ("simulation.skip", 0.1),
            ])
        })
        .collect()
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let ps = instances(6);
    let pool = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let one = pool(1).install(|| run_nonlinear(&ps, &|_| {}));
    let two = pool(2).install(|| run_nonlinear(&ps, &|_| {}));
    assert_eq!(one.len(), ps.len());
    assert_eq!(format!("{one:?}"), format!("{two:?}"));
    assert_eq!(one, two);
    // In input order: each is its single run.
    for (p, r) in ps.iter().zip(&one) {
        assert_eq!(*r, run_single_nonlinear(p, false).0);
        assert!(!r.peaks.is_empty() && r.stats.samples > 0);
    }
    // Different inputs give different results (the check can fail).
    assert_ne!(one[0], one[1]);
}

#[test]
fn the_scalar_time_loop_reproduces_the_lane_engine_statistics() {
    // The nonlinear engine's path (one f64 instance through the time loop) run with the linear
    // stepper gives the SIMD lane engine's result bit for bit: one loop, one way of forming the
    // statistics, whatever the group width.
    let ps = instances(3);
    let lanes = run_linear(&ps, Precision::F64, &|_| {});
    for (p, want) in ps.iter().zip(lanes) {
        let mut stepper = linear::LinearStepper::<f64>::new(&[p]);
        let got = run_group::<f64, _, _>(
            &mut stepper,
            &[LaneClock::of(p)],
            Timing::of(p),
            &mut NoObserver,
        );
        assert_eq!(got, vec![want.clone()]);
        assert_eq!(want, run_single(p, false).0);
    }
}

#[test]
fn a_failing_linkage_is_refused_before_it_runs_and_an_error_mid_run() {
    // A frame that cannot be built (it does not close at its working angle) has no model to
    // run: the build names the key ...
    let mut p = params(&[("simulation.duration", 0.5), ("simulation.skip", 0.1)]).into_params();
    p.frame.working_angle = 1.6;
    let e = pantosweep::model::build(&p).unwrap_err();
    assert_eq!(e.key(), "frame.working_angle", "{e}");
    // ... and a step that throws the frame out of the range where its loops close: an error
    // (which the engine reports as a diverged run), not a panic.
    let p = params(&[]);
    let m = NonlinearModel::new(&p).unwrap();
    let (mut s, _) = initial_state(&m, m.phase_at(0.0)).unwrap();
    s.alpha_dot = -2000.0; // rad/s
    let failure = (1..100).find_map(|n| step(&m, &mut s, m.phase_at(n as f64 * m.dt)).err());
    println!("{failure:?}");
    assert!(matches!(
        failure,
        Some(pantosweep::model::frame::FrameError::NoClosure { .. })
    ));
}

#[test]
fn simulate_nonlinear_json_has_the_linear_keys() {
    let keys = |model: &str| {
        let v = crate::common::simulate_json(&[
            "--model",
            model,
            "--speed-kmh",
            "40",
            "--set",
            "simulation.duration=2.5",
        ]);
        println!("{model}: {v}");
        let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        k.sort();
        (k, v)
    };
    let (kl, vl) = keys("linear");
    let (kn, vn) = keys("nonlinear");
    assert_eq!(kl, kn);
    assert_eq!(vn["model"], "nonlinear");
    assert_eq!(vn["status"], "ok");
    // The nonlinear modes are the linearised model's: the shipped linear defaults' to 1e-4.
    for i in 0..2 {
        let (a, b) = (
            vl["modes_hz"][i].as_f64().unwrap(),
            vn["modes_hz"][i].as_f64().unwrap(),
        );
        assert!(rel(b, a) < 1e-4, "{a} vs {b}");
    }
}
