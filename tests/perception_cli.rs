//! `shelfbot perception render | detect | eval` end to end (no shared data needed).

use assert_cmd::Command;
use image::{Rgb, RgbImage};
use rand::{Rng, SeedableRng};

fn shelfbot() -> Command {
    Command::cargo_bin("shelfbot").unwrap()
}

#[test]
fn render_then_detect_writes_json_and_png_with_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let spec = r#"{"rows": [{"slots": [
        {"item_id": "c0", "appearance": {"procedural": {"group": "cola", "colour": [200, 30, 30]}}},
        {"item_id": "c1", "appearance": {"procedural": {"group": "cola", "colour": [200, 30, 30]}}},
        {"item_id": "w0", "appearance": {"procedural": {"group": "water", "colour": [40, 110, 210]}}},
        {"item_id": "c2", "appearance": {"procedural": {"group": "cola", "colour": [200, 30, 30]}}},
        {"item_id": "c3", "appearance": {"procedural": {"group": "cola", "colour": [200, 30, 30]}}},
        {"item_id": "c4", "appearance": {"procedural": {"group": "cola", "colour": [200, 30, 30]}}}
    ]}, {"slots": [
        {"item_id": "t0", "appearance": {"procedural": {"group": "tea", "colour": [40, 150, 60]}}}
    ]}]}"#;
    let sp = dir.path().join("spec.json");
    std::fs::write(&sp, spec).unwrap();
    let png = dir.path().join("shelf.png");
    shelfbot()
        .args(["perception", "render"])
        .arg(&sp)
        .arg("--out")
        .arg(&png)
        .assert()
        .success();
    // (encoder, rule, the rule's kind and threshold in the JSON)
    let cases = [
        ("colour-histogram", "boxplot", "boxplot", 1.5),
        ("vit-cm-dwt", "boxplot", "boxplot", 1.5),
        ("vit-cm-dwt-bow", "knn-ratio", "knn_ratio", 2.30),
        ("joint-histogram", "knn-ratio", "knn_ratio", 2.30),
        (
            "efficientnet-lite0",
            "pipeline",
            "global",
            shelfbot::perception::config::PerceptionConfig::pipeline()
                .rule
                .whisker,
        ),
    ];
    for (k, (enc, rule, kind, threshold)) in cases.into_iter().enumerate() {
        let out = dir.path().join(format!("{k}-{enc}.json"));
        shelfbot()
            .args(["perception", "detect"])
            .arg(&png)
            .arg("--out")
            .arg(&out)
            .args(["--encoder", enc, "--rule", rule, "--detector", "classical"])
            .assert()
            .success();
        let j: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        let enc = format!("{enc} {rule}");
        assert_eq!(j["rule"]["whisker"], serde_json::json!(threshold), "{enc}");
        assert!(
            j["rule"]["kind"].to_string().contains(kind),
            "{enc}: {}",
            j["rule"]
        );
        let rows = j["rows"].as_array().unwrap();
        assert_eq!(rows.len(), 2, "{enc}");
        assert_eq!(
            rows[0]["flagged"],
            serde_json::json!([2]),
            "{enc}: {}",
            rows[0]
        );
        assert_eq!(rows[1]["status"]["status"], "not_enough_items");
        let annotated = image::open(out.with_extension("png")).unwrap().to_rgb8();
        let b = &rows[0]["items"][2]["bbox"];
        let (x, y) = (
            b["x"].as_u64().unwrap() as u32,
            b["y"].as_u64().unwrap() as u32,
        );
        assert_eq!(
            annotated.get_pixel(x, y + 5).0,
            [230, 20, 20],
            "flagged box drawn in red"
        );
    }
    // Unreadable image: exit 1 and a message naming the file.
    let bad = dir.path().join("bad.png");
    std::fs::write(&bad, b"nope").unwrap();
    let o = shelfbot()
        .args(["perception", "detect"])
        .arg(&bad)
        .arg("--out")
        .arg(dir.path().join("x.json"))
        .args(["--encoder", "colour-histogram"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("bad.png"));
    // A bad rule or threshold: exit 1, the reason, no JSON.
    for (args, says) in [
        (vec!["--rule", "mean"], "unknown rule `mean`"),
        (vec!["--rule", "knn-ratio", "--whisker", "0"], "--whisker 0"),
        (vec!["--whisker", "NaN"], "--whisker NaN"),
    ] {
        let o = shelfbot()
            .args(["perception", "detect"])
            .arg(&png)
            .arg("--out")
            .arg(dir.path().join("bad-rule.json"))
            .args(["--encoder", "colour-histogram"])
            .args(&args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        assert!(!dir.path().join("bad-rule.json").exists());
    }
}

/// A tiny Grocery-Store-style split: `per_class` flat-colour 40x56 photos per fine class
/// (uniform noise of +-`noise` per channel), listed in `<split>.txt` as `path, fine, coarse`.
struct FlatSplit {
    split: &'static str,
    per_class: usize,
    noise: i32,
    seed: u64,
    coarse_of: fn(usize) -> usize,
}

impl FlatSplit {
    fn write(&self, root: &std::path::Path, colours: &[[u8; 3]]) {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(self.seed);
        let mut list = String::new();
        std::fs::create_dir_all(root.join(self.split).join("x")).unwrap();
        for (fine, col) in colours.iter().enumerate() {
            for k in 0..self.per_class {
                let img = RgbImage::from_fn(40, 56, |_, _| {
                    Rgb(col.map(|c| {
                        (i32::from(c) + rng.random_range(-self.noise..=self.noise)).clamp(0, 255)
                            as u8
                    }))
                });
                let rel = format!("{}/x/c{fine}_{k}.png", self.split);
                img.save(root.join(&rel)).unwrap();
                list.push_str(&format!("{rel}, {fine}, {}\n", (self.coarse_of)(fine)));
            }
        }
        std::fs::write(root.join(format!("{}.txt", self.split)), list).unwrap();
    }
}

#[test]
fn eval_runs_on_a_folder_with_test_txt() {
    // A tiny dataset: 6 fine classes (3 coarse), 12 flat-colour photos each, listed in test.txt.
    let dir = tempfile::tempdir().unwrap();
    let base = [
        [200u8, 40, 40],
        [210, 60, 50],
        [40, 60, 200],
        [50, 80, 210],
        [40, 170, 60],
        [60, 180, 80],
    ];
    let spec = FlatSplit {
        split: "test",
        per_class: 12,
        noise: 25,
        seed: 5,
        coarse_of: |fine| fine / 2,
    };
    spec.write(dir.path(), &base);
    let json = dir.path().join("eval.json");
    let o = shelfbot()
        .env("SHELFBOT_CACHE", dir.path().join("cache"))
        .args([
            "perception",
            "eval",
            "--split",
            "test",
            "--sets",
            "30",
            "--seed",
            "2",
            "--models",
            "no-such-dir",
            "--calibrate-fa",
            "0.05",
        ])
        .arg("--data")
        .arg(dir.path())
        .arg("--json")
        .arg(&json)
        .arg("--dump")
        .arg(dir.path().join("dump"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("| colour-histogram (colour) |"), "{stdout}");
    assert!(stdout.contains("| joint-histogram (colour) |"), "{stdout}");
    // The dump: 72 photos x 48 histogram bins, and the sets.
    let colour = std::fs::read(dir.path().join("dump/colour-histogram.colour.f32")).unwrap();
    assert_eq!(colour.len(), 72 * 48 * 4);
    let sets: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("dump/sets.json")).unwrap())
            .unwrap();
    assert_eq!(sets["clean"].as_array().unwrap().len(), 30);
    assert_eq!(sets["dims"]["colour-histogram.colour"], 48);
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let res = j["results"].as_array().unwrap();
    let colour_box = res
        .iter()
        .find(|r| r["concept"] == "colour" && r["rule"] == "boxplot")
        .unwrap();
    assert_eq!(colour_box["other_coarse"]["sets"], 30);
    // The k-NN ratio rule is calibrated on these clean rows: at most 5 % of 30 flag.
    let knn = res
        .iter()
        .find(|r| r["concept"] == "colour" && r["rule"] == "knn-ratio-calibrated")
        .unwrap();
    assert!(knn["clean"]["flagged_any"].as_u64().unwrap() <= 1, "{knn}");
    assert!(
        j["calibration"]["colour-histogram/colour/knn-ratio"]
            .as_f64()
            .unwrap()
            >= 1.0
    );
    // Flat colours an easy case: the histogram's top-1 finds most other-coarse anomalies.
    assert!(
        colour_box["other_coarse"]["top1"].as_u64().unwrap() >= 24,
        "{colour_box}"
    );
}

#[test]
fn train_writes_weights_loss_csv_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let mut list = String::new();
    std::fs::create_dir_all(dir.path().join("train")).unwrap();
    for k in 0..12u8 {
        let img = RgbImage::from_fn(64, 64, |x, y| Rgb([20 * k, (x * 4) as u8, (y * 4) as u8]));
        let rel = format!("train/p{k}.png");
        img.save(dir.path().join(&rel)).unwrap();
        list.push_str(&format!("{rel}, {}, 0\n", k % 2));
    }
    std::fs::write(dir.path().join("train.txt"), list).unwrap();
    let out = dir.path().join("m/vit-cm-dwt.safetensors");
    shelfbot()
        .env("SHELFBOT_CACHE", dir.path().join("cache"))
        .args([
            "perception",
            "train",
            "--model",
            "vit-cm-dwt",
            "--split",
            "train",
            "--ff",
            "64",
            "--max-steps",
            "6",
            "--batch",
            "4",
        ])
        .arg("--data")
        .arg(dir.path())
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    assert!(out.exists());
    let csv = std::fs::read_to_string(out.with_extension("loss.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7, "{csv}");
    assert!(csv.lines().nth(1).unwrap().contains(",colour,"));
    assert!(csv.lines().nth(2).unwrap().contains(",content,"));
    let png = image::open(out.with_extension("loss.png")).unwrap();
    assert_eq!((png.width(), png.height()), (720, 360));
    // The trained weights load as an encoder.
    let enc = shelfbot::perception::load_encoder("vit-cm-dwt", out.parent().unwrap()).unwrap();
    let e = enc.encode(&[RgbImage::new(30, 40)]).unwrap();
    assert_eq!(e[0].colour.len(), 192);
}

/// `detect --detector`: an unknown detector is an error naming the choices; `onnx` without the
/// `onnx` feature says how to build it (with the feature, see `tests/perception_onnx.rs`);
/// `--boxes` together with a detector flag is refused.
#[test]
fn detect_detector_flag_errors() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("wall.png");
    RgbImage::from_pixel(64, 64, Rgb([206, 201, 190]))
        .save(&png)
        .unwrap();
    let run = |detector: &str| {
        shelfbot()
            .args(["perception", "detect"])
            .arg(&png)
            .arg("--out")
            .arg(dir.path().join("x.json"))
            .args(["--encoder", "colour-histogram", "--detector", detector])
            .output()
            .unwrap()
    };
    let o = run("yolo");
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr)
        .contains("unknown detector `yolo` (classical, onnx, centernet)"));
    let o = run("classical");
    assert!(o.status.success());
    if cfg!(not(feature = "onnx")) {
        let o = run("onnx");
        assert_eq!(o.status.code(), Some(1));
        assert!(String::from_utf8_lossy(&o.stderr).contains("--features onnx"));
    }
    // Ground-truth boxes replace the detector: naming both is a usage error (exit 2), not a
    // silent choice of one.
    let boxes = dir.path().join("boxes.json");
    std::fs::write(&boxes, "[[]]").unwrap();
    for flag in [["--detector", "classical"], ["--detector-model", "m.onnx"]] {
        let o = shelfbot()
            .args(["perception", "detect"])
            .arg(&png)
            .arg("--out")
            .arg(dir.path().join("y.json"))
            .arg("--boxes")
            .arg(&boxes)
            .args(flag)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{flag:?}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("cannot be used with"),
            "{flag:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(!dir.path().join("y.json").exists());
    }
}

/// `perception codebook`: fits colour words to the committed ViT-CM's tokens of a small
/// folder, writes a codebook that pools red and blue photos apart, and refuses more words than
/// tokens.
#[test]
fn codebook_fits_writes_and_refuses_too_many_words() {
    use shelfbot::perception::bow::{BowEncoder, ColourCodebook};
    use shelfbot::perception::vit::VitEncoder;
    use shelfbot::perception::ConceptEncoder;
    let dir = tempfile::tempdir().unwrap();
    let spec = FlatSplit {
        split: "train",
        per_class: 4,
        noise: 20,
        seed: 9,
        coarse_of: |fine| fine,
    };
    spec.write(dir.path(), &[[200, 40, 40], [40, 60, 200], [40, 170, 60]]);
    let out = dir.path().join("cb.json");
    let run = |k: &str| {
        shelfbot()
            .env("SHELFBOT_CACHE", dir.path().join("cache"))
            .args([
                "perception",
                "codebook",
                "--model",
                "vit-cm",
                "--split",
                "train",
            ])
            .args(["--k", k, "--models", "models"])
            .arg("--data")
            .arg(dir.path())
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap()
    };
    let o = run("6");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout)
        .contains("6 colour words of dimension 192 from 192 tokens of 12 photos"));
    let cb = ColourCodebook::load(&out).unwrap();
    assert_eq!((cb.model.as_str(), cb.k(), cb.dim), ("vit-cm", 6, 192));
    let vit = VitEncoder::load(std::path::Path::new("models/vit-cm.safetensors")).unwrap();
    let enc = BowEncoder::new(vit, cb).unwrap();
    let crops: Vec<RgbImage> = [[200u8, 40, 40], [205, 45, 35], [40, 60, 200]]
        .iter()
        .map(|&c| RgbImage::from_pixel(40, 56, Rgb(c)))
        .collect();
    let e = enc.encode(&crops).unwrap();
    let d = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f32>()
            .sqrt()
    };
    assert!(d(&e[0].colour, &e[1].colour) < d(&e[0].colour, &e[2].colour) / 3.0);
    // 12 photos x 16 patches = 192 tokens: 500 words cannot be fitted
    std::fs::remove_file(&out).unwrap();
    let o = run("500");
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("192 tokens for 500 words"));
    assert!(!out.exists());
}

#[test]
fn eval_takes_the_class_per_folder_layout_and_writes_the_pipeline_object() {
    // `DIR/<class>/*.png`, no list files: every image, each folder its own (coarse) class.
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("products");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
    for (k, col) in [
        [200u8, 40, 40],
        [40, 60, 200],
        [40, 170, 60],
        [230, 220, 60],
    ]
    .iter()
    .enumerate()
    {
        let class = data.join(format!("product-{k:03}"));
        std::fs::create_dir_all(&class).unwrap();
        for n in 0..10 {
            let img = RgbImage::from_fn(40, 56, |x, y| {
                let stripe = if (y / 8) % 2 == 0 { 1.0 } else { 0.7 };
                Rgb(col.map(|c| {
                    ((f64::from(c) * stripe) as i32 + rng.random_range(-12..=12) + (x as i32 % 3))
                        .clamp(0, 255) as u8
                }))
            });
            img.save(class.join(format!("video{n}.png"))).unwrap();
        }
    }
    std::fs::write(data.join("notes.txt"), "not an image folder").unwrap();
    let json = dir.path().join("eval.json");
    let o = shelfbot()
        .env("SHELFBOT_CACHE", dir.path().join("cache"))
        .args(["perception", "eval", "--sets", "20", "--seed", "3"])
        .args([
            "--encoders",
            "joint-histogram,efficientnet-lite0",
            "--size",
            "64",
        ])
        .arg("--data")
        .arg(&data)
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("40 photos in 4 classes"), "{stderr}");
    assert!(stderr.contains("no same-coarse sets"), "{stderr}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("global-threshold rules"), "{stdout}");
    assert!(
        stdout.contains("frozen, tuned on `train-holdout`"),
        "{stdout}"
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let p = &j["pipeline"];
    assert_eq!(p["encoder"], "efficientnet-lite0", "{p}");
    assert!(p["rule"].as_str().unwrap().contains("global-"), "{p}");
    for v in [
        &p["other"]["success"],
        &p["other"]["top1"],
        &p["clean"]["false_alarms"],
    ] {
        let v = v.as_f64().unwrap();
        assert!((0.0..=1.0).contains(&v), "{p}");
    }
    assert!(p["same"].is_null(), "{p}");
    // The frozen thresholds were applied, not re-tuned on this split.
    assert_eq!(j["calibrated_on"], "train-holdout");
    let file: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string("models/perception-calibration.json").unwrap(),
    )
    .unwrap();
    let frozen = file["calibration"]["efficientnet-lite0/both/global-nn"]
        .as_f64()
        .unwrap();
    let row = j["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| {
            r["model"] == "efficientnet-lite0" && r["concept"] == "both" && r["rule"] == "global-nn"
        })
        .unwrap();
    assert_eq!(row["whisker"].as_f64().unwrap(), frozen);
    assert_eq!(row["same_coarse"]["sets"], 0);
    // A folder with neither list files nor image folders is an error, not a panic.
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let o = shelfbot()
        .args(["perception", "eval", "--sets", "5"])
        .arg("--data")
        .arg(&empty)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
}
