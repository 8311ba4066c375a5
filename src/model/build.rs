//! Building the model from a parameter set: what the values imply, computed once and checked
//! before anything runs.
//!
//! [`crate::params`] checks each key on its own. What the keys mean together is the model's
//! business, and [`build()`] works it out:
//!
//! - a physical rail (`catenary.ei`, `catenary.k_support`) gets its finite-element K_max and K_min
//!   ([`RailBank::stiffness`]), which its stiffness law takes (the parameter set gives none);
//! - a dynamic rail is assembled and reduced to its modes ([`RailBank::dynamic`]), its default
//!   mode count put in place;
//! - Δt must be below the explicit scheme's stability limit ([`stability_limit`]);
//! - the frame linkage must close without a toggle over its working range, z_G' must keep its
//!   sign there, and the spring preload must be calibratable ([`FrameParams::validate`],
//!   [`FrameParams::calibrate_preload`]).
//!
//! What it gives is a [`BuiltModel`], what the engines run. A fault is a [`ModelError`] naming
//! the key, its value and the reason; [`validated`] parses a [`ParamsBuilder`] and builds in one
//! step, and reports a fault as a [`ParamError`] with the file (or `--set`, or sweep line) the
//! key came from, as every command does before it runs.

use super::catenary::{Catenary, RailStiffness};
use super::chain::{ChainError, ChainSpec};
use super::frame::{FrameError, FrameParams, DEFAULT_STATIC_FORCE};
use super::kind::StepperKind;
use super::pantograph::LinearPantograph;
use super::rail_dynamic::{key_of, DynamicRail, DynamicRailError, DynamicRailSpec};
use super::rail_fem::{FemError, RailSpec};
use super::rails::RailBank;
use super::track::Bogie;
use crate::error::ParamError;
use crate::params::{CollectorModel, RailModel};
use crate::params::{Params, ParamsBuilder};
use crate::stats::lowpass::{Butterworth, FilterError};
use crate::stats::window::{span_window, WindowError, WindowSpec};
use std::fmt;
use std::sync::Arc;

/// A parameter set built into the model that the engines run: its kind, its rail law K(x), a
/// physical rail's FE stiffness, a dynamic rail's reduction and the explicit scheme's stability
/// limit, computed once and checked ([`build()`]).
///
/// It reads as its parameter set (`Deref<Target = Params>`), which it holds immutably: a value
/// changed after the build would leave what was derived from it stale, so a changed set is
/// built again ([`build_in`], through the same [`RailBank`] to share its rails).
#[derive(Debug, Clone)]
pub struct BuiltModel {
    params: Params,
    kind: StepperKind,
    catenary: Catenary,
    rail: Option<RailStiffness>,
    dynamic_rail: Option<Arc<DynamicRail>>,
    stability_limit: f64,
}

impl std::ops::Deref for BuiltModel {
    type Target = Params;
    fn deref(&self) -> &Params {
        &self.params
    }
}

/// Two models are equal when their parameter sets are: everything else is derived from them
/// (two builds of one set hold equal rails, perhaps not the same shared one).
impl PartialEq for BuiltModel {
    fn eq(&self, other: &Self) -> bool {
        self.params == other.params
    }
}

impl BuiltModel {
    /// The parameter set the engines run, a dynamic rail's default mode count in place (a
    /// physical rail's K_max and K_min are the stiffness law's: [`BuiltModel::catenary`]).
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The parameter set, for a caller that changes it and builds again.
    pub fn into_params(self) -> Params {
        self.params
    }

    /// The stepper that runs it with the linear model.
    pub fn kind(&self) -> StepperKind {
        self.kind
    }

    /// The rail's stiffness law K(x).
    pub fn catenary(&self) -> &Catenary {
        &self.catenary
    }

    /// The FE stiffness of the physical rail, when there is one.
    pub fn rail_stiffness(&self) -> Option<&RailStiffness> {
        self.rail.as_ref()
    }

    /// The dynamic rail reduced to its modes (`catenary.model = "dynamic"`), shared with the
    /// other models built on it through the same [`RailBank`].
    pub fn dynamic_rail(&self) -> Option<&Arc<DynamicRail>> {
        self.dynamic_rail.as_ref()
    }

    /// Δt_max of the explicit scheme, s ([`stability_limit`]).
    pub fn stability_limit(&self) -> f64 {
        self.stability_limit
    }

    /// The model of this parameter set with `change` made to it, built again ([`build_in`])
    /// on this model's rails where the change leaves them alone (a speed, a tolerance), so
    /// that no rail is computed twice. What the first build put in place (a default mode
    /// count) is kept as it was.
    pub fn rebuilt(&self, change: impl FnOnce(&mut Params)) -> Result<BuiltModel, ModelError> {
        let bank = RailBank::new();
        bank.keep(self);
        let mut p = self.params.clone();
        change(&mut p);
        build_in(&p, &bank)
    }

    /// The collector's modes in contact, Hz ([`super::modes::collector_modes_hz`] against the
    /// rail's K0).
    pub fn modes_hz(&self) -> Vec<f64> {
        super::modes::collector_modes_hz(&self.params, self.catenary.k0)
    }
}

/// What the model rejects in a parameter set: each names the key to change, its value and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// Δt (s) above the explicit scheme's stability limit `limit` (s).
    Unstable { dt: f64, limit: f64 },
    /// The physical rail's FE model rejects `key` = `value`.
    Rail {
        key: String,
        value: f64,
        fault: FemError,
    },
    /// The frame linkage fails in the part of the working range that `key` (an angle, rad) bounds.
    Linkage {
        key: &'static str,
        value: f64,
        fault: FrameError,
    },
    /// The spring preload cannot be calibrated with the spring eye P at `eye` ([s, n], m).
    Preload { eye: [f64; 2], fault: FrameError },
    /// An extension's key (the chain, the dynamic rail, the statistics window, the low-pass)
    /// that the model rejects: `value` as the model saw it.
    Invalid {
        key: String,
        value: String,
        reason: String,
    },
}

impl ModelError {
    pub(crate) fn invalid(
        key: impl Into<String>,
        value: impl ToString,
        reason: impl Into<String>,
    ) -> Self {
        ModelError::Invalid {
            key: key.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

impl From<ChainError> for ModelError {
    fn from(e: ChainError) -> Self {
        let ChainError::Invalid { key, value, reason } = e;
        ModelError::invalid(key, value, reason)
    }
}

impl From<WindowError> for ModelError {
    fn from(e: WindowError) -> Self {
        match e {
            WindowError::Invalid { key, value, reason } => ModelError::invalid(key, value, reason),
            WindowError::Empty { key, value, reason } => ModelError::invalid(
                key,
                value,
                format!("the statistics window holds no step: {reason}"),
            ),
        }
    }
}

impl From<FilterError> for ModelError {
    fn from(e: FilterError) -> Self {
        let FilterError::Invalid { key, value, reason } = e;
        ModelError::invalid(key, value, reason)
    }
}

impl ModelError {
    /// The dotted key to change.
    pub fn key(&self) -> &str {
        match self {
            ModelError::Unstable { .. } => "simulation.dt",
            ModelError::Rail { key, .. } => key,
            ModelError::Linkage { key, .. } => key,
            ModelError::Preload { .. } => "frame.spring_eye",
            ModelError::Invalid { key, .. } => key,
        }
    }

    /// The key's value, as the model saw it.
    pub fn value(&self) -> String {
        match self {
            ModelError::Unstable { dt, .. } => dt.to_string(),
            ModelError::Rail { value, .. } | ModelError::Linkage { value, .. } => value.to_string(),
            ModelError::Preload { eye, .. } => format!("[{}, {}]", eye[0], eye[1]),
            ModelError::Invalid { value, .. } => value.clone(),
        }
    }

    /// Why the model rejects it.
    pub fn reason(&self) -> String {
        match self {
            ModelError::Unstable { limit, .. } => format!(
                "exceeds the explicit scheme's stability limit Δt_max = {limit:.6e} s \
                 (see model::build::stability_limit)"
            ),
            ModelError::Rail { fault, .. } => fault.to_string(),
            ModelError::Linkage { fault, .. } => format!("the frame linkage: {fault}"),
            ModelError::Preload { fault, .. } => {
                format!("the spring preload cannot be calibrated: {fault}")
            }
            ModelError::Invalid { reason, .. } => reason.clone(),
        }
    }

    /// The fault as a parameter error of `b`: the origin of the key's value (file, `--set`, sweep
    /// line) and the value as written there.
    pub fn locate(&self, b: &ParamsBuilder) -> ParamError {
        let key = self.key();
        let written = b.value_of(key);
        ParamError::Invalid {
            origin: b.origin_of(key),
            key: key.to_string(),
            value: if written == "(missing)" {
                self.value()
            } else {
                written
            },
            reason: self.reason(),
        }
    }
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "key `{}` = {}: {}",
            self.key(),
            self.value(),
            self.reason()
        )
    }
}

/// The model `b` describes, every check done: each key's ([`ParamsBuilder::build`]), then the
/// model's ([`build()`]). Faults name the file, key and value (exit status 2).
pub fn validated(b: &ParamsBuilder) -> Result<BuiltModel, ParamError> {
    validated_in(b, &RailBank::new())
}

/// [`validated`] with the rails of `bank`.
pub fn validated_in(b: &ParamsBuilder, bank: &RailBank) -> Result<BuiltModel, ParamError> {
    let parsed = b.build()?;
    build_in(&parsed, bank).map_err(|e| e.locate(b))
}

/// Builds the model of `p` (see the module doc); `p` as [`ParamsBuilder::build`] gives it. Its
/// rails are built for it alone: a caller that builds many sets holds a [`RailBank`] and calls
/// [`build_in`].
pub fn build(p: &Params) -> Result<BuiltModel, ModelError> {
    build_in(p, &RailBank::new())
}

/// [`build()`] with the rails of `bank`: a rail the bank holds is shared, a new one is built
/// and kept there.
pub fn build_in(p: &Params, bank: &RailBank) -> Result<BuiltModel, ModelError> {
    let mut params = p.clone();
    let rail = match p.catenary.rail() {
        Some(spec) => {
            let fe = bank
                .stiffness(&spec)
                .map_err(|fault| rail_error(&spec, fault))?;
            Some(fe)
        }
        None => None,
    };
    if rail.is_none() && (params.catenary.k_max.is_none() || params.catenary.k_min.is_none()) {
        let key = match params.catenary.k_max {
            None => "catenary.k_max",
            Some(_) => "catenary.k_min",
        };
        return Err(ModelError::invalid(
            key,
            "(missing)",
            "is required unless the rail is given physically (catenary.ei and k_support)",
        ));
    }
    let catenary = Catenary::with_rail(&params.catenary, rail.as_ref());
    let kind = StepperKind::of(&params);
    resolve_default_modes(&mut params, catenary.k0, bank);
    let dynamic_rail = check_extensions(&params, bank)?;
    let limit = stability_limit(&params, catenary.k_max());
    if params.simulation.dt > limit {
        return Err(ModelError::Unstable {
            dt: params.simulation.dt,
            limit,
        });
    }
    check_frame(&params.frame)?;
    Ok(BuiltModel {
        params,
        kind,
        catenary,
        rail,
        dynamic_rail,
        stability_limit: limit,
    })
}

/// A dynamic rail without `catenary.modes` gets the default count
/// ([`super::resolution::default_modes`]). Where the count cannot be made (a faulty collector
/// or rail), the checks after this name the fault.
fn resolve_default_modes(p: &mut Params, k0: f64, bank: &RailBank) {
    use super::resolution::{default_modes, DefaultModesError};
    if p.catenary.model != RailModel::Dynamic || p.catenary.modes.is_some() {
        return;
    }
    if ChainSpec::of(&p.pantograph).validate().is_err() {
        return;
    }
    match default_modes(p, k0, bank) {
        Ok(n) => p.catenary.modes = Some(n as u32),
        // The rail's own check reports its fault (any count would do to reach it).
        Err(DefaultModesError::Rail(_)) => p.catenary.modes = Some(1),
        Err(DefaultModesError::Missing(_)) => {}
    }
}

fn rail_error(spec: &RailSpec, fault: FemError) -> ModelError {
    let (key, value) = match &fault {
        FemError::InvalidSpec { field, value, .. } => (format!("catenary.{field}"), *value),
        _ => ("catenary.ei".to_string(), spec.ei),
    };
    ModelError::Rail { key, value, fault }
}

/// The checks of the extension models: the chain collector, the dynamic rail (its keys, its FE
/// model and reduction, built once per distinct rail in `bank` and returned), the statistics
/// window in spans and the low-pass.
fn check_extensions(p: &Params, bank: &RailBank) -> Result<Option<Arc<DynamicRail>>, ModelError> {
    let dynamic = p.catenary.model == RailModel::Dynamic;
    if p.pantograph.model == CollectorModel::Chain || dynamic {
        ChainSpec::of(&p.pantograph).validate()?;
    }
    let rail = match dynamic {
        true => Some(check_dynamic_rail(p, bank)?),
        false => None,
    };
    span_window(&WindowSpec::of(p))?;
    check_profile_covers(p)?;
    let s = &p.simulation;
    if !(s.lowpass_hz.is_finite() && s.lowpass_hz >= 0.0) {
        return Err(ModelError::invalid(
            "simulation.lowpass_hz",
            s.lowpass_hz,
            "must be a finite cut-off ≥ 0 Hz (0: no filter)",
        ));
    }
    if s.lowpass_hz > 0.0 {
        Butterworth::new(s.lowpass_order as usize, s.lowpass_hz, 1.0 / s.dt)?;
    }
    Ok(rail)
}

/// A measured profile must cover every contact point's whole path, [0, D + run length] for a
/// train of length D (it is not extrapolated). Part of [`build()`]; public for those who change the speed of a built set
/// (a hunt's search).
pub fn check_profile_covers(p: &Params) -> Result<(), ModelError> {
    let Some(profile) = &p.catenary.profile_data else {
        return Ok(());
    };
    let (x0, x1) = profile.range();
    let length = super::irregularity::run_length(p) + p.train.length();
    let slack = 1e-9 * length.max(1.0);
    if x0 > slack || x1 < length - slack {
        return Err(ModelError::invalid(
            "catenary.profile_file",
            format!("{:?}", p.catenary.profile_file),
            format!(
                "covers x from {x0} to {x1} m, but the contact points travel from 0 to {length} m \
                 in this run (x = 0 is the last collector's position at t = 0)"
            ),
        ));
    }
    Ok(())
}

/// Whether the nonlinear multibody frame can run `p`: it is the paper's collector on the
/// stiffness rail, so a chain collector or the dynamic rail is an error naming the key.
pub fn check_nonlinear(p: &Params) -> Result<(), ModelError> {
    if p.pantograph.model != CollectorModel::TwoMass {
        return Err(ModelError::invalid(
            "pantograph.model",
            "\"chain\"",
            "the nonlinear model is the multibody frame carrying the head: it needs \
             pantograph.model = \"two_mass\" (run the chain with models = [\"linear\"])",
        ));
    }
    if p.catenary.model != RailModel::Stiffness {
        return Err(ModelError::invalid(
            "catenary.model",
            "\"dynamic\"",
            "the nonlinear model runs on the stiffness rail K(x) only (run the dynamic rail \
             with models = [\"linear\"])",
        ));
    }
    Ok(())
}

fn check_dynamic_rail(p: &Params, bank: &RailBank) -> Result<Arc<DynamicRail>, ModelError> {
    let needs = "catenary.model = \"dynamic\" needs it (ei, mass_per_m, k_support, spans and \
                 contact_stiffness have no default)";
    let spec = DynamicRailSpec::of(&p.catenary)
        .map_err(|key| ModelError::invalid(key, "(missing)", needs))?;
    let ph = &p.pantograph;
    if ph.model == CollectorModel::TwoMass && ph.friction_frame > 0.0 {
        return Err(ModelError::invalid(
            "pantograph.friction_frame",
            ph.friction_frame,
            "the dynamic rail's coupled step has no dry friction: set it to 0 (the two_mass \
             collector then runs as its 2-mass chain) or use pantograph.model = \"chain\"",
        ));
    }
    let kc = p.catenary.contact_stiffness.unwrap_or(f64::NAN);
    if !(kc.is_finite() && kc > 0.0) {
        return Err(ModelError::invalid(
            "catenary.contact_stiffness",
            kc,
            "must be a finite penalty stiffness > 0 N/m",
        ));
    }
    if p.simulation.speed_kmh <= 0.0 {
        return Err(ModelError::invalid(
            "simulation.speed_kmh",
            p.simulation.speed_kmh,
            "the dynamic rail's run lasts until the collector reaches the rail's end: it needs \
             a speed > 0",
        ));
    }
    let rail_fault = |e: DynamicRailError| match e {
        DynamicRailError::InvalidSpec {
            field,
            value,
            reason,
        } => ModelError::invalid(key_of(field), value, reason),
        other => ModelError::invalid("catenary.ei", spec.ei, other.to_string()),
    };
    spec.validate().map_err(rail_fault)?;
    let s = &p.simulation;
    for (key, value) in [
        ("simulation.skip_spans", s.skip_spans),
        ("simulation.end_skip_spans", s.end_skip_spans),
    ] {
        if value == 0 {
            return Err(ModelError::invalid(
                key,
                value,
                "the dynamic rail ends on brackets that have no neighbour beyond them: leave at \
                 least its first and last span out of the statistics (1 or more)",
            ));
        }
    }
    // On a line of several sections the static height is set over one rail less its end spans.
    if p.catenary.sections <= 1
        && s.skip_spans as u64 + s.end_skip_spans as u64 >= spec.spans as u64
    {
        return Err(ModelError::invalid(
            "simulation.end_skip_spans",
            s.end_skip_spans,
            format!(
                "skip_spans = {} and end_skip_spans = {} leave no span of the {}-span line to \
                 define the static height over",
                s.skip_spans, s.end_skip_spans, spec.spans
            ),
        ));
    }
    bank.dynamic(&spec).map_err(rail_fault)
}

/// The largest stable Δt of the explicit Newmark step (β = 0, γ = ½), s.
///
/// The undamped limit is ω_max Δt ≤ 2 whatever the viscous damping (Newmark's Ω_crit = 2 for
/// γ = ½); ω_max is the highest natural frequency of the linear pantograph with the rail at its
/// stiffest, K_max (losing contact only lowers it). Friction, linearised implicitly in the step,
/// adds no limit. A dynamic bogie adds ω_b Δt ≤ 2. This is the smaller of the two, for `p` on a
/// rail whose stiffest point is `k_max` (N/m; a built model's
/// [`Catenary::k_max`], which [`BuiltModel::stability_limit`] gives).
///
/// The chain collector's explicit step has the same limit with the chain's highest frequency
/// ([`ChainSpec::natural_omegas`]). The dynamic rail's step (Newmark average acceleration) is
/// unconditionally stable: only a dynamic bogie limits it.
pub fn stability_limit(p: &Params, k_max: f64) -> f64 {
    let omega_max = match StepperKind::of(p) {
        StepperKind::Coupled => 0.0,
        StepperKind::Chain => ChainSpec::of(&p.pantograph)
            .natural_omegas(k_max)
            .into_iter()
            .fold(0.0, f64::max),
        StepperKind::TwoMass => LinearPantograph::new(&p.pantograph).natural_omegas(k_max)[1],
    };
    let mut limit = 2.0 / omega_max;
    if p.bogie.dynamic {
        limit = limit.min(2.0 / Bogie::new(&p.bogie).omega());
    }
    limit
}

/// The frame's checks (the module doc), the default frame's computed once: a sweep builds
/// thousands of parameter sets with it.
fn check_frame(f: &FrameParams) -> Result<(), ModelError> {
    use std::sync::OnceLock;
    static DEFAULT: OnceLock<(FrameParams, Result<(), ModelError>)> = OnceLock::new();
    let (default, result) = DEFAULT.get_or_init(|| {
        let d = FrameParams::default();
        let r = check_linkage(&d);
        (d, r)
    });
    if f == default {
        return result.clone();
    }
    check_linkage(f)
}

fn check_linkage(f: &FrameParams) -> Result<(), ModelError> {
    // A failure at α is blamed on the end of the working range it lies in.
    let range_key = |alpha: f64| {
        if alpha == f.working_angle {
            ("frame.working_angle", f.working_angle)
        } else if alpha < f.working_angle {
            ("frame.alpha_min", f.alpha_min)
        } else {
            ("frame.alpha_max", f.alpha_max)
        }
    };
    f.validate().map_err(|fault| {
        let (key, value) = match &fault {
            FrameError::NoClosure { alpha, .. }
            | FrameError::Toggle { alpha, .. }
            | FrameError::SignChange { alpha } => range_key(*alpha),
            _ => ("frame.working_angle", f.working_angle),
        };
        ModelError::Linkage { key, value, fault }
    })?;
    f.clone()
        .calibrate_preload(DEFAULT_STATIC_FORCE)
        .map_err(|fault| ModelError::Preload {
            eye: f.spring_eye,
            fault,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(key: &str, value: toml::Value) -> ParamsBuilder {
        let mut b = ParamsBuilder::defaults();
        b.set(key, value, "--set").unwrap();
        b
    }

    #[test]
    fn the_stability_limit_is_two_over_the_highest_natural_frequency() {
        let p = Params::default();
        let k_max = p.catenary.k_max.unwrap();
        let limit = stability_limit(&p, k_max);
        // The 2×2 system with K_max: ω_max² is the larger root of det(K − ω² M) = 0.
        let ph = &p.pantograph;
        let (m_f, m_h) = (ph.m_frame, ph.m_head);
        let (k11, k12, k22) = (ph.k_frame + ph.k_head, -ph.k_head, ph.k_head + k_max);
        let (a, b, c) = (m_f * m_h, -(k11 * m_h + k22 * m_f), k11 * k22 - k12 * k12);
        let omega2 = (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a);
        assert!((limit * omega2.sqrt() / 2.0 - 1.0).abs() < 1e-9, "{limit}");
        assert!(!p.bogie.dynamic);
        // Over it the build fails, naming Δt and the limit; just under it, it builds.
        let over = with("simulation.dt", toml::Value::Float(limit * 1.001));
        let e = validated(&over).unwrap_err().to_string();
        assert!(
            e.contains("simulation.dt") && e.contains(&format!("{limit:.6e}")),
            "{e}"
        );
        let under = with("simulation.dt", toml::Value::Float(limit * 0.999));
        assert_eq!(
            build(&under.build().unwrap()).unwrap().stability_limit,
            limit
        );
    }

    #[test]
    fn a_physical_rail_gives_no_k_and_its_model_the_fe_extremes() {
        let mut b = ParamsBuilder::defaults();
        for (k, v) in [("catenary.ei", 12_000.0), ("catenary.k_support", 5.5e4)] {
            b.set(k, toml::Value::Float(v), "test").unwrap();
        }
        let parsed = b.build().unwrap();
        // The defaults' K_max and K_min are left out: they are not this rail's.
        assert_eq!((parsed.catenary.k_max, parsed.catenary.k_min), (None, None));
        let model = build(&parsed).unwrap();
        let fe = model.rail.expect("a physical rail");
        assert_eq!(model.params.catenary.k_max, None);
        assert!(fe.k_max > fe.k_min && fe.k_min > 0.0);
        assert_eq!(
            model.catenary,
            Catenary::with_rail(&model.params.catenary, Some(&fe))
        );
        let k0 = 0.5 * (fe.k_max + fe.k_min);
        assert_eq!((model.catenary.k_max(), model.catenary.k0), (fe.k_max, k0));
    }

    #[test]
    fn frame_faults_are_typed_and_name_the_end_of_the_range() {
        // α_max far beyond the linkage's reach: it cannot close there.
        let b = with("frame.alpha_max", toml::Value::Float(1.4));
        match build(&b.build().unwrap()) {
            Err(ModelError::Linkage { key, value, .. }) => {
                assert_eq!((key, value), ("frame.alpha_max", 1.4));
            }
            other => panic!("expected a linkage fault, got {other:?}"),
        }
        let e = validated(&b).unwrap_err().to_string();
        assert!(
            e.starts_with("--set: key `frame.alpha_max` = 1.4: the frame linkage"),
            "{e}"
        );
        // The default frame builds, and it is the frame calibrated for the default F_s.
        build(&Params::default()).unwrap();
        let mut d = FrameParams::default();
        let l0 = d.spring_free_length;
        d.calibrate_preload(DEFAULT_STATIC_FORCE).unwrap();
        assert_eq!(d.spring_free_length, l0);
    }

    #[test]
    fn a_rail_fault_names_the_rail_key_and_its_value() {
        let mut b = ParamsBuilder::defaults();
        for (k, v) in [("catenary.ei", -5.0), ("catenary.k_support", 5.5e4)] {
            b.set(k, toml::Value::Float(v), "rail.toml").unwrap();
        }
        let e = build(&b.build().unwrap()).unwrap_err();
        assert_eq!((e.key(), e.value()), ("catenary.ei", "-5".to_string()));
        match validated(&b).unwrap_err() {
            ParamError::Invalid {
                origin, key, value, ..
            } => assert_eq!(
                (origin.as_str(), key.as_str(), value.as_str()),
                ("rail.toml", "catenary.ei", "-5.0")
            ),
            other => panic!("{other:?}"),
        }
    }
}
