//! # skills: behaviour trees, motion, plan execution
//!
//! Owns the behaviour-tree engine ([`bt`]), motion ([`motion`]: UR5e kinematics, trajectories,
//! grasp stages, collision checks, base navigation), the skills that map PDDL actions to
//! subtrees, plan execution with monitoring against the knowledge base, and replanning.
//!
//! May depend on: planner (plans, `Simulator`), kb, perception, drivers, scenario (store
//! geometry for the [`store`] skills).

pub mod bt;
pub mod exec;
pub mod motion;
pub mod store;
