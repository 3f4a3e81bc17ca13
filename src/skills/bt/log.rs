//! The status-change log (an observer of every state transition) and per-node counters.

use super::{NodeState, Status};
use std::collections::BTreeMap;
use std::io::Write;
use std::time::Duration;

/// One state change of one node.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Transition {
    /// Sequence number within the log (0-based).
    pub seq: u64,
    /// Clock time in microseconds.
    pub t_us: u64,
    /// The node's unique ID in its tree.
    pub uid: usize,
    /// The node's path from the root.
    pub path: String,
    /// The node's instance name.
    pub name: String,
    /// State before.
    pub from: NodeState,
    /// State after.
    pub to: NodeState,
}

/// How often a node was ticked, finished each way, and halted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counters {
    /// Ticks (including skipped ones).
    pub ticks: u64,
    /// Ticks that returned Running.
    pub running: u64,
    /// Ticks that returned Success.
    pub success: u64,
    /// Ticks that returned Failure.
    pub failure: u64,
    /// Ticks that returned Skipped.
    pub skipped: u64,
    /// Halts while running.
    pub halts: u64,
    /// State transitions (including to Idle).
    pub transitions: u64,
}

type Sink = Box<dyn FnMut(&Transition)>;

/// Records every status change of a tree, keeps per-node counters, and forwards each
/// transition to optional sinks (a JSON-lines writer, a report, tracing).
///
/// ```
/// use shelfbot::skills::bt::{StatusLog, NodeState};
/// use std::time::Duration;
/// let mut log = StatusLog::default();
/// log.record(Duration::from_millis(1), 0, "Main", "Main", NodeState::Idle, NodeState::Running);
/// let mut out = Vec::new();
/// log.write_jsonl(&mut out).unwrap();
/// assert!(String::from_utf8(out).unwrap().contains("\"to\":\"RUNNING\""));
/// ```
#[derive(Default)]
pub struct StatusLog {
    transitions: Vec<Transition>,
    counters: BTreeMap<usize, Counters>,
    sinks: Vec<Sink>,
    forget: bool,
    dropped: u64,
}

impl std::fmt::Debug for StatusLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StatusLog")
            .field("transitions", &self.transitions.len())
            .field("sinks", &self.sinks.len())
            .finish()
    }
}

impl StatusLog {
    /// A log that keeps transitions in memory (the default keeps them too).
    pub fn new() -> Self {
        StatusLog::default()
    }

    /// Stops keeping transitions in memory (sinks and counters still see them).
    pub fn forget_transitions(&mut self) {
        self.forget = true;
        self.dropped += self.transitions.len() as u64;
        self.transitions.clear();
    }

    /// Adds a sink called with every transition.
    pub fn add_sink(&mut self, sink: impl FnMut(&Transition) + 'static) {
        self.sinks.push(Box::new(sink));
    }

    /// Adds a sink that writes one JSON object per line to `w` (write errors are traced and
    /// otherwise ignored).
    pub fn add_jsonl_writer(&mut self, mut w: impl Write + 'static) {
        self.add_sink(move |t| {
            let res = serde_json::to_writer(&mut w, t)
                .map_err(std::io::Error::other)
                .and_then(|()| w.write_all(b"\n"));
            if let Err(e) = res {
                tracing::warn!("status log write failed: {e}");
            }
        });
    }

    /// Records a transition.
    pub fn record(
        &mut self,
        now: Duration,
        uid: usize,
        path: &str,
        name: &str,
        from: NodeState,
        to: NodeState,
    ) {
        let t = Transition {
            seq: self.dropped + self.transitions.len() as u64,
            t_us: u64::try_from(now.as_micros()).unwrap_or(u64::MAX),
            uid,
            path: path.to_string(),
            name: name.to_string(),
            from,
            to,
        };
        tracing::trace!(target: "shelfbot::bt", path, %from, %to, "status change");
        self.counters.entry(uid).or_default().transitions += 1;
        for s in &mut self.sinks {
            s(&t);
        }
        if !self.forget {
            self.transitions.push(t);
        } else {
            self.dropped += 1;
        }
    }

    pub(crate) fn count_tick(&mut self, uid: usize, s: Status) {
        let c = self.counters.entry(uid).or_default();
        c.ticks += 1;
        match s {
            Status::Running => c.running += 1,
            Status::Success => c.success += 1,
            Status::Failure => c.failure += 1,
            Status::Skipped => c.skipped += 1,
        }
    }

    pub(crate) fn count_halt(&mut self, uid: usize) {
        self.counters.entry(uid).or_default().halts += 1;
    }

    /// All kept transitions, oldest first.
    pub fn transitions(&self) -> &[Transition] {
        &self.transitions
    }

    /// The counters of node `uid`.
    pub fn counters(&self, uid: usize) -> Counters {
        self.counters.get(&uid).copied().unwrap_or_default()
    }

    /// Writes the kept transitions as JSON lines.
    pub fn write_jsonl(&self, w: &mut impl Write) -> std::io::Result<()> {
        for t in &self.transitions {
            serde_json::to_writer(&mut *w, t).map_err(std::io::Error::other)?;
            w.write_all(b"\n")?;
        }
        Ok(())
    }

    /// The kept transitions as a JSON-lines string.
    pub fn to_jsonl(&self) -> String {
        let mut out = Vec::new();
        // Writing into a Vec cannot fail.
        let _ = self.write_jsonl(&mut out);
        String::from_utf8_lossy(&out).into_owned()
    }
}
