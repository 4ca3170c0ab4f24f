//! Command-line arguments and dispatch. Each subcommand lives in its own module.

/// `println!` to standard output through [`console`] (no panic on a closed pipe).
macro_rules! outln {
    () => { $crate::cli::console::write(format_args!("\n")) };
    ($($t:tt)*) => { $crate::cli::console::write(format_args!("{}\n", format_args!($($t)*))) };
}

/// `print!` through [`console`].
macro_rules! out {
    ($($t:tt)*) => { $crate::cli::console::write(format_args!($($t)*)) };
}

mod bench_motion;
mod bench_pddl;
mod bench_problems;
mod bench_sim;
mod bench_trajopt;
pub mod console;
mod inspect;
mod junit;
mod numbers;
mod parallel;
mod plan;
mod planner_args;
mod regress;
mod run;
mod shard;
mod stats;
mod sweep;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};

/// Exit code for errors (bad input, I/O).
pub const EXIT_ERROR: u8 = 2;
/// Exit code for a run whose task failed or was interrupted.
pub const EXIT_FAILED: u8 = 1;

#[derive(Parser, Debug)]
#[command(
    name = "kitchen-sim",
    version,
    about = "A physics-simulated kitchen: a Franka Panda on a mobile base moves boxes."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub run: RunArgs,
    #[command(flatten)]
    pub verbosity: Verbosity,
}

/// The global verbosity flag, its own group of arguments so that [`parse_planner`] declares it the same way.
#[derive(Args, Debug, Clone)]
pub struct Verbosity {
    /// More log output (-v: debug, -vv: trace).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
}

#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// Scene file (without one, and with no scenes/kitchen/scene.toml here, the built-in kitchen).
    #[arg(long, default_value = DEFAULT_SCENE)]
    pub scene: PathBuf,
    /// Write a recording of the run: Rerun (.rrd), or MCAP if the name ends in .mcap.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Also (or only) write an MCAP recording (Foxglove schemas, protobuf).
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// How joint-space motions are planned.
    #[arg(long, value_enum, default_value = "rrt-connect")]
    pub motion: kitchen_sim::exec::MotionKind,
    /// Inject a fault (for testing the execution monitor).
    #[arg(long, value_enum)]
    pub inject: Option<kitchen_sim::exec::Fault>,
    /// Record the planners' search trees.
    #[arg(long)]
    pub debug: bool,
    /// Stop after this much simulated time (s).
    #[arg(long, default_value_t = 600.0, value_parser = numbers::in_range(0.0..=1e6, true))]
    pub sim_time_limit: f64,
    /// Recording rate (frames per second of sim time).
    #[arg(long, default_value_t = 60.0, value_parser = numbers::in_range(0.0..=1000.0, true))]
    pub record_rate: f64,
    /// Shift each box's start pose by up to this much along x and y (m), from the seed (as `sweep` does).
    #[arg(long, default_value_t = 0.0, value_parser = numbers::in_range(0.0..=0.5, false))]
    pub shift: f64,
    /// Turn each box's start pose by up to this much about the vertical (degrees), from the seed.
    #[arg(long, default_value_t = 0.0, value_parser = numbers::in_range(0.0..=180.0, false))]
    pub turn: f64,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Find a plan for a PDDL problem (prints it in IPC format, with statistics).
    Plan(plan::PlanArgs),
    /// Check a plan against a PDDL domain and problem.
    Validate(plan::ValidateArgs),
    /// Summarise recordings (.rrd, .mcap): contents, time range, plan, outcome, completeness.
    Inspect(inspect::InspectArgs),
    /// Run the task many times with the boxes' start poses perturbed; successes and failures by cause.
    Sweep(sweep::SweepArgs),
    /// Regression scenarios: run, compare with their expectations, report what differed.
    Regress(regress::RegressArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// The built-in kitchen (scene, PDDL and URDF).
    #[command(subcommand)]
    Scenes(ScenesCommand),
}

#[derive(Subcommand, Debug)]
pub enum ScenesCommand {
    /// Write the built-in kitchen's files into DIR (scenes/kitchen/*, assets/franka_panda/panda.urdf), to edit
    /// and run with --scene DIR/scenes/kitchen/scene.toml. Never overwrites a file.
    Export {
        #[arg(value_name = "DIR")]
        dir: PathBuf,
    },
}

/// The default `--scene`: the repository's kitchen, relative to where the command runs.
pub const DEFAULT_SCENE: &str = "scenes/kitchen/scene.toml";

/// The default scene if it is here; otherwise the built-in kitchen (written once to the tool's cache folder).
/// A scene the user named is left alone.
fn scene_or_builtin(scene: &mut PathBuf) -> anyhow::Result<()> {
    if scene.as_os_str() != DEFAULT_SCENE || scene.exists() {
        return Ok(());
    }
    let cache = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir)
        .join("kitchen-sim");
    std::fs::create_dir_all(&cache)
        .and_then(|_| kitchen_sim::scene::builtin::scene_in(&cache))
        .map(|p| {
            eprintln!(
                "note: no {DEFAULT_SCENE} here: using the built-in kitchen ({}; `kitchen-sim scenes export DIR` writes \
                 it out to edit)",
                p.display()
            );
            *scene = p;
        })
        .with_context(|| format!("writing the built-in kitchen to {}", cache.display()))
}

fn export(dir: &std::path::Path) -> anyhow::Result<ExitCode> {
    let written =
        kitchen_sim::scene::builtin::export(dir).with_context(|| format!("exporting into {}", dir.display()))?;
    for p in &written {
        outln!("wrote {}", p.display());
    }
    outln!("run it with: kitchen-sim --scene {}", dir.join(kitchen_sim::scene::builtin::SCENE).display());
    Ok(ExitCode::SUCCESS)
}

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Physics step rate of the full kitchen scene with every motor active.
    Sim(bench_sim::BenchSimArgs),
    /// The PDDL planner on the IPC benchmark set, beside Fast Downward and FF 2.3.
    Pddl(bench_pddl::BenchPddlArgs),
    /// The motion planners on MotionBenchMaker problems, beside VAMP and OMPL.
    Motion(bench_motion::BenchMotionArgs),
    /// Trajectory optimization on MotionBenchMaker problems and the kitchen's queries, beside RRT-Connect.
    Trajopt(bench_trajopt::BenchTrajoptArgs),
}

pub fn init_tracing(verbose: u8) {
    let level = match verbose {
        0 => "warn",
        1 => "debug",
        _ => "trace",
    };
    // The rerun SDK logs write failures that the recorder reports itself (naming the file): not twice.
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(format!("{level},re_sdk=off,re_log_encoding=off")));
    let _ = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).try_init();
}

/// Installs the log subscriber of `plan` and `validate`: as [`init_tracing`]'s, but at verbosity 0 with no
/// `RUST_LOG` the formatting subscriber is only built by the first warning or error (most runs log none). Its
/// environment filter and span registry cost about 60 us of a `kitchen-sim plan` that must take under 2 ms.
pub fn init_planner_tracing(verbose: u8) {
    use tracing_subscriber::util::SubscriberInitExt as _;
    if verbose > 0 || std::env::var_os("RUST_LOG").is_some() {
        return init_tracing(verbose);
    }
    let _ = WarningsOnDemand::default().try_init();
}

/// Warnings and errors, formatted as [`init_tracing`] formats them, by a subscriber built when the first one
/// comes (the filter answers from the level alone before that).
#[derive(Default)]
struct WarningsOnDemand {
    inner: std::sync::OnceLock<Box<dyn tracing::Subscriber + Send + Sync>>,
}

impl WarningsOnDemand {
    const LEVEL: tracing::level_filters::LevelFilter = tracing::level_filters::LevelFilter::WARN;

    fn inner(&self) -> &(dyn tracing::Subscriber + Send + Sync) {
        &**self.inner.get_or_init(|| {
            Box::new(tracing_subscriber::fmt().with_max_level(Self::LEVEL).with_writer(std::io::stderr).finish())
        })
    }
}

impl tracing::Subscriber for WarningsOnDemand {
    fn enabled(&self, m: &tracing::Metadata<'_>) -> bool {
        *m.level() <= Self::LEVEL
    }
    fn max_level_hint(&self) -> Option<tracing::level_filters::LevelFilter> {
        Some(Self::LEVEL)
    }
    fn new_span(&self, span: &tracing::span::Attributes<'_>) -> tracing::span::Id {
        self.inner().new_span(span)
    }
    fn record(&self, span: &tracing::span::Id, values: &tracing::span::Record<'_>) {
        self.inner().record(span, values)
    }
    fn record_follows_from(&self, span: &tracing::span::Id, follows: &tracing::span::Id) {
        self.inner().record_follows_from(span, follows)
    }
    fn event(&self, event: &tracing::Event<'_>) {
        self.inner().event(event)
    }
    fn enter(&self, span: &tracing::span::Id) {
        self.inner().enter(span)
    }
    fn exit(&self, span: &tracing::span::Id) {
        self.inner().exit(span)
    }
    fn clone_span(&self, id: &tracing::span::Id) -> tracing::span::Id {
        self.inner().clone_span(id)
    }
    fn try_close(&self, id: tracing::span::Id) -> bool {
        self.inner().try_close(id)
    }
}

impl Cli {
    /// Parses the command line as [`Parser::parse`] does (clap's message and exit code 2 on an error), and
    /// refuses the main run's own options (`--scene`, `--record`, `--seed`, ...) before a subcommand, which would
    /// otherwise be ignored. The global `-v` goes anywhere, before the subcommand too (clap's
    /// `args_conflicts_with_subcommands` would refuse it there).
    pub fn parse_checked() -> Cli {
        use clap::{CommandFactory as _, FromArgMatches as _};
        let mut cmd = Cli::command();
        let matches = cmd.get_matches_mut();
        if let Some(sub) = matches.subcommand_name() {
            let run = RunArgs::augment_args(clap::Command::new("run"));
            for arg in run.get_arguments() {
                let id = arg.get_id().as_str();
                if matches.value_source(id) == Some(clap::parser::ValueSource::CommandLine) {
                    let name = arg.get_long().map_or_else(|| id.to_string(), |l| format!("--{l}"));
                    cmd.error(
                        clap::error::ErrorKind::ArgumentConflict,
                        format!(
                            "`{name}` is an option of the main run, not of `{sub}`: give it without a subcommand, or see `kitchen-sim {sub} --help` for the subcommand's own options"
                        ),
                    )
                    .exit();
                }
            }
        }
        Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.format(&mut cmd).exit())
    }
}

/// `plan` and `validate` command lines in their plain forms, read without clap (see [`planner_args`]); `None`
/// for any other command line, which the caller parses with [`Cli`].
pub fn parse_planner() -> Option<(u8, Command)> {
    let args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    planner_args::parse(&args)
}

pub fn dispatch(mut cli: Cli) -> anyhow::Result<ExitCode> {
    match &mut cli.command {
        None => scene_or_builtin(&mut cli.run.scene)?,
        Some(Command::Sweep(a)) if a.action.is_none() => scene_or_builtin(&mut a.scene)?,
        _ => {}
    }
    match cli.command {
        None => run::run(&cli.run),
        Some(command) => dispatch_command(command),
    }
}

/// Runs a subcommand (its default scene already resolved).
pub fn dispatch_command(command: Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::Plan(a) => plan::plan(&a),
        Command::Validate(a) => plan::validate(&a),
        Command::Sweep(a) => match &a.action {
            Some(sweep::SweepAction::Merge(m)) => sweep::merge(m),
            None => sweep::run(&a),
        },
        Command::Inspect(a) => inspect::run(&a),
        Command::Regress(a) => match &a.action {
            Some(regress::RegressAction::Merge(m)) => regress::merge(m),
            None => regress::run(&a),
        },
        Command::Bench(BenchCommand::Sim(a)) => bench_sim::run(&a),
        Command::Bench(BenchCommand::Pddl(a)) => bench_pddl::run(&a),
        Command::Bench(BenchCommand::Motion(a)) => bench_motion::run(&a),
        Command::Bench(BenchCommand::Trajopt(a)) => bench_trajopt::run(&a),
        Command::Scenes(ScenesCommand::Export { dir }) => export(&dir),
    }
}

#[cfg(test)]
mod tests {
    use super::WarningsOnDemand;

    /// The planner's subscriber passes warnings and errors only, and builds its formatter on the first of them.
    #[test]
    fn warnings_on_demand_build_the_formatter_on_the_first_warning() {
        let sub = std::sync::Arc::new(WarningsOnDemand::default());
        let dispatch = tracing::Dispatch::from(sub.clone());
        tracing::dispatcher::with_default(&dispatch, || {
            tracing::info!("not shown");
            tracing::debug!("not shown");
            assert!(sub.inner.get().is_none(), "built by an info event");
            tracing::warn!("a warning from the warnings_on_demand test");
        });
        assert!(sub.inner.get().is_some(), "a warning reaches the formatter");
    }
}
