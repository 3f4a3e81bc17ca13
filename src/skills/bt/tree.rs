//! A runnable tree: root, clock, blackboard, status log.

use super::{Blackboard, BtError, Clock, Counters, NodeRef, NodeState, Status, StatusLog, TickCtx};
use std::rc::Rc;

/// A behaviour tree ready to tick.
///
/// ```
/// use shelfbot::skills::bt::{Tree, NodeRef, ManualClock, Status, NodeState, testing::Scripted};
/// use std::rc::Rc;
/// let root = NodeRef::new(0, "A", "Scripted", "A", Box::new(Scripted::new([Status::Running, Status::Success])));
/// let mut tree = Tree::new(root, Rc::new(ManualClock::default()));
/// assert_eq!(tree.tick_once().unwrap(), Status::Running);
/// assert_eq!(tree.state("A"), Some(NodeState::Running));
/// tree.halt();
/// assert_eq!(tree.state("A"), Some(NodeState::Idle));
/// assert_eq!(tree.counters("A").unwrap().halts, 1);
/// ```
pub struct Tree {
    root: NodeRef,
    clock: Rc<dyn Clock>,
    blackboard: Blackboard,
    log: StatusLog,
    ticks: u64,
}

impl std::fmt::Debug for Tree {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tree")
            .field("root", &self.root)
            .field("ticks", &self.ticks)
            .finish()
    }
}

impl Tree {
    /// A tree over `root` with a fresh blackboard.
    pub fn new(root: NodeRef, clock: Rc<dyn Clock>) -> Self {
        Self::with_blackboard(root, clock, Blackboard::new())
    }

    /// A tree over `root` whose nodes use `blackboard`.
    pub fn with_blackboard(root: NodeRef, clock: Rc<dyn Clock>, blackboard: Blackboard) -> Self {
        Tree {
            root,
            clock,
            blackboard,
            log: StatusLog::default(),
            ticks: 0,
        }
    }

    /// Ticks the root once.
    pub fn tick_once(&mut self) -> Result<Status, BtError> {
        self.ticks += 1;
        let mut ctx = TickCtx::new(&*self.clock, &mut self.log);
        let r = self.root.tick(&mut ctx);
        if r.is_err() {
            // Leave nothing running behind an error.
            self.root.halt(&mut ctx);
        }
        r
    }

    /// Ticks until the root is not Running, at most `max_ticks` times (returns the last
    /// status, Running if the limit was hit). The clock is not advanced.
    pub fn tick_while_running(&mut self, max_ticks: u64) -> Result<Status, BtError> {
        self.tick_until_done(max_ticks, |_| {})
    }

    /// Like [`Tree::tick_while_running`], calling `between` after every Running tick (advance
    /// a [`super::ManualClock`], step a mock robot).
    pub fn tick_until_done(
        &mut self,
        max_ticks: u64,
        mut between: impl FnMut(&Tree),
    ) -> Result<Status, BtError> {
        let mut s = Status::Running;
        for _ in 0..max_ticks {
            s = self.tick_once()?;
            if s != Status::Running {
                break;
            }
            between(self);
        }
        Ok(s)
    }

    /// Halts the whole tree.
    pub fn halt(&mut self) {
        let mut ctx = TickCtx::new(&*self.clock, &mut self.log);
        self.root.halt(&mut ctx);
    }

    /// The root node.
    pub fn root(&self) -> &NodeRef {
        &self.root
    }

    /// The tree's blackboard.
    pub fn blackboard(&self) -> &Blackboard {
        &self.blackboard
    }

    /// The status log.
    pub fn log(&self) -> &StatusLog {
        &self.log
    }

    /// The status log, to add sinks.
    pub fn log_mut(&mut self) -> &mut StatusLog {
        &mut self.log
    }

    /// How many times the root was ticked.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// All nodes, depth first.
    pub fn nodes(&self) -> Vec<NodeRef> {
        self.root.descendants()
    }

    /// The first node (depth first) whose name or path is `name`.
    pub fn node(&self, name: &str) -> Option<NodeRef> {
        self.nodes()
            .into_iter()
            .find(|n| n.name() == name || n.path() == name)
    }

    /// The state of the node named `name`.
    pub fn state(&self, name: &str) -> Option<NodeState> {
        self.node(name).map(|n| n.state())
    }

    /// Every node's path and state, depth first.
    pub fn states(&self) -> Vec<(String, NodeState)> {
        self.nodes()
            .into_iter()
            .map(|n| (n.path(), n.state()))
            .collect()
    }

    /// The counters of the node named `name`.
    pub fn counters(&self, name: &str) -> Option<Counters> {
        self.node(name).map(|n| self.log.counters(n.uid()))
    }
}
