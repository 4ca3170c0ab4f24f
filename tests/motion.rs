//! Kinematics, IK, collision checking and sampling-based planning: FK against the Franka facts and an
//! independent DH computation, IK round trips, agreement with parry3d's exact queries, path validity at a 5x
//! finer resolution, determinism, and a kitchen query.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use kitchen_sim::collision::robot::Primitive;
use kitchen_sim::collision::{
    CollisionChecker, Environment, Obstacle, RobotGeometry, Shape, Vec3A, Xf, environment_from,
};
use kitchen_sim::math::{DMat3, DQuat, DVec3, Iso, angle_between};
use kitchen_sim::motion::ik::{CartesianOptions, IkOptions, cartesian_path, solve_ik};
use kitchen_sim::motion::problems::ProblemSet;
use kitchen_sim::motion::{Budget, JointSpace, MotionValidator, PlannerKind, Query, SampledOnly, simplify};
use kitchen_sim::robot::{FLANGE_LINK, RobotModel};
use kitchen_sim::scene::Scene;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn panda() -> RobotModel {
    RobotModel::load(root().join("assets/franka_panda/panda.urdf")).unwrap()
}

/// Craig's modified DH transform: Rot_x(alpha) Trans_x(a) Rot_z(theta) Trans_z(d).
fn mdh(a: f64, d: f64, alpha: f64, theta: f64) -> Iso {
    Iso::from_rotation(DQuat::from_rotation_x(alpha))
        * Iso::from_translation(DVec3::new(a, 0.0, 0.0))
        * Iso::from_rotation(DQuat::from_rotation_z(theta))
        * Iso::from_translation(DVec3::new(0.0, 0.0, d))
}

/// The flange from the Franka DH table (../shared/facts/franka-panda.md section 2), computed independently of
/// the URDF.
fn dh_flange(q: &[f64]) -> Iso {
    let rows = [
        (0.0, 0.333, 0.0),
        (0.0, 0.0, -FRAC_PI_2),
        (0.0, 0.316, FRAC_PI_2),
        (0.0825, 0.0, FRAC_PI_2),
        (-0.0825, 0.384, -FRAC_PI_2),
        (0.0, 0.0, FRAC_PI_2),
        (0.088, 0.0, FRAC_PI_2),
    ];
    let mut t = Iso::IDENTITY;
    for (i, (a, d, alpha)) in rows.iter().enumerate() {
        t = t * mdh(*a, *d, *alpha, q[i]);
    }
    t * mdh(0.0, 0.107, 0.0, 0.0)
}

#[test]
fn fk_matches_the_facts_and_an_independent_dh_computation() {
    let m = panda();
    let flange = |q: &[f64]| m.chain.named_link_pose(FLANGE_LINK, q, 0.04).unwrap();
    assert!((flange(&[0.0; 7]).translation - DVec3::new(0.088, 0.0, 0.926)).length() < 1e-9);
    let ready = [0.0, -FRAC_PI_4, 0.0, -3.0 * FRAC_PI_4, 0.0, FRAC_PI_2, FRAC_PI_4];
    assert!((flange(&ready).translation - DVec3::new(0.3069, 0.0, 0.5903)).length() < 1e-4);
    // The TCP at ready: 0.1034 below the flange, tool z pointing down.
    let tcp = m.chain.tip_pose(&ready);
    assert!((tcp.translation - DVec3::new(0.3069, 0.0, 0.4869)).length() < 1e-4, "{:?}", tcp.translation);
    assert!(((tcp.rotation * DVec3::Z) - DVec3::new(0.0, 0.0, -1.0)).length() < 1e-9);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..20 {
        let q: Vec<f64> = m.limits().map(|l| rng.random_range(l.lower..l.upper)).collect();
        let (a, b) = (flange(&q), dh_flange(&q));
        assert!((a.translation - b.translation).length() < 1e-9);
        assert!(angle_between(a.rotation, b.rotation) < 1e-9);
    }
}

#[test]
fn jacobian_matches_finite_differences() {
    let m = panda();
    let q = [0.3, -0.5, 0.2, -2.0, 0.4, 1.8, -0.6];
    let mut frames = vec![Iso::IDENTITY; 7];
    m.chain.joint_frames(&q, &mut frames);
    let tip = m.chain.tip_from_frames(&frames);
    let mut jac = vec![[0.0; 6]; 7];
    m.chain.jacobian_from_frames(&frames, &tip, &mut jac);
    let h = 1e-6;
    for i in 0..7 {
        let mut qp = q;
        qp[i] += h;
        let tp = m.chain.tip_pose(&qp);
        let dv = (tp.translation - tip.translation) / h;
        let dw = kitchen_sim::math::rotation_vector(tp.rotation * tip.rotation.conjugate()) / h;
        let col = jac[i];
        assert!((dv - DVec3::new(col[0], col[1], col[2])).length() < 1e-5, "joint {i} linear");
        assert!((dw - DVec3::new(col[3], col[4], col[5])).length() < 1e-5, "joint {i} angular");
    }
}

#[test]
fn ik_round_trips_on_1000_random_reachable_poses() {
    let m = panda();
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let opts = IkOptions::default();
    let seed = [0.0, -FRAC_PI_4, 0.0, -3.0 * FRAC_PI_4, 0.0, FRAC_PI_2, FRAC_PI_4];
    let mut ok = 0;
    for _ in 0..1000 {
        let q: Vec<f64> = m.limits().map(|l| rng.random_range(l.lower..l.upper)).collect();
        let target = m.chain.tip_pose(&q);
        if let Ok(s) = solve_ik(&m.chain, &target, &seed, &opts, &mut rng, None) {
            let got = m.chain.tip_pose(&s.q);
            assert!((got.translation - target.translation).length() < 1e-4);
            assert!(angle_between(got.rotation, target.rotation) < 1e-3);
            assert!(m.within_limits(&s.q, 0.0), "limits respected: {:?}", s.q);
            ok += 1;
        }
    }
    assert!(ok >= 995, "IK success {ok} / 1000");
}

/// A Cartesian move into an obstacle fails at its first colliding waypoint (waypoints are checked in batches):
/// with a ball on the line ahead at several distances, the reported step is the one a waypoint-by-waypoint
/// check finds.
#[test]
fn cartesian_line_stops_at_its_first_colliding_waypoint() {
    let m = panda();
    let start = [0.0, -0.3, 0.0, -2.2, 0.0, 1.9, FRAC_PI_4];
    let from = m.chain.tip_pose(&start);
    let target = Iso::new(from.translation + DVec3::new(0.25, 0.05, -0.15), from.rotation);
    let free_path = cartesian_path(&m.chain, &start, &target, &CartesianOptions::default(), None).unwrap();
    let g = RobotGeometry::new(&m, 0.04, None).unwrap();
    let mut steps_seen = std::collections::BTreeSet::new();
    let dir = (target.translation - from.translation).normalize();
    for d in [0.12, 0.15, 0.18, 0.21, 0.24, 0.27, 0.3, 0.33, 0.36] {
        let mut env = Environment::default();
        let pose = Xf::from_iso(&Iso::from_translation(from.translation + dir * d));
        env.push("ball", Obstacle::new(Shape::Ball { radius: 0.02 }, pose));
        let c = CollisionChecker::new(g.clone(), env, 0.0);
        // Where the waypoints one by one first collide (the start free, or the case says nothing).
        let Some(first) = free_path.iter().position(|q| !c.is_free(q)).filter(|&i| i > 0) else { continue };
        match cartesian_path(&m.chain, &start, &target, &CartesianOptions::default(), Some(&c)) {
            Err(kitchen_sim::motion::ik::IkError::CartesianBroken { step, reason, .. }) => {
                assert_eq!(step, first, "ball {d} m along: {reason}");
                assert!(reason.contains("collision"), "{reason}");
            }
            other => panic!("ball {d} m along: {other:?}"),
        }
        steps_seen.insert(first);
    }
    assert!(steps_seen.len() >= 4, "the obstacles should stop the move at different steps: {steps_seen:?}");
}

/// An arm with more joints than the collision checker handles is refused when its collision model is built,
/// with a message that says how many it has and how many are handled.
#[test]
fn an_arm_with_too_many_joints_is_refused_with_a_message() {
    let urdf = std::fs::read_to_string(root().join("assets/franka_panda/panda.urdf")).unwrap();
    // Ten more revolute joints between link7 and the flange: 17 in all.
    let mut extra = String::new();
    for k in 1..=10 {
        let parent = if k == 1 { "panda_link7".to_string() } else { format!("extra_{}", k - 1) };
        extra += &format!(
            r#"<link name="extra_{k}"/><joint name="extra_joint_{k}" type="revolute"><origin xyz="0 0 0.01"/>
            <parent link="{parent}"/><child link="extra_{k}"/><axis xyz="0 0 1"/>
            <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>"#
        );
    }
    let long = urdf.replacen(r#"<parent link="panda_link7"/>"#, r#"<parent link="extra_10"/>"#, 1).replacen(
        "</robot>",
        &format!("{extra}</robot>"),
        1,
    );
    let m = RobotModel::from_str(&long, "long.urdf".into()).unwrap();
    assert_eq!(m.dof(), 17);
    let e = RobotGeometry::new(&m, 0.04, None).unwrap_err().to_string();
    assert!(e.contains("17 joints") && e.contains("at most 16"), "{e}");
}

#[test]
fn cartesian_line_moves_the_tcp_straight_and_continuously() {
    let m = panda();
    let start = [0.0, -0.3, 0.0, -2.2, 0.0, 1.9, FRAC_PI_4];
    let from = m.chain.tip_pose(&start);
    let target = Iso::new(from.translation + DVec3::new(0.15, 0.05, -0.1), from.rotation);
    let path = cartesian_path(&m.chain, &start, &target, &CartesianOptions::default(), None).unwrap();
    assert!(path.len() > 10);
    for w in path.windows(2) {
        let jump = w[0].iter().zip(&w[1]).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(jump <= 0.2);
    }
    // Every waypoint is on the line.
    let dir = (target.translation - from.translation).normalize();
    for q in &path {
        let p = m.chain.tip_pose(q).translation - from.translation;
        assert!((p - dir * p.dot(dir)).length() < 1e-4, "off the line by {}", (p - dir * p.dot(dir)).length());
    }
    let end = m.chain.tip_pose(path.last().unwrap());
    assert!((end.translation - target.translation).length() < 1e-4);
}

// ---- collision checking against parry3d ----------------------------------------------------------------

fn parry_pose(x: &Xf) -> parry3d::math::Pose {
    let m = rapier3d::math::glamx::Mat3::from(x.r);
    parry3d::math::Pose::from_parts(x.t.into(), rapier3d::math::glamx::Quat::from_mat3(&m))
}

/// Exact: does any robot primitive intersect any obstacle, or two checked links intersect?
fn parry_collides(checker: &CollisionChecker, q: &[f64]) -> bool {
    use parry3d::shape::{Ball, Capsule, Cuboid, Cylinder, SharedShape};
    let g = checker.robot();
    let qf: Vec<f32> = q.iter().map(|v| *v as f32).collect();
    let mut frames = vec![Xf::IDENTITY; 7];
    g.joint_frames(&qf, &mut frames);
    let shapes: Vec<Vec<(parry3d::math::Pose, SharedShape)>> = g
        .links
        .iter()
        .enumerate()
        .map(|(k, _)| {
            let f = g.link_frame(k, &frames);
            g.primitives[k]
                .iter()
                .map(|p| match p {
                    Primitive::Capsule { a, b, radius } => {
                        (parry_pose(&f), SharedShape::new(Capsule::new((*a).into(), (*b).into(), *radius)))
                    }
                    Primitive::Box { pose, half } => {
                        (parry_pose(&f.mul(pose)), SharedShape::new(Cuboid::new((*half).into())))
                    }
                    Primitive::Sphere { c, radius } => (
                        parry_pose(&f.mul(&Xf { r: rapier3d::math::glamx::Mat3A::IDENTITY, t: *c })),
                        SharedShape::new(Ball::new(*radius)),
                    ),
                    Primitive::Cylinder { pose, radius, half_length } => {
                        let zup = Xf {
                            r: rapier3d::math::glamx::Mat3A::from_rotation_x(std::f32::consts::FRAC_PI_2),
                            t: Vec3A::ZERO,
                        };
                        (parry_pose(&f.mul(pose).mul(&zup)), SharedShape::new(Cylinder::new(*half_length, *radius)))
                    }
                })
                .collect()
        })
        .collect();
    let obstacles: Vec<(parry3d::math::Pose, SharedShape)> = checker
        .env()
        .obstacles
        .iter()
        .map(|o| match o.shape {
            Shape::Box { half } => (parry_pose(&o.pose), SharedShape::new(Cuboid::new(half.into()))),
            Shape::Ball { radius } => (parry_pose(&o.pose), SharedShape::new(Ball::new(radius))),
            Shape::Cylinder { radius, half_length } => {
                let zup = Xf {
                    r: rapier3d::math::glamx::Mat3A::from_rotation_x(std::f32::consts::FRAC_PI_2),
                    t: Vec3A::ZERO,
                };
                (parry_pose(&o.pose.mul(&zup)), SharedShape::new(Cylinder::new(half_length, radius)))
            }
        })
        .collect();
    let hit = |a: &(parry3d::math::Pose, SharedShape), b: &(parry3d::math::Pose, SharedShape)| {
        parry3d::query::distance(&a.0, a.1.as_ref(), &b.0, b.1.as_ref()).unwrap().distance <= 0.0
    };
    for (k, l) in g.links.iter().enumerate() {
        if l.joint.is_none() {
            continue;
        }
        for s in &shapes[k] {
            if obstacles.iter().any(|o| hit(s, o)) {
                return true;
            }
        }
    }
    for &(a, b) in &g.self_pairs {
        for sa in &shapes[a as usize] {
            if shapes[b as usize].iter().any(|sb| hit(sa, sb)) {
                return true;
            }
        }
    }
    false
}

fn random_environment(rng: &mut ChaCha8Rng) -> Environment {
    let mut env = Environment::default();
    for k in 0..8 {
        let c = Vec3A::new(rng.random_range(-0.7..0.7), rng.random_range(-0.7..0.7), rng.random_range(0.0..1.1));
        let r = rapier3d::math::glamx::Mat3A::from_quat(rapier3d::math::glamx::Quat::from_euler(
            rapier3d::math::glamx::EulerRot::XYZ,
            rng.random_range(-PI..PI) as f32,
            rng.random_range(-PI..PI) as f32,
            rng.random_range(-PI..PI) as f32,
        ));
        let shape = match k % 3 {
            0 => Shape::Box {
                half: Vec3A::new(rng.random_range(0.02..0.2), rng.random_range(0.02..0.2), rng.random_range(0.02..0.2)),
            },
            1 => Shape::Cylinder { radius: rng.random_range(0.02..0.1), half_length: rng.random_range(0.05..0.2) },
            _ => Shape::Ball { radius: rng.random_range(0.03..0.12) },
        };
        env.push(format!("o{k}"), Obstacle::new(shape, Xf { r, t: c }));
    }
    env
}

#[test]
fn collision_checks_never_say_free_when_parry_finds_contact() {
    let m = panda();
    let g = RobotGeometry::new(&m, 0.04, None).unwrap();
    let space = JointSpace::new(&g.limits);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (mut both, mut only_ours, mut free) = (0, 0, 0);
    for _ in 0..10 {
        let checker = CollisionChecker::new(g.clone(), random_environment(&mut rng), 0.0);
        for _ in 0..200 {
            let mut q = vec![0.0; 7];
            space.sample(&mut rng, &mut q);
            let exact = parry_collides(&checker, &q);
            let ours = !checker.is_free(&q);
            assert!(ours || !exact, "false free at {q:?}");
            match (exact, ours) {
                (true, true) => both += 1,
                (false, true) => only_ours += 1,
                _ => free += 1,
            }
        }
    }
    // The sphere cover is conservative but tight: few configurations are in collision only for it.
    assert!(only_ours * 10 < both + free, "too conservative: {only_ours} extra of {}", both + only_ours + free);
    assert!(both > 100 && free > 100, "a meaningful sample: {both} colliding, {free} free");
}

#[test]
fn edges_proved_free_by_advancement_are_free_when_sampled_finely() {
    let m = panda();
    let g = RobotGeometry::new(&m, 0.04, None).unwrap();
    let space = JointSpace::new(&g.limits);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut accepted, mut rejected, mut rejected_by_sampling) = (0, 0, 0);
    for _ in 0..16 {
        let env = random_environment(&mut rng);
        let checker = CollisionChecker::new(g.clone(), env.clone(), 0.0);
        // Spheres 1 mm smaller: the tolerance the validator allows at an edge's own ends (MIN_ADVANCE of motion
        // from a touching end) is not a failure, anything the bounds got wrong is.
        let shrunk = CollisionChecker::new(g.clone(), env, -0.001);
        let sampled = SampledOnly(&shrunk);
        let mut fine = MotionValidator::new(&sampled, 0.002);
        fine.max_step = 0.0005;
        let shared = MotionValidator::new(&checker, 0.03);
        let mut edges = 0;
        // Some environments block the arm near its base: give each a bounded number of tries.
        for _ in 0..2000 {
            if edges == 30 {
                break;
            }
            // Random edges, and edges through a configuration in contact between free ends on either side
            // of it (they graze or cross the obstacles).
            let mut c = vec![0.0; 7];
            space.sample(&mut rng, &mut c);
            let through = edges % 2 == 1;
            if through && checker.is_free(&c) {
                continue;
            }
            let len = if through { rng.random_range(0.1..0.6) } else { rng.random_range(0.2..1.5) };
            let dir: Vec<f64> = (0..7).map(|_| rng.random_range(-1.0..1.0)).collect();
            let norm = dir.iter().map(|d| d * d).sum::<f64>().sqrt();
            let along =
                |s: f64| space.clamp(&c.iter().zip(&dir).map(|(x, d)| x + s * d * len / norm).collect::<Vec<_>>());
            let (a, b) = if through { (along(1.0), along(-1.0)) } else { (c.clone(), along(1.0)) };
            if !checker.is_free(&a) || !checker.is_free(&b) {
                continue;
            }
            edges += 1;
            let proved = shared.edge_valid(&a, &b);
            // The validator keeps the clearances of edge ends it has seen: a fresh one decides the same.
            assert_eq!(proved, MotionValidator::new(&checker, 0.03).edge_valid(&a, &b), "cache changed a decision");
            if proved {
                accepted += 1;
                assert!(fine.edge_valid(&a, &b), "proved free but in contact when sampled: {a:?} -> {b:?}");
            } else {
                rejected += 1;
                rejected_by_sampling += !fine.edge_valid(&a, &b) as usize;
            }
        }
    }
    eprintln!("{accepted} accepted, {rejected} rejected ({rejected_by_sampling} also by sampling)");
    assert!(accepted > 60 && rejected > 60, "a meaningful sample: {accepted} accepted, {rejected} rejected");
    // Conservative, not blind: most rejected edges really touch something.
    assert!(rejected_by_sampling * 10 >= rejected * 8, "{rejected_by_sampling} of {rejected} rejections confirmed");
}

/// An edge in open space is proved by checking a few samples with the robot inflated by what its links can move
/// around each (the validator's swept samples, first cut where no point moves more than 24 cm by the lever
/// arms). A 3 mm ball where the hand passes between two samples 16 cm of such motion apart is not hit by the
/// robot at any of those samples, yet the edge is rejected: the inflation covers the motion in between. Without
/// it (or with too little), the edge would be accepted.
#[test]
fn inflated_samples_do_not_miss_a_small_ball_between_them() {
    let m = panda();
    let g = RobotGeometry::new(&m, 0.04, None).unwrap();
    let levers = g.lever_arms.clone();
    let a = vec![0.0, 0.3, 0.0, -1.2, 0.0, 1.6, FRAC_PI_4];
    let mut b = a.clone();
    b[0] = 1.2;
    let open = CollisionChecker::new(g.clone(), Environment::default(), 0.0);
    assert!(MotionValidator::new(&open, 0.03).edge_valid(&a, &b), "free in open space");
    // The samples the validator takes: n intervals, each point moving at most 2 x 8 cm in one.
    let travel: f64 = a.iter().zip(&b).zip(&levers).map(|((x, y), l)| (x - y).abs() * l).sum();
    let n = (travel / 0.16).ceil() as usize;
    assert!(n >= 4, "{n} intervals");
    let at = |t: f64| -> Vec<f64> { a.iter().zip(&b).map(|(x, y)| x + t * (y - x)).collect() };
    // The sphere that moves farthest, halfway between the first two samples.
    let (s0, s1) = (open.spheres_at(&a), open.spheres_at(&b));
    let far =
        (0..s0.len()).max_by(|&i, &j| (s0[i].1 - s1[i].1).length().total_cmp(&(s0[j].1 - s1[j].1).length())).unwrap();
    let ball = open.spheres_at(&at(0.5 / n as f64))[far].1;
    let mut env = Environment::default();
    env.push(
        "ball",
        Obstacle::new(Shape::Ball { radius: 0.003 }, Xf { r: rapier3d::math::glamx::Mat3A::IDENTITY, t: ball }),
    );
    let checker = CollisionChecker::new(g, env, 0.0);
    for i in 0..=n {
        assert!(checker.is_free(&at(i as f64 / n as f64)), "sample {i} of {n} touches the ball");
    }
    assert!(!checker.is_free(&at(0.5 / n as f64)), "the hand passes through the ball");
    assert!(!MotionValidator::new(&checker, 0.03).edge_valid(&a, &b), "the edge through the ball is rejected");
}

// ---- planners -------------------------------------------------------------------------------------------

fn check_path(
    checker: &CollisionChecker,
    space: &JointSpace,
    path: &[Vec<f64>],
    start: &[f64],
    goal: &[f64],
    resolution: f64,
) {
    assert_eq!(path.first().unwrap().as_slice(), start);
    assert_eq!(path.last().unwrap().as_slice(), goal);
    assert!(path.iter().all(|q| space.contains(q)), "joint limits");
    let strict = CollisionChecker::new(checker.robot().clone(), checker.env().clone(), 0.0);
    // Sampled at 5x the resolution (and 5 mm of Cartesian motion), not advanced by clearances: independent of
    // the validator the planners used.
    let sampled = SampledOnly(&strict);
    let fine = MotionValidator::new(&sampled, resolution / 5.0);
    assert!(fine.path_valid(path), "collision-free at 5x finer resolution");
}

fn plan(
    kind: PlannerKind,
    checker: &CollisionChecker,
    start: &[f64],
    goal: &[f64],
    seed: u64,
    do_simplify: bool,
) -> Vec<Vec<f64>> {
    let space = JointSpace::new(&checker.robot().limits);
    let motion = MotionValidator::new(checker, 0.03);
    let goals = vec![goal.to_vec()];
    let q = Query { start, goals: &goals, budget: Budget::default(), record_tree: false, cancel: None };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (path, _) = kind.build(&space).solve(&space, &motion, &q, &mut rng).unwrap_or_else(|e| panic!("{kind:?}: {e}"));
    if do_simplify {
        let (p, s) = simplify::simplify(&path, &motion, &mut rng, None);
        assert!(s.length_after <= s.length_before + 1e-9);
        p
    } else {
        path
    }
}

/// A radial wall at 0.94 rad of joint 1, 0.55 m out: between the arm poses of [`wall_query`].
fn push_radial_wall(env: &mut Environment) {
    let a = 0.94f32;
    env.push(
        "wall",
        Obstacle::new(
            Shape::Box { half: Vec3A::new(0.2, 0.02, 0.2) },
            Xf {
                r: rapier3d::math::glamx::Mat3A::from_rotation_z(a),
                t: Vec3A::new(0.55 * a.cos(), 0.55 * a.sin(), 0.35),
            },
        ),
    );
}

/// Two arm poses a turn of joint 1 apart, on either side of [`push_radial_wall`]'s wall.
fn wall_query() -> (Vec<f64>, Vec<f64>) {
    (vec![0.0, 0.4, 0.0, -1.6, 0.0, 2.0, FRAC_PI_4], vec![PI * 0.6, 0.4, 0.0, -1.6, 0.0, 2.0, FRAC_PI_4])
}

#[test]
fn every_planner_returns_valid_deterministic_paths() {
    let m = panda();
    let g = RobotGeometry::new(&m, 0.04, None).unwrap();
    let space = JointSpace::new(&g.limits);
    // A radial wall between two arm poses that differ by a turn of joint 1: the arm must go around it.
    let mut env = Environment::default();
    push_radial_wall(&mut env);
    env.push(
        "floor",
        Obstacle::new(
            Shape::Box { half: Vec3A::new(1.0, 1.0, 0.05) },
            Xf { r: rapier3d::math::glamx::Mat3A::IDENTITY, t: Vec3A::new(0.0, 0.0, -0.16) },
        ),
    );
    let checker = CollisionChecker::new(g, env, 0.0);
    let (start, goal) = wall_query();
    assert!(
        checker.is_free(&start) && checker.is_free(&goal),
        "{:?} {:?}",
        checker.contact(&start),
        checker.contact(&goal)
    );
    assert!(!MotionValidator::new(&checker, 0.03).edge_valid(&start, &goal), "the straight line is blocked");
    for kind in [PlannerKind::RrtConnect, PlannerKind::Rrt, PlannerKind::RrtStar] {
        for simp in [false, true] {
            let p = plan(kind, &checker, &start, &goal, 42, simp);
            check_path(&checker, &space, &p, &start, &goal, 0.03);
            assert_eq!(p, plan(kind, &checker, &start, &goal, 42, simp), "{kind:?}: same seed, same path");
        }
    }
}

/// Vertex reduction is greedy: from each waypoint it keeps, the path goes straight to the farthest later
/// waypoint that it sees, so no waypoint beyond the next kept one is visible from a kept one. On a path around a
/// wall, planned by RRT with three more waypoints put on each edge; on a path past a ball whose sight comes back
/// (hidden two waypoints on, visible three on); and on a zigzag in free space (which reduces to its two ends).
#[test]
fn vertex_reduction_goes_to_the_farthest_waypoint_in_sight() {
    let m = panda();
    let g = RobotGeometry::new(&m, 0.04, None).unwrap();
    let space = JointSpace::new(&g.limits);
    let mut env = Environment::default();
    push_radial_wall(&mut env);
    let checker = CollisionChecker::new(g.clone(), env, 0.0);
    let (start, goal) = wall_query();
    let planned = plan(PlannerKind::Rrt, &checker, &start, &goal, 5, false);
    // Three more waypoints on each edge (points of valid edges): more to choose from.
    let mut path = vec![planned[0].clone()];
    for w in planned.windows(2) {
        for k in 1..=4 {
            let mut q = vec![0.0; 7];
            JointSpace::interpolate(&w[0], &w[1], k as f64 / 4.0, &mut q);
            path.push(if k == 4 { w[1].clone() } else { q });
        }
    }
    assert!(path.len() > 12, "{} waypoints", path.len());
    let motion = MotionValidator::new(&checker, 0.03);
    let mut reduced = path.clone();
    simplify::reduce_vertices(&mut reduced, &motion);
    check_path(&checker, &space, &reduced, &start, &goal, 0.03);
    assert!(reduced.len() < path.len() && reduced.len() >= 3, "{} of {} kept", reduced.len(), path.len());
    // Where each kept waypoint was on the input path (a subsequence).
    let at: Vec<usize> = reduced.iter().map(|q| path.iter().position(|p| p == q).expect("a kept waypoint")).collect();
    assert!(at.windows(2).all(|w| w[0] < w[1]), "{at:?}");
    for w in at.windows(2) {
        for beyond in w[1] + 1..path.len() {
            assert!(
                !motion.edge_valid(&path[w[0]], &path[beyond]),
                "waypoint {beyond} is in sight of waypoint {}, which went on to {} only",
                w[0],
                w[1]
            );
        }
    }
    // Sight that comes back: past a ball, the waypoint after next is hidden from the first and the one after it
    // is not. Going on from the first waypoint while each next-but-one is in sight would stop at the second.
    let mid = vec![0.5, 0.0, 0.0, -1.0, 0.0, 1.5, FRAC_PI_4];
    let at_mid = m.chain.named_link_pose(FLANGE_LINK, &mid, 0.04).unwrap().translation;
    let mut env = Environment::default();
    env.push("ball", Obstacle::new(Shape::Ball { radius: 0.06 }, Xf::from_iso(&Iso::from_translation(at_mid))));
    let ball = CollisionChecker::new(g.clone(), env, 0.0);
    let motion = MotionValidator::new(&ball, 0.03);
    let off = |d0: f64, d1: f64| {
        let mut q = mid.clone();
        q[0] += d0;
        q[1] += d1;
        q
    };
    let (a, b, c, d) = (off(-0.5, 0.0), off(0.0, -0.8), off(0.5, 0.0), off(0.15, -0.8));
    let mut wiggle = vec![a.clone(), b.clone(), c.clone(), d.clone()];
    assert!(wiggle.iter().all(|q| ball.is_free(q)), "waypoints free");
    assert!(wiggle.windows(2).all(|w| motion.edge_valid(&w[0], &w[1])), "edges free");
    assert!(!motion.edge_valid(&a, &c) && motion.edge_valid(&a, &d), "the construction");
    simplify::reduce_vertices(&mut wiggle, &motion);
    assert_eq!(wiggle, vec![a, d]);
    // A zigzag in free space goes straight from end to end.
    let free = CollisionChecker::new(g, Environment::default(), 0.0);
    let motion = MotionValidator::new(&free, 0.03);
    let mut zigzag: Vec<Vec<f64>> = (0..10)
        .map(|i| {
            let t = i as f64 / 9.0;
            let side = if i % 2 == 0 { 0.15 } else { -0.15 };
            vec![0.8 * t, 0.3 + side, 0.0, -1.8 + 0.3 * t, side, 1.9, FRAC_PI_4]
        })
        .collect();
    let ends = (zigzag[0].clone(), zigzag[9].clone());
    simplify::reduce_vertices(&mut zigzag, &motion);
    assert_eq!(zigzag, vec![ends.0, ends.1]);
}

/// The motion validator's verdicts do not depend on batching: every edge gets the same answer from a checker
/// that checks eight configurations (and their clearances) at once and from the same checker one configuration
/// at a time, in both of the validator's modes (proved by clearances, and sampled). The one-by-one checker
/// cannot inflate the robot, so its validator proves every edge by advancement: where the batched one proves
/// an edge by swept samples instead, the two must still agree.
#[test]
fn edges_get_the_same_verdict_batched_or_one_by_one() {
    use kitchen_sim::collision::checker::Clearances;
    use kitchen_sim::motion::ValidityChecker;
    struct OneByOne<'a>(&'a CollisionChecker);
    impl ValidityChecker for OneByOne<'_> {
        fn is_valid(&self, q: &[f64]) -> bool {
            self.0.is_free(q)
        }
        fn lever_arms(&self) -> Option<&[f64]> {
            self.0.lever_arms()
        }
        fn has_clearance(&self) -> bool {
            true
        }
        fn link_clearances(&self, q: &[f64], cap: f32, out: &mut Clearances) -> bool {
            self.0.link_clearances(q, cap, out)
        }
        fn self_pairs(&self) -> &[(u16, u16)] {
            ValidityChecker::self_pairs(self.0)
        }
    }
    let m = panda();
    let g = RobotGeometry::new(&m, 0.04, None).unwrap();
    let space = JointSpace::new(&g.limits);
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let mut env = Environment::default();
    for i in 0..8 {
        // Around the arm, clear of its shoulder.
        let (r, phi) = (rng.random_range(0.4..0.8), rng.random_range(-PI..PI));
        let at = DVec3::new(r * phi.cos(), r * phi.sin(), rng.random_range(0.0..1.0));
        let half = Vec3A::new(rng.random_range(0.03..0.2), rng.random_range(0.03..0.2), rng.random_range(0.03..0.2));
        env.push(format!("box {i}"), Obstacle::new(Shape::Box { half }, Xf::from_iso(&Iso::from_translation(at))));
    }
    let checker = CollisionChecker::new(g, env, 0.01);
    let one = OneByOne(&checker);
    let (batched, single) = (MotionValidator::new(&checker, 0.03), MotionValidator::new(&one, 0.03));
    let (sb, so) = (SampledOnly(&checker), SampledOnly(&one));
    let (sampled_batched, sampled_single) = (MotionValidator::new(&sb, 0.03), MotionValidator::new(&so, 0.03));
    let (mut a, mut b) = (vec![0.0; 7], vec![0.0; 7]);
    let (mut valid, mut invalid) = (0, 0);
    for _ in 0..3000 {
        space.sample(&mut rng, &mut a);
        space.sample(&mut rng, &mut b);
        let len = rng.random_range(0.05..3.0) / JointSpace::distance(&a, &b).max(1e-9);
        for (y, x) in b.iter_mut().zip(&a) {
            *y = x + (*y - x) * len.min(1.0);
        }
        if !checker.is_free(&a) || !checker.is_free(&b) {
            continue;
        }
        let v = batched.edge_valid(&a, &b);
        assert_eq!(v, single.edge_valid(&a, &b), "{a:?} -> {b:?}");
        assert_eq!(sampled_batched.edge_valid(&a, &b), sampled_single.edge_valid(&a, &b), "{a:?} -> {b:?}");
        if v { valid += 1 } else { invalid += 1 }
    }
    assert!(valid > 300 && invalid > 100, "{valid} valid and {invalid} invalid edges: both kinds tested");
}

#[test]
fn motionbenchmaker_paths_are_valid_when_rechecked() {
    let Some(dir) = Some(root().join("../shared/bench/mbm")).filter(|d| d.exists()) else { return };
    let m = panda();
    let g = RobotGeometry::new(&m, 0.04, None).unwrap();
    let space = JointSpace::new(&g.limits);
    for f in ["table_pick.json", "bookshelf_small.json", "box.json"] {
        let set = ProblemSet::load(dir.join(f), 7).unwrap();
        for p in set.problems.iter().take(8) {
            if !space.contains(&p.start) || !space.contains(&p.goal) {
                continue;
            }
            let checker = CollisionChecker::new(g.clone(), p.environment(), 0.0);
            if !checker.is_free(&p.start) || !checker.is_free(&p.goal) {
                continue;
            }
            let path = plan(PlannerKind::RrtConnect, &checker, &p.start, &p.goal, p.id, true);
            check_path(&checker, &space, &path, &p.start, &p.goal, 0.03);
        }
    }
}

#[test]
fn problem_files_with_errors_name_the_field() {
    let d = std::env::temp_dir().join(format!("kitchen-sim-mbm-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let cases = [
        (
            r#"{"scene":"s","joint_order":["a","b","c","d","e","f","g"],"problems":[{"id":1,"start":[0,0,0,0,0,0,0],"goal":[0,0,0,0,0,0],"obstacles":[]}]}"#,
            "problems[0].goal",
        ),
        (
            r#"{"scene":"s","joint_order":["a","b","c","d","e","f","g"],"problems":[{"id":1,"start":[0,0,0,0,0,0,0],"goal":[0,0,0,0,0,0,0],"obstacles":[{"type":"sphere","center":[0,0,0],"radius":-1}]}]}"#,
            "problems[0].obstacles[0].radius",
        ),
        (
            r#"{"scene":"s","joint_order":["a","b","c","d","e","f","g"],"problems":[{"id":1,"start":[0,0,0,0,0,0,0],"goal":[0,0,0,0,0,0,0],"obstacles":[{"type":"box","center":[0,0,0],"rotation":[1,0,0,0,1,0,0,0,2],"half_extents":[1,1,1]}]}]}"#,
            "problems[0].obstacles[0].rotation",
        ),
        (r#"{"scene":"s","joint_order":["a"],"problems":[]}"#, "joint_order"),
        (
            r#"{"scene":"s","joint_order":["a","b","c","d","e","f","g"],"problems":[{"id":1,"start":[0,0,0,0,0,0,0],"goal":[0,0,0,0,0,0,0],"obstacles":[{"type":"cone"}]}]}"#,
            "line 1",
        ),
        (r#"{"scene": "s", "joint_order": ["#, "EOF"),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let p = d.join(format!("bad{i}.json"));
        std::fs::write(&p, text).unwrap();
        let e = ProblemSet::load(&p, 7).unwrap_err().to_string();
        assert!(e.contains(want) && e.contains(&format!("bad{i}.json")), "{e}");
    }
}

// ---- the kitchen ----------------------------------------------------------------------------------------

#[test]
fn a_kitchen_query_is_solved_home_to_a_pregrasp_at_the_spam_box() {
    let scene = Scene::load(root().join("scenes/kitchen/scene.toml")).unwrap();
    let m = panda();
    // A base pose in front of the range, facing the kitchen (-x); the arm root sits `mount` ahead of it.
    let base = Iso::new(DVec3::new(0.8, 0.55, 0.0), DQuat::from_rotation_z(PI));
    let mount = scene.spec.robot.base.mount;
    let arm_root = base * Iso::from_translation(DVec3::from_array(mount));
    let prims = scene.world_primitives(|_| 0.0, |name| scene.object(name).map(|o| o.pose.iso()));
    let env = environment_from(&prims, &arm_root);
    let chassis = scene.spec.robot.base.chassis;
    let chassis_pose = Iso::from_translation(
        DVec3::new(0.0, 0.0, scene.spec.robot.base.clearance + chassis[2] / 2.0) - DVec3::from_array(mount),
    );
    let g = RobotGeometry::new(&m, 0.04, Some((chassis_pose, chassis))).unwrap();
    let checker = CollisionChecker::new(g, env, 0.01);
    let home = scene.spec.robot.home.clone();
    assert!(checker.is_free(&home), "home is free: {:?}", checker.contact(&home));
    // Side pre-grasp 10 cm back from the spam box (yaw pi/4): approach along the box's -y face normal, fingers
    // across its 5 cm side.
    let approach = DVec3::new(-FRAC_PI_4.cos(), FRAC_PI_4.sin(), 0.0);
    let fingers = DVec3::new(FRAC_PI_4.cos(), FRAC_PI_4.sin(), 0.0);
    let rot = DQuat::from_mat3(&DMat3::from_cols(fingers.cross(approach), fingers, approach));
    // The fingertips take the upper part of the box, so that the hand clears the countertop.
    let spam = scene.object("spam_box").unwrap();
    let grip = DVec3::from_array(spam.pose.xyz) + DVec3::new(0.0, 0.0, spam.size[2] / 2.0 - 0.02);
    let tcp_world = Iso::new(grip - approach * 0.10, rot);
    let target = arm_root.inverse() * tcp_world;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let goal = solve_ik(&m.chain, &target, &home, &IkOptions::default(), &mut rng, Some(&checker))
        .expect("a collision-free IK solution")
        .q;
    let path = plan(PlannerKind::RrtConnect, &checker, &home, &goal, 9, true);
    let space = JointSpace::new(&checker.robot().limits);
    check_path(&checker, &space, &path, &home, &goal, 0.03);
}

/// `bench motion` on the first eight box problems with `args`: the problem rows of its JSON output (None
/// without ../shared).
fn bench_motion_rows(tag: &str, args: &[&str]) -> Option<Vec<serde_json::Value>> {
    let rows = bench_motion_rows_of(tag, "box.json", &(0..8).collect::<Vec<_>>(), args)?;
    assert!(rows.len() >= 6, "{} problem rows", rows.len());
    Some(rows)
}

/// `bench motion` on the problems at `indices` of a MotionBenchMaker file with `args`: the problem rows of its
/// JSON output (None without ../shared).
fn bench_motion_rows_of(tag: &str, file: &str, indices: &[usize], args: &[&str]) -> Option<Vec<serde_json::Value>> {
    let dir = Some(root().join("../shared/bench/mbm")).filter(|d| d.exists())?;
    let mut set: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join(file)).unwrap()).unwrap();
    let all = set["problems"].as_array().unwrap().clone();
    set["problems"] = indices.iter().map(|&i| all[i].clone()).collect();
    let file = std::env::temp_dir().join(format!("kitchen-sim-{tag}-{}.json", std::process::id()));
    std::fs::write(&file, set.to_string()).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_kitchen-sim"))
        .current_dir(root())
        .args(["bench", "motion", "--kitchen", "none", "--json"])
        .args(args)
        .arg(&file)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&file);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .filter(|v: &serde_json::Value| v.get("id").is_some())
        .collect();
    Some(rows)
}

/// MotionBenchMaker's problems are checked with the robot they were made with: its sets' (old) joint limits and
/// VAMP's sphere model accept the goals that VAMP and OMPL accept and refuse table_pick 41, the one goal in
/// collision; the kitchen's Panda (current limits, capsules) refuses two goals at joint 4's old limit.
#[test]
fn motionbenchmaker_problems_are_checked_with_the_robot_they_were_made_for() {
    // The problems' ids count from 1.
    let at: Vec<usize> = [31, 41, 49, 50, 60].iter().map(|id| id - 1).collect();
    let Some(rows) = bench_motion_rows_of("mbm-robot", "table_pick.json", &at, &[]) else { return };
    let valid = |rows: &[serde_json::Value], id: usize| {
        let r = rows
            .iter()
            .find(|r| r["id"].as_str() == Some(id.to_string().as_str()))
            .unwrap_or_else(|| panic!("no row {id}"));
        (r["valid"] == true, r["invalid_reason"].as_str().unwrap_or("").to_string())
    };
    for id in [31, 49, 50, 60] {
        assert!(valid(&rows, id).0, "table_pick {id}: {:?}", valid(&rows, id));
    }
    let (ok, why) = valid(&rows, 41);
    assert!(!ok && why.contains("goal in collision"), "table_pick 41: {why}");
    let current =
        bench_motion_rows_of("kitchen-robot", "table_pick.json", &at, &["--urdf", "assets/franka_panda/panda.urdf"])
            .expect("../shared is there");
    for id in [31, 49] {
        let (ok, why) = valid(&current, id);
        assert!(!ok && why.contains("joint limits"), "table_pick {id} with the current limits: {why}");
    }
}

/// `bench motion --lanes` runs the batched checks on the lanes named, and the paths (lengths, simplified
/// lengths, waypoints, edges) are the same on each the CPU offers: the lanes change the speed, never a plan.
#[test]
fn bench_motion_gives_the_same_paths_on_every_lane_type() {
    let Some(reference) = bench_motion_rows("lanes-build", &["--repeat", "1", "--simplify", "--lanes", "build"]) else {
        return;
    };
    let key = |rows: &[serde_json::Value]| -> Vec<String> {
        rows.iter()
            .map(|r| {
                format!("{} {} {} {} {}", r["id"], r["length"], r["length_simplified"], r["waypoints"], r["edges"])
            })
            .collect()
    };
    assert!(reference.iter().any(|r| r["solved"] == true), "something solved");
    #[cfg(target_arch = "x86_64")]
    let cpu = |f: &str| {
        use std::arch::is_x86_feature_detected as has;
        has!("avx") && (f != "avx512" || has!("avx512f") && has!("avx512dq"))
    };
    #[cfg(not(target_arch = "x86_64"))]
    let cpu = |_: &str| false;
    for lanes in ["avx", "avx512"] {
        if !cpu(lanes) {
            continue;
        }
        let rows = bench_motion_rows(&format!("lanes-{lanes}"), &["--repeat", "1", "--simplify", "--lanes", lanes])
            .expect("../shared is there");
        assert_eq!(key(&rows), key(&reference), "--lanes {lanes}: other paths than the build's lanes");
    }
}

/// `bench motion --repeat` plans each problem again from scratch and must get the same path every time (the
/// seed drives every choice); its time is the fastest run, never slower than the first. The whole call (set-up,
/// planning and simplification timed as one) takes at least as long as the fastest planning.
#[test]
fn bench_motion_repeats_give_the_same_paths() {
    let Some(rows) = bench_motion_rows("repeat", &["--repeat", "3", "--simplify"]) else { return };
    for r in &rows {
        assert_eq!(r["solved"], true, "{r}");
        assert_eq!(r["repeatable"], true, "{r}");
        let (plan, first, whole) =
            (r["plan_us"].as_f64().unwrap(), r["plan_us_first"].as_f64().unwrap(), r["whole_us"].as_f64().unwrap());
        assert!(plan <= first, "{r}");
        assert!(whole.is_finite() && whole >= plan, "{r}");
    }
}

/// `--max-iterations` bounds each planning run: with a budget of two iterations, problems whose straight
/// line is blocked are not solved (and are not planned again for timing).
#[test]
fn bench_motion_stops_at_its_iteration_budget() {
    let Some(rows) = bench_motion_rows("budget", &["--max-iterations", "2", "--planner", "rrt"]) else { return };
    let unsolved: Vec<_> = rows.iter().filter(|r| r["valid"] == true && r["solved"] == false).collect();
    assert!(unsolved.len() >= 4, "{} of {} not solved within 2 iterations", unsolved.len(), rows.len());
    for r in unsolved {
        assert_eq!(r["plan_us"], r["plan_us_first"], "{r}");
    }
}
