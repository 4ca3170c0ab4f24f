//! Type checking of a parsed task against its declared types: every argument of an atom in `:init` and the
//! goal must be an object of the predicate's parameter type (or a subtype), and every atom in an action's
//! precondition or effect must not pass a variable or constant whose type cannot be the parameter's (types
//! that are neither subtype nor supertype of each other). Without it a typo such as `(hand-empty sugar_box)`
//! grounds to nothing and the task is reported unsolvable.

use std::collections::HashMap;

use super::ast::{Atom, Domain, Problem, Term, TypedName};
use super::{PddlError, Pos};

/// Object and constant name -> declared type, looked up once per argument.
fn types_of<'a>(domain: &'a Domain, problem: Option<&'a Problem>) -> HashMap<&'a str, &'a str> {
    domain
        .constants
        .iter()
        .chain(problem.map(|p| p.objects.as_slice()).unwrap_or(&[]))
        .map(|o| (o.name.as_str(), o.ty.as_str()))
        .collect()
}

fn check_atom(
    domain: &Domain,
    file: &str,
    atom: &Atom,
    pos: Pos,
    arg_type: &dyn Fn(&Term) -> Option<String>,
    ground: bool,
    context: &str,
) -> Result<(), PddlError> {
    if atom.is_equality() {
        return Ok(());
    }
    let Some(pred) = domain.predicate(&atom.pred) else { return Ok(()) };
    for (i, (arg, param)) in atom.args.iter().zip(&pred.params).enumerate() {
        let Some(ty) = arg_type(arg) else { continue };
        let fits = if ground {
            domain.is_subtype(&ty, &param.ty)
        } else {
            domain.is_subtype(&ty, &param.ty) || domain.is_subtype(&param.ty, &ty)
        };
        if !fits {
            let shown = match arg {
                Term::Var(v) => format!("?{v}"),
                Term::Obj(o) => o.clone(),
            };
            return Err(PddlError::at(
                file,
                pos,
                format!(
                    "{context}: argument {} of ({} ...) is {shown} of type `{ty}`, but `{}` takes a `{}` there",
                    i + 1,
                    atom.pred,
                    atom.pred,
                    param.ty
                ),
            ));
        }
    }
    Ok(())
}

/// Checks the domain's action schemas (quantified variables have the types their quantifier gives).
pub fn check_domain(domain: &Domain) -> Result<(), PddlError> {
    let constants = types_of(domain, None);
    for a in &domain.actions {
        let check = |atom: &Atom, scope: &[&TypedName], what: &str| {
            let arg_type = |t: &Term| match t {
                Term::Var(v) => scope.iter().rev().find(|p| p.name == *v).map(|p| p.ty.clone()),
                Term::Obj(o) => constants.get(o.as_str()).map(|t| t.to_string()),
            };
            let pos = if atom.pos == Pos::default() { a.pos } else { atom.pos };
            check_atom(domain, &domain.file, atom, pos, &arg_type, false, &format!("action `{}`, {what}", a.name))
        };
        let params: Vec<&TypedName> = a.params.iter().collect();
        for l in &a.pre {
            check(&l.atom, &params, "precondition")?;
        }
        for c in &a.pre_adl {
            c.visit_atoms(&mut params.clone(), &mut |atom, scope| check(atom, scope, "precondition"))?;
        }
        for l in &a.eff {
            check(&l.atom, &params, "effect")?;
        }
        for e in &a.eff_adl {
            e.visit_atoms(&mut params.clone(), &mut |atom, scope, eff| {
                check(atom, scope, if eff { "effect" } else { "`when` condition" })
            })?;
        }
    }
    Ok(())
}

/// Checks the problem's initial state and goal.
pub fn check_problem(domain: &Domain, problem: &Problem) -> Result<(), PddlError> {
    let objects = types_of(domain, Some(problem));
    let arg_type = |t: &Term| match t {
        Term::Obj(o) => objects.get(o.as_str()).map(|t| t.to_string()),
        Term::Var(_) => None,
    };
    for a in &problem.init {
        check_atom(domain, &problem.file, a, a.pos, &arg_type, true, ":init")?;
    }
    for l in &problem.goal {
        check_atom(domain, &problem.file, &l.atom, l.atom.pos, &arg_type, true, ":goal")?;
    }
    for c in &problem.goal_adl {
        c.visit_atoms(&mut Vec::new(), &mut |atom, scope| {
            let arg_type = |t: &Term| match t {
                Term::Obj(o) => objects.get(o.as_str()).map(|t| t.to_string()),
                Term::Var(v) => scope.iter().rev().find(|p| p.name == *v).map(|p| p.ty.clone()),
            };
            check_atom(domain, &problem.file, atom, atom.pos, &arg_type, false, ":goal")
        })?;
    }
    Ok(())
}
