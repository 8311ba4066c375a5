//! The rail's uplift (`rail_uplift_max_m`, `rail_uplift_min_m`, `support_uplift_max_m`) and
//! the time series' extra columns, end to end through `simulate`.

use crate::common::{pantosweep, scratch, simulate_json, METRO};
use polars::prelude::*;

fn column(df: &DataFrame, name: &str) -> Vec<f64> {
    df.column(name)
        .unwrap_or_else(|e| panic!("{name}: {e}"))
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect()
}

fn column_names(df: &DataFrame) -> Vec<String> {
    df.get_column_names()
        .iter()
        .map(|s| s.to_string())
        .collect()
}

/// The values of column `name` at the rows whose x_m − `behind` lies in [`lo`, `hi`] m (a
/// collector `behind` m behind the leading one, over its statistics window).
fn over_window(df: &DataFrame, name: &str, behind: f64, (lo, hi): (f64, f64)) -> Vec<f64> {
    column(df, "x_m")
        .iter()
        .zip(column(df, name))
        .filter(|(x, _)| **x - behind >= lo - 1e-9 && **x - behind <= hi + 1e-9)
        .map(|(_, v)| v)
        .collect()
}

fn max_of(v: &[f64]) -> f64 {
    v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
}

fn min_of(v: &[f64]) -> f64 {
    v.iter().cloned().fold(f64::INFINITY, f64::min)
}

/// `json[key]` is `want` to the decimal round trip's last bit or two.
fn near(json: &serde_json::Value, key: &str, want: f64) {
    let got = json[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} in {json}"));
    assert!(
        (got - want).abs() <= 1e-15 * want.abs(),
        "{key}: {got} ≠ {want}"
    );
}

/// The series `args` writes to `path`, read back.
fn series(args: &[&str], path: &std::path::Path) -> DataFrame {
    let mut a = vec!["simulate"];
    a.extend_from_slice(args);
    a.extend(["--timeseries", path.to_str().unwrap()]);
    let run = pantosweep(&a, &[]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    ParquetReader::new(std::fs::File::open(path).unwrap())
        .finish()
        .unwrap()
}

#[test]
fn on_the_stiffness_rail_the_uplift_is_the_springs_deflection() {
    // The default collector on K(x): at every step rail_uplift_m · K(x) = F_c, and the window's
    // extremes of that column are the run's rail_uplift_max_m / _min_m; no bracket: null.
    let dir = scratch("uplift-stiffness");
    let args = ["--set", "simulation.duration=3"];
    let df = series(&args, &dir.join("s.parquet"));
    let names = column_names(&df);
    assert_eq!(
        names,
        [
            "t_s",
            "x_m",
            "z_head_m",
            "z_frame_m",
            "contact_force_n",
            "rail_uplift_m"
        ],
        "no filter, no chain: no extra column"
    );
    let p = crate::common::validated(&["simulation.duration=3"]);
    let k = *p.catenary();
    let (x, f, w) = (
        column(&df, "x_m"),
        column(&df, "contact_force_n"),
        column(&df, "rail_uplift_m"),
    );
    let worst = x
        .iter()
        .zip(&f)
        .zip(&w)
        .map(|((x, f), w)| (w * k.stiffness_at(*x) - f).abs() / p.pantograph.static_force)
        .fold(0.0, f64::max);
    println!("largest |w K(x) − F_c| / F_s: {worst:.2e}");
    assert!(worst <= 1e-9, "{worst:e}");
    let json = simulate_json(&args);
    let t = column(&df, "t_s");
    let in_window: Vec<f64> = t
        .iter()
        .zip(&w)
        .filter(|(t, _)| **t >= p.simulation.skip - 1e-12)
        .map(|(_, w)| *w)
        .collect();
    let max = in_window.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let min = in_window.iter().cloned().fold(f64::INFINITY, f64::min);
    near(&json, "rail_uplift_max_m", max);
    near(&json, "rail_uplift_min_m", min);
    assert!(json["support_uplift_max_m"].is_null(), "{json}");
    // F_s / K near 40 km/h on the default collector: a few millimetres.
    assert!(max > 0.0 && max < 0.05, "{max}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_chain_on_the_dynamic_rail_records_every_mass_the_filtered_force_and_the_rail() {
    let dir = scratch("uplift-dynamic");
    let args = crate::common::set_args(&METRO);
    let df = series(&args, &dir.join("s.parquet"));
    let names = column_names(&df);
    for name in [
        "contact_force_filtered_n",
        "rail_uplift_m",
        "z_mass_1_m",
        "z_mass_2_m",
        "z_mass_3_m",
    ] {
        assert!(names.iter().any(|n| n == name), "{name} in {names:?}");
    }
    assert!(
        !names.iter().any(|n| n == "z_mass_4_m"),
        "3 masses: {names:?}"
    );
    // The first and last masses are z_head and z_frame, bit for bit.
    assert_eq!(column(&df, "z_mass_1_m"), column(&df, "z_head_m"));
    assert_eq!(column(&df, "z_mass_3_m"), column(&df, "z_frame_m"));
    // The statistics are those of the filtered column and the rail column over the window
    // (x from 3 spans to 7), exactly.
    let json = simulate_json(&args);
    let in_window = |name: &str| over_window(&df, name, 0.0, (24.0, 56.0));
    let (max, min) = (max_of, min_of);
    let filtered = in_window("contact_force_filtered_n");
    assert_eq!(
        json["samples"].as_u64(),
        Some(filtered.len() as u64),
        "{json}"
    );
    near(&json, "max_n", max(&filtered));
    near(&json, "min_n", min(&filtered));
    let rail = in_window("rail_uplift_m");
    near(&json, "rail_uplift_max_m", max(&rail));
    near(&json, "rail_uplift_min_m", min(&rail));
    // Physics: the collector holds the rail up over the whole window (its 110 N against the
    // rail's own weight), and a bracket rises by about F_m / k_support (109 N / 6e4 N/m =
    // 1.8 mm), the rail under the collector by as much again at most.
    let support = json["support_uplift_max_m"].as_f64().unwrap();
    let f_m = json["mean_n"].as_f64().unwrap();
    println!(
        "rail uplift {:.3} … {:.3} mm, bracket uplift {:.3} mm, F_m / k_support {:.3} mm",
        min(&rail) * 1e3,
        max(&rail) * 1e3,
        support * 1e3,
        f_m / 6e4 * 1e3
    );
    assert!(min(&rail) > 0.0 && max(&rail) < 2.0 * support, "{json}");
    assert!((support / (f_m / 6e4) - 1.0).abs() < 0.3, "{json}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_report_of_many_groups_gives_the_largest_uplift_per_speed() {
    // 8 tolerances × 2 speeds: more groups than the report lists one by one, so it prints the
    // aggregated table, whose uplift column is the largest rail_uplift_max_m over the groups.
    let dir = scratch("uplift-report");
    let sweep = dir.join("s.toml");
    std::fs::write(
        &sweep,
        "models = [\"linear\"]\nduration = 0.3\nskip = 0.1\n\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [30.0, 50.0]\n\n[[axis]]\nkey = \"track.tolerance\"\nvalues = [0.0, 0.001, 0.002, 0.003, 0.004, 0.005, 0.006, 0.007]\n",
    )
    .unwrap();
    let out = dir.join("r.parquet");
    crate::common::run_sweep_ok(&sweep, &out, &[]);
    let report = pantosweep(&["report", out.to_str().unwrap()], &[]);
    let text = String::from_utf8_lossy(&report.stdout);
    assert!(report.status.success(), "{text}");
    assert!(text.contains("w max mm"), "{text}");
    let table = pantosweep::output::parquet::read_file(&out).unwrap();
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("linear") && l.contains("30.00"))
        .unwrap_or_else(|| panic!("no 30 km/h line: {text}"));
    let want = table
        .rows
        .iter()
        .filter(|r| r.summary.speed_kmh == 30.0)
        .map(|r| r.summary.rail_uplift_max_m)
        .fold(f64::NEG_INFINITY, f64::max);
    let fields: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(
        fields[fields.len() - 2],
        format!("{:.3}", want * 1e3),
        "{line}"
    );
    assert_eq!(fields[fields.len() - 1], "–", "no brackets: {line}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_trains_series_records_each_trailing_collector_over_its_own_path() {
    let dir = scratch("uplift-train");
    // Two collectors 16 m apart on the 80 m metro line, the force unfiltered: the trailing
    // collector runs over [0, 64] m of its own path, its window [24, 40] m (3 spans left out
    // at each end), while the leading one is at x_m = its x + 16.
    let mut sets = METRO.clone();
    sets.extend([
        "train.pantograph_offsets=[0.0, 16.0]",
        "simulation.lowpass_hz=0",
    ]);
    let args = crate::common::set_args(&sets);
    let df = series(&args, &dir.join("s.parquet"));
    let names = column_names(&df);
    for name in ["contact_force_collector_1_n", "rail_uplift_collector_1_m"] {
        assert!(names.iter().any(|n| n == name), "{name} in {names:?}");
    }
    assert!(
        !names.iter().any(|n| n.contains("collector_2")),
        "one trailing collector: {names:?}"
    );
    let json = simulate_json(&args);
    let trailing = &json["collectors"][1];
    let in_window = |name: &str| over_window(&df, name, 16.0, (24.0, 40.0));
    let (max, min) = (max_of, min_of);
    let force = in_window("contact_force_collector_1_n");
    assert_eq!(
        trailing["samples"].as_u64(),
        Some(force.len() as u64),
        "{trailing}"
    );
    near(trailing, "max_n", max(&force));
    near(trailing, "min_n", min(&force));
    let rail = in_window("rail_uplift_collector_1_m");
    near(trailing, "rail_uplift_max_m", max(&rail));
    near(trailing, "rail_uplift_min_m", min(&rail));
    // The trailing collector's force is not the leading one's.
    assert_ne!(
        column(&df, "contact_force_collector_1_n"),
        column(&df, "contact_force_n")
    );
    std::fs::remove_dir_all(&dir).ok();
}
