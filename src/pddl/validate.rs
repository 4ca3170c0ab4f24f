//! The plan validator: replays a plan against the lifted domain and problem (independently of grounding),
//! checking each step's action, arguments and types, every precondition (with ADL's semantics: quantifiers
//! range over the objects of their type, conditional effects fire on the state before the step, deletes
//! before adds), and the goal at the end; it sums the plan's cost under the problem's metric. It reports the
//! first step that fails and why.

use std::collections::BTreeMap;

use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};

use super::ast::{Atom, Condition, CostTerm, Domain, Effect, Literal, Problem, Term, TypedName};
use super::plan::PlanStep;

/// Why a plan is not valid.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ValidationError {
    #[error("step {step} `{action}`: {reason}")]
    Step { step: usize, action: String, reason: String },
    #[error("the plan ends without reaching the goal: {0}")]
    GoalNotReached(String),
}

/// A ground atom (or function term) by names: predicate, objects.
pub type GroundAtom = (String, Vec<String>);

fn show(a: &GroundAtom) -> String {
    if a.1.is_empty() { format!("({})", a.0) } else { format!("({} {})", a.0, a.1.join(" ")) }
}

/// Variable bindings, innermost last.
pub type Binding<'a> = Vec<(&'a str, String)>;

fn value(t: &Term, b: &Binding) -> String {
    match t {
        Term::Var(v) => b.iter().rev().find(|(n, _)| *n == v).map(|(_, o)| o.clone()).unwrap_or_default(),
        Term::Obj(o) => o.clone(),
    }
}

fn ground(atom: &Atom, b: &Binding) -> GroundAtom {
    (atom.pred.clone(), atom.args.iter().map(|t| value(t, b)).collect())
}

struct World<'a> {
    domain: &'a Domain,
    /// Every object and constant with its declared type.
    objects: Vec<(&'a str, &'a str)>,
    members: std::cell::RefCell<HashMap<String, Vec<String>>>,
}

impl<'a> World<'a> {
    fn members(&self, ty: &str) -> Vec<String> {
        self.members
            .borrow_mut()
            .entry(ty.to_string())
            .or_insert_with(|| {
                self.objects.iter().filter(|(_, t)| self.domain.is_subtype(t, ty)).map(|(o, _)| o.to_string()).collect()
            })
            .clone()
    }

    fn literal(&self, l: &Literal, b: &Binding, s: &HashSet<GroundAtom>) -> bool {
        let g = ground(&l.atom, b);
        let truth = if l.atom.is_equality() { g.1[0] == g.1[1] } else { s.contains(&g) };
        truth == l.positive
    }

    /// Whether `c` holds in `s` under `b`.
    fn holds<'c>(&self, c: &'c Condition, b: &mut Binding<'c>, s: &HashSet<GroundAtom>) -> bool {
        match c {
            Condition::Lit(l) => self.literal(l, b, s),
            Condition::And(v) => v.iter().all(|x| self.holds(x, b, s)),
            Condition::Or(v) => v.iter().any(|x| self.holds(x, b, s)),
            Condition::Not(x) => !self.holds(x, b, s),
            Condition::Imply(x, y) => !self.holds(x, b, s) || self.holds(y, b, s),
            Condition::Exists(vars, x) => self.quantify(vars, b, &mut |b| self.holds(x, b, s), true),
            Condition::Forall(vars, x) => !self.quantify(vars, b, &mut |b| !self.holds(x, b, s), true),
        }
    }

    /// Calls `f` on each binding of `vars` until it returns `stop`; whether some call returned `stop`.
    fn quantify<'c>(
        &self,
        vars: &'c [TypedName],
        b: &mut Binding<'c>,
        f: &mut dyn FnMut(&mut Binding<'c>) -> bool,
        stop: bool,
    ) -> bool {
        let Some((first, rest)) = vars.split_first() else {
            return f(b) == stop;
        };
        for o in self.members(&first.ty) {
            b.push((first.name.as_str(), o));
            let hit = self.quantify(rest, b, f, stop);
            b.pop();
            if hit {
                return true;
            }
        }
        false
    }

    /// Collects the atoms an effect adds and deletes when applied in `s`.
    fn effect<'c>(
        &self,
        e: &'c Effect,
        b: &mut Binding<'c>,
        s: &HashSet<GroundAtom>,
        adds: &mut Vec<GroundAtom>,
        dels: &mut Vec<GroundAtom>,
    ) {
        match e {
            Effect::Lit(l) => {
                if l.positive {
                    adds.push(ground(&l.atom, b))
                } else {
                    dels.push(ground(&l.atom, b))
                }
            }
            Effect::Forall(vars, effs) => {
                self.quantify(
                    vars,
                    b,
                    &mut |b| {
                        for x in effs {
                            self.effect(x, b, s, adds, dels);
                        }
                        false
                    },
                    true,
                );
            }
            Effect::When(c, effs) => {
                if self.holds(c, b, s) {
                    for x in effs {
                        self.effect(x, b, s, adds, dels);
                    }
                }
            }
        }
    }
}

/// What a valid plan costs: its length, and the sum of its action costs under the metric (the length when
/// the problem has no metric).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PlanCost {
    pub length: usize,
    pub cost: u64,
}

/// Replays `plan`; `Ok(())` when every step applies and the goal holds at the end.
pub fn validate(domain: &Domain, problem: &Problem, plan: &[PlanStep]) -> Result<(), ValidationError> {
    validate_cost(domain, problem, plan).map(|_| ())
}

/// The value of an action's cost under a binding (`Err`: a function without a value).
pub fn action_cost(terms: &[CostTerm], values: &HashMap<GroundAtom, f64>, b: &Binding) -> Result<u64, String> {
    let mut sum = 0u64;
    for t in terms {
        sum = sum.saturating_add(match t {
            CostTerm::Const(c) => *c,
            CostTerm::Function(f) => {
                let g = ground(f, b);
                match values.get(&g) {
                    Some(v) => *v as u64,
                    None => return Err(format!("its cost {} has no value in the problem's `:init`", show(&g))),
                }
            }
        });
    }
    Ok(sum)
}

/// Function values of the problem's `:init`.
pub fn function_values(problem: &Problem) -> HashMap<GroundAtom, f64> {
    problem.values.iter().map(|(f, v)| (ground(f, &Vec::new()), *v)).collect()
}

/// Replays `plan` as [`validate`] does and returns its length and cost.
pub fn validate_cost(domain: &Domain, problem: &Problem, plan: &[PlanStep]) -> Result<PlanCost, ValidationError> {
    let mut types: BTreeMap<&str, &str> = domain.constants.iter().map(|k| (k.name.as_str(), k.ty.as_str())).collect();
    for o in &problem.objects {
        types.insert(&o.name, &o.ty);
    }
    let world = World { domain, objects: types.iter().map(|(o, t)| (*o, *t)).collect(), members: Default::default() };
    let values = function_values(problem);
    let mut state: HashSet<GroundAtom> = problem.init.iter().map(|a| ground(a, &Vec::new())).collect();
    let mut cost = 0u64;
    for (i, step) in plan.iter().enumerate() {
        let n = i + 1;
        let fail = |reason: String| ValidationError::Step { step: n, action: step.to_string(), reason };
        let Some(action) = domain.action(&step.name) else {
            return Err(fail(format!("the domain has no action `{}`", step.name)));
        };
        if action.params.len() != step.args.len() {
            return Err(fail(format!(
                "`{}` takes {} arguments, got {}",
                action.name,
                action.params.len(),
                step.args.len()
            )));
        }
        let mut binding: Binding = Vec::new();
        for (p, a) in action.params.iter().zip(&step.args) {
            let Some(ty) = types.get(a.as_str()) else {
                return Err(fail(format!("`{a}` is not an object of the problem")));
            };
            if !domain.is_subtype(ty, &p.ty) {
                return Err(fail(format!("`{a}` is a {ty}, but `?{}` must be a {}", p.name, p.ty)));
            }
            binding.push((p.name.as_str(), a.clone()));
        }
        for l in &action.pre {
            if !world.literal(l, &binding, &state) {
                return Err(fail(failed_literal(l, &binding, "precondition")));
            }
        }
        for c in &action.pre_adl {
            if !world.holds(c, &mut binding, &state) {
                return Err(fail(format!("the precondition's formula at {} is false", formula_pos(domain, c))));
            }
        }
        if problem.metric {
            cost = cost.saturating_add(action_cost(&action.cost, &values, &binding).map_err(fail)?);
        } else {
            cost += 1;
        }
        let (mut adds, mut dels) = (Vec::new(), Vec::new());
        for l in &action.eff {
            let g = ground(&l.atom, &binding);
            if l.positive { adds.push(g) } else { dels.push(g) }
        }
        for e in &action.eff_adl {
            world.effect(e, &mut binding, &state, &mut adds, &mut dels);
        }
        for g in dels {
            state.remove(&g);
        }
        state.extend(adds);
    }
    for l in &problem.goal {
        if !world.literal(l, &Vec::new(), &state) {
            return Err(ValidationError::GoalNotReached(failed_literal(l, &Vec::new(), "goal")));
        }
    }
    for c in &problem.goal_adl {
        if !world.holds(c, &mut Vec::new(), &state) {
            return Err(ValidationError::GoalNotReached(format!(
                "the goal's formula at {}:{} is false",
                problem.file,
                first_atom(c).map_or(0, |a| a.pos.line)
            )));
        }
    }
    Ok(PlanCost { length: plan.len(), cost })
}

/// Why a literal of a precondition or goal (`what`) is false.
fn failed_literal(l: &Literal, b: &Binding, what: &str) -> String {
    let g = ground(&l.atom, b);
    if l.atom.is_equality() {
        format!("{}(= {} {}) is false", if l.positive { "" } else { "not " }, g.1[0], g.1[1])
    } else if l.positive {
        format!("{what} {} does not hold", show(&g))
    } else {
        format!("{what} (not {}) does not hold", show(&g))
    }
}

fn first_atom(c: &Condition) -> Option<&Atom> {
    let mut found = None;
    let _ = c.visit_atoms(&mut Vec::new(), &mut |a, _| {
        found = Some(a);
        Err(())
    });
    found
}

fn formula_pos(domain: &Domain, c: &Condition) -> String {
    format!("{}:{}", domain.file, first_atom(c).map_or(0, |a| a.pos.line))
}
