//! `pantograph.frame_excitation_mass`: the mass M_exc through which the bogie's
//! acceleration ζ loads the linear frame under `simulation.full_base_excitation` (−M_exc ζ; the
//! head keeps −M_H ζ).
//!
//! - with M_exc = the linkage's linearised excitation mass, the linear model follows the
//!   multibody frame under full base excitation (with M_F it does not);
//! - the key left out means M_exc = M_F, and a run with M_exc = M_F is the run without the key,
//!   bit for bit;
//! - bad values exit with status 2 naming the key;
//! - `sweeps/paper-table1-base-excitation.toml` runs Table 1 with both excitation masses.

use crate::common::{built, rel};
use pantosweep::engine::cpu::{run_single, run_single_nonlinear};
use pantosweep::engine::RunResult;
use pantosweep::integrate::nonlinear::NonlinearModel;
use pantosweep::model::BuiltModel;
use pantosweep::params::{Params, ParamsBuilder, DEFAULT_COLLECTOR_TOML};

const KEY: &str = "pantograph.frame_excitation_mass";

fn set(b: &mut ParamsBuilder, key: &str, value: toml::Value) {
    b.set(key, value, "test").unwrap();
}

/// The default collector with full base excitation and `sets` (dotted key, number).
fn full_base_excitation(sets: &[(&str, f64)]) -> BuiltModel {
    let mut b = ParamsBuilder::defaults();
    set(
        &mut b,
        "simulation.full_base_excitation",
        toml::Value::Boolean(true),
    );
    for (k, v) in sets {
        set(&mut b, k, toml::Value::Float(*v));
    }
    pantosweep::model::validated(&b).unwrap()
}

/// The default collector file without its `frame_excitation_mass` line.
fn collector_without_the_key() -> String {
    let text: String = DEFAULT_COLLECTOR_TOML
        .lines()
        .filter(|l| !l.trim_start().starts_with("frame_excitation_mass"))
        .collect::<Vec<_>>()
        .join("\n");
    assert_ne!(text.len(), DEFAULT_COLLECTOR_TOML.trim_end().len());
    text
}

// ------------------------------------------------------------------------------------------
// The linearised excitation mass

#[test]
fn the_default_collector_carries_the_linearised_excitation_mass() {
    let p = built(&Params::default());
    let lin = NonlinearModel::new(&p).unwrap().linear;
    let shipped = p.pantograph.frame_excitation_mass;
    println!(
        "M_F = {:.6} kg, M_exc = {:.6} kg (shipped {shipped})",
        lin.m_frame, lin.m_excitation
    );
    // Rounded to 5 significant digits, as the other linearised keys are.
    assert!(
        rel(shipped, lin.m_excitation) < 1e-4,
        "{shipped} vs {lin:?}"
    );
    // And it is not M_F: the participation factor is not the effective mass.
    assert!(rel(lin.m_excitation, lin.m_frame) > 0.1, "{lin:?}");
    // linearized_params() carries it beside M_F, K_F, C_F, B_F.
    let derived = NonlinearModel::new(&p).unwrap().linearized_params(&p);
    assert_eq!(derived.pantograph.frame_excitation_mass, lin.m_excitation);
    assert_eq!(derived.pantograph.m_frame, lin.m_frame);
}

/// σ of the nonlinear run of `p`, and of the linear run of `p`'s linearisation with its
/// excitation mass and with M_exc = M_F.
fn sigmas(p: &BuiltModel) -> (f64, f64, f64) {
    let lp = NonlinearModel::new(p).unwrap().linearized_params(p);
    let mut with_m_frame = lp.clone();
    with_m_frame.pantograph.frame_excitation_mass = lp.pantograph.m_frame;
    let sigma = |r: RunResult| r.stats.std_n;
    (
        sigma(run_single_nonlinear(p, false).0),
        sigma(run_single(&built(&lp), false).0),
        sigma(run_single(&built(&with_m_frame), false).0),
    )
}

/// Full base excitation at 20, 40, 60 and 80 km/h, 8 s (the first 1 s skipped): the finger
/// plates at 22 m, 44 m, … excite the bogie, and ζ loads the head and every body of the frame.
///
/// "Small amplitude": the finger-plate tolerance is the default 3 mm. The frame then moves by
/// tens of µm at G (it is held against the 1.2e5 N/m rail by the 1.5e5 N/m head suspension), where
/// the linkage is linear to well within 1e-3: the second-order terms (z_G'' α̇², the α-dependence
/// of f1…f4 and of Σ m_i z_Qi') scale with that amplitude. A check at a tenth of the tolerance
/// shows the remaining gap is not amplitude nonlinearity: it does not shrink with the amplitude.
#[test]
fn with_the_excitation_mass_the_linear_model_follows_the_nonlinear_one() {
    let mut worst = 0.0f64;
    for v in [20.0, 40.0, 60.0, 80.0] {
        let p = full_base_excitation(&[("simulation.speed_kmh", v), ("simulation.duration", 8.0)]);
        let (nl, li, li_mf) = sigmas(&p);
        let (d, d_mf) = (rel(li, nl), rel(li_mf, nl));
        println!(
            "{v} km/h: sigma nonlinear {nl:.6} N, linear with M_exc {li:.6} N ({d:.2e}), with M_F {li_mf:.6} N ({d_mf:.2e})"
        );
        assert!(d < 1e-3, "{v} km/h: {li} vs {nl} ({d:.2e})");
        // The check can fail: with M_F in place of M_exc the linear σ is well below.
        assert!(d_mf > 0.05 && li_mf < nl, "{v} km/h: {li_mf} vs {nl}");
        worst = worst.max(d);
    }
    println!("worst relative σ difference with M_exc: {worst:.2e}");
}

// ------------------------------------------------------------------------------------------
// The old behaviour

#[test]
fn without_the_key_the_excitation_mass_is_m_frame_bit_for_bit() {
    let apply = |b: &mut ParamsBuilder, full: bool| {
        set(
            b,
            "simulation.full_base_excitation",
            toml::Value::Boolean(full),
        );
        set(b, "simulation.duration", toml::Value::Float(6.0));
    };
    for full in [true, false] {
        // A file without the key ...
        let mut b =
            ParamsBuilder::from_toml_str(&collector_without_the_key(), "no-key.toml").unwrap();
        apply(&mut b, full);
        let without = b.build().unwrap();
        assert_eq!(
            without.pantograph.frame_excitation_mass,
            without.pantograph.m_frame
        );
        // ... is the default collector with the key set to m_frame ...
        let mut b = ParamsBuilder::defaults();
        apply(&mut b, full);
        let m_frame = without.pantograph.m_frame;
        set(&mut b, KEY, toml::Value::Float(m_frame));
        let with = b.build().unwrap();
        assert_eq!(with, without);
        let (a, b_) = (
            run_single(&built(&without), false).0,
            run_single(&built(&with), false).0,
        );
        assert_eq!(a, b_);
        assert_eq!(a.stats.std_n.to_bits(), b_.stats.std_n.to_bits());
        // ... and the shipped excitation mass changes the run exactly when ζ loads the frame.
        let mut shipped = with.clone();
        shipped.pantograph.frame_excitation_mass =
            Params::default().pantograph.frame_excitation_mass;
        let other = run_single(&built(&shipped), false).0;
        if full {
            println!(
                "full base excitation: sigma {:.6} N with M_exc = M_F, {:.6} N with the shipped M_exc",
                a.stats.std_n, other.stats.std_n
            );
            assert!(rel(other.stats.std_n, a.stats.std_n) > 0.05);
        } else {
            assert_eq!(other, a, "paper mode: M_exc does not act");
        }
    }
    // m_frame set in the same file: M_exc follows it.
    let text = collector_without_the_key().replace("m_frame = 8.5001", "m_frame = 9.25");
    let p = ParamsBuilder::from_toml_str(&text, "no-key.toml")
        .unwrap()
        .build()
        .unwrap();
    assert_eq!(p.pantograph.m_frame, 9.25);
    assert_eq!(p.pantograph.frame_excitation_mass, 9.25);
}

// ------------------------------------------------------------------------------------------
// Bad values

/// Runs `pantosweep simulate ARGS --json`, returning (status, stderr).
fn simulate(args: &[&str]) -> (i32, String) {
    let out = crate::common::command()
        .arg("simulate")
        .args(args)
        .arg("--json")
        .env("RUST_BACKTRACE", "1")
        .output()
        .expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_excitation_masses_exit_2_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let file = |name: &str, value: &str| {
        let text = collector_without_the_key().replace(
            "static_force = 59.2",
            &format!("frame_excitation_mass = {value}\nstatic_force = 59.2"),
        );
        assert!(text.contains("frame_excitation_mass"));
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        path.display().to_string()
    };
    let cases: Vec<(&str, Vec<String>, Vec<&str>)> = vec![
        (
            "zero in a file",
            vec!["--params".into(), file("zero.toml", "0.0")],
            vec!["zero.toml", KEY, "0.0", "> 0"],
        ),
        (
            "negative in a file",
            vec!["--params".into(), file("negative.toml", "-10.6")],
            vec!["negative.toml", KEY, "-10.6", "> 0"],
        ),
        (
            "wrong type in a file",
            vec!["--params".into(), file("heavy.toml", "\"heavy\"")],
            vec!["heavy.toml", KEY, "heavy", "number"],
        ),
        (
            "negative --set",
            vec!["--set".into(), format!("{KEY}=-1")],
            vec!["--set", KEY, "-1", "> 0"],
        ),
        (
            "nan --set",
            vec!["--set".into(), format!("{KEY}=nan")],
            vec!["--set", KEY, "nan", "> 0"],
        ),
        (
            "misspelt --set",
            vec!["--set".into(), "pantograph.frame_excitation=10.6".into()],
            vec!["pantograph.frame_excitation", KEY],
        ),
    ];
    for (case, args, needles) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let (status, stderr) = simulate(&args);
        println!("{case}: {}", stderr.trim());
        assert_eq!(status, 2, "{case}: status {status}, stderr: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{case}: {stderr}");
        assert!(!stderr.contains("panicked"), "{case}: {stderr}");
        for needle in needles {
            assert!(
                stderr.contains(needle),
                "{case}: `{needle}` missing: {stderr}"
            );
        }
    }
    // A good value runs.
    let (status, stderr) = simulate(&[
        "--set",
        &format!("{KEY}=12.5"),
        "--set",
        "simulation.full_base_excitation=true",
        "--set",
        "simulation.duration=1.5",
    ]);
    assert_eq!(status, 0, "{stderr}");
}

// ------------------------------------------------------------------------------------------
// The shipped sweep

#[test]
fn the_base_excitation_table_sweep_runs_both_masses() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("sweeps")
        .join("paper-table1-base-excitation.toml");
    let plan = pantosweep::sweep::plan::SweepPlan::from_file(&path).unwrap();
    assert_eq!(plan.axes, [KEY, "simulation.speed_kmh"]);
    assert_eq!(plan.all_instances().unwrap().len(), 8);
    let default = Params::default().pantograph;
    for (n, i) in plan.all_instances().unwrap().iter().enumerate() {
        let p = &i.model;
        assert!(p.simulation.full_base_excitation);
        assert_eq!(p.simulation.speed_kmh, [20.0, 40.0, 60.0, 80.0][n % 4]);
        // First M_F (the old linear load), then the shipped linearised M_exc.
        let want = if n < 4 {
            default.m_frame
        } else {
            default.frame_excitation_mass
        };
        assert_eq!(p.pantograph.frame_excitation_mass, want, "instance {n}");
        assert_eq!(p.simulation.duration, 20.0);
    }
}
