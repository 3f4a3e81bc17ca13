//! The store as the skills know it, as plain data: what a run journal keeps after every change
//! ([`StoreCtx::snapshot`]) and what a resumed run starts from ([`StoreCtx::restore`]), and the
//! look a resumed run takes at what is uncertain ([`StoreSkills::reobserve`]).
//!
//! May depend on: drivers (the `Robot` and `ItemWorld` traits), world (`Orientation`),
//! skills::{exec, motion}.

use super::{StoreCtx, StoreSkills};
use crate::drivers::items::PlacedItem;
use crate::drivers::{Joints, Robot};
use crate::skills::exec::Observation;
use crate::skills::motion::nav::Cell;
use crate::world::Orientation;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::time::Duration;

/// Deceleration of the arm when a run is stopped (rad/s², as a halted skill uses).
pub const STOP_DECEL: f64 = 4.0;
/// Every joint slower than this counts as standing still (rad/s).
pub const STILL_QD: f64 = 0.01;
/// How long [`stand_still`] waits for the robot to stop (robot time).
pub const STILL_TIMEOUT: Duration = Duration::from_millis(2000);

/// One item as the skills know it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ItemSnapshot {
    /// Bottom centre in the world (m); `None`: not in the store. The held item's is at the
    /// fingers.
    pub bottom: Option<[f64; 3]>,
    /// How it stands.
    pub orientation: Orientation,
}

/// The skills' state of a store run at one instant, as plain data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoreSnapshot {
    /// Robot time (s).
    pub time: f64,
    /// Base pose `[x, y, theta]`.
    pub base: [f64; 3],
    /// Arm joints (rad).
    pub q: Joints,
    /// The item in the gripper.
    pub held: Option<String>,
    /// Every item of the scenario.
    pub items: BTreeMap<String, ItemSnapshot>,
    /// Cells the robot found blocked (beyond the static map).
    pub blocked: Vec<Cell>,
    /// Plan actions started so far (numbers the injected faults).
    pub action_no: usize,
    /// Grasp attempts per item so far.
    pub pick_attempts: BTreeMap<String, usize>,
    /// The goal of the last navigation.
    pub nav_goal: Option<String>,
}

impl StoreCtx {
    /// The skills' state now (`None` when the robot cannot be read).
    pub fn snapshot(&mut self) -> Option<StoreSnapshot> {
        let st = self.robot().state().ok()?;
        let held = self.held();
        let items = self
            .world
            .items
            .iter()
            .map(|i| {
                (
                    i.id.clone(),
                    ItemSnapshot {
                        bottom: self.item_bottom(&i.id),
                        orientation: self.orientation(&i.id),
                    },
                )
            })
            .collect();
        let w = self.known.width;
        let blocked = self
            .known
            .cells
            .iter()
            .zip(&self.world.occupied)
            .enumerate()
            .filter(|(_, (known, static_map))| **known && !**static_map)
            .map(|(k, _)| (k % w, k / w))
            .collect();
        Some(StoreSnapshot {
            time: st.time,
            base: [st.base.x, st.base.y, st.base.theta],
            q: st.q,
            held,
            items,
            blocked,
            action_no: self.action_no,
            pick_attempts: self.pick_attempts.clone(),
            nav_goal: self.nav_goal.clone(),
        })
    }

    /// Puts the skills and the robot's item world into the state of `snap`: items where they
    /// stood, the held one in the gripper, the blocked cells known, the plan's progress. The
    /// robot's base and arm are put where they were by whoever builds the robot (the mock is
    /// placed there; a remote robot's dead-reckoned base is set, its arm and gripper stay as
    /// the robot has them: see [`StoreSkills::reobserve`]).
    pub fn restore(&mut self, snap: &StoreSnapshot) {
        for (id, it) in &snap.items {
            self.orientation.insert(id.clone(), it.orientation);
        }
        for &(x, y) in &snap.blocked {
            self.learn_blocked((x, y));
        }
        self.action_no = snap.action_no;
        self.pick_attempts = snap.pick_attempts.clone();
        self.nav_goal = snap.nav_goal.clone();
        let items: Vec<PlacedItem> = snap
            .items
            .iter()
            .filter_map(|(id, it)| {
                let b = it.bottom?;
                let size = self.size_now(id);
                Some(PlacedItem {
                    id: id.clone(),
                    centre: [b[0], b[1], b[2] + size[2] / 2.0],
                    size,
                })
            })
            .collect();
        self.robot.set_items(&items, snap.held.as_deref());
    }
}

impl StoreCtx {
    /// Puts `items` where they say (another robot of a fleet has moved them); the item this
    /// robot holds stays in its gripper, every other item where it is.
    pub fn place_items(&mut self, items: &BTreeMap<String, ItemSnapshot>) {
        if items.is_empty() {
            return;
        }
        let held = self.held();
        let ids: Vec<String> = self.world.items.iter().map(|i| i.id.clone()).collect();
        let mut placed = Vec::new();
        for id in ids {
            let theirs = items
                .get(&id)
                .filter(|_| held.as_deref() != Some(id.as_str()));
            if let Some(it) = theirs {
                self.orientation.insert(id.clone(), it.orientation);
            }
            // the held one stays at the fingers
            let bottom = match theirs {
                Some(it) => it.bottom,
                None => self.item_bottom(&id),
            };
            let Some(b) = bottom else { continue };
            let size = self.size_now(&id);
            placed.push(PlacedItem {
                id,
                centre: [b[0], b[1], b[2] + size[2] / 2.0],
                size,
            });
        }
        self.robot.set_items(&placed, held.as_deref());
    }
}

/// Stops the arm (stopJ with [`STOP_DECEL`]) and the base, then waits, bounded by
/// [`STILL_TIMEOUT`] of robot time, until every joint is slower than [`STILL_QD`] and no motion
/// is under way. The gripper is not touched.
pub fn stand_still(robot: &mut dyn Robot) -> Result<(), String> {
    let _ = robot.stop_j(STOP_DECEL);
    let _ = robot.move_base(&[], 0.5);
    let poll = Duration::from_millis(10);
    let mut waited = Duration::ZERO;
    loop {
        let st = robot.state().map_err(|e| e.to_string())?;
        if !st.moving && st.qd.iter().all(|v| v.abs() < STILL_QD) {
            return Ok(());
        }
        if waited >= STILL_TIMEOUT {
            return Err(format!(
                "still moving after {:.1} s (qd {:?})",
                STILL_TIMEOUT.as_secs_f64(),
                st.qd
            ));
        }
        robot.wait(poll).map_err(|e| e.to_string())?;
        waited += poll;
    }
}

impl StoreSkills {
    /// What a resumed run must re-learn before it plans: the robot is stopped, the gripper
    /// is read from the robot (where the items are tracked, an item closed on during
    /// `uncertain` is held, one released is where the fingers opened:
    /// [`crate::drivers::items::ItemWorld::sync_held`]), the base's location is read, and
    /// every row that `uncertain` (actions that started after the last journaled state, as
    /// `(name arg ...)` argument lists) names is scanned.
    pub fn reobserve(&mut self, uncertain: &[Vec<String>]) -> Observation {
        {
            let mut c = self.ctx.borrow_mut();
            if let Err(e) = stand_still(c.robot()) {
                tracing::warn!(cause = %e, "resume: the robot does not stand still");
            }
            let candidates: Vec<String> = uncertain.iter().flatten().cloned().collect();
            c.robot.sync_held(&candidates);
            let obs = c.reconcile();
            c.observations.extend(obs);
        }
        let mut rows: Vec<&String> = Vec::new();
        for args in uncertain {
            for a in args {
                let is_row = self.ctx.borrow().world.row(a).is_some();
                if is_row && !rows.contains(&a) {
                    rows.push(a);
                }
            }
        }
        for row in rows {
            if let Err(e) = super::nodes::scan_row(&self.ctx, row) {
                tracing::warn!(row = %row, cause = %e, "resume: the row could not be scanned");
            }
        }
        std::mem::take(&mut self.ctx.borrow_mut().observations)
    }
}
