//! Tests of the conductor-rail finite-element model.

use crate::common::rel;
use pantosweep::model::rail_fem::*;

fn rigid_single_span() -> (RailSpec, FemOptions) {
    let rail = RailSpec {
        k_support: f64::INFINITY,
        ..example_rail()
    };
    let opts = FemOptions {
        spans: 1,
        elements_per_span: 16,
        samples_per_span: 64,
    };
    (rail, opts)
}

#[test]
fn simply_supported_span_matches_closed_form() {
    let (rail, opts) = rigid_single_span();
    let (ei, l) = (rail.ei, rail.span);

    // Point stiffness at mid-span: 48 EI / L³.
    let k_mid = point_stiffness(&rail, &opts, l / 2.0).unwrap();
    let k_exact = 48.0 * ei / l.powi(3);
    assert!(
        rel(k_mid, k_exact) < 1e-3,
        "K(L/2) = {k_mid}, 48EI/L³ = {k_exact}"
    );

    // Deflection curve under a unit mid-span load: w(x) = F x (3L² − 4x²) / (48 EI), x ≤ L/2.
    let (xs, ws) = deflection_curve(&rail, &opts, l / 2.0).unwrap();
    assert_eq!(xs.len(), opts.elements_per_span + 1);
    let w_mid = l.powi(3) / (48.0 * ei);
    let mut checked = 0;
    for (&x, &w) in xs.iter().zip(&ws) {
        if x > l / 2.0 + 1e-12 {
            continue;
        }
        let exact = x * (3.0 * l * l - 4.0 * x * x) / (48.0 * ei);
        assert!(
            (w - exact).abs() <= 1e-3 * exact.abs().max(1e-6 * w_mid),
            "w({x}) = {w}, closed form {exact}"
        );
        checked += 1;
    }
    assert_eq!(checked, opts.elements_per_span / 2 + 1);
    // Symmetric about mid-span.
    let n = ws.len();
    for j in 0..n {
        assert!((ws[j] - ws[n - 1 - j]).abs() <= 1e-9 * w_mid);
    }

    // Off-centre loads, also between nodes: K(a) = 3 EI L / (a² b²).
    for &a in &[0.1 * l, 0.3 * l, 0.37 * l, 0.8 * l] {
        let b = l - a;
        let k = point_stiffness(&rail, &opts, a).unwrap();
        let exact = 3.0 * ei * l / (a * a * b * b);
        assert!(rel(k, exact) < 1e-3, "K({a}) = {k}, closed form {exact}");
    }

    // Loads inside coarse elements: the element bubble keeps the point stiffness exact.
    for &ne in &[1, 3] {
        let coarse = FemOptions {
            elements_per_span: ne,
            ..opts
        };
        for &a in &[0.25 * l, 0.5 * l, 0.61 * l] {
            let b = l - a;
            let k = point_stiffness(&rail, &coarse, a).unwrap();
            let exact = 3.0 * ei * l / (a * a * b * b);
            assert!(
                rel(k, exact) < 1e-3,
                "{ne} elements: K({a}) = {k}, exact {exact}"
            );
        }
    }

    // Rigid supports: infinite stiffness on the support.
    assert!(point_stiffness(&rail, &opts, 0.0).unwrap().is_infinite());
}

#[test]
fn mesh_convergence_of_k_min() {
    let rail = example_rail();
    let mut prev: Option<StiffnessProfile> = None;
    for &ne in &[2, 4, 8, 16, 32] {
        let opts = FemOptions {
            elements_per_span: ne,
            ..FemOptions::default()
        };
        let p = stiffness_profile(&rail, &opts).unwrap();
        if let Some(q) = &prev {
            assert!(
                rel(p.k_min, q.k_min) < 1e-3,
                "{ne} elements: k_min {} vs {}",
                p.k_min,
                q.k_min
            );
            assert!(rel(p.k_max, q.k_max) < 1e-3);
            // The whole profile converges, also at samples between nodes.
            for i in 0..p.k.len() {
                assert!(
                    rel(p.k[i], q.k[i]) < 1e-3,
                    "{ne} elements, x = {}: {} vs {}",
                    p.x[i],
                    p.k[i],
                    q.k[i]
                );
            }
        }
        prev = Some(p);
    }
}

#[test]
fn middle_span_is_free_of_end_effects() {
    let rail = example_rail();
    let p7 = stiffness_profile(&rail, &FemOptions::default()).unwrap();
    let p11 = stiffness_profile(
        &rail,
        &FemOptions {
            spans: 11,
            ..FemOptions::default()
        },
    )
    .unwrap();
    assert!(
        rel(p7.k_max, p11.k_max) < 5e-3,
        "{} {}",
        p7.k_max,
        p11.k_max
    );
    assert!(
        rel(p7.k_min, p11.k_min) < 5e-3,
        "{} {}",
        p7.k_min,
        p11.k_min
    );
    // Symmetric middle span: K(0) = K(L).
    assert!(rel(p7.k[0], *p7.k.last().unwrap()) < 1e-9);
}

#[test]
fn stiff_supports_approach_rigid_and_soft_supports_lower_k_max() {
    let base = example_rail();
    let opts = FemOptions::default();
    let (ei, l) = (base.ei, base.span);
    let k_ref = 48.0 * ei / l.powi(3);

    let rigid = stiffness_profile(
        &RailSpec {
            k_support: f64::INFINITY,
            ..base
        },
        &opts,
    )
    .unwrap();
    let stiff = stiffness_profile(
        &RailSpec {
            k_support: 1e6 * k_ref,
            ..base
        },
        &opts,
    )
    .unwrap();
    assert!(rigid.k_max.is_infinite());
    assert!(rigid.k_min.is_finite() && rigid.k_min > k_ref);
    assert!(rel(stiff.k_min, rigid.k_min) < 5e-3);
    // Away from the supports the profiles agree sample by sample.
    let n = opts.samples_per_span;
    for i in 1..n {
        assert!(
            rel(stiff.k[i], rigid.k[i]) < 5e-3,
            "x = {}: {} vs rigid {}",
            stiff.x[i],
            stiff.k[i],
            rigid.k[i]
        );
    }

    // Softening the brackets lowers k_max (and k_min) monotonically; the bracket spring is in
    // parallel with the rest of the rail, which at a support is softer than a fixed–fixed span
    // of 2L between rigid supports (192 EI / (2L)³ = 24 EI / L³).
    let mut prev = stiff.clone();
    for &ks in &[1e8, 1e7, 1e6, 3e5, 1.125e5, 5e4, 2e4, 5e3] {
        let p = stiffness_profile(
            &RailSpec {
                k_support: ks,
                ..base
            },
            &opts,
        )
        .unwrap();
        assert!(
            p.k_max < prev.k_max,
            "k_support {ks}: k_max {} !< {}",
            p.k_max,
            prev.k_max
        );
        assert!(p.k_min < prev.k_min);
        assert!(p.k_max < stiff.k_max);
        assert!(p.k_max > ks, "k_max {} <= k_support {ks}", p.k_max);
        assert!(p.k_max <= ks + 24.0 * ei / l.powi(3));
        prev = p;
    }
}

#[test]
fn cosine_fit_matches_profile_extremes() {
    let rail = example_rail();
    let opts = FemOptions::default();
    let p = stiffness_profile(&rail, &opts).unwrap();
    let l = rail.span;
    let n = opts.samples_per_span;
    assert_eq!(p.x.len(), n + 1);
    assert_eq!(p.k.len(), n + 1);
    assert_eq!(p.x[0], 0.0);
    assert!(rel(p.x[n], l) < 1e-12);

    let max = p.k.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = p.k.iter().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(p.k_max, max);
    assert_eq!(p.k_min, min);
    assert!(rel(p.k0, (max + min) / 2.0) < 1e-12);
    assert!(rel(p.lambda, (max - min) / (max + min)) < 1e-12);
    assert!(rel(p.cosine_fit(0.0), p.k_max) < 1e-9);
    assert!(rel(p.cosine_fit(l), p.k_max) < 1e-9);
    assert!(rel(p.cosine_fit(l / 2.0), p.k_min) < 1e-9);
    assert!(rel(p.cosine_fit(5.0 * l / 2.0), p.k_min) < 1e-9);

    // Max at a support, min at mid-span, for the example rail.
    let imax = (0..=n).max_by(|&a, &b| p.k[a].total_cmp(&p.k[b])).unwrap();
    let imin = (0..=n).min_by(|&a, &b| p.k[a].total_cmp(&p.k[b])).unwrap();
    assert!(imax == 0 || imax == n, "max at x = {}", p.x[imax]);
    assert_eq!(imin, n / 2, "min at x = {}", p.x[imin]);
    // K decreases monotonically from the support to mid-span.
    for i in 0..n / 2 {
        assert!(p.k[i + 1] < p.k[i]);
    }

    // The example rail gives the default collector's catenary values.
    assert!(rel(p.k_max, 1.4e5) < 0.03, "k_max = {}", p.k_max);
    assert!(rel(p.k_min, 1.0e5) < 0.03, "k_min = {}", p.k_min);
    assert!((0.15..0.19).contains(&p.lambda), "lambda = {}", p.lambda);
}

#[test]
fn interpolation_is_periodic_and_linear() {
    let p = stiffness_profile(&example_rail(), &FemOptions::default()).unwrap();
    let l = p.rail.span;
    for i in 0..p.x.len() {
        assert!(rel(p.interpolate(p.x[i]), p.k[i]) < 1e-12);
    }
    for i in 0..p.x.len() - 1 {
        let xm = 0.5 * (p.x[i] + p.x[i + 1]);
        let km = 0.5 * (p.k[i] + p.k[i + 1]);
        assert!(rel(p.interpolate(xm), km) < 1e-9);
        assert!(rel(p.interpolate(xm + 3.0 * l), km) < 1e-9);
        assert!(rel(p.interpolate(xm - 2.0 * l), km) < 1e-9);
    }
    // Sampled profile close to an exact evaluation between samples.
    let fem = RailFem::new(&example_rail(), &FemOptions::default()).unwrap();
    let x = 0.2345 * l;
    assert!(rel(p.interpolate(x + l), fem.stiffness_at(x).unwrap()) < 1e-3);
}

#[test]
fn example_rail_numbers() {
    let rail = example_rail();
    let p = stiffness_profile(&rail, &FemOptions::default()).unwrap();
    let f = first_span_frequency_hz(&rail, &FemOptions::default()).unwrap();
    println!(
        "example rail: EI = {} N·m², L = {} m, k_support = {} N/m, m = {} kg/m, m_support = {} kg",
        rail.ei, rail.span, rail.k_support, rail.mass_per_m, rail.m_support
    );
    println!(
        "  Kmax = {:.5e} N/m, Kmin = {:.5e} N/m, K0 = {:.5e} N/m, lambda = {:.5}, f1 = {:.3} Hz",
        p.k_max, p.k_min, p.k0, p.lambda, f
    );
    // The numbers written into example_rail's doc comment.
    assert!(rel(p.k_max, 1.4032e5) < 5e-4);
    assert!(rel(p.k_min, 0.9998e5) < 5e-4);
    assert!(rel(p.k0, 1.2015e5) < 5e-4);
    assert!((p.lambda - 0.1679).abs() < 5e-4);
}

#[test]
fn first_frequency_of_rigidly_supported_spans() {
    let rail = RailSpec {
        k_support: f64::INFINITY,
        ..example_rail()
    };
    let opts = FemOptions::default();
    let f = first_span_frequency_hz(&rail, &opts).unwrap();
    let l = rail.span;
    let exact = std::f64::consts::PI / (2.0 * l * l) * (rail.ei / rail.mass_per_m).sqrt();
    assert!(rel(f, exact) < 1e-3, "f = {f}, exact {exact}");
    // Elastic brackets and bracket masses lower it.
    let f_el = first_span_frequency_hz(&example_rail(), &opts).unwrap();
    assert!(f_el < f);
    let heavier = RailSpec {
        m_support: 30.0,
        ..example_rail()
    };
    assert!(first_span_frequency_hz(&heavier, &opts).unwrap() < f_el);
    let massless = RailSpec {
        mass_per_m: 0.0,
        ..example_rail()
    };
    assert!(matches!(
        first_span_frequency_hz(&massless, &opts),
        Err(FemError::InvalidSpec {
            field: "mass_per_m",
            ..
        })
    ));
}

#[test]
fn invalid_specs_name_the_field() {
    let opts = FemOptions::default();
    let good = example_rail();
    let cases: Vec<(RailSpec, &str)> = vec![
        (RailSpec { ei: 0.0, ..good }, "ei"),
        (RailSpec { ei: -1.0, ..good }, "ei"),
        (
            RailSpec {
                ei: f64::NAN,
                ..good
            },
            "ei",
        ),
        (
            RailSpec {
                ei: f64::INFINITY,
                ..good
            },
            "ei",
        ),
        (RailSpec { span: 0.0, ..good }, "span"),
        (RailSpec { span: -3.0, ..good }, "span"),
        (
            RailSpec {
                span: f64::INFINITY,
                ..good
            },
            "span",
        ),
        (
            RailSpec {
                k_support: 0.0,
                ..good
            },
            "k_support",
        ),
        (
            RailSpec {
                k_support: -5.0,
                ..good
            },
            "k_support",
        ),
        (
            RailSpec {
                k_support: f64::NAN,
                ..good
            },
            "k_support",
        ),
        (
            RailSpec {
                mass_per_m: -1.0,
                ..good
            },
            "mass_per_m",
        ),
        (
            RailSpec {
                m_support: f64::NAN,
                ..good
            },
            "m_support",
        ),
    ];
    for (rail, field) in cases {
        let err = stiffness_profile(&rail, &opts).unwrap_err();
        match &err {
            FemError::InvalidSpec { field: f, .. } => assert_eq!(*f, field),
            other => panic!("{field}: unexpected error {other:?}"),
        }
        let msg = err.to_string();
        assert!(msg.contains(field), "message {msg:?} does not name {field}");
    }
    let msg = stiffness_profile(&RailSpec { ei: -2.5, ..good }, &opts)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("-2.5"), "{msg}");

    // A rigid support is valid.
    assert!(stiffness_profile(
        &RailSpec {
            k_support: f64::INFINITY,
            ..good
        },
        &opts
    )
    .is_ok());

    let bad_opts: Vec<(FemOptions, &str)> = vec![
        (FemOptions { spans: 0, ..opts }, "spans"),
        (FemOptions { spans: 4, ..opts }, "spans"),
        (
            FemOptions {
                elements_per_span: 0,
                ..opts
            },
            "elements_per_span",
        ),
        (
            FemOptions {
                samples_per_span: 1,
                ..opts
            },
            "samples_per_span",
        ),
    ];
    for (o, field) in bad_opts {
        let err = stiffness_profile(&good, &o).unwrap_err();
        match &err {
            FemError::InvalidOptions { field: f, .. } => assert_eq!(*f, field),
            other => panic!("{field}: unexpected error {other:?}"),
        }
        assert!(err.to_string().contains(field));
    }

    // Loads outside the span.
    for x in [-0.1, good.span + 0.1, f64::NAN] {
        assert!(matches!(
            point_stiffness(&good, &opts, x),
            Err(FemError::LoadOutsideSpan { .. })
        ));
    }
}
