//! # pipeline: `shelfbot run`
//!
//! Joins the stages: scenario → perception → kb → planner → skills (on a driver), reports each
//! stage as it happens through a callback, checks the outcome against the scenario's
//! `expect:` and produces the [`Report`] written to `report.json`.
//!
//! May depend on: every stage (it is the top of the crate).
// Errors are rare and carry their full context (names, types, positions) for the user.
#![allow(clippy::result_large_err)]

pub mod cli;
mod execute;
pub mod journal;
pub mod knowledge;
pub mod perceive;
pub mod resume;

pub use execute::{DriverSpec, ExecutedAction, Execution};
pub use knowledge::Correction;
pub use perceive::{Anomaly, AnomalyKind, Perception};
pub use resume::{ResumeError, ResumePoint, Resumed};

use crate::skills::exec::{FailureRecord, ReplanRecord};
use crate::skills::store::TraceSample;

use crate::planner::{self, PlanOutcome, SearchStats};
use crate::scenario::Scenario;
use serde::Serialize;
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
    /// An action finished (successfully or not).
    Executed(ExecutedAction),
    /// An action failed and the failure was diagnosed.
    Failure(FailureRecord),
    /// The executor planned again from the live knowledge.
    Replan(ReplanRecord),
    /// A stage ended, with its wall time in milliseconds.
    StageFinished(&'static str, f64),
}

/// One `expect:` entry checked against the final world.
#[derive(Debug, Clone, Serialize)]
pub struct ExpectResult {
    /// The item.
    pub item: String,
    /// Where it had to be.
    pub expected: String,
    /// Where it is (`None`: on no row and not at the buffer).
    pub found: Option<String>,
    /// How it had to stand, if the scenario says.
    pub orientation: Option<crate::scenario::Orientation>,
    /// How it stands.
    pub found_orientation: crate::scenario::Orientation,
    /// Whether they agree.
    pub ok: bool,
}

/// The outcome of `shelfbot run`, written as `report.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Scenario name.
    pub scenario: String,
    /// Whether every `expect:` entry holds.
    pub success: bool,
    /// Why not, when not.
    pub reason: Option<String>,
    /// What perception saw, row by row.
    pub perception: Perception,
    /// The flagged items.
    pub anomalies: Vec<Anomaly>,
    /// Where each flagged item was to go.
    pub corrections: Vec<Correction>,
    /// The plan, one action per entry, as `(name arg ...)`.
    pub plan: Vec<String>,
    /// The plan's cost.
    pub plan_cost: f64,
    /// Search statistics of the planner.
    pub search: SearchStats,
    /// Which robot ran the plan (`mock`, `rtde://HOST:PORT`).
    pub driver: String,
    /// Every executed action in order, over all plans.
    pub executed: Vec<ExecutedAction>,
    /// Every failure during execution.
    pub failures: Vec<FailureRecord>,
    /// Every new plan made after a failure.
    pub replans: Vec<ReplanRecord>,
    /// What the robot saw that the knowledge learnt (`+(fact)`, `-(fact)`).
    pub observations: Vec<String>,
    /// Goal changes made when items turned out to be gone.
    pub notes: Vec<String>,
    /// The robot's motion (base pose, joints), sampled every 0.1 s of robot time.
    pub trace: Vec<TraceSample>,
    /// The `expect:` checks.
    pub expect: Vec<ExpectResult>,
    /// Wall time of each stage in milliseconds.
    pub stages_ms: BTreeMap<String, f64>,
    /// The signal that stopped the run (`SIGINT`, `SIGTERM`), if one did; `executed` then
    /// ends with the action it stopped (status `interrupted`).
    pub interrupted: Option<String>,
    /// Where a resumed run carried on (`--resume`); `executed`, `failures` and `replans` then
    /// cover every part of the run.
    pub resumed: Option<Resumed>,
}

/// Options of a run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Planner configuration (default: A* with LM-cut, so the robot drives the shortest
    /// total distance; store tasks are small).
    pub planner: planner::PlannerConfig,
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

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            planner: planner::PlannerConfig::astar("lmcut"),
            driver: DriverSpec::Mock,
            detector: crate::perception::Detector::Classical,
            interrupt: Default::default(),
            journal: None,
            resume: None,
        }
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

/// The stages of [`run`], journaled to `writer`.
fn run_stages(
    scenario: &Scenario,
    options: &RunOptions,
    writer: Option<&journal::Writer>,
    on_event: &mut dyn FnMut(&Event),
) -> Result<Report, PipelineError> {
    let mut stages_ms = BTreeMap::new();
    let stage = |name: &'static str, on_event: &mut dyn FnMut(&Event)| {
        on_event(&Event::StageStarted(name));
        (name, Instant::now())
    };
    let finish = |(name, t): (&'static str, Instant),
                  stages_ms: &mut BTreeMap<String, f64>,
                  on_event: &mut dyn FnMut(&Event)| {
        let ms = t.elapsed().as_secs_f64() * 1e3;
        stages_ms.insert(name.to_string(), ms);
        on_event(&Event::StageFinished(name, ms));
    };

    let s = stage("perception", on_event);
    let perception = perceive::perceive_or_report(
        scenario,
        &perceive::PerceiveOptions {
            detector: options.detector.clone(),
            ..Default::default()
        },
    );
    for a in &perception.anomalies {
        on_event(&Event::Anomaly(a.clone()));
    }
    finish(s, &mut stages_ms, on_event);

    let s = stage("knowledge", on_event);
    let domain_path = scenario.domain_path();
    let domain_text =
        std::fs::read_to_string(&domain_path).map_err(|source| PipelineError::Io {
            path: domain_path.display().to_string(),
            source,
        })?;
    let domain = planner::parse_domain(&domain_text, &domain_path.display().to_string())?;
    let mut kb = knowledge::store_kb(&domain, scenario)?;
    let corrections = knowledge::add_goal(&mut kb, scenario, &perception)?;
    for c in &corrections {
        on_event(&Event::Correction(c.clone()));
    }
    if let Some(r) = &options.resume {
        // the facts and goal the interrupted run had reached
        r.restore_kb(&mut kb)?;
    }
    let problem_name = scenario.spec.name.replace(['_', ' '], "-");
    let problem = kb.to_problem(&problem_name);
    finish(s, &mut stages_ms, on_event);

    let s = stage("planning", on_event);
    let result = planner::Planner::new(options.planner.clone()).plan(&domain, &problem)?;
    let (plan, search) = match result.outcome {
        PlanOutcome::Found(plan) => (Some(plan), result.stats),
        PlanOutcome::Unsolvable | PlanOutcome::LimitReached => (None, result.stats),
    };
    if let Some(p) = &plan {
        on_event(&Event::Plan(
            p.steps.iter().map(|s| s.to_string()).collect(),
            p.cost,
        ));
    }
    finish(s, &mut stages_ms, on_event);

    let Some(plan) = plan else {
        return Ok(Report {
            scenario: scenario.spec.name.clone(),
            success: false,
            reason: Some("the planner found no plan".into()),
            anomalies: perception.anomalies.clone(),
            perception,
            corrections,
            plan: vec![],
            plan_cost: 0.0,
            search,
            driver: driver_name(&options.driver),
            executed: vec![],
            failures: vec![],
            replans: vec![],
            observations: vec![],
            notes: vec![],
            trace: vec![],
            expect: vec![],
            stages_ms,
            interrupted: None,
            resumed: None,
        });
    };

    let s = stage("execution", on_event);
    let execution = execute::execute(
        scenario,
        &domain,
        kb,
        &problem_name,
        &plan,
        &options.driver,
        &options.planner,
        &options.detector,
        execute::Session {
            interrupt: Some(&options.interrupt),
            journal: writer,
            resume: options.resume.as_ref(),
        },
        on_event,
    )?;
    finish(s, &mut stages_ms, on_event);

    let expect: Vec<ExpectResult> = scenario
        .spec
        .expect
        .iter()
        .map(|e| {
            let found = execution
                .final_locations
                .get(&e.item.value)
                .cloned()
                .flatten();
            let found_orientation = execution
                .final_orientation
                .get(&e.item.value)
                .copied()
                .unwrap_or_default();
            ExpectResult {
                item: e.item.value.clone(),
                expected: e.at.value.clone(),
                ok: found.as_deref() == Some(e.at.value.as_str())
                    && e.orientation.is_none_or(|o| o == found_orientation),
                found,
                orientation: e.orientation,
                found_orientation,
            }
        })
        .collect();
    let failed: Vec<String> = expect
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
        .collect();
    let reason = if let Some(why) = &execution.interrupted {
        Some(resume::interrupted_reason(why, &execution.executed))
    } else if let Some(f) = &execution.failure {
        Some(format!("execution failed: {f}"))
    } else if !failed.is_empty() {
        Some(failed.join("; "))
    } else {
        None
    };
    Ok(Report {
        scenario: scenario.spec.name.clone(),
        success: reason.is_none(),
        reason,
        anomalies: perception.anomalies.clone(),
        perception,
        corrections,
        plan: plan.steps.iter().map(|s| s.to_string()).collect(),
        plan_cost: plan.cost,
        search,
        driver: driver_name(&options.driver),
        executed: execution.executed,
        failures: execution.failures,
        replans: execution.replans,
        observations: execution.observations,
        notes: execution.notes,
        trace: execution.trace,
        expect,
        stages_ms,
        interrupted: execution.interrupted,
        resumed: execution.resumed.map(|(learnt, plan)| Resumed {
            learnt,
            plan,
            ..Default::default()
        }),
    })
}
