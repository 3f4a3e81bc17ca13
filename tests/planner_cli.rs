//! `shelfbot check / plan / validate`: one test per exit code (0, 1, 10, 11) on the fixtures.

use assert_cmd::Command;

fn shelfbot() -> Command {
    Command::cargo_bin("shelfbot").unwrap()
}

#[test]
fn plan_exit_0_prints_ipc_plan_and_stats_and_validates() {
    let dir = tempfile::tempdir().unwrap();
    let plan_file = dir.path().join("plan.txt");
    let out = shelfbot()
        .args([
            "plan",
            "domains/retail.pddl",
            "domains/retail-example.pddl",
            "--plan-file",
        ])
        .arg(&plan_file)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(
        stdout.contains("(pick-up robot1 item3 shelf1-row1)"),
        "{stdout}"
    );
    assert!(stdout.contains("(general cost)"), "{stdout}");
    for key in [
        "expanded:",
        "generated:",
        "evaluated:",
        "plan length:",
        "translate time:",
        "search time:",
        "peak memory:",
    ] {
        assert!(stdout.contains(key), "missing {key} in {stdout}");
    }
    let v = shelfbot()
        .args([
            "validate",
            "domains/retail.pddl",
            "domains/retail-example.pddl",
        ])
        .arg(&plan_file)
        .output()
        .unwrap();
    assert_eq!(
        v.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&v.stdout)
    );
    assert!(String::from_utf8_lossy(&v.stdout).contains("plan valid"));
}

#[test]
fn plan_exit_10_when_unsolvable() {
    let out = shelfbot()
        .args([
            "plan",
            "domains/retail.pddl",
            "tests/fixtures/planner/retail-unsolvable.pddl",
            "--search",
            "astar",
            "--heuristic",
            "blind",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(10));
    assert!(String::from_utf8_lossy(&out.stdout).contains("unsolvable"));
}

#[test]
fn plan_exit_11_on_time_limit() {
    let out = shelfbot()
        .args([
            "plan",
            "domains/retail.pddl",
            "tests/fixtures/planner/retail-many.pddl",
            "--search",
            "astar",
            "--heuristic",
            "blind",
            "--timeout",
            "0",
        ])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(11),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
}

#[test]
fn exit_1_on_bad_input_with_location() {
    let out = shelfbot()
        .args([
            "plan",
            "domains/retail.pddl",
            "tests/fixtures/planner/bad-syntax.pddl",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("tests/fixtures/planner/bad-syntax.pddl:6:1:"),
        "{err}"
    );
    let out = shelfbot()
        .args([
            "check",
            "domains/retail.pddl",
            "tests/fixtures/planner/bad-syntax.pddl",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
}

#[test]
fn check_exit_0_on_retail() {
    let out = shelfbot()
        .args([
            "check",
            "domains/retail.pddl",
            "domains/retail-example.pddl",
        ])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("0 errors"));
}

#[test]
fn validate_reports_first_failing_step() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("bad.plan");
    std::fs::write(
        &plan,
        "(move robot1 start shelf1-row1)\n(put-down robot1 item3 shelf1-row1)\n",
    )
    .unwrap();
    let out = shelfbot()
        .args([
            "validate",
            "domains/retail.pddl",
            "domains/retail-example.pddl",
        ])
        .arg(&plan)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(
        s.contains("step 2") && s.contains("(holding robot1 item3)"),
        "{s}"
    );
}
