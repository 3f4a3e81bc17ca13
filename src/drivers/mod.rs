//! # drivers: the `Robot` trait and its backends
//!
//! Owns the `Robot` trait that skills are written against, the in-process kinematic mock,
//! the RTDE protocol (`rtde/`), the native tokio client, the `mock-ur` server (RTDE 30004,
//! dashboard 29999, script ports 30001-30003) and, behind the `ur-rtde` feature, the ur_rtde
//! bridge.
//!
//! May depend on: nothing above it (not planner, kb, perception, skills or scenario).

pub mod cli;
