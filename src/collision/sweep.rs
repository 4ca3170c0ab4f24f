//! How far the robot's links can move within some distance along a straight joint-space edge, on lanes: what
//! a swept check ([`super::CollisionChecker::free_mask_swept`]) inflates each link and self-collision pair
//! by, from each sampled configuration's own joint axes.
//!
//! Two bounds (the motion validator's conservative advancement takes the smaller of the same two, from
//! clearances instead of for a given distance): the second-order one wherever the joints' reaches are known
//! (the checker's robots always), else the first-order one. Taking the smaller here too changed no swept
//! answer that decided anything on the MotionBenchMaker sets (every `bench motion --simplify` path, check and
//! cut count the same, seeds 0 to 2), while the first order's lever arms, one per link and moving joint, were
//! a quarter of the swept check's work. First order: a point's speed under joint `i` is `|s_i|` times
//! its distance to the joint's axis, and that distance grows by at most the point's own motion (only the
//! joints beyond `i` change it), so a ball whose lever arms over the moving joints sum to
//! `A = sum_i |s_i| lever_i`, the joints turning `W = sum_i |s_i|` in all, moves at most `delta` within `r`
//! with `delta = r (A + W delta)`: `r A / (1 - r W)` (none if `r W >= 1`). Second order: its points move at
//! `V = |w x c - m| + |w| rho` now (`w`, `m`: the sums of `s_i z_i` and `s_i z_i x o_i` over the moving
//! joints), and their acceleration is bounded from the joints' reaches `L_i` alone, so they move at most
//! `V r + B r^2 / 2` (see the validator's `Edge`). A self-collision pair's gap changes only through the joints
//! between its links, so it takes these bounds over those joints alone, for its far link.

use super::checker::MAX_DOF;
use super::lanes::{Lane, V3, X8};
use super::robot::RobotGeometry;

/// Added to every swept bound (m), for the checker's single-precision forward kinematics.
pub const SWEEP_SLACK: f32 = 1e-5;
/// Rounding up of the single-precision bounds (relative).
const ROUND_UP: f32 = 1.0 + 1e-5;

/// A swept check's motion: the edge's joint change `step` (per unit of its parameter) and how far either way
/// (`reach`, in the parameter).
#[derive(Clone, Copy, Debug)]
pub struct Sweep<'a> {
    pub step: &'a [f64],
    pub reach: f64,
}

/// A sweep's bounds for one batch: prefix sums over the joints (index `j`: joints `0..j`) of the edge's joint
/// changes `W_j = sum |s_i|` (`total`), `sum |s_i| L_i` (`reach`), `sum_i |s_i| (2 W_i L_i + sum_{l>=i} |s_l| L_l)`
/// (`partial`), the suffix sums `sum_{l>=j} |s_l| L_l` (`tail`), and on lanes the angular velocity and moment
/// sums at each configuration.
pub(super) struct SweepBounds<'s, F> {
    r: f64,
    step: &'s [f64],
    /// Joints used.
    n: usize,
    second: bool,
    total: [f64; MAX_DOF + 1],
    reach: [f64; MAX_DOF + 1],
    partial: [f64; MAX_DOF + 1],
    tail: [f64; MAX_DOF + 1],
    omega: &'s [V3<F>],
    moment: &'s [V3<F>],
}

#[inline(always)]
fn cross<F: Lane>(a: V3<F>, b: V3<F>) -> V3<F> {
    V3 { x: a.y * b.z - a.z * b.y, y: a.z * b.x - a.x * b.z, z: a.x * b.y - a.y * b.x }
}

impl<'s, F: Lane> SweepBounds<'s, F> {
    /// The bounds of `sw` at the configurations whose joint frames are `frames` (`signs`: each joint's axis
    /// sign about its frame's z); `joint_reach[i]` bounds the distance from joint `i`'s origin to anything it
    /// moves (without it, first order only). The lane sums are kept in `omega` and `moment` (scratch).
    #[inline(always)]
    pub fn new(
        sw: &Sweep<'s>,
        frames: &[X8<F>],
        signs: impl Fn(usize) -> f32,
        joint_reach: &[f64],
        omega: &'s mut Vec<V3<F>>,
        moment: &'s mut Vec<V3<F>>,
    ) -> Self {
        let n = frames.len().min(sw.step.len()).min(MAX_DOF);
        let second = joint_reach.len() >= n;
        let (mut total, mut reach, mut partial, mut tail) =
            ([0.0; MAX_DOF + 1], [0.0; MAX_DOF + 1], [0.0; MAX_DOF + 1], [0.0; MAX_DOF + 1]);
        omega.resize(n + 1, V3::zero());
        moment.resize(n + 1, V3::zero());
        let dq = |i: usize| sw.step[i].abs();
        for i in 0..n {
            total[i + 1] = total[i] + dq(i);
        }
        if second {
            for i in (0..n).rev() {
                tail[i] = tail[i + 1] + dq(i) * joint_reach[i];
            }
            for i in 0..n {
                partial[i + 1] = partial[i] + dq(i) * (2.0 * total[i] * joint_reach[i] + tail[i]);
                reach[i + 1] = reach[i] + dq(i) * joint_reach[i];
                let z = frames[i].cols[2].scale(F::splat(signs(i) * sw.step[i] as f32));
                omega[i + 1] = omega[i] + z;
                moment[i + 1] = moment[i] + cross(z, frames[i].t);
            }
        }
        SweepBounds { r: sw.reach, step: sw.step, n, second, total, reach, partial, tail, omega, moment }
    }

    /// Adds to each link's margin (`margins[k]`, lanes) how far it moves within the reach, at the
    /// configurations whose joint frames are `frames` and links' bounding-sphere centres `centers`. For the
    /// first-order bound (no joint reaches), keeps each link's lever rates' prefix sums over the joints in
    /// `rates` (`rates[k * (dof + 1) + j]`: joints `0..j`), for [`SweepBounds::pair_motion`]. `margin`: the
    /// checker's (part of every sphere).
    #[inline(always)]
    pub fn add_link_motions(
        &self,
        robot: &RobotGeometry,
        margin: f32,
        frames: &[X8<F>],
        centers: &[V3<F>],
        rates: &mut Vec<F>,
        margins: &mut [F],
    ) {
        let dof = self.n;
        if self.second {
            // The second-order bound alone (see `motion`): no lever rates.
            for (k, (c, out)) in centers.iter().zip(margins.iter_mut()).enumerate() {
                let (l, to) = (&robot.links[k], robot.moved_by(k, dof));
                *out = *out + self.motion(*c, l.bound_r + margin, 0, to, F::zero());
            }
            return;
        }
        // First order: each joint's lever arm at this configuration.
        rates.resize(centers.len() * (dof + 1), F::zero());
        let m = F::splat(margin);
        for (k, (c, out)) in centers.iter().zip(margins.iter_mut()).enumerate() {
            let (l, to) = (&robot.links[k], robot.moved_by(k, dof));
            let row = &mut rates[k * (dof + 1)..(k + 1) * (dof + 1)];
            let mut rate = F::zero();
            row[0] = rate;
            for i in 0..to {
                // Distance from the bound's centre to joint i's axis, plus the bound.
                let lever = frames[i].axis_distance(*c) + F::splat(l.bound_r) + m;
                rate = rate + lever * F::splat(self.step[i].abs() as f32);
                row[i + 1] = rate;
            }
            *out = *out + self.motion(*c, l.bound_r + margin, 0, to, rate);
        }
    }

    /// How far (lanes) the gap of the self-collision pair of links `a` and `b` can close within the reach:
    /// its far link's motion through the joints between the two (after [`SweepBounds::add_link_motions`]).
    #[inline(always)]
    pub fn pair_motion(
        &self,
        robot: &RobotGeometry,
        margin: f32,
        centers: &[V3<F>],
        rates: &[F],
        a: usize,
        b: usize,
    ) -> F {
        let dof = self.n;
        let (ma, mb) = (robot.moved_by(a, dof), robot.moved_by(b, dof));
        let (far, from, to) = if ma <= mb { (b, ma, mb) } else { (a, mb, ma) };
        let rate = if self.second {
            F::zero()
        } else {
            let row = &rates[far * (dof + 1)..];
            row[to] - row[from]
        };
        self.motion(centers[far], robot.links[far].bound_r + margin, from, to, rate)
    }

    /// How far (m, on lanes) a ball at `c` of radius `rho`, moved by joints `from..to` alone, moves within the
    /// sweep's reach, rounded up: the second-order bound where the joints' reaches are known, else the first-order
    /// one from the ball's lever rate over those joints, `rate` (`sum |s_i| lever_i`; not read otherwise).
    #[inline(always)]
    pub fn motion(&self, c: V3<F>, rho: f32, from: usize, to: usize, rate: F) -> F {
        let turn = self.total[to] - self.total[from];
        let bound = if !self.second {
            let d = 1.0 - self.r * turn;
            let factor = if d > 0.0 { (self.r / d) as f32 * ROUND_UP } else { f32::INFINITY };
            rate * F::splat(factor)
        } else if to > from {
            let w = self.omega[to] - self.omega[from];
            let v = cross(w, c) - (self.moment[to] - self.moment[from]);
            let speed = v.length() + w.length() * F::splat(rho);
            let accel = self.partial[to]
                - self.partial[from]
                - 2.0 * self.total[from] * (self.reach[to] - self.reach[from])
                - self.tail[to] * turn;
            let b = accel + turn * turn * rho as f64 / 2.0;
            let second = speed * F::splat(self.r as f32 * ROUND_UP) + F::splat((b * self.r * self.r / 2.0) as f32);
            second * F::splat(ROUND_UP)
        } else {
            // No joint between them moves it.
            F::zero()
        };
        bound + F::splat(SWEEP_SLACK)
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use wide::f32x8;

    use super::*;
    use crate::collision::batch::tests::cluttered;
    use crate::collision::{CollisionChecker, Environment, Obstacle, Shape, Vec3A, Xf};
    use crate::motion::JointSpace;
    use crate::robot::RobotModel;

    /// The Panda with a box in its hand among eight random boxes around it, clear of its shoulder (most random
    /// configurations are free).
    fn scattered(seed: u64) -> CollisionChecker {
        let model = RobotModel::load(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/franka_panda/panda.urdf")).unwrap();
        let mut g = RobotGeometry::new(&model, 0.04, None).unwrap();
        let hand = g.links.iter().find(|l| l.name == "panda_hand").map(|l| l.name.clone()).unwrap();
        g.attach_box("box", &hand, &crate::math::Iso::from_xyz_rpy([0.0, 0.0, 0.12], [0.0; 3]), [0.06, 0.04, 0.08]);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut env = Environment::default();
        for i in 0..8 {
            let (r, phi) = (rng.random_range(0.45..0.8), rng.random_range(-3.1..3.1f64));
            let at = [r * phi.cos(), r * phi.sin(), rng.random_range(0.0..1.0)];
            let half =
                Vec3A::new(rng.random_range(0.03..0.15), rng.random_range(0.03..0.15), rng.random_range(0.03..0.15));
            let xf = Xf::from_iso(&crate::math::Iso::from_xyz_rpy(at, [0.0, 0.0, phi]));
            env.push(format!("box {i}"), Obstacle::new(Shape::Box { half }, xf));
        }
        let mut c = CollisionChecker::new(g, env, 0.01);
        c.self_collision = seed % 3 != 2;
        c
    }

    /// Per link and per self-collision pair, the bounds at `q` (lane 0), with the second-order bound or
    /// without it.
    fn bounds(g: &RobotGeometry, margin: f32, q: &[f64], sw: &Sweep<'_>, second: bool) -> (Vec<f32>, Vec<f32>) {
        let q8: Vec<f32x8> = q.iter().map(|v| f32x8::splat(*v as f32)).collect();
        let mut frames = vec![X8::splat(&Xf::IDENTITY); q.len()];
        g.joint_frames_x8(&q8, &mut frames);
        let centers: Vec<V3<f32x8>> =
            (0..g.links.len()).map(|k| g.link_frame_x8(k, &frames).apply_const(g.links[k].bound_c)).collect();
        let (mut omega, mut moment, mut rates) = (Vec::new(), Vec::new(), Vec::new());
        let reach: &[f64] = if second { &g.lever_arms } else { &[] };
        let sb = SweepBounds::new(sw, &frames, |i| g.origins[i].sign, reach, &mut omega, &mut moment);
        let mut margins = vec![f32x8::splat(0.0); g.links.len()];
        sb.add_link_motions(g, margin, &frames, &centers, &mut rates, &mut margins);
        let pairs = g
            .self_pairs
            .iter()
            .map(|&(a, b)| sb.pair_motion(g, margin, &centers, &rates, a as usize, b as usize).to_array()[0])
            .collect();
        (margins.iter().map(|m| m.to_array()[0]).collect(), pairs)
    }

    /// Within the sweep's reach either way along random edges, no point of a link moves farther than its
    /// bound, and no point of a pair's far link moves farther than the pair's bound relative to its near link
    /// (sampled at 32 points each way), with the second-order bound and with the first-order one alone; and
    /// the bounds are not vacuous: often within a factor of two of the motion they bound.
    #[test]
    fn swept_bounds_cover_every_links_and_pairs_motion() {
        let checker = cluttered(1);
        let (g, margin) = (&checker.robot, 0.01);
        let space = JointSpace::new(&g.limits);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let moved = |k: usize| g.moved_by(k, usize::MAX);
        let (mut tight, mut tight_pairs, mut cases) = (0usize, 0usize, 0usize);
        let mut q = vec![0.0; g.dof()];
        for case in 0..240 {
            space.sample(&mut rng, &mut q);
            let len = rng.random_range(0.05..3.0);
            let dir: Vec<f64> = (0..q.len()).map(|_| rng.random_range(-1.0..1.0)).collect();
            let norm = dir.iter().map(|d| d * d).sum::<f64>().sqrt();
            let step: Vec<f64> = dir.iter().map(|d| d * len / norm).collect();
            let reach = rng.random_range(0.002..0.3);
            let sw = Sweep { step: &step, reach };
            let second = case % 3 != 0;
            let (links, pairs) = bounds(g, margin, &q, &sw, second);
            // The largest motion of link k's points (seen from `seen_from`) within the reach either way.
            let moved_most = |k: usize, seen_from: Option<usize>| -> f32 {
                let start = g.surface_points(margin, &q, k, seen_from);
                let mut worst = 0.0f32;
                for i in -32..=32 {
                    let t = reach * i as f64 / 32.0;
                    let qt: Vec<f64> = q.iter().zip(&step).map(|(x, d)| x + t * d).collect();
                    for (p, p0) in g.surface_points(margin, &qt, k, seen_from).iter().zip(&start) {
                        worst = worst.max((*p - *p0).length());
                    }
                }
                worst
            };
            for (k, &bound) in links.iter().enumerate() {
                if moved(k) == 0 || !bound.is_finite() {
                    continue;
                }
                cases += 1;
                let worst = moved_most(k, None);
                assert!(
                    worst <= bound,
                    "case {case}, link {k}: moved {worst} m, bound {bound} m (second order {second})"
                );
                tight += (worst > 0.5 * bound) as usize;
            }
            for (&(a, b), &bound) in g.self_pairs.iter().zip(&pairs) {
                let (a, b) = (a as usize, b as usize);
                let (near, far) = if moved(a) <= moved(b) { (a, b) } else { (b, a) };
                if !bound.is_finite() {
                    continue;
                }
                let worst = moved_most(far, Some(near));
                assert!(worst <= bound, "case {case}, pair {a}-{b}: moved {worst} m, bound {bound} m");
                tight_pairs += (worst > 0.5 * bound) as usize;
            }
        }
        assert!(cases > 1000 && tight > 300 && tight_pairs > 300, "{cases} cases: {tight} tight, {tight_pairs} pairs");
    }

    /// End to end, among obstacles: a sample the swept check passes has every configuration within its reach free
    /// (sampled at 16 points each way), and the swept check never passes a sample the plain check fails.
    #[test]
    fn a_swept_pass_means_free_within_the_reach() {
        for seed in 0..6 {
            let checker = scattered(seed);
            let space = JointSpace::new(&checker.robot.limits);
            let dof = checker.robot.dof();
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let (mut passed, mut failed) = (0, 0);
            for _ in 0..40 {
                // Free configurations (most random ones touch something here).
                let mut qs = vec![0.0; dof * 8];
                for q in qs.chunks_exact_mut(dof) {
                    for _ in 0..200 {
                        space.sample(&mut rng, q);
                        if checker.is_free(q) {
                            break;
                        }
                    }
                }
                let step: Vec<f64> = (0..dof).map(|_| rng.random_range(-1.0..1.0)).collect();
                let reach = rng.random_range(0.002..0.1);
                let mask = checker.free_mask_swept(dof, &qs, &step, reach);
                let plain = checker.free_mask(dof, &qs);
                assert_eq!(mask & !plain, 0, "a swept pass where the plain check fails");
                for (i, q) in qs.chunks_exact(dof).enumerate() {
                    if mask & (1 << i) == 0 {
                        failed += 1;
                        continue;
                    }
                    passed += 1;
                    for j in -16..=16 {
                        let t = reach * j as f64 / 16.0;
                        let qt: Vec<f64> = q.iter().zip(&step).map(|(x, d)| x + t * d).collect();
                        assert!(checker.is_free(&qt), "seed {seed}: passed at {q:?}, collides {t} along {step:?}");
                    }
                }
            }
            assert!(passed > 20 && failed > 20, "seed {seed}: {passed} passed, {failed} failed");
        }
    }

    /// The swept check answers the same on every lane type and in batches of every size up to sixteen (each
    /// lane as the configuration checked alone on the build's own lanes): bit for bit, so the planners' paths do
    /// not depend on the CPU.
    #[test]
    fn swept_masks_are_the_same_on_every_lane_type_and_batch_size() {
        use crate::collision::Simd;
        use crate::collision::batch::tests::lane_types;
        use crate::collision::lanes::MAX_LANES;
        let (mut passed, mut failed) = (0, 0);
        for seed in 0..4 {
            let mut alone = scattered(seed);
            assert!(alone.set_simd(Simd::Build));
            let space = JointSpace::new(&alone.robot.limits);
            let dof = alone.robot.dof();
            let mut rng = ChaCha8Rng::seed_from_u64(40 + seed);
            for round in 0..60 {
                let n = 1 + round % MAX_LANES;
                let (mut a, mut b) = (vec![0.0; dof], vec![0.0; dof]);
                space.sample(&mut rng, &mut a);
                space.sample(&mut rng, &mut b);
                let step: Vec<f64> = a.iter().zip(&b).map(|(x, y)| y - x).collect();
                let mut qs = vec![0.0; n * dof];
                for (i, q) in qs.chunks_mut(dof).enumerate() {
                    JointSpace::interpolate(&a, &b, (i as f64 + 0.5) / n as f64, q);
                }
                let reach = 0.5 / n as f64;
                let expected: u32 = qs
                    .chunks(dof)
                    .enumerate()
                    .map(|(i, q)| alone.free_mask_swept(dof, q, &step, reach) << i)
                    .fold(0, |m, b| m | b);
                passed += expected.count_ones();
                failed += n as u32 - expected.count_ones();
                for simd in lane_types() {
                    let mut c = alone.clone();
                    assert!(c.set_simd(simd));
                    assert_eq!(c.free_mask_swept(dof, &qs, &step, reach), expected, "{simd:?}, seed {seed}, {n}");
                }
            }
        }
        assert!(passed > 50 && failed > 50, "{passed} passed, {failed} failed: both kinds tested");
    }
}
