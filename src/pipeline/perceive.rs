//! The perception stage of a run: render the scenario's shelves, localise the products in the
//! image with the classical detector, map each box to its slot, embed the crops and apply one
//! detection rule per anomaly type.
//!
//! What perception may read from the scenario: the shelf layout (rows, slot count, slot width,
//! board heights) and the store's records of which item id is in which slot. What it must not
//! read: an item's group. The renderer uses the ground truth (group colours, dataset classes,
//! sizes, orientation, presence) to draw the picture, and nothing else leaves it but the image
//! and the row geometry a calibrated camera would know.
//!
//! The image and the rows' geometry go to the one perception path,
//! [`crate::perception::scan::scan`] (the detection rules the package names, `belongs_to`,
//! per-item scores);
//! this module only turns a scenario into that image and geometry.

use std::path::PathBuf;

use crate::perception::scan::{scan, Boxes, ShelfRow};
use crate::perception::scene::{pipeline_rule, SceneOptions};
use crate::perception::shelf::{
    render_layout, LayoutRow, PlacedItem, RenderedLayout, RowGeometry, ShelfLayout,
};
use crate::perception::{shared_encoder, Appearance, Detector, PerceptionError, Rule};
pub use crate::report::Perception;
use crate::scenario::Scenario;
use crate::world::Orientation;

use crate::perception::scan::{paper_detections, Detection};
pub use crate::perception::scan::{Anomaly, DetectedItem, DetectionRule, RowPerception};

/// Pixels per metre of the rendered shelf (a 0.07 m wide carton is 45 px wide).
pub const PX_PER_M: f64 = 640.0;

/// Options of [`perceive_with`].
#[derive(Debug, Clone)]
pub struct PerceiveOptions {
    /// Dataset folder for `class` appearances (`None`: procedural packages only). Default:
    /// `$SHELFBOT_DATA`, else `../shared/data/grocery` next to the crate when it exists.
    pub data: Option<PathBuf>,
    /// Encoder name; falls back to the colour histogram when its weights cannot be loaded.
    pub encoder: String,
    /// Folder with the weights.
    pub models: PathBuf,
    /// The product detector (default: the classical one).
    pub detector: Detector,
    /// The concept outlier rule (misplaced).
    pub rule: Rule,
    /// Lighting noise of the renderer (0-255 scale).
    pub noise: f32,
    /// Render seed; `None` uses the scenario's seed.
    pub seed: Option<u64>,
    /// The anomaly types to look for, each a rule of perception's library under the type's
    /// name (a run takes them from its package, [`crate::package::Package::detections`];
    /// default: the paper's four, as the built-in package names them).
    pub detections: Vec<Detection>,
}

impl Default for PerceiveOptions {
    fn default() -> Self {
        let s = SceneOptions::default();
        PerceiveOptions {
            data: s.data,
            encoder: s.encoder,
            models: s.models,
            detector: Detector::Classical,
            rule: pipeline_rule(),
            noise: 3.0,
            seed: None,
            detections: paper_detections(),
        }
    }
}

/// Runs perception on every row of the scenario with the default options. It never fails: a
/// failure (an unreadable weight file and no fallback, a bad render) is reported in
/// [`Perception::error`] with no rows and no anomalies.
///
/// ```
/// let s = shelfbot::scenario::Scenario::load("scenarios/misplaced_item.yaml").unwrap();
/// let p = shelfbot::pipeline::perceive::perceive(&s);
/// assert_eq!(p.anomalies.len(), 1);
/// assert_eq!(p.anomalies[0].item.as_deref(), Some("m1"));
/// assert_eq!(p.anomalies[0].belongs_to.as_deref(), Some("a-bottom"));
/// ```
pub fn perceive(scenario: &Scenario) -> Perception {
    perceive_or_report(scenario, &PerceiveOptions::default())
}

/// [`perceive_with`], with a failure reported in [`Perception::error`] as [`perceive`] does.
pub fn perceive_or_report(scenario: &Scenario, opts: &PerceiveOptions) -> Perception {
    match perceive_with(scenario, opts) {
        Ok(p) => p,
        Err(e) => {
            tracing::error!("perception failed: {e}");
            Perception {
                rows: Vec::new(),
                anomalies: Vec::new(),
                encoder: String::new(),
                detector: opts.detector.name().to_string(),
                error: Some(e.to_string()),
                image: None,
                scanned: Vec::new(),
            }
        }
    }
}

/// The rows of the image, top first: shelves in file order, each shelf's rows by board height
/// (highest first). Returns indices into `world.rows`.
fn image_order(scenario: &Scenario) -> Vec<usize> {
    let rows = &scenario.world.rows;
    let mut shelves: Vec<&str> = Vec::new();
    for r in rows {
        if !shelves.contains(&r.shelf.as_str()) {
            shelves.push(&r.shelf);
        }
    }
    let mut order = Vec::with_capacity(rows.len());
    for s in shelves {
        let mut idx: Vec<usize> = (0..rows.len()).filter(|&i| rows[i].shelf == s).collect();
        idx.sort_by(|&a, &b| {
            rows[b]
                .height
                .total_cmp(&rows[a].height)
                .then(rows[b].index.cmp(&rows[a].index))
        });
        order.extend(idx);
    }
    order
}

fn px(m: f64) -> u32 {
    (m * PX_PER_M).round().clamp(8.0, 1024.0) as u32
}

/// The shelf layout the renderer draws (ground truth in, picture out).
fn layout(scenario: &Scenario, order: &[usize], opts: &PerceiveOptions, data: bool) -> ShelfLayout {
    let world = &scenario.world;
    let rows = order
        .iter()
        .map(|&i| LayoutRow {
            slots: world.rows[i]
                .contents
                .iter()
                .map(|c| {
                    let it = world.item(c.as_deref()?)?;
                    if !it.present {
                        return None;
                    }
                    let root = opts.data.as_deref().filter(|_| data);
                    let appearance =
                        Appearance::photo_or_drawn(it.class.as_deref(), root, &it.group, it.colour);
                    Some(PlacedItem {
                        item_id: it.id.clone(),
                        appearance,
                        size: [px(it.upright_size[0]), px(it.upright_size[2])],
                        lying: it.orientation == Orientation::Lying,
                    })
                })
                .collect(),
        })
        .collect();
    let min_pitch = world
        .rows
        .iter()
        .map(|r| px(r.slot_width))
        .max()
        .unwrap_or(8);
    ShelfLayout {
        rows,
        seed: opts.seed.unwrap_or(scenario.spec.seed),
        noise: opts.noise,
        min_pitch,
    }
}

/// The rows of the image for [`scan`]: geometry from the renderer, slot records from the
/// store's records (image order).
fn shelf_rows(scenario: &Scenario, order: &[usize], geometry: &[RowGeometry]) -> Vec<ShelfRow> {
    order
        .iter()
        .enumerate()
        .map(|(ri, &wi)| {
            let row = &scenario.world.rows[wi];
            ShelfRow {
                id: row.id.clone(),
                geometry: geometry.get(ri).copied(),
                records: row.contents.clone(),
            }
        })
        .collect()
}

/// Renders the scenario's rows `order` (indices into `world.rows`, top first): dataset photos
/// where items name a `class:`, drawn packages otherwise. A `class:` the dataset cannot
/// provide is an error naming the class and the folder (no silent fallback).
fn render(
    scenario: &Scenario,
    order: &[usize],
    opts: &PerceiveOptions,
) -> Result<RenderedLayout, PerceptionError> {
    let wants_data = order.iter().any(|&i| {
        scenario.world.rows[i]
            .contents
            .iter()
            .flatten()
            .any(|id| scenario.world.item(id).is_some_and(|it| it.class.is_some()))
    });
    if wants_data && opts.data.is_none() {
        return Err(PerceptionError::Dataset(
            "the scenario names dataset classes (`class:`), but no dataset folder was found \
             (set SHELFBOT_DATA or put the Grocery Store dataset at ../shared/data/grocery)"
                .into(),
        ));
    }
    render_layout(&layout(scenario, order, opts, true))
}

/// Runs perception with explicit options: renders the scenario and [`scan`]s the image.
///
/// Errors: a render failure (e.g. a `class:` the dataset does not have), an encoder failure, a
/// bad box.
pub fn perceive_with(
    scenario: &Scenario,
    opts: &PerceiveOptions,
) -> Result<Perception, PerceptionError> {
    let order = image_order(scenario);
    perceive_rows(scenario, &order, opts)
}

/// Perception of one row only: that row rendered alone and scanned (what the `ScanRow` skill
/// does during execution).
pub fn perceive_row(
    scenario: &Scenario,
    row: &str,
    opts: &PerceiveOptions,
) -> Result<RowPerception, PerceptionError> {
    let wi = scenario
        .world
        .rows
        .iter()
        .position(|r| r.id == row)
        .ok_or_else(|| PerceptionError::Spec(format!("row `{row}` is not in the scenario")))?;
    let p = perceive_rows(scenario, &[wi], opts)?;
    p.rows
        .into_iter()
        .next()
        .ok_or_else(|| PerceptionError::Spec(format!("row `{row}` was not scanned")))
}

fn perceive_rows(
    scenario: &Scenario,
    order: &[usize],
    opts: &PerceiveOptions,
) -> Result<Perception, PerceptionError> {
    let rendered = render(scenario, order, opts)?;
    let encoder = shared_encoder(&opts.encoder, &opts.models)?;
    let rows = shelf_rows(scenario, order, &rendered.rows);
    let seen = scan(
        &rendered.image,
        &rows,
        Boxes::Detect(&opts.detector),
        encoder.as_ref(),
        &opts.rule,
        &opts.detections,
    )?;
    // Back to the scenario's row order.
    let world_pos = |id: &str| scenario.world.rows.iter().position(|r| r.id == id);
    let mut out_rows = seen.rows;
    out_rows.sort_by_key(|r| world_pos(&r.row));
    let mut anomalies = seen.anomalies;
    anomalies.sort_by_key(|a| world_pos(&a.row));
    Ok(Perception {
        rows: out_rows,
        anomalies,
        encoder: seen.encoder,
        detector: opts.detector.name().to_string(),
        error: None,
        image: Some(rendered.image),
        scanned: rows,
    })
}
