// The chain collector on the stiffness rail on the GPU (appended to `shaders/common.wgsl`,
// which holds the chunk loop): the WGSL twin of `src/integrate/chain.rs` (`step`,
// `accelerations`). `tests/it/gpu_parity.rs` ties the two engines together; keep every expression
// in the order of its CPU twin so that the roundings agree.
//
// The chain runs at its own length (`len`); the state (deviations from the static equilibrium)
// lives in `states` between chunks and in private variables inside one.

const MAX_MASSES = 4;

// `ChainConstants` of src/integrate/chain.rs, member for member.
struct ChainConstants {
    dt: real,                       // Δt, s
    len: real,                      // n, masses in the chain
    stiffness: array<real, 4>,      // k_i, N/m (k_n to the base)
    damping: array<real, 4>,        // c_i, N·s/m
    load: array<real, 4>,           // kg multiplying ζ in each body's inertial load
    lower: array<real, 4>,          // Thomas factors of M + ½Δt C: A_{i,i−1}, kg
    upper: array<real, 4>,          // A_{i,i+1} / p_i
    inv_pivot: array<real, 4>,      // 1 / p_i, 1/kg
    static_force: real,             // F_s, N
    k0: real,                       // K0, N/m
    lambda: real,                   // λ
    profile: array<real, 8>,        // [a_0, a_2, …, a_8] of the FE profile
    profile_terms: real,            // 0 (cosine) or 8
    z_head_static: real,            // z_1,s = F_s / K0, m
    z_last_static: real,            // z_n,s, m
    base: BaseMotion,
}

// `ChainState`.
struct ChainState {
    u: array<real, 4>,  // u_i = z_i − z_i,s, m, head first
    v: array<real, 4>,  // m/s
    a: array<real, 4>,  // m/s²
    y_bogie: real,      // y_b, m (dynamic bogie only)
    v_bogie: real,
    a_bogie: real,      // ζ, m/s²
}

@group(0) @binding(6) var<storage, read> instances: array<ChainConstants>; // [instance]
@group(0) @binding(7) var<storage, read_write> states: array<ChainState>;  // [instance]

var<private> c: ChainConstants;
var<private> s: ChainState;
var<private> n_masses: u32;

// `accelerations`: sets s.a and s.a_bogie from the positions and (predicted) velocities.
fn accelerations(at: TrackPhase) -> StepOutput {
    let n = n_masses;
    let zeta = base_acceleration(c.base, at.beam_cycles, s.y_bogie, s.v_bogie);
    s.a_bogie = zeta;
    let variation = profile_variation(c.lambda, c.profile, c.profile_terms, at.span_cycles);
    let contact = penalty_contact(c.k0, variation, c.z_head_static, c.static_force, s.u[0], at.gap);
    // Residuals r = F − C ũ − K u (deviation form).
    var r: array<real, 4>;
    var below = real(0.0); // f_{i−1}
    for (var i = 0u; i < n; i++) {
        var u_next = real(0.0);
        var v_next = real(0.0);
        if (i + 1u < n) {
            u_next = s.u[i + 1u];
            v_next = s.v[i + 1u];
        }
        let f = c.stiffness[i] * (u_next - s.u[i]) + c.damping[i] * (v_next - s.v[i]);
        let contact_load = select(real(0.0), contact.excess, i == 0u); // F_s − F_c
        r[i] = f - below + contact_load - c.load[i] * zeta;
        below = f;
    }
    // (M + ½Δt C) a = r by the Thomas sweeps.
    var forward: array<real, 4>;
    var prev = real(0.0);
    for (var i = 0u; i < n; i++) {
        prev = (r[i] - c.lower[i] * prev) * c.inv_pivot[i];
        forward[i] = prev;
    }
    var next = real(0.0);
    for (var j = 0u; j < n; j++) {
        let i = n - 1u - j;
        next = forward[i] - c.upper[i] * next;
        s.a[i] = next;
    }
    return StepOutput(contact.force, contact.in_contact, contact.deflection, real(NO_SUPPORT));
}

// `step`: the state from step n − 1 to step n at the track position of step n.
fn advance(at: TrackPhase) -> StepOutput {
    let n = n_masses;
    let dt = c.dt;
    let half_dt = real(0.5) * dt;
    let half_dt2 = half_dt * dt;
    for (var i = 0u; i < n; i++) {
        s.u[i] += dt * s.v[i] + half_dt2 * s.a[i];
        s.v[i] += half_dt * s.a[i];
    }
    s.y_bogie += dt * s.v_bogie + half_dt2 * s.a_bogie;
    s.v_bogie += half_dt * s.a_bogie;
    let out = accelerations(at);
    for (var i = 0u; i < n; i++) {
        s.v[i] += half_dt * s.a[i];
    }
    s.v_bogie += half_dt * s.a_bogie;
    return out;
}

// ---- the model's hooks for the chunk loop (shaders/common.wgsl) ---------------------------

fn model_load(i: u32) {
    c = instances[i];
    s = states[i];
    n_masses = min(u32(c.len), u32(MAX_MASSES));
}

// `initial_state`: the equilibrium (the state buffer starts at 0) and its accelerations.
fn model_initial(i: u32, at: TrackPhase) -> StepOutput {
    return accelerations(at);
}

fn model_step(i: u32, at: TrackPhase) -> StepOutput {
    return advance(at);
}

// Stores the state; its excursion max |u_i| (the CPU's `excursion`).
fn model_store(i: u32) -> real {
    states[i] = s;
    var m = real(0.0);
    for (var k = 0u; k < u32(MAX_MASSES); k++) {
        m = max(m, abs(s.u[k]));
    }
    return m;
}
