//! What a recording draws: every body of the scene (fixtures, drawers, boxes, robot links) with its primitive
//! shapes and colours, under stable entity paths, and how to sample their poses and the plotted scalars from a
//! running [`Sim`].

use crate::math::{DVec3, Iso};
use crate::scene::{Scene, ShapeSpec};
use crate::sim::Sim;

use super::Frame;

/// One primitive of a body, in the body frame.
#[derive(Clone, Debug)]
pub struct Geometry {
    pub shape: ShapeSpec,
    pub local: Iso,
    pub color: [f64; 3],
}

/// Where a body's pose comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    Static,
    Drawer(String),
    Object(String),
    /// Index into the simulation's robot links.
    RobotLink(usize),
}

/// A drawable body.
#[derive(Clone, Debug)]
pub struct Body {
    /// Entity path, e.g. `world/objects/sugar_box`.
    pub path: String,
    pub name: String,
    pub source: Source,
    /// The pose of a static body (moving bodies are posed per frame).
    pub pose: Iso,
    pub geometry: Vec<Geometry>,
    /// For a robot link: the body of the nearest ancestor link that has one (its entity is an ancestor of this
    /// body's, and this body is posed relative to it).
    pub parent: Option<usize>,
}

/// Every drawable body and the plotted series.
#[derive(Clone, Debug, Default)]
pub struct SceneGeometry {
    pub bodies: Vec<Body>,
    /// Indices of the bodies that move, in frame order.
    pub moving: Vec<usize>,
    /// Arm joint names (for the joint plots).
    pub joints: Vec<String>,
    /// Drawer names (for the drawer plots).
    pub drawers: Vec<String>,
    /// Names of the scalar series (paths under `plots/`), in the order of [`Frame::scalars`].
    pub scalar_names: Vec<String>,
    /// The composed robot URDF (XML), for sinks that publish it.
    pub robot_urdf: String,
    /// The robot's link tree: (link, parent link, joint name).
    pub link_tree: Vec<(String, String, String)>,
    /// A viewpoint on the task at its start, `(eye position, look target)` in world coordinates.
    pub eye: Option<(DVec3, DVec3)>,
}

/// An eye that frames the robot and what it works on: it looks at the middle of `robot` and `task` (world points)
/// from behind the robot's shoulder (the side away from the task, 40 degrees off its line to the task and 30
/// degrees up), far enough back that a 55-degree field of view holds them all with a margin.
pub fn workspace_eye(robot: &[DVec3], task: &[DVec3]) -> Option<(DVec3, DVec3)> {
    let all: Vec<DVec3> = robot.iter().chain(task).copied().collect();
    let (first, rest) = all.split_first()?;
    let (lo, hi) = rest.iter().fold((*first, *first), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let target = (lo + hi) * 0.5;
    let radius = all.iter().map(|p| (*p - target).length()).fold(0.0, f64::max) + 0.35;
    let centroid = |ps: &[DVec3]| ps.iter().copied().sum::<DVec3>() / ps.len().max(1) as f64;
    let mut forward = centroid(task) - centroid(robot);
    forward.z = 0.0;
    let forward =
        if task.is_empty() || robot.is_empty() || forward.length() < 1e-6 { DVec3::X } else { forward.normalize() };
    let side = DVec3::Z.cross(forward);
    let (az, el) = (40f64.to_radians(), 30f64.to_radians());
    let back = (-forward * az.cos() + side * az.sin()) * el.cos() + DVec3::Z * el.sin();
    let distance = (1.25 * radius / (27.5f64.to_radians()).sin()).clamp(1.0, 60.0);
    let eye = target + back * distance;
    (eye.is_finite() && target.is_finite()).then_some((eye, target))
}

fn urdf_shape(g: &urdf_rs::Geometry) -> Option<ShapeSpec> {
    use urdf_rs::Geometry as G;
    match g {
        G::Box { size } => Some(ShapeSpec::Box(size.0)),
        G::Cylinder { radius, length } => Some(ShapeSpec::Cylinder { radius: *radius, length: *length }),
        G::Capsule { radius, length } => Some(ShapeSpec::Capsule { radius: *radius, length: *length }),
        G::Sphere { radius } => Some(ShapeSpec::Sphere(*radius)),
        G::Mesh { .. } => None,
    }
}

fn urdf_color(robot: &urdf_rs::Robot, m: &Option<urdf_rs::Material>) -> [f64; 3] {
    let Some(m) = m else { return [0.8, 0.8, 0.8] };
    let c = m.color.clone().or_else(|| robot.materials.iter().find(|x| x.name == m.name).and_then(|x| x.color.clone()));
    c.map_or([0.8, 0.8, 0.8], |c| [c.rgba.0[0], c.rgba.0[1], c.rgba.0[2]])
}

impl SceneGeometry {
    /// Describes the scene's fixtures, drawers and objects and the simulated robot's links.
    pub fn from_sim(scene: &Scene, sim: &Sim) -> SceneGeometry {
        let spec = &scene.spec;
        let mut bodies = Vec::new();
        for f in &spec.fixtures {
            bodies.push(Body {
                path: format!("world/fixtures/{}", f.name),
                name: f.name.clone(),
                source: Source::Static,
                pose: f.pose.iso(),
                geometry: vec![Geometry { shape: f.shape, local: Iso::IDENTITY, color: f.color }],
                parent: None,
            });
        }
        for d in &spec.drawers {
            let mut geometry: Vec<Geometry> =
                d.parts.iter().map(|p| Geometry { shape: p.shape, local: p.pose.iso(), color: p.color }).collect();
            geometry.push(Geometry { shape: d.handle.shape, local: d.handle.pose.iso(), color: d.handle.color });
            bodies.push(Body {
                path: format!("world/drawers/{}", d.name),
                name: d.name.clone(),
                source: Source::Drawer(d.name.clone()),
                pose: d.frame.iso(),
                geometry,
                parent: None,
            });
        }
        for o in &spec.objects {
            bodies.push(Body {
                path: format!("world/objects/{}", o.name),
                name: o.name.clone(),
                source: Source::Object(o.name.clone()),
                pose: o.pose.iso(),
                geometry: vec![Geometry { shape: o.solid(), local: Iso::IDENTITY, color: o.color }],
                parent: None,
            });
        }
        let urdf = sim.robot_urdf();
        let link_poses = sim.robot_link_poses();
        let robot_points: Vec<DVec3> = link_poses.iter().map(|(_, p)| p.translation).collect();
        let task_points: Vec<DVec3> = spec
            .objects
            .iter()
            .map(|o| o.pose.iso().translation)
            .chain(spec.drawers.iter().map(|d| d.frame.iso().translation))
            .collect();
        for (index, (name, _)) in link_poses.into_iter().enumerate() {
            let Some(link) = urdf.links.iter().find(|l| l.name == name) else { continue };
            let geometry: Vec<Geometry> = link
                .visual
                .iter()
                .filter_map(|v| {
                    Some(Geometry {
                        shape: urdf_shape(&v.geometry)?,
                        local: Iso::from_xyz_rpy(v.origin.xyz.0, v.origin.rpy.0),
                        color: urdf_color(urdf, &v.material),
                    })
                })
                .collect();
            bodies.push(Body {
                path: format!("world/robot/{name}"),
                name: name.clone(),
                source: Source::RobotLink(index),
                pose: Iso::IDENTITY,
                geometry,
                parent: None,
            });
        }
        // The robot as its URDF link tree: each link's entity nested under its parent link's, as the URDF's joints
        // connect them (`world/robot/base_x_link/.../panda_link0/panda_link1/...`).
        let parent_link: std::collections::HashMap<&str, &str> =
            urdf.joints.iter().map(|j| (j.child.link.as_str(), j.parent.link.as_str())).collect();
        let body_of: std::collections::HashMap<String, usize> = bodies
            .iter()
            .enumerate()
            .filter(|(_, b)| matches!(b.source, Source::RobotLink(_)))
            .map(|(i, b)| (b.name.clone(), i))
            .collect();
        for body in bodies.iter_mut() {
            if !matches!(body.source, Source::RobotLink(_)) {
                continue;
            }
            let mut chain = vec![body.name.clone()];
            let mut nearest = None;
            let mut cur = body.name.clone();
            while let Some(p) = parent_link.get(cur.as_str()) {
                if chain.len() > urdf.links.len() {
                    break; // a cycle (the URDF check refuses them; never loop)
                }
                chain.push(p.to_string());
                if nearest.is_none() {
                    nearest = body_of.get(*p).copied();
                }
                cur = p.to_string();
            }
            chain.reverse();
            body.path = format!("world/robot/{}", chain.join("/"));
            body.parent = nearest;
        }
        let moving = bodies.iter().enumerate().filter(|(_, b)| b.source != Source::Static).map(|(i, _)| i).collect();
        let link_tree =
            urdf.joints.iter().map(|j| (j.child.link.clone(), j.parent.link.clone(), j.name.clone())).collect();
        let joints = sim.arm_joint_names();
        let drawers = sim.drawer_names();
        let mut scalar_names = Vec::new();
        for name in &joints {
            scalar_names.push(format!("joints/{name}/position"));
            scalar_names.push(format!("joints/{name}/target"));
            scalar_names.push(format!("tracking/{name}"));
            scalar_names.push(format!("velocity/{name}"));
            scalar_names.push(format!("effort/{name}"));
        }
        for n in ["gripper/left", "gripper/right", "gripper/target", "base/x", "base/y", "base/yaw"] {
            scalar_names.push(n.to_string());
        }
        for d in &drawers {
            scalar_names.push(format!("drawer/{d}"));
        }
        SceneGeometry {
            bodies,
            moving,
            joints,
            drawers,
            scalar_names,
            robot_urdf: urdf_rs::write_to_string(urdf).unwrap_or_default(),
            link_tree,
            eye: workspace_eye(&robot_points, &task_points),
        }
    }

    /// Samples the poses of the moving bodies and the plotted scalars (in [`SceneGeometry::scalar_names`] order).
    pub fn frame(&self, sim: &Sim) -> Frame {
        let poses = self
            .moving
            .iter()
            .map(|&i| match &self.bodies[i].source {
                Source::Static => self.bodies[i].pose,
                Source::Drawer(n) => sim.drawer_pose(n).unwrap_or(self.bodies[i].pose),
                Source::Object(n) => sim.body_pose(n).unwrap_or(self.bodies[i].pose),
                Source::RobotLink(k) => sim.robot_link_pose(*k),
            })
            .collect();
        let q = sim.arm_positions();
        let t = sim.arm_targets();
        let v = sim.arm_velocities();
        let e = sim.arm_efforts();
        let mut scalars = Vec::with_capacity(self.scalar_names.len());
        for i in 0..self.joints.len() {
            scalars.extend([q[i], t[i], t[i] - q[i], v[i], e[i]]);
        }
        let f = sim.finger_positions();
        let b = sim.base_pose();
        scalars.extend([f[0], f[1], sim.gripper_target(), b[0], b[1], b[2]]);
        for d in &self.drawers {
            scalars.push(sim.drawer_position(d).unwrap_or(0.0));
        }
        Frame { step: sim.steps(), time: sim.time(), poses, scalars }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_eye_frames_robot_and_task_from_the_robots_side() {
        let robot = [DVec3::new(0.0, 0.0, 0.3), DVec3::new(0.1, 0.0, 1.0)];
        let task = [DVec3::new(1.2, 0.4, 0.9), DVec3::new(1.0, -0.5, 0.5)];
        let (eye, target) = workspace_eye(&robot, &task).unwrap();
        let forward = DVec3::new(1.0, 0.0, 0.0);
        assert!((eye - target).dot(forward) < 0.0, "behind the robot, looking towards the task: {eye:?}");
        assert!(eye.z > target.z, "from above");
        // Every point lies within 27.5 degrees of the line of sight.
        let sight = (target - eye).normalize();
        for p in robot.iter().chain(&task) {
            let angle = sight.dot((*p - eye).normalize()).clamp(-1.0, 1.0).acos().to_degrees();
            assert!(angle < 27.5, "{p:?} at {angle} degrees");
        }
        assert!(workspace_eye(&[], &[]).is_none());
        assert!(workspace_eye(&[DVec3::splat(f64::NAN)], &task).is_none());
    }
}
