//! The ONNX detector (`models/detector.onnx` through tract-onnx): recall at IoU 0.5 and false
//! positives on rendered shelves whose seeds and photos were not used in training (training:
//! render seeds >= 1000 and the first half of each class's train photos; here: seeds < 1000 and
//! the second half), side by side with the classical detector; row-wise detection through
//! `Localisation::Onnx`; bad model files. Feature `onnx`:
//! `cargo test --features onnx --test perception_onnx`.
#![cfg(feature = "onnx")]

use std::path::{Path, PathBuf};

use image::RgbImage;
use shelfbot::perception::dataset::Dataset;
use shelfbot::perception::localise::{classical_detect, ClassicalParams};
use shelfbot::perception::onnx_detect::{default_model_path, OnnxDetector, OnnxParams};
use shelfbot::perception::{
    detect_row_anomalies, render_shelf, Appearance, BBox, ColourHistogram, Localisation,
    PerceptionError, RowSpec, Rule, ShelfSpec, SlotSpec,
};

const PALETTE: [[u8; 3]; 8] = [
    [200, 30, 30],
    [30, 90, 200],
    [40, 160, 60],
    [230, 200, 40],
    [120, 40, 150],
    [20, 20, 20],
    [240, 240, 250],
    [236, 140, 30],
];

/// Matches detections to ground truth: (GT boxes, GT boxes found at IoU >= 0.5, detections
/// that match no GT box at IoU >= 0.5).
#[derive(Debug, Default, Clone, Copy)]
struct Score {
    total: usize,
    found: usize,
    false_pos: usize,
}

impl Score {
    fn add(&mut self, gt: &[BBox], det: &[BBox]) {
        self.total += gt.len();
        self.found += gt
            .iter()
            .filter(|g| det.iter().any(|d| d.iou(g) >= 0.5))
            .count();
        self.false_pos += det
            .iter()
            .filter(|d| gt.iter().all(|g| d.iou(g) < 0.5))
            .count();
    }

    fn recall(&self) -> f64 {
        self.found as f64 / self.total.max(1) as f64
    }
}

impl std::fmt::Display for Score {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "recall {:.3} ({}/{}), {} false positives",
            self.recall(),
            self.found,
            self.total,
            self.false_pos
        )
    }
}

fn gt_boxes(shelf: &shelfbot::perception::RenderedShelf) -> Vec<BBox> {
    shelf
        .rows
        .iter()
        .flat_map(|r| r.boxes.iter().map(|b| b.bbox))
        .collect()
}

fn procedural_row(id: &str, n: usize, group: &str, colour: [u8; 3], odd: [u8; 3]) -> RowSpec {
    RowSpec {
        slots: (0..n)
            .map(|i| SlotSpec {
                item_id: format!("{id}-{i}"),
                appearance: Appearance::Procedural {
                    group: if i == 2 { "odd".into() } else { group.into() },
                    colour: if i == 2 { odd } else { colour },
                },
            })
            .collect(),
    }
}

fn detector() -> OnnxDetector {
    OnnxDetector::load(&default_model_path()).expect("models/detector.onnx loads")
}

#[test]
fn onnx_detector_recall_on_procedural_shelves_vs_classical() {
    let det = detector();
    let (mut onnx, mut classical) = (Score::default(), Score::default());
    let mut rows_ok = 0;
    let shelves = 8u64;
    for seed in 500..500 + shelves {
        let k = seed as usize;
        let rows: Vec<RowSpec> = (0..3)
            .map(|r| {
                procedural_row(
                    &format!("s{seed}r{r}"),
                    4 + (k + r) % 5,
                    &format!("g{seed}-{r}"),
                    PALETTE[(k + r) % PALETTE.len()],
                    PALETTE[(k + r + 3) % PALETTE.len()],
                )
            })
            .collect();
        let mut spec = ShelfSpec::new(rows);
        spec.seed = seed;
        if seed % 2 == 1 {
            spec.item_size = [52, 80];
        }
        let shelf = render_shelf(&spec).unwrap();
        let gt = gt_boxes(&shelf);
        let d = det.detect(&shelf.image).unwrap();
        if d.len() == 3 {
            rows_ok += 1;
        }
        onnx.add(&gt, &d.concat());
        let c = classical_detect(&shelf.image, &ClassicalParams::default()).unwrap();
        classical.add(&gt, &c.concat());
    }
    eprintln!("procedural shelves: onnx {onnx}; classical {classical}");
    assert_eq!(rows_ok, shelves, "every shelf's 3 rows found");
    assert!(onnx.recall() >= 0.95, "onnx recall {onnx:?}");
    assert!(
        onnx.false_pos <= onnx.total / 50,
        "onnx false positives {onnx:?}"
    );
    // Not worse than the classical detector by more than one box in fifty.
    assert!(
        onnx.found + onnx.total / 50 >= classical.found,
        "onnx {onnx:?} vs classical {classical:?}"
    );
}

/// Shelves of real photos: classes of the Grocery Store dataset, photos from the second half
/// of each class's train list (training used the first half).
#[test]
fn onnx_detector_recall_on_photo_shelves_vs_classical() {
    let root = PathBuf::from("../shared/data/grocery");
    if !root.join("classes.csv").exists() {
        eprintln!("skipped: no ../shared/data/grocery");
        return;
    }
    let ds = Dataset::open(&root).unwrap();
    let train = ds.split("train").unwrap();
    let count = |id: u32| train.iter().filter(|e| e.fine == id).count() as u64;
    let classes: Vec<(String, u64)> = ds
        .classes
        .iter()
        .map(|c| (c.name.clone(), count(c.fine)))
        .filter(|(_, n)| *n >= 2)
        .collect();
    let det = detector();
    let (mut onnx, mut classical) = (Score::default(), Score::default());
    for seed in 600..606u64 {
        let k = seed as usize;
        let rows = (0..3)
            .map(|r| RowSpec {
                slots: (0..7)
                    .map(|s| {
                        let (name, n) =
                            &classes[(k * 7 + r * 3 + usize::from(s == 2) * 11) % classes.len()];
                        SlotSpec {
                            item_id: format!("{r}-{s}"),
                            appearance: Appearance::Dataset {
                                root: root.clone(),
                                class: name.clone(),
                                variant: Some(n / 2 + (s as u64) % (n - n / 2)),
                            },
                        }
                    })
                    .collect(),
            })
            .collect();
        let mut spec = ShelfSpec::new(rows);
        spec.seed = seed;
        let shelf = render_shelf(&spec).unwrap();
        let gt = gt_boxes(&shelf);
        onnx.add(&gt, &det.detect(&shelf.image).unwrap().concat());
        let c = classical_detect(&shelf.image, &ClassicalParams::default()).unwrap();
        classical.add(&gt, &c.concat());
    }
    eprintln!("photo shelves: onnx {onnx}; classical {classical}");
    assert!(onnx.recall() >= 0.95, "onnx recall {onnx:?}");
    assert!(
        onnx.false_pos <= onnx.total / 20,
        "onnx false positives {onnx:?}"
    );
}

#[test]
fn localisation_onnx_flags_the_odd_package() {
    let spec = ShelfSpec {
        seed: 501,
        ..ShelfSpec::new(vec![
            procedural_row("a", 7, "cola", [200, 30, 30], [30, 90, 200]),
            procedural_row("b", 2, "tea", [40, 160, 60], [40, 160, 60]),
        ])
    };
    let shelf = render_shelf(&spec).unwrap();
    let loc = Localisation::Onnx {
        model: default_model_path(),
    };
    let rows = detect_row_anomalies(
        &shelf.image,
        &loc,
        &ColourHistogram::default(),
        &Rule::default(),
    )
    .unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0].items.len(), 7);
    assert_eq!(rows[0].flagged, vec![2]);
    assert!(rows[0].items[2].bbox.iou(&shelf.rows[0].boxes[2].bbox) >= 0.5);
    assert_eq!(rows[0].items[0].id, "r0s0");
    assert!(rows[1].flagged.is_empty());
}

#[test]
fn objectness_is_high_on_products_and_low_on_wall_and_board() {
    let spec = ShelfSpec::new(vec![procedural_row(
        "a",
        5,
        "milk",
        [40, 90, 200],
        [236, 140, 30],
    )]);
    let shelf = render_shelf(&spec).unwrap();
    let det = detector();
    let map = det.objectness(&shelf.image).unwrap();
    let w = shelf.image.width() as usize;
    assert_eq!(map.len(), w * shelf.image.height() as usize);
    assert!(map.iter().all(|p| (0.0..=1.0).contains(p)));
    let b = shelf.rows[0].boxes[1].bbox;
    let at = |x: u32, y: u32| map[y as usize * w + x as usize];
    assert!(at(b.x + b.w / 2, b.y + b.h / 2) > 0.9, "product centre");
    assert!(at(4, 4) < 0.1, "wall corner");
    // The board is the 10 pixel rows under the products.
    assert!(at(b.x + b.w / 2, b.y + b.h + 4) < 0.1, "board");
}

fn onnx_err(r: Result<OnnxDetector, PerceptionError>) -> (PathBuf, String) {
    match r {
        Err(PerceptionError::Onnx { path, message }) => (path, message),
        other => panic!("expected an Onnx error, got {other:?}"),
    }
}

#[test]
fn bad_model_files_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    // Missing file: an I/O error naming it.
    let missing = dir.path().join("missing.onnx");
    let e = OnnxDetector::load(&missing).unwrap_err();
    assert!(matches!(&e, PerceptionError::Io { path, .. } if path == &missing));
    assert!(e.to_string().contains("missing.onnx"), "{e}");
    // Not ONNX.
    let junk = dir.path().join("junk.onnx");
    std::fs::write(&junk, b"this is not a protobuf \xff\xfe").unwrap();
    let (path, msg) = onnx_err(OnnxDetector::load(&junk));
    assert_eq!(path, junk);
    assert!(msg.contains("not a loadable ONNX model"), "{msg}");
    // A valid ONNX model with the wrong input (1x1x8x8).
    let wrong = Path::new("tests/fixtures/onnx/wrong-input.onnx");
    let (path, msg) = onnx_err(OnnxDetector::load(wrong));
    assert_eq!(path, wrong);
    assert!(msg.contains("1x3xHxW"), "{msg}");
    // A threshold outside (0, 1).
    let (_, msg) = onnx_err(OnnxDetector::load_with(
        &default_model_path(),
        OnnxParams {
            threshold: 1.5,
            ..OnnxParams::default()
        },
    ));
    assert!(msg.contains("threshold"), "{msg}");
    // Through the row-wise entry point.
    let img = RgbImage::from_pixel(64, 64, image::Rgb([200, 200, 200]));
    let loc = Localisation::Onnx { model: junk };
    assert!(matches!(
        detect_row_anomalies(&img, &loc, &ColourHistogram::default(), &Rule::default()),
        Err(PerceptionError::Onnx { .. })
    ));
    // Empty image, and a blank wall (no rows, not a panic).
    let det = detector();
    assert!(matches!(
        det.detect(&RgbImage::new(0, 0)),
        Err(PerceptionError::EmptyImage { .. })
    ));
    let blank = RgbImage::from_pixel(200, 100, image::Rgb(shelfbot::perception::shelf::WALL));
    assert!(det.detect(&blank).unwrap().is_empty());
}

#[test]
fn cli_detect_with_the_onnx_detector() {
    let dir = tempfile::tempdir().unwrap();
    let spec = ShelfSpec {
        seed: 503,
        ..ShelfSpec::new(vec![procedural_row(
            "c",
            6,
            "cola",
            [200, 30, 30],
            [40, 110, 210],
        )])
    };
    let shelf = render_shelf(&spec).unwrap();
    let png = dir.path().join("shelf.png");
    shelf.image.save(&png).unwrap();
    let out = dir.path().join("result.json");
    assert_cmd::Command::cargo_bin("shelfbot")
        .unwrap()
        .args(["perception", "detect"])
        .arg(&png)
        .arg("--out")
        .arg(&out)
        .args(["--encoder", "colour-histogram", "--detector", "onnx"])
        .arg("--detector-model")
        .arg(default_model_path())
        .assert()
        .success();
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(j["detector"], "onnx");
    let rows = j["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0]["items"].as_array().unwrap().len(), 6);
    assert_eq!(rows[0]["flagged"], serde_json::json!([2]));
    // A missing model: exit 1, the file named.
    let o = assert_cmd::Command::cargo_bin("shelfbot")
        .unwrap()
        .args(["perception", "detect"])
        .arg(&png)
        .arg("--out")
        .arg(dir.path().join("x.json"))
        .args(["--encoder", "colour-histogram", "--detector", "onnx"])
        .args(["--detector-model", "no-such-detector.onnx"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no-such-detector.onnx"));
}

/// The pipeline's renderer (`render_layout`: fixed slot pitch, empty slots, lying packages,
/// product sizes of the scenarios), which training never used.
#[test]
fn onnx_detector_recall_on_layout_shelves_with_lying_items() {
    use shelfbot::perception::shelf::{render_layout, LayoutRow, PlacedItem, ShelfLayout};
    let det = detector();
    let (mut onnx, mut classical) = (Score::default(), Score::default());
    for seed in 700..706u64 {
        let k = seed as usize;
        let rows = (0..3)
            .map(|r| LayoutRow {
                slots: (0..8)
                    .map(|s| {
                        ((s + r + k) % 5 != 3).then(|| PlacedItem {
                            item_id: format!("r{r}s{s}"),
                            appearance: Appearance::Procedural {
                                group: format!("g{r}"),
                                colour: PALETTE[(k + r + usize::from(s == 1) * 3) % PALETTE.len()],
                            },
                            size: [45, 96],
                            lying: (s + k) % 7 == 5,
                        })
                    })
                    .collect(),
            })
            .collect();
        let shelf = render_layout(&ShelfLayout {
            rows,
            seed,
            noise: 3.0,
            min_pitch: 64,
        })
        .unwrap();
        let gt: Vec<BBox> = shelf
            .ground_truth
            .iter()
            .flat_map(|r| r.iter().map(|(_, b)| b.bbox))
            .collect();
        onnx.add(&gt, &det.detect(&shelf.image).unwrap().concat());
        let c = classical_detect(&shelf.image, &ClassicalParams::default()).unwrap();
        classical.add(&gt, &c.concat());
    }
    eprintln!("layout shelves: onnx {onnx}; classical {classical}");
    assert!(onnx.recall() >= 0.95, "onnx recall {onnx:?}");
    assert!(
        onnx.false_pos <= onnx.total / 20,
        "onnx false positives {onnx:?}"
    );
}

/// Heavy lighting noise (sigma 12 and 20; training saw 0-16): random package colours, seeds
/// 800-809. At sigma 20 the classical detector's fixed colour tolerance breaks down; the
/// learned 3x3 filter still finds the products.
#[test]
fn onnx_detector_under_heavy_noise_vs_classical() {
    use rand::{Rng, SeedableRng};
    let det = detector();
    for noise in [12.0f32, 20.0] {
        let (mut onnx, mut classical) = (Score::default(), Score::default());
        for seed in 800..810u64 {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
            let rows = (0..3)
                .map(|r| {
                    let colour = [rng.random(), rng.random(), rng.random()];
                    RowSpec {
                        slots: (0..7)
                            .map(|s| SlotSpec {
                                item_id: format!("{r}-{s}"),
                                appearance: Appearance::Procedural {
                                    group: format!("g{seed}-{r}"),
                                    colour,
                                },
                            })
                            .collect(),
                    }
                })
                .collect();
            let spec = ShelfSpec {
                seed,
                noise,
                ..ShelfSpec::new(rows)
            };
            let shelf = render_shelf(&spec).unwrap();
            let gt = gt_boxes(&shelf);
            onnx.add(&gt, &det.detect(&shelf.image).unwrap().concat());
            let c = classical_detect(&shelf.image, &ClassicalParams::default()).unwrap();
            classical.add(&gt, &c.concat());
        }
        eprintln!("noise {noise}: onnx {onnx}; classical {classical}");
        assert!(onnx.recall() >= 0.95, "noise {noise}: onnx {onnx:?}");
        assert!(
            onnx.false_pos <= onnx.total / 20,
            "noise {noise}: onnx {onnx:?}"
        );
        if noise >= 20.0 {
            assert!(
                onnx.found > classical.found + onnx.total / 2,
                "noise {noise}: onnx {onnx:?} vs classical {classical:?}"
            );
        }
    }
}

/// `shelfbot run`'s pipeline with the ONNX detector: the same scenario as the default run
/// (`scenarios/misplaced_item.yaml`) succeeds, the report names the detector, and the
/// perception stage flags the same misplaced item as with the classical detector.
#[test]
fn pipeline_run_with_the_onnx_detector() {
    use shelfbot::perception::Detector;
    use shelfbot::pipeline::{run, RunOptions};
    let s = shelfbot::scenario::Scenario::load("scenarios/misplaced_item.yaml").unwrap();
    let mut anomalies = Vec::new();
    for detector in [
        Detector::Classical,
        Detector::Onnx {
            model: default_model_path(),
        },
    ] {
        let name = detector.name();
        let opts = RunOptions {
            detector,
            ..RunOptions::default()
        };
        let report = run(&s, &opts, &mut |_| {}).unwrap();
        assert!(report.success, "{name}: {:?}", report.reason);
        assert_eq!(report.perception.detector, name);
        assert_eq!(report.perception.error, None, "{name}");
        anomalies.push(
            report
                .anomalies
                .iter()
                .map(|a| (a.item.clone(), a.belongs_to.clone()))
                .collect::<Vec<_>>(),
        );
    }
    assert_eq!(anomalies[0], anomalies[1]);
    assert_eq!(anomalies[1].len(), 1);
    // the CLI: `--detector onnx` runs, and a missing model fails before the run with its name
    let dir = tempfile::tempdir().unwrap();
    assert_cmd::Command::cargo_bin("shelfbot")
        .unwrap()
        .args([
            "run",
            "scenarios/misplaced_item.yaml",
            "--detector",
            "onnx",
            "--out",
        ])
        .arg(dir.path())
        .assert()
        .success();
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(j["perception"]["detector"], "onnx");
    let o = assert_cmd::Command::cargo_bin("shelfbot")
        .unwrap()
        .args(["run", "scenarios/misplaced_item.yaml", "--detector", "onnx"])
        .args(["--detector-model", "no-such-detector.onnx", "--out"])
        .arg(dir.path().join("x"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no-such-detector.onnx"));
    assert!(!dir.path().join("x").join("report.json").exists());
}

/// The model is loaded once per file version: two loads of one unchanged file share it, and
/// a copy at another path is its own entry.
#[test]
fn shared_detector_is_loaded_once_per_file() {
    let a = OnnxDetector::shared(&default_model_path()).unwrap();
    let b = OnnxDetector::shared(&default_model_path()).unwrap();
    assert!(std::sync::Arc::ptr_eq(&a, &b));
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("copy.onnx");
    std::fs::copy(default_model_path(), &copy).unwrap();
    let c = OnnxDetector::shared(&copy).unwrap();
    assert!(!std::sync::Arc::ptr_eq(&a, &c));
    assert_eq!(c.path(), copy.as_path());
    // a file that changed is loaded again
    std::fs::write(&copy, b"not onnx").unwrap();
    assert!(OnnxDetector::shared(&copy).is_err());
}
