//! The causal Butterworth low-pass (src/signal.rs) against the closed form of the bilinear
//! Butterworth, |H(e^{jωT})|² = 1 / (1 + (tan(ωT/2) / tan(ω_c T/2))^{2N}): from its coefficients
//! and from the filtered response of long sines; its DC gain, steady state, poles, group delay,
//! lanes, and its rejection of bad input.

use crate::common::rel;
use pantosweep::real::Lanes;
use pantosweep::stats::lowpass::{
    bilinear_butterworth_gain, Butterworth, ButterworthState, FilterError, DEFAULT_ORDER,
    KEY_CUTOFF, KEY_ORDER, KEY_SAMPLE_STEP, MAX_ORDER,
};
use std::f64::consts::PI;

const FS: f64 = 10_000.0; // Hz: Δt = 1e-4 s, the default step

/// −3 dB at f_c, and the pass and stop bands, from H(z) on the unit circle, for every order and
/// three cut-offs (f_c / f_s from 0.002, a 20 Hz line-test filter at Δt = 1e-4 s, to 0.1).
#[test]
fn coefficients_follow_the_closed_form() {
    let mut worst = 0.0_f64;
    for order in 1..=MAX_ORDER {
        for fc in [20.0, 200.0, 1000.0] {
            let filter = Butterworth::new(order, fc, FS).unwrap();
            assert_eq!(filter.sections().len(), order.div_ceil(2));
            let cut = filter.response(fc).norm();
            assert!(
                rel(cut, 0.5_f64.sqrt()) <= 1e-9,
                "N = {order}, f_c = {fc}: |H(f_c)| = {cut}"
            );
            for f in [0.2 * fc, 0.5 * fc, 0.9 * fc, 1.1 * fc, 3.0 * fc, 0.4 * FS] {
                let exact = bilinear_butterworth_gain(order, fc, FS, f);
                let got = filter.response(f).norm();
                assert!(
                    rel(got, exact) <= 1e-9,
                    "N = {order}, f_c = {fc}, f = {f}: {got} vs {exact}"
                );
                worst = worst.max(rel(got, exact));
            }
            // Monotone: Butterworth has no ripple.
            let mut last = 1.0;
            for i in 0..400 {
                let g = filter.response(i as f64 * 0.001 * FS).norm();
                assert!(
                    g <= last + 1e-12,
                    "N = {order}, f_c = {fc}: ripple at {} Hz",
                    i as f64 * 10.0
                );
                last = g;
            }
        }
    }
    println!("coefficients vs closed form: worst {worst:.1e}");
}

/// The steady-state amplitude of a long sine through the running filter (least-squares
/// amplitude over whole periods, after the transient) is the closed-form gain, ≤ 1e-4.
#[test]
fn filtered_sines_have_the_closed_form_amplitude() {
    let fc = 200.0;
    let mut worst = 0.0_f64;
    for order in [1, 2, 3, DEFAULT_ORDER, 7, MAX_ORDER] {
        let filter = Butterworth::new(order, fc, FS).unwrap();
        // 40, 200 and 600 Hz have whole periods in 250, 50 and 50/3 samples: 1 s is whole.
        for f in [0.2 * fc, fc, 3.0 * fc] {
            let mut state = filter.state::<f64>();
            let (settle, measure) = (10_000, 10_000);
            let omega = 2.0 * PI * f / FS;
            let (mut s, mut c) = (0.0, 0.0);
            for n in 0..settle + measure {
                let y = state.process((omega * n as f64).sin());
                if n >= settle {
                    s += y * (omega * n as f64).sin();
                    c += y * (omega * n as f64).cos();
                }
            }
            let amplitude = 2.0 * (s * s + c * c).sqrt() / measure as f64;
            let exact = bilinear_butterworth_gain(order, fc, FS, f);
            println!("N = {order:2}, f = {f:5} Hz: {amplitude:.8e} vs {exact:.8e}");
            assert!(
                rel(amplitude, exact) <= 1e-4,
                "N = {order}, f = {f}: {amplitude} vs {exact}"
            );
            worst = worst.max(rel(amplitude, exact));
        }
    }
    println!("sines vs closed form: worst {worst:.1e}");
}

/// Unit DC gain (to a few ulps: the numerators are formed for it); from the steady state of a
/// constant its value passes unchanged, bit for bit, from the first sample (the state-variable
/// sections: v3 = 0, v2 = ic2); from rest a step settles on it.
#[test]
fn dc_gain_is_one_and_the_steady_state_is_exact() {
    for order in 1..=MAX_ORDER {
        let filter = Butterworth::new(order, 20.0, FS).unwrap();
        let dc = filter.response(0.0).norm();
        assert!(
            (dc - 1.0).abs() <= 8.0 * f64::EPSILON,
            "N = {order}: DC gain {dc}"
        );
        let x0 = 59.2;
        let mut state = filter.state::<f64>();
        state.steady_state(x0);
        let mut worst = 0.0_f64;
        for n in 0..5000 {
            let y = state.process(x0);
            assert!(y == x0, "N = {order}, sample {n}: {y}");
            worst = worst.max(rel(y, x0));
        }
        println!(
            "N = {order:2}: DC gain − 1 = {:.1e}, steady state held to {worst:.1e}",
            dc - 1.0
        );
        let mut state = filter.state::<f64>();
        let mut y = 0.0;
        for _ in 0..20_000 {
            y = state.process(x0);
        }
        assert!(rel(y, x0) <= 1e-9, "N = {order}: the step settles on {y}");
    }
}

/// Every pole is inside the unit circle, and they are the bilinear images
/// (1 + K s_k)/(1 − K s_k) of the analogue poles s_k = exp(jπ (2k + N − 1)/(2N)).
#[test]
fn poles_are_stable_and_are_the_bilinear_images() {
    use rustfft::num_complex::Complex64;
    for order in 1..=MAX_ORDER {
        for fc in [20.0, 1000.0, 4000.0] {
            let filter = Butterworth::new(order, fc, FS).unwrap();
            let poles = filter.poles();
            assert_eq!(poles.len(), order);
            let k = (PI * fc / FS).tan();
            for p in &poles {
                assert!(p.norm() < 1.0, "N = {order}, f_c = {fc}: pole {p}");
                let matched = (1..=order).any(|j| {
                    let s = Complex64::from_polar(
                        1.0,
                        PI * (2 * j + order - 1) as f64 / (2 * order) as f64,
                    );
                    ((1.0 + s * k) / (1.0 - s * k) - p).norm() <= 1e-10
                });
                assert!(
                    matched,
                    "N = {order}, f_c = {fc}: pole {p} is no bilinear image"
                );
            }
        }
    }
}

/// The group delay at DC: −d arg H / dω by a central difference at ω → 0.
#[test]
fn group_delay_at_dc_matches_the_phase_slope() {
    for order in [1, 4, DEFAULT_ORDER, 9] {
        let filter = Butterworth::new(order, 20.0, FS).unwrap();
        let df = 1e-3; // Hz
        let phase = |f: f64| filter.response(f).arg();
        let slope = -(phase(df) - phase(-df)) / (2.0 * 2.0 * PI * df);
        let tau = filter.dc_group_delay();
        assert!(rel(slope, tau) <= 1e-5, "N = {order}: {slope} vs {tau} s");
    }
    let six = Butterworth::new(6, 20.0, FS).unwrap().dc_group_delay();
    assert!((six - 0.0307).abs() < 2e-4, "{six} s");
}

/// Lanes of filters of different orders and cut-offs give each filter's own output bit for bit.
#[test]
fn lanes_of_mixed_filters_equal_each_filter() {
    let filters = [
        Butterworth::new(1, 35.0, FS).unwrap(),
        Butterworth::new(6, 20.0, FS).unwrap(),
        Butterworth::new(9, 500.0, FS).unwrap(),
        Butterworth::new(4, 2000.0, FS).unwrap(),
    ];
    let refs: [&Butterworth; 4] = std::array::from_fn(|i| &filters[i]);
    let mut lanes = ButterworthState::<Lanes<f64, 4>>::lanes(&refs);
    let mut singles: Vec<_> = filters.iter().map(|f| f.state::<f64>()).collect();
    let x = |n: usize| 59.2 + 3.0 * (0.013 * n as f64).sin() + ((n * 7919) % 13) as f64 * 0.1;
    lanes.steady_state(Lanes([x(0); 4]));
    for s in &mut singles {
        s.steady_state(x(0));
    }
    for n in 0..5000 {
        let y = lanes.process(Lanes([x(n); 4]));
        for (i, s) in singles.iter_mut().enumerate() {
            assert_eq!(y.0[i], s.process(x(n)), "lane {i} sample {n}");
        }
    }
}

/// In f32 (on the deviation F_c − F_s, as the module doc says) the 20 Hz filter at Δt = 1e-4 s
/// follows f64 within its rounding floor, about ε_f32 / K per section of the signal's amplitude
/// (the state-variable sections; the transposed direct form II before them had ε_f32 / K², 160×
/// more here), a constant from its steady state passes bit for bit, and one from rest settles
/// within that floor of its value.
#[test]
fn f32_stays_within_its_rounding_floor() {
    let filter = Butterworth::new(DEFAULT_ORDER, 20.0, FS).unwrap();
    let (mut s32, mut s64) = (filter.state::<f32>(), filter.state::<f64>());
    let d = |n: usize| 3.0 * (0.013 * n as f64).sin() + ((n * 7919) % 13) as f64 * 0.1 - 0.6;
    let (mut worst, mut amplitude) = (0.0_f64, 0.0_f64);
    for n in 0..50_000 {
        let (a, b) = (s32.process(d(n) as f32) as f64, s64.process(d(n)));
        worst = worst.max((a - b).abs());
        amplitude = amplitude.max(d(n).abs());
    }
    let k = (PI * 20.0 / FS).tan();
    let bound = amplitude * filter.sections().len() as f64 * f32::EPSILON as f64 / k;
    println!("f32 vs f64: worst {worst:.2e} N on ±{amplitude:.2} N (bound {bound:.2e} N)");
    assert!(worst <= bound, "f32 off by {worst} N");

    // A constant, from its steady state or from rest, within the registers' rounding floor.
    let floor = filter.sections().len() as f32 * f32::EPSILON / k as f32;
    let x0 = 2.5_f32;
    let mut s = filter.state::<f32>();
    s.steady_state(x0);
    let mut held = 0.0_f32;
    for _ in 0..1000 {
        held = held.max((s.process(x0) - x0).abs() / x0);
    }
    let mut s = filter.state::<f32>();
    let mut y = 0.0;
    for _ in 0..40_000 {
        y = s.process(x0);
    }
    let settled = (y - x0).abs() / x0;
    println!("f32 constant held to {held:.1e}, step settled to {settled:.1e} (floor {floor:.1e})");
    assert!(held == 0.0 && settled <= floor, "{held} {settled}");
}

/// Bad orders, cut-offs and sample rates are rejected, naming the key.
#[test]
fn bad_filters_are_rejected_naming_the_key() {
    let key_of = |order: usize, fc: f64, fs: f64| match Butterworth::new(order, fc, fs) {
        Err(FilterError::Invalid { key, .. }) => key,
        Ok(_) => panic!("accepted N = {order}, f_c = {fc}, f_s = {fs}"),
    };
    assert_eq!(key_of(0, 20.0, FS), KEY_ORDER);
    assert_eq!(key_of(MAX_ORDER + 1, 20.0, FS), KEY_ORDER);
    for fc in [FS / 2.0, 0.6 * FS, 0.0, -5.0, f64::NAN, f64::INFINITY] {
        assert_eq!(key_of(6, fc, FS), KEY_CUTOFF, "f_c = {fc}");
    }
    for fs in [0.0, -1.0, f64::NAN] {
        assert_eq!(key_of(6, 20.0, fs), KEY_SAMPLE_STEP, "f_s = {fs}");
    }
    let message = Butterworth::new(6, 6000.0, FS).unwrap_err().to_string();
    assert!(
        message.contains("simulation.lowpass_hz") && message.contains("5000"),
        "{message}"
    );
    // Just below Nyquist is a valid (if pointless) filter.
    Butterworth::new(6, 0.499 * FS, FS).unwrap();
}
