//! RRT-Connect (Kuffner & LaValle, ICRA 2000): one tree from the start and one from the goals; each iteration
//! extends one tree towards a random sample and then greedily connects the other tree to the new node. With
//! two refinements VAMP's RRT-Connect also uses: the smaller tree grows while the two are out of balance, and
//! a dynamic domain (Yershova et al., ICRA 2005) skips samples far from a node whose extensions fail, so
//! trees in narrow passages stop paying for doomed edges.

use std::time::Instant;

use rand_chacha::ChaCha8Rng;

use super::{JointSpace, MotionValidator, Nodes, Path, PlanError, PlanStats, Planner, Query, check_endpoints, steer};

pub struct RrtConnect {
    /// Longest edge added in one extension (rad, joint-space Euclidean).
    pub range: f64,
    /// Samples farther from their nearest node than its domain's radius are skipped (no edge is checked).
    pub dynamic_domain: Option<DynamicDomain>,
    /// Grow the smaller tree while one is more than twice the other's size (else alternate).
    pub balance: bool,
}

/// A node's domain is unbounded until an extension from it fails; it is then `radius` (rad), shrinks by the
/// factor `1 - alpha` at each further failure, down to `min_radius`, and grows by `1 + alpha` at each success.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DynamicDomain {
    pub radius: f64,
    pub min_radius: f64,
    pub alpha: f64,
}

impl RrtConnect {
    /// Range 1 rad, a dynamic domain of 4 rad (at least 1) and balanced trees. On the MotionBenchMaker set
    /// (`bench motion --simplify`, seed 0): range 0.5 without either, median 277 us, p95 3.6 ms; balanced,
    /// 220 us and 0.90 ms; with the domain too, 200 us and 0.84 ms; range 1, 174 us and 0.71 ms (0.75 and
    /// 1.25 no better; 2 leaves a problem unsolved, as does a domain of 2 rad, which skips too many samples).
    pub fn new(_space: &JointSpace) -> Self {
        RrtConnect {
            range: 1.0,
            dynamic_domain: Some(DynamicDomain { radius: 4.0, min_radius: 1.0, alpha: 1e-4 }),
            balance: true,
        }
    }
}

/// A tree with each node's dynamic-domain radius (infinite: unbounded).
struct Tree {
    nodes: Nodes,
    radius: Vec<f64>,
}

impl Tree {
    fn new(dof: usize) -> Self {
        Tree { nodes: Nodes::new(dof), radius: Vec::new() }
    }

    fn push(&mut self, q: &[f64], parent: u32) -> usize {
        self.radius.push(f64::INFINITY);
        self.nodes.push(q, parent)
    }
}

enum Extend {
    /// Outside the nearest node's dynamic domain: nothing checked.
    Skipped,
    Trapped,
    Advanced(usize),
    Reached(usize),
}

/// Extends `tree` from its node nearest `target` towards it, by at most `range`; with a dynamic domain, a
/// target outside that node's domain is skipped and the domain follows the outcome.
fn extend(
    tree: &mut Tree,
    target: &[f64],
    range: f64,
    domain: Option<DynamicDomain>,
    motion: &MotionValidator<'_>,
    scratch: &mut [f64],
) -> Extend {
    let n = tree.nodes.nearest(target);
    let from = tree.nodes.get(n);
    if domain.is_some() && tree.radius[n] < JointSpace::distance(from, target) {
        return Extend::Skipped;
    }
    let reached = steer(from, target, range, scratch);
    let free = motion.end_and_edge_valid(from, scratch);
    if let Some(d) = domain {
        let r = &mut tree.radius[n];
        *r = match (free, r.is_finite()) {
            (false, false) => d.radius,
            (false, true) => (*r * (1.0 - d.alpha)).max(d.min_radius),
            (true, true) => *r * (1.0 + d.alpha),
            (true, false) => *r,
        };
    }
    if !free {
        return Extend::Trapped;
    }
    let i = tree.push(scratch, n as u32);
    if reached { Extend::Reached(i) } else { Extend::Advanced(i) }
}

impl Planner for RrtConnect {
    fn name(&self) -> &'static str {
        "rrt-connect"
    }

    fn solve(
        &mut self,
        space: &JointSpace,
        motion: &MotionValidator<'_>,
        q: &Query<'_>,
        rng: &mut ChaCha8Rng,
    ) -> Result<(Path, PlanStats), PlanError> {
        let t0 = Instant::now();
        let goals = check_endpoints(space, motion, q)?;
        let dof = space.dof();
        let mut a = Tree::new(dof);
        let mut b = Tree::new(dof);
        a.push(q.start, u32::MAX);
        for g in goals {
            b.push(g, u32::MAX);
        }
        let mut stats = PlanStats::default();
        // The straight line first: often free, and then no tree is needed.
        if let Some(g) = (0..b.nodes.len()).find(|&i| motion.edge_valid(q.start, b.nodes.get(i))) {
            let path = vec![q.start.to_vec(), b.nodes.get(g).to_vec()];
            stats.path_length = JointSpace::path_length(&path);
            stats.nodes = 2;
            stats.planning_time = t0.elapsed();
            return Ok((path, stats));
        }
        let mut sample = vec![0.0; dof];
        let mut scratch = vec![0.0; dof];
        let mut connect_scratch = vec![0.0; dof];
        let mut a_is_start = true;
        for it in 0..q.budget.max_iterations {
            stats.iterations = it + 1;
            if it % 256 == 0
                && let Some(stop) = q.stop(t0)
            {
                return Err(stop);
            }
            // Alternate, unless balancing and one tree is more than twice the other's size: then the smaller
            // grows.
            let (na, nb) = (a.nodes.len() as f64, b.nodes.len() as f64);
            if it > 0 && (!self.balance || (na - nb).abs() < na) {
                std::mem::swap(&mut a, &mut b);
                a_is_start = !a_is_start;
            }
            space.sample(rng, &mut sample);
            let grown = extend(&mut a, &sample, self.range, self.dynamic_domain, motion, &mut scratch);
            if let Extend::Advanced(i) | Extend::Reached(i) = grown {
                let target = a.nodes.get(i).to_vec();
                // Connect: extend b towards the new node until it is reached or blocked (no domain here: the
                // target is a node, not a sample).
                loop {
                    match extend(&mut b, &target, self.range, None, motion, &mut connect_scratch) {
                        Extend::Trapped | Extend::Skipped => break,
                        Extend::Advanced(_) => continue,
                        Extend::Reached(j) => {
                            let (pa, pb) = (a.nodes.path_to(i), b.nodes.path_to(j));
                            let (ps, pg) = if a_is_start { (pa, pb) } else { (pb, pa) };
                            let mut path = ps;
                            let mut rest = pg;
                            rest.reverse();
                            path.extend(rest.into_iter().skip(1));
                            stats.nodes = (a.nodes.len() + b.nodes.len()) as u64;
                            if q.record_tree {
                                stats.tree_edges = a.nodes.edges();
                                stats.tree_edges.extend(b.nodes.edges());
                            }
                            stats.path_length = JointSpace::path_length(&path);
                            stats.planning_time = t0.elapsed();
                            return Ok((path, stats));
                        }
                    }
                }
            }
        }
        Err(PlanError::NotFound { iterations: q.budget.max_iterations })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::ValidityChecker;

    /// Free where the first joint is below 0.5.
    struct HalfPlane;

    impl ValidityChecker for HalfPlane {
        fn is_valid(&self, q: &[f64]) -> bool {
            q[0] < 0.5
        }
    }

    /// A node's domain: unbounded until an extension from it fails, then `radius`, shrinking with each further
    /// failure and growing with each success; a sample beyond it is skipped without checking an edge.
    #[test]
    fn the_dynamic_domain_skips_samples_beyond_a_failing_node_without_checking_them() {
        let motion = MotionValidator::new(&HalfPlane, 0.05);
        let d = DynamicDomain { radius: 4.0, min_radius: 1.0, alpha: 0.5 };
        let mut tree = Tree::new(2);
        tree.push(&[0.0, 0.0], u32::MAX);
        let mut scratch = [0.0; 2];
        let edges = |m: &MotionValidator<'_>| m.counts().0;
        assert!(matches!(extend(&mut tree, &[2.0, 0.0], 1.0, Some(d), &motion, &mut scratch), Extend::Trapped));
        assert_eq!(tree.radius[0], 4.0, "the first failure bounds the domain");
        let before = edges(&motion);
        assert!(matches!(extend(&mut tree, &[5.0, 0.0], 1.0, Some(d), &motion, &mut scratch), Extend::Skipped));
        assert_eq!(edges(&motion), before, "a skipped sample costs no edge check");
        assert!(matches!(extend(&mut tree, &[3.0, 0.0], 1.0, Some(d), &motion, &mut scratch), Extend::Trapped));
        assert_eq!(tree.radius[0], 2.0, "each further failure shrinks it");
        assert!(matches!(extend(&mut tree, &[3.0, 0.0], 1.0, Some(d), &motion, &mut scratch), Extend::Skipped));
        assert!(matches!(extend(&mut tree, &[1.5, 0.0], 1.0, Some(d), &motion, &mut scratch), Extend::Trapped));
        assert_eq!(tree.radius[0], 1.0, "down to the smallest radius");
        assert!(matches!(extend(&mut tree, &[-0.5, 0.0], 1.0, Some(d), &motion, &mut scratch), Extend::Reached(1)));
        assert_eq!(tree.radius[0], 1.5, "a success grows it");
        assert_eq!(tree.radius[1], f64::INFINITY, "a new node's domain is unbounded");
        // Without a domain nothing is skipped.
        assert!(matches!(extend(&mut tree, &[9.0, 0.0], 1.0, None, &motion, &mut scratch), Extend::Trapped));
    }
}
