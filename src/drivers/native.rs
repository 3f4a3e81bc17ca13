//! The native tokio RTDE client, in the spirit of ur_rtde's API: [`RtdeReceive`],
//! [`RtdeControl`] (uploads shelfbot's own control program and drives it through registers),
//! [`RtdeIo`], the [`super::dashboard::Dashboard`], and [`RtdeRobot`], which implements
//! [`Robot`] on top of them.
//!
//! Every call has an explicit timeout. Each interface owns a background task that reads the
//! data stream and, when the connection drops, reconnects with doubling backoff (50 ms to
//! 1 s) and sets the same recipes up again. [`RtdeControl`] keeps the program's RTDE
//! watchdog fed (a heartbeat register at 20 Hz) and re-uploads the program when it is not
//! running; [`RtdeRobot::recover`] unlocks a protective stop through the dashboard first.

use super::dashboard::Dashboard;
use super::mock_ur::controller::{runtime, shelfbot_cmd, shelfbot_regs as regs, shelfbot_status};
use super::net::{connect, timed, Backoff};
use super::rtde::client::{InputRecipe, OutputRecipe, RtdeConnection};
use super::rtde::connection::PackageWriter;
use super::rtde::package::{data_fields, Reply};
use super::rtde::value::{decode_values_into, Value};
use super::sim::BaseSim;
use super::{
    BasePose, Error, GripperCommand, GripperState, Joints, Robot, RobotMode, RobotState, SafetyMode,
};
use crate::kinematics::UR5E_JOINT_LIMITS;
use std::collections::HashMap;
use std::future::Future;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::net::tcp::OwnedWriteHalf;
use tokio::sync::watch;

/// shelfbot's URScript control program, uploaded by [`RtdeControl`].
pub const SHELFBOT_CONTROL_SCRIPT: &str = include_str!("shelfbot_control.script");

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

#[derive(Debug)]
struct Writer {
    w: PackageWriter<OwnedWriteHalf>,
    inputs: Vec<InputRecipe>,
}

#[derive(Debug)]
struct Link {
    cfg: RtdeConfig,
    outputs: Vec<String>,
    inputs: Vec<Vec<String>>,
    latest: Mutex<Received>,
    updates: watch::Sender<u64>,
    connected: AtomicBool,
    reconnects: AtomicU64,
    writer: tokio::sync::Mutex<Option<Writer>>,
    stop: watch::Sender<bool>,
}

async fn open(
    link: &Link,
) -> Result<
    (
        OutputRecipe,
        super::rtde::connection::PackageReader<tokio::net::tcp::OwnedReadHalf>,
        Writer,
    ),
    Error,
> {
    let cfg = &link.cfg;
    let mut c = RtdeConnection::connect(&cfg.addr(cfg.rtde_port), cfg.timeout).await?;
    let names: Vec<&str> = link.outputs.iter().map(String::as_str).collect();
    let out = c.setup_outputs(cfg.frequency, &names).await?;
    let mut inputs = Vec::new();
    for r in &link.inputs {
        let names: Vec<&str> = r.iter().map(String::as_str).collect();
        inputs.push(c.setup_inputs(&names).await?);
    }
    c.start().await?;
    let (reader, w) = c.split();
    Ok((out, reader, Writer { w, inputs }))
}

impl Link {
    async fn start(
        cfg: &RtdeConfig,
        outputs: &[&str],
        inputs: &[&[&str]],
    ) -> Result<Arc<Link>, Error> {
        let (updates, _) = watch::channel(0);
        let (stop, _) = watch::channel(false);
        let link = Arc::new(Link {
            cfg: cfg.clone(),
            outputs: outputs.iter().map(|s| s.to_string()).collect(),
            inputs: inputs
                .iter()
                .map(|r| r.iter().map(|s| s.to_string()).collect())
                .collect(),
            latest: Mutex::new(Received::default()),
            updates,
            connected: AtomicBool::new(false),
            reconnects: AtomicU64::new(0),
            writer: tokio::sync::Mutex::new(None),
            stop,
        });
        let (recipe, reader, writer) = open(&link).await?;
        *link.writer.lock().await = Some(writer);
        link.connected.store(true, Ordering::SeqCst);
        tokio::spawn(reader_task(link.clone(), recipe, reader));
        // Wait for the first package.
        link.wait_update(cfg.timeout).await?;
        Ok(link)
    }

    fn latest(&self) -> Received {
        self.latest
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    async fn wait_update(&self, timeout: Duration) -> Result<Received, Error> {
        let mut rx = self.updates.subscribe();
        rx.borrow_and_update();
        match tokio::time::timeout(timeout, rx.changed()).await {
            Ok(Ok(())) => Ok(self.latest()),
            Ok(Err(_)) => Err(Error::Disconnected {
                reason: "rtde stream ended".into(),
            }),
            Err(_) => Err(Error::Timeout {
                operation: "rtde data package".into(),
                after: timeout,
            }),
        }
    }

    /// Waits until `pred` holds for the latest package.
    async fn wait_for(
        &self,
        what: &str,
        timeout: Duration,
        mut pred: impl FnMut(&Received) -> bool,
    ) -> Result<Received, Error> {
        let deadline = tokio::time::Instant::now() + timeout;
        let mut rx = self.updates.subscribe();
        loop {
            let r = self.latest();
            if pred(&r) {
                return Ok(r);
            }
            match tokio::time::timeout_at(deadline, rx.changed()).await {
                Ok(Ok(())) => {}
                Ok(Err(_)) => {
                    return Err(Error::Disconnected {
                        reason: "rtde stream ended".into(),
                    })
                }
                Err(_) => {
                    return Err(Error::Timeout {
                        operation: what.to_string(),
                        after: timeout,
                    })
                }
            }
        }
    }

    async fn send(&self, recipe: usize, values: &[Value]) -> Result<(), Error> {
        let t = self.cfg.timeout;
        let mut g = tokio::time::timeout(t, self.writer.lock())
            .await
            .map_err(|_| Error::Timeout {
                operation: "rtde writer".into(),
                after: t,
            })?;
        let w = g.as_mut().ok_or_else(|| Error::Disconnected {
            reason: "rtde connection down (reconnecting)".into(),
        })?;
        let r = w.inputs.get(recipe).ok_or(Error::InvalidArgument {
            name: "recipe",
            value: recipe as f64,
        })?;
        let pkg = r.package(values)?;
        match tokio::time::timeout(t, w.w.write_bytes(&pkg)).await {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => {
                *g = None;
                Err(Error::Disconnected {
                    reason: format!("rtde write: {e}"),
                })
            }
            Err(_) => Err(Error::Timeout {
                operation: "rtde write".into(),
                after: t,
            }),
        }
    }
}

async fn reader_task(
    link: Arc<Link>,
    mut recipe: OutputRecipe,
    mut reader: super::rtde::connection::PackageReader<tokio::net::tcp::OwnedReadHalf>,
) {
    let mut stop = link.stop.subscribe();
    let mut values = Vec::with_capacity(recipe.types.len());
    loop {
        // Read until the stream fails.
        let why = loop {
            // The data path borrows the package from the read buffer and decodes into
            // `values`: no allocation per package once the map holds every name.
            let pkg = tokio::select! {
                p = reader.read_package_ref() => p,
                _ = stop.changed() => return,
            };
            let bytes = match pkg {
                Ok(Some(b)) => b,
                Ok(None) => break "controller closed the connection".to_string(),
                Err(e) => break e.to_string(),
            };
            match data_fields(bytes) {
                Ok(Some((id, fields))) if id == recipe.id => {
                    match decode_values_into(&recipe.types, fields, &mut values) {
                        Ok(()) => {
                            let mut l = link.latest.lock().unwrap_or_else(|e| e.into_inner());
                            for (n, &v) in recipe.names.iter().zip(&values) {
                                if n == "timestamp" {
                                    l.timestamp = v.as_f64().unwrap_or(0.0);
                                }
                                match l.values.get_mut(n.as_str()) {
                                    Some(slot) => *slot = v,
                                    None => {
                                        l.values.insert(n.clone(), v);
                                    }
                                }
                            }
                            l.packages += 1;
                            drop(l);
                            link.updates.send_modify(|n| *n += 1);
                        }
                        Err(e) => tracing::trace!(cause = %e, "rtde: data package skipped"),
                    }
                }
                Ok(Some((id, _))) => tracing::trace!(id, "rtde: data package of another recipe"),
                Ok(None) => match Reply::decode(bytes) {
                    Ok(Reply::TextMessage(m)) => {
                        tracing::info!(source = %m.source, "rtde: controller says: {}", m.message)
                    }
                    Ok(other) => {
                        tracing::trace!(?other, "rtde: unexpected package in the data stream")
                    }
                    Err(e) => break e.to_string(),
                },
                Err(e) => break e.to_string(),
            }
        };
        link.connected.store(false, Ordering::SeqCst);
        *link.writer.lock().await = None;
        tracing::warn!(cause = %why, "rtde: connection lost");
        if !link.cfg.reconnect {
            return;
        }
        let mut backoff = Backoff::new(Duration::from_millis(50), Duration::from_secs(1));
        loop {
            tokio::select! {
                _ = tokio::time::sleep(backoff.next_delay()) => {}
                _ = stop.changed() => return,
            }
            match open(&link).await {
                Ok((r, rd, w)) => {
                    recipe = r;
                    reader = rd;
                    *link.writer.lock().await = Some(w);
                    link.connected.store(true, Ordering::SeqCst);
                    link.reconnects.fetch_add(1, Ordering::SeqCst);
                    tracing::info!("rtde: reconnected");
                    break;
                }
                Err(e) => {
                    tracing::debug!(cause = %e, "rtde: reconnect failed");
                }
            }
        }
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        let _ = self.stop.send(true);
    }
}

/// A handle whose drop stops the background task.
#[derive(Debug)]
struct LinkHandle(Arc<Link>);

impl Drop for LinkHandle {
    fn drop(&mut self) {
        let _ = self.0.stop.send(true);
    }
}

/// The receive interface: subscribes to output variables.
#[derive(Debug)]
pub struct RtdeReceive {
    link: LinkHandle,
}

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

/// The I/O interface: standard and tool digital outputs, the speed slider.
#[derive(Debug)]
pub struct RtdeIo {
    link: LinkHandle,
}

impl RtdeIo {
    /// Connects (input recipes: standard digital out, tool digital out, speed slider).
    pub async fn connect(cfg: &RtdeConfig) -> Result<Self, Error> {
        let link = Link::start(
            cfg,
            &[
                "timestamp",
                "actual_digital_output_bits",
                "target_speed_fraction",
            ],
            &[
                &["standard_digital_output_mask", "standard_digital_output"],
                &["tool_digital_output_mask", "tool_digital_output"],
                &["speed_slider_mask", "speed_slider_fraction"],
            ],
        )
        .await?;
        Ok(Self {
            link: LinkHandle(link),
        })
    }

    async fn set_bit(&self, recipe: usize, bit: &str, pin: u8, high: bool) -> Result<(), Error> {
        if pin > 7 {
            return Err(Error::InvalidArgument {
                name: "pin",
                value: f64::from(pin),
            });
        }
        let mask = 1u8 << pin;
        self.link
            .0
            .send(
                recipe,
                &[Value::U8(mask), Value::U8(if high { mask } else { 0 })],
            )
            .await?;
        let shift = if bit == "tool" {
            16 + u32::from(pin)
        } else {
            u32::from(pin)
        };
        let t = self.link.0.cfg.timeout;
        self.link
            .0
            .wait_for("digital output", t, |r| {
                r.int("actual_digital_output_bits")
                    .is_some_and(|b| (b >> shift) & 1 == i64::from(high))
            })
            .await
            .map(drop)
    }

    /// Sets standard digital output `pin` (0-7) and waits until the controller reports it.
    pub async fn set_standard_digital_out(&self, pin: u8, high: bool) -> Result<(), Error> {
        self.set_bit(0, "std", pin, high).await
    }

    /// Sets tool digital output `pin` (0-1).
    pub async fn set_tool_digital_out(&self, pin: u8, high: bool) -> Result<(), Error> {
        if pin > 1 {
            return Err(Error::InvalidArgument {
                name: "pin",
                value: f64::from(pin),
            });
        }
        self.set_bit(1, "tool", pin, high).await
    }

    /// Sets the speed slider (0..1).
    pub async fn set_speed_slider(&self, fraction: f64) -> Result<(), Error> {
        if !(0.0..=1.0).contains(&fraction) {
            return Err(Error::InvalidArgument {
                name: "fraction",
                value: fraction,
            });
        }
        self.link
            .0
            .send(2, &[Value::U32(1), Value::Double(fraction)])
            .await?;
        let t = self.link.0.cfg.timeout;
        self.link
            .0
            .wait_for("speed slider", t, |r| {
                r.double("target_speed_fraction")
                    .is_some_and(|f| (f - fraction).abs() < 1e-9)
            })
            .await
            .map(drop)
    }
}

const CONTROL_OUTPUTS: &[&str] = &[
    "timestamp",
    "actual_q",
    "actual_qd",
    "actual_TCP_pose",
    "robot_mode",
    "safety_mode",
    "runtime_state",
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
    link: Arc<Link>,
    _handle: Arc<LinkHandle>,
}

fn reg_out(n: usize) -> String {
    format!("output_int_register_{n}")
}

impl RtdeControl {
    /// Connects, starts the heartbeat and makes sure the control program runs (uploading it
    /// when needed).
    pub async fn connect(cfg: &RtdeConfig) -> Result<Self, Error> {
        let link = Link::start(cfg, CONTROL_OUTPUTS, &[CONTROL_INPUTS, HEARTBEAT_INPUTS]).await?;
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

    /// Starts a joint move (limits checked here first).
    pub async fn move_j(&self, q: &Joints, speed: f64, accel: f64) -> Result<(), Error> {
        check_motion_args(speed, accel)?;
        for (joint, (&position, &limit)) in q.iter().zip(UR5E_JOINT_LIMITS.iter()).enumerate() {
            if !position.is_finite() {
                return Err(Error::InvalidArgument {
                    name: "joint position",
                    value: position,
                });
            }
            if position.abs() > limit {
                return Err(Error::OutOfLimit {
                    joint,
                    position,
                    limit,
                });
            }
        }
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
        if let Some(v) = pose.iter().find(|v| !v.is_finite()) {
            return Err(Error::InvalidArgument {
                name: "pose",
                value: *v,
            });
        }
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

fn check_motion_args(speed: f64, accel: f64) -> Result<(), Error> {
    if !(speed.is_finite() && speed > 0.0) {
        return Err(Error::InvalidArgument {
            name: "speed",
            value: speed,
        });
    }
    if !(accel.is_finite() && accel > 0.0) {
        return Err(Error::InvalidArgument {
            name: "accel",
            value: accel,
        });
    }
    Ok(())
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
        let r = block(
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
        );
        r
    }
}
