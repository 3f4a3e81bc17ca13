//! The one perception path: a shelf image and its rows in, anomalies out.
//!
//! [`scan`] is what `shelfbot run`, the `ScanRow` skill during execution, `perception detect`
//! and the tests call: boxes (found by a [`Detector`] inside the rows' geometry, or given),
//! mapped to slots, crops embedded in one batch, then the detection rules the caller lists
//! ([`Detection`]: a rule of this library under an anomaly type's name, as a package's
//! `anomalies.yaml` gives them; defaults in [`super::anomaly_types`]):
//! - **empty-row**: a row on which no product is detected (slot 0, no item);
//! - **aspect-outlier**: a box whose width/height is more than `factor` (1.5) times above or
//!   below the row's median (the shelf's median for rows of fewer than 3 boxes); its crop is
//!   turned upright before embedding, and it is never also reported by the appearance rules;
//! - **two-clusters**: a row whose embeddings split into two average-linkage clusters, each of
//!   `min-items` (2) or more items, more than `ratio` (2.7) times further apart than items
//!   within a cluster; every item of the minority is flagged (on a tie, the cluster that is
//!   nearer another row's centroid);
//! - **appearance-outlier**: the concept outlier [`Rule`] (the pipeline's:
//!   [`super::config::PerceptionConfig::pipeline`]) in a row that two-clusters did not flag;
//! - **gaps**: a run of at least `min-empty` slots without a box between two products of a
//!   row (its first slot, no item, `empty_slots` set).
//!
//! `belongs_to` is the other row whose unflagged items' centroid is nearest the flagged item's
//! embedding, when that distance is within 4 times that row's spread and below the distance to
//! its own row's centroid (for a misaligned item: any row, its own included).
//!
//! May depend on: (inside perception) anomaly_types, detector, encoder, error, outlier, rule,
//! shelf; external crates image, serde, tracing.

use image::RgbImage;
use serde::{Deserialize, Serialize};

use super::anomaly_types::{
    aspect, centroid, dist_to, is_misaligned_by, median, two_clusters, TwoClusters, BELONGS_RATIO,
    MISALIGNED_FACTOR, REARRANGED_MIN_ITEMS, REARRANGED_RATIO,
};
use super::detector::Detector;
use super::encoder::{check_nonempty, ConceptEmbedding, ConceptEncoder};
use super::error::PerceptionError;
use super::outlier::OutlierReport;
use super::rule::Rule;
use super::shelf::{crop, BBox, RowGeometry};

/// The detection rules of perception's library. A package's `anomalies.yaml` names the
/// anomaly type each rule reports (see [`Detection`]); the rules themselves live here.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DetectionRule {
    /// A product whose appearance is an outlier in its row (the concept outlier [`Rule`]).
    AppearanceOutlier,
    /// A row on which no product is detected (slot 0, no item).
    EmptyRow,
    /// A box that does not stand like the row's majority (width/height outlier).
    AspectOutlier,
    /// A row whose items form two appearance clusters in comparable numbers: every item of
    /// the minority is flagged.
    TwoClusters,
    /// A run of at least `min_empty` empty slots between two detected products of a row.
    Gaps,
}

/// A detection rule with its parameters, as a package's `anomalies.yaml` writes it
/// (`rule: empty-row`, `rule: { aspect-outlier: { factor: 1.5 } }`).
///
/// ```
/// use shelfbot::perception::scan::{DetectionRule, RuleSpec};
/// let r: RuleSpec = serde_saphyr::from_str("{ gaps: { min-empty: 2 } }").unwrap();
/// assert_eq!(r, RuleSpec::Gaps { min_empty: 2 });
/// assert_eq!(r.rule(), DetectionRule::Gaps);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(
    rename_all = "kebab-case",
    rename_all_fields = "kebab-case",
    deny_unknown_fields
)]
pub enum RuleSpec {
    /// [`DetectionRule::AppearanceOutlier`] (its statistic is the run's concept [`Rule`]).
    AppearanceOutlier,
    /// [`DetectionRule::EmptyRow`].
    EmptyRow,
    /// [`DetectionRule::AspectOutlier`].
    AspectOutlier {
        /// How many times wider or narrower than the row's median (default 1.5).
        #[serde(default = "default_factor")]
        factor: f64,
    },
    /// [`DetectionRule::TwoClusters`].
    TwoClusters {
        /// Between/within distance ratio above which a row is rearranged (default 2.7).
        #[serde(default = "default_ratio")]
        ratio: f64,
        /// Items the smaller cluster needs at least (default 2).
        #[serde(default = "default_min_items")]
        min_items: usize,
    },
    /// [`DetectionRule::Gaps`].
    Gaps {
        /// Empty slots in a row between two products that make a gap (at least 1).
        min_empty: usize,
    },
}

fn default_factor() -> f64 {
    MISALIGNED_FACTOR
}
fn default_ratio() -> f64 {
    REARRANGED_RATIO
}
fn default_min_items() -> usize {
    REARRANGED_MIN_ITEMS
}

impl RuleSpec {
    /// Which rule.
    pub fn rule(&self) -> DetectionRule {
        match self {
            RuleSpec::AppearanceOutlier => DetectionRule::AppearanceOutlier,
            RuleSpec::EmptyRow => DetectionRule::EmptyRow,
            RuleSpec::AspectOutlier { .. } => DetectionRule::AspectOutlier,
            RuleSpec::TwoClusters { .. } => DetectionRule::TwoClusters,
            RuleSpec::Gaps { .. } => DetectionRule::Gaps,
        }
    }

    /// What is wrong with the parameters, if anything.
    pub fn invalid(&self) -> Option<String> {
        match *self {
            RuleSpec::AspectOutlier { factor } if !(factor.is_finite() && factor > 1.0) => {
                Some(format!("aspect-outlier: factor {factor} must be a number above 1"))
            }
            RuleSpec::TwoClusters { ratio, min_items } if !(ratio.is_finite() && ratio > 0.0) || min_items < 1 => {
                Some(format!("two-clusters: ratio {ratio} must be above 0 and min-items {min_items} at least 1"))
            }
            RuleSpec::Gaps { min_empty: 0 } => Some("gaps: min-empty must be at least 1".into()),
            _ => None,
        }
    }
}

/// One anomaly type as perception sees it: the rule that finds it and the name it reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// The anomaly type's name (`misplaced`, `gap`, ...): [`Anomaly::kind`].
    pub name: String,
    /// The rule and its parameters.
    pub rule: RuleSpec,
}

impl Detection {
    /// A detection.
    pub fn new(name: &str, rule: RuleSpec) -> Self {
        Detection {
            name: name.to_string(),
            rule,
        }
    }
}

/// The Co-AD paper's four anomaly types, under the names the built-in package
/// (`domains/store/anomalies.yaml`) gives them: what `perception detect` and the
/// perception tests report. `shelfbot run` takes its detections from the scenario's package.
pub fn paper_detections() -> Vec<Detection> {
    vec![
        Detection::new("misplaced", RuleSpec::AppearanceOutlier),
        Detection::new("out-of-stock", RuleSpec::EmptyRow),
        Detection::new(
            "misaligned",
            RuleSpec::AspectOutlier {
                factor: MISALIGNED_FACTOR,
            },
        ),
        Detection::new(
            "rearranged",
            RuleSpec::TwoClusters {
                ratio: REARRANGED_RATIO,
                min_items: REARRANGED_MIN_ITEMS,
            },
        ),
    ]
}

/// The detections of a scan, by rule.
#[derive(Debug, Clone, Default)]
struct Rules {
    names: std::collections::BTreeMap<DetectionRule, String>,
    factor: Option<f64>,
    clusters: Option<(f64, usize)>,
    gaps: Option<usize>,
}

impl Rules {
    fn new(ds: &[Detection]) -> Self {
        let mut r = Rules::default();
        for d in ds {
            r.names
                .entry(d.rule.rule())
                .or_insert_with(|| d.name.clone());
            match d.rule {
                RuleSpec::AspectOutlier { factor } => r.factor = r.factor.or(Some(factor)),
                RuleSpec::TwoClusters { ratio, min_items } => {
                    r.clusters = r.clusters.or(Some((ratio, min_items)))
                }
                RuleSpec::Gaps { min_empty } => r.gaps = r.gaps.or(Some(min_empty.max(1))),
                RuleSpec::AppearanceOutlier | RuleSpec::EmptyRow => {}
            }
        }
        r
    }
    fn has(&self, rule: DetectionRule) -> bool {
        self.names.contains_key(&rule)
    }
    fn name(&self, rule: DetectionRule) -> String {
        self.names.get(&rule).cloned().unwrap_or_default()
    }
}

/// One anomaly perception found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Anomaly {
    /// Which type (the name its package gives it, e.g. `misplaced`).
    pub kind: String,
    /// The row it was found in.
    pub row: String,
    /// Slot index in that row (out-of-stock: 0; a gap: its first empty slot).
    pub slot: usize,
    /// The flagged item (`None` for out-of-stock: a vacant row has none).
    pub item: Option<String>,
    /// Its outlier score (the decision rule's statistic; 0 where none applies).
    pub score: f64,
    /// The row whose majority it resembles (where it belongs), if any row is close enough.
    pub belongs_to: Option<String>,
    /// Why it was flagged, in words (for the report).
    pub reason: String,
    /// How many empty slots a gap covers (`None` for every other rule).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub empty_slots: Option<usize>,
}

/// One product box perception found, mapped to a slot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectedItem {
    /// The slot its centre lies in.
    pub slot: usize,
    /// The item the store's records list in that slot (`None`: the records say empty).
    pub item: Option<String>,
    /// The detected box (pixels of the image).
    pub bbox: BBox,
    /// Width over height of the box.
    pub aspect: f64,
    /// The concept outlier rule's score (0 when the row was not judged).
    pub score: f64,
    /// The anomaly type it was flagged as, if any.
    pub flagged: Option<String>,
    /// Whether it stands like its row (not flagged by the aspect-outlier rule; not
    /// serialised).
    #[serde(skip)]
    pub upright: bool,
    /// The rule's concept slice of its embedding (not serialised).
    #[serde(skip)]
    pub embedding: Vec<f32>,
}

/// What perception reported for one row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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

/// One shelf row as a calibrated camera and the store's records know it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShelfRow {
    /// Row id.
    pub id: String,
    /// Where the row lies in the image (needed to assign detected boxes to it).
    pub geometry: Option<RowGeometry>,
    /// The item the records list in each slot (`None`: empty).
    pub records: Vec<Option<String>>,
}

/// Boxes assigned to rows: `(slot, box)` per row, in row order.
pub type AssignedBoxes = Vec<Vec<(usize, BBox)>>;

/// Where the boxes come from.
#[derive(Debug, Clone, Copy)]
pub enum Boxes<'a> {
    /// Run this detector on the image; each box goes to the row whose geometry contains its
    /// vertical centre and the slot of its horizontal centre (boxes of one slot are merged).
    Detect(&'a Detector),
    /// Boxes already assigned: `(slot, box)` per row, in row order.
    Given(&'a [Vec<(usize, BBox)>]),
}

/// What [`scan`] saw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShelfObservation {
    /// One result per input row, in input order.
    pub rows: Vec<RowPerception>,
    /// Every anomaly, by row (input order), then left to right.
    pub anomalies: Vec<Anomaly>,
    /// The encoder that embedded the crops.
    pub encoder: String,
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
    flagged: Option<DetectionRule>,
}

/// Per row: the concept rule's report (or why not), the two-cluster split, the aspect
/// reference.
struct Judged {
    report: Option<OutlierReport>,
    note: Option<String>,
    split: Option<TwoClusters>,
    reference: f64,
}

/// Scans a shelf image: the rules `detections` lists (each reported under its type's name),
/// `belongs_to` and per-item scores for every row.
///
/// Errors: an empty image, a box outside the image, a detector or encoder failure.
///
/// ```
/// use shelfbot::perception::scan::{paper_detections, scan, Boxes, ShelfRow};
/// use shelfbot::perception::{BBox, JointHistogram, Rule};
/// // Three grey packages and a red one on a white shelf, boxes given.
/// let mut img = image::RgbImage::from_pixel(200, 60, image::Rgb([255, 255, 255]));
/// let boxes: Vec<(usize, BBox)> = (0..4)
///     .map(|s| (s, BBox { x: 10 + 45 * s as u32, y: 10, w: 30, h: 40 }))
///     .collect();
/// for (s, b) in &boxes {
///     let c = if *s == 2 { [200, 20, 20] } else { [90, 90, 90] };
///     for y in b.y..b.y + b.h { for x in b.x..b.x + b.w { img.put_pixel(x, y, image::Rgb(c)); } }
/// }
/// let rows = [ShelfRow { id: "r".into(), geometry: None, records: vec![Some("a".into()); 4] }];
/// let rule = Rule { max_flags: Some(1), ..Rule::default() };
/// let seen = scan(&img, &rows, Boxes::Given(&[boxes]), &JointHistogram::default(), &rule, &paper_detections())?;
/// assert_eq!(seen.anomalies.len(), 1);
/// assert_eq!(seen.anomalies[0].slot, 2);
/// # Ok::<(), shelfbot::perception::PerceptionError>(())
/// ```
pub fn scan(
    image: &RgbImage,
    rows: &[ShelfRow],
    boxes: Boxes<'_>,
    encoder: &dyn ConceptEncoder,
    rule: &Rule,
    detections: &[Detection],
) -> Result<ShelfObservation, PerceptionError> {
    check_nonempty(image)?;
    let rules = Rules::new(detections);
    let assigned = match boxes {
        Boxes::Detect(d) => assign_boxes(rows, d.detect(image)?.into_iter().flatten()),
        Boxes::Given(b) => b.to_vec(),
    };
    let mut dets = dets_of(rows, assigned);
    let refs = mark_misaligned(&mut dets, rules.factor);
    let embeddings = embed(image, &mut dets, encoder, rule)?;
    let mut judged = judge_rows(&mut dets, &embeddings, rule, refs);
    flag_rows(&mut dets, &mut judged, &rules);
    let (rows_out, mut anomalies) = report(rows, &dets, &judged, &rules);
    if let Some(k) = rules.gaps {
        anomalies = with_gaps(anomalies, rows, &dets, k, &rules.name(DetectionRule::Gaps));
    }
    Ok(ShelfObservation {
        rows: rows_out,
        anomalies,
        encoder: encoder.name().to_string(),
    })
}

/// Maps boxes to rows (by vertical centre, through each row's geometry) and slots (by
/// horizontal centre); boxes of one slot are merged (an over-split product).
pub fn assign_boxes(
    rows: &[ShelfRow],
    boxes: impl IntoIterator<Item = BBox>,
) -> Vec<Vec<(usize, BBox)>> {
    let mut per_row: Vec<Vec<(usize, BBox)>> = vec![Vec::new(); rows.len()];
    for b in boxes {
        let cy = f64::from(b.y) + f64::from(b.h) / 2.0;
        let Some(r) = rows
            .iter()
            .position(|g| g.geometry.is_some_and(|g| g.contains_y(cy)))
        else {
            tracing::debug!(?b, "box outside every row");
            continue;
        };
        let Some(s) = rows[r].geometry.and_then(|g| g.slot_at(b.cx())) else {
            continue;
        };
        match per_row[r].iter_mut().find(|(slot, _)| *slot == s) {
            Some((_, m)) => *m = union(m, &b),
            None => per_row[r].push((s, b)),
        }
    }
    per_row
}

fn dets_of(rows: &[ShelfRow], assigned: Vec<Vec<(usize, BBox)>>) -> Vec<Vec<Det>> {
    rows.iter()
        .zip(assigned.into_iter().chain(std::iter::repeat_with(Vec::new)))
        .map(|(row, mut boxes)| {
            boxes.sort_by_key(|(s, _)| *s);
            boxes
                .into_iter()
                .map(|(slot, bbox)| Det {
                    slot,
                    item: row.records.get(slot).cloned().flatten(),
                    bbox,
                    aspect: aspect(&bbox),
                    misaligned: false,
                    emb: Vec::new(),
                    score: 0.0,
                    flagged: None,
                })
                .collect()
        })
        .collect()
}

/// Misaligned (when the aspect-outlier rule runs, with its `factor`): aspect ratio against the
/// row's median (the shelf's for short rows). Returns each row's reference aspect.
fn mark_misaligned(dets: &mut [Vec<Det>], factor: Option<f64>) -> Vec<f64> {
    let all: Vec<f64> = dets.iter().flatten().map(|d| d.aspect).collect();
    let shelf_median = median(&all);
    let mut refs = Vec::with_capacity(dets.len());
    for row in dets.iter_mut() {
        let a: Vec<f64> = row.iter().map(|d| d.aspect).collect();
        let reference = if a.len() >= 3 {
            median(&a)
        } else {
            shelf_median
        };
        if let (Some(m), Some(f)) = (reference, factor) {
            for d in row.iter_mut() {
                d.misaligned = is_misaligned_by(d.aspect, m, f);
            }
        }
        refs.push(reference.unwrap_or(0.0));
    }
    refs
}

/// Embeds every crop in one batch; misaligned crops are turned upright first.
fn embed(
    image: &RgbImage,
    dets: &mut [Vec<Det>],
    encoder: &dyn ConceptEncoder,
    rule: &Rule,
) -> Result<Vec<ConceptEmbedding>, PerceptionError> {
    let mut crops = Vec::new();
    for d in dets.iter().flatten() {
        let c = crop(image, &d.bbox, crops.len())?;
        crops.push(if d.misaligned && d.bbox.w > d.bbox.h {
            image::imageops::rotate270(&c)
        } else if d.misaligned {
            image::imageops::rotate90(&c)
        } else {
            c
        });
    }
    let embeddings = if crops.is_empty() {
        Vec::new()
    } else {
        encoder.encode_concept(&crops, rule.concept)?
    };
    let mut it = embeddings.iter();
    for d in dets.iter_mut().flatten() {
        if let Some(e) = it.next() {
            d.emb = e.slice(rule.concept);
        }
    }
    Ok(embeddings)
}

/// Per row: the concept rule and the two-cluster split, on the items that stand like their
/// row (a misaligned item is reported as that, never also as misplaced or rearranged).
fn judge_rows(
    dets: &mut [Vec<Det>],
    embeddings: &[ConceptEmbedding],
    rule: &Rule,
    refs: Vec<f64>,
) -> Vec<Judged> {
    let mut out = Vec::with_capacity(dets.len());
    let mut k0 = 0;
    for (row, reference) in dets.iter_mut().zip(refs) {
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
        let split = if v.len() >= 4 {
            two_clusters(&v, rule.metric).map(|s| {
                let mut s = s.floored(rule.floor);
                s.minority = s.minority.iter().map(|&k| judged[k]).collect();
                s.majority = s.majority.iter().map(|&k| judged[k]).collect();
                s
            })
        } else {
            None
        };
        out.push(Judged {
            report,
            note,
            split,
            reference,
        });
    }
    out
}

/// Flags of the rules that run: misaligned, then misplaced (it needs no other row), then
/// rearranged (its ties look at the other rows' centroids without the misplaced items).
fn flag_rows(dets: &mut [Vec<Det>], judged: &mut [Judged], rules: &Rules) {
    let appearance = rules.has(DetectionRule::AppearanceOutlier);
    for (row, j) in dets.iter_mut().zip(judged.iter()) {
        for d in row.iter_mut().filter(|d| d.misaligned) {
            d.flagged = Some(DetectionRule::AspectOutlier);
        }
        if let Some(r) = j.report.as_ref().filter(|_| appearance) {
            for &k in &r.flagged {
                if let Some(d) = row.get_mut(k)
                    && d.flagged.is_none()
                {
                    d.flagged = Some(DetectionRule::AppearanceOutlier);
                }
            }
        }
    }
    let Some((ratio, min_items)) = rules.clusters else {
        return;
    };
    for ri in 0..dets.len() {
        let Some(mut split) = judged[ri].split.clone() else {
            continue;
        };
        if !split.is_rearranged_by(ratio, min_items) {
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
            judged[ri].split = Some(split.clone());
        }
        for d in dets[ri].iter_mut() {
            if d.flagged == Some(DetectionRule::AppearanceOutlier) {
                d.flagged = None;
            }
        }
        for &k in &split.minority {
            if let Some(d) = dets[ri].get_mut(k)
                && d.flagged.is_none()
            {
                d.flagged = Some(DetectionRule::TwoClusters);
            }
        }
    }
}

/// Where a flagged item belongs: `(row index, distance, limit)` of the nearest row centroid
/// within reach.
fn belongs(
    d: &Det,
    ri: usize,
    kind: DetectionRule,
    cents: &[Option<(Vec<f64>, f64)>],
    floor: f64,
) -> Option<(usize, f64, f64)> {
    let own = cents[ri].as_ref().map(|(c, _)| dist_to(&d.emb, c));
    (0..cents.len())
        .filter(|&o| o != ri || kind == DetectionRule::AspectOutlier)
        .filter_map(|o| {
            let (c, spread) = cents[o].as_ref()?;
            let dd = dist_to(&d.emb, c);
            let limit = BELONGS_RATIO * spread.max(floor);
            let closer = o == ri || own.is_none_or(|own| dd < own);
            (dd <= limit && closer).then_some((o, dd, limit))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// Why an item was flagged, in words.
fn reason(
    d: &Det,
    kind: DetectionRule,
    row: &str,
    j: &Judged,
    rules: &Rules,
    place: &str,
) -> String {
    let name = d
        .item
        .clone()
        .unwrap_or_else(|| "an unlisted product".into());
    match kind {
        DetectionRule::AspectOutlier => format!(
            "{name} in slot {} is {}x{} px (w/h {:.2}), the row's median w/h is {:.2} \
             (limit x{:.1}): not standing like its row{place}",
            d.slot,
            d.bbox.w,
            d.bbox.h,
            d.aspect,
            j.reference,
            rules.factor.unwrap_or(MISALIGNED_FACTOR),
        ),
        DetectionRule::AppearanceOutlier => format!(
            "{name}'s appearance is an outlier in row {row} (score {:.3} > threshold {:.3}){place}",
            d.score,
            j.report.as_ref().map_or(0.0, |r| r.threshold)
        ),
        DetectionRule::TwoClusters => {
            let s = j.split.as_ref();
            format!(
                "row {row} splits into two appearance clusters ({} + {} items, between/within \
                 distance {:.1} > {:.1}); {name} is in the minority{place}",
                s.map_or(0, |s| s.majority.len()),
                s.map_or(0, |s| s.minority.len()),
                s.map_or(0.0, |s| s.ratio),
                rules.clusters.map_or(REARRANGED_RATIO, |c| c.0),
            )
        }
        DetectionRule::EmptyRow | DetectionRule::Gaps => String::new(),
    }
}

/// The anomalies (with `belongs_to` and reasons) and the per-row results.
fn report(
    rows: &[ShelfRow],
    dets: &[Vec<Det>],
    judged: &[Judged],
    rules: &Rules,
) -> (Vec<RowPerception>, Vec<Anomaly>) {
    let cents: Vec<Option<(Vec<f64>, f64)>> = dets.iter().map(|r| row_centroid(r)).collect();
    let spreads: Vec<f64> = cents
        .iter()
        .flatten()
        .map(|(_, s)| *s)
        .filter(|s| *s > 0.0)
        .collect();
    let floor = median(&spreads).unwrap_or(0.0);
    let mut anomalies = Vec::new();
    let mut rows_out = Vec::with_capacity(rows.len());
    for (ri, (row, row_dets)) in rows.iter().zip(dets).enumerate() {
        let j = &judged[ri];
        if row_dets.is_empty() && rules.has(DetectionRule::EmptyRow) {
            let listed = row.records.iter().flatten().count();
            anomalies.push(Anomaly {
                kind: rules.name(DetectionRule::EmptyRow),
                row: row.id.clone(),
                slot: 0,
                item: None,
                score: 0.0,
                belongs_to: None,
                reason: format!(
                    "no product detected on row {} ({} slots; the records list {listed} items)",
                    row.id,
                    row.records.len()
                ),
                empty_slots: None,
            });
        }
        for d in row_dets {
            let Some(kind) = d.flagged else { continue };
            let b = belongs(d, ri, kind, &cents, floor);
            let place = match &b {
                Some((o, dd, limit)) => format!(
                    "; nearest row {} (distance {dd:.3} <= {limit:.3})",
                    rows[*o].id
                ),
                None => "; no row's items are close enough".into(),
            };
            anomalies.push(Anomaly {
                kind: rules.name(kind),
                row: row.id.clone(),
                slot: d.slot,
                item: d.item.clone(),
                score: match kind {
                    DetectionRule::AspectOutlier => d.aspect / j.reference.max(1e-9),
                    DetectionRule::TwoClusters => j.split.as_ref().map_or(0.0, |s| s.ratio),
                    _ => d.score,
                },
                belongs_to: b.map(|(o, _, _)| rows[o].id.clone()),
                reason: reason(d, kind, &row.id, j, rules, &place),
                empty_slots: None,
            });
        }
        rows_out.push(RowPerception {
            row: row.id.clone(),
            items: row_dets.iter().filter_map(|d| d.item.clone()).collect(),
            report: j.report.clone(),
            note: j.note.clone(),
            boxes: row_dets
                .iter()
                .map(|d| DetectedItem {
                    slot: d.slot,
                    item: d.item.clone(),
                    bbox: d.bbox,
                    aspect: d.aspect,
                    score: d.score,
                    flagged: d.flagged.map(|k| rules.name(k)),
                    upright: d.flagged != Some(DetectionRule::AspectOutlier),
                    embedding: d.emb.clone(),
                })
                .collect(),
            clusters: j.split.clone(),
            geometry: row.geometry,
        });
    }
    (rows_out, anomalies)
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

/// The gaps rule: every run of at least `k` slots without a detected box between two
/// detected products of a row, one anomaly per run (its first slot, no item, the run's length
/// as score and `empty_slots`), after the row's other anomalies.
fn with_gaps(
    anomalies: Vec<Anomaly>,
    rows: &[ShelfRow],
    dets: &[Vec<Det>],
    k: usize,
    name: &str,
) -> Vec<Anomaly> {
    let mut by_row: Vec<Vec<Anomaly>> = vec![Vec::new(); rows.len()];
    let mut rest = Vec::new();
    for a in anomalies {
        match rows.iter().position(|r| r.id == a.row) {
            Some(i) => by_row[i].push(a),
            None => rest.push(a),
        }
    }
    for (ri, (row, row_dets)) in rows.iter().zip(dets).enumerate() {
        for w in row_dets.windows(2) {
            let (a, b) = (w[0].slot, w[1].slot);
            let empty = b.saturating_sub(a + 1);
            if empty < k {
                continue;
            }
            by_row[ri].push(Anomaly {
                kind: name.to_string(),
                row: row.id.clone(),
                slot: a + 1,
                item: None,
                score: empty as f64,
                belongs_to: None,
                reason: format!(
                    "row {}: slots {}-{} are empty between two products ({empty} >= {k} empty \
                     slots)",
                    row.id,
                    a + 1,
                    b - 1
                ),
                empty_slots: Some(empty),
            });
        }
    }
    by_row.into_iter().flatten().chain(rest).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::JointHistogram;

    /// Grey packages in the given slots of one 8-slot row (`red`: that slot's is red).
    fn shelf(slots: &[usize], red: Option<usize>) -> (RgbImage, Vec<(usize, BBox)>) {
        let mut img = RgbImage::from_pixel(400, 60, image::Rgb([255, 255, 255]));
        let boxes: Vec<(usize, BBox)> = slots
            .iter()
            .map(|&s| {
                let b = BBox {
                    x: 5 + 45 * s as u32,
                    y: 10,
                    w: 30,
                    h: 40,
                };
                (s, b)
            })
            .collect();
        for (s, b) in &boxes {
            let c = if Some(*s) == red {
                [200, 20, 20]
            } else {
                [90, 90, 90]
            };
            for y in b.y..b.y + b.h {
                for x in b.x..b.x + b.w {
                    img.put_pixel(x, y, image::Rgb(c));
                }
            }
        }
        (img, boxes)
    }

    fn run(slots: &[usize], red: Option<usize>, d: &[Detection]) -> Vec<Anomaly> {
        let (img, boxes) = shelf(slots, red);
        let rows = [ShelfRow {
            id: "r".into(),
            geometry: None,
            records: vec![None; 8],
        }];
        let rule = Rule {
            max_flags: Some(1),
            ..Rule::default()
        };
        scan(
            &img,
            &rows,
            Boxes::Given(&[boxes]),
            &JointHistogram::default(),
            &rule,
            d,
        )
        .unwrap()
        .anomalies
    }

    #[test]
    fn the_gaps_rule_flags_runs_of_empty_slots_between_products() {
        let gaps = [Detection::new("gap", RuleSpec::Gaps { min_empty: 2 })];
        // slots 2-3 empty between products, slot 6 alone, slot 7 at the end
        let a = run(&[0, 1, 4, 5, 7], None, &gaps);
        assert_eq!(a.len(), 1, "{a:?}");
        assert_eq!(
            (a[0].kind.as_str(), a[0].slot, a[0].empty_slots),
            ("gap", 2, Some(2))
        );
        assert_eq!(a[0].item, None);
        let wide = [Detection::new("gap", RuleSpec::Gaps { min_empty: 3 })];
        assert!(run(&[0, 1, 4, 5, 7], None, &wide).is_empty());
        assert_eq!(run(&[0, 4], None, &gaps)[0].empty_slots, Some(3));
    }

    #[test]
    fn only_the_listed_rules_run_and_report_under_their_names() {
        let (slots, red) = (&[0, 1, 2, 3, 4][..], Some(2));
        let all = run(slots, red, &paper_detections());
        assert_eq!(all.len(), 1, "{all:?}");
        assert_eq!((all[0].kind.as_str(), all[0].slot), ("misplaced", 2));
        let renamed = [Detection::new("odd-one-out", RuleSpec::AppearanceOutlier)];
        assert_eq!(run(slots, red, &renamed)[0].kind, "odd-one-out");
        let none = [Detection::new("gap", RuleSpec::Gaps { min_empty: 1 })];
        assert!(run(slots, red, &none).is_empty());
    }
}
