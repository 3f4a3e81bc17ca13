//! Loading a package and checking it against its domain: the PDDL lint, the trees (every
//! action has one, every node is registered, every port is bound to an action parameter),
//! `anomalies.yaml` (rule names and parameters, goal templates type-checked by the planner).
//! Every problem carries its file, line and column; nothing here panics on input.
//!
//! May depend on: planner (parser, checks, AST), perception (the detection rules), skills
//! (the BT factory, the store nodes); external crates serde, serde-saphyr, roxmltree.

use super::templates::{flags_items, AnomalyType, VARIABLES};
use super::{Package, Problem, Sources};
use crate::perception::scan::RuleSpec;
use crate::planner::ast::{Atom, Condition, Domain};
use crate::skills::bt::{BtError, Factory};
use crate::skills::store::{register_store_stand_ins, STORE_NODES};
use serde::Deserialize;
use serde_saphyr::Spanned;
use std::collections::HashMap;

/// Checks every part of `s`: the package when nothing is wrong with it, and every problem.
pub(super) fn check(s: &Sources) -> (Option<Package>, Vec<Problem>) {
    let mut problems = Vec::new();
    let domain = domain(s, &mut problems);
    let trees = trees(s, domain.as_ref(), &mut problems);
    let types = anomalies(s, domain.as_ref(), &mut problems);
    let package = match (domain, types) {
        (Some(domain), Some(types)) if problems.is_empty() => Some(Package {
            dir: s.dir.clone(),
            domain,
            trees,
            types,
        }),
        _ => None,
    };
    (package, problems)
}

/// `domain.pddl`: the errors of `shelfbot check` (warnings are not problems).
fn domain(s: &Sources, problems: &mut Vec<Problem>) -> Option<Domain> {
    let file = s.file("domain.pddl");
    let Some(text) = s.text("domain.pddl") else {
        problems.push(Problem::new(
            &file,
            1,
            1,
            "missing: every package has a domain.pddl",
        ));
        return None;
    };
    let errors: Vec<Problem> = crate::planner::check_files(text, &file, None)
        .into_iter()
        .filter(|d| !d.is_warning())
        .map(|d| Problem::new(&file, d.line(), d.column(), d.message()))
        .collect();
    if !errors.is_empty() {
        problems.extend(errors);
        return None;
    }
    match crate::planner::parse_domain(text, &file) {
        Ok(d) => {
            let missing = vocabulary_problems(&d, &file);
            let ok = missing.is_empty();
            problems.extend(missing);
            ok.then_some(d)
        }
        Err(e) => {
            problems.push(Problem::new(&file, e.line(), e.column(), e.message()));
            None
        }
    }
}

/// The facts the store writes whatever the package (the knowledge base's start state, what
/// ScanRow observes): `(predicate, arity)`.
pub const STORE_FACTS: &[(&str, usize)] = &[
    ("robot-at", 2),
    ("hand-empty", 1),
    ("item-at", 2),
    ("group-row", 2),
    ("aligned", 1),
];

/// A domain must declare the predicates of [`STORE_FACTS`] with their arity.
fn vocabulary_problems(d: &Domain, file: &str) -> Vec<Problem> {
    STORE_FACTS
        .iter()
        .filter(|(p, n)| {
            !d.predicates
                .iter()
                .any(|x| x.name.name == *p && x.params.len() == *n)
        })
        .map(|(p, n)| {
            let m = format!(
                "the store writes `{p}` facts ({n} argument(s)), so the domain must declare it"
            );
            Problem::new(file, 1, 1, m)
        })
        .collect()
}

/// A tree-loading error as a problem (at the start of `file` when it has no location).
fn bt_problem(file: &str, e: BtError) -> Problem {
    match e {
        BtError::Xml { at, message } => Problem::new(
            &at.source,
            at.line as usize,
            at.column as usize,
            format!("malformed XML: {message}"),
        ),
        BtError::Invalid { at, message } => {
            Problem::new(&at.source, at.line as usize, at.column as usize, message)
        }
        BtError::UnknownNode { at, id } => {
            let known: Vec<&str> = STORE_NODES.iter().map(|(n, _)| *n).collect();
            Problem::new(
                &at.source,
                at.line as usize,
                at.column as usize,
                format!(
                    "unknown node `{id}`: neither a built-in node nor a store node ({})",
                    known.join(", ")
                ),
            )
        }
        other => Problem::new(file, 1, 1, other.to_string()),
    }
}

/// `trees/*.xml`: each loads on a factory with the store nodes registered; each action of the
/// domain has a tree; every store node's ports are set, and every `{key}` is a parameter of
/// the tree's action (of some action, in a shared subtree).
fn trees(
    s: &Sources,
    domain: Option<&Domain>,
    problems: &mut Vec<Problem>,
) -> Vec<(String, String)> {
    let files: Vec<(String, String)> = s
        .files
        .iter()
        .filter(|(n, _)| n.starts_with("trees/"))
        .map(|(n, t)| (s.file(n), t.clone()))
        .collect();
    let mut factory = Factory::with_builtins();
    register_store_stand_ins(&mut factory);
    let refs: Vec<(&str, &str)> = files
        .iter()
        .map(|(n, t)| (n.as_str(), t.as_str()))
        .collect();
    for (i, e) in factory.register_xml_files(&refs) {
        problems.push(bt_problem(&files[i].0, e));
    }
    let Some(domain) = domain else {
        return files;
    };
    let ids = factory.tree_ids();
    for a in &domain.actions {
        if !ids.contains(&a.name.name) {
            let (line, column) = a.name.span.location(s.text("domain.pddl").unwrap_or(""));
            problems.push(Problem::new(
                &s.file("domain.pddl"),
                line,
                column,
                format!(
                    "action `{}` has no tree: add trees/{}.xml with <BehaviorTree ID=\"{}\">",
                    a.name.name, a.name.name, a.name.name
                ),
            ));
        }
    }
    for (file, text) in &files {
        problems.extend(port_problems(file, text, domain));
    }
    files
}

/// The parameter names (without `?`) a tree's `{key}`s may use: its action's, or, for a
/// shared subtree, any action's.
fn params_of(domain: &Domain, tree: &str) -> Vec<String> {
    let names = |a: &crate::planner::ast::Action| -> Vec<String> {
        a.params.iter().map(|p| p.name.name.clone()).collect()
    };
    match domain.actions.iter().find(|a| a.name.name == tree) {
        Some(a) => names(a),
        None => domain.actions.iter().flat_map(names).collect(),
    }
}

fn port_problems(file: &str, text: &str, domain: &Domain) -> Vec<Problem> {
    let Ok(doc) = roxmltree::Document::parse(text) else {
        return Vec::new(); // reported by the factory
    };
    let at = |n: roxmltree::Node<'_, '_>| {
        let p = doc.text_pos_at(n.range().start);
        (p.row as usize, p.col as usize)
    };
    let mut out = Vec::new();
    for bt in doc.descendants().filter(|n| n.has_tag_name("BehaviorTree")) {
        let id = bt.attribute("ID").unwrap_or_default();
        let params = params_of(domain, id);
        for n in bt.descendants().filter(|n| n.is_element()) {
            let (line, column) = at(n);
            let tag = n.tag_name().name();
            if let Some((_, ports)) = STORE_NODES.iter().find(|(k, _)| *k == tag) {
                for p in ports.iter().filter(|p| n.attribute(**p).is_none()) {
                    let m = format!("node `{tag}` leaves port `{p}` unbound");
                    out.push(Problem::new(file, line, column, m));
                }
            }
            for a in n.attributes() {
                let v = a.value().trim();
                let Some(key) = v.strip_prefix('{').and_then(|v| v.strip_suffix('}')) else {
                    continue;
                };
                if !params.iter().any(|p| p == key) {
                    let m = format!(
                        "port `{}` of `{tag}` reads `{{{key}}}`, which is not a parameter of \
                         action `{id}` (its parameters: {})",
                        a.name(),
                        params
                            .iter()
                            .map(|p| format!("?{p}"))
                            .collect::<Vec<_>>()
                            .join(" ")
                    );
                    out.push(Problem::new(file, line, column, m));
                }
            }
        }
    }
    out
}

/// `anomalies.yaml` as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AnomaliesFile {
    types: HashMap<Spanned<String>, TypeSpec>,
}

/// One type of `anomalies.yaml`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TypeSpec {
    rule: Spanned<RuleSpec>,
    goal: Spanned<String>,
    #[serde(default)]
    retract: Option<Spanned<String>>,
    #[serde(default)]
    reason: Option<String>,
}

/// `anomalies.yaml`: the types, in file order, when every one of them is right.
fn anomalies(
    s: &Sources,
    domain: Option<&Domain>,
    problems: &mut Vec<Problem>,
) -> Option<Vec<AnomalyType>> {
    let file = s.file("anomalies.yaml");
    let Some(text) = s.text("anomalies.yaml") else {
        problems.push(Problem::new(
            &file,
            1,
            1,
            "missing: every package has an anomalies.yaml",
        ));
        return None;
    };
    let parsed: AnomaliesFile = match serde_saphyr::from_str(text) {
        Ok(p) => p,
        Err(e) => {
            let (line, column) = e.location().map_or((1, 1), |l| (l.line(), l.column()));
            problems.push(Problem::new(
                &file,
                line as usize,
                column as usize,
                e.to_string(),
            ));
            return None;
        }
    };
    let mut specs: Vec<(Spanned<String>, TypeSpec)> = parsed.types.into_iter().collect();
    specs.sort_by_key(|(k, _)| (k.referenced.line(), k.referenced.column()));
    let before = problems.len();
    let mut types = Vec::new();
    for (name, spec) in specs {
        let t = anomaly_type(&file, text, domain, &name.value, spec, &types, problems);
        types.extend(t);
    }
    (problems.len() == before && domain.is_some()).then_some(types)
}

fn loc<T>(s: &Spanned<T>) -> (usize, usize) {
    (s.referenced.line() as usize, s.referenced.column() as usize)
}

/// One type, checked: its rule's parameters, its rule not taken by an earlier type, its
/// templates against the domain.
fn anomaly_type(
    file: &str,
    text: &str,
    domain: Option<&Domain>,
    name: &str,
    spec: TypeSpec,
    earlier: &[AnomalyType],
    problems: &mut Vec<Problem>,
) -> Option<AnomalyType> {
    let (line, column) = loc(&spec.rule);
    let rule = spec.rule.value;
    if let Some(m) = rule.invalid() {
        problems.push(Problem::new(
            file,
            line,
            column,
            format!("type `{name}`: {m}"),
        ));
    }
    if let Some(t) = earlier.iter().find(|t| t.rule.rule() == rule.rule()) {
        let m = format!(
            "type `{name}`: rule {:?} already reports type `{}` (each rule reports one type)",
            rule.rule(),
            t.name
        );
        problems.push(Problem::new(file, line, column, m));
    }
    let domain = domain?;
    let goal = template(
        file,
        text,
        domain,
        name,
        &spec.goal,
        flags_items(rule.rule()),
        problems,
    );
    let retract = match &spec.retract {
        Some(r) => template(
            file,
            text,
            domain,
            name,
            r,
            flags_items(rule.rule()),
            problems,
        ),
        None => Some(Vec::new()),
    };
    let t = AnomalyType {
        name: name.to_string(),
        rule,
        goal: goal?,
        retract: retract?,
        reason: spec.reason,
    };
    if t.uses("stock") && t.uses("home-row") {
        let (line, column) = loc(&spec.goal);
        let m = format!("type `{name}`: a template takes ?stock or ?home-row, not both");
        problems.push(Problem::new(file, line, column, m));
        return None;
    }
    Some(t)
}

/// Where position `(line, column)` of a template written at `at` in the YAML text is in the
/// file (a quoted scalar starts one column after its quote; the later lines of a block
/// scalar are indented as its first).
fn in_file(text: &str, at: (usize, usize), line: usize, column: usize) -> (usize, usize) {
    if line > 1 {
        return (at.0 + line - 1, column + at.1 - 1);
    }
    let quoted = text
        .lines()
        .nth(at.0.saturating_sub(1))
        .and_then(|l| l.chars().nth(at.1.saturating_sub(1)))
        .is_some_and(|c| c == '"' || c == '\'');
    (at.0, at.1 + column - 1 + usize::from(quoted))
}

/// A goal (or retract) template: parsed and type-checked by the planner, a conjunction of
/// atoms whose variables the type's rule can bind.
fn template(
    file: &str,
    text: &str,
    domain: &Domain,
    name: &str,
    src: &Spanned<String>,
    items: bool,
    problems: &mut Vec<Problem>,
) -> Option<Vec<Atom>> {
    let at = loc(src);
    let vars: Vec<(&str, &str)> = VARIABLES
        .iter()
        .filter(|(v, _, _)| items || (*v != "item" && *v != "home-row"))
        .map(|(v, t, _)| (*v, *t))
        .collect();
    let cond = match crate::planner::parse_condition(domain, &src.value, file, &vars) {
        Ok(c) => c,
        Err(es) => {
            for e in es {
                let (l, c) = in_file(text, at, e.line(), e.column());
                let mut m = format!("type `{name}`: {}", e.message());
                if !items && e.message().starts_with("undeclared variable") {
                    m.push_str(
                        " (this type's rule flags no item: ?item and ?home-row have no value)",
                    );
                }
                problems.push(Problem::new(file, l, c, m));
            }
            return None;
        }
    };
    let mut atoms = Vec::new();
    if !flatten(cond, &mut atoms) {
        let m = format!("type `{name}`: a template is an atom or an `(and ...)` of atoms");
        problems.push(Problem::new(file, at.0, at.1, m));
        return None;
    }
    Some(atoms)
}

fn flatten(c: Condition, out: &mut Vec<Atom>) -> bool {
    match c {
        Condition::Atom(a) => {
            out.push(a);
            true
        }
        Condition::And(cs) => cs.into_iter().all(|c| flatten(c, out)),
        _ => false,
    }
}
