//! # robot: [`RtdeRobot`], the [`Robot`] over the native interfaces
//!
//! Owns [`RtdeRobot`]: [`RtdeControl`] for motion, the dashboard client for recovery from a
//! protective stop, and a dead-reckoned mobile base. Joint limits are checked by the
//! `drivers::limits::Limited` decorator around it, not here.
//!
//! May depend on: the native interfaces, the drivers' dashboard client, `sim` (the base) and
//! state types.

use super::control::RtdeControl;
use super::RtdeConfig;
use crate::drivers::dashboard::Dashboard;
use crate::drivers::sim::BaseSim;
use crate::drivers::{
    BasePose, Error, GripperCommand, GripperState, Joints, Robot, RobotMode, RobotState, SafetyMode,
};
use std::future::Future;
use std::time::{Duration, Instant};

/// A [`Robot`] over RTDE: [`RtdeControl`] for motion, the dashboard for recovery. Owns a small
/// tokio runtime, so its blocking methods may be called from any thread (also from inside
/// another runtime's blocking section). The UR has no mobile base: the base pose is
/// dead-reckoned along the commanded waypoints (wall-clock time) until a base driver exists.
#[derive(Debug)]
pub struct RtdeRobot {
    name: String,
    cfg: RtdeConfig,
    rt: tokio::runtime::Runtime,
    control: RtdeControl,
    base: BaseSim,
    base_clock: Instant,
}

impl RtdeRobot {
    /// Connects to the controller at `cfg.host`.
    pub fn connect(cfg: RtdeConfig) -> Result<Self, Error> {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .thread_name("rtde-robot")
            .build()?;
        let c2 = cfg.clone();
        let control = block(
            &rt,
            async move { RtdeControl::connect(&c2).await },
            cfg.timeout * 5,
        )?;
        Ok(Self {
            name: format!("rtde://{}", cfg.host),
            cfg,
            rt,
            control,
            base: BaseSim::default(),
            base_clock: Instant::now(),
        })
    }

    /// Sets the dead-reckoned base pose (where the mobile base starts).
    pub fn set_base(&mut self, pose: BasePose) {
        self.advance_base();
        self.base.set_pose(pose);
    }

    /// The control interface.
    pub fn control(&self) -> &RtdeControl {
        &self.control
    }

    fn run<T: Send + 'static>(
        &self,
        f: impl Future<Output = Result<T, Error>> + Send + 'static,
    ) -> Result<T, Error> {
        block(&self.rt, f, self.cfg.timeout * 4)
    }

    fn advance_base(&mut self) {
        let now = Instant::now();
        let dt = (now - self.base_clock).as_secs_f64();
        self.base_clock = now;
        self.base.step(dt);
    }
}

/// Runs `f` on `rt` and waits for it on a std channel (works from any thread).
fn block<T: Send + 'static>(
    rt: &tokio::runtime::Runtime,
    f: impl Future<Output = Result<T, Error>> + Send + 'static,
    limit: Duration,
) -> Result<T, Error> {
    let (tx, rx) = std::sync::mpsc::channel();
    rt.spawn(async move {
        let _ = tx.send(f.await);
    });
    rx.recv_timeout(limit).map_err(|_| Error::Timeout {
        operation: "rtde call".into(),
        after: limit,
    })?
}

impl Robot for RtdeRobot {
    fn name(&self) -> &str {
        &self.name
    }

    fn state(&mut self) -> Result<RobotState, Error> {
        self.advance_base();
        if !self.control.is_connected() {
            return Err(Error::Disconnected {
                reason: "rtde connection down (reconnecting)".into(),
            });
        }
        let r = self.control.latest();
        let closed = r
            .double("output_double_register_24")
            .is_some_and(|w| w < 0.04);
        Ok(RobotState {
            time: r.timestamp,
            q: r.vec6("actual_q").unwrap_or_default(),
            qd: r.vec6("actual_qd").unwrap_or_default(),
            tcp_pose: r.vec6("actual_TCP_pose").unwrap_or_default(),
            base: self.base.pose(),
            gripper: GripperState {
                width: r.double("output_double_register_24").unwrap_or(0.085),
                object_detected: r.int("output_int_register_27") == Some(1) && closed,
                holding: None,
            },
            moving: self.control.moving() || self.base.is_moving(),
            robot_mode: RobotMode::from_i32(r.int("robot_mode").unwrap_or(-1) as i32),
            safety_mode: SafetyMode::from_i32(r.int("safety_mode").unwrap_or(0) as i32),
        })
    }

    fn move_j(&mut self, target: &Joints, speed: f64, accel: f64) -> Result<(), Error> {
        let (c, q) = (self.control.clone(), *target);
        self.run(async move { c.move_j(&q, speed, accel).await })
    }

    fn move_l(&mut self, pose: &[f64; 6], speed: f64, accel: f64) -> Result<(), Error> {
        let (c, p) = (self.control.clone(), *pose);
        self.run(async move { c.move_l(&p, speed, accel).await })
    }

    fn stop_j(&mut self, decel: f64) -> Result<(), Error> {
        let c = self.control.clone();
        self.run(async move { c.stop_j(decel).await })
    }

    fn gripper(&mut self, cmd: GripperCommand) -> Result<(), Error> {
        let c = self.control.clone();
        let close = matches!(cmd, GripperCommand::Close { .. });
        self.run(async move { c.gripper(close).await })
    }

    fn move_base(&mut self, waypoints: &[BasePose], speed: f64) -> Result<(), Error> {
        self.advance_base();
        self.base.start(waypoints, speed)
    }

    fn wait(&mut self, dt: Duration) -> Result<(), Error> {
        std::thread::sleep(dt);
        Ok(())
    }

    fn recover(&mut self) -> Result<(), Error> {
        let c = self.control.clone();
        let cfg = self.cfg.clone();

        block(
            &self.rt,
            async move {
                let mut d = Dashboard::connect(&cfg.addr(cfg.dashboard_port), cfg.timeout).await?;
                // A controller refuses the unlock within 5 s of the stop: retry for up to 8 s.
                let deadline = tokio::time::Instant::now() + Duration::from_secs(8);
                loop {
                    match d.unlock_protective_stop().await {
                        Ok(()) => break,
                        Err(Error::Rejected { .. }) if tokio::time::Instant::now() < deadline => {
                            tokio::time::sleep(Duration::from_millis(250)).await;
                        }
                        Err(e) => return Err(e),
                    }
                }
                let _ = d.close_safety_popup().await;
                // Wait for the safety mode to come back, then re-upload the program.
                c.link
                    .wait_for("safety mode normal", cfg.timeout, |r| {
                        r.int("safety_mode") == Some(i64::from(SafetyMode::Normal.as_i32()))
                    })
                    .await?;
                c.ensure_program().await
            },
            Duration::from_secs(20),
        )
    }
}
