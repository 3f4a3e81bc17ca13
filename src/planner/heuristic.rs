//! Heuristics behind one trait, and the registry that maps `--heuristic` names to them.
//!
//! | name | admissible | preferred operators |
//! |------|-----------|---------------------|
//! | `blind` | yes | no |
//! | `goalcount` | no (yes with unit costs... only per goal fact) | no |
//! | `hmax` | yes | no |
//! | `hadd` | no | no |
//! | `ff` | no | yes |
//! | `lmcut` | yes | no |
//! | `lmcount` | no | yes |
//!
//! All but `blind` and `goalcount` work on the delete relaxation, where conditional effects
//! become extra relaxed operators and axioms zero-cost ones; negative conditions are ignored.

use super::ground::GroundTask;
use super::state::{holds, Bits};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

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

/// Names and one-line docs of the registered heuristics.
pub const REGISTRY: &[(&str, &str)] = &[
    (
        "blind",
        "0 for goal states, else the cheapest action cost (admissible)",
    ),
    ("goalcount", "number of unsatisfied goal facts"),
    (
        "hmax",
        "max-cost of the goal in the delete relaxation (admissible)",
    ),
    ("hadd", "additive cost of the goal in the delete relaxation"),
    (
        "ff",
        "cost of a relaxed plan from h_add supporters; preferred operators",
    ),
    ("lmcut", "landmark-cut (admissible)"),
    (
        "lmcount",
        "landmark count with reached/required-again landmarks; preferred operators",
    ),
];

/// Builds a heuristic by name. With `unit_costs` the relaxation heuristics count every action
/// as 1 (as lama-first's `adapt_costs(one)`: greedy search for a plan fast, not a cheap one).
pub fn make(
    name: &str,
    task: &GroundTask,
    unit_costs: bool,
) -> Result<Box<dyn Heuristic>, super::PlannerError> {
    Ok(match name {
        "blind" => Box::new(Blind::new(task)),
        "goalcount" => Box::new(GoalCount::new(task)),
        "hmax" => Box::new(Relaxed::new(task, Kind::Max, unit_costs)),
        "hadd" => Box::new(Relaxed::new(task, Kind::Add, unit_costs)),
        "ff" => Box::new(Relaxed::new(task, Kind::Ff, unit_costs)),
        "lmcut" => Box::new(LmCut::new(task)),
        "lmcount" => Box::new(super::landmarks::LmCount::new(task)),
        _ => {
            return Err(super::PlannerError::Invalid(format!(
                "unknown heuristic `{name}` (known: {})",
                REGISTRY.iter().map(|r| r.0).collect::<Vec<_>>().join(", ")
            )))
        }
    })
}

fn goal_reached(task: &GroundTask, s: &Bits) -> bool {
    !task.goal_impossible
        && task.goal_pos.iter().all(|&f| holds(s, f))
        && !task.goal_neg.iter().any(|&f| holds(s, f))
}

/// The blind heuristic.
pub struct Blind {
    min_cost: f64,
    task_goal: (Vec<u32>, Vec<u32>, bool),
}

impl Blind {
    fn new(task: &GroundTask) -> Self {
        Blind {
            min_cost: task
                .ops
                .iter()
                .map(|o| o.cost)
                .fold(f64::INFINITY, f64::min)
                .min(1e300),
            task_goal: (
                task.goal_pos.clone(),
                task.goal_neg.clone(),
                task.goal_impossible,
            ),
        }
    }
}

impl Heuristic for Blind {
    fn name(&self) -> &'static str {
        "blind"
    }
    fn properties(&self) -> Properties {
        Properties {
            admissible: true,
            consistent: true,
            safe: true,
            preferred_operators: false,
        }
    }
    fn estimate(&mut self, s: &Bits, _: Option<&mut Vec<u32>>) -> Estimate {
        let (pos, neg, imp) = &self.task_goal;
        if !imp && pos.iter().all(|&f| holds(s, f)) && !neg.iter().any(|&f| holds(s, f)) {
            Estimate::Value(0.0)
        } else if self.min_cost.is_finite() {
            Estimate::Value(self.min_cost)
        } else {
            Estimate::Value(0.0)
        }
    }
}

/// The goal-count heuristic.
pub struct GoalCount {
    pos: Vec<u32>,
    neg: Vec<u32>,
}

impl GoalCount {
    fn new(task: &GroundTask) -> Self {
        GoalCount {
            pos: task.goal_pos.clone(),
            neg: task.goal_neg.clone(),
        }
    }
}

impl Heuristic for GoalCount {
    fn name(&self) -> &'static str {
        "goalcount"
    }
    fn properties(&self) -> Properties {
        Properties {
            admissible: false,
            consistent: false,
            safe: true,
            preferred_operators: false,
        }
    }
    fn estimate(&mut self, s: &Bits, _: Option<&mut Vec<u32>>) -> Estimate {
        let n = self.pos.iter().filter(|&&f| !holds(s, f)).count()
            + self.neg.iter().filter(|&&f| holds(s, f)).count();
        Estimate::Value(n as f64)
    }
}

/// A relaxed operator: preconditions, effects, cost, and the task operator (or `u32::MAX`
/// for axioms and the artificial goal).
#[derive(Debug, Clone)]
pub(crate) struct RelOp {
    pub(crate) pre: Vec<u32>,
    pub(crate) eff: Vec<u32>,
    pub(crate) cost: f64,
    pub(crate) op: u32,
}

/// The delete relaxation of a task, with an artificial goal fact.
pub(crate) struct Relaxation {
    /// relaxed facts: the task's, the artificial goal, then the negated facts
    pub(crate) nfacts: usize,
    /// number of task facts
    pub(crate) ntask: usize,
    /// (task fact, its negated relaxed fact)
    pub(crate) neg: Vec<(u32, u32)>,
    pub(crate) ops: Vec<RelOp>,
    /// relaxed ops per precondition fact
    pub(crate) pre_of: Vec<Vec<u32>>,
    /// relaxed ops per effect fact
    pub(crate) achievers: Vec<Vec<u32>>,
    pub(crate) goal_fact: u32,
}

impl Relaxation {
    pub(crate) fn new(task: &GroundTask, unit_costs: bool) -> Self {
        let n = task.facts.len();
        let goal_fact = n as u32;
        // negative conditions become positive conditions on a negated fact `not-f`: true where
        // `f` is false. For a fluent `f` the operators deleting `f` add it (as in Fast
        // Downward's SAS+ translation); for a derived `f` it gets the negated axioms (one per
        // way of falsifying a literal of every axiom for `f`), or is free when there are more
        // than `MAX_NEG_AXIOMS` ways.
        const MAX_NEG_AXIOMS: usize = 256;
        let mut neg_of = vec![u32::MAX; n];
        let mut neg: Vec<(u32, u32)> = Vec::new();
        let want = |f: u32, neg: &mut Vec<(u32, u32)>, neg_of: &mut Vec<u32>| -> u32 {
            let fu = f as usize;
            if fu < n && neg_of[fu] == u32::MAX {
                neg_of[fu] = n as u32 + 1 + neg.len() as u32;
                neg.push((f, neg_of[fu]));
            }
            neg_of.get(fu).copied().unwrap_or(u32::MAX)
        };
        for o in &task.ops {
            for &f in &o.pre_neg {
                want(f, &mut neg, &mut neg_of);
            }
            for c in &o.cond {
                for &f in &c.cond_neg {
                    want(f, &mut neg, &mut neg_of);
                }
            }
        }
        for a in &task.axioms {
            for &f in &a.body_neg {
                want(f, &mut neg, &mut neg_of);
            }
        }
        for &f in &task.goal_neg {
            want(f, &mut neg, &mut neg_of);
        }
        // negated axioms, for the derived facts needed negatively (a worklist: they may need
        // more negated facts)
        let mut by_head: Vec<Vec<u32>> = vec![Vec::new(); n];
        for (i, a) in task.axioms.iter().enumerate() {
            by_head[a.head as usize].push(i as u32);
        }
        let mut neg_axioms: Vec<(Vec<u32>, u32)> = Vec::new();
        let mut k = 0;
        while k < neg.len() {
            let (f, nf) = neg[k];
            k += 1;
            if !task.is_derived[f as usize] {
                continue;
            }
            let bodies: Vec<Vec<(u32, bool)>> = by_head[f as usize]
                .iter()
                .map(|&i| {
                    let a = &task.axioms[i as usize];
                    a.body_pos
                        .iter()
                        .map(|&x| (x, true))
                        .chain(a.body_neg.iter().map(|&x| (x, false)))
                        .collect()
                })
                .collect();
            let combos = bodies.iter().try_fold(1usize, |acc, b| {
                acc.checked_mul(b.len()).filter(|&c| c <= MAX_NEG_AXIOMS)
            });
            let Some(combos) = combos else {
                neg_axioms.push((Vec::new(), nf));
                continue;
            };
            for mut c in 0..combos {
                let mut pre = Vec::new();
                for b in &bodies {
                    let (x, positive) = b[c % b.len()];
                    c /= b.len();
                    pre.push(if positive {
                        want(x, &mut neg, &mut neg_of)
                    } else {
                        x
                    });
                }
                pre.sort_unstable();
                pre.dedup();
                neg_axioms.push((pre, nf));
            }
        }
        let negs = |fs: &[u32]| -> Vec<u32> {
            fs.iter()
                .filter_map(|&f| neg_of.get(f as usize).copied())
                .filter(|&x| x != u32::MAX)
                .collect()
        };
        let nfacts = n + 1 + neg.len();
        let mut ops = Vec::new();
        for (i, o) in task.ops.iter().enumerate() {
            let cost = if unit_costs { 1.0 } else { o.cost };
            let mut pre = o.pre_pos.clone();
            pre.extend(negs(&o.pre_neg));
            let mut eff = o.add.clone();
            eff.extend(negs(&o.del));
            if !eff.is_empty() {
                ops.push(RelOp {
                    pre: pre.clone(),
                    eff,
                    cost,
                    op: i as u32,
                });
            }
            for c in &o.cond {
                let e = if c.add {
                    c.fact
                } else {
                    match neg_of[c.fact as usize] {
                        u32::MAX => continue,
                        x => x,
                    }
                };
                let mut p = pre.clone();
                p.extend(&c.cond_pos);
                p.extend(negs(&c.cond_neg));
                p.sort_unstable();
                p.dedup();
                ops.push(RelOp {
                    pre: p,
                    eff: vec![e],
                    cost,
                    op: i as u32,
                });
            }
        }
        for a in &task.axioms {
            let mut pre = a.body_pos.clone();
            pre.extend(negs(&a.body_neg));
            ops.push(RelOp {
                pre,
                eff: vec![a.head],
                cost: 0.0,
                op: u32::MAX,
            });
        }
        for (pre, nf) in neg_axioms {
            ops.push(RelOp {
                pre,
                eff: vec![nf],
                cost: 0.0,
                op: u32::MAX,
            });
        }
        ops.push(RelOp {
            pre: if task.goal_impossible {
                vec![u32::MAX - 1]
            } else {
                let mut g = task.goal_pos.clone();
                g.extend(negs(&task.goal_neg));
                g
            },
            eff: vec![goal_fact],
            cost: 0.0,
            op: u32::MAX,
        });
        let mut pre_of = vec![Vec::new(); nfacts];
        for (i, o) in ops.iter().enumerate() {
            for &f in &o.pre {
                if let Some(v) = pre_of.get_mut(f as usize) {
                    v.push(i as u32);
                }
            }
        }
        let mut achievers = vec![Vec::new(); nfacts];
        for (i, o) in ops.iter().enumerate() {
            for &e in &o.eff {
                achievers[e as usize].push(i as u32);
            }
        }
        Relaxation {
            nfacts,
            ntask: n,
            neg,
            ops,
            pre_of,
            achievers,
            goal_fact,
        }
    }

    /// Calls `f` on every relaxed fact true in `s`: its true task facts, and the negated
    /// facts of its false ones.
    #[inline]
    pub(crate) fn seed(&self, s: &Bits, f: impl FnMut(u32)) {
        seed_facts(s, self.ntask, &self.neg, f)
    }
}

/// Calls `f` on every relaxed fact true in `s`: its true task facts (those below `ntask`),
/// and the negated fact `nf` of each `(base, nf)` in `neg` whose `base` is false.
#[inline]
fn seed_facts(s: &Bits, ntask: usize, neg: &[(u32, u32)], mut f: impl FnMut(u32)) {
    for t in super::state::true_facts(s) {
        if (t as usize) < ntask {
            f(t);
        }
    }
    for &(base, nf) in neg {
        if !holds(s, base) {
            f(nf);
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Max,
    Add,
    Ff,
}

fn key(c: f64) -> u64 {
    c.to_bits() // non-negative floats order as their bits
}

/// h_max, h_add and h_FF.
///
/// The relaxation is packed into flat arrays (preconditions, effects, precondition-of and the
/// operator data side by side), the exploration runs on [`CostQueue`] (buckets on integer
/// costs) and no memory is allocated per evaluation.
struct Relaxed {
    kind: Kind,
    goal_fact: u32,
    ntask: usize,
    neg: Vec<(u32, u32)>,
    /// relaxed op `i`: preconditions `pre[pre_at[i]..pre_at[i+1]]`
    pre_at: Vec<u32>,
    pre: Vec<u32>,
    eff_at: Vec<u32>,
    eff: Vec<u32>,
    /// relaxed ops with fact `f` as precondition
    pre_of_at: Vec<u32>,
    pre_of: Vec<u32>,
    op_cost: Vec<f64>,
    /// task operator of each relaxed op (`u32::MAX`: axiom or the artificial goal)
    task_op: Vec<u32>,
    /// relaxed ops without preconditions
    no_pre: Vec<u32>,
    /// precondition count of each relaxed op
    npre: Vec<u32>,
    cost: Vec<f64>,
    supporter: Vec<u32>,
    unsat: Vec<u32>,
    opval: Vec<f64>,
    queue: CostQueue,
    marked: Vec<bool>,
    op_marked: Vec<bool>,
    stack: Vec<u32>,
}

impl Relaxed {
    fn new(task: &GroundTask, kind: Kind, unit_costs: bool) -> Self {
        let r = Relaxation::new(task, unit_costs);
        let nf = r.nfacts;
        let no = r.ops.len();
        // `u32::MAX - 1` marks an impossible goal: a precondition nothing reaches
        let impossible = nf as u32;
        let pres: Vec<Vec<u32>> = r
            .ops
            .iter()
            .map(|o| {
                o.pre
                    .iter()
                    .map(|&q| if (q as usize) < nf { q } else { impossible })
                    .collect()
            })
            .collect();
        let mut pre_of = vec![Vec::new(); nf + 1];
        for (i, p) in pres.iter().enumerate() {
            for &f in p {
                pre_of[f as usize].push(i as u32);
            }
        }
        let (pre_at, pre) = pack(&pres);
        let (eff_at, eff) = pack(&r.ops.iter().map(|o| o.eff.clone()).collect::<Vec<_>>());
        let (pre_of_at, pre_of) = pack(&pre_of);
        let op_cost: Vec<f64> = r.ops.iter().map(|o| o.cost).collect();
        let integral = op_cost.iter().all(|&c| c >= 0.0 && c.fract() == 0.0);
        Relaxed {
            kind,
            goal_fact: r.goal_fact,
            ntask: r.ntask,
            neg: r.neg.clone(),
            npre: pres.iter().map(|p| p.len() as u32).collect(),
            no_pre: (0..no as u32)
                .filter(|&i| pres[i as usize].is_empty())
                .collect(),
            task_op: r.ops.iter().map(|o| o.op).collect(),
            pre_at,
            pre,
            eff_at,
            eff,
            pre_of_at,
            pre_of,
            op_cost,
            cost: vec![f64::INFINITY; nf + 1],
            supporter: vec![u32::MAX; nf + 1],
            unsat: vec![0; no],
            opval: vec![0.0; no],
            queue: CostQueue::new(integral),
            marked: vec![false; nf + 1],
            op_marked: vec![false; no],
            stack: Vec::new(),
        }
    }

    fn explore(&mut self, s: &Bits) {
        let Relaxed {
            kind,
            goal_fact,
            ntask,
            neg,
            eff_at,
            eff,
            pre_of_at,
            pre_of,
            op_cost,
            no_pre,
            npre,
            cost,
            supporter,
            unsat,
            opval,
            queue,
            ..
        } = self;
        cost.fill(f64::INFINITY);
        supporter.fill(u32::MAX);
        unsat.copy_from_slice(npre);
        opval.fill(0.0);
        queue.clear();
        seed_facts(s, *ntask, neg, |f| {
            cost[f as usize] = 0.0;
            queue.push(0.0, f);
        });
        let mut fire = |i: usize, v: f64, cost: &mut [f64], queue: &mut CostQueue| {
            let c = v + op_cost[i];
            for &e in &eff[eff_at[i] as usize..eff_at[i + 1] as usize] {
                let eu = e as usize;
                if c < cost[eu] {
                    cost[eu] = c;
                    supporter[eu] = i as u32;
                    queue.push(c, e);
                }
            }
        };
        for &i in no_pre.iter() {
            fire(i as usize, 0.0, cost, queue);
        }
        let max = *kind == Kind::Max;
        while let Some((c, f)) = queue.pop() {
            let fu = f as usize;
            if c > cost[fu] {
                continue;
            }
            if f == *goal_fact {
                break;
            }
            for &i in &pre_of[pre_of_at[fu] as usize..pre_of_at[fu + 1] as usize] {
                let i = i as usize;
                let v = if max { opval[i].max(c) } else { opval[i] + c };
                opval[i] = v;
                unsat[i] -= 1;
                if unsat[i] == 0 {
                    fire(i, v, cost, queue);
                }
            }
        }
    }
}

impl Heuristic for Relaxed {
    fn name(&self) -> &'static str {
        match self.kind {
            Kind::Max => "hmax",
            Kind::Add => "hadd",
            Kind::Ff => "ff",
        }
    }
    fn properties(&self) -> Properties {
        Properties {
            admissible: self.kind == Kind::Max,
            consistent: self.kind == Kind::Max,
            safe: true,
            preferred_operators: self.kind == Kind::Ff,
        }
    }
    fn estimate(&mut self, s: &Bits, preferred: Option<&mut Vec<u32>>) -> Estimate {
        self.explore(s);
        let g = self.cost[self.goal_fact as usize];
        if !g.is_finite() {
            return Estimate::DeadEnd;
        }
        if self.kind != Kind::Ff {
            return Estimate::Value(g);
        }
        // relaxed plan extraction from the h_add supporters
        self.marked.fill(false);
        self.op_marked.fill(false);
        self.stack.clear();
        self.stack.push(self.goal_fact);
        let mut h = 0.0;
        let mut pref = preferred;
        while let Some(f) = self.stack.pop() {
            if self.marked[f as usize] {
                continue;
            }
            self.marked[f as usize] = true;
            let sup = self.supporter[f as usize];
            if sup == u32::MAX {
                continue;
            }
            let su = sup as usize;
            let pre = &self.pre[self.pre_at[su] as usize..self.pre_at[su + 1] as usize];
            if !self.op_marked[su] {
                self.op_marked[su] = true;
                let task_op = self.task_op[su];
                if task_op != u32::MAX {
                    h += self.op_cost[su];
                    if let Some(p) = pref.as_deref_mut() {
                        if pre.iter().all(|&q| self.cost[q as usize] == 0.0) {
                            p.push(task_op);
                        }
                    }
                }
                for &q in pre {
                    if !self.marked[q as usize] {
                        self.stack.push(q);
                    }
                }
            }
        }
        if let Some(p) = pref {
            p.sort_unstable();
            p.dedup();
        }
        Estimate::Value(h)
    }
}

/// A monotone priority queue of facts keyed by exact cost: buckets for small integer costs
/// (unit and most IPC action costs), a binary heap for the rest (larger or fractional costs).
///
/// Costs pushed after a pop are never below the popped one (Dijkstra order), and every bucket
/// cost is below every heap cost, so buckets drain first.
struct CostQueue {
    integral: bool,
    buckets: Vec<Vec<u32>>,
    cur: usize,
    in_buckets: usize,
    heap: BinaryHeap<Reverse<(u64, u32)>>,
}

/// Costs below this go to buckets (when every operator cost is an integer).
const BUCKETS: f64 = 65536.0;

impl CostQueue {
    fn new(integral: bool) -> Self {
        CostQueue {
            integral,
            buckets: Vec::new(),
            cur: 0,
            in_buckets: 0,
            heap: BinaryHeap::new(),
        }
    }
    fn clear(&mut self) {
        if self.in_buckets > 0 {
            for b in self.buckets.iter_mut().skip(self.cur) {
                b.clear();
            }
        }
        self.cur = 0;
        self.in_buckets = 0;
        self.heap.clear();
    }
    #[inline]
    fn push(&mut self, c: f64, f: u32) {
        if self.integral && c < BUCKETS {
            let k = c as usize;
            if k >= self.buckets.len() {
                self.buckets.resize_with(k + 1, Vec::new);
            }
            if k < self.cur {
                self.cur = k;
            }
            self.buckets[k].push(f);
            self.in_buckets += 1;
        } else {
            self.heap.push(Reverse((key(c), f)));
        }
    }
    #[inline]
    fn pop(&mut self) -> Option<(f64, u32)> {
        if self.in_buckets > 0 {
            while self.buckets[self.cur].is_empty() {
                self.cur += 1;
            }
            self.in_buckets -= 1;
            return self.buckets[self.cur].pop().map(|f| (self.cur as f64, f));
        }
        self.heap
            .pop()
            .map(|Reverse((k, f))| (f64::from_bits(k), f))
    }
}

/// The landmark-cut heuristic (Helmert & Domshlak 2009).
///
/// Operators are packed into flat arrays (preconditions, effects and the precondition-of
/// index); h_max uses a bucket queue on integer costs and is updated incrementally after each
/// cut, and no memory is allocated per evaluation.
pub struct LmCut {
    ntask: usize,
    neg: Vec<(u32, u32)>,
    goal_fact: u32,
    init_fact: u32,
    /// relaxed operator `i`: preconditions `pre[pre_at[i]..pre_at[i+1]]`
    pre_at: Vec<u32>,
    pre: Vec<u32>,
    eff_at: Vec<u32>,
    eff: Vec<u32>,
    /// relaxed ops with fact `f` as precondition: `pre_of[pre_of_at[f]..pre_of_at[f+1]]`
    pre_of_at: Vec<u32>,
    pre_of: Vec<u32>,
    /// relaxed ops adding fact `f`
    ach_at: Vec<u32>,
    ach: Vec<u32>,
    /// cost slot per relaxed op (shared by the relaxed ops of one task operator)
    slot: Vec<u32>,
    base_cost: Vec<f64>,
    cost: Vec<f64>,
    hmax: Vec<f64>,
    unsat: Vec<u32>,
    opmax: Vec<f64>,
    supp: Vec<u32>,
    queue: CostQueue,
    goal_zone: Vec<bool>,
    reached: Vec<bool>,
    stack: Vec<u32>,
    cut: Vec<u32>,
    slots: Vec<u32>,
    zone_list: Vec<u32>,
    reached_list: Vec<u32>,
}

fn pack(lists: &[Vec<u32>]) -> (Vec<u32>, Vec<u32>) {
    let mut at = Vec::with_capacity(lists.len() + 1);
    let mut flat = Vec::new();
    at.push(0);
    for l in lists {
        flat.extend_from_slice(l);
        at.push(flat.len() as u32);
    }
    (at, flat)
}

/// The invariants the unchecked indexing of [`LmCut`]'s inner loops relies on: every op in
/// `pre_of` is below `no` (the length of the per-op arrays, and `eff_at` has `no + 1`
/// entries), and every fact in `eff` is below `nf` (the length of the per-fact arrays).
fn check_indices(nf: usize, no: usize, pre_of: &[u32], eff: &[u32], eff_at: &[u32]) {
    assert!(pre_of.iter().all(|&i| (i as usize) < no));
    assert!(eff.iter().all(|&e| (e as usize) < nf));
    assert_eq!(eff_at.len(), no + 1);
    assert!(eff_at.windows(2).all(|w| w[0] <= w[1]) && eff_at[no] as usize == eff.len());
}

impl LmCut {
    fn new(task: &GroundTask) -> Self {
        let mut r = Relaxation::new(task, false);
        // an artificial init fact: operators without preconditions need it
        let init_fact = r.nfacts as u32;
        r.nfacts += 1;
        for o in r.ops.iter_mut() {
            if o.pre.is_empty() {
                o.pre.push(init_fact);
            }
            // drop the impossible-goal marker (the goal is then unreachable)
            o.pre
                .retain(|&q| (q as usize) < r.nfacts || q == u32::MAX - 1);
        }
        let impossible = r.ops.iter().any(|o| o.pre.contains(&(u32::MAX - 1)));
        let mut slot = Vec::new();
        let mut base_cost = Vec::new();
        let mut by_op: std::collections::HashMap<u32, u32> = Default::default();
        for o in &r.ops {
            if o.op == u32::MAX {
                slot.push(base_cost.len() as u32);
                base_cost.push(o.cost);
            } else {
                let next = base_cost.len() as u32;
                let s = *by_op.entry(o.op).or_insert(next);
                if s == next {
                    base_cost.push(o.cost);
                }
                slot.push(s);
            }
        }
        let nf = r.nfacts;
        let no = r.ops.len();
        let mut pre_lists: Vec<Vec<u32>> = r.ops.iter().map(|o| o.pre.clone()).collect();
        if impossible {
            // an unreachable precondition: a fact no operator adds and no state holds
            for p in pre_lists.iter_mut() {
                p.retain(|&q| q != u32::MAX - 1);
            }
        }
        let mut pre_of = vec![Vec::new(); nf];
        let mut achievers = vec![Vec::new(); nf];
        for (i, o) in r.ops.iter().enumerate() {
            for &f in &pre_lists[i] {
                pre_of[f as usize].push(i as u32);
            }
            for &e in &o.eff {
                achievers[e as usize].push(i as u32);
            }
        }
        if impossible {
            // the goal operator can never fire
            let gi = no - 1;
            pre_lists[gi].push(r.goal_fact);
            pre_of[r.goal_fact as usize].push(gi as u32);
        }
        let (pre_at, pre) = pack(&pre_lists);
        let (eff_at, eff) = pack(&r.ops.iter().map(|o| o.eff.clone()).collect::<Vec<_>>());
        let (pre_of_at, pre_of) = pack(&pre_of);
        let (ach_at, ach) = pack(&achievers);
        check_indices(nf, no, &pre_of, &eff, &eff_at);
        let integral = base_cost.iter().all(|&c| c >= 0.0 && c.fract() == 0.0);
        LmCut {
            ntask: r.ntask,
            neg: r.neg.clone(),
            goal_fact: r.goal_fact,
            init_fact,
            pre_at,
            pre,
            eff_at,
            eff,
            pre_of_at,
            pre_of,
            ach_at,
            ach,
            slot,
            cost: base_cost.clone(),
            base_cost,
            hmax: vec![f64::INFINITY; nf],
            unsat: vec![0; no],
            opmax: vec![0.0; no],
            supp: vec![u32::MAX; no],
            queue: CostQueue::new(integral),
            goal_zone: vec![false; nf],
            reached: vec![false; nf],
            stack: Vec::new(),
            cut: Vec::new(),
            slots: Vec::new(),
            zone_list: Vec::new(),
            reached_list: Vec::new(),
        }
    }

    fn compute_hmax(&mut self, s: &Bits) {
        let LmCut {
            hmax,
            queue,
            unsat,
            pre_at,
            opmax,
            supp,
            ntask,
            neg,
            init_fact,
            pre_of_at,
            pre_of,
            eff_at,
            eff,
            cost,
            slot,
            ..
        } = self;
        hmax.fill(f64::INFINITY);
        queue.clear();
        for (u, w) in unsat.iter_mut().zip(pre_at.windows(2)) {
            *u = w[1] - w[0];
        }
        opmax.fill(-1.0);
        supp.fill(u32::MAX);
        seed_facts(s, *ntask, neg, |f| {
            hmax[f as usize] = 0.0;
            queue.push(0.0, f);
        });
        hmax[*init_fact as usize] = 0.0;
        queue.push(0.0, *init_fact);
        while let Some((c, f)) = queue.pop() {
            let fu = f as usize;
            if c > hmax[fu] {
                continue;
            }
            for &i in &pre_of[pre_of_at[fu] as usize..pre_of_at[fu + 1] as usize] {
                let i = i as usize;
                unsat[i] -= 1;
                if unsat[i] == 0 {
                    // facts leave the queue in order of cost: the last precondition is the
                    // one of largest h_max, the supporter
                    opmax[i] = c;
                    supp[i] = f;
                    let v = c + cost[slot[i] as usize];
                    for &e in &eff[eff_at[i] as usize..eff_at[i + 1] as usize] {
                        let h = &mut hmax[e as usize];
                        if v < *h {
                            *h = v;
                            queue.push(v, e);
                        }
                    }
                }
            }
        }
    }

    /// Re-propagates h_max after the costs of the cut decreased (values only decrease).
    fn update_hmax(&mut self) {
        let LmCut {
            hmax,
            queue,
            pre_at,
            pre,
            opmax,
            supp,
            pre_of_at,
            pre_of,
            eff_at,
            eff,
            cost,
            slot,
            cut,
            ..
        } = self;
        queue.clear();
        for &i in cut.iter() {
            let i = i as usize;
            let v = opmax[i] + cost[slot[i] as usize];
            for &e in &eff[eff_at[i] as usize..eff_at[i + 1] as usize] {
                let h = &mut hmax[e as usize];
                if v < *h {
                    *h = v;
                    queue.push(v, e);
                }
            }
        }
        while let Some((c, f)) = queue.pop() {
            let fu = f as usize;
            if c > hmax[fu] {
                continue;
            }
            for &i in &pre_of[pre_of_at[fu] as usize..pre_of_at[fu + 1] as usize] {
                let i = i as usize;
                // the supporter is the precondition of largest h_max: the operator's value
                // can only fall when its supporter's does (as Fast Downward's incremental
                // h_max); `supp` is set only for ops whose preconditions are all reached
                // SAFETY: `check_indices` (in `LmCut::new`): ops in `pre_of` index `supp`
                // and `opmax`.
                if unsafe { *supp.get_unchecked(i) != f || c >= *opmax.get_unchecked(i) } {
                    continue;
                }
                let (mut m, mut sp) = (-1.0f64, u32::MAX);
                for &q in &pre[pre_at[i] as usize..pre_at[i + 1] as usize] {
                    let hq = hmax[q as usize];
                    if hq > m {
                        m = hq;
                        sp = q;
                    }
                }
                if m >= opmax[i] && sp == supp[i] {
                    continue;
                }
                opmax[i] = m;
                supp[i] = sp;
                let v = m + cost[slot[i] as usize];
                for &e in &eff[eff_at[i] as usize..eff_at[i + 1] as usize] {
                    let h = &mut hmax[e as usize];
                    if v < *h {
                        *h = v;
                        queue.push(v, e);
                    }
                }
            }
        }
    }
}

impl LmCut {
    /// The cut: operators, reached from the state along their h_max supporters without
    /// entering the goal zone, that add a fact of the goal zone.
    fn forward_cut(&mut self, s: &Bits) {
        let LmCut {
            reached,
            reached_list,
            goal_zone,
            ntask,
            neg,
            init_fact,
            pre_of_at,
            pre_of,
            eff_at,
            eff,
            supp,
            cut,
            ..
        } = self;
        for &f in reached_list.iter() {
            reached[f as usize] = false;
        }
        reached_list.clear();
        // `reached_list` is also the work queue (breadth first): the facts reached and the
        // cut do not depend on the order
        seed_facts(s, *ntask, neg, |f| {
            if !goal_zone[f as usize] {
                reached[f as usize] = true;
                reached_list.push(f);
            }
        });
        reached[*init_fact as usize] = true;
        reached_list.push(*init_fact);
        cut.clear();
        let mut head = 0;
        while head < reached_list.len() {
            let f = reached_list[head];
            head += 1;
            let fu = f as usize;
            let ops = &pre_of[pre_of_at[fu] as usize..pre_of_at[fu + 1] as usize];
            for &i in ops {
                let iu = i as usize;
                // SAFETY: `LmCut::new` checks that every op in `pre_of` is below
                // `supp.len()` and `eff_at.len() - 1`, and every fact in `eff` below
                // `goal_zone.len()` and `reached.len()` (`check_indices`).
                let (a, b) = unsafe {
                    // `supp` is set only once every precondition is reached
                    if *supp.get_unchecked(iu) != f {
                        continue;
                    }
                    (
                        *eff_at.get_unchecked(iu) as usize,
                        *eff_at.get_unchecked(iu + 1) as usize,
                    )
                };
                let effs = &eff[a..b];
                // as Fast Downward: an op reaching the goal zone is in the cut, and its other
                // effects are not explored
                // SAFETY: facts in `eff` are below `goal_zone.len()` (`check_indices`)
                if effs
                    .iter()
                    .any(|&e| unsafe { *goal_zone.get_unchecked(e as usize) })
                {
                    cut.push(i);
                } else {
                    for &e in effs {
                        // SAFETY: facts in `eff` are below `reached.len()` (`check_indices`)
                        let r = unsafe { reached.get_unchecked_mut(e as usize) };
                        if !*r {
                            *r = true;
                            reached_list.push(e);
                        }
                    }
                }
            }
        }
    }
}

impl Heuristic for LmCut {
    fn name(&self) -> &'static str {
        "lmcut"
    }
    fn properties(&self) -> Properties {
        Properties {
            admissible: true,
            consistent: false,
            safe: true,
            preferred_operators: false,
        }
    }
    fn estimate(&mut self, s: &Bits, _: Option<&mut Vec<u32>>) -> Estimate {
        self.cost.copy_from_slice(&self.base_cost);
        let goal = self.goal_fact as usize;
        let mut h = 0.0;
        self.compute_hmax(s);
        loop {
            if !self.hmax[goal].is_finite() {
                return Estimate::DeadEnd;
            }
            if self.hmax[goal] <= 0.0 {
                break;
            }
            // goal zone: facts from which the goal is reached by zero-cost operators
            for &f in &self.zone_list {
                self.goal_zone[f as usize] = false;
            }
            self.zone_list.clear();
            self.goal_zone[goal] = true;
            self.zone_list.push(goal as u32);
            self.stack.clear();
            self.stack.push(goal as u32);
            while let Some(f) = self.stack.pop() {
                for k in self.ach_at[f as usize] as usize..self.ach_at[f as usize + 1] as usize {
                    let iu = self.ach[k] as usize;
                    if self.unsat[iu] == 0
                        && self.supp[iu] != u32::MAX
                        && self.cost[self.slot[iu] as usize] == 0.0
                    {
                        let sp = self.supp[iu] as usize;
                        if !self.goal_zone[sp] {
                            self.goal_zone[sp] = true;
                            self.zone_list.push(sp as u32);
                            self.stack.push(sp as u32);
                        }
                    }
                }
            }
            // forward from the state, stopping at the goal zone
            self.forward_cut(s);
            let m = self
                .cut
                .iter()
                .map(|&i| self.cost[self.slot[i as usize] as usize])
                .fold(f64::INFINITY, f64::min);
            if !m.is_finite() || m <= 0.0 {
                // no progress possible (should not happen); stay admissible
                break;
            }
            h += m;
            self.slots.clear();
            for &i in &self.cut {
                self.slots.push(self.slot[i as usize]);
            }
            self.slots.sort_unstable();
            self.slots.dedup();
            for &sl in &self.slots {
                self.cost[sl as usize] -= m;
            }
            self.update_hmax();
        }
        Estimate::Value(h)
    }
}

/// True when `s` is a goal state of `task`.
pub fn is_goal(task: &GroundTask, s: &Bits) -> bool {
    goal_reached(task, s)
}
