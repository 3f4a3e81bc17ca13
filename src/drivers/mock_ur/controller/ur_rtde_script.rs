//! # ur_rtde_script: the emulation of ur_rtde's `rtde_control` script
//!
//! Owns what the mock controller does, cycle by cycle, when ur_rtde (1.6.5) uploads its control
//! script: the handshake on the command register (`signal_ready`, `signal_done_with_cmd`),
//! `process_cmd` for the commands the mock emulates (moveJ, moveJ_IK, moveL, moveL_FK,
//! speedJ, servoJ, stopJ, servoStop, protective stop, watchdog, stopScript) and the async
//! progress register. A failing motion ends the script, as a runtime error does on a real
//! controller.
//!
//! May depend on: the controller ([`super::Controller`]), [`crate::kinematics`], [`crate::math`],
//! the drivers' errors.

use super::{arr6, Controller, Watchdog, SERVO_MAX_SPEED};
use crate::drivers::Error;
use crate::math::{pose_from_ur, pose_to_ur};

/// ur_rtde commands served in the same cycle without waiting for the previous one (servo,
/// speed and the other streamed commands).
const REALTIME: [i32; 16] = [24, 11, 9, 10, 6, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71];

/// The state of ur_rtde's script between cycles.
#[derive(Debug, Clone, Default)]
pub(super) struct UrRtdeEmu {
    offset: usize,
    executing: bool,
    /// Blocked in a synchronous motion (or stop).
    busy: bool,
    async_running: bool,
    async_op_id: i32,
}

impl UrRtdeEmu {
    /// The script with its register offset (0 or 24).
    pub(super) fn new(offset: usize) -> Self {
        Self {
            offset,
            ..Default::default()
        }
    }
}

/// The arguments of one command, read from the input registers.
struct Args {
    six: [f64; 6],
    speed: f64,
    accel: f64,
    first: f64,
    async_flag: bool,
}

impl Controller {
    /// One cycle of ur_rtde's control script main loop. Returns `false` when it ends.
    pub(super) fn run_ur_rtde(&mut self, emu: &mut UrRtdeEmu) -> bool {
        let off = emu.offset;
        if emu.async_running && !self.arm.is_moving() {
            emu.async_running = false;
            self.write_async_progress(emu, -1);
        }
        if emu.busy {
            if self.arm.is_moving() {
                return true;
            }
            emu.busy = false;
            self.regs.out_int[off] = 2; // signal_done_with_cmd
            emu.executing = true;
            return true;
        }
        let cmd = self.regs.in_int[off];
        if REALTIME.contains(&cmd) {
            let keep = self.ur_rtde_cmd(emu, cmd);
            self.regs.out_int[off] = 1;
            keep
        } else if cmd == 0 {
            emu.executing = false;
            self.regs.out_int[off] = 1;
            true
        } else if !emu.executing {
            let keep = self.ur_rtde_cmd(emu, cmd);
            emu.executing = true;
            keep
        } else {
            true
        }
    }

    fn write_async_progress(&mut self, emu: &mut UrRtdeEmu, value: i32) {
        if value == 0 {
            emu.async_op_id = (emu.async_op_id + 1) % 128;
        }
        let mut reg = emu.async_op_id * 16_777_216;
        if value >= 0 {
            reg += value.min(32767) + 32768;
        }
        self.regs.out_int[emu.offset + 2] = reg;
    }

    fn ur_rtde_args(&self, off: usize) -> Args {
        let d = &self.regs.in_double;
        Args {
            six: arr6(d, off),
            speed: d[off + 6],
            accel: d[off + 7],
            first: d[off],
            async_flag: self.regs.in_int[off + 1] == 1,
        }
    }

    /// ur_rtde's `process_cmd`. Returns `false` when the script ends.
    fn ur_rtde_cmd(&mut self, emu: &mut UrRtdeEmu, cmd: i32) -> bool {
        let a = self.ur_rtde_args(emu.offset);
        let result: Result<(), String> = match cmd {
            1..=4 => self.ur_rtde_motion(emu, cmd, &a),
            9 => self
                .arm
                .speed_j(&a.six, a.speed.max(1e-3))
                .map_err(|e| e.to_string()),
            11 => self.ur_rtde_servo(&a.six),
            15 => self.arm.stop_j(a.first.max(0.1)).map_err(|e| e.to_string()),
            16 => self
                .arm
                .servo_stop(a.first.max(0.1))
                .map_err(|e| e.to_string()),
            31 => {
                self.protective_stop();
                return false;
            }
            33 | 34 => self.ur_rtde_stop(emu, &a),
            35 => {
                self.watchdog = Some(Watchdog {
                    var: format!("input_int_register_{}", emu.offset),
                    min_freq: a.first.max(1e-3),
                });
                self.watchdog_last = self.time;
                Ok(())
            }
            255 => {
                self.say("Received stop script!");
                self.stop_program("stopScript");
                return false;
            }
            other => {
                tracing::debug!(
                    cmd = other,
                    "mock-ur: ur_rtde command not emulated; acknowledged"
                );
                Ok(())
            }
        };
        self.ur_rtde_finish(emu, result)
    }

    /// After a command: a failure ends the script (a runtime error on a real controller);
    /// otherwise `signal_done_with_cmd` unless a synchronous motion is still under way.
    fn ur_rtde_finish(&mut self, emu: &UrRtdeEmu, result: Result<(), String>) -> bool {
        if let Err(e) = result {
            self.stop_program(&format!("script error: {e}"));
            return false;
        }
        if !emu.busy {
            self.regs.out_int[emu.offset] = 2; // signal_done_with_cmd
        }
        true
    }

    /// moveJ (1), moveJ_IK (2), moveL (3), moveL_FK (4), synchronous or async.
    fn ur_rtde_motion(&mut self, emu: &mut UrRtdeEmu, cmd: i32, a: &Args) -> Result<(), String> {
        let (v, acc) = (a.speed, a.accel);
        let r = match cmd {
            1 => self.arm.move_j(&a.six, v, acc),
            2 => match self.arm.ik(&pose_from_ur(&a.six), &self.arm.q()) {
                Some(q) => self.arm.move_j(&q, v, acc),
                None => Err(Error::Unreachable { pose: a.six }),
            },
            3 => self.arm.move_l(&a.six, v, acc),
            _ => {
                let pose = pose_to_ur(&(crate::kinematics::ur5e::fk(&a.six) * self.arm.tool));
                self.arm.move_l(&pose, v, acc)
            }
        };
        r.map_err(|e| e.to_string())?;
        if a.async_flag {
            emu.async_running = true;
            self.write_async_progress(emu, 0);
        } else {
            emu.busy = true;
        }
        Ok(())
    }

    /// servoJ: the target clamped into the controller's joint limits.
    fn ur_rtde_servo(&mut self, target: &[f64; 6]) -> Result<(), String> {
        let l = self.arm.limits;
        let q: [f64; 6] =
            std::array::from_fn(|j| target[j].clamp(l.min_position[j], l.max_position[j]));
        self.arm
            .servo_j(&q, SERVO_MAX_SPEED)
            .map_err(|e| e.to_string())
    }

    /// stopJ / stopL (33, 34) in the command loop, synchronous or async.
    fn ur_rtde_stop(&mut self, emu: &mut UrRtdeEmu, a: &Args) -> Result<(), String> {
        self.arm
            .stop_j(a.first.max(0.1))
            .map_err(|e| e.to_string())?;
        if a.async_flag {
            emu.async_running = true;
            self.write_async_progress(emu, 0);
        } else if self.arm.is_moving() {
            emu.busy = true;
        }
        Ok(())
    }
}
