//! # mock: the in-process kinematic simulator
//!
//! Owns [`MockRobot`], a mobile UR5e with a gripper and a world of named items: it implements
//! [`Robot`] and the [`ItemWorld`] the skills ask about items, and it is where the faults of a
//! run are applied ([`Fault`], all of them: the robot's and the world's).
//!
//! Simulated time advances only in [`Robot::wait`], in fixed 2 ms steps, so runs are
//! deterministic. Every command is recorded ([`MockRobot::commands`]). [`MockRobot::instant`]
//! builds one whose motions complete at once, for behaviour-tree and execution tests.
//!
//! May depend on: drivers (the `Robot` trait, [`super::sim`], [`super::faults`],
//! [`super::items`]), kinematics, math (pose conversion).
//!
//! ```
//! use shelfbot::drivers::{mock::MockRobot, Robot, GripperCommand, wait_until_settled};
//! use std::time::Duration;
//! let mut robot = MockRobot::new();
//! let tcp = robot.tcp_world();
//! robot.add_item("soap", [tcp[0], tcp[1], tcp[2]], [0.05, 0.05, 0.1]);
//! robot.gripper(GripperCommand::Close { force: 20.0 }).unwrap();
//! assert_eq!(robot.state().unwrap().gripper.holding.as_deref(), Some("soap"));
//! let mut q = robot.state().unwrap().q;
//! q[0] += 0.5;
//! robot.move_j(&q, 1.0, 2.0).unwrap();
//! wait_until_settled(&mut robot, Duration::from_secs(5), Duration::from_millis(10)).unwrap();
//! let soap = robot.item_position("soap").unwrap();
//! let tcp = robot.tcp_world();
//! assert!((soap[0] - tcp[0]).abs() < 1e-9 && (soap[1] - tcp[1]).abs() < 1e-9);
//! ```

pub use super::faults::Fault;
use super::faults::{self, Cell};
use super::items::{ItemWorld, PlacedItem};
use super::sim::{ArmSim, BaseSim};
use super::{
    BasePose, Error, GripperCommand, GripperState, Joints, Robot, RobotMode, RobotState, SafetyMode,
};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use std::time::Duration;

/// The simulation step (s): 500 Hz, a UR e-series control cycle.
pub const STEP: f64 = 0.002;
/// Gripper opening when open (m), a Robotiq 2F-85.
pub const GRIPPER_OPEN_WIDTH: f64 = 0.085;

/// A command the mock received, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// `move_j`.
    MoveJ {
        /// Target.
        target: Joints,
        /// Speed.
        speed: f64,
        /// Acceleration.
        accel: f64,
    },
    /// `move_l`.
    MoveL {
        /// Target pose.
        pose: [f64; 6],
        /// Speed.
        speed: f64,
        /// Acceleration.
        accel: f64,
    },
    /// `stop_j`.
    StopJ {
        /// Deceleration.
        decel: f64,
    },
    /// `gripper`.
    Gripper(GripperCommand),
    /// `move_base`.
    MoveBase {
        /// Waypoints.
        waypoints: Vec<BasePose>,
        /// Speed.
        speed: f64,
    },
    /// `recover`.
    Recover,
}

/// A recorded command with the simulated time it arrived.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// Simulated time (s).
    pub time: f64,
    /// The command.
    pub command: Command,
    /// Whether it was accepted (`Ok`).
    pub accepted: bool,
}

#[derive(Debug, Clone)]
struct Item {
    /// Box centre in the world.
    pos: Vector3<f64>,
    size: [f64; 3],
    /// While held: the centre in the TCP frame.
    in_tcp: Option<Point3<f64>>,
}

/// The in-process kinematic mobile UR5e.
#[derive(Debug, Clone)]
pub struct MockRobot {
    name: String,
    time: f64,
    arm: ArmSim,
    base: BaseSim,
    mount: Isometry3<f64>,
    gripper: GripperState,
    items: BTreeMap<String, Item>,
    instant: bool,
    safety_mode: SafetyMode,
    robot_mode: RobotMode,
    commands: Vec<Recorded>,
    faults: Vec<Fault>,
    motions: usize,
    /// The next gripper close grasps nothing (an armed grasp slip).
    slip_next_close: bool,
    /// (fire time) of a pending protective stop.
    pending_stop: Option<f64>,
    disconnect_calls: usize,
    recover_failures: usize,
}

impl Default for MockRobot {
    fn default() -> Self {
        Self::new()
    }
}

impl MockRobot {
    /// A kinematic mock at the UR5e's usual home (`[0, -pi/2, pi/2, -pi/2, -pi/2, 0]`), the
    /// base at the world origin, the arm mounted 0.5 m above the base origin, gripper open.
    pub fn new() -> Self {
        Self {
            name: "mock".into(),
            time: 0.0,
            arm: ArmSim::default(),
            base: BaseSim::default(),
            mount: Isometry3::translation(0.0, 0.0, 0.5),
            gripper: GripperState {
                width: GRIPPER_OPEN_WIDTH,
                object_detected: false,
                holding: None,
            },
            items: BTreeMap::new(),
            instant: false,
            safety_mode: SafetyMode::Normal,
            robot_mode: RobotMode::Running,
            commands: Vec::new(),
            faults: Vec::new(),
            motions: 0,
            slip_next_close: false,
            pending_stop: None,
            disconnect_calls: 0,
            recover_failures: 0,
        }
    }

    /// A mock whose motions complete at once (time still advances only in `wait`).
    pub fn instant() -> Self {
        Self {
            instant: true,
            ..Self::new()
        }
    }

    /// Sets the arm's mounting on the base (base frame to arm base frame).
    pub fn with_mount(mut self, mount: Isometry3<f64>) -> Self {
        self.mount = mount;
        self
    }

    /// Sets the tool offset from the flange (the TCP).
    pub fn with_tool(mut self, tool: Isometry3<f64>) -> Self {
        self.arm.tool = tool;
        self
    }

    /// Puts the arm at rest at `q` (not recorded, no limit check).
    pub fn set_q(&mut self, q: Joints) {
        self.arm.set_q(q);
        self.update_held();
    }

    /// Puts the base at `pose` (not recorded).
    pub fn set_base(&mut self, pose: BasePose) {
        self.base.set_pose(pose);
        self.update_held();
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Every command received, in order.
    pub fn commands(&self) -> &[Recorded] {
        &self.commands
    }

    /// Forgets the recorded commands.
    pub fn clear_commands(&mut self) {
        self.commands.clear();
    }

    /// Injects `faults`.
    pub fn with_faults(mut self, faults: &[Fault]) -> Self {
        for f in faults {
            self.inject(f.clone());
        }
        self
    }

    /// Injects a fault.
    pub fn inject(&mut self, fault: Fault) {
        match fault {
            Fault::Disconnect { calls } => self.disconnect_calls += calls,
            Fault::RecoverFails { times } => self.recover_failures += times,
            Fault::ProtectiveStopAt { time } if time <= self.time => self.protective_stop(),
            f => self.faults.push(f),
        }
    }

    /// Triggers a protective stop now: the arm and base halt; motion commands fail with
    /// [`Error::ProtectiveStop`] until [`Robot::recover`].
    pub fn protective_stop(&mut self) {
        tracing::debug!(time = self.time, "mock: protective stop");
        self.arm.halt();
        self.base.halt();
        self.pending_stop = None;
        self.safety_mode = SafetyMode::ProtectiveStop;
    }

    /// Adds (or replaces) an item: a box with centre `position` in the world and full extents
    /// `size` (m).
    pub fn add_item(&mut self, name: &str, position: [f64; 3], size: [f64; 3]) {
        self.items.insert(
            name.to_string(),
            Item {
                pos: Vector3::from(position),
                size,
                in_tcp: None,
            },
        );
    }

    /// Removes an item.
    pub fn remove_item(&mut self, name: &str) -> bool {
        if self.gripper.holding.as_deref() == Some(name) {
            self.gripper.holding = None;
            self.gripper.object_detected = false;
        }
        self.items.remove(name).is_some()
    }

    /// An item's centre in the world.
    pub fn item_position(&self, name: &str) -> Option<[f64; 3]> {
        self.items.get(name).map(|i| [i.pos.x, i.pos.y, i.pos.z])
    }

    /// The names of all items.
    pub fn item_names(&self) -> impl Iterator<Item = &str> {
        self.items.keys().map(String::as_str)
    }

    /// The arm's base frame in the world: base pose times mounting.
    pub fn arm_base_world(&self) -> Isometry3<f64> {
        base_iso(&self.base.pose()) * self.mount
    }

    /// The TCP in the world as an isometry.
    pub fn tcp_world_iso(&self) -> Isometry3<f64> {
        self.arm_base_world() * self.arm.tcp()
    }

    /// The TCP (finger point) position in the world.
    pub fn tcp_world(&self) -> [f64; 3] {
        let p = self.tcp_world_iso().translation.vector;
        [p.x, p.y, p.z]
    }

    /// The arm's TCP pose in its own base frame for a world point and orientation: helps tests
    /// aim at items (`world_pose` is `[x, y, z, rx, ry, rz]` in the world).
    pub fn world_to_arm(&self, world_pose: &[f64; 6]) -> [f64; 6] {
        crate::math::pose_to_ur(
            &(self.arm_base_world().inverse() * crate::math::pose_from_ur(world_pose)),
        )
    }

    fn record(&mut self, command: Command, result: &Result<(), Error>) {
        self.commands.push(Recorded {
            time: self.time,
            command,
            accepted: result.is_ok(),
        });
    }

    fn check_link(&mut self) -> Result<(), Error> {
        if self.disconnect_calls > 0 {
            self.disconnect_calls -= 1;
            return Err(Error::Disconnected {
                reason: "mock: injected disconnect".into(),
            });
        }
        Ok(())
    }

    fn check_ready(&mut self) -> Result<(), Error> {
        self.check_link()?;
        if self.safety_mode == SafetyMode::ProtectiveStop {
            return Err(Error::ProtectiveStop);
        }
        Ok(())
    }

    /// Called when a motion command has been accepted: counts it and arms its protective
    /// stop; returns whether it stalls.
    fn motion_started(&mut self) -> bool {
        self.motions += 1;
        let n = self.motions;
        let mut stall = false;
        for f in &self.faults {
            match f {
                Fault::ProtectiveStop { motion, after } if *motion == n => {
                    self.pending_stop = Some(self.time + after.max(0.0));
                }
                Fault::Stall { motion } if *motion == n => stall = true,
                _ => {}
            }
        }
        stall
    }

    /// Whether an instant mock completes the arm motion just started at once.
    fn arm_completes_at_once(&self) -> bool {
        self.instant && self.arm.is_moving() && self.pending_stop.is_none()
    }

    fn start_move_j(&mut self, target: &Joints, speed: f64, accel: f64) -> Result<(), Error> {
        self.check_ready()?;
        self.arm.move_j(target, speed, accel)?;
        if self.motion_started() {
            self.arm.stall();
        } else if self.arm_completes_at_once() {
            self.arm.set_q(*target);
            self.update_held();
        }
        Ok(())
    }

    fn start_move_l(&mut self, pose: &[f64; 6], speed: f64, accel: f64) -> Result<(), Error> {
        self.check_ready()?;
        self.arm.move_l(pose, speed, accel)?;
        if self.motion_started() {
            self.arm.stall();
        } else if self.arm_completes_at_once() {
            // Run the path to its end in one go.
            while self.arm.is_moving() {
                self.arm.step(STEP);
            }
            self.update_held();
        }
        Ok(())
    }

    fn start_move_base(&mut self, waypoints: &[BasePose], speed: f64) -> Result<(), Error> {
        self.check_ready()?;
        self.base.start(waypoints, speed)?;
        if self.motion_started() {
            self.base.stall();
        } else if self.instant && self.pending_stop.is_none() {
            self.base.finish();
            self.update_held();
        }
        Ok(())
    }

    fn do_gripper(&mut self, cmd: GripperCommand) -> Result<(), Error> {
        self.check_ready()?;
        match cmd {
            GripperCommand::Open => {
                if let Some(name) = self.gripper.holding.take() {
                    if let Some(item) = self.items.get_mut(&name) {
                        item.in_tcp = None;
                    }
                    tracing::debug!(item = %name, "mock: released");
                }
                self.gripper.width = GRIPPER_OPEN_WIDTH;
                self.gripper.object_detected = false;
            }
            GripperCommand::Close { force } => {
                if !(force.is_finite() && force >= 0.0) {
                    return Err(Error::InvalidArgument {
                        name: "force",
                        value: force,
                    });
                }
                let slip = std::mem::take(&mut self.slip_next_close);
                if self.gripper.holding.is_none() {
                    self.close_fingers(slip);
                }
            }
        }
        Ok(())
    }

    /// Closes the fingers: on the item between them (unless the grasp `slip`s), else on
    /// nothing.
    fn close_fingers(&mut self, slip: bool) {
        let tcp = self.tcp_world_iso();
        let finger = tcp.translation.vector;
        let hit = self
            .items
            .iter()
            .filter(|(_, it)| {
                (0..3).all(|k| (finger[k] - it.pos[k]).abs() <= it.size[k] / 2.0 + 1e-9)
                    && it.size[0].min(it.size[1]) <= GRIPPER_OPEN_WIDTH
            })
            .map(|(n, it)| (n.clone(), it.size))
            .next();
        match hit {
            Some((name, size)) if !slip => {
                if let Some(item) = self.items.get_mut(&name) {
                    item.in_tcp = Some(tcp.inverse_transform_point(&Point3::from(item.pos)));
                }
                tracing::debug!(item = %name, "mock: grasped");
                self.gripper.width = size[0].min(size[1]);
                self.gripper.object_detected = true;
                self.gripper.holding = Some(name);
            }
            _ => {
                self.gripper.width = 0.0;
                self.gripper.object_detected = false;
            }
        }
    }

    /// Drops the link for the faults due at the present time ([`Fault::DisconnectAt`]).
    fn disconnect_if_due(&mut self) {
        let now = self.time;
        let mut calls = 0;
        self.faults.retain(|f| match f {
            Fault::DisconnectAt { time, calls: c } if now >= *time => {
                calls += c;
                false
            }
            _ => true,
        });
        if calls > 0 {
            tracing::info!(time = now, calls, "fault: connection drop");
            self.disconnect_calls += calls;
        }
    }

    fn update_held(&mut self) {
        let Some(name) = self.gripper.holding.clone() else {
            return;
        };
        let tcp = self.tcp_world_iso();
        if let Some(item) = self.items.get_mut(&name)
            && let Some(p) = item.in_tcp
        {
            item.pos = (tcp * p).coords;
        }
    }

    fn step(&mut self, dt: f64) {
        self.time += dt;
        if let Some(at) = self.pending_stop
            && self.time + 1e-12 >= at
        {
            self.protective_stop();
        }
        let t = self.time;
        if self
            .faults
            .iter()
            .any(|f| matches!(f, Fault::ProtectiveStopAt { time } if *time <= t))
            && self.safety_mode != SafetyMode::ProtectiveStop
        {
            self.faults
                .retain(|f| !matches!(f, Fault::ProtectiveStopAt { time } if *time <= t));
            self.protective_stop();
        }
        if self
            .faults
            .iter()
            .any(|f| matches!(f, Fault::DropAt { time } if *time <= t))
        {
            self.faults
                .retain(|f| !matches!(f, Fault::DropAt { time } if *time <= t));
            if let Some(name) = self.gripper.holding.take() {
                tracing::debug!(item = %name, "mock: injected drop");
                if let Some(item) = self.items.get_mut(&name) {
                    item.in_tcp = None;
                }
                self.gripper.object_detected = false;
                self.gripper.width = 0.0;
            }
        }
        self.arm.step(dt);
        self.step_base(dt);
        self.update_held();
    }

    fn step_base(&mut self, dt: f64) {
        self.base.step(dt);
    }
}

fn base_iso(b: &BasePose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(b.x, b.y, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), b.theta),
    )
}

impl Robot for MockRobot {
    fn name(&self) -> &str {
        &self.name
    }

    fn state(&mut self) -> Result<RobotState, Error> {
        self.check_link()?;
        Ok(RobotState {
            time: self.time,
            q: self.arm.q(),
            qd: self.arm.qd(),
            tcp_pose: self.arm.tcp_pose(),
            base: self.base.pose(),
            gripper: self.gripper.clone(),
            moving: self.arm.is_moving() || self.base.is_moving(),
            robot_mode: self.robot_mode,
            safety_mode: self.safety_mode,
        })
    }

    fn move_j(&mut self, target: &Joints, speed: f64, accel: f64) -> Result<(), Error> {
        let r = self.start_move_j(target, speed, accel);
        self.record(
            Command::MoveJ {
                target: *target,
                speed,
                accel,
            },
            &r,
        );
        r
    }

    fn move_l(&mut self, pose: &[f64; 6], speed: f64, accel: f64) -> Result<(), Error> {
        let r = self.start_move_l(pose, speed, accel);
        self.record(
            Command::MoveL {
                pose: *pose,
                speed,
                accel,
            },
            &r,
        );
        r
    }

    fn stop_j(&mut self, decel: f64) -> Result<(), Error> {
        let r = self.check_link().and_then(|()| {
            self.arm.stop_j(decel)?;
            if self.instant {
                self.arm.halt();
            }
            Ok(())
        });
        self.record(Command::StopJ { decel }, &r);
        r
    }

    fn gripper(&mut self, cmd: GripperCommand) -> Result<(), Error> {
        let r = self.do_gripper(cmd);
        self.record(Command::Gripper(cmd), &r);
        r
    }

    fn move_base(&mut self, waypoints: &[BasePose], speed: f64) -> Result<(), Error> {
        let r = self.start_move_base(waypoints, speed);
        self.record(
            Command::MoveBase {
                waypoints: waypoints.to_vec(),
                speed,
            },
            &r,
        );
        r
    }

    fn wait(&mut self, dt: Duration) -> Result<(), Error> {
        self.disconnect_if_due();
        self.check_link()?;
        let mut left = dt.as_secs_f64();
        while left > 1e-12 {
            let h = left.min(STEP);
            self.step(h);
            left -= h;
        }
        Ok(())
    }

    fn recover(&mut self) -> Result<(), Error> {
        let r = self.check_link().and_then(|()| {
            if self.recover_failures > 0 {
                self.recover_failures -= 1;
                return Err(Error::Rejected {
                    command: "unlock protective stop".into(),
                    reply: "Cannot unlock protective stop until 5s after occurrence. Always inspect cause of protective stop before unlocking".into(),
                });
            }
            self.safety_mode = SafetyMode::Normal;
            Ok(())
        });
        self.record(Command::Recover, &r);
        r
    }

    fn link_retry_delay(&self) -> Duration {
        Duration::ZERO
    }
}

impl ItemWorld for MockRobot {
    fn arm_base_pose(&mut self) -> Result<Isometry3<f64>, Error> {
        Ok(self.arm_base_world())
    }

    fn finger_pose(&mut self) -> Result<Isometry3<f64>, Error> {
        Ok(self.tcp_world_iso())
    }

    fn item_centre(&self, id: &str) -> Option<[f64; 3]> {
        self.item_position(id)
    }

    /// What the gripper reports: over the (simulated) link, so `None` while it is down.
    fn held_item(&mut self) -> Option<String> {
        self.state().ok().and_then(|s| s.gripper.holding)
    }

    /// Not recorded; the held item is grasped where it stands (at the fingers).
    fn set_items(&mut self, items: &[PlacedItem], held: Option<&str>) {
        let names: Vec<String> = self.items.keys().cloned().collect();
        for n in names {
            self.remove_item(&n);
        }
        for it in items {
            self.add_item(&it.id, it.centre, it.size);
        }
        if held.is_some() {
            self.close_fingers(false);
        }
    }

    /// The mock keeps axis-aligned boxes: the item is put back with its new shape.
    fn reshape_item(&mut self, id: &str, size: [f64; 3]) {
        if let Some(p) = self.item_position(id) {
            self.remove_item(id);
            self.add_item(id, p, size);
        }
    }

    fn action_started(&mut self, action: usize) {
        let taken: Vec<String> = faults::taken_at(&self.faults, action)
            .map(String::from)
            .collect();
        for item in taken {
            tracing::info!(item = %item, action, "fault: item taken away");
            self.remove_item(&item);
        }
        let stops: Vec<f64> = self
            .faults
            .iter()
            .filter_map(|f| match f {
                Fault::ProtectiveStopInAction { action: a, after } if *a == action => Some(*after),
                _ => None,
            })
            .collect();
        for after in stops {
            tracing::info!(action, after, "fault: protective stop");
            self.inject(Fault::ProtectiveStopAt {
                time: self.time + after,
            });
        }
    }

    fn grasp_started(&mut self, item: &str, attempt: usize) {
        let slip = self.faults.iter().any(
            |f| matches!(f, Fault::GraspSlip { item: i, attempt: a } if i == item && *a == attempt),
        );
        if slip {
            tracing::info!(item = %item, attempt, "fault: grasp slip");
            self.slip_next_close = true;
        }
    }

    fn cell_blocked(&self, cell: Cell, action: usize) -> bool {
        faults::cell_blocked(&self.faults, cell, action)
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::drivers::wait_until_settled;

    const POLL: Duration = Duration::from_millis(10);

    fn settle(r: &mut MockRobot) -> Result<RobotState, Error> {
        wait_until_settled(r, Duration::from_secs(30), POLL)
    }

    #[test]
    fn move_j_takes_time_and_arrives() {
        let mut r = MockRobot::new();
        let mut q = r.state().unwrap().q;
        q[0] += 1.0;
        r.move_j(&q, 1.0, 2.0).unwrap();
        assert!(r.state().unwrap().moving);
        r.wait(Duration::from_millis(500)).unwrap();
        let mid = r.state().unwrap();
        assert!(
            mid.moving && mid.q[0] > 0.0 && mid.q[0] < 1.0,
            "{:?}",
            mid.q
        );
        let end = settle(&mut r).unwrap();
        assert_eq!(end.q, q);
        // 1 rad at 1 rad/s, 2 rad/s^2: 1.5 s plus the jerk ramps.
        assert!(end.time > 1.5 && end.time < 1.7, "{}", end.time);
        assert!(matches!(r.commands()[0].command, Command::MoveJ { speed, .. } if speed == 1.0));
    }

    #[test]
    fn out_of_limit_is_structured_and_recorded() {
        let mut r = MockRobot::new();
        let err = r
            .move_j(&[0.0, 0.0, 4.0, 0.0, 0.0, 0.0], 1.0, 1.0)
            .unwrap_err();
        match err {
            Error::OutOfLimit {
                joint,
                position,
                limit,
            } => {
                assert_eq!(joint, 2);
                assert_eq!(position, 4.0);
                assert!((limit - std::f64::consts::PI).abs() < 1e-12);
            }
            e => panic!("{e}"),
        }
        assert!(!r.commands()[0].accepted);
    }

    #[test]
    fn instant_mode_completes_at_once() {
        let mut r = MockRobot::instant();
        let q = [0.1, -1.0, 1.0, -1.0, -1.5, 0.0];
        r.move_j(&q, 1.0, 1.0).unwrap();
        let st = r.state().unwrap();
        assert!(!st.moving);
        assert_eq!(st.q, q);
        r.move_base(
            &[BasePose {
                x: 1.0,
                y: 2.0,
                theta: 0.5,
            }],
            0.5,
        )
        .unwrap();
        assert_eq!(
            r.state().unwrap().base,
            BasePose {
                x: 1.0,
                y: 2.0,
                theta: 0.5
            }
        );
    }

    #[test]
    fn base_follows_the_polyline_at_speed() {
        let mut r = MockRobot::new();
        let wps = [
            BasePose {
                x: 1.0,
                y: 0.0,
                theta: 0.0,
            },
            BasePose {
                x: 1.0,
                y: 1.0,
                theta: 0.0,
            },
        ];
        r.move_base(&wps, 0.5).unwrap();
        r.wait(Duration::from_secs(1)).unwrap();
        let b = r.state().unwrap().base;
        assert!((b.x - 0.5).abs() < 1e-9 && b.y.abs() < 1e-9, "{b:?}");
        r.wait(Duration::from_secs(2)).unwrap();
        let b = r.state().unwrap().base;
        assert!(
            (b.x - 1.0).abs() < 1e-9 && (b.y - 0.5).abs() < 1e-9,
            "{b:?}"
        );
        let st = settle(&mut r).unwrap();
        assert_eq!(st.base, wps[1]);
        assert!((st.time - 4.0).abs() < 0.02, "{}", st.time);
    }

    #[test]
    fn grasp_carry_release() {
        let mut r = MockRobot::new();
        let tcp = r.tcp_world();
        r.add_item("far", [5.0, 5.0, 0.0], [0.05, 0.05, 0.1]);
        r.add_item(
            "soap",
            [tcp[0] + 0.01, tcp[1], tcp[2] - 0.02],
            [0.05, 0.05, 0.1],
        );
        r.gripper(GripperCommand::Close { force: 10.0 }).unwrap();
        let g = r.state().unwrap().gripper;
        assert_eq!(g.holding.as_deref(), Some("soap"));
        assert!(g.object_detected && (g.width - 0.05).abs() < 1e-12);
        r.move_base(
            &[BasePose {
                x: 1.0,
                y: 0.0,
                theta: 0.0,
            }],
            1.0,
        )
        .unwrap();
        settle(&mut r).unwrap();
        let p = r.item_position("soap").unwrap();
        assert!(
            (p[0] - (tcp[0] + 1.01)).abs() < 1e-9 && (p[2] - (tcp[2] - 0.02)).abs() < 1e-9,
            "{p:?}"
        );
        r.gripper(GripperCommand::Open).unwrap();
        r.move_base(&[BasePose::default()], 1.0).unwrap();
        settle(&mut r).unwrap();
        assert_eq!(
            r.item_position("soap").unwrap(),
            p,
            "released item stays put"
        );
        assert_eq!(r.item_position("far").unwrap(), [5.0, 5.0, 0.0]);
        assert!(r.state().unwrap().gripper.holding.is_none());
    }

    #[test]
    fn close_on_nothing_detects_nothing() {
        let mut r = MockRobot::new();
        r.add_item("soap", [9.0, 0.0, 0.0], [0.05, 0.05, 0.1]);
        r.gripper(GripperCommand::Close { force: 10.0 }).unwrap();
        let g = r.state().unwrap().gripper;
        assert!(!g.object_detected && g.holding.is_none() && g.width == 0.0);
    }

    #[test]
    fn grasp_slip_on_second_attempt() {
        let mut r = MockRobot::new();
        let tcp = r.tcp_world();
        r.add_item("soap", tcp, [0.05, 0.05, 0.1]);
        r.inject(Fault::GraspSlip {
            item: "soap".into(),
            attempt: 2,
        });
        r.grasp_started("soap", 1);
        r.gripper(GripperCommand::Close { force: 10.0 }).unwrap();
        assert!(r.state().unwrap().gripper.holding.is_some());
        r.gripper(GripperCommand::Open).unwrap();
        r.grasp_started("soap", 2);
        r.gripper(GripperCommand::Close { force: 10.0 }).unwrap();
        assert!(
            r.state().unwrap().gripper.holding.is_none(),
            "attempt 2 slips"
        );
        r.gripper(GripperCommand::Open).unwrap();
        r.grasp_started("soap", 3);
        r.gripper(GripperCommand::Close { force: 10.0 }).unwrap();
        assert!(r.state().unwrap().gripper.holding.is_some());
    }

    #[test]
    fn protective_stop_mid_motion_and_recover() {
        let mut r = MockRobot::new();
        r.inject(Fault::ProtectiveStop {
            motion: 1,
            after: 0.3,
        });
        let mut q = r.state().unwrap().q;
        q[0] += 1.0;
        r.move_j(&q, 1.0, 2.0).unwrap();
        assert!(matches!(settle(&mut r), Err(Error::ProtectiveStop)));
        let st = r.state().unwrap();
        assert_eq!(st.safety_mode, SafetyMode::ProtectiveStop);
        assert!(!st.moving && st.q[0] > 0.0 && st.q[0] < 0.2, "{:?}", st.q);
        assert!(matches!(r.move_j(&q, 1.0, 2.0), Err(Error::ProtectiveStop)));
        r.recover().unwrap();
        r.move_j(&q, 1.0, 2.0).unwrap();
        assert_eq!(settle(&mut r).unwrap().q, q);
    }

    #[test]
    fn stall_times_out_and_disconnect_fails_calls() {
        let mut r = MockRobot::new();
        r.inject(Fault::Stall { motion: 1 });
        let mut q = r.state().unwrap().q;
        q[0] += 0.1;
        r.move_j(&q, 1.0, 2.0).unwrap();
        let err = wait_until_settled(&mut r, Duration::from_secs(2), POLL).unwrap_err();
        assert!(matches!(err, Error::Timeout { .. }), "{err}");
        r.inject(Fault::Disconnect { calls: 2 });
        assert!(matches!(r.state(), Err(Error::Disconnected { .. })));
        assert!(matches!(r.stop_j(1.0), Err(Error::Disconnected { .. })));
        assert!(r.state().is_ok());
    }

    #[test]
    fn move_l_reaches_pose_and_drop_fault() {
        let mut r = MockRobot::new();
        let mut pose = r.state().unwrap().tcp_pose;
        pose[2] -= 0.1;
        r.move_l(&pose, 0.25, 1.2).unwrap();
        let st = settle(&mut r).unwrap();
        for i in 0..6 {
            assert!((st.tcp_pose[i] - pose[i]).abs() < 1e-6);
        }
        let tcp = r.tcp_world();
        r.add_item("x", tcp, [0.04, 0.04, 0.04]);
        r.gripper(GripperCommand::Close { force: 5.0 }).unwrap();
        r.inject(Fault::DropAt {
            time: st.time + 0.1,
        });
        r.wait(Duration::from_millis(200)).unwrap();
        assert!(r.state().unwrap().gripper.holding.is_none());
    }

    #[test]
    fn plan_action_faults_fire_when_their_action_starts() {
        let mut r = MockRobot::new().with_faults(&[
            Fault::ItemTaken {
                item: "soap".into(),
                action: 2,
            },
            Fault::ProtectiveStopInAction {
                action: 2,
                after: 0.5,
            },
            Fault::BlockedCell {
                cell: (4, 1),
                from_action: 2,
            },
        ]);
        r.add_item("soap", [9.0, 0.0, 0.0], [0.05, 0.05, 0.1]);
        r.action_started(1);
        assert!(r.item_position("soap").is_some() && !r.cell_blocked((4, 1), 1));
        r.action_started(2);
        assert!(r.item_position("soap").is_none() && r.cell_blocked((4, 1), 2));
        r.wait(Duration::from_millis(400)).unwrap();
        assert_eq!(r.state().unwrap().safety_mode, SafetyMode::Normal);
        r.wait(Duration::from_millis(200)).unwrap();
        assert_eq!(r.state().unwrap().safety_mode, SafetyMode::ProtectiveStop);
    }

    #[test]
    fn the_link_drops_at_its_time_for_its_calls() {
        let mut r = MockRobot::new().with_faults(&[Fault::DisconnectAt {
            time: 0.05,
            calls: 2,
        }]);
        r.wait(Duration::from_millis(60)).unwrap();
        assert!(matches!(
            r.wait(Duration::from_millis(10)),
            Err(Error::Disconnected { .. })
        ));
        assert!(
            r.held_item().is_none() && r.state().is_ok(),
            "two calls failed"
        );
        r.wait(Duration::from_millis(10)).unwrap();
    }

    #[test]
    fn items_set_with_one_held_are_grasped_where_they_stand() {
        let mut r = MockRobot::new();
        r.add_item("old", [5.0, 0.0, 0.0], [0.05, 0.05, 0.1]);
        let tcp = r.tcp_world();
        r.set_items(
            &[PlacedItem {
                id: "soap".into(),
                centre: tcp,
                size: [0.05, 0.05, 0.1],
            }],
            Some("soap"),
        );
        assert_eq!(r.item_position("old"), None);
        assert_eq!(r.held_item().as_deref(), Some("soap"));
        assert!(r.commands().is_empty(), "not recorded");
        r.reshape_item("soap", [0.1, 0.05, 0.05]);
        assert_eq!(r.item_position("soap"), Some(tcp));
    }
}
