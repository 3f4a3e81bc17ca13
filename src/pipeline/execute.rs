//! First-cut execution: each plan action runs as a fixed skill on the in-process kinematic
//! mock (the behaviour-tree executor replaces this). Before each action its preconditions are
//! checked with the planner's `Simulator`; after it succeeds its effects are applied.

use super::{Event, PipelineError};
use crate::drivers::mock::MockRobot;
use crate::drivers::{wait_until_settled, BasePose, GripperCommand, Joints, Robot};
use crate::planner::ast::{Domain, Problem};
use crate::planner::{Plan, PlanStep, Simulator};
use crate::scenario::{RowWorld, Scenario};
use crate::skills::motion::ur5e;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Duration;

/// One executed plan action.
#[derive(Debug, Clone, Serialize)]
pub struct ExecutedAction {
    /// Index in the plan.
    pub index: usize,
    /// The action, as `(name arg ...)`.
    pub action: String,
    /// `success` or `failure`.
    pub status: String,
    /// Simulated time the action took (seconds).
    pub duration_s: f64,
    /// What happened (the failure's reason, or a short summary).
    pub detail: String,
}

/// The outcome of executing a plan.
#[derive(Debug, Clone)]
pub struct Execution {
    /// Every executed action.
    pub executed: Vec<ExecutedAction>,
    /// The first failure, if any (execution stops there).
    pub failure: Option<String>,
    /// Where each item ended (row id, buffer id, or `None`).
    pub final_locations: BTreeMap<String, Option<String>>,
}

/// A tucked arm pose for driving.
const STOW: Joints = [0.0, -2.2, 2.0, -1.37, -std::f64::consts::FRAC_PI_2, 0.0];
/// Joint speed and acceleration for arm moves (rad/s, rad/s²).
const ARM_SPEED: f64 = 1.0;
const ARM_ACCEL: f64 = 1.4;
/// Base speed (m/s).
const BASE_SPEED: f64 = 0.5;
/// Pre-grasp distance back along the tool axis (m).
const PRE_GRASP: f64 = 0.12;
/// Lift after grasping (m).
const LIFT: f64 = 0.03;
const SETTLE: Duration = Duration::from_secs(60);
/// Simulation step while waiting for a motion to end.
const POLL: Duration = Duration::from_millis(10);
/// Where the arm's base sits on the mobile base (forward, left, up; metres).
pub const ARM_MOUNT: [f64; 3] = [0.0, 0.0, 0.55];
/// Flange to finger point of the parallel gripper (metres along the tool axis).
pub const TOOL_LENGTH: f64 = 0.15;

struct Ctx<'a> {
    scenario: &'a Scenario,
    robot: MockRobot,
    /// Items already placed at the buffer (to spread them on the table).
    buffer_count: usize,
}

/// Runs `plan` on a fresh mock of the scenario's store.
pub fn execute(
    scenario: &Scenario,
    domain: &Domain,
    problem: &Problem,
    plan: &Plan,
    on_event: &mut dyn FnMut(&Event),
) -> Result<Execution, PipelineError> {
    let world = &scenario.world;
    let start = world
        .locations
        .get(&format!("{}-start", scenario.spec.robot.id))
        .map_or([0.0; 3], |l| l.stand);
    let mut robot = MockRobot::new()
        .with_mount(Isometry3::translation(
            ARM_MOUNT[0],
            ARM_MOUNT[1],
            ARM_MOUNT[2],
        ))
        .with_tool(Isometry3::translation(0.0, 0.0, TOOL_LENGTH));
    robot.set_base(BasePose {
        x: start[0],
        y: start[1],
        theta: start[2],
    });
    robot.set_q(STOW);
    for it in world.items.iter().filter(|i| i.present) {
        // the mock keeps box centres; the world keeps bottom centres
        let c = [
            it.position[0],
            it.position[1],
            it.position[2] + it.size[2] / 2.0,
        ];
        robot.add_item(&it.id, c, it.size);
    }
    let mut ctx = Ctx {
        scenario,
        robot,
        buffer_count: 0,
    };
    let sim = Simulator::new(domain, problem)?;
    let mut state = sim.initial_state();
    let mut executed = Vec::new();
    let mut failure = None;
    for (index, step) in plan.steps.iter().enumerate() {
        let t0 = ctx.robot.state().map(|s| s.time).unwrap_or(0.0);
        let outcome = match sim.check(&state, step) {
            Err(unmet) => Err(format!("precondition not met: {unmet}")),
            Ok(()) => run_step(&mut ctx, step),
        };
        let t1 = ctx.robot.state().map(|s| s.time).unwrap_or(t0);
        let (status, detail) = match &outcome {
            Ok(d) => ("success", d.clone()),
            Err(e) => ("failure", e.clone()),
        };
        let record = ExecutedAction {
            index,
            action: step.to_string(),
            status: status.into(),
            duration_s: t1 - t0,
            detail,
        };
        on_event(&Event::Executed(record.clone()));
        executed.push(record);
        match outcome {
            Ok(_) => match sim.apply(&state, step) {
                Ok(s) => state = s,
                Err(e) => {
                    failure = Some(format!("{step}: {e}"));
                    break;
                }
            },
            Err(e) => {
                failure = Some(format!("{step}: {e}"));
                break;
            }
        }
    }
    let final_locations = world
        .items
        .iter()
        .map(|it| {
            let loc = item_bottom(&ctx, &it.id).and_then(|p| world.locate(p));
            (it.id.clone(), loc)
        })
        .collect();
    Ok(Execution {
        executed,
        failure,
        final_locations,
    })
}

fn run_step(ctx: &mut Ctx<'_>, step: &PlanStep) -> Result<String, String> {
    let args = &step.args;
    match step.action.as_str() {
        "move" | "goto" if args.len() >= 3 => navigate(ctx, &args[2]),
        "pick-up" if args.len() >= 3 => pick(ctx, &args[1], &args[2]),
        "put-down" if args.len() >= 3 => place(ctx, &args[1], &args[2]),
        other => Err(format!("no skill for action `{other}`")),
    }
}

fn settle(robot: &mut MockRobot) -> Result<(), String> {
    wait_until_settled(robot, SETTLE, POLL)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

fn navigate(ctx: &mut Ctx<'_>, to: &str) -> Result<String, String> {
    let loc = ctx
        .scenario
        .world
        .locations
        .get(to)
        .ok_or_else(|| format!("unknown location `{to}`"))?;
    ctx.robot
        .move_j(&STOW, ARM_SPEED, ARM_ACCEL)
        .map_err(|e| e.to_string())?;
    settle(&mut ctx.robot)?;
    let goal = BasePose {
        x: loc.stand[0],
        y: loc.stand[1],
        theta: loc.stand[2],
    };
    ctx.robot
        .move_base(&[goal], BASE_SPEED)
        .map_err(|e| e.to_string())?;
    settle(&mut ctx.robot)?;
    let b = ctx.robot.state().map_err(|e| e.to_string())?.base;
    Ok(format!("base at ({:.2}, {:.2})", b.x, b.y))
}

/// World pose of a front grasp at `centre`, approaching along `dir` (horizontal, unit).
fn grasp_pose(centre: [f64; 3], dir: [f64; 2]) -> Isometry3<f64> {
    let z = Vector3::new(dir[0], dir[1], 0.0).normalize();
    let y = Vector3::new(0.0, 0.0, -1.0);
    let x = y.cross(&z);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::new(centre[0], centre[1], centre[2]),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// Moves the arm so that the tool reaches `world_pose`, by analytic IK nearest the current q.
fn reach(ctx: &mut Ctx<'_>, world_pose: &Isometry3<f64>) -> Result<(), String> {
    let st = ctx.robot.state().map_err(|e| e.to_string())?;
    let arm_base = ctx.robot.arm_base_world();
    let tool = Isometry3::translation(0.0, 0.0, TOOL_LENGTH);
    let target = arm_base.inverse() * world_pose * tool.inverse();
    let sols = ur5e::ik(&target, &st.q);
    let q = sols.first().ok_or_else(|| {
        format!(
            "unreachable: no IK solution for tool at ({:.3}, {:.3}, {:.3}) in the arm frame",
            target.translation.x, target.translation.y, target.translation.z
        )
    })?;
    ctx.robot
        .move_j(q, ARM_SPEED, ARM_ACCEL)
        .map_err(|e| e.to_string())?;
    settle(&mut ctx.robot)
}

fn offset(p: &Isometry3<f64>, d: Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(p.translation.vector + d), p.rotation)
}

/// Bottom centre of an item in the mock world.
fn item_bottom(ctx: &Ctx<'_>, item: &str) -> Option<[f64; 3]> {
    let c = ctx.robot.item_position(item)?;
    let h = ctx.scenario.world.item(item).map_or(0.0, |i| i.size[2]);
    Some([c[0], c[1], c[2] - h / 2.0])
}

fn row_of<'a>(ctx: &Ctx<'a>, id: &str) -> Option<&'a RowWorld> {
    ctx.scenario.world.row(id)
}

fn pick(ctx: &mut Ctx<'_>, item: &str, at: &str) -> Result<String, String> {
    let size = ctx
        .scenario
        .world
        .item(item)
        .map_or([0.07, 0.07, 0.15], |i| i.size);
    let p = item_bottom(ctx, item).ok_or_else(|| format!("item `{item}` is not in the world"))?;
    let dir = match row_of(ctx, at) {
        Some(r) => [-r.facing[0], -r.facing[1]],
        None => approach_dir(ctx, p),
    };
    let grasp = grasp_pose([p[0], p[1], p[2] + size[2] / 2.0], dir);
    let back = Vector3::new(-dir[0], -dir[1], 0.0) * PRE_GRASP;
    ctx.robot
        .gripper(GripperCommand::Open)
        .map_err(|e| e.to_string())?;
    reach(ctx, &offset(&grasp, back))?;
    reach(ctx, &grasp)?;
    ctx.robot
        .gripper(GripperCommand::Close { force: 40.0 })
        .map_err(|e| e.to_string())?;
    settle(&mut ctx.robot)?;
    let st = ctx.robot.state().map_err(|e| e.to_string())?;
    if st.gripper.holding.as_deref() != Some(item) {
        return Err(format!(
            "grasp failed: gripper holds {:?}, expected `{item}`",
            st.gripper.holding
        ));
    }
    let up = Vector3::new(0.0, 0.0, LIFT);
    reach(ctx, &offset(&grasp, up))?;
    reach(ctx, &offset(&grasp, up + back))?;
    Ok(format!("holding {item}"))
}

/// Horizontal direction from the robot base towards a point.
fn approach_dir(ctx: &mut Ctx<'_>, p: [f64; 3]) -> [f64; 2] {
    let b = ctx.robot.state().map(|s| s.base).unwrap_or_default();
    let (dx, dy) = (p[0] - b.x, p[1] - b.y);
    let n = (dx * dx + dy * dy).sqrt().max(1e-9);
    [dx / n, dy / n]
}

fn place(ctx: &mut Ctx<'_>, item: &str, at: &str) -> Result<String, String> {
    let size = ctx
        .scenario
        .world
        .item(item)
        .map_or([0.07, 0.07, 0.15], |i| i.size);
    let (spot, dir) = if let Some(row) = row_of(ctx, at) {
        let occupied: Vec<[f64; 3]> = ctx
            .scenario
            .world
            .items
            .iter()
            .filter(|i| i.id != item)
            .filter_map(|i| item_bottom(ctx, &i.id))
            .collect();
        let free = row
            .slots
            .iter()
            .find(|s| {
                occupied.iter().all(|o| {
                    (o[2] - s[2]).abs() > 0.03
                        || ((o[0] - s[0]).powi(2) + (o[1] - s[1]).powi(2)).sqrt()
                            > row.slot_width * 0.6
                })
            })
            .ok_or_else(|| format!("row `{at}` has no free slot"))?;
        (*free, [-row.facing[0], -row.facing[1]])
    } else if at == ctx.scenario.world.buffer_id {
        // drop-off spots on the table in front of the base, 0.6 m out (clear of the UR5e's
        // shoulder singularity), spread sideways
        let t = ctx.scenario.world.buffer_table;
        let b = ctx.robot.state().map_err(|e| e.to_string())?.base;
        let (dx, dy) = (t[0] - b.x, t[1] - b.y);
        let n = (dx * dx + dy * dy).sqrt().max(1e-9);
        let (ux, uy) = (dx / n, dy / n);
        let side = 0.1 * ((ctx.buffer_count % 4) as f64 - 1.5);
        let spot = [b.x + ux * 0.6 - uy * side, b.y + uy * 0.6 + ux * side, t[2]];
        (spot, approach_dir(ctx, spot))
    } else {
        return Err(format!("unknown place `{at}`"));
    };
    let hover = 0.01;
    let grasp = grasp_pose([spot[0], spot[1], spot[2] + size[2] / 2.0 + hover], dir);
    let back = Vector3::new(-dir[0], -dir[1], 0.0) * PRE_GRASP;
    let up = Vector3::new(0.0, 0.0, LIFT);
    reach(ctx, &offset(&grasp, up + back))?;
    reach(ctx, &offset(&grasp, up))?;
    reach(ctx, &grasp)?;
    ctx.robot
        .gripper(GripperCommand::Open)
        .map_err(|e| e.to_string())?;
    settle(&mut ctx.robot)?;
    reach(ctx, &offset(&grasp, back))?;
    if at == ctx.scenario.world.buffer_id {
        ctx.buffer_count += 1;
    }
    let where_now = item_bottom(ctx, item).and_then(|p| ctx.scenario.world.locate(p));
    if where_now.as_deref() != Some(at) {
        return Err(format!(
            "placed `{item}` but it is at {:?}, not `{at}`",
            where_now
        ));
    }
    Ok(format!("{item} placed at {at}"))
}
