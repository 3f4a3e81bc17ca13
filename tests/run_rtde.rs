//! `shelfbot run --driver rtde://…` drives `shelfbot mock-ur` over the real RTDE protocol.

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

#[test]
fn misplaced_item_runs_against_mock_ur_over_rtde() {
    // ports away from the defaults and from the drivers tests
    let (rtde, dash, script) = (41004u16, 40999u16, 41001u16);
    let mock = Command::cargo_bin("shelfbot")
        .unwrap()
        .args(["mock-ur", "--rtde-port", &rtde.to_string()])
        .args(["--dashboard-port", &dash.to_string()])
        .args(["--script-port", &script.to_string()])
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
    assert_eq!(report["executed"].as_array().unwrap().len(), 4);
    // the arm really moved on the controller: joint samples change over the run
    let trace = report["trace"].as_array().unwrap();
    assert!(trace.len() > 10);
    let q0 = &trace[0]["q"];
    assert!(trace.iter().any(|s| &s["q"] != q0));
}
