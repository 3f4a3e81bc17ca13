//! # control: the control interface (ur_rtde's `RTDEControlInterface`)
//!
//! Owns [`RtdeControl`], which uploads shelfbot's own control program
//! ([`super::SHELFBOT_CONTROL_SCRIPT`]) and drives it through registers: one command at a time,
//! acknowledged by sequence number, with a heartbeat register at 20 Hz that keeps the
//! program's RTDE watchdog fed. The program is re-uploaded when it is not running. Joint
//! limits are not checked here (see `drivers::limits`); the controller refuses targets
//! outside its own.
//!
//! May depend on: the native [`link`](super::link) and [`program`](super::program), the
//! drivers' `net`, `limits`, RTDE values and variables, and state types.

use super::link::{Link, LinkHandle};
use super::program::{
    shelfbot_cmd, shelfbot_regs as regs, shelfbot_status, SHELFBOT_CONTROL_SCRIPT,
};
use super::receive::STATE_VARIABLES;
use super::{Received, RtdeConfig};
use crate::drivers::limits::{check_finite, check_motion_args};
use crate::drivers::net::{connect, timed};
use crate::drivers::rtde::value::Value;
use crate::drivers::rtde::vars::runtime;
use crate::drivers::{Error, Joints, RobotMode, SafetyMode};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;

/// The program's output registers, subscribed after [`STATE_VARIABLES`].
const CONTROL_REGISTERS: &[&str] = &[
    "output_int_register_24",
    "output_int_register_25",
    "output_int_register_26",
    "output_int_register_27",
    "output_double_register_24",
];

const CONTROL_INPUTS: &[&str] = &[
    "input_int_register_24",
    "input_int_register_25",
    "input_double_register_24",
    "input_double_register_25",
    "input_double_register_26",
    "input_double_register_27",
    "input_double_register_28",
    "input_double_register_29",
    "input_double_register_30",
    "input_double_register_31",
];

const HEARTBEAT_INPUTS: &[&str] = &["input_int_register_26"];

/// Heartbeat period (the program's watchdog wants >= 5 Hz).
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(50);

/// The control interface: drives shelfbot's control program through registers.
#[derive(Debug, Clone)]
pub struct RtdeControl {
    pub(super) link: Arc<Link>,
    _handle: Arc<LinkHandle>,
}

fn reg_out(n: usize) -> String {
    format!("output_int_register_{n}")
}

impl RtdeControl {
    /// Connects, starts the heartbeat and makes sure the control program runs (uploading it
    /// when needed).
    pub async fn connect(cfg: &RtdeConfig) -> Result<Self, Error> {
        let outputs: Vec<&str> = STATE_VARIABLES
            .iter()
            .chain(CONTROL_REGISTERS)
            .copied()
            .collect();
        let link = Link::start(cfg, &outputs, &[CONTROL_INPUTS, HEARTBEAT_INPUTS]).await?;
        let c = Self {
            link: link.clone(),
            _handle: Arc::new(LinkHandle(link.clone())),
        };
        tokio::spawn(heartbeat_task(Arc::downgrade(&link), link.stop.subscribe()));
        c.ensure_program().await?;
        Ok(c)
    }

    /// The latest package.
    pub fn latest(&self) -> Received {
        self.link.latest()
    }

    /// Whether the stream is up.
    pub fn is_connected(&self) -> bool {
        self.link.connected.load(Ordering::SeqCst)
    }

    /// How many times it reconnected.
    pub fn reconnects(&self) -> u64 {
        self.link.reconnects.load(Ordering::SeqCst)
    }

    /// Whether the control program runs (`runtime_state == PLAYING`).
    pub fn program_running(&self) -> bool {
        self.latest().int("runtime_state") == Some(i64::from(runtime::PLAYING))
    }

    /// Uploads the control program to the script port.
    pub async fn upload_program(&self) -> Result<(), Error> {
        use tokio::io::AsyncWriteExt;
        let cfg = &self.link.cfg;
        let addr = cfg.addr(cfg.script_port);
        let t = cfg.timeout;
        timed("script upload", t, async {
            let mut s = connect("script port", &addr, t).await?;
            s.write_all(SHELFBOT_CONTROL_SCRIPT.as_bytes()).await?;
            s.shutdown().await?;
            Ok::<(), Error>(())
        })
        .await?;
        tracing::info!(%addr, "rtde: control program uploaded");
        Ok(())
    }

    /// Uploads the program if it is not running and waits (5 s) until it plays.
    pub async fn ensure_program(&self) -> Result<(), Error> {
        if self.program_running() {
            return Ok(());
        }
        let r = self.latest();
        if r.int("safety_mode") == Some(i64::from(SafetyMode::ProtectiveStop.as_i32())) {
            return Err(Error::ProtectiveStop);
        }
        if r.int("robot_mode") != Some(i64::from(RobotMode::Running.as_i32())) {
            return Err(Error::NotReady {
                reason: format!(
                    "robot mode {:?}",
                    r.int("robot_mode").map(|m| RobotMode::from_i32(m as i32))
                ),
            });
        }
        self.upload_program().await?;
        let t = Duration::from_secs(5);
        self.link
            .wait_for("control program to start", t, |r| {
                r.int("runtime_state") == Some(i64::from(runtime::PLAYING))
            })
            .await?;
        Ok(())
    }

    async fn command(&self, cmd: i32, args: [f64; 8]) -> Result<Received, Error> {
        if !self.is_connected() {
            return Err(Error::Disconnected {
                reason: "rtde connection down (reconnecting)".into(),
            });
        }
        let r = self.latest();
        if r.int("safety_mode") == Some(i64::from(SafetyMode::ProtectiveStop.as_i32())) {
            return Err(Error::ProtectiveStop);
        }
        self.ensure_program().await?;
        let ack = self.latest().int(&reg_out(regs::ACK)).unwrap_or(0) as i32;
        let seq = ack.wrapping_add(1);
        let mut values = vec![Value::I32(cmd), Value::I32(seq)];
        values.extend(args.iter().map(|&a| Value::Double(a)));
        self.link.send(0, &values).await?;
        let t = self.link.cfg.timeout;
        let r = self
            .link
            .wait_for("command acknowledgement", t, |r| {
                r.int(&reg_out(regs::ACK)) == Some(i64::from(seq))
                    || r.int("runtime_state") != Some(i64::from(runtime::PLAYING))
                    || r.int("safety_mode") == Some(i64::from(SafetyMode::ProtectiveStop.as_i32()))
            })
            .await?;
        if r.int("safety_mode") == Some(i64::from(SafetyMode::ProtectiveStop.as_i32())) {
            return Err(Error::ProtectiveStop);
        }
        if r.int(&reg_out(regs::ACK)) != Some(i64::from(seq)) {
            return Err(Error::NotReady {
                reason: "control program stopped".into(),
            });
        }
        if r.int(&reg_out(regs::STATUS)) == Some(i64::from(shelfbot_status::ERROR)) {
            let code = r.int(&reg_out(regs::ERROR)).unwrap_or(0);
            return Err(match code {
                2 => Error::Unreachable {
                    pose: [args[0], args[1], args[2], args[3], args[4], args[5]],
                },
                _ => Error::Rejected {
                    command: format!("command {cmd}"),
                    reply: format!("error code {code}"),
                },
            });
        }
        Ok(r)
    }

    /// Starts a joint move. The joints are not checked against limits here (wrap the robot in
    /// `drivers::limits::Limited`); a target outside the controller's limits is refused by
    /// the controller ([`Error::Rejected`] with error code 1).
    pub async fn move_j(&self, q: &Joints, speed: f64, accel: f64) -> Result<(), Error> {
        check_motion_args(speed, accel)?;
        check_finite("joint position", q)?;
        self.command(
            shelfbot_cmd::MOVEJ,
            [q[0], q[1], q[2], q[3], q[4], q[5], speed, accel],
        )
        .await
        .map(drop)
    }

    /// Starts a linear move.
    pub async fn move_l(&self, pose: &[f64; 6], speed: f64, accel: f64) -> Result<(), Error> {
        check_motion_args(speed, accel)?;
        check_finite("pose", pose)?;
        let p = pose;
        self.command(
            shelfbot_cmd::MOVEL,
            [p[0], p[1], p[2], p[3], p[4], p[5], speed, accel],
        )
        .await
        .map(drop)
    }

    /// Decelerates to a stop.
    pub async fn stop_j(&self, decel: f64) -> Result<(), Error> {
        check_motion_args(1.0, decel)?;
        self.command(
            shelfbot_cmd::STOPJ,
            [decel, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await
        .map(drop)
    }

    /// Opens or closes the gripper (tool digital output 0).
    pub async fn gripper(&self, close: bool) -> Result<(), Error> {
        let cmd = if close {
            shelfbot_cmd::GRIP_CLOSE
        } else {
            shelfbot_cmd::GRIP_OPEN
        };
        self.command(cmd, [0.0; 8]).await.map(drop)
    }

    /// Whether the last motion is still under way.
    pub fn moving(&self) -> bool {
        let r = self.latest();
        let playing = r.int("runtime_state") == Some(i64::from(runtime::PLAYING));
        let busy =
            playing && r.int(&reg_out(regs::STATUS)) == Some(i64::from(shelfbot_status::BUSY));
        let qd = r.vec6("actual_qd").unwrap_or([0.0; 6]);
        busy || qd.iter().any(|v| v.abs() > 1e-4)
    }

    /// Waits until the motion is done (or a protective stop, or the program stops).
    pub async fn wait_settled(&self, timeout: Duration) -> Result<Received, Error> {
        let r = self
            .link
            .wait_for("motion to settle", timeout, |r| {
                let busy = r.int(&reg_out(regs::STATUS)) == Some(i64::from(shelfbot_status::BUSY));
                let qd = r.vec6("actual_qd").unwrap_or([0.0; 6]);
                let stopped = r.int("runtime_state") != Some(i64::from(runtime::PLAYING));
                stopped || (!busy && qd.iter().all(|v| v.abs() <= 1e-4))
            })
            .await?;
        if r.int("safety_mode") == Some(i64::from(SafetyMode::ProtectiveStop.as_i32())) {
            return Err(Error::ProtectiveStop);
        }
        Ok(r)
    }

    /// Ends the control program.
    pub async fn stop_program(&self) -> Result<(), Error> {
        let seq = (self.latest().int(&reg_out(regs::ACK)).unwrap_or(0) as i32).wrapping_add(1);
        let mut values = vec![Value::I32(shelfbot_cmd::STOP_PROGRAM), Value::I32(seq)];
        values.extend([Value::Double(0.0); 8]);
        self.link.send(0, &values).await?;
        let t = self.link.cfg.timeout;
        self.link
            .wait_for("program to stop", t, |r| {
                r.int("runtime_state") != Some(i64::from(runtime::PLAYING))
            })
            .await
            .map(drop)
    }
}

async fn heartbeat_task(link: std::sync::Weak<Link>, mut stop: watch::Receiver<bool>) {
    let mut n: i32 = 0;
    let mut tick = tokio::time::interval(HEARTBEAT_PERIOD);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            _ = stop.changed() => return,
        }
        let Some(l) = link.upgrade() else { return };
        n = n.wrapping_add(1);
        if let Err(e) = l.send(1, &[Value::I32(n)]).await {
            tracing::trace!(cause = %e, "rtde: heartbeat not sent");
        }
    }
}
