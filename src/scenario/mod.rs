//! # scenario: the scenario YAML and the world model
//!
//! Owns the scenario schema (store map, shelves, rows, slots, items, robot start, buffer,
//! goal, `expect:`, `faults:`), loading with located errors (line and column; unknown keys
//! rejected) and the world model the mock and the KB are built from.
//!
//! May depend on: kb.
