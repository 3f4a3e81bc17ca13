//! `shelfbot run --driver rtde://…` drives `shelfbot mock-ur` over the real RTDE protocol,
//! and recovers from faults of the RTDE link and of the controller. Interrupted runs (issue
//! 16), watched from a second RTDE client: SIGINT stops the arm (every |qd| < 0.01 rad/s)
//! within 1.5 s and the run exits 130 with a report of what it did; after SIGKILL the
//! controller's watchdog stops the arm, the journal holds every finished action, and
//! `--resume` completes the scenario.

mod common;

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

/// Starts mock-ur on `rtde` (dashboard rtde-5, scripts rtde-3..rtde-1; away from the
/// controller's defaults, which the drivers tests use) with `mock_args`, and waits until it
/// listens.
fn start_mock_ur(rtde: u16, mock_args: &[&str]) -> Kill {
    let mock = common::shelfbot_process()
        .args(["mock-ur", "--rtde-port", &rtde.to_string()])
        .args(["--dashboard-port", &(rtde - 5).to_string()])
        .args(["--script-port", &(rtde - 3).to_string()])
        .args(mock_args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mock = Kill(mock);
    let t0 = Instant::now();
    while TcpStream::connect(("127.0.0.1", rtde)).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "mock-ur did not start"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    mock
}

/// Runs the misplaced-item scenario against a mock-ur on `rtde` started with `mock_args`;
/// returns the report.
fn run_against_mock_ur(rtde: u16, mock_args: &[&str]) -> serde_json::Value {
    let _mock = start_mock_ur(rtde, mock_args);
    let dir = tempfile::tempdir().unwrap();
    let out = common::shelfbot_process()
        .args(["run", SCENARIO, "--driver"])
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
    let report = read_report(dir.path());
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

/// `shelfbot run` against it; its stdout lines are collected as they come, and its stderr
/// lines, marked `stderr: `.
fn start_run(rtde: u16, out: &std::path::Path, resume: bool) -> (Kill, Arc<Mutex<Vec<String>>>) {
    let mut cmd = common::shelfbot_process();
    cmd.args(["run", SCENARIO, "--driver"])
        .arg(format!("rtde://127.0.0.1:{rtde}"))
        .arg("--out")
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if resume {
        cmd.arg("--resume");
    }
    let mut child = cmd.spawn().unwrap();
    let lines = Arc::new(Mutex::new(Vec::new()));
    let collect = |pipe: Box<dyn std::io::Read + Send>, mark: &'static str| {
        let sink = lines.clone();
        std::thread::spawn(move || {
            for l in std::io::BufReader::new(pipe).lines().map_while(Result::ok) {
                sink.lock().unwrap().push(format!("{mark}{l}"));
            }
        });
    };
    collect(Box::new(child.stdout.take().unwrap()), "");
    collect(Box::new(child.stderr.take().unwrap()), "stderr: ");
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

/// Waits (at most a minute) until the run has printed `n` finished actions.
fn wait_successes(lines: &Mutex<Vec<String>>, n: usize) -> Vec<String> {
    let t0 = Instant::now();
    loop {
        let done = printed_successes(lines);
        if done.len() >= n {
            return done;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "{:?}",
            lines.lock().unwrap()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn read_report(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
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
    let _mock = start_mock_ur(rtde, &[]);
    let dir = tempfile::tempdir().unwrap();
    let (mut run, lines) = start_run(rtde, dir.path(), false);
    let watch = Watch::new(rtde);
    // the arm moves (the pick-up's approach, after the first drive)
    wait_successes(&lines, 1);
    watch
        .until(Duration::from_secs(60), |qd| qd > 0.2)
        .expect("the arm never moved");
    signal(&run.0, "-INT");
    let t_sig = Instant::now();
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
    eprintln!("SIGINT to exit (report written): {:?}", t_sig.elapsed());
    assert_eq!(status.code(), Some(130), "{:?}", lines.lock().unwrap());
    let report = read_report(dir.path());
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
    let _mock = start_mock_ur(rtde, &[]);
    let dir = tempfile::tempdir().unwrap();
    let (mut run, lines) = start_run(rtde, dir.path(), false);
    let watch = Watch::new(rtde);
    // kill while the arm moves, after the first two actions (drive, pick-up) finished
    wait_successes(&lines, 2);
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
    let report = read_report(dir.path());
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

#[test]
fn a_second_sigint_sends_a_stop_and_exits_at_once() {
    let rtde = 51004;
    let _mock = start_mock_ur(rtde, &[]);
    let dir = tempfile::tempdir().unwrap();
    let (mut run, lines) = start_run(rtde, dir.path(), false);
    let watch = Watch::new(rtde);
    wait_successes(&lines, 1);
    watch
        .until(Duration::from_secs(30), |qd| qd > 0.2)
        .expect("the arm never moved");
    signal(&run.0, "-INT");
    // the first is taken (the run is stopping the robot), then the second
    let t0 = Instant::now();
    while !lines
        .lock()
        .unwrap()
        .iter()
        .any(|l| l.starts_with("stderr: SIGINT: stopping"))
    {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "{:?}",
            lines.lock().unwrap()
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    signal(&run.0, "-INT");
    let t1 = Instant::now();
    let status = wait_exit(&mut run.0, Duration::from_secs(2)).expect("exits at once");
    eprintln!("second SIGINT to exit: {:?}", t1.elapsed());
    assert_eq!(status.code(), Some(130));
    let stop = watch
        .until(Duration::from_secs(5), |qd| qd < 0.01)
        .expect("the arm did not stop");
    assert!(
        t0.elapsed() <= Duration::from_millis(1500),
        "stopped after {stop:?}"
    );
    let all = lines.lock().unwrap().join("\n");
    // either the stop command went out, or the first signal's report was already written
    assert!(
        all.contains("stop sent to the controller") || all.contains("INTERRUPTED by SIGINT"),
        "{all}"
    );
}
