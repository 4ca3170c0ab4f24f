//! Kinematic chain of a serial arm read from URDF joints: forward kinematics of every link, the TCP pose and the
//! geometric Jacobian. Fixed joints are folded into the next actuated joint's origin, so FK costs one rotation
//! per actuated joint. Nothing here allocates once the chain is built.

use crate::math::{DQuat, DVec3, Iso};

use super::JointLimits;

/// The kind of an actuated joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    Prismatic,
}

/// One actuated joint of the chain.
#[derive(Clone, Debug)]
pub struct ChainJoint {
    pub name: String,
    pub kind: JointKind,
    /// Transform from the previous actuated joint's frame (or the chain root) to this joint's frame at q = 0.
    pub origin: Iso,
    /// Unit axis in this joint's frame.
    pub axis: DVec3,
    pub limits: JointLimits,
}

/// A link of the robot and where it hangs on the chain.
#[derive(Clone, Debug)]
pub struct ChainLink {
    pub name: String,
    /// The last actuated chain joint before this link (`None`: rigidly attached to the root).
    pub joint: Option<usize>,
    /// Offset from that joint's frame (or the root) to the link frame.
    pub offset: Iso,
    /// For links on a gripper (prismatic, off-chain) joint: the slide axis in the link's frame; the link frame
    /// moves by `slide * opening`.
    pub slide: Option<DVec3>,
}

/// A serial chain from a root link to a tip link, with every other link of the robot attached to it.
#[derive(Clone, Debug)]
pub struct Chain {
    pub root: String,
    pub tip: String,
    pub joints: Vec<ChainJoint>,
    pub links: Vec<ChainLink>,
    /// Offset from the last joint's frame to the tip.
    pub tip_offset: Iso,
}

impl Chain {
    /// Builds the chain between two links of a URDF.
    pub fn from_urdf(u: &urdf_rs::Robot, root: &str, tip: &str) -> Result<Chain, String> {
        use urdf_rs::JointType;
        let parent_joint = |link: &str| u.joints.iter().find(|j| j.child.link == link);
        // Path of joints from root to tip.
        let mut path = Vec::new();
        let mut cur = tip.to_string();
        if !u.links.iter().any(|l| l.name == tip) {
            return Err(format!("no link named {tip:?}"));
        }
        if !u.links.iter().any(|l| l.name == root) {
            return Err(format!("no link named {root:?}"));
        }
        while cur != root {
            let j = parent_joint(&cur).ok_or_else(|| format!("link {tip:?} is not below link {root:?}"))?;
            path.push(j);
            cur = j.parent.link.clone();
            if path.len() > u.joints.len() {
                return Err("cycle in the joint tree".into());
            }
        }
        path.reverse();

        const MAX_TURN: f64 = 2.0 * std::f64::consts::TAU;
        let origin_of = |j: &urdf_rs::Joint| Iso::from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0);
        let mut joints = Vec::new();
        let mut acc = Iso::IDENTITY;
        for j in &path {
            acc = acc * origin_of(j);
            let kind = match j.joint_type {
                JointType::Fixed => continue,
                JointType::Revolute | JointType::Continuous => JointKind::Revolute,
                JointType::Prismatic => JointKind::Prismatic,
                ref other => {
                    return Err(format!("joint {:?}: type {other:?} is not supported on the arm chain", j.name));
                }
            };
            let axis = DVec3::from_array(j.axis.xyz.0).normalize();
            // A continuous joint is planned within two turns either way (the planners, IK and samplers need a
            // bounded range); revolute limits wider than that are taken as two turns too.
            let limits = if matches!(j.joint_type, JointType::Continuous) {
                JointLimits { lower: -MAX_TURN, upper: MAX_TURN, velocity: j.limit.velocity, effort: j.limit.effort }
            } else {
                let (lower, upper) = if kind == JointKind::Revolute {
                    (j.limit.lower.max(-MAX_TURN), j.limit.upper.min(MAX_TURN))
                } else {
                    (j.limit.lower, j.limit.upper)
                };
                JointLimits { lower, upper, velocity: j.limit.velocity, effort: j.limit.effort }
            };
            joints.push(ChainJoint { name: j.name.clone(), kind, origin: acc, axis, limits });
            acc = Iso::IDENTITY;
        }
        let tip_offset = acc;

        // Attach every link below the root: depth-first from the root, in URDF joint order (deterministic).
        let chain_joint_index = |name: &str| joints.iter().position(|cj: &ChainJoint| cj.name == name);
        let mut links = vec![ChainLink { name: root.to_string(), joint: None, offset: Iso::IDENTITY, slide: None }];
        let mut stack = vec![(root.to_string(), None::<usize>, Iso::IDENTITY, None::<DVec3>)];
        while let Some((link, jidx, off, slide)) = stack.pop() {
            for j in u.joints.iter().filter(|j| j.parent.link == link).rev() {
                let o = off * origin_of(j);
                let (cj, coff, cslide) = match j.joint_type {
                    JointType::Fixed => (jidx, o, slide),
                    _ => match chain_joint_index(&j.name) {
                        Some(k) => (Some(k), Iso::IDENTITY, None),
                        None if matches!(j.joint_type, JointType::Prismatic) && slide.is_none() => {
                            (jidx, o, Some(DVec3::from_array(j.axis.xyz.0).normalize()))
                        }
                        None => {
                            return Err(format!(
                                "joint {:?} is neither on the chain from {root:?} to {tip:?} nor a gripper slide",
                                j.name
                            ));
                        }
                    },
                };
                links.push(ChainLink { name: j.child.link.clone(), joint: cj, offset: coff, slide: cslide });
                stack.push((j.child.link.clone(), cj, coff, cslide));
            }
        }
        Ok(Chain { root: root.to_string(), tip: tip.to_string(), joints, links, tip_offset })
    }

    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Frames of every actuated joint (after its motion) for configuration `q`, in the root frame.
    pub fn joint_frames(&self, q: &[f64], frames: &mut [Iso]) {
        debug_assert_eq!(q.len(), self.joints.len());
        let mut cur = Iso::IDENTITY;
        for (i, j) in self.joints.iter().enumerate() {
            cur = cur * j.origin;
            cur = match j.kind {
                JointKind::Revolute => Iso {
                    rotation: (cur.rotation * DQuat::from_axis_angle(j.axis, q[i])).normalize(),
                    translation: cur.translation,
                },
                JointKind::Prismatic => {
                    Iso { rotation: cur.rotation, translation: cur.translation + cur.rotation * (j.axis * q[i]) }
                }
            };
            frames[i] = cur;
        }
    }

    /// The tip (TCP) pose in the root frame.
    pub fn tip_pose(&self, q: &[f64]) -> Iso {
        let mut frames = [Iso::IDENTITY; 16];
        let n = self.joints.len();
        assert!(n <= 16, "chains longer than 16 joints are not supported");
        self.joint_frames(q, &mut frames[..n]);
        self.tip_from_frames(&frames[..n])
    }

    /// The tip pose from precomputed joint frames.
    pub fn tip_from_frames(&self, frames: &[Iso]) -> Iso {
        match frames.last() {
            Some(f) => *f * self.tip_offset,
            None => self.tip_offset,
        }
    }

    /// Pose of link `index` (into [`Chain::links`]) from precomputed joint frames and a gripper opening.
    pub fn link_pose(&self, index: usize, frames: &[Iso], opening: f64) -> Iso {
        let l = &self.links[index];
        let base = match l.joint {
            Some(k) => frames[k],
            None => Iso::IDENTITY,
        };
        let mut p = base * l.offset;
        if let Some(axis) = l.slide {
            p.translation += p.rotation * (axis * opening);
        }
        p
    }

    /// Poses of every link, in [`Chain::links`] order.
    pub fn link_poses(&self, q: &[f64], opening: f64) -> Vec<Iso> {
        let mut frames = vec![Iso::IDENTITY; self.joints.len()];
        self.joint_frames(q, &mut frames);
        (0..self.links.len()).map(|i| self.link_pose(i, &frames, opening)).collect()
    }

    /// The pose of the named link.
    pub fn named_link_pose(&self, name: &str, q: &[f64], opening: f64) -> Option<Iso> {
        let i = self.links.iter().position(|l| l.name == name)?;
        let mut frames = vec![Iso::IDENTITY; self.joints.len()];
        self.joint_frames(q, &mut frames);
        Some(self.link_pose(i, &frames, opening))
    }

    /// Geometric Jacobian of the tip in the root frame: rows 0..3 linear velocity, 3..6 angular velocity;
    /// column `i` is joint `i`. `frames` are the joint frames of `q`; `tip` the tip pose.
    pub fn jacobian_from_frames(&self, frames: &[Iso], tip: &Iso, jac: &mut [[f64; 6]]) {
        for (i, j) in self.joints.iter().enumerate() {
            let f = &frames[i];
            let z = f.rotation * j.axis;
            jac[i] = match j.kind {
                JointKind::Revolute => {
                    let v = z.cross(tip.translation - f.translation);
                    [v.x, v.y, v.z, z.x, z.y, z.z]
                }
                JointKind::Prismatic => [z.x, z.y, z.z, 0.0, 0.0, 0.0],
            };
        }
    }

    /// Geometric Jacobian of a point `p` (root frame) rigidly attached to the link driven by joint `upto`:
    /// columns past `upto` are zero. Linear part only.
    pub fn point_jacobian(&self, frames: &[Iso], upto: usize, p: DVec3, jac: &mut [[f64; 3]]) {
        for (i, j) in self.joints.iter().enumerate() {
            if i > upto {
                jac[i] = [0.0; 3];
                continue;
            }
            let f = &frames[i];
            let z = f.rotation * j.axis;
            let v = match j.kind {
                JointKind::Revolute => z.cross(p - f.translation),
                JointKind::Prismatic => z,
            };
            jac[i] = [v.x, v.y, v.z];
        }
    }
}
