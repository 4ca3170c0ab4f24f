//! What a recording draws: every body of the scene (fixtures, drawers, boxes, robot links) with its primitive
//! shapes and colours, under stable entity paths, and how to sample their poses and the plotted scalars from a
//! running [`Sim`].

use crate::math::Iso;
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
        for (index, (name, _)) in sim.robot_link_poses().into_iter().enumerate() {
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
        for i in 0..bodies.len() {
            if !matches!(bodies[i].source, Source::RobotLink(_)) {
                continue;
            }
            let mut chain = vec![bodies[i].name.clone()];
            let mut nearest = None;
            let mut cur = bodies[i].name.clone();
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
            bodies[i].path = format!("world/robot/{}", chain.join("/"));
            bodies[i].parent = nearest;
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
