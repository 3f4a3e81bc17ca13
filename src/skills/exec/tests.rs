use super::library::ScriptedFault;
use super::*;
use crate::planner::{parse_domain, parse_problem};

fn setup() -> (Domain, Problem, Plan) {
    let domain = parse_domain(TEST_DOMAIN, "d.pddl").unwrap();
    let kb = parse_problem(TEST_PROBLEM, "p.pddl").unwrap();
    let plan = Plan {
        steps: vec![
            PlanStep::new("move", &["r", "start", "row-b"]),
            PlanStep::new("pick-up", &["r", "m1", "row-b"]),
            PlanStep::new("move", &["r", "row-b", "row-a"]),
            PlanStep::new("put-down", &["r", "m1", "row-a"]),
        ],
        cost: 4.0,
        unit_cost: true,
    };
    (domain, kb, plan)
}

fn fact(p: &str, a: &[&str]) -> GroundFact {
    (p.to_string(), a.iter().map(|s| s.to_string()).collect())
}

/// Scripted skills whose first attempt at `action` fails with `kind`, the knowledge learning
/// `observation`.
fn failing_once(action: &str, kind: FailureKind, observation: Observation) -> ScriptedSkills {
    let mut s = ScriptedSkills::default();
    s.faults = vec![ScriptedFault {
        action: action.into(),
        attempt: 1,
        kind,
        observation,
    }];
    s
}

#[test]
fn plan_runs_and_effects_reach_the_knowledge() {
    let (d, mut kb, plan) = setup();
    let mut skills = ScriptedSkills::default();
    let r = execute(&d, &mut kb, &plan, &mut skills, &ExecConfig::default()).unwrap();
    assert!(r.success, "{:?}", r.reason);
    assert!(r.failures.is_empty() && r.replans.is_empty());
    assert!(r
        .actions
        .iter()
        .all(|a| a.status == "success" && a.ticks == 2 || a.ticks == 3));
    assert!(r.final_facts.contains(&"(item-at m1 row-a)".to_string()));
    assert!(r.final_facts.contains(&"(hand-empty r)".to_string()));
    // the KB itself was updated
    assert!(kb.init.iter().any(
        |e| matches!(e, InitEntry::Atom(a) if same(a, "robot-at", &["r".into(), "row-a".into()]))
    ));
}

#[test]
fn grasp_slip_is_reported_and_replanned() {
    let (d, mut kb, plan) = setup();
    let mut skills = failing_once(
        "(pick-up r m1 row-b)",
        FailureKind::GraspSlip,
        Observation::default(),
    );
    let r = execute(&d, &mut kb, &plan, &mut skills, &ExecConfig::default()).unwrap();
    assert!(r.success, "{:?}", r.reason);
    assert_eq!(r.failures.len(), 1);
    assert_eq!(r.failures[0].kind, FailureKind::GraspSlip);
    assert_eq!(r.failures[0].action, "(pick-up r m1 row-b)");
    assert!(
        r.failures[0].detail.contains("pick"),
        "{}",
        r.failures[0].detail
    );
    assert_eq!(r.replans.len(), 1);
    assert_eq!(r.replans[0].steps[0], "(pick-up r m1 row-b)");
    assert_eq!(skills.recovered, [FailureKind::GraspSlip]);
    let failed: Vec<_> = r.actions.iter().filter(|a| a.status == "failure").collect();
    assert_eq!(failed.len(), 1);
    assert_eq!(failed[0].plan, 0);
}

#[test]
fn item_not_where_the_kb_says_updates_the_kb_and_replans() {
    let (d, mut kb, plan) = setup();
    let mut skills = failing_once(
        "(pick-up r m1 row-b)",
        FailureKind::ItemNotFound,
        Observation {
            remove: vec![fact("item-at", &["m1", "row-b"])],
            add: vec![fact("item-at", &["m1", "buffer"])],
        },
    );
    let r = execute(&d, &mut kb, &plan, &mut skills, &ExecConfig::default()).unwrap();
    assert!(r.success, "{:?}", r.reason);
    assert_eq!(
        r.failures[0].learnt,
        ["-(item-at m1 row-b)", "+(item-at m1 buffer)"]
    );
    // the new plan starts where the robot stands, fetches m1 from the buffer and ends with
    // the put-down (the satisficing planner need not take the shortest route)
    let steps = &r.replans[0].steps;
    assert!(steps[0].starts_with("(move r row-b "), "{steps:?}");
    let pick = steps.iter().position(|s| s == "(pick-up r m1 buffer)");
    assert!(pick.is_some(), "{steps:?}");
    assert!(
        steps[..pick.unwrap()]
            .iter()
            .all(|s| s.starts_with("(move ")),
        "{steps:?}"
    );
    assert_eq!(
        steps.last().map(String::as_str),
        Some("(put-down r m1 row-a)")
    );
    assert!(!steps
        .iter()
        .any(|s| s.contains("row-b)") && s.starts_with("(pick-up")));
}

#[test]
fn scan_row_after_put_down_triggers_a_replan_when_the_row_is_wrong() {
    let (d, mut kb, plan) = setup();
    let mut skills = ScriptedSkills::default();
    // The confirming scan of row-a finds m2 gone (it is at row-b).
    skills.scans.insert(
        "row-a".into(),
        Observation {
            remove: vec![fact("item-at", &["m2", "row-a"])],
            add: vec![fact("item-at", &["m2", "row-b"])],
        },
    );
    let r = execute(&d, &mut kb, &plan, &mut skills, &ExecConfig::default()).unwrap();
    assert!(r.success, "{:?}", r.reason);
    assert_eq!(
        r.observations,
        ["-(item-at m2 row-a)", "+(item-at m2 row-b)"]
    );
    assert_eq!(r.failures.len(), 1);
    assert_eq!(r.failures[0].action, "(put-down r m1 row-a)");
    assert_eq!(r.replans.len(), 1);
    assert!(r.replans[0]
        .steps
        .contains(&"(pick-up r m2 row-b)".to_string()));
    assert!(r.final_facts.contains(&"(item-at m2 row-a)".to_string()));
}

#[test]
fn replanning_stops_at_the_configured_count() {
    let (d, mut kb, plan) = setup();
    let faults = (1..=5)
        .map(|n| ScriptedFault {
            action: "(pick-up r m1 row-b)".into(),
            attempt: n,
            kind: FailureKind::ProtectiveStop,
            observation: Observation::default(),
        })
        .collect();
    let mut skills = {
        let mut s = ScriptedSkills::default();
        s.faults = faults;
        s
    };
    let cfg = ExecConfig {
        max_replans: 2,
        ..Default::default()
    };
    let r = execute(&d, &mut kb, &plan, &mut skills, &cfg).unwrap();
    assert!(!r.success);
    assert_eq!(r.failures.len(), 3);
    assert_eq!(r.replans.len(), 2);
    assert!(r
        .reason
        .as_deref()
        .unwrap()
        .contains("gave up after 2 replans"));
}

#[test]
fn an_unrecoverable_robot_ends_the_run() {
    let (d, mut kb, plan) = setup();
    let mut skills = failing_once(
        "(move r start row-b)",
        FailureKind::ConnectionLost,
        Observation::default(),
    );
    skills.unrecoverable = vec![FailureKind::ConnectionLost];
    let r = execute(&d, &mut kb, &plan, &mut skills, &ExecConfig::default()).unwrap();
    assert!(!r.success);
    assert!(r.replans.is_empty());
    assert!(r.reason.unwrap().contains("could not recover"));
}

#[test]
fn a_precondition_the_kb_refutes_is_a_failure_before_anything_runs() {
    let (d, mut kb, mut plan) = setup();
    plan.steps
        .insert(0, PlanStep::new("pick-up", &["r", "m1", "row-b"]));
    let mut skills = ScriptedSkills::default();
    let r = execute(&d, &mut kb, &plan, &mut skills, &ExecConfig::default()).unwrap();
    assert!(r.success, "{:?}", r.reason);
    assert_eq!(r.failures[0].kind, FailureKind::Precondition);
    assert_eq!(r.actions[0].ticks, 0);
}

#[test]
fn same_run_twice_gives_the_same_report() {
    let run = || {
        let (d, mut kb, plan) = setup();
        let mut skills = failing_once(
            "(pick-up r m1 row-b)",
            FailureKind::GraspSlip,
            Observation::default(),
        );
        let r = execute(&d, &mut kb, &plan, &mut skills, &ExecConfig::default()).unwrap();
        serde_json::to_string(&r).unwrap()
    };
    assert_eq!(run(), run());
}

/// Scripted skills with an interrupt raised at the `after`-th action's first tick (`mid:
/// true`) or once the `after`-th action has had its time (`mid: false`: before the next one).
struct Stopping {
    inner: ScriptedSkills,
    after: usize,
    mid: bool,
    trees: usize,
    advances: usize,
    stood_still: usize,
}

impl SkillSet for Stopping {
    fn tree(&mut self, step: &PlanStep) -> Result<Tree, ExecError> {
        self.trees += 1;
        self.advances = 0;
        self.inner.tree(step)
    }
    fn advance(&mut self) -> Result<(), String> {
        self.advances += 1;
        self.inner.advance()
    }
    fn diagnose(&mut self, step: &PlanStep, outcome: Outcome<'_>) -> Diagnosis {
        self.inner.diagnose(step, outcome)
    }
    fn recover(&mut self, kind: FailureKind) -> Result<bool, ExecError> {
        self.inner.recover(kind)
    }
    fn interrupted(&mut self) -> Option<String> {
        let now = if self.mid {
            self.trees >= self.after
        } else {
            self.trees >= self.after && self.advances >= 1
        };
        now.then(|| "SIGINT".to_string())
    }
    fn stand_still(&mut self) -> Result<(), String> {
        self.stood_still += 1;
        Ok(())
    }
}

#[test]
fn an_interrupt_mid_action_halts_it_without_its_effects_and_ends_the_run() {
    let (d, mut kb, plan) = setup();
    let mut skills = Stopping {
        inner: ScriptedSkills::default(),
        after: 3,
        mid: true,
        trees: 0,
        advances: 0,
        stood_still: 0,
    };
    let r = execute(&d, &mut kb, &plan, &mut skills, &ExecConfig::default()).unwrap();
    assert!(!r.success);
    assert_eq!(r.interrupted.as_deref(), Some("SIGINT"));
    assert_eq!(r.reason.as_deref(), Some("interrupted by SIGINT"));
    let status: Vec<&str> = r.actions.iter().map(|a| a.status.as_str()).collect();
    assert_eq!(status, ["success", "success", "interrupted"]);
    assert_eq!(r.actions[2].detail, "interrupted by SIGINT");
    assert_eq!(
        skills.stood_still, 1,
        "the robot is brought to a standstill once"
    );
    // the interrupted move's effects are not applied: the robot is still at row-b, holding
    assert!(r.final_facts.contains(&"(robot-at r row-b)".to_string()));
    assert!(r.final_facts.contains(&"(holding r m1)".to_string()));
    assert!(r.failures.is_empty() && r.replans.is_empty());
}

#[test]
fn an_interrupt_between_actions_starts_no_further_action() {
    let (d, mut kb, plan) = setup();
    let mut skills = Stopping {
        inner: ScriptedSkills::default(),
        after: 1,
        mid: false,
        trees: 0,
        advances: 0,
        stood_still: 0,
    };
    let r = execute(&d, &mut kb, &plan, &mut skills, &ExecConfig::default()).unwrap();
    assert_eq!(r.interrupted.as_deref(), Some("SIGINT"));
    assert_eq!(r.actions.len(), 1, "{:?}", r.actions);
    assert_eq!(r.actions[0].status, "success");
    assert_eq!(skills.stood_still, 0);
}
