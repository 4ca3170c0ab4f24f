//! Builds the rapier world from a scene: fixtures as fixed colliders, drawers as two-link multibodies with a
//! prismatic joint, boxes as dynamic bodies, and the robot (mobile base + arm URDF) as one multibody with a
//! position motor on every joint and gravity compensation on every robot link.
//!
//! Insertion order is fixed (fixtures, drawers, objects, robot, each in file order) so runs are deterministic.

use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};

use crate::math::{DVec3, Iso};
use crate::robot::{self, RobotModel, base::BASE_JOINTS};
use crate::scene::{DrawerSpec, Scene, ShapeSpec};

use super::{
    BodyKind, DrawerBody, MotorJoint, NamedCollider, ObjectBody, Placement, RobotBodies, RobotLink, Sim, SimError,
};

/// Collision group of robot colliders.
pub const GROUP_ROBOT: Group = Group::GROUP_1;
/// Collision group of static fixtures.
pub const GROUP_FIXTURE: Group = Group::GROUP_2;
/// Collision group of drawers.
pub const GROUP_DRAWER: Group = Group::GROUP_3;
/// Collision group of movable objects.
pub const GROUP_OBJECT: Group = Group::GROUP_4;

/// Friction of the finger pads (rubber); ../shared/facts/franka-panda.md notes PyBullet's lateral_friction 1.0
/// for the fingers, and ManiSkill's advice to keep finger friction high.
const FINGER_FRICTION: f32 = 1.5;
const ROBOT_FRICTION: f32 = 0.6;

/// A collider of a scene primitive ([`ShapeSpec::parry_shape`]); place it with [`shape_fix`].
pub(super) fn shape_collider(s: &ShapeSpec) -> ColliderBuilder {
    ColliderBuilder::new(s.parry_shape().0)
}

/// The local rotation that makes a rapier primitive follow the scene's z-axis convention.
pub(super) fn shape_fix(s: &ShapeSpec) -> Iso {
    s.parry_shape().1
}

/// Interaction groups: robot links never collide with each other (the multibody's self-contacts are off anyway,
/// and filtering by group lets the broad phase drop those pairs), and fixtures never collide with fixtures.
fn groups(member: Group) -> InteractionGroups {
    let filter = if member == GROUP_ROBOT || member == GROUP_FIXTURE { Group::ALL - member } else { Group::ALL };
    InteractionGroups::new(member, filter, InteractionTestMode::And)
}

pub(super) fn build(scene: &Scene) -> Result<Sim, SimError> {
    let spec = &scene.spec;
    let mut world = PhysicsWorld::new();
    let g = spec.sim.gravity;
    world.gravity = Vector::new(g[0] as f32, g[1] as f32, g[2] as f32);
    world.integration_parameters.dt = spec.sim.dt as f32;
    world.integration_parameters.num_solver_iterations = spec.sim.substeps as usize;
    // Rapier 0.36 recycles a contact pair's points until the two colliders have moved 5 cm relative to each
    // other: a finger sliding toward a box then pushes it through stale contact points, and the contacts we
    // monitor report distances that are centimetres off. Every pair is recomputed every step instead.
    world.integration_parameters.contact_recycling = false;
    // The default slop lets contacts sink 5 mm before they are corrected: a third of a drawer handle's
    // height between two finger pads. 0.5 mm keeps grasps on the pads.
    world.integration_parameters.normalized_allowed_linear_error = 0.0005;
    // With one solver iteration, friction solved only in the relax pass lets finger pads squeezing a drawer
    // handle with 40 N slide off it under a 3 N pull; solved in the biased pass too, the friction grasp holds.
    world.integration_parameters.friction_in_bias_pass = true;

    let mut colliders: Vec<NamedCollider> = Vec::new();

    // Fixtures: one fixed body holding every fixture collider.
    let ground = world.insert_body(RigidBodyBuilder::fixed());
    for f in &spec.fixtures {
        let pose = f.pose.iso() * shape_fix(&f.shape);
        let co = shape_collider(&f.shape)
            .position(pose.to_pose())
            .friction(f.friction as f32)
            .collision_groups(groups(GROUP_FIXTURE));
        let h = world.insert_collider(co, Some(ground));
        colliders.push(NamedCollider { handle: h, name: f.name.clone(), kind: BodyKind::Fixture });
    }

    // Drawers.
    let mut drawers = Vec::new();
    for d in &spec.drawers {
        drawers.push(insert_drawer(&mut world, d, &mut colliders)?);
    }

    // Objects.
    let mut objects = Vec::new();
    for o in &spec.objects {
        let pose = o.pose.iso();
        let body =
            world.insert_body(RigidBodyBuilder::dynamic().pose(pose.to_pose()).ccd_enabled(false).can_sleep(false));
        let solid = o.solid();
        let co = shape_collider(&solid)
            .position(shape_fix(&solid).to_pose())
            .mass(o.mass as f32)
            .friction(o.friction as f32)
            .collision_groups(groups(GROUP_OBJECT));
        let ch = world.insert_collider(co, Some(body));
        colliders.push(NamedCollider { handle: ch, name: o.name.clone(), kind: BodyKind::Object });
        objects.push(ObjectBody { name: o.name.clone(), body, size: o.size });
    }

    // Robot.
    let urdf_path = scene.resolve(&spec.robot.urdf);
    let model = RobotModel::load(&urdf_path).map_err(SimError::Robot)?;
    // The motion planners' collision model must be able to describe the arm, or the run would stop at its
    // first motion.
    crate::collision::RobotGeometry::supports(&model)
        .map_err(|e| SimError::Scene { field: "robot.urdf".into(), reason: format!("{}: {e}", urdf_path.display()) })?;
    model
        .check_configuration(&spec.robot.home)
        .map_err(|e| SimError::Scene { field: "robot.home".into(), reason: e })?;
    let fl = &model.finger_limits;
    if spec.robot.gripper < fl.lower || spec.robot.gripper > fl.upper {
        return Err(SimError::Scene {
            field: "robot.gripper".into(),
            reason: format!("{} is outside the finger range [{}, {}]", spec.robot.gripper, fl.lower, fl.upper),
        });
    }
    let robot = insert_robot(&mut world, scene, &model, &mut colliders)?;

    let mut sim = Sim {
        world,
        dt: spec.sim.dt,
        steps: 0,
        model,
        robot,
        drawers,
        objects,
        colliders,
        grasp: None,
        external_forces: Vec::new(),
        arm_goal: None,
        profile: None,
        limits: Default::default(),
    };
    let gated = sim.robot.arm.iter().chain(&sim.robot.fingers).chain(&sim.robot.base).map(|m| (m.handle, m.axis));
    sim.limits = super::limits::LimitGate::new(&sim.world, gated);
    // Initial configuration: base start pose, arm home, gripper, drawer openings.
    let [bx, by, byaw] = spec.robot.base.start;
    sim.teleport_robot_joints(&[bx, by, byaw], &spec.robot.home, spec.robot.gripper);
    for (i, d) in spec.drawers.iter().enumerate() {
        if d.open != 0.0 {
            sim.teleport_drawer(i, d.open);
        }
    }
    sim.world.narrow_phase = NarrowPhase::new();
    Ok(sim)
}

fn insert_drawer(
    world: &mut PhysicsWorld,
    d: &DrawerSpec,
    colliders: &mut Vec<NamedCollider>,
) -> Result<DrawerBody, SimError> {
    let frame = d.frame.iso();
    let root = world.insert_body(RigidBodyBuilder::fixed().pose(frame.to_pose()));
    let body = world.insert_body(RigidBodyBuilder::dynamic().pose(frame.to_pose()).can_sleep(true));
    let part_mass = d.mass / d.parts.len() as f64;
    for p in &d.parts {
        let pose = p.pose.iso() * shape_fix(&p.shape);
        let co = shape_collider(&p.shape)
            .position(pose.to_pose())
            .mass(part_mass as f32)
            .friction(0.8)
            .collision_groups(groups(GROUP_DRAWER));
        let h = world.insert_collider(co, Some(body));
        colliders.push(NamedCollider { handle: h, name: d.name.clone(), kind: BodyKind::Drawer });
    }
    let hp = d.handle.pose.iso() * shape_fix(&d.handle.shape);
    let hco = shape_collider(&d.handle.shape)
        .position(hp.to_pose())
        .mass(0.05)
        .friction(1.0)
        .collision_groups(groups(GROUP_DRAWER));
    let handle_collider = world.insert_collider(hco, Some(body));
    colliders.push(NamedCollider { handle: handle_collider, name: d.handle.name.clone(), kind: BodyKind::Handle });

    let axis = DVec3::from_array(d.axis).normalize();
    let joint = PrismaticJointBuilder::new(Vector::new(axis.x as f32, axis.y as f32, axis.z as f32))
        .limits([d.limits[0] as f32, d.limits[1] as f32])
        .contacts_enabled(false)
        .build();
    let jh = world.multibody_joints.insert(root, body, joint, true).ok_or_else(|| SimError::Scene {
        field: format!("drawer[{}]", d.name),
        reason: "rapier refused the drawer joint".into(),
    })?;
    {
        let (mb, link_id) = world.multibody_joints.get_mut(jh).expect("just inserted");
        let dof = mb.link(link_id).expect("link").assembly_id();
        mb.damping_mut()[dof] = d.damping as f32;
        mb.frictions_mut()[dof] = d.friction as f32;
    }
    Ok(DrawerBody {
        name: d.name.clone(),
        handle_name: d.handle.name.clone(),
        body,
        joint: jh,
        frame,
        axis,
        closed_below: d.closed_below,
    })
}

fn insert_robot(
    world: &mut PhysicsWorld,
    scene: &Scene,
    model: &RobotModel,
    colliders: &mut Vec<NamedCollider>,
) -> Result<RobotBodies, SimError> {
    let spec = &scene.spec.robot;
    let motors = &spec.motors;
    let full = robot::base::mobile_robot(&model.urdf, &spec.base, motors.base_force);
    let options = UrdfLoaderOptions {
        make_roots_fixed: true,
        // Gravity compensation: the arm's link weights are not felt by the motors (what a torque-controlled Panda
        // does with its model); grasped objects keep their own weight. See ../shared/facts/rapier-0.36-notes.md 1.6.
        rigid_body_blueprint: RigidBodyBuilder::dynamic().gravity_scale(0.0).can_sleep(false),
        collider_blueprint: ColliderBuilder::default()
            .density(0.0)
            .friction(ROBOT_FRICTION)
            .collision_groups(groups(GROUP_ROBOT)),
        ..Default::default()
    };
    let urdf_dir = scene.resolve(&spec.urdf);
    let mesh_dir = urdf_dir.parent().unwrap_or_else(|| std::path::Path::new("."));
    // One multibody link per moving body: links on fixed joints (the arm's root on the chassis, the flange and
    // the hand on link 7) are folded into their parents' bodies (see robot::fold).
    let folded = robot::fold::fold_fixed_links(&full);
    let sim_urdf = &folded.robot;
    let mut loaded = UrdfRobot::from_robot(sim_urdf, options, mesh_dir);
    let virtual_base = merge_base_joints(&mut loaded, sim_urdf);
    let link_names: Vec<String> = loaded.links.iter().map(|l| sim_urdf.links[l.urdf_link_index].name.clone()).collect();
    let collider_links: Vec<&[String]> =
        loaded.links.iter().map(|l| folded.collision_links[l.urdf_link_index].as_slice()).collect();
    let joint_names: Vec<String> =
        loaded.joints.iter().map(|j| sim_urdf.joints[j.urdf_joint_index].name.clone()).collect();
    let handles = loaded.insert_using_multibody_joints(
        &mut world.bodies,
        &mut world.colliders,
        &mut world.multibody_joints,
        UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
    );

    let mut links = Vec::new();
    for ((name, lh), sources) in link_names.iter().zip(&handles.links).zip(&collider_links) {
        // Each collider is named for the URDF link its shape came from (one collider per collision shape;
        // where the loader made another number, for the body's own link).
        let one_each = sources.len() == lh.colliders.len();
        for (i, ch) in lh.colliders.iter().enumerate() {
            let source = if one_each { &sources[i] } else { name };
            if robot::FINGER_LINKS.contains(&source.as_str()) {
                world.colliders[ch.handle].set_friction(FINGER_FRICTION);
            }
            colliders.push(NamedCollider { handle: ch.handle, name: source.clone(), kind: BodyKind::Robot });
        }
        links.push(RobotLink { name: name.clone(), body: lh.body, placement: Placement::Fixed(Iso::IDENTITY) });
    }
    for f in &folded.folded {
        if let Some(body) = links.iter().find(|l| l.name == f.into).map(|l| l.body) {
            links.push(RobotLink { name: f.name.clone(), body, placement: Placement::Fixed(f.offset) });
        }
    }
    // The base's two intermediate frames (after x, after x and y), now without bodies: placed from the base's
    // coordinates on the root's body.
    if let Some((root, names)) = &virtual_base
        && let Some(body) = links.iter().find(|l| l.name == *root).map(|l| l.body)
    {
        for (name, y) in names.iter().zip([false, true]) {
            links.push(RobotLink { name: name.clone(), body, placement: Placement::Base { y } });
        }
    }
    let find_joint = |name: &str| -> Result<MultibodyJointHandle, SimError> {
        joint_names.iter().position(|n| n == name).and_then(|i| handles.joints[i].joint).ok_or_else(|| {
            SimError::Scene { field: "robot.urdf".into(), reason: format!("joint {name:?} was not inserted") }
        })
    };
    let body_of = |name: &str| -> Result<(RigidBodyHandle, Iso), SimError> {
        links
            .iter()
            .find_map(|l| match l.placement {
                Placement::Fixed(offset) if l.name == name => Some((l.body, offset)),
                _ => None,
            })
            .ok_or_else(|| SimError::Scene { field: "robot.urdf".into(), reason: format!("link {name:?} has no body") })
    };

    let mut arm = Vec::new();
    for j in &model.chain.joints {
        let kind_axis = match j.kind {
            robot::JointKind::Revolute => JointAxis::AngX,
            robot::JointKind::Prismatic => JointAxis::LinX,
        };
        arm.push(MotorJoint {
            name: j.name.clone(),
            handle: find_joint(&j.name)?,
            axis: kind_axis,
            dof: 0,
            stiffness: motors.arm_stiffness,
            damping: motors.arm_damping,
            max_force: j.limits.effort,
        });
    }
    let finger = |name: &str| -> Result<MotorJoint, SimError> {
        Ok(MotorJoint {
            name: name.to_string(),
            handle: find_joint(name)?,
            axis: JointAxis::LinX,
            dof: 0,
            stiffness: motors.finger_stiffness,
            damping: motors.finger_damping,
            max_force: motors.finger_force.min(model.finger_limits.effort),
        })
    };
    let fingers = [finger(robot::FINGER_JOINTS[0])?, finger(robot::FINGER_JOINTS[1])?];
    // With the base's joints merged, x, y and yaw are the three free axes (dofs 0, 1, 2) of one joint that
    // carries the yaw joint's name; otherwise three one-dof joints.
    let base_joint = |i: usize, axis: JointAxis| -> Result<MotorJoint, SimError> {
        let (name, axis, dof) = match virtual_base {
            Some(_) => (BASE_JOINTS[2], [JointAxis::LinX, JointAxis::LinY, JointAxis::AngZ][i], i),
            None => (BASE_JOINTS[i], axis, 0),
        };
        Ok(MotorJoint {
            name: BASE_JOINTS[i].to_string(),
            handle: find_joint(name)?,
            axis,
            dof,
            stiffness: motors.base_stiffness,
            damping: motors.base_damping,
            max_force: motors.base_force,
        })
    };
    let base = [base_joint(0, JointAxis::LinX)?, base_joint(1, JointAxis::LinX)?, base_joint(2, JointAxis::AngX)?];
    let hand = body_of(robot::HAND_LINK)?;
    let arm_root = body_of(robot::ARM_ROOT_LINK)?;
    let tcp_offset = model
        .chain
        .links
        .iter()
        .find(|l| l.name == robot::TCP_LINK)
        .zip(model.chain.links.iter().find(|l| l.name == robot::HAND_LINK))
        .map(|(t, h)| h.offset.inverse() * t.offset)
        .unwrap_or(Iso::IDENTITY);
    let mut bodies = RobotBodies { links, arm, fingers, base, hand, arm_root, tcp_offset, urdf: full };
    for m in bodies.arm.iter().chain(bodies.fingers.iter()).chain(bodies.base.iter()) {
        let (mb, id) = world.multibody_joints.get_mut(m.handle).expect("inserted");
        let data = &mut mb.link_mut(id).expect("link").joint.data;
        data.set_motor_position(m.axis, 0.0, m.stiffness as f32, m.damping as f32);
        data.set_motor_max_force(m.axis, m.max_force as f32);
    }
    // Every motor is a force-based spring (see MotorSpec): acceleration-based gains on 30 g fingers would
    // squeeze with a fraction of a newton, and on the arm and base they let the load and the arm's reaction
    // torques push the joints off their targets.
    for m in bodies.fingers.iter().chain(bodies.arm.iter()).chain(bodies.base.iter()) {
        let (mb, id) = world.multibody_joints.get_mut(m.handle).expect("inserted");
        mb.link_mut(id).expect("link").joint.data.set_motor_model(m.axis, MotorModel::ForceBased);
    }
    // The finger joints have no joint damping in rapier unless set.
    bodies.links.shrink_to_fit();
    Ok(bodies)
}

/// Merges the base's three one-dof joints (x, then y, then yaw, through two intermediate links without shapes)
/// into one multibody joint with those three free axes: the same motion (`T(x) T(y) Rz(yaw)` from the root),
/// two multibody links fewer, each of which cost the mass matrix a term every step. The intermediate links'
/// 1 kg placeholder masses go with them (the x and y motors move 2 and 1 kg less of about 60). Returns the
/// root link's name and the intermediate links' names (after x, after x and y), whose frames the simulation
/// places from the base's coordinates; `None` (nothing changed) if the base is not built as `robot::base`
/// builds it.
fn merge_base_joints(loaded: &mut UrdfRobot, urdf: &urdf_rs::Robot) -> Option<(String, [String; 2])> {
    let jname = |j: &rapier3d_urdf::UrdfJoint| urdf.joints[j.urdf_joint_index].name.clone();
    let find = |loaded: &UrdfRobot, n: &str| loaded.joints.iter().position(|j| jname(j) == n);
    let (jx, jy, jyaw) = (find(loaded, BASE_JOINTS[0])?, find(loaded, BASE_JOINTS[1])?, find(loaded, BASE_JOINTS[2])?);
    let (x, y, yaw) = (&loaded.joints[jx], &loaded.joints[jy], &loaded.joints[jyaw]);
    // The chain root -> x -> y -> yaw, each origin at its parent's frame, along the root's x, y and z.
    let (ux, uy, uyaw) =
        (&urdf.joints[x.urdf_joint_index], &urdf.joints[y.urdf_joint_index], &urdf.joints[yaw.urdf_joint_index]);
    let at_origin = |j: &urdf_rs::Joint| j.origin.xyz.0 == [0.0; 3] && j.origin.rpy.0 == [0.0; 3];
    if y.link1 != x.link2
        || yaw.link1 != y.link2
        || ![ux, uy, uyaw].into_iter().all(at_origin)
        || ux.axis.xyz.0 != [1.0, 0.0, 0.0]
        || uy.axis.xyz.0 != [0.0, 1.0, 0.0]
        || uyaw.axis.xyz.0 != [0.0, 0.0, 1.0]
    {
        return None;
    }
    let (root, lx, ly) = (x.link1, x.link2, y.link2);
    if !loaded.links[lx].colliders.is_empty() || !loaded.links[ly].colliders.is_empty() {
        return None;
    }
    let lname = |i: usize| urdf.links[loaded.links[i].urdf_link_index].name.clone();
    let names = (lname(root), [lname(lx), lname(ly)]);
    let joint = GenericJointBuilder::new(JointAxesMask::LIN_Z | JointAxesMask::ANG_X | JointAxesMask::ANG_Y)
        .limits(JointAxis::LinX, [ux.limit.lower as f32, ux.limit.upper as f32])
        .limits(JointAxis::LinY, [uy.limit.lower as f32, uy.limit.upper as f32])
        .contacts_enabled(false)
        .build();
    loaded.joints[jyaw].joint = joint;
    loaded.joints[jyaw].link1 = root;
    let (first, second) = (jx.max(jy), jx.min(jy));
    loaded.joints.remove(first);
    loaded.joints.remove(second);
    for gone in [lx.max(ly), lx.min(ly)] {
        loaded.links.remove(gone);
        for j in &mut loaded.joints {
            for l in [&mut j.link1, &mut j.link2] {
                if *l > gone {
                    *l -= 1;
                }
            }
        }
    }
    Some((names.0, names.1))
}
