//! Meaning checks on the AST: undeclared predicates, types, constants, objects and variables,
//! wrong arity, arguments of the wrong type, duplicate names; plus the lints of
//! `shelfbot check` that need no grounding (unused predicates).
//!
//! May depend on: `planner::ast`, `planner::error`, `planner::parse` (the requirement flags it
//! knows), `planner::span`.

use super::ast::*;
use super::error::{Diag, Severity};
use super::span::Span;
use std::collections::{HashMap, HashSet};

/// The type hierarchy of a domain.
#[derive(Debug, Clone, Default)]
pub(crate) struct TypeTable {
    parents: HashMap<String, Vec<String>>,
}

impl TypeTable {
    pub fn new(d: &Domain) -> Self {
        let mut parents: HashMap<String, Vec<String>> = HashMap::new();
        parents.insert("object".into(), Vec::new());
        for t in &d.types {
            for p in t.ty.names() {
                parents.entry(p.to_string()).or_default();
            }
            let e = parents.entry(t.name.name.clone()).or_default();
            if t.name.name != "object" {
                for p in t.ty.names() {
                    if !e.iter().any(|x| x == p) {
                        e.push(p.to_string());
                    }
                }
            }
        }
        TypeTable { parents }
    }
    pub fn declared(&self, t: &str) -> bool {
        self.parents.contains_key(t)
    }
    /// `a` is `b` or one of its descendants.
    pub fn is_subtype(&self, a: &str, b: &str) -> bool {
        if a == b || b == "object" {
            return true;
        }
        let mut stack = vec![a];
        let mut seen = HashSet::new();
        while let Some(t) = stack.pop() {
            if t == b {
                return true;
            }
            if !seen.insert(t) {
                continue;
            }
            if let Some(ps) = self.parents.get(t) {
                stack.extend(ps.iter().map(|s| s.as_str()));
            }
        }
        false
    }
    /// Some type of `a` is a subtype of some type of `b`.
    pub fn fits(&self, a: &TypeRef, b: &TypeRef) -> bool {
        a.names()
            .iter()
            .all(|x| b.names().iter().any(|y| self.is_subtype(x, y)))
    }
    /// The two types can share an object (one is below the other).
    pub fn overlaps(&self, a: &TypeRef, b: &TypeRef) -> bool {
        a.names().iter().any(|x| {
            b.names()
                .iter()
                .any(|y| self.is_subtype(x, y) || self.is_subtype(y, x))
        })
    }
    fn cycle(&self) -> Option<String> {
        for t in self.parents.keys() {
            for p in self.parents.get(t).into_iter().flatten() {
                if p != t && self.is_subtype(p, t) {
                    return Some(t.clone());
                }
            }
        }
        None
    }
}

fn type_name(t: &TypeRef) -> String {
    match t {
        TypeRef::Named(n) => n.name.clone(),
        TypeRef::Either(ts) => format!(
            "(either {})",
            ts.iter()
                .map(|t| t.name.as_str())
                .collect::<Vec<_>>()
                .join(" ")
        ),
    }
}

fn type_span(t: &TypeRef) -> Span {
    match t {
        TypeRef::Named(n) => n.span,
        TypeRef::Either(ts) => ts.first().map(|t| t.span).unwrap_or_default(),
    }
}

struct Checker<'d> {
    types: TypeTable,
    preds: HashMap<&'d str, &'d PredicateDecl>,
    funcs: HashMap<&'d str, &'d PredicateDecl>,
    /// constants (and, for problems, objects) with their types
    objects: HashMap<String, (TypeRef, Span)>,
    diags: Vec<Diag>,
    used_preds: HashSet<String>,
}

impl<'d> Checker<'d> {
    fn new(d: &'d Domain) -> Self {
        let types = TypeTable::new(d);
        let mut c = Checker {
            types,
            preds: HashMap::new(),
            funcs: HashMap::new(),
            objects: HashMap::new(),
            diags: Vec::new(),
            used_preds: HashSet::new(),
        };
        if let Some(t) = c.types.cycle() {
            let span = d
                .types
                .iter()
                .find(|x| x.name.name == t)
                .map(|x| x.name.span)
                .unwrap_or_default();
            c.diags
                .push(Diag::new(span, format!("type `{t}` is its own ancestor")));
        }
        // A type declared again (with other parents) gets all of them, as in Fast Downward's
        // translator and VAL: sloppy, not meaningless, so a warning.
        let mut seen_types: HashMap<&str, Span> = HashMap::new();
        for t in &d.types {
            if let Some(prev) = seen_types.insert(&t.name.name, t.name.span) {
                let parents = c
                    .types
                    .parents
                    .get(&t.name.name)
                    .map_or_else(String::new, |ps| ps.join("`, `"));
                c.diags.push(
                    Diag::warning(
                        t.name.span,
                        format!(
                            "type `{}` is declared twice; it gets every parent named (`{parents}`)",
                            t.name.name
                        ),
                    )
                    .label(prev, "first declared here"),
                );
            }
        }
        for p in &d.predicates {
            if let Some(prev) = c.preds.insert(&p.name.name, p) {
                c.diags.push(redeclared(prev, p, "predicate"));
            }
            for prm in &p.params {
                c.check_type(&prm.ty, true);
            }
        }
        for f in &d.functions {
            if let Some(prev) = c.funcs.insert(&f.name.name, f) {
                c.diags.push(redeclared(prev, f, "function"));
            }
            c.check_params(&f.params);
        }
        for k in &d.constants {
            c.add_object(k, "constant");
        }
        c
    }

    /// Reports undeclared types. `of_variable`: the type of a parameter or quantified
    /// variable, which an undeclared type leaves without objects (a warning, as Fast
    /// Downward's translator accepts it); an object or constant of an undeclared type has no
    /// meaning (an error).
    fn check_type(&mut self, t: &TypeRef, of_variable: bool) {
        for n in match t {
            TypeRef::Named(n) => std::slice::from_ref(n),
            TypeRef::Either(ts) => ts.as_slice(),
        } {
            if !self.types.declared(&n.name) {
                if self
                    .preds
                    .get(n.name.as_str())
                    .is_some_and(|p| p.params.len() == 1)
                {
                    self.diags.push(Diag::warning(
                        n.span,
                        format!(
                            "type `{}` is not declared; it is read as the unary predicate `{}` (as Fast Downward does)",
                            n.name, n.name
                        ),
                    ));
                } else if of_variable {
                    self.diags.push(Diag::warning(
                        n.span,
                        format!(
                            "undeclared type `{}`; no object has it, so nothing binds this variable",
                            n.name
                        ),
                    ));
                } else {
                    self.diags
                        .push(Diag::new(n.span, format!("undeclared type `{}`", n.name)));
                }
            }
        }
    }

    fn add_object(&mut self, k: &Typed, what: &str) {
        self.check_type(&k.ty, false);
        if let Some((_, prev)) = self.objects.get(&k.name.name) {
            let d = Diag::new(
                k.name.span,
                format!("{what} `{}` is declared twice", k.name.name),
            )
            .label(*prev, "first declared here");
            self.diags.push(d);
            return;
        }
        self.objects
            .insert(k.name.name.clone(), (k.ty.clone(), k.name.span));
    }

    fn check_params(&mut self, params: &[Typed]) {
        let mut seen: HashMap<&str, Span> = HashMap::new();
        for p in params {
            self.check_type(&p.ty, true);
            if let Some(prev) = seen.insert(&p.name.name, p.name.span) {
                self.diags.push(
                    Diag::new(
                        p.name.span,
                        format!("variable `?{}` is declared twice", p.name.name),
                    )
                    .label(prev, "first declared here"),
                );
            }
        }
    }

    fn term_type(&mut self, t: &Term, scope: &[(String, TypeRef)]) -> Option<TypeRef> {
        match t {
            Term::Var(v) => match scope.iter().rev().find(|(n, _)| *n == v.name) {
                Some((_, ty)) => Some(ty.clone()),
                None => {
                    self.diags.push(Diag::new(
                        v.span,
                        format!("undeclared variable `?{}`", v.name),
                    ));
                    None
                }
            },
            Term::Const(c) => match self.objects.get(&c.name) {
                Some((ty, _)) => Some(ty.clone()),
                None => {
                    self.diags.push(Diag::new(
                        c.span,
                        format!("undeclared constant or object `{}`", c.name),
                    ));
                    None
                }
            },
        }
    }

    fn check_args(
        &mut self,
        a: &Atom,
        decl_params: &[Typed],
        what: &str,
        scope: &[(String, TypeRef)],
    ) {
        if decl_params.len() != a.args.len() {
            self.diags.push(Diag::new(
                a.predicate.span,
                format!(
                    "{what} `{}` takes {} argument{}, found {}",
                    a.predicate.name,
                    decl_params.len(),
                    if decl_params.len() == 1 { "" } else { "s" },
                    a.args.len()
                ),
            ));
            return;
        }
        for (t, p) in a.args.iter().zip(decl_params) {
            let Some(ty) = self.term_type(t, scope) else {
                continue;
            };
            let undeclared = ty
                .names()
                .iter()
                .chain(p.ty.names().iter())
                .any(|n| !self.types.declared(n));
            let ok = undeclared
                || match t {
                    Term::Const(_) => self.types.fits(&ty, &p.ty),
                    Term::Var(_) => self.types.overlaps(&ty, &p.ty),
                };
            if !ok {
                let name = match t {
                    Term::Var(v) => format!("?{}", v.name),
                    Term::Const(c) => c.name.clone(),
                };
                // Fast Downward's translator does not type atoms: the atom keeps its meaning
                // (true only where the initial state or an effect makes it so).
                self.diags.push(Diag::warning(
                    t.ident().span,
                    format!(
                        "argument `{name}` of type `{}` does not fit parameter `?{}` of type `{}` of {what} `{}`",
                        type_name(&ty),
                        p.name.name,
                        type_name(&p.ty),
                        a.predicate.name
                    ),
                ));
            }
        }
    }

    fn atom(&mut self, a: &Atom, scope: &[(String, TypeRef)]) {
        let Some(decl) = self.preds.get(a.predicate.name.as_str()).copied() else {
            self.diags.push(Diag::new(
                a.predicate.span,
                format!("undeclared predicate `{}`", a.predicate.name),
            ));
            return;
        };
        self.used_preds.insert(a.predicate.name.clone());
        self.check_args(a, &decl.params, "predicate", scope);
    }

    fn with_vars(&mut self, scope: &[(String, TypeRef)], vars: &[Typed]) -> Vec<(String, TypeRef)> {
        self.check_params(vars);
        let mut s = scope.to_vec();
        s.extend(vars.iter().map(|v| (v.name.name.clone(), v.ty.clone())));
        s
    }

    fn cond(&mut self, c: &Condition, scope: &[(String, TypeRef)]) {
        match c {
            Condition::Atom(a) => self.atom(a, scope),
            Condition::Equal(a, b) => {
                self.term_type(a, scope);
                self.term_type(b, scope);
            }
            Condition::Not(c) => self.cond(c, scope),
            Condition::And(cs) | Condition::Or(cs) => {
                for c in cs {
                    self.cond(c, scope)
                }
            }
            Condition::Imply(a, b) => {
                self.cond(a, scope);
                self.cond(b, scope);
            }
            Condition::Exists(vs, b) | Condition::Forall(vs, b) => {
                let s = self.with_vars(scope, vs);
                self.cond(b, &s);
            }
        }
    }

    fn fluent(&mut self, a: &Atom, scope: &[(String, TypeRef)]) {
        let Some(decl) = self.funcs.get(a.predicate.name.as_str()).copied() else {
            self.diags.push(Diag::new(
                a.predicate.span,
                format!("undeclared function `{}`", a.predicate.name),
            ));
            return;
        };
        self.check_args(a, &decl.params, "function", scope);
    }

    fn effect(&mut self, e: &Effect, scope: &[(String, TypeRef)]) {
        match e {
            Effect::Add(a) | Effect::Delete(a) => self.atom(a, scope),
            Effect::And(es) => {
                for e in es {
                    self.effect(e, scope)
                }
            }
            Effect::Forall(vs, b) => {
                let s = self.with_vars(scope, vs);
                self.effect(b, &s);
            }
            Effect::When(c, b) => {
                self.cond(c, scope);
                self.effect(b, scope);
            }
            Effect::Increase(t, v) => {
                if t.predicate.name != "total-cost" || !t.args.is_empty() {
                    self.diags.push(Diag::new(
                        t.span,
                        "not supported: numeric effects other than `(increase (total-cost) ...)`",
                    ));
                } else {
                    self.fluent(t, scope);
                }
                match v {
                    NumExpr::Number(x) if *x < 0.0 => self
                        .diags
                        .push(Diag::new(t.span, "action costs must not be negative")),
                    NumExpr::Number(_) => {}
                    NumExpr::Fluent(f) => self.fluent(f, scope),
                }
            }
        }
    }
}

/// A predicate or function declared again: with the same number of parameters the last
/// declaration holds (as in Fast Downward's translator) and it is a warning; with another
/// number, atoms of one of them cannot be read (an error).
fn redeclared(prev: &PredicateDecl, p: &PredicateDecl, what: &str) -> Diag {
    let name = &p.name.name;
    let d = if prev.params.len() == p.params.len() {
        Diag::warning(
            p.name.span,
            format!("{what} `{name}` is declared twice; the last declaration holds"),
        )
    } else {
        Diag::new(
            p.name.span,
            format!(
                "{what} `{name}` is declared twice, with {} and {} parameters",
                prev.params.len(),
                p.params.len()
            ),
        )
    };
    d.label(prev.name.span, "first declared here")
}

/// Requirement flags that shelfbot does not know or does not support: a flag alone changes no
/// meaning (the unsupported features are errors where they are used), so each is a warning.
fn requirement_warnings(reqs: &[Ident]) -> Vec<Diag> {
    use super::parse::{REQUIREMENTS, UNSUPPORTED_REQUIREMENTS};
    reqs.iter()
        .filter_map(|r| {
            let n = r.name.as_str();
            if UNSUPPORTED_REQUIREMENTS.contains(&n) {
                Some(Diag::warning(
                    r.span,
                    format!(
                        "requirement `:{n}` is not supported; ignored, as nothing here uses it"
                    ),
                ))
            } else if !REQUIREMENTS.contains(&n) {
                Some(Diag::warning(
                    r.span,
                    format!("unknown requirement `:{n}`; ignored"),
                ))
            } else {
                None
            }
        })
        .collect()
}

fn scope_of(params: &[Typed]) -> Vec<(String, TypeRef)> {
    params
        .iter()
        .map(|p| (p.name.name.clone(), p.ty.clone()))
        .collect()
}

fn domain_checker(d: &Domain) -> Checker<'_> {
    let mut c = Checker::new(d);
    c.diags.extend(requirement_warnings(&d.requirements));
    let mut seen: HashMap<&str, &Action> = HashMap::new();
    for a in &d.actions {
        if let Some(prev) = seen.insert(&a.name.name, a) {
            // The same action twice is harmless (its ground operators repeat); two different
            // actions of one name would make a plan step ambiguous.
            let d = if prev == a {
                Diag::warning(
                    a.name.span,
                    format!(
                        "action `{}` is declared twice, the same both times",
                        a.name.name
                    ),
                )
            } else {
                Diag::new(
                    a.name.span,
                    format!(
                        "action `{}` is declared twice, differently (a plan step would be ambiguous)",
                        a.name.name
                    ),
                )
            };
            c.diags.push(d.label(prev.name.span, "first declared here"));
        }
        c.check_params(&a.params);
        let scope = scope_of(&a.params);
        if let Some(p) = &a.precondition {
            c.cond(p, &scope);
        }
        if let Some(e) = &a.effect {
            c.effect(e, &scope);
        }
    }
    for x in &d.derived {
        let head = Atom {
            predicate: x.head.name.clone(),
            args: x
                .head
                .params
                .iter()
                .map(|p| Term::Var(p.name.clone()))
                .collect(),
            span: x.head.name.span,
        };
        c.check_params(&x.head.params);
        let scope = scope_of(&x.head.params);
        c.atom(&head, &scope);
        c.cond(&x.body, &scope);
    }
    c
}

/// The meaning errors of a condition on its own (a goal template) against `d`, its free
/// variables typed by `scope`.
pub(crate) fn condition_errors(
    d: &Domain,
    c: &Condition,
    scope: &[(String, TypeRef)],
) -> Vec<Diag> {
    let mut ch = Checker::new(d);
    let before = ch.diags.len();
    for (_, t) in scope {
        ch.check_type(t, false);
    }
    ch.cond(c, scope);
    ch.diags
        .split_off(before)
        .into_iter()
        .filter(|d| d.severity == Severity::Error)
        .collect()
}

/// All meaning errors of a domain, in source order.
pub(crate) fn domain_errors(d: &Domain) -> Vec<Diag> {
    let mut diags: Vec<Diag> = domain_checker(d)
        .diags
        .into_iter()
        .filter(|d| d.severity == Severity::Error)
        .collect();
    diags.sort_by_key(|d| d.span.start);
    diags
}

/// Lints of a domain alone: predicates that nothing uses.
pub(crate) fn domain_warnings(d: &Domain, p: Option<&Problem>) -> Vec<Diag> {
    let mut c = domain_checker(d);
    if let Some(p) = p
        && let Some(g) = &p.goal
    {
        collect_preds(g, &mut c.used_preds);
    }
    let mut out: Vec<Diag> = c
        .diags
        .iter()
        .filter(|d| d.severity == Severity::Warning)
        .cloned()
        .collect();
    for decl in &d.predicates {
        if !c.used_preds.contains(&decl.name.name) {
            out.push(Diag::warning(
                decl.name.span,
                format!(
                    "predicate `{}` is never used by an action, axiom or goal",
                    decl.name.name
                ),
            ));
        }
    }
    out
}

fn collect_preds(c: &Condition, out: &mut HashSet<String>) {
    match c {
        Condition::Atom(a) => {
            out.insert(a.predicate.name.clone());
        }
        Condition::Equal(..) => {}
        Condition::Not(c) => collect_preds(c, out),
        Condition::And(cs) | Condition::Or(cs) => cs.iter().for_each(|c| collect_preds(c, out)),
        Condition::Imply(a, b) => {
            collect_preds(a, out);
            collect_preds(b, out);
        }
        Condition::Exists(_, b) | Condition::Forall(_, b) => collect_preds(b, out),
    }
}

/// All meaning errors of a problem against its (valid) domain; warnings for soft issues.
pub(crate) fn problem_diags(d: &Domain, p: &Problem) -> Vec<Diag> {
    let mut c = Checker::new(d);
    c.diags.clear();
    c.diags.extend(requirement_warnings(&p.requirements));
    let constants: HashSet<&str> = d.constants.iter().map(|k| k.name.name.as_str()).collect();
    for o in &p.objects {
        if constants.contains(o.name.name.as_str()) {
            // Several IPC problems repeat the domain's constants; harmless when the type fits.
            if let Some((ty, _)) = c.objects.get(&o.name.name)
                && !c.types.fits(ty, &o.ty)
                && !c.types.fits(&o.ty, ty)
            {
                c.diags.push(Diag::new(
                    type_span(&o.ty),
                    format!(
                        "object `{}` repeats a constant of type `{}` with type `{}`",
                        o.name.name,
                        type_name(ty),
                        type_name(&o.ty)
                    ),
                ));
            }
            continue;
        }
        c.add_object(o, "object");
    }
    for e in &p.init {
        match e {
            InitEntry::Atom(a) => c.atom(a, &[]),
            InitEntry::Assign(f, _) => c.fluent(f, &[]),
        }
    }
    if let Some(g) = &p.goal {
        c.cond(g, &[]);
    }
    if let Some(Metric::Minimize(e)) = &p.metric {
        match e {
            NumExpr::Fluent(f) => c.fluent(f, &[]),
            NumExpr::Number(_) => {}
        }
    }
    let mut diags = c.diags;
    if !p.domain.is_empty() && p.domain != d.name {
        diags.push(Diag::warning(
            Span::default(),
            format!(
                "problem is for domain `{}`, but the domain is `{}`",
                p.domain, d.name
            ),
        ));
    }
    diags.sort_by_key(|d| d.span.start);
    diags
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::parse;

    #[test]
    fn subtypes() {
        let d = parse::domain("(define (domain d) (:types a b - c c - d))").unwrap();
        let t = TypeTable::new(&d);
        assert!(t.is_subtype("a", "d"));
        assert!(!t.is_subtype("d", "a"));
        assert!(t.declared("d"));
    }
}
