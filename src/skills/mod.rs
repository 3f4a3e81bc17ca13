//! # skills: behaviour trees, motion, plan execution
//!
//! Owns the behaviour-tree engine ([`bt`]), motion ([`motion`]: UR5e kinematics, trajectories,
//! grasp stages, collision checks, base navigation), the skills that map PDDL actions to
//! subtrees, plan execution with monitoring against the knowledge base, and replanning.
//!
//! The skills see the robot only through [`crate::drivers::Robot`] and
//! [`crate::drivers::items::ItemWorld`] (what a simulation or item tracking answers), so they
//! run unchanged on every backend; faults are injected below them, in the drivers.
//!
//! May depend on: planner (plans, `Simulator`), kinematics, math, drivers (the `Robot` and
//! `ItemWorld` traits and their data types only, never a backend), world (the store geometry:
//! `World`, `Orientation`, `Location`; never the scenario's YAML types).

pub mod bt;
pub mod exec;
pub mod motion;
pub mod store;
