//! `pantosweep converge`, the dynamic rail's default mode count, the resolution warnings and a
//! sweep's `check_convergence` (docs/model.md §6, "Numerical resolution").

use super::common::{pantosweep, scratch, validated};
use pantosweep::model::rail_dynamic::DynamicRailSpec;
use pantosweep::model::resolution::{band_hz, MODES_BAND_FACTOR};

/// The `[set]` of a shipped sweep file as `--set` arguments.
fn shipped_set(sweep: &str) -> Vec<String> {
    let path = format!("{}/sweeps/{sweep}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let doc: toml::Table = text.parse().unwrap();
    doc["set"]
        .as_table()
        .unwrap()
        .iter()
        .flat_map(|(k, v)| ["--set".to_string(), format!("{k}={v}")])
        .collect()
}

/// `pantosweep converge ARGS --engine cpu --json`, which must succeed: its object and stderr.
fn converge_json(args: &[String]) -> (serde_json::Value, String) {
    let mut all: Vec<&str> = vec!["converge", "--engine", "cpu", "--json"];
    all.extend(args.iter().map(String::as_str));
    let out = pantosweep(&all, &[]);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "converge {args:?}: {stderr}");
    (serde_json::from_slice(&out.stdout).unwrap(), stderr)
}

fn strings(args: &[&str]) -> Vec<String> {
    args.iter().map(|s| s.to_string()).collect()
}

/// The `[set]` of the shipped sweep `sweep` on the dynamic rail at `speed`, with `extra` after it.
fn dynamic_case(sweep: &str, speed: f64, extra: &[&str]) -> Vec<String> {
    let mut a = shipped_set(sweep);
    a.extend(strings(&[
        "--set",
        "catenary.model=\"dynamic\"",
        "--set",
        "simulation.skip=0",
        "--speed-kmh",
        &speed.to_string(),
    ]));
    a.extend(
        extra
            .iter()
            .flat_map(|s| ["--set".to_string(), s.to_string()]),
    );
    a
}

/// The metro rail of `sweeps/metro-rigid-ocs.toml` on the dynamic rail, with `extra` after it.
fn metro(speed: f64, extra: &[&str]) -> Vec<String> {
    dynamic_case("metro-rigid-ocs.toml", speed, extra)
}

fn change(r: &serde_json::Value, stat: &str) -> f64 {
    r["changes"][stat].as_f64().unwrap()
}

/// A continuous beam on rigid (simply supporting) brackets under the moving collector, every
/// mode kept: the mesh's refinements shrink as h⁴, the Hermite elements' order, in F_m and σ.
#[test]
fn the_mesh_converges_at_the_hermite_elements_fourth_order() {
    let all_dofs = 2 * (30 * 4 + 1) - 31;
    let (j, _) = converge_json(
        &[
            metro(
                100.0,
                &[
                    "catenary.k_support=inf",
                    "catenary.joint_mass=0",
                    "catenary.elements_per_span=4",
                    &format!("catenary.modes={all_dofs}"),
                ],
            ),
            strings(&["--refine", "elements_per_span", "--levels", "3"]),
        ]
        .concat(),
    );
    let steps = j["refinements"].as_array().unwrap();
    assert_eq!(steps.len(), 2, "{j}");
    assert_eq!(
        (steps[0]["from"].as_f64(), steps[1]["to"].as_f64()),
        (Some(4.0), Some(16.0))
    );
    for stat in ["mean_n", "std_n"] {
        let p = steps[1]["order"][stat].as_f64().unwrap();
        assert!((3.5..5.0).contains(&p), "{stat}: observed order {p} ({j})");
        assert!(
            change(&steps[1], stat) < change(&steps[0], stat) / 8.0,
            "{j}"
        );
    }
}

/// 40 modes of the metro rail (up to 19 Hz, below its 20 Hz band): not converged, and the modes
/// are named; the run-time warning says so before the run.
#[test]
fn a_truncated_rail_is_not_converged_and_the_modes_are_named() {
    let (j, stderr) = converge_json(&metro(60.0, &["catenary.modes=40"]));
    assert_eq!(j["converged"], false, "{j}");
    let modes = &j["refinements"][0];
    assert_eq!(modes["what"], "modes");
    assert_eq!(
        (modes["from"].as_f64(), modes["to"].as_f64()),
        (Some(40.0), Some(80.0))
    );
    assert!(change(modes, "std_n") > 0.05, "{j}");
    assert!(
        stderr.contains("warning: catenary.modes = 40"),
        "the warning: {stderr}"
    );
    let mut args = vec!["converge".to_string(), "--engine".into(), "cpu".into()];
    args.extend(metro(60.0, &["catenary.modes=40"]));
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    let text = String::from_utf8_lossy(&pantosweep(&argv, &[]).stdout).into_owned();
    assert!(
        text.contains("not converged to 1 %: raise catenary.modes"),
        "{text}"
    );
}

/// The shipped dynamic-rail cases at their shipped settings (the metro's default modes and mesh;
/// the monorail's default modes on 4 elements per span; the irregular line's 400 modes), at
/// both ends of their speed ranges and the irregular line's hardest corner: converged to 1 %,
/// and no warning.
#[test]
fn the_shipped_cases_are_converged_at_their_settings() {
    let monorail = |v: f64| dynamic_case("monorail-dynamic-rail.toml", v, &[]);
    let mut irregular = shipped_set("metro-irregular-line.toml");
    irregular.extend(strings(&[
        "--set",
        "simulation.skip=0",
        "--set",
        "catenary.wear_depth=3e-3",
        "--set",
        "catenary.wear_wavelength=1.2",
    ]));
    let cases = [
        ("metro 60 km/h", metro(60.0, &[])),
        ("metro 160 km/h", metro(160.0, &[])),
        ("monorail 20 km/h", monorail(20.0)),
        ("monorail 80 km/h", monorail(80.0)),
        ("irregular line, 3 mm waves of 1.2 m", irregular),
    ];
    for (name, args) in cases {
        let (j, stderr) = converge_json(&args);
        assert_eq!(j["converged"], true, "{name}: {j}");
        let what: Vec<&str> = j["refinements"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["what"].as_str().unwrap())
            .collect();
        assert_eq!(what, ["modes", "elements_per_span", "dt"], "{name}");
        assert!(!stderr.contains("warning"), "{name}: {stderr}");
    }
}

/// Without `catenary.modes` the rail keeps every mode up to 10 × the band, in whole tens: the
/// count's highest mode reaches the cut and the count ten fewer does not.
#[test]
fn the_default_mode_count_reaches_ten_times_the_band_in_whole_tens() {
    let mut set = shipped_set("metro-rigid-ocs.toml");
    set.retain(|a| a != "--set");
    set.extend(strings(&[
        "catenary.model=\"dynamic\"",
        "simulation.skip=0",
    ]));
    let p = validated(&set);
    let n = p.catenary.modes.expect("the default count is put in place") as usize;
    assert_eq!(n % 10, 0, "{n}");
    let spec = DynamicRailSpec::of(&p.catenary).unwrap();
    let hz: Vec<f64> = p
        .dynamic_rail()
        .expect("a dynamic rail")
        .omegas()
        .iter()
        .map(|w| w / std::f64::consts::TAU)
        .collect();
    let cut = MODES_BAND_FACTOR * band_hz(&p, p.catenary().k0);
    assert!(
        (cut - 200.0).abs() < 1.0,
        "the band is the 20 Hz low-pass: {cut}"
    );
    assert!(
        hz[n - 1] >= cut && hz[n - 11] < cut,
        "{} {}",
        hz[n - 11],
        hz[n - 1]
    );
    assert!(
        n < spec.free_dofs(),
        "not every mode: {n} of {}",
        spec.free_dofs()
    );
}

/// Elements longer than half the bending wavelength at 10 × the band (2.45 m on the metro rail
/// at 200 Hz) are warned about, naming the count that resolves it, and `converge` finds the
/// mesh unconverged there.
#[test]
fn a_coarse_mesh_is_warned_about_and_found_unconverged() {
    let (j, stderr) = converge_json(&metro(60.0, &["catenary.elements_per_span=4"]));
    assert!(
        stderr.contains("warning: catenary.elements_per_span = 4: the 2.000 m elements")
            && stderr.contains("use at least"),
        "{stderr}"
    );
    assert_eq!(j["converged"], false, "{j}");
    let mesh = &j["refinements"][1];
    assert_eq!(mesh["what"], "elements_per_span");
    assert!(change(mesh, "std_n") > 0.02, "{j}");
}

#[test]
fn bad_tolerances_and_nothing_to_refine_exit_2_with_the_reason() {
    let dynamic = metro(
        60.0,
        &[
            "catenary.spans=6",
            "simulation.skip_spans=1",
            "simulation.end_skip_spans=1",
            "catenary.elements_per_span=1",
        ],
    );
    let all = 2 * (6 + 1);
    let nothing = format!("nothing to refine: catenary.modes = {all} cannot be refined further");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            strings(&["--tolerance", "0"]),
            "--tolerance 0: must be a relative change > 0",
        ),
        (
            strings(&["--tolerance", "-0.01"]),
            "--tolerance -0.01: must be",
        ),
        (strings(&["--tolerance", "nan"]), "--tolerance NaN"),
        (
            strings(&["--refine", "modes"]),
            "--refine modes: catenary.modes is the dynamic rail's",
        ),
        (
            strings(&["--refine", "mesh"]),
            "--refine mesh: unknown choice",
        ),
        (strings(&["--levels", "5"]), "--levels 5: must be 2"),
        (
            [
                dynamic,
                strings(&[
                    "--set",
                    &format!("catenary.modes={all}"),
                    "--refine",
                    "modes",
                ]),
            ]
            .concat(),
            &nothing,
        ),
    ];
    for (args, expected) in cases {
        let mut argv = vec!["converge", "--engine", "cpu"];
        argv.extend(args.iter().map(String::as_str));
        let out = pantosweep(&argv, &[]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
        assert!(out.stdout.is_empty(), "{args:?}");
    }
}

/// `check_convergence = true`: after the run, the sweep's corners are studied and each one that
/// is not converged is warned about by id; the results are written as without it.
#[test]
fn a_sweep_checks_its_corners_and_warns_for_the_unconverged() {
    let dir = scratch("check-convergence");
    let mut set = String::new();
    for pair in shipped_set("metro-rigid-ocs.toml").chunks(2) {
        let (k, v) = pair[1].split_once('=').unwrap();
        if !k.ends_with("spans") {
            set.push_str(&format!("\"{k}\" = {v}\n"));
        }
    }
    let sweep = dir.join("truncated.toml");
    std::fs::write(
        &sweep,
        format!(
            "check_convergence = true\nskip = 0.0\n[set]\n{set}\"catenary.model\" = \"dynamic\"\n\
             \"catenary.spans\" = 12\n\"simulation.skip_spans\" = 3\n\"simulation.end_skip_spans\" = 3\n\
             \"catenary.modes\" = 16\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [60.0, 80.0, 100.0]\n"
        ),
    )
    .unwrap();
    let out = dir.join("out.parquet");
    let stderr = super::common::run_sweep_ok(&sweep, &out, &[]);
    assert!(out.is_file());
    for id in [0, 2] {
        assert!(
            stderr.contains(&format!(
                "warning: instance {id} (linear model): not converged to 1 %: raise catenary.modes"
            )),
            "{stderr}"
        );
    }
    assert!(
        !stderr.contains("instance 1 "),
        "the middle is not a corner: {stderr}"
    );
    assert!(
        stderr.contains("check_convergence: 0 of the 2 extreme instance runs converged"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
