//! One skill per PDDL action, each a short sequence of motion-planning queries, straight Cartesian moves and
//! gripper commands, and the parking of the base before the first action.
//!
//! - `navigate`: move the TCP to the pre-pose of the destination (the pre-grasp of the box the next action
//!   picks, the pre-placement of the carried box, the pre-grasp of a handle; home for free space), planned
//!   collision-free with the carried box as part of the robot;
//! - `pick-up`: open, approach straight, close the fingers by motor until both touch the box, weld it to the
//!   hand, lift;
//! - `place`: lower until the box touches its support, release (remove the weld, open), retreat; the box
//!   settles by physics;
//! - `open-drawer` / `close-drawer`: grasp the handle (a friction grasp, no weld), pull or push along the
//!   drawer's slide axis while the drawer slides by physics, release, retreat.

use rand_chacha::ChaCha8Rng;

use crate::math::{DVec3, Iso};
use crate::pddl::PlanStep;
use crate::record::Level;
use crate::sim::Sim;

use super::base::{BaseChecker, Rect, base_iso, footprint, parking_candidates, plan_path};
use super::grasp::{Grasp, PREGRASP, box_grasps, handle_grasps, placements};
use super::planning::{PlanningScene, SceneOptions};
use super::trajectory::{Limits, time_parameterize};
use super::world::{PlaceGeometry, world_aabb};
use super::{ExecError, Executor, Fault};

/// A skill's failure: either the action failed (the monitor replans) or the run cannot go on.
pub(super) enum SkillError {
    Failed(String),
    Fatal(ExecError),
}

impl From<ExecError> for SkillError {
    fn from(e: ExecError) -> Self {
        SkillError::Fatal(e)
    }
}

type SkillResult = Result<String, SkillError>;

fn failed<T>(msg: impl Into<String>) -> Result<T, SkillError> {
    Err(SkillError::Failed(msg.into()))
}

/// A manipulation prepared by `navigate` for the action that follows it.
#[derive(Clone, Debug)]
pub(super) enum Pending {
    Pick { item: String, grasp: Grasp },
    Place { item: String, tcp: Iso, support: String },
    Handle { drawer: String, grasp: Grasp },
}

/// The largest part of the rectangle (min, max) outside the rectangle (cmin, cmax).
fn uncovered(min: [f64; 2], max: [f64; 2], cmin: [f64; 2], cmax: [f64; 2]) -> ([f64; 2], [f64; 2]) {
    let parts = [
        ([min[0], min[1]], [cmin[0].min(max[0]), max[1]]),
        ([cmax[0].max(min[0]), min[1]], [max[0], max[1]]),
        ([min[0], min[1]], [max[0], cmin[1].min(max[1])]),
        ([min[0], cmax[1].max(min[1])], [max[0], max[1]]),
    ];
    parts
        .into_iter()
        .max_by(|a, b| {
            let area = |r: &([f64; 2], [f64; 2])| (r.1[0] - r.0[0]).max(0.0) * (r.1[1] - r.0[1]).max(0.0);
            area(a).total_cmp(&area(b))
        })
        .expect("four parts")
}

/// IK restarts for the skills' own queries and for probing parking poses.
const IK_RESTARTS: usize = 20;
const PROBE_RESTARTS: usize = 6;
/// Speed of straight approach moves, as a fraction of the joint limits.
const APPROACH_SPEED: f64 = 0.12;
/// Lift after a pick (m).
const LIFT: f64 = 0.08;
/// Pre-placement height above the resting pose (m).
const PREPLACE: f64 = 0.08;
/// How much the carried box's model shrinks for checking its final descent (m): more than its sphere cover
/// protrudes (under 1 cm) plus the 3 mm a placement leaves under it.
const HELD_SHRINK: f64 = 0.013;
/// How far above a container's rim the carried box comes in before it is lowered (m).
const CONTAINER_CLEARANCE: f64 = 0.04;

impl Executor<'_> {
    pub(super) fn perform(&mut self, step: &PlanStep, rest: &[PlanStep]) -> Result<String, String> {
        let arg = |i: usize| step.args.get(i).cloned().unwrap_or_default();
        self.placement_note = None;
        let r = match step.name.as_str() {
            "navigate" => self.navigate(&arg(2), rest),
            "pick-up" => self.pick_up(&arg(1), &arg(2), rest),
            "place" => self.place(&arg(1), &arg(2)),
            "open-drawer" => self.drawer_action(&arg(1), &arg(2), true),
            "close-drawer" => self.drawer_action(&arg(1), &arg(2), false),
            other => failed(format!("there is no skill for the action `{other}`")),
        };
        self.allowed.bodies.clear();
        match r {
            Ok(d) => Ok(d),
            Err(SkillError::Failed(m)) => Err(m),
            Err(SkillError::Fatal(e)) => {
                let m = e.to_string();
                self.fatal = Some(e);
                Err(m)
            }
        }
    }

    fn planning(&self, opts: &SceneOptions) -> PlanningScene {
        PlanningScene::new(self.scene, &self.sim, &self.geometry, opts)
    }

    /// The scene object a PDDL item is bound to.
    fn item_of(&self, pddl: &str) -> Result<String, SkillError> {
        self.world.items.get(pddl).cloned().ok_or_else(|| SkillError::Failed(format!("`{pddl}` is not a box")))
    }

    /// The scene object, drawer and support of a PDDL place.
    fn drawer_of(&self, place: &str) -> Option<String> {
        match &self.world.places.get(place)?.geometry {
            PlaceGeometry::Container { drawer } | PlaceGeometry::Handle { drawer } => Some(drawer.clone()),
            _ => None,
        }
    }

    fn support_of(&self, place: &str) -> Option<String> {
        let p = self.world.places.get(place)?;
        match &p.geometry {
            PlaceGeometry::Surface { .. } => self.scene.place(&p.name).and_then(|s| s.on.clone()),
            PlaceGeometry::Container { drawer } => Some(drawer.clone()),
            _ => None,
        }
    }

    /// Where the plan puts `item` next (the holder of its next `place`).
    fn destination(item_pddl: &str, rest: &[PlanStep]) -> Option<String> {
        rest.iter()
            .find(|s| s.name == "place" && s.args.get(1).map(|a| a.as_str()) == Some(item_pddl))
            .and_then(|s| s.args.get(2).cloned())
    }

    /// Plans a collision-free joint path to `goal` and follows it.
    fn move_to(&mut self, name: &str, goal: &[f64], opts: &SceneOptions) -> Result<(), SkillError> {
        self.escape(opts)?;
        let start = self.sim.arm_positions();
        let ps = self.planning(opts);
        let mut rng = self.rng.clone();
        let planned = ps.plan(self.opts.motion.planner(), &start, goal, &mut rng, self.opts.record_trees);
        self.rng = rng;
        if self.opts.collect_queries {
            self.queries.push(super::MotionQuery {
                name: name.to_string(),
                checker: ps.tight.clone(),
                start: ps.space.clamp(&start),
                goal: goal.to_vec(),
            });
        }
        let (path, tree) = match planned {
            Ok(p) => p,
            Err(e) => return failed(format!("no path for {name}: {e}")),
        };
        let optimized =
            if self.opts.motion == super::MotionKind::Trajopt { self.optimize(&ps, &path, name) } else { None };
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
    fn escape(&mut self, opts: &SceneOptions) -> Result<(), SkillError> {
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
    fn escape_once(&mut self, opts: &SceneOptions) -> Result<bool, SkillError> {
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
        let motion = crate::motion::MotionValidator::new(&ps_relaxed.tight, super::planning::RESOLUTION);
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
    fn straight(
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
    fn retreat(&mut self, moves: &[DVec3], exclude: &[String]) -> Result<(), SkillError> {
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

    // ----- choosing grasps and placements -------------------------------------------------------------

    /// A grasp of `item` whose pre-grasp has a collision-free IK solution and whose approach is a free
    /// straight line; returns it with the pre-grasp configuration.
    fn choose_grasp(
        &mut self,
        item: &str,
        arm_root: Option<Iso>,
        restarts: usize,
        dest: Option<(&str, Vec<(String, f64)>)>,
    ) -> Option<(Grasp, Vec<f64>)> {
        let pose = self.sim.body_pose(item).ok()?;
        let size = self.sim.object_size(item).ok()?;
        let (lo, _) = world_aabb(&crate::scene::ShapeSpec::Box(size), &pose);
        let open = SceneOptions { opening: Some(0.04), arm_root, ..Default::default() };
        let near =
            SceneOptions { exclude: vec![item.to_string()], opening: Some(0.04), arm_root, ..Default::default() };
        let ps = self.planning(&open);
        let ps_near = self.planning(&near);
        let seed = self.sim.arm_positions();
        let mut rng = self.rng.clone();
        let mut grasps = box_grasps(&pose, size, lo.z);
        // Prefer approaches that come from the robot's side.
        let root = ps.arm_root.translation;
        grasps.sort_by(|a, b| {
            let score = |g: &Grasp| {
                -(g.tcp.translation - root).normalize().dot(g.approach) - if g.kind == "top" { 0.2 } else { 0.0 }
            };
            score(b).total_cmp(&score(a))
        });
        let tcp_offset = self.sim_tcp_offset();
        for g in grasps {
            let Some(pre_q) = ps.ik(&self.model, &g.pregrasp(PREGRASP), &seed, restarts, &mut rng, false) else {
                continue;
            };
            if ps_near.cartesian(&self.model, &pre_q, &g.tcp, true).is_none() {
                continue;
            }
            // Held this way, can the box be put down where the plan takes it?
            if let Some((place, drawers)) = &dest {
                let hand = g.tcp * tcp_offset.inverse();
                let rel = hand.inverse() * pose;
                self.rng = rng.clone();
                let ok = self
                    .choose_placement(
                        item,
                        place,
                        Some(rel),
                        arm_root,
                        drawers.clone(),
                        restarts.min(PROBE_RESTARTS),
                        12,
                    )
                    .is_some();
                rng = self.rng.clone();
                if !ok {
                    continue;
                }
            }
            self.rng = rng;
            return Some((g, pre_q));
        }
        self.rng = rng;
        None
    }

    /// Where to put the held `item` in `place`: the TCP pose of a free placement whose pre-placement has a
    /// collision-free IK solution and whose descent is a free straight line.
    #[allow(clippy::too_many_arguments)]
    fn choose_placement(
        &mut self,
        item: &str,
        place: &str,
        held: Option<Iso>,
        arm_root: Option<Iso>,
        drawers: Vec<(String, f64)>,
        restarts: usize,
        tries: usize,
    ) -> Option<(Iso, Vec<f64>, String)> {
        let size = self.sim.object_size(item).ok()?;
        // The item in the hand frame (given, or as it is held now) and the TCP in the item's frame.
        let tcp_offset = self.sim_tcp_offset();
        let item_now = self.sim.body_pose(item).ok()?;
        let hand_rel = held.unwrap_or_else(|| self.sim.hand_pose().inverse() * item_now);
        let item_to_tcp = hand_rel.inverse() * tcp_offset;
        let support = self.support_of(place)?;
        let geometry = self.world.places.get(place)?.geometry.clone();
        let others: Vec<([f64; 2], [f64; 2])> = self
            .sim
            .object_names()
            .iter()
            .filter(|o| o.as_str() != item)
            .filter_map(|o| {
                let p = self.sim.body_pose(o).ok()?;
                let (lo, hi) = world_aabb(&crate::scene::ShapeSpec::Box(self.sim.object_size(o).ok()?), &p);
                Some(([(lo.x + hi.x) / 2.0, (lo.y + hi.y) / 2.0], [(hi.x - lo.x) / 2.0, (hi.y - lo.y) / 2.0]))
            })
            .collect();
        let current_rot = item_now.rotation;
        let mut preplace = PREPLACE;
        let candidates: Vec<Iso> = match &geometry {
            PlaceGeometry::Surface { top, min, max } => placements(*top, *min, *max, size, current_rot, &others),
            PlaceGeometry::Container { drawer } => {
                let d = self.scene.drawer(drawer)?;
                let opening = drawers
                    .iter()
                    .find(|(n, _)| n == drawer)
                    .map(|(_, o)| *o)
                    .unwrap_or_else(|| self.sim.drawer_position(drawer).unwrap_or(0.0));
                let axis = DVec3::from_array(d.axis).normalize();
                let frame = d.frame.iso() * Iso::from_translation(axis * opening);
                let (mn, mx) = (DVec3::from_array(d.interior.min), DVec3::from_array(d.interior.max));
                // The interior's floor in the world (the drawer frame is not rotated about x or y here).
                let lo = frame.transform_point(mn);
                let hi = frame.transform_point(mx);
                let floor = lo.z.min(hi.z);
                // A box taller than the drawer would jam it against the counter when it closes.
                let (blo, bhi) = world_aabb(&crate::scene::ShapeSpec::Box(size), &Iso::from_rotation(current_rot));
                if bhi.z - blo.z > (hi.z - lo.z).abs() + 0.005 {
                    self.placement_note = Some(format!(
                        "{item} is {:.3} m tall and {drawer} holds {:.3} m",
                        bhi.z - blo.z,
                        (hi.z - lo.z).abs()
                    ));
                    return None;
                }
                let (mut min, mut max) = ([lo.x.min(hi.x), lo.y.min(hi.y)], [lo.x.max(hi.x), lo.y.max(hi.y)]);
                // Only the part no fixture covers can be reached from above.
                for f in &self.scene.spec.fixtures {
                    let (flo, fhi) = world_aabb(&f.shape, &f.pose.iso());
                    if flo.z > floor
                        && flo.z < floor + 0.4
                        && fhi.x > min[0]
                        && flo.x < max[0]
                        && fhi.y > min[1]
                        && flo.y < max[1]
                    {
                        (min, max) = uncovered(min, max, [flo.x, flo.y], [fhi.x, fhi.y]);
                    }
                }
                // Come in from above the drawer's walls and front panel, with room to spare.
                let top =
                    d.parts.iter().map(|p| world_aabb(&p.shape, &(frame * p.pose.iso())).1.z).fold(floor, f64::max);
                preplace = preplace.max(top - floor + CONTAINER_CLEARANCE);
                placements(floor, min, max, size, current_rot, &others)
            }
            _ => return None,
        };
        let opts = SceneOptions {
            opening: None,
            arm_root,
            drawers: drawers.clone(),
            held: Some((item.to_string(), hand_rel)),
            ..Default::default()
        };
        // The descent is checked against everything, the support included, with the box's model shrunk so
        // that only the arm and hand can touch the support.
        let near = SceneOptions {
            opening: None,
            arm_root,
            drawers,
            held: Some((item.to_string(), hand_rel)),
            held_shrink: HELD_SHRINK,
            ..Default::default()
        };
        let ps = self.planning(&opts);
        let ps_near = self.planning(&near);
        let seed = self.sim.arm_positions();
        let mut rng = self.rng.clone();
        let (mut no_ik, mut no_line) = (0, 0);
        for pose in candidates.iter().take(tries) {
            let tcp = *pose * item_to_tcp;
            let pre = Iso::new(tcp.translation + DVec3::Z * preplace, tcp.rotation);
            let Some(pre_q) = ps.ik(&self.model, &pre, &seed, restarts, &mut rng, false) else {
                no_ik += 1;
                continue;
            };
            if ps_near.cartesian(&self.model, &pre_q, &tcp, true).is_some() {
                self.rng = rng;
                return Some((tcp, pre_q, support));
            }
            no_line += 1;
        }
        tracing::debug!(
            "placing {item} in {place}: {} candidates, {no_ik} without IK, {no_line} without a free descent",
            candidates.len()
        );
        self.rng = rng;
        None
    }

    /// Why `choose_grasp` found nothing, for messages.
    fn no_grasp(&mut self, item: &str) -> String {
        match self.placement_note.take() {
            Some(why) => format!("no grasp of {item} lets it be put where the plan takes it: {why}"),
            None => format!("no reachable grasp of {item}"),
        }
    }

    /// Why `choose_placement` found nothing, for messages.
    fn no_spot(&mut self, item: &str, place: &str) -> String {
        match self.placement_note.take() {
            Some(why) => format!("{item} does not fit in {place}: {why}"),
            None => format!("no reachable free spot for {item} in {place}"),
        }
    }

    fn sim_tcp_offset(&self) -> Iso {
        self.sim.hand_pose().inverse() * self.sim.tcp_pose()
    }

    fn handle_grasp(
        &mut self,
        drawer: &str,
        opening: Option<f64>,
        arm_root: Option<Iso>,
        restarts: usize,
    ) -> Option<(Grasp, Vec<f64>)> {
        let d = self.scene.drawer(drawer)?.clone();
        let now = self.sim.drawer_position(drawer).ok()?;
        let opening = opening.unwrap_or(now);
        let axis = self.sim.drawer_axis_world(drawer).ok()?;
        let center = (d.frame.iso()
            * Iso::from_translation(DVec3::from_array(d.axis).normalize() * opening)
            * d.handle.pose.iso())
        .translation;
        let bar = d.handle.shape.half_extents()[2] * 2.0;
        let opts = SceneOptions {
            opening: Some(0.04),
            arm_root,
            drawers: vec![(drawer.to_string(), opening)],
            ..Default::default()
        };
        let near = SceneOptions {
            exclude: vec![d.handle.name.clone()],
            opening: Some(0.04),
            arm_root,
            drawers: vec![(drawer.to_string(), opening)],
            ..Default::default()
        };
        let ps = self.planning(&opts);
        let ps_near = self.planning(&near);
        let seed = self.sim.arm_positions();
        let mut rng = self.rng.clone();
        for g in handle_grasps(center, axis, bar) {
            let Some(pre_q) = ps.ik(&self.model, &g.pregrasp(PREGRASP), &seed, restarts, &mut rng, false) else {
                continue;
            };
            if ps_near.cartesian(&self.model, &pre_q, &g.tcp, true).is_some() {
                self.rng = rng;
                return Some((g, pre_q));
            }
        }
        self.rng = rng;
        None
    }

    // ----- the skills ---------------------------------------------------------------------------------

    fn navigate(&mut self, to: &str, rest: &[PlanStep]) -> SkillResult {
        let next = rest.first();
        let arg = |s: &PlanStep, i: usize| s.args.get(i).cloned().unwrap_or_default();
        let place =
            self.world.places.get(to).cloned().ok_or_else(|| SkillError::Failed(format!("`{to}` is not a place")))?;
        self.pending = None;
        let target: Vec<f64>;
        let what: String;
        match (next.map(|n| n.name.as_str()), &place.geometry) {
            (_, PlaceGeometry::Free) => {
                target = self.home.clone();
                what = "home".into();
            }
            (Some("pick-up"), _) if next.is_some_and(|n| arg(n, 2) == to) => {
                let n = next.expect("checked");
                let item = self.item_of(&arg(n, 1))?;
                let dest = Self::destination(&arg(n, 1), &rest[1..]);
                let Some((g, q)) = self.choose_grasp(&item, None, IK_RESTARTS, dest.as_deref().map(|d| (d, vec![])))
                else {
                    return failed(self.no_grasp(&item));
                };
                what = format!("the pre-grasp of {item} ({} grasp)", g.kind);
                self.pending = Some(Pending::Pick { item, grasp: g });
                target = q;
            }
            (Some("place"), _) if next.is_some_and(|n| arg(n, 2) == to) => {
                let n = next.expect("checked");
                let item = self.item_of(&arg(n, 1))?;
                if self.sim.grasped() != Some(item.as_str()) {
                    return failed(format!("{item} is not in the hand"));
                }
                let Some((tcp, q, support)) = self.choose_placement(&item, to, None, None, vec![], IK_RESTARTS, 40)
                else {
                    return failed(self.no_spot(&item, to));
                };
                what = format!("above a free spot for {item}");
                self.pending = Some(Pending::Place { item, tcp, support });
                target = q;
            }
            (Some("open-drawer" | "close-drawer"), PlaceGeometry::Handle { drawer }) => {
                let drawer = drawer.clone();
                let Some((g, q)) = self.handle_grasp(&drawer, None, None, IK_RESTARTS) else {
                    return failed(format!("no reachable grasp of {drawer}'s handle"));
                };
                what = format!("in front of {drawer}'s handle");
                self.pending = Some(Pending::Handle { drawer, grasp: g });
                target = q;
            }
            _ => {
                // No manipulation follows here: the symbolic move needs no motion.
                self.robot_place = to.to_string();
                return Ok(format!("at {to}"));
            }
        }
        self.move_to(&format!("navigate to {to}"), &target, &SceneOptions::default())?;
        self.robot_place = to.to_string();
        Ok(format!("TCP at {what}"))
    }

    fn pick_up(&mut self, item_pddl: &str, holder: &str, rest: &[PlanStep]) -> SkillResult {
        let item = self.item_of(item_pddl)?;
        if self.sim.grasped().is_some() {
            return failed("the hand is not empty");
        }
        let grasp = match self.pending.take() {
            Some(Pending::Pick { item: i, grasp }) if i == item => grasp,
            _ => {
                let dest = Self::destination(item_pddl, rest);
                let Some((g, q)) = self.choose_grasp(&item, None, IK_RESTARTS, dest.as_deref().map(|d| (d, vec![])))
                else {
                    return failed(self.no_grasp(&item));
                };
                self.move_to(&format!("to the pre-grasp of {item}"), &q, &SceneOptions::default())?;
                g
            }
        };
        self.allowed.bodies = vec![item.clone()];
        self.gripper(0.04, 1.0)?;
        let near = SceneOptions { exclude: vec![item.clone()], opening: Some(0.04), ..Default::default() };
        self.straight(&format!("approach {item}"), &grasp.tcp, &near, true, None)?;
        // Close by motor until both fingertips touch the box.
        let target = (grasp.width / 2.0 - 0.006).max(0.0);
        self.sim.set_gripper_target(target);
        let mut settled = 0;
        for _ in 0..((1.5 / self.sim.dt()) as usize) {
            self.step()?;
            let touching = self.sim.fingers_touching(&item);
            let v = self.sim.finger_velocities();
            settled =
                if touching[0] && touching[1] && v[0].abs() < 5e-4 && v[1].abs() < 5e-4 { settled + 1 } else { 0 };
            if settled > 12 {
                break;
            }
        }
        let touching = self.sim.fingers_touching(&item);
        if !(touching[0] && touching[1]) {
            self.gripper(0.04, 0.8)?;
            return failed(format!(
                "the fingers closed without gripping {item} (left {}, right {})",
                touching[0], touching[1]
            ));
        }
        if let Err(e) = self.sim.attach(&item) {
            return failed(e.to_string());
        }
        self.sim.hold_fingers();
        let lift_to = Iso::new(self.tcp_world().translation + DVec3::Z * LIFT, self.tcp_world().rotation);
        let support = self.support_of(holder).unwrap_or_default();
        let lift = SceneOptions { exclude: vec![support], ..Default::default() };
        self.straight(&format!("lift {item}"), &lift_to, &lift, false, None)?;
        if self.opts.inject == Some(Fault::SlipAfterPick) && !self.fault_fired {
            self.fault_fired = true;
            self.log(Level::Warn, &format!("injected fault: {item} slips out of the hand"));
            self.sim.detach();
            self.gripper(0.04, 0.5)?;
            self.steps_for(0.8)?;
        }
        Ok(format!("holding {item} ({} grasp)", grasp.kind))
    }

    fn place(&mut self, item_pddl: &str, holder: &str) -> SkillResult {
        let item = self.item_of(item_pddl)?;
        if self.sim.grasped() != Some(item.as_str()) {
            return failed(format!("{item} is not in the hand"));
        }
        let (tcp, support) = match self.pending.take() {
            Some(Pending::Place { item: i, tcp, support }) if i == item => (tcp, support),
            _ => {
                let Some((tcp, q, support)) = self.choose_placement(&item, holder, None, None, vec![], IK_RESTARTS, 40)
                else {
                    return failed(self.no_spot(&item, holder));
                };
                self.move_to(&format!("above a spot for {item}"), &q, &SceneOptions::default())?;
                (tcp, support)
            }
        };
        let near = SceneOptions { exclude: vec![support.clone()], ..Default::default() };
        let it = item.clone();
        let sup = support.clone();
        // Down until the box touches its support, or (a safety stop) the arm touches anything.
        let touched = move |s: &Sim| s.touching(&it, &sup, 0.001) || s.robot_touches_scene(0.0005);
        self.straight(&format!("lower {item}"), &tcp, &near, false, Some(&touched))?;
        let approach = tcp.rotation * DVec3::Z;
        // Let go: the box is free from the moment the weld is removed; the fingers may brush it as they open.
        self.allowed.bodies = vec![item.clone()];
        self.sim.detach();
        self.gripper(0.04, 0.8)?;
        let _ = support;
        let exclude = vec![item.clone()];
        self.retreat(&[-approach * 0.09 + DVec3::Z * 0.02, DVec3::Z * 0.08, -approach * 0.06], &exclude)?;
        self.steps_for(0.3)?;
        Ok(format!("released {item}"))
    }

    fn drawer_action(&mut self, drawer_pddl: &str, handle_pddl: &str, open: bool) -> SkillResult {
        let drawer = self
            .drawer_of(drawer_pddl)
            .or_else(|| self.drawer_of(handle_pddl))
            .ok_or_else(|| SkillError::Failed(format!("`{drawer_pddl}` is not a drawer")))?;
        let spec =
            self.scene.drawer(&drawer).cloned().ok_or_else(|| SkillError::Failed(format!("no drawer {drawer}")))?;
        if self.sim.grasped().is_some() {
            return failed("the hand is not empty");
        }
        let grasp = match self.pending.take() {
            Some(Pending::Handle { drawer: d, grasp }) if d == drawer => grasp,
            _ => {
                let Some((g, q)) = self.handle_grasp(&drawer, None, None, IK_RESTARTS) else {
                    return failed(format!("no reachable grasp of {drawer}'s handle"));
                };
                self.move_to(&format!("in front of {drawer}'s handle"), &q, &SceneOptions::default())?;
                g
            }
        };
        let handle = spec.handle.name.clone();
        self.allowed.bodies = vec![handle.clone(), drawer.clone()];
        self.gripper(0.04, 1.0)?;
        let near = SceneOptions { exclude: vec![handle.clone()], opening: Some(0.04), ..Default::default() };
        self.straight("approach the handle", &grasp.tcp, &near, true, None)?;
        // A friction grasp: the fingers squeeze the bar.
        self.sim.set_gripper_target(0.0);
        let mut settled = 0;
        for _ in 0..((1.2 / self.sim.dt()) as usize) {
            self.step()?;
            let t = self.sim.fingers_touching(&handle);
            let v = self.sim.finger_velocities();
            settled = if t[0] && t[1] && v[0].abs() < 5e-4 && v[1].abs() < 5e-4 { settled + 1 } else { 0 };
            if settled > 12 {
                break;
            }
        }
        let t = self.sim.fingers_touching(&handle);
        if !(t[0] && t[1]) {
            self.gripper(0.04, 0.8)?;
            return failed(format!("the fingers did not close on the handle (left {}, right {})", t[0], t[1]));
        }
        let target = if open { spec.open_target() } else { spec.limits[0] };
        let now = self.sim.drawer_position(&drawer).unwrap_or(0.0);
        let axis = self.sim.drawer_axis_world(&drawer).unwrap_or(DVec3::X);
        let stuck = open && self.opts.inject == Some(Fault::DrawerStuck) && !self.fault_fired;
        if stuck {
            self.fault_fired = true;
            self.log(Level::Warn, &format!("injected fault: {drawer} sticks"));
            self.sim.set_drawer_friction(&drawer, 400.0).ok();
        }
        // Close a little past the stop, so the drawer seats against it.
        let overshoot = if open { 0.0 } else { -0.004 };
        let tcp = self.tcp_world();
        let goal = Iso::new(tcp.translation + axis * (target - now + overshoot), tcp.rotation);
        let moved = self.pull(&goal)?;
        if stuck {
            self.sim.set_drawer_friction(&drawer, spec.friction).ok();
        }
        self.gripper(0.04, 0.8)?;
        let away = Iso::new(self.tcp_world().translation + axis * 0.08, self.tcp_world().rotation);
        self.straight("retreat from the handle", &away, &SceneOptions::default(), false, None)?;
        let after = self.sim.drawer_position(&drawer).unwrap_or(0.0);
        Ok(format!(
            "{} the drawer: {:.3} -> {:.3} m (hand moved {:.3} m)",
            if open { "pulled" } else { "pushed" },
            now,
            after,
            moved
        ))
    }

    /// Pulls or pushes the grasped handle along a straight line at a slow, constant pace.
    fn pull(&mut self, goal: &Iso) -> Result<f64, SkillError> {
        let start = self.sim.arm_positions();
        let from = self.tcp_world();
        let ps = self.planning(&SceneOptions::default());
        let Some(path) = ps.cartesian(&self.model, &start, goal, false) else {
            return failed("no straight pull");
        };
        // Slow enough for the drawer to follow: about 5 cm/s at the hand.
        let lim = Limits {
            velocity: self.model.limits().map(|l| l.velocity * 0.05).collect(),
            acceleration: self.model.accel_limits.iter().map(|a| a * 0.05).collect(),
        };
        let traj = time_parameterize(&path, &lim, 0.15, self.sim.dt());
        let (mut q, mut qd) = (vec![0.0; 7], vec![0.0; 7]);
        let t0 = self.sim.time();
        while self.sim.time() - t0 <= traj.duration() + 0.3 {
            traj.sample(self.sim.time() - t0 + self.sim.dt(), &mut q, &mut qd);
            self.sim.set_arm_trajectory_point(&q, &qd);
            self.step()?;
        }
        Ok((self.tcp_world().translation - from.translation).length())
    }

    // ----- the base ---------------------------------------------------------------------------------

    /// Chooses a parking pose from which every grasp, placement and handle pose of the task is reachable,
    /// plans a collision-free path there and drives it.
    pub(super) fn park(&mut self) -> Result<(), String> {
        let b = self.scene.spec.robot.base.clone();
        let (fp, top) = footprint(self.scene, &self.model, &self.home);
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
            let axis = DVec3::from_array(d.axis).normalize();
            for o in [0.0, d.open_target()] {
                targets.push((d.frame.iso() * Iso::from_translation(axis * o) * d.handle.pose.iso()).translation);
            }
        }
        for l in &self.problem.goal {
            if l.atom.pred == "in"
                && l.positive
                && let Some(crate::pddl::ast::Term::Obj(p)) = l.atom.args.get(1)
                && let Some(place) = self.world.places.get(p)
            {
                match &place.geometry {
                    PlaceGeometry::Surface { top, min, max } => {
                        targets.push(DVec3::new(0.5 * (min[0] + max[0]), 0.5 * (min[1] + max[1]), *top))
                    }
                    PlaceGeometry::Container { drawer } => {
                        if let Some(d) = self.scene.drawer(drawer) {
                            let axis = DVec3::from_array(d.axis).normalize();
                            let c = (DVec3::from_array(d.interior.min) + DVec3::from_array(d.interior.max)) * 0.5;
                            targets.push(
                                (d.frame.iso() * Iso::from_translation(axis * d.open_target())).transform_point(c),
                            );
                        }
                    }
                    _ => {}
                }
            }
        }
        let start = self.sim.base_pose();
        let lo = targets.iter().fold([start[0], start[1]], |a, p| [a[0].min(p.x), a[1].min(p.y)]);
        let hi = targets.iter().fold([start[0], start[1]], |a, p| [a[0].max(p.x), a[1].max(p.y)]);
        let bounds = Rect { min: [lo[0] - 0.8, lo[1] - 0.8], max: [hi[0] + 0.8, hi[1] + 0.8] };
        let candidates = parking_candidates(&park_checker, b.mount, &targets, bounds, 0.05);
        let mut best: Option<([f64; 3], usize)> = None;
        let needed = self.probe_count();
        for c in candidates.iter().take(60) {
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
        if reached < needed {
            self.log(
                Level::Warn,
                &format!(
                    "parking at ({:.2}, {:.2}): only {reached} of {needed} manipulation poses are reachable",
                    goal[0], goal[1]
                ),
            );
        }
        let drive_checker = BaseChecker::new(self.scene, fp, top, |d| self.sim.drawer_position(d).unwrap_or(0.0), 0.02);
        let mut rng: ChaCha8Rng = self.rng.clone();
        let Some(path) = plan_path(
            &drive_checker,
            Rect { min: [bounds.min[0] - 1.0, bounds.min[1] - 1.0], max: [bounds.max[0] + 1.0, bounds.max[1] + 1.0] },
            start,
            goal,
            &mut rng,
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

    /// How many probes `probe` makes.
    fn probe_count(&self) -> usize {
        1 + self.world.items.len()
            + 2 * self.scene.spec.drawers.len()
            + self.problem.goal.iter().filter(|l| l.positive && l.atom.pred == "in").count()
    }

    /// Counts the manipulation poses reachable with the arm's root at `root`.
    fn probe(&mut self, root: Iso, open: &[(String, f64)]) -> usize {
        let ps = self.planning(&SceneOptions { arm_root: Some(root), ..Default::default() });
        if !ps.checker.is_free(&self.home) {
            tracing::trace!("  home in collision: {:?}", ps.checker.contact(&self.home));
            return 0;
        }
        let mut ok = 1;
        let mut held: Vec<(String, Iso)> = Vec::new();
        let items: Vec<(String, String)> = self.world.items.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        let goal_place = |pddl: &str| -> Option<String> {
            self.problem.goal.iter().find_map(|l| {
                match (l.positive, l.atom.pred.as_str(), l.atom.args.first(), l.atom.args.get(1)) {
                    (true, "in", Some(crate::pddl::ast::Term::Obj(i)), Some(crate::pddl::ast::Term::Obj(p)))
                        if i == pddl =>
                    {
                        Some(p.clone())
                    }
                    _ => None,
                }
            })
        };
        let dests: Vec<Option<String>> = items.iter().map(|(p, _)| goal_place(p)).collect();
        for ((_, item), dest) in items.iter().zip(&dests) {
            let found =
                self.choose_grasp(item, Some(root), PROBE_RESTARTS, dest.as_deref().map(|d| (d, open.to_vec())));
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
                let found = self.handle_grasp(&d.name, Some(o), Some(root), PROBE_RESTARTS).is_some();
                tracing::trace!("  handle of {} at {o}: {found}", d.name);
                if found {
                    ok += 1;
                }
            }
        }
        let goals: Vec<(String, String)> = self
            .problem
            .goal
            .iter()
            .filter(|l| l.positive && l.atom.pred == "in")
            .filter_map(|l| match (l.atom.args.first(), l.atom.args.get(1)) {
                (Some(crate::pddl::ast::Term::Obj(i)), Some(crate::pddl::ast::Term::Obj(p))) => {
                    Some((self.world.items.get(i)?.clone(), p.clone()))
                }
                _ => None,
            })
            .collect();
        for (item, place) in goals {
            if let Some((_, rel)) = held.iter().find(|(i, _)| *i == item).cloned() {
                let found = self
                    .choose_placement(&item, &place, Some(rel), Some(root), open.to_vec(), PROBE_RESTARTS, 12)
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
        };
        let traj = time_parameterize(path, &lim, 0.2, self.sim.dt());
        let (mut q, mut qd) = (vec![0.0; 3], vec![0.0; 3]);
        let t0 = self.sim.time();
        let planned: Vec<DVec3> = traj.q.iter().step_by(24).map(|p| DVec3::new(p[0], p[1], 0.02)).collect();
        self.rec.set_clock(&self.sim);
        self.rec.event(crate::record::Event::Path {
            name: "base",
            kind: crate::record::PathKind::Planned,
            points: &planned,
        });
        let mut executed = Vec::new();
        let mut k = 0;
        while self.sim.time() - t0 <= traj.duration() + 1.0 {
            traj.sample(self.sim.time() - t0 + self.sim.dt(), &mut q, &mut qd);
            self.sim.set_base_target([q[0], q[1], q[2]], [qd[0], qd[1], qd[2]]);
            self.step()?;
            if k % 24 == 0 {
                let p = self.sim.base_pose();
                executed.push(DVec3::new(p[0], p[1], 0.02));
            }
            k += 1;
            if self.sim.time() - t0 > traj.duration() {
                let p = self.sim.base_pose();
                let end = path.last().expect("non-empty");
                if (p[0] - end[0]).abs() < 0.003 && (p[1] - end[1]).abs() < 0.003 && (p[2] - end[2]).abs() < 0.005 {
                    break;
                }
            }
        }
        self.rec.set_clock(&self.sim);
        self.rec.event(crate::record::Event::Path {
            name: "base",
            kind: crate::record::PathKind::Executed,
            points: &executed,
        });
        Ok(())
    }

    /// Trajectory optimization of a planned path (when `--motion trajopt`); `None` keeps the path.
    fn optimize(&mut self, ps: &PlanningScene, path: &[Vec<f64>], name: &str) -> Option<Vec<Vec<f64>>> {
        // Seeded by the planner's simplified path; kept only if the independent check finds it free.
        let opts = crate::trajopt::TrajoptOptions {
            waypoints: 30,
            safety: f64::from(super::planning::PLANNING_MARGIN) + 0.01,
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
