//! The key table (`pantosweep keys`): every key a parameter file accepts, each with a unit, and
//! none that it refuses.

use crate::common::pantosweep;
use pantosweep::params::fields::TYPED_KEYS;
use pantosweep::params::keys::keys;
use pantosweep::params::{Params, ParamsBuilder};
use std::collections::BTreeSet;

/// `pantosweep keys --json`, parsed.
fn keys_json(args: &[&str]) -> Vec<serde_json::Value> {
    let mut all = vec!["keys", "--json"];
    all.extend_from_slice(args);
    let out = pantosweep(&all, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("keys --json prints one JSON array")
}

#[test]
fn keys_json_lists_every_key_a_file_accepts_each_with_a_unit() {
    let listed = keys_json(&[]);
    let mut names = BTreeSet::new();
    for k in &listed {
        let dotted = format!(
            "{}.{}",
            k["section"].as_str().unwrap(),
            k["name"].as_str().unwrap()
        );
        let unit = k["unit"].as_str().unwrap_or("");
        assert!(!unit.is_empty(), "{dotted} has no unit: {k}");
        assert!(
            !k["doc"].as_str().unwrap_or("").is_empty(),
            "{dotted} has no meaning: {k}"
        );
        assert!(names.insert(dotted.clone()), "{dotted} listed twice");
        // The builder accepts it: its default, or a plausible value where it has none.
        let value = match &k["default"] {
            serde_json::Value::Null if k["kind"] == "integer" => "2".to_string(),
            serde_json::Value::Null => "1.0e5".to_string(),
            v => toml::Value::try_from(v).unwrap().to_string(),
        };
        let mut b = ParamsBuilder::defaults();
        b.set_assignment(&format!("{dotted}={value}"), "--set")
            .unwrap_or_else(|e| panic!("{dotted} = {value} refused: {e}"));
    }
    // What the parameter struct deserialises: serde names every field of a section when it
    // refuses an unknown one.
    let mut accepted = BTreeSet::new();
    for section in [
        "pantograph",
        "catenary",
        "track",
        "bogie",
        "simulation",
        "train",
        "frame",
    ] {
        let err = toml::from_str::<Params>(&format!("[{section}]\nno_such_key = 1\n"))
            .expect_err("an unknown field is refused")
            .to_string();
        let fields = err
            .split_once("expected one of ")
            // A section of one key: "expected `name`".
            .or_else(|| err.split_once("expected "))
            .unwrap_or_else(|| panic!("serde's message lists the fields: {err}"))
            .1;
        for field in fields.split(',').map(|f| f.trim().trim_matches('`')) {
            accepted.insert(format!("{section}.{}", field.trim_end_matches(['`', '\n'])));
        }
    }
    assert_eq!(
        names, accepted,
        "keys --json and the parameter struct's fields differ"
    );
    for typed in TYPED_KEYS {
        assert!(
            names.contains(*typed),
            "typed field {typed} is not in the key table"
        );
    }
    assert_eq!(keys().len(), listed.len());
}

#[test]
fn a_key_outside_the_table_is_refused() {
    let mut b = ParamsBuilder::defaults();
    let err = b
        .set_assignment("catenary.k_maxx=1", "--set")
        .unwrap_err()
        .to_string();
    assert!(err.contains("unknown key `catenary.k_maxx`"), "{err}");
    let err = b
        .set_assignment("catenary.k_supprt=1e5", "--set")
        .unwrap_err()
        .to_string();
    assert!(err.contains("did you mean `catenary.k_support`?"), "{err}");
    // Every key of the section is listed, those without a default too.
    for key in [
        "k_support",
        "ei",
        "mass_per_m",
        "spans",
        "modes",
        "contact_stiffness",
    ] {
        assert!(
            err.contains(&format!("catenary.{key}")),
            "{key} not listed: {err}"
        );
    }
    let err = b
        .set_assignment("catenary.stiffness=1e5", "--set")
        .unwrap_err()
        .to_string();
    assert!(!err.contains("did you mean"), "no key is near: {err}");
}

#[test]
fn keys_of_one_section_print_as_a_table_and_a_wrong_section_is_named() {
    let catenary = keys_json(&["catenary"]);
    assert!(catenary.iter().all(|k| k["section"] == "catenary"));
    assert!(catenary
        .iter()
        .any(|k| k["name"] == "k_max" && k["unit"] == "N/m"));
    let ei = catenary
        .iter()
        .find(|k| k["name"] == "ei")
        .expect("catenary.ei listed");
    assert!(ei["default"].is_null() && ei["extension"] == true, "{ei}");

    let out = pantosweep(&["keys", "bogie"], &[]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(text.starts_with("[bogie]\n"), "{text}");
    let mass = text
        .lines()
        .find(|l| l.contains(" mass "))
        .expect("bogie.mass listed");
    assert!(mass.contains("14000") && mass.contains("kg"), "{mass}");

    let out = pantosweep(&["keys", "bogy"], &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("bogy") && err.contains("bogie"), "{err}");
}
