//! The surface a newcomer meets: each message said once, bad output paths and negative numbers
//! refused with exit status 2 before anything runs, and counts in the singular where they are 1.

use crate::common::{self, scratch};

fn stderr_of(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn each_fault_is_said_once() {
    let dir = scratch("said-once");
    let sweep = |name: &str, body: &str| {
        let p = dir.join(name);
        std::fs::write(
            &p,
            format!("models = [\"linear\"]\nduration = 1.0\nskip = 0.5\n{body}"),
        )
        .unwrap();
        p
    };
    let cases = [
        (
            sweep(
                "neg.toml",
                "[[axis]]\nkey = \"catenary.k_max\"\nvalues = [-1.0, 2.0e5]\n",
            ),
            "must be",
        ),
        (
            sweep(
                "support.toml",
                "[set]\n\"catenary.ei\" = 7.0e4\n\"catenary.k_support\" = -1.0\n",
            ),
            "catenary.k_support",
        ),
        (
            {
                let p = dir.join("skip.toml");
                std::fs::write(&p, "models = [\"linear\"]\nduration = 1.0\nskip = 3.0\n").unwrap();
                p
            },
            "must be shorter",
        ),
        (
            sweep(
                "order.toml",
                "[[axis]]\nkey = \"catenary.k_min\"\nvalues = [1.0e5, 5.0e5]\n",
            ),
            "catenary.k_max",
        ),
        (dir.join("missing.toml"), "No such file or directory"),
    ];
    for (file, phrase) in cases {
        let out = common::run_sweep(&file, &dir.join("r.parquet"), &[]);
        let err = stderr_of(&out);
        assert_eq!(out.status.code(), Some(2), "{}: {err}", file.display());
        assert_eq!(err.matches(phrase).count(), 1, "said twice: {err}");
        let reason = err.trim().rsplit(": ").next().unwrap();
        assert_eq!(err.matches(reason).count(), 1, "`{reason}` repeated: {err}");
    }
    let out = common::pantosweep(&["simulate", "--params", "/nonexistent/p.toml"], &[]);
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
}

#[test]
fn bad_output_paths_exit_2_before_anything_runs() {
    let dir = scratch("bad-output-paths");
    let short = [
        "--set",
        "simulation.duration=0.5",
        "--set",
        "simulation.skip=0.1",
    ];
    let simulate = |series: &str| {
        let mut args = vec!["simulate", "--timeseries", series];
        args.extend_from_slice(&short);
        common::pantosweep(&args, &[])
    };
    let missing = dir.join("no-such-folder/v.csv").display().to_string();
    let unknown = dir.join("v.txt").display().to_string();
    for (path, phrase) in [
        (&missing, "does not exist"),
        (&unknown, "unknown time-series format"),
    ] {
        let out = simulate(path);
        let err = stderr_of(&out);
        assert_eq!(out.status.code(), Some(2), "{path}: {err}");
        assert!(err.contains(phrase) && err.contains(path.as_str()), "{err}");
        assert!(out.stdout.is_empty(), "nothing printed before the fault");
    }
    // --plot into a folder that cannot be made (below a file): refused before the report.
    let sweep = dir.join("s.toml");
    std::fs::write(
        &sweep,
        "models = [\"linear\"]\nduration = 0.5\nskip = 0.1\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [30.0, 40.0]\n",
    )
    .unwrap();
    let result = dir.join("r.parquet");
    common::run_sweep_ok(&sweep, &result, &[]);
    let blocker = dir.join("a-file");
    std::fs::write(&blocker, "").unwrap();
    let plots = blocker.join("plots").display().to_string();
    let out = common::pantosweep(&["report", result.to_str().unwrap(), "--plot", &plots], &[]);
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--plot") && err.contains(&plots), "{err}");
    assert!(
        out.stdout.is_empty(),
        "the report is not printed before the fault"
    );
}

#[test]
fn a_negative_number_is_read_and_refused_by_its_range() {
    for args in [
        &["simulate", "--speed-kmh", "-40"][..],
        &["table", "--speed-kmh", "-40,20", "--engine", "cpu"][..],
    ] {
        let out = common::pantosweep(args, &[]);
        let err = stderr_of(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(!err.contains("unexpected argument"), "{args:?}: {err}");
        assert!(
            err.contains("simulation.speed_kmh") && err.contains("-40") && err.contains("≥ 0"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn counts_of_one_are_singular() {
    let dir = scratch("singular");
    let sweep = dir.join("one.toml");
    std::fs::write(
        &sweep,
        "models = [\"linear\"]\nduration = 0.5\nskip = 0.1\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [40.0]\n",
    )
    .unwrap();
    let err = common::run_sweep_ok(&sweep, &dir.join("r.parquet"), &[]);
    assert!(
        err.contains("wrote 1 row to") && err.contains("(1 part run"),
        "{err}"
    );
    for plural_of_one in ["1 parts", "1 rows", "1 files", "1 designs", "1 runs"] {
        assert!(!err.contains(plural_of_one), "`{plural_of_one}` in: {err}");
    }
}

#[test]
fn a_report_of_part_of_a_plan_says_it_is_incomplete_at_the_top_and_in_its_verdicts() {
    let dir = scratch("incomplete-report");
    let sweep = dir.join("s.toml");
    std::fs::write(
        &sweep,
        "models = [\"linear\"]\nduration = 0.5\nskip = 0.1\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [20.0, 30.0, 40.0, 50.0, 60.0, 70.0]\n",
    )
    .unwrap();
    let out = dir.join("r.parquet");
    common::run_sweep_ok(&sweep, &out, &["--shard", "0/3"]);
    let report = |path: &std::path::Path| {
        let r = common::pantosweep(&["report", path.to_str().unwrap()], &[]);
        assert!(r.status.success(), "{}", stderr_of(&r));
        String::from_utf8_lossy(&r.stdout).into_owned()
    };
    let text = report(&dir.join("r.parts"));
    let note = "incomplete: 2 of 6 runs";
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[1].starts_with(note), "at the top: {text}");
    for verdict in ["Resonance:", "EN 50367-style checks"] {
        let line = lines.iter().find(|l| l.starts_with(verdict)).unwrap();
        assert!(line.contains(note), "{verdict}: {line}");
    }
    // The whole plan: no such words.
    for k in 1..3 {
        common::run_sweep_ok(&sweep, &out, &["--shard", &format!("{k}/3")]);
    }
    let merged = dir.join("all.parquet");
    let m = common::merge(&dir.join("r.parts"), &merged, &[]);
    assert!(m.status.success(), "{}", stderr_of(&m));
    assert!(!report(&merged).contains("incomplete: "));
}

#[test]
fn a_resonance_at_the_edge_of_the_swept_speeds_says_so() {
    // The default collector's σ peaks at 42.3 km/h and falls beyond it
    // (docs/collector-and-rail.md): swept over 46–54 km/h its largest σ is at 46, the lowest
    // speed swept; over 36–48 it is inside the range.
    let dir = scratch("edge-resonance");
    let run = |name: &str, speeds: &str| {
        let sweep = dir.join(format!("{name}.toml"));
        std::fs::write(
            &sweep,
            format!("models = [\"linear\"]\nduration = 20.0\nskip = 1.0\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [{speeds}]\n"),
        )
        .unwrap();
        let out = dir.join(format!("{name}.parquet"));
        common::run_sweep_ok(&sweep, &out, &[]);
        let r = common::pantosweep(&["report", out.to_str().unwrap()], &[]);
        String::from_utf8_lossy(&r.stdout).into_owned()
    };
    let falling = run("falling", "46.0, 50.0, 54.0");
    assert!(falling.contains("at the lowest speed swept"), "{falling}");
    let inside = run("inside", "36.0, 42.0, 48.0");
    assert!(!inside.contains("speed swept: the maximum"), "{inside}");
}

#[test]
fn modes_prints_the_chains_own_modes_and_the_coupled_rails() {
    use pantosweep::model::chain::ChainSpec;
    let chain_args = [
        "--set",
        "pantograph.model=\"chain\"",
        "--set",
        "pantograph.masses=[10.31,6.15,15.30]",
        "--set",
        "pantograph.stiffnesses=[53415.8,6754.2,40687.0]",
        "--set",
        "pantograph.dampings=[29.6,0.2,1.14]",
    ];
    let mut args = vec!["modes"];
    args.extend_from_slice(&chain_args);
    let out = common::pantosweep(&args, &[]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", stderr_of(&out));
    let p = common::validated(&[
        "pantograph.model = \"chain\"",
        "pantograph.masses = [10.31, 6.15, 15.30]",
        "pantograph.stiffnesses = [53415.8, 6754.2, 40687.0]",
        "pantograph.dampings = [29.6, 0.2, 1.14]",
    ]);
    let k0 = p.catenary().k0;
    for f in ChainSpec::of(&p.pantograph).modes_hz(k0) {
        assert!(
            text.contains(&format!("{f:.3} Hz")),
            "{f:.3} Hz missing: {text}"
        );
    }
    assert!(
        !text.contains("13.53"),
        "not the default 2-DOF's modes: {text}"
    );
    // On the dynamic rail: the coupled system's lowest modes too.
    let mut args = vec!["modes"];
    args.extend_from_slice(&chain_args);
    for a in [
        "catenary.model=\"dynamic\"",
        "catenary.span=8.0",
        "catenary.spans=6",
        "catenary.ei=2.69e5",
        "catenary.mass_per_m=7.25",
        "catenary.k_support=6.0e4",
        "catenary.contact_stiffness=82300.0",
        "catenary.modes=12",
        "track.tolerance=0.0",
        "simulation.skip=0.0",
        "simulation.skip_spans=1",
        "simulation.end_skip_spans=1",
    ] {
        args.extend_from_slice(&["--set", a]);
    }
    let out = common::pantosweep(&args, &[]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", stderr_of(&out));
    assert!(text.contains("coupled with the dynamic rail"), "{text}");
    assert!(text.contains("kinetic energy in the collector"), "{text}");
}

#[test]
fn the_coupled_modes_are_the_two_by_two_eigenproblem_of_one_mass_on_one_rail_mode() {
    // One collector mass m on a spring k1, one rail mode (ω, φ(x)) and the contact k between
    // them: M = diag(m, 1), K = [[k1 + k, −k φ], [−k φ, ω² + k φ²]] in closed form; and with no
    // contact, the two apart.
    use pantosweep::model::chain::ChainSpec;
    use pantosweep::model::modes::coupled_modes;
    use pantosweep::model::rail_dynamic::DynamicRail;
    let mut spec = common::metro(4, 4, 1);
    spec.joint_mass = 0.0;
    let rail = DynamicRail::new(&spec).unwrap();
    let chain = ChainSpec {
        masses: vec![12.0],
        stiffnesses: vec![8000.0],
        dampings: vec![0.0],
        static_force: 100.0,
    };
    let (x, kc) = (13.0, 5.0e4);
    let mut phi = [0.0];
    rail.deflection_weights(x, &mut phi);
    let k = kc / (1.0 + kc * rail.bubble_compliance(x));
    let (m, k1, w2) = (12.0, 8000.0, rail.omegas()[0].powi(2));
    // det(K − λM) = 0 for λ = ω²: (k1 + k − λ m)(w2 + k φ² − λ) − k² φ² = 0.
    let (a, b, c) = (
        m,
        -(m * (w2 + k * phi[0] * phi[0]) + (k1 + k)),
        (k1 + k) * (w2 + k * phi[0] * phi[0]) - k * k * phi[0] * phi[0],
    );
    let disc = (b * b - 4.0 * a * c).sqrt();
    let want: Vec<f64> = [(-b - disc) / (2.0 * a), (-b + disc) / (2.0 * a)]
        .iter()
        .map(|l| l.sqrt() / std::f64::consts::TAU)
        .collect();
    let got: Vec<f64> = coupled_modes(&chain, &rail, kc, x)
        .iter()
        .map(|m| m.hz)
        .collect();
    for (g, w) in got.iter().zip(&want) {
        assert!(crate::common::rel(*g, *w) < 1e-10, "{got:?} vs {want:?}");
    }
    let apart: Vec<f64> = coupled_modes(&chain, &rail, 1e-9, x)
        .iter()
        .map(|m| m.hz)
        .collect();
    let mut free = vec![(k1 / m).sqrt(), rail.omegas()[0]];
    free.sort_by(f64::total_cmp);
    let shares: Vec<f64> = coupled_modes(&chain, &rail, 1e-9, x)
        .iter()
        .map(|m| m.collector_share)
        .collect();
    let collector_first = (k1 / m).sqrt() < rail.omegas()[0];
    let want_shares = if collector_first {
        [1.0, 0.0]
    } else {
        [0.0, 1.0]
    };
    for (s, w) in shares.iter().zip(want_shares) {
        assert!((s - w).abs() < 1e-6, "shares {shares:?}");
    }
    for (g, w) in apart.iter().zip(&free) {
        assert!(
            crate::common::rel(*g, w / std::f64::consts::TAU) < 1e-9,
            "{apart:?}"
        );
    }
}

#[test]
fn a_parameter_file_may_name_a_base_and_give_only_what_differs() {
    let dir = scratch("short-params");
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    write(
        "a.toml",
        "base = \"builtin\"\n[simulation]\nspeed_kmh = 30.0\nduration = 2.0\nskip = 0.5\n",
    );
    let short = write(
        "b.toml",
        "base = \"a.toml\"\n[pantograph]\nstatic_force = 70.0\n",
    );
    let json = common::simulate_json(&["--params", &short]);
    assert_eq!(json["speed_kmh"].as_f64(), Some(30.0), "{json}");
    assert!(
        (json["mean_n"].as_f64().unwrap() - 70.0).abs() < 1.0,
        "{json}"
    );
    // The same as the file with every key spelled out.
    let full = common::simulate_json(&[
        "--set",
        "simulation.speed_kmh=30.0",
        "--set",
        "simulation.duration=2.0",
        "--set",
        "simulation.skip=0.5",
        "--set",
        "pantograph.static_force=70.0",
    ]);
    assert_eq!(json["std_n"], full["std_n"]);
    // A fault in a short file names it; a cycle of bases and a strict file are refused.
    let bad = write(
        "bad.toml",
        "base = \"builtin\"\n[pantograph]\nstatic_force = -1.0\n",
    );
    let cyc = write("c1.toml", "base = \"c2.toml\"\n");
    write("c2.toml", "base = \"c1.toml\"\n");
    let strict = write("strict.toml", "[simulation]\nspeed_kmh = 30.0\n");
    for (file, words) in [
        (&bad, vec!["bad.toml", "pantograph.static_force", "-1"]),
        (&cyc, vec!["cycle"]),
        (
            &strict,
            vec!["strict.toml", "is required", "base = \"builtin\""],
        ),
    ] {
        let out = common::pantosweep(&["simulate", "--params", file], &[]);
        let err = stderr_of(&out);
        assert_eq!(out.status.code(), Some(2), "{file}: {err}");
        for w in words {
            assert!(err.contains(w), "{file}: `{w}` missing from {err}");
        }
    }
}

#[test]
fn a_design_sweep_at_one_speed_lists_its_designs_with_verdicts() {
    let dir = scratch("design-table");
    let sweep = dir.join("d.toml");
    std::fs::write(
        &sweep,
        "models = [\"linear\"]\nduration = 2.0\nskip = 0.5\n[set]\n\"simulation.speed_kmh\" = 40.0\n\
         [[axis]]\nkey = \"pantograph.static_force\"\nvalues = [60.0, 30.0, 1.0]\n",
    )
    .unwrap();
    let out = dir.join("d.parquet");
    common::run_sweep_ok(&sweep, &out, &[]);
    let r = common::pantosweep(&["report", out.to_str().unwrap()], &[]);
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(text.contains("Designs at 40 km/h"), "{text}");
    let lines: Vec<Vec<&str>> = text
        .lines()
        .filter(|l| l.ends_with(" pass") || l.ends_with(" fail"))
        .map(|l| l.split_whitespace().collect())
        .collect();
    assert_eq!(lines.len(), 3, "one line per design: {text}");
    // Columns: model, F_s, σ, mean, max, where the max acts, F_m − 3σ, loss, verdict; the
    // largest σ first.
    let sigma: Vec<f64> = lines.iter().map(|l| l[2].parse().unwrap()).collect();
    assert!(sigma.windows(2).all(|w| w[0] >= w[1]), "{text}");
    // Each verdict is the EN 50367-style checks of its own line: σ ≤ 0.3 F_m and F_m − 3σ > 0.
    for l in &lines {
        let (std, mean, lower): (f64, f64, f64) = (
            l[2].parse().unwrap(),
            l[3].parse().unwrap(),
            l[6].parse().unwrap(),
        );
        let pass = std <= 0.3 * mean && lower > 0.0;
        assert_eq!(l[8], if pass { "pass" } else { "fail" }, "{l:?}");
    }
}

/// A value outside its key's usual range (millimetres written as metres) runs, warned about
/// once with the key, its unit and the range; the defaults are not warned about.
#[test]
fn a_value_outside_its_usual_range_is_warned_about_once() {
    let slip = common::pantosweep(
        &[
            "simulate",
            "--set",
            "track.tolerance=3",
            "--set",
            "simulation.duration=2",
        ],
        &[],
    );
    let stderr = stderr_of(&slip);
    assert!(slip.status.success(), "{stderr}");
    let warning = "warning: track.tolerance = 3 m is outside its usual range 0 … 0.02 m";
    assert_eq!(stderr.matches(warning).count(), 1, "{stderr}");
    let table = common::pantosweep(
        &[
            "table",
            "--engine",
            "cpu",
            "--set",
            "catenary.span=850",
            "--set",
            "simulation.duration=2",
        ],
        &[],
    );
    let stderr = stderr_of(&table);
    assert!(table.status.success(), "{stderr}");
    assert_eq!(
        stderr.matches("warning: catenary.span = 850 m").count(),
        1,
        "once for the 4 speeds: {stderr}"
    );
    assert!(
        stderr.contains("(4 of 4 runs; the first shown)"),
        "{stderr}"
    );
    // A physical rail's K comes from its FE model, and is checked too: brackets of 2e8 N/m
    // under a rail of EI 5e7 N·m² (each in its usual range) make a K above any rigid
    // catenary's, 4.5e8 N/m.
    let stiff = common::pantosweep(
        &[
            "simulate",
            "--set",
            "catenary.ei=5e7",
            "--set",
            "catenary.k_support=2e8",
            "--set",
            "catenary.span=0.85",
            "--set",
            "simulation.dt=2e-6",
            "--set",
            "simulation.duration=1.2",
        ],
        &[],
    );
    let stderr = stderr_of(&stiff);
    assert!(stiff.status.success(), "{stderr}");
    assert!(
        stderr.contains("warning: catenary.k_max = 451123323")
            && stderr.contains("from the FE model of the physical rail"),
        "{stderr}"
    );
    assert!(!stderr.contains("catenary.k_support"), "{stderr}");
    let plain = common::pantosweep(&["simulate", "--set", "simulation.duration=2"], &[]);
    assert!(
        !stderr_of(&plain).contains("warning"),
        "{}",
        stderr_of(&plain)
    );
}

/// `table --models` runs the models asked for only (the chain collector, which the nonlinear
/// frame cannot carry, then tabulates), and the report does not call a metro line "Table 1".
#[test]
fn table_runs_the_models_it_is_asked_for() {
    let out = common::pantosweep(
        &[
            "table",
            "--engine",
            "cpu",
            "--models",
            "linear",
            "--speed-kmh",
            "20,40",
            "--set",
            "simulation.duration=2",
            "--set",
            "pantograph.model=\"chain\"",
            "--set",
            "pantograph.masses=[3.0,8.5]",
            "--set",
            "pantograph.stiffnesses=[150000.0,2000.0]",
            "--set",
            "pantograph.dampings=[30.0,40.0]",
        ],
        &[],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", stderr_of(&out));
    assert_eq!(
        stdout
            .lines()
            .filter(|l| l.trim_start().starts_with("linear"))
            .count(),
        2,
        "{stdout}"
    );
    assert!(!stdout.contains("nonlinear"), "{stdout}");
    let both = common::pantosweep(
        &[
            "table",
            "--engine",
            "cpu",
            "--speed-kmh",
            "20",
            "--set",
            "simulation.duration=2",
        ],
        &[],
    );
    let stdout = String::from_utf8_lossy(&both.stdout);
    assert!(
        stdout.contains("nonlinear") && stdout.contains(" linear"),
        "{stdout}"
    );
}

/// Runs the sweep file `body` (written to `dir`), then `report --plot` on its result, which must
/// succeed: the plots' folder and what the report said (stdout, then stderr).
fn swept_and_plotted(dir: &std::path::Path, body: &str) -> (std::path::PathBuf, String) {
    let sweep = dir.join("sweep.toml");
    std::fs::write(&sweep, body).unwrap();
    let out = dir.join("result.parquet");
    common::run_sweep_ok(&sweep, &out, &[]);
    let plots = dir.join("plots");
    let report = common::pantosweep(
        &[
            "report",
            out.to_str().unwrap(),
            "--plot",
            plots.to_str().unwrap(),
        ],
        &[],
    );
    let said = format!(
        "{}{}",
        String::from_utf8_lossy(&report.stdout),
        stderr_of(&report)
    );
    assert!(report.status.success(), "{said}");
    (plots, said)
}

/// The pixels of `png` within 12 per channel of `rgb`.
pub(crate) fn pixels_near(png: &std::path::Path, rgb: [u8; 3]) -> usize {
    let decoder = png::Decoder::new(std::fs::File::open(png).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let samples = info.color_type.samples();
    buf[..info.buffer_size()]
        .chunks_exact(samples)
        .filter(|p| (0..3).all(|c| p[c].abs_diff(rgb[c]) <= 12))
        .count()
}

/// On the stiffness rail the linear and nonlinear models give the same σ: the nonlinear line is
/// dashed, so the linear one still shows through its gaps (not only in the legend).
#[test]
fn equal_lines_of_two_models_both_show() {
    let dir = scratch("dashes");
    let (plots, _) = swept_and_plotted(
        &dir,
        "models = [\"linear\", \"nonlinear\"]\nduration = 2.0\nskip = 0.5\n[[axis]]\n\
         key = \"simulation.speed_kmh\"\nvalues = [20.0, 40.0, 60.0]\n",
    );
    let png = plots.join("std_vs_speed.png");
    let (linear, nonlinear) = (
        pixels_near(&png, [31, 119, 180]),
        pixels_near(&png, [214, 39, 40]),
    );
    // The legend's swatch alone is about 40 pixels.
    assert!(
        linear > 300 && nonlinear > 300,
        "linear {linear} px, nonlinear {nonlinear} px"
    );
    // The checks' figure draws its two limits (σ = 0.3 F_m, F_m − 3σ = 0) in grey across it.
    let limits = pixels_near(&plots.join("checks_vs_speed.png"), [90, 90, 90]);
    assert!(
        limits > 2000,
        "{limits} grey pixels (text alone gives about 500)"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// One vocabulary: every command that runs the engine on cases takes `--engine` (default auto)
/// and `--precision` (default f64), those that run a sweep file take both too, and a speed is
/// `--speed-kmh` wherever a command takes one.
#[test]
fn engine_precision_and_speed_are_spelled_alike_everywhere() {
    let help = |cmd: &str| {
        let out = common::pantosweep(&[cmd, "--help"], &[]);
        assert!(out.status.success(), "{cmd} --help");
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    for cmd in ["simulate", "table", "converge", "bench"] {
        let h = help(cmd);
        for flag in [
            "--engine <ENGINE>",
            "--precision <PRECISION>",
            "--speed-kmh <",
        ] {
            assert!(h.contains(flag), "{cmd} --help lacks {flag}:\n{h}");
        }
        let defaults = h.matches("[default: auto]").count() >= 1 && h.contains("[default: f64]");
        assert!(
            defaults,
            "{cmd}: engine auto, precision f64 by default:\n{h}"
        );
        assert!(
            !h.contains("--speeds") && !h.contains("--speed <"),
            "{cmd}:\n{h}"
        );
    }
    for cmd in ["run", "hunt"] {
        let h = help(cmd);
        assert!(
            h.contains("--engine <ENGINE>") && h.contains("--precision <PRECISION>"),
            "{cmd}:\n{h}"
        );
    }
    assert!(help("hunt").contains("--speed-kmh <MIN..MAX>"));
    // The old spellings still parse (hidden aliases), so that scripts keep working.
    let old = common::pantosweep(
        &[
            "table", "--speeds", "40", "--models", "linear", "--engine", "cpu",
        ],
        &[],
    );
    assert!(old.status.success(), "{}", stderr_of(&old));
}

/// `simulate` runs the linear model on the engine asked for, in the precision asked for; what
/// only the CPU engine records (a time series, the nonlinear frame) refuses `--engine gpu` and
/// `--precision f32` with exit 2 before anything runs.
#[test]
fn simulate_takes_the_engine_and_precision_it_is_given() {
    let f64_run = common::simulate_json(&["--speed-kmh", "40", "--engine", "cpu"]);
    let f32_run =
        common::simulate_json(&["--speed-kmh", "40", "--engine", "cpu", "--precision", "f32"]);
    let (a, b) = (
        f64_run["std_n"].as_f64().unwrap(),
        f32_run["std_n"].as_f64().unwrap(),
    );
    assert!(a != b, "f32 is not the f64 run: {a} {b}");
    assert!(common::rel(a, b) < 1e-3, "f32 within 1e-3 of f64: {a} {b}");
    let dir = scratch("simulate-engine");
    let series = dir.join("s.csv");
    let series = series.to_str().unwrap();
    for args in [
        vec!["simulate", "--timeseries", series, "--engine", "gpu"],
        vec!["simulate", "--timeseries", series, "--precision", "f32"],
        vec!["simulate", "--model", "nonlinear", "--engine", "gpu"],
    ] {
        let out = common::pantosweep(&args, &[]);
        let err = stderr_of(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("CPU engine"), "{args:?}: {err}");
        assert!(!std::path::Path::new(series).exists(), "nothing written");
    }
}

/// `simulate --engine gpu` is the GPU engine's batch of one: within 1e-9 of the CPU's f64 run.
#[test]
fn simulate_on_the_gpu_engine_agrees_with_the_cpu() {
    if common::gpu_f64_or_skip().is_none() {
        return;
    }
    let cpu = common::simulate_json(&["--speed-kmh", "40", "--engine", "cpu"]);
    let gpu = common::simulate_json(&["--speed-kmh", "40", "--engine", "gpu"]);
    for key in ["mean_n", "std_n", "max_n", "min_n"] {
        let (a, b) = (cpu[key].as_f64().unwrap(), gpu[key].as_f64().unwrap());
        assert!(common::rel(a, b) < 1e-9, "{key}: cpu {a}, gpu {b}");
    }
}

/// A relation between two keys broken by the one the user set blames that key, naming where the
/// other's value came from, not the default the user never wrote.
#[test]
fn a_broken_relation_blames_the_key_the_user_set() {
    let dir = scratch("blame");
    let sweep = dir.join("order.toml");
    std::fs::write(
        &sweep,
        "models = [\"linear\"]\nduration = 1.0\nskip = 0.5\n[[axis]]\n\
         key = \"catenary.k_min\"\nvalues = [1.0e5, 5.0e5]\n",
    )
    .unwrap();
    let out = common::run_sweep(&sweep, &dir.join("r.parquet"), &[]);
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("[[axis]]")
            && err.contains("key `catenary.k_min` = 500000.0: must be ≤ catenary.k_max = 121000")
            && err.contains("as sweeps/collector.toml (built-in defaults) sets it"),
        "{err}"
    );
    // On the command line too: a short duration is blamed, against the default skip.
    let short = common::pantosweep(&["simulate", "--set", "simulation.duration=0.5"], &[]);
    let err = stderr_of(&short);
    assert_eq!(short.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--set: key `simulation.duration` = 0.5: must be longer than simulation.skip")
            && err.contains("built-in defaults"),
        "{err}"
    );
    // Where the user set both, the check's own key is blamed, as before.
    let both = common::pantosweep(
        &[
            "simulate",
            "--set",
            "simulation.duration=0.5",
            "--set",
            "simulation.skip=0.8",
        ],
        &[],
    );
    assert!(
        stderr_of(&both).contains("key `simulation.skip` = 0.8: must be shorter"),
        "{}",
        stderr_of(&both)
    );
}

/// A heat map that cannot be drawn says why: here an axis of names (the collector model), not
/// "not a filled grid".
#[test]
fn a_skipped_heat_map_gives_its_own_reason() {
    let dir = scratch("skip-reason");
    let (_, said) = swept_and_plotted(
        &dir,
        "models = [\"linear\"]\nduration = 2.0\nskip = 0.5\n[set]\n\
         \"pantograph.masses\" = [10.31, 6.15, 15.30]\n\
         \"pantograph.stiffnesses\" = [53415.8, 6754.2, 40687.0]\n\
         \"pantograph.dampings\" = [29.6, 0.2, 1.14]\n\
         [[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [20.0, 40.0]\n\
         [[axis]]\nkey = \"pantograph.model\"\nvalues = [\"two_mass\", \"chain\"]\n",
    );
    assert!(
        said.contains("pantograph.model takes names, not numbers")
            && !said.contains("not a filled grid"),
        "{said}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
