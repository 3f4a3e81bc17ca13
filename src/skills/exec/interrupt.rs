//! A request to stop a run: raised by an operator's signal (SIGINT, SIGTERM) from any thread,
//! or at a given robot time (a deterministic "kill" for tests, on the mock's injected clock).

use std::sync::{Arc, Mutex};

/// A shared stop request, checked by the executor before every action and between ticks.
///
/// Cloning shares it: raise it on one clone (a signal thread), see it on another (the
/// executor's skills). The first reason raised wins.
///
/// ```
/// use shelfbot::skills::exec::Interrupt;
/// let stop = Interrupt::default();
/// let seen_by_skills = stop.clone();
/// assert_eq!(seen_by_skills.check(0.0), None);
/// stop.raise("SIGINT");
/// stop.raise("SIGTERM"); // the first reason stands
/// assert_eq!(seen_by_skills.check(0.0).as_deref(), Some("SIGINT"));
///
/// // at a robot time: raised once the robot's clock reaches 2.5 s
/// let at = Interrupt::at_robot_time(2.5, "kill");
/// assert_eq!(at.check(2.4), None);
/// assert_eq!(at.check(2.5).as_deref(), Some("kill"));
/// assert_eq!(at.check(0.0).as_deref(), Some("kill"));
/// ```
#[derive(Debug, Clone, Default)]
pub struct Interrupt {
    inner: Arc<Mutex<State>>,
}

#[derive(Debug, Default)]
struct State {
    reason: Option<String>,
    at: Option<(f64, String)>,
}

impl Interrupt {
    /// An interrupt that raises itself with `reason` once the robot's clock reaches `time`
    /// (seconds, as [`super::SkillSet::time`] reports it).
    pub fn at_robot_time(time: f64, reason: &str) -> Self {
        let i = Interrupt::default();
        if let Ok(mut s) = i.inner.lock() {
            s.at = Some((time, reason.to_string()));
        }
        i
    }

    /// Requests the stop (the first reason raised is kept).
    pub fn raise(&self, reason: &str) {
        let mut s = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        if s.reason.is_none() {
            s.reason = Some(reason.to_string());
        }
    }

    /// The reason, when a stop is requested at robot time `robot_time`.
    pub fn check(&self, robot_time: f64) -> Option<String> {
        let mut s = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        if s.reason.is_none()
            && let Some((t, why)) = &s.at
            && robot_time >= *t
        {
            s.reason = Some(why.clone());
        }
        s.reason.clone()
    }

    /// The reason, if a stop was requested (without looking at a clock).
    pub fn reason(&self) -> Option<String> {
        self.inner
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .reason
            .clone()
    }
}
