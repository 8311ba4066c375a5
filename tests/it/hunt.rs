//! `pantosweep hunt` (src/sweep/hunt.rs) against the fixed grid it replaces: the same critical
//! speeds on the default collector at three tolerances, in a tenth of the runs; its file read
//! back with polars; bad ranges and objectives exit 2.

use crate::common;

use common::{pantosweep, scratch};

use pantosweep::engine::cpu::run_linear;
use pantosweep::engine::{Engine, Precision};
use pantosweep::sweep::hunt::{hunt, HuntSpec, Objective};
use pantosweep::sweep::plan::SweepPlan;
use polars::prelude::*;

/// The designs: the default collector at three finger-plate tolerances, 8 s runs.
const SWEEP: &str = r#"
models = ["linear"]
duration = 8.0
skip = 1.0

[[axis]]
key = "track.tolerance"
values = [0.002, 0.003, 0.005]
"#;

#[test]
fn hunt_finds_the_fine_grids_critical_speed_in_a_tenth_of_its_runs() {
    let dir = scratch("grid");
    let file = dir.join("tolerances.toml");
    std::fs::write(&file, SWEEP).unwrap();
    let plan = SweepPlan::from_file(&file).unwrap();
    let spec = HuntSpec {
        min_kmh: 36.0,
        max_kmh: 50.0,
        tolerance_kmh: 0.01,
        objective: Objective::MaxStd,
        collector: None,
    };
    let found = hunt(&plan, &Engine::Cpu, &spec, &|_| {}).unwrap();
    // The grid it replaces: every 0.01 km/h over 36–50 km/h (1 401 speeds per design).
    let grid: Vec<f64> = (0..=1400).map(|i| 36.0 + 0.01 * i as f64).collect();
    for (design, row) in plan.all_instances().unwrap().iter().zip(&found) {
        let params: Vec<_> = grid
            .iter()
            .map(|&v| {
                let mut p = design.model.params().clone();
                p.simulation.speed_kmh = v;
                pantosweep::model::build_in(&p, plan.rails()).unwrap()
            })
            .collect();
        let out = run_linear(&params, Precision::F64, &|_| {});
        let (best, sigma) = grid
            .iter()
            .zip(&out)
            .map(|(v, r)| (*v, r.stats.std_n))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        println!(
            "tolerance {:?}: hunt {:.3} km/h (σ {:.4} N, {} runs, {}); grid {best:.2} km/h (σ {sigma:.4} N, {} runs)",
            design.values,
            row.found.speed_kmh,
            row.result.stats.std_n,
            row.found.runs,
            row.excitation,
            grid.len()
        );
        assert!(
            (row.found.speed_kmh - best).abs() <= 0.02,
            "{:?}: hunt {} vs grid {best}",
            design.values,
            row.found.speed_kmh
        );
        assert!(
            row.result.stats.std_n >= sigma - 1e-9,
            "the hunt's σ is the grid's best or above"
        );
        assert!(
            row.found.runs * 10 <= grid.len() as u64,
            "{} runs",
            row.found.runs
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_hunt_file_has_one_row_per_design_and_bad_options_exit_2() {
    let dir = scratch("cli");
    let file = dir.join("tolerances.toml");
    std::fs::write(&file, SWEEP.replace("duration = 8.0", "duration = 3.0")).unwrap();
    let out = dir.join("hunt.parquet");
    let (file_s, out_s) = (file.to_str().unwrap(), out.to_str().unwrap());
    let run = pantosweep(
        &[
            "hunt",
            file_s,
            "--speed-kmh",
            "36..50",
            "--tolerance",
            "0.05",
            "--engine",
            "cpu",
            "--out",
            out_s,
        ],
        &[],
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    // It prints its designs: the critical speed, σ, F_m − 3σ, the loss and a verdict each.
    let printed = String::from_utf8_lossy(&run.stdout);
    assert!(
        printed.contains("F_m−3σ N") && printed.contains("verdict"),
        "{printed}"
    );
    let verdicts = printed
        .lines()
        .filter(|l| l.ends_with(" pass") || l.ends_with(" fail"))
        .count();
    assert_eq!(verdicts, 3, "one line per design: {printed}");
    let df = ParquetReader::new(std::fs::File::open(&out).unwrap())
        .finish()
        .unwrap();
    println!("{df}");
    assert_eq!(df.height(), 3);
    for column in [
        "track.tolerance",
        "critical_speed_kmh",
        "std_n",
        "runs",
        "excitation",
        "objective",
    ] {
        assert!(df.column(column).is_ok(), "column {column}");
    }
    let speeds = df
        .column("critical_speed_kmh")
        .unwrap()
        .f64()
        .unwrap()
        .clone();
    assert!(speeds
        .into_iter()
        .all(|v| v.is_some_and(|v| (36.0..=50.0).contains(&v))));
    // Each printed design shows the rail's largest uplift at its critical speed, in mm.
    assert!(printed.contains("w max mm"), "{printed}");
    let mut printed_uplift: Vec<String> = printed
        .lines()
        .filter(|l| l.ends_with(" pass") || l.ends_with(" fail"))
        .map(|l| l.split_whitespace().rev().nth(1).unwrap().to_string())
        .collect();
    let mut uplift: Vec<String> = df
        .column("rail_uplift_max_m")
        .unwrap()
        .f64()
        .unwrap()
        .into_iter()
        .map(|w| format!("{:.3}", w.unwrap() * 1e3))
        .collect();
    printed_uplift.sort();
    uplift.sort();
    assert_eq!(printed_uplift, uplift, "{printed}");
    // `report` knows a hunt file.
    let report = pantosweep(&["report", out_s], &[]);
    let text = String::from_utf8_lossy(&report.stdout);
    assert!(report.status.success());
    assert!(text.contains("critical speed over 3 designs"), "{text}");
    let plots = dir.join("plots");
    let drawn = pantosweep(&["report", out_s, "--plot", plots.to_str().unwrap()], &[]);
    assert!(
        drawn.status.success(),
        "{}",
        String::from_utf8_lossy(&drawn.stderr)
    );
    let png = plots.join("critical_speed.png");
    assert!(
        std::fs::read(&png).unwrap().starts_with(b"\x89PNG"),
        "{}",
        png.display()
    );
    // The file is not overwritten.
    let again = pantosweep(
        &["hunt", file_s, "--speed-kmh", "36..50", "--out", out_s],
        &[],
    );
    assert_eq!(again.status.code(), Some(2));

    for (args, word) in [
        (vec!["--speed-kmh", "50..36"], "--speed-kmh"),
        (vec!["--speed-kmh", "fast"], "--speed-kmh"),
        (
            vec!["--speed-kmh", "36..50", "--tolerance", "0"],
            "--tolerance",
        ),
        (
            vec!["--speed-kmh", "36..50", "--objective", "sigma"],
            "--objective",
        ),
    ] {
        let other = dir.join("other.parquet");
        let mut full = vec!["hunt", file_s, "--out", other.to_str().unwrap()];
        full.extend(args.iter().copied());
        let bad = pantosweep(&full, &[]);
        let err = String::from_utf8_lossy(&bad.stderr);
        assert_eq!(bad.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(word), "{args:?}: {err}");
        assert!(!other.exists());
    }
    // A sweep of the speed itself is refused.
    let speed_sweep = dir.join("speeds.toml");
    std::fs::write(
        &speed_sweep,
        "models = [\"linear\"]\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [30.0, 40.0]\n",
    )
    .unwrap();
    let other = dir.join("other.parquet");
    let bad = pantosweep(
        &[
            "hunt",
            speed_sweep.to_str().unwrap(),
            "--speed-kmh",
            "36..50",
            "--out",
            other.to_str().unwrap(),
        ],
        &[],
    );
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(bad.status.code(), Some(2), "{err}");
    assert!(err.contains("simulation.speed_kmh"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_gpu_engine_hunts_the_same_critical_speeds() {
    // f32 on the GPU (every adapter has it): the search sees σ to ~1e-4 relative, so it may take
    // another of two near-equal maxima; the critical speed must agree with the CPU's f32 hunt.
    let Some(gpu) = common::gpu_or_skip() else {
        return;
    };
    let dir = scratch("gpu");
    let file = dir.join("tolerances.toml");
    std::fs::write(&file, SWEEP.replace("duration = 8.0", "duration = 3.0")).unwrap();
    let mut plan = SweepPlan::from_file(&file).unwrap();
    plan.set_precision(Precision::F32);
    let spec = HuntSpec {
        min_kmh: 36.0,
        max_kmh: 50.0,
        tolerance_kmh: 0.01,
        objective: Objective::MaxStd,
        collector: None,
    };
    let on_cpu = hunt(&plan, &Engine::Cpu, &spec, &|_| {}).unwrap();
    let on_gpu = hunt(&plan, &Engine::Gpu(Box::new(gpu)), &spec, &|_| {}).unwrap();
    for (c, g) in on_cpu.iter().zip(&on_gpu) {
        println!(
            "CPU {:.3} km/h σ {:.5} N; GPU {:.3} km/h σ {:.5} N",
            c.found.speed_kmh, c.result.stats.std_n, g.found.speed_kmh, g.result.stats.std_n
        );
        assert!((c.found.speed_kmh - g.found.speed_kmh).abs() <= 0.02);
        assert!((c.result.stats.std_n - g.result.stats.std_n).abs() <= 1e-3 * c.result.stats.std_n);
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The critical speeds and σ of a hunt file, in row order.
fn speeds_and_sigmas(path: &std::path::Path) -> Vec<(f64, f64)> {
    let df = ParquetReader::new(std::fs::File::open(path).unwrap())
        .finish()
        .unwrap();
    let v = df
        .column("critical_speed_kmh")
        .unwrap()
        .f64()
        .unwrap()
        .clone();
    let s = df.column("std_n").unwrap().f64().unwrap().clone();
    v.into_iter()
        .zip(&s)
        .map(|(a, b)| (a.unwrap(), b.unwrap()))
        .collect()
}

/// `hunt FILE` over 36–50 km/h to ±0.05 km/h on the CPU, one design per batch, into `out`.
fn batched_hunt_args(file: &std::path::Path, out: &std::path::Path) -> Vec<String> {
    [
        "hunt",
        file.to_str().unwrap(),
        "--speed-kmh",
        "36..50",
        "--tolerance",
        "0.05",
        "--engine",
        "cpu",
        "--batch",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// Waits until the hunt `child` writing `out` has written its first part, and returns it; fails
/// if the hunt ends first or no part appears within 120 s.
fn first_part_of(child: &mut std::process::Child, out: &std::path::Path) -> std::path::PathBuf {
    let parts = std::path::PathBuf::from(format!("{}.parts", out.display()));
    let first_part = || {
        std::fs::read_dir(&parts)
            .ok()
            .and_then(|mut d| d.next())
            .and_then(|e| {
                let p = e.ok()?.path().join("part-00000.parquet");
                p.exists().then_some(p)
            })
    };
    let started = std::time::Instant::now();
    loop {
        if let Some(p) = first_part() {
            return p;
        }
        assert!(started.elapsed().as_secs() < 120, "no part file appeared");
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the hunt ended before it could be signalled: {status}");
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

#[test]
fn a_killed_hunt_resumes_from_its_complete_batches() {
    let dir = scratch("resume");
    let file = dir.join("tolerances.toml");
    // Long enough runs that the hunt is still on batch 2 or 3 when batch 1's part appears.
    std::fs::write(&file, SWEEP.replace("duration = 8.0", "duration = 20.0")).unwrap();
    let whole = dir.join("whole.parquet");
    let args = |out: &std::path::Path| batched_hunt_args(&file, out);
    let run = crate::common::command()
        .args(args(&whole))
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );

    let out = dir.join("killed.parquet");
    let mut child = crate::common::command()
        .args(args(&out))
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let part = first_part_of(&mut child, &out);
    let parts = std::path::PathBuf::from(format!("{}.parts", out.display()));
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!out.exists(), "a killed hunt leaves no result file");
    assert!(part.exists());

    // Without --resume the leftover parts are an error, not silently redone or mixed in.
    let refused = pantosweep(
        &args(&out).iter().map(String::as_str).collect::<Vec<_>>(),
        &[],
    );
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--resume"));

    let mut resume = args(&out);
    resume.push("--resume".into());
    let resumed = pantosweep(&resume.iter().map(String::as_str).collect::<Vec<_>>(), &[]);
    let err = String::from_utf8_lossy(&resumed.stderr);
    assert!(resumed.status.success(), "{err}");
    println!("{err}");
    assert!(err.contains("batches resumed"), "{err}");
    assert!(
        !err.contains("0 of 3 batches resumed"),
        "batch 1 must be kept: {err}"
    );
    assert_eq!(speeds_and_sigmas(&out), speeds_and_sigmas(&whole));
    assert!(!parts.exists(), "the parts are removed after the merge");
    std::fs::remove_dir_all(&dir).ok();
}

/// Ctrl-C stops a hunt as SIGTERM does: after the batch in progress, exit status 130, the
/// `--resume` hint, no result file; `--resume` then finishes it.
#[test]
fn ctrl_c_stops_a_hunt_after_its_batch_and_resume_finishes() {
    let dir = scratch("hunt-sigint");
    let file = dir.join("tolerances.toml");
    std::fs::write(&file, SWEEP.replace("duration = 8.0", "duration = 30.0")).unwrap();
    let out = dir.join("h.parquet");
    let args = batched_hunt_args(&file, &out);
    let mut child = crate::common::command()
        .args(&args)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    first_part_of(&mut child, &out);
    let sent = std::process::Command::new("kill")
        .args(["-INT".to_string(), child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let output = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&output.stderr);
    // Signalled after its first batch of many (three designs, one per batch, several rounds).
    assert_eq!(output.status.code(), Some(130), "{err}");
    assert!(
        err.contains("Ctrl-C (SIGINT)") && err.contains("--resume"),
        "{err}"
    );
    assert!(!out.exists(), "a stopped hunt writes no result file");
    let mut resume = args.clone();
    resume.push("--resume".into());
    let resumed = pantosweep(&resume.iter().map(String::as_str).collect::<Vec<_>>(), &[]);
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    assert_eq!(speeds_and_sigmas(&out).len(), 3);
    std::fs::remove_dir_all(&dir).ok();
}

/// The hunt's table lines up under its header, and its map frames the designs that fail in red
/// (here the stiff rails, which lose contact at their critical speed) and no others.
#[test]
fn the_hunt_map_marks_the_designs_that_fail() {
    let dir = scratch("hunt-marks");
    let file = dir.join("designs.toml");
    std::fs::write(
        &file,
        "models = [\"linear\"]\nduration = 4.0\nskip = 1.0\n\
         [[axis]]\nkey = \"catenary.k_max\"\nvalues = [121000.0, 201000.0]\n\
         [[axis]]\nkey = \"track.tolerance\"\nvalues = [0.002, 0.006]\n",
    )
    .unwrap();
    let out = dir.join("h.parquet");
    let run = pantosweep(
        &[
            "hunt",
            file.to_str().unwrap(),
            "--speed-kmh",
            "30..60",
            "--tolerance",
            "0.1",
            "--engine",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let header = stdout
        .lines()
        .find(|l| l.contains("V* km/h"))
        .expect("a table header");
    let rows: Vec<&str> = stdout
        .lines()
        .filter(|l| l.ends_with("pass") || l.ends_with("fail"))
        .collect();
    assert_eq!(rows.len(), 4, "{stdout}");
    assert!(rows.iter().any(|l| l.ends_with("fail")) && rows.iter().any(|l| l.ends_with("pass")));
    // Fixed-width columns: each line as long as the header, less "verdict" against "pass".
    for l in &rows {
        assert_eq!(
            l.chars().count() + 3,
            header.chars().count(),
            "\n{header}\n{l}"
        );
    }
    let plots = dir.join("plots");
    let report = pantosweep(
        &[
            "report",
            out.to_str().unwrap(),
            "--plot",
            plots.to_str().unwrap(),
        ],
        &[],
    );
    assert!(report.status.success());
    let red = crate::surface::pixels_near(&plots.join("critical_speed_heatmap.png"), [255, 0, 0]);
    // Two framed cells of about 370 × 260 pixels, 3 pixels wide: about 7 500 red pixels; all
    // four framed would be about 15 000.
    assert!((2000..11_000).contains(&red), "{red} red pixels");
    std::fs::remove_dir_all(&dir).ok();
}
