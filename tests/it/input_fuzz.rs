//! Property tests of the input side: random parameter files, sweep files and
//! result files must each end in a result or a one-line error, never a panic. Bounded case
//! counts (`PROPTEST_CASES` raises them) keep CI short.

use pantosweep::params::keys::keys;
use pantosweep::params::ParamsBuilder;
use proptest::prelude::*;
use std::path::PathBuf;

fn cases(n: u32) -> ProptestConfig {
    let n = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(n);
    ProptestConfig {
        cases: n,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

fn scratch() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pantosweep-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A TOML value of any kind: the awkward numbers, strings, arrays (empty, mixed, nested) and
/// tables.
fn value() -> impl Strategy<Value = toml::Value> {
    let leaf = prop_oneof![
        prop_oneof![
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(0.0),
            Just(-1.0),
            Just(1e300),
            Just(-1e-300),
            any::<f64>(),
            0.0..2e5f64,
        ]
        .prop_map(toml::Value::Float),
        prop_oneof![
            Just(0i64),
            Just(-1),
            Just(i64::MAX),
            any::<i64>(),
            0..100i64
        ]
        .prop_map(toml::Value::Integer),
        any::<bool>().prop_map(toml::Value::Boolean),
        prop_oneof![
            Just(String::new()),
            Just("dynamic".to_string()),
            Just("chain".to_string()),
            Just("fem".to_string()),
            "\\PC{0,12}",
        ]
        .prop_map(toml::Value::String),
    ];
    leaf.prop_recursive(3, 16, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(toml::Value::Array),
            prop::collection::btree_map("[a-z]{1,6}", inner, 0..3)
                .prop_map(|m| toml::Value::Table(m.into_iter().collect())),
        ]
    })
}

/// A dotted key: mostly the real ones (so that values reach validation), sometimes not.
fn key() -> impl Strategy<Value = (String, String)> {
    let known: Vec<(String, String)> = keys()
        .iter()
        .map(|k| (k.section.to_string(), k.name.to_string()))
        .collect();
    prop_oneof![
        8 => prop::sample::select(known),
        1 => ("[a-z]{1,8}", "[a-z_]{1,10}"),
    ]
}

fn one_line(message: &str) -> bool {
    !message.trim_end().contains('\n')
}

proptest! {
    #![proptest_config(cases(96))]

    #[test]
    fn random_parameter_files_validate_or_fail_in_one_line(
        entries in prop::collection::vec((key(), value()), 0..8),
        over_defaults in any::<bool>(),
    ) {
        // Either a whole file of random entries, or random overrides of the defaults.
        let mut b = if over_defaults {
            ParamsBuilder::defaults()
        } else {
            let mut t = toml::Table::new();
            for ((s, k), v) in &entries {
                let section = t.entry(s.clone()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
                if let toml::Value::Table(body) = section {
                    body.insert(k.clone(), v.clone());
                }
            }
            let text = toml::to_string(&t).unwrap_or_default();
            match ParamsBuilder::from_toml_str(&text, "fuzz.toml") {
                Ok(b) => b,
                Err(e) => {
                    prop_assert!(one_line(&e.to_string()), "{e}");
                    return Ok(());
                }
            }
        };
        if over_defaults {
            for ((s, k), v) in &entries {
                if let Err(e) = b.set(&format!("{s}.{k}"), v.clone(), "--set") {
                    prop_assert!(one_line(&e.to_string()), "{e}");
                }
            }
        }
        if let Err(e) = pantosweep::model::validated(&b) {
            prop_assert!(one_line(&e.to_string()), "{e}");
        }
    }

    #[test]
    fn random_bytes_as_a_parameter_file_are_an_error_not_a_panic(
        bytes in prop::collection::vec(any::<u8>(), 0..200),
    ) {
        let path = scratch().join(format!("bytes-{}.toml", bytes.len()));
        std::fs::write(&path, &bytes).unwrap();
        if let Err(e) = ParamsBuilder::from_file(&path) {
            prop_assert!(one_line(&e.to_string()), "{e}");
        }
    }

    #[test]
    fn random_sweep_files_plan_or_fail_in_one_line(
        models in prop::collection::vec(prop_oneof![Just("linear".to_string()), Just("nonlinear".to_string()), "[a-z]{0,6}"], 0..3),
        combine in prop_oneof![Just("product".to_string()), Just("zip".to_string()), Just("lhs".to_string()), "[a-z]{0,5}"],
        axes in prop::collection::vec((key(), prop::collection::vec(value(), 0..4)), 0..3),
        // Small grids, or a count far beyond the plan's limit (which must be refused at once).
        num in prop_oneof![0..6i64, Just(-3), Just(1_000_000_000_000)],
        set in prop::collection::vec((key(), value()), 0..3),
    ) {
        let mut text = String::new();
        let list: Vec<String> = models.iter().map(|m| format!("{m:?}")).collect();
        text.push_str(&format!("models = [{}]\ncombine = {combine:?}\nduration = 0.05\nskip = 0.0\nsamples = 3\n", list.join(", ")));
        if !set.is_empty() {
            let mut t = toml::Table::new();
            for ((s, k), v) in &set {
                t.insert(format!("{s}.{k}"), v.clone());
            }
            text.push_str(&format!("\n[set]\n{}", toml::to_string(&t).unwrap_or_default()));
        }
        for (i, ((s, k), values)) in axes.iter().enumerate() {
            let values = toml::Value::Array(values.clone());
            let body = if i % 2 == 0 {
                format!("values = {values}")
            } else {
                format!("linspace = {{ start = 1.0, stop = 2.0, num = {num} }}")
            };
            text.push_str(&format!("\n[[axis]]\nkey = \"{s}.{k}\"\n{body}\n"));
        }
        let path = scratch().join("fuzz-sweep.toml");
        std::fs::write(&path, &text).unwrap();
        if let Err(e) = pantosweep::sweep::plan::SweepPlan::from_file(&path) {
            prop_assert!(one_line(&e.to_string()), "{e}\n--- sweep file:\n{text}");
        }
    }
}

/// A real result file to damage.
fn a_result_file() -> PathBuf {
    let dir = scratch();
    let out = dir.join("real.parquet");
    if !out.exists() {
        let sweep = dir.join("real.toml");
        std::fs::write(
            &sweep,
            "models = [\"linear\"]\nduration = 0.1\nskip = 0.0\n\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [30.0, 40.0]\n",
        )
        .unwrap();
        crate::common::run_sweep_ok(&sweep, &out, &[]);
    }
    out
}

proptest! {
    #![proptest_config(cases(48))]

    #[test]
    fn damaged_or_foreign_parquet_files_are_errors_for_report_and_merge(
        cut in 0.0..1.0f64,
        flip in prop::collection::vec((0.0..1.0f64, any::<u8>()), 0..4),
        foreign in any::<bool>(),
    ) {
        let dir = scratch().join(format!("damaged-{}", (cut * 1e9) as u64));
        std::fs::create_dir_all(&dir).unwrap();
        let target = dir.join("part.parquet");
        if foreign {
            // Somebody else's Parquet file: other columns, no metadata.
            use polars::prelude::*;
            let mut df = df!("a" => [1i64, 2, 3], "b" => ["x", "y", "z"]).unwrap();
            let f = std::fs::File::create(&target).unwrap();
            ParquetWriter::new(f).finish(&mut df).unwrap();
        } else {
            let mut bytes = std::fs::read(a_result_file()).unwrap();
            for (at, b) in &flip {
                let i = (at * bytes.len() as f64) as usize % bytes.len();
                bytes[i] = *b;
            }
            bytes.truncate(((1.0 - cut * cut) * bytes.len() as f64) as usize);
            std::fs::write(&target, &bytes).unwrap();
        }
        match pantosweep::output::store::read_results(&target) {
            Ok(table) => {
                let _ = pantosweep::output::report::render(&table, "fuzz");
            }
            Err(e) => prop_assert!(one_line(&e.to_string()), "{e}"),
        }
        let merged = dir.join("merged.parquet");
        if let Err(e) = pantosweep::output::store::merge(&dir, &merged) {
            prop_assert!(one_line(&e.to_string()), "{e}");
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
