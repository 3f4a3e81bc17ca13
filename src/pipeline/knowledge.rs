//! From scenario and perception to knowledge-base facts and a goal.
//!
//! What the robot knows a priori (the store's prior knowledge): the locations (rows, the
//! buffer, its start), which product group each row is meant for, where every item stands.
//! What perception adds: which items are out of context and where each one belongs. The goal
//! comes from the package: each anomaly's type has a goal template ([`add_goal`] binds it);
//! this module knows the variables, not the types.

use super::perceive::Anomaly;
use crate::kb::{Fact, KbError, KnowledgeBase};
use crate::package::{AnomalyType, Binding, Package};
use crate::perception::scan::DetectionRule;
use crate::planner::ast::{Atom, Domain, Problem};
use crate::report::{Correction, Perception};
use crate::scenario::{Policy, Scenario};
use crate::skills::exec::{ExecError, GroundFact, KnowledgeStore, Observation};
use crate::world::LocationKind;
use std::collections::{BTreeMap, BTreeSet};

/// How many items the buffer table takes.
pub const BUFFER_CAPACITY: usize = 8;

/// The objects and facts of the store, without a goal.
pub fn store_kb(domain: &Domain, scenario: &Scenario) -> Result<KnowledgeBase, KbError> {
    let world = &scenario.world;
    let mut kb = KnowledgeBase::new(domain);
    let robot = &scenario.spec.robot.id;
    kb.add_object(robot, "robot")?;
    for g in &scenario.spec.groups {
        kb.add_object(&g.id.value, "product-group")?;
    }
    let has_buffer_type = domain.types.iter().any(|t| t.name.name == "buffer");
    for loc in world.locations.values() {
        let ty = match loc.kind {
            LocationKind::Row => "shelf-row",
            LocationKind::Buffer if has_buffer_type => "buffer",
            LocationKind::Buffer | LocationKind::Start => "location",
        };
        kb.add_object(&loc.id, ty)?;
    }
    for it in &world.items {
        kb.add_object(&it.id, "item")?;
    }
    let counted = has_capacity(domain);
    if counted {
        let n = capacities(scenario).values().copied().max().unwrap_or(0);
        for k in 0..=n {
            kb.add_object(&count(k), "count")?;
        }
        for k in 0..n {
            kb.add_fact(Fact::new("succ", [count(k), count(k + 1)]))?;
        }
    }
    if domain.predicates.iter().any(|p| p.name.name == "aligned") {
        // The records know no orientation: every item counts as aligned until perception
        // says otherwise.
        for it in &world.items {
            kb.add_fact(Fact::new("aligned", [it.id.as_str()]))?;
        }
    }
    // a fleet's robot that begins a task away from its start stands at `{robot}-here`
    let here = crate::world::here_location(robot);
    let start = if world.locations.contains_key(&here) {
        here
    } else {
        format!("{robot}-start")
    };
    kb.add_fact(Fact::new("robot-at", [robot.as_str(), start.as_str()]))?;
    kb.add_fact(Fact::new("hand-empty", [robot.as_str()]))?;
    for row in &world.rows {
        for item in row.contents.iter().flatten() {
            kb.add_fact(Fact::new("item-at", [item.as_str(), row.id.as_str()]))?;
        }
        if let Some(g) = &row.group {
            kb.add_fact(Fact::new("group-row", [g.as_str(), row.id.as_str()]))?;
        }
    }
    for id in &scenario.spec.buffer.stock {
        kb.add_fact(Fact::new(
            "item-at",
            [id.value.as_str(), world.buffer_id.as_str()],
        ))?;
    }
    if counted {
        refresh_free(&mut kb, scenario)?;
    }
    if domain.functions.iter().any(|f| f.name.name == "distance") {
        let ids: Vec<&String> = world.locations.keys().collect();
        for a in &ids {
            for b in &ids {
                if a != b {
                    let d = world.distance(a, b).unwrap_or(0.0);
                    // costs in centimetres keep them integral for planners that want that
                    kb.set_fluent(
                        Fact::new("distance", [a.as_str(), b.as_str()]),
                        (d * 100.0).round(),
                    )?;
                }
            }
        }
    }
    Ok(kb)
}

fn count(k: usize) -> String {
    format!("n{k}")
}

fn has_capacity(domain: &Domain) -> bool {
    domain.types.iter().any(|t| t.name.name == "count")
        && domain.predicates.iter().any(|p| p.name.name == "free")
}

/// How many items each location holds: a row its slots, the buffer [`BUFFER_CAPACITY`], the
/// start point none.
pub fn capacities(scenario: &Scenario) -> BTreeMap<String, usize> {
    let world = &scenario.world;
    world
        .locations
        .values()
        .map(|l| {
            let cap = match l.kind {
                LocationKind::Row => world.row(&l.id).map_or(0, |r| r.slots.len()),
                LocationKind::Buffer => BUFFER_CAPACITY.max(scenario.spec.buffer.stock.len()),
                LocationKind::Start => 0,
            };
            (l.id.clone(), cap)
        })
        .collect()
}

/// Rewrites the `item-at` facts (and the `free` counts) from where the scenario's world says
/// the items stand now: in a row's slots, or on the buffer table. For a store some robots have
/// already worked on (a fleet's later tasks), after [`store_kb`] of a scenario whose world is
/// the store as it is now.
pub fn set_item_locations(
    kb: &mut KnowledgeBase,
    domain: &Domain,
    scenario: &Scenario,
) -> Result<(), KbError> {
    let world = &scenario.world;
    let old: Vec<Fact> = kb.facts_of("item-at").cloned().collect();
    for f in &old {
        kb.remove_fact(f);
    }
    for row in &world.rows {
        for item in row.contents.iter().flatten() {
            kb.add_fact(Fact::new("item-at", [item.as_str(), row.id.as_str()]))?;
        }
    }
    for it in world.items.iter().filter(|i| i.present) {
        if world.locate(it.position).as_deref() == Some(world.buffer_id.as_str()) {
            kb.add_fact(Fact::new(
                "item-at",
                [it.id.as_str(), world.buffer_id.as_str()],
            ))?;
        }
    }
    if has_capacity(domain) {
        refresh_free(kb, scenario)?;
    }
    Ok(())
}

/// Rewrites the `(free ?l ?n)` facts from the `item-at` facts and the capacities.
fn refresh_free(kb: &mut KnowledgeBase, scenario: &Scenario) -> Result<(), KbError> {
    let caps = capacities(scenario);
    let old: Vec<Fact> = kb.facts_of("free").cloned().collect();
    for f in &old {
        kb.remove_fact(f);
    }
    let mut used: BTreeMap<String, usize> = BTreeMap::new();
    for f in kb.facts_of("item-at") {
        if let Some(l) = f.args.get(1) {
            *used.entry(l.clone()).or_default() += 1;
        }
    }
    for (l, cap) in caps {
        let n = cap.saturating_sub(used.get(&l).copied().unwrap_or(0));
        kb.add_fact(Fact::new("free", [l.clone(), count(n)]))?;
    }
    Ok(())
}

/// Writes the goal of every anomaly into the KB from its type's goal template (the
/// scenario's package): the variables bound from the anomaly (`?item`, `?row`, `?home-row`,
/// `?stock`, see [`crate::package::VARIABLES`]), the type's `retract` facts removed first.
/// An anomaly of a type the package does not know is left alone. Returns the corrections, in
/// anomaly order.
pub fn add_goal(
    kb: &mut KnowledgeBase,
    scenario: &Scenario,
    perception: &Perception,
    package: &Package,
) -> Result<Vec<Correction>, KbError> {
    let mut goals = Goals {
        kb,
        scenario,
        buffer: scenario.world.buffer_id.clone(),
        free: free_slots(scenario, perception, package),
        restocking: Vec::new(),
        corrections: Vec::new(),
    };
    for a in &perception.anomalies {
        if let Some(t) = package.anomaly_type(&a.kind) {
            goals.apply(t, a)?;
        }
    }
    Ok(goals.corrections)
}

/// Whether anomalies of `t` send their item elsewhere (its template names `?home-row`).
fn moves_item(t: Option<&AnomalyType>) -> bool {
    t.is_some_and(|t| t.uses("home-row"))
}

/// Free slots per row, counting the flagged items that leave a row as room there.
fn free_slots(
    scenario: &Scenario,
    perception: &Perception,
    package: &Package,
) -> BTreeMap<String, usize> {
    scenario
        .world
        .rows
        .iter()
        .map(|r| {
            let leaving = perception
                .anomalies
                .iter()
                .filter(|a| a.row == r.id && moves_item(package.anomaly_type(&a.kind)))
                .count();
            (
                r.id.clone(),
                r.contents.iter().filter(|c| c.is_none()).count() + leaving,
            )
        })
        .collect()
}

/// The goal being written: each anomaly's template bound and added, with its corrections.
struct Goals<'a> {
    kb: &'a mut KnowledgeBase,
    scenario: &'a Scenario,
    buffer: String,
    /// Free slots per row, minus what earlier corrections already claimed.
    free: BTreeMap<String, usize>,
    /// Backroom items already sent to a row.
    restocking: Vec<String>,
    corrections: Vec<Correction>,
}

impl Goals<'_> {
    fn correction(&mut self, item: &str, from: &str, to: &str, reason: String) {
        self.corrections.push(Correction {
            item: item.to_string(),
            from: from.to_string(),
            to: to.to_string(),
            reason,
        });
    }

    fn add(&mut self, atoms: &[Atom], b: &Binding) -> Result<(), KbError> {
        for (p, args) in atoms.iter().filter_map(|a| b.fact(a)) {
            self.kb
                .add_goal(Fact::new(&p, args.iter().map(String::as_str)), true)?;
        }
        Ok(())
    }

    /// One anomaly: its retracted facts removed, its template bound and added.
    fn apply(&mut self, t: &AnomalyType, a: &Anomaly) -> Result<(), KbError> {
        if t.uses("stock") {
            return self.restock(t, a);
        }
        let item = a.item.clone().unwrap_or_default();
        if t.uses("item") && a.item.is_none() {
            return Ok(());
        }
        let mut b = Binding::new().with("row", &a.row).with("item", &item);
        for (p, args) in t.retract.iter().filter_map(|x| b.fact(x)) {
            self.kb
                .remove_fact(&Fact::new(&p, args.iter().map(String::as_str)));
        }
        let (to, why) = if t.uses("home-row") {
            self.home_row(t, a)
        } else {
            let group = self.group(&a.row).unwrap_or_default();
            (a.row.clone(), t.reason_for(&a.row, &item, &group))
        };
        b = b.with("home-row", &to);
        self.add(&t.goal, &b)?;
        self.correction(&item, &a.row, &to, why);
        Ok(())
    }

    fn group(&self, row: &str) -> Option<String> {
        self.scenario.world.row(row).and_then(|r| r.group.clone())
    }

    /// A `?stock` template: written once per backroom item of the row's group (what the
    /// records say stands at the buffer), up to the empty slots the anomaly covers.
    fn restock(&mut self, t: &AnomalyType, a: &Anomaly) -> Result<(), KbError> {
        let world = &self.scenario.world;
        let buffer = self.buffer.clone();
        let what = match t.reason_for(&a.row, "", "") {
            w if w.is_empty() => format!("row {} has empty slots", a.row),
            w => w,
        };
        let Some(group) = self.group(&a.row) else {
            let why = format!("{what}, and no group is known for it");
            self.correction("", &buffer, &a.row, why);
            return Ok(());
        };
        let slots = world.row(&a.row).map_or(0, |r| r.slots.len());
        let stock: Vec<String> = self
            .scenario
            .spec
            .buffer
            .stock
            .iter()
            .map(|i| i.value.clone())
            .filter(|i| world.item(i).is_some_and(|w| w.group == group))
            .filter(|i| !self.restocking.contains(i))
            .take(a.empty_slots.unwrap_or(slots))
            .collect();
        if stock.is_empty() {
            let why = format!("{what} and the backroom has no {group}");
            self.correction("", &buffer, &a.row, why);
        }
        for i in stock {
            let b = Binding::new().with("row", &a.row).with("stock", &i);
            for (p, args) in t.retract.iter().filter_map(|x| b.fact(x)) {
                self.kb
                    .remove_fact(&Fact::new(&p, args.iter().map(String::as_str)));
            }
            self.add(&t.goal, &b)?;
            let why = format!("{what}: restock {group} from the backroom");
            self.correction(&i, &buffer, &a.row, why);
            self.restocking.push(i);
        }
        Ok(())
    }

    /// Where a stray (misplaced or shuffled) item goes: to the row it looks like when that row
    /// has room (or, for a shuffled row found by the two-clusters rule, is being regrouped),
    /// else to the buffer. Returns the place and why.
    fn home_row(&mut self, t: &AnomalyType, a: &Anomaly) -> (String, String) {
        let world = &self.scenario.world;
        let buffer = self.buffer.clone();
        let regroup = t.rule.rule() == DetectionRule::TwoClusters;
        match (self.scenario.spec.goal.policy, &a.belongs_to) {
            (Policy::GroupRow, Some(row)) if self.free.get(row).copied().unwrap_or(0) > 0 => {
                if let Some(n) = self.free.get_mut(row) {
                    *n -= 1;
                }
                (row.clone(), format!("it looks like the items of row {row}"))
            }
            (Policy::GroupRow, Some(row))
                if regroup && world.row(row).is_some_and(|r| !r.slots.is_empty()) =>
            {
                // shuffled rows: the items leaving that row make room
                (
                    row.clone(),
                    format!("it looks like the items of row {row} (regroup)"),
                )
            }
            (Policy::GroupRow, Some(row)) => (
                buffer,
                format!("it looks like the items of row {row}, which has no free slot"),
            ),
            (Policy::GroupRow, None) => (buffer, "it looks like no row's items".to_string()),
            (Policy::Buffer, _) => (buffer, "policy: buffer".to_string()),
        }
    }
}

/// Whether a plan for a task with fewer objects is a plan for the full task: true when no
/// precondition, goal or effect of the domain quantifies over objects (`forall`, `exists`)
/// and no derived predicate does, so that leaving an object out changes nothing the
/// remaining actions can see.
pub fn reducible(domain: &Domain) -> bool {
    use crate::planner::ast::{Condition, Effect};
    fn cond(c: &Condition) -> bool {
        match c {
            Condition::Exists(..) | Condition::Forall(..) => false,
            Condition::Not(c) => cond(c),
            Condition::And(cs) | Condition::Or(cs) => cs.iter().all(cond),
            Condition::Imply(a, b) => cond(a) && cond(b),
            Condition::Atom(_) | Condition::Equal(..) => true,
        }
    }
    fn eff(e: &Effect) -> bool {
        match e {
            Effect::Forall(..) => false,
            Effect::And(es) => es.iter().all(eff),
            Effect::When(c, e) => cond(c) && eff(e),
            Effect::Add(_) | Effect::Delete(_) | Effect::Increase(..) => true,
        }
    }
    domain.derived.is_empty()
        && domain
            .actions
            .iter()
            .all(|a| a.precondition.as_ref().is_none_or(cond) && a.effect.as_ref().is_none_or(eff))
}

/// The objects a plan can need in the store: every object that is neither an item nor a
/// location (the robot, product groups, counts), the items a goal names or the robot holds,
/// and the locations where the robot or one of those items is, the buffer, and every
/// location a goal names. Every other item is occupancy (it is counted in the `free` facts of
/// its row) and every other row a place the plan never needs to go: a store of thousands of
/// items grounds into the few hundred operators its anomalies need.
pub fn planning_objects(kb: &KnowledgeBase, scenario: &Scenario) -> BTreeSet<String> {
    let world = &scenario.world;
    let is_item = |o: &str| kb.type_of(o).is_some_and(|t| kb.is_subtype(t, "item"));
    let is_location = |o: &str| kb.type_of(o).is_some_and(|t| kb.is_subtype(t, "location"));
    let mut keep: BTreeSet<String> = kb
        .objects()
        .filter(|(o, _)| !is_item(o) && !is_location(o))
        .map(|(o, _)| o.to_string())
        .collect();
    keep.insert(world.buffer_id.clone());
    for g in kb.goal() {
        keep.extend(g.args.iter().cloned());
    }
    for f in kb.facts_of("holding").chain(kb.facts_of("robot-at")) {
        keep.extend(f.args.iter().cloned());
    }
    let located: Vec<String> = kb
        .facts_of("item-at")
        .filter(|f| keep.contains(&f.args[0]))
        .filter_map(|f| f.args.get(1).cloned())
        .collect();
    keep.extend(located);
    keep
}

/// The live knowledge of a run, as the executor sees it: the knowledge base, kept consistent
/// (free-slot counts follow the items), with goals revised when an item turns out to be gone.
pub struct StoreKnowledge<'a> {
    /// The knowledge base.
    pub kb: KnowledgeBase,
    scenario: &'a Scenario,
    name: String,
    counted: bool,
    /// Whether the planner gets the whole store ([`planning_objects`] not applied).
    full: bool,
    /// What the knowledge learnt that changed the goal, in order.
    pub notes: Vec<String>,
}

impl<'a> StoreKnowledge<'a> {
    /// Wraps `kb` (from [`store_kb`] and [`add_goal`]) for the executor. The planner gets the
    /// objects of [`planning_objects`] only, where the domain allows it ([`reducible`]).
    pub fn new(kb: KnowledgeBase, domain: &Domain, scenario: &'a Scenario, name: &str) -> Self {
        StoreKnowledge {
            kb,
            scenario,
            name: name.to_string(),
            counted: has_capacity(domain),
            full: !reducible(domain),
            notes: Vec::new(),
        }
    }

    /// The same knowledge, with the planner given the whole store (every item and row).
    pub fn with_full_store(mut self, full: bool) -> Self {
        self.full = self.full || full;
        self
    }

    /// Whether the planner gets the whole store.
    pub fn is_full(&self) -> bool {
        self.full
    }

    /// Which objects the planner gets now (`None`: all of them).
    fn keep(&self) -> Option<BTreeSet<String>> {
        (!self.full).then(|| planning_objects(&self.kb, self.scenario))
    }

    fn fact((p, a): &GroundFact) -> Fact {
        Fact::new(p, a.iter().map(String::as_str))
    }

    /// Goals on items that are nowhere any more: a restock item is replaced by another item of
    /// its group from the backroom; any other goal on it is dropped (and noted).
    fn revise_goals(&mut self) -> Result<(), KbError> {
        let goals: Vec<Fact> = self.kb.goal().to_vec();
        let known = |kb: &KnowledgeBase, i: &str| {
            kb.facts_of("item-at").any(|f| f.args[0] == i)
                || kb
                    .facts_of("holding")
                    .any(|f| f.args.get(1).map(String::as_str) == Some(i))
        };
        let gone: Vec<Fact> = goals
            .iter()
            .filter(|g| g.predicate == "item-at" || g.predicate == "aligned")
            .filter(|g| !known(&self.kb, &g.args[0]))
            .cloned()
            .collect();
        if gone.is_empty() {
            return Ok(());
        }
        let world = &self.scenario.world;
        let mut keep: Vec<Fact> = goals
            .iter()
            .filter(|g| !gone.contains(g))
            .cloned()
            .collect();
        for g in gone.iter().filter(|g| g.predicate == "item-at") {
            let item = &g.args[0];
            let to = &g.args[1];
            let group = world.item(item).map(|i| i.group.clone());
            let substitute = self
                .kb
                .facts_of("item-at")
                .filter(|f| f.args[1] == world.buffer_id)
                .map(|f| f.args[0].clone())
                .filter(|i| world.item(i).map(|w| w.group.clone()) == group)
                .find(|i| !keep.iter().any(|k| k.args.first() == Some(i)));
            match substitute {
                Some(s)
                    if self
                        .scenario
                        .spec
                        .buffer
                        .stock
                        .iter()
                        .any(|x| x.value == *item) =>
                {
                    self.notes.push(format!(
                        "`{item}` is gone: restock {to} with `{s}` from the backroom instead"
                    ));
                    keep.push(Fact::new("item-at", [s.as_str(), to.as_str()]));
                }
                _ => self
                    .notes
                    .push(format!("`{item}` is gone: its goal {g} is dropped")),
            }
        }
        self.kb.clear_goal();
        for g in keep {
            self.kb.add_goal(g, true)?;
        }
        Ok(())
    }
}

impl KnowledgeStore for StoreKnowledge<'_> {
    fn problem(&self) -> Problem {
        match self.keep() {
            Some(keep) => self.kb.to_problem_over(&self.name, &|o| keep.contains(o)),
            None => self.kb.to_problem(&self.name),
        }
    }
    fn full_problem(&self) -> Problem {
        self.kb.to_problem(&self.name)
    }
    fn widen(&mut self) -> bool {
        !std::mem::replace(&mut self.full, true)
    }
    fn set_facts(&mut self, facts: &[GroundFact]) -> Result<(), ExecError> {
        let facts = facts.iter().map(Self::fact);
        match self.keep() {
            Some(keep) => self.kb.replace_facts_over(&|o| keep.contains(o), facts),
            None => self.kb.replace_facts(facts),
        }
        .map_err(|e| ExecError::Knowledge(e.to_string()))
    }
    fn observe(&mut self, obs: &Observation) -> Result<(), ExecError> {
        let k = |e: KbError| ExecError::Knowledge(e.to_string());
        for f in &obs.remove {
            self.kb.remove_fact(&Self::fact(f));
        }
        for f in &obs.add {
            self.kb.add_fact(Self::fact(f)).map_err(k)?;
        }
        if self.counted {
            refresh_free(&mut self.kb, self.scenario).map_err(k)?;
        }
        self.revise_goals().map_err(k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn perception(anomalies: Vec<Anomaly>) -> Perception {
        Perception {
            rows: Vec::new(),
            anomalies,
            encoder: String::new(),
            detector: String::new(),
            error: None,
            image: None,
            scanned: Vec::new(),
        }
    }

    fn anomaly(kind: &str, row: &str, item: Option<&str>, empty: Option<usize>) -> Anomaly {
        Anomaly {
            kind: kind.into(),
            row: row.into(),
            slot: 2,
            item: item.map(String::from),
            score: 0.0,
            belongs_to: None,
            reason: String::new(),
            empty_slots: empty,
        }
    }

    /// The goal facts `add_goal` writes for `anomalies` on `scenarios/gap.yaml`, with a third
    /// milk carton in the backroom.
    fn goal_of(anomalies: Vec<Anomaly>) -> (Vec<String>, Vec<Correction>, KnowledgeBase) {
        let text = std::fs::read_to_string("scenarios/gap.yaml")
            .unwrap()
            .replace("stock: [j8, m7, m8]", "stock: [j8, m7, m8, m6x]")
            .replace(
                "  - { id: m8, group: milk }",
                "  - { id: m8, group: milk }\n  - { id: m6x, group: milk }",
            );
        let s = Scenario::from_str(&text, "gap.yaml".as_ref()).unwrap();
        let p = Package::builtin().unwrap();
        let mut kb = store_kb(&p.domain, &s).unwrap();
        let c = add_goal(&mut kb, &s, &perception(anomalies), &p).unwrap();
        (kb.goal().iter().map(|g| g.to_string()).collect(), c, kb)
    }

    #[test]
    fn a_stock_template_is_written_once_per_empty_slot_of_the_gap() {
        let (goal, c, _) = goal_of(vec![anomaly("gap", "a-bottom", None, Some(2))]);
        assert_eq!(goal, ["(item-at m7 a-bottom)", "(item-at m8 a-bottom)"]);
        assert_eq!(
            c[0].reason,
            "row a-bottom has a gap: restock milk from the backroom"
        );
        assert_eq!(
            (c[0].from.as_str(), c[0].to.as_str()),
            ("buffer", "a-bottom")
        );
        // out-of-stock covers the whole row: every milk carton of the backroom
        let (goal, _, _) = goal_of(vec![anomaly("out-of-stock", "a-bottom", None, None)]);
        assert_eq!(goal.len(), 3, "{goal:?}");
    }

    #[test]
    fn retracted_facts_leave_the_kb_and_unknown_types_are_left_alone() {
        let (goal, c, kb) = goal_of(vec![
            anomaly("misaligned", "a-top", Some("j3"), None),
            anomaly("no-such-type", "a-top", Some("j1"), None),
            anomaly("misplaced", "a-top", None, None),
        ]);
        assert_eq!(goal, ["(aligned j3)", "(item-at j3 a-top)"]);
        let aligned: Vec<String> = kb.facts_of("aligned").map(|f| f.to_string()).collect();
        assert!(
            !aligned.contains(&"(aligned j3)".to_string()),
            "{aligned:?}"
        );
        assert!(aligned.contains(&"(aligned j1)".to_string()), "{aligned:?}");
        assert_eq!(c.len(), 1);
        assert!(c[0].reason.contains("stand it up"), "{c:?}");
    }
}
