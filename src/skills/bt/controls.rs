//! Control nodes: sequences, fallbacks, parallel.
//!
//! May depend on: skills::bt (the node trait).

use super::{reset_children, BtError, Node, NodeKind, NodeRef, NodeState, Status, TickCtx};

/// Ticks children in order; a running child is resumed on the next tick (the children before
/// it are not ticked again); the first failure resets all and fails; all successes succeed.
///
/// ```
/// use shelfbot::skills::bt::{Sequence, NodeRef, Status, Tree, ManualClock, testing::Scripted};
/// use std::rc::Rc;
/// let a = NodeRef::new(1, "A", "Scripted", "S/A", Box::new(Scripted::new([Status::Success])));
/// let b = NodeRef::new(2, "B", "Scripted", "S/B", Box::new(Scripted::new([Status::Running, Status::Success])));
/// let root = NodeRef::new(0, "S", "Sequence", "S", Box::new(Sequence::new(vec![a, b])));
/// let mut tree = Tree::new(root, Rc::new(ManualClock::default()));
/// assert_eq!(tree.tick_once().unwrap(), Status::Running);
/// assert_eq!(tree.tick_once().unwrap(), Status::Success);
/// ```
pub struct Sequence(InOrder);

impl Sequence {
    /// A sequence over `children`.
    pub fn new(children: Vec<NodeRef>) -> Self {
        Sequence(InOrder::new(children, Status::Failure))
    }
}

/// Shared body of [`Sequence`] and [`Fallback`]: children in order, a running one resumed on
/// the next tick; the first child that ends with `stop_on` (`Failure` for a sequence,
/// `Success` for a fallback) resets all (with `memory`, only from it on, keeping the index)
/// and ends the node with it; all children past it end the node with the other outcome;
/// all skipped, skipped.
struct InOrder {
    children: Vec<NodeRef>,
    index: usize,
    memory: bool,
    all_skipped: bool,
    stop_on: Status,
}

impl InOrder {
    fn new(children: Vec<NodeRef>, stop_on: Status) -> Self {
        InOrder {
            children,
            index: 0,
            memory: false,
            all_skipped: true,
            stop_on,
        }
    }

    fn tick(&mut self, ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
        if self.index == 0 {
            self.all_skipped = true;
        }
        while self.index < self.children.len() {
            let child = &self.children[self.index];
            match child.tick(ctx)? {
                Status::Running => {
                    self.all_skipped = false;
                    return Ok(Status::Running);
                }
                Status::Skipped => {
                    self.index += 1;
                }
                s if s == self.stop_on => {
                    if self.memory {
                        // Halt from the stopping child on; keep the index to retry it.
                        reset_children(&self.children[self.index..], ctx);
                    } else {
                        reset_children(&self.children, ctx);
                        self.index = 0;
                    }
                    return Ok(s);
                }
                _ => {
                    self.all_skipped = false;
                    self.index += 1;
                }
            }
        }
        reset_children(&self.children, ctx);
        self.index = 0;
        Ok(if self.all_skipped && !self.children.is_empty() {
            Status::Skipped
        } else if self.stop_on == Status::Failure {
            Status::Success
        } else {
            Status::Failure
        })
    }

    fn halt(&mut self, ctx: &mut TickCtx<'_>) {
        reset_children(&self.children, ctx);
        self.index = 0;
    }
}

/// Like [`Sequence`], but a failure keeps the index: the next tick retries the failed child
/// instead of starting over (BT.CPP `SequenceWithMemory`).
///
/// ```
/// use shelfbot::skills::bt::{SequenceWithMemory, NodeRef, Status, Tree, ManualClock, testing::Scripted};
/// use std::rc::Rc;
/// let a = Scripted::new([Status::Success]);
/// let a_ticks = a.handle();
/// let a = NodeRef::new(1, "A", "Scripted", "S/A", Box::new(a));
/// let b = NodeRef::new(2, "B", "Scripted", "S/B", Box::new(Scripted::new([Status::Failure, Status::Success])));
/// let root = NodeRef::new(0, "S", "SequenceWithMemory", "S", Box::new(SequenceWithMemory::new(vec![a, b])));
/// let mut tree = Tree::new(root, Rc::new(ManualClock::default()));
/// assert_eq!(tree.tick_once().unwrap(), Status::Failure);
/// assert_eq!(tree.tick_once().unwrap(), Status::Success);
/// assert_eq!(a_ticks.ticks(), 1);
/// ```
pub struct SequenceWithMemory(InOrder);

impl SequenceWithMemory {
    /// A sequence with memory over `children`.
    pub fn new(children: Vec<NodeRef>) -> Self {
        let mut s = InOrder::new(children, Status::Failure);
        s.memory = true;
        SequenceWithMemory(s)
    }
}

/// The [`Node`] of a control whose body (an [`InOrder`], a [`Reactive`]) is its one field.
macro_rules! control_node {
    ($name:ident) => {
        impl Node for $name {
            fn kind(&self) -> NodeKind {
                NodeKind::Control
            }
            fn tick(&mut self, ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
                self.0.tick(ctx)
            }
            fn halt(&mut self, ctx: &mut TickCtx<'_>) {
                self.0.halt(ctx)
            }
            fn children(&self) -> Vec<NodeRef> {
                self.0.children.clone()
            }
        }
    };
}

control_node!(Sequence);

control_node!(SequenceWithMemory);

/// Ticks children in order; a running child is halted and restarted only if something before
/// it changes. The first failure resets all and fails; all successes succeed.
///
/// ```
/// use shelfbot::skills::bt::{Fallback, NodeRef, Status, Tree, ManualClock, testing::Scripted};
/// use std::rc::Rc;
/// let a = NodeRef::new(1, "A", "Scripted", "F/A", Box::new(Scripted::new([Status::Failure])));
/// let b = NodeRef::new(2, "B", "Scripted", "F/B", Box::new(Scripted::new([Status::Success])));
/// let root = NodeRef::new(0, "F", "Fallback", "F", Box::new(Fallback::new(vec![a, b])));
/// let mut tree = Tree::new(root, Rc::new(ManualClock::default()));
/// assert_eq!(tree.tick_once().unwrap(), Status::Success);
/// ```
pub struct Fallback(InOrder);

impl Fallback {
    /// A fallback over `children`.
    pub fn new(children: Vec<NodeRef>) -> Self {
        Fallback(InOrder::new(children, Status::Success))
    }
}

control_node!(Fallback);

/// Shared body of the reactive nodes: every tick starts at the first child; `stop_on` is the
/// status that ends the node early (`Failure` for a sequence, `Success` for a fallback).
///
/// Halt before start: while a child `j` runs and child `i != j` is ticked, `j` is a pending
/// halt in the context, so the first asynchronous action that starts inside `i` halts `j`
/// first. If `i` then runs, `j` is halted (if it still runs) and `i` becomes the running child.
struct Reactive {
    children: Vec<NodeRef>,
    running: Option<usize>,
    stop_on: Status,
    name: &'static str,
}

impl Reactive {
    /// A tick; a logic error names the node.
    fn tick(&mut self, ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
        self.tick_children(ctx).map_err(|e| match e {
            BtError::Logic(m) => BtError::Logic(format!("[{}] {m}", self.name)),
            other => other,
        })
    }

    fn tick_children(&mut self, ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
        let mut all_skipped = true;
        for i in 0..self.children.len() {
            let pending = match self.running {
                Some(j) if j != i => {
                    let r = self.children[j].clone();
                    ctx.push_pending_halt(r.clone());
                    Some(r)
                }
                _ => None,
            };
            let result = self.children[i].tick(ctx);
            if let Some(r) = &pending
                && !ctx.take_pending_halt(r)
            {
                // Something started inside child i and halted the running child.
                self.running = None;
            }
            let status = result?;
            if status != Status::Skipped {
                all_skipped = false;
            }
            match status {
                Status::Running => {
                    for (k, c) in self.children.iter().enumerate() {
                        if k != i {
                            c.halt(ctx);
                        }
                    }
                    debug_assert!(self
                        .children
                        .iter()
                        .enumerate()
                        .all(|(k, c)| k == i || c.state() != NodeState::Running));
                    self.running = Some(i);
                    return Ok(Status::Running);
                }
                Status::Skipped => {
                    self.children[i].halt(ctx);
                }
                s if s == self.stop_on => {
                    reset_children(&self.children, ctx);
                    self.running = None;
                    return Ok(s);
                }
                _ => {}
            }
        }
        reset_children(&self.children, ctx);
        self.running = None;
        if all_skipped && !self.children.is_empty() {
            return Ok(Status::Skipped);
        }
        Ok(match self.stop_on {
            Status::Failure => Status::Success,
            _ => Status::Failure,
        })
    }

    fn halt(&mut self, ctx: &mut TickCtx<'_>) {
        reset_children(&self.children, ctx);
        self.running = None;
    }
}

/// A sequence that re-ticks every child from the first on every tick, so conditions before a
/// running action are re-checked; a failing condition halts the running action.
///
/// Only one child runs at a time, and a running child is always halted *before* another
/// asynchronous action starts (BT.CPP issue #1031).
///
/// ```
/// use shelfbot::skills::bt::{ReactiveSequence, NodeRef, Status, Tree, ManualClock, testing::Scripted};
/// use std::rc::Rc;
/// let cond = NodeRef::new(1, "C", "Scripted", "R/C", Box::new(Scripted::condition([Status::Success, Status::Failure])));
/// let act = Scripted::new([Status::Running]);
/// let h = act.handle();
/// let act = NodeRef::new(2, "A", "Scripted", "R/A", Box::new(act));
/// let root = NodeRef::new(0, "R", "ReactiveSequence", "R", Box::new(ReactiveSequence::new(vec![cond, act])));
/// let mut tree = Tree::new(root, Rc::new(ManualClock::default()));
/// assert_eq!(tree.tick_once().unwrap(), Status::Running);
/// assert_eq!(tree.tick_once().unwrap(), Status::Failure);
/// assert_eq!(h.halts(), 1);
/// ```
pub struct ReactiveSequence(Reactive);

impl ReactiveSequence {
    /// A reactive sequence over `children`.
    pub fn new(children: Vec<NodeRef>) -> Self {
        ReactiveSequence(Reactive {
            children,
            running: None,
            stop_on: Status::Failure,
            name: "ReactiveSequence",
        })
    }
}

/// A fallback that re-ticks every child from the first on every tick: a higher-priority child
/// that succeeds halts the running lower-priority one.
///
/// ```
/// use shelfbot::skills::bt::{ReactiveFallback, NodeRef, Status, Tree, ManualClock, testing::Scripted};
/// use std::rc::Rc;
/// let cond = NodeRef::new(1, "C", "Scripted", "R/C", Box::new(Scripted::condition([Status::Failure, Status::Success])));
/// let act = NodeRef::new(2, "A", "Scripted", "R/A", Box::new(Scripted::new([Status::Running])));
/// let root = NodeRef::new(0, "R", "ReactiveFallback", "R", Box::new(ReactiveFallback::new(vec![cond, act])));
/// let mut tree = Tree::new(root, Rc::new(ManualClock::default()));
/// assert_eq!(tree.tick_once().unwrap(), Status::Running);
/// assert_eq!(tree.tick_once().unwrap(), Status::Success);
/// ```
pub struct ReactiveFallback(Reactive);

impl ReactiveFallback {
    /// A reactive fallback over `children`.
    pub fn new(children: Vec<NodeRef>) -> Self {
        ReactiveFallback(Reactive {
            children,
            running: None,
            stop_on: Status::Success,
            name: "ReactiveFallback",
        })
    }
}

control_node!(ReactiveSequence);
control_node!(ReactiveFallback);

/// Ticks all children every tick (those not finished yet); succeeds when `success_count`
/// children succeeded, fails when `failure_count` failed or success became impossible.
/// Negative thresholds count from the number of children (`-1` = all), as in BT.CPP.
///
/// ```
/// use shelfbot::skills::bt::{Parallel, NodeRef, Status, Tree, ManualClock, testing::Scripted};
/// use std::rc::Rc;
/// let a = NodeRef::new(1, "A", "Scripted", "P/A", Box::new(Scripted::new([Status::Success])));
/// let b = NodeRef::new(2, "B", "Scripted", "P/B", Box::new(Scripted::new([Status::Running, Status::Success])));
/// let root = NodeRef::new(0, "P", "Parallel", "P", Box::new(Parallel::new(vec![a, b], -1, 1)));
/// let mut tree = Tree::new(root, Rc::new(ManualClock::default()));
/// assert_eq!(tree.tick_once().unwrap(), Status::Running);
/// assert_eq!(tree.tick_once().unwrap(), Status::Success);
/// ```
pub struct Parallel {
    children: Vec<NodeRef>,
    success_count: i64,
    failure_count: i64,
    done: Vec<Option<Status>>,
}

impl Parallel {
    /// A parallel node with thresholds (negative: `n + 1 + value`).
    pub fn new(children: Vec<NodeRef>, success_count: i64, failure_count: i64) -> Self {
        let n = children.len();
        Parallel {
            children,
            success_count,
            failure_count,
            done: vec![None; n],
        }
    }

    fn threshold(&self, v: i64) -> usize {
        let n = self.children.len() as i64;
        let t = if v < 0 { n + 1 + v } else { v };
        t.clamp(0, n) as usize
    }

    fn finish(&mut self, ctx: &mut TickCtx<'_>, s: Status) -> Status {
        reset_children(&self.children, ctx);
        self.done.iter_mut().for_each(|d| *d = None);
        s
    }
}

impl Node for Parallel {
    fn kind(&self) -> NodeKind {
        NodeKind::Control
    }

    fn tick(&mut self, ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
        let n = self.children.len();
        let need_success = self.threshold(self.success_count);
        let need_failure = self.threshold(self.failure_count).max(1);
        for i in 0..n {
            if self.done[i].is_some() {
                continue;
            }
            let s = self.children[i].tick(ctx)?;
            if s.is_completed() {
                self.done[i] = Some(s);
            }
        }
        let successes = self
            .done
            .iter()
            .filter(|d| **d == Some(Status::Success))
            .count();
        let failures = self
            .done
            .iter()
            .filter(|d| **d == Some(Status::Failure))
            .count();
        let skipped = self
            .done
            .iter()
            .filter(|d| **d == Some(Status::Skipped))
            .count();
        let available = n - skipped;
        let need_success = need_success.min(available);
        if skipped == n && n > 0 {
            return Ok(self.finish(ctx, Status::Skipped));
        }
        if successes >= need_success {
            return Ok(self.finish(ctx, Status::Success));
        }
        if failures >= need_failure || available - failures < need_success {
            return Ok(self.finish(ctx, Status::Failure));
        }
        Ok(Status::Running)
    }

    fn halt(&mut self, ctx: &mut TickCtx<'_>) {
        self.finish(ctx, Status::Failure);
    }

    fn children(&self) -> Vec<NodeRef> {
        self.children.clone()
    }
}
