// The linear pantograph–catenary model on the GPU (appended to `shaders/common.wgsl`, which
// holds the chunk loop): the WGSL twin of `src/integrate/explicit.rs` (`advance`,
// `accelerations`). `tests/it/gpu_parity.rs` ties the two engines together; keep every expression
// in the order of its CPU twin so that the roundings agree.
//
// The state (deviations from the static equilibrium) lives in `states` between chunks and in
// private variables inside one.

// The per-instance constants: `LinearCoefficients` of src/integrate/explicit.rs, member for
// member (the host uploads that `#[repr(C)]` struct as it is; tests/it/shaders.rs checks every
// member's name and offset against it).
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
    base: BaseMotion,            // the finger plates and the bogie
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

@group(0) @binding(6) var<storage, read> instances: array<LinearCoefficients>; // [instance]
@group(0) @binding(7) var<storage, read_write> states: array<LinearState>;     // [instance]

var<private> c: LinearCoefficients;
var<private> s: LinearState;

// `accelerations`: sets s.a_* from the positions and (predicted) velocities in `s`.
fn accelerations(at: TrackPhase) -> StepOutput {
    // Track excitation and the bogie's lateral acceleration ζ (Eq. 15–18).
    s.a_bogie = base_acceleration(c.base, at.beam_cycles, s.y_bogie, s.v_bogie);
    let zeta = s.a_bogie;
    // Contact (Eq. 12–13).
    let variation = profile_variation(c.lambda, c.profile, c.profile_terms, at.span_cycles);
    let contact = penalty_contact(c.k0, variation, c.z_head_static, c.static_force, s.u_head, at.gap);
    // Suspension and frame forces (deviation form).
    let spring = fma(c.c_head, s.v_frame - s.v_head, c.k_head * (s.u_frame - s.u_head));
    let sign = tanh_poly(s.v_frame * c.inv_friction_velocity);
    let r_head = spring + contact.excess - c.m_head * zeta;
    let r_frame = -(c.k_frame * s.u_frame) - c.c_frame * s.v_frame - c.friction * sign - spring
        - c.chi * c.m_frame_excitation * zeta;
    // (M + ½Δt C_t) a = r, friction's tangent B (1 − s²) / v_ε in the frame diagonal.
    let a_frame = fma(c.a_friction, real(1.0) - sign * sign, c.a_frame);
    let inv_det = real(1.0) / fma(a_frame, c.a_head, -(c.a_coupling * c.a_coupling));
    s.a_frame = fma(c.a_head, r_frame, -(c.a_coupling * r_head)) * inv_det;
    s.a_head = fma(a_frame, r_head, -(c.a_coupling * r_frame)) * inv_det;
    return StepOutput(contact.force, contact.in_contact, contact.deflection, real(NO_SUPPORT));
}

// `advance`: the state from step n − 1 to step n at the track position of step n.
fn advance(at: TrackPhase) -> StepOutput {
    let dt = c.dt;
    let half_dt = real(0.5) * dt;
    let half_dt2 = half_dt * dt;
    // 1. positions; 2. predicted velocities.
    s.u_head = fma(dt, s.v_head, fma(half_dt2, s.a_head, s.u_head));
    s.u_frame = fma(dt, s.v_frame, fma(half_dt2, s.a_frame, s.u_frame));
    s.y_bogie = fma(dt, s.v_bogie, fma(half_dt2, s.a_bogie, s.y_bogie));
    s.v_head = fma(half_dt, s.a_head, s.v_head);
    s.v_frame = fma(half_dt, s.a_frame, s.v_frame);
    s.v_bogie = fma(half_dt, s.a_bogie, s.v_bogie);
    // 3. accelerations at the predicted velocities.
    let out = accelerations(at);
    // 4. trapezoidal velocities.
    s.v_head = fma(half_dt, s.a_head, s.v_head);
    s.v_frame = fma(half_dt, s.a_frame, s.v_frame);
    s.v_bogie = fma(half_dt, s.a_bogie, s.v_bogie);
    return out;
}

// ---- the model's hooks for the chunk loop (shaders/common.wgsl) ---------------------------

fn model_load(i: u32) {
    c = instances[i];
    s = states[i];
}

// `initial`: the equilibrium (the state buffer starts at 0) and its accelerations.
fn model_initial(i: u32, at: TrackPhase) -> StepOutput {
    return accelerations(at);
}

fn model_step(i: u32, at: TrackPhase) -> StepOutput {
    return advance(at);
}

// Stores the state; its excursion max(|u_H|, |u_F|) (LinearStepper::excursion).
fn model_store(i: u32) -> real {
    states[i] = s;
    return max(abs(s.u_head), abs(s.u_frame));
}
