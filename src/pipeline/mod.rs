//! # pipeline: `shelfbot run`
//!
//! Joins the stages: scenario → perception → kb → planner → skills (on a driver), reports each
//! stage as it happens through a callback, checks the outcome against the scenario's
//! `expect:` and produces the [`Report`] written to `report.json`.
//!
//! May depend on: world, scenario, perception, kb, planner, kinematics, drivers, skills,
//! package, report, signals (it is the top of the crate).
// Errors are rare and carry their full context (names, types, positions) for the user.
#![allow(clippy::result_large_err)]

pub mod cli;
mod execute;
pub mod journal;
pub mod knowledge;
pub mod perceive;
pub mod resume;

pub use crate::report::{
    Correction, ExecutedAction, ExpectResult, Perception, PlanningRecord, Report, Resumed,
};
pub use execute::{DriverSpec, Execution, TrafficSlot};
pub use perceive::{Anomaly, DetectionRule};
pub use resume::{ResumeError, ResumePoint};

use crate::skills::exec::{FailureRecord, ReplanRecord};

use crate::planner::{self, PlanOutcome, SearchStats};
use crate::scenario::Scenario;
use std::collections::BTreeMap;
use std::time::Instant;
use thiserror::Error;

/// Why a run could not be carried out at all (as opposed to a run that ended unsuccessfully,
/// which is a [`Report`] with `success: false`).
#[derive(Debug, Error)]
pub enum PipelineError {
    /// The scenario file is wrong.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// The domain file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The domain has a PDDL error.
    #[error(transparent)]
    Pddl(#[from] crate::planner::PddlError),
    /// The planner refused the task.
    #[error(transparent)]
    Planner(#[from] crate::planner::PlannerError),
    /// The scenario's anomaly-type package is wrong (every problem, located).
    #[error("package: {0}")]
    Package(#[from] crate::package::PackageError),
    /// The scenario's facts do not fit the domain.
    #[error("knowledge base: {0}")]
    Kb(#[from] crate::kb::KbError),
    /// The robot backend could not be set up.
    #[error("driver: {0}")]
    Driver(#[from] crate::drivers::Error),
    /// Execution could not go on (no skill for an action, the knowledge refused an update).
    #[error("execution: {0}")]
    Exec(#[from] crate::skills::exec::ExecError),
    /// The journal could not be written.
    #[error("journal {path}: {source}")]
    Journal {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
}

/// Something that happened during a run, in order (for live progress output).
#[derive(Debug, Clone)]
pub enum Event {
    /// A stage began.
    StageStarted(&'static str),
    /// Perception flagged an item.
    Anomaly(Anomaly),
    /// A correction was decided.
    Correction(Correction),
    /// The planner returned a plan.
    Plan(Vec<String>, f64),
    /// A planning call ended (the first plan; replans come with [`Event::Replan`]).
    Planned(PlanningRecord),
    /// An action finished (successfully or not).
    Executed(ExecutedAction),
    /// An action failed and the failure was diagnosed.
    Failure(FailureRecord),
    /// The executor planned again from the live knowledge.
    Replan(ReplanRecord),
    /// A stage ended, with its wall time in milliseconds.
    StageFinished(&'static str, f64),
    /// The store as the skills know it after an action (only on a fleet robot's share,
    /// [`run_share`]: what its agent publishes).
    Snapshot(Box<crate::skills::store::StoreSnapshot>),
}

/// Options of a run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Planner configuration of every planning call (`None`, the default: what the
    /// scenario's `planning:` asks for, see [`planner_config`]).
    pub planner: Option<planner::PlannerConfig>,
    /// The robot.
    pub driver: DriverSpec,
    /// The product detector of the perception stage and of every row scan during execution.
    pub detector: crate::perception::Detector,
    /// A stop request (a signal): the running skill is halted, the robot stopped, and the run
    /// ends with `interrupted` set.
    pub interrupt: crate::skills::exec::Interrupt,
    /// Write the run journal here (`DIR/journal.jsonl`; `None`: no journal).
    pub journal: Option<std::path::PathBuf>,
    /// Carry on this interrupted run (from its journal) instead of starting afresh.
    pub resume: Option<ResumePoint>,
}

/// The planner configuration for a scenario's `planning:`: the anytime search within the
/// budget, or with `optimal: true` A* with LM-cut limited to the budget.
///
/// ```
/// use shelfbot::planner::SearchKind;
/// use shelfbot::scenario::PlanningSpec;
/// let c = shelfbot::pipeline::planner_config(&PlanningSpec::default());
/// assert_eq!(c.search, SearchKind::Anytime);
/// assert_eq!(c.timeout.unwrap().as_secs_f64(), 2.0);
/// let c = shelfbot::pipeline::planner_config(&PlanningSpec { budget_s: 5.0, optimal: true });
/// assert_eq!((c.search, c.heuristic.as_str()), (SearchKind::Astar, "lmcut"));
/// ```
pub fn planner_config(spec: &crate::scenario::PlanningSpec) -> planner::PlannerConfig {
    let budget = std::time::Duration::from_secs_f64(spec.budget_s);
    if spec.optimal {
        planner::PlannerConfig {
            timeout: Some(budget),
            ..planner::PlannerConfig::astar("lmcut")
        }
    } else {
        planner::PlannerConfig::anytime(budget)
    }
}

fn driver_name(d: &DriverSpec) -> String {
    match d {
        DriverSpec::Mock => "mock".into(),
        DriverSpec::Rtde {
            host, rtde_port, ..
        } => format!("rtde://{host}:{rtde_port}"),
    }
}

/// Runs a scenario end to end on the in-process kinematic mock.
///
/// ```no_run
/// let s = shelfbot::scenario::Scenario::load("scenarios/misplaced_item.yaml").unwrap();
/// let report = shelfbot::pipeline::run(&s, &Default::default(), &mut |_| {}).unwrap();
/// assert!(report.success);
/// ```
pub fn run(
    scenario: &Scenario,
    options: &RunOptions,
    on_event: &mut dyn FnMut(&Event),
) -> Result<Report, PipelineError> {
    let writer = journal::open(scenario, options)?;
    let mut tee = |e: &Event| {
        if let Some(w) = &writer {
            w.event(e);
        }
        on_event(e)
    };
    let report = run_stages(scenario, options, writer.as_ref(), &mut tee)?;
    let mut report = match &options.resume {
        Some(r) => r.merge(report),
        None => report,
    };
    if let Some(w) = &writer {
        w.finish(&report);
        if let Some(e) = w.error() {
            report.notes.push(format!(
                "the journal {} is incomplete: a write failed ({e})",
                w.path().display()
            ));
        }
    }
    Ok(report)
}

/// What one robot of a fleet did with its share of the goals ([`run_share`]).
#[derive(Debug, Clone)]
pub struct ShareOutcome {
    /// The first plan (`(action args)` per step); empty when none was found or needed.
    pub plan: Vec<String>,
    /// The execution, when there was a plan.
    pub execution: Option<Execution>,
    /// Why the share did not succeed, if it did not.
    pub reason: Option<String>,
}

/// A fleet robot's share of a run: the planning and execution stages of [`run`] on the
/// knowledge base `kb` (the store as it is now with this robot's goals), driving under
/// `traffic`, journaled to `options.journal`. Perception and the goal split are the
/// coordinator's (`crate::fleet`); this is the one execution path both use.
pub fn run_share(
    scenario: &Scenario,
    package: &crate::package::Package,
    kb: crate::kb::KnowledgeBase,
    options: &RunOptions,
    traffic: &TrafficSlot,
    on_event: &mut dyn FnMut(&Event),
) -> Result<ShareOutcome, PipelineError> {
    let writer = journal::open(scenario, options)?;
    let mut tee = |e: &Event| {
        if let Some(w) = &writer {
            w.event(e);
        }
        on_event(e)
    };
    let planner = options
        .planner
        .clone()
        .unwrap_or_else(|| planner_config(&scenario.spec.planning));
    let problem_name = scenario.spec.name.replace(['_', ' '], "-");
    let planned = plan_stage(&package.domain, scenario, kb, &problem_name, &planner)?;
    let Some(plan) = planned.plan else {
        let reason = no_plan_reason(&planned.outcome, &planner);
        return Ok(ShareOutcome {
            plan: vec![],
            execution: None,
            reason: Some(reason),
        });
    };
    let session = execute::Session {
        interrupt: Some(&options.interrupt),
        journal: writer.as_ref(),
        resume: None,
        traffic: Some(traffic),
    };
    let execution = execute::execute(
        scenario,
        &package.domain,
        planned.kb,
        &plan,
        &options.driver,
        &planner,
        package,
        &options.detector,
        session,
        &mut tee,
    )?;
    let reason = execution
        .interrupted
        .clone()
        .or_else(|| execution.failure.clone());
    Ok(ShareOutcome {
        plan: plan.steps.iter().map(|s| s.to_string()).collect(),
        execution: Some(execution),
        reason,
    })
}

/// The stages of [`run`], journaled to `writer`.
fn run_stages(
    scenario: &Scenario,
    options: &RunOptions,
    writer: Option<&journal::Writer>,
    on_event: &mut dyn FnMut(&Event),
) -> Result<Report, PipelineError> {
    let mut stages = Stages::default();
    let planner = options
        .planner
        .clone()
        .unwrap_or_else(|| planner_config(&scenario.spec.planning));
    let budget_s = planner.timeout.map_or(0.0, |t| t.as_secs_f64());
    let package = scenario_package(scenario)?;

    let s = stages.start("perception", on_event);
    let perception = perception_stage(scenario, &package, options, on_event);
    stages.finish(s, on_event);

    let s = stages.start("knowledge", on_event);
    let (mut kb, corrections, problem_name) = knowledge_stage(scenario, &package, &perception)?;
    let domain = package.domain.clone();
    for c in &corrections {
        on_event(&Event::Correction(c.clone()));
    }
    if let Some(r) = &options.resume {
        // the facts and goal the interrupted run had reached
        r.restore_kb(&mut kb)?;
    }
    stages.finish(s, on_event);

    let s = stages.start("planning", on_event);
    let planned = plan_stage(&domain, scenario, kb, &problem_name, &planner)?;
    let first = planned_events(&planned, budget_s, on_event);
    stages.finish(s, on_event);

    let mut report = started_report(scenario, options, perception, corrections, &planned);
    let Some(plan) = planned.plan else {
        report.reason = Some(no_plan_reason(&planned.outcome, &planner));
        report.planning = vec![first];
        report.stages_ms = stages.ms;
        return Ok(report);
    };

    let s = stages.start("execution", on_event);
    let execution = execute::execute(
        scenario,
        &domain,
        planned.kb,
        &plan,
        &options.driver,
        &planner,
        &package,
        &options.detector,
        execute::Session {
            interrupt: Some(&options.interrupt),
            journal: writer,
            resume: options.resume.as_ref(),
            traffic: None,
        },
        on_event,
    )?;
    stages.finish(s, on_event);

    let mut planning = vec![first];
    planning.extend(
        execution
            .replans
            .iter()
            .map(|r| PlanningRecord::new(r.plan, r.found, &r.search, budget_s)),
    );
    report.planning = planning;
    report.stages_ms = stages.ms;
    Ok(executed_report(report, scenario, &plan, execution))
}

/// The scenario's anomaly-type package: the folder its `domain:` names, or the built-in one.
pub fn scenario_package(scenario: &Scenario) -> Result<crate::package::Package, PipelineError> {
    let domain = scenario.spec.domain.as_deref();
    Ok(crate::package::Package::for_scenario(
        &scenario.path,
        domain,
    )?)
}

/// Perception of the scenario's shelves for the package's anomaly types, each anomaly
/// reported as an event.
pub fn perception_stage(
    scenario: &Scenario,
    package: &crate::package::Package,
    options: &RunOptions,
    on_event: &mut dyn FnMut(&Event),
) -> Perception {
    let perception = perceive::perceive_or_report(
        scenario,
        &perceive::PerceiveOptions {
            detector: options.detector.clone(),
            detections: package.detections(),
            ..Default::default()
        },
    );
    for a in &perception.anomalies {
        on_event(&Event::Anomaly(a.clone()));
    }
    perception
}

/// The events of the first planning call (the plan, if one, and the call's record); the
/// record is returned for the report.
fn planned_events(
    planned: &Planned,
    budget_s: f64,
    on_event: &mut dyn FnMut(&Event),
) -> PlanningRecord {
    if let Some(p) = &planned.plan {
        on_event(&Event::Plan(
            p.steps.iter().map(|s| s.to_string()).collect(),
            p.cost,
        ));
    }
    let record = PlanningRecord::new(0, planned.plan.is_some(), &planned.stats, budget_s);
    on_event(&Event::Planned(record.clone()));
    record
}

/// The report as it stands before execution: what perception saw, the corrections, the first
/// search's statistics.
fn started_report(
    scenario: &Scenario,
    options: &RunOptions,
    perception: Perception,
    corrections: Vec<Correction>,
    planned: &Planned,
) -> Report {
    Report {
        scenario: scenario.spec.name.clone(),
        success: false,
        reason: None,
        anomalies: perception.anomalies.clone(),
        perception,
        corrections,
        plan: vec![],
        plan_cost: 0.0,
        search: planned.stats.clone(),
        planning: vec![],
        driver: driver_name(&options.driver),
        executed: vec![],
        failures: vec![],
        replans: vec![],
        observations: vec![],
        notes: vec![],
        trace: vec![],
        expect: vec![],
        stages_ms: BTreeMap::new(),
        interrupted: None,
        resumed: None,
    }
}

/// The report completed with what execution did: the outcome, the executed actions, the
/// failures and replans, the final store checked against `expect:`.
fn executed_report(
    mut report: Report,
    scenario: &Scenario,
    plan: &planner::Plan,
    execution: Execution,
) -> Report {
    let expect = expect_results(scenario, &execution);
    let failed = unmet_expectations(&expect);
    report.reason = if let Some(why) = &execution.interrupted {
        Some(resume::interrupted_reason(why, &execution.executed))
    } else if let Some(f) = &execution.failure {
        Some(format!("execution failed: {f}"))
    } else if !failed.is_empty() {
        Some(failed.join("; "))
    } else {
        None
    };
    report.success = report.reason.is_none();
    report.plan = plan.steps.iter().map(|s| s.to_string()).collect();
    report.plan_cost = plan.cost;
    report.executed = execution.executed;
    report.failures = execution.failures;
    report.replans = execution.replans;
    report.observations = execution.observations;
    report.notes = execution.notes;
    report.trace = execution.trace;
    report.expect = expect;
    report.interrupted = execution.interrupted;
    report.resumed = execution.resumed.map(|(learnt, plan)| Resumed {
        learnt,
        plan,
        ..Default::default()
    });
    report
}

/// Stage wall times, reported as they end.
#[derive(Default)]
struct Stages {
    ms: BTreeMap<String, f64>,
}

impl Stages {
    fn start(
        &mut self,
        name: &'static str,
        on_event: &mut dyn FnMut(&Event),
    ) -> (&'static str, Instant) {
        on_event(&Event::StageStarted(name));
        (name, Instant::now())
    }
    fn finish(&mut self, (name, t): (&'static str, Instant), on_event: &mut dyn FnMut(&Event)) {
        let ms = t.elapsed().as_secs_f64() * 1e3;
        self.ms.insert(name.to_string(), ms);
        on_event(&Event::StageFinished(name, ms));
    }
}

/// The knowledge base with its goal (the package's templates), the corrections and the
/// problem's name.
pub fn knowledge_stage(
    scenario: &Scenario,
    package: &crate::package::Package,
    perception: &Perception,
) -> Result<(crate::kb::KnowledgeBase, Vec<Correction>, String), PipelineError> {
    let mut kb = knowledge::store_kb(&package.domain, scenario)?;
    let corrections = knowledge::add_goal(&mut kb, scenario, perception, package)?;
    let problem_name = scenario.spec.name.replace(['_', ' '], "-");
    Ok((kb, corrections, problem_name))
}

/// What the planning stage produced.
struct Planned<'a> {
    plan: Option<planner::Plan>,
    outcome: PlanOutcome,
    stats: SearchStats,
    /// The live knowledge, given the whole store when the reduced task was unsolvable.
    kb: knowledge::StoreKnowledge<'a>,
}

/// Plans on the task the knowledge gives the planner (the goal-relevant part of the store),
/// on the whole store when that proves unsolvable, and validates the plan on the whole store.
fn plan_stage<'a>(
    domain: &planner::ast::Domain,
    scenario: &'a Scenario,
    kb: crate::kb::KnowledgeBase,
    problem_name: &str,
    config: &planner::PlannerConfig,
) -> Result<Planned<'a>, PipelineError> {
    let mut knowledge = knowledge::StoreKnowledge::new(kb, domain, scenario, problem_name);
    let result = crate::skills::exec::replan(domain, &mut knowledge, config)?;
    let plan = match &result.outcome {
        PlanOutcome::Found(p) => Some(p.clone()),
        PlanOutcome::Unsolvable | PlanOutcome::LimitReached => None,
    };
    Ok(Planned {
        plan,
        outcome: result.outcome,
        stats: result.stats,
        kb: knowledge,
    })
}

/// Why the planning stage gave no plan, in words that name the budget.
fn no_plan_reason(outcome: &PlanOutcome, config: &planner::PlannerConfig) -> String {
    let budget = config
        .timeout
        .map_or_else(|| "no".to_string(), |t| format!("{} s", t.as_secs_f64()));
    match (outcome, config.search) {
        (PlanOutcome::Unsolvable, _) => "the planner found no plan: the task is unsolvable".into(),
        (_, planner::SearchKind::Astar) => format!(
            "the planner found no optimal plan (A* with {}) within the planning budget of {budget} \
             (scenario key planning.budget_s; planning.optimal: false plans anytime instead)",
            config.heuristic
        ),
        _ => format!(
            "the planner found no plan within the planning budget of {budget} (planning.budget_s)"
        ),
    }
}

/// Each `expect:` entry against where execution left the items.
fn expect_results(scenario: &Scenario, execution: &Execution) -> Vec<ExpectResult> {
    expect_results_at(
        scenario,
        &execution.final_locations,
        &execution.final_orientation,
    )
}

/// Each `expect:` entry against where the items are (`locations`: row id, buffer id or `None`)
/// and how they stand.
pub fn expect_results_at(
    scenario: &Scenario,
    locations: &BTreeMap<String, Option<String>>,
    orientation: &BTreeMap<String, crate::world::Orientation>,
) -> Vec<ExpectResult> {
    scenario
        .spec
        .expect
        .iter()
        .map(|e| {
            let found = locations.get(&e.item.value).cloned().flatten();
            let found_orientation = orientation.get(&e.item.value).copied().unwrap_or_default();
            let want = e.at.value.as_str();
            // a row id or the buffer, or a group: any row meant for it
            let place_ok = found.as_deref() == Some(want)
                || found.as_deref().is_some_and(|f| {
                    scenario.world.row(f).and_then(|r| r.group.as_deref()) == Some(want)
                });
            ExpectResult {
                item: e.item.value.clone(),
                expected: e.at.value.clone(),
                ok: place_ok && e.orientation.is_none_or(|o| o == found_orientation),
                found,
                orientation: e.orientation,
                found_orientation,
            }
        })
        .collect()
}

/// The unmet entries, in words.
pub fn unmet_expectations(expect: &[ExpectResult]) -> Vec<String> {
    expect
        .iter()
        .filter(|e| !e.ok)
        .map(|e| {
            let (now, want) = match e.orientation {
                Some(o) => (
                    format!(" ({:?})", e.found_orientation).to_lowercase(),
                    format!(" ({o:?})").to_lowercase(),
                ),
                None => (String::new(), String::new()),
            };
            format!(
                "{} is at {}{now} but should be at {}{want}",
                e.item,
                e.found.as_deref().unwrap_or("no known location"),
                e.expected,
            )
        })
        .collect()
}
