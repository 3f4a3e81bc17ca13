//! # grasp: pick and place plans after MoveIt Task Constructor
//!
//! A pick is: transit (joint move) to the pre-grasp pose 0.12 m back along the tool axis, open
//! the gripper to the item width plus 2 cm, approach on a straight line, close until the force
//! limit ([`ParallelGripper`]), attach, lift 0.03 m, retreat 0.15 m straight out of the shelf.
//! A place is: transit to 0.08 m above the target, lower, open, detach, retreat 0.15 m along the
//! tool axis. Grasp candidates are front grasps (tool axis into the shelf, fingers closing across
//! the item's width; level, pitched 20 deg down, each also with the wrist turned 180 deg) and top
//! grasps; for each candidate the IK solutions are tried nearest first, and the first candidate
//! whose every stage is IK-feasible, within the joint limits and collision-free (arm capsules,
//! fingers and held item against the [`World`], transit sampled every 20 ms, Cartesian stages at
//! every IK step) wins. When none is, [`MotionError::NoFeasibleGrasp`] lists one reason per
//! candidate.
//!
//! Frames: everything is in the arm's base frame; an [`Item`]'s x axis points into the shelf
//! (away from the robot), y along the row, z up.
//!
//! May depend on: [`crate::kinematics`], [`crate::math`], the motion collision, gripper, trajectory and error modules.

use super::collision::{ArmModel, Attached, BoxObstacle, GripperState, World};
use super::error::MotionError;
use super::gripper::{GripReport, GripStatus, GripperCommand, ParallelGripper};
use super::trajectory::{plan_cartesian_line, plan_joint_move, CartesianLimits, JointTrajectory};
use crate::kinematics::{ur5e, JointLimits};
use crate::math::{Joints, Pose, Vector3};
use nalgebra::{Rotation3, UnitQuaternion};

/// An item: a box in the base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    /// Name (also the name of its obstacle in the world, which the pick ignores).
    pub name: String,
    /// Centre pose; x into the shelf, y along the row, z up.
    pub pose: Pose,
    /// Full extents along the item axes (m).
    pub size: Vector3<f64>,
}

impl Default for Item {
    fn default() -> Self {
        Self {
            name: String::new(),
            pose: Pose::identity(),
            size: Vector3::new(0.05, 0.05, 0.1),
        }
    }
}

impl Item {
    /// The item as a collision box.
    pub fn obstacle(&self) -> BoxObstacle {
        BoxObstacle::new(&self.name, self.pose, self.size * 0.5)
    }
}

/// The stage a segment belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Joint move to the pre-grasp (or above-place) pose.
    Transit,
    /// Opening to the pre-shape width.
    OpenGripper,
    /// Straight line to the grasp pose.
    Approach,
    /// Closing on the item.
    Close,
    /// Item attached to the flange.
    Attach,
    /// Straight line up.
    Lift,
    /// Straight line away.
    Retreat,
    /// Straight line down to the place pose.
    Lower,
    /// Opening to release.
    Release,
    /// Item detached.
    Detach,
}

/// One step of a motion plan.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // plans hold a handful of segments; no boxing needed
pub enum Segment {
    /// A timed arm motion.
    Arm {
        /// Stage.
        stage: Stage,
        /// The trajectory (joint move or Cartesian line).
        trajectory: JointTrajectory,
    },
    /// A gripper command with its simulated outcome.
    Gripper {
        /// Stage.
        stage: Stage,
        /// The command.
        command: GripperCommand,
        /// What the gripper model reports for it.
        expected: GripReport,
    },
    /// The item becomes part of the arm.
    Attach {
        /// The held item.
        attached: Attached,
    },
    /// The item is released.
    Detach {
        /// Item name.
        item: String,
    },
}

/// A pick or place plan.
#[derive(Debug, Clone)]
pub struct MotionPlan {
    /// The segments, in order.
    pub segments: Vec<Segment>,
    /// The winning candidate's name (e.g. `front`, `top_flipped`).
    pub candidate: String,
    /// Joints at the end of the plan.
    pub final_joints: Joints,
    /// What is held at the end (pick: the item; place: nothing).
    pub attached: Option<Attached>,
    /// Gripper opening at the end (m).
    pub final_opening: f64,
}

impl MotionPlan {
    /// Total duration of arm and gripper segments (s).
    pub fn duration(&self) -> f64 {
        self.segments
            .iter()
            .map(|s| match s {
                Segment::Arm { trajectory, .. } => trajectory.duration(),
                Segment::Gripper { expected, .. } => expected.duration,
                _ => 0.0,
            })
            .sum()
    }

    /// Every arm trajectory in order.
    pub fn trajectories(&self) -> impl Iterator<Item = (Stage, &JointTrajectory)> {
        self.segments.iter().filter_map(|s| match s {
            Segment::Arm { stage, trajectory } => Some((*stage, trajectory)),
            _ => None,
        })
    }
}

/// Shared settings of pick and place.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspSettings {
    /// Joint limits.
    pub limits: JointLimits,
    /// Arm and gripper geometry.
    pub arm: ArmModel,
    /// Gripper model.
    pub gripper: ParallelGripper,
    /// Cartesian limits for approach, lift, lower and retreat.
    pub cartesian: CartesianLimits,
    /// Pre-grasp distance along the tool axis (m), 0.10-0.15.
    pub pregrasp: f64,
    /// Lift after the grasp (m), 0.01-0.10.
    pub lift: f64,
    /// Retreat out of the shelf after the lift (m).
    pub retreat: f64,
    /// Lowering distance when placing (m), 0.03-0.13.
    pub place_lower: f64,
    /// Retreat after placing (m), 0.12-0.25.
    pub place_retreat: f64,
    /// Transit trajectories are checked for collisions every this many seconds.
    pub transit_check_dt: f64,
}

impl Default for GraspSettings {
    fn default() -> Self {
        Self {
            limits: JointLimits::default(),
            arm: ArmModel::default(),
            gripper: ParallelGripper::default(),
            cartesian: CartesianLimits::default(),
            pregrasp: 0.12,
            lift: 0.03,
            retreat: 0.15,
            place_lower: 0.08,
            place_retreat: 0.15,
            transit_check_dt: 0.02,
        }
    }
}

/// A pick request.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PickRequest {
    /// The item to pick (its obstacle in `world`, if any, is ignored where the fingers enclose it).
    pub item: Item,
    /// Shelf boards, neighbouring items, anything else.
    pub world: World,
    /// Current joints.
    pub start: Joints,
    /// Current gripper opening (m).
    pub start_opening: f64,
    /// Settings.
    pub settings: GraspSettings,
}

/// A place request.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlaceRequest {
    /// The held item (from the pick plan).
    pub attached: Option<Attached>,
    /// Where the item's centre should end up (its z axis up); yaw is free in 90 deg steps.
    pub target: Pose,
    /// The world (the buffer surface and anything near it).
    pub world: World,
    /// Current joints.
    pub start: Joints,
    /// Current gripper opening (m).
    pub start_opening: f64,
    /// Settings.
    pub settings: GraspSettings,
}

struct Candidate {
    name: String,
    /// TCP pose at the grasp (tool z = approach direction, tool y = closing axis).
    tcp: Pose,
    /// Item extent across the fingers (m).
    width: f64,
}

fn frame_from_zy(z: Vector3<f64>, y: Vector3<f64>) -> UnitQuaternion<f64> {
    let z = z.normalize();
    let y = (y - z * z.dot(&y)).normalize();
    let x = y.cross(&z);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[x, y, z]))
}

/// Half extent of the item along a unit direction (support function of the box).
fn half_extent_along(item: &Item, dir: &Vector3<f64>) -> f64 {
    let r = item.pose.rotation;
    let h = item.size * 0.5;
    (0..3)
        .map(|i| {
            let axis = r * Vector3::ith(i, 1.0);
            axis.dot(dir).abs() * h[i]
        })
        .sum()
}

fn candidates(item: &Item, arm: &ArmModel) -> Vec<Candidate> {
    let r = item.pose.rotation;
    let (ix, iy, iz) = (r * Vector3::x(), r * Vector3::y(), r * Vector3::z());
    let c = item.pose.translation.vector;
    let pitch = 20f64.to_radians();
    let mut out = Vec::new();
    let mut push = |name: &str, approach: Vector3<f64>, closing: Vector3<f64>, width: f64| {
        let a = approach.normalize();
        let depth = half_extent_along(item, &a);
        let d_in = (arm.finger_length * 0.5).min(depth);
        let p = c - a * (depth - d_in);
        for (suffix, sign) in [("", 1.0), ("_flipped", -1.0)] {
            out.push(Candidate {
                name: format!("{name}{suffix}"),
                tcp: Pose::from_parts(p.into(), frame_from_zy(a, closing * sign)),
                width,
            });
        }
    };
    push("front", ix, iy, item.size.y);
    let down = (ix * pitch.cos() - iz * pitch.sin()).normalize();
    push("front_down20", down, iy, item.size.y);
    push("top", -iz, iy, item.size.y);
    push("top_across", -iz, ix, item.size.x);
    out
}

/// The reason of the nearest IK branch, and how many branches failed.
fn branches_reason(n: usize, first: Option<String>) -> String {
    let r = first.unwrap_or_default();
    if n > 1 {
        format!("{r} (nearest of {n} IK branches; all fail)")
    } else {
        r
    }
}

fn hit_reason(stage: &str, hit: &super::collision::Hit) -> String {
    format!("{stage}: {} would hit {}", hit.link, hit.object)
}

fn check_trajectory(
    world: &World,
    s: &GraspSettings,
    t: &JointTrajectory,
    gripper: &GripperState<'_>,
    ignore: &[&str],
    stage: &str,
    dt: f64,
) -> Result<(), String> {
    for (time, q) in t.sample_positions(dt) {
        s.limits
            .check_position(&q)
            .map_err(|e| format!("{stage}: {}", MotionError::from(e)))?;
        world
            .check_except(&s.arm, &q, Some(gripper), ignore)
            .map_err(|h| format!("{} at t = {time:.2} s", hit_reason(stage, &h)))?;
    }
    Ok(())
}

fn line(
    q0: &Joints,
    target: &Pose,
    s: &GraspSettings,
    stage: &str,
) -> Result<JointTrajectory, String> {
    plan_cartesian_line(q0, target, &s.cartesian, &s.limits).map_err(|e| format!("{stage}: {e}"))
}

/// The dense-IK step in seconds used to check Cartesian stages (about every IK step).
const LINE_CHECK_DT: f64 = 0.005;

/// Plans a pick; see the [module docs](self).
///
/// # Errors
/// [`MotionError::NoFeasibleGrasp`] with one reason per candidate, or
/// [`MotionError::JointOutOfLimit`] / [`MotionError::InvalidInput`] for a bad start.
pub fn plan_pick(req: &PickRequest) -> Result<MotionPlan, MotionError> {
    let s = &req.settings;
    s.limits.check_position(&req.start)?;
    if !req.item.size.iter().all(|v| v.is_finite() && *v > 0.0) {
        return Err(MotionError::InvalidInput {
            what: format!("item {} has size {:?}", req.item.name, req.item.size),
        });
    }
    let mut reasons = Vec::new();
    for cand in candidates(&req.item, &s.arm) {
        match try_pick(req, &cand) {
            Ok(plan) => {
                tracing::debug!(item = %req.item.name, candidate = %cand.name, "pick planned");
                return Ok(plan);
            }
            Err(r) => {
                tracing::debug!(item = %req.item.name, candidate = %cand.name, reason = %r, "grasp candidate rejected");
                reasons.push(format!("{}: {r}", cand.name));
            }
        }
    }
    Err(MotionError::NoFeasibleGrasp {
        item: req.item.name.clone(),
        reasons,
    })
}

fn try_pick(req: &PickRequest, cand: &Candidate) -> Result<MotionPlan, String> {
    let s = &req.settings;
    let g = &s.gripper;
    let clearance = 0.01;
    if cand.width + 2.0 * clearance > g.max_opening {
        return Err(format!(
            "item is {:.3} m across the fingers, more than the {:.3} m stroke less 2 x {clearance} m clearance",
            cand.width, g.max_opening
        ));
    }
    let preshape = (cand.width + 2.0 * clearance).min(g.max_opening);
    let grasp_flange = cand.tcp * s.arm.tcp().inverse();
    let a = cand.tcp.rotation * Vector3::z();
    let pre_flange = Pose::from_parts(
        (grasp_flange.translation.vector - a * s.pregrasp).into(),
        grasp_flange.rotation,
    );
    let item_name = req.item.name.as_str();
    let ignore = [item_name];
    let open = GripperState {
        opening: preshape,
        attached: None,
    };
    // Check the grasp itself before any IK: fingers at the pre-shape width and closed on the item.
    let sols = ur5e::ik_with_limits(&grasp_flange, &req.start, &s.limits);
    if sols.is_empty() {
        return Err("grasp pose unreachable (no IK solution within the joint limits)".into());
    }
    let pre_sols = ur5e::ik_with_limits(&pre_flange, &req.start, &s.limits);
    if pre_sols.is_empty() {
        return Err("pre-grasp pose unreachable (no IK solution within the joint limits)".into());
    }
    let mut first = None;
    let n = pre_sols.len();
    for q_pre in pre_sols {
        match try_pick_branch(req, cand, &q_pre, &grasp_flange, preshape, &open, &ignore) {
            Ok(p) => return Ok(p),
            Err(e) => {
                first.get_or_insert(e);
            }
        }
    }
    Err(branches_reason(n, first))
}

/// The gripper states and the collision exceptions of one pick branch.
struct PickGrip<'a> {
    preshape: f64,
    open: &'a GripperState<'a>,
    ignore: &'a [&'a str],
}

#[allow(clippy::too_many_arguments)]
fn try_pick_branch(
    req: &PickRequest,
    cand: &Candidate,
    q_pre: &Joints,
    grasp_flange: &Pose,
    preshape: f64,
    open: &GripperState<'_>,
    ignore: &[&str],
) -> Result<MotionPlan, String> {
    let grip = PickGrip {
        preshape,
        open,
        ignore,
    };
    let transit = pick_transit(req, q_pre, &grip)?;
    let (approach, close) = pick_approach_and_close(req, cand, q_pre, grasp_flange, &grip)?;
    let q_grasp = approach.end();
    let (flange, attached) = attach_item(req, &q_grasp);
    let holding = GripperState {
        opening: close.width,
        attached: Some(&attached),
    };
    let (lift, retreat) = pick_lift_and_retreat(req, cand, &q_grasp, &flange, &holding, ignore)?;
    let final_joints = retreat.end();
    let g = &req.settings.gripper;
    let segments = vec![
        Segment::Gripper {
            stage: Stage::OpenGripper,
            command: GripperCommand::Open { width: preshape },
            expected: g.open(req.start_opening, preshape),
        },
        arm(Stage::Transit, transit),
        arm(Stage::Approach, approach),
        Segment::Gripper {
            stage: Stage::Close,
            command: GripperCommand::Close {
                force: g.force_limit,
            },
            expected: close,
        },
        Segment::Attach {
            attached: attached.clone(),
        },
        arm(Stage::Lift, lift),
        arm(Stage::Retreat, retreat),
    ];
    Ok(MotionPlan {
        segments,
        candidate: cand.name.clone(),
        final_joints,
        attached: Some(attached),
        final_opening: close.width,
    })
}

fn arm(stage: Stage, trajectory: JointTrajectory) -> Segment {
    Segment::Arm { stage, trajectory }
}

/// The pre-grasp configuration must be free; the transit from the start to it, with the
/// gripper pre-shaped.
fn pick_transit(
    req: &PickRequest,
    q_pre: &Joints,
    grip: &PickGrip<'_>,
) -> Result<JointTrajectory, String> {
    let s = &req.settings;
    let w = &req.world;
    w.check_except(&s.arm, q_pre, Some(grip.open), grip.ignore)
        .map_err(|h| hit_reason("pre-grasp", &h))?;
    let transit =
        plan_joint_move(&req.start, q_pre, &s.limits).map_err(|e| format!("transit: {e}"))?;
    let start_state = GripperState {
        opening: req.start_opening.max(grip.preshape),
        attached: None,
    };
    check_trajectory(
        w,
        s,
        &transit,
        &start_state,
        &[],
        "transit",
        s.transit_check_dt,
    )?;
    Ok(transit)
}

/// The straight approach to the grasp, and the close on the item (which must detect it and
/// leave the arm free).
fn pick_approach_and_close(
    req: &PickRequest,
    cand: &Candidate,
    q_pre: &Joints,
    grasp_flange: &Pose,
    grip: &PickGrip<'_>,
) -> Result<(JointTrajectory, GripReport), String> {
    let s = &req.settings;
    let w = &req.world;
    let approach = line(q_pre, grasp_flange, s, "approach")?;
    check_trajectory(
        w,
        s,
        &approach,
        grip.open,
        grip.ignore,
        "approach",
        LINE_CHECK_DT,
    )?;
    let close = s.gripper.close(grip.preshape, Some(cand.width));
    if close.status != GripStatus::ObjectDetected {
        return Err("the gripper model reports an empty close".into());
    }
    let closed = GripperState {
        opening: close.width,
        attached: None,
    };
    w.check_except(&s.arm, &approach.end(), Some(&closed), grip.ignore)
        .map_err(|h| hit_reason("close", &h))?;
    Ok((approach, close))
}

/// The flange at the grasp and the item attached to it.
fn attach_item(req: &PickRequest, q_grasp: &Joints) -> (Pose, Attached) {
    let flange = ur5e::fk(q_grasp);
    // The held box shrinks by the margin plus 1 mm so that it may rest on its board.
    let shrink = req.settings.arm.margin + 0.001;
    let attached = Attached {
        name: req.item.name.clone(),
        in_flange: flange.inverse() * req.item.pose,
        half_extents: (req.item.size * 0.5).map(|v| (v - shrink).max(0.001)),
    };
    (flange, attached)
}

/// The lift off the board and the retreat straight out of the shelf, holding the item.
fn pick_lift_and_retreat(
    req: &PickRequest,
    cand: &Candidate,
    q_grasp: &Joints,
    flange: &Pose,
    holding: &GripperState<'_>,
    ignore: &[&str],
) -> Result<(JointTrajectory, JointTrajectory), String> {
    let s = &req.settings;
    let w = &req.world;
    let lift_target = Pose::from_parts(
        (flange.translation.vector + Vector3::z() * s.lift).into(),
        flange.rotation,
    );
    let lift = line(q_grasp, &lift_target, s, "lift")?;
    check_trajectory(w, s, &lift, holding, ignore, "lift", LINE_CHECK_DT)?;
    // Retreat straight out of the shelf: opposite to the horizontal part of the approach (or
    // straight up for a top grasp).
    let a = cand.tcp.rotation * Vector3::z();
    let horiz = Vector3::new(a.x, a.y, 0.0);
    let back = if horiz.norm() > 0.2 {
        -horiz.normalize()
    } else {
        Vector3::z()
    };
    let retreat_target = Pose::from_parts(
        (lift_target.translation.vector + back * s.retreat).into(),
        flange.rotation,
    );
    let retreat = line(&lift.end(), &retreat_target, s, "retreat")?;
    check_trajectory(w, s, &retreat, holding, ignore, "retreat", LINE_CHECK_DT)?;
    Ok((lift, retreat))
}

/// Plans a place; see the [module docs](self).
///
/// # Errors
/// [`MotionError::InvalidInput`] when nothing is held, [`MotionError::NoFeasibleGrasp`] (for the
/// held item) with one reason per placement candidate.
pub fn plan_place(req: &PlaceRequest) -> Result<MotionPlan, MotionError> {
    let s = &req.settings;
    s.limits.check_position(&req.start)?;
    let Some(att) = &req.attached else {
        return Err(MotionError::InvalidInput {
            what: "place without a held item".into(),
        });
    };
    let mut reasons = Vec::new();
    for k in 0..4 {
        let yaw = k as f64 * std::f64::consts::FRAC_PI_2;
        let target = Pose::from_parts(
            req.target.translation,
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * req.target.rotation,
        );
        let name = format!("yaw{}", k * 90);
        match try_place(req, att, &target, &name) {
            Ok(p) => return Ok(p),
            Err(r) => reasons.push(format!("{name}: {r}")),
        }
    }
    Err(MotionError::NoFeasibleGrasp {
        item: att.name.clone(),
        reasons,
    })
}

/// Where one place candidate puts the flange, and the gripper holding the item.
struct PlaceGoal<'a> {
    att: &'a Attached,
    target: &'a Pose,
    place_flange: Pose,
    holding: GripperState<'a>,
}

fn try_place(
    req: &PlaceRequest,
    att: &Attached,
    target: &Pose,
    name: &str,
) -> Result<MotionPlan, String> {
    let s = &req.settings;
    let place_flange = target * att.in_flange.inverse();
    let above = Pose::from_parts(
        (place_flange.translation.vector + Vector3::z() * s.place_lower).into(),
        place_flange.rotation,
    );
    let goal = PlaceGoal {
        att,
        target,
        place_flange,
        holding: GripperState {
            opening: req.start_opening,
            attached: Some(att),
        },
    };
    let sols = ur5e::ik_with_limits(&above, &req.start, &s.limits);
    if sols.is_empty() {
        return Err("above-place pose unreachable (no IK solution within the joint limits)".into());
    }
    let mut first = None;
    let n = sols.len();
    for q_above in sols {
        match try_place_branch(req, &goal, &q_above, name) {
            Ok(p) => return Ok(p),
            Err(e) => {
                first.get_or_insert(e);
            }
        }
    }
    Err(branches_reason(n, first))
}

/// One IK branch of a place: transit above the place, lower, release, retreat.
fn try_place_branch(
    req: &PlaceRequest,
    goal: &PlaceGoal<'_>,
    q_above: &Joints,
    name: &str,
) -> Result<MotionPlan, String> {
    let s = &req.settings;
    let g = &s.gripper;
    let w = &req.world;
    let holding = &goal.holding;
    w.check(&s.arm, q_above, Some(holding))
        .map_err(|h| hit_reason("above-place", &h))?;
    let transit =
        plan_joint_move(&req.start, q_above, &s.limits).map_err(|e| format!("transit: {e}"))?;
    check_trajectory(w, s, &transit, holding, &[], "transit", s.transit_check_dt)?;
    let lower = line(q_above, &goal.place_flange, s, "lower")?;
    check_trajectory(w, s, &lower, holding, &[], "lower", LINE_CHECK_DT)?;
    let q_place = lower.end();
    let release_width = (req.start_opening + 0.02).min(g.max_opening);
    let opened = GripperState {
        opening: release_width,
        attached: None,
    };
    w.check(&s.arm, &q_place, Some(&opened))
        .map_err(|h| hit_reason("release", &h))?;
    let retreat = place_retreat(req, goal, &q_place, &opened)?;
    let final_joints = retreat.end();
    Ok(MotionPlan {
        segments: vec![
            arm(Stage::Transit, transit),
            arm(Stage::Lower, lower),
            Segment::Gripper {
                stage: Stage::Release,
                command: GripperCommand::Open {
                    width: release_width,
                },
                expected: g.open(req.start_opening, release_width),
            },
            Segment::Detach {
                item: goal.att.name.clone(),
            },
            arm(Stage::Retreat, retreat),
        ],
        candidate: name.to_string(),
        final_joints,
        attached: None,
        final_opening: release_width,
    })
}

/// The retreat back along the tool axis after the release, with the item now part of the
/// world.
fn place_retreat(
    req: &PlaceRequest,
    goal: &PlaceGoal<'_>,
    q_place: &Joints,
    opened: &GripperState<'_>,
) -> Result<JointTrajectory, String> {
    let s = &req.settings;
    let mut after = req.world.clone();
    after.obstacles.push(BoxObstacle::new(
        &goal.att.name,
        *goal.target,
        goal.att.half_extents,
    ));
    let flange = ur5e::fk(q_place);
    let back = flange.rotation * Vector3::z();
    let retreat_target = Pose::from_parts(
        (flange.translation.vector - back * s.place_retreat).into(),
        flange.rotation,
    );
    let retreat = line(q_place, &retreat_target, s, "place retreat")?;
    check_trajectory(
        &after,
        s,
        &retreat,
        opened,
        &[],
        "place retreat",
        LINE_CHECK_DT,
    )?;
    Ok(retreat)
}
