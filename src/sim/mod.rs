//! The physically simulated kitchen: a rapier world built from a [`Scene`], stepped at a fixed time step.
//!
//! [`Sim`] owns the world and is the only way the rest of the program touches physics: step it, command joint
//! targets (arm, gripper, base), read joint positions and velocities, body poses, the drawer's opening, and the
//! contacts between named bodies. Grasping welds a box to the hand with a multibody fixed joint
//! ([`Sim::attach`]) once both fingers touch it; releasing removes the weld.

mod build;
mod limits;
pub mod profile;
pub mod state;

use rapier3d::prelude::*;

use crate::math::{DVec3, Iso};
use crate::robot::{RobotError, RobotModel};
use crate::scene::Scene;

pub use build::{GROUP_DRAWER, GROUP_FIXTURE, GROUP_OBJECT, GROUP_ROBOT};

/// Why a simulation could not be built or commanded.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Robot(#[from] RobotError),
    #[error("scene field `{field}`: {reason}")]
    Scene { field: String, reason: String },
    #[error("unknown body {0:?}")]
    UnknownBody(String),
    #[error("cannot attach {object:?}: {reason}")]
    Attach { object: String, reason: String },
    #[error("the simulation went unstable: {0}")]
    Unstable(String),
}

/// What a named collider belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyKind {
    Fixture,
    Drawer,
    Handle,
    Object,
    Robot,
}

#[derive(Clone, Debug)]
pub(crate) struct NamedCollider {
    pub handle: ColliderHandle,
    pub name: String,
    pub kind: BodyKind,
}

/// A joint driven by a rapier position motor.
#[derive(Clone, Debug)]
pub(crate) struct MotorJoint {
    pub name: String,
    pub handle: MultibodyJointHandle,
    pub axis: JointAxis,
    /// The axis's place among the joint's free axes (0 for a one-dof joint).
    pub dof: usize,
    pub stiffness: f64,
    pub damping: f64,
    pub max_force: f64,
}

/// Handles of the robot's bodies and joints.
#[derive(Clone, Debug)]
pub(crate) struct RobotBodies {
    /// Every URDF link with the body it moves with (links on fixed joints share their parent's body).
    pub links: Vec<RobotLink>,
    pub arm: Vec<MotorJoint>,
    pub fingers: [MotorJoint; 2],
    pub base: [MotorJoint; 3],
    /// The hand's body, and the hand link's pose in that body's frame.
    pub hand: (RigidBodyHandle, Iso),
    /// The arm root's body, and the root link's pose in that body's frame.
    pub arm_root: (RigidBodyHandle, Iso),
    /// TCP in the hand frame.
    pub tcp_offset: Iso,
    /// The composed URDF (base + arm) that was inserted.
    pub urdf: urdf_rs::Robot,
}

/// A URDF link of the robot: the body it moves with and where its frame lies in that body's frame.
#[derive(Clone, Debug)]
pub(crate) struct RobotLink {
    pub name: String,
    pub body: RigidBodyHandle,
    pub placement: Placement,
}

/// Where a robot link's frame lies in its body's frame.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Placement {
    /// A fixed pose: the identity for the body's own link, a folded link's offset (see `robot::fold`).
    Fixed(Iso),
    /// One of the base's intermediate frames, which have no body since the base's joints were merged: on the
    /// root's body, moved by the base's x coordinate (and its y, with `y`).
    Base { y: bool },
}

/// A drawer's body and joint.
#[derive(Clone, Debug)]
pub(crate) struct DrawerBody {
    pub name: String,
    pub handle_name: String,
    pub body: RigidBodyHandle,
    pub joint: MultibodyJointHandle,
    /// The drawer body's pose when closed.
    pub frame: Iso,
    /// Slide axis in the drawer frame.
    pub axis: DVec3,
    pub closed_below: f64,
}

/// A movable box.
#[derive(Clone, Debug)]
pub(crate) struct ObjectBody {
    pub name: String,
    pub body: RigidBodyHandle,
    pub size: [f64; 3],
}

/// The weld that holds a grasped object.
#[derive(Clone, Debug)]
pub(crate) struct Grasp {
    pub object: usize,
    pub joint: MultibodyJointHandle,
}

/// A contact between two named bodies.
#[derive(Clone, Debug, PartialEq)]
pub struct Contact {
    pub a: String,
    pub a_kind: BodyKind,
    pub b: String,
    pub b_kind: BodyKind,
    /// Deepest penetration (m, positive when overlapping).
    pub depth: f64,
    /// Smallest distance between the two over the contact points (m; negative when overlapping). Rapier keeps
    /// speculative contact points up to its prediction distance apart, so a pair can be listed without touching.
    pub gap: f64,
    /// Total normal force the contact carried over the last step (N).
    pub force: f64,
}

/// The simulated kitchen.
pub struct Sim {
    pub(crate) world: PhysicsWorld,
    dt: f64,
    steps: u64,
    model: RobotModel,
    pub(crate) robot: RobotBodies,
    pub(crate) drawers: Vec<DrawerBody>,
    pub(crate) objects: Vec<ObjectBody>,
    pub(crate) colliders: Vec<NamedCollider>,
    pub(crate) grasp: Option<Grasp>,
    /// Forces applied at every step until cleared: (body, force in world frame, point in world frame).
    external_forces: Vec<(RigidBodyHandle, DVec3, Option<DVec3>)>,
    /// The arm's position goal while it is reached through the rate limiter.
    arm_goal: Option<RateLimiter>,
    /// Step timings, while profiling is on.
    profile: Option<profile::StepProfile>,
    /// The robot's joint limits, switched on only where they can act.
    limits: limits::LimitGate,
}

/// A position goal reached through a rate limiter, as libfranka's `limitRate` does for a real Panda: the motors
/// follow a reference that moves toward the goal within each joint's velocity and acceleration limits
/// (decelerating to arrive at rest), so a step in the command is not a step in the motor targets.
#[derive(Clone, Debug)]
pub(crate) struct RateLimiter {
    goal: Vec<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    vmax: Vec<f64>,
    amax: Vec<f64>,
}

impl RateLimiter {
    /// Advances the reference by `dt`; returns whether it has arrived.
    fn advance(&mut self, dt: f64) -> bool {
        let mut arrived = true;
        for i in 0..self.goal.len() {
            let e = self.goal[i] - self.q[i];
            let (a, vmax) = (self.amax[i], self.vmax[i]);
            // The fastest speed from which the joint can still stop at the goal.
            let v_des = (e.signum() * (2.0 * a * e.abs()).sqrt()).clamp(-vmax, vmax);
            let v = self.qd[i] + (v_des - self.qd[i]).clamp(-a * dt, a * dt);
            let next = self.q[i] + v * dt;
            if (self.goal[i] - next) * e <= 0.0 || (e.abs() < 1e-9 && v.abs() < a * dt) {
                self.q[i] = self.goal[i];
                self.qd[i] = 0.0;
            } else {
                self.q[i] = next;
                self.qd[i] = v;
                arrived = false;
            }
        }
        arrived
    }
}

impl Sim {
    /// Builds the world described by a scene.
    pub fn new(scene: &Scene) -> Result<Sim, SimError> {
        build::build(scene)
    }

    /// Turns step profiling on (from zero) or off: rapier's stage counters and our own time around each step.
    pub fn set_profiling(&mut self, on: bool) {
        let c = &mut self.world.physics_pipeline.counters;
        if on {
            c.enable();
            self.profile = Some(profile::StepProfile::default());
        } else {
            c.disable();
            self.profile = None;
        }
    }

    /// Keeps every robot joint limit on in every step, as rapier does by default, instead of only where it can
    /// act (see `sim::limits`). The physics is the same bit for bit; this is slower, and there for comparison.
    pub fn keep_joint_limits_on(&mut self) {
        self.limits.always_on = true;
    }

    /// Switches every contact off and fixes the free objects where they are, so that a step is only rapier's
    /// multibodies (the robot's and the drawers') and their motors: what `bench sim` reports as the floor under
    /// the step, which no contact or collision setting can go below. Not for a run; for measuring.
    pub fn switch_off_contacts(&mut self) {
        for (_, c) in self.world.colliders.iter_mut() {
            c.set_collision_groups(InteractionGroups::none());
        }
        for o in &self.objects {
            self.world.bodies[o.body].set_body_type(RigidBodyType::Fixed, false);
        }
    }

    /// The robot's rapier multibody: (links with a joint, degrees of freedom).
    pub fn robot_multibody_size(&self) -> (usize, usize) {
        let mbs = &self.world.multibody_joints;
        mbs.rigid_body_link(self.robot.hand.0)
            .and_then(|l| mbs.get_multibody(l.multibody))
            .map(|m| (m.num_links() - 1, m.ndofs()))
            .unwrap_or((0, 0))
    }

    /// The step profile since profiling was turned on.
    pub fn profile(&self) -> Option<&profile::StepProfile> {
        self.profile.as_ref()
    }

    /// Advances the world by one fixed time step.
    pub fn step(&mut self) {
        if self.profile.is_none() {
            return self.step_inner();
        }
        let t0 = std::time::Instant::now();
        self.step_inner();
        let all = t0.elapsed().as_secs_f64();
        let c = &self.world.physics_pipeline.counters;
        let rapier = c.step_time.time_ms() * 1e-3;
        if let Some(p) = self.profile.as_mut() {
            p.add(c, (all - rapier).max(0.0));
        }
    }

    fn step_inner(&mut self) {
        if let Some(mut r) = self.arm_goal.take() {
            let arrived = r.advance(self.dt);
            for ((m, q), qd) in self.robot.arm.iter().zip(&r.q).zip(&r.qd) {
                Self::set_motor(&mut self.world, m, *q, *qd);
            }
            if !arrived {
                self.arm_goal = Some(r);
            }
        }
        for (b, f, p) in &self.external_forces {
            if let Some(rb) = self.world.bodies.get_mut(*b) {
                let fv = Vector::new(f.x as f32, f.y as f32, f.z as f32);
                match p {
                    Some(p) => rb.add_force_at_point(fv, Vector::new(p.x as f32, p.y as f32, p.z as f32), true),
                    None => rb.add_force(fv, true),
                }
            }
        }
        let dt = self.world.integration_parameters.dt;
        self.limits.apply(&mut self.world, dt);
        self.world.step();
        for (b, _, _) in &self.external_forces {
            if let Some(rb) = self.world.bodies.get_mut(*b) {
                rb.reset_forces(false);
            }
        }
        self.steps += 1;
    }

    /// Steps `n` times.
    pub fn step_n(&mut self, n: usize) {
        for _ in 0..n {
            self.step();
        }
    }

    /// Checks that no body went non-finite (rapier quarantines those).
    pub fn check_stable(&self) -> Result<(), SimError> {
        let q = self.world.quarantine();
        if !q.is_empty() {
            return Err(SimError::Unstable(format!(
                "{} bodies became non-finite and were quarantined",
                q.bodies().len() + q.colliders().len()
            )));
        }
        Ok(())
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.dt
    }

    /// The robot model (kinematics and limits).
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The composed base + arm URDF the simulation inserted.
    pub fn robot_urdf(&self) -> &urdf_rs::Robot {
        &self.robot.urdf
    }

    // ----- joints -------------------------------------------------------------------------------------------

    fn joint_coord(&self, m: &MotorJoint) -> f64 {
        let (mb, id) = self.world.multibody_joints.get(m.handle).expect("robot joint");
        // A joint's coordinates are indexed by axis (LinX..LinZ, AngX..AngZ).
        mb.link(id).expect("link").joint().coords()[m.axis as usize] as f64
    }

    fn joint_vel(&self, m: &MotorJoint) -> f64 {
        let (mb, id) = self.world.multibody_joints.get(m.handle).expect("robot joint");
        let link = mb.link(id).expect("link");
        mb.joint_velocity(link)[m.dof] as f64
    }

    fn set_motor(world: &mut PhysicsWorld, m: &MotorJoint, pos: f64, vel: f64) {
        let (mb, id) = world.multibody_joints.get_mut(m.handle).expect("robot joint");
        let data = &mut mb.link_mut(id).expect("link").joint.data;
        data.set_motor(m.axis, pos as f32, vel as f32, m.stiffness as f32, m.damping as f32);
    }

    fn motor_target(&self, m: &MotorJoint) -> f64 {
        let (mb, id) = self.world.multibody_joints.get(m.handle).expect("robot joint");
        let data = &mb.link(id).expect("link").joint().data;
        data.motor(m.axis).map_or(0.0, |mo| mo.target_pos as f64)
    }

    /// Arm joint positions (rad), in chain order.
    pub fn arm_positions(&self) -> Vec<f64> {
        self.robot.arm.iter().map(|m| self.joint_coord(m)).collect()
    }

    /// Arm joint velocities (rad/s).
    pub fn arm_velocities(&self) -> Vec<f64> {
        self.robot.arm.iter().map(|m| self.joint_vel(m)).collect()
    }

    /// Arm joint efforts (N·m): each motor's spring-damper law at the current state, `stiffness * (target -
    /// q) + damping * (target velocity - q')`, clamped to its force limit: the force the motor applies.
    pub fn arm_efforts(&self) -> Vec<f64> {
        self.robot
            .arm
            .iter()
            .map(|m| {
                let (mb, id) = self.world.multibody_joints.get(m.handle).expect("robot joint");
                let target_vel =
                    mb.link(id).expect("link").joint().data.motor(m.axis).map_or(0.0, |mo| mo.target_vel as f64);
                let f = m.stiffness * (self.motor_target(m) - self.joint_coord(m))
                    + m.damping * (target_vel - self.joint_vel(m));
                f.clamp(-m.max_force, m.max_force)
            })
            .collect()
    }

    /// Current arm motor targets.
    pub fn arm_targets(&self) -> Vec<f64> {
        self.robot.arm.iter().map(|m| self.motor_target(m)).collect()
    }

    /// Names of the arm joints.
    pub fn arm_joint_names(&self) -> Vec<String> {
        self.robot.arm.iter().map(|m| m.name.clone()).collect()
    }

    /// Sends the arm to a position goal through the rate limiter (see `RateLimiter`): from the current motor
    /// targets, within the joints' velocity and acceleration limits, arriving at rest.
    pub fn set_arm_targets(&mut self, q: &[f64]) {
        let (from, v) = match self.arm_goal.take() {
            Some(r) => (r.q, r.qd),
            None => (self.arm_targets(), self.arm_target_velocities()),
        };
        let lim: Vec<_> = self.model.limits().collect();
        self.arm_goal = Some(RateLimiter {
            goal: q.to_vec(),
            q: from,
            qd: v,
            vmax: lim.iter().map(|l| l.velocity).collect(),
            amax: self.model.accel_limits.clone(),
        });
    }

    /// Sets arm position and velocity targets directly (streaming a trajectory that is already within the
    /// limits); cancels a rate-limited goal.
    pub fn set_arm_trajectory_point(&mut self, q: &[f64], qd: &[f64]) {
        self.arm_goal = None;
        for ((m, v), w) in self.robot.arm.iter().zip(q).zip(qd) {
            Self::set_motor(&mut self.world, m, *v, *w);
        }
    }

    fn arm_target_velocities(&self) -> Vec<f64> {
        self.robot
            .arm
            .iter()
            .map(|m| {
                let (mb, id) = self.world.multibody_joints.get(m.handle).expect("robot joint");
                mb.link(id).expect("link").joint().data.motor(m.axis).map_or(0.0, |mo| mo.target_vel as f64)
            })
            .collect()
    }

    /// Finger openings (m per finger).
    pub fn finger_positions(&self) -> [f64; 2] {
        [self.joint_coord(&self.robot.fingers[0]), self.joint_coord(&self.robot.fingers[1])]
    }

    /// Finger velocities (m/s).
    pub fn finger_velocities(&self) -> [f64; 2] {
        [self.joint_vel(&self.robot.fingers[0]), self.joint_vel(&self.robot.fingers[1])]
    }

    /// Holds the fingers where they are (after a weld, so they do not close through the held box).
    pub fn hold_fingers(&mut self) {
        for m in self.robot.fingers.clone() {
            let p = self.joint_coord(&m);
            Self::set_motor(&mut self.world, &m, p, 0.0);
        }
    }

    /// Commands both fingers to an opening (m per finger), clamped to the finger range.
    pub fn set_gripper_target(&mut self, opening: f64) {
        let l = &self.model.finger_limits;
        let o = opening.clamp(l.lower, l.upper);
        for m in self.robot.fingers.clone() {
            Self::set_motor(&mut self.world, &m, o, 0.0);
        }
    }

    /// The commanded finger opening.
    pub fn gripper_target(&self) -> f64 {
        self.motor_target(&self.robot.fingers[0])
    }

    /// Base pose `[x, y, yaw]` (yaw unwrapped, as the joint accumulates it).
    pub fn base_pose(&self) -> [f64; 3] {
        [
            self.joint_coord(&self.robot.base[0]),
            self.joint_coord(&self.robot.base[1]),
            self.joint_coord(&self.robot.base[2]),
        ]
    }

    /// Base velocity `[vx, vy, yaw rate]`.
    pub fn base_velocity(&self) -> [f64; 3] {
        [self.joint_vel(&self.robot.base[0]), self.joint_vel(&self.robot.base[1]), self.joint_vel(&self.robot.base[2])]
    }

    /// Commands the base to a pose with a feed-forward velocity.
    pub fn set_base_target(&mut self, pose: [f64; 3], vel: [f64; 3]) {
        for (i, m) in self.robot.base.clone().iter().enumerate() {
            Self::set_motor(&mut self.world, m, pose[i], vel[i]);
        }
    }

    /// The base's commanded pose.
    pub fn base_target(&self) -> [f64; 3] {
        [
            self.motor_target(&self.robot.base[0]),
            self.motor_target(&self.robot.base[1]),
            self.motor_target(&self.robot.base[2]),
        ]
    }

    /// Pose of the arm's root link (`panda_link0`) in the world.
    pub fn arm_root_pose(&self) -> Iso {
        self.link_frame(self.robot.arm_root)
    }

    /// Pose of the hand link in the world.
    pub fn hand_pose(&self) -> Iso {
        self.link_frame(self.robot.hand)
    }

    /// A robot link's pose in its body's frame.
    fn link_offset(&self, l: &RobotLink) -> Iso {
        match l.placement {
            Placement::Fixed(offset) => offset,
            Placement::Base { y } => {
                let b = self.base_pose();
                Iso::from_translation(DVec3::new(b[0], if y { b[1] } else { 0.0 }, 0.0))
            }
        }
    }

    /// A robot link's world pose.
    fn robot_link_frame(&self, l: &RobotLink) -> Iso {
        self.link_frame((l.body, self.link_offset(l)))
    }

    /// The world pose of a link frame given as a body and the frame's pose in it.
    fn link_frame(&self, (body, offset): (RigidBodyHandle, Iso)) -> Iso {
        Iso::from_pose(self.world.bodies[body].position()) * offset
    }

    /// Pose of the TCP in the world (from the simulated hand body).
    pub fn tcp_pose(&self) -> Iso {
        self.hand_pose() * self.robot.tcp_offset
    }

    /// Places the robot's joints at a configuration instantly (initial state only: the world is re-synced).
    pub(crate) fn teleport_robot_joints(&mut self, base: &[f64; 3], arm: &[f64], gripper: f64) {
        let mut all: Vec<(MotorJoint, f64)> = Vec::new();
        for (m, v) in self.robot.base.iter().zip(base) {
            all.push((m.clone(), *v));
        }
        for (m, v) in self.robot.arm.iter().zip(arm) {
            all.push((m.clone(), *v));
        }
        for m in &self.robot.fingers {
            all.push((m.clone(), gripper));
        }
        for (m, v) in &all {
            let cur = self.joint_coord(m);
            let (mb, id) = self.world.multibody_joints.get_mut(m.handle).expect("joint");
            let joint = &mut mb.link_mut(id).expect("link").joint;
            let mut disp = [0.0f32; 6];
            disp[m.dof] = (*v - cur) as f32;
            joint.apply_displacement(&disp[..joint.ndofs()]);
        }
        let root = self.robot.base[0].handle;
        let (mb, _) = self.world.multibody_joints.get_mut(root).expect("joint");
        mb.forward_kinematics(&self.world.bodies, true);
        mb.update_rigid_bodies(&mut self.world.bodies, false);
        mb.generalized_velocity_mut().fill(0.0);
        for (m, v) in &all {
            Self::set_motor(&mut self.world, m, *v, 0.0);
        }
    }

    // ----- drawers ------------------------------------------------------------------------------------------

    fn drawer_index(&self, name: &str) -> Result<usize, SimError> {
        self.drawers.iter().position(|d| d.name == name).ok_or_else(|| SimError::UnknownBody(name.into()))
    }

    /// Names of the drawers.
    pub fn drawer_names(&self) -> Vec<String> {
        self.drawers.iter().map(|d| d.name.clone()).collect()
    }

    /// Opening of a drawer along its joint (m).
    pub fn drawer_position(&self, name: &str) -> Result<f64, SimError> {
        let d = &self.drawers[self.drawer_index(name)?];
        let (mb, id) = self.world.multibody_joints.get(d.joint).expect("drawer joint");
        Ok(mb.link(id).expect("link").joint().coords()[0] as f64)
    }

    /// Whether the drawer counts as closed.
    pub fn drawer_closed(&self, name: &str) -> Result<bool, SimError> {
        let i = self.drawer_index(name)?;
        Ok(self.drawer_position(name)? <= self.drawers[i].closed_below)
    }

    /// Pose of the drawer body in the world.
    pub fn drawer_pose(&self, name: &str) -> Result<Iso, SimError> {
        let d = &self.drawers[self.drawer_index(name)?];
        Ok(Iso::from_pose(self.world.bodies[d.body].position()))
    }

    /// The drawer's slide axis in the world.
    pub fn drawer_axis_world(&self, name: &str) -> Result<DVec3, SimError> {
        let d = &self.drawers[self.drawer_index(name)?];
        Ok(d.frame.rotation * d.axis)
    }

    /// Sets a drawer's dry friction (N): a sticking drawer, for fault injection.
    pub fn set_drawer_friction(&mut self, name: &str, friction: f64) -> Result<(), SimError> {
        let d = self.drawers[self.drawer_index(name)?].clone();
        let (mb, id) = self.world.multibody_joints.get_mut(d.joint).expect("drawer joint");
        let dof = mb.link(id).expect("link").assembly_id();
        mb.frictions_mut()[dof] = friction as f32;
        self.world.bodies[d.body].wake_up(true);
        Ok(())
    }

    /// Applies a constant world-frame force to a named body every step until [`Sim::clear_forces`].
    pub fn apply_force(&mut self, body: &str, force: DVec3, point: Option<DVec3>) -> Result<(), SimError> {
        let (h, _) = self.body_handle(body)?;
        self.external_forces.push((h, force, point));
        Ok(())
    }

    /// Removes every external force.
    pub fn clear_forces(&mut self) {
        self.external_forces.clear();
    }

    fn teleport_drawer(&mut self, index: usize, opening: f64) {
        let d = self.drawers[index].clone();
        let (mb, id) = self.world.multibody_joints.get_mut(d.joint).expect("drawer joint");
        mb.link_mut(id).expect("link").joint.apply_displacement(&[opening as f32]);
        mb.forward_kinematics(&self.world.bodies, true);
        mb.update_rigid_bodies(&mut self.world.bodies, false);
    }

    // ----- bodies and contacts ------------------------------------------------------------------------------

    /// The body of a named object, drawer (or drawer handle) or robot link, with the named frame's pose in it.
    fn body_handle(&self, name: &str) -> Result<(RigidBodyHandle, Iso), SimError> {
        if let Some(o) = self.objects.iter().find(|o| o.name == name) {
            return Ok((o.body, Iso::IDENTITY));
        }
        if let Some(d) = self.drawers.iter().find(|d| d.name == name || d.handle_name == name) {
            return Ok((d.body, Iso::IDENTITY));
        }
        if let Some(l) = self.robot.links.iter().find(|l| l.name == name) {
            return Ok((l.body, self.link_offset(l)));
        }
        Err(SimError::UnknownBody(name.into()))
    }

    /// Pose of a named body (object, drawer, drawer handle's drawer, or robot link).
    pub fn body_pose(&self, name: &str) -> Result<Iso, SimError> {
        Ok(self.link_frame(self.body_handle(name)?))
    }

    /// Linear velocity of a named body (of a robot link's frame origin).
    pub fn body_linvel(&self, name: &str) -> Result<DVec3, SimError> {
        let (h, offset) = self.body_handle(name)?;
        let b = &self.world.bodies[h];
        let at = Iso::from_pose(b.position()).transform_point(offset.translation).as_vec3();
        let v = b.velocity_at_point(rapier3d::math::Vector::new(at.x, at.y, at.z));
        Ok(DVec3::new(v.x as f64, v.y as f64, v.z as f64))
    }

    /// Names of the movable objects.
    pub fn object_names(&self) -> Vec<String> {
        self.objects.iter().map(|o| o.name.clone()).collect()
    }

    /// Size of a movable object.
    pub fn object_size(&self, name: &str) -> Result<[f64; 3], SimError> {
        self.objects.iter().find(|o| o.name == name).map(|o| o.size).ok_or_else(|| SimError::UnknownBody(name.into()))
    }

    /// World pose of robot link `index` (in [`Sim::robot_link_poses`] order).
    pub fn robot_link_pose(&self, index: usize) -> Iso {
        self.robot_link_frame(&self.robot.links[index])
    }

    /// The robot's link bodies with their names.
    pub fn robot_link_poses(&self) -> Vec<(String, Iso)> {
        self.robot.links.iter().map(|l| (l.name.clone(), self.robot_link_frame(l))).collect()
    }

    fn collider_info(&self, h: ColliderHandle) -> Option<&NamedCollider> {
        self.colliders.iter().find(|c| c.handle == h)
    }

    /// Every touching pair of named colliders, merged per pair of names.
    pub fn contacts(&self) -> Vec<Contact> {
        let mut out: Vec<Contact> = Vec::new();
        for pair in self.world.narrow_phase.contact_pairs() {
            if !pair.has_any_active_contact() {
                continue;
            }
            let (Some(a), Some(b)) = (self.collider_info(pair.collider1), self.collider_info(pair.collider2)) else {
                continue;
            };
            let depth =
                pair.manifolds().iter().flat_map(|m| m.points.iter()).map(|p| -p.dist as f64).fold(0.0f64, f64::max);
            let gap = pair
                .manifolds()
                .iter()
                .flat_map(|m| m.points.iter())
                .map(|p| p.dist as f64)
                .fold(f64::INFINITY, f64::min);
            let force =
                pair.manifolds().iter().flat_map(|m| m.points.iter()).map(|p| p.data.impulse.abs() as f64).sum::<f64>()
                    / self.dt();
            let (a, b) =
                if (a.name.as_str(), a.kind as u8) <= (b.name.as_str(), b.kind as u8) { (a, b) } else { (b, a) };
            if let Some(c) = out.iter_mut().find(|c| c.a == a.name && c.b == b.name) {
                c.depth = c.depth.max(depth);
                c.gap = c.gap.min(gap);
                c.force += force;
            } else {
                out.push(Contact {
                    a: a.name.clone(),
                    a_kind: a.kind,
                    b: b.name.clone(),
                    b_kind: b.kind,
                    depth,
                    gap,
                    force,
                });
            }
        }
        out.sort_by(|x, y| (&x.a, &x.b).cmp(&(&y.a, &y.b)));
        out
    }

    /// Whether any collider named `a` touches any collider named `b`. `"robot"` matches every robot link.
    pub fn in_contact(&self, a: &str, b: &str) -> bool {
        let matches = |c: &NamedCollider, n: &str| c.name == n || (n == "robot" && c.kind == BodyKind::Robot);
        for pair in self.world.narrow_phase.contact_pairs() {
            if !pair.has_any_active_contact() {
                continue;
            }
            let (Some(x), Some(y)) = (self.collider_info(pair.collider1), self.collider_info(pair.collider2)) else {
                continue;
            };
            if (matches(x, a) && matches(y, b)) || (matches(x, b) && matches(y, a)) {
                return true;
            }
        }
        false
    }

    /// Whether colliders named `a` and `b` are within `gap` metres of each other (a contact point at that
    /// distance or closer; rapier also reports predicted contacts a little apart, which this filters out).
    pub fn touching(&self, a: &str, b: &str, gap: f64) -> bool {
        let matches = |c: &NamedCollider, n: &str| c.name == n || (n == "robot" && c.kind == BodyKind::Robot);
        for pair in self.world.narrow_phase.contact_pairs() {
            let (Some(x), Some(y)) = (self.collider_info(pair.collider1), self.collider_info(pair.collider2)) else {
                continue;
            };
            if !((matches(x, a) && matches(y, b)) || (matches(x, b) && matches(y, a))) {
                continue;
            }
            if pair.manifolds().iter().flat_map(|m| m.points.iter()).any(|p| (p.dist as f64) <= gap) {
                return true;
            }
        }
        false
    }

    /// Whether a robot link is within `gap` of a fixture, a drawer or an object other than the grasped one.
    pub fn robot_touches_scene(&self, gap: f64) -> bool {
        let grasped = self.grasped();
        for pair in self.world.narrow_phase.contact_pairs() {
            let (Some(x), Some(y)) = (self.collider_info(pair.collider1), self.collider_info(pair.collider2)) else {
                continue;
            };
            let other = match (x.kind == BodyKind::Robot, y.kind == BodyKind::Robot) {
                (true, false) => y,
                (false, true) => x,
                _ => continue,
            };
            if Some(other.name.as_str()) == grasped {
                continue;
            }
            if pair.manifolds().iter().flat_map(|m| m.points.iter()).any(|p| (p.dist as f64) <= gap) {
                return true;
            }
        }
        false
    }

    /// Contact points (world) between colliders named `a` and `b`, with their distances: for diagnostics.
    pub fn contact_points(&self, a: &str, b: &str) -> Vec<(DVec3, f64)> {
        let mut out = Vec::new();
        for pair in self.world.narrow_phase.contact_pairs() {
            let (Some(x), Some(y)) = (self.collider_info(pair.collider1), self.collider_info(pair.collider2)) else {
                continue;
            };
            if !((x.name == a && y.name == b) || (x.name == b && y.name == a)) {
                continue;
            }
            let pos = *self.world.colliders[pair.collider1].position();
            for m in pair.manifolds() {
                for p in &m.points {
                    let w = pos * p.local_p1;
                    out.push((DVec3::new(w.x as f64, w.y as f64, w.z as f64), p.dist as f64));
                }
            }
        }
        out
    }

    /// Whether each finger touches the named body.
    pub fn fingers_touching(&self, body: &str) -> [bool; 2] {
        [self.in_contact(crate::robot::FINGER_LINKS[0], body), self.in_contact(crate::robot::FINGER_LINKS[1], body)]
    }

    // ----- grasping -----------------------------------------------------------------------------------------

    /// The object currently welded to the hand.
    pub fn grasped(&self) -> Option<&str> {
        self.grasp.as_ref().map(|g| self.objects[g.object].name.as_str())
    }

    /// Welds an object to the hand at their current relative pose (a multibody fixed joint: the box becomes a
    /// link of the robot, exact and drift-free). Requires both fingers to touch it.
    pub fn attach(&mut self, object: &str) -> Result<(), SimError> {
        if let Some(g) = &self.grasp {
            return Err(SimError::Attach {
                object: object.into(),
                reason: format!("already holding {}", self.objects[g.object].name),
            });
        }
        let idx =
            self.objects.iter().position(|o| o.name == object).ok_or_else(|| SimError::UnknownBody(object.into()))?;
        let touching = self.fingers_touching(object);
        if !(touching[0] && touching[1]) {
            return Err(SimError::Attach {
                object: object.into(),
                reason: format!("both fingers must touch it (left {}, right {})", touching[0], touching[1]),
            });
        }
        let hand = *self.world.bodies[self.robot.hand.0].position();
        let obj = *self.world.bodies[self.objects[idx].body].position();
        let rel = hand.inverse() * obj;
        let weld =
            FixedJointBuilder::new().local_frame1(rel).local_frame2(Pose::IDENTITY).contacts_enabled(false).build();
        let body = self.objects[idx].body;
        self.world.bodies[body].wake_up(true);
        let joint = self
            .world
            .multibody_joints
            .insert(self.robot.hand.0, body, weld, true)
            .ok_or_else(|| SimError::Attach { object: object.into(), reason: "rapier refused the weld".into() })?;
        self.grasp = Some(Grasp { object: idx, joint });
        Ok(())
    }

    /// Removes the weld, if any; the object is a free body again.
    pub fn detach(&mut self) -> Option<String> {
        let g = self.grasp.take()?;
        self.world.multibody_joints.remove(g.joint, true);
        let body = self.objects[g.object].body;
        if let Some(rb) = self.world.bodies.get_mut(body) {
            rb.wake_up(true);
        }
        Some(self.objects[g.object].name.clone())
    }

    /// A hash of every body's pose and velocity bits and the robot's joint coordinates: equal hashes mean
    /// bit-identical states.
    pub fn state_hash(&self) -> u64 {
        state::hash_world(&self.world)
    }
}
