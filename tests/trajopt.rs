//! Trajectory optimization: the seed's QP against its closed form, its constraints and an infeasible request;
//! a straight line through an obstacle optimized into a collision-free path (checked independently); the timed
//! result within the Panda's limits.

mod common;
use common::root;

use kitchen_sim::collision::{CollisionChecker, Environment, Obstacle, RobotGeometry, Shape, Vec3A, Xf};
use kitchen_sim::math::{DVec3, Iso};
use kitchen_sim::motion::trajectory::{Limits, time_parameterize_smooth};
use kitchen_sim::motion::{JointSpace, MotionValidator, SampledOnly};
use kitchen_sim::robot::RobotModel;
use kitchen_sim::trajopt::{TrajoptError, TrajoptOptions, optimize, seed_program};

fn panda() -> RobotModel {
    RobotModel::load(root().join("assets/franka_panda/panda.urdf")).unwrap()
}

fn limits(m: &RobotModel) -> Vec<(f64, f64)> {
    m.limits().map(|l| (l.lower, l.upper)).collect()
}

#[test]
fn the_seed_qp_without_obstacles_is_the_closed_form() {
    let m = panda();
    let lim = limits(&m);
    let start = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
    let goal = [1.2, 0.3, -0.4, -1.5, 0.6, 2.2, -0.3];
    for tolerance in [0.0, 0.01] {
        let (path, _) = seed_program(&lim, &start, &goal, 50, tolerance).unwrap();
        assert_eq!(path.len(), 50);
        // The optimum ends at the point of the goal box nearest the start, and spaces the waypoints evenly
        // on the straight line to it.
        let end: Vec<f64> = (0..7)
            .map(|j| {
                let tol = tolerance * (lim[j].1 - lim[j].0);
                start[j].clamp(goal[j] - tol, goal[j] + tol)
            })
            .collect();
        for (i, q) in path.iter().enumerate() {
            let t = i as f64 / 49.0;
            for j in 0..7 {
                let expect = start[j] + t * (end[j] - start[j]);
                assert!(
                    (q[j] - expect).abs() < 1e-6,
                    "tolerance {tolerance}, waypoint {i}, joint {j}: {} vs {expect}",
                    q[j]
                );
            }
        }
        // Every constraint holds.
        for j in 0..7 {
            assert!((path[0][j] - start[j]).abs() < 1e-8);
            let tol = tolerance * (lim[j].1 - lim[j].0);
            assert!((path[49][j] - goal[j]).abs() <= tol + 1e-8);
            assert!(path.iter().all(|q| q[j] >= lim[j].0 - 1e-8 && q[j] <= lim[j].1 + 1e-8));
        }
    }
}

#[test]
fn an_infeasible_request_is_reported_with_its_reason() {
    let m = panda();
    let lim = limits(&m);
    let start = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
    let mut goal = start;
    goal[3] = 0.5; // joint 4 only reaches -0.0698
    match seed_program(&lim, &start, &goal, 50, 0.01) {
        Err(TrajoptError::Infeasible(why)) => assert!(why.contains("joint 4") && why.contains("limits"), "{why}"),
        other => panic!("expected infeasible, got {other:?}"),
    }
    assert!(matches!(seed_program(&lim, &start, &goal[..3], 50, 0.01), Err(TrajoptError::BadRequest(_))));
}

/// The arm sweeping its shoulder from one side to the other with a box in the way.
fn blocked_query() -> (RobotModel, CollisionChecker, Vec<f64>, Vec<f64>) {
    let m = panda();
    let geometry = RobotGeometry::new(&m, 0.04, None).unwrap();
    let mut env = Environment::default();
    let block = Xf::from_iso(&Iso::from_translation(DVec3::new(0.55, 0.0, 0.3)));
    env.push("block", Obstacle::new(Shape::Box { half: Vec3A::new(0.08, 0.12, 0.12) }, block));
    let checker = CollisionChecker::new(geometry, env, 0.0);
    let start = vec![-1.2, 0.55, 0.0, -1.6, 0.0, 2.15, 0.785];
    let goal = vec![1.2, 0.55, 0.0, -1.6, 0.0, 2.15, 0.785];
    (m, checker, start, goal)
}

#[test]
fn a_straight_line_through_an_obstacle_comes_back_collision_free() {
    let (m, checker, start, goal) = blocked_query();
    assert!(checker.is_free(&start) && checker.is_free(&goal), "the ends are free");
    let line = vec![start.clone(), goal.clone()];
    // Sampled at 0.005 rad and 5 mm, not advanced: independent of the validator inside the optimizer.
    let sampled = SampledOnly(&checker);
    let fine = MotionValidator::new(&sampled, 0.005);
    assert!(!fine.path_valid(&line), "the straight line passes through the block");
    let r = optimize(&checker, &m.chain, &line, &TrajoptOptions::default()).unwrap();
    assert_eq!(r.path.first(), Some(&start), "the start is kept");
    assert_eq!(r.path.last(), Some(&goal), "the goal is kept");
    assert!(r.collision_free, "collision-free: {r:?}");
    // Independently, at a finer resolution than the optimizer's own check.
    assert!(fine.path_valid(&r.path), "the fine check agrees");
    assert!(r.min_distance > 0.0);
    // Timed within the Panda's limits.
    let lim = Limits {
        velocity: m.limits().map(|l| l.velocity).collect(),
        acceleration: m.accel_limits.clone(),
        horizon: f64::INFINITY,
    };
    let traj = time_parameterize_smooth(&r.path, &lim, 1.0 / 240.0);
    let (rv, ra) = traj.limit_ratios(&lim.velocity, &lim.acceleration);
    assert!(rv <= 1.0 + 1e-9, "velocity ratio {rv}");
    assert!(ra <= 1.0 + 0.02, "acceleration ratio {ra}");
    assert_eq!(traj.q.last(), r.path.last());
    // The timed motion itself (the spline between the waypoints) stays collision-free and within the limits.
    let space = JointSpace::new(&checker.robot().limits);
    assert!(traj.q.iter().all(|q| space.contains(q) && checker.is_free(q)), "every timed sample is free");
}
