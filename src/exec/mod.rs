//! Execution: the activity plan carried out by the simulated robot, action by action, until the goal holds
//! physically.
//!
//! The [`Executor`] owns the simulation during a run. It binds the domain's actions to skills and its
//! predicates to perception ([`binding`]), reads the start off the simulation ([`world`]) and plans from what
//! it sees, with the combinations the scene's geometry rules out left out of the search ([`constraints`]). It
//! parks the base ([`base`]), then runs one skill per PDDL action (`skills`): each is a short sequence of
//! motion-planning queries ([`planning`]), straight Cartesian moves and gripper commands, executed by the arm's
//! joint motors tracking time-parameterized trajectories ([`trajectory`]); the base drives again wherever a
//! manipulation is out of the arm's reach. After every action the monitor reads the symbolic state off the
//! simulation and checks the action's effects; on a mismatch it replans from the perceived state (a bounded
//! number of times), and a failure whose reason is geometric becomes a constraint of the replan. Everything
//! is reported to the recorder.

pub mod base;
pub mod binding;
pub mod constraints;
pub mod grasp;
pub mod planning;
mod skills;
pub use crate::motion::trajectory;
pub mod world;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::math::Iso;
use crate::motion::PlannerKind;
use crate::pddl::ast::{Atom, Domain, Literal, Problem, Term};
use crate::pddl::{self, PlanOptions, PlanOutcome, PlanStep};
use crate::record::{Event, Level, Outcome, Recorder};
use crate::robot::RobotModel;
use crate::scene::Scene;
use crate::sim::{BodyKind, Sim};

use binding::{BoundStep, Fluent, Role, TaskBinding};
use constraints::Constraint;
use world::{World, format_facts};

/// The arm folded back over the base, nothing reaching past its root by more than its own base (9 cm): the
/// pose it drives in unless the scene gives `[robot] tuck`.
pub const TUCK: [f64; 7] = [0.0, -1.7, 0.0, -2.5, 0.0, 1.0, 0.785];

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
    #[error("stopped at t = {0:.3} s: {1}")]
    Recording(f64, String),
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
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            MotionKind::RrtConnect => "rrt-connect",
            MotionKind::Rrt => "rrt",
            MotionKind::RrtStar => "rrt-star",
            MotionKind::Trajopt => "trajopt",
        }
    }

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
    /// How often the base drove to another parking pose during the task.
    pub base_moves: usize,
    /// Where the perceived start differed from the problem's `:init`.
    pub start_differences: Vec<String>,
    /// Combinations the geometry ruled out before planning, and those learned from failures.
    pub derived_constraints: Vec<String>,
    pub learned_constraints: Vec<String>,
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
            "arm motions planned in joint space: {}, replaced by optimized trajectories: {}; base moves during the task: {}",
            self.arm_motions, self.optimized, self.base_moves
        ));
        if !self.start_differences.is_empty() {
            v.push(format!(
                "the start as perceived differs from the problem's :init in {} facts:",
                self.start_differences.len()
            ));
            v.extend(self.start_differences.iter().map(|d| format!("  {d}")));
        }
        v.push(format!(
            "geometric constraints: {} from the scene, {} learned from failures",
            self.derived_constraints.len(),
            self.learned_constraints.len()
        ));
        v.extend(self.derived_constraints.iter().map(|c| format!("  scene: {c}")));
        v.extend(self.learned_constraints.iter().map(|c| format!("  learned: {c}")));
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
    /// What blocked the last grasp or placement search that was asked to explain itself.
    blocked_note: Option<String>,
    /// The planning queries posed so far (with `collect_queries`).
    queries: Vec<MotionQuery>,
    /// Joint-space arm motions planned, and how many trajectory optimization replaced.
    arm_motions: usize,
    optimized: usize,
    /// Which skill each action runs, and which predicate is each perceived fact.
    binding: TaskBinding,
    /// The arm's configuration for driving.
    tuck: Vec<f64>,
    base_moves: usize,
    /// The held box's orientation when it was picked (its resting orientation).
    picked_rotation: Option<(String, crate::math::DQuat)>,
    /// Constraints from the scene's geometry and from failures, in the order found.
    derived: Vec<Constraint>,
    learned: Vec<Constraint>,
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
        let binding = TaskBinding::new(&domain, &spec.actions, &spec.predicates, &scene.path.display().to_string())
            .map_err(|e| ExecError::Binding(e.to_string()))?;
        let world = World::new(scene, &domain, &problem, &binding.predicates)?;
        Self::check_role_types(scene, &domain, &problem, &binding, &world)?;
        let at = binding.predicates.get(Fluent::At).map(|(n, _)| n.to_string());
        let robot_place = problem
            .init
            .iter()
            .find(|a| Some(&a.pred) == at.as_ref())
            .and_then(|a| match a.args.last() {
                Some(Term::Obj(o)) => Some(o.clone()),
                _ => None,
            })
            .unwrap_or_else(|| "nowhere".into());
        let tuck = scene.spec.robot.tuck.clone().unwrap_or_else(|| TUCK.to_vec());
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
            blocked_note: None,
            queries: Vec::new(),
            arm_motions: 0,
            optimized: 0,
            binding,
            tuck,
            base_moves: 0,
            picked_rotation: None,
            derived: Vec::new(),
            learned: Vec::new(),
        })
    }

    /// Each role's parameter type must admit scene entities of the kind the skill works on: a box for the
    /// object, a place for where it goes. Refused when the task loads, before the robot moves.
    fn check_role_types(
        scene: &Scene,
        domain: &Domain,
        problem: &Problem,
        binding: &TaskBinding,
        world: &World,
    ) -> Result<(), ExecError> {
        for (action, b) in &binding.actions {
            for r in [Role::Object, Role::From, Role::To, Role::Drawer, Role::Handle] {
                let Some((param, ty)) = binding.role_type(domain, action, r) else { continue };
                let of_type: Vec<&str> = problem
                    .objects
                    .iter()
                    .chain(&domain.constants)
                    .filter(|o| domain.is_subtype(&o.ty, ty))
                    .map(|o| o.name.as_str())
                    .collect();
                let fits = |o: &&str| match r {
                    Role::Object => world.items.contains_key(*o),
                    _ => world.places.contains_key(*o),
                };
                if !of_type.is_empty() && !of_type.iter().any(fits) {
                    let want = if r == Role::Object { "a movable object" } else { "a place" };
                    return Err(ExecError::Binding(format!(
                        "{}: the `{}` role of `{action}` ({} skill) is ?{param} - {ty}, and no {ty} is {want} ({}): name the right parameter under [pddl.actions.{action}]",
                        scene.path.display(),
                        r.name(),
                        b.skill.name(),
                        of_type.join(", ")
                    )));
                }
            }
        }
        Ok(())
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

    /// The interruption, once Ctrl-C or SIGTERM has raised the cancel flag.
    /// Also ends the run at a recording's first write error (a full disk), naming it.
    fn interrupted(&self) -> Option<ExecError> {
        if let Some(e) = self.rec.error() {
            return Some(ExecError::Recording(self.sim.time(), e.to_string()));
        }
        self.cancel.load(Ordering::Relaxed).then(|| ExecError::Interrupted(self.sim.time()))
    }

    fn step(&mut self) -> Result<(), ExecError> {
        if let Some(e) = self.interrupted() {
            return Err(e);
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

    // ----- the run ------------------------------------------------------------------------------------

    /// Plans from `init` without the ground actions the constraints rule out, and binds the plan's steps to
    /// their skills (checking that every role holds the right kind of scene entity before anything moves).
    fn plan_from(&mut self, init: Vec<Atom>) -> Result<Vec<BoundStep>, String> {
        let mut problem = self.problem.clone();
        problem.init = init;
        let mut exclude: Vec<pddl::ground::Exclusion> = Vec::new();
        for c in self.derived.iter().chain(&self.learned) {
            exclude.extend(c.exclusions(&self.binding, &self.domain));
        }
        let opts = PlanOptions { exclude, ..Default::default() };
        let r = pddl::solve(&self.domain, &problem, &opts).map_err(|e| e.to_string())?;
        let constrained = || {
            let all: Vec<String> = self.derived.iter().chain(&self.learned).map(|c| c.describe()).collect();
            if all.is_empty() {
                String::new()
            } else {
                format!(" (with the geometric constraints: {})", all.join("; "))
            }
        };
        let steps = match r.outcome {
            PlanOutcome::Solved(steps) => steps,
            PlanOutcome::Unsolvable(w) => {
                return Err(format!("the task is unsolvable from here{}: {w}", constrained()));
            }
            PlanOutcome::Limit(w) => return Err(format!("the planner stopped: {w}")),
        };
        let bound: Vec<BoundStep> = steps.iter().map(|s| self.binding.bind(s)).collect::<Result<_, _>>()?;
        for b in &bound {
            self.check_roles(b)?;
        }
        Ok(bound)
    }

    /// Whether each role of a step names the kind of scene entity its skill works on.
    fn check_roles(&self, b: &BoundStep) -> Result<(), String> {
        let fix = format!(
            "say which parameter plays it under [pddl.actions.{}] in {}",
            b.step.name,
            self.scene.path.display()
        );
        for r in [Role::Object, Role::From, Role::To, Role::Drawer, Role::Handle] {
            let Some(o) = b.role(r) else { continue };
            let ok = match r {
                Role::Object => self.world.items.contains_key(o),
                Role::Drawer => matches!(
                    self.world.places.get(o).map(|p| &p.geometry),
                    Some(world::PlaceGeometry::Container { .. } | world::PlaceGeometry::Handle { .. })
                ),
                _ => self.world.places.contains_key(o),
            };
            if !ok {
                let what = if self.world.items.contains_key(o) {
                    "a movable object"
                } else if self.world.places.contains_key(o) {
                    "a place"
                } else {
                    "the robot"
                };
                let want = match r {
                    Role::Object => "a movable object",
                    Role::Drawer => "a drawer",
                    _ => "a place",
                };
                return Err(format!(
                    "the plan's step {b} puts `{o}` ({what}) in the `{}` role of the {} skill, which needs {want}: {fix}",
                    r.name(),
                    b.skill.name()
                ));
            }
        }
        Ok(())
    }

    /// The boxes that rest in no named place (and are not held), with a message for each that says where
    /// they are and what is near.
    fn unplaced(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        for (pddl, obj) in &self.world.items {
            if self.sim.grasped() == Some(obj.as_str()) || self.world.place_of(self.scene, &self.sim, obj).is_some() {
                continue;
            }
            let at = self.sim.body_pose(obj).map(|p| p.translation).unwrap_or_default();
            let near: Vec<String> = self
                .world
                .nearest_places(self.scene, &self.sim, obj)
                .iter()
                .take(3)
                .map(|(p, d)| format!("{p} ({d:.2} m away)"))
                .collect();
            out.push((
                pddl.clone(),
                format!(
                    "{obj} rests at ({:.3}, {:.3}, {:.3}), in no named place (nearest: {}): add a [[place]] that covers that surface to the scene, or start it inside one",
                    at.x,
                    at.y,
                    at.z,
                    if near.is_empty() { "none".to_string() } else { near.join(", ") }
                ),
            ));
        }
        out
    }

    /// Lets the scene come to rest (at least 0.3 s, at most 3 s, until no box moves faster than 1 cm/s).
    fn settle(&mut self) -> Result<(), ExecError> {
        self.steps_for(0.3)?;
        let objects = self.sim.object_names();
        let moving = |sim: &Sim| objects.iter().any(|o| sim.body_linvel(o).is_ok_and(|v| v.length() > 0.01));
        for _ in 0..((2.7 / self.sim.dt()) as usize) {
            if !moving(&self.sim) {
                break;
            }
            self.step()?;
        }
        self.sim.check_stable().map_err(|e| ExecError::Unstable(e.to_string()))?;
        for o in &objects {
            if self.sim.body_pose(o).is_ok_and(|p| !p.translation.is_finite() || !p.rotation.is_finite()) {
                return Err(ExecError::Unstable(format!(
                    "{o}'s pose is not a number after the scene settled (check [sim] gravity, masses and sizes)"
                )));
            }
        }
        Ok(())
    }

    /// The start as the simulation shows it, compared with the problem's `:init`: each difference, and an
    /// error for a box the goal needs that rests in no named place.
    fn perceive_start(&mut self) -> Result<(Vec<Atom>, Vec<String>), String> {
        let perceived = self.world.perceive(self.scene, &self.sim, &self.robot_place);
        let fluent = |a: &&Atom| self.binding.predicates.fluent_of(&a.pred).is_some();
        let given = format_facts(&self.problem.init.iter().filter(fluent).cloned().collect::<Vec<_>>());
        let seen = format_facts(&perceived.iter().filter(fluent).cloned().collect::<Vec<_>>());
        let mut diffs = Vec::new();
        for f in given.iter().filter(|f| !seen.contains(f)) {
            diffs.push(format!("{f} is in :init but does not hold in the simulation"));
        }
        for f in seen.iter().filter(|f| !given.contains(f)) {
            diffs.push(format!("{f} holds in the simulation but is not in :init"));
        }
        // A box in no named place cannot be planned with; that matters when the goal names it.
        let goal_objects: std::collections::BTreeSet<&str> = self
            .problem
            .goal
            .iter()
            .flat_map(|l| l.atom.args.iter())
            .filter_map(|t| match t {
                Term::Obj(o) => Some(o.as_str()),
                Term::Var(_) => None,
            })
            .collect();
        for (pddl, msg) in self.unplaced() {
            if goal_objects.contains(pddl.as_str()) {
                return Err(msg);
            }
            diffs.push(msg);
        }
        Ok((perceived, diffs))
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
        let mut start_differences = Vec::new();
        // Failures seen so far: (ground action, message), for not repeating one that failed the same way.
        let mut seen_failures: Vec<(String, String)> = Vec::new();
        let result: Result<(bool, String), ExecError> = (|| {
            self.rec.sample(&self.sim, true);
            self.settle()?;
            // The start, perceived.
            let (perceived, diffs) = match self.perceive_start() {
                Ok(p) => p,
                Err(e) => return Ok((false, e)),
            };
            for d in &diffs {
                self.log(Level::Warn, &format!("perceived start: {d}"));
                (self.progress)(&format!("perceived start: {d}"));
            }
            start_differences = diffs;
            self.facts = perceived.clone();
            // What the geometry rules out.
            self.derived = constraints::derive(self.scene, &self.world, |o| self.sim.body_pose(o).ok());
            for c in self.derived.clone() {
                let text = format!("geometry: {}", c.describe());
                self.log(Level::Info, &text);
                (self.progress)(&text);
            }
            let mut plan = match self.plan_from(perceived) {
                Ok(p) => p,
                Err(e) => return Ok((false, e)),
            };
            plan_text = plan.iter().map(|s| s.to_string()).collect();
            let texts = plan_text.clone();
            self.rec.event(Event::Plan { actions: &texts });
            (self.progress)(&format!("plan: {} actions", plan.len()));
            // The base: park where the task is reachable, drive there.
            if let Err(e) = self.park() {
                if let Some(f) = self.fatal.take() {
                    return Err(f);
                }
                return Ok((false, e));
            }
            let mut index = 0usize;
            let mut global = 0usize;
            while index < plan.len() {
                let step = plan[index].clone();
                let rest: Vec<BoundStep> = plan[index + 1..].to_vec();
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
                        Err(f) => f.message.clone(),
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
                // What a failure teaches the next plan.
                if let Err(f) = &result {
                    let mut learned = f.learned.clone();
                    let key = (text.clone(), f.message.clone());
                    if learned.is_empty() && seen_failures.contains(&key) {
                        // The same action failed the same way before: the plan must do without it.
                        let roles: Vec<(Role, &str)> =
                            binding::Role::ALL.into_iter().filter_map(|r| step.role(r).map(|o| (r, o))).collect();
                        learned.push(Constraint::new(step.skill, &roles, format!("failed twice: {}", f.message)));
                    }
                    seen_failures.push(key);
                    for c in learned {
                        if !self.learned.contains(&c) {
                            let t = format!("learned: {}", c.describe());
                            self.log(Level::Warn, &t);
                            (self.progress)(&t);
                            self.learned.push(c);
                        }
                    }
                }
                // Monitor: the effects must hold physically.
                if result.is_ok() {
                    self.apply_effects(&step.step);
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
                    Err(e) => {
                        let detail = actions.last().map(|a| a.detail.clone()).unwrap_or_default();
                        // A box knocked off every named place explains more than "unsolvable".
                        let why = match self.unplaced().into_iter().next() {
                            Some((_, m)) => format!("{e}; {m}"),
                            None => e,
                        };
                        return Ok((false, format!("{text} failed ({detail}) and {why}")));
                    }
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
            base_moves: self.base_moves,
            start_differences,
            derived_constraints: self.derived.iter().map(|c| c.describe()).collect(),
            learned_constraints: self.learned.iter().map(|c| c.describe()).collect(),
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
