//! The execution stage of a run: the plan runs as behaviour trees of the store skills
//! ([`crate::skills::store`]) on the chosen robot, monitored against the live knowledge base
//! and replanned after failures ([`crate::skills::exec`]).

use super::knowledge::StoreKnowledge;
use super::{Event, PipelineError};
use crate::drivers::mock::MockRobot;
use crate::drivers::native::{RtdeConfig, RtdeRobot};
use crate::drivers::BasePose;
use crate::kb::KnowledgeBase;
use crate::perception::Detector;
use crate::planner::ast::Domain;
use crate::planner::{Plan, PlannerConfig};
use crate::scenario::World;
use crate::scenario::{Orientation, Scenario};
use crate::skills::exec::{
    execute_with, ActionRecord, ExecConfig, ExecEvent, FailureRecord, ReplanRecord,
};
use crate::skills::store::geometry::{ARM_MOUNT, TOOL_LENGTH};
use crate::skills::store::{Backend, RowScan, Scanner, StoreCtx, StoreSkills, TraceSample};
use nalgebra::Isometry3;
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::rc::Rc;
use std::time::Duration;

/// One executed plan action (the executor's record).
pub type ExecutedAction = ActionRecord;

/// Which robot the skills drive.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum DriverSpec {
    /// The in-process kinematic mock (deterministic, simulated time; honours `faults:`).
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
}

/// Tick period of the behaviour trees (robot time).
const TICK: Duration = Duration::from_millis(10);

fn backend(scenario: &Scenario, driver: &DriverSpec) -> Result<Backend, PipelineError> {
    match driver {
        DriverSpec::Mock => Ok(Backend::Mock(Box::new(
            MockRobot::new()
                .with_mount(Isometry3::translation(
                    ARM_MOUNT[0],
                    ARM_MOUNT[1],
                    ARM_MOUNT[2],
                ))
                .with_tool(Isometry3::translation(0.0, 0.0, TOOL_LENGTH)),
        ))),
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
            let start = scenario
                .world
                .locations
                .get(&format!("{}-start", scenario.spec.robot.id))
                .map_or([0.0; 3], |l| l.stand);
            robot.set_base(BasePose {
                x: start[0],
                y: start[1],
                theta: start[2],
            });
            Ok(Backend::Remote(Box::new(robot)))
        }
    }
}

/// Runs `plan` against the live knowledge `kb` on a fresh robot of the scenario's store,
/// replanning with `planner` after failures.
#[allow(clippy::too_many_arguments)]
pub fn execute(
    scenario: &Scenario,
    domain: &Domain,
    kb: KnowledgeBase,
    problem_name: &str,
    plan: &Plan,
    driver: &DriverSpec,
    planner: &PlannerConfig,
    detector: &Detector,
    on_event: &mut dyn FnMut(&Event),
) -> Result<Execution, PipelineError> {
    // ScanRow looks with the perception stage: the store as the robot has left it is
    // rendered and the row's boxes are detected (presence per slot, upright or lying).
    let seen_from = scenario.clone();
    let detector = detector.clone();
    let scanner: Scanner = Box::new(move |world: &World, row: &str| {
        let mut now = seen_from.clone();
        now.world = world.clone();
        // the one perception path on that row alone (the pipeline's encoder and rule; the
        // weights are loaded once per process)
        let opts = super::perceive::PerceiveOptions {
            detector: detector.clone(),
            ..Default::default()
        };
        let r = super::perceive::perceive_row(&now, row, &opts).map_err(|e| e.to_string())?;
        Ok(RowScan {
            seen: r
                .boxes
                .iter()
                .map(|b| {
                    (
                        b.slot,
                        b.item.clone(),
                        b.flagged != Some(super::AnomalyKind::Misaligned),
                    )
                })
                .collect(),
        })
    });
    let ctx = Rc::new(RefCell::new(
        StoreCtx::new(scenario, backend(scenario, driver)?).with_scanner(scanner),
    ));
    let mut skills = StoreSkills::new(ctx.clone(), domain, TICK)?;
    let mut knowledge = StoreKnowledge::new(kb, domain, scenario, problem_name);
    let cfg = ExecConfig {
        max_replans: 5,
        max_ticks_per_action: 200_000,
        planner: planner.clone(),
    };
    let report = execute_with(
        domain,
        &mut knowledge,
        plan,
        &mut skills,
        &cfg,
        &mut |e| match e {
            ExecEvent::Action(a) => on_event(&Event::Executed(a.clone())),
            ExecEvent::Failure(f) => on_event(&Event::Failure(f.clone())),
            ExecEvent::Replan(r) => on_event(&Event::Replan(r.clone())),
            ExecEvent::Started(..) => {}
        },
    )?;
    let c = ctx.borrow();
    Ok(Execution {
        executed: report.actions,
        failures: report.failures,
        replans: report.replans,
        observations: report.observations,
        notes: knowledge.notes,
        failure: report.reason,
        final_locations: c.final_locations(),
        final_orientation: c
            .world
            .items
            .iter()
            .map(|i| (i.id.clone(), c.orientation(&i.id)))
            .collect(),
        trace: c.trace().to_vec(),
    })
}
