//! Heuristics over the delete relaxation, behind one trait: h_max (admissible), h_add, and h_FF, the size of a
//! relaxed plan, in two variants:
//! - `FF` as in FF 2.3 (Hoffmann & Nebel, JAIR 2001): the relaxed planning graph's layers (h_max levels), goals
//!   backchained layer by layer, each achieved by the achiever of the previous layer with the lowest difficulty
//!   (sum of its precondition levels), achieved facts marked true at both layers; helpful actions are the
//!   applicable operators that add a subgoal of layer 1;
//! - `FFAdd` as in Fast Downward: a relaxed plan from h_add's best supporters; preferred operators are its
//!   operators that are applicable.
//!
//! Conditional effects are relaxed per effect, as in Fast Downward: each becomes a relaxed operator whose
//! precondition is its operator's plus its condition, owned by its operator; a relaxed plan counts (or costs) each
//! owner once, and preferred operators are owners.
//!
//! Action costs: h_add and the supporter-based h_FF use the operators' costs when built with
//! [`CostType::Cost`] or [`CostType::PlusOne`] (LAMA's cost + 1, so zero-cost operators still count); h_max and
//! FF 2.3's layered h_FF count steps.
//!
//! Negative preconditions need no special case: grounding compiled them into complementary facts, which the
//! relaxation treats like any other fact (achieving `(not p)` takes an operator that deletes `p`). That is the
//! compilation approach; the seed's report kept a separate list of removed predicates instead.
//!
//! The task's adjacency is stored flat (compressed rows) and every scratch array is reused, so an evaluation
//! allocates nothing. Unit-cost layers (h_max, FF) are explored breadth-first, layer by layer; h_add uses a
//! bucket queue.

use super::task::{Fact, OpId, State, Task};

/// A state evaluator.
pub trait Heuristic {
    fn name(&self) -> &'static str;
    /// The estimate for `state`, or `None` when the goal is unreachable even in the relaxation (a dead end).
    fn evaluate(&mut self, state: &State) -> Option<u32>;
    /// Preferred operators of the last evaluated state (empty if this heuristic computes none).
    fn preferred(&self) -> &[OpId];
    /// Whether the estimate never exceeds the true cost (A* with it finds optimal plans).
    fn admissible(&self) -> bool;
    /// Evaluations so far.
    fn evaluations(&self) -> u64;
    /// The operators of the last relaxed plan (empty if this heuristic builds none).
    fn relaxed_plan(&self) -> &[OpId] {
        &[]
    }
}

/// How a heuristic counts an operator.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CostType {
    /// Every operator costs 1.
    Unit,
    /// The task's costs.
    Cost,
    /// The task's costs plus 1.
    PlusOne,
}

/// Which relaxed estimate to compute.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RelaxedKind {
    Max,
    Add,
    FF,
    FFAdd,
}

const INF: u32 = u32::MAX;

/// Compressed rows: row `i` is `items[start[i]..start[i + 1]]`.
#[derive(Clone, Debug, Default)]
struct Rows {
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Rows {
    fn from_lists<'a>(n: usize, lists: impl Iterator<Item = &'a [u32]>) -> Rows {
        let mut start = Vec::with_capacity(n + 1);
        let mut items = Vec::new();
        start.push(0);
        for l in lists {
            items.extend_from_slice(l);
            start.push(items.len() as u32);
        }
        Rows { start, items }
    }

    fn transpose(&self, n_cols: usize) -> Rows {
        let mut count = vec![0u32; n_cols + 1];
        for &x in &self.items {
            count[x as usize + 1] += 1;
        }
        for i in 0..n_cols {
            count[i + 1] += count[i];
        }
        let mut items = vec![0u32; self.items.len()];
        let mut fill = count.clone();
        for r in 0..self.start.len() - 1 {
            for &x in self.row(r) {
                items[fill[x as usize] as usize] = r as u32;
                fill[x as usize] += 1;
            }
        }
        Rows { start: count, items }
    }

    #[inline]
    fn row(&self, i: usize) -> &[u32] {
        &self.items[self.start[i] as usize..self.start[i + 1] as usize]
    }

    #[inline]
    fn len_of(&self, i: usize) -> u32 {
        self.start[i + 1] - self.start[i]
    }
}

/// h_max, h_add or h_FF over the delete relaxation.
pub struct Relaxed {
    kind: RelaxedKind,
    /// Per relaxed operator: its operator, and its cost.
    owner: Vec<OpId>,
    rcost: Vec<u32>,
    /// Per operator: its cost, and whether the current relaxed plan has it.
    ocost: Vec<u32>,
    owner_marked: Vec<bool>,
    plan_owners: Vec<OpId>,
    pre: Rows,
    add: Rows,
    pre_of: Rows,
    adders: Rows,
    pre_len: Vec<u32>,
    no_pre: Vec<OpId>,
    goal: Vec<Fact>,
    is_goal: Vec<bool>,
    // scratch
    cost: Vec<u32>,
    supporter: Vec<OpId>,
    unsat: Vec<u32>,
    /// Op level (max) or summed precondition cost (add); INF when the op did not fire.
    acc: Vec<u32>,
    layer: Vec<Fact>,
    next: Vec<Fact>,
    ready: Vec<OpId>,
    buckets: Vec<Vec<Fact>>,
    marked_op: Vec<bool>,
    marked_fact: Vec<bool>,
    /// FF extraction: the lowest layer at which a fact was marked true (INF: never).
    true_from: Vec<u32>,
    goal_layers: Vec<Vec<Fact>>,
    touched: Vec<Fact>,
    stack: Vec<Fact>,
    plan_ops: Vec<OpId>,
    preferred: Vec<OpId>,
    evaluations: u64,
    /// Tasks of at most 64 facts: each relaxed operator's `(precondition, add)` masks over the state's one
    /// word, and the goal's, for the layered exploration by words (see [`Relaxed::explore_layers_word`]).
    word_ops: Option<Vec<(u64, u64)>>,
    goal_mask: u64,
    unfired: Vec<u32>,
}

impl Relaxed {
    /// A heuristic that counts operators.
    pub fn new(task: &Task, kind: RelaxedKind) -> Relaxed {
        Relaxed::with_costs(task, kind, CostType::Unit)
    }

    /// A heuristic that counts operators as `costs` says (h_max and FF 2.3's h_FF always count steps).
    pub fn with_costs(task: &Task, kind: RelaxedKind, costs: CostType) -> Relaxed {
        let n = task.facts.len();
        let relaxed = task.relaxed_operators();
        let m = relaxed.len();
        let cost_of = |c: u32| match costs {
            CostType::Unit => 1,
            CostType::Cost => c,
            CostType::PlusOne => c.saturating_add(1),
        };
        let ocost: Vec<u32> = task.operators.iter().map(|o| cost_of(o.cost)).collect();
        let owner: Vec<OpId> = relaxed.iter().map(|r| r.owner).collect();
        let rcost: Vec<u32> = owner.iter().map(|&o| ocost[o as usize]).collect();
        let pre = Rows::from_lists(m, relaxed.iter().map(|o| o.pre.as_slice()));
        let add = Rows::from_lists(m, relaxed.iter().map(|o| o.add.as_slice()));
        let pre_of = pre.transpose(n);
        let adders = add.transpose(n);
        let no_pre = (0..m).filter(|&i| pre.len_of(i) == 0).map(|i| i as OpId).collect();
        let mut is_goal = vec![false; n];
        for &g in &task.goal {
            is_goal[g as usize] = true;
        }
        let mask = |facts: &[u32]| facts.iter().fold(0u64, |m, &f| m | 1 << f);
        // Only the layered kinds (h_max, h_FF) explore by words; h_add's queue goes fact by fact.
        let layered = matches!(kind, RelaxedKind::Max | RelaxedKind::FF);
        let word_ops = (n <= 64 && layered).then(|| relaxed.iter().map(|o| (mask(&o.pre), mask(&o.add))).collect());
        Relaxed {
            kind,
            owner_marked: vec![false; ocost.len()],
            plan_owners: Vec::new(),
            owner,
            rcost,
            ocost,
            pre_len: (0..m).map(|i| pre.len_of(i)).collect(),
            pre,
            add,
            pre_of,
            adders,
            no_pre,
            goal: task.goal.clone(),
            is_goal,
            cost: vec![INF; n],
            supporter: vec![OpId::MAX; n],
            unsat: vec![0; m],
            acc: vec![INF; m],
            layer: Vec::new(),
            next: Vec::new(),
            ready: Vec::new(),
            buckets: Vec::new(),
            marked_op: vec![false; m],
            marked_fact: vec![false; n],
            true_from: vec![INF; n],
            goal_layers: Vec::new(),
            touched: Vec::new(),
            stack: Vec::new(),
            plan_ops: Vec::new(),
            preferred: Vec::new(),
            evaluations: 0,
            word_ops,
            goal_mask: mask(&task.goal),
            unfired: Vec::with_capacity(m),
        }
    }

    fn reset(&mut self, state: &State) {
        self.cost.fill(INF);
        self.unsat.copy_from_slice(&self.pre_len);
        self.acc.fill(INF);
        for f in state.facts() {
            self.cost[f as usize] = 0;
            self.supporter[f as usize] = OpId::MAX;
        }
    }

    /// Unit-cost layers: `cost` = the first layer of each fact, `acc` = the layer at which each op fires.
    /// Returns h_max, or `None` if a goal is unreachable.
    fn explore_layers(&mut self, state: &State) -> Option<u32> {
        if self.word_ops.is_some() {
            return self.explore_layers_word(state);
        }
        self.reset(state);
        self.layer.clear();
        self.layer.extend(state.facts());
        self.ready.clear();
        self.ready.extend_from_slice(&self.no_pre);
        let mut goals_left = self.goal.len();
        let mut level = 0u32;
        loop {
            for k in 0..self.layer.len() {
                let f = self.layer[k] as usize;
                if self.is_goal[f] {
                    goals_left -= 1;
                }
                for &op in self.pre_of.row(f) {
                    let u = &mut self.unsat[op as usize];
                    *u -= 1;
                    if *u == 0 {
                        self.ready.push(op);
                    }
                }
            }
            if goals_left == 0 {
                return Some(level);
            }
            if self.ready.is_empty() {
                return None;
            }
            self.next.clear();
            for k in 0..self.ready.len() {
                let op = self.ready[k];
                self.acc[op as usize] = level;
                for &a in self.add.row(op as usize) {
                    if self.cost[a as usize] == INF {
                        self.cost[a as usize] = level + 1;
                        self.supporter[a as usize] = op;
                        self.next.push(a);
                    }
                }
            }
            self.ready.clear();
            std::mem::swap(&mut self.layer, &mut self.next);
            level += 1;
            if self.layer.is_empty() {
                return None;
            }
        }
    }

    /// [`Relaxed::explore_layers`] for tasks of at most 64 facts, by words: a layer fires every operator not
    /// fired yet whose precondition mask the reached facts cover, and adds the union of their add masks. The
    /// same `cost`, `acc` and value as the fact-by-fact version (which also sets the supporters that only
    /// h_add's plan reads), in 30 % less time on the kitchen (0.75 -> 0.53 us an evaluation, warm).
    fn explore_layers_word(&mut self, state: &State) -> Option<u32> {
        let Relaxed { word_ops, cost, acc, unfired, goal_mask, .. } = self;
        let ops = word_ops.as_deref().expect("a task of at most 64 facts");
        cost.fill(INF);
        acc.fill(INF);
        let mut reached = state.bits.first().copied().unwrap_or(0);
        let mut bits = reached;
        while bits != 0 {
            cost[bits.trailing_zeros() as usize] = 0;
            bits &= bits - 1;
        }
        unfired.clear();
        unfired.extend(0..ops.len() as u32);
        let mut level = 0u32;
        loop {
            if reached & *goal_mask == *goal_mask {
                return Some(level);
            }
            let before = unfired.len();
            let mut added = 0u64;
            unfired.retain(|&op| {
                let (pre, add) = ops[op as usize];
                let fires = reached & pre == pre;
                if fires {
                    acc[op as usize] = level;
                    added |= add;
                }
                !fires
            });
            if unfired.len() == before {
                return None;
            }
            let mut new = added & !reached;
            if new == 0 {
                return None;
            }
            reached |= new;
            level += 1;
            while new != 0 {
                cost[new.trailing_zeros() as usize] = level;
                new &= new - 1;
            }
        }
    }

    fn push(&mut self, f: Fact, c: u32) {
        let c = c as usize;
        if self.buckets.len() <= c {
            self.buckets.resize_with(c + 1, Vec::new);
        }
        self.buckets[c].push(f);
    }

    fn fire_add(&mut self, op: OpId) {
        let c = self.acc[op as usize].saturating_add(self.rcost[op as usize]);
        for k in self.add.start[op as usize]..self.add.start[op as usize + 1] {
            let g = self.add.items[k as usize];
            if c < self.cost[g as usize] {
                self.cost[g as usize] = c;
                self.supporter[g as usize] = op;
                self.push(g, c);
            }
        }
    }

    /// h_add with best supporters (generalised Dijkstra over a bucket queue).
    fn explore_add(&mut self, state: &State) -> Option<u32> {
        self.reset(state);
        for b in &mut self.buckets {
            b.clear();
        }
        let mut goals_left = self.goal.len();
        for f in state.facts() {
            self.push(f, 0);
        }
        for i in 0..self.no_pre.len() {
            let op = self.no_pre[i];
            self.acc[op as usize] = 0;
            self.fire_add(op);
        }
        let mut c = 0usize;
        while c < self.buckets.len() && goals_left > 0 {
            let Some(f) = self.buckets[c].pop() else {
                c += 1;
                continue;
            };
            let fc = self.cost[f as usize];
            if fc as usize != c {
                continue; // stale entry
            }
            if self.is_goal[f as usize] {
                goals_left -= 1;
            }
            for k in self.pre_of.start[f as usize]..self.pre_of.start[f as usize + 1] {
                let op = self.pre_of.items[k as usize] as usize;
                self.unsat[op] -= 1;
                self.acc[op] = if self.acc[op] == INF { fc } else { self.acc[op].saturating_add(fc) };
                if self.unsat[op] == 0 {
                    self.fire_add(op as OpId);
                }
            }
        }
        if goals_left > 0 {
            return None;
        }
        Some(self.goal.iter().fold(0u32, |a, g| a.saturating_add(self.cost[*g as usize])))
    }

    fn clear_plan(&mut self) {
        for &op in &self.plan_ops {
            self.marked_op[op as usize] = false;
        }
        self.plan_ops.clear();
        self.preferred.clear();
    }

    /// The relaxed plan's operators (each owner once) and its value: their number, or their summed costs.
    fn finish_plan(&mut self) -> u32 {
        self.plan_owners.clear();
        let mut h = 0u32;
        for k in 0..self.plan_ops.len() {
            let o = self.owner[self.plan_ops[k] as usize];
            if !self.owner_marked[o as usize] {
                self.owner_marked[o as usize] = true;
                self.plan_owners.push(o);
                h = h.saturating_add(self.ocost[o as usize]);
            }
        }
        for k in 0..self.plan_owners.len() {
            self.owner_marked[self.plan_owners[k] as usize] = false;
        }
        for p in &mut self.preferred {
            *p = self.owner[*p as usize];
        }
        self.preferred.sort_unstable();
        self.preferred.dedup();
        h
    }

    /// FF 2.3's relaxed plan extraction over the layers computed by `explore_layers`.
    fn ff_relaxed_plan(&mut self, depth: u32) -> u32 {
        self.clear_plan();
        let d = depth as usize;
        if self.goal_layers.len() <= d {
            self.goal_layers.resize_with(d + 1, Vec::new);
        }
        for l in &mut self.goal_layers {
            l.clear();
        }
        self.touched.clear();
        for k in 0..self.goal.len() {
            let g = self.goal[k];
            let l = self.cost[g as usize];
            if l > 0 && !self.marked_fact[g as usize] {
                self.marked_fact[g as usize] = true;
                self.touched.push(g);
                self.goal_layers[l as usize].push(g);
            }
        }
        for i in (1..=d as u32).rev() {
            let goals = std::mem::take(&mut self.goal_layers[i as usize]);
            for &g in &goals {
                let tf = self.true_from[g as usize];
                if tf == i || tf == i + 1 {
                    continue; // already achieved at layer i by a chosen operator
                }
                // The achiever from layer i-1 with the lowest difficulty (ties: lowest id).
                let mut best: Option<(u32, OpId)> = None;
                for &op in self.adders.row(g as usize) {
                    if self.acc[op as usize] != i - 1 {
                        continue;
                    }
                    let diff: u32 = self.pre.row(op as usize).iter().map(|p| self.cost[*p as usize]).sum();
                    if best.is_none_or(|(bd, _)| diff < bd) {
                        best = Some((diff, op));
                    }
                }
                let Some((_, op)) = best else { continue };
                if !self.marked_op[op as usize] {
                    self.marked_op[op as usize] = true;
                    self.plan_ops.push(op);
                }
                for k in self.pre.start[op as usize]..self.pre.start[op as usize + 1] {
                    let p = self.pre.items[k as usize];
                    let lp = self.cost[p as usize];
                    if lp > 0 && !self.marked_fact[p as usize] && self.true_from[p as usize] != i {
                        self.marked_fact[p as usize] = true;
                        self.touched.push(p);
                        self.goal_layers[lp as usize].push(p);
                    }
                }
                for k in self.add.start[op as usize]..self.add.start[op as usize + 1] {
                    let a = self.add.items[k as usize];
                    if self.true_from[a as usize] == INF && !self.marked_fact[a as usize] {
                        self.touched.push(a);
                    }
                    self.true_from[a as usize] = self.true_from[a as usize].min(i);
                }
            }
            if i == 1 {
                // Helpful actions: applicable operators adding a subgoal of layer 1.
                for &g in &goals {
                    for &op in self.adders.row(g as usize) {
                        if self.acc[op as usize] == 0 {
                            self.preferred.push(op);
                        }
                    }
                }
            }
            self.goal_layers[i as usize] = goals;
        }
        for k in 0..self.touched.len() {
            let f = self.touched[k] as usize;
            self.marked_fact[f] = false;
            self.true_from[f] = INF;
        }
        self.finish_plan()
    }

    /// A relaxed plan from h_add's best supporters (Fast Downward's FF); preferred = its applicable operators.
    fn supporter_relaxed_plan(&mut self, state: &State) -> u32 {
        self.clear_plan();
        self.stack.clear();
        self.stack.extend_from_slice(&self.goal);
        self.touched.clear();
        while let Some(f) = self.stack.pop() {
            if self.marked_fact[f as usize] || self.cost[f as usize] == 0 {
                continue;
            }
            self.marked_fact[f as usize] = true;
            self.touched.push(f);
            let op = self.supporter[f as usize];
            if op == OpId::MAX || self.marked_op[op as usize] {
                continue;
            }
            self.marked_op[op as usize] = true;
            self.plan_ops.push(op);
            for k in self.pre.start[op as usize]..self.pre.start[op as usize + 1] {
                self.stack.push(self.pre.items[k as usize]);
            }
        }
        for k in 0..self.touched.len() {
            self.marked_fact[self.touched[k] as usize] = false;
        }
        for k in 0..self.plan_ops.len() {
            let op = self.plan_ops[k];
            if self.pre.row(op as usize).iter().all(|p| state.has(*p)) {
                self.preferred.push(op);
            }
        }
        self.finish_plan()
    }
}

impl Heuristic for Relaxed {
    fn name(&self) -> &'static str {
        match self.kind {
            RelaxedKind::Max => "h_max",
            RelaxedKind::Add => "h_add",
            RelaxedKind::FF => "h_FF",
            RelaxedKind::FFAdd => "h_FF(add supporters)",
        }
    }

    fn evaluate(&mut self, state: &State) -> Option<u32> {
        self.evaluations += 1;
        match self.kind {
            RelaxedKind::Max => self.explore_layers(state),
            RelaxedKind::FF => {
                let depth = self.explore_layers(state)?;
                Some(self.ff_relaxed_plan(depth))
            }
            RelaxedKind::Add => self.explore_add(state),
            RelaxedKind::FFAdd => {
                self.explore_add(state)?;
                Some(self.supporter_relaxed_plan(state))
            }
        }
    }

    fn preferred(&self) -> &[OpId] {
        &self.preferred
    }

    fn admissible(&self) -> bool {
        self.kind == RelaxedKind::Max
    }

    fn evaluations(&self) -> u64 {
        self.evaluations
    }

    fn relaxed_plan(&self) -> &[OpId] {
        &self.plan_owners
    }
}

/// The blind heuristic (0 at goals, 1 elsewhere): turns A* into uniform-cost search.
pub struct Blind {
    goal: Vec<Fact>,
    evaluations: u64,
}

impl Blind {
    pub fn new(task: &Task) -> Blind {
        Blind { goal: task.goal.clone(), evaluations: 0 }
    }
}

impl Heuristic for Blind {
    fn name(&self) -> &'static str {
        "blind"
    }
    fn evaluate(&mut self, state: &State) -> Option<u32> {
        self.evaluations += 1;
        Some(if self.goal.iter().all(|g| state.has(*g)) { 0 } else { 1 })
    }
    fn preferred(&self) -> &[OpId] {
        &[]
    }
    fn admissible(&self) -> bool {
        true
    }
    fn evaluations(&self) -> u64 {
        self.evaluations
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pddl::task::Operator;

    /// a -> b -> c, and a shortcut a -> c that needs d (unreachable).
    fn chain() -> Task {
        let op = |name: &str, pre: Vec<u32>, add: Vec<u32>| Operator::strips(name, pre, add, vec![]);
        Task {
            facts: vec!["a".into(), "b".into(), "c".into(), "d".into()],
            operators: vec![op("ab", vec![0], vec![1]), op("bc", vec![1], vec![2]), op("ac", vec![0, 3], vec![2])],
            init: State::from_facts(4, [0]),
            goal: vec![2],
            stats: Default::default(),
            unreachable_goal: None,
            metric: false,
        }
    }

    /// The layers by words give what the layers fact by fact give: values, helpful actions and relaxed plans,
    /// on random tasks of 60 facts (with conditional effects, so with relaxed operators of their own).
    #[test]
    fn word_layers_agree_with_fact_layers() {
        use crate::pddl::task::CondEffect;
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let n = 60u32;
        let pick = |rng: &mut rand_chacha::ChaCha8Rng, k: usize| -> Vec<u32> {
            let mut v: Vec<u32> = (0..k).map(|_| rng.random_range(0..n)).collect();
            v.sort_unstable();
            v.dedup();
            v
        };
        for round in 0..20 {
            let mut ops = Vec::new();
            for i in 0..80 {
                let mut op = Operator::strips(format!("op{i}"), pick(&mut rng, i % 4), pick(&mut rng, 2), vec![]);
                if i % 9 == 0 {
                    op.cond = vec![CondEffect { cond: pick(&mut rng, 1), add: pick(&mut rng, 2), del: vec![] }];
                }
                ops.push(op);
            }
            let t = Task {
                facts: (0..n).map(|i| format!("f{i}")).collect(),
                operators: ops,
                init: State::from_facts(n as usize, pick(&mut rng, 8)),
                goal: pick(&mut rng, 1 + round % 5),
                stats: Default::default(),
                unreachable_goal: None,
                metric: false,
            };
            for kind in [RelaxedKind::FF, RelaxedKind::Max] {
                let mut words = Relaxed::new(&t, kind);
                assert!(words.word_ops.is_some());
                let mut facts = Relaxed::new(&t, kind);
                facts.word_ops = None;
                for _ in 0..50 {
                    let k = rng.random_range(0..20);
                    let s = State::from_facts(n as usize, pick(&mut rng, k));
                    assert_eq!(words.evaluate(&s), facts.evaluate(&s), "{kind:?}");
                    assert_eq!(words.preferred(), facts.preferred());
                    assert_eq!(words.relaxed_plan(), facts.relaxed_plan());
                }
            }
        }
    }

    #[test]
    fn relaxed_values_on_a_chain() {
        let t = chain();
        for (k, want) in [(RelaxedKind::Max, 2), (RelaxedKind::Add, 2), (RelaxedKind::FF, 2), (RelaxedKind::FFAdd, 2)] {
            let mut h = Relaxed::new(&t, k);
            assert_eq!(h.evaluate(&t.init), Some(want), "{k:?}");
            assert_eq!(h.evaluate(&State::from_facts(4, [2])), Some(0), "{k:?} at the goal");
        }
        let mut ff = Relaxed::new(&t, RelaxedKind::FF);
        ff.evaluate(&t.init);
        assert_eq!(ff.preferred(), &[0], "helpful action: ab");
        // Without a, nothing is reachable: a dead end.
        assert_eq!(ff.evaluate(&State::from_facts(4, [3])), None);
    }
}
