//! Tests of the store skills: the same nodes on the kinematic mock (which knows the items) and
//! on a robot that knows nothing of them (the item tracker over a bare mock), with faults from
//! the one fault list.

use super::geometry::{ARM_MOUNT, STOW, TOOL_LENGTH};
use super::*;
use crate::drivers::faults::Fault;
use crate::drivers::items::ItemTracker;
use crate::drivers::mock::MockRobot;
use crate::drivers::BasePose;
use crate::scenario::Scenario;
use crate::skills::bt::{Blackboard, Factory, ManualClock, Status};
use nalgebra::Isometry3;

/// The plan of `scenarios/misplaced_item.yaml`: m1 from the top row to the bottom one.
const MOVE_M1: &str = r#"<root BTCPP_format="4"><BehaviorTree ID="plan"><Sequence>
  <NavigateTo robot="robot" from="robot-start" goal="a-top"/>
  <PickUp robot="robot" item="m1" at="a-top"/>
  <NavigateTo robot="robot" from="a-top" goal="a-bottom"/>
  <PutDown robot="robot" item="m1" at="a-bottom"/>
</Sequence></BehaviorTree></root>"#;

/// A mock at the store's start, arm stowed; its TCP the finger point (`with_tool`) or, as a
/// controller with no TCP offset set reports it, the flange.
fn placed_mock(world: &World, with_tool: bool) -> MockRobot {
    let mut m = MockRobot::new().with_mount(Isometry3::translation(
        ARM_MOUNT[0],
        ARM_MOUNT[1],
        ARM_MOUNT[2],
    ));
    if with_tool {
        m = m.with_tool(Isometry3::translation(0.0, 0.0, TOOL_LENGTH));
    }
    let s = world.locations["robot-start"].stand;
    m.set_base(BasePose {
        x: s[0],
        y: s[1],
        theta: s[2],
    });
    m.set_q(STOW);
    m
}

/// The mock itself, or (`tracked`) the item tracker over a mock that knows no items.
fn robot(world: &World, tracked: bool, faults: &[Fault]) -> Box<dyn WorldRobot> {
    let m = placed_mock(world, !tracked);
    if tracked {
        let mount = Isometry3::translation(ARM_MOUNT[0], ARM_MOUNT[1], ARM_MOUNT[2]);
        let tool = Isometry3::translation(0.0, 0.0, TOOL_LENGTH);
        Box::new(ItemTracker::new(m, mount, tool).with_faults(faults))
    } else {
        Box::new(m.with_faults(faults))
    }
}

/// Runs `MOVE_M1` on the scenario's store: the tree's status and the skills' context.
fn run(scenario: &str, tracked: bool, faults: &[Fault]) -> (Status, Shared) {
    let s = Scenario::load(scenario).unwrap();
    let robot = robot(&s.world, tracked, faults);
    let ctx: Shared = Rc::new(RefCell::new(StoreCtx::new(s.world.clone(), "robot", robot)));
    let mut f = Factory::with_builtins();
    register_store_nodes(&mut f, &ctx);
    f.register_xml("plan.xml", MOVE_M1).unwrap();
    ctx.borrow_mut().start_action();
    let mut tree = f
        .create_tree("plan", Blackboard::new(), Rc::new(ManualClock::default()))
        .unwrap();
    for _ in 0..100_000 {
        match tree.tick_once().unwrap() {
            Status::Running => ctx
                .borrow_mut()
                .robot()
                .wait(Duration::from_millis(10))
                .unwrap(),
            status => return (status, ctx),
        }
    }
    panic!("the plan did not end");
}

#[test]
fn the_same_skills_move_an_item_on_the_mock_and_with_tracked_items() {
    let (mock, mock_ctx) = run("scenarios/misplaced_item.yaml", false, &[]);
    let (tracked, tracked_ctx) = run("scenarios/misplaced_item.yaml", true, &[]);
    assert_eq!(
        (mock, tracked),
        (Status::Success, Status::Success),
        "{:?} {:?}",
        mock_ctx.borrow().failure,
        tracked_ctx.borrow().failure
    );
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
    let (status, ctx) = run("scenarios/misplaced_item.yaml", false, &slip);
    assert_eq!(status, Status::Failure);
    let d = ctx.borrow_mut().failure.take().unwrap();
    assert_eq!(d.kind, FailureKind::GraspSlip, "{}", d.detail);
    assert_eq!(ctx.borrow().item_location("m1").as_deref(), Some("a-top"));
    assert_eq!(ctx.borrow().pick_attempts["m1"], 1);
    let (status, _) = run("scenarios/misplaced_item.yaml", true, &slip);
    assert_eq!(status, Status::Success);
}

#[test]
fn a_blocked_cell_is_a_world_fault_both_backends_apply() {
    let blocked = [Fault::BlockedCell {
        cell: (3, 3),
        from_action: 1,
    }];
    for tracked in [false, true] {
        let (status, ctx) = run("scenarios/fault_blocked_aisle.yaml", tracked, &blocked);
        assert_eq!(status, Status::Failure, "tracked: {tracked}");
        let d = ctx.borrow_mut().failure.take().unwrap();
        assert_eq!(d.kind, FailureKind::AisleBlocked, "{}", d.detail);
        assert!(d.detail.contains("cell (3, 3)"), "{}", d.detail);
        assert!(
            ctx.borrow().known_map().occupied(3, 3),
            "the robot learnt the cell"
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
        let s = Scenario::load("scenarios/misplaced_item.yaml").unwrap();
        let mut c = StoreCtx::new(s.world.clone(), "robot", robot(&s.world, tracked, &taken));
        c.start_action();
        assert_eq!(c.item_location("m1").as_deref(), Some("a-top"));
        c.start_action();
        assert_eq!(c.item_location("m1"), None, "tracked: {tracked}");
        assert_eq!(c.item_location("j1").as_deref(), Some("a-top"));
    }
}
