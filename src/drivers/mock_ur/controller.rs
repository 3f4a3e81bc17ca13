//! # controller: the emulated controller behind `mock-ur`
//!
//! Owns the kinematic arm, the register file, robot and safety modes, the watchdog, and the
//! control programs the mock recognises: shelfbot's own program (emulated in `shelfbot_program`)
//! and ur_rtde's `rtde_control` script (emulated in `ur_rtde_script`).
//!
//! May depend on: [`crate::drivers::sim`], [`crate::drivers::rtde`], the register map of
//! shelfbot's program ([`crate::drivers::native::program`]), the drivers' state types.

use crate::drivers::rtde::value::{Value, VarType};
use crate::drivers::rtde::vars;
use crate::drivers::rtde::vars::runtime;
use crate::drivers::sim::ArmSim;
use crate::drivers::{RobotMode, SafetyMode};

mod shelfbot_program;
mod ur_rtde_script;
use shelfbot_program::ShelfbotEmu;
use ur_rtde_script::UrRtdeEmu;

/// Seconds between a program arriving and `runtime_state` reaching PLAYING.
pub const PROGRAM_START_DELAY: f64 = 0.1;
/// Seconds after a protective stop before it can be unlocked (as on a real controller).
pub const UNLOCK_DELAY: f64 = 5.0;
/// Joint speed limit of servoJ tracking (rad/s): the UR5e's joint speed limit.
pub const SERVO_MAX_SPEED: f64 = std::f64::consts::PI;

/// A control program the mock can emulate.
#[derive(Debug, Clone, PartialEq)]
pub enum ProgramKind {
    /// ur_rtde's `rtde_control` script with its register offset (0 or 24).
    UrRtde {
        /// Register offset.
        offset: usize,
    },
    /// shelfbot's own control program.
    Shelfbot,
}

/// Recognises a URScript program by its signature.
pub fn recognise(script: &str) -> Option<ProgramKind> {
    if script.contains("def rtde_control():") {
        let offset = script
            .lines()
            .find_map(|l| l.trim().strip_prefix("global reg_offset_int ="))
            .and_then(|v| v.trim().parse::<usize>().ok())
            .unwrap_or(0);
        Some(ProgramKind::UrRtde {
            offset: if offset == 24 { 24 } else { 0 },
        })
    } else if script.contains("def shelfbot_control():") {
        Some(ProgramKind::Shelfbot)
    } else {
        None
    }
}

#[derive(Debug, Clone)]
enum Program {
    None,
    UrRtde(UrRtdeEmu),
    Shelfbot(ShelfbotEmu),
}

#[derive(Debug, Clone)]
struct Watchdog {
    var: String,
    min_freq: f64,
}

/// The general purpose registers: ints and doubles 0-47, bits 0-63 (`*_bits_lo`) and
/// 64-127 (`*_bits`), inputs (written by clients) and outputs (written by the program).
#[derive(Debug, Clone, Copy)]
struct Registers {
    in_int: [i32; 48],
    in_double: [f64; 48],
    in_bits: u64,
    in_bits_lo: u64,
    out_int: [i32; 48],
    out_double: [f64; 48],
    out_bits: u64,
    out_bits_lo: u64,
}

impl Registers {
    fn new() -> Self {
        Self {
            in_int: [0; 48],
            in_double: [0.0; 48],
            in_bits: 0,
            in_bits_lo: 0,
            out_int: [0; 48],
            out_double: [0.0; 48],
            out_bits: 0,
            out_bits_lo: 0,
        }
    }
}

/// A copy of everything the controller publishes, taken once per cycle.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// Cycle counter.
    pub tick: u64,
    /// Controller time (s).
    pub time: f64,
    q: [f64; 6],
    qd: [f64; 6],
    target_q: [f64; 6],
    tcp: [f64; 6],
    robot_mode: i32,
    safety_mode: i32,
    runtime_state: u32,
    regs: Registers,
    digital_out: u64,
    speed_fraction: f64,
}

/// A resolved output variable (resolved once at setup, read every cycle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OutVar {
    /// timestamp.
    Timestamp,
    /// actual_q.
    ActualQ,
    /// actual_qd.
    ActualQd,
    /// target_q.
    TargetQ,
    /// target_qd.
    TargetQd,
    /// actual_TCP_pose / target_TCP_pose.
    TcpPose,
    /// actual_TCP_speed / target_TCP_speed (zero here).
    Zero(VarType),
    /// robot_mode.
    RobotMode,
    /// safety_mode / safety_status.
    SafetyMode,
    /// runtime_state.
    RuntimeState,
    /// robot_status_bits.
    RobotStatusBits,
    /// safety_status_bits.
    SafetyStatusBits,
    /// joint_mode.
    JointMode,
    /// speed_scaling.
    SpeedScaling,
    /// target_speed_fraction.
    SpeedFraction,
    /// actual_digital_output_bits.
    DigitalOut,
    /// output_int_register_N.
    OutInt(usize),
    /// output_double_register_N.
    OutDouble(usize),
    /// output_bit_register_N (64..127).
    OutBit(usize),
    /// output_bit_registers0_to_31 / 32_to_63.
    OutBitsLo(bool),
    /// input_int_register_N.
    InInt(usize),
    /// input_double_register_N.
    InDouble(usize),
    /// input_bit_register_N.
    InBit(usize),
    /// input_bit_registers0_to_31 / 32_to_63.
    InBitsLo(bool),
    /// A constant double (voltages, temperatures).
    Const(f64),
    /// A constant vector.
    Const6(f64),
}

fn reg_index(name: &str, prefix: &str) -> Option<usize> {
    name.strip_prefix(prefix)?.parse().ok()
}

impl OutVar {
    /// Resolves an output name; `None` if it is not in the table.
    pub fn resolve(name: &str) -> Option<(OutVar, VarType)> {
        let t = vars::outputs().get(name)?;
        let v = match name {
            "timestamp" => OutVar::Timestamp,
            "actual_q" => OutVar::ActualQ,
            "actual_qd" => OutVar::ActualQd,
            "target_q" => OutVar::TargetQ,
            "target_qd" => OutVar::TargetQd,
            "actual_TCP_pose" | "target_TCP_pose" => OutVar::TcpPose,
            "robot_mode" => OutVar::RobotMode,
            "safety_mode" | "safety_status" => OutVar::SafetyMode,
            "runtime_state" => OutVar::RuntimeState,
            "robot_status_bits" => OutVar::RobotStatusBits,
            "safety_status_bits" => OutVar::SafetyStatusBits,
            "joint_mode" => OutVar::JointMode,
            "speed_scaling" => OutVar::SpeedScaling,
            "target_speed_fraction" => OutVar::SpeedFraction,
            "actual_digital_output_bits" => OutVar::DigitalOut,
            "actual_main_voltage" | "actual_robot_voltage" => OutVar::Const(48.0),
            "joint_temperatures" => OutVar::Const6(32.0),
            "output_bit_registers0_to_31" => OutVar::OutBitsLo(false),
            "output_bit_registers32_to_63" => OutVar::OutBitsLo(true),
            "input_bit_registers0_to_31" => OutVar::InBitsLo(false),
            "input_bit_registers32_to_63" => OutVar::InBitsLo(true),
            n => {
                if let Some(i) = reg_index(n, "output_int_register_") {
                    OutVar::OutInt(i)
                } else if let Some(i) = reg_index(n, "output_double_register_") {
                    OutVar::OutDouble(i)
                } else if let Some(i) = reg_index(n, "output_bit_register_") {
                    OutVar::OutBit(i)
                } else if let Some(i) = reg_index(n, "input_int_register_") {
                    OutVar::InInt(i)
                } else if let Some(i) = reg_index(n, "input_double_register_") {
                    OutVar::InDouble(i)
                } else if let Some(i) = reg_index(n, "input_bit_register_") {
                    OutVar::InBit(i)
                } else {
                    OutVar::Zero(t)
                }
            }
        };
        Some((v, t))
    }
}

impl Snapshot {
    /// The value of a resolved variable, in the table's type.
    pub fn value(&self, v: OutVar, t: VarType) -> Value {
        let get = |a: &[i32; 48], i: usize| a.get(i).copied().unwrap_or(0);
        let getd = |a: &[f64; 48], i: usize| a.get(i).copied().unwrap_or(0.0);
        match v {
            OutVar::Timestamp => Value::Double(self.time),
            OutVar::ActualQ => Value::Vector6d(self.q),
            OutVar::ActualQd => Value::Vector6d(self.qd),
            OutVar::TargetQ => Value::Vector6d(self.target_q),
            OutVar::TargetQd => Value::Vector6d(self.qd),
            OutVar::TcpPose => Value::Vector6d(self.tcp),
            OutVar::Zero(t) => t.zero(),
            OutVar::RobotMode => Value::I32(self.robot_mode),
            OutVar::SafetyMode => Value::I32(self.safety_mode),
            OutVar::RuntimeState => Value::U32(self.runtime_state),
            OutVar::RobotStatusBits => {
                let mut b = 0u32;
                if self.robot_mode >= RobotMode::PowerOn.as_i32() {
                    b |= 1;
                }
                if self.runtime_state == runtime::PLAYING {
                    b |= 2;
                }
                Value::U32(b)
            }
            OutVar::SafetyStatusBits => Value::U32(match SafetyMode::from_i32(self.safety_mode) {
                SafetyMode::Normal => 1,
                SafetyMode::Reduced => 2,
                SafetyMode::ProtectiveStop => 4 | 1 << 10,
                SafetyMode::Recovery => 8,
                SafetyMode::SafeguardStop => 16 | 1 << 10,
                SafetyMode::SystemEmergencyStop => 32 | 128 | 1 << 10,
                SafetyMode::RobotEmergencyStop => 64 | 128 | 1 << 10,
                SafetyMode::Violation => 256 | 1 << 10,
                SafetyMode::Fault => 512 | 1 << 10,
                SafetyMode::Unknown(_) => 0,
            }),
            OutVar::JointMode => {
                Value::Vector6Int32([if self.robot_mode == 7 { 253 } else { 236 }; 6])
            }
            OutVar::SpeedScaling => Value::Double(1.0),
            OutVar::SpeedFraction => Value::Double(self.speed_fraction),
            OutVar::DigitalOut => Value::U64(self.digital_out),
            OutVar::OutInt(i) => Value::I32(get(&self.regs.out_int, i)),
            OutVar::OutDouble(i) => Value::Double(getd(&self.regs.out_double, i)),
            OutVar::OutBit(i) => {
                Value::Bool((64..128).contains(&i) && self.regs.out_bits >> (i - 64) & 1 == 1)
            }
            OutVar::OutBitsLo(hi) => {
                Value::U32((self.regs.out_bits_lo >> if hi { 32 } else { 0 }) as u32)
            }
            OutVar::InInt(i) => Value::I32(get(&self.regs.in_int, i)),
            OutVar::InDouble(i) => Value::Double(getd(&self.regs.in_double, i)),
            OutVar::InBit(i) => {
                Value::Bool((64..128).contains(&i) && self.regs.in_bits >> (i - 64) & 1 == 1)
            }
            OutVar::InBitsLo(hi) => {
                Value::U32((self.regs.in_bits_lo >> if hi { 32 } else { 0 }) as u32)
            }
            OutVar::Const(c) => match t {
                VarType::Double => Value::Double(c),
                t => t.zero(),
            },
            OutVar::Const6(c) => match t {
                VarType::Vector6d => Value::Vector6d([c; 6]),
                t => t.zero(),
            },
        }
    }

    /// Controller time.
    pub fn runtime_state(&self) -> u32 {
        self.runtime_state
    }
}

/// Controller faults that the server (not the controller) acts on.
#[derive(Debug, Clone, Default)]
pub struct DataFaults {
    /// No data packages until this controller time.
    pub gap_until: f64,
    /// Publish only every Nth cycle (slow data); 0 or 1 for every cycle.
    pub every: u64,
}

/// The emulated controller.
#[derive(Debug)]
pub struct Controller {
    /// The arm.
    pub arm: ArmSim,
    tick: u64,
    time: f64,
    robot_mode: RobotMode,
    safety_mode: SafetyMode,
    pstop_time: f64,
    runtime_state: u32,
    program: Program,
    pending: Option<(f64, ProgramKind)>,
    last_program: Option<ProgramKind>,
    regs: Registers,
    std_out: u8,
    conf_out: u8,
    tool_out: u8,
    speed_fraction: f64,
    watchdog: Option<Watchdog>,
    watchdog_last: f64,
    /// Data faults for the server.
    pub data: DataFaults,
    /// Seconds after a protective stop before it can be unlocked.
    pub unlock_delay: f64,
    /// Text the controller would show (for logs and tests).
    pub log: Vec<String>,
}

impl Default for Controller {
    fn default() -> Self {
        Self::new()
    }
}

fn arr6(a: &[f64], at: usize) -> [f64; 6] {
    std::array::from_fn(|i| a.get(at + i).copied().unwrap_or(0.0))
}

impl Controller {
    /// A controller with the arm at home, powered, brakes released, no program.
    pub fn new() -> Self {
        Self {
            arm: ArmSim::default(),
            tick: 0,
            time: 0.0,
            robot_mode: RobotMode::Running,
            safety_mode: SafetyMode::Normal,
            pstop_time: f64::NEG_INFINITY,
            runtime_state: runtime::STOPPED,
            program: Program::None,
            pending: None,
            last_program: None,
            regs: Registers::new(),
            std_out: 0,
            conf_out: 0,
            tool_out: 0,
            speed_fraction: 1.0,
            watchdog: None,
            watchdog_last: 0.0,
            data: DataFaults::default(),
            unlock_delay: UNLOCK_DELAY,
            log: Vec::new(),
        }
    }

    /// Controller time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Robot mode.
    pub fn robot_mode(&self) -> RobotMode {
        self.robot_mode
    }

    /// Safety mode.
    pub fn safety_mode(&self) -> SafetyMode {
        self.safety_mode
    }

    /// `runtime_state`.
    pub fn runtime_state(&self) -> u32 {
        self.runtime_state
    }

    /// An output int register.
    pub fn out_int(&self, i: usize) -> i32 {
        self.regs.out_int.get(i).copied().unwrap_or(0)
    }

    /// Starts powered off (robot mode POWER_OFF).
    pub fn set_powered_off(&mut self) {
        self.robot_mode = RobotMode::PowerOff;
    }

    fn say(&mut self, msg: impl Into<String>) {
        let m = msg.into();
        tracing::debug!(time = self.time, "controller: {m}");
        if self.log.len() < 10_000 {
            self.log.push(m);
        }
    }

    /// Writes one input variable (from a client's data package).
    pub fn write_input(&mut self, name: &str, v: &Value) {
        if let Some(w) = &self.watchdog
            && w.var == name
        {
            self.watchdog_last = self.time;
        }
        let as_u8 = |v: &Value| v.as_i64().unwrap_or(0) as u8;
        if let Some(i) = reg_index(name, "input_int_register_") {
            if let (Some(r), Some(x)) = (self.regs.in_int.get_mut(i), v.as_i64()) {
                *r = x as i32;
            }
        } else if let Some(i) = reg_index(name, "input_double_register_") {
            if let (Some(r), Some(x)) = (self.regs.in_double.get_mut(i), v.as_f64()) {
                *r = x;
            }
        } else if let Some(i) = reg_index(name, "input_bit_register_") {
            if (64..128).contains(&i) {
                let bit = 1u64 << (i - 64);
                if matches!(v, Value::Bool(true)) {
                    self.regs.in_bits |= bit;
                } else {
                    self.regs.in_bits &= !bit;
                }
            }
        } else {
            match name {
                "input_bit_registers0_to_31" => {
                    self.regs.in_bits_lo = (self.regs.in_bits_lo & !0xffff_ffff)
                        | (v.as_i64().unwrap_or(0) as u64 & 0xffff_ffff)
                }
                "input_bit_registers32_to_63" => {
                    self.regs.in_bits_lo = (self.regs.in_bits_lo & 0xffff_ffff)
                        | ((v.as_i64().unwrap_or(0) as u64) << 32)
                }
                "speed_slider_fraction" => {
                    self.speed_fraction = v.as_f64().unwrap_or(1.0).clamp(0.0, 1.0)
                }
                "standard_digital_output" => self.std_out = as_u8(v),
                "configurable_digital_output" => self.conf_out = as_u8(v),
                "tool_digital_output" => self.tool_out = as_u8(v),
                _ => {}
            }
        }
    }

    /// Applies a whole input recipe: masks first (`*_mask` selects the bits to change).
    pub fn write_inputs(&mut self, names: &[String], values: &[Value]) {
        let mask_of = |key: &str| -> Option<u8> {
            names
                .iter()
                .position(|n| n == key)
                .and_then(|i| values.get(i))
                .map(|v| v.as_i64().unwrap_or(0) as u8)
        };
        for (n, v) in names.iter().zip(values) {
            match n.as_str() {
                "standard_digital_output"
                | "configurable_digital_output"
                | "tool_digital_output" => {
                    let mask = mask_of(&format!("{n}_mask")).unwrap_or(0xff);
                    let cur = match n.as_str() {
                        "standard_digital_output" => self.std_out,
                        "configurable_digital_output" => self.conf_out,
                        _ => self.tool_out,
                    };
                    let new = (cur & !mask) | (v.as_i64().unwrap_or(0) as u8 & mask);
                    self.write_input(n, &Value::U8(new));
                }
                "speed_slider_fraction" => {
                    if mask_of("speed_slider_mask").unwrap_or(1) & 1 == 1 {
                        self.write_input(n, v);
                    }
                }
                _ => self.write_input(n, v),
            }
        }
    }

    /// A URScript program arrived on a script port.
    pub fn load_script(&mut self, script: &str) {
        match recognise(script) {
            Some(kind) => {
                self.say(format!("program received: {kind:?}"));
                if self.robot_mode != RobotMode::Running {
                    self.say("program not started: robot is not running (power on, brake release)");
                    return;
                }
                if self.safety_mode != SafetyMode::Normal {
                    self.say("program not started: robot is not in normal safety mode");
                    return;
                }
                // A new program replaces the running one.
                self.stop_program("replaced by a new program");
                self.pending = Some((self.time + PROGRAM_START_DELAY, kind));
            }
            None => {
                let first = script
                    .lines()
                    .find(|l| !l.trim().is_empty())
                    .unwrap_or("")
                    .trim();
                tracing::warn!(first_line = first, "mock-ur: unrecognised URScript ignored");
                self.say(format!("unrecognised script ignored: {first}"));
            }
        }
    }

    fn start_program(&mut self, kind: ProgramKind) {
        self.say(format!("program started: {kind:?}"));
        self.last_program = Some(kind.clone());
        self.runtime_state = runtime::PLAYING;
        self.watchdog = None;
        match kind {
            ProgramKind::UrRtde { offset } => {
                self.regs.out_int[offset] = 1; // signal_ready
                self.regs.out_int[offset + 2] = 0; // reset_async_progress
                self.program = Program::UrRtde(UrRtdeEmu::new(offset));
            }
            ProgramKind::Shelfbot => {
                let emu = self.start_shelfbot();
                self.program = Program::Shelfbot(emu);
            }
        }
    }

    /// Stops the running program (the arm decelerates as after a script end).
    pub fn stop_program(&mut self, why: &str) {
        if !matches!(self.program, Program::None) || self.runtime_state == runtime::PLAYING {
            self.say(format!("program stopped: {why}"));
        }
        self.program = Program::None;
        self.pending = None;
        self.watchdog = None;
        self.runtime_state = runtime::STOPPED;
        if self.arm.is_moving() {
            let _ = self.arm.stop_j(4.0);
        }
    }

    /// Dashboard `play`: restarts the last program. `false` if there is none or the robot
    /// cannot run.
    pub fn play(&mut self) -> bool {
        match self.last_program.clone() {
            Some(k)
                if self.robot_mode == RobotMode::Running
                    && self.safety_mode == SafetyMode::Normal =>
            {
                self.pending = Some((self.time + PROGRAM_START_DELAY, k));
                true
            }
            _ => false,
        }
    }

    /// Triggers a protective stop: the arm halts and the program stops.
    pub fn protective_stop(&mut self) {
        self.arm.halt();
        self.safety_mode = SafetyMode::ProtectiveStop;
        self.pstop_time = self.time;
        self.stop_program("protective stop");
        self.arm.halt();
    }

    /// Dashboard `unlock protective stop`: `Err(reply)` within 5 s of the stop.
    pub fn unlock_protective_stop(&mut self) -> Result<(), &'static str> {
        if self.safety_mode == SafetyMode::ProtectiveStop
            && self.time - self.pstop_time < self.unlock_delay
        {
            return Err(crate::drivers::dashboard::UNLOCK_TOO_EARLY);
        }
        if self.safety_mode == SafetyMode::ProtectiveStop {
            self.safety_mode = SafetyMode::Normal;
            self.say("protective stop unlocked");
        }
        Ok(())
    }

    /// Dashboard `power on`.
    pub fn power_on(&mut self) {
        if matches!(
            self.robot_mode,
            RobotMode::PowerOff | RobotMode::Disconnected
        ) {
            self.robot_mode = RobotMode::Idle;
        }
    }

    /// Dashboard `power off`.
    pub fn power_off(&mut self) {
        self.stop_program("power off");
        self.arm.halt();
        self.robot_mode = RobotMode::PowerOff;
    }

    /// Dashboard `brake release`.
    pub fn brake_release(&mut self) {
        if matches!(self.robot_mode, RobotMode::Idle | RobotMode::PowerOn) {
            self.robot_mode = RobotMode::Running;
        }
    }

    /// One controller cycle of `dt` seconds: program, then arm, then watchdog.
    pub fn step(&mut self, dt: f64) -> Snapshot {
        self.tick += 1;
        self.time += dt;
        if let Some((at, kind)) = self.pending.clone()
            && self.time + 1e-12 >= at
        {
            self.pending = None;
            self.start_program(kind);
        }
        self.run_program();
        self.arm.step(dt);
        if let Some(w) = &self.watchdog
            && self.time - self.watchdog_last > 1.0 / w.min_freq
        {
            let var = w.var.clone();
            self.stop_program(&format!("RTDE watchdog: {var} not updated"));
        }
        self.snapshot()
    }

    /// The published state now.
    pub fn snapshot(&self) -> Snapshot {
        let digital_out = u64::from(self.std_out)
            | u64::from(self.conf_out) << 8
            | u64::from(self.tool_out & 3) << 16;
        Snapshot {
            tick: self.tick,
            time: self.time,
            q: self.arm.q(),
            qd: self.arm.qd(),
            target_q: self.arm.target_q(),
            tcp: self.arm.tcp_pose(),
            robot_mode: self.robot_mode.as_i32(),
            safety_mode: self.safety_mode.as_i32(),
            runtime_state: self.runtime_state,
            regs: self.regs,
            digital_out,
            speed_fraction: self.speed_fraction,
        }
    }

    fn run_program(&mut self) {
        match std::mem::replace(&mut self.program, Program::None) {
            Program::None => {}
            Program::UrRtde(mut emu) => {
                let keep = self.run_ur_rtde(&mut emu);
                if keep
                    && matches!(self.program, Program::None)
                    && self.runtime_state == runtime::PLAYING
                {
                    self.program = Program::UrRtde(emu);
                }
            }
            Program::Shelfbot(mut emu) => {
                let keep = self.run_shelfbot(&mut emu);
                if keep
                    && matches!(self.program, Program::None)
                    && self.runtime_state == runtime::PLAYING
                {
                    self.program = Program::Shelfbot(emu);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(c: &mut Controller, secs: f64) {
        for _ in 0..(secs / 0.002).round() as usize {
            c.step(0.002);
        }
    }

    #[test]
    fn recognises_programs() {
        assert_eq!(
            recognise("def rtde_control():\n    global reg_offset_int = 24\nend\n"),
            Some(ProgramKind::UrRtde { offset: 24 })
        );
        assert_eq!(
            recognise("def rtde_control():\nend"),
            Some(ProgramKind::UrRtde { offset: 0 })
        );
        assert_eq!(
            recognise(crate::drivers::native::SHELFBOT_CONTROL_SCRIPT),
            Some(ProgramKind::Shelfbot)
        );
        assert_eq!(recognise("movej([0,0,0,0,0,0])"), None);
    }

    #[test]
    fn ur_rtde_handshake_sync_movej() {
        let mut c = Controller::new();
        c.load_script("def rtde_control():\nend\n");
        run(&mut c, 0.2);
        assert_eq!(c.runtime_state(), runtime::PLAYING);
        assert_eq!(c.out_int(0), 1);
        let q = [0.2, -1.4, 1.4, -1.5, -1.5, 0.1];
        for (i, x) in q.iter().enumerate() {
            c.write_input(&format!("input_double_register_{i}"), &Value::Double(*x));
        }
        c.write_input("input_double_register_6", &Value::Double(1.0));
        c.write_input("input_double_register_7", &Value::Double(2.0));
        c.write_input("input_int_register_1", &Value::I32(0));
        c.write_input("input_int_register_0", &Value::I32(1));
        c.step(0.002);
        assert!(c.arm.is_moving());
        assert_ne!(c.out_int(0), 2, "done only after the motion");
        run(&mut c, 2.0);
        assert_eq!(c.out_int(0), 2);
        assert_eq!(c.arm.q(), q);
        c.write_input("input_int_register_0", &Value::I32(0));
        c.step(0.002);
        assert_eq!(c.out_int(0), 1);
    }

    #[test]
    fn protective_stop_unlock_waits_five_seconds() {
        let mut c = Controller::new();
        c.load_script("def rtde_control():\nend\n");
        run(&mut c, 0.2);
        c.protective_stop();
        assert_eq!(c.runtime_state(), runtime::STOPPED);
        run(&mut c, 1.0);
        assert!(c.unlock_protective_stop().is_err());
        run(&mut c, 4.1);
        assert!(c.unlock_protective_stop().is_ok());
        assert_eq!(c.safety_mode(), SafetyMode::Normal);
    }

    #[test]
    fn shelfbot_watchdog_stops_the_program() {
        let mut c = Controller::new();
        c.load_script(crate::drivers::native::SHELFBOT_CONTROL_SCRIPT);
        run(&mut c, 0.15);
        assert_eq!(c.runtime_state(), runtime::PLAYING);
        for _ in 0..10 {
            c.write_input("input_int_register_26", &Value::I32(1));
            run(&mut c, 0.1);
        }
        assert_eq!(c.runtime_state(), runtime::PLAYING);
        run(&mut c, 0.3);
        assert_eq!(c.runtime_state(), runtime::STOPPED);
    }
}
