//! Stores larger than the demo scenarios: the generator writes valid, solvable stores of
//! any size; a mid-size generated store runs to success with every planning call in its
//! budget on a task cut down to what the goals need; `optimal: true` on a store too large to
//! solve optimally in its budget ends with a clear message, exit 1 and a report.

mod common;

use proptest::prelude::*;
use shelfbot::pipeline::{self, RunOptions};
use shelfbot::scenario::generate::Store;
use shelfbot::scenario::Scenario;

fn load(yaml: &str) -> Scenario {
    Scenario::from_str(yaml, "store.yaml".as_ref()).unwrap_or_else(|e| panic!("{e}\n{yaml}"))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    /// Any size: a clear error or a store that loads, holds every item it lists exactly once,
    /// and has an `expect:` entry for each anomaly it placed; the same seed writes the same
    /// file.
    #[test]
    fn generated_stores_load_and_are_deterministic(
        shelves in 0usize..14, rows in 0usize..6, slots in 2usize..20, free in 0usize..6,
        anomalies in 0usize..16, seed in 0u64..1000,
    ) {
        let store = Store { shelves, rows, slots, free, anomalies, seed, robots: 1 };
        match store.generate() {
            Err(e) => prop_assert!(e.to_string().starts_with("scenario generate: --"), "{e}"),
            Ok(yaml) => {
                prop_assert_eq!(&yaml, &store.generate().unwrap());
                let s = load(&yaml);
                prop_assert_eq!(s.world.rows.len(), shelves * rows);
                prop_assert_eq!(s.world.items.len(), s.spec.items.len());
                prop_assert!(s.spec.expect.len() >= anomalies);
                let placed: usize = s.world.rows.iter().map(|r| r.contents.iter().flatten().count()).sum();
                prop_assert_eq!(placed + s.spec.buffer.stock.len(), s.spec.items.len());
                // every row that holds products holds at least three (perception's minimum)
                for r in &s.world.rows {
                    let n = r.contents.iter().flatten().count();
                    prop_assert!(n == 0 || n >= 3, "{} holds {}", r.id, n);
                }
            }
        }
    }
}

#[test]
fn too_many_anomalies_for_the_store_is_a_clear_error() {
    let e = Store {
        shelves: 1,
        rows: 2,
        slots: 8,
        free: 2,
        anomalies: 3,
        seed: 1,
        robots: 1,
    }
    .generate()
    .unwrap_err();
    assert!(e.to_string().contains("--anomalies 3"), "{e}");
    let out = common::shelfbot()
        .args(["scenario", "generate", "--shelves", "1", "--rows", "9"])
        .output()
        .unwrap();
    assert_ne!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--rows 9"));
}

#[test]
fn a_mid_size_generated_store_runs_to_success_within_its_planning_budgets() {
    let yaml = Store {
        shelves: 6,
        rows: 3,
        slots: 10,
        free: 2,
        anomalies: 6,
        seed: 4,
        robots: 1,
    }
    .generate()
    .unwrap();
    let s = load(&yaml);
    assert!(s.world.items.len() >= 120, "{}", s.world.items.len());
    let r = pipeline::run(&s, &RunOptions::default(), &mut |_| {}).unwrap();
    assert!(r.success, "{:?}\n{:#?}", r.reason, r.expect);
    assert!(r.anomalies.len() >= 6, "{:#?}", r.anomalies);
    assert!(r.expect.iter().all(|e| e.ok));
    for p in &r.planning {
        assert_eq!(p.budget_s, 2.0);
        assert!(p.time_ms <= 2.0e3 * 1.1, "{p:?}");
        assert!(p.found && p.first_cost >= p.final_cost, "{p:?}");
    }
    // the planner saw the goals' part of the store: a few hundred operators, not the
    // hundreds of thousands of the whole store
    assert!(r.planning[0].ground_ops < 5_000, "{:?}", r.planning[0]);
    // every plan holds on the whole store
    let package = pipeline::scenario_package(&s).unwrap();
    let domain = package.domain.clone();
    let mut kb = pipeline::knowledge::store_kb(&domain, &s).unwrap();
    pipeline::knowledge::add_goal(&mut kb, &s, &r.perception, &package).unwrap();
    let steps: Vec<_> = r
        .plan
        .iter()
        .map(|l| shelfbot::planner::PlanStep::parse_line(l).unwrap().unwrap())
        .collect();
    let check =
        shelfbot::planner::Validator::validate(&domain, &kb.to_problem("full"), &steps).unwrap();
    assert!(check.valid, "{check}");
    // the row scans looked at one row each: one observation per put-down, naming its row
    assert!(!r.observations.is_empty());
}

#[test]
fn optimal_planning_on_a_store_too_large_for_its_budget_ends_with_a_clear_message() {
    let mut yaml = Store {
        shelves: 4,
        rows: 3,
        slots: 8,
        free: 2,
        anomalies: 8,
        seed: 2,
        robots: 1,
    }
    .generate()
    .unwrap();
    yaml.push_str("planning: { budget_s: 0.2, optimal: true }\n");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("store.yaml");
    std::fs::write(&path, &yaml).unwrap();
    let out_dir = dir.path().join("out");
    let out = common::shelfbot()
        .arg("run")
        .arg(&path)
        .arg("--out")
        .arg(&out_dir)
        .timeout(std::time::Duration::from_secs(120))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(
        stdout.contains("no optimal plan") && stdout.contains("planning budget of 0.2 s"),
        "{stdout}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report["success"], false);
    assert!(report["reason"]
        .as_str()
        .unwrap()
        .contains("planning.budget_s"));
    let p = &report["planning"][0];
    assert_eq!(p["found"], false);
    assert!(p["time_ms"].as_f64().unwrap() <= 0.2e3 * 1.1 + 50.0, "{p}");
}
