//! Folding fixed joints: a link attached to its parent by a fixed joint becomes part of the parent's body (its
//! collision shapes, visuals and mass moved into the parent's frame, its child joints re-attached to the
//! parent), so that the simulated multibody has one link per moving body. A rigid assembly of two links is
//! the same rigid body whether rapier holds it together with a fixed multibody joint or as one body; every
//! link costs the multibody's mass matrix a term per step, so fewer links are a faster step.
//!
//! The folded links are reported with the body they went into and their pose in that body's frame, so that
//! the simulation can still give every URDF link's pose and name every collision shape by its own link.

use urdf_rs::{Inertia, Inertial, JointType, Mass, Pose, Robot, Vec3};

use crate::math::{DMat3, DVec3, Iso};

/// A link folded into another: its pose in the frame of the link it went into.
#[derive(Clone, Debug, PartialEq)]
pub struct Folded {
    pub name: String,
    pub into: String,
    pub offset: Iso,
}

/// What folding did: the robot with one link per moving body, the links folded away, and per remaining link
/// the URDF link each of its collision shapes came from (in order).
#[derive(Clone, Debug)]
pub struct FoldedRobot {
    pub robot: Robot,
    pub folded: Vec<Folded>,
    pub collision_links: Vec<Vec<String>>,
}

/// Folds every link attached by a fixed joint into its parent, except children of the root link (`robot`'s
/// first link that no joint names as a child): the root is fixed to the world, and what hangs on it by a fixed
/// joint does not move either.
pub fn fold_fixed_links(robot: &Robot) -> FoldedRobot {
    let children: std::collections::HashSet<&str> = robot.joints.iter().map(|j| j.child.link.as_str()).collect();
    let root = robot.links.iter().find(|l| !children.contains(l.name.as_str())).map(|l| l.name.clone());
    let mut out = robot.clone();
    let mut collision_links: Vec<Vec<String>> =
        out.links.iter().map(|l| vec![l.name.clone(); l.collision.len()]).collect();
    let mut folded: Vec<Folded> = Vec::new();
    // Any fixed joint whose parent is not the root, in any order: a link folded into one that is folded later
    // moves on with it.
    while let Some(ji) = out.joints.iter().position(|j| {
        matches!(j.joint_type, JointType::Fixed)
            && Some(&j.parent.link) != root.as_ref()
            && j.parent.link != j.child.link
    }) {
        let joint = out.joints.remove(ji);
        let (parent, child) = (joint.parent.link.clone(), joint.child.link.clone());
        let (Some(pi), Some(ci)) =
            (out.links.iter().position(|l| l.name == parent), out.links.iter().position(|l| l.name == child))
        else {
            continue;
        };
        let t = iso_of(&joint.origin);
        let child_link = out.links.remove(ci);
        let child_sources = collision_links.remove(ci);
        let pi = if ci < pi { pi - 1 } else { pi };
        let p = &mut out.links[pi];
        for mut c in child_link.collision {
            c.origin = pose_of(&(t * iso_of(&c.origin)));
            p.collision.push(c);
        }
        collision_links[pi].extend(child_sources);
        for mut v in child_link.visual {
            v.origin = pose_of(&(t * iso_of(&v.origin)));
            p.visual.push(v);
        }
        p.inertial = combine(&p.inertial, &child_link.inertial, &t);
        for j in out.joints.iter_mut().filter(|j| j.parent.link == child) {
            j.parent.link = parent.clone();
            j.origin = pose_of(&(t * iso_of(&j.origin)));
        }
        // Links folded into the child earlier now hang on the parent.
        for f in folded.iter_mut().filter(|f| f.into == child) {
            f.into = parent.clone();
            f.offset = t * f.offset;
        }
        folded.push(Folded { name: child, into: parent, offset: t });
    }
    FoldedRobot { robot: out, folded, collision_links }
}

fn iso_of(p: &Pose) -> Iso {
    Iso::from_xyz_rpy(p.xyz.0, p.rpy.0)
}

/// A URDF pose from a transform (roll, pitch, yaw as `Iso::from_xyz_rpy` reads them).
fn pose_of(t: &Iso) -> Pose {
    let (yaw, pitch, roll) = t.rotation.to_euler(rapier3d::math::glamx::EulerRot::ZYX);
    Pose { xyz: Vec3(t.translation.to_array()), rpy: Vec3([roll, pitch, yaw]) }
}

/// The inertia tensor of an inertial about its centre of mass, in its link's frame.
fn tensor_in_link(i: &Inertial) -> DMat3 {
    let n = &i.inertia;
    let local = DMat3::from_cols_array(&[n.ixx, n.ixy, n.ixz, n.ixy, n.iyy, n.iyz, n.ixz, n.iyz, n.izz]);
    let r = DMat3::from_quat(iso_of(&i.origin).rotation);
    r * local * r.transpose()
}

/// What a point mass at offset `d` adds to an inertia tensor: `mass (|d|^2 E - d d^T)`.
fn parallel_axis(mass: f64, d: DVec3) -> DMat3 {
    DMat3::from_diagonal(DVec3::splat(mass * d.length_squared()))
        - DMat3::from_cols(d * (mass * d.x), d * (mass * d.y), d * (mass * d.z))
}

/// The mass properties of two rigidly joined links in the first one's frame (`t`: the second's pose in it).
fn combine(a: &Inertial, b: &Inertial, t: &Iso) -> Inertial {
    let (ma, mb) = (a.mass.value, b.mass.value);
    let m = ma + mb;
    if mb <= 0.0 {
        return a.clone();
    }
    let ca = DVec3::from_array(a.origin.xyz.0);
    let cb = t.transform_point(DVec3::from_array(b.origin.xyz.0));
    let c = (ca * ma + cb * mb) / m;
    let ia = tensor_in_link(a);
    let rb = DMat3::from_quat(t.rotation);
    let ib = rb * tensor_in_link(b) * rb.transpose();
    let i = ia + parallel_axis(ma, ca - c) + ib + parallel_axis(mb, cb - c);
    Inertial {
        origin: Pose { xyz: Vec3(c.to_array()), rpy: Vec3([0.0; 3]) },
        mass: Mass { value: m },
        inertia: Inertia {
            ixx: i.x_axis.x,
            ixy: i.y_axis.x,
            ixz: i.z_axis.x,
            iyy: i.y_axis.y,
            iyz: i.z_axis.y,
            izz: i.z_axis.z,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    /// Every link's pose with all joints at zero (origins composed from the root).
    fn poses_at_zero(r: &Robot) -> HashMap<String, Iso> {
        let mut out: HashMap<String, Iso> = HashMap::new();
        let children: std::collections::HashSet<&str> = r.joints.iter().map(|j| j.child.link.as_str()).collect();
        for l in r.links.iter().filter(|l| !children.contains(l.name.as_str())) {
            out.insert(l.name.clone(), Iso::IDENTITY);
        }
        while out.len() < r.links.len() {
            for j in &r.joints {
                if let (Some(p), false) = (out.get(&j.parent.link).copied(), out.contains_key(&j.child.link)) {
                    out.insert(j.child.link.clone(), p * iso_of(&j.origin));
                }
            }
        }
        out
    }

    /// Total mass, centre of mass and inertia about it, in the root frame, with all joints at zero.
    fn mass_properties(r: &Robot) -> (f64, DVec3, DMat3) {
        let poses = poses_at_zero(r);
        let parts: Vec<(f64, DVec3, DMat3)> = r
            .links
            .iter()
            .map(|l| {
                let x = poses[&l.name];
                let rot = DMat3::from_quat(x.rotation);
                (
                    l.inertial.mass.value,
                    x.transform_point(DVec3::from_array(l.inertial.origin.xyz.0)),
                    rot * tensor_in_link(&l.inertial) * rot.transpose(),
                )
            })
            .collect();
        let m: f64 = parts.iter().map(|p| p.0).sum();
        let c = parts.iter().fold(DVec3::ZERO, |a, p| a + p.1 * p.0) / m;
        // The parallel-axis term written out again (not `parallel_axis`), so the test does not trust it.
        let i = parts.iter().fold(DMat3::ZERO, |a, (mi, ci, ii)| {
            let d = *ci - c;
            a + *ii + DMat3::from_diagonal(DVec3::splat(mi * d.length_squared()))
                - DMat3::from_cols(d * (mi * d.x), d * (mi * d.y), d * (mi * d.z))
        });
        (m, c, i)
    }

    fn panda_on_base() -> Robot {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let arm = urdf_rs::read_file(root.join("assets/franka_panda/panda.urdf")).unwrap();
        let scene = crate::scene::Scene::load(root.join("scenes/kitchen/scene.toml")).unwrap();
        crate::robot::base::mobile_robot(&arm, &scene.spec.robot.base, 100.0)
    }

    /// Folding keeps every link where it was, the whole robot's mass, centre of mass and inertia, and every
    /// collision shape (named by its own link), and leaves no fixed joint below the root.
    #[test]
    fn folding_fixed_links_keeps_poses_mass_and_shapes() {
        let full = panda_on_base();
        let f = fold_fixed_links(&full);
        let names: Vec<&str> = f.folded.iter().map(|x| x.name.as_str()).collect();
        for n in ["panda_link0", "panda_link8", "panda_hand"] {
            assert!(names.contains(&n), "{n} folded: {names:?}");
        }
        assert_eq!(f.robot.links.len() + f.folded.len(), full.links.len());
        assert!(f.robot.joints.iter().all(|j| !matches!(j.joint_type, JointType::Fixed)));
        let (before, after) = (poses_at_zero(&full), poses_at_zero(&f.robot));
        for l in &f.robot.links {
            assert!((before[&l.name].translation - after[&l.name].translation).length() < 1e-12, "{}", l.name);
        }
        for x in &f.folded {
            let p = after[&x.into] * x.offset;
            assert!((before[&x.name].translation - p.translation).length() < 1e-12, "{}", x.name);
            assert!(crate::math::angle_between(before[&x.name].rotation, p.rotation) < 1e-9, "{}", x.name);
        }
        let ((m0, c0, i0), (m1, c1, i1)) = (mass_properties(&full), mass_properties(&f.robot));
        assert!((m0 - m1).abs() < 1e-12 && (c0 - c1).length() < 1e-12, "mass {m0} {m1}, centre {c0} {c1}");
        assert!((i0 - i1).abs().to_cols_array().iter().all(|d| *d < 1e-12), "inertia {i0} vs {i1}");
        let shapes = |r: &Robot| r.links.iter().map(|l| l.collision.len()).sum::<usize>();
        assert_eq!(shapes(&full), shapes(&f.robot));
        for (l, sources) in f.robot.links.iter().zip(&f.collision_links) {
            assert_eq!(l.collision.len(), sources.len());
        }
        let hand_shapes = f.collision_links.iter().flatten().filter(|s| *s == "panda_hand").count();
        let original = full.links.iter().find(|l| l.name == "panda_hand").unwrap().collision.len();
        assert_eq!(hand_shapes, original, "the hand's shapes keep its name");
    }
}
