//! `simulate`, `modes` and `table`: single runs of the default or a user's collector.

use super::{EngineArgs, InputError, ParamArgs};
use anyhow::Result;
use clap::Args;
use pantosweep::engine::{cpu, Engine, EngineChoice, Precision};
use pantosweep::sweep::plan::Model;

use pantosweep::integrate::nonlinear::NonlinearModel;
use pantosweep::model;
use pantosweep::model::pantograph::LinearPantograph;
use pantosweep::model::{BuiltModel, StepperKind};
use pantosweep::output::summary::RunSummary;
use pantosweep::params::Params;
use std::path::PathBuf;

/// One case: its parameters, the model and the speed (`simulate`, `converge`).
#[derive(Args)]
pub struct CaseArgs {
    #[command(flatten)]
    pub params: ParamArgs,
    /// Pantograph model.
    #[arg(long, value_enum, default_value = "linear")]
    pub model: Model,
    /// Running speed, km/h (overrides simulation.speed_kmh).
    #[arg(long, value_name = "V", alias = "speed", allow_negative_numbers = true)]
    pub speed_kmh: Option<f64>,
}

impl CaseArgs {
    /// The case's validated parameters at its speed.
    pub fn build(&self) -> Result<BuiltModel, pantosweep::error::ParamError> {
        self.params.build_at_speed(self.speed_kmh)
    }
}

#[derive(Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    case: CaseArgs,
    #[command(flatten)]
    engine: EngineArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Write t, x, z_H, z_F, F_c at every step (.parquet or .csv); recorded by the CPU engine.
    #[arg(long, value_name = "PATH")]
    timeseries: Option<PathBuf>,
    /// Draw the contact force against x over the statistics window (.png): F_c, the filtered
    /// force, and what each rail carries on a line of several sections; recorded by the CPU
    /// engine.
    #[arg(long, value_name = "PNG")]
    plot: Option<PathBuf>,
}

#[derive(Args)]
pub struct TableArgs {
    #[command(flatten)]
    params: ParamArgs,
    /// Running speeds, km/h, comma-separated.
    #[arg(
        long = "speed-kmh",
        alias = "speeds",
        value_name = "V,…",
        value_delimiter = ',',
        default_value = "20,40,60,80",
        allow_hyphen_values = true
    )]
    speeds: Vec<f64>,
    /// Models, comma-separated.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "linear,nonlinear"
    )]
    models: Vec<Model>,
    #[command(flatten)]
    engine: EngineArgs,
}

fn modes_hz(p: &BuiltModel) -> Vec<f64> {
    p.modes_hz()
}

/// The nonlinear model of `p` (its frame calibrated to F_s).
fn nonlinear_model(p: &BuiltModel) -> Result<NonlinearModel> {
    pantosweep::model::build::check_nonlinear(p).map_err(|e| InputError(e.to_string()))?;
    NonlinearModel::new(p).map_err(|e| anyhow::anyhow!("the nonlinear frame ([frame]): {e}"))
}

/// The modes of the nonlinear model's linearisation (docs/model.md §5, paper Eq. 6) in contact
/// with K0, Hz.
fn nonlinear_modes_hz(p: &BuiltModel) -> Result<Vec<f64>> {
    nonlinear_model(p)?;
    Ok(pantosweep::sweep::run::model_modes_hz(
        pantosweep::sweep::plan::Model::Nonlinear,
        p,
    ))
}

/// A `--timeseries` path the user can fix (exit status 2): a known format, into a folder that
/// exists.
fn check_series_path(path: &std::path::Path) -> Result<()> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    if !matches!(ext, "parquet" | "csv") {
        return Err(InputError(format!(
            "--timeseries {}: unknown time-series format `.{ext}`: use .parquet or .csv",
            path.display()
        ))
        .into());
    }
    let folder = path.parent().filter(|d| !d.as_os_str().is_empty());
    if let Some(dir) = folder.filter(|d| !d.is_dir()) {
        return Err(InputError(format!(
            "--timeseries {}: the folder {} does not exist (create it first)",
            path.display(),
            dir.display()
        ))
        .into());
    }
    Ok(())
}

/// A `--plot` path the user can fix (exit status 2): a `.png` in a folder that exists.
pub(super) fn check_plot_path(path: &std::path::Path) -> Result<()> {
    if path.extension().and_then(|e| e.to_str()) != Some("png") {
        return Err(InputError(format!(
            "--plot {}: the figure is a PNG: give a path ending in .png",
            path.display()
        ))
        .into());
    }
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() && !dir.is_dir() => Err(InputError(format!(
            "--plot {}: the folder {} does not exist (create it first)",
            path.display(),
            dir.display()
        ))
        .into()),
        _ => Ok(()),
    }
}

/// The provenance a `--timeseries` Parquet file carries (`output::parquet::meta`).
fn series_metadata(p: &Params, model: Model) -> std::collections::BTreeMap<String, String> {
    use pantosweep::output::parquet::meta;
    std::collections::BTreeMap::from([
        (
            meta::VERSION.to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
        (
            meta::GIT_REVISION.to_string(),
            pantosweep::sweep::run::git_revision(),
        ),
        (
            meta::SPEED_KMH.to_string(),
            p.simulation.speed_kmh.to_string(),
        ),
        (meta::MODEL.to_string(), model.name().to_string()),
        (meta::DT.to_string(), p.simulation.dt.to_string()),
        (
            meta::PARAMS.to_string(),
            toml::to_string(p).unwrap_or_default(),
        ),
    ])
}

/// The engine a linear `simulate` runs on, where it is not the CPU engine's scalar f64 run.
fn linear_engine(args: &EngineArgs) -> Result<Option<(Engine, Precision)>> {
    if args.engine == EngineChoice::Cpu && args.precision.requested() == Some(Precision::F64) {
        return Ok(None);
    }
    Ok(match args.select()? {
        (Engine::Cpu, Precision::F64) => None,
        chosen => Some(chosen),
    })
}

pub fn simulate(args: SimulateArgs) -> Result<()> {
    let on_cpu_only = if args.timeseries.is_some() {
        Some("--timeseries is recorded by the CPU engine")
    } else if args.plot.is_some() {
        Some("--plot is recorded by the CPU engine")
    } else if args.case.model == Model::Nonlinear {
        Some("the nonlinear frame runs on the CPU engine")
    } else {
        None
    };
    if let Some(why) = on_cpu_only {
        if args.engine.engine == EngineChoice::Gpu {
            return Err(
                InputError(format!("--engine gpu: {why}; use --engine cpu or auto")).into(),
            );
        }
        if args.engine.precision == super::PrecisionArg::F32 {
            return Err(InputError(format!("--precision f32: {why}, in f64")).into());
        }
    }
    let params = args.case.build()?;
    super::warn_about(std::slice::from_ref(&params));
    // The time series is streamed to its file as the run goes (memory stays bounded).
    let mut series = match &args.timeseries {
        Some(path) => {
            check_series_path(path)?;
            Some(
                pantosweep::output::timeseries::SeriesWriter::create_with_metadata(
                    path,
                    pantosweep::output::timeseries::SeriesLayout::of(&params),
                    &series_metadata(&params, args.case.model),
                )
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?,
            )
        }
        None => None,
    };
    let mut figure = match &args.plot {
        Some(path) => {
            check_plot_path(path)?;
            let timing = pantosweep::engine::timing::Timing::of(&params);
            Some(pantosweep::output::series_plot::SeriesPlot::new(
                timing.first_counted..=timing.steps,
            ))
        }
        None => None,
    };
    let mut push = |s: pantosweep::record::Sample| {
        if let Some(w) = series.as_mut() {
            w.push(s)
        }
        if let Some(f) = figure.as_mut() {
            f.push(s)
        }
    };
    let recorded = args.timeseries.is_some() || args.plot.is_some();
    let sink: Option<&mut dyn FnMut(pantosweep::record::Sample)> =
        if recorded { Some(&mut push) } else { None };
    let (result, modes) = match args.case.model {
        Model::Linear if sink.is_none() => match linear_engine(&args.engine)? {
            // The engine's batch of one; the CPU engine in f64 is the scalar run below.
            Some((engine, precision)) => (
                engine
                    .run_linear(std::slice::from_ref(&params), precision, &|_| {})?
                    .remove(0),
                modes_hz(&params),
            ),
            None => (cpu::run_single_into(&params, sink), modes_hz(&params)),
        },
        Model::Linear => (cpu::run_single_into(&params, sink), modes_hz(&params)),
        Model::Nonlinear => {
            let modes = nonlinear_modes_hz(&params)?;
            (cpu::run_single_nonlinear_into(&params, sink), modes)
        }
    };
    if let (Some(path), Some(w)) = (&args.timeseries, series) {
        w.finish()
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    }
    if let (Some(path), Some(f)) = (&args.plot, figure) {
        let title = format!(
            "Contact force along the line at {} km/h",
            params.simulation.speed_kmh
        );
        f.draw(path, &title)?;
    }
    let collectors = RunSummary::per_collector(
        args.case.model.name(),
        params.simulation.speed_kmh,
        &result,
        &modes,
    );
    if args.json {
        /// The leading collector's statistics at the top level, and every collector's.
        #[derive(serde::Serialize)]
        struct Json<'a> {
            #[serde(flatten)]
            leading: &'a RunSummary,
            collectors: &'a [RunSummary],
        }
        let json = Json {
            leading: &collectors[0],
            collectors: &collectors,
        };
        println!("{}", serde_json::to_string(&json)?);
    } else {
        print_table(&collectors);
    }
    if let Some(path) = &args.plot {
        eprintln!("pantosweep: wrote {}", path.display());
    }
    Ok(())
}

fn print_table(rows: &[RunSummary]) {
    println!("{}", RunSummary::table_header());
    for r in rows {
        println!("{}", r.table_line());
    }
}

pub fn table(args: TableArgs) -> Result<()> {
    let rails = model::RailBank::new();
    let runs: Vec<BuiltModel> = args
        .speeds
        .iter()
        .map(|&v| args.params.build_at_speed_in(Some(v), &rails))
        .collect::<Result<_, _>>()?;
    super::warn_about(&runs);
    let (engine, precision) = args.engine.select()?;
    let wants = |m: Model| args.models.contains(&m);
    if wants(Model::Nonlinear) {
        if let Some(p) = runs.first() {
            nonlinear_model(p)?;
        }
    }
    let linear = if wants(Model::Linear) {
        engine.run_linear(&runs, precision, &|_| {})?
    } else {
        Vec::new()
    };
    // The nonlinear model on the CPU (each speed one rayon task), beside the linear one.
    let nonlinear = if wants(Model::Nonlinear) {
        cpu::run_nonlinear(&runs, &|_| {})
    } else {
        Vec::new()
    };
    let mut rows: Vec<RunSummary> = Vec::with_capacity(2 * runs.len());
    for (k, p) in runs.iter().enumerate() {
        let v = p.simulation.speed_kmh;
        if let Some(r) = linear.get(k) {
            rows.extend(RunSummary::per_collector("linear", v, r, &modes_hz(p)));
        }
        if let Some(rn) = nonlinear.get(k) {
            rows.push(RunSummary::new("nonlinear", v, rn, &nonlinear_modes_hz(p)?));
        }
    }
    print_table(&rows);
    Ok(())
}

pub fn modes(args: ParamArgs) -> Result<()> {
    use pantosweep::model::chain::ChainSpec;
    let p = model::validated(&args.builder()?)?;
    let catenary = *p.catenary();
    let list = |hz: &[f64]| {
        hz.iter()
            .map(|f| format!("{f:.3} Hz"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    match p.kind() {
        StepperKind::Chain => {
            let chain = ChainSpec::of(&p.pantograph);
            println!(
                "chain collector of {} masses in contact with the rail (K0 = {:.0} N/m): {}",
                chain.len(),
                catenary.k0,
                list(&chain.modes_hz(catenary.k0))
            );
            println!(
                "at K_max = {:.0} N/m: {}",
                catenary.k_max(),
                list(&chain.modes_hz(catenary.k_max()))
            );
            println!("(the nonlinear frame carries the 2-DOF collector only)");
        }
        StepperKind::Coupled => {
            let chain = ChainSpec::of(&p.pantograph);
            let rail = p.dynamic_rail().expect("a built dynamic rail");
            let spec = *rail.spec();
            let kc = p.catenary.contact_stiffness.unwrap_or(f64::NAN);
            let s = &p.simulation;
            // The window's middle; on a line of sections (alike rails), one rail's middle.
            let x = match p.catenary.sections {
                0 | 1 => {
                    0.5 * spec.span
                        * (s.skip_spans as f64 + spec.spans as f64 - s.end_skip_spans as f64)
                }
                _ => 0.5 * spec.length(),
            };
            println!(
                "collector of {} masses against the rail's mean point stiffness K0 = {:.0} N/m in \
                 series with k_c = {kc:.0} N/m (the modes_hz column): {}",
                chain.len(),
                catenary.k0,
                list(&modes_hz(&p))
            );
            let coupled = pantosweep::model::modes::coupled_modes(&chain, rail, kc, x);
            let with_collector: Vec<String> = coupled
                .iter()
                .filter(|m| m.collector_share >= 0.05)
                .take(8)
                .map(|m| format!("{:.3} Hz ({:.0} %)", m.hz, 100.0 * m.collector_share))
                .collect();
            let hz = |w: f64| w / std::f64::consts::TAU;
            println!(
                "coupled with the dynamic rail ({} of its {} rail modes, {:.3} to {:.3} Hz; the \
                 run's band {:.1} Hz), contact at x = {x:.3} m (the statistics window's middle):",
                rail.modes(),
                spec.free_dofs(),
                hz(rail.omegas()[0]),
                hz(rail.omegas()[rail.modes() - 1]),
                pantosweep::model::resolution::band_hz(&p, catenary.k0),
            );
            println!(
                "  lowest modes: {}",
                list(&coupled.iter().take(6).map(|m| m.hz).collect::<Vec<_>>())
            );
            println!(
                "  those with at least 5 % of their kinetic energy in the collector (share): {}",
                with_collector.join(", ")
            );
        }
        StepperKind::TwoMass => {
            let panto = LinearPantograph::new(&p.pantograph);
            println!(
                "linear 2-DOF pantograph in contact with the rail (K0 = {:.0} N/m):",
                catenary.k0
            );
            for (i, f) in panto.modes_hz(catenary.k0).iter().enumerate() {
                println!("  mode {}: {:.3} Hz", i + 1, f);
            }
            let [lo, hi] = panto.modes_hz(catenary.k_max());
            println!(
                "at K_max = {:.0} N/m: {:.3} Hz, {:.3} Hz",
                catenary.k_max(),
                lo,
                hi
            );
            let model = nonlinear_model(&p)?;
            let lin = &model.linear;
            println!(
                "nonlinear frame linearised at alpha0 = {:.3} deg (k1 = {:.5} m/rad): M_F = {:.5} kg, K_F = {:.5} N/m, C_F = {:.5} N·s/m, B_F = {:.5} N, v_eps = {:.5e} m/s, M_exc = {:.5} kg",
                lin.alpha0.to_degrees(),
                lin.k1,
                lin.m_frame,
                lin.k_frame,
                lin.c_frame,
                lin.friction_frame,
                lin.friction_velocity,
                lin.m_excitation
            );
            println!(
                "  its modes in contact with K0: {}",
                list(&nonlinear_modes_hz(&p)?)
            );
        }
    }
    Ok(())
}
