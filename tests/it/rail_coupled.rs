//! Tests of the coupled step of a collector chain on the modal dynamic rail. Run with
//! `--nocapture` for the tables.

use crate::common;

use common::{metro, metro_chain};
use pantosweep::integrate::coupled::*;
use pantosweep::model::chain::ChainSpec;
use pantosweep::model::rail_dynamic::*;
use pantosweep::real::SimdLevel;
use std::f64::consts::PI;
use std::sync::Arc;

const KC: f64 = 82_300.0;

fn coefficients(spec: &DynamicRailSpec, chain: &ChainSpec, dt: f64) -> CoupledCoefficients {
    coefficients_with(spec, chain, BaseExcitation::Head, dt)
}

fn coefficients_with(
    spec: &DynamicRailSpec,
    chain: &ChainSpec,
    base: BaseExcitation,
    dt: f64,
) -> CoupledCoefficients {
    let rail = Arc::new(DynamicRail::new(spec).unwrap());
    let window = (spec.span, rail.length() - spec.span);
    let z0 = head_static_height(&rail, chain.static_force, KC, window).unwrap();
    CoupledCoefficients::new(chain, base, rail, KC, dt, z0).unwrap()
}

/// The gap after a step, from the new state: z_H0 + u_1 − w(x_c) − b(x_c) F_c.
fn gap(c: &CoupledCoefficients, s: &CoupledState, x: f64, force: f64) -> f64 {
    c.head_static() + s.u[0] - c.rail_position(s, x) - c.rail().bubble_compliance(x) * force
}

#[test]
fn static_equilibrium_defines_the_static_force_and_is_a_fixed_point() {
    // Gravity 0: the static forces along the window have the harmonic mean F_s.
    let spec = DynamicRailSpec {
        gravity: 0.0,
        ..metro(5, 8, 40)
    };
    let chain = metro_chain();
    let c = coefficients(&spec, &chain, 5e-4);
    let (x0, x1) = (spec.span, 4.0 * spec.span);
    let n = 3000;
    let mean_inv: f64 = (0..n)
        .map(|i| {
            let x = x0 + (i as f64 + 0.5) * (x1 - x0) / n as f64;
            1.0 / c.initial(x, 0.0, 0.0).1.contact_force
        })
        .sum::<f64>()
        / n as f64;
    println!(
        "harmonic mean of the static force: {:.9} N (F_s = 110)",
        1.0 / mean_inv
    );
    assert!((1.0 / mean_inv - chain.static_force).abs() <= 1e-6 * chain.static_force);

    // With gravity, standing still: the equilibrium is kept step after step, and exact contact.
    let c = coefficients(&metro(5, 8, 40), &chain, 5e-4);
    let x = 2.37 * spec.span;
    let (mut s, out0) = c.initial(x, 0.0, 0.0);
    assert!(out0.in_contact);
    for _ in 0..2000 {
        let out = c.step(&mut s, x, 0.0, 0.0);
        assert!((out.contact_force - out0.contact_force).abs() <= 1e-9 * out0.contact_force);
    }
    let g = gap(&c, &s, x, out0.contact_force);
    assert!((KC * g - out0.contact_force).abs() <= 1e-9 * out0.contact_force);
}

#[test]
fn slow_motion_follows_the_static_equilibrium() {
    // 1 km/h, gravity 0, a contact spring far stiffer than the rail: the step's contact force is
    // the quasi-static one of the reduced model at every x (the limit the stiffness model with
    // the FE profile must reproduce).
    let spec = DynamicRailSpec {
        gravity: 0.0,
        ..metro(5, 8, 40)
    };
    let chain = metro_chain();
    let rail = Arc::new(DynamicRail::new(&spec).unwrap());
    let kc = 1e9;
    let z0 = head_static_height(&rail, chain.static_force, kc, (8.0, 32.0)).unwrap();
    let c = CoupledCoefficients::new(&chain, BaseExcitation::Head, rail, kc, 1e-3, z0).unwrap();
    let (speed, x0) = (1.0 / 3.6, 2.0 * spec.span);
    let (mut s, _) = c.initial(x0, 0.0, 0.0);
    let steps = (spec.span / speed / c.dt()) as usize;
    let (mut worst, mut fmin, mut fmax) = (0.0f64, f64::INFINITY, 0.0f64);
    for k in 1..=steps {
        let x = x0 + speed * k as f64 * c.dt();
        let f = c.step(&mut s, x, 0.0, 0.0).contact_force;
        let f_static = c.initial(x, 0.0, 0.0).1.contact_force;
        worst = worst.max(((f - f_static) / f_static).abs());
        (fmin, fmax) = (fmin.min(f), fmax.max(f));
    }
    println!("1 km/h over a span: F_c in [{fmin:.4}, {fmax:.4}] N, max |F − F_static|/F_static = {worst:.2e}");
    assert!(
        fmax - fmin > 1.0,
        "the static force must vary along the span"
    );
    assert!(worst <= 1e-3);
}

#[test]
fn contact_is_exact_in_every_step_through_losses_of_contact() {
    let chain = ChainSpec {
        static_force: 20.0,
        ..metro_chain()
    };
    let spec = metro(5, 8, 40);
    let c = coefficients(&spec, &chain, 2e-4);
    let (speed, x0) = (120.0 / 3.6, spec.span);
    let (mut s, _) = c.initial(x0, 0.0, 0.0);
    let (mut losses, mut steps) = (0, 0);
    for k in 1..=5000 {
        let t = k as f64 * c.dt();
        let x = x0 + speed * t;
        let zeta = 30.0 * (2.0 * PI * 9.0 * t).sin();
        let out = c.step(&mut s, x, zeta, 0.0);
        let g = gap(&c, &s, x, out.contact_force);
        if out.in_contact {
            assert!(g > 0.0);
            assert!((KC * g - out.contact_force).abs() <= 1e-8 * chain.static_force);
        } else {
            losses += 1;
            assert_eq!(out.contact_force, 0.0);
            assert!(g <= 1e-15, "separated with gap {g}");
        }
        steps += 1;
    }
    println!("{losses} of {steps} steps out of contact");
    assert!(
        losses > 50 && losses < steps - 50,
        "the case must both touch and separate"
    );
}

#[test]
fn base_excitation_loads_the_head_or_every_mass() {
    // A steady ζ₀ (ramped in), heavily damped chain, standing still: the static equilibrium of
    // K u = e_1 (F_s − F) − b ζ₀ against the rail, F = (z_H0 − w_g + F_s s_1 − ζ₀ Σ b_i s_i)
    // / (1/k_c + s_1 + c_rail), s_i = Σ_{l ≥ i} 1/k_l (the chain's flexibility is s_max(i,j)).
    let spec = DynamicRailSpec {
        rayleigh_alpha: 20.0,
        ..metro(5, 8, 40)
    };
    let x = 2.37 * spec.span;
    let zeta0 = 3.0;
    for mode in [
        BaseExcitation::Head,
        BaseExcitation::AllMasses,
        BaseExcitation::Loads([10.31, 2.0, 30.0, 0.0]),
    ] {
        let chain = ChainSpec {
            dampings: vec![400.0, 300.0, 500.0],
            ..metro_chain()
        };
        let c = coefficients_with(&spec, &chain, mode, 1e-3);
        let (mut s, _) = c.initial(x, 0.0, 0.0);
        let mut out = None;
        for k in 1..=8000 {
            let t = k as f64 * c.dt();
            let ramp = if t < 1.0 {
                (1.0 - (PI * t).cos()) / 2.0
            } else {
                1.0
            };
            out = Some(c.step(&mut s, x, zeta0 * ramp, 0.0));
        }
        let k = &chain.stiffnesses;
        let flex = |i: usize| k[i..].iter().map(|k| 1.0 / k).sum::<f64>();
        let load: f64 = match mode {
            BaseExcitation::Head => chain.masses[0] * flex(0),
            BaseExcitation::AllMasses => (0..3).map(|i| chain.masses[i] * flex(i)).sum(),
            BaseExcitation::Loads(l) => (0..3).map(|i| l[i] * flex(i)).sum(),
        };
        let rail = c.rail();
        let g0 = c.head_static() - rail.static_sag(x) + chain.static_force * flex(0);
        let expected = (g0 - zeta0 * load) / (1.0 / KC + flex(0) + rail.modal_static_compliance(x));
        let got = out.unwrap().contact_force;
        println!("{mode:?}: F_c = {got:.9} N, static closed form {expected:.9} N");
        assert!((got - expected).abs() <= 1e-6 * expected);
    }
}

/// F_c every 1 ms over 1 s at 100 km/h with a smooth base excitation, time step `dt`.
fn history(spec: &DynamicRailSpec, dt: f64) -> Vec<f64> {
    let c = coefficients(spec, &metro_chain(), dt);
    let (speed, x0) = (100.0 / 3.6, spec.span);
    let (mut s, _) = c.initial(x0, 0.0, 0.0);
    let per_ms = (1e-3 / dt).round() as usize;
    let mut out = Vec::new();
    for k in 1..=1000 * per_ms {
        let t = k as f64 * dt;
        let zeta = 0.5 * (2.0 * PI * 3.0 * t).sin();
        let o = c.step(&mut s, x0 + speed * t, zeta, 0.0);
        assert!(o.in_contact, "the convergence case keeps contact");
        if k % per_ms == 0 {
            out.push(o.contact_force);
        }
    }
    out
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn coupled_response_converges_in_dt_with_order_two() {
    let spec = metro(6, 8, 40);
    let runs: Vec<Vec<f64>> = [1e-3, 5e-4, 2.5e-4, 1.25e-4]
        .iter()
        .map(|&dt| history(&spec, dt))
        .collect();
    println!("dt [s]     max |F(dt) − F(dt/2)| [N]  order");
    let mut prev: Option<f64> = None;
    for (i, w) in runs.windows(2).enumerate() {
        let d = max_diff(&w[0], &w[1]);
        let order = prev.map(|p| (p / d).log2());
        println!("{:.3e}  {d:25.6e}  {order:?}", 1e-3 / 2f64.powi(i as i32));
        if let Some(o) = order {
            assert!((1.8..=2.2).contains(&o), "time order {o}");
        }
        prev = Some(d);
    }
}

#[test]
fn coupled_response_converges_in_modes() {
    let base = metro(6, 8, 0);
    let all = base.free_dofs();
    let reference = history(&DynamicRailSpec { modes: all, ..base }, 5e-4);
    let sigma = |f: &[f64]| {
        let m = f.iter().sum::<f64>() / f.len() as f64;
        (f.iter().map(|x| (x - m).powi(2)).sum::<f64>() / f.len() as f64).sqrt()
    };
    println!("modes  sigma(F_c) [N]  max |F − F_all| [N]   (all = {all})");
    let mut last = f64::INFINITY;
    for modes in [6, 12, 24, 48] {
        let f = history(&DynamicRailSpec { modes, ..base }, 5e-4);
        let d = max_diff(&f, &reference);
        println!("{modes:5}  {:14.6}  {d:19.6e}", sigma(&f));
        // Past the first few span modes, each doubling of the modes at least halves the error.
        let factor = if modes > 12 { 0.5 } else { 1.0 };
        assert!(d < factor * last, "{modes} modes: {d} after {last}");
        last = d;
    }
    println!("{all:5}  {:14.6}  {:19.6e}", sigma(&reference), 0.0);
    assert!(last < 0.02 * sigma(&reference));
}

#[test]
fn a_static_rail_lifts_by_the_fe_deflection_under_the_contact_force() {
    // The rail of rail_dynamic.rs's `all_modes_static_compliance_equals_the_static_fe_rail`,
    // without gravity and with every mode: at rest the rail's displacement at the contact point
    // is F_c times the static FE rail's compliance there, and the nearest bracket's is F_c times
    // the FE deflection at that bracket under a unit load at the contact point.
    let fem = crate::common::metro_fem(7, 8);
    let mut spec = DynamicRailSpec {
        gravity: 0.0,
        ..metro(7, 8, 0)
    };
    spec.modes = spec.free_dofs();
    let c = coefficients(&spec, &metro_chain(), 5e-4);
    let x0 = 3.0 * spec.span;
    println!("x in span [m]  F_c [N]  uplift [mm]  F_c c_FE [mm]  bracket [mm]  FE [mm]");
    for frac in [0.1, 0.25, 0.37, 0.62, 0.81] {
        let x = frac * spec.span;
        let out = c.initial(x0 + x, 0.0, 0.0).1;
        let f = out.contact_force;
        let want = f * fem.compliance_at(x).unwrap();
        let (_, ws) = fem.deflection_curve(x).unwrap();
        let bracket = f * if frac < 0.5 { ws[0] } else { ws[ws.len() - 1] };
        println!(
            "{x:13.3}  {f:7.3}  {:11.6}  {:13.6}  {:12.6}  {:7.6}",
            out.rail_uplift * 1e3,
            want * 1e3,
            out.support_uplift * 1e3,
            bracket * 1e3
        );
        assert!((out.rail_uplift - want).abs() <= 1e-6 * want, "at x = {x}");
        assert!(
            (out.support_uplift - bracket).abs() <= 1e-6 * want,
            "bracket, load at x = {x}"
        );
    }
}

#[test]
fn each_step_reports_the_rails_displacement_at_the_contact_and_at_the_nearest_bracket() {
    // Moving, with gravity and displaced brackets: the step's O(1) uplift (from the predictor
    // and the corrector's increment) equals the rail's position evaluated from the new state,
    // and the bracket's equals the modal deflection at the bracket nearest the contact point.
    // Over the run that nearest bracket's largest uplift is every bracket's.
    let spec = metro(6, 8, 60);
    let heights = [0.0, 1e-3, -2e-3, 0.5e-3, 0.0, -1e-3, 2e-3];
    let c = coefficients(&spec, &metro_chain(), 2e-4)
        .with_bracket_heights(&heights)
        .unwrap();
    let (speed, x0) = (100.0 / 3.6, spec.span);
    let (mut s, _) = c.initial(x0, 0.0, 0.0);
    let steps = ((3.5 * spec.span / speed) / c.dt()) as usize;
    let (mut nearest_max, mut all_max) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    let mut worst = 0.0f64;
    for k in 1..=steps {
        let t = k as f64 * c.dt();
        let x = x0 + speed * t;
        let zeta = 2.0 * (2.0 * PI * 4.0 * t).sin();
        let o = c.step(&mut s, x, zeta, 0.0);
        let at_contact = c.rail_position(&s, x) + c.rail().bubble_compliance(x) * o.contact_force;
        // Mid-span (x = 20 m here) is a tie: the rail takes the even bracket.
        let bracket_x = (x / spec.span).round_ties_even() * spec.span;
        let at_bracket = c.modal().deflection(&s.rail, bracket_x);
        worst = worst
            .max((o.rail_uplift - at_contact).abs())
            .max((o.support_uplift - at_bracket).abs());
        nearest_max = nearest_max.max(o.support_uplift);
        for j in 0..=spec.spans {
            all_max = all_max.max(c.modal().deflection(&s.rail, j as f64 * spec.span));
        }
    }
    println!(
        "largest difference {worst:.2e} m; nearest bracket's max {:.4} mm, every bracket's {:.4} mm",
        nearest_max * 1e3,
        all_max * 1e3
    );
    assert!(worst <= 1e-15, "{worst:e} m");
    assert!(
        (nearest_max - all_max).abs() <= 1e-15,
        "{nearest_max} m: a bracket away from the collector rose higher, {all_max} m"
    );
}

#[test]
fn the_modal_loops_give_bitwise_the_same_run_at_every_simd_level() {
    // The one-load predictor and corrector run over the modes in vector chunks of 8
    // (`ModalNewmark`); 37 modes leave a tail of 5. The whole coupled run (forces, uplifts and
    // the final state) is bitwise the same at every level, and the corrector's modal state
    // under a moving force is bitwise that of the update written mode by mode.
    let spec = metro(6, 8, 37);
    let rail = Arc::new(DynamicRail::new(&spec).unwrap());
    let dt = 1e-4;
    let chain = metro_chain();
    let window = (spec.span, rail.length() - spec.span);
    let z0 = head_static_height(&rail, chain.static_force, KC, window).unwrap();
    let modal = ModalNewmark::new(Arc::clone(&rail), dt).unwrap();
    let (speed, x0) = (90.0 / 3.6, spec.span);
    let steps = ((3.0 * spec.span / speed) / dt) as usize;
    let run = |level: SimdLevel| {
        let at = Arc::new(modal.clone().at_level(level));
        let c = CoupledCoefficients::with_modal(&chain, BaseExcitation::Head, at, KC, z0).unwrap();
        let (mut s, _) = c.initial(x0, 0.0, 0.0);
        let mut bits = Vec::new();
        for k in 1..=steps {
            let t = k as f64 * dt;
            let zeta = 3.0 * (2.0 * PI * 5.0 * t).sin();
            let o = c.step(&mut s, x0 + speed * t, zeta, 0.0);
            bits.extend([o.contact_force, o.rail_uplift, o.support_uplift].map(f64::to_bits));
        }
        let state = [&s.u, &s.v, &s.a, &s.rail.q, &s.rail.qd, &s.rail.qdd];
        bits.extend(state.iter().flat_map(|v| v.iter().map(|x| x.to_bits())));
        bits
    };
    let levels = [SimdLevel::Portable, SimdLevel::Avx2, SimdLevel::Avx512];
    let portable = run(SimdLevel::Portable);
    for level in &levels[1..] {
        assert!(
            run(*level) == portable,
            "{level:?} differs from the portable run"
        );
    }

    // The corrector alone under a moving force, against Newmark's update mode by mode.
    let (ca, cb, cc) = modal.coefficients();
    let (a0, a1) = (4.0 / (dt * dt), 4.0 / dt);
    for level in levels {
        let at = modal.clone().at_level(level);
        let mut s = ModalState::rest(rail.modes());
        let mut r = ModalState::rest(rail.modes());
        for k in 1..=2000 {
            let (x, force) = (
                x0 + speed * k as f64 * dt,
                100.0 + 30.0 * (k as f64 * 0.01).sin(),
            );
            at.step_force(&mut s, x, force);
            let (e, xi) = rail.shape_at(x);
            let n = rail.shape_functions(xi);
            for (j, b) in rail.element_modes(e).chunks_exact(4).enumerate() {
                let p = n[0] * b[0] + n[1] * b[1] + n[2] * b[2] + n[3] * b[3];
                let (q, qd, qdd) = (r.q[j], r.qd[j], r.qdd[j]);
                let dq = ca[j] * q + cb[j] * qd + cc[j] * (qdd + p * force);
                let a_new = a0 * dq - a1 * qd - qdd;
                r.qd[j] += dt / 2.0 * (qdd + a_new);
                r.q[j] += dq;
                r.qdd[j] = a_new;
            }
        }
        assert!(
            s == r,
            "{level:?}: the corrector differs from the update mode by mode"
        );
        assert!(s.q.iter().any(|q| q.abs() > 0.0));
    }
}
