//! Fact landmarks and the landmark-count heuristic (as in LAMA and Fast Downward's
//! `lmcount`).
//!
//! **Generation** is backchaining in the delete relaxation in the style of Richter, Helmert and
//! Westphal (2008) restricted to fact landmarks: every goal fact is a landmark; for a landmark
//! `p` that is false initially, the *first achievers* are the relaxed operators that add `p` and
//! are reachable from the initial state without any operator that adds `p`; every fact in the
//! precondition of all first achievers is a landmark too, greedy-necessarily ordered before
//! `p` (it must hold in the state just before `p` is first made true). Facts that cannot be
//! reached without `p` are ordered after it. With [`LmOptions::disjunctive`] (RHW's
//! disjunctive landmarks; the `lmcount-disj` heuristic) a predicate that every first achiever
//! has a precondition of gives the landmark "one of these 2-4 facts", ordered and backchained
//! from the same way; measured slower on the shared IPC domains, so not the default.
//!
//! **Counting** follows LAMA: each search node carries the set of landmarks *reached* on the
//! path to it (a landmark is reached when it holds and every landmark ordered before it has
//! been reached). The estimate is the number of landmarks not reached, plus those reached but
//! *required again*: false now and either a goal or ordered greedy-necessarily before a
//! landmark that is not reached yet. Preferred operators are the applicable operators that
//! achieve a landmark that is not reached and whose predecessors all are, or one that is
//! required again.
//!
//! ```
//! use shelfbot::planner::{parse_domain, parse_problem, ground, heuristic::{make, Estimate}};
//! use shelfbot::planner::state::StateSpace;
//! let d = parse_domain("(define (domain t) (:predicates (a) (b) (c))
//!   (:action x :parameters () :precondition (a) :effect (b))
//!   (:action y :parameters () :precondition (b) :effect (c)))", "t.pddl").unwrap();
//! let p = parse_problem("(define (problem q) (:domain t) (:init (a)) (:goal (c)))", "q.pddl").unwrap();
//! let task = ground(&d, &p, Default::default()).unwrap();
//! let s = StateSpace::new(&task).initial(&task);
//! let mut h = make("lmcount", &task, true).unwrap();
//! // landmarks a (reached initially), b and c: two still to reach
//! assert_eq!(h.estimate(&s, None), Estimate::Value(2.0));
//! ```
//!
//! May depend on: `planner::estimate` (the trait), `planner::relax` (the relaxation),
//! `planner::ground`, `planner::state`.

use super::estimate::{Estimate, Heuristic, Properties};
use super::ground::GroundTask;
use super::relax::Relaxation;
use super::state::{holds, Bits};
use std::time::{Duration, Instant};

/// Which of the additions after Richter, Helmert and Westphal (2008) landmark generation and
/// the landmark count use (each measured in docs/benchmarks.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LmOptions {
    /// Disjunctive landmarks (as RHW and LAMA): where every first achiever of a landmark has
    /// a precondition of one predicate, the set of those facts (2 to 4 of them) is a
    /// landmark, greedy-necessarily ordered before it and backchained from in turn.
    pub disjunctive: bool,
    /// Preferred operators as Fast Downward's `lmcount`: the applicable achievers of every
    /// landmark still to be reached or required again (without it: only of the landmarks
    /// whose predecessors are all reached, and those required again).
    pub future_preferred: bool,
    /// No preferred operators from the landmark count (lama-first's `pref=false`: its
    /// preferred operators come from h_FF alone).
    pub no_preferred: bool,
    /// Reasonable orderings (Richter and Westphal 2010, as Fast Downward's
    /// `lm_reasonable_orders_hps`): `a` before `b` where achieving `a` would destroy `b`; a
    /// landmark reached before one reasonably ordered before it is not reached.
    pub reasonable: bool,
}

impl Default for LmOptions {
    /// The configuration `lmcount` uses: neither addition (each made the default
    /// configuration slower on the shared IPC domains; docs/benchmarks.md).
    fn default() -> Self {
        LmOptions {
            disjunctive: false,
            future_preferred: false,
            no_preferred: false,
            reasonable: false,
        }
    }
}

/// A landmark graph of fact and disjunctive landmarks with greedy-necessary orderings.
#[derive(Debug, Clone, Default)]
pub struct LandmarkGraph {
    /// The (first) fact of each landmark.
    pub facts: Vec<u32>,
    /// The facts of each landmark: one for a fact landmark, 2 to 4 for a disjunctive one
    /// (it holds where any of them does).
    pub disjuncts: Vec<Vec<u32>>,
    /// Landmarks ordered before each landmark (must be reached first).
    pub parents: Vec<Vec<u32>>,
    /// Landmarks each landmark is greedy-necessarily ordered before.
    pub children: Vec<Vec<u32>>,
    /// Whether each landmark is a goal fact.
    pub is_goal: Vec<bool>,
    /// Task operators that can make each landmark true (unconditional or conditional add).
    pub achievers: Vec<Vec<u32>>,
    /// Landmarks reasonably ordered before each landmark (with [`LmOptions::reasonable`];
    /// empty lists otherwise): they should be reached first, or it is reached again after.
    pub reasonable_parents: Vec<Vec<u32>>,
    /// Whether generation stopped early on its time budget.
    pub truncated: bool,
}

const NONE: u32 = u32::MAX;

impl LandmarkGraph {
    /// Generates the landmarks of `task` with the default [`LmOptions`], within `budget` of
    /// wall-clock time (the landmarks found so far are kept when it runs out; they are still
    /// landmarks).
    pub fn generate(task: &GroundTask, budget: Duration) -> Self {
        Self::generate_with(task, budget, LmOptions::default())
    }

    /// [`generate`](Self::generate) with the given options.
    pub fn generate_with(task: &GroundTask, budget: Duration, opts: LmOptions) -> Self {
        let t0 = Instant::now();
        let r = Relaxation::new(task, true);
        let nf = task.facts.len();
        let mut b = Builder {
            g: LandmarkGraph::default(),
            lm_of: vec![NONE; nf],
            disj_of: std::collections::HashMap::new(),
            in_disjunctive: vec![false; nf],
            queue: Vec::new(),
        };
        // axioms true in the initial state count as initial facts
        let s0 = super::state::StateSpace::new(task).initial(task);
        let init: Vec<bool> = (0..nf).map(|f| holds(&s0, f as u32)).collect();
        if task.goal_impossible {
            return b.g;
        }
        for &f in &task.goal_pos {
            let l = b.add(f);
            b.g.is_goal[l as usize] = true;
        }
        let mut reach = Reach {
            unsat: vec![0u32; r.ops.len()],
            reached: vec![false; r.nfacts],
            stack: Vec::new(),
        };
        let mut qi = 0;
        while qi < b.queue.len() {
            if t0.elapsed() > budget {
                b.g.truncated = true;
                break;
            }
            let lp = b.queue[qi];
            qi += 1;
            let ps = b.g.disjuncts[lp as usize].clone();
            if ps.iter().any(|&p| init[p as usize]) {
                continue;
            }
            reach.without_achievers_of(&r, &s0, &ps);
            let firsts = reach.first_achievers(&r, &ps);
            for q in shared_preconditions(&r, &firsts) {
                if q as usize >= nf || ps.contains(&q) {
                    continue;
                }
                let lq = b.add(q);
                b.order(lq, lp);
            }
            if opts.disjunctive {
                for set in disjunctive_preconditions(task, &r, &firsts) {
                    if set.iter().any(|&q| init[q as usize] || ps.contains(&q)) {
                        continue;
                    }
                    if let Some(ld) = b.add_disjunctive(set) {
                        b.order(ld, lp);
                    }
                }
            }
        }
        let mut g = b.finish();
        g.achievers = landmark_achievers(task, &g.disjuncts);
        g.break_cycles();
        g.reasonable_parents = if opts.reasonable && t0.elapsed() < budget {
            reasonable_orderings(task, &g, &init)
        } else {
            vec![Vec::new(); g.len()]
        };
        g
    }

    /// Whether landmark `l` holds in `s` (one of its facts does).
    pub fn holds(&self, l: usize, s: &Bits) -> bool {
        self.disjuncts[l].iter().any(|&f| holds(s, f))
    }

    /// Orderings can form cycles through facts that are true initially (which are never
    /// backchained from, so cycles are rare); drops the orderings that close a cycle so that
    /// every landmark can be reached.
    fn break_cycles(&mut self) {
        let n = self.facts.len();
        // 0 = new, 1 = on the stack, 2 = done
        let mut mark = vec![0u8; n];
        let mut drop: Vec<(u32, u32)> = Vec::new();
        for root in 0..n {
            if mark[root] != 0 {
                continue;
            }
            let mut stack: Vec<(u32, usize)> = vec![(root as u32, 0)];
            mark[root] = 1;
            while let Some(&mut (v, ref mut k)) = stack.last_mut() {
                if let Some(&c) = self.children[v as usize].get(*k) {
                    *k += 1;
                    match mark[c as usize] {
                        0 => {
                            mark[c as usize] = 1;
                            stack.push((c, 0));
                        }
                        1 => drop.push((v, c)),
                        _ => {}
                    }
                } else {
                    mark[v as usize] = 2;
                    stack.pop();
                }
            }
        }
        for (a, b) in drop {
            self.children[a as usize].retain(|&c| c != b);
            self.parents[b as usize].retain(|&p| p != a);
        }
    }

    /// Number of landmarks.
    pub fn len(&self) -> usize {
        self.facts.len()
    }

    /// Whether there are no landmarks.
    pub fn is_empty(&self) -> bool {
        self.facts.is_empty()
    }
}

/// A landmark graph under construction: the landmark of each fact and the landmarks still
/// to backchain from.
struct Builder {
    g: LandmarkGraph,
    /// the fact landmark of each task fact (`NONE`: not a landmark)
    lm_of: Vec<u32>,
    /// the disjunctive landmark of each (sorted) fact set
    disj_of: std::collections::HashMap<Vec<u32>, u32>,
    /// whether each task fact is in a disjunctive landmark
    in_disjunctive: Vec<bool>,
    /// the landmarks, in order (backchained from in turn)
    queue: Vec<u32>,
}

impl Builder {
    fn push(&mut self, facts: Vec<u32>) -> u32 {
        let l = self.g.facts.len() as u32;
        self.g.facts.push(facts[0]);
        self.g.disjuncts.push(facts);
        self.g.parents.push(Vec::new());
        self.g.children.push(Vec::new());
        self.g.is_goal.push(false);
        self.queue.push(l);
        l
    }

    /// The landmark of fact `f`, made one (and queued) if it is not yet.
    fn add(&mut self, f: u32) -> u32 {
        if self.lm_of[f as usize] == NONE {
            self.lm_of[f as usize] = self.push(vec![f]);
        }
        self.lm_of[f as usize]
    }

    /// The disjunctive landmark of the sorted fact set `set`, made one if it is not yet;
    /// `None` where one of its facts is a fact landmark already (the set says less) or in
    /// another disjunctive landmark (as Fast Downward's RHW factory).
    fn add_disjunctive(&mut self, set: Vec<u32>) -> Option<u32> {
        if let Some(&l) = self.disj_of.get(&set) {
            return Some(l);
        }
        if set
            .iter()
            .any(|&f| self.lm_of[f as usize] != NONE || self.in_disjunctive[f as usize])
        {
            return None;
        }
        for &f in &set {
            self.in_disjunctive[f as usize] = true;
        }
        let l = self.push(set.clone());
        self.disj_of.insert(set, l);
        Some(l)
    }

    /// Orders landmark `a` greedy-necessarily before `b`.
    fn order(&mut self, a: u32, b: u32) {
        if a != b && !self.g.parents[b as usize].contains(&a) {
            self.g.parents[b as usize].push(a);
            self.g.children[a as usize].push(b);
        }
    }

    /// The graph, without the disjunctive landmarks that one of whose facts became a fact
    /// landmark after them (as Fast Downward's RHW factory; their orderings go with them).
    fn finish(self) -> LandmarkGraph {
        let Builder { g, lm_of, .. } = self;
        let keep: Vec<bool> = g
            .disjuncts
            .iter()
            .map(|fs| fs.len() == 1 || fs.iter().all(|&f| lm_of[f as usize] == NONE))
            .collect();
        if keep.iter().all(|&k| k) {
            return g;
        }
        let mut new_id = vec![NONE; keep.len()];
        let mut n = 0u32;
        for (l, &k) in keep.iter().enumerate() {
            if k {
                new_id[l] = n;
                n += 1;
            }
        }
        let remap = |v: &[u32]| -> Vec<u32> {
            v.iter()
                .filter_map(|&x| Some(new_id[x as usize]).filter(|&y| y != NONE))
                .collect()
        };
        let mut out = LandmarkGraph {
            truncated: g.truncated,
            ..LandmarkGraph::default()
        };
        for l in (0..keep.len()).filter(|&l| keep[l]) {
            out.facts.push(g.facts[l]);
            out.disjuncts.push(g.disjuncts[l].clone());
            out.parents.push(remap(&g.parents[l]));
            out.children.push(remap(&g.children[l]));
            out.is_goal.push(g.is_goal[l]);
        }
        out
    }
}

/// The preconditions shared by all of the relaxed operators `firsts`.
fn shared_preconditions(r: &Relaxation, firsts: &[u32]) -> Vec<u32> {
    let mut shared: Option<Vec<u32>> = None;
    for &i in firsts {
        let o = &r.ops[i as usize];
        shared = Some(match shared {
            None => o.pre.clone(),
            Some(s) => s.into_iter().filter(|q| o.pre.contains(q)).collect(),
        });
        if shared.as_ref().is_some_and(|s| s.is_empty()) {
            break;
        }
    }
    shared.unwrap_or_default()
}

/// Most facts in a disjunctive landmark (as Fast Downward's RHW factory).
const MAX_DISJUNCTS: usize = 4;

/// The disjunctive landmarks the first achievers `firsts` give (RHW): for each predicate
/// that every one of them has a precondition of, the set of those facts, where it has 2 to
/// [`MAX_DISJUNCTS`] facts (one fact is a shared precondition). Sorted fact sets.
fn disjunctive_preconditions(task: &GroundTask, r: &Relaxation, firsts: &[u32]) -> Vec<Vec<u32>> {
    use std::collections::BTreeMap;
    let nf = task.facts.len();
    // predicate -> (achievers that have one, the facts)
    let mut by_pred: BTreeMap<&str, (usize, Vec<u32>)> = BTreeMap::new();
    for &i in firsts {
        let mut seen: Vec<&str> = Vec::new();
        for &q in &r.ops[i as usize].pre {
            if q as usize >= nf {
                continue;
            }
            let pred = task.facts[q as usize].predicate.as_str();
            let e = by_pred.entry(pred).or_insert((0, Vec::new()));
            if !seen.contains(&pred) {
                seen.push(pred);
                e.0 += 1;
            }
            if !e.1.contains(&q) {
                e.1.push(q);
            }
        }
    }
    by_pred
        .into_values()
        .filter(|(n, fs)| *n == firsts.len() && (2..=MAX_DISJUNCTS).contains(&fs.len()))
        .map(|(_, mut fs)| {
            fs.sort_unstable();
            fs
        })
        .collect()
}

/// Relaxed reachability without the achievers of one fact.
struct Reach {
    unsat: Vec<u32>,
    reached: Vec<bool>,
    stack: Vec<u32>,
}

impl Reach {
    /// Marks the relaxed facts reachable from `s0` without any operator that adds one of `ps`.
    fn without_achievers_of(&mut self, r: &Relaxation, s0: &Bits, ps: &[u32]) {
        let Reach {
            unsat,
            reached,
            stack,
        } = self;
        reached.iter_mut().for_each(|x| *x = false);
        stack.clear();
        r.seed(s0, |f| {
            reached[f as usize] = true;
            stack.push(f);
        });
        let fires = |i: usize, reached: &mut Vec<bool>, stack: &mut Vec<u32>| {
            let o = &r.ops[i];
            if o.eff.iter().any(|e| ps.contains(e)) {
                return;
            }
            for &e in &o.eff {
                if let Some(x) = reached.get_mut(e as usize)
                    && !*x
                {
                    *x = true;
                    stack.push(e);
                }
            }
        };
        for (i, o) in r.ops.iter().enumerate() {
            unsat[i] = o.pre.len() as u32;
            if o.pre.is_empty() {
                fires(i, reached, stack);
            }
        }
        while let Some(f) = stack.pop() {
            for &i in &r.pre_of[f as usize] {
                let iu = i as usize;
                unsat[iu] -= 1;
                if unsat[iu] == 0 {
                    fires(iu, reached, stack);
                }
            }
        }
    }

    /// The first achievers of the landmark `ps`: the relaxed operators adding one of `ps`
    /// whose preconditions are all reached (by
    /// [`without_achievers_of`](Self::without_achievers_of)), sorted.
    fn first_achievers(&self, r: &Relaxation, ps: &[u32]) -> Vec<u32> {
        let mut out: Vec<u32> = ps
            .iter()
            .flat_map(|&p| r.achievers[p as usize].iter().copied())
            .filter(|&i| {
                r.ops[i as usize]
                    .pre
                    .iter()
                    .all(|&q| self.reached.get(q as usize).copied().unwrap_or(false))
            })
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    }
}

/// The effects every achiever of a landmark has: (adds, deletes), sorted.
fn shared_effects(task: &GroundTask, achievers: &[u32]) -> (Vec<u32>, Vec<u32>) {
    let mut it = achievers.iter().map(|&o| &task.ops[o as usize]);
    let Some(first) = it.next() else {
        return (Vec::new(), Vec::new());
    };
    let (mut add, mut del) = (first.add.clone(), first.del.clone());
    for o in it {
        add.retain(|f| o.add.contains(f));
        del.retain(|f| o.del.contains(f));
    }
    add.sort_unstable();
    del.sort_unstable();
    (add, del)
}

/// Reasonable orderings after Richter and Westphal (2010) and Fast Downward's
/// `lm_reasonable_orders_hps`, between fact landmarks not true initially: `a` before `b` when
/// `b` is a goal, or `b` is greedy-necessarily ordered before a landmark that `a` is ordered
/// before too, and achieving `a` interferes with `b`: they are mutex, every achiever of `a`
/// deletes `b` or adds a fact mutex with it, or a greedy-necessary predecessor of `a` is mutex
/// with `b`. An ordering that would close a cycle (with every other ordering) is left out.
fn reasonable_orderings(task: &GroundTask, g: &LandmarkGraph, init: &[bool]) -> Vec<Vec<u32>> {
    let n = g.len();
    let mx = super::mutex::MutexGroups::new(task);
    let fact_lm = |l: usize| g.disjuncts[l].len() == 1 && !init[g.facts[l] as usize];
    let shared: Vec<(Vec<u32>, Vec<u32>)> = (0..n)
        .map(|l| shared_effects(task, &g.achievers[l]))
        .collect();
    let interferes = |a: usize, b: usize| {
        let fb = g.facts[b];
        mx.mutex(g.facts[a], fb)
            || shared[a].1.binary_search(&fb).is_ok()
            || shared[a].0.iter().any(|&x| mx.mutex(x, fb))
            || g.parents[a]
                .iter()
                .any(|&p| g.disjuncts[p as usize].len() == 1 && mx.mutex(g.facts[p as usize], fb))
    };
    // every ordering so far, to keep the graph acyclic
    let mut succ: Vec<Vec<u32>> = g.children.clone();
    let mut out = vec![Vec::new(); n];
    for b in (0..n).filter(|&b| fact_lm(b)) {
        let mut cands: Vec<usize> = if g.is_goal[b] {
            (0..n).collect()
        } else {
            g.children[b]
                .iter()
                .flat_map(|&c| g.parents[c as usize].iter().map(|&a| a as usize))
                .collect()
        };
        cands.sort_unstable();
        cands.dedup();
        for a in cands {
            if a == b || !fact_lm(a) || g.parents[b].contains(&(a as u32)) || !interferes(a, b) {
                continue;
            }
            if g.parents[a].contains(&(b as u32)) || reaches(&succ, b, a) {
                continue;
            }
            succ[a].push(b as u32);
            out[b].push(a as u32);
        }
    }
    out
}

/// Whether `to` can be reached from `from` along `succ`.
fn reaches(succ: &[Vec<u32>], from: usize, to: usize) -> bool {
    let mut seen = vec![false; succ.len()];
    let mut stack = vec![from as u32];
    while let Some(v) = stack.pop() {
        if v as usize == to {
            return true;
        }
        if std::mem::replace(&mut seen[v as usize], true) {
            continue;
        }
        stack.extend(succ[v as usize].iter().copied());
    }
    false
}

/// The task operators that can make each landmark (its facts `disjuncts`) true
/// (unconditional or conditional add), sorted.
fn landmark_achievers(task: &GroundTask, disjuncts: &[Vec<u32>]) -> Vec<Vec<u32>> {
    let mut lms_of: Vec<Vec<u32>> = vec![Vec::new(); task.facts.len()];
    for (l, fs) in disjuncts.iter().enumerate() {
        for &f in fs {
            lms_of[f as usize].push(l as u32);
        }
    }
    let mut achievers = vec![Vec::new(); disjuncts.len()];
    for (oi, o) in task.ops.iter().enumerate() {
        for &f in o
            .add
            .iter()
            .chain(o.cond.iter().filter(|c| c.add).map(|c| &c.fact))
        {
            for &l in &lms_of[f as usize] {
                if achievers[l as usize].last() != Some(&(oi as u32)) {
                    achievers[l as usize].push(oi as u32);
                }
            }
        }
    }
    achievers
}

#[inline]
fn bit(v: &[u64], i: usize) -> bool {
    (v[i >> 6] >> (i & 63)) & 1 == 1
}

#[inline]
fn set_bit(v: &mut [u64], i: usize) {
    v[i >> 6] |= 1 << (i & 63);
}

/// The landmark-count heuristic (path-dependent: see the module docs).
pub struct LmCount {
    g: LandmarkGraph,
    words: usize,
    ops: Vec<(Vec<u32>, Vec<u32>)>,
    /// Landmarks that no operator or axiom makes true: a dead end while they are needed.
    hopeless: Vec<bool>,
    scratch: Vec<u64>,
    interesting: Vec<u32>,
    opts: LmOptions,
}

impl LmCount {
    /// Generates the landmarks of `task` (at most 10 s of generation) with the default
    /// [`LmOptions`].
    pub fn new(task: &GroundTask) -> Self {
        Self::with_options(task, LmOptions::default())
    }

    /// [`new`](Self::new) with the given options.
    pub fn with_options(task: &GroundTask, opts: LmOptions) -> Self {
        let g = LandmarkGraph::generate_with(task, Duration::from_secs(10), opts);
        let words = g.len().div_ceil(64).max(1);
        let hopeless = (0..g.len())
            .map(|l| {
                g.achievers[l].is_empty()
                    && !g.disjuncts[l].iter().any(|&f| task.is_derived[f as usize])
            })
            .collect();
        LmCount {
            opts,
            hopeless,
            words,
            ops: task
                .ops
                .iter()
                .map(|o| (o.pre_pos.clone(), o.pre_neg.clone()))
                .collect(),
            g,
            scratch: vec![0; words],
            interesting: Vec::new(),
        }
    }

    /// The landmark graph.
    pub fn graph(&self) -> &LandmarkGraph {
        &self.g
    }

    fn accepted(&self, l: usize, s: &Bits, reached: &[u64]) -> bool {
        self.g.holds(l, s)
            && self.g.parents[l].iter().all(|&p| bit(reached, p as usize))
            && self.g.reasonable_parents[l]
                .iter()
                .all(|&p| bit(reached, p as usize))
    }

    fn count(&mut self, s: &Bits, reached: &[u64], preferred: Option<&mut Vec<u32>>) -> Estimate {
        let mut h = 0u32;
        self.interesting.clear();
        let all_future = self.opts.future_preferred;
        for l in 0..self.g.len() {
            if !bit(reached, l) {
                h += 1;
                if all_future || self.g.parents[l].iter().all(|&p| bit(reached, p as usize)) {
                    self.interesting.push(l as u32);
                }
                if self.hopeless[l] && !self.g.holds(l, s) {
                    return Estimate::DeadEnd;
                }
            } else if !self.g.holds(l, s)
                && (self.g.is_goal[l]
                    || self.g.children[l]
                        .iter()
                        .any(|&c| !bit(reached, c as usize)))
            {
                h += 1;
                self.interesting.push(l as u32);
                if self.hopeless[l] {
                    return Estimate::DeadEnd;
                }
            }
        }
        if let Some(p) = preferred {
            for &l in &self.interesting {
                for &o in &self.g.achievers[l as usize] {
                    let (pos, neg) = &self.ops[o as usize];
                    if pos.iter().all(|&f| holds(s, f)) && !neg.iter().any(|&f| holds(s, f)) {
                        p.push(o);
                    }
                }
            }
            p.sort_unstable();
            p.dedup();
        }
        Estimate::Value(h as f64)
    }
}

impl Heuristic for LmCount {
    fn name(&self) -> &'static str {
        "lmcount"
    }
    fn properties(&self) -> Properties {
        Properties {
            admissible: false,
            consistent: false,
            safe: true,
            preferred_operators: !self.opts.no_preferred,
        }
    }
    /// Without a path: the landmarks that hold in `state` count as reached.
    fn estimate(&mut self, s: &Bits, preferred: Option<&mut Vec<u32>>) -> Estimate {
        let mut r = std::mem::take(&mut self.scratch);
        r.iter_mut().for_each(|w| *w = 0);
        for l in 0..self.g.len() {
            if self.g.holds(l, s) {
                set_bit(&mut r, l);
            }
        }
        let e = self.count(s, &r, preferred);
        self.scratch = r;
        e
    }
    fn path_words(&self) -> usize {
        self.words
    }
    fn init_path(&mut self, s: &Bits, out: &mut [u64]) {
        out.iter_mut().for_each(|w| *w = 0);
        for l in 0..self.g.len() {
            if self.g.holds(l, s) {
                set_bit(out, l);
            }
        }
    }
    fn progress_path(&mut self, parent: &[u64], s: &Bits, out: &mut [u64]) {
        out.copy_from_slice(parent);
        for l in 0..self.g.len() {
            if !bit(parent, l) && self.accepted(l, s, parent) {
                set_bit(out, l);
            }
        }
    }
    fn estimate_path(
        &mut self,
        s: &Bits,
        path: &[u64],
        preferred: Option<&mut Vec<u32>>,
    ) -> Estimate {
        self.count(s, path, preferred)
    }
}
