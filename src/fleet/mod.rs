//! # fleet: several robots share a store over Zenoh
//!
//! `shelfbot fleet SCENARIO --listen EP` is the coordinator: it runs perception and builds the
//! knowledge base through the pipeline ([`crate::pipeline::perception_stage`],
//! [`crate::pipeline::knowledge_stage`]), bundles the goals and gives them out (a
//! sequential auction improved by local search by default, or round-robin: [`split`]), grants
//! the drives (cells and rows, in robot time: [`reserve`]; a wait-for cycle is broken by
//! telling one robot to step aside), tracks where the items are, notices a dead or cut-off
//! agent by its heartbeat and gives its unfinished goals to the others, takes a run under way
//! over from the agents' states when it is restarted, and writes one report
//! ([`report::FleetReport`], `DIR/report.json`). `shelfbot agent --id R --connect EP` drives one robot: it plans and
//! carries out each share with the pipeline's one execution path
//! ([`crate::pipeline::run_share`]) on its own driver, with its own journal, asking the
//! coordinator before every drive ([`crate::skills::store::Traffic`]).
//!
//! Messages ([`messages`]) are serde JSON with a schema version; the Zenoh transport
//! (feature `fleet`) is in `net`, `coordinator` and `agent`. `docs/fleet.md` documents the key
//! expressions, the payloads, the split and the fault handling.
//!
//! May depend on: world, scenario, perception, kb, planner, drivers, skills, package, report,
//! pipeline, signals (it sits on top of the pipeline).
// Errors are rare and carry their full context for the user.
#![allow(clippy::result_large_err)]

pub mod cli;
pub mod messages;
pub mod report;
pub mod reserve;
pub mod split;

#[cfg(feature = "fleet")]
pub mod agent;
#[cfg(feature = "fleet")]
pub mod coordinator;
#[cfg(feature = "fleet")]
mod net;

use thiserror::Error;

/// Why a fleet process could not run.
#[derive(Debug, Error)]
pub enum FleetError {
    /// The scenario is wrong.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// A pipeline stage could not run.
    #[error(transparent)]
    Pipeline(#[from] crate::pipeline::PipelineError),
    /// The knowledge base refused a fact.
    #[error("knowledge base: {0}")]
    Kb(#[from] crate::kb::KbError),
    /// Zenoh could not open the session or declare a key (bad endpoint, port in use).
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A bad option.
    #[error("{0}")]
    Usage(String),
}
