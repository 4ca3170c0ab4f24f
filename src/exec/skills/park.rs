//! Where the base stands. Before the first action the base parks where as many of the task's grasps,
//! placements and handle poses as possible are reachable (all of them, where one pose serves the whole
//! task), probed with collision-free IK. When a manipulation later cannot be reached from where the base
//! stands, [`Executor::repark`] folds the arm (holding what it carries), picks a parking pose for exactly
//! that manipulation (candidates around its target, each probed with the skill's own preparation) and
//! drives there along a collision-free path around the fixtures, the boxes and open drawers.

use crate::math::{DVec3, Iso};
use crate::pddl::ast::Term;
use crate::record::Level;
use crate::sim::Sim;

use rand_chacha::ChaCha8Rng;

use super::super::base::{BaseChecker, Rect, base_iso, footprint, footprint_spheres, parking_candidates, plan_path};
use super::super::binding::{BoundStep, Fluent, Role};
use super::super::constraints::Constraint;
use super::super::planning::SceneOptions;
use super::super::trajectory::{Limits, time_parameterize};
use super::super::world::PlaceGeometry;
use super::super::{ExecError, Executor};
use super::choose::DestCheck;
use super::track::{Joints, Until};
use super::{Failure, Probe, SkillError, skill};

/// Parking candidates probed for one manipulation.
const REPARK_CANDIDATES: usize = 40;
/// How far from the shoulder the hand works best when the base parks for one manipulation (m).
const WORKING_DISTANCE: f64 = 0.55;

impl Executor<'_> {
    /// Chooses a parking pose from which every grasp, placement and handle pose of the task is reachable,
    /// plans a collision-free path there and drives it.
    pub(in crate::exec) fn park(&mut self) -> Result<(), String> {
        let b = self.scene.spec.robot.base.clone();
        let tuck = self.tuck.clone();
        let (fp, top) = footprint(self.scene, &self.geometry, &tuck, None);
        let open_drawers: Vec<(String, f64)> = self
            .scene
            .spec
            .drawers
            .iter()
            .map(|d| (d.name.clone(), d.open_target().max(self.sim.drawer_position(&d.name).unwrap_or(0.0))))
            .collect();
        let od = open_drawers.clone();
        let park_checker = BaseChecker::new(
            self.scene,
            fp,
            top,
            move |d| od.iter().find(|(n, _)| n == d).map(|(_, o)| *o).unwrap_or(0.0),
            |o| self.sim.body_pose(o).ok(),
            0.03,
        );
        // Interaction points: the boxes, the handles (closed and open), the goal places.
        let mut targets: Vec<DVec3> = Vec::new();
        for obj in self.world.items.values() {
            if let Ok(p) = self.sim.body_pose(obj) {
                targets.push(p.translation);
            }
        }
        for d in &self.scene.spec.drawers {
            for o in [0.0, d.open_target()] {
                targets.extend(self.handle_center(&d.name, Some(o)));
            }
        }
        for (_, place) in self.goal_placements() {
            if matches!(
                self.world.places.get(&place).map(|p| &p.geometry),
                Some(PlaceGeometry::Surface { .. } | PlaceGeometry::Container { .. })
            ) {
                targets.extend(self.place_center(&place));
            }
        }
        let start = self.sim.base_pose();
        let lo = targets.iter().fold([start[0], start[1]], |a, p| [a[0].min(p.x), a[1].min(p.y)]);
        let hi = targets.iter().fold([start[0], start[1]], |a, p| [a[0].max(p.x), a[1].max(p.y)]);
        // Around the start and the task, but never more than 3 m beyond the task's points.
        let tlo = targets.iter().fold([f64::INFINITY; 2], |a, p| [a[0].min(p.x), a[1].min(p.y)]);
        let thi = targets.iter().fold([f64::NEG_INFINITY; 2], |a, p| [a[0].max(p.x), a[1].max(p.y)]);
        let bounds = Rect {
            min: [(lo[0] - 0.8).max(tlo[0] - 3.0), (lo[1] - 0.8).max(tlo[1] - 3.0)],
            max: [(hi[0] + 0.8).min(thi[0] + 3.0), (hi[1] + 0.8).min(thi[1] + 3.0)],
        };
        let candidates = parking_candidates(&park_checker, b.mount, &targets, bounds, 0.05, 0.0);
        let mut best: Option<([f64; 3], usize)> = None;
        let needed = self.probe_count();
        for c in candidates.iter().take(60) {
            // Probing takes seconds without a simulation step: Ctrl-C is looked at here too.
            if let Some(e) = self.interrupted() {
                let m = e.to_string();
                self.fatal = Some(e);
                return Err(m);
            }
            let root = base_iso(*c) * Iso::from_translation(DVec3::from_array(b.mount));
            let ok = self.probe(root, &open_drawers);
            tracing::debug!(
                "parking candidate ({:.2}, {:.2}, {:.2}): {ok} of {needed} poses reachable",
                c[0],
                c[1],
                c[2]
            );
            if best.is_none_or(|(_, n)| ok > n) {
                best = Some((*c, ok));
            }
            if ok == needed {
                break;
            }
        }
        let Some((goal, reached)) = best else {
            return Err("no free parking pose for the base near the task".into());
        };
        if reached <= 1 {
            // Only the tucked arm fits there: nothing is gained by driving; each manipulation parks for itself.
            self.log(
                Level::Info,
                "no parking pose reaches any of the task's manipulations from one spot; the base parks for each",
            );
            return Ok(());
        }
        if reached < needed {
            self.log(
                Level::Info,
                &format!(
                    "no one parking pose serves the whole task: ({:.2}, {:.2}) reaches {reached} of {needed} manipulation poses; the base will move again where the arm cannot reach",
                    goal[0], goal[1]
                ),
            );
        }
        self.fold_arm(&tuck)?;
        let drive_checker = BaseChecker::new(
            self.scene,
            fp,
            top,
            |d| self.sim.drawer_position(d).unwrap_or(0.0),
            |o| self.sim.body_pose(o).ok(),
            0.02,
        );
        let mut rng: ChaCha8Rng = self.rng.clone();
        let Some(path) = plan_path(
            &drive_checker,
            Rect { min: [bounds.min[0] - 1.0, bounds.min[1] - 1.0], max: [bounds.max[0] + 1.0, bounds.max[1] + 1.0] },
            start,
            goal,
            &mut rng,
            self.cancel,
        ) else {
            return Err(format!("no collision-free base path to ({:.2}, {:.2})", goal[0], goal[1]));
        };
        self.rng = rng;
        (self.progress)(&format!(
            "base: parking at ({:.3}, {:.3}, yaw {:.3}), {} of {} manipulation poses reachable; path of {} waypoints",
            goal[0],
            goal[1],
            goal[2],
            reached,
            needed,
            path.len()
        ));
        self.drive(&path).map_err(|e| e.to_string())?;
        Ok(())
    }

    /// The goal's `in` facts: (PDDL item, PDDL place).
    fn goal_placements(&self) -> Vec<(String, String)> {
        let Some((in_pred, _)) = self.binding.predicates.get(Fluent::In) else { return Vec::new() };
        self.problem
            .goal
            .iter()
            .filter(|l| l.positive && l.atom.pred == in_pred)
            .filter_map(|l| match (l.atom.args.first(), l.atom.args.get(1)) {
                (Some(Term::Obj(i)), Some(Term::Obj(p))) => Some((i.clone(), p.clone())),
                _ => None,
            })
            .collect()
    }

    /// How many probes `probe` makes.
    fn probe_count(&self) -> usize {
        1 + self.world.items.len() + 2 * self.scene.spec.drawers.len() + self.goal_placements().len()
    }

    /// Counts the manipulation poses reachable with the arm's root at `root`.
    fn probe(&mut self, root: Iso, open: &[(String, f64)]) -> usize {
        let ps = self.planning(&SceneOptions { arm_root: Some(root), ..Default::default() });
        if !ps.checker.is_free(&self.tuck) {
            tracing::trace!("  the tucked arm in collision: {:?}", ps.checker.contact(&self.tuck));
            return 0;
        }
        let mut ok = 1;
        let mut held: Vec<(String, Iso)> = Vec::new();
        let items: Vec<(String, String)> = self.world.items.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        let goals = self.goal_placements();
        let dests: Vec<Option<String>> =
            items.iter().map(|(p, _)| goals.iter().find(|(i, _)| i == p).map(|(_, pl)| pl.clone())).collect();
        for ((_, item), dest) in items.iter().zip(&dests) {
            let check =
                dest.as_ref().map(|d| DestCheck { place: d.clone(), drawers: open.to_vec(), roots: vec![None] });
            let found = self.choose_grasp(item, &Probe::at(root), check.as_ref());
            tracing::trace!("  grasp {item}: {}", found.as_ref().map_or("none".to_string(), |g| g.0.kind.to_string()));
            if let Some((g, _)) = found {
                ok += 1;
                if let Ok(p) = self.sim.body_pose(item) {
                    // The item in the hand frame for this grasp.
                    let hand = g.tcp * self.sim_tcp_offset().inverse();
                    held.push((item.clone(), hand.inverse() * p));
                }
            }
        }
        for d in self.scene.spec.drawers.clone() {
            for o in [0.0, d.open_target()] {
                let found = self.handle_grasp(&d.name, Some(o), &Probe::at(root)).is_some();
                tracing::trace!("  handle of {} at {o}: {found}", d.name);
                if found {
                    ok += 1;
                }
            }
        }
        let goals: Vec<(String, String)> =
            goals.into_iter().filter_map(|(i, p)| Some((self.world.items.get(&i)?.clone(), p))).collect();
        for (item, place) in goals {
            if let Some((_, rel)) = held.iter().find(|(i, _)| *i == item).cloned() {
                let found = self
                    .choose_placement(
                        &item,
                        &place,
                        Some(rel),
                        &Probe { drawers: open.to_vec(), ..Probe::at(root) },
                        12,
                    )
                    .is_some();
                tracing::trace!("  place {item} in {place}: {found}");
                if found {
                    ok += 1;
                }
            }
        }
        ok
    }

    /// Drives the base along a path with its joint motors.
    fn drive(&mut self, path: &[Vec<f64>]) -> Result<(), ExecError> {
        let b = &self.scene.spec.robot.base;
        let lim = Limits {
            velocity: vec![b.max_speed * 0.7, b.max_speed * 0.7, b.max_yaw_rate * 0.7],
            acceleration: vec![0.5, 0.5, 1.0],
            horizon: self.horizon(),
        };
        let traj = time_parameterize(path, &lim, 0.2, self.sim.dt());
        let planned: Vec<DVec3> = traj.q.iter().step_by(24).map(|p| DVec3::new(p[0], p[1], 0.02)).collect();
        self.rec.set_clock(&self.sim);
        self.rec.event(crate::record::Event::Path {
            name: "base",
            kind: crate::record::PathKind::Planned,
            points: &planned,
        });
        let end = path.last().expect("non-empty").clone();
        let arrived = move |s: &Sim| {
            let p = s.base_pose();
            (p[0] - end[0]).abs() < 0.003 && (p[1] - end[1]).abs() < 0.003 && (p[2] - end[2]).abs() < 0.005
        };
        let executed = self
            .track(&traj, Joints::Base, Until { overrun: 1.0, arrived: Some(&arrived), ..Default::default() })?
            .executed;
        self.rec.set_clock(&self.sim);
        self.rec.event(crate::record::Event::Path {
            name: "base",
            kind: crate::record::PathKind::Executed,
            points: &executed,
        });
        Ok(())
    }

    /// The middle of a place, where the hand works in it (a drawer's interior as when open).
    pub(super) fn place_center(&self, place: &str) -> Option<DVec3> {
        match &self.world.places.get(place)?.geometry {
            PlaceGeometry::Surface { top, min, max } => {
                Some(DVec3::new(0.5 * (min[0] + max[0]), 0.5 * (min[1] + max[1]), *top))
            }
            PlaceGeometry::Container { drawer } => {
                let d = self.scene.drawer(drawer)?;
                let axis = DVec3::from_array(d.axis).normalize();
                let c = (DVec3::from_array(d.interior.min) + DVec3::from_array(d.interior.max)) * 0.5;
                let opening = d.open_target().max(self.sim.drawer_position(drawer).unwrap_or(0.0));
                Some((d.frame.iso() * Iso::from_translation(axis * opening)).transform_point(c))
            }
            PlaceGeometry::Handle { drawer } => self.handle_center(drawer, None),
            PlaceGeometry::Free => None,
        }
    }

    /// The centre of a drawer's handle at an opening (None: the current one).
    pub(super) fn handle_center(&self, drawer: &str, opening: Option<f64>) -> Option<DVec3> {
        let d = self.scene.drawer(drawer)?;
        let opening = match opening {
            Some(o) => o,
            None => self.sim.drawer_position(drawer).ok()?,
        };
        Some(
            (d.frame.iso()
                * Iso::from_translation(DVec3::from_array(d.axis).normalize() * opening)
                * d.handle.pose.iso())
            .translation,
        )
    }

    /// Drawer openings to assume when checking a placement into `place` ahead of time: a closed drawer as
    /// the robot will have opened it.
    pub(super) fn assumed_open_drawers(&self, place: &str) -> Vec<(String, f64)> {
        match self.world.places.get(place).map(|p| &p.geometry) {
            Some(PlaceGeometry::Container { drawer }) if self.sim.drawer_closed(drawer).unwrap_or(false) => {
                self.scene.drawer(drawer).map(|d| vec![(drawer.clone(), d.open_target())]).unwrap_or_default()
            }
            _ => Vec::new(),
        }
    }

    /// The arm's roots from which a later placement into `place` may be made: `from` (None: where the base
    /// is now) when the place is within the arm's reach of it, and the best free parking pose near the place.
    pub(super) fn placement_roots(&self, place: &str, from: Option<Iso>) -> Vec<Option<Iso>> {
        let Some(center) = self.place_center(place) else { return vec![from] };
        let root = from.unwrap_or_else(|| self.sim.arm_root_pose());
        let shoulder = root.translation + DVec3::new(0.0, 0.0, 0.333);
        let mut out = Vec::new();
        if (center - shoulder).length() <= 0.9 {
            out.push(from);
        }
        out.extend(self.parking_root_near(center).map(Some));
        if out.is_empty() {
            out.push(from);
        }
        out
    }

    /// The arm's root at the best free parking pose (arm tucked) near a point.
    fn parking_root_near(&self, center: DVec3) -> Option<Iso> {
        let mount = self.scene.spec.robot.base.mount;
        let tuck = self.tuck.clone();
        let (fp, top) = footprint(self.scene, &self.geometry, &tuck, None);
        let checker = BaseChecker::new(
            self.scene,
            fp,
            top,
            |d| self.sim.drawer_position(d).unwrap_or(0.0),
            |o| if self.sim.grasped() == Some(o) { None } else { self.sim.body_pose(o).ok() },
            0.03,
        );
        let bounds = Rect { min: [center.x - 1.2, center.y - 1.2], max: [center.x + 1.2, center.y + 1.2] };
        let c = parking_candidates(&checker, mount, &[center], bounds, 0.05, WORKING_DISTANCE).into_iter().next()?;
        Some(base_iso(c) * Iso::from_translation(DVec3::from_array(mount)))
    }

    /// Brings the arm to `q` for driving, if it is not there already.
    fn fold_arm(&mut self, q: &[f64]) -> Result<(), String> {
        let now = self.sim.arm_positions();
        if now.iter().zip(q).all(|(a, b)| (a - b).abs() < 0.02) {
            return Ok(());
        }
        match self.move_to("tuck the arm", q, &SceneOptions::default()) {
            Ok(()) => Ok(()),
            Err(SkillError::Failed(f)) => Err(format!("cannot tuck the arm before driving: {}", f.message)),
            Err(SkillError::Fatal(e)) => {
                let m = e.to_string();
                self.fatal = Some(e);
                Err(m)
            }
        }
    }

    /// The box in the hand, as the footprint needs it: name, pose in the hand frame, size.
    fn carried(&self) -> Option<(String, Iso, [f64; 3])> {
        let g = self.sim.grasped()?.to_string();
        let rel = self.sim.hand_pose().inverse() * self.sim.body_pose(&g).ok()?;
        let size = self.sim.object_size(&g).ok()?;
        Some((g, rel, size))
    }

    /// Drives the base to a pose from which `step` can be done: folds the arm (with what it carries: the
    /// tuck pose, or where it is if the tuck is not reachable), probes the parking candidates nearest the
    /// step's target with the skill's own preparation, and drives to the first that works. Fails naming how
    /// many poses were tried, with the step's combination as a constraint for the replan.
    pub(super) fn repark(&mut self, step: &BoundStep, rest: &[BoundStep], why: &Failure) -> Result<(), SkillError> {
        let s = skill(step.skill);
        let Some(target) = s.target(self, step) else { return Err(why.clone().into()) };
        // The step's combination, not to be tried again, with what the failure had already learned.
        let learned = |msg: String| {
            let roles: Vec<(Role, &str)> = [Role::Object, Role::From, Role::To, Role::Drawer]
                .into_iter()
                .filter_map(|r| step.role(r).map(|o| (r, o)))
                .collect();
            let c = Constraint::new(step.skill, &roles, msg.clone());
            let mut out = Failure::new(msg).learning(c);
            out.learned.extend(why.learned.iter().cloned());
            out
        };
        // Fold the arm: the tuck pose if it can get there, else as it is.
        let tuck = self.tuck.clone();
        if let Err(e) = self.fold_arm(&tuck) {
            if let Some(f) = self.fatal.take() {
                return Err(SkillError::Fatal(f));
            }
            tracing::debug!("{e}; driving with the arm as it is");
        }
        let carry = self.sim.arm_positions();
        let carried = self.carried();
        let (fp, top, spheres) = footprint_spheres(
            self.scene,
            &self.geometry,
            &carry,
            carried.as_ref().map(|(n, r, s)| (n.as_str(), *r, *s)),
        );
        let grasped = self.sim.grasped().map(str::to_string);
        let object_pose = |o: &str| if grasped.as_deref() == Some(o) { None } else { self.sim.body_pose(o).ok() };
        // One checker for parking (3 cm margin) and, below, for the drive (2 cm).
        let mut checker =
            BaseChecker::new(self.scene, fp, top, |d| self.sim.drawer_position(d).unwrap_or(0.0), object_pose, 0.03)
                .with_spheres(self.scene, spheres);
        let mount = self.scene.spec.robot.base.mount;
        let bounds = Rect { min: [target.x - 1.2, target.y - 1.2], max: [target.x + 1.2, target.y + 1.2] };
        let candidates = parking_candidates(&checker, mount, &[target], bounds, 0.05, WORKING_DISTANCE);
        let mut chosen = None;
        let mut tried: Vec<[f64; 3]> = Vec::new();
        for c in &candidates {
            if tried.len() >= REPARK_CANDIDATES {
                break;
            }
            if let Some(e) = self.interrupted() {
                return Err(SkillError::Fatal(e));
            }
            // Spread the probes: none within 10 cm and 0.3 rad of one already tried.
            if tried
                .iter()
                .any(|t| (t[0] - c[0]).hypot(t[1] - c[1]) < 0.1 && crate::math::wrap_angle(t[2] - c[2]).abs() < 0.3)
            {
                continue;
            }
            tried.push(*c);
            let root = base_iso(*c) * Iso::from_translation(DVec3::from_array(mount));
            // The arm as it drives must be free there too.
            let ps = self.planning(&SceneOptions { arm_root: Some(root), ..Default::default() });
            if !ps.checker.is_free(&carry) {
                continue;
            }
            let ok = matches!(s.prepare(self, step, rest, &Probe::at(root)), Ok(Some(_)));
            tracing::debug!("repark candidate ({:.2}, {:.2}, {:.2}) for {step}: {ok}", c[0], c[1], c[2]);
            if ok {
                chosen = Some(*c);
                break;
            }
        }
        let Some(goal) = chosen else {
            // What blocks the hand from the best of them, when it can reach at all.
            let mut blocked = String::new();
            if let Some(c) = tried.first() {
                let root = base_iso(*c) * Iso::from_translation(DVec3::from_array(mount));
                let probe = Probe { explain: true, ..Probe::at(root) };
                if let Err(f) = s.prepare(self, step, rest, &probe)
                    && let Some(i) = f.message.find(" (blocked: ")
                {
                    blocked = format!("; from the nearest{}", &f.message[i..]);
                }
            }
            let msg = format!(
                "{}: out of reach from every parking pose tried ({} free poses within 1.2 m of ({:.2}, {:.2})){blocked}",
                why.message,
                tried.len(),
                target.x,
                target.y
            );
            return Err(learned(msg).into());
        };
        let start = self.sim.base_pose();
        // Driven with a margin, unless the base stands closer than that now (it parked with the arm tucked).
        checker.margin = 0.02;
        if checker.collides(start[0], start[1], start[2]).is_some() {
            checker.margin = 0.0;
        }
        if let Some(o) = checker.collides(start[0], start[1], start[2]) {
            let msg =
                format!("{}: the base cannot leave where it stands: with the arm folded it touches {o}", why.message);
            return Err(Failure::new(msg).into());
        }
        let lo = [start[0].min(goal[0]) - 1.5, start[1].min(goal[1]) - 1.5];
        let hi = [start[0].max(goal[0]) + 1.5, start[1].max(goal[1]) + 1.5];
        let mut rng = self.rng.clone();
        let path = plan_path(&checker, Rect { min: lo, max: hi }, start, goal, &mut rng, self.cancel);
        self.rng = rng;
        let Some(path) = path else {
            let msg = format!("{}: no collision-free base path to ({:.2}, {:.2})", why.message, goal[0], goal[1]);
            return Err(learned(msg).into());
        };
        (self.progress)(&format!(
            "base: moving to ({:.3}, {:.3}, yaw {:.3}) for {step} ({} waypoints)",
            goal[0],
            goal[1],
            goal[2],
            path.len()
        ));
        self.rec.set_clock(&self.sim);
        self.rec.log(Level::Info, &format!("base: moving to ({:.2}, {:.2}) for {step}", goal[0], goal[1]));
        self.base_moves += 1;
        self.drive(&path)?;
        Ok(())
    }
}
