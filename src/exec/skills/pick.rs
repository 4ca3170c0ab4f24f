//! `pick`: take a box off its support. The hand opens, comes straight in to the grasp chosen when the arm
//! was brought to the pre-grasp (a top or side grasp whose pre-grasp and approach are collision-free and
//! that lets the box be put where the plan takes it next), the fingers close by motor until both touch the
//! box and stop moving, the box is welded to the hand, and the hand lifts it straight up.

use crate::math::{DVec3, Iso};
use crate::record::Level;

use super::super::binding::{BoundStep, Role, SkillId};
use super::super::constraints::Constraint;
use super::super::planning::SceneOptions;
use super::super::{Executor, Fault};
use super::choose::DestCheck;
use super::{APPROACH_SPEED, Failure, Pending, Prepared, Probe, Skill, SkillResult, failed};

/// Lift after a pick (m).
const LIFT: f64 = 0.08;
/// Most a finger may move in one step for the grip to count as settled (m).
const FINGERS_STILL: f64 = 5e-5;

pub(super) struct Pick;

impl Skill for Pick {
    fn id(&self) -> SkillId {
        SkillId::Pick
    }

    fn at<'s>(&self, step: &'s BoundStep) -> Option<&'s str> {
        step.role(Role::From)
    }

    fn target(&self, ex: &Executor<'_>, step: &BoundStep) -> Option<crate::math::DVec3> {
        let item = ex.world.items.get(step.role(Role::Object)?)?;
        ex.sim.body_pose(item).ok().map(|p| p.translation)
    }

    fn prepare(
        &self,
        ex: &mut Executor<'_>,
        step: &BoundStep,
        rest: &[BoundStep],
        probe: &Probe,
    ) -> Result<Option<Prepared>, Failure> {
        let object = step.require(Role::Object).map_err(Failure::new)?;
        let item = ex.item_of(object)?;
        if ex.sim.grasped().is_some() {
            return Err(Failure::new("the hand is not empty"));
        }
        // Held this way, the box must fit where the plan puts it next: checked from the base pose that
        // placement will be made from (here, or near the destination when it is beyond the arm's reach).
        let dest = Executor::destination(object, rest).map(|place| {
            let drawers = ex.assumed_open_drawers(&place);
            let roots = ex.placement_roots(&place, probe.arm_root);
            DestCheck { place, drawers, roots }
        });
        match ex.choose_grasp(&item, probe, dest.as_ref()) {
            Some((g, q)) => Ok(Some(Prepared {
                what: format!("the pre-grasp of {item} ({} grasp)", g.kind),
                pending: Pending::Pick { item, grasp: g },
                q,
            })),
            None => {
                let misfit = ex.placement_note.is_some();
                let why = ex.no_grasp(&item);
                Err(match dest {
                    // No way of holding it lets it into its destination: the plan must put it elsewhere.
                    Some(d) if misfit => Failure::new(why.clone()).learning(Constraint::new(
                        SkillId::Place,
                        &[(Role::Object, object), (Role::To, &d.place)],
                        why,
                    )),
                    _ => Failure::reach(why),
                })
            }
        }
    }

    fn run(&self, ex: &mut Executor<'_>, step: &BoundStep, rest: &[BoundStep]) -> SkillResult {
        let object = step.require(Role::Object).map_err(Failure::new)?;
        let holder = step.role(Role::From);
        let item = ex.item_of(object)?;
        if ex.sim.grasped().is_some() {
            return failed("the hand is not empty");
        }
        let name = format!("to the pre-grasp of {item}");
        let Pending::Pick { grasp, .. } =
            ex.prepared_for(step, rest, &name, |p| matches!(p, Pending::Pick { item: i, .. } if *i == item))?
        else {
            return failed(format!("no grasp of {item} was prepared"));
        };
        ex.allowed.bodies = vec![item.clone()];
        ex.gripper(0.04, 1.0)?;
        let near = SceneOptions { exclude: vec![item.clone()], opening: Some(0.04), ..Default::default() };
        ex.straight(&format!("approach {item}"), &grasp.tcp, &near, true, None)?;
        // Close by motor until both fingertips touch the box.
        let target = (grasp.width / 2.0 - 0.006).max(0.0);
        ex.sim.set_gripper_target(target);
        // Settled: both fingers touch and neither moved more than FINGERS_STILL in each of 12 steps. Positions,
        // not joint velocities: pinching fingers' velocities stay near 0.1 m/s while they do not move (the
        // contacts' position correction undoes them), so a velocity test never passed, every close ran its
        // full 1.5 s, and a pinched can kept turning between the fingers until it was welded tipped.
        let mut settled = 0;
        let mut last = ex.sim.finger_positions();
        for _ in 0..((1.5 / ex.sim.dt()) as usize) {
            ex.step()?;
            let touching = ex.sim.fingers_touching(&item);
            let now = ex.sim.finger_positions();
            let still = (now[0] - last[0]).abs() < FINGERS_STILL && (now[1] - last[1]).abs() < FINGERS_STILL;
            last = now;
            settled = if touching[0] && touching[1] && still { settled + 1 } else { 0 };
            if settled > 12 {
                break;
            }
        }
        let touching = ex.sim.fingers_touching(&item);
        if !(touching[0] && touching[1]) {
            ex.gripper(0.04, 0.8)?;
            return failed(format!(
                "the fingers closed without gripping {item} (left {}, right {})",
                touching[0], touching[1]
            ));
        }
        if let Ok(p) = ex.sim.body_pose(&item) {
            ex.picked_rotation = Some((item.clone(), p.rotation));
        }
        if let Err(e) = ex.sim.attach(&item) {
            return failed(e.to_string());
        }
        ex.sim.hold_fingers();
        // Lift: straight up, or up and back along the approach, whichever is free of everything but the
        // support the box leaves; straight up unchecked if neither is (the box may graze its support).
        let tcp = ex.tcp_world();
        let back = -(tcp.rotation * DVec3::Z);
        let support = holder.and_then(|h| ex.support_of(h)).unwrap_or_default();
        let lift = SceneOptions { exclude: vec![support], ..Default::default() };
        let ps = ex.planning(&lift);
        let start = ex.sim.arm_positions();
        let up = Iso::new(tcp.translation + DVec3::Z * LIFT, tcp.rotation);
        let path = [DVec3::Z, (DVec3::Z + back * 0.7).normalize()]
            .into_iter()
            .find_map(|d| ps.cartesian(&ex.model, &start, &Iso::new(tcp.translation + d * LIFT, tcp.rotation), true))
            .or_else(|| ps.cartesian(&ex.model, &start, &up, false));
        let Some(path) = path else { return failed(format!("no straight lift of {item}")) };
        ex.follow(&format!("lift {item}"), &path, APPROACH_SPEED, None)?;
        if ex.opts.inject == Some(Fault::SlipAfterPick) && !ex.fault_fired {
            ex.fault_fired = true;
            ex.log(Level::Warn, &format!("injected fault: {item} slips out of the hand"));
            ex.sim.detach();
            ex.gripper(0.04, 0.5)?;
            ex.steps_for(0.8)?;
        }
        Ok(format!("holding {item} ({} grasp)", grasp.kind))
    }
}
