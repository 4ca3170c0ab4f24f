//! Joint limits the solver sees only where they can act.
//!
//! Rapier builds a limit constraint for every limited axis of a multibody joint on every step, active or not:
//! an LU solve against the multibody's mass matrix to set it up and a row in every solver pass, although its
//! impulse is held at zero unless the joint is already past a limit at the start of the step. A limit also
//! clamps the axis's motor target velocity to what would reach the limit within the step. So a limit changes
//! nothing while the joint is inside its range and its motor's target velocity cannot carry it out of the
//! range within the step; a zero impulse adds zero to every velocity, bit for bit.
//!
//! [`LimitGate`] keeps each robot joint's limit switched off while that holds, with a margin (twice the
//! motor's reach in one step, plus 1 mm or 1 mrad), and on otherwise, before every step. The limits' values
//! stay in the joint; only the axis's bit in `limit_axes` moves. The robot's eleven limited axes (7 arm, 2
//! finger, the base's x and y) cost the solver about a tenth of a step when always on.

use rapier3d::prelude::*;

/// One limited axis of a multibody joint (its limits stay in the joint's `limits`).
#[derive(Clone, Debug)]
struct Gated {
    handle: MultibodyJointHandle,
    axis: JointAxis,
}

/// The robot's limited joint axes and the rule that switches their limits on and off.
#[derive(Clone, Debug, Default)]
pub(crate) struct LimitGate {
    axes: Vec<Gated>,
    /// Every limit stays on (rapier's own behaviour), for comparison.
    pub always_on: bool,
}

/// Extra room, beyond the motor's reach, before a limit is switched on (metres or radians).
const MARGIN: f32 = 1e-3;

impl LimitGate {
    /// Takes over the limit of every given axis that has one enabled now.
    pub fn new(world: &PhysicsWorld, axes: impl IntoIterator<Item = (MultibodyJointHandle, JointAxis)>) -> LimitGate {
        let mut gated = Vec::new();
        for (handle, axis) in axes {
            let Some((mb, id)) = world.multibody_joints.get(handle) else { continue };
            let Some(link) = mb.link(id) else { continue };
            if link.joint().data.limits(axis).is_some() {
                gated.push(Gated { handle, axis });
            }
        }
        LimitGate { axes: gated, always_on: false }
    }

    /// Whether a limit can act in the next step of `dt`: the joint at `pos` is past it, or within reach of it
    /// at the motor's target velocity `vel`.
    fn needed(limits: [f32; 2], pos: f32, vel: f32, dt: f32) -> bool {
        let reach = 2.0 * vel.abs() * dt + MARGIN;
        // Written so that a NaN position keeps the limit on.
        !(pos - limits[0] > reach && limits[1] - pos > reach)
    }

    /// Switches each limit on or off for the next step of `dt`.
    pub fn apply(&self, world: &mut PhysicsWorld, dt: f32) {
        for g in &self.axes {
            let Some((mb, id)) = world.multibody_joints.get_mut(g.handle) else { continue };
            let Some(link) = mb.link_mut(id) else { continue };
            let pos = link.joint.coords()[g.axis as usize];
            let data = &mut link.joint.data;
            let vel = data.motor(g.axis).map_or(0.0, |m| m.target_vel);
            let l = &data.limits[g.axis as usize];
            let bit = JointAxesMask::from(g.axis);
            if self.always_on || Self::needed([l.min, l.max], pos, vel, dt) {
                data.limit_axes |= bit;
            } else {
                data.limit_axes &= !bit;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limit_is_on_only_within_reach() {
        let l = [-1.0, 1.0];
        let dt = 0.01;
        assert!(!LimitGate::needed(l, 0.0, 0.0, dt));
        assert!(!LimitGate::needed(l, 0.99, 0.0, dt), "1 cm inside, standing still");
        assert!(LimitGate::needed(l, 0.9995, 0.0, dt), "within the margin");
        assert!(LimitGate::needed(l, 1.2, 0.0, dt), "past the upper limit");
        assert!(LimitGate::needed(l, -1.2, 0.0, dt), "past the lower limit");
        assert!(LimitGate::needed(l, 0.99, 1.0, dt), "a target velocity that reaches it this step");
        assert!(LimitGate::needed(l, -0.99, -1.0, dt));
        assert!(LimitGate::needed(l, f32::NAN, 0.0, dt));
    }
}
