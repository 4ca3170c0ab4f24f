//! The lifted PDDL model: domains (types, constants, predicates, functions, action schemas) and problems
//! (objects, initial atoms and function values, goal, metric), as read from the files, with source positions for
//! messages.
//!
//! A precondition or goal is kept as its top-level conjunction of literals (what STRIPS code reads) plus the
//! conjuncts that are ADL formulas ([`Condition`]); an effect as its unconditional literals plus its quantified
//! and conditional parts ([`Effect`]). An `(either a b)` type is written `(either a b)` in a type field.

use super::Pos;

/// A name with a type: a typed object, constant, parameter or type (whose "type" is its parent). The type is a
/// type name, or `(either t1 t2 ...)` for a union of types.
#[derive(Clone, Debug, PartialEq)]
pub struct TypedName {
    pub name: String,
    pub ty: String,
    pub pos: Pos,
}

/// An argument of an atom.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Term {
    /// A variable, without its `?`.
    Var(String),
    /// An object or constant.
    Obj(String),
}

/// `(pred args...)`; equality is the predicate `=`.
#[derive(Clone, Debug, PartialEq)]
pub struct Atom {
    pub pred: String,
    pub args: Vec<Term>,
    pub pos: Pos,
}

impl Atom {
    pub fn is_equality(&self) -> bool {
        self.pred == "="
    }
}

/// An atom or its negation.
#[derive(Clone, Debug, PartialEq)]
pub struct Literal {
    pub positive: bool,
    pub atom: Atom,
}

/// An ADL condition (precondition, goal or effect condition).
#[derive(Clone, Debug, PartialEq)]
pub enum Condition {
    Lit(Literal),
    And(Vec<Condition>),
    Or(Vec<Condition>),
    Not(Box<Condition>),
    Imply(Box<Condition>, Box<Condition>),
    Exists(Vec<TypedName>, Box<Condition>),
    Forall(Vec<TypedName>, Box<Condition>),
}

/// A quantified or conditional effect.
#[derive(Clone, Debug, PartialEq)]
pub enum Effect {
    Lit(Literal),
    Forall(Vec<TypedName>, Vec<Effect>),
    When(Condition, Vec<Effect>),
}

/// One `(increase (total-cost) ...)` term of an action's cost.
#[derive(Clone, Debug, PartialEq)]
pub enum CostTerm {
    Const(u64),
    /// A function term such as `(road-length ?from ?to)`, with its value in the problem's `:init`.
    Function(Atom),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Predicate {
    pub name: String,
    pub params: Vec<TypedName>,
    pub pos: Pos,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Action {
    pub name: String,
    pub params: Vec<TypedName>,
    /// The precondition's top-level literals.
    pub pre: Vec<Literal>,
    /// The precondition's other top-level conjuncts (disjunctions, quantifiers, negated formulas).
    pub pre_adl: Vec<Condition>,
    /// Unconditional literal effects.
    pub eff: Vec<Literal>,
    /// Universally quantified and conditional effects.
    pub eff_adl: Vec<Effect>,
    /// The terms added to `total-cost` (none: the action costs nothing under a cost metric).
    pub cost: Vec<CostTerm>,
    pub pos: Pos,
}

impl Action {
    /// Whether the action uses anything beyond a conjunction of literals.
    pub fn is_adl(&self) -> bool {
        !self.pre_adl.is_empty() || !self.eff_adl.is_empty()
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Domain {
    pub name: String,
    pub file: String,
    pub requirements: Vec<String>,
    /// Declared types with their parent (`object` at the top).
    pub types: Vec<TypedName>,
    pub constants: Vec<TypedName>,
    pub predicates: Vec<Predicate>,
    /// Declared numeric functions (`total-cost` and static cost functions).
    pub functions: Vec<Predicate>,
    pub actions: Vec<Action>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    pub name: String,
    pub file: String,
    pub domain: String,
    pub objects: Vec<TypedName>,
    /// Ground atoms true initially (arguments are objects).
    pub init: Vec<Atom>,
    pub goal: Vec<Literal>,
    /// The goal's other top-level conjuncts (ADL formulas).
    pub goal_adl: Vec<Condition>,
    /// Initial function values `(= (f a b) 5)`.
    pub values: Vec<(Atom, f64)>,
    /// `(:metric minimize (total-cost))` is given: plans minimise the sum of action costs.
    pub metric: bool,
}

impl Domain {
    pub fn predicate(&self, name: &str) -> Option<&Predicate> {
        self.predicates.iter().find(|p| p.name == name)
    }

    pub fn action(&self, name: &str) -> Option<&Action> {
        self.actions.iter().find(|a| a.name == name)
    }

    /// The names of a type field: the type itself, or the members of `(either ...)`.
    pub fn type_names(ty: &str) -> impl Iterator<Item = &str> {
        let inner = ty.strip_prefix("(either ").and_then(|t| t.strip_suffix(')'));
        inner.unwrap_or(ty).split(' ')
    }

    /// The parent of a type (`None` for `object` or unknown).
    pub fn parent_type(&self, ty: &str) -> Option<&str> {
        if ty == "object" {
            return None;
        }
        self.types.iter().find(|t| t.name == ty).map(|t| t.ty.as_str())
    }

    /// Whether `ty` is `ancestor` or one of its subtypes; with `either` types on either side, whether one of
    /// `ty`'s members is a subtype of one of `ancestor`'s.
    pub fn is_subtype(&self, ty: &str, ancestor: &str) -> bool {
        if ty.starts_with('(') || ancestor.starts_with('(') {
            return Self::type_names(ty)
                .any(|t| Self::type_names(ancestor).any(|a| !t.starts_with('(') && self.is_subtype(t, a)));
        }
        if ancestor == "object" || ty == ancestor {
            return true;
        }
        let mut cur = ty;
        for _ in 0..=self.types.len() {
            match self.parent_type(cur) {
                Some(p) if p == ancestor => return true,
                Some(p) => cur = p,
                None => return false,
            }
        }
        false
    }
}

impl Condition {
    /// Calls `f` on every atom with the variables quantified around it (outermost first).
    pub fn visit_atoms<'a, E>(
        &'a self,
        scope: &mut Vec<&'a TypedName>,
        f: &mut impl FnMut(&'a Atom, &[&'a TypedName]) -> Result<(), E>,
    ) -> Result<(), E> {
        match self {
            Condition::Lit(l) => f(&l.atom, scope),
            Condition::And(v) | Condition::Or(v) => v.iter().try_for_each(|c| c.visit_atoms(scope, f)),
            Condition::Not(c) => c.visit_atoms(scope, f),
            Condition::Imply(a, b) => {
                a.visit_atoms(scope, f)?;
                b.visit_atoms(scope, f)
            }
            Condition::Exists(vars, c) | Condition::Forall(vars, c) => {
                let n = scope.len();
                scope.extend(vars.iter());
                let r = c.visit_atoms(scope, f);
                scope.truncate(n);
                r
            }
        }
    }
}

impl Effect {
    /// Calls `f` on every atom (of conditions too), with the quantified variables around it and whether the
    /// atom is an effect (rather than part of a `when` condition).
    pub fn visit_atoms<'a, E>(
        &'a self,
        scope: &mut Vec<&'a TypedName>,
        f: &mut impl FnMut(&'a Atom, &[&'a TypedName], bool) -> Result<(), E>,
    ) -> Result<(), E> {
        match self {
            Effect::Lit(l) => f(&l.atom, scope, true),
            Effect::Forall(vars, effs) => {
                let n = scope.len();
                scope.extend(vars.iter());
                let r = effs.iter().try_for_each(|e| e.visit_atoms(scope, f));
                scope.truncate(n);
                r
            }
            Effect::When(c, effs) => {
                c.visit_atoms(scope, &mut |a, s| f(a, s, false))?;
                effs.iter().try_for_each(|e| e.visit_atoms(scope, f))
            }
        }
    }
}
