//! # motion: kinematics, trajectories, grasping, navigation
//!
//! UR5e forward and inverse kinematics, numeric IK through `k`, jerk-limited trajectories
//! through `rsruckig`, grasp and place primitives, collision checks and base navigation.
//!
//! May depend on: nothing else in shelfbot except plain data types; skills call it.

pub mod cli;
