//! `open-drawer` and `close-drawer`: the hand grasps the drawer's handle (a friction grasp: the fingers
//! squeeze the bar, nothing is welded), pulls or pushes it along the drawer's slide axis at a slow, constant
//! pace while the drawer slides on its prismatic joint by physics, lets go and backs away.

use crate::math::{DVec3, Iso};
use crate::record::Level;

use super::super::binding::{BoundStep, Role, SkillId};
use super::super::planning::SceneOptions;
use super::super::trajectory::{Limits, time_parameterize};
use super::super::{Executor, Fault};
use super::track::{Joints, Until};
use super::{Failure, Pending, Prepared, Probe, Skill, SkillError, SkillResult, failed};

/// Opens (`open`) or closes a drawer.
pub(super) struct Drawer {
    pub open: bool,
}

impl Drawer {
    fn drawer(ex: &Executor<'_>, step: &BoundStep) -> Result<String, Failure> {
        let d = step.require(Role::Drawer).map_err(Failure::new)?;
        ex.drawer_of(d)
            .or_else(|| step.role(Role::Handle).and_then(|h| ex.drawer_of(h)))
            .ok_or_else(|| Failure::new(format!("`{d}` is not bound to a drawer")))
    }
}

impl Skill for Drawer {
    fn id(&self) -> SkillId {
        if self.open { SkillId::OpenDrawer } else { SkillId::CloseDrawer }
    }

    fn at<'s>(&self, step: &'s BoundStep) -> Option<&'s str> {
        step.role(Role::Handle).or_else(|| step.role(Role::Drawer))
    }

    fn target(&self, ex: &Executor<'_>, step: &BoundStep) -> Option<DVec3> {
        let drawer = Self::drawer(ex, step).ok()?;
        ex.handle_center(&drawer, None)
    }

    fn prepare(
        &self,
        ex: &mut Executor<'_>,
        step: &BoundStep,
        _rest: &[BoundStep],
        probe: &Probe,
    ) -> Result<Option<Prepared>, Failure> {
        let drawer = Self::drawer(ex, step)?;
        if ex.sim.grasped().is_some() {
            return Err(Failure::new("the hand is not empty"));
        }
        match ex.handle_grasp(&drawer, None, probe) {
            Some((g, q)) => Ok(Some(Prepared {
                what: format!("in front of {drawer}'s handle"),
                pending: Pending::Handle { drawer, grasp: g },
                q,
            })),
            None => Err(Failure::reach(format!("no reachable grasp of {drawer}'s handle"))),
        }
    }

    fn run(&self, ex: &mut Executor<'_>, step: &BoundStep, rest: &[BoundStep]) -> SkillResult {
        let open = self.open;
        let drawer = Self::drawer(ex, step)?;
        let spec = ex.scene.drawer(&drawer).cloned().ok_or_else(|| Failure::new(format!("no drawer {drawer}")))?;
        if ex.sim.grasped().is_some() {
            return failed("the hand is not empty");
        }
        let name = format!("in front of {drawer}'s handle");
        let Pending::Handle { grasp, .. } =
            ex.prepared_for(step, rest, &name, |p| matches!(p, Pending::Handle { drawer: d, .. } if *d == drawer))?
        else {
            return failed(format!("no grasp of {drawer}'s handle was prepared"));
        };
        let handle = spec.handle.name.clone();
        ex.allowed.bodies = vec![handle.clone(), drawer.clone()];
        ex.gripper(0.04, 1.0)?;
        let near = SceneOptions { exclude: vec![handle.clone()], opening: Some(0.04), ..Default::default() };
        ex.straight("approach the handle", &grasp.tcp, &near, true, None)?;
        // A friction grasp: the fingers squeeze the bar.
        ex.sim.set_gripper_target(0.0);
        let mut settled = 0;
        for _ in 0..((1.2 / ex.sim.dt()) as usize) {
            ex.step()?;
            let t = ex.sim.fingers_touching(&handle);
            let v = ex.sim.finger_velocities();
            settled = if t[0] && t[1] && v[0].abs() < 5e-4 && v[1].abs() < 5e-4 { settled + 1 } else { 0 };
            if settled > 12 {
                break;
            }
        }
        let t = ex.sim.fingers_touching(&handle);
        if !(t[0] && t[1]) {
            ex.gripper(0.04, 0.8)?;
            return failed(format!("the fingers did not close on the handle (left {}, right {})", t[0], t[1]));
        }
        let target = if open { spec.open_target() } else { spec.limits[0] };
        let now = ex.sim.drawer_position(&drawer).unwrap_or(0.0);
        let axis = ex.sim.drawer_axis_world(&drawer).unwrap_or(DVec3::X);
        let stuck = open && ex.opts.inject == Some(Fault::DrawerStuck) && !ex.fault_fired;
        if stuck {
            ex.fault_fired = true;
            ex.log(Level::Warn, &format!("injected fault: {drawer} sticks"));
            ex.sim.set_drawer_friction(&drawer, 400.0).ok();
        }
        // Close a little past the stop, so the drawer seats against it.
        let overshoot = if open { 0.0 } else { -0.004 };
        let tcp = ex.tcp_world();
        let goal = Iso::new(tcp.translation + axis * (target - now + overshoot), tcp.rotation);
        let moved = ex.pull(&goal)?;
        if stuck {
            ex.sim.set_drawer_friction(&drawer, spec.friction).ok();
        }
        ex.gripper(0.04, 0.8)?;
        let away = Iso::new(ex.tcp_world().translation + axis * 0.08, ex.tcp_world().rotation);
        ex.straight("retreat from the handle", &away, &SceneOptions::default(), false, None)?;
        let after = ex.sim.drawer_position(&drawer).unwrap_or(0.0);
        Ok(format!(
            "{} the drawer: {:.3} -> {:.3} m (hand moved {:.3} m)",
            if open { "pulled" } else { "pushed" },
            now,
            after,
            moved
        ))
    }
}

impl Executor<'_> {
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
            horizon: self.horizon(),
        };
        let traj = time_parameterize(&path, &lim, 0.15, self.sim.dt());
        self.track(&traj, Joints::Arm, Until { overrun: 0.3, ..Default::default() })?;
        Ok((self.tcp_world().translation - from.translation).length())
    }
}
