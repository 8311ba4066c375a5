//! Hardening of the surface: each test failed before its fix (wrong numbers, panics, lost
//! output), and keeps it fixed.

use crate::common;

use common::{pantosweep, scratch};
use pantosweep::output::parquet::{meta, read_file};
use pantosweep::sweep::plan::SweepPlan;
use pantosweep::sweep::run::run_instances;
use std::path::{Path, PathBuf};

/// `dir/name` holding `text`.
fn file(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// A linear sweep of 0.2 s runs over `speeds` (km/h), as `dir/tiny.toml`.
fn tiny_sweep(dir: &Path, speeds: &str) -> PathBuf {
    file(
        dir,
        "tiny.toml",
        &format!(
            "models = [\"linear\"]\nduration = 0.2\nskip = 0.05\n\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [{speeds}]\n"
        ),
    )
}

/// The one `plan=` folder of a sharded run's `r.parts`.
fn plan_dir(dir: &Path) -> PathBuf {
    std::fs::read_dir(dir.join("r.parts"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path()
}

#[test]
fn nonlinear_rows_carry_the_modes_of_their_own_frame() {
    // A heavier upper frame: the nonlinear model's linearisation changes, the linear model's
    // pantograph.* keys do not. Before the fix both rows carried the linear model's modes.
    let dir = scratch("modes");
    let sweep = file(
        &dir,
        "frame.toml",
        "models = [\"linear\", \"nonlinear\"]\nduration = 0.2\nskip = 0.05\n\n[set]\n\"frame.mass_upper\" = 9.0\n",
    );
    let plan = SweepPlan::from_file(&sweep).unwrap();
    let inst = plan.all_instances().unwrap();
    let rows = run_instances(&plan, &pantosweep::engine::Engine::Cpu, &inst, &|_| {}).unwrap();
    let (linear, nonlinear) = (&rows[0].summary, &rows[1].summary);
    assert_eq!(
        (linear.model.as_str(), nonlinear.model.as_str()),
        ("linear", "nonlinear")
    );
    let p = &plan.all_instances().unwrap()[0].model;
    let frame = pantosweep::integrate::nonlinear::NonlinearModel::new(p).unwrap();
    let want =
        pantosweep::model::modes::collector_modes_hz(&frame.linearized_params(p), p.catenary().k0);
    println!(
        "linear {:?} Hz, nonlinear {:?} Hz",
        linear.modes_hz, nonlinear.modes_hz
    );
    assert_eq!(linear.modes_hz, p.modes_hz());
    assert_eq!(nonlinear.modes_hz, want);
    assert!((nonlinear.modes_hz[0] - linear.modes_hz[0]).abs() > 0.01 * linear.modes_hz[0]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_unknown_simd_level_is_an_error_naming_the_variable() {
    let out = pantosweep(
        &[
            "simulate",
            "--set",
            "simulation.duration=0.1",
            "--set",
            "simulation.skip=0",
        ],
        &[("PANTOSWEEP_CPU_SIMD", "avx9")],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("PANTOSWEEP_CPU_SIMD") && err.contains("avx9"),
        "{err}"
    );
    let ok = pantosweep(
        &[
            "simulate",
            "--set",
            "simulation.duration=0.1",
            "--set",
            "simulation.skip=0",
        ],
        &[("PANTOSWEEP_CPU_SIMD", "portable")],
    );
    assert!(ok.status.success());
}

#[test]
fn a_non_ascii_plan_hash_in_a_file_does_not_panic_report_or_merge() {
    // "€" is 3 bytes: byte 8 falls inside a character, where slicing [..8] panicked.
    let dir = scratch("hash");
    let sweep = tiny_sweep(&dir, "30.0, 40.0");
    let good = dir.join("good.parquet");
    common::run_sweep_ok(&sweep, &good, &[]);
    let mut table = read_file(&good).unwrap();
    table
        .metadata
        .insert(meta::PLAN_HASH.to_string(), "€€€€€€€€€€".into());
    let parts = dir.join("parts");
    std::fs::create_dir_all(&parts).unwrap();
    let odd = parts.join("odd.parquet");
    table.write(&odd).unwrap();
    let report = pantosweep(&["report", odd.to_str().unwrap()], &[]);
    assert!(
        report.status.success(),
        "{}",
        String::from_utf8_lossy(&report.stderr)
    );
    assert!(String::from_utf8_lossy(&report.stdout).contains("plan €€€€€€€€ "));
    let merged = dir.join("merged.parquet");
    let merge = common::merge(&parts, &merged, &[]);
    let code = merge.status.code();
    assert!(
        code == Some(0) || code == Some(2),
        "merge must not panic: {code:?} {}",
        String::from_utf8_lossy(&merge.stderr)
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn resume_and_merge_refuse_parts_of_another_build_unless_allowed() {
    let dir = scratch("builds");
    let sweep = tiny_sweep(&dir, "30.0, 35.0, 40.0, 45.0");
    let out = dir.join("r.parquet");
    let run = |extra: &[&str]| common::run_sweep(&sweep, &out, extra);
    assert!(run(&["--shard", "0/2"]).status.success());
    // Make shard 0's part look written by another build.
    let plan_dir = plan_dir(&dir);
    let shard0 = plan_dir.join("shard=0-of-2");
    let part = pantosweep::output::store::part_files(&shard0).unwrap()[0].clone();
    let mut t = read_file(&part).unwrap();
    t.metadata
        .insert(meta::GIT_REVISION.to_string(), "0000deadbeef".into());
    t.write(&part).unwrap();

    let refused = run(&["--shard", "0/2", "--resume"]);
    let err = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{err}");
    assert!(
        err.contains("0000deadbeef") && err.contains("--allow-mixed-builds"),
        "{err}"
    );
    assert!(run(&["--shard", "0/2", "--resume", "--allow-mixed-builds"])
        .status
        .success());
    assert!(run(&["--shard", "1/2"]).status.success());

    let merged = dir.join("merged.parquet");
    let merge = |extra: &[&str]| common::merge(&plan_dir, &merged, extra);
    let refused = merge(&[]);
    assert_eq!(
        refused.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&refused.stderr)
    );
    assert!(!merged.exists());
    let ok = merge(&["--allow-mixed-builds"]);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let revisions = read_file(&merged)
        .unwrap()
        .meta(meta::GIT_REVISION)
        .to_string();
    println!("merged file's builds: {revisions}");
    assert!(
        revisions.contains("0000deadbeef") && revisions.contains(','),
        "{revisions}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn temporary_names_carry_host_pid_and_a_random_tag() {
    // PID-only names (`.NAME.tmp-PID`) collided across the nodes of a shared file system.
    use pantosweep::output::{temporary_path, Writer};
    let tmp = temporary_path(Path::new("/x/part-00001.parquet"));
    let name = tmp.file_name().unwrap().to_string_lossy().into_owned();
    let me = Writer::this_process();
    assert_eq!(Writer::of_temporary(&name), Some(me.clone()), "{name}");
    assert!(name.starts_with(".part-00001.parquet.tmp-"), "{name}");
    assert!(!me.is_gone());
    // Another process that used this PID before (another tag) is gone; another host may live.
    assert!(Writer {
        tag: me.tag ^ 1,
        ..me.clone()
    }
    .is_gone());
    assert!(!Writer {
        host: "othernode".into(),
        ..me
    }
    .is_gone());
}

#[test]
fn merge_checks_the_plans_instance_ids_not_only_the_row_count() {
    // Shard 1 of 2 with instance 3's row relabelled 7: as many rows as the plan has, no
    // duplicate, but instance 3 missing and 7 foreign. Before, the count check passed it.
    let dir = scratch("ids");
    let sweep = tiny_sweep(&dir, "30.0, 35.0, 40.0, 45.0");
    let out = dir.join("r.parquet");
    for shard in ["0/2", "1/2"] {
        common::run_sweep_ok(&sweep, &out, &["--shard", shard]);
    }
    let plan_dir = plan_dir(&dir);
    let shard1 = plan_dir.join("shard=1-of-2");
    let part = pantosweep::output::store::part_files(&shard1).unwrap()[0].clone();
    let mut t = read_file(&part).unwrap();
    let row = t.rows.iter_mut().find(|r| r.instance_id == 3).unwrap();
    row.instance_id = 7;
    t.write(&part).unwrap();
    let merged = dir.join("merged.parquet");
    let merge = common::merge(&plan_dir, &merged, &[]);
    let err = String::from_utf8_lossy(&merge.stderr);
    assert_eq!(merge.status.code(), Some(2), "{err}");
    assert!(err.contains("instance 7"), "{err}");
    assert!(!merged.exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_statistics_window_with_no_step_is_refused_when_the_plan_is_built() {
    // skip ≥ duration, and a window in spans that opens after the run ends: both name the key
    // (exit 2, no output), instead of mean = F_s, σ = 0, max = −∞ passing the EN 50367 checks.
    // model::build refuses both; this test keeps it so.
    let dir = scratch("window");
    for (body, key) in [
        ("duration = 1.0\nskip = 1.0\n", "simulation.skip"),
        (
            "duration = 1.0\nskip = 0.0\n\n[set]\n\"simulation.skip_spans\" = 100\n",
            "simulation.duration",
        ),
    ] {
        let sweep = file(&dir, "w.toml", &format!("models = [\"linear\"]\n{body}"));
        let out = dir.join("w.parquet");
        let run = common::run_sweep(&sweep, &out, &[]);
        let err = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{err}");
        assert!(err.contains(key), "{key}: {err}");
        assert!(!out.exists());
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_time_series_is_streamed_in_row_groups_and_equals_the_run() {
    // Before, `--timeseries` collected (steps + 1) samples in memory and wrote them at the end
    // (one row group here); now it streams 65 536-sample row groups as the run goes.
    use polars::prelude::*;
    let dir = scratch("series");
    let parquet = dir.join("s.parquet");
    let csv = dir.join("s.csv");
    let common = [
        "simulate",
        "--set",
        "simulation.duration=15",
        "--timeseries",
    ];
    for path in [&parquet, &csv] {
        let mut args = common.to_vec();
        args.push(path.to_str().unwrap());
        let run = pantosweep(&args, &[]);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
    }
    let mut reader = ParquetReader::new(std::fs::File::open(&parquet).unwrap());
    let groups = reader.get_metadata().unwrap().row_groups.len();
    let df = reader.finish().unwrap();
    println!("{} samples in {groups} row groups", df.height());
    assert_eq!(df.height(), 150_001);
    assert_eq!(
        groups,
        150_001usize.div_ceil(pantosweep::output::timeseries::ROWS_PER_GROUP)
    );
    // The same samples as the in-memory recorder, bit for bit, and as the CSV.
    let mut b = pantosweep::params::ParamsBuilder::defaults();
    b.set_assignment("simulation.duration=15", "test").unwrap();
    let p = pantosweep::model::validated(&b).unwrap();
    let (_, samples) = pantosweep::engine::cpu::run_single(&p, true);
    let force = df.column("contact_force_n").unwrap().f64().unwrap().clone();
    assert_eq!(samples.len(), force.len());
    assert!(samples
        .iter()
        .zip(force.into_iter())
        .all(|(s, f)| Some(s.contact_force) == f));
    // x_m is the contact point's x = n V Δt (the default 40 km/h, Δt 1e-4 s): 600 m at the end.
    let t = df.column("t_s").unwrap().f64().unwrap().clone();
    let x = df.column("x_m").unwrap().f64().unwrap().clone();
    for (t, x) in t.into_iter().zip(&x) {
        let (t, x) = (t.unwrap(), x.unwrap());
        assert!(
            (x - t * 40.0 / 3.6).abs() <= 1e-9 * (1.0 + x),
            "x {x} m at t {t} s"
        );
    }
    assert!((x.get(150_000).unwrap() - 15.0 * 40.0 / 3.6).abs() < 1e-9);
    // The Parquet series carries its provenance: the speed, the model, Δt, the build and the
    // whole parameter set, which reads back as the run's parameters.
    use pantosweep::output::parquet::{meta, read_metadata};
    let md = read_metadata(&parquet).unwrap();
    assert_eq!(md.get(meta::SPEED_KMH).map(String::as_str), Some("40"));
    assert_eq!(md.get(meta::MODEL).map(String::as_str), Some("linear"));
    assert_eq!(md.get(meta::DT).map(String::as_str), Some("0.0001"));
    assert_eq!(
        md.get(meta::VERSION).map(String::as_str),
        Some(env!("CARGO_PKG_VERSION"))
    );
    assert!(md.get(meta::GIT_REVISION).is_some_and(|r| !r.is_empty()));
    let params: toml::Table = toml::from_str(&md[meta::PARAMS]).unwrap();
    assert_eq!(
        params["simulation"]["duration"].as_float(),
        Some(15.0),
        "{params}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().count(), 150_002);
    assert_eq!(
        text.lines().next(),
        Some("t_s,x_m,z_head_m,z_frame_m,contact_force_n,rail_uplift_m")
    );
    // A series that cannot be written leaves nothing and names the path.
    let bad = dir.join("missing-folder").join("s.parquet");
    let mut args = common.to_vec();
    args.push(bad.to_str().unwrap());
    let run = pantosweep(&args, &[]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("missing-folder"));
    std::fs::remove_dir_all(&dir).ok();
}

/// The metadata value `key` of the result file `path`.
fn metadata(path: &Path, key: &str) -> String {
    read_file(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .metadata
        .get(key)
        .cloned()
        .unwrap_or_default()
}

#[test]
fn the_git_revision_is_the_builds_not_the_working_directorys() {
    // Run where no repository can be found (GIT_DIR points nowhere, cwd outside the checkout):
    // a run-time lookup says `unknown`; the build's revision is still the checkout's HEAD.
    let head = std::process::Command::new("git")
        .args(["-C", env!("CARGO_MANIFEST_DIR"), "rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    let Some(head) = head else {
        eprintln!("SKIPPED: the source tree is not a git checkout");
        return;
    };
    let dir = scratch("revision");
    let sweep = tiny_sweep(&dir, "30.0");
    let out = dir.join("r.parquet");
    let run = crate::common::command()
        .args(["run", sweep.to_str().unwrap(), "--engine", "cpu", "--out"])
        .arg(&out)
        .current_dir(&dir)
        .env("GIT_DIR", dir.join("no-such-repository"))
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let revision = metadata(&out, meta::GIT_REVISION);
    assert!(
        revision == head || revision == format!("{head}+dirty"),
        "{revision} is not the build's HEAD {head}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A sweep of `n` speeds in parts of `chunk` instances, each `duration` s long.
fn parted_sweep(dir: &Path, n: usize, chunk: usize, duration: f64) -> PathBuf {
    let speeds: Vec<String> = (0..n).map(|i| format!("{}.0", 20 + i)).collect();
    file(
        dir,
        "parted.toml",
        &format!(
            "models = [\"linear\", \"nonlinear\"]\nduration = {duration}\nskip = 0.0\nchunk_size = {chunk}\n\
             [[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [{}]\n",
            speeds.join(", ")
        ),
    )
}

#[test]
fn a_shard_folder_another_run_holds_is_refused_naming_the_holder() {
    let dir = scratch("lock");
    let sweep = parted_sweep(&dir, 4, 2, 0.1);
    let out = dir.join("r.parquet");
    let run = |extra: &[&str]| {
        let mut a = vec!["--shard", "0/2"];
        a.extend_from_slice(extra);
        common::run_sweep(&sweep, &out, &a)
    };
    assert!(run(&[]).status.success());
    let shard = plan_dir(&dir).join("shard=0-of-2");
    // Another process holds the shard: here, this test, as a second run would.
    let lock_path = shard.join(pantosweep::output::store::LOCK_FILE);
    let mut lock = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&lock_path)
        .expect("the run leaves its lock file");
    lock.try_lock().expect("the finished run released it");
    use std::io::Write;
    lock.set_len(0).unwrap();
    lock.write_all(b"host elsewhere, pid 4242, since unix time 0")
        .unwrap();
    let refused = run(&["--resume"]);
    let err = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{err}");
    assert!(
        err.contains("another run is writing this shard") && err.contains("pid 4242"),
        "{err}"
    );
    drop(lock);
    let resumed = run(&["--resume"]);
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sigterm_stops_after_the_current_part_with_143_and_resume_finishes() {
    stops_after_the_current_part("TERM", 143, "SIGTERM");
}

#[test]
fn ctrl_c_stops_after_the_current_part_with_130_and_resume_finishes() {
    stops_after_the_current_part("INT", 130, "Ctrl-C (SIGINT)");
}

/// `run` signalled with `signal` (a `kill -SIGNAL` name) exits `code`, naming the signal as
/// `said`, keeps its whole parts and finishes with `--resume`.
fn stops_after_the_current_part(signal: &str, code: i32, said: &str) {
    let dir = scratch(&format!("sig{signal}"));
    // 40 instances × 2 models in parts of 2 instances, the nonlinear model 3 s each: the run
    // takes seconds, a part well under one, so that the signal lands with most parts to go.
    let sweep = parted_sweep(&dir, 40, 2, 3.0);
    let out = dir.join("r.parquet");
    let mut child = crate::common::command()
        .args(["run", sweep.to_str().unwrap(), "--engine", "cpu", "--out"])
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let parts =
        || pantosweep::output::store::part_files(&dir.join("r.parts")).map_or(0, |p| p.len());
    let started = std::time::Instant::now();
    while parts() == 0 {
        assert!(started.elapsed().as_secs() < 120, "no part written");
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended before SIG{signal}: {status}");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // While the run is live, its shard folder is locked.
    let lock = pantosweep::output::store::part_files(&dir.join("r.parts")).unwrap()[0]
        .parent()
        .unwrap()
        .join(pantosweep::output::store::LOCK_FILE);
    let held = std::fs::File::open(&lock).unwrap();
    assert!(
        matches!(held.try_lock(), Err(std::fs::TryLockError::WouldBlock)),
        "a live run holds {}",
        lock.display()
    );
    drop(held);
    let seen = parts();
    let kill = std::process::Command::new("kill")
        .args([format!("-{signal}"), child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let output = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(code), "{err}");
    assert!(err.contains("--resume") && err.contains(said), "{err}");
    let kept = parts();
    assert!(
        (seen..20).contains(&kept),
        "{kept} of 20 parts ({seen} when signalled)"
    );
    // It stopped between parts: the part in progress was finished, not abandoned.
    let mut stack = vec![dir.join("r.parts")];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            assert!(!name.contains(".tmp-"), "a temporary is left: {name}");
            if e.path().is_dir() {
                stack.push(e.path());
            }
        }
    }
    assert!(!out.exists(), "no merged file from a stopped run");
    // Every kept part is complete (they are renamed into place whole).
    for p in pantosweep::output::store::part_files(&dir.join("r.parts")).unwrap() {
        read_file(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    }
    common::run_sweep_ok(&sweep, &out, &["--resume"]);
    assert_eq!(read_file(&out).unwrap().rows.len(), 80);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_nan_state_is_a_nan_force_not_a_loss_of_contact() {
    use pantosweep::model::catenary::{contact_force, penalty_contact, positive_part};
    use pantosweep::stats::Block;
    assert!(positive_part(f64::NAN).is_nan());
    assert_eq!(positive_part(-1.0f64), 0.0);
    assert_eq!(positive_part(2.0f32), 2.0);
    assert!(contact_force(1.2e5f64, f64::NAN).is_nan());
    let c = penalty_contact(1.2e5f64, 0.1, 5e-4, 60.0, f64::NAN, 0.0);
    assert!(c.force.is_nan(), "{:?}", c.force);
    // Folded into a statistics block, it makes the chunk diverged.
    let mut b = Block::<f64>::empty();
    b.fold(
        (0.0, c.force),
        0.0,
        1.0,
        60.0,
        (c.deflection, f64::NEG_INFINITY),
    );
    assert!(b.diverged());
}

/// A tmpfs mounted at a fresh folder, unmounted when dropped (on a failing test too).
struct Tmpfs {
    dir: std::path::PathBuf,
}

impl Tmpfs {
    /// Mounts a tmpfs of `bytes` (root only), or `None` where mounting is not permitted.
    fn mount(name: &str, bytes: u64) -> Option<Tmpfs> {
        let dir =
            std::env::temp_dir().join(format!("pantosweep-tmpfs-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ok = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={bytes}"), "tmpfs"])
            .arg(&dir)
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if ok {
            Some(Tmpfs { dir })
        } else {
            let _ = std::fs::remove_dir(&dir);
            None
        }
    }

    /// Grows (or shrinks) it to `bytes`, keeping its files.
    fn resize(&self, bytes: u64) {
        let s = std::process::Command::new("mount")
            .args(["-o", &format!("remount,size={bytes}")])
            .arg(&self.dir)
            .status()
            .unwrap();
        assert!(s.success(), "remount {}", self.dir.display());
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount").arg(&self.dir).status();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

#[test]
fn a_full_disk_keeps_the_complete_parts_and_resume_finishes() {
    // A real full disk: a tmpfs sized for a few parts. Where mounting needs a root the test
    // does not have, it skips, unless PANTOSWEEP_REQUIRE_TMPFS=1 (CI, as root) makes that fail.
    let dir = scratch("full-disk");
    let sweep = parted_sweep(&dir, 24, 2, 0.2);
    // One part's size, from a run elsewhere.
    let sharded = dir.join("probe-parts");
    common::run_sweep_ok(&sweep, &sharded, &[]);
    let part_bytes = pantosweep::output::store::part_files(&sharded).unwrap()[0]
        .metadata()
        .unwrap()
        .len();
    let Some(disk) = Tmpfs::mount("full", 4 * part_bytes.max(4096)) else {
        assert!(
            std::env::var_os("PANTOSWEEP_REQUIRE_TMPFS").is_none(),
            "PANTOSWEEP_REQUIRE_TMPFS is set but a tmpfs cannot be mounted"
        );
        eprintln!("SKIPPED: cannot mount a tmpfs (not root)");
        return;
    };
    let target = disk.dir.join("r.parquet");
    let full = common::run_sweep(&sweep, &target, &[]);
    let err = String::from_utf8_lossy(&full.stderr);
    eprintln!("the full disk's message: {err}");
    assert_eq!(full.status.code(), Some(1), "{err}");
    assert!(
        err.contains(disk.dir.to_str().unwrap()) && err.to_lowercase().contains("space"),
        "the message names the path and the cause: {err}"
    );
    assert_eq!(
        err.trim().lines().filter(|l| l.contains("error")).count(),
        1,
        "{err}"
    );
    // The parts written are complete; no temporary or merged file is left.
    let parts = pantosweep::output::store::part_files(&disk.dir).unwrap();
    assert!(
        !parts.is_empty() && parts.len() < 12,
        "{} of 12 parts",
        parts.len()
    );
    for p in &parts {
        read_file(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    }
    let mut stack = vec![disk.dir.clone()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            assert!(!name.contains(".tmp-"), "a temporary is left: {name}");
            if e.path().is_dir() {
                stack.push(e.path());
            }
        }
    }
    assert!(!target.exists());
    // With room again, --resume finishes from the kept parts.
    disk.resize(64 << 20);
    let err = common::run_sweep_ok(&sweep, &target, &["--resume"]);
    assert!(err.contains(&format!("{} resumed", parts.len())), "{err}");
    assert_eq!(read_file(&target).unwrap().rows.len(), 48);
    let _ = std::fs::remove_dir_all(&dir);
}
