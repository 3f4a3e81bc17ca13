//! Fact landmarks and the landmark-count heuristic (as in LAMA and Fast Downward's
//! `lmcount`).
//!
//! **Generation** is backchaining in the delete relaxation in the style of Richter, Helmert and
//! Westphal (2008) restricted to fact landmarks: every goal fact is a landmark; for a landmark
//! `p` that is false initially, the *first achievers* are the relaxed operators that add `p` and
//! are reachable from the initial state without any operator that adds `p`; every fact in the
//! precondition of all first achievers is a landmark too, greedy-necessarily ordered before
//! `p` (it must hold in the state just before `p` is first made true). Facts that cannot be
//! reached without `p` are ordered after it.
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

/// A landmark graph of fact landmarks with greedy-necessary orderings.
#[derive(Debug, Clone, Default)]
pub struct LandmarkGraph {
    /// The fact of each landmark.
    pub facts: Vec<u32>,
    /// Landmarks ordered before each landmark (must be reached first).
    pub parents: Vec<Vec<u32>>,
    /// Landmarks each landmark is greedy-necessarily ordered before.
    pub children: Vec<Vec<u32>>,
    /// Whether each landmark is a goal fact.
    pub is_goal: Vec<bool>,
    /// Task operators that can make each landmark true (unconditional or conditional add).
    pub achievers: Vec<Vec<u32>>,
    /// Whether generation stopped early on its time budget.
    pub truncated: bool,
}

const NONE: u32 = u32::MAX;

impl LandmarkGraph {
    /// Generates the landmarks of `task`, within `budget` of wall-clock time (the landmarks
    /// found so far are kept when it runs out; they are still landmarks).
    pub fn generate(task: &GroundTask, budget: Duration) -> Self {
        let t0 = Instant::now();
        let r = Relaxation::new(task, true);
        let nf = task.facts.len();
        let mut b = Builder {
            g: LandmarkGraph::default(),
            lm_of: vec![NONE; nf],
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
            let p = b.queue[qi];
            qi += 1;
            if init[p as usize] {
                continue;
            }
            reach.without_achievers_of(&r, &s0, p);
            let lp = b.lm_of[p as usize];
            for q in reach.shared_preconditions(&r, p) {
                if q as usize >= nf || q == p {
                    continue;
                }
                let lq = b.add(q);
                if !b.g.parents[lp as usize].contains(&lq) {
                    b.g.parents[lp as usize].push(lq);
                    b.g.children[lq as usize].push(lp);
                }
            }
        }
        let Builder { mut g, lm_of, .. } = b;
        g.achievers = landmark_achievers(task, &lm_of, g.facts.len());
        g.break_cycles();
        g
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
    /// the landmark of each task fact (`NONE`: not a landmark)
    lm_of: Vec<u32>,
    /// the facts made landmarks, in order (backchained from in turn)
    queue: Vec<u32>,
}

impl Builder {
    /// The landmark of fact `f`, made one (and queued) if it is not yet.
    fn add(&mut self, f: u32) -> u32 {
        if self.lm_of[f as usize] == NONE {
            self.lm_of[f as usize] = self.g.facts.len() as u32;
            self.g.facts.push(f);
            self.g.parents.push(Vec::new());
            self.g.children.push(Vec::new());
            self.g.is_goal.push(false);
            self.queue.push(f);
        }
        self.lm_of[f as usize]
    }
}

/// Relaxed reachability without the achievers of one fact.
struct Reach {
    unsat: Vec<u32>,
    reached: Vec<bool>,
    stack: Vec<u32>,
}

impl Reach {
    /// Marks the relaxed facts reachable from `s0` without any operator that adds `p`.
    fn without_achievers_of(&mut self, r: &Relaxation, s0: &Bits, p: u32) {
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
            if o.eff.contains(&p) {
                return;
            }
            for &e in &o.eff {
                if let Some(x) = reached.get_mut(e as usize) {
                    if !*x {
                        *x = true;
                        stack.push(e);
                    }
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

    /// The preconditions shared by all first achievers of `p`: the achievers whose
    /// preconditions are all reached (by [`without_achievers_of`](Self::without_achievers_of)).
    fn shared_preconditions(&self, r: &Relaxation, p: u32) -> Vec<u32> {
        let mut shared: Option<Vec<u32>> = None;
        for &i in &r.achievers[p as usize] {
            let o = &r.ops[i as usize];
            if !o
                .pre
                .iter()
                .all(|&q| self.reached.get(q as usize).copied().unwrap_or(false))
            {
                continue;
            }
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
}

/// The task operators that can make each of the `n` landmarks true (unconditional or
/// conditional add).
fn landmark_achievers(task: &GroundTask, lm_of: &[u32], n: usize) -> Vec<Vec<u32>> {
    let mut achievers = vec![Vec::new(); n];
    for (oi, o) in task.ops.iter().enumerate() {
        for &f in o
            .add
            .iter()
            .chain(o.cond.iter().filter(|c| c.add).map(|c| &c.fact))
        {
            let l = lm_of[f as usize];
            if l != NONE && achievers[l as usize].last() != Some(&(oi as u32)) {
                achievers[l as usize].push(oi as u32);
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
}

impl LmCount {
    /// Generates the landmarks of `task` (at most 10 s of generation).
    pub fn new(task: &GroundTask) -> Self {
        let g = LandmarkGraph::generate(task, Duration::from_secs(10));
        let words = g.len().div_ceil(64).max(1);
        let hopeless = (0..g.len())
            .map(|l| g.achievers[l].is_empty() && !task.is_derived[g.facts[l] as usize])
            .collect();
        LmCount {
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
        holds(s, self.g.facts[l]) && self.g.parents[l].iter().all(|&p| bit(reached, p as usize))
    }

    fn count(&mut self, s: &Bits, reached: &[u64], preferred: Option<&mut Vec<u32>>) -> Estimate {
        let mut h = 0u32;
        self.interesting.clear();
        for l in 0..self.g.len() {
            let f = self.g.facts[l];
            if !bit(reached, l) {
                h += 1;
                if self.g.parents[l].iter().all(|&p| bit(reached, p as usize)) {
                    self.interesting.push(l as u32);
                }
                if self.hopeless[l] && !holds(s, f) {
                    return Estimate::DeadEnd;
                }
            } else if !holds(s, f)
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
            preferred_operators: true,
        }
    }
    /// Without a path: the landmarks that hold in `state` count as reached.
    fn estimate(&mut self, s: &Bits, preferred: Option<&mut Vec<u32>>) -> Estimate {
        let mut r = std::mem::take(&mut self.scratch);
        r.iter_mut().for_each(|w| *w = 0);
        for l in 0..self.g.len() {
            if holds(s, self.g.facts[l]) {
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
            if holds(s, self.g.facts[l]) {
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
