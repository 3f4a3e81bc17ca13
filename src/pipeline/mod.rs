//! # pipeline: `shelfbot run`
//!
//! Joins the stages: scenario → perception → kb → planner → skills (on a driver), prints each
//! stage as it happens and writes `report.json`.
//!
//! May depend on: every stage (it is the top of the crate).

pub mod cli;
