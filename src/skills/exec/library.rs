//! The one place that maps PDDL actions to behaviour trees ([`ActionTrees`], over a package's tree files),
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

/// The trees of [`ScriptedSkills`] (BT.CPP v4 XML) for the actions of
/// [`super::TEST_DOMAIN`] (`move`, `pick-up`, `put-down`): a test fixture, as the domain is. A
/// store run takes its trees from its anomaly-type package (`domains/store/trees/`).
pub const TEST_TREES: &str = r#"<root BTCPP_format="4">
  <BehaviorTree ID="move">
    <NavigateTo name="navigate" robot="{r}" from="{from}" goal="{to}"/>
  </BehaviorTree>
  <BehaviorTree ID="pick-up">
    <PickUp name="pick" robot="{r}" item="{i}" at="{l}"/>
  </BehaviorTree>
  <BehaviorTree ID="put-down">
    <Sequence>
      <PutDown name="place" robot="{r}" item="{i}" at="{l}"/>
      <ScanRow name="confirm" robot="{r}" row="{l}"/>
    </Sequence>
  </BehaviorTree>
</root>
"#;

/// The skill node IDs [`TEST_TREES`] uses (scripted in [`ScriptedSkills`]).
const TEST_NODES: &[&str] = &["NavigateTo", "PickUp", "PutDown", "ScanRow"];

/// A package's tree files: `(source name, BT.CPP v4 XML text)`, one per action (and any
/// shared subtrees).
pub type TreeFiles = [(String, String)];

type AdvanceFn = Box<dyn FnMut() -> Result<(), String>>;
type DiagnoseFn = Box<dyn FnMut(&PlanStep, Outcome<'_>) -> Diagnosis>;
type RecoverFn = Box<dyn FnMut(FailureKind) -> Result<bool, ExecError>>;

/// The trees of a domain's actions: a package's tree files on a factory in which the skill
/// nodes are registered, each tree's blackboard holding the action's arguments under its PDDL
/// parameter names (`{r}`, `{i}`, `{l}`, ...), on an injected clock.
pub struct ActionTrees {
    factory: Factory,
    params: BTreeMap<String, Vec<String>>,
    clock: Rc<ManualClock>,
}

impl ActionTrees {
    /// `trees` on `factory` (skill nodes registered) for `domain`'s actions, every tree on
    /// `clock`. The first tree file that does not load is the error.
    pub fn new(
        mut factory: Factory,
        domain: &Domain,
        trees: &TreeFiles,
        clock: Rc<ManualClock>,
    ) -> Result<Self, ExecError> {
        let files: Vec<(&str, &str)> = trees
            .iter()
            .map(|(n, t)| (n.as_str(), t.as_str()))
            .collect();
        if let Some((_, e)) = factory.register_xml_files(&files).into_iter().next() {
            return Err(e.into());
        }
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

    /// Whether `step` has a tree: an action of the domain with a tree of its name.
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
                reason: "no tree of that name in the package".into(),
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
/// action's tree from the package's trees with the arguments on the blackboard, advances the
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
    /// Skills over `factory` (skill nodes registered) for `domain`'s actions, their trees from
    /// `trees`. `observations` is where skill nodes (ScanRow) put what they saw.
    pub fn new(
        factory: Factory,
        domain: &Domain,
        trees: &TreeFiles,
        clock: Rc<ManualClock>,
        dt: Duration,
        observations: Rc<RefCell<Observation>>,
    ) -> Result<Self, ExecError> {
        Ok(BtSkills {
            trees: ActionTrees::new(factory, domain, trees, clock)?,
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

/// A [`SkillSet`] over [`TEST_TREES`] whose skill nodes are [`Scripted`] (each runs for two
/// ticks and succeeds), with scripted faults and scripted ScanRow results: the executor's logic without a robot.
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
        for id in TEST_NODES {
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
            for id in TEST_NODES {
                factory.substitute(
                    id,
                    Registration::new(NodeKind::Action, None, |_| {
                        Ok(Box::new(Scripted::new([Status::Running, Status::Failure])))
                    }),
                );
            }
        }
        factory.register_xml("TEST_TREES", TEST_TREES)?;
        let bb = Blackboard::new();
        let names: &[&str] = match step.action.as_str() {
            "move" => &["r", "from", "to"],
            _ => &["r", "i", "l"],
        };
        for (p, a) in names.iter().zip(&step.args) {
            bb.set_named(p, a.clone());
        }
        if step.action == "put-down"
            && self.active.is_none()
            && let Some(row) = step.args.get(2)
            && let Some(o) = self.scans.remove(row)
        {
            self.pending.extend(o);
        }
        if !factory.tree_ids().contains(&step.action) {
            return Err(ExecError::NoSkill {
                action: step.action.clone(),
                reason: "no tree of that name in TEST_TREES".into(),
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
