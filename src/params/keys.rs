//! The key table: every key a parameter file accepts, with its unit, default and meaning.
//!
//! The table is read from the annotated default collector, `sweeps/collector.toml`, so that the
//! file users copy and the table the program answers with are one text. Each key's line there is
//!
//! ```text
//! key = default            # UNIT   meaning
//! ```
//!
//! where `UNIT` is one word (`-` for a number without unit, a flag or an option), and a meaning
//! that begins with `extension` marks a key a file may leave out. A key with no default (the
//! physical rail's and the dynamic rail's keys, which switch a model on when given) is written
//! as a comment, `# key = none   # UNIT   meaning`, so that TOML does not read it. A comment line
//! indented under a key's comment continues its meaning. Every key of `[frame]` is an extension
//! key (the section is needed by the nonlinear model only).
//!
//! `pantosweep keys` prints this table; the builder's required-key check, type lookup and
//! unknown-key message read it ([`super::ParamsBuilder`]).

use super::DEFAULT_COLLECTOR_TOML;
use std::collections::HashMap;
use std::sync::OnceLock;

/// One key of the parameter file.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Key {
    /// The section, e.g. `catenary`.
    pub section: &'static str,
    /// The key inside its section, e.g. `k_max`.
    pub name: &'static str,
    /// The unit, in SI (`-`: a number without unit, a flag or an option).
    pub unit: &'static str,
    /// What the value is: `number`, `integer`, `true or false`, `string`, `array`.
    pub kind: &'static str,
    /// The shipped default; `None` where the key has none (giving it switches a model on).
    pub default: Option<toml::Value>,
    /// Whether a file may leave the key out (it then takes the default, the paper's behaviour).
    pub extension: bool,
    /// What the key means, as the shipped file's comment says it.
    pub doc: String,
}

impl Key {
    /// `section.name`, as `--set` and sweep axes write it.
    pub fn dotted(&self) -> String {
        format!("{}.{}", self.section, self.name)
    }
}

/// Every key, in the shipped file's order.
pub fn keys() -> &'static [Key] {
    static KEYS: OnceLock<Vec<Key>> = OnceLock::new();
    KEYS.get_or_init(|| {
        parse_key_table(DEFAULT_COLLECTOR_TOML).expect("sweeps/collector.toml's key lines parse")
    })
}

/// The key `dotted` (`section.name`), if a file accepts it.
pub fn key(dotted: &str) -> Option<&'static Key> {
    static INDEX: OnceLock<HashMap<String, usize>> = OnceLock::new();
    let index = INDEX.get_or_init(|| {
        keys()
            .iter()
            .enumerate()
            .map(|(i, k)| (k.dotted(), i))
            .collect()
    });
    index.get(dotted).map(|&i| &keys()[i])
}

/// The key nearest to `dotted` by edit distance (a typo of a key: at most 2 edits, and fewer
/// than half its length), if there is one.
pub fn nearest(dotted: &str) -> Option<String> {
    keys()
        .iter()
        .map(|k| {
            let name = k.dotted();
            (edit_distance(dotted, &name), name)
        })
        .filter(|(d, name)| *d <= 2 && 2 * d < name.chars().count())
        .min_by_key(|(d, _)| *d)
        .map(|(_, name)| name)
}

/// Levenshtein distance between `a` and `b`, in characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let above = row[j + 1];
            row[j + 1] = (above + 1)
                .min(row[j] + 1)
                .min(diagonal + usize::from(ca != cb));
            diagonal = above;
        }
    }
    row[b.len()]
}

/// The sections, in file order.
pub fn sections() -> Vec<&'static str> {
    let mut out: Vec<&'static str> = Vec::new();
    for k in keys() {
        if out.last() != Some(&k.section) {
            out.push(k.section);
        }
    }
    out
}

/// Reads the key table out of an annotated parameter file (the format of the module docs).
/// `Err` names the line that does not follow it.
pub fn parse_key_table(text: &'static str) -> Result<Vec<Key>, String> {
    let defaults: toml::Table = text.parse().map_err(|e| format!("not TOML: {e}"))?;
    let mut section: Option<&'static str> = None;
    let mut out: Vec<Key> = Vec::new();
    // Whether the previous line was a key's (a continuation may follow it).
    let mut in_key = false;
    for (number, line) in text.lines().enumerate() {
        let at = |why: &str| format!("line {}: {why}: {line}", number + 1);
        let trimmed = line.trim();
        if let Some(name) = trimmed.strip_prefix('[') {
            let name = name
                .strip_suffix(']')
                .ok_or_else(|| at("a section header"))?;
            section = Some(name.trim());
            in_key = false;
            continue;
        }
        let (code, comment) = match trimmed.find('#') {
            Some(i) => (trimmed[..i].trim(), Some(trimmed[i + 1..].trim())),
            None => (trimmed, None),
        };
        // `# key = none   # UNIT meaning`: a key without a default.
        let undefaulted = comment
            .filter(|_| code.is_empty())
            .and_then(|c| c.split_once('#'))
            .and_then(|(decl, doc)| {
                let (name, value) = decl.split_once('=')?;
                (value.trim() == "none" && is_identifier(name.trim()))
                    .then(|| (name.trim(), doc.trim()))
            });
        let (name, doc, has_default) = if let Some((name, doc)) = undefaulted {
            (name, doc, false)
        } else if let Some((name, _)) = code.split_once('=') {
            let doc = comment.ok_or_else(|| at("a key without its `# UNIT meaning` comment"))?;
            (name.trim(), doc, true)
        } else {
            // A comment indented under a key's comment continues its meaning.
            let continues = code.is_empty() && line.starts_with(char::is_whitespace);
            match (comment, out.last_mut()) {
                (Some(more), Some(last)) if in_key && continues => {
                    last.doc.push(' ');
                    last.doc.push_str(more);
                }
                _ => in_key = false,
            }
            continue;
        };
        let section = section.ok_or_else(|| at("a key before the first section"))?;
        let (unit, meaning) = doc
            .split_once(char::is_whitespace)
            .map(|(u, m)| (u, m.trim()))
            .unwrap_or((doc, ""));
        if unit.is_empty() || unit.starts_with("extension") || meaning.is_empty() {
            return Err(at("the comment must start with the unit, then the meaning"));
        }
        let default = if has_default {
            let value = defaults
                .get(section)
                .and_then(|s| s.get(name))
                .ok_or_else(|| at("a key TOML does not read"))?;
            Some(value.clone())
        } else {
            None
        };
        let kind = match (&default, unit) {
            (Some(v), _) => kind_of(v),
            (None, "-") => "integer",
            (None, _) => "number",
        };
        out.push(Key {
            section,
            name,
            unit,
            kind,
            extension: meaning.starts_with("extension") || section == "frame",
            default,
            doc: meaning.to_string(),
        });
        in_key = true;
    }
    Ok(out)
}

fn is_identifier(s: &str) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
}

fn kind_of(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::Float(_) => "number",
        toml::Value::Integer(_) => "integer",
        toml::Value::Boolean(_) => "true or false",
        toml::Value::String(_) => "string",
        _ => "array",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_line_gives_its_unit_default_and_meaning() {
        let text = "[a]\nx = 1.5   # N/m  the spring\n          #      of the head\n\
                    # y = none  # kg   extension: a mass\nz = \"p\"  # -  extension: an option\n";
        let keys = parse_key_table(text).unwrap();
        assert_eq!(keys.len(), 3);
        assert_eq!(keys[0].dotted(), "a.x");
        assert_eq!(keys[0].unit, "N/m");
        assert_eq!(keys[0].default, Some(toml::Value::Float(1.5)));
        assert_eq!(keys[0].doc, "the spring of the head");
        assert!(!keys[0].extension);
        assert_eq!(
            (keys[1].name, keys[1].unit, keys[1].kind),
            ("y", "kg", "number")
        );
        assert_eq!(keys[1].default, None);
        assert!(keys[1].extension);
        assert_eq!(keys[2].kind, "string");
    }

    #[test]
    fn a_typo_finds_its_key_and_a_stranger_finds_none() {
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("", "ab"), 2);
        assert_eq!(
            nearest("catenary.k_supprt").as_deref(),
            Some("catenary.k_support")
        );
        assert_eq!(nearest("bogie.mas").as_deref(), Some("bogie.mass"));
        assert_eq!(nearest("catenary.stiffness"), None);
    }

    #[test]
    fn a_key_without_a_unit_is_refused_with_its_line() {
        let err = parse_key_table("[a]\nx = 1   # extension: no unit\n").unwrap_err();
        assert!(err.starts_with("line 2:"), "{err}");
        let err = parse_key_table("[a]\nx = 1\n").unwrap_err();
        assert!(err.contains("without its"), "{err}");
    }
}
