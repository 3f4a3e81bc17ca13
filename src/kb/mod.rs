//! # kb: the typed knowledge base
//!
//! Owns typed objects and ground facts, checked against a PDDL domain on every insert
//! (unknown predicate, wrong arity, wrong type are errors that name them), numeric fluents for
//! action costs, a goal, and the emission of a PDDL problem from the live state.
//!
//! May depend on: the planner's AST types (`planner::ast`) and its printer
//! (`planner::print_problem`, to emit the problem) only.

mod store;

pub use store::{Fact, KbError, KnowledgeBase};
