//! `shelfbot run --resume`: what an interrupted run had done, rebuilt from its journal
//! ([`super::journal`]), and how the resumed part joins it in one report.
//!
//! The store's state is the last [`Checkpoint`]: the knowledge base's facts and goal and the
//! skills' state (items, gripper, base, arm) after the last finished action. Actions that
//! started after it are uncertain: the resumed run stops the robot, reads its gripper and base
//! and scans the rows those actions name before it plans ([`crate::skills::store::StoreSkills::reobserve`]).

use super::journal::{self, BadLine, Checkpoint, Entry, Journal};
use crate::kb::{Fact, KbError, KnowledgeBase};
use crate::report::Resumed;
use crate::scenario::Scenario;
use crate::skills::exec::{ActionRecord, FailureRecord, ReplanRecord};

/// Why a journal cannot be resumed.
#[derive(Debug, thiserror::Error)]
pub enum ResumeError {
    /// The journal could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Its first usable line is not the start of a run.
    #[error("{path}: not a run journal (no start line){}", bad.as_ref().map(|b| format!("; {b}")).unwrap_or_default())]
    NoStart {
        /// The file.
        path: String,
        /// The first bad line, if that is why.
        bad: Option<BadLine>,
    },
    /// It belongs to another scenario, another version of it, or another journal format.
    #[error("{path}: refused: {why}")]
    Mismatch {
        /// The file.
        path: String,
        /// What differs.
        why: String,
    },
    /// The run it records finished successfully.
    #[error("{path}: the run finished successfully; there is nothing to resume")]
    Finished {
        /// The file.
        path: String,
    },
}

/// An interrupted run as its journal records it.
#[derive(Debug, Clone, Default)]
pub struct ResumePoint {
    /// The last state reached (`None`: execution had not begun).
    pub checkpoint: Option<Checkpoint>,
    /// Every action ended, over every earlier part.
    pub executed: Vec<ActionRecord>,
    /// Every failure.
    pub failures: Vec<FailureRecord>,
    /// Every replan.
    pub replans: Vec<ReplanRecord>,
    /// The first plan of the run and its cost.
    pub plan: Option<(Vec<String>, f64)>,
    /// Arguments of the actions that started after the checkpoint.
    pub uncertain: Vec<(String, Vec<String>)>,
    /// What earlier parts' re-observations learnt.
    pub learnt: Vec<String>,
    /// What the knowledge base learnt in earlier parts ([`Entry::Learnt`]), in order.
    pub observations: Vec<String>,
    /// What this part reports.
    pub info: Resumed,
    /// Bytes of the journal to keep.
    pub good_len: u64,
    /// The robot the last part ran on (`mock`, `rtde://HOST:PORT`).
    pub driver: String,
}

impl ResumePoint {
    /// Reads the journal at `path` and checks it belongs to `scenario` (same name and
    /// [`journal::digest`], same format).
    pub fn load(path: &std::path::Path, scenario: &Scenario) -> Result<Self, ResumeError> {
        let j = journal::read(path).map_err(|source| ResumeError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_journal(&j, scenario, &path.display().to_string())
    }

    /// [`ResumePoint::load`] on a journal already read (`path` for messages).
    ///
    /// ```
    /// use shelfbot::pipeline::{journal, ResumePoint};
    /// use shelfbot::scenario::Scenario;
    /// let s = Scenario::load("scenarios/misplaced_item.yaml").unwrap();
    /// let start = journal::Entry::Start {
    ///     format: journal::FORMAT,
    ///     shelfbot: "0.1.0".into(),
    ///     scenario: s.spec.name.clone(),
    ///     digest: journal::digest(&s),
    ///     driver: "mock".into(),
    ///     resumed: false,
    /// };
    /// let text = serde_json::to_string(&start).unwrap() + "\n";
    /// let j = journal::parse(text.as_bytes());
    /// // killed before execution began: nothing done, nothing uncertain
    /// let r = ResumePoint::from_journal(&j, &s, "journal.jsonl").unwrap();
    /// assert!(r.checkpoint.is_none() && r.executed.is_empty() && r.uncertain.is_empty());
    /// assert_eq!(r.info.times, 1);
    /// // another scenario's journal is refused
    /// let other = Scenario::load("scenarios/two_misplaced.yaml").unwrap();
    /// let e = ResumePoint::from_journal(&j, &other, "journal.jsonl").unwrap_err();
    /// assert!(e.to_string().contains("refused"), "{e}");
    /// ```
    pub fn from_journal(j: &Journal, scenario: &Scenario, path: &str) -> Result<Self, ResumeError> {
        check_start(j, scenario, path)?;
        let mut r = ResumePoint {
            good_len: j.good_len,
            ..Default::default()
        };
        let mut checkpoint_line = 0;
        for (line, e) in &j.entries {
            match e {
                Entry::Start {
                    resumed, driver, ..
                } => {
                    if *resumed {
                        r.info.times += 1;
                    }
                    r.info.previous_interruption = None;
                    r.driver = driver.clone();
                }
                Entry::Plan { steps, cost } if r.plan.is_none() => {
                    r.plan = Some((steps.clone(), *cost));
                }
                Entry::ActionEnd { record } => r.executed.push(record.clone()),
                Entry::Failure { record } => r.failures.push(record.clone()),
                Entry::Replan { record } => r.replans.push(record.clone()),
                Entry::Checkpoint(c) => {
                    r.checkpoint = Some((**c).clone());
                    checkpoint_line = *line;
                }
                Entry::Resumed { learnt, .. } => r.learnt.extend(learnt.iter().cloned()),
                Entry::Learnt { changes } => r.observations.extend(changes.iter().cloned()),
                Entry::Interrupted { signal } => {
                    r.info.previous_interruption = Some(signal.clone())
                }
                Entry::Finished { success: true, .. } => {
                    return Err(ResumeError::Finished {
                        path: path.to_string(),
                    })
                }
                _ => {}
            }
        }
        // started after the last state: uncertain
        r.uncertain = j
            .entries
            .iter()
            .filter(|(line, _)| *line > checkpoint_line)
            .filter_map(|(_, e)| match e {
                Entry::ActionStart { action, args, .. } => Some((action.clone(), args.clone())),
                _ => None,
            })
            .collect();
        r.info.times += 1;
        r.info.after_actions = r.executed.len();
        r.info.uncertain = r.uncertain.iter().map(|(a, _)| a.clone()).collect();
        r.info.journal_lines = j.entries.len();
        r.info.journal_problem = j.bad.clone();
        Ok(r)
    }

    /// Puts the checkpoint's facts and goal into `kb` (built for the scenario by
    /// [`super::knowledge::store_kb`]).
    pub fn restore_kb(&self, kb: &mut KnowledgeBase) -> Result<(), KbError> {
        let Some(c) = &self.checkpoint else {
            return Ok(());
        };
        let fact = |(p, a): &(String, Vec<String>)| Fact::new(p, a.iter().map(String::as_str));
        kb.replace_facts(c.facts.iter().map(fact))?;
        kb.clear_goal();
        for g in &c.goal {
            kb.add_goal(fact(g), true)?;
        }
        Ok(())
    }

    /// The first plan number of this part (after every earlier part's plans).
    pub fn plan_offset(&self) -> usize {
        let last = self
            .executed
            .iter()
            .map(|a| a.plan)
            .chain(self.replans.iter().map(|r| r.plan))
            .max();
        last.map_or(0, |p| p + 1)
    }

    /// Renumbers a record of this part to follow the earlier parts.
    pub fn shift_action(&self, a: &mut ActionRecord) {
        a.plan += self.plan_offset();
    }

    /// Renumbers a failure of this part.
    pub fn shift_failure(&self, f: &mut FailureRecord) {
        f.plan += self.plan_offset();
    }

    /// Renumbers a replan of this part.
    pub fn shift_replan(&self, r: &mut ReplanRecord) {
        r.plan += self.plan_offset();
        r.after_failure += self.failures.len();
    }
}

/// The journal's first line must start a run of this scenario, in this journal format.
fn check_start(j: &Journal, scenario: &Scenario, path: &str) -> Result<(), ResumeError> {
    let mismatch = |why: String| ResumeError::Mismatch {
        path: path.to_string(),
        why,
    };
    let Some((
        _,
        Entry::Start {
            format,
            scenario: name,
            digest,
            ..
        },
    )) = j.entries.first()
    else {
        return Err(ResumeError::NoStart {
            path: path.to_string(),
            bad: j.bad.clone(),
        });
    };
    if *format != journal::FORMAT {
        return Err(mismatch(format!(
            "journal format {format}, this shelfbot writes format {}",
            journal::FORMAT
        )));
    }
    if *name != scenario.spec.name {
        return Err(mismatch(format!(
            "the journal is of scenario `{name}`, not `{}`",
            scenario.spec.name
        )));
    }
    let want = journal::digest(scenario);
    if *digest != want {
        return Err(mismatch(format!(
            "the journal is of another version of scenario `{name}` (digest {digest}, the \
             file now has {want})"
        )));
    }
    Ok(())
}

impl ResumePoint {
    /// The report of the whole run: the earlier parts' actions, failures and replans before
    /// this part's `report`, the run's first plan, and where it resumed.
    pub fn merge(&self, mut report: super::Report) -> super::Report {
        let mut executed = self.executed.clone();
        executed.append(&mut report.executed);
        report.executed = executed;
        let mut failures = self.failures.clone();
        failures.append(&mut report.failures);
        report.failures = failures;
        let mut replans = self.replans.clone();
        replans.append(&mut report.replans);
        report.replans = replans;
        let mut observations = self.observations.clone();
        observations.append(&mut report.observations);
        report.observations = observations;
        if let Some((steps, cost)) = &self.plan {
            report.plan = steps.clone();
            report.plan_cost = *cost;
        }
        let this = report.resumed.take().unwrap_or_default();
        let mut learnt = self.learnt.clone();
        learnt.extend(this.learnt);
        report.resumed = Some(Resumed {
            learnt,
            plan: this.plan,
            ..self.info.clone()
        });
        if let Some(why) = &report.interrupted {
            report.reason = Some(interrupted_reason(why, &report.executed));
        }
        report
    }
}

/// `interrupted by SIGINT after N finished actions` (the stopped one not counted).
pub fn interrupted_reason(why: &str, executed: &[ActionRecord]) -> String {
    let done = executed
        .iter()
        .filter(|a| a.status != "interrupted")
        .count();
    format!("interrupted by {why} after {done} finished actions")
}
