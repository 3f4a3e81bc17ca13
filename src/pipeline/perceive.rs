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
//! The rules (constants in [`crate::perception::anomaly_types`]):
//! - **out-of-stock**: a row on which no product is detected (slot 0, no item);
//! - **misaligned**: a box whose width/height is more than 1.5 times above or below the row's
//!   median (the shelf's median for rows of fewer than 3 boxes); its crop is turned upright
//!   before embedding, and it is never also reported as misplaced or rearranged;
//! - **rearranged**: a row whose embeddings split into two average-linkage clusters, each of 2 or
//!   more items, more than 4 times further apart than items within a cluster; every item of the
//!   minority is flagged (on a tie, the cluster that is nearer another row's centroid);
//! - **misplaced**: the concept outlier rule ([`crate::perception::scene::pipeline_rule`]) in a
//!   row that is not rearranged.
//!
//! `belongs_to` is the other row whose unflagged items' centroid is nearest the flagged item's
//! embedding, when that distance is within 4 times that row's spread and below the distance to
//! its own row's centroid (for a misaligned item: any row, its own included).

use std::path::PathBuf;

use image::{Rgb, RgbImage};
use serde::Serialize;

use crate::perception::anomaly_types::{
    aspect, centroid, dist_to, is_misaligned, median, two_clusters, TwoClusters, BELONGS_RATIO,
};
use crate::perception::detect::crop;
use crate::perception::encoder::ConceptEmbedding;
use crate::perception::outlier::OutlierReport;
use crate::perception::scene::{pipeline_rule, SceneOptions};
use crate::perception::shelf::{render_layout, LayoutRow, PlacedItem, RowGeometry, ShelfLayout};
use crate::perception::{
    load_encoder, Appearance, BBox, ConceptEncoder, Detector, PerceptionError, Rule,
};
use crate::scenario::schema::Orientation;
use crate::scenario::Scenario;

/// The four anomaly types of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AnomalyKind {
    /// A product among another product's facings (the out-of-context product).
    Misplaced,
    /// A row with no product left on it.
    OutOfStock,
    /// A product that does not stand like the row's majority (fallen over, turned).
    Misaligned,
    /// A row holding two or more products in comparable numbers (shuffled rows): every item
    /// not of the row's majority (by count) is flagged.
    Rearranged,
}

/// One anomaly perception found.
#[derive(Debug, Clone, Serialize)]
pub struct Anomaly {
    /// Which type.
    pub kind: AnomalyKind,
    /// The row it was found in.
    pub row: String,
    /// Slot index in that row (out-of-stock: 0).
    pub slot: usize,
    /// The flagged item (`None` for out-of-stock: a vacant row has none).
    pub item: Option<String>,
    /// Its outlier score (the decision rule's statistic; 0 where none applies).
    pub score: f64,
    /// The row whose majority it resembles (where it belongs), if any row is close enough.
    pub belongs_to: Option<String>,
    /// Why it was flagged, in words (for the report).
    pub reason: String,
}

/// One product box perception found, mapped to a slot.
#[derive(Debug, Clone, Serialize)]
pub struct DetectedItem {
    /// The slot its centre lies in.
    pub slot: usize,
    /// The item the store's records list in that slot (`None`: the records say empty).
    pub item: Option<String>,
    /// The detected box (pixels of the rendered shelf image).
    pub bbox: BBox,
    /// Width over height of the box.
    pub aspect: f64,
    /// The concept outlier rule's score (0 when the row was not judged).
    pub score: f64,
    /// The anomaly it was flagged as, if any.
    pub flagged: Option<AnomalyKind>,
}

/// What perception reported for one row.
#[derive(Debug, Clone, Serialize)]
pub struct RowPerception {
    /// Row id.
    pub row: String,
    /// Item ids of the detected products in slot order (as the records name them).
    pub items: Vec<String>,
    /// The outlier rule's report (`None` when the row had too few items to judge).
    pub report: Option<OutlierReport>,
    /// Why the row was not judged, if it was not.
    pub note: Option<String>,
    /// Every detected box of the row, left to right.
    pub boxes: Vec<DetectedItem>,
    /// The two-cluster split of the row's embeddings (the rearranged rule), when it has 4 or
    /// more items.
    pub clusters: Option<TwoClusters>,
    /// Where the row is in the image.
    pub geometry: Option<RowGeometry>,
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
    /// The product detector that found the boxes (`classical` or `onnx`).
    pub detector: String,
    /// Why perception could not run, if it could not (then `rows` and `anomalies` are empty).
    pub error: Option<String>,
    /// The rendered shelf image perception worked on.
    #[serde(skip)]
    pub image: Option<RgbImage>,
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
                    let appearance = match (&it.class, &opts.data) {
                        (Some(class), Some(root)) if data => Appearance::Dataset {
                            root: root.clone(),
                            class: class.clone(),
                            variant: None,
                        },
                        _ => Appearance::Procedural {
                            group: it.group.clone(),
                            colour: it.colour,
                        },
                    };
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

/// One detected product while the rules run.
struct Det {
    slot: usize,
    item: Option<String>,
    bbox: BBox,
    aspect: f64,
    misaligned: bool,
    emb: Vec<f32>,
    score: f64,
    flagged: Option<AnomalyKind>,
}

/// Runs perception with explicit options.
///
/// Errors: a render failure (e.g. a dataset class that does not exist falls back to drawn
/// packages first; a failure after that is returned), an encoder failure, a bad box.
pub fn perceive_with(
    scenario: &Scenario,
    opts: &PerceiveOptions,
) -> Result<Perception, PerceptionError> {
    let world = &scenario.world;
    let order = image_order(scenario);
    let rendered = match render_layout(&layout(scenario, &order, opts, true)) {
        Ok(r) => r,
        Err(e) if opts.data.is_some() => {
            tracing::warn!("rendering dataset photos: {e}; drawing packages instead");
            render_layout(&layout(scenario, &order, opts, false))?
        }
        Err(e) => return Err(e),
    };
    let image = rendered.image;
    let encoder: Box<dyn ConceptEncoder> = match load_encoder(&opts.encoder, &opts.models) {
        Ok(e) => e,
        Err(e) => {
            tracing::warn!("encoder {}: {e}; using the colour histogram", opts.encoder);
            load_encoder("colour-histogram", &opts.models)?
        }
    };

    // Localise, then map every box to an image row (by its vertical centre) and a slot (by its
    // horizontal centre); boxes of one slot are merged (an over-split product).
    let detected = opts.detector.detect(&image)?;
    let mut per_row: Vec<Vec<(usize, BBox)>> = vec![Vec::new(); order.len()];
    for b in detected.into_iter().flatten() {
        let cy = f64::from(b.y) + f64::from(b.h) / 2.0;
        let Some(r) = rendered.rows.iter().position(|g| g.contains_y(cy)) else {
            tracing::debug!(?b, "box outside every row");
            continue;
        };
        let Some(s) = rendered.rows[r].slot_at(b.cx()) else {
            continue;
        };
        match per_row[r].iter_mut().find(|(slot, _)| *slot == s) {
            Some((_, m)) => *m = union(m, &b),
            None => per_row[r].push((s, b)),
        }
    }
    let mut dets: Vec<Vec<Det>> = per_row
        .into_iter()
        .zip(&order)
        .map(|(mut boxes, &wi)| {
            boxes.sort_by_key(|(s, _)| *s);
            boxes
                .into_iter()
                .map(|(slot, bbox)| Det {
                    slot,
                    item: world.rows[wi].contents.get(slot).cloned().flatten(),
                    bbox,
                    aspect: aspect(&bbox),
                    misaligned: false,
                    emb: Vec::new(),
                    score: 0.0,
                    flagged: None,
                })
                .collect()
        })
        .collect();

    // Misaligned: aspect ratio against the row's median (the shelf's for short rows).
    let all: Vec<f64> = dets.iter().flatten().map(|d| d.aspect).collect();
    let shelf_median = median(&all);
    let mut refs = Vec::with_capacity(dets.len());
    for row in &mut dets {
        let a: Vec<f64> = row.iter().map(|d| d.aspect).collect();
        let reference = if a.len() >= 3 {
            median(&a)
        } else {
            shelf_median
        };
        if let Some(m) = reference {
            for d in row.iter_mut() {
                d.misaligned = is_misaligned(d.aspect, m);
            }
        }
        refs.push(reference.unwrap_or(0.0));
    }

    // Embed every crop in one batch; misaligned crops are turned upright first.
    let mut crops = Vec::new();
    for d in dets.iter().flatten() {
        let c = crop(&image, &d.bbox, crops.len())?;
        crops.push(if d.misaligned && d.bbox.w > d.bbox.h {
            image::imageops::rotate270(&c)
        } else if d.misaligned {
            image::imageops::rotate90(&c)
        } else {
            c
        });
    }
    let embeddings: Vec<ConceptEmbedding> = if crops.is_empty() {
        Vec::new()
    } else {
        encoder.encode_concept(&crops, opts.rule.concept)?
    };
    let mut it = embeddings.iter();
    for d in dets.iter_mut().flatten() {
        if let Some(e) = it.next() {
            d.emb = e.slice(opts.rule.concept);
        }
    }

    // Per row: the concept rule and the two-cluster split, on the items that stand like their
    // row (a misaligned item is reported as that, never also as misplaced or rearranged).
    let rule = &opts.rule;
    let mut reports: Vec<(Option<OutlierReport>, Option<String>)> = Vec::new();
    let mut splits: Vec<Option<TwoClusters>> = Vec::new();
    let mut k0 = 0;
    for row in &mut dets {
        let row_embs = &embeddings[k0..k0 + row.len()];
        k0 += row.len();
        let judged: Vec<usize> = (0..row.len()).filter(|&k| !row[k].misaligned).collect();
        let embs: Vec<ConceptEmbedding> = judged.iter().map(|&k| row_embs[k].clone()).collect();
        let (report, note) = match rule.apply(&embs) {
            Ok(mut r) => {
                // Back to indices into the row.
                r.flagged = r
                    .flagged
                    .iter()
                    .filter_map(|&k| judged.get(k).copied())
                    .collect();
                let mut scores = vec![0.0; row.len()];
                for (&k, s) in judged.iter().zip(&r.scores) {
                    scores[k] = *s;
                }
                r.scores = scores;
                (Some(r), None)
            }
            Err(e) => (None, Some(e.to_string())),
        };
        if let Some(r) = &report {
            for (d, s) in row.iter_mut().zip(&r.scores) {
                d.score = *s;
            }
        }
        let v: Vec<Vec<f32>> = judged.iter().map(|&k| row[k].emb.clone()).collect();
        splits.push(if v.len() >= 4 {
            two_clusters(&v, rule.metric).map(|s| {
                let mut s = s.floored(rule.floor);
                s.minority = s.minority.iter().map(|&k| judged[k]).collect();
                s.majority = s.majority.iter().map(|&k| judged[k]).collect();
                s
            })
        } else {
            None
        });
        reports.push((report, note));
    }

    // Misplaced first (it needs no other row), so that rearranged ties can look at the other
    // rows' centroids without the misplaced items.
    for (row, (report, _)) in dets.iter_mut().zip(&reports) {
        for d in row.iter_mut().filter(|d| d.misaligned) {
            d.flagged = Some(AnomalyKind::Misaligned);
        }
        if let Some(r) = report {
            for &k in &r.flagged {
                if let Some(d) = row.get_mut(k) {
                    if d.flagged.is_none() {
                        d.flagged = Some(AnomalyKind::Misplaced);
                    }
                }
            }
        }
    }
    for ri in 0..dets.len() {
        let Some(mut split) = splits[ri].clone() else {
            continue;
        };
        if !split.is_rearranged() {
            continue;
        }
        if split.minority.len() == split.majority.len() {
            // A tie: the intruders are the cluster nearer another row's centroid.
            let near = |c: &[usize]| -> f64 {
                let members: Vec<&[f32]> = c.iter().map(|&k| dets[ri][k].emb.as_slice()).collect();
                let Some(cc) = centroid(&members) else {
                    return f64::INFINITY;
                };
                (0..dets.len())
                    .filter(|&o| o != ri)
                    .filter_map(|o| row_centroid(&dets[o]).map(|(c, _)| c))
                    .map(|oc| {
                        cc.iter()
                            .zip(&oc)
                            .map(|(a, b)| (a - b).powi(2))
                            .sum::<f64>()
                    })
                    .fold(f64::INFINITY, f64::min)
            };
            if near(&split.majority) < near(&split.minority) {
                std::mem::swap(&mut split.majority, &mut split.minority);
            }
            splits[ri] = Some(split.clone());
        }
        for d in dets[ri].iter_mut() {
            if d.flagged == Some(AnomalyKind::Misplaced) {
                d.flagged = None;
            }
        }
        for &k in &split.minority {
            if let Some(d) = dets[ri].get_mut(k) {
                if d.flagged.is_none() {
                    d.flagged = Some(AnomalyKind::Rearranged);
                }
            }
        }
    }

    // Where flagged items belong: the centroids of each row's unflagged items.
    let cents: Vec<Option<(Vec<f64>, f64)>> = dets.iter().map(|r| row_centroid(r)).collect();
    let spreads: Vec<f64> = cents
        .iter()
        .flatten()
        .map(|(_, s)| *s)
        .filter(|s| *s > 0.0)
        .collect();
    let floor = median(&spreads).unwrap_or(0.0);
    let mut anomalies = Vec::new();
    let mut rows_out = Vec::with_capacity(world.rows.len());
    for (wi, row) in world.rows.iter().enumerate() {
        let Some(ri) = order.iter().position(|&o| o == wi) else {
            continue;
        };
        let row_dets = &dets[ri];
        if row_dets.is_empty() {
            let listed = row.contents.iter().flatten().count();
            anomalies.push(Anomaly {
                kind: AnomalyKind::OutOfStock,
                row: row.id.clone(),
                slot: 0,
                item: None,
                score: 0.0,
                belongs_to: None,
                reason: format!(
                    "no product detected on row {} ({} slots; the records list {listed} items)",
                    row.id,
                    row.contents.len()
                ),
            });
        }
        for d in row_dets.iter() {
            let Some(kind) = d.flagged else { continue };
            let own = cents[ri].as_ref().map(|(c, _)| dist_to(&d.emb, c));
            let belongs = (0..dets.len())
                .filter(|&o| o != ri || kind == AnomalyKind::Misaligned)
                .filter_map(|o| {
                    let (c, spread) = cents[o].as_ref()?;
                    let dd = dist_to(&d.emb, c);
                    let limit = BELONGS_RATIO * spread.max(floor);
                    let closer = o == ri || own.is_none_or(|own| dd < own);
                    (dd <= limit && closer).then_some((o, dd, limit))
                })
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let belongs_to = belongs.map(|(o, _, _)| world.rows[order[o]].id.clone());
            let name = d
                .item
                .clone()
                .unwrap_or_else(|| "an unlisted product".into());
            let place = match &belongs {
                Some((o, dd, limit)) => format!(
                    "; nearest row {} (distance {dd:.3} <= {limit:.3})",
                    world.rows[order[*o]].id
                ),
                None => "; no row's items are close enough".into(),
            };
            let report = reports[ri].0.as_ref();
            let reason = match kind {
                AnomalyKind::Misaligned => format!(
                    "{name} in slot {} is {}x{} px (w/h {:.2}), the row's median w/h is {:.2} \
                     (limit x{:.1}): not standing like its row{place}",
                    d.slot,
                    d.bbox.w,
                    d.bbox.h,
                    d.aspect,
                    refs[ri],
                    crate::perception::anomaly_types::MISALIGNED_FACTOR
                ),
                AnomalyKind::Misplaced => format!(
                    "{name}'s appearance is an outlier in row {} (score {:.3} > threshold {:.3}){place}",
                    row.id,
                    d.score,
                    report.map_or(0.0, |r| r.threshold)
                ),
                AnomalyKind::Rearranged => {
                    let s = splits[ri].as_ref();
                    format!(
                        "row {} splits into two appearance clusters ({} + {} items, between/within \
                         distance {:.1} > {:.1}); {name} is in the minority{place}",
                        row.id,
                        s.map_or(0, |s| s.majority.len()),
                        s.map_or(0, |s| s.minority.len()),
                        s.map_or(0.0, |s| s.ratio),
                        crate::perception::anomaly_types::REARRANGED_RATIO
                    )
                }
                AnomalyKind::OutOfStock => String::new(),
            };
            anomalies.push(Anomaly {
                kind,
                row: row.id.clone(),
                slot: d.slot,
                item: d.item.clone(),
                score: match kind {
                    AnomalyKind::Misaligned => d.aspect / refs[ri].max(1e-9),
                    AnomalyKind::Rearranged => splits[ri].as_ref().map_or(0.0, |s| s.ratio),
                    _ => d.score,
                },
                belongs_to,
                reason,
            });
        }
        let (report, note) = reports[ri].clone();
        rows_out.push(RowPerception {
            row: row.id.clone(),
            items: row_dets.iter().filter_map(|d| d.item.clone()).collect(),
            report,
            note,
            boxes: row_dets
                .iter()
                .map(|d| DetectedItem {
                    slot: d.slot,
                    item: d.item.clone(),
                    bbox: d.bbox,
                    aspect: d.aspect,
                    score: d.score,
                    flagged: d.flagged,
                })
                .collect(),
            clusters: splits[ri].clone(),
            geometry: rendered.rows.get(ri).copied(),
        });
    }
    Ok(Perception {
        rows: rows_out,
        anomalies,
        encoder: encoder.name().to_string(),
        detector: opts.detector.name().to_string(),
        error: None,
        image: Some(image),
    })
}

/// The centroid and spread (mean distance to the centroid) of a row's unflagged items.
fn row_centroid(row: &[Det]) -> Option<(Vec<f64>, f64)> {
    let keep: Vec<&[f32]> = row
        .iter()
        .filter(|d| d.flagged.is_none() && !d.emb.is_empty())
        .map(|d| d.emb.as_slice())
        .collect();
    let c = centroid(&keep)?;
    let spread = keep.iter().map(|e| dist_to(e, &c)).sum::<f64>() / keep.len() as f64;
    Some((c, spread))
}

fn union(a: &BBox, b: &BBox) -> BBox {
    let x0 = a.x.min(b.x);
    let y0 = a.y.min(b.y);
    let x1 = (a.x + a.w).max(b.x + b.w);
    let y1 = (a.y + a.h).max(b.y + b.h);
    BBox {
        x: x0,
        y: y0,
        w: x1 - x0,
        h: y1 - y0,
    }
}
