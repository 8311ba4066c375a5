#!/usr/bin/env python3
"""Peers of pantosweep's CPU linear engine: the same model written in JAX and in NumPy.

Run through ``benches/peers/run.sh`` (which makes the virtual environment and builds pantosweep).
One invocation runs, on the same batch:

* ``pantosweep bench --json`` (f64 and f32), which prints its timing, the batch's dt, step count
  and first counted step, and every instance's statistics;
* JAX on the CPU: ``jax.vmap`` over instances of a ``jax.lax.scan`` over steps, f64 and f32
  (``jax_enable_x64`` on; the f32 run uses float32 arrays throughout);
* NumPy, vectorised over instances (one Python loop over steps), f64 and f32;

checks that every peer's statistics agree with pantosweep's, instance by instance, and prints
instance-steps per second and the ratio pantosweep / peer.

The model is that of ``src/integrate/explicit.rs`` and ``src/model/{track,catenary}.rs``:

* state as deviations u = z − z_s from the static equilibrium (frame F, head H);
* K(x) = K0 (1 + λ cos 2π x/L), penalty contact F_c = K max(z_H,s + u_H, 0), and in contact
  F_s − F_c = −λ cos(2π x/L) F_s − K u_H (out of contact F_s);
* the raised-cosine finger-plate bump Z_b of height e and length l_p at every beam joint
  x_j = j L_b, j ≥ 1, with its slope dZ_b/dx; ζ = (K_b Z_b + C_b V dZ_b/dx) / M_b (paper mode),
  applied to the head (and to the frame when ``full_base_excitation``);
* frame friction B_F tanh(v_F / v_ε);
* Newmark β = 0, γ = ½: positions explicitly, predicted velocities ṽ = v + ½Δt a, accelerations
  from (M + ½Δt C_t) a = r where C_t adds friction's tangent B_F (1 − tanh²)/v_ε to the frame
  diagonal (the implicit linearisation of the friction about ṽ), a 2×2 solve, then trapezoidal
  velocities v = ṽ + ½Δt a;
* statistics of F_c over the steps n with n·Δt ≥ skip (n = 0 … N_s, N_s = round(T/Δt)):
  mean, population σ (from sums of F_c − F_s), max, min.

The peers use the library functions (``jnp.cos``, ``jnp.tanh``, ``np.cos``...), not
pantosweep's polynomials: that is what a user of these libraries would write. The track phases
are n·V·Δt/L in the working precision. JAX's compile time is excluded: the function is compiled
ahead of time (``jit(...).lower(...).compile()``) and only the compiled call is timed. Every
engine and peer runs ``--repeat`` times (default 3) and the fastest run is reported, since the
2-core machines this is measured on are often shared with builds.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
import tomllib

import numpy as np

# Agreement with pantosweep, relative, per instance (stated in docs/performance.md and in the output).
TOLERANCES = {
    # f64: the peers differ from pantosweep only by libm cos/tanh vs its polynomials (≈1e-12)
    # and by how the phases are formed; the brief's bounds.
    "f64": {"mean_n": 1e-6, "std_n": 1e-3, "max_n": 1e-6, "min_n": 1e-6},
    # f32: both sides round differently (f32 libm vs polynomials, phases n·rate in f32 vs
    # re-anchored in f64 every chunk, plain f32 sums vs f64-merged blocks).
    # Measured worst cases: 1.3e-8 (mean), 3.7e-5 (σ), 8e-7 (max/min) over 20 s; 6e-9, 7e-6,
    # 5e-7 for 4096 instances over 5 s.
    "f32": {"mean_n": 1e-6, "std_n": 1e-3, "max_n": 1e-5, "min_n": 1e-5},
}


def collector(path: str) -> dict:
    with open(path, "rb") as f:
        return tomllib.load(f)


def coefficients(p: dict, speeds_kmh: np.ndarray) -> dict:
    """The per-instance constants, in f64, as ``LinearCoefficients::new`` forms them."""
    ph, cat, tr, bo, sim = p["pantograph"], p["catenary"], p["track"], p["bogie"], p["simulation"]
    dt = float(sim["dt"])
    half_dt = 0.5 * dt
    k0 = 0.5 * (cat["k_max"] + cat["k_min"])
    k_b = bo["k_air_spring"] + bo["k_oil_damper"] + 4.0 * bo["k_running_tyre"] + 2.0 * bo["k_guide_tyre"] + bo["k_stabilizing_tyre"]
    c_b = bo["c_air_spring"] + bo["c_oil_damper"] + 4.0 * bo["c_running_tyre"] + 2.0 * bo["c_guide_tyre"] + bo["c_stabilizing_tyre"]
    if bo.get("dynamic", False):
        sys.exit("peers.py: only the paper-mode (static) bogie is written here")
    speed = speeds_kmh / 3.6
    return {
        "dt": dt,
        "m_head": ph["m_head"], "k_head": ph["k_head"], "c_head": ph["c_head"],
        "m_frame": ph["m_frame"], "k_frame": ph["k_frame"], "c_frame": ph["c_frame"],
        "friction": ph["friction_frame"], "inv_v_eps": 1.0 / ph["friction_velocity"],
        "static_force": ph["static_force"],
        "k0": k0, "lambda": (cat["k_max"] - cat["k_min"]) / (cat["k_max"] + cat["k_min"]),
        "z_head_static": ph["static_force"] / k0,
        "chi": 1.0 if sim.get("full_base_excitation", False) else 0.0,
        # M + ½Δt C, order (F, H).
        "a_frame": ph["m_frame"] + (ph["c_frame"] + ph["c_head"]) * half_dt,
        "a_coupling": -ph["c_head"] * half_dt,
        "a_head": ph["m_head"] + ph["c_head"] * half_dt,
        "a_friction": 0.5 * dt * ph["friction_frame"] / ph["friction_velocity"],
        "beam_length": tr["beam_length"], "inv_plate_length": 1.0 / tr["plate_length"],
        "half_tolerance": 0.5 * tr["tolerance"],
        "bogie_k_over_m": k_b / bo["mass"], "bogie_c_over_m": c_b / bo["mass"],
        # Per instance: speed and the phase rates per step (cycles).
        "speed": speed,
        "span_rate": speed * dt / cat["span"],
        "beam_rate": speed * dt / tr["beam_length"],
    }


# ----------------------------------------------------------------------------------------- JAX


def jax_peer(c: dict, steps: int, first: int, dtype):
    """Returns (compiled function, its argument) for one precision; the call returns
    (sum_dev, sum_dev2, max, min) per instance."""
    import jax
    import jax.numpy as jnp

    fdt = jnp.float64 if dtype == "f64" else jnp.float32
    k = {name: fdt(v) for name, v in c.items() if np.ndim(v) == 0}
    per = {name: jnp.asarray(c[name], dtype=fdt) for name in ("speed", "span_rate", "beam_rate")}
    tau = fdt(2.0 * math.pi)

    def accelerations(u_h, v_h, u_f, v_f, n, speed, span_rate, beam_rate):
        nf = n.astype(fdt)
        beam = nf * beam_rate
        span = nf * span_rate
        # Finger plate at the nearest joint j ≥ 1.
        joint = jnp.round(beam)
        from_joint = (beam - joint) * k["beam_length"]
        q = from_joint * k["inv_plate_length"] + 0.5
        on_plate = (jnp.abs(from_joint) * k["inv_plate_length"] < 0.5) & (joint > 0.5)
        bump = jnp.where(on_plate, k["half_tolerance"] * (1.0 - jnp.cos(tau * q)), 0.0)
        slope = jnp.where(on_plate, k["half_tolerance"] * tau * k["inv_plate_length"] * jnp.sin(tau * q), 0.0)
        zeta = k["bogie_k_over_m"] * bump + k["bogie_c_over_m"] * (speed * slope)
        # Contact.
        variation = k["lambda"] * jnp.cos(tau * span)
        stiff = k["k0"] + k["k0"] * variation
        pen = k["z_head_static"] + u_h
        f_c = stiff * jnp.maximum(pen, 0.0)
        excess = jnp.where(pen > 0.0, -(variation * k["static_force"]) - stiff * u_h, k["static_force"])
        spring = k["k_head"] * (u_f - u_h) + k["c_head"] * (v_f - v_h)
        sign = jnp.tanh(v_f * k["inv_v_eps"])
        r_h = spring + excess - k["m_head"] * zeta
        r_f = -(k["k_frame"] * u_f) - k["c_frame"] * v_f - k["friction"] * sign - spring - k["chi"] * k["m_frame"] * zeta
        a_fr = k["a_frame"] + k["a_friction"] * (1.0 - sign * sign)
        inv_det = 1.0 / (a_fr * k["a_head"] - k["a_coupling"] * k["a_coupling"])
        a_f = (k["a_head"] * r_f - k["a_coupling"] * r_h) * inv_det
        a_h = (a_fr * r_h - k["a_coupling"] * r_f) * inv_det
        return a_h, a_f, f_c

    dt = k["dt"]
    half_dt = fdt(0.5) * dt
    half_dt2 = half_dt * dt

    def one_instance(speed, span_rate, beam_rate):
        zero = jnp.zeros((), fdt)
        a_h, a_f, f0 = accelerations(zero, zero, zero, zero, jnp.int32(0), speed, span_rate, beam_rate)
        counted0 = first == 0
        dev0 = f0 - k["static_force"]
        init = (
            zero, zero, a_h, zero, zero, a_f,
            jnp.where(counted0, dev0, 0.0), jnp.where(counted0, dev0 * dev0, 0.0),
            jnp.where(counted0, f0, -jnp.inf), jnp.where(counted0, f0, jnp.inf),
        )

        def body(carry, n):
            u_h, v_h, a_h, u_f, v_f, a_f, s1, s2, mx, mn = carry
            u_h = u_h + dt * v_h + half_dt2 * a_h
            u_f = u_f + dt * v_f + half_dt2 * a_f
            v_h = v_h + half_dt * a_h
            v_f = v_f + half_dt * a_f
            a_h, a_f, f_c = accelerations(u_h, v_h, u_f, v_f, n, speed, span_rate, beam_rate)
            v_h = v_h + half_dt * a_h
            v_f = v_f + half_dt * a_f
            counted = n >= first
            dev = f_c - k["static_force"]
            s1 = s1 + jnp.where(counted, dev, 0.0)
            s2 = s2 + jnp.where(counted, dev * dev, 0.0)
            mx = jnp.where(counted, jnp.maximum(mx, f_c), mx)
            mn = jnp.where(counted, jnp.minimum(mn, f_c), mn)
            return (u_h, v_h, a_h, u_f, v_f, a_f, s1, s2, mx, mn), None

        carry, _ = jax.lax.scan(body, init, jnp.arange(1, steps + 1, dtype=jnp.int32))
        return carry[6], carry[7], carry[8], carry[9]

    fn = jax.jit(jax.vmap(one_instance))
    args = (per["speed"], per["span_rate"], per["beam_rate"])
    compiled = fn.lower(*args).compile()
    return compiled, args


def run_jax(c: dict, steps: int, first: int, dtype: str, repeat: int = 1):
    """Compiles once (not timed), then keeps the fastest of `repeat` calls."""
    t0 = time.perf_counter()
    compiled, args = jax_peer(c, steps, first, dtype)
    compile_s = time.perf_counter() - t0
    best = None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = compiled(*args)
        out = [np.asarray(x.block_until_ready(), dtype=np.float64) for x in out]
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if best is None or wall < best[1]:
            best = (out, wall, cpu)
    return (*best, compile_s)


# --------------------------------------------------------------------------------------- NumPy


def run_numpy(c: dict, steps: int, first: int, dtype: str, repeat: int = 1):
    """The fastest of `repeat` runs."""
    return min((run_numpy_once(c, steps, first, dtype) for _ in range(repeat)), key=lambda r: r[1])


def run_numpy_once(c: dict, steps: int, first: int, dtype: str):
    f = np.float64 if dtype == "f64" else np.float32
    k = {name: f(v) for name, v in c.items() if np.ndim(v) == 0}
    speed = np.asarray(c["speed"], dtype=f)
    span_rate = np.asarray(c["span_rate"], dtype=f)
    beam_rate = np.asarray(c["beam_rate"], dtype=f)
    tau = f(2.0 * math.pi)
    zero = np.zeros_like(speed)
    slope_scale = k["half_tolerance"] * tau * k["inv_plate_length"]

    def accelerations(u_h, v_h, u_f, v_f, n):
        nf = f(n)
        beam = nf * beam_rate
        span = nf * span_rate
        joint = np.round(beam)
        from_joint = (beam - joint) * k["beam_length"]
        q = from_joint * k["inv_plate_length"] + f(0.5)
        on_plate = (np.abs(from_joint) * k["inv_plate_length"] < 0.5) & (joint > 0.5)
        arg = tau * q
        bump = np.where(on_plate, k["half_tolerance"] * (f(1.0) - np.cos(arg)), zero)
        slope = np.where(on_plate, slope_scale * np.sin(arg), zero)
        zeta = k["bogie_k_over_m"] * bump + k["bogie_c_over_m"] * (speed * slope)
        variation = k["lambda"] * np.cos(tau * span)
        stiff = k["k0"] + k["k0"] * variation
        pen = k["z_head_static"] + u_h
        f_c = stiff * np.maximum(pen, zero)
        excess = np.where(pen > 0.0, -(variation * k["static_force"]) - stiff * u_h, k["static_force"])
        spring = k["k_head"] * (u_f - u_h) + k["c_head"] * (v_f - v_h)
        sign = np.tanh(v_f * k["inv_v_eps"])
        r_h = spring + excess - k["m_head"] * zeta
        r_f = -(k["k_frame"] * u_f) - k["c_frame"] * v_f - k["friction"] * sign - spring - k["chi"] * k["m_frame"] * zeta
        a_fr = k["a_frame"] + k["a_friction"] * (f(1.0) - sign * sign)
        inv_det = f(1.0) / (a_fr * k["a_head"] - k["a_coupling"] * k["a_coupling"])
        a_f = (k["a_head"] * r_f - k["a_coupling"] * r_h) * inv_det
        a_h = (a_fr * r_h - k["a_coupling"] * r_f) * inv_det
        return a_h, a_f, f_c

    t0, c0 = time.perf_counter(), time.process_time()
    dt = k["dt"]
    half_dt = f(0.5) * dt
    half_dt2 = half_dt * dt
    u_h, v_h, u_f, v_f = zero.copy(), zero.copy(), zero.copy(), zero.copy()
    a_h, a_f, f_c = accelerations(u_h, v_h, u_f, v_f, 0)
    s1, s2 = zero.copy(), zero.copy()
    mx = np.full_like(zero, -np.inf)
    mn = np.full_like(zero, np.inf)
    for n in range(0, steps + 1):
        if n > 0:
            u_h = u_h + dt * v_h + half_dt2 * a_h
            u_f = u_f + dt * v_f + half_dt2 * a_f
            v_h = v_h + half_dt * a_h
            v_f = v_f + half_dt * a_f
            a_h, a_f, f_c = accelerations(u_h, v_h, u_f, v_f, n)
            v_h = v_h + half_dt * a_h
            v_f = v_f + half_dt * a_f
        if n >= first:
            dev = f_c - k["static_force"]
            s1 += dev
            s2 += dev * dev
            np.maximum(mx, f_c, out=mx)
            np.minimum(mn, f_c, out=mn)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return [x.astype(np.float64) for x in (s1, s2, mx, mn)], wall, cpu


# ------------------------------------------------------------------------------------ checking


def statistics(sums, samples: int, static_force: float) -> dict:
    s1, s2, mx, mn = sums
    mean_dev = s1 / samples
    var = np.maximum(s2 / samples - mean_dev * mean_dev, 0.0)
    return {"mean_n": static_force + mean_dev, "std_n": np.sqrt(var), "max_n": mx, "min_n": mn}


def compare(peer: dict, ref: dict, precision: str) -> tuple[bool, dict]:
    worst = {}
    ok = True
    for key, tol in TOLERANCES[precision].items():
        a, b = peer[key], ref[key]
        rel = np.abs(a - b) / np.maximum(np.abs(b), 1e-300)
        worst[key] = float(rel.max())
        ok &= bool(worst[key] <= tol)
    return ok, worst


def pantosweep_bench(binary: str, instances: int, duration: float, precision: str, repeat: int) -> dict:
    """The fastest of `repeat` runs of `pantosweep bench --json` (all give the same statistics)."""
    cmd = [binary, "bench", "--engine", "cpu", "--precision", precision,
           "--instances", str(instances), "--duration", str(duration), "--json"]
    runs = [json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout) for _ in range(repeat)]
    return min(runs, key=lambda r: r["wall_s"])


def main() -> int:
    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.normpath(os.path.join(here, "..", ".."))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pantosweep", default=os.path.join(root, "target", "release", "pantosweep"))
    ap.add_argument("--params", default=os.path.join(root, "sweeps", "collector.toml"))
    ap.add_argument("--instances", type=int, default=4096)
    ap.add_argument("--duration", type=float, default=5.0, help="simulated seconds per instance")
    ap.add_argument("--numpy-instances", type=int, default=None,
                    help="instances for the NumPy peer (default: the same); its per-step Python loop is slow")
    ap.add_argument("--skip-numpy", action="store_true")
    ap.add_argument("--repeat", type=int, default=3,
                    help="runs of each engine and peer; the fastest is reported (JAX compiles once)")
    ap.add_argument("--json", metavar="PATH", help="also write the table as JSON")
    a = ap.parse_args()

    import jax
    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_platforms", "cpu")

    p = collector(a.params)
    rows = []
    failures = 0
    for precision in ("f64", "f32"):
        ps = pantosweep_bench(a.pantosweep, a.instances, a.duration, precision, a.repeat)
        # The peers take the batch's set-up from pantosweep's report and check it.
        sim = dict(p["simulation"])
        sim["duration"] = ps["duration_s"]
        sim["skip"] = ps["skip_s"]
        steps = round(sim["duration"] / sim["dt"])
        first = max(0, math.ceil(sim["skip"] / sim["dt"] - 1e-9))
        assert steps == ps["steps"] and first == ps["first_counted_step"], (steps, first, ps["steps"], ps["first_counted_step"])
        assert sim["dt"] == ps["dt_s"]
        samples = steps + 1 - first
        speeds = np.array([r["speed_kmh"] for r in ps["results"]])
        n = len(speeds)
        assert np.allclose(speeds, [20.0 + 60.0 * i / max(n - 1, 1) for i in range(n)], rtol=0, atol=1e-12)
        ref = {key: np.array([r[key] for r in ps["results"]]) for key in TOLERANCES["f64"]}
        c = coefficients({**p, "simulation": sim}, speeds)
        work = n * (steps + 1)
        ps_rate = ps["instance_steps_per_s"]
        ps_cpu = work / ps["cpu_s"] if ps.get("cpu_s") else float("nan")
        rows.append((f"pantosweep cpu ({ps.get('simd')})", precision, n, ps_rate, 1.0, ps_cpu, 1.0,
                     f"{ps['threads']} threads", ps["wall_s"]))

        sums, wall, cpu, compile_s = run_jax(c, steps, first, precision, a.repeat)
        ok, worst = compare(statistics(sums, samples, c["static_force"]), ref, precision)
        failures += not ok
        rows.append(("jax vmap+scan", precision, n, work / wall, ps_rate / (work / wall), work / cpu, ps_cpu / (work / cpu),
                     ("agrees" if ok else "DISAGREES") + " " + fmt_worst(worst) + f"; compile {compile_s:.1f} s excluded", wall))

        if not a.skip_numpy:
            m = a.numpy_instances or n
            sel = np.linspace(0, n - 1, m).round().astype(int) if m < n else np.arange(n)
            c_np = {key: (v[sel] if np.ndim(v) else v) for key, v in c.items()}
            sums, wall, cpu = run_numpy(c_np, steps, first, precision, a.repeat)
            ok, worst = compare(statistics(sums, samples, c["static_force"]),
                                {key: v[sel] for key, v in ref.items()}, precision)
            failures += not ok
            np_work = len(sel) * (steps + 1)
            rate = np_work / wall
            rows.append(("numpy", precision, len(sel), rate, ps_rate / rate, np_work / cpu, ps_cpu / (np_work / cpu),
                         ("agrees" if ok else "DISAGREES") + " " + fmt_worst(worst), wall))

    cpu = cpu_model()
    print(f"\nmachine: {cpu}, {os.cpu_count()} logical CPUs; jax {jax.__version__} ({jax.devices()[0].platform}), numpy {np.__version__}")
    print(f"batch: default collector, speeds 20 + 60·i/(N−1) km/h, duration {a.duration} s, dt {p['simulation']['dt']} s; "
          f"fastest of {a.repeat} runs each")
    print(f"tolerances (relative, per instance): f64 {TOLERANCES['f64']}; f32 {TOLERANCES['f32']}\n")
    print("inst-steps/s: instances × (steps + 1) / wall time; per CPU-s: the same over the process's CPU time")
    print("(all threads), which is less disturbed by other load on the machine; ratio: pantosweep / peer.\n")
    print(f"{'engine / peer':<24} {'prec':<4} {'instances':>9} {'inst-steps/s':>13} {'ratio':>7} {'per CPU-s':>10} {'ratio':>7} {'wall s':>7}  check")
    for name, prec, n, rate, ratio, per_cpu, ratio_cpu, note, wall in rows:
        print(f"{name:<24} {prec:<4} {n:>9} {rate:>13.3e} {ratio:>7.1f} {per_cpu:>10.3e} {ratio_cpu:>7.1f} {wall:>7.2f}  {note}")
    if a.json:
        keys = ("engine", "precision", "instances", "instance_steps_per_s", "ratio", "instance_steps_per_cpu_s", "ratio_cpu", "check", "wall_s")
        with open(a.json, "w") as f:
            json.dump({"machine": cpu, "rows": [dict(zip(keys, r)) for r in rows]}, f, indent=1)
    if failures:
        print(f"\n{failures} peer run(s) disagree with pantosweep beyond the tolerances", file=sys.stderr)
        return 1
    return 0


def fmt_worst(worst: dict) -> str:
    return "(worst " + ", ".join(f"{k.removesuffix('_n')} {v:.1e}" for k, v in worst.items()) + ")"


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


if __name__ == "__main__":
    sys.exit(main())
