//! Issue 20: the portfolio fallback. The default configuration (lazy greedy search
//! alternating h_FF and the landmark count) switches to lama-first's pair (h_FF and the
//! landmark count with disjunctive landmarks, preferred operators from h_FF alone) when
//! it has gone `stall_expansions` expansions without a new best heuristic value: counted in
//! expansions, so the switch is deterministic; the counters of both searches add up in one
//! `SearchStats`, and the plan says which configuration found it.

use shelfbot::planner::search::{lazy_greedy, lazy_greedy_multi, Limits, SearchOutcome};
use shelfbot::planner::{
    ground, heuristic::make, parse_domain, parse_problem, PlanOutcome, PlanResult, Planner,
    PlannerConfig, SearchStats, Validator,
};

fn load() -> (
    shelfbot::planner::ast::Domain,
    shelfbot::planner::ast::Problem,
) {
    let root = env!("CARGO_MANIFEST_DIR");
    let d = std::fs::read_to_string(format!("{root}/domains/retail.pddl")).unwrap();
    let p =
        std::fs::read_to_string(format!("{root}/tests/fixtures/planner/retail-many.pddl")).unwrap();
    (
        parse_domain(&d, "retail.pddl").unwrap(),
        parse_problem(&p, "retail-many.pddl").unwrap(),
    )
}

fn plan_with(stall: Option<u64>, heuristic: &str) -> PlanResult {
    let (d, p) = load();
    let r = Planner::new(PlannerConfig {
        stall_expansions: stall,
        heuristic: heuristic.into(),
        ..PlannerConfig::default()
    })
    .plan(&d, &p)
    .unwrap();
    let PlanOutcome::Found(plan) = &r.outcome else {
        panic!("no plan: {:?}", r.outcome)
    };
    assert!(Validator::validate(&d, &p, &plan.steps).unwrap().valid);
    r
}

fn found_by(s: &SearchStats) -> &str {
    &s.improvements.last().unwrap().config
}

#[test]
fn the_default_switches_to_the_fallback_exactly_past_its_longest_stall() {
    let plain = plan_with(None, "ff+lmcount");
    let longest = plain.stats.longest_stall;
    assert!(longest >= 2, "the fixture has a stall: {longest}");
    assert_eq!(found_by(&plain.stats), "lazy-gbfs(ff+lmcount)");
    // a limit at the longest stall changes nothing
    let at = plan_with(Some(longest), "ff+lmcount");
    assert_eq!(at.stats.expanded, plain.stats.expanded);
    assert_eq!(found_by(&at.stats), "lazy-gbfs(ff+lmcount)");
    assert_eq!(at.outcome, plain.outcome);
    // one below it switches, and the counters are those of both searches
    let below = plan_with(Some(longest - 1), "ff+lmcount");
    let fallback = shelfbot::planner::anytime::FALLBACK.1;
    assert_eq!(found_by(&below.stats), format!("lazy-gbfs({fallback})"));
    let ff = plan_with(None, fallback);
    assert_eq!(found_by(&ff.stats), format!("lazy-gbfs({fallback})"));
    assert!(
        below.stats.expanded > ff.stats.expanded,
        "{} vs {}",
        below.stats.expanded,
        ff.stats.expanded
    );
    assert!(below.stats.evaluated > ff.stats.evaluated);
    // the fallback searches from scratch: its plan is its own
    assert_eq!(below.outcome, ff.outcome);
    // deterministic: the same run again gives the same counts
    assert_eq!(
        plan_with(Some(longest - 1), "ff+lmcount").stats.expanded,
        below.stats.expanded
    );
    // the default stall limit is far above this fixture's
    assert_eq!(
        PlannerConfig::default().stall_expansions,
        Some(shelfbot::planner::anytime::STALL_EXPANSIONS)
    );
}

#[test]
fn one_heuristic_alone_or_the_fallback_itself_never_switches() {
    let r = plan_with(Some(1), "ff");
    assert_eq!(found_by(&r.stats), "lazy-gbfs(ff)");
    assert_eq!(r.stats.expanded, plan_with(None, "ff").stats.expanded);
    let fallback = shelfbot::planner::anytime::FALLBACK.1;
    let r = plan_with(Some(1), fallback);
    assert_eq!(found_by(&r.stats), format!("lazy-gbfs({fallback})"));
    assert_eq!(r.stats.expanded, plan_with(None, fallback).stats.expanded);
}

#[test]
fn lazy_search_reports_a_stall_after_the_limit() {
    let (d, p) = load();
    let task = ground(&d, &p, Default::default()).unwrap();
    let mut stats = SearchStats::default();
    let mut h = make("ff", &task, true).unwrap();
    let free = lazy_greedy(
        &task,
        h.as_mut(),
        true,
        false,
        &Limits::default(),
        &mut stats,
    );
    assert!(matches!(free, SearchOutcome::Plan(_)));
    let longest = stats.longest_stall;
    assert!(longest >= 2);
    let mut stats = SearchStats::default();
    let limits = Limits {
        stall_expansions: Some(longest - 1),
        ..Limits::default()
    };
    let mut h = make("ff", &task, true).unwrap();
    let out = lazy_greedy(&task, h.as_mut(), true, false, &limits, &mut stats);
    assert_eq!(out, SearchOutcome::Stalled);
    assert_eq!(stats.longest_stall, longest - 1);
}

/// Issue 20, held-out IPC domain child-snack (IPC 2014; a 15-child task generated in its
/// style): the default makes no heuristic progress from the start (the landmark count's
/// preferred operators mislead it), and the fallback, lama-first's pair with preferred
/// operators from h_FF alone, solves it at once.
#[test]
fn a_stalled_default_is_rescued_by_lama_firsts_pair_on_child_snack() {
    let root = env!("CARGO_MANIFEST_DIR");
    let read =
        |f: &str| std::fs::read_to_string(format!("{root}/tests/fixtures/planner/{f}")).unwrap();
    let d = parse_domain(&read("childsnack-domain.pddl"), "childsnack-domain.pddl").unwrap();
    let p = parse_problem(&read("childsnack-g15.pddl"), "childsnack-g15.pddl").unwrap();
    let stall = 5_000;
    let r = Planner::new(PlannerConfig {
        stall_expansions: Some(stall),
        ..PlannerConfig::default()
    })
    .plan(&d, &p)
    .unwrap();
    let PlanOutcome::Found(plan) = &r.outcome else {
        panic!("no plan: {:?}", r.outcome)
    };
    assert!(Validator::validate(&d, &p, &plan.steps).unwrap().valid);
    let fallback = shelfbot::planner::anytime::FALLBACK.1;
    assert_eq!(found_by(&r.stats), format!("lazy-gbfs({fallback})"));
    // the switch came after `stall` expansions, and the fallback needed few more
    assert!(
        r.stats.expanded > stall && r.stats.expanded < stall + 5_000,
        "{}",
        r.stats.expanded
    );
    // the default alone is stalled at that point
    let task = ground(&d, &p, Default::default()).unwrap();
    let mut stats = SearchStats::default();
    let mut ff = make("ff", &task, true).unwrap();
    let mut lm = make("lmcount", &task, true).unwrap();
    let limits = Limits {
        stall_expansions: Some(stall),
        ..Limits::default()
    };
    let out = lazy_greedy_multi(
        &task,
        &mut [ff.as_mut(), lm.as_mut()],
        true,
        false,
        &limits,
        &mut stats,
    );
    assert_eq!(out, SearchOutcome::Stalled);
}
