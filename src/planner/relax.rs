//! The delete relaxation shared by the relaxation heuristics (`hmax`, `hadd`, `ff`, `lmcut`)
//! and the landmark generator: the relaxed operators of a task ([`Relaxation`]), their packed
//! form ([`Packed`]), the monotone [`CostQueue`] and the one Dijkstra exploration
//! ([`explore`]) that h_max, h_add and LM-cut's h_max all run on.
//!
//! Conditional effects become extra relaxed operators and axioms zero-cost ones; a negative
//! condition becomes a positive one on a negated fact.
//!
//! May depend on: `planner::ground` (the task), `planner::state` (states).

use super::ground::GroundTask;
use super::state::{holds, true_facts, Bits};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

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

/// Negated derived facts with more ways to falsify them than this are free (always true).
const MAX_NEG_AXIOMS: usize = 256;

/// The negated facts of a relaxation: a negative condition on `f` becomes a positive
/// condition on a negated fact `not-f`, true where `f` is false. For a fluent `f` the
/// operators deleting `f` add it (as in Fast Downward's SAS+ translation); for a derived `f`
/// it gets the negated axioms (one per way of falsifying a literal of every axiom for `f`),
/// or is free when there are more than [`MAX_NEG_AXIOMS`] ways.
struct Negations {
    /// number of task facts
    n: usize,
    /// the negated relaxed fact of each task fact (`u32::MAX`: none)
    neg_of: Vec<u32>,
    /// (task fact, its negated relaxed fact), in order of allocation
    neg: Vec<(u32, u32)>,
}

impl Negations {
    /// The negated facts every negative condition of `task` needs.
    fn of_task(task: &GroundTask) -> Self {
        let n = task.facts.len();
        let mut negs = Negations {
            n,
            neg_of: vec![u32::MAX; n],
            neg: Vec::new(),
        };
        for o in &task.ops {
            for &f in &o.pre_neg {
                negs.want(f);
            }
            for c in &o.cond {
                for &f in &c.cond_neg {
                    negs.want(f);
                }
            }
        }
        for a in &task.axioms {
            for &f in &a.body_neg {
                negs.want(f);
            }
        }
        for &f in &task.goal_neg {
            negs.want(f);
        }
        negs
    }

    /// The negated fact of `f`, allocated on first use (`u32::MAX` for a non-task fact).
    fn want(&mut self, f: u32) -> u32 {
        let fu = f as usize;
        if fu < self.n && self.neg_of[fu] == u32::MAX {
            self.neg_of[fu] = self.n as u32 + 1 + self.neg.len() as u32;
            self.neg.push((f, self.neg_of[fu]));
        }
        self.neg_of.get(fu).copied().unwrap_or(u32::MAX)
    }

    /// The negated facts of `fs` (those that have one).
    fn of(&self, fs: &[u32]) -> Vec<u32> {
        fs.iter()
            .filter_map(|&f| self.neg_of.get(f as usize).copied())
            .filter(|&x| x != u32::MAX)
            .collect()
    }

    /// The negated axioms `(body, negated head)` of the derived facts needed negatively (a
    /// worklist: their bodies may need more negated facts).
    fn negated_axioms(&mut self, task: &GroundTask) -> Vec<(Vec<u32>, u32)> {
        let mut by_head: Vec<Vec<u32>> = vec![Vec::new(); self.n];
        for (i, a) in task.axioms.iter().enumerate() {
            by_head[a.head as usize].push(i as u32);
        }
        let mut neg_axioms: Vec<(Vec<u32>, u32)> = Vec::new();
        let mut k = 0;
        while k < self.neg.len() {
            let (f, nf) = self.neg[k];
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
            self.falsifiers(&bodies, nf, &mut neg_axioms);
        }
        neg_axioms
    }

    /// Pushes one negated axiom for `nf` per way of falsifying one literal of each body (one
    /// without preconditions when there are too many ways).
    fn falsifiers(&mut self, bodies: &[Vec<(u32, bool)>], nf: u32, out: &mut Vec<(Vec<u32>, u32)>) {
        let combos = bodies.iter().try_fold(1usize, |acc, b| {
            acc.checked_mul(b.len()).filter(|&c| c <= MAX_NEG_AXIOMS)
        });
        let Some(combos) = combos else {
            out.push((Vec::new(), nf));
            return;
        };
        for mut c in 0..combos {
            let mut pre = Vec::new();
            for b in bodies {
                let (x, positive) = b[c % b.len()];
                c /= b.len();
                pre.push(if positive { self.want(x) } else { x });
            }
            pre.sort_unstable();
            pre.dedup();
            out.push((pre, nf));
        }
    }
}

impl Relaxation {
    pub(crate) fn new(task: &GroundTask, unit_costs: bool) -> Self {
        let n = task.facts.len();
        let goal_fact = n as u32;
        let mut negs = Negations::of_task(task);
        let neg_axioms = negs.negated_axioms(task);
        let nfacts = n + 1 + negs.neg.len();
        let mut ops = operator_relaxations(task, &negs, unit_costs);
        for a in &task.axioms {
            let mut pre = a.body_pos.clone();
            pre.extend(negs.of(&a.body_neg));
            ops.push(free_op(pre, a.head));
        }
        for (pre, nf) in neg_axioms {
            ops.push(free_op(pre, nf));
        }
        let goal_pre = if task.goal_impossible {
            vec![u32::MAX - 1]
        } else {
            let mut g = task.goal_pos.clone();
            g.extend(negs.of(&task.goal_neg));
            g
        };
        ops.push(free_op(goal_pre, goal_fact));
        let (pre_of, achievers) = index_ops(&ops, nfacts);
        Relaxation {
            nfacts,
            ntask: n,
            neg: negs.neg,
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

/// A zero-cost relaxed operator that is no task operator (an axiom or the goal).
fn free_op(pre: Vec<u32>, eff: u32) -> RelOp {
    RelOp {
        pre,
        eff: vec![eff],
        cost: 0.0,
        op: u32::MAX,
    }
}

/// The relaxed operators of the task operators: one per operator with unconditional
/// effects, one more per conditional effect.
fn operator_relaxations(task: &GroundTask, negs: &Negations, unit_costs: bool) -> Vec<RelOp> {
    let mut ops = Vec::new();
    for (i, o) in task.ops.iter().enumerate() {
        let cost = if unit_costs { 1.0 } else { o.cost };
        let mut pre = o.pre_pos.clone();
        pre.extend(negs.of(&o.pre_neg));
        let mut eff = o.add.clone();
        eff.extend(negs.of(&o.del));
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
                match negs.neg_of[c.fact as usize] {
                    u32::MAX => continue,
                    x => x,
                }
            };
            let mut p = pre.clone();
            p.extend(&c.cond_pos);
            p.extend(negs.of(&c.cond_neg));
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
    ops
}

/// The relaxed ops per precondition fact and per effect fact.
fn index_ops(ops: &[RelOp], nfacts: usize) -> (Vec<Vec<u32>>, Vec<Vec<u32>>) {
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
    (pre_of, achievers)
}

/// Calls `f` on every relaxed fact true in `s`: its true task facts (those below `ntask`),
/// and the negated fact `nf` of each `(base, nf)` in `neg` whose `base` is false.
#[inline]
pub(crate) fn seed_facts(s: &Bits, ntask: usize, neg: &[(u32, u32)], mut f: impl FnMut(u32)) {
    for t in true_facts(s) {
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

/// Gives every relaxed fact true in `s` cost 0 and queues it.
#[inline]
pub(crate) fn seed_costs(
    s: &Bits,
    ntask: usize,
    neg: &[(u32, u32)],
    cost: &mut [f64],
    queue: &mut CostQueue,
) {
    seed_facts(s, ntask, neg, |f| {
        cost[f as usize] = 0.0;
        queue.push(0.0, f);
    });
}

/// Lists packed into one flat array: list `i` is `flat[at[i]..at[i+1]]`.
pub(crate) fn pack(lists: &[Vec<u32>]) -> (Vec<u32>, Vec<u32>) {
    let mut at = Vec::with_capacity(lists.len() + 1);
    let mut flat = Vec::new();
    at.push(0);
    for l in lists {
        flat.extend_from_slice(l);
        at.push(flat.len() as u32);
    }
    (at, flat)
}

/// Relaxed operators packed into flat arrays: preconditions and effects per op, and the ops
/// per precondition fact.
pub(crate) struct Packed {
    /// relaxed op `i`: preconditions `pre[pre_at[i]..pre_at[i+1]]`
    pub(crate) pre_at: Vec<u32>,
    pub(crate) pre: Vec<u32>,
    pub(crate) eff_at: Vec<u32>,
    pub(crate) eff: Vec<u32>,
    /// relaxed ops with fact `f` as precondition: `pre_of[pre_of_at[f]..pre_of_at[f+1]]`
    pub(crate) pre_of_at: Vec<u32>,
    pub(crate) pre_of: Vec<u32>,
}

impl Packed {
    /// Packs per-op preconditions and effects and per-fact precondition-of lists.
    pub(crate) fn new(pres: &[Vec<u32>], effs: &[Vec<u32>], pre_of: &[Vec<u32>]) -> Self {
        let (pre_at, pre) = pack(pres);
        let (eff_at, eff) = pack(effs);
        let (pre_of_at, pre_of) = pack(pre_of);
        Packed {
            pre_at,
            pre,
            eff_at,
            eff,
            pre_of_at,
            pre_of,
        }
    }
    /// The preconditions of op `i`.
    #[inline(always)]
    pub(crate) fn pre(&self, i: usize) -> &[u32] {
        &self.pre[self.pre_at[i] as usize..self.pre_at[i + 1] as usize]
    }
    /// The effects of op `i`.
    #[inline(always)]
    pub(crate) fn eff(&self, i: usize) -> &[u32] {
        &self.eff[self.eff_at[i] as usize..self.eff_at[i + 1] as usize]
    }
    /// The ops with fact `f` as a precondition.
    #[inline(always)]
    pub(crate) fn pre_of(&self, f: usize) -> &[u32] {
        &self.pre_of[self.pre_of_at[f] as usize..self.pre_of_at[f + 1] as usize]
    }
}

/// The Dijkstra exploration of the relaxation heuristics (h_max, h_add, FF, LM-cut's h_max
/// and its incremental update): pops the queued facts in order of cost, skips stale entries,
/// stops when fact `stop` is popped, and calls `visit(op, c, f, cost, queue)` for every op
/// that has the popped fact `f` (of cost `c`) as a precondition.
#[inline(always)]
pub(crate) fn explore(
    net: &Packed,
    cost: &mut [f64],
    queue: &mut CostQueue,
    stop: u32,
    mut visit: impl FnMut(usize, f64, u32, &mut [f64], &mut CostQueue),
) {
    while let Some((c, f)) = queue.pop() {
        let fu = f as usize;
        if c > cost[fu] {
            continue;
        }
        if f == stop {
            break;
        }
        for &i in net.pre_of(fu) {
            visit(i as usize, c, f, cost, queue);
        }
    }
}

/// Lowers the cost of each fact of `eff` to `v` where that is cheaper and queues it, calling
/// `lowered(e)` for each such fact.
#[inline(always)]
pub(crate) fn lower(
    eff: &[u32],
    v: f64,
    cost: &mut [f64],
    queue: &mut CostQueue,
    mut lowered: impl FnMut(u32),
) {
    for &e in eff {
        let h = &mut cost[e as usize];
        if v < *h {
            *h = v;
            lowered(e);
            queue.push(v, e);
        }
    }
}

fn key(c: f64) -> u64 {
    c.to_bits() // non-negative floats order as their bits
}

/// A monotone priority queue of facts keyed by exact cost: buckets for small integer costs
/// (unit and most IPC action costs), a binary heap for the rest (larger or fractional costs).
///
/// Costs pushed after a pop are never below the popped one (Dijkstra order), and every bucket
/// cost is below every heap cost, so buckets drain first.
pub(crate) struct CostQueue {
    integral: bool,
    buckets: Vec<Vec<u32>>,
    cur: usize,
    in_buckets: usize,
    heap: BinaryHeap<Reverse<(u64, u32)>>,
}

/// Costs below this go to buckets (when every operator cost is an integer).
const BUCKETS: f64 = 65536.0;

impl CostQueue {
    /// An empty queue; `integral`: every cost pushed is an integer (buckets may be used).
    pub(crate) fn new(integral: bool) -> Self {
        CostQueue {
            integral,
            buckets: Vec::new(),
            cur: 0,
            in_buckets: 0,
            heap: BinaryHeap::new(),
        }
    }
    /// Empties the queue.
    pub(crate) fn clear(&mut self) {
        if self.in_buckets > 0 {
            for b in self.buckets.iter_mut().skip(self.cur) {
                b.clear();
            }
        }
        self.cur = 0;
        self.in_buckets = 0;
        self.heap.clear();
    }
    /// Queues fact `f` at cost `c`.
    #[inline]
    pub(crate) fn push(&mut self, c: f64, f: u32) {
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
    /// The cheapest queued fact and its cost.
    #[inline]
    pub(crate) fn pop(&mut self) -> Option<(f64, u32)> {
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
