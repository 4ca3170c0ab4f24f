//! The batched configuration check: up to eight configurations at once, one per SIMD lane
//! ([`super::lanes`]). Forward kinematics, the links' bounding spheres against each obstacle, their spheres
//! where a bound overlaps, and the self-collision pairs run for all lanes together; a test is skipped only when
//! no lane still needs it. Each lane repeats the scalar check's arithmetic ([`CollisionChecker::is_free`]), so
//! its answer is the scalar answer bit for bit (tested), and the batch is only faster. Hand-written (not a
//! general SIMD collision library) because that identity is what lets the planners mix the two freely.

use std::ops::{Add, Sub};

use wide::f32x8;

use super::checker::{CollisionChecker, MAX_DOF, MAX_LINKS};
use super::geometry::{Obstacle, Shape, Xf};
use super::lanes::{LANES, V3, X8, each_lane, le, not_gt, sin_cos};
use super::robot::{LinkSpheres, RobotGeometry};

/// What a batch computes, kept in the checker between batches (sized to the robot once).
#[derive(Clone, Debug, Default)]
pub struct LaneScratch {
    pub(super) frames: Vec<X8>,
    pub(super) links: Vec<X8>,
    pub(super) centers: Vec<V3>,
    pub(super) spheres: Vec<V3>,
}

/// [`Obstacle::overlaps_sphere`] in every lane.
#[inline(always)]
fn overlaps(o: &Obstacle, c: V3, r: f32x8) -> u32 {
    match o.shape {
        Shape::Ball { radius } => {
            let rr = r + f32x8::splat(radius);
            le(c.sub(V3::splat(o.center)).length_squared(), rr * rr)
        }
        Shape::Box { half } => {
            let p = X8::splat(&o.inv).apply(c);
            let d = p.abs().sub(V3::splat(half)).max(V3::ZERO);
            le(d.length_squared(), r * r)
        }
        Shape::Cylinder { radius, half_length } => {
            let p = X8::splat(&o.inv).apply(c);
            let rho = (p.x * p.x + p.y * p.y).sqrt();
            let dr = (rho - f32x8::splat(radius)).max(f32x8::ZERO);
            let dz = (p.z.abs() - f32x8::splat(half_length)).max(f32x8::ZERO);
            le(dr * dr + dz * dz, r * r)
        }
    }
}

impl RobotGeometry {
    /// [`RobotGeometry::joint_frames`] for eight configurations (`q[i]`: joint `i` in every lane).
    #[inline(always)]
    pub fn joint_frames_x8(&self, q: &[f32x8], frames: &mut [X8]) {
        let mut cur = X8::splat(&Xf::IDENTITY);
        for (i, (o, sign)) in self.origins.iter().enumerate() {
            let m = cur.mul_const(o);
            let (s, c) = sin_cos(f32x8::splat(*sign) * q[i]);
            let (x, y) = (m.cols[0], m.cols[1]);
            cur = X8 { cols: [x.scale(c).add(y.scale(s)), y.scale(c).sub(x.scale(s)), m.cols[2]], t: m.t };
            frames[i] = cur;
        }
    }

    /// [`RobotGeometry::link_frame`] in every lane.
    #[inline(always)]
    pub fn link_frame_x8(&self, k: usize, frames: &[X8]) -> X8 {
        let l = &self.links[k];
        match l.joint {
            Some(j) => frames[j].mul_const(&l.offset),
            None => X8::splat(&l.offset),
        }
    }
}

impl CollisionChecker {
    /// The checker's batch scratch, taken out of it (put back when done) and sized for `joints` joints.
    pub(super) fn lane_scratch(&self, joints: usize) -> LaneScratch {
        let r = &self.robot;
        let nl = r.links.len().min(MAX_LINKS);
        let mut s = std::mem::take(&mut *self.lanes.borrow_mut());
        s.frames.resize(joints, X8::splat(&Xf::IDENTITY));
        s.links.resize(nl, X8::splat(&Xf::IDENTITY));
        s.centers.resize(nl, V3::ZERO);
        s
    }
}

/// Up to eight configurations on lanes: lane `i` holds configuration `i`; the spare lanes repeat the first
/// and are never reported.
pub(super) struct Loaded {
    pub count: usize,
    /// Joints per configuration used (at most [`MAX_DOF`]).
    pub joints: usize,
    /// Per joint, its value in every lane.
    pub q8: [f32x8; MAX_DOF],
    /// The same values lane by lane (for the self-collision pairs' gap tables).
    pub by_lane: [[f32; MAX_DOF]; LANES],
}

impl Loaded {
    /// The first `limit` (at most eight) configurations of `qs` (`dof` values each), or `None` if there are
    /// none.
    pub fn new(dof: usize, qs: &[f64], limit: usize) -> Option<Loaded> {
        let count = qs.len().checked_div(dof).unwrap_or(0).min(LANES).min(limit);
        if count == 0 {
            return None;
        }
        let joints = dof.min(MAX_DOF);
        let mut by_lane = [[0f32; MAX_DOF]; LANES];
        for (lane, q) in by_lane.iter_mut().enumerate() {
            let i = lane.min(count - 1);
            for (v, x) in q.iter_mut().zip(&qs[i * dof..i * dof + joints]) {
                *v = *x as f32;
            }
        }
        let mut q8 = [f32x8::ZERO; MAX_DOF];
        for (j, v) in q8.iter_mut().enumerate().take(joints) {
            *v = f32x8::from_array(std::array::from_fn(|lane| by_lane[lane][j]));
        }
        Some(Loaded { count, joints, q8, by_lane })
    }

    /// The lanes holding configurations.
    pub fn live(&self) -> u32 {
        (1 << self.count) - 1
    }
}

impl CollisionChecker {
    /// Which of up to eight configurations are collision-free: `qs` holds them one after another, `dof`
    /// values each; bit `i` of the result is set when configuration `i` is free, exactly when
    /// [`CollisionChecker::is_free`] says so. Configurations past the eighth are not looked at.
    pub fn free_mask(&self, dof: usize, qs: &[f64]) -> u32 {
        self.free_mask_inflated(dof, qs, 0.0, None)
    }

    /// [`CollisionChecker::free_mask`] with the robot's spheres `inflate` metres larger against obstacles (on
    /// top of the checker's margin), and with self-collision pair `i` (in `robot.self_pairs`' order) needing
    /// `pair_gaps[i]` metres more gap than twice the margin (by default twice `inflate`). With `inflate` 0 and
    /// no pair gaps, exactly `free_mask`.
    pub fn free_mask_inflated(&self, dof: usize, qs: &[f64], inflate: f32, pair_gaps: Option<&[f32]>) -> u32 {
        let Some(loaded) = Loaded::new(dof, qs, LANES) else { return 0 };
        let live = loaded.live();
        let Loaded { count: n, joints: dof, q8, by_lane } = loaded;
        self.add_configurations(n as u64);
        let r = &self.robot;
        // Frames and centres live in the checker between calls: as stack arrays their 20 KB would be filled
        // on every call.
        let nl = r.links.len().min(MAX_LINKS);
        let mut scratch = self.lane_scratch(dof);
        let LaneScratch { frames, links: lf, centers, spheres } = &mut scratch;
        r.joint_frames_x8(&q8[..dof], frames);
        let m = self.margin + inflate;
        let m8 = f32x8::splat(m);
        // Each link's bounding-sphere centre, once for the obstacles and every pair it is in.
        for k in 0..nl {
            lf[k] = r.link_frame_x8(k, frames);
            centers[k] = lf[k].apply_const(r.links[k].bound_c);
        }
        let mut hit = 0u32;
        let mut tests = 0u64;
        let mut sc = LinkSpheres::new(spheres, r);
        'links: for k in (0..nl).rev() {
            let l = &r.links[k];
            if l.joint.is_none() && !l.attached {
                continue;
            }
            let bc = centers[k];
            let br = f32x8::splat(l.bound_r + m);
            for o in &self.env.obstacles {
                let open = live & !hit;
                if open == 0 {
                    break 'links;
                }
                tests += open.count_ones() as u64;
                let reach = br + f32x8::splat(o.bound);
                let near = not_gt(bc.sub(V3::splat(o.center)).length_squared(), reach * reach) & open;
                if near == 0 {
                    continue;
                }
                let mask = near & overlaps(o, bc, br);
                if mask == 0 {
                    continue;
                }
                sc.link(r, k, |c| lf[k].apply_const(c));
                for si in l.first..l.first + l.count {
                    let s = &r.spheres[si];
                    let c = sc.get(si);
                    let sr = f32x8::splat(s.r) + m8;
                    let reach = sr + f32x8::splat(o.bound);
                    let todo = mask & !hit;
                    tests += todo.count_ones() as u64;
                    let h = le(c.sub(V3::splat(o.center)).length_squared(), reach * reach) & todo;
                    if h != 0 {
                        hit |= h & overlaps(o, c, sr);
                        if mask & !hit == 0 {
                            break;
                        }
                    }
                }
            }
        }
        if self.self_collision {
            let (two_margins, default_gap) = (2.0 * self.margin, 2.0 * m);
            for (i, &(a, b)) in r.self_pairs.iter().enumerate() {
                let open = live & !hit;
                if open == 0 {
                    break;
                }
                let gap = match pair_gaps {
                    Some(g) => two_margins + g.get(i).copied().unwrap_or(f32::INFINITY),
                    None => default_gap,
                };
                let two_m = f32x8::splat(gap);
                let (a, b) = (a as usize, b as usize);
                let (la, lb) = (&r.links[a], &r.links[b]);
                let (ca, cb) = (centers[a], centers[b]);
                let rr = f32x8::splat(la.bound_r) + f32x8::splat(lb.bound_r) + two_m;
                tests += open.count_ones() as u64;
                let mut mask = not_gt(ca.sub(cb).length_squared(), rr * rr) & open;
                // The pair's gap table, lane by lane (a lookup on two joints).
                for lane in each_lane(mask) {
                    if r.pair_tables.lower_bound(i, &by_lane[lane][..dof], r.opening).is_some_and(|g| g > gap) {
                        mask &= !(1 << lane);
                    }
                }
                if mask == 0 {
                    continue;
                }
                let rb = f32x8::splat(lb.bound_r);
                sc.link(r, a, |c| lf[a].apply_const(c));
                sc.link(r, b, |c| lf[b].apply_const(c));
                for ia in la.first..la.first + la.count {
                    let sa = &r.spheres[ia];
                    let pa = sc.get(ia);
                    let ra = f32x8::splat(sa.r) + rb + two_m;
                    let ma = not_gt(pa.sub(cb).length_squared(), ra * ra) & mask & !hit;
                    if ma == 0 {
                        continue;
                    }
                    let sra = f32x8::splat(sa.r);
                    for ib in lb.first..lb.first + lb.count {
                        let sb = &r.spheres[ib];
                        let todo = ma & !hit;
                        if todo == 0 {
                            break;
                        }
                        tests += todo.count_ones() as u64;
                        let pb = sc.get(ib);
                        let rs = sra + f32x8::splat(sb.r) + two_m;
                        hit |= le(pa.sub(pb).length_squared(), rs * rs) & todo;
                    }
                }
            }
        }
        self.add_tests(tests);
        *self.lanes.borrow_mut() = scratch;
        live & !hit
    }
}

#[cfg(test)]
pub(super) mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::collision::geometry::Vec3A;
    use crate::collision::{Environment, Obstacle, Shape};
    use crate::motion::JointSpace;
    use crate::robot::RobotModel;

    /// The Panda with a chassis and a box in its hand among twelve random boxes, cylinders and balls.
    pub(in crate::collision) fn cluttered(seed: u64) -> CollisionChecker {
        let model = RobotModel::load(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/franka_panda/panda.urdf")).unwrap();
        let chassis = crate::math::Iso::from_xyz_rpy([0.0, 0.0, -0.2], [0.0, 0.0, 0.0]);
        let mut g = RobotGeometry::new(&model, 0.04, Some((chassis, [0.6, 0.5, 0.3]))).unwrap();
        let hand = g.links.iter().find(|l| l.name == "panda_hand").map(|l| l.name.clone()).unwrap();
        let grasp = crate::math::Iso::from_xyz_rpy([0.0, 0.0, 0.12], [0.0, 0.0, 0.3]);
        g.attach_box("box", &hand, &grasp, [0.08, 0.05, 0.1]);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut env = Environment::default();
        for i in 0..12 {
            let r = rng.random_range(-3.0..3.0f64);
            let pose = crate::math::Iso::from_xyz_rpy(
                [rng.random_range(-0.8..0.8), rng.random_range(-0.8..0.8), rng.random_range(-0.2..1.2)],
                [r, 0.5 * r, -r],
            );
            let xf = Xf::from_iso(&pose);
            let shape = match i % 3 {
                0 => Shape::Box {
                    half: Vec3A::new(
                        rng.random_range(0.02..0.3),
                        rng.random_range(0.02..0.3),
                        rng.random_range(0.01..0.2),
                    ),
                },
                1 => Shape::Cylinder { radius: rng.random_range(0.02..0.15), half_length: rng.random_range(0.05..0.4) },
                _ => Shape::Ball { radius: rng.random_range(0.02..0.2) },
            };
            env.push(format!("o{i}"), Obstacle::new(shape, xf));
        }
        CollisionChecker::new(g, env, 0.01)
    }

    /// Every lane's answer is the scalar check's, over random cluttered scenes, random configurations (free
    /// ones and colliding ones, with and without self-collision) and batches of every size, and the sphere
    /// centres the lanes compute are the scalar ones bit for bit.
    #[test]
    fn batches_answer_as_the_scalar_check_bit_for_bit() {
        let (mut free, mut blocked) = (0, 0);
        for seed in 0..12 {
            let mut c = cluttered(seed);
            c.self_collision = seed % 4 != 3;
            let space = JointSpace::new(&c.robot.limits);
            let dof = c.robot.dof();
            let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
            for round in 0..300 {
                let n = 1 + round % LANES;
                let mut qs = vec![0.0; n * dof];
                for q in qs.chunks_mut(dof) {
                    space.sample(&mut rng, q);
                }
                let mask = c.free_mask(dof, &qs);
                for (i, q) in qs.chunks(dof).enumerate() {
                    let scalar = c.is_free(q);
                    assert_eq!(mask >> i & 1 == 1, scalar, "seed {seed}, round {round}, lane {i}");
                    if scalar { free += 1 } else { blocked += 1 }
                }
                assert_eq!(mask >> n, 0, "a lane past the batch is reported");
            }
        }
        assert!(free > 2000 && blocked > 2000, "{free} free, {blocked} blocked: both kinds tested");
    }

    #[test]
    fn batched_forward_kinematics_is_the_scalar_one_bit_for_bit() {
        let c = cluttered(0);
        let (r, dof) = (&c.robot, c.robot.dof());
        let space = JointSpace::new(&r.limits);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..100 {
            let mut qs = vec![[0f32; LANES]; dof];
            let mut q = vec![0.0; dof];
            for lane in 0..LANES {
                space.sample(&mut rng, &mut q);
                for j in 0..dof {
                    qs[j][lane] = q[j] as f32;
                }
            }
            let q8: Vec<f32x8> = qs.iter().map(|l| f32x8::from_array(*l)).collect();
            let mut f8 = vec![X8::splat(&Xf::IDENTITY); dof];
            r.joint_frames_x8(&q8, &mut f8);
            for lane in 0..LANES {
                let ql: Vec<f32> = qs.iter().map(|l| l[lane]).collect();
                let mut f = vec![Xf::IDENTITY; dof];
                r.joint_frames(&ql, &mut f);
                for k in 0..r.links.len() {
                    let (s, v) = (r.link_frame(k, &f), r.link_frame_x8(k, &f8));
                    for sp in &r.spheres[r.links[k].first..r.links[k].first + r.links[k].count] {
                        let (a, b) = (s.apply(sp.c), v.apply_const(sp.c).lane(lane));
                        assert_eq!(a.to_array().map(f32::to_bits), b.to_array().map(f32::to_bits), "link {k}");
                    }
                }
            }
        }
    }

    #[test]
    fn an_empty_batch_is_answered_without_looking() {
        let c = cluttered(1);
        assert_eq!(c.free_mask(7, &[]), 0);
        assert_eq!(c.free_mask(0, &[0.0; 7]), 0);
        assert_eq!(c.counts().configurations, 0);
    }
}
