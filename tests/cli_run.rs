//! The `shelfbot run` and `shelfbot kb` commands: exit codes, report.json, emitted problem.

mod common;
use common::shelfbot;

#[test]
fn run_writes_a_report_and_exits_zero() {
    let dir = tempfile::tempdir().unwrap();
    let out = shelfbot()
        .args(["run", "scenarios/misplaced_item.yaml", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("anomaly: m1"), "{stdout}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    for key in ["anomalies", "plan", "executed", "success", "stages_ms"] {
        assert!(report.get(key).is_some(), "missing {key}");
    }
    assert_eq!(report["success"], serde_json::Value::Bool(true));
    assert_eq!(report["perception"]["detector"], "classical");
}

/// `--detector` is checked before the run starts: an unknown name, and (in a build without the
/// `onnx` feature) `onnx`, exit 1 with the reason, and no report is written.
#[test]
fn run_and_kb_reject_a_detector_they_cannot_use() {
    let dir = tempfile::tempdir().unwrap();
    let mut cases = vec![(
        "yolo",
        "unknown detector `yolo` (classical, onnx, centernet)",
    )];
    if !cfg!(feature = "onnx") {
        cases.push(("onnx", "--features onnx"));
    }
    for (name, says) in cases {
        for cmd in ["run", "kb"] {
            let out = shelfbot()
                .args([cmd, "scenarios/misplaced_item.yaml", "--detector", name])
                .args(if cmd == "run" { vec!["--out"] } else { vec![] })
                .args(if cmd == "run" {
                    vec![dir.path().as_os_str()]
                } else {
                    vec![]
                })
                .output()
                .unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(
                out.status.code(),
                Some(1),
                "{cmd} --detector {name}: {stderr}"
            );
            assert!(stderr.contains(says), "{cmd} --detector {name}: {stderr}");
        }
        assert!(!dir.path().join("report.json").exists());
    }
}

#[test]
fn run_exits_one_with_the_reason_when_expect_fails() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("scenarios/misplaced_item.yaml")
        .unwrap()
        .replace("{ item: j1, at: a-top }", "{ item: j1, at: a-bottom }");
    let path = dir.path().join("bad.yaml");
    std::fs::write(&path, text).unwrap();
    let out = shelfbot()
        .arg("run")
        .arg(&path)
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("j1 is at a-top but should be at a-bottom"),
        "{stdout}"
    );
}

#[test]
fn run_reports_a_bad_scenario_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("scenarios/misplaced_item.yaml")
        .unwrap()
        .replace("seed: 7", "seed: 7\nspeed: 3");
    let line = text.lines().position(|l| l == "speed: 3").unwrap() + 1;
    let path = dir.path().join("bad.yaml");
    std::fs::write(&path, text).unwrap();
    let out = shelfbot().arg("run").arg(&path).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&format!("bad.yaml:{line}:1")), "{stderr}");
    assert!(stderr.contains("unknown field `speed`"), "{stderr}");
}

#[test]
fn kb_emits_a_problem_the_parser_accepts() {
    let out = shelfbot()
        .args(["kb", "scenarios/misplaced_item.yaml", "--emit-problem"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let text = String::from_utf8(out.stdout).unwrap();
    let p = shelfbot::planner::parse_problem(&text, "emitted.pddl").unwrap();
    assert!(text.contains("(item-at m1 a-top)"), "{text}");
    assert!(
        text.contains("(item-at m1 a-bottom)"),
        "goal missing: {text}"
    );
    assert!(!p.objects.is_empty());
}
