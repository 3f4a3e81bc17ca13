//! `shelfbot fleet`: the coordinator. Perception and the knowledge base through the pipeline,
//! the goal split ([`super::split`]), then a loop over what the agents send: heartbeats,
//! events (actions, item moves, ends of tasks) and drive reservations ([`super::reserve`]);
//! a robot silent for longer than the heartbeat timeout is dropped and its unfinished goals
//! are auctioned among the others. Ends with [`FleetReport`] in `DIR/report.json`.
//!
//! May depend on: fleet, pipeline (perception, knowledge), scenario, kb, skills (item
//! snapshots), world, report, signals.

use super::messages::{
    AgentEvent, AgentState, CoordinatorBeat, FactMsg, Heartbeat, ItemsMsg, Keys, Order,
    ReserveReply, ReserveRequest, TaskMsg, SCHEMA,
};
use super::net::{self, Net, Role};
use super::report::{self, FleetFailure, FleetReport, MessageStats, Reassignment, RobotTimeline};
use super::reserve::{Cell, Grant, Reservations, Resource};
use super::split::{self, Bundle, GoalFact, Method};
use super::FleetError;
use crate::kb::Fact;
use crate::scenario::Scenario;
use crate::skills::store::ItemSnapshot;
use crate::world::Orientation;
use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// What `shelfbot fleet` needs.
#[derive(Debug, Clone)]
pub struct CoordinatorOptions {
    /// The scenario file.
    pub scenario: PathBuf,
    /// Zenoh endpoint to listen on (`tcp/127.0.0.1:7447`).
    pub listen: String,
    /// Where `report.json` goes.
    pub out: PathBuf,
    /// Silence after which an agent counts as dead (wall time).
    pub heartbeat_timeout: Duration,
    /// How long to wait for every agent to show up (wall time).
    pub start_timeout: Duration,
    /// How the goals are split.
    pub method: Method,
    /// Store name in the key expressions.
    pub store: String,
}

/// What the coordinator knows of one robot.
#[derive(Debug, Default)]
struct Robot {
    id: String,
    last_beat: Option<Instant>,
    time: f64,
    base: [f64; 3],
    dead: bool,
    /// Last task sent, and whether it is acknowledged and ended.
    task: u32,
    acked: bool,
    done: bool,
    sent_at: Option<Instant>,
    order: Option<TaskMsg>,
    goal: Vec<GoalFact>,
    queue: VecDeque<(Vec<GoalFact>, String)>,
    pending_since: Option<Instant>,
    /// Its last drive request was refused for cells or a row another robot holds.
    blocked: bool,
    /// The cells its last refused drive request wanted (empty once a drive is granted).
    wanted: Vec<Cell>,
    /// It must step aside off these cells at its next request (a deadlock), and how often
    /// it has been told so.
    yield_for: Option<Vec<Cell>>,
    yields: u32,
    timeline: RobotTimeline,
    track: Vec<[f64; 3]>,
    held: Option<String>,
}

/// The coordinator's state over a run.
struct Coordinator {
    scenario: Scenario,
    yaml: String,
    keys: Keys,
    net: Net,
    opts: CoordinatorOptions,
    robots: BTreeMap<String, Robot>,
    table: Reservations,
    items: BTreeMap<String, ItemSnapshot>,
    /// Where each item last rested (an item held by a robot that dies goes back there).
    rest: BTreeMap<String, ItemSnapshot>,
    moved_by: BTreeMap<String, String>,
    retract: Vec<Fact>,
    failures: Vec<FleetFailure>,
    reassignments: Vec<Reassignment>,
    started: Instant,
}

/// Runs the coordinator to the end of the run; the report is also written to
/// `DIR/report.json`.
///
/// ```no_run
/// use shelfbot::fleet::coordinator::{run, CoordinatorOptions};
/// use shelfbot::fleet::split::Method;
/// let r = run(&CoordinatorOptions {
///     scenario: "scenarios/fleet_three_robots.yaml".into(),
///     listen: "tcp/127.0.0.1:7447".into(),
///     out: "out/fleet".into(),
///     heartbeat_timeout: std::time::Duration::from_secs(3),
///     start_timeout: std::time::Duration::from_secs(60),
///     method: Method::Auction,
///     store: "store".into(),
/// }).unwrap();
/// println!("makespan {} s", r.makespan_s);
/// ```
pub fn run(opts: &CoordinatorOptions) -> Result<FleetReport, FleetError> {
    let scenario = Scenario::load(&opts.scenario)?;
    let yaml = std::fs::read_to_string(&opts.scenario).map_err(|source| FleetError::Io {
        path: opts.scenario.display().to_string(),
        source,
    })?;
    // listen first: agents can connect while perception runs
    let net = net::open(Role::Router, &opts.listen)?;
    let prepared = prepare(&scenario, opts.method)?;
    // agents that worked under an earlier coordinator of this store say where the run is
    let ids: Vec<String> = scenario
        .spec
        .all_robots()
        .iter()
        .map(|r| r.id.clone())
        .collect();
    let states = agent_states(&net, &Keys::new(&opts.store), &ids);
    let mut c = Coordinator::new(scenario, yaml, net, opts, prepared.retract);
    let (shares, split) = if states.iter().any(|s| s.task > 0) {
        c.adopt(&states);
        let all: Vec<GoalFact> = prepared.shares.values().flatten().cloned().collect();
        c.split_left(&all)
    } else {
        (prepared.shares, prepared.split)
    };
    let report = c.run_loop(shares, split, prepared.corrections)?;
    write_report(&opts.out, &report)?;
    Ok(report)
}

/// The goals as split before the run starts.
struct Prepared {
    shares: BTreeMap<String, Vec<GoalFact>>,
    split: report::SplitRecord,
    corrections: Vec<crate::report::Correction>,
    retract: Vec<Fact>,
}

/// Perception, the knowledge base and the split of its goals.
fn prepare(scenario: &Scenario, method: Method) -> Result<Prepared, FleetError> {
    let package = crate::pipeline::scenario_package(scenario)?;
    let options = crate::pipeline::RunOptions::default();
    let perception = crate::pipeline::perception_stage(scenario, &package, &options, &mut |_| {});
    let (kb, corrections, _) = crate::pipeline::knowledge_stage(scenario, &package, &perception)?;
    let before = crate::pipeline::knowledge::store_kb(&package.domain, scenario)?;
    let retract: Vec<Fact> = before.facts().filter(|f| !kb.holds(f)).cloned().collect();
    let goal: Vec<GoalFact> = kb
        .goal()
        .iter()
        .map(|f| (f.predicate.clone(), f.args.clone()))
        .collect();
    let location: BTreeMap<String, String> = kb
        .facts_of("item-at")
        .map(|f| (f.args[0].clone(), f.args[1].clone()))
        .collect();
    let free: BTreeMap<String, usize> = kb
        .facts_of("free")
        .filter_map(|f| {
            Some((
                f.args[0].clone(),
                f.args[1].trim_start_matches('n').parse().ok()?,
            ))
        })
        .collect();
    let bundles = split::bundles(&goal, &location, &free, &scenario.world.buffer_id);
    let robots: Vec<(String, String)> = scenario
        .spec
        .all_robots()
        .iter()
        .map(|r| (r.id.clone(), format!("{}-start", r.id)))
        .collect();
    let a = split::split(&scenario.world, &robots, &bundles, method);
    let shares: BTreeMap<String, Vec<GoalFact>> = a
        .shares
        .iter()
        .map(|(r, idx)| {
            (
                r.clone(),
                idx.iter().flat_map(|&i| bundles[i].goal.clone()).collect(),
            )
        })
        .collect();
    let split = report::SplitRecord {
        method: match method {
            Method::Auction => "auction".into(),
            Method::RoundRobin => "round-robin".into(),
        },
        estimate_s: a.estimate_s,
        shares: shares
            .iter()
            .map(|(r, g)| (r.clone(), g.iter().map(fact_text).collect()))
            .collect(),
    };
    Ok(Prepared {
        shares,
        split,
        corrections,
        retract,
    })
}

/// How long one query for the agents' states waits for answers.
const STATE_WAIT: Duration = Duration::from_millis(1000);
/// How long a coordinator that finds a run under way waits for every robot's agent to
/// answer (agents reconnect to a restarted router one by one).
const RECOVERY_WAIT: Duration = Duration::from_secs(15);

/// The states of the agents connected now. When one of them has worked under an earlier
/// coordinator (a restart), asks again until every robot in `ids` has answered or
/// [`RECOVERY_WAIT`] has passed; a fresh run costs one query.
fn agent_states(net: &Net, keys: &Keys, ids: &[String]) -> Vec<AgentState> {
    let key = keys.every_robot("state");
    let started = Instant::now();
    let mut out: Vec<AgentState> = Vec::new();
    loop {
        if let Ok(replies) = net.session.get(&key).timeout(STATE_WAIT).wait() {
            while let Ok(reply) = replies.recv() {
                let Ok(sample) = reply.result() else { continue };
                if let Some(st) = net.read::<AgentState>(&key, &sample.payload().to_bytes())
                    && ids.contains(&st.robot)
                    && !out.iter().any(|o| o.robot == st.robot)
                {
                    out.push(st);
                }
            }
        }
        let restart = out.iter().any(|s| s.task > 0);
        if !restart || out.len() == ids.len() || started.elapsed() > RECOVERY_WAIT {
            return out;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn fact_text(g: &GoalFact) -> String {
    format!("({} {})", g.0, g.1.join(" "))
}

fn write_report(out: &std::path::Path, report: &FleetReport) -> Result<(), FleetError> {
    let io = |source| FleetError::Io {
        path: out.display().to_string(),
        source,
    };
    std::fs::create_dir_all(out).map_err(io)?;
    let text = serde_json::to_string_pretty(report).unwrap_or_default();
    std::fs::write(out.join("report.json"), text).map_err(io)
}

/// Bundles of `goal` for the robots in `robots` (for reassignment), and the estimated
/// makespan of the split (robot seconds).
fn resplit(
    c: &Coordinator,
    goal: &[GoalFact],
    robots: &[String],
) -> (BTreeMap<String, Vec<GoalFact>>, f64) {
    let location: BTreeMap<String, String> = c
        .items
        .iter()
        .filter_map(|(i, s)| Some((i.clone(), c.scenario.world.locate(s.bottom?)?)))
        .collect();
    let bundles: Vec<Bundle> = split::bundles(
        goal,
        &location,
        &BTreeMap::new(),
        &c.scenario.world.buffer_id,
    );
    let list: Vec<(String, String)> = robots
        .iter()
        .map(|r| (r.clone(), format!("{r}-start")))
        .collect();
    let a = split::split(&c.scenario.world, &list, &bundles, c.opts.method);
    let shares = a
        .shares
        .into_iter()
        .map(|(r, idx)| {
            (
                r,
                idx.iter().flat_map(|&i| bundles[i].goal.clone()).collect(),
            )
        })
        .collect();
    (shares, a.estimate_s)
}

impl Coordinator {
    fn new(
        scenario: Scenario,
        yaml: String,
        net: Net,
        opts: &CoordinatorOptions,
        retract: Vec<Fact>,
    ) -> Self {
        let items: BTreeMap<String, ItemSnapshot> = scenario
            .world
            .items
            .iter()
            .map(|i| {
                let bottom = i.present.then_some(i.position);
                (
                    i.id.clone(),
                    ItemSnapshot {
                        bottom,
                        orientation: i.orientation,
                    },
                )
            })
            .collect();
        let mut table = Reservations::default();
        let mut robots = BTreeMap::new();
        for r in scenario.spec.all_robots() {
            let res = scenario.world.resolution;
            let cell = ((r.start[0] / res) as usize, (r.start[1] / res) as usize);
            table.place(&r.id, cell, 0.0);
            let mut robot = Robot {
                id: r.id.clone(),
                base: [r.start[0], r.start[1], 0.0],
                ..Default::default()
            };
            robot.timeline.id = r.id.clone();
            robots.insert(r.id.clone(), robot);
        }
        Coordinator {
            keys: Keys::new(&opts.store),
            rest: items.clone(),
            items,
            scenario,
            yaml,
            net,
            opts: opts.clone(),
            robots,
            table,
            moved_by: BTreeMap::new(),
            retract,
            failures: Vec::new(),
            reassignments: Vec::new(),
            started: Instant::now(),
        }
    }
}

/// A subscriber with its default FIFO channel.
type Sub = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// How often the coordinator beats and resends unacknowledged orders.
const BEAT: Duration = Duration::from_millis(200);
const RESEND: Duration = Duration::from_millis(1000);
/// Longest a drive waits (wall time) for a busy robot whose clock is behind (the robots then
/// advance in robot time together; a robot that stalls is dropped by its heartbeat long
/// before).
const LOCKSTEP_CAP: Duration = Duration::from_secs(30);
/// Most times a goal is handed to another robot.
const MAX_TRIES: usize = 3;

impl Coordinator {
    fn run_loop(
        &mut self,
        shares: BTreeMap<String, Vec<GoalFact>>,
        split: report::SplitRecord,
        corrections: Vec<crate::report::Correction>,
    ) -> Result<FleetReport, FleetError> {
        let z = |e: zenoh::Error| FleetError::Zenoh(e.to_string());
        let s = self.net.session.clone();
        let beats = s
            .declare_subscriber(self.keys.every_robot("heartbeat"))
            .wait()
            .map_err(z)?;
        let events = s
            .declare_subscriber(self.keys.every_robot("event"))
            .wait()
            .map_err(z)?;
        let reserve = s
            .declare_queryable(self.keys.every_reserve())
            .wait()
            .map_err(z)?;
        let stop = self.beat_thread();
        for (r, g) in shares {
            if let Some(robot) = self.robots.get_mut(&r) {
                robot.queue.push_back((g, String::new()));
            }
        }
        let mut tries: BTreeMap<String, usize> = BTreeMap::new();
        loop {
            let mut queries: Vec<_> = reserve
                .recv_timeout(Duration::from_millis(5))
                .ok()
                .flatten()
                .into_iter()
                .collect();
            queries.extend(reserve.try_iter());
            for smp in beats.try_iter() {
                let key = smp.key_expr().to_string();
                if let Some(b) = self.net.read::<Heartbeat>(&key, &smp.payload().to_bytes()) {
                    self.on_beat(b);
                }
            }
            self.drain_events(&events, &mut tries);
            for q in queries {
                // an agent's last action arrives before its next drive: take it in first
                self.drain_events(&events, &mut tries);
                self.on_query(&q);
            }
            self.check_timeouts();
            self.dispatch();
            if self.finished() {
                break;
            }
        }
        stop.store(true, Ordering::Relaxed);
        let report = self.report(split, corrections);
        self.finish_orders(report.success);
        Ok(report)
    }

    fn drain_events(&mut self, events: &Sub, tries: &mut BTreeMap<String, usize>) {
        for smp in events.try_iter() {
            let key = smp.key_expr().to_string();
            if let Some(e) = self.net.read::<AgentEvent>(&key, &smp.payload().to_bytes()) {
                self.on_event(e, tries);
            }
        }
    }

    /// Beats every [`BEAT`] until the returned flag is set.
    fn beat_thread(&self) -> std::sync::Arc<std::sync::atomic::AtomicBool> {
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (net, key, flag) = (self.net.clone(), self.keys.coordinator(), stop.clone());
        std::thread::spawn(move || {
            let mut seq = 0;
            while !flag.load(Ordering::Relaxed) {
                seq += 1;
                net.put(&key, &CoordinatorBeat { v: SCHEMA, seq });
                std::thread::sleep(BEAT);
            }
        });
        stop
    }

    fn on_beat(&mut self, b: Heartbeat) {
        let Some(r) = self.robots.get_mut(&b.robot) else {
            let reason = format!(
                "robot `{}` is not in the scenario's robots ({})",
                b.robot,
                self.robots.keys().cloned().collect::<Vec<_>>().join(", ")
            );
            self.net.put(
                &self.keys.task(&b.robot),
                &Order::Reject { v: SCHEMA, reason },
            );
            return;
        };
        if r.dead {
            let reason = format!(
                "robot `{}` was dropped from the run (heartbeat timeout)",
                r.id
            );
            self.net.put(
                &self.keys.task(&b.robot),
                &Order::Reject { v: SCHEMA, reason },
            );
            return;
        }
        if r.last_beat.is_none() {
            tracing::info!(robot = %b.robot, "agent joined");
        }
        if b.task > r.task && r.order.is_none() {
            // it worked under an earlier coordinator (this one restarted)
            let id = b.robot.clone();
            self.adopt_late(&id);
        }
        let Some(r) = self.robots.get_mut(&b.robot) else {
            return;
        };
        r.last_beat = Some(Instant::now());
        r.time = r.time.max(b.time);
        r.base = b.base;
        if b.task >= r.task && r.task > 0 {
            r.acked = true;
        }
    }

    fn on_event(&mut self, e: AgentEvent, tries: &mut BTreeMap<String, usize>) {
        match e {
            AgentEvent::Executed {
                robot,
                task,
                action,
                ok,
                time,
                duration_s,
                items,
                held,
                base,
                ..
            } => {
                let Some(r) = self.robots.get_mut(&robot).filter(|r| !r.dead) else {
                    return;
                };
                r.time = r.time.max(time);
                r.base = base;
                r.held = held.clone();
                if action.starts_with("(move ") {
                    let res = self.scenario.world.resolution;
                    let cell = ((base[0] / res) as usize, (base[1] / res) as usize);
                    self.table.arrived(&robot, time, cell);
                }
                r.timeline.actions.push(report::TimedAction {
                    task,
                    action,
                    ok,
                    t_start: time - duration_s,
                    t_end: time,
                });
                let mut moved = BTreeMap::new();
                for (i, s) in items {
                    // the held item counts where it last rested until it is put down
                    if s.bottom.is_some() && held.as_deref() != Some(i.as_str()) {
                        self.rest.insert(i.clone(), s.clone());
                        self.items.insert(i.clone(), s.clone());
                        self.moved_by.insert(i.clone(), robot.clone());
                        moved.insert(i, s);
                    }
                }
                if !moved.is_empty() {
                    self.net.put(
                        &self.keys.items(),
                        &ItemsMsg {
                            v: SCHEMA,
                            items: moved,
                        },
                    );
                }
            }
            AgentEvent::Passed {
                robot, time, cells, ..
            } => {
                if self.robots.get(&robot).is_some_and(|r| !r.dead) {
                    self.table.passed(&robot, time, &cells);
                }
            }
            AgentEvent::Done {
                robot,
                task,
                ok,
                reason,
                time,
                track,
                ..
            } => {
                self.on_done(&robot, task, ok, reason, time, track, tries);
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn on_done(
        &mut self,
        robot: &str,
        task: u32,
        ok: bool,
        reason: Option<String>,
        time: f64,
        track: Vec<[f64; 3]>,
        tries: &mut BTreeMap<String, usize>,
    ) {
        let Some(r) = self
            .robots
            .get_mut(robot)
            .filter(|r| !r.dead && r.task == task)
        else {
            return;
        };
        if r.done {
            return;
        }
        r.done = true;
        r.acked = true;
        r.time = r.time.max(time);
        r.track.extend(track);
        let goal = r.goal.clone();
        let had_goals = !goal.is_empty();
        if ok {
            return;
        }
        self.failures.push(FleetFailure {
            robot: robot.to_string(),
            kind: "share-failed".into(),
            time,
            detail: reason.unwrap_or_default(),
        });
        let left: Vec<GoalFact> = goal
            .into_iter()
            .filter(|g| !self.satisfied(g))
            .filter(|g| {
                let n = tries.entry(fact_text(g)).or_default();
                *n += 1;
                *n <= MAX_TRIES
            })
            .collect();
        self.reassign(robot, &left, true);
        // a robot whose share failed stands where it stopped: an empty task sends it home
        // (the agent adds "back at my start"), out of the others' way
        if had_goals
            && let Some(r) = self.robots.get_mut(robot)
            && r.queue.is_empty()
        {
            r.queue.push_back((Vec::new(), String::new()));
        }
    }

    /// Whether the store as last reported satisfies `g`.
    fn satisfied(&self, g: &GoalFact) -> bool {
        let Some(item) = g.1.first() else { return true };
        let Some(s) = self.items.get(item) else {
            return false;
        };
        let Some(b) = s.bottom else { return false };
        match g.0.as_str() {
            "item-at" => self.scenario.world.locate(b).as_deref() == g.1.get(1).map(String::as_str),
            "aligned" => s.orientation == Orientation::Upright,
            _ => true,
        }
    }

    /// Auctions `goals` of `from` among the live robots (other than `from` when `others`).
    fn reassign(&mut self, from: &str, goals: &[GoalFact], others: bool) {
        if goals.is_empty() {
            return;
        }
        let alive: Vec<String> = self
            .robots
            .values()
            .filter(|r| !r.dead && r.last_beat.is_some() && (!others || r.id != from))
            .map(|r| r.id.clone())
            .collect();
        if alive.is_empty() {
            tracing::warn!(from, "no robot left to take the goals over");
            return;
        }
        for (to, g) in resplit(self, goals, &alive).0 {
            if g.is_empty() {
                continue;
            }
            tracing::info!(from, to = %to, goals = g.len(), "goals reassigned");
            if let Some(r) = self.robots.get_mut(&to) {
                r.queue.push_back((g, from.to_string()));
            }
        }
    }
}

impl Coordinator {
    /// Takes the run over from the agents' states (this coordinator was restarted): each
    /// robot's clock, pose and last task number, and where every item an agent moved last
    /// came to rest (the latest put-down wins). An item in a gripper counts where it last
    /// rested, as for a robot that died (the interrupted task's mock is gone). The report
    /// names the restart and what was recovered.
    fn adopt(&mut self, states: &[AgentState]) {
        let mut latest: BTreeMap<String, (f64, String, ItemSnapshot)> = BTreeMap::new();
        for st in states {
            for (i, m) in &st.moved {
                if latest.get(i).is_none_or(|l| m.time > l.0) {
                    latest.insert(i.clone(), (m.time, st.robot.clone(), m.at.clone()));
                }
            }
        }
        let moved = latest.len();
        for (i, (_, who, at)) in latest {
            self.items.insert(i.clone(), at.clone());
            self.rest.insert(i.clone(), at);
            self.moved_by.insert(i, who);
        }
        let mut who = Vec::new();
        for st in states {
            if self.robots.contains_key(&st.robot) {
                self.relocate(st);
                who.push(format!(
                    "{} (task {}, robot time {:.1} s, at ({:.2}, {:.2}){})",
                    st.robot,
                    st.task,
                    st.time,
                    st.base[0],
                    st.base[1],
                    st.held
                        .as_ref()
                        .map(|h| format!(", held {h}"))
                        .unwrap_or_default()
                ));
            }
        }
        let time = states.iter().map(|s| s.time).fold(0.0, f64::max);
        let detail = format!(
            "coordinator restarted: recovered from {} agents: {}; {moved} items moved before the restart",
            who.len(),
            who.join("; ")
        );
        tracing::warn!(%detail, "run recovered");
        self.failures.push(FleetFailure {
            robot: "coordinator".into(),
            kind: "coordinator-restart".into(),
            time,
            detail,
        });
    }

    /// One robot's state taken over: its clock, pose and task counter (its next task is
    /// numbered after its last); it stands in its cell from its time on.
    fn relocate(&mut self, st: &AgentState) {
        let res = self.scenario.world.resolution;
        let Some(r) = self.robots.get_mut(&st.robot) else {
            return;
        };
        r.time = r.time.max(st.time);
        r.base = st.base;
        r.task = r.task.max(st.task);
        r.done = true;
        r.acked = true;
        let cell = ((st.base[0] / res) as usize, (st.base[1] / res) as usize);
        let t = r.time;
        self.table.drop_robot(&st.robot, t, None);
        self.table.place(&st.robot, cell, t);
    }

    /// The goals of `all` the store does not satisfy now, split among every robot.
    fn split_left(
        &mut self,
        all: &[GoalFact],
    ) -> (BTreeMap<String, Vec<GoalFact>>, report::SplitRecord) {
        let left: Vec<GoalFact> = all.iter().filter(|g| !self.satisfied(g)).cloned().collect();
        let ids: Vec<String> = self.robots.keys().cloned().collect();
        let (shares, estimate_s) = resplit(self, &left, &ids);
        let split = report::SplitRecord {
            method: format!(
                "{} (after a coordinator restart: {} of {} goals left)",
                match self.opts.method {
                    Method::Auction => "auction",
                    Method::RoundRobin => "round-robin",
                },
                left.len(),
                all.len()
            ),
            estimate_s,
            shares: shares
                .iter()
                .map(|(r, g)| (r.clone(), g.iter().map(fact_text).collect()))
                .collect(),
        };
        (shares, split)
    }

    /// An agent that worked under an earlier coordinator and joined after this one started:
    /// its state is asked for and taken over (its next task is numbered after its last).
    fn adopt_late(&mut self, robot: &str) {
        let st: Option<AgentState> = self.net.ask(
            &self.keys.state(robot),
            &serde_json::Value::Null,
            Duration::from_secs(1),
        );
        let Some(st) = st else { return };
        for (i, m) in &st.moved {
            if !self.moved_by.contains_key(i) {
                self.items.insert(i.clone(), m.at.clone());
                self.rest.insert(i.clone(), m.at.clone());
                self.moved_by.insert(i.clone(), st.robot.clone());
            }
        }
        tracing::warn!(
            robot,
            task = st.task,
            "agent of an earlier coordinator taken over"
        );
        self.relocate(&st);
        let note = format!(
            "{} joined late (task {}, robot time {:.1} s)",
            st.robot, st.task, st.time
        );
        match self
            .failures
            .iter_mut()
            .find(|f| f.kind == "coordinator-restart")
        {
            Some(f) => f.detail = format!("{}; {note}", f.detail),
            None => self.failures.push(FleetFailure {
                robot: "coordinator".into(),
                kind: "coordinator-restart".into(),
                time: st.time,
                detail: format!("coordinator restarted: {note}"),
            }),
        }
    }
}

impl Coordinator {
    /// Drops the robots silent for longer than the heartbeat timeout, and those never seen
    /// once the start timeout has passed.
    fn check_timeouts(&mut self) {
        let timeout = self.opts.heartbeat_timeout;
        let late_start = self.started.elapsed() > self.opts.start_timeout;
        let gone: Vec<(String, &'static str)> = self
            .robots
            .values()
            .filter(|r| !r.dead)
            .filter_map(|r| match r.last_beat {
                Some(t) if t.elapsed() > timeout => Some((r.id.clone(), "heartbeat-timeout")),
                None if late_start => Some((r.id.clone(), "never-connected")),
                _ => None,
            })
            .collect();
        for (id, kind) in gone {
            self.drop_robot(&id, kind);
        }
    }

    /// `id` is gone: its leases are freed (the robot is taken out of the aisle), an item in its
    /// gripper goes back where it last rested, and its unfinished goals go to the others.
    fn drop_robot(&mut self, id: &str, kind: &str) {
        let timeout = self.opts.heartbeat_timeout.as_secs_f64();
        let Some(r) = self.robots.get_mut(id) else {
            return;
        };
        r.dead = true;
        r.timeline.status = if kind == "never-connected" {
            kind.into()
        } else {
            "failed".into()
        };
        let mut goals: Vec<GoalFact> = Vec::new();
        if r.order.is_some() && !r.done {
            goals.extend(r.goal.clone());
        }
        goals.extend(r.queue.drain(..).flat_map(|(g, _)| g));
        let (time, base, held) = (r.time, r.base, r.held.take());
        if let Some(i) = held
            && let Some(s) = self.rest.get(&i).cloned()
        {
            self.items.insert(i.clone(), s);
            self.moved_by.insert(i, "coordinator".into());
        }
        // the robot is taken out of the aisle: its cells are freed with the rest (keeping its
        // cell would shut a row whose stand it died at to everyone)
        self.table.drop_robot(id, time, None);
        let left: Vec<GoalFact> = goals.into_iter().filter(|g| !self.satisfied(g)).collect();
        let detail = match kind {
            "never-connected" => format!(
                "no heartbeat within the start timeout of {} s",
                self.opts.start_timeout.as_secs_f64()
            ),
            _ => format!(
                "no heartbeat for {timeout} s; last heard at robot time {time:.1} s at ({:.2}, {:.2}); {} goals unfinished: {}",
                base[0],
                base[1],
                left.len(),
                left.iter().map(fact_text).collect::<Vec<_>>().join(" ")
            ),
        };
        tracing::warn!(robot = id, kind, %detail, "robot dropped");
        self.failures.push(FleetFailure {
            robot: id.to_string(),
            kind: kind.to_string(),
            time,
            detail,
        });
        self.reassign(id, &left, true);
    }

    /// Sends each idle robot its next task; resends unacknowledged ones.
    fn dispatch(&mut self) {
        let ids: Vec<String> = self.robots.keys().cloned().collect();
        for id in ids {
            let Some(r) = self.robots.get_mut(&id) else {
                continue;
            };
            if r.dead || r.last_beat.is_none() {
                continue;
            }
            if let (Some(o), false) = (&r.order, r.acked) {
                if r.sent_at.is_none_or(|t| t.elapsed() > RESEND) {
                    let order = Order::Task(Box::new(o.clone()));
                    r.sent_at = Some(Instant::now());
                    self.net.put(&self.keys.task(&id), &order);
                }
                continue;
            }
            if r.order.is_some() && !r.done {
                continue;
            }
            let Some((goal, from)) = r.queue.pop_front() else {
                continue;
            };
            r.task += 1;
            let start_time = r.time;
            let (task, n_goal) = (r.task, goal.clone());
            r.goal = goal;
            r.done = false;
            r.acked = false;
            r.sent_at = None;
            let msg = self.task_msg(&id, task, &n_goal, start_time);
            if !from.is_empty() {
                self.reassignments.push(Reassignment {
                    from,
                    to: id.clone(),
                    goals: n_goal.iter().map(fact_text).collect(),
                    task,
                });
            }
            if let Some(r) = self.robots.get_mut(&id) {
                r.order = Some(msg);
            }
        }
    }

    fn task_msg(&self, robot: &str, task: u32, goal: &[GoalFact], start_time: f64) -> TaskMsg {
        let items_of: Vec<&String> = goal.iter().filter_map(|g| g.1.first()).collect();
        let retract: Vec<FactMsg> = self
            .retract
            .iter()
            .filter(|f| f.args.first().is_some_and(|a| items_of.contains(&a)))
            .map(|f| (f.predicate.clone(), f.args.clone()))
            .collect();
        TaskMsg {
            v: SCHEMA,
            robot: robot.to_string(),
            task,
            scenario_path: self.opts.scenario.display().to_string(),
            scenario_yaml: self.yaml.clone(),
            goal: goal.to_vec(),
            retract,
            items: self.items.clone(),
            start_time,
        }
    }

    /// Every robot is gone or has done all it was given.
    fn finished(&self) -> bool {
        self.robots.values().all(|r| {
            r.dead || (r.last_beat.is_some() && r.queue.is_empty() && (r.order.is_none() || r.done))
        })
    }

    fn finish_orders(&self, success: bool) {
        for _ in 0..3 {
            for id in self.robots.keys() {
                self.net
                    .put(&self.keys.task(id), &Order::Finish { v: SCHEMA, success });
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Coordinator {
    fn on_query(&mut self, q: &zenoh::query::Query) {
        let key = q.key_expr().to_string();
        let Some(req) = q
            .payload()
            .and_then(|p| self.net.read::<ReserveRequest>(&key, &p.to_bytes()))
        else {
            return;
        };
        let reply = self.decide(&req);
        self.net.sent.fetch_add(1, Ordering::Relaxed);
        if let Err(e) = q
            .reply(q.key_expr().clone(), super::messages::encode(&reply))
            .wait()
        {
            tracing::warn!(error = %e, "reservation reply failed");
        }
    }

    /// The answer to a drive request.
    fn decide(&mut self, req: &ReserveRequest) -> ReserveReply {
        let Some(r) = self.robots.get_mut(&req.robot) else {
            let reason = format!("robot `{}` is not in the run", req.robot);
            return ReserveReply::Stop { v: SCHEMA, reason };
        };
        if r.dead {
            let reason = format!("robot `{}` was dropped from the run", req.robot);
            return ReserveReply::Stop { v: SCHEMA, reason };
        }
        r.time = r.time.max(req.time);
        r.last_beat = Some(Instant::now());
        if let Some(clear) = r.yield_for.take() {
            r.wanted.clear();
            tracing::info!(robot = %req.robot, ?clear, "deadlock: step aside");
            return ReserveReply::StepAside {
                v: SCHEMA,
                clear,
                held: self.table.held_by_others(&req.robot).into_iter().collect(),
            };
        }
        let waited = *r.pending_since.get_or_insert_with(Instant::now);
        // lockstep: every busy robot that is not itself held up by a held cell must have
        // reached this robot time first
        let behind = self.robots.values().any(|o| {
            o.id != req.robot
                && !o.dead
                && o.order.is_some()
                && !o.done
                && !o.blocked
                && o.time < req.time - 1e-6
        });
        if behind && waited.elapsed() < LOCKSTEP_CAP {
            tracing::trace!(robot = %req.robot, time = req.time, "others behind: wait");
            if let Some(r) = self.robots.get_mut(&req.robot) {
                r.blocked = false;
            }
            return ReserveReply::Wait { v: SCHEMA };
        }
        let granted = self.grant(req);
        if let Some(r) = self.robots.get_mut(&req.robot) {
            r.blocked = !matches!(granted, ReserveReply::Go { .. });
        }
        granted
    }

    /// The table's answer to a request that may be decided now.
    fn grant(&mut self, req: &ReserveRequest) -> ReserveReply {
        match self
            .table
            .request(&req.robot, req.time, &req.cells, req.row.as_deref())
        {
            Grant::Go(at) => {
                tracing::debug!(robot = %req.robot, goal = %req.goal, time = req.time, at, "go");
                let items = self
                    .items
                    .iter()
                    .filter(|(i, _)| self.moved_by.get(*i).is_some_and(|m| m != &req.robot))
                    .map(|(i, s)| (i.clone(), s.clone()))
                    .collect();
                if let Some(r) = self.robots.get_mut(&req.robot) {
                    r.pending_since = None;
                    r.time = r.time.max(at);
                    r.wanted.clear();
                }
                ReserveReply::Go {
                    v: SCHEMA,
                    at,
                    items,
                }
            }
            Grant::Held(cells) if cells.is_empty() => {
                tracing::debug!(robot = %req.robot, row = ?req.row, "row held: wait");
                ReserveReply::Wait { v: SCHEMA }
            }
            Grant::Held(cells) => {
                tracing::debug!(robot = %req.robot, ?cells, "cells held: avoid");
                if let Some(r) = self.robots.get_mut(&req.robot) {
                    r.wanted = req.cells.clone();
                }
                self.break_deadlock(&req.robot);
                ReserveReply::Avoid { v: SCHEMA, cells }
            }
        }
    }

    /// When the robots waiting for each other's cells close a cycle through `robot`, one of
    /// them is told to step aside off the drive of the robot that waits for it: of the
    /// cycle's members the one told least often so far (so that two robots do not take
    /// turns forever, and a robot with nowhere to go is passed over next time).
    fn break_deadlock(&mut self, robot: &str) {
        let Some(cycle) = self.wait_cycle(robot) else {
            return;
        };
        // one step-aside at a time: a second one, ordered before the first is done, would
        // send both robots off
        if cycle
            .iter()
            .any(|m| self.robots.get(m).is_some_and(|r| r.yield_for.is_some()))
        {
            return;
        }
        // cycle[k] waits on cycle[k + 1]
        let n = cycle.len();
        let pick = (0..n)
            .min_by_key(|&k| {
                let holder = &cycle[(k + 1) % n];
                self.robots.get(holder).map_or(u32::MAX, |r| r.yields)
            })
            .unwrap_or(0);
        let (waiter, holder) = (cycle[pick].clone(), cycle[(pick + 1) % n].clone());
        let clear = self
            .robots
            .get(&waiter)
            .map(|r| r.wanted.clone())
            .unwrap_or_default();
        if let Some(h) = self.robots.get_mut(&holder)
            && h.yield_for.is_none()
        {
            tracing::info!(?cycle, waiter = %waiter, holder = %holder, "deadlock found");
            h.yields += 1;
            h.yield_for = Some(clear);
        }
    }

    /// A cycle of live robots, each waiting for a cell the next holds, through `robot`.
    fn wait_cycle(&self, robot: &str) -> Option<Vec<String>> {
        // a robot waits for those that hold a cell it wanted, as the table is now
        let waits: BTreeMap<String, Vec<String>> = self
            .robots
            .values()
            .filter(|r| !r.dead)
            .map(|r| {
                let mut on: Vec<String> = r
                    .wanted
                    .iter()
                    .filter_map(|&c| self.table.holder(&Resource::Cell(c)))
                    .filter(|h| *h != r.id)
                    .map(String::from)
                    .collect();
                on.sort();
                on.dedup();
                (r.id.clone(), on)
            })
            .collect();
        super::reserve::wait_cycle(&waits, robot)
    }
}

impl Coordinator {
    /// The fleet's report: where the items ended against `expect:`, each robot's timeline, the
    /// conflicts found in it.
    fn report(
        &mut self,
        split: report::SplitRecord,
        corrections: Vec<crate::report::Correction>,
    ) -> FleetReport {
        let ends: BTreeMap<String, f64> = self
            .robots
            .values()
            .map(|r| (r.id.clone(), r.time))
            .collect();
        self.table.close(&ends);
        let res = self.scenario.world.resolution;
        let leases = self.table.leases.clone();
        let robots: Vec<RobotTimeline> = self
            .robots
            .values()
            .map(|r| {
                let mut t = r.timeline.clone();
                if t.status.is_empty() {
                    t.status = "finished".into();
                }
                t.end_s = r.time;
                t.spans = report::spans(&r.track, res, &r.id, &leases);
                t
            })
            .collect();
        let conflicts = report::conflicts(&robots, &leases, 0.11);
        let (locations, orientation) = self.final_store();
        let expect = crate::pipeline::expect_results_at(&self.scenario, &locations, &orientation);
        let mut why = crate::pipeline::unmet_expectations(&expect);
        let undone: Vec<String> = self
            .robots
            .values()
            .flat_map(|r| r.goal.iter().chain(r.queue.iter().flat_map(|q| q.0.iter())))
            .filter(|g| !self.satisfied(g))
            .map(fact_text)
            .collect();
        if !undone.is_empty() {
            why.push(format!("goals left undone: {}", undone.join(" ")));
        }
        why.extend(conflicts.iter().cloned());
        let makespan = robots.iter().map(|r| r.end_s).fold(0.0, f64::max);
        FleetReport {
            scenario: self.scenario.spec.name.clone(),
            success: why.is_empty(),
            reason: (!why.is_empty()).then(|| why.join("; ")),
            makespan_s: makespan,
            split,
            corrections,
            failures: self.failures.clone(),
            reassignments: self.reassignments.clone(),
            expect,
            robots,
            leases,
            conflicts,
            messages: MessageStats {
                received: self.net.received.load(Ordering::Relaxed),
                sent: self.net.sent.load(Ordering::Relaxed),
            },
            wall_s: self.started.elapsed().as_secs_f64(),
        }
    }

    /// Where each item is (row, buffer or none) and how it stands, as last reported.
    #[allow(clippy::type_complexity)]
    fn final_store(
        &self,
    ) -> (
        BTreeMap<String, Option<String>>,
        BTreeMap<String, Orientation>,
    ) {
        let locations = self
            .items
            .iter()
            .map(|(i, s)| {
                (
                    i.clone(),
                    s.bottom.and_then(|b| self.scenario.world.locate(b)),
                )
            })
            .collect();
        let orientation = self
            .items
            .iter()
            .map(|(i, s)| (i.clone(), s.orientation))
            .collect();
        (locations, orientation)
    }
}
