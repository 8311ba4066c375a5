//! `fit`: the search on test functions with known minima (src/sweep/fit/search.rs), and the
//! command recovering the parameters that made its targets, end to end on the CPU engine.

use crate::common::{json_of, pantosweep, scratch, simulate_json};
use pantosweep::sweep::fit::search::{minimise, Stage};

#[test]
fn the_search_finds_the_minima_of_rosenbrock_and_rastrigin() {
    // Rosenbrock on [−2, 2]²: its minimum 0 at (1, 1), in a long curved valley.
    let mut rosenbrock = |points: &[Vec<f64>], _: Stage, _: u64| -> Vec<f64> {
        points
            .iter()
            .map(|u| {
                let (x, y) = (-2.0 + 4.0 * u[0], -2.0 + 4.0 * u[1]);
                (1.0 - x).powi(2) + 100.0 * (y - x * x).powi(2)
            })
            .collect()
    };
    let found = minimise(2, 3000, 200, 1, &mut rosenbrock);
    let best = found.best();
    println!(
        "Rosenbrock: {:.3e} at {:?} after {} evaluations (converged: {})",
        best.objective,
        best.point,
        found.evaluations.len(),
        found.converged
    );
    assert!(best.objective < 1e-10, "{}", best.objective);
    for u in &best.point {
        assert!((u - 0.75).abs() < 1e-5, "{:?}", best.point);
    }
    assert!(found.evaluations.len() <= 3000);

    // Rosenbrock in 5 dimensions on [−2, 2]⁵: Σ (1 − x_i)² + 100 (x_{i+1} − x_i²)², its
    // minimum 0 at (1, …, 1).
    let mut rosenbrock5 = |points: &[Vec<f64>], _: Stage, _: u64| -> Vec<f64> {
        points
            .iter()
            .map(|u| {
                let x: Vec<f64> = u.iter().map(|v| -2.0 + 4.0 * v).collect();
                x.windows(2)
                    .map(|w| (1.0 - w[0]).powi(2) + 100.0 * (w[1] - w[0] * w[0]).powi(2))
                    .sum()
            })
            .collect()
    };
    let found = minimise(5, 20_000, 500, 3, &mut rosenbrock5);
    let best = found.best();
    println!(
        "Rosenbrock 5-D: {:.3e} at {:?} after {} evaluations",
        best.objective,
        best.point,
        found.evaluations.len()
    );
    assert!(best.objective < 1e-10, "{}", best.objective);
    for u in &best.point {
        assert!((u - 0.75).abs() < 1e-5, "{:?}", best.point);
    }
    assert!(found.evaluations.len() <= 20_000);

    // Rastrigin on [−5.12, 5.12]³: 10³ local minima around the global one, 0 at the origin.
    let mut rastrigin = |points: &[Vec<f64>], _: Stage, _: u64| -> Vec<f64> {
        points
            .iter()
            .map(|u| {
                u.iter()
                    .map(|&v| {
                        let x = -5.12 + 10.24 * v;
                        x * x - 10.0 * (std::f64::consts::TAU * x).cos() + 10.0
                    })
                    .sum()
            })
            .collect()
    };
    let found = minimise(3, 6000, 2000, 7, &mut rastrigin);
    let best = found.best();
    println!("Rastrigin: {:.3e} at {:?}", best.objective, best.point);
    assert!(best.objective < 1e-8, "{}", best.objective);
    // The global stage is a hypercube of the count asked for, then CMA-ES generations.
    assert_eq!(
        found
            .evaluations
            .iter()
            .filter(|e| e.stage == Stage::Global)
            .count(),
        2000
    );
}

/// The 2-DOF collector on the stiffness rail, 3 s runs: targets made by the true parameters
/// (static force 65 N, K_max 1.4e5 N/m) at two speeds.
fn fit_file(dir: &std::path::Path, targets: &[(f64, &str, f64)]) -> std::path::PathBuf {
    let mut text = String::from(
        "base = \"builtin\"\nbudget = 400\nseed = 4\n[set]\n\"simulation.duration\" = 3.0\n\
         \"simulation.skip\" = 0.5\n\
         [[free]]\nkey = \"pantograph.static_force\"\nmin = 40.0\nmax = 90.0\n\
         [[free]]\nkey = \"catenary.k_max\"\nmin = 1.25e5\nmax = 1.8e5\nscale = \"log\"\n",
    );
    for (speed, statistic, value) in targets {
        text.push_str(&format!(
            "[[target]]\nspeed_kmh = {speed}\nstatistic = \"{statistic}\"\nvalue = {value:e}\n"
        ));
    }
    let path = dir.join("fit.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// `fit FILE --engine cpu --out OUT --params-out BEST --json`.
fn fit_args(file: &std::path::Path, out: &std::path::Path, best: &std::path::Path) -> Vec<String> {
    [
        "fit",
        file.to_str().unwrap(),
        "--engine",
        "cpu",
        "--out",
        out.to_str().unwrap(),
        "--params-out",
        best.to_str().unwrap(),
        "--json",
    ]
    .map(String::from)
    .to_vec()
}

fn truth(speed: f64) -> serde_json::Value {
    simulate_json(&[
        "--set",
        "pantograph.static_force=65",
        "--set",
        "catenary.k_max=1.4e5",
        "--set",
        "simulation.duration=3",
        "--set",
        "simulation.skip=0.5",
        "--speed-kmh",
        &speed.to_string(),
        "--engine",
        "cpu",
    ])
}

#[test]
fn a_fit_recovers_the_parameters_that_made_its_targets() {
    let dir = scratch("fit");
    let (slow, fast) = (truth(40.0), truth(60.0));
    let num = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap();
    let file = fit_file(
        &dir,
        &[
            (40.0, "mean_n", num(&slow, "mean_n")),
            (40.0, "std_n", num(&slow, "std_n")),
            (60.0, "std_n", num(&fast, "std_n")),
        ],
    );
    let out = dir.join("fit.parquet");
    let best = dir.join("best.toml");
    let png = dir.join("fit.png");
    let mut args = fit_args(&file, &out, &best);
    args.extend(["--plot".to_string(), png.to_str().unwrap().to_string()]);
    let (json, _) = json_of(&args.iter().map(String::as_str).collect::<Vec<_>>());
    println!("{json}");
    let found = |k: &str| json["best"][k].as_f64().unwrap();
    assert!(
        (found("pantograph.static_force") / 65.0 - 1.0).abs() < 1e-3,
        "{json}"
    );
    assert!(
        (found("catenary.k_max") / 1.4e5 - 1.0).abs() < 1e-3,
        "{json}"
    );
    assert!(json["objective"].as_f64().unwrap() < 1e-8, "{json}");
    assert!(json["warning"].is_null(), "{json}");
    for t in json["targets"].as_array().unwrap() {
        assert!(t["residual"].as_f64().unwrap().abs() < 1e-4, "{t}");
    }
    // A 1 % error in every target moves the fitted force by a fraction of a newton.
    let sigma = json["uncertainty"]["pantograph.static_force"]
        .as_f64()
        .unwrap();
    assert!(sigma > 0.0 && sigma < 2.0, "{json}");

    // Weights of 2 on every target scale the objective by 4 (the search takes the same steps)
    // and leave the uncertainty per 1 % in the targets as it was.
    let text = std::fs::read_to_string(&file).unwrap();
    std::fs::write(
        &file,
        text.replace("[[target]]\n", "[[target]]\nweight = 2.0\n"),
    )
    .unwrap();
    let w_args = fit_args(&file, &dir.join("w.parquet"), &dir.join("w.toml"));
    let (w, _) = json_of(&w_args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(w["best"], json["best"], "{w}");
    let w_sigma = w["uncertainty"]["pantograph.static_force"]
        .as_f64()
        .unwrap();
    assert!((w_sigma / sigma - 1.0).abs() < 1e-9, "{w_sigma} vs {sigma}");

    // Every evaluation, the Jacobian's last, within the budget plus the Jacobian's 2D runs.
    let n = json["evaluations"].as_u64().unwrap() as usize;
    assert!(n <= 400 + 4, "{n}");
    use polars::prelude::{ParquetReader, SerReader};
    let df = ParquetReader::new(std::fs::File::open(&out).unwrap())
        .finish()
        .unwrap();
    assert_eq!(df.height(), n);
    for column in ["stage", "objective", "catenary.k_max", "std_n@60"] {
        assert!(
            df.column(column).is_ok(),
            "{column} in {:?}",
            df.get_column_names()
        );
    }
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));

    // The best file runs in simulate and gives the fitted statistics.
    let again = simulate_json(&[
        "--params",
        best.to_str().unwrap(),
        "--speed-kmh",
        "60",
        "--engine",
        "cpu",
    ]);
    let want = json["targets"][2]["model"].as_f64().unwrap();
    assert!(
        (num(&again, "std_n") / want - 1.0).abs() < 1e-9,
        "{again} vs {want}"
    );
}

/// The batch files in the journal folders under `parts`.
fn journal_batches(parts: &std::path::Path) -> usize {
    let Ok(dirs) = std::fs::read_dir(parts) else {
        return 0;
    };
    dirs.flatten()
        .filter_map(|d| std::fs::read_dir(d.path()).ok())
        .flat_map(|files| files.flatten())
        .filter(|f| {
            let name = f.file_name().to_string_lossy().into_owned();
            name.starts_with("batch-") && name.ends_with(".json")
        })
        .count()
}

fn evaluations(path: &std::path::Path) -> polars::prelude::DataFrame {
    use polars::prelude::{ParquetReader, SerReader};
    ParquetReader::new(std::fs::File::open(path).unwrap())
        .finish()
        .unwrap()
}

#[test]
fn a_killed_fit_resumes_from_its_journal_to_the_uninterrupted_result() {
    let dir = scratch("fit-resume");
    let slow = truth(40.0);
    let file = fit_file(
        &dir,
        &[
            (40.0, "mean_n", slow["mean_n"].as_f64().unwrap()),
            (40.0, "std_n", slow["std_n"].as_f64().unwrap()),
        ],
    );
    // Longer runs than the other fits', so that the fit can be stopped between its batches.
    let text = std::fs::read_to_string(&file).unwrap();
    std::fs::write(
        &file,
        text.replace(
            "\"simulation.duration\" = 3.0",
            "\"simulation.duration\" = 10.0",
        ),
    )
    .unwrap();
    let args = |out: &std::path::Path, best: &std::path::Path| fit_args(&file, out, best);
    let whole = dir.join("whole.parquet");
    let whole_args = args(&whole, &dir.join("whole.toml"));
    let (uninterrupted, _) = json_of(&whole_args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(
        !dir.join("whole.parts").exists(),
        "a finished fit removes its journal"
    );

    // The same fit, killed once its journal holds three batches.
    let out = dir.join("fit.parquet");
    let parts = dir.join("fit.parts");
    let fit_args = args(&out, &dir.join("fit.toml"));
    let mut child = crate::common::command()
        .args(&fit_args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while journal_batches(&parts) < 3 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the fit ended before it could be stopped"
        );
        assert!(started.elapsed().as_secs() < 300, "no batch in 300 s");
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let kept = journal_batches(&parts);
    assert!(!out.exists(), "a killed fit writes no result");

    // Without --resume the journal is refused, naming its folder, and nothing is written.
    let refused = pantosweep(
        &fit_args.iter().map(String::as_str).collect::<Vec<_>>(),
        &[],
    );
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("fit.parts") && stderr.contains("--resume"),
        "{stderr}"
    );
    assert!(!out.exists());
    assert_eq!(
        journal_batches(&parts),
        kept,
        "the journal is left as it was"
    );

    // --resume answers the recorded batches from the journal and finishes the fit: the same
    // evaluations, bit for bit, and the same best point.
    let mut resume_args: Vec<&str> = fit_args.iter().map(String::as_str).collect();
    resume_args.push("--resume");
    let (resumed, stderr) = json_of(&resume_args);
    assert!(
        stderr.contains(&format!("resumed {kept} of the {kept} batches")),
        "{stderr}"
    );
    assert_eq!(resumed["best"], uninterrupted["best"]);
    assert_eq!(resumed["objective"], uninterrupted["objective"]);
    assert_eq!(resumed["evaluations"], uninterrupted["evaluations"]);
    let (a, b) = (evaluations(&out), evaluations(&whole));
    assert!(a.height() > 0);
    assert!(a.equals_missing(&b), "{a}\n{b}");
    assert!(!parts.exists(), "the resumed fit removes its journal");
}

#[test]
fn a_fit_with_fewer_targets_than_free_keys_says_it_is_not_identifiable() {
    let dir = scratch("fit-unidentifiable");
    let file = fit_file(&dir, &[(40.0, "std_n", num_std())]);
    let run = pantosweep(
        &[
            "fit",
            file.to_str().unwrap(),
            "--engine",
            "cpu",
            "--out",
            dir.join("f.parquet").to_str().unwrap(),
        ],
        &[],
    );
    let text = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(
        text.contains("not identifiable: 1 target(s) for 2 free keys"),
        "{text}"
    );
    assert!(text.contains("std_n@40"), "{text}");
}

fn num_std() -> f64 {
    truth(40.0)["std_n"].as_f64().unwrap()
}

#[test]
fn bad_fit_files_exit_2_naming_the_file_the_key_and_the_value() {
    let dir = scratch("fit-bad");
    let good = std::fs::read_to_string(fit_file(&dir, &[(40.0, "std_n", 15.0)])).unwrap();
    let cases = [
        (
            good.replace("statistic = \"std_n\"", "statistic = \"sigma\""),
            "target 1 statistic",
        ),
        (
            good.replace("min = 1.25e5", "min = -1.0"),
            "scale = \"log\" needs min > 0",
        ),
        (
            good.replace("budget = 400", "budget = 12"),
            "need a budget of at least 30",
        ),
        (
            good.replace(
                "pantograph.static_force\"\nmin",
                "pantograph.static_forces\"\nmin",
            ),
            "pantograph.static_forces",
        ),
        (
            good.replace("value = 1.5e1", "value = 0.0"),
            "give a finite value ≠ 0",
        ),
        (good.replace("seed = 4", "seed = 4\nbudjet = 3"), "budjet"),
    ];
    for (text, want) in cases {
        let file = dir.join("bad.toml");
        std::fs::write(&file, &text).unwrap();
        let out = dir.join("never.parquet");
        let run = pantosweep(
            &[
                "fit",
                file.to_str().unwrap(),
                "--engine",
                "cpu",
                "--out",
                out.to_str().unwrap(),
            ],
            &[],
        );
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{want}: {stderr}");
        assert!(stderr.contains(want), "{want}: {stderr}");
        assert!(stderr.contains("bad.toml"), "names the file: {stderr}");
        assert!(!out.exists());
    }
}

#[test]
fn the_shipped_fit_files_check() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if !path
            .file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with("fit-")
        {
            continue;
        }
        let problem = pantosweep::sweep::fit::FitProblem::from_file(&path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(!problem.free.is_empty() && !problem.targets.is_empty());
        checked += 1;
    }
    assert!(checked >= 1, "a shipped fit file in {}", dir.display());
}

/// A short metro line on the dynamic rail (6 spans of 8 m, 12 modes, the 3-mass collector).
const SMALL_DYNAMIC: [(&str, &str); 17] = [
    ("catenary.model", "\"dynamic\""),
    ("catenary.span", "8.0"),
    ("catenary.spans", "6"),
    ("catenary.ei", "2.69e5"),
    ("catenary.mass_per_m", "7.25"),
    ("catenary.m_support", "7.0"),
    ("catenary.rayleigh_alpha", "0.0125"),
    ("catenary.rayleigh_beta", "1.0e-4"),
    ("catenary.contact_stiffness", "82300.0"),
    ("catenary.modes", "12"),
    ("pantograph.model", "\"chain\""),
    ("pantograph.masses", "[10.31, 6.15, 15.30]"),
    ("pantograph.stiffnesses", "[53415.8, 6754.2, 40687.0]"),
    ("pantograph.dampings", "[29.6, 0.2, 1.14]"),
    ("simulation.skip", "0.0"),
    ("simulation.skip_spans", "1"),
    ("simulation.end_skip_spans", "1"),
];

#[test]
fn a_fit_on_the_dynamic_rail_recovers_the_bracket_stiffness_and_the_static_force() {
    let dir = scratch("fit-dynamic");
    // The truth: brackets of 6e4 N/m and a static force of 110 N.
    let truth = |speed: f64| {
        let mut args: Vec<String> = Vec::new();
        for (k, v) in SMALL_DYNAMIC {
            args.extend(["--set".into(), format!("{k}={v}")]);
        }
        for set in ["catenary.k_support=6.0e4", "pantograph.static_force=110"] {
            args.extend(["--set".into(), set.into()]);
        }
        args.extend([
            "--speed-kmh".into(),
            speed.to_string(),
            "--engine".into(),
            "cpu".into(),
        ]);
        simulate_json(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let (slow, fast) = (truth(60.0), truth(90.0));
    let mut text = String::from("base = \"builtin\"\nbudget = 240\nseed = 2\n[set]\n");
    for (k, v) in SMALL_DYNAMIC {
        text.push_str(&format!("\"{k}\" = {v}\n"));
    }
    text.push_str(
        "[[free]]\nkey = \"catenary.k_support\"\nmin = 3.0e4\nmax = 1.2e5\nscale = \"log\"\n\
         [[free]]\nkey = \"pantograph.static_force\"\nmin = 80.0\nmax = 140.0\n",
    );
    for (speed, statistic, json) in [
        (60.0, "mean_n", &slow),
        (60.0, "std_n", &slow),
        (90.0, "std_n", &fast),
    ] {
        let value = json[statistic].as_f64().unwrap();
        text.push_str(&format!(
            "[[target]]\nspeed_kmh = {speed}\nstatistic = \"{statistic}\"\nvalue = {value:e}\n"
        ));
    }
    let file = dir.join("fit.toml");
    std::fs::write(&file, text).unwrap();
    let args = fit_args(&file, &dir.join("fit.parquet"), &dir.join("best.toml"));
    let (json, _) = json_of(&args.iter().map(String::as_str).collect::<Vec<_>>());
    println!("{json}");
    let found = |k: &str| json["best"][k].as_f64().unwrap();
    let k_support = found("catenary.k_support");
    let force = found("pantograph.static_force");
    assert!(
        (k_support / 6.0e4 - 1.0).abs() < 0.02,
        "k_support {k_support}: {json}"
    );
    assert!(
        (force / 110.0 - 1.0).abs() < 0.02,
        "static force {force}: {json}"
    );
}
