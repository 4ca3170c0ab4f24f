//! Parsing PDDL domains and problems (PDDL 1.2 typing with `either`, ADL: negation, disjunction, implication,
//! quantifiers and conditional effects; equality; action costs) from s-expressions into the lifted model, and
//! checking them: every predicate, function, object, type and variable must be declared (in scope, for
//! quantified variables); arities must match. Anything outside the supported fragment (derived predicates,
//! numeric fluents beyond `total-cost`, durative actions, ...) is an explicit "not supported" error naming it.

use std::collections::{BTreeMap, BTreeSet};

use super::ast::*;
use super::sexpr::{self, SExpr};
use super::{PddlError, Pos};

/// Requirements this planner implements.
pub const SUPPORTED_REQUIREMENTS: [&str; 11] = [
    ":strips",
    ":typing",
    ":negative-preconditions",
    ":equality",
    ":disjunctive-preconditions",
    ":existential-preconditions",
    ":universal-preconditions",
    ":quantified-preconditions",
    ":conditional-effects",
    ":adl",
    ":action-costs",
];

/// Requirements of PDDL 2.1 to 3.1 this planner does not implement, with what they are.
const UNSUPPORTED_REQUIREMENTS: [(&str, &str); 10] = [
    (":derived-predicates", "derived predicates (axioms)"),
    (":fluents", "numeric fluents beyond `total-cost`"),
    (":numeric-fluents", "numeric fluents beyond `total-cost`"),
    (":object-fluents", "object fluents"),
    (":durative-actions", "durative actions"),
    (":duration-inequalities", "durative actions"),
    (":continuous-effects", "continuous effects"),
    (":timed-initial-literals", "timed initial literals"),
    (":preferences", "preferences"),
    (":constraints", "state trajectory constraints"),
];

struct Ctx<'a> {
    file: &'a str,
}

impl Ctx<'_> {
    fn err<T>(&self, pos: Pos, msg: impl Into<String>) -> Result<T, PddlError> {
        Err(PddlError::at(self.file, pos, msg))
    }

    fn list<'e, 't>(&self, e: &'e SExpr<'t>, what: &str) -> Result<&'e [SExpr<'t>], PddlError> {
        match e {
            SExpr::List(v, _) => Ok(v),
            SExpr::Atom(..) => self.err(e.pos(), format!("expected {what}, found {}", e.describe())),
        }
    }

    fn atom<'e>(&self, e: &'e SExpr, what: &str) -> Result<&'e str, PddlError> {
        match e {
            SExpr::Atom(s, _) => Ok(s),
            SExpr::List(..) => self.err(e.pos(), format!("expected {what}, found {}", e.describe())),
        }
    }

    fn name(&self, e: &SExpr, what: &str) -> Result<String, PddlError> {
        let s = self.atom(e, what)?;
        if s.starts_with('?') || s.starts_with(':') || s == "-" {
            return self.err(e.pos(), format!("expected {what}, found `{s}`"));
        }
        Ok(s.to_string())
    }

    /// `a b - t c - (either ..)` lists: names (or `?variables` when `vars`) with their types.
    fn typed_list(&self, items: &[SExpr], vars: bool, what: &str) -> Result<Vec<TypedName>, PddlError> {
        let mut out = Vec::new();
        let mut pending: Vec<(String, Pos)> = Vec::new();
        let mut i = 0;
        while i < items.len() {
            let e = &items[i];
            let s = self.atom(e, what)?;
            if s == "-" {
                let Some(t) = items.get(i + 1) else {
                    return self.err(e.pos(), "expected a type after `-`");
                };
                let ty = match t.list() {
                    Some(l) if l.first().and_then(|h| h.atom()) == Some("either") => {
                        let names =
                            l[1..].iter().map(|x| self.name(x, "a type name")).collect::<Result<Vec<_>, _>>()?;
                        if names.is_empty() {
                            return self.err(t.pos(), "`(either)` names no type");
                        }
                        if names.len() == 1 { names[0].clone() } else { format!("(either {})", names.join(" ")) }
                    }
                    _ => self.name(t, "a type name")?,
                };
                if pending.is_empty() {
                    return self.err(e.pos(), format!("`- {ty}` has no {what} before it"));
                }
                for (n, p) in pending.drain(..) {
                    out.push(TypedName { name: n, ty: ty.clone(), pos: p });
                }
                i += 2;
                continue;
            }
            if vars {
                if !s.starts_with('?') || s.len() < 2 {
                    return self.err(e.pos(), format!("expected a variable like `?x`, found `{s}`"));
                }
                pending.push((s[1..].to_string(), e.pos()));
            } else {
                pending.push((self.name(e, what)?, e.pos()));
            }
            i += 1;
        }
        for (n, p) in pending {
            out.push(TypedName { name: n, ty: "object".into(), pos: p });
        }
        Ok(out)
    }

    fn term(&self, e: &SExpr) -> Result<Term, PddlError> {
        let s = self.atom(e, "a variable or an object")?;
        if let Some(v) = s.strip_prefix('?') {
            if v.is_empty() {
                return self.err(e.pos(), "`?` is not a variable name");
            }
            Ok(Term::Var(v.to_string()))
        } else {
            Ok(Term::Obj(self.name(e, "a variable or an object")?))
        }
    }

    fn atom_formula(&self, e: &SExpr) -> Result<Atom, PddlError> {
        let l = self.list(e, "an atom like `(p ?x)`")?;
        let Some(head) = l.first() else {
            return self.err(e.pos(), "expected an atom like `(p ?x)`, found `()`");
        };
        let pred = self.atom(head, "a predicate name")?;
        if pred.starts_with('?') || pred.starts_with(':') {
            return self.err(head.pos(), format!("expected a predicate name, found `{pred}`"));
        }
        let args = l[1..].iter().map(|a| self.term(a)).collect::<Result<Vec<_>, _>>()?;
        Ok(Atom { pred: pred.to_string(), args, pos: e.pos() })
    }

    /// `(?x ?y - t)` after `forall` or `exists`.
    fn quantified(&self, l: &[SExpr], e: &SExpr, q: &str) -> Result<Vec<TypedName>, PddlError> {
        if l.len() != 3 {
            return self.err(e.pos(), format!("`{q}` takes a variable list and one formula: `({q} (?x - t) ...)`"));
        }
        let vars = self.typed_list(self.list(&l[1], "a variable list like `(?x - t)`")?, true, "a variable")?;
        if vars.is_empty() {
            return self.err(l[1].pos(), format!("`{q}` has no variables"));
        }
        Ok(vars)
    }

    /// A precondition or goal formula: literals, `and`, `or`, `not` (of any formula), `imply`, `exists`,
    /// `forall`.
    fn condition(&self, e: &SExpr, context: &str) -> Result<Condition, PddlError> {
        let l = self.list(e, &format!("a {context} formula"))?;
        let Some(head) = l.first() else {
            return Ok(Condition::And(vec![])); // `()` is the empty conjunction
        };
        let all = |items: &[SExpr]| items.iter().map(|c| self.condition(c, context)).collect::<Result<Vec<_>, _>>();
        match head.atom() {
            Some("and") => Ok(Condition::And(all(&l[1..])?)),
            Some("or") => Ok(Condition::Or(all(&l[1..])?)),
            Some("not") => {
                if l.len() != 2 {
                    return self.err(e.pos(), "`not` takes exactly one formula");
                }
                Ok(match self.condition(&l[1], context)? {
                    Condition::Lit(lit) => Condition::Lit(Literal { positive: !lit.positive, atom: lit.atom }),
                    other => Condition::Not(Box::new(other)),
                })
            }
            Some("imply") => {
                if l.len() != 3 {
                    return self.err(e.pos(), "`imply` takes two formulas: `(imply CONDITION CONSEQUENCE)`");
                }
                Ok(Condition::Imply(
                    Box::new(self.condition(&l[1], context)?),
                    Box::new(self.condition(&l[2], context)?),
                ))
            }
            Some(q @ ("exists" | "forall")) => {
                let vars = self.quantified(l, e, q)?;
                let body = Box::new(self.condition(&l[2], context)?);
                Ok(if q == "exists" { Condition::Exists(vars, body) } else { Condition::Forall(vars, body) })
            }
            Some(h @ ("when" | "increase" | "decrease" | "assign" | "scale-up" | "scale-down")) => {
                self.err(head.pos(), format!("`{h}` is an effect and cannot appear in a {context}"))
            }
            Some(h) if matches!(h, "<" | ">" | "<=" | ">=") => {
                self.err(head.pos(), format!("numeric comparison `{h}` is not supported (`:numeric-fluents`)"))
            }
            _ => Ok(Condition::Lit(Literal { positive: true, atom: self.atom_formula(e)? })),
        }
    }

    /// A precondition or goal, split into its top-level literals and its other conjuncts.
    fn conjunction(
        &self,
        e: &SExpr,
        lits: &mut Vec<Literal>,
        rest: &mut Vec<Condition>,
        context: &str,
    ) -> Result<(), PddlError> {
        fn split(c: Condition, lits: &mut Vec<Literal>, rest: &mut Vec<Condition>) {
            match c {
                Condition::And(v) => v.into_iter().for_each(|c| split(c, lits, rest)),
                Condition::Lit(l) => lits.push(l),
                other => rest.push(other),
            }
        }
        split(self.condition(e, context)?, lits, rest);
        Ok(())
    }

    /// An effect: literals (into `a.eff`), `and`, `forall` and `when` (into `a.eff_adl`), and (at the top
    /// level) `(increase (total-cost) N)`.
    fn effect(&self, e: &SExpr, a: &mut Action) -> Result<(), PddlError> {
        let mut lits = Vec::new();
        let mut adl = Vec::new();
        self.effect_into(e, &mut lits, &mut adl, Some(&mut a.cost))?;
        a.eff.extend(lits);
        a.eff_adl.extend(adl);
        Ok(())
    }

    /// The effect inside a `forall` or `when` (no costs there), its literals as [`Effect::Lit`].
    fn nested_effect(&self, e: &SExpr) -> Result<Vec<Effect>, PddlError> {
        let (mut lits, mut inner) = (Vec::new(), Vec::new());
        self.effect_into(e, &mut lits, &mut inner, None)?;
        inner.extend(lits.into_iter().map(Effect::Lit));
        Ok(inner)
    }

    fn effect_into(
        &self,
        e: &SExpr,
        lits: &mut Vec<Literal>,
        out: &mut Vec<Effect>,
        mut cost: Option<&mut Vec<CostTerm>>,
    ) -> Result<(), PddlError> {
        let l = self.list(e, "an effect")?;
        let Some(head) = l.first() else {
            return Ok(());
        };
        match head.atom() {
            Some("and") => {
                for c in &l[1..] {
                    self.effect_into(c, lits, out, cost.as_deref_mut())?;
                }
                Ok(())
            }
            Some("not") => {
                if l.len() != 2 {
                    return self.err(e.pos(), "`not` takes exactly one atom");
                }
                if let Some(h) = l[1].list().and_then(|x| x.first()).and_then(|h| h.atom())
                    && matches!(h, "and" | "or" | "not" | "imply" | "exists" | "forall" | "when")
                {
                    return self.err(l[1].pos(), format!("an effect can only negate an atom, not `{h}`"));
                }
                lits.push(Literal { positive: false, atom: self.atom_formula(&l[1])? });
                Ok(())
            }
            Some("forall") => {
                let vars = self.quantified(l, e, "forall")?;
                out.push(Effect::Forall(vars, self.nested_effect(&l[2])?));
                Ok(())
            }
            Some("when") => {
                if l.len() != 3 {
                    return self.err(e.pos(), "`when` takes a condition and an effect: `(when CONDITION EFFECT)`");
                }
                let cond = self.condition(&l[1], "`when` condition")?;
                out.push(Effect::When(cond, self.nested_effect(&l[2])?));
                Ok(())
            }
            Some("increase") => {
                let Some(cost) = cost else {
                    return self.err(head.pos(), "`increase` inside `forall` or `when` is not supported");
                };
                if l.len() != 3 {
                    return self.err(e.pos(), "expected `(increase (total-cost) AMOUNT)`");
                }
                let target = self.list(&l[1], "`(total-cost)`")?;
                if target.len() != 1 || target[0].atom() != Some("total-cost") {
                    return self.err(
                        l[1].pos(),
                        format!(
                            "only `(total-cost)` can be increased (numeric fluents are not supported), found {}",
                            l[1].describe()
                        ),
                    );
                }
                cost.push(match &l[2] {
                    SExpr::Atom(n, pos) => CostTerm::Const(self.cost_number(n, *pos)?),
                    f @ SExpr::List(..) => CostTerm::Function(self.atom_formula(f)?),
                });
                Ok(())
            }
            Some(h @ ("decrease" | "assign" | "scale-up" | "scale-down")) => self.err(
                head.pos(),
                format!("numeric effect `{h}` is not supported (only `(increase (total-cost) ...)`, `:action-costs`)"),
            ),
            Some(h @ ("or" | "imply" | "exists")) => self.err(head.pos(), format!("`{h}` cannot be an effect")),
            _ => {
                lits.push(Literal { positive: true, atom: self.atom_formula(e)? });
                Ok(())
            }
        }
    }

    /// A cost: a non-negative integer (as `:action-costs` defines them).
    fn cost_number(&self, s: &str, pos: Pos) -> Result<u64, PddlError> {
        match s.parse::<f64>() {
            Ok(x) if x.is_finite() && x >= 0.0 && x.fract() == 0.0 && x <= 1e9 => Ok(x as u64),
            Ok(x) => self.err(pos, format!("an action cost must be a whole number from 0 to 1e9, found {x}")),
            Err(_) => {
                self.err(pos, format!("expected a number or a function term like `(distance ?a ?b)`, found `{s}`"))
            }
        }
    }

    fn requirements(&self, items: &[SExpr]) -> Result<Vec<String>, PddlError> {
        let mut out = Vec::new();
        for r in items {
            let s = self.atom(r, "a requirement like `:strips`")?;
            if !s.starts_with(':') {
                return self.err(r.pos(), format!("expected a requirement like `:strips`, found `{s}`"));
            }
            if let Some((_, what)) = UNSUPPORTED_REQUIREMENTS.iter().find(|(r, _)| *r == s) {
                return self.err(
                    r.pos(),
                    format!(
                        "requirement `{s}` is not supported: {what} are not supported (supported: {})",
                        SUPPORTED_REQUIREMENTS.join(" ")
                    ),
                );
            }
            if !SUPPORTED_REQUIREMENTS.contains(&s) {
                return self.err(
                    r.pos(),
                    format!("requirement `{s}` is not supported (supported: {})", SUPPORTED_REQUIREMENTS.join(" ")),
                );
            }
            out.push(s.to_string());
        }
        Ok(out)
    }

    /// `(define (KIND name) ...)`: returns the name and the sections.
    fn define<'e, 't>(&self, top: &'e [SExpr<'t>], kind: &str) -> Result<(String, &'e [SExpr<'t>]), PddlError> {
        let Some(first) = top.first() else {
            return self
                .err(Pos { line: 1, col: 1 }, format!("the file is empty: expected `(define ({kind} ...) ...)`"));
        };
        if top.len() > 1 {
            return self.err(top[1].pos(), "unexpected text after the `(define ...)` form");
        }
        let l = self.list(first, "`(define ...)`")?;
        if l.first().and_then(|h| h.atom()) != Some("define") {
            return self.err(first.pos(), format!("expected `(define ({kind} ...) ...)`, found {}", first.describe()));
        }
        let Some(header) = l.get(1) else {
            return self.err(first.pos(), format!("expected `({kind} NAME)` after `define`"));
        };
        let h = self.list(header, &format!("`({kind} NAME)`"))?;
        if h.len() != 2 || h[0].atom() != Some(kind) {
            let found = h.first().and_then(|x| x.atom()).unwrap_or("?");
            if found == "domain" || found == "problem" {
                return self.err(header.pos(), format!("expected a {kind} file, but this is a {found} file"));
            }
            return self.err(header.pos(), format!("expected `({kind} NAME)`, found {}", header.describe()));
        }
        Ok((self.name(&h[1], &format!("a {kind} name"))?, &l[2..]))
    }
}

fn section<'e, 't>(c: &Ctx, e: &'e SExpr<'t>) -> Result<(&'e str, &'e [SExpr<'t>], Pos), PddlError> {
    let l = c.list(e, "a section like `(:predicates ...)`")?;
    let Some(head) = l.first() else {
        return c.err(e.pos(), "expected a section like `(:predicates ...)`, found `()`");
    };
    let k = c.atom(head, "a section keyword like `:predicates`")?;
    if !k.starts_with(':') {
        return c.err(head.pos(), format!("expected a section keyword like `:predicates`, found `{k}`"));
    }
    Ok((k, &l[1..], e.pos()))
}

/// Parses a domain file's text.
pub fn parse_domain(text: &str, file: &str) -> Result<Domain, PddlError> {
    let c = Ctx { file };
    let top = sexpr::parse(text, file)?;
    let (name, sections) = c.define(&top, "domain")?;
    let mut d = Domain {
        name,
        file: file.to_string(),
        requirements: vec![],
        types: vec![],
        constants: vec![],
        predicates: vec![],
        functions: vec![],
        actions: vec![],
    };
    let mut seen = BTreeSet::new();
    for s in sections {
        let (k, body, pos) = section(&c, s)?;
        if k != ":action" && !seen.insert(k.to_string()) {
            return c.err(pos, format!("section `{k}` appears twice"));
        }
        match k {
            ":requirements" => d.requirements = c.requirements(body)?,
            ":types" => d.types = c.typed_list(body, false, "a type name")?,
            ":constants" => d.constants = c.typed_list(body, false, "a constant name")?,
            ":predicates" => {
                for p in body {
                    let l = c.list(p, "a predicate declaration like `(at ?x - place)`")?;
                    let Some(h) = l.first() else {
                        return c.err(p.pos(), "expected a predicate declaration, found `()`");
                    };
                    let name = c.name(h, "a predicate name")?;
                    // Repeated variable names are legal here (logistics00 declares `(in ?obj ?obj)`).
                    let params = c.typed_list(&l[1..], true, "a parameter")?;
                    d.predicates.push(Predicate { name, params, pos: p.pos() });
                }
            }
            ":action" => d.actions.push(parse_action(&c, body, pos)?),
            ":functions" => d.functions = parse_functions(&c, body)?,
            ":derived" => return c.err(pos, "derived predicates (`:derived`, axioms) are not supported"),
            ":durative-action" => return c.err(pos, "durative actions are not supported"),
            _ => return c.err(pos, format!("unknown domain section `{k}`")),
        }
    }
    // A parent type used without a declaration of its own is a type under `object` (FF and Fast Downward read
    // `(:types truck - vehicle)` so).
    let mut implicit: Vec<TypedName> = Vec::new();
    for t in &d.types {
        if t.ty != "object"
            && !t.ty.starts_with('(')
            && !d.types.iter().any(|x| x.name == t.ty)
            && !implicit.iter().any(|x| x.name == t.ty)
        {
            implicit.push(TypedName { name: t.ty.clone(), ty: "object".into(), pos: t.pos });
        }
    }
    d.types.extend(implicit);
    check_domain(&c, &d)?;
    Ok(d)
}

fn parse_action(c: &Ctx, body: &[SExpr], pos: Pos) -> Result<Action, PddlError> {
    let Some(first) = body.first() else {
        return c.err(pos, "expected an action name after `:action`");
    };
    let name = c.name(first, "an action name")?;
    let mut a =
        Action { name, params: vec![], pre: vec![], pre_adl: vec![], eff: vec![], eff_adl: vec![], cost: vec![], pos };
    let mut i = 1;
    while i < body.len() {
        let k = c.atom(&body[i], "`:parameters`, `:precondition` or `:effect`")?;
        let Some(v) = body.get(i + 1) else {
            return c.err(body[i].pos(), format!("`{k}` has no value"));
        };
        match k {
            ":parameters" => {
                a.params = c.typed_list(c.list(v, "a parameter list like `(?x - t)`")?, true, "a parameter")?
            }
            ":precondition" => c.conjunction(v, &mut a.pre, &mut a.pre_adl, "precondition")?,
            ":effect" => c.effect(v, &mut a)?,
            _ => {
                return c
                    .err(body[i].pos(), format!("expected `:parameters`, `:precondition` or `:effect`, found `{k}`"));
            }
        }
        i += 2;
    }
    Ok(a)
}

/// `(:functions (total-cost) - number (f ?x - t) ...)`: numeric functions (the type after `-` must be `number`).
fn parse_functions(c: &Ctx, body: &[SExpr]) -> Result<Vec<Predicate>, PddlError> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < body.len() {
        let e = &body[i];
        if e.atom() == Some("-") {
            match body.get(i + 1).and_then(|t| t.atom()) {
                Some("number") => {}
                Some(t) => {
                    return c
                        .err(e.pos(), format!("function type `{t}` is not supported (object fluents): use `number`"));
                }
                None => return c.err(e.pos(), "expected `number` after `-`"),
            }
            i += 2;
            continue;
        }
        let l = c.list(e, "a function declaration like `(total-cost)`")?;
        let Some(h) = l.first() else {
            return c.err(e.pos(), "expected a function declaration, found `()`");
        };
        let name = c.name(h, "a function name")?;
        let params = c.typed_list(&l[1..], true, "a parameter")?;
        out.push(Predicate { name, params, pos: e.pos() });
        i += 1;
    }
    Ok(out)
}

/// Variables in scope: the action's parameters, then quantified variables (innermost last).
fn in_scope(scope: &[&TypedName], v: &str) -> bool {
    scope.iter().any(|p| p.name == v)
}

fn check_domain(c: &Ctx, d: &Domain) -> Result<(), PddlError> {
    // Types: unique, parents declared, no cycles.
    let mut types: BTreeMap<&str, &TypedName> = BTreeMap::new();
    for t in &d.types {
        if t.name == "object" {
            if t.ty != "object" {
                return c.err(t.pos, "the type `object` cannot have a parent");
            }
            continue;
        }
        if types.insert(&t.name, t).is_some() {
            return c.err(t.pos, format!("type `{}` is declared twice", t.name));
        }
    }
    for t in &d.types {
        if t.ty.starts_with('(') {
            return c.err(t.pos, format!("type `{}`: an `either` type cannot be a parent type", t.name));
        }
        if t.ty != "object" && !types.contains_key(t.ty.as_str()) {
            return c.err(t.pos, format!("type `{}` has an undeclared parent type `{}`", t.name, t.ty));
        }
        let mut cur = t.ty.as_str();
        for _ in 0..=types.len() {
            if cur == "object" {
                break;
            }
            if cur == t.name {
                return c.err(t.pos, format!("the type hierarchy has a cycle through `{}`", t.name));
            }
            cur = types.get(cur).map_or("object", |x| x.ty.as_str());
        }
        if cur != "object" {
            return c.err(t.pos, format!("the type hierarchy has a cycle through `{}`", t.name));
        }
    }
    let type_ok = |ty: &str| Domain::type_names(ty).all(|t| t == "object" || types.contains_key(t));
    let mut consts = BTreeSet::new();
    for k in &d.constants {
        if !type_ok(&k.ty) {
            return c.err(k.pos, format!("constant `{}` has an undeclared type `{}`", k.name, k.ty));
        }
        if !consts.insert(k.name.as_str()) {
            return c.err(k.pos, format!("constant `{}` is declared twice", k.name));
        }
    }
    let mut preds = BTreeMap::new();
    for p in &d.predicates {
        if p.name == "=" {
            return c.err(p.pos, "`=` is built in and cannot be declared");
        }
        for prm in &p.params {
            if !type_ok(&prm.ty) {
                return c.err(prm.pos, format!("predicate `{}`: undeclared type `{}`", p.name, prm.ty));
            }
        }
        if preds.insert(p.name.as_str(), p).is_some() {
            return c.err(p.pos, format!("predicate `{}` is declared twice", p.name));
        }
    }
    let mut functions = BTreeMap::new();
    for f in &d.functions {
        for prm in &f.params {
            if !type_ok(&prm.ty) {
                return c.err(prm.pos, format!("function `{}`: undeclared type `{}`", f.name, prm.ty));
            }
        }
        if preds.contains_key(f.name.as_str()) || functions.insert(f.name.as_str(), f).is_some() {
            return c.err(f.pos, format!("`{}` is declared twice (as a predicate or function)", f.name));
        }
    }
    let mut actions = BTreeSet::new();
    for a in &d.actions {
        if !actions.insert(a.name.as_str()) {
            return c.err(a.pos, format!("action `{}` is defined twice", a.name));
        }
        let mut vars = BTreeSet::new();
        for p in &a.params {
            if !type_ok(&p.ty) {
                return c.err(
                    p.pos,
                    format!("action `{}`: parameter `?{}` has an undeclared type `{}`", a.name, p.name, p.ty),
                );
            }
            if !vars.insert(p.name.as_str()) {
                return c.err(p.pos, format!("action `{}`: parameter `?{}` appears twice", a.name, p.name));
            }
        }
        let check_args = |at: &Atom, scope: &[&TypedName]| -> Result<(), PddlError> {
            for t in &at.args {
                match t {
                    Term::Var(v) if !in_scope(scope, v) => {
                        return c.err(
                            at.pos,
                            format!("action `{}`: `?{v}` is not one of its parameters or quantified variables", a.name),
                        );
                    }
                    Term::Obj(o) if !consts.contains(o.as_str()) => {
                        return c.err(at.pos, format!("action `{}`: `{o}` is not a declared constant", a.name));
                    }
                    _ => {}
                }
            }
            Ok(())
        };
        let check_atom = |at: &Atom, scope: &[&TypedName], what: &str, effect: bool| -> Result<(), PddlError> {
            if at.is_equality() {
                if effect {
                    return c.err(at.pos, format!("action `{}`: `=` cannot be an effect", a.name));
                }
                if at.args.len() != 2 {
                    return c.err(at.pos, "`=` takes two arguments");
                }
            } else {
                let Some(p) = preds.get(at.pred.as_str()) else {
                    let hint = if functions.contains_key(at.pred.as_str()) { " (it is a function)" } else { "" };
                    return c.err(
                        at.pos,
                        format!("action `{}`: unknown predicate `{}` in its {what}{hint}", a.name, at.pred),
                    );
                };
                if p.params.len() != at.args.len() {
                    return c.err(
                        at.pos,
                        format!(
                            "action `{}`: `{}` takes {} arguments, got {}",
                            a.name,
                            at.pred,
                            p.params.len(),
                            at.args.len()
                        ),
                    );
                }
            }
            check_args(at, scope)
        };
        let params: Vec<&TypedName> = a.params.iter().collect();
        let check_vars = |vars: &[TypedName], scope: &[&TypedName]| -> Result<(), PddlError> {
            for v in vars {
                if !type_ok(&v.ty) {
                    return c
                        .err(v.pos, format!("action `{}`: `?{}` has an undeclared type `{}`", a.name, v.name, v.ty));
                }
                if in_scope(scope, &v.name) {
                    return c.err(v.pos, format!("action `{}`: `?{}` is already bound here", a.name, v.name));
                }
            }
            Ok(())
        };
        for l in &a.pre {
            check_atom(&l.atom, &params, "precondition", false)?;
        }
        for cond in &a.pre_adl {
            check_condition(cond, &mut params.clone(), &check_vars, &mut |at, s| {
                check_atom(at, s, "precondition", false)
            })?;
        }
        for l in &a.eff {
            check_atom(&l.atom, &params, "effect", true)?;
        }
        for e in &a.eff_adl {
            check_effect(e, &mut params.clone(), &check_vars, &mut |at, s, eff| {
                check_atom(at, s, if eff { "effect" } else { "`when` condition" }, eff)
            })?;
        }
        for term in &a.cost {
            if !functions.contains_key("total-cost") {
                return c.err(
                    a.pos,
                    format!("action `{}` increases `total-cost`, which is not declared: add `(:functions (total-cost) - number)`", a.name),
                );
            }
            if let CostTerm::Function(f) = term {
                let Some(decl) = functions.get(f.pred.as_str()) else {
                    return c.err(f.pos, format!("action `{}`: unknown function `{}` in its cost", a.name, f.pred));
                };
                if decl.params.len() != f.args.len() {
                    return c.err(
                        f.pos,
                        format!("function `{}` takes {} arguments, got {}", f.pred, decl.params.len(), f.args.len()),
                    );
                }
                check_args(f, &params)?;
            }
        }
    }
    Ok(())
}

/// Checks a condition's quantified variables (with `vars`) and atoms (with `atom`) in scope.
fn check_condition<'a>(
    cond: &'a Condition,
    scope: &mut Vec<&'a TypedName>,
    vars: &impl Fn(&[TypedName], &[&TypedName]) -> Result<(), PddlError>,
    atom: &mut impl FnMut(&Atom, &[&TypedName]) -> Result<(), PddlError>,
) -> Result<(), PddlError> {
    match cond {
        Condition::Lit(l) => atom(&l.atom, scope),
        Condition::And(v) | Condition::Or(v) => v.iter().try_for_each(|c| check_condition(c, scope, vars, atom)),
        Condition::Not(c) => check_condition(c, scope, vars, atom),
        Condition::Imply(x, y) => {
            check_condition(x, scope, vars, atom)?;
            check_condition(y, scope, vars, atom)
        }
        Condition::Exists(vs, c) | Condition::Forall(vs, c) => {
            vars(vs, scope)?;
            let n = scope.len();
            scope.extend(vs.iter());
            let r = check_condition(c, scope, vars, atom);
            scope.truncate(n);
            r
        }
    }
}

fn check_effect<'a>(
    eff: &'a Effect,
    scope: &mut Vec<&'a TypedName>,
    vars: &impl Fn(&[TypedName], &[&TypedName]) -> Result<(), PddlError>,
    atom: &mut impl FnMut(&Atom, &[&TypedName], bool) -> Result<(), PddlError>,
) -> Result<(), PddlError> {
    match eff {
        Effect::Lit(l) => atom(&l.atom, scope, true),
        Effect::Forall(vs, effs) => {
            vars(vs, scope)?;
            let n = scope.len();
            scope.extend(vs.iter());
            let r = effs.iter().try_for_each(|e| check_effect(e, scope, vars, atom));
            scope.truncate(n);
            r
        }
        Effect::When(c, effs) => {
            check_condition(c, scope, vars, &mut |a, s| atom(a, s, false))?;
            effs.iter().try_for_each(|e| check_effect(e, scope, vars, atom))
        }
    }
}

/// Parses a problem file's text against its domain.
pub fn parse_problem(text: &str, file: &str, domain: &Domain) -> Result<Problem, PddlError> {
    let c = Ctx { file };
    let top = sexpr::parse(text, file)?;
    let (name, sections) = c.define(&top, "problem")?;
    let mut p = Problem {
        name,
        file: file.to_string(),
        domain: String::new(),
        objects: vec![],
        init: vec![],
        goal: vec![],
        goal_adl: vec![],
        values: vec![],
        metric: false,
    };
    let mut metric_pos = None;
    let mut goal_seen = false;
    let mut seen = BTreeSet::new();
    for s in sections {
        let (k, body, pos) = section(&c, s)?;
        if !seen.insert(k.to_string()) {
            return c.err(pos, format!("section `{k}` appears twice"));
        }
        match k {
            ":domain" => {
                if body.len() != 1 {
                    return c.err(pos, "expected `(:domain NAME)`");
                }
                p.domain = c.name(&body[0], "a domain name")?;
                if p.domain != domain.name {
                    return c.err(
                        body[0].pos(),
                        format!(
                            "this problem is for domain `{}`, but the domain file defines `{}`",
                            p.domain, domain.name
                        ),
                    );
                }
            }
            ":requirements" => {
                c.requirements(body)?;
            }
            ":objects" => p.objects = c.typed_list(body, false, "an object name")?,
            ":init" => {
                for e in body {
                    if let Some(l) = e.list() {
                        match l.first().and_then(|h| h.atom()) {
                            Some("=") => {
                                if l.len() != 3 || l[1].list().is_none() {
                                    return c.err(e.pos(), "expected a function value like `(= (distance a b) 5)`");
                                }
                                let f = c.atom_formula(&l[1])?;
                                let v = match l[2].atom().map(|x| x.parse::<f64>()) {
                                    Some(Ok(v)) if v.is_finite() => v,
                                    _ => {
                                        return c
                                            .err(l[2].pos(), format!("expected a number, found {}", l[2].describe()));
                                    }
                                };
                                p.values.push((f, v));
                                continue;
                            }
                            Some("not") => {
                                return c.err(e.pos(), "`:init` lists true atoms only (closed world): drop the `not`");
                            }
                            _ => {}
                        }
                    }
                    p.init.push(c.atom_formula(e)?);
                }
            }
            ":goal" => {
                if body.len() != 1 {
                    return c.err(pos, "expected exactly one goal formula in `(:goal ...)`");
                }
                c.conjunction(&body[0], &mut p.goal, &mut p.goal_adl, "goal")?;
                goal_seen = true;
            }
            ":metric" => {
                let ok = body.len() == 2
                    && body[0].atom() == Some("minimize")
                    && body[1].list().is_some_and(|l| l.len() == 1 && l[0].atom() == Some("total-cost"));
                if !ok {
                    return c.err(pos, "only `(:metric minimize (total-cost))` is supported");
                }
                p.metric = true;
                metric_pos = Some(pos);
            }
            _ => return c.err(pos, format!("unknown problem section `{k}`")),
        }
    }
    if p.domain.is_empty() {
        return c.err(top[0].pos(), "the problem has no `(:domain NAME)` section");
    }
    if !goal_seen {
        return c.err(top[0].pos(), "the problem has no `(:goal ...)` section");
    }
    let costed = domain.actions.iter().find(|a| !a.cost.is_empty());
    if let Some(a) = costed
        && !p.metric
    {
        return c.err(
            top[0].pos(),
            format!(
                "the domain's actions have costs (`{}` increases `total-cost`, {}:{}), but the problem has no metric: add `(:metric minimize (total-cost))`, or remove the costs",
                a.name, domain.file, a.pos.line
            ),
        );
    }
    if let Some(pos) = metric_pos
        && !domain.functions.iter().any(|f| f.name == "total-cost")
    {
        return c.err(pos, "the metric minimises `total-cost`, which the domain does not declare in `:functions`");
    }
    check_problem(&c, domain, &p)?;
    Ok(p)
}

fn check_problem(c: &Ctx, d: &Domain, p: &Problem) -> Result<(), PddlError> {
    let type_known = |ty: &str| Domain::type_names(ty).all(|t| t == "object" || d.types.iter().any(|x| x.name == t));
    let mut objects: BTreeMap<&str, &str> = d.constants.iter().map(|k| (k.name.as_str(), k.ty.as_str())).collect();
    for o in &p.objects {
        if !type_known(&o.ty) {
            return c.err(o.pos, format!("object `{}` has an unknown type `{}`", o.name, o.ty));
        }
        if let Some(prev) = objects.insert(&o.name, &o.ty)
            && (prev != o.ty || d.constants.iter().all(|k| k.name != o.name))
        {
            return c.err(o.pos, format!("object `{}` is declared twice", o.name));
        }
    }
    let check_atom = |a: &Atom, what: &str, scope: &[&TypedName]| -> Result<(), PddlError> {
        if a.is_equality() {
            if a.args.len() != 2 {
                return c.err(a.pos, "`=` takes two arguments");
            }
        } else {
            let Some(pr) = d.predicate(&a.pred) else {
                return c.err(a.pos, format!("unknown predicate `{}` in the {what}", a.pred));
            };
            if pr.params.len() != a.args.len() {
                return c.err(
                    a.pos,
                    format!("`{}` takes {} arguments, got {} in the {what}", a.pred, pr.params.len(), a.args.len()),
                );
            }
        }
        for t in &a.args {
            match t {
                Term::Var(v) if !in_scope(scope, v) => {
                    let hint = if what == "goal" { " (or quantify it with `forall` or `exists`)" } else { "" };
                    return c.err(a.pos, format!("variable `?{v}` in the {what}: only objects are allowed here{hint}"));
                }
                Term::Obj(o) if !objects.contains_key(o.as_str()) => {
                    return c.err(a.pos, format!("unknown object `{o}` in the {what}"));
                }
                _ => {}
            }
        }
        Ok(())
    };
    for a in &p.init {
        if a.is_equality() {
            return c.err(a.pos, "`=` cannot be listed in `:init`");
        }
        check_atom(a, "initial state", &[])?;
    }
    for (f, v) in &p.values {
        let Some(decl) = d.functions.iter().find(|x| x.name == f.pred) else {
            return c.err(
                f.pos,
                format!("unknown function `{}` in `:init` (declare it in the domain's `:functions`)", f.pred),
            );
        };
        if decl.params.len() != f.args.len() {
            return c.err(
                f.pos,
                format!("function `{}` takes {} arguments, got {}", f.pred, decl.params.len(), f.args.len()),
            );
        }
        for t in &f.args {
            match t {
                Term::Obj(o) if !objects.contains_key(o.as_str()) => {
                    return c.err(f.pos, format!("unknown object `{o}` in the initial state"));
                }
                Term::Var(v) => return c.err(f.pos, format!("variable `?{v}` in `:init`: only objects are allowed")),
                _ => {}
            }
        }
        if f.pred != "total-cost" && (*v < 0.0 || v.fract() != 0.0 || *v > 1e9) {
            return c.err(
                f.pos,
                format!("`{}` gives action costs, which must be whole numbers from 0 to 1e9; got {v}", f.pred),
            );
        }
    }
    for l in &p.goal {
        check_atom(&l.atom, "goal", &[])?;
    }
    let vars = |vs: &[TypedName], _: &[&TypedName]| -> Result<(), PddlError> {
        for v in vs {
            if !type_known(&v.ty) {
                return c.err(v.pos, format!("`?{}` has an unknown type `{}`", v.name, v.ty));
            }
        }
        Ok(())
    };
    for g in &p.goal_adl {
        check_condition(g, &mut Vec::new(), &vars, &mut |a, scope| check_atom(a, "goal", scope))?;
    }
    Ok(())
}
