// A collector chain on the dynamic rail on the GPU (appended to `shaders/common.wgsl`, which
// holds the chunk loop): the WGSL twin of `src/integrate/coupled.rs` (`CoupledStepper::step`,
// `CoupledCoefficients::{initial, step}`) and of its parts `coupled/chain.rs` (`predict`,
// `correct`, `static_state`), `coupled/modal.rs` (`predict`, `correct`) and the rail's
// `shape_at`, `shape_functions`, `bubble_at` and `static_sag_local`
// (`src/model/rail_dynamic.rs`). `tests/it/gpu_parity.rs` ties the two engines together; keep
// every expression in the order of its CPU twin so that the roundings agree.
//
// Both the chain and the modes step in increment form (u ← u + Δ), as on the CPU, so that f32
// keeps the stiffness that 4M/Δt² would swamp in the total form.
//
// Memory: the rail's tables (per-mode Newmark coefficients, the mode table `[element][mode][4]`,
// the nodal sag and the joints) are in `tables` (shaders/common.wgsl), shared by every instance on that rail and read
// through the cache; each instance's state is in `states` as a structure of arrays across the
// batch (value k of instance i at k · instances + i), so that neighbouring invocations touch
// neighbouring words. The chain and the bogie are held in private variables within a chunk; the
// modal coordinates are read and written in `states` at every step.

const MAX_CHAIN = 4;

// State slots (× instances): u, v, a of the chain, the bogie, then (q, q̇, q̈) per mode.
const SLOT_U = 0u;
const SLOT_V = 4u;
const SLOT_A = 8u;
const SLOT_BOGIE = 12u;
const SLOT_MODES = 15u;

// `NewmarkChainConstants` (src/integrate/coupled/chain.rs).
struct NewmarkChainConstants {
    m: array<real, 4>,        // m_i, kg
    k: array<real, 4>,        // k_i, N/m (k_n to the vehicle)
    c: array<real, 4>,        // c_i, N·s/m
    base: array<real, 4>,     // ζ load per unit ζ, kg
    lower: array<real, 4>,    // LDLᵀ of K̂: sub-diagonal multipliers
    inv_d: array<real, 4>,    // inverse pivots, m/N
    gc: array<real, 4>,       // K̂⁻¹ e_1, m/N
    statics: array<real, 4>,  // Σ_{l ≥ i} 1/k_l, m/N
    f_s: real,                // F_s, N
    a0: real,                 // 4/Δt², 1/s²
    a1: real,                 // 4/Δt, 1/s
    half_dt: real,            // Δt/2, s
}

// `RailRef` (src/integrate/coupled.rs): the mesh's scalars and this rail's offsets in `tables`.
struct RailRef {
    modes: real,
    elements: real,
    h: real,                  // m
    inv_h: real,              // 1/m
    bubble_scale: real,       // h³ / (3 EI), m/N
    sag_bubble: real,         // m
    joint_sag_scale: real,    // m
    coefficients: real,       // offset of (A_j − 1, B_j, C_j, ω_j) per mode
    table: real,              // offset of the mode table [element][mode][4]
    sag: real,                // offset of the nodal sag (w, θ) per node
    joint_start: real,        // offset of the joints' CSR starts per element
    joints: real,             // offset of the joints' ξ
    elements_per_span: real,  // a bracket at every such node
}

// `CoupledConstants` (src/integrate/coupled.rs), member for member.
struct CoupledConstants {
    chain: NewmarkChainConstants,
    chain_len: real,          // chain masses
    contact_stiffness: real,  // k_c, N/m
    head_static: real,        // z_H0, m
    dt: real,                 // Δt, s
    beam_length: real,        // L_b, m
    base: BaseMotion,
    rail: RailRef,
}

@group(0) @binding(6) var<storage, read> instances: array<CoupledConstants>; // [instance]
@group(0) @binding(7) var<storage, read_write> states: array<real>;          // [slot][instance]

var<private> c: CoupledConstants;
var<private> n_chain: u32;
var<private> n_modes: u32;
var<private> n_instances: u32;
var<private> u: array<real, 4>;
var<private> v: array<real, 4>;
var<private> a: array<real, 4>;
var<private> y_bogie: real;
var<private> v_bogie: real;
var<private> a_bogie: real;

fn slot(k: u32, i: u32) -> u32 {
    return k * n_instances + i;
}

// ---- the rail at the contact point (src/model/rail_dynamic.rs) ------------------------------

struct Located {
    e: u32,    // element
    xi: real,  // ξ ∈ [0, 1]
}

// `shape_at` (Mesh::locate): x clamped to the rail.
fn locate(x: real) -> Located {
    let sc = clamp(x * c.rail.inv_h, real(0.0), c.rail.elements);
    let e = min(u32(sc), u32(c.rail.elements) - 1u);
    return Located(e, sc - real(e));
}

// `rail_fem::hermite`: the shape functions at ξ for (w1, θ1, w2, θ2).
fn hermite(xi: real, le: real) -> vec4<real> {
    let x2 = xi * xi;
    let x3 = x2 * xi;
    return vec4<real>(
        real(1.0) - real(3.0) * x2 + real(2.0) * x3,
        le * (xi - real(2.0) * x2 + x3),
        real(3.0) * x2 - real(2.0) * x3,
        le * (x3 - x2),
    );
}

// `bubble_at`: the element's clamped–clamped point compliance, m/N.
fn bubble_at(xi: real) -> real {
    let s = xi * (real(1.0) - xi);
    return s * s * s * c.rail.bubble_scale;
}

// `CoupledCoefficients::static_height`: the sag, plus the brackets' displacement where they
// are not at design height (`face.bracket_shape`, nodal like the sag), m.
fn rail_static_height(e: u32, xi: real, n: vec4<real>) -> real {
    let sag = static_sag_local(e, xi, n);
    if (face.bracket_shape < real(0.0)) {
        return sag;
    }
    let d = u32(face.bracket_shape) + 2u * e;
    return sag + (n[0] * tables[d] + n[1] * tables[d + 1u] + n[2] * tables[d + 2u] + n[3] * tables[d + 3u]);
}

// `static_sag_local` with `Mesh::joint_bubbles`, m.
fn static_sag_local(e: u32, xi: real, n: vec4<real>) -> real {
    let d = u32(c.rail.sag) + 2u * e;
    let nodal = n[0] * tables[d] + n[1] * tables[d + 1u] + n[2] * tables[d + 2u] + n[3] * tables[d + 3u];
    let s = xi * (real(1.0) - xi);
    let starts = u32(c.rail.joint_start) + e;
    let first = u32(tables[starts]);
    let last = u32(tables[starts + 1u]);
    var w = real(0.0);
    for (var k = first; k < last; k++) {
        let p = tables[u32(c.rail.joints) + k];
        var x = xi;
        var at = p;
        if (xi > p) {
            x = real(1.0) - xi;
            at = real(1.0) - p;
        }
        let b = real(1.0) - at;
        w += b * b * x * x * (real(3.0) * at - real(3.0) * at * x - b * x);
    }
    return nodal + s * s * c.rail.sag_bubble + w * c.rail.joint_sag_scale;
}

// `nearest_bracket`: bracket j = round(s / e_s) (ties to even) at node k = j e_s, as the mode
// table's element and dof (w1 of element k, or w2 of the last element).
struct Bracket {
    e: u32,
    dof: u32,
}

fn nearest_bracket(x: real) -> Bracket {
    let sc = clamp(x * c.rail.inv_h, real(0.0), c.rail.elements);
    let ne = u32(c.rail.elements_per_span);
    let node = u32(round(sc / c.rail.elements_per_span)) * ne;
    let last = u32(c.rail.elements);
    if (node < last) {
        return Bracket(node, 0u);
    }
    return Bracket(last - 1u, 2u);
}

// φ_j at the bracket b.
fn bracket_mode(b: Bracket, j: u32) -> real {
    return tables[u32(c.rail.table) + (b.e * n_modes + j) * 4u + b.dof];
}

// φ_j at the shape functions `n` of element e.
fn mode_value(e: u32, j: u32, n: vec4<real>) -> real {
    let b = u32(c.rail.table) + (e * n_modes + j) * 4u;
    return n[0] * tables[b] + n[1] * tables[b + 1u] + n[2] * tables[b + 2u] + n[3] * tables[b + 3u];
}

// ---- src/integrate/coupled/chain.rs ---------------------------------------------------------

// `ChainNewmark::predict`: the free increment Δ under base acceleration `zeta` (increment form).
fn chain_predict(zeta: real) -> array<real, 4> {
    let k = c.chain;
    let n = n_chain;
    var r: array<real, 4>;
    var below = real(0.0); // f_{i−1}
    for (var i = 0u; i < n; i++) {
        var u_next = real(0.0);
        var v_next = real(0.0);
        if (i + 1u < n) {
            u_next = u[i + 1u];
            v_next = v[i + 1u];
        }
        let f = k.k[i] * (u_next - u[i]) - k.c[i] * (v_next - v[i]);
        r[i] = k.m[i] * (k.a1 * v[i] + a[i]) - k.base[i] * zeta + f - below;
        below = f;
    }
    r[0] += k.f_s;
    // `solve`: K̂ Δ = r.
    for (var i = 1u; i < n; i++) {
        r[i] -= k.lower[i - 1u] * r[i - 1u];
    }
    var y: array<real, 4>;
    y[n - 1u] = r[n - 1u] * k.inv_d[n - 1u];
    for (var j = 1u; j < n; j++) {
        let i = n - 1u - j;
        y[i] = r[i] * k.inv_d[i] - k.lower[i] * y[i + 1u];
    }
    return y;
}

// `ChainNewmark::correct`.
fn chain_correct(delta: array<real, 4>, force: real) {
    let k = c.chain;
    for (var i = 0u; i < n_chain; i++) {
        let du = delta[i] - force * k.gc[i];
        let a_new = k.a0 * du - k.a1 * v[i] - a[i];
        v[i] += k.half_dt * (a[i] + a_new);
        u[i] += du;
        a[i] = a_new;
    }
}

// ---- src/integrate/coupled/modal.rs ---------------------------------------------------------

struct ModalPrediction {
    phi_y: real,            // Σ φ_j y_j, m
    compliance: real,       // Σ φ_j² C_j, m/N
    bracket_y: real,        // Σ φ_j(x_b) y_j, m
    bracket_coupling: real, // Σ φ_j(x_b) φ_j C_j, m/N
}

fn modal_predict(i: u32, e: u32, n: vec4<real>, b: Bracket) -> ModalPrediction {
    var phi_y = real(0.0);
    var compliance = real(0.0);
    var bracket_y = real(0.0);
    var bracket_coupling = real(0.0);
    let coefs = u32(c.rail.coefficients);
    for (var j = 0u; j < n_modes; j++) {
        let p = mode_value(e, j, n);
        let q = states[slot(SLOT_MODES + 3u * j, i)];
        let qd = states[slot(SLOT_MODES + 3u * j + 1u, i)];
        let qdd = states[slot(SLOT_MODES + 3u * j + 2u, i)];
        let ca = tables[coefs + 4u * j];
        let cb = tables[coefs + 4u * j + 1u];
        let cc = tables[coefs + 4u * j + 2u];
        let y = q + (ca * q + cb * qd + cc * qdd);
        let pb = bracket_mode(b, j);
        phi_y += p * y;
        compliance += p * p * cc;
        bracket_y += pb * y;
        bracket_coupling += pb * p * cc;
    }
    return ModalPrediction(phi_y, compliance, bracket_y, bracket_coupling);
}

fn modal_correct(i: u32, e: u32, n: vec4<real>, force: real) {
    let k = c.chain;
    let coefs = u32(c.rail.coefficients);
    for (var j = 0u; j < n_modes; j++) {
        let p = mode_value(e, j, n);
        let iq = slot(SLOT_MODES + 3u * j, i);
        let iqd = slot(SLOT_MODES + 3u * j + 1u, i);
        let iqdd = slot(SLOT_MODES + 3u * j + 2u, i);
        let q = states[iq];
        let qd = states[iqd];
        let qdd = states[iqdd];
        let ca = tables[coefs + 4u * j];
        let cb = tables[coefs + 4u * j + 1u];
        let cc = tables[coefs + 4u * j + 2u];
        let dq = ca * q + cb * qd + cc * (qdd + p * force);
        let a_new = k.a0 * dq - k.a1 * qd - qdd;
        states[iqd] = qd + k.half_dt * (qdd + a_new);
        states[iq] = q + dq;
        states[iqdd] = a_new;
    }
}

// ---- the model's hooks for the chunk loop (shaders/common.wgsl) ---------------------------

fn model_load(i: u32) {
    c = instances[i];
    n_chain = min(u32(c.chain_len), u32(MAX_CHAIN));
    n_modes = u32(c.rail.modes);
    n_instances = chunk.instances;
    for (var k = 0u; k < u32(MAX_CHAIN); k++) {
        u[k] = states[slot(SLOT_U + k, i)];
        v[k] = states[slot(SLOT_V + k, i)];
        a[k] = states[slot(SLOT_A + k, i)];
    }
    y_bogie = states[slot(SLOT_BOGIE, i)];
    v_bogie = states[slot(SLOT_BOGIE + 1u, i)];
    a_bogie = states[slot(SLOT_BOGIE + 2u, i)];
}

// `CoupledStepper::initial`: the static equilibrium with the contact at x_c.
fn model_initial(i: u32, at: TrackPhase) -> StepOutput {
    let zeta = base_acceleration(c.base, at.beam_cycles, real(0.0), real(0.0));
    let loc = locate(at.beam_cycles * c.beam_length);
    let n = hermite(loc.xi, c.rail.h);
    let coefs = u32(c.rail.coefficients);
    var c_rail = bubble_at(loc.xi);
    for (var j = 0u; j < n_modes; j++) {
        let p = mode_value(loc.e, j, n);
        let w = tables[coefs + 4u * j + 3u];
        c_rail += p * p / (w * w);
    }
    let k = c.chain;
    let s0 = k.statics[0];
    let static_height = rail_static_height(loc.e, loc.xi, n);
    let g_free = c.head_static - static_height - at.gap + k.f_s * s0;
    let kc = c.contact_stiffness;
    let force = kc * positive_part(g_free) / (real(1.0) + kc * (s0 + c_rail));
    let b = nearest_bracket(at.beam_cycles * c.beam_length);
    var support = real(0.0);
    for (var j = 0u; j < n_modes; j++) {
        let p = mode_value(loc.e, j, n);
        let w = tables[coefs + 4u * j + 3u];
        let q = p * force / (w * w);
        support += bracket_mode(b, j) * q;
        states[slot(SLOT_MODES + 3u * j, i)] = q;
        states[slot(SLOT_MODES + 3u * j + 1u, i)] = real(0.0);
        states[slot(SLOT_MODES + 3u * j + 2u, i)] = real(0.0);
    }
    for (var m = 0u; m < n_chain; m++) {
        u[m] = (k.f_s - force) * k.statics[m];
        v[m] = real(0.0);
        a[m] = -k.base[m] * zeta / k.m[m];
    }
    y_bogie = real(0.0);
    v_bogie = real(0.0);
    a_bogie = zeta;
    return StepOutput(force, g_free > real(0.0), static_height + force * c_rail, support);
}

// `CoupledStepper::step`: the bogie explicitly, then one Newmark step of chain and rail with the
// contact solved exactly (Sherman–Morrison).
fn model_step(i: u32, at: TrackPhase) -> StepOutput {
    let dt = c.dt;
    y_bogie += dt * v_bogie + real(0.5) * dt * dt * a_bogie;
    v_bogie += real(0.5) * dt * a_bogie;
    let zeta = base_acceleration(c.base, at.beam_cycles, y_bogie, v_bogie);
    a_bogie = zeta;
    v_bogie += real(0.5) * dt * zeta;

    let loc = locate(at.beam_cycles * c.beam_length);
    let n = hermite(loc.xi, c.rail.h);
    let b = nearest_bracket(at.beam_cycles * c.beam_length);
    let modal = modal_predict(i, loc.e, n, b);
    let y = chain_predict(zeta);
    let s_chain = c.chain.gc[0];
    let static_height = rail_static_height(loc.e, loc.xi, n);
    let g_free = c.head_static - static_height - at.gap + (u[0] + y[0]) - modal.phi_y;
    let kc = c.contact_stiffness;
    let bubble = bubble_at(loc.xi);
    let total = s_chain + modal.compliance + bubble;
    let force = kc * positive_part(g_free) / (real(1.0) + kc * total);
    chain_correct(y, force);
    modal_correct(i, loc.e, n, force);
    // Σ φ q after the step is Σ φ y + F Σ φ φ C (the corrector's increment), at the contact
    // point and at the bracket.
    let rail_uplift = static_height + fma(force, modal.compliance + bubble, modal.phi_y);
    let support = fma(force, modal.bracket_coupling, modal.bracket_y);
    return StepOutput(force, g_free > real(0.0), rail_uplift, support);
}

// Stores the chain and the bogie; the excursion max |u_i| (m).
fn model_store(i: u32) -> real {
    var m = real(0.0);
    for (var k = 0u; k < u32(MAX_CHAIN); k++) {
        states[slot(SLOT_U + k, i)] = u[k];
        states[slot(SLOT_V + k, i)] = v[k];
        states[slot(SLOT_A + k, i)] = a[k];
        m = max(m, abs(u[k]));
    }
    states[slot(SLOT_BOGIE, i)] = y_bogie;
    states[slot(SLOT_BOGIE + 1u, i)] = v_bogie;
    states[slot(SLOT_BOGIE + 2u, i)] = a_bogie;
    return m;
}
