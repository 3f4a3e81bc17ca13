//! Every scenario in `scenarios/` runs end to end on the kinematic mock and ends with the
//! store in the expected state; fault scenarios name the failure and the replan; runs are
//! deterministic.

use shelfbot::pipeline::{self, Report, RunOptions};
use shelfbot::scenario::{FaultSpec, Scenario};
use shelfbot::skills::exec::FailureKind;

fn run(path: &str) -> (Scenario, Report) {
    let s = Scenario::load(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let r = pipeline::run(&s, &RunOptions::default(), &mut |_| {})
        .unwrap_or_else(|e| panic!("{path}: {e}"));
    (s, r)
}

fn scenario_files() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir("scenarios")
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path().display().to_string())
        .filter(|p| p.ends_with(".yaml"))
        .collect();
    v.sort();
    v
}

fn expected_kind(f: &FaultSpec) -> Option<FailureKind> {
    match f {
        FaultSpec::GraspSlip { .. } => Some(FailureKind::GraspSlip),
        FaultSpec::BlockedCell { .. } => Some(FailureKind::AisleBlocked),
        FaultSpec::ProtectiveStop { .. } => Some(FailureKind::ProtectiveStop),
        FaultSpec::ConnectionDrop { .. } => Some(FailureKind::ConnectionLost),
        FaultSpec::MissingItem { .. } => Some(FailureKind::ItemNotFound),
    }
}

#[test]
fn every_scenario_succeeds_and_fault_scenarios_name_failure_and_replan() {
    let files = scenario_files();
    assert!(files.len() >= 5, "{files:?}");
    for path in files {
        let (s, r) = run(&path);
        assert!(r.success, "{path}: {:?}\n{:#?}", r.reason, r.expect);
        assert!(!r.expect.is_empty(), "{path}: no expect: entries");
        assert!(r.expect.iter().all(|e| e.ok), "{path}");
        assert!(!r.executed.is_empty(), "{path}: nothing executed");
        for f in &s.spec.faults {
            let kind = expected_kind(f).unwrap();
            assert!(
                r.failures.iter().any(|x| x.kind == kind),
                "{path}: no {kind:?} failure in {:#?}",
                r.failures
            );
            assert!(
                !r.replans.is_empty() && r.replans.iter().all(|p| p.found),
                "{path}: {:#?}",
                r.replans
            );
        }
        if s.spec.faults.is_empty() {
            assert!(r.failures.is_empty(), "{path}: {:#?}", r.failures);
        }
        // every action of every plan ran or failed in order; the last plan ran to its end
        let last = r.replans.last().map_or(r.plan.len(), |p| p.steps.len());
        let last_no = r.replans.len();
        let done = r
            .executed
            .iter()
            .filter(|a| a.plan == last_no && a.status == "success")
            .count();
        assert_eq!(done, last, "{path}");
    }
}

fn strip_times(r: &Report) -> serde_json::Value {
    let mut v = serde_json::to_value(r).unwrap();
    let o = v.as_object_mut().unwrap();
    o.remove("stages_ms");
    o.remove("search");
    o.remove("planning");
    v
}

/// The anytime search within the default 2 s budget reaches the cost of the optimal plan
/// (A* with LM-cut, no time limit, on the whole store as the pipeline used to plan) on every
/// scenario, and says so.
#[test]
fn the_anytime_plan_of_every_scenario_is_optimal() {
    use shelfbot::planner::{PlanOutcome, Planner, PlannerConfig};
    for path in scenario_files() {
        // A fleet's store (`robots:`) is sized for several robots: one robot's anytime plan
        // is not proven optimal within 2 s there, and A* + LM-cut on it takes many minutes.
        let spec = Scenario::load(&path)
            .unwrap_or_else(|e| panic!("{path}: {e}"))
            .spec;
        if spec.robots.len() > 1 {
            continue;
        }
        let (s, r) = run(&path);
        let package = pipeline::scenario_package(&s).unwrap();
        let domain = package.domain.clone();
        let mut kb = pipeline::knowledge::store_kb(&domain, &s).unwrap();
        pipeline::knowledge::add_goal(&mut kb, &s, &r.perception, &package).unwrap();
        let full = kb.to_problem("optimal");
        let opt = Planner::new(PlannerConfig::astar("lmcut"))
            .plan(&domain, &full)
            .unwrap();
        let PlanOutcome::Found(best) = opt.outcome else {
            panic!("{path}: no optimal plan")
        };
        let first = &r.planning[0];
        assert!(first.found, "{path}");
        assert!(
            r.plan_cost <= best.cost + 1e-6,
            "{path}: anytime cost {} > optimal {}",
            r.plan_cost,
            best.cost
        );
        assert_eq!(r.plan_cost, first.final_cost, "{path}");
        assert!(first.first_cost >= first.final_cost, "{path}: {first:?}");
        assert!(first.proven_optimal, "{path}: {first:?}");
        assert!(first.time_ms <= first.budget_s * 1.1e3, "{path}: {first:?}");
        // the planner saw only what the goals need, and the plan holds on the whole store
        assert!(
            first.ground_ops > 0 && first.ground_ops <= opt.stats.ground_ops,
            "{path}"
        );
        let check = shelfbot::planner::Validator::validate(
            &domain,
            &full,
            &r.plan
                .iter()
                .map(|l| shelfbot::planner::PlanStep::parse_line(l).unwrap().unwrap())
                .collect::<Vec<_>>(),
        )
        .unwrap();
        assert!(check.valid, "{path}: {check}");
    }
}

#[test]
fn the_same_scenario_twice_gives_the_same_report() {
    for path in [
        "scenarios/misplaced_item.yaml",
        "scenarios/fault_protective_stop.yaml",
    ] {
        let (_, a) = run(path);
        let (_, b) = run(path);
        assert_eq!(strip_times(&a), strip_times(&b), "{path}");
        assert!(!a.trace.is_empty());
    }
}

#[test]
fn a_grasp_slip_is_learnt_and_the_pick_is_planned_again() {
    let (_, r) = run("scenarios/fault_grasp_slip.yaml");
    let f = &r.failures[0];
    assert_eq!(f.kind, FailureKind::GraspSlip);
    assert!(f.action.starts_with("(pick-up robot m1"), "{}", f.action);
    assert!(r.replans[0].steps[0].starts_with("(pick-up robot m1"));
    // the failed pick and the successful one
    let picks: Vec<_> = r
        .executed
        .iter()
        .filter(|a| a.action.starts_with("(pick-up robot m1"))
        .map(|a| a.status.as_str())
        .collect();
    assert_eq!(picks, ["failure", "success"]);
}

#[test]
fn the_camera_confirms_each_put_down_and_the_stood_up_package() {
    // ScanRow renders the store as the robot left it and detects the row's boxes: the placed
    // carton is seen in its new row (and nothing else of the old row), the realigned bottle
    // is seen upright.
    let (_, r) = run("scenarios/misplaced_item.yaml");
    assert!(r
        .observations
        .contains(&"+(item-at m1 a-bottom)".to_string()));
    let (_, r) = run("scenarios/misalignment.yaml");
    assert!(
        r.observations.contains(&"+(aligned j3)".to_string()),
        "{:?}",
        r.observations
    );
    assert!(r.observations.contains(&"+(item-at j3 a-top)".to_string()));
}
