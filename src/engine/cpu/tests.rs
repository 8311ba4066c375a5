//! The CPU engine against plain references: the group loop and the lanes. (The SIMD levels
//! are checked against each other in `tests/it/engine_cpu.rs`: this build compiles the portable
//! lanes only.)

use super::*;
use crate::engine::timing::PhaseRates;
use crate::engine::CHUNK_STEPS;
use crate::integrate::stepper::TrackPhase;
use crate::params::ParamsBuilder;
use crate::stats::StatsAccumulator;

/// Instances over speed, tolerance and stiffness, some losing contact, with uneven group fill.
fn instances(n: usize) -> Vec<BuiltModel> {
    (0..n)
        .map(|i| {
            let mut b = ParamsBuilder::defaults();
            let mut set = |k: &str, v: f64| b.set(k, toml::Value::Float(v), "test").unwrap();
            set("simulation.speed_kmh", 10.0 + 7.0 * i as f64);
            set("track.tolerance", 0.002 * (1 + i % 7) as f64);
            set("catenary.k_max", 1.21e5 + 3e4 * (i % 3) as f64);
            set("simulation.duration", 0.5 + 0.1 * (i % 2) as f64);
            set("simulation.skip", 0.1);
            crate::model::validated(&b).unwrap()
        })
        .collect()
}

#[test]
fn the_group_loop_matches_a_plain_per_step_loop() {
    // The scalar reference written the plain way: every step, every statistic, in order,
    // with the bumps always evaluated (no chunk hint).
    for p in instances(3) {
        let timing = Timing::of(&p);
        let stepper = LinearStepper::<f64>::new(&[&p]);
        let rates = PhaseRates::of(&p);
        let at = |n: u64| {
            let chunk = n - n % CHUNK_STEPS as u64;
            let (span, beam) = rates.at(chunk);
            let k = (n - chunk) as f64;
            TrackPhase {
                span_cycles: span + k * rates.span,
                beam_cycles: beam + k * rates.beam,
                gap: 0.0,
            }
        };
        let (mut s, out0) = stepper.initial(at(0));
        let mut acc = StatsAccumulator::new(p.pantograph.static_force);
        let mut prev = out0.in_contact;
        for n in 0..=timing.steps {
            let out = if n == 0 {
                out0
            } else {
                stepper.step(&mut s, at(n))
            };
            if n >= timing.first_counted {
                acc.push(
                    (n, out.contact_force),
                    prev,
                    (out.rail_uplift, out.support_uplift),
                );
            }
            prev = out.in_contact;
        }
        let (r, _) = run_single(&p, false);
        let want = acc.finish(|n| rates.x_at(n));
        assert_eq!(r.stats.samples, want.samples);
        assert_eq!(r.stats.max_n, want.max_n);
        assert_eq!(
            r.stats.max_at_m, want.max_at_m,
            "the first step of the maximum"
        );
        assert_eq!(r.stats.min_n, want.min_n);
        assert_eq!(r.stats.contact_losses, want.contact_losses);
        assert_eq!(r.stats.contact_loss_pct, want.contact_loss_pct);
        // The phases here are formed without the loop's fused multiply-add: the last bit
        // of the deflection may differ.
        let near = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
        assert!(near(r.stats.rail_uplift_max_m, want.rail_uplift_max_m));
        assert!(near(r.stats.rail_uplift_min_m, want.rail_uplift_min_m));
        assert!((r.stats.mean_n - want.mean_n).abs() < 1e-9 * want.mean_n);
        assert!((r.stats.std_n - want.std_n).abs() < 1e-6 * want.std_n.max(1e-9));
    }
}
