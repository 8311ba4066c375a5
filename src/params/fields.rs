//! The scalar keys of a parameter set as typed fields: [`set_field`] writes a value straight
//! into [`Params`] by its dotted key, the way [`super::ParamsBuilder`] would have deserialised
//! it, without the TOML table.
//!
//! This is what lets a sweep compute instance i's parameters from its index in well under a
//! microsecond (`crate::sweep::plan`): the builder's route (clone the table, insert, fill the
//! extension keys, deserialise) costs tens of microseconds. The builder stays the reference:
//! `tests/it/plan_lazy.rs` sets every key of this table both ways and compares the results, and a
//! plan takes this route only for keys [`super::ParamsBuilder::is_plain_key`] accepts.
//!
//! The `[frame]` keys and the chain's array-valued keys are not here; a sweep over them takes
//! the builder's route.

use super::{CollectorModel, Params, RailModel, StiffnessLaw};
use serde::de::IntoDeserializer;
use serde::Deserialize;

/// A scalar field of [`Params`], borrowed for writing.
enum FieldMut<'a> {
    /// A number (TOML float; an integer is taken as that float).
    Float(&'a mut f64),
    /// A number that may be absent (the physical and dynamic rail's keys).
    MaybeFloat(&'a mut Option<f64>),
    /// A count (TOML integer ≥ 0).
    Count(&'a mut u32),
    /// A count that may be absent.
    MaybeCount(&'a mut Option<u32>),
    /// `true` or `false`.
    Flag(&'a mut bool),
    /// `pantograph.model`.
    Collector(&'a mut CollectorModel),
    /// `catenary.model`.
    Rail(&'a mut RailModel),
    /// `catenary.profile`.
    Law(&'a mut StiffnessLaw),
    /// An array of numbers (`train.pantograph_offsets`).
    Floats(&'a mut Vec<f64>),
}

macro_rules! fields {
    ($p:ident, $dotted:ident; $($key:literal => $kind:ident($($path:ident).+)),* $(,)?) => {
        /// Every key [`set_field`] knows.
        pub const TYPED_KEYS: &[&str] = &[$($key),*];

        fn field_mut<'a>($p: &'a mut Params, $dotted: &str) -> Option<FieldMut<'a>> {
            Some(match $dotted {
                $($key => FieldMut::$kind(&mut $p.$($path).+),)*
                _ => return None,
            })
        }
    };
}

fields! { p, dotted;
    "pantograph.m_head" => Float(pantograph.m_head),
    "pantograph.k_head" => Float(pantograph.k_head),
    "pantograph.c_head" => Float(pantograph.c_head),
    "pantograph.m_frame" => Float(pantograph.m_frame),
    "pantograph.k_frame" => Float(pantograph.k_frame),
    "pantograph.c_frame" => Float(pantograph.c_frame),
    "pantograph.friction_frame" => Float(pantograph.friction_frame),
    "pantograph.friction_velocity" => Float(pantograph.friction_velocity),
    "pantograph.frame_excitation_mass" => Float(pantograph.frame_excitation_mass),
    "pantograph.static_force" => Float(pantograph.static_force),
    "pantograph.model" => Collector(pantograph.model),
    "catenary.k_max" => MaybeFloat(catenary.k_max),
    "catenary.k_min" => MaybeFloat(catenary.k_min),
    "catenary.span" => Float(catenary.span),
    "catenary.ei" => MaybeFloat(catenary.ei),
    "catenary.mass_per_m" => MaybeFloat(catenary.mass_per_m),
    "catenary.k_support" => MaybeFloat(catenary.k_support),
    "catenary.m_support" => MaybeFloat(catenary.m_support),
    "catenary.profile" => Law(catenary.profile),
    "catenary.model" => Rail(catenary.model),
    "catenary.spans" => MaybeCount(catenary.spans),
    "catenary.contact_stiffness" => MaybeFloat(catenary.contact_stiffness),
    "catenary.modes" => MaybeCount(catenary.modes),
    "catenary.c_support" => Float(catenary.c_support),
    "catenary.joint_mass" => Float(catenary.joint_mass),
    "catenary.joint_spacing" => Float(catenary.joint_spacing),
    "catenary.rayleigh_alpha" => Float(catenary.rayleigh_alpha),
    "catenary.rayleigh_beta" => Float(catenary.rayleigh_beta),
    "catenary.gravity" => Float(catenary.gravity),
    "catenary.elements_per_span" => Count(catenary.elements_per_span),
    "catenary.wear_depth" => Float(catenary.wear_depth),
    "catenary.wear_wavelength" => MaybeFloat(catenary.wear_wavelength),
    "catenary.bracket_height_std" => Float(catenary.bracket_height_std),
    "catenary.irregularity_seed" => Count(catenary.irregularity_seed),
    "catenary.sections" => Count(catenary.sections),
    "catenary.overlap_length" => MaybeFloat(catenary.overlap_length),
    "catenary.overlap_rise" => MaybeFloat(catenary.overlap_rise),
    "catenary.overlap_ramp" => MaybeFloat(catenary.overlap_ramp),
    "track.beam_length" => Float(track.beam_length),
    "track.tolerance" => Float(track.tolerance),
    "track.plate_length" => Float(track.plate_length),
    "bogie.mass" => Float(bogie.mass),
    "bogie.k_air_spring" => Float(bogie.k_air_spring),
    "bogie.k_oil_damper" => Float(bogie.k_oil_damper),
    "bogie.k_running_tyre" => Float(bogie.k_running_tyre),
    "bogie.k_guide_tyre" => Float(bogie.k_guide_tyre),
    "bogie.k_stabilizing_tyre" => Float(bogie.k_stabilizing_tyre),
    "bogie.c_air_spring" => Float(bogie.c_air_spring),
    "bogie.c_oil_damper" => Float(bogie.c_oil_damper),
    "bogie.c_running_tyre" => Float(bogie.c_running_tyre),
    "bogie.c_guide_tyre" => Float(bogie.c_guide_tyre),
    "bogie.c_stabilizing_tyre" => Float(bogie.c_stabilizing_tyre),
    "bogie.dynamic" => Flag(bogie.dynamic),
    "simulation.speed_kmh" => Float(simulation.speed_kmh),
    "simulation.dt" => Float(simulation.dt),
    "simulation.duration" => Float(simulation.duration),
    "simulation.skip" => Float(simulation.skip),
    "simulation.full_base_excitation" => Flag(simulation.full_base_excitation),
    "simulation.spectrum_max_hz" => Float(simulation.spectrum_max_hz),
    "simulation.lowpass_hz" => Float(simulation.lowpass_hz),
    "simulation.lowpass_order" => Count(simulation.lowpass_order),
    "simulation.skip_spans" => Count(simulation.skip_spans),
    "simulation.end_skip_spans" => Count(simulation.end_skip_spans),
    "train.pantograph_offsets" => Floats(train.pantograph_offsets),
}

/// Whether [`set_field`] knows `dotted`.
pub fn is_typed_key(dotted: &str) -> bool {
    TYPED_KEYS.contains(&dotted)
}

/// Writes `value` into the field `dotted` of `p`, converted as deserialising the builder's table
/// would (an integer for a number is that number). `false`, with `p` unchanged, where the key is
/// not in the table or the value does not fit the field (a negative count, an unknown option):
/// the builder's route then gives the message.
pub fn set_field(p: &mut Params, dotted: &str, value: &toml::Value) -> bool {
    use toml::Value as V;
    let Some(field) = field_mut(p, dotted) else {
        return false;
    };
    let number = match value {
        V::Float(f) => Some(*f),
        V::Integer(i) => Some(*i as f64),
        _ => None,
    };
    let count = match value {
        V::Integer(i) => u32::try_from(*i).ok(),
        _ => None,
    };
    match (field, number, count, value) {
        (FieldMut::Float(f), Some(x), _, _) => *f = x,
        (FieldMut::MaybeFloat(f), Some(x), _, _) => *f = Some(x),
        (FieldMut::Count(c), _, Some(n), _) => *c = n,
        (FieldMut::MaybeCount(c), _, Some(n), _) => *c = Some(n),
        (FieldMut::Flag(b), _, _, V::Boolean(v)) => *b = *v,
        (FieldMut::Collector(m), _, _, V::String(s)) => return option(m, s),
        (FieldMut::Rail(m), _, _, V::String(s)) => return option(m, s),
        (FieldMut::Law(m), _, _, V::String(s)) => return option(m, s),
        (FieldMut::Floats(f), _, _, V::Array(items)) => {
            let numbers: Option<Vec<f64>> = items
                .iter()
                .map(|i| match i {
                    V::Float(x) => Some(*x),
                    V::Integer(n) => Some(*n as f64),
                    _ => None,
                })
                .collect();
            match numbers {
                Some(numbers) => *f = numbers,
                None => return false,
            }
        }
        _ => return false,
    }
    true
}

/// Sets `field` to the option named `name` (its serde name), if there is one.
fn option<'de, T: Deserialize<'de>>(field: &mut T, name: &'de str) -> bool {
    let parsed: Result<T, serde::de::value::Error> = T::deserialize(name.into_deserializer());
    match parsed {
        Ok(v) => {
            *field = v;
            true
        }
        Err(_) => false,
    }
}
