//! Greedy best-first search, lazy (as Fast Downward's `lazy_greedy`): a state is evaluated when it is taken
//! from the open list, and its successors enter with the parent's value. With a heuristic that computes
//! preferred operators, successors reached by them also enter a second queue; the queues alternate, and the
//! preferred queue gets a boost of 1000 expansions whenever the best heuristic value improves.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::{Limits, NO_PARENT, Registry, SearchEngine, SearchOutcome, SearchStats};
use crate::pddl::heuristic::Heuristic;
use crate::pddl::task::{OpId, State, SuccessorGenerator, Task};

const BOOST: i64 = 1000;

pub struct GreedyBestFirst {
    /// Use the heuristic's preferred operators (a second open list).
    pub preferred: bool,
}

impl SearchEngine for GreedyBestFirst {
    fn name(&self) -> String {
        if self.preferred {
            "lazy greedy best-first search with preferred operators".into()
        } else {
            "lazy greedy best-first search".into()
        }
    }

    fn search(
        &mut self,
        task: &Task,
        h: &mut dyn Heuristic,
        limits: &Limits,
        stats: &mut SearchStats,
    ) -> SearchOutcome {
        let succ = SuccessorGenerator::new(task);
        let mut reg = Registry::new(task);
        let (root, _) = reg.insert(&task.init, NO_PARENT, 0);
        let mut s = State::empty(task.facts.len());
        let mut scratch = State::empty(task.facts.len());
        // Open lists hold (parent value, sequence, parent id, operator); the successor is built when popped.
        type Entry = Reverse<(u32, u64, u32, OpId)>;
        let mut open: [BinaryHeap<Entry>; 2] = [BinaryHeap::new(), BinaryHeap::new()];
        let mut priority: [i64; 2] = [0, 0];
        let mut seq = 0u64;
        let mut best = u32::MAX;
        let mut ops = Vec::new();
        let mut pending: Option<(u32, Option<(u32, OpId)>)> = Some((root, None));
        loop {
            let (id, _) = match pending.take() {
                Some(p) => p,
                None => {
                    // Pick a non-empty queue: the one with the lower priority count (preferred wins ties).
                    let q = match (open[0].is_empty(), open[1].is_empty()) {
                        (true, true) => {
                            stats.registered_states = reg.len() as u64;
                            return SearchOutcome::Unsolvable;
                        }
                        (true, false) => 1,
                        (false, true) => 0,
                        (false, false) => {
                            if priority[1] <= priority[0] {
                                1
                            } else {
                                0
                            }
                        }
                    };
                    priority[q] += 1;
                    let Reverse((_, _, parent, op)) = open[q].pop().expect("non-empty");
                    reg.load(parent, &mut scratch);
                    succ.apply_into(task, &scratch, op, &mut s);
                    stats.generated += 1;
                    let (tid, new) = reg.insert(&s, parent, op);
                    if !new {
                        continue;
                    }
                    (tid, Some((parent, op)))
                }
            };
            reg.load(id, &mut s);
            if task.is_goal(&s) {
                stats.registered_states = reg.len() as u64;
                return SearchOutcome::Solved(reg.path(id));
            }
            stats.evaluated += 1;
            let Some(hv) = h.evaluate(&s) else {
                stats.dead_ends += 1;
                continue;
            };
            stats.expanded += 1;
            if let Some(why) = limits.exceeded(stats, reg.len()) {
                stats.registered_states = reg.len() as u64;
                return SearchOutcome::Limit(why);
            }
            if hv < best {
                best = hv;
                if self.preferred {
                    priority[1] -= BOOST;
                }
            }
            let pref = if self.preferred { h.preferred().to_vec() } else { Vec::new() };
            succ.applicable(&s, &mut ops);
            // Preferred successors first, then the rest, each in operator order.
            for &op in &ops {
                if pref.binary_search(&op).is_ok() {
                    seq += 1;
                    open[1].push(Reverse((hv, seq, id, op)));
                }
            }
            for &op in &ops {
                seq += 1;
                open[0].push(Reverse((hv, seq, id, op)));
            }
        }
    }
}
