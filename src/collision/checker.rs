//! The configuration and motion checks the planners call: the robot model against an [`Environment`] of
//! obstacles and against itself. A configuration check runs f32 forward kinematics, tests each link's bounding
//! sphere against each obstacle it can reach at all (`collision::reach`; exact sphere-primitive tests double as
//! the broad phase), tests a link's own spheres only where its bound overlaps, checks self-collision pairs the
//! same way, and stops at the first contact. Checks are counted.

use std::cell::Cell;

use super::geometry::{Obstacle, Vec3A, Xf};
use super::reach::Reachable;
use super::robot::{LinkSpheres, RobotGeometry};

/// Obstacles in the robot's root frame.
#[derive(Clone, Debug, Default)]
pub struct Environment {
    pub obstacles: Vec<Obstacle>,
    pub names: Vec<String>,
}

impl Environment {
    pub fn push(&mut self, name: impl Into<String>, o: Obstacle) {
        self.obstacles.push(o);
        self.names.push(name.into());
    }

    pub fn len(&self) -> usize {
        self.obstacles.len()
    }

    pub fn is_empty(&self) -> bool {
        self.obstacles.is_empty()
    }
}

/// Counters of the checks done.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CheckCounts {
    /// Configurations checked.
    pub configurations: u64,
    /// Sphere-versus-primitive and sphere-versus-sphere tests.
    pub primitive_tests: u64,
}

/// A collision checker for one environment.
#[derive(Clone, Debug)]
pub struct CollisionChecker {
    pub(super) robot: RobotGeometry,
    pub(super) env: Environment,
    /// Added to every robot sphere (m).
    pub(super) margin: f32,
    /// The obstacles each link can reach at all, for the robot, obstacles and margin above (which change
    /// only through [`CollisionChecker::set_margin`]).
    pub(super) reachable: Reachable,
    /// Also check self-collision.
    pub self_collision: bool,
    configurations: Cell<u64>,
    tests: Cell<u64>,
    /// The lane type the batched checks run on.
    pub(crate) simd: Simd,
    /// The batched check's frames and centres, reused across calls (one per lane type).
    pub(crate) lanes: std::cell::RefCell<super::batch::LaneScratch>,
    #[cfg(target_arch = "x86_64")]
    pub(crate) lanes_avx: std::cell::RefCell<super::batch::LaneScratch<super::avx::Avx>>,
    #[cfg(target_arch = "x86_64")]
    pub(crate) lanes_avx512: std::cell::RefCell<super::batch::LaneScratch<super::avx512::Avx512>>,
    scalar: std::cell::RefCell<Scratch>,
}

/// The instructions the batched checks run on. All give the same bits; only the speed differs. (Named on
/// command lines as `build`, `avx` and `avx512`.)
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Simd {
    /// `wide::f32x8` as the build's target features compile it (two SSE halves on baseline x86-64), eight
    /// configurations at a time.
    Build,
    /// 256-bit AVX, compiled in besides and chosen at run time (x86-64 only), with POPCNT for the lane counts
    /// (every AVX CPU has it; baseline x86-64 counts bits in a dozen instructions), eight at a time.
    Avx,
    /// The AVX lanes for batches of up to eight, and sixteen lanes of AVX-512 (F and DQ) for larger ones
    /// (x86-64 only, chosen at run time). A half-full batch of sixteen costs more than a full one of eight
    /// (measured: about 1.5 times), so small batches stay on eight lanes.
    Avx512,
}

impl Simd {
    /// The widest of these the CPU has, where the build does not already use AVX; otherwise what the build has.
    pub fn detect() -> Simd {
        #[cfg(target_arch = "x86_64")]
        if !cfg!(target_feature = "avx") {
            if Simd::Avx512.available() {
                return Simd::Avx512;
            }
            if Simd::Avx.available() {
                return Simd::Avx;
            }
        }
        Simd::Build
    }

    /// Whether this CPU can run `self`.
    pub fn available(self) -> bool {
        match self {
            Simd::Build => true,
            #[cfg(target_arch = "x86_64")]
            Simd::Avx => std::arch::is_x86_feature_detected!("avx") && std::arch::is_x86_feature_detected!("popcnt"),
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => {
                Simd::Avx.available()
                    && std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512dq")
            }
            #[cfg(not(target_arch = "x86_64"))]
            Simd::Avx | Simd::Avx512 => false,
        }
    }
}

/// The scalar check's frames and centres, kept between calls.
#[derive(Clone, Debug, Default)]
struct Scratch {
    frames: Vec<Xf>,
    centers: Vec<Vec3A>,
    /// Every sphere's centre (root frame), by link as first needed ([`LinkSpheres`]).
    spheres: Vec<Vec3A>,
}

/// The smallest gap between spheres (centres `at`, radii those of link `k`) and a ball of radius `r` at `c`.
fn spheres_to_bound(robot: &RobotGeometry, k: usize, at: &[Vec3A], c: Vec3A, r: f32) -> f32 {
    let l = &robot.links[k];
    let mut gap = f32::INFINITY;
    for (s, p) in robot.spheres[l.first..l.first + l.count].iter().zip(at) {
        gap = gap.min((*p - c).length() - s.r - r);
    }
    gap
}

/// Clearances at one configuration, written by [`CollisionChecker::link_clearances`]; sized to the robot, so
/// a motion validator can keep them for the configurations it sees again (tree nodes, path waypoints).
#[derive(Clone, Debug, Default)]
pub struct Clearances {
    /// Links described.
    pub links: usize,
    /// Joints (the stride of `lever`).
    pub dof: usize,
    /// Whether every clearance is positive (`false`: a possible contact; `clear` and `pairs` incomplete).
    pub free: bool,
    /// Per link: a distance it may move without touching an obstacle.
    pub clear: Vec<f32>,
    /// Per link and joint (`lever[k * dof + i]`): a bound on the distance from joint `i`'s axis to link `k`.
    pub lever: Vec<f32>,
    /// Link `k` is moved by joints `0..moved_by[k]`.
    pub moved_by: Vec<u8>,
    /// The self-collision pairs that could close within the links' clearances.
    pub pairs: Vec<ClosePair>,
    /// Per link: its bounding sphere's centre and radius (margin included), for velocity bounds.
    pub centers: Vec<Vec3A>,
    pub radii: Vec<f32>,
    /// Per joint: its axis of positive rotation (unit) and origin.
    pub axes: Vec<(Vec3A, Vec3A)>,
}

impl Clearances {
    /// The smallest clearance of a moving link and the smallest close pair's gap (m).
    pub fn closest(&self) -> f64 {
        self.pairs.iter().map(|p| p.gap as f64).fold(self.links_clearance(), f64::min)
    }

    /// The smallest clearance of a moving link from the obstacles (m).
    pub fn links_clearance(&self) -> f64 {
        (0..self.links).filter(|&k| self.moved_by[k] > 0).map(|k| self.clear[k]).fold(f32::INFINITY, f32::min) as f64
    }

    /// Sized for `links` links and `dof` joints (once per robot; refilled in place), every clearance `cap`,
    /// no close pairs, the lever arms 0.
    pub(crate) fn reset(&mut self, links: usize, dof: usize, cap: f32) {
        self.links = links;
        self.dof = dof;
        self.pairs.clear();
        self.clear.resize(links, cap);
        self.clear.fill(cap);
        self.lever.resize(links * dof, 0.0);
        self.lever.fill(0.0);
        self.moved_by.resize(links, 0);
        self.centers.resize(links, Vec3A::ZERO);
        self.radii.resize(links, 0.0);
        self.axes.resize(dof, (Vec3A::ZERO, Vec3A::ZERO));
    }

    /// Link `k`'s lever arms, one per joint.
    #[inline]
    pub fn lever(&self, k: usize) -> &[f32] {
        &self.lever[k * self.dof..(k + 1) * self.dof]
    }
}

/// A self-collision pair closer than the sum of its links' clearances.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosePair {
    /// Index into the robot's self-collision pairs.
    pub index: u16,
    pub a: u16,
    pub b: u16,
    /// A lower bound on the gap between the two links (m).
    pub gap: f32,
}

/// Why a configuration is in collision (for messages).
#[derive(Clone, Debug, PartialEq)]
pub enum Contact {
    Obstacle { link: String, obstacle: String },
    SelfCollision { a: String, b: String },
}

impl std::fmt::Display for Contact {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Contact::Obstacle { link, obstacle } => write!(f, "{link} touches {obstacle}"),
            Contact::SelfCollision { a, b } => write!(f, "{a} touches {b} (self-collision)"),
        }
    }
}

/// Most arm joints the checker handles.
pub const MAX_DOF: usize = 16;
/// Most links (arm, base, attached objects) the checker handles.
pub const MAX_LINKS: usize = 32;

impl CollisionChecker {
    pub fn new(robot: RobotGeometry, env: Environment, margin: f32) -> Self {
        CollisionChecker {
            reachable: Reachable::new(&robot, &env, margin),
            robot,
            env,
            margin,
            self_collision: true,
            configurations: Cell::new(0),
            tests: Cell::new(0),
            simd: Simd::detect(),
            lanes: Default::default(),
            #[cfg(target_arch = "x86_64")]
            lanes_avx: Default::default(),
            #[cfg(target_arch = "x86_64")]
            lanes_avx512: Default::default(),
            scalar: Default::default(),
        }
    }

    /// The robot model checked.
    pub fn robot(&self) -> &RobotGeometry {
        &self.robot
    }

    /// The obstacles checked against.
    pub fn env(&self) -> &Environment {
        &self.env
    }

    /// What is added to every robot sphere (m).
    pub fn margin(&self) -> f32 {
        self.margin
    }

    /// Sets [`CollisionChecker::margin`].
    pub fn set_margin(&mut self, margin: f32) {
        if margin.to_bits() != self.margin.to_bits() {
            self.margin = margin;
            self.reachable = Reachable::new(&self.robot, &self.env, margin);
        }
    }

    pub fn counts(&self) -> CheckCounts {
        CheckCounts { configurations: self.configurations.get(), primitive_tests: self.tests.get() }
    }

    pub(crate) fn add_configurations(&self, n: u64) {
        self.configurations.set(self.configurations.get() + n);
    }

    pub(crate) fn add_tests(&self, n: u64) {
        self.tests.set(self.tests.get() + n);
    }

    /// The lane type the batched checks run on.
    pub fn simd(&self) -> Simd {
        self.simd
    }

    /// Runs the batched checks on `simd` (for comparisons: the answers are the same). Returns `false`, and
    /// keeps the current choice, where this CPU cannot run it.
    pub fn set_simd(&mut self, simd: Simd) -> bool {
        if !simd.available() {
            return false;
        }
        self.simd = simd;
        true
    }

    pub fn reset_counts(&self) {
        self.configurations.set(0);
        self.tests.set(0);
    }

    /// Whether configuration `q` (f64, in joint order) is collision-free.
    #[inline]
    pub fn is_free(&self, q: &[f64]) -> bool {
        let mut qf = [0f32; MAX_DOF];
        for (d, s) in qf.iter_mut().zip(q) {
            *d = *s as f32;
        }
        self.first_contact_f32(&qf[..q.len()], true).is_none()
    }

    /// The first contact found at `q`, if any (for messages and tests).
    pub fn contact(&self, q: &[f64]) -> Option<Contact> {
        let qf: Vec<f32> = q.iter().map(|v| *v as f32).collect();
        self.first_contact_f32(&qf, false)
    }

    fn first_contact_f32(&self, q: &[f32], fast: bool) -> Option<Contact> {
        self.configurations.set(self.configurations.get() + 1);
        let r = &self.robot;
        // Frames and centres live in the checker between calls (stack arrays would be filled on every call).
        let mut scratch = self.scalar.borrow_mut();
        let nl = r.links.len().min(MAX_LINKS);
        let Scratch { frames, centers, spheres } = &mut *scratch;
        let mut sp = LinkSpheres::new(spheres, r);
        frames.resize(q.len().min(MAX_DOF), Xf::IDENTITY);
        centers.resize(nl, Vec3A::ZERO);
        r.joint_frames(q, frames);
        let m = self.margin;
        let mut tests = 0u64;
        // Bounding-sphere centres once per link, by its carrier frame (the identity for a link on no joint), for
        // the obstacles and every pair the link is in; links visited distal first (they move most, so they hit
        // first).
        let root = Xf::IDENTITY;
        let (centers, links) = (&mut centers[..nl], &r.links[..nl]);
        for (k, (c, l)) in centers.iter_mut().zip(links).enumerate() {
            *c = r.carrier(k, frames, &root).apply(l.bound_carried);
        }
        for (k, (l, &bc)) in links.iter().zip(centers.iter()).enumerate().rev() {
            let f = r.carrier(k, frames, &root);
            if l.joint.is_none() && !l.attached {
                continue; // root-fixed links (link0, chassis) never move relative to the environment
            }
            let br = l.bound_r + m;
            for &oi in self.reachable.of(k) {
                let (oi, o) = (oi as usize, &self.env.obstacles[oi as usize]);
                tests += 1;
                // Bounding spheres first (no transform), then the exact primitive.
                let reach = br + o.bound;
                if (bc - o.center).length_squared() > reach * reach || !o.overlaps_sphere(bc, br) {
                    continue;
                }
                let carried = &r.carried[l.first..l.first + l.count];
                for (s, &at) in r.spheres[l.first..l.first + l.count].iter().zip(carried) {
                    tests += 1;
                    // Transformed here, not cached: the first hit ends the check.
                    let (c, sr) = (f.apply(at), s.r + m);
                    let reach = sr + o.bound;
                    if (c - o.center).length_squared() <= reach * reach && o.overlaps_sphere(c, sr) {
                        self.tests.set(self.tests.get() + tests);
                        return Some(if fast {
                            Contact::Obstacle { link: String::new(), obstacle: String::new() }
                        } else {
                            Contact::Obstacle { link: l.name.clone(), obstacle: self.env.names[oi].clone() }
                        });
                    }
                }
            }
        }
        if self.self_collision {
            for (i, &(a, b)) in r.self_pairs.iter().enumerate() {
                let (a, b) = (a as usize, b as usize);
                let (la, lb) = (&r.links[a], &r.links[b]);
                let (ca, cb) = (centers[a], centers[b]);
                let rr = la.bound_r + lb.bound_r + 2.0 * m;
                tests += 1;
                if (ca - cb).length_squared() > rr * rr
                    || r.pair_tables.lower_bound(i, q, r.opening).is_some_and(|g| g > 2.0 * m)
                {
                    continue;
                }
                let (fa, fb) = (r.carrier(a, frames, &root), r.carrier(b, frames, &root));
                sp.link(r, a, |c| fa.apply(c));
                sp.link(r, b, |c| fb.apply(c));
                let (at_a, at_b) = (sp.of(r, a), sp.of(r, b));
                for (sa, &pa) in r.spheres[la.first..la.first + la.count].iter().zip(at_a) {
                    // Skip spheres of `a` that cannot reach `b`'s bound.
                    let ra = sa.r + lb.bound_r + 2.0 * m;
                    if (pa - cb).length_squared() > ra * ra {
                        continue;
                    }
                    for (sb, &pb) in r.spheres[lb.first..lb.first + lb.count].iter().zip(at_b) {
                        tests += 1;
                        let rs = sa.r + sb.r + 2.0 * m;
                        if (pa - pb).length_squared() <= rs * rs {
                            self.tests.set(self.tests.get() + tests);
                            return Some(if fast {
                                Contact::SelfCollision { a: String::new(), b: String::new() }
                            } else {
                                Contact::SelfCollision { a: la.name.clone(), b: lb.name.clone() }
                            });
                        }
                    }
                }
            }
        }
        self.tests.set(self.tests.get() + tests);
        None
    }

    /// Clearance lower bounds at `q`, for conservative advancement, into `out`: `clear[k]` is a distance link
    /// `k` may move without touching an obstacle, capped at `cap`; `pairs` holds the self-collision pairs
    /// closer than the sum of their links' clearances with a lower bound on their gap (pairs farther apart
    /// cannot close while each link moves less than its clearance); `lever[k * dof + i]` bounds the distance
    /// from joint `i`'s axis to any point of link `k` at `q` (0 if joint `i` does not move it), so link `k`
    /// starts moving at most at `sum_i |dq_i| * lever[k * dof + i]` for a joint change `dq` (the distances
    /// grow by at most the link's own motion, which the caller accounts for), and the joints
    /// `moved_by[k]..moved_by[l]` alone change the gap of a pair `(k, l)` with `moved_by[k] <= moved_by[l]`;
    /// the links' bounding spheres and the joint axes are there for velocity bounds. Returns whether every
    /// clearance is positive (`false`: a possible contact; the clearances are then incomplete, the lever arms
    /// complete).
    pub fn link_clearances(&self, q: &[f64], cap: f32, out: &mut Clearances) -> bool {
        self.configurations.set(self.configurations.get() + 1);
        let r = &self.robot;
        let mut qf = [0f32; MAX_DOF];
        for (d, s) in qf.iter_mut().zip(q) {
            *d = *s as f32;
        }
        let n = q.len().min(MAX_DOF);
        let nl = r.links.len().min(MAX_LINKS);
        let mut scratch = self.scalar.borrow_mut();
        let Scratch { frames, spheres, .. } = &mut *scratch;
        let mut sp = LinkSpheres::new(spheres, r);
        frames.resize(n, Xf::IDENTITY);
        r.joint_frames(&qf[..n], frames);
        let m = self.margin;
        out.reset(nl, n, cap);
        for (i, axis) in out.axes.iter_mut().enumerate() {
            *axis = (r.joint_axis(i, frames), frames[i].t);
        }
        let (clear, lever, centers) = (&mut out.clear[..nl], &mut out.lever[..nl * n], &mut out.centers[..nl]);
        // Spheres are placed by their links' carrier frames (the identity for links on no joint).
        let (root, frames) = (Xf::IDENTITY, &frames[..n]);
        for (k, (l, c)) in r.links.iter().zip(centers.iter_mut()).enumerate() {
            *c = r.carrier(k, frames, &root).apply(l.bound_carried);
            let moved_by = r.moved_by(k, n);
            out.moved_by[k] = moved_by as u8;
            for (arm, fi) in lever[k * n..k * n + moved_by].iter_mut().zip(frames) {
                // Distance from the bound's centre to joint i's axis (z of its frame), plus the bound.
                let v = *c - fi.t;
                let z = fi.r.z_axis;
                *arm = (v - z * v.dot(z)).length() + l.bound_r + m;
            }
            out.radii[k] = l.bound_r + m;
        }
        let mut tests = 0u64;
        let refine: f32 = 0.03;
        let mut free = true;
        'links: for (k, ((l, &center), clear_k)) in r.links.iter().zip(centers.iter()).zip(clear.iter_mut()).enumerate()
        {
            if l.joint.is_none() && !l.attached {
                continue;
            }
            for o in &self.env.obstacles {
                tests += 1;
                let best = *clear_k;
                // Bounding spheres at least `best` apart (squared, no root): nothing closer here.
                let reach = best + o.bound + l.bound_r + m;
                if (center - o.center).length_squared() >= reach * reach {
                    continue;
                }
                let d = o.distance(center) - l.bound_r - m;
                if d >= best {
                    continue;
                }
                if d > refine {
                    *clear_k = d;
                    continue;
                }
                for (s, c) in r.spheres[l.first..l.first + l.count]
                    .iter()
                    .zip(sp.link(r, k, |c| r.carrier(k, frames, &root).apply(c)))
                {
                    tests += 1;
                    let ds = o.distance(*c) - s.r - m;
                    if ds < *clear_k {
                        *clear_k = ds;
                        if ds <= 0.0 {
                            free = false;
                            break 'links;
                        }
                    }
                }
            }
        }
        let (clear, centers) = (&out.clear, &out.centers);
        if free && self.self_collision {
            'pairs: for (pi, &(a, b)) in r.self_pairs.iter().enumerate() {
                let (a, b) = (a as usize, b as usize);
                let (la, lb) = (&r.links[a], &r.links[b]);
                tests += 1;
                // While each link moves less than its clearance, a gap of at least their sum cannot close.
                let far = clear[a] + clear[b];
                let reach = far + la.bound_r + lb.bound_r + 2.0 * m;
                let d2 = (centers[a] - centers[b]).length_squared();
                if d2 >= reach * reach {
                    continue;
                }
                let mut best = d2.sqrt() - la.bound_r - lb.bound_r - 2.0 * m;
                if let Some(t) = r.pair_tables.lower_bound(pi, &qf[..n], r.opening) {
                    best = best.max(t - 2.0 * m);
                    if best >= far {
                        continue;
                    }
                }
                if best <= 2.0 * refine {
                    // Each link's spheres against the other's bound: both are lower bounds on the gap, so the
                    // larger is too, at a few square roots instead of every sphere pair.
                    sp.link(r, a, |c| r.carrier(a, frames, &root).apply(c));
                    sp.link(r, b, |c| r.carrier(b, frames, &root).apply(c));
                    let (at_a, at_b) = (sp.of(r, a), sp.of(r, b));
                    let ga = spheres_to_bound(r, a, at_a, centers[b], lb.bound_r + 2.0 * m);
                    let gb = spheres_to_bound(r, b, at_b, centers[a], la.bound_r + 2.0 * m);
                    best = best.max(ga.max(gb));
                    if best <= refine {
                        // Close: every sphere pair, squared before any square root.
                        best = far;
                        for (sa, &p) in r.spheres[la.first..la.first + la.count].iter().zip(at_a) {
                            for (sb, &o) in r.spheres[lb.first..lb.first + lb.count].iter().zip(at_b) {
                                tests += 1;
                                // ds < best  <=>  |p - o| < best + sa.r + sb.r + 2m
                                let reach = best + sa.r + sb.r + 2.0 * m;
                                let d2 = (p - o).length_squared();
                                if reach > 0.0 && d2 >= reach * reach {
                                    continue;
                                }
                                best = best.min(d2.sqrt() - sa.r - sb.r - 2.0 * m);
                            }
                        }
                    }
                    if best <= 0.0 {
                        free = false;
                        break 'pairs;
                    }
                }
                if best < far {
                    out.pairs.push(ClosePair { index: pi as u16, a: a as u16, b: b as u16, gap: best });
                }
            }
        }
        self.tests.set(self.tests.get() + tests);
        out.free = free;
        free
    }

    /// World (root-frame) positions of every sphere at `q`, with radii, in link order: for drawing and tests.
    pub fn spheres_at(&self, q: &[f64]) -> Vec<(String, Vec3A, f32)> {
        let qf: Vec<f32> = q.iter().map(|v| *v as f32).collect();
        let mut frames = vec![Xf::IDENTITY; qf.len()];
        self.robot.joint_frames(&qf, &mut frames);
        let mut out = Vec::new();
        for (k, l) in self.robot.links.iter().enumerate() {
            let f = self.robot.link_frame(k, &frames);
            for s in &self.robot.spheres[l.first..l.first + l.count] {
                out.push((l.name.clone(), f.apply(s.c), s.r + self.margin));
            }
        }
        out
    }
}
