//! The plan validator: replays a plan against the lifted domain and problem (independently of grounding),
//! checking each step's action, arguments and types, every precondition, and the goal at the end. It reports
//! the first step that fails and why.

use std::collections::{BTreeMap, BTreeSet};

use super::ast::{Atom, Domain, Literal, Problem, Term};
use super::plan::PlanStep;

/// Why a plan is not valid.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ValidationError {
    #[error("step {step} `{action}`: {reason}")]
    Step { step: usize, action: String, reason: String },
    #[error("the plan ends without reaching the goal: {0}")]
    GoalNotReached(String),
}

type GroundAtom = (String, Vec<String>);

fn show(a: &GroundAtom) -> String {
    if a.1.is_empty() { format!("({})", a.0) } else { format!("({} {})", a.0, a.1.join(" ")) }
}

fn ground(atom: &Atom, binding: &BTreeMap<&str, &str>) -> GroundAtom {
    let args = atom
        .args
        .iter()
        .map(|t| match t {
            Term::Var(v) => binding[v.as_str()].to_string(),
            Term::Obj(o) => o.clone(),
        })
        .collect();
    (atom.pred.clone(), args)
}

fn holds(l: &Literal, binding: &BTreeMap<&str, &str>, state: &BTreeSet<GroundAtom>) -> Result<(), String> {
    let g = ground(&l.atom, binding);
    let truth = if l.atom.is_equality() { g.1[0] == g.1[1] } else { state.contains(&g) };
    if truth == l.positive {
        Ok(())
    } else if l.atom.is_equality() {
        Err(format!("{}(= {} {}) is false", if l.positive { "" } else { "not " }, g.1[0], g.1[1]))
    } else if l.positive {
        Err(format!("precondition {} does not hold", show(&g)))
    } else {
        Err(format!("precondition (not {}) does not hold", show(&g)))
    }
}

/// Replays `plan`; `Ok(())` when every step applies and the goal holds at the end.
pub fn validate(domain: &Domain, problem: &Problem, plan: &[PlanStep]) -> Result<(), ValidationError> {
    let mut types: BTreeMap<&str, &str> = domain.constants.iter().map(|k| (k.name.as_str(), k.ty.as_str())).collect();
    for o in &problem.objects {
        types.insert(&o.name, &o.ty);
    }
    let mut state: BTreeSet<GroundAtom> = BTreeSet::new();
    for a in &problem.init {
        state.insert(ground(a, &BTreeMap::new()));
    }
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
        let mut binding: BTreeMap<&str, &str> = BTreeMap::new();
        for (p, a) in action.params.iter().zip(&step.args) {
            let Some(ty) = types.get(a.as_str()) else {
                return Err(fail(format!("`{a}` is not an object of the problem")));
            };
            if !domain.is_subtype(ty, &p.ty) {
                return Err(fail(format!("`{a}` is a {ty}, but `?{}` must be a {}", p.name, p.ty)));
            }
            binding.insert(&p.name, a);
        }
        for l in &action.pre {
            holds(l, &binding, &state).map_err(fail)?;
        }
        let (adds, dels): (Vec<&Literal>, Vec<&Literal>) = action.eff.iter().partition(|l| l.positive);
        for l in dels {
            state.remove(&ground(&l.atom, &binding));
        }
        for l in adds {
            state.insert(ground(&l.atom, &binding));
        }
    }
    for l in &problem.goal {
        holds(l, &BTreeMap::new(), &state)
            .map_err(|e| ValidationError::GoalNotReached(e.replace("precondition ", "goal ")))?;
    }
    Ok(())
}
