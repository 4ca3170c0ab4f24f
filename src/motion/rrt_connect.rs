//! RRT-Connect (Kuffner & LaValle, ICRA 2000): one tree from the start and one from the goals; each iteration
//! extends one tree towards a random sample and then greedily connects the other tree to the new node. With
//! two refinements VAMP's RRT-Connect also uses: the smaller tree grows while the two are out of balance, and
//! a dynamic domain (Yershova et al., ICRA 2005) skips samples far from a node whose extensions fail, so
//! trees in narrow passages stop paying for doomed edges.
//!
//! Edges are proved lazily (as a lazy PRM defers its edge checks, Bohlin and Kavraki 2000): an extension
//! adds its node after the validator's cheap part ([`MotionValidator::end_and_edge_prechecked`]: the new node
//! and boolean samples along the edge), and only the edges of a path found are proved
//! ([`MotionValidator::edge_proved`]), each once. An edge that fails its proof is cut from its tree with the
//! subtree below it, and the search goes on; a path is returned only when every edge of it is proved. Most
//! tree edges are never on a path, so most proofs are never needed.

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
    /// With lazy proofs, ranges of 0.8, 1.25, 1.5 and 2 took 3 to 26 % more instructions than 1 on a
    /// 102-problem subset (callgrind).
    pub fn new(_space: &JointSpace) -> Self {
        RrtConnect {
            range: 1.0,
            dynamic_domain: Some(DynamicDomain { radius: 4.0, min_radius: 1.0, alpha: 1e-4 }),
            balance: true,
        }
    }
}

/// A tree with each node's dynamic-domain radius (infinite: unbounded) and whether the edge from its parent
/// is proved (roots have none: true).
struct Tree {
    nodes: Nodes,
    radius: Vec<f64>,
    proved: Vec<bool>,
}

impl Tree {
    fn new(dof: usize) -> Self {
        Tree { nodes: Nodes::new(dof), radius: Vec::new(), proved: Vec::new() }
    }

    fn push(&mut self, q: &[f64], parent: u32) -> usize {
        self.radius.push(f64::INFINITY);
        self.proved.push(parent == u32::MAX);
        self.nodes.push(q, parent)
    }

    /// Proves the edges from node `i` up to its root not proved yet, nearest `i` first. At the first that
    /// fails, that edge's node and its subtree are removed and the answer is false.
    fn prove_path_to(&mut self, mut i: usize, motion: &MotionValidator<'_>) -> bool {
        while self.nodes.parent[i] != u32::MAX {
            let p = self.nodes.parent[i] as usize;
            if !self.proved[i] {
                if !motion.edge_proved(self.nodes.get(p), self.nodes.get(i)) {
                    self.nodes.remove_subtree(i);
                    return false;
                }
                self.proved[i] = true;
            }
            i = p;
        }
        true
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
    let free = motion.end_and_edge_prechecked(from, scratch);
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
            let (na, nb) = (a.nodes.live() as f64, b.nodes.live() as f64);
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
                            // The connecting edge is b's newest, so b's path is proved first.
                            if !b.prove_path_to(j, motion) || !a.prove_path_to(i, motion) {
                                stats.cut_edges += 1;
                                break;
                            }
                            let (pa, pb) = (a.nodes.path_to(i), b.nodes.path_to(j));
                            let (ps, pg) = if a_is_start { (pa, pb) } else { (pb, pa) };
                            let mut path = ps;
                            let mut rest = pg;
                            rest.reverse();
                            path.extend(rest.into_iter().skip(1));
                            stats.nodes = (a.nodes.live() + b.nodes.live()) as u64;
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

    /// Lazily proved, every edge of a returned path is free as the eager validator proves it, on cluttered
    /// scenes where some edges pass the pre-checks and fail their proof (cut from the trees, and the search
    /// goes on); the same seed gives the same path.
    #[test]
    fn lazy_paths_are_proved_edge_by_edge_and_cut_edges_are_replaced() {
        use rand::SeedableRng;
        let (mut solved, mut cut) = (0, 0);
        for seed in 0..24 {
            let c = crate::collision::batch::tests::cluttered(seed);
            let space = JointSpace::new(&c.robot().limits);
            let dof = c.robot().dof();
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let free = |rng: &mut ChaCha8Rng| {
                let mut q = vec![0.0; dof];
                (0..1000).find_map(|_| {
                    space.sample(rng, &mut q);
                    c.is_free(&q).then(|| q.clone())
                })
            };
            let (Some(start), Some(goal)) = (free(&mut rng), free(&mut rng)) else { continue };
            let goals = [goal.clone()];
            let budget = crate::motion::Budget { max_iterations: 20_000, time_limit: None };
            let query = Query { start: &start, goals: &goals, budget, record_tree: false, cancel: None };
            let run = |s: u64| {
                let motion = MotionValidator::new(&c, 0.03);
                RrtConnect::new(&space).solve(&space, &motion, &query, &mut ChaCha8Rng::seed_from_u64(s))
            };
            let Ok((path, stats)) = run(seed) else { continue };
            solved += 1;
            cut += stats.cut_edges;
            let eager = MotionValidator::new(&c, 0.03);
            assert_eq!(path.first(), Some(&start));
            assert_eq!(path.last(), Some(&goal));
            for w in path.windows(2) {
                assert!(eager.edge_valid(&w[0], &w[1]), "seed {seed}: an edge of the path is not proved free");
            }
            assert_eq!(run(seed).map(|r| r.0).ok(), Some(path), "seed {seed}: the same seed, another path");
        }
        assert!(solved >= 8 && cut > 0, "{solved} solved, {cut} edges cut: both tested");
    }
}
