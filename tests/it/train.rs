//! Trains: several collectors on one dynamic rail (`train.pantograph_offsets`, docs/model.md §7,
//! a train). Run with `--nocapture` for the tables.

use crate::common::{pantosweep, rel, scratch, set_args, simulate_json, validated, METRO};
use pantosweep::engine::cpu;
use pantosweep::integrate::coupled::CoupledStepper;
use pantosweep::integrate::stepper::{Stepper, TrackPhase};
use polars::prelude::*;

/// METRO with `extra` assignments after it (a later one wins).
fn metro_with<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    METRO.iter().copied().chain(extra.iter().copied()).collect()
}

/// METRO but its speed, as a sweep file's `[set]` table.
fn metro_set_table() -> String {
    let mut text = String::from("[set]\n");
    for a in METRO
        .iter()
        .filter(|a| !a.starts_with("simulation.speed_kmh"))
    {
        let (k, v) = a.split_once('=').unwrap();
        text.push_str(&format!("\"{k}\" = {v}\n"));
    }
    text
}

#[test]
fn one_collector_at_offset_zero_is_the_single_collectors_run_bit_for_bit() {
    let single = validated(&METRO);
    let explicit = validated(&metro_with(&["train.pantograph_offsets=[0.0]"]));
    assert_eq!(single, explicit, "[0.0] is the default");
    let (a, _) = cpu::run_single(&single, false);
    let (b, _) = cpu::run_single(&explicit, false);
    assert!(a.trailing.is_empty());
    assert_eq!(a, b);
    // And `simulate --json`: one collector, the top level's statistics.
    let json = simulate_json(&set_args(&METRO));
    let collectors = json["collectors"].as_array().expect("a collectors list");
    assert_eq!(collectors.len(), 1);
    assert_eq!(collectors[0]["std_n"], json["std_n"]);
    assert_eq!(collectors[0]["collector"], 0);
}

#[test]
fn a_collector_far_behind_leaves_the_leading_ones_statistics() {
    // A 1 280 m line, damped (bracket dampers, Rayleigh damping, a damped collector), with the
    // second collector 1 000 m behind: the leading collector's window, [1 128, 1 216] m, is the
    // single collector's when that one leaves out 141 spans instead of 16.
    let line = [
        "catenary.spans=160",
        "catenary.elements_per_span=4",
        "catenary.modes=160",
        "catenary.c_support=500.0",
        "catenary.rayleigh_alpha=1.0",
        "pantograph.dampings=[120.0, 60.0, 80.0]",
        "simulation.speed_kmh=120",
        "simulation.skip_spans=16",
        "simulation.end_skip_spans=8",
    ];
    let mut alone = metro_with(&line);
    alone.push("simulation.skip_spans=141");
    let mut pair = metro_with(&line);
    pair.push("train.pantograph_offsets=[0.0, 1000.0]");
    let (single, _) = cpu::run_single(&validated(&alone), false);
    let (train, _) = cpu::run_single(&validated(&pair), false);
    assert_eq!(train.trailing.len(), 1);
    let (s, t) = (&single.stats, &train.stats);
    println!("            single      leading of two");
    for (name, a, b) in [
        ("mean N", s.mean_n, t.mean_n),
        ("σ N", s.std_n, t.std_n),
        ("max N", s.max_n, t.max_n),
        ("min N", s.min_n, t.min_n),
        (
            "w max mm",
            1e3 * s.rail_uplift_max_m,
            1e3 * t.rail_uplift_max_m,
        ),
    ] {
        println!("{name:>10}  {a:10.5}  {b:10.5}  (rel {:.1e})", rel(b, a));
    }
    assert_eq!(s.samples, t.samples, "the same window");
    for (a, b) in [
        (s.mean_n, t.mean_n),
        (s.std_n, t.std_n),
        (s.max_n, t.max_n),
        (s.min_n, t.min_n),
        (s.rail_uplift_max_m, t.rail_uplift_max_m),
    ] {
        assert!(rel(b, a) <= 1e-3, "{b} vs the single collector's {a}");
    }
}

#[test]
fn collectors_at_rest_stand_on_the_fe_rails_static_solution_under_their_forces() {
    // 7 spans of 8 elements and every mode: the reduced rail's statics are the FE rail's. Three
    // collectors at nodes of the middle span, x = 31, 28 and 26 m, the rail under gravity: its
    // displacement from the static sag at every node of that span is Σ_l F_l G(x, x_l), G the
    // FE rail's deflection under a unit load, and each collector's uplift is the sag and that
    // at its own contact point.
    let p = validated(&metro_with(&[
        "catenary.spans=7",
        "catenary.elements_per_span=8",
        "catenary.modes=114",
        "simulation.skip_spans=3",
        "simulation.end_skip_spans=3",
        "train.pantograph_offsets=[0.0, 3.0, 5.0]",
    ]));
    let fem = crate::common::metro_fem(7, 8);
    let stepper = CoupledStepper::of(&p).unwrap();
    let lead = 31.0;
    let at = TrackPhase {
        span_cycles: 0.0,
        beam_cycles: lead / p.track.beam_length,
        gap: 0.0,
    };
    let (state, out) = stepper.initial(at);
    let outs: Vec<_> = std::iter::once(&out)
        .chain(stepper.trailing(&state))
        .collect();
    let loads: Vec<(f64, f64)> = [0.0, 3.0, 5.0]
        .iter()
        .zip(&outs)
        .map(|(d, o)| (lead - d - 24.0, o.contact_force))
        .collect();
    let curves: Vec<Vec<f64>> = loads
        .iter()
        .map(|(x, _)| fem.deflection_curve(*x).unwrap().1)
        .collect();
    let fe_at_node =
        |j: usize| -> f64 { loads.iter().zip(&curves).map(|((_, f), c)| f * c[j]).sum() };
    println!("node x [m]  reduced [mm]  FE [mm]");
    for j in 0..=8 {
        let x = 24.0 + j as f64;
        let c = stepper.coefficients();
        let reduced = c.rail_position(&state.coupled, x) - c.rail().static_sag(x);
        println!(
            "{x:10.1}  {:12.6}  {:7.6}",
            reduced * 1e3,
            fe_at_node(j) * 1e3
        );
        assert!(
            (reduced - fe_at_node(j)).abs() <= 1e-6 * fe_at_node(j).abs(),
            "node at {x} m"
        );
    }
    let sag = |x: f64| stepper.coefficients().rail().static_sag(x);
    for ((x, f), o) in loads.iter().zip(&outs) {
        let want = sag(x + 24.0) + fe_at_node(x.round() as usize);
        assert!(*f > 55.0, "every collector presses: {f} N");
        assert!(
            (o.rail_uplift - want).abs() <= 1e-6 * want,
            "uplift at {} m",
            x + 24.0
        );
    }
    // The leading collector's contact law at rest: F = k_c (z_H − w(x)), z_H its head.
    let z_head = stepper.positions(&state).z_head;
    let law = 82_300.0 * (z_head - out.rail_uplift);
    assert!(
        (out.contact_force - law).abs() <= 1e-9 * law,
        "{} N against k_c (z_H − w) = {law} N",
        out.contact_force
    );
}

#[test]
fn a_train_reports_every_collector_in_json_parquet_and_report() {
    let json = simulate_json(&set_args(&metro_with(&[
        "train.pantograph_offsets=[0.0, 16.0]",
    ])));
    let collectors = json["collectors"].as_array().unwrap();
    assert_eq!(collectors.len(), 2);
    for (i, c) in collectors.iter().enumerate() {
        assert_eq!(c["collector"], i as u64);
        for key in [
            "std_n",
            "mean_n",
            "rail_uplift_max_m",
            "support_uplift_max_m",
        ] {
            assert!(c[key].is_number(), "collector {i}: {key}");
        }
    }
    assert_eq!(collectors[0]["std_n"], json["std_n"]);
    assert_ne!(collectors[1]["std_n"], json["std_n"]);

    // A sweep over one collector and two: one row per collector, the `collector` column.
    let dir = scratch("train-sweep");
    let sweep = dir.join("train.toml");
    let mut text = format!("models = [\"linear\"]\n\n{}", metro_set_table());
    text.push_str(
        "\n[[axis]]\nkey = \"train.pantograph_offsets\"\nvalues = [[0.0], [0.0, 16.0]]\n\n\
         [[axis]]\nkey = \"simulation.speed_kmh\"\nvalues = [80.0, 100.0]\n",
    );
    std::fs::write(&sweep, text).unwrap();
    let out = dir.join("train.parquet");
    crate::common::run_sweep_ok(&sweep, &out, &[]);
    let df = ParquetReader::new(std::fs::File::open(&out).unwrap())
        .finish()
        .unwrap();
    assert_eq!(df.height(), 2 + 4, "2 instances of one collector, 2 of two");
    let collector: Vec<u64> = df
        .column("collector")
        .unwrap()
        .u64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    let offsets: Vec<String> = df
        .column("train.pantograph_offsets")
        .unwrap()
        .str()
        .unwrap()
        .into_no_null_iter()
        .map(str::to_string)
        .collect();
    for (c, o) in collector.iter().zip(&offsets) {
        assert!(*c == 0 || o == "[0.0, 16.0]", "collector {c} of {o}");
    }
    assert_eq!(collector.iter().filter(|c| **c == 1).count(), 2);
    // The two-collector rows at 100 km/h are `simulate`'s collectors, in order.
    let speeds: Vec<f64> = df
        .column("speed_kmh")
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    let std: Vec<f64> = df
        .column("std_n")
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    for (i, c) in collectors.iter().enumerate() {
        let row = (0..df.height())
            .find(|&r| {
                speeds[r] == 100.0 && offsets[r] == "[0.0, 16.0]" && collector[r] == i as u64
            })
            .expect("the row of this collector");
        assert_eq!(std[row], c["std_n"].as_f64().unwrap(), "collector {i}");
    }
    let report = pantosweep(&["report", out.to_str().unwrap()], &[]);
    let text = String::from_utf8_lossy(&report.stdout);
    assert!(report.status.success(), "{text}");
    assert!(text.contains("linear #1"), "{text}");
}

/// `simulate` with `offsets` on the metro line: exit 2 and a message naming the key and value.
fn refused(offsets: &str, extra: &[&str], why: &str) {
    let set = format!("train.pantograph_offsets={offsets}");
    let mut sets = metro_with(extra);
    sets.push(&set);
    let mut args = vec!["simulate"];
    args.extend(set_args(&sets));
    let run = pantosweep(&args, &[]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{offsets}: {err}");
    assert!(
        err.contains("train.pantograph_offsets") && err.contains(why),
        "{offsets}: {err}"
    );
}

#[test]
fn bad_offsets_are_refused_naming_the_key_and_value() {
    refused("[0.0, -20.0]", &[], "≥ 0 m, not -20");
    refused("[0.0, 40.0, 20.0]", &[], "20 is not behind 40");
    refused("[0.0, 1.0, 2.0, 3.0, 4.0]", &[], "1 to 4 collectors, not 5");
    refused("[10.0, 20.0]", &[], "the leading collector's own, 0 m");
    refused("[0.0, 90.0]", &[], "shorter than the 80 m line");
    // 10 spans less 3 at either end leave 32 m: a train of 40 m leaves nothing to each.
    refused("[0.0, 40.0]", &[], "leave nothing of each collector's path");
    refused(
        "[0.0, 20.0]",
        &["catenary.model=\"stiffness\""],
        "need catenary.model = \"dynamic\"",
    );
    // A sweep writes nothing.
    let dir = scratch("train-refused");
    let sweep = dir.join("bad.toml");
    std::fs::write(
        &sweep,
        "models = [\"linear\"]\n[set]\n\"catenary.model\" = \"dynamic\"\n\
         \"catenary.spans\" = 10\n\"catenary.ei\" = 2.69e5\n\"catenary.k_support\" = 6.0e4\n\
         \"catenary.contact_stiffness\" = 82300.0\n\"catenary.modes\" = 20\n\
         \"train.pantograph_offsets\" = [0.0, 3.0, 2.0]\n",
    )
    .unwrap();
    let out = dir.join("bad.parquet");
    let run = crate::common::run_sweep(&sweep, &out, &[]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{err}");
    assert!(
        err.contains("train.pantograph_offsets") && err.contains("[0.0, 3.0, 2.0]"),
        "{err}"
    );
    assert!(!out.exists(), "nothing written");
    assert!(
        std::fs::read_dir(&dir).unwrap().count() == 1,
        "only the sweep file in {}",
        dir.display()
    );
}

#[test]
fn the_gpu_engine_runs_a_train_on_the_cpu_and_says_so() {
    if crate::common::gpu_or_skip().is_none() {
        return;
    }
    let sets = metro_with(&["train.pantograph_offsets=[0.0, 16.0]"]);
    let mut args = vec!["simulate", "--engine", "gpu", "--json"];
    args.extend(set_args(&sets));
    let run = pantosweep(&args, &[]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    assert!(err.contains("do not model several collectors"), "{err}");
    let gpu: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let mut cpu_args = vec!["--engine", "cpu"];
    cpu_args.extend(set_args(&sets));
    let cpu = simulate_json(&cpu_args);
    assert_eq!(gpu["collectors"], cpu["collectors"]);
}

#[test]
fn a_hunt_scores_the_worst_collector_or_the_one_asked() {
    use pantosweep::sweep::hunt::{HuntSpec, Objective};
    let train = validated(&metro_with(&["train.pantograph_offsets=[0.0, 16.0]"]));
    let (r, _) = cpu::run_single(&train, false);
    let (lead, trail) = (r.stats.std_n, r.trailing[0].stats.std_n);
    assert_ne!(lead, trail, "the two collectors' σ differ");
    let spec = |collector| HuntSpec {
        min_kmh: 60.0,
        max_kmh: 120.0,
        tolerance_kmh: 0.5,
        objective: Objective::MaxStd,
        collector,
    };
    assert_eq!(spec(Some(0)).scored(&r), (0, lead));
    assert_eq!(spec(Some(1)).scored(&r), (1, trail));
    let worst = if trail > lead { (1, trail) } else { (0, lead) };
    assert_eq!(spec(None).scored(&r), worst);
    assert_eq!(Objective::MaxStd.of_collector(&r, 2), None);

    // `hunt --collector` past the train's collectors is refused before anything runs.
    let dir = scratch("hunt-collector");
    let sweep = dir.join("one.toml");
    let mut text = metro_set_table();
    text.push_str("\n[[axis]]\nkey = \"track.tolerance\"\nvalues = [0.001, 0.002]\n");
    std::fs::write(&sweep, text).unwrap();
    let out = dir.join("hunt.parquet");
    let run = pantosweep(
        &[
            "hunt",
            sweep.to_str().unwrap(),
            "--speed-kmh",
            "60..120",
            "--collector",
            "1",
            "--engine",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--collector") && stderr.contains("1 collector(s)"),
        "{stderr}"
    );
    assert!(!out.exists());
}

#[test]
fn a_convergence_study_of_a_train_judges_its_worst_collector() {
    use pantosweep::sweep::converge::{Choice, Study};
    let train = validated(&metro_with(&["train.pantograph_offsets=[0.0, 16.0]"]));
    let study = Study::plan(&train, &[Choice::Dt], 3).unwrap();
    let results = cpu::run_linear(&study.runs(), pantosweep::engine::Precision::F64, &|_| {});
    assert!(results.iter().all(|r| r.trailing.len() == 1));
    let report = study.evaluate(&results, 1e-2);
    let collectors = |r: &pantosweep::engine::RunResult| vec![r.stats, r.trailing[0].stats];
    let (base, half) = (collectors(&results[0]), collectors(&results[1]));
    let first = &report.refinements[0];
    let mut from_trailing = 0;
    for &(name, change) in &first.changes {
        let stat = |s: &pantosweep::stats::ContactStats| match name {
            "mean_n" => s.mean_n,
            "std_n" => s.std_n,
            "max_n" => s.max_n,
            "min_n" => s.min_n,
            _ => unreachable!(),
        };
        // Each collector's change, on the study's scale (σ's at least 0.1 % of F_m, the
        // minimum's at least 10 %).
        let each: Vec<f64> = (0..2)
            .map(|c| {
                let scale = match name {
                    "std_n" => stat(&base[c]).abs().max(1e-3 * base[c].mean_n.abs()),
                    "min_n" => stat(&base[c]).abs().max(0.1 * base[c].mean_n.abs()),
                    _ => stat(&base[c]).abs(),
                };
                (stat(&half[c]) - stat(&base[c])).abs() / scale
            })
            .collect();
        assert_eq!(change, each[0].max(each[1]), "{name}: {each:?}");
        from_trailing += (each[1] > each[0]) as usize;
    }
    println!("{:?}", report.to_json());
    assert!(
        from_trailing > 0,
        "some statistic changes most on the trailing collector: {:?}",
        first.changes
    );
    // The second step's observed orders are finite where both changes are not 0.
    let second = report.refinements[1].order.as_ref().expect("an order");
    assert!(second.iter().all(|(_, p)| p.is_finite()), "{second:?}");
}
