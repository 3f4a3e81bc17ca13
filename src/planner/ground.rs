//! Normalisation and grounding: from a checked domain and problem to a [`GroundTask`].
//!
//! - Quantifiers: universal ones are expanded over the typed objects, existential ones in
//!   positive position become extra (hidden) parameters; conditions go to DNF, one schema per
//!   disjunct.
//! - Grounding by relaxed reachability: a semi-naive Datalog fixpoint over the positive
//!   preconditions (negative fluent literals are ignored, static ones evaluated exactly), so only
//!   ground actions reachable in the delete relaxation are built.
//! - Static facts are pruned; conditional effects stay in the ground task; derived predicates
//!   become ground axioms evaluated by a stratified fixpoint.
//!
//! The result has no link back to the AST.
//!
//! May depend on: `planner::ast`, `planner::check` (the type table), `planner::error`.

use super::ast::{self, Condition, Effect, NumExpr, Term, TypeRef};
use super::check::TypeTable;
use super::error::PlannerError;
use std::collections::{HashMap, HashSet};

/// A ground fact, for display.
#[derive(Debug, Clone, PartialEq, Eq, Hash, serde::Serialize)]
pub struct GroundAtom {
    /// Predicate name.
    pub predicate: String,
    /// Object names.
    pub args: Vec<String>,
}

impl std::fmt::Display for GroundAtom {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "({}", self.predicate)?;
        for a in &self.args {
            write!(f, " {a}")?;
        }
        write!(f, ")")
    }
}

/// A conditional effect of a ground operator.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CondEffect {
    /// Facts that must hold (in the state before the operator).
    pub cond_pos: Vec<u32>,
    /// Facts that must not hold.
    pub cond_neg: Vec<u32>,
    /// The fact made true or false.
    pub fact: u32,
    /// `true` for an add effect.
    pub add: bool,
}

/// A ground operator.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Operator {
    /// Action name (lower-case).
    pub action: String,
    /// Object arguments (the declared parameters only).
    pub args: Vec<String>,
    /// Facts that must hold.
    pub pre_pos: Vec<u32>,
    /// Facts that must not hold.
    pub pre_neg: Vec<u32>,
    /// Unconditional add effects.
    pub add: Vec<u32>,
    /// Unconditional delete effects.
    pub del: Vec<u32>,
    /// Conditional effects.
    pub cond: Vec<CondEffect>,
    /// Cost (1 without a `:metric`).
    pub cost: f64,
}

impl Operator {
    /// `(action arg ...)`.
    pub fn label(&self) -> String {
        let mut s = format!("({}", self.action);
        for a in &self.args {
            s.push(' ');
            s.push_str(a);
        }
        s.push(')');
        s
    }
}

/// A ground axiom `head <- body` (derived predicates).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Axiom {
    /// Facts that must hold.
    pub body_pos: Vec<u32>,
    /// Facts that must not hold.
    pub body_neg: Vec<u32>,
    /// The derived fact.
    pub head: u32,
}

/// The grounded task: facts, operators, axioms, initial state and goal.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct GroundTask {
    /// All fluent and derived facts; a state is a bit vector over them.
    pub facts: Vec<GroundAtom>,
    /// `is_derived[f]`: fact `f` is computed by axioms.
    pub is_derived: Vec<bool>,
    /// Operators.
    pub ops: Vec<Operator>,
    /// Axioms sorted by stratum.
    pub axioms: Vec<Axiom>,
    /// `axioms[strata[i]..strata[i+1]]` is stratum `i`.
    pub strata: Vec<usize>,
    /// Facts true initially (before axioms).
    pub init: Vec<u32>,
    /// Goal facts that must hold.
    pub goal_pos: Vec<u32>,
    /// Goal facts that must not hold.
    pub goal_neg: Vec<u32>,
    /// The goal is false in every state (a static or unreachable goal fact).
    pub goal_impossible: bool,
    /// No `:metric`: every operator costs 1.
    pub unit_cost: bool,
    /// True static facts (pruned from the task), for display and the KB.
    pub static_facts: Vec<GroundAtom>,
}

/// Limits for grounding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GroundLimits {
    /// Most ground operators.
    pub max_ops: usize,
    /// Most disjuncts of one condition's DNF.
    pub max_dnf: usize,
}

impl Default for GroundLimits {
    fn default() -> Self {
        GroundLimits {
            max_ops: 3_000_000,
            max_dnf: 20_000,
        }
    }
}

// ---------------------------------------------------------------- normalised schemas

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum NT {
    Var(u32),
    Obj(u32),
}

#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct NAtom {
    pred: u32,
    args: Vec<NT>,
}

#[derive(Debug, Clone, PartialEq, Eq, Hash)]
enum NLit {
    Atom(bool, NAtom),
    Eq(bool, NT, NT),
}

#[derive(Debug, Clone)]
struct NEffect {
    /// extra variables (indices continue after the action's)
    vars: Vec<u32>,
    cond: Vec<NLit>,
    add: bool,
    atom: NAtom,
}

#[derive(Debug, Clone)]
enum NCost {
    Unit,
    Const(f64),
    Fluent(NAtom),
}

/// A rule of the reachability program: an action disjunct or an axiom disjunct.
#[derive(Debug, Clone)]
struct Rule {
    /// type id per variable (index = variable), effect variables included
    var_types: Vec<u32>,
    /// the variables bound by the rule itself (parameters and used existentials)
    rule_vars: Vec<u32>,
    /// the positive atoms of the body
    pos: Vec<NAtom>,
    /// all literals of the body
    lits: Vec<NLit>,
    kind: RuleKind,
}

#[derive(Debug, Clone)]
enum RuleKind {
    Action {
        action: usize,
        n_params: usize,
        effects: Vec<NEffect>,
        cost: NCost,
    },
    Axiom {
        head: NAtom,
    },
}

struct Ctx<'a> {
    types: TypeTable,
    obj_names: Vec<String>,
    obj_ids: HashMap<String, u32>,
    obj_types: Vec<TypeRef>,
    /// object lists per type key; index used as "type id"
    type_objs: Vec<Vec<u32>>,
    type_members: Vec<Vec<bool>>,
    type_key: HashMap<String, u32>,
    pred_ids: HashMap<String, u32>,
    aux: Vec<AuxDef>,
    _marker: std::marker::PhantomData<&'a ()>,
    pred_names: Vec<String>,
    limits: GroundLimits,
}

fn type_key(t: &TypeRef) -> String {
    t.names().join(" ")
}

impl<'a> Ctx<'a> {
    fn type_id(&mut self, t: &TypeRef) -> u32 {
        let k = type_key(t);
        if let Some(&id) = self.type_key.get(&k) {
            return id;
        }
        let mut objs = Vec::new();
        let mut members = vec![false; self.obj_names.len()];
        for (i, ot) in self.obj_types.iter().enumerate() {
            if self.types.fits(ot, t) {
                objs.push(i as u32);
                members[i] = true;
            }
        }
        let id = self.type_objs.len() as u32;
        self.type_objs.push(objs);
        self.type_members.push(members);
        self.type_key.insert(k, id);
        id
    }

    fn obj(&self, name: &str) -> Result<u32, PlannerError> {
        self.obj_ids
            .get(name)
            .copied()
            .ok_or_else(|| PlannerError::Invalid(format!("undeclared object `{name}`")))
    }

    fn pred(&self, name: &str) -> Result<u32, PlannerError> {
        self.pred_ids
            .get(name)
            .copied()
            .ok_or_else(|| PlannerError::Invalid(format!("undeclared predicate `{name}`")))
    }
}

/// An auxiliary derived predicate that stands for a sub-formula (keeps DNFs small).
#[derive(Debug, Clone)]
struct AuxDef {
    pred: u32,
    head_vars: Vec<u32>,
    var_types: Vec<u32>,
    dnf: Vec<Vec<NLit>>,
}

/// Products of DNFs larger than this are avoided by an auxiliary derived predicate.
const AUX_THRESHOLD: usize = 16;

impl<'a> Ctx<'a> {
    /// Replaces a DNF by one literal over a fresh derived predicate; variables allocated at
    /// or after `start` are local to it.
    fn make_aux(&mut self, d: Dnf, start: usize, var_types: &[u32]) -> NLit {
        let mut vars = Vec::new();
        for conj in &d {
            referenced_vars(conj, &mut vars);
        }
        let mut head_vars: Vec<u32> = vars.into_iter().filter(|&v| (v as usize) < start).collect();
        head_vars.sort_unstable();
        let name = format!("__aux{}", self.aux.len());
        let pred = self.pred_names.len() as u32;
        self.pred_names.push(name.clone());
        self.pred_ids.insert(name, pred);
        self.aux.push(AuxDef {
            pred,
            head_vars: head_vars.clone(),
            var_types: var_types.to_vec(),
            dnf: d,
        });
        NLit::Atom(
            true,
            NAtom {
                pred,
                args: head_vars.into_iter().map(NT::Var).collect(),
            },
        )
    }
}

fn remap_lit(l: &NLit, map: &HashMap<u32, u32>) -> NLit {
    let t = |x: &NT| match x {
        NT::Var(v) => NT::Var(map.get(v).copied().unwrap_or(*v)),
        o => *o,
    };
    match l {
        NLit::Atom(s, a) => NLit::Atom(
            *s,
            NAtom {
                pred: a.pred,
                args: a.args.iter().map(t).collect(),
            },
        ),
        NLit::Eq(s, a, b) => NLit::Eq(*s, t(a), t(b)),
    }
}

/// The axiom rules of the auxiliary predicates.
fn aux_rules(ctx: &Ctx<'_>) -> Vec<Rule> {
    let mut out = Vec::new();
    for a in &ctx.aux {
        let mut map: HashMap<u32, u32> = HashMap::new();
        let mut vt = Vec::new();
        for &v in &a.head_vars {
            map.insert(v, vt.len() as u32);
            vt.push(a.var_types[v as usize]);
        }
        let mut locals = Vec::new();
        for conj in &a.dnf {
            referenced_vars(conj, &mut locals);
        }
        for v in locals {
            if let std::collections::hash_map::Entry::Vacant(e) = map.entry(v) {
                e.insert(vt.len() as u32);
                vt.push(a.var_types[v as usize]);
            }
        }
        let d: Dnf = a
            .dnf
            .iter()
            .map(|c| c.iter().map(|l| remap_lit(l, &map)).collect())
            .collect();
        let head = NAtom {
            pred: a.pred,
            args: (0..a.head_vars.len() as u32).map(NT::Var).collect(),
        };
        out.extend(make_rules(
            d,
            a.head_vars.len(),
            &vt,
            RuleKind::Axiom { head },
        ));
    }
    out
}

type Env = Vec<(String, NT)>;
type Dnf = Vec<Vec<NLit>>;

fn lookup(env: &Env, name: &str) -> Option<NT> {
    env.iter().rev().find(|(n, _)| n == name).map(|(_, t)| *t)
}

fn term(ctx: &Ctx<'_>, env: &Env, t: &Term) -> Result<NT, PlannerError> {
    match t {
        Term::Var(v) => lookup(env, &v.name)
            .ok_or_else(|| PlannerError::Invalid(format!("undeclared variable `?{}`", v.name))),
        Term::Const(c) => Ok(NT::Obj(ctx.obj(&c.name)?)),
    }
}

fn natom(ctx: &Ctx<'_>, env: &Env, a: &ast::Atom) -> Result<NAtom, PlannerError> {
    Ok(NAtom {
        pred: ctx.pred(&a.predicate.name)?,
        args: a
            .args
            .iter()
            .map(|t| term(ctx, env, t))
            .collect::<Result<_, _>>()?,
    })
}

fn and_dnf(a: Dnf, b: Dnf, max: usize) -> Result<Dnf, PlannerError> {
    if a.len().saturating_mul(b.len()) > max {
        return Err(PlannerError::TooLarge(format!(
            "a condition has more than {max} disjuncts in DNF"
        )));
    }
    let mut out = Vec::with_capacity(a.len() * b.len());
    for x in &a {
        for y in &b {
            let mut c = x.clone();
            c.extend(y.iter().cloned());
            out.push(c);
        }
    }
    Ok(out)
}

/// DNF of `c` (negated when `!pos`); existential variables get fresh indices from `next_var`
/// with their type pushed to `var_types`.
fn dnf(
    ctx: &mut Ctx<'_>,
    env: &mut Env,
    c: &Condition,
    pos: bool,
    var_types: &mut Vec<u32>,
) -> Result<Dnf, PlannerError> {
    Ok(match c {
        Condition::Atom(a) => vec![vec![NLit::Atom(pos, natom(ctx, env, a)?)]],
        Condition::Equal(a, b) => {
            let (a, b) = (term(ctx, env, a)?, term(ctx, env, b)?);
            match (a, b) {
                (NT::Obj(x), NT::Obj(y)) => {
                    if (x == y) == pos {
                        vec![vec![]]
                    } else {
                        vec![]
                    }
                }
                _ => vec![vec![NLit::Eq(pos, a, b)]],
            }
        }
        Condition::Not(c) => dnf(ctx, env, c, !pos, var_types)?,
        Condition::And(cs) | Condition::Or(cs) => {
            let conj = matches!(c, Condition::And(_)) == pos;
            junction_dnf(ctx, env, cs, pos, conj, var_types)?
        }
        Condition::Imply(a, b) => {
            let alt = Condition::Or(vec![Condition::Not(a.clone()), (**b).clone()]);
            dnf(ctx, env, &alt, pos, var_types)?
        }
        Condition::Exists(vs, body) | Condition::Forall(vs, body) => {
            // an undeclared type that names a unary predicate is read as that predicate
            if let Some(guarded) = predicate_types(ctx, c, vs, body) {
                return dnf(ctx, env, &guarded, pos, var_types);
            }
            if matches!(c, Condition::Exists(..)) == pos {
                let n = env.len();
                bind_fresh(ctx, env, vs, var_types);
                let r = dnf(ctx, env, body, pos, var_types);
                env.truncate(n);
                r?
            } else {
                universal_dnf(ctx, env, vs, body, pos, var_types)?
            }
        }
    })
}

/// Binds the variables `vs` to fresh variables in `env`, their types pushed to
/// `var_types`; returns the new variables.
fn bind_fresh(
    ctx: &mut Ctx<'_>,
    env: &mut Env,
    vs: &[ast::Typed],
    var_types: &mut Vec<u32>,
) -> std::ops::Range<u32> {
    let first = var_types.len() as u32;
    for v in vs {
        let t = ctx.type_id(&v.ty);
        let idx = var_types.len() as u32;
        var_types.push(t);
        env.push((v.name.name.clone(), NT::Var(idx)));
    }
    first..var_types.len() as u32
}

/// DNF of a conjunction (`conj`) or disjunction of `cs` (each negated when `!pos`): the
/// product of the parts' DNFs, a large part replaced by an auxiliary derived predicate, or
/// their union.
fn junction_dnf(
    ctx: &mut Ctx<'_>,
    env: &mut Env,
    cs: &[Condition],
    pos: bool,
    conj: bool,
    var_types: &mut Vec<u32>,
) -> Result<Dnf, PlannerError> {
    let max = ctx.limits.max_dnf;
    if !conj {
        let mut acc: Dnf = Vec::new();
        for c in cs {
            acc.extend(dnf(ctx, env, c, pos, var_types)?);
            if acc.len() > max {
                return Err(PlannerError::TooLarge(format!(
                    "a condition has more than {max} disjuncts in DNF"
                )));
            }
        }
        return Ok(acc);
    }
    let mut acc: Dnf = vec![vec![]];
    for c in cs {
        let start = var_types.len();
        let mut d = dnf(ctx, env, c, pos, var_types)?;
        if d.len() > 1 && acc.len() * d.len() > AUX_THRESHOLD {
            d = vec![vec![ctx.make_aux(d, start, var_types)]];
        }
        acc = and_dnf(acc, d, max)?;
        if acc.is_empty() {
            break;
        }
    }
    Ok(acc)
}

/// DNF of a universally quantified `body` (existential when `!pos`): a disjunctive body
/// becomes not (exists x: not body), with the existential part as an auxiliary derived
/// predicate; a conjunctive one is expanded over the objects.
fn universal_dnf(
    ctx: &mut Ctx<'_>,
    env: &mut Env,
    vs: &[ast::Typed],
    body: &Condition,
    pos: bool,
    var_types: &mut Vec<u32>,
) -> Result<Dnf, PlannerError> {
    let start = var_types.len();
    let n = env.len();
    bind_fresh(ctx, env, vs, var_types);
    let probe = dnf(ctx, env, body, pos, var_types);
    env.truncate(n);
    let probe = probe?;
    if probe.len() > 1 {
        var_types.truncate(start);
        bind_fresh(ctx, env, vs, var_types);
        let neg = dnf(ctx, env, body, !pos, var_types);
        env.truncate(n);
        let lit = ctx.make_aux(neg?, start, var_types);
        let NLit::Atom(_, a) = lit else {
            return Err(PlannerError::Invalid("internal: auxiliary literal".into()));
        };
        return Ok(vec![vec![NLit::Atom(false, a)]]);
    }
    var_types.truncate(start);
    // a conjunctive body: the product of its DNFs over every combination of objects of the
    // variables' types
    let max = ctx.limits.max_dnf;
    let mut acc: Dnf = vec![vec![]];
    let lists: Vec<Vec<u32>> = vs
        .iter()
        .map(|v| {
            let t = ctx.type_id(&v.ty);
            ctx.type_objs[t as usize].clone()
        })
        .collect();
    let mut idx = vec![0usize; vs.len()];
    if lists.iter().any(|l| l.is_empty()) {
        return Ok(vec![vec![]]);
    }
    loop {
        let n = env.len();
        for (k, v) in vs.iter().enumerate() {
            env.push((v.name.name.clone(), NT::Obj(lists[k][idx[k]])));
        }
        let d = dnf(ctx, env, body, pos, var_types);
        env.truncate(n);
        acc = and_dnf(acc, d?, max)?;
        if acc.is_empty() {
            break;
        }
        // next combination
        let mut k = 0;
        loop {
            if k == vs.len() {
                return Ok(acc);
            }
            idx[k] += 1;
            if idx[k] < lists[k].len() {
                break;
            }
            idx[k] = 0;
            k += 1;
        }
    }
    Ok(acc)
}

fn predicate_types(
    ctx: &Ctx<'_>,
    c: &Condition,
    vs: &[ast::Typed],
    body: &Condition,
) -> Option<Condition> {
    let mut guards = Vec::new();
    let mut vars = Vec::new();
    for v in vs {
        match &v.ty {
            TypeRef::Named(t)
                if !ctx.types.declared(&t.name) && ctx.pred_ids.contains_key(t.name.as_str()) =>
            {
                guards.push(Condition::Atom(ast::Atom {
                    predicate: t.clone(),
                    args: vec![Term::Var(v.name.clone())],
                    span: t.span,
                }));
                vars.push(ast::Typed {
                    name: v.name.clone(),
                    ty: TypeRef::object(),
                });
            }
            _ => vars.push(v.clone()),
        }
    }
    if guards.is_empty() {
        return None;
    }
    let guard = Condition::And(guards);
    Some(match c {
        Condition::Exists(..) => {
            Condition::Exists(vars, Box::new(Condition::And(vec![guard, body.clone()])))
        }
        _ => Condition::Forall(
            vars,
            Box::new(Condition::Imply(Box::new(guard), Box::new(body.clone()))),
        ),
    })
}

/// Flattens an effect into conditional literal effects.
#[allow(clippy::too_many_arguments)]
fn flatten_effect(
    ctx: &mut Ctx<'_>,
    env: &mut Env,
    e: &Effect,
    cond: &Dnf,
    vars: &[u32],
    var_types: &mut Vec<u32>,
    out: &mut Vec<NEffect>,
    cost: &mut Option<NCost>,
) -> Result<(), PlannerError> {
    match e {
        Effect::Add(a) | Effect::Delete(a) => {
            let atom = natom(ctx, env, a)?;
            for c in cond {
                out.push(NEffect {
                    vars: vars.to_vec(),
                    cond: c.clone(),
                    add: matches!(e, Effect::Add(_)),
                    atom: atom.clone(),
                });
            }
        }
        Effect::And(es) => {
            for e in es {
                flatten_effect(ctx, env, e, cond, vars, var_types, out, cost)?;
            }
        }
        Effect::Forall(vs, body) => {
            let n = env.len();
            let mut vars = vars.to_vec();
            vars.extend(bind_fresh(ctx, env, vs, var_types));
            let r = flatten_effect(ctx, env, body, cond, &vars, var_types, out, cost);
            env.truncate(n);
            r?;
        }
        Effect::When(c, body) => {
            let before = var_types.len();
            let d = dnf(ctx, env, c, true, var_types)?;
            // existential variables of the condition act as effect-local universal ones
            let mut vars = vars.to_vec();
            vars.extend(before as u32..var_types.len() as u32);
            let combined = and_dnf(cond.clone(), d, ctx.limits.max_dnf)?;
            flatten_effect(ctx, env, body, &combined, &vars, var_types, out, cost)?;
        }
        Effect::Increase(_, v) => {
            *cost = Some(match v {
                NumExpr::Number(x) => NCost::Const(*x),
                NumExpr::Fluent(f) => NCost::Fluent(NAtom {
                    pred: u32::MAX,
                    args: f
                        .args
                        .iter()
                        .map(|t| term(ctx, env, t))
                        .collect::<Result<_, _>>()?,
                }),
            });
            if let NumExpr::Fluent(f) = v
                && let Some(NCost::Fluent(a)) = cost
            {
                a.pred = ctx.func_id(&f.predicate.name);
            }
        }
    }
    Ok(())
}

impl<'a> Ctx<'a> {
    fn func_id(&mut self, name: &str) -> u32 {
        // functions share the predicate name table, offset to avoid clashes
        let key = format!("#fn {name}");
        if let Some(i) = self.pred_names.iter().position(|n| *n == key) {
            return i as u32;
        }
        self.pred_names.push(key);
        (self.pred_names.len() - 1) as u32
    }
}

// ---------------------------------------------------------------- reachability

struct Facts {
    /// per predicate: flat argument lists
    by_pred: Vec<Vec<Vec<u32>>>,
    set: HashSet<(u32, Vec<u32>)>,
    /// (pred, position, object) -> indices into by_pred[pred]
    index: HashMap<(u32, u32, u32), Vec<u32>>,
}

impl Facts {
    fn new(npreds: usize) -> Self {
        Facts {
            by_pred: vec![Vec::new(); npreds],
            set: HashSet::new(),
            index: HashMap::new(),
        }
    }
    fn insert(&mut self, pred: u32, args: Vec<u32>) -> bool {
        if self.set.contains(&(pred, args.clone())) {
            return false;
        }
        let list = &mut self.by_pred[pred as usize];
        let idx = list.len() as u32;
        for (k, &o) in args.iter().enumerate() {
            self.index.entry((pred, k as u32, o)).or_default().push(idx);
        }
        list.push(args.clone());
        self.set.insert((pred, args));
        true
    }
    fn contains(&self, pred: u32, args: &[u32]) -> bool {
        self.set.contains(&(pred, args.to_vec()))
    }
}

fn unify(atom: &NAtom, fact: &[u32], binding: &mut [u32], trail: &mut Vec<u32>) -> bool {
    for (t, &o) in atom.args.iter().zip(fact) {
        match *t {
            NT::Obj(x) => {
                if x != o {
                    return false;
                }
            }
            NT::Var(v) => {
                let b = &mut binding[v as usize];
                if *b == u32::MAX {
                    *b = o;
                    trail.push(v);
                } else if *b != o {
                    return false;
                }
            }
        }
    }
    true
}

fn resolve(t: NT, binding: &[u32]) -> u32 {
    match t {
        NT::Obj(o) => o,
        NT::Var(v) => binding[v as usize],
    }
}

struct Grounder<'c, 'a> {
    ctx: &'c Ctx<'a>,
    is_static: &'c [bool],
    statics: &'c Facts,
    facts: Facts,
    queue: Vec<(u32, Vec<u32>)>,
    seen_bindings: HashSet<(u32, Vec<u32>)>,
    fired: Vec<(u32, Vec<u32>)>,
}

impl<'c, 'a> Grounder<'c, 'a> {
    fn add_fact(&mut self, pred: u32, args: Vec<u32>) {
        if self.facts.insert(pred, args.clone()) {
            self.queue.push((pred, args));
        }
    }

    /// Joins the remaining positive atoms, then enumerates free variables and fires.
    fn join(
        &mut self,
        ri: usize,
        rule: &Rule,
        done: &mut [bool],
        binding: &mut [u32],
    ) -> Result<(), PlannerError> {
        let mut best: Option<(usize, usize)> = None;
        for (k, a) in rule.pos.iter().enumerate() {
            if done[k] {
                continue;
            }
            let bound = a
                .args
                .iter()
                .filter(|t| match t {
                    NT::Obj(_) => true,
                    NT::Var(v) => binding[*v as usize] != u32::MAX,
                })
                .count();
            if best.is_none_or(|(_, b)| bound > b) {
                best = Some((k, bound));
            }
        }
        let Some((k, _)) = best else {
            return self.enumerate_free(ri, rule, binding, 0);
        };
        let atom = &rule.pos[k];
        let mut cands: Option<Vec<u32>> = None;
        for (pos, t) in atom.args.iter().enumerate() {
            let o = match *t {
                NT::Obj(o) => o,
                NT::Var(v) if binding[v as usize] != u32::MAX => binding[v as usize],
                _ => continue,
            };
            match self.facts.index.get(&(atom.pred, pos as u32, o)) {
                Some(l) => cands = Some(l.clone()),
                None => return Ok(()),
            }
            break;
        }
        let list: Vec<Vec<u32>> = match cands {
            Some(idx) => idx
                .iter()
                .map(|&i| self.facts.by_pred[atom.pred as usize][i as usize].clone())
                .collect(),
            None => self.facts.by_pred[atom.pred as usize].clone(),
        };
        done[k] = true;
        let mut trail = Vec::new();
        for f in &list {
            trail.clear();
            if unify(atom, f, binding, &mut trail) {
                self.join(ri, rule, done, binding)?;
            }
            for &v in &trail {
                binding[v as usize] = u32::MAX;
            }
        }
        done[k] = false;
        Ok(())
    }

    fn enumerate_free(
        &mut self,
        ri: usize,
        rule: &Rule,
        binding: &mut [u32],
        from: usize,
    ) -> Result<(), PlannerError> {
        let mut k = from;
        while k < rule.rule_vars.len() && binding[rule.rule_vars[k] as usize] != u32::MAX {
            k += 1;
        }
        if k == rule.rule_vars.len() {
            return self.fire(ri, rule, binding);
        }
        let v = rule.rule_vars[k] as usize;
        let t = rule.var_types[v] as usize;
        for i in 0..self.ctx.type_objs[t].len() {
            binding[v] = self.ctx.type_objs[t][i];
            self.enumerate_free(ri, rule, binding, k + 1)?;
        }
        binding[v] = u32::MAX;
        Ok(())
    }

    fn fire(&mut self, ri: usize, rule: &Rule, binding: &[u32]) -> Result<(), PlannerError> {
        for &v in &rule.rule_vars {
            let t = rule.var_types[v as usize] as usize;
            if !self.ctx.type_members[t][binding[v as usize] as usize] {
                return Ok(());
            }
        }
        if !lits_hold_static(self.is_static, self.statics, &rule.lits, binding) {
            return Ok(());
        }
        if !self.seen_bindings.insert((ri as u32, binding.to_vec())) {
            return Ok(());
        }
        if self.fired.len() >= self.ctx.limits.max_ops {
            return Err(PlannerError::TooLarge(format!(
                "more than {} reachable ground actions",
                self.ctx.limits.max_ops
            )));
        }
        self.fired.push((ri as u32, binding.to_vec()));
        match &rule.kind {
            RuleKind::Axiom { head } => {
                let args = head.args.iter().map(|t| resolve(*t, binding)).collect();
                self.add_fact(head.pred, args);
            }
            RuleKind::Action { effects, .. } => {
                let mut b = binding.to_vec();
                let mut new = Vec::new();
                for e in effects.iter().filter(|e| e.add) {
                    for_each_binding(self.ctx, &rule.var_types, &e.vars, &mut b, &mut |b| {
                        if lits_hold_static(self.is_static, self.statics, &e.cond, b) {
                            let args: Vec<u32> =
                                e.atom.args.iter().map(|t| resolve(*t, b)).collect();
                            new.push((e.atom.pred, args));
                        }
                    });
                }
                for (p, a) in new {
                    self.add_fact(p, a);
                }
            }
        }
        Ok(())
    }
}

fn lits_hold_static(is_static: &[bool], statics: &Facts, lits: &[NLit], binding: &[u32]) -> bool {
    for l in lits {
        match l {
            NLit::Eq(pos, a, b) => {
                if (resolve(*a, binding) == resolve(*b, binding)) != *pos {
                    return false;
                }
            }
            NLit::Atom(pos, a) => {
                if is_static[a.pred as usize] {
                    let args: Vec<u32> = a.args.iter().map(|t| resolve(*t, binding)).collect();
                    if statics.contains(a.pred, &args) != *pos {
                        return false;
                    }
                }
            }
        }
    }
    true
}

/// Calls `f` for each assignment of `vars` over their types.
fn for_each_binding(
    ctx: &Ctx<'_>,
    var_types: &[u32],
    vars: &[u32],
    b: &mut [u32],
    f: &mut dyn FnMut(&[u32]),
) {
    fn rec(
        ctx: &Ctx<'_>,
        var_types: &[u32],
        vars: &[u32],
        k: usize,
        b: &mut [u32],
        f: &mut dyn FnMut(&[u32]),
    ) {
        if k == vars.len() {
            f(b);
            return;
        }
        let v = vars[k] as usize;
        let t = var_types[v] as usize;
        for i in 0..ctx.type_objs[t].len() {
            b[v] = ctx.type_objs[t][i];
            rec(ctx, var_types, vars, k + 1, b, f);
        }
        b[v] = u32::MAX;
    }
    rec(ctx, var_types, vars, 0, b, f);
}

fn referenced_vars(lits: &[NLit], out: &mut Vec<u32>) {
    let mut push = |t: &NT| {
        if let NT::Var(v) = t
            && !out.contains(v)
        {
            out.push(*v);
        }
    };
    for l in lits {
        match l {
            NLit::Atom(_, a) => a.args.iter().for_each(&mut push),
            NLit::Eq(_, a, b) => {
                push(a);
                push(b);
            }
        }
    }
}

fn make_rules(disjuncts: Dnf, n_params: usize, var_types: &[u32], kind: RuleKind) -> Vec<Rule> {
    disjuncts
        .into_iter()
        .map(|lits| {
            let mut rule_vars: Vec<u32> = (0..n_params as u32).collect();
            referenced_vars(&lits, &mut rule_vars);
            let pos = lits
                .iter()
                .filter_map(|l| match l {
                    NLit::Atom(true, a) => Some(a.clone()),
                    _ => None,
                })
                .collect();
            Rule {
                var_types: var_types.to_vec(),
                rule_vars,
                pos,
                lits,
                kind: kind.clone(),
            }
        })
        .collect()
}

const GOAL_PRED: &str = "__goal";

/// Grounds a problem of a domain (both assumed checked; remaining inconsistencies are
/// reported as [`PlannerError::Invalid`]).
///
/// The phases: intern the objects and predicates, normalise the actions, axioms and goal
/// into reachability rules, read the initial state, run the reachability fixpoint, then
/// instantiate the reached rules into operators and axioms, stratify the axioms and set the
/// initial state and goal.
pub fn ground(
    d: &ast::Domain,
    p: &ast::Problem,
    limits: GroundLimits,
) -> Result<GroundTask, PlannerError> {
    let _span = tracing::info_span!("ground", domain = %d.name, problem = %p.name).entered();
    let (mut ctx, goal_pred) = Ctx::intern(d, p, limits);
    let use_costs = p.metric.is_some();
    let mut rules = action_rules(&mut ctx, d, use_costs)?;
    rules.extend(derived_rules(&mut ctx, d)?);
    let direct_goal = goal_rule(&mut ctx, p, goal_pred, &mut rules)?;
    rules.extend(aux_rules(&ctx));
    let preds = PredClasses::of(&rules, ctx.pred_names.len());
    let init = InitState::read(&ctx, p, &preds)?;
    let (facts, fired) = reach(&ctx, &rules, &preds.is_static, &init)?;
    let mut task = GroundTask {
        unit_cost: !use_costs,
        ..GroundTask::default()
    };
    let inst = Instantiator {
        ctx: &ctx,
        is_static: &preds.is_static,
        statics: &init.statics,
        fvalues: &init.fvalues,
        fact_id: task_facts(&ctx, &facts, &init.statics, &preds, &mut task),
    };
    let axiom_heads = inst.rules(d, &rules, &fired, &mut task)?;
    stratify(&rules, &preds.is_derived, &axiom_heads, &mut task)?;
    inst.init_and_goal(&init.facts, direct_goal, goal_pred, &mut task);
    tracing::info!(
        facts = task.facts.len(),
        ops = task.ops.len(),
        axioms = task.axioms.len(),
        "grounded"
    );
    Ok(task)
}

// ---------------------------------------------------------------- phase 1: intern

impl<'a> Ctx<'a> {
    /// The context of a domain and problem: objects (constants first) and predicates
    /// (declared, derived, then the goal predicate) get their ids. Returns it and the id of
    /// the goal predicate.
    fn intern(d: &ast::Domain, p: &ast::Problem, limits: GroundLimits) -> (Self, u32) {
        let mut ctx = Ctx {
            types: TypeTable::new(d),
            obj_names: Vec::new(),
            obj_ids: HashMap::new(),
            obj_types: Vec::new(),
            type_objs: Vec::new(),
            type_members: Vec::new(),
            type_key: HashMap::new(),
            pred_ids: HashMap::new(),
            pred_names: Vec::new(),
            limits,
            aux: Vec::new(),
            _marker: std::marker::PhantomData,
        };
        for o in d.constants.iter().chain(&p.objects) {
            if ctx.obj_ids.contains_key(&o.name.name) {
                continue;
            }
            ctx.obj_ids
                .insert(o.name.name.clone(), ctx.obj_names.len() as u32);
            ctx.obj_names.push(o.name.name.clone());
            ctx.obj_types.push(o.ty.clone());
        }
        for pd in &d.predicates {
            let id = ctx.pred_names.len() as u32;
            if ctx.pred_ids.insert(pd.name.name.clone(), id).is_none() {
                ctx.pred_names.push(pd.name.name.clone());
            }
        }
        for x in &d.derived {
            if !ctx.pred_ids.contains_key(x.head.name.name.as_str()) {
                let id = ctx.pred_names.len() as u32;
                ctx.pred_ids.insert(x.head.name.name.clone(), id);
                ctx.pred_names.push(x.head.name.name.clone());
            }
        }
        let goal_pred = ctx.pred_names.len() as u32;
        ctx.pred_ids.insert(GOAL_PRED.to_string(), goal_pred);
        ctx.pred_names.push(GOAL_PRED.into());
        (ctx, goal_pred)
    }

    /// An environment binding `params` to variables `0..`, with their type ids.
    fn param_env(&mut self, params: &[ast::Typed]) -> (Env, Vec<u32>) {
        let mut env: Env = Vec::new();
        let mut var_types = Vec::new();
        for (i, prm) in params.iter().enumerate() {
            env.push((prm.name.name.clone(), NT::Var(i as u32)));
            var_types.push(self.type_id(&prm.ty));
        }
        (env, var_types)
    }
}

// ---------------------------------------------------------------- phase 2: rules

/// The rules of the actions: one per disjunct of each precondition.
fn action_rules(
    ctx: &mut Ctx<'_>,
    d: &ast::Domain,
    use_costs: bool,
) -> Result<Vec<Rule>, PlannerError> {
    let mut rules = Vec::new();
    for (ai, a) in d.actions.iter().enumerate() {
        let (mut env, mut var_types) = ctx.param_env(&a.params);
        let pre = match &a.precondition {
            Some(c) => dnf(ctx, &mut env, c, true, &mut var_types)?,
            None => vec![vec![]],
        };
        let mut effects = Vec::new();
        let mut cost = None;
        if let Some(e) = &a.effect {
            flatten_effect(
                ctx,
                &mut env,
                e,
                &vec![vec![]],
                &[],
                &mut var_types,
                &mut effects,
                &mut cost,
            )?;
        }
        let cost = if use_costs {
            cost.unwrap_or(NCost::Const(0.0))
        } else {
            NCost::Unit
        };
        let kind = RuleKind::Action {
            action: ai,
            n_params: a.params.len(),
            effects,
            cost,
        };
        rules.extend(make_rules(pre, a.params.len(), &var_types, kind));
    }
    Ok(rules)
}

/// The rules of the derived predicates: one per disjunct of each body.
fn derived_rules(ctx: &mut Ctx<'_>, d: &ast::Domain) -> Result<Vec<Rule>, PlannerError> {
    let mut rules = Vec::new();
    for x in &d.derived {
        let (mut env, mut var_types) = ctx.param_env(&x.head.params);
        let head = NAtom {
            pred: ctx.pred(&x.head.name.name)?,
            args: (0..x.head.params.len() as u32).map(NT::Var).collect(),
        };
        let body = dnf(ctx, &mut env, &x.body, true, &mut var_types)?;
        rules.extend(make_rules(
            body,
            x.head.params.len(),
            &var_types,
            RuleKind::Axiom { head },
        ));
    }
    Ok(rules)
}

/// The goal: returned directly when it is a single variable-free conjunction, else made an
/// axiom for the goal predicate (added to `rules`, and `None` returned).
fn goal_rule(
    ctx: &mut Ctx<'_>,
    p: &ast::Problem,
    goal_pred: u32,
    rules: &mut Vec<Rule>,
) -> Result<Option<Vec<NLit>>, PlannerError> {
    let mut goal_vt = Vec::new();
    let goal_dnf = match &p.goal {
        Some(g) => dnf(ctx, &mut Vec::new(), g, true, &mut goal_vt)?,
        None => vec![vec![]],
    };
    if goal_dnf.len() == 1 && goal_vt.is_empty() {
        return Ok(goal_dnf.into_iter().next());
    }
    let head = NAtom {
        pred: goal_pred,
        args: Vec::new(),
    };
    rules.extend(make_rules(goal_dnf, 0, &goal_vt, RuleKind::Axiom { head }));
    Ok(None)
}

/// Which predicates are static (no rule makes them true) and which derived.
struct PredClasses {
    is_static: Vec<bool>,
    is_derived: Vec<bool>,
}

impl PredClasses {
    fn of(rules: &[Rule], npreds: usize) -> Self {
        let mut is_fluent = vec![false; npreds];
        let mut is_derived = vec![false; npreds];
        for r in rules {
            match &r.kind {
                RuleKind::Action { effects, .. } => {
                    for e in effects {
                        is_fluent[e.atom.pred as usize] = true;
                    }
                }
                RuleKind::Axiom { head } => {
                    is_fluent[head.pred as usize] = true;
                    is_derived[head.pred as usize] = true;
                }
            }
        }
        PredClasses {
            is_static: is_fluent.iter().map(|f| !f).collect(),
            is_derived,
        }
    }
}

// ---------------------------------------------------------------- phase 3: initial state

/// The initial state read from `:init`.
struct InitState {
    /// The static facts.
    statics: Facts,
    /// Every given fact but the derived ones, in order.
    facts: Vec<(u32, Vec<u32>)>,
    /// Numeric fluent values.
    fvalues: HashMap<(String, Vec<u32>), f64>,
}

impl InitState {
    fn read(ctx: &Ctx<'_>, p: &ast::Problem, preds: &PredClasses) -> Result<Self, PlannerError> {
        let mut init = InitState {
            statics: Facts::new(ctx.pred_names.len()),
            facts: Vec::new(),
            fvalues: HashMap::new(),
        };
        let objs = |args: &[Term]| -> Result<Vec<u32>, PlannerError> {
            args.iter().map(|t| ctx.obj(&t.ident().name)).collect()
        };
        for e in &p.init {
            match e {
                ast::InitEntry::Atom(a) => {
                    let pred = ctx.pred(&a.predicate.name)?;
                    let args = objs(&a.args)?;
                    if preds.is_derived[pred as usize] {
                        continue; // derived facts are computed, never given
                    }
                    if preds.is_static[pred as usize] {
                        init.statics.insert(pred, args.clone());
                    }
                    init.facts.push((pred, args));
                }
                ast::InitEntry::Assign(f, v) => {
                    let args = objs(&f.args)?;
                    init.fvalues.insert((f.predicate.name.clone(), args), *v);
                }
            }
        }
        Ok(init)
    }
}

// ---------------------------------------------------------------- phase 4: reachability

/// A fired rule instance: the rule and its binding.
type Fired = (u32, Vec<u32>);

/// The facts reachable in the delete relaxation, and the rule instances fired (rule,
/// binding), in order.
fn reach(
    ctx: &Ctx<'_>,
    rules: &[Rule],
    is_static: &[bool],
    init: &InitState,
) -> Result<(Facts, Vec<Fired>), PlannerError> {
    let npreds = ctx.pred_names.len();
    let mut triggers: Vec<Vec<(usize, usize)>> = vec![Vec::new(); npreds];
    for (ri, r) in rules.iter().enumerate() {
        for (k, a) in r.pos.iter().enumerate() {
            triggers[a.pred as usize].push((ri, k));
        }
    }
    let mut g = Grounder {
        ctx,
        is_static,
        statics: &init.statics,
        facts: Facts::new(npreds),
        queue: Vec::new(),
        seen_bindings: HashSet::new(),
        fired: Vec::new(),
    };
    for (pred, args) in &init.facts {
        g.add_fact(*pred, args.clone());
    }
    for (ri, r) in rules.iter().enumerate() {
        if r.pos.is_empty() {
            let mut b = vec![u32::MAX; r.var_types.len()];
            g.enumerate_free(ri, r, &mut b, 0)?;
        }
    }
    while let Some((pred, args)) = g.queue.pop() {
        for &(ri, k) in &triggers[pred as usize] {
            let r = &rules[ri];
            let mut b = vec![u32::MAX; r.var_types.len()];
            let mut trail = Vec::new();
            if unify(&r.pos[k], &args, &mut b, &mut trail) {
                let mut done = vec![false; r.pos.len()];
                done[k] = true;
                g.join(ri, r, &mut done, &mut b)?;
            }
        }
    }
    let Grounder { facts, fired, .. } = g;
    Ok((facts, fired))
}

// ---------------------------------------------------------------- phase 5: instantiate

/// The display form of a fact.
fn display_atom(ctx: &Ctx<'_>, pred: usize, args: &[u32]) -> GroundAtom {
    GroundAtom {
        predicate: ctx.pred_names[pred].clone(),
        args: args
            .iter()
            .map(|&o| ctx.obj_names[o as usize].clone())
            .collect(),
    }
}

/// Fills the task's facts (the reached fluent and derived ones) and static facts; returns
/// the id of each task fact.
fn task_facts(
    ctx: &Ctx<'_>,
    facts: &Facts,
    statics: &Facts,
    preds: &PredClasses,
    task: &mut GroundTask,
) -> HashMap<(u32, Vec<u32>), u32> {
    let mut fact_id: HashMap<(u32, Vec<u32>), u32> = HashMap::new();
    for (pred, list) in facts.by_pred.iter().enumerate() {
        if preds.is_static[pred] {
            continue;
        }
        for args in list {
            fact_id.insert((pred as u32, args.clone()), task.facts.len() as u32);
            task.facts.push(display_atom(ctx, pred, args));
            task.is_derived.push(preds.is_derived[pred]);
        }
    }
    for (pred, list) in statics.by_pred.iter().enumerate() {
        for args in list {
            task.static_facts.push(display_atom(ctx, pred, args));
        }
    }
    fact_id
}

fn ground_atom(a: &NAtom, b: &[u32]) -> (u32, Vec<u32>) {
    (a.pred, a.args.iter().map(|t| resolve(*t, b)).collect())
}

/// Turns fired rule instances into ground operators and axioms.
struct Instantiator<'x, 'a> {
    ctx: &'x Ctx<'a>,
    is_static: &'x [bool],
    statics: &'x Facts,
    fvalues: &'x HashMap<(String, Vec<u32>), f64>,
    fact_id: HashMap<(u32, Vec<u32>), u32>,
}

impl Instantiator<'_, '_> {
    /// Instantiates the fluent literals of `lits` under `b` into sorted `pos` and `neg`
    /// fact lists; false when they can never hold (a positive literal on an unreached fact,
    /// or a fact both required and forbidden).
    fn lits(&self, lits: &[NLit], b: &[u32], pos: &mut Vec<u32>, neg: &mut Vec<u32>) -> bool {
        for l in lits {
            if let NLit::Atom(sign, a) = l {
                if self.is_static[a.pred as usize] {
                    continue;
                }
                let key = ground_atom(a, b);
                match (self.fact_id.get(&key), sign) {
                    (Some(&f), true) => pos.push(f),
                    (None, true) => return false,
                    (Some(&f), false) => neg.push(f),
                    (None, false) => {}
                }
            }
        }
        pos.sort_unstable();
        pos.dedup();
        neg.sort_unstable();
        neg.dedup();
        !pos.iter().any(|f| neg.binary_search(f).is_ok())
    }

    /// Adds the operators and axioms of the fired rule instances to `task`; returns the head
    /// predicate of each axiom added.
    fn rules(
        &self,
        d: &ast::Domain,
        rules: &[Rule],
        fired: &[Fired],
        task: &mut GroundTask,
    ) -> Result<Vec<u32>, PlannerError> {
        let mut axiom_heads_pred: Vec<u32> = Vec::new();
        for (ri, binding) in fired {
            let r = &rules[*ri as usize];
            match &r.kind {
                RuleKind::Axiom { head } => {
                    if let Some(ax) = self.axiom(r, head, binding) {
                        task.axioms.push(ax);
                        axiom_heads_pred.push(head.pred);
                    }
                }
                RuleKind::Action { .. } => {
                    if let Some(op) = self.operator(d, r, binding)? {
                        task.ops.push(op);
                    }
                }
            }
        }
        Ok(axiom_heads_pred)
    }

    fn axiom(&self, r: &Rule, head: &NAtom, binding: &[u32]) -> Option<Axiom> {
        let mut ax = Axiom {
            body_pos: Vec::new(),
            body_neg: Vec::new(),
            head: 0,
        };
        if !self.lits(&r.lits, binding, &mut ax.body_pos, &mut ax.body_neg) {
            return None;
        }
        ax.head = *self.fact_id.get(&ground_atom(head, binding))?;
        Some(ax)
    }

    /// The ground operator of an action rule under `binding` (`None` when its precondition
    /// can never hold).
    fn operator(
        &self,
        d: &ast::Domain,
        r: &Rule,
        binding: &[u32],
    ) -> Result<Option<Operator>, PlannerError> {
        let RuleKind::Action {
            action,
            n_params,
            effects,
            cost,
        } = &r.kind
        else {
            return Ok(None);
        };
        let a = &d.actions[*action];
        let mut op = Operator {
            action: a.name.name.clone(),
            args: binding[..*n_params]
                .iter()
                .map(|&o| self.ctx.obj_names[o as usize].clone())
                .collect(),
            pre_pos: Vec::new(),
            pre_neg: Vec::new(),
            add: Vec::new(),
            del: Vec::new(),
            cond: Vec::new(),
            cost: 1.0,
        };
        if !self.lits(&r.lits, binding, &mut op.pre_pos, &mut op.pre_neg) {
            return Ok(None);
        }
        op.cost = self.cost(cost, binding, &op)?;
        if op.cost < 0.0 || !op.cost.is_finite() {
            return Err(PlannerError::Invalid(format!(
                "action {} has a negative or invalid cost {}",
                op.label(),
                op.cost
            )));
        }
        let mut b = binding.to_vec();
        for e in effects {
            self.effect(r, e, &mut b, &mut op);
        }
        op.add.sort_unstable();
        op.add.dedup();
        op.del.sort_unstable();
        op.del.dedup();
        Ok(Some(op))
    }

    /// The cost of `op` (the action's `increase` of `total-cost`).
    fn cost(&self, cost: &NCost, binding: &[u32], op: &Operator) -> Result<f64, PlannerError> {
        let f = match cost {
            NCost::Unit => return Ok(1.0),
            NCost::Const(c) => return Ok(*c),
            NCost::Fluent(f) => f,
        };
        let ctx = self.ctx;
        let name = ctx.pred_names[f.pred as usize]
            .trim_start_matches("#fn ")
            .to_string();
        let args: Vec<u32> = f.args.iter().map(|t| resolve(*t, binding)).collect();
        match self.fvalues.get(&(name.clone(), args.clone())) {
            Some(v) => Ok(*v),
            None => Err(PlannerError::Invalid(format!(
                "no value for ({name} {}) in :init (needed by the cost of {})",
                args.iter()
                    .map(|&o| ctx.obj_names[o as usize].as_str())
                    .collect::<Vec<_>>()
                    .join(" "),
                op.label()
            ))),
        }
    }

    /// Adds the ground instances of effect `e` to `op`: unconditional ones to its adds and
    /// deletes, the others to its conditional effects (conditions implied by the
    /// precondition dropped, contradicted ones skipped).
    fn effect(&self, r: &Rule, e: &NEffect, b: &mut [u32], op: &mut Operator) {
        let mut out: Vec<CondEffect> = Vec::new();
        for_each_binding(self.ctx, &r.var_types, &e.vars, b, &mut |b| {
            if !lits_hold_static(self.is_static, self.statics, &e.cond, b) {
                return;
            }
            let mut ce = CondEffect {
                cond_pos: Vec::new(),
                cond_neg: Vec::new(),
                fact: 0,
                add: e.add,
            };
            if !self.lits(&e.cond, b, &mut ce.cond_pos, &mut ce.cond_neg) {
                return;
            }
            let Some(&f) = self.fact_id.get(&ground_atom(&e.atom, b)) else {
                return;
            };
            ce.fact = f;
            out.push(ce);
        });
        for mut ce in out {
            // conditions already implied by the precondition are dropped
            ce.cond_pos.retain(|f| op.pre_pos.binary_search(f).is_err());
            ce.cond_neg.retain(|f| op.pre_neg.binary_search(f).is_err());
            if ce
                .cond_pos
                .iter()
                .any(|f| op.pre_neg.binary_search(f).is_ok())
                || ce
                    .cond_neg
                    .iter()
                    .any(|f| op.pre_pos.binary_search(f).is_ok())
            {
                continue;
            }
            if ce.cond_pos.is_empty() && ce.cond_neg.is_empty() {
                if ce.add {
                    op.add.push(ce.fact);
                } else {
                    op.del.push(ce.fact);
                }
            } else {
                op.cond.push(ce);
            }
        }
    }

    /// Sets the task's initial state and goal.
    fn init_and_goal(
        &self,
        init_facts: &[(u32, Vec<u32>)],
        direct_goal: Option<Vec<NLit>>,
        goal_pred: u32,
        task: &mut GroundTask,
    ) {
        for (pred, args) in init_facts {
            if let Some(&f) = self.fact_id.get(&(*pred, args.clone())) {
                task.init.push(f);
            }
        }
        task.init.sort_unstable();
        task.init.dedup();
        match direct_goal {
            Some(lits) => {
                if !lits_hold_static(self.is_static, self.statics, &lits, &[])
                    || !self.lits(&lits, &[], &mut task.goal_pos, &mut task.goal_neg)
                {
                    task.goal_impossible = true;
                }
            }
            None => match self.fact_id.get(&(goal_pred, Vec::new())) {
                Some(&f) => task.goal_pos.push(f),
                None => task.goal_impossible = true,
            },
        }
    }
}

// ---------------------------------------------------------------- phase 6: strata

/// Sorts the task's axioms by the stratum of their head predicate (`axiom_heads[i]` is the
/// head predicate of axiom `i`) and records the strata; an error when the derived
/// predicates are not stratified.
fn stratify(
    rules: &[Rule],
    is_derived: &[bool],
    axiom_heads: &[u32],
    task: &mut GroundTask,
) -> Result<(), PlannerError> {
    let level = pred_levels(rules, is_derived)?;
    let mut order: Vec<usize> = (0..task.axioms.len()).collect();
    order.sort_by_key(|&i| level[axiom_heads[i] as usize]);
    let axioms: Vec<Axiom> = order.iter().map(|&i| task.axioms[i].clone()).collect();
    let mut strata = vec![0];
    for i in 1..order.len() {
        if level[axiom_heads[order[i]] as usize] != level[axiom_heads[order[i - 1]] as usize] {
            strata.push(i);
        }
    }
    strata.push(axioms.len());
    task.axioms = axioms;
    task.strata = strata;
    Ok(())
}

/// The stratum of each predicate: a derived predicate is above those its axioms use, and
/// strictly above those they use negatively.
fn pred_levels(rules: &[Rule], is_derived: &[bool]) -> Result<Vec<usize>, PlannerError> {
    let npreds = is_derived.len();
    let mut level = vec![0usize; npreds];
    let mut changed = true;
    let mut rounds = 0;
    while changed {
        changed = false;
        rounds += 1;
        if rounds > npreds + 2 {
            return Err(PlannerError::Invalid(
                "derived predicates are not stratified (a negative cycle)".into(),
            ));
        }
        for r in rules {
            let RuleKind::Axiom { head } = &r.kind else {
                continue;
            };
            for l in &r.lits {
                if let NLit::Atom(sign, a) = l {
                    if !is_derived[a.pred as usize] {
                        continue;
                    }
                    let need = level[a.pred as usize] + usize::from(!*sign);
                    if level[head.pred as usize] < need {
                        level[head.pred as usize] = need;
                        changed = true;
                    }
                }
            }
        }
    }
    Ok(level)
}
