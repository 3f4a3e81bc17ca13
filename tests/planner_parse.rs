//! Parser acceptance: one test per supported requirement, each with a bad-input twin that
//! checks the reported line and column.

use shelfbot::planner::{
    check_files, parse_domain, parse_problem, print_domain, print_problem, PddlError,
};

fn err(src: &str) -> PddlError {
    match parse_domain(src, "t.pddl") {
        Ok(d) => panic!("expected an error, parsed {d:?}"),
        Err(e) => e,
    }
}

fn assert_at(e: &PddlError, line: usize, col: usize, msg: &str) {
    assert_eq!((e.line(), e.column()), (line, col), "{e}");
    assert!(
        e.message().contains(msg),
        "message `{}` lacks `{msg}`",
        e.message()
    );
    assert!(
        e.to_string()
            .starts_with(&format!("t.pddl:{line}:{col}: error: ")),
        "{e}"
    );
}

fn roundtrip(src: &str) {
    let d = parse_domain(src, "t.pddl").unwrap();
    let printed = print_domain(&d);
    assert_eq!(
        parse_domain(&printed, "printed.pddl").unwrap(),
        d,
        "{printed}"
    );
}

const STRIPS: &str = "(define (domain s)
  (:requirements :strips)
  (:predicates (p ?x) (q ?x))
  (:action a
    :parameters (?x)
    :precondition (p ?x)
    :effect (and (q ?x) (not (p ?x)))))";

#[test]
fn strips_parses() {
    let d = parse_domain(STRIPS, "t.pddl").unwrap();
    assert_eq!(d.name, "s");
    assert_eq!(
        d.requirements,
        vec![shelfbot::planner::ast::Ident::new("strips")]
    );
    assert_eq!(d.actions[0].name.name, "a");
    roundtrip(STRIPS);
}

#[test]
fn strips_missing_paren_is_located() {
    let src = STRIPS.strip_suffix(')').unwrap();
    let e = err(src);
    // end of file: line 7, after `(not (p ?x))))`
    assert_at(&e, 7, 39, "expected `)`, found end of file");
    assert_eq!(e.expected(), Some("`)`"));
    assert!(e.render().contains("never closed"), "{}", e.render());
}

const TYPED: &str = "(define (domain t)
  (:requirements :strips :typing)
  (:types block table - surface)
  (:predicates (on ?b - block ?s - surface))
  (:action put
    :parameters (?b - block ?s - surface)
    :effect (on ?b ?s)))";

#[test]
fn typing_parses() {
    let d = parse_domain(TYPED, "t.pddl").unwrap();
    assert_eq!(d.types.len(), 2);
    assert_eq!(d.types[0].ty.names(), vec!["surface"]);
    roundtrip(TYPED);
}

/// An undeclared type of a parameter leaves the variable without objects (a warning, as Fast
/// Downward's translator accepts it); of a constant it is an error.
#[test]
fn typing_undeclared_type_is_located() {
    let src = TYPED.replace(
        "?b - block ?s - surface)\n    :effect",
        "?b - blok ?s - surface)\n    :effect",
    );
    let w = warning_at(&src, "undeclared type `blok`");
    assert_eq!((w.line(), w.column()), (6, 23), "{w}");
    let e = err(&TYPED.replace("(:types", "(:constants k - blok)\n  (:types"));
    assert_at(&e, 3, 19, "undeclared type `blok`");
}

/// The one warning of `src` whose message contains `msg` (and no error at all).
fn warning_at(src: &str, msg: &str) -> PddlError {
    parse_domain(src, "t.pddl").unwrap();
    let diags = check_files(src, "t.pddl", None);
    assert!(diags.iter().all(|d| d.is_warning()), "{diags:?}");
    let mut w: Vec<_> = diags
        .into_iter()
        .filter(|d| d.message().contains(msg))
        .collect();
    assert_eq!(w.len(), 1, "no single warning `{msg}`");
    w.remove(0)
}

const NEG: &str = "(define (domain n)
  (:requirements :strips :negative-preconditions)
  (:predicates (p ?x) (q ?x))
  (:action a
    :parameters (?x)
    :precondition (not (p ?x))
    :effect (p ?x)))";

#[test]
fn negative_preconditions_parse() {
    let d = parse_domain(NEG, "t.pddl").unwrap();
    assert!(matches!(
        d.actions[0].precondition,
        Some(shelfbot::planner::ast::Condition::Not(_))
    ));
    roundtrip(NEG);
}

#[test]
fn negative_precondition_with_two_arguments_is_located() {
    let e = err(&NEG.replace("(not (p ?x))", "(not (p ?x) (q ?x))"));
    assert_at(&e, 6, 31, "expected `)`, found `(q`");
}

const EQ: &str = "(define (domain e)
  (:requirements :strips :equality)
  (:predicates (at ?x ?y))
  (:action go
    :parameters (?x ?y)
    :precondition (and (at ?x ?x) (not (= ?x ?y)))
    :effect (at ?x ?y)))";

#[test]
fn equality_parses() {
    parse_domain(EQ, "t.pddl").unwrap();
    roundtrip(EQ);
}

#[test]
fn equality_with_one_term_is_located() {
    let e = err(&EQ.replace("(= ?x ?y)", "(= ?x)"));
    assert_at(&e, 6, 45, "expected a term, found `)`");
}

const CONSTANTS: &str = "(define (domain c)
  (:requirements :strips :typing)
  (:types room)
  (:constants hall kitchen - room)
  (:predicates (in ?r - room))
  (:action enter
    :parameters ()
    :precondition (in hall)
    :effect (in kitchen)))";

#[test]
fn constants_parse() {
    let d = parse_domain(CONSTANTS, "t.pddl").unwrap();
    assert_eq!(d.constants.len(), 2);
    roundtrip(CONSTANTS);
}

#[test]
fn undeclared_constant_is_located() {
    let e = err(&CONSTANTS.replace("(in kitchen)", "(in garage)"));
    assert_at(&e, 9, 17, "undeclared constant or object `garage`");
}

const EITHER: &str = "(define (domain x)
  (:requirements :strips :typing)
  (:types cat dog)
  (:predicates (fed ?a - (either cat dog)))
  (:action feed
    :parameters (?a - (either cat dog))
    :effect (fed ?a)))";

#[test]
fn either_parses() {
    let d = parse_domain(EITHER, "t.pddl").unwrap();
    assert_eq!(d.predicates[0].params[0].ty.names(), vec!["cat", "dog"]);
    roundtrip(EITHER);
}

#[test]
fn empty_either_is_located() {
    let e = err(&EITHER.replace("(fed ?a - (either cat dog))", "(fed ?a - (either))"));
    assert_at(&e, 4, 33, "expected a type name, found `)`");
}

#[test]
fn case_insensitive_and_tight_spacing() {
    let src = "(DEFINE (DOMAIN Up)(:REQUIREMENTS :STRIPS)(:PREDICATES (P ?X)(Q ?X ))
      (:ACTION A :PARAMETERS (?X) :PRECONDITION (P ?X) :EFFECT (Q ?X)))";
    let d = parse_domain(src, "t.pddl").unwrap();
    assert_eq!(d.name, "up");
    assert_eq!(d.predicates[1].name.name, "q");
}

#[test]
fn wrong_arity_and_duplicates_are_located() {
    let e = err(&STRIPS.replace(":precondition (p ?x)", ":precondition (p ?x ?x)"));
    assert_at(&e, 6, 20, "predicate `p` takes 1 argument, found 2");
    // with another number of parameters a predicate declared twice is an error; with the
    // same number, a warning (the last declaration holds, as in Fast Downward)
    let e = err(&STRIPS.replace("(q ?x))", "(q ?x) (p ?x ?y))"));
    assert_at(
        &e,
        3,
        31,
        "predicate `p` is declared twice, with 1 and 2 parameters",
    );
    let w = warning_at(
        &STRIPS.replace("(q ?x))", "(q ?x) (p ?y))"),
        "predicate `p` is declared twice",
    );
    assert_eq!((w.line(), w.column()), (3, 31), "{w}");
}

#[test]
fn argument_of_wrong_type_is_located() {
    // Fast Downward's translator does not type atoms: a warning, the atom keeps its meaning
    let w = warning_at(
        &CONSTANTS
            .replace("(:types room)", "(:types room car)")
            .replace(
                "(:constants hall kitchen - room)",
                "(:constants hall - room kitchen - car)",
            ),
        "argument `kitchen` of type `car` does not fit",
    );
    assert_eq!((w.line(), w.column()), (9, 17), "{w}");
    assert!(w.to_string().starts_with("t.pddl:9:17: warning: "), "{w}");
}

#[test]
fn durative_actions_are_rejected_clearly() {
    let e = err("(define (domain d)\n  (:durative-action a))");
    assert_at(&e, 2, 4, "not supported: durative actions");
}

#[test]
fn adl_costs_and_derived_roundtrip() {
    let src = "(define (domain adl)
  (:requirements :adl :derived-predicates :action-costs)
  (:types ball room)
  (:predicates (at ?b - ball ?r - room) (clear ?r - room) (full))
  (:functions (total-cost) - number (dist ?a ?b - room) - number)
  (:derived (clear ?r - room) (not (exists (?b - ball) (at ?b ?r))))
  (:action sweep
    :parameters (?from ?to - room)
    :precondition (and (or (full) (imply (clear ?from) (clear ?to))) (forall (?b - ball) (not (at ?b ?to))))
    :effect (and (forall (?b - ball) (when (at ?b ?from) (and (at ?b ?to) (not (at ?b ?from)))))
                 (increase (total-cost) (dist ?from ?to)))))";
    roundtrip(src);
}

#[test]
fn problem_roundtrip_and_errors() {
    let src = "(define (problem p) (:domain s) (:objects a b)
  (:init (p a)) (:goal (and (q a) (q b))))";
    let p = parse_problem(src, "p.pddl").unwrap();
    assert_eq!(p.objects.len(), 2);
    assert_eq!(parse_problem(&print_problem(&p), "x").unwrap(), p);
    let diags = check_files(
        STRIPS,
        "t.pddl",
        Some((&src.replace("(q b)", "(q c)"), "p.pddl")),
    );
    let e = diags.iter().find(|d| !d.is_warning()).unwrap();
    assert_eq!((e.file(), e.line(), e.column()), ("p.pddl", 2, 38));
    assert!(e.message().contains("undeclared constant or object `c`"));
}

#[test]
fn retail_domain_and_example_check_clean() {
    let d = std::fs::read_to_string("domains/retail.pddl").unwrap();
    let p = std::fs::read_to_string("domains/retail-example.pddl").unwrap();
    let diags = check_files(
        &d,
        "domains/retail.pddl",
        Some((&p, "domains/retail-example.pddl")),
    );
    assert!(diags.iter().all(|d| d.is_warning()), "{diags:?}");
}

/// A type declared twice with other parents (IPC domains do this) gets both parents, as in
/// Fast Downward's translator and VAL, with a warning naming both places; objects of it fit
/// parameters of either parent.
#[test]
fn a_type_declared_twice_gets_both_parents_with_a_warning() {
    let domain = "(define (domain twice) (:requirements :strips :typing)
  (:types area - object
          area crate - surface
          surface)
  (:predicates (on ?c - crate ?s - surface) (clear ?s - surface))
  (:action put :parameters (?c - crate ?a - area)
    :precondition (clear ?a) :effect (and (on ?c ?a) (not (clear ?a)))))";
    let problem = "(define (problem p) (:domain twice) (:objects c1 - crate a1 - area)
  (:init (clear a1)) (:goal (on c1 a1)))";
    let diags = check_files(domain, "t.pddl", Some((problem, "p.pddl")));
    let twice: Vec<_> = diags
        .iter()
        .filter(|d| d.message().contains("declared twice"))
        .collect();
    assert_eq!(twice.len(), 1, "{diags:?}");
    assert!(twice[0].is_warning(), "{}", twice[0]);
    assert_eq!((twice[0].line(), twice[0].column()), (3, 11));
    assert!(
        twice[0].message().contains("`object`, `surface`"),
        "{}",
        twice[0]
    );
    assert!(diags.iter().all(|d| d.is_warning()), "{diags:?}");
    // `a1 - area` is a `surface` through the second declaration: the goal is reachable
    let d = parse_domain(domain, "t.pddl").unwrap();
    let p = parse_problem(problem, "p.pddl").unwrap();
    let outcome = shelfbot::planner::Planner::new(shelfbot::planner::PlannerConfig::default())
        .plan(&d, &p)
        .unwrap();
    assert!(
        matches!(outcome.outcome, shelfbot::planner::PlanOutcome::Found(_)),
        "{:?}",
        outcome.outcome
    );
}
