//! # exec: plan execution with monitoring and replanning
//!
//! PlanSys2's model with replanning built in: each plan action becomes a behaviour tree (see
//! [`SkillSet`]); before it runs, its preconditions are checked against the live knowledge
//! ([`KnowledgeStore`]) with the planner's `Simulator`; after it succeeds, its effects are
//! applied to the knowledge. Observations made by skills (a ScanRow after each put-down) are
//! applied as they come. On a failure the executor halts what runs, asks the skills what was
//! observed ([`SkillSet::diagnose`]), updates the knowledge, lets the robot recover, and plans
//! again from the live knowledge, up to [`ExecConfig::max_replans`] times. The
//! [`ExecutionReport`] lists every action, every failure and every new plan.
//!
//! ```
//! use shelfbot::planner::{ast::Problem, parse_domain, parse_problem, Plan, PlanStep};
//! use shelfbot::skills::exec::{execute, ExecConfig, ScriptedSkills};
//! let domain = parse_domain(shelfbot::skills::exec::TEST_DOMAIN, "d.pddl").unwrap();
//! let mut kb: Problem = parse_problem(shelfbot::skills::exec::TEST_PROBLEM, "p.pddl").unwrap();
//! let plan = Plan { steps: vec![
//!     PlanStep::new("move", &["r", "start", "row-b"]),
//!     PlanStep::new("pick-up", &["r", "m1", "row-b"]),
//!     PlanStep::new("move", &["r", "row-b", "row-a"]),
//!     PlanStep::new("put-down", &["r", "m1", "row-a"]),
//! ], cost: 4.0, unit_cost: true };
//! let mut skills = ScriptedSkills::default();
//! let report = execute(&domain, &mut kb, &plan, &mut skills, &ExecConfig::default()).unwrap();
//! assert!(report.success, "{:?}", report.reason);
//! assert_eq!(report.actions.len(), 4);
//! ```
//!
//! May depend on: planner (the planner, `Simulator`, `Validator`), skills::bt.

mod interrupt;
mod library;

pub use interrupt::Interrupt;
pub use library::{
    default_diagnosis, failed_nodes, ActionTrees, BtSkills, ScriptedSkills, TreeFiles, TEST_TREES,
};

use crate::planner::ast::{Atom, Domain, Ident, InitEntry, Problem, Term};
use crate::planner::{
    Plan, PlanOutcome, PlanStep, Planner, PlannerConfig, SearchStats, Simulator, Validator,
};
use crate::skills::bt::{BtError, Status, Tree};
use serde::Serialize;

/// Errors that stop execution altogether (as opposed to action failures, which are reported).
#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    /// The planner rejected the task (a domain or problem error).
    #[error("planner: {0}")]
    Planner(#[from] crate::planner::PlannerError),
    /// No tree could be built for an action.
    #[error("no skill for `{action}`: {reason}")]
    NoSkill {
        /// The action.
        action: String,
        /// Why.
        reason: String,
    },
    /// The behaviour-tree engine failed while building a tree.
    #[error(transparent)]
    Bt(#[from] BtError),
    /// The knowledge store refused an update.
    #[error("knowledge: {0}")]
    Knowledge(String),
}

/// A ground fact: predicate and arguments.
pub type GroundFact = (String, Vec<String>);

/// What the robot saw that the knowledge must learn: facts that turned out false, facts that
/// turned out true.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Observation {
    /// Facts to remove.
    pub remove: Vec<GroundFact>,
    /// Facts to add.
    pub add: Vec<GroundFact>,
}

impl Observation {
    /// Whether it changes nothing.
    pub fn is_empty(&self) -> bool {
        self.remove.is_empty() && self.add.is_empty()
    }
    /// The changes as `-(p a b)` / `+(p a b)` strings (for reports).
    pub fn describe(&self) -> Vec<String> {
        let f = |(p, a): &GroundFact| {
            if a.is_empty() {
                format!("({p})")
            } else {
                format!("({p} {})", a.join(" "))
            }
        };
        self.remove
            .iter()
            .map(|x| format!("-{}", f(x)))
            .chain(self.add.iter().map(|x| format!("+{}", f(x))))
            .collect()
    }
    /// Appends another observation.
    pub fn extend(&mut self, o: Observation) {
        self.remove.extend(o.remove);
        self.add.extend(o.add);
    }
}

/// The live knowledge the executor checks and updates: the current facts and the goal, as a
/// PDDL problem.
///
/// It is implemented for [`Problem`] (the facts are its `:init`); the pipeline's knowledge
/// base implements it by emitting its problem and replacing its facts.
pub trait KnowledgeStore {
    /// The current state and goal as the problem the planner gets (it may leave out objects
    /// that no goal needs; see [`full_problem`](Self::full_problem)).
    fn problem(&self) -> Problem;
    /// Replaces the facts of [`problem`](Self::problem)'s objects by `facts` (the state after
    /// an action's effects).
    fn set_facts(&mut self, facts: &[GroundFact]) -> Result<(), ExecError>;
    /// Applies an observation.
    fn observe(&mut self, obs: &Observation) -> Result<(), ExecError>;
    /// The whole state and goal, every object included (the same as
    /// [`problem`](Self::problem) for a store that leaves nothing out): every plan is
    /// validated on it.
    fn full_problem(&self) -> Problem {
        self.problem()
    }
    /// Makes [`problem`](Self::problem) the full problem from now on, after a reduced one
    /// proved unsolvable; returns whether anything changed.
    fn widen(&mut self) -> bool {
        false
    }
}

fn atom(p: &str, args: &[String]) -> Atom {
    Atom {
        predicate: Ident::new(p),
        args: args
            .iter()
            .map(|a| Term::Const(Ident::new(a.as_str())))
            .collect(),
        span: Default::default(),
    }
}

fn same(a: &Atom, p: &str, args: &[String]) -> bool {
    a.predicate.name == p
        && a.args.len() == args.len()
        && a.args.iter().zip(args).all(|(t, x)| t.ident().name == *x)
}

impl KnowledgeStore for Problem {
    fn problem(&self) -> Problem {
        self.clone()
    }
    fn set_facts(&mut self, facts: &[GroundFact]) -> Result<(), ExecError> {
        self.init.retain(|e| matches!(e, InitEntry::Assign(..)));
        self.init
            .extend(facts.iter().map(|(p, a)| InitEntry::Atom(atom(p, a))));
        Ok(())
    }
    fn observe(&mut self, obs: &Observation) -> Result<(), ExecError> {
        for (p, a) in &obs.remove {
            self.init
                .retain(|e| !matches!(e, InitEntry::Atom(x) if same(x, p, a)));
        }
        for (p, a) in &obs.add {
            let present = self
                .init
                .iter()
                .any(|e| matches!(e, InitEntry::Atom(x) if same(x, p, a)));
            if !present {
                self.init.push(InitEntry::Atom(atom(p, a)));
            }
        }
        Ok(())
    }
}

/// Why an action failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FailureKind {
    /// The knowledge says the action cannot run (its preconditions do not hold).
    Precondition,
    /// The gripper closed on nothing, or the item slipped out.
    GraspSlip,
    /// The item is not where the knowledge says.
    ItemNotFound,
    /// The way to the goal is blocked.
    AisleBlocked,
    /// The arm went into a protective stop.
    ProtectiveStop,
    /// The connection to the robot dropped.
    ConnectionLost,
    /// The action ran past its tick budget.
    Timeout,
    /// Any other skill failure.
    Skill,
}

/// The skills' explanation of a failure.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Diagnosis {
    /// What kind of failure.
    pub kind: FailureKind,
    /// Human-readable detail.
    pub detail: String,
    /// What the knowledge must learn from it.
    pub observation: Observation,
}

/// How an action's tree ended, for [`SkillSet::diagnose`].
#[derive(Debug)]
pub enum Outcome<'a> {
    /// The tree returned Failure.
    Failed(&'a Tree),
    /// The tree (or a node in it) returned an error.
    Error(&'a Tree, &'a BtError),
    /// Time passing failed (the robot's `wait`: a dropped connection, a protective stop).
    Robot(&'a Tree, &'a str),
    /// The tick budget ran out.
    Timeout(&'a Tree),
}

/// The skills the executor runs: one tree per plan action, time between ticks, diagnosis and
/// recovery.
pub trait SkillSet {
    /// A fresh tree that carries out `step`.
    fn tree(&mut self, step: &PlanStep) -> Result<Tree, ExecError>;
    /// Lets one tick's worth of time pass (the mock's `wait`, a ManualClock's advance).
    /// An `Err` is a robot-level failure (connection lost, protective stop).
    fn advance(&mut self) -> Result<(), String>;
    /// Observations made by skills since the last call (ScanRow results).
    fn take_observations(&mut self) -> Observation {
        Observation::default()
    }
    /// Explains a failed action from what the robot sees.
    fn diagnose(&mut self, step: &PlanStep, outcome: Outcome<'_>) -> Diagnosis;
    /// Brings the robot back to a usable state after a failure (unlock a protective stop,
    /// reconnect). `Ok(false)`: it cannot.
    fn recover(&mut self, kind: FailureKind) -> Result<bool, ExecError>;
    /// The robot's clock (seconds; simulated time on the mock), for action durations.
    fn time(&mut self) -> f64 {
        0.0
    }
    /// Whether the run must stop now (an operator's signal, see [`Interrupt`]); checked
    /// before every action and between ticks. `Some(reason)`: the executor halts the tree,
    /// calls [`SkillSet::stand_still`] and ends the execution as interrupted.
    fn interrupted(&mut self) -> Option<String> {
        None
    }
    /// Brings the robot to a standstill after an interruption (a bounded wait; the gripper
    /// is left as it is, so a held item is not dropped).
    fn stand_still(&mut self) -> Result<(), String> {
        Ok(())
    }
}

/// Executor settings.
#[derive(Debug, Clone)]
pub struct ExecConfig {
    /// How many times to replan after failures before giving up.
    pub max_replans: usize,
    /// Tick budget per action.
    pub max_ticks_per_action: u64,
    /// The planner used for replanning.
    pub planner: PlannerConfig,
}

impl Default for ExecConfig {
    fn default() -> Self {
        ExecConfig {
            max_replans: 3,
            max_ticks_per_action: 100_000,
            planner: PlannerConfig::default(),
        }
    }
}

/// One executed (or refused) action.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ActionRecord {
    /// Which plan (0: the first, 1: after the first replan, ...).
    pub plan: usize,
    /// Index in that plan.
    pub index: usize,
    /// `(name arg ...)`.
    pub action: String,
    /// `success` or `failure`.
    pub status: String,
    /// Ticks the tree took.
    pub ticks: u64,
    /// Robot time the action took (s; 0 where the skills keep no clock).
    pub duration_s: f64,
    /// The failure's detail (empty on success).
    pub detail: String,
}

/// One failure.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct FailureRecord {
    /// Which plan.
    pub plan: usize,
    /// Index in that plan.
    pub index: usize,
    /// `(name arg ...)`.
    pub action: String,
    /// What kind.
    pub kind: FailureKind,
    /// Detail.
    pub detail: String,
    /// What the knowledge learnt (`-(fact)`, `+(fact)`).
    pub learnt: Vec<String>,
}

/// One new plan.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ReplanRecord {
    /// The plan's number (1 for the first replan).
    pub plan: usize,
    /// The failure (index into `failures`) that caused it.
    pub after_failure: usize,
    /// The new plan, one action per entry (empty when none was found).
    pub steps: Vec<String>,
    /// Its cost.
    pub cost: f64,
    /// Whether the planner found a plan.
    pub found: bool,
    /// The planner's statistics (grounded operators, first and final cost of an anytime
    /// search, its improvements, whether optimality was proven, times). Not serialised, so
    /// that the execution report holds no wall-clock times; `shelfbot run` reports them in
    /// `planning`.
    #[serde(skip)]
    pub search: SearchStats,
}

/// The outcome of executing a plan with replanning.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExecutionReport {
    /// Whether the goal holds at the end.
    pub success: bool,
    /// Why not, when not.
    pub reason: Option<String>,
    /// Every action in order.
    pub actions: Vec<ActionRecord>,
    /// Every failure in order.
    pub failures: Vec<FailureRecord>,
    /// Every new plan in order.
    pub replans: Vec<ReplanRecord>,
    /// Observations applied (ScanRow) in order.
    pub observations: Vec<String>,
    /// The facts at the end, sorted.
    pub final_facts: Vec<String>,
    /// Why the execution was stopped before its end (`SIGINT`, ...), if it was.
    pub interrupted: Option<String>,
}

fn show_fact((p, a): &GroundFact) -> String {
    if a.is_empty() {
        format!("({p})")
    } else {
        format!("({p} {})", a.join(" "))
    }
}

enum ActionEnd {
    Done(u64),
    Failed(Diagnosis, u64),
    /// Stopped on an [`Interrupt`]: the tree is halted, the robot stands still.
    Interrupted(String, u64),
}

fn run_action(
    skills: &mut dyn SkillSet,
    step: &PlanStep,
    cfg: &ExecConfig,
) -> Result<ActionEnd, ExecError> {
    let mut tree = skills.tree(step)?;
    let mut ticks = 0u64;
    loop {
        ticks += 1;
        let r = tree.tick_once();
        match r {
            Ok(Status::Success) | Ok(Status::Skipped) => return Ok(ActionEnd::Done(ticks)),
            Ok(Status::Failure) => {
                tree.halt();
                let d = skills.diagnose(step, Outcome::Failed(&tree));
                return Ok(ActionEnd::Failed(d, ticks));
            }
            Err(e) => {
                tree.halt();
                let d = skills.diagnose(step, Outcome::Error(&tree, &e));
                return Ok(ActionEnd::Failed(d, ticks));
            }
            Ok(Status::Running) => {
                if let Some(why) = skills.interrupted() {
                    tree.halt();
                    if let Err(e) = skills.stand_still() {
                        tracing::error!(cause = %e, "interrupted: the robot did not stand still");
                    }
                    return Ok(ActionEnd::Interrupted(why, ticks));
                }
                if ticks >= cfg.max_ticks_per_action {
                    tree.halt();
                    let d = skills.diagnose(step, Outcome::Timeout(&tree));
                    return Ok(ActionEnd::Failed(d, ticks));
                }
                if let Err(e) = skills.advance() {
                    tree.halt();
                    let d = skills.diagnose(step, Outcome::Robot(&tree, &e));
                    return Ok(ActionEnd::Failed(d, ticks));
                }
            }
        }
    }
}

/// Executes `plan` against `kb` with `skills`, replanning after failures.
///
/// Deterministic for deterministic skills: the report holds no wall-clock times.
pub fn execute(
    domain: &Domain,
    kb: &mut dyn KnowledgeStore,
    plan: &Plan,
    skills: &mut dyn SkillSet,
    cfg: &ExecConfig,
) -> Result<ExecutionReport, ExecError> {
    execute_with(domain, kb, plan, skills, cfg, &mut |_| {})
}

/// Something the executor did, as it happens (for live progress).
#[derive(Debug, Clone)]
pub enum ExecEvent<'a> {
    /// An action is about to run.
    Started(&'a PlanStep, usize),
    /// An action ended.
    Action(&'a ActionRecord),
    /// A failure was diagnosed.
    Failure(&'a FailureRecord),
    /// A new plan was made.
    Replan(&'a ReplanRecord),
}

/// [`execute`] with a callback for every action, failure and new plan.
pub fn execute_with(
    domain: &Domain,
    kb: &mut dyn KnowledgeStore,
    plan: &Plan,
    skills: &mut dyn SkillSet,
    cfg: &ExecConfig,
    on_event: &mut dyn FnMut(ExecEvent<'_>),
) -> Result<ExecutionReport, ExecError> {
    let mut run = Executor {
        domain,
        kb,
        skills,
        cfg,
        on_event,
        report: ExecutionReport {
            success: false,
            reason: None,
            actions: Vec::new(),
            failures: Vec::new(),
            replans: Vec::new(),
            observations: Vec::new(),
            final_facts: Vec::new(),
            interrupted: None,
        },
        plan_no: 0,
    };
    let mut plan = plan.clone();
    loop {
        match run.run_plan(&plan)? {
            StepEnd::Next => {
                run.finish()?;
                return Ok(run.report);
            }
            StepEnd::Stopped => return Ok(run.report),
            StepEnd::Failed(index, diag) => match run.after_failure(&plan, index, diag)? {
                Some(p) => plan = p,
                None => return Ok(run.report),
            },
        }
    }
}

/// How a step (or a whole plan) ended: on to the next, stopped (interrupted: the report is
/// final), or failed at the plan's action `index` with a diagnosis.
enum StepEnd {
    Next,
    Stopped,
    Failed(usize, Diagnosis),
}

/// One execution under way: the plan's steps run one by one against the live knowledge;
/// failures are handled by recovering and planning again.
struct Executor<'a> {
    domain: &'a Domain,
    kb: &'a mut dyn KnowledgeStore,
    skills: &'a mut dyn SkillSet,
    cfg: &'a ExecConfig,
    on_event: &'a mut dyn FnMut(ExecEvent<'_>),
    report: ExecutionReport,
    plan_no: usize,
}

impl Executor<'_> {
    /// Runs `plan`'s steps in order until one does not end with [`StepEnd::Next`].
    fn run_plan(&mut self, plan: &Plan) -> Result<StepEnd, ExecError> {
        for (index, step) in plan.steps.iter().enumerate() {
            let _span = tracing::info_span!("action", plan = self.plan_no, index, %step).entered();
            match self.run_step(plan, index, step)? {
                StepEnd::Next => {}
                end => return Ok(end),
            }
        }
        Ok(StepEnd::Next)
    }

    /// One step: checked against the live knowledge (re-read before every action:
    /// observations change it), run as a tree, recorded; its effects applied on success.
    fn run_step(
        &mut self,
        plan: &Plan,
        index: usize,
        step: &PlanStep,
    ) -> Result<StepEnd, ExecError> {
        let sim = Simulator::new(self.domain, &self.kb.problem())?;
        let state = sim.initial_state();
        if let Some(why) = self.skills.interrupted() {
            interrupted(&mut self.report, why, &sim.true_atoms(&state));
            return Ok(StepEnd::Stopped);
        }
        (self.on_event)(ExecEvent::Started(step, self.plan_no));
        let t0 = self.skills.time();
        let end = match sim.check(&state, step) {
            Err(unmet) => ActionEnd::Failed(
                Diagnosis {
                    kind: FailureKind::Precondition,
                    detail: unmet.to_string(),
                    observation: Observation::default(),
                },
                0,
            ),
            Ok(()) => run_action(self.skills, step, self.cfg)?,
        };
        self.record_action(index, step, &end, t0);
        match end {
            ActionEnd::Done(_) => {
                let next = sim
                    .apply(&state, step)
                    .map_err(|u| ExecError::Knowledge(u.to_string()))?;
                self.kb.set_facts(&sim.true_atoms(&next))?;
                self.learn_after(plan, index)
            }
            ActionEnd::Failed(d, _) => {
                tracing::warn!(kind = ?d.kind, detail = %d.detail, "action failed");
                Ok(StepEnd::Failed(index, d))
            }
            ActionEnd::Interrupted(why, _) => {
                // the action's effects are not applied: what it did is uncertain
                interrupted(&mut self.report, why, &sim.true_atoms(&state));
                Ok(StepEnd::Stopped)
            }
        }
    }

    fn record_action(&mut self, index: usize, step: &PlanStep, end: &ActionEnd, t0: f64) {
        let (status, ticks, detail) = match end {
            ActionEnd::Done(t) => ("success", *t, String::new()),
            ActionEnd::Failed(d, t) => ("failure", *t, d.detail.clone()),
            ActionEnd::Interrupted(why, t) => ("interrupted", *t, format!("interrupted by {why}")),
        };
        self.report.actions.push(ActionRecord {
            plan: self.plan_no,
            index,
            action: step.to_string(),
            status: status.into(),
            ticks,
            duration_s: self.skills.time() - t0,
            detail,
        });
        if let Some(a) = self.report.actions.last() {
            (self.on_event)(ExecEvent::Action(a));
        }
    }

    /// After action `index` succeeded: what the skills observed is learnt, and the rest of the
    /// plan must still hold on what the knowledge holds now.
    fn learn_after(&mut self, plan: &Plan, index: usize) -> Result<StepEnd, ExecError> {
        let obs = self.skills.take_observations();
        if obs.is_empty() {
            return Ok(StepEnd::Next);
        }
        self.report.observations.extend(obs.describe());
        self.kb.observe(&obs)?;
        let live = Simulator::new(self.domain, &self.kb.problem())?;
        let rest = Validator::validate_with(&live, &plan.steps[index + 1..]);
        if rest.valid {
            return Ok(StepEnd::Next);
        }
        Ok(StepEnd::Failed(
            index,
            Diagnosis {
                kind: FailureKind::ItemNotFound,
                detail: format!("what the robot saw invalidates the rest of the plan: {rest}"),
                observation: Observation::default(),
            },
        ))
    }

    /// The plan ran to its end: the final facts, and whether the goal holds.
    fn finish(&mut self) -> Result<(), ExecError> {
        let sim = Simulator::new(self.domain, &self.kb.problem())?;
        let st = sim.initial_state();
        self.report.final_facts = sorted_facts(&sim.true_atoms(&st));
        let unmet = sim.unmet_goals(&st);
        if unmet.is_empty() {
            self.report.success = true;
        } else {
            self.report.reason = Some(format!("goal not reached: {}", unmet.join(", ")));
        }
        Ok(())
    }

    /// Action `index` of `plan` failed: the knowledge learns what the robot saw, the failure
    /// is recorded, the robot recovers and a new plan is made from the live knowledge.
    /// `None`: the run ends here (interrupted, out of replans, no recovery, no plan).
    fn after_failure(
        &mut self,
        plan: &Plan,
        index: usize,
        diag: Diagnosis,
    ) -> Result<Option<Plan>, ExecError> {
        self.kb.observe(&diag.observation)?;
        self.report.failures.push(FailureRecord {
            plan: self.plan_no,
            index,
            action: plan
                .steps
                .get(index)
                .map(|s| s.to_string())
                .unwrap_or_default(),
            kind: diag.kind,
            detail: diag.detail.clone(),
            learnt: diag.observation.describe(),
        });
        let failure_no = self.report.failures.len() - 1;
        if let Some(f) = self.report.failures.last() {
            (self.on_event)(ExecEvent::Failure(f));
        }
        if let Some(why) = self.skills.interrupted() {
            // no recovery, no new plan: stop where the failure left the robot
            let sim = Simulator::new(self.domain, &self.kb.problem())?;
            interrupted(&mut self.report, why, &sim.true_atoms(&sim.initial_state()));
            return Ok(None);
        }
        if self.report.replans.len() >= self.cfg.max_replans {
            self.give_up(format!(
                "gave up after {} replans; last failure: {}",
                self.cfg.max_replans, diag.detail
            ));
            return Ok(None);
        }
        if !self.skills.recover(diag.kind)? {
            self.give_up(format!("the robot could not recover from {:?}", diag.kind));
            return Ok(None);
        }
        // What the robot's own state says after recovery (gripper, base).
        let obs = self.skills.take_observations();
        if !obs.is_empty() {
            self.report.observations.extend(obs.describe());
            self.kb.observe(&obs)?;
        }
        self.plan_no += 1;
        self.replan(failure_no)
    }

    /// A new plan after failure `failure_no`, recorded (`None`: none found; the run ends).
    fn replan(&mut self, failure_no: usize) -> Result<Option<Plan>, ExecError> {
        let result = replan(self.domain, &mut *self.kb, &self.cfg.planner)?;
        let found = match result.outcome {
            PlanOutcome::Found(p) => Some(p),
            PlanOutcome::Unsolvable | PlanOutcome::LimitReached => None,
        };
        if let Some(p) = &found {
            tracing::info!(plan = self.plan_no, steps = p.steps.len(), "replanned");
        }
        self.report.replans.push(ReplanRecord {
            plan: self.plan_no,
            after_failure: failure_no,
            steps: found
                .iter()
                .flat_map(|p| &p.steps)
                .map(|s| s.to_string())
                .collect(),
            cost: found.as_ref().map_or(0.0, |p| p.cost),
            found: found.is_some(),
            search: result.stats,
        });
        match &found {
            Some(_) => {
                if let Some(r) = self.report.replans.last() {
                    (self.on_event)(ExecEvent::Replan(r));
                }
            }
            None => self.give_up("no plan from the live knowledge after the failure".into()),
        }
        Ok(found)
    }

    /// Ends the run unsuccessfully for `why`, with the facts as they stand.
    fn give_up(&mut self, why: String) {
        if let Ok(sim) = Simulator::new(self.domain, &self.kb.problem()) {
            self.report.final_facts = sorted_facts(&sim.true_atoms(&sim.initial_state()));
        }
        self.report.reason = Some(why);
    }
}

/// Plans from the live knowledge: on the task `kb` gives the planner, and on the full task
/// once more if that one is a reduced task that proved unsolvable. A plan found is
/// validated on the full task before it is used.
pub fn replan(
    domain: &Domain,
    kb: &mut dyn KnowledgeStore,
    planner: &PlannerConfig,
) -> Result<crate::planner::PlanResult, ExecError> {
    let mut result = Planner::new(planner.clone()).plan(domain, &kb.problem())?;
    if result.outcome == PlanOutcome::Unsolvable && kb.widen() {
        tracing::info!("the reduced task is unsolvable: planning on the full task");
        result = Planner::new(planner.clone()).plan(domain, &kb.problem())?;
    }
    if let PlanOutcome::Found(p) = &result.outcome {
        let check = Validator::validate(domain, &kb.full_problem(), &p.steps)?;
        if !check.valid {
            return Err(ExecError::Knowledge(format!(
                "the plan for the reduced task is not valid on the full task: {check}"
            )));
        }
    }
    Ok(result)
}

/// Ends the report as interrupted by `why`, with the facts as they stood (`atoms`).
fn interrupted(report: &mut ExecutionReport, why: String, atoms: &[GroundFact]) {
    tracing::warn!(reason = %why, "execution interrupted");
    report.final_facts = sorted_facts(atoms);
    report.reason = Some(format!("interrupted by {why}"));
    report.interrupted = Some(why);
}

fn sorted_facts(atoms: &[GroundFact]) -> Vec<String> {
    let mut v: Vec<String> = atoms.iter().map(show_fact).collect();
    v.sort();
    v
}

/// A small retail domain for examples and tests (the shape of `domains/retail.pddl`).
pub const TEST_DOMAIN: &str = r#"(define (domain retail-test)
  (:requirements :strips :typing :negative-preconditions)
  (:types robot location item - object shelf-row buffer - location)
  (:predicates (robot-at ?r - robot ?l - location) (item-at ?i - item ?l - location)
    (holding ?r - robot ?i - item) (hand-empty ?r - robot))
  (:action move :parameters (?r - robot ?from ?to - location)
    :precondition (and (robot-at ?r ?from) (not (= ?from ?to)))
    :effect (and (not (robot-at ?r ?from)) (robot-at ?r ?to)))
  (:action pick-up :parameters (?r - robot ?i - item ?l - location)
    :precondition (and (robot-at ?r ?l) (item-at ?i ?l) (hand-empty ?r))
    :effect (and (holding ?r ?i) (not (item-at ?i ?l)) (not (hand-empty ?r))))
  (:action put-down :parameters (?r - robot ?i - item ?l - location)
    :precondition (and (robot-at ?r ?l) (holding ?r ?i))
    :effect (and (item-at ?i ?l) (hand-empty ?r) (not (holding ?r ?i)))))"#;

/// A problem for [`TEST_DOMAIN`]: move `m1` from `row-b` to `row-a`.
pub const TEST_PROBLEM: &str = r#"(define (problem p) (:domain retail-test)
  (:objects r - robot start - location row-a row-b - shelf-row buffer - buffer m1 m2 - item)
  (:init (robot-at r start) (hand-empty r) (item-at m1 row-b) (item-at m2 row-a))
  (:goal (and (item-at m1 row-a) (item-at m2 row-a))))"#;

#[cfg(test)]
mod tests;
