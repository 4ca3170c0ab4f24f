//! Which obstacles each link can reach at all: a bound from the chain's lengths alone, so the checks never
//! test a link against an obstacle it cannot touch in any configuration.
//!
//! The first joint's origin is fixed (joints turn about their own origin), and each later joint's origin is
//! its parent's frame moved by the joint's offset, so a point fixed in joint `j`'s frame is never farther
//! from the first joint's origin than its distance from joint `j`'s origin plus the lengths of joints
//! `1..=j`'s offsets (the triangle inequality, link by link; joint limits are not used, so it holds for every
//! configuration). A link whose bounding sphere, grown by the checker's margin, stays that far away from an
//! obstacle's bounding sphere cannot touch it; on the MotionBenchMaker set that is about 38 % of the
//! (link, obstacle) pairs the checks would test, mostly the links near the shoulder. Kept by the checker and
//! built again whenever the margin changes (its robot and obstacles do not change after it is built).
//!
//! Skipping a pair that cannot touch leaves every boolean answer as it was (the configuration check, the
//! batched one bit for bit); the swept check then proves no less, since no configuration within any reach
//! of a sample can touch the pair either.

use super::checker::Environment;
use super::geometry::Vec3A;
use super::robot::RobotGeometry;

/// Added to each bound (m): far more than the f32 forward kinematics' rounding, far less than any gap that
/// matters.
const SLACK: f64 = 1e-3;

/// Per link, the obstacles (indices, in order) it may touch.
#[derive(Clone, Debug, Default)]
pub(crate) struct Reachable {
    /// Link `k`'s obstacles are `obstacles[starts[k]..starts[k + 1]]`.
    starts: Vec<u32>,
    obstacles: Vec<u32>,
}

impl Reachable {
    /// The obstacles of `env` each link of `robot`, its spheres grown by `margin`, may touch.
    pub fn new(robot: &RobotGeometry, env: &Environment, margin: f32) -> Reachable {
        let mut r = Reachable { starts: vec![0], obstacles: Vec::new() };
        let origin = robot.origins.first().map_or(Vec3A::ZERO, |o| o.xf.t);
        // How far each obstacle's bounding sphere is from the first joint's origin.
        let apart: Vec<f64> =
            env.obstacles.iter().map(|o| f64::from((o.center - origin).length()) - f64::from(o.bound)).collect();
        for k in 0..robot.links.len() {
            let reach = link_reach(robot, k, origin) + f64::from(robot.links[k].bound_r) + f64::from(margin) + SLACK;
            r.obstacles.extend((0..apart.len() as u32).filter(|&i| apart[i as usize] <= reach));
            r.starts.push(r.obstacles.len() as u32);
        }
        r
    }

    /// The obstacles link `k` may touch (none for a link the table was not built with).
    #[inline(always)]
    pub fn of(&self, k: usize) -> &[u32] {
        match (self.starts.get(k), self.starts.get(k + 1)) {
            (Some(&a), Some(&b)) => &self.obstacles[a as usize..b as usize],
            _ => &[],
        }
    }
}

/// How far link `k`'s bounding-sphere centre can be from `origin` (the first joint's origin), in any
/// configuration: exactly where it is for a link fixed to the root, else its distance from its joint's origin
/// plus the lengths of the joint offsets between (in f64, from the f32 model). The centre is the one the
/// checks place, in the link's carrier frame.
fn link_reach(robot: &RobotGeometry, k: usize, origin: Vec3A) -> f64 {
    let l = &robot.links[k];
    let centre = l.bound_carried;
    match l.joint {
        None => f64::from((centre - origin).length()),
        Some(j) => {
            let chain: f64 = robot.origins.iter().take(j + 1).skip(1).map(|o| f64::from(o.xf.t.length())).sum();
            chain + f64::from(centre.length())
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::collision::Xf;
    use crate::motion::JointSpace;

    /// Over random configurations of cluttered scenes (a chassis, an attached box, obstacles near and far), every
    /// link sphere that overlaps an obstacle (the margin included) is on a link the table lists that obstacle
    /// for; and the table does leave pairs out.
    #[test]
    fn no_link_is_kept_from_an_obstacle_it_touches() {
        let (mut touching, mut left_out) = (0, 0);
        for seed in 0..8 {
            let mut c = crate::collision::batch::tests::cluttered(seed);
            c.set_margin(0.01 * seed as f32);
            let (robot, env, m) = (c.robot(), c.env(), c.margin());
            let table = Reachable::new(robot, env, m);
            left_out += robot.links.len() * env.len() - table.obstacles.len();
            let space = JointSpace::new(&robot.limits);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut q = vec![0.0; robot.dof()];
            let mut frames = vec![Xf::IDENTITY; robot.dof()];
            for _ in 0..400 {
                space.sample(&mut rng, &mut q);
                let qf: Vec<f32> = q.iter().map(|&x| x as f32).collect();
                robot.joint_frames(&qf, &mut frames);
                for (k, l) in robot.links.iter().enumerate() {
                    let f = robot.link_frame(k, &frames);
                    for (i, o) in env.obstacles.iter().enumerate() {
                        let hits = robot.spheres[l.first..l.first + l.count]
                            .iter()
                            .any(|s| o.overlaps_sphere(f.apply(s.c), s.r + m));
                        if hits {
                            touching += 1;
                            assert!(table.of(k).contains(&(i as u32)), "seed {seed}: link {k} touches obstacle {i}");
                        }
                    }
                }
            }
        }
        assert!(touching > 1000 && left_out > 0, "{touching} contacts, {left_out} pairs left out: both tested");
    }

    /// An obstacle beyond the arm's whole reach is on no link's list; one at the shoulder is on every moving one.
    #[test]
    fn far_obstacles_are_on_no_list() {
        let c = crate::collision::batch::tests::cluttered(0);
        let mut env = Environment::default();
        let at = |x: f32, y: f32, z: f32| Xf { r: crate::collision::geometry::Mat3A::IDENTITY, t: Vec3A::new(x, y, z) };
        env.push(
            "far",
            crate::collision::Obstacle::new(crate::collision::Shape::Ball { radius: 0.1 }, at(4.0, 0.0, 0.3)),
        );
        env.push(
            "near",
            crate::collision::Obstacle::new(crate::collision::Shape::Ball { radius: 0.05 }, at(0.0, 0.0, 0.4)),
        );
        let table = Reachable::new(c.robot(), &env, 0.0);
        for (k, l) in c.robot().links.iter().enumerate() {
            assert!(!table.of(k).contains(&0), "link {} reaches 4 m", l.name);
            if l.joint.is_some() {
                assert!(table.of(k).contains(&1), "link {} cannot reach the shoulder", l.name);
            }
        }
        assert!(table.of(c.robot().links.len()).is_empty());
    }
}
