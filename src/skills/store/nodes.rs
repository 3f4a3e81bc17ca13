//! The store skill nodes: each a stateful action that runs a short list of stages (gripper,
//! joint moves, base path, checks) on the robot, one stage after the other as the robot
//! settles, and stops the robot when halted.

use super::geometry::{
    grasp_pose, ik_chain, offset, turn_about_tool, HOVER, LIFT, PRE_GRASP, STOW,
};
use super::{Backend, RowScan, Shared, StoreCtx};
use crate::drivers::{BasePose, GripperCommand, Joints, SafetyMode};
use crate::skills::bt::{BtError, Factory, Ports, StatefulAction, Status};
use crate::skills::exec::{FailureKind, Observation};
use crate::skills::motion::nav::{plan_path, smooth_path};
use crate::world::Orientation;
use nalgebra::Vector3;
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

    /// Runs stages until one is under way or all are done.
    fn step(&mut self) -> Result<Status, BtError> {
        let ctx = self.ctx.clone();
        let mut c = ctx.borrow_mut();
        loop {
            if self.waiting {
                let st = match c.robot().state() {
                    Ok(s) => s,
                    Err(e) => {
                        c.fail_driver(self.name, &e);
                        return Ok(Status::Failure);
                    }
                };
                if st.safety_mode == SafetyMode::ProtectiveStop {
                    return Ok(self.fail(
                        &mut c,
                        FailureKind::ProtectiveStop,
                        format!("{}: the arm went into a protective stop", self.name),
                        Observation::default(),
                    ));
                }
                if !self.path.is_empty() {
                    if let Some(cell) = self.obstacle_ahead(&c, &st.base) {
                        let _ = c.robot().move_base(&[], BASE_SPEED);
                        c.learn_blocked(cell);
                        return Ok(self.fail(
                            &mut c,
                            FailureKind::AisleBlocked,
                            format!(
                                "{}: the aisle is blocked at cell ({}, {}); the base stopped at ({:.2}, {:.2})",
                                self.name, cell.0, cell.1, st.base.x, st.base.y
                            ),
                            Observation::default(),
                        ));
                    }
                }
                if st.moving {
                    if st.time - self.started_at > self.budget {
                        return Ok(self.fail(
                            &mut c,
                            FailureKind::Timeout,
                            format!("{}: motion did not finish in {} s", self.name, self.budget),
                            Observation::default(),
                        ));
                    }
                    return Ok(Status::Running);
                }
                self.waiting = false;
                self.path.clear();
            }
            let Some(stage) = self.stages.get(self.next).cloned() else {
                return Ok(Status::Success);
            };
            self.next += 1;
            self.started_at = c.robot().state().map(|s| s.time).unwrap_or(0.0);
            let r = match &stage {
                Stage::MoveJ(q) => c.robot().move_j(q, ARM_SPEED, ARM_ACCEL).map(|_| true),
                Stage::Base(w) => {
                    self.path = w.clone();
                    c.robot().move_base(w, BASE_SPEED).map(|_| true)
                }
                Stage::Open => c.robot().gripper(GripperCommand::Open).map(|_| false),
                Stage::Close(item) => {
                    let n = {
                        let a = c.pick_attempts.entry(item.clone()).or_insert(0);
                        *a += 1;
                        *a
                    };
                    c.closes += 1;
                    let close_no = c.closes;
                    let slip = c.grasp_slips.iter().any(|(i, k)| i == item && *k == n);
                    if slip {
                        if let Some(m) = c.mock() {
                            tracing::info!(item = %item, attempt = n, "fault: grasp slip");
                            m.inject(crate::drivers::mock::Fault::GraspSlip { attempt: close_no });
                        }
                    }
                    let r = c
                        .robot()
                        .gripper(GripperCommand::Close { force: GRIP_FORCE });
                    if r.is_ok() {
                        if let Err(s) = self.after_close(&mut c, item) {
                            return Ok(s);
                        }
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
                        if let Err(s) = self.after_release(&mut c, item, at, *orientation) {
                            return Ok(s);
                        }
                    }
                    r.map(|_| false)
                }
            };
            match r {
                Ok(true) => {
                    self.waiting = true;
                    return Ok(Status::Running);
                }
                Ok(false) => continue,
                Err(e) => {
                    c.fail_driver(self.name, &e);
                    return Ok(Status::Failure);
                }
            }
        }
    }

    /// After a close: the gripper must hold `item` (a slip is a failure; the item stays).
    fn after_close(&self, c: &mut StoreCtx, item: &str) -> Result<(), Status> {
        let held = match &c.backend {
            Backend::Mock(_) => c.held(),
            Backend::Remote(_) => {
                // The backend cannot tell: the item is grasped when the finger point is at
                // its grasp point (within 2 cm).
                let h = c.size_now(item)[2];
                match (c.finger_world().ok(), c.item_bottom(item)) {
                    (Some(w), Some(p)) => {
                        let d = (w.translation.vector - Vector3::new(p[0], p[1], p[2] + h / 2.0))
                            .norm();
                        (d < 0.02).then(|| item.to_string())
                    }
                    _ => None,
                }
            }
        };
        if held.as_deref() == Some(item) {
            if let Backend::Remote(_) = c.backend {
                c.tracked_held = Some(item.to_string());
                c.tracked.remove(item);
            }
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

    /// After an open: the item stands where it was released, and must be at `at`.
    fn after_release(
        &self,
        c: &mut StoreCtx,
        item: &str,
        at: &str,
        orientation: Orientation,
    ) -> Result<(), Status> {
        c.orientation.insert(item.to_string(), orientation);
        let size = c.size_now(item);
        let finger = c.finger_world().ok();
        match &mut c.backend {
            Backend::Mock(m) => {
                // the mock keeps axis-aligned boxes: re-add it with its new shape
                if let Some(p) = m.item_position(item) {
                    m.remove_item(item);
                    m.add_item(item, p, size);
                }
            }
            Backend::Remote(_) => {
                if let Some(w) = finger {
                    let v = w.translation.vector;
                    c.tracked
                        .insert(item.to_string(), [v.x, v.y, v.z - size[2] / 2.0]);
                }
                c.tracked_held = None;
            }
        }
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
        base: &nalgebra::Isometry3<f64>,
        poses: &[nalgebra::Isometry3<f64>],
        q: &Joints,
    ) -> Result<Vec<Joints>, Status> {
        ik_chain(base, poses, q).map_err(|e| {
            self.fail(
                c,
                FailureKind::Skill,
                format!("{} `{item}`: {e}", self.name),
                Observation::default(),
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

/// A store skill: it plans its stages when it starts; running and halting are the same for
/// every skill (the stages run as the robot settles; a halt stops the robot).
trait Skill {
    fn staged(&mut self) -> &mut Staged;
    fn start(&mut self, ports: &Ports) -> Result<Status, BtError>;
}

impl<T: Skill> StatefulAction for T {
    fn on_start(&mut self, p: &Ports, _now: Duration) -> Result<Status, BtError> {
        self.start(p)
    }
    fn on_running(&mut self, _p: &Ports, _now: Duration) -> Result<Status, BtError> {
        self.staged().step()
    }
    fn on_halted(&mut self, _p: &Ports) {
        self.staged().halt()
    }
}

fn port(p: &Ports, name: &str) -> Result<String, BtError> {
    p.get::<String>(name)
}

/// The base path to a location's stand point, planned on the map as the robot knows it.
fn base_path(c: &mut StoreCtx, goal: &str) -> Result<Vec<BasePose>, String> {
    let loc = c
        .world
        .locations
        .get(goal)
        .ok_or_else(|| format!("unknown location `{goal}`"))?
        .clone();
    let b = c.robot().state().map_err(|e| e.to_string())?.base;
    let grid = c.known.clone();
    let start = grid
        .cell_of(b.x, b.y)
        .ok_or_else(|| format!("the base at ({:.2}, {:.2}) is off the map", b.x, b.y))?;
    let end = grid
        .cell_of(loc.stand[0], loc.stand[1])
        .ok_or_else(|| format!("`{goal}` is off the map"))?;
    let cells = plan_path(&grid, start, end).map_err(|e| format!("no path to `{goal}`: {e}"))?;
    let pts = smooth_path(&grid, &cells);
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
struct NavigateTo {
    s: Staged,
}

impl Skill for NavigateTo {
    fn staged(&mut self) -> &mut Staged {
        &mut self.s
    }
    fn start(&mut self, p: &Ports) -> Result<Status, BtError> {
        let goal = port(p, "goal")?;
        let path = {
            let mut c = self.s.ctx.borrow_mut();
            c.nav_goal = Some(goal.clone());
            match base_path(&mut c, &goal) {
                Ok(path) => path,
                Err(e) => {
                    return Ok(self.s.fail(
                        &mut c,
                        FailureKind::AisleBlocked,
                        format!("NavigateTo: {e}"),
                        Observation::default(),
                    ))
                }
            }
        };
        self.s.run(vec![Stage::MoveJ(STOW), Stage::Base(path)])
    }
}

/// PickUp(item, at): look that the item is there, front grasp with pre-grasp, close, lift,
/// retreat.
struct PickUp {
    s: Staged,
}

impl Skill for PickUp {
    fn staged(&mut self) -> &mut Staged {
        &mut self.s
    }
    fn start(&mut self, p: &Ports) -> Result<Status, BtError> {
        let item = port(p, "item")?;
        let at = port(p, "at")?;
        let ctx = self.s.ctx.clone();
        let mut c = ctx.borrow_mut();
        if c.held().is_some() {
            let h = c.held();
            return Ok(self.s.fail(
                &mut c,
                FailureKind::Precondition,
                format!("PickUp: the gripper already holds {h:?}"),
                Observation::default(),
            ));
        }
        let seen = c.item_location(&item);
        if seen.as_deref() != Some(at.as_str()) {
            let mut obs = Observation::default();
            obs.remove
                .push(("item-at".into(), vec![item.clone(), at.clone()]));
            if let Some(l) = &seen {
                obs.add
                    .push(("item-at".into(), vec![item.clone(), l.clone()]));
            }
            return Ok(self.s.fail(
                &mut c,
                FailureKind::ItemNotFound,
                format!(
                    "PickUp: `{item}` is not at `{at}` (the robot sees it {})",
                    seen.map_or("nowhere".to_string(), |l| format!("at `{l}`"))
                ),
                obs,
            ));
        }
        let Some(bottom) = c.item_bottom(&item) else {
            return Err(node_err("PickUp", format!("`{item}` has no position")));
        };
        let size = c.size_now(&item);
        let st = c
            .robot()
            .state()
            .map_err(|e| node_err("PickUp", e.to_string()))?;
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
        let base = c
            .arm_base_world()
            .map_err(|e| node_err("PickUp", e.to_string()))?;
        let poses = [offset(&g, back), g, offset(&g, up), offset(&g, up + back)];
        let qs = match self.s.chain(&mut c, &item, &base, &poses, &st.q) {
            Ok(q) => q,
            Err(status) => return Ok(status),
        };
        drop(c);
        self.s.run(vec![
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
struct PutDown {
    s: Staged,
}

impl Skill for PutDown {
    fn staged(&mut self) -> &mut Staged {
        &mut self.s
    }
    fn start(&mut self, p: &Ports) -> Result<Status, BtError> {
        let item = port(p, "item")?;
        let at = port(p, "at")?;
        let ctx = self.s.ctx.clone();
        let mut c = ctx.borrow_mut();
        if c.held().as_deref() != Some(item.as_str()) {
            let h = c.held();
            return Ok(self.s.fail(
                &mut c,
                FailureKind::GraspSlip,
                format!("PutDown: the gripper holds {h:?}, not `{item}`"),
                Observation::default(),
            ));
        }
        let st = c
            .robot()
            .state()
            .map_err(|e| node_err("PutDown", e.to_string()))?;
        let size = c.size_now(&item);
        let (spot, dir) = if let Some(row) = c.world.row(&at).cloned() {
            let occupied: Vec<[f64; 3]> = c
                .world
                .items
                .iter()
                .filter(|i| i.id != item)
                .filter_map(|i| c.item_bottom(&i.id))
                .collect();
            let free = row.slots.iter().find(|s| {
                occupied.iter().all(|o| {
                    (o[2] - s[2]).abs() > 0.03
                        || (o[0] - s[0]).hypot(o[1] - s[1]) > row.slot_width * 0.6
                })
            });
            let Some(free) = free else {
                return Ok(self.s.fail(
                    &mut c,
                    FailureKind::Skill,
                    format!("PutDown: row `{at}` has no free slot"),
                    Observation::default(),
                ));
            };
            (*free, [-row.facing[0], -row.facing[1]])
        } else if at == c.world.buffer_id {
            // drop-off spots on the table in front of the base, 0.6 m out (clear of the
            // UR5e's shoulder singularity), spread sideways
            let t = c.world.buffer_table;
            let b = st.base;
            let u = approach_dir(&b, t);
            let occupied: Vec<[f64; 3]> = c
                .world
                .items
                .iter()
                .filter(|i| i.id != item)
                .filter_map(|i| c.item_bottom(&i.id))
                .collect();
            let spots = [0.55, 0.7].into_iter().flat_map(|out| {
                (0..5).map(move |k| {
                    let side = 0.1 * (k as f64 - 2.0);
                    [
                        b.x + u[0] * out - u[1] * side,
                        b.y + u[1] * out + u[0] * side,
                        t[2],
                    ]
                })
            });
            let free = spots.into_iter().find(|s| {
                occupied
                    .iter()
                    .all(|o| (o[0] - s[0]).hypot(o[1] - s[1]) > 0.08)
            });
            let Some(spot) = free else {
                return Ok(self.s.fail(
                    &mut c,
                    FailureKind::Skill,
                    format!("PutDown: no free spot on the `{at}` table"),
                    Observation::default(),
                ));
            };
            (spot, approach_dir(&b, spot))
        } else {
            return Ok(self.s.fail(
                &mut c,
                FailureKind::Skill,
                format!("PutDown: `{at}` is neither a row nor the buffer"),
                Observation::default(),
            ));
        };
        let g = grasp_pose([spot[0], spot[1], spot[2] + size[2] / 2.0 + HOVER], dir);
        let back = Vector3::new(-dir[0], -dir[1], 0.0) * PRE_GRASP;
        let up = Vector3::new(0.0, 0.0, LIFT);
        let base = c
            .arm_base_world()
            .map_err(|e| node_err("PutDown", e.to_string()))?;
        let poses = [offset(&g, up + back), offset(&g, up), g, offset(&g, back)];
        let qs = match self.s.chain(&mut c, &item, &base, &poses, &st.q) {
            Ok(q) => q,
            Err(status) => return Ok(status),
        };
        let orientation = c.orientation(&item);
        drop(c);
        self.s.run(vec![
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
struct Realign {
    s: Staged,
}

impl Skill for Realign {
    fn staged(&mut self) -> &mut Staged {
        &mut self.s
    }
    fn start(&mut self, p: &Ports) -> Result<Status, BtError> {
        let item = port(p, "item")?;
        let ctx = self.s.ctx.clone();
        let mut c = ctx.borrow_mut();
        if c.held().as_deref() != Some(item.as_str()) {
            let h = c.held();
            return Ok(self.s.fail(
                &mut c,
                FailureKind::GraspSlip,
                format!("Realign: the gripper holds {h:?}, not `{item}`"),
                Observation::default(),
            ));
        }
        if c.orientation(&item) == Orientation::Upright {
            return Ok(Status::Success);
        }
        let st = c
            .robot()
            .state()
            .map_err(|e| node_err("Realign", e.to_string()))?;
        let base = c
            .arm_base_world()
            .map_err(|e| node_err("Realign", e.to_string()))?;
        let tool_now = c
            .finger_world()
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
        let qs = match self.s.chain(&mut c, &item, &base, &[raised, turned], &st.q) {
            Ok(q) => q,
            Err(status) => return Ok(status),
        };
        c.orientation.insert(item.clone(), Orientation::Upright);
        drop(c);
        self.s.run(vec![Stage::MoveJ(qs[0]), Stage::MoveJ(qs[1])])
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

/// Registers `NavigateTo`, `PickUp`, `PutDown`, `Realign` and `ScanRow` on `factory`, all on
/// the shared context.
pub fn register_store_nodes(factory: &mut Factory, ctx: &Shared) {
    let c = ctx.clone();
    factory.register_stateful("NavigateTo", &["robot", "from", "goal"], move |_| {
        Ok(NavigateTo {
            s: Staged::new(c.clone(), "NavigateTo"),
        })
    });
    let c = ctx.clone();
    factory.register_stateful("PickUp", &["robot", "item", "at"], move |_| {
        Ok(PickUp {
            s: Staged::new(c.clone(), "PickUp"),
        })
    });
    let c = ctx.clone();
    factory.register_stateful("PutDown", &["robot", "item", "at"], move |_| {
        Ok(PutDown {
            s: Staged::new(c.clone(), "PutDown"),
        })
    });
    let c = ctx.clone();
    factory.register_stateful("Realign", &["robot", "item", "at"], move |_| {
        Ok(Realign {
            s: Staged::new(c.clone(), "Realign"),
        })
    });
    let c = ctx.clone();
    factory.register_sync_action("ScanRow", &["robot", "row"], move |p| {
        let row = p.get::<String>("row")?;
        scan_row(&c, &row)
    });
}
