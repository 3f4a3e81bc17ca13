//! The perception stage of a run: per-row embeddings, the outlier rule, and where a flagged
//! item belongs (the row whose majority it resembles, or the buffer).

use crate::perception::outlier::{pairwise_boxplot, Metric, OutlierReport};
use crate::scenario::{Scenario, World};
use rand::{Rng, SeedableRng};
use serde::Serialize;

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
    /// Slot index in that row (out-of-stock: the first vacant slot).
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

/// What perception reported for one row.
#[derive(Debug, Clone, Serialize)]
pub struct RowPerception {
    /// Row id.
    pub row: String,
    /// Item ids in slot order (empty slots skipped).
    pub items: Vec<String>,
    /// The outlier rule's report (`None` when the row had too few items to judge).
    pub report: Option<OutlierReport>,
    /// Why the row was not judged, if it was not.
    pub note: Option<String>,
}

/// The perception stage's output.
#[derive(Debug, Clone, Serialize)]
pub struct Perception {
    /// Per-row results.
    pub rows: Vec<RowPerception>,
    /// Flagged items.
    pub anomalies: Vec<Anomaly>,
}

/// First-cut appearance: the package colour in [0, 1]³ with small per-item noise, seeded by
/// the scenario seed and the item's position so runs are deterministic.
fn appearance(world: &World, item: &str, seed: u64) -> Option<Vec<f32>> {
    let it = world.item(item)?;
    let idx = world.items.iter().position(|i| i.id == item)? as u64;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed.wrapping_mul(0x9E37_79B9).wrapping_add(idx));
    Some(
        it.colour
            .iter()
            .map(|c| f32::from(*c) / 255.0 + rng.random_range(-0.03f32..0.03))
            .collect(),
    )
}

/// A flagged item belongs to the row whose unflagged items it is closest to, when that
/// distance is within this many times the row's own mean spread (plus a small floor).
const BELONGS_FACTOR: f64 = 3.0;

/// Runs perception on every row of the scenario.
pub fn perceive(scenario: &Scenario) -> Perception {
    let world = &scenario.world;
    let seed = scenario.spec.seed;
    let mut rows = Vec::new();
    let mut embeddings: Vec<(String, Vec<String>, Vec<Vec<f32>>)> = Vec::new();
    for row in &world.rows {
        let items: Vec<String> = row.contents.iter().flatten().cloned().collect();
        let embs: Vec<Vec<f32>> = items
            .iter()
            .filter_map(|i| appearance(world, i, seed))
            .collect();
        let (report, note) = match pairwise_boxplot(&embs, Metric::Euclidean) {
            Ok(r) => (Some(r), None),
            Err(e) => (None, Some(e.to_string())),
        };
        rows.push(RowPerception {
            row: row.id.clone(),
            items: items.clone(),
            report,
            note,
        });
        embeddings.push((row.id.clone(), items, embs));
    }
    // Majority centroid and spread of each row (flagged items left out).
    let mut centroids: Vec<(String, Vec<f64>, f64)> = Vec::new();
    for (rp, (_, _, embs)) in rows.iter().zip(&embeddings) {
        let flagged = rp
            .report
            .as_ref()
            .map(|r| r.flagged.clone())
            .unwrap_or_default();
        let keep: Vec<&Vec<f32>> = embs
            .iter()
            .enumerate()
            .filter(|(k, _)| !flagged.contains(k))
            .map(|(_, e)| e)
            .collect();
        if keep.is_empty() {
            continue;
        }
        let dim = keep[0].len();
        let mut c = vec![0.0; dim];
        for e in &keep {
            for (ci, x) in c.iter_mut().zip(e.iter()) {
                *ci += f64::from(*x) / keep.len() as f64;
            }
        }
        let spread = keep.iter().map(|e| dist(e, &c)).sum::<f64>() / keep.len() as f64;
        centroids.push((rp.row.clone(), c, spread));
    }
    let mut anomalies = Vec::new();
    for (rp, (row_id, items, embs)) in rows.iter().zip(&embeddings) {
        let Some(report) = &rp.report else { continue };
        for &k in &report.flagged {
            let belongs_to = centroids
                .iter()
                .filter(|(r, _, _)| r != row_id)
                .map(|(r, c, spread)| (r, dist(&embs[k], c), *spread))
                .filter(|(_, d, spread)| *d <= BELONGS_FACTOR * spread + 0.05)
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(r, _, _)| r.clone());
            let slot = world
                .row(row_id)
                .and_then(|r| {
                    r.contents
                        .iter()
                        .position(|c| c.as_deref() == Some(&items[k]))
                })
                .unwrap_or(0);
            anomalies.push(Anomaly {
                kind: AnomalyKind::Misplaced,
                row: row_id.clone(),
                slot,
                item: Some(items[k].clone()),
                score: report.scores[k],
                reason: format!(
                    "its appearance is an outlier in row {row_id} (score {:.3})",
                    report.scores[k]
                ),
                belongs_to,
            });
        }
    }
    Perception { rows, anomalies }
}

fn dist(e: &[f32], c: &[f64]) -> f64 {
    e.iter()
        .zip(c)
        .map(|(x, y)| (f64::from(*x) - y).powi(2))
        .sum::<f64>()
        .sqrt()
}
