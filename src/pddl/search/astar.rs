//! A* and weighted A*: expand by `f = g + w * h` (`g` in the task's operator costs), ties broken towards lower `h`, then first in. With an
//! admissible heuristic and `w = 1` the plan is optimal. States reached again by a cheaper path are reopened.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::{Limits, NO_PARENT, Registry, SearchEngine, SearchOutcome, SearchStats};
use crate::pddl::heuristic::Heuristic;
use crate::pddl::task::{State, SuccessorGenerator, Task};

pub struct AStar {
    pub weight: u32,
    /// Only look for plans cheaper than this (nodes with `g + h >= bound` are pruned): plan improvement.
    pub bound: Option<u32>,
}

impl SearchEngine for AStar {
    fn name(&self) -> String {
        if self.weight == 1 { "A*".into() } else { format!("weighted A* (w = {})", self.weight) }
    }

    fn search(
        &mut self,
        task: &Task,
        h: &mut dyn Heuristic,
        limits: &Limits,
        stats: &mut SearchStats,
    ) -> SearchOutcome {
        self.search_with(task, &SuccessorGenerator::new(task), h, limits, stats)
    }
}

impl AStar {
    /// [`SearchEngine::search`] with the task's successor generator already built (the improvement passes
    /// share post-processing's).
    pub fn search_with(
        &mut self,
        task: &Task,
        succ: &SuccessorGenerator,
        h: &mut dyn Heuristic,
        limits: &Limits,
        stats: &mut SearchStats,
    ) -> SearchOutcome {
        let mut reg = Registry::new(task);
        let (root, _) = reg.insert(&task.init, NO_PARENT, 0);
        let mut s = State::empty(task.facts.len());
        let mut t = State::empty(task.facts.len());
        let mut g: Vec<u32> = vec![0];
        let mut hv: Vec<u32> = Vec::new();
        stats.evaluated += 1;
        let Some(h0) = h.evaluate(&task.init) else {
            return SearchOutcome::Unsolvable;
        };
        hv.push(h0);
        let w = self.weight.max(1);
        let mut open = BinaryHeap::new();
        let mut seq = 0u64;
        open.push(Reverse((h0.saturating_mul(w), h0, seq, root)));
        let mut closed: Vec<bool> = vec![false];
        let mut ops = Vec::new();
        while let Some(Reverse((f, _, _, id))) = open.pop() {
            let i = id as usize;
            if closed[i] || f != g[i].saturating_add(hv[i].saturating_mul(w)) {
                continue; // stale entry
            }
            closed[i] = true;
            reg.load(id, &mut s);
            if task.is_goal(&s) {
                stats.registered_states = reg.len() as u64;
                return SearchOutcome::Solved(reg.path(id));
            }
            stats.expanded += 1;
            if let Some(why) = limits.exceeded(stats, reg.len()) {
                stats.registered_states = reg.len() as u64;
                return SearchOutcome::Limit(why);
            }
            succ.applicable(&s, &mut ops);
            for &op in &ops {
                let gs = g[i].saturating_add(task.cost(op));
                stats.generated += 1;
                succ.apply_into(task, &s, op, &mut t);
                let (tid, new) = reg.insert(&t, id, op);
                let ti = tid as usize;
                if new {
                    stats.evaluated += 1;
                    let ht = match h.evaluate(&t) {
                        Some(x) => x,
                        None => {
                            stats.dead_ends += 1;
                            u32::MAX / 4
                        }
                    };
                    let pruned = self.bound.is_some_and(|b| gs.saturating_add(ht) >= b && ht != 0 || gs >= b);
                    g.push(gs);
                    hv.push(ht);
                    closed.push(ht == u32::MAX / 4 || pruned);
                    if ht != u32::MAX / 4 && !pruned {
                        seq += 1;
                        open.push(Reverse((gs + ht * w, ht, seq, tid)));
                    }
                } else if gs < g[ti]
                    && hv[ti] != u32::MAX / 4
                    && !self.bound.is_some_and(|b| gs.saturating_add(hv[ti]) >= b && hv[ti] != 0 || gs >= b)
                {
                    g[ti] = gs;
                    reg.set_parent(tid, id, op);
                    closed[ti] = false;
                    seq += 1;
                    open.push(Reverse((gs + hv[ti] * w, hv[ti], seq, tid)));
                }
            }
        }
        stats.registered_states = reg.len() as u64;
        SearchOutcome::Unsolvable
    }
}
