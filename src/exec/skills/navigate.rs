//! `navigate`: the robot goes to a place. Where a manipulation follows there, the arm moves to its pre-pose
//! (the pre-grasp of the box the next action picks, above the spot the carried box goes, in front of a
//! handle), planned collision-free with the carried box as part of the robot; when that pose is out of reach
//! from where the base stands, the base drives to a parking pose from which it is reachable first. Free
//! space (the start, "nowhere") means the arm's home. Otherwise the move is symbolic.

use super::super::Executor;
use super::super::binding::{BoundStep, Role, SkillId};
use super::super::planning::SceneOptions;
use super::super::world::PlaceGeometry;
use super::{Failure, Skill, SkillResult, skill};

pub(super) struct Navigate;

impl Skill for Navigate {
    fn id(&self) -> SkillId {
        SkillId::Navigate
    }

    fn run(&self, ex: &mut Executor<'_>, step: &BoundStep, rest: &[BoundStep]) -> SkillResult {
        let to = step.require(Role::To).map_err(Failure::new)?;
        let place = ex.world.places.get(to).cloned().ok_or_else(|| Failure::new(format!("`{to}` is not a place")))?;
        ex.pending = None;
        if let PlaceGeometry::Free = place.geometry {
            let home = ex.home.clone();
            ex.move_to(&format!("navigate to {to}"), &home, &SceneOptions::default())?;
            ex.robot_place = to.to_string();
            return Ok("TCP at home".into());
        }
        // The manipulation that follows here, if any, decides where the arm goes.
        let next = rest.first().filter(|n| n.skill.manipulates() && skill(n.skill).at(n) == Some(to));
        let Some(next) = next else {
            ex.robot_place = to.to_string();
            return Ok(format!("at {to}"));
        };
        let what = ex.approach(Some(&format!("navigate to {to}")), next, &rest[1..])?;
        ex.robot_place = to.to_string();
        Ok(match what {
            Some(w) => format!("TCP at {w}"),
            None => format!("at {to}"),
        })
    }
}
