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
//! All but `blind` and `goalcount` work on the delete relaxation (`planner::relax`),
//! where conditional effects become extra relaxed operators and axioms zero-cost ones;
//! negative conditions become positive ones on negated facts.
//!
//! May depend on: `planner::estimate` (the trait, re-exported here), `planner::relax`,
//! `planner::landmarks` (`lmcount`), `planner::ground`, `planner::state`,
//! `planner::error` (`PlannerError`).

use super::error::PlannerError;
pub use super::estimate::{Estimate, Heuristic, Properties};
use super::ground::GroundTask;
use super::landmarks::{LmCount, LmOptions};
use super::relax::{
    explore, lower, pack, seed_costs, seed_facts, CostQueue, Packed, RelOp, Relaxation,
};
use super::state::{holds, Bits};

/// A registered heuristic: its `--heuristic` name, a one-line doc, and its constructor
/// (given the task and whether to count every action as 1).
pub struct Registered {
    /// The name `--heuristic` takes.
    pub name: &'static str,
    /// One line for the help text.
    pub doc: &'static str,
    build: fn(&GroundTask, bool) -> Box<dyn Heuristic>,
}

/// The registered heuristics: the one table [`make`] and the help text read.
pub const REGISTRY: &[Registered] = &[
    entry(
        "blind",
        "0 for goal states, else the cheapest action cost (admissible)",
        |task, _| Box::new(Blind::new(task)),
    ),
    entry(
        "goalcount",
        "number of unsatisfied goal facts",
        |task, _| Box::new(GoalCount::new(task)),
    ),
    entry(
        "hmax",
        "max-cost of the goal in the delete relaxation (admissible)",
        |task, unit| Box::new(Relaxed::new(task, Kind::Max, unit)),
    ),
    entry(
        "hadd",
        "additive cost of the goal in the delete relaxation",
        |task, unit| Box::new(Relaxed::new(task, Kind::Add, unit)),
    ),
    entry(
        "ff",
        "cost of a relaxed plan from h_add supporters; preferred operators",
        |task, unit| Box::new(Relaxed::new(task, Kind::Ff, unit)),
    ),
    entry("lmcut", "landmark-cut (admissible)", |task, _| {
        Box::new(LmCut::new(task))
    }),
    entry(
        "lmcount",
        "landmark count with reached/required-again landmarks; preferred operators",
        |task, _| Box::new(LmCount::new(task)),
    ),
    entry(
        "lmcount-disj",
        "lmcount with disjunctive landmarks as well (RHW; measured, not the default)",
        |task, _| {
            Box::new(LmCount::with_options(
                task,
                LmOptions {
                    disjunctive: true,
                    ..LmOptions::default()
                },
            ))
        },
    ),
    entry(
        "lmcount-fdpref",
        "lmcount with Fast Downward's preferred operators (achievers of every future landmark; measured, not the default)",
        |task, _| {
            Box::new(LmCount::with_options(
                task,
                LmOptions {
                    future_preferred: true,
                    ..LmOptions::default()
                },
            ))
        },
    ),
    entry(
        "lmcount-nopref",
        "lmcount without preferred operators (lama-first's `pref=false`; measured, not the default)",
        |task, _| {
            Box::new(LmCount::with_options(
                task,
                LmOptions {
                    no_preferred: true,
                    ..LmOptions::default()
                },
            ))
        },
    ),
    entry(
        "lmcount-reasonable",
        "lmcount with reasonable orderings (Richter and Westphal 2010; measured, not the default)",
        |task, _| {
            Box::new(LmCount::with_options(
                task,
                LmOptions {
                    reasonable: true,
                    ..LmOptions::default()
                },
            ))
        },
    ),
    entry(
        "lmcount-lama",
        "lmcount as lama-first's: disjunctive landmarks, reasonable orderings, no preferred operators (measured, not the default)",
        |task, _| {
            Box::new(LmCount::with_options(
                task,
                LmOptions {
                    disjunctive: true,
                    reasonable: true,
                    no_preferred: true,
                    ..LmOptions::default()
                },
            ))
        },
    ),
];

/// A [`REGISTRY`] row.
const fn entry(
    name: &'static str,
    doc: &'static str,
    build: fn(&GroundTask, bool) -> Box<dyn Heuristic>,
) -> Registered {
    Registered { name, doc, build }
}

/// Builds a heuristic by name. With `unit_costs` the relaxation heuristics count every action
/// as 1 (as lama-first's `adapt_costs(one)`: greedy search for a plan fast, not a cheap one).
pub fn make(
    name: &str,
    task: &GroundTask,
    unit_costs: bool,
) -> Result<Box<dyn Heuristic>, PlannerError> {
    if let Some(opts) = lmcount_options(name)
        && !REGISTRY.iter().any(|r| r.name == name)
    {
        return Ok(Box::new(LmCount::with_options(task, opts)));
    }
    match REGISTRY.iter().find(|r| r.name == name) {
        Some(r) => Ok((r.build)(task, unit_costs)),
        None => Err(PlannerError::Invalid(format!(
            "unknown heuristic `{name}` (known: {})",
            REGISTRY
                .iter()
                .map(|r| r.name)
                .collect::<Vec<_>>()
                .join(", ")
        ))),
    }
}

/// The landmark-count options of a name `lmcount-FLAG-FLAG...` (flags `disj`, `fdpref`,
/// `nopref`, `reasonable`, each an [`LmOptions`] field), for measuring combinations that
/// [`REGISTRY`] does not list; `None` for any other name.
fn lmcount_options(name: &str) -> Option<LmOptions> {
    let rest = name.strip_prefix("lmcount-")?;
    let mut o = LmOptions::default();
    for flag in rest.split('-') {
        match flag {
            "disj" => o.disjunctive = true,
            "fdpref" => o.future_preferred = true,
            "nopref" => o.no_preferred = true,
            "reasonable" => o.reasonable = true,
            _ => return None,
        }
    }
    Some(o)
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

#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Max,
    Add,
    Ff,
}

/// h_max, h_add and h_FF.
///
/// The relaxation is packed into flat arrays ([`Packed`], with the operator data side by
/// side), the exploration runs on [`CostQueue`] (buckets on integer costs) and no memory is
/// allocated per evaluation.
struct Relaxed {
    kind: Kind,
    goal_fact: u32,
    ntask: usize,
    neg: Vec<(u32, u32)>,
    net: Packed,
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
        let effs: Vec<Vec<u32>> = r.ops.iter().map(|o| o.eff.clone()).collect();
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
            net: Packed::new(&pres, &effs, &pre_of),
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

    /// h_max or h_add costs of every fact from `s` (until the goal is reached), with the
    /// cheapest supporter of each.
    fn explore(&mut self, s: &Bits) {
        let Relaxed {
            kind,
            goal_fact,
            ntask,
            neg,
            net,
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
        seed_costs(s, *ntask, neg, cost, queue);
        let net = &*net;
        let mut fire = |i: usize, v: f64, cost: &mut [f64], queue: &mut CostQueue| {
            lower(net.eff(i), v + op_cost[i], cost, queue, |e| {
                supporter[e as usize] = i as u32
            });
        };
        for &i in no_pre.iter() {
            fire(i as usize, 0.0, cost, queue);
        }
        let max = *kind == Kind::Max;
        explore(net, cost, queue, *goal_fact, |i, c, _, cost, queue| {
            let v = if max { opval[i].max(c) } else { opval[i] + c };
            opval[i] = v;
            unsat[i] -= 1;
            if unsat[i] == 0 {
                fire(i, v, cost, queue);
            }
        });
    }

    /// The cost of a relaxed plan extracted from the supporters of the last exploration;
    /// pushes its operators applicable in the explored state to `preferred`.
    fn relaxed_plan(&mut self, preferred: Option<&mut Vec<u32>>) -> f64 {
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
            let pre = self.net.pre(su);
            if !self.op_marked[su] {
                self.op_marked[su] = true;
                let task_op = self.task_op[su];
                if task_op != u32::MAX {
                    h += self.op_cost[su];
                    if let Some(p) = pref.as_deref_mut()
                        && pre.iter().all(|&q| self.cost[q as usize] == 0.0)
                    {
                        p.push(task_op);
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
        h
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
        Estimate::Value(self.relaxed_plan(preferred))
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
    net: Packed,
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

/// The invariants the unchecked indexing of [`LmCut`]'s inner loops relies on: every op in
/// `pre_of` is below `no` (the length of the per-op arrays, and `eff_at` has `no + 1`
/// entries), and every fact in `eff` is below `nf` (the length of the per-fact arrays).
fn check_indices(nf: usize, no: usize, net: &Packed) {
    let (pre_of, eff, eff_at) = (&net.pre_of, &net.eff, &net.eff_at);
    assert!(pre_of.iter().all(|&i| (i as usize) < no));
    assert!(eff.iter().all(|&e| (e as usize) < nf));
    assert_eq!(eff_at.len(), no + 1);
    assert!(eff_at.windows(2).all(|w| w[0] <= w[1]) && eff_at[no] as usize == eff.len());
}

/// One cost slot per task operator (its relaxed ops share it: a cut lowers them together)
/// and one per other relaxed op: the slot of each relaxed op and each slot's cost.
fn cost_slots(ops: &[RelOp]) -> (Vec<u32>, Vec<f64>) {
    let mut slot = Vec::new();
    let mut base_cost = Vec::new();
    let mut by_op: std::collections::HashMap<u32, u32> = Default::default();
    for o in ops {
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
    (slot, base_cost)
}

/// LM-cut's precondition lists, precondition-of and achiever lists; an impossible goal
/// (the marker `u32::MAX - 1`) becomes a goal operator that needs the goal itself.
fn lmcut_lists(r: &Relaxation, impossible: bool) -> [Vec<Vec<u32>>; 3] {
    let nf = r.nfacts;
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
        let gi = r.ops.len() - 1;
        pre_lists[gi].push(r.goal_fact);
        pre_of[r.goal_fact as usize].push(gi as u32);
    }
    [pre_lists, pre_of, achievers]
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
        let (slot, base_cost) = cost_slots(&r.ops);
        let nf = r.nfacts;
        let no = r.ops.len();
        let [pre_lists, pre_of, achievers] = lmcut_lists(&r, impossible);
        let effs: Vec<Vec<u32>> = r.ops.iter().map(|o| o.eff.clone()).collect();
        let net = Packed::new(&pre_lists, &effs, &pre_of);
        let (ach_at, ach) = pack(&achievers);
        check_indices(nf, no, &net);
        let integral = base_cost.iter().all(|&c| c >= 0.0 && c.fract() == 0.0);
        LmCut {
            ntask: r.ntask,
            neg: r.neg.clone(),
            goal_fact: r.goal_fact,
            init_fact,
            net,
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
            opmax,
            supp,
            ntask,
            neg,
            init_fact,
            net,
            cost,
            slot,
            ..
        } = self;
        hmax.fill(f64::INFINITY);
        queue.clear();
        for (u, w) in unsat.iter_mut().zip(net.pre_at.windows(2)) {
            *u = w[1] - w[0];
        }
        opmax.fill(-1.0);
        supp.fill(u32::MAX);
        seed_costs(s, *ntask, neg, hmax, queue);
        hmax[*init_fact as usize] = 0.0;
        queue.push(0.0, *init_fact);
        let net = &*net;
        explore(net, hmax, queue, u32::MAX, |i, c, f, hmax, queue| {
            unsat[i] -= 1;
            if unsat[i] == 0 {
                // facts leave the queue in order of cost: the last precondition is the
                // one of largest h_max, the supporter
                opmax[i] = c;
                supp[i] = f;
                lower(net.eff(i), c + cost[slot[i] as usize], hmax, queue, |_| {});
            }
        });
    }

    /// Re-propagates h_max after the costs of the cut decreased (values only decrease).
    fn update_hmax(&mut self) {
        let LmCut {
            hmax,
            queue,
            opmax,
            supp,
            net,
            cost,
            slot,
            cut,
            ..
        } = self;
        queue.clear();
        let net = &*net;
        for &i in cut.iter() {
            let i = i as usize;
            lower(
                net.eff(i),
                opmax[i] + cost[slot[i] as usize],
                hmax,
                queue,
                |_| {},
            );
        }
        explore(net, hmax, queue, u32::MAX, |i, c, f, hmax, queue| {
            // the supporter is the precondition of largest h_max: the operator's value
            // can only fall when its supporter's does (as Fast Downward's incremental
            // h_max); `supp` is set only for ops whose preconditions are all reached
            // SAFETY: `check_indices` (in `LmCut::new`): ops in `pre_of` index `supp`
            // and `opmax`.
            if unsafe { *supp.get_unchecked(i) != f || c >= *opmax.get_unchecked(i) } {
                return;
            }
            let (mut m, mut sp) = (-1.0f64, u32::MAX);
            for &q in net.pre(i) {
                let hq = hmax[q as usize];
                if hq > m {
                    m = hq;
                    sp = q;
                }
            }
            if m >= opmax[i] && sp == supp[i] {
                return;
            }
            opmax[i] = m;
            supp[i] = sp;
            lower(net.eff(i), m + cost[slot[i] as usize], hmax, queue, |_| {});
        });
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
            net,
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
            for &i in net.pre_of(fu) {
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
                        *net.eff_at.get_unchecked(iu) as usize,
                        *net.eff_at.get_unchecked(iu + 1) as usize,
                    )
                };
                let effs = &net.eff[a..b];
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

impl LmCut {
    /// The goal zone: the facts from which the goal is reached by zero-cost operators
    /// (along their h_max supporters).
    fn mark_goal_zone(&mut self) {
        let goal = self.goal_fact as usize;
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
            self.mark_goal_zone();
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
