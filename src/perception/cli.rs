//! `shelfbot perception train | eval | detect | render | codebook | fit-centre`;
//! `train-detector` and `eval-detector` live in `detector_cli`.
//!
//! May depend on: (inside perception) mod.rs, bow, centernet, config, dataset, detect, detector,
//! detector_cli, efficientnet, encoder,
//! error, eval, outlier, scan, scene, shelf, train, vit; external crates anyhow, clap, image,
//! rand, rand_pcg, serde.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand};
use image::{Rgb, RgbImage};
use rand::SeedableRng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

use super::bow::{codebook_path, ColourCodebook};
use super::config::{PerceptionConfig, CALIBRATION_FILE};
use super::dataset::{load_crops_centre, Dataset};
use super::detect::{
    item_boxes, localised_rows, row_result, ItemBox, Localisation, RowResult, Rule, RuleKind,
};
use super::detector::Detector;
use super::encoder::{Concept, ConceptEmbedding, ConceptEncoder};
use super::error::PerceptionError;
use super::eval::{
    calibrate_global, calibrate_knn_ratio, calibrate_ratio, calibrate_whisker, embed_bar,
    format_global_table, format_table, global_rules, make_sets, score_sets, table_rules,
    ConfigResult, Variant,
};
use super::outlier::{GlobalStat, Linkage, Metric};
use super::scan::{paper_detections, scan, Anomaly, Boxes, ShelfRow};
use super::scene::{default_models_dir, PIPELINE_RATIO};
use super::shelf::{load_rgb, render_shelf, BBox, ShelfSpec};
use super::train::{train_command, TrainOptions};
use super::vit::{ModelKind, VitConfig, VitEncoder};
use super::{load_encoder, load_encoder_sized, ENCODERS};

/// Perception subcommands.
#[derive(Debug, Subcommand)]
pub enum PerceptionCommand {
    /// Train a concept encoder (ViT-AE, ViT-CM, ViT-CM-DWT) on a dataset split.
    Train(TrainArgs),
    /// Print the paper's table (plus false alarms and the hard variant) on a split.
    Eval(EvalArgs),
    /// Detect products and the anomaly in one shelf image.
    Detect(DetectArgs),
    /// Render a shelf spec (JSON) to a PNG and its ground-truth boxes.
    Render(RenderArgs),
    /// Fit the colour codebook of a trained ViT-CM(-DWT) (k-means of its colour tokens, no
    /// labels), the `vit-cm-bow` / `vit-cm-dwt-bow` encoders' pooling.
    Codebook(CodebookArgs),
    /// Fit the content centre of `efficientnet-lite0` (the mean of its power-normalised
    /// features over a split's photos, no labels), per input size.
    FitCentre(FitCentreArgs),
    /// Train the product detector for real photos (the `centernet` head) on a Pascal VOC
    /// folder, validation split by class.
    TrainDetector(super::detector_cli::TrainDetectorArgs),
    /// Measure product detectors on a Pascal VOC folder: recall, precision, AP, images/s.
    EvalDetector(super::detector_cli::EvalDetectorArgs),
}

/// `perception fit-centre`.
#[derive(Debug, Args)]
pub struct FitCentreArgs {
    /// Dataset folder (Grocery Store or class-per-folder layout).
    #[arg(long)]
    pub data: PathBuf,
    /// Split whose photos are averaged.
    #[arg(long, default_value = "train-fit")]
    pub split: String,
    /// Input sizes to fit, comma-separated.
    #[arg(long, default_value = "64,96,128,160,224")]
    pub sizes: String,
    /// Folder with `efficientnet-lite0.safetensors`.
    #[arg(long, default_value = "models")]
    pub models: PathBuf,
    /// Where to write (default: `<models>/efficientnet-lite0-centre.json`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

fn fit_centre(a: &FitCentreArgs) -> anyhow::Result<u8> {
    use super::efficientnet::{ContentCentre, Lite0Impl, LiteEncoder, CENTRE_FILE, DEFAULT_BATCH};
    let sizes = a
        .sizes
        .split(',')
        .map(|s| s.trim().parse::<u32>())
        .collect::<Result<Vec<_>, _>>()
        .with_context(|| format!("--sizes `{}`: comma-separated pixel sizes", a.sizes))?;
    let ds = Dataset::open(&a.data)?;
    let entries = ds.split(&a.split)?;
    anyhow::ensure!(!entries.is_empty(), "split `{}` is empty", a.split);
    let mut features = BTreeMap::new();
    for &size in &sizes {
        let enc = LiteEncoder::load_uncentred(&a.models, size, Lite0Impl::Direct, DEFAULT_BATCH)?;
        let crops = load_crops_centre(&entries, size, 1.0)?;
        let pb = embed_bar(crops.len(), &format!("efficientnet-lite0 {size} px"));
        let mut fs = Vec::with_capacity(crops.len());
        for chunk in crops.chunks(64) {
            fs.extend(enc.features(chunk)?);
            pb.inc(chunk.len() as u64);
        }
        pb.finish_and_clear();
        features.insert(size, fs);
    }
    let data = a
        .data
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let about = format!(
        "efficientnet-lite0 content centre: the mean of sqrt(unit(features)) over the {} photos \
         of `{data}` split `{}`, no labels; made by `shelfbot perception fit-centre --data {} \
         --split {} --sizes {}`",
        entries.len(),
        a.split,
        a.data.display(),
        a.split,
        a.sizes
    );
    let centre = ContentCentre::fit(&features, &data, &a.split, &about)?;
    let out = a.out.clone().unwrap_or_else(|| a.models.join(CENTRE_FILE));
    centre.save(&out)?;
    println!(
        "content centre of {} photos at {} px; wrote {}",
        centre.crops,
        a.sizes,
        out.display()
    );
    Ok(0)
}

/// `perception codebook`.
#[derive(Debug, Args)]
pub struct CodebookArgs {
    /// Dataset folder (Grocery Store layout).
    #[arg(long)]
    pub data: PathBuf,
    /// vit-cm or vit-cm-dwt (its weights are read from `--models`).
    #[arg(long)]
    pub model: ModelKind,
    /// Folder with `<model>.safetensors`.
    #[arg(long, default_value = "models")]
    pub models: PathBuf,
    /// Where to write the codebook (default: `<models>/<model>.codebook.json`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Split whose photos give the tokens (default: the encoders' training split).
    #[arg(long, default_value = "train-fit")]
    pub split: String,
    /// Use only the first N photos of the split.
    #[arg(long)]
    pub limit: Option<usize>,
    /// Number of colour words.
    #[arg(long, default_value_t = 32)]
    pub k: usize,
    /// Temperature of the soft assignment, relative to the median squared token-word
    /// distance.
    #[arg(long, default_value_t = 0.1)]
    pub tau: f32,
    /// k-means seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

fn codebook(a: &CodebookArgs) -> anyhow::Result<u8> {
    let weights = a.models.join(format!("{}.safetensors", a.model.name()));
    let vit = VitEncoder::load(&weights)?;
    let ds = Dataset::open(&a.data)?;
    let mut entries = ds.split(&a.split)?;
    if let Some(n) = a.limit {
        entries.truncate(n);
    }
    anyhow::ensure!(!entries.is_empty(), "split `{}` is empty", a.split);
    let crops = load_crops_centre(&entries, vit.model().config.size as u32, 1.0)?;
    let pb = embed_bar(crops.len(), a.model.name());
    let mut tokens = Vec::new();
    for chunk in crops.chunks(64) {
        tokens.extend(vit.colour_tokens(chunk)?.into_iter().flatten());
        pb.inc(chunk.len() as u64);
    }
    pb.finish_and_clear();
    let dim = 3 * vit.model().config.dim / 2;
    let t = std::time::Instant::now();
    let mut cb = ColourCodebook::fit(&tokens, dim, a.k, a.tau, a.seed)?;
    cb.model = a.model.name().to_string();
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| codebook_path(&a.models, a.model.name()));
    cb.save(&out)?;
    println!(
        "{} colour words of dimension {dim} from {} tokens of {} photos ({} split) in {:.1} s; \
         temperature {} x {:.4}; wrote {}",
        cb.k(),
        tokens.len() / dim,
        crops.len(),
        a.split,
        t.elapsed().as_secs_f64(),
        cb.tau,
        cb.median_sq_dist,
        out.display()
    );
    Ok(0)
}

/// `perception train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Dataset folder (Grocery Store layout).
    #[arg(long)]
    pub data: PathBuf,
    /// vit-ae, vit-cm or vit-cm-dwt.
    #[arg(long)]
    pub model: ModelKind,
    /// Weights file (safetensors); the config goes to `<out>.json`, the loss to
    /// `<out>.loss.csv` and `<out>.loss.png`.
    #[arg(long)]
    pub out: PathBuf,
    /// Split to train on (default: train minus the held-out tuning third).
    #[arg(long, default_value = "train-fit")]
    pub split: String,
    /// Epochs.
    #[arg(long, default_value_t = 10)]
    pub epochs: usize,
    /// Stop after this many steps.
    #[arg(long)]
    pub max_steps: Option<usize>,
    /// Use only this many photos (seeded shuffle).
    #[arg(long)]
    pub limit: Option<usize>,
    /// Crops per step.
    #[arg(long, default_value_t = 16)]
    pub batch: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = 1e-4)]
    pub lr: f64,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Transformer layers per encoder.
    #[arg(long, default_value_t = 1)]
    pub depth: usize,
    /// Feed-forward hidden size.
    #[arg(long, default_value_t = 2048)]
    pub ff: usize,
    /// Crop side in pixels (multiple of 16).
    #[arg(long, default_value_t = 64)]
    pub size: usize,
}

/// `perception eval`.
#[derive(Debug, Clone, Args)]
pub struct EvalArgs {
    /// Dataset folder.
    #[arg(long)]
    pub data: PathBuf,
    /// train-holdout (tuning), val, test, train-fit, train, or a list file (default:
    /// `train-holdout` for the Grocery Store layout, `all` images for the class-per-folder
    /// layout).
    #[arg(long)]
    pub split: Option<String>,
    /// Sets per variant.
    #[arg(long, default_value_t = 500)]
    pub sets: usize,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Majority size range `MIN..MAX` (inclusive) or a single number.
    #[arg(long, default_value = "5..9")]
    pub majority: String,
    /// Folder with `vit-ae.safetensors`, `vit-cm.safetensors`, `vit-cm-dwt.safetensors`
    /// (missing ones are skipped).
    #[arg(long, default_value = "models")]
    pub models: PathBuf,
    /// Distance: euclidean or cosine.
    #[arg(long, default_value = "euclidean")]
    pub metric: String,
    /// Tune the calibrated rule on this split for this false-alarm rate (e.g. 0.05).
    #[arg(long)]
    pub calibrate_fa: Option<f64>,
    /// Frozen thresholds: the `--json` of a tuning run (default:
    /// `<models>/perception-calibration.json` when it exists; `none`: no frozen file). The
    /// evaluated split is never used to re-calibrate them; `--calibrate-fa` on top prints
    /// in-split thresholds as a second, labelled table.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Only these encoders (comma-separated names; default: all whose weights load).
    #[arg(long)]
    pub encoders: Option<String>,
    /// Input side of `efficientnet-lite0` in pixels (default: the pipeline's).
    #[arg(long)]
    pub size: Option<u32>,
    /// Write the results as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Noise floor of the k-NN ratio rule (its calibration and its columns): the row's
    /// median score counts as at least this distance (0 = scale-free; the pipeline uses 0.1).
    #[arg(long, default_value_t = 0.0)]
    pub floor: f64,
    /// Use the central fraction of each photo (both sides), e.g. 0.8; 1 = the whole photo.
    #[arg(long, default_value_t = 1.0)]
    pub centre: f64,
    /// Also write every photo's embeddings and the sets to this folder (for offline analysis):
    /// `<model>.colour.f32` / `<model>.content.f32` (little-endian, row-major, one row per
    /// photo) and `sets.json` (labels, dimensions, the three variants' sets).
    #[arg(long)]
    pub dump: Option<PathBuf>,
}

/// `perception detect`.
#[derive(Debug, Args)]
pub struct DetectArgs {
    /// Shelf image.
    pub image: PathBuf,
    /// Result JSON.
    #[arg(long)]
    pub out: PathBuf,
    /// Annotated PNG (default: `<out>.png`): boxes green, flagged items red.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Encoder: colour-histogram, joint-histogram, vit-ae, vit-cm, vit-cm-dwt, vit-cm-bow,
    /// vit-cm-dwt-bow, efficientnet-lite0 (the pipeline's).
    #[arg(long, default_value = super::config::PIPELINE_ENCODER)]
    pub encoder: String,
    /// Folder with the weights.
    #[arg(long, default_value = "models")]
    pub models: PathBuf,
    /// Concept slice: colour, content, both, mixed (default: the rule's; the pipeline's is
    /// `mixed`, every other rule's `colour`).
    #[arg(long)]
    pub concept: Option<Concept>,
    /// Boxplot whisker, or the ratio of the ratio rules. Default: 1.5 for boxplot and
    /// agglomerative, the pipeline's calibrated 2.30 for knn-ratio, median-ratio and pipeline.
    #[arg(long)]
    pub whisker: Option<f64>,
    /// Rule: boxplot (the paper's), median-ratio or knn-ratio (then `--whisker` is the
    /// ratio), agglomerative, global-nn / global-knn / global-mean (one distance threshold;
    /// `--whisker` is the distance), or pipeline (what `shelfbot run` applies: global k-NN
    /// distance on efficientnet-lite0 `mixed`, frozen in `models/perception-calibration.json`,
    /// at most one flag per row). Default: `pipeline` with the pipeline's encoder, else
    /// `boxplot` (the pipeline's threshold is a distance in its own encoder's units).
    #[arg(long)]
    pub rule: Option<String>,
    /// The rows' geometry and records (JSON list of `ShelfRow`, as `shelfbot run` scans them):
    /// boxes found by `--detector` (default here: `classical`, the run's) are assigned to
    /// these rows and slots, exactly as in a run.
    #[arg(long, conflicts_with = "boxes")]
    pub rows: Option<PathBuf>,
    /// Ground-truth boxes (JSON from `perception render --gt`) instead of a detector.
    #[arg(long, conflicts_with_all = ["detector", "detector_model"])]
    pub boxes: Option<PathBuf>,
    /// Product localisation (unless `--boxes` gives the boxes).
    #[command(flatten)]
    pub localise: DetectorArgs,
}

/// `--detector` and `--detector-model`: the product detector (`perception detect`, `run`,
/// `kb`).
#[derive(Debug, Clone, Args)]
pub struct DetectorArgs {
    /// Product detector: `classical` (background subtraction and connected components, for
    /// rendered shelves; the default of `run` and `kb`), `centernet` (the detector trained on
    /// real photos; the default of `perception detect`) or `onnx` (the ONNX objectness
    /// network at `--detector-model`; needs the `onnx` feature).
    #[arg(long)]
    pub detector: Option<String>,
    /// The model for `--detector onnx` (default: the committed `models/detector.onnx`) or
    /// `--detector centernet` (default: `models/product-detector.safetensors`).
    #[arg(long, value_name = "FILE")]
    pub detector_model: Option<PathBuf>,
}

impl DetectorArgs {
    /// The chosen detector (`classical` when none is named); errors on an unknown name, or
    /// `onnx` without the `onnx` feature.
    pub fn detector(&self) -> Result<Detector, PerceptionError> {
        self.detector_or("classical")
    }

    /// The chosen detector, `default` when none is named.
    pub fn detector_or(&self, default: &str) -> Result<Detector, PerceptionError> {
        let name = self.detector.as_deref().unwrap_or(default);
        let model = self.detector_model.clone().unwrap_or_else(|| {
            default_models_dir().join(if name == "centernet" {
                super::centernet::HEAD_FILE
            } else {
                "detector.onnx"
            })
        });
        Detector::from_name(name, &model)
    }
}

/// `perception render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Shelf spec (JSON, see `ShelfSpec`).
    pub spec: PathBuf,
    /// PNG to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Ground-truth boxes JSON to write.
    #[arg(long)]
    pub gt: Option<PathBuf>,
}

fn parse_majority(s: &str) -> anyhow::Result<(usize, usize)> {
    let parse = |x: &str| {
        x.trim()
            .parse::<usize>()
            .with_context(|| format!("bad majority `{s}`"))
    };
    let (a, b) = match s.split_once("..") {
        Some((a, b)) => (parse(a)?, parse(b.trim_start_matches('='))?),
        None => {
            let k = parse(s)?;
            (k, k)
        }
    };
    anyhow::ensure!(a >= 2 && a <= b, "majority `{s}`: need 2 <= MIN <= MAX");
    Ok((a, b))
}

fn parse_metric(s: &str) -> anyhow::Result<Metric> {
    match s.to_ascii_lowercase().as_str() {
        "euclidean" => Ok(Metric::Euclidean),
        "cosine" => Ok(Metric::Cosine),
        _ => anyhow::bail!("unknown metric `{s}` (euclidean, cosine)"),
    }
}

/// The JSON written by `eval --json`.
#[derive(Debug, Serialize, Deserialize)]
pub struct EvalJson {
    /// The dataset folder's name (e.g. `grocery`, `products`).
    #[serde(default)]
    pub data: String,
    /// Split evaluated.
    pub split: String,
    /// Sets per variant.
    pub sets: usize,
    /// Seed.
    pub seed: u64,
    /// Majority range.
    pub majority: (usize, usize),
    /// Distance.
    pub metric: Metric,
    /// Calibrated whiskers, `model/concept -> whisker` (tuned on `calibrated_on`).
    pub calibration: BTreeMap<String, f64>,
    /// Split the whiskers were tuned on.
    pub calibrated_on: Option<String>,
    /// The false-alarm rate the whiskers were tuned for (`--calibrate-fa`; `null` in a file
    /// that only reports frozen thresholds).
    #[serde(default)]
    pub false_alarm_target: Option<f64>,
    /// Noise floor of the k-NN ratio rule (`--floor`).
    #[serde(default)]
    pub floor: f64,
    /// All results (frozen thresholds where a calibration file was read).
    pub results: Vec<ConfigResult>,
    /// With `--calibrate-fa` and a frozen file: the same rules calibrated on this split (for
    /// comparison only).
    #[serde(default)]
    pub results_in_split: Vec<ConfigResult>,
    /// The configuration `shelfbot run` uses, with its frozen threshold.
    #[serde(default)]
    pub pipeline: Option<PipelineJson>,
}

/// The configuration `shelfbot run` uses, scored on the evaluated split with its frozen
/// threshold (fractions 0-1; `same` is `null` where the split has no same-coarse sets).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PipelineJson {
    /// Encoder name.
    pub encoder: String,
    /// Rule, e.g. `global-knn (mixed, threshold 0.5432, frozen from train-holdout)`.
    pub rule: String,
    /// Other-coarse sets.
    pub other: RateJson,
    /// Same-coarse sets.
    pub same: Option<RateJson>,
    /// Clean rows.
    pub clean: CleanJson,
}

/// Success and top-1 as fractions.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct RateJson {
    /// Exactly the anomaly flagged.
    pub success: f64,
    /// The anomaly scored highest.
    pub top1: f64,
}

/// False alarms as a fraction of clean rows.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct CleanJson {
    /// Clean rows with any flag.
    pub false_alarms: f64,
}

impl RateJson {
    fn of(c: &super::eval::Counts) -> Self {
        RateJson {
            success: c.success_pct() / 100.0,
            top1: c.top1_pct() / 100.0,
        }
    }
}

/// The sets of one evaluation.
struct EvalSets {
    other: Vec<super::eval::EvalSet>,
    same: Vec<super::eval::EvalSet>,
    clean: Vec<super::eval::EvalSet>,
}

/// Thresholds of one run: frozen ones (from a calibration file) and, with `--calibrate-fa`,
/// ones tuned on the evaluated split.
struct Thresholds {
    frozen: BTreeMap<String, f64>,
    frozen_on: Option<String>,
    in_split: BTreeMap<String, f64>,
}

/// Reads the calibration file of `--calibration` (default: `<models>/perception-calibration.json`
/// when it exists; `none` reads nothing).
fn frozen_thresholds(a: &EvalArgs) -> anyhow::Result<(BTreeMap<String, f64>, Option<String>)> {
    let path = match &a.calibration {
        Some(p) if p.as_os_str() == "none" => return Ok((BTreeMap::new(), None)),
        Some(p) => p.clone(),
        None => {
            let p = a.models.join(CALIBRATION_FILE);
            if !p.is_file() {
                return Ok((BTreeMap::new(), None));
            }
            p
        }
    };
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let j: EvalJson =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    anyhow::ensure!(
        j.floor == a.floor,
        "{} was calibrated with --floor {}; pass the same --floor (got {})",
        path.display(),
        j.floor,
        a.floor
    );
    eprintln!(
        "frozen thresholds from {} (tuned on `{}`)",
        path.display(),
        j.calibrated_on.as_deref().unwrap_or("?")
    );
    Ok((j.calibration, j.calibrated_on))
}

/// Every threshold of one (model, concept): tuned on `clean` into `tuned` when `target` is
/// given, and the values the table uses (`use_tuned`: the tuned ones, else `frozen`).
struct Tuning<'a> {
    target: Option<f64>,
    frozen: &'a BTreeMap<String, f64>,
    tuned: &'a mut BTreeMap<String, f64>,
    use_tuned: bool,
}

impl Tuning<'_> {
    fn get(
        &mut self,
        key: String,
        tune: impl FnOnce(f64) -> Result<f64, PerceptionError>,
    ) -> Result<Option<f64>, PerceptionError> {
        if let Some(t) = self.target {
            let v = tune(t)?;
            self.tuned.insert(key.clone(), v);
            if self.use_tuned {
                return Ok(Some(v));
            }
        }
        Ok(self.frozen.get(&key).copied())
    }
}

/// The rules of one (model, concept) with their thresholds.
fn concept_rules(
    name: &str,
    concept: Concept,
    emb: &[ConceptEmbedding],
    sets: &EvalSets,
    a: &EvalArgs,
    metric: Metric,
    mut t: Tuning<'_>,
) -> Result<Vec<(String, Rule)>, PerceptionError> {
    let key = format!("{name}/{}", concept.name());
    let clean = &sets.clean;
    let whisker = t.get(key.clone(), |x| {
        calibrate_whisker(emb, clean, concept, metric, x)
    })?;
    let ratio = t.get(format!("{key}/ratio"), |x| {
        calibrate_ratio(emb, clean, concept, metric, x)
    })?;
    let knn = t.get(format!("{key}/knn-ratio"), |x| {
        calibrate_knn_ratio(emb, clean, concept, metric, x, a.floor)
    })?;
    let mut global = Vec::new();
    for stat in GlobalStat::ALL {
        let g = t.get(format!("{key}/global-{}", stat.name()), |x| {
            calibrate_global(emb, clean, concept, metric, stat, x)
        })?;
        if let Some(g) = g {
            global.push((stat, g));
        }
    }
    let mut rules = table_rules(concept, metric, whisker, ratio, knn, a.floor);
    rules.extend(global_rules(concept, metric, &global));
    Ok(rules)
}

/// Scores rules on the three variants.
fn score_rules(
    name: &str,
    concept: Concept,
    emb: &[ConceptEmbedding],
    sets: &EvalSets,
    rules: Vec<(String, Rule)>,
) -> Result<Vec<ConfigResult>, PerceptionError> {
    rules
        .into_iter()
        .map(|(rule_name, rule)| {
            Ok(ConfigResult {
                model: name.to_string(),
                concept,
                rule: rule_name,
                whisker: rule.whisker,
                other_coarse: score_sets(emb, &sets.other, &rule)?,
                same_coarse: score_sets(emb, &sets.same, &rule)?,
                clean: score_sets(emb, &sets.clean, &rule)?,
            })
        })
        .collect()
}

/// Embeds crops with a progress bar.
fn embed_all(
    enc: &dyn ConceptEncoder,
    crops: &[RgbImage],
) -> Result<Vec<ConceptEmbedding>, PerceptionError> {
    let pb = embed_bar(crops.len(), enc.name());
    let mut emb = Vec::with_capacity(crops.len());
    for chunk in crops.chunks(64) {
        emb.extend(enc.encode(chunk)?);
        pb.inc(chunk.len() as u64);
    }
    pb.finish_and_clear();
    Ok(emb)
}

/// Writes one encoder's embeddings for `--dump`.
fn dump_embeddings(
    d: &std::path::Path,
    name: &str,
    emb: &[ConceptEmbedding],
    dims: &mut BTreeMap<String, usize>,
) -> anyhow::Result<()> {
    for (part, get) in [
        (
            "colour",
            (|e: &ConceptEmbedding| &e.colour) as fn(&ConceptEmbedding) -> &Vec<f32>,
        ),
        ("content", |e: &ConceptEmbedding| &e.content),
    ] {
        let bytes: Vec<u8> = emb
            .iter()
            .flat_map(|e| get(e).iter().flat_map(|x| x.to_le_bytes()))
            .collect();
        let f = d.join(format!("{name}.{part}.f32"));
        std::fs::write(&f, bytes).with_context(|| format!("writing {}", f.display()))?;
        dims.insert(
            format!("{name}.{part}"),
            emb.first().map_or(0, |e| get(e).len()),
        );
    }
    Ok(())
}

/// The concept slices the table shows for an encoder.
fn table_concepts(name: &str) -> Vec<Concept> {
    match name {
        "vit-ae" => vec![Concept::Both],
        "efficientnet-lite0" | "efficientnet-lite0-uncentred" => {
            vec![Concept::Content, Concept::Both, Concept::Mixed]
        }
        _ => Concept::ALL.to_vec(),
    }
}

/// Draws the three variants' sets; same-coarse sets only where two classes share a coarse
/// class (never in the class-per-folder layout).
fn draw_sets(
    entries: &[super::dataset::Entry],
    a: &EvalArgs,
    majority: (usize, usize),
) -> anyhow::Result<EvalSets> {
    let mut rng = Pcg64::seed_from_u64(a.seed);
    let other = make_sets(entries, Variant::OtherCoarse, a.sets, majority, &mut rng)?;
    let mut coarse_classes: BTreeMap<u32, std::collections::BTreeSet<u32>> = BTreeMap::new();
    for e in entries {
        coarse_classes.entry(e.coarse).or_default().insert(e.fine);
    }
    let same = if coarse_classes.values().any(|f| f.len() >= 2) {
        make_sets(entries, Variant::SameCoarse, a.sets, majority, &mut rng)?
    } else {
        eprintln!("no two classes share a coarse class: no same-coarse sets");
        Vec::new()
    };
    let clean = make_sets(entries, Variant::Clean, a.sets, majority, &mut rng)?;
    Ok(EvalSets { other, same, clean })
}

/// The pipeline object: the configuration of `shelfbot run` with its frozen threshold.
fn pipeline_json(
    emb: &[ConceptEmbedding],
    sets: &EvalSets,
) -> Result<PipelineJson, PerceptionError> {
    let cfg = PerceptionConfig::pipeline();
    let rule = cfg.rule;
    let other = score_sets(emb, &sets.other, &rule)?;
    let same = score_sets(emb, &sets.same, &rule)?;
    let clean = score_sets(emb, &sets.clean, &rule)?;
    Ok(PipelineJson {
        encoder: cfg.encoder.clone(),
        rule: cfg.describe_rule(),
        other: RateJson::of(&other),
        same: (same.sets > 0).then(|| RateJson::of(&same)),
        clean: CleanJson {
            false_alarms: clean.flagged_pct() / 100.0,
        },
    })
}

/// What the encoders' loop of `eval` produced.
#[derive(Default)]
struct Scored {
    results: Vec<ConfigResult>,
    in_split: Vec<ConfigResult>,
    dims: BTreeMap<String, usize>,
    pipeline: Option<PipelineJson>,
}

/// The split's entries (default split: `all` for class-per-folder data, else
/// `train-holdout`), with a summary line on stderr.
fn eval_entries(a: &EvalArgs) -> anyhow::Result<(String, Vec<super::dataset::Entry>)> {
    let ds = Dataset::open(&a.data)?;
    let split = a.split.clone().unwrap_or_else(|| {
        if ds.folders.is_some() {
            "all"
        } else {
            "train-holdout"
        }
        .to_string()
    });
    let entries = ds.split(&split)?;
    anyhow::ensure!(!entries.is_empty(), "split `{}` is empty", split);
    let classes = entries
        .iter()
        .map(|e| e.fine)
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    let layout = if ds.folders.is_some() {
        " (class-per-folder layout)"
    } else {
        ""
    };
    eprintln!(
        "split {split}: {} photos in {classes} classes{layout}",
        entries.len()
    );
    Ok((split, entries))
}

/// Embeds the photos with every wanted encoder and scores every rule of the table.
fn score_encoders(
    a: &EvalArgs,
    entries: &[super::dataset::Entry],
    sets: &EvalSets,
    metric: Metric,
    th: &mut Thresholds,
    primary_in_split: bool,
) -> anyhow::Result<Scored> {
    let wanted: Option<Vec<&str>> = a
        .encoders
        .as_deref()
        .map(|s| s.split(',').map(str::trim).collect());
    let pipeline_encoder = PerceptionConfig::pipeline().encoder;
    let mut crops_by_size: BTreeMap<u32, Vec<RgbImage>> = BTreeMap::new();
    let mut out = Scored::default();
    for name in ENCODERS {
        if wanted.as_ref().is_some_and(|w| !w.contains(name)) {
            continue;
        }
        let enc: Box<dyn ConceptEncoder> = match load_encoder_sized(name, &a.models, a.size) {
            Ok(e) => e,
            Err(e) => {
                eprintln!("skipping {name}: {e}");
                continue;
            }
        };
        let size = enc.input_size();
        if let std::collections::btree_map::Entry::Vacant(v) = crops_by_size.entry(size) {
            v.insert(load_crops_centre(entries, size, a.centre)?);
        }
        let emb = embed_all(enc.as_ref(), &crops_by_size[&size])?;
        if let Some(d) = &a.dump {
            dump_embeddings(d, name, &emb, &mut out.dims)?;
        }
        if *name == pipeline_encoder {
            out.pipeline = Some(pipeline_json(&emb, sets)?);
        }
        for concept in table_concepts(name) {
            let t = Tuning {
                target: a.calibrate_fa,
                frozen: &th.frozen,
                tuned: &mut th.in_split,
                use_tuned: primary_in_split,
            };
            let rules = concept_rules(name, concept, &emb, sets, a, metric, t)?;
            out.results
                .extend(score_rules(name, concept, &emb, sets, rules)?);
            if !primary_in_split && a.calibrate_fa.is_some() {
                let mut scratch = BTreeMap::new();
                let t = Tuning {
                    target: a.calibrate_fa,
                    frozen: &th.frozen,
                    tuned: &mut scratch,
                    use_tuned: true,
                };
                let rules = concept_rules(name, concept, &emb, sets, a, metric, t)?;
                out.in_split
                    .extend(score_rules(name, concept, &emb, sets, rules)?);
            }
        }
    }
    Ok(out)
}

fn eval(a: &EvalArgs) -> anyhow::Result<u8> {
    let majority = parse_majority(&a.majority)?;
    let metric = parse_metric(&a.metric)?;
    let (split, entries) = eval_entries(a)?;
    let a = &EvalArgs {
        split: Some(split.clone()),
        ..a.clone()
    };
    let sets = draw_sets(&entries, a, majority)?;
    if let Some(d) = &a.dump {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let (frozen, frozen_on) = frozen_thresholds(a)?;
    let mut th = Thresholds {
        frozen,
        frozen_on,
        in_split: BTreeMap::new(),
    };
    // Without a frozen file, a tuning run (`--calibrate-fa`) scores its own thresholds.
    let primary_in_split = th.frozen.is_empty();
    let scored = score_encoders(a, &entries, &sets, metric, &mut th, primary_in_split)?;
    print_eval(
        a,
        &entries,
        majority,
        metric,
        &th,
        primary_in_split,
        &scored.results,
        &scored.in_split,
        scored.pipeline.as_ref(),
    );
    if let Some(d) = &a.dump {
        write_dump(d, &entries, &sets, &scored.dims)?;
    }
    if let Some(p) = &a.json {
        let (calibration, calibrated_on) = if a.calibrate_fa.is_some() {
            (th.in_split.clone(), Some(split.clone()))
        } else {
            (th.frozen.clone(), th.frozen_on.clone())
        };
        let j = EvalJson {
            data: a
                .data
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default(),
            split,
            sets: a.sets,
            seed: a.seed,
            majority,
            metric,
            calibration,
            calibrated_on,
            false_alarm_target: a.calibrate_fa,
            floor: a.floor,
            results: scored.results,
            results_in_split: scored.in_split,
            pipeline: scored.pipeline,
        };
        std::fs::write(p, serde_json::to_string_pretty(&j)?)
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(0)
}

#[allow(clippy::too_many_arguments)]
fn print_eval(
    a: &EvalArgs,
    entries: &[super::dataset::Entry],
    majority: (usize, usize),
    metric: Metric,
    th: &Thresholds,
    primary_in_split: bool,
    results: &[ConfigResult],
    in_split: &[ConfigResult],
    pipeline: Option<&PipelineJson>,
) {
    let split = a.split.as_deref().unwrap_or("?");
    println!(
        "Co-AD evaluation: split {} ({} photos), {} sets per variant, seed {}, rows of {}..={} + 1, {:?} distance",
        split,
        entries.len(),
        a.sets,
        a.seed,
        majority.0,
        majority.1,
        metric
    );
    println!("success = exactly the anomaly flagged; other/same = anomaly from another/the same coarse class; false alarms = clean rows with any flag");
    match (&th.frozen_on, primary_in_split) {
        (Some(on), false) => println!("calibrated rules (top-1 boxplot, ratios, global thresholds): frozen, tuned on `{on}` for <= 5 % false alarms"),
        _ if a.calibrate_fa.is_some() => println!("calibrated rules: tuned on this split (`{}`)", split),
        _ => println!("no calibration file: calibrated rules left out"),
    }
    if a.floor > 0.0 {
        println!(
            "k-NN ratio with noise floor {}: the row's median score counts as at least {}",
            a.floor, a.floor
        );
    }
    print!("{}", format_table(results));
    println!();
    println!("global-threshold rules (at most one flag; threshold = one distance for every row):");
    print!("{}", format_global_table(results));
    if !in_split.is_empty() {
        println!();
        println!(
            "for comparison only: global-threshold rules calibrated IN-SPLIT on `{}` (optimistic):",
            split
        );
        print!("{}", format_global_table(in_split));
    }
    if let Some(p) = pipeline {
        println!();
        println!(
            "pipeline ({}, {}): other-coarse success {:.1} % (top-1 {:.1} %), same-coarse {}, false alarms {:.1} %",
            p.encoder,
            p.rule,
            100.0 * p.other.success,
            100.0 * p.other.top1,
            p.same.map_or("-".to_string(), |s| format!("{:.1} % (top-1 {:.1} %)", 100.0 * s.success, 100.0 * s.top1)),
            100.0 * p.clean.false_alarms
        );
    }
}

fn write_dump(
    d: &std::path::Path,
    entries: &[super::dataset::Entry],
    sets: &EvalSets,
    dims: &BTreeMap<String, usize>,
) -> anyhow::Result<()> {
    let js = |v: &[super::eval::EvalSet]| -> Vec<serde_json::Value> {
        v.iter()
            .map(|s| serde_json::json!({"members": s.members, "anomaly": s.anomaly}))
            .collect()
    };
    let meta = serde_json::json!({
        "fine": entries.iter().map(|e| e.fine).collect::<Vec<_>>(),
        "coarse": entries.iter().map(|e| e.coarse).collect::<Vec<_>>(),
        "dims": dims,
        "other": js(&sets.other),
        "same": js(&sets.same),
        "clean": js(&sets.clean),
    });
    let f = d.join("sets.json");
    std::fs::write(&f, meta.to_string()).with_context(|| format!("writing {}", f.display()))?;
    Ok(())
}

fn train(a: &TrainArgs) -> anyhow::Result<u8> {
    let config = VitConfig {
        depth: a.depth,
        ff: a.ff,
        size: a.size,
        ..VitConfig::paper(a.model)
    };
    let opts = TrainOptions {
        epochs: a.epochs,
        batch: a.batch,
        lr: a.lr,
        seed: a.seed,
        max_steps: a.max_steps,
        progress: true,
    };
    let s = train_command(&a.data, &a.split, a.limit, config, &a.out, &opts)?;
    println!(
        "trained {} on {} crops: {} steps in {:.0} s; loss colour {:.4} -> {:.4}, content {:.4} -> {:.4}",
        a.model.name(),
        s.crops,
        s.steps,
        s.seconds,
        s.loss_first_last[0],
        s.loss_first_last[1],
        s.loss_first_last[2],
        s.loss_first_last[3]
    );
    println!(
        "wrote {}, {}, {}",
        s.weights.display(),
        s.csv.display(),
        s.png.display()
    );
    Ok(0)
}

/// The JSON written by `detect`.
#[derive(Debug, Serialize, Deserialize)]
pub struct DetectJson {
    /// Input image.
    pub image: PathBuf,
    /// Encoder used.
    pub encoder: String,
    /// Localisation used: `ground-truth`, `classical`, `onnx` or `centernet`.
    #[serde(default)]
    pub detector: String,
    /// Rule used.
    pub rule: Rule,
    /// Rows.
    pub rows: Vec<RowResult>,
    /// The anomalies of the one perception path ([`scan`]): type, row, slot, item, score,
    /// `belongs_to`, reason.
    #[serde(default)]
    pub anomalies: Vec<Anomaly>,
}

/// Draws boxes: green, flagged red (3 px).
pub fn annotate(img: &RgbImage, rows: &[RowResult]) -> RgbImage {
    let mut out = img.clone();
    let mut rect = |b: &BBox, c: [u8; 3], t: u32| {
        for k in 0..t {
            let (x0, y0) = (b.x.saturating_sub(k), b.y.saturating_sub(k));
            let (x1, y1) = (
                (b.x + b.w + k).min(out.width()),
                (b.y + b.h + k).min(out.height()),
            );
            for x in x0..x1 {
                for y in [y0, y1.saturating_sub(1)] {
                    out.put_pixel(x, y, Rgb(c));
                }
            }
            for y in y0..y1 {
                for x in [x0, x1.saturating_sub(1)] {
                    out.put_pixel(x, y, Rgb(c));
                }
            }
        }
    };
    for r in rows {
        for (i, it) in r.items.iter().enumerate() {
            if !r.flagged.contains(&i) {
                rect(&it.bbox, [40, 200, 40], 1);
            }
        }
        for &i in &r.flagged {
            if let Some(it) = r.items.get(i) {
                rect(&it.bbox, [230, 20, 20], 3);
            }
        }
    }
    out
}

/// The rule of `perception detect`: `--rule`, then `--concept` and `--whisker` on top.
fn detect_rule(a: &DetectArgs) -> anyhow::Result<Rule> {
    let pipeline = PerceptionConfig::pipeline().rule;
    let base = |kind| Rule {
        kind,
        whisker: 1.5,
        ..Rule::default()
    };
    let ratio = |kind| Rule {
        kind,
        whisker: PIPELINE_RATIO,
        ..Rule::default()
    };
    let global = |stat| Rule {
        kind: RuleKind::Global { stat },
        max_flags: Some(1),
        ..pipeline
    };
    let name = a.rule.clone().unwrap_or_else(|| {
        if a.encoder == super::config::PIPELINE_ENCODER {
            "pipeline".into()
        } else {
            "boxplot".into()
        }
    });
    let mut rule = match name.as_str() {
        "boxplot" => base(RuleKind::Boxplot),
        "median-ratio" => ratio(RuleKind::MedianRatio),
        "knn-ratio" => ratio(RuleKind::KnnRatio),
        "agglomerative" => base(RuleKind::Agglomerative {
            linkage: Linkage::Average,
        }),
        "global-nn" => global(GlobalStat::Nn),
        "global-knn" => global(GlobalStat::Knn),
        "global-mean" => global(GlobalStat::Mean),
        "pipeline" => pipeline,
        other => anyhow::bail!(
            "unknown rule `{other}` (boxplot, median-ratio, knn-ratio, agglomerative, global-nn, global-knn, global-mean, pipeline)"
        ),
    };
    if let Some(c) = a.concept {
        rule.concept = c;
    }
    if let Some(w) = a.whisker {
        anyhow::ensure!(
            w.is_finite() && w > 0.0,
            "--whisker {w}: must be a positive number"
        );
        rule.whisker = w;
    }
    Ok(rule)
}

fn detect(a: &DetectArgs) -> anyhow::Result<u8> {
    let rule = detect_rule(a)?;
    let img = load_rgb(&a.image)?;
    let enc = load_encoder(&a.encoder, &a.models)?;
    let scan_given = |rows: &[ShelfRow], given: &[Vec<(usize, BBox)>], name| -> anyhow::Result<_> {
        let seen = scan(
            &img,
            rows,
            Boxes::Given(given),
            enc.as_ref(),
            &rule,
            &paper_detections(),
        )?;
        Ok((seen, name))
    };
    let (seen, detector) = match (&a.rows, &a.boxes) {
        (Some(p), _) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            let rows: Vec<ShelfRow> =
                serde_json::from_str(&text).with_context(|| format!("parsing {}", p.display()))?;
            let d = a.localise.detector()?;
            let seen = scan(
                &img,
                &rows,
                Boxes::Detect(&d),
                enc.as_ref(),
                &rule,
                &paper_detections(),
            )?;
            (seen, d.name())
        }
        (None, Some(p)) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            let boxes: Vec<Vec<ItemBox>> =
                serde_json::from_str(&text).with_context(|| format!("parsing {}", p.display()))?;
            let (rows, given) = localised_rows(&img, &Localisation::GroundTruth(boxes))?;
            scan_given(&rows, &given, "ground-truth")?
        }
        (None, None) => {
            let d = a.localise.detector_or("centernet")?;
            let (rows, given) = localised_rows(&img, &Localisation::from_detector(&d)?)?;
            scan_given(&rows, &given, d.name())?
        }
    };
    let anomalies = seen.anomalies.clone();
    let rows: Vec<RowResult> = seen
        .rows
        .into_iter()
        .enumerate()
        .map(|(r, row)| row_result(r, row))
        .collect();
    for r in &rows {
        println!(
            "row {}: {} items, flagged {:?}{}",
            r.row,
            r.items.len(),
            r.flagged_ids(),
            match r.status {
                super::detect::RowStatus::NotEnoughItems { found, needed } =>
                    format!(" (not enough items: {found}, need {needed})"),
                _ => String::new(),
            }
        );
    }
    for an in &anomalies {
        println!(
            "{:?} in row {} slot {}: {}",
            an.kind, an.row, an.slot, an.reason
        );
    }
    let png = a.png.clone().unwrap_or_else(|| a.out.with_extension("png"));
    annotate(&img, &rows)
        .save(&png)
        .with_context(|| format!("writing {}", png.display()))?;
    let j = DetectJson {
        image: a.image.clone(),
        encoder: enc.name().to_string(),
        detector: detector.to_string(),
        rule,
        rows,
        anomalies,
    };
    std::fs::write(&a.out, serde_json::to_string_pretty(&j)?)
        .with_context(|| format!("writing {}", a.out.display()))?;
    println!("wrote {} and {}", a.out.display(), png.display());
    Ok(0)
}

fn render(a: &RenderArgs) -> anyhow::Result<u8> {
    let text = std::fs::read_to_string(&a.spec)
        .with_context(|| format!("reading {}", a.spec.display()))?;
    let spec: ShelfSpec =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", a.spec.display()))?;
    let shelf = render_shelf(&spec)?;
    shelf
        .image
        .save(&a.out)
        .with_context(|| format!("writing {}", a.out.display()))?;
    if let Some(g) = &a.gt {
        std::fs::write(g, serde_json::to_string_pretty(&item_boxes(&shelf.rows))?)
            .with_context(|| format!("writing {}", g.display()))?;
    }
    println!("wrote {}", a.out.display());
    Ok(0)
}

/// Runs a perception subcommand; returns the process exit code.
pub fn run(cmd: &PerceptionCommand) -> anyhow::Result<u8> {
    match cmd {
        PerceptionCommand::Train(a) => train(a),
        PerceptionCommand::Eval(a) => eval(a),
        PerceptionCommand::Detect(a) => detect(a),
        PerceptionCommand::Render(a) => render(a),
        PerceptionCommand::Codebook(a) => codebook(a),
        PerceptionCommand::FitCentre(a) => fit_centre(a),
        PerceptionCommand::TrainDetector(a) => super::detector_cli::train_detector(a),
        PerceptionCommand::EvalDetector(a) => super::detector_cli::eval_detector(a),
    }
}
