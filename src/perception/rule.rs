//! The decision rules of a row: which outlier algorithm, distance, concept slice, whisker and
//! flag limit ([`Rule`]), and applying one to a row's embeddings.
//!
//! May depend on: (inside perception) encoder, outlier; external crates serde.

use serde::{Deserialize, Serialize};

use super::encoder::{Concept, ConceptEmbedding};
use super::outlier::{
    agglomerative, boxplot_whisker, global_threshold, knn_ratio_floor, median_ratio, row_sums,
    GlobalStat, Linkage, Metric, OutlierError, OutlierReport,
};

/// Which outlier algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RuleKind {
    /// Row-wise sum of pairwise distances, boxplot rule (the paper's best).
    Boxplot,
    /// Median distance to the others, top item flagged above `whisker` x the row median
    /// (shelfbot's rule; `whisker` is the ratio).
    MedianRatio,
    /// Mean distance to the nearest half of the others, top item flagged above `whisker` x
    /// the row median (shelfbot's k-NN rule; `whisker` is the ratio).
    KnnRatio,
    /// One global distance threshold (`whisker` is the threshold, in distance units): the
    /// top item is flagged when its score ([`super::outlier::global_scores`]) exceeds it.
    Global {
        /// Nearest-neighbour, k-NN or mean distance to the row.
        stat: GlobalStat,
    },
    /// Agglomerative clustering, minority cluster.
    Agglomerative {
        /// Linkage.
        linkage: Linkage,
    },
}

/// A decision rule: algorithm, distance, concept slice, whisker and flag limit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rule {
    /// Algorithm.
    pub kind: RuleKind,
    /// Distance.
    pub metric: Metric,
    /// Which concept slice of the embeddings.
    pub concept: Concept,
    /// Boxplot whisker (1.5 = Tukey/paper); calibrated values come from `perception eval`.
    pub whisker: f64,
    /// Keep at most this many flags (highest scores first); `None` keeps all.
    pub max_flags: Option<usize>,
    /// Noise floor of the k-NN ratio rule ([`super::outlier::knn_ratio_floor`]): the row's
    /// median score counts as at least this distance. 0 (the default) keeps the rule
    /// scale-free; the other rules ignore it.
    #[serde(default)]
    pub floor: f64,
}

impl Default for Rule {
    /// The paper's rule: colour features, Euclidean, boxplot at 1.5 IQR, all flags kept.
    fn default() -> Self {
        Rule {
            kind: RuleKind::Boxplot,
            metric: Metric::Euclidean,
            concept: Concept::Colour,
            whisker: 1.5,
            max_flags: None,
            floor: 0.0,
        }
    }
}

impl Rule {
    /// Applies the rule to one row's embeddings.
    pub fn apply(&self, row: &[ConceptEmbedding]) -> Result<OutlierReport, OutlierError> {
        let v: Vec<Vec<f32>> = row.iter().map(|e| e.slice(self.concept)).collect();
        let mut r = match self.kind {
            RuleKind::Boxplot => boxplot_whisker(&row_sums(&v, self.metric)?, self.whisker)?,
            RuleKind::MedianRatio => median_ratio(&v, self.metric, self.whisker)?,
            RuleKind::KnnRatio => knn_ratio_floor(&v, self.metric, self.whisker, self.floor)?,
            RuleKind::Global { stat } => global_threshold(&v, self.metric, stat, self.whisker)?,
            RuleKind::Agglomerative { linkage } => {
                agglomerative(&v, self.metric, linkage, self.whisker)?
            }
        };
        if let Some(m) = self.max_flags {
            r.flagged.truncate(m);
        }
        Ok(r)
    }
}
