//! The pipeline's entry point: render a scenario's shelf rows and detect on that image.
//!
//! May depend on: (inside perception) mod.rs, config, detect, error, shelf; external crates
//! image, tracing.

use std::path::PathBuf;

use image::RgbImage;

use super::detect::{detect_row_anomalies, ItemBox, Localisation, RowResult, Rule};
use super::error::PerceptionError;
use super::shelf::{render_shelf, Appearance, RowGt, RowSpec, ShelfSpec, SlotSpec};
use super::{load_encoder, ConceptEncoder};

/// One item on a scenario shelf row, as the scenario describes its look.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneItem {
    /// Item id.
    pub id: String,
    /// Product group (picks the procedural package pattern).
    pub group: String,
    /// Package colour.
    pub colour: [u8; 3],
    /// Grocery Store class name: rendered from the dataset photo when the dataset is found.
    pub class: Option<String>,
}

/// How products are localised in the rendered image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SceneLocalisation {
    /// The renderer's boxes.
    #[default]
    GroundTruth,
    /// The classical detector; detected boxes take the id of the ground-truth box they overlap
    /// most (IoU >= 0.5), else `r{row}s{slot}`.
    Classical,
}

/// Options for [`perceive_scene`].
#[derive(Debug, Clone)]
pub struct SceneOptions {
    /// Render seed.
    pub seed: u64,
    /// Dataset folder for `class` appearances (`None`: procedural packages only).
    pub data: Option<PathBuf>,
    /// Encoder name (see [`super::ENCODERS`]); falls back to the colour histogram when the
    /// weights cannot be loaded.
    pub encoder: String,
    /// Folder with the weights.
    pub models: PathBuf,
    /// The decision rule.
    pub rule: Rule,
    /// Localisation.
    pub localisation: SceneLocalisation,
}

/// The calibrated k-NN ratio of `vit-cm-dwt-bow/colour` on `train-holdout` (500 clean rows,
/// seed 1, noise floor [`PIPELINE_FLOOR`]; `docs/perception-eval-train-holdout-floor.json`,
/// key `vit-cm-dwt-bow/colour/knn-ratio`).
pub const PIPELINE_RATIO: f64 = 2.30;

/// The pipeline rule's noise floor: the row's median k-NN score counts as at least 0.1 (the
/// colour-word slice has unit norm, so distances lie in `[0, sqrt 2]`). Photos never reach
/// it (the lowest median on 500 clean `train-holdout` rows is 0.097, and the calibrated
/// ratio is the same with and without it); rendered rows of identical packages, whose
/// distances are pixel noise (0.02-0.08), do.
pub const PIPELINE_FLOOR: f64 = 0.1;

/// The committed weights folder of this crate (it lives in [`super::config`]).
pub use super::config::default_models_dir;

/// The rule the pipeline uses: [`super::config::PerceptionConfig::pipeline`]'s (the pretrained
/// EfficientNet-Lite0 content with half-weighted joint colour histogram, one global k-NN
/// distance threshold frozen in `models/perception-calibration.json`, at most one flag).
///
/// ```
/// use shelfbot::perception::{scene::pipeline_rule, RuleKind};
/// let r = pipeline_rule();
/// assert!(matches!(r.kind, RuleKind::Global { .. }));
/// assert_eq!(r.max_flags, Some(1));
/// ```
pub fn pipeline_rule() -> Rule {
    super::config::PerceptionConfig::pipeline().rule
}

impl Default for SceneOptions {
    fn default() -> Self {
        let data = std::env::var_os("SHELFBOT_DATA")
            .map(PathBuf::from)
            .or_else(|| {
                let p = PathBuf::from(concat!(
                    env!("CARGO_MANIFEST_DIR"),
                    "/../shared/data/grocery"
                ));
                p.is_dir().then_some(p)
            });
        SceneOptions {
            seed: 1,
            data,
            encoder: super::config::PIPELINE_ENCODER.into(),
            models: default_models_dir(),
            rule: pipeline_rule(),
            localisation: SceneLocalisation::GroundTruth,
        }
    }
}

/// What [`perceive_scene`] saw.
#[derive(Debug, Clone)]
pub struct ScenePerception {
    /// The rendered shelf.
    pub image: RgbImage,
    /// Ground-truth boxes, row by row.
    pub ground_truth: Vec<RowGt>,
    /// One result per input row (same order).
    pub rows: Vec<RowResult>,
    /// The encoder that ran.
    pub encoder: String,
}

/// Renders `rows` (top first, each left to right, empty slots left out) and runs row-wise
/// anomaly detection on the image.
pub fn perceive_scene(
    rows: &[Vec<SceneItem>],
    opts: &SceneOptions,
) -> Result<ScenePerception, PerceptionError> {
    let spec_rows: Vec<RowSpec> = rows
        .iter()
        .map(|r| RowSpec {
            slots: r
                .iter()
                .map(|it| SlotSpec {
                    item_id: it.id.clone(),
                    appearance: Appearance::photo_or_drawn(
                        it.class.as_deref(),
                        opts.data.as_deref(),
                        &it.group,
                        it.colour,
                    ),
                })
                .collect(),
        })
        .collect();
    let mut spec = ShelfSpec::new(spec_rows);
    spec.seed = opts.seed;
    let shelf = render_shelf(&spec)?;
    let encoder: Box<dyn ConceptEncoder> = match load_encoder(&opts.encoder, &opts.models) {
        Ok(e) => e,
        Err(e) => {
            tracing::warn!("encoder {}: {e}; using the colour histogram", opts.encoder);
            load_encoder("colour-histogram", &opts.models)?
        }
    };
    let gt = Localisation::from_rows(&shelf.rows);
    let results = match opts.localisation {
        SceneLocalisation::GroundTruth => {
            detect_row_anomalies(&shelf.image, &gt, encoder.as_ref(), &opts.rule)?
        }
        SceneLocalisation::Classical => {
            let mut det = detect_row_anomalies(
                &shelf.image,
                &Localisation::Classical,
                encoder.as_ref(),
                &opts.rule,
            )?;
            let all: Vec<&ItemBox> = match &gt {
                Localisation::GroundTruth(r) => r.iter().flatten().collect(),
                _ => Vec::new(),
            };
            for row in &mut det {
                for it in &mut row.items {
                    if let Some(b) = all
                        .iter()
                        .filter(|b| b.bbox.iou(&it.bbox) >= 0.5)
                        .max_by(|a, b| a.bbox.iou(&it.bbox).total_cmp(&b.bbox.iou(&it.bbox)))
                    {
                        it.id = b.id.clone();
                    }
                }
            }
            det
        }
    };
    Ok(ScenePerception {
        image: shelf.image,
        ground_truth: shelf.rows,
        rows: results,
        encoder: encoder.name().to_string(),
    })
}
