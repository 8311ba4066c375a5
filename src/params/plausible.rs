//! The usual range of each physical key, in its unit: a value outside it is most often a unit
//! slip (millimetres written where metres are read) and is warned about, never refused (a range
//! here is what rigid catenaries and their collectors are, not a law of the model).
//!
//! The ranges span the straddle-monorail side rail and the metro overhead rail alike, with room
//! to spare; `pantosweep keys` prints each key's unit.

use super::Params;

/// A key's usual range, in its unit (the key table's, [`super::keys`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Usual {
    /// The dotted key.
    pub key: &'static str,
    pub min: f64,
    pub max: f64,
}

impl Usual {
    /// The key's unit, as `pantosweep keys` prints it.
    pub fn unit(&self) -> &'static str {
        super::keys::key(self.key).map_or("", |k| k.unit)
    }
}

const fn usual(key: &'static str, min: f64, max: f64) -> Usual {
    Usual { key, min, max }
}

/// The usual ranges. An array key's range holds for each of its entries; a key left out (or
/// infinite, as a rigid bracket) is not checked.
pub const USUAL: &[Usual] = &[
    usual("pantograph.m_head", 0.5, 50.0),
    usual("pantograph.m_frame", 0.5, 100.0),
    usual("pantograph.k_head", 100.0, 1e7),
    usual("pantograph.k_frame", 0.0, 1e7),
    usual("pantograph.c_head", 0.0, 1e4),
    usual("pantograph.c_frame", 0.0, 1e4),
    usual("pantograph.friction_frame", 0.0, 200.0),
    usual("pantograph.static_force", 10.0, 500.0),
    usual("pantograph.masses", 0.5, 100.0),
    usual("pantograph.stiffnesses", 100.0, 1e8),
    usual("pantograph.dampings", 0.0, 1e4),
    usual("catenary.k_max", 1e3, 1e8),
    usual("catenary.k_min", 1e3, 1e8),
    usual("catenary.span", 0.3, 30.0),
    usual("catenary.ei", 100.0, 1e8),
    usual("catenary.mass_per_m", 0.1, 100.0),
    usual("catenary.k_support", 1e3, 1e9),
    usual("catenary.m_support", 0.0, 200.0),
    usual("catenary.contact_stiffness", 1e3, 1e9),
    usual("catenary.c_support", 0.0, 1e5),
    usual("catenary.joint_mass", 0.0, 200.0),
    usual("catenary.joint_spacing", 0.0, 1000.0),
    usual("catenary.gravity", 0.0, 10.0),
    usual("catenary.wear_depth", 0.0, 0.01),
    usual("catenary.wear_wavelength", 0.01, 100.0),
    usual("catenary.bracket_height_std", 0.0, 0.02),
    usual("catenary.overlap_length", 0.0, 100.0),
    usual("catenary.overlap_rise", 0.0, 0.2),
    usual("catenary.overlap_ramp", 0.1, 30.0),
    usual("track.beam_length", 1.0, 100.0),
    usual("track.tolerance", 0.0, 0.02),
    usual("track.plate_length", 0.01, 5.0),
    usual("bogie.mass", 50.0, 50000.0),
    usual("simulation.speed_kmh", 0.0, 400.0),
    usual("simulation.dt", 1e-7, 1e-2),
    usual("simulation.duration", 0.01, 3600.0),
    usual("simulation.lowpass_hz", 0.0, 1000.0),
];

/// A value outside its usual range.
#[derive(Debug, Clone, PartialEq)]
pub struct Implausible {
    pub usual: Usual,
    /// The value (the first entry outside, for an array).
    pub value: f64,
    /// Whether the value was derived (K_max and K_min of a physical rail, from its FE model),
    /// not given.
    pub derived: bool,
}

impl std::fmt::Display for Implausible {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let u = &self.usual;
        let unit = u.unit();
        if self.derived {
            return write!(
                f,
                "{} = {} {unit}, from the FE model of the physical rail, is outside its usual \
                 range {} … {} {unit} (check the rail's keys: catenary.ei, k_support, span)",
                u.key, self.value, u.min, u.max
            );
        }
        write!(
            f,
            "{} = {} {unit} is outside its usual range {} … {} {unit} (the value is read in \
             {unit}: a unit slip?)",
            u.key, self.value, u.min, u.max
        )
    }
}

/// The values of `p` outside their [`USUAL`] range, in the table's order.
pub fn implausible(p: &Params) -> Vec<Implausible> {
    implausible_with(p, &[])
}

/// As [`implausible`], with `derived` values (dotted key, value) checked where `p` leaves the
/// key out (a physical rail's K_max and K_min, which its FE model gives).
pub fn implausible_with(p: &Params, derived: &[(&str, f64)]) -> Vec<Implausible> {
    let Ok(mut tree) = serde_json::to_value(p) else {
        return Vec::new();
    };
    let mut filled: Vec<&str> = Vec::new();
    for &(dotted, value) in derived {
        let Some((section, key)) = dotted.split_once('.') else {
            continue;
        };
        if let Some(table) = tree.get_mut(section).and_then(|t| t.as_object_mut()) {
            if table.get(key).is_none_or(|v| v.is_null()) {
                table.insert(key.to_string(), value.into());
                filled.push(dotted);
            }
        }
    }
    USUAL
        .iter()
        .filter_map(|u| {
            let (section, key) = u.key.split_once('.')?;
            let entries: Vec<f64> = match tree.get(section)?.get(key)? {
                serde_json::Value::Array(a) => a.iter().filter_map(|v| v.as_f64()).collect(),
                v => vec![v.as_f64()?],
            };
            entries
                .into_iter()
                .find(|v| v.is_finite() && !(u.min..=u.max).contains(v))
                .map(|value| Implausible {
                    usual: *u,
                    value,
                    derived: filled.contains(&u.key),
                })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_plausible_and_every_key_is_typed() {
        let p = crate::params::ParamsBuilder::defaults().build().unwrap();
        assert_eq!(implausible(&p), Vec::new());
        for u in USUAL {
            assert!(
                super::super::keys::key(u.key).is_some(),
                "{} is a key",
                u.key
            );
            assert!(
                !u.unit().is_empty() && u.unit() != "-",
                "{} has a unit",
                u.key
            );
            assert!(u.min < u.max, "{}", u.key);
        }
    }
}
