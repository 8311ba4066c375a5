//! `keys`: every key a parameter file accepts, with its unit, default and meaning, read from the
//! key table ([`pantosweep::params::keys`]).

use anyhow::Result;
use clap::builder::PossibleValuesParser;
use clap::Args;
use pantosweep::params::keys::{keys, sections, Key};

#[derive(Args)]
pub struct KeysArgs {
    /// Only the keys of this section (e.g. `catenary`).
    #[arg(value_name = "SECTION", value_parser = PossibleValuesParser::new(sections()))]
    section: Option<String>,
    /// One JSON array of objects (section, name, unit, kind, default, extension, doc).
    #[arg(long)]
    json: bool,
}

/// Prints the table: per section, one line per key (`key  default  unit  meaning`, extension
/// keys marked `*`), or with `--json` one array.
pub fn keys_command(args: KeysArgs) -> Result<()> {
    let chosen: Vec<&Key> = keys()
        .iter()
        .filter(|k| args.section.as_deref().is_none_or(|s| s == k.section))
        .collect();
    if args.json {
        super::print_out(&format!("{}\n", serde_json::to_string_pretty(&chosen)?))?;
        return Ok(());
    }
    let default_text = |k: &Key| match &k.default {
        Some(v) => v.to_string(),
        None => "(none)".to_string(),
    };
    let name_width = chosen.iter().map(|k| k.name.len()).max().unwrap_or(0);
    let default_width = chosen
        .iter()
        .map(|k| default_text(k).chars().count().min(20))
        .max()
        .unwrap_or(0);
    let unit_width = chosen
        .iter()
        .map(|k| k.unit.chars().count())
        .max()
        .unwrap_or(0);
    let mut text = String::new();
    let mut section = "";
    for k in &chosen {
        if k.section != section {
            if !section.is_empty() {
                text.push('\n');
            }
            section = k.section;
            text.push_str(&format!("[{section}]\n"));
        }
        let mark = if k.extension { '*' } else { ' ' };
        let default = default_text(k);
        let unit_pad = unit_width - k.unit.chars().count();
        let default_pad = default_width.saturating_sub(default.chars().count());
        text.push_str(&format!(
            "{mark} {:name_width$}  {default}{:default_pad$}  {}{:unit_pad$}  {}\n",
            k.name, "", k.unit, "", k.doc
        ));
    }
    text.push_str(
        "\n* an extension key: a file may leave it out (it then takes the default shown).\n",
    );
    super::print_out(&text)?;
    Ok(())
}
