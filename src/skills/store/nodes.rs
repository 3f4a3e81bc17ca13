//! The store skill nodes: each a stateful action that plans a short list of stages (gripper,
//! joint moves, base path, checks) when it starts, runs them on the robot one after the other
//! as the robot settles, and stops the robot when halted. The nodes see the robot only
//! through [`crate::drivers::Robot`] and [`crate::drivers::items::ItemWorld`].
//!
//! May depend on: drivers (the traits), skills::{bt, exec, motion}, world (store geometry:
//! `Orientation`).

use super::geometry::{
    grasp_pose, ik_chain, offset, turn_about_tool, HOVER, LIFT, PRE_GRASP, STOW,
};
use super::{RowScan, Shared, StoreCtx};
use crate::drivers::{BasePose, GripperCommand, Joints, RobotState, SafetyMode};
use crate::skills::bt::{BtError, Factory, Ports, StatefulAction, Status};
use crate::skills::exec::{FailureKind, Observation};
use crate::skills::motion::nav::{plan_path, smooth_path, Cell, OccupancyGrid};
use crate::world::Orientation;
use nalgebra::{Isometry3, Vector3};
use std::collections::BTreeMap;
use std::time::Duration;

/// Joint speed and acceleration for arm moves (rad/s, rad/s²).
const ARM_SPEED: f64 = 1.0;
const ARM_ACCEL: f64 = 1.4;
/// Base speed (m/s).
const BASE_SPEED: f64 = 0.5;
/// How far ahead along its path the base sees an obstacle (m).
const LOOKAHEAD: f64 = 1.0;
/// Grip force (N).
const GRIP_FORCE: f64 = 40.0;

/// One stage of a skill.
#[derive(Debug, Clone)]
enum Stage {
    MoveJ(Joints),
    Base(Vec<BasePose>),
    Open,
    /// Close on `item`; fails (grasp slip) when the gripper does not hold it.
    Close(String),
    /// Release `item`: open, then the item stands at `at` with orientation `orientation`.
    Release {
        item: String,
        at: String,
        orientation: Orientation,
    },
}

/// A skill: stages run in order; a stage that starts a motion is done when the robot settles.
struct Staged {
    ctx: Shared,
    name: &'static str,
    stages: Vec<Stage>,
    next: usize,
    /// The stage under way waits for the robot to settle.
    waiting: bool,
    /// The base path of the stage under way (for the obstacle look-ahead).
    path: Vec<BasePose>,
    /// Simulated seconds the current stage may take.
    budget: f64,
    started_at: f64,
}

fn node_err(node: &str, message: String) -> BtError {
    BtError::Node {
        node: node.into(),
        message,
    }
}

impl Staged {
    fn new(ctx: Shared, name: &'static str) -> Self {
        Staged {
            ctx,
            name,
            stages: Vec::new(),
            next: 0,
            waiting: false,
            path: Vec::new(),
            budget: 120.0,
            started_at: 0.0,
        }
    }

    /// Fails the node with `kind`: the context keeps the diagnosis.
    fn fail(
        &self,
        c: &mut StoreCtx,
        kind: FailureKind,
        detail: String,
        obs: Observation,
    ) -> Status {
        tracing::warn!(node = self.name, ?kind, %detail, "skill failed");
        c.fail(kind, detail, obs);
        Status::Failure
    }

    /// [`Self::fail`] as a [`NoStart`], with nothing observed.
    fn refuse(&self, c: &mut StoreCtx, kind: FailureKind, detail: String) -> NoStart {
        NoStart::Done(self.fail(c, kind, detail, Observation::default()))
    }

    /// The robot's state; unreadable, a node error.
    fn state(&self, c: &mut StoreCtx) -> Result<RobotState, BtError> {
        c.robot()
            .state()
            .map_err(|e| node_err(self.name, e.to_string()))
    }

    /// The arm's base frame in the world; unknown, a node error.
    fn arm_base(&self, c: &mut StoreCtx) -> Result<Isometry3<f64>, BtError> {
        c.robot
            .arm_base_pose()
            .map_err(|e| node_err(self.name, e.to_string()))
    }

    /// The gripper must hold `item`: else a grasp slip (it was lost on the way).
    fn expect_held(&self, c: &mut StoreCtx, item: &str) -> Result<(), NoStart> {
        if c.held().as_deref() == Some(item) {
            return Ok(());
        }
        let h = c.held();
        Err(self.refuse(
            c,
            FailureKind::GraspSlip,
            format!("{}: the gripper holds {h:?}, not `{item}`", self.name),
        ))
    }

    /// Runs stages until one is under way or all are done.
    fn step(&mut self) -> Result<Status, BtError> {
        let ctx = self.ctx.clone();
        let mut c = ctx.borrow_mut();
        loop {
            if self.waiting {
                if let Some(status) = self.watch(&mut c) {
                    return Ok(status);
                }
                self.waiting = false;
                self.path.clear();
            }
            let Some(stage) = self.stages.get(self.next).cloned() else {
                return Ok(Status::Success);
            };
            self.next += 1;
            self.started_at = c.robot().state().map(|s| s.time).unwrap_or(0.0);
            match self.begin(&mut c, &stage) {
                Ok(true) => {
                    self.waiting = true;
                    return Ok(Status::Running);
                }
                Ok(false) => continue,
                Err(status) => return Ok(status),
            }
        }
    }

    /// The stage under way, watched: `None` once the robot has settled; else the node's status
    /// (still running, or failed on a protective stop, an obstacle ahead or a timeout).
    fn watch(&mut self, c: &mut StoreCtx) -> Option<Status> {
        let st = match c.robot().state() {
            Ok(s) => s,
            Err(e) => {
                c.fail_driver(self.name, &e);
                return Some(Status::Failure);
            }
        };
        if st.safety_mode == SafetyMode::ProtectiveStop {
            return Some(self.fail(
                c,
                FailureKind::ProtectiveStop,
                format!("{}: the arm went into a protective stop", self.name),
                Observation::default(),
            ));
        }
        if !self.path.is_empty()
            && let Some(cell) = self.obstacle_ahead(c, &st.base)
        {
            let _ = c.robot().move_base(&[], BASE_SPEED);
            c.learn_blocked(cell);
            return Some(self.fail(
                c,
                FailureKind::AisleBlocked,
                format!(
                    "{}: the aisle is blocked at cell ({}, {}); the base stopped at ({:.2}, {:.2})",
                    self.name, cell.0, cell.1, st.base.x, st.base.y
                ),
                Observation::default(),
            ));
        }
        if !st.moving {
            return None;
        }
        if st.time - self.started_at > self.budget {
            return Some(self.fail(
                c,
                FailureKind::Timeout,
                format!("{}: motion did not finish in {} s", self.name, self.budget),
                Observation::default(),
            ));
        }
        Some(Status::Running)
    }

    /// Starts `stage`: `Ok(true)` when it set the robot moving (wait for it to settle),
    /// `Ok(false)` when it is done at once, `Err` with the node's status when it failed.
    fn begin(&mut self, c: &mut StoreCtx, stage: &Stage) -> Result<bool, Status> {
        let r = match stage {
            Stage::MoveJ(q) => c.robot().move_j(q, ARM_SPEED, ARM_ACCEL).map(|_| true),
            Stage::Base(w) => {
                self.path = w.clone();
                c.robot().move_base(w, BASE_SPEED).map(|_| true)
            }
            Stage::Open => c.robot().gripper(GripperCommand::Open).map(|_| false),
            Stage::Close(item) => {
                let attempt = {
                    let a = c.pick_attempts.entry(item.clone()).or_insert(0);
                    *a += 1;
                    *a
                };
                c.robot.grasp_started(item, attempt);
                let r = c
                    .robot()
                    .gripper(GripperCommand::Close { force: GRIP_FORCE });
                if r.is_ok() {
                    self.after_close(c, item)?;
                }
                r.map(|_| false)
            }
            Stage::Release {
                item,
                at,
                orientation,
            } => {
                let r = c.robot().gripper(GripperCommand::Open);
                if r.is_ok() {
                    self.after_release(c, item, at, *orientation)?;
                }
                r.map(|_| false)
            }
        };
        r.map_err(|e| {
            c.fail_driver(self.name, &e);
            Status::Failure
        })
    }

    /// After a close: the gripper must hold `item` (a slip is a failure; the item stays).
    fn after_close(&self, c: &mut StoreCtx, item: &str) -> Result<(), Status> {
        if c.held().as_deref() == Some(item) {
            return Ok(());
        }
        let _ = c.robot().gripper(GripperCommand::Open);
        let still = c.item_location(item);
        Err(self.fail(
            c,
            FailureKind::GraspSlip,
            format!(
                "{}: the gripper closed on nothing; `{item}` is still at {}",
                self.name,
                still.as_deref().unwrap_or("no known place")
            ),
            Observation::default(),
        ))
    }

    /// After an open: the item stands where it was released, on the side it was put down on,
    /// and must be at `at`.
    fn after_release(
        &self,
        c: &mut StoreCtx,
        item: &str,
        at: &str,
        orientation: Orientation,
    ) -> Result<(), Status> {
        c.orientation.insert(item.to_string(), orientation);
        let size = c.size_now(item);
        c.robot.reshape_item(item, size);
        let now = c.item_location(item);
        if now.as_deref() != Some(at) {
            return Err(self.fail(
                c,
                FailureKind::Skill,
                format!(
                    "{}: released `{item}` but it stands at {}, not `{at}`",
                    self.name,
                    now.as_deref().unwrap_or("no known place")
                ),
                Observation::default(),
            ));
        }
        Ok(())
    }

    /// A newly blocked cell on the path within the look-ahead.
    fn obstacle_ahead(
        &self,
        c: &StoreCtx,
        base: &BasePose,
    ) -> Option<crate::skills::motion::nav::Cell> {
        let mut prev = (base.x, base.y);
        let mut left = LOOKAHEAD;
        // waypoints not yet reached: from the nearest one onwards
        let start = self
            .path
            .iter()
            .enumerate()
            .min_by(|a, b| {
                let da = (a.1.x - base.x).hypot(a.1.y - base.y);
                let db = (b.1.x - base.x).hypot(b.1.y - base.y);
                da.total_cmp(&db)
            })
            .map_or(0, |(k, _)| k);
        for w in &self.path[start..] {
            let seg = (w.x - prev.0).hypot(w.y - prev.1);
            let n = ((seg.min(left) / 0.05).ceil() as usize).max(1);
            for k in 0..=n {
                let s = (k as f64 * 0.05).min(seg.min(left));
                let t = if seg > 1e-9 { s / seg } else { 0.0 };
                let (x, y) = (prev.0 + (w.x - prev.0) * t, prev.1 + (w.y - prev.1) * t);
                if let Some(cell) = c.newly_blocked_at(x, y) {
                    return Some(cell);
                }
            }
            left -= seg;
            if left <= 0.0 {
                break;
            }
            prev = (w.x, w.y);
        }
        None
    }

    /// Starts `stages` from the first.
    fn run(&mut self, stages: Vec<Stage>) -> Result<Status, BtError> {
        self.stages = stages;
        self.next = 0;
        self.step()
    }

    /// Joint targets for `poses` from `q`; an unreachable pose fails the skill (Skill kind).
    fn chain(
        &self,
        c: &mut StoreCtx,
        item: &str,
        base: &Isometry3<f64>,
        poses: &[Isometry3<f64>],
        q: &Joints,
    ) -> Result<Vec<Joints>, NoStart> {
        ik_chain(base, poses, q).map_err(|e| {
            self.refuse(
                c,
                FailureKind::Skill,
                format!("{} `{item}`: {e}", self.name),
            )
        })
    }

    fn halt(&mut self) {
        let mut c = self.ctx.borrow_mut();
        let _ = c.robot().stop_j(4.0);
        let _ = c.robot().move_base(&[], BASE_SPEED);
        self.waiting = false;
    }
}

/// Why a skill does not run stages: it ended at once (failed, with the diagnosis in the
/// context, or had nothing to do), or the tree engine failed.
enum NoStart {
    Done(Status),
    Error(BtError),
}

impl From<BtError> for NoStart {
    fn from(e: BtError) -> Self {
        NoStart::Error(e)
    }
}

/// A store skill: it plans its stages when it starts; running and halting are the same for
/// every skill (the stages run as the robot settles; a halt stops the robot: [`SkillNode`]).
trait Skill {
    /// The stages that carry out the skill with these ports, planned from the robot's state.
    fn plan(&self, s: &Staged, ports: &Ports) -> Result<Vec<Stage>, NoStart>;
}

/// A skill as a tree node: its plan run as [`Staged`] stages.
struct SkillNode<K> {
    skill: K,
    s: Staged,
}

impl<K: Skill> StatefulAction for SkillNode<K> {
    fn on_start(&mut self, p: &Ports, _now: Duration) -> Result<Status, BtError> {
        match self.skill.plan(&self.s, p) {
            Ok(stages) => self.s.run(stages),
            Err(NoStart::Done(status)) => Ok(status),
            Err(NoStart::Error(e)) => Err(e),
        }
    }
    fn on_running(&mut self, _p: &Ports, _now: Duration) -> Result<Status, BtError> {
        self.s.step()
    }
    fn on_halted(&mut self, _p: &Ports) {
        self.s.halt()
    }
}

fn port(p: &Ports, name: &str) -> Result<String, BtError> {
    p.get::<String>(name)
}

/// The base path to a location's stand point, granted by the fleet's traffic control when
/// there is one: the robot then waits (robot time) for the cells it will sweep, planning
/// around cells other robots hold.
fn granted_path(c: &mut StoreCtx, goal: &str) -> Result<Vec<BasePose>, String> {
    let Some(mut traffic) = c.traffic.take() else {
        return base_path(c, goal, &[]);
    };
    let r = negotiate(c, traffic.as_mut(), goal);
    c.traffic = Some(traffic);
    r
}

/// Asks `traffic` for a path to `goal` until it grants one (or stops the robot).
fn negotiate(
    c: &mut StoreCtx,
    traffic: &mut dyn super::Traffic,
    goal: &str,
) -> Result<Vec<BasePose>, String> {
    let mut avoid: Vec<Cell> = Vec::new();
    loop {
        let path = match base_path(c, goal, &avoid) {
            Ok(p) => p,
            // no way around the other robots: ask for the direct path (traffic waits)
            Err(_) if !avoid.is_empty() => {
                avoid.clear();
                base_path(c, goal, &[])?
            }
            Err(e) => return Err(e),
        };
        let st = c.robot().state().map_err(|e| e.to_string())?;
        let cells = swept_cells(&c.known, (st.base.x, st.base.y), &path);
        match traffic.request(st.time, &cells, goal) {
            super::TrafficReply::Go { at, items } => {
                c.place_items(&items);
                let samples = swept_samples(&c.known, (st.base.x, st.base.y), &path);
                c.drive_granted(samples);
                if at > st.time {
                    c.robot()
                        .wait(std::time::Duration::from_secs_f64(at - st.time))
                        .map_err(|e| e.to_string())?;
                }
                return Ok(path);
            }
            super::TrafficReply::Avoid(cells) => {
                for cell in cells {
                    if !avoid.contains(&cell) {
                        avoid.push(cell);
                    }
                }
            }
            super::TrafficReply::StepAside { clear, held } => {
                step_aside(c, traffic, &clear, &held)?;
                avoid.clear();
            }
            super::TrafficReply::Stop(why) => return Err(why),
        }
    }
}

/// Where a robot steps aside to: the nearest free cell (breadth first on the known map, the
/// `held` cells taken as occupied) that is neither in `clear` nor held; the cells from the
/// robot's own to it, or `None` when there is no such cell (or the robot is already off
/// `clear`).
pub fn aside_cells(
    grid: &OccupancyGrid,
    from: Cell,
    clear: &[Cell],
    held: &[Cell],
) -> Option<Vec<Cell>> {
    if !clear.contains(&from) {
        return None;
    }
    let blocked = |c: Cell| {
        grid.cells
            .get(c.1 * grid.width + c.0)
            .copied()
            .unwrap_or(true)
            || held.contains(&c)
    };
    let mut prev: BTreeMap<Cell, Cell> = BTreeMap::new();
    let mut queue = std::collections::VecDeque::from([from]);
    prev.insert(from, from);
    while let Some(c) = queue.pop_front() {
        if !clear.contains(&c) {
            let mut path = vec![c];
            let mut at = c;
            while at != from {
                at = prev[&at];
                path.push(at);
            }
            path.reverse();
            return Some(path);
        }
        let (x, y) = (c.0 as i64, c.1 as i64);
        for (nx, ny) in [(x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)] {
            if nx < 0 || ny < 0 || nx as usize >= grid.width || ny as usize >= grid.height {
                continue;
            }
            let n = (nx as usize, ny as usize);
            if !blocked(n) && !prev.contains_key(&n) {
                prev.insert(n, c);
                queue.push_back(n);
            }
        }
    }
    None
}

/// A deadlock: drives to a cell off `clear` ([`aside_cells`]) once traffic grants it; with
/// nowhere to go (or the grant refused), stays and lets the caller ask again.
fn step_aside(
    c: &mut StoreCtx,
    traffic: &mut dyn super::Traffic,
    clear: &[Cell],
    held: &[Cell],
) -> Result<(), String> {
    let st = c.robot().state().map_err(|e| e.to_string())?;
    let Some(from) = c.known.cell_of(st.base.x, st.base.y) else {
        return Ok(());
    };
    let Some(cells) = aside_cells(&c.known, from, clear, held) else {
        tracing::debug!(robot = %c.robot_id, "no cell to step aside to");
        return Ok(());
    };
    let at = match traffic.request(st.time, &cells, ASIDE) {
        super::TrafficReply::Go { at, items } => {
            c.place_items(&items);
            at
        }
        super::TrafficReply::Stop(why) => return Err(why),
        _ => return Ok(()),
    };
    tracing::info!(robot = %c.robot_id, to = ?cells.last(), "stepping aside");
    if at > st.time {
        c.robot()
            .wait(std::time::Duration::from_secs_f64(at - st.time))
            .map_err(|e| e.to_string())?;
    }
    let mut prev = (st.base.x, st.base.y);
    let poses: Vec<BasePose> = cells[1..]
        .iter()
        .map(|&k| {
            let (x, y) = c.known.cell_center(k);
            let p = BasePose {
                x,
                y,
                theta: (y - prev.1).atan2(x - prev.0),
            };
            prev = (x, y);
            p
        })
        .collect();
    c.robot()
        .move_j(&STOW, ARM_SPEED, ARM_ACCEL)
        .map_err(|e| e.to_string())?;
    settle(c)?;
    c.robot()
        .move_base(&poses, BASE_SPEED)
        .map_err(|e| e.to_string())?;
    settle(c)
}

/// The goal name of a step-aside drive (not a location).
pub const ASIDE: &str = "(aside)";

/// Lets the robot's time pass until it has stopped moving, sampling the trace (60 s of robot
/// time at most).
fn settle(c: &mut StoreCtx) -> Result<(), String> {
    let dt = std::time::Duration::from_millis(50);
    for _ in 0..1200 {
        let st = c.robot().state().map_err(|e| e.to_string())?;
        if !st.moving {
            return Ok(());
        }
        c.robot().wait(dt).map_err(|e| e.to_string())?;
        c.sample();
    }
    Err("stepping aside: the robot did not stop within 60 s".into())
}

/// The grid cells a base sweeps driving from `from` through `path` (every 5 cm), in order,
/// each once.
pub fn swept_cells(grid: &OccupancyGrid, from: (f64, f64), path: &[BasePose]) -> Vec<Cell> {
    let mut out: Vec<Cell> = Vec::new();
    for c in swept_samples(grid, from, path) {
        if !out.contains(&c) {
            out.push(c);
        }
    }
    out
}

/// The cell under the base every 5 cm from `from` along `path`, a cell repeated only when
/// the base comes back to it.
pub fn swept_samples(grid: &OccupancyGrid, from: (f64, f64), path: &[BasePose]) -> Vec<Cell> {
    let mut out: Vec<Cell> = Vec::new();
    let mut push = |x: f64, y: f64| {
        if let Some(cell) = grid.cell_of(x, y)
            && out.last() != Some(&cell)
        {
            out.push(cell);
        }
    };
    push(from.0, from.1);
    let mut prev = from;
    for p in path {
        let n = ((p.x - prev.0).hypot(p.y - prev.1) / 0.05).ceil().max(1.0) as usize;
        for k in 1..=n {
            let f = k as f64 / n as f64;
            push(prev.0 + f * (p.x - prev.0), prev.1 + f * (p.y - prev.1));
        }
        prev = (p.x, p.y);
    }
    out
}

/// The base path to a location's stand point, planned on the map as the robot knows it, with
/// the `avoid` cells taken as occupied.
fn base_path(c: &mut StoreCtx, goal: &str, avoid: &[Cell]) -> Result<Vec<BasePose>, String> {
    let loc = c
        .world
        .locations
        .get(goal)
        .ok_or_else(|| format!("unknown location `{goal}`"))?
        .clone();
    let b = c.robot().state().map_err(|e| e.to_string())?.base;
    let mut grid = c.known.clone();
    for &(x, y) in avoid {
        if let Some(v) = grid.cells.get_mut(y * grid.width + x) {
            *v = true;
        }
    }
    let start = grid
        .cell_of(b.x, b.y)
        .ok_or_else(|| format!("the base at ({:.2}, {:.2}) is off the map", b.x, b.y))?;
    let end = grid
        .cell_of(loc.stand[0], loc.stand[1])
        .ok_or_else(|| format!("`{goal}` is off the map"))?;
    let cells = plan_path(&grid, start, end).map_err(|e| format!("no path to `{goal}`: {e}"))?;
    // around other robots: cell to cell, so the base sweeps exactly the planned cells (a
    // shortcut may clip the corner of a cell it was told to avoid)
    let pts = if avoid.is_empty() {
        smooth_path(&grid, &cells)
    } else {
        cells.iter().map(|&k| grid.cell_center(k)).collect()
    };
    let mut out = Vec::new();
    let mut prev = (b.x, b.y);
    // skip the start cell's centre and the goal cell's centre: drive from here to the stand
    let inner = if pts.len() > 2 {
        &pts[1..pts.len() - 1]
    } else {
        &[][..]
    };
    for &(x, y) in inner {
        out.push(BasePose {
            x,
            y,
            theta: (y - prev.1).atan2(x - prev.0),
        });
        prev = (x, y);
    }
    out.push(BasePose {
        x: loc.stand[0],
        y: loc.stand[1],
        theta: loc.stand[2],
    });
    Ok(out)
}

/// Horizontal unit direction from the base towards a point.
fn approach_dir(b: &BasePose, p: [f64; 3]) -> [f64; 2] {
    let (dx, dy) = (p[0] - b.x, p[1] - b.y);
    let n = dx.hypot(dy).max(1e-9);
    [dx / n, dy / n]
}

/// NavigateTo(goal): stow the arm, drive the base along a planned path to the goal's stand
/// point; an obstacle met on the way stops the base (AisleBlocked) and is remembered.
#[derive(Clone, Copy)]
struct NavigateTo;

impl Skill for NavigateTo {
    fn plan(&self, s: &Staged, p: &Ports) -> Result<Vec<Stage>, NoStart> {
        let goal = port(p, "goal")?;
        let mut c = s.ctx.borrow_mut();
        c.nav_goal = Some(goal.clone());
        match granted_path(&mut c, &goal) {
            Ok(path) => Ok(vec![Stage::MoveJ(STOW), Stage::Base(path)]),
            Err(e) => Err(s.refuse(
                &mut c,
                FailureKind::AisleBlocked,
                format!("NavigateTo: {e}"),
            )),
        }
    }
}

/// PickUp(item, at): look that the item is there, front grasp with pre-grasp, close, lift,
/// retreat.
#[derive(Clone, Copy)]
struct PickUp;

impl PickUp {
    /// The item must be where the plan says, and the gripper empty.
    fn check(s: &Staged, c: &mut StoreCtx, item: &str, at: &str) -> Result<(), NoStart> {
        if c.held().is_some() {
            let h = c.held();
            return Err(s.refuse(
                c,
                FailureKind::Precondition,
                format!("PickUp: the gripper already holds {h:?}"),
            ));
        }
        let seen = c.item_location(item);
        if seen.as_deref() == Some(at) {
            return Ok(());
        }
        let mut obs = Observation::default();
        obs.remove
            .push(("item-at".into(), vec![item.to_string(), at.to_string()]));
        if let Some(l) = &seen {
            obs.add
                .push(("item-at".into(), vec![item.to_string(), l.clone()]));
        }
        let detail = format!(
            "PickUp: `{item}` is not at `{at}` (the robot sees it {})",
            seen.map_or("nowhere".to_string(), |l| format!("at `{l}`"))
        );
        Err(NoStart::Done(s.fail(
            c,
            FailureKind::ItemNotFound,
            detail,
            obs,
        )))
    }
}

impl Skill for PickUp {
    fn plan(&self, s: &Staged, p: &Ports) -> Result<Vec<Stage>, NoStart> {
        let item = port(p, "item")?;
        let at = port(p, "at")?;
        let mut c = s.ctx.borrow_mut();
        Self::check(s, &mut c, &item, &at)?;
        let Some(bottom) = c.item_bottom(&item) else {
            return Err(node_err("PickUp", format!("`{item}` has no position")).into());
        };
        let size = c.size_now(&item);
        let st = s.state(&mut c)?;
        let dir = match c.world.row(&at) {
            Some(r) => [-r.facing[0], -r.facing[1]],
            None => approach_dir(&st.base, bottom),
        };
        let mut g = grasp_pose([bottom[0], bottom[1], bottom[2] + size[2] / 2.0], dir);
        if c.orientation(&item) == Orientation::Lying {
            // a package on its side is grasped across its height: fingers vertical
            g = turn_about_tool(&g, std::f64::consts::FRAC_PI_2);
        }
        let back = Vector3::new(-dir[0], -dir[1], 0.0) * PRE_GRASP;
        let up = Vector3::new(0.0, 0.0, LIFT);
        let base = s.arm_base(&mut c)?;
        let poses = [offset(&g, back), g, offset(&g, up), offset(&g, up + back)];
        let qs = s.chain(&mut c, &item, &base, &poses, &st.q)?;
        Ok(vec![
            Stage::Open,
            Stage::MoveJ(qs[0]),
            Stage::MoveJ(qs[1]),
            Stage::Close(item),
            Stage::MoveJ(qs[2]),
            Stage::MoveJ(qs[3]),
        ])
    }
}

/// PutDown(item, at): into the first free slot of a row (or a free spot on the buffer table),
/// upright, from above-behind, release, retreat.
#[derive(Clone, Copy)]
struct PutDown;

impl PutDown {
    /// Where `item` goes down at `at`, and the horizontal approach direction.
    fn spot(
        s: &Staged,
        c: &mut StoreCtx,
        item: &str,
        at: &str,
        base: &BasePose,
    ) -> Result<([f64; 3], [f64; 2]), NoStart> {
        let occupied = c.bottoms_except(item);
        if let Some(row) = c.world.row(at).cloned() {
            let free = row.slots.iter().find(|slot| {
                occupied.iter().all(|o| {
                    (o[2] - slot[2]).abs() > 0.03
                        || (o[0] - slot[0]).hypot(o[1] - slot[1]) > row.slot_width * 0.6
                })
            });
            return match free {
                Some(free) => Ok((*free, [-row.facing[0], -row.facing[1]])),
                None => Err(s.refuse(
                    c,
                    FailureKind::Skill,
                    format!("PutDown: row `{at}` has no free slot"),
                )),
            };
        }
        if at != c.world.buffer_id {
            return Err(s.refuse(
                c,
                FailureKind::Skill,
                format!("PutDown: `{at}` is neither a row nor the buffer"),
            ));
        }
        match buffer_spot(base, c.world.buffer_table, &occupied) {
            Some(spot) => Ok((spot, approach_dir(base, spot))),
            None => Err(s.refuse(
                c,
                FailureKind::Skill,
                format!("PutDown: no free spot on the `{at}` table"),
            )),
        }
    }
}

/// A free drop-off spot on the buffer table `table` in front of the base at `b`: 0.55 or
/// 0.7 m out (clear of the UR5e's shoulder singularity), spread sideways, 8 cm from every
/// item in `occupied`.
fn buffer_spot(b: &BasePose, table: [f64; 3], occupied: &[[f64; 3]]) -> Option<[f64; 3]> {
    let u = approach_dir(b, table);
    let mut spots = [0.55, 0.7].into_iter().flat_map(|out| {
        (0..5).map(move |k| {
            let side = 0.1 * (k as f64 - 2.0);
            [
                b.x + u[0] * out - u[1] * side,
                b.y + u[1] * out + u[0] * side,
                table[2],
            ]
        })
    });
    spots.find(|s| {
        occupied
            .iter()
            .all(|o| (o[0] - s[0]).hypot(o[1] - s[1]) > 0.08)
    })
}

impl Skill for PutDown {
    fn plan(&self, s: &Staged, p: &Ports) -> Result<Vec<Stage>, NoStart> {
        let item = port(p, "item")?;
        let at = port(p, "at")?;
        let mut c = s.ctx.borrow_mut();
        s.expect_held(&mut c, &item)?;
        let st = s.state(&mut c)?;
        let size = c.size_now(&item);
        let (spot, dir) = Self::spot(s, &mut c, &item, &at, &st.base)?;
        let g = grasp_pose([spot[0], spot[1], spot[2] + size[2] / 2.0 + HOVER], dir);
        let back = Vector3::new(-dir[0], -dir[1], 0.0) * PRE_GRASP;
        let up = Vector3::new(0.0, 0.0, LIFT);
        let base = s.arm_base(&mut c)?;
        let poses = [offset(&g, up + back), offset(&g, up), g, offset(&g, back)];
        let qs = s.chain(&mut c, &item, &base, &poses, &st.q)?;
        let orientation = c.orientation(&item);
        Ok(vec![
            Stage::MoveJ(qs[0]),
            Stage::MoveJ(qs[1]),
            Stage::MoveJ(qs[2]),
            Stage::Release {
                item,
                at,
                orientation,
            },
            Stage::MoveJ(qs[3]),
        ])
    }
}

/// Realign(item): with a lying package in the gripper (grasped with the fingers vertical),
/// raise it and turn the wrist back a quarter turn about the approach axis, so it stands up.
#[derive(Clone, Copy)]
struct Realign;

impl Skill for Realign {
    fn plan(&self, s: &Staged, p: &Ports) -> Result<Vec<Stage>, NoStart> {
        let item = port(p, "item")?;
        let mut c = s.ctx.borrow_mut();
        s.expect_held(&mut c, &item)?;
        if c.orientation(&item) == Orientation::Upright {
            return Err(NoStart::Done(Status::Success));
        }
        let st = s.state(&mut c)?;
        let base = s.arm_base(&mut c)?;
        let tool_now = c
            .robot
            .finger_pose()
            .map_err(|e| node_err("Realign", e.to_string()))?;
        // raise by half the height gained, then turn
        let [_, _, h_up] = c
            .world
            .item(&item)
            .map_or([0.07, 0.07, 0.15], |i| i.upright_size);
        let h_now = c.size_now(&item)[2];
        let raised = offset(
            &tool_now,
            Vector3::new(0.0, 0.0, (h_up - h_now).max(0.0) / 2.0),
        );
        // the fingers were vertical across the lying package: turning them back to horizontal
        // stands it up
        let turned = turn_about_tool(&raised, -std::f64::consts::FRAC_PI_2);
        let qs = s.chain(&mut c, &item, &base, &[raised, turned], &st.q)?;
        c.orientation.insert(item.clone(), Orientation::Upright);
        Ok(vec![Stage::MoveJ(qs[0]), Stage::MoveJ(qs[1])])
    }
}

/// ScanRow(row): look at the row and report what stands there (items, and whether each is
/// upright) as an observation for the knowledge base. With a scanner (perception on an image
/// of the row as it is now), what the camera sees decides; without one, the robot's item
/// tracking does.
pub(super) fn scan_row(ctx: &Shared, row: &str) -> Result<Status, BtError> {
    let mut c = ctx.borrow_mut();
    if c.world.row(row).is_none() {
        return Ok(Status::Success);
    }
    let ids: Vec<String> = c.world.items.iter().map(|i| i.id.clone()).collect();
    let seen: Vec<(String, bool)> = if c.scanner.is_some() {
        let world = c.current_world();
        let scan = match c.scanner.as_mut() {
            Some(f) => f(&world, row),
            None => Ok(RowScan::default()),
        };
        match scan {
            Ok(s) => s
                .seen
                .into_iter()
                .filter_map(|(_, item, upright)| item.map(|i| (i, upright)))
                .collect(),
            Err(e) => {
                tracing::warn!(row, "ScanRow: perception failed: {e}");
                return Ok(Status::Failure);
            }
        }
    } else {
        ids.iter()
            .filter(|i| c.item_location(i).as_deref() == Some(row))
            .map(|i| (i.clone(), c.orientation(i) == Orientation::Upright))
            .collect()
    };
    let mut obs = Observation::default();
    for i in ids {
        let fact = ("item-at".to_string(), vec![i.clone(), row.to_string()]);
        match seen.iter().find(|(s, _)| *s == i) {
            Some((_, upright)) => {
                obs.add.push(fact);
                let aligned = ("aligned".to_string(), vec![i.clone()]);
                if *upright {
                    obs.add.push(aligned);
                } else {
                    obs.remove.push(aligned);
                }
            }
            None => obs.remove.push(fact),
        }
    }
    c.observations.extend(obs);
    Ok(Status::Success)
}

/// The store's skill nodes and their ports: what [`register_store_nodes`] registers, and
/// what a package's trees may use (`shelfbot check-package` checks them against it).
pub const STORE_NODES: &[(&str, &[&str])] = &[
    ("NavigateTo", &["robot", "from", "goal"]),
    ("PickUp", &["robot", "item", "at"]),
    ("PutDown", &["robot", "item", "at"]),
    ("Realign", &["robot", "item", "at"]),
    ("ScanRow", &["robot", "row"]),
];

/// The ports of store node `id` (none for an unknown one).
fn ports(id: &str) -> &'static [&'static str] {
    STORE_NODES
        .iter()
        .find(|(n, _)| *n == id)
        .map_or(&[], |(_, p)| *p)
}

/// Registers `NavigateTo`, `PickUp`, `PutDown`, `Realign` and `ScanRow` ([`STORE_NODES`]) on
/// `factory`, all on the shared context.
pub fn register_store_nodes(factory: &mut Factory, ctx: &Shared) {
    register_skill(factory, ctx, "NavigateTo", NavigateTo);
    register_skill(factory, ctx, "PickUp", PickUp);
    register_skill(factory, ctx, "PutDown", PutDown);
    register_skill(factory, ctx, "Realign", Realign);
    let c = ctx.clone();
    factory.register_sync_action("ScanRow", ports("ScanRow"), move |p| {
        let row = p.get::<String>("row")?;
        scan_row(&c, &row)
    });
}

/// Registers stand-ins for the [`STORE_NODES`] (same IDs and ports, each succeeding after
/// one running tick): a factory that builds the store's trees without a robot, for checks.
///
/// ```
/// use shelfbot::skills::bt::Factory;
/// let mut f = Factory::with_builtins();
/// shelfbot::skills::store::register_store_stand_ins(&mut f);
/// assert!(f.is_registered("PickUp"));
/// ```
pub fn register_store_stand_ins(factory: &mut Factory) {
    use crate::skills::bt::{testing::Scripted, NodeKind, Registration};
    for (id, ports) in STORE_NODES {
        factory.register(
            id,
            Registration::new(NodeKind::Action, Some(ports), |_| {
                Ok(Box::new(Scripted::new([Status::Running, Status::Success])))
            }),
        );
    }
}

/// Registers `skill` as node `id` with its [`STORE_NODES`] ports: every instance fresh stages on the shared
/// context.
fn register_skill<K: Skill + Copy + 'static>(
    factory: &mut Factory,
    ctx: &Shared,
    id: &'static str,
    skill: K,
) {
    let c = ctx.clone();
    factory.register_stateful(id, ports(id), move |_| {
        Ok(SkillNode {
            skill,
            s: Staged::new(c.clone(), id),
        })
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(text: &str) -> OccupancyGrid {
        OccupancyGrid::from_chars(text, 0.5).unwrap().0
    }

    #[test]
    fn a_robot_steps_aside_off_the_cells_to_clear_around_held_ones() {
        // a corridor with one niche above (2, 1); the robot at (1, 1) must clear (0..=4, 1)
        let g = grid("#####\n##.##\n.....\n#####\n");
        let clear: Vec<Cell> = (0..5).map(|x| (x, 2)).collect();
        let path = aside_cells(&g, (1, 2), &clear, &[]).unwrap();
        assert_eq!(path, [(1, 2), (2, 2), (2, 1)]);
        // the niche held by another robot: nowhere to go
        assert_eq!(aside_cells(&g, (1, 2), &clear, &[(2, 1)]), None);
        // already off the cells: nothing to do
        assert_eq!(aside_cells(&g, (2, 1), &clear, &[]), None);
        // a held cell on the way is not driven through
        let open = grid(".....\n.....\n.....\n");
        let clear: Vec<Cell> = vec![(0, 1), (1, 1), (2, 1)];
        let p = aside_cells(&open, (1, 1), &clear, &[(1, 0), (1, 2)]).unwrap();
        assert!(p.iter().all(|c| ![(1, 0), (1, 2)].contains(c)), "{p:?}");
        assert!(!clear.contains(p.last().unwrap()));
        assert_eq!(p.len(), 3, "{p:?}");
    }
}
