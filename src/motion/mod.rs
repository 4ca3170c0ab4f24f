//! Sampling-based motion planning in the arm's joint space, in OMPL's shape: a planner knows only a
//! [`JointSpace`] (limits, distance, interpolation, sampling), a [`ValidityChecker`] and a [`MotionValidator`]
//! (`validator`: edges proved free by conservative advancement from both ends, or sampled at a fixed
//! resolution in bisection order; early exit). Planners ([`Rrt`], [`RrtConnect`], [`RrtStar`]) share one
//! trait, grow trees of `nodes` (nearest neighbours by scan or k-d tree) and report the same statistics;
//! [`simplify`] shortens their paths. IK ([`ik`]) and straight Cartesian moves ([`ik::cartesian_path`]) turn
//! poses into configurations.

pub mod ik;
mod nodes;
pub mod problems;
mod rrt;
mod rrt_connect;
mod rrt_star;
pub mod simplify;
pub mod trajectory;
mod validator;

use std::time::Duration;

use rand::RngCore;
use rand_chacha::ChaCha8Rng;

pub use rrt::Rrt;
pub use rrt_connect::RrtConnect;
pub use rrt_star::RrtStar;
pub use validator::{DEFAULT_MAX_STEP, MIN_ADVANCE, MotionValidator};

pub(crate) use nodes::{Nodes, steer};

use crate::collision::CollisionChecker;
use crate::collision::checker::Clearances;

/// A joint-space path: waypoints joined by straight segments.
pub type Path = Vec<Vec<f64>>;

/// Decides whether a configuration is valid.
pub trait ValidityChecker {
    fn is_valid(&self, q: &[f64]) -> bool;
    /// Which of up to [`BATCH`] configurations are valid (`qs`: one after another, `dof` values each): bit `i`
    /// for configuration `i`, the answers of [`ValidityChecker::is_valid`]. Checkers that compute several
    /// together (on SIMD lanes) override it.
    fn valid_mask(&self, dof: usize, qs: &[f64]) -> u32 {
        valid_one_by_one(self, dof, qs)
    }
    /// [`ValidityChecker::valid_mask`] for configurations that must stay valid while the robot moves `reach`
    /// either way (in the edge's parameter) along an edge whose joint change is `step` (see
    /// [`CollisionChecker::free_mask_swept`]), if this checker can tell: a set bit proves every configuration
    /// within `reach` of that sample valid, a clear one proves nothing. The answers of a stricter checker,
    /// never of a laxer one.
    fn valid_mask_swept(&self, _dof: usize, _qs: &[f64], _step: &[f64], _reach: f64) -> Option<u32> {
        None
    }
    /// Whether every configuration of `qs` (at most [`BATCH`], `dof` values each) is valid: what
    /// [`ValidityChecker::valid_mask`] says of all of them, which a batching checker can say sooner (it may
    /// stop at the first invalid one).
    fn all_valid(&self, dof: usize, qs: &[f64]) -> bool {
        let n = qs.len().checked_div(dof).unwrap_or(0).min(BATCH);
        self.valid_mask(dof, qs) == (1 << n) - 1
    }
    /// [`ValidityChecker::all_valid`] of the configurations along the edge `a -> b` at parameters `ts` (at most
    /// [`BATCH`]), each as [`JointSpace::along`] places it.
    fn all_valid_along(&self, a: &[f64], b: &[f64], ts: &[f64]) -> bool {
        self.all_valid(a.len(), &configurations_along(a, b, ts))
    }
    /// [`ValidityChecker::valid_mask_swept`] of the configurations along `a -> b` at `ts`, as
    /// [`ValidityChecker::all_valid_along`] places them.
    fn valid_mask_swept_along(&self, a: &[f64], b: &[f64], ts: &[f64], step: &[f64], reach: f64) -> Option<u32> {
        self.valid_mask_swept(a.len(), &configurations_along(a, b, ts), step, reach)
    }
    /// For each joint, a bound on the distance from the joint's origin to any point of the robot it moves, so
    /// also on how far such a point moves per radian of that joint (m/rad): lets the motion validator bound
    /// the Cartesian gap between checked samples, and the acceleration of points along an edge.
    fn lever_arms(&self) -> Option<&[f64]> {
        None
    }
    /// Whether this checker gives per-link clearances ([`ValidityChecker::link_clearances`]); if not, edges are
    /// sampled at fixed spacing.
    fn has_clearance(&self) -> bool {
        false
    }
    /// Clearance lower bounds and lever arms at `q` (see [`CollisionChecker::link_clearances`]).
    fn link_clearances(&self, _q: &[f64], _cap: f32, _out: &mut Clearances) -> bool {
        false
    }
    /// [`ValidityChecker::link_clearances`] for up to [`BATCH`] configurations (`qs`: one after another, `dof`
    /// values each) into `outs` (one each); bit `i` of the result for configuration `i`. Checkers that compute
    /// several together override it.
    fn link_clearances_batch(&self, dof: usize, qs: &[f64], cap: f32, outs: &mut [Clearances]) -> u32 {
        clearances_one_by_one(self, dof, qs, cap, outs)
    }
    /// The self-collision pairs the clearances describe (link indices), in the order `ClosePair::index` uses.
    fn self_pairs(&self) -> &[(u16, u16)] {
        &[]
    }
}

/// [`ValidityChecker::valid_mask`] from [`ValidityChecker::is_valid`], one configuration at a time.
pub fn valid_one_by_one<V: ValidityChecker + ?Sized>(v: &V, dof: usize, qs: &[f64]) -> u32 {
    if dof == 0 {
        return 0;
    }
    qs.chunks_exact(dof).take(BATCH).enumerate().fold(0, |m, (i, q)| m | (v.is_valid(q) as u32) << i)
}

/// [`ValidityChecker::link_clearances_batch`] from [`ValidityChecker::link_clearances`], one at a time.
pub fn clearances_one_by_one<V: ValidityChecker + ?Sized>(
    v: &V,
    dof: usize,
    qs: &[f64],
    cap: f32,
    outs: &mut [Clearances],
) -> u32 {
    if dof == 0 {
        return 0;
    }
    qs.chunks_exact(dof)
        .take(BATCH)
        .zip(outs)
        .enumerate()
        .fold(0, |m, (i, (q, out))| m | (v.link_clearances(q, cap, out) as u32) << i)
}

/// Most configurations in one [`ValidityChecker::valid_mask`] call.
pub const BATCH: usize = crate::collision::lanes::MAX_LANES;

impl ValidityChecker for CollisionChecker {
    fn is_valid(&self, q: &[f64]) -> bool {
        self.is_free(q)
    }

    fn valid_mask(&self, dof: usize, qs: &[f64]) -> u32 {
        self.free_mask(dof, qs)
    }

    fn all_valid(&self, dof: usize, qs: &[f64]) -> bool {
        self.all_free(dof, qs)
    }

    fn all_valid_along(&self, a: &[f64], b: &[f64], ts: &[f64]) -> bool {
        self.all_free_along(a, b, ts)
    }

    fn valid_mask_swept_along(&self, a: &[f64], b: &[f64], ts: &[f64], step: &[f64], reach: f64) -> Option<u32> {
        Some(self.free_mask_swept_along(a, b, ts, step, reach))
    }

    fn valid_mask_swept(&self, dof: usize, qs: &[f64], step: &[f64], reach: f64) -> Option<u32> {
        Some(self.free_mask_swept(dof, qs, step, reach))
    }

    fn lever_arms(&self) -> Option<&[f64]> {
        Some(&self.robot().lever_arms)
    }

    fn has_clearance(&self) -> bool {
        true
    }

    fn link_clearances(&self, q: &[f64], cap: f32, out: &mut Clearances) -> bool {
        CollisionChecker::link_clearances(self, q, cap, out)
    }

    fn link_clearances_batch(&self, dof: usize, qs: &[f64], cap: f32, outs: &mut [Clearances]) -> u32 {
        CollisionChecker::link_clearances_batch(self, dof, qs, cap, outs)
    }

    fn self_pairs(&self) -> &[(u16, u16)] {
        if self.self_collision { &self.robot().self_pairs } else { &[] }
    }
}

/// The configurations along `a -> b` at parameters `ts` (at most [`BATCH`]), one after another, each
/// [`JointSpace::along`].
pub fn configurations_along(a: &[f64], b: &[f64], ts: &[f64]) -> Vec<f64> {
    let dof = a.len();
    let mut qs = vec![0.0; dof * ts.len().min(BATCH)];
    for (q, &t) in qs.chunks_exact_mut(dof.max(1)).zip(ts) {
        JointSpace::along(a, b, t, q);
    }
    qs
}

/// A checker seen through its configuration test alone: the motion validator then samples edges at fixed
/// spacing (joint-space resolution and Cartesian step) instead of advancing by clearances. An independent
/// re-check for paths the advancing validator accepted.
pub struct SampledOnly<'a>(pub &'a dyn ValidityChecker);

impl ValidityChecker for SampledOnly<'_> {
    fn is_valid(&self, q: &[f64]) -> bool {
        self.0.is_valid(q)
    }

    fn valid_mask(&self, dof: usize, qs: &[f64]) -> u32 {
        self.0.valid_mask(dof, qs)
    }

    fn all_valid(&self, dof: usize, qs: &[f64]) -> bool {
        self.0.all_valid(dof, qs)
    }

    fn all_valid_along(&self, a: &[f64], b: &[f64], ts: &[f64]) -> bool {
        self.0.all_valid_along(a, b, ts)
    }

    fn lever_arms(&self) -> Option<&[f64]> {
        self.0.lever_arms()
    }
}

/// Accepts everything (planning without obstacles).
pub struct AlwaysValid;

impl ValidityChecker for AlwaysValid {
    fn is_valid(&self, _q: &[f64]) -> bool {
        true
    }
}

/// The configuration space: a box of joint limits with the Euclidean metric.
#[derive(Clone, Debug)]
pub struct JointSpace {
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl JointSpace {
    pub fn new(limits: &[(f64, f64)]) -> Self {
        JointSpace { lower: limits.iter().map(|l| l.0).collect(), upper: limits.iter().map(|l| l.1).collect() }
    }

    pub fn dof(&self) -> usize {
        self.lower.len()
    }

    pub fn contains(&self, q: &[f64]) -> bool {
        q.len() == self.dof()
            && q.iter().zip(&self.lower).zip(&self.upper).all(|((v, l), u)| *v >= *l - 1e-9 && *v <= *u + 1e-9)
    }

    /// `q` moved into the limits.
    pub fn clamp(&self, q: &[f64]) -> Vec<f64> {
        q.iter().zip(&self.lower).zip(&self.upper).map(|((v, l), u)| v.clamp(*l, *u)).collect()
    }

    /// The diagonal of the box (OMPL's "maximum extent").
    pub fn extent(&self) -> f64 {
        self.lower.iter().zip(&self.upper).map(|(l, u)| (u - l) * (u - l)).sum::<f64>().sqrt()
    }

    /// A uniform sample of the box into `out`: per joint, `lower + (upper - lower) u`, `u` in [0, 1) from the
    /// top 52 bits of one `u64` of `rng`. That is the arithmetic of rand's `random_range(lower..=upper)` for
    /// f64 (`UniformFloat::sample_single_inclusive`), written out so that it inlines without its per-call range
    /// checks: the same draws and the same bits (so the same paths), at a third of the instructions.
    pub fn sample(&self, rng: &mut ChaCha8Rng, out: &mut [f64]) {
        for ((o, &lo), &hi) in out.iter_mut().zip(&self.lower).zip(&self.upper) {
            // 1023 << 52: the exponent of [1, 2).
            let unit = f64::from_bits(rng.next_u64() >> 12 | 1023 << 52) - 1.0;
            *o = unit * (hi - lo) + lo;
        }
    }

    pub fn distance(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
    }

    pub fn interpolate(a: &[f64], b: &[f64], t: f64, out: &mut [f64]) {
        // Zipped (no bounds checks, so it vectorizes); `out` must be as long as `a` (and `b`).
        assert!(out.len() >= a.len() && b.len() >= a.len(), "interpolate: mismatched lengths");
        for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
            *o = x + (y - x) * t;
        }
    }

    /// The configuration at parameter `t` along `a -> b`: [`JointSpace::interpolate`], and `b` itself where `t` is
    /// 1 (an edge's far end is exactly its node, not `a + (b - a)`).
    pub fn along(a: &[f64], b: &[f64], t: f64, out: &mut [f64]) {
        if t == 1.0 {
            out.copy_from_slice(b);
        } else {
            Self::interpolate(a, b, t, out);
        }
    }

    /// Length of a path (sum of segment lengths).
    pub fn path_length(path: &[Vec<f64>]) -> f64 {
        path.windows(2).map(|w| Self::distance(&w[0], &w[1])).sum()
    }
}

/// Budget of a planning query: iterations are deterministic; the time limit is a safety net.
#[derive(Clone, Debug)]
pub struct Budget {
    pub max_iterations: u64,
    pub time_limit: Option<Duration>,
}

impl Default for Budget {
    fn default() -> Self {
        Budget { max_iterations: 200_000, time_limit: Some(Duration::from_secs(10)) }
    }
}

/// What a planner did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlanStats {
    pub iterations: u64,
    pub nodes: u64,
    pub edge_checks: u64,
    pub configuration_checks: u64,
    pub planning_time: Duration,
    pub path_length: f64,
    /// Edges a lazy planner added after the cheap checks whose proof then failed (each cut from its tree with
    /// the subtree below it).
    pub cut_edges: u64,
    /// Search tree edges (both trees), when recorded.
    pub tree_edges: Vec<(Vec<f64>, Vec<f64>)>,
}

/// Why no path was returned.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("the start configuration is invalid: {0}")]
    InvalidStart(String),
    #[error("the goal configuration is invalid: {0}")]
    InvalidGoal(String),
    #[error("no path found within {iterations} iterations")]
    NotFound { iterations: u64 },
    #[error("no path found within the time limit")]
    Timeout,
    #[error("cancelled")]
    Cancelled,
}

/// A query: start, goals (any one will do), budget.
#[derive(Clone, Debug)]
pub struct Query<'q> {
    pub start: &'q [f64],
    pub goals: &'q [Vec<f64>],
    pub budget: Budget,
    /// Keep the search tree's edges in the statistics (for drawing).
    pub record_tree: bool,
    /// Raised (Ctrl-C) to stop the search within a few hundred iterations.
    pub cancel: Option<&'q std::sync::atomic::AtomicBool>,
}

impl Query<'_> {
    /// Why the search must stop now, looked at every few hundred iterations: cancelled, or out of time.
    pub(crate) fn stop(&self, t0: std::time::Instant) -> Option<PlanError> {
        if self.cancel.is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed)) {
            return Some(PlanError::Cancelled);
        }
        self.budget.time_limit.is_some_and(|l| t0.elapsed() > l).then_some(PlanError::Timeout)
    }
}

/// A sampling-based planner.
pub trait Planner {
    fn name(&self) -> &'static str;
    fn solve(
        &mut self,
        space: &JointSpace,
        motion: &MotionValidator<'_>,
        query: &Query<'_>,
        rng: &mut ChaCha8Rng,
    ) -> Result<(Path, PlanStats), PlanError>;
}

/// The planners by name (for command lines).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlannerKind {
    /// The seed's RRT: goal bias 0.2.
    Rrt,
    RrtConnect,
    /// Asymptotically optimal RRT*: improves its path for 3000 iterations, and past them until it has one.
    RrtStar,
}

impl PlannerKind {
    pub fn build(self, space: &JointSpace) -> Box<dyn Planner> {
        match self {
            PlannerKind::Rrt => Box::new(Rrt::new(space)),
            PlannerKind::RrtConnect => Box::new(RrtConnect::new(space)),
            PlannerKind::RrtStar => Box::new(RrtStar::new(space)),
        }
    }
}

/// Checks the query's endpoints; shared by the planners.
/// Checks the start and goals; returns the goals that are collision-free (at least one).
pub(crate) fn check_endpoints<'q>(
    space: &JointSpace,
    motion: &MotionValidator<'_>,
    q: &Query<'q>,
) -> Result<Vec<&'q Vec<f64>>, PlanError> {
    if !space.contains(q.start) {
        return Err(PlanError::InvalidStart("outside the joint limits".into()));
    }
    if !motion.is_valid(q.start) {
        return Err(PlanError::InvalidStart("in collision".into()));
    }
    if q.goals.is_empty() {
        return Err(PlanError::InvalidGoal("no goal given".into()));
    }
    if q.goals.iter().any(|g| !space.contains(g)) {
        return Err(PlanError::InvalidGoal("outside the joint limits".into()));
    }
    let free: Vec<&Vec<f64>> = q.goals.iter().filter(|g| motion.is_valid(g)).collect();
    if free.is_empty() {
        return Err(PlanError::InvalidGoal("in collision".into()));
    }
    Ok(free)
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::JointSpace;

    /// [`JointSpace::sample`] draws what rand's `random_range(lower..=upper)` draws, bit for bit and draw for
    /// draw (so the planners' paths are the ones they were), over wide, narrow, one-sided and empty ranges.
    #[test]
    fn samples_are_rands_uniform_draws() {
        let limits = [(-2.8973, 2.8973), (-1.7628, 1.7628), (0.0, 1e-9), (-3.0718, -0.0698), (0.5, 0.5), (-1e3, 1e4)];
        let space = JointSpace::new(&limits);
        let (mut ours, mut theirs) = (ChaCha8Rng::seed_from_u64(3), ChaCha8Rng::seed_from_u64(3));
        let mut q = vec![0.0; limits.len()];
        for _ in 0..20_000 {
            space.sample(&mut ours, &mut q);
            for (v, (lo, hi)) in q.iter().zip(limits) {
                let expected: f64 = theirs.random_range(lo..=hi);
                assert_eq!(v.to_bits(), expected.to_bits());
                assert!(*v >= lo && *v <= hi);
            }
        }
    }
}
