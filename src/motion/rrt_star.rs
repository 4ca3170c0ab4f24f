//! RRT* (Karaman & Frazzoli, IJRR 2011): every new node picks the cheapest collision-free parent among its
//! neighbours within a radius that shrinks as `(log n / n)^(1/d)`, and rewires neighbours through itself when
//! that is shorter; a new node within range of a goal connects to it when that gives a shorter path than the
//! best so far. It runs `iterations` iterations, and past them (within the query's budget) until it has a path.

use std::time::Instant;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::{JointSpace, MotionValidator, Nodes, Path, PlanError, PlanStats, Planner, Query, check_endpoints, steer};

pub struct RrtStar {
    pub range: f64,
    pub goal_bias: f64,
    /// Iterations spent improving: past them it stops as soon as it has a path (the query's budget still
    /// bounds the whole search).
    pub iterations: u64,
}

impl RrtStar {
    pub fn new(space: &JointSpace) -> Self {
        RrtStar { range: 0.2 * space.extent(), goal_bias: 0.05, iterations: 3000 }
    }
}

impl Planner for RrtStar {
    fn name(&self) -> &'static str {
        "rrt-star"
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
        let mut cost: Vec<f64> = Vec::new();
        let mut children: Vec<Vec<u32>> = Vec::new();
        tree.push(q.start, u32::MAX);
        cost.push(0.0);
        children.push(Vec::new());
        let mut stats = PlanStats::default();
        // Tree nodes at a goal, and the cheapest of them with its cost.
        let mut at_goal: Vec<usize> = Vec::new();
        let mut best: Option<(usize, f64)> = None;
        let mut sample = vec![0.0; dof];
        let mut new = vec![0.0; dof];
        let d = dof as f64;
        // gamma from the space's volume (Karaman & Frazzoli's lower bound, with OMPL's rewire factor 1.1).
        let vol: f64 = space.lower.iter().zip(&space.upper).map(|(l, u)| u - l).product();
        let unit_ball = std::f64::consts::PI.powf(d / 2.0) / libm_gamma(d / 2.0 + 1.0);
        let gamma = 1.1 * 2.0 * (1.0 + 1.0 / d).powf(1.0 / d) * (vol / unit_ball).powf(1.0 / d);
        let (mut near, mut stack, mut invalid) = (Vec::new(), Vec::new(), Vec::new());
        let mut timed_out = None;
        for it in 0..q.budget.max_iterations {
            // Improvement stops after `iterations`, but only once there is a path to improve.
            if it >= self.iterations && best.is_some() {
                break;
            }
            if it % 256 == 0
                && let Some(stop) = q.stop(t0)
            {
                timed_out = Some(stop);
                break;
            }
            stats.iterations = it + 1;
            if rng.random_bool(self.goal_bias) {
                sample.copy_from_slice(goals[rng.random_range(0..goals.len())]);
            } else {
                space.sample(rng, &mut sample);
            }
            let n = tree.nearest(&sample);
            steer(tree.get(n), &sample, self.range, &mut new);
            if !motion.end_and_edge_valid(tree.get(n), &new) {
                continue;
            }
            let count = tree.len() as f64;
            let radius = (gamma * ((count + 1.0).ln() / (count + 1.0)).powf(1.0 / d)).min(self.range);
            tree.within(&new, radius, &mut near);
            // Cheapest parent; edges found blocked are not tried again for rewiring.
            let mut parent = n;
            let mut pc = cost[n] + JointSpace::distance(tree.get(n), &new);
            invalid.clear();
            for &i in &near {
                if i == n {
                    continue;
                }
                let c = cost[i] + JointSpace::distance(tree.get(i), &new);
                if c < pc {
                    if motion.edge_valid(tree.get(i), &new) {
                        parent = i;
                        pc = c;
                    } else {
                        invalid.push(i);
                    }
                }
            }
            let k = add(&mut tree, &mut cost, &mut children, &new, parent, pc);
            // Rewire.
            for &i in &near {
                if i == parent || invalid.contains(&i) {
                    continue;
                }
                let c = pc + JointSpace::distance(&new, tree.get(i));
                if c + 1e-12 < cost[i] && motion.edge_valid(&new, tree.get(i)) {
                    let old = tree.parent[i] as usize;
                    children[old].retain(|x| *x as usize != i);
                    tree.parent[i] = k as u32;
                    children[k].push(i as u32);
                    let delta = cost[i] - c;
                    // Propagate the saving to the subtree.
                    stack.clear();
                    stack.push(i);
                    while let Some(x) = stack.pop() {
                        cost[x] -= delta;
                        stack.extend(children[x].iter().map(|c| *c as usize));
                    }
                }
            }
            if goals.iter().any(|g| g.as_slice() == new.as_slice()) {
                at_goal.push(k);
            } else {
                // Connect to a goal within range when that would be the best path so far.
                for g in &goals {
                    let d = JointSpace::distance(&new, g);
                    if d <= self.range && best.is_none_or(|(_, bc)| pc + d < bc) && motion.edge_valid(&new, g) {
                        at_goal.push(add(&mut tree, &mut cost, &mut children, g, k, pc + d));
                    }
                }
            }
            // Rewiring can make any goal node the cheapest.
            best = at_goal.iter().map(|&g| (g, cost[g])).reduce(|a, b| if b.1 < a.1 { b } else { a });
        }
        stats.nodes = tree.len() as u64;
        if q.record_tree {
            stats.tree_edges = tree.edges();
        }
        stats.planning_time = t0.elapsed();
        match best {
            Some((b, _)) => {
                let path = tree.path_to(b);
                stats.path_length = JointSpace::path_length(&path);
                Ok((path, stats))
            }
            None if timed_out.is_some() => Err(timed_out.unwrap_or(PlanError::Timeout)),
            None => Err(PlanError::NotFound { iterations: stats.iterations }),
        }
    }
}

/// Adds `q` to the tree as a child of `parent`, with its path cost.
fn add(tree: &mut Nodes, cost: &mut Vec<f64>, children: &mut Vec<Vec<u32>>, q: &[f64], parent: usize, c: f64) -> usize {
    let k = tree.push(q, parent as u32);
    cost.push(c);
    children.push(Vec::new());
    children[parent].push(k as u32);
    k
}

/// The gamma function for positive half-integers and integers (all RRT* needs: d/2 + 1).
fn libm_gamma(x: f64) -> f64 {
    // Gamma(n) = (n-1)!, Gamma(n + 1/2) = (2n)! sqrt(pi) / (4^n n!).
    if (x - x.round()).abs() < 1e-9 {
        (1..x.round() as u64).map(|k| k as f64).product()
    } else {
        let n = (x - 0.5).round() as u64;
        let num: f64 = (1..=2 * n).map(|k| k as f64).product();
        let den: f64 = 4f64.powi(n as i32) * (1..=n).map(|k| k as f64).product::<f64>();
        num * std::f64::consts::PI.sqrt() / den
    }
}
