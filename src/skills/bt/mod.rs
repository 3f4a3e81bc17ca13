//! # bt: the behaviour-tree engine
//!
//! Statuses, control and decorator nodes, stateful action nodes with halt, a typed blackboard,
//! an injected clock, BehaviorTree.CPP v4 XML loading and a status-change log.
//!
//! May depend on: nothing else in shelfbot (skills build on it).
//!
//! ## Model
//! - [`Status`] is what a tick returns (`Running`, `Success`, `Failure`, `Skipped`);
//!   [`NodeState`] is what a node *is* (`Idle` plus the last status). Idle is never returned.
//! - Every node in a tree is wrapped in a [`TreeNode`] (shared as a [`NodeRef`]) that keeps its
//!   state, its counters, and reports every state change to the tree's [`StatusLog`].
//! - Halting a node calls its [`Node::halt`] only if it is running, then resets it to idle
//!   (BT.CPP's `haltChild`/`resetStatus`).
//! - **Halt before start.** A reactive node that has a running child and ticks another child
//!   registers the running child as a *pending halt*; the first asynchronous action leaf that is
//!   about to start inside the ticked child halts it first (BT.CPP issue #1031, PR #93). So two
//!   actions are never running side by side, and `on_halted` of the old one always runs before
//!   `on_start` of the new one.
//! - Time comes from an injected [`Clock`]; with a [`ManualClock`] runs are deterministic.
//!
//! ```
//! use shelfbot::skills::bt::{Factory, Blackboard, ManualClock, Status};
//! use std::rc::Rc;
//!
//! let xml = r#"
//! <root BTCPP_format="4" main_tree_to_execute="Main">
//!   <BehaviorTree ID="Main">
//!     <Sequence>
//!       <AlwaysSuccess/>
//!       <Inverter><AlwaysFailure/></Inverter>
//!     </Sequence>
//!   </BehaviorTree>
//! </root>"#;
//! let mut factory = Factory::with_builtins();
//! factory.register_xml("main.xml", xml).unwrap();
//! let clock = Rc::new(ManualClock::default());
//! let mut tree = factory.create_main_tree(Blackboard::new(), clock).unwrap();
//! assert_eq!(tree.tick_once().unwrap(), Status::Success);
//! ```

mod action;
mod blackboard;
mod clock;
mod controls;
mod decorators;
mod error;
mod factory;
mod log;
pub mod testing;
mod tree;
mod xml;

#[cfg(test)]
mod tests;

pub use action::{Condition, Stateful, StatefulAction, SyncAction};
pub use blackboard::{Blackboard, Key, PortType, Ports};
pub use clock::{Clock, ManualClock, SystemClock};
pub use controls::{
    Fallback, Parallel, ReactiveFallback, ReactiveSequence, Sequence, SequenceWithMemory,
};
pub use decorators::{
    Delay, ForceFailure, ForceSuccess, Inverter, Param, Repeat, RetryUntilSuccessful, RunOnce,
    SubTree, Timeout,
};
pub use error::{BtError, Location};
pub use factory::{BuildArgs, Builder, Factory, Registration};
pub use log::{Counters, StatusLog, Transition};
pub use tree::Tree;

use std::cell::RefCell;
use std::fmt;
use std::rc::Rc;
use std::time::Duration;

/// What a tick returns. Idle is a node state ([`NodeState::Idle`]), never a tick result.
///
/// ```
/// use shelfbot::skills::bt::Status;
/// assert!(Status::Success.is_completed());
/// assert!(!Status::Running.is_completed());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum Status {
    /// Still working: tick again.
    Running,
    /// Done, succeeded.
    Success,
    /// Done, failed.
    Failure,
    /// Not executed (a `_skipIf` precondition, or a [`RunOnce`] that already ran).
    Skipped,
}

impl Status {
    /// `Success` or `Failure` (or `Skipped`): the node finished this tick.
    pub fn is_completed(self) -> bool {
        !matches!(self, Status::Running)
    }
}

/// The state a node is in between ticks.
///
/// ```
/// use shelfbot::skills::bt::{NodeState, Status};
/// assert_eq!(NodeState::from(Status::Running), NodeState::Running);
/// assert_eq!(NodeState::default(), NodeState::Idle);
/// ```
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum NodeState {
    /// Not started, or reset after completion or halt.
    #[default]
    Idle,
    /// Returned `Running` on its last tick.
    Running,
    /// Returned `Success` on its last tick.
    Success,
    /// Returned `Failure` on its last tick.
    Failure,
    /// Returned `Skipped` on its last tick.
    Skipped,
}

impl From<Status> for NodeState {
    fn from(s: Status) -> Self {
        match s {
            Status::Running => NodeState::Running,
            Status::Success => NodeState::Success,
            Status::Failure => NodeState::Failure,
            Status::Skipped => NodeState::Skipped,
        }
    }
}

impl fmt::Display for NodeState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            NodeState::Idle => "IDLE",
            NodeState::Running => "RUNNING",
            NodeState::Success => "SUCCESS",
            NodeState::Failure => "FAILURE",
            NodeState::Skipped => "SKIPPED",
        };
        f.write_str(s)
    }
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        NodeState::from(*self).fmt(f)
    }
}

/// The category of a node: how many children it takes and whether it may run asynchronously.
///
/// ```
/// use shelfbot::skills::bt::NodeKind;
/// assert!(NodeKind::Action.is_leaf());
/// assert!(!NodeKind::Control.is_leaf());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum NodeKind {
    /// A leaf that may return `Running` (stateful, asynchronous). Starting it first halts any
    /// pending sibling (halt-before-start).
    Action,
    /// A leaf that never returns `Running`.
    SyncAction,
    /// A leaf check; never returns `Running`.
    Condition,
    /// Exactly one child.
    Decorator,
    /// One or more children.
    Control,
    /// A whole tree included by ID.
    SubTree,
}

impl NodeKind {
    /// Whether nodes of this kind have no children.
    pub fn is_leaf(self) -> bool {
        matches!(
            self,
            NodeKind::Action | NodeKind::SyncAction | NodeKind::Condition
        )
    }

    /// Whether a node of this kind may never return `Running`.
    pub fn is_sync(self) -> bool {
        matches!(self, NodeKind::SyncAction | NodeKind::Condition)
    }
}

/// The behaviour of one node. Implementations hold their children as [`NodeRef`]s and tick them
/// through [`NodeRef::tick`], which keeps states, counters and the log.
///
/// Contracts (BT.CPP's): `tick` never returns while a previous child is left running unless the
/// node itself returns `Running`; `halt` is only called on a running node, must stop whatever
/// the node started (halting running children) and reset the node's own memory.
///
/// ```
/// use shelfbot::skills::bt::{Node, NodeKind, Status, TickCtx, BtError};
/// struct Always(Status);
/// impl Node for Always {
///     fn kind(&self) -> NodeKind { NodeKind::SyncAction }
///     fn tick(&mut self, _ctx: &mut TickCtx<'_>) -> Result<Status, BtError> { Ok(self.0) }
///     fn halt(&mut self, _ctx: &mut TickCtx<'_>) {}
/// }
/// ```
pub trait Node {
    /// The node's category (defaults to [`NodeKind::Action`], the asynchronous leaf).
    fn kind(&self) -> NodeKind {
        NodeKind::Action
    }
    /// One step of work.
    fn tick(&mut self, ctx: &mut TickCtx<'_>) -> Result<Status, BtError>;
    /// Stop: called only while the node is running.
    fn halt(&mut self, ctx: &mut TickCtx<'_>);
    /// The node's children, for traversal (inspection, logs); empty for leaves.
    fn children(&self) -> Vec<NodeRef> {
        Vec::new()
    }
}

/// What a tick can see: the clock, the status log, and the pending halts of enclosing reactive
/// nodes.
pub struct TickCtx<'a> {
    clock: &'a dyn Clock,
    log: &'a mut StatusLog,
    pending_halts: Vec<NodeRef>,
}

impl<'a> TickCtx<'a> {
    /// A context over a clock and a log (what [`Tree::tick_once`] builds).
    pub fn new(clock: &'a dyn Clock, log: &'a mut StatusLog) -> Self {
        TickCtx {
            clock,
            log,
            pending_halts: Vec::new(),
        }
    }

    /// The injected clock's time since its epoch.
    pub fn now(&self) -> Duration {
        self.clock.now()
    }

    /// Registers `node` to be halted before any asynchronous action starts (used by reactive
    /// control nodes for their running child while they tick another one).
    pub fn push_pending_halt(&mut self, node: NodeRef) {
        self.pending_halts.push(node);
    }

    /// Removes `node` from the pending halts; returns whether it was still pending (`false`
    /// means an action started meanwhile and it has been halted).
    pub fn take_pending_halt(&mut self, node: &NodeRef) -> bool {
        let before = self.pending_halts.len();
        self.pending_halts.retain(|n| !Rc::ptr_eq(&n.0, &node.0));
        self.pending_halts.len() != before
    }

    /// Halts every pending node; called by [`NodeRef::tick`] right before an asynchronous leaf
    /// leaves idle, so that no two actions ever run together.
    pub fn before_start(&mut self) {
        let pending = std::mem::take(&mut self.pending_halts);
        for node in pending {
            node.halt(self);
        }
    }

    /// The status log (for nodes that want to record extra events).
    pub fn log(&mut self) -> &mut StatusLog {
        self.log
    }
}

/// A node in a tree: identity, state, counters, and the behaviour.
pub struct TreeNode {
    uid: usize,
    name: String,
    id: String,
    path: String,
    state: NodeState,
    skip_if: Option<SkipIf>,
    node: Box<dyn Node>,
}

/// A `_skipIf` precondition: skip the node (return `Skipped` without ticking it) when a
/// blackboard boolean is true.
struct SkipIf {
    ports: Ports,
    raw: String,
}

/// A shared handle to a [`TreeNode`]; control nodes hold their children this way.
#[derive(Clone)]
pub struct NodeRef(Rc<RefCell<TreeNode>>);

impl fmt::Debug for NodeRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0.try_borrow() {
            Ok(n) => write!(f, "NodeRef({} [{}] {})", n.path, n.id, n.state),
            Err(_) => f.write_str("NodeRef(<busy>)"),
        }
    }
}

impl NodeRef {
    /// Wraps a behaviour. `uid` and `path` identify it in logs; the [`Factory`] assigns them.
    ///
    /// ```
    /// use shelfbot::skills::bt::{NodeRef, NodeState, testing::Scripted, Status};
    /// let n = NodeRef::new(0, "A", "Scripted", "Main/A", Box::new(Scripted::new([Status::Success])));
    /// assert_eq!(n.state(), NodeState::Idle);
    /// ```
    pub fn new(uid: usize, name: &str, id: &str, path: &str, node: Box<dyn Node>) -> Self {
        NodeRef(Rc::new(RefCell::new(TreeNode {
            uid,
            name: name.to_string(),
            id: id.to_string(),
            path: path.to_string(),
            state: NodeState::Idle,
            skip_if: None,
            node,
        })))
    }

    pub(crate) fn set_skip_if(&self, ports: Ports, raw: String) {
        if let Ok(mut n) = self.0.try_borrow_mut() {
            n.skip_if = Some(SkipIf { ports, raw });
        }
    }

    /// Ticks the node: checks `_skipIf`, fires pending halts before an asynchronous leaf
    /// starts, enforces "sync nodes never return Running", and records the state change.
    pub fn tick(&self, ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
        let mut n = self
            .0
            .try_borrow_mut()
            .map_err(|_| BtError::Logic("node ticked re-entrantly".into()))?;
        let kind = n.node.kind();
        let prev = n.state;
        if prev != NodeState::Running {
            if let Some(skip) = &n.skip_if
                && skip.ports.eval_bool(&skip.raw)?
            {
                let (uid, path, name) = (n.uid, n.path.clone(), n.name.clone());
                n.state = NodeState::Skipped;
                ctx.log
                    .record(ctx.clock.now(), uid, &path, &name, prev, NodeState::Skipped);
                ctx.log.count_tick(uid, Status::Skipped);
                return Ok(Status::Skipped);
            }
            if kind == NodeKind::Action {
                ctx.before_start();
            }
        }
        let status = n.node.tick(ctx)?;
        if status == Status::Running && kind.is_sync() {
            return Err(BtError::Logic(format!(
                "{} `{}` is synchronous but returned RUNNING",
                n.id, n.path
            )));
        }
        let new = NodeState::from(status);
        let (uid, path, name) = (n.uid, n.path.clone(), n.name.clone());
        n.state = new;
        drop(n);
        ctx.log.count_tick(uid, status);
        if new != prev {
            ctx.log
                .record(ctx.clock.now(), uid, &path, &name, prev, new);
        }
        Ok(status)
    }

    /// Halts the node if it is running (calling [`Node::halt`]), then resets it to idle.
    pub fn halt(&self, ctx: &mut TickCtx<'_>) {
        let Ok(mut n) = self.0.try_borrow_mut() else {
            tracing::error!("halt requested on a node that is being ticked; ignored");
            return;
        };
        let prev = n.state;
        if prev == NodeState::Running {
            n.node.halt(ctx);
            ctx.log.count_halt(n.uid);
        }
        if prev != NodeState::Idle {
            n.state = NodeState::Idle;
            let (uid, path, name) = (n.uid, n.path.clone(), n.name.clone());
            drop(n);
            ctx.log
                .record(ctx.clock.now(), uid, &path, &name, prev, NodeState::Idle);
        }
    }

    /// The node's current state (`Idle` if it is being ticked right now).
    pub fn state(&self) -> NodeState {
        self.0.try_borrow().map(|n| n.state).unwrap_or_default()
    }

    /// The instance name (`name` attribute, or the node ID).
    pub fn name(&self) -> String {
        self.0
            .try_borrow()
            .map(|n| n.name.clone())
            .unwrap_or_default()
    }

    /// The registration ID (`Sequence`, `NavigateTo`, ...).
    pub fn id(&self) -> String {
        self.0
            .try_borrow()
            .map(|n| n.id.clone())
            .unwrap_or_default()
    }

    /// The path from the root, `/`-separated instance names.
    pub fn path(&self) -> String {
        self.0
            .try_borrow()
            .map(|n| n.path.clone())
            .unwrap_or_default()
    }

    /// The unique ID within the tree (depth-first order).
    pub fn uid(&self) -> usize {
        self.0.try_borrow().map(|n| n.uid).unwrap_or(usize::MAX)
    }

    /// The node's category.
    pub fn kind(&self) -> NodeKind {
        self.0
            .try_borrow()
            .map(|n| n.node.kind())
            .unwrap_or(NodeKind::Action)
    }

    /// The node's children.
    pub fn children(&self) -> Vec<NodeRef> {
        self.0
            .try_borrow()
            .map(|n| n.node.children())
            .unwrap_or_default()
    }

    /// This node and all below it, depth first.
    pub fn descendants(&self) -> Vec<NodeRef> {
        let mut out = vec![self.clone()];
        let mut i = 0;
        while i < out.len() {
            let kids = out[i].children();
            out.splice(i + 1..i + 1, kids);
            i += 1;
        }
        out
    }
}

/// Halts every child that runs and resets all of them to idle (BT.CPP `resetChildren`).
pub(crate) fn reset_children(children: &[NodeRef], ctx: &mut TickCtx<'_>) {
    for c in children {
        c.halt(ctx);
    }
}
