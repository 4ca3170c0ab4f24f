//! The robot as collision geometry: every link's URDF collision primitives (capsules, boxes, cylinders, spheres)
//! covered by spheres whose union contains them (so "free" for the spheres implies free for the primitives),
//! a bounding sphere per link for the broad phase, the optional mobile-base chassis, and attached objects (a
//! grasped box becomes part of the hand). Forward kinematics here is a specialised f32 version of
//! [`crate::robot::Chain`] for revolute z-axis joints, allocation-free.
//!
//! Self-collision pairs follow MoveIt's setup assistant: links attached to the same or adjacent joints, and pairs
//! that collide in nearly every random configuration, are never checked against each other.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::checker::MAX_DOF;
use super::geometry::{Form, Vec3A, Xf};
use super::pair_table::PairTables;
use crate::math::Iso;
use crate::robot::{Chain, JointKind, RobotModel};

/// A sphere in a link frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    pub c: Vec3A,
    pub r: f32,
}

/// A link's spheres and bounding sphere.
#[derive(Clone, Debug)]
pub struct LinkGeometry {
    pub name: String,
    /// The chain joint whose frame carries the link (`None`: the root).
    pub joint: Option<usize>,
    /// Link frame relative to that joint frame. Changed only by the robot model's own methods, through
    /// [`LinkGeometry::set_offset`] (which keeps `on_frame` with it), and each then carries the centres again
    /// ([`LinkGeometry::bound_carried`], the model's `carried`).
    pub(crate) offset: Xf,
    /// `joint` where `offset` is exactly the identity (the link's frame is its joint's): what
    /// [`RobotGeometry::link_frame`] branches on, kept rather than compared again.
    on_frame: Option<usize>,
    pub first: usize,
    pub count: usize,
    pub bound_c: Vec3A,
    pub bound_r: f32,
    /// `bound_c` in the link's carrier frame ([`RobotGeometry::carried`]).
    pub(crate) bound_carried: Vec3A,
    /// Whether this is an attached object.
    pub attached: bool,
    /// For gripper links: the offset at opening 0 and the slide axis (link frame).
    pub slide: Option<(Iso, crate::math::DVec3)>,
}

/// The joint whose frame a link's is, for a link on `joint` at `offset` from it: `joint` where the offset is
/// exactly the identity.
fn frame_joint(joint: Option<usize>, offset: &Xf) -> Option<usize> {
    joint.filter(|_| *offset == Xf::IDENTITY)
}

impl LinkGeometry {
    /// The link's frame relative to its joint's.
    pub fn offset(&self) -> &Xf {
        &self.offset
    }

    /// Sets [`LinkGeometry::offset`].
    fn set_offset(&mut self, offset: Xf) {
        self.offset = offset;
        self.on_frame = frame_joint(self.joint, &offset);
    }
}

/// The robot's sphere centres at one configuration (or eight: `P` a point or a lane vector), each link's placed
/// once, when first needed by several obstacles or pairs.
pub(crate) struct LinkSpheres<'s, P> {
    at: &'s mut [P],
    /// Links whose centres are in `at` (links are fewer than 32).
    done: u32,
}

impl<'s, P: Copy + Default> LinkSpheres<'s, P> {
    pub fn new(at: &'s mut Vec<P>, r: &RobotGeometry) -> Self {
        at.resize(r.spheres.len(), P::default());
        LinkSpheres { at, done: 0 }
    }

    /// Link `k`'s centres, placed by `place` (its carrier frame, [`RobotGeometry::carrier`], applied to a
    /// sphere's carried centre) if not yet.
    #[inline(always)]
    pub fn link(&mut self, r: &RobotGeometry, k: usize, place: impl Fn(Vec3A) -> P) -> &[P] {
        let l = &r.links[k];
        let at = &mut self.at[l.first..l.first + l.count];
        if self.done & (1 << k) == 0 {
            self.done |= 1 << k;
            for (slot, c) in at.iter_mut().zip(&r.carried[l.first..l.first + l.count]) {
                *slot = place(*c);
            }
        }
        at
    }

    /// Link `k`'s centres, after [`LinkSpheres::link`].
    #[inline(always)]
    pub fn of(&self, r: &RobotGeometry, k: usize) -> &[P] {
        let l = &r.links[k];
        &self.at[l.first..l.first + l.count]
    }

    /// Sphere `i`'s centre, after [`LinkSpheres::link`] for its link.
    #[inline(always)]
    pub fn get(&self, i: usize) -> P {
        self.at[i]
    }
}

/// One primitive of the collision model (for exact reference checks).
#[derive(Clone, Debug)]
pub enum Primitive {
    Capsule { a: Vec3A, b: Vec3A, radius: f32 },
    Box { pose: Xf, half: Vec3A },
    Sphere { c: Vec3A, radius: f32 },
    Cylinder { pose: Xf, radius: f32, half_length: f32 },
}

/// Why a collision model cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("joint {0:?}: the collision checker supports revolute joints about z only")]
    UnsupportedJoint(String),
    #[error("mesh geometry on link {0:?} is not supported")]
    Mesh(String),
    #[error("the arm has {0} joints; the collision checker handles at most {max}", max = super::checker::MAX_DOF)]
    TooManyJoints(usize),
}

/// A joint's origin in its parent's frame (quarter turns snapped: [`Xf::snapped`]), the sign of its axis (+1 or
/// -1 about z) and the origin's rotation form (the forward kinematics skip its products by 0 and 1).
#[derive(Clone, Copy, Debug)]
pub(crate) struct JointOrigin {
    pub xf: Xf,
    pub sign: f32,
    pub form: Form,
}

/// The robot collision model.
#[derive(Clone, Debug)]
pub struct RobotGeometry {
    /// Per joint: its origin and axis.
    pub(crate) origins: Vec<JointOrigin>,
    pub links: Vec<LinkGeometry>,
    pub spheres: Vec<Sphere>,
    /// Each sphere's centre in its link's carrier frame: its joint's frame, or the root frame for a link on no
    /// joint (the link's offset applied). The checks place spheres from these, so a link whose frame is not its
    /// joint's costs no frame product; kept with the offsets by every method that changes them.
    pub(crate) carried: Vec<Vec3A>,
    /// The exact primitives each link's spheres cover (same order as `links`).
    pub primitives: Vec<Vec<Primitive>>,
    /// Link pairs checked for self-collision.
    pub self_pairs: Vec<(u16, u16)>,
    /// Finger opening the finger links are placed at.
    pub opening: f64,
    /// Joint limits (lower, upper).
    pub limits: Vec<(f64, f64)>,
    /// Per joint: an upper bound on the distance from the joint's origin (so also its axis) to any sphere
    /// surface it moves (m), in every configuration, so a joint change of `d` radians moves no robot point
    /// more than `d` times this.
    pub lever_arms: Vec<f64>,
    /// Gap tables for the arm's self-collision pairs that depend on two joints only (shared by clones).
    pub pair_tables: std::sync::Arc<PairTables>,
}

/// Sphere radius inflation allowed when covering a capsule (the cover's radius is at most this times the
/// capsule's): smaller means more spheres.
const COVER_INFLATION: f32 = 1.15;

fn cover_segment(a: Vec3A, b: Vec3A, r: f32, out: &mut Vec<Sphere>) {
    let len = (b - a).length();
    // Spheres of radius R spaced s apart cover the capsule if R^2 >= r^2 + (s/2)^2.
    let smax = 2.0 * r * (COVER_INFLATION * COVER_INFLATION - 1.0).sqrt();
    let k = if len <= 1e-9 { 1 } else { (len / smax).ceil() as usize + 1 };
    let s = if k > 1 { len / (k - 1) as f32 } else { 0.0 };
    let big = (r * r + 0.25 * s * s).sqrt();
    for i in 0..k {
        let t = if k > 1 { i as f32 / (k - 1) as f32 } else { 0.5 };
        out.push(Sphere { c: a + (b - a) * t, r: big });
    }
}

/// Covers a box (pose, half extents) by a grid of spheres, cells no larger than `cell`.
pub fn cover_box(pose: &Xf, half: Vec3A, cell: f32, out: &mut Vec<Sphere>) {
    let n = |h: f32| ((2.0 * h / cell).ceil() as usize).max(1);
    let (nx, ny, nz) = (n(half.x), n(half.y), n(half.z));
    let step = Vec3A::new(2.0 * half.x / nx as f32, 2.0 * half.y / ny as f32, 2.0 * half.z / nz as f32);
    let r = (step * 0.5).length();
    for i in 0..nx {
        for j in 0..ny {
            for k in 0..nz {
                let local = Vec3A::new(
                    -half.x + step.x * (i as f32 + 0.5),
                    -half.y + step.y * (j as f32 + 0.5),
                    -half.z + step.z * (k as f32 + 0.5),
                );
                out.push(Sphere { c: pose.apply(local), r });
            }
        }
    }
}

fn bound(spheres: &[Sphere]) -> (Vec3A, f32) {
    if spheres.is_empty() {
        return (Vec3A::ZERO, 0.0);
    }
    let c = spheres.iter().fold(Vec3A::ZERO, |a, s| a + s.c) / spheres.len() as f32;
    let r = spheres.iter().map(|s| (s.c - c).length() + s.r).fold(0.0, f32::max);
    (c, r)
}

impl RobotGeometry {
    /// Whether the checker can model `robot`'s arm: at most [`MAX_DOF`] joints, each revolute about its z
    /// axis, and no mesh collision geometry (cheap: for refusing a robot before a run starts).
    pub fn supports(robot: &RobotModel) -> Result<(), ModelError> {
        let chain = &robot.chain;
        if chain.joints.len() > MAX_DOF {
            return Err(ModelError::TooManyJoints(chain.joints.len()));
        }
        if let Some(j) = chain
            .joints
            .iter()
            .find(|j| j.kind != JointKind::Revolute || j.axis.x.abs() > 1e-9 || j.axis.y.abs() > 1e-9)
        {
            return Err(ModelError::UnsupportedJoint(j.name.clone()));
        }
        for cl in &chain.links {
            let link = robot.urdf.links.iter().find(|l| l.name == cl.name);
            if link.is_some_and(|l| l.collision.iter().any(|c| matches!(c.geometry, urdf_rs::Geometry::Mesh { .. }))) {
                return Err(ModelError::Mesh(cl.name.clone()));
            }
        }
        Ok(())
    }

    /// Builds the model of the arm in `robot` (its root frame is the planning frame), with the fingers at
    /// `opening`, optionally with the base chassis (a box pose and half extents in the arm's root frame).
    pub fn new(
        robot: &RobotModel,
        opening: f64,
        chassis: Option<(Iso, [f64; 3])>,
    ) -> Result<RobotGeometry, ModelError> {
        Self::supports(robot)?;
        let chain: &Chain = &robot.chain;
        let origins = chain
            .joints
            .iter()
            .map(|j| {
                let xf = Xf::from_iso(&j.origin).snapped();
                JointOrigin { xf, sign: j.axis.z.signum() as f32, form: Form::of(&xf) }
            })
            .collect();
        let mut links = Vec::new();
        let mut spheres = Vec::new();
        let mut primitives = Vec::new();
        for cl in &chain.links {
            let Some(link) = robot.urdf.links.iter().find(|l| l.name == cl.name) else { continue };
            if link.collision.is_empty() {
                continue;
            }
            let mut offset = cl.offset;
            if let Some(axis) = cl.slide {
                offset.translation += offset.rotation * (axis * opening);
            }
            let first = spheres.len();
            let mut prims = Vec::new();
            for c in &link.collision {
                let o = Xf::from_iso(&Iso::from_xyz_rpy(c.origin.xyz.0, c.origin.rpy.0));
                match &c.geometry {
                    urdf_rs::Geometry::Capsule { radius, length } => {
                        let a = o.apply(Vec3A::new(0.0, 0.0, -(*length as f32) / 2.0));
                        let b = o.apply(Vec3A::new(0.0, 0.0, *length as f32 / 2.0));
                        cover_segment(a, b, *radius as f32, &mut spheres);
                        prims.push(Primitive::Capsule { a, b, radius: *radius as f32 });
                    }
                    urdf_rs::Geometry::Sphere { radius } => {
                        spheres.push(Sphere { c: o.t, r: *radius as f32 });
                        prims.push(Primitive::Sphere { c: o.t, radius: *radius as f32 });
                    }
                    urdf_rs::Geometry::Box { size } => {
                        let half = Vec3A::new(size.0[0] as f32, size.0[1] as f32, size.0[2] as f32) * 0.5;
                        let cell = (2.0 * half.min_element()).max(0.01);
                        cover_box(&o, half, cell, &mut spheres);
                        prims.push(Primitive::Box { pose: o, half });
                    }
                    urdf_rs::Geometry::Cylinder { radius, length } => {
                        let (r, h) = (*radius as f32, *length as f32 / 2.0);
                        let a = o.apply(Vec3A::new(0.0, 0.0, -h));
                        let b = o.apply(Vec3A::new(0.0, 0.0, h));
                        // A capsule of the same radius contains the cylinder.
                        cover_segment(a, b, r, &mut spheres);
                        prims.push(Primitive::Cylinder { pose: o, radius: r, half_length: h });
                    }
                    urdf_rs::Geometry::Mesh { .. } => return Err(ModelError::Mesh(cl.name.clone())),
                }
            }
            let (bc, br) = bound(&spheres[first..]);
            let offset = Xf::from_iso(&offset);
            links.push(LinkGeometry {
                name: cl.name.clone(),
                joint: cl.joint,
                offset,
                on_frame: frame_joint(cl.joint, &offset),
                first,
                count: spheres.len() - first,
                bound_c: bc,
                bound_r: br,
                bound_carried: bc,
                attached: false,
                slide: cl.slide.map(|a| (cl.offset, a)),
            });
            primitives.push(prims);
        }
        if let Some((pose, size)) = chassis {
            let half = Vec3A::new(size[0] as f32, size[1] as f32, size[2] as f32) * 0.5;
            let first = spheres.len();
            let xf = Xf::from_iso(&pose);
            cover_box(&Xf::IDENTITY, half, 0.08, &mut spheres);
            let (bc, br) = bound(&spheres[first..]);
            links.push(LinkGeometry {
                name: crate::robot::base::BASE_LINK.to_string(),
                joint: None,
                offset: xf,
                // On no joint.
                on_frame: None,
                first,
                count: spheres.len() - first,
                bound_c: bc,
                bound_r: br,
                bound_carried: bc,
                attached: false,
                slide: None,
            });
            primitives.push(vec![Primitive::Box { pose: Xf::IDENTITY, half }]);
        }
        let limits = chain.joints.iter().map(|j| (j.limits.lower, j.limits.upper)).collect();
        let mut g = RobotGeometry {
            origins,
            links,
            spheres,
            carried: Vec::new(),
            primitives,
            self_pairs: Vec::new(),
            opening,
            limits,
            lever_arms: Vec::new(),
            pair_tables: Default::default(),
        };
        g.self_pairs = g.compute_self_pairs();
        g.carry();
        g.lever_arms = g.compute_lever_arms();
        g.pair_tables = std::sync::Arc::new(PairTables::build(&g));
        Ok(g)
    }

    /// Places every sphere centre and bound centre in its link's carrier frame ([`RobotGeometry::carried`]).
    fn carry(&mut self) {
        self.carried.clear();
        self.carried.extend(self.spheres.iter().map(|s| s.c));
        for l in &mut self.links {
            let off = l.offset;
            for c in &mut self.carried[l.first..l.first + l.count] {
                *c = off.apply(*c);
            }
            l.bound_carried = off.apply(l.bound_c);
        }
    }

    /// The frame link `k`'s carried centres are in (the field `carried`): its joint's, or `root` for a
    /// link on no joint.
    #[inline(always)]
    pub fn carrier<'a, T>(&self, k: usize, frames: &'a [T], root: &'a T) -> &'a T {
        match self.links[k].joint {
            Some(j) => &frames[j],
            None => root,
        }
    }

    /// For joint i: the chain's length from joint i onwards (sum of the later joint offsets) plus the farthest
    /// sphere surface from its link frame, a bound on the distance from joint i's origin to anything it moves
    /// (triangle inequality along the chain).
    fn compute_lever_arms(&self) -> Vec<f64> {
        let n = self.dof();
        (0..n)
            .map(|i| {
                let chain: f32 = self.origins[i + 1..].iter().map(|o| o.xf.t.length()).sum();
                let reach = self
                    .links
                    .iter()
                    .filter(|l| l.joint.is_some_and(|j| j >= i))
                    .map(|l| {
                        let j = l.joint.expect("filtered");
                        // From joint j's frame back to joint i: at most the offsets in between (already in `chain`).
                        let _ = j;
                        l.offset.t.length() + l.bound_c.length() + l.bound_r
                    })
                    .fold(0.0f32, f32::max);
                (chain + reach) as f64
            })
            .collect()
    }

    /// Moves the gripper links to another finger opening (the checked pairs stay as computed).
    pub fn set_opening(&mut self, opening: f64) {
        for l in &mut self.links {
            if let Some((base, axis)) = l.slide {
                let mut o = base;
                o.translation += o.rotation * (axis * opening);
                l.set_offset(Xf::from_iso(&o));
            }
        }
        self.opening = opening;
        self.carry();
        self.lever_arms = self.compute_lever_arms();
    }

    /// Number of arm joints.
    pub fn dof(&self) -> usize {
        self.origins.len()
    }

    /// Link `k` is moved by joints `0..moved_by(k, dof)` (of the first `dof`).
    #[inline(always)]
    pub fn moved_by(&self, k: usize, dof: usize) -> usize {
        self.links[k].joint.map_or(0, |j| j + 1).min(dof)
    }

    /// Joint frames for `q` (f32 forward kinematics).
    #[inline]
    pub fn joint_frames(&self, q: &[f32], frames: &mut [Xf]) {
        let n = self.origins.len();
        let (mut angle, mut sin, mut cos) = ([0f32; MAX_DOF], [0f32; MAX_DOF], [0f32; MAX_DOF]);
        for (a, (o, q)) in angle.iter_mut().zip(self.origins.iter().zip(q)) {
            *a = o.sign * q;
        }
        // The batched check's trigonometry, so that its lanes repeat these frames bit for bit.
        super::lanes::sin_cos_each(&angle[..n], &mut sin[..n], &mut cos[..n]);
        let mut cur = Xf::IDENTITY;
        for (i, JointOrigin { xf: o, form, .. }) in self.origins.iter().enumerate() {
            // The first joint's origin is its frame (a product with the identity would change at most a zero's
            // sign; the batched check does the same).
            let m = if i == 0 { *o } else { cur.mul_form(o, *form) };
            let (s, c) = (sin[i], cos[i]);
            let (x, y) = (m.r.x_axis, m.r.y_axis);
            cur = Xf { r: rapier3d::math::glamx::Mat3A::from_cols(x * c + y * s, y * c - x * s, m.r.z_axis), t: m.t };
            frames[i] = cur;
        }
    }

    /// Joint `i`'s axis of positive rotation (unit, root frame) from joint frames.
    #[inline]
    pub fn joint_axis(&self, i: usize, frames: &[Xf]) -> Vec3A {
        frames[i].r.z_axis * self.origins[i].sign
    }

    /// World pose of link `k` from joint frames.
    #[inline]
    pub fn link_frame(&self, k: usize, frames: &[Xf]) -> Xf {
        let l = &self.links[k];
        match (self.on_joint_frame(k), l.joint) {
            // Most arm links sit on their joint's frame: no product (whose only other effect would be a zero's
            // sign; the batched check takes the same branch).
            (Some(j), _) => frames[j],
            (None, Some(j)) => frames[j].mul(&l.offset),
            (None, None) => l.offset,
        }
    }

    /// The joint whose frame link `k`'s frame is, exactly (offset the identity): the one test the scalar and
    /// batched checks both branch on.
    #[inline(always)]
    pub fn on_joint_frame(&self, k: usize) -> Option<usize> {
        self.links[k].on_frame
    }

    /// Adds an attached object (a box in the frame of link `parent`, e.g. the hand) as a new link, checked
    /// against obstacles and against the arm links except `parent` and links on the same joint.
    pub fn attach_box(&mut self, name: &str, parent: &str, pose_in_parent: &Iso, half: [f64; 3]) -> Option<usize> {
        let pk = self.links.iter().position(|l| l.name == parent)?;
        let parent_link = self.links[pk].clone();
        let half = Vec3A::new(half[0] as f32, half[1] as f32, half[2] as f32);
        let xf = Xf::from_iso(pose_in_parent);
        let first = self.spheres.len();
        // Small cells: the cover then protrudes only about a centimetre beyond the box's faces.
        let cell = (2.0 * half.min_element()).clamp(0.015, 0.025);
        cover_box(&Xf::IDENTITY, half, cell, &mut self.spheres);
        let (bc, br) = bound(&self.spheres[first..]);
        let idx = self.links.len();
        let offset = parent_link.offset.mul(&xf);
        self.links.push(LinkGeometry {
            name: name.to_string(),
            joint: parent_link.joint,
            offset,
            on_frame: frame_joint(parent_link.joint, &offset),
            first,
            count: self.spheres.len() - first,
            bound_c: bc,
            bound_r: br,
            bound_carried: bc,
            attached: true,
            slide: None,
        });
        self.primitives.push(vec![Primitive::Box { pose: Xf::IDENTITY, half }]);
        self.carry();
        self.lever_arms = self.compute_lever_arms();
        // The attached object may touch the hand and fingers (same joint frame): skip those and the links of
        // the two previous joints (the wrist), check every other link.
        for (k, l) in self.links.iter().enumerate().take(idx) {
            let near = match (l.joint, parent_link.joint) {
                (Some(a), Some(b)) => a + 1 >= b,
                (None, None) => true,
                _ => false,
            };
            if !near {
                self.self_pairs.push((k as u16, idx as u16));
            }
        }
        Some(idx)
    }

    /// Removes every attached object.
    pub fn detach_all(&mut self) {
        while let Some(l) = self.links.last() {
            if !l.attached {
                break;
            }
            let l = self.links.pop().expect("non-empty");
            self.primitives.pop();
            self.spheres.truncate(l.first);
            let k = self.links.len() as u16;
            self.self_pairs.retain(|(a, b)| *a != k && *b != k);
        }
        self.carry();
        self.lever_arms = self.compute_lever_arms();
    }

    /// Whether two links' spheres overlap at the given joint frames.
    pub fn links_overlap(&self, a: usize, b: usize, frames: &[Xf]) -> bool {
        let (fa, fb) = (self.link_frame(a, frames), self.link_frame(b, frames));
        let (la, lb) = (&self.links[a], &self.links[b]);
        let (ca, cb) = (fa.apply(la.bound_c), fb.apply(lb.bound_c));
        let rr = la.bound_r + lb.bound_r;
        if (ca - cb).length_squared() > rr * rr {
            return false;
        }
        for sa in &self.spheres[la.first..la.first + la.count] {
            let pa = fa.apply(sa.c);
            for sb in &self.spheres[lb.first..lb.first + lb.count] {
                let pb = fb.apply(sb.c);
                let r = sa.r + sb.r;
                if (pa - pb).length_squared() <= r * r {
                    return true;
                }
            }
        }
        false
    }

    /// MoveIt-style allowed collision matrix: adjacent links, links on the same joint frame, pairs that collide
    /// in at least 95 % of 2000 seeded random configurations ("always"), and links at most two joints apart
    /// that collide in at least 10 % of them are not checked. The last rule removes artefacts of the padded
    /// capsule model around shared joints (link1 against link3 at the shoulder: MoveIt's Panda SRDF marks that
    /// pair "Never"), not real collisions.
    fn compute_self_pairs(&self) -> Vec<(u16, u16)> {
        let n = self.links.len();
        let mut rng = ChaCha8Rng::seed_from_u64(0x5e1f);
        let samples = 2000;
        let mut hits = vec![0u32; n * n];
        let mut frames = vec![Xf::IDENTITY; self.dof()];
        let mut q = vec![0f32; self.dof()];
        for _ in 0..samples {
            for (j, (lo, hi)) in self.limits.iter().enumerate() {
                q[j] = rng.random_range(*lo as f32..=*hi as f32);
            }
            self.joint_frames(&q, &mut frames);
            for a in 0..n {
                for b in a + 1..n {
                    if self.links_overlap(a, b, &frames) {
                        hits[a * n + b] += 1;
                    }
                }
            }
        }
        let mut pairs = Vec::new();
        for a in 0..n {
            for b in a + 1..n {
                // Joint distance: root-fixed links count as joint -1.
                let ja = self.links[a].joint.map_or(-1, |j| j as i64);
                let jb = self.links[b].joint.map_or(-1, |j| j as i64);
                let apart = ja.abs_diff(jb);
                let rate = hits[a * n + b] as f64 / samples as f64;
                let adjacent = apart <= 1;
                let always = rate >= 0.95;
                let artefact = apart <= 2 && rate >= 0.10;
                if !adjacent && !always && !artefact {
                    pairs.push((a as u16, b as u16));
                }
            }
        }
        pairs
    }
}

#[cfg(test)]
impl RobotGeometry {
    /// For tests of motion bounds: six surface points of each of link `k`'s spheres (grown by `margin`, fixed in
    /// the link) at `q`, in the frame of link `seen_from` (None: the root).
    pub(crate) fn surface_points(&self, margin: f32, q: &[f64], k: usize, seen_from: Option<usize>) -> Vec<Vec3A> {
        let axes = [Vec3A::X, Vec3A::NEG_X, Vec3A::Y, Vec3A::NEG_Y, Vec3A::Z, Vec3A::NEG_Z];
        let qf: Vec<f32> = q.iter().map(|v| *v as f32).collect();
        let mut frames = vec![Xf::IDENTITY; qf.len()];
        self.joint_frames(&qf, &mut frames);
        let mut f = self.link_frame(k, &frames);
        if let Some(o) = seen_from {
            f = self.link_frame(o, &frames).inverse().mul(&f);
        }
        let l = &self.links[k];
        self.spheres[l.first..l.first + l.count]
            .iter()
            .flat_map(|s| axes.iter().map(move |e| f.apply(s.c + *e * (s.r + margin))))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The kept joint-frame test is the comparison it stands for, for every link, and every sphere's and bound's
    /// carried centre, placed by its carrier frame, is where the link's own frame places it (exactly where the
    /// two frames are one): as built (with a chassis), after attaching an object on the hand and one exactly on
    /// a joint's frame, and after moving the fingers.
    #[test]
    fn kept_joint_frames_and_carried_centres_follow_the_offsets() {
        let model = RobotModel::load(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/franka_panda/panda.urdf")).unwrap();
        let chassis = Iso::from_xyz_rpy([0.0, 0.0, -0.2], [0.0; 3]);
        let mut g = RobotGeometry::new(&model, 0.04, Some((chassis, [0.6, 0.5, 0.3]))).unwrap();
        let check = |g: &RobotGeometry| {
            let mut on = 0;
            for (k, l) in g.links.iter().enumerate() {
                let expected = l.joint.filter(|_| l.offset == Xf::IDENTITY);
                assert_eq!(g.on_joint_frame(k), expected, "link {}", l.name);
                on += expected.is_some() as usize;
            }
            assert_eq!(g.carried.len(), g.spheres.len());
            let q: Vec<f32> = (0..g.dof()).map(|i| 0.3 + 0.4 * i as f32).collect();
            let mut frames = vec![Xf::IDENTITY; g.dof()];
            g.joint_frames(&q, &mut frames);
            for (k, l) in g.links.iter().enumerate() {
                let (own, carrier) = (g.link_frame(k, &frames), g.carrier(k, &frames, &Xf::IDENTITY));
                let pairs = g.spheres[l.first..l.first + l.count].iter().map(|s| s.c).zip(&g.carried[l.first..]);
                for (c, carried) in pairs.chain([(l.bound_c, &l.bound_carried)]) {
                    let (a, b) = (own.apply(c), carrier.apply(*carried));
                    if g.on_joint_frame(k).is_some() {
                        assert_eq!(c, *carried, "link {}", l.name);
                    }
                    assert!((a - b).length() < 1e-5, "link {}: {a} and {b}", l.name);
                }
            }
            assert!(on >= 7 && on < g.links.len(), "{on} of {} links on their joint's frame", g.links.len());
        };
        check(&g);
        let hand = g.links.iter().find(|l| l.name == "panda_hand").map(|l| l.name.clone()).unwrap();
        g.attach_box("box", &hand, &Iso::from_xyz_rpy([0.0, 0.0, 0.1], [0.0; 3]), [0.05, 0.05, 0.05]).unwrap();
        let link3 = g.links.iter().find(|l| l.name == "panda_link3").map(|l| l.name.clone()).unwrap();
        g.attach_box("on link3", &link3, &Iso::IDENTITY, [0.02, 0.02, 0.02]).unwrap();
        assert!(g.on_joint_frame(g.links.len() - 1).is_some(), "an object exactly on a joint frame is on it");
        check(&g);
        for opening in [0.0, 0.013, 0.04] {
            g.set_opening(opening);
            check(&g);
        }
    }
}
