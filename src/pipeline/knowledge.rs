//! From scenario and perception to knowledge-base facts and a goal.
//!
//! What the robot knows a priori (the store's prior knowledge): the locations (rows, the
//! buffer, its start), which product group each row is meant for, where every item stands.
//! What perception adds: which items are out of context and where each one belongs.

use super::perceive::Perception;
use crate::kb::{Fact, KbError, KnowledgeBase};
use crate::planner::ast::Domain;
use crate::scenario::{LocationKind, Policy, Scenario};
use serde::Serialize;

/// Where a flagged item is to go, and why.
#[derive(Debug, Clone, Serialize)]
pub struct Correction {
    /// The flagged item.
    pub item: String,
    /// Where it is.
    pub from: String,
    /// Where it goes.
    pub to: String,
    /// Why there.
    pub reason: String,
}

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
    let start = format!("{robot}-start");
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

/// Decides where each flagged item goes and writes the goal into the KB.
pub fn add_goal(
    kb: &mut KnowledgeBase,
    scenario: &Scenario,
    perception: &Perception,
) -> Result<Vec<Correction>, KbError> {
    let world = &scenario.world;
    let buffer = world.buffer_id.clone();
    let mut corrections = Vec::new();
    // free slots per row, minus what earlier corrections already claimed
    let mut free: std::collections::BTreeMap<String, usize> = world
        .rows
        .iter()
        .map(|r| {
            (
                r.id.clone(),
                r.contents.iter().filter(|c| c.is_none()).count(),
            )
        })
        .collect();
    for a in &perception.anomalies {
        let Some(item) = &a.item else { continue };
        let (to, reason) = match (scenario.spec.goal.policy, &a.belongs_to) {
            (Policy::GroupRow, Some(row)) if free.get(row).copied().unwrap_or(0) > 0 => {
                if let Some(n) = free.get_mut(row) {
                    *n -= 1;
                }
                (row.clone(), format!("it looks like the items of row {row}"))
            }
            (Policy::GroupRow, Some(row)) => (
                buffer.clone(),
                format!("it looks like the items of row {row}, which has no free slot"),
            ),
            (Policy::GroupRow, None) => {
                (buffer.clone(), "it looks like no row's items".to_string())
            }
            (Policy::Buffer, _) => (buffer.clone(), "policy: buffer".to_string()),
        };
        kb.add_goal(Fact::new("item-at", [item.as_str(), to.as_str()]), true)?;
        corrections.push(Correction {
            item: item.clone(),
            from: a.row.clone(),
            to,
            reason,
        });
    }
    Ok(corrections)
}
