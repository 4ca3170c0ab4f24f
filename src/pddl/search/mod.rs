//! Search engines over a grounded [`Task`], behind one trait so that engines and heuristics combine freely:
//! breadth-first search, greedy best-first search (with preferred-operator queues), A* / weighted A*, and FF's
//! enforced hill climbing with a complete best-first fallback.
//!
//! Every engine reports the same statistics and stops at a deadline or a state budget.

mod astar;
mod bfs;
mod bfws;
mod ehc;
mod gbfs;
mod neighborhood;

use std::time::Instant;

use rustc_hash::FxHashMap;

pub use astar::AStar;
pub use bfs::BreadthFirst;
pub use bfws::Bfws;
pub use ehc::EnforcedHillClimbing;
pub use gbfs::GreedyBestFirst;
pub use neighborhood::{NeighborhoodGraphs, neighborhood_search, shortest_in_neighborhood};

use super::heuristic::Heuristic;
use super::task::{OpId, State, SuccessorGenerator, Task};

/// Search statistics, printed on every run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SearchStats {
    pub expanded: u64,
    pub generated: u64,
    pub evaluated: u64,
    pub dead_ends: u64,
    pub registered_states: u64,
    /// Enforced hill climbing: improvements found, and the largest breadth-first search on a plateau.
    pub ehc_steps: u64,
    pub ehc_max_plateau: u64,
    /// Whether EHC gave up and the best-first fallback ran.
    pub fallback: bool,
    /// Plans shortened by anytime improvement passes.
    pub improvements: u64,
}

/// How a search ended.
#[derive(Clone, Debug, PartialEq)]
pub enum SearchOutcome {
    Solved(Vec<OpId>),
    /// The reachable state space was exhausted: no plan exists.
    Unsolvable,
    /// A deadline or memory budget stopped the search.
    Limit(String),
}

/// Budgets of a search. Evaluation budgets are deterministic (the same input stops at the same point); the
/// deadline is the user's time limit.
#[derive(Clone, Debug)]
pub struct Limits {
    pub deadline: Option<Instant>,
    /// Most states kept in memory.
    pub max_states: usize,
    /// Stop once the statistics count this many heuristic evaluations.
    pub max_evaluations: Option<u64>,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { deadline: None, max_states: 20_000_000, max_evaluations: None }
    }
}

impl Limits {
    /// Checks the budgets (the clock only every 1024 expansions to keep it cheap).
    pub(crate) fn exceeded(&self, stats: &SearchStats, states: usize) -> Option<String> {
        if states > self.max_states {
            return Some(format!("state budget of {} states exhausted", self.max_states));
        }
        if self.max_evaluations.is_some_and(|m| stats.evaluated >= m) {
            return Some("evaluation budget exhausted".into());
        }
        if stats.expanded.is_multiple_of(1024) && self.deadline_passed() {
            return Some("time limit reached".into());
        }
        None
    }

    pub fn deadline_passed(&self) -> bool {
        self.deadline.is_some_and(|d| Instant::now() >= d)
    }

    /// These limits with an evaluation budget of `n` more evaluations than `stats` counts now.
    pub fn with_evaluation_budget(&self, stats: &SearchStats, n: u64) -> Limits {
        Limits { max_evaluations: Some(stats.evaluated + n), ..self.clone() }
    }
}

/// A search algorithm.
pub trait SearchEngine {
    fn name(&self) -> String;
    /// Searches from the task's initial state.
    fn search(
        &mut self,
        task: &Task,
        heuristic: &mut dyn Heuristic,
        limits: &Limits,
        stats: &mut SearchStats,
    ) -> SearchOutcome;
}

/// States seen by a search, with the operator and parent that reached each. States live packed in one arena
/// (no allocation per state); the hash table holds only their ids, 4 bytes a slot (a state's words are hashed
/// again when the table grows).
pub(crate) struct Registry {
    stride: usize,
    words: Vec<u64>,
    table: hashbrown::HashTable<u32>,
    parent: Vec<(u32, OpId)>,
}

pub(crate) const NO_PARENT: u32 = u32::MAX;

#[inline]
fn hash_bits(bits: &[u64]) -> u64 {
    use std::hash::Hasher;
    let mut h = rustc_hash::FxHasher::default();
    for w in bits {
        h.write_u64(*w);
    }
    h.finish()
}

impl Registry {
    pub fn new(task: &Task) -> Self {
        Self::with_capacity(task, 0)
    }

    /// A registry with room for `n` states before it grows.
    pub fn with_capacity(task: &Task, n: usize) -> Self {
        let stride = task.init.bits.len();
        Registry {
            stride,
            words: Vec::with_capacity(n * stride),
            table: hashbrown::HashTable::with_capacity(n),
            parent: Vec::with_capacity(n),
        }
    }

    #[inline]
    fn slice(words: &[u64], stride: usize, id: u32) -> &[u64] {
        &words[id as usize * stride..(id as usize + 1) * stride]
    }

    /// Registers a state; returns its id and whether it is new.
    pub fn insert(&mut self, s: &State, parent: u32, op: OpId) -> (u32, bool) {
        if let [x] = *s.bits {
            // One-word states (up to 64 facts, as the kitchen's): no slices to cut and check.
            return self.insert_word(x, parent, op);
        }
        let h = hash_bits(&s.bits);
        let (words, stride) = (&self.words, self.stride);
        // A word loop, not a slice `==`: states are a few words long and memcmp's call costs more.
        let same = |&id: &u32| Self::slice(words, stride, id).iter().zip(s.bits.iter()).all(|(a, b)| a == b);
        let rehash = |&id: &u32| hash_bits(Self::slice(words, stride, id));
        let entry = self.table.entry(h, same, rehash);
        Self::finish_insert(entry, &mut self.words, &mut self.parent, &s.bits, parent, op)
    }

    /// Registers a one-word state (the registry's states must be one word long).
    #[inline]
    pub fn insert_word(&mut self, x: u64, parent: u32, op: OpId) -> (u32, bool) {
        debug_assert_eq!(self.stride, 1);
        let words = &self.words;
        let entry =
            self.table.entry(hash_bits(&[x]), |&id| words[id as usize] == x, |&id| hash_bits(&[words[id as usize]]));
        Self::finish_insert(entry, &mut self.words, &mut self.parent, &[x], parent, op)
    }

    /// The word of a one-word state.
    #[inline]
    pub fn word(&self, id: u32) -> u64 {
        self.words[id as usize]
    }

    /// Files a new state where `entry` is vacant.
    #[inline]
    fn finish_insert(
        entry: hashbrown::hash_table::Entry<'_, u32>,
        words: &mut Vec<u64>,
        parents: &mut Vec<(u32, OpId)>,
        bits: &[u64],
        parent: u32,
        op: OpId,
    ) -> (u32, bool) {
        match entry {
            hashbrown::hash_table::Entry::Occupied(e) => (*e.get(), false),
            hashbrown::hash_table::Entry::Vacant(e) => {
                let id = parents.len() as u32;
                e.insert(id);
                words.extend_from_slice(bits);
                parents.push((parent, op));
                (id, true)
            }
        }
    }

    /// Copies state `id` into `out`.
    pub fn load(&self, id: u32, out: &mut State) {
        out.bits.copy_from_slice(Self::slice(&self.words, self.stride, id));
    }

    /// The parent of `id` and the operator that reached it.
    pub fn parent(&self, id: u32) -> (u32, OpId) {
        self.parent[id as usize]
    }

    pub fn set_parent(&mut self, id: u32, parent: u32, op: OpId) {
        self.parent[id as usize] = (parent, op);
    }

    pub fn len(&self) -> usize {
        self.parent.len()
    }

    /// The operators from the root to `id`.
    pub fn path(&self, mut id: u32) -> Vec<OpId> {
        let mut ops = Vec::new();
        while self.parent[id as usize].0 != NO_PARENT {
            let (p, op) = self.parent[id as usize];
            ops.push(op);
            id = p;
        }
        ops.reverse();
        ops
    }
}

/// Removes operators that the plan does not need (greedy action elimination, Nakhost & Müller 2010): for each
/// step, drop it together with every later step that becomes inapplicable; keep the shorter plan if it still
/// reaches the goal. Deterministic, and never makes a plan longer.
pub fn eliminate_redundant_actions(task: &Task, plan: &[OpId]) -> Vec<OpId> {
    let mut plan = plan.to_vec();
    let mut i = 0;
    while i < plan.len() {
        let mut s = task.simulate(&plan[..i]).expect("prefix of a valid plan");
        let mut kept = Vec::with_capacity(plan.len());
        kept.extend_from_slice(&plan[..i]);
        for &op in &plan[i + 1..] {
            if task.applicable(&s, op) {
                s = task.apply(&s, op);
                kept.push(op);
            }
        }
        if task.is_goal(&s) && kept.len() < plan.len() {
            plan = kept;
        } else {
            i += 1;
        }
    }
    plan
}

/// Most transitions of the plan neighborhood graph per plan step. Measured on the 47 IPC problems of the
/// benchmark: 1681 steps in all without the graph search, 1579 at 1000 per step (for 0.24 s in all), 1574 at
/// 2000, 1573 unlimited (up to 100k per graph, +0.5 s).
pub const NEIGHBORHOOD_PER_STEP: usize = 1000;

/// Shortens a plan by state-space shortcuts along it: if a state repeats, the loop between is cut; if one
/// operator applied in state `s_i` reaches the state `s_j` of a later step (`j > i + 1`), the steps between are
/// replaced by that operator (the farthest such `j` wins). Then redundant actions are eliminated, and the
/// shortest plan in the plan's neighborhood graph of about `neighborhood_transitions` transitions (at most
/// [`NEIGHBORHOOD_PER_STEP`] per plan step, so short plans stay cheap) replaces it if shorter;
/// all of it repeats until the plan stops shrinking. Deterministic; the result is a valid plan no longer than
/// the input, with whether it is proven optimal (the neighborhood graph grew to the whole reachable state space),
/// so no further improvement is worth searching for. `succ` is the task's successor generator.
pub fn improve_plan(
    task: &Task,
    succ: &SuccessorGenerator,
    plan: &[OpId],
    neighborhood_transitions: usize,
) -> (Vec<OpId>, bool) {
    let mut plan = plan.to_vec();
    let mut graphs = NeighborhoodGraphs::new(task, neighborhood_transitions.min(NEIGHBORHOOD_PER_STEP * plan.len()));
    loop {
        loop {
            let before = plan.len();
            plan = shortcut_along(task, succ, plan);
            plan = eliminate_redundant_actions(task, &plan);
            if plan.len() >= before {
                break;
            }
        }
        if neighborhood_transitions == 0 {
            return (plan, false);
        }
        let budget = neighborhood_transitions.min(NEIGHBORHOOD_PER_STEP * plan.len());
        match graphs.search(task, succ, &plan, budget) {
            (Some(p), true) => return (p, true),
            (None, complete) => return (plan, complete),
            (Some(p), false) => plan = p,
        }
    }
}

/// Cuts loops and replaces runs of steps by one operator where the states allow it (see [`improve_plan`]).
fn shortcut_along(task: &Task, succ: &SuccessorGenerator, mut plan: Vec<OpId>) -> Vec<OpId> {
    let mut ops = Vec::new();
    'restart: loop {
        let mut states = Vec::with_capacity(plan.len() + 1);
        states.push(task.init.clone());
        for &op in &plan {
            let s = task.apply(states.last().expect("non-empty"), op);
            states.push(s);
        }
        let mut last: FxHashMap<&State, usize> = FxHashMap::default();
        for (j, s) in states.iter().enumerate() {
            last.insert(s, j);
        }
        for i in 0..plan.len() {
            if let Some(&j) = last.get(&states[i])
                && j > i
            {
                plan.drain(i..j);
                continue 'restart;
            }
            succ.applicable(&states[i], &mut ops);
            let mut best: Option<(usize, OpId)> = None;
            for &op in &ops {
                let t = task.apply(&states[i], op);
                if let Some(&j) = last.get(&t)
                    && j > i + 1
                    && best.is_none_or(|(bj, _)| j > bj)
                {
                    best = Some((j, op));
                }
            }
            if let Some((j, op)) = best
                && (!task.metric || task.cost(op) as u64 <= task.plan_cost(&plan[i..j]))
            {
                plan.splice(i..j, [op]);
                continue 'restart;
            }
        }
        return plan;
    }
}
