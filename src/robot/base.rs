//! The planar mobile base as URDF links and joints: `world -> base_x (prismatic x) -> base_y (prismatic y) ->
//! base_link (revolute z)`, the chassis box on `base_link`, and a fixed mount joint to the arm's root link.
//! The simulation inserts base and arm as one rapier multibody, so the base is driven by joint motors like the arm.

use urdf_rs::{
    Axis, Collision, Geometry, Inertia, Inertial, Joint, JointLimit, JointType, Link, LinkName, Mass, Material, Pose,
    Robot, Vec3, Vec4, Visual,
};

use crate::scene::BaseSpec;

use super::ARM_ROOT_LINK;

/// Names of the base's three joints, in order x, y, yaw.
pub const BASE_JOINTS: [&str; 3] = ["base_x", "base_y", "base_yaw"];
/// The chassis link (the collision footprint).
pub const BASE_LINK: &str = "base_link";
/// How far the virtual x/y joints may travel (m).
const BASE_TRAVEL: f64 = 50.0;

fn small_inertial(mass: f64) -> Inertial {
    Inertial {
        origin: Pose::default(),
        mass: Mass { value: mass },
        inertia: Inertia { ixx: mass * 0.01, ixy: 0.0, ixz: 0.0, iyy: mass * 0.01, iyz: 0.0, izz: mass * 0.01 },
    }
}

fn empty_link(name: &str, mass: f64) -> Link {
    Link { name: name.to_string(), inertial: small_inertial(mass), visual: vec![], collision: vec![] }
}

fn joint(
    name: &str,
    kind: JointType,
    parent: &str,
    child: &str,
    axis: [f64; 3],
    origin: [f64; 3],
    limit: JointLimit,
) -> Joint {
    Joint {
        name: name.to_string(),
        joint_type: kind,
        origin: Pose { xyz: Vec3(origin), rpy: Vec3([0.0; 3]) },
        parent: LinkName { link: parent.to_string() },
        child: LinkName { link: child.to_string() },
        axis: Axis { xyz: Vec3(axis) },
        limit,
        calibration: None,
        dynamics: None,
        mimic: None,
        safety_controller: None,
    }
}

/// The arm URDF with the mobile base prepended. The world link is the new root.
pub fn mobile_robot(arm: &Robot, base: &BaseSpec, effort: f64) -> Robot {
    let [cx, cy, cz] = base.chassis;
    let chassis_center = [0.0, 0.0, base.clearance + cz / 2.0];
    let chassis = Geometry::Box { size: Vec3([cx, cy, cz]) };
    let origin = Pose { xyz: Vec3(chassis_center), rpy: Vec3([0.0; 3]) };
    let [r, g, b] = base.color;
    let chassis_link = Link {
        name: BASE_LINK.to_string(),
        inertial: Inertial {
            origin: origin.clone(),
            mass: Mass { value: base.mass },
            inertia: Inertia {
                ixx: base.mass * (cy * cy + cz * cz) / 12.0,
                ixy: 0.0,
                ixz: 0.0,
                iyy: base.mass * (cx * cx + cz * cz) / 12.0,
                iyz: 0.0,
                izz: base.mass * (cx * cx + cy * cy) / 12.0,
            },
        },
        visual: vec![Visual {
            name: Some("chassis".into()),
            origin: origin.clone(),
            geometry: chassis.clone(),
            material: Some(Material {
                name: "chassis".into(),
                color: Some(urdf_rs::Color { rgba: Vec4([r, g, b, 1.0]) }),
                texture: None,
            }),
        }],
        collision: vec![Collision { name: Some("chassis".into()), origin, geometry: chassis }],
    };
    let lin = JointLimit { lower: -BASE_TRAVEL, upper: BASE_TRAVEL, effort, velocity: base.max_speed };
    let rot = JointLimit { lower: 0.0, upper: 0.0, effort, velocity: base.max_yaw_rate };
    let mut links =
        vec![empty_link("world", 1.0), empty_link("base_x_link", 1.0), empty_link("base_y_link", 1.0), chassis_link];
    let mut joints = vec![
        joint(BASE_JOINTS[0], JointType::Prismatic, "world", "base_x_link", [1.0, 0.0, 0.0], [0.0; 3], lin.clone()),
        joint(BASE_JOINTS[1], JointType::Prismatic, "base_x_link", "base_y_link", [0.0, 1.0, 0.0], [0.0; 3], lin),
        joint(BASE_JOINTS[2], JointType::Continuous, "base_y_link", BASE_LINK, [0.0, 0.0, 1.0], [0.0; 3], rot),
        joint(
            "base_mount",
            JointType::Fixed,
            BASE_LINK,
            ARM_ROOT_LINK,
            [1.0, 0.0, 0.0],
            base.mount,
            JointLimit::default(),
        ),
    ];
    links.extend(arm.links.iter().cloned());
    joints.extend(arm.joints.iter().cloned());
    Robot { name: format!("{}_on_base", arm.name), links, joints, materials: arm.materials.clone() }
}
