//! The command line: argument types and one handler module per command family. `main.rs` only
//! parses and reports; bad input exits with status 2 and one message naming the file, key and
//! value, other failures with status 1.

mod bench;
mod catenary;
mod converge;
mod fit;
mod gpu;
mod hunt;
mod keys;
mod plan;
mod sensitivity;
mod simulate;
mod stop;
mod sweep;

pub use stop::Stopped;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use pantosweep::engine::{Engine, EngineChoice, Precision};
use pantosweep::error::ParamError;
use pantosweep::model;
use pantosweep::model::BuiltModel;
use pantosweep::params::ParamsBuilder;
use std::path::PathBuf;

/// The default result file of sweep file `sweep`: `results/<its stem><suffix>.parquet`.
pub(crate) fn default_out(sweep: &std::path::Path, suffix: &str) -> PathBuf {
    let stem = sweep
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sweep".into());
    PathBuf::from("results").join(format!("{stem}{suffix}.parquet"))
}

#[derive(Parser)]
#[command(
    name = "pantosweep",
    version,
    about = "Pantograph–rigid catenary dynamics (the side conductor rail of straddle monorails, \
             the overhead conductor rail of metros) and GPU-parallel parameter sweeps of its \
             contact-force statistics",
    after_help = "Exit status: 0 done; 1 the run failed (a device, a full disk, …); 2 bad \
                  input (the message names the file, key and value); 143 stopped by SIGTERM \
                  (a sweep keeps its complete parts: rerun with --resume)."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Simulate one run and report its contact-force statistics.
    Simulate(simulate::SimulateArgs),
    /// Print the modal frequencies of the linear system in contact with the rail.
    Modes(ParamArgs),
    /// Run a case and its refinements (rail modes ×2, elements per span ×2, Δt/2) in one batch:
    /// each statistic's relative change, and whether it is converged.
    Converge(converge::ConvergeArgs),
    /// A Table-1-style summary (the seed's Table 1) at several speeds.
    Table(simulate::TableArgs),
    /// The rail's stiffness profile along a span (finite-element model of a physical rail).
    Catenary(catenary::CatenaryArgs),
    /// List the GPU adapters wgpu finds.
    Adapters,
    /// Throughput of an engine (instance-steps per second) on N instances of the collector at
    /// speeds 20 + 60·i/(N−1) km/h; `--json` adds each instance's statistics for peer checks.
    Bench(bench::BenchArgs),
    /// Run a sweep file: every instance and model, streamed to Parquet (shardable, resumable).
    Run(sweep::RunArgs),
    /// Check a sweep file and print its plan (hash, instances, rows, parts folder) without running it.
    Plan(plan::PlanArgs),
    /// Merge the part files of one plan (e.g. the shards of a job array) into one Parquet file.
    Merge(sweep::MergeArgs),
    /// Summarise a sweep's results: Table 1 by speed, resonances, failing designs; --plot for PNGs.
    Report(sweep::ReportArgs),
    /// Each design's critical speed (largest σ, or another objective), found adaptively.
    Hunt(hunt::HuntArgs),
    /// Which of a sweep's range axes drive an output: Sobol indices (Saltelli's design) or
    /// Morris's elementary effects, run on the engine into Parquet.
    Sensitivity(sensitivity::SensitivityArgs),
    /// The free parameters that reproduce measured statistics (a line test): a seeded global
    /// stage and CMA-ES, each batch one engine call; the best as a parameter file.
    Fit(fit::FitArgs),
    /// Every key a parameter file accepts, with its unit, default and meaning.
    Keys(keys::KeysArgs),
}

impl Command {
    pub fn run(self) -> Result<()> {
        match self {
            Command::Simulate(a) => simulate::simulate(a),
            Command::Modes(a) => simulate::modes(a),
            Command::Converge(a) => converge::converge(a),
            Command::Table(a) => simulate::table(a),
            Command::Run(a) => sweep::run(a),
            Command::Plan(a) => plan::plan(a),
            Command::Merge(a) => sweep::merge(a),
            Command::Report(a) => sweep::report(a),
            Command::Hunt(a) => hunt::hunt(a),
            Command::Sensitivity(a) => sensitivity::sensitivity(a),
            Command::Fit(a) => fit::fit_command(a),
            Command::Catenary(a) => catenary::catenary(a),
            Command::Adapters => gpu::adapters(),
            Command::Bench(a) => bench::bench(a),
            Command::Keys(a) => keys::keys_command(a),
        }
    }
}

/// Where the parameters come from.
#[derive(Args, Clone)]
pub struct ParamArgs {
    /// Parameter file (TOML, the keys of docs/model.md §10); the built-in default collector if
    /// omitted.
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Override one key, e.g. `--set catenary.k_max=1.5e5` (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub set: Vec<String>,
}

impl ParamArgs {
    /// The file (or defaults) with the `--set` overrides applied, not yet validated.
    pub fn builder(&self) -> Result<ParamsBuilder, ParamError> {
        let mut b = match &self.params {
            Some(path) => ParamsBuilder::from_file(path)?,
            None => ParamsBuilder::defaults(),
        };
        for assignment in &self.set {
            b.set_assignment(assignment, "--set")?;
        }
        Ok(b)
    }

    /// Validated parameters (every key, then the model's checks), with the speed overridden
    /// when given.
    pub fn build_at_speed(&self, speed_kmh: Option<f64>) -> Result<BuiltModel, ParamError> {
        self.build_at_speed_in(speed_kmh, &model::RailBank::new())
    }

    /// [`ParamArgs::build_at_speed`] on the rails of `bank` (several speeds of one case share
    /// them).
    pub fn build_at_speed_in(
        &self,
        speed_kmh: Option<f64>,
        bank: &model::RailBank,
    ) -> Result<BuiltModel, ParamError> {
        let mut b = self.builder()?;
        if let Some(v) = speed_kmh {
            b.set("simulation.speed_kmh", toml::Value::Float(v), "--speed-kmh")?;
        }
        model::validated_in(&b, bank)
    }
}

/// `--precision`: the command line's spelling of [`Precision`], or `auto`.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PrecisionArg {
    F32,
    F64,
    /// f64 where the engine runs it, else f32 (a GPU adapter without `SHADER_F64`).
    Auto,
}

impl PrecisionArg {
    /// The precision asked for; `None` for `auto`.
    pub fn requested(self) -> Option<Precision> {
        match self {
            PrecisionArg::F32 => Some(Precision::F32),
            PrecisionArg::F64 => Some(Precision::F64),
            PrecisionArg::Auto => None,
        }
    }
}

/// `--engine` and `--precision` of a command that runs one case or a list of cases (`simulate`,
/// `table`, `converge`, `bench`): the same flags and defaults everywhere.
#[derive(clap::Args)]
pub struct EngineArgs {
    /// Engine: `auto` takes a GPU adapter when there is one, else the CPU (saying which). The
    /// nonlinear frame and `--timeseries` run on the CPU engine.
    #[arg(long, value_enum, default_value = "auto")]
    pub engine: EngineChoice,
    /// Working precision (`auto`: f64 where the engine runs it, else f32).
    #[arg(long, value_enum, default_value = "f64")]
    pub precision: PrecisionArg,
}

impl EngineArgs {
    /// The engine and the precision it runs ([`engine_for`]).
    pub fn select(&self) -> Result<(Engine, Precision), pantosweep::error::SimError> {
        engine_for(self.engine, self.precision.requested())
    }
}

/// `--engine` and `--precision` of a command that runs a sweep file, which has its own defaults.
#[derive(clap::Args)]
pub struct PlanEngineArgs {
    /// Engine (default: the sweep file's `engine`, else auto).
    #[arg(long, value_enum)]
    engine: Option<EngineChoice>,
    /// Working precision (default: the sweep file's `precision`, else f64; `auto`: f64 where
    /// the engine runs it, else f32).
    #[arg(long, value_enum)]
    precision: Option<PrecisionArg>,
}

impl PlanEngineArgs {
    /// The engine for `plan` (these flags over the sweep file's choices, [`engine_for`]), with
    /// the plan's precision set to the one it runs.
    pub fn select(
        &self,
        plan: &mut pantosweep::sweep::plan::SweepPlan,
    ) -> Result<Engine, pantosweep::error::SimError> {
        let asked = match self.precision {
            Some(p) => p.requested(),
            None => Some(plan.precision),
        };
        let (engine, precision) = engine_for(self.engine.unwrap_or(plan.engine), asked)?;
        plan.set_precision(precision);
        Ok(engine)
    }
}

/// The engine `choice` asks for and the precision it runs, for `asked` (`None`: auto).
///
/// - f64 asked with `--engine auto` on an adapter without `SHADER_F64`: the CPU engine, saying
///   why on stderr ([`Engine::select_for`]);
/// - f64 asked with `--engine gpu` there: an error naming the adapter and the feature (exit 2);
/// - auto: f64, except f32 on a GPU adapter without `SHADER_F64`.
pub fn engine_for(
    choice: EngineChoice,
    asked: Option<Precision>,
) -> Result<(Engine, Precision), pantosweep::error::SimError> {
    let engine = Engine::select_for(choice, asked)?;
    let precision = asked.unwrap_or(match &engine {
        Engine::Gpu(g) if !g.supports_f64() => Precision::F32,
        _ => Precision::F64,
    });
    Ok((engine, precision))
}

/// Writes `text` to stdout; `false` where the reader closed the pipe (`pantosweep report … |
/// head`), which ends the output quietly instead of failing.
pub(crate) fn print_out(text: &str) -> std::io::Result<bool> {
    match std::io::Write::write_all(&mut std::io::stdout().lock(), text.as_bytes()) {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(false),
        Err(e) => Err(e),
    }
}

/// Prints on stderr, once each, the warnings about `runs`: values outside their usual range
/// ([`pantosweep::params::plausible`]) and a too-coarse dynamic rail
/// ([`pantosweep::model::resolution::warnings`]); the first run's message for each key, with the
/// number of runs it applies to.
pub(crate) fn warn_about(runs: &[BuiltModel]) {
    let mut first: Vec<(&'static str, String, usize)> = Vec::new();
    for p in runs {
        // A physical rail's K_max and K_min come from its FE model: checked too.
        let fe: Vec<(&str, f64)> = p
            .rail_stiffness()
            .map(|k| vec![("catenary.k_max", k.k_max), ("catenary.k_min", k.k_min)])
            .unwrap_or_default();
        let implausible = pantosweep::params::plausible::implausible_with(p, &fe)
            .into_iter()
            .map(|i| (i.usual.key, i.to_string()));
        let coarse = pantosweep::model::resolution::warnings(p)
            .into_iter()
            .map(|w| (w.key, w.message));
        for (key, message) in implausible.chain(coarse) {
            match first.iter_mut().find(|(k, _, _)| *k == key) {
                Some(entry) => entry.2 += 1,
                None => first.push((key, message, 1)),
            }
        }
    }
    for (_, message, n) in first {
        let of = if n > 1 && runs.len() > 1 {
            format!(" ({n} of {} runs; the first shown)", runs.len())
        } else {
            String::new()
        };
        eprintln!("pantosweep: warning: {message}{of}");
    }
}

/// Bad input from the user that is not a parameter error: exit status 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// Whether `e` is the user's fault (exit status 2).
pub fn is_input_error(e: &anyhow::Error) -> bool {
    e.is::<ParamError>()
        || e.is::<InputError>()
        || e.downcast_ref::<pantosweep::error::SimError>()
            .is_some_and(|e| e.is_input())
        || e.downcast_ref::<pantosweep::sweep::SweepError>()
            .is_some_and(|e| e.is_input())
        || e.downcast_ref::<pantosweep::output::OutputError>()
            .is_some_and(|e| e.is_input())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    /// The command line and a sweep file's `engine =`/`precision =` spell the values alike.
    #[test]
    fn value_enums_map_to_the_library_variant_of_the_same_name() {
        for e in EngineChoice::value_variants() {
            let name = e
                .to_possible_value()
                .expect("visible")
                .get_name()
                .to_string();
            assert_eq!(name, e.name());
            assert_eq!(name.parse::<EngineChoice>(), Ok(*e));
        }
        for p in PrecisionArg::value_variants() {
            let name = p
                .to_possible_value()
                .expect("visible")
                .get_name()
                .to_string();
            match p.requested() {
                Some(precision) => {
                    assert_eq!(name, precision.name());
                    assert_eq!(name.parse::<Precision>(), Ok(precision));
                }
                None => assert_eq!(name, "auto"),
            }
        }
        assert_eq!(EngineChoice::value_variants().len(), 3);
        assert!("GPU".parse::<EngineChoice>().is_err());
    }
}
