//! # items: the world around the robot, as far as the robot's own state cannot tell
//!
//! Owns [`ItemWorld`] — where the arm and the finger point stand in the store, where the items
//! are, which one the gripper holds, placing the items at the start, and the world's faults
//! counted in plan actions — and [`ItemTracker`], which answers it over a real robot (a UR over
//! RTDE, or `shelfbot mock-ur`) that knows nothing of the products: an item is grasped when the
//! fingers close at its grasp point and stays where the fingers open. The in-process mock
//! ([`super::mock::MockRobot`]) answers it from its simulation. Skills hold a
//! [`WorldRobot`]: a [`Robot`] together with its [`ItemWorld`].
//!
//! May depend on: drivers (the `Robot` trait, [`super::faults`]), kinematics, math (the UR pose
//! format).

use super::faults::{self, Cell, Fault};
use super::{BasePose, Error, GripperCommand, Joints, Robot, RobotState};
use nalgebra::{Isometry3, Vector3};
use std::collections::BTreeMap;
use std::time::Duration;

/// How close (m) the closing fingers must be to an item's grasp point (its centre) for the
/// tracker to count the item as grasped.
pub const GRASP_TOLERANCE: f64 = 0.02;

/// An item put into the world: a box of full extents `size` (m) centred at `centre`.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacedItem {
    /// The item's name.
    pub id: String,
    /// Box centre in the world (m).
    pub centre: [f64; 3],
    /// Full extents (m).
    pub size: [f64; 3],
}

/// What only a simulation (or item tracking) can tell the skills: the world frames of the arm,
/// the items and the gripper's content; and the hooks through which the world's faults,
/// counted in the plan's actions and grasp attempts, fire.
pub trait ItemWorld {
    /// The arm's base frame in the world now.
    fn arm_base_pose(&mut self) -> Result<Isometry3<f64>, Error>;
    /// The finger point (the grasp centre between the fingers) in the world now.
    fn finger_pose(&mut self) -> Result<Isometry3<f64>, Error>;
    /// The centre of item `id` in the world (`None`: not in the store, or unknown while held).
    fn item_centre(&self, id: &str) -> Option<[f64; 3]>;
    /// The item the gripper holds now (`None`: none, or the robot cannot be read).
    fn held_item(&mut self) -> Option<String>;
    /// Replaces the world's items by `items`, `held` (one of them) in the gripper.
    fn set_items(&mut self, items: &[PlacedItem], held: Option<&str>);
    /// Item `id`, where it stands, takes the shape `size` (it was put down on another side).
    fn reshape_item(&mut self, id: &str, size: [f64; 3]);
    /// Plan action number `action` (1-based, counted over the run) starts: items taken away
    /// then go, a protective stop into it is armed.
    fn action_started(&mut self, action: usize);
    /// The gripper is about to close on `item` for the `attempt`-th time (1-based): a grasp
    /// slip of that attempt is armed.
    fn grasp_started(&mut self, item: &str, attempt: usize);
    /// Whether map cell `cell` is blocked now, while plan action `action` runs (beyond the
    /// static map; the base sees it when it comes close).
    fn cell_blocked(&self, cell: Cell, action: usize) -> bool;
    /// A resumed run re-reads the gripper: where the held item is tracked, not seen, an item
    /// held while the fingers are open stands where they opened, and with the fingers closed on
    /// no tracked item, the one of `candidates` whose grasp point is at the fingers is held.
    /// A simulation knows its items: nothing to do.
    fn sync_held(&mut self, candidates: &[String]) {
        let _ = candidates;
    }
}

/// A [`Robot`] with its [`ItemWorld`]: what the store skills drive.
pub trait WorldRobot: Robot + ItemWorld {}

impl<T: Robot + ItemWorld + ?Sized> WorldRobot for T {}

/// A real robot with the items tracked around it: forwards every [`Robot`] call, and on a
/// gripper close grasps the item whose grasp point is at the fingers (within
/// [`GRASP_TOLERANCE`]); on an open the held item stands where the fingers are. The base pose
/// is the robot's (dead-reckoned on a UR).
#[derive(Debug)]
pub struct ItemTracker<R> {
    robot: R,
    mount: Isometry3<f64>,
    tool: Isometry3<f64>,
    /// Centres of the items not in the gripper.
    items: BTreeMap<String, [f64; 3]>,
    held: Option<String>,
    faults: Vec<Fault>,
}

impl<R: Robot> ItemTracker<R> {
    /// Tracks items around `robot`, whose arm sits at `mount` on the base and whose finger
    /// point is `tool` from the flange (a controller reports the flange when no TCP offset is
    /// set).
    pub fn new(robot: R, mount: Isometry3<f64>, tool: Isometry3<f64>) -> Self {
        ItemTracker {
            robot,
            mount,
            tool,
            items: BTreeMap::new(),
            held: None,
            faults: Vec::new(),
        }
    }

    /// Applies the world's faults of `faults` ([`Fault::is_world`]); the robot's need a
    /// simulated robot and are left out.
    pub fn with_faults(mut self, faults: &[Fault]) -> Self {
        for f in faults {
            if f.is_world() {
                self.faults.push(f.clone());
            } else {
                tracing::debug!(fault = ?f, "item tracker: a robot fault needs the mock; left out");
            }
        }
        self
    }

    /// The robot underneath.
    pub fn inner(&mut self) -> &mut R {
        &mut self.robot
    }

    /// The tracked item whose centre is within [`GRASP_TOLERANCE`] of `p`, among `ids`.
    fn item_at<'a>(
        &self,
        p: Vector3<f64>,
        mut ids: impl Iterator<Item = &'a String>,
    ) -> Option<String> {
        ids.find(|id| {
            self.items
                .get(*id)
                .is_some_and(|c| (p - Vector3::from(*c)).norm() < GRASP_TOLERANCE)
        })
        .cloned()
    }

    fn grasp_at_fingers(&mut self) {
        if self.held.is_some() {
            return;
        }
        let Ok(f) = self.finger_pose() else { return };
        let ids: Vec<String> = self.items.keys().cloned().collect();
        if let Some(id) = self.item_at(f.translation.vector, ids.iter()) {
            self.items.remove(&id);
            self.held = Some(id);
        }
    }

    fn release_at_fingers(&mut self) {
        let Some(id) = self.held.take() else { return };
        if let Ok(f) = self.finger_pose() {
            let v = f.translation.vector;
            self.items.insert(id, [v.x, v.y, v.z]);
        }
    }
}

impl<R: Robot> ItemWorld for ItemTracker<R> {
    fn arm_base_pose(&mut self) -> Result<Isometry3<f64>, Error> {
        let b = self.robot.state()?.base;
        Ok(Isometry3::new(Vector3::new(b.x, b.y, 0.0), Vector3::z() * b.theta) * self.mount)
    }

    fn finger_pose(&mut self) -> Result<Isometry3<f64>, Error> {
        let base = self.arm_base_pose()?;
        let tcp = self.robot.state()?.tcp_pose;
        Ok(base * crate::math::pose_from_ur(&tcp) * self.tool)
    }

    fn item_centre(&self, id: &str) -> Option<[f64; 3]> {
        self.items.get(id).copied()
    }

    fn held_item(&mut self) -> Option<String> {
        self.held.clone()
    }

    fn set_items(&mut self, items: &[PlacedItem], held: Option<&str>) {
        self.items = items
            .iter()
            .filter(|i| held != Some(i.id.as_str()))
            .map(|i| (i.id.clone(), i.centre))
            .collect();
        self.held = held.map(String::from);
    }

    fn reshape_item(&mut self, _id: &str, _size: [f64; 3]) {
        // only centres are tracked
    }

    fn action_started(&mut self, action: usize) {
        for item in faults::taken_at(&self.faults, action) {
            tracing::info!(item = %item, action, "fault: item taken away");
            self.items.remove(item);
        }
    }

    fn grasp_started(&mut self, _item: &str, _attempt: usize) {
        // grasp slips are robot faults
    }

    fn cell_blocked(&self, cell: Cell, action: usize) -> bool {
        faults::cell_blocked(&self.faults, cell, action)
    }

    fn sync_held(&mut self, candidates: &[String]) {
        let Ok(st) = self.robot.state() else { return };
        let Ok(f) = self.finger_pose() else { return };
        let v = f.translation.vector;
        let open = st.gripper.width > 0.04;
        match self.held.clone() {
            Some(h) if open => {
                tracing::info!(item = %h, "resume: the gripper is open; the item stands where it opened");
                self.items.insert(h, [v.x, v.y, v.z]);
                self.held = None;
            }
            None if !open => {
                // an item of an unfinished action whose grasp point is at the closed fingers
                if let Some(id) = self.item_at(v, candidates.iter()) {
                    tracing::info!(item = %id, "resume: the gripper is closed on an item");
                    self.items.remove(&id);
                    self.held = Some(id);
                }
            }
            _ => {}
        }
    }
}

impl<R: Robot> Robot for ItemTracker<R> {
    fn name(&self) -> &str {
        self.robot.name()
    }
    fn state(&mut self) -> Result<RobotState, Error> {
        self.robot.state()
    }
    fn move_j(&mut self, target: &Joints, speed: f64, accel: f64) -> Result<(), Error> {
        self.robot.move_j(target, speed, accel)
    }
    fn move_l(&mut self, pose: &[f64; 6], speed: f64, accel: f64) -> Result<(), Error> {
        self.robot.move_l(pose, speed, accel)
    }
    fn stop_j(&mut self, decel: f64) -> Result<(), Error> {
        self.robot.stop_j(decel)
    }
    fn gripper(&mut self, cmd: GripperCommand) -> Result<(), Error> {
        self.robot.gripper(cmd)?;
        match cmd {
            GripperCommand::Close { .. } => self.grasp_at_fingers(),
            GripperCommand::Open => self.release_at_fingers(),
        }
        Ok(())
    }
    fn move_base(&mut self, waypoints: &[BasePose], speed: f64) -> Result<(), Error> {
        self.robot.move_base(waypoints, speed)
    }
    fn wait(&mut self, dt: Duration) -> Result<(), Error> {
        self.robot.wait(dt)
    }
    fn recover(&mut self) -> Result<(), Error> {
        self.robot.recover()
    }
    fn link_retry_delay(&self) -> Duration {
        self.robot.link_retry_delay()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::drivers::mock::MockRobot;

    /// A tracker over a bare mock (it knows no items), with the mock's TCP as the finger point.
    fn tracker(faults: &[Fault]) -> ItemTracker<MockRobot> {
        ItemTracker::new(
            MockRobot::new(),
            Isometry3::translation(0.0, 0.0, 0.5),
            Isometry3::identity(),
        )
        .with_faults(faults)
    }

    /// A 5 cm cube named `id` centred at `centre`.
    fn cube(id: &str, centre: [f64; 3]) -> PlacedItem {
        PlacedItem {
            id: id.into(),
            centre,
            size: [0.05; 3],
        }
    }

    fn fingers(t: &mut ItemTracker<MockRobot>) -> [f64; 3] {
        let v = t.finger_pose().unwrap().translation.vector;
        [v.x, v.y, v.z]
    }

    #[test]
    fn frames_agree_with_the_mock() {
        let mut t = tracker(&[]);
        let mut q = t.state().unwrap().q;
        q[0] += 0.4;
        t.inner().set_q(q);
        let want = t.inner().tcp_world_iso().translation.vector;
        let got = fingers(&mut t);
        assert!(
            (want - Vector3::from(got)).norm() < 1e-9,
            "{want:?} {got:?}"
        );
    }

    #[test]
    fn grasps_at_the_fingers_and_leaves_the_item_where_they_open() {
        let mut t = tracker(&[]);
        let f = fingers(&mut t);
        let soap = PlacedItem {
            id: "soap".into(),
            centre: [f[0] + 0.01, f[1], f[2]],
            size: [0.05; 3],
        };
        let far = PlacedItem {
            id: "far".into(),
            centre: [f[0] + 0.5, f[1], f[2]],
            size: [0.05; 3],
        };
        t.set_items(&[soap, far], None);
        t.gripper(GripperCommand::Close { force: 10.0 }).unwrap();
        assert_eq!(t.held_item().as_deref(), Some("soap"));
        assert_eq!(
            t.item_centre("soap"),
            None,
            "a held item moves with the fingers"
        );
        let to = BasePose {
            x: 1.0,
            ..BasePose::default()
        };
        t.move_base(&[to], 1.0).unwrap();
        crate::drivers::wait_until_settled(
            &mut t,
            Duration::from_secs(10),
            Duration::from_millis(10),
        )
        .unwrap();
        t.gripper(GripperCommand::Open).unwrap();
        assert_eq!(t.held_item(), None);
        let c = t.item_centre("soap").unwrap();
        assert!(
            (c[0] - (f[0] + 1.0)).abs() < 1e-9 && (c[2] - f[2]).abs() < 1e-9,
            "{c:?}"
        );
        // closing on nothing grasps nothing
        t.inner().set_base(BasePose::default());
        t.gripper(GripperCommand::Close { force: 10.0 }).unwrap();
        assert_eq!(t.held_item(), None);
    }

    #[test]
    fn applies_the_world_faults_only() {
        let faults = [
            Fault::ItemTaken {
                item: "soap".into(),
                action: 2,
            },
            Fault::BlockedCell {
                cell: (1, 2),
                from_action: 3,
            },
            Fault::GraspSlip {
                item: "soap".into(),
                attempt: 1,
            },
        ];
        let mut t = tracker(&faults);
        assert_eq!(t.faults.len(), 2, "the grasp slip needs a simulated robot");
        let f = fingers(&mut t);
        t.set_items(&[cube("soap", f)], None);
        t.action_started(1);
        t.grasp_started("soap", 1);
        assert!(t.item_centre("soap").is_some());
        t.action_started(2);
        assert!(t.item_centre("soap").is_none());
        assert!(!t.cell_blocked((1, 2), 2) && t.cell_blocked((1, 2), 3));
    }

    #[test]
    fn a_resumed_run_reads_the_gripper() {
        let mut t = tracker(&[]);
        let f = fingers(&mut t);
        let soap = cube("soap", f);
        t.set_items(std::slice::from_ref(&soap), Some("soap"));
        // the gripper is open: the item stands at the fingers
        t.sync_held(&[]);
        assert_eq!(t.held_item(), None);
        assert_eq!(t.item_centre("soap"), Some(f));
        // closed on a candidate's grasp point: held
        t.inner()
            .gripper(GripperCommand::Close { force: 10.0 })
            .unwrap();
        t.sync_held(&["robot".into(), "soap".into()]);
        assert_eq!(t.held_item().as_deref(), Some("soap"));
    }
}
