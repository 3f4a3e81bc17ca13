//! A*+LM-cut, A*+h_max and A*+blind agree on optimal costs, and these equal Fast Downward's
//! (fixture `tests/fixtures/planner/fd_optimal.json`, produced by `scripts/fd_optimal.py`).
//! Every plan is checked by the validator. The fast subset runs by default; `--ignored` runs
//! all instances.

use shelfbot::planner::{
    parse_domain, parse_problem, PlanOutcome, Planner, PlannerConfig, Validator,
};
use std::path::{Path, PathBuf};

fn data_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("SHELFBOT_PDDL_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/pddl"));
    dir.is_dir().then_some(dir)
}

fn fixture() -> Vec<(String, String, f64)> {
    let text = std::fs::read_to_string("tests/fixtures/planner/fd_optimal.json").unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut out: Vec<(String, String, f64)> = v["instances"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, x)| {
            (
                k.clone(),
                x["domain"].as_str().unwrap().to_string(),
                x["cost"].as_f64().unwrap(),
            )
        })
        .collect();
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

fn agree(filter: impl Fn(&str) -> bool, heuristics: &[&str]) {
    let Some(dir) = data_dir() else {
        eprintln!("SKIPPED: no IPC data directory");
        return;
    };
    let mut checked = 0;
    for (prob, dom, fd_cost) in fixture() {
        if !filter(&prob) {
            continue;
        }
        let d = parse_domain(&std::fs::read_to_string(dir.join(&dom)).unwrap(), &dom).unwrap();
        let p = parse_problem(&std::fs::read_to_string(dir.join(&prob)).unwrap(), &prob).unwrap();
        for h in heuristics {
            let r = Planner::new(PlannerConfig::astar(h)).plan(&d, &p).unwrap();
            let PlanOutcome::Found(plan) = r.outcome else {
                panic!("{prob} astar({h}): no plan: {:?}", r.outcome)
            };
            assert_eq!(
                plan.cost, fd_cost,
                "{prob} astar({h}) cost vs Fast Downward"
            );
            let report = Validator::validate(&d, &p, &plan.steps).unwrap();
            assert!(report.valid, "{prob} astar({h}): {report}");
            assert_eq!(report.cost, fd_cost);
            println!(
                "{prob:45} {h:6} cost {} expanded {}",
                plan.cost, r.stats.expanded
            );
        }
        checked += 1;
    }
    assert!(checked > 0);
}

const FAST: &[&str] = &[
    "blocks/probBLOCKS-4-",
    "gripper/prob01",
    "miconic/s1-",
    "miconic/s2-",
    "psr-small/p01",
    "psr-small/p02",
];

#[test]
fn astar_configs_agree_with_fast_downward_fast_subset() {
    agree(
        |p| FAST.iter().any(|f| p.starts_with(f)),
        &["lmcut", "hmax", "blind"],
    );
}

#[test]
#[ignore = "slow in the dev profile: run with --release -- --ignored"]
fn astar_configs_agree_with_fast_downward_all() {
    agree(|_| true, &["lmcut", "hmax", "blind"]);
}
