//! Bad input exits with status 2 and one line naming the file, the key and the value; never a
//! panic or a backtrace.

use std::path::Path;

const GOOD: &str = pantosweep::params::DEFAULT_COLLECTOR_TOML;

/// Runs `pantosweep ARGS`, returning (status, stderr).
fn run(args: &[&str]) -> (i32, String) {
    let out = crate::common::command()
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .output()
        .expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

/// Replaces the first line starting with `key =` in the default file.
fn with_line(key: &str, line: &str) -> String {
    let mut done = false;
    GOOD.lines()
        .map(|l| {
            if !done && l.trim_start().starts_with(&format!("{key} ")) {
                done = true;
                line.to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// A bad-file case: its name, the file text (None for a missing file), extra arguments, and
/// what the message must name.
type Case<'a> = (&'a str, Option<String>, Vec<&'a str>, Vec<&'a str>);

#[test]
fn bad_parameter_files_give_one_clear_message_and_status_2() {
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<Case> = vec![
        (
            "unknown key",
            Some(GOOD.replace("[catenary]\n", "[catenary]\nk_maxx = 1.0\n")),
            vec![],
            vec!["catenary.k_maxx", "1.0"],
        ),
        (
            "unknown section",
            Some(format!("{GOOD}\n[cantenary]\nspan = 1.0\n")),
            vec![],
            vec!["cantenary.span"],
        ),
        (
            "wrong type",
            Some(with_line("m_head", "m_head = \"heavy\"")),
            vec![],
            vec!["pantograph.m_head", "heavy", "number"],
        ),
        (
            "negative mass",
            Some(with_line("m_frame", "m_frame = -8.5")),
            vec![],
            vec!["pantograph.m_frame", "-8.5", "> 0"],
        ),
        (
            "dt over the stability limit",
            Some(with_line("dt", "dt = 0.01")),
            vec![],
            vec!["simulation.dt", "0.01", "stability limit"],
        ),
        (
            "k_max below k_min",
            Some(with_line("k_max", "k_max = 1000.0")),
            vec![],
            vec!["catenary.k_max", "1000"],
        ),
        (
            "missing required key",
            Some(with_line("k_head", "")),
            vec![],
            vec!["pantograph.k_head", "required"],
        ),
        (
            "malformed TOML",
            Some(GOOD.replace("[track]", "[track")),
            vec![],
            vec!["TOML parse error"],
        ),
        (
            "missing file",
            None,
            vec![],
            vec!["no-such-file.toml", "cannot read"],
        ),
        (
            "bad --set value",
            Some(GOOD.to_string()),
            vec!["--set", "track.tolerance=-0.003"],
            vec!["--set", "track.tolerance", "-0.003"],
        ),
        (
            "unknown --set key",
            Some(GOOD.to_string()),
            vec!["--set", "track.tolerence=0.003"],
            vec!["--set", "track.tolerence", "track.tolerance"],
        ),
    ];
    for (case, text, extra, needles) in cases {
        let path = match &text {
            Some(t) => write(dir.path(), &format!("{}.toml", case.replace(' ', "_")), t),
            None => dir.path().join("no-such-file.toml").display().to_string(),
        };
        let mut args = vec!["simulate", "--params", &path, "--json"];
        args.extend(extra.iter());
        let (status, stderr) = run(&args);
        assert_eq!(status, 2, "{case}: status {status}, stderr: {stderr}");
        assert_eq!(
            stderr.trim().lines().count(),
            1,
            "{case}: not one line: {stderr}"
        );
        assert!(
            !stderr.contains("panicked") && !stderr.contains("backtrace"),
            "{case}: {stderr}"
        );
        let origin_named = stderr.contains(&path) || stderr.contains("--set");
        assert!(origin_named, "{case}: the file is not named: {stderr}");
        for needle in needles {
            assert!(
                stderr.contains(needle),
                "{case}: `{needle}` missing from: {stderr}"
            );
        }
    }
}

#[test]
fn a_file_with_only_the_model_keys_runs_the_paper_mode() {
    let dir = tempfile::tempdir().unwrap();
    let paper_only: String = GOOD
        .lines()
        .filter(|l| {
            let key = l.split('=').next().unwrap_or("").trim();
            !["dynamic", "full_base_excitation", "spectrum_max_hz"].contains(&key)
        })
        .collect::<Vec<_>>()
        .join("\n");
    let path = write(
        dir.path(),
        "paper.toml",
        &paper_only.replace("duration = 20.0", "duration = 2.0"),
    );
    let v = crate::common::simulate_json(&["--params", &path]);
    for key in [
        "mean_n",
        "std_n",
        "max_n",
        "min_n",
        "contact_loss_pct",
        "contact_losses",
        "peaks_hz",
        "modes_hz",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert!((v["mean_n"].as_f64().unwrap() - 59.2).abs() < 0.2);
}

#[test]
fn a_chain_collector_without_masses_says_which_keys_to_set() {
    // Only `pantograph.model = "chain"` set: the defaults hold no chain, and the message says
    // what the model needs instead of only that the defaults' list is empty.
    let run = crate::common::pantosweep(&["simulate", "--set", "pantograph.model=\"chain\""], &[]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{err}");
    for needed in [
        "pantograph.model = \"chain\"",
        "pantograph.masses",
        "pantograph.stiffnesses",
        "pantograph.dampings",
    ] {
        assert!(err.contains(needed), "{needed}: {err}");
    }
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}
