//! The paper's evaluation on labelled photos, extended with the hard variant and false alarms.
//!
//! A *set* is `k` photos of one fine class plus one photo of another class at a random
//! position (`k` uniform in the majority range, 5..=9 by default), as in the paper. Variants:
//! - `other-coarse`: the anomaly's coarse class differs from the majority's (the paper's case),
//! - `same-coarse`: same coarse class, different fine class (the hard case),
//! - `clean`: `k + 1` photos of one class; any flag is a false alarm.
//!
//! Success = exactly the anomalous photo is flagged; top-1 = the highest score is the anomaly.
//! Photos inside one set are distinct. Everything is drawn from a seeded PCG64.
//!
//! **Calibrated rule** (documented decision rule, tuned on a tuning split only): keep at most
//! one flag (the top score) and raise the boxplot whisker to the smallest value on a grid for
//! which the false-alarm rate on the tuning split's clean rows is at most the target (5 %).
//! `eval --calibrate-fa 0.05` on the tuning split (`train-holdout`) writes the whiskers into
//! the JSON; `eval --calibration FILE` applies them unchanged on another split. The two ratio
//! rules (median ratio, k-NN ratio) are calibrated the same way on [`ratio_grid`] (1.00, 1.05, ...,
//! 5.00, then steps of 0.25 up to 50).
//!
//! May depend on: (inside perception) dataset, detect, encoder, error, outlier; external crates
//! indicatif, rand, rand_pcg, serde.

use std::collections::{BTreeMap, HashMap};

use indicatif::{ProgressBar, ProgressStyle};
use rand::seq::{IndexedRandom, SliceRandom};
use rand::Rng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

use super::dataset::Entry;
use super::detect::{Rule, RuleKind};
use super::encoder::{Concept, ConceptEmbedding};
use super::error::PerceptionError;
use super::outlier::{
    global_statistic, knn_ratio_statistic_floor, median_ratio_statistic, quantile_sorted, row_sums,
    GlobalStat, Linkage, Metric,
};

/// Set variant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// Anomaly from another coarse class.
    OtherCoarse,
    /// Anomaly from the same coarse class.
    SameCoarse,
    /// No anomaly.
    Clean,
}

/// One evaluation set: indices into the split's entries, and where the anomaly is.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalSet {
    /// Photos, in row order.
    pub members: Vec<usize>,
    /// Position of the anomaly in `members` (`None` for clean rows).
    pub anomaly: Option<usize>,
}

/// Draws `n` sets of a variant. Errors when the split cannot provide them.
pub fn make_sets(
    entries: &[Entry],
    variant: Variant,
    n: usize,
    majority: (usize, usize),
    rng: &mut Pcg64,
) -> Result<Vec<EvalSet>, PerceptionError> {
    let mut by_class: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    let mut coarse_of: HashMap<u32, u32> = HashMap::new();
    for (i, e) in entries.iter().enumerate() {
        by_class.entry(e.fine).or_default().push(i);
        coarse_of.insert(e.fine, e.coarse);
    }
    let (kmin, kmax) = (majority.0.max(2), majority.1.max(majority.0.max(2)));
    let mut sets = Vec::with_capacity(n);
    let mut tries = 0usize;
    while sets.len() < n {
        tries += 1;
        if tries > 100 * n + 1000 {
            return Err(PerceptionError::Dataset(format!(
                "cannot draw {n} {variant:?} sets with majority {kmin}..={kmax} from {} photos in {} classes",
                entries.len(),
                by_class.len()
            )));
        }
        let k = rng.random_range(kmin..=kmax);
        let need = if variant == Variant::Clean { k + 1 } else { k };
        let eligible: Vec<u32> = by_class
            .iter()
            .filter(|(c, v)| {
                v.len() >= need
                    && (variant != Variant::SameCoarse
                        || by_class
                            .keys()
                            .any(|o| o != *c && coarse_of.get(o) == coarse_of.get(c)))
            })
            .map(|(c, _)| *c)
            .collect();
        let Some(&cls) = eligible.choose(rng) else {
            continue;
        };
        let mut members: Vec<usize> = by_class[&cls].choose_multiple(rng, need).copied().collect();
        let anomaly = match variant {
            Variant::Clean => None,
            _ => {
                let others: Vec<u32> = by_class
                    .keys()
                    .filter(|&&o| {
                        o != cls
                            && match variant {
                                Variant::SameCoarse => coarse_of.get(&o) == coarse_of.get(&cls),
                                _ => coarse_of.get(&o) != coarse_of.get(&cls),
                            }
                    })
                    .copied()
                    .collect();
                let Some(&a) = others.choose(rng) else {
                    continue;
                };
                let Some(&photo) = by_class[&a].choose(rng) else {
                    continue;
                };
                let pos = rng.random_range(0..=members.len());
                members.insert(pos, photo);
                Some(pos)
            }
        };
        if variant == Variant::Clean {
            members.shuffle(rng);
        }
        sets.push(EvalSet { members, anomaly });
    }
    Ok(sets)
}

/// Outcome counts of one configuration on one variant.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    /// Sets.
    pub sets: usize,
    /// Exactly the anomaly flagged (for clean rows: nothing flagged).
    pub success: usize,
    /// Highest score is the anomaly.
    pub top1: usize,
    /// Anything flagged.
    pub flagged_any: usize,
}

impl Counts {
    fn rate(n: usize, d: usize) -> f64 {
        if d == 0 {
            0.0
        } else {
            100.0 * n as f64 / d as f64
        }
    }
    /// Success rate in percent.
    pub fn success_pct(&self) -> f64 {
        Self::rate(self.success, self.sets)
    }
    /// Top-1 rate in percent.
    pub fn top1_pct(&self) -> f64 {
        Self::rate(self.top1, self.sets)
    }
    /// Rows with any flag, in percent (the false-alarm rate on clean rows).
    pub fn flagged_pct(&self) -> f64 {
        Self::rate(self.flagged_any, self.sets)
    }
}

/// Scores a rule on sets.
pub fn score_sets(
    embeddings: &[ConceptEmbedding],
    sets: &[EvalSet],
    rule: &Rule,
) -> Result<Counts, PerceptionError> {
    let mut c = Counts::default();
    for s in sets {
        let row: Vec<ConceptEmbedding> = s.members.iter().map(|&i| embeddings[i].clone()).collect();
        let r = rule.apply(&row)?;
        c.sets += 1;
        if !r.flagged.is_empty() {
            c.flagged_any += 1;
        }
        match s.anomaly {
            Some(a) => {
                if r.flagged == vec![a] {
                    c.success += 1;
                }
                if r.top1() == Some(a) {
                    c.top1 += 1;
                }
            }
            None => {
                if r.flagged.is_empty() {
                    c.success += 1;
                }
            }
        }
    }
    Ok(c)
}

/// The whisker grid searched by calibration.
pub const WHISKER_GRID: [f64; 24] = [
    1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 14.0, 16.0,
    18.0, 20.0, 24.0, 28.0, 32.0, 40.0,
];

/// The `concept` slices of the embeddings of a set's members.
fn set_slices(embeddings: &[ConceptEmbedding], set: &EvalSet, concept: Concept) -> Vec<Vec<f32>> {
    set.members
        .iter()
        .map(|&i| embeddings[i].slice(concept))
        .collect()
}

/// The smallest grid whisker whose top-1-only boxplot rule keeps the false-alarm rate on
/// `clean` at or below `target` (a fraction); the largest grid value if none does.
pub fn calibrate_whisker(
    embeddings: &[ConceptEmbedding],
    clean: &[EvalSet],
    concept: Concept,
    metric: Metric,
    target: f64,
) -> Result<f64, PerceptionError> {
    // max over rows of (top score - Q3) / IQR decides the flag at each whisker.
    let ratios = clean_statistics(embeddings, clean, concept, |v| {
        let mut sums = row_sums(v, metric)?;
        sums.sort_by(f64::total_cmp);
        let q1 = quantile_sorted(&sums, 0.25);
        let q3 = quantile_sorted(&sums, 0.75);
        let top = sums.last().copied().unwrap_or(0.0);
        let iqr = q3 - q1;
        Ok(if iqr > 0.0 {
            (top - q3) / iqr
        } else if top > q3 {
            f64::INFINITY
        } else {
            0.0
        })
    })?;
    Ok(smallest_passing(&WHISKER_GRID, &ratios, target, 1e-12))
}

/// The smallest value `g` of `grid` for which at most a `target` fraction of `stats` exceed
/// `g * (1 + tol)` (the grid's last value when none does).
fn smallest_passing(grid: &[f64], stats: &[f64], target: f64, tol: f64) -> f64 {
    for &g in grid {
        let fa = stats.iter().filter(|&&x| x > g * (1.0 + tol)).count() as f64
            / stats.len().max(1) as f64;
        if fa <= target {
            return g;
        }
    }
    grid.last().copied().unwrap_or(0.0)
}

/// The smallest ratio on [`ratio_grid`] for which the median-ratio rule keeps
/// the false-alarm rate on `clean` at or below `target`.
pub fn calibrate_ratio(
    embeddings: &[ConceptEmbedding],
    clean: &[EvalSet],
    concept: Concept,
    metric: Metric,
    target: f64,
) -> Result<f64, PerceptionError> {
    calibrate_statistic(embeddings, clean, concept, target, |v| {
        median_ratio_statistic(v, metric)
    })
}

/// The same calibration for the k-NN ratio rule with noise floor `floor`
/// ([`super::outlier::knn_ratio_floor`]; 0 = [`super::outlier::knn_ratio`]).
pub fn calibrate_knn_ratio(
    embeddings: &[ConceptEmbedding],
    clean: &[EvalSet],
    concept: Concept,
    metric: Metric,
    target: f64,
    floor: f64,
) -> Result<f64, PerceptionError> {
    calibrate_statistic(embeddings, clean, concept, target, |v| {
        knn_ratio_statistic_floor(v, metric, floor)
    })
}

fn calibrate_statistic(
    embeddings: &[ConceptEmbedding],
    clean: &[EvalSet],
    concept: Concept,
    target: f64,
    statistic: impl Fn(&[Vec<f32>]) -> Result<f64, super::outlier::OutlierError>,
) -> Result<f64, PerceptionError> {
    let stats = clean_statistics(embeddings, clean, concept, statistic)?;
    Ok(smallest_passing(&ratio_grid(), &stats, target, 1e-6))
}

/// `statistic` of every clean row's slices.
fn clean_statistics(
    embeddings: &[ConceptEmbedding],
    clean: &[EvalSet],
    concept: Concept,
    statistic: impl Fn(&[Vec<f32>]) -> Result<f64, super::outlier::OutlierError>,
) -> Result<Vec<f64>, PerceptionError> {
    let mut stats = Vec::with_capacity(clean.len());
    for s in clean {
        stats.push(statistic(&set_slices(embeddings, s, concept))?);
    }
    Ok(stats)
}

/// The threshold of the global rule with statistic `stat` for which at most a `target`
/// fraction of the `clean` rows flag anything: the `floor(target * n) + 1`-th largest top
/// score of the clean rows (rows score above it strictly), nudged up by one part in 10^9 so
/// that the value survives a JSON round trip.
pub fn calibrate_global(
    embeddings: &[ConceptEmbedding],
    clean: &[EvalSet],
    concept: Concept,
    metric: Metric,
    stat: GlobalStat,
    target: f64,
) -> Result<f64, PerceptionError> {
    let mut stats = clean_statistics(embeddings, clean, concept, |v| {
        global_statistic(v, metric, stat)
    })?;
    stats.sort_by(|a, b| b.total_cmp(a));
    let allowed = ((target.clamp(0.0, 1.0) * stats.len() as f64) + 1e-9).floor() as usize;
    Ok(stats.get(allowed).copied().unwrap_or(0.0) * (1.0 + 1e-9))
}

/// The global-threshold rules (one per statistic with a threshold), at most one flag.
pub fn global_rules(
    concept: Concept,
    metric: Metric,
    thresholds: &[(GlobalStat, f64)],
) -> Vec<(String, Rule)> {
    thresholds
        .iter()
        .map(|&(stat, t)| {
            (
                format!("global-{}", stat.name()),
                Rule {
                    kind: RuleKind::Global { stat },
                    metric,
                    concept,
                    whisker: t,
                    max_flags: Some(1),
                    floor: 0.0,
                },
            )
        })
        .collect()
}

/// The global-threshold rules as a table: per (model, concept) the top-1 rate and, for each
/// statistic, the frozen threshold and its success / false-alarm rates.
pub fn format_global_table(results: &[ConfigResult]) -> String {
    let mut keys: Vec<(String, Concept)> = Vec::new();
    for r in results.iter().filter(|r| r.rule.starts_with("global-")) {
        if !keys.contains(&(r.model.clone(), r.concept)) {
            keys.push((r.model.clone(), r.concept));
        }
    }
    let mut s = String::from("| model (features) | top-1 other | top-1 same |");
    for st in GlobalStat::ALL {
        let n = st.name();
        s.push_str(&format!(
            " global {n}: threshold | other | same | false alarms |"
        ));
    }
    s.push('\n');
    s.push_str(&format!(
        "|---|---|---|{}\n",
        "---|".repeat(4 * GlobalStat::ALL.len())
    ));
    let pct = |x: f64| format!("{x:.1} %");
    for (m, c) in keys {
        let find = |rule: &str| {
            results
                .iter()
                .find(|r| r.model == m && r.concept == c && r.rule == rule)
        };
        let any = GlobalStat::ALL
            .iter()
            .find_map(|st| find(&format!("global-{}", st.name())));
        s.push_str(&format!(
            "| {m} ({}) | {} | {} |",
            c.name(),
            any.map_or("-".into(), |r| pct(r.other_coarse.top1_pct())),
            any.map_or("-".into(), |r| if r.same_coarse.sets == 0 {
                "-".into()
            } else {
                pct(r.same_coarse.top1_pct())
            }),
        ));
        for st in GlobalStat::ALL {
            match find(&format!("global-{}", st.name())) {
                Some(r) => s.push_str(&format!(
                    " {:.4} | {} | {} | {} |",
                    r.whisker,
                    pct(r.other_coarse.success_pct()),
                    if r.same_coarse.sets == 0 {
                        "-".into()
                    } else {
                        pct(r.same_coarse.success_pct())
                    },
                    pct(r.clean.flagged_pct())
                )),
                None => s.push_str(" - | - | - | - |"),
            }
        }
        s.push('\n');
    }
    s
}

/// The ratio grid of the calibration: 1.00, 1.05, ..., 5.00, then 5.25, 5.50, ..., 50.00
/// (cosine distances need large ratios).
pub fn ratio_grid() -> Vec<f64> {
    (0..=80)
        .map(|k| 1.0 + 0.05 * f64::from(k))
        .chain((1..=180).map(|k| 5.0 + 0.25 * f64::from(k)))
        .collect()
}

/// One line of the results table.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ConfigResult {
    /// Encoder name.
    pub model: String,
    /// Concept slice.
    pub concept: Concept,
    /// `agglomerative`, `boxplot` (paper, whisker 1.5), `boxplot-calibrated`,
    /// `median-ratio-calibrated` or `knn-ratio-calibrated`.
    pub rule: String,
    /// Whisker used.
    pub whisker: f64,
    /// Other-coarse-class sets.
    pub other_coarse: Counts,
    /// Same-coarse-class sets.
    pub same_coarse: Counts,
    /// Clean rows (`flagged_pct` = false-alarm rate).
    pub clean: Counts,
}

/// The rules of the table for one (model, concept): agglomerative (average linkage, 1.5),
/// boxplot (1.5) and, with a whisker, the calibrated top-1 boxplot, with a ratio, the
/// calibrated median-ratio rule, and with a k-NN ratio, the calibrated k-NN ratio rule.
pub fn table_rules(
    concept: Concept,
    metric: Metric,
    calibrated: Option<f64>,
    ratio: Option<f64>,
    knn: Option<f64>,
    floor: f64,
) -> Vec<(String, Rule)> {
    let mut v = vec![
        (
            "agglomerative".to_string(),
            Rule {
                kind: RuleKind::Agglomerative {
                    linkage: Linkage::Average,
                },
                metric,
                concept,
                whisker: 1.5,
                max_flags: None,
                floor: 0.0,
            },
        ),
        (
            "boxplot".to_string(),
            Rule {
                kind: RuleKind::Boxplot,
                metric,
                concept,
                whisker: 1.5,
                max_flags: None,
                floor: 0.0,
            },
        ),
    ];
    if let Some(w) = calibrated {
        v.push((
            "boxplot-calibrated".to_string(),
            Rule {
                kind: RuleKind::Boxplot,
                metric,
                concept,
                whisker: w,
                max_flags: Some(1),
                floor: 0.0,
            },
        ));
    }
    if let Some(r) = ratio {
        v.push((
            "median-ratio-calibrated".to_string(),
            Rule {
                kind: RuleKind::MedianRatio,
                metric,
                concept,
                whisker: r,
                max_flags: Some(1),
                floor: 0.0,
            },
        ));
    }
    if let Some(r) = knn {
        v.push((
            "knn-ratio-calibrated".to_string(),
            Rule {
                kind: RuleKind::KnnRatio,
                metric,
                concept,
                whisker: r,
                max_flags: Some(1),
                floor,
            },
        ));
    }
    v
}

/// A progress bar for embedding photos.
pub fn embed_bar(len: usize, name: &str) -> ProgressBar {
    let pb = ProgressBar::new(len as u64);
    pb.set_style(
        ProgressStyle::with_template(&format!(
            "embedding {name:<16} {{bar:30}} {{pos}}/{{len}} ({{per_sec}})"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb
}

/// Formats the results as the paper's table plus the extra columns.
pub fn format_table(results: &[ConfigResult]) -> String {
    let mut keys: Vec<(String, Concept)> = Vec::new();
    for r in results {
        if !keys.contains(&(r.model.clone(), r.concept)) {
            keys.push((r.model.clone(), r.concept));
        }
    }
    let find = |m: &str, c: Concept, rule: &str| {
        results
            .iter()
            .find(|r| r.model == m && r.concept == c && r.rule == rule)
    };
    let mut s = String::new();
    s.push_str("| model (features) | agglo. other | boxplot other | boxplot other top-1 | boxplot same | boxplot same top-1 | false alarms agglo. | false alarms boxplot | calibrated boxplot: whisker | other | same | false alarms | median-ratio: ratio | other | same | false alarms | k-NN ratio: ratio | other | same | false alarms |\n");
    s.push_str(
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for (m, c) in keys {
        let a = find(&m, c, "agglomerative");
        let b = find(&m, c, "boxplot");
        let k = find(&m, c, "boxplot-calibrated");
        let q = find(&m, c, "median-ratio-calibrated");
        let kn = find(&m, c, "knn-ratio-calibrated");
        let pct = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.1} %"));
        // a calibrated rule's four cells: its whisker or ratio, other, same, false alarms
        let calibrated = |r: Option<&ConfigResult>, w: String| {
            format!(
                "{w} | {} | {} | {}",
                pct(r.map(|r| r.other_coarse.success_pct())),
                pct(r.map(|r| r.same_coarse.success_pct())),
                pct(r.map(|r| r.clean.flagged_pct()))
            )
        };
        s.push_str(&format!(
            "| {m} ({}) | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            c.name(),
            pct(a.map(|r| r.other_coarse.success_pct())),
            pct(b.map(|r| r.other_coarse.success_pct())),
            pct(b.map(|r| r.other_coarse.top1_pct())),
            pct(b.map(|r| r.same_coarse.success_pct())),
            pct(b.map(|r| r.same_coarse.top1_pct())),
            pct(a.map(|r| r.clean.flagged_pct())),
            pct(b.map(|r| r.clean.flagged_pct())),
            calibrated(k, k.map_or("-".to_string(), |r| format!("{}", r.whisker))),
            calibrated(
                q,
                q.map_or("-".to_string(), |r| format!("{:.2}", r.whisker))
            ),
            calibrated(
                kn,
                kn.map_or("-".to_string(), |r| format!("{:.2}", r.whisker))
            ),
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use std::path::PathBuf;

    fn entries() -> Vec<Entry> {
        // 4 fine classes in 2 coarse classes, 12 photos each.
        (0..48)
            .map(|i| Entry {
                path: PathBuf::from(format!("{i}.jpg")),
                fine: (i / 12) as u32,
                coarse: (i / 24) as u32,
            })
            .collect()
    }

    /// Clean rows of near-identical embeddings (noise of 0.001-0.01): scale-free, the
    /// calibration must raise the ratio past the noise; with a floor above the noise, the
    /// lowest ratio of the grid already keeps every clean row quiet.
    #[test]
    fn knn_ratio_calibration_with_a_noise_floor() {
        let emb: Vec<ConceptEmbedding> = (0..40)
            .map(|i| ConceptEmbedding {
                colour: vec![1.0 + 0.001 * (i % 7) as f32 + if i % 5 == 0 { 0.01 } else { 0.0 }],
                content: vec![0.0],
            })
            .collect();
        let clean: Vec<EvalSet> = (0..8)
            .map(|r| EvalSet {
                members: (r * 5..r * 5 + 5).collect(),
                anomaly: None,
            })
            .collect();
        let c = Concept::Colour;
        let m = Metric::Euclidean;
        let free = calibrate_knn_ratio(&emb, &clean, c, m, 0.0, 0.0).unwrap();
        let floored = calibrate_knn_ratio(&emb, &clean, c, m, 0.0, 0.1).unwrap();
        assert!(free > 2.0, "pixel noise sets the scale-free ratio: {free}");
        assert_eq!(floored, 1.0);
        // the rules of the table carry the floor into the k-NN column only
        let rules = table_rules(c, m, Some(9.0), Some(3.0), Some(floored), 0.1);
        for (name, r) in rules {
            let want = if name == "knn-ratio-calibrated" {
                0.1
            } else {
                0.0
            };
            assert_eq!(r.floor, want, "{name}");
        }
    }

    #[test]
    fn ratio_grid_is_increasing_and_reaches_fifty() {
        let g = ratio_grid();
        assert_eq!(g[0], 1.0);
        assert!((g[80] - 5.0).abs() < 1e-12);
        assert!((g[g.len() - 1] - 50.0).abs() < 1e-12);
        assert!(g.windows(2).all(|w| w[1] > w[0]));
    }

    #[test]
    fn sets_have_the_promised_structure() {
        let e = entries();
        let mut rng = Pcg64::seed_from_u64(1);
        for v in [Variant::OtherCoarse, Variant::SameCoarse, Variant::Clean] {
            let sets = make_sets(&e, v, 50, (5, 9), &mut rng).unwrap();
            assert_eq!(sets.len(), 50);
            for s in &sets {
                let mut m = s.members.clone();
                m.sort_unstable();
                m.dedup();
                assert_eq!(m.len(), s.members.len(), "distinct photos");
                let cls = |i: usize| e[i].fine;
                match s.anomaly {
                    None => {
                        assert_eq!(v, Variant::Clean);
                        assert!((6..=10).contains(&s.members.len()));
                        assert!(s.members.iter().all(|&i| cls(i) == cls(s.members[0])));
                    }
                    Some(a) => {
                        assert!((6..=10).contains(&s.members.len()));
                        let maj = s
                            .members
                            .iter()
                            .enumerate()
                            .find(|(j, _)| *j != a)
                            .map(|(_, &i)| i)
                            .unwrap();
                        assert!(s
                            .members
                            .iter()
                            .enumerate()
                            .all(|(j, &i)| (j == a) != (cls(i) == cls(maj))));
                        let same = e[s.members[a]].coarse == e[maj].coarse;
                        assert_eq!(same, v == Variant::SameCoarse);
                    }
                }
            }
        }
        // Too few photos: an error, not a hang.
        assert!(make_sets(&e[..4], Variant::Clean, 5, (5, 9), &mut rng).is_err());
    }
}
