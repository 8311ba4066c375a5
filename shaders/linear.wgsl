// The linear pantograph–catenary step on the GPU: one invocation per instance.
//
// This is the WGSL twin of `src/integrate/explicit.rs` (`step`, `accelerations`), of the
// polynomials of `src/model/real.rs` (`cos_cycles`, `sin_cycles`, `tanh`), of
// `FingerPlates::bump` (`src/model/track.rs`) and of the chunk loop of
// `src/engine/time_loop.rs::run_group`. `tests/gpu_parity.rs` ties the two engines together;
// keep every expression in the same order as its CPU twin so that the roundings agree.
//
// Precision: this file does not declare `real`. The host (`src/engine/gpu.rs::shader_source`)
// prepends `alias real = f32;` or `alias real = f64;` (f64 needs the device feature
// SHADER_F64; naga takes f64 without an `enable` directive). One source, two precisions.
// GLSL.std.450 has no f64 cos/exp, so the transcendental functions are the same branch-free
// polynomials as the CPU's, in both precisions.
//
// Units: SI (m, s, kg, N). Track positions are phases in cycles (x / L, x / L_b).
//
// One dispatch runs one chunk of at most CHUNK_STEPS steps (`Chunk.steps`). The state lives in
// `states` between chunks and in registers inside one; the chunk's track phases are anchored
// on the host in f64 (`PhaseRates::at`) and advanced here by k · (rate per step), exactly as
// the CPU engine does; the chunk's statistics sums are written to `blocks` and merged on the
// host in f64 (`StatsAccumulator::merge`); the decimated contact force goes to `series`.

const TAU = 6.283185307179586; // 2π (std::f64::consts::TAU)

// The per-instance constants: `LinearCoefficients` of src/integrate/explicit.rs, member for
// member (the host uploads that `#[repr(C)]` struct as it is; tests/shaders.rs checks every
// member's name and offset against it).
struct FingerPlates {
    beam_length: real,           // L_b, m
    inv_plate_length: real,      // 1 / l_p, 1/m
    half_tolerance: real,        // e / 2, m
}

struct LinearCoefficients {
    dt: real,                    // Δt, s
    m_head: real,                // M_H, kg
    k_head: real,                // K_H, N/m
    c_head: real,                // C_H, N·s/m
    m_frame: real,               // M_F, kg
    m_frame_excitation: real,    // M_exc, kg: χ ζ loads the frame with −M_exc ζ
    k_frame: real,               // K_F, N/m
    c_frame: real,               // C_F, N·s/m
    friction: real,              // B_F, N
    inv_friction_velocity: real, // 1 / v_ε, s/m
    static_force: real,          // F_s, N
    k0: real,                    // K0, N/m
    lambda: real,                // λ
    // The FE stiffness profile (catenary::profile_variation): [a_0, a_2, …, a_8] of
    // a_0 + Σ_{m=2..8} a_m cos 2πmx/L, and 0 terms for Eq. 12's cosine or 8 for the FE series.
    profile: array<real, 8>,
    profile_terms: real,
    z_head_static: real,         // z_H,s = F_s / K0, m
    chi: real,                   // χ: 1 = full base excitation (−M_exc ζ on the frame), 0 = paper mode
    a_frame: real,               // (M + ½Δt C)_FF, kg
    a_coupling: real,            // (M + ½Δt C)_FH, kg
    a_head: real,                // (M + ½Δt C)_HH, kg
    a_friction: real,            // ½ Δt B_F / v_ε, kg
    speed: real,                 // V, m/s
    plates: FingerPlates,
    bogie_k_over_m: real,        // K_b / M_b, 1/s²
    bogie_c_over_m: real,        // C_b / M_b, 1/s
    bogie_feedback: real,        // φ: 1 = dynamic bogie, 0 = paper mode
    bogie_inv_a: real,           // 1 / (1 + φ ½ Δt C_b / M_b)
}

// The engine's per-instance clock (gpu/layout.rs `Clock`).
struct Clock {
    d_span: real,                // PhaseRates.span: V Δt / L, cycles per step
    d_beam: real,                // PhaseRates.beam: V Δt / L_b, cycles per step
    inv_decimation: real,        // 1 / Timing.decimation
}

// One element of `instances` (gpu/layout.rs `LinearInstance`).
struct Instance {
    c: LinearCoefficients,
    clock: Clock,
}

// `LinearState` (deviations from the static equilibrium).
struct LinearState {
    u_head: real,        // u_H = z_H − z_H,s, m
    v_head: real,        // m/s
    a_head: real,        // m/s²
    u_frame: real,       // u_F = z_F − z_F,s, m
    v_frame: real,
    a_frame: real,
    y_bogie: real,       // y_b, m (dynamic bogie only)
    v_bogie: real,
    a_bogie: real,
}

// What a chunk hands to the next (gpu/layout.rs `LinearCarry`).
struct State {
    s: LinearState,
    prev_contact: real,  // 1 in contact at the previous step, else 0
    decimated_sum: real, // Σ (F_c − F_s) of the unfinished spectrum block, N
}

// `TrackPhase`: the chunk's anchor (host, f64 → real) or one step's position.
struct TrackPhase {
    span_cycles: real, // x / L reduced to [0, 1) at the anchor
    beam_cycles: real, // x / L_b
}

// One chunk's partial sums (src/stats.rs `Block`, merged on the host in f64) and the
// end-of-chunk excursion the host checks for divergence (finite sums and ≤ 1 m).
struct Block {
    sum_dev: real,      // Σ (F_c − F_s), N
    sum_dev2: real,     // Σ (F_c − F_s)², N²
    max_n: real,        // max F_c, N
    min_n: real,        // min F_c, N
    loss_samples: real, // steps with F_c = 0
    loss_events: real,  // contact → no-contact transitions
    excursion: real,    // max(|u_H|, |u_F|) at the chunk's end, m
}

// The dispatch's chunk (one per dispatch, bound at a dynamic offset).
struct Chunk {
    first_step: u32,      // n of the chunk's first step (chunk_start)
    steps: u32,           // steps in the chunk (chunk_end − chunk_start + 1)
    first_counted: u32,   // Timing.first_counted
    decimation: u32,      // Timing.decimation
    decimated_count: u32, // counted steps already in the open spectrum block at chunk start
    slot: u32,            // this chunk's slot in `phases`, `blocks` and `series`
    instances: u32,       // instances in the batch
    series_stride: u32,   // spectrum samples reserved per instance per chunk
}

@group(0) @binding(0) var<uniform> chunk: Chunk;
@group(0) @binding(1) var<storage, read> instances: array<Instance>;
@group(0) @binding(2) var<storage, read> phases: array<TrackPhase>;          // [slot][instance]
@group(0) @binding(3) var<storage, read_write> states: array<State>;         // [instance]
@group(0) @binding(4) var<storage, read_write> blocks: array<Block>;         // [slot][instance]
@group(0) @binding(5) var<storage, read_write> series: array<real>;          // [slot][instance][sample]

// ---- src/model/real.rs ---------------------------------------------------------------------

// cos(2π p), p in cycles (real.rs `cos_cycles`): reduce to [0, ¼] by symmetry, Taylor to y¹⁶.
// `round` is WGSL's ties-to-even, as the CPU's `Real::round`.
fn cos_cycles(p: real) -> real {
    let r = p - round(p);                      // [−½, ½]
    let a0 = abs(r);                           // [0, ½]
    let flip = a0 > real(0.25);
    let a = select(a0, real(0.5) - a0, flip);  // [0, ¼]
    let y = real(TAU) * a;
    let y2 = y * y;
    var c = real(1.0 / 20922789888000.0);      // 1/16!
    c = fma(c, y2, real(-1.0 / 87178291200.0));   // −1/14!
    c = fma(c, y2, real(1.0 / 479001600.0));      // 1/12!
    c = fma(c, y2, real(-1.0 / 3628800.0));       // −1/10!
    c = fma(c, y2, real(1.0 / 40320.0));          // 1/8!
    c = fma(c, y2, real(-1.0 / 720.0));           // −1/6!
    c = fma(c, y2, real(1.0 / 24.0));             // 1/4!
    c = fma(c, y2, real(-0.5));                   // −1/2!
    c = fma(c, y2, real(1.0));
    return select(c, -c, flip);
}

// sin(2π p) = cos(2π (p − ¼)) (real.rs `sin_cycles`).
fn sin_cycles(p: real) -> real {
    return cos_cycles(p - real(0.25));
}

// tanh(x) (real.rs `tanh`): (1 − e)/(1 + e), e = exp(−2|x|) = (exp(−2|x|/64))⁶⁴, |x| ≤ 20.
fn tanh_poly(x: real) -> real {
    let ax = min(abs(x), real(20.0));
    let y = ax * real(-2.0 / 64.0);
    var e = real(1.0 / 479001600.0);           // 1/12!
    e = fma(e, y, real(1.0 / 39916800.0));
    e = fma(e, y, real(1.0 / 3628800.0));
    e = fma(e, y, real(1.0 / 362880.0));
    e = fma(e, y, real(1.0 / 40320.0));
    e = fma(e, y, real(1.0 / 5040.0));
    e = fma(e, y, real(1.0 / 720.0));
    e = fma(e, y, real(1.0 / 120.0));
    e = fma(e, y, real(1.0 / 24.0));
    e = fma(e, y, real(1.0 / 6.0));
    e = fma(e, y, real(0.5));
    e = fma(e, y, real(1.0));
    e = fma(e, y, real(1.0));
    e = e * e; // six squarings: e^64
    e = e * e;
    e = e * e;
    e = e * e;
    e = e * e;
    e = e * e;
    let t = (real(1.0) - e) / (real(1.0) + e);
    return select(t, -t, x < real(0.0));
}

// ---- src/model/track.rs: FingerPlates::bump ------------------------------------------------

struct Bump {
    z: real,     // Z_b, m
    slope: real, // dZ_b/dx
}

// The raised-cosine bump at the joints x_j = j L_b, j ≥ 1, branch-free as on the CPU.
fn bump(p: FingerPlates, beam_cycles: real) -> Bump {
    let joint = round(beam_cycles);
    let from_joint = (beam_cycles - joint) * p.beam_length;   // m, signed
    let q = from_joint * p.inv_plate_length + real(0.5);      // cycles of the bump
    let on_plate = (abs(from_joint) * p.inv_plate_length < real(0.5)) && (joint > real(0.5));
    let z = p.half_tolerance * (real(1.0) - cos_cycles(q));
    let slope = p.half_tolerance * real(TAU) * p.inv_plate_length * sin_cycles(q);
    return Bump(select(real(0.0), z, on_plate), select(real(0.0), slope, on_plate));
}

// ---- src/integrate/explicit.rs -------------------------------------------------------------

struct StepOutput {
    contact_force: real, // F_c, N
    in_contact: bool,
}

// `catenary::profile_variation`: (K − K0)/K0 = λ cos 2πp, plus for the FE profile
// a_0 + Σ a_m T_m(cos 2πp) by the Chebyshev recurrence, in the CPU twin's order.
fn profile_variation(c: LinearCoefficients, span_cycles: real) -> real {
    let c1 = cos_cycles(span_cycles);
    let first = c.lambda * c1;
    if (c.profile_terms < real(0.5)) {
        return first;
    }
    let two_c = c1 + c1;
    var t_prev = real(1.0);
    var t = c1;
    var extra = c.profile[0];
    for (var m = 1; m < 8; m++) {
        let next = two_c * t - t_prev;
        t_prev = t;
        t = next;
        extra += c.profile[m] * t;
    }
    return first + extra;
}

// `accelerations`: sets s.a_* from the positions and (predicted) velocities in `s`.
fn accelerations(c: LinearCoefficients, s: ptr<function, LinearState>, at: TrackPhase) -> StepOutput {
    // Track excitation and the bogie's lateral acceleration ζ (Eq. 15–18).
    let b = bump(c.plates, at.beam_cycles);
    let bump_rate = c.speed * b.slope;
    (*s).a_bogie = c.bogie_inv_a
        * (c.bogie_k_over_m * (b.z - c.bogie_feedback * (*s).y_bogie)
            + c.bogie_c_over_m * (bump_rate - c.bogie_feedback * (*s).v_bogie));
    let zeta = (*s).a_bogie;
    // Contact (Eq. 12–13): K = K0 (1 + variation), F_c = K · max(z_H, 0).
    let variation = profile_variation(c, at.span_cycles);
    let k = c.k0 + c.k0 * variation;
    let penetration = c.z_head_static + (*s).u_head;
    let in_contact = penetration > real(0.0);
    let f_contact = k * select(real(0.0), penetration, penetration > real(0.0)); // contact_force
    // F_s − F_c in deviation form.
    let excess = select(
        c.static_force,
        -(variation * c.static_force) - k * (*s).u_head,
        in_contact,
    );
    // Suspension and frame forces (deviation form).
    let spring = fma(c.c_head, (*s).v_frame - (*s).v_head, c.k_head * ((*s).u_frame - (*s).u_head));
    let sign = tanh_poly((*s).v_frame * c.inv_friction_velocity);
    let r_head = spring + excess - c.m_head * zeta;
    let r_frame = -(c.k_frame * (*s).u_frame) - c.c_frame * (*s).v_frame - c.friction * sign - spring
        - c.chi * c.m_frame_excitation * zeta;
    // (M + ½Δt C_t) a = r, friction's tangent B (1 − s²) / v_ε in the frame diagonal.
    let a_frame = fma(c.a_friction, real(1.0) - sign * sign, c.a_frame);
    let inv_det = real(1.0) / fma(a_frame, c.a_head, -(c.a_coupling * c.a_coupling));
    (*s).a_frame = fma(c.a_head, r_frame, -(c.a_coupling * r_head)) * inv_det;
    (*s).a_head = fma(a_frame, r_head, -(c.a_coupling * r_frame)) * inv_det;
    return StepOutput(f_contact, in_contact);
}

// `step`: advances `s` from step n − 1 to step n at the track position of step n.
fn step(c: LinearCoefficients, s: ptr<function, LinearState>, at: TrackPhase) -> StepOutput {
    let dt = c.dt;
    let half_dt = real(0.5) * dt;
    let half_dt2 = half_dt * dt;
    // 1. positions; 2. predicted velocities.
    (*s).u_head = fma(dt, (*s).v_head, fma(half_dt2, (*s).a_head, (*s).u_head));
    (*s).u_frame = fma(dt, (*s).v_frame, fma(half_dt2, (*s).a_frame, (*s).u_frame));
    (*s).y_bogie = fma(dt, (*s).v_bogie, fma(half_dt2, (*s).a_bogie, (*s).y_bogie));
    (*s).v_head = fma(half_dt, (*s).a_head, (*s).v_head);
    (*s).v_frame = fma(half_dt, (*s).a_frame, (*s).v_frame);
    (*s).v_bogie = fma(half_dt, (*s).a_bogie, (*s).v_bogie);
    // 3. accelerations at the predicted velocities.
    let out = accelerations(c, s, at);
    // 4. trapezoidal velocities.
    (*s).v_head = fma(half_dt, (*s).a_head, (*s).v_head);
    (*s).v_frame = fma(half_dt, (*s).a_frame, (*s).v_frame);
    (*s).v_bogie = fma(half_dt, (*s).a_bogie, (*s).v_bogie);
    return out;
}

// ---- src/engine/time_loop.rs: the chunk loop of run_group -----------------------------------

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= chunk.instances) {
        return;
    }
    let c = instances[i].c;
    let clock = instances[i].clock;
    let carry = states[i];
    var s = carry.s;
    let base = phases[chunk.slot * chunk.instances + i];
    let out_block = chunk.slot * chunk.instances + i;
    let series_base = out_block * chunk.series_stride;

    // The chunk's sums, in the working precision (cpu.rs: sum, sum2, max, min, losses, events).
    var sum = real(0.0);
    var sum2 = real(0.0);
    var max_n = real(-1.0e30); // −∞ on the CPU; unused when the chunk counts no sample
    var min_n = real(1.0e30);
    var losses = real(0.0);
    var events = real(0.0);
    var prev_contact = carry.prev_contact;
    var decimated_sum = carry.decimated_sum;
    var decimated_count = chunk.decimated_count;
    var emitted = 0u;

    for (var k = 0u; k < chunk.steps; k++) {
        let n = chunk.first_step + k;
        // The track position of step n from the chunk's anchor (cpu.rs: base + k · d).
        let kr = real(k);
        let at = TrackPhase(fma(kr, clock.d_span, base.span_cycles), fma(kr, clock.d_beam, base.beam_cycles));
        var out: StepOutput;
        if (n == 0u) {
            // initial_state: the accelerations of the equilibrium (the state buffer starts at 0).
            out = accelerations(c, &s, at);
            prev_contact = select(real(0.0), real(1.0), out.in_contact);
        } else {
            out = step(c, &s, at);
        }
        let contact = select(real(0.0), real(1.0), out.in_contact);
        if (n >= chunk.first_counted) {
            let force = out.contact_force;
            let dev = force - c.static_force;
            sum += dev;
            sum2 = fma(dev, dev, sum2);
            max_n = select(force, max_n, max_n > force); // Real::max(max, force)
            min_n = select(force, min_n, min_n < force); // Real::min(min, force)
            losses += real(1.0) - contact;
            events += prev_contact * (real(1.0) - contact);
            decimated_sum += dev;
            decimated_count += 1u;
            if (decimated_count == chunk.decimation) {
                series[series_base + emitted] = decimated_sum * clock.inv_decimation;
                emitted += 1u;
                decimated_sum = real(0.0);
                decimated_count = 0u;
            }
        }
        prev_contact = contact;
    }

    states[i] = State(s, prev_contact, decimated_sum);
    let excursion = max(abs(s.u_head), abs(s.u_frame)); // LinearStepper::excursion
    blocks[out_block] = Block(sum, sum2, max_n, min_n, losses, events, excursion);
}
