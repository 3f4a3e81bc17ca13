//! Calibration of the pipeline's decision thresholds on a tuning set of rendered shelves.
//!
//! Renders variants of `scenarios/misplaced_item.yaml` (clean, one misplaced carton, one lying
//! carton, a row with a minority of two) in 6 colour pairs x 4 render seeds (3000-3003; every
//! other test renders with the scenarios' own seeds, below 100), runs the pipeline's
//! perception stage on each, and measures each rule's statistic on clean rows and on
//! anomalous rows:
//!
//! - misplaced: the global rule's statistic (the row's top nearest-neighbour distance) against
//!   the pipeline's frozen threshold (`PerceptionConfig::pipeline()`, tuned on real photos);
//! - misaligned: the largest aspect factor (box w/h over the row's median, or its inverse)
//!   against `anomaly_types::MISALIGNED_FACTOR`;
//! - rearranged: the two-cluster between/within ratio (splits with a minority of at least 2)
//!   against `anomaly_types::REARRANGED_RATIO`.
//!
//! Each threshold must lie strictly between the largest clean value and the smallest anomalous
//! value; the margins are printed (`cargo test --test perception_calibration -- --nocapture`)
//! and recorded in `docs/perception.md` ("Pipeline thresholds: calibration").

use std::path::Path;

use shelfbot::perception::anomaly_types::{MISALIGNED_FACTOR, REARRANGED_RATIO};
use shelfbot::perception::config::PIPELINE_ENCODER;
use shelfbot::perception::scene::pipeline_rule;
use shelfbot::pipeline::perceive::{perceive_with, PerceiveOptions, Perception, RowPerception};
use shelfbot::scenario::Scenario;

const SCENARIO: &str = "scenarios/misplaced_item.yaml";
const BOTTOM: &str = "[m2, m3, m4, ~, m5, m6, m7, ~]";
const TOP: &str = "[j1, j2, j3, m1, j4, j5, j6, j7]";
const JUICE: &str = "{ id: juice, colour: [236, 140, 30] }";
const MILK: &str = "{ id: milk, colour: [40, 90, 200] }";

/// Colour pairs (row A's group, row B's group): well apart, close in hue, dark, light.
const PAIRS: [([u8; 3], [u8; 3]); 6] = [
    ([236, 140, 30], [40, 90, 200]),
    ([200, 30, 30], [40, 160, 60]),
    ([230, 200, 40], [120, 40, 150]),
    ([20, 20, 20], [240, 240, 250]),
    ([200, 30, 30], [236, 140, 30]),
    ([40, 90, 200], [40, 160, 60]),
];
const SEEDS: std::ops::Range<u64> = 3000..3004;

/// A statistic's range over samples, with where its extremes came from.
#[derive(Default)]
struct Range {
    min: f64,
    max: f64,
    n: usize,
    at_min: String,
    at_max: String,
}

impl Range {
    fn add(&mut self, v: f64, at: &str) {
        if self.n == 0 || v < self.min {
            self.min = v;
            self.at_min = at.to_string();
        }
        if self.n == 0 || v > self.max {
            self.max = v;
            self.at_max = at.to_string();
        }
        self.n += 1;
    }
}

fn perceive(text: &str, seed: u64) -> Perception {
    let s = Scenario::from_str(text, Path::new(SCENARIO)).expect("scenario loads");
    let opts = PerceiveOptions {
        seed: Some(seed),
        ..PerceiveOptions::default()
    };
    let p = perceive_with(&s, &opts).expect("perception runs");
    assert_eq!(p.encoder, PIPELINE_ENCODER, "the pipeline's encoder");
    p
}

fn row<'a>(p: &'a Perception, id: &str) -> &'a RowPerception {
    p.rows.iter().find(|r| r.row == id).expect("row")
}

/// The global rule's statistic of a judged row: its top score (nearest-neighbour distance).
fn knn_stat(r: &RowPerception) -> Option<f64> {
    let rep = r.report.as_ref()?;
    Some(rep.scores.iter().copied().fold(0.0, f64::max))
}

/// Each box's aspect factor against the row's median aspect (rows of 3 or more boxes).
fn aspect_factors(r: &RowPerception) -> Vec<(Option<String>, f64)> {
    let mut a: Vec<f64> = r.boxes.iter().map(|b| b.aspect).collect();
    if a.len() < 3 {
        return Vec::new();
    }
    a.sort_by(f64::total_cmp);
    let n = a.len();
    let m = if n % 2 == 1 {
        a[n / 2]
    } else {
        (a[n / 2 - 1] + a[n / 2]) / 2.0
    };
    r.boxes
        .iter()
        .map(|b| (b.item.clone(), (b.aspect / m).max(m / b.aspect)))
        .collect()
}

/// The two-cluster ratio when the split's minority has at least 2 items (else the rule cannot
/// fire whatever the ratio).
fn split_ratio(r: &RowPerception) -> Option<f64> {
    let c = r.clusters.as_ref()?;
    (c.minority.len() >= 2).then_some(c.ratio)
}

fn margin(name: &str, threshold: f64, clean: &Range, anomalous: &Range) -> String {
    format!(
        "| {name} | {threshold:.2} | {:.2} - {:.2} ({}) | {:.2} - {:.2} ({}) | x{:.2} | x{:.2} |",
        clean.min,
        clean.max,
        clean.n,
        anomalous.min,
        anomalous.max,
        anomalous.n,
        threshold / clean.max,
        anomalous.min / threshold
    )
}

#[test]
fn every_threshold_separates_clean_rows_from_anomalous_ones() {
    let base = std::fs::read_to_string(SCENARIO).unwrap();
    assert!(base.contains(JUICE) && base.contains(MILK) && base.contains(BOTTOM));
    let (mut knn_clean, mut knn_anom) = (Range::default(), Range::default());
    let (mut asp_clean, mut asp_anom) = (Range::default(), Range::default());
    let (mut split_clean, mut split_anom) = (Range::default(), Range::default());
    for (a, b) in PAIRS {
        let coloured = base
            .replace(
                JUICE,
                &format!("{{ id: juice, colour: [{}, {}, {}] }}", a[0], a[1], a[2]),
            )
            .replace(
                MILK,
                &format!("{{ id: milk, colour: [{}, {}, {}] }}", b[0], b[1], b[2]),
            );
        let clean = coloured
            .replace(BOTTOM, "[m2, m3, m4, m1, m5, m6, m7, ~]")
            .replace(TOP, "[j1, j2, j3, ~, j4, j5, j6, j7]");
        let lying = clean.replace(
            "{ id: j5, group: juice }",
            "{ id: j5, group: juice, orientation: lying }",
        );
        let two = coloured
            .replace(BOTTOM, "[m2, m3, m4, j5, m5, m6, j6, ~]")
            .replace(TOP, "[j1, j2, j3, m1, j4, m7, j7, ~]");
        for seed in SEEDS {
            // Clean shelf: every row is a clean sample of every statistic.
            let p = perceive(&clean, seed);
            for r in &p.rows {
                if let Some(s) = knn_stat(r) {
                    knn_clean.add(s, &format!("{a:?}/{b:?} seed {seed} {}", r.row));
                }
                for (_, f) in aspect_factors(r) {
                    asp_clean.add(f, &format!("{a:?}/{b:?} seed {seed} {}", r.row));
                }
                if let Some(s) = split_ratio(r) {
                    split_clean.add(s, &format!("{a:?}/{b:?} seed {seed} {}", r.row));
                }
            }
            // One misplaced carton (m1 among the juice): the top row is anomalous for the
            // concept rule, the bottom row clean.
            let p = perceive(&coloured, seed);
            let top = row(&p, "a-top");
            knn_anom.add(
                knn_stat(top).expect("a-top judged"),
                &format!("{a:?}/{b:?} seed {seed} a-top"),
            );
            assert_eq!(top.boxes.len(), 8, "{a:?}/{b:?} seed {seed}: boxes");
            if let Some(s) = knn_stat(row(&p, "a-bottom")) {
                knn_clean.add(
                    s,
                    &format!("{a:?}/{b:?} seed {seed} a-bottom (misplaced shelf)"),
                );
            }
            // One lying carton.
            let p = perceive(&lying, seed);
            for (item, f) in aspect_factors(row(&p, "a-top")) {
                if item.as_deref() == Some("j5") {
                    asp_anom.add(f, &format!("{a:?}/{b:?} seed {seed} j5"));
                } else {
                    asp_clean.add(f, &format!("{a:?}/{b:?} seed {seed} a-top (lying shelf)"));
                }
            }
            // Two of the other row's cartons in each row: both rows rearranged.
            let p = perceive(&two, seed);
            for r in &p.rows {
                split_anom.add(
                    split_ratio(r).unwrap_or(0.0),
                    &format!("{a:?}/{b:?} seed {seed} {}", r.row),
                );
            }
        }
    }
    let table = [
        "| rule | threshold | clean rows: range (n) | anomalous: range (n) | threshold / clean max | anomalous min / threshold |".to_string(),
        "|---|---|---|---|---|---|".to_string(),
        margin("misplaced: global NN distance", pipeline_rule().whisker, &knn_clean, &knn_anom),
        margin("misaligned: aspect factor", MISALIGNED_FACTOR, &asp_clean, &asp_anom),
        margin("rearranged: cluster ratio", REARRANGED_RATIO, &split_clean, &split_anom),
    ];
    eprintln!("{}", table.join("\n"));
    for (name, c, an) in [
        ("global NN distance", &knn_clean, &knn_anom),
        ("aspect factor", &asp_clean, &asp_anom),
        ("cluster ratio", &split_clean, &split_anom),
    ] {
        eprintln!(
            "{name}: clean max at {}; anomalous min at {}",
            c.at_max, an.at_min
        );
    }
    for (name, t, c, an) in [
        (
            "global NN distance",
            pipeline_rule().whisker,
            &knn_clean,
            &knn_anom,
        ),
        ("aspect factor", MISALIGNED_FACTOR, &asp_clean, &asp_anom),
        ("cluster ratio", REARRANGED_RATIO, &split_clean, &split_anom),
    ] {
        assert!(c.n > 0 && an.n > 0, "{name}: no samples");
        assert!(c.max < t, "{name}: a clean row reaches {} >= {t}", c.max);
        assert!(
            an.min > t,
            "{name}: an anomalous row stays at {} <= {t}",
            an.min
        );
    }
}
