//! # shelfbot
//!
//! A framework that lets a mobile manipulator keep a retail store in order by itself, after the
//! Co-AD paper ("Concept-based Anomaly Detection in Retail Stores for Automatic Correction using
//! Mobile Robots").
//!
//! Data flows one way through the stages; each stage is a module that owns its types and
//! depends only on the stages to its left:
//!
//! ```text
//! scenario ──► perception ──► kb ──► planner ──► skills ──► drivers
//! ```
//!
//! ## Layout
//! - [`scenario`]: the scenario YAML schema, loading with located errors, the world model.
//! - [`perception`]: shelf images, localisation, concept encoders, outlier rules (Co-AD).
//! - [`math`]: shared geometry aliases (`Pose`, `Joints`, `Point3`) and UR pose conversion.
//! - [`kb`]: the typed knowledge base, checked against a PDDL domain; PDDL problem emission.
//! - [`planner`]: the PDDL front end (nom), grounding, search and heuristics.
//! - [`skills`]: the behaviour-tree engine, skills, motion, plan execution and replanning.
//! - [`kinematics`]: robot models: the one UR5e model (DH, FK, analytic and numeric IK, joint
//!   limits); depends on `math` only.
//! - [`drivers`]: the `Robot` trait and its backends (in-process mock, RTDE, ur_rtde).
//! - [`pipeline`]: `shelfbot run`: the stages joined into one run with a report.

pub mod drivers;
pub mod kb;
pub mod kinematics;
pub mod math;
pub mod perception;
pub mod pipeline;
pub mod planner;
pub mod report;
pub mod scenario;
pub mod signals;
pub mod skills;
