//! Grounding: from a lifted domain and problem to a [`Task`] of ground operators with conditional effects and
//! costs.
//!
//! 1. Static predicates (in no effect) are evaluated against the initial state and never become facts.
//! 2. Relaxed reachability, semi-naively: each newly reached atom triggers the action schemas with a matching
//!    positive precondition, whose other preconditions are joined against the atoms reached so far (with a
//!    per-argument index); the add effects of every binding found are reached in turn. Only reachable ground
//!    actions are ever built.
//! 3. Negative preconditions and goals on fluent atoms become complementary `(not ...)` facts (maintained by
//!    every operator that adds or deletes the atom), so the heuristics see them as ordinary facts; negations of
//!    atoms that can never hold are dropped. Equality is checked while grounding.
//! 4. ADL, normalized on ground formulas (Fast Downward's translator normalizes the lifted task, and adds axioms
//!    where a normal form would blow up; here it is capped): reachability treats fluent
//!    atoms of formulas as possibly true (only static atoms and equality prune); once it is done, each ground
//!    action's formulas are instantiated (quantifiers over their type's objects, static and unreachable atoms
//!    folded) into disjunctive normal form ([`super::formula`]): one operator per alternative of the
//!    precondition, one conditional effect per alternative of a `when` condition, and a goal operator per
//!    alternative of a disjunctive goal. Costs come from the action's `increase` terms and `:init` values.
//! 5. Clean-up: atoms that are true initially and never deleted are dropped from preconditions, facts no
//!    precondition or goal mentions are dropped, and a second relaxed exploration (now with the complementary
//!    facts) prunes operators that still cannot fire.

use std::collections::VecDeque;

// Fx hashing: keys are small integer tuples and names, hashed millions of times on big tasks; nothing here
// iterates a hash table where order could matter.
use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};

use super::PddlError;
use super::ast::{Atom, Condition, Domain, Effect, Literal, Problem, Term, TypedName};
use super::formula::{Conj, Gf, Key, MAX_DISJUNCTS, dnf};
use super::task::{CondEffect, Fact, GroundStats, Operator, State, Task};

/// How ground formulas treat fluent atoms: during relaxed reachability every fluent atom may yet become true;
/// once reachability is done, an atom never reached is false.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    Relaxed,
    Final,
}

/// The objects bound to an action's parameters, in order (inline: actions have few parameters).
type Binding = smallvec::SmallVec<[u32; 6]>;

/// Variables bound while instantiating a formula (parameters, then quantified variables; innermost last).
type Bind<'c> = Vec<(&'c str, u32)>;

/// The operator that reaches a disjunctive goal (left out of printed plans).
pub const GOAL_OPERATOR: &str = "@goal";

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Arg {
    Var(usize),
    Obj(u32),
}

#[derive(Clone, Debug)]
struct CAtom {
    pred: usize,
    args: Vec<Arg>,
}

#[derive(Clone, Debug)]
struct Schema {
    name: String,
    /// The action in the domain (for its ADL parts and cost).
    action: usize,
    /// Whether the action has ADL parts (formulas beyond literals, quantified or conditional effects).
    adl: bool,
    n_params: usize,
    /// For each parameter: the objects of its type.
    members: Vec<Vec<u32>>,
    /// For each parameter: whether each object fits its type.
    fits: Vec<Vec<bool>>,
    pos: Vec<CAtom>,
    neg: Vec<CAtom>,
    eq: Vec<(Arg, Arg)>,
    neq: Vec<(Arg, Arg)>,
    add: Vec<CAtom>,
    del: Vec<CAtom>,
}

/// Reached atoms of one predicate, with an index per argument position.
#[derive(Clone, Debug, Default)]
struct Relation {
    arity: usize,
    /// Concatenated argument tuples.
    tuples: Vec<u32>,
    /// index[position][object] -> tuple numbers.
    index: Vec<Vec<Vec<u32>>>,
}

impl Relation {
    fn len(&self) -> usize {
        self.tuples.len().checked_div(self.arity).unwrap_or(self.tuples.len().min(1))
    }
    fn tuple(&self, i: usize) -> &[u32] {
        &self.tuples[i * self.arity..(i + 1) * self.arity]
    }
}

struct Grounder<'a> {
    domain: &'a Domain,
    objects: Vec<String>,
    obj_index: HashMap<String, u32>,
    obj_type: Vec<String>,
    pred_index: HashMap<String, usize>,
    /// Objects of each type named in a quantifier.
    quantified_members: std::cell::RefCell<HashMap<String, std::rc::Rc<[u32]>>>,
    /// Function values of `:init`, by (function, objects).
    values: HashMap<(String, Vec<String>), f64>,
    metric: bool,
    pred_names: Vec<String>,
    is_static: Vec<bool>,
    schemas: Vec<Schema>,
    relations: Vec<Relation>,
    /// Key: pred followed by args.
    reached: HashSet<Key>,
    init: HashSet<Key>,
    /// Ground actions found: (schema, binding).
    actions: Vec<(usize, Binding)>,
    seen_actions: HashSet<(usize, Binding)>,
    /// Ground actions left out of the task: (schema, argument pattern; `None` matches any object).
    excluded: Vec<(usize, Vec<Option<u32>>)>,
    queue: VecDeque<Key>,
    /// Binding steps taken; grounding stops when it passes [`MAX_GROUNDING_WORK`].
    work: std::cell::Cell<u64>,
    /// When grounding must stop (the planner's time limit), looked at every few thousand steps.
    deadline: Option<std::time::Instant>,
    timed_out: std::cell::Cell<bool>,
}

/// Most binding steps (partial and complete bindings visited) grounding may take, and most ground actions it
/// may build: far above every IPC task we meet, far below what would exhaust memory or never end.
pub const MAX_GROUNDING_WORK: u64 = 50_000_000;
pub const MAX_GROUND_ACTIONS: usize = 1_000_000;

/// Whether each object (by its declared type) is of type `ty`.
fn fits_type(domain: &Domain, obj_type: &[String], ty: &str) -> Vec<bool> {
    obj_type.iter().map(|t| domain.is_subtype(t, ty)).collect()
}

fn lit_err(file: &str, a: &Atom, msg: String) -> PddlError {
    PddlError::at(file, a.pos, msg)
}

impl<'a> Grounder<'a> {
    fn new(domain: &'a Domain, problem: &Problem) -> Result<Self, PddlError> {
        // Objects: domain constants, then problem objects (a repeat of a constant is the same object).
        let mut objects: Vec<String> = Vec::new();
        let mut obj_type: Vec<String> = Vec::new();
        let mut obj_index: HashMap<String, u32> = HashMap::default();
        for o in domain.constants.iter().chain(problem.objects.iter()) {
            if obj_index.contains_key(&o.name) {
                continue;
            }
            obj_index.insert(o.name.clone(), objects.len() as u32);
            objects.push(o.name.clone());
            obj_type.push(o.ty.clone());
        }
        let pred_names: Vec<String> = domain.predicates.iter().map(|p| p.name.clone()).collect();
        let pred_index: HashMap<String, usize> = pred_names.iter().enumerate().map(|(i, n)| (n.clone(), i)).collect();
        let mut is_static = vec![true; pred_names.len()];
        for a in &domain.actions {
            for l in &a.eff {
                is_static[pred_index[l.atom.pred.as_str()]] = false;
            }
            for e in &a.eff_adl {
                let _ = e.visit_atoms(&mut Vec::new(), &mut |at, _, effect| {
                    if effect {
                        is_static[pred_index[at.pred.as_str()]] = false;
                    }
                    Ok::<(), ()>(())
                });
            }
        }
        let mut type_cache: HashMap<String, (Vec<u32>, Vec<bool>)> = HashMap::default();
        let mut members_of = |ty: &str| -> (Vec<u32>, Vec<bool>) {
            type_cache
                .entry(ty.to_string())
                .or_insert_with(|| {
                    let fits = fits_type(domain, &obj_type, ty);
                    let members = (0..objects.len() as u32).filter(|&i| fits[i as usize]).collect();
                    (members, fits)
                })
                .clone()
        };
        let mut schemas = Vec::new();
        for a in &domain.actions {
            let var_index: HashMap<&str, usize> =
                a.params.iter().enumerate().map(|(i, p)| (p.name.as_str(), i)).collect();
            let arg = |t: &Term| -> Arg {
                match t {
                    Term::Var(v) => Arg::Var(var_index[v.as_str()]),
                    Term::Obj(o) => Arg::Obj(obj_index[o.as_str()]),
                }
            };
            let catom =
                |at: &Atom| CAtom { pred: pred_index[at.pred.as_str()], args: at.args.iter().map(arg).collect() };
            let (mut members, mut fits) = (Vec::new(), Vec::new());
            for p in &a.params {
                let (m, f) = members_of(&p.ty);
                members.push(m);
                fits.push(f);
            }
            let mut s = Schema {
                name: a.name.clone(),
                action: schemas.len(),
                adl: a.is_adl(),
                n_params: a.params.len(),
                members,
                fits,
                pos: vec![],
                neg: vec![],
                eq: vec![],
                neq: vec![],
                add: vec![],
                del: vec![],
            };
            for l in &a.pre {
                if l.atom.is_equality() {
                    let pair = (arg(&l.atom.args[0]), arg(&l.atom.args[1]));
                    if l.positive { s.eq.push(pair) } else { s.neq.push(pair) }
                } else if l.positive {
                    s.pos.push(catom(&l.atom));
                } else {
                    s.neg.push(catom(&l.atom));
                }
            }
            for l in &a.eff {
                if l.positive { s.add.push(catom(&l.atom)) } else { s.del.push(catom(&l.atom)) }
            }
            schemas.push(s);
        }
        let relations = domain
            .predicates
            .iter()
            .map(|p| Relation {
                arity: p.params.len(),
                tuples: Vec::new(),
                index: vec![vec![Vec::new(); objects.len()]; p.params.len()],
            })
            .collect();
        let mut init = HashSet::default();
        for at in &problem.init {
            // The parser checks files; an initial state built in memory (a perceived one) is checked here.
            let Some(&p) = pred_index.get(at.pred.as_str()) else {
                return Err(lit_err(&problem.file, at, format!("`{}` is not a predicate of the domain", at.pred)));
            };
            let mut key = smallvec::smallvec![p as u32];
            for t in &at.args {
                match t {
                    Term::Obj(o) => match obj_index.get(o.as_str()) {
                        Some(&i) => key.push(i),
                        None => {
                            return Err(lit_err(&problem.file, at, format!("`{o}` is not an object of the problem")));
                        }
                    },
                    Term::Var(_) => {
                        return Err(lit_err(&problem.file, at, "variables are not allowed in :init".into()));
                    }
                }
            }
            init.insert(key);
        }
        let values = super::validate::function_values(problem);
        Ok(Grounder {
            domain,
            obj_index,
            obj_type,
            pred_index,
            // The parameters' types, already computed, serve quantifiers too.
            quantified_members: std::cell::RefCell::new(
                type_cache.into_iter().map(|(t, (m, _))| (t, std::rc::Rc::from(m))).collect(),
            ),
            values,
            metric: problem.metric,
            objects,
            pred_names,
            is_static,
            schemas,
            relations,
            reached: HashSet::default(),
            init,
            actions: Vec::new(),
            seen_actions: HashSet::default(),
            excluded: Vec::new(),
            queue: VecDeque::new(),
            work: std::cell::Cell::new(0),
            deadline: None,
            timed_out: std::cell::Cell::new(false),
        })
    }

    fn reach(&mut self, key: Key) {
        if self.reached.contains(&key) {
            return;
        }
        let p = key[0] as usize;
        let rel = &mut self.relations[p];
        let n = rel.len() as u32;
        if rel.arity == 0 {
            rel.tuples.push(0);
        } else {
            for (pos, &o) in key[1..].iter().enumerate() {
                rel.index[pos][o as usize].push(n);
            }
            rel.tuples.extend_from_slice(&key[1..]);
        }
        self.reached.insert(key.clone());
        self.queue.push_back(key);
    }

    fn resolve(binding: &[Option<u32>], a: Arg) -> Option<u32> {
        match a {
            Arg::Obj(o) => Some(o),
            Arg::Var(v) => binding[v],
        }
    }

    /// Tries to unify atom pattern `pat` with tuple `args` under `binding`; records newly bound variables.
    fn unify(s: &Schema, pat: &CAtom, args: &[u32], binding: &mut [Option<u32>], bound: &mut Vec<usize>) -> bool {
        for (a, &o) in pat.args.iter().zip(args) {
            match *a {
                Arg::Obj(x) => {
                    if x != o {
                        return false;
                    }
                }
                Arg::Var(v) => match binding[v] {
                    Some(x) if x != o => return false,
                    Some(_) => {}
                    None => {
                        if !s.fits[v][o as usize] {
                            return false;
                        }
                        binding[v] = Some(o);
                        bound.push(v);
                    }
                },
            }
        }
        true
    }

    /// Joins the positive preconditions `rest` of schema `si`, then enumerates unbound parameters.
    /// Counts a binding step; false once the budget is spent.
    fn step(&self) -> bool {
        let w = self.work.get() + 1;
        self.work.set(w);
        if w.is_multiple_of(4096) && self.deadline.is_some_and(|d| std::time::Instant::now() > d) {
            self.timed_out.set(true);
            self.work.set(MAX_GROUNDING_WORK + 1);
            return false;
        }
        w <= MAX_GROUNDING_WORK
    }

    fn exhausted(&self) -> bool {
        self.work.get() > MAX_GROUNDING_WORK || self.actions.len() > MAX_GROUND_ACTIONS
    }

    fn join(&self, si: usize, rest: &[usize], binding: &mut Vec<Option<u32>>, found: &mut Vec<Binding>) {
        if !self.step() {
            return;
        }
        let s = &self.schemas[si];
        let Some((&first, tail)) = rest.split_first() else {
            self.enumerate_free(si, 0, binding, found);
            return;
        };
        let pat = &s.pos[first];
        let rel = &self.relations[pat.pred];
        // Candidates: the smallest index bucket among bound argument positions, else the whole relation.
        let mut best: Option<&[u32]> = None;
        for (pos, a) in pat.args.iter().enumerate() {
            if let Some(o) = Self::resolve(binding, *a) {
                let b = &rel.index[pos][o as usize];
                if best.is_none_or(|x| b.len() < x.len()) {
                    best = Some(b);
                }
            }
        }
        let mut bound = Vec::new();
        let mut visit = |t: usize, binding: &mut Vec<Option<u32>>, found: &mut Vec<Binding>| {
            bound.clear();
            if Self::unify(s, pat, rel.tuple(t), binding, &mut bound) {
                self.join(si, tail, binding, found);
            }
            for &v in &bound {
                binding[v] = None;
            }
        };
        match best {
            Some(b) => {
                for &t in b {
                    visit(t as usize, binding, found);
                }
            }
            None => {
                for t in 0..rel.len() {
                    visit(t, binding, found);
                }
            }
        }
    }

    fn enumerate_free(&self, si: usize, from: usize, binding: &mut Vec<Option<u32>>, found: &mut Vec<Binding>) {
        if !self.step() {
            return;
        }
        let s = &self.schemas[si];
        if let Some(v) = (from..s.n_params).find(|&v| binding[v].is_none()) {
            for &o in &s.members[v] {
                binding[v] = Some(o);
                self.enumerate_free(si, v + 1, binding, found);
            }
            binding[v] = None;
            return;
        }
        let b: Binding = binding.iter().map(|x| x.expect("all bound")).collect();
        let val = |a: Arg| match a {
            Arg::Obj(o) => o,
            Arg::Var(v) => b[v],
        };
        if s.eq.iter().any(|&(x, y)| val(x) != val(y)) || s.neq.iter().any(|&(x, y)| val(x) == val(y)) {
            return;
        }
        // Static negative preconditions: the atom must be absent from the initial state.
        for n in &s.neg {
            if self.is_static[n.pred] {
                let mut key = smallvec::smallvec![n.pred as u32];
                key.extend(n.args.iter().map(|a| val(*a)));
                if self.init.contains(&key) {
                    return;
                }
            }
        }
        if found.len() + self.actions.len() >= MAX_GROUND_ACTIONS {
            // Too many: stop here (reported by `ground`).
            self.work.set(MAX_GROUNDING_WORK + 1);
            return;
        }
        found.push(b);
    }

    fn emit(&mut self, si: usize, found: Vec<Binding>) {
        for b in found {
            if !self.seen_actions.insert((si, b.clone())) {
                continue;
            }
            if self
                .excluded
                .iter()
                .any(|(s, pat)| *s == si && pat.iter().zip(&b).all(|(p, o)| p.is_none_or(|p| p == *o)))
            {
                continue;
            }
            let mut adds: Vec<Key> = self.schemas[si]
                .add
                .iter()
                .map(|a| {
                    let mut key = smallvec::smallvec![a.pred as u32];
                    key.extend(a.args.iter().map(|x| match *x {
                        Arg::Obj(o) => o,
                        Arg::Var(v) => b[v],
                    }));
                    key
                })
                .collect();
            if self.schemas[si].adl {
                // ADL parts, relaxed: fluent atoms may hold; only static atoms and equality decide.
                if self.adl_precondition(si, &b, Mode::Relaxed) == Gf::False {
                    continue;
                }
                adds.extend(
                    self.adl_effects(si, &b, Mode::Relaxed).into_iter().filter(|(_, _, add)| *add).map(|(_, k, _)| k),
                );
            }
            self.actions.push((si, b));
            for k in adds {
                self.reach(k);
            }
        }
    }

    fn explore(&mut self) {
        let mut init: Vec<Key> = self.init.iter().cloned().collect();
        init.sort();
        for k in init {
            self.reach(k);
        }
        // Schemas with no positive precondition fire once, unconditionally.
        for si in 0..self.schemas.len() {
            if self.schemas[si].pos.is_empty() {
                let mut binding = vec![None; self.schemas[si].n_params];
                let mut found = Vec::new();
                self.join(si, &[], &mut binding, &mut found);
                self.emit(si, found);
            }
        }
        while let Some(key) = self.queue.pop_front() {
            if self.exhausted() {
                return;
            }
            let p = key[0] as usize;
            for si in 0..self.schemas.len() {
                for pi in 0..self.schemas[si].pos.len() {
                    if self.schemas[si].pos[pi].pred != p {
                        continue;
                    }
                    let s = &self.schemas[si];
                    let mut binding = vec![None; s.n_params];
                    let mut bound = Vec::new();
                    if !Self::unify(s, &s.pos[pi], &key[1..], &mut binding, &mut bound) {
                        continue;
                    }
                    let rest: Vec<usize> = (0..s.pos.len()).filter(|&i| i != pi).collect();
                    let mut found = Vec::new();
                    self.join(si, &rest, &mut binding, &mut found);
                    self.emit(si, found);
                }
            }
        }
    }

    /// The objects of a type named in a quantifier.
    fn members_of_type(&self, ty: &str) -> std::rc::Rc<[u32]> {
        if let Some(m) = self.quantified_members.borrow().get(ty) {
            return m.clone();
        }
        let fits = fits_type(self.domain, &self.obj_type, ty);
        let m: std::rc::Rc<[u32]> = (0..self.objects.len() as u32).filter(|&o| fits[o as usize]).collect();
        self.quantified_members.borrow_mut().insert(ty.to_string(), m.clone());
        m
    }

    fn term_id(&self, t: &Term, b: &Bind) -> u32 {
        match t {
            Term::Var(v) => b.iter().rev().find(|(n, _)| *n == v).map(|x| x.1).expect("a checked variable"),
            Term::Obj(o) => self.obj_index[o.as_str()],
        }
    }

    fn key_of(&self, at: &Atom, b: &Bind) -> Key {
        let mut k = Key::new();
        k.push(self.pred_index[at.pred.as_str()] as u32);
        k.extend(at.args.iter().map(|t| self.term_id(t, b)));
        k
    }

    /// The bindings of an action's parameters.
    fn param_binding(&self, si: usize, b: &[u32]) -> Bind<'a> {
        let domain: &'a Domain = self.domain;
        domain.actions[self.schemas[si].action].params.iter().map(|p| p.name.as_str()).zip(b.iter().copied()).collect()
    }

    fn literal_gf(&self, l: &Literal, b: &Bind, neg: bool, mode: Mode) -> Gf {
        let pol = l.positive != neg;
        let truth = |t: bool| if t == pol { Gf::True } else { Gf::False };
        if l.atom.is_equality() {
            return truth(self.term_id(&l.atom.args[0], b) == self.term_id(&l.atom.args[1], b));
        }
        let k = self.key_of(&l.atom, b);
        if self.is_static[k[0] as usize] {
            return truth(self.init.contains(&k));
        }
        if mode == Mode::Final && !self.reached.contains(&k) {
            return truth(false);
        }
        Gf::Lit(k, pol)
    }

    /// A condition under a binding, negated when `neg`, folded as far as static and reached atoms allow.
    fn cond_gf<'c>(&self, c: &'c Condition, b: &mut Bind<'c>, neg: bool, mode: Mode) -> Gf {
        let mut parts = Vec::new();
        let conj = match c {
            Condition::Lit(l) => return self.literal_gf(l, b, neg, mode),
            Condition::Not(x) => return self.cond_gf(x, b, !neg, mode),
            Condition::And(v) | Condition::Or(v) => {
                let conj = matches!(c, Condition::And(_)) != neg;
                for x in v {
                    let g = self.cond_gf(x, b, neg, mode);
                    if g == if conj { Gf::False } else { Gf::True } {
                        return g;
                    }
                    parts.push(g);
                }
                conj
            }
            Condition::Imply(x, y) => {
                // x -> y is (not x) or y; negated: x and (not y).
                parts.push(self.cond_gf(x, b, !neg, mode));
                parts.push(self.cond_gf(y, b, neg, mode));
                neg
            }
            Condition::Exists(vars, x) | Condition::Forall(vars, x) => {
                let conj = matches!(c, Condition::Forall(..)) != neg;
                self.expand(vars, 0, x, b, neg, mode, conj, &mut parts);
                conj
            }
        };
        if conj { Gf::and(parts) } else { Gf::or(parts) }
    }

    /// Instantiates `body` for every binding of `vars[i..]`; stops early once a part decides the whole.
    #[allow(clippy::too_many_arguments)]
    fn expand<'c>(
        &self,
        vars: &'c [TypedName],
        i: usize,
        body: &'c Condition,
        b: &mut Bind<'c>,
        neg: bool,
        mode: Mode,
        conj: bool,
        parts: &mut Vec<Gf>,
    ) -> bool {
        if !self.step() {
            return true;
        }
        let Some(var) = vars.get(i) else {
            let g = self.cond_gf(body, b, neg, mode);
            let decides = g == if conj { Gf::False } else { Gf::True };
            if decides {
                parts.clear();
            }
            parts.push(g);
            return decides;
        };
        for &o in self.members_of_type(&var.ty).iter() {
            b.push((var.name.as_str(), o));
            let stop = self.expand(vars, i + 1, body, b, neg, mode, conj, parts);
            b.pop();
            if stop {
                return true;
            }
        }
        false
    }

    /// The ground literal effects of `e` under condition `cond`: (condition, atom, added).
    fn effect_gf<'c>(&self, e: &'c Effect, b: &mut Bind<'c>, cond: &Gf, mode: Mode, out: &mut Vec<(Gf, Key, bool)>) {
        match e {
            Effect::Lit(l) => out.push((cond.clone(), self.key_of(&l.atom, b), l.positive)),
            Effect::When(c, effs) => {
                let c2 = Gf::and([cond.clone(), self.cond_gf(c, b, false, mode)]);
                if c2 != Gf::False {
                    for x in effs {
                        self.effect_gf(x, b, &c2, mode, out);
                    }
                }
            }
            Effect::Forall(vars, effs) => self.expand_effects(vars, 0, effs, b, cond, mode, out),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn expand_effects<'c>(
        &self,
        vars: &'c [TypedName],
        i: usize,
        effs: &'c [Effect],
        b: &mut Bind<'c>,
        cond: &Gf,
        mode: Mode,
        out: &mut Vec<(Gf, Key, bool)>,
    ) {
        if !self.step() {
            return;
        }
        let Some(var) = vars.get(i) else {
            for x in effs {
                self.effect_gf(x, b, cond, mode, out);
            }
            return;
        };
        for &o in self.members_of_type(&var.ty).iter() {
            b.push((var.name.as_str(), o));
            self.expand_effects(vars, i + 1, effs, b, cond, mode, out);
            b.pop();
        }
    }

    /// The ADL precondition of a ground action (true when it has none).
    fn adl_precondition(&self, si: usize, b: &[u32], mode: Mode) -> Gf {
        let domain: &'a Domain = self.domain;
        let action = &domain.actions[self.schemas[si].action];
        let mut bind = self.param_binding(si, b);
        let mut parts = Vec::with_capacity(action.pre_adl.len());
        for c in &action.pre_adl {
            let g = self.cond_gf(c, &mut bind, false, mode);
            if g == Gf::False {
                return g;
            }
            parts.push(g);
        }
        Gf::and(parts)
    }

    /// The quantified and conditional effects of a ground action.
    fn adl_effects(&self, si: usize, b: &[u32], mode: Mode) -> Vec<(Gf, Key, bool)> {
        let domain: &'a Domain = self.domain;
        let action = &domain.actions[self.schemas[si].action];
        let mut bind = self.param_binding(si, b);
        let mut out = Vec::new();
        for e in &action.eff_adl {
            self.effect_gf(e, &mut bind, &Gf::True, mode, &mut out);
        }
        out
    }

    /// The cost of a ground action under the metric (1 without a metric), summed as the validator sums it.
    fn cost(&self, si: usize, b: &[u32], file: &str) -> Result<u32, PddlError> {
        if !self.metric {
            return Ok(1);
        }
        let domain: &'a Domain = self.domain;
        let action = &domain.actions[self.schemas[si].action];
        let names: Vec<(&str, String)> =
            self.param_binding(si, b).into_iter().map(|(n, o)| (n, self.objects[o as usize].clone())).collect();
        let sum = super::validate::action_cost(&action.cost, &self.values, &names).map_err(|e| {
            let args: Vec<&str> = names.iter().map(|(_, o)| o.as_str()).collect();
            PddlError::at(
                file,
                super::Pos::default(),
                format!("the action `({} {})`: {e}", action.name, args.join(" ")),
            )
        })?;
        Ok(sum.min(u32::MAX as u64 / 4) as u32)
    }

    fn atom_name(&self, key: &[u32]) -> String {
        if key[0] as usize == self.pred_names.len() {
            return "(goal-reached)".into();
        }
        let pred = &self.pred_names[key[0] as usize];
        let mut s = String::with_capacity(
            2 + pred.len() + key[1..].iter().map(|&o| 1 + self.objects[o as usize].len()).sum::<usize>(),
        );
        s.push('(');
        s.push_str(pred);
        for &o in &key[1..] {
            s.push(' ');
            s.push_str(&self.objects[o as usize]);
        }
        s.push(')');
        s
    }
}

/// Interning of facts during operator construction.
struct FactTable {
    names: Vec<String>,
    /// Atom key -> (fact of the atom, fact of its negation).
    ids: HashMap<Key, [Option<Fact>; 2]>,
}

impl FactTable {
    fn get(&mut self, g: &Grounder, negated: bool, key: &[u32]) -> Fact {
        if let Some(f) = self.ids.get(key).and_then(|x| x[negated as usize]) {
            return f;
        }
        let id = self.names.len() as Fact;
        let n = g.atom_name(key);
        self.names.push(if negated { format!("(not {n})") } else { n });
        self.ids.entry(Key::from_slice(key)).or_default()[negated as usize] = Some(id);
        id
    }
}

fn ground_key(a: &CAtom, b: &[u32]) -> Key {
    let mut k = smallvec::smallvec![a.pred as u32];
    k.extend(a.args.iter().map(|x| match *x {
        Arg::Obj(o) => o,
        Arg::Var(v) => b[v],
    }));
    k
}

fn goal_key(lit: &Literal, g: &Grounder) -> Key {
    let p = g.pred_names.iter().position(|n| *n == lit.atom.pred).expect("checked predicate") as u32;
    let mut k = smallvec::smallvec![p];
    for t in &lit.atom.args {
        if let Term::Obj(o) = t {
            k.push(g.objects.iter().position(|x| x == o).expect("checked object") as u32);
        }
    }
    k
}

/// A set of ground actions to leave out of a task: an action schema and, per parameter, the object it must be
/// bound to (`None`: any). This is how constraints from outside the symbolic model (geometry: a box that does
/// not fit a drawer, a grasp that failed) reach the search without editing the domain.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Exclusion {
    pub action: String,
    pub args: Vec<Option<String>>,
}

impl std::fmt::Display for Exclusion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "({}", self.action)?;
        for a in &self.args {
            write!(f, " {}", a.as_deref().unwrap_or("*"))?;
        }
        write!(f, ")")
    }
}

/// Grounds a problem. Fails only on input the parser could not rule out.
pub fn ground(domain: &Domain, problem: &Problem) -> Result<Task, PddlError> {
    ground_excluding(domain, problem, &[])
}

/// Grounds a problem without the ground actions that match one of `excluded` (unknown action or object
/// names match nothing).
pub fn ground_excluding(domain: &Domain, problem: &Problem, excluded: &[Exclusion]) -> Result<Task, PddlError> {
    match ground_within(domain, problem, excluded, None)? {
        Ok(task) => Ok(task),
        Err(limit) => Err(PddlError::at(&problem.file, super::Pos::default(), limit)),
    }
}

/// Grounds as [`ground_excluding`] does, stopping at `deadline`. A task too large to ground, or not grounded
/// by the deadline, is `Ok(Err(why))`: a limit reached, not bad input.
pub fn ground_within(
    domain: &Domain,
    problem: &Problem,
    excluded: &[Exclusion],
    deadline: Option<std::time::Instant>,
) -> Result<Result<Task, String>, PddlError> {
    let mut g = Grounder::new(domain, problem)?;
    g.deadline = deadline;
    for e in excluded {
        let Some(si) = g.schemas.iter().position(|s| s.name == e.action) else { continue };
        let pat: Option<Vec<Option<u32>>> = e
            .args
            .iter()
            .map(|a| match a {
                None => Some(None),
                Some(o) => g.objects.iter().position(|x| x == o).map(|i| Some(i as u32)),
            })
            .collect();
        if let Some(pat) = pat {
            g.excluded.push((si, pat));
        }
    }
    g.explore();
    if g.exhausted() {
        let widest = g.schemas.iter().max_by_key(|s| s.members.iter().map(|m| m.len() as f64).product::<f64>() as u64);
        let hint = widest
            .map(|s| {
                let sizes: Vec<String> = s.members.iter().map(|m| m.len().to_string()).collect();
                format!(
                    "; the action `{}` alone has {} parameters over [{}] objects",
                    s.name,
                    s.n_params,
                    sizes.join(" x ")
                )
            })
            .unwrap_or_default();
        if g.timed_out.get() {
            return Ok(Err(format!(
                "the time limit was reached while grounding ({} binding steps, {} ground actions so far)",
                g.work.get().min(MAX_GROUNDING_WORK),
                g.actions.len()
            )));
        }
        return Ok(Err(format!(
            "the task is too large to ground: grounding stopped after {} binding steps and {} ground actions (limits {MAX_GROUNDING_WORK} and {MAX_GROUND_ACTIONS}){hint}",
            g.work.get().min(MAX_GROUNDING_WORK),
            g.actions.len()
        )));
    }
    let _ = g.domain;
    let mut table = FactTable { names: Vec::new(), ids: HashMap::default() };
    let mut negated_needed: Vec<Key> = Vec::new();
    let mut negated_set: HashSet<Key> = HashSet::default();
    let need_neg = |k: Key, set: &mut HashSet<Key>, list: &mut Vec<Key>| {
        if set.insert(k.clone()) {
            list.push(k);
        }
    };
    // Operators over atom keys first (positive pre, negated pre, add, del, conditional effects).
    #[derive(Default)]
    struct RawCond {
        pre: Vec<Key>,
        npre: Vec<Key>,
        add: Vec<Key>,
        del: Vec<Key>,
    }
    struct Raw {
        name: String,
        pre: Vec<Key>,
        npre: Vec<Key>,
        add: Vec<Key>,
        del: Vec<Key>,
        conds: std::rc::Rc<Vec<RawCond>>,
        cost: u32,
    }
    let too_complex = |what: String| {
        PddlError::at(
            &domain.file,
            super::Pos::default(),
            format!(
                "{what} has more than {MAX_DISJUNCTS} alternatives in disjunctive normal form once grounded; this planner does not introduce axioms for it: split the action, or state the condition with fewer disjunctions"
            ),
        )
    };
    // Splits a conjunction of ground literals into positive atoms and negated atoms (which need complementary
    // facts).
    let split = |conj: &Conj, set: &mut HashSet<Key>, list: &mut Vec<Key>| {
        let (mut pos, mut neg) = (Vec::new(), Vec::new());
        for (k, positive) in conj {
            if *positive {
                pos.push(k.clone());
            } else {
                need_neg(k.clone(), set, list);
                neg.push(k.clone());
            }
        }
        (pos, neg)
    };
    let mut raws = Vec::with_capacity(g.actions.len());
    for (si, b) in &g.actions {
        let s = &g.schemas[*si];
        // Sized first: growing hundreds of names piece by piece was a tenth of grounding the kitchen.
        let mut name =
            String::with_capacity(s.name.len() + b.iter().map(|&o| 1 + g.objects[o as usize].len()).sum::<usize>());
        name.push_str(&s.name);
        for &o in b {
            name.push(' ');
            name.push_str(&g.objects[o as usize]);
        }
        let cost = g.cost(*si, b, &problem.file)?;
        let mut pre: Vec<Key> = s.pos.iter().filter(|a| !g.is_static[a.pred]).map(|a| ground_key(a, b)).collect();
        let mut npre = Vec::new();
        for a in s.neg.iter().filter(|a| !g.is_static[a.pred]) {
            let k = ground_key(a, b);
            if g.reached.contains(&k) {
                need_neg(k.clone(), &mut negated_set, &mut negated_needed);
                npre.push(k);
            }
        }
        let mut add: Vec<Key> = s.add.iter().map(|a| ground_key(a, b)).collect();
        let mut del: Vec<Key> = s.del.iter().map(|a| ground_key(a, b)).collect();
        let mut variants: Vec<Conj> = vec![Vec::new()];
        let mut conds = Vec::new();
        if s.adl {
            let f = g.adl_precondition(*si, b, Mode::Final);
            variants = dnf(&f).ok_or_else(|| too_complex(format!("the precondition of `({name})`")))?;
            if variants.is_empty() {
                continue; // the precondition can never hold
            }
            // Effects grouped by condition; an unconditional one joins the plain effects.
            // (condition, adds, deletes)
            let mut groups: Vec<(Gf, Vec<Key>, Vec<Key>)> = Vec::new();
            for (c, k, positive) in g.adl_effects(*si, b, Mode::Final) {
                if c == Gf::True {
                    if positive {
                        add.push(k)
                    } else {
                        del.push(k)
                    }
                    continue;
                }
                let i = match groups.iter().position(|(gc, _, _)| *gc == c) {
                    Some(i) => i,
                    None => {
                        groups.push((c, Vec::new(), Vec::new()));
                        groups.len() - 1
                    }
                };
                if positive { groups[i].1.push(k) } else { groups[i].2.push(k) }
            }
            for (c, cadd, cdel) in groups {
                let alternatives = dnf(&c).ok_or_else(|| too_complex(format!("an effect condition of `({name})`")))?;
                for conj in alternatives {
                    let (cpre, cnpre) = split(&conj, &mut negated_set, &mut negated_needed);
                    conds.push(RawCond { pre: cpre, npre: cnpre, add: cadd.clone(), del: cdel.clone() });
                }
            }
        }
        add.sort();
        add.dedup();
        del.sort();
        del.dedup();
        del.retain(|k| !add.contains(k));
        let conds = std::rc::Rc::new(conds);
        // One operator per variant; the last takes the action's own lists (a STRIPS action has one variant).
        let last = variants.len() - 1;
        for (i, conj) in variants.into_iter().enumerate() {
            let (vpre, vnpre) = split(&conj, &mut negated_set, &mut negated_needed);
            let (mut pre, mut npre, add, del, name) = if i == last {
                (
                    std::mem::take(&mut pre),
                    std::mem::take(&mut npre),
                    std::mem::take(&mut add),
                    std::mem::take(&mut del),
                    std::mem::take(&mut name),
                )
            } else {
                (pre.clone(), npre.clone(), add.clone(), del.clone(), name.clone())
            };
            pre.extend(vpre.into_iter().filter(|k| !g.is_static[k[0] as usize]));
            npre.extend(vnpre);
            raws.push(Raw { name, pre, npre, add, del, conds: conds.clone(), cost });
        }
    }
    // Goal.
    let mut goal_pos = Vec::new();
    let mut goal_neg = Vec::new();
    let mut unreachable_goal = None;
    for lit in &problem.goal {
        if lit.atom.is_equality() {
            let a = &lit.atom.args;
            let same = a[0] == a[1];
            if same != lit.positive && unreachable_goal.is_none() {
                unreachable_goal = Some(format!(
                    "the goal requires {}{}",
                    if lit.positive { "" } else { "not " },
                    "an equality that is false"
                ));
            }
            continue;
        }
        let k = goal_key(lit, &g);
        let p = k[0] as usize;
        if g.is_static[p] {
            if g.init.contains(&k) != lit.positive && unreachable_goal.is_none() {
                unreachable_goal = Some(format!(
                    "{}{} can never hold (its predicate is static)",
                    if lit.positive { "" } else { "not " },
                    g.atom_name(&k)
                ));
            }
            continue;
        }
        if lit.positive {
            if !g.reached.contains(&k) && unreachable_goal.is_none() {
                unreachable_goal = Some(format!("{} is not reachable even ignoring delete effects", g.atom_name(&k)));
            }
            goal_pos.push(k);
        } else if g.reached.contains(&k) {
            need_neg(k.clone(), &mut negated_set, &mut negated_needed);
            goal_neg.push(k);
        }
    }
    if !problem.goal_adl.is_empty() {
        let mut parts = Vec::new();
        for c in &problem.goal_adl {
            parts.push(g.cond_gf(c, &mut Vec::new(), false, Mode::Final));
        }
        let alternatives = dnf(&Gf::and(parts)).ok_or_else(|| too_complex("the goal".into()))?;
        match alternatives.len() {
            0 => {
                if unreachable_goal.is_none() {
                    unreachable_goal = Some(
                        "the goal's formula is false in every state reachable even ignoring delete effects".into(),
                    );
                }
            }
            1 => {
                let (p, n) = split(&alternatives[0], &mut negated_set, &mut negated_needed);
                goal_pos.extend(p);
                goal_neg.extend(n);
            }
            _ => {
                // A disjunctive goal: one zero-cost operator per alternative reaches `(goal-reached)`, and
                // every other operator deletes it, so a goal operator ends the plan (the goal is checked in
                // the last state, as an axiom would be).
                let reached_key = smallvec::smallvec![g.pred_names.len() as u32];
                for r in &mut raws {
                    r.del.push(reached_key.clone());
                }
                for conj in &alternatives {
                    let (p, n) = split(conj, &mut negated_set, &mut negated_needed);
                    raws.push(Raw {
                        name: GOAL_OPERATOR.into(),
                        pre: p,
                        npre: n,
                        add: vec![reached_key.clone()],
                        del: vec![],
                        conds: Default::default(),
                        cost: 0,
                    });
                }
                goal_pos.push(reached_key);
            }
        }
    }
    // Quantifiers expanded after reachability count against the same budget; a formula cut short by it must not
    // become an operator.
    if g.exhausted() {
        if g.timed_out.get() {
            return Ok(Err("the time limit was reached while grounding quantified formulas".into()));
        }
        return Ok(Err(format!(
            "the task is too large to ground: expanding its quantified formulas took more than {MAX_GROUNDING_WORK} binding steps"
        )));
    }
    // Atoms that hold initially and no operator deletes are effectively static.
    let mut deleted: HashSet<&Key> = HashSet::default();
    for r in &raws {
        deleted.extend(r.del.iter());
        for c in r.conds.iter() {
            deleted.extend(c.del.iter());
        }
    }
    let eff_static = |k: &Key| g.init.contains(k) && !deleted.contains(k);
    // Relevant atoms: in some precondition or the goal (positively), or negated somewhere.
    let mut relevant: HashSet<Key> = HashSet::default();
    for r in &raws {
        relevant.extend(r.pre.iter().filter(|k| !eff_static(k)).cloned());
        for c in r.conds.iter() {
            relevant.extend(c.pre.iter().filter(|k| !eff_static(k)).cloned());
        }
    }
    relevant.extend(goal_pos.iter().cloned());
    let is_neg_needed = |k: &Key| negated_set.contains(k);
    let facts_of = |pre: &[Key], npre: &[Key], table: &mut FactTable| {
        let mut out: Vec<Fact> = Vec::new();
        for k in pre {
            if !eff_static(k) {
                out.push(table.get(&g, false, k));
            }
        }
        for k in npre {
            out.push(table.get(&g, true, k));
        }
        out.sort_unstable();
        out.dedup();
        out
    };
    let effects_of = |adds: &[Key], dels: &[Key], table: &mut FactTable| {
        let mut add = Vec::new();
        let mut del = Vec::new();
        for k in adds {
            if relevant.contains(k) {
                add.push(table.get(&g, false, k));
            }
            if is_neg_needed(k) {
                del.push(table.get(&g, true, k));
            }
        }
        for k in dels {
            if relevant.contains(k) {
                del.push(table.get(&g, false, k));
            }
            if is_neg_needed(k) {
                add.push(table.get(&g, true, k));
            }
        }
        add.sort_unstable();
        add.dedup();
        del.sort_unstable();
        del.dedup();
        (add, del)
    };

    let mut ops = Vec::with_capacity(raws.len());
    for r in &raws {
        let pre = facts_of(&r.pre, &r.npre, &mut table);
        let (add, del) = effects_of(&r.add, &r.del, &mut table);
        let mut cond = Vec::new();
        for c in r.conds.iter() {
            let (cadd, cdel) = effects_of(&c.add, &c.del, &mut table);
            if cadd.is_empty() && cdel.is_empty() {
                continue;
            }
            cond.push(CondEffect { cond: facts_of(&c.pre, &c.npre, &mut table), add: cadd, del: cdel });
        }
        ops.push(Operator { name: r.name.clone(), pre, add, del, cond, cost: r.cost });
    }
    let mut goal: Vec<Fact> = goal_pos.iter().map(|k| table.get(&g, false, k)).collect();
    goal.extend(goal_neg.iter().map(|k| table.get(&g, true, k)));
    goal.sort_unstable();
    goal.dedup();
    // Initial state: relevant atoms of the initial state, and the negations of atoms not in it.
    let mut init_facts = Vec::new();
    let mut init_keys: Vec<&Key> = g.init.iter().collect();
    init_keys.sort();
    for k in init_keys {
        if relevant.contains(k) {
            init_facts.push(table.get(&g, false, k));
        }
    }
    for k in &negated_needed {
        if !g.init.contains(k) {
            init_facts.push(table.get(&g, true, k));
        }
    }
    let n_facts = table.names.len();
    let init = State::from_facts(n_facts, init_facts);
    let stats = GroundStats {
        reachable_actions: g.actions.len(),
        reachable_atoms: g.reached.iter().filter(|k| !g.is_static[k[0] as usize]).count(),
        static_predicates: g.is_static.iter().filter(|s| **s).count(),
        negated_facts: negated_needed.len(),
    };
    let mut task =
        Task { facts: table.names, operators: ops, init, goal, stats, unreachable_goal, metric: problem.metric };
    prune_unreachable(&mut task);
    Ok(Ok(task))
}

/// Drops operators that relaxed exploration from the initial state (with complementary facts) cannot fire,
/// and conditional effects that cannot fire; records an unreachable goal fact.
fn prune_unreachable(task: &mut Task) {
    let n = task.facts.len();
    let relaxed = task.relaxed_operators();
    let mut reached = vec![false; n];
    let mut queue: Vec<Fact> = Vec::new();
    for f in task.init.facts() {
        reached[f as usize] = true;
        queue.push(f);
    }
    let mut pre_of: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut missing: Vec<usize> = Vec::with_capacity(relaxed.len());
    let mut fired = vec![false; relaxed.len()];
    for (i, o) in relaxed.iter().enumerate() {
        for &f in &o.pre {
            pre_of[f as usize].push(i as u32);
        }
        missing.push(o.pre.len());
    }
    let mut ready: Vec<usize> = (0..relaxed.len()).filter(|&i| missing[i] == 0).collect();
    loop {
        while let Some(i) = ready.pop() {
            if fired[i] {
                continue;
            }
            fired[i] = true;
            for &f in &relaxed[i].add {
                if !reached[f as usize] {
                    reached[f as usize] = true;
                    queue.push(f);
                }
            }
        }
        let Some(f) = queue.pop() else { break };
        for &o in &pre_of[f as usize] {
            missing[o as usize] -= 1;
            if missing[o as usize] == 0 {
                ready.push(o as usize);
            }
        }
    }
    // Relaxed operators come per operator: the operator itself, then one per conditional effect.
    let mut keep_op = vec![false; task.operators.len()];
    let mut keep_cond: Vec<Vec<bool>> = task.operators.iter().map(|o| vec![false; o.cond.len()]).collect();
    for (i, r) in relaxed.iter().enumerate() {
        if fired[i] {
            match r.effect {
                None => keep_op[r.owner as usize] = true,
                Some(c) => keep_cond[r.owner as usize][c] = true,
            }
        }
    }
    let ops = std::mem::take(&mut task.operators);
    task.operators = ops
        .into_iter()
        .zip(keep_op)
        .zip(keep_cond)
        .filter(|((_, k), _)| *k)
        .map(|((mut o, _), kc)| {
            let mut it = kc.into_iter();
            o.cond.retain(|_| it.next().unwrap_or(false));
            o
        })
        .collect();
    if task.unreachable_goal.is_none()
        && let Some(g) = task.goal.iter().find(|g| !reached[**g as usize])
    {
        task.unreachable_goal =
            Some(format!("{} is not reachable even ignoring delete effects", task.facts[*g as usize]));
    }
}
