//! Landmarks and the landmark-count heuristic: every generated landmark holds at some point of
//! every plan (checked on optimal and greedy plans of IPC tasks), every greedy-necessary
//! ordering holds in the state just before its landmark first becomes true, and the default
//! lama-first-like configuration (`ff+lmcount`) finds plans the `Validator` accepts.

use shelfbot::planner::heuristic::{make, Estimate};
use shelfbot::planner::landmarks::{LandmarkGraph, LmOptions};
use shelfbot::planner::search::{eager, lazy_greedy, Limits, SearchOutcome};
use shelfbot::planner::state::StateSpace;
use shelfbot::planner::{
    ast, ground, parse_domain, parse_problem, GroundTask, PlanOutcome, Planner, PlannerConfig,
    SearchKind, SearchStats, Validator,
};
use std::path::PathBuf;
use std::time::Duration;

fn data() -> Option<PathBuf> {
    let dir = std::env::var_os("SHELFBOT_PDDL_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/pddl"));
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("SKIPPED: no IPC data");
        None
    }
}

fn load(dom: &str, prob: &str) -> Option<(ast::Domain, ast::Problem)> {
    let dir = data()?;
    let (d, p) = (dir.join(dom), dir.join(prob));
    let ds = std::fs::read_to_string(&d).unwrap();
    let ps = std::fs::read_to_string(&p).unwrap();
    Some((
        parse_domain(&ds, d.to_str().unwrap()).unwrap(),
        parse_problem(&ps, p.to_str().unwrap()).unwrap(),
    ))
}

/// The states a plan (operator indices) passes through, the initial state first.
fn trace(task: &GroundTask, plan: &[u32]) -> Vec<Vec<u64>> {
    let sp = StateSpace::new(task);
    let mut s = sp.initial(task);
    let mut out = vec![s.clone()];
    for &o in plan {
        let op = &task.ops[o as usize];
        assert!(
            sp.applicable(&s, op),
            "plan step {} not applicable",
            op.label()
        );
        let mut n = s.clone();
        sp.apply_into(task, &s, op, &mut n);
        s = n;
        out.push(s.clone());
    }
    assert!(sp.is_goal(task, &s), "plan does not reach the goal");
    out
}

fn check_landmarks_on(task: &GroundTask, g: &LandmarkGraph, plan: &[u32], what: &str) {
    let states = trace(task, plan);
    let name = |l: usize| {
        g.disjuncts[l]
            .iter()
            .map(|&f| task.facts[f as usize].to_string())
            .collect::<Vec<_>>()
            .join(" or ")
    };
    for l in 0..g.len() {
        assert_eq!(g.facts[l], g.disjuncts[l][0]);
        let first = states.iter().position(|s| g.holds(l, s));
        let Some(first) = first else {
            panic!("{what}: landmark {} never holds on a plan", name(l));
        };
        if first == 0 {
            continue;
        }
        for &q in &g.parents[l] {
            assert!(
                g.holds(q as usize, &states[first - 1]),
                "{what}: ordering {} -> {} violated",
                name(q as usize),
                name(l)
            );
        }
    }
}

#[test]
fn landmarks_hold_on_every_plan_found() {
    let cases = [
        ("blocks/domain.pddl", "blocks/probBLOCKS-5-0.pddl"),
        ("gripper/domain.pddl", "gripper/prob02.pddl"),
        (
            "logistics00/domain.pddl",
            "logistics00/probLOGISTICS-5-0.pddl",
        ),
        ("miconic/domain.pddl", "miconic/s4-0.pddl"),
        ("depot/domain.pddl", "depot/p01.pddl"),
        (
            "psr-small/p03-domain.pddl",
            "psr-small/p03-s7-n1-l3-f70.pddl",
        ),
        (
            "miconic-simpleadl/domain.pddl",
            "miconic-simpleadl/s3-0.pddl",
        ),
    ];
    let mut total = 0;
    let mut disjunctive = 0;
    for (dom, prob) in cases {
        let Some((d, p)) = load(dom, prob) else {
            return;
        };
        let task = ground(&d, &p, Default::default()).unwrap();
        let g = LandmarkGraph::generate(&task, Duration::from_secs(10));
        assert!(!g.truncated);
        let disj = LmOptions {
            disjunctive: true,
            ..LmOptions::default()
        };
        let gd = LandmarkGraph::generate_with(&task, Duration::from_secs(10), disj);
        assert!(!gd.truncated);
        disjunctive += gd.disjuncts.iter().filter(|d| d.len() > 1).count();
        // every goal fact is a landmark
        for &f in &task.goal_pos {
            let l = g.facts.iter().position(|&x| x == f).expect("goal landmark");
            assert!(g.is_goal[l]);
        }
        total += g.len();
        assert!(g.disjuncts.iter().all(|d| d.len() == 1));
        for (name, plan) in [
            ("A* lmcut", {
                let mut h = make("lmcut", &task, false).unwrap();
                eager(
                    &task,
                    h.as_mut(),
                    1.0,
                    1.0,
                    true,
                    &Limits::default(),
                    &mut SearchStats::default(),
                )
            }),
            ("lazy ff", {
                let mut h = make("ff", &task, true).unwrap();
                lazy_greedy(
                    &task,
                    h.as_mut(),
                    true,
                    true,
                    &Limits::default(),
                    &mut SearchStats::default(),
                )
            }),
        ] {
            let SearchOutcome::Plan(ops) = plan else {
                panic!("{prob} {name}: no plan")
            };
            check_landmarks_on(&task, &g, &ops, &format!("{prob} {name}"));
            check_landmarks_on(&task, &gd, &ops, &format!("{prob} {name} (disjunctive)"));
        }
    }
    // more than the goals alone: backchaining found causal landmarks
    assert!(total > 60, "{total} landmarks");
    // and disjunctive landmarks (RHW), which hold on every plan too
    assert!(disjunctive > 0, "{disjunctive} disjunctive landmarks");
}

#[test]
fn lmcount_counts_unreached_and_required_again() {
    // a -x-> b -y-> c, goal (c) and (a); y deletes a
    let d = parse_domain(
        "(define (domain t) (:predicates (a) (b) (c))
          (:action x :parameters () :precondition (a) :effect (b))
          (:action y :parameters () :precondition (b) :effect (and (c) (not (a))))
          (:action z :parameters () :precondition (c) :effect (a)))",
        "t.pddl",
    )
    .unwrap();
    let p = parse_problem(
        "(define (problem q) (:domain t) (:init (a)) (:goal (and (c) (a))))",
        "q.pddl",
    )
    .unwrap();
    let task = ground(&d, &p, Default::default()).unwrap();
    let sp = StateSpace::new(&task);
    let s0 = sp.initial(&task);
    let mut h = make("lmcount", &task, true).unwrap();
    let w = h.path_words();
    assert!(w > 0);
    let mut r0 = vec![0; w];
    h.init_path(&s0, &mut r0);
    // b and c not reached; a reached and true
    let mut pref = Vec::new();
    assert_eq!(
        h.estimate_path(&s0, &r0, Some(&mut pref)),
        Estimate::Value(2.0)
    );
    let label = |o: u32| task.ops[o as usize].label();
    assert_eq!(pref.iter().map(|&o| label(o)).collect::<Vec<_>>(), ["(x)"]);
    let step = |name: &str, s: &Vec<u64>| {
        let o = task.ops.iter().position(|o| o.action == name).unwrap();
        let mut n = s.clone();
        sp.apply_into(&task, s, &task.ops[o], &mut n);
        n
    };
    let s1 = step("x", &s0);
    let mut r1 = vec![0; w];
    h.progress_path(&r0, &s1, &mut r1);
    assert_eq!(h.estimate_path(&s1, &r1, None), Estimate::Value(1.0));
    let s2 = step("y", &s1);
    let mut r2 = vec![0; w];
    h.progress_path(&r1, &s2, &mut r2);
    // everything reached, but the goal a is false again: required again
    let mut pref = Vec::new();
    assert_eq!(
        h.estimate_path(&s2, &r2, Some(&mut pref)),
        Estimate::Value(1.0)
    );
    assert_eq!(pref.iter().map(|&o| label(o)).collect::<Vec<_>>(), ["(z)"]);
    let s3 = step("z", &s2);
    let mut r3 = vec![0; w];
    h.progress_path(&r2, &s3, &mut r3);
    assert_eq!(h.estimate_path(&s3, &r3, None), Estimate::Value(0.0));
}

fn solve_default(dom: &str, prob: &str) {
    let Some((d, p)) = load(dom, prob) else {
        return;
    };
    let r = Planner::new(PlannerConfig {
        timeout: Some(Duration::from_secs(120)),
        ..PlannerConfig::default()
    })
    .plan(&d, &p)
    .unwrap();
    let PlanOutcome::Found(plan) = r.outcome else {
        panic!("{prob}: {:?}", r.outcome)
    };
    let report = Validator::validate(&d, &p, &plan.steps).unwrap();
    assert!(report.valid, "{prob}: {report}");
    assert_eq!(report.cost, plan.cost);
}

#[test]
fn default_ff_lmcount_plans_validate() {
    for (dom, prob) in [
        ("blocks/domain.pddl", "blocks/probBLOCKS-9-0.pddl"),
        (
            "logistics00/domain.pddl",
            "logistics00/probLOGISTICS-9-0.pddl",
        ),
        ("depot/domain.pddl", "depot/p02.pddl"),
        ("driverlog/domain.pddl", "driverlog/p03.pddl"),
        ("rovers/domain.pddl", "rovers/p03.pddl"),
        ("satellite/domain.pddl", "satellite/p03-pfile3.pddl"),
        ("zenotravel/domain.pddl", "zenotravel/p03.pddl"),
        (
            "elevators-sat08-strips/domain.pddl",
            "elevators-sat08-strips/p02.pddl",
        ),
        ("miconic-fulladl/domain.pddl", "miconic-fulladl/f3-0.pddl"),
        (
            "psr-small/p05-domain.pddl",
            "psr-small/p05-s9-n1-l4-f30.pddl",
        ),
        ("schedule/domain.pddl", "schedule/probschedule-3-0.pddl"),
        ("freecell/domain.pddl", "freecell/p01.pddl"),
        // timed out before negative conditions and negated axioms entered the relaxation
        ("assembly/domain.pddl", "assembly/prob01.pddl"),
        (
            "optical-telegraphs/domain.pddl",
            "optical-telegraphs/p01-opt2.pddl",
        ),
        ("schedule/domain.pddl", "schedule/probschedule-10-0.pddl"),
    ] {
        solve_default(dom, prob);
    }
}

#[test]
fn lmcount_alone_with_every_greedy_search() {
    let Some((d, p)) = load(
        "logistics00/domain.pddl",
        "logistics00/probLOGISTICS-6-0.pddl",
    ) else {
        return;
    };
    for search in [SearchKind::Gbfs, SearchKind::LazyGbfs, SearchKind::Wastar] {
        let r = Planner::new(PlannerConfig {
            search,
            heuristic: "lmcount".into(),
            ..PlannerConfig::default()
        })
        .plan(&d, &p)
        .unwrap();
        let PlanOutcome::Found(plan) = r.outcome else {
            panic!("{search:?}: {:?}", r.outcome)
        };
        assert!(
            Validator::validate(&d, &p, &plan.steps).unwrap().valid,
            "{search:?}"
        );
    }
    // several heuristics only with lazy-gbfs
    let e = Planner::new(PlannerConfig {
        search: SearchKind::Gbfs,
        heuristic: "ff+lmcount".into(),
        ..PlannerConfig::default()
    })
    .plan(&d, &p)
    .unwrap_err();
    assert!(e.to_string().contains("lazy-gbfs"), "{e}");
}

/// No two facts of one mutex group hold in any state of the plans found (depot, blocks,
/// logistics, gripper, satellite), and the groups include the ones a reader expects.
#[test]
fn mutex_groups_are_sound_on_plans_found() {
    use shelfbot::planner::mutex::MutexGroups;
    let cases = [
        ("blocks/domain.pddl", "blocks/probBLOCKS-6-0.pddl"),
        ("gripper/domain.pddl", "gripper/prob03.pddl"),
        (
            "logistics00/domain.pddl",
            "logistics00/probLOGISTICS-6-0.pddl",
        ),
        ("depot/domain.pddl", "depot/p02.pddl"),
        ("satellite/domain.pddl", "satellite/p03-pfile3.pddl"),
        // communicating deletes and adds (channel_free ?l): not a balancing delete
        ("rovers/domain.pddl", "rovers/p05.pddl"),
    ];
    for (dom, prob) in cases {
        let Some((d, p)) = load(dom, prob) else {
            return;
        };
        let task = ground(&d, &p, Default::default()).unwrap();
        let mx = MutexGroups::new(&task);
        assert!(
            !mx.invariants
                .iter()
                .any(|i| i.contains("channel_free/0+") || i.contains("+channel_free/0")),
            "{prob}: {:?}",
            mx.invariants
        );
        assert!(!mx.groups.is_empty(), "{prob}: no mutex group");
        let mut h = make("ff", &task, true).unwrap();
        let mut stats = SearchStats::default();
        let SearchOutcome::Plan(plan) = lazy_greedy(
            &task,
            h.as_mut(),
            true,
            false,
            &Limits::default(),
            &mut stats,
        ) else {
            panic!("{prob}: no plan");
        };
        for s in trace(&task, &plan) {
            for g in &mx.groups {
                let n = g
                    .iter()
                    .filter(|&&f| shelfbot::planner::state::holds(&s, f))
                    .count();
                assert!(
                    n <= 1,
                    "{prob}: {n} facts of one group hold: {:?}",
                    mx.invariants
                );
            }
        }
    }
    // logistics: a package is at one place or in one vehicle
    let Some((d, p)) = load(
        "logistics00/domain.pddl",
        "logistics00/probLOGISTICS-4-0.pddl",
    ) else {
        return;
    };
    let task = ground(&d, &p, Default::default()).unwrap();
    let mx = MutexGroups::new(&task);
    let fact = |s: &str| {
        task.facts
            .iter()
            .position(|f| f.to_string() == s)
            .unwrap_or_else(|| panic!("no fact {s}")) as u32
    };
    let (at, in_truck) = (fact("(at obj11 pos1)"), fact("(in obj11 tru1)"));
    assert!(mx.mutex(at, in_truck), "{:?}", mx.invariants);
    assert!(mx.mutex(fact("(at tru1 pos1)"), fact("(at tru1 apt1)")));
    assert!(!mx.mutex(at, fact("(at obj12 pos1)")));
}

/// A goal whose every achiever deletes another goal is reasonably ordered before it, and the
/// landmark count does not count the other goal as reached while the first is not.
#[test]
fn reasonable_orderings_delay_a_goal_reached_too_early() {
    // make-a adds a and deletes b; make-b adds b; goals a and b
    let d = parse_domain(
        "(define (domain t) (:predicates (a) (b))
          (:action make-a :parameters () :precondition (and) :effect (and (a) (not (b))))
          (:action make-b :parameters () :precondition (and) :effect (b)))",
        "t.pddl",
    )
    .unwrap();
    let p = parse_problem(
        "(define (problem q) (:domain t) (:init) (:goal (and (a) (b))))",
        "q.pddl",
    )
    .unwrap();
    let task = ground(&d, &p, Default::default()).unwrap();
    let opts = LmOptions {
        reasonable: true,
        ..LmOptions::default()
    };
    let g = LandmarkGraph::generate_with(&task, Duration::from_secs(10), opts);
    let lm = |name: &str| {
        (0..g.len())
            .find(|&l| task.facts[g.facts[l] as usize].predicate == name)
            .unwrap()
    };
    let (la, lb) = (lm("a"), lm("b"));
    assert_eq!(g.reasonable_parents[lb], [la as u32]);
    assert!(g.reasonable_parents[la].is_empty());
    let sp = StateSpace::new(&task);
    let s0 = sp.initial(&task);
    let step = |name: &str, s: &Vec<u64>| {
        let o = task.ops.iter().position(|o| o.action == name).unwrap();
        let mut n = s.clone();
        sp.apply_into(&task, s, &task.ops[o], &mut n);
        n
    };
    for (name, after_b) in [("lmcount", 1.0), ("lmcount-reasonable", 2.0)] {
        let mut h = make(name, &task, true).unwrap();
        let w = h.path_words();
        let mut r0 = vec![0; w];
        h.init_path(&s0, &mut r0);
        assert_eq!(h.estimate_path(&s0, &r0, None), Estimate::Value(2.0));
        // b first: reached without reasonable orderings, not with them
        let s1 = step("make-b", &s0);
        let mut r1 = vec![0; w];
        h.progress_path(&r0, &s1, &mut r1);
        assert_eq!(
            h.estimate_path(&s1, &r1, None),
            Estimate::Value(after_b),
            "{name}"
        );
        // then a (deleting b), then b again
        let s2 = step("make-a", &s1);
        let mut r2 = vec![0; w];
        h.progress_path(&r1, &s2, &mut r2);
        assert_eq!(
            h.estimate_path(&s2, &r2, None),
            Estimate::Value(1.0),
            "{name}"
        );
        let s3 = step("make-b", &s2);
        let mut r3 = vec![0; w];
        h.progress_path(&r2, &s3, &mut r3);
        assert_eq!(
            h.estimate_path(&s3, &r3, None),
            Estimate::Value(0.0),
            "{name}"
        );
    }
    // combinations by name, and no preferred operators with `nopref`
    let h = make("lmcount-disj-reasonable-nopref", &task, true).unwrap();
    assert!(!h.properties().preferred_operators);
    assert!(make("lmcount-bogus", &task, true).is_err());
}
