//! Action and condition leaves: the stateful adapter (`on_start` / `on_running` /
//! `on_halted`) and closure-backed synchronous actions and conditions.

use super::{BtError, Node, NodeKind, Ports, Status, TickCtx};
use std::time::Duration;

/// An asynchronous action in three callbacks (BT.CPP `StatefulActionNode`).
///
/// `on_start` runs on the first tick after idle, `on_running` on later ticks while it returns
/// Running, `on_halted` only when halted while running (stop the robot there).
///
/// ```
/// use shelfbot::skills::bt::{StatefulAction, Stateful, Ports, Status, BtError, NodeRef, Tree, ManualClock};
/// use std::{rc::Rc, time::Duration};
/// struct Wait { left: u32 }
/// impl StatefulAction for Wait {
///     fn on_start(&mut self, _p: &Ports, _now: Duration) -> Result<Status, BtError> { self.left = 2; Ok(Status::Running) }
///     fn on_running(&mut self, _p: &Ports, _now: Duration) -> Result<Status, BtError> {
///         self.left -= 1;
///         Ok(if self.left == 0 { Status::Success } else { Status::Running })
///     }
///     fn on_halted(&mut self, _p: &Ports) {}
/// }
/// let node = Stateful::new(Wait { left: 0 }, Ports::default());
/// let mut tree = Tree::new(NodeRef::new(0, "W", "Wait", "W", Box::new(node)), Rc::new(ManualClock::default()));
/// assert_eq!(tree.tick_while_running(10).unwrap(), Status::Success);
/// ```
pub trait StatefulAction {
    /// First tick after idle.
    fn on_start(&mut self, ports: &Ports, now: Duration) -> Result<Status, BtError>;
    /// Later ticks while running.
    fn on_running(&mut self, ports: &Ports, now: Duration) -> Result<Status, BtError>;
    /// Halted while running: stop what was started.
    fn on_halted(&mut self, ports: &Ports);
}

/// The [`Node`] adapter over a [`StatefulAction`]: tick and halt are fixed here, so the
/// callbacks are always called in a legal order.
pub struct Stateful<A> {
    action: A,
    ports: Ports,
    running: bool,
}

impl<A: StatefulAction> Stateful<A> {
    /// Wraps `action` with its ports.
    pub fn new(action: A, ports: Ports) -> Self {
        Stateful {
            action,
            ports,
            running: false,
        }
    }
    /// The wrapped action.
    pub fn action(&self) -> &A {
        &self.action
    }
}

impl<A: StatefulAction> Node for Stateful<A> {
    fn kind(&self) -> NodeKind {
        NodeKind::Action
    }
    fn tick(&mut self, ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
        let now = ctx.now();
        let r = if self.running {
            self.action.on_running(&self.ports, now)
        } else {
            self.action.on_start(&self.ports, now)
        };
        // An error ends the action: it is not running any more.
        self.running = matches!(r, Ok(Status::Running));
        r
    }
    fn halt(&mut self, _ctx: &mut TickCtx<'_>) {
        if self.running {
            self.action.on_halted(&self.ports);
            self.running = false;
        }
    }
}

type SyncFn = Box<dyn FnMut(&Ports) -> Result<Status, BtError>>;
type CondFn = Box<dyn FnMut(&Ports) -> Result<bool, BtError>>;

/// A synchronous action from a closure: never Running (returning Running is a logic error).
///
/// ```
/// use shelfbot::skills::bt::{SyncAction, Ports, Status, NodeRef, Tree, ManualClock};
/// use std::rc::Rc;
/// let a = SyncAction::new(Ports::default(), |_p| Ok(Status::Success));
/// let mut t = Tree::new(NodeRef::new(0, "A", "A", "A", Box::new(a)), Rc::new(ManualClock::default()));
/// assert_eq!(t.tick_once().unwrap(), Status::Success);
/// ```
pub struct SyncAction {
    f: SyncFn,
    ports: Ports,
}

impl SyncAction {
    /// Wraps `f`.
    pub fn new(ports: Ports, f: impl FnMut(&Ports) -> Result<Status, BtError> + 'static) -> Self {
        SyncAction {
            f: Box::new(f),
            ports,
        }
    }
}

impl Node for SyncAction {
    fn kind(&self) -> NodeKind {
        NodeKind::SyncAction
    }
    fn tick(&mut self, _ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
        (self.f)(&self.ports)
    }
    fn halt(&mut self, _ctx: &mut TickCtx<'_>) {}
}

/// A condition from a closure: true → Success, false → Failure.
///
/// ```
/// use shelfbot::skills::bt::{Condition, Ports, Status, NodeRef, Tree, ManualClock};
/// use std::rc::Rc;
/// let c = Condition::new(Ports::default(), |_p| Ok(false));
/// let mut t = Tree::new(NodeRef::new(0, "C", "C", "C", Box::new(c)), Rc::new(ManualClock::default()));
/// assert_eq!(t.tick_once().unwrap(), Status::Failure);
/// ```
pub struct Condition {
    f: CondFn,
    ports: Ports,
}

impl Condition {
    /// Wraps `f`.
    pub fn new(ports: Ports, f: impl FnMut(&Ports) -> Result<bool, BtError> + 'static) -> Self {
        Condition {
            f: Box::new(f),
            ports,
        }
    }
}

impl Node for Condition {
    fn kind(&self) -> NodeKind {
        NodeKind::Condition
    }
    fn tick(&mut self, _ctx: &mut TickCtx<'_>) -> Result<Status, BtError> {
        Ok(if (self.f)(&self.ports)? {
            Status::Success
        } else {
            Status::Failure
        })
    }
    fn halt(&mut self, _ctx: &mut TickCtx<'_>) {}
}
