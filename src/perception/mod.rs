//! # perception: Co-AD anomaly detection
//!
//! Owns shelf rendering, product localisation (classical, the `centernet` detector for real
//! photos, and ONNX with the `onnx` feature; [`Detector`] picks one by name, all behind
//! [`detector::ProductDetector`]; Pascal VOC annotations and detector evaluation), the
//! `ConceptEncoder` trait and its encoders (colour histograms, ViT-AE, ViT-CM, ViT-CM-DWT, the colour-word pooling of [`bow`], and the
//! ImageNet-pretrained EfficientNet-Lite0 of [`efficientnet`]), the Haar DWT, the outlier
//! rules (row-wise pairwise-distance sum + boxplot rule, agglomerative clustering, shelfbot's
//! ratio and global-threshold rules; [`rule::Rule`] picks one), the one shelf scan
//! ([`scan::scan`]), the anomaly types, the pipeline's frozen configuration ([`config`]) and
//! evaluation.
//!
//! May depend on: no other module of the crate (image and ML crates only). It reports what it
//! found in its own types (rows, boxes, per-item scores, the flagged item); the pipeline turns
//! those into KB facts. Every file below states the files and crates it may use.
//!
//! The pipeline's entry points:
//! - [`shelf::render_shelf`]: a [`shelf::ShelfSpec`] (rows of slots with item ids and
//!   appearances) to an image with ground-truth boxes.
//! - [`detect::detect_row_anomalies`]: image + [`detect::Localisation`] (ground truth, the
//!   classical detector or, with the `onnx` feature, the ONNX detector of `onnx_detect`) + a
//!   [`encoder::ConceptEncoder`] + [`detect::Rule`] to one [`detect::RowResult`] per row.
//!
//! See `docs/perception.md` for the models, the evaluation protocol and measured results.

pub mod anomaly_types;
pub mod bow;
pub mod centernet;
pub mod centernet_train;
pub mod cli;
pub mod config;
pub mod dataset;
pub mod detect;
pub mod detector;
pub mod detector_cli;
pub mod detector_eval;
pub mod dwt;
pub mod efficientnet;
pub mod encoder;
pub mod error;
pub mod eval;
pub mod histogram;
pub mod localise;
#[cfg(feature = "onnx")]
pub mod onnx_detect;
pub mod outlier;
pub mod rule;
pub mod scan;
pub mod scene;
pub mod shared;
pub mod shelf;
pub mod train;
pub mod vit;
pub mod voc;

pub use detect::{detect_row_anomalies, Localisation, RowResult, Rule, RuleKind};
pub use detector::Detector;
pub use encoder::{Concept, ConceptEmbedding, ConceptEncoder};
pub use error::PerceptionError;
pub use histogram::{ColourHistogram, JointHistogram};
pub use scene::{perceive_scene, SceneItem, SceneLocalisation, SceneOptions, ScenePerception};
pub use shelf::{render_shelf, Appearance, BBox, RenderedShelf, RowSpec, ShelfSpec, SlotSpec};

/// Encoder names, in table order.
pub const ENCODERS: &[&str] = &[
    "colour-histogram",
    "joint-histogram",
    "vit-ae",
    "vit-cm",
    "vit-cm-dwt",
    "vit-cm-bow",
    "vit-cm-dwt-bow",
    "efficientnet-lite0",
    "efficientnet-lite0-uncentred",
];

/// A loaded encoder shared by every caller in this process (the pipeline's row scans load the
/// weights once): [`load_encoder`] on the first call for `(name, models)`, a clone of the
/// `Arc` afterwards.
pub fn shared_encoder(
    name: &str,
    models: &std::path::Path,
) -> Result<std::sync::Arc<dyn ConceptEncoder>, PerceptionError> {
    use std::collections::HashMap;
    use std::sync::{Arc, Mutex, OnceLock};
    type Cache = Mutex<HashMap<(String, std::path::PathBuf), Arc<dyn ConceptEncoder>>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let key = (name.to_string(), models.to_path_buf());
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(e) = cache.lock().ok().and_then(|c| c.get(&key).cloned()) {
        return Ok(e);
    }
    let e: Arc<dyn ConceptEncoder> = Arc::from(load_encoder(name, models)?);
    if let Ok(mut c) = cache.lock() {
        c.insert(key, e.clone());
    }
    Ok(e)
}

/// [`load_encoder`] with the input side of `efficientnet-lite0` (`None`: its default,
/// [`efficientnet::DEFAULT_SIZE`]); other encoders ignore `size`.
pub fn load_encoder_sized(
    name: &str,
    models: &std::path::Path,
    size: Option<u32>,
) -> Result<Box<dyn ConceptEncoder>, PerceptionError> {
    match (name, size) {
        ("efficientnet-lite0", Some(s)) => {
            Ok(Box::new(efficientnet::LiteEncoder::load(models, s)?))
        }
        ("efficientnet-lite0-uncentred", Some(s)) => {
            Ok(Box::new(efficientnet::LiteEncoder::load_uncentred(
                models,
                s,
                efficientnet::Lite0Impl::Direct,
                efficientnet::DEFAULT_BATCH,
            )?))
        }
        _ => load_encoder(name, models),
    }
}

/// An encoder by name: `colour-histogram` or `joint-histogram` (no weights);
/// `efficientnet-lite0` (`models/efficientnet-lite0.safetensors` and its content centre, see
/// [`efficientnet`]; `efficientnet-lite0-uncentred`: the same without the centre);
/// `vit-cm-bow` / `vit-cm-dwt-bow` (the ViT's weights and `models/<vit>.codebook.json`, see
/// [`bow`]); or `vit-ae` / `vit-cm` / `vit-cm-dwt`
/// loaded from `models/<name>.safetensors`.
pub fn load_encoder(
    name: &str,
    models: &std::path::Path,
) -> Result<Box<dyn ConceptEncoder>, PerceptionError> {
    match name {
        "colour-histogram" | "histogram" => Ok(Box::new(ColourHistogram::default())),
        "joint-histogram" => Ok(Box::new(JointHistogram::default())),
        "vit-ae" | "vit-cm" | "vit-cm-dwt" => Ok(Box::new(vit::VitEncoder::load(
            &models.join(format!("{name}.safetensors")),
        )?)),
        "efficientnet-lite0" => Ok(Box::new(efficientnet::LiteEncoder::load(
            models,
            efficientnet::DEFAULT_SIZE,
        )?)),
        "efficientnet-lite0-uncentred" => {
            load_encoder_sized(name, models, Some(efficientnet::DEFAULT_SIZE))
        }
        "vit-cm-bow" | "vit-cm-dwt-bow" => Ok(Box::new(bow::BowEncoder::load(
            models,
            name.trim_end_matches("-bow"),
        )?)),
        other => Err(PerceptionError::Model(format!(
            "unknown encoder `{other}` ({})",
            ENCODERS.join(", ")
        ))),
    }
}
