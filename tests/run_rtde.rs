//! `shelfbot run --driver rtde://…` drives `shelfbot mock-ur` over the real RTDE protocol,
//! and recovers from faults of the RTDE link and of the controller.

use assert_cmd::cargo::CommandCargoExt;
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Runs the misplaced-item scenario against a mock-ur on `rtde` (dashboard rtde-5, scripts
/// rtde-3..rtde-1; away from the controller's defaults, which the drivers tests use) started
/// with `mock_args`; returns the report.
fn run_against_mock_ur(rtde: u16, mock_args: &[&str]) -> serde_json::Value {
    let mock = Command::cargo_bin("shelfbot")
        .unwrap()
        .args(["mock-ur", "--rtde-port", &rtde.to_string()])
        .args(["--dashboard-port", &(rtde - 5).to_string()])
        .args(["--script-port", &(rtde - 3).to_string()])
        .args(mock_args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let _mock = Kill(mock);
    let t0 = Instant::now();
    while TcpStream::connect(("127.0.0.1", rtde)).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "mock-ur did not start"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let dir = tempfile::tempdir().unwrap();
    let out = Command::cargo_bin("shelfbot")
        .unwrap()
        .args(["run", "scenarios/misplaced_item.yaml", "--driver"])
        .arg(format!("rtde://127.0.0.1:{rtde}"))
        .arg("--out")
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
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report["driver"], format!("rtde://127.0.0.1:{rtde}"));
    assert_eq!(report["success"], true);
    report
}

#[test]
fn misplaced_item_runs_against_mock_ur_over_rtde() {
    let report = run_against_mock_ur(41004, &[]);
    assert_eq!(report["executed"].as_array().unwrap().len(), 4);
    assert!(report["failures"].as_array().unwrap().is_empty());
    // the arm really moved on the controller: joint samples change over the run
    let trace = report["trace"].as_array().unwrap();
    assert!(trace.len() > 10);
    let q0 = &trace[0]["q"];
    assert!(trace.iter().any(|s| &s["q"] != q0));
}

fn failure_kinds(report: &serde_json::Value) -> Vec<String> {
    report["failures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["kind"].as_str().unwrap_or_default().to_string())
        .collect()
}

#[test]
fn a_dropped_rtde_connection_is_a_failure_a_reconnect_and_a_replan() {
    // mock-ur closes every connection 12 s after it starts (during execution)
    let report = run_against_mock_ur(43004, &["--fault-drop-after", "12"]);
    assert_eq!(failure_kinds(&report), ["connection-lost"]);
    assert_eq!(report["replans"].as_array().unwrap().len(), 1);
}

#[test]
fn a_protective_stop_on_the_controller_is_unlocked_and_replanned() {
    // mock-ur stops 12 s after start; the dashboard refuses the unlock for 5 s, as a real one
    let report = run_against_mock_ur(45004, &["--fault-protective-stop-after", "12"]);
    assert_eq!(failure_kinds(&report), ["protective-stop"]);
    assert_eq!(report["replans"].as_array().unwrap().len(), 1);
}
