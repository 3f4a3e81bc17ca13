//! The injected clock.

use std::cell::Cell;
use std::time::{Duration, Instant};

/// A source of time since an epoch. Trees read time only through this trait, so a
/// [`ManualClock`] makes every run deterministic.
///
/// ```
/// use shelfbot::skills::bt::{Clock, ManualClock};
/// use std::time::Duration;
/// let c = ManualClock::default();
/// c.advance(Duration::from_millis(5));
/// assert_eq!(c.now(), Duration::from_millis(5));
/// ```
pub trait Clock {
    /// Time since the clock's epoch.
    fn now(&self) -> Duration;
}

/// A clock that moves only when told to.
#[derive(Debug, Default)]
pub struct ManualClock {
    now: Cell<Duration>,
}

impl ManualClock {
    /// A clock at `t`.
    pub fn at(t: Duration) -> Self {
        ManualClock { now: Cell::new(t) }
    }
    /// Moves the clock forward by `dt`.
    pub fn advance(&self, dt: Duration) {
        self.now.set(self.now.get().saturating_add(dt));
    }
    /// Sets the time (may go backwards; nodes treat that as "no time passed").
    pub fn set(&self, t: Duration) {
        self.now.set(t);
    }
}

impl Clock for ManualClock {
    fn now(&self) -> Duration {
        self.now.get()
    }
}

/// Wall-clock time since the clock was created.
///
/// ```
/// use shelfbot::skills::bt::{Clock, SystemClock};
/// let c = SystemClock::new();
/// assert!(c.now().as_secs() < 5);
/// ```
#[derive(Debug)]
pub struct SystemClock {
    epoch: Instant,
}

impl SystemClock {
    /// A clock whose epoch is now.
    pub fn new() -> Self {
        SystemClock {
            epoch: Instant::now(),
        }
    }
}

impl Default for SystemClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for SystemClock {
    fn now(&self) -> Duration {
        self.epoch.elapsed()
    }
}
