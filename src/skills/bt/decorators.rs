//! Decorators: one child, changed result or timing; and SubTree.
//!
//! May depend on: skills::bt (the node trait, ports).

use super::{BtError, Node, NodeKind, NodeRef, PortType, Ports, Status, TickCtx};
use std::time::Duration;

/// A decorator parameter: a fixed value, or a port read when the node starts (so
/// `num_attempts="{tries}"` can refer to a key that is set only at run time).
///
/// ```
/// use shelfbot::skills::bt::{Param, Ports, Blackboard};
/// let bb = Blackboard::new();
/// let p: Param<i64> = Param::port(Ports::new([("n".into(), "{k}".into())].into(), bb.clone()), "n");
/// assert!(p.get().is_err());
/// bb.set_named("k", 3i64);
/// assert_eq!(p.get().unwrap(), 3);
/// assert_eq!(Param::from(4i64).get().unwrap(), 4);
/// ```
#[derive(Debug, Clone)]
pub enum Param<T> {
    /// A fixed value.
    Value(T),
    /// A port of the node, read on use.
    Port(Ports, String),
}

impl<T: PortType> Param<T> {
    /// A port-backed parameter.
    pub fn port(ports: Ports, name: &str) -> Self {
        Param::Port(ports, name.to_string())
    }
    /// The value now.
    pub fn get(&self) -> Result<T, BtError> {
        match self {
            Param::Value(v) => Ok(v.clone()),
            Param::Port(p, n) => p.get(n),
        }
    }
}

impl<T> From<T> for Param<T> {
    fn from(v: T) -> Self {
        Param::Value(v)
    }
}

macro_rules! one_child {
    () => {
        fn kind(&self) -> NodeKind {
            NodeKind::Decorator
        }
        fn children(&self) -> Vec<NodeRef> {
            vec![self.child.clone()]
        }
    };
}

/// A decorator that maps the completed status of its one child (halting it then); Running
/// and Skipped pass through unless the map changes them.
macro_rules! status_decorator {
    ($(#[$doc:meta])* $name:ident, $new_doc:literal, $map:expr) => {
        $(#[$doc])*
        pub struct $name {
            child: NodeRef,
        }

        impl $name {
            #[doc = $new_doc]
            pub fn new(child: NodeRef) -> Self {
                $name { child }
            }
        }

        impl Node for $name {
            one_child!();
            fn tick(&mut self, ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
                let s = self.child.tick(ctx)?;
                if s.is_completed() {
                    self.child.halt(ctx);
                }
                let map: fn(Status) -> Status = $map;
                Ok(map(s))
            }
            fn halt(&mut self, ctx: &mut TickCtx<'_>) {
                self.child.halt(ctx);
            }
        }
    };
}

status_decorator!(
/// Success ↔ Failure; Running and Skipped pass through.
///
/// ```
/// use shelfbot::skills::bt::{Inverter, NodeRef, Status, Tree, ManualClock, testing::Scripted};
/// use std::rc::Rc;
/// let c = NodeRef::new(1, "A", "Scripted", "I/A", Box::new(Scripted::new([Status::Failure])));
/// let root = NodeRef::new(0, "I", "Inverter", "I", Box::new(Inverter::new(c)));
/// assert_eq!(Tree::new(root, Rc::new(ManualClock::default())).tick_once().unwrap(), Status::Success);
/// ```
    Inverter,
    "Inverts `child`.",
    |s| match s {
        Status::Success => Status::Failure,
        Status::Failure => Status::Success,
        other => other,
    }
);

status_decorator!(
/// Success or Failure of the child become Success.
///
/// ```
/// use shelfbot::skills::bt::{ForceSuccess, NodeRef, Status, Tree, ManualClock, testing::Scripted};
/// use std::rc::Rc;
/// let c = NodeRef::new(1, "A", "Scripted", "F/A", Box::new(Scripted::new([Status::Failure])));
/// let root = NodeRef::new(0, "F", "ForceSuccess", "F", Box::new(ForceSuccess::new(c)));
/// assert_eq!(Tree::new(root, Rc::new(ManualClock::default())).tick_once().unwrap(), Status::Success);
/// ```
    ForceSuccess,
    "Forces `child` to succeed.",
    |s| match s {
        Status::Success | Status::Failure => Status::Success,
        other => other,
    }
);

status_decorator!(
/// Success or Failure of the child become Failure.
///
/// ```
/// use shelfbot::skills::bt::{ForceFailure, NodeRef, Status, Tree, ManualClock, testing::Scripted};
/// use std::rc::Rc;
/// let c = NodeRef::new(1, "A", "Scripted", "F/A", Box::new(Scripted::new([Status::Success])));
/// let root = NodeRef::new(0, "F", "ForceFailure", "F", Box::new(ForceFailure::new(c)));
/// assert_eq!(Tree::new(root, Rc::new(ManualClock::default())).tick_once().unwrap(), Status::Failure);
/// ```
    ForceFailure,
    "Forces `child` to fail.",
    |s| match s {
        Status::Success | Status::Failure => Status::Failure,
        other => other,
    }
);

/// Retries a failing child up to `n` attempts in all (`-1`: forever). Between attempts it
/// returns Running (one attempt per tick), so a retry loop never blocks a tick.
///
/// ```
/// use shelfbot::skills::bt::{RetryUntilSuccessful, NodeRef, Status, Tree, ManualClock, testing::Scripted};
/// use std::rc::Rc;
/// let c = NodeRef::new(1, "A", "Scripted", "R/A", Box::new(Scripted::new([Status::Failure, Status::Success])));
/// let root = NodeRef::new(0, "R", "RetryUntilSuccessful", "R", Box::new(RetryUntilSuccessful::new(c, 3)));
/// let mut tree = Tree::new(root, Rc::new(ManualClock::default()));
/// assert_eq!(tree.tick_once().unwrap(), Status::Running);
/// assert_eq!(tree.tick_once().unwrap(), Status::Success);
/// ```
pub struct RetryUntilSuccessful {
    child: NodeRef,
    attempts: Param<i64>,
    failed: i64,
}

impl RetryUntilSuccessful {
    /// Retries `child`, `attempts` tries in all.
    pub fn new(child: NodeRef, attempts: impl Into<Param<i64>>) -> Self {
        RetryUntilSuccessful {
            child,
            attempts: attempts.into(),
            failed: 0,
        }
    }
}

impl Node for RetryUntilSuccessful {
    one_child!();
    fn tick(&mut self, ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
        let s = self.child.tick(ctx)?;
        match s {
            Status::Running => Ok(Status::Running),
            Status::Success | Status::Skipped => {
                self.child.halt(ctx);
                self.failed = 0;
                Ok(s)
            }
            Status::Failure => {
                self.child.halt(ctx);
                self.failed += 1;
                let attempts = self.attempts.get()?;
                if attempts >= 0 && self.failed >= attempts {
                    self.failed = 0;
                    Ok(Status::Failure)
                } else {
                    Ok(Status::Running)
                }
            }
        }
    }
    fn halt(&mut self, ctx: &mut TickCtx<'_>) {
        self.child.halt(ctx);
        self.failed = 0;
    }
}

/// Runs a child `n` times in a row while it succeeds (`-1`: forever); fails at once when it
/// fails. Between cycles it returns Running (one cycle per tick at most).
///
/// ```
/// use shelfbot::skills::bt::{Repeat, NodeRef, Status, Tree, ManualClock, testing::Scripted};
/// use std::rc::Rc;
/// let c = Scripted::new([Status::Success]);
/// let h = c.handle();
/// let c = NodeRef::new(1, "A", "Scripted", "R/A", Box::new(c));
/// let root = NodeRef::new(0, "R", "Repeat", "R", Box::new(Repeat::new(c, 3)));
/// let mut tree = Tree::new(root, Rc::new(ManualClock::default()));
/// assert_eq!(tree.tick_while_running(10).unwrap(), Status::Success);
/// assert_eq!(h.ticks(), 3);
/// ```
pub struct Repeat {
    child: NodeRef,
    cycles: Param<i64>,
    done: i64,
}

impl Repeat {
    /// Repeats `child` `cycles` times.
    pub fn new(child: NodeRef, cycles: impl Into<Param<i64>>) -> Self {
        Repeat {
            child,
            cycles: cycles.into(),
            done: 0,
        }
    }
}

impl Node for Repeat {
    one_child!();
    fn tick(&mut self, ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
        let cycles = self.cycles.get()?;
        if cycles == 0 {
            return Ok(Status::Success);
        }
        let s = self.child.tick(ctx)?;
        match s {
            Status::Running => Ok(Status::Running),
            Status::Failure => {
                self.child.halt(ctx);
                self.done = 0;
                Ok(Status::Failure)
            }
            Status::Success | Status::Skipped => {
                self.child.halt(ctx);
                self.done += 1;
                if cycles >= 0 && self.done >= cycles {
                    self.done = 0;
                    Ok(if s == Status::Skipped {
                        Status::Skipped
                    } else {
                        Status::Success
                    })
                } else {
                    Ok(Status::Running)
                }
            }
        }
    }
    fn halt(&mut self, ctx: &mut TickCtx<'_>) {
        self.child.halt(ctx);
        self.done = 0;
    }
}

/// Fails (halting the child) when the child has not finished `d` after it started, as read
/// from the injected clock on each tick.
///
/// ```
/// use shelfbot::skills::bt::{Timeout, NodeRef, Status, Tree, ManualClock, testing::Scripted};
/// use std::{rc::Rc, time::Duration};
/// let c = Scripted::new([Status::Running]);
/// let h = c.handle();
/// let c = NodeRef::new(1, "A", "Scripted", "T/A", Box::new(c));
/// let root = NodeRef::new(0, "T", "Timeout", "T", Box::new(Timeout::new(c, Duration::from_millis(100))));
/// let clock = Rc::new(ManualClock::default());
/// let mut tree = Tree::new(root, clock.clone());
/// assert_eq!(tree.tick_once().unwrap(), Status::Running);
/// clock.advance(Duration::from_millis(100));
/// assert_eq!(tree.tick_once().unwrap(), Status::Failure);
/// assert_eq!(h.halts(), 1);
/// ```
pub struct Timeout {
    child: NodeRef,
    limit: Param<Duration>,
    deadline: Option<Duration>,
}

impl Timeout {
    /// Limits `child` to `limit`.
    pub fn new(child: NodeRef, limit: impl Into<Param<Duration>>) -> Self {
        Timeout {
            child,
            limit: limit.into(),
            deadline: None,
        }
    }
}

impl Node for Timeout {
    one_child!();
    fn tick(&mut self, ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
        let now = ctx.now();
        let deadline = match self.deadline {
            Some(d) => d,
            None => {
                let d = now.saturating_add(self.limit.get()?);
                self.deadline = Some(d);
                d
            }
        };
        if now >= deadline && self.child.state() == super::NodeState::Running {
            self.child.halt(ctx);
            self.deadline = None;
            return Ok(Status::Failure);
        }
        let s = self.child.tick(ctx)?;
        if s.is_completed() {
            self.child.halt(ctx);
            self.deadline = None;
        }
        Ok(s)
    }
    fn halt(&mut self, ctx: &mut TickCtx<'_>) {
        self.child.halt(ctx);
        self.deadline = None;
    }
}

/// Waits `d` (on the injected clock) before ticking the child for the first time.
///
/// ```
/// use shelfbot::skills::bt::{Delay, NodeRef, Status, Tree, ManualClock, testing::Scripted};
/// use std::{rc::Rc, time::Duration};
/// let c = NodeRef::new(1, "A", "Scripted", "D/A", Box::new(Scripted::new([Status::Success])));
/// let root = NodeRef::new(0, "D", "Delay", "D", Box::new(Delay::new(c, Duration::from_millis(50))));
/// let clock = Rc::new(ManualClock::default());
/// let mut tree = Tree::new(root, clock.clone());
/// assert_eq!(tree.tick_once().unwrap(), Status::Running);
/// clock.advance(Duration::from_millis(50));
/// assert_eq!(tree.tick_once().unwrap(), Status::Success);
/// ```
pub struct Delay {
    child: NodeRef,
    delay: Param<Duration>,
    until: Option<Duration>,
    passed: bool,
}

impl Delay {
    /// Delays `child` by `delay`.
    pub fn new(child: NodeRef, delay: impl Into<Param<Duration>>) -> Self {
        Delay {
            child,
            delay: delay.into(),
            until: None,
            passed: false,
        }
    }
}

impl Node for Delay {
    one_child!();
    fn tick(&mut self, ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
        let now = ctx.now();
        if !self.passed {
            let until = match self.until {
                Some(u) => u,
                None => {
                    let u = now.saturating_add(self.delay.get()?);
                    self.until = Some(u);
                    u
                }
            };
            if now < until {
                return Ok(Status::Running);
            }
            self.passed = true;
        }
        let s = self.child.tick(ctx)?;
        if s.is_completed() {
            self.child.halt(ctx);
            self.until = None;
            self.passed = false;
        }
        Ok(s)
    }
    fn halt(&mut self, ctx: &mut TickCtx<'_>) {
        self.child.halt(ctx);
        self.until = None;
        self.passed = false;
    }
}

/// Runs the child to completion once; afterwards returns Skipped (`then_skip`, the default)
/// or the remembered result.
///
/// ```
/// use shelfbot::skills::bt::{RunOnce, NodeRef, Status, Tree, ManualClock, testing::Scripted};
/// use std::rc::Rc;
/// let c = NodeRef::new(1, "A", "Scripted", "O/A", Box::new(Scripted::new([Status::Success])));
/// let root = NodeRef::new(0, "O", "RunOnce", "O", Box::new(RunOnce::new(c, true)));
/// let mut tree = Tree::new(root, Rc::new(ManualClock::default()));
/// assert_eq!(tree.tick_once().unwrap(), Status::Success);
/// assert_eq!(tree.tick_once().unwrap(), Status::Skipped);
/// ```
pub struct RunOnce {
    child: NodeRef,
    then_skip: bool,
    result: Option<Status>,
}

impl RunOnce {
    /// Runs `child` once.
    pub fn new(child: NodeRef, then_skip: bool) -> Self {
        RunOnce {
            child,
            then_skip,
            result: None,
        }
    }
}

impl Node for RunOnce {
    one_child!();
    fn tick(&mut self, ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
        if let Some(r) = self.result {
            return Ok(if self.then_skip { Status::Skipped } else { r });
        }
        let s = self.child.tick(ctx)?;
        if s.is_completed() {
            self.child.halt(ctx);
            self.result = Some(s);
        }
        Ok(s)
    }
    fn halt(&mut self, ctx: &mut TickCtx<'_>) {
        self.child.halt(ctx);
    }
}

/// A tree included by ID, with its own (remapped) blackboard scope; the factory builds it.
///
/// ```
/// use shelfbot::skills::bt::{SubTree, NodeRef, Status, Tree, ManualClock, testing::Scripted};
/// use std::rc::Rc;
/// let inner = NodeRef::new(1, "A", "Scripted", "S/A", Box::new(Scripted::new([Status::Success])));
/// let root = NodeRef::new(0, "S", "SubTree", "S", Box::new(SubTree::new("Inner", inner)));
/// assert_eq!(Tree::new(root, Rc::new(ManualClock::default())).tick_once().unwrap(), Status::Success);
/// ```
pub struct SubTree {
    tree_id: String,
    child: NodeRef,
}

impl SubTree {
    /// Wraps the root of tree `tree_id`.
    pub fn new(tree_id: &str, root: NodeRef) -> Self {
        SubTree {
            tree_id: tree_id.to_string(),
            child: root,
        }
    }
    /// The included tree's ID.
    pub fn tree_id(&self) -> &str {
        &self.tree_id
    }
}

impl Node for SubTree {
    fn kind(&self) -> NodeKind {
        NodeKind::SubTree
    }
    fn children(&self) -> Vec<NodeRef> {
        vec![self.child.clone()]
    }
    fn tick(&mut self, ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
        let s = self.child.tick(ctx)?;
        if s.is_completed() {
            self.child.halt(ctx);
        }
        Ok(s)
    }
    fn halt(&mut self, ctx: &mut TickCtx<'_>) {
        self.child.halt(ctx);
    }
}
