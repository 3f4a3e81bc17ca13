//! Test doubles: a [`Scripted`] node that returns a programmed status sequence and counts
//! ticks, starts and halts (BT.CPP's `TestNode`), and a shared [`Trace`] of events.

use super::{BtError, Node, NodeKind, Status, TickCtx};
use std::cell::{Cell, RefCell};
use std::rc::Rc;

/// A shared, ordered record of `start:NAME`, `tick:NAME`, `halt:NAME` events.
pub type Trace = Rc<RefCell<Vec<String>>>;

/// The counters of one [`Scripted`] node, readable after the node was moved into a tree.
///
/// ```
/// use shelfbot::skills::bt::{testing::Scripted, Status};
/// let s = Scripted::new([Status::Success]);
/// let h = s.handle();
/// assert_eq!(h.ticks(), 0);
/// ```
#[derive(Clone, Default, Debug)]
pub struct ScriptHandle {
    ticks: Rc<Cell<u64>>,
    starts: Rc<Cell<u64>>,
    halts: Rc<Cell<u64>>,
}

impl ScriptHandle {
    /// Ticks so far.
    pub fn ticks(&self) -> u64 {
        self.ticks.get()
    }
    /// Ticks that started the node (first tick after idle or halt).
    pub fn starts(&self) -> u64 {
        self.starts.get()
    }
    /// Halts while running.
    pub fn halts(&self) -> u64 {
        self.halts.get()
    }
}

/// A leaf that returns the statuses of its script, one per tick, repeating the last one.
///
/// ```
/// use shelfbot::skills::bt::{testing::Scripted, Status, NodeRef, Tree, ManualClock};
/// use std::rc::Rc;
/// let s = Scripted::new([Status::Running, Status::Failure]);
/// let h = s.handle();
/// let mut t = Tree::new(NodeRef::new(0, "S", "Scripted", "S", Box::new(s)), Rc::new(ManualClock::default()));
/// assert_eq!(t.tick_once().unwrap(), Status::Running);
/// assert_eq!(t.tick_once().unwrap(), Status::Failure);
/// assert_eq!(t.tick_once().unwrap(), Status::Failure);
/// assert_eq!((h.ticks(), h.starts()), (3, 2));
/// ```
pub struct Scripted {
    script: Vec<Status>,
    next: usize,
    kind: NodeKind,
    running: bool,
    handle: ScriptHandle,
    trace: Option<(String, Trace)>,
}

impl Scripted {
    /// An asynchronous action with this script (an empty script always succeeds).
    pub fn new(script: impl IntoIterator<Item = Status>) -> Self {
        Scripted {
            script: script.into_iter().collect(),
            next: 0,
            kind: NodeKind::Action,
            running: false,
            handle: ScriptHandle::default(),
            trace: None,
        }
    }

    /// A condition (synchronous; a `Running` in its script is a logic error when ticked).
    pub fn condition(script: impl IntoIterator<Item = Status>) -> Self {
        let mut s = Self::new(script);
        s.kind = NodeKind::Condition;
        s
    }

    /// Parses a script such as `"RUNNING,RUNNING,SUCCESS"` or `"R R S F K"` (K = skipped).
    ///
    /// ```
    /// use shelfbot::skills::bt::{testing::Scripted, Status};
    /// assert_eq!(Scripted::parse_script("R,success").unwrap(), vec![Status::Running, Status::Success]);
    /// assert!(Scripted::parse_script("maybe").is_err());
    /// ```
    pub fn parse_script(text: &str) -> Result<Vec<Status>, String> {
        text.split(|c: char| c == ',' || c == ';' || c.is_whitespace())
            .filter(|t| !t.is_empty())
            .map(|t| match t.to_ascii_uppercase().as_str() {
                "R" | "RUNNING" => Ok(Status::Running),
                "S" | "SUCCESS" => Ok(Status::Success),
                "F" | "FAILURE" => Ok(Status::Failure),
                "K" | "SKIPPED" => Ok(Status::Skipped),
                other => Err(format!("`{other}` is not a status")),
            })
            .collect()
    }

    /// Records its events into `trace` under `label`.
    pub fn traced(mut self, label: &str, trace: &Trace) -> Self {
        self.trace = Some((label.to_string(), trace.clone()));
        self
    }

    /// The node's counters.
    pub fn handle(&self) -> ScriptHandle {
        self.handle.clone()
    }

    fn event(&self, what: &str) {
        if let Some((label, trace)) = &self.trace
            && let Ok(mut t) = trace.try_borrow_mut()
        {
            t.push(format!("{what}:{label}"));
        }
    }
}

impl Node for Scripted {
    fn kind(&self) -> NodeKind {
        self.kind
    }
    fn tick(&mut self, _ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
        self.handle.ticks.set(self.handle.ticks.get() + 1);
        if !self.running {
            self.handle.starts.set(self.handle.starts.get() + 1);
            self.event("start");
        } else {
            self.event("tick");
        }
        let s = match self.script.get(self.next) {
            Some(s) => {
                self.next += 1;
                *s
            }
            None => self.script.last().copied().unwrap_or(Status::Success),
        };
        self.running = s == Status::Running;
        Ok(s)
    }
    fn halt(&mut self, _ctx: &mut TickCtx<'_>) {
        self.handle.halts.set(self.handle.halts.get() + 1);
        self.running = false;
        self.event("halt");
    }
}
