//! The grounded task: integer facts, operators (preconditions, add and delete lists, conditional effects and a
//! cost), the initial state and the goal. Negative preconditions and goals are compiled away into complementary `(not ...)` facts, so
//! every precondition here is positive; [`State`] is a packed bitset.

/// A fact index.
pub type Fact = u32;
/// An operator index.
pub type OpId = u32;

/// A conditional effect: when every `cond` fact holds in the state the operator is applied in.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CondEffect {
    pub cond: Vec<Fact>,
    pub add: Vec<Fact>,
    pub del: Vec<Fact>,
}

/// A ground operator.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Operator {
    /// `name arg1 arg2 ...` (lower case), printed as `(name arg1 arg2 ...)`.
    pub name: String,
    pub pre: Vec<Fact>,
    pub add: Vec<Fact>,
    pub del: Vec<Fact>,
    /// Conditional effects (ADL `when`), evaluated in the state before the operator.
    pub cond: Vec<CondEffect>,
    /// Its cost under the metric (1 for every operator when the problem has none).
    pub cost: u32,
}

impl Operator {
    /// An operator without conditional effects, of cost 1.
    pub fn strips(name: impl Into<String>, pre: Vec<Fact>, add: Vec<Fact>, del: Vec<Fact>) -> Operator {
        Operator { name: name.into(), pre, add, del, cond: Vec::new(), cost: 1 }
    }
}

/// One operator of the delete relaxation: an operator's unconditional adds, or one of its conditional effects
/// (with the effect's condition added to the precondition).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RelaxedOperator {
    pub pre: Vec<Fact>,
    pub add: Vec<Fact>,
    pub owner: OpId,
    /// Which conditional effect of the owner (`None`: its unconditional effects).
    pub effect: Option<usize>,
}

/// What grounding produced, for the statistics line.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GroundStats {
    /// Ground actions found by relaxed reachability (before clean-up).
    pub reachable_actions: usize,
    /// Fluent atoms reachable.
    pub reachable_atoms: usize,
    /// Static predicates eliminated.
    pub static_predicates: usize,
    /// Complementary facts added for negative preconditions and goals.
    pub negated_facts: usize,
}

/// A grounded planning task.
#[derive(Clone, Debug)]
pub struct Task {
    /// Fact names, e.g. `(at truck1 depot)` or `(not (holding r1 b))`.
    pub facts: Vec<String>,
    pub operators: Vec<Operator>,
    pub init: State,
    pub goal: Vec<Fact>,
    pub stats: GroundStats,
    /// A goal atom that relaxed reachability proved impossible (the task is unsolvable), if any.
    pub unreachable_goal: Option<String>,
    /// Whether plans minimise total cost (`(:metric minimize (total-cost))`) rather than length.
    pub metric: bool,
}

/// A set of facts as a bitset.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct State {
    pub bits: Box<[u64]>,
}

impl State {
    pub fn empty(n_facts: usize) -> State {
        State { bits: vec![0u64; n_facts.div_ceil(64).max(1)].into_boxed_slice() }
    }

    pub fn from_facts(n_facts: usize, facts: impl IntoIterator<Item = Fact>) -> State {
        let mut s = State::empty(n_facts);
        for f in facts {
            s.set(f);
        }
        s
    }

    #[inline]
    pub fn has(&self, f: Fact) -> bool {
        (self.bits[(f >> 6) as usize] >> (f & 63)) & 1 == 1
    }

    #[inline]
    pub fn set(&mut self, f: Fact) {
        self.bits[(f >> 6) as usize] |= 1u64 << (f & 63);
    }

    #[inline]
    pub fn clear(&mut self, f: Fact) {
        self.bits[(f >> 6) as usize] &= !(1u64 << (f & 63));
    }

    /// Iterates the true facts in increasing order.
    pub fn facts(&self) -> impl Iterator<Item = Fact> + '_ {
        self.bits.iter().enumerate().flat_map(|(w, &word)| {
            let mut x = word;
            std::iter::from_fn(move || {
                if x == 0 {
                    return None;
                }
                let b = x.trailing_zeros();
                x &= x - 1;
                Some((w as u32) * 64 + b)
            })
        })
    }
}

impl Task {
    pub fn applicable(&self, s: &State, op: OpId) -> bool {
        self.operators[op as usize].pre.iter().all(|f| s.has(*f))
    }

    /// The successor of `s` under `op` (delete, then add).
    pub fn apply(&self, s: &State, op: OpId) -> State {
        let mut t = s.clone();
        self.apply_into(s, op, &mut t);
        t
    }

    /// Writes the successor of `s` under `op` into `out` (no allocation without conditional effects):
    /// conditions are evaluated in `s`; every delete happens before every add.
    pub fn apply_into(&self, s: &State, op: OpId, out: &mut State) {
        let o = &self.operators[op as usize];
        out.bits.copy_from_slice(&s.bits);
        for f in &o.del {
            out.clear(*f);
        }
        if o.cond.is_empty() {
            for f in &o.add {
                out.set(*f);
            }
            return;
        }
        let fires = |c: &CondEffect| c.cond.iter().all(|f| s.has(*f));
        for c in o.cond.iter().filter(|c| fires(c)) {
            for f in &c.del {
                out.clear(*f);
            }
        }
        for f in &o.add {
            out.set(*f);
        }
        for c in o.cond.iter().filter(|c| fires(c)) {
            for f in &c.add {
                out.set(*f);
            }
        }
    }

    /// The cost of an operator.
    #[inline]
    pub fn cost(&self, op: OpId) -> u32 {
        self.operators[op as usize].cost
    }

    /// The cost of a plan.
    pub fn plan_cost(&self, plan: &[OpId]) -> u64 {
        plan.iter().map(|&op| self.cost(op) as u64).sum()
    }

    /// The delete relaxation's operators, in operator order (each operator, then its conditional effects).
    pub fn relaxed_operators(&self) -> Vec<RelaxedOperator> {
        let mut out = Vec::with_capacity(self.operators.len());
        for (i, o) in self.operators.iter().enumerate() {
            out.push(RelaxedOperator { pre: o.pre.clone(), add: o.add.clone(), owner: i as OpId, effect: None });
            for (k, c) in o.cond.iter().enumerate() {
                let mut pre = o.pre.clone();
                pre.extend_from_slice(&c.cond);
                pre.sort_unstable();
                pre.dedup();
                out.push(RelaxedOperator { pre, add: c.add.clone(), owner: i as OpId, effect: Some(k) });
            }
        }
        out
    }

    pub fn is_goal(&self, s: &State) -> bool {
        self.goal.iter().all(|f| s.has(*f))
    }

    /// Applies a plan from the initial state; `None` if some step is not applicable.
    pub fn simulate(&self, plan: &[OpId]) -> Option<State> {
        let mut s = self.init.clone();
        for &op in plan {
            if !self.applicable(&s, op) {
                return None;
            }
            s = self.apply(&s, op);
        }
        Some(s)
    }

    /// Whether a plan reaches the goal.
    pub fn is_plan(&self, plan: &[OpId]) -> bool {
        self.simulate(plan).is_some_and(|s| self.is_goal(&s))
    }

    /// The operator named `name` (as in the plan, without parentheses).
    pub fn operator_by_name(&self, name: &str) -> Option<OpId> {
        self.operators.iter().position(|o| o.name == name).map(|i| i as OpId)
    }
}

/// Successor generation without scanning every operator: each operator is filed under one of its preconditions
/// (the rarest), so a state only looks at operators whose filed precondition holds.
///
/// It also keeps every operator packed as masks over the state's words: a precondition is a few
/// `(word, mask)` tests and an effect without conditions a few `(word, delete mask, add mask)` updates, read
/// from two flat arrays. Written by hand because successor generation and application are most of the time of
/// blind or neighborhood-graph search (the plan neighborhood graph of the kitchen: 12,000 transitions).
#[derive(Clone, Debug)]
pub struct SuccessorGenerator {
    by_fact: Vec<Vec<OpId>>,
    always: Vec<OpId>,
    /// `(word, mask)` tests of all preconditions; operator `op`'s are `pre[pre_span[op]..pre_span[op + 1]]`.
    pre: Vec<(u32, u64)>,
    pre_span: Vec<u32>,
    /// `(word, delete mask, add mask)` updates of all unconditional effects, spanned as `pre` is; an operator
    /// with conditional effects has none here and is applied by [`Task::apply_into`].
    eff: Vec<(u32, u64, u64)>,
    eff_span: Vec<u32>,
    conditional: Vec<bool>,
    /// For small tasks (operators times state words at most [`DENSE_WORDS`]): every operator's precondition
    /// over the whole state, `stride` words each, scanned in order (no filing, no sort). It repeats `pre` in a
    /// form a tight loop reads: testing the kitchen's 73 operators through `pre` instead made its neighborhood
    /// graph search twice as slow (450 -> 900 us).
    dense: Option<Vec<u64>>,
    stride: usize,
    /// One-word tasks (up to 64 facts) without conditional effects: every operator as `(precondition, delete,
    /// add)` masks of the one word, so a successor is `(x & !delete) | add` (see [`Self::one_word`]).
    one_word: Option<Vec<(u64, u64, u64)>>,
}

/// Largest operators-times-words product scanned densely.
const DENSE_WORDS: usize = 2048;

/// Facts as `(word, mask)` pairs in increasing word order.
fn word_masks(facts: impl IntoIterator<Item = Fact>) -> Vec<(u32, u64)> {
    let mut out: Vec<(u32, u64)> = Vec::new();
    for f in facts {
        let (w, bit) = (f >> 6, 1u64 << (f & 63));
        match out.iter_mut().find(|(x, _)| *x == w) {
            Some((_, m)) => *m |= bit,
            None => out.push((w, bit)),
        }
    }
    out.sort_unstable();
    out
}

impl SuccessorGenerator {
    pub fn new(task: &Task) -> Self {
        Self::build(task, DENSE_WORDS)
    }

    /// As [`SuccessorGenerator::new`], scanning densely up to `dense_words` operators times state words.
    fn build(task: &Task, dense_words: usize) -> Self {
        let n = task.facts.len();
        let mut freq = vec![0usize; n];
        for o in &task.operators {
            for &f in &o.pre {
                freq[f as usize] += 1;
            }
        }
        let mut by_fact = vec![Vec::new(); n];
        let mut always = Vec::new();
        let (mut pre, mut pre_span) = (Vec::new(), vec![0u32]);
        let (mut eff, mut eff_span) = (Vec::new(), vec![0u32]);
        let mut conditional = Vec::with_capacity(task.operators.len());
        for (i, o) in task.operators.iter().enumerate() {
            match o.pre.iter().min_by_key(|f| (freq[**f as usize], **f)) {
                Some(&f) => by_fact[f as usize].push(i as OpId),
                None => always.push(i as OpId),
            }
            pre.extend(word_masks(o.pre.iter().copied()));
            pre_span.push(pre.len() as u32);
            conditional.push(!o.cond.is_empty());
            if o.cond.is_empty() {
                let del = word_masks(o.del.iter().copied());
                let add = word_masks(o.add.iter().copied());
                let mut words: Vec<u32> = del.iter().chain(&add).map(|(w, _)| *w).collect();
                words.sort_unstable();
                words.dedup();
                for w in words {
                    let find = |v: &[(u32, u64)]| v.iter().find(|(x, _)| *x == w).map_or(0, |(_, m)| *m);
                    eff.push((w, find(&del), find(&add)));
                }
            }
            eff_span.push(eff.len() as u32);
        }
        let stride = task.init.bits.len();
        let dense = (task.operators.len() * stride <= dense_words).then(|| {
            let mut d = vec![0u64; task.operators.len() * stride];
            for (i, o) in task.operators.iter().enumerate() {
                for &f in &o.pre {
                    d[i * stride + (f >> 6) as usize] |= 1u64 << (f & 63);
                }
            }
            d
        });
        let one_word = (stride == 1 && !conditional.contains(&true)).then(|| {
            (0..task.operators.len())
                .map(|i| {
                    let p = pre[pre_span[i] as usize..pre_span[i + 1] as usize].iter().fold(0, |m, (_, x)| m | x);
                    eff[eff_span[i] as usize..eff_span[i + 1] as usize]
                        .iter()
                        .fold((p, 0, 0), |(p, d, a), &(_, dm, am)| (p, d | dm, a | am))
                })
                .collect()
        });
        SuccessorGenerator { by_fact, always, pre, pre_span, eff, eff_span, conditional, dense, stride, one_word }
    }

    /// For a task whose states are one word and whose operators have no conditional effects: each operator's
    /// `(precondition, delete, add)` masks, in operator order. Operator `i` applies to `x` when
    /// `x & pre == pre` and gives `(x & !delete) | add`, the same successor as [`Self::apply_into`].
    pub fn one_word(&self) -> Option<&[(u64, u64, u64)]> {
        self.one_word.as_deref()
    }

    /// Whether `op` is applicable in `s` (the same answer as [`Task::applicable`]).
    #[inline]
    pub fn is_applicable(&self, s: &State, op: OpId) -> bool {
        let (a, b) = (self.pre_span[op as usize] as usize, self.pre_span[op as usize + 1] as usize);
        self.pre[a..b].iter().all(|&(w, m)| s.bits[w as usize] & m == m)
    }

    /// Every operator applicable in `s`, in increasing id order.
    pub fn applicable(&self, s: &State, out: &mut Vec<OpId>) {
        out.clear();
        if let Some(d) = &self.dense {
            if self.stride == 1 {
                let x = s.bits[0];
                out.extend(d.iter().enumerate().filter(|(_, m)| x & **m == **m).map(|(i, _)| i as OpId));
            } else {
                let ok = |m: &[u64]| m.iter().zip(s.bits.iter()).all(|(m, x)| x & m == *m);
                out.extend(d.chunks_exact(self.stride).enumerate().filter(|(_, m)| ok(m)).map(|(i, _)| i as OpId));
            }
            return;
        }
        out.extend_from_slice(&self.always);
        for f in s.facts() {
            for &op in &self.by_fact[f as usize] {
                if self.is_applicable(s, op) {
                    out.push(op);
                }
            }
        }
        out.sort_unstable();
    }

    /// Writes the successor of `s` under `op` into `out`, as [`Task::apply_into`] does.
    #[inline]
    pub fn apply_into(&self, task: &Task, s: &State, op: OpId, out: &mut State) {
        if self.conditional[op as usize] {
            task.apply_into(s, op, out);
            return;
        }
        if let ([o], [x]) = (&mut *out.bits, &*s.bits) {
            *o = *x; // not a call to memcpy for one word
        } else {
            out.bits.copy_from_slice(&s.bits);
        }
        let (a, b) = (self.eff_span[op as usize] as usize, self.eff_span[op as usize + 1] as usize);
        for &(w, del, add) in &self.eff[a..b] {
            let x = &mut out.bits[w as usize];
            *x = (*x & !del) | add;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Facts 0..4; one operator: unconditionally adds 1; when 0 holds, deletes 0 and adds 2; when 2 holds
    /// (in the state before), adds 3; when 1 holds, deletes 1 (the unconditional add wins).
    fn task() -> Task {
        let mut op = Operator::strips("op", vec![], vec![1], vec![]);
        op.cond = vec![
            CondEffect { cond: vec![0], add: vec![2], del: vec![0] },
            CondEffect { cond: vec![2], add: vec![3], del: vec![] },
            CondEffect { cond: vec![1], add: vec![], del: vec![1] },
        ];
        Task {
            facts: (0..4).map(|i| format!("f{i}")).collect(),
            operators: vec![op],
            init: State::from_facts(4, [0]),
            goal: vec![3],
            stats: Default::default(),
            unreachable_goal: None,
            metric: false,
        }
    }

    #[test]
    fn conditional_effects_read_the_state_before_the_step_and_adds_win() {
        let t = task();
        let s1 = t.apply(&t.init, 0);
        // 0 held: 0 deleted, 2 added; 2 did not hold before, so no 3; 1 added.
        assert_eq!(s1.facts().collect::<Vec<_>>(), vec![1, 2]);
        let s2 = t.apply(&s1, 0);
        // 2 held: 3 added; 1 held, so its delete fires, but the unconditional add of 1 wins.
        assert_eq!(s2.facts().collect::<Vec<_>>(), vec![1, 2, 3]);
        assert!(t.is_plan(&[0, 0]) && !t.is_plan(&[0]));
    }

    #[test]
    fn each_conditional_effect_is_a_relaxed_operator_of_its_owner() {
        let t = task();
        let r = t.relaxed_operators();
        assert_eq!(r.len(), 4);
        assert_eq!((r[0].pre.clone(), r[0].add.clone(), r[0].effect), (vec![], vec![1], None));
        assert_eq!((r[2].pre.clone(), r[2].add.clone(), r[2].effect), (vec![2], vec![3], Some(1)));
        assert!(r.iter().all(|x| x.owner == 0));
        // In the relaxation the goal takes the operator twice (2, then 3): h_add counts 2, the relaxed plan
        // has the one operator once.
        use crate::pddl::heuristic::{Heuristic, Relaxed, RelaxedKind};
        assert_eq!(Relaxed::new(&t, RelaxedKind::Add).evaluate(&t.init), Some(2));
        let mut ff = Relaxed::new(&t, RelaxedKind::FFAdd);
        assert_eq!(ff.evaluate(&t.init), Some(1));
        assert_eq!(ff.relaxed_plan(), &[0]);
    }

    /// The packed successor generator agrees with the operator lists on every operator and state: random
    /// operators, with adds and deletes of the same fact, and every state reached from random starts.
    #[test]
    fn packed_successor_generation_agrees_with_the_operator_lists() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        // One word of facts (the dense scan's fast case) and three (masks span words).
        for n in [50u32, 150] {
            let pick = |rng: &mut rand_chacha::ChaCha8Rng, k: usize| -> Vec<Fact> {
                let mut v: Vec<Fact> = (0..k).map(|_| rng.random_range(0..n)).collect();
                v.sort_unstable();
                v.dedup();
                v
            };
            let mut ops = Vec::new();
            for i in 0..200 {
                let (pre, add, del) = (pick(&mut rng, i % 4), pick(&mut rng, 3), pick(&mut rng, 3));
                let mut op = Operator::strips(format!("op{i}"), pre, add, del);
                if i % 7 == 0 {
                    op.cond =
                        vec![CondEffect { cond: pick(&mut rng, 2), add: pick(&mut rng, 2), del: pick(&mut rng, 2) }];
                }
                ops.push(op);
            }
            let t = Task {
                facts: (0..n).map(|i| format!("f{i}")).collect(),
                operators: ops,
                init: State::from_facts(n as usize, pick(&mut rng, n as usize / 2)),
                goal: vec![],
                stats: Default::default(),
                unreachable_goal: None,
                metric: false,
            };
            // Both ways of finding applicable operators: filed under a precondition, and the dense scan. With
            // the conditional effects left out, a one-word task also gets the operators as masks.
            let strips =
                Task { operators: t.operators.iter().filter(|o| o.cond.is_empty()).cloned().collect(), ..t.clone() };
            let words = SuccessorGenerator::new(&strips);
            assert_eq!(words.one_word().is_some(), n <= 64);
            assert!(SuccessorGenerator::new(&t).one_word().is_none(), "conditional effects are not masks");
            if let Some(masks) = words.one_word() {
                let mut out = t.init.clone();
                for _ in 0..300 {
                    let s = State::from_facts(n as usize, pick(&mut rng, n as usize * 3 / 5));
                    for (o, &(pre, del, add)) in masks.iter().enumerate() {
                        let x = s.bits[0];
                        assert_eq!(x & pre == pre, strips.applicable(&s, o as OpId), "operator {o}");
                        out.bits[0] = (x & !del) | add;
                        assert_eq!(out, strips.apply(&s, o as OpId), "operator {o}");
                    }
                }
            }
            for succ in [SuccessorGenerator::build(&t, 0), SuccessorGenerator::build(&t, usize::MAX)] {
                let (mut got, mut out) = (Vec::new(), t.init.clone());
                for _ in 0..300 {
                    let mut s = State::from_facts(n as usize, pick(&mut rng, n as usize * 3 / 5));
                    for _ in 0..5 {
                        let expected: Vec<OpId> =
                            (0..t.operators.len() as OpId).filter(|&o| t.applicable(&s, o)).collect();
                        succ.applicable(&s, &mut got);
                        assert_eq!(got, expected);
                        for o in 0..t.operators.len() as OpId {
                            succ.apply_into(&t, &s, o, &mut out);
                            assert_eq!(out, t.apply(&s, o), "operator {o}");
                        }
                        let Some(&o) = expected.first() else { break };
                        s = t.apply(&s, o);
                    }
                }
            }
        }
    }
}
