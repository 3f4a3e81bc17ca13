//! Row-wise anomaly detection on a shelf image: localise, crop, encode, apply the outlier rule.
//!
//! May depend on: (inside perception) detector, encoder, error, localise, onnx_detect, outlier,
//! rule, scan, shelf; external crates image, serde, tracing.

use image::RgbImage;
use serde::{Deserialize, Serialize};

use super::encoder::{check_nonempty, ConceptEncoder};
use super::error::PerceptionError;
use super::localise::{classical_detect, ClassicalParams};
#[cfg(feature = "onnx")]
use super::onnx_detect::OnnxDetector;
use super::outlier::OutlierReport;
pub use super::rule::{Rule, RuleKind};
use super::scan::{paper_detections, scan, AssignedBoxes, Boxes, RowPerception, ShelfRow};
pub use super::shelf::crop;
use super::shelf::{BBox, RowGt};

/// A box with an id (ground truth ids, or `r{row}s{slot}` for detected boxes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ItemBox {
    /// Item id.
    pub id: String,
    /// Box.
    pub bbox: BBox,
}

/// Where the products are.
///
/// ```
/// use shelfbot::perception::{
///     detect_row_anomalies, render_shelf, Appearance, ColourHistogram, Localisation, RowSpec,
///     Rule, ShelfSpec, SlotSpec,
/// };
/// let slot = |i: usize, colour| SlotSpec {
///     item_id: format!("c{i}"),
///     appearance: Appearance::Procedural { group: format!("{colour:?}"), colour },
/// };
/// let slots = (0..6)
///     .map(|i| slot(i, if i == 4 { [30, 90, 200] } else { [200, 30, 30] }))
///     .collect();
/// let shelf = render_shelf(&ShelfSpec::new(vec![RowSpec { slots }])).unwrap();
/// let mut locs = vec![Localisation::from_rows(&shelf.rows), Localisation::Classical];
/// #[cfg(feature = "onnx")]
/// locs.push(Localisation::Onnx {
///     model: shelfbot::perception::onnx_detect::default_model_path(),
/// });
/// for loc in locs {
///     let rows =
///         detect_row_anomalies(&shelf.image, &loc, &ColourHistogram::default(), &Rule::default())
///             .unwrap();
///     assert_eq!(rows[0].flagged, vec![4], "{loc:?}");
/// }
/// ```
#[derive(Debug, Clone)]
pub enum Localisation {
    /// Known boxes, row by row (e.g. from the renderer).
    GroundTruth(Vec<Vec<ItemBox>>),
    /// The classical detector ([`classical_detect`]).
    Classical,
    /// The ONNX objectness detector ([`OnnxDetector`]) with the model file at `model` (e.g.
    /// [`super::onnx_detect::default_model_path`]); loaded once per process and file version
    /// ([`OnnxDetector::shared`]). Feature `onnx`.
    #[cfg(feature = "onnx")]
    Onnx {
        /// The `.onnx` file.
        model: std::path::PathBuf,
    },
    /// The product detector for real photos ([`super::centernet::CenterNetDetector`]) with
    /// the head at `model`; loaded once per process and file version.
    CenterNet {
        /// The head's `.safetensors` file.
        model: std::path::PathBuf,
    },
}

impl Localisation {
    /// The localisation that runs `detector` (errors only for `onnx` in a build without the
    /// `onnx` feature).
    pub fn from_detector(detector: &super::detector::Detector) -> Result<Self, PerceptionError> {
        use super::detector::Detector;
        match detector {
            Detector::Classical => Ok(Localisation::Classical),
            #[cfg(feature = "onnx")]
            Detector::Onnx { model } => Ok(Localisation::Onnx {
                model: model.clone(),
            }),
            #[cfg(not(feature = "onnx"))]
            Detector::Onnx { .. } => Err(super::detector::onnx_disabled()),
            Detector::CenterNet { model } => Ok(Localisation::CenterNet {
                model: model.clone(),
            }),
        }
    }

    /// Ground truth from a rendered shelf.
    pub fn from_rows(rows: &[RowGt]) -> Self {
        Localisation::GroundTruth(item_boxes(rows))
    }
}

/// A rendered shelf's ground-truth boxes as [`ItemBox`]es, row by row.
pub fn item_boxes(rows: &[RowGt]) -> Vec<Vec<ItemBox>> {
    rows.iter()
        .map(|r| {
            r.boxes
                .iter()
                .map(|b| ItemBox {
                    id: b.item_id.clone(),
                    bbox: b.bbox,
                })
                .collect()
        })
        .collect()
}

/// One item's verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ItemResult {
    /// Item id.
    pub id: String,
    /// Box.
    pub bbox: BBox,
    /// Outlier score (higher = more out of context); 0 when the row was not judged.
    pub score: f64,
    /// The rule's concept slice of the item's embedding (empty when the row was not
    /// encoded); not serialised.
    #[serde(skip)]
    pub embedding: Vec<f32>,
}

/// Whether a row could be judged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "status")]
pub enum RowStatus {
    /// The rule ran.
    Judged,
    /// Too few items for the rule: nothing flagged, not an error.
    NotEnoughItems {
        /// Items in the row.
        found: usize,
        /// Items the rule needs.
        needed: usize,
    },
}

/// One row's verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RowResult {
    /// Row index, top first.
    pub row: usize,
    /// Items, left to right.
    pub items: Vec<ItemResult>,
    /// Indices into `items` of the flagged ones, highest score first.
    pub flagged: Vec<usize>,
    /// Judged or not enough items.
    pub status: RowStatus,
    /// The rule's full report (scores, quartiles, threshold) when judged.
    pub report: Option<OutlierReport>,
}

impl RowResult {
    /// Ids of the flagged items.
    pub fn flagged_ids(&self) -> Vec<&str> {
        self.flagged
            .iter()
            .filter_map(|&i| self.items.get(i).map(|it| it.id.as_str()))
            .collect()
    }
}

/// Detected boxes with ids `r{row}s{slot}`.
fn detected_items(rows: Vec<Vec<BBox>>) -> Vec<Vec<ItemBox>> {
    rows.into_iter()
        .enumerate()
        .map(|(r, boxes)| {
            boxes
                .into_iter()
                .enumerate()
                .map(|(s, bbox)| ItemBox {
                    id: format!("r{r}s{s}"),
                    bbox,
                })
                .collect()
        })
        .collect()
}

/// The rows of a [`Localisation`] for [`scan`]: one row per localised row (ids `row0`,
/// `row1`, ...), slot `k` = the row's `k`-th box, the records = the boxes' ids.
pub fn localised_rows(
    image: &RgbImage,
    localisation: &Localisation,
) -> Result<(Vec<ShelfRow>, AssignedBoxes), PerceptionError> {
    check_nonempty(image)?;
    let rows: Vec<Vec<ItemBox>> = match localisation {
        Localisation::GroundTruth(rows) => rows.clone(),
        Localisation::Classical => {
            detected_items(classical_detect(image, &ClassicalParams::default())?)
        }
        #[cfg(feature = "onnx")]
        Localisation::Onnx { model } => detected_items(OnnxDetector::shared(model)?.detect(image)?),
        Localisation::CenterNet { model } => detected_items(
            super::detector::Detector::CenterNet {
                model: model.clone(),
            }
            .detect(image)?,
        ),
    };
    let shelf_rows = rows
        .iter()
        .enumerate()
        .map(|(r, boxes)| ShelfRow {
            id: format!("row{r}"),
            geometry: None,
            records: boxes.iter().map(|b| Some(b.id.clone())).collect(),
        })
        .collect();
    let given = rows
        .iter()
        .map(|boxes| boxes.iter().enumerate().map(|(s, b)| (s, b.bbox)).collect())
        .collect();
    Ok((shelf_rows, given))
}

/// One row of [`scan`]'s observation as a [`RowResult`]: every flagged box (any anomaly
/// type), highest score first.
pub fn row_result(r: usize, row: RowPerception) -> RowResult {
    let items: Vec<ItemResult> = row
        .boxes
        .iter()
        .map(|b| ItemResult {
            id: b.item.clone().unwrap_or_else(|| format!("r{r}s{}", b.slot)),
            bbox: b.bbox,
            score: b.score,
            embedding: b.embedding.clone(),
        })
        .collect();
    let mut flagged: Vec<usize> = (0..row.boxes.len())
        .filter(|&k| row.boxes[k].flagged.is_some())
        .collect();
    flagged.sort_by(|&a, &b| row.boxes[b].score.total_cmp(&row.boxes[a].score));
    let status = match (&row.report, row.boxes.len()) {
        (None, n) if n < 3 => RowStatus::NotEnoughItems {
            found: n,
            needed: 3,
        },
        _ => RowStatus::Judged,
    };
    RowResult {
        row: r,
        items,
        flagged,
        status,
        report: row.report,
    }
}

/// Localises products and [`scan`]s the image (the one perception path), one result per
/// localised row.
///
/// Errors: an empty image, a box outside the image, an encoder failure. A row with fewer
/// items than the rule needs is an explicit [`RowStatus::NotEnoughItems`] result.
pub fn detect_row_anomalies(
    image: &RgbImage,
    localisation: &Localisation,
    encoder: &dyn ConceptEncoder,
    rule: &Rule,
) -> Result<Vec<RowResult>, PerceptionError> {
    let (rows, given) = localised_rows(image, localisation)?;
    let seen = scan(
        image,
        &rows,
        Boxes::Given(&given),
        encoder,
        rule,
        &paper_detections(),
    )?;
    tracing::debug!(anomalies = seen.anomalies.len(), "image scanned");
    Ok(seen
        .rows
        .into_iter()
        .enumerate()
        .map(|(r, row)| row_result(r, row))
        .collect())
}
