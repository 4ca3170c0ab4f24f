//! `place`: put the carried box down. From above the spot chosen when the arm was brought there (a free
//! resting pose in the surface region or the drawer, whose pre-placement and descent are collision-free), the
//! hand lowers the box until it touches its support, lets go (the weld removed, the fingers opened) and
//! backs away; the box settles by physics.

use crate::math::DVec3;
use crate::sim::Sim;

use super::super::Executor;
use super::super::binding::{BoundStep, Role, SkillId};
use super::super::constraints::Constraint;
use super::super::planning::SceneOptions;
use super::{Failure, IK_RESTARTS, Pending, Prepared, Probe, Skill, SkillResult, failed};

pub(super) struct Place;

impl Skill for Place {
    fn id(&self) -> SkillId {
        SkillId::Place
    }

    fn at<'s>(&self, step: &'s BoundStep) -> Option<&'s str> {
        step.role(Role::To)
    }

    fn target(&self, ex: &Executor<'_>, step: &BoundStep) -> Option<DVec3> {
        ex.place_center(step.role(Role::To)?)
    }

    fn prepare(
        &self,
        ex: &mut Executor<'_>,
        step: &BoundStep,
        _rest: &[BoundStep],
        probe: &Probe,
    ) -> Result<Option<Prepared>, Failure> {
        let object = step.require(Role::Object).map_err(Failure::new)?;
        let to = step.require(Role::To).map_err(Failure::new)?;
        let item = ex.item_of(object)?;
        if ex.sim.grasped() != Some(item.as_str()) {
            return Err(Failure::new(format!("{item} is not in the hand")));
        }
        let tries = if probe.restarts >= IK_RESTARTS { 40 } else { 12 };
        match ex.choose_placement(&item, to, None, probe, tries) {
            Some((tcp, q, support)) => Ok(Some(Prepared {
                what: format!("above a free spot for {item}"),
                pending: Pending::Place { item, tcp, support },
                q,
            })),
            None => {
                let misfit = ex.placement_note.is_some();
                let why = ex.no_spot(&item, to);
                Err(if misfit {
                    Failure::new(why.clone()).learning(Constraint::new(
                        SkillId::Place,
                        &[(Role::Object, object), (Role::To, to)],
                        why,
                    ))
                } else {
                    Failure::reach(why)
                })
            }
        }
    }

    fn run(&self, ex: &mut Executor<'_>, step: &BoundStep, rest: &[BoundStep]) -> SkillResult {
        let object = step.require(Role::Object).map_err(Failure::new)?;
        let item = ex.item_of(object)?;
        if ex.sim.grasped() != Some(item.as_str()) {
            return failed(format!("{item} is not in the hand"));
        }
        let name = format!("above a spot for {item}");
        let Pending::Place { tcp, support, .. } =
            ex.prepared_for(step, rest, &name, |p| matches!(p, Pending::Place { item: i, .. } if *i == item))?
        else {
            return failed(format!("no spot for {item} was prepared"));
        };
        let near = SceneOptions { exclude: vec![support.clone()], ..Default::default() };
        let it = item.clone();
        let sup = support.clone();
        // Down until the box touches its support, or (a safety stop) the arm touches anything.
        let touched = move |s: &Sim| s.touching(&it, &sup, 0.001) || s.robot_touches_scene(0.0005);
        ex.straight(&format!("lower {item}"), &tcp, &near, false, Some(&touched))?;
        let approach = tcp.rotation * DVec3::Z;
        // Let go: the box is free from the moment the weld is removed; the fingers may brush it as they open.
        ex.allowed.bodies = vec![item.clone()];
        ex.sim.detach();
        ex.gripper(0.04, 0.8)?;
        let exclude = vec![item.clone()];
        ex.retreat(&[-approach * 0.09 + DVec3::Z * 0.02, DVec3::Z * 0.08, -approach * 0.06], &exclude)?;
        ex.steps_for(0.3)?;
        Ok(format!("released {item}"))
    }
}
