//! The `[frame]` section: the nonlinear multibody frame's parameters as read (docs/model.md
//! §5). What they mean for the linkage (its kinematics, equation of motion, preload calibration
//! and linearisation) is [`crate::model::frame`]'s business; this module holds the values only.

use serde::{Deserialize, Serialize};

/// The default static force the default frame is calibrated for, N (F_s of docs/model.md §1).
pub const DEFAULT_STATIC_FORCE: f64 = 59.2;

/// The frame linkage: geometry, spring, inertia, hinge damping and friction.
///
/// Lengths in m, angles in rad, masses in kg, inertias in kg·m² (about the body's centre of
/// mass), hinge damping in N·m·s/rad, hinge friction in N·m. "Body frame" coordinates `[s, n]`
/// are along and across (counter-clockwise) the body's reference line named in the field.
///
/// The defaults describe a compact single-arm side collector for a straddle-type monorail,
/// about 0.4 m lower frame and 0.46 m upper frame, working at α0 = 35° with z_G ≈ 0.46 m from
/// the lower-frame hinge, a working stroke of −78 mm … +21 mm about it, about 21.6 kg of moving
/// frame (the 3 kg head is separate), and a stiff lifting spring on a 0.15 m horn. They are chosen
/// so that the linearisation ([`FrameParams::linearize`]) reproduces the linear default collector
/// of `sweeps/collector.toml` (M_F = 8.500 kg, K_F = 2000.2 N/m, C_F = 39.99 N·s/m, B_F =
/// 0.49997 N, v_ε = 1.9997 mm/s at F_s = 59.2 N); the `[pantograph]` frame keys shipped there are
/// these linearised numbers, and the `[frame]` section there repeats these defaults.
///
/// [`FrameParams::default`] is calibrated ([`FrameParams::calibrate_preload`]) for F_s =
/// [`DEFAULT_STATIC_FORCE`]; after changing any field, calibrate again for the wanted F_s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrameParams {
    // ---------------------------------------------------------------- geometry
    /// B, the connecting-rod hinge on the base plate, `[x, z]` in m. Default `[0.150, −0.046]`:
    /// 150 mm ahead of and 46 mm below A, so that AB (δ = −17°, 157 mm) is shorter than the
    /// knuckle's swing and the rod, nearly parallel to the lower frame (β0 ≈ 45° vs α0 = 35°),
    /// turns the upper frame at k3 ≈ −1 (the elbow opens at about twice the lower frame's rate).
    pub b: [f64; 2],
    /// L_AC, lower frame length (A to elbow C), m. Default 0.40: a compact collector whose head
    /// sits about 0.46 m from the base hinge line.
    pub l_ac: f64,
    /// L_CD, the upper frame's knuckle (C to the rod hinge D), m. Default 0.080: the lever through
    /// which the rod opens the elbow; with L_BD it sets k3.
    pub l_cd: f64,
    /// L_BD, connecting rod length, m. Default 0.36: 40 mm shorter than the lower frame, which
    /// (with AB and CD) is what makes the upper frame rotate against the lower one.
    pub l_bd: f64,
    /// L_CG, upper frame length (elbow C to head-seat hinge G), m. Default 0.46: with k3 ≈ −1 and
    /// C→G at ≈ 150°, G moves almost straight along z (dx_G/dα ≈ 0 at α0).
    pub l_cg: f64,
    /// ε, the fixed angle from CD to CG on the upper frame, rad. Default 165° (2.8798 rad): the
    /// knuckle is the upper frame's extension beyond the elbow, bent by 15°.
    pub epsilon: f64,
    /// Assembly branch of the A–C–D–B loop, +1 or −1: −1 puts D on the clockwise side of the
    /// line from B to C (the knuckle below the elbow, the working configuration). Default −1.
    pub branch_rod: i8,
    /// E on the connecting rod, rod frame (origin B, s towards D), `[s, n]` in m. Default
    /// `[0.322, −0.012]`: a bracket 40 mm from D, perpendicular to DG at α0, which drives the
    /// balance bar.
    pub e_on_rod: [f64; 2],
    /// L_EF, balance bar length, m. Default 0.539: parallel to DG (the upper frame) at α0.
    pub l_ef: f64,
    /// L_GF, head seat lever (G to F), m. Default 0.0794: about twice DE, which halves the
    /// balance bar's transmission so that the seat's rotation relative to the upper frame
    /// (≈ +1) cancels the upper frame's own (k3 ≈ −1): dθ/dα ≈ 0 at α0.
    pub l_gf: f64,
    /// Assembly branch of the D–E–F–G loop, +1 or −1: +1 puts F on the counter-clockwise side of
    /// the line from G to E. Default −1 (the open, non-crossed levelling linkage).
    pub branch_seat: i8,

    // ---------------------------------------------------------------- spring
    /// K, the spring's anchor on the base plate, `[x, z]` in m. Default `[−0.283, −0.071]`: behind
    /// and below A so that the spring (≈ 0.25 m) is perpendicular to the horn AP at α0.
    pub spring_anchor: [f64; 2],
    /// P, the spring eye on the lower frame's horn, lower-frame frame (origin A, s towards C),
    /// `[s, n]` in m. Default `[−0.026, 0.148]`: a 150 mm horn at 100° to AC; the spring pulls it
    /// backwards, lifting the frame with a lever ratio dz_G/dl_KP ≈ 4.8.
    pub spring_eye: [f64; 2],
    /// k_s, spring stiffness, N/m. Default 48 700 (48.7 N/mm): sets K_F ≈ 2000 N/m through the lever
    /// ratio (K_F ≈ k_s (l'/k1)², less the small geometric terms). The lift falls to zero about
    /// F_s/K_F ≈ 30 mm above the working height, which bounds the working range above.
    pub spring_stiffness: f64,
    /// l_0, spring free length, m. The default is the result of
    /// `calibrate_preload(DEFAULT_STATIC_FORCE)` (≈ 0.24457 m, i.e. the spring is extended by
    /// ≈ 5.84 mm, ≈ 285 N, at α0). Recalibrate after changing anything.
    pub spring_free_length: f64,
    /// c, viscous damping of the spring unit along KP, N·s/m. Default 715: a small damper beside
    /// the spring that gives, with the hinges, C_F ≈ 40 N·s/m at G.
    pub spring_damping: f64,

    // ---------------------------------------------------------------- working range
    /// α0, the working angle (the working height z_G(α0)), rad. Default 35° (0.6109 rad).
    pub working_angle: f64,
    /// α_min, lower mechanical stop (retracted), rad. Default α0 − 0.10 (≈ 29.3°, z_G − z_G0 ≈
    /// −78 mm, where the lift at G has risen to ≈ 180 N).
    pub alpha_min: f64,
    /// α_max, upper mechanical stop (extended), rad. Default α0 + 0.03 (≈ 36.7°, ≈ +21 mm, where
    /// the spring's lift at G is still ≈ 14 N, 24 % of F_s).
    pub alpha_max: f64,

    // ---------------------------------------------------------------- inertia
    /// m1, lower frame mass, kg. Default 9.0: a welded steel box arm with the spring horn.
    pub mass_lower: f64,
    /// I1, lower frame centroidal moment of inertia, kg·m². Default 0.13 (≈ m L²/12 + horn).
    pub inertia_lower: f64,
    /// Q1, lower frame centre, lower-frame frame (origin A, s towards C), m. Default
    /// `[0.17, 0.01]`: a little inboard of mid-length (the horn and hinge bosses at A).
    pub centre_lower: [f64; 2],
    /// m2, upper frame mass, kg. Default 6.0: aluminium tube frame with its steel knuckle (it and
    /// the head seat set M_F ≈ 8.5 kg, which puts the first coupled mode at the seed's 13.5 Hz).
    pub mass_upper: f64,
    /// I2, upper frame centroidal inertia, kg·m². Default 0.104 (≈ m L_CG²/12).
    pub inertia_upper: f64,
    /// Q2, upper frame centre, upper-frame frame (origin C, s towards D), m. Default
    /// `[−0.187, 0.050]`: on CG, 42 % of the way from C to G.
    pub centre_upper: [f64; 2],
    /// m3, connecting rod mass, kg. Default 1.8.
    pub mass_rod: f64,
    /// I3, connecting rod centroidal inertia, kg·m². Default 0.0194 (m L²/12).
    pub inertia_rod: f64,
    /// Q3, rod centre, rod frame (origin B, s towards D), m. Default `[0.18, 0.0]` (mid-length).
    pub centre_rod: [f64; 2],
    /// m4, balance bar mass, kg. Default 0.8: a thin steel rod.
    pub mass_balance: f64,
    /// I4, balance bar centroidal inertia, kg·m². Default 0.0194 (m L²/12).
    pub inertia_balance: f64,
    /// Q4, balance bar centre, bar frame (origin E, s towards F), m. Default `[0.27, 0.0]`.
    pub centre_balance: [f64; 2],
    /// m5, head seat mass, kg. Default 4.0: the seat with the head-suspension housings, guides
    /// and shunts (the 3 kg head itself is the separate M_H).
    pub mass_seat: f64,
    /// I5, head seat centroidal inertia, kg·m². Default 0.006: a compact ≈ 0.12 m bracket.
    pub inertia_seat: f64,
    /// Q5, head seat centre, seat frame (origin G, s towards F), m. Default `[−0.03, 0.0]`: 30 mm
    /// from G on the side away from F, i.e. towards the rail, under the head.
    pub centre_seat: [f64; 2],

    // ---------------------------------------------------------------- hinges
    /// U_A, viscous damping of hinge A (lower frame/base), N·m·s/rad. Default 0.3 (greased
    /// plain bearing with seals); the same for all hinges.
    pub damping_a: f64,
    /// U_B, hinge B (rod/base), N·m·s/rad. Default 0.3.
    pub damping_b: f64,
    /// U_C, hinge C (lower/upper frame), N·m·s/rad. Default 0.3.
    pub damping_c: f64,
    /// U_D, hinge D (rod/upper frame), N·m·s/rad. Default 0.3.
    pub damping_d: f64,
    /// U_E, hinge E (rod/balance bar), N·m·s/rad. Default 0.3.
    pub damping_e: f64,
    /// U_F, hinge F (balance bar/head seat), N·m·s/rad. Default 0.3.
    pub damping_f: f64,
    /// U_G, hinge G (upper frame/head seat), N·m·s/rad. Default 0.3.
    pub damping_g: f64,
    /// B_A, dry-friction torque of hinge A, N·m. Default 0.0364 (sealed needle bearings: rolling
    /// friction plus seal drag); the same for all hinges, which gives B_F ≈ 0.5 N at G.
    pub friction_a: f64,
    /// B_B, hinge B, N·m. Default 0.0364.
    pub friction_b: f64,
    /// B_C, hinge C, N·m. Default 0.0364.
    pub friction_c: f64,
    /// B_D, hinge D, N·m. Default 0.0364.
    pub friction_d: f64,
    /// B_E, hinge E, N·m. Default 0.0364.
    pub friction_e: f64,
    /// B_F, hinge F, N·m. Default 0.0364.
    pub friction_f: f64,
    /// B_G, hinge G, N·m. Default 0.0364.
    pub friction_g: f64,
    /// v_ε of s(α̇) = tanh(α̇ / v_ε), rad/s. Default 0.002768: with k1 ≈ 0.722 m/rad this is the
    /// linear default's 2 mm/s at G.
    pub friction_velocity: f64,

    // ---------------------------------------------------------------- gravity
    /// g_z, the component of gravitational acceleration along +z (towards the rail), m/s².
    /// Default 0: the side-mounted collector works horizontally, its plane (x along the track,
    /// z lateral) is vertical-free, so gravity is normal to the plane and does no work. Set it to
    /// −9.81 sin(φ) for a plane tilted by φ with the rail side up (cant), or −9.81 for a roof
    /// pantograph whose z is up.
    pub gravity_z: f64,
}

impl Default for FrameParams {
    fn default() -> Self {
        FrameParams {
            b: [0.150, -0.046],
            l_ac: 0.40,
            l_cd: 0.080,
            l_bd: 0.36,
            l_cg: 0.46,
            epsilon: 165f64.to_radians(),
            branch_rod: -1,
            e_on_rod: [0.322, -0.012],
            l_ef: 0.539,
            l_gf: 0.0794,
            branch_seat: -1,
            spring_anchor: [-0.283, -0.071],
            spring_eye: [-0.026, 0.148],
            spring_stiffness: 48_700.0,
            // calibrate_preload(DEFAULT_STATIC_FORCE) of this frame, to the last bit (the model's
            // tests check it); the same number as sweeps/collector.toml.
            spring_free_length: 0.2445667429047925,
            spring_damping: 715.0,
            working_angle: 35f64.to_radians(),
            alpha_min: 35f64.to_radians() - 0.10,
            alpha_max: 35f64.to_radians() + 0.03,
            mass_lower: 9.0,
            inertia_lower: 0.13,
            centre_lower: [0.17, 0.01],
            mass_upper: 6.0,
            inertia_upper: 0.104,
            centre_upper: [-0.187, 0.050],
            mass_rod: 1.8,
            inertia_rod: 0.0194,
            centre_rod: [0.18, 0.0],
            mass_balance: 0.8,
            inertia_balance: 0.0194,
            centre_balance: [0.27, 0.0],
            mass_seat: 4.0,
            inertia_seat: 0.006,
            centre_seat: [-0.03, 0.0],
            damping_a: 0.3,
            damping_b: 0.3,
            damping_c: 0.3,
            damping_d: 0.3,
            damping_e: 0.3,
            damping_f: 0.3,
            damping_g: 0.3,
            friction_a: 0.0364,
            friction_b: 0.0364,
            friction_c: 0.0364,
            friction_d: 0.0364,
            friction_e: 0.0364,
            friction_f: 0.0364,
            friction_g: 0.0364,
            friction_velocity: 0.002768,
            gravity_z: 0.0,
        }
    }
}
