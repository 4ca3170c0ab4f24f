//! `kitchen-sim [--scene S] [--record F] [--seed N] [--motion M] [--inject FAULT]`: plans and executes the
//! scene's task in the simulation.

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;

use kitchen_sim::exec::{ExecOptions, Recorded, run_recorded};
use kitchen_sim::output::{Claims, OutputKind};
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

/// The scene's own files, as inputs an output must not overwrite.
pub fn scene_inputs(claims: &mut Claims, scene: &Scene) {
    claims.input("scene", &scene.path);
    for b in &scene.bases {
        claims.input("base scene", b);
    }
    claims.input("URDF", &scene.resolve(&scene.spec.robot.urdf));
    if let Some(p) = &scene.spec.pddl {
        claims.input("PDDL domain", &scene.resolve(&p.domain));
        claims.input("PDDL problem", &scene.resolve(&p.problem));
    }
}

/// Which recording a path is: MCAP if it ends in `.mcap` or was given to `--mcap`, Rerun otherwise.
fn output_kind(args: &RunArgs, path: &std::path::Path) -> OutputKind {
    let is_mcap = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
    if is_mcap || args.mcap.as_deref() == Some(path) { OutputKind::Mcap } else { OutputKind::Rerun }
}

pub fn run(args: &RunArgs) -> anyhow::Result<ExitCode> {
    // First, so a signal at any moment from here on ends the run with finished recordings.
    let cancel = cancel_flag();
    let mut scene = Scene::load(&args.scene).with_context(|| format!("loading scene {}", args.scene.display()))?;
    if args.shift > 0.0 || args.turn > 0.0 {
        scene = scene.perturbed(args.seed, args.shift, args.turn.to_radians());
    }
    for w in &scene.warnings {
        eprintln!("warning: {}: {w}", args.scene.display());
    }
    // Every output is checked against the inputs and each other before anything is created.
    let mut claims = Claims::new();
    scene_inputs(&mut claims, &scene);
    for path in args.record.iter().chain(args.mcap.iter()) {
        claims.output(path, output_kind(args, path))?;
    }
    let sim = Sim::new(&scene).with_context(|| format!("building the simulation of {}", args.scene.display()))?;
    let mut sinks: Vec<Box<dyn Sink>> = Vec::new();
    let run_info = kitchen_sim::record::RunInfo {
        scene: scene.spec.name.clone(),
        motion: args.motion.name().into(),
        seed: args.seed,
    };
    for path in args.record.iter().chain(args.mcap.iter()) {
        let sink: Box<dyn Sink> = match output_kind(args, path) {
            OutputKind::Mcap => {
                Box::new(McapSink::create(path).with_context(|| format!("creating {}", path.display()))?)
            }
            _ => Box::new(RerunSink::create(path, &run_info).with_context(|| format!("creating {}", path.display()))?),
        };
        sinks.push(sink);
    }
    let mut rec = Recorder::for_sim(sinks, &scene, &sim, args.record_rate);
    outln!(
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
        run_recorded(&scene, sim, &mut rec, opts, &cancel, |line| outln!("  {line}"), |_, _| ())
            .with_context(|| format!("preparing the task of {}", args.scene.display()))?;
    outln!("summary: {} ({})", if report.success { "SUCCESS" } else { "FAILURE" }, report.reason);
    for l in report.summary() {
        outln!("  {l}");
    }
    outln!("  final state: {}", report.final_facts.join(" "));
    outln!("  state hash {:016x}", report.state_hash);
    let written = rec.written();
    for p in rec.paths() {
        if written.contains(&p) {
            outln!("  recording: {} ({} frames)", p.display(), rec.frames());
        } else {
            outln!("  recording: {} NOT written (see the error below)", p.display());
        }
    }
    rec_result.context("finishing the recording")?;
    Ok(if report.success { ExitCode::SUCCESS } else { ExitCode::from(EXIT_FAILED) })
}
