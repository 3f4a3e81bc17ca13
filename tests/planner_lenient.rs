//! Issue 20: what Fast Downward's translator accepts, `check` accepts, with a warning where the
//! input is sloppy but has a meaning. One regression test per relaxed rule; each also checks
//! the meaning the input is given (by planning on it) and, where the rule stays an error, that
//! it does.

use shelfbot::planner::{
    check_files, parse_domain, parse_problem, PddlError, PlanOutcome, Planner, PlannerConfig,
    Validator,
};

/// A small typed domain: move a box from `at` to `done`. `{preds}`, `{types}`, `{extra}` and
/// `{reqs}` are replaced by the tests.
const DOMAIN: &str = "(define (domain t) (:requirements :strips :typing{reqs})
  (:types box{types})
  (:predicates (at ?x - box) (done ?x - box){preds})
  (:action mv :parameters (?x - box) :precondition (at ?x)
    :effect (and (done ?x) (not (at ?x)))){extra})";

fn domain(reqs: &str, types: &str, preds: &str, extra: &str) -> String {
    DOMAIN
        .replace("{reqs}", reqs)
        .replace("{types}", types)
        .replace("{preds}", preds)
        .replace("{extra}", extra)
}

fn problem(reqs: &str, objects: &str, init: &str, goal: &str) -> String {
    format!(
        "(define (problem p) (:domain t) {reqs}\n  (:objects {objects})\n  (:init {init})\n  (:goal {goal}))"
    )
}

/// Every diagnostic of the pair, which must hold no error.
fn warnings(d: &str, p: &str) -> Vec<PddlError> {
    let diags = check_files(d, "d.pddl", Some((p, "p.pddl")));
    assert!(
        diags.iter().all(|x| x.is_warning()),
        "{:?}",
        diags.iter().map(|x| x.to_string()).collect::<Vec<_>>()
    );
    diags
}

/// The one warning whose message contains `msg`.
fn one<'a>(diags: &'a [PddlError], msg: &str) -> &'a PddlError {
    let w: Vec<_> = diags.iter().filter(|x| x.message().contains(msg)).collect();
    assert_eq!(
        w.len(),
        1,
        "no single `{msg}` in {:?}",
        diags.iter().map(|x| x.to_string()).collect::<Vec<_>>()
    );
    w[0]
}

/// Plans with the default configuration and validates the plan; the plan's steps.
fn plan(d: &str, p: &str) -> Option<Vec<String>> {
    let dd = parse_domain(d, "d.pddl").unwrap();
    let pp = parse_problem(p, "p.pddl").unwrap();
    let r = Planner::new(PlannerConfig::default())
        .plan(&dd, &pp)
        .unwrap();
    match r.outcome {
        PlanOutcome::Found(plan) => {
            let v = Validator::validate(&dd, &pp, &plan.steps).unwrap();
            assert!(v.valid, "{v:?}");
            Some(plan.steps.iter().map(|s| s.to_string()).collect())
        }
        _ => None,
    }
}

#[test]
fn unknown_and_unsupported_requirements_are_warnings() {
    let d = domain(" :foo-bar :durative-actions", "", "", "");
    let p = problem(
        "(:requirements :Strange)",
        "b1 - box",
        "(at b1)",
        "(done b1)",
    );
    let diags = warnings(&d, &p);
    let w = one(&diags, "unknown requirement `:foo-bar`");
    assert_eq!((w.line(), w.column()), (1, 51), "{w}");
    assert!(w.to_string().starts_with("d.pddl:1:51: warning: "), "{w}");
    one(&diags, "requirement `:durative-actions` is not supported");
    let w = one(&diags, "unknown requirement `:strange`");
    assert!(w.to_string().starts_with("p.pddl:1:48: warning: "), "{w}");
    assert_eq!(plan(&d, &p).unwrap(), vec!["(mv b1)"]);
    // the feature itself stays an error where it is used
    let e = parse_domain(
        &domain(" :durative-actions", "", "", "\n  (:durative-action a)"),
        "d.pddl",
    )
    .unwrap_err();
    assert!(
        e.message().contains("not supported: durative actions"),
        "{e}"
    );
}

#[test]
fn a_predicate_declared_twice_alike_is_a_warning_and_the_last_holds() {
    let d = domain("", "", " (at ?y - box)", "");
    let p = problem("", "b1 - box", "(at b1)", "(done b1)");
    let diags = warnings(&d, &p);
    let w = one(
        &diags,
        "predicate `at` is declared twice; the last declaration holds",
    );
    assert_eq!((w.line(), w.column()), (3, 47), "{w}");
    assert_eq!(plan(&d, &p).unwrap(), vec!["(mv b1)"]);
    // with another number of parameters, atoms of one of them cannot be read: an error
    let e = parse_domain(&domain("", "", " (at ?y ?z - box)", ""), "d.pddl").unwrap_err();
    assert!(e.message().contains("with 1 and 2 parameters"), "{e}");
}

#[test]
fn a_function_declared_twice_alike_is_a_warning() {
    let d = domain(
        " :action-costs",
        "",
        ")\n  (:functions (total-cost) - number (total-cost) - number",
        "",
    );
    let d = d.replace("(not (at ?x)))", "(not (at ?x)) (increase (total-cost) 3))");
    let p = problem(
        "",
        "b1 - box",
        "(at b1) (= (total-cost) 0)",
        "(done b1))\n  (:metric minimize (total-cost)",
    );
    let diags = warnings(&d, &p);
    one(&diags, "function `total-cost` is declared twice");
    let dd = parse_domain(&d, "d.pddl").unwrap();
    let pp = parse_problem(&p, "p.pddl").unwrap();
    let r = Planner::new(PlannerConfig::default())
        .plan(&dd, &pp)
        .unwrap();
    let PlanOutcome::Found(plan) = r.outcome else {
        panic!("{:?}", r.outcome)
    };
    assert_eq!(plan.cost, 3.0);
}

#[test]
fn an_action_declared_twice_the_same_is_a_warning_a_different_one_an_error() {
    let same = "\n  (:action mv :parameters (?x - box) :precondition (at ?x)
    :effect (and (done ?x) (not (at ?x))))";
    let d = domain("", "", "", same);
    let p = problem("", "b1 - box", "(at b1)", "(done b1)");
    let diags = warnings(&d, &p);
    let w = one(&diags, "action `mv` is declared twice, the same both times");
    assert_eq!(w.line(), 6, "{w}");
    assert_eq!(plan(&d, &p).unwrap(), vec!["(mv b1)"]);
    let other = "\n  (:action mv :parameters (?x - box) :precondition (done ?x) :effect (at ?x))";
    let e = parse_domain(&domain("", "", "", other), "d.pddl").unwrap_err();
    assert!(e.message().contains("declared twice, differently"), "{e}");
    assert_eq!(e.line(), 6, "{e}");
}

/// Fast Downward does not type atoms: an argument of another type than the predicate's
/// parameter is a warning, and the atom means what it says (true where the initial state or
/// an effect makes it so).
#[test]
fn arguments_of_the_wrong_type_are_warnings_and_keep_their_meaning() {
    let d = domain(
        "",
        " thing",
        "",
        "\n  (:action mvt :parameters (?x - thing) :precondition (at ?x)
    :effect (and (done ?x) (not (at ?x))))",
    );
    let p = problem(
        "",
        "b1 - box t1 - thing",
        "(at b1) (at t1)",
        "(and (done t1) (done b1))",
    );
    let diags = warnings(&d, &p);
    // the action's three atoms and the problem's init and goal atoms of `t1`
    let wrong: Vec<_> = diags
        .iter()
        .filter(|x| x.message().contains("of type `thing` does not fit"))
        .collect();
    assert_eq!(wrong.len(), 5, "{diags:?}");
    let mut steps = plan(&d, &p).unwrap();
    steps.sort();
    assert_eq!(steps, vec!["(mv b1)", "(mvt t1)"]);
}

#[test]
fn an_undeclared_parameter_type_is_a_warning_and_binds_nothing() {
    let d = domain(
        "",
        "",
        "",
        "\n  (:action skip :parameters (?x - crate) :precondition (at ?x) :effect (done ?x))",
    );
    let p = problem("", "b1 - box", "(at b1)", "(done b1)");
    let diags = warnings(&d, &p);
    let w = one(&diags, "undeclared type `crate`");
    assert_eq!((w.line(), w.column()), (6, 35), "{w}");
    // `skip` has no ground operator: the plan moves the box
    assert_eq!(plan(&d, &p).unwrap(), vec!["(mv b1)"]);
    // an object of an undeclared type has no meaning: an error
    let d = domain("", "", "", "");
    let p = problem("", "b1 - box c1 - crate", "(at b1)", "(done b1)");
    let diags = check_files(&d, "d.pddl", Some((&p, "p.pddl")));
    assert!(
        diags
            .iter()
            .any(|x| !x.is_warning() && x.message().contains("undeclared type `crate`")),
        "{diags:?}"
    );
}

/// `(at 1)` is the fact `at` of an object named `1`, not a timed initial literal.
#[test]
fn an_object_named_by_a_number_is_not_a_timed_literal() {
    let d = domain("", "", "", "");
    let p = problem(
        "",
        "1 b-1 - box",
        "(at 1) (at b-1)",
        "(and (done 1) (done b-1))",
    );
    warnings(&d, &p);
    let mut steps = plan(&d, &p).unwrap();
    steps.sort();
    assert_eq!(steps, vec!["(mv 1)", "(mv b-1)"]);
    let til = problem("", "b1 - box", "(at b1) (at 10 (at b1))", "(done b1)");
    let e = parse_problem(&til, "p.pddl").unwrap_err();
    assert!(e.message().contains("timed initial literals"), "{e}");
}

/// Accepted before issue 20 and kept: an object named like a type, a constant named like a
/// type, and a problem repeating a constant of the domain with a fitting type.
#[test]
fn objects_named_like_types_and_repeated_constants_are_accepted() {
    let d = domain("", "", "", "");
    let p = problem("", "box - box", "(at box)", "(done box)");
    assert!(warnings(&d, &p).is_empty());
    assert_eq!(plan(&d, &p).unwrap(), vec!["(mv box)"]);
    let dc = d.replace("(:predicates", "(:constants b1 - box)\n  (:predicates");
    let p = problem("", "b1 - box", "(at b1)", "(done b1)");
    assert!(warnings(&dc, &p).is_empty());
    assert_eq!(plan(&dc, &p).unwrap(), vec!["(mv b1)"]);
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
    /// Any requirement flag parses; one `check` does not know is a warning at its place.
    #[test]
    fn any_requirement_flag_parses(flag in "[a-zA-Z][a-zA-Z0-9-]{0,20}") {
        let d = domain(&format!(" :{flag}"), "", "", "");
        let p = problem("", "b1 - box", "(at b1)", "(done b1)");
        let diags = warnings(&d, &p);
        for w in &diags {
            proptest::prop_assert_eq!((w.line(), w.column()), (1, 51));
        }
        proptest::prop_assert!(diags.len() <= 1);
    }
}
