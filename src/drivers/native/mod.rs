//! # native: the tokio RTDE client, one file per interface as ur_rtde splits them
//!
//! Owns the native client in the spirit of ur_rtde's API: [`RtdeReceive`] (`receive`),
//! [`RtdeControl`] (`control`: uploads shelfbot's own control program and drives it through
//! registers whose map is [`program`]), [`RtdeIo`] (`io`), the connection they share (`link`), and [`RtdeRobot`]
//! (`robot`), which implements [`crate::drivers::Robot`] on top of them and of the dashboard
//! client ([`crate::drivers::dashboard::Dashboard`]).
//!
//! Every call has an explicit timeout. Each interface owns a background task that reads the
//! data stream and, when the connection drops, reconnects with doubling backoff (50 ms to
//! 1 s) and sets the same recipes up again. [`RtdeControl`] keeps the program's RTDE
//! watchdog fed (a heartbeat register at 20 Hz) and re-uploads the program when it is not
//! running; [`RtdeRobot::recover`](crate::drivers::Robot::recover) unlocks a protective stop
//! through the dashboard first.
//!
//! May depend on: the drivers' RTDE protocol, dashboard client, `net`, `limits`, `sim` and
//! state types.

mod control;
mod io;
mod link;
pub mod program;
mod receive;
mod robot;

pub use control::{RtdeControl, HEARTBEAT_PERIOD};
pub use io::RtdeIo;
pub use program::SHELFBOT_CONTROL_SCRIPT;
pub use receive::{RtdeReceive, DEFAULT_RECEIVE_VARIABLES, STATE_VARIABLES};
pub use robot::RtdeRobot;

use crate::drivers::rtde::value::Value;
use std::collections::HashMap;
use std::time::Duration;

/// Where the robot is and how to talk to it.
#[derive(Debug, Clone)]
pub struct RtdeConfig {
    /// Controller host.
    pub host: String,
    /// RTDE port (30004).
    pub rtde_port: u16,
    /// Dashboard port (29999).
    pub dashboard_port: u16,
    /// Script port for uploads (30002, the secondary interface).
    pub script_port: u16,
    /// Output frequency (Hz; 500 on e-series).
    pub frequency: f64,
    /// Timeout of each call.
    pub timeout: Duration,
    /// Reconnect after a dropped connection.
    pub reconnect: bool,
}

impl RtdeConfig {
    /// Defaults for a controller at `host`.
    pub fn new(host: &str) -> Self {
        Self {
            host: host.to_string(),
            rtde_port: 30004,
            dashboard_port: 29999,
            script_port: 30002,
            frequency: 500.0,
            timeout: Duration::from_secs(2),
            reconnect: true,
        }
    }

    fn addr(&self, port: u16) -> String {
        format!("{}:{port}", self.host)
    }
}

/// The latest data package of a stream, by variable name.
#[derive(Debug, Clone, Default)]
pub struct Received {
    /// Controller timestamp (s).
    pub timestamp: f64,
    /// Packages received on this interface (over reconnects).
    pub packages: u64,
    values: HashMap<String, Value>,
}

impl Received {
    /// A variable's value.
    pub fn get(&self, name: &str) -> Option<&Value> {
        self.values.get(name)
    }
    /// A `VECTOR6D`.
    pub fn vec6(&self, name: &str) -> Option<[f64; 6]> {
        self.get(name).and_then(Value::as_vec6)
    }
    /// An integer variable.
    pub fn int(&self, name: &str) -> Option<i64> {
        self.get(name).and_then(Value::as_i64)
    }
    /// A double variable.
    pub fn double(&self, name: &str) -> Option<f64> {
        self.get(name).and_then(Value::as_f64)
    }
}
