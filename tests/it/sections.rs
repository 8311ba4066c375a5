//! A line of several sections with overlaps (`catenary.sections`, docs/line-models.md §5.6), and
//! where the largest force acts (`max_at_m`). Run with `--nocapture` for the tables.

use crate::common::{pantosweep, rel, scratch, set_args, simulate_json, validated, METRO};
use pantosweep::engine::cpu;
use pantosweep::integrate::coupled::{BaseExcitation, CoupledCoefficients, CoupledStepper};
use pantosweep::integrate::stepper::{Stepper, TrackPhase};
use pantosweep::model::chain::ChainSpec;
use pantosweep::params::Params;

/// METRO (10 spans of 8 m a section) with `extra` assignments after it (a later one wins).
fn metro_with<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    METRO.iter().copied().chain(extra.iter().copied()).collect()
}

/// Two sections of 80 m whose overlap is 8 m at working height between 4 m ramps: rail 1 starts
/// at x = 64 m and rail 0 ends at 80 m.
const TWO_SECTIONS: [&str; 4] = [
    "catenary.sections=2",
    "catenary.overlap_length=8.0",
    "catenary.overlap_ramp=4.0",
    "catenary.overlap_rise=0.02",
];

/// The leading contact point at `x` m.
fn at(p: &Params, x: f64) -> TrackPhase<f64> {
    TrackPhase {
        span_cycles: (x / p.catenary.span).fract(),
        beam_cycles: x / p.track.beam_length,
        gap: 0.0,
    }
}

#[test]
fn before_the_overlap_a_line_of_two_sections_steps_as_the_one_section_line_bit_for_bit() {
    let single = validated(&METRO);
    let explicit = validated(&metro_with(&["catenary.sections=1"]));
    assert_eq!(single, explicit, "1 is the default");
    assert_eq!(
        cpu::run_single(&single, false).0,
        cpu::run_single(&explicit, false).0
    );
    // The one-section line's head static height is set over its window, [8, 72] m with one
    // span left out at each end; a line of sections sets it over one rail less its end spans,
    // the same [8, 72] m. Up to the second rail's start at 64 m the two step alike.
    let ends = ["simulation.skip_spans=1", "simulation.end_skip_spans=1"];
    let one = validated(&metro_with(&ends));
    let mut two = metro_with(&TWO_SECTIONS);
    two.extend(ends);
    let two = validated(&two);
    assert_eq!(two.catenary.line_length(), Some(144.0));
    let (a, b) = (
        CoupledStepper::of(&one).unwrap(),
        CoupledStepper::of(&two).unwrap(),
    );
    assert_eq!(
        a.coefficients().head_static(),
        b.coefficients().head_static()
    );
    let dx = one.simulation.speed_mps() * one.simulation.dt;
    let (mut sa, oa) = a.initial(at(&one, 0.0));
    let (mut sb, ob) = b.initial(at(&two, 0.0));
    assert_eq!(oa, ob);
    let mut n = 1;
    while n as f64 * dx < 64.0 {
        let x = n as f64 * dx;
        assert_eq!(
            a.step(&mut sa, at(&one, x)),
            b.step(&mut sb, at(&two, x)),
            "x = {x}"
        );
        n += 1;
    }
    println!("{n} steps alike, to x = {} m", (n - 1) as f64 * dx);
    assert_eq!(sa.coupled, sb.coupled);
}

/// Steps `stepper` from rest at x = 0 through the line at `p`'s speed, returning each step's
/// (x, F_c, the two rails' shares, the rail the collector is on), and checking that the next
/// rail stays at rest (every modal coordinate exactly 0) until the collector reaches it.
fn through_the_line(p: &Params, stepper: &CoupledStepper) -> Vec<(f64, f64, [f64; 2], usize)> {
    let dx = p.simulation.speed_mps() * p.simulation.dt;
    let line = p.catenary.line_length().unwrap();
    let (mut s, _) = stepper.initial(at(p, 0.0));
    let mut steps = Vec::new();
    let mut n = 1u64;
    while (n as f64) * dx <= line {
        let x = n as f64 * dx;
        let out = stepper.step(&mut s, at(p, x));
        let run = s.sections.as_ref().expect("a line of sections");
        if x < 64.0 {
            let next = &run.next;
            let still = [&next.q, &next.qd, &next.qdd]
                .iter()
                .all(|v| v.iter().all(|c| *c == 0.0));
            assert!(
                still,
                "x = {x}: the second rail moved before the collector reached it"
            );
        }
        steps.push((x, out.contact_force, run.shares, run.rail));
        n += 1;
    }
    steps
}

/// The largest change of F_c in a step over the overlap [64, 80] m and away from it (from
/// 30 m on), N; each rail's mean share of F_c over the overlap's part at working height.
fn transfer(dt: f64) -> ((f64, f64), [f64; 2]) {
    let dt_arg = format!("simulation.dt={dt}");
    let mut assignments = metro_with(&TWO_SECTIONS);
    assignments.push(&dt_arg);
    let p = validated(&assignments);
    let stepper = CoupledStepper::of(&p).unwrap();
    let steps = through_the_line(&p, &stepper);
    let (overlap_start, overlap_end) = (64.0, 80.0);
    let mut largest_jump = (0.0f64, 0.0f64);
    let (mut carried, mut total) = ([0.0; 2], 0.0);
    for (k, &(x, f, shares, rail)) in steps.iter().enumerate() {
        assert!(shares[0] >= 0.0 && shares[1] >= 0.0, "x = {x}: {shares:?}");
        assert!(
            (shares[0] + shares[1] - f).abs() <= 1e-12 * f.max(1.0),
            "x = {x}: {shares:?} against F_c = {f}"
        );
        let over = (overlap_start..=overlap_end).contains(&x);
        if !over {
            assert_eq!(
                shares[1], 0.0,
                "x = {x}: away from an overlap one rail carries all"
            );
            assert_eq!(rail, usize::from(x > overlap_end), "x = {x}");
        }
        if (68.0..=76.0).contains(&x) {
            carried = [carried[0] + shares[0], carried[1] + shares[1]];
            total += f;
        }
        if k > 0 && x > 30.0 {
            let jump = (f - steps[k - 1].1).abs();
            let slot = if over {
                &mut largest_jump.1
            } else {
                &mut largest_jump.0
            };
            *slot = slot.max(jump);
        }
    }
    (largest_jump, carried.map(|c| c / total))
}

#[test]
fn the_collector_passes_from_rail_to_rail_over_the_overlap_with_a_continuous_force() {
    // The metro line at 100 km/h: the rail the collector comes to hangs at its design height,
    // nearer the head than the loaded rail it leaves, and the head strikes it. The force rises
    // steeply there but without a jump: halving Δt halves its largest change in a step, as it
    // does away from the overlap (a jump would stay whatever the step).
    let (coarse, shares) = transfer(2e-4);
    let (fine, _) = transfer(1e-4);
    println!(
        "largest step in F_c, away from the overlap and over it: {:.3} and {:.3} N at Δt = 2e-4 \
         s, {:.3} and {:.3} N at 1e-4 s; each rail's share at working height: {:.1} % and \
         {:.1} %",
        coarse.0,
        coarse.1,
        fine.0,
        fine.1,
        100.0 * shares[0],
        100.0 * shares[1]
    );
    let ratio = coarse.1 / fine.1;
    assert!((1.6..2.5).contains(&ratio), "over the overlap: {ratio}");
    // Both rails carry where both are at working height.
    assert!(shares.iter().all(|s| *s > 0.2), "{shares:?}");
}

#[test]
fn two_alike_rails_pressed_together_carry_the_static_force_of_the_double_rail() {
    // No rise, no joints, no finger plates, heavy damping: held at the middle of the overlap
    // (x = 72 m, 8 m from the end of each rail: mirror points), the collector settles to its
    // static equilibrium on the two rails. Two alike rails side by side are one rail of twice
    // EI, mass, bracket stiffness and mass, and contact stiffness: the same static sag, half
    // the compliance. Its static force under the same head height is the target.
    let setting = [
        "catenary.overlap_rise=0.0",
        "catenary.joint_mass=0.0",
        "track.tolerance=0.0",
        "catenary.c_support=2000.0",
        "catenary.rayleigh_alpha=20.0",
        "catenary.rayleigh_beta=1e-3",
        "pantograph.dampings=[400.0, 200.0, 400.0]",
        "simulation.dt=1e-3",
    ];
    let mut assignments = metro_with(&TWO_SECTIONS);
    assignments.extend(setting);
    let p = validated(&assignments);
    let stepper = CoupledStepper::of(&p).unwrap();
    let (mut s, _) = stepper.initial(at(&p, 0.0));
    let held = at(&p, 72.0);
    let mut history = Vec::new();
    for _ in 0..6000 {
        history.push(stepper.step(&mut s, held).contact_force);
    }
    let total = *history.last().unwrap();
    let settled = rel(history[history.len() - 1001], total);
    let shares = s.sections.as_ref().unwrap().shares;

    let doubled = [
        "catenary.ei=5.38e5",
        "catenary.mass_per_m=14.5",
        "catenary.k_support=1.2e5",
        "catenary.m_support=14.0",
        "catenary.contact_stiffness=164600.0",
        "catenary.sections=1",
    ];
    // One section has no overlaps: their keys go with the second section.
    let mut double_assignments: Vec<&str> = assignments
        .iter()
        .copied()
        .filter(|a| !a.starts_with("catenary.overlap_"))
        .collect();
    double_assignments.extend(doubled);
    let double = validated(&double_assignments);
    let double_rail = CoupledStepper::of(&double).unwrap();
    let head = stepper.coefficients().head_static();
    let statics = CoupledCoefficients::with_modal(
        &ChainSpec::of(&p.pantograph),
        BaseExcitation::Head,
        double_rail.coefficients().modal().clone(),
        2.0 * p.catenary.contact_stiffness.unwrap(),
        head,
    )
    .unwrap();
    let want = statics.initial(8.0, 0.0, 0.0).1.contact_force;
    let one_rail = stepper
        .coefficients()
        .initial(72.0, 0.0, 0.0)
        .1
        .contact_force;
    println!(
        "two rails: {total:.9} N ({:.6} + {:.6}; settled to {settled:.1e}), the double rail: \
         {want:.9} N, one rail alone: {one_rail:.6} N",
        shares[0], shares[1]
    );
    assert!(settled < 1e-12, "not settled: {settled}");
    assert!(rel(total, want) < 1e-9, "{total} vs {want}");
    assert!(
        rel(shares[0], shares[1]) < 1e-6,
        "alike rails share alike: {shares:?}"
    );
    assert!(
        rel(total, one_rail) > 0.01,
        "the second rail matters: {total} vs {one_rail}"
    );
}

#[test]
fn bad_sections_and_overlaps_exit_2_naming_the_key_and_write_nothing() {
    let dir = scratch("sections-refused");
    let series = dir.join("series.csv");
    let series_arg = series.to_str().unwrap();
    let cases: [(&[&str], &str); 7] = [
        (&["catenary.sections=2"], "catenary.overlap_length"),
        (
            &[
                "catenary.sections=2",
                "catenary.overlap_length=2.0",
                "catenary.overlap_rise=0.01",
                "catenary.overlap_ramp=9.0",
            ],
            "catenary.overlap_ramp",
        ),
        (
            &[
                "catenary.sections=2",
                "catenary.overlap_length=40.0",
                "catenary.overlap_rise=0.01",
                "catenary.overlap_ramp=4.0",
            ],
            "catenary.overlap_length",
        ),
        (
            &[
                "catenary.sections=2",
                "catenary.overlap_length=2.0",
                "catenary.overlap_rise=-0.01",
                "catenary.overlap_ramp=4.0",
            ],
            "catenary.overlap_rise",
        ),
        (&["catenary.sections=0"], "catenary.sections"),
        (
            &[
                "catenary.sections=2",
                "catenary.overlap_length=2.0",
                "catenary.overlap_rise=0.01",
                "catenary.overlap_ramp=4.0",
                "catenary.spans=2",
            ],
            "catenary.spans",
        ),
        (
            &[
                "catenary.sections=2",
                "catenary.overlap_length=2.0",
                "catenary.overlap_rise=0.01",
                "catenary.overlap_ramp=4.0",
                "train.pantograph_offsets=[0.0, 20.0]",
            ],
            "catenary.sections",
        ),
    ];
    for (extra, key) in cases {
        let mut args = vec!["simulate"];
        args.extend(set_args(&metro_with(extra)));
        args.extend(["--timeseries", series_arg]);
        let out = pantosweep(&args, &[]);
        let err = String::from_utf8_lossy(&out.stderr);
        println!("{extra:?}: {}", err.trim());
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(key), "{extra:?} should name {key}: {err}");
        assert!(!series.exists(), "{extra:?} wrote {series:?}");
    }
    // On the stiffness rail (the paper's), sections are refused too.
    let out = pantosweep(&["simulate", "--set", "catenary.sections=3"], &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("catenary.model") || err.contains("catenary.sections"),
        "{err}"
    );
}

#[test]
fn max_at_m_is_where_the_largest_filtered_force_of_the_series_acts_on_both_rail_models() {
    let dir = scratch("max-at");
    for (name, assignments) in [
        (
            "stiffness rail, paper mode",
            vec!["simulation.lowpass_hz=20.0"],
        ),
        ("dynamic rail, two sections", metro_with(&TWO_SECTIONS)),
    ] {
        let series = dir.join(format!("{}.csv", name.len()));
        let mut args = set_args(&assignments);
        let path = series.to_str().unwrap().to_string();
        args.extend(["--timeseries", &path]);
        let json = simulate_json(&args);
        let text = std::fs::read_to_string(&series).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
        let (x, t, f) = (col("x_m"), col("t_s"), col("contact_force_filtered_n"));
        let p = validated(&assignments);
        let window =
            pantosweep::stats::window::span_window(&pantosweep::stats::window::WindowSpec::of(&p))
                .unwrap();
        // The series' largest filtered force inside the statistics window, the first of a tie.
        let mut best = (f64::NEG_INFINITY, f64::NAN);
        for line in lines {
            let v: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
            let n = (v[t] / p.simulation.dt).round() as u64;
            if window.contains(n) && v[f] > best.0 {
                best = (v[f], v[x]);
            }
        }
        let (max_n, max_at) = (
            json["max_n"].as_f64().unwrap(),
            json["max_at_m"].as_f64().unwrap(),
        );
        println!(
            "{name}: max {max_n} N at {max_at} m; the series: {} N at {} m",
            best.0, best.1
        );
        assert!(rel(best.0, max_n) < 1e-9, "{name}");
        assert!(
            (best.1 - max_at).abs() < 1e-9,
            "{name}: {} vs {max_at}",
            best.1
        );
        if name.contains("sections") {
            // The strike on the next rail: in the overlap [64, 80] m (or a filter's delay after).
            assert!((64.0..81.0).contains(&max_at), "{max_at}");
        }
    }
    // A train: each collector's maximum lies on its own path's window. The leading one's is
    // [44, 56] m (its path from D = 20 m, 3 spans left out at either end), the one 20 m behind
    // it [24, 36] m.
    let json = simulate_json(&set_args(&metro_with(&[
        "train.pantograph_offsets=[0.0, 20.0]",
    ])));
    let at: Vec<f64> = json["collectors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["max_at_m"].as_f64().unwrap())
        .collect();
    println!("a train's maxima at {at:?} m");
    assert!((44.0..=56.0).contains(&at[0]), "{at:?}");
    assert!((24.0..=36.0).contains(&at[1]), "{at:?}");
}

#[test]
fn simulate_plot_draws_a_png_and_refuses_what_it_cannot_write() {
    let dir = scratch("series-plot");
    let png = dir.join("force.png");
    let png_arg = png.to_str().unwrap().to_string();
    let mut args = vec!["simulate"];
    args.extend(set_args(&metro_with(&TWO_SECTIONS)));
    args.extend(["--plot", &png_arg]);
    let out = pantosweep(&args, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("wrote"), "{err}");
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "a PNG file");
    for bad in [dir.join("force.jpg"), dir.join("no-such-folder/force.png")] {
        let bad_arg = bad.to_str().unwrap();
        let out = pantosweep(&["simulate", "--plot", bad_arg], &[]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad_arg}: {err}");
        assert!(err.contains("--plot"), "{err}");
        assert!(!bad.exists());
    }
}
