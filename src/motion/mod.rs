//! Sampling-based motion planning in the arm's joint space, in OMPL's shape: a planner knows only a
//! [`JointSpace`] (limits, distance, interpolation, sampling), a [`ValidityChecker`] and a [`MotionValidator`]
//! (edges checked at a fixed joint-space resolution, bisection order, early exit). Planners ([`Rrt`],
//! [`RrtConnect`], [`RrtStar`]) share one trait and report the same statistics; [`simplify`] shortens their
//! paths. IK ([`ik`]) and straight Cartesian moves ([`ik::cartesian_path`]) turn poses into configurations.

pub mod ik;
pub mod problems;
mod rrt;
mod rrt_connect;
mod rrt_star;
pub mod simplify;
pub mod trajectory;

use std::cell::Cell;
use std::time::Duration;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

pub use rrt::Rrt;
pub use rrt_connect::RrtConnect;
pub use rrt_star::RrtStar;

use crate::collision::CollisionChecker;
use crate::collision::checker::{Clearances, MAX_DOF};

/// A joint-space path: waypoints joined by straight segments.
pub type Path = Vec<Vec<f64>>;

/// Decides whether a configuration is valid.
pub trait ValidityChecker {
    fn is_valid(&self, q: &[f64]) -> bool;
    /// For each joint, a bound on how far any point of the robot moves per radian of that joint (m/rad):
    /// lets the motion validator bound the Cartesian gap between checked samples.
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
}

impl ValidityChecker for CollisionChecker {
    fn is_valid(&self, q: &[f64]) -> bool {
        self.is_free(q)
    }

    fn lever_arms(&self) -> Option<&[f64]> {
        Some(&self.robot.lever_arms)
    }

    fn has_clearance(&self) -> bool {
        true
    }

    fn link_clearances(&self, q: &[f64], cap: f32, out: &mut Clearances) -> bool {
        CollisionChecker::link_clearances(self, q, cap, out)
    }
}

/// A checker seen through its configuration test alone: the motion validator then samples edges at fixed
/// spacing (joint-space resolution and Cartesian step) instead of advancing by clearances. An independent
/// re-check for paths the advancing validator accepted.
pub struct SampledOnly<'a>(pub &'a dyn ValidityChecker);

impl ValidityChecker for SampledOnly<'_> {
    fn is_valid(&self, q: &[f64]) -> bool {
        self.0.is_valid(q)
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

    pub fn sample(&self, rng: &mut ChaCha8Rng, out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = rng.random_range(self.lower[i]..=self.upper[i]);
        }
    }

    pub fn distance(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
    }

    pub fn interpolate(a: &[f64], b: &[f64], t: f64, out: &mut [f64]) {
        for i in 0..a.len() {
            out[i] = a[i] + (b[i] - a[i]) * t;
        }
    }

    /// Length of a path (sum of segment lengths).
    pub fn path_length(path: &[Vec<f64>]) -> f64 {
        path.windows(2).map(|w| Self::distance(&w[0], &w[1])).sum()
    }
}

/// Checks straight edges at a fixed resolution (joint-space length per check), in bisection order so that a
/// collision in the middle of an edge is found early. Where the checker bounds the robot's lever arms, samples
/// are also close enough that no point of the robot moves more than `max_step` metres between two of them, so a
/// thin obstacle cannot slip between samples. Counts edges and checks.
pub struct MotionValidator<'a> {
    pub validity: &'a dyn ValidityChecker,
    pub resolution: f64,
    /// Cartesian spacing of samples where no clearance is known (fixed-spacing mode), and the smallest step of
    /// conservative advancement near contact (m).
    pub max_step: f64,
    edges: Cell<u64>,
    checks: Cell<u64>,
}

/// Default Cartesian sample spacing along edges (m).
pub const DEFAULT_MAX_STEP: f64 = 0.005;
/// Joint-space spacing (rad) of the boolean pre-checks on long edges.
const PRECHECK_SPACING: f64 = 0.15;

/// Smallest advancement step (m): below this clearance, the edge is walked in steps this long, each sample
/// checked, which leaves room for at most this much unseen motion next to a contact.
pub const MIN_ADVANCE: f64 = 0.0005;

impl<'a> MotionValidator<'a> {
    pub fn new(validity: &'a dyn ValidityChecker, resolution: f64) -> Self {
        MotionValidator { validity, resolution, max_step: DEFAULT_MAX_STEP, edges: Cell::new(0), checks: Cell::new(0) }
    }

    /// Number of segments an edge is checked in.
    pub fn segments(&self, a: &[f64], b: &[f64]) -> usize {
        let by_angle = (JointSpace::distance(a, b) / self.resolution).ceil();
        let by_motion = match self.validity.lever_arms() {
            Some(l) if self.max_step > 0.0 => {
                let d: f64 = a.iter().zip(b).zip(l).map(|((x, y), r)| (x - y).abs() * r).sum();
                (d / self.max_step).ceil()
            }
            _ => 0.0,
        };
        by_angle.max(by_motion) as usize
    }

    pub fn is_valid(&self, q: &[f64]) -> bool {
        self.checks.set(self.checks.get() + 1);
        self.validity.is_valid(q)
    }

    /// Whether the straight edge a -> b is valid (the endpoints are assumed checked).
    ///
    /// With a checker that gives clearances, this is conservative advancement: from a sample with clearance c,
    /// the next sample is as far along the edge as keeps every link's motion (bounded by the joint changes
    /// times each point's distance to the joint axes, grown by the motion itself) below its clearance and every
    /// close self-collision pair's relative motion below its gap, so the whole edge is proved free, not just its
    /// samples. Where the clearance is under [`MIN_ADVANCE`] (touching a contact), steps of that length are
    /// taken, each sample checked. Without clearances, samples at the validator's spacing are checked in
    /// bisection order.
    pub fn edge_valid(&self, a: &[f64], b: &[f64]) -> bool {
        self.edges.set(self.edges.get() + 1);
        if a.len() <= MAX_DOF && self.validity.has_clearance() {
            return self.edge_valid_advancing(a, b);
        }
        let n = self.segments(a, b);
        if n <= 1 {
            return true;
        }
        let mut q = vec![0.0; a.len()];
        for i in bisection_order(n) {
            JointSpace::interpolate(a, b, i as f64 / n as f64, &mut q);
            if !self.is_valid(&q) {
                return false;
            }
        }
        true
    }

    fn edge_valid_advancing(&self, a: &[f64], b: &[f64]) -> bool {
        let dof = a.len();
        // A cheap first pass: boolean checks at a few interior points (bisection order), so that edges through
        // obstacles fail fast; the advancement below then proves the rest.
        let mut q = vec![0.0; dof];
        // Three points for an edge up to PRECHECK_SPACING * 4 long, then one more level of bisection per
        // doubling (long shortcuts through obstacles are rejected before advancing along them).
        let n = ((JointSpace::distance(a, b) / PRECHECK_SPACING) as usize + 1).next_power_of_two().clamp(4, 64);
        for i in bisection_order(n) {
            let t = i as f64 / n as f64;
            JointSpace::interpolate(a, b, t, &mut q);
            if !self.is_valid(&q) {
                return false;
            }
        }
        let mut c = Clearances::default();
        let dq: Vec<f64> = (0..dof).map(|i| (b[i] - a[i]).abs()).collect();
        q.copy_from_slice(a);
        let mut t = 0.0f64;
        loop {
            self.checks.set(self.checks.get() + 1);
            let free = self.validity.link_clearances(&q, 0.2, &mut c);
            if !free {
                if t > 0.0 {
                    return false;
                }
                // The start itself touches (a contact goal): creep away.
                t += MIN_ADVANCE / total_rate(&dq, &c);
                if t >= 1.0 {
                    return true;
                }
                JointSpace::interpolate(a, b, t, &mut q);
                continue;
            }
            // Each link may move its own clearance, and each close self-collision pair its gap, at the rate
            // the joints between the two links change it: the step is the tightest over its rate.
            let mut step = f64::INFINITY;
            for k in 0..c.links {
                let allowed = (c.clear[k] as f64).max(MIN_ADVANCE);
                let rate = rate(&dq, &c.lever[k], 0, c.moved_by[k] as usize, allowed);
                if rate > 1e-12 {
                    step = step.min(allowed / rate);
                }
            }
            for &(x, y, gap) in &c.pairs {
                let (x, y) = (x as usize, y as usize);
                let (near, far) = if c.moved_by[x] <= c.moved_by[y] { (x, y) } else { (y, x) };
                let allowed = (gap as f64).max(MIN_ADVANCE);
                let rate = rate(&dq, &c.lever[far], c.moved_by[near] as usize, c.moved_by[far] as usize, allowed);
                if rate > 1e-12 {
                    step = step.min(allowed / rate);
                }
            }
            t += step;
            if t >= 1.0 {
                return true;
            }
            JointSpace::interpolate(a, b, t, &mut q);
        }
    }

    /// Whether every segment of a path is valid, its waypoints included.
    pub fn path_valid(&self, path: &[Vec<f64>]) -> bool {
        path.iter().all(|q| self.is_valid(q)) && path.windows(2).all(|w| self.edge_valid(&w[0], &w[1]))
    }

    /// (edges checked, configurations checked).
    pub fn counts(&self) -> (u64, u64) {
        (self.edges.get(), self.checks.get())
    }
}

/// The interior sample indices `1..n` of an edge cut into `n` segments in bisection order (the midpoint, then
/// the quarter points, ...), each once: at each level the odd multiples of its step.
fn bisection_order(n: usize) -> impl Iterator<Item = usize> {
    std::iter::successors(Some(n.next_power_of_two() / 2), |&s| (s > 1).then_some(s / 2))
        .take_while(|&s| s >= 1)
        .flat_map(move |step| (step..n).step_by(2 * step))
}

/// How fast joints `from..to` moving at `dq` move a link with lever arms `lever` (m per unit of the edge
/// parameter) while it moves at most `allowed`: a point's distance to a joint's axis changes only through the
/// later joints, so by at most the link's own motion, and each lever arm grows by at most `allowed`.
fn rate(dq: &[f64], lever: &[f32; MAX_DOF], from: usize, to: usize, allowed: f64) -> f64 {
    (from..to.min(dq.len())).map(|i| dq[i] * (lever[i] as f64 + allowed)).sum::<f64>()
}

/// The fastest any link moves at `dq` within [`MIN_ADVANCE`] (for creeping away from a contact).
fn total_rate(dq: &[f64], c: &Clearances) -> f64 {
    (0..c.links).map(|k| rate(dq, &c.lever[k], 0, c.moved_by[k] as usize, MIN_ADVANCE)).fold(1e-9, f64::max)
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
}

/// A query: start, goals (any one will do), budget.
#[derive(Clone, Debug)]
pub struct Query<'q> {
    pub start: &'q [f64],
    pub goals: &'q [Vec<f64>],
    pub budget: Budget,
    /// Keep the search tree's edges in the statistics (for drawing).
    pub record_tree: bool,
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
    /// Asymptotically optimal RRT*, improving until its iteration budget is spent.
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

/// A flat nearest-neighbour set (linear scan: fastest for the few hundred nodes these trees hold).
#[derive(Clone, Debug, Default)]
pub(crate) struct Nodes {
    pub dof: usize,
    pub data: Vec<f64>,
    pub parent: Vec<u32>,
}

impl Nodes {
    pub fn new(dof: usize) -> Self {
        Nodes { dof, data: Vec::new(), parent: Vec::new() }
    }

    pub fn len(&self) -> usize {
        self.parent.len()
    }

    pub fn get(&self, i: usize) -> &[f64] {
        &self.data[i * self.dof..(i + 1) * self.dof]
    }

    pub fn push(&mut self, q: &[f64], parent: u32) -> usize {
        self.data.extend_from_slice(q);
        self.parent.push(parent);
        self.parent.len() - 1
    }

    pub fn nearest(&self, q: &[f64]) -> usize {
        // The arm's 7 joints as a constant: the inlined scan is then unrolled.
        if self.dof == 7 { nearest_in(&self.data, 7, q) } else { nearest_in(&self.data, self.dof, q) }
    }

    /// The path from the root to node `i`.
    pub fn path_to(&self, mut i: usize) -> Path {
        let mut out = vec![self.get(i).to_vec()];
        while self.parent[i] != u32::MAX {
            i = self.parent[i] as usize;
            out.push(self.get(i).to_vec());
        }
        out.reverse();
        out
    }

    pub fn edges(&self) -> Vec<(Vec<f64>, Vec<f64>)> {
        (0..self.len())
            .filter(|&i| self.parent[i] != u32::MAX)
            .map(|i| (self.get(self.parent[i] as usize).to_vec(), self.get(i).to_vec()))
            .collect()
    }
}

/// The index of the point of `data` (points of `dof` coordinates each) nearest to `q`.
#[inline(always)]
fn nearest_in(data: &[f64], dof: usize, q: &[f64]) -> usize {
    let mut best = 0;
    let mut bd = f64::INFINITY;
    for (i, p) in data.chunks_exact(dof).enumerate() {
        let d: f64 = p.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum();
        if d < bd {
            bd = d;
            best = i;
        }
    }
    best
}

/// Moves from `from` towards `to` by at most `range`.
pub(crate) fn steer(from: &[f64], to: &[f64], range: f64, out: &mut [f64]) -> bool {
    let d = JointSpace::distance(from, to);
    if d <= range {
        out.copy_from_slice(to);
        true
    } else {
        JointSpace::interpolate(from, to, range / d, out);
        false
    }
}

#[cfg(test)]
mod tests {
    use super::bisection_order;

    #[test]
    fn bisection_order_visits_every_interior_sample_once_midpoint_first() {
        assert_eq!(bisection_order(1).count(), 0);
        assert_eq!(bisection_order(8).collect::<Vec<_>>(), [4, 2, 6, 1, 3, 5, 7]);
        assert_eq!(bisection_order(5).collect::<Vec<_>>(), [4, 2, 1, 3]);
        for n in 1..300 {
            let mut v: Vec<usize> = bisection_order(n).collect();
            v.sort_unstable();
            assert_eq!(v, (1..n).collect::<Vec<_>>(), "n = {n}");
        }
    }
}
