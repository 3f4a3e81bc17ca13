//! The fleet's messages and key expressions: serde JSON, each message with its schema
//! version `v` ([`SCHEMA`]). `docs/fleet.md` lists every key with one example payload.
//!
//! May depend on: skills (the item snapshots), world.

use crate::skills::store::ItemSnapshot;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Version of every message's layout; a message of another version is refused.
pub const SCHEMA: u32 = 1;

/// A grid cell `(x, y)`.
pub type Cell = (usize, usize);

/// A ground fact `(predicate, args)`.
pub type FactMsg = (String, Vec<String>);

/// The key expressions of one store (`shelfbot/<store>/...`).
///
/// ```
/// let k = shelfbot::fleet::messages::Keys::new("store");
/// assert_eq!(k.heartbeat("bot1"), "shelfbot/store/robot/bot1/heartbeat");
/// assert_eq!(k.reserve("bot1"), "shelfbot/store/reserve/bot1");
/// ```
#[derive(Debug, Clone)]
pub struct Keys {
    prefix: String,
}

impl Keys {
    /// The keys under `shelfbot/<store>`.
    pub fn new(store: &str) -> Self {
        Keys {
            prefix: format!("shelfbot/{store}"),
        }
    }
    /// An agent's heartbeat ([`Heartbeat`]).
    pub fn heartbeat(&self, robot: &str) -> String {
        format!("{}/robot/{robot}/heartbeat", self.prefix)
    }
    /// An agent's events ([`AgentEvent`]).
    pub fn event(&self, robot: &str) -> String {
        format!("{}/robot/{robot}/event", self.prefix)
    }
    /// The coordinator's orders to one agent ([`Order`]).
    pub fn task(&self, robot: &str) -> String {
        format!("{}/task/{robot}", self.prefix)
    }
    /// A drive reservation (query [`ReserveRequest`], reply [`ReserveReply`]).
    pub fn reserve(&self, robot: &str) -> String {
        format!("{}/reserve/{robot}", self.prefix)
    }
    /// The coordinator's heartbeat ([`CoordinatorBeat`]).
    pub fn coordinator(&self) -> String {
        format!("{}/coordinator/heartbeat", self.prefix)
    }
    /// Item locations as the coordinator knows them, published on every change ([`ItemsMsg`]).
    pub fn items(&self) -> String {
        format!("{}/items", self.prefix)
    }
    /// An agent's state, asked by a coordinator that (re)starts ([`AgentState`], a query).
    pub fn state(&self, robot: &str) -> String {
        format!("{}/robot/{robot}/state", self.prefix)
    }
    /// Every robot's key of one kind: `shelfbot/<store>/robot/*/<kind>`.
    pub fn every_robot(&self, kind: &str) -> String {
        format!("{}/robot/*/{kind}", self.prefix)
    }
    /// Every reservation: `shelfbot/<store>/reserve/*`.
    pub fn every_reserve(&self) -> String {
        format!("{}/reserve/*", self.prefix)
    }
}

/// Where an item a robot moved last came to rest, at which robot time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MovedItem {
    /// Robot time it was put down (s).
    pub time: f64,
    /// Where it rests.
    pub at: ItemSnapshot,
}

/// What an agent knows of its robot and of the items it moved, over every task of the run:
/// the answer to a (re)started coordinator's query `shelfbot/<store>/robot/<id>/state`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentState {
    /// Schema version.
    pub v: u32,
    /// Robot id.
    pub robot: String,
    /// The robot's clock (s, robot time over all its tasks).
    pub time: f64,
    /// Base pose `[x, y, theta]`.
    pub base: [f64; 3],
    /// The last task it was given (0: none).
    pub task: u32,
    /// `idle` or `busy`.
    pub status: String,
    /// The item in its gripper.
    pub held: Option<String>,
    /// Every item it moved, where it last put it down.
    pub moved: BTreeMap<String, MovedItem>,
}

/// An agent is alive: sent every heartbeat period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Heartbeat {
    /// Schema version.
    pub v: u32,
    /// Robot id.
    pub robot: String,
    /// Counter.
    pub seq: u64,
    /// The robot's clock as last seen (s, robot time over all its tasks).
    pub time: f64,
    /// Base pose `[x, y, theta]`.
    pub base: [f64; 3],
    /// The task it works on (0: none yet); the coordinator resends an order until seen here.
    pub task: u32,
    /// `idle`, `busy`, `done` or `fenced`.
    pub status: String,
}

/// The coordinator is alive (agents fence themselves off without it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoordinatorBeat {
    /// Schema version.
    pub v: u32,
    /// Counter.
    pub seq: u64,
}

/// What the coordinator tells an agent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Order {
    /// Carry out these goals.
    Task(Box<TaskMsg>),
    /// The run is over: exit.
    Finish {
        /// Schema version.
        v: u32,
        /// Whether the fleet succeeded.
        success: bool,
    },
    /// This robot is not part of the run (unknown or duplicate id).
    Reject {
        /// Schema version.
        v: u32,
        /// Why.
        reason: String,
    },
}

/// One share of the goals for one robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskMsg {
    /// Schema version.
    pub v: u32,
    /// Robot id.
    pub robot: String,
    /// Task number (1, 2, ... per robot).
    pub task: u32,
    /// The scenario file's path (resolves `domain:`) and text.
    pub scenario_path: String,
    /// The scenario text.
    pub scenario_yaml: String,
    /// Goal facts of this share.
    pub goal: Vec<FactMsg>,
    /// Facts the knowledge must not hold (what perception found wrong, e.g. `(aligned i)`).
    pub retract: Vec<FactMsg>,
    /// Where every item is now (bottom centre, orientation).
    pub items: BTreeMap<String, ItemSnapshot>,
    /// Robot time the robot's clock is at when this task starts (its earlier tasks).
    pub start_time: f64,
}

/// What an agent reports as it happens.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum AgentEvent {
    /// An action finished; the items it touched are where `items` says.
    Executed {
        /// Schema version.
        v: u32,
        /// Robot id.
        robot: String,
        /// Task number.
        task: u32,
        /// `(action args)`.
        action: String,
        /// Whether it succeeded.
        ok: bool,
        /// Robot time at its end (s).
        time: f64,
        /// Robot time it took (s).
        duration_s: f64,
        /// The items it touched, where they are now (`bottom: null`: in the gripper).
        items: BTreeMap<String, ItemSnapshot>,
        /// The item in the gripper.
        held: Option<String>,
        /// Base pose.
        base: [f64; 3],
    },
    /// On a drive, the base has left these cells for good (robot time `time`): the
    /// coordinator frees them then, before the drive ends.
    Passed {
        /// Schema version.
        v: u32,
        /// Robot id.
        robot: String,
        /// Robot time (s).
        time: f64,
        /// The cells left behind.
        cells: Vec<Cell>,
    },
    /// A task ended.
    Done {
        /// Schema version.
        v: u32,
        /// Robot id.
        robot: String,
        /// Task number.
        task: u32,
        /// Whether it reached its goals.
        ok: bool,
        /// Why not, if not.
        reason: Option<String>,
        /// Robot time at its end (s).
        time: f64,
        /// The base track `[t, x, y]` (robot time), every 0.1 s.
        track: Vec<[f64; 3]>,
        /// Actions executed in this task.
        actions: usize,
    },
}

/// Items the coordinator knows to have moved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ItemsMsg {
    /// Schema version.
    pub v: u32,
    /// Item -> where it is.
    pub items: BTreeMap<String, ItemSnapshot>,
}

/// An agent asks to drive.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReserveRequest {
    /// Schema version.
    pub v: u32,
    /// Robot id.
    pub robot: String,
    /// Robot time now (s).
    pub time: f64,
    /// Cells the base will sweep, its own first.
    pub cells: Vec<Cell>,
    /// The location it drives to.
    pub goal: String,
    /// The row at the goal (worked there until the next drive), if the goal is a row.
    pub row: Option<String>,
}

/// The coordinator's answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ReserveReply {
    /// Drive from robot time `at`; `items`: what other robots moved.
    Go {
        /// Schema version.
        v: u32,
        /// Robot time (s).
        at: f64,
        /// Items moved by the others.
        items: BTreeMap<String, ItemSnapshot>,
    },
    /// These cells are held by others: plan around them.
    Avoid {
        /// Schema version.
        v: u32,
        /// The held cells.
        cells: Vec<Cell>,
    },
    /// Ask again shortly (the other robots' clocks are behind).
    Wait {
        /// Schema version.
        v: u32,
    },
    /// Step aside: the robot stands where another robot must drive, while waiting for a cell
    /// that one holds (a deadlock); drive to the nearest cell off `clear` and not in `held`
    /// (asking for it as for any drive), then ask again for the drive it wanted.
    StepAside {
        /// Schema version.
        v: u32,
        /// The cells to leave free (the waiting robot's drive).
        clear: Vec<Cell>,
        /// Cells other robots hold now.
        held: Vec<Cell>,
    },
    /// Do not drive: the robot is no longer part of the run.
    Stop {
        /// Schema version.
        v: u32,
        /// Why.
        reason: String,
    },
}

/// Why a message could not be read.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DecodeError {
    /// Not JSON of that message type.
    #[error("bad message: {0}")]
    Json(String),
    /// Another schema version.
    #[error("message schema version {found}, this shelfbot reads {SCHEMA}")]
    Version {
        /// The version found.
        found: u64,
    },
}

/// Encodes a message as JSON.
pub fn encode<T: Serialize>(m: &T) -> Vec<u8> {
    serde_json::to_vec(m).unwrap_or_default()
}

/// Decodes a message, checking its schema version (`v`, at the top or inside a tagged enum).
///
/// ```
/// use shelfbot::fleet::messages::{decode, encode, CoordinatorBeat, SCHEMA};
/// let b = CoordinatorBeat { v: SCHEMA, seq: 3 };
/// assert_eq!(decode::<CoordinatorBeat>(&encode(&b)).unwrap(), b);
/// assert!(decode::<CoordinatorBeat>(br#"{"v":99,"seq":3}"#).is_err());
/// assert!(decode::<CoordinatorBeat>(b"\xff").is_err());
/// ```
pub fn decode<T: for<'de> Deserialize<'de>>(bytes: &[u8]) -> Result<T, DecodeError> {
    let value: serde_json::Value =
        serde_json::from_slice(bytes).map_err(|e| DecodeError::Json(e.to_string()))?;
    let v = value.get("v").and_then(|v| v.as_u64());
    match v {
        Some(v) if v == u64::from(SCHEMA) => {}
        Some(found) => return Err(DecodeError::Version { found }),
        None => return Err(DecodeError::Json("no schema version `v`".into())),
    }
    serde_json::from_value(value).map_err(|e| DecodeError::Json(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn every_message_round_trips() {
        let items: BTreeMap<String, ItemSnapshot> = [(
            "milk1".to_string(),
            ItemSnapshot {
                bottom: Some([1.0, 2.0, 0.35]),
                orientation: crate::world::Orientation::Upright,
            },
        )]
        .into();
        let r = ReserveReply::Go {
            v: SCHEMA,
            at: 2.5,
            items: items.clone(),
        };
        assert_eq!(decode::<ReserveReply>(&encode(&r)).unwrap(), r);
        let q = ReserveRequest {
            v: SCHEMA,
            robot: "bot1".into(),
            time: 1.0,
            cells: vec![(1, 2), (2, 2)],
            goal: "s1-r1".into(),
            row: Some("s1-r1".into()),
        };
        assert_eq!(decode::<ReserveRequest>(&encode(&q)).unwrap(), q);
        let e = AgentEvent::Done {
            v: SCHEMA,
            robot: "bot1".into(),
            task: 1,
            ok: true,
            reason: None,
            time: 10.0,
            track: vec![[0.0, 1.0, 1.0]],
            actions: 3,
        };
        assert_eq!(decode::<AgentEvent>(&encode(&e)).unwrap(), e);
        let o = Order::Finish {
            v: SCHEMA,
            success: true,
        };
        assert_eq!(decode::<Order>(&encode(&o)).unwrap(), o);
        let p = AgentEvent::Passed {
            v: SCHEMA,
            robot: "bot1".into(),
            time: 3.5,
            cells: vec![(3, 7), (4, 7)],
        };
        assert_eq!(decode::<AgentEvent>(&encode(&p)).unwrap(), p);
        let a = ReserveReply::StepAside {
            v: SCHEMA,
            clear: vec![(5, 7)],
            held: vec![(8, 7)],
        };
        let text = String::from_utf8(encode(&a)).unwrap();
        assert!(text.contains("\"kind\":\"step-aside\""), "{text}");
        assert_eq!(decode::<ReserveReply>(text.as_bytes()).unwrap(), a);
        let st = AgentState {
            v: SCHEMA,
            robot: "bot1".into(),
            time: 17.9,
            base: [6.2, 0.75, 0.0],
            task: 1,
            status: "idle".into(),
            held: Some("milk2".into()),
            moved: [(
                "milk1".to_string(),
                MovedItem {
                    time: 15.2,
                    at: items["milk1"].clone(),
                },
            )]
            .into(),
        };
        assert_eq!(decode::<AgentState>(&encode(&st)).unwrap(), st);
    }

    #[test]
    fn a_wrong_version_is_refused_by_number() {
        let e = decode::<Heartbeat>(br#"{"v":2,"robot":"a"}"#).unwrap_err();
        assert_eq!(e, DecodeError::Version { found: 2 });
    }

    proptest! {
        #[test]
        fn the_decoder_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = decode::<ReserveReply>(&bytes);
            let _ = decode::<AgentEvent>(&bytes);
            let _ = decode::<Order>(&bytes);
            let _ = decode::<AgentState>(&bytes);
        }
    }
}
