//! The store skills run unchanged on the kinematic mock (which knows the items) and on a robot
//! that knows nothing of them (the item tracker over a bare mock, as over RTDE); the faults of
//! the one fault list apply where they belong: the robot's on the mock only, the world's on
//! both.

use nalgebra::Isometry3;
use shelfbot::drivers::faults::Fault;
use shelfbot::drivers::items::{ItemTracker, WorldRobot};
use shelfbot::drivers::mock::MockRobot;
use shelfbot::drivers::BasePose;
use shelfbot::planner::PlanStep;
use shelfbot::scenario::Scenario;
use shelfbot::skills::bt::Status;
use shelfbot::skills::exec::{Diagnosis, FailureKind, Outcome, SkillSet};
use shelfbot::skills::store::geometry::{ARM_MOUNT, STOW, TOOL_LENGTH};
use shelfbot::skills::store::{Shared, StoreCtx, StoreSkills};
use shelfbot::world::World;
use std::cell::RefCell;
use std::rc::Rc;
use std::time::Duration;

/// The plan of `scenarios/misplaced_item.yaml`: m1 from the top row to the bottom one.
const MOVE_M1: &[&str] = &[
    "move robot robot-start a-top",
    "pick-up robot m1 a-top n0 n1",
    "move robot a-top a-bottom",
    "put-down robot m1 a-bottom n2 n1",
];

/// The robot at the store's start, arm stowed: the mock itself, or (`tracked`) the item
/// tracker over a mock that knows no items and reports the flange, as a controller does.
fn robot(world: &World, tracked: bool, faults: &[Fault]) -> Box<dyn WorldRobot> {
    let mount = Isometry3::translation(ARM_MOUNT[0], ARM_MOUNT[1], ARM_MOUNT[2]);
    let tool = Isometry3::translation(0.0, 0.0, TOOL_LENGTH);
    let mut m = MockRobot::new().with_mount(mount);
    if !tracked {
        m = m.with_tool(tool);
    }
    let s = world.locations["robot-start"].stand;
    m.set_base(BasePose {
        x: s[0],
        y: s[1],
        theta: s[2],
    });
    m.set_q(STOW);
    if tracked {
        Box::new(ItemTracker::new(m, mount, tool).with_faults(faults))
    } else {
        Box::new(m.with_faults(faults))
    }
}

/// Runs `steps` as the executor does (a tree per step, time passing between ticks) on
/// `scenario`'s store: the first failure's diagnosis, and the skills' context.
fn run(
    scenario: &str,
    tracked: bool,
    faults: &[Fault],
    steps: &[&str],
) -> (Option<Diagnosis>, Shared) {
    let s = Scenario::load(scenario).unwrap();
    let package = shelfbot::package::Package::builtin().unwrap();
    let domain = package.domain.clone();
    let ctx: Shared = Rc::new(RefCell::new(StoreCtx::new(
        s.world.clone(),
        "robot",
        robot(&s.world, tracked, faults),
    )));
    let mut skills = StoreSkills::new(
        ctx.clone(),
        &domain,
        &package.trees,
        Duration::from_millis(10),
    )
    .unwrap();
    for step in steps {
        let words: Vec<&str> = step.split_whitespace().collect();
        let step = PlanStep::new(words[0], &words[1..]);
        let mut tree = skills.tree(&step).unwrap();
        loop {
            match tree.tick_once().unwrap() {
                Status::Running => skills.advance().unwrap(),
                Status::Failure => {
                    let d = skills.diagnose(&step, Outcome::Failed(&tree));
                    return (Some(d), ctx);
                }
                _ => break,
            }
        }
    }
    (None, ctx)
}

#[test]
fn the_same_skills_move_an_item_on_the_mock_and_with_tracked_items() {
    let (mock, mock_ctx) = run("scenarios/misplaced_item.yaml", false, &[], MOVE_M1);
    let (tracked, tracked_ctx) = run("scenarios/misplaced_item.yaml", true, &[], MOVE_M1);
    assert_eq!((&mock, &tracked), (&None, &None));
    let (a, b) = (
        mock_ctx.borrow().final_locations(),
        tracked_ctx.borrow().final_locations(),
    );
    assert_eq!(a["m1"].as_deref(), Some("a-bottom"));
    assert_eq!(a, b, "both backends end with the store in the same state");
    assert!(tracked_ctx.borrow_mut().held().is_none());
}

#[test]
fn a_grasp_slip_is_a_robot_fault_the_mock_applies_and_the_tracker_leaves_out() {
    let slip = [Fault::GraspSlip {
        item: "m1".into(),
        attempt: 1,
    }];
    let (d, ctx) = run("scenarios/misplaced_item.yaml", false, &slip, MOVE_M1);
    let d = d.expect("the grasp slips");
    assert_eq!(d.kind, FailureKind::GraspSlip, "{}", d.detail);
    assert_eq!(ctx.borrow().item_location("m1").as_deref(), Some("a-top"));
    let (d, _) = run("scenarios/misplaced_item.yaml", true, &slip, MOVE_M1);
    assert_eq!(d, None);
}

#[test]
fn a_blocked_cell_is_a_world_fault_both_backends_apply() {
    let blocked = [Fault::BlockedCell {
        cell: (3, 3),
        from_action: 1,
    }];
    for tracked in [false, true] {
        let (d, ctx) = run(
            "scenarios/fault_blocked_aisle.yaml",
            tracked,
            &blocked,
            &MOVE_M1[..1],
        );
        let d = d.expect("the aisle is blocked");
        assert_eq!(d.kind, FailureKind::AisleBlocked, "{}", d.detail);
        assert!(d.detail.contains("cell (3, 3)"), "{}", d.detail);
        assert!(
            ctx.borrow().known_map().occupied(3, 3),
            "the robot learnt it"
        );
    }
}

#[test]
fn an_item_taken_when_its_action_starts_is_gone_on_both_backends() {
    let taken = [Fault::ItemTaken {
        item: "m1".into(),
        action: 2,
    }];
    for tracked in [false, true] {
        let (d, ctx) = run("scenarios/misplaced_item.yaml", tracked, &taken, MOVE_M1);
        let d = d.expect("m1 is gone");
        assert_eq!(d.kind, FailureKind::ItemNotFound, "{}", d.detail);
        assert_eq!(ctx.borrow().item_location("m1"), None, "tracked: {tracked}");
        assert_eq!(ctx.borrow().item_location("j1").as_deref(), Some("a-top"));
    }
}
