//! # receive: the receive interface (ur_rtde's `RTDEReceiveInterface`)
//!
//! Owns [`RtdeReceive`], which subscribes to output variables at the configured frequency and
//! keeps the latest package, and the variable lists a client subscribes to by default.
//!
//! May depend on: the native [`link`](super::link), the drivers' errors.

use super::link::{Link, LinkHandle};
use super::{Received, RtdeConfig};
use crate::drivers::{Error, Joints};
use std::sync::atomic::Ordering;
use std::time::Duration;

/// The receive interface: subscribes to output variables.
#[derive(Debug)]
pub struct RtdeReceive {
    link: LinkHandle,
}

/// The state a control loop reads, first in every control recipe: timestamp, joints, TCP pose,
/// robot, safety and runtime modes.
pub const STATE_VARIABLES: &[&str] = &[
    "timestamp",
    "actual_q",
    "actual_qd",
    "actual_TCP_pose",
    "robot_mode",
    "safety_mode",
    "runtime_state",
];

/// The variables [`RtdeReceive::connect_default`] subscribes to.
pub const DEFAULT_RECEIVE_VARIABLES: &[&str] = &[
    "timestamp",
    "actual_q",
    "actual_qd",
    "target_q",
    "actual_TCP_pose",
    "robot_mode",
    "safety_mode",
    "runtime_state",
    "robot_status_bits",
    "safety_status_bits",
    "actual_digital_output_bits",
];

impl RtdeReceive {
    /// Connects and subscribes to `variables` at `cfg.frequency`.
    pub async fn connect(cfg: &RtdeConfig, variables: &[&str]) -> Result<Self, Error> {
        Ok(Self {
            link: LinkHandle(Link::start(cfg, variables, &[]).await?),
        })
    }

    /// Connects with [`DEFAULT_RECEIVE_VARIABLES`].
    pub async fn connect_default(cfg: &RtdeConfig) -> Result<Self, Error> {
        Self::connect(cfg, DEFAULT_RECEIVE_VARIABLES).await
    }

    /// The latest package.
    pub fn latest(&self) -> Received {
        self.link.0.latest()
    }

    /// Waits for the next package.
    pub async fn wait_update(&self, timeout: Duration) -> Result<Received, Error> {
        self.link.0.wait_update(timeout).await
    }

    /// Whether the stream is up.
    pub fn is_connected(&self) -> bool {
        self.link.0.connected.load(Ordering::SeqCst)
    }

    /// How many times it reconnected.
    pub fn reconnects(&self) -> u64 {
        self.link.0.reconnects.load(Ordering::SeqCst)
    }

    /// `actual_q`.
    pub fn actual_q(&self) -> Option<Joints> {
        self.latest().vec6("actual_q")
    }

    /// `actual_TCP_pose`.
    pub fn actual_tcp_pose(&self) -> Option<[f64; 6]> {
        self.latest().vec6("actual_TCP_pose")
    }
}
