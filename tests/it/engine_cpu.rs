//! Invariants of the CPU engine: lanes are the scalar step run side by side, and results do not
//! depend on the thread count or on the other instances of a batch.

use pantosweep::engine::cpu::{run_linear, run_single};
use pantosweep::engine::{Precision, RunResult};
use pantosweep::params::{Params, ParamsBuilder};

fn instances(n: usize) -> Vec<Params> {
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
    let reversed: Vec<Params> = ps.iter().rev().cloned().collect();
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
