//! The perception configuration `shelfbot run` uses: encoder, concept slice and decision rule,
//! with the rule's threshold frozen in a committed calibration file, the `--json` of a tuning
//! run `shelfbot perception eval --split train-holdout --calibrate-fa 0.05 --calibration none`
//! (see `docs/perception.md` and `models/README.md`):
//! - `models/perception-calibration.json`: tuned on the Grocery Store photos' `train-holdout`
//!   (every encoder and rule of the table; `perception eval`'s default frozen file);
//! - `models/perception-calibration-grozi.json`: tuned on the GroZi shelf crops' `train-holdout`
//!   (a third of each shared product's crops) for <= 4 % false alarms: **the pipeline's
//!   threshold**, since the robot looks at shelves, whose facings vary much less than hand-held
//!   photos. 4 %, not 5 %, is the margin for products whose facings vary more than the tuning
//!   products' (measured over random splits of the products, `docs/perception.md`).
//!
//! The pipeline's file is compiled in: the pipeline reads no threshold at run time, and no
//! evaluation re-calibrates it.
//!
//! May depend on: (inside perception) encoder, error, outlier, rule, mod.rs; external crates
//! serde_json.

use std::path::PathBuf;

use super::encoder::{Concept, ConceptEncoder};
use super::error::PerceptionError;
use super::outlier::{GlobalStat, Metric};
use super::rule::{Rule, RuleKind};

/// The calibration file's name in the models folder.
pub const CALIBRATION_FILE: &str = "perception-calibration.json";

/// The pipeline's calibration file's name in the models folder.
pub const PIPELINE_CALIBRATION_FILE: &str = "perception-calibration-grozi.json";

/// The pipeline's committed calibration file (frozen thresholds, tuned on shelf crops).
pub const FROZEN_CALIBRATION: &str = include_str!("../../models/perception-calibration-grozi.json");

/// The pipeline's encoder.
pub const PIPELINE_ENCODER: &str = "efficientnet-lite0";
/// The pipeline's concept slice.
pub const PIPELINE_CONCEPT: Concept = Concept::Both;
/// The pipeline's decision rule statistic (one global threshold).
pub const PIPELINE_STAT: GlobalStat = GlobalStat::Nn;
/// The pipeline's noise floor, used by the rearranged rule ([`super::anomaly_types::TwoClusters::floored`]):
/// the within-cluster spread counts as at least 0.3, about the nearest-neighbour distance
/// between facings of one rendered product in the `both` slice (0.12-0.45), so that two
/// clusters of pixel noise and size jitter in a clean row are not "4 times apart". The global
/// rule ignores it.
pub const PIPELINE_FLOOR: f64 = 0.3;

/// What perception runs with.
#[derive(Debug, Clone, PartialEq)]
pub struct PerceptionConfig {
    /// Encoder name (see [`super::ENCODERS`]).
    pub encoder: String,
    /// Folder with the weights.
    pub models: PathBuf,
    /// The concept outlier rule (misplaced), with its frozen threshold.
    pub rule: Rule,
    /// The dataset folder and split the threshold was tuned on.
    pub calibrated_on: String,
}

/// The frozen threshold of `key` (`model/concept/rule`) in the pipeline's
/// [`FROZEN_CALIBRATION`].
pub fn frozen_threshold(key: &str) -> Result<f64, PerceptionError> {
    let j: serde_json::Value = serde_json::from_str(FROZEN_CALIBRATION)
        .map_err(|e| PerceptionError::Model(format!("{PIPELINE_CALIBRATION_FILE}: {e}")))?;
    j["calibration"][key].as_f64().ok_or_else(|| {
        PerceptionError::Model(format!("{PIPELINE_CALIBRATION_FILE}: no threshold `{key}`"))
    })
}

/// `<dataset folder name> <split>` of the pipeline's calibration, e.g.
/// `products train-holdout` (the GroZi crops).
fn frozen_split() -> String {
    let j = serde_json::from_str::<serde_json::Value>(FROZEN_CALIBRATION).unwrap_or_default();
    let split = j["calibrated_on"].as_str().unwrap_or("?");
    match j["data"].as_str().filter(|d| !d.is_empty()) {
        Some(d) => format!("{d} {split}"),
        None => split.to_string(),
    }
}

impl PerceptionConfig {
    /// The configuration of `shelfbot run`: [`PIPELINE_ENCODER`], [`PIPELINE_CONCEPT`], the
    /// global [`PIPELINE_STAT`] rule at its frozen threshold, Euclidean, at most one flag.
    ///
    /// ```
    /// use shelfbot::perception::config::PerceptionConfig;
    /// let c = PerceptionConfig::pipeline();
    /// assert_eq!(c.encoder, "efficientnet-lite0");
    /// assert_eq!(c.rule.max_flags, Some(1));
    /// assert!(c.rule.whisker > 0.0);
    /// ```
    pub fn pipeline() -> Self {
        let key = format!(
            "{PIPELINE_ENCODER}/{}/global-{}",
            PIPELINE_CONCEPT.name(),
            PIPELINE_STAT.name()
        );
        // The file is compiled in and checked by a test; a missing key cannot reach a release.
        let threshold = frozen_threshold(&key).unwrap_or(f64::INFINITY);
        PerceptionConfig {
            encoder: PIPELINE_ENCODER.into(),
            models: default_models_dir(),
            rule: Rule {
                kind: RuleKind::Global {
                    stat: PIPELINE_STAT,
                },
                metric: Metric::Euclidean,
                concept: PIPELINE_CONCEPT,
                whisker: threshold,
                max_flags: Some(1),
                floor: PIPELINE_FLOOR,
            },
            calibrated_on: frozen_split(),
        }
    }

    /// The rule in words, e.g. `global-knn (mixed, threshold 0.5432, frozen from train-holdout)`.
    pub fn describe_rule(&self) -> String {
        let kind = match self.rule.kind {
            RuleKind::Global { stat } => format!("global-{}", stat.name()),
            RuleKind::Boxplot => "boxplot".into(),
            RuleKind::MedianRatio => "median-ratio".into(),
            RuleKind::KnnRatio => "knn-ratio".into(),
            RuleKind::Agglomerative { .. } => "agglomerative".into(),
        };
        format!(
            "{kind} ({}, threshold {:.4}, frozen from {})",
            self.rule.concept.name(),
            self.rule.whisker,
            self.calibrated_on
        )
    }

    /// Loads the encoder.
    pub fn load_encoder(&self) -> Result<Box<dyn ConceptEncoder>, PerceptionError> {
        super::load_encoder(&self.encoder, &self.models)
    }
}

/// The committed weights folder of this crate.
pub fn default_models_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_frozen_file_holds_the_pipeline_threshold() {
        let c = PerceptionConfig::pipeline();
        assert!(c.rule.whisker.is_finite() && c.rule.whisker > 0.0);
        assert!(
            c.calibrated_on.ends_with("train-holdout"),
            "{}",
            c.calibrated_on
        );
        assert!(frozen_threshold("no/such/key").is_err());
    }
}
