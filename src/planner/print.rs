//! The pretty-printer: print then reparse gives an equal AST.
//!
//! May depend on: `planner::ast`.

use super::ast::*;
use std::fmt::Write;

fn typed(out: &mut String, items: &[Typed], vars: bool) {
    let mut first = true;
    for (i, t) in items.iter().enumerate() {
        if !first {
            out.push(' ');
        }
        first = false;
        if vars {
            out.push('?');
        }
        out.push_str(&t.name.name);
        let last_of_group = items.get(i + 1).is_none_or(|n| n.ty != t.ty);
        if last_of_group && (t.ty != TypeRef::object() || vars) {
            out.push_str(" - ");
            type_ref(out, &t.ty);
        } else if last_of_group && items.get(i + 1).is_some() {
            // an `object`-typed group followed by more: make the type explicit
            out.push_str(" - object");
        }
    }
}

fn type_ref(out: &mut String, t: &TypeRef) {
    match t {
        TypeRef::Named(n) => out.push_str(&n.name),
        TypeRef::Either(ts) => {
            out.push_str("(either");
            for t in ts {
                out.push(' ');
                out.push_str(&t.name);
            }
            out.push(')');
        }
    }
}

fn term(out: &mut String, t: &Term) {
    match t {
        Term::Var(v) => {
            out.push('?');
            out.push_str(&v.name);
        }
        Term::Const(c) => out.push_str(&c.name),
    }
}

fn atom(out: &mut String, a: &Atom) {
    out.push('(');
    out.push_str(&a.predicate.name);
    for t in &a.args {
        out.push(' ');
        term(out, t);
    }
    out.push(')');
}

fn condition(out: &mut String, c: &Condition) {
    match c {
        Condition::Atom(a) => atom(out, a),
        Condition::Equal(a, b) => {
            out.push_str("(= ");
            term(out, a);
            out.push(' ');
            term(out, b);
            out.push(')');
        }
        Condition::Not(c) => {
            out.push_str("(not ");
            condition(out, c);
            out.push(')');
        }
        Condition::And(cs) | Condition::Or(cs) => {
            out.push_str(if matches!(c, Condition::And(_)) {
                "(and"
            } else {
                "(or"
            });
            for c in cs {
                out.push(' ');
                condition(out, c);
            }
            out.push(')');
        }
        Condition::Imply(a, b) => {
            out.push_str("(imply ");
            condition(out, a);
            out.push(' ');
            condition(out, b);
            out.push(')');
        }
        Condition::Exists(vs, b) | Condition::Forall(vs, b) => {
            out.push_str(if matches!(c, Condition::Exists(..)) {
                "(exists ("
            } else {
                "(forall ("
            });
            typed(out, vs, true);
            out.push_str(") ");
            condition(out, b);
            out.push(')');
        }
    }
}

fn num(out: &mut String, e: &NumExpr) {
    match e {
        NumExpr::Number(v) => {
            let _ = write!(out, "{v}");
        }
        NumExpr::Fluent(a) => atom(out, a),
    }
}

fn effect(out: &mut String, e: &Effect) {
    match e {
        Effect::Add(a) => atom(out, a),
        Effect::Delete(a) => {
            out.push_str("(not ");
            atom(out, a);
            out.push(')');
        }
        Effect::And(es) => {
            out.push_str("(and");
            for e in es {
                out.push(' ');
                effect(out, e);
            }
            out.push(')');
        }
        Effect::Forall(vs, b) => {
            out.push_str("(forall (");
            typed(out, vs, true);
            out.push_str(") ");
            effect(out, b);
            out.push(')');
        }
        Effect::When(c, b) => {
            out.push_str("(when ");
            condition(out, c);
            out.push(' ');
            effect(out, b);
            out.push(')');
        }
        Effect::Increase(t, v) => {
            out.push_str("(increase ");
            atom(out, t);
            out.push(' ');
            num(out, v);
            out.push(')');
        }
    }
}

fn decl(out: &mut String, p: &PredicateDecl) {
    out.push('(');
    out.push_str(&p.name.name);
    if !p.params.is_empty() {
        out.push(' ');
        typed(out, &p.params, true);
    }
    out.push(')');
}

fn requirements(out: &mut String, reqs: &[Ident]) {
    if reqs.is_empty() {
        return;
    }
    out.push_str("  (:requirements");
    for r in reqs {
        out.push_str(" :");
        out.push_str(&r.name);
    }
    out.push_str(")\n");
}

/// Prints a domain as PDDL text. Reparsing the text gives an equal [`Domain`].
///
/// ```
/// use shelfbot::planner::{parse_domain, print_domain};
/// let src = "(define (domain d) (:predicates (p ?x)) (:action a :parameters (?x) :precondition (p ?x) :effect (not (p ?x))))";
/// let d = parse_domain(src, "d.pddl").unwrap();
/// let again = parse_domain(&print_domain(&d), "printed.pddl").unwrap();
/// assert_eq!(d, again);
/// ```
pub fn print_domain(d: &Domain) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "(define (domain {})", d.name);
    requirements(&mut out, &d.requirements);
    if !d.types.is_empty() {
        out.push_str("  (:types ");
        typed(&mut out, &d.types, false);
        out.push_str(")\n");
    }
    if !d.constants.is_empty() {
        out.push_str("  (:constants ");
        typed(&mut out, &d.constants, false);
        out.push_str(")\n");
    }
    if !d.predicates.is_empty() {
        out.push_str("  (:predicates");
        for p in &d.predicates {
            out.push_str("\n    ");
            decl(&mut out, p);
        }
        out.push_str(")\n");
    }
    if !d.functions.is_empty() {
        out.push_str("  (:functions");
        for p in &d.functions {
            out.push_str("\n    ");
            decl(&mut out, p);
            out.push_str(" - number");
        }
        out.push_str(")\n");
    }
    for a in &d.derived {
        out.push_str("  (:derived ");
        decl(&mut out, &a.head);
        out.push_str("\n    ");
        condition(&mut out, &a.body);
        out.push_str(")\n");
    }
    for a in &d.actions {
        let _ = write!(out, "  (:action {}\n    :parameters (", a.name.name);
        typed(&mut out, &a.params, true);
        out.push(')');
        if let Some(p) = &a.precondition {
            out.push_str("\n    :precondition ");
            condition(&mut out, p);
        }
        if let Some(e) = &a.effect {
            out.push_str("\n    :effect ");
            effect(&mut out, e);
        }
        out.push_str(")\n");
    }
    out.push_str(")\n");
    out
}

/// Prints a problem as PDDL text. Reparsing the text gives an equal [`Problem`].
///
/// ```
/// use shelfbot::planner::{parse_problem, print_problem};
/// let src = "(define (problem p) (:domain d) (:objects a b - t) (:init (q a) (= (c a) 3)) (:goal (and (q b))) (:metric minimize (total-cost)))";
/// let p = parse_problem(src, "p.pddl").unwrap();
/// assert_eq!(p, parse_problem(&print_problem(&p), "printed.pddl").unwrap());
/// ```
pub fn print_problem(p: &Problem) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "(define (problem {})", p.name);
    let _ = writeln!(out, "  (:domain {})", p.domain);
    requirements(&mut out, &p.requirements);
    if !p.objects.is_empty() {
        out.push_str("  (:objects ");
        typed(&mut out, &p.objects, false);
        out.push_str(")\n");
    }
    out.push_str("  (:init");
    for e in &p.init {
        out.push_str("\n    ");
        match e {
            InitEntry::Atom(a) => atom(&mut out, a),
            InitEntry::Assign(a, v) => {
                out.push_str("(= ");
                atom(&mut out, a);
                let _ = write!(out, " {v})");
            }
        }
    }
    out.push_str(")\n");
    if let Some(g) = &p.goal {
        out.push_str("  (:goal ");
        condition(&mut out, g);
        out.push_str(")\n");
    }
    if let Some(Metric::Minimize(e)) = &p.metric {
        out.push_str("  (:metric minimize ");
        num(&mut out, e);
        out.push_str(")\n");
    }
    out.push_str(")\n");
    out
}
