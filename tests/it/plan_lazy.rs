//! Lazy plans: instance i's parameters computed from i alone are the parameters the
//! builder gives, for every id of every shipped sweep; each typed key written straight into the
//! parameters equals setting it on the builder; a Latin hypercube drawn one point at a time
//! equals the one drawn whole; and a bad instance at id 999 999 of a 10⁶-instance plan still
//! fails the run with exit status 2 before anything is written.

use crate::common;

use pantosweep::params::fields::{set_field, TYPED_KEYS};
use pantosweep::params::keys::key;
use pantosweep::params::ParamsBuilder;
use pantosweep::sweep::plan::{latin_hypercube, SweepPlan, SweptValue};
use pantosweep::sweep::spec::SweepSpec;
use std::path::{Path, PathBuf};

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// Every shipped sweep file (`sweeps/*.toml` but the parameter file).
fn shipped_sweeps() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(repo("sweeps"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .filter(|p| p.file_name().is_some_and(|n| n != "collector.toml"))
        // Fit files (`pantosweep fit`, tests/it/fit.rs) are not sweeps.
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| !n.to_string_lossy().starts_with("fit-"))
        })
        .collect();
    files.sort();
    files
}

#[test]
fn every_id_of_every_shipped_sweep_has_the_builders_parameters() {
    let files = shipped_sweeps();
    assert!(files.len() >= 7, "{files:?}");
    let mut compared = 0;
    for f in &files {
        let plan = SweepPlan::from_file(f).unwrap();
        assert!(plan.is_typed(), "{}: not on the typed route", f.display());
        for id in 0..plan.len() {
            let (lazy, reference) = (plan.instance(id), plan.instance_by_builder(id));
            let (lazy, reference) = (lazy.unwrap(), reference.unwrap());
            // The parameter sets and swept values: everything else in a built model is derived
            // from its parameters (formatting the whole model, its rail tables included, made
            // this test take minutes).
            assert_eq!(
                lazy.values,
                reference.values,
                "{} instance {id}",
                f.display()
            );
            assert_eq!(
                lazy.model.params(),
                reference.model.params(),
                "{} instance {id}",
                f.display()
            );
            compared += 1;
        }
    }
    println!("{compared} instances of {} sweeps compared", files.len());
}

#[test]
fn the_planning_benchmarks_lhs_points_are_the_whole_hypercubes() {
    let path = repo("benches/plan-lhs-200k.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let spec = SweepSpec::parse(&text).unwrap();
    let ranges: Vec<_> = spec.axis.iter().map(|a| a.range.unwrap()).collect();
    let samples = *spec.samples.unwrap().get_ref() as usize;
    let seed = *spec.seed.unwrap().get_ref() as u64;
    let whole = latin_hypercube(&ranges, samples, seed);
    let plan = SweepPlan::from_file(&path).unwrap();
    assert_eq!(plan.len(), samples as u64);
    // Every id's values; the parameters through both routes for every 997th id.
    for id in 0..plan.len() {
        let inst = plan.instance(id).unwrap();
        let want: Vec<SweptValue> = whole
            .iter()
            .map(|c| SweptValue::Float(c[id as usize]))
            .collect();
        assert_eq!(inst.values, want, "instance {id}");
        if id % 997 == 0 || id == plan.len() - 1 {
            let reference = plan.instance_by_builder(id).unwrap();
            assert_eq!(inst, reference, "instance {id}");
        }
    }
}

/// A value of `dotted` other than the default's, of its type.
fn probe_value(dotted: &str) -> toml::Value {
    use toml::Value as V;
    let default = key(dotted).and_then(|k| k.default.clone());
    match (dotted, default) {
        ("pantograph.model", _) => V::String("chain".into()),
        ("catenary.model", _) => V::String("dynamic".into()),
        ("catenary.profile", _) => V::String("fem".into()),
        ("catenary.spans" | "catenary.modes", _) => V::Integer(7),
        ("train.pantograph_offsets", _) => V::Array(vec![V::Float(0.0), V::Integer(20)]),
        (_, Some(V::Float(x))) => V::Float(x * 1.5 + 0.25),
        (_, Some(V::Integer(i))) => V::Integer(i + 2),
        (_, Some(V::Boolean(b))) => V::Boolean(!b),
        (_, None) => V::Float(1234.5),
        (_, other) => panic!("{dotted}: no probe for {other:?}"),
    }
}

#[test]
fn each_typed_key_written_into_the_parameters_equals_the_builders() {
    let defaults = ParamsBuilder::defaults();
    // The physical rail's base: there `ei` and `k_support` are plain, K_max and K_min are not.
    let mut physical = ParamsBuilder::defaults();
    physical
        .set("catenary.ei", toml::Value::Float(3.0e5), "test")
        .unwrap();
    physical
        .set("catenary.k_support", toml::Value::Float(2.0e7), "test")
        .unwrap();
    let mut checked = Vec::new();
    for &key in TYPED_KEYS {
        let base = [&defaults, &physical]
            .into_iter()
            .find(|b| b.is_plain_key(key))
            .unwrap_or_else(|| panic!("{key} is plain on neither base"));
        let value = probe_value(key);
        let mut direct = base.assemble().unwrap();
        assert!(set_field(&mut direct, key, &value), "{key} = {value}");
        let mut b = base.clone();
        b.set(key, value.clone(), "test").unwrap();
        let built = b.assemble().unwrap();
        assert_eq!(
            format!("{direct:?}"),
            format!("{built:?}"),
            "{key} = {value}"
        );
        assert_ne!(
            format!("{direct:?}"),
            format!("{:?}", base.assemble().unwrap()),
            "{key}: the probe changed nothing"
        );
        checked.push(key);
    }
    assert_eq!(checked.len(), TYPED_KEYS.len());
    // Coupled keys stay off the typed route.
    assert!(!defaults.is_plain_key("catenary.ei"));
    assert!(!physical.is_plain_key("catenary.k_max"));
    let mut no_exc = ParamsBuilder::from_toml_str(
        &pantosweep::params::DEFAULT_COLLECTOR_TOML.replace("frame_excitation_mass = 10.607", ""),
        "test",
    )
    .unwrap();
    assert!(!no_exc.is_plain_key("pantograph.m_frame"));
    no_exc
        .set(
            "pantograph.frame_excitation_mass",
            toml::Value::Float(9.0),
            "test",
        )
        .unwrap();
    assert!(no_exc.is_plain_key("pantograph.m_frame"));
    // A value the field cannot hold leaves it to the builder's message.
    let mut p = defaults.assemble().unwrap();
    assert!(!set_field(
        &mut p,
        "simulation.skip_spans",
        &toml::Value::Integer(-1)
    ));
    assert!(!set_field(
        &mut p,
        "catenary.model",
        &toml::Value::String("rigid".into())
    ));
    assert!(!set_field(&mut p, "frame.l_ac", &toml::Value::Float(0.4)));
}

/// A 1000 × 1000 product over K_max and K_min in which only the last pair, id 999 999, has
/// K_max < K_min.
fn late_bad_sweep(dir: &Path) -> PathBuf {
    let list = |f: &dyn Fn(usize) -> f64| {
        (0..1000)
            .map(|i| format!("{:.1}", f(i)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let k_max = list(&|i| {
        if i < 999 {
            200_000.0 - 10.0 * i as f64
        } else {
            150_000.0
        }
    });
    let k_min = list(&|j| {
        if j < 999 {
            100_000.0 + j as f64
        } else {
            160_000.0
        }
    });
    let text = format!(
        "duration = 0.001\nskip = 0.0\n[[axis]]\nkey = \"catenary.k_max\"\nvalues = [{k_max}]\n\
         [[axis]]\nkey = \"catenary.k_min\"\nvalues = [{k_min}]\n"
    );
    let path = dir.join("late-bad.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_bad_instance_at_id_999999_fails_with_exit_2_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = late_bad_sweep(dir.path());
    let plan = SweepPlan::from_file(&sweep).unwrap();
    assert_eq!(plan.len(), 1_000_000);
    assert!(plan.instance(999_998).is_ok());
    let out = dir.path().join("r.parquet");
    let run = common::run_sweep(&sweep, &out, &[]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{err}");
    for needle in [
        "instance 999999",
        "catenary.k_max = 150000",
        "catenary.k_min = 160000",
        "must be ≥ catenary.k_min",
    ] {
        assert!(err.contains(needle), "`{needle}` missing from: {err}");
    }
    // Nothing written: no result file, no parts folder.
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        left,
        [std::ffi::OsString::from("late-bad.toml")],
        "{left:?}"
    );
}
