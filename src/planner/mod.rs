//! # planner: PDDL front end, grounding, search
//!
//! Owns the PDDL lexer/parser (written with `nom`), the AST with spans, semantic checks and
//! lints, normalisation and grounding into a plain ground task, the search engines and
//! heuristics, and the library API the executor uses (`Simulator`, `Validator`, `Planner`).
//!
//! May depend on: nothing else in shelfbot. (The knowledge base depends on this module's AST
//! and printer; drivers, skills, perception and scenario must never be imported here.)
//!
//! Translation is separate from search, as in Fast Downward: `parse` → `check` → `ground`
//! produce a [`GroundTask`] with no link back to the AST, and search depends on it alone.
//!
//! Inside, each file uses only those below it (no file imports another both ways):
//!
//! | layer | files |
//! |-------|-------|
//! | front ends | `cli` (commands), `api` (the facade), this file (checks and lints) |
//! | search | `anytime` → `search` → `heuristic` → `landmarks` → `relax`, `estimate` |
//! | tasks | `state` → `ground` → `check` |
//! | PDDL | `parse`, `print` → `ast`, `error` → `span` |
//!
//! ```
//! use shelfbot::planner::{parse_domain, parse_problem, Planner, PlannerConfig, PlanOutcome};
//! let d = parse_domain("(define (domain sw) (:predicates (on) (off))
//!     (:action flip :parameters () :precondition (off) :effect (and (on) (not (off)))))", "sw.pddl").unwrap();
//! let p = parse_problem("(define (problem p) (:domain sw) (:init (off)) (:goal (on)))", "p.pddl").unwrap();
//! let r = Planner::new(PlannerConfig::default()).plan(&d, &p).unwrap();
//! let PlanOutcome::Found(plan) = r.outcome else { panic!("no plan") };
//! assert_eq!(plan.steps[0].to_string(), "(flip)");
//! ```

pub mod anytime;
mod api;
pub mod ast;
pub(crate) mod check;
pub mod cli;
mod error;
mod estimate;
pub mod ground;
pub mod heuristic;
pub mod landmarks;
pub mod mutex;
pub(crate) mod parse;
mod print;
pub(crate) mod relax;
pub mod search;
pub mod span;
pub mod state;

pub use anytime::SearchKind;
pub use api::{
    Plan, PlanOutcome, PlanResult, PlanStep, Planner, PlannerConfig, Simulator, State, Unmet,
    ValidationReport, Validator,
};
pub use error::{PddlError, PlannerError, Severity};
pub use ground::{ground, GroundLimits, GroundTask};
pub use print::{print_domain, print_problem};
pub use search::{CancelToken, Improvement, SearchStats};
pub use span::Span;

use error::SourceFile;
use std::collections::HashSet;

/// Parses a domain and checks its meaning (undeclared names, arity, types, duplicates).
///
/// Returns the first error, located in `file`; `shelfbot check` reports all of them.
///
/// ```
/// let err = shelfbot::planner::parse_domain("(define (domain d)\n  (:predicates (p ?x)", "d.pddl")
///     .unwrap_err();
/// assert_eq!(err.to_string(), "d.pddl:2:22: error: expected `)`, found end of file");
/// ```
pub fn parse_domain(source: &str, file: &str) -> Result<ast::Domain, PddlError> {
    let sf = SourceFile::new(file, source);
    let d = parse::domain(source).map_err(|e| e.into_public(&sf))?;
    if let Some(e) = check::domain_errors(&d).into_iter().next() {
        return Err(e.into_public(&sf));
    }
    Ok(d)
}

/// Parses one PDDL condition (a goal template of an anomaly-type package) with the planner's
/// own parser and checks it against `domain`, its free variables typed by `vars` (name
/// without `?`, type): every error, located in `file` (line and column within `source`).
///
/// ```
/// use shelfbot::planner::{parse_condition, parse_domain};
/// let d = parse_domain("(define (domain d) (:types item) (:predicates (ok ?i - item)))", "d.pddl").unwrap();
/// assert!(parse_condition(&d, "(ok ?item)", "t", &[("item", "item")]).is_ok());
/// let e = parse_condition(&d, "(and (ok ?item)\n (okk ?item))", "t", &[("item", "item")]).unwrap_err();
/// assert_eq!(e[0].to_string(), "t:2:3: error: undeclared predicate `okk`");
/// ```
pub fn parse_condition(
    domain: &ast::Domain,
    source: &str,
    file: &str,
    vars: &[(&str, &str)],
) -> Result<ast::Condition, Vec<PddlError>> {
    let sf = SourceFile::new(file, source);
    let c = parse::condition_text(source).map_err(|e| vec![e.into_public(&sf)])?;
    let scope: Vec<(String, ast::TypeRef)> = vars
        .iter()
        .map(|(n, t)| {
            (
                n.to_ascii_lowercase(),
                ast::TypeRef::Named(ast::Ident::new(*t)),
            )
        })
        .collect();
    let errors = check::condition_errors(domain, &c, &scope);
    if errors.is_empty() {
        Ok(c)
    } else {
        Err(errors.into_iter().map(|e| e.into_public(&sf)).collect())
    }
}

/// Parses a problem (syntax only; [`check_problem`] checks it against a domain).
///
/// # Examples
///
/// ```
/// let p = shelfbot::planner::parse_problem(
///     "(define (problem p) (:domain lamp) (:objects L1 - lamp) (:init (dark l1)) (:goal (lit l1)))",
///     "p.pddl",
/// )
/// .unwrap();
/// assert_eq!((p.name.as_str(), p.objects.len(), p.init.len()), ("p", 1, 1));
/// let err = shelfbot::planner::parse_problem("(define (problem p)", "p.pddl").unwrap_err();
/// assert!(err.to_string().starts_with("p.pddl:1:"));
/// ```
pub fn parse_problem(source: &str, file: &str) -> Result<ast::Problem, PddlError> {
    let sf = SourceFile::new(file, source);
    parse::problem(source).map_err(|e| e.into_public(&sf))
}

/// All diagnostics (errors, then warnings) of a domain source, and of a problem source
/// against it when given: what `shelfbot check` prints.
///
/// ```
/// use shelfbot::planner::check_files;
/// let diags = check_files("(define (domain d) (:predicates (p) (q)) (:action a :parameters () :effect (p)))",
///     "d.pddl", None);
/// assert!(diags.iter().all(|d| d.is_warning()));
/// assert!(diags[0].message().contains("`q` is never used"));
/// ```
pub fn check_files(
    domain_src: &str,
    domain_file: &str,
    problem: Option<(&str, &str)>,
) -> Vec<PddlError> {
    let dsf = SourceFile::new(domain_file, domain_src);
    let d = match parse::domain(domain_src) {
        Ok(d) => d,
        Err(e) => return vec![e.into_public(&dsf)],
    };
    let mut out: Vec<PddlError> = check::domain_errors(&d)
        .into_iter()
        .map(|e| e.into_public(&dsf))
        .collect();
    let mut parsed_problem = None;
    if let Some((psrc, pfile)) = problem {
        let psf = SourceFile::new(pfile, psrc);
        match parse::problem(psrc) {
            Ok(p) => {
                if out.is_empty() {
                    out.extend(
                        check::problem_diags(&d, &p)
                            .into_iter()
                            .map(|e| e.into_public(&psf)),
                    );
                }
                parsed_problem = Some((p, psf));
            }
            Err(e) => out.push(e.into_public(&psf)),
        }
    }
    if out.iter().any(|e| !e.is_warning()) {
        return out;
    }
    out.extend(
        check::domain_warnings(&d, parsed_problem.as_ref().map(|(p, _)| p))
            .into_iter()
            .map(|e| e.into_public(&dsf)),
    );
    out
}

/// The lints of `shelfbot check` that need grounding (run only when there are no errors):
/// actions without any reachable ground instance, goal facts that no action adds and the
/// initial state lacks, and goal facts unreachable even in the delete relaxation.
///
/// ```
/// use shelfbot::planner::lint_grounded;
/// let d = "(define (domain d) (:predicates (p) (q) (r)) (:action a :parameters () :precondition (r) :effect (p)))";
/// let p = "(define (problem x) (:domain d) (:init) (:goal (and (p) (q))))";
/// let w = lint_grounded((d, "d.pddl"), (p, "p.pddl"));
/// let text: Vec<String> = w.iter().map(|w| w.message().to_string()).collect();
/// assert!(text.iter().any(|m| m.contains("action `a` has no reachable ground instance")));
/// assert!(text.iter().any(|m| m.contains("(q) is never added")));
/// assert!(text.iter().any(|m| m.contains("(p) is unreachable")));
/// ```
pub fn lint_grounded(domain: (&str, &str), problem: (&str, &str)) -> Vec<PddlError> {
    let dsf = SourceFile::new(domain.1, domain.0);
    let psf = SourceFile::new(problem.1, problem.0);
    let (Ok(d), Ok(p)) = (parse::domain(domain.0), parse::problem(problem.0)) else {
        return Vec::new();
    };
    let limits = GroundLimits {
        max_ops: 2_000_000,
        ..GroundLimits::default()
    };
    let Ok(task) = ground::ground(&d, &p, limits) else {
        return Vec::new();
    };
    let mut out: Vec<PddlError> = unused_actions(&d, &task)
        .into_iter()
        .map(|w| w.into_public(&dsf))
        .collect();
    out.extend(
        goal_lints(&d, &p, &task)
            .into_iter()
            .map(|w| w.into_public(&psf)),
    );
    out
}

/// Warnings for the actions without any ground instance in `task`.
fn unused_actions(d: &ast::Domain, task: &GroundTask) -> Vec<error::Diag> {
    let used: HashSet<&str> = task.ops.iter().map(|o| o.action.as_str()).collect();
    d.actions
        .iter()
        .filter(|a| !used.contains(a.name.name.as_str()))
        .map(|a| {
            error::Diag::warning(
                a.name.span,
                format!(
                    "action `{}` has no reachable ground instance in this problem",
                    a.name.name
                ),
            )
        })
        .collect()
}

/// The predicates some action adds or some axiom derives.
fn added_predicates(d: &ast::Domain) -> HashSet<&str> {
    fn adds<'a>(e: &'a ast::Effect, out: &mut HashSet<&'a str>) {
        match e {
            ast::Effect::Add(a) => {
                out.insert(a.predicate.name.as_str());
            }
            ast::Effect::And(es) => es.iter().for_each(|e| adds(e, out)),
            ast::Effect::Forall(_, e) | ast::Effect::When(_, e) => adds(e, out),
            _ => {}
        }
    }
    let mut added = HashSet::new();
    for a in &d.actions {
        if let Some(e) = &a.effect {
            adds(e, &mut added);
        }
    }
    for x in &d.derived {
        added.insert(x.head.name.name.as_str());
    }
    added
}

/// The atoms of the goal's top-level conjunction.
fn goal_atoms(p: &ast::Problem) -> Vec<&ast::Atom> {
    match &p.goal {
        Some(ast::Condition::Atom(a)) => vec![a],
        Some(ast::Condition::And(cs)) => cs
            .iter()
            .filter_map(|c| match c {
                ast::Condition::Atom(a) => Some(a),
                _ => None,
            })
            .collect(),
        _ => Vec::new(),
    }
}

/// Warnings for the ground goal facts false initially that no action adds, or that are
/// unreachable in the delete relaxation (no fact of `task`).
fn goal_lints(d: &ast::Domain, p: &ast::Problem, task: &GroundTask) -> Vec<error::Diag> {
    let added = added_predicates(d);
    let init: HashSet<(String, Vec<String>)> = p
        .init
        .iter()
        .filter_map(|e| match e {
            ast::InitEntry::Atom(a) => Some((
                a.predicate.name.clone(),
                a.args.iter().map(|t| t.ident().name.clone()).collect(),
            )),
            ast::InitEntry::Assign(..) => None,
        })
        .collect();
    let known: HashSet<(&str, Vec<&str>)> = task
        .facts
        .iter()
        .chain(&task.static_facts)
        .map(|f| {
            (
                f.predicate.as_str(),
                f.args.iter().map(|a| a.as_str()).collect(),
            )
        })
        .collect();
    let mut out = Vec::new();
    for g in goal_atoms(p) {
        if g.args.iter().any(|t| matches!(t, ast::Term::Var(_))) {
            continue;
        }
        let args: Vec<String> = g.args.iter().map(|t| t.ident().name.clone()).collect();
        let text = ground::GroundAtom {
            predicate: g.predicate.name.clone(),
            args: args.clone(),
        }
        .to_string();
        if init.contains(&(g.predicate.name.clone(), args.clone())) {
            continue;
        }
        if !added.contains(g.predicate.name.as_str()) {
            out.push(error::Diag::warning(
                g.span,
                format!(
                    "goal fact {text} is never added by any action and is not in the initial state"
                ),
            ));
        } else if !known.contains(&(
            g.predicate.name.as_str(),
            args.iter().map(|a| a.as_str()).collect(),
        )) {
            out.push(error::Diag::warning(
                g.span,
                format!("goal fact {text} is unreachable (even ignoring delete effects)"),
            ));
        }
    }
    out
}

/// Checks a problem against a domain; returns the first error.
pub fn check_problem(
    d: &ast::Domain,
    p: &ast::Problem,
    source: &str,
    file: &str,
) -> Result<(), PddlError> {
    let sf = SourceFile::new(file, source);
    match check::problem_diags(d, p)
        .into_iter()
        .find(|e| e.severity == Severity::Error)
    {
        Some(e) => Err(e.into_public(&sf)),
        None => Ok(()),
    }
}
