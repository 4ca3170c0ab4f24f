//! Arm primitives the skills share: a planned collision-free move to a configuration (optionally replaced by
//! an optimized trajectory), moving out of contact, straight Cartesian moves, backing away after letting go,
//! following joint paths with the motors, and the gripper.

use crate::math::{DVec3, Iso};
use crate::record::{Event, Level, PathKind};
use crate::sim::Sim;

use super::super::planning::{PlanningScene, SceneOptions};
use super::super::trajectory::{Limits, Trajectory, time_parameterize};
use super::super::{ExecError, Executor};
use super::track::{Joints, Until};
use super::{APPROACH_SPEED, Failure, IK_RESTARTS, SkillError, failed};

impl Executor<'_> {
    pub(super) fn limits(&self, scale: f64) -> Limits {
        Limits {
            velocity: self.model.limits().map(|l| l.velocity * scale).collect(),
            acceleration: self.model.accel_limits.iter().map(|a| a * scale).collect(),
            horizon: self.horizon(),
        }
    }

    /// Sim time left before the run's limit (plus a second, so the limit, not the cut, ends the run).
    pub(super) fn horizon(&self) -> f64 {
        (self.opts.sim_time_limit - self.sim.time()).max(0.0) + 1.0
    }

    /// Follows a joint path with the motors (timed within `scale` of the limits). Stops early, returning
    /// `true`, when `stop` says so. Records the planned and executed TCP paths under `name`.
    pub(super) fn follow(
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
    pub(super) fn follow_smooth(&mut self, name: &str, path: &[Vec<f64>], scale: f64) -> Result<bool, ExecError> {
        if path.len() < 2 {
            return Ok(false);
        }
        let traj = crate::motion::trajectory::time_parameterize_smooth(path, &self.limits(scale), self.sim.dt());
        self.follow_trajectory(name, path, traj, None)
    }

    pub(super) fn follow_trajectory(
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
        let t = self.track(&traj, Joints::Arm, Until { stop, ..Default::default() })?;
        let mut executed = t.executed;
        tracing::debug!(
            "{name}: {:.2} s, max joint tracking error {:.4} rad (joint {} at {:.2} s)",
            traj.duration(),
            t.max_error,
            t.worst.0 + 1,
            t.worst.1
        );
        self.max_tracking = self.max_tracking.max(t.max_error);
        self.action_tracking = self.action_tracking.max(t.max_error);
        if t.stopped {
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
        Ok(t.stopped)
    }

    /// Commands the fingers to an opening and waits until they get there or stall (at most `max_time`).
    pub(super) fn gripper(&mut self, opening: f64, max_time: f64) -> Result<(), ExecError> {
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

    pub(super) fn move_to(&mut self, name: &str, goal: &[f64], opts: &SceneOptions) -> Result<(), SkillError> {
        self.escape(opts)?;
        let start = self.sim.arm_positions();
        let ps = self.planning(opts);
        let mut rng = self.rng.clone();
        let planned = ps.plan(self.opts.motion.planner(), &start, goal, &mut rng, self.opts.record_trees, self.cancel);
        self.rng = rng;
        if self.opts.collect_queries {
            self.queries.push(super::super::MotionQuery {
                name: name.to_string(),
                checker: ps.tight.clone(),
                start: ps.space.clamp(&start),
                goal: goal.to_vec(),
            });
        }
        let (path, tree) = match planned {
            Ok(p) => p,
            // Another goal configuration or base pose may have a path.
            Err(e) => return Err(SkillError::Failed(Failure::reach(format!("no path for {name}: {e}")))),
        };
        let optimized =
            if self.opts.motion == super::super::MotionKind::Trajopt { self.optimize(&ps, &path, name) } else { None };
        self.arm_motions += 1;
        self.optimized += usize::from(optimized.is_some());
        if !tree.is_empty() {
            let root = ps.arm_root;
            let segs: Vec<[DVec3; 2]> = tree
                .iter()
                .map(|(a, b)| {
                    [
                        (root * self.model.chain.tip_pose(a)).translation,
                        (root * self.model.chain.tip_pose(b)).translation,
                    ]
                })
                .collect();
            self.rec.set_clock(&self.sim);
            self.rec.event(crate::record::Event::Tree { name, segments: &segs });
        }
        let speed = self.opts.speed;
        match optimized {
            Some(p) => self.follow_smooth(name, &p, speed)?,
            None => self.follow(name, &path, speed, None)?,
        };
        Ok(())
    }

    /// Moves the hand out of contact when a plan would start in collision (after a release the fingers can
    /// rest against the box or a wall): the first short straight TCP move (up, back along the approach, or
    /// both) that ends collision-free.
    pub(super) fn escape(&mut self, opts: &SceneOptions) -> Result<(), SkillError> {
        // The arm ends a move within its tracking error of where it was sent, so a move out of contact aims for
        // the margin and is repeated if the arm settles back into contact.
        for _ in 0..3 {
            if !self.escape_once(opts)? {
                return Ok(());
            }
        }
        let ps = self.planning(opts);
        match ps.tight.contact(&ps.space.clamp(&self.sim.arm_positions())) {
            Some(c) => failed(format!("the arm is stuck in contact: {c}")),
            None => Ok(()),
        }
    }

    /// One move out of contact; `false` when there was no contact to leave.
    pub(super) fn escape_once(&mut self, opts: &SceneOptions) -> Result<bool, SkillError> {
        let ps = self.planning(opts);
        let start = ps.space.clamp(&self.sim.arm_positions());
        let Some(contact) = ps.tight.contact(&start) else { return Ok(false) };
        let tcp = self.tcp_world();
        let back = -(tcp.rotation * DVec3::Z);
        for checker in [&ps.checker, &ps.tight] {
            for d in [0.02, 0.04, 0.07] {
                for dir in [DVec3::Z, back, (DVec3::Z + back).normalize()] {
                    let target = Iso::new(tcp.translation + dir * d, tcp.rotation);
                    let Some(path) = ps.cartesian(&self.model, &start, &target, false) else { continue };
                    if path.last().is_some_and(|q| checker.is_free(q)) {
                        self.log(Level::Info, &format!("moving out of contact ({contact}) by {:.0} mm", d * 1e3));
                        self.follow("out of contact", &path, APPROACH_SPEED, None)?;
                        return Ok(true);
                    }
                }
            }
        }
        // Not the hand: a small joint-space step to the nearest free configuration (the contact is then most
        // likely one of the model's conservative covers; the simulation reports no robot contact).
        let obstacle = match &contact {
            crate::collision::Contact::Obstacle { obstacle, .. } => Some(obstacle.clone()),
            crate::collision::Contact::SelfCollision { .. } => None,
        };
        let mut relaxed = opts.clone();
        relaxed.exclude.extend(obstacle);
        let ps_relaxed = self.planning(&relaxed);
        let motion = crate::motion::MotionValidator::new(&ps_relaxed.tight, super::super::planning::RESOLUTION);
        let mut rng = self.rng.clone();
        let mut found = None;
        'search: for r in [0.02, 0.05, 0.1, 0.2] {
            for _ in 0..40 {
                let q: Vec<f64> = start.iter().map(|v| v + rand::Rng::random_range(&mut rng, -r..=r)).collect();
                let q = ps.space.clamp(&q);
                if ps.checker.is_free(&q) && motion.edge_valid(&start, &q) {
                    found = Some(q);
                    break 'search;
                }
            }
        }
        self.rng = rng;
        match found {
            Some(q) => {
                self.log(Level::Info, &format!("moving out of contact ({contact}) in joint space"));
                self.follow("out of contact", &[start, q], APPROACH_SPEED, None)?;
                Ok(true)
            }
            None => failed(format!("the arm is stuck in contact: {contact}")),
        }
    }

    /// A straight TCP move to `target` at approach speed; `stop` ends it early. `check`: collision-check the
    /// line against the scene (without the excluded entities).
    pub(super) fn straight(
        &mut self,
        name: &str,
        target: &Iso,
        opts: &SceneOptions,
        check: bool,
        stop: Option<&dyn Fn(&Sim) -> bool>,
    ) -> Result<bool, SkillError> {
        let start = self.sim.arm_positions();
        let ps = self.planning(opts);
        let Some(path) = ps.cartesian(&self.model, &start, target, check) else {
            return failed(format!("no straight {name} move"));
        };
        Ok(self.follow(name, &path, APPROACH_SPEED, stop)?)
    }

    /// Backs the hand away after letting go: the first of the straight `moves` (TCP offsets in the world) the
    /// arm can make, or else a planned move to the first of them with a collision-free IK solution.
    pub(super) fn retreat(&mut self, moves: &[DVec3], exclude: &[String]) -> Result<(), SkillError> {
        let opts = SceneOptions { exclude: exclude.to_vec(), ..Default::default() };
        let tcp = self.tcp_world();
        let start = self.sim.arm_positions();
        let ps = self.planning(&opts);
        for m in moves {
            let target = Iso::new(tcp.translation + *m, tcp.rotation);
            if let Some(path) = ps.cartesian(&self.model, &start, &target, true) {
                self.follow("retreat", &path, APPROACH_SPEED, None)?;
                return Ok(());
            }
        }
        let mut rng = self.rng.clone();
        let goal = moves.iter().find_map(|m| {
            ps.ik(&self.model, &Iso::new(tcp.translation + *m, tcp.rotation), &start, IK_RESTARTS, &mut rng, false)
        });
        self.rng = rng;
        match goal {
            Some(q) => self.move_to("retreat", &q, &opts),
            None => failed("no way to back the hand away"),
        }
    }

    pub(super) fn optimize(&mut self, ps: &PlanningScene, path: &[Vec<f64>], name: &str) -> Option<Vec<Vec<f64>>> {
        // Seeded by the planner's simplified path; kept only if the independent check finds it free.
        let opts = crate::trajopt::TrajoptOptions {
            waypoints: 30,
            safety: f64::from(super::super::planning::PLANNING_MARGIN) + 0.01,
            ..Default::default()
        };
        match crate::trajopt::optimize(&ps.tight, &self.model.chain, path, &opts) {
            Ok(r) if r.collision_free && !r.kept_initial => {
                tracing::debug!(
                    "{name}: trajopt {} iterations, length {:.3} rad (planner {:.3}), min distance {:.3} m, {:.1} ms",
                    r.iterations,
                    r.length,
                    crate::motion::JointSpace::path_length(path),
                    r.min_distance,
                    r.seconds * 1e3
                );
                Some(r.path)
            }
            Ok(r) if r.kept_initial => {
                self.log(
                    Level::Warn,
                    &format!("{name}: trajectory optimization found no better free path; keeping the planner's"),
                );
                None
            }
            Ok(r) => {
                self.log(
                    Level::Warn,
                    &format!("{name}: the optimized path is not collision-free (min distance {:.3} m); keeping the planner's", r.min_distance),
                );
                None
            }
            Err(e) => {
                self.log(
                    Level::Warn,
                    &format!("{name}: trajectory optimization failed ({e}); keeping the planner's path"),
                );
                None
            }
        }
    }
}
