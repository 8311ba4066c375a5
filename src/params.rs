//! Parameter sets: the TOML file of MODEL.md's "Parameter file" table, with units.
//!
//! One mechanism serves the user's file, `--set section.key=VALUE` on the command line and the
//! axes of a sweep: a [`ParamsBuilder`] holds the TOML table and where each key came from, and
//! [`ParamsBuilder::build`] turns it into validated [`Params`]. The shipped default collector,
//! `sweeps/collector.toml`, is compiled in and is the only place the default values live.

use crate::error::ParamError;
use crate::model::catenary::{profile_series, PROFILE_TERMS};
use crate::model::frame::{FrameError, FrameParams};
use crate::model::rail_fem::{stiffness_profile, FemError, FemOptions, RailSpec};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The shipped default collector (see the comments in the file for every value and unit).
pub const DEFAULT_COLLECTOR_TOML: &str = include_str!("../sweeps/collector.toml");
/// The origin named in messages about the built-in defaults.
pub const DEFAULT_ORIGIN: &str = "sweeps/collector.toml (built-in defaults)";

/// The lumped, linearised 2-DOF pantograph (MODEL.md, "Linear pantograph").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
}

/// The rigid catenary as a spring of periodic stiffness (MODEL.md, Eq. 12–13).
///
/// Either K_max and K_min are given, or the rail is given physically (`ei` and `k_support`,
/// optionally `mass_per_m` and `m_support`) and [`ParamsBuilder::build`] computes K_max and
/// K_min with the finite-element model of [`crate::model::rail_fem`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CatenaryParams {
    /// K_max, point stiffness at a support, N/m.
    pub k_max: f64,
    /// K_min, point stiffness at mid-span, N/m.
    pub k_min: f64,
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
}

impl CatenaryParams {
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

/// The `[catenary]` keys of the physical rail: optional, no default.
pub const RAIL_KEYS: [&str; 4] = [
    "catenary.ei",
    "catenary.mass_per_m",
    "catenary.k_support",
    "catenary.m_support",
];

/// What the finite-element model gives of a rail: its extremes and the cosine series of its
/// stiffness profile about K0 = (K_max + K_min)/2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RailStiffness {
    /// N/m.
    pub k_max: f64,
    pub k_min: f64,
    /// a_1 and [a_0, a_2, …, a_8] of [`crate::model::catenary::profile_series`].
    pub first_harmonic: f64,
    pub profile: [f64; PROFILE_TERMS],
}

/// The FE stiffness of `rail`, cached: a sweep builds the same rail for many instances.
pub fn rail_stiffness(rail: &RailSpec) -> Result<RailStiffness, FemError> {
    use std::collections::HashMap;
    use std::sync::{Mutex, OnceLock};
    static CACHE: OnceLock<Mutex<HashMap<[u64; 5], RailStiffness>>> = OnceLock::new();
    let key = [
        rail.ei,
        rail.mass_per_m,
        rail.span,
        rail.k_support,
        rail.m_support,
    ]
    .map(f64::to_bits);
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(hit) = cache.lock().expect("cache lock").get(&key) {
        return Ok(*hit);
    }
    let fe = stiffness_profile(rail, &FemOptions::default())?;
    let (first_harmonic, profile) = profile_series(&fe.k, fe.k0);
    let stiffness = RailStiffness {
        k_max: fe.k_max,
        k_min: fe.k_min,
        first_harmonic,
        profile,
    };
    cache.lock().expect("cache lock").insert(key, stiffness);
    Ok(stiffness)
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

/// Track beams and their finger plates (MODEL.md, "Track excitation").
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

/// The bogie's lateral suspension (MODEL.md, Eq. 15–18).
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

/// A complete, validated parameter set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    pub pantograph: PantographParams,
    pub catenary: CatenaryParams,
    pub track: TrackParams,
    pub bogie: BogieParams,
    pub simulation: SimulationParams,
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
    /// Reads and validates a parameter file.
    pub fn from_file(path: &Path) -> Result<Self, ParamError> {
        ParamsBuilder::from_file(path)?.build()
    }
}

/// A parameter table being assembled from a file and overrides, before validation.
#[derive(Debug, Clone)]
pub struct ParamsBuilder {
    table: toml::Table,
    origin: String,
    /// dotted key → where its value was set, for keys set after the file was read.
    overridden: BTreeMap<String, String>,
}

impl ParamsBuilder {
    /// The built-in default collector.
    pub fn defaults() -> Self {
        let table = DEFAULT_COLLECTOR_TOML
            .parse::<toml::Table>()
            .expect("built-in defaults parse");
        ParamsBuilder {
            table,
            origin: DEFAULT_ORIGIN.to_string(),
            overridden: BTreeMap::new(),
        }
    }

    /// A parameter file. Only MODEL.md's keys are required; extension keys default.
    pub fn from_file(path: &Path) -> Result<Self, ParamError> {
        let text = std::fs::read_to_string(path).map_err(|source| ParamError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// A parameter table given as TOML text; `origin` names it in messages.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ParamError> {
        let table = text.parse::<toml::Table>().map_err(|e| ParamError::Parse {
            origin: origin.to_string(),
            message: one_line(&e.to_string()),
        })?;
        let mut builder = ParamsBuilder {
            table: toml::Table::new(),
            origin: origin.to_string(),
            overridden: BTreeMap::new(),
        };
        for (section, body) in table {
            let Some(body) = body.as_table() else {
                return Err(ParamError::Parse {
                    origin: origin.to_string(),
                    message: format!("`{section}` must be a [section] table"),
                });
            };
            for (key, value) in body {
                builder.insert(&format!("{section}.{key}"), value.clone(), origin)?;
            }
        }
        Ok(builder)
    }

    /// Where the file's values came from.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// Sets `section.key` to `value`; `origin` (e.g. `--set`, a sweep file) names it in messages.
    pub fn set(
        &mut self,
        dotted: &str,
        value: toml::Value,
        origin: &str,
    ) -> Result<(), ParamError> {
        self.insert(dotted, value, origin)?;
        self.overridden
            .insert(dotted.to_string(), origin.to_string());
        Ok(())
    }

    /// Parses `section.key=VALUE` (VALUE in TOML syntax; a bare word is taken as a string).
    pub fn set_assignment(&mut self, assignment: &str, origin: &str) -> Result<(), ParamError> {
        let Some((key, value)) = assignment.split_once('=') else {
            return Err(ParamError::Parse {
                origin: origin.to_string(),
                message: format!("`{assignment}` is not of the form section.key=VALUE"),
            });
        };
        let (key, value) = (key.trim(), value.trim());
        self.set(key, parse_value(value), origin)
    }

    fn insert(&mut self, dotted: &str, value: toml::Value, origin: &str) -> Result<(), ParamError> {
        let default_value = lookup_default(dotted).ok_or_else(|| ParamError::UnknownKey {
            origin: origin.to_string(),
            key: dotted.to_string(),
            value: value.to_string(),
            known: known_keys_near(dotted),
        })?;
        // An integer where the default is a float is that float (TOML `k_max = 140000`).
        let value = match (&value, default_value) {
            (toml::Value::Integer(i), toml::Value::Float(_)) => toml::Value::Float(*i as f64),
            _ => value,
        };
        if std::mem::discriminant(&value) != std::mem::discriminant(default_value) {
            return Err(ParamError::Invalid {
                origin: origin.to_string(),
                key: dotted.to_string(),
                value: value.to_string(),
                reason: format!("expected {}", type_name(default_value)),
            });
        }
        let (section, key) = dotted.split_once('.').expect("known keys are dotted");
        let section = self
            .table
            .entry(section.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        section
            .as_table_mut()
            .expect("sections are tables")
            .insert(key.to_string(), value);
        Ok(())
    }

    /// The origin of `dotted`'s value: an override's origin, else the file's.
    fn origin_of(&self, dotted: &str) -> String {
        self.overridden
            .get(dotted)
            .cloned()
            .unwrap_or_else(|| self.origin.clone())
    }

    /// The value of `dotted` as written, for messages.
    fn value_of(&self, dotted: &str) -> String {
        let (section, key) = dotted.split_once('.').unwrap_or((dotted, ""));
        self.table
            .get(section)
            .and_then(|s| s.get(key))
            .map(|v| v.to_string())
            .unwrap_or_else(|| "(missing)".into())
    }

    /// Fills extension keys with their defaults, deserialises and validates.
    pub fn build(&self) -> Result<Params, ParamError> {
        let mut table = self.table.clone();
        self.derive_rail_stiffness(&mut table)?;
        default_excitation_mass(&mut table);
        for (section, key, value) in default_keys() {
            let body = table
                .entry(section.clone())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .expect("sections are tables");
            if !body.contains_key(&key) {
                if !is_extension_key(&format!("{section}.{key}")) {
                    return Err(ParamError::Invalid {
                        origin: self.origin.clone(),
                        key: format!("{section}.{key}"),
                        value: "(missing)".into(),
                        reason: "this key is required (MODEL.md, parameter table)".into(),
                    });
                }
                body.insert(key, value);
            }
        }
        let params: Params =
            toml::Value::Table(table)
                .try_into()
                .map_err(|e: toml::de::Error| ParamError::Parse {
                    origin: self.origin.clone(),
                    message: one_line(&e.to_string()),
                })?;
        validate(&params).map_err(|(key, reason)| ParamError::Invalid {
            origin: self.origin_of(key),
            key: key.to_string(),
            value: self.value_of(key),
            reason,
        })?;
        Ok(params)
    }
}

impl ParamsBuilder {
    /// With a physical rail, puts its FE K_max and K_min into `table`. They replace the built-in
    /// defaults' values; a user's file or override that gives both descriptions is an error.
    fn derive_rail_stiffness(&self, table: &mut toml::Table) -> Result<(), ParamError> {
        let catenary = table.get("catenary").and_then(|c| c.as_table());
        let get = |key: &str| catenary.and_then(|c| c.get(key)).and_then(|v| v.as_float());
        let (Some(ei), Some(k_support)) = (get("ei"), get("k_support")) else {
            for key in ["ei", "k_support"] {
                if get(key).is_some() {
                    let other = if key == "ei" { "k_support" } else { "ei" };
                    let dotted = format!("catenary.{key}");
                    return Err(ParamError::Invalid {
                        origin: self.origin_of(&dotted),
                        value: self.value_of(&dotted),
                        key: dotted,
                        reason: format!("a physical rail needs catenary.{other} too"),
                    });
                }
            }
            return Ok(());
        };
        for key in ["catenary.k_max", "catenary.k_min"] {
            let given = self.value_of(key) != "(missing)";
            if given && self.origin_of(key) != DEFAULT_ORIGIN {
                return Err(ParamError::Invalid {
                    origin: self.origin_of(key),
                    key: key.to_string(),
                    value: self.value_of(key),
                    reason: "give either catenary.k_max/k_min or the physical rail (catenary.ei, k_support), not both".into(),
                });
            }
        }
        let span = get("span").unwrap_or(f64::NAN);
        let rail = RailSpec {
            ei,
            mass_per_m: get("mass_per_m").unwrap_or(0.0),
            span,
            k_support,
            m_support: get("m_support").unwrap_or(0.0),
        };
        let RailStiffness { k_max, k_min, .. } = rail_stiffness(&rail).map_err(|e| {
            let key = match &e {
                FemError::InvalidSpec { field, .. } => format!("catenary.{field}"),
                _ => "catenary.ei".to_string(),
            };
            ParamError::Invalid {
                origin: self.origin_of(&key),
                value: self.value_of(&key),
                key,
                reason: e.to_string(),
            }
        })?;
        let body = table
            .get_mut("catenary")
            .and_then(|c| c.as_table_mut())
            .expect("catenary is a table here");
        body.insert("k_max".into(), toml::Value::Float(k_max));
        body.insert("k_min".into(), toml::Value::Float(k_min));
        Ok(())
    }
}

/// `pantograph.frame_excitation_mass` left out: it equals the table's `pantograph.m_frame`
/// (when that is missing too, the required-key check reports m_frame).
fn default_excitation_mass(table: &mut toml::Table) {
    let Some(body) = table.get_mut("pantograph").and_then(|b| b.as_table_mut()) else {
        return;
    };
    if !body.contains_key("frame_excitation_mass") {
        if let Some(m_frame) = body.get("m_frame").cloned() {
            body.insert("frame_excitation_mass".into(), m_frame);
        }
    }
}

/// Keys that extensions add: they may be left out of a file. Every `frame.*` key is one (the
/// `[frame]` section is needed by the nonlinear model only).
pub fn is_extension_key(dotted: &str) -> bool {
    matches!(
        dotted,
        "bogie.dynamic"
            | "pantograph.frame_excitation_mass"
            | "simulation.full_base_excitation"
            | "simulation.spectrum_max_hz"
            | "catenary.profile"
    ) || dotted.starts_with("frame.")
}

/// Every key of the default collector as (section, key, value), in file order.
pub fn default_keys() -> Vec<(String, String, toml::Value)> {
    let table = DEFAULT_COLLECTOR_TOML
        .parse::<toml::Table>()
        .expect("built-in defaults parse");
    let mut out = Vec::new();
    for (section, body) in table {
        for (key, value) in body.as_table().expect("sections are tables") {
            out.push((section.clone(), key.clone(), value.clone()));
        }
    }
    out
}

fn lookup_default(dotted: &str) -> Option<&'static toml::Value> {
    use std::sync::OnceLock;
    static DEFAULTS: OnceLock<toml::Table> = OnceLock::new();
    let table = DEFAULTS.get_or_init(|| {
        DEFAULT_COLLECTOR_TOML
            .parse::<toml::Table>()
            .expect("built-in defaults parse")
    });
    static RAIL_TYPE: toml::Value = toml::Value::Float(0.0);
    if RAIL_KEYS.contains(&dotted) {
        return Some(&RAIL_TYPE);
    }
    let (section, key) = dotted.split_once('.')?;
    table.get(section)?.as_table()?.get(key)
}

fn known_keys_near(dotted: &str) -> String {
    let section = dotted.split_once('.').map(|(s, _)| s).unwrap_or(dotted);
    let keys: Vec<String> = default_keys()
        .into_iter()
        .filter(|(s, _, _)| s == section)
        .map(|(s, k, _)| format!("{s}.{k}"))
        .collect();
    if keys.is_empty() {
        let mut sections: Vec<String> = default_keys().into_iter().map(|(s, _, _)| s).collect();
        sections.dedup();
        format!("sections are [{}]", sections.join("], ["))
    } else {
        keys.join(", ")
    }
}

fn type_name(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::Float(_) => "a number",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Boolean(_) => "true or false",
        toml::Value::String(_) => "a string",
        _ => "a table or array",
    }
}

/// A command-line value in TOML syntax; a bare word is a string.
pub fn parse_value(text: &str) -> toml::Value {
    format!("v = {text}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(text.to_string()))
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Physical validity of each key; returns the first fault as (dotted key, reason).
fn validate(p: &Params) -> Result<(), (&'static str, String)> {
    fn positive(key: &'static str, v: f64) -> Result<(), (&'static str, String)> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err((key, "must be a finite number > 0".into()))
        }
    }
    fn non_negative(key: &'static str, v: f64) -> Result<(), (&'static str, String)> {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err((key, "must be a finite number ≥ 0".into()))
        }
    }
    let ph = &p.pantograph;
    positive("pantograph.m_head", ph.m_head)?;
    positive("pantograph.k_head", ph.k_head)?;
    non_negative("pantograph.c_head", ph.c_head)?;
    positive("pantograph.m_frame", ph.m_frame)?;
    non_negative("pantograph.k_frame", ph.k_frame)?;
    non_negative("pantograph.c_frame", ph.c_frame)?;
    non_negative("pantograph.friction_frame", ph.friction_frame)?;
    positive("pantograph.friction_velocity", ph.friction_velocity)?;
    positive("pantograph.frame_excitation_mass", ph.frame_excitation_mass)?;
    positive("pantograph.static_force", ph.static_force)?;
    let c = &p.catenary;
    positive("catenary.k_min", c.k_min)?;
    positive("catenary.k_max", c.k_max)?;
    if c.k_max < c.k_min {
        return Err((
            "catenary.k_max",
            format!("must be ≥ catenary.k_min = {}", c.k_min),
        ));
    }
    positive("catenary.span", c.span)?;
    if c.profile == StiffnessLaw::Fem && c.rail().is_none() {
        return Err((
            "catenary.profile",
            "\"fem\" needs the physical rail: give catenary.ei and catenary.k_support".into(),
        ));
    }
    let t = &p.track;
    positive("track.beam_length", t.beam_length)?;
    non_negative("track.tolerance", t.tolerance)?;
    positive("track.plate_length", t.plate_length)?;
    if t.plate_length >= t.beam_length {
        return Err((
            "track.plate_length",
            format!("must be shorter than track.beam_length = {}", t.beam_length),
        ));
    }
    let b = &p.bogie;
    positive("bogie.mass", b.mass)?;
    non_negative("bogie.k_air_spring", b.k_air_spring)?;
    non_negative("bogie.k_oil_damper", b.k_oil_damper)?;
    non_negative("bogie.k_running_tyre", b.k_running_tyre)?;
    non_negative("bogie.k_guide_tyre", b.k_guide_tyre)?;
    non_negative("bogie.k_stabilizing_tyre", b.k_stabilizing_tyre)?;
    non_negative("bogie.c_air_spring", b.c_air_spring)?;
    non_negative("bogie.c_oil_damper", b.c_oil_damper)?;
    non_negative("bogie.c_running_tyre", b.c_running_tyre)?;
    non_negative("bogie.c_guide_tyre", b.c_guide_tyre)?;
    non_negative("bogie.c_stabilizing_tyre", b.c_stabilizing_tyre)?;
    let s = &p.simulation;
    non_negative("simulation.speed_kmh", s.speed_kmh)?;
    positive("simulation.dt", s.dt)?;
    positive("simulation.duration", s.duration)?;
    non_negative("simulation.skip", s.skip)?;
    if s.skip >= s.duration {
        return Err((
            "simulation.skip",
            format!("must be shorter than simulation.duration = {}", s.duration),
        ));
    }
    if s.steps() > u32::MAX as u64 {
        return Err(("simulation.duration", "more than 2³² steps".into()));
    }
    positive("simulation.spectrum_max_hz", s.spectrum_max_hz)?;
    let limit = crate::integrate::explicit::stability_limit(p);
    if s.dt > limit {
        return Err((
            "simulation.dt",
            format!("exceeds the explicit scheme's stability limit Δt_max = {limit:.6e} s (see integrate::explicit::stability_limit)"),
        ));
    }
    validate_frame(&p.frame)
}

/// The `[frame]` checks: [`FrameParams::validate`] (the loops close without a toggle and z_G'
/// keeps its sign over the working range, …) and that the spring preload can be calibrated,
/// preceded by per-key range checks so that a fault names its key. The default frame's result
/// is computed once (a sweep builds thousands of parameter sets with it).
fn validate_frame(f: &FrameParams) -> Result<(), (&'static str, String)> {
    use std::sync::OnceLock;
    type Checked = (FrameParams, Result<(), (&'static str, String)>);
    static DEFAULT: OnceLock<Checked> = OnceLock::new();
    let (default, result) = DEFAULT.get_or_init(|| {
        let d = FrameParams::default();
        let r = check_frame(&d);
        (d, r)
    });
    if f == default {
        return result.clone();
    }
    check_frame(f)
}

fn check_frame(f: &FrameParams) -> Result<(), (&'static str, String)> {
    let finite = |key: &'static str, v: f64| {
        if v.is_finite() {
            Ok(())
        } else {
            Err((key, "must be a finite number".to_string()))
        }
    };
    let positive = |key: &'static str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err((key, "must be a finite number > 0".to_string()))
        }
    };
    let non_negative = |key: &'static str, v: f64| {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err((key, "must be a finite number ≥ 0".to_string()))
        }
    };
    for (key, v) in [
        ("frame.l_ac", f.l_ac),
        ("frame.l_cd", f.l_cd),
        ("frame.l_bd", f.l_bd),
        ("frame.l_cg", f.l_cg),
        ("frame.l_ef", f.l_ef),
        ("frame.l_gf", f.l_gf),
        ("frame.spring_stiffness", f.spring_stiffness),
        ("frame.friction_velocity", f.friction_velocity),
    ] {
        positive(key, v)?;
    }
    for (key, v) in [
        ("frame.mass_lower", f.mass_lower),
        ("frame.inertia_lower", f.inertia_lower),
        ("frame.mass_upper", f.mass_upper),
        ("frame.inertia_upper", f.inertia_upper),
        ("frame.mass_rod", f.mass_rod),
        ("frame.inertia_rod", f.inertia_rod),
        ("frame.mass_balance", f.mass_balance),
        ("frame.inertia_balance", f.inertia_balance),
        ("frame.mass_seat", f.mass_seat),
        ("frame.inertia_seat", f.inertia_seat),
        ("frame.damping_a", f.damping_a),
        ("frame.damping_b", f.damping_b),
        ("frame.damping_c", f.damping_c),
        ("frame.damping_d", f.damping_d),
        ("frame.damping_e", f.damping_e),
        ("frame.damping_f", f.damping_f),
        ("frame.damping_g", f.damping_g),
        ("frame.friction_a", f.friction_a),
        ("frame.friction_b", f.friction_b),
        ("frame.friction_c", f.friction_c),
        ("frame.friction_d", f.friction_d),
        ("frame.friction_e", f.friction_e),
        ("frame.friction_f", f.friction_f),
        ("frame.friction_g", f.friction_g),
        ("frame.spring_damping", f.spring_damping),
    ] {
        non_negative(key, v)?;
    }
    for (key, v) in [
        ("frame.b", f.b[0]),
        ("frame.b", f.b[1]),
        ("frame.e_on_rod", f.e_on_rod[0]),
        ("frame.e_on_rod", f.e_on_rod[1]),
        ("frame.spring_anchor", f.spring_anchor[0]),
        ("frame.spring_anchor", f.spring_anchor[1]),
        ("frame.spring_eye", f.spring_eye[0]),
        ("frame.spring_eye", f.spring_eye[1]),
        ("frame.centre_lower", f.centre_lower[0]),
        ("frame.centre_lower", f.centre_lower[1]),
        ("frame.centre_upper", f.centre_upper[0]),
        ("frame.centre_upper", f.centre_upper[1]),
        ("frame.centre_rod", f.centre_rod[0]),
        ("frame.centre_rod", f.centre_rod[1]),
        ("frame.centre_balance", f.centre_balance[0]),
        ("frame.centre_balance", f.centre_balance[1]),
        ("frame.centre_seat", f.centre_seat[0]),
        ("frame.centre_seat", f.centre_seat[1]),
        ("frame.epsilon", f.epsilon),
        ("frame.spring_free_length", f.spring_free_length),
        ("frame.working_angle", f.working_angle),
        ("frame.alpha_min", f.alpha_min),
        ("frame.alpha_max", f.alpha_max),
        ("frame.gravity_z", f.gravity_z),
    ] {
        finite(key, v)?;
    }
    if f.branch_rod.abs() != 1 {
        return Err(("frame.branch_rod", "must be +1 or -1".into()));
    }
    if f.branch_seat.abs() != 1 {
        return Err(("frame.branch_seat", "must be +1 or -1".into()));
    }
    if f.alpha_min >= f.working_angle {
        return Err((
            "frame.alpha_min",
            format!("must be below frame.working_angle = {}", f.working_angle),
        ));
    }
    if f.alpha_max <= f.working_angle {
        return Err((
            "frame.alpha_max",
            format!("must be above frame.working_angle = {}", f.working_angle),
        ));
    }
    // The linkage itself: a failure at α is blamed on the end of the working range it lies in.
    let range_key = |alpha: f64| {
        if alpha == f.working_angle {
            "frame.working_angle"
        } else if alpha < f.working_angle {
            "frame.alpha_min"
        } else {
            "frame.alpha_max"
        }
    };
    f.validate().map_err(|e| {
        let key = match &e {
            FrameError::NoClosure { alpha, .. } | FrameError::Toggle { alpha, .. } => {
                range_key(*alpha)
            }
            FrameError::Invalid(m) if m.contains("dz_G") => {
                // Which end of the range z_G' changes sign towards.
                let sign = |a: f64| f.kinematics(a).map(|k| k.dz_g.signum()).unwrap_or(0.0);
                if sign(f.alpha_min) != sign(f.working_angle) {
                    "frame.alpha_min"
                } else {
                    "frame.alpha_max"
                }
            }
            _ => "frame.working_angle",
        };
        (key, format!("the frame linkage: {e}"))
    })?;
    f.clone()
        .calibrate_preload(crate::model::frame::DEFAULT_STATIC_FORCE)
        .map_err(|e| {
            (
                "frame.spring_eye",
                format!("the spring preload cannot be calibrated: {e}"),
            )
        })?;
    Ok(())
}
