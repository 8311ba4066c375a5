//! Parameter sets: the TOML file of docs/model.md §10 (the parameter file), with units.
//!
//! One mechanism serves the user's file, `--set section.key=VALUE` on the command line and the
//! axes of a sweep: a [`ParamsBuilder`] holds the TOML table and where each key came from, and
//! [`ParamsBuilder::build`] turns it into [`Params`], every key checked on its own (its type, its
//! range, unknown keys, required keys), each fault naming the file, key and value. The shipped
//! default collector, `sweeps/collector.toml`, is compiled in and is the only place the default
//! values live.
//!
//! This layer holds values only. What they imply (the explicit scheme's stability limit, a
//! physical rail's finite-element K_max and K_min, whether the frame linkage closes and can be
//! calibrated) is computed by the model when it is built from them: [`crate::model::build()`], or
//! [`crate::model::validated`] for a builder, which does both steps.

mod builder;
pub mod fields;
pub mod frame;
pub mod keys;
pub mod plausible;
pub mod profile;
pub mod rail;
mod validate;

pub use builder::{parse_value, relative_to, ParamsBuilder, PATH_KEYS};
pub use frame::FrameParams;
pub use rail::RailSpec;

use crate::error::ParamError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The shipped default collector (see the comments in the file for every value and unit).
pub const DEFAULT_COLLECTOR_TOML: &str = include_str!("../../sweeps/collector.toml");
/// The origin named in messages about the built-in defaults.
pub const DEFAULT_ORIGIN: &str = "sweeps/collector.toml (built-in defaults)";

/// The metro line case as `section.key=VALUE` assignments: the 3-mass collector and the
/// overhead conductor rail of `sweeps/metro-rigid-ocs.toml` on the dynamic rail (its span,
/// brackets, joints, gravity and contact stiffness). The tests and benchmarks start from it and
/// add their line length, modes, time step and window.
pub const METRO_LINE: &[&str] = &[
    "pantograph.model=\"chain\"",
    "pantograph.masses=[10.31, 6.15, 15.30]",
    "pantograph.stiffnesses=[53415.8, 6754.2, 40687.0]",
    "pantograph.dampings=[29.6, 0.2, 1.14]",
    "pantograph.static_force=110.0",
    "catenary.model=\"dynamic\"",
    "catenary.span=8.0",
    "catenary.ei=2.69e5",
    "catenary.mass_per_m=7.25",
    "catenary.k_support=6.0e4",
    "catenary.m_support=7.0",
    "catenary.joint_mass=2.84",
    "catenary.joint_spacing=12.0",
    "catenary.gravity=9.81",
    "catenary.contact_stiffness=82300.0",
];

/// The lumped, linearised 2-DOF pantograph (docs/model.md §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PantographParams {
    /// M_H, head mass, kg.
    pub m_head: f64,
    /// K_H, head suspension stiffness, N/m.
    pub k_head: f64,
    /// C_H, head suspension damping, N·s/m.
    pub c_head: f64,
    /// M_F, equivalent frame mass at G, kg.
    pub m_frame: f64,
    /// K_F, equivalent frame stiffness about the static equilibrium, N/m.
    pub k_frame: f64,
    /// C_F, equivalent frame damping, N·s/m.
    pub c_frame: f64,
    /// B_F, equivalent frame dry friction, N.
    pub friction_frame: f64,
    /// v_ε of the regularised sign s(v) = tanh(v / v_ε), m/s.
    pub friction_velocity: f64,
    /// Extension: M_exc, the frame's excitation mass, kg: with
    /// `simulation.full_base_excitation` the bogie acceleration ζ loads the frame with −M_exc ζ
    /// (the head keeps −M_H ζ). For the linearised linkage it is Σ m_i z_Qi'/z_G' at α0
    /// ([`crate::model::frame::LinearFrame::m_excitation`]), not M_F. Left out of a file it
    /// equals `m_frame` (the behaviour before the key existed).
    pub frame_excitation_mass: f64,
    /// F_s, static contact force (uplift), N.
    pub static_force: f64,
    /// Extension: the collector model, `"two_mass"` (the keys above, default) or `"chain"`.
    #[serde(default)]
    pub model: CollectorModel,
    /// Extension, chain: m_i, kg, head first.
    #[serde(default)]
    pub masses: Vec<f64>,
    /// Extension, chain: k_i, N/m: k_i joins m_i to m_{i+1}, the last to the vehicle.
    #[serde(default)]
    pub stiffnesses: Vec<f64>,
    /// Extension, chain: c_i, N·s/m, paired with `stiffnesses`.
    #[serde(default)]
    pub dampings: Vec<f64>,
}

/// Which collector model `[pantograph]` describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CollectorModel {
    /// The lumped, linearised 2-DOF head + frame with frame friction (the paper's, default).
    #[default]
    TwoMass,
    /// A chain of masses, springs and dampers (EN 50318's 2- and 3-mass models), no friction.
    Chain,
}

/// Which rail model `[catenary]` describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RailModel {
    /// A point spring of periodic stiffness K(x) (the paper's simplification, default).
    #[default]
    Stiffness,
    /// The rail as an Euler beam on mass–spring–damper brackets, reduced to its modes (Eq. 14).
    Dynamic,
}

/// The rigid catenary as a spring of periodic stiffness (docs/model.md §2, paper Eq. 12–13).
///
/// Either K_max and K_min are given, or the rail is given physically (`ei` and `k_support`,
/// optionally `mass_per_m` and `m_support`): then K_max and K_min are absent here, and the
/// built model's stiffness law holds those of the rail's finite-element model
/// ([`crate::model::BuiltModel::catenary`], [`crate::model::rail_fem`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CatenaryParams {
    /// K_max, point stiffness at a support, N/m, as given; `None` for a physical rail.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_max: Option<f64>,
    /// K_min, point stiffness at mid-span, N/m, as given; `None` for a physical rail.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_min: Option<f64>,
    /// L, span (support spacing), m.
    pub span: f64,
    /// Extension: bending stiffness EI of rail + contact strip, N·m².
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ei: Option<f64>,
    /// Extension: mass per metre of rail + contact strip, kg/m (not in the static stiffness).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_per_m: Option<f64>,
    /// Extension: lateral stiffness of one bracket/insulator, N/m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_support: Option<f64>,
    /// Extension: lumped mass of one bracket/insulator, kg (not in the static stiffness).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub m_support: Option<f64>,
    /// Extension: the law of K(x); `"fem"` needs the physical rail. Default `"cosine"` (Eq. 12).
    #[serde(default)]
    pub profile: StiffnessLaw,
    /// Extension: the rail model, `"stiffness"` (K(x), default) or `"dynamic"` (the keys below).
    #[serde(default)]
    pub model: RailModel,
    /// Extension: N, spans of the line (the rail runs over [0, N·L], and the run lasts until the
    /// collector reaches its end). Required by the dynamic rail; optional on the stiffness rail,
    /// where it replaces `simulation.duration`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spans: Option<u32>,
    /// Extension, dynamic: k_c, penalty stiffness between head and rail, N/m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_stiffness: Option<f64>,
    /// Extension, dynamic: rail modes retained; `None`: building the model puts the default
    /// count in place ([`crate::model::resolution::default_modes`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub modes: Option<u32>,
    /// Extension, dynamic: damper of one bracket to ground, N·s/m.
    #[serde(default)]
    pub c_support: f64,
    /// Extension, dynamic: point mass of one joint, kg.
    #[serde(default)]
    pub joint_mass: f64,
    /// Extension, dynamic: joint spacing, m (joints at x = k·spacing; 0 for none).
    #[serde(default)]
    pub joint_spacing: f64,
    /// Extension, dynamic: Rayleigh α of C = αM + βK, 1/s.
    #[serde(default)]
    pub rayleigh_alpha: f64,
    /// Extension, dynamic: Rayleigh β, s.
    #[serde(default)]
    pub rayleigh_beta: f64,
    /// Extension, dynamic: acceleration towards the collector (−z), m/s².
    #[serde(default)]
    pub gravity: f64,
    /// Extension, dynamic: Hermite beam elements per span.
    #[serde(default = "default_elements_per_span")]
    pub elements_per_span: u32,
    /// Extension: depth d of the contact face's wave wear, m (0: none).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub wear_depth: f64,
    /// Extension: wavelength λ_w of the wave wear, m (required with `wear_depth` > 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wear_wavelength: Option<f64>,
    /// Extension: a measured height profile of the face (CSV or Parquet), "" for none; the
    /// builder resolves it against the directory of the file that names it.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub profile_file: String,
    /// The points of `profile_file`, read when the parameter set is built.
    #[serde(skip)]
    pub profile_data: Option<std::sync::Arc<profile::HeightProfile>>,
    /// Extension: σ of the brackets' installation heights, m (0: at design height).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub bracket_height_std: f64,
    /// Extension: the seed the bracket heights are drawn with.
    #[serde(default, skip_serializing_if = "is_zero_count")]
    pub irregularity_seed: u32,
    /// Extension, dynamic: S, sections of the line, each a rail of `spans` spans, overlapping
    /// the next at an overlap (docs/line-models.md §5.6). Default 1: one rail.
    #[serde(default = "one_section", skip_serializing_if = "is_one_section")]
    pub sections: u32,
    /// Extension, dynamic: ℓ_o, the length of an overlap where both rails are at working height,
    /// m (required with `sections` > 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub overlap_length: Option<f64>,
    /// Extension, dynamic: r_o, how far each rail's end rises away from the collector at an
    /// overlap, m (required with `sections` > 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub overlap_rise: Option<f64>,
    /// Extension, dynamic: a_o, the length over which a rail's end rises, m, at most a span
    /// (required with `sections` > 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub overlap_ramp: Option<f64>,
}

fn one_section() -> u32 {
    1
}

fn is_one_section(v: &u32) -> bool {
    *v == 1
}

// The contact face's keys are written only where they differ from the ideal line, so that a
// plan without them keeps the hash (and the parts) it had before they existed.
fn is_zero(v: &f64) -> bool {
    *v == 0.0 && v.is_sign_positive()
}

fn is_zero_count(v: &u32) -> bool {
    *v == 0
}

fn default_elements_per_span() -> u32 {
    8
}

impl CatenaryParams {
    /// Whether the contact face is irregular: wave wear, a measured profile or bracket heights
    /// (docs/model.md §7). `false` is the paper's ideal line.
    pub fn is_irregular(&self) -> bool {
        self.wear_depth != 0.0 || !self.profile_file.is_empty() || self.bracket_height_std != 0.0
    }

    /// e = ℓ_o + 2 a_o, m: how far consecutive rails run side by side (0 for one section).
    pub fn overlap_extent(&self) -> f64 {
        if self.sections > 1 {
            self.overlap_length.unwrap_or(f64::NAN) + 2.0 * self.overlap_ramp.unwrap_or(f64::NAN)
        } else {
            0.0
        }
    }

    /// (S − 1) e, m: what the overlaps take off the line, against S sections end to end.
    pub fn overlaps_length(&self) -> f64 {
        match self.sections {
            0 | 1 => 0.0,
            s => (s - 1) as f64 * self.overlap_extent(),
        }
    }

    /// The line's length, m: S N L − (S − 1) e for S sections of N = `spans` spans of length
    /// L (N L for one section); `None` without `spans`.
    pub fn line_length(&self) -> Option<f64> {
        self.spans
            .map(|n| (u64::from(n) * u64::from(self.sections.max(1))) as f64 * self.span)
            .map(|line| line - self.overlaps_length())
    }

    /// The physical rail, when the file describes one.
    pub fn rail(&self) -> Option<RailSpec> {
        Some(RailSpec {
            ei: self.ei?,
            mass_per_m: self.mass_per_m.unwrap_or(0.0),
            span: self.span,
            k_support: self.k_support?,
            m_support: self.m_support.unwrap_or(0.0),
        })
    }
}

/// The law of K(x) along a span.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StiffnessLaw {
    /// K0 (1 + λ cos 2πx/L), the paper's Eq. 12 (default).
    #[default]
    Cosine,
    /// The FE profile of the physical rail itself (its cosine series to the 8th harmonic).
    Fem,
}

/// Track beams and their finger plates (docs/model.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackParams {
    /// L_b, beam length (joint spacing), m.
    pub beam_length: f64,
    /// e, lateral installation tolerance of a finger plate (bump height), m.
    pub tolerance: f64,
    /// l_p, length of the raised-cosine bump centred on a joint, m.
    pub plate_length: f64,
}

/// The bogie's lateral suspension (docs/model.md §3, paper Eq. 15–18).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BogieParams {
    /// M_b, bogie mass, kg.
    pub mass: f64,
    /// K_AS, lateral stiffness of the air springs, N/m.
    pub k_air_spring: f64,
    /// K_OD, lateral stiffness of the oil-pressure damper, N/m.
    pub k_oil_damper: f64,
    /// K_RT, lateral stiffness of one running tyre (four act), N/m.
    pub k_running_tyre: f64,
    /// K_GT, radial stiffness of one guide tyre (two act), N/m.
    pub k_guide_tyre: f64,
    /// K_ST, radial stiffness of the stabilising tyres, N/m.
    pub k_stabilizing_tyre: f64,
    /// C_AS, N·s/m.
    pub c_air_spring: f64,
    /// C_OD, N·s/m.
    pub c_oil_damper: f64,
    /// C_RT (each of four), N·s/m.
    pub c_running_tyre: f64,
    /// C_GT (each of two), N·s/m.
    pub c_guide_tyre: f64,
    /// C_ST, N·s/m.
    pub c_stabilizing_tyre: f64,
    /// Extension: the bogie as a mass on its springs, ζ = ÿ_b. Default false (paper Eq. 18).
    #[serde(default)]
    pub dynamic: bool,
}

/// Time stepping, speed and the evaluation window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationParams {
    /// Running speed, km/h.
    pub speed_kmh: f64,
    /// Time step Δt, s.
    pub dt: f64,
    /// Simulated time, s.
    pub duration: f64,
    /// Start-up time left out of the statistics, s.
    pub skip: f64,
    /// Extension: apply the bogie's inertial load −m ζ to every body (χ = 1), not the head only.
    #[serde(default)]
    pub full_base_excitation: bool,
    /// Extension: highest frequency kept for the spectrum, Hz. The contact force is averaged
    /// over blocks of [`SimulationParams::spectrum_decimation`] steps, a rate of at least twice
    /// this. Default 250 Hz (above the seed's 48.5 Hz mode).
    #[serde(default = "default_spectrum_max_hz")]
    pub spectrum_max_hz: f64,
    /// Extension: cut-off of the causal Butterworth low-pass applied to F_c before its mean, σ,
    /// max, min and spectrum, Hz; 0 = off (default). Loss of contact is counted on the
    /// unfiltered force.
    #[serde(default)]
    pub lowpass_hz: f64,
    /// Extension: the low-pass's order (1 to 10), default 6.
    #[serde(default = "default_lowpass_order")]
    pub lowpass_order: u32,
    /// Extension: spans of L left out at the start of the statistics window (besides `skip`).
    #[serde(default)]
    pub skip_spans: u32,
    /// Extension: spans left out at the end of the line (needs `catenary.spans`).
    #[serde(default)]
    pub end_skip_spans: u32,
}

/// The most collectors a train carries.
pub const MAX_COLLECTORS: usize = 4;

/// The collectors of a train (docs/model.md §7, a train): identical collectors (the `[pantograph]`
/// section), each with its own penalty contact, bogie and statistics, on one rail.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainParams {
    /// Each collector's distance behind the leading one, m: sorted, the first 0 (the leading
    /// collector), 1 to [`MAX_COLLECTORS`] values. Default `[0.0]`, one collector (the paper's).
    #[serde(default = "default_offsets")]
    pub pantograph_offsets: Vec<f64>,
}

impl Default for TrainParams {
    fn default() -> Self {
        TrainParams {
            pantograph_offsets: default_offsets(),
        }
    }
}

fn default_offsets() -> Vec<f64> {
    vec![0.0]
}

impl TrainParams {
    /// Whether this is the default, one collector.
    pub fn is_single(&self) -> bool {
        *self == TrainParams::default()
    }

    /// How many collectors the train carries.
    pub fn collectors(&self) -> usize {
        self.pantograph_offsets.len()
    }

    /// D, m: the train's length from its leading to its last collector. At t = 0 the last one
    /// is at the line's start and the leading one at x = D.
    pub fn length(&self) -> f64 {
        self.pantograph_offsets.last().copied().unwrap_or(0.0)
    }
}

fn default_lowpass_order() -> u32 {
    6
}

fn default_spectrum_max_hz() -> f64 {
    250.0
}

impl SimulationParams {
    /// V, running speed, m/s.
    pub fn speed_mps(&self) -> f64 {
        self.speed_kmh / 3.6
    }
    /// The last step index: N = round(duration / dt).
    pub fn steps(&self) -> u64 {
        (self.duration / self.dt).round() as u64
    }
    /// The first step in the statistics: the smallest n with n·dt ≥ skip.
    pub fn first_counted_step(&self) -> u64 {
        ((self.skip / self.dt) - 1e-9).ceil().max(0.0) as u64
    }
    /// Steps averaged into one spectrum sample.
    pub fn spectrum_decimation(&self) -> u32 {
        ((1.0 / (2.0 * self.spectrum_max_hz * self.dt)).floor() as u32).max(1)
    }
}

/// A complete parameter set, every key checked ([`ParamsBuilder::build`]). The checks that need
/// the model are [`crate::model::build()`]'s; the engines run the [`crate::model::BuiltModel`] it returns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    pub pantograph: PantographParams,
    pub catenary: CatenaryParams,
    pub track: TrackParams,
    pub bogie: BogieParams,
    pub simulation: SimulationParams,
    /// The collectors of a train (`[train]`, every key an extension key): one by default, and
    /// then left out of the serialised set (a plan's hash stays that of before the section).
    #[serde(default, skip_serializing_if = "TrainParams::is_single")]
    pub train: TrainParams,
    /// The nonlinear multibody frame (`[frame]`, every key an extension key): used by the
    /// nonlinear model only, which calibrates its spring preload to `pantograph.static_force`.
    #[serde(default)]
    pub frame: FrameParams,
}

impl Default for Params {
    fn default() -> Self {
        ParamsBuilder::defaults()
            .build()
            .expect("the built-in default collector is valid")
    }
}

impl Params {
    /// Reads a parameter file and checks every key ([`ParamsBuilder::build`]); the model's checks
    /// are [`crate::model::validated`]'s.
    pub fn from_file(path: &Path) -> Result<Self, ParamError> {
        ParamsBuilder::from_file(path)?.build()
    }

    /// The per-key checks of [`ParamsBuilder::build`] (ranges, and the relations between keys
    /// that need no model) on a set assembled otherwise: the first fault as (dotted key, reason).
    pub fn check_keys(&self) -> Result<(), (&'static str, String)> {
        validate::validate(self).map_err(|f| (f.key, f.reason))
    }
}
