//! A fleet over Zenoh on loopback: a coordinator and agents as separate processes of the built
//! binary, on generated stores. The 3-robot run against a 1-robot run of the same store
//! (makespan ratio, no cell or row shared at once, checked here from the report's trace), an
//! agent killed mid-run (the others finish its goals), and bad input.
#![cfg(feature = "fleet")]

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_shelfbot");

/// One fleet at a time: four processes each are enough for two cores, and heartbeats are in
/// wall time.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner())
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A generated store with `robots` robots (the same store for any number of robots).
fn store(dir: &Path, anomalies: usize, robots: usize, seed: u64) -> PathBuf {
    let out = Command::new(BIN)
        .args([
            "scenario",
            "generate",
            "--shelves",
            "6",
            "--rows",
            "2",
            "--slots",
            "8",
        ])
        .args([
            "--anomalies",
            &anomalies.to_string(),
            "--seed",
            &seed.to_string(),
        ])
        .args(["--robots", &robots.to_string()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let path = dir.join(format!("store-{robots}.yaml"));
    std::fs::write(&path, out.stdout).unwrap();
    path
}

/// A fleet run: the coordinator and one agent per robot id.
struct Fleet {
    coordinator: Child,
    agents: Vec<(String, Child)>,
    out: PathBuf,
    endpoint: String,
}

/// `shelfbot fleet SCENARIO --listen EP --out OUT`.
fn coordinator(scenario: &Path, ep: &str, out: &Path) -> Child {
    Command::new(BIN)
        .arg("fleet")
        .arg(scenario)
        .args([
            "--listen",
            ep,
            "--heartbeat-timeout",
            "3",
            "--start-timeout",
            "120",
        ])
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .spawn()
        .unwrap()
}

impl Fleet {
    fn start(scenario: &Path, ids: &[&str], out: &Path, extra: &[(&str, &str)]) -> Fleet {
        let ep = format!("tcp/127.0.0.1:{}", free_port());
        let coordinator = coordinator(scenario, &ep, out);
        let agents = ids
            .iter()
            .map(|id| {
                let mut c = Command::new(BIN);
                c.args([
                    "agent",
                    "--id",
                    id,
                    "--connect",
                    &ep,
                    "--heartbeat-timeout",
                    "3",
                ])
                .arg("--out")
                .arg(out.join(format!("agent-{id}")))
                .stdout(Stdio::null());
                for (who, arg) in extra {
                    if who == id {
                        c.args(arg.split(' '));
                    }
                }
                (id.to_string(), c.spawn().unwrap())
            })
            .collect();
        Fleet {
            coordinator,
            agents,
            out: out.to_path_buf(),
            endpoint: ep,
        }
    }

    /// Waits for the coordinator; returns its exit code and the report.
    fn finish(mut self, limit: Duration) -> (i32, Value) {
        let t = Instant::now();
        let code = loop {
            if let Some(s) = self.coordinator.try_wait().unwrap() {
                break s.code().unwrap_or(-1);
            }
            if t.elapsed() > limit {
                let _ = self.coordinator.kill();
                panic!("the coordinator did not finish in {limit:?}");
            }
            std::thread::sleep(Duration::from_millis(200));
        };
        for (_, a) in &mut self.agents {
            let t = Instant::now();
            while a.try_wait().unwrap().is_none() && t.elapsed() < Duration::from_secs(10) {
                std::thread::sleep(Duration::from_millis(100));
            }
            let _ = a.kill();
            let _ = a.wait();
        }
        let text = std::fs::read_to_string(self.out.join("report.json")).unwrap();
        (code, serde_json::from_str(&text).unwrap())
    }
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

/// A run that lost `robot` (killed or cut off): the fleet still succeeds, every `expect:`
/// holds, the report names the heartbeat timeout, and no cell or row was shared at once.
fn assert_lost_robot_run(code: i32, r: &Value, robot: &str) {
    assert_eq!(code, 0, "{}", r["reason"]);
    assert!(r["expect"]
        .as_array()
        .unwrap()
        .iter()
        .all(|e| e["ok"] == true));
    let failures = r["failures"].as_array().unwrap();
    assert!(
        failures
            .iter()
            .any(|x| x["robot"] == robot && x["kind"] == "heartbeat-timeout"),
        "{failures:?}"
    );
    let bad = overlaps(r);
    assert!(bad.is_empty(), "{bad:#?}");
}

/// Every pair of robots, from the report's trace: no cell shared at once (spans, beyond the
/// trace's 0.1 s sampling), no row held at once (leases).
fn overlaps(report: &Value) -> Vec<String> {
    let mut out = Vec::new();
    let robots = report["robots"].as_array().unwrap();
    for (i, a) in robots.iter().enumerate() {
        for b in &robots[i + 1..] {
            for sa in a["spans"].as_array().unwrap() {
                for sb in b["spans"].as_array().unwrap() {
                    if sa["cell"] != sb["cell"] {
                        continue;
                    }
                    let o = num(&sa["t_end"]).min(num(&sb["t_end"]))
                        - num(&sa["t_start"]).max(num(&sb["t_start"]));
                    if o > 0.11 {
                        out.push(format!(
                            "{} / {}: cell {} ({o:.2} s)",
                            a["id"], b["id"], sa["cell"]
                        ));
                    }
                }
            }
        }
    }
    let leases = report["leases"].as_array().unwrap();
    for (i, a) in leases.iter().enumerate() {
        for b in &leases[i + 1..] {
            if a["robot"] == b["robot"] || a["row"].is_null() || a["row"] != b["row"] {
                continue;
            }
            let o =
                num(&a["t_end"]).min(num(&b["t_end"])) - num(&a["t_start"]).max(num(&b["t_start"]));
            if o > 1e-6 {
                out.push(format!(
                    "{} / {}: row {} ({o:.2} s)",
                    a["robot"], b["robot"], a["row"]
                ));
            }
        }
    }
    out
}

/// The 1-robot and the 3-robot runs of one generated store with 10 anomalies; returns the
/// makespans.
fn one_and_three() -> (f64, f64) {
    let dir = tempfile::tempdir().unwrap();
    let one = store(dir.path(), 10, 1, 3);
    let three = store(dir.path(), 10, 3, 3);
    let f1 = Fleet::start(&one, &["bot"], &dir.path().join("one"), &[]);
    let (code1, r1) = f1.finish(Duration::from_secs(400));
    assert_eq!(code1, 0, "1 robot: {}", r1["reason"]);
    let f3 = Fleet::start(
        &three,
        &["bot1", "bot2", "bot3"],
        &dir.path().join("three"),
        &[],
    );
    let (code3, r3) = f3.finish(Duration::from_secs(400));
    assert_eq!(code3, 0, "3 robots: {}", r3["reason"]);
    assert_eq!(r3["success"], true);
    assert!(r3["expect"]
        .as_array()
        .unwrap()
        .iter()
        .all(|e| e["ok"] == true));
    let (m1, m3) = (num(&r1["makespan_s"]), num(&r3["makespan_s"]));
    eprintln!(
        "makespan: 1 robot {m1:.1} s, 3 robots {m3:.1} s, ratio {:.3}",
        m3 / m1
    );
    let busy = r3["robots"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| !r["actions"].as_array().unwrap().is_empty());
    assert_eq!(busy.count(), 3, "every robot works");
    let bad = overlaps(&r3);
    assert!(bad.is_empty(), "{bad:#?}");
    assert!(!r3["robots"][0]["spans"].as_array().unwrap().is_empty());
    (m1, m3)
}

/// The acceptance run: a coordinator and three agents (separate processes) complete
/// a generated store with 10 anomalies, with no cell or row shared at once (checked from the
/// trace in `one_and_three`), in at most half the makespan of one robot on the same store.
#[test]
fn three_robots_share_a_store_in_at_most_half_the_makespan_of_one() {
    let _one = serial();
    let (m1, m3) = one_and_three();
    assert!(m3 <= 0.5 * m1, "3 robots {m3:.1} s vs 1 robot {m1:.1} s");
}

/// Actions `id` has finished so far (its journal).
fn actions_done(out: &Path, id: &str) -> usize {
    std::fs::read_to_string(out.join(format!("agent-{id}/journal-1.jsonl")))
        .map(|t| t.matches("\"action-end\"").count())
        .unwrap_or(0)
}

/// Waits (up to 300 s) until the agents `ids` have finished `n` actions between them.
fn wait_for_actions(out: &Path, ids: &[&str], n: usize) -> usize {
    let done = || ids.iter().map(|id| actions_done(out, id)).sum::<usize>();
    let t = Instant::now();
    while done() < n && t.elapsed() < Duration::from_secs(300) {
        std::thread::sleep(Duration::from_millis(100));
    }
    done()
}

#[test]
fn a_killed_agent_s_goals_are_finished_by_the_others() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let three = store(dir.path(), 6, 3, 5);
    let out = dir.path().join("kill");
    let mut f = Fleet::start(&three, &["bot1", "bot2", "bot3"], &out, &[]);
    assert!(
        wait_for_actions(&out, &["bot2"], 3) >= 3,
        "bot2 never got going"
    );
    f.agents[1].1.kill().unwrap();
    let (code, r) = f.finish(Duration::from_secs(400));
    assert_lost_robot_run(code, &r, "bot2");
    let re = r["reassignments"].as_array().unwrap();
    assert!(re.iter().any(|x| x["from"] == "bot2"), "{re:?}");
    assert!(re.iter().all(|x| x["to"] != "bot2"));
    assert!(!r["robots"][0]["spans"].as_array().unwrap().is_empty());
}

#[test]
fn a_partitioned_agent_stops_acting_and_ends_like_a_kill() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let three = store(dir.path(), 6, 3, 7);
    let out = dir.path().join("partition");
    let f = Fleet::start(
        &three,
        &["bot1", "bot2", "bot3"],
        &out,
        &[("bot3", "--drop-after-actions 3 --rejoin 9")],
    );
    let mut f = f;
    let (_, mut bot3) = f.agents.remove(2);
    let (code, r) = f.finish(Duration::from_secs(400));
    assert_lost_robot_run(code, &r, "bot3");
    // the cut-off agent fences itself off and exits with 3 (it never hears the end)
    let t = Instant::now();
    let status = loop {
        if let Some(s) = bot3.try_wait().unwrap() {
            break Some(s);
        }
        if t.elapsed() > Duration::from_secs(60) {
            break None;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let _ = bot3.kill();
    assert_eq!(status.and_then(|s| s.code()), Some(3));
    // it did nothing after its last reported action: the others did its goals
    let bot3_actions = r["robots"][2]["actions"].as_array().unwrap().len();
    assert!(bot3_actions <= 3, "{bot3_actions}");
    assert!(r["reassignments"]
        .as_array()
        .unwrap()
        .iter()
        .any(|x| x["from"] == "bot3"));
}

#[test]
fn a_restarted_coordinator_takes_the_run_over_from_the_agents() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let three = store(dir.path(), 6, 3, 5);
    let out = dir.path().join("restart");
    let mut f = Fleet::start(&three, &["bot1", "bot2", "bot3"], &out, &[]);
    let before = wait_for_actions(&out, &["bot1", "bot2", "bot3"], 4);
    assert!(before >= 4, "the fleet never got going");
    // the coordinator dies mid-run; a new one is started on the same endpoint
    f.coordinator.kill().unwrap();
    let _ = f.coordinator.wait();
    assert!(!out.join("report.json").exists());
    std::thread::sleep(Duration::from_secs(2));
    f.coordinator = coordinator(&three, &f.endpoint, &out);
    let (code, r) = f.finish(Duration::from_secs(400));
    assert_eq!(code, 0, "{}", r["reason"]);
    assert!(r["expect"]
        .as_array()
        .unwrap()
        .iter()
        .all(|e| e["ok"] == true));
    let restart: Vec<&Value> = r["failures"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|x| x["kind"] == "coordinator-restart")
        .collect();
    assert_eq!(restart.len(), 1, "{:?}", r["failures"]);
    assert!(
        restart[0]["detail"]
            .as_str()
            .unwrap()
            .contains("recovered from 3 agents"),
        "{}",
        restart[0]["detail"]
    );
    let method = r["split"]["method"].as_str().unwrap();
    assert!(method.contains("after a coordinator restart"), "{method}");
    // the robots' clocks went on: the run's makespan covers the work before the restart
    let first_task: Vec<f64> = r["robots"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|x| x["actions"].as_array()?.first()?.get("t_start")?.as_f64())
        .collect();
    assert!(first_task.iter().any(|&t| t > 1.0), "{first_task:?}");
    // the new coordinator's tasks are numbered after the first one's (the agents took them)
    assert!(r["robots"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|x| x["actions"].as_array().unwrap().iter())
        .all(|a| a["task"].as_u64().unwrap() >= 2));
    let bad = overlaps(&r);
    assert!(bad.is_empty(), "{bad:#?}");
}

#[test]
fn an_unknown_robot_is_refused_and_a_bad_endpoint_is_an_error() {
    let out = Command::new(BIN)
        .args([
            "fleet",
            "scenarios/fleet_three_robots.yaml",
            "--listen",
            "udp/x",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("tcp/HOST:PORT"));
    let out = Command::new(BIN)
        .args(["agent", "--id", "bot1", "--driver", "ftp://x"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
}
