//! The records of a run that `report.json` holds: the [`Report`] and the records of each
//! stage in it (perception, corrections, planning calls, `expect:` checks, resumption). The
//! pipeline fills them in; the renderers here read them.
//!
//! May depend on: perception (anomaly and row records), planner (search statistics), skills
//! (executed actions, failures, replans, the motion trace), world (orientation).

use crate::perception::scan::{Anomaly, RowPerception, ShelfRow};
use crate::perception::BBox;
use crate::planner::SearchStats;
use crate::skills::exec::{ActionRecord, FailureRecord, ReplanRecord};
use crate::skills::store::TraceSample;
use image::{Rgb, RgbImage};
use serde::Serialize;
use std::collections::BTreeMap;

/// One executed action of a run.
pub type ExecutedAction = ActionRecord;

/// The outcome of `shelfbot run`, written as `report.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Scenario name.
    pub scenario: String,
    /// Whether every `expect:` entry holds.
    pub success: bool,
    /// Why not, when not.
    pub reason: Option<String>,
    /// What perception saw, row by row.
    pub perception: Perception,
    /// The flagged items.
    pub anomalies: Vec<Anomaly>,
    /// Where each flagged item was to go.
    pub corrections: Vec<Correction>,
    /// The plan, one action per entry, as `(name arg ...)`.
    pub plan: Vec<String>,
    /// The plan's cost.
    pub plan_cost: f64,
    /// Search statistics of the first planning call.
    pub search: SearchStats,
    /// Every planning call: the first plan and each replan, with its first and final cost,
    /// improvements, proven optimality, time and budget.
    pub planning: Vec<PlanningRecord>,
    /// Which robot ran the plan (`mock`, `rtde://HOST:PORT`).
    pub driver: String,
    /// Every executed action in order, over all plans.
    pub executed: Vec<ExecutedAction>,
    /// Every failure during execution.
    pub failures: Vec<FailureRecord>,
    /// Every new plan made after a failure.
    pub replans: Vec<ReplanRecord>,
    /// What the robot saw that the knowledge learnt (`+(fact)`, `-(fact)`).
    pub observations: Vec<String>,
    /// Goal changes made when items turned out to be gone.
    pub notes: Vec<String>,
    /// The robot's motion (base pose, joints), sampled every 0.1 s of robot time.
    pub trace: Vec<TraceSample>,
    /// The `expect:` checks.
    pub expect: Vec<ExpectResult>,
    /// Wall time of each stage in milliseconds.
    pub stages_ms: BTreeMap<String, f64>,
    /// The signal that stopped the run (`SIGINT`, `SIGTERM`), if one did; `executed` then
    /// ends with the action it stopped (status `interrupted`).
    pub interrupted: Option<String>,
    /// Where a resumed run carried on (`--resume`); `executed`, `failures` and `replans` then
    /// cover every part of the run.
    pub resumed: Option<Resumed>,
}

/// One `expect:` entry checked against the final world.
#[derive(Debug, Clone, Serialize)]
pub struct ExpectResult {
    /// The item.
    pub item: String,
    /// Where it had to be.
    pub expected: String,
    /// Where it is (`None`: on no row and not at the buffer).
    pub found: Option<String>,
    /// How it had to stand, if the scenario says.
    pub orientation: Option<crate::world::Orientation>,
    /// How it stands.
    pub found_orientation: crate::world::Orientation,
    /// Whether they agree.
    pub ok: bool,
}

/// One planning call of a run (the first plan, or a replan after a failure).
#[derive(Debug, Clone, Serialize)]
pub struct PlanningRecord {
    /// Which plan (0: the first, 1: after the first replan, ...).
    pub plan: usize,
    /// Whether a plan was found.
    pub found: bool,
    /// Cost of the first plan the search found.
    pub first_cost: f64,
    /// Cost of the plan used (the best found).
    pub final_cost: f64,
    /// How many times the anytime search improved on its first plan.
    pub improvements: usize,
    /// Whether the plan used is proven optimal.
    pub proven_optimal: bool,
    /// Wall time of the call (grounding and search), milliseconds.
    pub time_ms: f64,
    /// The budget of the call, seconds.
    pub budget_s: f64,
    /// Ground operators of the task searched.
    pub ground_ops: usize,
}

impl PlanningRecord {
    /// The record of planning call `plan` from its search statistics.
    pub fn new(plan: usize, found: bool, stats: &SearchStats, budget_s: f64) -> Self {
        PlanningRecord {
            plan,
            found,
            first_cost: if found { stats.first_cost() } else { 0.0 },
            final_cost: if found { stats.cost } else { 0.0 },
            improvements: stats.improvements.len().saturating_sub(1),
            proven_optimal: found && stats.proven_optimal,
            time_ms: stats.translate_ms + stats.search_ms,
            budget_s,
            ground_ops: stats.ground_ops,
        }
    }
}

/// Where a flagged item is to go, and why.
#[derive(Debug, Clone, Serialize)]
pub struct Correction {
    /// The flagged item.
    pub item: String,
    /// Where it is.
    pub from: String,
    /// Where it goes.
    pub to: String,
    /// Why there.
    pub reason: String,
}

/// What `report.json` says about a resumed run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Resumed {
    /// How many times the run was resumed (1: once).
    pub times: usize,
    /// Actions that had ended before this part (the first `after_actions` of `executed`).
    pub after_actions: usize,
    /// The signal that stopped the part before, if one did (nothing: killed).
    pub previous_interruption: Option<String>,
    /// Actions that had started but not finished, re-observed.
    pub uncertain: Vec<String>,
    /// What the re-observation taught the knowledge base.
    pub learnt: Vec<String>,
    /// The plan made from the rebuilt state.
    pub plan: Vec<String>,
    /// Journal lines read.
    pub journal_lines: usize,
    /// The line that could not be read, if one could not (it and the lines after it were
    /// dropped).
    pub journal_problem: Option<BadLine>,
}

/// A line the reader could not use.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct BadLine {
    /// Its number (1-based).
    pub line: usize,
    /// What is wrong with it.
    pub problem: String,
    /// Lines after it that were not read (the journal is used up to the line before).
    pub dropped_after: usize,
}

impl std::fmt::Display for BadLine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "line {}: {}", self.line, self.problem)?;
        if self.dropped_after > 0 {
            write!(f, " ({} later lines dropped)", self.dropped_after)?;
        }
        Ok(())
    }
}

/// The perception stage's output.
#[derive(Clone, Serialize)]
pub struct Perception {
    /// Per-row results (scenario row order).
    pub rows: Vec<RowPerception>,
    /// Flagged items.
    pub anomalies: Vec<Anomaly>,
    /// The encoder that produced the embeddings (empty when perception failed).
    pub encoder: String,
    /// The product detector that found the boxes (`classical`, `onnx` or `centernet`).
    pub detector: String,
    /// Why perception could not run, if it could not (then `rows` and `anomalies` are empty).
    pub error: Option<String>,
    /// The rendered shelf image perception worked on.
    #[serde(skip)]
    pub image: Option<RgbImage>,
    /// The rows as [`crate::perception::scan::scan`] got them (image order: geometry and records), so that the same
    /// image can be scanned again (`perception detect --rows`).
    #[serde(skip)]
    pub scanned: Vec<ShelfRow>,
}

impl std::fmt::Debug for Perception {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Perception")
            .field("rows", &self.rows)
            .field("anomalies", &self.anomalies)
            .field("encoder", &self.encoder)
            .field("detector", &self.detector)
            .field("error", &self.error)
            .field("image", &self.image.as_ref().map(|i| i.dimensions()))
            .finish()
    }
}

impl Perception {
    /// The rendered shelf with every detected box drawn: flagged ones in red, the rest green.
    /// `None` when perception did not render.
    pub fn annotated_image(&self) -> Option<RgbImage> {
        let mut img = self.image.clone()?;
        for r in &self.rows {
            for b in &r.boxes {
                let colour = if b.flagged.is_some() {
                    Rgb([230, 20, 20])
                } else {
                    Rgb([20, 170, 60])
                };
                let thick = if b.flagged.is_some() { 3 } else { 1 };
                draw_box(&mut img, &b.bbox, colour, thick);
            }
        }
        Some(img)
    }
}

fn draw_box(img: &mut RgbImage, b: &BBox, colour: Rgb<u8>, thick: u32) {
    let (w, h) = img.dimensions();
    if w == 0 || h == 0 {
        return;
    }
    for t in 0..thick {
        let x0 = b.x.saturating_sub(t + 1).min(w - 1);
        let y0 = b.y.saturating_sub(t + 1).min(h - 1);
        let x1 = (b.x + b.w + t).min(w - 1);
        let y1 = (b.y + b.h + t).min(h - 1);
        for x in x0..=x1 {
            img.put_pixel(x, y0, colour);
            img.put_pixel(x, y1, colour);
        }
        for y in y0..=y1 {
            img.put_pixel(x0, y, colour);
            img.put_pixel(x1, y, colour);
        }
    }
}
