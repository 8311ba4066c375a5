//! The paper-mode linear model against analytical results: exact equilibrium, modal
//! frequencies, the closed-form frequency response, the order of convergence and the energy
//! balance of the explicit Newmark step.

use pantosweep::engine::cpu::{run_lane_group, run_single, LinearModel};
use pantosweep::engine::timing::Timing;
use pantosweep::integrate::explicit::{initial_state, step, LinearCoefficients, LinearState};
use pantosweep::integrate::stepper::TrackPhase;
use pantosweep::model::pantograph::LinearPantograph;
use pantosweep::model::BuiltModel;
use pantosweep::params::ParamsBuilder;
use pantosweep::stats::{spectral_peaks, ContactStats, StatsAccumulator};

fn params(sets: &[(&str, f64)]) -> BuiltModel {
    let mut b = ParamsBuilder::defaults();
    for (k, v) in sets {
        b.set(k, toml::Value::Float(*v), "test").unwrap();
    }
    pantosweep::model::validated(&b).unwrap()
}

/// With λ = 0 and no track excitation the state stays at equilibrium: F_c = F_s at every step.
#[test]
fn equilibrium_is_exact_without_excitation_at_any_speed() {
    for speed in [0.0, 20.0, 40.0, 80.0, 137.0] {
        let mut p = params(&[
            ("simulation.speed_kmh", speed),
            ("track.tolerance", 0.0),
            ("simulation.duration", 2.0),
        ])
        .into_params();
        p.catenary.k_min = p.catenary.k_max;
        let p = crate::common::built(&p);
        let (result, samples) = run_single(&p, true);
        let f_s = p.pantograph.static_force;
        for s in &samples {
            assert!(
                (s.contact_force - f_s).abs() <= 1e-12 * f_s,
                "F_c = {} at t = {} (V = {speed})",
                s.contact_force,
                s.t
            );
        }
        assert!(result.stats.std_n <= 1e-12 * f_s);
        // The f32 lanes hold it too: the deviations are exactly zero.
        let timing = Timing::of(&p);
        let [r32] = run_lane_group::<f32, 1, _>(&LinearModel, &[&p], timing);
        assert!(
            (r32.stats.mean_n - f_s).abs() <= 1e-5 * f_s && r32.stats.std_n <= 1e-5,
            "f32: {:?}",
            r32.stats
        );
    }
}

/// A quiet collector (λ = 0, no plates) with the given sets, and no damping or friction.
fn conservative(sets: &[(&str, f64)]) -> BuiltModel {
    let mut all = vec![
        ("track.tolerance", 0.0),
        ("pantograph.c_head", 0.0),
        ("pantograph.c_frame", 0.0),
        ("pantograph.friction_frame", 0.0),
    ];
    all.extend_from_slice(sets);
    let mut p = params(&all).into_params();
    p.catenary.k_min = p.catenary.k_max;
    crate::common::built(&p)
}

/// Integrates `p` from a displaced start for `steps`, calling `see` with each state.
fn free_vibration(
    p: &BuiltModel,
    u_frame: f64,
    u_head: f64,
    steps: u64,
    mut see: impl FnMut(&LinearState<f64>),
) {
    let c = LinearCoefficients::new(p);
    let at = TrackPhase {
        span_cycles: 0.0,
        beam_cycles: 0.0,
        gap: 0.0,
    };
    let (mut s, _) = initial_state(&c, at);
    s.u_frame = u_frame;
    s.u_head = u_head;
    // Accelerations consistent with the displaced start.
    // The accelerations of the displaced start: one step of zero length.
    let mut zero_dt = c;
    zero_dt.dt = 0.0;
    let mut s0 = s;
    step(&zero_dt, &mut s0, at);
    s.a_frame = s0.a_frame;
    s.a_head = s0.a_head;
    see(&s);
    for _ in 0..steps {
        step(&c, &mut s, at);
        see(&s);
    }
}

#[test]
fn free_vibration_oscillates_at_the_modal_frequencies() {
    let p = conservative(&[("simulation.dt", 1e-4)]);
    let k0 = p.catenary().k0;
    let modes = LinearPantograph::new(&p.pantograph).modes_hz(k0);
    let mut head = Vec::new();
    // A start that excites both modes; 2e-5 m keeps the head in contact (z_H,s ≈ 4.9e-4 m).
    free_vibration(&p, 2e-5, -1e-5, 400_000, |s| head.push(s.u_head));
    // Decimate by 10 to 1 kHz and take the spectrum of 40 s.
    let series: Vec<f64> = head.iter().step_by(10).cloned().collect();
    let peaks = spectral_peaks(&series, 1000.0, 2, 0.001);
    let mut found: Vec<f64> = peaks.iter().map(|p| p.freq_hz).collect();
    found.sort_by(f64::total_cmp);
    assert_eq!(found.len(), 2, "{peaks:?}");
    for (f, m) in found.iter().zip(modes) {
        assert!(
            (f / m - 1.0).abs() < 0.005,
            "found {f} Hz, eigen-analysis {m} Hz"
        );
    }
}

/// A small λ makes the rail a harmonic force −λ F_s cos(ω t) on the head (to O(λ²)); its
/// steady state is the closed-form frequency response H(ω) = (K − ω² M + iω C)⁻¹.
#[test]
fn harmonic_excitation_matches_the_closed_form_frequency_response() {
    let lambda = 1e-4;
    for speed in [20.0, 36.0, 41.4, 50.0, 90.0] {
        let mut p = params(&[
            ("track.tolerance", 0.0),
            ("pantograph.friction_frame", 0.0),
            ("simulation.speed_kmh", speed),
            ("simulation.duration", 16.0),
            ("simulation.skip", 6.0),
        ])
        .into_params();
        let k0 = 1.2e5;
        p.catenary.k_max = Some(k0 * (1.0 + lambda));
        p.catenary.k_min = Some(k0 * (1.0 - lambda));
        let p = crate::common::built(&p);
        let (result, _) = run_single(&p, false);
        let measured = result.stats.std_n * 2f64.sqrt();

        let panto = LinearPantograph::new(&p.pantograph);
        let omega = std::f64::consts::TAU * p.simulation.speed_mps() / p.catenary.span;
        let dynamic = panto.stiffness(k0) - panto.mass() * (omega * omega);
        let damping = panto.damping() * omega;
        // Complex 2×2 solve of (D + iωC) U = (0, −λ F_s).
        let f = -lambda * p.pantograph.static_force;
        let (a, b, c, d) = (
            num(dynamic[(0, 0)], damping[(0, 0)]),
            num(dynamic[(0, 1)], damping[(0, 1)]),
            num(dynamic[(1, 0)], damping[(1, 0)]),
            num(dynamic[(1, 1)], damping[(1, 1)]),
        );
        let det = sub(mul(a, d), mul(b, c));
        let u_head = div(mul(a, (f, 0.0)), det);
        // F_c − F_m = K0 u_H + λ F_s cos ωt (to first order in λ).
        let fc = (k0 * u_head.0 - f, k0 * u_head.1);
        let expected = (fc.0 * fc.0 + fc.1 * fc.1).sqrt();
        assert!(
            (measured / expected - 1.0).abs() < 0.01,
            "V = {speed} km/h: amplitude {measured} N, closed form {expected} N"
        );
    }
}

type C = (f64, f64);
fn num(re: f64, im: f64) -> C {
    (re, im)
}
fn mul(a: C, b: C) -> C {
    (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0)
}
fn sub(a: C, b: C) -> C {
    (a.0 - b.0, a.1 - b.1)
}
fn div(a: C, b: C) -> C {
    let n = b.0 * b.0 + b.1 * b.1;
    ((a.0 * b.0 + a.1 * b.1) / n, (a.1 * b.0 - a.0 * b.1) / n)
}

/// Halving Δt divides the error of the contact-force statistics by about four.
///
/// The statistics are taken on the coarsest run's time grid in every run: the window sums are
/// a rectangle rule whose own error is O(Δt) (about Δt/T · σ²), which would otherwise hide the
/// integrator's second order.
#[test]
fn contact_force_statistics_converge_at_second_order() {
    let coarse_dt = 4e-4;
    let run = |dt: f64| {
        let p = params(&[
            ("simulation.dt", dt),
            ("simulation.duration", 6.0),
            ("simulation.skip", 1.0),
        ]);
        let (_, samples) = run_single(&p, true);
        let stride = (coarse_dt / dt).round() as usize;
        let mut acc = StatsAccumulator::new(p.pantograph.static_force);
        for (n, s) in samples.iter().enumerate().step_by(stride) {
            if s.t >= 1.0 - 1e-9 {
                let sample = (n as u64, s.contact_force);
                acc.push(sample, true, (s.rail_uplift, f64::NEG_INFINITY));
            }
        }
        acc.finish(|n| n as f64)
    };
    let s: Vec<_> = [4e-4, 2e-4, 1e-4, 5e-5].iter().map(|&dt| run(dt)).collect();
    for (name, get) in [
        (
            "std_n",
            (|s: &ContactStats| s.std_n) as fn(&ContactStats) -> f64,
        ),
        ("max_n", |s| s.max_n),
        ("min_n", |s| s.min_n),
    ] {
        let e1 = (get(&s[0]) - get(&s[1])).abs();
        let e2 = (get(&s[1]) - get(&s[2])).abs();
        let e3 = (get(&s[2]) - get(&s[3])).abs();
        let order = ((e1 / e2).log2() + (e2 / e3).log2()) / 2.0;
        eprintln!("{name}: differences {e1:e} {e2:e} {e3:e}, order {order:.2}");
        assert!(
            (1.7..2.3).contains(&order),
            "{name}: differences {e1:e} {e2:e} {e3:e}, order {order}"
        );
    }
}

/// Energy ½ v'Mv + ½ u'Ku of the undamped, frictionless system in contact, with no
/// excitation: the explicit scheme keeps it to O((ωΔt)²), and halving Δt quarters the error.
#[test]
fn undamped_energy_is_conserved_to_the_order_of_the_scheme() {
    let drift = |dt: f64| {
        let p = conservative(&[("simulation.dt", dt)]);
        let panto = LinearPantograph::new(&p.pantograph);
        let k = panto.stiffness(p.catenary().k0);
        let m = panto.mass();
        let energy = |s: &LinearState<f64>| {
            let (u, v) = ([s.u_frame, s.u_head], [s.v_frame, s.v_head]);
            let mut e = 0.0;
            for i in 0..2 {
                e += 0.5 * m[(i, i)] * v[i] * v[i];
                for j in 0..2 {
                    e += 0.5 * u[i] * k[(i, j)] * u[j];
                }
            }
            e
        };
        let mut e0 = None;
        let mut worst: f64 = 0.0;
        let steps = (2.0 / dt) as u64;
        free_vibration(&p, 2e-5, -1e-5, steps, |s| {
            let e = energy(s);
            let e0 = *e0.get_or_insert(e);
            worst = worst.max((e - e0).abs() / e0);
        });
        worst
    };
    let (coarse, fine) = (drift(4e-4), drift(2e-4));
    assert!(
        coarse < 0.02 && fine < coarse,
        "relative energy error {coarse:e} → {fine:e}"
    );
    let order = (coarse / fine).log2();
    assert!((1.8..2.2).contains(&order), "energy error order {order}");
}
