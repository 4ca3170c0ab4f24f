//! The scene file format (TOML). Units are metres, kilograms, seconds and radians; z is up.
//!
//! A scene may extend another one and state only what differs: see [`super::extend`] (`extends = "..."`).
//!
//! ```toml
//! name = "kitchen"
//!
//! [sim]                      # optional; these are the defaults
//! dt = 0.004166666666666667  # fixed time step (1/240 s)
//! substeps = 4               # rapier solver iterations per step (the kitchen uses 1)
//! gravity = [0.0, 0.0, -9.81]  # at most 100 m/s^2
//! workspace = 50.0           # half-width of the world about the origin (m): every pose lies within it
//!
//! [robot]
//! urdf = "../../assets/franka_panda/panda.urdf"   # relative to this file
//! home = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
//! tuck = [0.0, -1.7, 0.0, -2.5, 0.0, 1.0, 0.785]  # optional: the arm folded for driving (this is the default)
//! gripper = 0.04             # initial finger opening per finger (m)
//! payload = 3.0              # heaviest box the arm picks up (kg; default 3)
//! [robot.base]               # a planar mobile base: x, y, yaw joints
//! start = [2.0, 0.0, 3.14159]
//! chassis = [0.6, 0.5, 0.5]  # full size of the collision footprint box
//! clearance = 0.03           # gap between the chassis and the floor
//! mass = 40.0
//! mount = [0.2, 0.0, 0.53]   # panda_link0 in the base frame
//! [robot.motors]             # joint motor gains (force-based: N m/rad, N m s/rad; see MotorSpec)
//! arm_stiffness = 50000.0
//! arm_damping = 300.0
//!
//! [[fixture]]                # static geometry
//! name = "floor"
//! shape = { box = [8.0, 8.0, 0.1] }        # or { cylinder = { radius = .., length = .. } }, { sphere = .. }
//! pose = { xyz = [0.0, 0.0, -0.05], rpy = [0.0, 0.0, 0.0] }
//! color = [0.8, 0.8, 0.8]
//!
//! [[drawer]]                 # a body on a prismatic joint
//! name = "indigo_drawer"
//! frame = { xyz = [0.0915, 1.211, 0.8227] } # the drawer body's pose when closed
//! axis = [1.0, 0.0, 0.0]     # slide axis in the drawer frame
//! limits = [0.0, 0.4]
//! damping = 40.0             # viscous (N s/m) and dry (N) joint friction
//! friction = 1.0
//! open = 0.0                 # opening at the start (m)
//! closed_below = 0.02        # counts as closed below this opening (m)
//! open_to = 0.2              # how far the robot pulls it open (m; default: the upper limit)
//! interior = { min = [..], max = [..] }     # the cavity, in the drawer frame
//! [[drawer.part]]            # its boxes, in the drawer frame
//! shape = { box = [0.511, 0.699, 0.004] }
//! pose = { xyz = [0.0, 0.0, -0.0425] }
//! [drawer.handle]
//! name = "indigo_drawer_handle"
//! shape = { box = [0.02, 0.2, 0.02] }
//! pose = { xyz = [0.31, 0.0, 0.0] }
//!
//! [[object]]                 # a dynamic box
//! name = "sugar_box"
//! size = [0.038, 0.089, 0.175]
//! mass = 0.514
//! pose = { xyz = [-0.185, 0.665, 0.9975] }
//! [[object]]                 # or a cylinder (a can), its axis along the object's z
//! name = "soup_can"
//! shape = { cylinder = { radius = 0.033, length = 0.1 } }
//! mass = 0.35
//! pose = { xyz = [0.2, 1.3, 0.977] }
//!
//! [[place]]                  # named places that PDDL objects bind to
//! name = "countertop"
//! kind = "surface"           # surface | container | handle | free
//! on = "indigo_countertop"   # the fixture (surface), or drawer (container, handle)
//! region = { min = [-0.2, 0.9], max = [0.35, 1.6] }   # optional xy sub-region of the top face (world)
//!
//! [pddl]                     # optional: the task, and which scene entity each PDDL object is
//! domain = "domain.pddl"
//! problem = "problem.pddl"
//! [pddl.bind]
//! franka = "robot"
//! sugar_box = "sugar_box"
//! countertop = "countertop"
//! [pddl.actions.fetch]       # optional: the skill an action runs and its roles (inferred from its effects
//! skill = "pick"             #   where not given; see exec::binding)
//! object = "?thing"
//! [pddl.predicates]          # optional: the domain's names for the perceived facts
//! holding = "carrying"
//! ```

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// The root of a scene file.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub sim: SimSpec,
    pub robot: RobotSpec,
    #[serde(default, rename = "fixture")]
    pub fixtures: Vec<FixtureSpec>,
    #[serde(default, rename = "drawer")]
    pub drawers: Vec<DrawerSpec>,
    #[serde(default, rename = "object")]
    pub objects: Vec<ObjectSpec>,
    #[serde(default, rename = "place")]
    pub places: Vec<PlaceSpec>,
    #[serde(default)]
    pub pddl: Option<PddlSpec>,
}

/// Physics settings.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SimSpec {
    #[serde(default = "default_dt")]
    pub dt: f64,
    #[serde(default = "default_substeps")]
    pub substeps: u32,
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    /// Half-width of the world about the origin (m): every fixture, drawer, object and the base start lie
    /// within it, and it bounds every search over positions.
    #[serde(default = "default_workspace")]
    pub workspace: f64,
}

fn default_workspace() -> f64 {
    50.0
}

fn default_dt() -> f64 {
    1.0 / 240.0
}
fn default_substeps() -> u32 {
    4
}
fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

impl Default for SimSpec {
    fn default() -> Self {
        Self {
            dt: default_dt(),
            substeps: default_substeps(),
            gravity: default_gravity(),
            workspace: default_workspace(),
        }
    }
}

/// A pose: translation `xyz` and URDF fixed-axis roll-pitch-yaw `rpy`.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    #[serde(default)]
    pub xyz: [f64; 3],
    #[serde(default)]
    pub rpy: [f64; 3],
}

impl PoseSpec {
    pub fn iso(&self) -> crate::math::Iso {
        crate::math::Iso::from_xyz_rpy(self.xyz, self.rpy)
    }
}

/// A primitive shape. Sizes are full extents (a box's `[x, y, z]` edge lengths); cylinders and capsules run
/// along their local z axis.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum ShapeSpec {
    Box([f64; 3]),
    Cylinder { radius: f64, length: f64 },
    Capsule { radius: f64, length: f64 },
    Sphere(f64),
}

impl ShapeSpec {
    /// World-frame axis-aligned bounds (lowest and highest corner) of the shape's local bounding box at `pose`.
    pub fn world_aabb(&self, pose: &crate::math::Iso) -> (crate::math::DVec3, crate::math::DVec3) {
        use crate::math::DVec3;
        let h = DVec3::from_array(self.half_extents());
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for i in 0..8 {
            let c = DVec3::new(
                if i & 1 == 0 { -h.x } else { h.x },
                if i & 2 == 0 { -h.y } else { h.y },
                if i & 4 == 0 { -h.z } else { h.z },
            );
            let p = pose.transform_point(c);
            lo = lo.min(p);
            hi = hi.max(p);
        }
        (lo, hi)
    }

    /// The shape as a parry solid, with the local pose that turns parry's convention (cylinders along y)
    /// into ours (along z). The simulation's colliders and the scene's geometric checks both use it.
    pub fn parry_shape(&self) -> (parry3d::shape::SharedShape, crate::math::Iso) {
        use parry3d::shape::SharedShape;
        let (shape, local) = match *self {
            ShapeSpec::Box([x, y, z]) => (SharedShape::cuboid(x as f32 / 2.0, y as f32 / 2.0, z as f32 / 2.0), None),
            ShapeSpec::Cylinder { radius, length } => (
                SharedShape::cylinder(length as f32 / 2.0, radius as f32),
                Some(crate::math::DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2)),
            ),
            ShapeSpec::Capsule { radius, length } => (SharedShape::capsule_z(length as f32 / 2.0, radius as f32), None),
            ShapeSpec::Sphere(r) => (SharedShape::ball(r as f32), None),
        };
        (shape, local.map_or(crate::math::Iso::IDENTITY, crate::math::Iso::from_rotation))
    }

    /// Half extents of the shape's local axis-aligned bounding box.
    pub fn half_extents(&self) -> [f64; 3] {
        match *self {
            ShapeSpec::Box([x, y, z]) => [x / 2.0, y / 2.0, z / 2.0],
            ShapeSpec::Cylinder { radius, length } => [radius, radius, length / 2.0],
            ShapeSpec::Capsule { radius, length } => [radius, radius, length / 2.0 + radius],
            ShapeSpec::Sphere(r) => [r, r, r],
        }
    }
}

/// The robot: an arm URDF on a planar mobile base.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    pub urdf: PathBuf,
    /// Arm home configuration (one value per revolute arm joint, in URDF order).
    pub home: Vec<f64>,
    /// The compact configuration the arm folds into before the base drives (default: the Panda folded back
    /// over its base, `exec::TUCK`). The parking footprint is the chassis with the arm tucked.
    #[serde(default)]
    pub tuck: Option<Vec<f64>>,
    /// Initial opening of each finger (m).
    #[serde(default = "default_gripper")]
    pub gripper: f64,
    /// Heaviest box the arm may carry (kg; the Panda's rated payload is 3 kg).
    #[serde(default = "default_payload")]
    pub payload: f64,
    pub base: BaseSpec,
    #[serde(default)]
    pub motors: MotorSpec,
}

fn default_gripper() -> f64 {
    0.04
}
fn default_payload() -> f64 {
    3.0
}

/// The planar mobile base (virtual x, y and yaw joints) and its footprint.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BaseSpec {
    /// Start pose `[x, y, yaw]`.
    pub start: [f64; 3],
    /// Full size of the chassis box (its collision footprint).
    pub chassis: [f64; 3],
    #[serde(default = "default_clearance")]
    pub clearance: f64,
    #[serde(default = "default_base_mass")]
    pub mass: f64,
    /// Position of the arm's root link (`panda_link0`) in the base frame.
    pub mount: [f64; 3],
    /// Drive limits used when the base is driven along a path.
    #[serde(default = "default_base_speed")]
    pub max_speed: f64,
    #[serde(default = "default_base_yaw_rate")]
    pub max_yaw_rate: f64,
    #[serde(default = "default_chassis_color")]
    pub color: [f64; 3],
}

fn default_clearance() -> f64 {
    0.03
}
fn default_base_mass() -> f64 {
    40.0
}
fn default_base_speed() -> f64 {
    0.5
}
fn default_base_yaw_rate() -> f64 {
    1.0
}
fn default_chassis_color() -> [f64; 3] {
    [0.25, 0.3, 0.4]
}

/// Joint motor gains: rapier's force-based position motors, implicit springs in absolute units (N m/rad and
/// N m s/rad for revolute joints, N/m and N s/m for prismatic ones), each capped at its joint's effort limit
/// (the URDF's for the arm, `finger_force`, `base_force`). Rapier's default acceleration-based motors scale
/// the gains by a per-joint mass that leaves the shoulder soft under a load (8 cm of lag carrying a box), so
/// every motor here is force-based.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MotorSpec {
    #[serde(default = "d_arm_k")]
    pub arm_stiffness: f64,
    #[serde(default = "d_arm_c")]
    pub arm_damping: f64,
    #[serde(default = "d_finger_k")]
    pub finger_stiffness: f64,
    #[serde(default = "d_finger_c")]
    pub finger_damping: f64,
    /// Force limit of each finger motor (N); the Franka Hand's continuous force is 70 N for both fingers.
    #[serde(default = "d_finger_f")]
    pub finger_force: f64,
    #[serde(default = "d_base_k")]
    pub base_stiffness: f64,
    #[serde(default = "d_base_c")]
    pub base_damping: f64,
    /// Force (N) / torque (N m) limit of the base drive.
    #[serde(default = "d_base_f")]
    pub base_force: f64,
}

fn d_arm_k() -> f64 {
    5.0e4
}
fn d_arm_c() -> f64 {
    300.0
}
fn d_finger_k() -> f64 {
    4.0e3
}
fn d_finger_c() -> f64 {
    40.0
}
fn d_finger_f() -> f64 {
    35.0
}
fn d_base_k() -> f64 {
    4.0e4
}
fn d_base_c() -> f64 {
    3.0e3
}
fn d_base_f() -> f64 {
    2000.0
}

impl Default for MotorSpec {
    fn default() -> Self {
        Self {
            arm_stiffness: d_arm_k(),
            arm_damping: d_arm_c(),
            finger_stiffness: d_finger_k(),
            finger_damping: d_finger_c(),
            finger_force: d_finger_f(),
            base_stiffness: d_base_k(),
            base_damping: d_base_c(),
            base_force: d_base_f(),
        }
    }
}

/// A static piece of the kitchen.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FixtureSpec {
    pub name: String,
    pub shape: ShapeSpec,
    #[serde(default)]
    pub pose: PoseSpec,
    #[serde(default = "default_fixture_color")]
    pub color: [f64; 3],
    #[serde(default = "default_friction")]
    pub friction: f64,
}

fn default_fixture_color() -> [f64; 3] {
    [0.75, 0.72, 0.68]
}
fn default_friction() -> f64 {
    0.8
}

/// One box (or other primitive) of an articulated body, in the body's frame.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PartSpec {
    pub shape: ShapeSpec,
    #[serde(default)]
    pub pose: PoseSpec,
    #[serde(default = "default_fixture_color")]
    pub color: [f64; 3],
}

/// The handle of a drawer: a named part, where the hand grasps.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct HandleSpec {
    pub name: String,
    pub shape: ShapeSpec,
    #[serde(default)]
    pub pose: PoseSpec,
    #[serde(default = "default_handle_color")]
    pub color: [f64; 3],
}

fn default_handle_color() -> [f64; 3] {
    [0.6, 0.6, 0.62]
}

/// An axis-aligned box given by its corners.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AabbSpec {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

/// A drawer: a dynamic body on a prismatic joint with limits and damping.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DrawerSpec {
    pub name: String,
    /// Pose of the drawer body when closed (joint position 0).
    pub frame: PoseSpec,
    /// Slide axis in the drawer frame (normalised on load).
    #[serde(default = "default_axis")]
    pub axis: [f64; 3],
    pub limits: [f64; 2],
    /// Viscous damping of the slide (N per m/s).
    #[serde(default = "default_drawer_damping")]
    pub damping: f64,
    /// Dry friction of the slide (N).
    #[serde(default = "default_drawer_friction")]
    pub friction: f64,
    #[serde(default = "default_drawer_mass")]
    pub mass: f64,
    /// Initial opening (m).
    #[serde(default)]
    pub open: f64,
    /// Openings at or below this count as closed (m).
    #[serde(default = "default_closed_below")]
    pub closed_below: f64,
    /// How far the robot opens the drawer (m); openings at or above 80 % of this count as open.
    #[serde(default)]
    pub open_to: Option<f64>,
    /// The cavity that holds items, in the drawer frame.
    pub interior: AabbSpec,
    #[serde(default, rename = "part")]
    pub parts: Vec<PartSpec>,
    pub handle: HandleSpec,
}

fn default_axis() -> [f64; 3] {
    [1.0, 0.0, 0.0]
}
fn default_drawer_damping() -> f64 {
    20.0
}
fn default_drawer_friction() -> f64 {
    1.0
}
fn default_drawer_mass() -> f64 {
    2.0
}
fn default_closed_below() -> f64 {
    0.02
}

impl DrawerSpec {
    /// The opening the robot pulls the drawer to: `open_to`, or half the travel.
    pub fn open_target(&self) -> f64 {
        self.open_to.unwrap_or(self.limits[0] + 0.5 * (self.limits[1] - self.limits[0]))
    }
}

/// A dynamic object the robot can move: a box (`size`) or a cylinder (`shape = { cylinder = { radius, length } }`,
/// a can or a bottle, its axis along the object frame's z).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    pub name: String,
    /// Full edge lengths `[x, y, z]` in the object frame; for a cylinder, its bounding box (filled in on load).
    #[serde(default)]
    pub size: [f64; 3],
    /// The solid, when it is not the box `size`: `{ cylinder = { radius = .., length = .. } }` or `{ box = .. }`.
    #[serde(default)]
    pub shape: Option<ShapeSpec>,
    pub mass: f64,
    #[serde(default = "default_object_friction")]
    pub friction: f64,
    /// Pose of the box centre.
    pub pose: PoseSpec,
    #[serde(default = "default_object_color")]
    pub color: [f64; 3],
}

impl ObjectSpec {
    /// The object's solid.
    pub fn solid(&self) -> ShapeSpec {
        self.shape.unwrap_or(ShapeSpec::Box(self.size))
    }

    /// Whether it is round about its z axis (grasps come from any direction around it).
    pub fn is_round(&self) -> bool {
        matches!(self.shape, Some(ShapeSpec::Cylinder { .. }))
    }
}

fn default_object_friction() -> f64 {
    0.9
}
fn default_object_color() -> [f64; 3] {
    [0.85, 0.3, 0.2]
}

/// What kind of place a named place is.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum PlaceKind {
    /// The top face of a fixture (optionally an xy sub-region of it): items rest on it.
    Surface,
    /// The interior of a drawer: items rest inside it.
    Container,
    /// The handle of a drawer: the hand grasps it to open or close the drawer.
    Handle,
    /// Free space (the robot's start, "nowhere").
    Free,
}

/// An xy rectangle in the world frame.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RegionSpec {
    pub min: [f64; 2],
    pub max: [f64; 2],
}

/// A named place.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlaceSpec {
    pub name: String,
    pub kind: PlaceKind,
    /// The fixture (surface) or drawer (container, handle) the place belongs to.
    #[serde(default)]
    pub on: Option<String>,
    #[serde(default)]
    pub region: Option<RegionSpec>,
}

/// The task: PDDL files and the binding of PDDL objects to scene entities.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PddlSpec {
    pub domain: PathBuf,
    pub problem: PathBuf,
    /// PDDL object name -> `"robot"`, an object name, or a place name.
    #[serde(default)]
    pub bind: BTreeMap<String, String>,
    /// PDDL action name -> the skill it runs and which parameter fills each role (inferred from the action's
    /// effects where not given; see `exec::binding`).
    #[serde(default)]
    pub actions: BTreeMap<String, ActionMapSpec>,
    /// Which domain predicate is each perceived fact (default: the kitchen domain's names).
    #[serde(default)]
    pub predicates: PredicateMapSpec,
}

/// `[pddl.actions.NAME]`: the skill an action runs and its roles, each a parameter name (with or without `?`).
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ActionMapSpec {
    /// navigate | pick | place | open-drawer | close-drawer
    pub skill: String,
    #[serde(default)]
    pub robot: Option<String>,
    #[serde(default)]
    pub object: Option<String>,
    #[serde(default)]
    pub from: Option<String>,
    #[serde(default)]
    pub to: Option<String>,
    #[serde(default)]
    pub drawer: Option<String>,
    #[serde(default)]
    pub handle: Option<String>,
}

impl ActionMapSpec {
    /// The roles given, by their names in the file (`object`, `from`, ...), with their parameter names.
    pub fn roles(&self) -> Vec<(&'static str, &String)> {
        [
            ("robot", &self.robot),
            ("object", &self.object),
            ("from", &self.from),
            ("to", &self.to),
            ("drawer", &self.drawer),
            ("handle", &self.handle),
        ]
        .into_iter()
        .filter_map(|(r, v)| v.as_ref().map(|v| (r, v)))
        .collect()
    }
}

/// `[pddl.predicates]`: the domain's name for each perceived fact.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PredicateMapSpec {
    #[serde(default, rename = "robot-at")]
    pub robot_at: Option<String>,
    #[serde(default, rename = "hand-empty")]
    pub hand_empty: Option<String>,
    #[serde(default)]
    pub holding: Option<String>,
    #[serde(default, rename = "in")]
    pub in_: Option<String>,
    #[serde(default)]
    pub full: Option<String>,
    #[serde(default)]
    pub closed: Option<String>,
}

impl PredicateMapSpec {
    /// The name given for a fact's key (`robot-at`, `hand-empty`, `holding`, `in`, `full`, `closed`).
    pub fn get(&self, key: &str) -> Option<&str> {
        match key {
            "robot-at" => self.robot_at.as_deref(),
            "hand-empty" => self.hand_empty.as_deref(),
            "holding" => self.holding.as_deref(),
            "in" => self.in_.as_deref(),
            "full" => self.full.as_deref(),
            "closed" => self.closed.as_deref(),
            _ => None,
        }
    }
}
