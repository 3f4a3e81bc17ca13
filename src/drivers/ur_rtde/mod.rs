//! # ur_rtde: the ur_rtde C++ library as a backend
//!
//! Owns [`UrRtdeRobot`], which implements [`Robot`] on ur_rtde's (1.6.5) control, receive and
//! I/O interfaces and its dashboard client, through a cxx bridge. Feature `ur-rtde`; build the
//! library with `scripts/build-ur-rtde.sh` and point `UR_RTDE_PREFIX` at its prefix. ur_rtde
//! uses the controller's fixed ports (30004, 29999, 30003), so against `mock-ur` the mock must
//! run on its default ports. Joint limits are checked by `drivers::limits::Limited` around it.
//!
//! May depend on: the drivers' `sim` (the dead-reckoned base) and state types.

use super::sim::BaseSim;
use super::{
    BasePose, Error, GripperCommand, GripperState, Joints, Robot, RobotMode, RobotState, SafetyMode,
};
use std::time::{Duration, Instant};

#[cxx::bridge(namespace = "shelfbot")]
mod ffi {
    unsafe extern "C++" {
        include!("shelfbot/src/drivers/ur_rtde/bridge.h");

        type UrRtde;

        fn ur_rtde_connect(host: &str) -> Result<UniquePtr<UrRtde>>;
        fn actual_q(self: &UrRtde) -> Result<Vec<f64>>;
        fn actual_qd(self: &UrRtde) -> Result<Vec<f64>>;
        fn actual_tcp_pose(self: &UrRtde) -> Result<Vec<f64>>;
        fn timestamp(self: &UrRtde) -> Result<f64>;
        fn robot_mode(self: &UrRtde) -> Result<i32>;
        fn safety_mode(self: &UrRtde) -> Result<i32>;
        fn async_running(self: &UrRtde) -> Result<bool>;
        fn program_running(self: &UrRtde) -> Result<bool>;
        fn move_j(self: &UrRtde, q: &[f64], speed: f64, accel: f64) -> Result<bool>;
        fn move_l(self: &UrRtde, pose: &[f64], speed: f64, accel: f64) -> Result<bool>;
        fn stop_j(self: &UrRtde, decel: f64) -> Result<()>;
        fn reupload_script(self: &UrRtde) -> Result<bool>;
        fn unlock_protective_stop(self: &UrRtde) -> Result<()>;
        fn set_tool_digital_out(self: &UrRtde, pin: i32, high: bool) -> Result<bool>;
        fn tool_digital_out(self: &UrRtde, pin: i32) -> Result<bool>;
    }
}

// SAFETY: ur_rtde's interfaces guard their shared state with their own mutexes and threads;
// `UrRtdeRobot` hands the object to one thread at a time (`&mut self` on every `Robot` call).
unsafe impl Send for ffi::UrRtde {}

fn cxx_err(what: &str, e: cxx::Exception) -> Error {
    let msg = e.what().to_string();
    if msg.contains("connect") || msg.contains("Connection") || msg.contains("disconnected") {
        Error::Disconnected {
            reason: format!("ur_rtde {what}: {msg}"),
        }
    } else {
        Error::Rejected {
            command: format!("ur_rtde {what}"),
            reply: msg,
        }
    }
}

fn six(v: Vec<f64>, what: &str) -> Result<[f64; 6], Error> {
    <[f64; 6]>::try_from(v.as_slice()).map_err(|_| Error::Rejected {
        command: format!("ur_rtde {what}"),
        reply: format!("{} values", v.len()),
    })
}

/// A [`Robot`] on ur_rtde.
pub struct UrRtdeRobot {
    name: String,
    inner: cxx::UniquePtr<ffi::UrRtde>,
    base: BaseSim,
    base_clock: Instant,
}

impl std::fmt::Debug for UrRtdeRobot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("UrRtdeRobot")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

impl UrRtdeRobot {
    /// Connects ur_rtde's interfaces to `host` (uploads ur_rtde's control script).
    pub fn connect(host: &str) -> Result<Self, Error> {
        let inner = ffi::ur_rtde_connect(host).map_err(|e| cxx_err("connect", e))?;
        if inner.is_null() {
            return Err(Error::Disconnected {
                reason: "ur_rtde connect returned null".into(),
            });
        }
        Ok(Self {
            name: format!("ur_rtde://{host}"),
            inner,
            base: BaseSim::default(),
            base_clock: Instant::now(),
        })
    }

    fn r(&self) -> Result<&ffi::UrRtde, Error> {
        self.inner.as_ref().ok_or(Error::Disconnected {
            reason: "ur_rtde not connected".into(),
        })
    }

    fn refused(&self, command: &str) -> Error {
        match self
            .r()
            .and_then(|r| r.safety_mode().map_err(|e| cxx_err("safety mode", e)))
        {
            Ok(3) => Error::ProtectiveStop,
            _ => Error::Rejected {
                command: command.into(),
                reply: "ur_rtde returned false".into(),
            },
        }
    }
}

impl Robot for UrRtdeRobot {
    fn name(&self) -> &str {
        &self.name
    }

    fn state(&mut self) -> Result<RobotState, Error> {
        let now = Instant::now();
        self.base.step((now - self.base_clock).as_secs_f64());
        self.base_clock = now;
        let r = self.r()?;
        let qd = six(
            r.actual_qd().map_err(|e| cxx_err("actual qd", e))?,
            "actual qd",
        )?;
        let closed = r.tool_digital_out(0).map_err(|e| cxx_err("tool out", e))?;
        let moving = r
            .async_running()
            .map_err(|e| cxx_err("async progress", e))?
            || qd.iter().any(|v| v.abs() > 1e-4);
        Ok(RobotState {
            time: r.timestamp().map_err(|e| cxx_err("timestamp", e))?,
            q: six(
                r.actual_q().map_err(|e| cxx_err("actual q", e))?,
                "actual q",
            )?,
            qd,
            tcp_pose: six(
                r.actual_tcp_pose().map_err(|e| cxx_err("tcp pose", e))?,
                "tcp pose",
            )?,
            base: self.base.pose(),
            gripper: GripperState {
                width: if closed { 0.0 } else { 0.085 },
                object_detected: false,
                holding: None,
            },
            moving: moving || self.base.is_moving(),
            robot_mode: RobotMode::from_i32(r.robot_mode().map_err(|e| cxx_err("robot mode", e))?),
            safety_mode: SafetyMode::from_i32(
                r.safety_mode().map_err(|e| cxx_err("safety mode", e))?,
            ),
        })
    }

    fn move_j(&mut self, target: &Joints, speed: f64, accel: f64) -> Result<(), Error> {
        if self
            .r()?
            .move_j(target, speed, accel)
            .map_err(|e| cxx_err("moveJ", e))?
        {
            Ok(())
        } else {
            Err(self.refused("moveJ"))
        }
    }

    fn move_l(&mut self, pose: &[f64; 6], speed: f64, accel: f64) -> Result<(), Error> {
        if self
            .r()?
            .move_l(pose, speed, accel)
            .map_err(|e| cxx_err("moveL", e))?
        {
            Ok(())
        } else {
            Err(self.refused("moveL"))
        }
    }

    fn stop_j(&mut self, decel: f64) -> Result<(), Error> {
        self.r()?.stop_j(decel).map_err(|e| cxx_err("stopJ", e))
    }

    fn gripper(&mut self, cmd: GripperCommand) -> Result<(), Error> {
        let close = matches!(cmd, GripperCommand::Close { .. });
        if self
            .r()?
            .set_tool_digital_out(0, close)
            .map_err(|e| cxx_err("tool digital out", e))?
        {
            Ok(())
        } else {
            Err(self.refused("setToolDigitalOut"))
        }
    }

    fn move_base(&mut self, waypoints: &[BasePose], speed: f64) -> Result<(), Error> {
        self.base.start(waypoints, speed)
    }

    fn wait(&mut self, dt: Duration) -> Result<(), Error> {
        std::thread::sleep(dt);
        Ok(())
    }

    fn recover(&mut self) -> Result<(), Error> {
        let deadline = Instant::now() + Duration::from_secs(8);
        loop {
            match self.r()?.unlock_protective_stop() {
                Ok(()) => break,
                Err(e) if Instant::now() < deadline => {
                    tracing::debug!(cause = %e.what(), "ur_rtde: unlock refused; retrying");
                    std::thread::sleep(Duration::from_millis(250));
                }
                Err(e) => return Err(cxx_err("unlock protective stop", e)),
            }
        }
        let r = self.r()?;
        let deadline = Instant::now() + Duration::from_secs(3);
        while r.safety_mode().map_err(|e| cxx_err("safety mode", e))? != 1 {
            if Instant::now() > deadline {
                return Err(Error::Timeout {
                    operation: "safety mode normal".into(),
                    after: Duration::from_secs(3),
                });
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        if !r
            .reupload_script()
            .map_err(|e| cxx_err("reupload script", e))?
        {
            return Err(Error::Rejected {
                command: "reuploadScript".into(),
                reply: "false".into(),
            });
        }
        let deadline = Instant::now() + Duration::from_secs(5);
        while !r
            .program_running()
            .map_err(|e| cxx_err("program running", e))?
        {
            if Instant::now() > deadline {
                return Err(Error::Timeout {
                    operation: "control script to start".into(),
                    after: Duration::from_secs(5),
                });
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        Ok(())
    }
}
