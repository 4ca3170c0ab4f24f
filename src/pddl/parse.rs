//! Parsing PDDL domains and problems (STRIPS with typing, negative preconditions and equality) from
//! s-expressions into the lifted model, and checking them: every predicate, object, type and variable must be
//! declared; arities must match. Anything outside the supported fragment is an explicit "not supported" error.

use std::collections::{BTreeMap, BTreeSet};

use super::ast::*;
use super::sexpr::{self, SExpr};
use super::{PddlError, Pos};

/// Requirements this planner implements.
pub const SUPPORTED_REQUIREMENTS: [&str; 4] = [":strips", ":typing", ":negative-preconditions", ":equality"];

struct Ctx<'a> {
    file: &'a str,
}

impl Ctx<'_> {
    fn err<T>(&self, pos: Pos, msg: impl Into<String>) -> Result<T, PddlError> {
        Err(PddlError::at(self.file, pos, msg))
    }

    fn list<'e>(&self, e: &'e SExpr, what: &str) -> Result<&'e [SExpr], PddlError> {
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
                if let Some(l) = t.list()
                    && l.first().and_then(|h| h.atom()) == Some("either")
                {
                    return self.err(t.pos(), "`either` types are not supported");
                }
                let ty = self.name(t, "a type name")?;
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

    /// A conjunction of literals: `(and ...)` (nested, possibly empty), `(not atom)`, or an atom.
    fn conjunction(&self, e: &SExpr, out: &mut Vec<Literal>, context: &str) -> Result<(), PddlError> {
        let l = self.list(e, &format!("a {context} formula"))?;
        let Some(head) = l.first() else {
            return Ok(()); // `()` is the empty conjunction
        };
        match head.atom() {
            Some("and") => {
                for c in &l[1..] {
                    self.conjunction(c, out, context)?;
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
                    return self.err(l[1].pos(), format!("`not` around `{h}` is not supported (only negated atoms)"));
                }
                out.push(Literal { positive: false, atom: self.atom_formula(&l[1])? });
                Ok(())
            }
            Some(
                h @ ("or" | "imply" | "exists" | "forall" | "when" | "increase" | "decrease" | "assign" | "scale-up"
                | "scale-down"),
            ) => self.err(head.pos(), format!("`{h}` is not supported: only conjunctions of literals (STRIPS)")),
            Some(h) if matches!(h, "<" | ">" | "<=" | ">=") => {
                self.err(head.pos(), format!("numeric comparison `{h}` is not supported"))
            }
            _ => {
                out.push(Literal { positive: true, atom: self.atom_formula(e)? });
                Ok(())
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
    fn define<'e>(&self, top: &'e [SExpr], kind: &str) -> Result<(String, &'e [SExpr]), PddlError> {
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

fn section<'e>(c: &Ctx, e: &'e SExpr) -> Result<(&'e str, &'e [SExpr], Pos), PddlError> {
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
            ":functions" => return c.err(pos, "numeric `:functions` are not supported"),
            ":derived" => return c.err(pos, "derived predicates (`:derived`) are not supported"),
            ":durative-action" => return c.err(pos, "durative actions are not supported"),
            _ => return c.err(pos, format!("unknown domain section `{k}`")),
        }
    }
    check_domain(&c, &d)?;
    Ok(d)
}

fn parse_action(c: &Ctx, body: &[SExpr], pos: Pos) -> Result<Action, PddlError> {
    let Some(first) = body.first() else {
        return c.err(pos, "expected an action name after `:action`");
    };
    let name = c.name(first, "an action name")?;
    let mut a = Action { name, params: vec![], pre: vec![], eff: vec![], pos };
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
            ":precondition" => c.conjunction(v, &mut a.pre, "precondition")?,
            ":effect" => c.conjunction(v, &mut a.eff, "effect")?,
            _ => {
                return c
                    .err(body[i].pos(), format!("expected `:parameters`, `:precondition` or `:effect`, found `{k}`"));
            }
        }
        i += 2;
    }
    Ok(a)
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
    let type_ok = |ty: &str| ty == "object" || types.contains_key(ty);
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
        for (lits, what) in [(&a.pre, "precondition"), (&a.eff, "effect")] {
            for l in lits {
                let at = &l.atom;
                if at.is_equality() {
                    if what == "effect" {
                        return c.err(at.pos, format!("action `{}`: `=` cannot be an effect", a.name));
                    }
                    if at.args.len() != 2 {
                        return c.err(at.pos, "`=` takes two arguments");
                    }
                } else {
                    let Some(p) = preds.get(at.pred.as_str()) else {
                        return c.err(
                            at.pos,
                            format!("action `{}`: unknown predicate `{}` in its {what}", a.name, at.pred),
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
                for t in &at.args {
                    match t {
                        Term::Var(v) if !vars.contains(v.as_str()) => {
                            return c.err(at.pos, format!("action `{}`: `?{v}` is not one of its parameters", a.name));
                        }
                        Term::Obj(o) if !consts.contains(o.as_str()) => {
                            return c.err(at.pos, format!("action `{}`: `{o}` is not a declared constant", a.name));
                        }
                        _ => {}
                    }
                }
            }
        }
    }
    Ok(())
}

/// Parses a problem file's text against its domain.
pub fn parse_problem(text: &str, file: &str, domain: &Domain) -> Result<Problem, PddlError> {
    let c = Ctx { file };
    let top = sexpr::parse(text, file)?;
    let (name, sections) = c.define(&top, "problem")?;
    let mut p =
        Problem { name, file: file.to_string(), domain: String::new(), objects: vec![], init: vec![], goal: vec![] };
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
                            Some("=") => return c.err(e.pos(), "numeric fluents in `:init` are not supported"),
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
                c.conjunction(&body[0], &mut p.goal, "goal")?;
                goal_seen = true;
            }
            ":metric" => return c.err(pos, "`:metric` is not supported (plans minimise length)"),
            _ => return c.err(pos, format!("unknown problem section `{k}`")),
        }
    }
    if p.domain.is_empty() {
        return c.err(top[0].pos(), "the problem has no `(:domain NAME)` section");
    }
    if !goal_seen {
        return c.err(top[0].pos(), "the problem has no `(:goal ...)` section");
    }
    check_problem(&c, domain, &p)?;
    Ok(p)
}

fn check_problem(c: &Ctx, d: &Domain, p: &Problem) -> Result<(), PddlError> {
    let mut objects: BTreeMap<&str, &str> = d.constants.iter().map(|k| (k.name.as_str(), k.ty.as_str())).collect();
    for o in &p.objects {
        if o.ty != "object" && !d.types.iter().any(|t| t.name == o.ty) {
            return c.err(o.pos, format!("object `{}` has an unknown type `{}`", o.name, o.ty));
        }
        if let Some(prev) = objects.insert(&o.name, &o.ty)
            && (prev != o.ty || d.constants.iter().all(|k| k.name != o.name))
        {
            return c.err(o.pos, format!("object `{}` is declared twice", o.name));
        }
    }
    let check_atom = |a: &Atom, what: &str| -> Result<(), PddlError> {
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
                Term::Var(v) => {
                    return c.err(a.pos, format!("variable `?{v}` in the {what}: only objects are allowed here"));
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
        check_atom(a, "initial state")?;
    }
    for l in &p.goal {
        check_atom(&l.atom, "goal")?;
    }
    Ok(())
}
