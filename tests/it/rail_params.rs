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
    let p = pantosweep::model::validated(&b).unwrap();
    let rail = RailSpec {
        ei: 12_000.0,
        mass_per_m: 0.0,
        span: 0.85,
        k_support: 5.5e4,
        m_support: 0.0,
    };
    let profile = stiffness_profile(&rail, &FemOptions::default()).unwrap();
    // The parameter set gives no K (the defaults' are not this rail's); the model's law holds
    // the FE extremes.
    assert_eq!((p.catenary.k_max, p.catenary.k_min), (None, None));
    let fe = *p.rail_stiffness().expect("a physical rail");
    assert_eq!((fe.k_max, fe.k_min), (profile.k_max, profile.k_min));
    assert_eq!(p.catenary().k_max(), profile.k_max);
    // The shipped example of docs/collector-and-rail.md and sweeps/rail-brackets.toml: close to the default collector.
    assert!(
        (fe.k_max / 1.2025e5 - 1.0).abs() < 1e-3 && (fe.k_min / 1.1830e5 - 1.0).abs() < 1e-3,
        "{fe:?}"
    );
    // A softer bracket lowers both.
    set(&mut b, "catenary.k_support", 3.0e4);
    let soft = pantosweep::model::validated(&b).unwrap();
    let soft = *soft.rail_stiffness().unwrap();
    assert!(soft.k_max < fe.k_max && soft.k_min < fe.k_min);
}

#[test]
fn the_two_rail_descriptions_cannot_be_mixed() {
    let text = format!(
        "{}\n",
        pantosweep::params::DEFAULT_COLLECTOR_TOML.replace(
            "[catenary]\n",
            "[catenary]\nei = 12000.0\nk_support = 55000.0\n"
        )
    );
    let err = ParamsBuilder::from_toml_str(&text, "mixed.toml")
        .unwrap()
        .build()
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("mixed.toml") && err.contains("catenary.k_max") && err.contains("either"),
        "{err}"
    );

    let mut b = ParamsBuilder::defaults();
    set(&mut b, "catenary.ei", 12_000.0);
    let err = b.build().unwrap_err().to_string();
    assert!(
        err.contains("catenary.ei") && err.contains("catenary.k_support"),
        "{err}"
    );

    let mut b = ParamsBuilder::defaults();
    set(&mut b, "catenary.ei", -5.0);
    set(&mut b, "catenary.k_support", 5.5e4);
    let err = pantosweep::model::validated(&b).unwrap_err().to_string();
    assert!(err.contains("catenary.ei") && err.contains("-5"), "{err}");
}

/// `catenary.profile = "fem"`: K(x) follows the FE profile through its cosine series.
#[test]
fn the_fe_profile_series_reproduces_the_fe_stiffness() {
    use pantosweep::model::catenary::Catenary;
    for (ei, k_support, span) in [
        (12_000.0, 5.5e4, 0.85),
        (72_450.0, 1.125e5, 3.0),
        (2_000.0, 3.0e4, 2.0),
    ] {
        let mut b = ParamsBuilder::defaults();
        set(&mut b, "catenary.ei", ei);
        set(&mut b, "catenary.k_support", k_support);
        set(&mut b, "catenary.span", span);
        b.set(
            "catenary.profile",
            toml::Value::String("fem".into()),
            "test",
        )
        .unwrap();
        let p = pantosweep::model::validated(&b).unwrap();
        let law = *p.catenary();
        let rail = p.catenary.rail().unwrap();
        let fe = stiffness_profile(&rail, &FemOptions::default()).unwrap();
        let mut worst: f64 = 0.0;
        for (x, k) in fe.x.iter().zip(&fe.k) {
            worst = worst.max((law.stiffness_at(*x) - k).abs() / k);
        }
        // Against the FE profile's own spread (K_max − K_min) the series is within a few %,
        // where the single cosine of Eq. 12 is off by the profile's non-cosine part.
        let spread = fe.k_max - fe.k_min;
        let cosine = Catenary {
            profile_terms: 0,
            lambda: fe.lambda,
            ..law
        };
        let mut worst_cosine: f64 = 0.0;
        for (x, k) in fe.x.iter().zip(&fe.k) {
            worst_cosine = worst_cosine.max((cosine.stiffness_at(*x) - k).abs() / k);
        }
        assert!(
            worst * fe.k0 < 0.02 * spread,
            "EI {ei}: series off by {worst:e} of K (spread {spread})"
        );
        assert!(
            worst <= worst_cosine,
            "EI {ei}: series {worst:e} vs cosine {worst_cosine:e}"
        );
    }
}

/// The cosine law is bit for bit Eq. 12 even in a lane group beside FE-profile instances.
#[test]
fn cosine_instances_are_unchanged_beside_fe_profile_lanes() {
    use pantosweep::engine::{cpu, Precision};
    let mut cosine = ParamsBuilder::defaults();
    set(&mut cosine, "simulation.duration", 2.0);
    let mut fem = cosine.clone();
    set(&mut fem, "catenary.ei", 12_000.0);
    set(&mut fem, "catenary.k_support", 5.5e4);
    fem.set(
        "catenary.profile",
        toml::Value::String("fem".into()),
        "test",
    )
    .unwrap();
    let (c, f) = (
        pantosweep::model::validated(&cosine).unwrap(),
        pantosweep::model::validated(&fem).unwrap(),
    );
    let mixed = cpu::run_linear(&[f.clone(), c.clone(), f], Precision::F64, &|_| {});
    let (alone, _) = cpu::run_single(&c, false);
    assert_eq!(mixed[1], alone);
    assert_ne!(mixed[0], alone);
}
