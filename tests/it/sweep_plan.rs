//! Sweep files → validated plans: expansion counts and ids (product, zip, lhs), the plan hash,
//! the forms of axes and overrides, errors that name file, key and value, and shards.

use pantosweep::engine::Precision;
use pantosweep::sweep::plan::{latin_hypercube, Model, SweepPlan, SweptValue};
use pantosweep::sweep::shard::Shard;
use pantosweep::sweep::spec::{Combine, Range};
use pantosweep::sweep::SweepError;
use std::path::{Path, PathBuf};

/// Plans `text` and checks every instance, as `pantosweep plan` and an unsharded run do.
fn plan(text: &str) -> Result<SweepPlan, SweepError> {
    let p = SweepPlan::from_text(text, Path::new("test-sweep.toml"))?;
    p.check_all()?;
    Ok(p)
}

fn floats(p: &SweepPlan, axis: usize) -> Vec<f64> {
    p.all_instances()
        .unwrap()
        .iter()
        .map(|i| i.values[axis].as_f64())
        .collect()
}

const PRODUCT: &str = r#"
duration = 2.0
skip = 0.5
[[axis]]
key = "simulation.speed_kmh"
values = [20, 40, 60]
[[axis]]
key = "track.tolerance"
values = [0.001, 0.003]
"#;

#[test]
fn product_expands_row_major_with_the_first_axis_slowest() {
    let p = plan(PRODUCT).unwrap();
    assert_eq!(p.combine, Combine::Product);
    assert_eq!(p.axes, ["simulation.speed_kmh", "track.tolerance"]);
    assert_eq!(p.all_instances().unwrap().len(), 6);
    assert_eq!(
        p.all_instances()
            .unwrap()
            .iter()
            .map(|i| i.id)
            .collect::<Vec<_>>(),
        [0, 1, 2, 3, 4, 5]
    );
    assert_eq!(floats(&p, 0), [20.0, 20.0, 40.0, 40.0, 60.0, 60.0]);
    assert_eq!(floats(&p, 1), [0.001, 0.003, 0.001, 0.003, 0.001, 0.003]);
    // The full parameters carry the swept values, the shortcuts and the defaults.
    let i3 = &p.all_instances().unwrap()[3].model;
    assert_eq!(i3.simulation.speed_kmh, 40.0);
    assert_eq!(i3.track.tolerance, 0.003);
    assert_eq!(i3.simulation.duration, 2.0);
    assert_eq!(i3.simulation.skip, 0.5);
    assert_eq!(i3.catenary, pantosweep::params::Params::default().catenary);
    assert_eq!(p.models, [Model::Linear]);
    assert_eq!(p.rows(), 6);
}

#[test]
fn zip_pairs_values_and_refuses_unequal_lengths() {
    let p = plan(
        r#"
combine = "zip"
[[axis]]
key = "simulation.speed_kmh"
values = [20, 40, 60]
[[axis]]
key = "catenary.k_max"
values = [130000, 140000, 150000]
"#,
    )
    .unwrap();
    assert_eq!(p.all_instances().unwrap().len(), 3);
    assert_eq!(floats(&p, 0), [20.0, 40.0, 60.0]);
    assert_eq!(floats(&p, 1), [130000.0, 140000.0, 150000.0]);
    assert_eq!(
        p.all_instances().unwrap()[2].model.catenary.k_max,
        Some(150000.0)
    );

    let e = plan(
        r#"
combine = "zip"
[[axis]]
key = "simulation.speed_kmh"
values = [20, 40, 60]
[[axis]]
key = "track.tolerance"
values = [0.001, 0.003]
"#,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("test-sweep.toml:7"), "{e}");
    assert!(
        e.contains("track.tolerance") && e.contains("equal lengths") && e.contains("3 values"),
        "{e}"
    );
}

const LHS: &str = r#"
combine = "lhs"
samples = 40
seed = 7
[[axis]]
key = "catenary.k_max"
range = { min = 120000, max = 200000 }
[[axis]]
key = "track.tolerance"
range = { min = 0.001, max = 0.005 }
"#;

/// The stratum (0..n) of each value of an axis over [min, max].
fn strata(values: &[f64], min: f64, max: f64) -> Vec<usize> {
    let n = values.len();
    let mut s: Vec<usize> = values
        .iter()
        .map(|v| (((v - min) / (max - min) * n as f64).floor() as usize).min(n - 1))
        .collect();
    s.sort();
    s
}

#[test]
fn lhs_puts_one_sample_in_every_stratum_of_every_axis() {
    let p = plan(LHS).unwrap();
    assert_eq!(p.all_instances().unwrap().len(), 40);
    assert_eq!(
        p.all_instances()
            .unwrap()
            .iter()
            .map(|i| i.id)
            .collect::<Vec<_>>(),
        (0..40).collect::<Vec<u64>>()
    );
    let all: Vec<usize> = (0..40).collect();
    assert_eq!(strata(&floats(&p, 0), 120000.0, 200000.0), all);
    assert_eq!(strata(&floats(&p, 1), 0.001, 0.005), all);
    for i in &p.all_instances().unwrap() {
        assert_eq!(i.model.catenary.k_max, Some(i.values[0].as_f64()));
        assert!((120000.0..=200000.0).contains(&i.model.catenary.k_max.unwrap()));
    }
    // The two axes are permuted independently: not the same order.
    let order = |v: Vec<f64>| {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
        idx
    };
    assert_ne!(order(floats(&p, 0)), order(floats(&p, 1)));
}

#[test]
fn lhs_is_reproducible_from_its_seed() {
    let a = plan(LHS).unwrap();
    let b = plan(LHS).unwrap();
    assert_eq!(floats(&a, 0), floats(&b, 0));
    assert_eq!(floats(&a, 1), floats(&b, 1));
    assert_eq!(a.hash(), b.hash());
    let c = plan(&LHS.replace("seed = 7", "seed = 8")).unwrap();
    assert_ne!(floats(&a, 0), floats(&c, 0));
    assert_ne!(a.hash(), c.hash());
    // The generator on its own: stratified for any size.
    let cols = latin_hypercube(
        &[Range {
            min: -1.0,
            max: 1.0,
        }],
        1000,
        123,
    );
    assert_eq!(strata(&cols[0], -1.0, 1.0), (0..1000).collect::<Vec<_>>());
}

#[test]
fn lhs_needs_samples_and_range_axes() {
    let e = plan(&LHS.replace("samples = 40\n", ""))
        .unwrap_err()
        .to_string();
    assert!(e.contains("samples"), "{e}");
    let e = plan(&LHS.replace("range = { min = 0.001, max = 0.005 }", "values = [0.001]"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("track.tolerance") && e.contains("range"), "{e}");
    let e = plan(&LHS.replace("min = 0.001, max = 0.005", "min = 0.005, max = 0.001"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("track.tolerance") && e.contains("min ≤ max") && e.contains("min = 0.005"),
        "{e}"
    );
    let e = plan(&PRODUCT.replace(
        "values = [0.001, 0.003]",
        "range = { min = 0.001, max = 0.003 }",
    ))
    .unwrap_err()
    .to_string();
    assert!(e.contains("needs combine = \"lhs\""), "{e}");
    let e = plan(&PRODUCT.replace("skip = 0.5", "skip = 0.5\nseed = 3"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`seed`") && e.contains("only for combine"),
        "{e}"
    );
}

#[test]
fn the_same_spec_gives_the_same_hash_and_any_change_another() {
    let a = plan(PRODUCT).unwrap();
    let b = plan(PRODUCT).unwrap();
    assert_eq!(a.hash(), b.hash());
    assert_eq!(a.hash().len(), 64);
    assert_eq!(a.hash8(), &a.hash()[..8]);
    // The file's name and place do not enter the hash; comments and layout do not either.
    let c = SweepPlan::from_text(
        &format!("# a comment\n{PRODUCT}\n\n"),
        Path::new("/elsewhere/other.toml"),
    )
    .unwrap();
    assert_eq!(a.hash(), c.hash());
    // What would be computed does.
    for changed in [
        PRODUCT.replace("values = [20, 40, 60]", "values = [20, 40, 61]"),
        PRODUCT.replace("duration = 2.0", "duration = 2.5"),
        PRODUCT.replace(
            "skip = 0.5",
            "skip = 0.5\n[set]\n\"catenary.k_max\" = 130000.0",
        ),
        PRODUCT.replace("skip = 0.5", "skip = 0.5\nprecision = \"f32\""),
    ] {
        assert_ne!(a.hash(), plan(&changed).unwrap().hash(), "{changed}");
    }
    // As does --precision.
    let mut d = plan(PRODUCT).unwrap();
    d.set_precision(Precision::F32);
    assert_ne!(a.hash(), d.hash());
    d.set_precision(Precision::F64);
    assert_eq!(a.hash(), d.hash());
}

#[test]
fn linspace_and_logspace_give_the_documented_values() {
    let p = plan(
        r#"
[[axis]]
key = "track.tolerance"
linspace = { start = 0.001, stop = 0.010, num = 10 }
[[axis]]
key = "catenary.k_max"
logspace = { start = 1.25e5, stop = 1.25e6, num = 3 }
"#,
    )
    .unwrap();
    assert_eq!(p.all_instances().unwrap().len(), 30);
    let tol: Vec<f64> = (0..10)
        .map(|i| p.all_instances().unwrap()[i * 3].values[0].as_f64())
        .collect();
    assert_eq!(
        tol,
        [0.001, 0.002, 0.003, 0.004, 0.005, 0.006, 0.007, 0.008, 0.009, 0.010]
    );
    let k: Vec<f64> = (0..3)
        .map(|i| p.all_instances().unwrap()[i].values[1].as_f64())
        .collect();
    assert_eq!(k[0], 1.25e5);
    assert!((k[1] - 1.25e5 * 10f64.sqrt()).abs() < 1e-3, "{k:?}");
    assert_eq!(k[2], 1.25e6);
    // num = 1 is the start.
    let one = plan("[[axis]]\nkey = \"track.tolerance\"\nlinspace = { start = 0.002, stop = 0.004, num = 1 }\n").unwrap();
    assert_eq!(floats(&one, 0), [0.002]);
}

#[test]
fn axes_table_set_and_shortcuts_are_equivalent_forms() {
    let a = plan(
        r#"
duration = 2.0
[set]
"catenary.k_max" = 130000.0
[[axis]]
key = "simulation.speed_kmh"
values = [20, 40]
"#,
    )
    .unwrap();
    let b = plan(
        r#"
[set]
catenary.k_max = 130000.0
simulation.duration = 2.0
[axes]
"simulation.speed_kmh" = [20, 40]
"#,
    )
    .unwrap();
    let c = plan(
        r#"
[set.catenary]
k_max = 130000
[set.simulation]
duration = 2
[axes.simulation]
speed_kmh = { values = [20.0, 40.0] }
"#,
    )
    .unwrap();
    assert_eq!(a.all_instances().unwrap(), b.all_instances().unwrap());
    assert_eq!(a.all_instances().unwrap(), c.all_instances().unwrap());
    assert_eq!(a.hash(), b.hash());
    assert_eq!(a.hash(), c.hash());
    assert_eq!(
        a.all_instances().unwrap()[1].model.catenary.k_max,
        Some(130000.0)
    );
    assert_eq!(a.base.catenary.k_max, Some(130000.0));
    assert_eq!(a.base.simulation.duration, 2.0);
}

#[test]
fn a_base_file_is_read_relative_to_the_sweep_file() {
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("sweeps");
    std::fs::create_dir(&sub).unwrap();
    let collector = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/collector.toml"),
    )
    .unwrap();
    std::fs::write(
        sub.join("mine.toml"),
        collector.replace("k_max = 121000.0", "k_max = 125000.0"),
    )
    .unwrap();
    let file = sub.join("s.toml");
    std::fs::write(
        &file,
        "base = \"mine.toml\"\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [30]\n",
    )
    .unwrap();
    let p = SweepPlan::from_file(&file).unwrap();
    assert_eq!(
        p.all_instances().unwrap()[0].model.catenary.k_max,
        Some(125000.0)
    );
    std::fs::write(&file, "base = \"missing.toml\"\n").unwrap();
    let e = SweepPlan::from_file(&file).unwrap_err().to_string();
    assert!(
        e.contains("s.toml:1") && e.contains("`base`") && e.contains("missing.toml"),
        "{e}"
    );
}

#[test]
fn errors_name_the_file_the_key_and_the_value() {
    let cases: &[(&str, &[&str])] = &[
        // Unknown key through ParamsBuilder: file, line, key, value.
        ("[[axis]]\nkey = \"catenary.k_maxx\"\nvalues = [1.5e5]\n", &["test-sweep.toml:2", "catenary.k_maxx", "150000", "unknown key"]),
        // Wrong type.
        ("[[axis]]\nkey = \"catenary.k_max\"\nvalues = [\"stiff\"]\n", &["catenary.k_max", "stiff", "expected a number"]),
        // Unknown field of the sweep file, with its line.
        ("duration = 2.0\nspeeed = 3\n", &["test-sweep.toml:2", "speeed"]),
        // Unknown field in an axis.
        ("[[axis]]\nkey = \"track.tolerance\"\nvalus = [0.001]\n", &["test-sweep.toml:", "valus"]),
        // Empty axis.
        ("[[axis]]\nkey = \"track.tolerance\"\nvalues = []\n", &["test-sweep.toml:2", "track.tolerance", "at least one value"]),
        // Two value fields.
        ("[[axis]]\nkey = \"track.tolerance\"\nvalues = [0.001]\nlinspace = { start = 0.001, stop = 0.002, num = 2 }\n", &["exactly one"]),
        // Bad ranges.
        ("[[axis]]\nkey = \"track.tolerance\"\nlinspace = { start = 0.001, stop = 0.002, num = 0 }\n", &["track.tolerance", "num = 0", "num must be ≥ 1"]),
        ("[[axis]]\nkey = \"catenary.k_max\"\nlogspace = { start = 0.0, stop = 1e6, num = 3 }\n", &["catenary.k_max", "start = 0", "> 0"]),
        // Unknown model.
        ("models = [\"quadratic\"]\n", &["test-sweep.toml:1", "models", "quadratic", "unknown model"]),
        ("models = [\"linear\", \"linear\"]\n", &["twice"]),
        // Bad engine and precision words.
        ("engine = \"tpu\"\n", &["engine", "tpu"]),
        ("precision = \"f16\"\n", &["precision", "f16"]),
        // An instance that is not a valid parameter set: its id and values.
        ("[[axis]]\nkey = \"catenary.k_min\"\nvalues = [100000, 130000]\n", &["instance 1", "catenary.k_min = 130000", "catenary.k_max"]),
        // A key both fixed and swept.
        ("duration = 2.0\n[[axis]]\nkey = \"simulation.duration\"\nvalues = [1.0, 2.0]\n", &["simulation.duration", "both an axis"]),
        // The same key swept twice.
        ("[[axis]]\nkey = \"track.tolerance\"\nvalues = [0.001]\n[[axis]]\nkey = \"track.tolerance\"\nvalues = [0.002]\n", &["two axes"]),
        // Not TOML.
        ("duration = = 2\n", &["test-sweep.toml:1"]),
    ];
    for (text, needles) in cases {
        let e = plan(text).expect_err(text);
        assert!(e.is_input(), "{e}");
        let msg = e.to_string();
        assert!(!msg.contains('\n'), "one line: {msg}");
        for n in *needles {
            assert!(
                msg.contains(n),
                "`{n}` missing from: {msg}\n(sweep file:\n{text})"
            );
        }
    }
}

#[test]
fn shards_are_zero_based_strided_and_cover_the_plan_once() {
    assert_eq!(
        Shard::parse("0/3", "--shard").unwrap(),
        Shard { index: 0, count: 3 }
    );
    assert_eq!(
        Shard::parse(" 2 / 3 ", "--shard").unwrap(),
        Shard { index: 2, count: 3 }
    );
    for bad in ["3/3", "4/3", "1/0", "-1/3", "a/3", "3", "1/2/3"] {
        let e = Shard::parse(bad, "--shard").unwrap_err();
        assert!(e.is_input());
        assert!(
            e.to_string().starts_with(&format!("--shard = {bad}")),
            "{e}"
        );
    }
    assert!(Shard::parse("4/3", "--shard")
        .unwrap_err()
        .to_string()
        .contains("0-based, from 0 to 2"));

    let p = plan(PRODUCT).unwrap();
    let mut seen: Vec<u64> = Vec::new();
    for i in 0..4 {
        let s = Shard::new(i, 4).unwrap();
        let mine: Vec<u64> = s.ids(p.len()).iter().collect();
        assert!(mine.iter().all(|id| id % 4 == i), "{mine:?}");
        seen.extend(mine);
    }
    seen.sort();
    assert_eq!(seen, (0..6).collect::<Vec<u64>>());
    assert_eq!(Shard::new(1, 4).unwrap().dir_name(), "shard=1-of-4");
}

#[test]
fn shards_default_from_slurm_and_kubernetes() {
    let env = |pairs: &'static [(&'static str, &'static str)]| {
        move |k: &str| {
            pairs
                .iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    };
    assert_eq!(Shard::from_env(env(&[])).unwrap(), None);
    assert_eq!(
        Shard::from_env(env(&[
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "4")
        ]))
        .unwrap(),
        Some(Shard { index: 2, count: 4 })
    );
    // --array=1-4: made 0-based by SLURM_ARRAY_TASK_MIN.
    assert_eq!(
        Shard::from_env(env(&[
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "1")
        ]))
        .unwrap(),
        Some(Shard { index: 3, count: 4 })
    );
    // --array=0-30:10.
    assert_eq!(
        Shard::from_env(env(&[
            ("SLURM_ARRAY_TASK_ID", "20"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_STEP", "10")
        ]))
        .unwrap(),
        Some(Shard { index: 2, count: 4 })
    );
    assert!(Shard::from_env(env(&[
        ("SLURM_ARRAY_TASK_ID", "4"),
        ("SLURM_ARRAY_TASK_COUNT", "4")
    ]))
    .is_err());
    assert!(Shard::from_env(env(&[("SLURM_ARRAY_TASK_ID", "1")])).is_err());
    assert_eq!(
        Shard::from_env(env(&[
            ("JOB_COMPLETION_INDEX", "1"),
            ("PANTOSWEEP_SHARD_COUNT", "3")
        ]))
        .unwrap(),
        Some(Shard { index: 1, count: 3 })
    );
    let e = Shard::from_env(env(&[("JOB_COMPLETION_INDEX", "1")]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("PANTOSWEEP_SHARD_COUNT"), "{e}");
}

#[test]
fn the_shipped_sweeps_plan() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sweeps");
    let t1 = SweepPlan::from_file(&dir.join("paper-table1.toml")).unwrap();
    assert_eq!(floats(&t1, 0), [20.0, 40.0, 60.0, 80.0]);
    let res = SweepPlan::from_file(&dir.join("resonance-40kmh.toml")).unwrap();
    assert_eq!(res.all_instances().unwrap().len(), 201 * 3);
    let speeds: Vec<f64> = res
        .all_instances()
        .unwrap()
        .iter()
        .step_by(3)
        .map(|i| i.values[0].as_f64())
        .collect();
    assert_eq!(speeds[1], 30.1);
    assert_eq!(speeds[100], 40.0);
    assert_eq!(speeds[200], 50.0);
    let ds = SweepPlan::from_file(&dir.join("design-space.toml")).unwrap();
    assert!(ds.len() >= 10_000, "{}", ds.len());
    assert_eq!(
        ds.axes,
        [
            "simulation.speed_kmh",
            "catenary.k_max",
            "catenary.k_min",
            "track.tolerance"
        ]
    );
    assert!(ds
        .all_instances()
        .unwrap()
        .iter()
        .all(|i| matches!(i.values[0], SweptValue::Float(_))));
}
