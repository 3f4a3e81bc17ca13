//! The library facade: [`Planner`], [`Simulator`], [`Validator`] and their value types.
//!
//! May depend on: `planner::anytime` (running a configuration), `planner::ast`,
//! `planner::check`, `planner::ground`, `planner::search`, `planner::state`, `planner::print`,
//! `planner::error`.

use super::anytime::{self, SearchKind};
use super::ast::{self, Condition, Term};
use super::check::{self, TypeTable};
use super::error::PlannerError;
use super::ground::{self, GroundLimits, GroundTask};
use super::search::{CancelToken, Improvement, Limits, SearchOutcome, SearchStats};
use super::state::{holds, true_facts, StateSpace};
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, HashSet};
use std::time::{Duration, Instant};

/// One plan step: an action name and its object arguments, lower-case.
///
/// ```
/// use shelfbot::planner::PlanStep;
/// let s = PlanStep::new("move", &["r1", "a", "b"]);
/// assert_eq!(s.to_string(), "(move r1 a b)");
/// assert_eq!(PlanStep::parse_line("(MOVE r1 a  b)").unwrap(), Some(s));
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct PlanStep {
    /// Action name.
    pub action: String,
    /// Object arguments.
    pub args: Vec<String>,
}

impl PlanStep {
    /// A step from names (lower-cased).
    pub fn new(action: &str, args: &[&str]) -> Self {
        PlanStep {
            action: action.to_ascii_lowercase(),
            args: args.iter().map(|a| a.to_ascii_lowercase()).collect(),
        }
    }

    /// Parses one line of an IPC plan file: `(action a b)`; blank and `;` comment lines give
    /// `None`.
    pub fn parse_line(line: &str) -> Result<Option<PlanStep>, PlannerError> {
        let line = line.split(';').next().unwrap_or("").trim();
        if line.is_empty() {
            return Ok(None);
        }
        // an optional "0: " time prefix as some planners write
        let line = match line.find('(') {
            Some(i) => &line[i..],
            None => line,
        };
        let inner = line
            .strip_prefix('(')
            .and_then(|l| l.trim_end().strip_suffix(')'))
            .ok_or_else(|| {
                PlannerError::Invalid(format!("plan line `{line}` is not `(action args...)`"))
            })?;
        let mut words = inner.split_whitespace();
        let action = words
            .next()
            .ok_or_else(|| PlannerError::Invalid("empty plan step `()`".into()))?
            .to_ascii_lowercase();
        Ok(Some(PlanStep {
            action,
            args: words.map(|w| w.to_ascii_lowercase()).collect(),
        }))
    }

    /// Parses a whole IPC plan text.
    pub fn parse_plan(text: &str) -> Result<Vec<PlanStep>, PlannerError> {
        let mut out = Vec::new();
        for (i, l) in text.lines().enumerate() {
            match PlanStep::parse_line(l) {
                Ok(Some(s)) => out.push(s),
                Ok(None) => {}
                Err(e) => return Err(PlannerError::Invalid(format!("plan line {}: {e}", i + 1))),
            }
        }
        Ok(out)
    }
}

impl std::fmt::Display for PlanStep {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "({}", self.action)?;
        for a in &self.args {
            write!(f, " {a}")?;
        }
        write!(f, ")")
    }
}

/// A plan and its cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The steps in order.
    pub steps: Vec<PlanStep>,
    /// Total cost (number of steps with unit costs).
    pub cost: f64,
    /// Whether costs are unit (no `:metric`).
    #[serde(default)]
    pub unit_cost: bool,
}

impl Plan {
    /// The plan in IPC format: one step per line, then `; cost = N (unit cost)` or
    /// `(general cost)`.
    pub fn to_ipc(&self) -> String {
        let mut s = String::new();
        for st in &self.steps {
            s.push_str(&st.to_string());
            s.push('\n');
        }
        s.push_str(&format!(
            "; cost = {} ({})\n",
            self.cost,
            if self.unit_cost {
                "unit cost"
            } else {
                "general cost"
            }
        ));
        s
    }
}

/// How a planning run ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum PlanOutcome {
    /// A plan.
    Found(Plan),
    /// Proven: no plan exists.
    Unsolvable,
    /// Time, memory or cancellation stopped the search.
    LimitReached,
}

/// Outcome plus statistics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlanResult {
    /// What happened.
    pub outcome: PlanOutcome,
    /// Counters and times.
    pub stats: SearchStats,
}

/// Planner configuration. The default is lama-first-like: lazy greedy best-first search
/// alternating between h_FF and the landmark count (`ff+lmcount`), both with preferred
/// operators and boosted preferred queues, every action counted as 1 by the heuristics.
///
/// ```
/// use shelfbot::planner::{PlannerConfig, SearchKind};
/// let c = PlannerConfig::default();
/// assert_eq!((c.search, c.heuristic.as_str()), (SearchKind::LazyGbfs, "ff+lmcount"));
/// // stalls for this many expansions switch it to the fallback (`anytime::FALLBACK`)
/// assert_eq!(c.stall_expansions, Some(shelfbot::planner::anytime::STALL_EXPANSIONS));
/// assert_eq!(PlannerConfig::astar("lmcut").heuristic, "lmcut");
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerConfig {
    /// Search engine.
    pub search: SearchKind,
    /// Heuristic name (see [`crate::planner::heuristic::REGISTRY`]), or several joined by `+` that
    /// `lazy-gbfs` alternates between (`ff+lmcount`).
    pub heuristic: String,
    /// Weight for weighted A*.
    pub weight: f64,
    /// Time budget for grounding and search.
    pub timeout: Option<Duration>,
    /// Memory budget for the search data, in MiB.
    pub memory_limit_mb: Option<u64>,
    /// Grounding limits.
    pub ground_limits: GroundLimits,
    /// Lazy greedy search: take entries of equal `h` last-in-first-out (deeper first)
    /// instead of first-in-first-out as Fast Downward. Sometimes faster, usually much longer
    /// plans (see docs/benchmarks.md).
    pub lifo_ties: bool,
    /// Lazy greedy search alternating several heuristics (the default, and the first phase
    /// of the anytime search): after this many expansions in a row without a new best value
    /// of any heuristic, switch to [`FALLBACK`](super::anytime::FALLBACK) (lama-first's h_FF
    /// and landmark count) for the rest of the time limit (a portfolio fallback, as Fast
    /// Downward's portfolios). `None`: never switch.
    /// Default [`STALL_EXPANSIONS`](super::anytime::STALL_EXPANSIONS).
    pub stall_expansions: Option<u64>,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            search: SearchKind::LazyGbfs,
            heuristic: "ff+lmcount".into(),
            weight: 5.0,
            timeout: None,
            memory_limit_mb: None,
            ground_limits: GroundLimits::default(),
            lifo_ties: false,
            stall_expansions: Some(anytime::STALL_EXPANSIONS),
        }
    }
}

impl PlannerConfig {
    /// A* with the given heuristic.
    pub fn astar(heuristic: &str) -> Self {
        PlannerConfig {
            search: SearchKind::Astar,
            heuristic: heuristic.into(),
            ..Self::default()
        }
    }

    /// The anytime search ([`SearchKind::Anytime`]) with a time budget for grounding and
    /// search together: the best plan found within it wins.
    ///
    /// ```
    /// use shelfbot::planner::{PlannerConfig, SearchKind};
    /// let c = PlannerConfig::anytime(std::time::Duration::from_secs(2));
    /// assert_eq!(c.search, SearchKind::Anytime);
    /// assert_eq!(c.timeout, Some(std::time::Duration::from_secs(2)));
    /// ```
    pub fn anytime(budget: Duration) -> Self {
        PlannerConfig {
            search: SearchKind::Anytime,
            heuristic: "ff+lmcount".into(),
            timeout: Some(budget),
            ..Self::default()
        }
    }
}

fn validate_task(d: &ast::Domain, p: &ast::Problem) -> Result<(), PlannerError> {
    let errs = check::domain_errors(d);
    if let Some(e) = errs.first() {
        return Err(PlannerError::Invalid(format!("domain: {}", e.message)));
    }
    if let Some(e) = check::problem_diags(d, p)
        .into_iter()
        .find(|e| e.severity == super::Severity::Error)
    {
        return Err(PlannerError::Invalid(format!("problem: {}", e.message)));
    }
    Ok(())
}

/// The planner: grounds a task and searches it.
///
/// # Examples
///
/// ```
/// use shelfbot::planner::{parse_domain, parse_problem, PlanOutcome, Planner, PlannerConfig};
/// let d = parse_domain("(define (domain lamp) (:predicates (dark) (lit) (bright))
///     (:action light :parameters () :precondition (dark) :effect (and (lit) (not (dark))))
///     (:action boost :parameters () :precondition (lit) :effect (bright)))", "lamp.pddl").unwrap();
/// let p = parse_problem("(define (problem p) (:domain lamp) (:init (dark)) (:goal (bright)))",
///     "p.pddl").unwrap();
/// let r = Planner::new(PlannerConfig::astar("lmcut")).plan(&d, &p).unwrap();
/// let PlanOutcome::Found(plan) = r.outcome else { panic!("no plan") };
/// let steps: Vec<String> = plan.steps.iter().map(|s| s.to_string()).collect();
/// assert_eq!(steps, ["(light)", "(boost)"]);
/// assert!(r.stats.proven_optimal);
/// ```
#[derive(Debug, Clone, Default)]
pub struct Planner {
    config: PlannerConfig,
    cancel: CancelToken,
}

impl Planner {
    /// A planner with a configuration.
    pub fn new(config: PlannerConfig) -> Self {
        Planner {
            config,
            cancel: CancelToken::new(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// A token that stops a running [`plan`](Self::plan) from another thread (the run returns
    /// [`PlanOutcome::LimitReached`]).
    pub fn cancel_token(&self) -> CancelToken {
        self.cancel.clone()
    }

    /// Uses `token` as this planner's cancel token.
    pub fn with_cancel_token(mut self, token: CancelToken) -> Self {
        self.cancel = token;
        self
    }

    /// Checks, grounds and searches. Bad input is an `Err`; no plan is an `Ok` outcome.
    pub fn plan(&self, d: &ast::Domain, p: &ast::Problem) -> Result<PlanResult, PlannerError> {
        self.plan_with(d, p, &mut |_, _| {})
    }

    /// [`plan`](Self::plan), calling `on_plan` with every plan as it is found (with the
    /// anytime search, each one cheaper than the one before; the result holds the last).
    ///
    /// ```
    /// use shelfbot::planner::{parse_domain, parse_problem, Planner, PlannerConfig};
    /// use std::time::Duration;
    /// let d = parse_domain("(define (domain sw) (:predicates (on) (off))
    ///     (:action flip :parameters () :precondition (off) :effect (and (on) (not (off)))))", "sw.pddl").unwrap();
    /// let p = parse_problem("(define (problem p) (:domain sw) (:init (off)) (:goal (on)))", "p.pddl").unwrap();
    /// let mut costs = Vec::new();
    /// let planner = Planner::new(PlannerConfig::anytime(Duration::from_secs(2)));
    /// let r = planner.plan_with(&d, &p, &mut |plan, _| costs.push(plan.cost)).unwrap();
    /// assert_eq!(costs, vec![1.0]);
    /// assert!(r.stats.proven_optimal);
    /// ```
    pub fn plan_with(
        &self,
        d: &ast::Domain,
        p: &ast::Problem,
        on_plan: &mut dyn FnMut(&Plan, &Improvement),
    ) -> Result<PlanResult, PlannerError> {
        let t0 = Instant::now();
        validate_task(d, p)?;
        let task = ground::ground(d, p, self.config.ground_limits)?;
        let translate_ms = t0.elapsed().as_secs_f64() * 1e3;
        let deadline = self.config.timeout.map(|t| t0 + t);
        let mut r = self.plan_task_until(&task, deadline, t0, on_plan)?;
        r.stats.translate_ms = translate_ms;
        r.stats.ground_ops = task.ops.len();
        Ok(r)
    }

    /// Searches an already grounded task.
    pub fn plan_task(&self, task: &GroundTask) -> Result<PlanResult, PlannerError> {
        let t0 = Instant::now();
        let deadline = self.config.timeout.map(|t| t0 + t);
        let mut r = self.plan_task_until(task, deadline, t0, &mut |_, _| {})?;
        r.stats.ground_ops = task.ops.len();
        Ok(r)
    }

    fn plan_task_until(
        &self,
        task: &GroundTask,
        deadline: Option<Instant>,
        started: Instant,
        on_plan: &mut dyn FnMut(&Plan, &Improvement),
    ) -> Result<PlanResult, PlannerError> {
        let _span = tracing::info_span!("search", search = ?self.config.search, heuristic = %self.config.heuristic).entered();
        let limits = Limits {
            deadline,
            memory_bytes: self.config.memory_limit_mb.map(|m| (m as usize) << 20),
            cancel: Some(self.cancel.clone()),
            stall_expansions: self.config.stall_expansions,
            stall_time: None,
        };
        let mut stats = SearchStats::default();
        let t = Instant::now();
        let to_plan = |ops: &[u32]| Plan {
            steps: ops
                .iter()
                .map(|&o| {
                    let op = &task.ops[o as usize];
                    PlanStep {
                        action: op.action.clone(),
                        args: op.args.clone(),
                    }
                })
                .collect(),
            cost: anytime::plan_cost(task, ops),
            unit_cost: task.unit_cost,
        };
        let out = if self.config.search == SearchKind::Anytime {
            anytime::anytime(task, &limits, &mut stats, started, &mut |ops, imp| {
                on_plan(&to_plan(ops), imp)
            })?
        } else {
            let config = anytime::SearchConfig {
                search: self.config.search,
                heuristic: &self.config.heuristic,
                weight: self.config.weight,
                lifo_ties: self.config.lifo_ties,
            };
            let (out, found_by) = anytime::run_portfolio(task, &config, &limits, &mut stats)?;
            if let SearchOutcome::Plan(ops) = &out {
                let imp = Improvement {
                    config: found_by,
                    cost: anytime::plan_cost(task, ops),
                    length: ops.len(),
                    at_ms: started.elapsed().as_secs_f64() * 1e3,
                };
                on_plan(&to_plan(ops), &imp);
                stats.improvements.push(imp);
            }
            out
        };
        stats.search_ms = t.elapsed().as_secs_f64() * 1e3;
        stats.peak_memory_kb = super::search::peak_memory_kb();
        let outcome = match out {
            SearchOutcome::Plan(ops) => {
                let plan = to_plan(&ops);
                stats.plan_length = plan.steps.len();
                stats.cost = plan.cost;
                PlanOutcome::Found(plan)
            }
            SearchOutcome::Unsolvable => PlanOutcome::Unsolvable,
            SearchOutcome::LimitReached | SearchOutcome::Stalled => PlanOutcome::LimitReached,
        };
        tracing::info!(expanded = stats.expanded, "search done");
        Ok(PlanResult { outcome, stats })
    }
}

/// A state of a [`Simulator`].
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct State(Vec<u64>);

/// Why a step cannot be applied.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{step}: {}", if self.unknown_action { "unknown action".to_string() } else { format!("unmet precondition {}", self.unmet.join(", ")) })]
pub struct Unmet {
    /// The step.
    pub step: String,
    /// The action does not exist or has the wrong number of arguments.
    pub unknown_action: bool,
    /// The unmet precondition literals, as text (`(at r a)`, `(not (holding r))`).
    pub unmet: Vec<String>,
}

/// Evaluates AST conditions over a set of true atoms (for explanations).
struct Evaluator {
    types: TypeTable,
    objects: Vec<(String, ast::TypeRef)>,
}

type AtomSet = HashSet<(String, Vec<String>)>;

impl Evaluator {
    /// Unknown objects and arguments of the wrong type of a step, as text into `out`.
    fn check_args(&self, params: &[ast::Typed], args: &[String], out: &mut Vec<String>) {
        for (prm, obj) in params.iter().zip(args) {
            match self.objects.iter().find(|(o, _)| o == obj) {
                None => out.push(format!("unknown object `{obj}`")),
                Some((_, ty)) if !self.types.fits(ty, &prm.ty) => out.push(format!(
                    "`{obj}` is not of type `{}`",
                    prm.ty.names().join(" ")
                )),
                _ => {}
            }
        }
    }

    fn term(&self, t: &Term, env: &[(String, String)]) -> String {
        match t {
            Term::Var(v) => env
                .iter()
                .rev()
                .find(|(n, _)| *n == v.name)
                .map(|(_, o)| o.clone())
                .unwrap_or_else(|| format!("?{}", v.name)),
            Term::Const(c) => c.name.clone(),
        }
    }
    fn atom_text(&self, a: &ast::Atom, env: &[(String, String)]) -> (String, Vec<String>) {
        (
            a.predicate.name.clone(),
            a.args.iter().map(|t| self.term(t, env)).collect(),
        )
    }
    fn objs(&self, t: &ast::TypeRef) -> Vec<String> {
        self.objects
            .iter()
            .filter(|(_, ot)| self.types.fits(ot, t))
            .map(|(o, _)| o.clone())
            .collect()
    }
    fn eval(&self, c: &Condition, env: &mut Vec<(String, String)>, facts: &AtomSet) -> bool {
        match c {
            Condition::Atom(a) => facts.contains(&self.atom_text(a, env)),
            Condition::Equal(a, b) => self.term(a, env) == self.term(b, env),
            Condition::Not(c) => !self.eval(c, env, facts),
            Condition::And(cs) => cs.iter().all(|c| self.eval(c, env, facts)),
            Condition::Or(cs) => cs.iter().any(|c| self.eval(c, env, facts)),
            Condition::Imply(a, b) => !self.eval(a, env, facts) || self.eval(b, env, facts),
            Condition::Exists(vs, b) | Condition::Forall(vs, b) => {
                let exists = matches!(c, Condition::Exists(..));
                self.quant(vs, 0, b, env, facts, exists)
            }
        }
    }
    fn quant(
        &self,
        vs: &[ast::Typed],
        k: usize,
        b: &Condition,
        env: &mut Vec<(String, String)>,
        facts: &AtomSet,
        exists: bool,
    ) -> bool {
        if k == vs.len() {
            return self.eval(b, env, facts);
        }
        for o in self.objs(&vs[k].ty) {
            env.push((vs[k].name.name.clone(), o));
            let r = self.quant(vs, k + 1, b, env, facts, exists);
            env.pop();
            if r == exists {
                return exists;
            }
        }
        !exists
    }
    /// Unmet literals of a condition (conjunctions are split).
    fn unmet(
        &self,
        c: &Condition,
        env: &mut Vec<(String, String)>,
        facts: &AtomSet,
        out: &mut Vec<String>,
    ) {
        match c {
            Condition::And(cs) => cs.iter().for_each(|c| self.unmet(c, env, facts, out)),
            Condition::Atom(a) => {
                if !self.eval(c, env, facts) {
                    let (p, args) = self.atom_text(a, env);
                    out.push(fmt_atom(&p, &args));
                }
            }
            Condition::Not(inner) if matches!(**inner, Condition::Atom(_)) => {
                if !self.eval(c, env, facts)
                    && let Condition::Atom(a) = &**inner
                {
                    let (p, args) = self.atom_text(a, env);
                    out.push(format!("(not {})", fmt_atom(&p, &args)));
                }
            }
            _ => {
                if !self.eval(c, env, facts) {
                    let mut s = String::new();
                    let tmp = ast::Problem {
                        goal: Some(c.clone()),
                        ..Default::default()
                    };
                    let printed = super::print_problem(&tmp);
                    if let Some(g) = printed
                        .lines()
                        .find(|l| l.trim_start().starts_with("(:goal"))
                    {
                        s = g
                            .trim()
                            .trim_start_matches("(:goal ")
                            .trim_end_matches(')')
                            .to_string();
                    }
                    // substitute bound variables for readability
                    for (n, o) in env.iter() {
                        s = s.replace(&format!("?{n} "), &format!("{o} "));
                        s = s.replace(&format!("?{n})"), &format!("{o})"));
                    }
                    out.push(s);
                }
            }
        }
    }
}

fn fmt_atom(p: &str, args: &[String]) -> String {
    if args.is_empty() {
        format!("({p})")
    } else {
        format!("({p} {})", args.join(" "))
    }
}

/// Steps a task forward: initial state, applicable actions, apply, goal test.
///
/// ```
/// use shelfbot::planner::{parse_domain, parse_problem, Simulator, PlanStep};
/// let d = parse_domain("(define (domain sw) (:predicates (on) (off))
///     (:action flip :parameters () :precondition (off) :effect (and (on) (not (off)))))", "sw.pddl").unwrap();
/// let p = parse_problem("(define (problem p) (:domain sw) (:init (off)) (:goal (on)))", "p.pddl").unwrap();
/// let sim = Simulator::new(&d, &p).unwrap();
/// let s0 = sim.initial_state();
/// let flip = PlanStep::new("flip", &[]);
/// assert_eq!(sim.applicable(&s0), vec![flip.clone()]);
/// let s1 = sim.apply(&s0, &flip).unwrap();
/// assert!(sim.is_goal(&s1));
/// let err = sim.check(&s1, &flip).unwrap_err();
/// assert_eq!(err.unmet, vec!["(off)".to_string()]);
/// ```
pub struct Simulator {
    task: GroundTask,
    space: StateSpace,
    by_label: HashMap<(String, Vec<String>), Vec<u32>>,
    domain: ast::Domain,
    problem: ast::Problem,
    eval: Evaluator,
}

impl Simulator {
    /// Checks and grounds the task.
    pub fn new(d: &ast::Domain, p: &ast::Problem) -> Result<Self, PlannerError> {
        validate_task(d, p)?;
        let task = ground::ground(d, p, GroundLimits::default())?;
        Ok(Self::from_task(task, d, p))
    }

    fn from_task(task: GroundTask, d: &ast::Domain, p: &ast::Problem) -> Self {
        let space = StateSpace::new(&task);
        let mut by_label: HashMap<(String, Vec<String>), Vec<u32>> = HashMap::new();
        for (i, op) in task.ops.iter().enumerate() {
            by_label
                .entry((op.action.clone(), op.args.clone()))
                .or_default()
                .push(i as u32);
        }
        let mut objects: Vec<(String, ast::TypeRef)> = Vec::new();
        let mut seen = HashSet::new();
        for o in d.constants.iter().chain(&p.objects) {
            if seen.insert(o.name.name.clone()) {
                objects.push((o.name.name.clone(), o.ty.clone()));
            }
        }
        Simulator {
            space,
            by_label,
            domain: d.clone(),
            problem: p.clone(),
            eval: Evaluator {
                types: TypeTable::new(d),
                objects,
            },
            task,
        }
    }

    /// The ground task.
    pub fn task(&self) -> &GroundTask {
        &self.task
    }

    /// The initial state.
    pub fn initial_state(&self) -> State {
        State(self.space.initial(&self.task))
    }

    /// All applicable steps, sorted.
    pub fn applicable(&self, s: &State) -> Vec<PlanStep> {
        let mut ops = Vec::new();
        self.space.applicable_ops(&self.task, &s.0, &mut ops);
        let mut steps: Vec<PlanStep> = ops
            .iter()
            .map(|&o| {
                let op = &self.task.ops[o as usize];
                PlanStep {
                    action: op.action.clone(),
                    args: op.args.clone(),
                }
            })
            .collect();
        steps.sort_by(|a, b| (&a.action, &a.args).cmp(&(&b.action, &b.args)));
        steps.dedup();
        steps
    }

    fn facts(&self, s: &State) -> AtomSet {
        self.true_atoms(s).into_iter().collect()
    }

    fn find(&self, s: &State, step: &PlanStep) -> Result<u32, Unmet> {
        let key = (
            step.action.to_ascii_lowercase(),
            step.args
                .iter()
                .map(|a| a.to_ascii_lowercase())
                .collect::<Vec<_>>(),
        );
        if let Some(ops) = self.by_label.get(&key)
            && let Some(&o) = ops
                .iter()
                .find(|&&o| self.space.applicable(&s.0, &self.task.ops[o as usize]))
        {
            return Ok(o);
        }
        let unknown = || Unmet {
            step: step.to_string(),
            unknown_action: true,
            unmet: Vec::new(),
        };
        let Some(a) = self.domain.actions.iter().find(|a| a.name.name == key.0) else {
            return Err(unknown());
        };
        if a.params.len() != key.1.len() {
            return Err(unknown());
        }
        let mut env: Vec<(String, String)> = a
            .params
            .iter()
            .map(|p| p.name.name.clone())
            .zip(key.1.iter().cloned())
            .collect();
        let facts = self.facts(s);
        let mut unmet = Vec::new();
        self.eval.check_args(&a.params, &key.1, &mut unmet);
        if let Some(pre) = &a.precondition {
            self.eval.unmet(pre, &mut env, &facts, &mut unmet);
        }
        if unmet.is_empty() {
            unmet.push("(unreachable ground action)".into());
        }
        Err(Unmet {
            step: step.to_string(),
            unknown_action: false,
            unmet,
        })
    }

    /// Whether `step` is applicable in `s`; if not, which preconditions are unmet.
    pub fn check(&self, s: &State, step: &PlanStep) -> Result<(), Unmet> {
        self.find(s, step).map(|_| ())
    }

    /// Applies `step` to `s`.
    pub fn apply(&self, s: &State, step: &PlanStep) -> Result<State, Unmet> {
        let o = self.find(s, step)?;
        let mut out = vec![0u64; s.0.len()];
        self.space
            .apply_into(&self.task, &s.0, &self.task.ops[o as usize], &mut out);
        Ok(State(out))
    }

    /// The cost of `step` (1 without a metric); `None` for an unknown step.
    pub fn cost(&self, step: &PlanStep) -> Option<f64> {
        self.by_label
            .get(&(step.action.clone(), step.args.clone()))
            .and_then(|v| v.first())
            .map(|&o| self.task.ops[o as usize].cost)
    }

    /// Whether `s` satisfies the goal.
    pub fn is_goal(&self, s: &State) -> bool {
        self.space.is_goal(&self.task, &s.0)
    }

    /// The goal literals that do not hold in `s`, as text.
    pub fn unmet_goals(&self, s: &State) -> Vec<String> {
        let mut out = Vec::new();
        if let Some(g) = &self.problem.goal {
            self.eval
                .unmet(g, &mut Vec::new(), &self.facts(s), &mut out);
        }
        if out.is_empty() && !self.is_goal(s) {
            out.push("(goal)".into());
        }
        out
    }

    /// All true atoms of `s`: fluent, derived and static ones, as (predicate, args).
    pub fn true_atoms(&self, s: &State) -> Vec<(String, Vec<String>)> {
        let mut out: Vec<(String, Vec<String>)> = true_facts(&s.0)
            .filter(|&f| (f as usize) < self.task.facts.len())
            .map(|f| {
                let a = &self.task.facts[f as usize];
                (a.predicate.clone(), a.args.clone())
            })
            .filter(|(p, _)| !p.starts_with("__"))
            .collect();
        out.extend(
            self.task
                .static_facts
                .iter()
                .map(|a| (a.predicate.clone(), a.args.clone())),
        );
        out.sort();
        out
    }

    /// Whether the ground fact `(pred args)` holds in `s` (static facts included).
    pub fn holds(&self, s: &State, pred: &str, args: &[&str]) -> bool {
        let idx = self.task.facts.iter().position(|a| {
            a.predicate == pred
                && a.args.len() == args.len()
                && a.args.iter().zip(args).all(|(x, y)| x == y)
        });
        match idx {
            Some(f) => holds(&s.0, f as u32),
            None => self.task.static_facts.iter().any(|a| {
                a.predicate == pred && a.args.iter().map(|s| s.as_str()).eq(args.iter().copied())
            }),
        }
    }
}

/// The result of validating a plan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ValidationReport {
    /// Every step applied and the goal holds at the end.
    pub valid: bool,
    /// Index (0-based) of the first step that could not be applied.
    pub failed_step: Option<usize>,
    /// Its unmet preconditions (or `unknown action`).
    pub unmet: Vec<String>,
    /// Goal literals unmet after the last step (when every step applied).
    pub unmet_goals: Vec<String>,
    /// Cost of the applied steps.
    pub cost: f64,
}

impl std::fmt::Display for ValidationReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.valid {
            return write!(f, "plan valid, cost {}", self.cost);
        }
        if let Some(i) = self.failed_step {
            return write!(f, "step {} fails: unmet {}", i + 1, self.unmet.join(", "));
        }
        write!(f, "goal not reached: unmet {}", self.unmet_goals.join(", "))
    }
}

/// Plan validation on the lifted task, as VAL does: each step's action is instantiated with
/// its arguments, its precondition evaluated on the current atoms and its effects applied,
/// so a plan is checked without grounding the task (a store of thousands of items grounds
/// into millions of operators, but its plans are checked in milliseconds).
struct LiftedRun<'a> {
    domain: &'a ast::Domain,
    eval: Evaluator,
    facts: AtomSet,
    fluents: HashMap<(String, Vec<String>), f64>,
    unit_cost: bool,
}

impl<'a> LiftedRun<'a> {
    /// `None` where the lifted check does not apply (derived predicates): the caller grounds.
    fn new(d: &'a ast::Domain, p: &ast::Problem) -> Option<Self> {
        if !d.derived.is_empty() {
            return None;
        }
        let sim_objects = {
            let mut objects: Vec<(String, ast::TypeRef)> = Vec::new();
            let mut seen = HashSet::new();
            for o in d.constants.iter().chain(&p.objects) {
                if seen.insert(o.name.name.to_ascii_lowercase()) {
                    objects.push((o.name.name.to_ascii_lowercase(), o.ty.clone()));
                }
            }
            objects
        };
        let eval = Evaluator {
            types: TypeTable::new(d),
            objects: sim_objects,
        };
        let mut facts = AtomSet::new();
        let mut fluents = HashMap::new();
        for e in &p.init {
            match e {
                ast::InitEntry::Atom(a) => {
                    facts.insert(lower(eval.atom_text(a, &[])));
                }
                ast::InitEntry::Assign(a, v) => {
                    fluents.insert(lower(eval.atom_text(a, &[])), *v);
                }
            }
        }
        Some(LiftedRun {
            domain: d,
            eval,
            facts,
            fluents,
            unit_cost: p.metric.is_none(),
        })
    }

    /// Applies `step`; its cost, or why it cannot be applied.
    fn apply(&mut self, step: &PlanStep) -> Result<f64, Unmet> {
        let unknown = || Unmet {
            step: step.to_string(),
            unknown_action: true,
            unmet: Vec::new(),
        };
        let a = self
            .domain
            .actions
            .iter()
            .find(|a| a.name.name.eq_ignore_ascii_case(&step.action))
            .ok_or_else(unknown)?;
        if a.params.len() != step.args.len() {
            return Err(unknown());
        }
        let mut env: Vec<(String, String)> = a
            .params
            .iter()
            .map(|p| p.name.name.clone())
            .zip(step.args.iter().map(|s| s.to_ascii_lowercase()))
            .collect();
        let mut unmet = Vec::new();
        let args: Vec<String> = env.iter().map(|(_, o)| o.clone()).collect();
        self.eval.check_args(&a.params, &args, &mut unmet);
        if let Some(pre) = &a.precondition {
            self.eval.unmet(pre, &mut env, &self.facts, &mut unmet);
        }
        if !unmet.is_empty() {
            return Err(Unmet {
                step: step.to_string(),
                unknown_action: false,
                unmet,
            });
        }
        let mut change = EffectSet::default();
        if let Some(e) = &a.effect {
            self.collect(e, &mut env, &mut change)
                .map_err(|why| Unmet {
                    step: step.to_string(),
                    unknown_action: false,
                    unmet: vec![why],
                })?;
        }
        for d in &change.del {
            self.facts.remove(d);
        }
        self.facts.extend(change.add);
        Ok(if self.unit_cost { 1.0 } else { change.cost })
    }

    /// Collects the effects of `e` under `env` (conditions read the state before the step).
    fn collect(
        &self,
        e: &ast::Effect,
        env: &mut Vec<(String, String)>,
        out: &mut EffectSet,
    ) -> Result<(), String> {
        match e {
            ast::Effect::Add(a) => out.add.push(lower(self.eval.atom_text(a, env))),
            ast::Effect::Delete(a) => out.del.push(lower(self.eval.atom_text(a, env))),
            ast::Effect::And(es) => {
                for e in es {
                    self.collect(e, env, out)?;
                }
            }
            ast::Effect::When(c, body) => {
                if self.eval.eval(c, env, &self.facts) {
                    self.collect(body, env, out)?;
                }
            }
            ast::Effect::Forall(vs, body) => self.collect_forall(vs, body, env, out)?,
            ast::Effect::Increase(target, expr) => {
                if target.predicate.name.eq_ignore_ascii_case("total-cost") {
                    out.cost += match expr {
                        ast::NumExpr::Number(n) => *n,
                        ast::NumExpr::Fluent(f) => {
                            let key = lower(self.eval.atom_text(f, env));
                            *self.fluents.get(&key).ok_or_else(|| {
                                format!("undefined fluent {}", fmt_atom(&key.0, &key.1))
                            })?
                        }
                    };
                }
            }
        }
        Ok(())
    }

    fn collect_forall(
        &self,
        vs: &[ast::Typed],
        body: &ast::Effect,
        env: &mut Vec<(String, String)>,
        out: &mut EffectSet,
    ) -> Result<(), String> {
        let Some((first, rest)) = vs.split_first() else {
            return self.collect(body, env, out);
        };
        for o in self.eval.objs(&first.ty) {
            env.push((first.name.name.clone(), o));
            let r = self.collect_forall(rest, body, env, out);
            env.pop();
            r?;
        }
        Ok(())
    }

    fn unmet_goals(&self, p: &ast::Problem) -> Vec<String> {
        let mut out = Vec::new();
        if let Some(g) = &p.goal {
            self.eval.unmet(g, &mut Vec::new(), &self.facts, &mut out);
        }
        out
    }
}

/// What one step adds, deletes and costs.
#[derive(Default)]
struct EffectSet {
    add: Vec<(String, Vec<String>)>,
    del: Vec<(String, Vec<String>)>,
    cost: f64,
}

fn lower((p, args): (String, Vec<String>)) -> (String, Vec<String>) {
    (
        p.to_ascii_lowercase(),
        args.into_iter().map(|a| a.to_ascii_lowercase()).collect(),
    )
}

/// Runs plans and reports the first failing step or the unmet goal facts.
///
/// ```
/// use shelfbot::planner::{parse_domain, parse_problem, Validator, PlanStep};
/// let d = parse_domain("(define (domain sw) (:predicates (on) (off))
///     (:action flip :parameters () :precondition (off) :effect (and (on) (not (off)))))", "sw.pddl").unwrap();
/// let p = parse_problem("(define (problem p) (:domain sw) (:init (off)) (:goal (on)))", "p.pddl").unwrap();
/// let flip = PlanStep::new("flip", &[]);
/// assert!(Validator::validate(&d, &p, &[flip.clone()]).unwrap().valid);
/// let r = Validator::validate(&d, &p, &[flip.clone(), flip]).unwrap();
/// assert_eq!(r.failed_step, Some(1));
/// assert_eq!(Validator::validate(&d, &p, &[]).unwrap().unmet_goals, vec!["(on)".to_string()]);
/// ```
pub struct Validator;

impl Validator {
    /// Validates `steps` on the task. The task is not grounded (each step is checked on the
    /// lifted actions, so this is fast on tasks of any size), except for domains with derived
    /// predicates, which go through a [`Simulator`].
    pub fn validate(
        d: &ast::Domain,
        p: &ast::Problem,
        steps: &[PlanStep],
    ) -> Result<ValidationReport, PlannerError> {
        validate_task(d, p)?;
        let Some(mut run) = LiftedRun::new(d, p) else {
            let sim = Simulator::new(d, p)?;
            return Ok(Self::validate_with(&sim, steps));
        };
        let mut cost = 0.0;
        for (i, st) in steps.iter().enumerate() {
            match run.apply(st) {
                Ok(c) => cost += c,
                Err(u) => {
                    return Ok(ValidationReport {
                        valid: false,
                        failed_step: Some(i),
                        unmet: if u.unknown_action {
                            vec!["unknown action".to_string()]
                        } else {
                            u.unmet
                        },
                        unmet_goals: Vec::new(),
                        cost,
                    })
                }
            }
        }
        let unmet_goals = run.unmet_goals(p);
        Ok(ValidationReport {
            valid: unmet_goals.is_empty(),
            failed_step: None,
            unmet: Vec::new(),
            unmet_goals,
            cost,
        })
    }

    /// Validates `steps` with an existing simulator.
    pub fn validate_with(sim: &Simulator, steps: &[PlanStep]) -> ValidationReport {
        let mut s = sim.initial_state();
        let mut cost = 0.0;
        for (i, st) in steps.iter().enumerate() {
            match sim.apply(&s, st) {
                Ok(n) => {
                    cost += sim.cost(st).unwrap_or(0.0);
                    s = n;
                }
                Err(u) => {
                    let unmet = if u.unknown_action {
                        vec!["unknown action".to_string()]
                    } else {
                        u.unmet
                    };
                    return ValidationReport {
                        valid: false,
                        failed_step: Some(i),
                        unmet,
                        unmet_goals: Vec::new(),
                        cost,
                    };
                }
            }
        }
        let unmet_goals = if sim.is_goal(&s) {
            Vec::new()
        } else {
            sim.unmet_goals(&s)
        };
        ValidationReport {
            valid: unmet_goals.is_empty(),
            failed_step: None,
            unmet: Vec::new(),
            unmet_goals,
            cost,
        }
    }
}
