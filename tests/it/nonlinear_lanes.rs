//! The nonlinear frame on SIMD lanes (src/integrate/nonlinear_lanes.rs,
//! src/model/frame_lanes.rs, engine::cpu::run_nonlinear): its kinematics agree with the f64
//! frame to rounding, a batch agrees with the scalar reference runner to 2e-12 in mean, max and
//! min and within the reference's own rounding noise in every statistic (with friction, finger
//! plates, the dynamic bogie and full base excitation), every SIMD level gives bitwise the same
//! results, and a failing linkage is a diverged lane.

use crate::common::rel;
use pantosweep::engine::cpu::{
    run_nonlinear, run_nonlinear_at, run_nonlinear_reference, run_single_nonlinear, SimdLevel,
};
use pantosweep::engine::time_loop::{run_group, NoObserver};
use pantosweep::engine::timing::{LaneClock, Timing};
use pantosweep::engine::{RunResult, RunStatus};
use pantosweep::integrate::nonlinear::{initial_state, step, NonlinearModel};
use pantosweep::integrate::nonlinear_lanes::NonlinearLanes;
use pantosweep::integrate::stepper::Stepper;
use pantosweep::model::frame_lanes::{step_terms, FrameLanes};
use pantosweep::model::BuiltModel;
use pantosweep::params::{Params, ParamsBuilder};

fn build(sets: &[(&str, toml::Value)]) -> BuiltModel {
    let mut b = ParamsBuilder::defaults();
    for (k, v) in sets {
        b.set(k, v.clone(), "test").unwrap();
    }
    pantosweep::model::validated(&b).unwrap()
}

/// Instances over speed and plates (one without), with the hinge friction scaled ×0–×20, the
/// dynamic bogie and the full base excitation on some, gravity on one.
fn instances(n: usize) -> Vec<BuiltModel> {
    (0..n)
        .map(|i| {
            let f = |x: f64| toml::Value::Float(x);
            let friction = [0.0, 1.0, 5.0, 20.0][i % 4];
            let mut sets = vec![
                ("simulation.speed_kmh", f(20.0 + 9.0 * i as f64)),
                ("track.tolerance", f(0.003 * (i % 4) as f64)),
                ("track.beam_length", f(3.0)),
                ("simulation.duration", f(0.6 + 0.1 * (i % 3) as f64)),
                ("simulation.skip", f(0.1)),
                ("frame.friction_a", f(0.0364 * friction)),
                ("frame.friction_c", f(0.05 * friction)),
                ("bogie.dynamic", toml::Value::Boolean(i % 3 == 1)),
                (
                    "simulation.full_base_excitation",
                    toml::Value::Boolean(i % 2 == 0),
                ),
            ];
            if i == 5 {
                sets.push(("frame.gravity_z", f(-9.81)));
            }
            build(&sets)
        })
        .collect()
}

#[test]
fn frame_step_terms_are_the_f64_coefficients_to_rounding() {
    let p = crate::common::built(&Params::default());
    let m = NonlinearModel::new(&p).unwrap();
    let lanes = FrameLanes::new(&m.frame);
    let (lo, hi) = m.frame.working_range();
    let mut worst = 0.0_f64;
    for i in 0..=200 {
        let alpha = lo + (hi - lo) * i as f64 / 200.0;
        let want = m.frame.coefficients(alpha).unwrap();
        let got = step_terms(&lanes, alpha);
        for (name, g, w) in [
            ("f1", got.f1, want.f1),
            ("f2", got.f2, want.f2),
            ("f3", got.f3, want.f3),
            ("f4", got.f4, want.f4),
            ("z_g", got.z_g, want.z_g),
            ("dz_g", got.dz_g, want.dz_g),
            ("spring_torque", got.spring_torque, want.spring_torque),
            ("mass_moment", got.mass_moment, want.mass_moment),
        ] {
            let r = rel(g, w);
            assert!(r < 1e-12, "{name} at alpha = {alpha}: {g} vs {w} ({r:e})");
            worst = worst.max(r);
        }
    }
    println!("worst relative difference of the step terms: {worst:e}");
    // Where the reference cannot close a loop, the lane is NaN.
    for alpha in [2.5, -2.0, f64::NAN] {
        assert!(m.frame.coefficients(alpha).is_err());
        let t = step_terms(&lanes, alpha);
        assert!(t.f1.is_nan() && t.dz_g.is_nan(), "alpha = {alpha}: {t:?}");
    }
}

/// The scalar reference with z_G(α0) one ulp up: a perturbation at the rounding of the
/// frame's kinematics, to measure how far rounding alone moves each statistic.
fn reference_one_ulp_off(p: &BuiltModel) -> RunResult {
    let mut m = NonlinearModel::new(p).unwrap();
    m.z_g0 = m.z_g0.next_up();
    run_group::<f64, _, _>(&mut m, &[LaneClock::of(p)], Timing::of(p), &mut NoObserver).remove(0)
}

fn statistics(r: &RunResult) -> [f64; 4] {
    [r.stats.mean_n, r.stats.std_n, r.stats.max_n, r.stats.min_n]
}

#[test]
fn lanes_match_the_scalar_reference_to_its_rounding() {
    let ps = instances(12);
    let lanes = run_nonlinear(&ps, &|_| {});
    let reference = run_nonlinear_reference(&ps, &|_| {});
    let (mut worst, mut noise) = ([0.0_f64; 4], [0.0_f64; 4]);
    for (i, ((got, want), p)) in lanes.iter().zip(&reference).zip(&ps).enumerate() {
        assert_eq!(got.status, want.status, "instance {i}");
        assert_eq!(got.status, RunStatus::Ok, "instance {i}");
        assert_eq!(got.stats.samples, want.stats.samples);
        assert_eq!(
            got.stats.contact_losses, want.stats.contact_losses,
            "instance {i}"
        );
        let off = statistics(&reference_one_ulp_off(p));
        let (g, w) = (statistics(got), statistics(want));
        for k in 0..4 {
            worst[k] = worst[k].max(rel(g[k], w[k]));
            noise[k] = noise[k].max(rel(off[k], w[k]));
            // Mean, max and min to a couple of 1e-12 (σ, about 1 % of the mean, is bounded by
            // the rounding noise below).
            assert!(
                k == 1 || rel(g[k], w[k]) <= 2e-12,
                "instance {i} statistic {k}: {} vs {} ({:e})",
                g[k],
                w[k],
                rel(g[k], w[k])
            );
        }
    }
    println!("lanes vs reference, worst relative mean, std, max, min: {worst:?}");
    println!("reference vs itself with z_G(α0) one ulp off:          {noise:?}");
    // The lanes are as close to the reference as its own rounding noise.
    for k in 0..4 {
        assert!(
            worst[k] <= 4.0 * noise[k].max(1e-13),
            "statistic {k}: {} against a rounding noise of {}",
            worst[k],
            noise[k]
        );
    }
    // The batch is not trivial: the plates excite it, and instances differ.
    assert!(reference.iter().any(|r| r.stats.std_n > 0.1));
    assert_ne!(lanes[1].stats, lanes[2].stats);
}

#[test]
fn every_simd_level_gives_bitwise_the_portable_result() {
    let ps = instances(21); // more than one group, one of them short, at every width
    let portable = run_nonlinear_at(SimdLevel::Portable, &ps, &|_| {});
    for level in SimdLevel::available() {
        let got = run_nonlinear_at(level, &ps, &|_| {});
        assert_eq!(got, portable, "{level:?}");
    }
    for (p, r) in ps.iter().zip(&portable).step_by(5) {
        assert_eq!(*r, run_single_nonlinear(p, false).0);
    }
    println!("levels checked: {:?}", SimdLevel::available());
}

#[test]
fn a_frame_that_does_not_build_never_reaches_the_engine() {
    // The engine takes built models only, and a frame that does not close at its working
    // angle does not build: the build refuses it, naming the key.
    let mut bad = instances(2)[1].clone().into_params();
    bad.frame.working_angle = 1.6;
    let e = pantosweep::model::build(&bad).unwrap_err();
    assert_eq!(e.key(), "frame.working_angle", "{e}");
}

#[test]
fn a_linkage_that_stops_closing_is_nan_in_its_lane_at_the_reference_failing_step() {
    let p = build(&[]);
    let m = NonlinearModel::new(&p).unwrap();
    let lanes = NonlinearLanes::<f64>::new(&[&p]).unwrap();
    let (mut s, _) = initial_state(&m, m.phase_at(0.0)).unwrap();
    let (mut l, _) = lanes.initial(m.phase_at(0.0));
    s.alpha_dot = -2000.0; // rad/s: α leaves the range where the loops close
    l.alpha_dot = -2000.0;
    let mut failed_at = None;
    for n in 1..100 {
        let at = m.phase_at(n as f64 * m.dt);
        let want = step(&m, &mut s, at);
        let got = lanes.step(&mut l, at);
        match want {
            Ok(out) => {
                assert!(rel(got.contact_force, out.contact_force) < 1e-9, "step {n}");
                assert!(got.contact_force.is_finite());
            }
            Err(_) => {
                assert!(got.contact_force.is_nan() && !got.in_contact, "step {n}");
                assert!(lanes.excursion(&l).is_nan());
                failed_at = Some(n);
                break;
            }
        }
    }
    let n = failed_at.expect("the reference fails within 100 steps");
    let after = lanes.step(&mut l, m.phase_at((n + 1) as f64 * m.dt));
    assert!(after.contact_force.is_nan() && l.alpha.is_nan() && l.u_head.is_nan());
}
