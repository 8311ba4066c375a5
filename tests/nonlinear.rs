use pantosweep::engine::cpu::*;
use pantosweep::integrate::explicit as lin;
use pantosweep::integrate::nonlinear::*;
use pantosweep::params::*;
fn params(sets: &[(&str, f64)]) -> Params {
    let mut b = ParamsBuilder::defaults();
    for (k, v) in sets { b.set(k, toml::Value::Float(*v), "test").unwrap(); }
    b.build().unwrap()
}
fn paper(p: &Params, t_end: f64, every: f64) -> Vec<f64> {
    let m = NonlinearModel::new(p).unwrap();
    let (mut s, out0) = initial_state(&m, m.phase_at(0.0)).unwrap();
    let n_end = (t_end / m.dt).round() as u64;
    let every_n = (every / m.dt).round() as u64;
    let mut out = vec![out0.contact_force];
    for n in 1..=n_end { let o = step(&m, &mut s, m.phase_at(n as f64 * m.dt)).unwrap(); if n % every_n == 0 { out.push(o.contact_force); } }
    out
}
fn rk4(p: &Params, dt: f64, t_end: f64, every: f64) -> Vec<f64> {
    let m = NonlinearModel::new(p).unwrap();
    let mut y = OdeState::at_rest(&m);
    let n_end = (t_end / dt).round() as u64;
    let every_n = (every / dt).round() as u64;
    let mut out = vec![];
    for n in 0..=n_end { let t = n as f64 * dt; if n % every_n == 0 { out.push(contact_force_at(&m, &y, t)); } if n < n_end { y = rk4_step(&m, &y, t, dt).unwrap().0; } }
    out
}
#[test]
fn scratch_conv() {
    let base = [("track.beam_length", 2.0), ("track.tolerance", 0.01), ("simulation.duration", 1.0), ("simulation.skip", 0.1)];
    let t_end = 0.3; let every = 0.004;
    let t0 = std::time::Instant::now();
    let r = rk4(&params(&base), 1e-5, t_end, every);
    println!("rk4 {:?}", t0.elapsed());
    let mut prev: Option<f64> = None;
    for dt in [8e-4, 4e-4, 2e-4, 1e-4, 5e-5] {
        let mut sets = base.to_vec(); sets.push(("simulation.dt", dt));
        let f = paper(&params(&sets), t_end, every);
        let e = f.iter().zip(&r).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        if let Some(pe) = prev { println!("dt {dt:e}: err {e:e} ratio {} order {}", pe / e, (pe / e).log2()); } else { println!("dt {dt:e}: err {e:e}"); }
        prev = Some(e);
    }
    let fmax = r.iter().cloned().fold(0.0, f64::max); let fmin = r.iter().cloned().fold(1e9, f64::min);
    println!("F range {fmin} {fmax}");
}

fn displaced_nl(p: &Params, d_alpha: f64, t_end: f64) -> (Vec<(f64, f64, f64)>, f64) {
    let m = NonlinearModel::new(p).unwrap();
    let alpha = m.frame.working_angle + d_alpha;
    let u = m.frame.frame_displacement(alpha).unwrap();
    let mut s = NonlinearState { alpha, u_head: u, ..Default::default() };
    let n_end = (t_end / m.dt).round() as u64;
    let mut out = vec![];
    for n in 0..=n_end { let o = step(&m, &mut s, m.phase_at(n as f64 * m.dt)).unwrap(); out.push((n as f64 * m.dt, o.contact_force, s.u_frame)); }
    (out, u)
}
fn displaced_lin(p: &Params, u: f64, t_end: f64) -> Vec<(f64, f64, f64)> {
    let m = NonlinearModel::new(p).unwrap();
    let lp = m.linearized_params(p);
    let c = lin::LinearCoefficients::new(&lp);
    let rates = PhaseRates::of(&lp);
    let mut s = lin::LinearState { u_frame: u, u_head: u, ..Default::default() };
    let n_end = (t_end / m.dt).round() as u64;
    let mut out = vec![];
    for n in 0..=n_end { let (a, b) = rates.at(n); let o = lin::step(&c, &mut s, lin::TrackPhase { span_cycles: a, beam_cycles: b }); out.push((n as f64 * m.dt, o.contact_force, s.u_frame)); }
    out
}
#[test]
fn scratch_large() {
    for da in [-1e-3, -0.02, -0.05, -0.08] {
        let p = params(&[("track.tolerance", 0.0), ("catenary.k_min", 121000.0)]);
        let (nl, u) = displaced_nl(&p, da, 0.6);
        let l = displaced_lin(&p, u, 0.6);
        let first = |v: &[(f64, f64, f64)]| v.iter().find(|x| x.1 > 0.0).map(|x| x.0).unwrap();
        let peak = |v: &[(f64, f64, f64)]| v.iter().map(|x| x.1).fold(0.0, f64::max);
        let sd = |v: &[(f64, f64, f64)]| { let n = v.len() as f64; let m = v.iter().map(|x| x.1).sum::<f64>() / n; (v.iter().map(|x| (x.1 - m).powi(2)).sum::<f64>() / n).sqrt() };
        println!("da {da} u {u}: first contact NL {} L {}; peak NL {} L {}; sd NL {} L {}", first(&nl), first(&l), peak(&nl), peak(&l), sd(&nl), sd(&l));
    }
}
#[test]
fn scratch_large2() {
    for da in [-1e-4, -1e-3, -0.02, -0.05, -0.08] {
        let p = params(&[("track.tolerance", 0.0), ("catenary.k_min", 121000.0)]);
        let (nl, u) = displaced_nl(&p, da, 0.4);
        let l = displaced_lin(&p, u, 0.4);
        let num: f64 = nl.iter().zip(&l).map(|(a, b)| (a.1 - b.1).powi(2)).sum();
        let den: f64 = l.iter().map(|b| (b.1 - 59.2).powi(2)).sum();
        let numz: f64 = nl.iter().zip(&l).map(|(a, b)| (a.2 - b.2).powi(2)).sum();
        let denz: f64 = l.iter().map(|b| (b.2).powi(2)).sum();
        let zmax_nl = nl.iter().map(|x| x.2).fold(f64::MIN, f64::max);
        let zmax_l = l.iter().map(|x| x.2).fold(f64::MIN, f64::max);
        println!("da {da}: rel L2 F {:.4} z {:.4}; zmax NL {zmax_nl} L {zmax_l}", (num/den).sqrt(), (numz/denz).sqrt());
    }
}
#[test]
fn scratch_conv2() {
    let p0 = params(&[("track.tolerance", 0.0)]);
    let m0 = NonlinearModel::new(&p0).unwrap();
    let alpha = m0.frame.working_angle - 0.08;
    let u = m0.frame.frame_displacement(alpha).unwrap();
    let y0 = OdeState { alpha, u_head: u, ..Default::default() };
    let t_end = 0.09;
    let dt_ref = 1e-5;
    let mut y = y0;
    for n in 0..(t_end / dt_ref).round() as u64 { y = rk4_step(&m0, &y, n as f64 * dt_ref, dt_ref).unwrap().0; }
    let mut prev: Option<f64> = None;
    for dt in [8e-4, 4e-4, 2e-4, 1e-4, 5e-5] {
        let p = params(&[("track.tolerance", 0.0), ("simulation.dt", dt)]);
        let m = NonlinearModel::new(&p).unwrap();
        let (mut s, _) = state_from_ode(&m, &y0, 0.0).unwrap();
        for n in 1..=(t_end / dt).round() as u64 { step(&m, &mut s, m.phase_at(n as f64 * dt)).unwrap(); }
        let e = (s.alpha - y.alpha).abs() / 0.08 + (s.alpha_dot - y.alpha_dot).abs() / 1.5;
        if let Some(pe) = prev { println!("dt {dt:e}: err {e:e} order {}", (pe / e).log2()); } else { println!("dt {dt:e}: err {e:e}"); }
        prev = Some(e);
    }
    println!("alpha {} dot {} u_head {}", y.alpha - m0.frame.working_angle, y.alpha_dot, y.u_head);
}
