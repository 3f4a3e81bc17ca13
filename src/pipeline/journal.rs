//! The run journal, `DIR/journal.jsonl`: one JSON object per line, one line per event of a run
//! (its start, perception's anomalies, the corrections, each plan, each action's start and end,
//! every state the knowledge base and the skills reached, failures, replans, an interruption,
//! the end), each written and flushed to disk (`fsync`) before the run goes on, so that a
//! killed process or a power cut leaves every event up to the last on disk.
//! `shelfbot run --resume` reads it back ([`read`], [`parse`]) and carries on from the last
//! [`Checkpoint`] (see [`super::resume`]).
//!
//! The reader never panics: a torn last line (the write the kill interrupted) or a corrupt line
//! is reported with its line number ([`BadLine`]), and the complete lines before it are used.

use super::Event;
pub use crate::report::BadLine;
use crate::scenario::Scenario;
use crate::skills::exec::{ActionRecord, FailureRecord, GroundFact, ReplanRecord};
use crate::skills::store::StoreSnapshot;
use serde::{Deserialize, Serialize};
use std::cell::{Cell, RefCell};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The journal's file name inside the output folder.
pub const FILE_NAME: &str = "journal.jsonl";
/// The version of the line format; a journal of another format is refused.
pub const FORMAT: u32 = 1;

/// One line of the journal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "kebab-case")]
pub enum Entry {
    /// A run (or a resumed part of one) began.
    Start {
        /// [`FORMAT`].
        format: u32,
        /// The shelfbot version that wrote it.
        shelfbot: String,
        /// The scenario's name.
        scenario: String,
        /// [`digest`] of the scenario: another version of the file has another digest.
        digest: String,
        /// The robot (`mock`, `rtde://HOST:PORT`).
        driver: String,
        /// Whether this part resumes an earlier one.
        resumed: bool,
    },
    /// Perception's anomalies (as in `report.json`).
    Perception {
        /// The flagged items.
        anomalies: serde_json::Value,
    },
    /// A correction the knowledge base decided (a goal).
    Goal {
        /// The correction (as in `report.json`).
        correction: serde_json::Value,
    },
    /// The planner's plan.
    Plan {
        /// One action per entry.
        steps: Vec<String>,
        /// Its cost.
        cost: f64,
    },
    /// An action is about to run.
    ActionStart {
        /// Which plan.
        plan: usize,
        /// `(name arg ...)`.
        action: String,
        /// The action's arguments.
        args: Vec<String>,
    },
    /// An action ended (success, failure or interrupted).
    ActionEnd {
        /// The executor's record.
        record: ActionRecord,
    },
    /// A failure was diagnosed.
    Failure {
        /// The executor's record.
        record: FailureRecord,
    },
    /// The executor planned again.
    Replan {
        /// The executor's record.
        record: ReplanRecord,
    },
    /// What the knowledge base learnt from what the robot saw (a row scan, the gripper, a
    /// failure's diagnosis).
    Learnt {
        /// `-(fact)` / `+(fact)`.
        changes: Vec<String>,
    },
    /// The state the run reached: written after every change of the knowledge base.
    Checkpoint(Box<Checkpoint>),
    /// A resumed part planned from the rebuilt state.
    Resumed {
        /// Actions finished before it.
        after_actions: usize,
        /// Actions that had started but not finished, re-observed.
        uncertain: Vec<String>,
        /// What the re-observation taught the knowledge base.
        learnt: Vec<String>,
        /// The plan from there.
        steps: Vec<String>,
    },
    /// The run was stopped by a signal.
    Interrupted {
        /// `SIGINT` or `SIGTERM`.
        signal: String,
    },
    /// The run ended.
    Finished {
        /// Whether every `expect:` entry held.
        success: bool,
        /// Why not.
        reason: Option<String>,
    },
}

/// The state of a run at one instant: the knowledge base and the skills.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// Actions ended so far over the whole run (every [`Entry::ActionEnd`] before it).
    pub actions: usize,
    /// The knowledge base's facts.
    pub facts: Vec<GroundFact>,
    /// Its (positive) goal.
    pub goal: Vec<GroundFact>,
    /// Goal changes noted so far.
    pub notes: Vec<String>,
    /// The skills' state (`None` when the robot could not be read).
    pub world: Option<StoreSnapshot>,
}

/// A journal as read: the entries of its complete lines, in order, with their line numbers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Journal {
    /// `(line number, entry)`.
    pub entries: Vec<(usize, Entry)>,
    /// The first line that could not be used, if any.
    pub bad: Option<BadLine>,
    /// Bytes of the file up to the end of the last line used (a resumed run cuts the file
    /// there before it appends).
    pub good_len: u64,
}

/// Parses journal bytes: every line up to the first bad one (blank lines are skipped).
///
/// ```
/// use shelfbot::pipeline::journal::{parse, Entry};
/// let text = b"{\"event\":\"interrupted\",\"signal\":\"SIGINT\"}\n{\"event\":\"fini";
/// let j = parse(text);
/// assert_eq!(j.entries.len(), 1);
/// assert!(matches!(&j.entries[0].1, Entry::Interrupted { signal } if signal == "SIGINT"));
/// let bad = j.bad.unwrap();
/// assert_eq!(bad.line, 2);
/// assert!(bad.problem.contains("truncated"), "{}", bad.problem);
/// assert_eq!(j.good_len, 42);
/// ```
pub fn parse(bytes: &[u8]) -> Journal {
    let mut j = Journal::default();
    let mut offset = 0usize;
    let lines: Vec<&[u8]> = bytes.split_inclusive(|b| *b == b'\n').collect();
    for (k, raw) in lines.iter().enumerate() {
        let number = k + 1;
        let complete = raw.last() == Some(&b'\n');
        let body = raw.strip_suffix(b"\n").unwrap_or(raw);
        let body = body.strip_suffix(b"\r").unwrap_or(body);
        let problem = match std::str::from_utf8(body) {
            Err(e) if !complete => Some(format!("truncated: {e}")),
            Err(e) => Some(format!("not UTF-8 ({e})")),
            Ok(s) if s.trim().is_empty() => None,
            Ok(s) => match serde_json::from_str::<Entry>(s) {
                Ok(e) if complete => {
                    j.entries.push((number, e));
                    None
                }
                // a last line without its newline was cut in the middle of the write, even
                // when what is there happens to parse
                Ok(_) => Some(format!(
                    "truncated: {} bytes without an end of line",
                    s.len()
                )),
                Err(e) if !complete => Some(format!("truncated: {e}")),
                Err(e) => Some(format!("corrupt: {e}")),
            },
        };
        if let Some(problem) = problem {
            j.bad = Some(BadLine {
                line: number,
                problem,
                dropped_after: lines.len() - number,
            });
            break;
        }
        offset += raw.len();
        j.good_len = offset as u64;
    }
    j
}

/// Reads and parses `path` ([`parse`]).
pub fn read(path: &Path) -> std::io::Result<Journal> {
    Ok(parse(&std::fs::read(path)?))
}

/// A short, stable digest of the scenario as loaded (FNV-1a over its parsed form): a journal
/// of another scenario, or of another version of the file, has another digest.
pub fn digest(scenario: &Scenario) -> String {
    let text = format!("{:?}", scenario.spec);
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Appends entries to a journal file, each flushed to disk before [`Writer::append`] returns.
pub struct Writer {
    path: PathBuf,
    file: RefCell<File>,
    /// Action ends written so far over the whole run (resumed parts included).
    actions: Cell<usize>,
    failed: RefCell<Option<String>>,
}

impl std::fmt::Debug for Writer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Writer").field("path", &self.path).finish()
    }
}

impl Writer {
    /// A new journal at `path` (an old one is replaced).
    pub fn create(path: &Path) -> std::io::Result<Self> {
        Self::with_file(path, File::create(path)?, 0)
    }

    /// Carries on the journal at `path`: cut to its first `good_len` bytes (what the reader
    /// used), then appended to; `actions` action ends are in it already.
    pub fn resume(path: &Path, good_len: u64, actions: usize) -> std::io::Result<Self> {
        let file = std::fs::OpenOptions::new().write(true).open(path)?;
        file.set_len(good_len)?;
        let mut w = Self::with_file(path, file, actions)?;
        use std::io::Seek;
        w.file.get_mut().seek(std::io::SeekFrom::End(0))?;
        Ok(w)
    }

    fn with_file(path: &Path, file: File, actions: usize) -> std::io::Result<Self> {
        Ok(Writer {
            path: path.to_path_buf(),
            file: RefCell::new(file),
            actions: Cell::new(actions),
            failed: RefCell::new(None),
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Action ends written so far over the run.
    pub fn actions(&self) -> usize {
        self.actions.get()
    }

    /// Writes one line and flushes it to disk. A failed write is logged (once) and the run
    /// goes on: the journal is then incomplete, which a resume reports.
    pub fn append(&self, entry: &Entry) {
        if matches!(entry, Entry::ActionEnd { .. }) {
            self.actions.set(self.actions.get() + 1);
        }
        let r = serde_json::to_string(entry)
            .map_err(std::io::Error::other)
            .and_then(|mut line| {
                line.push('\n');
                let mut f = self.file.borrow_mut();
                f.write_all(line.as_bytes())?;
                f.sync_data()
            });
        if let Err(e) = r {
            let mut failed = self.failed.borrow_mut();
            if failed.is_none() {
                tracing::error!(path = %self.path.display(), cause = %e, "journal write failed");
                *failed = Some(e.to_string());
            }
        }
    }

    /// The first write that failed, if one did.
    pub fn error(&self) -> Option<String> {
        self.failed.borrow().clone()
    }

    /// Journals a pipeline event (stage boundaries are not journaled).
    pub fn event(&self, e: &Event) {
        let value = |v: serde_json::Result<serde_json::Value>| v.unwrap_or_default();
        let entry = match e {
            Event::StageStarted(_)
            | Event::StageFinished(..)
            | Event::Planned(_)
            | Event::Snapshot(_) => return,
            Event::Anomaly(a) => Entry::Perception {
                anomalies: value(serde_json::to_value([a])),
            },
            Event::Correction(c) => Entry::Goal {
                correction: value(serde_json::to_value(c)),
            },
            Event::Plan(steps, cost) => Entry::Plan {
                steps: steps.clone(),
                cost: *cost,
            },
            Event::Executed(a) => Entry::ActionEnd { record: a.clone() },
            Event::Failure(f) => Entry::Failure { record: f.clone() },
            Event::Replan(r) => Entry::Replan { record: r.clone() },
        };
        self.append(&entry);
    }
}

/// The journal of a run with `options` (`None` when it keeps none): a new one with its start
/// line, or, when resuming, the old one cut after its last good line and carried on.
pub fn open(
    scenario: &Scenario,
    options: &super::RunOptions,
) -> Result<Option<Writer>, super::PipelineError> {
    let Some(path) = &options.journal else {
        return Ok(None);
    };
    let io = |source| super::PipelineError::Journal {
        path: path.display().to_string(),
        source,
    };
    let w = match &options.resume {
        Some(r) => Writer::resume(path, r.good_len, r.executed.len()).map_err(io)?,
        None => Writer::create(path).map_err(io)?,
    };
    w.append(&Entry::Start {
        format: FORMAT,
        shelfbot: env!("CARGO_PKG_VERSION").to_string(),
        scenario: scenario.spec.name.clone(),
        digest: digest(scenario),
        driver: super::driver_name(&options.driver),
        resumed: options.resume.is_some(),
    });
    Ok(Some(w))
}

impl Writer {
    /// The last line of a run: `interrupted` (which a resume carries on from) or `finished`.
    pub fn finish(&self, report: &super::Report) {
        match &report.interrupted {
            Some(signal) => self.append(&Entry::Interrupted {
                signal: signal.clone(),
            }),
            None => self.append(&Entry::Finished {
                success: report.success,
                reason: report.reason.clone(),
            }),
        }
    }
}

/// Writes `bytes` to `path` atomically: into a temporary file beside it, flushed, then renamed
/// over `path`, so that a reader sees the old file or the new one, never a part.
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let p = dir.path().join("report.json");
/// shelfbot::pipeline::journal::write_atomic(&p, b"{}").unwrap();
/// assert_eq!(std::fs::read(&p).unwrap(), b"{}");
/// ```
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

#[cfg(test)]
mod tests;
