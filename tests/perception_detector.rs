//! The product detector for real photos (`centernet`), the one `ProductDetector` interface,
//! `perception eval-detector` and `perception detect` on real photos.
//!
//! The fixture `tests/fixtures/real-shelf/` holds three photos of the Grocery Store dataset
//! (MIT licence, beside them) with hand-made Pascal VOC boxes, and `odd-one-row.jpg`: the
//! shelf photo with a different carton pasted at its right end. The Freiburg check reads
//! `../shared/data/freiburg-boxes/` (held-out validation classes) and is skipped without it.

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use image::{Rgb, RgbImage};
use shelfbot::perception::centernet::CenterNetDetector;
use shelfbot::perception::centernet_train::eval_images;
use shelfbot::perception::detector::{ProductDetector, DETECTORS};
use shelfbot::perception::detector_eval::evaluate;
use shelfbot::perception::localise::ClassicalParams;
use shelfbot::perception::voc::load_voc_dir;
use shelfbot::perception::{BBox, Detector};

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/real-shelf")
}

fn centernet() -> std::sync::Arc<dyn ProductDetector> {
    Detector::CenterNet {
        model: CenterNetDetector::default_path(),
    }
    .load()
    .unwrap()
}

fn shelfbot() -> Command {
    Command::cargo_bin("shelfbot").unwrap()
}

#[test]
fn every_detector_loads_behind_one_interface() {
    for name in DETECTORS {
        let model = match *name {
            "centernet" => CenterNetDetector::default_path(),
            _ => PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models/detector.onnx")),
        };
        match Detector::from_name(name, &model) {
            Ok(d) => {
                let loaded = d.load().unwrap();
                assert_eq!(loaded.name(), *name);
                assert!(loaded.threshold() > 0.0 && loaded.threshold() < 1.0);
            }
            Err(e) => assert!(*name == "onnx" && !cfg!(feature = "onnx"), "{name}: {e}"),
        }
    }
}

/// Empty, 1x1, over-large and corrupt input: a clear error or an empty result, never a panic.
#[test]
fn bad_input_gives_an_error_or_nothing() {
    let dets: Vec<std::sync::Arc<dyn ProductDetector>> =
        vec![std::sync::Arc::new(ClassicalParams::default()), centernet()];
    for d in &dets {
        let e = d.candidates(&RgbImage::new(0, 0)).unwrap_err().to_string();
        assert!(e.contains("empty image"), "{}: {e}", d.name());
        let e = d.detect(&RgbImage::new(0, 7)).unwrap_err().to_string();
        assert!(e.contains("empty image"), "{}: {e}", d.name());
        // a 1x1 image has no room for a product's box of the classical detector; the
        // real-photo one may see one, but every box lies inside the image
        for b in d
            .candidates(&RgbImage::from_pixel(1, 1, Rgb([10, 200, 30])))
            .unwrap()
        {
            assert!(
                b.bbox.x + b.bbox.w <= 1 && b.bbox.y + b.bbox.h <= 1,
                "{b:?}"
            );
        }
    }
    let huge = RgbImage::new(20_000, 2);
    let e = centernet().candidates(&huge).unwrap_err().to_string();
    assert!(e.contains("larger than 16384"), "{e}");
    // a thin strip within the limit is resized and searched like any image
    let strip = RgbImage::from_pixel(4000, 3, Rgb([128, 128, 128]));
    for b in centernet().candidates(&strip).unwrap() {
        assert!(
            b.bbox.x + b.bbox.w <= 4000 && b.bbox.y + b.bbox.h <= 3,
            "{b:?}"
        );
    }
}

#[test]
fn detect_on_a_corrupt_or_empty_file_exits_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let corrupt = dir.path().join("corrupt.jpg");
    std::fs::write(&corrupt, b"\xff\xd8\xff\xe0 this is not a JPEG").unwrap();
    let empty = dir.path().join("empty.png");
    std::fs::write(&empty, b"").unwrap();
    for f in [&corrupt, &empty] {
        let o = shelfbot()
            .args(["perception", "detect"])
            .arg(f)
            .arg("--out")
            .arg(dir.path().join("x.json"))
            .args(["--encoder", "colour-histogram"])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{stderr}");
        assert!(
            stderr.contains(&*f.file_name().unwrap().to_string_lossy()),
            "{stderr}"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

/// The hand-boxed real photos (measured: the two front cartons of the shelf photo and the two
/// cartons held in a hand in front of a busy shelf are found, the partly hidden one behind the
/// front cartons is not, and nothing else is boxed: recall 4/5, precision 1; the first head
/// found only the two front cartons).
#[test]
fn the_real_photos_of_the_fixture_are_found() {
    let images = load_voc_dir(&fixture()).unwrap();
    assert_eq!(images.len(), 3);
    let refs: Vec<_> = images.iter().collect();
    let run = evaluate(centernet().as_ref(), &eval_images(&refs)).unwrap();
    let all = run.rows().pop().unwrap();
    assert_eq!(all.objects, 5);
    assert!(all.recall >= 0.8, "{all:?}");
    assert!(all.precision >= 0.9, "{all:?}");
    // the classical detector (for renderings) boxes the background too (measured: the same
    // 2 of 5 found, at precision 0.5, AP 0.40 against 1.0)
    let classical = evaluate(&ClassicalParams::default(), &eval_images(&refs)).unwrap();
    let c = classical.rows().pop().unwrap();
    assert!(
        c.precision < all.precision && c.ap50 < all.ap50,
        "classical {c:?} vs centernet {all:?}"
    );
}

#[test]
fn eval_detector_prints_the_table_for_each_detector() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("eval.json");
    let o = shelfbot()
        .args(["perception", "eval-detector", "--data"])
        .arg(fixture())
        .args(["--detector", "centernet,classical", "--json"])
        .arg(&json)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for want in [
        "centernet:",
        "classical:",
        "images/s",
        "AP@0.5:0.95",
        "grocery",
        "all",
    ] {
        assert!(stdout.contains(want), "{want} in {stdout}");
    }
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let rows = j["centernet"]["rows"].as_array().unwrap();
    assert_eq!(rows.last().unwrap()["class"], "all");
    assert_eq!(rows.last().unwrap()["objects"], 5);
    // a folder without annotations is a clear error
    let o = shelfbot()
        .args(["perception", "eval-detector", "--data"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no annotations/"));
}

/// `perception detect --rule pipeline` on a real shelf row: the real-photo detector is the
/// default, it finds the four cartons in one row, and the pasted odd one is flagged.
#[test]
fn detect_pipeline_on_a_real_row_flags_the_odd_carton() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("odd.json");
    let o = shelfbot()
        .args(["perception", "detect"])
        .arg(fixture().join("odd-one-row.jpg"))
        .arg("--out")
        .arg(&out)
        .args(["--rule", "pipeline"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(j["detector"], "centernet");
    let odd = BBox {
        x: 352,
        y: 4,
        w: 171,
        h: 290,
    };
    let rows = j["rows"].as_array().unwrap();
    let row = rows
        .iter()
        .max_by_key(|r| r["items"].as_array().unwrap().len())
        .unwrap();
    let items = row["items"].as_array().unwrap();
    assert!(items.len() >= 3, "{rows:?}");
    let bbox =
        |v: &serde_json::Value| -> BBox { serde_json::from_value(v["bbox"].clone()).unwrap() };
    let odd_at = items
        .iter()
        .position(|it| bbox(it).iou(&odd) >= 0.5)
        .unwrap_or_else(|| panic!("the odd carton is not found: {items:?}"));
    let flagged: Vec<usize> = row["flagged"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    assert_eq!(flagged, vec![odd_at], "{row}");
}

/// The shelf photo alone (two cartons found): its row is reported as too short to judge.
#[test]
fn a_row_of_two_products_is_not_enough_items() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("two.json");
    shelfbot()
        .args(["perception", "detect"])
        .arg(fixture().join("images/grocery/tropicana-shelf.jpg"))
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let rows = j["rows"].as_array().unwrap();
    assert!(!rows.is_empty());
    for r in rows {
        assert!(r["items"].as_array().unwrap().len() < 3, "{r}");
        assert_eq!(r["status"]["status"], "not_enough_items", "{r}");
        assert!(r["flagged"].as_array().unwrap().is_empty());
    }
}

/// Freiburg images of the classes held out of training (the head's config names them).
#[test]
fn held_out_freiburg_classes_are_found() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/freiburg-boxes");
    if !data.is_dir() {
        eprintln!("skipped: no {}", data.display());
        return;
    }
    let det = CenterNetDetector::load(&CenterNetDetector::default_path()).unwrap();
    let val = &det.config().val_classes;
    assert!(!val.is_empty());
    let all = load_voc_dir(&data).unwrap();
    // every fifth image of the held-out classes (a debug build is slow)
    let picked: Vec<_> = all
        .iter()
        .filter(|i| val.contains(&i.class))
        .step_by(5)
        .take(24)
        .collect();
    let run = evaluate(&det, &eval_images(&picked)).unwrap();
    let all = run.rows().pop().unwrap();
    eprintln!("held-out classes, 24 images: {all:?}");
    // measured on these 24 images with the committed (second-round, `--positive 0.5`) head:
    // recall 0.651, precision 0.964, AP@0.5 0.883 (all 575: 0.770 / 0.905, AP 0.872); the
    // first-round head gave 0.711 / 0.922 here (0.794 / 0.871 on all), the first head 0.675 /
    // 0.836 (0.683 / 0.806): the new threshold (0.55) trades recall for precision
    assert!(
        all.recall >= 0.62 && all.precision >= 0.94 && all.ap50 >= 0.85,
        "{all:?}"
    );
}

/// Rendered shelves (the procedural shelves of `tests/perception_shelf.rs`): why `shelfbot
/// run` keeps the classical detector. Prints both detectors' rows (`--nocapture`).
#[test]
fn on_rendered_shelves_the_classical_detector_stays_the_runs() {
    use shelfbot::perception::detector_eval::EvalImage;
    use shelfbot::perception::{render_shelf, Appearance, RowSpec, ShelfSpec, SlotSpec};
    let palette = [
        [200u8, 30, 30],
        [40, 110, 210],
        [40, 160, 60],
        [230, 200, 40],
        [120, 40, 150],
    ];
    let dir = tempfile::tempdir().unwrap();
    let mut images = Vec::new();
    for seed in 0..6u64 {
        let rows = (0..3)
            .map(|r| RowSpec {
                slots: (0..5 + r + seed as usize % 3)
                    .map(|i| SlotSpec {
                        item_id: format!("s{seed}r{r}i{i}"),
                        appearance: Appearance::Procedural {
                            group: format!("g{r}{}", i == 2),
                            colour: palette[(seed as usize + r + if i == 2 { 3 } else { 0 }) % 5],
                        },
                    })
                    .collect(),
            })
            .collect();
        let mut spec = ShelfSpec::new(rows);
        spec.seed = seed;
        let shelf = render_shelf(&spec).unwrap();
        let path = dir.path().join(format!("shelf{seed}.png"));
        shelf.image.save(&path).unwrap();
        images.push(EvalImage {
            image: path,
            class: "rendered".into(),
            boxes: shelf
                .rows
                .iter()
                .flat_map(|r| r.boxes.iter().map(|b| b.bbox))
                .collect(),
        });
    }
    let classical = evaluate(&ClassicalParams::default(), &images)
        .unwrap()
        .rows()
        .pop()
        .unwrap();
    let real = evaluate(centernet().as_ref(), &images)
        .unwrap()
        .rows()
        .pop()
        .unwrap();
    eprintln!("rendered shelves: classical {classical:?}\nrendered shelves: centernet {real:?}");
    assert!(classical.recall >= 0.95, "{classical:?}");
    assert!(classical.recall >= real.recall, "{classical:?} vs {real:?}");
}
