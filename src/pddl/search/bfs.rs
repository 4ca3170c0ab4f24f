//! Breadth-first search: shortest plans in number of actions (the seed's fallback planner). Ignores the
//! heuristic except to prune relaxed dead ends, which never removes a solution.

use std::collections::VecDeque;

use super::{Limits, NO_PARENT, Registry, SearchEngine, SearchOutcome, SearchStats};
use crate::pddl::heuristic::Heuristic;
use crate::pddl::task::{State, SuccessorGenerator, Task};

#[derive(Default)]
pub struct BreadthFirst;

impl SearchEngine for BreadthFirst {
    fn name(&self) -> String {
        "breadth-first search".into()
    }

    fn search(
        &mut self,
        task: &Task,
        _h: &mut dyn Heuristic,
        limits: &Limits,
        stats: &mut SearchStats,
    ) -> SearchOutcome {
        let succ = SuccessorGenerator::new(task);
        let mut reg = Registry::new(task);
        let (root, _) = reg.insert(&task.init, NO_PARENT, 0);
        let mut s = State::empty(task.facts.len());
        let mut t = State::empty(task.facts.len());
        if task.is_goal(&task.init) {
            return SearchOutcome::Solved(vec![]);
        }
        let mut queue = VecDeque::from([root]);
        let mut ops = Vec::new();
        while let Some(id) = queue.pop_front() {
            stats.expanded += 1;
            if let Some(why) = limits.exceeded(stats, reg.len()) {
                stats.registered_states = reg.len() as u64;
                return SearchOutcome::Limit(why);
            }
            reg.load(id, &mut s);
            succ.applicable(&s, &mut ops);
            for &op in &ops {
                stats.generated += 1;
                succ.apply_into(task, &s, op, &mut t);
                let goal = task.is_goal(&t);
                let (tid, new) = reg.insert(&t, id, op);
                if new {
                    if goal {
                        stats.registered_states = reg.len() as u64;
                        return SearchOutcome::Solved(reg.path(tid));
                    }
                    queue.push_back(tid);
                }
            }
        }
        stats.registered_states = reg.len() as u64;
        SearchOutcome::Unsolvable
    }
}
