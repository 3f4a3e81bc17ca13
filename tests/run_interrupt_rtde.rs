//! Issue 16 over the real protocol: `shelfbot run --driver rtde://…` against `shelfbot
//! mock-ur`, watched from a second RTDE client. SIGINT stops the arm (every |qd| < 0.01
//! rad/s) within 1.5 s, the run exits 130 with a report of what it did; after SIGKILL the
//! controller's watchdog stops the arm, the journal holds every finished action, and
//! `--resume` completes the scenario.

use assert_cmd::cargo::CommandCargoExt;
use shelfbot::drivers::native::{RtdeConfig, RtdeReceive};
use std::io::BufRead;
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const SCENARIO: &str = "scenarios/misplaced_item.yaml";

struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// mock-ur on `rtde` (dashboard rtde-5, scripts rtde-3..rtde-1; ports no other test uses).
fn mock_ur(rtde: u16) -> Kill {
    let mock = Command::cargo_bin("shelfbot")
        .unwrap()
        .args(["mock-ur", "--rtde-port", &rtde.to_string()])
        .args(["--dashboard-port", &(rtde - 5).to_string()])
        .args(["--script-port", &(rtde - 3).to_string()])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while TcpStream::connect(("127.0.0.1", rtde)).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "mock-ur did not start"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    Kill(mock)
}

/// `shelfbot run` against it; its stdout lines are collected as they come.
fn start_run(rtde: u16, out: &std::path::Path, resume: bool) -> (Kill, Arc<Mutex<Vec<String>>>) {
    let mut cmd = Command::cargo_bin("shelfbot").unwrap();
    cmd.args(["run", SCENARIO, "--driver"])
        .arg(format!("rtde://127.0.0.1:{rtde}"))
        .arg("--out")
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::null());
    if resume {
        cmd.arg("--resume");
    }
    let mut child = cmd.spawn().unwrap();
    let lines = Arc::new(Mutex::new(Vec::new()));
    let stdout = child.stdout.take().unwrap();
    let sink = lines.clone();
    std::thread::spawn(move || {
        for l in std::io::BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
        {
            sink.lock().unwrap().push(l);
        }
    });
    (Kill(child), lines)
}

/// Actions the run printed as finished successfully.
fn printed_successes(lines: &Mutex<Vec<String>>) -> Vec<String> {
    lines
        .lock()
        .unwrap()
        .iter()
        .filter_map(|l| {
            let rest = l.trim_start().strip_prefix('[')?;
            let (_, rest) = rest.split_once("] ")?;
            let (action, _) = rest.split_once(" success (")?;
            Some(action.to_string())
        })
        .collect()
}

struct Watch {
    rt: tokio::runtime::Runtime,
    recv: RtdeReceive,
}

impl Watch {
    fn new(rtde: u16) -> Self {
        let rt = tokio::runtime::Runtime::new().unwrap();
        let mut cfg = RtdeConfig::new("127.0.0.1");
        cfg.rtde_port = rtde;
        let recv = rt
            .block_on(RtdeReceive::connect(&cfg, &["timestamp", "actual_qd"]))
            .unwrap();
        Watch { rt, recv }
    }
    fn max_qd(&self) -> f64 {
        let _guard = self.rt.enter();
        self.recv
            .latest()
            .vec6("actual_qd")
            .map_or(0.0, |q| q.iter().fold(0.0, |m, v| v.abs().max(m)))
    }
    /// Waits until `ok` holds (polling every 2 ms) and returns how long it took.
    fn until(&self, limit: Duration, mut ok: impl FnMut(f64) -> bool) -> Option<Duration> {
        let t0 = Instant::now();
        while t0.elapsed() < limit {
            if ok(self.max_qd()) {
                return Some(t0.elapsed());
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        None
    }
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig}");
}

fn wait_exit(child: &mut Child, limit: Duration) -> Option<std::process::ExitStatus> {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if let Some(s) = child.try_wait().unwrap() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

fn journal_action_ends(out: &std::path::Path) -> Vec<(String, String)> {
    let j = shelfbot::pipeline::journal::read(&out.join("journal.jsonl")).unwrap();
    assert_eq!(j.bad, None, "the journal is complete up to its last line");
    j.entries
        .into_iter()
        .filter_map(|(_, e)| match e {
            shelfbot::pipeline::journal::Entry::ActionEnd { record } => {
                Some((record.action, record.status))
            }
            _ => None,
        })
        .collect()
}

#[test]
fn sigint_stops_the_arm_within_1_5_s_and_the_report_has_what_was_done() {
    let rtde = 47004;
    let _mock = mock_ur(rtde);
    let dir = tempfile::tempdir().unwrap();
    let (mut run, lines) = start_run(rtde, dir.path(), false);
    let watch = Watch::new(rtde);
    // the arm moves (the pick-up's approach, after the first drive)
    let t0 = Instant::now();
    while printed_successes(&lines).is_empty() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "{:?}",
            lines.lock().unwrap()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    watch
        .until(Duration::from_secs(60), |qd| qd > 0.2)
        .expect("the arm never moved");
    signal(&run.0, "-INT");
    let stop = watch
        .until(Duration::from_secs(5), |qd| qd < 0.01)
        .expect("the arm did not stop");
    eprintln!("SIGINT to standstill: {stop:?}");
    assert!(
        stop <= Duration::from_millis(1500),
        "stopped after {stop:?}"
    );
    // it stays still
    assert_eq!(
        watch.until(Duration::from_millis(500), |qd| qd >= 0.01),
        None
    );
    let status = wait_exit(&mut run.0, Duration::from_secs(15)).expect("exit within 15 s");
    assert_eq!(status.code(), Some(130), "{:?}", lines.lock().unwrap());
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report["success"], false);
    assert_eq!(report["interrupted"], "SIGINT");
    let executed = report["executed"].as_array().unwrap();
    let last = executed.last().unwrap();
    assert_eq!(last["status"], "interrupted");
    let done: Vec<String> = executed
        .iter()
        .filter(|a| a["status"] == "success")
        .map(|a| a["action"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(done, printed_successes(&lines));
    assert!(!done.is_empty());
}

#[test]
fn after_sigkill_the_watchdog_stops_the_arm_and_resume_completes_the_scenario() {
    let rtde = 49004;
    let _mock = mock_ur(rtde);
    let dir = tempfile::tempdir().unwrap();
    let (mut run, lines) = start_run(rtde, dir.path(), false);
    let watch = Watch::new(rtde);
    let t0 = Instant::now();
    // kill while the arm moves, after the first two actions (drive, pick-up) finished
    while printed_successes(&lines).len() < 2 {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "{:?}",
            lines.lock().unwrap()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    watch
        .until(Duration::from_secs(30), |qd| qd > 0.2)
        .expect("the arm never moved again");
    let finished = printed_successes(&lines);
    signal(&run.0, "-KILL");
    let stop = watch
        .until(Duration::from_secs(5), |qd| qd < 0.01)
        .expect("the arm did not stop");
    eprintln!("SIGKILL to standstill (watchdog): {stop:?}");
    assert!(
        stop <= Duration::from_millis(1500),
        "stopped after {stop:?}"
    );
    let status = wait_exit(&mut run.0, Duration::from_secs(5)).unwrap();
    assert_eq!(status.code(), None, "killed by the signal");
    let ends = journal_action_ends(dir.path());
    for a in &finished {
        assert!(
            ends.iter().any(|(x, s)| x == a && s == "success"),
            "{a} finished but is not in the journal: {ends:?}"
        );
    }
    // resume against the same controller
    let (mut resumed, lines) = start_run(rtde, dir.path(), true);
    let status = wait_exit(&mut resumed.0, Duration::from_secs(120)).expect("resume ends");
    assert_eq!(status.code(), Some(0), "{:?}", lines.lock().unwrap());
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report["success"], true);
    assert!(report["expect"]
        .as_array()
        .unwrap()
        .iter()
        .all(|e| e["ok"] == true));
    assert_eq!(report["resumed"]["after_actions"], ends.len());
    let executed = report["executed"].as_array().unwrap();
    assert!(executed.len() > ends.len());
    for (k, (a, _)) in ends.iter().enumerate() {
        assert_eq!(executed[k]["action"], a.as_str());
    }
}
