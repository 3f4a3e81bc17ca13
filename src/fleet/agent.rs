//! `shelfbot agent`: one robot of a fleet. It beats, waits for its tasks, and carries out each
//! with the pipeline's execution path ([`crate::pipeline::run_share`]) on its own driver and
//! journal, asking the coordinator before every drive ([`AgentTraffic`]) and publishing every
//! action with the items it touched. Without the coordinator's heartbeat for half the
//! heartbeat timeout it stops acting (fencing): the run is interrupted and the robot stopped;
//! it then waits (`--rejoin`) for a coordinator to come back, answering its state query
//! ([`AgentState`]: clock, pose, the items it moved) so that a restarted coordinator picks the
//! run up where it was.
//!
//! May depend on: fleet, pipeline (run_share, knowledge, the driver spec), scenario, kb,
//! package, report (the executed-action record), skills (traffic, item snapshots), world.

use super::messages::{
    AgentEvent, AgentState, Heartbeat, Keys, MovedItem, Order, ReserveReply, ReserveRequest,
    TaskMsg, SCHEMA,
};
use super::net::{self, Net, Role};
use super::FleetError;
use crate::kb::Fact;
use crate::pipeline::{DriverSpec, Event, RunOptions};
use crate::scenario::Scenario;
use crate::skills::exec::Interrupt;
use crate::skills::store::{ItemSnapshot, Traffic, TrafficReply};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// What `shelfbot agent` needs.
#[derive(Debug, Clone)]
pub struct AgentOptions {
    /// Robot id (one of the scenario's `robots:`).
    pub id: String,
    /// The coordinator's endpoint.
    pub connect: String,
    /// This robot's driver.
    pub driver: DriverSpec,
    /// Store name in the key expressions.
    pub store: String,
    /// Where the journals go (`DIR/journal-<task>.jsonl`).
    pub out: PathBuf,
    /// Coordinator silence after which the robot stops acting (half of it) and gives up.
    pub heartbeat_timeout: Duration,
    /// How long to wait for the first task (wall time).
    pub wait: Duration,
    /// Coordinator silence after the first task after which the agent exits (it waits,
    /// fenced, for a restarted coordinator until then).
    pub rejoin: Duration,
    /// Test option: after this many actions, drop every message in and out (a network
    /// partition) without exiting.
    pub drop_after_actions: Option<usize>,
}

/// How an agent ended.
#[derive(Debug, Clone, PartialEq)]
pub enum AgentEnd {
    /// The coordinator ended the run.
    Finished {
        /// Whether the fleet succeeded.
        success: bool,
    },
    /// The coordinator refused this robot.
    Rejected(String),
    /// The coordinator went silent: the robot stopped acting.
    Fenced(String),
}

/// What the threads of an agent share.
#[derive(Debug, Clone)]
struct Shared {
    status: Arc<Mutex<Status>>,
    partitioned: Arc<AtomicBool>,
    last_coordinator: Arc<Mutex<Instant>>,
    /// The current task's stop request (a fresh one for every task).
    interrupt: Arc<Mutex<Interrupt>>,
}

#[derive(Debug, Clone, Default)]
struct Status {
    time: f64,
    base: [f64; 3],
    task: u32,
    status: String,
    held: Option<String>,
    moved: BTreeMap<String, MovedItem>,
}

impl Shared {
    fn set(&self, f: impl FnOnce(&mut Status)) {
        let mut s = self.status.lock().unwrap_or_else(|p| p.into_inner());
        f(&mut s);
    }
    fn get(&self) -> Status {
        self.status
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }
    fn silence(&self) -> Duration {
        self.last_coordinator
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .elapsed()
    }
    fn cut(&self) -> bool {
        self.partitioned.load(Ordering::Relaxed)
    }
    fn interrupt(&self) -> Interrupt {
        self.interrupt
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }
    /// A new stop request for the next task (a fenced task's stays raised).
    fn fresh_interrupt(&self) {
        *self.interrupt.lock().unwrap_or_else(|p| p.into_inner()) = Interrupt::default();
    }
    fn state(&self, robot: &str) -> AgentState {
        let s = self.get();
        AgentState {
            v: SCHEMA,
            robot: robot.to_string(),
            time: s.time,
            base: s.base,
            task: s.task,
            status: s.status,
            held: s.held,
            moved: s.moved,
        }
    }
}

/// Runs one agent until the coordinator finishes the run (or it is fenced off).
///
/// ```no_run
/// use shelfbot::fleet::agent::{run, AgentOptions};
/// let end = run(&AgentOptions {
///     id: "bot1".into(),
///     connect: "tcp/127.0.0.1:7447".into(),
///     driver: shelfbot::pipeline::DriverSpec::Mock,
///     store: "store".into(),
///     out: "out/agent-bot1".into(),
///     heartbeat_timeout: std::time::Duration::from_secs(3),
///     wait: std::time::Duration::from_secs(120),
///     rejoin: std::time::Duration::from_secs(60),
///     drop_after_actions: None,
/// }).unwrap();
/// println!("{end:?}");
/// ```
pub fn run(opts: &AgentOptions) -> Result<AgentEnd, FleetError> {
    let net = connect(opts)?;
    let keys = Keys::new(&opts.store);
    let shared = Shared {
        status: Arc::new(Mutex::new(Status {
            status: "idle".into(),
            ..Default::default()
        })),
        partitioned: Arc::new(AtomicBool::new(false)),
        last_coordinator: Arc::new(Mutex::new(Instant::now())),
        interrupt: Arc::default(),
    };
    let z = |e: zenoh::Error| FleetError::Zenoh(e.to_string());
    let tasks = net
        .session
        .declare_subscriber(keys.task(&opts.id))
        .wait()
        .map_err(z)?;
    let beats = net
        .session
        .declare_subscriber(keys.coordinator())
        .wait()
        .map_err(z)?;
    let states = net
        .session
        .declare_queryable(keys.state(&opts.id))
        .wait()
        .map_err(z)?;
    let stop = Arc::new(AtomicBool::new(false));
    listen_coordinator(beats, shared.clone(), stop.clone());
    answer_state(states, opts.id.clone(), shared.clone(), stop.clone());
    beat_thread(&net, &keys, opts, shared.clone(), stop.clone());
    let end = serve(&net, &keys, opts, &shared, &tasks);
    stop.store(true, Ordering::Relaxed);
    end
}

/// Connects to the coordinator, trying again every half second for `--wait` (it may not
/// listen yet); a malformed endpoint is an error at once.
fn connect(opts: &AgentOptions) -> Result<Net, FleetError> {
    net::check_endpoint(&opts.connect)?;
    let started = Instant::now();
    loop {
        match net::open(Role::Client, &opts.connect) {
            Ok(n) => return Ok(n),
            Err(e) if started.elapsed() > opts.wait => return Err(e),
            Err(e) => {
                tracing::debug!(error = %e, "coordinator not there yet");
                std::thread::sleep(Duration::from_millis(500));
            }
        }
    }
}

/// Notes every coordinator heartbeat (unless partitioned).
fn listen_coordinator(
    beats: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    shared: Shared,
    stop: Arc<AtomicBool>,
) {
    std::thread::spawn(move || {
        while !stop.load(Ordering::Relaxed) {
            if let Ok(Some(_)) = beats.recv_timeout(Duration::from_millis(100))
                && !shared.cut()
            {
                *shared
                    .last_coordinator
                    .lock()
                    .unwrap_or_else(|p| p.into_inner()) = Instant::now();
            }
        }
    });
}

/// Answers a coordinator's state query (unless partitioned).
fn answer_state(
    states: zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>,
    robot: String,
    shared: Shared,
    stop: Arc<AtomicBool>,
) {
    std::thread::spawn(move || {
        while !stop.load(Ordering::Relaxed) {
            let Ok(Some(q)) = states.recv_timeout(Duration::from_millis(100)) else {
                continue;
            };
            if shared.cut() {
                continue;
            }
            let body = super::messages::encode(&shared.state(&robot));
            if let Err(e) = q.reply(q.key_expr().clone(), body).wait() {
                tracing::warn!(error = %e, "state reply failed");
            }
        }
    });
}

/// Beats every tenth of the timeout; fences the robot off when the coordinator is silent.
fn beat_thread(net: &Net, keys: &Keys, opts: &AgentOptions, shared: Shared, stop: Arc<AtomicBool>) {
    let (net, key, robot) = (net.clone(), keys.heartbeat(&opts.id), opts.id.clone());
    let timeout = opts.heartbeat_timeout;
    let period = (timeout / 10).clamp(Duration::from_millis(50), Duration::from_millis(500));
    std::thread::spawn(move || {
        let mut seq = 0;
        while !stop.load(Ordering::Relaxed) {
            let s = shared.get();
            if s.status == "busy" && shared.silence() > timeout / 2 {
                shared.interrupt().raise(&format!(
                    "fenced: no coordinator heartbeat for {:.1} s",
                    shared.silence().as_secs_f64()
                ));
            }
            if !shared.cut() {
                seq += 1;
                net.put(
                    &key,
                    &Heartbeat {
                        v: SCHEMA,
                        robot: robot.clone(),
                        seq,
                        time: s.time,
                        base: s.base,
                        task: s.task,
                        status: s.status,
                    },
                );
            }
            std::thread::sleep(period);
        }
    });
}

/// Waits for orders and carries out the tasks.
fn serve(
    net: &Net,
    keys: &Keys,
    opts: &AgentOptions,
    shared: &Shared,
    tasks: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
) -> Result<AgentEnd, FleetError> {
    let mut last_task = 0;
    let started = Instant::now();
    loop {
        let got = tasks
            .recv_timeout(Duration::from_millis(100))
            .ok()
            .flatten();
        if let Some(sample) = got.filter(|_| !shared.cut()) {
            let key = sample.key_expr().to_string();
            match net.read::<Order>(&key, &sample.payload().to_bytes()) {
                Some(Order::Task(t)) if t.task > last_task => {
                    last_task = t.task;
                    shared.fresh_interrupt();
                    shared.set(|s| {
                        s.task = t.task;
                        s.status = "busy".into();
                        s.time = s.time.max(t.start_time);
                    });
                    let done = run_task(net, keys, opts, shared, &t);
                    let done = done.unwrap_or_else(|e| failed_task(opts, &t, e.to_string()));
                    if !shared.cut() {
                        net.put(&keys.event(&opts.id), &done);
                    }
                    shared.set(|s| s.status = "idle".into());
                }
                Some(Order::Finish { success, .. }) => return Ok(AgentEnd::Finished { success }),
                Some(Order::Reject { reason, .. }) => return Ok(AgentEnd::Rejected(reason)),
                _ => {}
            }
        }
        // before the first task: --wait; after: --rejoin (a coordinator may restart)
        let waited = if last_task == 0 && shared.get().task == 0 {
            opts.wait
        } else {
            opts.rejoin
        };
        if shared.silence() > waited && started.elapsed() > waited {
            let why = format!(
                "no coordinator heartbeat for {:.1} s{}",
                shared.silence().as_secs_f64(),
                if shared.cut() {
                    " (partitioned by --drop-after-actions)"
                } else {
                    ""
                }
            );
            return Ok(AgentEnd::Fenced(why));
        }
    }
}

fn failed_task(opts: &AgentOptions, t: &TaskMsg, reason: String) -> AgentEvent {
    tracing::error!(robot = %opts.id, task = t.task, %reason, "task failed");
    AgentEvent::Done {
        v: SCHEMA,
        robot: opts.id.clone(),
        task: t.task,
        ok: false,
        reason: Some(reason),
        time: t.start_time,
        track: vec![],
        actions: 0,
    }
}

/// The scenario of `t` as this robot sees it (the store as it is now, the robot `here` when it
/// is not at its start) and its knowledge base: the store, the facts perception found false
/// retracted, the share's goals and, when there are any or it stands away from its start, the
/// robot back where it started.
fn task_knowledge(
    id: &str,
    t: &TaskMsg,
    here: Option<[f64; 3]>,
) -> Result<(Scenario, crate::package::Package, crate::kb::KnowledgeBase), FleetError> {
    let scenario = Scenario::from_str(&t.scenario_yaml, Path::new(&t.scenario_path))?;
    let placements: BTreeMap<String, _> = t
        .items
        .iter()
        .map(|(i, s)| (i.clone(), (s.bottom, s.orientation)))
        .collect();
    let mut world = scenario.world.with_placements(&placements);
    // a robot away from its start (a failed share, a coordinator restart) starts from where
    // it stands, a location of its own, and still ends the task back at its start
    let away = match (here, world.locations.get(&format!("{id}-start"))) {
        (Some(b), Some(home)) => (b[0] - home.stand[0]).hypot(b[1] - home.stand[1]) > 0.05,
        _ => false,
    };
    if let (true, Some(b), Some(home)) = (away, here, world.locations.get(&format!("{id}-start"))) {
        let mut at = home.clone();
        at.id = crate::world::here_location(id);
        at.stand = b;
        world.locations.insert(at.id.clone(), at);
    }
    let sc = scenario.for_robot(id, world).ok_or_else(|| {
        FleetError::Usage(format!("robot `{id}` is not in the scenario's robots"))
    })?;
    let package = crate::pipeline::scenario_package(&sc)?;
    let domain = &package.domain;
    let mut kb = crate::pipeline::knowledge::store_kb(domain, &sc)?;
    crate::pipeline::knowledge::set_item_locations(&mut kb, domain, &sc)?;
    for (p, args) in &t.retract {
        kb.remove_fact(&Fact::new(p, args));
    }
    for (p, args) in &t.goal {
        kb.add_goal(Fact::new(p, args), true)?;
    }
    if !t.goal.is_empty() || away {
        kb.add_goal(
            Fact::new("robot-at", [id.to_string(), format!("{id}-start")]),
            true,
        )?;
    }
    Ok((sc, package, kb))
}

/// Carries out one task; returns its `Done` event.
fn run_task(
    net: &Net,
    keys: &Keys,
    opts: &AgentOptions,
    shared: &Shared,
    t: &TaskMsg,
) -> Result<AgentEvent, FleetError> {
    // the pose of its last action ([0, 0, 0]: none yet, it stands at its start)
    let here = Some(shared.get().base).filter(|b| *b != [0.0; 3]);
    let (sc, package, kb) = task_knowledge(&opts.id, t, here)?;
    let offset = t.start_time;
    if kb.goal().is_empty() {
        return Ok(done(opts, t, true, None, offset, vec![], 0));
    }
    std::fs::create_dir_all(&opts.out).map_err(|source| FleetError::Io {
        path: opts.out.display().to_string(),
        source,
    })?;
    let options = RunOptions {
        driver: opts.driver.clone(),
        journal: Some(opts.out.join(format!("journal-{}.jsonl", t.task))),
        interrupt: shared.interrupt(),
        ..RunOptions::default()
    };
    let traffic = AgentTraffic {
        net: net.clone(),
        key: keys.reserve(&opts.id),
        event_key: keys.event(&opts.id),
        robot: opts.id.clone(),
        offset,
        rows: sc.world.rows.iter().map(|r| r.id.clone()).collect(),
        shared: shared.clone(),
        timeout: opts.heartbeat_timeout,
        last_avoid: None,
    };
    let slot: crate::pipeline::TrafficSlot = std::cell::RefCell::new(Some(Box::new(traffic)));
    let mut reporter = Reporter {
        net,
        keys,
        opts,
        shared,
        t,
        last: None,
        actions: 0,
    };
    let outcome =
        crate::pipeline::run_share(&sc, &package, kb, &options, &slot, &mut |e| reporter.on(e))?;
    let actions = reporter.actions;
    let (track, end) = match &outcome.execution {
        Some(x) => (
            x.trace
                .iter()
                .map(|s| [s.t + offset, s.base[0], s.base[1]])
                .collect::<Vec<_>>(),
            x.trace.last().map_or(offset, |s| s.t + offset),
        ),
        None => (vec![], offset),
    };
    let end = end.max(shared.get().time);
    let ok = outcome.reason.is_none();
    Ok(done(opts, t, ok, outcome.reason, end, track, actions))
}

fn done(
    opts: &AgentOptions,
    t: &TaskMsg,
    ok: bool,
    reason: Option<String>,
    time: f64,
    track: Vec<[f64; 3]>,
    actions: usize,
) -> AgentEvent {
    AgentEvent::Done {
        v: SCHEMA,
        robot: opts.id.clone(),
        task: t.task,
        ok,
        reason,
        time,
        track,
        actions,
    }
}

/// Publishes each action with the items it touched (and cuts the traffic after
/// `--drop-after-actions`).
struct Reporter<'a> {
    net: &'a Net,
    keys: &'a Keys,
    opts: &'a AgentOptions,
    shared: &'a Shared,
    t: &'a TaskMsg,
    last: Option<crate::report::ExecutedAction>,
    actions: usize,
}

impl Reporter<'_> {
    fn on(&mut self, e: &Event) {
        match e {
            Event::Executed(a) => self.last = Some(a.clone()),
            Event::Snapshot(s) => {
                let Some(a) = self.last.take() else { return };
                self.actions += 1;
                let time = self.t.start_time + s.time;
                self.shared.set(|st| {
                    st.time = st.time.max(time);
                    st.base = s.base;
                });
                let named: Vec<&str> = a
                    .action
                    .trim_matches(|c| c == '(' || c == ')')
                    .split_whitespace()
                    .collect();
                let items: BTreeMap<String, ItemSnapshot> = s
                    .items
                    .iter()
                    .filter(|(i, _)| named.contains(&i.as_str()))
                    .map(|(i, v)| (i.clone(), v.clone()))
                    .collect();
                self.shared.set(|st| {
                    st.held = s.held.clone();
                    for (i, snap) in &items {
                        if snap.bottom.is_some() && s.held.as_deref() != Some(i.as_str()) {
                            st.moved.insert(
                                i.clone(),
                                MovedItem {
                                    time,
                                    at: snap.clone(),
                                },
                            );
                        }
                    }
                });
                let event = AgentEvent::Executed {
                    v: SCHEMA,
                    robot: self.opts.id.clone(),
                    task: self.t.task,
                    action: a.action.clone(),
                    ok: a.status == "success",
                    time,
                    duration_s: a.duration_s,
                    items,
                    held: s.held.clone(),
                    base: s.base,
                };
                if !self.shared.cut() {
                    self.net.put(&self.keys.event(&self.opts.id), &event);
                }
                if self.opts.drop_after_actions == Some(self.actions) {
                    tracing::warn!(robot = %self.opts.id, "partition: dropping all traffic");
                    self.shared.partitioned.store(true, Ordering::Relaxed);
                }
            }
            _ => {}
        }
    }
}

/// Longest a drive waits (wall time) for cells other robots hold before it gives up.
const DEADLOCK: Duration = Duration::from_secs(30);

/// The agent's side of the reservations: every drive asked of the coordinator, in robot time
/// (the robot's clock restarts with each task; `offset` is where it stood).
struct AgentTraffic {
    net: Net,
    key: String,
    event_key: String,
    robot: String,
    offset: f64,
    rows: Vec<String>,
    shared: Shared,
    timeout: Duration,
    last_avoid: Option<(Vec<(usize, usize)>, Instant)>,
}

impl Traffic for AgentTraffic {
    fn passed(&mut self, now: f64, cells: &[(usize, usize)]) {
        self.send_passed(now, cells);
    }

    fn request(&mut self, now: f64, cells: &[(usize, usize)], goal: &str) -> TrafficReply {
        let req = ReserveRequest {
            v: SCHEMA,
            robot: self.robot.clone(),
            time: self.offset + now,
            cells: cells.to_vec(),
            goal: goal.to_string(),
            row: self
                .rows
                .iter()
                .any(|r| r == goal)
                .then(|| goal.to_string()),
        };
        self.shared.set(|s| s.time = s.time.max(req.time));
        loop {
            if self.shared.cut() {
                return TrafficReply::Stop("partitioned: no traffic in or out".into());
            }
            if let Some(why) = self.shared.interrupt().reason() {
                return TrafficReply::Stop(why);
            }
            let reply: Option<ReserveReply> = self.net.ask(&self.key, &req, Duration::from_secs(2));
            match reply {
                Some(ReserveReply::Go { at, items, .. }) => {
                    self.last_avoid = None;
                    let at = (at - self.offset).max(now);
                    return TrafficReply::Go { at, items };
                }
                Some(ReserveReply::Avoid { cells, .. }) => return self.avoid(cells),
                Some(ReserveReply::StepAside { clear, held, .. }) => {
                    self.last_avoid = None;
                    return TrafficReply::StepAside { clear, held };
                }
                Some(ReserveReply::Wait { .. }) => std::thread::sleep(Duration::from_millis(5)),
                Some(ReserveReply::Stop { reason, .. }) => return TrafficReply::Stop(reason),
                None if self.shared.silence() > self.timeout / 2 => {
                    return TrafficReply::Stop("no answer from the coordinator".into())
                }
                None => std::thread::sleep(Duration::from_millis(50)),
            }
        }
    }
}

impl AgentTraffic {
    fn send_passed(&mut self, now: f64, cells: &[(usize, usize)]) {
        if self.shared.cut() {
            return;
        }
        let e = AgentEvent::Passed {
            v: SCHEMA,
            robot: self.robot.clone(),
            time: self.offset + now,
            cells: cells.to_vec(),
        };
        self.net.put(&self.event_key, &e);
    }

    /// Plans around `cells`; asked again for the same cells, waits a little first, and gives
    /// up after [`DEADLOCK`].
    fn avoid(&mut self, cells: Vec<(usize, usize)>) -> TrafficReply {
        match &self.last_avoid {
            Some((c, since)) if *c == cells => {
                if since.elapsed() > DEADLOCK {
                    self.last_avoid = None;
                    return TrafficReply::Stop(format!(
                        "waited {} s for cells {cells:?} held by other robots",
                        DEADLOCK.as_secs()
                    ));
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            _ => self.last_avoid = Some((cells.clone(), Instant::now())),
        }
        TrafficReply::Avoid(cells)
    }
}
