//! Every search configuration on the retail domain and small IPC tasks: plans are found,
//! validated by the `Validator`, and optimal searches agree on cost.

use shelfbot::planner::{
    ast, parse_domain, parse_problem, PlanOutcome, PlanStep, Planner, PlannerConfig, SearchKind,
    Simulator, Validator,
};

fn load(d: &str, p: &str) -> (ast::Domain, ast::Problem) {
    let ds = std::fs::read_to_string(d).unwrap();
    let ps = std::fs::read_to_string(p).unwrap();
    (
        parse_domain(&ds, d).unwrap(),
        parse_problem(&ps, p).unwrap(),
    )
}

fn configs() -> Vec<(SearchKind, &'static str)> {
    let mut v = Vec::new();
    for h in ["blind", "goalcount", "hmax", "hadd", "ff", "lmcut"] {
        v.push((SearchKind::Astar, h));
    }
    for h in ["goalcount", "hadd", "ff", "lmcount"] {
        v.push((SearchKind::Wastar, h));
        v.push((SearchKind::Gbfs, h));
        v.push((SearchKind::LazyGbfs, h));
    }
    v.push((SearchKind::LazyGbfs, "ff+lmcount"));
    v
}

fn run_all(d: &ast::Domain, p: &ast::Problem, optimal: Option<f64>) {
    for (search, h) in configs() {
        let cfg = PlannerConfig {
            search,
            heuristic: h.into(),
            ..PlannerConfig::default()
        };
        let r = Planner::new(cfg).plan(d, p).unwrap();
        let PlanOutcome::Found(plan) = &r.outcome else {
            panic!("{search:?}/{h}: {:?}", r.outcome)
        };
        let report = Validator::validate(d, p, &plan.steps).unwrap();
        assert!(report.valid, "{search:?}/{h}: {report}");
        assert_eq!(report.cost, plan.cost);
        assert_eq!(r.stats.plan_length, plan.steps.len());
        assert!(r.stats.expanded > 0 || plan.steps.is_empty());
        let admissible = matches!(h, "blind" | "hmax" | "lmcut");
        if let (Some(opt), SearchKind::Astar, true) = (optimal, search, admissible) {
            assert_eq!(plan.cost, opt, "{search:?}/{h}");
        }
        if let Some(opt) = optimal {
            assert!(plan.cost >= opt, "{search:?}/{h} beat the optimum");
        }
    }
}

#[test]
fn retail_example_all_configs() {
    let (d, p) = load("domains/retail.pddl", "domains/retail-example.pddl");
    // move start->row1 (4), pick (1), move row1->row2 (1), put (1)
    run_all(&d, &p, Some(7.0));
    let r = Planner::new(PlannerConfig::default()).plan(&d, &p).unwrap();
    let PlanOutcome::Found(plan) = r.outcome else {
        panic!()
    };
    assert_eq!(
        plan.steps,
        vec![
            PlanStep::new("move", &["robot1", "start", "shelf1-row1"]),
            PlanStep::new("pick-up", &["robot1", "item3", "shelf1-row1"]),
            PlanStep::new("move", &["robot1", "shelf1-row1", "shelf1-row2"]),
            PlanStep::new("put-down", &["robot1", "item3", "shelf1-row2"]),
        ]
    );
    assert!(plan.to_ipc().ends_with("; cost = 7 (general cost)\n"));
}

#[test]
fn simulator_tracks_the_gripper() {
    let (d, p) = load("domains/retail.pddl", "domains/retail-example.pddl");
    let sim = Simulator::new(&d, &p).unwrap();
    let s0 = sim.initial_state();
    let pick = PlanStep::new("pick-up", &["robot1", "item3", "shelf1-row1"]);
    let e = sim.check(&s0, &pick).unwrap_err();
    assert_eq!(e.unmet, vec!["(robot-at robot1 shelf1-row1)"]);
    let s1 = sim
        .apply(
            &s0,
            &PlanStep::new("move", &["robot1", "start", "shelf1-row1"]),
        )
        .unwrap();
    let s2 = sim.apply(&s1, &pick).unwrap();
    assert!(sim.holds(&s2, "holding", &["robot1", "item3"]));
    // at most one item in the gripper
    let e = sim
        .check(
            &s2,
            &PlanStep::new("pick-up", &["robot1", "item1", "shelf1-row1"]),
        )
        .unwrap_err();
    assert_eq!(e.unmet, vec!["(hand-empty robot1)"]);
    assert!(
        sim.check(&s2, &PlanStep::new("fly", &["robot1"]))
            .unwrap_err()
            .unknown_action
    );
    let atoms = sim.true_atoms(&s2);
    assert!(atoms.contains(&("belongs".into(), vec!["item3".into(), "cereals".into()])));
    assert!(!sim.is_goal(&s2));
    assert_eq!(sim.unmet_goals(&s2), vec!["(item-at item3 shelf1-row2)"]);
    assert!(sim.applicable(&s2).contains(&PlanStep::new(
        "put-down",
        &["robot1", "item3", "shelf1-row1"]
    )));
}

#[test]
fn cancel_token_stops_search() {
    let (d, p) = load(
        "domains/retail.pddl",
        "tests/fixtures/planner/retail-many.pddl",
    );
    let planner = Planner::new(PlannerConfig::astar("blind"));
    planner.cancel_token().cancel();
    let r = planner.plan(&d, &p).unwrap();
    assert_eq!(r.outcome, PlanOutcome::LimitReached);
}

#[test]
fn retail_many_default_config_is_valid() {
    let (d, p) = load(
        "domains/retail.pddl",
        "tests/fixtures/planner/retail-many.pddl",
    );
    let r = Planner::new(PlannerConfig::default()).plan(&d, &p).unwrap();
    let PlanOutcome::Found(plan) = r.outcome else {
        panic!("{:?}", r.outcome)
    };
    assert!(Validator::validate(&d, &p, &plan.steps).unwrap().valid);
    // four misplaced items: each needs a pick-up, a put-down and a move to its row
    assert!(plan.steps.len() >= 4 * 3, "{} steps", plan.steps.len());
}

fn ipc(dom: &str, prob: &str) -> Option<(ast::Domain, ast::Problem)> {
    let dir = std::env::var_os("SHELFBOT_PDDL_DATA")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/pddl")
        });
    if !dir.is_dir() {
        eprintln!("SKIPPED: no IPC data");
        return None;
    }
    let d = dir.join(dom);
    let p = dir.join(prob);
    Some(load(d.to_str().unwrap(), p.to_str().unwrap()))
}

#[test]
fn adl_and_derived_domains_plan_and_validate() {
    // conditional effects + quantifiers (miconic-simpleadl, miconic-fulladl, assembly),
    // derived predicates (psr-small)
    for (dom, prob) in [
        (
            "miconic-simpleadl/domain.pddl",
            "miconic-simpleadl/s2-0.pddl",
        ),
        ("miconic-fulladl/domain.pddl", "miconic-fulladl/f2-0.pddl"),
        (
            "psr-small/p01-domain.pddl",
            "psr-small/p01-s2-n1-l2-f50.pddl",
        ),
        ("schedule/domain.pddl", "schedule/probschedule-2-0.pddl"),
        (
            "elevators-sat08-strips/domain.pddl",
            "elevators-sat08-strips/p01.pddl",
        ),
    ] {
        let Some((d, p)) = ipc(dom, prob) else { return };
        let r = Planner::new(PlannerConfig::default()).plan(&d, &p).unwrap();
        let PlanOutcome::Found(plan) = r.outcome else {
            panic!("{prob}: {:?}", r.outcome)
        };
        let report = Validator::validate(&d, &p, &plan.steps).unwrap();
        assert!(report.valid, "{prob}: {report}");
    }
}

/// The default lazy greedy search breaks ties first-in-first-out (as Fast Downward);
/// `lifo_ties` switches to last-in-first-out. Both plans are valid; on miconic s10-0 the
/// searches are deterministic and FIFO's plan is far shorter (35 against 166 steps when
/// measured), which is why it is the default.
#[test]
fn lazy_gbfs_tie_breaking_fifo_default_and_lifo_option() {
    let Some((d, p)) = ipc("miconic/domain.pddl", "miconic/s10-0.pddl") else {
        return;
    };
    assert!(!PlannerConfig::default().lifo_ties);
    let mut costs = Vec::new();
    for lifo_ties in [false, true] {
        let r = Planner::new(PlannerConfig {
            lifo_ties,
            ..PlannerConfig::default()
        })
        .plan(&d, &p)
        .unwrap();
        let PlanOutcome::Found(plan) = &r.outcome else {
            panic!("lifo_ties={lifo_ties}: {:?}", r.outcome)
        };
        let report = Validator::validate(&d, &p, &plan.steps).unwrap();
        assert!(report.valid, "lifo_ties={lifo_ties}: {report}");
        costs.push(plan.cost);
    }
    assert!(
        costs[0] < costs[1],
        "FIFO {} vs LIFO {}",
        costs[0],
        costs[1]
    );
}
