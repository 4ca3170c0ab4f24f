//! `kitchen-sim [--scene S] [--record F] [--seed N] [--motion M] [--inject FAULT]`: plans and executes the
//! scene's task in the simulation.

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;

use kitchen_sim::exec::{ExecOptions, Recorded, run_recorded};
use kitchen_sim::record::{Recorder, Sink, mcap_sink::McapSink, rerun_sink::RerunSink};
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
    let mut scene = Scene::load(&args.scene).with_context(|| format!("loading scene {}", args.scene.display()))?;
    if args.shift > 0.0 || args.turn > 0.0 {
        scene = scene.perturbed(args.seed, args.shift, args.turn.to_radians());
    }
    for w in &scene.warnings {
        eprintln!("warning: {}: {w}", args.scene.display());
    }
    let sim = Sim::new(&scene).with_context(|| format!("building the simulation of {}", args.scene.display()))?;
    let mut sinks: Vec<Box<dyn Sink>> = Vec::new();
    let is_mcap = |p: &std::path::Path| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
    for path in args.record.iter().chain(args.mcap.iter()) {
        let sink: Box<dyn Sink> = if is_mcap(path) || args.mcap.as_ref() == Some(path) {
            Box::new(McapSink::create(path).with_context(|| format!("creating {}", path.display()))?)
        } else {
            Box::new(RerunSink::create(path, args.seed).with_context(|| format!("creating {}", path.display()))?)
        };
        sinks.push(sink);
    }
    let mut rec = Recorder::for_sim(sinks, &scene, &sim, args.record_rate);
    let cancel = cancel_flag();
    println!(
        "kitchen-sim: scene {} ({}), seed {}, motion {:?}{}{}",
        scene.spec.name,
        args.scene.display(),
        args.seed,
        args.motion,
        if args.shift > 0.0 || args.turn > 0.0 {
            format!(", boxes shifted up to {:.0} mm and turned up to {:.1} deg", args.shift * 1e3, args.turn)
        } else {
            String::new()
        },
        args.inject.map(|f| format!(", injecting {f:?}")).unwrap_or_default()
    );
    let opts = ExecOptions {
        seed: args.seed,
        motion: args.motion,
        inject: args.inject,
        record_trees: args.debug,
        sim_time_limit: args.sim_time_limit,
        ..Default::default()
    };
    let Recorded { report, recording: rec_result, .. } =
        run_recorded(&scene, sim, &mut rec, opts, &cancel, |line| println!("  {line}"), |_, _| ())
            .with_context(|| format!("preparing the task of {}", args.scene.display()))?;
    println!("summary: {} ({})", if report.success { "SUCCESS" } else { "FAILURE" }, report.reason);
    for l in report.summary() {
        println!("  {l}");
    }
    println!("  final state: {}", report.final_facts.join(" "));
    println!("  state hash {:016x}", report.state_hash);
    for p in rec.paths() {
        println!("  recording: {} ({} frames)", p.display(), rec.frames());
    }
    rec_result.context("finishing the recording")?;
    Ok(if report.success { ExitCode::SUCCESS } else { ExitCode::from(EXIT_FAILED) })
}
