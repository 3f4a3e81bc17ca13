//! # shelfbot_program: the emulation of shelfbot's own control program
//!
//! Owns what the mock controller does, cycle by cycle, when shelfbot's control program
//! (`shelfbot_control.script`) runs: a new sequence number starts the command in the command
//! register; the status, acknowledgement and error registers report back; the heartbeat
//! register feeds the program's watchdog.
//!
//! May depend on: the controller ([`super::Controller`]), the program's register map
//! ([`crate::drivers::native::program`]), the drivers' errors.

use super::{arr6, Controller, Watchdog};
use crate::drivers::native::program::{shelfbot_cmd, shelfbot_regs as r, shelfbot_status};

/// The state of shelfbot's program between cycles.
#[derive(Debug, Clone, Default)]
pub(super) struct ShelfbotEmu {
    last_seq: i32,
    busy: bool,
}

impl Controller {
    /// The program starts: registers reset, the heartbeat watchdog armed.
    pub(super) fn start_shelfbot(&mut self) -> ShelfbotEmu {
        self.regs.out_int[r::STATUS] = shelfbot_status::IDLE;
        self.regs.out_int[r::ACK] = self.regs.in_int[r::SEQ];
        self.regs.out_int[r::ERROR] = 0;
        self.regs.out_double[r::GRIP_WIDTH] = if self.tool_out & 1 == 1 { 0.0 } else { 0.085 };
        self.watchdog = Some(Watchdog {
            var: format!("input_int_register_{}", r::HEARTBEAT),
            min_freq: r::WATCHDOG_HZ,
        });
        self.watchdog_last = self.time;
        ShelfbotEmu {
            last_seq: self.regs.in_int[r::SEQ],
            busy: false,
        }
    }

    /// One cycle of shelfbot's control program. Returns `false` when it ends.
    pub(super) fn run_shelfbot(&mut self, emu: &mut ShelfbotEmu) -> bool {
        if emu.busy && !self.arm.is_moving() {
            emu.busy = false;
            self.regs.out_int[r::STATUS] = shelfbot_status::DONE;
        }
        let seq = self.regs.in_int[r::SEQ];
        if seq == emu.last_seq {
            return true;
        }
        emu.last_seq = seq;
        let cmd = self.regs.in_int[r::CMD];
        let d = self.regs.in_double;
        let args6 = arr6(&d, r::ARG0);
        let (v, a) = (d[r::ARG0 + 6], d[r::ARG0 + 7]);
        self.regs.out_int[r::ACK] = seq;
        self.regs.out_int[r::ERROR] = 0;
        let res = match cmd {
            shelfbot_cmd::MOVEJ => self.arm.move_j(&args6, v, a),
            shelfbot_cmd::MOVEL => self.arm.move_l(&args6, v, a),
            shelfbot_cmd::STOPJ => self.arm.stop_j(d[r::ARG0].max(0.1)),
            shelfbot_cmd::GRIP_CLOSE => {
                self.tool_out |= 1;
                self.regs.out_double[r::GRIP_WIDTH] = 0.0;
                self.regs.out_int[r::GRIP_DETECTED] = 0;
                Ok(())
            }
            shelfbot_cmd::GRIP_OPEN => {
                self.tool_out &= !1;
                self.regs.out_double[r::GRIP_WIDTH] = 0.085;
                self.regs.out_int[r::GRIP_DETECTED] = 0;
                Ok(())
            }
            shelfbot_cmd::STOP_PROGRAM => {
                self.stop_program("shelfbot stop program");
                return false;
            }
            _ => Ok(()),
        };
        match res {
            Ok(()) => {
                emu.busy = self.arm.is_moving();
                self.regs.out_int[r::STATUS] = if emu.busy {
                    shelfbot_status::BUSY
                } else {
                    shelfbot_status::DONE
                };
            }
            Err(e) => {
                self.say(format!("shelfbot command {cmd} refused: {e}"));
                self.regs.out_int[r::STATUS] = shelfbot_status::ERROR;
                self.regs.out_int[r::ERROR] = match e {
                    crate::drivers::Error::OutOfLimit { .. } => 1,
                    crate::drivers::Error::Unreachable { .. } => 2,
                    _ => 3,
                };
            }
        }
        true
    }
}
