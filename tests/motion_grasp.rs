//! Pick and place: an item from a shelf row into the gripper and onto the buffer, with every
//! sample collision-free and within the joint limits; and a row so tight that the only grasps
//! collide, which must fail with a clear reason.

#![allow(clippy::needless_range_loop)] // joint loops index several arrays at once

use shelfbot::kinematics::ur5e;
use shelfbot::math::{pose_error, Pose, Vector3};
use shelfbot::skills::motion::collision::{Attached, BoxObstacle, GripperState, World};
use shelfbot::skills::motion::grasp::{
    plan_pick, plan_place, Item, PickRequest, PlaceRequest, Segment, Stage,
};
use shelfbot::skills::motion::gripper::GripperCommand;
use shelfbot::skills::motion::MotionError;

/// Shelf front face at x = 0.55 m (arm base frame), 0.4 m deep, boards 2 cm thick.
const FACE_X: f64 = 0.55;

fn board(name: &str, top_z: f64) -> BoxObstacle {
    BoxObstacle::new(
        name,
        Pose::translation(FACE_X + 0.2, 0.0, top_z - 0.01),
        Vector3::new(0.2, 0.6, 0.01),
    )
}

fn item(name: &str, y: f64, board_top: f64) -> Item {
    let size = Vector3::new(0.08, 0.06, 0.15);
    Item {
        name: name.into(),
        pose: Pose::translation(FACE_X + 0.01 + size.x / 2.0, y, board_top + size.z / 2.0),
        size,
    }
}

/// A row of three items on the board at z = -0.1 m, the board above at `above_z`, neighbours at
/// +-`spacing` (centre to centre).
fn shelf(spacing: f64, above_z: f64) -> (Item, World) {
    let target = item("target", 0.0, -0.1);
    let left = item("left", spacing, -0.1);
    let right = item("right", -spacing, -0.1);
    let world = World {
        obstacles: vec![
            board("board_lower", -0.1),
            board("board_upper", above_z),
            // Side wall of the shelf section.
            BoxObstacle::new(
                "wall",
                Pose::translation(FACE_X + 0.2, 0.62, 0.1),
                Vector3::new(0.2, 0.01, 0.4),
            ),
            target.obstacle(),
            left.obstacle(),
            right.obstacle(),
        ],
    };
    (target, world)
}

/// A ready pose: flange 0.3 m ahead, 0.1 m up, tool pointing into the shelf.
fn ready() -> [f64; 6] {
    let r = nalgebra::Rotation3::from_basis_unchecked(&[-Vector3::z(), Vector3::y(), Vector3::x()]);
    let p = Pose::from_parts(
        nalgebra::Translation3::new(0.3, 0.0, 0.1),
        nalgebra::UnitQuaternion::from_rotation_matrix(&r),
    );
    let seed = [0.0, -1.8, 1.8, -1.57, -1.57, 0.0];
    ur5e::ik(&p, &seed)[0]
}

/// Replays a plan and checks every 5 ms sample against the world and the joint limits, with the
/// gripper opening and held item as the segments say.
fn replay(
    plan_segments: &[Segment],
    world: &mut World,
    mut opening: f64,
    mut held: Option<Attached>,
    grasped: &str,
) -> usize {
    let limits = shelfbot::skills::motion::JointLimits::default();
    let arm = shelfbot::skills::motion::collision::ArmModel::default();
    let mut samples = 0;
    for seg in plan_segments {
        match seg {
            Segment::Arm { stage, trajectory } => {
                trajectory.check_limits(&limits, 0.001, 1e-9).unwrap();
                // While approaching, the fingers enclose the grasped item: it is ignored.
                let ignore: Vec<&str> = if *stage == Stage::Approach {
                    vec![grasped]
                } else {
                    vec![]
                };
                for (t, q) in trajectory.sample_positions(0.005) {
                    limits.check_position(&q).unwrap();
                    let g = GripperState {
                        opening,
                        attached: held.as_ref(),
                    };
                    if let Err(h) = world.check_except(&arm, &q, Some(&g), &ignore) {
                        panic!("{stage:?} at t = {t:.3}: {} hits {}", h.link, h.object);
                    }
                    samples += 1;
                }
            }
            Segment::Gripper {
                command, expected, ..
            } => {
                opening = expected.width;
                if let GripperCommand::Close { .. } = command {
                    assert!(matches!(
                        expected.status,
                        shelfbot::skills::motion::gripper::GripStatus::ObjectDetected
                    ));
                }
            }
            Segment::Attach { attached } => {
                world.obstacles.retain(|o| o.name != attached.name);
                held = Some(attached.clone());
            }
            Segment::Detach { item } => {
                let a = held.take().unwrap();
                assert_eq!(&a.name, item);
            }
        }
    }
    samples
}

#[test]
fn pick_from_shelf_row_and_place_on_buffer() {
    let (target, mut world) = shelf(0.12, 0.3);
    let start = ready();
    assert!(
        world.check(&Default::default(), &start, None).is_ok(),
        "ready pose collides"
    );
    let pick = plan_pick(&PickRequest {
        item: target.clone(),
        world: world.clone(),
        start,
        start_opening: 0.085,
        ..Default::default()
    })
    .unwrap_or_else(|e| panic!("{e}"));
    let stages: Vec<_> = pick
        .segments
        .iter()
        .map(|s| match s {
            Segment::Arm { stage, .. } | Segment::Gripper { stage, .. } => format!("{stage:?}"),
            Segment::Attach { .. } => "Attach".into(),
            Segment::Detach { .. } => "Detach".into(),
        })
        .collect();
    assert_eq!(
        stages,
        [
            "OpenGripper",
            "Transit",
            "Approach",
            "Close",
            "Attach",
            "Lift",
            "Retreat"
        ]
    );
    let held = pick.attached.clone().unwrap();
    assert_eq!(held.name, "target");
    // The approach ends with the TCP inside the item, fingers across its 6 cm width.
    let approach_end = pick
        .trajectories()
        .find(|(s, _)| *s == Stage::Approach)
        .unwrap()
        .1
        .end();
    let item_from_flange = ur5e::fk(&approach_end) * held.in_flange;
    let (dt, dr) = pose_error(&item_from_flange, &target.pose);
    assert!(dt < 1e-9 && dr < 1e-9);

    let n1 = replay(&pick.segments, &mut world, 0.085, None, "target");
    assert!(n1 > 100);
    // Lifted by 3 cm and out of the shelf.
    let carried = ur5e::fk(&pick.final_joints) * held.in_flange;
    assert!((carried.translation.vector.z - target.pose.translation.vector.z - 0.03).abs() < 1e-6);
    assert!(carried.translation.vector.x < FACE_X);

    // Buffer: a tray on the platform to the robot's right, top at z = -0.18 m.
    let buffer = BoxObstacle::new(
        "buffer",
        Pose::translation(0.05, -0.45, -0.2),
        Vector3::new(0.15, 0.1, 0.02),
    );
    world.obstacles.push(buffer);
    let place_target = Pose::translation(0.05, -0.45, -0.18 + 0.075);
    let place = plan_place(&PlaceRequest {
        attached: Some(held.clone()),
        target: place_target,
        world: world.clone(),
        start: pick.final_joints,
        start_opening: pick.final_opening,
        ..Default::default()
    })
    .unwrap_or_else(|e| panic!("{e}"));
    let lower_end = place
        .trajectories()
        .find(|(s, _)| *s == Stage::Lower)
        .unwrap()
        .1
        .end();
    let placed = ur5e::fk(&lower_end) * held.in_flange;
    assert!((placed.translation.vector - place_target.translation.vector).norm() < 1e-6);
    // Upright: the item's z axis still points up.
    assert!(((placed.rotation * Vector3::z()).z - 1.0).abs() < 1e-6);
    let n2 = replay(
        &place.segments,
        &mut world,
        pick.final_opening,
        Some(held),
        "",
    );
    assert!(n2 > 100);
    assert!(place.attached.is_none());
    assert!(pick.duration() > 0.0 && place.duration() > 0.0);
    eprintln!(
        "pick: {} ({:.2} s, {n1} samples checked); place: {} ({:.2} s, {n2} samples checked)",
        pick.candidate,
        pick.duration(),
        place.candidate,
        place.duration()
    );
}

#[test]
fn tight_row_fails_with_a_clear_reason() {
    // Neighbours 7 mm away on both sides (fingers are 10 mm thick) and the board above 2 cm
    // over the item: every front grasp puts a finger into a neighbour, every top grasp hits the
    // board above.
    let (target, world) = shelf(0.06 + 0.007, -0.1 + 0.15 + 0.02);
    let err = plan_pick(&PickRequest {
        item: target,
        world,
        start: ready(),
        start_opening: 0.085,
        ..Default::default()
    })
    .unwrap_err();
    let MotionError::NoFeasibleGrasp { item, reasons } = &err else {
        panic!("unexpected error {err}");
    };
    assert_eq!(item, "target");
    assert_eq!(reasons.len(), 8, "{reasons:#?}");
    let msg = err.to_string();
    eprintln!("{msg}");
    assert!(
        msg.starts_with("motion: no feasible grasp for target: front: "),
        "{msg}"
    );
    for r in reasons {
        assert!(
            r.contains("would hit")
                || r.contains("unreachable")
                || r.contains("broken")
                || r.contains("stroke"),
            "{r}"
        );
    }
    // The front grasps fail on a neighbour, the top grasps on the board above.
    assert!(
        reasons
            .iter()
            .any(|r| r.starts_with("front:") && (r.contains("left") || r.contains("right"))),
        "{reasons:#?}"
    );
    assert!(
        reasons
            .iter()
            .filter(|r| r.starts_with("top"))
            .all(|r| r.contains("board_upper")
                || r.contains("unreachable")
                || r.contains("stroke")),
        "{reasons:#?}"
    );
}

#[test]
fn item_wider_than_the_stroke_is_refused() {
    let (mut target, world) = shelf(0.2, 0.3);
    target.size = Vector3::new(0.12, 0.12, 0.15);
    let err = plan_pick(&PickRequest {
        item: target,
        world,
        start: ready(),
        start_opening: 0.085,
        ..Default::default()
    })
    .unwrap_err();
    assert!(err.to_string().contains("stroke"), "{err}");
}
