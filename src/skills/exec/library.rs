//! The one place that maps PDDL actions to behaviour trees ([`ACTION_TREES`], [`ActionTrees`]),
//! and the [`SkillSet`]s built on it ([`BtSkills`], [`ScriptedSkills`]).
//!
//! May depend on: skills::bt, planner (the domain, plan steps).

use super::{Diagnosis, ExecError, FailureKind, Observation, Outcome, SkillSet};
use crate::planner::ast::Domain;
use crate::planner::PlanStep;
use crate::skills::bt::testing::Scripted;
use crate::skills::bt::{Blackboard, Factory, ManualClock, NodeKind, Registration, Status, Tree};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::rc::Rc;
use std::time::Duration;

/// The subtree of every PDDL action (BT.CPP v4 XML). Each tree's blackboard holds the action's
/// arguments under its PDDL parameter names (`r`, `from`, `to`, `i`, `l`, ...).
///
/// - `move`: NavigateTo the target location.
/// - `pick-up`: PickUp (the grasp stages). A failed grasp is not retried inside the tree: the
///   executor learns what the robot sees and replans, so the report shows every failure.
/// - `put-down`: `place-and-confirm`: PutDown, then a ScanRow of the location that confirms
///   the row (every action that puts an item down ends so).
/// - `restock` / `realign` / `regroup`: the other anomaly types' skills.
pub const ACTION_TREES: &str = r#"<root BTCPP_format="4">
  <BehaviorTree ID="move">
    <NavigateTo name="navigate" robot="{r}" from="{from}" goal="{to}"/>
  </BehaviorTree>
  <BehaviorTree ID="pick-up">
    <PickUp name="pick" robot="{r}" item="{i}" at="{l}"/>
  </BehaviorTree>
  <BehaviorTree ID="place-and-confirm">
    <Sequence>
      <PutDown name="place" robot="{r}" item="{i}" at="{l}"/>
      <ScanRow name="confirm" robot="{r}" row="{l}"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="put-down">
    <SubTree ID="place-and-confirm" _autoremap="true"/>
  </BehaviorTree>
  <BehaviorTree ID="restock">
    <Sequence>
      <PickUp name="pick" robot="{r}" item="{i}" at="{from}"/>
      <NavigateTo name="navigate" robot="{r}" from="{from}" goal="{to}"/>
      <SubTree ID="place-and-confirm" _autoremap="true" l="{to}"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="realign">
    <Sequence>
      <PickUp name="pick" robot="{r}" item="{i}" at="{l}"/>
      <Realign name="turn" robot="{r}" item="{i}" at="{l}"/>
      <SubTree ID="place-and-confirm" _autoremap="true"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="regroup">
    <Sequence>
      <PickUp name="pick" robot="{r}" item="{i}" at="{l}"/>
      <SubTree ID="place-and-confirm" _autoremap="true"/>
    </Sequence>
  </BehaviorTree>
</root>
"#;

/// The skill node IDs [`ACTION_TREES`] uses; a [`BtSkills`] factory must register them all.
pub const SKILL_NODES: &[&str] = &["NavigateTo", "PickUp", "PutDown", "ScanRow", "Realign"];

type AdvanceFn = Box<dyn FnMut() -> Result<(), String>>;
type DiagnoseFn = Box<dyn FnMut(&PlanStep, Outcome<'_>) -> Diagnosis>;
type RecoverFn = Box<dyn FnMut(FailureKind) -> Result<bool, ExecError>>;

/// The trees of a domain's actions: [`ACTION_TREES`] on a factory in which the skill nodes are
/// registered, each tree's blackboard holding the action's arguments under its PDDL parameter
/// names, on an injected clock.
pub struct ActionTrees {
    factory: Factory,
    params: BTreeMap<String, Vec<String>>,
    clock: Rc<ManualClock>,
}

impl ActionTrees {
    /// [`ACTION_TREES`] on `factory` (skill nodes registered) for `domain`'s actions, every
    /// tree on `clock`.
    pub fn new(
        mut factory: Factory,
        domain: &Domain,
        clock: Rc<ManualClock>,
    ) -> Result<Self, ExecError> {
        factory.register_xml("ACTION_TREES", ACTION_TREES)?;
        let params = domain
            .actions
            .iter()
            .map(|a| {
                (
                    a.name.name.clone(),
                    a.params.iter().map(|p| p.name.name.clone()).collect(),
                )
            })
            .collect();
        Ok(ActionTrees {
            factory,
            params,
            clock,
        })
    }

    /// Whether `step` has a tree: an action of the domain with a subtree in [`ACTION_TREES`].
    pub fn check(&self, step: &PlanStep) -> Result<(), ExecError> {
        self.params_of(step).map(drop)
    }

    fn params_of(&self, step: &PlanStep) -> Result<&[String], ExecError> {
        let params = self
            .params
            .get(&step.action)
            .ok_or_else(|| ExecError::NoSkill {
                action: step.action.clone(),
                reason: "not an action of the domain".into(),
            })?;
        if !self.factory.tree_ids().contains(&step.action) {
            return Err(ExecError::NoSkill {
                action: step.action.clone(),
                reason: "no subtree in ACTION_TREES".into(),
            });
        }
        Ok(params)
    }

    /// The tree of `step`, its arguments on a fresh blackboard.
    pub fn tree(&self, step: &PlanStep) -> Result<Tree, ExecError> {
        let params = self.params_of(step)?;
        let bb = Blackboard::new();
        for (p, a) in params.iter().zip(&step.args) {
            bb.set_named(p, a.clone());
        }
        let clock: Rc<dyn crate::skills::bt::Clock> = self.clock.clone();
        Ok(self.factory.create_tree(&step.action, bb, clock)?)
    }

    /// Lets `dt` pass on the trees' clock.
    pub fn advance(&self, dt: Duration) {
        self.clock.advance(dt);
    }

    /// The factory (to add substitutions, e.g. for injected faults).
    pub fn factory_mut(&mut self) -> &mut Factory {
        &mut self.factory
    }
}

/// A [`SkillSet`] over a factory in which the skill nodes are registered: it builds the
/// action's tree from [`ACTION_TREES`] with the arguments on the blackboard, advances the
/// injected clock between ticks, and hands diagnosis and recovery to the caller's hooks.
pub struct BtSkills {
    trees: ActionTrees,
    dt: Duration,
    advance: AdvanceFn,
    diagnose: DiagnoseFn,
    recover: RecoverFn,
    observations: Rc<RefCell<Observation>>,
}

impl BtSkills {
    /// Skills over `factory` (skill nodes registered) for `domain`'s actions. `observations`
    /// is where skill nodes (ScanRow) put what they saw.
    pub fn new(
        factory: Factory,
        domain: &Domain,
        clock: Rc<ManualClock>,
        dt: Duration,
        observations: Rc<RefCell<Observation>>,
    ) -> Result<Self, ExecError> {
        Ok(BtSkills {
            trees: ActionTrees::new(factory, domain, clock)?,
            dt,
            advance: Box::new(|| Ok(())),
            diagnose: Box::new(|_, o| default_diagnosis(o)),
            recover: Box::new(|_| Ok(true)),
            observations,
        })
    }

    /// Sets what happens between ticks besides the clock (step a mock robot).
    pub fn on_advance(mut self, f: impl FnMut() -> Result<(), String> + 'static) -> Self {
        self.advance = Box::new(f);
        self
    }

    /// Sets the diagnosis hook.
    pub fn on_diagnose(
        mut self,
        f: impl FnMut(&PlanStep, Outcome<'_>) -> Diagnosis + 'static,
    ) -> Self {
        self.diagnose = Box::new(f);
        self
    }

    /// Sets the recovery hook.
    pub fn on_recover(
        mut self,
        f: impl FnMut(FailureKind) -> Result<bool, ExecError> + 'static,
    ) -> Self {
        self.recover = Box::new(f);
        self
    }

    /// The factory (to add substitutions, e.g. for injected faults).
    pub fn factory_mut(&mut self) -> &mut Factory {
        self.trees.factory_mut()
    }
}

/// The failing node's name and the error text, as a [`FailureKind::Skill`].
pub fn default_diagnosis(o: Outcome<'_>) -> Diagnosis {
    let (kind, detail) = match o {
        Outcome::Failed(t) => (FailureKind::Skill, failed_nodes(t)),
        Outcome::Error(_, e) => (FailureKind::Skill, e.to_string()),
        Outcome::Robot(_, e) => (FailureKind::ConnectionLost, e.to_string()),
        Outcome::Timeout(_) => (FailureKind::Timeout, "tick budget exhausted".into()),
    };
    Diagnosis {
        kind,
        detail,
        observation: Observation::default(),
    }
}

/// The leaf nodes whose last recorded transition was to FAILURE, as `a, b`.
pub fn failed_nodes(t: &Tree) -> String {
    let leaves: Vec<String> = t
        .nodes()
        .into_iter()
        .filter(|n| n.kind().is_leaf())
        .filter(|n| {
            t.log()
                .transitions()
                .iter()
                .rev()
                .find(|x| x.uid == n.uid() && x.to != crate::skills::bt::NodeState::Idle)
                .is_some_and(|x| x.to == crate::skills::bt::NodeState::Failure)
        })
        .map(|n| n.name())
        .collect();
    if leaves.is_empty() {
        "the action's tree failed".into()
    } else {
        format!("{} failed", leaves.join(", "))
    }
}

impl SkillSet for BtSkills {
    fn tree(&mut self, step: &PlanStep) -> Result<Tree, ExecError> {
        self.trees.tree(step)
    }

    fn advance(&mut self) -> Result<(), String> {
        self.trees.advance(self.dt);
        (self.advance)()
    }

    fn take_observations(&mut self) -> Observation {
        std::mem::take(&mut *self.observations.borrow_mut())
    }

    fn diagnose(&mut self, step: &PlanStep, outcome: Outcome<'_>) -> Diagnosis {
        (self.diagnose)(step, outcome)
    }

    fn recover(&mut self, kind: FailureKind) -> Result<bool, ExecError> {
        (self.recover)(kind)
    }
}

/// A scripted fault for [`ScriptedSkills`]: attempt `attempt` (1-based) of the action written
/// `action` (`(pick-up r m1 row-b)`) fails with `kind`, and the knowledge learns `observation`.
#[derive(Debug, Clone)]
pub struct ScriptedFault {
    /// The action as `(name args..)`.
    pub action: String,
    /// Which attempt of it fails.
    pub attempt: usize,
    /// The failure kind reported.
    pub kind: FailureKind,
    /// What the robot observed.
    pub observation: Observation,
}

/// A [`SkillSet`] whose skill nodes are [`Scripted`] (each runs for two ticks and succeeds),
/// with scripted faults and scripted ScanRow results: the executor's logic without a robot.
#[derive(Default)]
pub struct ScriptedSkills {
    /// Faults to inject.
    pub faults: Vec<ScriptedFault>,
    /// What a ScanRow of a row reports after a put-down there (once per row).
    pub scans: BTreeMap<String, Observation>,
    /// Recovery fails for these kinds.
    pub unrecoverable: Vec<FailureKind>,
    attempts: BTreeMap<String, usize>,
    active: Option<ScriptedFault>,
    pending: Observation,
    /// Recoveries performed, in order.
    pub recovered: Vec<FailureKind>,
}

impl ScriptedSkills {
    fn factory(fail: bool) -> Factory {
        let mut f = Factory::with_builtins();
        for id in SKILL_NODES {
            let script = if fail {
                vec![Status::Running, Status::Failure]
            } else {
                vec![Status::Running, Status::Success]
            };
            f.register(
                id,
                Registration::new(NodeKind::Action, None, move |_| {
                    Ok(Box::new(Scripted::new(script.clone())))
                }),
            );
        }
        f
    }
}

impl SkillSet for ScriptedSkills {
    fn tree(&mut self, step: &PlanStep) -> Result<Tree, ExecError> {
        let key = step.to_string();
        let n = {
            let c = self.attempts.entry(key.clone()).or_insert(0);
            *c += 1;
            *c
        };
        self.active = self
            .faults
            .iter()
            .find(|f| f.action == key && f.attempt == n)
            .cloned();
        let mut factory = Self::factory(false);
        if self.active.is_some() {
            // Every skill node of this action fails (RetryUntilSuccessful included).
            for id in SKILL_NODES {
                factory.substitute(
                    id,
                    Registration::new(NodeKind::Action, None, |_| {
                        Ok(Box::new(Scripted::new([Status::Running, Status::Failure])))
                    }),
                );
            }
        }
        factory.register_xml("ACTION_TREES", ACTION_TREES)?;
        let bb = Blackboard::new();
        let names: &[&str] = match step.action.as_str() {
            "move" => &["r", "from", "to"],
            "restock" => &["r", "i", "from", "to"],
            _ => &["r", "i", "l"],
        };
        for (p, a) in names.iter().zip(&step.args) {
            bb.set_named(p, a.clone());
        }
        if step.action == "put-down" && self.active.is_none() {
            if let Some(row) = step.args.get(2) {
                if let Some(o) = self.scans.remove(row) {
                    self.pending.extend(o);
                }
            }
        }
        if !factory.tree_ids().contains(&step.action) {
            return Err(ExecError::NoSkill {
                action: step.action.clone(),
                reason: "no subtree in ACTION_TREES".into(),
            });
        }
        Ok(factory.create_tree(&step.action, bb, Rc::new(ManualClock::default()))?)
    }

    fn advance(&mut self) -> Result<(), String> {
        Ok(())
    }

    fn take_observations(&mut self) -> Observation {
        std::mem::take(&mut self.pending)
    }

    fn diagnose(&mut self, _step: &PlanStep, outcome: Outcome<'_>) -> Diagnosis {
        match self.active.take() {
            Some(f) => Diagnosis {
                kind: f.kind,
                detail: match outcome {
                    Outcome::Failed(t) => failed_nodes(t),
                    other => default_diagnosis(other).detail,
                },
                observation: f.observation,
            },
            None => default_diagnosis(outcome),
        }
    }

    fn recover(&mut self, kind: FailureKind) -> Result<bool, ExecError> {
        self.recovered.push(kind);
        Ok(!self.unrecoverable.contains(&kind))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every action tree with recording stand-ins for the skill nodes: `(action, node, place)`
    /// for each node ticked, the place being its `at` / `goal` / `row` port.
    fn ticked(action: &str, args: &[(&str, &str)]) -> Vec<(String, String)> {
        let seen: Rc<RefCell<Vec<(String, String)>>> = Rc::default();
        let mut f = Factory::with_builtins();
        for (id, place) in [
            ("NavigateTo", "goal"),
            ("PickUp", "at"),
            ("PutDown", "at"),
            ("Realign", "at"),
            ("ScanRow", "row"),
        ] {
            let seen = seen.clone();
            let ports: &[&str] = match id {
                "NavigateTo" => &["robot", "from", "goal"],
                "ScanRow" => &["robot", "row"],
                _ => &["robot", "item", "at"],
            };
            f.register_sync_action(id, ports, move |p| {
                seen.borrow_mut()
                    .push((id.to_string(), p.get::<String>(place)?));
                Ok(Status::Success)
            });
        }
        f.register_xml("ACTION_TREES", ACTION_TREES).unwrap();
        let bb = Blackboard::new();
        for (k, v) in args {
            bb.set_named(k, v.to_string());
        }
        let mut tree = f
            .create_tree(action, bb, Rc::new(ManualClock::default()))
            .unwrap();
        assert_eq!(tree.tick_once().unwrap(), Status::Success, "{action}");
        let v = seen.borrow().clone();
        v
    }

    fn nodes(v: &[(&str, &str)]) -> Vec<(String, String)> {
        v.iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect()
    }

    #[test]
    fn every_put_down_places_and_confirms_at_its_location() {
        let rli = [("r", "robot"), ("i", "m1"), ("l", "row-a")];
        assert_eq!(
            ticked("put-down", &rli),
            nodes(&[("PutDown", "row-a"), ("ScanRow", "row-a")])
        );
        assert_eq!(
            ticked("realign", &rli),
            nodes(&[
                ("PickUp", "row-a"),
                ("Realign", "row-a"),
                ("PutDown", "row-a"),
                ("ScanRow", "row-a")
            ])
        );
        assert_eq!(
            ticked("regroup", &rli),
            nodes(&[
                ("PickUp", "row-a"),
                ("PutDown", "row-a"),
                ("ScanRow", "row-a")
            ])
        );
        let restock = [
            ("r", "robot"),
            ("i", "m1"),
            ("from", "back"),
            ("to", "row-b"),
        ];
        assert_eq!(
            ticked("restock", &restock),
            nodes(&[
                ("PickUp", "back"),
                ("NavigateTo", "row-b"),
                ("PutDown", "row-b"),
                ("ScanRow", "row-b")
            ])
        );
    }
}
