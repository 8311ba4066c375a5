//! Plain records that several layers share, defined below all of them so that none reaches
//! sideways or up for them:
//!
//! - [`SweptValue`], the value of a swept key in one instance: `sweep` makes it, `output`
//!   stores it as a column of the result table;
//! - [`Sample`], one step of a recorded time series: `engine` makes it, `output::timeseries`
//!   writes it.
//!
//! They are data only: no I/O, no knowledge of plans, engines or files.

use serde::Serialize;

/// The value of a swept parameter in one instance.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum SweptValue {
    Float(f64),
    Bool(bool),
    /// A string-valued key (an option such as `catenary.profile`), or an array of numbers
    /// (such as `train.pantograph_offsets`) as its TOML text, e.g. `[0.0, 20.0]`.
    Str(String),
}

impl SweptValue {
    /// The swept value of a parameter value; `None` for tables and for arrays of anything but
    /// numbers, which no axis sweeps.
    pub fn of(v: &toml::Value) -> Option<SweptValue> {
        match v {
            toml::Value::Float(f) => Some(SweptValue::Float(*f)),
            toml::Value::Integer(i) => Some(SweptValue::Float(*i as f64)),
            toml::Value::Boolean(b) => Some(SweptValue::Bool(*b)),
            toml::Value::String(s) => Some(SweptValue::Str(s.clone())),
            toml::Value::Array(items) if items.iter().all(|i| i.is_float() || i.is_integer()) => {
                Some(SweptValue::Str(v.to_string()))
            }
            _ => None,
        }
    }

    /// The value as a number (booleans as 0 or 1, strings as NaN).
    pub fn as_f64(&self) -> f64 {
        match self {
            SweptValue::Float(f) => *f,
            SweptValue::Bool(b) => *b as u8 as f64,
            SweptValue::Str(_) => f64::NAN,
        }
    }
}

impl std::fmt::Display for SweptValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SweptValue::Float(v) => write!(f, "{v}"),
            SweptValue::Bool(b) => write!(f, "{b}"),
            SweptValue::Str(s) => write!(f, "{s}"),
        }
    }
}

/// One sample of a time series: t (s), x (m), z_H and z_F (m, from the unloaded rail), F_c (N),
/// and what a run adds where it has it (the filtered force, the rail's uplift, a chain's masses).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time since the start of the run, s.
    pub t: f64,
    /// The contact point's position along the line, x = V t, m (0 at the start of the run: the
    /// x of the contact face's irregularity h(x) and of the dynamic rail's window).
    pub x: f64,
    /// Pantograph head displacement z_H, m.
    pub z_head: f64,
    /// Frame displacement z_F, m.
    pub z_frame: f64,
    /// Contact force F_c, N.
    pub contact_force: f64,
    /// F_c through the run's low-pass, N (NaN where no filter is set).
    pub filtered_force: f64,
    /// The rail's displacement at the contact point from its design height, m, + away from the
    /// collector (the statistics' rail uplift at this step).
    pub rail_uplift: f64,
    /// z_1 … z_n of a chain collector, m, head first (NaN beyond its masses, and for the other
    /// collectors, whose masses are z_head and z_frame).
    pub masses: [f64; SAMPLE_MASSES],
    /// On a line of several sections, what the rails carry of F_c, N: the 1st, 3rd, 5th … rail
    /// (rail a), then the 2nd, 4th … (rail b), so that each value follows one rail through an
    /// overlap; NaN on a line of one section.
    pub rail_forces: [f64; 2],
    /// A train's collectors behind the leading one, the nearest first: each one's F_c, N, and
    /// the rail's displacement at its contact point, m (NaN beyond the train's collectors).
    pub trailing_forces: [f64; SAMPLE_TRAILING],
    pub trailing_uplifts: [f64; SAMPLE_TRAILING],
}

/// The most trailing collectors a [`Sample`] holds: a train's limit (`params::MAX_COLLECTORS`)
/// less the leading one (the engine checks the two at compile time).
pub const SAMPLE_TRAILING: usize = 3;

/// The most chain masses a [`Sample`] holds (the chain collector's limit).
pub const SAMPLE_MASSES: usize = 4;

/// The first 8 characters of a plan hash as written in a folder or message (`plan=<hash8>`).
/// Safe on any text: a hash read from a foreign file's metadata need not be ASCII.
pub fn hash8(hash: &str) -> &str {
    hash.char_indices().nth(8).map_or(hash, |(i, _)| &hash[..i])
}
