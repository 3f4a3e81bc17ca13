//! # program: shelfbot's control program as the client and the mock see it
//!
//! Owns the interface of `shelfbot_control.script`, the URScript program [`super::RtdeControl`]
//! uploads: the program text ([`SHELFBOT_CONTROL_SCRIPT`]), its register map, status values and
//! command ids. The `mock-ur` controller emulates the same program from this map.
//!
//! May depend on: nothing else in the crate.

/// shelfbot's URScript control program, uploaded by [`super::RtdeControl`].
pub const SHELFBOT_CONTROL_SCRIPT: &str = include_str!("../shelfbot_control.script");

/// shelfbot's control program register map (upper range, so ur_rtde's I/O interface, which
/// uses registers 18-23, can run beside it). See `shelfbot_control.script`.
pub mod shelfbot_regs {
    /// input int: command id.
    pub const CMD: usize = 24;
    /// input int: command sequence number; a new value starts a command.
    pub const SEQ: usize = 25;
    /// input int: watchdog heartbeat (must be written at >= `WATCHDOG_HZ`).
    pub const HEARTBEAT: usize = 26;
    /// input doubles 24..32: arguments (6 targets, speed, accel).
    pub const ARG0: usize = 24;
    /// output int: last sequence number accepted.
    pub const ACK: usize = 24;
    /// output int: status ([`super::shelfbot_status`]).
    pub const STATUS: usize = 25;
    /// output int: error code of the last command (0 none, 1 out of limits, 2 unreachable).
    pub const ERROR: usize = 26;
    /// output int: gripper object detected (0/1).
    pub const GRIP_DETECTED: usize = 27;
    /// output double: gripper width (m).
    pub const GRIP_WIDTH: usize = 24;
    /// Watchdog minimum frequency (Hz) on the heartbeat register.
    pub const WATCHDOG_HZ: f64 = 5.0;
}

/// shelfbot program status values (`output_int_register_25`).
pub mod shelfbot_status {
    /// Idle, ready.
    pub const IDLE: i32 = 0;
    /// Executing.
    pub const BUSY: i32 = 1;
    /// Last command finished.
    pub const DONE: i32 = 2;
    /// Last command failed (see the error register).
    pub const ERROR: i32 = 3;
}

/// shelfbot program command ids (`input_int_register_24`).
pub mod shelfbot_cmd {
    /// movej(q, a, v).
    pub const MOVEJ: i32 = 1;
    /// movel(pose, a, v).
    pub const MOVEL: i32 = 2;
    /// stopj(a).
    pub const STOPJ: i32 = 3;
    /// Gripper close (tool digital out 0 high).
    pub const GRIP_CLOSE: i32 = 4;
    /// Gripper open.
    pub const GRIP_OPEN: i32 = 5;
    /// End the program.
    pub const STOP_PROGRAM: i32 = 255;
}
