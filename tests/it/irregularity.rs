//! The contact face's irregularity (docs/model.md §7): wave wear, a measured profile and the
//! brackets' installation heights, on both rails and in both engines; and the bad inputs.

use crate::common::{self, rel, scratch, validated};
use pantosweep::engine::cpu::{run_linear, run_single};
use pantosweep::engine::{Precision, RunResult};
use pantosweep::model::irregularity::{bracket_heights, run_length, ContactFace, FaceCursor};
use pantosweep::model::rail_dynamic::DynamicRail;
use pantosweep::model::BuiltModel;
use std::path::{Path, PathBuf};

/// Writes a CSV profile of the points (x, h) (full precision: `{:?}` round-trips an f64).
fn write_profile(path: &Path, points: impl IntoIterator<Item = (f64, f64)>) {
    let mut text = String::from("x_m,height_m\n");
    for (x, h) in points {
        text.push_str(&format!("{x:?},{h:?}\n"));
    }
    std::fs::write(path, text).unwrap();
}

/// h(x) of wave wear of depth `d` and wavelength `w`, as the model writes it.
fn wear(d: f64, w: f64, x: f64) -> f64 {
    0.5 * d * (1.0 - (std::f64::consts::TAU * x / w).cos())
}

/// The default 2-DOF collector on the stiffness rail, 2 s at 40 km/h.
fn stiffness_case() -> Vec<String> {
    vec![
        "simulation.duration = 2.0".into(),
        "simulation.skip = 0.5".into(),
    ]
}

/// The metro rail of `sweeps/metro-rigid-ocs.toml` cut to 6 spans and 12 modes, the 3-mass
/// collector, 60 km/h.
fn dynamic_case() -> Vec<String> {
    [
        "catenary.model = \"dynamic\"",
        "catenary.span = 8.0",
        "catenary.spans = 6",
        "catenary.ei = 2.69e5",
        "catenary.mass_per_m = 7.25",
        "catenary.k_support = 6.0e4",
        "catenary.m_support = 7.0",
        "catenary.rayleigh_alpha = 0.0125",
        "catenary.rayleigh_beta = 1.0e-4",
        "catenary.gravity = 9.81",
        "catenary.contact_stiffness = 82300.0",
        "catenary.modes = 12",
        "pantograph.model = \"chain\"",
        "pantograph.masses = [10.31, 6.15, 15.30]",
        "pantograph.stiffnesses = [53415.8, 6754.2, 40687.0]",
        "pantograph.dampings = [29.6, 0.2, 1.14]",
        "pantograph.static_force = 110.0",
        "track.tolerance = 0.0",
        "simulation.speed_kmh = 60.0",
        "simulation.skip = 0.0",
        "simulation.skip_spans = 1",
        "simulation.end_skip_spans = 1",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn with(case: &[String], extra: &[String]) -> BuiltModel {
    let mut all = case.to_vec();
    all.extend_from_slice(extra);
    validated(&all)
}

/// The contact point's position at step n, as the engines compute it.
fn x_of(p: &BuiltModel, n: u64) -> f64 {
    n as f64 * (p.simulation.speed_mps() * p.simulation.dt)
}

/// A profile file sampled at every step's contact point (and one beyond the last).
fn sampled_profile(dir: &Path, name: &str, p: &BuiltModel, h: impl Fn(f64) -> f64) -> PathBuf {
    let path = dir.join(name);
    let steps = (run_length(p) / (p.simulation.speed_mps() * p.simulation.dt)).round() as u64;
    write_profile(&path, (0..=steps + 1).map(|n| (x_of(p, n), h(x_of(p, n)))));
    path
}

fn assert_close(a: &RunResult, b: &RunResult, tol: f64, what: &str) {
    let (a, b) = (&a.stats, &b.stats);
    for (name, x, y) in [
        ("mean", a.mean_n, b.mean_n),
        ("std", a.std_n, b.std_n),
        ("max", a.max_n, b.max_n),
        ("min", a.min_n, b.min_n),
    ] {
        assert!(
            rel(x, y) <= tol,
            "{what}: {name} {x} vs {y} ({:e})",
            rel(x, y)
        );
    }
    assert_eq!(a.contact_losses, b.contact_losses, "{what}: losses");
    assert_eq!(a.samples, b.samples, "{what}: samples");
}

#[test]
fn a_profile_file_holding_the_wear_cosine_gives_the_wave_wear_result() {
    let dir = scratch("irregularity-cosine");
    let (depth, wavelength) = (1.5e-3, 0.7);
    let chain_on_stiffness = chain_case();
    for (name, case) in [
        ("stiffness", stiffness_case()),
        ("chain", chain_on_stiffness),
        ("dynamic", dynamic_case()),
    ] {
        let worn = with(
            &case,
            &[
                format!("catenary.wear_depth = {depth}"),
                format!("catenary.wear_wavelength = {wavelength}"),
            ],
        );
        let file = sampled_profile(&dir, &format!("{name}.csv"), &worn, |x| {
            wear(depth, wavelength, x)
        });
        let profiled = with(
            &case,
            &[format!(
                "catenary.profile_file = {:?}",
                file.display().to_string()
            )],
        );
        let ideal = with(&case, &[]);
        let (a, b) = (run_single(&worn, false).0, run_single(&profiled, false).0);
        assert_close(&a, &b, 1e-12, name);
        // The wear changes the force: the comparison is not of two ideal lines.
        let i = run_single(&ideal, false).0;
        assert!(
            rel(a.stats.std_n, i.stats.std_n) > 0.05,
            "{name}: σ {} worn vs {} ideal",
            a.stats.std_n,
            i.stats.std_n
        );
        // And the lanes (f64, every SIMD level of this machine) give the single run's result.
        let lanes = run_linear(&[worn.clone(), profiled.clone()], Precision::F64, &|_| {});
        assert_eq!(lanes[0], a, "{name}: lanes vs single");
        assert_close(&lanes[1], &b, 1e-12, name);
        // f32 lanes on the worn face (the dynamic rail runs in f64 whatever is asked).
        let f32 = run_linear(std::slice::from_ref(&worn), Precision::F32, &|_| {});
        let d = (f32[0].stats.std_n - a.stats.std_n).abs() / a.stats.mean_n;
        assert!(
            d < 1e-3,
            "{name}: f32 σ {} vs f64 {}",
            f32[0].stats.std_n,
            a.stats.std_n
        );
    }
}

#[test]
fn a_profile_is_linear_between_its_points_and_holds_its_ends() {
    use pantosweep::params::profile::HeightProfile;
    let p = HeightProfile::new(
        Path::new("p.csv"),
        vec![0.0, 1.0, 3.0],
        vec![0.0, 2.0e-3, -2.0e-3],
    )
    .unwrap();
    let mut cursor = 0;
    let mut at = |x: f64| p.height_at(x, &mut cursor);
    for (x, want) in [
        (0.0, 0.0),
        (0.25, 0.5e-3),
        (1.0, 2.0e-3),
        (2.0, 0.0),
        (2.5, -1.0e-3),
        (3.0, -2.0e-3),
        (4.0, -2.0e-3), // beyond the end: held (the model refuses a run that gets there)
        (0.5, 1.0e-3),  // backwards: the cursor is found again
        (-1.0, 0.0),    // before the start: held
        (1.5, 1.0e-3),
    ] {
        let got = at(x);
        assert!((got - want).abs() < 1e-18, "h({x}) = {got}, want {want}");
    }
    // The digest follows the points.
    let q = HeightProfile::new(
        Path::new("q.csv"),
        vec![0.0, 1.0, 3.0],
        vec![0.0, 2.0e-3, -2.0e-3],
    )
    .unwrap();
    let r = HeightProfile::new(
        Path::new("p.csv"),
        vec![0.0, 1.0, 3.0],
        vec![0.0, 2.0e-3, -1.0e-3],
    )
    .unwrap();
    assert_eq!(p.digest, q.digest, "the path is not part of it");
    assert_ne!(p.digest, r.digest);
}

#[test]
fn on_the_dynamic_rail_a_raised_face_and_raised_brackets_are_one_gap() {
    // Every bracket raised by h0 lifts the rail bodily by h0 (its static shape), which is the
    // gap a face raised by h0 opens: the two runs are one run, and both press less than the
    // design line does.
    use pantosweep::integrate::coupled::{head_static_height, BaseExcitation, CoupledCoefficients};
    use std::sync::Arc;
    let spec = common::metro(6, 4, 12);
    let rail = Arc::new(DynamicRail::new(&spec).unwrap());
    let chain = common::metro_chain();
    let (kc, dt, v) = (82_300.0, 1e-4, 60.0 / 3.6);
    let z0 = head_static_height(&rail, chain.static_force, kc, (8.0, 40.0)).unwrap();
    let plain =
        CoupledCoefficients::new(&chain, BaseExcitation::Head, Arc::clone(&rail), kc, dt, z0)
            .unwrap();
    let h0 = 0.4e-3;
    let raised = plain.clone().with_bracket_heights(&[h0; 7]).unwrap();
    let x0 = 8.0;
    let (mut a, fa) = plain.initial(x0, 0.0, h0);
    let (mut b, fb) = raised.initial(x0, 0.0, 0.0);
    let (mut c, fc) = plain.initial(x0, 0.0, 0.0);
    assert!(rel(fa.contact_force, fb.contact_force) < 1e-9);
    assert!(
        fa.contact_force < fc.contact_force,
        "raised: {} vs {}",
        fa.contact_force,
        fc.contact_force
    );
    let (mut sum_raised, mut sum_design) = (0.0, 0.0);
    for n in 1..=20_000 {
        let x = x0 + v * dt * n as f64;
        let a_n = plain.step(&mut a, x, 0.0, h0).contact_force;
        let b_n = raised.step(&mut b, x, 0.0, 0.0).contact_force;
        let c_n = plain.step(&mut c, x, 0.0, 0.0).contact_force;
        assert!(rel(a_n, b_n) < 1e-8, "step {n}: {a_n} vs {b_n}");
        sum_raised += a_n;
        sum_design += c_n;
    }
    assert!(
        sum_raised < sum_design,
        "a raised face unloads the collector"
    );
}

#[test]
fn an_irregularity_of_zero_leaves_the_ideal_line_bit_for_bit() {
    let dir = scratch("irregularity-zero");
    for (name, case) in [("stiffness", stiffness_case()), ("dynamic", dynamic_case())] {
        let ideal = with(&case, &[]);
        let zero = dir.join(format!("{name}.csv"));
        write_profile(&zero, [(0.0, 0.0), (run_length(&ideal) + 1.0, 0.0)]);
        let profiled = with(
            &case,
            &[format!(
                "catenary.profile_file = {:?}",
                zero.display().to_string()
            )],
        );
        let explicit_zero = with(
            &case,
            &[
                "catenary.wear_depth = 0.0".into(),
                "catenary.wear_wavelength = 0.8".into(),
                "catenary.bracket_height_std = 0.0".into(),
                "catenary.irregularity_seed = 7".into(),
            ],
        );
        assert!(
            ContactFace::of(&profiled).is_some(),
            "the face path is taken"
        );
        let want = run_single(&ideal, false).0;
        for p in [&profiled, &explicit_zero] {
            assert_eq!(run_single(p, false).0, want, "{name}");
        }
        for precision in [Precision::F64, Precision::F32] {
            let lanes = run_linear(&[ideal.clone(), profiled.clone()], precision, &|_| {});
            assert_eq!(lanes[0], lanes[1], "{name} {precision:?} lanes");
        }
    }
}

#[test]
fn a_long_slow_bump_unloads_the_collector_by_its_series_stiffness() {
    // Quasi-static limit: a raised-cosine bump of height b over 20 m at 5 km/h (0.07 Hz, far
    // below the collector's 13.5 Hz mode) on a uniform rail K, without friction or finger
    // plates. At its crest the contact force is F_s − b / (1/K + 1/K_H + 1/K_F): the rail
    // spring, the head and the frame springs in series.
    let dir = scratch("irregularity-bump");
    let (b, start, length) = (2.0e-3, 2.0, 20.0);
    let case: Vec<String> = [
        "catenary.k_max = 1.2e5",
        "catenary.k_min = 1.2e5",
        "track.tolerance = 0.0",
        "pantograph.friction_frame = 0.0",
        "simulation.speed_kmh = 5.0",
        "simulation.duration = 18.0",
        "simulation.skip = 0.0",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let ideal = with(&case, &[]);
    let bump = |x: f64| {
        if (start..start + length).contains(&x) {
            0.5 * b * (1.0 - (std::f64::consts::TAU * (x - start) / length).cos())
        } else {
            0.0
        }
    };
    let path = dir.join("bump.csv");
    let n = 4000;
    write_profile(
        &path,
        (0..=n).map(|i| {
            let x = i as f64 * 30.0 / n as f64;
            (x, bump(x))
        }),
    );
    let p = with(
        &case,
        &[format!(
            "catenary.profile_file = {:?}",
            path.display().to_string()
        )],
    );
    let ph = &p.pantograph;
    let series = 1.0 / (1.0 / 1.2e5 + 1.0 / ph.k_head + 1.0 / ph.k_frame);
    let predicted = ph.static_force - b * series;
    let r = run_single(&p, false).0;
    let drop = ph.static_force - r.stats.min_n;
    assert!(
        rel(drop, b * series) < 0.01,
        "min {} N, predicted {predicted} N (drop {drop} N vs {} N)",
        r.stats.min_n,
        b * series
    );
    // The ideal line stays at F_s.
    let i = run_single(&ideal, false).0;
    assert!((i.stats.min_n - ph.static_force).abs() < 1e-9 * ph.static_force);
}

#[test]
fn bracket_heights_are_reproducible_from_their_seed_with_the_asked_spread() {
    let (std, n) = (1.5e-3, 1000);
    let a = bracket_heights(std, 11, n);
    assert_eq!(a, bracket_heights(std, 11, n), "same seed, same brackets");
    assert_ne!(
        a,
        bracket_heights(std, 12, n),
        "another seed, other brackets"
    );
    assert_eq!(
        bracket_heights(std, 11, 10),
        a[..10],
        "a longer line extends a shorter"
    );
    let mean = a.iter().sum::<f64>() / n as f64;
    let sample = (a.iter().map(|h| (h - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    assert!(rel(sample, std) < 0.05, "sample σ {sample} vs {std}");
    assert!(mean.abs() < 4.0 * std / (n as f64).sqrt(), "mean {mean}");
}

#[test]
fn on_the_stiffness_rail_the_face_runs_straight_through_the_bracket_heights() {
    let p = with(
        &stiffness_case(),
        &[
            "catenary.bracket_height_std = 1.0e-3".into(),
            "catenary.irregularity_seed = 3".into(),
        ],
    );
    let span = p.catenary.span;
    let count = (run_length(&p) / span).floor() as usize + 2;
    let h = bracket_heights(1.0e-3, 3, count);
    let face = ContactFace::of(&p).expect("an irregular face");
    let mut cursor = FaceCursor::default();
    for j in 0..count - 1 {
        let at = face.height_at(j as f64 * span, &mut cursor);
        assert!((at - h[j]).abs() < 1e-15, "bracket {j}: {at} vs {}", h[j]);
        let mid = face.height_at((j as f64 + 0.5) * span, &mut cursor);
        assert!(
            (mid - 0.5 * (h[j] + h[j + 1])).abs() < 1e-15,
            "mid-span {j}"
        );
    }
}

#[test]
fn on_the_dynamic_rail_the_brackets_heights_move_its_static_shape() {
    for k_support in [6.0e4, f64::INFINITY] {
        let mut spec = common::metro(6, 4, 12);
        spec.k_support = k_support;
        spec.m_support = 0.0;
        let rail = DynamicRail::new(&spec).unwrap();
        // All brackets raised alike: the rail rises bodily, unbent.
        let h0 = 1.3e-3;
        let shape = rail.bracket_shape(&[h0; 7]).unwrap();
        for (i, v) in shape.iter().enumerate() {
            let want = if i % 2 == 0 { h0 } else { 0.0 };
            assert!((v - want).abs() < 1e-9 * h0, "{k_support}: dof {i} = {v}");
        }
        // One bracket raised: the rail is pulled up most there, less at its neighbours.
        let mut one = [0.0; 7];
        one[3] = h0;
        let shape = rail.bracket_shape(&one).unwrap();
        let w = |x: f64| {
            let (e, xi) = rail.shape_at(x);
            rail.nodal_local(&shape, e, xi)
        };
        let at = w(24.0);
        if k_support.is_infinite() {
            assert_eq!(at, h0, "a rigid bracket holds the rail at its height");
            assert_eq!(w(16.0), 0.0);
        } else {
            assert!(at > 0.0 && at < h0, "an elastic bracket: {at}");
            // Equilibrium at the raised bracket: its spring carries what the rail's bending
            // transmits to the others; the sum of the brackets' forces k_s (h_j − w_j) is 0.
            let sum: f64 = (0..7)
                .map(|j| k_support * (one[j] - w(8.0 * j as f64)))
                .sum();
            assert!(
                sum.abs() < 1e-6 * k_support * h0,
                "net bracket force {sum} N"
            );
        }
        assert!(
            w(20.0) > w(12.0) && w(28.0) > w(36.0),
            "{k_support}: decays away"
        );
    }
    // In a run: the same seed gives the same result, another seed another, and σ = 0 none.
    let case = dynamic_case();
    let seeded = |seed: u32| {
        with(
            &case,
            &[
                "catenary.bracket_height_std = 2.0e-3".into(),
                format!("catenary.irregularity_seed = {seed}"),
            ],
        )
    };
    let (a, b) = (
        run_single(&seeded(1), false).0,
        run_single(&seeded(1), false).0,
    );
    assert_eq!(a, b);
    let c = run_single(&seeded(2), false).0;
    assert_ne!(a.stats.std_n, c.stats.std_n);
    let ideal = run_single(&with(&case, &[]), false).0;
    assert!(
        a.stats.std_n > ideal.stats.std_n,
        "{} vs {}",
        a.stats.std_n,
        ideal.stats.std_n
    );
}

/// The 2-DOF case's collector as a 2-mass chain on the stiffness rail.
fn chain_case() -> Vec<String> {
    stiffness_case()
        .into_iter()
        .chain(
            [
                "pantograph.model = \"chain\"",
                "pantograph.masses = [7.2, 11.0]",
                "pantograph.stiffnesses = [9400.0, 1300.0]",
                "pantograph.dampings = [50.0, 24.0]",
            ]
            .map(String::from),
        )
        .collect()
}

/// Each GPU kernel's model (the 2-DOF and the chain collector on the stiffness rail, the chain
/// on the dynamic rail), on its ideal line and with each source of irregularity alone and all
/// together: wave wear, a measured profile (points 5 cm apart, which no step lands on) and
/// bracket heights.
fn irregular_batch(dir: &Path) -> Vec<(String, BuiltModel)> {
    let mut batch = Vec::new();
    for (name, case) in [
        ("2-DOF", stiffness_case()),
        ("chain", chain_case()),
        ("dynamic", dynamic_case()),
    ] {
        let ideal = with(&case, &[]);
        let reach = run_length(&ideal) + 1.0;
        let file = dir.join(format!("{name}.csv"));
        write_profile(
            &file,
            (0..=(reach / 0.05).ceil() as usize).map(|k| {
                let x = 0.05 * k as f64;
                let h = 4.0e-4 * (std::f64::consts::TAU * x / 3.1).sin()
                    + 2.0e-4 * (std::f64::consts::TAU * x / 0.9).cos();
                (x, h)
            }),
        );
        let wear = [
            "catenary.wear_depth = 1.0e-3".to_string(),
            "catenary.wear_wavelength = 0.6".into(),
        ];
        let profile = [format!(
            "catenary.profile_file = {:?}",
            file.display().to_string()
        )];
        let brackets = [
            "catenary.bracket_height_std = 1.0e-3".to_string(),
            "catenary.irregularity_seed = 7".into(),
        ];
        let all: Vec<String> = wear
            .iter()
            .chain(&profile)
            .chain(&brackets)
            .cloned()
            .collect();
        batch.push((format!("{name}, ideal"), ideal));
        batch.push((format!("{name}, wear"), with(&case, &wear)));
        batch.push((format!("{name}, profile"), with(&case, &profile)));
        batch.push((format!("{name}, brackets"), with(&case, &brackets)));
        batch.push((format!("{name}, all three"), with(&case, &all)));
    }
    batch
}

/// `got` against the CPU's f64 `reference`: mean and σ relative to themselves, max and min
/// relative to F_m, the rail's uplift relative to its largest magnitude, all within `tol`; the
/// steps without contact within `losses` of the counted steps. Returns the largest of the
/// relative deviations.
fn assert_gpu_close(
    what: &str,
    got: &RunResult,
    reference: &RunResult,
    tol: f64,
    losses: f64,
) -> f64 {
    let (g, r) = (&got.stats, &reference.stats);
    let ctx = || format!("{what}:\n  gpu {g:?}\n  cpu {r:?}");
    let scale = r.rail_uplift_max_m.abs().max(r.rail_uplift_min_m.abs());
    let deviations = [
        ("mean", rel(g.mean_n, r.mean_n)),
        ("σ", rel(g.std_n, r.std_n)),
        ("max", (g.max_n - r.max_n).abs() / r.mean_n),
        ("min", (g.min_n - r.min_n).abs() / r.mean_n),
        (
            "uplift max",
            (g.rail_uplift_max_m - r.rail_uplift_max_m).abs() / scale,
        ),
        (
            "uplift min",
            (g.rail_uplift_min_m - r.rail_uplift_min_m).abs() / scale,
        ),
    ];
    for (name, d) in deviations {
        assert!(d <= tol, "{name} off by {d:.2e}: {}", ctx());
    }
    assert_eq!(g.samples, r.samples, "{}", ctx());
    let lost = (g.contact_loss_pct - r.contact_loss_pct).abs() / 100.0;
    assert!(lost <= losses, "loss of contact: {}", ctx());
    deviations.iter().map(|d| d.1).fold(0.0, f64::max)
}

#[test]
fn the_gpu_kernels_run_irregular_faces_as_the_cpu_does() {
    let Some(gpu) = common::gpu_or_skip() else {
        return;
    };
    let dir = scratch("irregularity-gpu");
    let (names, batch): (Vec<String>, Vec<BuiltModel>) = irregular_batch(&dir).into_iter().unzip();
    let reference = run_linear(&batch, Precision::F64, &|_| {});
    // The irregularities change every model's force (the comparison is not of ideal lines).
    for (k, name) in names.iter().enumerate() {
        let ideal = &reference[k - k % 5].stats;
        if k % 5 > 0 {
            assert!(
                rel(reference[k].stats.std_n, ideal.std_n) > 0.01,
                "{name}: σ {} vs the ideal line's {}",
                reference[k].stats.std_n,
                ideal.std_n
            );
        }
    }
    let mut precisions = vec![(Precision::F32, 1e-3, 1e-3)];
    if gpu.supports_f64() {
        precisions.push((Precision::F64, 1e-10, 0.0));
    } else {
        common::skip_gpu_test(&format!(
            "adapter {} has no SHADER_F64: irregular faces in f64",
            gpu.adapter_name()
        ));
    }
    for (precision, tol, losses) in precisions {
        let got = gpu.run_linear(&batch, precision, &|_| {}).unwrap();
        let mut worst = 0.0f64;
        for ((name, g), r) in names.iter().zip(&got).zip(&reference) {
            let what = format!("{name}, GPU {} vs CPU f64", precision.name());
            worst = worst.max(assert_gpu_close(&what, g, r, tol, losses));
        }
        eprintln!(
            "irregular faces, GPU {} vs CPU f64: largest relative deviation {worst:.2e}",
            precision.name()
        );
    }
}

/// `pantosweep simulate` with `sets`: (exit status, stderr).
fn simulate(sets: &[String]) -> (Option<i32>, String) {
    let mut args = vec!["simulate".to_string(), "--json".into()];
    for s in sets {
        args.push("--set".into());
        args.push(s.clone());
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = common::pantosweep(&args, &[]);
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_irregularities_exit_2_naming_the_key_or_the_file_line_and_value() {
    let dir = scratch("irregularity-bad");
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        format!("catenary.profile_file = {:?}", p.display().to_string())
    };
    let wavelength = "catenary.wear_wavelength = 0.8".to_string();
    let cases: Vec<(Vec<String>, Vec<&str>)> = vec![
        (
            vec!["catenary.wear_depth = -0.001".into(), wavelength.clone()],
            vec!["catenary.wear_depth", "-0.001"],
        ),
        (
            vec!["catenary.wear_depth = nan".into(), wavelength.clone()],
            vec!["catenary.wear_depth", "nan"],
        ),
        (
            vec!["catenary.wear_depth = 0.001".into()],
            vec![
                "catenary.wear_depth",
                "needs catenary.wear_wavelength",
                "--set",
            ],
        ),
        (
            vec![
                "catenary.wear_depth = 0.001".into(),
                "catenary.wear_wavelength = 0.0".into(),
            ],
            vec!["catenary.wear_wavelength", "0.0"],
        ),
        (
            vec!["catenary.wear_wavelength = inf".into()],
            vec!["catenary.wear_wavelength", "inf"],
        ),
        (
            vec!["catenary.bracket_height_std = -1e-3".into()],
            vec!["catenary.bracket_height_std", "-0.001"],
        ),
        (
            vec!["catenary.bracket_height_std = inf".into()],
            vec!["catenary.bracket_height_std", "inf"],
        ),
        (
            vec!["catenary.irregularity_seed = -1".into()],
            vec!["catenary.irregularity_seed", "-1"],
        ),
        (
            vec![format!(
                "catenary.profile_file = {:?}",
                dir.join("missing.csv").display().to_string()
            )],
            vec!["missing.csv", "cannot read"],
        ),
        (
            vec![write("column.csv", "x_m,h_m\n0.0,0.0\n100.0,0.0\n")],
            vec!["column.csv:1", "height_m"],
        ),
        (
            vec![write(
                "order.csv",
                "x_m,height_m\n0.0,0.0\n# a comment\n50.0,0.001\n40.0,0.0\n100.0,0.0\n",
            )],
            vec!["order.csv:5", "40"],
        ),
        (
            vec![write(
                "nan.csv",
                "x_m,height_m\n0.0,0.0\n50.0,NaN\n100.0,0.0\n",
            )],
            vec!["nan.csv:3", "NaN"],
        ),
        (
            vec![write(
                "text.csv",
                "x_m,height_m\n0.0,0.0\n50.0,high\n100.0,0.0\n",
            )],
            vec!["text.csv:3", "high"],
        ),
        (
            vec![write("short.csv", "x_m,height_m\n0.0,0.0\n5.0,0.0\n")],
            vec!["catenary.profile_file", "short.csv", "5 m"],
        ),
        (
            vec![write("late.csv", "x_m,height_m\n1.0,0.0\n500.0,0.0\n")],
            vec!["catenary.profile_file", "late.csv", "from 1 to 500"],
        ),
    ];
    for (sets, words) in cases {
        let (code, err) = simulate(&sets);
        assert_eq!(code, Some(2), "{sets:?}: {err}");
        for w in &words {
            assert!(err.contains(w), "{sets:?}: `{w}` missing from: {err}");
        }
        assert_eq!(err.lines().count(), 1, "{sets:?}: one line: {err}");
    }
    // A Parquet profile without its height column.
    let parquet = dir.join("profile.parquet");
    let mut df = polars::df!("x_m" => [0.0, 100.0], "z_m" => [0.0, 0.0]).unwrap();
    polars::prelude::ParquetWriter::new(std::fs::File::create(&parquet).unwrap())
        .finish(&mut df)
        .unwrap();
    let (code, err) = simulate(&[format!(
        "catenary.profile_file = {:?}",
        parquet.display().to_string()
    )]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("profile.parquet") && err.contains("height_m"),
        "{err}"
    );
    // A sweep over a bad profile writes nothing.
    let sweep = dir.join("bad.toml");
    std::fs::write(
        &sweep,
        "models = [\"linear\"]\nduration = 2.0\nskip = 0.5\n[set]\n\"catenary.profile_file\" = \"order.csv\"\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [20.0, 40.0]\n",
    )
    .unwrap();
    let out_file = dir.join("out.parquet");
    let out = common::run_sweep(&sweep, &out_file, &[]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("order.csv:5"));
    assert!(!out_file.exists(), "nothing written");
}

#[test]
fn a_profile_path_is_relative_to_the_file_that_names_it() {
    let dir = scratch("irregularity-relative");
    let sub = dir.join("line");
    std::fs::create_dir_all(&sub).unwrap();
    let p = with(&stiffness_case(), &[]);
    sampled_profile(&sub, "face.csv", &p, |x| wear(1.0e-3, 0.9, x));
    // A sweep file in `line/` that names `face.csv`, run from elsewhere, with the same line
    // given as wave wear for comparison.
    let sweep = sub.join("sweep.toml");
    std::fs::write(
        &sweep,
        "models = [\"linear\"]\nduration = 2.0\nskip = 0.5\n[set]\n\"catenary.profile_file\" = \"face.csv\"\n[[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [40.0]\n",
    )
    .unwrap();
    let out_file = dir.join("profiled.parquet");
    common::run_sweep_ok(&sweep, &out_file, &[]);
    use polars::prelude::SerReader;
    let df = polars::prelude::ParquetReader::new(std::fs::File::open(&out_file).unwrap())
        .finish()
        .unwrap();
    let std_n = df.column("std_n").unwrap().f64().unwrap().get(0).unwrap();
    let worn = with(
        &stiffness_case(),
        &[
            "catenary.wear_depth = 1.0e-3".into(),
            "catenary.wear_wavelength = 0.9".into(),
        ],
    );
    let want = run_single(&worn, false).0.stats.std_n;
    assert!(rel(std_n, want) < 1e-9, "{std_n} vs {want}");
}
