//! The results store on its own (no plan, no engine): what `--resume` keeps and refuses, that a
//! part is written without touching another process's temporary, the merge at `finish`, and
//! which of its errors are the user's.

use pantosweep::output::parquet::{meta, read_file, ResultRow};
use pantosweep::output::store::{self, Layout, ShardId, Store, StoreSpec};
use pantosweep::output::summary::RunSummary;
use pantosweep::output::OutputError;
use pantosweep::record::SweptValue;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Two plan hashes that share the 8 digits of the folder name.
const HASH_A: &str = "abcdef0111111111111111111111111111111111111111111111111111111111";
const HASH_B: &str = "abcdef0122222222222222222222222222222222222222222222222222222222";

/// A row of instance `id` at `speed` km/h, with a mean force that tells rows apart.
fn row(id: u64, speed: f64) -> ResultRow {
    ResultRow {
        instance_id: id,
        values: vec![SweptValue::Float(speed)],
        summary: RunSummary {
            model: "linear".into(),
            speed_kmh: speed,
            collector: 0,
            status: "ok".into(),
            samples: 100,
            mean_n: 70.0 + id as f64,
            std_n: 5.0,
            max_n: 90.0,
            max_at_m: 12.5,
            min_n: 55.0,
            upper_extreme_n: 85.0 + id as f64,
            lower_extreme_n: 55.0 + id as f64,
            contact_loss_pct: 0.0,
            contact_losses: 0,
            rail_uplift_max_m: 1.2e-3,
            rail_uplift_min_m: 0.4e-3,
            support_uplift_max_m: Some(0.8e-3),
            std_check_ok: true,
            min_check_ok: true,
            peaks_hz: vec![1.5, 3.0],
            peak_amplitudes_n: vec![2.0, 1.0],
            modes_hz: vec![2.1, 13.5],
        },
    }
}

/// Shard `index`/`count` of a plan of `instances` instances (one linear model), chunks of 2.
fn spec(hash: &str, index: u64, count: u64, instances: u64) -> StoreSpec {
    let mine = (0..instances).filter(|i| i % count == index).count();
    let chunk_size = 2;
    StoreSpec {
        plan_hash: hash.to_string(),
        shard: ShardId { index, count },
        chunk_size,
        chunk_rows: (0..mine.div_ceil(chunk_size))
            .map(|c| chunk_size.min(mine - c * chunk_size))
            .collect(),
        axes: vec!["simulation.speed_kmh".into()],
        allow_mixed_builds: false,
        metadata: BTreeMap::from([
            (meta::MODELS.to_string(), r#"["linear"]"#.to_string()),
            (meta::INSTANCES.to_string(), instances.to_string()),
            (meta::ENGINE.to_string(), "cpu".to_string()),
            (meta::ADAPTER.to_string(), "none".to_string()),
        ]),
    }
}

/// The rows of chunk `chunk` of shard `index`/`count` (chunks of 2).
fn chunk(index: u64, count: u64, instances: u64, chunk: usize) -> Vec<ResultRow> {
    (0..instances)
        .filter(|i| i % count == index)
        .skip(2 * chunk)
        .take(2)
        .map(|i| row(i, 20.0 + 10.0 * i as f64))
        .collect()
}

fn err_text(e: OutputError) -> String {
    e.to_string()
}

fn hidden_files(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            let name = p.file_name().unwrap().to_string_lossy();
            name.starts_with('.') && name != pantosweep::output::store::LOCK_FILE
        })
        .collect();
    out.sort();
    out
}

#[test]
fn resume_keeps_complete_parts_and_refuses_another_plans_part_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let layout = Layout::for_out(&dir.path().join("ds"));
    // 5 instances in chunks of 2: chunks of 2, 2 and 1 rows. A run writes chunk 0, then dies.
    let mut first = Store::open(&layout, spec(HASH_A, 0, 1, 5), false).unwrap();
    assert_eq!(first.chunks(), 3);
    assert!(!(0..3).any(|c| first.is_done(c)));
    first.write_part(0, chunk(0, 1, 5, 0)).unwrap();
    assert!(first.is_done(0) && !first.is_done(1));
    let part0 = first.part_path(0);
    assert_eq!(
        part0,
        dir.path()
            .join("ds/plan=abcdef01/shard=0-of-1/part-00000.parquet")
    );
    drop(first);

    // Without --resume the parts are not overwritten.
    let e = err_text(Store::open(&layout, spec(HASH_A, 0, 1, 5), false).unwrap_err());
    assert!(e.contains("shard=0-of-1") && e.contains("--resume"), "{e}");
    assert_eq!(read_file(&part0).unwrap().rows, chunk(0, 1, 5, 0));

    // With it, chunk 0 is done and the others are not.
    let resumed = Store::open(&layout, spec(HASH_A, 0, 1, 5), true).unwrap();
    assert_eq!(
        (0..3).map(|c| resumed.is_done(c)).collect::<Vec<_>>(),
        [true, false, false]
    );
    let out = resumed.finish().unwrap();
    assert_eq!((out.parts_written, out.parts_skipped), (0, 1));
    assert_eq!(out.merged, None, "folder mode merges nothing");

    // Another plan whose hash shares the folder's 8 digits: its resume refuses the part.
    let e = err_text(Store::open(&layout, spec(HASH_B, 0, 1, 5), true).unwrap_err());
    assert!(e.starts_with(&part0.display().to_string()), "{e}");
    assert!(
        e.contains(&format!("{} is {HASH_A}", meta::PLAN_HASH)) && e.contains(HASH_B),
        "{e}"
    );

    // A part under another chunk's name is refused; so is one whose metadata fits the chunk
    // but whose rows do not (chunk 2 holds 1 row, not 2).
    let part2 = part0.with_file_name("part-00002.parquet");
    std::fs::copy(&part0, &part2).unwrap();
    let e = err_text(Store::open(&layout, spec(HASH_A, 0, 1, 5), true).unwrap_err());
    assert!(e.starts_with(&part2.display().to_string()), "{e}");
    assert!(
        e.contains(&format!("{} is 0, this run writes 2", meta::CHUNK)),
        "{e}"
    );
    let mut table = read_file(&part0).unwrap();
    table.metadata.insert(meta::CHUNK.into(), "2".into());
    table.write(&part2).unwrap();
    let e = err_text(Store::open(&layout, spec(HASH_A, 0, 1, 5), true).unwrap_err());
    assert!(e.contains("has 2 rows, this chunk has 1"), "{e}");
}

#[test]
fn a_part_is_written_without_touching_another_writers_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let layout = Layout::for_out(&dir.path().join("ds"));
    let shard_dir = layout.shard_dir(HASH_A, ShardId { index: 1, count: 2 });
    // A killed run of this host left a temporary (its PID runs no more), and an older build
    // one hours ago: opening the store removes both. A live writer's on another node stays.
    std::fs::create_dir_all(&shard_dir).unwrap();
    let host = pantosweep::output::Writer::this_process().host;
    let stale = shard_dir.join(format!(".part-00000.parquet.tmp-{host}-4000000-0"));
    std::fs::write(&stale, b"half a part").unwrap();
    let aged = shard_dir.join(".part-00002.parquet.tmp-12345");
    std::fs::write(&aged, b"old").unwrap();
    std::fs::File::options()
        .write(true)
        .open(&aged)
        .unwrap()
        .set_modified(std::time::SystemTime::now() - std::time::Duration::from_secs(7 * 3600))
        .unwrap();
    let elsewhere = shard_dir.join(".part-00003.parquet.tmp-othernode-4000000-0");
    std::fs::write(&elsewhere, b"theirs").unwrap();
    let mut store = Store::open(&layout, spec(HASH_A, 1, 2, 7), false).unwrap();
    assert!(!stale.exists(), "the stale temporary is still there");
    assert!(!aged.exists(), "the aged temporary is still there");
    assert!(
        elsewhere.exists(),
        "another node's live writer lost its temporary"
    );
    std::fs::remove_file(&elsewhere).unwrap();

    // Another process (another PID) is writing part 1 right now: its temporary stays.
    let theirs = shard_dir.join(format!(
        ".part-00001.parquet.tmp-{}",
        std::process::id() + 1
    ));
    std::fs::write(&theirs, b"their bytes").unwrap();
    store.write_part(1, chunk(1, 2, 7, 1)).unwrap();
    assert_eq!(std::fs::read(&theirs).unwrap(), b"their bytes");
    assert_eq!(hidden_files(&shard_dir), std::slice::from_ref(&theirs));
    let part = read_file(&store.part_path(1)).unwrap();
    // Shard 1 of 2 of 7 instances owns 1, 3, 5: chunk 1 is instance 5 alone.
    assert_eq!(
        part.rows.iter().map(|r| r.instance_id).collect::<Vec<_>>(),
        [5]
    );
    assert_eq!(part.meta(meta::SHARD), "1/2");
    assert_eq!(part.meta(meta::CHUNK), "1");
    assert_eq!(part.meta(meta::CHUNK_SIZE), "2");
    assert_eq!(part.meta(meta::PLAN_HASH), HASH_A);
}

#[test]
fn an_unsharded_parquet_run_merges_at_finish_and_resume_then_has_nothing_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("res/ds.parquet");
    let layout = Layout::for_out(&out);
    let mut store = Store::open(&layout, spec(HASH_A, 0, 1, 3), false).unwrap();
    // Chunks written out of order: the merged file is sorted by instance.
    store.write_part(1, chunk(0, 1, 3, 1)).unwrap();
    store.write_part(0, chunk(0, 1, 3, 0)).unwrap();
    let done = store.finish().unwrap();
    assert_eq!(done.merged.as_deref(), Some(out.as_path()));
    assert_eq!((done.parts_written, done.already_complete), (2, false));
    assert!(!dir.path().join("res/ds.parts").exists(), "parts left");
    let merged = read_file(&out).unwrap();
    assert_eq!(
        merged.rows,
        (0..3)
            .map(|i| row(i, 20.0 + 10.0 * i as f64))
            .collect::<Vec<_>>()
    );
    assert_eq!(merged.meta(meta::SHARD), "merged");
    assert!(!merged.metadata.contains_key(meta::CHUNK));

    let e = err_text(Store::open(&layout, spec(HASH_A, 0, 1, 3), false).unwrap_err());
    assert!(
        e.contains("ds.parquet: exists") && e.contains("--resume"),
        "{e}"
    );
    let e = err_text(Store::open(&layout, spec(HASH_B, 0, 1, 3), true).unwrap_err());
    assert!(
        e.contains("holds plan abcdef01, not this plan abcdef01"),
        "{e}"
    );
    let again = Store::open(&layout, spec(HASH_A, 0, 1, 3), true).unwrap();
    assert!((0..again.chunks()).all(|c| again.is_done(c)));
    let again = again.finish().unwrap();
    assert!(again.already_complete);
    assert_eq!((again.parts_written, again.parts_skipped), (0, 0));
    assert!(
        !dir.path().join("res/ds.parts").exists(),
        "resume wrote parts"
    );
    assert_eq!(read_file(&out).unwrap(), merged);
}

#[test]
fn shards_leave_parts_that_merge_refuses_to_mix_across_shard_counts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ds.parquet");
    let layout = Layout::for_out(&out);
    for i in 0..2 {
        let mut s = Store::open(&layout, spec(HASH_A, i, 2, 4), false).unwrap();
        s.write_part(0, chunk(i, 2, 4, 0)).unwrap();
        let o = s.finish().unwrap();
        assert_eq!(o.merged, None, "a sharded run merges nothing");
    }
    assert!(!out.exists());
    let joined = dir.path().join("joined.parquet");
    let m = store::merge(&layout.parts_root, &joined).unwrap();
    assert_eq!((m.parts, m.rows, m.plan_hash.as_str()), (2, 4, HASH_A));

    // The same plan also run unsharded into the same parts folder: every row twice.
    let mut s = Store::open(&layout, spec(HASH_A, 0, 1, 4), false).unwrap();
    s.write_part(0, chunk(0, 1, 4, 0)).unwrap();
    s.write_part(1, chunk(0, 1, 4, 1)).unwrap();
    drop(s);
    let mixed = dir.path().join("mixed.parquet");
    let e = err_text(store::merge(&layout.parts_root, &mixed).unwrap_err());
    assert!(
        e.contains("instance 0 (linear) appears more than once")
            && e.contains("parts of 2 shard counts"),
        "{e}"
    );
    assert!(!mixed.exists());
}

#[test]
fn a_write_failure_is_the_machines_fault_and_a_refusal_the_users() {
    let dir = tempfile::tempdir().unwrap();
    // The parts folder cannot be made: a file stands where it would go.
    let blocked = dir.path().join("blocked");
    std::fs::write(&blocked, b"").unwrap();
    let e = Store::open(&Layout::for_out(&blocked), spec(HASH_A, 0, 1, 2), false).unwrap_err();
    assert!(matches!(e, OutputError::Write { .. }), "{e}");
    assert!(!e.is_input());

    let e = store::merge(&dir.path().join("nowhere"), &dir.path().join("m.parquet")).unwrap_err();
    assert!(e.is_input(), "{e}");
    assert!(
        e.to_string().contains("is not a folder of part files"),
        "{e}"
    );
}

/// Every part of a plan of `instances` instances in `count` shards, chunks of 2.
fn write_all_parts(layout: &Layout, instances: u64, count: u64) {
    for index in 0..count {
        let mut s = Store::open(layout, spec(HASH_A, index, count, instances), false).unwrap();
        for c in 0..s.chunks() {
            s.write_part(c, chunk(index, count, instances, c)).unwrap();
        }
        s.finish().unwrap();
    }
}

#[test]
fn merge_streams_window_by_window_and_checks_each_window() {
    // 23 instances in 3 shards of 2-instance chunks: windows of 3 × 2 = 6 ids, the last short.
    let dir = tempfile::tempdir().unwrap();
    let layout = Layout::for_out(&dir.path().join("ds.parquet"));
    write_all_parts(&layout, 23, 3);
    let merged = dir.path().join("merged.parquet");
    let m = store::merge(&layout.parts_root, &merged).unwrap();
    assert_eq!((m.parts, m.rows), (12, 23));
    let want: Vec<ResultRow> = (0..23).map(|i| row(i, 20.0 + 10.0 * i as f64)).collect();
    assert_eq!(read_file(&merged).unwrap().rows, want);

    // Shard 2's last part (instance 20, in the last window) gone: refused, nothing written.
    let plan_dir = layout.plan_dir(HASH_A);
    std::fs::remove_file(plan_dir.join("shard=2-of-3/part-00003.parquet")).unwrap();
    let partial = dir.path().join("partial.parquet");
    let e = err_text(store::merge(&plan_dir, &partial).unwrap_err());
    assert!(
        e.contains("holds 22 rows, fewer than the plan's 23 runs")
            && e.contains("missing instances include 20"),
        "{e}"
    );
    assert!(!partial.exists());
    assert!(hidden_files(dir.path()).is_empty(), "temporary left");
}

#[test]
fn a_merged_file_gathers_whole_windows_into_row_groups_of_at_least_65536_rows() {
    // 80 000 instances, one shard of 10 000-instance chunks: 8 windows; a row group is
    // written once 65 536 rows are gathered, so 7 windows, then the last one.
    let instances = 80_000u64;
    let dir = tempfile::tempdir().unwrap();
    let layout = Layout::for_out(&dir.path().join("ds"));
    let mut spec = spec(HASH_A, 0, 1, instances);
    spec.chunk_size = 10_000;
    spec.chunk_rows = vec![10_000; 8];
    let mut s = Store::open(&layout, spec, false).unwrap();
    for c in 0..8u64 {
        let rows = (c * 10_000..(c + 1) * 10_000)
            .map(|i| row(i, 20.0))
            .collect();
        s.write_part(c as usize, rows).unwrap();
    }
    s.finish().unwrap();
    let merged = dir.path().join("merged.parquet");
    store::merge(&layout.plan_dir(HASH_A), &merged).unwrap();
    let file = std::fs::File::open(&merged).unwrap();
    use polars::prelude::SerReader;
    let md = polars::prelude::ParquetReader::new(file)
        .get_metadata()
        .unwrap()
        .clone();
    let groups: Vec<usize> = md.row_groups.iter().map(|g| g.num_rows()).collect();
    assert_eq!(pantosweep::output::merge::ROW_GROUP_ROWS, 65_536);
    assert_eq!(groups, [70_000, 10_000]);
    let ids: Vec<u64> = read_file(&merged)
        .unwrap()
        .rows
        .iter()
        .map(|r| r.instance_id)
        .collect();
    assert_eq!(ids, (0..instances).collect::<Vec<_>>());
}

#[test]
fn a_results_file_from_before_the_uplift_columns_still_reads() {
    // A file written by an earlier build has no rail_uplift_* / support_uplift_max_m columns:
    // it reads, with those values absent (NaN, null), and every other value as written.
    use polars::prelude::*;
    let dir = crate::common::scratch("old-columns");
    let path = dir.join("old.parquet");
    let metadata: BTreeMap<String, String> = [
        (meta::PLAN_HASH.to_string(), HASH_A.to_string()),
        (
            meta::AXES.to_string(),
            "[\"simulation.speed_kmh\"]".to_string(),
        ),
    ]
    .into();
    let table = pantosweep::output::parquet::ResultTable {
        axes: vec!["simulation.speed_kmh".into()],
        rows: vec![row(0, 40.0), row(1, 60.0)],
        metadata: metadata.clone(),
    };
    table.write(&path).unwrap();
    let mut df = ParquetReader::new(std::fs::File::open(&path).unwrap())
        .finish()
        .unwrap();
    for c in pantosweep::output::summary::ADDED_LATER {
        df = df.drop(c).unwrap();
    }
    pantosweep::output::parquet::write_frame(&path, &mut df, &metadata).unwrap();
    let back = read_file(&path).unwrap();
    assert_eq!(back.rows.len(), 2);
    for (got, want) in back.rows.iter().zip(&table.rows) {
        assert_eq!(got.summary.mean_n, want.summary.mean_n);
        assert!(got.summary.rail_uplift_max_m.is_nan());
        assert!(got.summary.rail_uplift_min_m.is_nan());
        assert_eq!(got.summary.support_uplift_max_m, None);
    }
    std::fs::remove_dir_all(&dir).ok();
}
