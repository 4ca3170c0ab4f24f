//! Simulation regression testing: scenario files ([`scenario`]) are run ([`run_scenario`]), their outcomes
//! ([`Observed`]) compared with the stored expectations within tolerances ([`check()`]), and expectations
//! rewritten from current results on request ([`bless`]).
//!
//! The determinism guard compares the final state hash only for the build it was recorded with: the
//! [`build_id`] names what changes floating-point results (target, profile, cargo features, float-relevant
//! target features), so a different build is reported as such rather than as a regression.

pub mod bless;
pub mod check;
pub mod scenario;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

pub use check::{Finding, check};
pub use scenario::{Scenario, ScenarioSpec};

use crate::exec::{ExecOptions, Recorded, run_recorded};
use crate::record::{Recorder, Sink, rerun_sink::RerunSink};
use crate::scene::Scene;
use crate::sim::Sim;

/// Why a scenario could not be loaded or run.
#[derive(Debug, thiserror::Error)]
pub enum RegressError {
    #[error("cannot read {path}: {error}")]
    Io {
        path: PathBuf,
        /// The reason (in the message itself, so an error chain does not repeat it).
        error: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: field `{field}`: {reason}")]
    Invalid { path: PathBuf, field: String, reason: String },
    #[error("{path}: {message}")]
    Run { path: PathBuf, message: String },
}

/// What changes the bits of a run: the target, the profile, this crate's cargo features and the
/// floating-point-relevant target features; and the state hash's algorithm, which changes the hash itself.
pub fn build_id() -> String {
    let mut features: Vec<&str> = Vec::new();
    if cfg!(feature = "enhanced-determinism") {
        features.push("enhanced-determinism");
    }
    let mut target: Vec<&str> = Vec::new();
    for (on, name) in [
        (cfg!(target_feature = "fma"), "fma"),
        (cfg!(target_feature = "avx"), "avx"),
        (cfg!(target_feature = "avx2"), "avx2"),
        (cfg!(target_feature = "avx512f"), "avx512f"),
        (cfg!(target_feature = "neon"), "neon"),
    ] {
        if on {
            target.push(name);
        }
    }
    format!(
        "{}-{} {} features=[{}] target-features=[{}] hash={}",
        std::env::consts::ARCH,
        std::env::consts::OS,
        if cfg!(debug_assertions) { "debug" } else { "release" },
        features.join(","),
        target.join(","),
        crate::sim::state::HASH_ALGORITHM
    )
}

/// The measured outcome of one scenario run.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Observed {
    pub success: bool,
    pub reason: String,
    pub plan: Vec<String>,
    /// Whether the plan is valid for the scene's problem (checked by the PDDL validator; `None` when the run
    /// replanned, or planned from a perceived start that differs from the problem's).
    pub plan_valid: Option<bool>,
    pub replans: usize,
    pub sim_time: f64,
    pub wall_time: f64,
    pub contacts: usize,
    pub max_tracking_error: f64,
    /// Box -> (position, the place it is in).
    pub bodies: BTreeMap<String, ([f64; 3], Option<String>)>,
    /// Drawer -> (position along its joint, closed).
    pub drawers: BTreeMap<String, (f64, bool)>,
    pub state_hash: u64,
    pub build: String,
}

/// The scenario's scene, with its problem override and perturbation applied.
fn scene_of(s: &Scenario) -> Result<Scene, RegressError> {
    let path = s.resolve(&s.spec.scene);
    let mut scene =
        Scene::load(&path).map_err(|e| RegressError::Run { path: s.path.clone(), message: format!("scene: {e}") })?;
    if let Some(p) = &s.spec.problem {
        let problem = s.resolve(p);
        if !problem.is_file() {
            return Err(RegressError::Invalid {
                path: s.path.clone(),
                field: "problem".into(),
                reason: format!("{} is not a file", problem.display()),
            });
        }
        let pddl = scene.spec.pddl.as_mut().ok_or_else(|| RegressError::Invalid {
            path: s.path.clone(),
            field: "problem".into(),
            reason: format!("the scene {} has no [pddl] section to give a problem to", path.display()),
        })?;
        pddl.problem = std::fs::canonicalize(&problem).unwrap_or(problem);
    }
    if s.spec.shift > 0.0 || s.spec.turn > 0.0 {
        scene = scene.perturbed(s.spec.seed, s.spec.shift, s.spec.turn.to_radians());
    }
    Ok(scene)
}

/// Runs a scenario, recording it to `recording` (a .rrd) if given.
pub fn run_scenario(s: &Scenario, recording: Option<&Path>, cancel: &AtomicBool) -> Result<Observed, RegressError> {
    let run_err = |message: String| RegressError::Run { path: s.path.clone(), message };
    let scene = scene_of(s)?;
    let sim = Sim::new(&scene).map_err(|e| run_err(format!("building the simulation: {e}")))?;
    let mut sinks: Vec<Box<dyn Sink>> = Vec::new();
    if let Some(p) = recording {
        sinks.push(Box::new(
            RerunSink::create(
                p,
                &crate::record::RunInfo {
                    scene: scene.spec.name.clone(),
                    motion: s.motion.name().into(),
                    seed: s.spec.seed,
                },
            )
            .map_err(|e| run_err(format!("recording: {e}")))?,
        ));
    }
    let mut rec = Recorder::for_sim(sinks, &scene, &sim, 60.0);
    let opts = ExecOptions {
        seed: s.spec.seed,
        motion: s.motion,
        inject: s.inject,
        sim_time_limit: s.spec.sim_time_limit,
        ..Default::default()
    };
    let Recorded { report, after: (plan_valid, sim), recording } = run_recorded(
        &scene,
        sim,
        &mut rec,
        opts,
        cancel,
        |_| {},
        |ex, report| {
            let (domain, problem) = ex.pddl();
            // The plan is the problem's own only when the run neither replanned nor found the start other
            // than the problem says.
            let own = report.replans == 0 && report.start_differences.is_empty();
            let plan_valid = own.then(|| plan_is_valid(domain, problem, &report.plan));
            (plan_valid, ex.into_sim())
        },
    )
    .map_err(|e| run_err(format!("preparing the task: {e}")))?;
    recording.map_err(|e| run_err(format!("finishing the recording: {e}")))?;
    let mut drawers = BTreeMap::new();
    for d in sim.drawer_names() {
        let p = sim.drawer_position(&d).map_err(|e| run_err(e.to_string()))?;
        let c = sim.drawer_closed(&d).map_err(|e| run_err(e.to_string()))?;
        drawers.insert(d, (p, c));
    }
    Ok(Observed {
        success: report.success,
        reason: report.reason.clone(),
        plan: report.plan.clone(),
        plan_valid,
        replans: report.replans,
        sim_time: report.sim_time,
        wall_time: report.wall_time,
        contacts: report.contacts.len(),
        max_tracking_error: report.max_tracking_error,
        bodies: report.boxes.iter().map(|(n, p, place)| (n.clone(), (*p, place.clone()))).collect(),
        drawers,
        state_hash: report.state_hash,
        build: build_id(),
    })
}

/// Whether a plan (IPC text, one action per entry) is valid for the domain and problem.
fn plan_is_valid(domain: &crate::pddl::Domain, problem: &crate::pddl::Problem, plan: &[String]) -> bool {
    crate::pddl::plan::parse_plan(&plan.join("\n"), "the executed plan")
        .is_ok_and(|steps| crate::pddl::validate::validate(domain, problem, &steps).is_ok())
}
