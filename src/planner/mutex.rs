//! Mutex groups of a grounded task by a simple invariant synthesis (after Helmert 2009's,
//! on the ground task): a *candidate* is a set of (predicate, counted argument position)
//! pairs whose remaining arguments (the *key*) have the same length; it is an invariant when
//! at most one of its facts with one key is true in the initial state and every operator that
//! makes one of them true also deletes one of the same key that its precondition requires
//! and that it does not add again (so the count per key never grows). Each key of an invariant is a *mutex group*: no two of
//! its facts hold in one reachable state.
//!
//! Single predicates are tried first (`(at ?truck ?place)` counted on the place), then pairs
//! suggested by the operators that break a single candidate (an operator adding `(in ?p ?t)`
//! and deleting `(at ?p ?l)`). A counted position "none" (the whole fact is the key) lets
//! an arity-0 or fixed fact join a group (`(handempty)` with `(holding ?x)`). Conditional
//! effects and derived predicates are left out (a candidate with one is not an invariant):
//! the groups found are sound, not complete.
//!
//! May depend on: `planner::ground`.

use super::ground::GroundTask;
use std::collections::HashMap;

/// `(predicate, counted position)`; `NONE_POS`: the whole fact is the key.
type Part = (u32, u32);
const NONE_POS: u32 = u32::MAX;

/// The mutex groups of a task.
#[derive(Debug, Clone, Default)]
pub struct MutexGroups {
    /// Each group: its facts (2 or more), sorted.
    pub groups: Vec<Vec<u32>>,
    /// The groups of each fact.
    group_of: Vec<Vec<u32>>,
    /// The invariants found (as `predicate/position+...` strings, for reports).
    pub invariants: Vec<String>,
}

/// Per-fact data the synthesis needs: predicate id and argument ids.
struct Facts {
    pred: Vec<u32>,
    args: Vec<Vec<u32>>,
    pred_names: Vec<String>,
    arity: Vec<usize>,
}

impl Facts {
    fn new(task: &GroundTask) -> Self {
        let mut pid: HashMap<&str, u32> = HashMap::new();
        let mut oid: HashMap<&str, u32> = HashMap::new();
        let mut f = Facts {
            pred: Vec::new(),
            args: Vec::new(),
            pred_names: Vec::new(),
            arity: Vec::new(),
        };
        for a in &task.facts {
            let n = pid.len() as u32;
            let p = *pid.entry(a.predicate.as_str()).or_insert(n);
            if p as usize == f.pred_names.len() {
                f.pred_names.push(a.predicate.clone());
                f.arity.push(a.args.len());
            }
            f.pred.push(p);
            f.args.push(
                a.args
                    .iter()
                    .map(|o| {
                        let n = oid.len() as u32;
                        *oid.entry(o.as_str()).or_insert(n)
                    })
                    .collect(),
            );
        }
        f
    }

    /// The key of fact `x` under `part` (its arguments without the counted one), or `None`
    /// when the part is not about `x`'s predicate.
    fn key(&self, x: u32, part: Part) -> Option<Vec<u32>> {
        if self.pred[x as usize] != part.0 {
            return None;
        }
        let a = &self.args[x as usize];
        Some(
            a.iter()
                .enumerate()
                .filter(|&(i, _)| i as u32 != part.1)
                .map(|(_, &o)| o)
                .collect(),
        )
    }

    fn key_in(&self, x: u32, cand: &[Part]) -> Option<Vec<u32>> {
        cand.iter().find_map(|&p| self.key(x, p))
    }
}

impl MutexGroups {
    /// Finds the mutex groups of `task` (see the module docs).
    pub fn new(task: &GroundTask) -> Self {
        let facts = Facts::new(task);
        let mut derived = vec![false; facts.pred_names.len()];
        for (f, &d) in task.is_derived.iter().enumerate() {
            if d {
                derived[facts.pred[f] as usize] = true;
            }
        }
        let mut invariants: Vec<Vec<Part>> = Vec::new();
        let mut suggested: Vec<Vec<Part>> = Vec::new();
        for (p, (&is_derived, &arity)) in derived.iter().zip(&facts.arity).enumerate() {
            if is_derived {
                continue;
            }
            for i in 0..arity as u32 {
                let cand = vec![(p as u32, i)];
                match check(task, &facts, &cand) {
                    Ok(()) => invariants.push(cand),
                    Err(s) => suggested.extend(s),
                }
            }
        }
        suggested.sort();
        suggested.dedup();
        for cand in suggested.into_iter().take(MAX_PAIRS) {
            if cand.iter().any(|&(p, _)| derived[p as usize]) || invariants.contains(&cand) {
                continue;
            }
            if check(task, &facts, &cand).is_ok() {
                invariants.push(cand);
            }
        }
        Self::from_invariants(task, &facts, &invariants)
    }

    fn from_invariants(task: &GroundTask, facts: &Facts, invs: &[Vec<Part>]) -> Self {
        let mut out = MutexGroups {
            group_of: vec![Vec::new(); task.facts.len()],
            ..Default::default()
        };
        for cand in invs {
            let mut by_key: HashMap<Vec<u32>, Vec<u32>> = HashMap::new();
            for x in 0..task.facts.len() as u32 {
                if let Some(k) = facts.key_in(x, cand) {
                    by_key.entry(k).or_default().push(x);
                }
            }
            let mut keys: Vec<_> = by_key.into_iter().filter(|(_, v)| v.len() > 1).collect();
            keys.sort();
            for (_, g) in keys {
                let id = out.groups.len() as u32;
                for &x in &g {
                    out.group_of[x as usize].push(id);
                }
                out.groups.push(g);
            }
            out.invariants.push(
                cand.iter()
                    .map(|&(p, i)| {
                        let pos = if i == NONE_POS {
                            "-".into()
                        } else {
                            i.to_string()
                        };
                        format!("{}/{pos}", facts.pred_names[p as usize])
                    })
                    .collect::<Vec<_>>()
                    .join("+"),
            );
        }
        out
    }

    /// Whether facts `a` and `b` (different) are in one group: never both true.
    pub fn mutex(&self, a: u32, b: u32) -> bool {
        if a == b {
            return false;
        }
        let (ga, gb) = (&self.group_of[a as usize], &self.group_of[b as usize]);
        ga.iter().any(|g| gb.contains(g))
    }
}

/// Most two-part candidates tried.
const MAX_PAIRS: usize = 400;

/// The key of every fact under `cand` as a small id (`NO_KEY`: not in the candidate).
fn key_ids(facts: &Facts, cand: &[Part]) -> Vec<u32> {
    let mut ids: HashMap<Vec<u32>, u32> = HashMap::new();
    (0..facts.pred.len() as u32)
        .map(|x| match facts.key_in(x, cand) {
            None => NO_KEY,
            Some(k) => {
                let n = ids.len() as u32;
                *ids.entry(k).or_insert(n)
            }
        })
        .collect()
}

const NO_KEY: u32 = u32::MAX;

/// `Ok` when `cand` is an invariant of `task`; otherwise the two-part candidates the first
/// breaking operators suggest (for a single-part `cand`).
fn check(task: &GroundTask, facts: &Facts, cand: &[Part]) -> Result<(), Vec<Vec<Part>>> {
    let key = key_ids(facts, cand);
    let mut count: HashMap<u32, u32> = HashMap::new();
    for &x in &task.init {
        if key[x as usize] != NO_KEY {
            let c = count.entry(key[x as usize]).or_insert(0);
            *c += 1;
            if *c > 1 {
                return Err(Vec::new());
            }
        }
    }
    let mut suggest = Vec::new();
    let mut broken = false;
    let mut keys_added: Vec<u32> = Vec::new();
    for o in &task.ops {
        if o.cond.iter().any(|c| key[c.fact as usize] != NO_KEY) {
            return Err(Vec::new());
        }
        keys_added.clear();
        for &x in &o.add {
            let k = key[x as usize];
            if k == NO_KEY || o.pre_pos.contains(&x) {
                continue; // not in the candidate, or already true: the count does not grow
            }
            // a delete that the operator also adds does not happen (the add wins)
            let balanced = o.del.iter().any(|&d| {
                d != x && key[d as usize] == k && o.pre_pos.contains(&d) && !o.add.contains(&d)
            });
            if !balanced || keys_added.contains(&k) {
                broken = true;
                if cand.len() == 1 {
                    suggest.extend(suggestions(facts, o, x, cand[0]));
                    if suggest.len() > 16 {
                        return Err(suggest);
                    }
                    break;
                }
                return Err(Vec::new());
            }
            keys_added.push(k);
        }
    }
    if broken {
        Err(suggest)
    } else {
        Ok(())
    }
}

/// Two-part candidates for an operator `o` that adds `x` (of `part`) without a balancing
/// delete: `part` with each (predicate, position) of a deleted precondition whose key equals
/// `x`'s key.
fn suggestions(facts: &Facts, o: &super::ground::Operator, x: u32, part: Part) -> Vec<Vec<Part>> {
    let Some(k) = facts.key(x, part) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for &d in o
        .del
        .iter()
        .filter(|d| o.pre_pos.contains(d) && !o.add.contains(d))
    {
        let p = facts.pred[d as usize];
        if p == part.0 {
            continue;
        }
        let positions = (0..facts.arity[p as usize] as u32).chain([NONE_POS]);
        for i in positions {
            if facts.key(d, (p, i)).as_ref() == Some(&k) {
                let mut c = vec![part, (p, i)];
                c.sort();
                out.push(c);
            }
        }
    }
    out
}
