//! An anomaly type of a package: its detection rule, its goal template and the facts it
//! retracts, with the variables a template may name and their binding to ground facts.
//!
//! May depend on: planner (the AST), perception (the detection rules).

use crate::perception::scan::{DetectionRule, RuleSpec};
use crate::planner::ast::{Atom, Term};

/// The variables a goal template may name: `(name, PDDL type, what it is bound to)`. The
/// pipeline binds them for each anomaly found.
pub const VARIABLES: &[(&str, &str, &str)] = &[
    (
        "item",
        "item",
        "the flagged item (rules that flag an item only: not empty-row, not gaps)",
    ),
    ("row", "shelf-row", "the row the anomaly was found in"),
    (
        "home-row",
        "location",
        "where a stray item goes: the row it looks like when that row has room (or is being \
         regrouped), else the buffer, as the scenario's goal policy says",
    ),
    (
        "stock",
        "item",
        "each backroom item of the row's product group, one per empty slot the anomaly covers \
         (the whole row for empty-row, the gap for gaps): the template is written once per item",
    ),
];

/// One anomaly type: what finds it, what fixes it.
#[derive(Debug, Clone, PartialEq)]
pub struct AnomalyType {
    /// Its name (`misaligned`): what perception reports and the report shows.
    pub name: String,
    /// The detection rule of perception's library, with its parameters.
    pub rule: RuleSpec,
    /// The goal template: atoms over the domain's predicates and [`VARIABLES`].
    pub goal: Vec<Atom>,
    /// Facts removed from the knowledge base before the goal is written (`(aligned ?item)`).
    pub retract: Vec<Atom>,
    /// The correction's reason in the report (`{row}`, `{item}`, `{group}` filled in).
    pub reason: Option<String>,
}

impl AnomalyType {
    /// Whether the goal or the retracted facts name variable `var` (without `?`).
    ///
    /// ```
    /// let p = shelfbot::package::Package::builtin().unwrap();
    /// let t = p.anomaly_type("out-of-stock").unwrap();
    /// assert!(t.uses("stock") && !t.uses("item"));
    /// ```
    pub fn uses(&self, var: &str) -> bool {
        self.goal
            .iter()
            .chain(&self.retract)
            .flat_map(|a| &a.args)
            .any(|t| matches!(t, Term::Var(v) if v.name == var))
    }

    /// The correction's reason with `{row}`, `{item}` and `{group}` filled in (empty when the
    /// type gives none).
    pub fn reason_for(&self, row: &str, item: &str, group: &str) -> String {
        self.reason
            .as_deref()
            .unwrap_or_default()
            .replace("{row}", row)
            .replace("{item}", item)
            .replace("{group}", group)
    }

    /// Whether the rule flags an item (so `?item` and `?home-row` have values).
    pub fn flags_items(&self) -> bool {
        flags_items(self.rule.rule())
    }
}

/// Whether `rule` flags an item (empty-row and gaps flag places, not items).
pub fn flags_items(rule: DetectionRule) -> bool {
    !matches!(rule, DetectionRule::EmptyRow | DetectionRule::Gaps)
}

/// Values of the template variables for one anomaly.
///
/// ```
/// use shelfbot::package::Binding;
/// let p = shelfbot::package::Package::builtin().unwrap();
/// let t = p.anomaly_type("misaligned").unwrap();
/// let b = Binding::new().with("item", "j3").with("row", "a-top");
/// let goal: Vec<_> = t.goal.iter().filter_map(|a| b.fact(a)).collect();
/// assert_eq!(goal[0], ("aligned".to_string(), vec!["j3".to_string()]));
/// assert_eq!(goal[1].1, ["j3", "a-top"]);
/// ```
#[derive(Debug, Clone, Default)]
pub struct Binding {
    vars: Vec<(String, String)>,
}

impl Binding {
    /// No variable bound.
    pub fn new() -> Self {
        Self::default()
    }

    /// The binding with `var` (without `?`) set to `value`.
    pub fn with(mut self, var: &str, value: &str) -> Self {
        self.vars.retain(|(v, _)| v != var);
        self.vars.push((var.to_string(), value.to_string()));
        self
    }

    /// `atom` as a ground fact `(predicate, args)`; `None` when a variable is unbound.
    pub fn fact(&self, atom: &Atom) -> Option<(String, Vec<String>)> {
        let args = atom
            .args
            .iter()
            .map(|t| match t {
                Term::Var(v) => self
                    .vars
                    .iter()
                    .find(|(n, _)| *n == v.name)
                    .map(|(_, x)| x.clone()),
                Term::Const(c) => Some(c.name.clone()),
            })
            .collect::<Option<Vec<String>>>()?;
        Some((atom.predicate.name.clone(), args))
    }
}
