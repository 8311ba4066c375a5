//! The rail given physically in `[catenary]`: K_max and K_min come from the finite-element
//! model, the two descriptions cannot be mixed, and the faults name their keys.

use pantosweep::model::rail_fem::{stiffness_profile, FemOptions, RailSpec};
use pantosweep::params::ParamsBuilder;

fn set(b: &mut ParamsBuilder, key: &str, v: f64) {
    b.set(key, toml::Value::Float(v), "test").unwrap();
}

#[test]
fn a_physical_rail_gives_the_fe_extremes() {
    let mut b = ParamsBuilder::defaults();
    set(&mut b, "catenary.ei", 12_000.0);
    set(&mut b, "catenary.k_support", 5.5e4);
    set(&mut b, "catenary.span", 0.85);
    let p = b.build().unwrap();
    let rail = RailSpec { ei: 12_000.0, mass_per_m: 0.0, span: 0.85, k_support: 5.5e4, m_support: 0.0 };
    let profile = stiffness_profile(&rail, &FemOptions::default()).unwrap();
    assert_eq!(p.catenary.k_max, profile.k_max);
    assert_eq!(p.catenary.k_min, profile.k_min);
    // The shipped example of README and sweeps/rail-brackets.toml: close to the default collector.
    assert!((p.catenary.k_max / 1.2025e5 - 1.0).abs() < 1e-3 && (p.catenary.k_min / 1.1830e5 - 1.0).abs() < 1e-3, "{:?}", p.catenary);
    // A softer bracket lowers both.
    set(&mut b, "catenary.k_support", 3.0e4);
    let soft = b.build().unwrap();
    assert!(soft.catenary.k_max < p.catenary.k_max && soft.catenary.k_min < p.catenary.k_min);
}

#[test]
fn the_two_rail_descriptions_cannot_be_mixed() {
    let text = format!(
        "{}\n",
        pantosweep::params::DEFAULT_COLLECTOR_TOML.replace("[catenary]\n", "[catenary]\nei = 12000.0\nk_support = 55000.0\n")
    );
    let err = ParamsBuilder::from_toml_str(&text, "mixed.toml").unwrap().build().unwrap_err().to_string();
    assert!(err.contains("mixed.toml") && err.contains("catenary.k_max") && err.contains("either"), "{err}");

    let mut b = ParamsBuilder::defaults();
    set(&mut b, "catenary.ei", 12_000.0);
    let err = b.build().unwrap_err().to_string();
    assert!(err.contains("catenary.ei") && err.contains("catenary.k_support"), "{err}");

    let mut b = ParamsBuilder::defaults();
    set(&mut b, "catenary.ei", -5.0);
    set(&mut b, "catenary.k_support", 5.5e4);
    let err = b.build().unwrap_err().to_string();
    assert!(err.contains("catenary.ei") && err.contains("-5"), "{err}");
}
