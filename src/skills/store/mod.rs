//! # store: the skill library on the `Robot` trait
//!
//! The behaviour-tree nodes that carry out the PDDL actions in a store — `NavigateTo`,
//! `PickUp`, `PutDown`, `Realign`, `ScanRow` ([`register_store_nodes`]) — written once against
//! [`crate::drivers::Robot`], so they run on the in-process kinematic mock, the native
//! RTDE client or ur_rtde alike. [`StoreSkills`] is the [`SkillSet`] the executor
//! ([`super::exec`]) drives: it builds each action's tree from [`super::exec::ACTION_TREES`],
//! lets simulated (or real) time pass between ticks, injects the scenario's `faults:` into the
//! mock, explains failures from what the robot sees, and recovers (unlock a protective stop,
//! wait out a dropped connection).
//!
//! Where the backend does not know the items (a real UR over RTDE, or `shelfbot mock-ur`), the
//! items are tracked here: an item is grasped when the fingers close at its grasp point and
//! stays where the fingers open.
//!
//! May depend on: drivers (the `Robot` trait, the mock), skills::{bt, exec, motion}, scenario
//! (store geometry), planner (plan steps).

pub mod geometry;
mod nodes;
mod snapshot;

pub use nodes::register_store_nodes;
pub use snapshot::{stand_still, ItemSnapshot, StoreSnapshot, STILL_QD, STILL_TIMEOUT, STOP_DECEL};

use super::bt::{Blackboard, Factory, ManualClock};
use super::exec::{
    default_diagnosis, Diagnosis, ExecError, FailureKind, Interrupt, Observation, Outcome,
    SkillSet, ACTION_TREES,
};
use crate::drivers::mock::{Fault, MockRobot};
use crate::drivers::{BasePose, Error as DriverError, Joints, Robot, RobotState, SafetyMode};
use crate::planner::PlanStep;
use crate::scenario::{FaultSpec, Scenario};
use crate::skills::motion::nav::{Cell, OccupancyGrid};
use crate::world::{Orientation, World};
use nalgebra::Isometry3;
use serde::Serialize;
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::rc::Rc;
use std::time::Duration;

/// The robot behind the skills.
pub enum Backend {
    /// The in-process kinematic mock: it knows the items (grasps, drops) and takes faults.
    Mock(Box<MockRobot>),
    /// Any other [`Robot`] (RTDE client, ur_rtde): items are tracked by the skills.
    Remote(Box<dyn Robot>),
}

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

/// The skills' shared state: the robot, the store geometry, item tracking, the navigation map
/// as the robot knows it, the injected faults.
pub struct StoreCtx {
    /// Store geometry (rows, slots, locations, map).
    pub world: World,
    backend: Backend,
    /// Bottom centres of items the backend does not track (Remote).
    tracked: BTreeMap<String, [f64; 3]>,
    tracked_held: Option<String>,
    /// How each item stands now.
    orientation: BTreeMap<String, Orientation>,
    /// The map as the robot knows it (static map plus obstacles it has met).
    known: OccupancyGrid,
    /// Cells that really are blocked, from which action on (faults).
    blocked: Vec<(Cell, usize)>,
    grasp_slips: Vec<(String, usize)>,
    stops: Vec<(usize, f64)>,
    drops: Vec<(f64, usize, bool)>,
    /// Items taken away when an action starts.
    vanish: Vec<(String, usize)>,
    /// Plan actions started so far over the run (1-based number of the current one).
    action_no: usize,
    pick_attempts: BTreeMap<String, usize>,
    closes: usize,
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
}

/// Seconds between trace samples.
const TRACE_DT: f64 = 0.1;

impl StoreCtx {
    /// The skills' state for `scenario` on `backend`. On the mock, the scenario's items are
    /// put into its world (items with a `missing-item` fault are left out) and the robot is
    /// placed at its start, arm stowed.
    pub fn new(scenario: &Scenario, backend: Backend) -> Self {
        let world = scenario.world.clone();
        let mut backend = backend;
        let start = world
            .locations
            .get(&format!("{}-start", scenario.spec.robot.id))
            .map_or([0.0; 3], |l| l.stand);
        let mut tracked = BTreeMap::new();
        if let Backend::Mock(m) = &mut backend {
            m.set_base(BasePose {
                x: start[0],
                y: start[1],
                theta: start[2],
            });
            m.set_q(geometry::STOW);
        }
        for it in world.items.iter().filter(|i| i.present) {
            match &mut backend {
                Backend::Mock(m) => {
                    let c = [
                        it.position[0],
                        it.position[1],
                        it.position[2] + it.size[2] / 2.0,
                    ];
                    m.add_item(&it.id, c, it.size);
                }
                Backend::Remote(_) => {
                    tracked.insert(it.id.clone(), it.position);
                }
            }
        }
        let mut ctx = StoreCtx {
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
            backend,
            tracked,
            tracked_held: None,
            blocked: Vec::new(),
            grasp_slips: Vec::new(),
            stops: Vec::new(),
            drops: Vec::new(),
            vanish: Vec::new(),
            action_no: 0,
            pick_attempts: BTreeMap::new(),
            closes: 0,
            failure: None,
            observations: Observation::default(),
            trace: Vec::new(),
            last_sample: f64::NEG_INFINITY,
            robot_id: scenario.spec.robot.id.clone(),
            nav_goal: None,
            last_time: 0.0,
            scanner: None,
        };
        for f in &scenario.spec.faults {
            match f {
                FaultSpec::GraspSlip { item, attempt } => {
                    ctx.grasp_slips.push((item.value.clone(), *attempt))
                }
                FaultSpec::BlockedCell { cell, from_action } => ctx
                    .blocked
                    .push(((cell.value[0], cell.value[1]), *from_action)),
                FaultSpec::ProtectiveStop { action, after } => {
                    ctx.stops.push((action.value, *after))
                }
                FaultSpec::ConnectionDrop { time, calls } => ctx.drops.push((*time, *calls, false)),
                FaultSpec::MissingItem { item, from_action } => {
                    if *from_action > 0 {
                        ctx.vanish.push((item.value.clone(), *from_action));
                    }
                }
            }
        }
        ctx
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
        match &mut self.backend {
            Backend::Mock(m) => m,
            Backend::Remote(r) => r.as_mut(),
        }
    }

    /// The mock, when the backend is one.
    pub fn mock(&mut self) -> Option<&mut MockRobot> {
        match &mut self.backend {
            Backend::Mock(m) => Some(m),
            Backend::Remote(_) => None,
        }
    }

    /// World pose of the arm's base.
    pub fn arm_base_world(&mut self) -> Result<Isometry3<f64>, DriverError> {
        if let Backend::Mock(m) = &self.backend {
            return Ok(m.arm_base_world());
        }
        let b = self.robot().state()?.base;
        let m = geometry::ARM_MOUNT;
        Ok(Isometry3::new(
            nalgebra::Vector3::new(b.x, b.y, 0.0),
            nalgebra::Vector3::z() * b.theta,
        ) * Isometry3::translation(m[0], m[1], m[2]))
    }

    /// World pose of the finger point (the grasp centre between the fingers).
    pub fn finger_world(&mut self) -> Result<Isometry3<f64>, DriverError> {
        if let Backend::Mock(m) = &self.backend {
            return Ok(m.tcp_world_iso());
        }
        let base = self.arm_base_world()?;
        let tcp = self.robot().state()?.tcp_pose;
        // a controller reports the flange when no TCP offset is set: add the gripper
        Ok(base
            * crate::math::pose_from_ur(&tcp)
            * Isometry3::translation(0.0, 0.0, geometry::TOOL_LENGTH))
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
        match &self.backend {
            Backend::Mock(m) => m.item_position(item).map(|c| [c[0], c[1], c[2] - h / 2.0]),
            Backend::Remote(_) => self.tracked.get(item).copied(),
        }
    }

    /// The item in the gripper now.
    pub fn held(&mut self) -> Option<String> {
        match &mut self.backend {
            Backend::Mock(m) => m.state().ok().and_then(|s| s.gripper.holding),
            Backend::Remote(_) => self.tracked_held.clone(),
        }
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
        self.blocked
            .iter()
            .find(|(b, from)| *b == c && self.action_no >= *from)
            .filter(|(b, _)| !self.known.occupied(b.0 as i64, b.1 as i64))
            .map(|(b, _)| *b)
    }

    fn learn_blocked(&mut self, c: Cell) {
        let w = self.known.width;
        if let Some(v) = self.known.cells.get_mut(c.1 * w + c.0) {
            *v = true;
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
        let near = |l: &crate::world::Location| {
            (l.stand[0] - st.base.x).hypot(l.stand[1] - st.base.y) < 0.15
        };
        if let Some(g) = self
            .nav_goal
            .as_ref()
            .and_then(|g| self.world.locations.get(g))
        {
            if near(g) {
                return Some(g.id.clone());
            }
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

/// The [`SkillSet`] of a store run: trees from [`ACTION_TREES`] over the store nodes, the
/// robot stepped between ticks, faults injected, failures diagnosed from what the robot sees.
pub struct StoreSkills {
    ctx: Shared,
    factory: Factory,
    params: BTreeMap<String, Vec<String>>,
    clock: Rc<ManualClock>,
    dt: Duration,
    interrupt: Option<Interrupt>,
}

impl StoreSkills {
    /// Skills for `domain`'s actions on the shared context, ticking every `dt`.
    pub fn new(
        ctx: Shared,
        domain: &crate::planner::ast::Domain,
        dt: Duration,
    ) -> Result<Self, ExecError> {
        let mut factory = Factory::with_builtins();
        register_store_nodes(&mut factory, &ctx);
        factory.register_xml("ACTION_TREES", ACTION_TREES)?;
        let params = domain
            .actions
            .iter()
            .map(|a| {
                (
                    a.name.name.clone(),
                    a.params.iter().map(|p| p.name.name.clone()).collect(),
                )
            })
            .collect();
        Ok(StoreSkills {
            ctx,
            factory,
            params,
            clock: Rc::new(ManualClock::default()),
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

impl SkillSet for StoreSkills {
    fn tree(&mut self, step: &PlanStep) -> Result<super::bt::Tree, ExecError> {
        let params = self
            .params
            .get(&step.action)
            .ok_or_else(|| ExecError::NoSkill {
                action: step.action.clone(),
                reason: "not an action of the domain".into(),
            })?;
        if !self.factory.tree_ids().contains(&step.action) {
            return Err(ExecError::NoSkill {
                action: step.action.clone(),
                reason: "no subtree in ACTION_TREES".into(),
            });
        }
        {
            let mut c = self.ctx.borrow_mut();
            c.action_no += 1;
            c.failure = None;
            let n = c.action_no;
            let stops: Vec<f64> = c
                .stops
                .iter()
                .filter(|(a, _)| *a == n)
                .map(|(_, after)| *after)
                .collect();
            let gone: Vec<String> = c
                .vanish
                .iter()
                .filter(|(_, a)| *a == n)
                .map(|(i, _)| i.clone())
                .collect();
            for i in gone {
                tracing::info!(item = %i, action = n, "fault: item taken away");
                match &mut c.backend {
                    Backend::Mock(m) => {
                        m.remove_item(&i);
                    }
                    Backend::Remote(_) => {
                        c.tracked.remove(&i);
                    }
                }
            }
            if let Some(m) = c.mock() {
                let now = m.time();
                for after in stops {
                    tracing::info!(action = n, after, "fault: protective stop");
                    m.inject(Fault::ProtectiveStopAt { time: now + after });
                }
            }
        }
        let bb = Blackboard::new();
        for (p, a) in params.iter().zip(&step.args) {
            bb.set_named(p, a.clone());
        }
        let clock: Rc<dyn super::bt::Clock> = self.clock.clone();
        Ok(self.factory.create_tree(&step.action, bb, clock)?)
    }

    fn advance(&mut self) -> Result<(), String> {
        self.clock.advance(self.dt);
        let mut c = self.ctx.borrow_mut();
        let dt = self.dt;
        if let Some(m) = c.mock() {
            let now = m.time();
            let mut inject = Vec::new();
            for d in c.drops.iter_mut().filter(|d| !d.2 && now >= d.0) {
                d.2 = true;
                inject.push(d.1);
            }
            if let Some(m) = c.mock() {
                for calls in inject {
                    tracing::info!(time = now, calls, "fault: connection drop");
                    m.inject(Fault::Disconnect { calls });
                }
            }
        }
        let r = c.robot().wait(dt).map_err(|e| e.to_string());
        if r.is_err() {
            if let Err(e) = &r {
                c.fail(
                    FailureKind::ConnectionLost,
                    format!("robot link: {e}"),
                    Observation::default(),
                );
            }
        } else {
            c.sample();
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
        let poll = Duration::from_millis(500);
        let ok = match kind {
            FailureKind::ProtectiveStop => {
                // A controller refuses the unlock within 5 s of the stop: retry for 15 s.
                let mut ok = false;
                for _ in 0..30 {
                    let stopped = c
                        .robot()
                        .state()
                        .map(|s| s.safety_mode == SafetyMode::ProtectiveStop)
                        .unwrap_or(true);
                    if !stopped {
                        ok = true;
                        break;
                    }
                    if c.robot().recover().is_ok() {
                        ok = true;
                        break;
                    }
                    let _ = c.robot().wait(poll);
                }
                ok
            }
            FailureKind::ConnectionLost => {
                let mut ok = false;
                for _ in 0..50 {
                    if c.robot().state().is_ok() {
                        ok = true;
                        break;
                    }
                    std::thread::yield_now();
                    if !matches!(c.backend, Backend::Mock(_)) {
                        std::thread::sleep(Duration::from_millis(200));
                    }
                }
                ok
            }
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

#[cfg(test)]
mod tests;
