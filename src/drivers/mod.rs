//! # drivers: the `Robot` trait and its backends
//!
//! Owns the [`Robot`] trait that skills are written against, the in-process kinematic mock,
//! the RTDE protocol (`rtde/`), the native tokio client, the `mock-ur` server (RTDE 30004,
//! dashboard 29999, script ports 30001-30003) and, behind the `ur-rtde` feature, the ur_rtde
//! bridge.
//!
//! May depend on: [`crate::kinematics`], [`crate::math`], [`crate::signals`] (for `mock-ur`'s
//! shutdown; not planner, kb, perception, skills or scenario).
//!
//! ## Layout
//! - [`robot`]: the [`Robot`] trait, its state types and [`wait_until_settled`].
//! - [`profile`]: jerk-limited (double-S) rest-to-rest profiles.
//! - [`sim`]: the kinematic UR5e arm ([`sim::ArmSim`]) shared by [`mock::MockRobot`] and
//!   `mock-ur`.
//! - [`limits`]: [`limits::Limited`], the decorator that checks joint targets against the one
//!   UR5e limit table before any backend sees them, and the shared argument checks.
//! - [`mock`]: [`mock::MockRobot`], the in-process simulator with a world of items, a command
//!   log and fault hooks.
//! - [`items`]: [`items::ItemWorld`], what the skills ask about the items (the mock answers it;
//!   [`items::ItemTracker`] over a real robot), and [`items::WorldRobot`].
//! - [`faults`]: [`faults::Fault`], the one list of injected faults (the mock applies them all,
//!   the item tracker the world's).
//! - [`rtde`]: the RTDE protocol (packages, values, the variable table, framing, the client
//!   side of a connection).
//! - `net`: connect with a timeout, the timeout wrapper and the reconnect backoff, shared by
//!   every client.
//! - [`dashboard`]: the dashboard line protocol (client and shared reply strings).
//! - [`mock_ur`]: `shelfbot mock-ur`, a kinematic UR5e behind RTDE, dashboard and script ports.
//! - [`rt`]: `SCHED_FIFO` for the 500 Hz threads.
//! - [`native`]: the tokio client, one file per interface (`RtdeReceive`, `RtdeControl`,
//!   `RtdeIo`) and [`native::RtdeRobot`].
//! - `ur_rtde` (feature `ur-rtde`): ur_rtde 1.6.5 through cxx, `UrRtdeRobot`.

pub mod cli;
pub mod dashboard;
pub mod faults;
pub mod items;
pub mod limits;
pub mod mock;
pub mod mock_ur;
pub mod native;
pub(crate) mod net;
pub mod profile;
pub mod robot;
pub mod rt;
pub mod rtde;
pub mod sim;
#[cfg(feature = "ur-rtde")]
pub mod ur_rtde;

pub use robot::{
    wait_until_settled, BasePose, GripperCommand, GripperState, Joints, Robot, RobotMode,
    RobotState, SafetyMode,
};

use std::time::Duration;

/// Errors of every driver backend.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A joint target (or a joint along a path) lies outside the joint limits.
    #[error("drivers: joint {joint} position {position:.4} rad outside limit +-{limit:.4} rad")]
    OutOfLimit {
        /// Joint index, 0 (base) to 5 (wrist 3).
        joint: usize,
        /// The offending position (rad).
        position: f64,
        /// The symmetric limit (rad).
        limit: f64,
    },
    /// A Cartesian target or path that the arm cannot reach from where it is.
    #[error("drivers: pose {pose:?} unreachable from the current configuration")]
    Unreachable {
        /// The target pose `[x, y, z, rx, ry, rz]`.
        pose: [f64; 6],
    },
    /// A command argument that is not finite or not positive where it must be.
    #[error("drivers: invalid argument {name} = {value}")]
    InvalidArgument {
        /// The argument.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A call did not complete in time.
    #[error("drivers: {operation} timed out after {after:?}")]
    Timeout {
        /// What was waited for.
        operation: String,
        /// The limit that ran out.
        after: Duration,
    },
    /// The connection to the robot is gone (or was never made).
    #[error("drivers: disconnected: {reason}")]
    Disconnected {
        /// Why.
        reason: String,
    },
    /// The robot is in a protective stop; `Robot::recover` unlocks it.
    #[error("drivers: robot is in a protective stop")]
    ProtectiveStop,
    /// The robot is not in a state to accept commands (powered off, script not running, ...).
    #[error("drivers: robot not ready: {reason}")]
    NotReady {
        /// Why.
        reason: String,
    },
    /// The controller (or dashboard server) answered, but refused.
    #[error("drivers: {command} rejected: {reply}")]
    Rejected {
        /// The command.
        command: String,
        /// The controller's reply.
        reply: String,
    },
    /// An I/O error on a robot connection.
    #[error("drivers: i/o: {0}")]
    Io(#[from] std::io::Error),
    /// Bytes from the robot that are not valid RTDE.
    #[error("drivers: {0}")]
    Protocol(#[from] rtde::ProtocolError),
}
