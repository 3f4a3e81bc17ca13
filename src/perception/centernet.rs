//! The product detector for real photos: a class-agnostic CenterNet-style head on frozen
//! EfficientNet-Lite0 feature maps.
//!
//! The image is resized to `size` x `size` (224 px; aspect ratio not kept), Lite0 runs up to
//! its last stride-32 block ([`super::efficientnet::Lite0Direct::feature_maps`]), and the
//! stride-16 map (block 10, 112 channels) and the stride-32 map (block 15, 320 channels,
//! nearest-upsampled) are stacked into a `432 x 14 x 14` input. The head (1x1 conv to `mid`
//! channels, ReLU, 3x3 conv, ReLU, 1x1 conv to 5) predicts per grid cell an objectness logit
//! ("a product's centre is near here"), the box centre's offset from the cell centre and the
//! log box size, all in grid cells. Decoding keeps every cell whose objectness reaches the
//! threshold, turns it into its box and removes duplicates by greedy non-maximum suppression;
//! [`rows_from_boxes`] groups the boxes into shelf rows by their centres' heights. Two
//! config options change inference only: `flip` (test-time mirror, outputs averaged before
//! decoding) and `infer_size` (another input side for the same head); both are off in the
//! committed config, see `docs/perception.md`.
//!
//! The head is trained by [`super::centernet_train`] (burn, autodiff, CPU) and stored as
//! `models/product-detector.safetensors` with its configuration in
//! `models/product-detector.json`; inference runs the head in plain Rust (it is small: 14 x
//! 14 cells), so a loaded detector is `Send + Sync` and images can be spread over threads.
//!
//! May depend on: (inside perception) efficientnet, encoder, error, shelf; external crates
//! burn, image, serde, serde_json.

use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::PaddingConfig2d;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::{Device, Tensor};
use image::imageops::FilterType;
use image::RgbImage;
use serde::{Deserialize, Serialize};

use super::efficientnet::{FeatureMap, Lite0Direct};
use super::encoder::check_nonempty;
use super::error::PerceptionError;
use super::shelf::BBox;

/// The committed head, relative to the models folder.
pub const HEAD_FILE: &str = "product-detector.safetensors";

/// The largest image side the detector accepts (the image is resized to 224 px anyway; a
/// bigger one is almost surely a mistake and would take seconds to resize).
pub const MAX_SIDE: u32 = 16_384;

/// Output channels of the head: objectness logit, centre offset x and y, log width and height.
pub const OUTPUTS: usize = 5;

/// The head's architecture and decoding parameters (saved as JSON next to the weights).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeadConfig {
    /// Input side in pixels.
    pub size: u32,
    /// Lite0 blocks whose outputs are stacked (the first sets the grid).
    pub taps: Vec<usize>,
    /// Channels of each tap.
    pub channels: Vec<usize>,
    /// Hidden channels of the head.
    pub mid: usize,
    /// 3x3 convolutions of the head: the first plain, the others dilated by 2 (wider
    /// context); 1 for the first committed head.
    #[serde(default = "one")]
    pub layers: usize,
    /// A cell is a detection when its objectness reaches this.
    pub threshold: f32,
    /// Candidates below this objectness are never decoded (the floor for AP curves).
    pub min_score: f32,
    /// Non-maximum suppression IoU.
    pub nms_iou: f32,
    /// The backbone weights, relative to the head's folder.
    pub backbone: String,
    /// Classes held out of training (validation by class).
    #[serde(default)]
    pub val_classes: Vec<String>,
    /// The input side at inference when it is not the training side `size` (a multiple of
    /// 32; the grid grows with it, the head is the same). Absent: `size`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub infer_size: Option<u32>,
    /// Test-time flip: the head also runs on the mirrored image and the two outputs are
    /// averaged (objectness probability, offsets, log sizes) before decoding; about half
    /// the speed. Absent: off (heads written before it existed decode as before).
    #[serde(default)]
    pub flip: bool,
}

fn one() -> usize {
    1
}

/// The output stride of EfficientNet-Lite0 block `b` (blocks 0: 2; 1-2: 4; 3-4: 8; 5-10: 16;
/// 11-15: 32).
pub fn lite0_stride(block: usize) -> usize {
    match block {
        0 => 2,
        1..=2 => 4,
        3..=4 => 8,
        5..=10 => 16,
        _ => 32,
    }
}

impl Default for HeadConfig {
    fn default() -> Self {
        HeadConfig {
            size: 224,
            taps: vec![10, 15],
            channels: vec![112, 320],
            mid: 64,
            layers: 1,
            threshold: 0.4,
            min_score: 0.05,
            nms_iou: 0.45,
            backbone: super::efficientnet::WEIGHTS_FILE.into(),
            val_classes: Vec::new(),
            infer_size: None,
            flip: false,
        }
    }
}

impl HeadConfig {
    /// Stacked input channels.
    pub fn in_channels(&self) -> usize {
        self.channels.iter().sum()
    }

    /// The grid side (the first tap's resolution).
    pub fn grid(&self) -> usize {
        (self.size as usize).div_ceil(self.taps.first().map_or(16, |&t| lite0_stride(t)))
    }

    /// The input side at inference (`infer_size`, else `size`).
    pub fn input_side(&self) -> u32 {
        self.infer_size.unwrap_or(self.size)
    }

    /// Checks the numbers.
    pub fn check(&self) -> Result<(), PerceptionError> {
        let ok = self.size >= 32
            && self
                .infer_size
                .is_none_or(|s| s >= 32 && s.is_multiple_of(32) && s <= 2048)
            && !self.taps.is_empty()
            && self.taps.len() == self.channels.len()
            && self.mid > 0
            && (1..=8).contains(&self.layers)
            && self.threshold > 0.0
            && self.threshold < 1.0
            && self.min_score > 0.0
            && self.min_score <= self.threshold
            && self.nms_iou > 0.0
            && self.nms_iou <= 1.0;
        if ok {
            Ok(())
        } else {
            Err(PerceptionError::Model(format!(
                "product detector config {self:?}: need size >= 32, an infer_size (if any) that \
                 is a multiple of 32 up to 2048, one channel count per tap, 1 to 8 layers, 0 < min_score <= threshold < 1, 0 < nms_iou <= 1"
            )))
        }
    }
}

/// The trainable head (burn module).
#[derive(Module, Debug)]
pub struct HeadNet {
    reduce: Conv2d,
    spatial: Conv2d,
    /// The dilated 3x3 convolutions after `spatial` (`layers - 1`).
    extra: Vec<Conv2d>,
    out: Conv2d,
}

/// Dilation of the 3x3 convolutions after the first.
const EXTRA_DILATION: usize = 2;

impl HeadNet {
    /// A freshly initialised head; the objectness bias starts at a prior of 0.1.
    pub fn new(config: &HeadConfig, device: &Device) -> Self {
        let mid = config.mid;
        let reduce = Conv2dConfig::new([config.in_channels(), mid], [1, 1]).init(device);
        let spatial = Conv2dConfig::new([mid, mid], [3, 3])
            .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
            .init(device);
        let d = EXTRA_DILATION;
        let extra = (1..config.layers.max(1))
            .map(|_| {
                Conv2dConfig::new([mid, mid], [3, 3])
                    .with_dilation([d, d])
                    .with_padding(PaddingConfig2d::Explicit(d, d, d, d))
                    .init(device)
            })
            .collect();
        let mut out = Conv2dConfig::new([mid, OUTPUTS], [1, 1]).init(device);
        if let Some(b) = out.bias.take() {
            let mut v: Vec<f32> = b.val().into_data().try_to_vec().unwrap_or_default();
            if let Some(first) = v.first_mut() {
                *first = -(0.9f32 / 0.1).ln();
            }
            let t = Tensor::<1>::from_data(burn::tensor::TensorData::new(v, [OUTPUTS]), device);
            out.bias = Some(burn::module::Param::from_tensor(t));
        }
        HeadNet {
            reduce,
            spatial,
            extra,
            out,
        }
    }

    /// `[B, C, H, W]` stacked features to `[B, 5, H, W]` raw outputs.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let x = burn::tensor::activation::relu(self.reduce.forward(x));
        let mut x = burn::tensor::activation::relu(self.spatial.forward(x));
        for c in &self.extra {
            x = burn::tensor::activation::relu(c.forward(x));
        }
        self.out.forward(x)
    }

    /// Writes the weights (safetensors) and `config` (`<path>.json`).
    pub fn save(&self, path: &Path, config: &HeadConfig) -> Result<(), PerceptionError> {
        let mut store = SafetensorsStore::from_file(path)
            .overwrite(true)
            .metadata("shelfbot-model", "product-detector");
        self.clone()
            .save_into(&mut store)
            .map_err(|e| PerceptionError::Model(format!("saving {}: {e:?}", path.display())))?;
        let cfg = path.with_extension("json");
        let json = serde_json::to_string_pretty(config)
            .map_err(|e| PerceptionError::Model(e.to_string()))?;
        std::fs::write(&cfg, json).map_err(|e| PerceptionError::io(&cfg, e))
    }

    /// Loads a head saved by [`HeadNet::save`] and its config.
    pub fn load(path: &Path, device: &Device) -> Result<(Self, HeadConfig), PerceptionError> {
        let cfg = path.with_extension("json");
        let text = std::fs::read_to_string(&cfg).map_err(|e| PerceptionError::io(&cfg, e))?;
        let config: HeadConfig = serde_json::from_str(&text)
            .map_err(|e| PerceptionError::Model(format!("{}: {e}", cfg.display())))?;
        config.check()?;
        if !path.is_file() {
            return Err(PerceptionError::Model(format!(
                "no product detector weights at {} (train them with `shelfbot perception \
                 train-detector`)",
                path.display()
            )));
        }
        let mut net = HeadNet::new(&config, device);
        let mut store = SafetensorsStore::from_file(path);
        let result = net
            .load_from(&mut store)
            .map_err(|e| PerceptionError::Model(format!("loading {}: {e:?}", path.display())))?;
        if !result.missing.is_empty() || !result.errors.is_empty() {
            return Err(PerceptionError::Model(format!(
                "{}: missing tensors {:?}, errors {:?}",
                path.display(),
                result.missing,
                result.errors
            )));
        }
        Ok((net, config))
    }
}

/// One convolution's weights as plain vectors: `w[out][in][ky][kx]`, `b[out]`.
#[derive(Debug, Clone)]
struct PlainConv {
    w: Vec<f32>,
    b: Vec<f32>,
    cin: usize,
    cout: usize,
    k: usize,
    dilation: usize,
}

impl PlainConv {
    fn of(conv: &Conv2d, dilation: usize) -> Result<Self, PerceptionError> {
        let read = |t: Tensor<1>| -> Result<Vec<f32>, PerceptionError> {
            t.into_data()
                .try_to_vec::<f32>()
                .map_err(|e| PerceptionError::Model(format!("head weights: {e:?}")))
        };
        let w4 = conv.weight.val();
        let [cout, cin, k, _] = w4.dims();
        let w = read(w4.flatten(0, 3))?;
        let b = match &conv.bias {
            Some(b) => read(b.val())?,
            None => vec![0.0; cout],
        };
        Ok(PlainConv {
            w,
            b,
            cin,
            cout,
            k,
            dilation,
        })
    }

    /// `x` is `[cin][h][w]`; same-size output `[cout][h][w]` (zero padding), optional ReLU.
    fn apply(&self, x: &[f32], h: usize, w: usize, relu: bool) -> Vec<f32> {
        let (k, r, d) = (self.k, self.k as isize / 2, self.dilation as isize);
        let n = h * w;
        let mut out = vec![0f32; self.cout * n];
        for (o, plane) in out.chunks_exact_mut(n).enumerate() {
            plane.fill(self.b[o]);
            for i in 0..self.cin {
                let src = &x[i * n..(i + 1) * n];
                for ky in 0..k {
                    for kx in 0..k {
                        let wv = self.w[((o * self.cin + i) * k + ky) * k + kx];
                        let (dy, dx) = ((ky as isize - r) * d, (kx as isize - r) * d);
                        for y in 0..h {
                            let sy = y as isize + dy;
                            if sy < 0 || sy >= h as isize {
                                continue;
                            }
                            let row = &src[sy as usize * w..][..w];
                            let dst = &mut plane[y * w..][..w];
                            let (x0, x1) = (
                                ((-dx).max(0) as usize).min(w),
                                (w as isize - dx.max(0)).max(0) as usize,
                            );
                            for xx in x0..x1 {
                                dst[xx] += wv * row[(xx as isize + dx) as usize];
                            }
                        }
                    }
                }
            }
            if relu {
                plane.iter_mut().for_each(|v| *v = v.max(0.0));
            }
        }
        out
    }
}

/// The head in plain Rust (same numbers as [`HeadNet::forward`] within float rounding).
#[derive(Debug, Clone)]
struct PlainHead {
    convs: Vec<PlainConv>,
}

impl PlainHead {
    fn of(net: &HeadNet) -> Result<Self, PerceptionError> {
        let mut convs = vec![
            PlainConv::of(&net.reduce, 1)?,
            PlainConv::of(&net.spatial, 1)?,
        ];
        for c in &net.extra {
            convs.push(PlainConv::of(c, EXTRA_DILATION)?);
        }
        convs.push(PlainConv::of(&net.out, 1)?);
        Ok(PlainHead { convs })
    }

    fn forward(&self, x: &[f32], h: usize, w: usize) -> Vec<f32> {
        let last = self.convs.len() - 1;
        let mut a = x.to_vec();
        for (i, c) in self.convs.iter().enumerate() {
            a = c.apply(&a, h, w, i < last);
        }
        a
    }
}

/// Stacks feature maps (channels last) into one channels-first `[C][H][W]` input at the first
/// map's resolution (the others nearest-upsampled).
pub fn stack_maps(maps: &[FeatureMap]) -> (Vec<f32>, usize, usize) {
    let Some(first) = maps.first() else {
        return (Vec::new(), 0, 0);
    };
    let (h, w) = (first.h, first.w);
    let c: usize = maps.iter().map(|m| m.c).sum();
    let mut out = vec![0f32; c * h * w];
    let mut base = 0;
    for m in maps {
        for y in 0..h {
            let sy = (y * m.h / h).min(m.h.saturating_sub(1));
            for x in 0..w {
                let sx = (x * m.w / w).min(m.w.saturating_sub(1));
                let src = &m.data[(sy * m.w + sx) * m.c..][..m.c];
                for (ch, v) in src.iter().enumerate() {
                    out[(base + ch) * h * w + y * w + x] = *v;
                }
            }
        }
        base += m.c;
    }
    (out, h, w)
}

/// The backbone features of one image for [`CenterNetDetector::candidates_prepared`] (kept
/// by the evaluation so that heads can be compared without rerunning the backbone).
#[derive(Debug, Clone, PartialEq)]
pub struct Prepared {
    /// The image's size.
    pub width: u32,
    /// The image's height.
    pub height: u32,
    /// The input side the features were computed at.
    pub side: u32,
    /// Grid rows.
    pub h: usize,
    /// Grid columns.
    pub w: usize,
    /// Stacked features `[C][h][w]` of the image.
    pub plain: Vec<f32>,
    /// The same of the mirrored image, if computed.
    pub mirrored: Option<Vec<f32>>,
}

/// A detected box with its objectness.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScoredBox {
    /// The box, in pixels of the image.
    pub bbox: BBox,
    /// Objectness in `[0, 1]` (1 for detectors without a score).
    pub score: f32,
}

fn sigmoid(v: f32) -> f32 {
    1.0 / (1.0 + (-v).exp())
}

/// Averages the head's output `out` with `mirrored`, its output on the horizontally flipped
/// image (both `[5][h][w]`): the mirrored map is flipped back (cell `x` is cell `w - 1 - x`,
/// the x offset changes sign), objectness is averaged as a probability, the rest as is.
pub fn merge_flipped(out: &mut [f32], mirrored: &[f32], h: usize, w: usize) {
    let n = h * w;
    if out.len() < OUTPUTS * n || mirrored.len() < OUTPUTS * n {
        return;
    }
    for y in 0..h {
        for x in 0..w {
            let (i, j) = (y * w + x, y * w + (w - 1 - x));
            let p = 0.5 * (sigmoid(out[i]) + sigmoid(mirrored[j]));
            let p = p.clamp(1e-7, 1.0 - 1e-7);
            out[i] = (p / (1.0 - p)).ln();
            out[n + i] = 0.5 * (out[n + i] - mirrored[n + j]);
            for c in 2..OUTPUTS {
                out[c * n + i] = 0.5 * (out[c * n + i] + mirrored[c * n + j]);
            }
        }
    }
}

/// Decodes the head's `[5][h][w]` output into boxes in pixels of a `width x height` image
/// (every cell at or above `min_score`, highest score first, before suppression).
pub fn decode(
    out: &[f32],
    h: usize,
    w: usize,
    config: &HeadConfig,
    width: u32,
    height: u32,
) -> Vec<ScoredBox> {
    let n = h * w;
    if out.len() < OUTPUTS * n || n == 0 {
        return Vec::new();
    }
    let side = config.input_side() as f32;
    let stride = side / w as f32;
    let (sx, sy) = (width as f32 / side, height as f32 / side);
    let mut boxes = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let score = sigmoid(out[i]);
            if score.is_nan() || score < config.min_score {
                continue;
            }
            let cx = (x as f32 + 0.5 + out[n + i]) * stride;
            let cy = (y as f32 + 0.5 + out[2 * n + i]) * stride;
            let limit = 2.0 * side;
            let bw = (out[3 * n + i].clamp(-8.0, 8.0).exp() * stride).min(limit);
            let bh = (out[4 * n + i].clamp(-8.0, 8.0).exp() * stride).min(limit);
            let x0 = ((cx - bw / 2.0) * sx).clamp(0.0, width as f32);
            let x1 = ((cx + bw / 2.0) * sx).clamp(0.0, width as f32);
            let y0 = ((cy - bh / 2.0) * sy).clamp(0.0, height as f32);
            let y1 = ((cy + bh / 2.0) * sy).clamp(0.0, height as f32);
            let bbox = BBox {
                x: x0.round() as u32,
                y: y0.round() as u32,
                w: (x1.round() - x0.round()) as u32,
                h: (y1.round() - y0.round()) as u32,
            };
            if bbox.w > 0 && bbox.h > 0 {
                boxes.push(ScoredBox { bbox, score });
            }
        }
    }
    boxes.sort_by(|a, b| b.score.total_cmp(&a.score));
    boxes
}

/// Greedy non-maximum suppression: highest score first, a box is dropped when its IoU with a
/// kept one exceeds `iou`.
///
/// ```
/// use shelfbot::perception::centernet::{nms, ScoredBox};
/// use shelfbot::perception::BBox;
/// let b = |x, score| ScoredBox { bbox: BBox { x, y: 0, w: 20, h: 20 }, score };
/// let kept = nms(vec![b(0, 0.9), b(2, 0.8), b(40, 0.7)], 0.5);
/// assert_eq!(kept.len(), 2);
/// assert_eq!(kept[1].bbox.x, 40);
/// ```
pub fn nms(mut boxes: Vec<ScoredBox>, iou: f32) -> Vec<ScoredBox> {
    boxes.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept: Vec<ScoredBox> = Vec::new();
    for b in boxes {
        if kept.iter().all(|k| k.bbox.iou(&b.bbox) <= f64::from(iou)) {
            kept.push(b);
        }
    }
    kept
}

/// A box's vertical centre.
pub fn cy(b: &BBox) -> f64 {
    f64::from(b.y) + f64::from(b.h) / 2.0
}

/// Groups boxes into shelf rows by their centres' heights: sorted by centre y, a box starts a
/// new row when its centre lies more than half the median box height below the current row's
/// mean centre. Rows top first, each left to right; empty rows are never returned.
///
/// ```
/// use shelfbot::perception::centernet::rows_from_boxes;
/// use shelfbot::perception::BBox;
/// let b = |x, y| BBox { x, y, w: 30, h: 40 };
/// let rows = rows_from_boxes(vec![b(80, 105), b(0, 10), b(40, 14), b(0, 100)]);
/// assert_eq!(rows.len(), 2);
/// assert_eq!(rows[0].iter().map(|b| b.x).collect::<Vec<_>>(), vec![0, 40]);
/// assert_eq!(rows[1].iter().map(|b| b.x).collect::<Vec<_>>(), vec![0, 80]);
/// ```
pub fn rows_from_boxes(mut boxes: Vec<BBox>) -> Vec<Vec<BBox>> {
    if boxes.is_empty() {
        return Vec::new();
    }
    let mut heights: Vec<u32> = boxes.iter().map(|b| b.h).collect();
    heights.sort_unstable();
    let gap = f64::from(heights[heights.len() / 2]) / 2.0;
    boxes.sort_by(|a, b| cy(a).total_cmp(&cy(b)));
    let mut rows: Vec<Vec<BBox>> = Vec::new();
    let mut mean = f64::NEG_INFINITY;
    for b in boxes {
        match rows.last_mut() {
            Some(row) if cy(&b) - mean <= gap => {
                row.push(b);
                mean = row.iter().map(cy).sum::<f64>() / row.len() as f64;
            }
            _ => {
                mean = cy(&b);
                rows.push(vec![b]);
            }
        }
    }
    for row in &mut rows {
        row.sort_by_key(|b| b.x);
    }
    rows
}

/// The loaded product detector: Lite0 backbone + trained head.
///
/// ```
/// use shelfbot::perception::centernet::CenterNetDetector;
/// let det = CenterNetDetector::load(&CenterNetDetector::default_path())?;
/// // a real shelf photo of the test fixture: two cartons in front, in one row
/// let img = image::open("tests/fixtures/real-shelf/images/grocery/tropicana-shelf.jpg")
///     .unwrap()
///     .to_rgb8();
/// let rows = det.detect(&img)?;
/// assert_eq!(rows.len(), 1);
/// assert_eq!(rows[0].len(), 2);
/// assert!(det.detect(&image::RgbImage::new(0, 0)).is_err());
/// # Ok::<(), shelfbot::perception::PerceptionError>(())
/// ```
#[derive(Debug, Clone)]
pub struct CenterNetDetector {
    path: PathBuf,
    backbone: Lite0Direct,
    head: PlainHead,
    config: HeadConfig,
}

impl CenterNetDetector {
    /// The committed head (`models/product-detector.safetensors` of this crate).
    pub fn default_path() -> PathBuf {
        PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models")).join(HEAD_FILE)
    }

    /// Loads the head at `path` (and `<path>.json`) and the backbone its config names.
    pub fn load(path: &Path) -> Result<Self, PerceptionError> {
        let device = Device::flex();
        let (net, config) = HeadNet::load(path, &device)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let backbone = Lite0Direct::load(&dir.join(&config.backbone))?;
        Self::from_parts(path, backbone, &net, config)
    }

    /// A detector from an already loaded backbone and head (training uses this to measure).
    pub fn from_parts(
        path: &Path,
        backbone: Lite0Direct,
        net: &HeadNet,
        config: HeadConfig,
    ) -> Result<Self, PerceptionError> {
        config.check()?;
        Ok(CenterNetDetector {
            path: path.to_path_buf(),
            backbone,
            head: PlainHead::of(net)?,
            config,
        })
    }

    /// The head file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Architecture and decoding parameters.
    pub fn config(&self) -> &HeadConfig {
        &self.config
    }

    /// Sets the detection threshold (clamped to `[min_score, 1)`).
    pub fn set_threshold(&mut self, t: f32) {
        self.config.threshold = t.clamp(self.config.min_score, 0.999);
    }

    /// Sets the non-maximum suppression IoU (clamped to `(0, 1]`).
    pub fn set_nms_iou(&mut self, iou: f32) {
        self.config.nms_iou = iou.clamp(0.01, 1.0);
    }

    /// Switches the test-time flip ([`HeadConfig::flip`]) on or off.
    pub fn set_flip(&mut self, on: bool) {
        self.config.flip = on;
    }

    /// Sets the inference input side ([`HeadConfig::infer_size`]); errors unless it is a
    /// multiple of 32 from 32 to 2048.
    pub fn set_infer_size(&mut self, side: Option<u32>) -> Result<(), PerceptionError> {
        let mut c = self.config.clone();
        c.infer_size = side;
        c.check()?;
        self.config = c;
        Ok(())
    }

    /// The backbone's stacked feature maps of an image already at the input size.
    pub fn features(&self, input: &RgbImage) -> Result<(Vec<f32>, usize, usize), PerceptionError> {
        let maps = self.backbone.feature_maps(input, &self.config.taps)?;
        Ok(stack_maps(&maps))
    }

    /// The head's raw output on stacked features.
    pub fn head_output(&self, features: &[f32], h: usize, w: usize) -> Vec<f32> {
        self.head.forward(features, h, w)
    }

    /// The backbone's part of [`CenterNetDetector::candidates`]: the stacked feature maps of
    /// the image resized to the input side, and of its mirror image when `mirror` (or the
    /// config's flip) asks for it. Errors: an empty image or one over [`MAX_SIDE`].
    pub fn prepare(&self, image: &RgbImage, mirror: bool) -> Result<Prepared, PerceptionError> {
        check_nonempty(image)?;
        if image.width() > MAX_SIDE || image.height() > MAX_SIDE {
            return Err(PerceptionError::Detector(format!(
                "image {}x{} is larger than {MAX_SIDE} px on a side",
                image.width(),
                image.height()
            )));
        }
        let s = self.config.input_side();
        let input = if image.dimensions() == (s, s) {
            image.clone()
        } else {
            image::imageops::resize(image, s, s, FilterType::Triangle)
        };
        let (plain, h, w) = self.features(&input)?;
        let mirrored = if mirror || self.config.flip {
            let (f, mh, mw) = self.features(&image::imageops::flip_horizontal(&input))?;
            ((mh, mw) == (h, w)).then_some(f)
        } else {
            None
        };
        Ok(Prepared {
            width: image.width(),
            height: image.height(),
            side: s,
            h,
            w,
            plain,
            mirrored,
        })
    }

    /// The head's part of [`CenterNetDetector::candidates`] on prepared features (the
    /// mirrored ones are used when the config's flip is on). Errors: features prepared at
    /// another input side.
    pub fn candidates_prepared(&self, p: &Prepared) -> Result<Vec<ScoredBox>, PerceptionError> {
        if p.side != self.config.input_side() {
            return Err(PerceptionError::Detector(format!(
                "features prepared at {} px, the detector runs at {} px",
                p.side,
                self.config.input_side()
            )));
        }
        let mut out = self.head_output(&p.plain, p.h, p.w);
        if let (true, Some(m)) = (self.config.flip, &p.mirrored) {
            let m = self.head_output(m, p.h, p.w);
            merge_flipped(&mut out, &m, p.h, p.w);
        }
        let boxes = decode(&out, p.h, p.w, &self.config, p.width, p.height);
        Ok(nms(boxes, self.config.nms_iou))
    }

    /// Every candidate box at or above `min_score` after suppression, highest score first,
    /// in pixels of `image`. Errors: an empty image or one over [`MAX_SIDE`].
    pub fn candidates(&self, image: &RgbImage) -> Result<Vec<ScoredBox>, PerceptionError> {
        self.candidates_prepared(&self.prepare(image, false)?)
    }

    /// The boxes at or above the detection threshold.
    pub fn boxes(&self, image: &RgbImage) -> Result<Vec<ScoredBox>, PerceptionError> {
        let t = self.config.threshold;
        Ok(self
            .candidates(image)?
            .into_iter()
            .filter(|b| b.score >= t)
            .collect())
    }

    /// Products in shelf rows ([`rows_from_boxes`]).
    pub fn detect(&self, image: &RgbImage) -> Result<Vec<Vec<BBox>>, PerceptionError> {
        Ok(rows_from_boxes(
            self.boxes(image)?.into_iter().map(|b| b.bbox).collect(),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_head_matches_burn() {
        let device = Device::flex();
        for layers in [1, 3] {
            let config = HeadConfig {
                channels: vec![3, 2],
                mid: 4,
                layers,
                ..HeadConfig::default()
            };
            let net = HeadNet::new(&config, &device);
            let (h, w) = (5, 6);
            let x: Vec<f32> = (0..5 * h * w)
                .map(|i| ((i * 37 % 11) as f32 - 5.0) / 4.0)
                .collect();
            let t = Tensor::<4>::from_data(
                burn::tensor::TensorData::new(x.clone(), [1, 5, h, w]),
                &device,
            );
            let want: Vec<f32> = net.forward(t).into_data().try_to_vec().unwrap();
            let got = PlainHead::of(&net).unwrap().forward(&x, h, w);
            assert_eq!(want.len(), got.len());
            for (a, b) in want.iter().zip(&got) {
                assert!((a - b).abs() < 1e-4, "{a} vs {b}");
            }
            // the objectness prior
            assert!((sigmoid(got[0]) - 0.1).abs() < 0.3);
        }
    }

    #[test]
    fn the_grid_follows_the_first_tap() {
        let mut c = HeadConfig::default();
        assert_eq!(c.grid(), 14);
        c.taps = vec![4, 10, 15];
        assert_eq!(c.grid(), 28);
        // a config written before `layers` existed reads as one layer
        let old = r#"{"size":224,"taps":[10,15],"channels":[112,320],"mid":64,"threshold":0.45,
            "min_score":0.05,"nms_iou":0.45,"backbone":"b"}"#;
        let c: HeadConfig = serde_json::from_str(old).unwrap();
        assert_eq!(c.layers, 1);
        // ... with no test-time flip and the training side at inference
        assert!(!c.flip);
        assert_eq!((c.infer_size, c.input_side()), (None, 224));
        let mut c = HeadConfig {
            infer_size: Some(320),
            ..HeadConfig::default()
        };
        assert!(c.check().is_ok());
        assert_eq!(c.input_side(), 320);
        c.infer_size = Some(300);
        assert!(c.check().is_err());
    }

    #[test]
    fn the_mirrored_output_is_flipped_back_and_averaged() {
        let (h, w) = (2, 4);
        let n = h * w;
        let mut out = vec![0f32; OUTPUTS * n];
        let mut mirrored = vec![0f32; OUTPUTS * n];
        // a peak at cell (1, 0) right of its cell centre; in the mirror image it is at
        // cell (2, 0), left of the centre, and a bit less sure
        out[1] = 2.0;
        out[n + 1] = 0.3;
        out[3 * n + 1] = 1.0;
        mirrored[2] = 1.0;
        mirrored[n + 2] = -0.1;
        mirrored[3 * n + 2] = 0.5;
        merge_flipped(&mut out, &mirrored, h, w);
        let p = 0.5 * (sigmoid(2.0) + sigmoid(1.0));
        assert!((sigmoid(out[1]) - p).abs() < 1e-5, "{}", sigmoid(out[1]));
        assert!((out[n + 1] - 0.2).abs() < 1e-6);
        assert!((out[3 * n + 1] - 0.75).abs() < 1e-6);
        // cell (2, 0) now averages its own nothing with the mirror's cell (1, 0) nothing
        assert!((sigmoid(out[2]) - 0.5).abs() < 1e-5);
    }

    #[test]
    fn decode_places_a_box_at_its_cell() {
        let config = HeadConfig::default();
        let (h, w) = (14, 14);
        let n = h * w;
        let mut out = vec![-10f32; OUTPUTS * n];
        let i = 3 * w + 5;
        out[i] = 4.0;
        out[n + i] = 0.0;
        out[2 * n + i] = 0.0;
        out[3 * n + i] = 2f32.ln(); // 2 cells = 32 px
        out[4 * n + i] = 3f32.ln(); // 48 px
        let b = decode(&out, h, w, &config, 448, 224);
        assert_eq!(b.len(), 1);
        // centre (5.5 * 16, 3.5 * 16) = (88, 56) in the 224 input; x doubled for a 448-wide image
        assert_eq!(
            b[0].bbox,
            BBox {
                x: 144,
                y: 32,
                w: 64,
                h: 48
            }
        );
    }

    #[test]
    fn stacking_upsamples_the_coarse_map() {
        let fine = FeatureMap {
            h: 2,
            w: 2,
            c: 1,
            data: vec![1.0, 2.0, 3.0, 4.0],
        };
        let coarse = FeatureMap {
            h: 1,
            w: 1,
            c: 2,
            data: vec![7.0, 8.0],
        };
        let (s, h, w) = stack_maps(&[fine, coarse]);
        assert_eq!((h, w), (2, 2));
        assert_eq!(
            s,
            vec![1.0, 2.0, 3.0, 4.0, 7.0, 7.0, 7.0, 7.0, 8.0, 8.0, 8.0, 8.0]
        );
    }

    #[test]
    fn rows_split_at_board_heights() {
        let b = |x, y| BBox { x, y, w: 20, h: 50 };
        let rows = rows_from_boxes(vec![b(0, 0), b(30, 5), b(60, 2), b(0, 100), b(40, 96)]);
        assert_eq!(rows.iter().map(Vec::len).collect::<Vec<_>>(), vec![3, 2]);
        assert!(rows_from_boxes(Vec::new()).is_empty());
    }
}
