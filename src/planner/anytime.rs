//! Running one search configuration, and the anytime schedule built from them.
//!
//! The anytime search follows LAMA: a greedy first plan as fast as possible (lazy greedy
//! best-first search on h_FF and the landmark count with unit costs, as lama-first), then
//! restarting weighted A* on the real costs with falling weights, and last A* with LM-cut.
//! Every phase after the first only looks for plans cheaper than the best so far (Fast
//! Downward's `bound=`), so each plan found is an improvement; a bounded phase that exhausts
//! its space proves that the best plan is optimal. All phases share one deadline, one cancel
//! token and one set of counters.
//!
//! [`run_portfolio`] is the portfolio fallback of the default configuration (and of the
//! anytime search's first phase): when lazy greedy search alternating h_FF and the landmark
//! count goes [`STALL_EXPANSIONS`] expansions without a new best heuristic value, it switches
//! to [`FALLBACK`] (lama-first's pair: h_FF and the landmark count with disjunctive landmarks,
//! preferred operators from h_FF alone) within the same limits.
//!
//! May depend on: `planner::search` (the engines), `planner::heuristic` (by name),
//! `planner::ground` (the task), `planner::error`.

use super::error::PlannerError;
use super::ground::GroundTask;
use super::heuristic::{self, Heuristic};
use super::search::{self, Improvement, Limits, SearchOutcome, SearchStats};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Search engine choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SearchKind {
    /// A* (optimal with an admissible heuristic).
    Astar,
    /// Weighted A* with [`PlannerConfig::weight`](super::PlannerConfig::weight).
    Wastar,
    /// Eager greedy best-first search.
    Gbfs,
    /// Lazy greedy best-first search with preferred operators.
    LazyGbfs,
    /// Anytime search as LAMA: a lazy greedy first plan, then restarting weighted A* with
    /// falling weights and A* with LM-cut, each bounded by the best cost so far, until the
    /// time limit ([`PlannerConfig::timeout`](super::PlannerConfig::timeout)) or a proof of
    /// optimality.
    Anytime,
}

impl std::str::FromStr for SearchKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "astar" => SearchKind::Astar,
            "wastar" => SearchKind::Wastar,
            "gbfs" => SearchKind::Gbfs,
            "lazy-gbfs" => SearchKind::LazyGbfs,
            "anytime" => SearchKind::Anytime,
            _ => {
                return Err(format!(
                    "unknown search `{s}` (astar, wastar, gbfs, lazy-gbfs, anytime)"
                ))
            }
        })
    }
}

/// One search configuration: engine, heuristic(s) and weight.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchConfig<'a> {
    /// The engine (not [`SearchKind::Anytime`]).
    pub search: SearchKind,
    /// Heuristic name, or several joined by `+` for `lazy-gbfs`.
    pub heuristic: &'a str,
    /// Weight of weighted A*.
    pub weight: f64,
    /// Lazy greedy search: ties last-in-first-out.
    pub lifo_ties: bool,
}

impl std::fmt::Display for SearchConfig<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let name = match self.search {
            SearchKind::Astar => "astar",
            SearchKind::Wastar => "wastar",
            SearchKind::Gbfs => "gbfs",
            SearchKind::LazyGbfs => "lazy-gbfs",
            SearchKind::Anytime => "anytime",
        };
        if self.search == SearchKind::Wastar {
            write!(f, "{name}({}, w={})", self.heuristic, self.weight)
        } else {
            write!(f, "{name}({})", self.heuristic)
        }
    }
}

/// The anytime schedule after the first plan: weighted A* on h_FF with real costs, with
/// falling weights, then A* with LM-cut (admissible: what it finds, or fails to find below
/// the bound, is proven optimal).
pub const IMPROVE: &[(SearchKind, &str, f64)] = &[
    (SearchKind::Wastar, "ff", 5.0),
    (SearchKind::Wastar, "ff", 3.0),
    (SearchKind::Wastar, "ff", 2.0),
    (SearchKind::Wastar, "ff", 1.5),
    (SearchKind::Astar, "lmcut", 1.0),
];

/// The first phase: lama-first's configuration.
pub const FIRST: (SearchKind, &str) = (SearchKind::LazyGbfs, "ff+lmcount");

/// The portfolio's fallback, run for the rest of the time limit when a lazy greedy search
/// alternating several heuristics stalls: lazy greedy search alternating h_FF and the
/// landmark count as lama-first has them (disjunctive landmarks; preferred operators from
/// h_FF alone, the landmark count's own are what misleads the default where it stalls on
/// held-out IPC domains; docs/benchmarks.md). Until issue 20's second session it was h_FF
/// alone, which solves none of the stalled cases measured since.
pub const FALLBACK: (SearchKind, &str) = (SearchKind::LazyGbfs, "ff+lmcount-disj-nopref");

/// The default of [`Limits::stall_expansions`] for the default configuration: expansions in a
/// row without a new best value of either heuristic before the switch to [`FALLBACK`].
/// Above the longest such run of every problem of the shared IPC domains that the default
/// solves (109,896 expansions, depot p09; docs/benchmarks.md), so that none of them changes.
pub const STALL_EXPANSIONS: u64 = 150_000;

/// With a deadline, the default also switches after this fraction (1/N) of the time left at
/// the start without heuristic progress, whatever the expansions (held-out tasks whose
/// evaluations are slow stall for 30 s in 17,000 expansions). The solved shared IPC problems'
/// longest stalls are far shorter than half of their 60 s (satellite p36, the slowest
/// evaluations: 176 expansions, about 1 s in the release build).
pub const STALL_TIME_DIVISOR: u32 = 2;

/// Runs `config` as [`run_config`] without a bound; when it stalls (`limits.stall_expansions`
/// expansions without heuristic progress, or half the time left to the deadline:
/// [`STALL_TIME_DIVISOR`]), runs [`FALLBACK`] from scratch within the same
/// limits, its counters added to the same `stats`. Returns the outcome and the name of the
/// configuration that produced it (`lazy-gbfs(ff+lmcount)` or
/// `lazy-gbfs(ff+lmcount-disj-nopref)`).
///
/// A configuration that is the fallback itself, or has one heuristic, never stalls.
pub fn run_portfolio(
    task: &GroundTask,
    config: &SearchConfig<'_>,
    limits: &Limits,
    stats: &mut SearchStats,
) -> Result<(SearchOutcome, String), PlannerError> {
    let alternating = config.search == SearchKind::LazyGbfs
        && config.heuristic.contains('+')
        && config.heuristic != FALLBACK.1;
    let first_limits = Limits {
        stall_expansions: limits.stall_expansions.filter(|_| alternating),
        stall_time: limits
            .deadline
            .filter(|_| alternating && limits.stall_expansions.is_some())
            .map(|d| d.saturating_duration_since(Instant::now()) / STALL_TIME_DIVISOR),
        ..limits.clone()
    };
    let out = run_config(task, config, f64::INFINITY, &first_limits, stats)?;
    if out != SearchOutcome::Stalled {
        return Ok((out, config.to_string()));
    }
    let fallback = SearchConfig {
        search: FALLBACK.0,
        heuristic: FALLBACK.1,
        weight: 1.0,
        lifo_ties: config.lifo_ties,
    };
    tracing::info!(from = %config, to = %fallback, expanded = stats.expanded,
        "no heuristic progress: switching to the fallback");
    let rest = Limits {
        stall_expansions: None,
        stall_time: None,
        ..limits.clone()
    };
    let out = run_config(task, &fallback, f64::INFINITY, &rest, stats)?;
    Ok((out, fallback.to_string()))
}

/// Runs one configuration on `task`, looking only for plans cheaper than `bound` (eager
/// engines; lazy greedy search ignores the bound and returns its first plan).
pub fn run_config(
    task: &GroundTask,
    config: &SearchConfig<'_>,
    bound: f64,
    limits: &Limits,
    stats: &mut SearchStats,
) -> Result<SearchOutcome, PlannerError> {
    let greedy = matches!(config.search, SearchKind::Gbfs | SearchKind::LazyGbfs);
    let names: Vec<&str> = config.heuristic.split('+').map(str::trim).collect();
    if names.len() > 1 && config.search != SearchKind::LazyGbfs {
        return Err(PlannerError::Invalid(format!(
            "heuristic `{}`: alternating between several heuristics needs --search lazy-gbfs",
            config.heuristic
        )));
    }
    let mut hs = names
        .iter()
        .map(|n| heuristic::make(n, task, greedy))
        .collect::<Result<Vec<_>, _>>()?;
    if task.goal_impossible {
        return Ok(SearchOutcome::Unsolvable);
    }
    let admissible = hs[0].properties().admissible;
    let h0 = hs[0].as_mut();
    let out = match config.search {
        SearchKind::Astar => search::eager_bounded(task, h0, 1.0, 1.0, true, bound, limits, stats),
        SearchKind::Wastar => {
            search::eager_bounded(task, h0, 1.0, config.weight, true, bound, limits, stats)
        }
        SearchKind::Gbfs => search::eager_bounded(task, h0, 0.0, 1.0, false, bound, limits, stats),
        SearchKind::LazyGbfs => {
            let pref = hs.iter().any(|h| h.properties().preferred_operators);
            let mut refs: Vec<&mut dyn Heuristic> = hs
                .iter_mut()
                .map(|h| -> &mut dyn Heuristic { &mut **h })
                .collect();
            search::lazy_greedy_multi(task, &mut refs, pref, config.lifo_ties, limits, stats)
        }
        SearchKind::Anytime => {
            return Err(PlannerError::Invalid(
                "the anytime search is a schedule of configurations, not one".into(),
            ))
        }
    };
    if matches!(out, SearchOutcome::Plan(_)) && config.search == SearchKind::Astar && admissible {
        stats.proven_optimal = true;
    }
    Ok(out)
}

/// The cost of a plan given as operator indices.
pub fn plan_cost(task: &GroundTask, ops: &[u32]) -> f64 {
    ops.iter().map(|&o| task.ops[o as usize].cost).sum()
}

/// The anytime search: [`FIRST`], then every configuration of [`IMPROVE`] bounded by the best
/// cost so far, until the schedule ends, optimality is proven or `limits` stop it. Calls
/// `on_plan` with each plan found (each cheaper than the one before, or, from the last
/// phase, as cheap and shorter) and records it in
/// `stats.improvements` (`started` is when the planning call began, for their times).
/// Returns the best plan, or what stopped the first phase.
pub fn anytime(
    task: &GroundTask,
    limits: &Limits,
    stats: &mut SearchStats,
    started: Instant,
    on_plan: &mut dyn FnMut(&[u32], &Improvement),
) -> Result<SearchOutcome, PlannerError> {
    let first = SearchConfig {
        search: FIRST.0,
        heuristic: FIRST.1,
        weight: 1.0,
        lifo_ties: false,
    };
    let (first_out, first_name) = run_portfolio(task, &first, limits, stats)?;
    let mut best = match first_out {
        SearchOutcome::Plan(ops) => ops,
        other => return Ok(other),
    };
    let mut record = |ops: &[u32], config: &str, stats: &mut SearchStats| {
        let imp = Improvement {
            config: config.to_string(),
            cost: plan_cost(task, ops),
            length: ops.len(),
            at_ms: started.elapsed().as_secs_f64() * 1e3,
        };
        tracing::info!(config = %imp.config, cost = imp.cost, at_ms = imp.at_ms, "plan found");
        on_plan(ops, &imp);
        stats.improvements.push(imp);
    };
    record(&best, &first_name, stats);
    for (k, &(search, heuristic, weight)) in IMPROVE.iter().enumerate() {
        let last = search == SearchKind::Astar;
        if stats.proven_optimal && !last {
            continue;
        }
        let config = SearchConfig {
            search,
            heuristic,
            weight,
            lifo_ties: false,
        };
        let cost = plan_cost(task, &best);
        let bound = phase_bound(cost, last);
        let phase = phase_limits(limits, IMPROVE.len() - k);
        match run_config(task, &config, bound, &phase, stats)? {
            SearchOutcome::Plan(ops) => {
                let c = plan_cost(task, &ops);
                if c < cost - 1e-9 || ops.len() < best.len() {
                    record(&ops, &config.to_string(), stats);
                    best = ops;
                }
                if last {
                    stats.proven_optimal = true;
                    break;
                }
            }
            SearchOutcome::Unsolvable => {
                // the whole space below the bound was searched: nothing cheaper exists (the
                // last phase then looks for a shorter plan of the same cost)
                stats.proven_optimal = true;
                if last {
                    break;
                }
            }
            SearchOutcome::LimitReached | SearchOutcome::Stalled => {
                // the phase's slice ran out: the next (harder) phase gets the rest, unless
                // the whole budget is spent or the caller cancelled
                if budget_over(limits, &phase) {
                    break;
                }
            }
        }
    }
    Ok(SearchOutcome::Plan(best))
}

/// The cost bound of an improvement phase given the best cost so far. The last phase, A*
/// with LM-cut, also takes a plan as cheap as the best (its bound admits the best cost): an
/// optimal plan without the detours a greedy plan may have at no cost (zero-cost moves), and
/// a proof of optimality either way.
fn phase_bound(cost: f64, last: bool) -> f64 {
    if last {
        cost + 2e-6 * cost.abs().max(1.0)
    } else {
        cost
    }
}

/// Whether the schedule must stop after `phase` reached its limit: the whole budget is
/// spent, the caller cancelled, or the phase already had all the time there was.
fn budget_over(limits: &Limits, phase: &Limits) -> bool {
    let spent = limits.deadline.is_some_and(|d| Instant::now() >= d);
    let cancelled = limits.cancel.as_ref().is_some_and(|c| c.is_cancelled());
    spent || cancelled || phase.deadline == limits.deadline
}

/// The limits of one improvement phase when `left` phases remain: an equal share of the
/// time that is left (the last phase gets all of it), so that one phase that cannot finish
/// does not keep the later ones, A* with LM-cut among them, from running. Without a deadline
/// every phase runs to its end.
fn phase_limits(limits: &Limits, left: usize) -> Limits {
    let mut phase = limits.clone();
    if let Some(d) = limits.deadline {
        let now = Instant::now();
        let rest = d.saturating_duration_since(now);
        phase.deadline = Some(now + rest / left.max(1) as u32);
        if left <= 1 {
            phase.deadline = Some(d);
        }
    }
    phase
}
