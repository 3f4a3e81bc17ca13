//! The state-evaluator interface every heuristic implements: the [`Heuristic`] trait, the
//! [`Estimate`] it returns and its documented [`Properties`]. The items are re-exported from
//! [`heuristic`](super::heuristic), where users find them.
//!
//! May depend on: `planner::state` (the state type).

use super::state::Bits;

/// A heuristic value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Estimate {
    /// An estimate of the cost to the goal.
    Value(f64),
    /// The goal is unreachable from this state (even in the relaxation).
    DeadEnd,
}

/// Documented properties of a heuristic (as in Fast Downward's feature docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Properties {
    /// Never overestimates: A* with it is optimal.
    pub admissible: bool,
    /// Consistent (monotone).
    pub consistent: bool,
    /// Reports dead ends only for true dead ends.
    pub safe: bool,
    /// Computes preferred operators.
    pub preferred_operators: bool,
}

/// A state evaluator.
///
/// ```
/// use shelfbot::planner::{parse_domain, parse_problem, ground, heuristic::{make, Estimate}};
/// use shelfbot::planner::state::StateSpace;
/// let d = parse_domain("(define (domain t) (:predicates (a) (b) (c))
///   (:action x :parameters () :precondition (a) :effect (b))
///   (:action y :parameters () :precondition (b) :effect (c)))", "t.pddl").unwrap();
/// let p = parse_problem("(define (problem q) (:domain t) (:init (a)) (:goal (and (b) (c))))", "q.pddl").unwrap();
/// let task = ground(&d, &p, Default::default()).unwrap();
/// let s = StateSpace::new(&task).initial(&task);
/// let mut h = make("hadd", &task, false).unwrap();
/// // h_add = cost(b) + cost(c) = 1 + 2
/// assert_eq!(h.estimate(&s, None), Estimate::Value(3.0));
/// let mut h = make("lmcut", &task, false).unwrap();
/// assert_eq!(h.estimate(&s, None), Estimate::Value(2.0));
/// ```
pub trait Heuristic {
    /// The registry name.
    fn name(&self) -> &'static str;
    /// Its properties.
    fn properties(&self) -> Properties;
    /// Estimates the cost from `state` to the goal; when `preferred` is given and the
    /// heuristic supports it, pushes preferred operator indices there.
    fn estimate(&mut self, state: &Bits, preferred: Option<&mut Vec<u32>>) -> Estimate;

    /// Words of per-path data a path-dependent heuristic keeps for each search node (the
    /// landmarks reached so far for `lmcount`); 0 (the default) for a state heuristic.
    fn path_words(&self) -> usize {
        0
    }
    /// Writes the path data of the initial state `state` into `out` (`path_words` long).
    fn init_path(&mut self, _state: &Bits, _out: &mut [u64]) {}
    /// Writes the path data of `state`, reached from a node with path data `parent`.
    fn progress_path(&mut self, _parent: &[u64], _state: &Bits, _out: &mut [u64]) {}
    /// [`estimate`](Self::estimate) given the path data of the node.
    fn estimate_path(
        &mut self,
        state: &Bits,
        _path: &[u64],
        preferred: Option<&mut Vec<u32>>,
    ) -> Estimate {
        self.estimate(state, preferred)
    }
}
