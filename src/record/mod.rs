//! Recording: one [`Recorder`] that the simulation loop, planners and executor report to, fanning out to
//! several [`Sink`]s (Rerun `.rrd`, MCAP). The recorder samples the simulation at a configurable rate of sim
//! time, owns the scene's geometry description, and makes sure every sink is finished exactly once, whatever
//! way the run ends.

pub mod blueprint;
pub mod geometry;
pub mod inspect;
pub mod mcap_sink;
pub mod points;
pub mod rerun_sink;
pub mod rr;
pub mod rrd_file;

use std::path::PathBuf;

use crate::math::{DVec3, Iso};
use crate::sim::Sim;

pub use geometry::{Body, Geometry, SceneGeometry};

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot write recording {path}: {message}")]
    Write { path: PathBuf, message: String },
}

/// What a recording is of: its name and properties say so, and its id is unique to the run.
#[derive(Clone, Debug, Default)]
pub struct RunInfo {
    /// The scene's name.
    pub scene: String,
    /// The motion planner (`rrt-connect`, `trajopt`, ...).
    pub motion: String,
    pub seed: u64,
}

impl RunInfo {
    /// "kitchen, rrt-connect, seed 0".
    pub fn name(&self) -> String {
        format!("{}, {}, seed {}", self.scene, self.motion, self.seed)
    }

    /// A recording id unique to this run (the viewer merges recordings that share an id): the scene, planner
    /// and seed, then the wall clock and process id.
    pub fn unique_id(&self) -> String {
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
        format!("{}-{}-seed{}-{nanos:x}-{}", self.scene, self.motion, self.seed, std::process::id())
    }
}

/// Severity of a text log line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    Info,
    Warn,
    Error,
    Debug,
}

impl Level {
    pub fn as_str(&self) -> &'static str {
        match self {
            Level::Info => "INFO",
            Level::Warn => "WARN",
            Level::Error => "ERROR",
            Level::Debug => "DEBUG",
        }
    }
}

/// Whether a polyline is a plan or what the robot did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PathKind {
    Planned,
    Executed,
}

/// Something that happened, at the recorder's current time.
#[derive(Clone, Debug)]
pub enum Event<'a> {
    /// A line of the text log.
    Log { level: Level, text: &'a str },
    /// The task plan, one action per entry.
    Plan { actions: &'a [String] },
    /// An action started.
    ActionStart { index: usize, action: &'a str },
    /// An action finished.
    ActionEnd { index: usize, action: &'a str, ok: bool, detail: &'a str },
    /// A TCP polyline (world frame).
    Path { name: &'a str, kind: PathKind, points: &'a [DVec3] },
    /// A search tree drawn as segments (world frame).
    Tree { name: &'a str, segments: &'a [[DVec3; 2]] },
    /// The symbolic state (true facts) after an action.
    State { facts: &'a [String] },
    /// The hand took hold of `object` (`held`), or let it go. `grasp` is the tool frame in the object's frame at
    /// that instant.
    Grasp { object: &'a str, held: bool, grasp: Iso },
}

/// The moving state at one logged instant.
#[derive(Clone, Debug, Default)]
pub struct Frame {
    pub step: u64,
    pub time: f64,
    /// World poses of the moving bodies, indexed like [`SceneGeometry::moving`].
    pub poses: Vec<Iso>,
    /// Scalar values, named by [`SceneGeometry::scalar_names`].
    pub scalars: Vec<f64>,
}

/// How a run ended.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub success: bool,
    /// One line: what happened.
    pub reason: String,
    /// Free-form summary lines.
    pub summary: Vec<String>,
}

/// A destination for recordings.
pub trait Sink {
    /// A short name for messages (`rerun`, `mcap`).
    fn name(&self) -> &'static str;
    /// The output path.
    fn path(&self) -> &std::path::Path;
    /// Called once with the static scene before any frame.
    fn begin(&mut self, scene: &SceneGeometry) -> Result<(), RecordError>;
    /// A sampled frame.
    fn frame(&mut self, scene: &SceneGeometry, frame: &Frame) -> Result<(), RecordError>;
    /// An event at (`step`, `time`).
    fn event(&mut self, step: u64, time: f64, event: &Event<'_>) -> Result<(), RecordError>;
    /// Writes the outcome and finishes the file (footer, summary section). Called exactly once.
    fn finish(&mut self, step: u64, time: f64, outcome: &Outcome) -> Result<(), RecordError>;
}

/// Fans out to every sink; samples the simulation at `rate_hz` of sim time.
pub struct Recorder {
    sinks: Vec<Box<dyn Sink>>,
    scene: SceneGeometry,
    period: f64,
    next_time: f64,
    step: u64,
    time: f64,
    finished: bool,
    frames: u64,
    /// The first error a sink returned; later errors of that sink are not repeated.
    error: Option<RecordError>,
    /// Per sink: whether it has failed (its file is then not written).
    failed: Vec<bool>,
    /// The object in the hand at the last sample, and the tool frame in its frame.
    held: Option<(String, Iso)>,
}

impl Recorder {
    /// A recorder with no sinks (records nothing, costs nothing).
    pub fn disabled() -> Recorder {
        Recorder::new(Vec::new(), SceneGeometry::default(), 60.0)
    }

    pub fn new(sinks: Vec<Box<dyn Sink>>, scene: SceneGeometry, rate_hz: f64) -> Recorder {
        let period = if rate_hz > 0.0 { 1.0 / rate_hz } else { f64::INFINITY };
        let failed = vec![false; sinks.len()];
        Recorder {
            sinks,
            scene,
            period,
            next_time: 0.0,
            step: 0,
            time: 0.0,
            finished: false,
            frames: 0,
            error: None,
            failed,
            held: None,
        }
    }

    /// A recorder for a simulation: its geometry comes from the scene and the sim's robot.
    pub fn for_sim(sinks: Vec<Box<dyn Sink>>, scene: &crate::scene::Scene, sim: &Sim, rate_hz: f64) -> Recorder {
        let geometry = SceneGeometry::from_sim(scene, sim);
        let mut r = Recorder::new(sinks, geometry, rate_hz);
        r.begin();
        r
    }

    pub fn is_enabled(&self) -> bool {
        !self.sinks.is_empty()
    }

    /// Output paths of the sinks.
    pub fn paths(&self) -> Vec<PathBuf> {
        self.sinks.iter().map(|s| s.path().to_path_buf()).collect()
    }

    /// The first write error a sink reported (the run should stop: the file will not be written).
    pub fn error(&self) -> Option<&RecordError> {
        self.error.as_ref()
    }

    /// Frames logged so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The files written, once finished: the paths of the sinks that did not fail.
    pub fn written(&self) -> Vec<PathBuf> {
        self.sinks.iter().zip(&self.failed).filter(|(_, f)| !**f).map(|(s, _)| s.path().to_path_buf()).collect()
    }

    fn each(&mut self, mut f: impl FnMut(&mut dyn Sink, &SceneGeometry) -> Result<(), RecordError>) {
        for (s, failed) in self.sinks.iter_mut().zip(self.failed.iter_mut()) {
            // Only finishing decides whether a file was written; a failed sink is not asked again.
            if *failed {
                continue;
            }
            if let Err(e) = f(s.as_mut(), &self.scene) {
                *failed = self.finished;
                if self.error.is_none() {
                    self.error = Some(e);
                }
            }
        }
    }

    fn begin(&mut self) {
        self.each(|s, g| s.begin(g));
    }

    /// Samples the simulation if a logging period has passed (or `force`).
    pub fn sample(&mut self, sim: &Sim, force: bool) {
        if self.sinks.is_empty() || self.finished {
            return;
        }
        let t = sim.time();
        self.step = sim.steps();
        self.time = t;
        if self.held.as_ref().map(|h| h.0.as_str()) != sim.grasped() {
            self.grasp_changed(sim);
        }
        if !force && t + 1e-9 < self.next_time {
            return;
        }
        self.next_time = t + self.period;
        let frame = self.scene.frame(sim);
        self.frames += 1;
        self.each(|s, g| s.frame(g, &frame));
    }

    /// Records the hand letting go of what it held, and taking hold of what it holds now.
    fn grasp_changed(&mut self, sim: &Sim) {
        if let Some((object, grasp)) = self.held.take() {
            self.event(Event::Grasp { object: &object, held: false, grasp });
        }
        if let Some(object) = sim.grasped().map(str::to_string) {
            let grasp = sim.body_pose(&object).map(|p| p.inverse() * sim.tcp_pose()).unwrap_or(Iso::IDENTITY);
            self.event(Event::Grasp { object: &object, held: true, grasp });
            self.held = Some((object, grasp));
        }
    }

    /// Records an event at the last sampled time.
    pub fn event(&mut self, event: Event<'_>) {
        if self.sinks.is_empty() || self.finished {
            return;
        }
        let (step, time) = (self.step, self.time);
        self.each(|s, _| s.event(step, time, &event));
    }

    /// Records a log line.
    pub fn log(&mut self, level: Level, text: &str) {
        self.event(Event::Log { level, text });
    }

    /// Updates the recorder's clock without logging a frame (for events between samples).
    pub fn set_clock(&mut self, sim: &Sim) {
        self.step = sim.steps();
        self.time = sim.time();
    }

    /// Finishes every sink (once). Returns the first error any sink reported during the run.
    pub fn finish(&mut self, outcome: &Outcome) -> Result<(), RecordError> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        let (step, time) = (self.step, self.time);
        self.each(|s, _| s.finish(step, time, outcome));
        match self.error.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        // A recorder dropped without an outcome (an early return, a panic unwinding) still finishes its files.
        if !self.finished {
            let _ = self.finish(&Outcome {
                success: false,
                reason: "the run ended without reporting an outcome".into(),
                summary: Vec::new(),
            });
        }
    }
}
