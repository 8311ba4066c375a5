//! `pantosweep run`, `merge` and `report` end to end, through the binary: the Parquet schema and
//! metadata, shards + merge against one run, a killed run resumed, and bad sweep files.

use crate::common::command;
use pantosweep::output::parquet::{meta, read_file, read_metadata, ResultTable};
use pantosweep::params::Params;
use pantosweep::sweep::plan::SweepPlan;
use polars::prelude::*;
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

fn pantosweep(args: &[&str]) -> Output {
    command().args(args).output().expect("the binary runs")
}

fn ok(args: &[&str]) -> Output {
    let out = pantosweep(args);
    assert!(
        out.status.success(),
        "pantosweep {args:?} failed: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// 3 speeds × 2 tolerances, 1.5 s simulated: 6 instances.
const SMALL: &str = r#"
duration = 1.5
skip = 0.5
engine = "cpu"
[[axis]]
key = "simulation.speed_kmh"
values = [20, 40, 60]
[[axis]]
key = "track.tolerance"
values = [0.001, 0.003]
"#;

/// Every file under `dir`, recursively.
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd.flatten() {
            if e.path().is_dir() {
                stack.push(e.path());
            } else {
                out.push(e.path());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn a_sweep_reads_back_with_its_columns_types_rows_and_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = write(dir.path(), "small.toml", SMALL);
    let out = dir.path().join("small.parquet");
    ok(&["run", s(&sweep), "--out", s(&out)]);
    // Unsharded into a .parquet: the merged file, and no parts left behind.
    assert!(out.is_file());
    assert!(!dir.path().join("small.parts").exists());

    let df = ParquetReader::new(std::fs::File::open(&out).unwrap())
        .finish()
        .unwrap();
    let list = DataType::List(Box::new(DataType::Float64));
    let expect: Vec<(&str, DataType)> = vec![
        ("instance_id", DataType::UInt64),
        ("model", DataType::String),
        ("simulation.speed_kmh", DataType::Float64),
        ("track.tolerance", DataType::Float64),
        ("speed_kmh", DataType::Float64),
        ("collector", DataType::UInt64),
        ("status", DataType::String),
        ("samples", DataType::UInt64),
        ("mean_n", DataType::Float64),
        ("std_n", DataType::Float64),
        ("max_n", DataType::Float64),
        ("max_at_m", DataType::Float64),
        ("min_n", DataType::Float64),
        ("upper_extreme_n", DataType::Float64),
        ("lower_extreme_n", DataType::Float64),
        ("contact_loss_pct", DataType::Float64),
        ("contact_losses", DataType::UInt64),
        ("rail_uplift_max_m", DataType::Float64),
        ("rail_uplift_min_m", DataType::Float64),
        ("support_uplift_max_m", DataType::Float64),
        ("std_check_ok", DataType::Boolean),
        ("min_check_ok", DataType::Boolean),
        ("peaks_hz", list.clone()),
        ("peak_amplitudes_n", list.clone()),
        ("modes_hz", list),
    ];
    let got: Vec<(String, DataType)> = df
        .columns()
        .iter()
        .map(|c| (c.name().to_string(), c.dtype().clone()))
        .collect();
    let want: Vec<(String, DataType)> = expect
        .iter()
        .map(|(n, t)| (n.to_string(), t.clone()))
        .collect();
    assert_eq!(got, want);
    assert_eq!(df.height(), 6);

    // The statistics are those of `simulate --json`, with the same names.
    let json = ok(&[
        "simulate",
        "--set",
        "simulation.duration=1.5",
        "--set",
        "simulation.skip=0.5",
        "--set",
        "track.tolerance=0.003",
        "--speed-kmh",
        "40",
        "--json",
    ]);
    let summary: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    let table = read_file(&out).unwrap();
    let row = table.rows.iter().find(|r| r.instance_id == 3).unwrap();
    assert_eq!(row.values[0].as_f64(), 40.0);
    assert_eq!(row.values[1].as_f64(), 0.003);
    for key in [
        "mean_n",
        "std_n",
        "max_n",
        "min_n",
        "upper_extreme_n",
        "lower_extreme_n",
        "contact_loss_pct",
        "rail_uplift_max_m",
        "rail_uplift_min_m",
    ] {
        let parquet = df.column(key).unwrap().f64().unwrap().get(3).unwrap();
        let single = summary[key].as_f64().unwrap();
        assert!(
            (parquet - single).abs() <= 1e-9 * single.abs().max(1.0),
            "{key}: {parquet} vs {single}"
        );
    }
    // The stiffness rail has no brackets: a null in the Parquet, in the JSON and in the row.
    assert_eq!(df.column("support_uplift_max_m").unwrap().null_count(), 6);
    assert!(summary["support_uplift_max_m"].is_null(), "{summary}");
    assert_eq!(row.summary.support_uplift_max_m, None);
    assert_eq!(row.summary.model, "linear");
    assert_eq!(row.summary.status, "ok");
    assert_eq!(row.summary.modes_hz.len(), 2);
    assert!(!row.summary.peaks_hz.is_empty());
    let ids: Vec<u64> = table.rows.iter().map(|r| r.instance_id).collect();
    assert_eq!(ids, [0, 1, 2, 3, 4, 5]);

    // Metadata.
    let md = read_metadata(&out).unwrap();
    let plan = SweepPlan::from_file(&sweep).unwrap();
    assert_eq!(md[meta::PLAN_HASH], plan.hash());
    assert_eq!(md[meta::VERSION], env!("CARGO_PKG_VERSION"));
    assert!(!md[meta::GIT_REVISION].is_empty());
    assert_eq!(md[meta::ENGINE], "cpu");
    assert_eq!(md[meta::ADAPTER], "none");
    assert_eq!(md[meta::PRECISION], "f64");
    assert_eq!(
        md[meta::DT].parse::<f64>().unwrap(),
        plan.base.simulation.dt
    );
    assert_eq!(
        md[meta::AXES],
        r#"["simulation.speed_kmh","track.tolerance"]"#
    );
    assert_eq!(md[meta::MODELS], r#"["linear"]"#);
    assert_eq!(md[meta::INSTANCES], "6");
    assert_eq!(md[meta::SHARD], "merged");
    let base: Params = toml::from_str(&md[meta::BASE_PARAMS]).unwrap();
    assert_eq!(base, plan.base);
    assert_eq!(base.simulation.duration, 1.5);

    // Running again refuses to overwrite; --resume finds it complete.
    let again = pantosweep(&["run", s(&sweep), "--out", s(&out)]);
    assert_eq!(
        again.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert!(String::from_utf8_lossy(&again.stderr).contains("--resume"));
    let resumed = ok(&["run", s(&sweep), "--out", s(&out), "--resume"]);
    assert!(String::from_utf8_lossy(&resumed.stderr).contains("nothing to do"));
    assert_eq!(read_file(&out).unwrap(), table);

    // The report reads it.
    let plots = dir.path().join("plots");
    let rep = ok(&["report", s(&out), "--plot", s(&plots)]);
    let text = String::from_utf8_lossy(&rep.stdout);
    assert!(
        text.contains("Contact force by model and speed")
            && !text.contains("Table 1")
            && text.contains("Resonance")
            && text.contains("EN 50367"),
        "{text}"
    );
    assert!(text.contains("track.tolerance = 0.003"), "{text}");
    assert!(plots.join("std_vs_speed.png").is_file());
    assert!(plots.join("mean_vs_speed.png").is_file());
    assert!(plots.join("std_heatmap_linear.png").is_file());
}

fn rows_of(path: &Path) -> ResultTable {
    read_file(path).unwrap()
}

#[test]
fn three_shards_merged_equal_one_run() {
    let dir = tempfile::tempdir().unwrap();
    // 7 instances: the shards get 3, 2 and 2.
    let sweep = write(
        dir.path(),
        "sh.toml",
        "duration = 1.5\nskip = 0.5\nchunk_size = 2\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [20, 30, 40, 50, 60, 70, 80]\n",
    );
    let one = dir.path().join("one.parquet");
    ok(&["run", s(&sweep), "--out", s(&one), "--engine", "cpu"]);

    let sharded = dir.path().join("sh.parquet");
    for i in 0..3 {
        let shard = format!("{i}/3");
        ok(&[
            "run",
            s(&sweep),
            "--out",
            s(&sharded),
            "--engine",
            "cpu",
            "--shard",
            &shard,
        ]);
    }
    // Sharded runs leave their parts and no merged file.
    assert!(!sharded.exists());
    let plan = SweepPlan::from_file(&sweep).unwrap();
    let plan_dir = dir
        .path()
        .join("sh.parts")
        .join(format!("plan={}", plan.hash8()));
    for (i, parts) in [(0, 2), (1, 1), (2, 1)] {
        let shard_dir = plan_dir.join(format!("shard={i}-of-3"));
        let mut files = pantosweep::output::store::part_files(&shard_dir).unwrap();
        files.sort();
        assert_eq!(files.len(), parts, "{files:?}");
        assert!(files[0]
            .file_name()
            .unwrap()
            .to_str()
            .unwrap()
            .starts_with("part-00000"));
    }
    let part = read_file(&plan_dir.join("shard=0-of-3/part-00000.parquet")).unwrap();
    assert_eq!(
        part.rows.iter().map(|r| r.instance_id).collect::<Vec<_>>(),
        [0, 3]
    );
    assert_eq!(part.meta(meta::SHARD), "0/3");

    let merged = dir.path().join("merged.parquet");
    ok(&[
        "merge",
        s(&dir.path().join("sh.parts")),
        "--out",
        s(&merged),
    ]);
    let (a, b) = (rows_of(&one), rows_of(&merged));
    assert_eq!(a.axes, b.axes);
    assert_eq!(a.rows.len(), 7);
    assert_eq!(a.rows, b.rows, "the merged shards differ from one run");
    assert_eq!(a.meta(meta::PLAN_HASH), b.meta(meta::PLAN_HASH));

    // A merge with a shard missing says so and writes nothing.
    std::fs::remove_dir_all(plan_dir.join("shard=1-of-3")).unwrap();
    let partial = dir.path().join("partial.parquet");
    let out = pantosweep(&[
        "merge",
        s(&dir.path().join("sh.parts")),
        "--out",
        s(&partial),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("missing instances include 1"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!partial.exists());
}

#[test]
fn merge_refuses_parts_of_different_plans() {
    let dir = tempfile::tempdir().unwrap();
    let a = write(
        dir.path(),
        "a.toml",
        "duration = 1.0\nskip = 0.5\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [20, 40]\n",
    );
    let b = write(
        dir.path(),
        "b.toml",
        "duration = 1.0\nskip = 0.5\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [30, 50]\n",
    );
    let parts = dir.path().join("parts");
    ok(&["run", s(&a), "--out", s(&parts), "--engine", "cpu"]);
    ok(&["run", s(&b), "--out", s(&parts), "--engine", "cpu"]);
    // Folder mode: the parts stay, one plan= folder each.
    assert_eq!(std::fs::read_dir(&parts).unwrap().count(), 2);
    let merged = dir.path().join("m.parquet");
    let out = pantosweep(&["merge", s(&parts), "--out", s(&merged)]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("2 different plans") && err.contains("plan="),
        "{err}"
    );
    assert!(!merged.exists());
    // One plan= folder merges.
    let plan_a = SweepPlan::from_file(&a).unwrap();
    ok(&[
        "merge",
        s(&parts.join(format!("plan={}", plan_a.hash8()))),
        "--out",
        s(&merged),
    ]);
    assert_eq!(rows_of(&merged).rows.len(), 2);
}

#[test]
fn a_killed_run_resumes_without_losing_or_duplicating_rows() {
    let dir = tempfile::tempdir().unwrap();
    // 320 instances in parts of 8: 40 parts, a few seconds in all.
    let sweep = write(
        dir.path(),
        "long.toml",
        "duration = 4.0\nskip = 0.5\nchunk_size = 8\nengine = \"cpu\"\n[[axis]]\nkey = \"simulation.speed_kmh\"\nlinspace = { start = 20.0, stop = 80.0, num = 40 }\n[[axis]]\nkey = \"track.tolerance\"\nlinspace = { start = 0.001, stop = 0.008, num = 8 }\n",
    );
    let plan = SweepPlan::from_file(&sweep).unwrap();
    let out = dir.path().join("long.parquet");
    let shard_dir = dir
        .path()
        .join("long.parts")
        .join(format!("plan={}", plan.hash8()))
        .join("shard=0-of-1");
    let parts = || -> Vec<PathBuf> {
        files_under(&shard_dir)
            .into_iter()
            .filter(|p| p.extension().is_some_and(|e| e == "parquet"))
            .collect()
    };

    let mut child = command()
        .args(["run", s(&sweep), "--out", s(&out)])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while parts().is_empty() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before its first part was seen"
        );
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no part file appeared"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = parts();
    assert!(
        !before.is_empty() && before.len() < 40,
        "killed after {} of 40 parts",
        before.len()
    );
    assert!(!out.exists(), "a killed run must not leave a merged file");
    // Every visible part is whole: it reads back with its 8 rows.
    for p in &before {
        assert_eq!(read_file(p).unwrap().rows.len(), 8, "{}", p.display());
    }

    // Without --resume the run refuses to start over the parts.
    let refused = pantosweep(&["run", s(&sweep), "--out", s(&out)]);
    assert_eq!(refused.status.code(), Some(2));
    ok(&["run", s(&sweep), "--out", s(&out), "--resume"]);

    let fresh = dir.path().join("fresh.parquet");
    ok(&["run", s(&sweep), "--out", s(&fresh)]);
    let (a, b) = (rows_of(&out), rows_of(&fresh));
    assert_eq!(a.rows.len(), 320);
    let ids: Vec<u64> = a.rows.iter().map(|r| r.instance_id).collect();
    assert_eq!(
        ids,
        (0..320).collect::<Vec<u64>>(),
        "lost or duplicated rows"
    );
    assert_eq!(
        a.rows, b.rows,
        "the resumed run differs from an uninterrupted one"
    );

    // No temporary files are left, and the parts were folded into the result.
    let left: Vec<PathBuf> = files_under(dir.path())
        .into_iter()
        .filter(|p| p.file_name().unwrap().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
    assert!(!dir.path().join("long.parts").exists());
}

#[test]
fn bad_sweep_files_exit_2_with_one_message_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let good =
        "duration = 1.0\nskip = 0.5\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [20, 40]\n";
    let cases: &[(&str, &str, &[&str], &[&str])] = &[
        (
            "unknown-key",
            "[[axis]]\nkey = \"catenary.k_maxx\"\nvalues = [1.5e5]\n",
            &["unknown-key.toml:2", "unknown key `catenary.k_maxx`", "150000"],
            &[],
        ),
        ("unknown-field", "duration = 1.0\nspeeed = 3\n", &["unknown-field.toml:2", "speeed"], &[]),
        ("empty-axis", "[[axis]]\nkey = \"track.tolerance\"\nvalues = []\n", &["empty-axis.toml:2", "track.tolerance", "at least one value"], &[]),
        (
            "zip-unequal",
            "combine = \"zip\"\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [20, 40, 60]\n[[axis]]\nkey = \"track.tolerance\"\nvalues = [0.001, 0.003]\n",
            &["zip-unequal.toml:6", "track.tolerance", "equal lengths"],
            &[],
        ),
        (
            "bad-num",
            "[[axis]]\nkey = \"simulation.speed_kmh\"\nlinspace = { start = 20.0, stop = 80.0, num = 0 }\n",
            &["bad-num.toml:2", "simulation.speed_kmh", "num = 0"],
            &[],
        ),
        (
            "bad-lhs-range",
            "combine = \"lhs\"\nsamples = 4\n[[axis]]\nkey = \"catenary.k_max\"\nrange = { min = 2e5, max = 1.3e5 }\n",
            &["bad-lhs-range.toml:4", "catenary.k_max", "min = 200000", "min ≤ max"],
            &[],
        ),
        (
            "bad-logspace",
            "[[axis]]\nkey = \"catenary.k_max\"\nlogspace = { start = -1.0, stop = 1e6, num = 3 }\n",
            &["bad-logspace.toml:2", "catenary.k_max", "start = -1", "> 0"],
            &[],
        ),
        ("unknown-model", "models = [\"linear\", \"quadratic\"]\n", &["unknown-model.toml:1", "quadratic", "unknown model"], &[]),
        ("shard-4-of-3", good, &["--shard = 4/3", "out of range", "0-based"], &["--shard", "4/3"]),
    ];
    for (name, text, needles, extra) in cases {
        let sweep = write(dir.path(), &format!("{name}.toml"), text);
        let out = dir.path().join(format!("{name}.parquet"));
        let mut args = vec!["run", s(&sweep), "--out", s(&out), "--engine", "cpu"];
        args.extend_from_slice(extra);
        let o = pantosweep(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{name}: one message, got:\n{err}");
        assert!(lines[0].starts_with("pantosweep: error: "), "{name}: {err}");
        for n in *needles {
            assert!(lines[0].contains(n), "{name}: `{n}` missing from: {err}");
        }
        assert!(!out.exists(), "{name}: wrote {}", out.display());
        assert!(
            !dir.path().join(format!("{name}.parts")).exists(),
            "{name}: wrote parts"
        );
    }
    // Only the sweep files themselves are in the folder.
    let written: Vec<PathBuf> = files_under(dir.path())
        .into_iter()
        .filter(|p| p.extension().is_none_or(|e| e != "toml"))
        .collect();
    assert!(written.is_empty(), "{written:?}");
}
