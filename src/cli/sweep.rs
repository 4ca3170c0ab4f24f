//! `kitchen-sim sweep --runs N [--json]`: the task run many times with the boxes' start poses perturbed (a few
//! centimetres, a few degrees, one seed per run), in parallel on the machine's cores; prints successes, failures
//! by cause and the per-run wall time and real-time factor (medians).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use super::stats::{median, percentile};
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use kitchen_sim::exec::{ExecOptions, ExecReport, Executor, MotionKind};
use kitchen_sim::record::Recorder;
use kitchen_sim::scene::Scene;
use kitchen_sim::sim::Sim;

use super::EXIT_FAILED;
use super::run::cancel_flag;

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    /// Scene file (without one, and with no scenes/kitchen/scene.toml here, the built-in kitchen).
    #[arg(long, default_value = super::DEFAULT_SCENE)]
    pub scene: PathBuf,
    /// Number of runs.
    #[arg(long, default_value_t = 100, value_parser = super::numbers::count(1..=100_000))]
    pub runs: usize,
    /// Seed of the first run (run i uses seed + i, for its perturbation and its planners).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Largest shift of each box along x and along y (m).
    #[arg(long, default_value_t = 0.03, value_parser = super::numbers::in_range(0.0..=0.5, false))]
    pub shift: f64,
    /// Largest turn of each box about the vertical (degrees).
    #[arg(long, default_value_t = 5.0, value_parser = super::numbers::in_range(0.0..=180.0, false))]
    pub turn: f64,
    /// How joint-space motions are planned.
    #[arg(long, value_enum, default_value = "rrt-connect")]
    pub motion: MotionKind,
    /// Worker threads (default: the available cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Print the results as JSON (one object) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Run only shard K of N (runs K-1, K-1+N, ...); without it, from KITCHEN_SIM_SHARD, a Kubernetes
    /// Indexed Job or a Slurm job array (see the README).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Also write one JSON line per run (what `sweep merge` combines).
    #[arg(long, value_name = "FILE")]
    pub jsonl: Option<PathBuf>,
    #[command(subcommand)]
    pub action: Option<SweepAction>,
}

#[derive(clap::Subcommand, Debug)]
pub enum SweepAction {
    /// Combine the `--jsonl` files of the shards of one sweep into its summary and exit code.
    Merge(super::shard::MergeFiles),
}

/// One run as `--jsonl` writes it: the sweep it belongs to and everything about the run but its wall time,
/// so that the same build gives the same bytes however the runs were spread over shards.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
struct Row {
    /// Runs in the whole sweep.
    of: usize,
    build: String,
    sweep: String,
    #[serde(flatten)]
    record: Record,
}

// Both are a run's record with more beside it; their fields read through.
impl std::ops::Deref for Row {
    type Target = Record;
    fn deref(&self) -> &Record {
        &self.record
    }
}

impl std::ops::Deref for RunResult {
    type Target = Record;
    fn deref(&self) -> &Record {
        &self.record
    }
}

impl Row {
    fn of(r: &RunResult, runs: usize, sweep: &str, build: &str) -> Row {
        Row { of: runs, build: build.to_string(), sweep: sweep.to_string(), record: r.record.clone() }
    }
}

/// What identifies a sweep (its rows are merged only with rows of the same sweep).
fn sweep_id(scene: &Scene, a: &SweepArgs) -> String {
    format!("scene {} seed {} shift {} turn {} motion {}", scene.spec.name, a.seed, a.shift, a.turn, a.motion.name())
}

/// Successes and failures by cause, and the exit code (every run of the sweep must have succeeded).
fn print_counts(rows: &[Row], runs: usize, interrupted: bool) -> ExitCode {
    let ok = rows.iter().filter(|r| r.success).count();
    outln!("summary: {ok} of {} runs succeeded{}", rows.len(), if interrupted { " (interrupted)" } else { "" });
    let mut causes: BTreeMap<&str, usize> = BTreeMap::new();
    for r in rows.iter().filter(|r| !r.success) {
        *causes.entry(r.cause.as_str()).or_default() += 1;
    }
    if !causes.is_empty() {
        outln!("  failures by cause:");
        let mut by_count: Vec<_> = causes.iter().collect();
        by_count.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
        for (c, n) in by_count {
            outln!("    {n:>4}  {c}");
        }
    }
    if ok == runs { ExitCode::SUCCESS } else { ExitCode::from(EXIT_FAILED) }
}

/// `sweep merge FILES...`: the shards' rows as one sweep's summary and exit code; refuses rows of another
/// sweep or build, a run given twice, and names the runs no file holds.
pub fn merge(a: &super::shard::MergeFiles) -> anyhow::Result<ExitCode> {
    if let Some(j) = &a.jsonl {
        kitchen_sim::output::Claims::new().output(j, kitchen_sim::output::OutputKind::Rows)?;
    }
    let mut rows: Vec<Row> = super::shard::read_rows(&a.files, "sweep --jsonl")?;
    let first = rows[0].clone();
    if let Some(r) = rows.iter().find(|r| r.build != first.build || r.of != first.of || r.sweep != first.sweep) {
        anyhow::bail!(
            "run {} comes from another sweep ({}, {} runs, build {}) than run {} ({}, {} runs, build {}): merge the shards of one sweep",
            r.run,
            r.sweep,
            r.of,
            r.build,
            first.run,
            first.sweep,
            first.of,
            first.build
        );
    }
    super::shard::complete(&mut rows, first.of, |r| r.run, |i| format!("run {i}"))?;
    if let Some(p) = &a.jsonl {
        super::shard::write_rows(p, &rows)?;
    }
    outln!("kitchen-sim sweep merge: {} ({} runs, from {} files)", first.sweep, first.of, a.files.len());
    let code = print_counts(&rows, first.of, false);
    let sims: Vec<f64> = rows.iter().map(|r| r.sim_time).collect();
    outln!("  per run: sim time median {:.1} s (wall times stay with each shard's own summary)", median(sims));
    outln!(
        "  replans: {} runs needed any; robot contacts with fixtures: {} runs had any",
        rows.iter().filter(|r| r.replans > 0).count(),
        rows.iter().filter(|r| r.robot_contacts > 0).count()
    );
    Ok(code)
}

/// What one run came to, but its wall-clock figures: the same bytes for the same build and inputs.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
struct Record {
    run: usize,
    seed: u64,
    success: bool,
    /// `ok`, or what failed (the action and why, without run-specific numbers).
    cause: String,
    reason: String,
    actions: usize,
    replans: usize,
    robot_contacts: usize,
    max_tracking_error: f64,
    sim_time: f64,
    state_hash: String,
}

/// One run of the sweep.
#[derive(Clone, Debug, serde::Serialize)]
struct RunResult {
    #[serde(flatten)]
    record: Record,
    wall_time: f64,
    real_time_factor: f64,
}

/// A failure's cause, comparable across runs: the first failed action's name and what went wrong, numbers
/// dropped.
fn cause_of(r: &ExecReport) -> String {
    if r.success {
        return "ok".into();
    }
    let strip = |s: &str| -> String {
        let s: String = s.chars().map(|c| if c.is_ascii_digit() { '#' } else { c }).collect();
        let mut out = String::new();
        for c in s.chars() {
            if !((c == '#' || c == '.') && out.ends_with('#')) {
                out.push(c);
            }
        }
        out
    };
    match r.actions.iter().find(|a| !a.ok) {
        Some(a) => {
            let name = a.action.trim_start_matches('(').split_whitespace().next().unwrap_or("?").to_string();
            let what = a.detail.split_once("effects do not hold: ").map(|(_, m)| m).unwrap_or(&a.detail);
            format!("{name}: {}", strip(what))
        }
        None => strip(&r.reason),
    }
}

fn one_run(base: &Scene, args: &SweepArgs, i: usize, cancel: &AtomicBool) -> anyhow::Result<RunResult> {
    let seed = args.seed.wrapping_add(i as u64);
    let scene = base.perturbed(seed, args.shift, args.turn.to_radians());
    let sim = Sim::new(&scene).with_context(|| format!("run {i}: building the simulation"))?;
    let mut rec = Recorder::disabled();
    let opts = ExecOptions { seed, motion: args.motion, ..Default::default() };
    let mut ex = Executor::new(&scene, sim, &mut rec, opts, cancel, |_| {})
        .with_context(|| format!("run {i}: preparing the task"))?;
    let r = ex.run();
    Ok(RunResult {
        record: Record {
            run: i,
            seed,
            success: r.success,
            cause: cause_of(&r),
            reason: r.reason.clone(),
            actions: r.actions.len(),
            replans: r.replans,
            robot_contacts: r.contacts.len(),
            max_tracking_error: r.max_tracking_error,
            sim_time: r.sim_time,
            state_hash: format!("{:016x}", r.state_hash),
        },
        wall_time: r.wall_time,
        real_time_factor: r.real_time_factor(),
    })
}

pub fn run(args: &SweepArgs) -> anyhow::Result<ExitCode> {
    let cancel = cancel_flag();
    let scene = Scene::load(&args.scene).with_context(|| format!("loading scene {}", args.scene.display()))?;
    let shard = super::shard::from(args.shard.as_deref())?;
    if let Some(j) = &args.jsonl {
        kitchen_sim::output::Claims::new()
            .input("scene", &scene.path)
            .output(j, kitchen_sim::output::OutputKind::Rows)?;
    }
    let picked: Vec<usize> = (0..args.runs).filter(|&i| super::shard::holds(shard, i)).collect();
    let jobs = super::parallel::workers(args.jobs, picked.len().max(1));
    let bar = if args.json { ProgressBar::hidden() } else { ProgressBar::new(picked.len() as u64) };
    bar.set_style(
        ProgressStyle::with_template("  {bar:40} {pos}/{len} runs, {msg} [{elapsed_precise}]").expect("valid template"),
    );
    let failures = AtomicUsize::new(0);
    let wall = Instant::now();
    if !args.json {
        outln!(
            "kitchen-sim sweep: scene {}, {} runs{} from seed {}, boxes shifted up to {:.0} mm and turned up to {:.1} deg, {} workers",
            scene.spec.name,
            args.runs,
            shard.map_or(String::new(), |(k, n)| format!(" (shard {k}/{n}: {} of them)", picked.len())),
            args.seed,
            args.shift * 1e3,
            args.turn,
            jobs
        );
    }
    let outcomes = super::parallel::run_indexed(picked.len(), jobs, &cancel, |k| {
        let i = picked[k];
        let r = one_run(&scene, args, i, &cancel);
        match &r {
            Ok(r) if !r.success => {
                failures.fetch_add(1, Ordering::SeqCst);
                let line = format!(
                    "  run {i} failed: {}\n    to replay it: kitchen-sim --scene {} --seed {} --shift {} --turn {} --record run.rrd",
                    r.reason,
                    args.scene.display(),
                    r.seed,
                    args.shift,
                    args.turn
                );
                if bar.is_hidden() {
                    if !args.json {
                        outln!("{line}");
                    }
                } else {
                    bar.println(line);
                }
            }
            Ok(_) => {}
            // An error (not a failed run) stops the sweep.
            Err(_) => cancel.store(true, Ordering::SeqCst),
        }
        bar.set_message(format!("{} failed", failures.load(Ordering::SeqCst)));
        bar.inc(1);
        r
    });
    bar.finish_and_clear();
    let mut results = Vec::with_capacity(picked.len());
    for (k, r) in outcomes.into_iter().enumerate() {
        let i = picked[k];
        match r {
            None => {}
            Some(Ok(r)) => results.push(r?),
            // A run that panicked is one failed run; the others stand.
            Some(Err(panic)) => results.push(RunResult {
                record: Record {
                    run: i,
                    seed: args.seed.wrapping_add(i as u64),
                    success: false,
                    cause: "internal error".into(),
                    reason: panic,
                    actions: 0,
                    replans: 0,
                    robot_contacts: 0,
                    max_tracking_error: 0.0,
                    sim_time: 0.0,
                    state_hash: String::new(),
                },
                wall_time: 0.0,
                real_time_factor: 0.0,
            }),
        }
    }
    let total_wall = wall.elapsed().as_secs_f64();
    let ok = results.iter().filter(|r| r.success).count();
    let mut causes: BTreeMap<String, usize> = BTreeMap::new();
    for r in results.iter().filter(|r| !r.success) {
        *causes.entry(r.cause.clone()).or_default() += 1;
    }
    let walls: Vec<f64> = results.iter().map(|r| r.wall_time).collect();
    let rtfs: Vec<f64> = results.iter().map(|r| r.real_time_factor).collect();
    let sims: Vec<f64> = results.iter().map(|r| r.sim_time).collect();
    let interrupted = results.len() < picked.len();
    let (id, build) = (sweep_id(&scene, args), kitchen_sim::regress::build_id());
    let rows: Vec<Row> = results.iter().map(|r| Row::of(r, args.runs, &id, &build)).collect();
    if let Some(p) = &args.jsonl {
        super::shard::write_rows(p, &rows)?;
    }
    if args.json {
        let v = serde_json::json!({
            "scene": scene.spec.name,
            "runs": args.runs,
            "completed": results.len(),
            "interrupted": interrupted,
            "successes": ok,
            "failures": results.len() - ok,
            "causes": causes,
            "shift_m": args.shift,
            "turn_deg": args.turn,
            "workers": jobs,
            "total_wall_time": total_wall,
            "median_wall_time": median(walls.clone()),
            "median_sim_time": median(sims.clone()),
            "median_real_time_factor": median(rtfs.clone()),
            "results": results,
        });
        outln!("{}", serde_json::to_string_pretty(&v).context("writing JSON")?);
    } else {
        print_counts(&rows, picked.len(), interrupted);
        outln!(
            "  per run: wall time median {:.2} s (p95 {:.2} s), sim time median {:.1} s, real-time factor median {:.1}x",
            median(walls.clone()),
            percentile(walls, 0.95),
            median(sims),
            median(rtfs)
        );
        outln!(
            "  replans: {} runs needed any; robot contacts with fixtures: {} runs had any",
            results.iter().filter(|r| r.replans > 0).count(),
            results.iter().filter(|r| r.robot_contacts > 0).count()
        );
        outln!("  total wall time {total_wall:.1} s on {jobs} workers");
    }
    Ok(if ok == picked.len() && !interrupted { ExitCode::SUCCESS } else { ExitCode::from(EXIT_FAILED) })
}
