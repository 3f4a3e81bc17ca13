//! Outlier rules on per-item embeddings: the paper's row-wise sum of the pairwise distance
//! matrix, flagged by the boxplot rule (score above Q3 + 1.5 IQR).
//!
//! Quartiles use linear interpolation between order statistics (the "type 7" method, as
//! NumPy's default `np.percentile` and R's default `quantile`).
//!
//! May depend on: (inside perception) no other perception file; external crates kodama, serde,
//! thiserror.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Distance between two embeddings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Metric {
    /// Euclidean distance.
    #[default]
    Euclidean,
    /// `1 - cos(a, b)`; zero vectors are at distance 1 from everything but themselves.
    Cosine,
}

impl Metric {
    /// The distance between `a` and `b` (same length).
    pub fn distance(self, a: &[f32], b: &[f32]) -> f64 {
        match self {
            Metric::Euclidean => a
                .iter()
                .zip(b)
                .map(|(x, y)| {
                    let d = f64::from(*x) - f64::from(*y);
                    d * d
                })
                .sum::<f64>()
                .sqrt(),
            Metric::Cosine => {
                let (mut dot, mut na, mut nb) = (0.0f64, 0.0f64, 0.0f64);
                for (x, y) in a.iter().zip(b) {
                    let (x, y) = (f64::from(*x), f64::from(*y));
                    dot += x * y;
                    na += x * x;
                    nb += y * y;
                }
                if na == 0.0 || nb == 0.0 {
                    if na == nb {
                        0.0
                    } else {
                        1.0
                    }
                } else {
                    1.0 - dot / (na.sqrt() * nb.sqrt())
                }
            }
        }
    }
}

/// Why a row could not be judged.
#[derive(Debug, Error, PartialEq)]
pub enum OutlierError {
    /// Fewer items than the rule needs.
    #[error("not enough items: {found} in the row, the boxplot rule needs at least {needed}")]
    NotEnoughItems {
        /// Items given.
        found: usize,
        /// Items needed.
        needed: usize,
    },
    /// Embeddings of different lengths.
    #[error("embedding {index} has {found} dimensions, expected {expected}")]
    DimensionMismatch {
        /// Offending item.
        index: usize,
        /// Its length.
        found: usize,
        /// The first item's length.
        expected: usize,
    },
    /// A NaN or infinite component.
    #[error("embedding {index} has a non-finite component")]
    NonFinite {
        /// Offending item.
        index: usize,
    },
}

/// The result of an outlier rule on one row: per-item scores explain every flag.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutlierReport {
    /// One score per item (for the boxplot rule: the row sum of its distances to all others).
    pub scores: Vec<f64>,
    /// First quartile of the scores.
    pub q1: f64,
    /// Third quartile of the scores.
    pub q3: f64,
    /// The flagging threshold `Q3 + 1.5 IQR`.
    pub threshold: f64,
    /// Indices of flagged items, highest score first.
    pub flagged: Vec<usize>,
}

impl OutlierReport {
    /// The index of the highest-scoring item (the top-1 anomaly candidate).
    pub fn top1(&self) -> Option<usize> {
        self.scores
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(i, _)| i)
    }
}

/// Quantile `q` in `[0, 1]` of sorted data, by linear interpolation (type 7).
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * q.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Row-wise sum of the pairwise distance matrix.
pub fn row_sums(embeddings: &[Vec<f32>], metric: Metric) -> Result<Vec<f64>, OutlierError> {
    check(embeddings)?;
    let n = embeddings.len();
    let mut sums = vec![0.0; n];
    for i in 0..n {
        for j in (i + 1)..n {
            let d = metric.distance(&embeddings[i], &embeddings[j]);
            sums[i] += d;
            sums[j] += d;
        }
    }
    Ok(sums)
}

/// The boxplot rule on scores: flag every score above `Q3 + 1.5 IQR`.
///
/// ```
/// use shelfbot::perception::outlier::boxplot;
/// let r = boxplot(&[1.0, 1.1, 0.9, 1.0, 5.0]).unwrap();
/// assert_eq!(r.flagged, vec![4]);
/// ```
pub fn boxplot(scores: &[f64]) -> Result<OutlierReport, OutlierError> {
    boxplot_whisker(scores, 1.5)
}

/// The boxplot rule with a chosen whisker: flag every score above `Q3 + whisker * IQR`
/// (1.5 is Tukey's and the paper's; a larger whisker trades hits for fewer false alarms).
pub fn boxplot_whisker(scores: &[f64], whisker: f64) -> Result<OutlierReport, OutlierError> {
    const NEEDED: usize = 3;
    if scores.len() < NEEDED {
        return Err(OutlierError::NotEnoughItems {
            found: scores.len(),
            needed: NEEDED,
        });
    }
    let mut sorted = scores.to_vec();
    sorted.sort_by(f64::total_cmp);
    let q1 = quantile_sorted(&sorted, 0.25);
    let q3 = quantile_sorted(&sorted, 0.75);
    let threshold = q3 + whisker * (q3 - q1);
    // A zero-variance row has threshold == every score: nothing is strictly above it (with a
    // relative tolerance of 1e-6, the precision of f32 embeddings).
    let mut flagged: Vec<usize> = (0..scores.len())
        .filter(|&i| scores[i] > threshold + 1e-6 * threshold.abs().max(1e-9))
        .collect();
    flagged.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]));
    Ok(OutlierReport {
        scores: scores.to_vec(),
        q1,
        q3,
        threshold,
        flagged,
    })
}

/// The paper's rule: row sums of pairwise distances, then the boxplot rule.
///
/// ```
/// use shelfbot::perception::outlier::{pairwise_boxplot, Metric};
/// let row = vec![vec![1.0, 0.0], vec![1.0, 0.1], vec![0.9, 0.0], vec![1.0, 0.05], vec![0.0, 1.0]];
/// let r = pairwise_boxplot(&row, Metric::Euclidean).unwrap();
/// assert_eq!(r.flagged, vec![4]);
/// ```
pub fn pairwise_boxplot(
    embeddings: &[Vec<f32>],
    metric: Metric,
) -> Result<OutlierReport, OutlierError> {
    boxplot(&row_sums(embeddings, metric)?)
}

/// Per-item median distance to the other items.
pub fn median_distances(embeddings: &[Vec<f32>], metric: Metric) -> Result<Vec<f64>, OutlierError> {
    Ok(sorted_distances_to_others(embeddings, metric)?
        .iter()
        .map(|o| quantile_sorted(o, 0.5))
        .collect())
}

/// For each item, its distances to every other item, ascending.
fn sorted_distances_to_others(
    embeddings: &[Vec<f32>],
    metric: Metric,
) -> Result<Vec<Vec<f64>>, OutlierError> {
    check(embeddings)?;
    let n = embeddings.len();
    let mut d = vec![vec![0.0f64; n]; n];
    for i in 0..n {
        for j in (i + 1)..n {
            let v = metric.distance(&embeddings[i], &embeddings[j]);
            d[i][j] = v;
            d[j][i] = v;
        }
    }
    Ok((0..n)
        .map(|i| {
            let mut o: Vec<f64> = (0..n).filter(|&j| j != i).map(|j| d[i][j]).collect();
            o.sort_by(f64::total_cmp);
            o
        })
        .collect())
}

/// `NotEnoughItems` unless the row has at least three items (what every rule needs).
fn need_three(n: usize) -> Result<(), OutlierError> {
    const NEEDED: usize = 3;
    if n < NEEDED {
        return Err(OutlierError::NotEnoughItems {
            found: n,
            needed: NEEDED,
        });
    }
    Ok(())
}

/// The median-ratio rule (shelfbot's, not the paper's): score = an item's median distance to
/// the others; the top item is flagged when its score exceeds `ratio` times the row's median
/// score. At most one flag per row. The report's `q1`/`q3` are the scores' quartiles and
/// `threshold` is `ratio * median`.
pub fn median_ratio(
    embeddings: &[Vec<f32>],
    metric: Metric,
    ratio: f64,
) -> Result<OutlierReport, OutlierError> {
    need_three(embeddings.len())?;
    ratio_report(median_distances(embeddings, metric)?, ratio, 0.0)
}

/// The statistic [`median_ratio`] thresholds: top score / median score (0 for a flat row).
pub fn median_ratio_statistic(
    embeddings: &[Vec<f32>],
    metric: Metric,
) -> Result<f64, OutlierError> {
    Ok(top_over_median(median_distances(embeddings, metric)?, 0.0))
}

/// Per-item mean distance to its `k` nearest other items (`k` clamped to `1..=n-1`): a
/// k-nearest-neighbour outlier score. Unlike the row sum, it ignores the far half of the row,
/// so one odd photo among the majority does not raise everyone's score.
pub fn knn_distances(
    embeddings: &[Vec<f32>],
    metric: Metric,
    k: usize,
) -> Result<Vec<f64>, OutlierError> {
    let k = k.clamp(1, embeddings.len().saturating_sub(1).max(1));
    Ok(sorted_distances_to_others(embeddings, metric)?
        .iter()
        .map(|o| {
            let m = k.min(o.len());
            if m == 0 {
                0.0
            } else {
                o[..m].iter().sum::<f64>() / m as f64
            }
        })
        .collect())
}

/// The `k` of the k-NN ratio rule for a row of `n` items: the nearest half of the others,
/// `max(1, (n - 1) / 2)`.
pub fn knn_k(n: usize) -> usize {
    (n.saturating_sub(1) / 2).max(1)
}

/// The k-NN ratio rule (shelfbot's, not the paper's): score = an item's mean distance to its
/// [`knn_k`] nearest other items; the top item is flagged when its score exceeds `ratio` times
/// the row's median score. At most one flag per row; `threshold` = `ratio * median`.
///
/// ```
/// use shelfbot::perception::outlier::{knn_ratio, Metric};
/// let row = vec![vec![1.0, 0.0], vec![1.0, 0.1], vec![0.9, 0.0], vec![1.0, 0.05], vec![0.0, 1.0]];
/// assert_eq!(knn_ratio(&row, Metric::Euclidean, 2.0).unwrap().flagged, vec![4]);
/// assert!(knn_ratio(&row, Metric::Euclidean, 100.0).unwrap().flagged.is_empty());
/// ```
pub fn knn_ratio(
    embeddings: &[Vec<f32>],
    metric: Metric,
    ratio: f64,
) -> Result<OutlierReport, OutlierError> {
    knn_ratio_floor(embeddings, metric, ratio, 0.0)
}

/// [`knn_ratio`] with a noise floor: the row's median score counts as at least `floor`
/// (distance units of `metric`). A row whose items all lie within `floor` of each other,
/// such as identical packages under pixel noise, is then judged against `floor`, not against
/// its own noise; `floor = 0` is [`knn_ratio`].
///
/// ```
/// use shelfbot::perception::outlier::{knn_ratio, knn_ratio_floor, Metric};
/// // five near-identical items: one is 4x further from the rest than typical, by 0.004
/// let row = vec![vec![0.0], vec![0.001], vec![0.0005], vec![0.0015], vec![0.006]];
/// assert_eq!(knn_ratio(&row, Metric::Euclidean, 2.3).unwrap().flagged, vec![4]);
/// assert!(knn_ratio_floor(&row, Metric::Euclidean, 2.3, 0.1).unwrap().flagged.is_empty());
/// ```
pub fn knn_ratio_floor(
    embeddings: &[Vec<f32>],
    metric: Metric,
    ratio: f64,
    floor: f64,
) -> Result<OutlierReport, OutlierError> {
    need_three(embeddings.len())?;
    ratio_report(
        knn_distances(embeddings, metric, knn_k(embeddings.len()))?,
        ratio,
        floor,
    )
}

/// The statistic [`knn_ratio`] thresholds: top score / median score (0 for a flat row).
pub fn knn_ratio_statistic(embeddings: &[Vec<f32>], metric: Metric) -> Result<f64, OutlierError> {
    knn_ratio_statistic_floor(embeddings, metric, 0.0)
}

/// The statistic [`knn_ratio_floor`] thresholds: top score / max(median score, `floor`).
pub fn knn_ratio_statistic_floor(
    embeddings: &[Vec<f32>],
    metric: Metric,
    floor: f64,
) -> Result<f64, OutlierError> {
    let s = knn_distances(embeddings, metric, knn_k(embeddings.len()))?;
    Ok(top_over_median(s, floor))
}

fn top_over_median(mut s: Vec<f64>, floor: f64) -> f64 {
    s.sort_by(f64::total_cmp);
    let med = quantile_sorted(&s, 0.5).max(floor);
    let top = s.last().copied().unwrap_or(0.0);
    if med > 0.0 {
        top / med
    } else if top > 0.0 {
        f64::INFINITY
    } else {
        0.0
    }
}

/// Flags the top score when it exceeds `ratio` times the median score (at least `floor`).
fn ratio_report(scores: Vec<f64>, ratio: f64, floor: f64) -> Result<OutlierReport, OutlierError> {
    let mut sorted = scores.clone();
    sorted.sort_by(f64::total_cmp);
    let med = quantile_sorted(&sorted, 0.5).max(floor);
    let threshold = ratio * med;
    let margin = 1e-6 * threshold.abs().max(1e-9);
    Ok(top_report(scores, &sorted, threshold, margin))
}

/// The report that flags the top score when it exceeds `threshold` by more than `margin`
/// (`sorted`: the scores in ascending order, for the quartiles).
fn top_report(scores: Vec<f64>, sorted: &[f64], threshold: f64, margin: f64) -> OutlierReport {
    let report = OutlierReport {
        q1: quantile_sorted(sorted, 0.25),
        q3: quantile_sorted(sorted, 0.75),
        threshold,
        flagged: Vec::new(),
        scores,
    };
    let flagged = match report.top1() {
        Some(t) if report.scores[t] > threshold + margin => vec![t],
        _ => Vec::new(),
    };
    OutlierReport { flagged, ..report }
}

/// The distance statistic of a global-threshold rule: what an item's score is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GlobalStat {
    /// Distance to the nearest other item.
    Nn,
    /// Mean distance to the [`knn_k`] nearest other items.
    Knn,
    /// Mean distance to all other items.
    Mean,
}

impl GlobalStat {
    /// All three, in table order.
    pub const ALL: [GlobalStat; 3] = [GlobalStat::Nn, GlobalStat::Knn, GlobalStat::Mean];

    /// Short name (`nn`, `knn`, `mean`).
    pub fn name(self) -> &'static str {
        match self {
            GlobalStat::Nn => "nn",
            GlobalStat::Knn => "knn",
            GlobalStat::Mean => "mean",
        }
    }
}

/// Per-item scores of a global-threshold rule (distances in `metric` units).
pub fn global_scores(
    embeddings: &[Vec<f32>],
    metric: Metric,
    stat: GlobalStat,
) -> Result<Vec<f64>, OutlierError> {
    let n = embeddings.len();
    let k = match stat {
        GlobalStat::Nn => 1,
        GlobalStat::Knn => knn_k(n),
        GlobalStat::Mean => n.saturating_sub(1).max(1),
    };
    knn_distances(embeddings, metric, k)
}

/// The global-threshold rule (shelfbot's): the top-scoring item ([`global_scores`]) is
/// flagged when its score exceeds `threshold`, one absolute distance calibrated on clean rows
/// of a tuning split (not a multiple of the row's own typical distance). At most one flag.
///
/// ```
/// use shelfbot::perception::outlier::{global_threshold, GlobalStat, Metric};
/// let row = vec![vec![0.0, 0.0], vec![0.1, 0.0], vec![0.0, 0.1], vec![3.0, 3.0]];
/// assert_eq!(global_threshold(&row, Metric::Euclidean, GlobalStat::Nn, 1.0).unwrap().flagged, vec![3]);
/// assert!(global_threshold(&row, Metric::Euclidean, GlobalStat::Nn, 10.0).unwrap().flagged.is_empty());
/// ```
pub fn global_threshold(
    embeddings: &[Vec<f32>],
    metric: Metric,
    stat: GlobalStat,
    threshold: f64,
) -> Result<OutlierReport, OutlierError> {
    need_three(embeddings.len())?;
    let scores = global_scores(embeddings, metric, stat)?;
    let mut sorted = scores.clone();
    sorted.sort_by(f64::total_cmp);
    Ok(top_report(scores, &sorted, threshold, 0.0))
}

/// The statistic [`global_threshold`] compares with its threshold: the row's top score.
pub fn global_statistic(
    embeddings: &[Vec<f32>],
    metric: Metric,
    stat: GlobalStat,
) -> Result<f64, OutlierError> {
    Ok(global_scores(embeddings, metric, stat)?
        .into_iter()
        .fold(0.0, f64::max))
}

/// Linkage for agglomerative clustering.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Linkage {
    /// Nearest pair.
    Single,
    /// Farthest pair.
    Complete,
    /// Mean of pairs (UPGMA).
    #[default]
    Average,
    /// Ward's minimum variance (meaningful with Euclidean distances).
    Ward,
}

impl std::str::FromStr for Linkage {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "single" => Ok(Linkage::Single),
            "complete" => Ok(Linkage::Complete),
            "average" => Ok(Linkage::Average),
            "ward" => Ok(Linkage::Ward),
            _ => Err(format!(
                "unknown linkage `{s}` (single, complete, average, ward)"
            )),
        }
    }
}

fn check(embeddings: &[Vec<f32>]) -> Result<(), OutlierError> {
    let expected = embeddings.first().map_or(0, Vec::len);
    for (index, e) in embeddings.iter().enumerate() {
        if e.len() != expected {
            return Err(OutlierError::DimensionMismatch {
                index,
                found: e.len(),
                expected,
            });
        }
        if e.iter().any(|x| !x.is_finite()) {
            return Err(OutlierError::NonFinite { index });
        }
    }
    Ok(())
}

/// Agglomerative clustering (kodama) cut into two clusters; the minority cluster is the
/// anomaly when the last merge is an outlier among all merge heights (boxplot rule with
/// `whisker` on the heights of the earlier merges), so that a homogeneous row flags nothing.
///
/// Per-item score: the mean distance of the item to the members of the majority cluster
/// (excluding itself), so the report explains the flag like the boxplot rule does. `q1`, `q3`
/// and `threshold` in the report are those of the merge heights.
pub fn agglomerative(
    embeddings: &[Vec<f32>],
    metric: Metric,
    linkage: Linkage,
    whisker: f64,
) -> Result<OutlierReport, OutlierError> {
    const NEEDED: usize = 3;
    let n = embeddings.len();
    if n < NEEDED {
        return Err(OutlierError::NotEnoughItems {
            found: n,
            needed: NEEDED,
        });
    }
    check(embeddings)?;
    let (dist, mut condensed) = distance_matrices(embeddings, metric);
    let method = match linkage {
        Linkage::Single => kodama::Method::Single,
        Linkage::Complete => kodama::Method::Complete,
        Linkage::Average => kodama::Method::Average,
        Linkage::Ward => kodama::Method::Ward,
    };
    let dend = kodama::linkage(&mut condensed, n, method);
    let steps = dend.steps();
    let members = cluster_members(steps, n);
    let (a, b) = steps
        .last()
        .map(|s| (s.cluster1, s.cluster2))
        .unwrap_or((0, 1));
    let (ca, cb) = (
        members.get(a).cloned().unwrap_or_default(),
        members.get(b).cloned().unwrap_or_default(),
    );
    let (minority, majority) = if ca.len() <= cb.len() {
        (ca, cb)
    } else {
        (cb, ca)
    };
    let scores: Vec<f64> = (0..n)
        .map(|i| {
            let others: Vec<f64> = majority
                .iter()
                .filter(|&&j| j != i)
                .map(|&j| dist[i][j])
                .collect();
            if others.is_empty() {
                0.0
            } else {
                others.iter().sum::<f64>() / others.len() as f64
            }
        })
        .collect();
    let mut heights: Vec<f64> = steps.iter().map(|s| s.dissimilarity).collect();
    let last = heights.pop().unwrap_or(0.0);
    heights.sort_by(f64::total_cmp);
    let q1 = quantile_sorted(&heights, 0.25);
    let q3 = quantile_sorted(&heights, 0.75);
    let threshold = q3 + whisker * (q3 - q1);
    let split =
        last > threshold + 1e-6 * threshold.abs().max(1e-9) && minority.len() < majority.len();
    let mut flagged = if split { minority } else { Vec::new() };
    flagged.sort_by(|&x, &y| scores[y].total_cmp(&scores[x]));
    Ok(OutlierReport {
        scores,
        q1,
        q3,
        threshold,
        flagged,
    })
}

/// The members of every cluster label of a dendrogram over `n` observations (labels 0..n are
/// the observations, merge step k creates label n + k).
pub(crate) fn cluster_members(steps: &[kodama::Step<f64>], n: usize) -> Vec<Vec<usize>> {
    let mut members: Vec<Vec<usize>> = (0..n).map(|i| vec![i]).collect();
    for s in steps {
        let mut m = members.get(s.cluster1).cloned().unwrap_or_default();
        m.extend(members.get(s.cluster2).cloned().unwrap_or_default());
        members.push(m);
    }
    members
}

/// The full `n x n` distance matrix of `embeddings` and its condensed upper triangle (row by
/// row, as kodama's `linkage` takes it).
pub(crate) fn distance_matrices(
    embeddings: &[Vec<f32>],
    metric: Metric,
) -> (Vec<Vec<f64>>, Vec<f64>) {
    let n = embeddings.len();
    let mut dist = vec![vec![0.0f64; n]; n];
    let mut condensed = Vec::with_capacity(n * n.saturating_sub(1) / 2);
    for i in 0..n {
        for j in (i + 1)..n {
            let d = metric.distance(&embeddings[i], &embeddings[j]);
            dist[i][j] = d;
            dist[j][i] = d;
            condensed.push(d);
        }
    }
    (dist, condensed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_numpy_type7() {
        // np.percentile([1,2,3,4], [25,75]) == [1.75, 3.25]
        let s = [1.0, 2.0, 3.0, 4.0];
        assert!((quantile_sorted(&s, 0.25) - 1.75).abs() < 1e-12);
        assert!((quantile_sorted(&s, 0.75) - 3.25).abs() < 1e-12);
    }

    #[test]
    fn flags_the_odd_one_and_only_it() {
        let mut row: Vec<Vec<f32>> = (0..7).map(|i| vec![1.0, 0.01 * i as f32]).collect();
        row.insert(3, vec![-1.0, 2.0]);
        let r = pairwise_boxplot(&row, Metric::Euclidean).unwrap();
        assert_eq!(r.flagged, vec![3]);
        assert_eq!(r.top1(), Some(3));
        let r = pairwise_boxplot(&row, Metric::Cosine).unwrap();
        assert_eq!(r.flagged, vec![3]);
    }

    #[test]
    fn zero_variance_row_flags_nothing() {
        let row = vec![vec![0.5f32, 0.5]; 6];
        let r = pairwise_boxplot(&row, Metric::Euclidean).unwrap();
        assert!(r.flagged.is_empty());
    }

    #[test]
    fn bad_rows_are_errors_not_panics() {
        assert_eq!(
            pairwise_boxplot(&[vec![1.0]], Metric::Euclidean),
            Err(OutlierError::NotEnoughItems {
                found: 1,
                needed: 3
            })
        );
        let e = pairwise_boxplot(&[vec![1.0], vec![1.0, 2.0], vec![0.0]], Metric::Euclidean);
        assert!(matches!(
            e,
            Err(OutlierError::DimensionMismatch { index: 1, .. })
        ));
        let e = pairwise_boxplot(&[vec![1.0], vec![f32::NAN], vec![0.0]], Metric::Euclidean);
        assert_eq!(e, Err(OutlierError::NonFinite { index: 1 }));
    }

    #[test]
    fn agglomerative_flags_minority_and_not_clean_rows() {
        let mut row: Vec<Vec<f32>> = (0..7).map(|i| vec![1.0, 0.02 * i as f32]).collect();
        row.insert(2, vec![-1.0, 2.0]);
        for l in [
            Linkage::Single,
            Linkage::Complete,
            Linkage::Average,
            Linkage::Ward,
        ] {
            let r = agglomerative(&row, Metric::Euclidean, l, 1.5).unwrap();
            assert_eq!(r.flagged, vec![2], "{l:?}");
            assert_eq!(r.top1(), Some(2));
        }
        // Eight points evenly on a small circle: no cluster structure at all.
        let clean: Vec<Vec<f32>> = (0..8)
            .map(|i| {
                let a = i as f32 * std::f32::consts::TAU / 8.0;
                vec![1.0 + 0.1 * a.cos(), 0.1 * a.sin()]
            })
            .collect();
        let r = agglomerative(&clean, Metric::Euclidean, Linkage::Single, 1.5).unwrap();
        assert!(r.flagged.is_empty(), "{r:?}");
        let flat = vec![vec![0.5f32, 0.5]; 5];
        assert!(
            agglomerative(&flat, Metric::Euclidean, Linkage::Average, 1.5)
                .unwrap()
                .flagged
                .is_empty()
        );
        assert!(matches!(
            agglomerative(&row[..2], Metric::Euclidean, Linkage::Average, 1.5),
            Err(OutlierError::NotEnoughItems { found: 2, .. })
        ));
    }

    #[test]
    fn larger_whisker_flags_less() {
        let s = [1.0, 1.1, 0.9, 1.0, 1.4];
        assert_eq!(boxplot_whisker(&s, 1.5).unwrap().flagged, vec![4]);
        assert!(boxplot_whisker(&s, 10.0).unwrap().flagged.is_empty());
    }

    #[test]
    fn knn_ratio_ignores_one_far_photo_in_the_majority_scores() {
        // Six close items, one odd: the odd one's nearest-half distance is large, the others'
        // stay small (the row sum would raise all of them by their distance to the odd one).
        let mut row: Vec<Vec<f32>> = (0..6).map(|i| vec![1.0, 0.05 * i as f32]).collect();
        row.insert(2, vec![4.0, 3.0]);
        let d = knn_distances(&row, Metric::Euclidean, knn_k(row.len())).unwrap();
        assert_eq!(knn_k(7), 3);
        assert!(d[2] > 10.0 * d[0], "{d:?}");
        let r = knn_ratio(&row, Metric::Euclidean, 3.0).unwrap();
        assert_eq!(r.flagged, vec![2]);
        assert!(knn_ratio_statistic(&row, Metric::Euclidean).unwrap() > 10.0);
        let flat = vec![vec![0.5f32, 0.5]; 5];
        assert!(knn_ratio(&flat, Metric::Euclidean, 1.0)
            .unwrap()
            .flagged
            .is_empty());
        assert_eq!(knn_ratio_statistic(&flat, Metric::Euclidean).unwrap(), 0.0);
        assert!(matches!(
            knn_ratio(&row[..2], Metric::Euclidean, 2.0),
            Err(OutlierError::NotEnoughItems { found: 2, .. })
        ));
    }

    #[test]
    fn median_ratio_flags_one_item_and_respects_the_ratio() {
        let mut row: Vec<Vec<f32>> = (0..6).map(|i| vec![1.0, 0.05 * i as f32]).collect();
        row.insert(1, vec![3.0, 2.0]);
        let r = median_ratio(&row, Metric::Euclidean, 2.0).unwrap();
        assert_eq!(r.flagged, vec![1]);
        assert!(median_ratio(&row, Metric::Euclidean, 1000.0)
            .unwrap()
            .flagged
            .is_empty());
        let flat = vec![vec![0.5f32, 0.5]; 4];
        assert!(median_ratio(&flat, Metric::Euclidean, 1.0)
            .unwrap()
            .flagged
            .is_empty());
        assert!(median_ratio(&row[..2], Metric::Euclidean, 2.0).is_err());
    }
}
