//! An interrupted run loses nothing and can be resumed (issue 16), on the in-process mock with
//! its injected (simulated) clock: a kill at 20 random instants, each followed by `--resume`,
//! always ends with every `expect:` entry met and no item lost, dropped or counted twice;
//! SIGINT-like interrupts halt mid-action; bad journals are reported and the good lines used;
//! journals of other scenarios are refused.

mod common;

use rand::{Rng, SeedableRng};
use shelfbot::pipeline::journal::{self, Checkpoint, Entry};
use shelfbot::pipeline::{self, Report, ResumeError, ResumePoint, RunOptions};
use shelfbot::scenario::Scenario;
use shelfbot::skills::exec::Interrupt;
use std::path::Path;

const SCENARIO: &str = "scenarios/misplaced_item.yaml";

fn run_in(dir: &Path, s: &Scenario, interrupt: Interrupt, resume: bool) -> Report {
    let path = dir.join(journal::FILE_NAME);
    let resume = resume.then(|| ResumePoint::load(&path, s).unwrap());
    let options = RunOptions {
        interrupt,
        journal: Some(path),
        resume,
        ..Default::default()
    };
    pipeline::run(s, &options, &mut |_| {}).unwrap()
}

/// A fresh run stopped by `signal` at robot time `at`.
fn interrupted_at(dir: &Path, s: &Scenario, at: f64, signal: &str, resume: bool) -> Report {
    let r = run_in(dir, s, Interrupt::at_robot_time(at, signal), resume);
    assert_eq!(r.interrupted.as_deref(), Some(signal));
    assert!(!r.success);
    r
}

fn last_checkpoint(dir: &Path) -> Checkpoint {
    let j = journal::read(&dir.join(journal::FILE_NAME)).unwrap();
    j.entries
        .into_iter()
        .rev()
        .find_map(|(_, e)| match e {
            Entry::Checkpoint(c) => Some(*c),
            _ => None,
        })
        .expect("a checkpoint")
}

/// Success, every `expect:` entry met, and the store consistent: every item in exactly one
/// place in the knowledge base, nothing held, the free-slot counts agreeing with the items,
/// and physically every item standing somewhere, no two in one spot.
fn assert_store_complete(s: &Scenario, r: &Report, dir: &Path, what: &str) {
    assert!(r.success, "{what}: {:?}", r.reason);
    assert!(r.expect.iter().all(|e| e.ok), "{what}: {:?}", r.expect);
    assert_eq!(r.interrupted, None, "{what}");
    let c = last_checkpoint(dir);
    let has = |p: &str, a: &[&str]| {
        c.facts
            .iter()
            .filter(|(q, b)| q == p && b.len() >= a.len() && b.iter().zip(a).all(|(x, y)| x == y))
            .count()
    };
    assert_eq!(
        has("hand-empty", &["robot"]),
        1,
        "{what}: the hand is not empty"
    );
    for it in s.world.items.iter().filter(|i| i.present) {
        let places = has("item-at", &[&it.id]) + has("holding", &["robot", &it.id]);
        assert_eq!(places, 1, "{what}: `{}` is in {places} places", it.id);
        let w = c.world.as_ref().expect("the skills' state");
        assert!(
            w.items[&it.id].bottom.is_some(),
            "{what}: `{}` was lost",
            it.id
        );
    }
    for row in &s.world.rows {
        let items = c
            .facts
            .iter()
            .filter(|(p, a)| p == "item-at" && a.get(1) == Some(&row.id))
            .count();
        let free = c
            .facts
            .iter()
            .find(|(p, a)| p == "free" && a.first() == Some(&row.id))
            .map(|(_, a)| a[1].clone());
        assert_eq!(
            free,
            Some(format!("n{}", row.slots.len() - items)),
            "{what}: row {} holds {items} items",
            row.id
        );
    }
    let w = c.world.unwrap();
    let spots: Vec<[f64; 3]> = w.items.values().filter_map(|i| i.bottom).collect();
    for (k, a) in spots.iter().enumerate() {
        for b in &spots[k + 1..] {
            let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
            assert!(d > 0.03, "{what}: two items stand at {a:?}");
        }
    }
}

/// The journal lines and the robot time at which each was written (the injected clock:
/// checkpoints carry it, an action ends its duration after it started).
fn timed_lines(bytes: &[u8]) -> Vec<(f64, &[u8])> {
    let mut t = 0.0;
    let mut started = 0.0;
    bytes
        .split_inclusive(|b| *b == b'\n')
        .map(|line| {
            let e: Entry = serde_json::from_slice(line).unwrap();
            match &e {
                Entry::Checkpoint(c) => t = c.world.as_ref().map_or(t, |w| w.time),
                Entry::ActionStart { .. } => started = t,
                Entry::ActionEnd { record } => t = started + record.duration_s,
                _ => {}
            }
            (t, line)
        })
        .collect()
}

/// A SIGKILL at robot time `at` leaves the lines written before it, and perhaps part of the
/// next one (the write it cut).
fn killed_at(full: &[u8], at: f64, torn: Option<f64>) -> Vec<u8> {
    let lines = timed_lines(full);
    let mut out = Vec::new();
    let mut next = None;
    for (t, l) in &lines {
        if *t >= at {
            next = Some(*l);
            break;
        }
        out.extend_from_slice(l);
    }
    if let (Some(f), Some(l)) = (torn, next) {
        let n = ((l.len() as f64 * f) as usize).clamp(1, l.len() - 1);
        out.extend_from_slice(&l[..n]);
    }
    out
}

/// The journal of a whole uninterrupted run, and its robot time.
fn reference(s: &Scenario) -> (Vec<u8>, f64) {
    let dir = tempfile::tempdir().unwrap();
    let r = run_in(dir.path(), s, Interrupt::default(), false);
    assert!(r.success, "{:?}", r.reason);
    let total: f64 = r.executed.iter().map(|a| a.duration_s).sum();
    (
        std::fs::read(dir.path().join(journal::FILE_NAME)).unwrap(),
        total,
    )
}

fn kills_then_resumes(seed: u64, n: usize) {
    let s = Scenario::load(SCENARIO).unwrap();
    let (full, total) = reference(&s);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    for k in 0..n {
        let at = rng.random_range(0.05..total);
        let torn = rng.random_bool(0.5).then(|| rng.random_range(0.0..1.0));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(journal::FILE_NAME);
        std::fs::write(&path, killed_at(&full, at, torn)).unwrap();
        let what = format!("kill {k} at {at:.2} s of {total:.1} s (torn {torn:?})");
        let before = ResumePoint::load(&path, &s).unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(
            before.info.journal_problem.is_some(),
            torn.is_some(),
            "{what}"
        );
        let r = run_in(dir.path(), &s, Interrupt::default(), true);
        assert_store_complete(&s, &r, dir.path(), &what);
        let resumed = r.resumed.as_ref().expect("says where it resumed");
        assert_eq!(resumed.after_actions, before.executed.len(), "{what}");
        assert_eq!(
            &r.executed[..before.executed.len()],
            &before.executed[..],
            "{what}"
        );
    }
}

// 20 random kill instants over the run, in two halves the test harness runs side by side.
#[test]
fn a_run_killed_at_random_instants_resumes_to_success_first_ten() {
    kills_then_resumes(16, 10);
}

#[test]
fn a_run_killed_at_random_instants_resumes_to_success_second_ten() {
    kills_then_resumes(1616, 10);
}

#[test]
fn an_interrupt_halts_mid_action_and_the_run_resumes_twice_to_success() {
    let s = Scenario::load(SCENARIO).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // robot time 7 s: the pick-up is under way (the first move takes about 4 s)
    let r = interrupted_at(dir.path(), &s, 7.0, "SIGINT", false);
    assert!(r
        .reason
        .as_deref()
        .unwrap()
        .contains("interrupted by SIGINT"));
    let last = r.executed.last().unwrap();
    assert_eq!(last.status, "interrupted");
    assert!(last.action.starts_with("(pick-up"), "{last:?}");
    // the held-nothing pick-up was halted before the close: the gripper was not opened on
    // the way out and the store is as it was
    let j = journal::read(&dir.path().join(journal::FILE_NAME)).unwrap();
    assert!(matches!(
        &j.entries.last().unwrap().1,
        Entry::Interrupted { signal } if signal == "SIGINT"
    ));
    // resumed, and interrupted again 9 s into the resumed part
    let r2 = interrupted_at(dir.path(), &s, 9.0, "SIGTERM", true);
    assert!(r2.executed.len() > r.executed.len());
    assert_eq!(
        r2.resumed
            .as_ref()
            .unwrap()
            .previous_interruption
            .as_deref(),
        Some("SIGINT")
    );
    let r3 = run_in(dir.path(), &s, Interrupt::default(), true);
    assert_store_complete(&s, &r3, dir.path(), "after two interrupts");
    let info = r3.resumed.unwrap();
    assert_eq!(info.times, 2);
    assert_eq!(info.previous_interruption.as_deref(), Some("SIGTERM"));
    // each part says in the journal where it resumed
    let j = journal::read(&dir.path().join(journal::FILE_NAME)).unwrap();
    let resumed: Vec<usize> = j
        .entries
        .iter()
        .filter_map(|(_, e)| match e {
            Entry::Resumed { after_actions, .. } => Some(*after_actions),
            _ => None,
        })
        .collect();
    assert_eq!(resumed, [r.executed.len(), r2.executed.len()]);
    // plans are numbered across the parts
    let plans: Vec<usize> = r3.executed.iter().map(|a| a.plan).collect();
    assert!(plans.windows(2).all(|w| w[0] <= w[1]), "{plans:?}");
    assert_eq!(r3.plan, r.plan, "the report keeps the run's first plan");
}

#[test]
fn an_interrupt_while_holding_keeps_the_item_in_the_gripper() {
    let s = Scenario::load(SCENARIO).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // robot time 12 s: the move to the other row, the milk in the gripper
    interrupted_at(dir.path(), &s, 12.0, "SIGINT", false);
    let c = last_checkpoint(dir.path());
    assert_eq!(c.world.unwrap().held.as_deref(), Some("m1"));
    let r = run_in(dir.path(), &s, Interrupt::default(), true);
    assert_store_complete(&s, &r, dir.path(), "interrupted while holding");
    // the pick-up is not repeated: the gripper still held the milk
    let picks = r
        .executed
        .iter()
        .filter(|a| a.action.starts_with("(pick-up") && a.status == "success")
        .count();
    assert_eq!(picks, 1, "{:?}", r.executed);
}

#[test]
fn a_corrupt_line_is_reported_and_the_lines_before_it_are_used() {
    let s = Scenario::load(SCENARIO).unwrap();
    let (full, total) = reference(&s);
    let mut bytes = killed_at(&full, total / 2.0, None);
    let keep = bytes.iter().filter(|b| **b == b'\n').count();
    let cut = bytes.len();
    bytes.extend_from_slice(b"{\"event\":\"action-end\",\"record\":{\"plan\":\"x\"}}\n");
    // the rest of the run after it (its `finished` line included) is not read
    bytes.extend_from_slice(&full[cut..]);
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join(journal::FILE_NAME), &bytes).unwrap();
    let r = run_in(dir.path(), &s, Interrupt::default(), true);
    let info = r.resumed.clone().unwrap();
    let bad = info.journal_problem.clone().unwrap();
    assert_eq!(bad.line, keep + 1);
    assert!(bad.problem.starts_with("corrupt"), "{bad}");
    assert!(bad.dropped_after >= 1);
    assert_eq!(info.journal_lines, keep);
    assert_store_complete(&s, &r, dir.path(), "corrupt line");
}

#[test]
fn journals_of_other_scenarios_versions_and_finished_runs_are_refused() {
    let s = Scenario::load(SCENARIO).unwrap();
    let (full, total) = reference(&s);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(journal::FILE_NAME);
    std::fs::write(&path, killed_at(&full, total / 2.0, None)).unwrap();
    let other = Scenario::load("scenarios/two_misplaced.yaml").unwrap();
    let e = ResumePoint::load(&path, &other).unwrap_err();
    assert!(matches!(e, ResumeError::Mismatch { .. }), "{e}");
    assert!(
        e.to_string()
            .contains("scenario `misplaced_item`, not `two_misplaced`"),
        "{e}"
    );
    // the same scenario, one slot changed
    let text = std::fs::read_to_string(SCENARIO).unwrap();
    let edited = text.replacen("[j1, j2, j3, m1", "[j1, j3, j2, m1", 1);
    assert_ne!(edited, text, "the edit applies");
    let v2 = Scenario::from_str(&edited, Path::new(SCENARIO)).unwrap();
    let e = ResumePoint::load(&path, &v2).unwrap_err();
    assert!(e.to_string().contains("another version of scenario"), "{e}");
    // a finished run
    std::fs::write(&path, &full).unwrap();
    let e = ResumePoint::load(&path, &s).unwrap_err();
    assert!(matches!(e, ResumeError::Finished { .. }), "{e}");
    // not a journal at all
    std::fs::write(&path, b"hello\n").unwrap();
    let e = ResumePoint::load(&path, &s).unwrap_err();
    assert!(e.to_string().contains("line 1: corrupt"), "{e}");
    let e = ResumePoint::load(&dir.path().join("none.jsonl"), &s).unwrap_err();
    assert!(matches!(e, ResumeError::Io { .. }), "{e}");
}

/// `shelfbot run` as a process: SIGTERM during execution (in-process mock) exits 143 with an
/// interrupted report; `--resume` finishes it; a resume with another scenario's journal, or
/// with none, is refused with a message that names the file.
#[test]
fn cli_sigterm_exits_143_and_resume_completes_or_refuses() {
    use std::io::BufRead;
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().unwrap();
    let mut child = common::shelfbot_process()
        .args(["run", "scenarios/two_misplaced.yaml", "--out"])
        .arg(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut out = std::io::BufReader::new(child.stdout.take().unwrap());
    let mut seen = String::new();
    // the first action has ended: the run is executing
    while !seen.contains("] (move ") {
        let mut l = String::new();
        assert!(out.read_line(&mut l).unwrap() > 0, "{seen}");
        seen.push_str(&l);
    }
    let ok = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut out, &mut rest).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(143), "{seen}{rest}");
    assert!(
        rest.contains("INTERRUPTED: interrupted by SIGTERM"),
        "{rest}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report["interrupted"], "SIGTERM");
    assert_eq!(report["success"], false);
    let done = report["executed"].as_array().unwrap().len();
    assert!(done >= 1);

    // another scenario's journal: refused before anything runs
    let refused = common::shelfbot_process()
        .args(["run", SCENARIO, "--resume", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(1), "{err}");
    assert!(err.contains("journal.jsonl: refused"), "{err}");
    assert!(
        err.contains("`two_misplaced`, not `misplaced_item`"),
        "{err}"
    );
    let none = tempfile::tempdir().unwrap();
    let missing = common::shelfbot_process()
        .args(["run", SCENARIO, "--resume", "--out"])
        .arg(none.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&missing.stderr);
    assert_eq!(missing.status.code(), Some(1), "{err}");
    assert!(err.contains("journal.jsonl"), "{err}");

    // the same scenario carries on to success
    let resumed = common::shelfbot_process()
        .args(["run", "scenarios/two_misplaced.yaml", "--resume", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&resumed.stdout);
    assert_eq!(resumed.status.code(), Some(0), "{text}");
    assert!(text.contains("resuming after"), "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report["success"], true);
    assert_eq!(report["resumed"]["previous_interruption"], "SIGTERM");
    assert_eq!(report["resumed"]["after_actions"], done);
    let html = std::fs::read_to_string(dir.path().join("report.html")).unwrap();
    assert!(
        html.contains(&format!(
            "<p id=\"resumed\">resumed (1 time) after {done} actions, stopped by SIGTERM"
        )),
        "{}",
        html.lines()
            .find(|l| l.contains("resumed"))
            .unwrap_or("no resumed line")
    );
}

#[test]
fn what_the_knowledge_learnt_before_a_kill_is_kept() {
    // the milk is gone: the pick-up fails, the knowledge learns it; killed before the replan
    let s = Scenario::load("scenarios/fault_missing_item.yaml").unwrap();
    let (full, _) = reference(&s);
    let lines: Vec<&[u8]> = full.split_inclusive(|b| *b == b'\n').collect();
    let failure = lines
        .iter()
        .position(|l| l.starts_with(b"{\"event\":\"failure\""))
        .expect("the run has a failure");
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join(journal::FILE_NAME),
        lines[..=failure].concat(),
    )
    .unwrap();
    let before = ResumePoint::load(&dir.path().join(journal::FILE_NAME), &s).unwrap();
    assert!(before
        .observations
        .contains(&"-(item-at m1 a-top)".to_string()));
    assert_eq!(before.failures.len(), 1);
    let r = run_in(dir.path(), &s, Interrupt::default(), true);
    assert!(r.success, "{:?}", r.reason);
    assert_eq!(
        r.observations[..before.observations.len()],
        before.observations[..]
    );
    assert_eq!(r.failures[0].kind, before.failures[0].kind);
    // the goal on the gone item stays dropped (the note is carried over)
    assert!(
        r.notes.iter().any(|n| n.contains("`m1` is gone")),
        "{:?}",
        r.notes
    );
}
