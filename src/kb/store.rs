//! The knowledge base store: objects, facts, numeric fluents and a goal, each checked
//! against the domain when inserted.
//!
//! May depend on: `planner::ast` (the domain and the problem it emits) and the planner's
//! printer (`planner::print_problem`).
// Errors are rare and carry their full context (names, types, positions) for the user.
#![allow(clippy::result_large_err)]

use crate::planner::ast::{
    Atom, Condition, Domain, Ident, InitEntry, Metric, NumExpr, PredicateDecl, Problem, Term, Typed,
};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use thiserror::Error;

/// A ground fact: a predicate and its object arguments.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
pub struct Fact {
    /// Predicate name (lower case).
    pub predicate: String,
    /// Object names (lower case).
    pub args: Vec<String>,
}

impl Fact {
    /// A fact from a predicate and arguments (names are lower-cased).
    ///
    /// ```
    /// let f = shelfbot::kb::Fact::new("item-at", ["M1", "row-a"]);
    /// assert_eq!(f.to_string(), "(item-at m1 row-a)");
    /// ```
    pub fn new<S: AsRef<str>>(predicate: &str, args: impl IntoIterator<Item = S>) -> Self {
        Fact {
            predicate: predicate.to_ascii_lowercase(),
            args: args
                .into_iter()
                .map(|a| a.as_ref().to_ascii_lowercase())
                .collect(),
        }
    }
}

impl std::fmt::Display for Fact {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "({}", self.predicate)?;
        for a in &self.args {
            write!(f, " {a}")?;
        }
        write!(f, ")")
    }
}

/// Why the knowledge base refused an insert.
#[derive(Debug, Error, PartialEq)]
pub enum KbError {
    /// The type is not declared in the domain.
    #[error("unknown type `{ty}` for object `{object}`")]
    UnknownType {
        /// The object.
        object: String,
        /// The type.
        ty: String,
    },
    /// An object was declared twice with different types.
    #[error("object `{object}` is already declared with type `{existing}`, not `{ty}`")]
    Redeclared {
        /// The object.
        object: String,
        /// Its type.
        existing: String,
        /// The new type.
        ty: String,
    },
    /// The predicate (or function) is not declared in the domain.
    #[error("unknown predicate `{predicate}` in {fact}")]
    UnknownPredicate {
        /// The predicate.
        predicate: String,
        /// The fact.
        fact: String,
    },
    /// Wrong number of arguments.
    #[error("{fact}: `{predicate}` takes {expected} arguments, got {found}")]
    Arity {
        /// The predicate.
        predicate: String,
        /// The fact.
        fact: String,
        /// Declared arity.
        expected: usize,
        /// Given arity.
        found: usize,
    },
    /// An argument names no known object.
    #[error("{fact}: unknown object `{object}`")]
    UnknownObject {
        /// The object.
        object: String,
        /// The fact.
        fact: String,
    },
    /// An argument has the wrong type.
    #[error("{fact}: argument {position} `{object}` has type `{found}`, but `{predicate}` expects `{expected}`")]
    WrongType {
        /// The predicate.
        predicate: String,
        /// The fact.
        fact: String,
        /// 1-based argument position.
        position: usize,
        /// The object.
        object: String,
        /// The object's type.
        found: String,
        /// The parameter's type.
        expected: String,
    },
}

/// The typed knowledge base.
///
/// ```
/// use shelfbot::kb::{Fact, KnowledgeBase};
/// let src = "(define (domain d) (:requirements :typing) (:types item location)
///            (:predicates (at ?i - item ?l - location)))";
/// let domain = shelfbot::planner::parse_domain(src, "d.pddl").unwrap();
/// let mut kb = KnowledgeBase::new(&domain);
/// kb.add_object("m1", "item").unwrap();
/// kb.add_object("row1", "location").unwrap();
/// kb.add_fact(Fact::new("at", ["m1", "row1"])).unwrap();
/// // the wrong type is refused with a message naming it
/// let e = kb.add_fact(Fact::new("at", ["row1", "m1"])).unwrap_err();
/// assert!(e.to_string().contains("expects `item`"));
/// ```
#[derive(Debug, Clone)]
pub struct KnowledgeBase {
    domain_name: String,
    /// type -> parent types.
    parents: BTreeMap<String, Vec<String>>,
    predicates: BTreeMap<String, PredicateDecl>,
    functions: BTreeMap<String, PredicateDecl>,
    constants: BTreeMap<String, String>,
    objects: BTreeMap<String, String>,
    facts: BTreeSet<Fact>,
    fluents: BTreeMap<Fact, f64>,
    goal: Vec<Fact>,
    negative_goal: Vec<Fact>,
}

impl KnowledgeBase {
    /// An empty knowledge base for `domain` (its constants are known objects).
    pub fn new(domain: &Domain) -> Self {
        let mut parents: BTreeMap<String, Vec<String>> = BTreeMap::new();
        parents.insert("object".into(), vec![]);
        for t in &domain.types {
            let entry = parents.entry(t.name.name.clone()).or_default();
            for p in t.ty.names() {
                if p != t.name.name {
                    entry.push(p.to_string());
                }
            }
            for p in t.ty.names() {
                parents.entry(p.to_string()).or_default();
            }
        }
        let constants = domain
            .constants
            .iter()
            .map(|c| (c.name.name.clone(), first_type(c)))
            .collect();
        KnowledgeBase {
            domain_name: domain.name.clone(),
            parents,
            predicates: domain
                .predicates
                .iter()
                .map(|p| (p.name.name.clone(), p.clone()))
                .collect(),
            functions: domain
                .functions
                .iter()
                .map(|p| (p.name.name.clone(), p.clone()))
                .collect(),
            constants,
            objects: BTreeMap::new(),
            facts: BTreeSet::new(),
            fluents: BTreeMap::new(),
            goal: vec![],
            negative_goal: vec![],
        }
    }

    /// Whether type `ty` is `ancestor` or one of its subtypes.
    pub fn is_subtype(&self, ty: &str, ancestor: &str) -> bool {
        let mut stack = vec![ty.to_string()];
        let mut seen = BTreeSet::new();
        while let Some(t) = stack.pop() {
            if t == ancestor || ancestor == "object" {
                return true;
            }
            if seen.insert(t.clone())
                && let Some(ps) = self.parents.get(&t)
            {
                stack.extend(ps.iter().cloned());
            }
        }
        false
    }

    /// Declares an object of a declared type (idempotent for the same type).
    pub fn add_object(&mut self, name: &str, ty: &str) -> Result<(), KbError> {
        let (name, ty) = (name.to_ascii_lowercase(), ty.to_ascii_lowercase());
        if !self.parents.contains_key(&ty) {
            return Err(KbError::UnknownType { object: name, ty });
        }
        if let Some(existing) = self.objects.get(&name).or(self.constants.get(&name)) {
            if *existing != ty {
                return Err(KbError::Redeclared {
                    object: name,
                    existing: existing.clone(),
                    ty,
                });
            }
            return Ok(());
        }
        self.objects.insert(name, ty);
        Ok(())
    }

    /// The type of an object or constant.
    pub fn type_of(&self, object: &str) -> Option<&str> {
        self.objects
            .get(object)
            .or(self.constants.get(object))
            .map(String::as_str)
    }

    fn check(&self, fact: &Fact, decls: &BTreeMap<String, PredicateDecl>) -> Result<(), KbError> {
        let text = fact.to_string();
        let decl = decls
            .get(&fact.predicate)
            .ok_or_else(|| KbError::UnknownPredicate {
                predicate: fact.predicate.clone(),
                fact: text.clone(),
            })?;
        if decl.params.len() != fact.args.len() {
            return Err(KbError::Arity {
                predicate: fact.predicate.clone(),
                fact: text,
                expected: decl.params.len(),
                found: fact.args.len(),
            });
        }
        for (k, (arg, param)) in fact.args.iter().zip(&decl.params).enumerate() {
            let ty = self.type_of(arg).ok_or_else(|| KbError::UnknownObject {
                object: arg.clone(),
                fact: text.clone(),
            })?;
            let allowed = param.ty.names();
            if !allowed.iter().any(|a| self.is_subtype(ty, a)) {
                return Err(KbError::WrongType {
                    predicate: fact.predicate.clone(),
                    fact: text,
                    position: k + 1,
                    object: arg.clone(),
                    found: ty.to_string(),
                    expected: allowed.join(" or "),
                });
            }
        }
        Ok(())
    }

    /// Checks a fact against the domain without inserting it.
    pub fn check_fact(&self, fact: &Fact) -> Result<(), KbError> {
        self.check(fact, &self.predicates)
    }

    /// Inserts a fact after checking predicate, arity and argument types.
    pub fn add_fact(&mut self, fact: Fact) -> Result<(), KbError> {
        self.check_fact(&fact)?;
        self.facts.insert(fact);
        Ok(())
    }

    /// Removes a fact; returns whether it was there.
    pub fn remove_fact(&mut self, fact: &Fact) -> bool {
        self.facts.remove(fact)
    }

    /// Whether a fact holds.
    pub fn holds(&self, fact: &Fact) -> bool {
        self.facts.contains(fact)
    }

    /// All facts, sorted.
    pub fn facts(&self) -> impl Iterator<Item = &Fact> {
        self.facts.iter()
    }

    /// Facts of one predicate.
    pub fn facts_of<'a>(&'a self, predicate: &'a str) -> impl Iterator<Item = &'a Fact> + 'a {
        self.facts.iter().filter(move |f| f.predicate == predicate)
    }

    /// Replaces every fact with the given set (each checked; on error nothing changes).
    pub fn replace_facts(&mut self, facts: impl IntoIterator<Item = Fact>) -> Result<(), KbError> {
        let mut new = BTreeSet::new();
        for f in facts {
            self.check_fact(&f)?;
            new.insert(f);
        }
        self.facts = new;
        Ok(())
    }

    /// Replaces the facts among the objects that `keep` accepts (the facts of a
    /// [`to_problem_over`](Self::to_problem_over) task, after a step of its plan) with
    /// `facts`; facts that name any other object stay as they are. Each new fact is checked;
    /// on error nothing changes.
    pub fn replace_facts_over(
        &mut self,
        keep: &dyn Fn(&str) -> bool,
        facts: impl IntoIterator<Item = Fact>,
    ) -> Result<(), KbError> {
        let goal_objects: BTreeSet<String> = self
            .goal
            .iter()
            .chain(&self.negative_goal)
            .flat_map(|f| f.args.iter().cloned())
            .collect();
        let kept = |o: &str| keep(o) || goal_objects.contains(o) || self.constants.contains_key(o);
        let mut new: BTreeSet<Fact> = self
            .facts
            .iter()
            .filter(|f| !f.args.iter().all(|a| kept(a)))
            .cloned()
            .collect();
        for f in facts {
            self.check_fact(&f)?;
            new.insert(f);
        }
        self.facts = new;
        Ok(())
    }

    /// Sets a numeric fluent such as `(distance a b) = 3.5` (checked like a fact).
    pub fn set_fluent(&mut self, fluent: Fact, value: f64) -> Result<(), KbError> {
        self.check(&fluent, &self.functions)?;
        self.fluents.insert(fluent, value);
        Ok(())
    }

    /// Adds a goal fact (checked like a fact); `positive = false` asks for its absence.
    pub fn add_goal(&mut self, fact: Fact, positive: bool) -> Result<(), KbError> {
        self.check_fact(&fact)?;
        if positive {
            self.goal.push(fact);
        } else {
            self.negative_goal.push(fact);
        }
        Ok(())
    }

    /// Drops the goal.
    pub fn clear_goal(&mut self) {
        self.goal.clear();
        self.negative_goal.clear();
    }

    /// The positive goal facts.
    pub fn goal(&self) -> &[Fact] {
        &self.goal
    }

    /// The objects with their types.
    pub fn objects(&self) -> impl Iterator<Item = (&str, &str)> {
        self.objects.iter().map(|(o, t)| (o.as_str(), t.as_str()))
    }

    /// The PDDL problem for the current state and goal.
    pub fn to_problem(&self, name: &str) -> Problem {
        self.to_problem_over(name, &|_| true)
    }

    /// The PDDL problem over the objects that `keep` accepts, with every fact, fluent and goal
    /// among them: the task a planner needs when most objects are only context (a store's
    /// items that no goal names). Objects named by a goal are always kept. A plan for it is a
    /// plan for [`to_problem`](Self::to_problem) as long as the domain quantifies over no
    /// object (no `forall` / `exists`), which the caller checks.
    ///
    /// ```
    /// use shelfbot::kb::{Fact, KnowledgeBase};
    /// let src = "(define (domain d) (:requirements :typing) (:types item location)
    ///            (:predicates (at ?i - item ?l - location)))";
    /// let domain = shelfbot::planner::parse_domain(src, "d.pddl").unwrap();
    /// let mut kb = KnowledgeBase::new(&domain);
    /// for (o, t) in [("m1", "item"), ("m2", "item"), ("a", "location"), ("b", "location")] {
    ///     kb.add_object(o, t).unwrap();
    /// }
    /// kb.add_fact(Fact::new("at", ["m1", "a"])).unwrap();
    /// kb.add_fact(Fact::new("at", ["m2", "a"])).unwrap();
    /// kb.add_goal(Fact::new("at", ["m1", "b"]), true).unwrap();
    /// let p = kb.to_problem_over("p", &|o| o != "m2");
    /// assert_eq!(p.objects.len(), 3);
    /// assert_eq!(p.init.len(), 1); // (at m1 a)
    /// ```
    pub fn to_problem_over(&self, name: &str, keep: &dyn Fn(&str) -> bool) -> Problem {
        let goal_objects: BTreeSet<&str> = self
            .goal
            .iter()
            .chain(&self.negative_goal)
            .flat_map(|f| f.args.iter().map(String::as_str))
            .collect();
        let kept = |o: &str| keep(o) || goal_objects.contains(o) || self.constants.contains_key(o);
        let within = |f: &Fact| f.args.iter().all(|a| kept(a));
        let atom = |f: &Fact| Atom {
            predicate: Ident::new(&f.predicate),
            args: f.args.iter().map(|a| Term::Const(Ident::new(a))).collect(),
            span: Default::default(),
        };
        let mut init: Vec<InitEntry> = self
            .facts
            .iter()
            .filter(|f| within(f))
            .map(|f| InitEntry::Atom(atom(f)))
            .collect();
        let has_cost = self.functions.contains_key("total-cost");
        if has_cost {
            init.push(InitEntry::Assign(
                atom(&Fact::new::<&str>("total-cost", [])),
                0.0,
            ));
        }
        init.extend(
            self.fluents
                .iter()
                .filter(|(f, _)| within(f))
                .map(|(f, v)| InitEntry::Assign(atom(f), *v)),
        );
        let mut goal: Vec<Condition> = self.goal.iter().map(|f| Condition::Atom(atom(f))).collect();
        goal.extend(
            self.negative_goal
                .iter()
                .map(|f| Condition::Not(Box::new(Condition::Atom(atom(f))))),
        );
        Problem {
            name: name.to_string(),
            domain: self.domain_name.clone(),
            requirements: vec![],
            objects: self
                .objects
                .iter()
                .filter(|(o, _)| kept(o))
                .map(|(o, t)| Typed {
                    name: Ident::new(o),
                    ty: crate::planner::ast::TypeRef::Named(Ident::new(t)),
                })
                .collect(),
            init,
            goal: Some(Condition::And(goal)),
            metric: has_cost.then(|| {
                Metric::Minimize(NumExpr::Fluent(atom(&Fact::new::<&str>("total-cost", []))))
            }),
        }
    }

    /// The PDDL text of [`KnowledgeBase::to_problem`].
    pub fn emit_problem(&self, name: &str) -> String {
        crate::planner::print_problem(&self.to_problem(name))
    }
}

fn first_type(t: &Typed) -> String {
    t.ty.names()
        .first()
        .map_or_else(|| "object".to_string(), |s| s.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOMAIN: &str = "(define (domain t) (:requirements :typing)
      (:types location robot item - object shelf-row - location)
      (:constants home - location)
      (:predicates (at ?i - item ?l - location) (robot-at ?r - robot ?l - location)
                   (either-p ?x - (either item robot))))";

    fn kb() -> KnowledgeBase {
        let d = crate::planner::parse_domain(DOMAIN, "t.pddl").unwrap();
        let mut kb = KnowledgeBase::new(&d);
        kb.add_object("m1", "item").unwrap();
        kb.add_object("r1", "shelf-row").unwrap();
        kb.add_object("bot", "robot").unwrap();
        kb
    }

    #[test]
    fn a_problem_over_some_objects_keeps_their_facts_and_the_goals() {
        let mut kb = kb();
        kb.add_object("m2", "item").unwrap();
        kb.add_object("r2", "shelf-row").unwrap();
        kb.add_fact(Fact::new("at", ["m1", "r1"])).unwrap();
        kb.add_fact(Fact::new("at", ["m2", "r2"])).unwrap();
        kb.add_fact(Fact::new("robot-at", ["bot", "home"])).unwrap();
        kb.add_goal(Fact::new("at", ["m1", "r2"]), true).unwrap();
        // keep the robot only: the goal's objects and the constants come along
        let p = kb.to_problem_over("p", &|o| o == "bot");
        let names: Vec<&str> = p.objects.iter().map(|o| o.name.name.as_str()).collect();
        assert_eq!(names, ["bot", "m1", "r2"]);
        let init = crate::planner::print_problem(&p);
        assert!(init.contains("(robot-at bot home)"), "{init}");
        assert!(!init.contains("(at m1 r1)"), "r1 is left out: {init}");
        assert!(!init.contains("m2"), "{init}");
        // after a step of that task, its facts are replaced and the others stay
        kb.replace_facts_over(
            &|o| o == "bot",
            [
                Fact::new("robot-at", ["bot", "r2"]),
                Fact::new("at", ["m1", "r2"]),
            ],
        )
        .unwrap();
        assert!(kb.holds(&Fact::new("robot-at", ["bot", "r2"])));
        assert!(!kb.holds(&Fact::new("robot-at", ["bot", "home"])));
        assert!(
            kb.holds(&Fact::new("at", ["m2", "r2"])),
            "m2 was not in the task"
        );
        assert!(
            kb.holds(&Fact::new("at", ["m1", "r1"])),
            "r1 was not in the task"
        );
        assert!(kb.holds(&Fact::new("at", ["m1", "r2"])));
        // a bad fact changes nothing
        let before: Vec<Fact> = kb.facts().cloned().collect();
        assert!(kb
            .replace_facts_over(&|_| true, [Fact::new("at", ["r1", "m1"])])
            .is_err());
        assert_eq!(kb.facts().cloned().collect::<Vec<_>>(), before);
    }

    #[test]
    fn subtypes_and_constants_are_accepted() {
        let mut kb = kb();
        kb.add_fact(Fact::new("at", ["m1", "r1"])).unwrap();
        kb.add_fact(Fact::new("at", ["m1", "home"])).unwrap();
        kb.add_fact(Fact::new("either-p", ["bot"])).unwrap();
        kb.add_fact(Fact::new("either-p", ["m1"])).unwrap();
        assert!(kb.holds(&Fact::new("at", ["m1", "r1"])));
    }

    #[test]
    fn wrong_type_names_the_type() {
        let mut kb = kb();
        let e = kb
            .add_fact(Fact::new("robot-at", ["m1", "r1"]))
            .unwrap_err();
        assert_eq!(
            e,
            KbError::WrongType {
                predicate: "robot-at".into(),
                fact: "(robot-at m1 r1)".into(),
                position: 1,
                object: "m1".into(),
                found: "item".into(),
                expected: "robot".into(),
            }
        );
        assert!(e.to_string().contains("has type `item`"), "{e}");
        let e = kb.add_fact(Fact::new("either-p", ["r1"])).unwrap_err();
        assert!(e.to_string().contains("expects `item or robot`"), "{e}");
        assert!(!kb.holds(&Fact::new("robot-at", ["m1", "r1"])));
    }

    #[test]
    fn unknown_predicate_arity_object_and_type() {
        let mut kb = kb();
        assert!(matches!(
            kb.add_fact(Fact::new("on", ["m1", "r1"])),
            Err(KbError::UnknownPredicate { .. })
        ));
        assert!(matches!(
            kb.add_fact(Fact::new("at", ["m1"])),
            Err(KbError::Arity {
                expected: 2,
                found: 1,
                ..
            })
        ));
        assert!(matches!(
            kb.add_fact(Fact::new("at", ["m9", "r1"])),
            Err(KbError::UnknownObject { .. })
        ));
        assert!(matches!(
            kb.add_object("x", "banana"),
            Err(KbError::UnknownType { .. })
        ));
        assert!(matches!(
            kb.add_object("m1", "robot"),
            Err(KbError::Redeclared { .. })
        ));
    }

    #[test]
    fn problem_round_trips_through_the_parser() {
        let mut kb = kb();
        kb.add_fact(Fact::new("at", ["m1", "r1"])).unwrap();
        kb.add_goal(Fact::new("at", ["m1", "home"]), true).unwrap();
        let text = kb.emit_problem("p");
        let p = crate::planner::parse_problem(&text, "p.pddl").unwrap();
        assert_eq!(p, kb.to_problem("p"));
        assert!(text.contains("(at m1 r1)"), "{text}");
    }
}
