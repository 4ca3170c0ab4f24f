//! `kitchen-sim [--scene S] [--record F] [--seed N] [--duration S]`: the main run.

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;

use kitchen_sim::record::{Recorder, Sink, rerun_sink::RerunSink};
use kitchen_sim::run::{RunOptions, run_sweep};
use kitchen_sim::scene::Scene;
use kitchen_sim::sim::Sim;

use super::{EXIT_FAILED, RunArgs};

/// Installs a Ctrl-C / SIGTERM handler that raises a flag the run polls, so recordings are finished on exit.
pub fn cancel_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    // A second handler cannot be installed in the same process; that only happens in tests.
    let _ = ctrlc::set_handler(move || f.store(true, Ordering::SeqCst));
    flag
}

pub fn run(args: &RunArgs) -> anyhow::Result<ExitCode> {
    if !(args.duration.is_finite() && args.duration > 0.0) {
        anyhow::bail!("--duration must be a positive number of seconds, got {}", args.duration);
    }
    let scene = Scene::load(&args.scene).with_context(|| format!("loading scene {}", args.scene.display()))?;
    let mut sim = Sim::new(&scene).with_context(|| format!("building the simulation of {}", args.scene.display()))?;
    let mut sinks: Vec<Box<dyn Sink>> = Vec::new();
    if let Some(path) = &args.record {
        sinks.push(Box::new(
            RerunSink::create(path, args.seed).with_context(|| format!("creating {}", path.display()))?,
        ));
    }
    let mut rec = Recorder::for_sim(sinks, &scene, &sim, args.record_rate);
    let cancel = cancel_flag();
    println!(
        "kitchen-sim: scene {} ({}), seed {}, {:.2} s of sim at dt = {:.5} s",
        scene.spec.name,
        args.scene.display(),
        args.seed,
        args.duration,
        sim.dt()
    );
    let opts = RunOptions { duration: args.duration, seed: args.seed, ..Default::default() };
    let report = run_sweep(&mut sim, &mut rec, &opts, &cancel, |line| println!("  {line}"));
    let rec_result = rec.finish(&report.outcome);
    println!("summary:");
    println!("  result: {} ({})", if report.outcome.success { "ok" } else { "FAILED" }, report.outcome.reason);
    for l in &report.outcome.summary {
        println!("  {l}");
    }
    println!("  state hash {:016x}", report.state_hash);
    for p in rec.paths() {
        println!("  recording: {} ({} frames)", p.display(), rec.frames());
    }
    rec_result.context("finishing the recording")?;
    Ok(if report.outcome.success { ExitCode::SUCCESS } else { ExitCode::from(EXIT_FAILED) })
}
