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
struct RelOp {
    pre: Vec<u32>,
    eff: Vec<u32>,
    cost: f64,
    op: u32,
}

/// The delete relaxation of a task, with an artificial goal fact.
struct Relaxation {
    nfacts: usize,
    ops: Vec<RelOp>,
    /// relaxed ops per precondition fact
    pre_of: Vec<Vec<u32>>,
    goal_fact: u32,
}

impl Relaxation {
    fn new(task: &GroundTask, unit_costs: bool) -> Self {
        let n = task.facts.len();
        let goal_fact = n as u32;
        let mut ops = Vec::new();
        for (i, o) in task.ops.iter().enumerate() {
            let cost = if unit_costs { 1.0 } else { o.cost };
            if !o.add.is_empty() {
                ops.push(RelOp {
                    pre: o.pre_pos.clone(),
                    eff: o.add.clone(),
                    cost,
                    op: i as u32,
                });
            }
            for c in o.cond.iter().filter(|c| c.add) {
                let mut pre = o.pre_pos.clone();
                pre.extend(&c.cond_pos);
                pre.sort_unstable();
                pre.dedup();
                ops.push(RelOp {
                    pre,
                    eff: vec![c.fact],
                    cost,
                    op: i as u32,
                });
            }
        }
        for a in &task.axioms {
            ops.push(RelOp {
                pre: a.body_pos.clone(),
                eff: vec![a.head],
                cost: 0.0,
                op: u32::MAX,
            });
        }
        ops.push(RelOp {
            pre: if task.goal_impossible {
                vec![u32::MAX - 1]
            } else {
                task.goal_pos.clone()
            },
            eff: vec![goal_fact],
            cost: 0.0,
            op: u32::MAX,
        });
        let mut pre_of = vec![Vec::new(); n + 1];
        for (i, o) in ops.iter().enumerate() {
            for &f in &o.pre {
                if let Some(v) = pre_of.get_mut(f as usize) {
                    v.push(i as u32);
                }
            }
        }
        Relaxation {
            nfacts: n + 1,
            ops,
            pre_of,
            goal_fact,
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Max,
    Add,
    Ff,
}

/// h_max, h_add and h_FF.
struct Relaxed {
    r: Relaxation,
    kind: Kind,
    cost: Vec<f64>,
    supporter: Vec<u32>,
    unsat: Vec<u32>,
    opval: Vec<f64>,
    heap: BinaryHeap<Reverse<(u64, u32)>>,
    marked: Vec<bool>,
    op_marked: Vec<bool>,
    stack: Vec<u32>,
}

fn key(c: f64) -> u64 {
    c.to_bits() // non-negative floats order as their bits
}

impl Relaxed {
    fn new(task: &GroundTask, kind: Kind, unit_costs: bool) -> Self {
        let r = Relaxation::new(task, unit_costs);
        let nf = r.nfacts;
        let no = r.ops.len();
        Relaxed {
            r,
            kind,
            cost: vec![f64::INFINITY; nf],
            supporter: vec![u32::MAX; nf],
            unsat: vec![0; no],
            opval: vec![0.0; no],
            heap: BinaryHeap::new(),
            marked: vec![false; nf],
            op_marked: vec![false; no],
            stack: Vec::new(),
        }
    }

    fn explore(&mut self, s: &Bits) {
        let nf = self.r.nfacts;
        self.cost.iter_mut().for_each(|c| *c = f64::INFINITY);
        self.supporter.iter_mut().for_each(|c| *c = u32::MAX);
        self.heap.clear();
        for (i, o) in self.r.ops.iter().enumerate() {
            self.unsat[i] = o.pre.len() as u32;
            self.opval[i] = 0.0;
        }
        for f in 0..nf - 1 {
            if holds(s, f as u32) {
                self.cost[f] = 0.0;
                self.heap.push(Reverse((0, f as u32)));
            }
        }
        for i in 0..self.r.ops.len() {
            if self.unsat[i] == 0 {
                self.fire(i, 0.0);
            }
        }
        while let Some(Reverse((k, f))) = self.heap.pop() {
            let c = f64::from_bits(k);
            if c > self.cost[f as usize] {
                continue;
            }
            if f == self.r.goal_fact {
                break;
            }
            for j in 0..self.r.pre_of[f as usize].len() {
                let i = self.r.pre_of[f as usize][j] as usize;
                self.opval[i] = match self.kind {
                    Kind::Max => self.opval[i].max(c),
                    _ => self.opval[i] + c,
                };
                self.unsat[i] -= 1;
                if self.unsat[i] == 0 {
                    let v = self.opval[i];
                    self.fire(i, v);
                }
            }
        }
    }

    fn fire(&mut self, i: usize, v: f64) {
        let c = v + self.r.ops[i].cost;
        for k in 0..self.r.ops[i].eff.len() {
            let e = self.r.ops[i].eff[k] as usize;
            if c < self.cost[e] {
                self.cost[e] = c;
                self.supporter[e] = i as u32;
                self.heap.push(Reverse((key(c), e as u32)));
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
        let g = self.cost[self.r.goal_fact as usize];
        if !g.is_finite() {
            return Estimate::DeadEnd;
        }
        if self.kind != Kind::Ff {
            return Estimate::Value(g);
        }
        // relaxed plan extraction from the h_add supporters
        self.marked.iter_mut().for_each(|m| *m = false);
        self.op_marked.iter_mut().for_each(|m| *m = false);
        self.stack.clear();
        self.stack.push(self.r.goal_fact);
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
            let o = &self.r.ops[sup as usize];
            if !self.op_marked[sup as usize] {
                self.op_marked[sup as usize] = true;
                let task_op = o.op;
                if task_op != u32::MAX {
                    h += o.cost;
                    if let Some(p) = pref.as_deref_mut() {
                        if o.pre.iter().all(|&q| self.cost[q as usize] == 0.0) {
                            p.push(task_op);
                        }
                    }
                }
                for &q in &o.pre {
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

/// The landmark-cut heuristic (Helmert & Domshlak 2009).
pub struct LmCut {
    r: Relaxation,
    /// cost slot per relaxed op (shared by the relaxed ops of one task operator)
    slot: Vec<u32>,
    base_cost: Vec<f64>,
    cost: Vec<f64>,
    hmax: Vec<f64>,
    unsat: Vec<u32>,
    opmax: Vec<f64>,
    supp: Vec<u32>,
    heap: BinaryHeap<Reverse<(u64, u32)>>,
    goal_zone: Vec<bool>,
    reached: Vec<bool>,
    stack: Vec<u32>,
    init_fact: u32,
    /// relaxed operators adding each fact
    achievers: Vec<Vec<u32>>,
}

impl LmCut {
    fn new(task: &GroundTask) -> Self {
        let mut r = Relaxation::new(task, false);
        // an artificial init fact: operators without preconditions need it
        let init_fact = r.nfacts as u32;
        r.nfacts += 1;
        r.pre_of.push(Vec::new());
        for (i, o) in r.ops.iter_mut().enumerate() {
            if o.pre.is_empty() {
                o.pre.push(init_fact);
                r.pre_of[init_fact as usize].push(i as u32);
            }
        }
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
        let mut achievers = vec![Vec::new(); nf];
        for (i, o) in r.ops.iter().enumerate() {
            for &e in &o.eff {
                achievers[e as usize].push(i as u32);
            }
        }
        LmCut {
            achievers,
            r,
            slot,
            cost: base_cost.clone(),
            base_cost,
            hmax: vec![f64::INFINITY; nf],
            unsat: vec![0; no],
            opmax: vec![0.0; no],
            supp: vec![u32::MAX; no],
            heap: BinaryHeap::new(),
            goal_zone: vec![false; nf],
            reached: vec![false; nf],
            stack: Vec::new(),
            init_fact,
        }
    }

    fn compute_hmax(&mut self, s: &Bits) {
        self.hmax.iter_mut().for_each(|c| *c = f64::INFINITY);
        self.heap.clear();
        for (i, o) in self.r.ops.iter().enumerate() {
            self.unsat[i] = o.pre.len() as u32;
            self.opmax[i] = -1.0;
            self.supp[i] = u32::MAX;
        }
        let n = self.r.nfacts - 2; // task facts (goal and init facts are artificial)
        for f in 0..n {
            if holds(s, f as u32) {
                self.hmax[f] = 0.0;
                self.heap.push(Reverse((0, f as u32)));
            }
        }
        self.hmax[self.init_fact as usize] = 0.0;
        self.heap.push(Reverse((0, self.init_fact)));
        while let Some(Reverse((k, f))) = self.heap.pop() {
            let c = f64::from_bits(k);
            if c > self.hmax[f as usize] {
                continue;
            }
            for j in 0..self.r.pre_of[f as usize].len() {
                let i = self.r.pre_of[f as usize][j] as usize;
                if c > self.opmax[i] {
                    self.opmax[i] = c;
                    self.supp[i] = f;
                }
                self.unsat[i] -= 1;
                if self.unsat[i] == 0 {
                    let v = self.opmax[i] + self.cost[self.slot[i] as usize];
                    for k in 0..self.r.ops[i].eff.len() {
                        let e = self.r.ops[i].eff[k] as usize;
                        if v < self.hmax[e] {
                            self.hmax[e] = v;
                            self.heap.push(Reverse((key(v), e as u32)));
                        }
                    }
                }
            }
        }
    }
}

impl LmCut {
    /// Re-propagates h_max after the costs of `cut` decreased (values only decrease).
    fn update_hmax(&mut self, cut: &[u32]) {
        self.heap.clear();
        for &i in cut {
            let iu = i as usize;
            let v = self.opmax[iu] + self.cost[self.slot[iu] as usize];
            for k in 0..self.r.ops[iu].eff.len() {
                let e = self.r.ops[iu].eff[k] as usize;
                if v < self.hmax[e] {
                    self.hmax[e] = v;
                    self.heap.push(Reverse((key(v), e as u32)));
                }
            }
        }
        while let Some(Reverse((k, f))) = self.heap.pop() {
            let c = f64::from_bits(k);
            if c > self.hmax[f as usize] {
                continue;
            }
            for j in 0..self.r.pre_of[f as usize].len() {
                let i = self.r.pre_of[f as usize][j] as usize;
                if self.unsat[i] != 0 {
                    continue;
                }
                let (mut m, mut sp) = (-1.0f64, u32::MAX);
                for &q in &self.r.ops[i].pre {
                    let hq = self.hmax[q as usize];
                    if hq > m {
                        m = hq;
                        sp = q;
                    }
                }
                self.opmax[i] = m;
                self.supp[i] = sp;
                let v = m + self.cost[self.slot[i] as usize];
                for k in 0..self.r.ops[i].eff.len() {
                    let e = self.r.ops[i].eff[k] as usize;
                    if v < self.hmax[e] {
                        self.hmax[e] = v;
                        self.heap.push(Reverse((key(v), e as u32)));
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
        let goal = self.r.goal_fact as usize;
        let mut h = 0.0;
        let mut cut: Vec<u32> = Vec::new();
        let mut first = true;
        loop {
            if first {
                self.compute_hmax(s);
                first = false;
            } else {
                self.update_hmax(&cut);
            }
            if !self.hmax[goal].is_finite() {
                return Estimate::DeadEnd;
            }
            if self.hmax[goal] <= 0.0 {
                break;
            }
            // goal zone: facts from which the goal is reached by zero-cost operators
            self.goal_zone.iter_mut().for_each(|g| *g = false);
            self.goal_zone[goal] = true;
            self.stack.clear();
            self.stack.push(goal as u32);
            while let Some(f) = self.stack.pop() {
                for &i in &self.achievers[f as usize] {
                    let iu = i as usize;
                    if self.unsat[iu] == 0
                        && self.supp[iu] != u32::MAX
                        && self.cost[self.slot[iu] as usize] == 0.0
                    {
                        let sp = self.supp[i as usize] as usize;
                        if !self.goal_zone[sp] {
                            self.goal_zone[sp] = true;
                            self.stack.push(sp as u32);
                        }
                    }
                }
            }
            // forward from the state, stopping at the goal zone
            self.reached.iter_mut().for_each(|r| *r = false);
            self.stack.clear();
            let n = self.r.nfacts - 2;
            for f in 0..n {
                if holds(s, f as u32) && !self.goal_zone[f] {
                    self.reached[f] = true;
                    self.stack.push(f as u32);
                }
            }
            self.reached[self.init_fact as usize] = true;
            self.stack.push(self.init_fact);
            cut.clear();
            while let Some(f) = self.stack.pop() {
                for &i in &self.r.pre_of[f as usize] {
                    let iu = i as usize;
                    if self.supp[iu] != f || self.unsat[iu] != 0 {
                        continue;
                    }
                    let mut in_cut = false;
                    for &e in &self.r.ops[iu].eff {
                        let e = e as usize;
                        if self.goal_zone[e] {
                            in_cut = true;
                        } else if !self.reached[e] {
                            self.reached[e] = true;
                            self.stack.push(e as u32);
                        }
                    }
                    if in_cut {
                        cut.push(i);
                    }
                }
            }
            let m = cut
                .iter()
                .map(|&i| self.cost[self.slot[i as usize] as usize])
                .fold(f64::INFINITY, f64::min);
            if !m.is_finite() || m <= 0.0 {
                // no progress possible (should not happen); stay admissible
                break;
            }
            h += m;
            let mut slots: Vec<u32> = cut.iter().map(|&i| self.slot[i as usize]).collect();
            slots.sort_unstable();
            slots.dedup();
            for sl in slots {
                self.cost[sl as usize] -= m;
            }
        }
        Estimate::Value(h)
    }
}

/// True when `s` is a goal state of `task`.
pub fn is_goal(task: &GroundTask, s: &Bits) -> bool {
    goal_reached(task, s)
}
