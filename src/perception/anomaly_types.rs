//! The detection rules for the anomaly types other than the concept outlier (which is
//! [`super::scene::pipeline_rule`]): a box that does not stand like its row (misaligned), a row
//! whose items form two appearance clusters (rearranged), and where a flagged item belongs
//! (the nearest row centroid). All of them work on detected boxes and embeddings only.
//!
//! May depend on: (inside perception) outlier, shelf; external crates kodama, serde.

use serde::Serialize;

use super::outlier::{cluster_members, distance_matrices, quantile_sorted, Metric};
use super::shelf::BBox;

/// A box is misaligned when its aspect ratio (w/h) is more than this factor above or below the
/// reference (the row's median, or the shelf's median when the row has fewer than 3 boxes).
pub const MISALIGNED_FACTOR: f64 = 1.5;

/// A row is rearranged when its two average-linkage clusters (each of at least
/// [`REARRANGED_MIN_ITEMS`] items) are this many times further apart (mean distance between
/// clusters) than items within a cluster (mean distance inside the clusters). Measured on a
/// rendered tuning set (`tests/perception_calibration.rs`, the pipeline's `efficientnet-lite0`
/// `both` slice at 160 px, no floor): 1.23-2.17 on clean rows, 3.32-5.30 on rows with a
/// minority of two; 2.7 is about their geometric middle. (With the earlier `vit-cm-dwt-bow`
/// colour slice and a 0.1 floor the ranges were 0-1.58 and 10.4-14.1, and the ratio was 4.)
pub const REARRANGED_RATIO: f64 = 2.7;

/// The smaller cluster must hold at least this many items (one item is the misplaced case).
pub const REARRANGED_MIN_ITEMS: usize = 2;

/// A flagged item belongs to another row when its distance to that row's centroid is at most
/// this many times the row's spread (mean distance of its items to their centroid; the median
/// spread of all rows where a row has a single item), and smaller than its distance to the
/// centroid of the row it is in.
pub const BELONGS_RATIO: f64 = 4.0;

/// The median of `v` (type-7 quantile); `None` when empty.
pub fn median(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    Some(quantile_sorted(&s, 0.5))
}

/// Width over height of a box.
pub fn aspect(b: &BBox) -> f64 {
    f64::from(b.w) / f64::from(b.h.max(1))
}

/// Whether `aspect` is an outlier against `reference` (more than [`MISALIGNED_FACTOR`] times
/// wider or narrower).
///
/// ```
/// use shelfbot::perception::anomaly_types::is_misaligned;
/// assert!(is_misaligned(2.1, 0.47)); // a lying carton among upright ones
/// assert!(!is_misaligned(0.5, 0.47));
/// ```
pub fn is_misaligned(aspect: f64, reference: f64) -> bool {
    is_misaligned_by(aspect, reference, MISALIGNED_FACTOR)
}

/// [`is_misaligned`] with another factor (a package's `aspect-outlier: { factor: .. }`).
///
/// ```
/// use shelfbot::perception::anomaly_types::is_misaligned_by;
/// assert!(is_misaligned_by(0.8, 0.47, 1.5));
/// assert!(!is_misaligned_by(0.8, 0.47, 2.0));
/// ```
pub fn is_misaligned_by(aspect: f64, reference: f64, factor: f64) -> bool {
    if !(aspect.is_finite() && reference.is_finite()) || aspect <= 0.0 || reference <= 0.0 {
        return false;
    }
    aspect > factor * reference || aspect * factor < reference
}

/// The mean of vectors of equal length (`None` when empty).
pub fn centroid(v: &[&[f32]]) -> Option<Vec<f64>> {
    let first = v.first()?;
    let mut c = vec![0.0; first.len()];
    for e in v {
        for (ci, x) in c.iter_mut().zip(e.iter()) {
            *ci += f64::from(*x);
        }
    }
    let n = v.len() as f64;
    c.iter_mut().for_each(|x| *x /= n);
    Some(c)
}

/// Euclidean distance between an embedding and a centroid.
pub fn dist_to(e: &[f32], c: &[f64]) -> f64 {
    e.iter()
        .zip(c)
        .map(|(x, y)| (f64::from(*x) - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The two-cluster split of one row.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct TwoClusters {
    /// Indices of the smaller cluster (on a tie: see [`two_clusters`]).
    pub minority: Vec<usize>,
    /// Indices of the larger cluster.
    pub majority: Vec<usize>,
    /// Mean distance between the clusters.
    pub between: f64,
    /// Mean distance between two items of the same cluster.
    pub within: f64,
    /// `between / within` (infinite when `within` is 0 and `between` is not).
    pub ratio: f64,
}

impl TwoClusters {
    /// Whether the split is a rearranged row: the smaller cluster has at least
    /// [`REARRANGED_MIN_ITEMS`] items and the ratio exceeds [`REARRANGED_RATIO`].
    pub fn is_rearranged(&self) -> bool {
        self.is_rearranged_by(REARRANGED_RATIO, REARRANGED_MIN_ITEMS)
    }

    /// [`is_rearranged`](Self::is_rearranged) with other limits (a package's
    /// `two-clusters: { ratio: .., min-items: .. }`).
    pub fn is_rearranged_by(&self, ratio: f64, min_items: usize) -> bool {
        self.minority.len() >= min_items && self.ratio > ratio
    }
}

fn spread_ratio(between: f64, within: f64) -> f64 {
    if within > 0.0 {
        between / within
    } else if between > 0.0 {
        f64::INFINITY
    } else {
        0.0
    }
}

impl TwoClusters {
    /// The same split with the within-cluster spread taken as at least `floor` (the noise
    /// floor of the pipeline's rule, [`super::detect::Rule::floor`]): identical packages
    /// under pixel noise are not two clusters.
    pub fn floored(mut self, floor: f64) -> Self {
        self.ratio = spread_ratio(self.between, self.within.max(floor));
        self
    }
}

/// Splits a row's embeddings into two clusters by average-linkage agglomerative clustering
/// (the last merge undone). `None` for fewer than 2 items or inconsistent embeddings. When
/// both clusters have the same size, the minority is the cluster without the row's first item
/// (callers with more evidence, e.g. other rows, may swap them).
///
/// ```
/// use shelfbot::perception::anomaly_types::two_clusters;
/// let row: Vec<Vec<f32>> = [0.0, 0.01, 0.02, 1.0, 1.01]
///     .iter()
///     .map(|&x| vec![x, 0.5])
///     .collect();
/// let split = two_clusters(&row, shelfbot::perception::outlier::Metric::Euclidean).unwrap();
/// assert_eq!(split.minority, vec![3, 4]);
/// assert!(split.is_rearranged());
/// ```
pub fn two_clusters(embeddings: &[Vec<f32>], metric: Metric) -> Option<TwoClusters> {
    let n = embeddings.len();
    if n < 2 {
        return None;
    }
    let dim = embeddings[0].len();
    if embeddings
        .iter()
        .any(|e| e.len() != dim || e.iter().any(|x| !x.is_finite()))
    {
        return None;
    }
    let (d, mut condensed) = distance_matrices(embeddings, metric);
    let dend = kodama::linkage(&mut condensed, n, kodama::Method::Average);
    let steps = dend.steps();
    let members = cluster_members(steps, n);
    let last = steps.last()?;
    let mut a = members.get(last.cluster1).cloned().unwrap_or_default();
    let mut b = members.get(last.cluster2).cloned().unwrap_or_default();
    a.sort_unstable();
    b.sort_unstable();
    let (minority, majority) = if a.len() < b.len() || (a.len() == b.len() && !a.contains(&0)) {
        (a, b)
    } else {
        (b, a)
    };
    let mean = |pairs: &mut dyn Iterator<Item = (usize, usize)>| {
        let (s, k) = pairs.fold((0.0, 0usize), |(s, k), (i, j)| (s + d[i][j], k + 1));
        if k == 0 {
            0.0
        } else {
            s / k as f64
        }
    };
    let between = mean(
        &mut minority
            .iter()
            .flat_map(|&i| majority.iter().map(move |&j| (i, j))),
    );
    let within_pairs = |c: &[usize]| -> Vec<(usize, usize)> {
        c.iter()
            .enumerate()
            .flat_map(|(k, &i)| c[k + 1..].iter().map(move |&j| (i, j)))
            .collect()
    };
    let mut wp = within_pairs(&minority);
    wp.extend(within_pairs(&majority));
    let within = mean(&mut wp.into_iter());
    let ratio = spread_ratio(between, within);
    Some(TwoClusters {
        minority,
        majority,
        between,
        within,
        ratio,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_clean_row_is_not_rearranged() {
        // Pixel noise in one cluster: rearranged only without the pipeline's floor.
        let row: Vec<Vec<f32>> = (0..8).map(|k| vec![0.5 + 0.01 * (k % 3) as f32]).collect();
        let s = two_clusters(&row, Metric::Euclidean).unwrap();
        let floored = s.clone().floored(crate::perception::config::PIPELINE_FLOOR);
        assert!(!floored.is_rearranged(), "{floored:?}");
        assert!(floored.ratio < s.ratio, "{s:?}");
    }

    #[test]
    fn a_single_outlier_is_not_rearranged() {
        let mut row: Vec<Vec<f32>> = (0..7).map(|k| vec![0.01 * k as f32]).collect();
        row.push(vec![5.0]);
        let s = two_clusters(&row, Metric::Euclidean).unwrap();
        assert_eq!(s.minority, vec![7]);
        assert!(!s.is_rearranged());
    }

    #[test]
    fn a_tie_keeps_the_first_item_in_the_majority() {
        let row: Vec<Vec<f32>> = [0.0, 0.01, 1.0, 1.01].iter().map(|&x| vec![x]).collect();
        let s = two_clusters(&row, Metric::Euclidean).unwrap();
        assert_eq!(s.majority, vec![0, 1]);
        assert_eq!(s.minority, vec![2, 3]);
    }

    #[test]
    fn misalignment_is_symmetric_and_rejects_bad_input() {
        assert!(is_misaligned(0.2, 0.47));
        assert!(!is_misaligned(f64::NAN, 0.47));
        assert!(!is_misaligned(1.0, 0.0));
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[]), None);
    }
}
