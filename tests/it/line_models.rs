//! The line models (docs/line-models.md) through the engines: the chain collector and the dynamic rail as the
//! CPU engine runs them, the low-pass and the window in spans of the one time loop, and every
//! new key's bad values rejected with the key named.

use crate::common::{builder, rel, validated as params};
use pantosweep::engine::cpu::{run_linear, run_single};
use pantosweep::engine::Precision;
use pantosweep::error::ParamError;
use pantosweep::stats::lowpass::Butterworth;

/// The default collector as a 2-mass chain: [M_H, M_F], [K_H, K_F], [C_H, C_F].
const TWO_MASS_CHAIN: [&str; 4] = [
    "pantograph.model=\"chain\"",
    "pantograph.masses=[3.0, 8.5001]",
    "pantograph.stiffnesses=[150000.0, 2000.2]",
    "pantograph.dampings=[30.0, 39.987]",
];

#[test]
fn a_two_mass_chain_in_the_engine_is_the_two_dof_model_without_friction() {
    // Both through the lane engine, in one mixed batch (the engine splits it by model), at
    // speeds that put the collector on finger plates and in resonance.
    let mut batch = Vec::new();
    for v in [20.0, 40.0, 80.0] {
        let speed = format!("simulation.speed_kmh={v}");
        let common = [
            "pantograph.friction_frame=0",
            "simulation.duration=4",
            &speed,
        ];
        batch.push(params(&common));
        batch.push(params(&[&common[..], &TWO_MASS_CHAIN[..]].concat()));
    }
    let out = run_linear(&batch, Precision::F64, &|_| {});
    for pair in out.chunks(2) {
        let (two_dof, chain) = (&pair[0].stats, &pair[1].stats);
        println!(
            "2-DOF σ {:.9} N, chain σ {:.9} N",
            two_dof.std_n, chain.std_n
        );
        assert_eq!(two_dof.samples, chain.samples);
        for (name, a, b) in [
            ("mean", chain.mean_n, two_dof.mean_n),
            ("σ", chain.std_n, two_dof.std_n),
            ("max", chain.max_n, two_dof.max_n),
            ("min", chain.min_n, two_dof.min_n),
        ] {
            assert!(rel(a, b) <= 1e-12, "{name}: chain {a} vs 2-DOF {b}");
        }
    }
}

/// The side rail of the default collector given physically (EI, brackets), as in
/// sweeps/rail-brackets.toml, without the frame's friction (the coupled step has none).
const PHYSICAL_RAIL: [&str; 5] = [
    "pantograph.friction_frame=0",
    "catenary.ei=12000.0",
    "catenary.k_support=55000.0",
    "catenary.mass_per_m=4.0",
    "catenary.m_support=1.5",
];

/// The metro rail of sweeps/metro-rigid-ocs.toml (8 m spans: its point stiffness varies by
/// 2.2× between bracket and mid-span) and its 3-mass collector, gravity 0.
const METRO: [&str; 15] = [
    "pantograph.model=\"chain\"",
    "pantograph.masses=[10.31, 6.15, 15.30]",
    "pantograph.stiffnesses=[53415.8, 6754.2, 40687.0]",
    "pantograph.dampings=[29.6, 0.2, 1.14]",
    "pantograph.static_force=110.0",
    "catenary.span=8.0",
    "catenary.spans=7",
    "catenary.ei=2.69e5",
    "catenary.mass_per_m=7.25",
    "catenary.k_support=6.0e4",
    "catenary.m_support=7.0",
    "catenary.profile=\"fem\"",
    "track.tolerance=0",
    "simulation.skip=0",
    "simulation.dt=1e-3",
];

#[test]
fn at_walking_pace_the_dynamic_rail_is_the_fem_stiffness_rail() {
    // 1 km/h over 7 spans, statistics over the 3 middle spans, on both rail models. Quasi-
    // statically F_c(x) = Δ / (c(x) + 1/k_c + Σ 1/k_i) on the dynamic rail and Δ' / (1/K(x) +
    // Σ 1/k_i) on the stiffness rail: the same shape (c = 1/K, k_c = 1e7 N/m ≫ K ≈ 3–7e4 N/m),
    // scaled by where each model puts F_s (at the mean static height; at K0), so the statistics
    // agree relative to the mean. The stiffness rail's K(x) is the FE profile's 8-harmonic
    // series, which rounds the cusp at the bracket: max/F_m differs by 0.9 %. Rayleigh α = 2/s
    // lets the rail's start-up transient die before the window.
    let common = [
        &METRO[..],
        &[
            "simulation.speed_kmh=1",
            "simulation.skip_spans=2",
            "simulation.end_skip_spans=2",
        ],
    ]
    .concat();
    let dynamic = params(
        &[
            &common[..],
            &[
                "catenary.model=\"dynamic\"",
                "catenary.contact_stiffness=1e7",
                "catenary.modes=60",
                "catenary.elements_per_span=8",
                "catenary.rayleigh_alpha=2",
            ],
        ]
        .concat(),
    );
    let stiffness = params(&common);
    let (d, _) = run_single(&dynamic, false);
    let (s, _) = run_single(&stiffness, false);
    println!("dynamic  : {:?}", d.stats);
    println!("stiffness: {:?}", s.stats);
    assert_eq!(d.stats.samples, s.stats.samples);
    assert!(
        d.stats.std_n > 0.02 * d.stats.mean_n,
        "the force must vary along the span"
    );
    let (dm, sm) = (d.stats.mean_n, s.stats.mean_n);
    for (name, a, b, tol) in [
        ("σ/F_m", d.stats.std_n / dm, s.stats.std_n / sm, 0.005),
        ("max/F_m", d.stats.max_n / dm, s.stats.max_n / sm, 0.012),
        ("min/F_m", d.stats.min_n / dm, s.stats.min_n / sm, 0.005),
    ] {
        println!(
            "{name}: dynamic {a:.6}, stiffness {b:.6}, relative difference {:.2e}",
            rel(a, b)
        );
        assert!(rel(a, b) <= tol, "{name}: dynamic {a} vs stiffness {b}");
    }
    assert!(rel(dm, sm) <= 0.03, "F_m: {dm} vs {sm}");
}

#[test]
fn the_low_pass_in_the_time_loop_is_the_filter_of_the_recorded_force() {
    // The engine's statistics of the filtered force against the recorded unfiltered force run
    // through the same Butterworth offline (f64, steady state at the first sample); loss of
    // contact stays on the unfiltered force.
    let base = [
        "simulation.speed_kmh=40",
        "simulation.duration=3",
        "track.tolerance=0.08",
        "pantograph.static_force=20",
    ];
    let raw = params(&base);
    let filtered = params(&[&base[..], &["simulation.lowpass_hz=8"]].concat());
    let (r_raw, series) = run_single(&raw, true);
    let (r_f, _) = run_single(&filtered, false);
    assert!(r_raw.stats.contact_losses > 0, "the case must lose contact");
    assert_eq!(r_f.stats.contact_losses, r_raw.stats.contact_losses);
    assert_eq!(r_f.stats.contact_loss_pct, r_raw.stats.contact_loss_pct);

    let filter = Butterworth::new(6, 8.0, 1.0 / raw.simulation.dt).unwrap();
    let mut state = filter.state::<f64>();
    state.steady_state(series[0].contact_force);
    let first = raw.simulation.first_counted_step() as usize;
    let y: Vec<f64> = series
        .iter()
        .map(|s| state.process(s.contact_force))
        .collect();
    let w = &y[first..];
    let mean = w.iter().sum::<f64>() / w.len() as f64;
    let std = (w.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / w.len() as f64).sqrt();
    let max = w.iter().copied().fold(f64::MIN, f64::max);
    let min = w.iter().copied().fold(f64::MAX, f64::min);
    println!(
        "σ raw {:.4} N, filtered {:.4} N (offline {std:.4} N)",
        r_raw.stats.std_n, r_f.stats.std_n
    );
    assert!(
        r_f.stats.std_n < 0.9 * r_raw.stats.std_n,
        "the filter must take content out"
    );
    for (name, a, b) in [
        ("mean", r_f.stats.mean_n, mean),
        ("σ", r_f.stats.std_n, std),
        ("max", r_f.stats.max_n, max),
        ("min", r_f.stats.min_n, min),
    ] {
        assert!(rel(a, b) <= 1e-9, "{name}: engine {a} vs offline {b}");
    }
}

#[test]
fn the_window_in_spans_counts_the_steps_of_the_line_between_its_ends() {
    // Stiffness rail: skip_spans moves the window's start to the first step with V n Δt ≥ k L.
    let p = params(&[
        "simulation.skip=0",
        "simulation.skip_spans=5",
        "simulation.duration=2",
    ]);
    let dx = p.simulation.speed_mps() * p.simulation.dt;
    let first = (5.0 * p.catenary.span / dx - 1e-9).ceil() as u64;
    let (r, _) = run_single(&p, false);
    assert_eq!(r.stats.samples, p.simulation.steps() - first + 1);

    // Dynamic rail: the run is the line; the window leaves 2 spans out at each end.
    let p = params(
        &[
            &PHYSICAL_RAIL[..],
            &[
                "catenary.model=\"dynamic\"",
                "catenary.spans=10",
                "catenary.contact_stiffness=1e6",
                "catenary.modes=20",
                "simulation.skip=0",
                "simulation.skip_spans=2",
                "simulation.end_skip_spans=2",
                "simulation.speed_kmh=36",
            ],
        ]
        .concat(),
    );
    let dx = 10.0 * p.simulation.dt; // 36 km/h
    let first = (2.0 * 0.85 / dx - 1e-9).ceil() as u64;
    let last = (8.0 * 0.85 / dx + 1e-9).floor() as u64;
    let (r, _) = run_single(&p, false);
    assert_eq!(r.stats.samples, last - first + 1);
}

/// The fault `assignments` give: the key it names and its message.
fn fault(assignments: &[&str]) -> (String, String) {
    match pantosweep::model::validated(&builder(assignments)) {
        Ok(_) => panic!("{assignments:?} must be rejected"),
        Err(e) => {
            let key = match &e {
                ParamError::Invalid { key, .. } => key.clone(),
                ParamError::Parse { .. } => "(parse)".into(),
                other => format!("{other:?}"),
            };
            (key, e.to_string())
        }
    }
}

#[test]
fn every_new_key_rejects_its_bad_values_by_name() {
    let dynamic: Vec<&str> = [
        &PHYSICAL_RAIL[..],
        &[
            "catenary.model=\"dynamic\"",
            "catenary.spans=6",
            "catenary.contact_stiffness=1e6",
            "catenary.modes=10",
            "simulation.skip=0",
            "simulation.skip_spans=1",
            "simulation.end_skip_spans=1",
        ],
    ]
    .concat();
    if let Err(e) = pantosweep::model::validated(&builder(&dynamic)) {
        panic!("the valid case: {e}");
    }
    let with = |extra: &[&'static str]| -> Vec<&str> { [&dynamic[..], extra].concat() };
    let without = |key: &str| -> Vec<&str> {
        dynamic
            .iter()
            .copied()
            .filter(|a| !a.starts_with(key))
            .collect()
    };
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (without("catenary.spans"), "catenary.spans"),
        (
            without("catenary.contact_stiffness"),
            "catenary.contact_stiffness",
        ),
        (without("catenary.mass_per_m"), "catenary.mass_per_m"),
        (with(&["catenary.spans=0"]), "catenary.spans"),
        (with(&["catenary.modes=100000"]), "catenary.modes"),
        (with(&["catenary.modes=0"]), "catenary.modes"),
        (
            with(&["catenary.contact_stiffness=0"]),
            "catenary.contact_stiffness",
        ),
        (
            with(&["catenary.elements_per_span=0"]),
            "catenary.elements_per_span",
        ),
        (with(&["catenary.c_support=-1"]), "catenary.c_support"),
        (with(&["catenary.joint_mass=-1"]), "catenary.joint_mass"),
        (
            with(&["catenary.joint_spacing=-1"]),
            "catenary.joint_spacing",
        ),
        (
            with(&["catenary.rayleigh_alpha=-1"]),
            "catenary.rayleigh_alpha",
        ),
        (
            with(&["catenary.rayleigh_beta=-1"]),
            "catenary.rayleigh_beta",
        ),
        (with(&["catenary.gravity=-9.81"]), "catenary.gravity"),
        (
            with(&["pantograph.friction_frame=0.5"]),
            "pantograph.friction_frame",
        ),
        (with(&["simulation.speed_kmh=0"]), "simulation.speed_kmh"),
        (with(&["simulation.skip_spans=0"]), "simulation.skip_spans"),
        (
            with(&["simulation.end_skip_spans=0"]),
            "simulation.end_skip_spans",
        ),
        (
            with(&["simulation.skip_spans=4", "simulation.end_skip_spans=3"]),
            "simulation.end_skip_spans",
        ),
        (
            with(&["simulation.skip_spans=3", "simulation.end_skip_spans=3"]),
            "simulation.end_skip_spans",
        ),
        (
            vec![
                "pantograph.model=\"chain\"",
                "pantograph.masses=[3.0]",
                "pantograph.stiffnesses=[1.0, 2.0]",
                "pantograph.dampings=[1.0]",
            ],
            "pantograph.stiffnesses",
        ),
        (
            vec![
                "pantograph.model=\"chain\"",
                "pantograph.masses=[3.0, -1.0]",
                "pantograph.stiffnesses=[1.0, 2.0]",
                "pantograph.dampings=[1.0, 1.0]",
            ],
            "pantograph.masses",
        ),
        (vec!["pantograph.model=\"chain\""], "pantograph.masses"),
        (
            vec!["simulation.end_skip_spans=1"],
            "simulation.end_skip_spans",
        ),
        (vec!["simulation.lowpass_hz=-5"], "simulation.lowpass_hz"),
        (vec!["simulation.lowpass_hz=6000"], "simulation.lowpass_hz"),
        (
            vec!["simulation.lowpass_hz=20", "simulation.lowpass_order=0"],
            "simulation.lowpass_order",
        ),
        (
            vec!["simulation.lowpass_hz=20", "simulation.lowpass_order=11"],
            "simulation.lowpass_order",
        ),
        // The window would open after the run ends: the run's length is at fault.
        (vec!["simulation.skip_spans=100000"], "simulation.duration"),
    ];
    for (assignments, key) in cases {
        let (named, message) = fault(&assignments);
        println!("{key}: {message}");
        assert_eq!(named, key, "{assignments:?}: {message}");
    }
    // A model name that is not one is a parse error naming the key.
    for (bad, key) in [
        ("catenary.model=\"elastic\"", "catenary"),
        ("pantograph.model=\"three_mass\"", "pantograph"),
    ] {
        let (_, message) = fault(&[bad]);
        assert!(message.contains(key), "{bad}: {message}");
    }
}

#[test]
fn the_nonlinear_model_refuses_a_chain_or_the_dynamic_rail_in_a_sweep() {
    let dir = std::env::temp_dir().join(format!("pantosweep-line-models-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("nonlinear-chain.toml");
    std::fs::write(
        &file,
        "models = [\"linear\", \"nonlinear\"]\n\n[set]\n\"pantograph.model\" = \"chain\"\n\
         \"pantograph.masses\" = [3.0, 8.5]\n\"pantograph.stiffnesses\" = [1.5e5, 2000.0]\n\
         \"pantograph.dampings\" = [30.0, 40.0]\n",
    )
    .unwrap();
    let err = match pantosweep::sweep::plan::SweepPlan::from_file(&file) {
        Ok(_) => panic!("a chain with the nonlinear model must be refused"),
        Err(e) => e.to_string(),
    };
    std::fs::remove_dir_all(&dir).ok();
    println!("{err}");
    assert!(err.contains("nonlinear-chain.toml:1"), "{err}");
    assert!(err.contains("pantograph.model"), "{err}");
}

#[test]
fn the_two_mass_collector_on_the_dynamic_rail_loads_its_frame_with_its_excitation_mass() {
    // With full base excitation the 2-DOF's frame takes −M_exc ζ (frame_excitation_mass), on
    // the dynamic rail as on the stiffness rail; before, the 2-mass chain took −M_F ζ.
    let dynamic = |m_exc: &str| {
        params(
            &[
                &PHYSICAL_RAIL[..],
                &[
                    "catenary.model=\"dynamic\"",
                    "catenary.spans=40",
                    "catenary.contact_stiffness=1e6",
                    "catenary.modes=20",
                    "simulation.skip=0",
                    "simulation.skip_spans=1",
                    "simulation.end_skip_spans=1",
                    "simulation.speed_kmh=40",
                    "simulation.full_base_excitation=true",
                    "track.tolerance=0.01",
                    m_exc,
                ],
            ]
            .concat(),
        )
    };
    let m_f = run_single(&dynamic("pantograph.frame_excitation_mass=8.5001"), false).0;
    let m_exc = run_single(&dynamic("pantograph.frame_excitation_mass=10.607"), false).0;
    println!(
        "σ with M_exc = M_F: {:.4} N; with 10.607 kg: {:.4} N",
        m_f.stats.std_n, m_exc.stats.std_n
    );
    assert!(
        rel(m_exc.stats.std_n, m_f.stats.std_n) > 0.05,
        "M_exc must act"
    );
}
