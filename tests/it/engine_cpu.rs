//! Invariants of the CPU engine: lanes are the scalar step run side by side, and results do not
//! depend on the thread count or on the other instances of a batch.

use pantosweep::engine::cpu::{run_linear, run_linear_at, run_single, SimdLevel};
use pantosweep::engine::{Precision, RunResult};
use pantosweep::model::BuiltModel;
use pantosweep::params::ParamsBuilder;

fn instances(n: usize) -> Vec<BuiltModel> {
    (0..n)
        .map(|i| {
            let mut b = ParamsBuilder::defaults();
            let set = |b: &mut ParamsBuilder, k: &str, v: f64| {
                b.set(k, toml::Value::Float(v), "test").unwrap()
            };
            set(&mut b, "simulation.speed_kmh", 15.0 + 5.0 * i as f64);
            set(&mut b, "track.tolerance", 0.001 * (1 + i % 5) as f64);
            set(&mut b, "catenary.k_max", 1.21e5 + 2e3 * (i % 3) as f64);
            set(&mut b, "simulation.duration", 2.0);
            set(&mut b, "simulation.skip", 0.5);
            pantosweep::model::validated(&b).unwrap()
        })
        .collect()
}

fn with_threads(n: usize, f: impl FnOnce() -> Vec<RunResult> + Send) -> Vec<RunResult> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .unwrap()
        .install(f)
}

#[test]
fn every_simd_level_gives_bitwise_the_portable_result() {
    // The 2-DOF collector over speed, tolerance and stiffness (some instances lose contact,
    // groups fill unevenly), and the 3-mass chain on the stiffness rail.
    let mut ps: Vec<BuiltModel> = (0..45)
        .map(|i| {
            let mut b = ParamsBuilder::defaults();
            let mut set = |k: &str, v: f64| b.set(k, toml::Value::Float(v), "test").unwrap();
            set("simulation.speed_kmh", 10.0 + 7.0 * i as f64);
            set("track.tolerance", 0.002 * (1 + i % 7) as f64);
            set("catenary.k_max", 1.21e5 + 3e4 * (i % 3) as f64);
            set("simulation.duration", 0.5 + 0.1 * (i % 2) as f64);
            set("simulation.skip", 0.1);
            pantosweep::model::validated(&b).unwrap()
        })
        .collect();
    for i in 0..19 {
        let mut b = ParamsBuilder::defaults();
        for a in [
            "pantograph.model=\"chain\"",
            "pantograph.masses=[10.31, 6.15, 15.30]",
            "pantograph.stiffnesses=[53415.8, 6754.2, 40687.0]",
            "pantograph.dampings=[29.6, 0.2, 1.14]",
            "simulation.duration=0.6",
            "simulation.skip=0.1",
        ] {
            b.set_assignment(a, "test").unwrap();
        }
        b.set(
            "simulation.speed_kmh",
            toml::Value::Float(20.0 + 9.0 * i as f64),
            "test",
        )
        .unwrap();
        ps.push(pantosweep::model::validated(&b).unwrap());
    }
    for precision in [Precision::F64, Precision::F32] {
        let portable = run_linear_at(SimdLevel::Portable, &ps, precision, &|_| {});
        assert!(
            portable.iter().any(|r| r.stats.contact_losses > 0),
            "some instance loses contact"
        );
        for level in SimdLevel::available() {
            let got = run_linear_at(level, &ps, precision, &|_| {});
            assert_eq!(got, portable, "{level:?} {precision:?}");
        }
    }
    println!("levels checked: {:?}", SimdLevel::available());
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let ps = instances(37);
    for precision in [Precision::F64, Precision::F32] {
        let one = with_threads(1, || run_linear(&ps, precision, &|_| {}));
        let two = with_threads(2, || run_linear(&ps, precision, &|_| {}));
        let four = with_threads(4, || run_linear(&ps, precision, &|_| {}));
        assert_eq!(one, two, "{precision:?}");
        assert_eq!(one, four, "{precision:?}");
    }
}

#[test]
fn a_lane_gives_bitwise_the_scalar_result_whatever_its_neighbours() {
    let ps = instances(11);
    let batch = run_linear(&ps, Precision::F64, &|_| {});
    for (p, r) in ps.iter().zip(&batch) {
        let (single, _) = run_single(p, false);
        assert_eq!(&single, r);
    }
    // A different batch around the same instance gives the same result for it.
    let reversed: Vec<BuiltModel> = ps.iter().rev().cloned().collect();
    let back = run_linear(&reversed, Precision::F64, &|_| {});
    assert_eq!(back[10], batch[0]);
}

#[test]
fn f32_lanes_agree_with_f64() {
    let ps = instances(16);
    let a = run_linear(&ps, Precision::F64, &|_| {});
    let b = run_linear(&ps, Precision::F32, &|_| {});
    for (x, y) in a.iter().zip(&b) {
        assert!(
            (x.stats.mean_n / y.stats.mean_n - 1.0).abs() < 1e-5,
            "{:?} {:?}",
            x.stats,
            y.stats
        );
        assert!(
            (x.stats.std_n / y.stats.std_n - 1.0).abs() < 1e-2,
            "{:?} {:?}",
            x.stats,
            y.stats
        );
        assert!((x.stats.max_n / y.stats.max_n - 1.0).abs() < 1e-4);
    }
}

#[test]
fn progress_reaches_the_instance_count() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let ps = instances(19);
    let last = AtomicUsize::new(0);
    run_linear(&ps, Precision::F64, &|n| {
        last.fetch_max(n, Ordering::Relaxed);
    });
    assert_eq!(last.load(Ordering::Relaxed), 19);
}
