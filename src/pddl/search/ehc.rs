//! Enforced hill climbing (Hoffmann & Nebel, JAIR 2001): from the current state, breadth-first search over
//! helpful actions (the heuristic's preferred operators) until a state with a strictly better value appears,
//! commit to it, repeat. EHC is incomplete: when it exhausts a plateau or a dead end stops it, or when a single
//! plateau search exceeds its budget (FF has none, and stays stuck on depot p04), the engine falls back to
//! lazy greedy best-first search with preferred operators from the initial state, and if that uses up its
//! evaluation budget, to best-first width search (complete).

use std::collections::VecDeque;

use rustc_hash::FxHashSet;

use super::{Bfws, GreedyBestFirst, Limits, SearchEngine, SearchOutcome, SearchStats};
use crate::pddl::heuristic::Heuristic;
use crate::pddl::task::{OpId, State, Task};

pub struct EnforcedHillClimbing {
    /// Most heuristic evaluations in one plateau search before EHC gives up.
    pub plateau_budget: u64,
    /// Fall back to best-first search when EHC fails.
    pub fallback: bool,
    /// Evaluations the greedy fallback may use before best-first width search takes over. 20,000: BFWS's
    /// plans are long where greedy search needs a few thousand evaluations more (transport-sat08 p10: 1967 steps
    /// against 218 after 8,694 evaluations); on the STRIPS benchmark the larger budget costs about 1 s in all.
    pub greedy_budget: u64,
}

impl Default for EnforcedHillClimbing {
    fn default() -> Self {
        EnforcedHillClimbing { plateau_budget: 1_000, fallback: true, greedy_budget: 20_000 }
    }
}

enum Ehc {
    Solved(Vec<OpId>),
    Failed(String),
    Limit(String),
}

impl EnforcedHillClimbing {
    fn climb(&self, task: &Task, h: &mut dyn Heuristic, limits: &Limits, stats: &mut SearchStats) -> Ehc {
        let mut s = task.init.clone();
        let mut plan: Vec<OpId> = Vec::new();
        stats.evaluated += 1;
        let Some(mut hs) = h.evaluate(&s) else {
            return Ehc::Failed("the initial state is a relaxed dead end".into());
        };
        let mut prefs = h.preferred().to_vec();
        while !task.is_goal(&s) {
            // Breadth-first search for a better state. Nodes: (state, path index, helpful ops).
            let mut seen: FxHashSet<State> = FxHashSet::default();
            seen.insert(s.clone());
            let mut nodes: Vec<(State, usize, OpId)> = Vec::new(); // (state, parent node, op); usize::MAX = root
            let mut queue: VecDeque<(usize, Vec<OpId>)> = VecDeque::new();
            nodes.push((s.clone(), usize::MAX, 0));
            queue.push_back((0, prefs.clone()));
            let mut evals = 0u64;
            let mut found: Option<(usize, u32, Vec<OpId>)> = None;
            'bfs: while let Some((ni, helpful)) = queue.pop_front() {
                stats.expanded += 1;
                if let Some(why) = limits.exceeded(stats, seen.len()) {
                    return Ehc::Limit(why);
                }
                for op in helpful {
                    let t = task.apply(&nodes[ni].0, op);
                    stats.generated += 1;
                    if !seen.insert(t.clone()) {
                        continue;
                    }
                    stats.evaluated += 1;
                    evals += 1;
                    let ht = h.evaluate(&t);
                    nodes.push((t, ni, op));
                    let Some(ht) = ht else {
                        stats.dead_ends += 1;
                        continue;
                    };
                    let tp = h.preferred().to_vec();
                    if ht < hs {
                        found = Some((nodes.len() - 1, ht, tp));
                        break 'bfs;
                    }
                    queue.push_back((nodes.len() - 1, tp));
                }
                if evals > self.plateau_budget {
                    stats.ehc_max_plateau = stats.ehc_max_plateau.max(evals);
                    return Ehc::Failed(format!("a plateau needed more than {} evaluations", self.plateau_budget));
                }
            }
            stats.ehc_max_plateau = stats.ehc_max_plateau.max(evals);
            let Some((ni, ht, tp)) = found else {
                return Ehc::Failed("breadth-first search over helpful actions exhausted a plateau".into());
            };
            let mut ops = Vec::new();
            let mut k = ni;
            while nodes[k].1 != usize::MAX {
                ops.push(nodes[k].2);
                k = nodes[k].1;
            }
            ops.reverse();
            plan.extend(ops);
            s = nodes[ni].0.clone();
            hs = ht;
            prefs = tp;
            stats.ehc_steps += 1;
        }
        Ehc::Solved(plan)
    }
}

impl SearchEngine for EnforcedHillClimbing {
    fn name(&self) -> String {
        "enforced hill climbing with helpful actions".into()
    }

    fn search(
        &mut self,
        task: &Task,
        h: &mut dyn Heuristic,
        limits: &Limits,
        stats: &mut SearchStats,
    ) -> SearchOutcome {
        match self.climb(task, h, limits, stats) {
            Ehc::Solved(p) => SearchOutcome::Solved(p),
            Ehc::Limit(why) => SearchOutcome::Limit(why),
            Ehc::Failed(why) => {
                tracing::debug!("EHC failed: {why}; falling back to best-first search");
                if !self.fallback {
                    return SearchOutcome::Limit(format!("enforced hill climbing failed: {why}"));
                }
                stats.fallback = true;
                // Greedy best-first search first (shorter plans where it is quick), then best-first width
                // search, which is complete and gets out of the plateaus where greedy search stalls.
                let budget = limits.with_evaluation_budget(stats, self.greedy_budget);
                match (GreedyBestFirst { preferred: true }).search(task, h, &budget, stats) {
                    SearchOutcome::Limit(_) if !limits.deadline_passed() => {
                        tracing::debug!("greedy best-first search used its budget; best-first width search");
                        Bfws.search(task, h, limits, stats)
                    }
                    other => other,
                }
            }
        }
    }
}
