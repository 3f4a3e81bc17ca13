//! # shelfbot
//!
//! A framework that lets a mobile manipulator keep a retail store in order by itself, after the
//! Co-AD paper ("Concept-based Anomaly Detection in Retail Stores for Automatic Correction using
//! Mobile Robots").
//!
//! Data flows one way through the stages; each stage is a module that owns its types and
//! depends only on the stages below it:
//!
//! ```text
//! scenario ──► perception ──► kb ──► planner ──► skills ──► drivers
//! ```
//!
//! ## Layout and dependencies
//! Each module may use only the modules in its row's last cell (`tests/structure.rs` checks
//! every `crate::` path in `src/` against this table, each module's own `May depend on:`
//! line against its row, and that no file-level import cycle and no over-long function
//! creeps in).
//!
//! | module | owns | may depend on |
//! |---|---|---|
//! | [`world`] | the store world every stage shares: grid, rows, slots, items, locations | nothing |
//! | [`math`] | geometry aliases (`Pose`, `Joints`, `Point3`), angles, UR pose conversion | nothing |
//! | [`signals`] | SIGINT/SIGTERM for the long-running commands | nothing |
//! | [`scenario`] | the scenario YAML schema, loading with located errors, building the world, the store generator | world |
//! | [`perception`] | shelf images, localisation, concept encoders, outlier rules (Co-AD), the one shelf `scan` | nothing |
//! | [`planner`] | the PDDL front end (nom), checks, grounding, search and heuristics, `Validator`, `Simulator` | nothing |
//! | [`kb`] | the typed knowledge base, checked against a PDDL domain; PDDL problem emission | planner |
//! | [`kinematics`] | the one UR5e model: DH, FK, analytic and numeric IK, joint limits | math |
//! | [`drivers`] | the `Robot` trait and its decorators and backends (in-process mock, RTDE, ur_rtde), `mock-ur` | kinematics, math, signals |
//! | [`skills`] | the behaviour-tree engine, skills on `dyn Robot`, motion, plan execution and replanning | planner, kinematics, drivers, math, world |
//! | [`package`] | anomaly-type packages (domain.pddl, trees/, anomalies.yaml): loading, checks with locations, goal templates | planner, perception, skills |
//! | [`report`] | the run's [`report::Report`] (report.json), report.html, rerun (feature) | world, perception, planner, skills |
//! | [`pipeline`] | `shelfbot run`: the stages joined into one run, the journal and resumption | world, scenario, perception, kb, planner, kinematics, drivers, skills, package, report, signals |
//! | [`fleet`] | `shelfbot fleet` / `agent`: several robots over Zenoh (feature `fleet`): goal split, reservations, faults, the fleet report | world, scenario, perception, kb, planner, drivers, skills, package, report, pipeline, signals |

#![warn(missing_docs)]

pub mod drivers;
pub mod fleet;
pub mod kb;
pub mod kinematics;
pub mod math;
pub mod package;
pub mod perception;
pub mod pipeline;
pub mod planner;
pub mod report;
pub mod scenario;
pub mod signals;
pub mod skills;
pub mod world;
