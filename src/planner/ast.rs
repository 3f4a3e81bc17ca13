//! The PDDL abstract syntax tree. Every node that a user can get wrong carries a [`Span`].
//!
//! Names are stored lower-cased (PDDL is case-insensitive); the span points at the original.
//! Equality of AST nodes ignores spans, so print-then-reparse can be compared with `==`.
//!
//! May depend on: `planner::span`.

use super::span::Span;
use serde::{Deserialize, Serialize};

/// A name (predicate, type, object, action, variable without its `?`).
#[derive(Debug, Clone, Eq, Serialize, Deserialize)]
pub struct Ident {
    /// The lower-cased name.
    pub name: String,
    /// Where it was written.
    pub span: Span,
}

impl Ident {
    /// An identifier with no source location (built by code, not parsed).
    pub fn new(name: impl Into<String>) -> Self {
        Ident {
            name: name.into().to_ascii_lowercase(),
            span: Span::default(),
        }
    }
}

impl PartialEq for Ident {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
    }
}

impl std::hash::Hash for Ident {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.name.hash(state)
    }
}

/// The type of a typed-list entry: one type, or `(either t1 t2 ...)`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum TypeRef {
    /// A single named type (`object` when the list had no `- type`).
    Named(Ident),
    /// `(either t1 t2 ...)`.
    Either(Vec<Ident>),
}

impl TypeRef {
    /// The implicit root type.
    pub fn object() -> Self {
        TypeRef::Named(Ident::new("object"))
    }
    /// The type names this reference admits.
    pub fn names(&self) -> Vec<&str> {
        match self {
            TypeRef::Named(t) => vec![t.name.as_str()],
            TypeRef::Either(ts) => ts.iter().map(|t| t.name.as_str()).collect(),
        }
    }
}

/// One entry of a typed list: `name - type` (types, constants, objects, parameters).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Typed {
    /// The declared name (for variables, without `?`).
    pub name: Ident,
    /// Its type.
    pub ty: TypeRef,
}

/// A term in an atom: a variable `?x` or a constant/object name.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Term {
    /// `?name` (stored without `?`).
    Var(Ident),
    /// An object or constant.
    Const(Ident),
}

impl Term {
    /// The identifier inside.
    pub fn ident(&self) -> &Ident {
        match self {
            Term::Var(i) | Term::Const(i) => i,
        }
    }
}

/// `(pred t1 t2 ...)`.
#[derive(Debug, Clone, Eq, Serialize, Deserialize)]
pub struct Atom {
    /// Predicate name.
    pub predicate: Ident,
    /// Arguments.
    pub args: Vec<Term>,
    /// The whole atom.
    pub span: Span,
}

impl PartialEq for Atom {
    fn eq(&self, other: &Self) -> bool {
        self.predicate == other.predicate && self.args == other.args
    }
}

/// A goal description (preconditions, goals, effect conditions, derived-predicate bodies).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Condition {
    /// An atom.
    Atom(Atom),
    /// `(= t1 t2)`.
    Equal(Term, Term),
    /// `(not c)`.
    Not(Box<Condition>),
    /// `(and c...)`; the empty conjunction is true.
    And(Vec<Condition>),
    /// `(or c...)`.
    Or(Vec<Condition>),
    /// `(imply a b)`.
    Imply(Box<Condition>, Box<Condition>),
    /// `(exists (vars) c)`.
    Exists(Vec<Typed>, Box<Condition>),
    /// `(forall (vars) c)`.
    Forall(Vec<Typed>, Box<Condition>),
}

/// A numeric expression (action costs only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum NumExpr {
    /// A literal.
    Number(f64),
    /// A function term such as `(distance ?a ?b)` or `(total-cost)`.
    Fluent(Atom),
}

/// An action effect.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Effect {
    /// Make an atom true.
    Add(Atom),
    /// Make an atom false (`(not atom)`).
    Delete(Atom),
    /// `(and e...)`.
    And(Vec<Effect>),
    /// `(forall (vars) e)`.
    Forall(Vec<Typed>, Box<Effect>),
    /// `(when c e)`.
    When(Condition, Box<Effect>),
    /// `(increase (total-cost) expr)`.
    Increase(Atom, NumExpr),
}

/// A predicate declaration `(name ?a - t1 ?b - t2)`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PredicateDecl {
    /// Name.
    pub name: Ident,
    /// Typed parameters.
    pub params: Vec<Typed>,
}

/// An `(:action ...)`. Equality ignores the span.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Action {
    /// Name.
    pub name: Ident,
    /// Typed parameters.
    pub params: Vec<Typed>,
    /// Precondition (`None` when absent).
    pub precondition: Option<Condition>,
    /// Effect (`None` when absent).
    pub effect: Option<Effect>,
    /// The whole action.
    pub span: Span,
}

impl PartialEq for Action {
    fn eq(&self, o: &Self) -> bool {
        self.name == o.name
            && self.params == o.params
            && self.precondition == o.precondition
            && self.effect == o.effect
    }
}

/// A `(:derived (p ?x) body)` axiom.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Derived {
    /// The derived predicate and its parameters.
    pub head: PredicateDecl,
    /// The body.
    pub body: Condition,
}

/// A PDDL domain.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Domain {
    /// `(domain NAME)`.
    pub name: String,
    /// Requirement flags, lower-cased, without the colon (`strips`, `typing`, ...), each
    /// where it was written.
    pub requirements: Vec<Ident>,
    /// Declared types with their parent types.
    pub types: Vec<Typed>,
    /// `(:constants ...)`.
    pub constants: Vec<Typed>,
    /// `(:predicates ...)`.
    pub predicates: Vec<PredicateDecl>,
    /// `(:functions ...)` (action costs only).
    pub functions: Vec<PredicateDecl>,
    /// Actions, in file order.
    pub actions: Vec<Action>,
    /// Derived predicates.
    pub derived: Vec<Derived>,
}

/// An `(:init ...)` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum InitEntry {
    /// A ground atom.
    Atom(Atom),
    /// `(= (f a b) 3)`.
    Assign(Atom, f64),
}

/// The `(:metric ...)` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Metric {
    /// `(:metric minimize expr)`.
    Minimize(NumExpr),
}

/// A PDDL problem.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Problem {
    /// `(problem NAME)`.
    pub name: String,
    /// `(:domain NAME)`.
    pub domain: String,
    /// Requirement flags, lower-cased, without the colon.
    pub requirements: Vec<Ident>,
    /// `(:objects ...)`.
    pub objects: Vec<Typed>,
    /// `(:init ...)`.
    pub init: Vec<InitEntry>,
    /// `(:goal ...)`.
    pub goal: Option<Condition>,
    /// `(:metric ...)`.
    pub metric: Option<Metric>,
}
