//! The execution stage of a run: the plan runs as behaviour trees of the store skills
//! ([`crate::skills::store`]) on the chosen robot, monitored against the live knowledge base
//! and replanned after failures ([`crate::skills::exec`]).
//!
//! Owns building that robot: the in-process mock, with the scenario's `faults:` turned into
//! driver faults ([`driver_faults`]), or a UR over RTDE with the items tracked around it (it
//! applies the faults about the world only), placed at the robot's start.
//!
//! May depend on: skills (exec, store), package (the trees, the detections), drivers (the
//! backends, the item tracker, faults),
//! perception (ScanRow's look), planner, kb, scenario, world, report (the executed-action
//! record), and the pipeline's journal, knowledge and resume.

use super::journal::{self, Checkpoint, Entry};
use super::knowledge::StoreKnowledge;
use super::resume::ResumePoint;
use super::{Event, PipelineError};
use crate::drivers::faults::Fault;
use crate::drivers::items::{ItemTracker, WorldRobot};
use crate::drivers::limits::Limited;
use crate::drivers::mock::MockRobot;
use crate::drivers::native::{RtdeConfig, RtdeRobot};
use crate::drivers::{BasePose, Joints};
use crate::package::Package;
use crate::perception::Detector;
use crate::planner::ast::Domain;
use crate::planner::{Plan, PlannerConfig};
use crate::report::ExecutedAction;
use crate::scenario::{FaultSpec, Scenario};
use crate::skills::exec::{
    execute_with, ActionRecord, ExecConfig, ExecError, ExecEvent, ExecutionReport, FailureRecord,
    GroundFact, Interrupt, KnowledgeStore, Observation, ReplanRecord,
};
use crate::skills::store::geometry::{ARM_MOUNT, STOW, TOOL_LENGTH};
use crate::skills::store::{RowScan, Scanner, StoreCtx, StoreSkills, StoreSnapshot, TraceSample};
use crate::world::{Orientation, World};
use nalgebra::Isometry3;
use std::cell::RefCell;
use std::collections::{BTreeMap, BTreeSet};
use std::rc::Rc;
use std::time::Duration;

/// Which robot the skills drive.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum DriverSpec {
    /// The in-process kinematic mock (deterministic, simulated time; honours every `faults:`
    /// entry; over RTDE only the world faults apply).
    #[default]
    Mock,
    /// A UR controller (or `shelfbot mock-ur`) over RTDE, with these ports.
    Rtde {
        /// Host.
        host: String,
        /// RTDE port (30004).
        rtde_port: u16,
        /// Dashboard port (29999).
        dashboard_port: u16,
        /// First script port (30001; the primary interface is the next but one, 30003).
        script_port: u16,
    },
}

impl std::str::FromStr for DriverSpec {
    type Err = String;
    /// `mock`, `rtde://HOST`, or `rtde://HOST:RTDE_PORT` (dashboard and script ports then
    /// keep their offsets from 30004: 29999 and 30001 become RTDE_PORT-5 and RTDE_PORT-3).
    ///
    /// ```
    /// use shelfbot::pipeline::DriverSpec;
    /// assert_eq!("mock".parse::<DriverSpec>().unwrap(), DriverSpec::Mock);
    /// let d: DriverSpec = "rtde://127.0.0.1:40004".parse().unwrap();
    /// assert!(matches!(d, DriverSpec::Rtde { rtde_port: 40004, dashboard_port: 39999, .. }));
    /// assert!("tcp://x".parse::<DriverSpec>().is_err());
    /// ```
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "mock" {
            return Ok(DriverSpec::Mock);
        }
        let rest = s
            .strip_prefix("rtde://")
            .ok_or_else(|| format!("unknown driver `{s}`: use `mock` or `rtde://HOST[:PORT]`"))?;
        let (host, port) = match rest.rsplit_once(':') {
            Some((h, p)) => (
                h.to_string(),
                p.parse::<u16>()
                    .map_err(|_| format!("bad port `{p}` in `{s}`"))?,
            ),
            None => (rest.to_string(), 30004),
        };
        if host.is_empty() || port < 6 {
            return Err(format!("bad driver address `{s}`"));
        }
        Ok(DriverSpec::Rtde {
            host,
            rtde_port: port,
            dashboard_port: port - 5,
            script_port: port - 3,
        })
    }
}

/// The outcome of executing a plan.
#[derive(Debug, Clone)]
pub struct Execution {
    /// Every executed action, over all plans.
    pub executed: Vec<ExecutedAction>,
    /// Every failure.
    pub failures: Vec<FailureRecord>,
    /// Every new plan.
    pub replans: Vec<ReplanRecord>,
    /// What the robot saw that the knowledge learnt (ScanRow, recovery).
    pub observations: Vec<String>,
    /// Goal changes after items turned out to be gone.
    pub notes: Vec<String>,
    /// Why execution ended unsuccessfully, if it did.
    pub failure: Option<String>,
    /// Where each item ended (row id, buffer id, or `None`).
    pub final_locations: BTreeMap<String, Option<String>>,
    /// How each item stands at the end.
    pub final_orientation: BTreeMap<String, Orientation>,
    /// The robot's motion, sampled.
    pub trace: Vec<TraceSample>,
    /// Why execution was stopped before its end (`SIGINT`, ...), if it was.
    pub interrupted: Option<String>,
    /// On a resumed run: what the re-observation learnt and the plan made from there.
    pub resumed: Option<(Vec<String>, Vec<String>)>,
}

/// The traffic control a fleet robot's execution drives under, handed to the skills once.
pub type TrafficSlot = RefCell<Option<Box<dyn crate::skills::store::Traffic>>>;

/// What a run adds to its execution: a stop request, a journal, and the state to resume from.
#[derive(Default, Clone, Copy)]
pub struct Session<'a> {
    /// A fleet's traffic control (taken by the skills; `None`: drive at once).
    pub traffic: Option<&'a TrafficSlot>,
    /// Checked before every action and between ticks.
    pub interrupt: Option<&'a Interrupt>,
    /// Where every event and state is written as it happens.
    pub journal: Option<&'a journal::Writer>,
    /// The interrupted run this one carries on.
    pub resume: Option<&'a ResumePoint>,
}

/// The live knowledge, journaled: every change is followed by a [`Checkpoint`] with the
/// skills' state.
struct Journaled<'s, 'j> {
    knowledge: StoreKnowledge<'s>,
    ctx: Rc<RefCell<StoreCtx>>,
    journal: Option<&'j journal::Writer>,
}

impl Journaled<'_, '_> {
    fn checkpoint(&self) {
        let Some(j) = self.journal else { return };
        let fact = |f: &crate::kb::Fact| -> GroundFact { (f.predicate.clone(), f.args.clone()) };
        let kb = &self.knowledge.kb;
        let world = self.ctx.borrow_mut().snapshot();
        j.append(&Entry::Checkpoint(Box::new(Checkpoint {
            actions: j.actions(),
            facts: kb.facts().map(fact).collect(),
            goal: kb.goal().iter().map(fact).collect(),
            notes: self.knowledge.notes.clone(),
            world,
        })));
    }
}

impl KnowledgeStore for Journaled<'_, '_> {
    fn problem(&self) -> crate::planner::ast::Problem {
        self.knowledge.problem()
    }
    fn set_facts(&mut self, facts: &[GroundFact]) -> Result<(), ExecError> {
        let r = self.knowledge.set_facts(facts);
        self.checkpoint();
        r
    }
    fn observe(&mut self, obs: &Observation) -> Result<(), ExecError> {
        self.learn(obs).map(drop)
    }
    fn full_problem(&self) -> crate::planner::ast::Problem {
        self.knowledge.full_problem()
    }
    fn widen(&mut self) -> bool {
        self.knowledge.widen()
    }
}

impl Journaled<'_, '_> {
    /// Applies `obs` and journals what changed (`-(fact)`, `+(fact)`) and the new state;
    /// returns the change.
    fn learn(&mut self, obs: &Observation) -> Result<Vec<String>, ExecError> {
        let before: BTreeSet<crate::kb::Fact> = self.knowledge.kb.facts().cloned().collect();
        let r = self.knowledge.observe(obs);
        let after: BTreeSet<crate::kb::Fact> = self.knowledge.kb.facts().cloned().collect();
        let changes: Vec<String> = before
            .difference(&after)
            .map(|f| format!("-{f}"))
            .chain(after.difference(&before).map(|f| format!("+{f}")))
            .collect();
        if let (Some(j), false) = (self.journal, changes.is_empty()) {
            j.append(&Entry::Learnt {
                changes: changes.clone(),
            });
        }
        self.checkpoint();
        r.map(|()| changes)
    }
}

/// Tick period of the behaviour trees (robot time).
const TICK: Duration = Duration::from_millis(10);

/// The driver-level faults of a scenario's `faults:` (a `missing-item` from the start is no
/// fault: the scenario's world leaves the item out).
pub fn driver_faults(faults: &[FaultSpec]) -> Vec<Fault> {
    faults
        .iter()
        .filter_map(|f| match f {
            FaultSpec::GraspSlip { item, attempt } => Some(Fault::GraspSlip {
                item: item.value.clone(),
                attempt: *attempt,
            }),
            FaultSpec::BlockedCell { cell, from_action } => Some(Fault::BlockedCell {
                cell: (cell.value[0], cell.value[1]),
                from_action: *from_action,
            }),
            FaultSpec::ProtectiveStop { action, after } => Some(Fault::ProtectiveStopInAction {
                action: action.value,
                after: *after,
            }),
            FaultSpec::ConnectionDrop { time, calls } => Some(Fault::DisconnectAt {
                time: *time,
                calls: *calls,
            }),
            FaultSpec::MissingItem { item, from_action } => {
                (*from_action > 0).then(|| Fault::ItemTaken {
                    item: item.value.clone(),
                    action: *from_action,
                })
            }
        })
        .collect()
}

/// The robot of `driver`, with its item world and the scenario's faults, its base at `base`
/// and (on the mock, which is placed there) its arm at `q`.
fn robot_on(
    driver: &DriverSpec,
    faults: &[Fault],
    base: [f64; 3],
    q: Joints,
) -> Result<Box<dyn WorldRobot>, PipelineError> {
    let mount = Isometry3::translation(ARM_MOUNT[0], ARM_MOUNT[1], ARM_MOUNT[2]);
    let tool = Isometry3::translation(0.0, 0.0, TOOL_LENGTH);
    let base = BasePose {
        x: base[0],
        y: base[1],
        theta: base[2],
    };
    match driver {
        DriverSpec::Mock => {
            let mut m = MockRobot::new()
                .with_mount(mount)
                .with_tool(tool)
                .with_faults(faults);
            m.set_base(base);
            m.set_q(q);
            Ok(Box::new(Limited::new(m)))
        }
        DriverSpec::Rtde {
            host,
            rtde_port,
            dashboard_port,
            script_port,
        } => {
            let mut cfg = RtdeConfig::new(host);
            cfg.rtde_port = *rtde_port;
            cfg.dashboard_port = *dashboard_port;
            cfg.script_port = *script_port + 1;
            let mut robot = RtdeRobot::connect(cfg)?;
            robot.set_base(base);
            Ok(Box::new(
                ItemTracker::new(Limited::new(robot), mount, tool).with_faults(faults),
            ))
        }
    }
}

/// Runs `plan` against the live `knowledge` on a fresh robot of the scenario's store,
/// replanning with `planner` after failures.
#[allow(clippy::too_many_arguments)]
pub fn execute(
    scenario: &Scenario,
    domain: &Domain,
    knowledge: StoreKnowledge<'_>,
    plan: &Plan,
    driver: &DriverSpec,
    planner: &PlannerConfig,
    package: &Package,
    detector: &Detector,
    session: Session<'_>,
    on_event: &mut dyn FnMut(&Event),
) -> Result<Execution, PipelineError> {
    let scanner = row_scanner(scenario, package, detector);
    let (ctx, mut skills) = skills_on_robot(scenario, package, driver, scanner, session)?;
    let mut knowledge = Journaled {
        knowledge,
        ctx: ctx.clone(),
        journal: session.journal,
    };
    if let Some(c) = session.resume.and_then(|r| r.checkpoint.as_ref()) {
        knowledge.knowledge.notes = c.notes.clone();
    }
    knowledge.checkpoint();
    let cfg = ExecConfig {
        max_replans: 5,
        max_ticks_per_action: 200_000,
        planner: planner.clone(),
    };
    let (plan, resumed) = match session.resume {
        Some(r) => {
            let (p, learnt) =
                reobserve_and_plan(r, &mut skills, &mut knowledge, domain, plan, planner)?;
            let steps = p.steps.iter().map(|s| s.to_string()).collect();
            (p, Some((learnt, steps)))
        }
        None => (plan.clone(), None),
    };
    let fleet = session.traffic.is_some();
    let mut report = execute_with(domain, &mut knowledge, &plan, &mut skills, &cfg, &mut |e| {
        let done = matches!(e, ExecEvent::Action(_));
        forward_event(session, e, on_event);
        if fleet && done {
            let snap = ctx.try_borrow_mut().ok().and_then(|mut c| c.snapshot());
            if let Some(s) = snap {
                on_event(&Event::Snapshot(Box::new(s)));
            }
        }
    })?;
    shift_report(session, &mut report);
    let notes = knowledge.knowledge.notes;
    let done = outcome(&ctx.borrow(), report, notes, resumed);
    Ok(done)
}

/// Hands an executor event on as a run event (renumbered after a resume) and journals an
/// action's start.
fn forward_event(session: Session<'_>, e: ExecEvent<'_>, on_event: &mut dyn FnMut(&Event)) {
    match e {
        ExecEvent::Action(a) => on_event(&Event::Executed(shifted_action(session, a))),
        ExecEvent::Failure(f) => on_event(&Event::Failure(shifted_failure(session, f))),
        ExecEvent::Replan(r) => on_event(&Event::Replan(shifted_replan(session, r))),
        ExecEvent::Started(step, plan_no) => {
            if let Some(j) = session.journal {
                j.append(&Entry::ActionStart {
                    plan: plan_no + session.resume.map_or(0, |r| r.plan_offset()),
                    action: step.to_string(),
                    args: step.args.clone(),
                });
            }
        }
    }
}

/// ScanRow looks with the perception stage: the store as the robot has left it is rendered
/// and the row's boxes are detected (presence per slot, upright or lying). Only the scanned row
/// is rendered and looked at (the camera sees one row), so a scan costs what the row holds,
/// not what the store holds.
fn row_scanner(scenario: &Scenario, package: &Package, detector: &Detector) -> Scanner {
    let mut seen_from = Scenario {
        path: scenario.path.clone(),
        spec: scenario.spec.clone(),
        world: World::default(),
    };
    seen_from.spec.shelves.clear();
    seen_from.spec.items.clear();
    let detector = detector.clone();
    let detections = package.detections();
    Box::new(move |world: &World, row: &str| {
        let view = world
            .row_view(row)
            .ok_or_else(|| format!("row `{row}` is not in the store"))?;
        let now = Scenario {
            path: seen_from.path.clone(),
            spec: seen_from.spec.clone(),
            world: view,
        };
        // the one perception path on that row alone (the pipeline's encoder and rule; the
        // weights are loaded once per process)
        let opts = super::perceive::PerceiveOptions {
            detector: detector.clone(),
            detections: detections.clone(),
            ..Default::default()
        };
        let r = super::perceive::perceive_row(&now, row, &opts).map_err(|e| e.to_string())?;
        Ok(RowScan {
            seen: r
                .boxes
                .iter()
                .map(|b| (b.slot, b.item.clone(), b.upright))
                .collect(),
        })
    })
}

/// The execution's outcome: the executor's report and the store as the skills left it.
fn outcome(
    c: &StoreCtx,
    report: ExecutionReport,
    notes: Vec<String>,
    resumed: Option<(Vec<String>, Vec<String>)>,
) -> Execution {
    Execution {
        executed: report.actions,
        failures: report.failures,
        replans: report.replans,
        observations: report.observations,
        notes,
        failure: report.reason,
        final_locations: c.final_locations(),
        final_orientation: c
            .world
            .items
            .iter()
            .map(|i| (i.id.clone(), c.orientation(&i.id)))
            .collect(),
        trace: c.trace().to_vec(),
        interrupted: report.interrupted,
        resumed,
    }
}

/// The skills on the robot of `driver`; on a resumed run the robot, the store and the skills
/// are put into the state of the last checkpoint.
fn skills_on_robot(
    scenario: &Scenario,
    package: &Package,
    driver: &DriverSpec,
    scanner: Scanner,
    session: Session<'_>,
) -> Result<(Rc<RefCell<StoreCtx>>, StoreSkills), PipelineError> {
    let snapshot = session
        .resume
        .and_then(|r| r.checkpoint.as_ref())
        .and_then(|c| c.world.as_ref());
    let robot_id = &scenario.spec.robot.id;
    let (base, q) = start_pose(&scenario.world, robot_id, snapshot);
    let robot = robot_on(driver, &driver_faults(&scenario.spec.faults), base, q)?;
    let mut store = StoreCtx::new(scenario.world.clone(), robot_id, robot).with_scanner(scanner);
    if let Some(t) = session.traffic.and_then(|t| t.borrow_mut().take()) {
        store = store.with_traffic(t);
    }
    let ctx = Rc::new(RefCell::new(store));
    if let Some(w) = snapshot {
        ctx.borrow_mut().restore(w);
    }
    let mut skills = StoreSkills::new(ctx.clone(), &package.domain, &package.trees, TICK)?;
    if let Some(i) = session.interrupt {
        skills = skills.with_interrupt(i.clone());
    }
    Ok((ctx, skills))
}

/// Where the robot starts: its base at `{robot}-here` when the world has that location (a
/// fleet's robot that begins a task away from its start, [`crate::world::here_location`]),
/// else at `{robot}-start`, and the arm stowed; or, on a resumed run, where the last
/// checkpoint left them.
fn start_pose(
    world: &World,
    robot_id: &str,
    snapshot: Option<&StoreSnapshot>,
) -> ([f64; 3], Joints) {
    match snapshot {
        Some(w) => (w.base, w.q),
        None => {
            let start = world
                .locations
                .get(&crate::world::here_location(robot_id))
                .or_else(|| world.locations.get(&format!("{robot_id}-start")))
                .map_or([0.0; 3], |l| l.stand);
            (start, STOW)
        }
    }
}

/// Renumbers the records of a resumed part to follow the earlier parts.
fn shift_report(session: Session<'_>, report: &mut ExecutionReport) {
    for a in &mut report.actions {
        *a = shifted_action(session, a);
    }
    for f in &mut report.failures {
        *f = shifted_failure(session, f);
    }
    for r in &mut report.replans {
        *r = shifted_replan(session, r);
    }
}

fn shifted_action(session: Session<'_>, a: &ActionRecord) -> ActionRecord {
    let mut a = a.clone();
    if let Some(r) = session.resume {
        r.shift_action(&mut a);
    }
    a
}

fn shifted_failure(session: Session<'_>, f: &FailureRecord) -> FailureRecord {
    let mut f = f.clone();
    if let Some(r) = session.resume {
        r.shift_failure(&mut f);
    }
    f
}

fn shifted_replan(session: Session<'_>, r: &ReplanRecord) -> ReplanRecord {
    let mut x = r.clone();
    if let Some(p) = session.resume {
        p.shift_replan(&mut x);
    }
    x
}

/// A resumed run's first look: the robot stopped, its gripper and base read, the rows of the
/// uncertain actions scanned; when that changes what the knowledge holds, a new plan from
/// there. Returns the plan and what changed (`+(fact)`, `-(fact)`).
fn reobserve_and_plan(
    r: &ResumePoint,
    skills: &mut StoreSkills,
    knowledge: &mut Journaled<'_, '_>,
    domain: &Domain,
    plan: &Plan,
    planner: &PlannerConfig,
) -> Result<(Plan, Vec<String>), PipelineError> {
    let uncertain: Vec<Vec<String>> = r.uncertain.iter().map(|(_, a)| a.clone()).collect();
    let obs = skills.reobserve(&uncertain);
    let learnt = knowledge.learn(&obs)?;
    let plan = if learnt.is_empty() {
        plan.clone()
    } else {
        tracing::info!(learnt = ?learnt, "resume: re-observation changed the knowledge; planning again");
        let result = crate::skills::exec::replan(domain, knowledge, planner)?;
        match result.outcome {
            crate::planner::PlanOutcome::Found(p) => p,
            crate::planner::PlanOutcome::Unsolvable | crate::planner::PlanOutcome::LimitReached => {
                Plan {
                    steps: Vec::new(),
                    cost: 0.0,
                    unit_cost: true,
                }
            }
        }
    };
    if let Some(j) = knowledge.journal {
        j.append(&Entry::Resumed {
            after_actions: r.executed.len(),
            uncertain: r.info.uncertain.clone(),
            learnt: learnt.clone(),
            steps: plan.steps.iter().map(|s| s.to_string()).collect(),
        });
    }
    Ok((plan, learnt))
}
