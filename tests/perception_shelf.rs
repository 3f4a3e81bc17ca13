//! Rendered shelves: the classical detector's recall at IoU 0.5, and row-wise detection with the
//! colour histogram (ground-truth and classical localisation, bad input).

use image::RgbImage;
use shelfbot::perception::detect::RowStatus;
use shelfbot::perception::localise::{classical_detect, ClassicalParams};
use shelfbot::perception::{
    detect_row_anomalies, render_shelf, Appearance, ColourHistogram, Localisation, PerceptionError,
    RowSpec, Rule, ShelfSpec, SlotSpec,
};

const PALETTE: [[u8; 3]; 6] = [
    [200, 30, 30],
    [30, 90, 200],
    [40, 160, 60],
    [230, 200, 40],
    [120, 40, 150],
    [20, 20, 20],
];

fn row(
    id: &str,
    n: usize,
    group: &str,
    colour: [u8; 3],
    odd: Option<(usize, &str, [u8; 3])>,
) -> RowSpec {
    RowSpec {
        slots: (0..n)
            .map(|i| {
                let (g, c) = match odd {
                    Some((k, g, c)) if k == i => (g, c),
                    _ => (group, colour),
                };
                SlotSpec {
                    item_id: format!("{id}-{i}"),
                    appearance: Appearance::Procedural {
                        group: g.to_string(),
                        colour: c,
                    },
                }
            })
            .collect(),
    }
}

#[test]
fn classical_detector_finds_95_percent_of_boxes() {
    let (mut found, mut total) = (0usize, 0usize);
    for seed in 0..6u64 {
        let rows = (0..3)
            .map(|r| {
                let c = PALETTE[(seed as usize + r) % PALETTE.len()];
                let o = PALETTE[(seed as usize + r + 3) % PALETTE.len()];
                row(
                    &format!("s{seed}r{r}"),
                    5 + r + seed as usize % 3,
                    &format!("g{r}"),
                    c,
                    Some((2, "odd", o)),
                )
            })
            .collect();
        let mut spec = ShelfSpec::new(rows);
        spec.seed = seed;
        let shelf = render_shelf(&spec).unwrap();
        let det = classical_detect(&shelf.image, &ClassicalParams::default()).unwrap();
        assert_eq!(det.len(), 3, "seed {seed}: rows");
        for gt in &shelf.rows {
            for b in &gt.boxes {
                total += 1;
                if det.iter().flatten().any(|d| d.iou(&b.bbox) >= 0.5) {
                    found += 1;
                }
            }
        }
    }
    let recall = found as f64 / total as f64;
    assert!(recall >= 0.95, "recall {recall} ({found}/{total})");
}

#[test]
fn histogram_flags_the_odd_package_with_gt_and_classical_boxes() {
    let spec = ShelfSpec::new(vec![
        row(
            "a",
            7,
            "cola",
            [200, 30, 30],
            Some((4, "water", [30, 90, 200])),
        ),
        row("b", 6, "milk", [240, 240, 250], None),
        row("c", 2, "tea", [40, 160, 60], None),
    ]);
    let shelf = render_shelf(&spec).unwrap();
    let enc = ColourHistogram::default();
    let rule = Rule::default();
    let gt = detect_row_anomalies(
        &shelf.image,
        &Localisation::from_rows(&shelf.rows),
        &enc,
        &rule,
    )
    .unwrap();
    assert_eq!(gt[0].flagged_ids(), vec!["a-4"]);
    // (The 16-bin histogram is brittle on near-white packages under lighting jitter: a clean
    // row may raise a false alarm here, which is what the evaluation measures.)
    assert_eq!(gt[1].status, RowStatus::Judged);
    assert_eq!(gt[1].items.len(), 6);
    assert_eq!(
        gt[2].status,
        RowStatus::NotEnoughItems {
            found: 2,
            needed: 3
        }
    );
    let cl = detect_row_anomalies(&shelf.image, &Localisation::Classical, &enc, &rule).unwrap();
    assert_eq!(cl.len(), 3);
    assert_eq!(cl[0].items.len(), 7);
    assert_eq!(cl[0].flagged, vec![4]);
    assert!(cl[0].items[4].bbox.iou(&shelf.rows[0].boxes[4].bbox) > 0.5);
}

#[test]
fn bad_input_is_an_error_or_not_enough_items() {
    let enc = ColourHistogram::default();
    let rule = Rule::default();
    let empty = RgbImage::new(0, 0);
    assert!(matches!(
        detect_row_anomalies(&empty, &Localisation::Classical, &enc, &rule),
        Err(PerceptionError::EmptyImage { .. })
    ));
    // A blank wall: no rows at all, not a panic.
    let blank = RgbImage::from_pixel(200, 100, image::Rgb([200, 200, 200]));
    assert!(
        detect_row_anomalies(&blank, &Localisation::Classical, &enc, &rule)
            .unwrap()
            .is_empty()
    );
    // One item, and a zero-variance row (identical crops).
    let one = Localisation::GroundTruth(vec![vec![shelfbot::perception::detect::ItemBox {
        id: "x".into(),
        bbox: shelfbot::perception::BBox {
            x: 0,
            y: 0,
            w: 10,
            h: 10,
        },
    }]]);
    let r = detect_row_anomalies(&blank, &one, &enc, &rule).unwrap();
    assert_eq!(
        r[0].status,
        RowStatus::NotEnoughItems {
            found: 1,
            needed: 3
        }
    );
    let same = Localisation::GroundTruth(vec![(0..5)
        .map(|i| shelfbot::perception::detect::ItemBox {
            id: format!("{i}"),
            bbox: shelfbot::perception::BBox {
                x: 20 * i,
                y: 0,
                w: 10,
                h: 10,
            },
        })
        .collect()]);
    let r = detect_row_anomalies(&blank, &same, &enc, &rule).unwrap();
    assert_eq!(r[0].status, RowStatus::Judged);
    assert!(r[0].flagged.is_empty());
    // A box outside the image.
    let out = Localisation::GroundTruth(vec![vec![
        shelfbot::perception::detect::ItemBox {
            id: "o".into(),
            bbox: shelfbot::perception::BBox {
                x: 195,
                y: 0,
                w: 10,
                h: 10
            },
        };
        3
    ]]);
    assert!(matches!(
        detect_row_anomalies(&blank, &out, &enc, &rule),
        Err(PerceptionError::BadBox { .. })
    ));
    // An unreadable file.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("broken.png");
    std::fs::write(&p, b"not a png").unwrap();
    assert!(matches!(
        shelfbot::perception::shelf::load_rgb(&p),
        Err(PerceptionError::ImageRead { .. })
    ));
}

/// Recall on shelves of real photos (Grocery Store classes), when the shared data is present.
#[test]
fn classical_detector_recall_on_photo_shelves() {
    let root = std::path::PathBuf::from("../shared/data/grocery");
    if !root.join("classes.csv").exists() {
        eprintln!("skipped: no ../shared/data/grocery");
        return;
    }
    let ds = shelfbot::perception::dataset::Dataset::open(&root).unwrap();
    let names: Vec<String> = ds.classes.iter().map(|c| c.name.clone()).collect();
    let (mut found, mut total) = (0usize, 0usize);
    for seed in 0..4u64 {
        let rows = (0..3)
            .map(|r| RowSpec {
                slots: (0..7)
                    .map(|s| SlotSpec {
                        item_id: format!("{r}-{s}"),
                        appearance: Appearance::Dataset {
                            root: root.clone(),
                            class: names[(seed as usize * 7 + r * 3 + usize::from(s == 2) * 11)
                                % names.len()]
                            .clone(),
                            variant: Some(s as u64),
                        },
                    })
                    .collect(),
            })
            .collect();
        let mut spec = ShelfSpec::new(rows);
        spec.seed = seed;
        let shelf = render_shelf(&spec).unwrap();
        let det = classical_detect(&shelf.image, &ClassicalParams::default()).unwrap();
        for gt in &shelf.rows {
            for b in &gt.boxes {
                total += 1;
                if det.iter().flatten().any(|d| d.iou(&b.bbox) >= 0.5) {
                    found += 1;
                }
            }
        }
    }
    let recall = found as f64 / total as f64;
    eprintln!("photo-shelf recall {recall:.3} ({found}/{total})");
    assert!(recall >= 0.95, "recall {recall} ({found}/{total})");
}
