//! `Validator::validate` checks plans on the lifted actions (no grounding). On plans and
//! mutated plans (steps dropped, swapped, repeated, arguments changed) of several domains it
//! agrees with the grounded check (`Validator::validate_with` on a `Simulator`): the same
//! verdict, the same failing step, the same unmet literals and the same cost.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use shelfbot::planner::{
    ast, parse_domain, parse_problem, PlanOutcome, PlanStep, Planner, PlannerConfig, Simulator,
    Validator,
};

fn data(f: &str) -> Option<String> {
    let dir = std::env::var_os("SHELFBOT_PDDL_DATA")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/pddl")
        });
    std::fs::read_to_string(dir.join(f)).ok()
}

/// (name, domain, problem) of the tasks compared: the retail domains always, IPC tasks with
/// conditional effects, quantifiers, negative preconditions and action costs when the shared
/// data is there.
fn tasks() -> Vec<(String, ast::Domain, ast::Problem)> {
    let mut src: Vec<(String, String, String)> = vec![(
        "retail".into(),
        std::fs::read_to_string("domains/retail.pddl").unwrap(),
        std::fs::read_to_string("domains/retail-example.pddl").unwrap(),
    )];
    for (d, p) in [
        ("blocks/domain.pddl", "blocks/probBLOCKS-5-0.pddl"),
        (
            "miconic-simpleadl/domain.pddl",
            "miconic-simpleadl/s3-0.pddl",
        ),
        (
            "elevators-sat08-strips/domain.pddl",
            "elevators-sat08-strips/p01.pddl",
        ),
        ("assembly/domain.pddl", "assembly/prob01.pddl"),
        ("gripper/domain.pddl", "gripper/prob02.pddl"),
    ] {
        if let (Some(ds), Some(ps)) = (data(d), data(p)) {
            src.push((p.into(), ds, ps));
        }
    }
    src.into_iter()
        .map(|(n, d, p)| {
            let dd = parse_domain(&d, &n).unwrap();
            let pp = parse_problem(&p, &n).unwrap();
            (n, dd, pp)
        })
        .collect()
}

fn plan(d: &ast::Domain, p: &ast::Problem) -> Option<Vec<PlanStep>> {
    let r = Planner::new(PlannerConfig::default()).plan(d, p).ok()?;
    match r.outcome {
        PlanOutcome::Found(plan) => Some(plan.steps),
        _ => None,
    }
}

fn same_verdict(
    name: &str,
    d: &ast::Domain,
    p: &ast::Problem,
    sim: &Simulator,
    steps: &[PlanStep],
) {
    let lifted = Validator::validate(d, p, steps).unwrap();
    let grounded = Validator::validate_with(sim, steps);
    assert_eq!(
        lifted.valid, grounded.valid,
        "{name}: {lifted} / {grounded}"
    );
    assert_eq!(
        lifted.failed_step, grounded.failed_step,
        "{name}: {lifted} / {grounded}"
    );
    assert_eq!(lifted.cost, grounded.cost, "{name}");
    if lifted.failed_step.is_none() {
        assert_eq!(lifted.unmet_goals, grounded.unmet_goals, "{name}");
    } else if !grounded.unmet.iter().any(|u| u.contains("unreachable")) {
        // the grounded check names "(unreachable ground action)" where the lifted one can
        // name the precondition that fails
        assert_eq!(lifted.unmet, grounded.unmet, "{name}");
    }
}

#[test]
fn found_plans_are_valid_both_ways() {
    for (name, d, p) in tasks() {
        let Some(steps) = plan(&d, &p) else { continue };
        let sim = Simulator::new(&d, &p).unwrap();
        let lifted = Validator::validate(&d, &p, &steps).unwrap();
        assert!(lifted.valid, "{name}: {lifted}");
        same_verdict(&name, &d, &p, &sim, &steps);
        same_verdict(&name, &d, &p, &sim, &[]);
    }
}

#[derive(Debug, Clone)]
enum Mutation {
    Drop(usize),
    Swap(usize, usize),
    Repeat(usize),
    Arg(usize, usize, usize),
    Unknown(usize),
}

fn apply(steps: &[PlanStep], objects: &[String], m: &Mutation) -> Vec<PlanStep> {
    let mut v = steps.to_vec();
    let n = v.len().max(1);
    match *m {
        Mutation::Drop(i) => {
            if !v.is_empty() {
                v.remove(i % n);
            }
        }
        Mutation::Swap(i, j) => {
            if !v.is_empty() {
                v.swap(i % n, j % n);
            }
        }
        Mutation::Repeat(i) => {
            if let Some(s) = v.get(i % n).cloned() {
                v.insert(i % n, s);
            }
        }
        Mutation::Arg(i, a, o) => {
            if let Some(s) = v.get_mut(i % n)
                && !s.args.is_empty()
                && !objects.is_empty()
            {
                let k = a % s.args.len();
                s.args[k] = objects[o % objects.len()].clone();
            }
        }
        Mutation::Unknown(i) => {
            if let Some(s) = v.get_mut(i % n) {
                s.action = format!("{}-x", s.action);
            }
        }
    }
    v
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::Drop),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::Swap(a, b)),
        any::<usize>().prop_map(Mutation::Repeat),
        (any::<usize>(), any::<usize>(), any::<usize>())
            .prop_map(|(a, b, c)| Mutation::Arg(a, b, c)),
        any::<usize>().prop_map(Mutation::Unknown),
    ]
}

#[test]
fn mutated_plans_get_the_same_verdict_both_ways() {
    for (name, d, p) in tasks() {
        let Some(steps) = plan(&d, &p) else { continue };
        let sim = Simulator::new(&d, &p).unwrap();
        let objects: Vec<String> = p.objects.iter().map(|o| o.name.name.clone()).collect();
        let mut runner = TestRunner::new(Config {
            cases: 48,
            failure_persistence: None,
            rng_seed: RngSeed::Fixed(7),
            ..Config::default()
        });
        runner
            .run(&proptest::collection::vec(mutation(), 1..4), |ms| {
                let mut v = steps.clone();
                for m in &ms {
                    v = apply(&v, &objects, m);
                }
                same_verdict(&name, &d, &p, &sim, &v);
                Ok(())
            })
            .unwrap();
    }
}
