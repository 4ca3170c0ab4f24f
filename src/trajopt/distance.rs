//! Signed distances between the robot's collision primitives (URDF capsules, boxes, a held box) and the
//! obstacles, with their gradients in joint space, from parry3d contact queries: for the witness point `p` on
//! the robot and the contact normal `n` (pointing from the robot toward the obstacle), `d(q + dq) ~ d(q) -
//! n' J_p(q) dq`, where `J_p` is the positional Jacobian of `p` on its link. Pairs whose bounds are farther
//! apart than the query distance are skipped before parry is asked.

use parry3d::math::{Pose, Rotation, Vector};
use parry3d::query;
use parry3d::shape::{Ball, Capsule, Cuboid, Cylinder, SharedShape};

use crate::collision::robot::Primitive;
use crate::collision::{CollisionChecker, Shape, Vec3A, Xf};
use crate::math::{DVec3, Iso};
use crate::robot::chain::Chain;

/// One linearized distance at one configuration.
#[derive(Clone, Debug)]
pub struct Distance {
    /// Signed distance (m; negative when penetrating).
    pub dist: f64,
    /// d(dist)/dq.
    pub grad: Vec<f64>,
    /// Robot link, its primitive (index in the model) and the obstacle.
    pub link: usize,
    pub prim: usize,
    pub obstacle: usize,
}

struct RobotPrim {
    link: usize,
    joint: usize,
    shape: SharedShape,
    /// Pose of the shape in the link frame.
    local: Xf,
    /// Bounding radius about the shape's local origin.
    bound: f32,
}

/// The robot's and the environment's shapes, ready for distance queries.
pub struct DistanceModel {
    prims: Vec<RobotPrim>,
    obstacles: Vec<(SharedShape, Pose, Vec3A, f32)>,
}

fn pose_of(x: &Xf) -> Pose {
    Pose::from_parts(Vector::new(x.t.x, x.t.y, x.t.z), Rotation::from_mat3a(&x.r).normalize())
}

/// Rotation taking parry's y-axis cylinders to our z-axis ones.
fn y_to_z() -> Xf {
    Xf::from_iso(&Iso::from_xyz_rpy([0.0; 3], [std::f64::consts::FRAC_PI_2, 0.0, 0.0]))
}

impl DistanceModel {
    /// From a collision checker's robot (with anything attached) and environment.
    pub fn new(checker: &CollisionChecker) -> DistanceModel {
        let robot = &checker.robot();
        let mut prims = Vec::new();
        for (k, (l, ps)) in robot.links.iter().zip(&robot.primitives).enumerate() {
            let Some(joint) = l.joint else { continue };
            for p in ps {
                let (shape, local, bound) = match *p {
                    Primitive::Capsule { a, b, radius } => {
                        let c = (a + b) * 0.5;
                        let s = SharedShape::new(Capsule::new(
                            Vector::new(a.x - c.x, a.y - c.y, a.z - c.z),
                            Vector::new(b.x - c.x, b.y - c.y, b.z - c.z),
                            radius,
                        ));
                        (s, Xf { r: Xf::IDENTITY.r, t: c }, (b - a).length() * 0.5 + radius)
                    }
                    Primitive::Box { pose, half } => {
                        (SharedShape::new(Cuboid::new(Vector::new(half.x, half.y, half.z))), pose, half.length())
                    }
                    Primitive::Sphere { c, radius } => {
                        (SharedShape::new(Ball::new(radius)), Xf { r: Xf::IDENTITY.r, t: c }, radius)
                    }
                    Primitive::Cylinder { pose, radius, half_length } => (
                        SharedShape::new(Cylinder::new(half_length, radius)),
                        pose.mul(&y_to_z()),
                        (radius * radius + half_length * half_length).sqrt(),
                    ),
                };
                prims.push(RobotPrim { link: k, joint, shape, local, bound });
            }
        }
        let obstacles = checker
            .env()
            .obstacles
            .iter()
            .map(|o| {
                let (shape, pose) = match o.shape {
                    Shape::Box { half } => (SharedShape::new(Cuboid::new(Vector::new(half.x, half.y, half.z))), o.pose),
                    Shape::Cylinder { radius, half_length } => {
                        (SharedShape::new(Cylinder::new(half_length, radius)), o.pose.mul(&y_to_z()))
                    }
                    Shape::Ball { radius } => (SharedShape::new(Ball::new(radius)), o.pose),
                };
                (shape, pose_of(&pose), o.center, o.bound)
            })
            .collect();
        DistanceModel { prims, obstacles }
    }

    /// Every robot-obstacle distance below `within` at `q`, linearized. `frames` is scratch space.
    pub fn distances(&self, checker: &CollisionChecker, chain: &Chain, q: &[f64], within: f64) -> Vec<Distance> {
        let robot = &checker.robot();
        let qf: Vec<f32> = q.iter().map(|v| *v as f32).collect();
        let mut xf = vec![Xf::IDENTITY; qf.len()];
        robot.joint_frames(&qf, &mut xf);
        let mut frames = vec![Iso::IDENTITY; q.len()];
        chain.joint_frames(q, &mut frames);
        let mut jac = vec![[0.0f64; 3]; q.len()];
        let mut out = Vec::new();
        for (pi, p) in self.prims.iter().enumerate() {
            let world = robot.link_frame(p.link, &xf).mul(&p.local);
            let c = world.t;
            let pose = pose_of(&world);
            for (oi, (shape, opose, oc, ob)) in self.obstacles.iter().enumerate() {
                if (c - *oc).length() - p.bound - ob > within as f32 {
                    continue;
                }
                let Ok(Some(contact)) = query::contact(&pose, p.shape.as_ref(), opose, shape.as_ref(), within as f32)
                else {
                    continue;
                };
                let w = DVec3::new(contact.point1.x as f64, contact.point1.y as f64, contact.point1.z as f64);
                let n = DVec3::new(contact.normal1.x as f64, contact.normal1.y as f64, contact.normal1.z as f64);
                chain.point_jacobian(&frames, p.joint, w, &mut jac);
                let grad = jac.iter().map(|col| -(n.x * col[0] + n.y * col[1] + n.z * col[2])).collect();
                out.push(Distance { dist: contact.dist as f64, grad, link: p.link, prim: pi, obstacle: oi });
            }
        }
        out
    }

    /// The smallest signed distance at `q` (`within` if nothing is closer).
    pub fn min_distance(&self, checker: &CollisionChecker, chain: &Chain, q: &[f64], within: f64) -> f64 {
        self.distances(checker, chain, q, within).iter().map(|d| d.dist).fold(within, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::{Environment, Obstacle, RobotGeometry};
    use crate::robot::RobotModel;

    #[test]
    fn the_gradient_matches_finite_differences() {
        let model = RobotModel::load(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/franka_panda/panda.urdf")).unwrap();
        let geometry = RobotGeometry::new(&model, 0.04, None).unwrap();
        let mut env = Environment::default();
        let pose = Xf::from_iso(&Iso::from_translation(DVec3::new(0.45, 0.1, 0.5)));
        env.push("box", Obstacle::new(Shape::Box { half: Vec3A::new(0.1, 0.1, 0.1) }, pose));
        let checker = CollisionChecker::new(geometry, env, 0.0);
        let dm = DistanceModel::new(&checker);
        let q = [0.0, 0.3, 0.0, -1.8, 0.0, 2.0, 0.785];
        let ds = dm.distances(&checker, &model.chain, &q, 0.5);
        assert!(!ds.is_empty());
        let h = 1e-4;
        for d in ds.iter().filter(|d| d.dist > 0.01) {
            for j in 0..7 {
                let mut qp = q;
                qp[j] += h;
                let after = dm.distances(&checker, &model.chain, &qp, 0.5);
                let same = after.iter().find(|a| a.prim == d.prim && a.obstacle == d.obstacle).unwrap();
                let fd = (same.dist - d.dist) / h;
                assert!(
                    (fd - d.grad[j]).abs() < 0.02 + 0.05 * fd.abs(),
                    "link {} joint {j}: {fd} vs {}",
                    d.link,
                    d.grad[j]
                );
            }
        }
    }
}
