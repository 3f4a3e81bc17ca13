//! The anytime search and the bounded eager search: each plan found is cheaper than the one
//! before, the last is valid, a bounded search that exhausts proves optimality, the time
//! budget is kept, and `shelfbot plan --search anytime` prints every improvement.

use assert_cmd::Command;
use shelfbot::planner::search::{eager_bounded, Limits, SearchOutcome, SearchStats};
use shelfbot::planner::{
    ast, ground, heuristic, parse_domain, parse_problem, GroundLimits, PlanOutcome, Planner,
    PlannerConfig, SearchKind, Validator,
};
use std::time::{Duration, Instant};

fn load(d: &str, p: &str) -> (ast::Domain, ast::Problem) {
    let ds = std::fs::read_to_string(d).unwrap();
    let ps = std::fs::read_to_string(p).unwrap();
    (
        parse_domain(&ds, d).unwrap(),
        parse_problem(&ps, p).unwrap(),
    )
}

/// A generated store's task as the pipeline plans it, with the whole store's task.
fn store_task(anomalies: usize, seed: u64) -> (ast::Domain, ast::Problem, ast::Problem) {
    use shelfbot::skills::exec::KnowledgeStore;
    let yaml = shelfbot::scenario::generate::Store {
        shelves: 4,
        rows: 2,
        slots: 8,
        free: 2,
        anomalies,
        seed,
        robots: 1,
    }
    .generate()
    .unwrap();
    let s = shelfbot::scenario::Scenario::from_str(&yaml, "store.yaml".as_ref()).unwrap();
    let package = shelfbot::package::Package::builtin().unwrap();
    let domain = package.domain.clone();
    let perception = shelfbot::pipeline::perceive::perceive(&s);
    let mut kb = shelfbot::pipeline::knowledge::store_kb(&domain, &s).unwrap();
    shelfbot::pipeline::knowledge::add_goal(&mut kb, &s, &perception, &package).unwrap();
    let full = kb.to_problem("full");
    let k = shelfbot::pipeline::knowledge::StoreKnowledge::new(kb, &domain, &s, "reduced");
    (domain, k.problem(), full)
}

#[test]
fn every_improvement_is_cheaper_and_the_last_plan_is_valid_on_the_whole_store() {
    let (d, reduced, full) = store_task(2, 3);
    assert!(reduced.objects.len() < full.objects.len() / 2);
    let mut seen = Vec::new();
    let planner = Planner::new(PlannerConfig::anytime(Duration::from_secs(20)));
    let r = planner
        .plan_with(&d, &reduced, &mut |plan, imp| {
            assert_eq!(plan.cost, imp.cost);
            assert_eq!(plan.steps.len(), imp.length);
            seen.push(imp.cost);
        })
        .unwrap();
    let PlanOutcome::Found(plan) = &r.outcome else {
        panic!("{:?}", r.outcome)
    };
    assert!(!seen.is_empty());
    // each plan is cheaper than the one before (the last phase may add one as cheap and
    // shorter)
    assert!(seen.windows(2).all(|w| w[1] <= w[0]), "{seen:?}");
    let lengths: Vec<usize> = r.stats.improvements.iter().map(|i| i.length).collect();
    for (k, w) in seen.windows(2).enumerate() {
        assert!(
            w[1] < w[0] || lengths[k + 1] < lengths[k],
            "{seen:?} {lengths:?}"
        );
    }
    assert_eq!(r.stats.improvements.len(), seen.len());
    assert_eq!(*seen.last().unwrap(), plan.cost);
    assert_eq!(r.stats.first_cost(), seen[0]);
    assert!(r.stats.improvements[0].config.starts_with("lazy-gbfs"));
    let check = Validator::validate(&d, &full, &plan.steps).unwrap();
    assert!(check.valid, "{check}");
    assert_eq!(check.cost, plan.cost);
    // with 20 s the schedule ends with A* + LM-cut's proof: the optimal cost
    assert!(r.stats.proven_optimal, "{:?}", r.stats);
    let opt = Planner::new(PlannerConfig::astar("lmcut"))
        .plan(&d, &reduced)
        .unwrap();
    let PlanOutcome::Found(best) = opt.outcome else {
        panic!()
    };
    assert_eq!(plan.cost, best.cost);
}

#[test]
fn a_bounded_search_below_the_optimum_proves_it() {
    let (d, p) = load("domains/retail.pddl", "domains/retail-example.pddl");
    let task = ground(&d, &p, GroundLimits::default()).unwrap();
    let mut h = heuristic::make("lmcut", &task, false).unwrap();
    let mut st = SearchStats::default();
    let limits = Limits::default();
    let SearchOutcome::Plan(ops) = eager_bounded(
        &task,
        h.as_mut(),
        1.0,
        1.0,
        true,
        f64::INFINITY,
        &limits,
        &mut st,
    ) else {
        panic!()
    };
    let opt: f64 = ops.iter().map(|&o| task.ops[o as usize].cost).sum();
    assert!(opt > 0.0);
    // nothing strictly cheaper than the optimum: the bounded space is exhausted
    let below = eager_bounded(&task, h.as_mut(), 1.0, 1.0, true, opt, &limits, &mut st);
    assert_eq!(below, SearchOutcome::Unsolvable);
    // with the same bound, weighted A* on an inadmissible heuristic (g-pruning) agrees
    let mut ff = heuristic::make("ff", &task, false).unwrap();
    let w = eager_bounded(&task, ff.as_mut(), 1.0, 3.0, true, opt, &limits, &mut st);
    assert_eq!(w, SearchOutcome::Unsolvable);
    // a bound just above the optimum lets the optimum through
    let SearchOutcome::Plan(again) = eager_bounded(
        &task,
        h.as_mut(),
        1.0,
        1.0,
        true,
        opt + 0.5,
        &limits,
        &mut st,
    ) else {
        panic!()
    };
    let c: f64 = again.iter().map(|&o| task.ops[o as usize].cost).sum();
    assert_eq!(c, opt);
}

#[test]
fn the_budget_is_kept_on_a_task_too_large_to_finish() {
    // the store task with many anomalies: the anytime schedule cannot prove optimality in
    // 0.3 s; the call returns the best plan so far, within the budget
    let (d, reduced, full) = store_task(7, 5);
    let budget = Duration::from_millis(300);
    let t0 = Instant::now();
    let r = Planner::new(PlannerConfig::anytime(budget))
        .plan(&d, &reduced)
        .unwrap();
    let took = t0.elapsed();
    assert!(
        took < budget.mul_f64(1.1) + Duration::from_millis(150),
        "took {took:?} for a budget of {budget:?}"
    );
    if let PlanOutcome::Found(plan) = &r.outcome {
        assert!(Validator::validate(&d, &full, &plan.steps).unwrap().valid);
    }
    // optimal search with the same budget stops too, without a plan or with a proof
    let r = Planner::new(PlannerConfig {
        timeout: Some(budget),
        ..PlannerConfig::astar("lmcut")
    })
    .plan(&d, &reduced)
    .unwrap();
    assert!(t0.elapsed() - took < budget.mul_f64(1.1) + Duration::from_millis(150));
    match r.outcome {
        PlanOutcome::Found(_) => assert!(r.stats.proven_optimal),
        PlanOutcome::LimitReached => assert!(!r.stats.proven_optimal),
        PlanOutcome::Unsolvable => panic!("the store task is solvable"),
    }
}

#[test]
fn anytime_is_a_search_kind_with_its_own_name() {
    assert_eq!("anytime".parse::<SearchKind>(), Ok(SearchKind::Anytime));
    let e = "anytim".parse::<SearchKind>().unwrap_err();
    assert!(e.contains("anytime"), "{e}");
}

#[test]
fn the_cli_prints_each_improvement_and_writes_the_best_plan() {
    let (d, reduced, full) = store_task(2, 3);
    let dir = tempfile::tempdir().unwrap();
    let pf = dir.path().join("p.pddl");
    let ff = dir.path().join("full.pddl");
    std::fs::write(&pf, shelfbot::planner::print_problem(&reduced)).unwrap();
    std::fs::write(&ff, shelfbot::planner::print_problem(&full)).unwrap();
    let plan = dir.path().join("plan.txt");
    let out = Command::cargo_bin("shelfbot")
        .unwrap()
        .args(["plan", "domains/store/domain.pddl"])
        .arg(&pf)
        .args(["--search", "anytime", "--timeout", "20", "--plan-file"])
        .arg(&plan)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}");
    let found: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("; plan found: cost"))
        .collect();
    assert!(!found.is_empty(), "{stdout}");
    assert!(stdout.contains("; optimal:        proven"), "{stdout}");
    // the plan file holds the last (best) plan, valid on the whole store as well
    let steps =
        shelfbot::planner::PlanStep::parse_plan(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    let check = Validator::validate(&d, &full, &steps).unwrap();
    assert!(check.valid, "{check}");
    let last = found.last().unwrap();
    assert!(
        last.contains(&format!("cost {},", check.cost)),
        "{last} vs {}",
        check.cost
    );
    let v = Command::cargo_bin("shelfbot")
        .unwrap()
        .args(["validate", "domains/store/domain.pddl"])
        .arg(&ff)
        .arg(&plan)
        .output()
        .unwrap();
    assert_eq!(
        v.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&v.stdout)
    );
}
