//! Best-first width search, BFWS(f5) (Lipovetzky & Geffner, AAAI 2017): nodes are ordered by their novelty
//! `w`, then by the number of unachieved goals `#g`, then newest first. The novelty of a state is 1 if it makes
//! an atom true for the first time among the states generated so far with the same `(#g, #r)`, 2 if it does so
//! for a pair of atoms, and 3 otherwise; `#r` counts the atoms of a relaxed plan (from the heuristic, recomputed
//! only when `#g` drops) made true on the path since that relaxed plan was computed. Exploration by novelty
//! gets out of the large plateaus where greedy search on h_FF stalls (depot), and most nodes cost only a few
//! bit tests.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use rustc_hash::FxHashMap;

use super::{Limits, NO_PARENT, Registry, SearchEngine, SearchOutcome, SearchStats};
use crate::pddl::heuristic::Heuristic;
use crate::pddl::task::{Fact, State, SuccessorGenerator, Task};

/// Novelty tables of one `(#g, #r)` partition: atoms and pairs of atoms seen.
struct Tables {
    atoms: Vec<u64>,
    pairs: Vec<u64>,
}

fn test_and_set(bits: &mut [u64], i: usize) -> bool {
    let (w, b) = (i >> 6, i & 63);
    let new = (bits[w] >> b) & 1 == 0;
    bits[w] |= 1 << b;
    new
}

fn pair_index(a: Fact, b: Fact) -> usize {
    let (a, b) = (a.min(b) as usize, a.max(b) as usize);
    b * (b - 1) / 2 + a
}

/// Novelty bookkeeping over all partitions.
struct Novelty {
    n: usize,
    use_pairs: bool,
    tables: FxHashMap<(u32, u32), Tables>,
    facts: Vec<Fact>,
}

impl Novelty {
    fn new(n: usize) -> Self {
        // Pair tables grow with the square of the facts: above this size only atom novelty is tracked.
        Novelty { n, use_pairs: n <= 3000, tables: FxHashMap::default(), facts: Vec::new() }
    }

    /// The novelty of `s` in partition `key`, recording its atoms and pairs. When `added` is given, `s` is a
    /// successor of a state already recorded in this same partition, so only pairs with an added atom can be new.
    fn evaluate(&mut self, s: &State, key: (u32, u32), added: Option<&[Fact]>) -> u32 {
        let (n, use_pairs) = (self.n, self.use_pairs);
        let t = self.tables.entry(key).or_insert_with(|| Tables {
            atoms: vec![0; n.div_ceil(64)],
            pairs: if use_pairs { vec![0; (n * n.saturating_sub(1) / 2).div_ceil(64).max(1)] } else { Vec::new() },
        });
        self.facts.clear();
        self.facts.extend(s.facts());
        let mut w = 3;
        match added {
            Some(add) => {
                for &a in add {
                    if test_and_set(&mut t.atoms, a as usize) {
                        w = 1;
                    }
                }
                if use_pairs {
                    for &a in add {
                        for &b in &self.facts {
                            if a != b && test_and_set(&mut t.pairs, pair_index(a, b)) && w > 2 {
                                w = 2;
                            }
                        }
                    }
                }
            }
            None => {
                for &f in &self.facts {
                    if test_and_set(&mut t.atoms, f as usize) {
                        w = 1;
                    }
                }
                if use_pairs {
                    for (i, &a) in self.facts.iter().enumerate() {
                        for &b in &self.facts[..i] {
                            if test_and_set(&mut t.pairs, pair_index(a, b)) && w > 2 {
                                w = 2;
                            }
                        }
                    }
                }
            }
        }
        w
    }
}

/// Per node: unachieved goals, relaxed-plan set, relaxed-plan atoms achieved on the path (bits over the set's
/// first 128 atoms) and their count.
#[derive(Clone, Copy)]
struct Info {
    g: u32,
    rset: u32,
    r: u32,
    achieved: u128,
}

#[derive(Default)]
pub struct Bfws;

impl SearchEngine for Bfws {
    fn name(&self) -> String {
        "best-first width search BFWS(f5)".into()
    }

    fn search(
        &mut self,
        task: &Task,
        h: &mut dyn Heuristic,
        limits: &Limits,
        stats: &mut SearchStats,
    ) -> SearchOutcome {
        let n = task.facts.len();
        let succ = SuccessorGenerator::new(task);
        let mut reg = Registry::new(task);
        let goal_count = |s: &State| task.goal.iter().filter(|g| !s.has(**g)).count() as u32;
        // Relaxed-plan atom sets, one per #g decrease; nodes refer to them by index.
        let mut rsets: Vec<Vec<u8>> = Vec::new();
        let mut nov = Novelty::new(n);
        // R as a map fact -> local index (u8::MAX: not in R); atoms true in the state itself are not counted.
        let relaxed_atoms = |h: &mut dyn Heuristic, s: &State| -> Option<Vec<u8>> {
            h.evaluate(s)?;
            let mut r = vec![u8::MAX; n];
            let mut k = 0u8;
            for &op in h.relaxed_plan() {
                let o = &task.operators[op as usize];
                for &f in o.pre.iter().chain(o.add.iter()) {
                    if r[f as usize] == u8::MAX && !s.has(f) && k < 128 {
                        r[f as usize] = k;
                        k += 1;
                    }
                }
            }
            Some(r)
        };

        let (root, _) = reg.insert(&task.init, NO_PARENT, 0);
        if task.is_goal(&task.init) {
            return SearchOutcome::Solved(vec![]);
        }
        stats.evaluated += 1;
        let Some(r0) = relaxed_atoms(h, &task.init) else {
            return SearchOutcome::Unsolvable;
        };
        let g0 = goal_count(&task.init);
        let c0 = 0;
        rsets.push(r0);
        let mut info: Vec<Info> = vec![Info { g: g0, rset: 0, r: c0, achieved: 0 }];
        nov.evaluate(&task.init, (g0, c0), None);
        let mut open = BinaryHeap::new();
        let mut seq = 0u64;
        open.push(Reverse((1u32, g0, u64::MAX, root)));
        let mut ops = Vec::new();
        let mut s = State::empty(n);
        let mut t = State::empty(n);
        let mut added: Vec<Fact> = Vec::new();
        while let Some(Reverse((_, _, _, id))) = open.pop() {
            stats.expanded += 1;
            if let Some(why) = limits.exceeded(stats, reg.len()) {
                stats.registered_states = reg.len() as u64;
                return SearchOutcome::Limit(why);
            }
            reg.load(id, &mut s);
            let pi = info[id as usize];
            succ.applicable(&s, &mut ops);
            for &op in &ops {
                stats.generated += 1;
                succ.apply_into(task, &s, op, &mut t);
                let (tid, new) = reg.insert(&t, id, op);
                if !new {
                    continue;
                }
                let gt = goal_count(&t);
                if gt == 0 {
                    stats.registered_states = reg.len() as u64;
                    return SearchOutcome::Solved(reg.path(tid));
                }
                let o = &task.operators[op as usize];
                added.clear();
                if o.cond.is_empty() {
                    added.extend(o.add.iter().copied().filter(|f| !s.has(*f)));
                } else {
                    added.extend(t.facts().filter(|f| !s.has(*f)));
                }
                let ti = if gt < pi.g {
                    // Progress: a new relaxed plan from here.
                    stats.evaluated += 1;
                    match relaxed_atoms(h, &t) {
                        Some(r) => {
                            rsets.push(r);
                            Info { g: gt, rset: rsets.len() as u32 - 1, r: 0, achieved: 0 }
                        }
                        None => {
                            stats.dead_ends += 1;
                            info.push(Info { g: gt, rset: pi.rset, r: 0, achieved: 0 });
                            continue;
                        }
                    }
                } else {
                    let r = &rsets[pi.rset as usize];
                    let mut achieved = pi.achieved;
                    for f in &added {
                        let k = r[*f as usize];
                        if k != u8::MAX {
                            achieved |= 1u128 << k;
                        }
                    }
                    Info { g: gt, rset: pi.rset, r: achieved.count_ones(), achieved }
                };
                info.push(ti);
                let same = ti.g == pi.g && ti.r == pi.r && ti.rset == pi.rset;
                let w = nov.evaluate(&t, (ti.g, ti.r), if same { Some(&added) } else { None });
                // Ties go to the newest node (depth first within a `(w, #g)` class): it follows one line of
                // progress instead of widening all of them; depot p06 takes 52k expansions instead of 192k.
                seq += 1;
                open.push(Reverse((w, gt, u64::MAX - seq, tid)));
            }
        }
        stats.registered_states = reg.len() as u64;
        SearchOutcome::Unsolvable
    }
}
