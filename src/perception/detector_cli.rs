//! `shelfbot perception train-detector` and `shelfbot perception eval-detector`.
//!
//! May depend on: (inside perception) centernet, centernet_train, config, detector,
//! detector_eval, voc; external crates anyhow, clap, rayon, serde_json.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use super::centernet::CenterNetDetector;
use super::centernet_train::{
    eval_images, split_by_class, train_detector_command, DetectorTrainOptions,
};
use super::config::default_models_dir;
use super::detector::{Detector, DETECTORS};
use super::detector_eval::{evaluate, evaluate_prepared, prepared_features, DetectionRow};
use super::voc::load_voc_dir;

/// `perception train-detector`.
#[derive(Debug, Args)]
pub struct TrainDetectorArgs {
    /// Pascal VOC folder (`annotations/<class>/*.xml` + `images/<class>/*.jpg`).
    #[arg(long)]
    pub data: PathBuf,
    /// Folder with the backbone (`efficientnet-lite0.safetensors`).
    #[arg(long, default_value = "models")]
    pub models: PathBuf,
    /// Output head weights (`.safetensors`; the config, loss CSV and plot beside it).
    #[arg(long, default_value = "models/product-detector.safetensors")]
    pub out: PathBuf,
    /// Classes never trained on (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "jam,milk,pasta")]
    pub val_classes: Vec<String>,
    /// Samples per training image: the image and `variants - 1` augmented copies.
    #[arg(long, default_value_t = 2)]
    pub variants: usize,
    /// Epochs.
    #[arg(long, default_value_t = 12)]
    pub epochs: usize,
    /// Samples per step.
    #[arg(long, default_value_t = 32)]
    pub batch: usize,
    /// Peak learning rate (Adam, cosine decay).
    #[arg(long, default_value_t = 2e-3)]
    pub lr: f64,
    /// Seed.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// At most this many training images.
    #[arg(long)]
    pub limit: Option<usize>,
    /// Backbone feature cache (reused when it matches the data and options).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Lite0 blocks feeding the head (comma-separated, ascending; the first sets the grid:
    /// blocks 3-4 stride 8, 5-10 stride 16, 11-15 stride 32).
    #[arg(long, value_delimiter = ',', default_value = "10,15")]
    pub taps: Vec<usize>,
    /// Hidden channels of the head.
    #[arg(long, default_value_t = 64)]
    pub mid: usize,
    /// 3x3 convolutions of the head (the first plain, the others dilated by 2).
    #[arg(long, default_value_t = 1)]
    pub layers: usize,
    /// The objectness target's Gaussian deviation as a fraction of the box side.
    #[arg(long, default_value_t = 0.15)]
    pub sigma: f32,
    /// Cells whose objectness target reaches this are positives (1: the centre cell only).
    #[arg(long, default_value_t = 1.0)]
    pub positive: f32,
    /// Dropout on the backbone features while training (0: none).
    #[arg(long, default_value_t = 0.0)]
    pub dropout: f64,
    /// Mosaics per training image on top of the variants: it and three other training
    /// images, augmented, shrunk to half and tiled 2 x 2 (crowded, small products).
    #[arg(long, default_value_t = 0)]
    pub mosaic: usize,
}

/// Runs `perception train-detector`.
pub fn train_detector(a: &TrainDetectorArgs) -> anyhow::Result<u8> {
    let opts = DetectorTrainOptions {
        val_classes: a.val_classes.clone(),
        variants: a.variants,
        epochs: a.epochs,
        batch: a.batch,
        lr: a.lr,
        seed: a.seed,
        limit: a.limit,
        cache: a.cache.clone(),
        taps: a.taps.clone(),
        mid: a.mid,
        layers: a.layers,
        sigma: a.sigma,
        positive: a.positive,
        dropout: a.dropout,
        mosaic: a.mosaic,
    };
    let s = train_detector_command(&a.data, &a.models, &a.out, &opts)?;
    println!(
        "trained the product detector on {} images ({} samples; {} tune, {} validation images \
         of {:?}): {} steps; features {:.0} s, head {:.0} s; loss {:.4} -> {:.4}; threshold \
         {:.2} (tune F1 {:.3})",
        s.images[0],
        s.samples,
        s.images[1],
        s.images[2],
        a.val_classes,
        s.steps,
        s.seconds[0],
        s.seconds[1],
        s.loss_first_last[0],
        s.loss_first_last[1],
        s.threshold,
        s.tune_f1
    );
    println!(
        "wrote {} (and .json, .loss.csv, .loss.png)",
        s.weights.display()
    );
    Ok(0)
}

/// `perception eval-detector`.
#[derive(Debug, Args)]
pub struct EvalDetectorArgs {
    /// Pascal VOC folder (`annotations/` + `images/`, or `Annotations/` + `JPEGImages/`).
    #[arg(long)]
    pub data: PathBuf,
    /// Detectors to measure (comma-separated: classical, onnx, centernet).
    #[arg(long, value_delimiter = ',', default_value = "centernet")]
    pub detector: Vec<String>,
    /// The `centernet` head (default: `models/product-detector.safetensors`).
    #[arg(long)]
    pub centernet_model: Option<PathBuf>,
    /// The `onnx` model (default: `models/detector.onnx`).
    #[arg(long)]
    pub onnx_model: Option<PathBuf>,
    /// Only these classes (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub classes: Vec<String>,
    /// Only the images of one part of the centernet head's training split: `val` (the
    /// held-out classes) or `tune` (the 10 % of the training classes' images kept aside to
    /// choose the threshold); default: every image (of `--classes`).
    #[arg(long)]
    pub split: Option<String>,
    /// Override the centernet head's detection threshold.
    #[arg(long)]
    pub threshold: Option<f32>,
    /// Override the centernet head's non-maximum suppression IoU.
    #[arg(long)]
    pub nms_iou: Option<f32>,
    /// Override the centernet head's test-time flip (`true` or `false`).
    #[arg(long)]
    pub flip: Option<bool>,
    /// Override the centernet head's inference input side (a multiple of 32).
    #[arg(long)]
    pub infer_size: Option<u32>,
    /// At most this many images.
    #[arg(long)]
    pub limit: Option<usize>,
    /// For comparing `centernet` heads: the backbone features of the images (and their
    /// mirrors) are read from this file when it matches, else computed and written there;
    /// only the head runs, so the speed printed is not the detector's.
    #[arg(long)]
    pub feature_cache: Option<PathBuf>,
    /// Write the rows as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write every image's ground truth and candidates (all scores above the floor) as
    /// JSON here (`DETECTOR` in the name is replaced by the detector's name).
    #[arg(long)]
    pub dump: Option<PathBuf>,
}

/// The rows of one detector's table, formatted.
pub fn format_rows(detector: &str, rows: &[DetectionRow], images_per_s: f64) -> String {
    let mut s = format!(
        "{detector}: {:.1} images/s on {} threads\n{:<10} {:>6} {:>7} {:>7} {:>9} {:>7} {:>11}\n",
        images_per_s,
        rayon::current_num_threads(),
        "class",
        "images",
        "objects",
        "recall",
        "precision",
        "AP@0.5",
        "AP@0.5:0.95"
    );
    for r in rows {
        s.push_str(&format!(
            "{:<10} {:>6} {:>7} {:>7.3} {:>9.3} {:>7.3} {:>11.3}\n",
            r.class, r.images, r.objects, r.recall, r.precision, r.ap50, r.ap50_95
        ));
    }
    s
}

/// Runs `perception eval-detector`.
pub fn eval_detector(a: &EvalDetectorArgs) -> anyhow::Result<u8> {
    let all = load_voc_dir(&a.data)?;
    let centernet = a
        .centernet_model
        .clone()
        .unwrap_or_else(|| default_models_dir().join(super::centernet::HEAD_FILE));
    let classes = a.classes.clone();
    let split = match a.split.as_deref() {
        None => None,
        Some(which @ ("val" | "tune")) => {
            let cfg = centernet.with_extension("json");
            let text = std::fs::read_to_string(&cfg)
                .with_context(|| format!("reading {}", cfg.display()))?;
            let cfg: super::centernet::HeadConfig = serde_json::from_str(&text)?;
            let opts = DetectorTrainOptions {
                val_classes: cfg.val_classes,
                ..DetectorTrainOptions::default()
            };
            let (_, tune, val) = split_by_class(&all, &opts);
            let part = if which == "val" { val } else { tune };
            Some(
                part.into_iter()
                    .map(|i| i.annotation.clone())
                    .collect::<Vec<_>>(),
            )
        }
        Some(other) => anyhow::bail!("--split {other}: `val` or `tune`"),
    };
    let mut picked: Vec<_> = all
        .iter()
        .filter(|i| classes.is_empty() || classes.contains(&i.class))
        .filter(|i| split.as_ref().is_none_or(|s| s.contains(&i.annotation)))
        .collect();
    if let Some(l) = a.limit {
        picked.truncate(l);
    }
    anyhow::ensure!(
        !picked.is_empty(),
        "{}: no annotated images of classes {classes:?}",
        a.data.display()
    );
    let gt = eval_images(&picked);
    let mut json = serde_json::Map::new();
    for name in &a.detector {
        let model = match name.as_str() {
            "centernet" => centernet.clone(),
            _ => a
                .onnx_model
                .clone()
                .unwrap_or_else(|| default_models_dir().join("detector.onnx")),
        };
        let tuned = a.threshold.is_some()
            || a.nms_iou.is_some()
            || a.flip.is_some()
            || a.infer_size.is_some()
            || a.feature_cache.is_some();
        let mut cached = None;
        let det: std::sync::Arc<dyn super::detector::ProductDetector> =
            if name == "centernet" && tuned {
                let mut d = CenterNetDetector::load(&model)?;
                if let Some(t) = a.threshold {
                    d.set_threshold(t);
                }
                if let Some(v) = a.nms_iou {
                    d.set_nms_iou(v);
                }
                if let Some(f) = a.flip {
                    d.set_flip(f);
                }
                if a.infer_size.is_some() {
                    d.set_infer_size(a.infer_size)?;
                }
                if let Some(cache) = &a.feature_cache {
                    let prepared = prepared_features(&d, &gt, cache)?;
                    cached = Some(evaluate_prepared(&d, &gt, &prepared)?);
                }
                std::sync::Arc::new(d)
            } else {
                Detector::from_name(name, &model)
                    .map_err(|e| anyhow::anyhow!("{e} (known: {})", DETECTORS.join(", ")))?
                    .load()?
            };
        let run = match cached {
            Some(run) => {
                println!("(backbone features from the cache: the speed is the head's only)");
                run
            }
            None => evaluate(det.as_ref(), &gt)?,
        };
        if let Some(p) = &a.dump {
            let p = PathBuf::from(p.to_string_lossy().replace("DETECTOR", name));
            std::fs::write(&p, serde_json::to_string(&run.dump_json())?)
                .with_context(|| format!("writing {}", p.display()))?;
        }
        let rows = run.rows();
        print!("{}", format_rows(name, &rows, run.images_per_second()));
        json.insert(
            name.clone(),
            serde_json::json!({ "images_per_s": run.images_per_second(), "threshold": run.threshold, "rows": rows }),
        );
    }
    if let Some(p) = &a.json {
        std::fs::write(p, serde_json::to_string_pretty(&json)?)?;
    }
    Ok(0)
}
