//! # planner: PDDL front end, grounding, search
//!
//! Owns the PDDL lexer/parser (written with `nom`), the AST with spans, semantic checks and
//! lints, normalisation and grounding into a plain ground task, the search engines and
//! heuristics, and the library API the executor uses (`Simulator`, `Validator`, `Planner`).
//!
//! May depend on: nothing else in shelfbot. (The knowledge base depends on this module's AST;
//! drivers, skills, perception and scenario must never be imported here.)
//!
//! Translation is separate from search, as in Fast Downward: `parse` → `check` → `ground`
//! produce a [`GroundTask`]-like value with no link back to the AST, and search depends on it
//! alone.

pub mod ast;
pub mod cli;
pub mod span;

pub use span::Span;
