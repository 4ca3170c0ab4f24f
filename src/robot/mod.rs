//! The robot model, read from its URDF with urdf-rs: the arm's kinematic chain, joint limits, the gripper, and the
//! composition of the arm with the planar mobile base that the simulation inserts as one multibody.
//!
//! Kinematics (forward kinematics of every link, the TCP pose, the geometric Jacobian) live in [`chain`];
//! the mobile base's URDF links are built in [`base`]; [`fold`] folds links on fixed joints into their parents
//! for the simulation.

pub mod base;
pub mod chain;
pub mod fold;

use std::path::{Path, PathBuf};

pub use chain::{Chain, ChainJoint, ChainLink, JointKind};

/// The arm's root link in the URDF (mounted on the mobile base).
pub const ARM_ROOT_LINK: &str = "panda_link0";
/// The tool centre point link.
pub const TCP_LINK: &str = "panda_hand_tcp";
/// The flange link (end of the arm proper).
pub const FLANGE_LINK: &str = "panda_link8";
/// The hand link: grasped objects are welded to it.
pub const HAND_LINK: &str = "panda_hand";
/// The two finger joints (prismatic, opening per finger in metres).
pub const FINGER_JOINTS: [&str; 2] = ["panda_finger_joint1", "panda_finger_joint2"];
/// The two finger links.
pub const FINGER_LINKS: [&str; 2] = ["panda_leftfinger", "panda_rightfinger"];

/// Why a robot description could not be used.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    #[error("cannot read URDF {path}: {error}")]
    Io {
        path: PathBuf,
        /// The reason (in the message itself, so an error chain does not repeat it).
        error: std::io::Error,
    },
    #[error("{path}: not a valid URDF: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: {what}")]
    Invalid { path: PathBuf, what: String },
}

/// Limits of one actuated joint, from the URDF `<limit>`.
#[derive(Clone, Debug, PartialEq)]
pub struct JointLimits {
    pub lower: f64,
    pub upper: f64,
    pub velocity: f64,
    pub effort: f64,
}

/// The robot as the planners and the simulation see it.
#[derive(Clone, Debug)]
pub struct RobotModel {
    /// The arm's URDF as read from the file.
    pub urdf: urdf_rs::Robot,
    /// The file it came from.
    pub path: PathBuf,
    /// The raw XML text (logged to recordings so viewers can draw the robot).
    pub urdf_text: String,
    /// The arm chain from the arm root to the TCP.
    pub chain: Chain,
    /// Names of the arm's actuated joints, in chain order.
    pub arm_joints: Vec<String>,
    /// Finger joint limits (per finger opening).
    pub finger_limits: JointLimits,
    /// Acceleration limits of the arm joints (rad/s^2), from the Franka documentation: the URDF has none.
    pub accel_limits: Vec<f64>,
}

/// Franka's documented joint acceleration limits, rad/s^2 (../shared/facts/franka-panda.md, section 1,
/// "Further limits", from frankaemika/docs control-parameters-joint-panda.csv ddq_max).
pub const PANDA_ACCEL_LIMITS: [f64; 7] = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0];

impl RobotModel {
    /// Loads and checks an arm URDF.
    pub fn load(path: impl AsRef<Path>) -> Result<RobotModel, RobotError> {
        let path = path.as_ref().to_path_buf();
        let text = std::fs::read_to_string(&path).map_err(|error| RobotError::Io { path: path.clone(), error })?;
        Self::from_str(&text, path)
    }

    /// Parses URDF text; `path` is used in messages.
    pub fn from_str(text: &str, path: PathBuf) -> Result<RobotModel, RobotError> {
        let urdf = urdf_rs::read_from_string(text)
            .map_err(|e| RobotError::Parse { path: path.clone(), message: e.to_string() })?;
        let invalid = |what: String| RobotError::Invalid { path: path.clone(), what };
        check_urdf(&urdf).map_err(invalid)?;
        let chain = Chain::from_urdf(&urdf, ARM_ROOT_LINK, TCP_LINK)
            .map_err(|what| RobotError::Invalid { path: path.clone(), what })?;
        let arm_joints: Vec<String> = chain.joints.iter().map(|j| j.name.clone()).collect();
        if arm_joints.is_empty() {
            return Err(invalid(format!("no actuated joint between {ARM_ROOT_LINK} and {TCP_LINK}")));
        }
        let finger = urdf
            .joints
            .iter()
            .find(|j| j.name == FINGER_JOINTS[0])
            .ok_or_else(|| invalid(format!("no finger joint named {}", FINGER_JOINTS[0])))?;
        if !urdf.joints.iter().any(|j| j.name == FINGER_JOINTS[1]) {
            return Err(invalid(format!("no finger joint named {}", FINGER_JOINTS[1])));
        }
        let finger_limits = JointLimits {
            lower: finger.limit.lower,
            upper: finger.limit.upper,
            velocity: finger.limit.velocity,
            effort: finger.limit.effort,
        };
        let accel_limits = if arm_joints.len() == PANDA_ACCEL_LIMITS.len() {
            PANDA_ACCEL_LIMITS.to_vec()
        } else {
            vec![10.0; arm_joints.len()]
        };
        Ok(RobotModel { urdf, path, urdf_text: text.to_string(), chain, arm_joints, finger_limits, accel_limits })
    }

    /// Number of arm joints.
    pub fn dof(&self) -> usize {
        self.chain.joints.len()
    }

    /// Limits of the arm joints, in chain order.
    pub fn limits(&self) -> impl Iterator<Item = &JointLimits> {
        self.chain.joints.iter().map(|j| &j.limits)
    }

    /// Whether `q` is within the joint limits (with a tolerance).
    pub fn within_limits(&self, q: &[f64], tol: f64) -> bool {
        q.len() == self.dof() && self.limits().zip(q).all(|(l, v)| *v >= l.lower - tol && *v <= l.upper + tol)
    }

    /// Checks an arm configuration against the joint limits; names the first joint outside them.
    pub fn check_configuration(&self, q: &[f64]) -> Result<(), String> {
        if q.len() != self.dof() {
            return Err(format!("expected {} joint values, got {}", self.dof(), q.len()));
        }
        for (j, v) in self.chain.joints.iter().zip(q) {
            if !v.is_finite() {
                return Err(format!("{} = {v} is not finite", j.name));
            }
            if *v < j.limits.lower - 1e-9 || *v > j.limits.upper + 1e-9 {
                return Err(format!("{} = {v} is outside its limits [{}, {}]", j.name, j.limits.lower, j.limits.upper));
            }
        }
        Ok(())
    }
}

/// Checks numbers and structure that urdf-rs accepts but the simulation cannot use.
fn check_urdf(u: &urdf_rs::Robot) -> Result<(), String> {
    use std::collections::{BTreeMap, BTreeSet};
    let mut names = BTreeSet::new();
    for l in &u.links {
        if !names.insert(l.name.as_str()) {
            return Err(format!("link {:?} is defined twice", l.name));
        }
        let i = &l.inertial;
        let vals =
            [i.mass.value, i.inertia.ixx, i.inertia.ixy, i.inertia.ixz, i.inertia.iyy, i.inertia.iyz, i.inertia.izz];
        if vals.iter().any(|v| !v.is_finite()) {
            return Err(format!("link {:?}: inertial values must be finite", l.name));
        }
        if i.mass.value < 0.0 {
            return Err(format!("link {:?}: negative mass {}", l.name, i.mass.value));
        }
        if i.mass.value > 0.0 && (i.inertia.ixx <= 0.0 || i.inertia.iyy <= 0.0 || i.inertia.izz <= 0.0) {
            return Err(format!("link {:?}: the diagonal of the inertia tensor must be positive", l.name));
        }
        for p in i.origin.xyz.0.iter().chain(i.origin.rpy.0.iter()) {
            if !p.is_finite() {
                return Err(format!("link {:?}: inertial origin must be finite", l.name));
            }
        }
        for c in &l.collision {
            check_geometry(&l.name, &c.geometry)?;
            if c.origin.xyz.0.iter().chain(c.origin.rpy.0.iter()).any(|v| !v.is_finite()) {
                return Err(format!("link {:?}: collision origin must be finite", l.name));
            }
        }
    }
    let mut children: BTreeMap<&str, &str> = BTreeMap::new();
    let mut jnames = BTreeSet::new();
    for j in &u.joints {
        if !jnames.insert(j.name.as_str()) {
            return Err(format!("joint {:?} is defined twice", j.name));
        }
        for l in [&j.parent.link, &j.child.link] {
            if !names.contains(l.as_str()) {
                return Err(format!("joint {:?} refers to an unknown link {:?}", j.name, l));
            }
        }
        if children.insert(j.child.link.as_str(), j.name.as_str()).is_some() {
            return Err(format!("link {:?} is the child of two joints", j.child.link));
        }
        let vals = j.origin.xyz.0.iter().chain(j.origin.rpy.0.iter()).chain(j.axis.xyz.0.iter());
        if vals.into_iter().any(|v| !v.is_finite()) {
            return Err(format!("joint {:?}: origin and axis must be finite", j.name));
        }
        use urdf_rs::JointType as T;
        if matches!(j.joint_type, T::Revolute | T::Prismatic | T::Continuous) {
            let l = &j.limit;
            let bounds: &[f64] = if matches!(j.joint_type, T::Continuous) { &[] } else { &[l.lower, l.upper] };
            if bounds.iter().chain([&l.velocity, &l.effort]).any(|v| !v.is_finite()) {
                return Err(format!("joint {:?}: limits must be finite", j.name));
            }
            if l.lower > l.upper && !matches!(j.joint_type, T::Continuous) {
                return Err(format!("joint {:?}: lower limit {} above upper limit {}", j.name, l.lower, l.upper));
            }
            if matches!(j.joint_type, T::Prismatic) && bounds.iter().any(|v| v.abs() > 100.0) {
                return Err(format!(
                    "joint {:?}: prismatic limits beyond 100 m are not plausible (check the units)",
                    j.name
                ));
            }
            if l.velocity <= 0.0 || l.effort <= 0.0 {
                return Err(format!(
                    "joint {:?}: velocity and effort limits must be positive (give <limit velocity=\"..\" effort=\"..\"/>)",
                    j.name
                ));
            }
        }
        if !matches!(j.joint_type, urdf_rs::JointType::Fixed) {
            let a = j.axis.xyz.0;
            if a.iter().map(|v| v * v).sum::<f64>() < 1e-12 {
                return Err(format!("joint {:?}: zero axis", j.name));
            }
        }
    }
    // Every link reaches a root by following parents, with no cycle.
    for l in &u.links {
        let mut cur = l.name.as_str();
        let mut steps = 0;
        while let Some(jn) = children.get(cur) {
            let j = u.joints.iter().find(|j| j.name == *jn).expect("joint exists");
            cur = j.parent.link.as_str();
            steps += 1;
            if steps > u.joints.len() {
                return Err(format!("the joints form a cycle through link {:?}", l.name));
            }
        }
    }
    let roots = u.links.iter().filter(|l| !children.contains_key(l.name.as_str())).count();
    if roots != 1 {
        return Err(format!("expected exactly one root link, found {roots}"));
    }
    Ok(())
}

fn check_geometry(link: &str, g: &urdf_rs::Geometry) -> Result<(), String> {
    use urdf_rs::Geometry;
    let dims: Vec<f64> = match g {
        Geometry::Box { size } => size.0.to_vec(),
        Geometry::Cylinder { radius, length } | Geometry::Capsule { radius, length } => vec![*radius, *length],
        Geometry::Sphere { radius } => vec![*radius],
        Geometry::Mesh { .. } => {
            return Err(format!("link {link:?}: mesh collision geometry is not supported; use primitives"));
        }
    };
    if dims.iter().any(|d| !d.is_finite() || *d < 0.0 || *d > 100.0) {
        return Err(format!(
            "link {link:?}: collision dimensions must be finite, non-negative and plausible, got {dims:?}"
        ));
    }
    Ok(())
}
