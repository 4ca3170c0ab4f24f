//! Execution: the activity plan carried out by the simulated robot, action by action, until the goal holds
//! physically.
//!
//! The [`Executor`] owns the simulation during a run. It parks the base where every manipulation pose is
//! reachable ([`base`]), then runs one skill per PDDL action ([`skills`]): each is a short sequence of
//! motion-planning queries ([`planning`]), straight Cartesian moves and gripper commands, executed by the arm's
//! joint motors tracking time-parameterized trajectories ([`trajectory`]). After every action the monitor reads
//! the symbolic state off the simulation ([`world`]) and checks the action's effects; on a mismatch it replans
//! from the perceived state (a bounded number of times). Everything is reported to the recorder.

pub mod base;
pub mod grasp;
pub mod planning;
mod skills;
pub use crate::motion::trajectory;
pub mod world;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::math::{DVec3, Iso};
use crate::motion::PlannerKind;
use crate::pddl::ast::{Atom, Domain, Literal, Problem, Term};
use crate::pddl::{self, PlanOptions, PlanOutcome, PlanStep};
use crate::record::{Event, Level, Outcome, PathKind, Recorder};
use crate::robot::RobotModel;
use crate::scene::Scene;
use crate::sim::{BodyKind, Sim};

use trajectory::{Limits, Trajectory, time_parameterize};
use world::{World, format_facts};

/// A robot link this close to something it may not touch has touched it (m).
pub const CONTACT_GAP: f64 = 0.0005;

/// Why execution could not proceed.
#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    #[error("binding the task to the scene: {0}")]
    Binding(String),
    #[error(transparent)]
    Pddl(#[from] pddl::PddlError),
    #[error("interrupted at t = {0:.3} s")]
    Interrupted(f64),
    #[error("the run exceeded its simulated time limit of {0:.0} s")]
    TimeLimit(f64),
    #[error("the simulation went unstable: {0}")]
    Unstable(String),
}

/// Faults to inject, for testing the monitor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fault {
    /// The box slips out of the hand right after the first pick-up.
    SlipAfterPick,
    /// The drawer sticks during the first attempt to open it.
    DrawerStuck,
}

/// How joint-space motions are planned.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MotionKind {
    RrtConnect,
    Rrt,
    RrtStar,
    /// Trajectory optimization (collision-aware, sequential convex programming), seeded by RRT-Connect.
    Trajopt,
}

impl MotionKind {
    pub fn planner(self) -> PlannerKind {
        match self {
            MotionKind::Rrt => PlannerKind::Rrt,
            MotionKind::RrtStar => PlannerKind::RrtStar,
            MotionKind::RrtConnect | MotionKind::Trajopt => PlannerKind::RrtConnect,
        }
    }
}

/// Options of a run.
#[derive(Clone, Debug)]
pub struct ExecOptions {
    pub seed: u64,
    pub motion: MotionKind,
    pub inject: Option<Fault>,
    /// Replans allowed after mismatches.
    pub max_replans: usize,
    /// Fraction of the joint velocity and acceleration limits used by free motions.
    pub speed: f64,
    /// Record the planners' search trees.
    pub record_trees: bool,
    /// Give up after this much simulated time (s).
    pub sim_time_limit: f64,
    /// Keep every joint-space planning query (for benchmarks: `Executor::queries`).
    pub collect_queries: bool,
}

/// A joint-space planning query as the executor posed it: the collision model without margin (the carried box
/// attached), the start and the goal.
#[derive(Clone, Debug)]
pub struct MotionQuery {
    pub name: String,
    pub checker: crate::collision::CollisionChecker,
    pub start: Vec<f64>,
    pub goal: Vec<f64>,
}

impl Default for ExecOptions {
    fn default() -> Self {
        ExecOptions {
            seed: 0,
            motion: MotionKind::RrtConnect,
            inject: None,
            max_replans: 3,
            speed: 0.5,
            record_trees: false,
            sim_time_limit: 600.0,
            collect_queries: false,
        }
    }
}

/// One executed action.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ActionRecord {
    pub index: usize,
    pub action: String,
    pub ok: bool,
    pub detail: String,
    pub sim_time: f64,
    pub wall_time: f64,
    /// Largest joint tracking error while the action's trajectories were followed (rad).
    pub max_tracking_error: f64,
}

/// A contact of the robot with something it should not touch.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ContactEvent {
    pub time: f64,
    pub robot_link: String,
    pub other: String,
    pub depth: f64,
    pub force: f64,
}

/// What a run did.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ExecReport {
    pub plan: Vec<String>,
    pub actions: Vec<ActionRecord>,
    pub replans: usize,
    pub success: bool,
    pub reason: String,
    pub sim_time: f64,
    pub wall_time: f64,
    pub steps: u64,
    pub base_pose: [f64; 3],
    /// Largest joint tracking error while following trajectories (rad).
    pub max_tracking_error: f64,
    pub contacts: Vec<ContactEvent>,
    pub final_facts: Vec<String>,
    /// Where each box ended up: (name, position, place it rests in).
    pub boxes: Vec<(String, [f64; 3], Option<String>)>,
    pub state_hash: u64,
    /// Arm motions planned in joint space, and how many of them trajectory optimization replaced.
    pub arm_motions: usize,
    pub optimized: usize,
}

impl ExecReport {
    pub fn real_time_factor(&self) -> f64 {
        self.sim_time / self.wall_time.max(1e-9)
    }

    /// Summary lines for the console and the recording.
    pub fn summary(&self) -> Vec<String> {
        let mut v = vec![format!(
            "plan ({} actions, {} replans; per action: result, sim time, wall time, largest joint tracking error):",
            self.plan.len(),
            self.replans
        )];
        for a in &self.actions {
            v.push(format!(
                "  {:>2}. {:<55} {:<6} {:>6.2} s sim {:>6.3} s wall {:>5.1} mrad  {}",
                a.index + 1,
                a.action,
                if a.ok { "ok" } else { "FAILED" },
                a.sim_time,
                a.wall_time,
                a.max_tracking_error * 1e3,
                a.detail
            ));
        }
        v.push(format!(
            "sim time {:.2} s, {} steps, wall time {:.2} s, real-time factor {:.1}x",
            self.sim_time,
            self.steps,
            self.wall_time,
            self.real_time_factor()
        ));
        v.push(format!(
            "base parked at ({:.3}, {:.3}, yaw {:.3}); max joint tracking error {:.2e} rad",
            self.base_pose[0], self.base_pose[1], self.base_pose[2], self.max_tracking_error
        ));
        for (name, p, place) in &self.boxes {
            v.push(format!(
                "{name} at ({:.3}, {:.3}, {:.3}): {}",
                p[0],
                p[1],
                p[2],
                place.as_deref().map_or("in no place".to_string(), |p| format!("in {p}"))
            ));
        }
        v.push(format!(
            "arm motions planned in joint space: {}, replaced by optimized trajectories: {}",
            self.arm_motions, self.optimized
        ));
        v.push(format!("robot contacts with fixtures or other bodies: {}", self.contacts.len()));
        for c in self.contacts.iter().take(5) {
            v.push(format!(
                "  t = {:.2} s: {} touched {} ({:.1} mm deep, {:.1} N)",
                c.time,
                c.robot_link,
                c.other,
                c.depth * 1e3,
                c.force
            ));
        }
        v
    }
}

/// What the current skill allows the robot to touch (fingers on a handle, on the box being grasped).
#[derive(Clone, Debug, Default)]
struct Allowed {
    bodies: Vec<String>,
}

/// Runs a task in the simulation.
pub struct Executor<'a> {
    scene: &'a Scene,
    sim: Sim,
    model: RobotModel,
    domain: Domain,
    problem: Problem,
    world: World,
    rec: &'a mut Recorder,
    opts: ExecOptions,
    cancel: &'a AtomicBool,
    rng: ChaCha8Rng,
    /// The PDDL place the robot is at.
    robot_place: String,
    /// The symbolic state the plan assumes.
    facts: Vec<Atom>,
    allowed: Allowed,
    contacts: Vec<ContactEvent>,
    max_tracking: f64,
    /// Largest tracking error during the current action (rad).
    action_tracking: f64,
    fault_fired: bool,
    home: Vec<f64>,
    progress: Box<dyn FnMut(&str) + 'a>,
    pending: Option<skills::Pending>,
    /// An error that ends the run, raised inside a skill.
    fatal: Option<ExecError>,
    /// The robot's collision model (built once).
    geometry: crate::collision::RobotGeometry,
    /// Why the last placement search found nothing, when there is more to say than "no spot".
    placement_note: Option<String>,
    /// The planning queries posed so far (with `collect_queries`).
    queries: Vec<MotionQuery>,
    /// Joint-space arm motions planned, and how many trajectory optimization replaced.
    arm_motions: usize,
    optimized: usize,
}

impl<'a> Executor<'a> {
    /// Prepares a run: loads the scene's PDDL task and binds it to the scene.
    pub fn new(
        scene: &'a Scene,
        sim: Sim,
        rec: &'a mut Recorder,
        opts: ExecOptions,
        cancel: &'a AtomicBool,
        progress: impl FnMut(&str) + 'a,
    ) -> Result<Executor<'a>, ExecError> {
        let spec = scene.spec.pddl.as_ref().ok_or_else(|| {
            ExecError::Binding(format!("{} has no [pddl] section naming the domain and problem", scene.path.display()))
        })?;
        let (domain, problem) =
            pddl::load(&scene.resolve(&spec.domain), &scene.resolve(&spec.problem)).map_err(|e| match e {
                pddl::LoadError::Pddl(p) => ExecError::Pddl(p),
                other => ExecError::Binding(other.to_string()),
            })?;
        let world = World::new(scene, &domain, &problem)?;
        let robot_place = problem
            .init
            .iter()
            .find(|a| a.pred == "robot-at")
            .and_then(|a| match a.args.get(1) {
                Some(Term::Obj(o)) => Some(o.clone()),
                _ => None,
            })
            .unwrap_or_else(|| "nowhere".into());
        let model = sim.model().clone();
        let model_for_geometry = model.clone();
        let home = scene.spec.robot.home.clone();
        Ok(Executor {
            scene,
            sim,
            model,
            facts: problem.init.clone(),
            domain,
            problem,
            world,
            rec,
            rng: ChaCha8Rng::seed_from_u64(opts.seed),
            opts,
            cancel,
            robot_place,
            allowed: Allowed::default(),
            contacts: Vec::new(),
            max_tracking: 0.0,
            action_tracking: 0.0,
            fault_fired: false,
            home,
            progress: Box::new(progress),
            pending: None,
            fatal: None,
            geometry: planning::PlanningScene::robot_geometry(scene, &model_for_geometry),
            placement_note: None,
            queries: Vec::new(),
            arm_motions: 0,
            optimized: 0,
        })
    }

    /// The simulation (for inspection after the run).
    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// The task's domain and problem as parsed from the scene's PDDL files.
    pub fn pddl(&self) -> (&Domain, &Problem) {
        (&self.domain, &self.problem)
    }

    /// The planning queries posed during the run (empty unless `collect_queries`).
    pub fn queries(&self) -> &[MotionQuery] {
        &self.queries
    }

    /// Ends the run, handing back the simulation as it is.
    pub fn into_sim(self) -> Sim {
        self.sim
    }

    fn log(&mut self, level: Level, text: &str) {
        self.rec.set_clock(&self.sim);
        self.rec.log(level, text);
    }

    // ----- the step loop ------------------------------------------------------------------------------

    fn step(&mut self) -> Result<(), ExecError> {
        if self.cancel.load(Ordering::Relaxed) {
            return Err(ExecError::Interrupted(self.sim.time()));
        }
        if self.sim.time() > self.opts.sim_time_limit {
            return Err(ExecError::TimeLimit(self.opts.sim_time_limit));
        }
        self.sim.step();
        self.rec.sample(&self.sim, false);
        if self.sim.steps().is_multiple_of(8) {
            self.watch_contacts();
            if self.sim.steps().is_multiple_of(240) {
                self.sim.check_stable().map_err(|e| ExecError::Unstable(e.to_string()))?;
            }
        }
        Ok(())
    }

    fn steps_for(&mut self, seconds: f64) -> Result<(), ExecError> {
        let n = (seconds / self.sim.dt()).round() as usize;
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }

    /// Records contacts between robot links and anything the current skill does not allow.
    fn watch_contacts(&mut self) {
        let grasped = self.sim.grasped().map(|s| s.to_string());
        for c in self.sim.contacts() {
            let (robot_link, other) = if c.a_kind == BodyKind::Robot {
                (&c.a, &c.b)
            } else if c.b_kind == BodyKind::Robot {
                (&c.b, &c.a)
            } else {
                continue;
            };
            // A contact counts from touching on (rapier also lists pairs that are only near each other).
            if c.gap > CONTACT_GAP || self.allowed.bodies.contains(other) || grasped.as_deref() == Some(other.as_str())
            {
                continue;
            }
            if self.contacts.len() < 1000 {
                self.contacts.push(ContactEvent {
                    time: self.sim.time(),
                    robot_link: robot_link.clone(),
                    other: other.clone(),
                    depth: c.depth,
                    force: c.force,
                });
            }
        }
    }

    // ----- motion execution ---------------------------------------------------------------------------

    fn limits(&self, scale: f64) -> Limits {
        Limits {
            velocity: self.model.limits().map(|l| l.velocity * scale).collect(),
            acceleration: self.model.accel_limits.iter().map(|a| a * scale).collect(),
        }
    }

    /// Follows a joint path with the motors (timed within `scale` of the limits). Stops early, returning
    /// `true`, when `stop` says so. Records the planned and executed TCP paths under `name`.
    fn follow(
        &mut self,
        name: &str,
        path: &[Vec<f64>],
        scale: f64,
        stop: Option<&dyn Fn(&Sim) -> bool>,
    ) -> Result<bool, ExecError> {
        if path.len() < 2 {
            return Ok(false);
        }
        let traj: Trajectory = time_parameterize(path, &self.limits(scale), 0.15, self.sim.dt());
        self.follow_trajectory(name, path, traj, stop)
    }

    /// Follows a dense, smooth path (an optimizer's) timed as one spline motion.
    fn follow_smooth(&mut self, name: &str, path: &[Vec<f64>], scale: f64) -> Result<bool, ExecError> {
        if path.len() < 2 {
            return Ok(false);
        }
        let traj = crate::motion::trajectory::time_parameterize_smooth(path, &self.limits(scale), self.sim.dt());
        self.follow_trajectory(name, path, traj, None)
    }

    fn follow_trajectory(
        &mut self,
        name: &str,
        path: &[Vec<f64>],
        traj: Trajectory,
        stop: Option<&dyn Fn(&Sim) -> bool>,
    ) -> Result<bool, ExecError> {
        let root = self.sim.arm_root_pose();
        let planned: Vec<DVec3> =
            traj.q.iter().step_by(12).map(|q| (root * self.model.chain.tip_pose(q)).translation).collect();
        self.rec.set_clock(&self.sim);
        self.rec.event(Event::Path { name, kind: PathKind::Planned, points: &planned });
        let mut executed = Vec::new();
        let (mut q, mut qd) = (vec![0.0; 7], vec![0.0; 7]);
        let t0 = self.sim.time();
        let mut stopped = false;
        let mut k = 0usize;
        let mut local_max = 0.0f64;
        let mut local_at = (0usize, 0.0f64);
        while self.sim.time() - t0 <= traj.duration() {
            traj.sample(self.sim.time() - t0 + self.sim.dt(), &mut q, &mut qd);
            self.sim.set_arm_trajectory_point(&q, &qd);
            self.step()?;
            let errs: Vec<f64> = self.sim.arm_positions().iter().zip(&q).map(|(a, b)| (a - b).abs()).collect();
            let (worst, err) =
                errs.iter().enumerate().fold((0, 0.0f64), |b, (i, e)| if *e > b.1 { (i, *e) } else { b });
            if err > local_max {
                local_max = err;
                local_at = (worst, self.sim.time() - t0);
            }
            if k.is_multiple_of(12) {
                executed.push(self.sim.tcp_pose().translation);
            }
            k += 1;
            if let Some(s) = stop
                && s(&self.sim)
            {
                stopped = true;
                break;
            }
        }
        tracing::debug!(
            "{name}: {:.2} s, max joint tracking error {local_max:.4} rad (joint {} at {:.2} s)",
            traj.duration(),
            local_at.0 + 1,
            local_at.1
        );
        self.max_tracking = self.max_tracking.max(local_max);
        self.action_tracking = self.action_tracking.max(local_max);
        if stopped {
            // Hold where the arm is now.
            let now = self.sim.arm_positions();
            self.sim.set_arm_targets(&now);
        } else {
            let end = path.last().expect("non-empty").clone();
            self.sim.set_arm_targets(&end);
            // Settle: until the arm is within 2 mrad of the end, at most 0.5 s.
            for _ in 0..((0.5 / self.sim.dt()) as usize) {
                let err = self.sim.arm_positions().iter().zip(&end).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                if err < 2e-3 {
                    break;
                }
                self.step()?;
            }
        }
        executed.push(self.sim.tcp_pose().translation);
        self.rec.set_clock(&self.sim);
        self.rec.event(Event::Path { name, kind: PathKind::Executed, points: &executed });
        Ok(stopped)
    }

    /// Commands the fingers to an opening and waits until they get there or stall (at most `max_time`).
    fn gripper(&mut self, opening: f64, max_time: f64) -> Result<(), ExecError> {
        self.sim.set_gripper_target(opening);
        let n = (max_time / self.sim.dt()) as usize;
        let mut still = 0;
        for _ in 0..n {
            self.step()?;
            let f = self.sim.finger_positions();
            let v = self.sim.finger_velocities();
            if (f[0] - opening).abs() < 1e-3 && (f[1] - opening).abs() < 1e-3 {
                break;
            }
            still = if v[0].abs() < 2e-4 && v[1].abs() < 2e-4 { still + 1 } else { 0 };
            if still > 24 {
                break;
            }
        }
        Ok(())
    }

    // ----- the run ------------------------------------------------------------------------------------

    fn plan_from(&mut self, init: Vec<Atom>) -> Result<Vec<PlanStep>, String> {
        let mut problem = self.problem.clone();
        problem.init = init;
        let r = pddl::solve(&self.domain, &problem, &PlanOptions::default()).map_err(|e| e.to_string())?;
        match r.outcome {
            PlanOutcome::Solved(steps) => Ok(steps),
            PlanOutcome::Unsolvable(w) => Err(format!("the task is unsolvable from here: {w}")),
            PlanOutcome::Limit(w) => Err(format!("the planner stopped: {w}")),
        }
    }

    fn goal_holds(&self, facts: &[Atom]) -> bool {
        let set = format_facts(facts);
        self.problem.goal.iter().all(|l| {
            let f = format_facts(std::slice::from_ref(&l.atom)).remove(0);
            set.contains(&f) == l.positive
        })
    }

    /// Applies a ground action's effects to the symbolic state.
    fn apply_effects(&mut self, step: &PlanStep) {
        let Some(action) = self.domain.action(&step.name).cloned() else { return };
        let binding: std::collections::BTreeMap<&str, &str> =
            action.params.iter().map(|p| p.name.as_str()).zip(step.args.iter().map(|a| a.as_str())).collect();
        let ground = |l: &Literal| Atom {
            pred: l.atom.pred.clone(),
            args: l
                .atom
                .args
                .iter()
                .map(|t| match t {
                    Term::Var(v) => Term::Obj(binding[v.as_str()].to_string()),
                    o => o.clone(),
                })
                .collect(),
            pos: Default::default(),
        };
        let key = |a: &Atom| format_facts(std::slice::from_ref(a)).remove(0);
        for l in action.eff.iter().filter(|l| !l.positive) {
            let k = key(&ground(l));
            self.facts.retain(|f| key(f) != k);
        }
        for l in action.eff.iter().filter(|l| l.positive) {
            let g = ground(l);
            if !self.facts.iter().any(|f| key(f) == key(&g)) {
                self.facts.push(g);
            }
        }
    }

    /// Plans and executes the task. The outcome is success only if the goal holds physically at the end.
    pub fn run(&mut self) -> ExecReport {
        let wall = Instant::now();
        let mut actions = Vec::new();
        let mut replans = 0;
        let mut plan_text = Vec::new();
        let result: Result<(bool, String), ExecError> = (|| {
            self.rec.sample(&self.sim, true);
            let mut plan = match self.plan_from(self.facts.clone()) {
                Ok(p) => p,
                Err(e) => return Ok((false, e)),
            };
            plan_text = plan.iter().map(|s| s.to_string()).collect();
            let texts = plan_text.clone();
            self.rec.event(Event::Plan { actions: &texts });
            (self.progress)(&format!("plan: {} actions", plan.len()));
            self.steps_for(0.3)?;
            // The base: park where the task is reachable, drive there.
            if let Err(e) = self.park() {
                return Ok((false, e));
            }
            let mut index = 0usize;
            let mut global = 0usize;
            while index < plan.len() {
                let step = plan[index].clone();
                let rest: Vec<PlanStep> = plan[index + 1..].to_vec();
                let t_sim = self.sim.time();
                let t_wall = Instant::now();
                self.rec.set_clock(&self.sim);
                let text = step.to_string();
                self.rec.event(Event::ActionStart { index: global, action: &text });
                (self.progress)(&format!("[{}/{}] {} ...", index + 1, plan.len(), text));
                self.action_tracking = 0.0;
                let result = self.perform(&step, &rest);
                let mut record = ActionRecord {
                    index: global,
                    action: text.clone(),
                    ok: result.is_ok(),
                    detail: match &result {
                        Ok(d) => d.clone(),
                        Err(e) => e.clone(),
                    },
                    sim_time: 0.0,
                    wall_time: 0.0,
                    max_tracking_error: 0.0,
                };
                // Interruptions and instabilities end the run.
                if let Some(e) = self.fatal.take() {
                    record.sim_time = self.sim.time() - t_sim;
                    record.wall_time = t_wall.elapsed().as_secs_f64();
                    self.rec.set_clock(&self.sim);
                    self.rec.event(Event::ActionEnd {
                        index: global,
                        action: &text,
                        ok: false,
                        detail: &record.detail,
                    });
                    actions.push(record);
                    return Err(e);
                }
                // Monitor: the effects must hold physically.
                if result.is_ok() {
                    self.apply_effects(&step);
                }
                let perceived = self.world.perceive(self.scene, &self.sim, &self.robot_place);
                let mismatch = self.mismatch(&perceived);
                record.sim_time = self.sim.time() - t_sim;
                record.wall_time = t_wall.elapsed().as_secs_f64();
                record.max_tracking_error = self.action_tracking;
                let ok = result.is_ok() && mismatch.is_none();
                record.ok = ok;
                if let (Ok(_), Some(m)) = (&result, &mismatch) {
                    record.detail = format!("{}; effects do not hold: {m}", record.detail);
                }
                self.rec.set_clock(&self.sim);
                self.rec.event(Event::ActionEnd { index: global, action: &text, ok, detail: &record.detail });
                let facts = format_facts(&perceived);
                self.rec.event(Event::State { facts: &facts });
                (self.progress)(&format!(
                    "[{}/{}] {} {} ({:.2} s sim, {:.3} s wall){}",
                    index + 1,
                    plan.len(),
                    text,
                    if ok { "ok" } else { "FAILED" },
                    record.sim_time,
                    record.wall_time,
                    if ok { String::new() } else { format!(": {}", record.detail) }
                ));
                actions.push(record);
                global += 1;
                if ok {
                    index += 1;
                    continue;
                }
                // Replan from what the simulation shows.
                if replans >= self.opts.max_replans {
                    return Ok((
                        false,
                        format!(
                            "giving up after {replans} replans: {text} failed ({})",
                            actions.last().map(|a| a.detail.clone()).unwrap_or_default()
                        ),
                    ));
                }
                replans += 1;
                self.facts = perceived.clone();
                self.pending = None;
                self.log(
                    Level::Warn,
                    &format!("replanning from the perceived state ({replans} of {})", self.opts.max_replans),
                );
                match self.plan_from(perceived) {
                    Ok(p) => {
                        plan = p;
                        index = 0;
                        plan_text = plan.iter().map(|s| s.to_string()).collect();
                        let texts = plan_text.clone();
                        self.rec.event(Event::Plan { actions: &texts });
                        (self.progress)(&format!("replanned: {} actions", plan.len()));
                    }
                    Err(e) => return Ok((false, format!("{text} failed and {e}"))),
                }
            }
            // Let everything settle, then check the goal on the physics.
            self.steps_for(0.5)?;
            let perceived = self.world.perceive(self.scene, &self.sim, &self.robot_place);
            if self.goal_holds(&perceived) {
                Ok((true, "the goal holds in the simulation".into()))
            } else {
                Ok((
                    false,
                    format!("the plan ran out but the goal does not hold: {}", format_facts(&perceived).join(" ")),
                ))
            }
        })();
        let (success, reason) = match result {
            Ok(r) => r,
            Err(e) => (false, e.to_string()),
        };
        let wall_time = wall.elapsed().as_secs_f64();
        let perceived = self.world.perceive(self.scene, &self.sim, &self.robot_place);
        let b = self.sim.base_pose();
        ExecReport {
            plan: plan_text,
            actions,
            replans,
            success,
            reason,
            sim_time: self.sim.time(),
            wall_time,
            steps: self.sim.steps(),
            base_pose: b,
            max_tracking_error: self.max_tracking,
            contacts: self.contacts.clone(),
            final_facts: format_facts(&perceived),
            boxes: self
                .world
                .items
                .values()
                .map(|o| {
                    let p = self.sim.body_pose(o).map(|p| p.translation.to_array()).unwrap_or_default();
                    (o.clone(), p, self.world.place_of(self.scene, &self.sim, o))
                })
                .collect(),
            state_hash: self.sim.state_hash(),
            arm_motions: self.arm_motions,
            optimized: self.optimized,
        }
    }

    /// The first effect of the symbolic state that perception contradicts, if any.
    fn mismatch(&self, perceived: &[Atom]) -> Option<String> {
        let p = format_facts(perceived);
        let expected = format_facts(&self.facts);
        for f in &expected {
            if !p.contains(f) {
                return Some(format!("{f} does not hold"));
            }
        }
        for f in &p {
            if !expected.contains(f) {
                return Some(format!("{f} holds unexpectedly"));
            }
        }
        None
    }

    /// Outcome for the recorder.
    pub fn outcome(report: &ExecReport) -> Outcome {
        Outcome { success: report.success, reason: report.reason.clone(), summary: report.summary() }
    }

    fn tcp_world(&self) -> Iso {
        self.sim.tcp_pose()
    }
}

/// A run carried out by [`run_recorded`].
pub struct Recorded<T> {
    pub report: ExecReport,
    /// What the caller's `after` took from the executor.
    pub after: T,
    /// How finishing the recording went.
    pub recording: Result<(), crate::record::RecordError>,
}

/// Prepares and runs the task on `sim` with `rec` listening, and finishes the recording however the run ends:
/// with the run's outcome, or, when the task cannot be prepared, with the error as the reason (logged first),
/// so no run leaves an unfinished recording. `after` sees the executor once it has run (to read its PDDL task
/// or take the simulation back).
pub fn run_recorded<T>(
    scene: &Scene,
    sim: Sim,
    rec: &mut Recorder,
    opts: ExecOptions,
    cancel: &AtomicBool,
    progress: impl FnMut(&str),
    after: impl FnOnce(Executor<'_>, &ExecReport) -> T,
) -> Result<Recorded<T>, ExecError> {
    // The executor borrows the recorder: the result leaves that borrow before the recorder is finished.
    let ran = Executor::new(scene, sim, rec, opts, cancel, progress).map(|mut ex| {
        let report = ex.run();
        let t = after(ex, &report);
        (report, t)
    });
    match ran {
        Ok((report, after)) => {
            let recording = rec.finish(&Executor::outcome(&report));
            Ok(Recorded { report, after, recording })
        }
        Err(e) => {
            let msg = e.to_string();
            rec.log(Level::Error, &msg);
            // The preparation error is what the caller reports; a failure to finish comes second.
            let _ = rec.finish(&Outcome { success: false, reason: msg, summary: vec![] });
            Err(e)
        }
    }
}
