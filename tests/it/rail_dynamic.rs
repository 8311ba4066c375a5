//! Tests of the dynamic rail (modal reduction of the beam on brackets) and of the coupled
//! collector-chain step on it. Run with `--nocapture` for the tables.

use crate::common;
use crate::common::rel;

use common::{metro, metro_chain};
use pantosweep::integrate::coupled::*;
use pantosweep::model::chain::ChainSpec;
use pantosweep::model::rail_dynamic::*;
use pantosweep::model::rail_fem::{FemOptions, RailFem, RailSpec};
use pantosweep::model::RailBank;
use std::f64::consts::PI;
use std::sync::Arc;

/// One span of length `l`, rigid brackets at both ends: a simply supported beam, undamped.
fn simply_supported(l: f64, elements: usize, modes: usize) -> DynamicRailSpec {
    DynamicRailSpec {
        spans: 1,
        span: l,
        k_support: f64::INFINITY,
        m_support: 0.0,
        joint_mass: 0.0,
        joint_spacing: 0.0,
        rayleigh_alpha: 0.0,
        rayleigh_beta: 0.0,
        gravity: 0.0,
        ..metro(1, elements, modes)
    }
}

#[test]
fn simply_supported_frequencies_match_closed_form_with_order_four_in_mesh() {
    let l = 8.0;
    let spec = simply_supported(l, 40, 6);
    let rail = DynamicRail::new(&spec).unwrap();
    let exact = |n: usize| (n as f64 * PI / l).powi(2) * (spec.ei / spec.mass_per_m).sqrt();
    println!("mode  omega_FE [rad/s]  omega_exact  rel. error  (40 elements)");
    for n in 1..=4 {
        let e = rel(rail.omegas()[n - 1], exact(n));
        println!(
            "{n:4}  {:16.9}  {:11.6}  {e:10.3e}",
            rail.omegas()[n - 1],
            exact(n)
        );
        assert!(e <= 1e-4, "mode {n}: relative error {e}");
    }
    println!("elements  err(mode 1)  err(mode 2)  order 1  order 2");
    let mut prev: Option<[f64; 2]> = None;
    for ne in [5, 10, 20] {
        let r = DynamicRail::new(&simply_supported(l, ne, 2)).unwrap();
        let err = [rel(r.omegas()[0], exact(1)), rel(r.omegas()[1], exact(2))];
        let orders = prev.map(|p| [(p[0] / err[0]).log2(), (p[1] / err[1]).log2()]);
        println!("{ne:8}  {:11.3e}  {:11.3e}  {orders:?}", err[0], err[1]);
        if let Some(o) = orders {
            for order in o {
                assert!(
                    (3.7..=4.3).contains(&order),
                    "mesh order {order}, expected ≈ 4"
                );
            }
        }
        prev = Some(err);
    }
}

#[test]
fn all_modes_static_compliance_equals_the_static_fe_rail() {
    // The same rail as rail_fem's: brackets at every support, ends included. The masses (brackets
    // and joints) change the modes but not Σ φ² / ω² = K⁻¹.
    let fem_rail = RailSpec {
        ei: 2.69e5,
        mass_per_m: 7.25,
        span: 8.0,
        k_support: 6e4,
        m_support: 7.0,
    };
    let opts = FemOptions {
        spans: 7,
        elements_per_span: 8,
        samples_per_span: 8,
    };
    let fem = RailFem::new(&fem_rail, &opts).unwrap();
    let mut spec = metro(7, 8, 0);
    spec.modes = spec.free_dofs();
    let rail = DynamicRail::new(&spec).unwrap();
    let x0 = 3.0 * spec.span;
    println!("x in span [m]  c_modal [m/N]  c_fem [m/N]  rel. difference");
    for frac in [0.0, 0.1, 0.25, 0.37, 0.5, 0.81, 1.0] {
        let x = frac * spec.span;
        let c = rail.modal_static_compliance(x0 + x);
        let c_fem = fem.compliance_at(x).unwrap();
        let d = rel(c, c_fem);
        println!("{x:13.3}  {c:13.6e}  {c_fem:11.6e}  {d:.2e}");
        assert!(d <= 1e-6, "compliance at x = {x}: modal {c}, FE {c_fem}");
    }
    // Without the bubble (mid-element) the modal interpolation alone is not the FE compliance.
    let x = 2.5 * spec.span / spec.elements_per_span as f64;
    let nodal = rail.modal_static_compliance(x0 + x) - rail.bubble_compliance(x0 + x);
    assert!(rel(nodal, fem.compliance_at(x).unwrap()) > 1e-5);

    // Truncation: the static compliance converges from below as modes are added.
    println!("modes  c_modal(mid-span)/c_fem");
    let c_mid = fem.compliance_at(spec.span / 2.0).unwrap();
    let mut last = 0.0;
    for modes in [7, 14, 28, 56, spec.free_dofs()] {
        let r = DynamicRail::new(&DynamicRailSpec { modes, ..spec }).unwrap();
        let ratio = r.modal_static_compliance(x0 + spec.span / 2.0) / c_mid;
        println!("{modes:5}  {ratio:.9}");
        assert!(ratio >= last - 1e-12 && ratio <= 1.0 + 1e-9);
        last = ratio;
    }
}

/// Frýba (1972), constant force F at speed V over a simply supported beam, undamped, from rest:
/// w(x,t) = Σ_n 2FL³/(n⁴π⁴EI) · [sin(nΩt) − α_n sin(ω_n t)] / (1 − α_n²) · sin(nπx/L),
/// Ω = πV/L, α_n = nΩ/ω_n, for 0 ≤ t ≤ L/V.
fn fryba(f: f64, l: f64, ei: f64, mu: f64, v: f64, x: f64, t: f64) -> f64 {
    let omega = PI * v / l;
    (1..400)
        .map(|n| {
            let nf = n as f64;
            let wn = (nf * PI / l).powi(2) * (ei / mu).sqrt();
            let an = nf * omega / wn;
            2.0 * f * l.powi(3) / (nf.powi(4) * PI.powi(4) * ei) / (1.0 - an * an)
                * ((nf * omega * t).sin() - an * (wn * t).sin())
                * (nf * PI * x / l).sin()
        })
        .sum()
}

#[test]
fn moving_force_on_simply_supported_beam_matches_fryba_series() {
    let l = 10.0;
    let spec = simply_supported(l, 20, 20);
    let rail = Arc::new(DynamicRail::new(&spec).unwrap());
    let omega1 = rail.omegas()[0];
    let speed = 0.5 * omega1 * l / PI; // α_1 = 0.5: well inside the dynamic range
    let (force, dt) = (1000.0, 2e-4);
    let steps = (l / speed / dt).floor() as usize;
    let modal = ModalNewmark::new(Arc::clone(&rail), dt).unwrap();
    let mut s = ModalState::rest(rail.modes());
    let (mut peak, mut worst) = (0.0f64, 0.0f64);
    println!("t [s]     w_FE(L/2) [mm]  w_Fryba(L/2) [mm]");
    for k in 1..=steps {
        let t = k as f64 * dt;
        modal.step_force(&mut s, speed * t, force);
        let w = modal.deflection(&s, l / 2.0);
        let exact = fryba(force, l, spec.ei, spec.mass_per_m, speed, l / 2.0, t);
        peak = peak.max(exact.abs());
        worst = worst.max((w - exact).abs());
        if k % (steps / 8) == 0 {
            println!("{t:.4}  {:14.6}  {:17.6}", w * 1e3, exact * 1e3);
        }
    }
    let static_mid = force * l.powi(3) / (48.0 * spec.ei);
    println!(
        "peak {peak:.6e} m (static {static_mid:.6e} m), max error / peak = {:.2e}",
        worst / peak
    );
    assert!(peak > 1.1 * static_mid, "the case must be dynamic");
    assert!(worst <= 1e-3 * peak, "max error {worst} vs peak {peak}");
}

#[test]
fn rayleigh_damping_ratios_and_bracket_dampers() {
    let spec = metro(5, 6, 24);
    let rail = DynamicRail::new(&spec).unwrap();
    let (a, b) = (spec.rayleigh_alpha, spec.rayleigh_beta);
    println!("mode  omega [rad/s]  zeta          alpha/2w + beta w/2");
    for j in [0, 17] {
        let w = rail.omegas()[j];
        let expected = a / (2.0 * w) + b * w / 2.0;
        let z = rail.damping_ratios()[j];
        println!("{j:4}  {w:13.5}  {z:.10e}  {expected:.10e}");
        assert!(rel(z, expected) <= 1e-10, "mode {j}: {z} vs {expected}");
    }
    assert!(
        rail.damping_coupling() <= 1e-9,
        "{}",
        rail.damping_coupling()
    );

    // Bracket dampers: the kept diagonal is c Σ_brackets φ_j(x_b)² / (2 ω_j) on top of Rayleigh,
    // read here through the mode table and shape functions at the brackets.
    let damped = DynamicRailSpec {
        c_support: 40.0,
        ..spec
    };
    let rail_c = DynamicRail::new(&damped).unwrap();
    let mut phi = vec![0.0; rail_c.modes()];
    let mut share = vec![0.0; rail_c.modes()];
    for jb in 0..=spec.spans {
        rail_c.deflection_weights(jb as f64 * spec.span, &mut phi);
        for (s, p) in share.iter_mut().zip(&phi) {
            *s += damped.c_support * p * p;
        }
    }
    for (j, sh) in share.iter().enumerate() {
        let w = rail_c.omegas()[j];
        let expected = a / (2.0 * w) + b * w / 2.0 + sh / (2.0 * w);
        assert!(rel(rail_c.damping_ratios()[j], expected) <= 1e-10);
    }
    let coupling = rail_c.damping_coupling();
    println!(
        "bracket dampers {} N·s/m: dropped coupling max |c_jk|/sqrt(c_jj c_kk) = {coupling:.3e}",
        damped.c_support
    );
    assert!(coupling > 1e-6 && coupling <= 1.0);
}

#[test]
fn gravity_sag_of_an_interior_span_is_the_clamped_beam() {
    // Long continuous beam, brackets held at design height: the middle span is clamped–clamped.
    let spec = DynamicRailSpec {
        joint_mass: 0.0,
        ..metro(21, 8, 4)
    };
    let rail = DynamicRail::new(&spec).unwrap();
    let (l, ei) = (spec.span, spec.ei);
    let q = spec.mass_per_m * spec.gravity;
    let x0 = 10.0 * l;
    let mid = rail.static_sag(x0 + l / 2.0);
    let exact = -q * l.powi(4) / (384.0 * ei);
    println!("mid-span sag {mid:.9e} m, qL⁴/384EI = {exact:.9e} m");
    assert!(rel(mid, exact) <= 1e-3);
    // Between nodes, the element bubble completes the cubic interpolation: the clamped beam's
    // w(x) = q x² (L − x)² / (24 EI) anywhere.
    for frac in [0.07, 0.3, 0.43] {
        let x = frac * l;
        let exact = -q * x * x * (l - x).powi(2) / (24.0 * ei);
        assert!(rel(rail.static_sag(x0 + x), exact) <= 1e-3, "x = {x}");
    }
    let mean = rail.mean_static_sag(x0, x0 + l).unwrap();
    assert!(
        rel(mean, -q * l.powi(4) / (720.0 * ei)) <= 1e-3,
        "mean sag {mean}"
    );
    assert_eq!(rail.static_sag(x0), 0.0, "brackets at design height");

    // Joints at every half span, mid-span one inside an element (5 per span): + P L³ / (192 EI).
    let joints = DynamicRailSpec {
        joint_mass: 2.84,
        joint_spacing: l / 2.0,
        elements_per_span: 5,
        ..spec
    };
    let rail_j = DynamicRail::new(&joints).unwrap();
    let p = joints.joint_mass * joints.gravity;
    let exact = -(q * l.powi(4) / 384.0 + p * l.powi(3) / 192.0) / ei;
    let mid = rail_j.static_sag(x0 + l / 2.0);
    println!("with joints: {mid:.9e} m, closed form {exact:.9e} m");
    assert!(rel(mid, exact) <= 1e-3);
}

fn bad_field(spec: DynamicRailSpec) -> String {
    let err = DynamicRail::new(&spec).unwrap_err();
    err.to_string()
}

#[test]
fn bad_specs_name_the_field() {
    let ok = metro(3, 4, 10);
    let cases: Vec<(&str, DynamicRailSpec)> = vec![
        ("spans", DynamicRailSpec { spans: 0, ..ok }),
        ("span", DynamicRailSpec { span: -8.0, ..ok }),
        ("ei", DynamicRailSpec { ei: 0.0, ..ok }),
        (
            "mass_per_m",
            DynamicRailSpec {
                mass_per_m: f64::NAN,
                ..ok
            },
        ),
        (
            "k_support",
            DynamicRailSpec {
                k_support: 0.0,
                ..ok
            },
        ),
        (
            "m_support",
            DynamicRailSpec {
                m_support: -1.0,
                ..ok
            },
        ),
        (
            "c_support",
            DynamicRailSpec {
                c_support: f64::INFINITY,
                ..ok
            },
        ),
        (
            "joint_mass",
            DynamicRailSpec {
                joint_mass: -2.0,
                ..ok
            },
        ),
        (
            "joint_spacing",
            DynamicRailSpec {
                joint_spacing: -12.0,
                ..ok
            },
        ),
        (
            "rayleigh_alpha",
            DynamicRailSpec {
                rayleigh_alpha: -0.1,
                ..ok
            },
        ),
        (
            "rayleigh_beta",
            DynamicRailSpec {
                rayleigh_beta: f64::NAN,
                ..ok
            },
        ),
        (
            "gravity",
            DynamicRailSpec {
                gravity: -9.81,
                ..ok
            },
        ),
        (
            "elements_per_span",
            DynamicRailSpec {
                elements_per_span: 0,
                ..ok
            },
        ),
        (
            "elements_per_span",
            DynamicRailSpec {
                spans: 500,
                elements_per_span: 8,
                ..ok
            },
        ),
        ("modes", DynamicRailSpec { modes: 0, ..ok }),
        (
            "modes",
            DynamicRailSpec {
                modes: ok.free_dofs() + 1,
                ..ok
            },
        ),
    ];
    for (field, spec) in cases {
        let msg = bad_field(spec);
        println!("{msg}");
        assert!(msg.contains(&format!("`{field}`")), "{field}: {msg}");
    }
    assert!(DynamicRail::new(&DynamicRailSpec {
        modes: ok.free_dofs(),
        ..ok
    })
    .is_ok());
    let rigid = DynamicRailSpec {
        k_support: f64::INFINITY,
        ..ok
    };
    assert_eq!(rigid.free_dofs(), ok.free_dofs() - (ok.spans + 1));

    let rail = Arc::new(DynamicRail::new(&ok).unwrap());
    let window = rail.mean_static_sag(-1.0, 8.0).unwrap_err().to_string();
    assert!(window.contains("window start"), "{window}");
    let window = rail.mean_static_sag(0.0, 1e3).unwrap_err().to_string();
    assert!(window.contains("window end"), "{window}");

    let chain_err = |c: ChainSpec| {
        CoupledCoefficients::new(&c, BaseExcitation::Head, Arc::clone(&rail), 8e4, 1e-4, 0.0)
            .unwrap_err()
            .to_string()
    };
    let c = metro_chain();
    let m = chain_err(ChainSpec {
        masses: vec![],
        ..c.clone()
    });
    assert!(m.contains("`pantograph.masses`"), "{m}");
    let m = chain_err(ChainSpec {
        stiffnesses: vec![1.0, 2.0],
        ..c.clone()
    });
    assert!(m.contains("`pantograph.stiffnesses`"), "{m}");
    let m = chain_err(ChainSpec {
        dampings: vec![1.0, -2.0, 3.0],
        ..c.clone()
    });
    assert!(m.contains("`pantograph.dampings`"), "{m}");
    let m = chain_err(ChainSpec {
        masses: vec![1.0, 0.0, 3.0],
        ..c.clone()
    });
    assert!(m.contains("`pantograph.masses`"), "{m}");
    let m = chain_err(ChainSpec {
        static_force: f64::NAN,
        ..c.clone()
    });
    assert!(m.contains("`pantograph.static_force`"), "{m}");
    let m = CoupledCoefficients::new(&c, BaseExcitation::Head, Arc::clone(&rail), 0.0, 1e-4, 0.0)
        .unwrap_err();
    assert!(m.to_string().contains("`contact_stiffness`"), "{m}");
    let m = CoupledCoefficients::new(&c, BaseExcitation::Head, Arc::clone(&rail), 8e4, 0.0, 0.0)
        .unwrap_err();
    assert!(m.to_string().contains("`dt`"), "{m}");
}

#[test]
fn a_rail_bank_builds_each_rail_once_and_a_new_bank_again() {
    let spec = metro(3, 4, 8);
    let bank = RailBank::new();
    let a = bank.dynamic(&spec).unwrap();
    let b = bank.dynamic(&spec).unwrap();
    assert!(Arc::ptr_eq(&a, &b));
    let c = bank.dynamic(&DynamicRailSpec { modes: 9, ..spec }).unwrap();
    assert!(!Arc::ptr_eq(&a, &c));
    assert_eq!(bank.dynamic_rails(), 2);
    // Nothing is kept beyond the bank: another bank builds the rail anew.
    let d = RailBank::new().dynamic(&spec).unwrap();
    assert!(!Arc::ptr_eq(&a, &d));
    assert_eq!(a.omegas(), d.omegas());
    // The table is laid out [element][mode][4] and the weights go through the shape functions.
    let (e, xi) = a.shape_at(1.3 * spec.span);
    let n = a.shape_functions(xi);
    let block = a.element_modes(e);
    let mut phi = vec![0.0; a.modes()];
    a.deflection_weights(1.3 * spec.span, &mut phi);
    for j in 0..a.modes() {
        let v = &a.mode_table()[(e * a.modes() + j) * 4..(e * a.modes() + j) * 4 + 4];
        assert_eq!(v, &block[4 * j..4 * j + 4]);
        let w: f64 = (0..4).map(|k| n[k] * v[k]).sum();
        assert!((w - phi[j]).abs() <= 1e-15 * w.abs().max(1e-12));
    }
}

/// The rail's deflection under a 100 N force moving at 100 km/h, read under the force, stepped
/// by Newmark (β = ¼, γ = ½) with the full modal damping matrix `c_full` (modes × modes).
fn moving_force_full_damping(
    rail: &DynamicRail,
    c_full: &nalgebra::DMatrix<f64>,
    dt: f64,
) -> Vec<f64> {
    let m = rail.modes();
    let (a0, a1, speed) = (4.0 / (dt * dt), 4.0 / dt, 100.0 / 3.6);
    let lambda = nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
        m,
        rail.omegas().iter().map(|w| w * w),
    ));
    let eye = nalgebra::DMatrix::<f64>::identity(m, m);
    let keff_inv = (lambda + c_full * (2.0 / dt) + &eye * a0)
        .try_inverse()
        .unwrap();
    let (mut q, mut qd, mut qdd) = (
        nalgebra::DVector::zeros(m),
        nalgebra::DVector::zeros(m),
        nalgebra::DVector::zeros(m),
    );
    let mut phi = vec![0.0; m];
    let mut out = Vec::new();
    let steps = ((rail.length() - 1.0) / speed / dt) as usize;
    for k in 1..=steps {
        let x = speed * k as f64 * dt;
        rail.deflection_weights(x, &mut phi);
        let p = nalgebra::DVector::from_column_slice(&phi);
        let rhs = &p * 100.0 + (&q * a0 + &qd * a1 + &qdd) + c_full * (&q * (2.0 / dt) + &qd);
        let q_new = &keff_inv * rhs;
        let a_new = (&q_new - &q) * a0 - &qd * a1 - &qdd;
        qd += (&qdd + &a_new) * (dt / 2.0);
        (q, qdd) = (q_new, a_new);
        out.push(p.dot(&q));
    }
    out
}

#[test]
fn dropping_the_bracket_dampers_modal_coupling() {
    // The full modal damping matrix, rebuilt from the public API: Rayleigh on the diagonal plus
    // c Σ_brackets φ_j(x_b) φ_k(x_b). The diagonal is what the model keeps.
    let spec = DynamicRailSpec {
        c_support: 100.0,
        ..metro(5, 6, 24)
    };
    let rail = DynamicRail::new(&spec).unwrap();
    let m = rail.modes();
    let mut c_full = nalgebra::DMatrix::<f64>::zeros(m, m);
    let mut phi = vec![0.0; m];
    for jb in 0..=spec.spans {
        rail.deflection_weights(jb as f64 * spec.span, &mut phi);
        for j in 0..m {
            for k in 0..m {
                c_full[(j, k)] += spec.c_support * phi[j] * phi[k];
            }
        }
    }
    let c_brackets = c_full.clone();
    for (j, w) in rail.omegas().iter().enumerate() {
        c_full[(j, j)] += spec.rayleigh_alpha + spec.rayleigh_beta * w * w;
        let kept = 2.0 * rail.damping_ratios()[j] * w;
        assert!(
            rel(c_full[(j, j)], kept) <= 1e-10,
            "mode {j}: diagonal {kept}"
        );
    }
    let diagonal = nalgebra::DMatrix::from_diagonal(&c_full.diagonal());
    let no_brackets = &c_full - &c_brackets;
    let dt = 5e-4;
    let full = moving_force_full_damping(&rail, &c_full, dt);
    let kept = moving_force_full_damping(&rail, &diagonal, dt);
    let none = moving_force_full_damping(&rail, &no_brackets, dt);
    // The diagonal run through the model's own modal step gives the same history.
    let modal = ModalNewmark::new(Arc::new(rail.clone()), dt).unwrap();
    let mut s = ModalState::rest(m);
    let speed = 100.0 / 3.6;
    for (k, w) in kept.iter().enumerate() {
        let x = speed * (k + 1) as f64 * dt;
        modal.step_force(&mut s, x, 100.0);
        assert!((modal.deflection(&s, x) - w).abs() <= 1e-9 * w.abs().max(1e-6));
    }
    let peak = full.iter().fold(0.0f64, |a, w| a.max(w.abs()));
    let dropped = max_abs_diff(&full, &kept) / peak;
    let dampers = max_abs_diff(&full, &none) / peak;
    println!(
        "c_support = {} N·s/m, coupling {:.3}: |w_diag − w_full| = {dropped:.3e}, \
         |w_no_dampers − w_full| = {dampers:.3e} of the peak {peak:.3e} m",
        spec.c_support,
        rail.damping_coupling()
    );
    assert!(dampers > 1e-3, "the dampers must matter in this case");
    assert!(
        dropped < 0.5 * dampers,
        "the diagonal keeps most of the dampers' effect"
    );
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}
