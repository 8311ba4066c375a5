// What every model kernel shares: the chunk loop (the twin of `src/engine/time_loop.rs`), the
// statistics block, the low-pass, the track excitation, the stiffness rail's contact and the
// branch-free polynomials of `src/real.rs`.
//
// The host builds each kernel as `alias real = f32|f64;` + this file + the model's file
// (`src/engine/gpu/mod.rs::shader_source`), so this file declares no `real` and no entry point
// of its own model: it calls the four functions every model file defines,
//
//   model_load(i)              reads instance i's state into the model's private variables;
//   model_initial(i, at)       the state at step 0 (static equilibrium) and its evaluation;
//   model_step(i, at)          advances the state from step n − 1 to n at track position `at`;
//   model_store(i) -> real     writes the state back and returns its excursion (m), which the
//                              host checks for divergence (finite and ≤ 1 m) as the CPU does;
//
// and the model declares its own bindings 6 (`instances`, read) and 7 (`states`, read_write).
// Binding 8 (`tables`, read) is declared here: the tables the batch's instances share (the
// dynamic rails', then the contact faces': gpu/model.rs `ModelData::tables`).
//
// Precision: f64 needs the device feature SHADER_F64 (naga takes f64 without an `enable`
// directive). GLSL.std.450 has no f64 cos/exp, so the transcendental functions are the CPU's
// branch-free polynomials, in both precisions. Keep every expression in the order of its CPU
// twin so that the roundings agree (`tests/it/gpu_parity.rs`).
//
// Units: SI (m, s, kg, N). Track positions are phases in cycles (x / L, x / L_b).

const TAU = 6.283185307179586; // 2π (std::f64::consts::TAU)

// Low-pass sections at most (src/stats/lowpass.rs MAX_SECTIONS).
const MAX_SECTIONS = 5;

// The Butterworth cascade of one instance (gpu/layout.rs `Lowpass`): section j is the
// state-variable filter v3 = x − ic2, v1 = p ic1 + q v3, v2 = ic2 + r ic1 + t v3, y = v2,
// ic1 ← 2 v1 − ic1, ic2 ← m (2 v2 − ic2) (src/stats/lowpass.rs, "The realisation").
struct Lowpass {
    p: array<real, 5>,
    q: array<real, 5>,
    r: array<real, 5>,
    t: array<real, 5>,
    m: array<real, 5>,
    sections: real,   // sections in use; 0: no filter
    offset: real,     // subtracted before and added after filtering: F_s in f32, 0 in f64, N
}

// The contact face's irregularity of one instance (gpu/layout.rs `Face`): its wave wear, and
// the offsets of its tables in `tables` (src/model/irregularity.rs `ContactFace`).
struct Face {
    half_wear: real,       // d/2, m (0: no wear)
    d_wear: real,          // V Δt / λ_w, wear cycles per step
    beam_length: real,     // L_b, m: x = beam cycles · L_b
    span: real,            // L, m: bracket j at x = j L
    profile_points: real,  // the measured profile's points (0: none)
    profile: real,         // offset of its x, m; its heights, m, follow
    brackets: real,        // the stiffness rail's brackets (0: none)
    bracket_heights: real, // offset of their heights, m
    bracket_shape: real,   // offset of the dynamic rail's bracket displacement (w, θ per node); −1: none
}

// The time loop's per-instance constants (gpu/layout.rs `Clock`).
struct Clock {
    d_span: real,         // PhaseRates.span: V Δt / L, cycles per step
    d_beam: real,         // PhaseRates.beam: V Δt / L_b, cycles per step
    inv_decimation: real, // 1 / Timing.decimation
    static_force: real,   // F_s, N: the reference of the statistics sums
    first_counted: real,  // Timing.first_counted of this instance
    last_step: real,      // Timing.steps of this instance: it stops there
    lowpass: Lowpass,
    face: Face,
}

// What a chunk hands to the next besides the model's state (gpu/layout.rs `Carry`).
struct Carry {
    prev_contact: real,  // 1 in contact at the previous step, else 0
    decimated_sum: real, // Σ (F_c − F_s) of the unfinished spectrum block, N
    decimated_count: real, // counted steps in it
    ic1: array<real, 5>, // the low-pass registers
    ic2: array<real, 5>,
    face_cursor: real,   // the measured profile's segment last used
}

// A chunk's anchor (host, f64 → real: gpu/batch.rs `AnchorRates::at`).
struct Anchor {
    span_cycles: real, // x / L reduced to [0, 1)
    beam_cycles: real, // x / L_b
    wear_cycles: real, // x / λ_w reduced to [0, 1)
}

// `TrackPhase`: one step's position, and the contact face there.
struct TrackPhase {
    span_cycles: real, // x / L from the anchor's
    beam_cycles: real, // x / L_b
    gap: real,         // h(x), m: the face's irregularity (0 on the ideal line)
}

// One chunk's partial sums (src/stats/mod.rs `Block`, merged on the host in f64).
struct Block {
    sum_dev: real,      // Σ (F_c − F_s), N
    sum_dev2: real,     // Σ (F_c − F_s)², N²
    max_n: real,        // max F_c, N
    min_n: real,        // min F_c, N
    max_step: real,     // the step of max_n, from the dispatch's first step (first of a tie)
    loss_samples: real, // steps with F_c = 0
    loss_events: real,  // contact → no-contact transitions
    uplift_max: real,   // max of the rail's displacement at the contact point, m
    uplift_min: real,   // min of it, m
    support_max: real,  // max of the nearest bracket's displacement, m (NO_SUPPORT: none)
    excursion: real,    // the state's excursion at the chunk's end, m
}

// The dispatch's steps (bound at a dynamic offset; gpu/layout.rs ChunkUniform): a whole chunk, or
// on a software adapter part of one (llvmpipe ends every loop after 65 535 iterations of all
// loops of an invocation, so the host bounds the steps per dispatch there).
struct Chunk {
    first_step: u32,      // n of the dispatch's first step
    steps: u32,           // steps in the dispatch (each instance stops at its own last step)
    decimation: u32,      // Timing.decimation
    slot: u32,            // this dispatch's slot in `phases`, `blocks` and `series`
    instances: u32,       // instances in the batch
    series_stride: u32,   // spectrum samples reserved per instance per dispatch
    anchor_offset: u32,   // steps from the chunk's phase anchor to first_step
    pad0: u32,
    pad1: u32,
    pad2: u32,
    pad3: u32,
    pad4: u32,
}

// What a model's step returns (src/integrate/stepper.rs `StepOutput`).
struct StepOutput {
    contact_force: real,  // F_c, N
    in_contact: bool,
    rail_uplift: real,    // the rail's displacement at the contact point from design height, m
    support_uplift: real, // the nearest bracket's displacement, m; NO_SUPPORT without brackets
}

// `stepper::NO_SUPPORT` (−∞ on the CPU): a rail without brackets; the host reads a window
// maximum at or below −1e29 as "no bracket" (`StatsAccumulator::finish`).
const NO_SUPPORT = -1.0e30;

@group(0) @binding(0) var<uniform> chunk: Chunk;
@group(0) @binding(1) var<storage, read> clocks: array<Clock>;            // [instance]
@group(0) @binding(2) var<storage, read> phases: array<Anchor>;           // [slot][instance]
@group(0) @binding(3) var<storage, read_write> carries: array<Carry>;     // [instance]
@group(0) @binding(4) var<storage, read_write> blocks: array<Block>;      // [slot][instance]
@group(0) @binding(5) var<storage, read_write> series: array<real>;       // [slot][instance][sample]
@group(0) @binding(8) var<storage, read> tables: array<real>;              // shared tables

// Invocations per workgroup, set by the host from the adapter's limits.
override WORKGROUP_SIZE: u32 = 64;

// ---- src/real.rs ---------------------------------------------------------------------------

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

// ---- src/model/track.rs: FingerPlates::bump; src/integrate/base_motion.rs ------------------

struct FingerPlates {
    beam_length: real,           // L_b, m
    inv_plate_length: real,      // 1 / l_p, 1/m
    half_tolerance: real,        // e / 2, m
}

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

// `BaseMotion` (src/integrate/base_motion.rs): the finger plates and the bogie.
struct BaseMotion {
    speed: real,           // V, m/s
    plates: FingerPlates,
    bogie_k_over_m: real,  // K_b / M_b, 1/s²
    bogie_c_over_m: real,  // C_b / M_b, 1/s
    bogie_feedback: real,  // φ: 1 = dynamic bogie, 0 = paper mode
    bogie_inv_a: real,     // 1 / (1 + φ ½ Δt C_b / M_b)
}

// `BaseMotion::acceleration`: ζ (m/s²) at x / L_b = `beam_cycles` for a bogie at y_b = `y`
// moving at (predicted) ẏ_b = `v`.
fn base_acceleration(b: BaseMotion, beam_cycles: real, y: real, v: real) -> real {
    let p = bump(b.plates, beam_cycles);
    let bump_rate = b.speed * p.slope;
    return b.bogie_inv_a
        * (b.bogie_k_over_m * (p.z - b.bogie_feedback * y)
            + b.bogie_c_over_m * (bump_rate - b.bogie_feedback * v));
}

// ---- src/model/catenary.rs -----------------------------------------------------------------

// `profile_variation`: (K − K0)/K0 = λ cos 2πp, plus for the FE profile a_0 + Σ a_m T_m(cos 2πp)
// by the Chebyshev recurrence, in the CPU twin's order (`terms`: 0 or 8).
fn profile_variation(lambda: real, profile: array<real, 8>, terms: real, span_cycles: real) -> real {
    let c1 = cos_cycles(span_cycles);
    let first = lambda * c1;
    if (terms < real(0.5)) {
        return first;
    }
    let two_c = c1 + c1;
    var t_prev = real(1.0);
    var t = c1;
    var extra = profile[0];
    for (var m = 1; m < 8; m++) {
        let next = two_c * t - t_prev;
        t_prev = t;
        t = next;
        extra += profile[m] * t;
    }
    return first + extra;
}

// `catenary::positive_part`: max(x, 0) that keeps a NaN (a non-finite state makes its instance
// diverged instead of counting a loss of contact).
fn positive_part(x: real) -> real {
    return select(x, real(0.0), x < real(0.0));
}

struct Contact {
    force: real,      // F_c, N
    deflection: real, // max(z_H,s + u_H, 0) = F_c / K, m: the spring's deflection
    in_contact: bool,
    excess: real,    // F_s − F_c in deviation form, N
}

// `penalty_contact`: K = K0 (1 + variation), F_c = K · max(z_H,s + u_H − h, 0), h = `face`.
fn penalty_contact(k0: real, variation: real, z_head_static: real, static_force: real, u_head_raw: real, face: real) -> Contact {
    let u_head = u_head_raw - face;
    let k = k0 + k0 * variation;
    let penetration = z_head_static + u_head;
    let in_contact = penetration > real(0.0);
    let deflection = positive_part(penetration);
    let force = k * deflection;
    let excess = select(static_force, -(variation * static_force) - k * u_head, in_contact);
    return Contact(force, deflection, in_contact, excess);
}

// ---- src/model/irregularity.rs: ContactFace -------------------------------------------------

// The profile segment last used (the contact point only moves forward); kept in `Carry`.
var<private> face_cursor: u32;
// This instance's face (the dynamic rail reads its bracket displacement).
var<private> face: Face;

// `HeightProfile::height_at` on the profile at `tables[f.profile]`: linear between its points,
// its end values held beyond them.
fn profile_height(f: Face, x: real) -> real {
    let points = u32(f.profile_points);
    let xs = u32(f.profile);
    let hs = xs + points;
    let last = points - 2u;
    var i = min(face_cursor, last);
    while (i < last && x >= tables[xs + i + 1u]) {
        i += 1u;
    }
    face_cursor = i;
    let x0 = tables[xs + i];
    let x1 = tables[xs + i + 1u];
    let h0 = tables[hs + i];
    let h1 = tables[hs + i + 1u];
    if (x1 <= x0) {
        return h1; // two points one real apart in f32 (strictly increasing in f64)
    }
    let t = clamp((x - x0) / (x1 - x0), real(0.0), real(1.0));
    if (t == real(0.0)) {
        return h0;
    }
    if (t == real(1.0)) {
        return h1;
    }
    return h0 + t * (h1 - h0);
}

// `ContactFace::height_at`: h (m, + away from the collector) at the contact point x = beam
// cycles · L_b, the wear's phase `wear_cycles` (x / λ_w) given; the sources in the CPU's order.
fn face_height(f: Face, beam_cycles: real, wear_cycles: real) -> real {
    var h = real(0.0);
    if (f.half_wear > real(0.0)) {
        h += f.half_wear * (real(1.0) - cos_cycles(wear_cycles));
    }
    let x = beam_cycles * f.beam_length;
    if (f.profile_points > real(0.5)) {
        h += profile_height(f, x);
    }
    let count = u32(f.brackets);
    if (count > 0u) {
        let s = max(x / f.span, real(0.0));
        let j = min(u32(s), count - 2u);
        let t = s - real(j);
        let b = u32(f.bracket_heights) + j;
        h += tables[b] + t * (tables[b + 1u] - tables[b]);
    }
    return h;
}

fn is_irregular(f: Face) -> bool {
    return f.half_wear > real(0.0) || f.profile_points > real(0.5) || f.brackets > real(0.5);
}

// ---- src/stats/lowpass.rs: ButterworthState ------------------------------------------------

var<private> filter_ic1: array<real, 5>;
var<private> filter_ic2: array<real, 5>;

// `ButterworthState::process` on x − offset.
fn lowpass(f: Lowpass, x_in: real) -> real {
    let n = u32(f.sections);
    var x = x_in - f.offset;
    for (var j = 0u; j < n; j++) {
        let v3 = x - filter_ic2[j];
        let v1 = f.p[j] * filter_ic1[j] + f.q[j] * v3;
        let v2 = filter_ic2[j] + f.r[j] * filter_ic1[j] + f.t[j] * v3;
        filter_ic1[j] = v1 + v1 - filter_ic1[j];
        filter_ic2[j] = f.m[j] * (v2 + v2 - filter_ic2[j]);
        x = v2;
    }
    return x + f.offset;
}

// `ButterworthState::steady_state` of the constant input x0 − offset.
fn lowpass_settle(f: Lowpass, x0: real) {
    let n = u32(f.sections);
    let x = x0 - f.offset;
    for (var j = 0u; j < n; j++) {
        filter_ic1[j] = real(0.0);
        filter_ic2[j] = f.m[j] * x;
    }
}

// ---- src/engine/time_loop.rs: the chunk loop of run_group -----------------------------------

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= chunk.instances) {
        return;
    }
    let clock = clocks[i];
    let filtered = clock.lowpass.sections > real(0.5);
    let carry = carries[i];
    filter_ic1 = carry.ic1;
    filter_ic2 = carry.ic2;
    face = clock.face;
    face_cursor = u32(carry.face_cursor);
    let irregular = is_irregular(face);
    model_load(i);
    let base = phases[chunk.slot * chunk.instances + i];
    let out_block = chunk.slot * chunk.instances + i;
    let series_base = out_block * chunk.series_stride;

    // The chunk's sums, in the working precision (Block::fold).
    var sum = real(0.0);
    var sum2 = real(0.0);
    var max_n = real(-1.0e30); // −∞ on the CPU; unused when the chunk counts no sample
    var min_n = real(1.0e30);
    var max_step = real(0.0);
    var losses = real(0.0);
    var events = real(0.0);
    var uplift_max = real(-1.0e30);
    var uplift_min = real(1.0e30);
    var support_max = real(NO_SUPPORT);
    var prev_contact = carry.prev_contact;
    var decimated_sum = carry.decimated_sum;
    var decimated_count = u32(carry.decimated_count);
    var emitted = 0u;
    let first_counted = u32(clock.first_counted);
    let last_step = u32(clock.last_step);

    for (var k = 0u; k < chunk.steps; k++) {
        let n = chunk.first_step + k;
        if (n > last_step) {
            break; // this instance's run is over; others in the batch go on
        }
        // The track position of step n from the chunk's anchor (time_loop.rs: base + k · d).
        let kr = real(chunk.anchor_offset + k);
        let beam = fma(kr, clock.d_beam, base.beam_cycles);
        var gap = real(0.0);
        if (irregular) {
            gap = face_height(face, beam, fma(kr, face.d_wear, base.wear_cycles));
        }
        let at = TrackPhase(fma(kr, clock.d_span, base.span_cycles), beam, gap);
        var out: StepOutput;
        if (n == 0u) {
            // Step 0 is the initial evaluation; the filter starts settled on its force.
            out = model_initial(i, at);
            prev_contact = select(real(0.0), real(1.0), out.in_contact);
            if (filtered) {
                lowpass_settle(clock.lowpass, out.contact_force);
            }
        } else {
            out = model_step(i, at);
        }
        let contact = select(real(0.0), real(1.0), out.in_contact);
        // The force the statistics see: F_c, or F_c through the low-pass (every step passes).
        var force = out.contact_force;
        if (filtered) {
            force = lowpass(clock.lowpass, force);
        }
        if (n >= first_counted) {
            uplift_max = select(out.rail_uplift, uplift_max, uplift_max > out.rail_uplift);
            uplift_min = select(out.rail_uplift, uplift_min, uplift_min < out.rail_uplift);
            support_max = select(out.support_uplift, support_max, support_max > out.support_uplift);
            let dev = force - clock.static_force;
            sum += dev;
            sum2 = fma(dev, dev, sum2);
            max_step = select(max_step, real(k), force > max_n);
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

    carries[i] = Carry(prev_contact, decimated_sum, real(decimated_count), filter_ic1, filter_ic2, real(face_cursor));
    let excursion = model_store(i);
    blocks[out_block] = Block(sum, sum2, max_n, min_n, max_step, losses, events, uplift_max, uplift_min, support_max, excursion);
}
