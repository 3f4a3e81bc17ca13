//! # motion: trajectories, grasping, navigation
//!
//! Owns motion planning on top of the UR5e model of [`crate::kinematics`]: numeric IK for any
//! URDF arm through `k`, jerk-limited trajectories through `rsruckig`, grasp and place
//! primitives, collision checks and base navigation. The skills call it.
//!
//! May depend on: [`crate::kinematics`], [`crate::math`].
//!
//! ## Layout
//! - The UR5e (DH model, FK, analytic IK, [`JointLimits`]) is [`crate::kinematics::ur5e`];
//!   [`JointLimits`] is re-exported here because every planning request takes one.
//! - [`trajectory`]: [`plan_joint_move`] (rsruckig, jerk-limited, time-synchronised),
//!   [`trajectory::plan_cartesian_line`], [`JointTrajectory`] with `duration()` / `at_time()`.
//! - [`numeric`]: IK for any URDF arm through `k` (Levenberg-Marquardt on `k`'s Jacobian, random
//!   restarts within a time budget).
//! - [`collision`]: arm capsules, gripper fingers and held items against boxes (parry3d-f64).
//! - [`gripper`]: a Robotiq 2F-85-like parallel gripper that stops on a force limit.
//! - [`grasp`]: [`grasp::plan_pick`] and [`grasp::plan_place`] (MoveIt Task Constructor stages).
//! - [`nav`]: occupancy grid, inflation, A* (`pathfinding`), smoothing, a kinematic base
//!   follower and base placement for reaching a shelf row.
//! - [`MotionError`]: the one error enum; messages name joint, value and limit.
//! - [`cli`]: `shelfbot ik | fk | traj`.

pub mod cli;
pub mod collision;
mod error;
pub mod grasp;
pub mod gripper;
pub mod nav;
pub mod numeric;
pub mod trajectory;

pub use crate::kinematics::JointLimits;
pub use error::MotionError;
pub use trajectory::{plan_joint_move, JointState, JointTrajectory};
