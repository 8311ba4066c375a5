//! Per-key checks of a parameter set: ranges, and the relations between keys that need no model.

use super::{FrameParams, Params, StiffnessLaw};

/// The first fault [`validate`] finds.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Fault {
    /// The dotted key blamed, and why.
    pub key: &'static str,
    pub reason: String,
    /// For a relation between two keys, the other key and the same fault said of it: a message
    /// blames it instead where the user set it and not `key` (a default they never wrote).
    pub other: Option<(&'static str, String)>,
}

impl From<(&'static str, String)> for Fault {
    fn from((key, reason): (&'static str, String)) -> Self {
        Fault {
            key,
            reason,
            other: None,
        }
    }
}

/// A relation between `key` and `other` broken: `reason` said of `key`, `reverse` of `other`.
fn relation(key: &'static str, reason: String, other: &'static str, reverse: String) -> Fault {
    Fault {
        key,
        reason,
        other: Some((other, reverse)),
    }
}

/// Physical validity of each key; returns the first fault.
pub(super) fn validate(p: &Params) -> Result<(), Fault> {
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
    // A physical rail's K_max and K_min are the model's to compute (absent here).
    if c.rail().is_none() {
        let given = |key: &'static str, v: Option<f64>| {
            v.ok_or_else(|| {
                (
                    key,
                    "is required unless the rail is given physically (catenary.ei and k_support)"
                        .to_string(),
                )
            })
        };
        let k_min = given("catenary.k_min", c.k_min)?;
        let k_max = given("catenary.k_max", c.k_max)?;
        positive("catenary.k_min", k_min)?;
        positive("catenary.k_max", k_max)?;
        if k_max < k_min {
            return Err(relation(
                "catenary.k_max",
                format!("must be ≥ catenary.k_min = {k_min}"),
                "catenary.k_min",
                format!("must be ≤ catenary.k_max = {k_max}"),
            ));
        }
    }
    positive("catenary.span", c.span)?;
    if c.spans == Some(0) {
        return Err(("catenary.spans", "the line has at least 1 span".to_string()).into());
    }
    if c.profile == StiffnessLaw::Fem && c.rail().is_none() {
        return Err((
            "catenary.profile",
            "\"fem\" needs the physical rail: give catenary.ei and catenary.k_support".to_string(),
        )
            .into());
    }
    check_face(c)?;
    let t = &p.track;
    positive("track.beam_length", t.beam_length)?;
    non_negative("track.tolerance", t.tolerance)?;
    positive("track.plate_length", t.plate_length)?;
    if t.plate_length >= t.beam_length {
        return Err(relation(
            "track.plate_length",
            format!("must be shorter than track.beam_length = {}", t.beam_length),
            "track.beam_length",
            format!(
                "must be longer than track.plate_length = {}",
                t.plate_length
            ),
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
        return Err(relation(
            "simulation.skip",
            format!("must be shorter than simulation.duration = {}", s.duration),
            "simulation.duration",
            format!("must be longer than simulation.skip = {}", s.skip),
        ));
    }
    if s.steps() > u32::MAX as u64 {
        return Err(("simulation.duration", "more than 2³² steps".to_string()).into());
    }
    positive("simulation.spectrum_max_hz", s.spectrum_max_hz)?;
    check_sections(p)?;
    check_train(p)?;
    check_frame(&p.frame)
}

/// The train's collectors: 1 to [`super::MAX_COLLECTORS`] offsets, sorted, the first 0, all
/// on the line; more than one only on the dynamic rail, where they interact through it.
fn check_train(p: &Params) -> Result<(), Fault> {
    const KEY: &str = "train.pantograph_offsets";
    let offsets = &p.train.pantograph_offsets;
    let fault = |reason: String| Err(Fault::from((KEY, reason)));
    if offsets.is_empty() || offsets.len() > super::MAX_COLLECTORS {
        return fault(format!(
            "a train carries 1 to {} collectors, not {}",
            super::MAX_COLLECTORS,
            offsets.len()
        ));
    }
    if let Some(bad) = offsets.iter().find(|d| !(d.is_finite() && **d >= 0.0)) {
        return fault(format!(
            "offsets are distances behind the leading collector, finite and ≥ 0 m, not {bad}"
        ));
    }
    if offsets[0] != 0.0 {
        return fault(format!(
            "the first offset is the leading collector's own, 0 m, not {}",
            offsets[0]
        ));
    }
    if let Some(w) = offsets.windows(2).find(|w| w[1] <= w[0]) {
        return fault(format!(
            "offsets must increase from the leading collector back: {} is not behind {}",
            w[1], w[0]
        ));
    }
    if offsets.len() > 1 && p.catenary.model != super::RailModel::Dynamic {
        return Err(relation(
            KEY,
            "several collectors need catenary.model = \"dynamic\", where they interact through \
             the rail's modes (on the stiffness rail K(x) they would not: run each alone), not \
             \"stiffness\""
                .into(),
            "catenary.model",
            format!(
                "must be \"dynamic\" for the {} collectors of train.pantograph_offsets",
                offsets.len()
            ),
        ));
    }
    if let Some(line) = p.catenary.line_length() {
        if p.train.length() >= line {
            return fault(format!(
                "the train ({} m from first to last collector) must be shorter than the \
                 {line} m line (catenary.spans × catenary.span)",
                p.train.length()
            ));
        }
    }
    if offsets.len() > 1 && p.catenary.sections > 1 {
        return Err(relation(
            KEY,
            format!(
                "several collectors on a line of several sections (catenary.sections = {}) are \
                 not modelled yet: one collector runs through overlaps, not the {} of this train",
                p.catenary.sections,
                offsets.len()
            ),
            "catenary.sections",
            format!(
                "must be 1 for the {} collectors of train.pantograph_offsets (a train runs on \
                 one section)",
                offsets.len()
            ),
        ));
    }
    Ok(())
}

/// The most sections a line has.
pub const MAX_SECTIONS: u32 = 1000;

/// The line's sections and their overlaps (docs/line-models.md §5.6): 1 ≤ S ≤ [`MAX_SECTIONS`]
/// and the overlap keys only with S > 1; with S > 1 the
/// dynamic rail, the three overlap keys, a ramp within a span, and overlaps that leave each
/// section's middle under one rail, and sections of at least 3 spans.
fn check_sections(p: &Params) -> Result<(), Fault> {
    let c = &p.catenary;
    if c.sections == 0 {
        return Err(("catenary.sections", "a line has at least 1 section".into()).into());
    }
    if c.sections > MAX_SECTIONS {
        return Err((
            "catenary.sections",
            format!("a line has at most {MAX_SECTIONS} sections"),
        )
            .into());
    }
    if c.sections == 1 {
        let given = [
            ("catenary.overlap_length", c.overlap_length),
            ("catenary.overlap_rise", c.overlap_rise),
            ("catenary.overlap_ramp", c.overlap_ramp),
        ];
        if let Some((key, _)) = given.iter().find(|(_, v)| v.is_some()) {
            return Err(relation(
                key,
                "shapes the overlaps between sections: it needs catenary.sections > 1".into(),
                "catenary.sections",
                format!("must be more than 1 for {key}"),
            ));
        }
        return Ok(());
    }
    if c.model != super::RailModel::Dynamic {
        return Err(relation(
            "catenary.sections",
            format!(
                "{} sections need catenary.model = \"dynamic\" (each section is its own rail)",
                c.sections
            ),
            "catenary.model",
            format!("must be \"dynamic\" for catenary.sections = {}", c.sections),
        ));
    }
    let given = |key: &'static str, v: Option<f64>| {
        v.ok_or_else(|| {
            Fault::from((
                key,
                format!("is required with catenary.sections = {}", c.sections),
            ))
        })
    };
    let length = given("catenary.overlap_length", c.overlap_length)?;
    let rise = given("catenary.overlap_rise", c.overlap_rise)?;
    let ramp = given("catenary.overlap_ramp", c.overlap_ramp)?;
    if !(length.is_finite() && length >= 0.0) {
        return Err((
            "catenary.overlap_length",
            "must be a finite length ≥ 0 m".into(),
        )
            .into());
    }
    if !(rise.is_finite() && rise >= 0.0) {
        return Err((
            "catenary.overlap_rise",
            "must be a finite height ≥ 0 m".into(),
        )
            .into());
    }
    if !(ramp.is_finite() && ramp > 0.0 && ramp <= c.span) {
        return Err(relation(
            "catenary.overlap_ramp",
            format!(
                "must be a finite length > 0 m and at most a span (catenary.span = {} m)",
                c.span
            ),
            "catenary.span",
            format!("must be at least catenary.overlap_ramp = {ramp} m"),
        ));
    }
    let Some(n) = c.spans else {
        return Ok(()); // the dynamic rail's own check names catenary.spans
    };
    if n < 3 {
        return Err(relation(
            "catenary.spans",
            format!(
                "a section of several needs at least 3 spans (the head's static height is set \
                 over one section less its end spans), not {n}"
            ),
            "catenary.sections",
            format!("needs sections of at least 3 spans (catenary.spans = {n})"),
        ));
    }
    let section = n as f64 * c.span;
    let extent = c.overlap_extent();
    if 2.0 * extent >= section {
        return Err(relation(
            "catenary.overlap_length",
            format!(
                "an overlap (overlap_length + 2 overlap_ramp = {extent} m) must take less \
                 than half a section ({n} spans of {} m: {} m), so that no point of the line \
                 is under three rails",
                c.span,
                0.5 * section
            ),
            "catenary.spans",
            format!("a section must be at least twice its overlaps ({extent} m) long"),
        ));
    }
    Ok(())
}

/// The contact face's irregularity (docs/model.md §7): the wear, the bracket heights, and a
/// profile file that was read ([`super::ParamsBuilder::build`] reads it).
fn check_face(c: &super::CatenaryParams) -> Result<(), (&'static str, String)> {
    if !(c.wear_depth.is_finite() && c.wear_depth >= 0.0) {
        return Err((
            "catenary.wear_depth",
            "must be a finite depth ≥ 0 m (0: no wear)".into(),
        ));
    }
    match c.wear_wavelength {
        Some(w) if !(w.is_finite() && w > 0.0) => {
            return Err((
                "catenary.wear_wavelength",
                "must be a finite wavelength > 0 m".into(),
            ))
        }
        // Blamed on the depth, the key the user set (the wavelength has no default to blame).
        None if c.wear_depth > 0.0 => {
            return Err((
                "catenary.wear_depth",
                "needs catenary.wear_wavelength too (the wave's length, m)".into(),
            ))
        }
        _ => {}
    }
    if !(c.bracket_height_std.is_finite() && c.bracket_height_std >= 0.0) {
        return Err((
            "catenary.bracket_height_std",
            "must be a finite standard deviation ≥ 0 m (0: brackets at design height)".into(),
        ));
    }
    if !c.profile_file.is_empty() && c.profile_data.is_none() {
        return Err((
            "catenary.profile_file",
            "was not read (build the parameter set with ParamsBuilder::build)".into(),
        ));
    }
    Ok(())
}

/// The `[frame]` keys one by one: lengths, masses, damping, branches and the working range.
/// Whether the linkage closes over that range and can be calibrated is the model's check
/// ([`crate::model::build()`]).
fn check_frame(f: &FrameParams) -> Result<(), Fault> {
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
        return Err(("frame.branch_rod", "must be +1 or -1".to_string()).into());
    }
    if f.branch_seat.abs() != 1 {
        return Err(("frame.branch_seat", "must be +1 or -1".to_string()).into());
    }
    if f.alpha_min >= f.working_angle {
        return Err(relation(
            "frame.alpha_min",
            format!("must be below frame.working_angle = {}", f.working_angle),
            "frame.working_angle",
            format!("must be above frame.alpha_min = {}", f.alpha_min),
        ));
    }
    if f.alpha_max <= f.working_angle {
        return Err(relation(
            "frame.alpha_max",
            format!("must be above frame.working_angle = {}", f.working_angle),
            "frame.working_angle",
            format!("must be below frame.alpha_max = {}", f.alpha_max),
        ));
    }
    Ok(())
}
