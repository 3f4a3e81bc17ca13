//! End to end: the misplaced-item scenario runs on the in-process mock and meets `expect:`;
//! moving the misplaced item in the YAML changes what is detected and planned.

use shelfbot::pipeline;
use shelfbot::scenario::Scenario;
use std::path::Path;

const SCENARIO: &str = "scenarios/misplaced_item.yaml";

fn run_text(text: &str) -> pipeline::Report {
    let s = Scenario::from_str(text, Path::new(SCENARIO)).expect("scenario loads");
    pipeline::run(&s, &Default::default(), &mut |_| {}).expect("run completes")
}

#[test]
fn misplaced_item_scenario_succeeds() {
    let text = std::fs::read_to_string(SCENARIO).unwrap();
    let r = run_text(&text);
    assert!(r.success, "reason: {:?}", r.reason);
    assert_eq!(r.anomalies.len(), 1);
    assert_eq!(r.anomalies[0].item.as_deref(), Some("m1"));
    assert_eq!(r.anomalies[0].row, "a-top");
    assert!(r
        .plan
        .iter()
        .any(|s| s.starts_with("(pick-up") && s.contains("m1")));
    assert!(r.executed.iter().all(|a| a.status == "success"));
    assert_eq!(r.executed.len(), r.plan.len());
    for stage in ["perception", "knowledge", "planning", "execution"] {
        assert!(r.stages_ms.contains_key(stage), "{stage}");
    }
}

#[test]
fn moving_the_misplaced_item_changes_detection_and_plan() {
    let text = std::fs::read_to_string(SCENARIO).unwrap();
    // Swap: m1 goes back among the milk, and a juice carton (j5) is left in the milk row.
    let moved = text
        .replace(
            "[m2, m3, m4, ~, m5, m6, m7, ~]",
            "[m2, m3, m4, m1, m5, m6, m7, j5]",
        )
        .replace(
            "[j1, j2, j3, m1, j4, j5, j6, j7]",
            "[j1, j2, j3, ~, j4, ~, j6, j7]",
        )
        .replace("{ item: m1, at: a-bottom }", "{ item: j5, at: a-top }");
    let r = run_text(&moved);
    assert!(r.success, "reason: {:?}", r.reason);
    assert_eq!(r.anomalies.len(), 1);
    assert_eq!(r.anomalies[0].item.as_deref(), Some("j5"));
    assert_eq!(r.anomalies[0].row, "a-bottom");
    assert_eq!(r.anomalies[0].slot, 7);
    assert!(r
        .plan
        .iter()
        .any(|s| s.starts_with("(pick-up") && s.contains("j5")));
    assert!(!r.plan.iter().any(|s| s.contains("m1")));
}

#[test]
fn buffer_policy_takes_the_item_to_the_backroom() {
    let text = std::fs::read_to_string(SCENARIO).unwrap();
    let buffered = text
        .replace("policy: group-row", "policy: buffer")
        .replace("{ item: m1, at: a-bottom }", "{ item: m1, at: buffer }");
    let r = run_text(&buffered);
    assert!(r.success, "reason: {:?}", r.reason);
    assert!(r
        .plan
        .iter()
        .any(|s| s.starts_with("(put-down") && s.contains("buffer")));
}

#[test]
fn an_unmet_expectation_fails_the_run() {
    let text = std::fs::read_to_string(SCENARIO).unwrap();
    let wrong = text.replace("{ item: m1, at: a-bottom }", "{ item: m1, at: buffer }");
    let r = run_text(&wrong);
    assert!(!r.success);
    assert!(r.reason.unwrap().contains("m1"));
}
