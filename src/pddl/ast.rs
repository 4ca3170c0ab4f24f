//! The lifted PDDL model: domains (types, constants, predicates, action schemas) and problems (objects, initial
//! atoms, goal), as read from the files, with source positions for messages.

use super::Pos;

/// A name with a type: a typed object, constant, parameter or type (whose "type" is its parent).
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
    pub pre: Vec<Literal>,
    pub eff: Vec<Literal>,
    pub pos: Pos,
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
}

impl Domain {
    pub fn predicate(&self, name: &str) -> Option<&Predicate> {
        self.predicates.iter().find(|p| p.name == name)
    }

    pub fn action(&self, name: &str) -> Option<&Action> {
        self.actions.iter().find(|a| a.name == name)
    }

    /// The parent of a type (`None` for `object` or unknown).
    pub fn parent_type(&self, ty: &str) -> Option<&str> {
        if ty == "object" {
            return None;
        }
        self.types.iter().find(|t| t.name == ty).map(|t| t.ty.as_str())
    }

    /// Whether `ty` is `ancestor` or one of its subtypes.
    pub fn is_subtype(&self, ty: &str, ancestor: &str) -> bool {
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
