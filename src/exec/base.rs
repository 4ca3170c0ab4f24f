//! The mobile base: its footprint in the plane (the chassis and the tucked arm above it), collision checking
//! of that footprint against the scene's fixtures projected to the floor, the choice of a parking pose from
//! which the task's manipulation poses are reachable, and a collision-free path there, planned in (x, y, yaw)
//! with the same RRT-Connect the arm uses.

use rand_chacha::ChaCha8Rng;

use crate::math::{DVec3, Iso, wrap_angle};
use crate::motion::{Budget, JointSpace, MotionValidator, Path, PlannerKind, Query, ValidityChecker, simplify};
use crate::scene::Scene;

use super::world::world_aabb;

/// An axis-aligned rectangle in the plane.
#[derive(Clone, Copy, Debug)]
pub struct Rect {
    pub min: [f64; 2],
    pub max: [f64; 2],
}

/// The chassis outline, its top height, and the arm's spheres (centre in the base frame, radius).
pub type ChassisDetail = (Rect, f64, Vec<(DVec3, f64)>);

/// The base footprint in the plane: a rectangle in the base frame, against obstacle rectangles.
#[derive(Clone, Debug)]
pub struct BaseChecker {
    /// Footprint corners' extent in the base frame (x forward).
    pub footprint: Rect,
    pub obstacles: Vec<(String, Rect)>,
    /// The obstacles' heights (lowest, highest), in the same order.
    pub heights: Vec<(f64, f64)>,
    /// With [`BaseChecker::with_spheres`]: the chassis (its outline and top) and the arm's spheres (centre
    /// in the base frame, radius) are checked one by one, in 3D, wherever the whole outline meets something.
    pub detail: Option<ChassisDetail>,
    /// The floor's fixtures (top within 1 cm of z = 0): a parking pose must stand on them.
    pub floors: Vec<Rect>,
    pub margin: f64,
}

impl BaseChecker {
    /// Fixtures, drawers (at `drawer_opening`) and objects that reach into the height the robot occupies
    /// become rectangles; `footprint` is the robot's outline in its base frame.
    pub fn new(
        scene: &Scene,
        footprint: Rect,
        top: f64,
        drawer_opening: impl Fn(&str) -> f64,
        object_pose: impl Fn(&str) -> Option<Iso>,
        margin: f64,
    ) -> BaseChecker {
        let prims = scene.world_primitives(drawer_opening, object_pose);
        let mut obstacles = Vec::new();
        let mut heights = Vec::new();
        let mut floors = Vec::new();
        for (name, shape, pose) in prims {
            let (lo, hi) = world_aabb(&shape, &pose);
            if hi.z <= 0.01 {
                if hi.z >= -0.01 {
                    floors.push(Rect { min: [lo.x, lo.y], max: [hi.x, hi.y] });
                }
                continue;
            }
            if lo.z >= top {
                continue; // above the robot
            }
            obstacles.push((name, Rect { min: [lo.x, lo.y], max: [hi.x, hi.y] }));
            heights.push((lo.z, hi.z));
        }
        BaseChecker { footprint, obstacles, heights, detail: None, floors, margin }
    }

    /// Checks the chassis and each of the arm's (and a carried box's) spheres in 3D where the outline meets
    /// an obstacle: an arm folded over a counter's top does not collide with the counter below it.
    pub fn with_spheres(mut self, scene: &Scene, spheres: Vec<(DVec3, f64)>) -> BaseChecker {
        let b = &scene.spec.robot.base;
        let chassis =
            Rect { min: [-b.chassis[0] / 2.0, -b.chassis[1] / 2.0], max: [b.chassis[0] / 2.0, b.chassis[1] / 2.0] };
        self.detail = Some((chassis, b.clearance + b.chassis[2], spheres));
        self
    }

    /// Whether the base's centre at (x, y) stands on the floor (anywhere, when the scene has no floor).
    pub fn on_floor(&self, x: f64, y: f64) -> bool {
        self.floors.is_empty()
            || self.floors.iter().any(|r| x >= r.min[0] && x <= r.max[0] && y >= r.min[1] && y <= r.max[1])
    }

    /// Whether the footprint at (x, y, yaw) overlaps an obstacle (separating axis test, rectangles inflated by
    /// the margin).
    pub fn collides(&self, x: f64, y: f64, yaw: f64) -> Option<&str> {
        let m = self.margin;
        let (c, s) = (yaw.cos(), yaw.sin());
        let outline = Placed::new(&self.footprint, x, y, c, s);
        let chassis = self.detail.as_ref().map(|(r, _, _)| Placed::new(r, x, y, c, s));
        for ((name, r), (zlo, zhi)) in self.obstacles.iter().zip(&self.heights) {
            if !outline.overlaps(r, m) {
                continue;
            }
            let (Some((_, top, spheres)), Some(chassis)) = (&self.detail, &chassis) else { return Some(name) };
            if *zlo < *top && chassis.overlaps(r, m) {
                return Some(name);
            }
            let hit = spheres.iter().any(|(p, rad)| {
                let w = [x + c * p.x - s * p.y, y + s * p.x + c * p.y];
                let dx = (r.min[0] - m - w[0]).max(0.0).max(w[0] - r.max[0] - m);
                let dy = (r.min[1] - m - w[1]).max(0.0).max(w[1] - r.max[1] - m);
                let dz = (zlo - m - p.z).max(0.0).max(p.z - zhi - m);
                dx * dx + dy * dy + dz * dz < rad * rad
            });
            if hit {
                return Some(name);
            }
        }
        None
    }
}

/// A rectangle of the base frame placed at a base pose: its corners in the world, and its own axes with the
/// rectangle's extent along each (for the separating axis test).
struct Placed {
    corners: [[f64; 2]; 4],
    axes: [([f64; 2], f64, f64, f64); 2],
}

impl Placed {
    fn new(f: &Rect, x: f64, y: f64, c: f64, s: f64) -> Placed {
        let corners = [[f.min[0], f.min[1]], [f.max[0], f.min[1]], [f.max[0], f.max[1]], [f.min[0], f.max[1]]]
            .map(|p| [x + c * p[0] - s * p[1], y + s * p[0] + c * p[1]]);
        let axis = |ax: [f64; 2], lo: f64, hi: f64| (ax, ax[0] * x + ax[1] * y, lo, hi);
        Placed { corners, axes: [axis([c, s], f.min[0], f.max[0]), axis([-s, c], f.min[1], f.max[1])] }
    }

    /// Whether it overlaps an axis-aligned world rectangle grown by `m`.
    fn overlaps(&self, r: &Rect, m: f64) -> bool {
        let (rmin, rmax) = ([r.min[0] - m, r.min[1] - m], [r.max[0] + m, r.max[1] + m]);
        let k = &self.corners;
        if (0..2).any(|d| k.iter().all(|p| p[d] < rmin[d]) || k.iter().all(|p| p[d] > rmax[d])) {
            return false;
        }
        let rc = [[rmin[0], rmin[1]], [rmax[0], rmin[1]], [rmax[0], rmax[1]], [rmin[0], rmax[1]]];
        self.axes.iter().all(|(ax, o, lo, hi)| {
            let proj = rc.map(|p| ax[0] * p[0] + ax[1] * p[1] - o);
            !(proj.iter().all(|v| v < lo) || proj.iter().all(|v| v > hi))
        })
    }
}

impl ValidityChecker for BaseChecker {
    fn is_valid(&self, q: &[f64]) -> bool {
        self.collides(q[0], q[1], q[2]).is_none()
    }
}

/// A box carried in the hand: its name, pose in the hand frame and full size.
pub type Carried<'a> = (&'a str, Iso, [f64; 3]);

/// The robot's outline in the base frame: the chassis and the arm's collision spheres at `q` (with the box
/// it carries), and the highest point of the arm. `robot` is the run's collision model; its chassis link is
/// left out (the chassis rectangle stands for it).
pub fn footprint(
    scene: &Scene,
    robot: &crate::collision::RobotGeometry,
    q: &[f64],
    carried: Option<Carried<'_>>,
) -> (Rect, f64) {
    let (r, top, _) = footprint_spheres(scene, robot, q, carried);
    (r, top)
}

/// [`footprint`], and the spheres it is made of (centre in the base frame, radius).
pub fn footprint_spheres(
    scene: &Scene,
    robot: &crate::collision::RobotGeometry,
    q: &[f64],
    carried: Option<Carried<'_>>,
) -> (Rect, f64, Vec<(DVec3, f64)>) {
    let mut spheres = Vec::new();
    let b = &scene.spec.robot.base;
    let (mut min, mut max) = ([-b.chassis[0] / 2.0, -b.chassis[1] / 2.0], [b.chassis[0] / 2.0, b.chassis[1] / 2.0]);
    let mut top = b.clearance + b.chassis[2];
    let mut g = robot.clone();
    if let Some((name, rel, size)) = carried {
        g.attach_box(name, crate::robot::HAND_LINK, &rel, [size[0] / 2.0, size[1] / 2.0, size[2] / 2.0]);
    }
    let c = crate::collision::CollisionChecker::new(g, crate::collision::Environment::default(), 0.0);
    for (link, p, r) in c.spheres_at(q) {
        if link == crate::robot::base::BASE_LINK {
            continue;
        }
        let (x, y, z) = (p.x as f64 + b.mount[0], p.y as f64 + b.mount[1], p.z as f64 + b.mount[2]);
        let r = r as f64;
        min = [min[0].min(x - r), min[1].min(y - r)];
        max = [max[0].max(x + r), max[1].max(y + r)];
        top = top.max(z + r);
        spheres.push((DVec3::new(x, y, z), r));
    }
    (Rect { min, max }, top, spheres)
}

/// Candidate parking poses, best first: free footprints with the shoulder as close as possible to `ideal`
/// metres from the farthest interaction point (0: as close as possible to every point), facing the points'
/// centroid.
pub fn parking_candidates(
    checker: &BaseChecker,
    mount: [f64; 3],
    targets: &[DVec3],
    bounds: Rect,
    step: f64,
    ideal: f64,
) -> Vec<[f64; 3]> {
    if targets.is_empty() {
        return Vec::new();
    }
    let centroid = targets.iter().fold(DVec3::ZERO, |a, p| a + *p) / targets.len() as f64;
    let mut out: Vec<([f64; 3], f64)> = Vec::new();
    // At most 160 x 160 grid points, however large the bounds.
    let step = step.max((bounds.max[0] - bounds.min[0]).max(bounds.max[1] - bounds.min[1]) / 160.0);
    let nx = ((bounds.max[0] - bounds.min[0]) / step).ceil().clamp(0.0, 160.0) as usize;
    let ny = ((bounds.max[1] - bounds.min[1]) / step).ceil().clamp(0.0, 160.0) as usize;
    for i in 0..=nx {
        for j in 0..=ny {
            let x = bounds.min[0] + i as f64 * step;
            let y = bounds.min[1] + j as f64 * step;
            if !checker.on_floor(x, y) {
                continue;
            }
            let facing = (centroid.y - y).atan2(centroid.x - x);
            for dyaw in [0.0, 0.25, -0.25, 0.5, -0.5] {
                let yaw = facing + dyaw;
                if checker.collides(x, y, yaw).is_some() {
                    continue;
                }
                let root = DVec3::new(
                    x + yaw.cos() * mount[0] - yaw.sin() * mount[1],
                    y + yaw.sin() * mount[0] + yaw.cos() * mount[1],
                    mount[2],
                );
                let shoulder = root + DVec3::new(0.0, 0.0, 0.333);
                let worst = targets.iter().map(|p| (*p - shoulder).length()).fold(0.0, f64::max);
                out.push(([x, y, yaw], (worst - ideal).abs() + 0.05 * dyaw.abs()));
            }
        }
    }
    out.sort_by(|a, b| a.1.total_cmp(&b.1));
    out.into_iter().map(|(p, _)| p).collect()
}

/// A collision-free base path from `start` to `goal` (yaw unwrapped to the nearest turn).
pub fn plan_path(
    checker: &BaseChecker,
    bounds: Rect,
    start: [f64; 3],
    goal: [f64; 3],
    rng: &mut ChaCha8Rng,
    cancel: &std::sync::atomic::AtomicBool,
) -> Option<Path> {
    let goal = [goal[0], goal[1], start[2] + wrap_angle(goal[2] - start[2])];
    let space = JointSpace::new(&[
        (bounds.min[0], bounds.max[0]),
        (bounds.min[1], bounds.max[1]),
        (start[2] - std::f64::consts::PI, start[2] + std::f64::consts::PI),
    ]);
    let motion = MotionValidator::new(checker, 0.01);
    let goals = vec![goal.to_vec()];
    let q = Query {
        start: &start,
        goals: &goals,
        budget: Budget { max_iterations: 20_000, ..Default::default() },
        record_tree: false,
        cancel: Some(cancel),
    };
    let mut planner = PlannerKind::RrtConnect.build(&space);
    let (path, _) = planner.solve(&space, &motion, &q, rng).ok()?;
    let (path, _) = simplify::simplify(&path, &motion, rng, None);
    Some(path)
}

/// The base's world pose as an isometry.
pub fn base_iso(p: [f64; 3]) -> Iso {
    Iso::new(DVec3::new(p[0], p[1], 0.0), crate::math::DQuat::from_rotation_z(p[2]))
}
