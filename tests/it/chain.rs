//! The chain collector (src/model/chain.rs, src/integrate/chain.rs) against today's 2-DOF step,
//! its own modes, the exact static equilibrium, a dense reference solve, its stability limit and
//! its order of convergence.

use pantosweep::integrate::base_motion::BaseMotion;
use pantosweep::integrate::chain::{
    self, accelerations, stability_limit, ChainCoefficients, ChainSetup, ChainState,
};
use pantosweep::integrate::explicit::{self, LinearCoefficients};
use pantosweep::integrate::stepper::TrackPhase;
use pantosweep::model::build::stability_limit as two_dof_stability_limit;
use pantosweep::model::catenary::{penalty_contact, profile_variation, Catenary};
use pantosweep::model::chain::{ChainSpec, MAX_MASSES};
use pantosweep::model::pantograph::LinearPantograph;
use pantosweep::model::track::Bogie;
use pantosweep::params::{Params, ParamsBuilder};
use pantosweep::real::{Lanes, Real, Scalar};

fn params(assignments: &[&str]) -> Params {
    let mut b = ParamsBuilder::defaults();
    b.set_assignment("pantograph.friction_frame=0", "test")
        .unwrap();
    for a in assignments {
        b.set_assignment(a, "test").unwrap();
    }
    b.build().unwrap()
}

/// The track phases of step n, in f64 as the engines form them: x / L reduced to [0, 1), x / L_b.
fn phase(p: &Params, n: u64) -> TrackPhase<f64> {
    let dx = p.simulation.speed_mps() * p.simulation.dt;
    let span = n as f64 * dx / p.catenary.span;
    TrackPhase {
        span_cycles: span - span.floor(),
        beam_cycles: n as f64 * dx / p.track.beam_length,
        gap: 0.0,
    }
}

fn phase_as<T: Real>(p: &Params, n: u64) -> TrackPhase<T> {
    let at = phase(p, n);
    TrackPhase {
        span_cycles: T::of(at.span_cycles),
        beam_cycles: T::of(at.beam_cycles),
        gap: T::ZERO,
    }
}

fn setup(p: &Params) -> ChainSetup {
    ChainSetup {
        dt: p.simulation.dt,
        speed: p.simulation.speed_mps(),
        full_base_excitation: p.simulation.full_base_excitation,
    }
}

/// The stiffness law of `p`, a physical rail's from its FE model: the chain's coefficients
/// are formed here whatever Δt, where a set beyond the stability limit would not build.
fn law(p: &Params) -> Catenary {
    let fe = p.catenary.rail().map(|rail| {
        pantosweep::model::catenary::rail_stiffness(&rail).expect("a rail the FE model takes")
    });
    Catenary::with_rail(&p.catenary, fe.as_ref())
}

fn coefficients(spec: &ChainSpec, p: &Params) -> ChainCoefficients<f64> {
    ChainCoefficients::new(spec, &law(p), &p.track, &Bogie::new(&p.bogie), &setup(p)).unwrap()
}

/// F_c at steps 0 ..= steps of a chain in `T`.
fn chain_forces<T: Scalar + pantosweep::real::LaneBundle>(
    spec: &ChainSpec,
    p: &Params,
    steps: u64,
) -> Vec<f64> {
    let c = coefficients(spec, p).cast::<T>();
    let (mut s, out) = chain::initial_state(&c, phase_as(p, 0));
    let mut f = vec![out.contact_force.to_f64()];
    for n in 1..=steps {
        f.push(
            chain::step(&c, &mut s, phase_as(p, n))
                .contact_force
                .to_f64(),
        );
    }
    f
}

/// (mean, σ, max, min) of `f` from step `first` on.
fn stats(f: &[f64], first: usize) -> [f64; 4] {
    let w = &f[first..];
    let mean = w.iter().sum::<f64>() / w.len() as f64;
    let var = w.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / w.len() as f64;
    let max = w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = w.iter().copied().fold(f64::INFINITY, f64::min);
    [mean, var.sqrt(), max, min]
}

/// A 2-mass chain [M_H, M_F], [K_H, K_F], [C_H, C_F] is the 2-DOF model with B_F = 0: F_c at
/// every step and the statistics agree to 1e-12 (relative), in paper mode, with full base
/// excitation, with the dynamic bogie and on the FE stiffness profile.
#[test]
fn two_mass_chain_is_the_two_dof_model_without_friction() {
    let cases: [&[&str]; 4] = [
        &[],
        &[
            "simulation.speed_kmh=80",
            "simulation.full_base_excitation=true",
            // The chain loads each mass with its own m_i ζ: the 2-DOF frame's M_exc = M_F.
            "pantograph.frame_excitation_mass=8.5001",
        ],
        &["simulation.speed_kmh=20", "bogie.dynamic=true"],
        &[
            "simulation.speed_kmh=60",
            "catenary.ei=12000",
            "catenary.k_support=55000",
            "catenary.profile=\"fem\"",
        ],
    ];
    for case in cases {
        let p = params(&[&["simulation.duration=4"], case].concat());
        let steps = p.simulation.steps();
        let spec = ChainSpec::two_mass(&p.pantograph);
        let chain = chain_forces::<f64>(&spec, &p, steps);
        let c = LinearCoefficients::new(&crate::common::built(&p));
        let (mut s, out) = explicit::initial_state(&c, phase(&p, 0));
        let mut reference = vec![out.contact_force];
        for n in 1..=steps {
            reference.push(explicit::step(&c, &mut s, phase(&p, n)).contact_force);
        }
        let f_s = p.pantograph.static_force;
        let mut worst = 0.0_f64;
        for (n, (a, b)) in chain.iter().zip(&reference).enumerate() {
            let rel = (a - b).abs() / b.abs().max(f_s);
            assert!(rel <= 1e-12, "{case:?}: step {n}: chain {a} vs 2-DOF {b}");
            worst = worst.max(rel);
        }
        let first = p.simulation.first_counted_step() as usize;
        let (sc, sr) = (stats(&chain, first), stats(&reference, first));
        for (name, (a, b)) in ["mean", "σ", "max", "min"].iter().zip(sc.iter().zip(&sr)) {
            assert!(
                (a - b).abs() <= 1e-12 * b.abs(),
                "{case:?}: {name} {a} vs {b}"
            );
        }
        assert!(
            sr[1] > 0.05,
            "{case:?}: the run must be excited (σ = {})",
            sr[1]
        );
        println!("{case:?}: worst step {worst:.1e}, σ = {:.6} N", sr[1]);
    }
}

/// The same chain's modes and stability limit are the 2-DOF collector's.
#[test]
fn two_mass_chain_modes_and_stability_are_the_two_dof_ones() {
    let p = params(&[]);
    let spec = ChainSpec::two_mass(&p.pantograph);
    let catenary = law(&p);
    let panto = LinearPantograph::new(&p.pantograph);
    let (chain_hz, panto_hz) = (spec.modes_hz(catenary.k0), panto.modes_hz(catenary.k0));
    for (a, b) in chain_hz.iter().zip(panto_hz) {
        assert!((a - b).abs() <= 1e-12 * b, "{a} vs {b} Hz");
    }
    let limit = stability_limit(&spec, &catenary, &Bogie::new(&p.bogie));
    let reference = two_dof_stability_limit(&p, catenary.k_max());
    assert!((limit - reference).abs() <= 1e-12 * reference);
}

/// The EN 50318-style 3-mass collector of the metro line case.
fn three_mass() -> ChainSpec {
    ChainSpec {
        masses: vec![10.31, 6.15, 15.30],
        stiffnesses: vec![53_415.8, 6_754.2, 40_687.0],
        dampings: vec![29.6, 0.2, 1.14],
        static_force: 110.0,
    }
}

fn four_mass() -> ChainSpec {
    ChainSpec {
        masses: vec![4.0, 7.5, 12.0, 20.0],
        stiffnesses: vec![90_000.0, 12_000.0, 30_000.0, 5_000.0],
        dampings: vec![20.0, 15.0, 40.0, 60.0],
        static_force: 90.0,
    }
}

/// A quiet rail: λ = 0, no finger plates.
fn quiet(extra: &[&str]) -> Params {
    let mut p = params(&[&["track.tolerance=0"], extra].concat());
    p.catenary.k_min = p.catenary.k_max;
    p
}

/// With no excitation and λ = 0 the chain stays at its equilibrium: F_c = F_s at every step, for
/// every length, speed and base model, in f64 and f32.
#[test]
fn equilibrium_is_exact_without_excitation() {
    let one = ChainSpec {
        masses: vec![5.0],
        stiffnesses: vec![3000.0],
        dampings: vec![10.0],
        static_force: 70.0,
    };
    let two = ChainSpec::two_mass(&params(&[]).pantograph);
    for spec in [one, two, three_mass(), four_mass()] {
        for extra in [
            &["simulation.speed_kmh=0"][..],
            &["simulation.speed_kmh=137", "bogie.dynamic=true"],
            &["simulation.full_base_excitation=true"],
        ] {
            let p = quiet(&[&["simulation.duration=1", "simulation.skip=0"], extra].concat());
            let f_s = spec.static_force;
            for f in chain_forces::<f64>(&spec, &p, p.simulation.steps()) {
                assert!((f - f_s).abs() <= 1e-12 * f_s, "{spec:?} {extra:?}: {f}");
            }
            for f in chain_forces::<f32>(&spec, &p, 2000) {
                assert!((f - f_s).abs() <= 1e-6 * f_s, "f32 {spec:?}: {f}");
            }
        }
    }
}

/// Started in one undamped mode in contact with K0, the chain vibrates at that mode's
/// eigenfrequency (nalgebra): zero crossings of the modal coordinate φᵀ M u over 2 s.
#[test]
fn three_mass_free_vibration_is_at_the_eigenfrequencies() {
    let mut spec = three_mass();
    spec.dampings = vec![0.0; 3];
    let p = quiet(&["simulation.duration=2", "simulation.dt=2e-5"]);
    let c = coefficients(&spec, &p);
    let modes = spec.modes(c.k.k0);
    let steps = p.simulation.steps();
    for (k, (omega, shape)) in modes.iter().enumerate() {
        // Amplitude: the head moves by 30 % of its static penetration (contact is kept).
        let scale = 0.3 * c.k.z_head_static / shape[0].abs();
        let mut s = ChainState::<f64>::default();
        for (u, phi) in s.u.iter_mut().zip(shape) {
            *u = scale * phi;
        }
        accelerations(&c, &mut s, phase(&p, 0));
        let modal = |s: &ChainState<f64>, j: usize| -> f64 {
            (0..3)
                .map(|i| modes[j].1[i] * spec.masses[i] * s.u[i])
                .sum()
        };
        let (mut crossings, mut previous) = (Vec::new(), modal(&s, k));
        let mut leak = 0.0_f64;
        for n in 1..=steps {
            let out = chain::step(&c, &mut s, phase(&p, n));
            assert!(out.contact_force > 0.0, "mode {k} lost contact");
            let q = modal(&s, k);
            if previous.signum() != q.signum() {
                let t = (n as f64 - q / (q - previous)) * p.simulation.dt;
                crossings.push(t);
            }
            previous = q;
            for j in (0..3).filter(|&j| j != k) {
                leak = leak.max(modal(&s, j).abs() / scale);
            }
        }
        let periods = (crossings.len() - 1) as f64 / 2.0;
        let measured = periods / (crossings.last().unwrap() - crossings[0]);
        let exact = omega / std::f64::consts::TAU;
        let error = (measured - exact).abs() / exact;
        println!(
            "mode {k}: {exact:.4} Hz, measured {measured:.4} Hz ({error:.1e}), leak {leak:.1e}"
        );
        assert!(error <= 5e-3, "mode {k}: {measured} Hz vs {exact} Hz");
        assert!(leak < 1e-6, "mode {k} excites others: {leak}");
    }
}

/// An independent dense solve of the same scheme (nalgebra, M + ½Δt C by LU, the equations of
/// motion from the full matrices) gives the same F_c for 3 and 4 masses, with the full base
/// excitation and the dynamic bogie.
#[test]
fn three_and_four_mass_chains_match_a_dense_reference() {
    for spec in [three_mass(), four_mass()] {
        let mut p = params(&[
            "simulation.speed_kmh=90",
            "simulation.duration=2",
            "simulation.full_base_excitation=true",
            "bogie.dynamic=true",
        ]);
        p.catenary.k_min = p.catenary.k_max.map(|k| 0.6 * k);
        let steps = p.simulation.steps();
        let chain = chain_forces::<f64>(&spec, &p, steps);
        let reference = dense_reference(&spec, &p, steps);
        let scale = spec.static_force;
        let worst = chain
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs() / scale)
            .fold(0.0, f64::max);
        let [_, sigma, _, _] = stats(&reference, 0);
        println!(
            "{} masses: worst {worst:.1e} of F_s, σ = {sigma:.3} N",
            spec.len()
        );
        assert!(sigma > 1.0, "excited: σ = {sigma}");
        assert!(worst <= 1e-10, "{} masses: {worst}", spec.len());
    }
}

/// The explicit Newmark step written with dense matrices: (M + ½Δt C) a = F − K u − C ṽ.
fn dense_reference(spec: &ChainSpec, p: &Params, steps: u64) -> Vec<f64> {
    use nalgebra::DVector;
    let n = spec.len();
    let catenary = law(p);
    let dt = p.simulation.dt;
    let base = BaseMotion::new(
        &p.track,
        &Bogie::new(&p.bogie),
        dt,
        p.simulation.speed_mps(),
    );
    let (m, k, c) = (
        spec.mass_matrix(),
        spec.stiffness_matrix(0.0),
        spec.damping_matrix(),
    );
    let lu = (&m + &c * (0.5 * dt)).lu();
    let chi = if p.simulation.full_base_excitation {
        1.0
    } else {
        0.0
    };
    let load = DVector::from_fn(n, |i, _| if i == 0 { 1.0 } else { chi } * spec.masses[i]);
    let (mut u, mut v) = (DVector::zeros(n), DVector::zeros(n));
    let (mut y, mut vy) = (0.0, 0.0);
    let z_head = spec.static_force / catenary.k0;
    // Accelerations (and ζ, F_c) from positions and (predicted) velocities at step `n_step`.
    let solve = |u: &DVector<f64>, v: &DVector<f64>, y: f64, vy: f64, n_step: u64| {
        let at = phase(p, n_step);
        let zeta = base.acceleration(at.beam_cycles, y, vy);
        let variation = profile_variation(
            catenary.lambda,
            &catenary.profile,
            catenary.profile_terms,
            at.span_cycles,
        );
        let contact = penalty_contact(catenary.k0, variation, z_head, spec.static_force, u[0], 0.0);
        let mut rhs: DVector<f64> = -(&k * u) - &c * v - &load * zeta;
        rhs[0] += contact.excess;
        (lu.solve(&rhs).unwrap(), zeta, contact.force)
    };
    let (mut a, mut ay, f0) = solve(&u, &v, y, vy, 0);
    let mut forces = vec![f0];
    for step in 1..=steps {
        u += &v * dt + &a * (0.5 * dt * dt);
        y += vy * dt + 0.5 * dt * dt * ay;
        v += &a * (0.5 * dt);
        vy += 0.5 * dt * ay;
        let (an, zn, fc) = solve(&u, &v, y, vy, step);
        a = an;
        ay = zn;
        v += &a * (0.5 * dt);
        vy += 0.5 * dt * ay;
        forces.push(fc);
    }
    forces
}

/// Lockstep lanes of chains of 1 to 4 masses give each chain's own results bit for bit (the
/// padding is exact), in f64 and f32.
#[test]
fn lanes_of_mixed_lengths_equal_the_single_chains_bit_for_bit() {
    let specs = [
        ChainSpec {
            masses: vec![5.0],
            stiffnesses: vec![3000.0],
            dampings: vec![10.0],
            static_force: 70.0,
        },
        ChainSpec::two_mass(&params(&[]).pantograph),
        three_mass(),
        four_mass(),
    ];
    let p = params(&[
        "simulation.speed_kmh=75",
        "simulation.full_base_excitation=true",
    ]);
    let parts: [ChainCoefficients<f64>; 4] = std::array::from_fn(|i| coefficients(&specs[i], &p));
    check_lanes::<f64>(&specs, &parts, &p);
    check_lanes::<f32>(&specs, &parts, &p);
}

fn check_lanes<T: Scalar + pantosweep::real::LaneBundle>(
    specs: &[ChainSpec; 4],
    parts: &[ChainCoefficients<f64>; 4],
    p: &Params,
) {
    let c = ChainCoefficients::lanes::<T, 4>(parts);
    assert_eq!(c.len, MAX_MASSES);
    let at = |n: u64| {
        let a = phase_as::<T>(p, n);
        TrackPhase {
            span_cycles: Lanes([a.span_cycles; 4]),
            beam_cycles: Lanes([a.beam_cycles; 4]),
            gap: Lanes([T::ZERO; 4]),
        }
    };
    let steps = 20_000;
    let singles: Vec<Vec<f64>> = specs
        .iter()
        .map(|s| chain_forces::<T>(s, p, steps))
        .collect();
    let (mut s, out) = chain::initial_state(&c, at(0));
    let mut lanes = vec![out.contact_force];
    for n in 1..=steps {
        lanes.push(chain::step(&c, &mut s, at(n)).contact_force);
    }
    for (n, f) in lanes.iter().enumerate() {
        for (i, single) in singles.iter().enumerate() {
            assert_eq!(f.0[i].to_f64(), single[n], "lane {i} step {n}");
        }
    }
}

/// Second order in Δt: successive differences of F_c at common times fall by 4 per halving.
#[test]
fn the_step_converges_at_second_order() {
    let spec = three_mass();
    let mut p = params(&["simulation.speed_kmh=80", "simulation.dt=1e-4"]);
    p.catenary.k_min = p.catenary.k_max.map(|k| 0.6 * k);
    let end = 1.2; // s: past the first finger plate at x = 22 m
    let runs: Vec<(f64, Vec<f64>)> = (0..4)
        .map(|level| {
            let mut q = p.clone();
            q.simulation.dt = 1e-4 / (1 << level) as f64;
            let steps = (end / q.simulation.dt).round() as u64;
            (q.simulation.dt, chain_forces::<f64>(&spec, &q, steps))
        })
        .collect();
    // Differences at the coarse grid's times (every 1e-4 s).
    let diff = |fine: usize| -> f64 {
        let (a, b) = (&runs[fine - 1].1, &runs[fine].1);
        let ratio = 1 << (fine - 1);
        (0..runs[0].1.len())
            .map(|j| (a[j * ratio] - b[j * 2 * ratio]).abs())
            .fold(0.0, f64::max)
    };
    let (d1, d2, d3) = (diff(1), diff(2), diff(3));
    let (o1, o2) = ((d1 / d2).log2(), (d2 / d3).log2());
    println!(
        "Δt = {:.2e}…{:.2e}: max |ΔF_c| = {d1:.3e}, {d2:.3e}, {d3:.3e} N; orders {o1:.3}, {o2:.3}",
        runs[0].0, runs[3].0
    );
    for o in [o1, o2] {
        assert!((1.85..=2.15).contains(&o), "order {o}");
    }
}

/// Just inside the stability limit a conservative chain stays bounded; just outside it grows.
#[test]
fn the_stability_limit_is_sharp() {
    let mut spec = four_mass();
    spec.dampings = vec![0.0; 4];
    let base = quiet(&[]);
    let catenary = law(&base);
    let limit = stability_limit(&spec, &catenary, &Bogie::new(&base.bogie));
    let top = spec.modes(catenary.k_max()).pop().unwrap().1;
    let growth = |factor: f64| -> f64 {
        let mut p = base.clone();
        p.simulation.dt = factor * limit;
        let c = coefficients(&spec, &p);
        let mut s = ChainState::<f64>::default();
        let amplitude = 1e-6 * c.k.z_head_static / top[0].abs();
        for (u, phi) in s.u.iter_mut().zip(&top) {
            *u = amplitude * phi;
        }
        accelerations(&c, &mut s, phase(&p, 0));
        let mut peak = 0.0_f64;
        for n in 1..=4000 {
            chain::step(&c, &mut s, phase(&p, n));
            peak = peak.max(s.u[0].abs());
        }
        peak / (amplitude * top[0].abs())
    };
    let (inside, outside) = (growth(0.98), growth(1.02));
    println!("limit {limit:.3e} s: growth ×{inside:.2} at 0.98, ×{outside:.2e} at 1.02");
    assert!(inside < 10.0, "bounded inside the limit: {inside}");
    assert!(outside > 1e3, "unstable outside the limit: {outside}");
}

/// f32 follows f64 on an excited 3-mass run (deviation form).
#[test]
fn f32_follows_f64() {
    let p = params(&["simulation.speed_kmh=60", "simulation.duration=3"]);
    let spec = three_mass();
    let steps = p.simulation.steps();
    let first = p.simulation.first_counted_step() as usize;
    let s64 = stats(&chain_forces::<f64>(&spec, &p, steps), first);
    let s32 = stats(&chain_forces::<f32>(&spec, &p, steps), first);
    println!("f64 {s64:?}\nf32 {s32:?}");
    assert!((s64[0] - s32[0]).abs() <= 1e-4 * s64[0], "mean");
    assert!((s64[1] - s32[1]).abs() <= 1e-3 * s64[1], "σ");
}
