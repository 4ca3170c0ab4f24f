//! The seed's RRT: a single tree from the start; each sample is the goal with probability 0.2; the tree grows
//! towards it by at most `range`, if the edge is free.

use std::time::Instant;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::{JointSpace, MotionValidator, Nodes, Path, PlanError, PlanStats, Planner, Query, check_endpoints, steer};

pub struct Rrt {
    pub goal_bias: f64,
    pub range: f64,
}

impl Rrt {
    pub fn new(space: &JointSpace) -> Self {
        // OMPL's default range: a fifth of the space's extent.
        Rrt { goal_bias: 0.2, range: 0.2 * space.extent() }
    }
}

impl Planner for Rrt {
    fn name(&self) -> &'static str {
        "rrt"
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
        let mut tree = Nodes::new(dof);
        tree.push(q.start, u32::MAX);
        let mut stats = PlanStats::default();
        let mut sample = vec![0.0; dof];
        let mut new = vec![0.0; dof];
        for it in 0..q.budget.max_iterations {
            stats.iterations = it + 1;
            if it % 256 == 0
                && let Some(stop) = q.stop(t0)
            {
                return Err(stop);
            }
            let goal_sample = rng.random_bool(self.goal_bias);
            if goal_sample {
                sample.copy_from_slice(goals[rng.random_range(0..goals.len())]);
            } else {
                space.sample(rng, &mut sample);
            }
            let n = tree.nearest(&sample);
            let reached = steer(tree.get(n), &sample, self.range, &mut new);
            if !motion.end_and_edge_valid(tree.get(n), &new) {
                continue;
            }
            let i = tree.push(&new, n as u32);
            let at_goal = goals.iter().any(|g| g.as_slice() == new.as_slice()) && reached;
            if at_goal {
                let path = tree.path_to(i);
                stats.nodes = tree.len() as u64;
                if q.record_tree {
                    stats.tree_edges = tree.edges();
                }
                stats.path_length = JointSpace::path_length(&path);
                stats.planning_time = t0.elapsed();
                return Ok((path, stats));
            }
        }
        Err(PlanError::NotFound { iterations: q.budget.max_iterations })
    }
}
