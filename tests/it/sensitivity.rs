//! `sensitivity`: the designs (src/sweep/plan/design.rs), the estimators against analytical
//! indices (src/sweep/sensitivity.rs), and the command end to end on the CPU engine.

use crate::common::{json_of, pantosweep, scratch};
use pantosweep::sweep::plan::{Morris, Saltelli, SaltelliMatrix};
use pantosweep::sweep::sensitivity::{elementary_effects, morris_indices, sobol_indices};
use pantosweep::sweep::spec::Range;
use std::f64::consts::PI;

fn range(min: f64, max: f64) -> Range {
    Range { min, max }
}

#[test]
fn saltellis_matrices_share_their_rows_but_for_one_column() {
    let ranges = [range(0.0, 1.0), range(-3.0, 5.0), range(1e4, 2e4)];
    let d = Saltelli::new(&ranges, 64, 7);
    assert_eq!(d.len(), 64 * 5);
    for j in 0..64 {
        let a = d.values(d.id(SaltelliMatrix::A, j));
        let b = d.values(d.id(SaltelliMatrix::B, j));
        assert_ne!(a, b);
        for i in 0..3 {
            let id = d.id(SaltelliMatrix::AB(i), j);
            assert_eq!(d.locate(id), (SaltelliMatrix::AB(i), j));
            let ab = d.values(id);
            for f in 0..3 {
                assert_eq!(ab[f].to_bits(), if f == i { b[f] } else { a[f] }.to_bits());
            }
        }
    }
    // A and B each fill the 64 strata of every factor once.
    for (block, matrix) in [SaltelliMatrix::A, SaltelliMatrix::B]
        .into_iter()
        .enumerate()
    {
        for (f, r) in ranges.iter().enumerate() {
            let mut strata: Vec<u64> = (0..64)
                .map(|j| ((d.values(d.id(matrix, j))[f] - r.min) / (r.max - r.min) * 64.0) as u64)
                .collect();
            strata.sort_unstable();
            assert_eq!(
                strata,
                (0..64).collect::<Vec<_>>(),
                "matrix {block} factor {f}"
            );
        }
    }
}

#[test]
fn sobol_indices_of_the_ishigami_function_are_its_analytic_ones() {
    // f = sin x1 + a sin² x2 + b x3⁴ sin x1 on [−π, π]³ (Ishigami & Homma 1990), a = 7,
    // b = 0.1: V1 = (1 + bπ⁴/5)²/2, V2 = a²/8, V3 = 0, V13 = 8b²π⁸/225.
    let (a, b) = (7.0, 0.1);
    let pi4 = PI.powi(4);
    let v1 = 0.5 * (1.0 + b * pi4 / 5.0).powi(2);
    let v2 = a * a / 8.0;
    let v13 = 8.0 * b * b * pi4 * pi4 / 225.0;
    let v = v1 + v2 + v13;
    let want_s1 = [v1 / v, v2 / v, 0.0];
    let want_st = [(v1 + v13) / v, v2 / v, v13 / v];

    for (n, tol, seed) in [(8192, 0.03, 1), (4096, 0.02, 2)] {
        let d = Saltelli::new(&[range(-PI, PI); 3], n, seed);
        let y: Vec<f64> = (0..d.len())
            .map(|id| {
                let x = d.values(id);
                x[0].sin() + a * x[1].sin().powi(2) + b * x[2].powi(4) * x[0].sin()
            })
            .collect();
        let ix = sobol_indices(&d, &y, 3);
        for i in 0..3 {
            println!(
                "N = {n}, x{}: S1 {:.4} ± {:.4} (exact {:.4}), ST {:.4} ± {:.4} (exact {:.4})",
                i + 1,
                ix[i].s1,
                ix[i].s1_conf,
                want_s1[i],
                ix[i].st,
                ix[i].st_conf,
                want_st[i]
            );
            assert!(
                (ix[i].s1 - want_s1[i]).abs() < tol,
                "N = {n}: S1 of x{}",
                i + 1
            );
            assert!(
                (ix[i].st - want_st[i]).abs() < tol,
                "N = {n}: ST of x{}",
                i + 1
            );
            for conf in [ix[i].s1_conf, ix[i].st_conf] {
                assert!(conf > 1e-4 && conf < 0.06, "interval half-width {conf}");
            }
        }
    }
}

#[test]
fn morris_trajectories_move_one_factor_by_delta_on_the_grid() {
    let ranges = [
        range(0.0, 3.0),
        range(10.0, 20.0),
        range(-1.0, 1.0),
        range(5.0, 6.0),
    ];
    let d = Morris::new(&ranges, 50, 11);
    assert_eq!(d.len(), 50 * 5);
    for t in 0..50 {
        let path = d.trajectory(t);
        let mut order = path.order.clone();
        order.sort_unstable();
        assert_eq!(order, vec![0, 1, 2, 3]);
        for k in 0..4 {
            let (x, next) = (d.values(d.id(t, k)), d.values(d.id(t, k + 1)));
            let f = path.order[k];
            for (i, r) in ranges.iter().enumerate() {
                let level = (x[i] - r.min) / (r.max - r.min) * 3.0;
                assert!(
                    (level - level.round()).abs() < 1e-12,
                    "on the grid: {level}"
                );
                let step = (next[i] - x[i]) / (r.max - r.min);
                match i == f {
                    true => assert!((step.abs() - Morris::DELTA).abs() < 1e-12, "{step}"),
                    false => assert_eq!(step, 0.0),
                }
            }
        }
    }
}

#[test]
fn morris_effects_of_a_linear_function_are_its_slopes_times_the_ranges() {
    // y = 3 x0 − 2 x1 + 0·x2: every effect of factor i is slope_i · range_i, so μ* = |μ| and
    // σ = 0; the inert factor's μ* is exactly 0.
    let ranges = [range(0.0, 1.0), range(10.0, 20.0), range(-1.0, 1.0)];
    let d = Morris::new(&ranges, 30, 5);
    let y: Vec<f64> = (0..d.len())
        .map(|id| {
            let x = d.values(id);
            3.0 * x[0] - 2.0 * x[1]
        })
        .collect();
    let ee = elementary_effects(&d, &y);
    assert!(ee.iter().all(|e| e.len() == 30));
    let ix = morris_indices(&d, &y, 1);
    for (i, want) in [3.0, -20.0, 0.0].into_iter().enumerate() {
        assert!((ix[i].mu - want).abs() < 1e-9, "μ of x{i}: {}", ix[i].mu);
        assert!((ix[i].mu_star - want.abs()).abs() < 1e-9);
        assert!(ix[i].sigma < 1e-9, "σ of x{i}: {}", ix[i].sigma);
    }
    assert_eq!(ix[2].mu_star, 0.0);
}

/// A 2-DOF sweep on the stiffness rail over two factors that act and one the linear model
/// never reads (the nonlinear frame's damper).
const SWEEP: &str = r#"
models = ["linear"]
combine = "lhs"
samples = 4
seed = 3
duration = 3.0                   # s: 33 m at 40 km/h, past the finger plates at 22 m
skip = 0.5
[set]
"simulation.speed_kmh" = 40.0
[[axis]]
key = "catenary.k_max"
range = { min = 1.2e5, max = 1.6e5 }
[[axis]]
key = "frame.spring_damping"
range = { min = 600.0, max = 800.0 }
[[axis]]
key = "track.tolerance"
range = { min = 0.001, max = 0.008 }
"#;

#[test]
fn sensitivity_runs_the_design_into_parquet_and_an_inert_factor_has_zero_indices() {
    let dir = scratch("sensitivity");
    let sweep = dir.join("s.toml");
    std::fs::write(&sweep, SWEEP).unwrap();
    let out = dir.join("sobol.parquet");
    let png = dir.join("sobol.png");
    let (json, stderr) = json_of(&[
        "sensitivity",
        sweep.to_str().unwrap(),
        "--samples",
        "24",
        "--engine",
        "cpu",
        "--out",
        out.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
        "--json",
    ]);
    assert!(stderr.contains("120 runs over 3 factors"), "{stderr}");
    for output in ["std_n", "max_n"] {
        let inert = &json[output]["frame.spring_damping"];
        assert_eq!(inert["S1"], 0.0, "{json}");
        assert_eq!(inert["ST"], 0.0, "{json}");
        assert_eq!(inert["ST_conf"], 0.0, "{json}");
        // Both others act (a sum of squares of differences: > 0 as soon as one run differs);
        // at 40 km/h the rail's stiffness variation, not the finger plates, drives the force.
        let st = |f: &str| json[output][f]["ST"].as_f64().unwrap();
        assert!(st("track.tolerance") > 0.0, "{output}: {json}");
        assert!(st("catenary.k_max") > 0.5, "{output}: {json}");
        assert!(
            st("catenary.k_max") > 100.0 * st("track.tolerance"),
            "{output}: {json}"
        );
    }
    // The runs: the design's 24·(3 + 2) instances, once each, with the plan's provenance.
    let table = pantosweep::output::store::read_results(&out).unwrap();
    assert_eq!(table.rows.len(), 120);
    let mut ids: Vec<u64> = table.rows.iter().map(|r| r.instance_id).collect();
    ids.sort_unstable();
    assert_eq!(ids, (0..120).collect::<Vec<_>>());
    assert_eq!(table.meta("pantosweep.combine"), "saltelli");
    let png_bytes = std::fs::read(&png).unwrap();
    assert!(png_bytes.starts_with(b"\x89PNG"), "a PNG");

    // Run again with --resume: the file holds the design's runs and is read as it is, giving
    // the same indices; the table names the ranking.
    let again = pantosweep(
        &[
            "sensitivity",
            sweep.to_str().unwrap(),
            "--samples",
            "24",
            "--engine",
            "cpu",
            "--out",
            out.to_str().unwrap(),
            "--resume",
        ],
        &[],
    );
    let text = String::from_utf8_lossy(&again.stdout);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert!(
        text.contains("Sobol indices of the linear model over 3 factors"),
        "{text}"
    );
    let st_line = |name: &str| {
        text.lines()
            .find(|l| l.trim_start().starts_with(name))
            .unwrap_or_else(|| panic!("{name} in {text}"))
            .to_string()
    };
    let k_max = st_line("catenary.k_max");
    let want = json["std_n"]["catenary.k_max"]["ST"].as_f64().unwrap();
    assert!(k_max.contains(&format!("{want:.4}")), "{k_max} vs {want}");
}

#[test]
fn morris_screening_gives_the_inert_factor_no_effect() {
    let dir = scratch("sensitivity-morris");
    let sweep = dir.join("s.toml");
    std::fs::write(&sweep, SWEEP).unwrap();
    let out = dir.join("morris.parquet");
    let (json, _) = json_of(&[
        "sensitivity",
        sweep.to_str().unwrap(),
        "--method",
        "morris",
        "--samples",
        "6",
        "--output",
        "std_n,contact_loss_pct",
        "--engine",
        "cpu",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let std = &json["std_n"];
    assert_eq!(std["frame.spring_damping"]["mu_star"], 0.0, "{json}");
    assert_eq!(std["frame.spring_damping"]["sigma"], 0.0, "{json}");
    assert!(
        std["track.tolerance"]["mu_star"].as_f64().unwrap() > 0.0,
        "{json}"
    );
    assert_eq!(
        pantosweep::output::store::read_results(&out)
            .unwrap()
            .rows
            .len(),
        6 * 4
    );
}

#[test]
fn bad_sensitivity_requests_exit_2_naming_the_fault_and_write_nothing() {
    let dir = scratch("sensitivity-bad");
    let sweep = dir.join("s.toml");
    std::fs::write(&sweep, SWEEP).unwrap();
    let listed = dir.join("listed.toml");
    std::fs::write(
        &listed,
        "[[axis]]\nkey = \"catenary.k_max\"\nvalues = [1.2e5, 1.4e5]\n",
    )
    .unwrap();
    let both = dir.join("both.toml");
    std::fs::write(
        &both,
        SWEEP.replace(r#"["linear"]"#, r#"["linear", "nonlinear"]"#),
    )
    .unwrap();
    let out = dir.join("never.parquet");
    let cases: [(&std::path::Path, &[&str], &str); 6] = [
        (
            &sweep,
            &["--samples", "100000000000"],
            "`samples` = 100000000000: saltelli over 3 factors would make more than",
        ),
        (
            &sweep,
            &["--samples", "1"],
            "--samples 1: a sobol analysis needs at least 2",
        ),
        (
            &sweep,
            &["--samples", "8", "--output", "std_n,sigma"],
            "--output sigma: not a result column",
        ),
        (
            &sweep,
            &["--samples", "8", "--output", "status"],
            "--output status: not a result column that holds a number",
        ),
        (
            &listed,
            &["--samples", "8"],
            "saltelli needs the factors as `range = { min, max }` axes",
        ),
        (
            &both,
            &["--samples", "8"],
            "runs linear and nonlinear: choose the one to analyse with --model",
        ),
    ];
    for (file, extra, want) in cases {
        let mut args = vec![
            "sensitivity",
            file.to_str().unwrap(),
            "--engine",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let run = pantosweep(&args, &[]);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{extra:?}: {stderr}");
        assert!(stderr.contains(want), "{extra:?}: {stderr}");
        assert_eq!(stderr.matches("error").count(), 1, "one message: {stderr}");
        assert!(!out.exists(), "{extra:?} wrote {}", out.display());
    }
}

#[test]
fn the_report_of_a_sampled_plan_ranks_the_axes_instead_of_grouping_by_value() {
    let dir = scratch("sensitivity-report");
    let sweep = dir.join("lhs.toml");
    std::fs::write(&sweep, SWEEP.replace("samples = 4", "samples = 40")).unwrap();
    let out = dir.join("lhs.parquet");
    crate::common::run_sweep_ok(&sweep, &out, &[]);
    let report = pantosweep(&["report", out.to_str().unwrap()], &[]);
    let text = String::from_utf8_lossy(&report.stdout);
    assert!(
        report.status.success(),
        "{}",
        String::from_utf8_lossy(&report.stderr)
    );
    assert!(text.contains("A sampled plan (lhs)"), "{text}");
    assert!(text.contains("linear model, 40 runs"), "{text}");
    let rho = |axis: &str| -> f64 {
        let line = text
            .lines()
            .find(|l| l.trim_start().starts_with(axis))
            .unwrap_or_else(|| panic!("{axis} in {text}"));
        line.split_whitespace().nth(1).unwrap().parse().unwrap()
    };
    // σ at 40 km/h grows with the rail's stiffness variation (K_max above a fixed K_min); the
    // frame's damper is never read by the linear model, so σ does not rank with it at all.
    assert!(rho("catenary.k_max") > 0.9, "{text}");
    assert!(rho("frame.spring_damping").abs() < 0.5, "{text}");
    // No table per distinct speed: the report's length does not grow with the samples.
    assert!(text.lines().count() < 25, "{text}");
    assert!(text.contains("EN 50367-style checks"), "{text}");

    // Its figures: σ by bin of each axis, not lines against speeds it does not share.
    let plots = dir.join("plots");
    let drawn = pantosweep(
        &[
            "report",
            out.to_str().unwrap(),
            "--plot",
            plots.to_str().unwrap(),
        ],
        &[],
    );
    let stderr = String::from_utf8_lossy(&drawn.stderr);
    assert!(drawn.status.success(), "{stderr}");
    for axis in ["catenary_k_max", "frame_spring_damping", "track_tolerance"] {
        let png = plots.join(format!("std_by_{axis}.png"));
        assert!(
            std::fs::read(&png).unwrap().starts_with(b"\x89PNG"),
            "{}",
            png.display()
        );
    }
    assert!(!plots.join("std_vs_speed.png").exists());
    assert!(
        stderr.contains("a sampled plan's instances share no values"),
        "{stderr}"
    );
}
