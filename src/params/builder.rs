//! [`ParamsBuilder`]: a parameter table assembled from the defaults, a file and overrides, each
//! key checked as it is set (known key, type) and the whole checked by [`ParamsBuilder::build`].

use super::profile::HeightProfile;
use super::validate::validate;
use super::{Params, DEFAULT_COLLECTOR_TOML, DEFAULT_ORIGIN};
use crate::error::ParamError;
use std::collections::BTreeMap;
use std::path::Path;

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

    /// A parameter file. Only the keys of the table in docs/model.md §10 are required; extension
    /// keys default.
    ///
    /// A file whose first key is `base = "builtin"` (the shipped default collector) or
    /// `base = "PATH"` (another parameter file, relative to this one) gives only what differs
    /// from it: its keys are set over the base's, as `--set` would. Without `base` the file is
    /// read strictly, every required key spelled out.
    pub fn from_file(path: &Path) -> Result<Self, ParamError> {
        Self::from_file_within(path, &mut Vec::new())
    }

    /// [`ParamsBuilder::from_file`], `within` the base files already being read (a cycle is an
    /// error).
    fn from_file_within(
        path: &Path,
        within: &mut Vec<std::path::PathBuf>,
    ) -> Result<Self, ParamError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ParamError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut table = text.parse::<toml::Table>().map_err(|e| ParamError::Parse {
            origin: origin.clone(),
            message: one_line(&e.to_string()),
        })?;
        let dir = path.parent().unwrap_or(Path::new(""));
        let base = table.remove("base");
        let mut builder = match base {
            None => Self::from_table(table, &origin)?,
            Some(toml::Value::String(base)) => {
                let mut builder = if base == "builtin" {
                    Self::defaults()
                } else {
                    let base_path = dir.join(&base);
                    let key = base_path
                        .canonicalize()
                        .unwrap_or_else(|_| base_path.clone());
                    if within.contains(&key) {
                        return Err(ParamError::Parse {
                            origin,
                            message: format!(
                                "base = {base:?}: the base files form a cycle through {}",
                                base_path.display()
                            ),
                        });
                    }
                    within.push(key);
                    Self::from_file_within(&base_path, within)?
                };
                for (dotted, value) in Self::from_table(table, &origin)?.entries() {
                    builder.set(&dotted, relative_to(dir, &dotted, value), &origin)?;
                }
                return Ok(builder);
            }
            Some(other) => {
                return Err(ParamError::Parse {
                    origin,
                    message: format!(
                        "base = {other}: must be \"builtin\" or the path of a parameter file"
                    ),
                })
            }
        };
        for key in PATH_KEYS {
            if let Some(value) = builder.get(key).cloned() {
                builder.insert(key, relative_to(dir, key, value), &origin)?;
            }
        }
        Ok(builder)
    }

    /// Every key set, as (dotted key, value), section by section.
    fn entries(&self) -> Vec<(String, toml::Value)> {
        self.table
            .iter()
            .flat_map(|(section, body)| {
                body.as_table()
                    .into_iter()
                    .flatten()
                    .map(move |(key, value)| (format!("{section}.{key}"), value.clone()))
            })
            .collect()
    }

    /// The value of `dotted` in the table, if it is set.
    fn get(&self, dotted: &str) -> Option<&toml::Value> {
        let (section, key) = dotted.split_once('.')?;
        self.table.get(section)?.get(key)
    }

    /// A parameter table given as TOML text; `origin` names it in messages.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ParamError> {
        let table = text.parse::<toml::Table>().map_err(|e| ParamError::Parse {
            origin: origin.to_string(),
            message: one_line(&e.to_string()),
        })?;
        Self::from_table(table, origin)
    }

    /// A parsed parameter table, every key checked as it is set; `origin` names it.
    fn from_table(table: toml::Table, origin: &str) -> Result<Self, ParamError> {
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
            known: format!(
                "{}known keys: {}",
                super::keys::nearest(dotted)
                    .map(|k| format!("did you mean `{k}`? "))
                    .unwrap_or_default(),
                known_keys_near(dotted)
            ),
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
    pub fn origin_of(&self, dotted: &str) -> String {
        self.overridden
            .get(dotted)
            .cloned()
            .unwrap_or_else(|| self.origin.clone())
    }

    /// The value of `dotted` as written, for messages; `(missing)` when it is not set.
    pub fn value_of(&self, dotted: &str) -> String {
        let (section, key) = dotted.split_once('.').unwrap_or((dotted, ""));
        self.table
            .get(section)
            .and_then(|s| s.get(key))
            .map(|v| v.to_string())
            .unwrap_or_else(|| "(missing)".into())
    }

    /// Fills extension keys with their defaults, deserialises and checks every key.
    ///
    /// With a physical rail (`catenary.ei` and `catenary.k_support`) K_max and K_min are left
    /// out (`None`), the defaults' included: the model computes them ([`crate::model::build()`]),
    /// so a physical rail never runs with the defaults' stiffness.
    pub fn build(&self) -> Result<Params, ParamError> {
        let params = self.assemble()?;
        validate(&params).map_err(|fault| {
            // A relation broken by a key the user set against one they did not (a default, or
            // the base file's value) blames the user's key, naming where the other came from.
            let (key, reason) = match fault.other {
                Some((other, reverse))
                    if !self.overridden.contains_key(fault.key)
                        && self.overridden.contains_key(other) =>
                {
                    (
                        other,
                        format!("{reverse}, as {} sets it", self.origin_of(fault.key)),
                    )
                }
                // The check's own key is the user's: say where the other value came from.
                Some((other, _))
                    if self.overridden.contains_key(fault.key)
                        && !self.overridden.contains_key(other) =>
                {
                    (
                        fault.key,
                        format!("{}, as {} sets it", fault.reason, self.origin_of(other)),
                    )
                }
                _ => (fault.key, fault.reason),
            };
            ParamError::Invalid {
                origin: self.origin_of(key),
                key: key.to_string(),
                value: self.value_of(key),
                reason,
            }
        })?;
        Ok(params)
    }

    /// [`ParamsBuilder::build`] without the per-key checks ([`Params::check_keys`]): the table
    /// completed and deserialised. A sweep assembles instance 0 once and writes the other
    /// instances' values into it ([`super::fields`]).
    pub fn assemble(&self) -> Result<Params, ParamError> {
        let mut table = self.table.clone();
        // A physical rail's K_max and K_min are its FE model's: the defaults' are left out.
        let physical = self.physical_rail()?;
        let computed = |section: &str, name: &str| {
            physical && section == "catenary" && matches!(name, "k_max" | "k_min")
        };
        if physical {
            if let Some(body) = table.get_mut("catenary").and_then(|b| b.as_table_mut()) {
                for key in ["k_max", "k_min"] {
                    body.remove(key);
                }
            }
        }
        default_excitation_mass(&mut table);
        for k in super::keys::keys() {
            let Some(value) = &k.default else { continue };
            if computed(k.section, k.name) {
                continue;
            }
            let body = table
                .entry(k.section)
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .expect("sections are tables");
            if !body.contains_key(k.name) {
                if !k.extension {
                    return Err(ParamError::Invalid {
                        origin: self.origin.clone(),
                        key: k.dotted(),
                        value: "(missing)".into(),
                        reason: "this key is required (docs/model.md §10, the parameter file; \
                                 a file that starts with base = \"builtin\" gives only what \
                                 differs)"
                            .into(),
                    });
                }
                body.insert(k.name.to_string(), value.clone());
            }
        }
        let mut params: Params =
            toml::Value::Table(table)
                .try_into()
                .map_err(|e: toml::de::Error| ParamError::Parse {
                    origin: self.origin.clone(),
                    message: one_line(&e.to_string()),
                })?;
        let file = &params.catenary.profile_file;
        if !file.is_empty() {
            let read =
                HeightProfile::read(Path::new(file)).map_err(|fault| ParamError::Profile {
                    origin: self.origin_of("catenary.profile_file"),
                    fault: fault.to_string(),
                })?;
            params.catenary.profile_data = Some(read);
        }
        Ok(params)
    }

    /// Whether the built parameters depend on `dotted` through its own field only, so that
    /// another value of it can be written into [`Params`] directly ([`super::fields::set_field`])
    /// instead of being set here and built. Not for keys outside that typed table, nor for
    /// those [`ParamsBuilder::assemble`] reads to fill or blank others:
    /// `pantograph.m_frame` while `frame_excitation_mass` defaults to it, and the two rail
    /// descriptions (`catenary.k_max`/`k_min` unless the table has no `ei` or `k_support`;
    /// `catenary.ei`/`k_support` unless it has both).
    pub fn is_plain_key(&self, dotted: &str) -> bool {
        let given = |key: &str| self.value_of(key) != "(missing)";
        let (ei, k_support) = (given("catenary.ei"), given("catenary.k_support"));
        super::fields::is_typed_key(dotted)
            && match dotted {
                "pantograph.m_frame" => given("pantograph.frame_excitation_mass"),
                "catenary.k_max" | "catenary.k_min" => !ei && !k_support,
                "catenary.ei" | "catenary.k_support" => ei && k_support,
                _ => true,
            }
    }
}

impl ParamsBuilder {
    /// Whether `[catenary]` describes the rail physically. Both `ei` and `k_support` are needed,
    /// and then K_max and K_min may only come from the built-in defaults (which they replace): a
    /// user's file or override that gives both descriptions is an error.
    fn physical_rail(&self) -> Result<bool, ParamError> {
        let given = |key: &str| self.value_of(key) != "(missing)";
        let (ei, k_support) = (given("catenary.ei"), given("catenary.k_support"));
        if ei != k_support {
            let (key, other) = if ei {
                ("catenary.ei", "k_support")
            } else {
                ("catenary.k_support", "ei")
            };
            return Err(ParamError::Invalid {
                origin: self.origin_of(key),
                key: key.to_string(),
                value: self.value_of(key),
                reason: format!("a physical rail needs catenary.{other} too"),
            });
        }
        if !ei {
            return Ok(false);
        }
        for key in ["catenary.k_max", "catenary.k_min"] {
            if given(key) && self.origin_of(key) != DEFAULT_ORIGIN {
                return Err(ParamError::Invalid {
                    origin: self.origin_of(key),
                    key: key.to_string(),
                    value: self.value_of(key),
                    reason: "give either catenary.k_max/k_min or the physical rail (catenary.ei, k_support), not both".into(),
                });
            }
        }
        Ok(true)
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

/// The default of `dotted` from the key table, or a value of its type where it has none; `None`
/// for a key a file does not accept.
fn lookup_default(dotted: &str) -> Option<&'static toml::Value> {
    static NUMBER: toml::Value = toml::Value::Float(0.0);
    static COUNT: toml::Value = toml::Value::Integer(0);
    let key = super::keys::key(dotted)?;
    Some(match (&key.default, key.kind) {
        (Some(value), _) => value,
        (None, "integer") => &COUNT,
        (None, _) => &NUMBER,
    })
}

/// The keys of `dotted`'s section, or the sections where there is none of that name.
fn known_keys_near(dotted: &str) -> String {
    let section = dotted.split_once('.').map(|(s, _)| s).unwrap_or(dotted);
    let keys: Vec<String> = super::keys::keys()
        .iter()
        .filter(|k| k.section == section)
        .map(|k| k.dotted())
        .collect();
    if keys.is_empty() {
        format!("sections are [{}]", super::keys::sections().join("], ["))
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

/// The keys that hold a file path, resolved against the directory of the file that names them.
pub const PATH_KEYS: &[&str] = &["catenary.profile_file"];

/// `value` of `dotted` as set in a file in `dir`: a relative path of a [`PATH_KEYS`] key joined
/// onto `dir`; any other value as it is. (`--set` paths stay relative to the working directory.)
pub fn relative_to(dir: &Path, dotted: &str, value: toml::Value) -> toml::Value {
    match &value {
        toml::Value::String(s)
            if PATH_KEYS.contains(&dotted) && !s.is_empty() && Path::new(s).is_relative() =>
        {
            toml::Value::String(dir.join(s).display().to_string())
        }
        _ => value,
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
