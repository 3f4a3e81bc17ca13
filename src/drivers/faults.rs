//! # faults: the one list of faults a simulated run injects
//!
//! Owns [`Fault`], the faults of every simulated backend, and the rules for the faults that are
//! about the world rather than the robot ([`cell_blocked`], [`taken_at`]). The pipeline turns a
//! scenario's `faults:` into this list once; the skills never see it. The in-process mock
//! ([`super::mock::MockRobot::with_faults`]) applies every fault; the item tracker over a real
//! robot ([`super::items::ItemTracker::with_faults`]) simulates only the world around it, so it
//! applies the world's faults ([`Fault::is_world`]: a blocked map cell, an item taken away) and
//! leaves the robot's to the robot.
//!
//! Faults counted in plan actions or grasp attempts fire when the skills announce those
//! ([`super::items::ItemWorld::action_started`], [`super::items::ItemWorld::grasp_started`]).
//!
//! ```
//! use shelfbot::drivers::faults::{cell_blocked, taken_at, Fault};
//! let faults = [
//!     Fault::BlockedCell { cell: (3, 3), from_action: 2 },
//!     Fault::ItemTaken { item: "m1".into(), action: 4 },
//!     Fault::Stall { motion: 1 },
//! ];
//! assert!(!cell_blocked(&faults, (3, 3), 1) && cell_blocked(&faults, (3, 3), 2));
//! assert_eq!(taken_at(&faults, 4).collect::<Vec<_>>(), ["m1"]);
//! assert!(faults[0].is_world() && !faults[2].is_world());
//! ```
//!
//! May depend on: nothing else in the crate.

/// A map cell: column and row (row 0 at the bottom of the map).
pub type Cell = (usize, usize);

/// A fault to inject. Motion commands (`move_j`, `move_l`, `move_base`) are counted from 1 over
/// the robot's lifetime; plan actions from 1 over the run; grasp attempts from 1 per item.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// A protective stop `after` seconds into motion command number `motion`.
    ProtectiveStop {
        /// Which motion command (1-based).
        motion: usize,
        /// Seconds into it.
        after: f64,
    },
    /// A protective stop at simulated time `time`.
    ProtectiveStopAt {
        /// Simulated time (s).
        time: f64,
    },
    /// A protective stop `after` seconds into plan action number `action`.
    ProtectiveStopInAction {
        /// Which plan action (1-based, counted over the run).
        action: usize,
        /// Seconds into it.
        after: f64,
    },
    /// Grasp attempt `attempt` at `item` (as the skills announce it through
    /// [`super::items::ItemWorld::grasp_started`]): the gripper closes on nothing even with the
    /// item between the fingers.
    GraspSlip {
        /// The item.
        item: String,
        /// Which attempt at it (1-based).
        attempt: usize,
    },
    /// The held item slips out of the gripper at simulated time `time`.
    DropAt {
        /// Simulated time (s).
        time: f64,
    },
    /// Motion command number `motion` never completes (`moving` stays true).
    Stall {
        /// Which motion command (1-based).
        motion: usize,
    },
    /// The next `calls` calls of any `Robot` method fail with
    /// [`super::Error::Disconnected`].
    Disconnect {
        /// How many calls fail.
        calls: usize,
    },
    /// The link drops at simulated time `time` (the first `wait` that starts at or after it):
    /// then the next `calls` calls fail, that `wait` the first of them.
    DisconnectAt {
        /// Simulated time (s).
        time: f64,
        /// How many calls fail.
        calls: usize,
    },
    /// `recover` fails `times` times (with [`super::Error::Rejected`]) before it succeeds.
    RecoverFails {
        /// How many attempts fail.
        times: usize,
    },
    /// The world: map cell `cell` is blocked (a customer, a trolley) from plan action number
    /// `from_action` on.
    BlockedCell {
        /// The cell.
        cell: Cell,
        /// The plan action (1-based) from which it is blocked.
        from_action: usize,
    },
    /// The world: `item` is taken away (by a customer) when plan action number `action` starts.
    ItemTaken {
        /// The item.
        item: String,
        /// The plan action (1-based).
        action: usize,
    },
}

impl Fault {
    /// Whether the fault is about the world around the robot (a blocked cell, an item taken
    /// away), which any simulated world applies, rather than about the robot.
    pub fn is_world(&self) -> bool {
        matches!(self, Fault::BlockedCell { .. } | Fault::ItemTaken { .. })
    }
}

/// Whether `faults` block map cell `cell` while plan action number `action` runs.
pub fn cell_blocked(faults: &[Fault], cell: Cell, action: usize) -> bool {
    faults.iter().any(|f| {
        matches!(f, Fault::BlockedCell { cell: c, from_action } if *c == cell && action >= *from_action)
    })
}

/// The items `faults` take away when plan action number `action` starts.
pub fn taken_at(faults: &[Fault], action: usize) -> impl Iterator<Item = &str> {
    faults.iter().filter_map(move |f| match f {
        Fault::ItemTaken { item, action: a } if *a == action => Some(item.as_str()),
        _ => None,
    })
}
