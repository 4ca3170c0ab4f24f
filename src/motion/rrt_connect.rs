//! RRT-Connect (Kuffner & LaValle, ICRA 2000): one tree from the start and one from the goals; each iteration
//! extends one tree towards a random sample and then greedily connects the other tree to the new node.

use std::time::Instant;

use rand_chacha::ChaCha8Rng;

use super::{JointSpace, MotionValidator, Nodes, Path, PlanError, PlanStats, Planner, Query, check_endpoints, steer};

pub struct RrtConnect {
    /// Longest edge added in one extension (rad, joint-space Euclidean).
    pub range: f64,
}

impl RrtConnect {
    pub fn new(_space: &JointSpace) -> Self {
        RrtConnect { range: 0.5 }
    }
}

enum Extend {
    Trapped,
    Advanced(usize),
    Reached(usize),
}

fn extend(tree: &mut Nodes, target: &[f64], range: f64, motion: &MotionValidator<'_>, scratch: &mut [f64]) -> Extend {
    let n = tree.nearest(target);
    let reached = steer(tree.get(n), target, range, scratch);
    if !motion.is_valid(scratch) || !motion.edge_valid(tree.get(n), scratch) {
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
        let mut a = Nodes::new(dof);
        let mut b = Nodes::new(dof);
        a.push(q.start, u32::MAX);
        for g in goals {
            b.push(g, u32::MAX);
        }
        let mut stats = PlanStats::default();
        // The straight line first: often free, and then no tree is needed.
        if let Some(g) = (0..b.len()).find(|&i| motion.edge_valid(q.start, b.get(i))) {
            let path = vec![q.start.to_vec(), b.get(g).to_vec()];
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
            space.sample(rng, &mut sample);
            if let Extend::Advanced(i) | Extend::Reached(i) = extend(&mut a, &sample, self.range, motion, &mut scratch)
            {
                let target = a.get(i).to_vec();
                // Connect: extend b towards the new node until it is reached or blocked.
                loop {
                    match extend(&mut b, &target, self.range, motion, &mut connect_scratch) {
                        Extend::Trapped => break,
                        Extend::Advanced(_) => continue,
                        Extend::Reached(j) => {
                            let (ps, pg) =
                                if a_is_start { (a.path_to(i), b.path_to(j)) } else { (b.path_to(j), a.path_to(i)) };
                            let mut path = ps;
                            let mut rest = pg;
                            rest.reverse();
                            path.extend(rest.into_iter().skip(1));
                            stats.nodes = (a.len() + b.len()) as u64;
                            if q.record_tree {
                                stats.tree_edges = a.edges();
                                stats.tree_edges.extend(b.edges());
                            }
                            stats.path_length = JointSpace::path_length(&path);
                            stats.planning_time = t0.elapsed();
                            return Ok((path, stats));
                        }
                    }
                }
            }
            std::mem::swap(&mut a, &mut b);
            a_is_start = !a_is_start;
        }
        Err(PlanError::NotFound { iterations: q.budget.max_iterations })
    }
}
