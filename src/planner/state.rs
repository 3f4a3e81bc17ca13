//! Packed bit-vector states over a [`GroundTask`]'s facts, operator application with
//! conditional effects, the stratified axiom evaluator and the successor generator.
//!
//! May depend on: `planner::ground` (the task).

use super::ground::{GroundTask, Operator};

/// A state: one bit per fact of the task.
pub type Bits = [u64];

/// Whether fact `f` holds in `s`.
#[inline]
pub fn holds(s: &Bits, f: u32) -> bool {
    (s[(f >> 6) as usize] >> (f & 63)) & 1 == 1
}

#[inline]
fn set(s: &mut Bits, f: u32) {
    s[(f >> 6) as usize] |= 1 << (f & 63);
}

#[inline]
fn clear(s: &mut Bits, f: u32) {
    s[(f >> 6) as usize] &= !(1 << (f & 63));
}

#[inline]
fn all(s: &Bits, pos: &[u32], neg: &[u32]) -> bool {
    pos.iter().all(|&f| holds(s, f)) && !neg.iter().any(|&f| holds(s, f))
}

/// Iterates over the set bits of `s`.
pub fn true_facts(s: &Bits) -> impl Iterator<Item = u32> + '_ {
    s.iter().enumerate().flat_map(|(w, &word)| {
        let mut bits = word;
        std::iter::from_fn(move || {
            if bits == 0 {
                return None;
            }
            let t = bits.trailing_zeros();
            bits &= bits - 1;
            Some((w as u32) * 64 + t)
        })
    })
}

/// State operations precomputed for one task.
#[derive(Debug, Clone)]
pub struct StateSpace {
    /// Words per state.
    pub words: usize,
    derived_mask: Vec<u64>,
    has_axioms: bool,
    /// operators indexed by one of their positive preconditions
    by_fact: Vec<Vec<u32>>,
    /// operators without positive preconditions
    always: Vec<u32>,
}

impl StateSpace {
    /// Precomputes the successor generator.
    pub fn new(task: &GroundTask) -> Self {
        let n = task.facts.len();
        let words = n.div_ceil(64).max(1);
        let mut derived_mask = vec![0u64; words];
        for (f, d) in task.is_derived.iter().enumerate() {
            if *d {
                set(&mut derived_mask, f as u32);
            }
        }
        let mut count = vec![0u32; n];
        for op in &task.ops {
            for &f in &op.pre_pos {
                count[f as usize] += 1;
            }
        }
        let mut by_fact = vec![Vec::new(); n];
        let mut always = Vec::new();
        for (i, op) in task.ops.iter().enumerate() {
            match op.pre_pos.iter().min_by_key(|&&f| count[f as usize]) {
                Some(&f) => by_fact[f as usize].push(i as u32),
                None => always.push(i as u32),
            }
        }
        StateSpace {
            words,
            derived_mask,
            has_axioms: !task.axioms.is_empty(),
            by_fact,
            always,
        }
    }

    /// The initial state (axioms evaluated).
    pub fn initial(&self, task: &GroundTask) -> Vec<u64> {
        let mut s = vec![0u64; self.words];
        for &f in &task.init {
            set(&mut s, f);
        }
        self.eval_axioms(task, &mut s);
        s
    }

    /// Recomputes the derived facts by a stratified fixpoint.
    pub fn eval_axioms(&self, task: &GroundTask, s: &mut Bits) {
        if !self.has_axioms {
            return;
        }
        for (w, m) in s.iter_mut().zip(&self.derived_mask) {
            *w &= !m;
        }
        for k in 0..task.strata.len().saturating_sub(1) {
            let axs = &task.axioms[task.strata[k]..task.strata[k + 1]];
            loop {
                let mut changed = false;
                for a in axs {
                    if !holds(s, a.head) && all(s, &a.body_pos, &a.body_neg) {
                        set(s, a.head);
                        changed = true;
                    }
                }
                if !changed {
                    break;
                }
            }
        }
    }

    /// Whether `op` is applicable in `s`.
    #[inline]
    pub fn applicable(&self, s: &Bits, op: &Operator) -> bool {
        all(s, &op.pre_pos, &op.pre_neg)
    }

    /// All applicable operators of `s`, appended to `out`.
    pub fn applicable_ops(&self, task: &GroundTask, s: &Bits, out: &mut Vec<u32>) {
        for &i in &self.always {
            if self.applicable(s, &task.ops[i as usize]) {
                out.push(i);
            }
        }
        for f in true_facts(s) {
            for &i in &self.by_fact[f as usize] {
                if self.applicable(s, &task.ops[i as usize]) {
                    out.push(i);
                }
            }
        }
    }

    /// Writes the successor of `s` under `op` into `out` (same length as `s`).
    pub fn apply_into(&self, task: &GroundTask, s: &Bits, op: &Operator, out: &mut Bits) {
        out.copy_from_slice(s);
        if op.cond.is_empty() {
            for &f in &op.del {
                clear(out, f);
            }
            for &f in &op.add {
                set(out, f);
            }
        } else {
            let mut adds: Vec<u32> = op.add.clone();
            let mut dels: Vec<u32> = op.del.clone();
            for c in &op.cond {
                if all(s, &c.cond_pos, &c.cond_neg) {
                    if c.add {
                        adds.push(c.fact)
                    } else {
                        dels.push(c.fact)
                    }
                }
            }
            for f in dels {
                clear(out, f);
            }
            for f in adds {
                set(out, f);
            }
        }
        self.eval_axioms(task, out);
    }

    /// Whether `s` satisfies the goal.
    pub fn is_goal(&self, task: &GroundTask, s: &Bits) -> bool {
        !task.goal_impossible && all(s, &task.goal_pos, &task.goal_neg)
    }
}
