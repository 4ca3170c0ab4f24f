//! Choosing where the hand goes: a grasp of a box whose pre-grasp has a collision-free IK solution and whose
//! approach is a free straight line (and, held that way, whose next placement is possible), a free
//! placement in a surface region or a drawer, and a grasp of a drawer's handle.

use std::f64::consts::FRAC_PI_2;

use crate::math::{DQuat, DVec3, Iso};

use super::super::Executor;
use super::super::grasp::{Grasp, PREGRASP, box_grasps, handle_grasps, placements};
use super::super::planning::SceneOptions;
use super::super::world::{PlaceGeometry, world_aabb};
use super::{PROBE_RESTARTS, Probe};

/// Pre-placement height above the resting pose (m).
const PREPLACE: f64 = 0.08;
/// How much the carried box's model shrinks for checking its final descent (m): more than its sphere cover
/// protrudes (under 1 cm) plus the 3 mm a placement leaves under it.
pub(super) const HELD_SHRINK: f64 = 0.013;
/// How far above a container's rim the carried box comes in before it is lowered (m).
const CONTAINER_CLEARANCE: f64 = 0.04;

/// A placement the grasp must allow: the place, drawer openings to assume, and the arm's roots to check it
/// from (any will do; None: the grasp's own).
pub(super) struct DestCheck {
    pub place: String,
    pub drawers: Vec<(String, f64)>,
    pub roots: Vec<Option<Iso>>,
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

impl Executor<'_> {
    /// A grasp of `item` whose pre-grasp has a collision-free IK solution and whose approach is a free
    /// straight line; returns it with the pre-grasp configuration.
    pub(super) fn choose_grasp(
        &mut self,
        item: &str,
        probe: &Probe,
        dest: Option<&DestCheck>,
    ) -> Option<(Grasp, Vec<f64>)> {
        let (arm_root, restarts) = (probe.arm_root, probe.restarts);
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
        if self.scene.object(item).is_some_and(|o| o.is_round()) {
            // Round about its axis: the same grasps turned an eighth of a turn, too.
            let turned = pose * Iso::from_rotation(crate::math::DQuat::from_rotation_z(std::f64::consts::FRAC_PI_4));
            grasps.extend(box_grasps(&turned, size, lo.z));
        }
        // Prefer approaches that come from the robot's side.
        let root = ps.arm_root.translation;
        grasps.sort_by(|a, b| {
            let score = |g: &Grasp| {
                -(g.tcp.translation - root).normalize().dot(g.approach) - if g.kind == "top" { 0.2 } else { 0.0 }
            };
            score(b).total_cmp(&score(a))
        });
        let tcp_offset = self.sim_tcp_offset();
        let first = grasps.first().map(|g| g.tcp);
        for g in grasps {
            let Some(pre_q) = ps.ik(&self.model, &g.pregrasp(PREGRASP), &seed, restarts, &mut rng, false) else {
                tracing::trace!("  {} grasp approaching {:?}: no pre-grasp", g.kind, g.approach);
                continue;
            };
            if ps_near.cartesian(&self.model, &pre_q, &g.tcp, true).is_none() {
                tracing::trace!("  {} grasp approaching {:?}: no free approach", g.kind, g.approach);
                continue;
            }
            tracing::trace!("  {} grasp approaching {:?}: checking its placement", g.kind, g.approach);
            // Held this way, can the box be put down where the plan takes it?
            if let Some(d) = dest {
                let hand = g.tcp * tcp_offset.inverse();
                let rel = hand.inverse() * pose;
                self.rng = rng.clone();
                let mut ok = false;
                for root in &d.roots {
                    let at = Probe {
                        arm_root: root.or(arm_root),
                        restarts: restarts.min(PROBE_RESTARTS),
                        drawers: d.drawers.clone(),
                        explain: false,
                    };
                    ok = self.choose_placement(item, &d.place, Some(rel), &at, 12).is_some();
                    if ok {
                        break;
                    }
                }
                rng = self.rng.clone();
                if !ok {
                    continue;
                }
            }
            self.rng = rng;
            return Some((g, pre_q));
        }
        self.rng = rng;
        if probe.explain {
            self.blocked_note = first.and_then(|t| self.blocker(&ps_near, &t));
        }
        None
    }

    /// Where to put the held `item` in `place`: the TCP pose of a free placement whose pre-placement has a
    /// collision-free IK solution and whose descent is a free straight line.
    pub(super) fn choose_placement(
        &mut self,
        item: &str,
        place: &str,
        held: Option<Iso>,
        probe: &Probe,
        tries: usize,
    ) -> Option<(Iso, Vec<f64>, String)> {
        let (arm_root, restarts, drawers) = (probe.arm_root, probe.restarts, &probe.drawers);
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
        // The box's resting orientation: as it is, or, once in the hand (whose pose it now follows), as it
        // stood when it was picked.
        let current_rot = match &self.picked_rotation {
            Some((i, r)) if held.is_none() && i == item => *r,
            _ => item_now.rotation,
        };
        // Placements keep the box as it stands, turned about the vertical; failing that, tipped a quarter turn
        // about the fingers' axis (the hand turns with it), so a box too tall one way may lie down to fit.
        let fingers = (current_rot * (hand_rel.rotation.inverse() * DVec3::Y)).normalize();
        let tipped = [FRAC_PI_2, -FRAC_PI_2].map(|a| (DQuat::from_axis_angle(fingers, a) * current_rot).normalize());
        let mut preplace = PREPLACE;
        let (mut candidates, too_tall) = match self.placements_in(
            item,
            &geometry,
            drawers.as_slice(),
            size,
            current_rot,
            &others,
            0.005,
            &mut preplace,
        ) {
            Ok(c) => (c, None),
            Err(note) => (Vec::new(), Some(note)),
        };
        // A tipped box must be within the drawer's walls; the two ways of tipping it alternate.
        let ways: Vec<Vec<Iso>> = tipped
            .iter()
            .map(|r| {
                self.placements_in(item, &geometry, drawers, size, *r, &others, 0.0, &mut preplace).unwrap_or_default()
            })
            .collect();
        for i in 0..ways.iter().map(Vec::len).max().unwrap_or(0) {
            candidates.extend(ways.iter().filter_map(|w| w.get(i)));
        }
        if candidates.is_empty() {
            if let Some(note) = too_tall {
                self.placement_note = Some(note);
            }
            return None;
        }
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
            drawers: drawers.clone(),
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
                tracing::trace!("  no IK above {:?} (approach {:?})", pre.translation, tcp.rotation * DVec3::Z);
                no_ik += 1;
                continue;
            };
            if ps_near.cartesian(&self.model, &pre_q, &tcp, true).is_some() {
                self.rng = rng;
                return Some((tcp, pre_q, support));
            }
            tracing::trace!(
                "  no free descent to {:?} (approach {:?}): {:?}",
                tcp.translation,
                tcp.rotation * DVec3::Z,
                ps_near.tight.contact(&ps_near.space.clamp(&pre_q))
            );
            no_line += 1;
        }
        tracing::debug!(
            "placing {item} in {place}: {} candidates, {no_ik} without IK, {no_line} without a free descent",
            candidates.len()
        );
        self.rng = rng;
        if probe.explain
            && let Some(pose) = candidates.first()
        {
            self.blocked_note = self.blocker(&ps_near, &(*pose * item_to_tcp));
        }
        None
    }

    /// Candidate resting poses of a box of `size` turned `rot` in a place (a surface region, or a drawer's
    /// uncovered interior as it is or will be open); `Err` with the reason when it is too tall for the drawer.
    /// Raises `preplace` to clear a drawer's walls.
    #[allow(clippy::too_many_arguments)]
    fn placements_in(
        &self,
        item: &str,
        geometry: &PlaceGeometry,
        drawers: &[(String, f64)],
        size: [f64; 3],
        current_rot: DQuat,
        others: &[([f64; 2], [f64; 2])],
        slack: f64,
        preplace: &mut f64,
    ) -> Result<Vec<Iso>, String> {
        Ok(match geometry {
            PlaceGeometry::Surface { top, min, max } => placements(*top, *min, *max, size, current_rot, others),
            PlaceGeometry::Container { drawer } => {
                let Some(d) = self.scene.drawer(drawer) else { return Ok(Vec::new()) };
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
                if bhi.z - blo.z > (hi.z - lo.z).abs() + slack {
                    return Err(format!(
                        "{item} is {:.3} m tall and {drawer} holds {:.3} m",
                        bhi.z - blo.z,
                        (hi.z - lo.z).abs()
                    ));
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
                *preplace = preplace.max(top - floor + CONTAINER_CLEARANCE);
                placements(floor, min, max, size, current_rot, others)
            }
            _ => Vec::new(),
        })
    }

    /// What keeps the arm from a TCP pose that it can reach kinematically: the first contact of an IK
    /// solution found without collision checking (from a fixed seed, so messages do not change the run).
    fn blocker(&self, ps: &super::super::planning::PlanningScene, tcp: &Iso) -> Option<String> {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed_b10c);
        let opts = crate::motion::ik::IkOptions { restarts: 4, ..Default::default() };
        let target = ps.to_root(tcp);
        let seed = self.sim.arm_positions();
        let sol = crate::motion::ik::solve_ik(&self.model.chain, &target, &seed, &opts, &mut rng, None).ok()?;
        ps.tight.contact(&sol.q).map(|c| format!("blocked: {c}"))
    }

    /// " (blocked: ...)" when the last search from here found what blocks it.
    fn blocked(&mut self) -> String {
        self.blocked_note.take().map(|b| format!(" ({b})")).unwrap_or_default()
    }

    /// Why `choose_grasp` found nothing, for messages.
    pub(super) fn no_grasp(&mut self, item: &str) -> String {
        let blocked = self.blocked();
        match self.placement_note.take() {
            Some(why) => format!("no grasp of {item} lets it be put where the plan takes it: {why}"),
            None => format!("no reachable grasp of {item}{blocked}"),
        }
    }

    /// Why `choose_placement` found nothing, for messages.
    pub(super) fn no_spot(&mut self, item: &str, place: &str) -> String {
        let blocked = self.blocked();
        match self.placement_note.take() {
            Some(why) => format!("{item} does not fit in {place}: {why}"),
            None => format!("no reachable free spot for {item} in {place}{blocked}"),
        }
    }

    /// A grasp of a drawer's handle (at `opening`, or where it is) whose pre-grasp has a collision-free IK
    /// solution, whose approach is free and from which the arm can make the drawer's stroke.
    pub(super) fn handle_grasp(
        &mut self,
        drawer: &str,
        opening: Option<f64>,
        probe: &Probe,
    ) -> Option<(Grasp, Vec<f64>)> {
        let (arm_root, restarts) = (probe.arm_root, probe.restarts);
        let d = self.scene.drawer(drawer)?.clone();
        let now = self.sim.drawer_position(drawer).ok()?;
        let opening = opening.unwrap_or(now);
        let axis = self.sim.drawer_axis_world(drawer).ok()?;
        let center = self.handle_center(drawer, Some(opening))?;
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
        // The stroke that follows: open from (nearly) closed, close from open.
        let travel = if opening < 0.5 * d.open_target() { d.open_target() - opening } else { d.limits[0] - opening };
        for g in handle_grasps(center, axis, bar) {
            let Some(pre_q) = ps.ik(&self.model, &g.pregrasp(PREGRASP), &seed, restarts, &mut rng, false) else {
                continue;
            };
            let Some(approach) = ps_near.cartesian(&self.model, &pre_q, &g.tcp, true) else { continue };
            // The arm must be able to make the stroke along the slide axis from the grasp.
            let at_grasp = approach.last().cloned().unwrap_or_else(|| pre_q.clone());
            // (3 cm longer than the drawer travels: the arm starts it from where the squeeze left the hand.)
            let stroke = Iso::new(g.tcp.translation + axis * (travel + 0.03 * travel.signum()), g.tcp.rotation);
            if ps_near.cartesian(&self.model, &at_grasp, &stroke, false).is_some() {
                self.rng = rng;
                return Some((g, pre_q));
            }
        }
        self.rng = rng;
        None
    }
}
