//! # robot: the `Robot` trait
//!
//! Owns [`Robot`], what skills are written against and every backend implements (the
//! in-process mock, the native RTDE client, ur_rtde, the item tracker over either), its state
//! types ([`RobotState`], [`BasePose`], [`GripperState`], the UR robot and safety modes) and
//! [`wait_until_settled`].
//!
//! May depend on: drivers (the error type), kinematics (the `Joints` type).

use super::Error;
use serde::Serialize;
use std::time::Duration;

pub use crate::kinematics::Joints;

/// The mobile base pose in the world (store) frame: metres and radians.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct BasePose {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading about world z (rad).
    pub theta: f64,
}

/// A gripper command.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum GripperCommand {
    /// Open fully.
    Open,
    /// Close with a grip force (N).
    Close {
        /// Grip force (N).
        force: f64,
    },
}

/// The gripper as the robot reports it.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct GripperState {
    /// Finger opening (m).
    pub width: f64,
    /// The fingers stopped on an object.
    pub object_detected: bool,
    /// The held item's name, where the backend knows it (the mock does; real robots do not).
    pub holding: Option<String>,
}

/// UR robot mode (RTDE `robot_mode`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub enum RobotMode {
    /// -1.
    NoController,
    /// 0.
    Disconnected,
    /// 1.
    ConfirmSafety,
    /// 2.
    Booting,
    /// 3.
    PowerOff,
    /// 4.
    PowerOn,
    /// 5.
    Idle,
    /// 6.
    Backdrive,
    /// 7: brakes released, ready.
    #[default]
    Running,
    /// 8.
    UpdatingFirmware,
    /// Any other value.
    Unknown(i32),
}

impl RobotMode {
    /// From the RTDE integer.
    pub fn from_i32(v: i32) -> Self {
        match v {
            -1 => Self::NoController,
            0 => Self::Disconnected,
            1 => Self::ConfirmSafety,
            2 => Self::Booting,
            3 => Self::PowerOff,
            4 => Self::PowerOn,
            5 => Self::Idle,
            6 => Self::Backdrive,
            7 => Self::Running,
            8 => Self::UpdatingFirmware,
            o => Self::Unknown(o),
        }
    }
    /// The RTDE integer.
    pub fn as_i32(self) -> i32 {
        match self {
            Self::NoController => -1,
            Self::Disconnected => 0,
            Self::ConfirmSafety => 1,
            Self::Booting => 2,
            Self::PowerOff => 3,
            Self::PowerOn => 4,
            Self::Idle => 5,
            Self::Backdrive => 6,
            Self::Running => 7,
            Self::UpdatingFirmware => 8,
            Self::Unknown(o) => o,
        }
    }
    /// The dashboard's name (`Robotmode: RUNNING`).
    pub fn dashboard_name(self) -> &'static str {
        match self {
            Self::NoController => "NO_CONTROLLER",
            Self::Disconnected => "DISCONNECTED",
            Self::ConfirmSafety => "CONFIRM_SAFETY",
            Self::Booting => "BOOTING",
            Self::PowerOff => "POWER_OFF",
            Self::PowerOn => "POWER_ON",
            Self::Idle => "IDLE",
            Self::Backdrive => "BACKDRIVE",
            Self::Running => "RUNNING",
            Self::UpdatingFirmware => "UPDATING_FIRMWARE",
            Self::Unknown(_) => "UNKNOWN",
        }
    }
}

/// UR safety mode (RTDE `safety_mode`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub enum SafetyMode {
    /// 1.
    #[default]
    Normal,
    /// 2.
    Reduced,
    /// 3: a protective stop; unlock through the dashboard (not within 5 s of the stop).
    ProtectiveStop,
    /// 4.
    Recovery,
    /// 5.
    SafeguardStop,
    /// 6.
    SystemEmergencyStop,
    /// 7.
    RobotEmergencyStop,
    /// 8.
    Violation,
    /// 9.
    Fault,
    /// Any other value.
    Unknown(i32),
}

impl SafetyMode {
    /// From the RTDE integer.
    pub fn from_i32(v: i32) -> Self {
        match v {
            1 => Self::Normal,
            2 => Self::Reduced,
            3 => Self::ProtectiveStop,
            4 => Self::Recovery,
            5 => Self::SafeguardStop,
            6 => Self::SystemEmergencyStop,
            7 => Self::RobotEmergencyStop,
            8 => Self::Violation,
            9 => Self::Fault,
            o => Self::Unknown(o),
        }
    }
    /// The RTDE integer.
    pub fn as_i32(self) -> i32 {
        match self {
            Self::Normal => 1,
            Self::Reduced => 2,
            Self::ProtectiveStop => 3,
            Self::Recovery => 4,
            Self::SafeguardStop => 5,
            Self::SystemEmergencyStop => 6,
            Self::RobotEmergencyStop => 7,
            Self::Violation => 8,
            Self::Fault => 9,
            Self::Unknown(o) => o,
        }
    }
    /// The dashboard's name (`Safetymode: NORMAL`).
    pub fn dashboard_name(self) -> &'static str {
        match self {
            Self::Normal => "NORMAL",
            Self::Reduced => "REDUCED",
            Self::ProtectiveStop => "PROTECTIVE_STOP",
            Self::Recovery => "RECOVERY",
            Self::SafeguardStop => "SAFEGUARD_STOP",
            Self::SystemEmergencyStop => "SYSTEM_EMERGENCY_STOP",
            Self::RobotEmergencyStop => "ROBOT_EMERGENCY_STOP",
            Self::Violation => "VIOLATION",
            Self::Fault => "FAULT",
            Self::Unknown(_) => "UNDEFINED_SAFETY_MODE",
        }
    }
}

/// One snapshot of the robot.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RobotState {
    /// Robot time (s): simulated time for the mock, controller timestamp for RTDE.
    pub time: f64,
    /// Actual joint positions (rad).
    pub q: Joints,
    /// Actual joint velocities (rad/s).
    pub qd: Joints,
    /// Actual TCP pose in the arm's base frame, UR axis-angle `[x, y, z, rx, ry, rz]`.
    pub tcp_pose: [f64; 6],
    /// Mobile base pose in the world frame.
    pub base: BasePose,
    /// Gripper.
    pub gripper: GripperState,
    /// A commanded motion (arm or base) is still under way.
    pub moving: bool,
    /// Robot mode.
    pub robot_mode: RobotMode,
    /// Safety mode.
    pub safety_mode: SafetyMode,
}

/// A mobile UR5e as skills see it. Every backend implements this, so skills are written once.
///
/// Motion commands *start* a motion and return at once; completion is `state().moving ==
/// false` (see [`wait_until_settled`]), or an error such as [`Error::ProtectiveStop`]. A new
/// motion command replaces the one under way.
///
/// On the in-process mock, whose time passes only in [`Robot::wait`]:
///
/// ```
/// use shelfbot::drivers::{mock::MockRobot, wait_until_settled, BasePose, Robot, SafetyMode};
/// use std::time::Duration;
/// let mut robot = MockRobot::new();
/// let mut q = robot.state().unwrap().q;
/// q[5] += 0.3;
/// robot.move_j(&q, 1.0, 1.4).unwrap();
/// assert!(robot.state().unwrap().moving);
/// robot.move_base(&[BasePose { x: 1.0, y: 0.0, theta: 0.0 }], 0.5).unwrap();
/// let st = wait_until_settled(&mut robot, Duration::from_secs(10), Duration::from_millis(10)).unwrap();
/// assert!((st.q[5] - q[5]).abs() < 1e-9 && (st.base.x - 1.0).abs() < 1e-9);
/// assert!(st.time > 1.9, "1 m at 0.5 m/s takes 2 s of simulated time: {}", st.time);
/// assert_eq!(st.safety_mode, SafetyMode::Normal);
/// ```
pub trait Robot: Send {
    /// The backend's name (`mock`, `rtde://HOST`, ...).
    fn name(&self) -> &str;
    /// A fresh snapshot.
    fn state(&mut self) -> Result<RobotState, Error>;
    /// Starts a joint move (UR `movej`: `speed` rad/s and `accel` rad/s^2 of the leading axis).
    fn move_j(&mut self, target: &Joints, speed: f64, accel: f64) -> Result<(), Error>;
    /// Starts a linear tool move to a base-frame pose (UR `movel`: m/s, m/s^2).
    fn move_l(&mut self, pose: &[f64; 6], speed: f64, accel: f64) -> Result<(), Error>;
    /// Decelerates the arm to a stop (rad/s^2).
    fn stop_j(&mut self, decel: f64) -> Result<(), Error>;
    /// Opens or closes the gripper.
    fn gripper(&mut self, cmd: GripperCommand) -> Result<(), Error>;
    /// Starts the base along a polyline of waypoints at `speed` (m/s).
    fn move_base(&mut self, waypoints: &[BasePose], speed: f64) -> Result<(), Error>;
    /// Lets `dt` pass: the mock advances simulated time deterministically; real backends
    /// sleep (synchronised to the controller's cycle where they can).
    fn wait(&mut self, dt: Duration) -> Result<(), Error>;
    /// Recovers from a protective stop (unlock, re-upload the control script, ...).
    fn recover(&mut self) -> Result<(), Error>;
    /// How long (wall-clock) to let pass before asking again after the link was lost: a real
    /// connection needs time to come back (200 ms); a simulated one, whose time passes only in
    /// [`Robot::wait`], none.
    fn link_retry_delay(&self) -> Duration {
        Duration::from_millis(200)
    }
}

impl<R: Robot + ?Sized> Robot for Box<R> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn state(&mut self) -> Result<RobotState, Error> {
        (**self).state()
    }
    fn move_j(&mut self, target: &Joints, speed: f64, accel: f64) -> Result<(), Error> {
        (**self).move_j(target, speed, accel)
    }
    fn move_l(&mut self, pose: &[f64; 6], speed: f64, accel: f64) -> Result<(), Error> {
        (**self).move_l(pose, speed, accel)
    }
    fn stop_j(&mut self, decel: f64) -> Result<(), Error> {
        (**self).stop_j(decel)
    }
    fn gripper(&mut self, cmd: GripperCommand) -> Result<(), Error> {
        (**self).gripper(cmd)
    }
    fn move_base(&mut self, waypoints: &[BasePose], speed: f64) -> Result<(), Error> {
        (**self).move_base(waypoints, speed)
    }
    fn wait(&mut self, dt: Duration) -> Result<(), Error> {
        (**self).wait(dt)
    }
    fn recover(&mut self) -> Result<(), Error> {
        (**self).recover()
    }
    fn link_retry_delay(&self) -> Duration {
        (**self).link_retry_delay()
    }
}

/// Waits until the robot has stopped moving: polls `state()` and `wait(poll)` until
/// `moving == false`. Fails with [`Error::ProtectiveStop`] when the robot enters one and with
/// [`Error::Timeout`] when `timeout` (counted in `wait` time, i.e. simulated time on the mock)
/// runs out first.
pub fn wait_until_settled<R: Robot + ?Sized>(
    robot: &mut R,
    timeout: Duration,
    poll: Duration,
) -> Result<RobotState, Error> {
    let mut waited = Duration::ZERO;
    loop {
        let st = robot.state()?;
        if st.safety_mode == SafetyMode::ProtectiveStop {
            return Err(Error::ProtectiveStop);
        }
        if !st.moving {
            return Ok(st);
        }
        if waited >= timeout {
            return Err(Error::Timeout {
                operation: "motion to settle".into(),
                after: timeout,
            });
        }
        robot.wait(poll)?;
        waited += poll;
    }
}
