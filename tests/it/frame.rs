//! The nonlinear frame linkage (src/model/frame.rs): closed-form kinematics against finite
//! differences, the Lagrangian terms, static equilibrium, energy conservation of a free
//! oscillation and the linearisation.

use pantosweep::model::frame::*;
use std::f64::consts::PI;

const F_S: f64 = DEFAULT_STATIC_FORCE;

/// Fourth-order central difference (truncation ~ h⁴ f⁽⁵⁾/30).
fn fd(f: impl Fn(f64) -> f64, x: f64, h: f64) -> f64 {
    (8.0 * (f(x + h) - f(x - h)) - (f(x + 2.0 * h) - f(x - 2.0 * h))) / (12.0 * h)
}

/// Difference of two angles, wrapped to (−π, π].
fn dang(a: f64, b: f64) -> f64 {
    let mut d = (a - b) % (2.0 * PI);
    if d > PI {
        d -= 2.0 * PI;
    } else if d <= -PI {
        d += 2.0 * PI;
    }
    d
}

/// Fourth-order FD of an angle-valued function (robust to ±π wrapping).
fn fd_angle(f: impl Fn(f64) -> f64, x: f64, h: f64) -> f64 {
    let f0 = f(x);
    fd(|a| f0 + dang(f(a), f0), x, h)
}

/// |analytic − fd| ≤ 1e-6 · max(|fd|, floor).
fn assert_rel(what: &str, analytic: f64, fd: f64, floor: f64) {
    let tol = 1e-6 * fd.abs().max(floor);
    assert!(
        (analytic - fd).abs() <= tol,
        "{what}: analytic {analytic:e} vs finite difference {fd:e} (|diff| {:e} > {tol:e})",
        (analytic - fd).abs()
    );
}

fn sample(p: &FrameParams, n: usize) -> Vec<f64> {
    let (lo, hi) = p.working_range();
    (0..=n)
        .map(|i| lo + (hi - lo) * i as f64 / n as f64)
        .collect()
}

/// Dissipation-free frame, optionally with gravity, calibrated for F_S.
fn conservative(gravity_z: f64) -> FrameParams {
    let mut p = FrameParams {
        gravity_z,
        ..FrameParams::default()
    }
    .without_dissipation();
    p.calibrate_preload(F_S).unwrap();
    p
}

/// Classic RK4 on (α, α̇) with a constant head force and no base excitation.
fn rk4_step(p: &FrameParams, f_head: f64, y: (f64, f64), dt: f64) -> (f64, f64) {
    let acc = |a: f64, v: f64| p.acceleration(a, v, f_head, 0.0).unwrap();
    let (a, v) = y;
    let (k1a, k1v) = (v, acc(a, v));
    let (k2a, k2v) = (
        v + 0.5 * dt * k1v,
        acc(a + 0.5 * dt * k1a, v + 0.5 * dt * k1v),
    );
    let (k3a, k3v) = (
        v + 0.5 * dt * k2v,
        acc(a + 0.5 * dt * k2a, v + 0.5 * dt * k2v),
    );
    let (k4a, k4v) = (v + dt * k3v, acc(a + dt * k3a, v + dt * k3v));
    (
        a + dt / 6.0 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a),
        v + dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v),
    )
}

/// Total mechanical energy with a constant (conservative) head force F_h: T + V_spring +
/// V_gravity + F_h z_G (the head force's potential, since its generalised force is −F_h z_G').
fn energy(p: &FrameParams, f_head: f64, a: f64, v: f64) -> f64 {
    p.kinetic_energy(a, v).unwrap()
        + p.spring_energy(a).unwrap()
        + p.gravity_energy(a).unwrap()
        + f_head * p.kinematics(a).unwrap().z_g
}

#[test]
fn default_is_valid_and_lands_in_the_linear_defaults_band() {
    let p = FrameParams::default();
    p.validate().unwrap();
    let lin = p.linearize(F_S).unwrap();
    println!("{lin:#?}");
    println!(
        "spring free length {:.6} m, preload {:.3} N",
        p.spring_free_length,
        p.spring_preload().unwrap()
    );
    let k0 = p.kinematics(p.working_angle).unwrap();
    for (name, pt) in [
        ("A", k0.a),
        ("B", k0.b),
        ("C", k0.c),
        ("D", k0.d),
        ("E", k0.e),
        ("F", k0.f),
        ("G", k0.g),
        ("K", k0.k),
        ("P", k0.p),
    ] {
        println!("{name} = [{:.4}, {:.4}] m", pt.x, pt.y);
    }
    println!(
        "alpha {:.3} beta {:.3} gamma {:.3} delta {:.3} mu {:.3} theta {:.3} deg; k2..k5 {:.4} {:.4} {:.4} {:.4}",
        k0.alpha.to_degrees(),
        k0.beta.to_degrees(),
        k0.gamma.to_degrees(),
        k0.delta.to_degrees(),
        k0.mu.to_degrees(),
        k0.theta.to_degrees(),
        k0.k2,
        k0.k3,
        k0.k4,
        k0.k5
    );
    assert!(lin.k1 > 0.0);
    assert!((8.0..=12.0).contains(&lin.m_frame), "M_F {}", lin.m_frame);
    assert!((1e3..=5e3).contains(&lin.k_frame), "K_F {}", lin.k_frame);
    assert!((20.0..=60.0).contains(&lin.c_frame), "C_F {}", lin.c_frame);
    assert!(
        (0.2..=1.0).contains(&lin.friction_frame),
        "B_F {}",
        lin.friction_frame
    );
    // The working range is a sensible collector stroke, the head seat stays level, the spring
    // stays in tension and lifts.
    let (lo, hi) = p.working_range();
    assert!(p.frame_displacement(lo).unwrap() < -0.05);
    assert!(p.frame_displacement(hi).unwrap() > 0.015);
    let th0 = p.kinematics(p.working_angle).unwrap().theta;
    for a in sample(&p, 200) {
        let k = p.kinematics(a).unwrap();
        let c = p.coefficients_from(&k);
        assert!(k.dz_g > 0.0);
        assert!(
            dang(k.theta, th0).abs() < 0.5f64.to_radians(),
            "head seat tilts at {a}"
        );
        assert!(
            c.spring_tension > 0.0 && c.spring_torque > 0.0,
            "spring slack at {a}"
        );
    }
}

#[test]
fn loop_closure_holds_over_the_working_range() {
    let p = FrameParams::default();
    for a in sample(&p, 2000) {
        let k = p.kinematics(a).unwrap();
        let res = k.closure_residual(&p);
        assert!(res < 1e-12, "closure residual {res:e} m at alpha {a}");
        // Every link keeps its length, and the upper frame its shape.
        let lens = [
            ((k.c - k.a).norm(), p.l_ac),
            ((k.d - k.c).norm(), p.l_cd),
            ((k.d - k.b).norm(), p.l_bd),
            ((k.g - k.c).norm(), p.l_cg),
            ((k.f - k.e).norm(), p.l_ef),
            ((k.f - k.g).norm(), p.l_gf),
            (
                (k.e - k.b).norm(),
                (p.e_on_rod[0].powi(2) + p.e_on_rod[1].powi(2)).sqrt(),
            ),
        ];
        for (i, (got, want)) in lens.iter().enumerate() {
            assert!(
                (got - want).abs() < 1e-12,
                "link {i} length {got} != {want}"
            );
        }
        let cg = k.g - k.c;
        let eps = dang(cg.y.atan2(cg.x), k.gamma);
        assert!(dang(eps, p.epsilon).abs() < 1e-12);
    }
}

#[test]
fn outside_the_closable_range_is_an_error() {
    let p = FrameParams::default();
    assert!(matches!(
        p.kinematics(0.05),
        Err(FrameError::NoClosure { .. })
    ));
    assert!(matches!(
        p.kinematics(1.6),
        Err(FrameError::NoClosure { .. })
    ));
    assert!(matches!(
        p.kinematics(f64::NAN),
        Err(FrameError::NotFinite(_))
    ));
    assert!(p.coefficients(0.05).is_err());
    let bad = FrameParams {
        branch_rod: 0,
        ..FrameParams::default()
    };
    assert!(bad.validate().is_err());
}

#[test]
fn velocity_ratios_and_their_derivatives_match_finite_differences() {
    let p = FrameParams::default();
    let h = 1e-3;
    let kin = |a: f64| p.kinematics(a).unwrap();
    for a in sample(&p, 20) {
        let k = kin(a);
        // k2…k5 against the angles.
        assert_rel("k2", k.k2, fd_angle(|x| kin(x).beta, a, h), 1e-3);
        assert_rel("k3", k.k3, fd_angle(|x| kin(x).gamma, a, h), 1e-3);
        assert_rel("k4", k.k4, fd_angle(|x| kin(x).mu, a, h), 1e-3);
        assert_rel("k5", k.k5, fd_angle(|x| kin(x).theta, a, h), 1e-3);
        // Their α-derivatives against the ratios.
        assert_rel("dk2", k.dk2, fd(|x| kin(x).k2, a, h), 1e-3);
        assert_rel("dk3", k.dk3, fd(|x| kin(x).k3, a, h), 1e-3);
        assert_rel("dk4", k.dk4, fd(|x| kin(x).k4, a, h), 1e-3);
        assert_rel("dk5", k.dk5, fd(|x| kin(x).k5, a, h), 1e-3);
        // z_G', z_G'' and all of G'.
        assert_rel("z_G'", k.dz_g, fd(|x| kin(x).z_g, a, h), 1e-3);
        assert_rel("z_G''", k.d2z_g, fd(|x| kin(x).dz_g, a, h), 1e-3);
        assert_rel("x_G'", k.dg.x, fd(|x| kin(x).g.x, a, h), 1e-3);
        assert_rel("x_G''", k.d2g.x, fd(|x| kin(x).dg.x, a, h), 1e-3);
        // The spring length.
        assert_rel("l_KP'", k.dl_kp, fd(|x| kin(x).l_kp, a, h), 1e-3);
        assert_rel("l_KP''", k.d2l_kp, fd(|x| kin(x).dl_kp, a, h), 1e-3);
        // The centres Q1…Q5.
        for i in 0..5 {
            for c in 0..2 {
                assert_rel(
                    &format!("dQ{}[{c}]", i + 1),
                    k.dq[i][c],
                    fd(|x| kin(x).q[i][c], a, h),
                    1e-3,
                );
                assert_rel(
                    &format!("d2Q{}[{c}]", i + 1),
                    k.d2q[i][c],
                    fd(|x| kin(x).dq[i][c], a, h),
                    1e-3,
                );
            }
        }
        // Hinge ratio derivatives.
        let r = k.hinge_ratio_derivs();
        for hg in 0..7 {
            assert_rel(
                &format!("dr_{}", HINGES[hg]),
                r[hg],
                fd(|x| kin(x).hinge_ratios()[hg], a, h),
                1e-3,
            );
        }
    }
}

#[test]
fn f2_is_half_the_derivative_of_the_effective_inertia() {
    let p = FrameParams::default();
    for a in sample(&p, 20) {
        let c = p.coefficients(a).unwrap();
        let dj = fd(|x| p.coefficients(x).unwrap().f1, a, 1e-3);
        assert_rel("f2", c.f2, 0.5 * dj, 1e-3);
        assert!(c.f1 > 0.0 && c.f3 > 0.0 && c.f4 > 0.0);
    }
}

#[test]
fn generalised_forces_are_gradients_of_their_potentials() {
    // With gravity on, so that every term is exercised.
    let mut p = FrameParams {
        gravity_z: -9.81,
        ..FrameParams::default()
    };
    p.calibrate_preload(F_S).unwrap();
    let h = 1e-3;
    for a in sample(&p, 20) {
        let c = p.coefficients(a).unwrap();
        let dvs = fd(|x| p.spring_energy(x).unwrap(), a, h);
        assert_rel("M_alpha", c.spring_torque, -dvs, 1.0);
        let dvg = fd(|x| p.gravity_energy(x).unwrap(), a, h);
        assert_rel("Q_gravity", c.gravity_torque, -dvg, 1.0);
        let dzg = fd(|x| p.kinematics(x).unwrap().z_g, a, h);
        let q = p.generalized_force(a, F_S).unwrap();
        assert_rel("Q", q, -dvs - dvg - F_S * dzg, 1.0);
        // The base excitation is gravity with g_z → −ζ.
        let zeta = 2.5;
        let qb = p.base_excitation_force(a, zeta).unwrap();
        assert_rel("Q_b", qb, -zeta / p.gravity_z * c.gravity_torque, 1.0);
        // The derivatives used by the linearisation.
        let dm = fd(|x| p.coefficients(x).unwrap().spring_torque, a, h);
        assert_rel("dM_alpha", c.d_spring_torque, dm, 1.0);
        let dmm = fd(|x| p.coefficients(x).unwrap().mass_moment, a, h);
        assert_rel("d mass_moment", c.d_mass_moment, dmm, 1.0);
    }
}

#[test]
fn static_equilibrium_after_calibration() {
    for (g, fs) in [(0.0, F_S), (0.0, 40.0), (0.0, 90.0), (-9.81, F_S)] {
        let mut p = FrameParams {
            gravity_z: g,
            ..FrameParams::default()
        };
        p.calibrate_preload(fs).unwrap();
        let a0 = p.working_angle;
        let q = p.generalized_force(a0, fs).unwrap();
        assert!(q.abs() < 1e-9, "Q(alpha0) = {q:e} (g_z {g}, F_s {fs})");
        let acc = p.acceleration(a0, 0.0, fs, 0.0).unwrap();
        assert!(acc.abs() < 1e-9, "alpha'' = {acc:e}");
        // It stays at rest, friction and damping included.
        let mut y = (a0, 0.0);
        for _ in 0..10_000 {
            y = rk4_step(&p, fs, y, 1e-4);
        }
        assert!(
            (y.0 - a0).abs() < 1e-12 && y.1.abs() < 1e-11,
            "drifted to {y:?}"
        );
        // A different head force is not an equilibrium.
        assert!(p.generalized_force(a0, fs + 1.0).unwrap().abs() > 0.5);
    }
    // The default is calibrated for F_S.
    let p = FrameParams::default();
    assert!(p.generalized_force(p.working_angle, F_S).unwrap().abs() < 1e-9);
}

/// Integrates a free oscillation and returns (max |E − E0|, E0, max T).
fn free_oscillation(
    p: &FrameParams,
    f_head: f64,
    y0: (f64, f64),
    dt: f64,
    t_end: f64,
) -> (f64, f64, f64) {
    let (lo, hi) = p.working_range();
    let e0 = energy(p, f_head, y0.0, y0.1);
    let (mut y, mut t, mut drift, mut tmax) = (y0, 0.0, 0.0f64, 0.0f64);
    while t < t_end && y.0 > lo - 0.05 && y.0 < hi + 0.05 {
        y = rk4_step(p, f_head, y, dt);
        t += dt;
        drift = drift.max((energy(p, f_head, y.0, y.1) - e0).abs());
        tmax = tmax.max(p.kinetic_energy(y.0, y.1).unwrap());
    }
    assert!(t >= t_end * 0.999 || t > 0.1, "left the range after {t} s");
    (drift, e0, tmax)
}

#[test]
fn energy_is_conserved_without_dissipation() {
    // (a) Head force held at F_s (a conservative load, potential F_s z_G): an oscillation of
    //     ±0.03 rad (≈ ±22 mm at G) about α0, several periods.
    let p = conservative(0.0);
    let a0 = p.working_angle;
    let (drift, e0, tmax) = free_oscillation(&p, F_S, (a0 - 0.03, 0.0), 1e-4, 3.0);
    println!("F_h = F_s: |dE| {drift:e} J, E0 {e0} J, T_max {tmax} J");
    assert!(tmax > 0.1);
    assert!(
        drift <= 1e-6 * e0 && drift <= 1e-6 * tmax,
        "drift {drift:e}"
    );

    // (b) Head detached (F_h = 0): only T + V_spring. The frame is thrown down from α0 at
    //     1 rad/s, turns and is flung up by the spring; integrate while it stays near the range.
    let (drift, e0, tmax) = free_oscillation(&p, 0.0, (a0, -1.0), 1e-4, 0.3);
    println!("F_h = 0: |dE| {drift:e} J, E0 {e0} J, T_max {tmax} J");
    assert!(
        drift <= 1e-6 * e0 && drift <= 1e-6 * tmax,
        "drift {drift:e}"
    );

    // (c) With gravity along z (T + V_spring + V_gravity + F_s z_G).
    let p = conservative(-9.81);
    let (drift, e0, tmax) = free_oscillation(&p, F_S, (a0 + 0.02, 0.5), 1e-4, 2.0);
    println!("gravity: |dE| {drift:e} J, E0 {e0} J, T_max {tmax} J");
    assert!(
        drift <= 1e-6 * e0 && drift <= 1e-6 * tmax,
        "drift {drift:e}"
    );

    // And the check can fail: with the default hinge damping, friction and spring damper the
    // same swing loses energy.
    let damped = FrameParams::default();
    let (drift, _, tmax) = free_oscillation(&damped, F_S, (a0 - 0.03, 0.0), 1e-4, 1.0);
    assert!(drift > 1e-2 * tmax);
}

#[test]
fn k_frame_is_the_derivative_of_the_static_generalised_force() {
    for g in [0.0, -9.81] {
        let mut p = FrameParams {
            gravity_z: g,
            ..FrameParams::default()
        };
        p.calibrate_preload(F_S).unwrap();
        let lin = p.linearize(F_S).unwrap();
        let a0 = p.working_angle;
        let dq = fd(|a| p.generalized_force(a, F_S).unwrap(), a0, 1e-3);
        assert_rel("K_F", lin.k_frame, -dq / (lin.k1 * lin.k1), 1.0);
        let c = p.coefficients(a0).unwrap();
        let k1 = fd(|a| p.kinematics(a).unwrap().z_g, a0, 1e-3);
        assert_rel("k1", lin.k1, k1, 1e-3);
        assert_rel("M_F", lin.m_frame, c.f1 / (k1 * k1), 1.0);
        assert_rel("C_F", lin.c_frame, c.f3 / (k1 * k1), 1.0);
        assert_rel("B_F", lin.friction_frame, c.f4 / k1.abs(), 1.0);
        assert_rel(
            "v_eps",
            lin.friction_velocity,
            k1 * p.friction_velocity,
            1e-3,
        );
    }
}

/// Period of the oscillation of α about α0 from its upward zero crossings (linear interpolation),
/// and the highest α reached, for a release at rest from α0 − amplitude.
fn period(p: &FrameParams, amplitude: f64, dt: f64) -> (f64, f64) {
    let a0 = p.working_angle;
    let mut y = (a0 - amplitude, 0.0);
    let (mut t, mut crossings, mut top) = (0.0, Vec::new(), f64::MIN);
    while crossings.len() < 4 {
        let y1 = rk4_step(p, F_S, y, dt);
        let (u0, u1) = (y.0 - a0, y1.0 - a0);
        if u0 < 0.0 && u1 >= 0.0 {
            crossings.push(t + dt * u0 / (u0 - u1));
        }
        top = top.max(y1.0);
        y = y1;
        t += dt;
        assert!(t < 20.0);
    }
    ((crossings[3] - crossings[0]) / 3.0, top)
}

#[test]
fn small_oscillations_follow_the_linearisation_large_ones_do_not() {
    // Dissipation off, head force held at F_s: the lumped frame oscillates at sqrt(K_F/M_F),
    // symmetrically about α0.
    let p = conservative(0.0);
    let lin = p.linearize(F_S).unwrap();
    let a0 = p.working_angle;
    let t_lin = 2.0 * PI * (lin.m_frame / lin.k_frame).sqrt();
    let amp = 1e-5;
    let (t_small, top) = period(&p, amp, 1e-4);
    println!(
        "linear period {t_lin} s, nonlinear ({amp} rad) {t_small} s, overshoot {}",
        (top - a0) / amp
    );
    assert!((t_small / t_lin - 1.0).abs() < 1e-4);
    assert!(((top - a0) / amp - 1.0).abs() < 1e-3);
    // Released 0.08 rad (≈ 60 mm at G) below α0. In α the swing stays nearly harmonic (the
    // spring's stiffening and the lever's geometry almost cancel), but z_G(α) is curved
    // (z_G'' ≈ −1.3 k1): at G the swing is clearly asymmetric, where the linear frame's is not.
    let amp = 0.08;
    let (t_large, top) = period(&p, amp, 1e-4);
    let z_down = p.frame_displacement(a0 - amp).unwrap();
    let z_up = p.frame_displacement(top).unwrap();
    let ratio = -z_up / z_down;
    println!("nonlinear ({amp} rad) {t_large} s, swing at G {z_down} m .. {z_up} m");
    assert!((t_large / t_lin - 1.0).abs() > 1e-3);
    assert!((ratio - 1.0).abs() > 0.05, "z swing ratio {ratio}");
}

#[test]
fn parameters_deserialize_with_defaults_and_reject_unknown_keys() {
    let p: FrameParams = toml::from_str("").unwrap();
    assert_eq!(p, FrameParams::default());
    let q: FrameParams = toml::from_str("l_ac = 0.41\nb = [0.15, -0.05]\n").unwrap();
    assert_eq!(q.l_ac, 0.41);
    assert_eq!(q.b, [0.15, -0.05]);
    assert_eq!(q.l_cg, FrameParams::default().l_cg);
    assert!(toml::from_str::<FrameParams>("lower_length = 0.4\n").is_err());
    let json = serde_json::to_string(&p).unwrap();
    assert_eq!(serde_json::from_str::<FrameParams>(&json).unwrap(), p);
}
