//! Trajectory optimization with clarabel.
//!
//! - [`seed_program`]: the seed project's program, a convex QP: N waypoints, minimize the sum of squared
//!   differences between neighbours, `q_0 = start` (zero cone), `|q_{N-1} - goal| <= tolerance * range` per
//!   joint and the joint limits (nonnegative cones). It knows no obstacles.
//! - [`optimize`]: collision-aware sequential convex programming ([`scp`]) from an initial path (the straight
//!   line, or a sampling-based planner's simplified path resampled to N waypoints), keeping a safety distance
//!   from every obstacle at the waypoints and between them, and checked independently at fine resolution.
//!
//! The result is a geometric path; [`crate::motion::trajectory::time_parameterize`] times it within the
//! Panda's velocity and acceleration limits.

pub mod distance;
pub mod qp;
pub mod scp;

use crate::collision::CollisionChecker;
use crate::motion::JointSpace;
use crate::robot::chain::Chain;

use qp::{Qp, QpError};

/// Why no trajectory came back.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TrajoptError {
    #[error("infeasible: {0}")]
    Infeasible(String),
    #[error("the QP solver failed: {0}")]
    Solver(String),
    #[error("bad request: {0}")]
    BadRequest(String),
}

/// Knobs of the optimizer.
#[derive(Clone, Debug)]
pub struct TrajoptOptions {
    /// Waypoints, start and goal included.
    pub waypoints: usize,
    /// Distance to keep from every obstacle (m).
    pub safety: f64,
    /// Distances are linearized up to `safety + check_distance` (m).
    pub check_distance: f64,
    /// Initial half-width of the trust region (rad).
    pub trust_region: f64,
    /// Initial penalty on violations, and the largest it may grow to.
    pub penalty: f64,
    pub max_penalty: f64,
    /// Most QPs solved.
    pub max_iterations: usize,
    /// Relative merit improvement below which an inner loop stops.
    pub tolerance: f64,
    /// Total remaining violation (m) that counts as none.
    pub violation_tolerance: f64,
    /// Weight of the sum of squared second differences (accelerations) in the optimizer's objective, beside
    /// the seed's sum of squared first differences.
    pub acceleration_weight: f64,
    /// Largest change of a joint between neighbouring waypoints (rad); `None`: unbounded.
    pub max_step: Option<f64>,
    /// Rounds of samples added inside segments that the independent check finds in collision.
    pub refinements: usize,
    /// Resolution of the final independent check (rad).
    pub check_resolution: f64,
}

impl Default for TrajoptOptions {
    fn default() -> Self {
        TrajoptOptions {
            waypoints: 50,
            safety: 0.02,
            check_distance: 0.03,
            trust_region: 0.3,
            penalty: 10.0,
            max_penalty: 1e4,
            max_iterations: 40,
            tolerance: 1e-2,
            violation_tolerance: 1e-4,
            acceleration_weight: 1.0,
            max_step: None,
            refinements: 3,
            check_resolution: 0.01,
        }
    }
}

/// An optimized path and how the optimization went.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TrajoptResult {
    pub path: Vec<Vec<f64>>,
    /// SCP iterations and QPs solved.
    pub iterations: usize,
    pub qp_solves: usize,
    /// Rounds of samples added where the independent check found a segment in collision.
    pub refinements: usize,
    /// No collision-free optimum was found; the (free) initial path came back unchanged.
    pub kept_initial: bool,
    /// Sum of squared joint differences between neighbouring waypoints.
    pub smoothness: f64,
    /// Joint-space length.
    pub length: f64,
    /// Remaining hinge violation of the safety distance (m, summed).
    pub violation: f64,
    /// Smallest robot-obstacle distance found at the constrained samples (waypoints, points added in segments) (m).
    pub min_distance: f64,
    /// Whether the whole path is free for the collision checker at `check_resolution`.
    pub collision_free: bool,
    pub seconds: f64,
}

/// Why a goal box cannot meet the joint limits, if it cannot.
fn goal_box(space: &JointSpace, goal: &[f64], tolerance: f64) -> Result<Vec<(f64, f64)>, TrajoptError> {
    let mut boxes = Vec::new();
    for (j, g) in goal.iter().enumerate() {
        let (lo, hi) = (space.lower[j], space.upper[j]);
        let tol = tolerance * (hi - lo);
        let (a, b) = ((g - tol).max(lo), (g + tol).min(hi));
        if a > b {
            return Err(TrajoptError::Infeasible(format!(
                "joint {}: the goal {g:.4} +- {tol:.4} lies outside the joint's limits [{lo:.4}, {hi:.4}]",
                j + 1
            )));
        }
        boxes.push((a, b));
    }
    Ok(boxes)
}

/// The seed project's program: `waypoints` configurations from `start` to within `tolerance` (a fraction of
/// each joint's range) of `goal`, minimizing the sum of squared neighbour differences, within the joint
/// limits. Returns the waypoints and the solver's iteration count.
pub fn seed_program(
    limits: &[(f64, f64)],
    start: &[f64],
    goal: &[f64],
    waypoints: usize,
    tolerance: f64,
) -> Result<(Vec<Vec<f64>>, u32), TrajoptError> {
    let d = start.len();
    if waypoints < 2 || goal.len() != d || limits.len() != d {
        return Err(TrajoptError::BadRequest(format!(
            "{waypoints} waypoints, a start of {d} joints, a goal of {}, {} limits",
            goal.len(),
            limits.len()
        )));
    }
    if start.iter().chain(goal).any(|v| !v.is_finite()) || !(tolerance >= 0.0 && tolerance.is_finite()) {
        return Err(TrajoptError::BadRequest("start, goal and tolerance must be finite".into()));
    }
    let space = JointSpace::new(limits);
    if !space.contains(start) {
        return Err(TrajoptError::Infeasible("the start is outside the joint limits".into()));
    }
    let boxes = goal_box(&space, goal, tolerance)?;
    let var = |i: usize, j: usize| i * d + j;
    let mut qp = Qp::new(waypoints * d);
    for i in 0..waypoints - 1 {
        for j in 0..d {
            qp.add_square_difference(var(i, j), var(i + 1, j), 1.0);
        }
    }
    for (j, s) in start.iter().enumerate() {
        qp.eq(vec![(var(0, j), 1.0)], *s);
    }
    for (j, (a, b)) in boxes.iter().enumerate() {
        qp.bounds(var(waypoints - 1, j), *a, *b);
    }
    for i in 1..waypoints - 1 {
        for j in 0..d {
            qp.bounds(var(i, j), space.lower[j], space.upper[j]);
        }
    }
    let sol = qp.solve().map_err(|e| match e {
        QpError::Infeasible => TrajoptError::Infeasible("clarabel found the constraints infeasible".into()),
        QpError::Solver(m) => TrajoptError::Solver(m),
    })?;
    Ok(((0..waypoints).map(|i| sol.x[i * d..(i + 1) * d].to_vec()).collect(), sol.iterations))
}

/// A path resampled to `n` waypoints on the same polyline: when it has fewer than `n` vertices, all of them
/// are kept (so the resampled path is the same curve, as free as the original) and the others spread over its
/// edges in proportion to their lengths; otherwise points evenly spaced by arc length (ends kept).
pub fn resample(path: &[Vec<f64>], n: usize) -> Vec<Vec<f64>> {
    let total = JointSpace::path_length(path);
    if path.len() < 2 || total <= 1e-12 || n < 2 {
        return vec![path[0].clone(); n.max(2)];
    }
    let lengths: Vec<f64> = path.windows(2).map(|w| JointSpace::distance(&w[0], &w[1])).collect();
    let edges = lengths.len();
    let mut out = Vec::with_capacity(n);
    let mut q = vec![0.0; path[0].len()];
    if edges < n {
        // Each edge gets one segment; each further one goes to the edge whose segments are longest.
        let mut count = vec![1usize; edges];
        for _ in edges..n - 1 {
            let e = (0..edges)
                .max_by(|&a, &b| {
                    (lengths[a] / count[a] as f64).total_cmp(&(lengths[b] / count[b] as f64)).then(b.cmp(&a))
                })
                .expect("an edge");
            count[e] += 1;
        }
        for (e, &c) in count.iter().enumerate() {
            out.push(path[e].clone());
            for k in 1..c {
                JointSpace::interpolate(&path[e], &path[e + 1], k as f64 / c as f64, &mut q);
                out.push(q.clone());
            }
        }
        out.push(path[edges].clone());
        return out;
    }
    let mut cum = vec![0.0];
    for l in &lengths {
        cum.push(cum.last().expect("non-empty") + l);
    }
    for k in 0..n - 1 {
        let s = total * k as f64 / (n - 1) as f64;
        let seg = cum.partition_point(|c| *c <= s).clamp(1, path.len() - 1);
        let (a, b) = (cum[seg - 1], cum[seg]);
        let u = if b > a { ((s - a) / (b - a)).clamp(0.0, 1.0) } else { 1.0 };
        JointSpace::interpolate(&path[seg - 1], &path[seg], u, &mut q);
        out.push(q.clone());
    }
    out.push(path[edges].clone());
    out
}

/// Optimizes from an initial path (its first and last waypoints are the start and the goal, kept exactly).
pub fn optimize(
    checker: &CollisionChecker,
    chain: &Chain,
    init: &[Vec<f64>],
    opts: &TrajoptOptions,
) -> Result<TrajoptResult, TrajoptError> {
    if init.len() < 2 || opts.waypoints < 3 {
        return Err(TrajoptError::BadRequest(
            "an initial path of two waypoints or more, and 3 waypoints or more".into(),
        ));
    }
    let space = JointSpace::new(&checker.robot().limits);
    let (start, goal) = (&init[0], init.last().expect("two or more"));
    if !space.contains(start) || !space.contains(goal) {
        return Err(TrajoptError::Infeasible("the start or the goal is outside the joint limits".into()));
    }
    scp::optimize(checker, chain, resample(init, opts.waypoints), opts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resampling_keeps_the_vertices_and_spaces_evenly() {
        let p = vec![vec![0.0, 0.0], vec![1.0, 0.0], vec![1.0, 3.0]];
        let r = resample(&p, 5);
        assert_eq!(r.len(), 5);
        assert_eq!(r[0], p[0]);
        assert_eq!(r[1], p[1]);
        assert_eq!(r[4], p[2]);
        for w in r.windows(2) {
            assert!((JointSpace::distance(&w[0], &w[1]) - 1.0).abs() < 1e-12);
        }
        // More vertices than waypoints: evenly by arc length, ends kept.
        let line: Vec<Vec<f64>> = (0..=10).map(|k| vec![k as f64 * 0.1, 0.0]).collect();
        let r = resample(&line, 3);
        assert_eq!(r.len(), 3);
        assert_eq!((&r[0], &r[2]), (&line[0], &line[10]));
        assert!((r[1][0] - 0.5).abs() < 1e-12 && r[1][1] == 0.0, "{r:?}");
    }
}
