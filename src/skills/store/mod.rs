//! # store: the skill library on the `Robot` trait
//!
//! The behaviour-tree nodes that carry out the PDDL actions in a store — `NavigateTo`,
//! `PickUp`, `PutDown`, `Realign`, `ScanRow` ([`register_store_nodes`]) — written once against
//! [`crate::drivers::Robot`] and [`crate::drivers::items::ItemWorld`] (what only a simulation or item tracking can
//! tell: where the items are, which one the gripper holds), so they run unchanged on the
//! in-process kinematic mock, the native RTDE client or ur_rtde (the last two with the items
//! tracked by [`crate::drivers::items::ItemTracker`]). [`StoreSkills`] is the [`SkillSet`] the
//! executor ([`super::exec`]) drives: it builds each action's tree from the run's package
//! (its `trees/<action>.xml`), lets simulated (or real) time pass between ticks, tells the
//! world which plan action starts (the faults counted in actions fire there, in the world, not
//! here), explains failures from what the robot sees, and recovers (unlock a protective stop,
//! wait out a dropped connection).
//!
//! May depend on: drivers (the `Robot` and `ItemWorld` traits), skills::{bt, exec, motion},
//! world (store geometry: `World`, `Orientation`, `Location`), planner (plan steps, the
//! domain).

pub mod geometry;
mod nodes;
mod snapshot;

pub use nodes::{register_store_nodes, register_store_stand_ins, swept_cells, STORE_NODES};
pub use snapshot::{stand_still, ItemSnapshot, StoreSnapshot, STILL_QD, STILL_TIMEOUT, STOP_DECEL};

use super::bt::Tree;
use super::exec::{
    default_diagnosis, ActionTrees, Diagnosis, ExecError, FailureKind, Interrupt, Observation,
    Outcome, SkillSet,
};
use crate::drivers::items::{PlacedItem, WorldRobot};
use crate::drivers::{Error as DriverError, Joints, Robot, RobotState, SafetyMode};
use crate::planner::PlanStep;
use crate::skills::motion::nav::{Cell, OccupancyGrid};
use crate::world::{Location, Orientation, World};
use serde::Serialize;
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::rc::Rc;
use std::time::Duration;

/// One sample of the robot's motion, for the report's plots.
#[derive(Debug, Clone, Serialize)]
pub struct TraceSample {
    /// Robot time (s).
    pub t: f64,
    /// Base pose.
    pub base: [f64; 3],
    /// Joint positions (rad).
    pub q: Joints,
    /// Joint velocities (rad/s).
    pub qd: Joints,
}

/// The skills' shared state: the robot with its item world, the store geometry, how the
/// items stand, the navigation map as the robot knows it, the plan's progress.
pub struct StoreCtx {
    /// Store geometry (rows, slots, locations, map).
    pub world: World,
    robot: Box<dyn WorldRobot>,
    /// How each item stands now.
    orientation: BTreeMap<String, Orientation>,
    /// The map as the robot knows it (static map plus obstacles it has met).
    known: OccupancyGrid,
    /// Plan actions started so far over the run (1-based number of the current one).
    action_no: usize,
    pick_attempts: BTreeMap<String, usize>,
    /// The last skill failure, for the diagnosis.
    failure: Option<Diagnosis>,
    observations: Observation,
    trace: Vec<TraceSample>,
    last_sample: f64,
    robot_id: String,
    /// The last robot time seen (s).
    last_time: f64,
    /// Perception for `ScanRow` (`None`: the row is read off the robot's item tracking).
    scanner: Option<Scanner>,
    /// The goal of the last navigation (ties between locations that share a stand point).
    nav_goal: Option<String>,
    /// Traffic control among a fleet's robots (`None`: drive at once).
    traffic: Option<Box<dyn Traffic>>,
    /// The granted drive under way: the cell under the base every 5 cm along it, and how far
    /// along it the base is (for [`Traffic::passed`]).
    drive: Vec<Cell>,
    drive_at: usize,
}

/// What a fleet's traffic control answers a robot that asks to drive ([`Traffic::request`]).
#[derive(Debug, Clone, PartialEq)]
pub enum TrafficReply {
    /// Drive, from robot time `at` (the robot stands still until then); `items`: where the
    /// other robots have left the items, put into this robot's item world before it drives.
    Go {
        /// Robot time (s) from which the cells are this robot's.
        at: f64,
        /// Items the other robots have moved (this robot's held item is left alone).
        items: BTreeMap<String, ItemSnapshot>,
    },
    /// These cells are held by other robots: plan around them and ask again.
    Avoid(Vec<Cell>),
    /// Another robot waits for a cell this one holds while this one waits for it (a
    /// deadlock): drive to the nearest cell off `clear` and not in `held` (asking for that
    /// drive first), then ask again.
    StepAside {
        /// Cells to leave free.
        clear: Vec<Cell>,
        /// Cells other robots hold.
        held: Vec<Cell>,
    },
    /// Do not drive: the robot has lost its lease (fenced off); the navigation fails.
    Stop(String),
}

/// Traffic control of a robot that shares the store with others (a fleet): every drive is
/// asked for first, with the grid cells its base will sweep, and waited for in robot time.
/// Without one (`shelfbot run`) the robot drives at once.
pub trait Traffic {
    /// Asks to drive through `cells` (the cells the base sweeps, the one it stands in
    /// first) to the stand point of `goal`, from robot time `now`; blocks until answered.
    fn request(&mut self, now: f64, cells: &[Cell], goal: &str) -> TrafficReply;
    /// On a granted drive, the base has left `cells` for good at robot time `now` (they may
    /// be given to others from then on). Without a fleet: nothing.
    fn passed(&mut self, now: f64, cells: &[Cell]) {
        let _ = (now, cells);
    }
}

/// Seconds between trace samples.
const TRACE_DT: f64 = 0.1;

impl StoreCtx {
    /// The skills' state for the store `world` and robot `robot_id` on `robot`, which whoever
    /// built it has put at its start: the world's items that are present are put into the
    /// robot's item world.
    pub fn new(world: World, robot_id: &str, mut robot: Box<dyn WorldRobot>) -> Self {
        robot.set_items(&present_items(&world), None);
        StoreCtx {
            known: OccupancyGrid {
                width: world.width,
                height: world.height,
                resolution: world.resolution,
                cells: world.occupied.clone(),
            },
            orientation: world
                .items
                .iter()
                .map(|i| (i.id.clone(), i.orientation))
                .collect(),
            world,
            robot,
            action_no: 0,
            pick_attempts: BTreeMap::new(),
            failure: None,
            observations: Observation::default(),
            trace: Vec::new(),
            last_sample: f64::NEG_INFINITY,
            robot_id: robot_id.to_string(),
            nav_goal: None,
            last_time: 0.0,
            scanner: None,
            traffic: None,
            drive: Vec::new(),
            drive_at: 0,
        }
    }

    /// Every drive is asked of `traffic` first (a fleet's reservations).
    pub fn with_traffic(mut self, traffic: Box<dyn Traffic>) -> Self {
        self.traffic = Some(traffic);
        self
    }

    /// `ScanRow` looks with `scanner` (perception on an image of the row) instead of reading
    /// the row off the robot's item tracking.
    pub fn with_scanner(mut self, scanner: Scanner) -> Self {
        self.scanner = Some(scanner);
        self
    }

    /// The store as it is now: every row's contents by slot (from where the items stand) and
    /// every item's orientation and presence; the held item is on no row.
    pub fn current_world(&self) -> World {
        let mut w = self.world.clone();
        for row in &mut w.rows {
            row.contents = vec![None; row.slots.len()];
        }
        let ids: Vec<String> = w.items.iter().map(|i| i.id.clone()).collect();
        for id in &ids {
            let Some(p) = self.item_bottom(id) else {
                if let Some(it) = w.items.iter_mut().find(|i| &i.id == id) {
                    it.present = false;
                }
                continue;
            };
            let orientation = self.orientation(id);
            if let Some(it) = w.items.iter_mut().find(|i| &i.id == id) {
                it.present = true;
                it.orientation = orientation;
                it.size = self.size_now(id);
                it.position = p;
            }
            let Some(loc) = self.world.locate(p) else {
                continue;
            };
            if let Some(row) = w.rows.iter_mut().find(|r| r.id == loc) {
                let k = row
                    .slots
                    .iter()
                    .enumerate()
                    .min_by(|a, b| {
                        let da = (a.1[0] - p[0]).hypot(a.1[1] - p[1]);
                        let db = (b.1[0] - p[0]).hypot(b.1[1] - p[1]);
                        da.total_cmp(&db)
                    })
                    .map(|(k, _)| k);
                if let Some(k) = k {
                    row.contents[k] = Some(id.clone());
                }
            }
        }
        w
    }

    /// The robot.
    pub fn robot(&mut self) -> &mut dyn Robot {
        &mut *self.robot
    }

    /// The item's size as it stands now (w along the row, d, h).
    pub fn size_now(&self, item: &str) -> [f64; 3] {
        let Some(it) = self.world.item(item) else {
            return [0.07, 0.07, 0.15];
        };
        let [w, d, h] = it.upright_size;
        match self.orientation.get(item).copied().unwrap_or_default() {
            Orientation::Upright => [w, d, h],
            Orientation::Lying => [h, d, w],
        }
    }

    /// How the item stands now.
    pub fn orientation(&self, item: &str) -> Orientation {
        self.orientation.get(item).copied().unwrap_or_default()
    }

    /// Bottom centre of an item in the world now (`None`: not in the store).
    pub fn item_bottom(&self, item: &str) -> Option<[f64; 3]> {
        let h = self.size_now(item)[2];
        self.robot
            .item_centre(item)
            .map(|c| [c[0], c[1], c[2] - h / 2.0])
    }

    /// Bottom centres of the items other than `item` that are in the store.
    fn bottoms_except(&self, item: &str) -> Vec<[f64; 3]> {
        self.world
            .items
            .iter()
            .filter(|i| i.id != item)
            .filter_map(|i| self.item_bottom(&i.id))
            .collect()
    }

    /// The item in the gripper now.
    pub fn held(&mut self) -> Option<String> {
        self.robot.held_item()
    }

    /// The location (row id or buffer id) an item stands in now.
    pub fn item_location(&self, item: &str) -> Option<String> {
        self.item_bottom(item).and_then(|p| self.world.locate(p))
    }

    /// Where every item is now (row id, buffer id, or `None`).
    pub fn final_locations(&self) -> BTreeMap<String, Option<String>> {
        self.world
            .items
            .iter()
            .map(|i| (i.id.clone(), self.item_location(&i.id)))
            .collect()
    }

    /// The motion trace sampled so far.
    pub fn trace(&self) -> &[TraceSample] {
        &self.trace
    }

    /// The navigation map as the robot knows it now.
    pub fn known_map(&self) -> &OccupancyGrid {
        &self.known
    }

    fn fail(&mut self, kind: FailureKind, detail: String, observation: Observation) {
        self.failure = Some(Diagnosis {
            kind,
            detail,
            observation,
        });
    }

    /// Records a driver error as the failure, classified.
    fn fail_driver(&mut self, what: &str, e: &DriverError) {
        let kind = classify(e);
        self.fail(kind, format!("{what}: {e}"), Observation::default());
    }

    /// Whether a truly blocked cell, active now and not yet known, lies at world (x, y).
    fn newly_blocked_at(&self, x: f64, y: f64) -> Option<Cell> {
        let c = self.known.cell_of(x, y)?;
        (self.robot.cell_blocked(c, self.action_no) && !self.known.occupied(c.0 as i64, c.1 as i64))
            .then_some(c)
    }

    fn learn_blocked(&mut self, c: Cell) {
        let w = self.known.width;
        if let Some(v) = self.known.cells.get_mut(c.1 * w + c.0) {
            *v = true;
        }
    }

    /// A drive was granted along `samples` (the cell under the base every 5 cm).
    pub(crate) fn drive_granted(&mut self, samples: Vec<Cell>) {
        self.drive = samples;
        self.drive_at = 0;
    }

    /// Tells traffic control which cells of the granted drive the base has left for good
    /// (those behind it that the rest of the drive does not enter again).
    fn progress(&mut self) {
        if self.drive.is_empty() || self.traffic.is_none() {
            return;
        }
        let Ok(st) = self.robot().state() else { return };
        let Some(here) = self.known.cell_of(st.base.x, st.base.y) else {
            return;
        };
        let Some(k) = (self.drive_at..self.drive.len()).find(|&k| self.drive[k] == here) else {
            return;
        };
        if k == self.drive_at {
            return;
        }
        let ahead = &self.drive[k..];
        let mut left: Vec<Cell> = Vec::new();
        for &c in &self.drive[self.drive_at..k] {
            if !ahead.contains(&c) && !left.contains(&c) {
                left.push(c);
            }
        }
        self.drive_at = k;
        if k + 1 >= self.drive.len() {
            self.drive.clear();
        }
        if !left.is_empty()
            && let Some(t) = self.traffic.as_mut()
        {
            t.passed(st.time, &left);
        }
    }

    fn sample(&mut self) {
        let Ok(st) = self.robot().state() else { return };
        if st.time - self.last_sample >= TRACE_DT - 1e-9 {
            self.last_sample = st.time;
            self.trace.push(TraceSample {
                t: st.time,
                base: [st.base.x, st.base.y, st.base.theta],
                q: st.q,
                qd: st.qd,
            });
        }
    }

    /// What the robot's own state says the knowledge must hold: the gripper's content and
    /// the location the base stands at.
    fn reconcile(&mut self) -> Observation {
        let mut obs = Observation::default();
        let r = self.robot_id.clone();
        let Ok(st) = self.robot().state() else {
            return obs;
        };
        let held = self.held();
        let items: Vec<String> = self.world.items.iter().map(|i| i.id.clone()).collect();
        match held {
            Some(h) => {
                obs.remove.push(("hand-empty".into(), vec![r.clone()]));
                for i in &items {
                    if *i != h {
                        obs.remove
                            .push(("holding".into(), vec![r.clone(), i.clone()]));
                    }
                }
                for l in self.world.locations.keys() {
                    obs.remove
                        .push(("item-at".into(), vec![h.clone(), l.clone()]));
                }
                obs.add.push(("holding".into(), vec![r.clone(), h]));
            }
            None => {
                for i in &items {
                    obs.remove
                        .push(("holding".into(), vec![r.clone(), i.clone()]));
                }
                obs.add.push(("hand-empty".into(), vec![r.clone()]));
            }
        }
        if let Some(at) = self.location_of_base(&st) {
            for l in self.world.locations.keys() {
                if *l != at {
                    obs.remove
                        .push(("robot-at".into(), vec![r.clone(), l.clone()]));
                }
            }
            obs.add.push(("robot-at".into(), vec![r, at]));
        }
        obs
    }

    fn location_of_base(&self, st: &RobotState) -> Option<String> {
        let near = |l: &Location| (l.stand[0] - st.base.x).hypot(l.stand[1] - st.base.y) < 0.15;
        if let Some(g) = self
            .nav_goal
            .as_ref()
            .and_then(|g| self.world.locations.get(g))
            && near(g)
        {
            return Some(g.id.clone());
        }
        self.world
            .locations
            .values()
            .filter(|l| (l.stand[0] - st.base.x).hypot(l.stand[1] - st.base.y) < 0.15)
            .min_by(|a, b| {
                let da = (a.stand[0] - st.base.x).hypot(a.stand[1] - st.base.y);
                let db = (b.stand[0] - st.base.x).hypot(b.stand[1] - st.base.y);
                da.total_cmp(&db)
            })
            .map(|l| l.id.clone())
    }
}

/// The failure kind of a driver error.
pub fn classify(e: &DriverError) -> FailureKind {
    match e {
        DriverError::ProtectiveStop => FailureKind::ProtectiveStop,
        DriverError::Disconnected { .. } | DriverError::Io(_) => FailureKind::ConnectionLost,
        DriverError::Timeout { .. } => FailureKind::Timeout,
        _ => FailureKind::Skill,
    }
}

/// What a look at one row saw: for each slot with a product in it, the item the robot's own
/// tracking puts there (`None`: a product it cannot name) and whether it stands upright.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RowScan {
    /// (slot, item, upright) for every slot where a product was seen.
    pub seen: Vec<(usize, Option<String>, bool)>,
}

/// A camera on the robot: looks at row `row` of the store as it is now (`world`: the rows'
/// contents and the items' orientation as the robot has left them) and reports what it sees.
pub type Scanner = Box<dyn FnMut(&World, &str) -> Result<RowScan, String>>;

/// The shared handle the nodes hold.
pub type Shared = Rc<RefCell<StoreCtx>>;

/// The world's items that are present, as boxes (centre, size).
fn present_items(world: &World) -> Vec<PlacedItem> {
    world
        .items
        .iter()
        .filter(|i| i.present)
        .map(|it| PlacedItem {
            id: it.id.clone(),
            centre: [
                it.position[0],
                it.position[1],
                it.position[2] + it.size[2] / 2.0,
            ],
            size: it.size,
        })
        .collect()
}

/// The [`SkillSet`] of a store run: the package's trees over the store
/// nodes, the robot stepped between ticks, failures diagnosed from what the robot sees.
pub struct StoreSkills {
    ctx: Shared,
    trees: ActionTrees,
    dt: Duration,
    interrupt: Option<Interrupt>,
}

impl StoreSkills {
    /// Skills for `domain`'s actions on the shared context, their trees from `trees` (a
    /// package's tree files), ticking every `dt`.
    pub fn new(
        ctx: Shared,
        domain: &crate::planner::ast::Domain,
        trees: &super::exec::TreeFiles,
        dt: Duration,
    ) -> Result<Self, ExecError> {
        let mut factory = super::bt::Factory::with_builtins();
        register_store_nodes(&mut factory, &ctx);
        Ok(StoreSkills {
            ctx,
            trees: ActionTrees::new(factory, domain, trees, Default::default())?,
            dt,
            interrupt: None,
        })
    }

    /// Stops the execution when `interrupt` is raised (checked before every action and
    /// between ticks, at the robot's time): the running skill is halted and the robot brought
    /// to a standstill ([`stand_still`]); the gripper stays as it is.
    pub fn with_interrupt(mut self, interrupt: Interrupt) -> Self {
        self.interrupt = Some(interrupt);
        self
    }

    /// The shared context.
    pub fn ctx(&self) -> &Shared {
        &self.ctx
    }
}

/// How often and how far apart [`StoreSkills`] tries to unlock a protective stop (a
/// controller refuses within 5 s of the stop: 30 tries 0.5 s apart) and to reach a lost link.
const UNLOCK_TRIES: usize = 30;
const UNLOCK_POLL: Duration = Duration::from_millis(500);
const RECONNECT_TRIES: usize = 50;

impl StoreCtx {
    /// Plan action number `action_no + 1` starts: the world learns it (faults counted in
    /// actions fire there), the last failure is forgotten.
    fn start_action(&mut self) {
        self.action_no += 1;
        self.failure = None;
        let n = self.action_no;
        self.robot.action_started(n);
    }

    /// Unlocks a protective stop: whether the robot is out of it.
    fn unlock(&mut self) -> bool {
        for _ in 0..UNLOCK_TRIES {
            let stopped = self
                .robot()
                .state()
                .map(|s| s.safety_mode == SafetyMode::ProtectiveStop)
                .unwrap_or(true);
            if !stopped || self.robot().recover().is_ok() {
                return true;
            }
            let _ = self.robot().wait(UNLOCK_POLL);
        }
        false
    }

    /// Waits for a lost link: whether the robot answers again.
    fn reconnect(&mut self) -> bool {
        for _ in 0..RECONNECT_TRIES {
            if self.robot().state().is_ok() {
                return true;
            }
            std::thread::yield_now();
            let pause = self.robot.link_retry_delay();
            if !pause.is_zero() {
                std::thread::sleep(pause);
            }
        }
        false
    }
}

impl SkillSet for StoreSkills {
    fn tree(&mut self, step: &PlanStep) -> Result<Tree, ExecError> {
        self.trees.check(step)?;
        self.ctx.borrow_mut().start_action();
        self.trees.tree(step)
    }

    fn advance(&mut self) -> Result<(), String> {
        self.trees.advance(self.dt);
        let mut c = self.ctx.borrow_mut();
        let r = c.robot().wait(self.dt).map_err(|e| e.to_string());
        match &r {
            Err(e) => c.fail(
                FailureKind::ConnectionLost,
                format!("robot link: {e}"),
                Observation::default(),
            ),
            Ok(()) => {
                c.sample();
                c.progress();
            }
        }
        r
    }

    fn take_observations(&mut self) -> Observation {
        std::mem::take(&mut self.ctx.borrow_mut().observations)
    }

    fn diagnose(&mut self, _step: &PlanStep, outcome: Outcome<'_>) -> Diagnosis {
        let mut c = self.ctx.borrow_mut();
        let _ = c.robot().stop_j(4.0);
        match c.failure.take() {
            Some(d) => d,
            None => {
                let mut d = default_diagnosis(outcome);
                let text = d.detail.to_lowercase();
                if text.contains("protective stop") {
                    d.kind = FailureKind::ProtectiveStop;
                } else if text.contains("disconnect") || text.contains("connection") {
                    d.kind = FailureKind::ConnectionLost;
                }
                d
            }
        }
    }

    fn recover(&mut self, kind: FailureKind) -> Result<bool, ExecError> {
        let mut c = self.ctx.borrow_mut();
        let ok = match kind {
            FailureKind::ProtectiveStop => c.unlock(),
            FailureKind::ConnectionLost => c.reconnect(),
            _ => true,
        };
        if ok {
            let obs = c.reconcile();
            c.observations.extend(obs);
        }
        Ok(ok)
    }

    fn interrupted(&mut self) -> Option<String> {
        let i = self.interrupt.clone()?;
        let t = self.time();
        i.check(t)
    }

    fn stand_still(&mut self) -> Result<(), String> {
        stand_still(self.ctx.borrow_mut().robot())
    }

    fn time(&mut self) -> f64 {
        let mut c = self.ctx.borrow_mut();
        // robot time; while the link is down, the last time seen
        if let Ok(t) = c.robot().state().map(|s| s.time) {
            c.last_time = t;
        }
        c.last_time
    }
}
