//! Training the product detector's head ([`super::centernet`]) on a Pascal VOC folder.
//!
//! 1. The images are split **by class**: the classes of `val_classes` are never trained on;
//!    of the other classes' images a seeded 10 % is kept aside to pick the detection
//!    threshold ("tune").
//! 2. Every training image gives `variants` samples: itself and `variants - 1` augmented
//!    copies (random scale 0.7-1.3 with crop or padding, horizontal flip, brightness,
//!    contrast and saturation jitter), each run once through the frozen Lite0 backbone; the
//!    feature maps are kept in memory (and in `cache`, when given, for a rerun). With
//!    `mosaic` > 0 each image also gives that many mosaics ([`mosaic`]): it and three other
//!    training images, each augmented, shrunk to half size and tiled 2 x 2, so that the
//!    head sees crowded views of small products (where it missed most, see
//!    `docs/perception.md`).
//! 3. The head trains with Adam (cosine learning-rate decay) on a CenterNet loss: focal loss
//!    on the objectness map against Gaussian peaks at the box centres (positives: the
//!    cells whose target reaches `positive`, by default only the centre cell), L1 on the
//!    centre offset and log size at every cell near a centre.
//! 4. The threshold with the best F1 at IoU 0.5 on the tune images is stored in the config.
//!
//! May depend on: (inside perception) centernet, detector, detector_eval, efficientnet,
//! encoder, error, shelf, train, voc; external crates burn, image, rand, rand_pcg, rayon, serde, tracing.

use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use image::imageops::FilterType;
use image::{Rgb, RgbImage};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rayon::prelude::*;
use serde::Serialize;

use super::centernet::{stack_maps, CenterNetDetector, HeadConfig, HeadNet};
use super::detector_eval::{evaluate, EvalImage};
use super::efficientnet::{FeatureMap, Lite0Direct};
use super::encoder::load_rgb;
use super::error::PerceptionError;
use super::shelf::BBox;
use super::train::{write_loss_png, LossPoint};
use super::voc::{load_voc_dir, VocImage};

/// Training options.
#[derive(Debug, Clone)]
pub struct DetectorTrainOptions {
    /// Classes never trained on.
    pub val_classes: Vec<String>,
    /// Samples per training image (1 = no augmentation).
    pub variants: usize,
    /// Epochs over the samples.
    pub epochs: usize,
    /// Samples per step.
    pub batch: usize,
    /// Peak Adam learning rate.
    pub lr: f64,
    /// Seed for the split, the augmentation, initialisation and shuffling.
    pub seed: u64,
    /// Use at most this many training images (for tests and quick runs).
    pub limit: Option<usize>,
    /// Feature cache file (read when it matches, else written).
    pub cache: Option<PathBuf>,
    /// Lite0 blocks whose outputs feed the head (ascending; the first sets the grid).
    pub taps: Vec<usize>,
    /// Hidden channels of the head.
    pub mid: usize,
    /// 3x3 convolutions of the head.
    pub layers: usize,
    /// The Gaussian peak's standard deviation as a fraction of the box side (at least half
    /// a cell).
    pub sigma: f32,
    /// Cells whose Gaussian target reaches this count as positives of the focal loss (1:
    /// only the centre cell, CenterNet; lower: a centre region, FCOS-like).
    pub positive: f32,
    /// Dropout on the stacked backbone features while training (0: none): each value is
    /// zeroed with this probability and the rest scaled up, so that the head cannot lean on
    /// a few channels of the training classes.
    pub dropout: f64,
    /// Mosaic samples per training image on top of `variants` ([`mosaic`]; 0: none).
    pub mosaic: usize,
}

impl Default for DetectorTrainOptions {
    fn default() -> Self {
        DetectorTrainOptions {
            val_classes: ["jam", "milk", "pasta"].map(String::from).to_vec(),
            variants: 2,
            epochs: 12,
            batch: 32,
            lr: 2e-3,
            seed: 7,
            limit: None,
            cache: None,
            taps: vec![10, 15],
            mid: 64,
            layers: 1,
            sigma: 0.15,
            positive: 1.0,
            dropout: 0.0,
            mosaic: 0,
        }
    }
}

/// What training did.
#[derive(Debug, Clone, Serialize)]
pub struct DetectorTrainSummary {
    /// Head weights.
    pub weights: PathBuf,
    /// Training images (before augmentation), tune images, validation images.
    pub images: [usize; 3],
    /// Samples (training images times variants and mosaics).
    pub samples: usize,
    /// Optimiser steps.
    pub steps: usize,
    /// Seconds spent on backbone features and on the head.
    pub seconds: [f64; 2],
    /// Mean loss of the first and last 20 steps.
    pub loss_first_last: [f32; 2],
    /// The chosen threshold and its tune-set F1.
    pub threshold: f32,
    /// F1 at the chosen threshold on the tune images.
    pub tune_f1: f64,
}

/// One training sample: the backbone's maps of an (augmented) image and its boxes.
#[derive(Debug, Clone)]
struct Sample {
    maps: Vec<FeatureMap>,
    boxes: Vec<BBox>,
}

/// Scales a box by `(sx, sy)` then shifts it by `(dx, dy)`, clipped to `size`; `None` when
/// less than 40 % of it stays inside.
fn transform_box(b: &BBox, s: f32, dx: f32, dy: f32, size: f32) -> Option<BBox> {
    let (x0, y0) = (b.x as f32 * s + dx, b.y as f32 * s + dy);
    let (x1, y1) = (x0 + b.w as f32 * s, y0 + b.h as f32 * s);
    let (cx0, cy0, cx1, cy1) = (x0.max(0.0), y0.max(0.0), x1.min(size), y1.min(size));
    if cx1 <= cx0 || cy1 <= cy0 {
        return None;
    }
    let kept = (cx1 - cx0) * (cy1 - cy0) / ((x1 - x0) * (y1 - y0)).max(1e-6);
    (kept >= 0.4 && cx1 - cx0 >= 4.0 && cy1 - cy0 >= 4.0).then(|| BBox {
        x: cx0.round() as u32,
        y: cy0.round() as u32,
        w: (cx1.round() - cx0.round()).max(1.0) as u32,
        h: (cy1.round() - cy0.round()).max(1.0) as u32,
    })
}

/// A random augmentation of an image already at `size` x `size`: scale with crop or pad,
/// flip, colour jitter. Boxes follow; boxes mostly cut away are dropped.
pub fn augment(img: &RgbImage, boxes: &[BBox], rng: &mut Pcg64) -> (RgbImage, Vec<BBox>) {
    let size = img.width();
    let sf = size as f32;
    let s: f32 = rng.random_range(0.7..1.3);
    let side = ((sf * s).round() as u32).max(8);
    let scaled = image::imageops::resize(img, side, side, FilterType::Triangle);
    let mut mean = [0u64; 3];
    for p in img.pixels() {
        for c in 0..3 {
            mean[c] += u64::from(p[c]);
        }
    }
    let n = u64::from(size * size).max(1);
    let fill = Rgb([
        (mean[0] / n) as u8,
        (mean[1] / n) as u8,
        (mean[2] / n) as u8,
    ]);
    let mut out = RgbImage::from_pixel(size, size, fill);
    // offset of the scaled image in the output (negative = cropped)
    let span = (side as i64 - size as i64).abs();
    let off = if span == 0 {
        0
    } else {
        rng.random_range(0..=span)
    };
    let (ox, oy) = if side >= size {
        (
            -off,
            -(if span == 0 {
                0
            } else {
                rng.random_range(0..=span)
            }),
        )
    } else {
        (
            off,
            if span == 0 {
                0
            } else {
                rng.random_range(0..=span)
            },
        )
    };
    image::imageops::replace(&mut out, &scaled, ox, oy);
    let mut out_boxes: Vec<BBox> = boxes
        .iter()
        .filter_map(|b| transform_box(b, side as f32 / sf, ox as f32, oy as f32, sf))
        .collect();
    if rng.random_bool(0.5) {
        image::imageops::flip_horizontal_in_place(&mut out);
        for b in &mut out_boxes {
            b.x = size - b.x - b.w;
        }
    }
    let bright: f32 = rng.random_range(0.75..1.25);
    let contrast: f32 = rng.random_range(0.75..1.25);
    let sat: f32 = rng.random_range(0.7..1.3);
    for p in out.pixels_mut() {
        let [r, g, b] = p.0.map(f32::from);
        let grey = 0.299 * r + 0.587 * g + 0.114 * b;
        p.0 = [r, g, b].map(|v| {
            let v = grey + (v - grey) * sat;
            let v = (v - 128.0) * contrast + 128.0;
            (v * bright).clamp(0.0, 255.0) as u8
        });
    }
    (out, out_boxes)
}

/// The image at `size` x `size` and its boxes scaled with it.
fn at_size(img: RgbImage, boxes: &[BBox], size: u32) -> (RgbImage, Vec<BBox>) {
    if img.dimensions() == (size, size) {
        return (img, boxes.to_vec());
    }
    let (sx, sy) = (
        size as f32 / img.width() as f32,
        size as f32 / img.height() as f32,
    );
    let out = image::imageops::resize(&img, size, size, FilterType::Triangle);
    let boxes = boxes
        .iter()
        .map(|b| BBox {
            x: (b.x as f32 * sx) as u32,
            y: (b.y as f32 * sy) as u32,
            w: ((b.w as f32 * sx) as u32).max(1),
            h: ((b.h as f32 * sy) as u32).max(1),
        })
        .collect();
    (out, boxes)
}

/// Tiles four images of one side `size` into a 2 x 2 mosaic of the same side: each is
/// shrunk to half (top left, top right, bottom left, bottom right in that order) and its
/// boxes follow; boxes left under 4 px on a side are dropped. A crowded view of small
/// products, as in YOLO's mosaic augmentation.
///
/// ```
/// use image::RgbImage;
/// use shelfbot::perception::centernet_train::mosaic;
/// use shelfbot::perception::BBox;
/// let tile = |v| (RgbImage::from_pixel(224, 224, image::Rgb([v; 3])), vec![BBox { x: 20, y: 40, w: 100, h: 120 }]);
/// let (img, boxes) = mosaic([tile(10), tile(60), tile(110), tile(160)]);
/// assert_eq!(img.dimensions(), (224, 224));
/// assert_eq!(boxes.len(), 4);
/// assert_eq!(boxes[3], BBox { x: 122, y: 132, w: 50, h: 60 });
/// assert_eq!(img.get_pixel(200, 200).0, [160; 3]);
/// ```
pub fn mosaic(tiles: [(RgbImage, Vec<BBox>); 4]) -> (RgbImage, Vec<BBox>) {
    let size = tiles[0].0.width().max(2);
    let half = size / 2;
    let mut out = RgbImage::new(size, size);
    let mut boxes = Vec::new();
    for (k, (img, bs)) in tiles.iter().enumerate() {
        let (ox, oy) = ((k as u32 % 2) * half, (k as u32 / 2) * half);
        let small = image::imageops::resize(img, half, half, FilterType::Triangle);
        image::imageops::replace(&mut out, &small, i64::from(ox), i64::from(oy));
        let s = half as f32 / img.width().max(1) as f32;
        boxes.extend(bs.iter().filter_map(|b| {
            transform_box(b, s, 0.0, 0.0, half as f32).map(|t| BBox {
                x: t.x + ox,
                y: t.y + oy,
                ..t
            })
        }));
    }
    (out, boxes)
}

/// The training targets of one sample on a `g x g` grid: objectness `[g*g]`, regression
/// `[4][g*g]` (offset x, y from the cell centre, log width, log height, in cells) and the
/// regression weight `[g*g]`; the Gaussian's deviation is `sigma` times the box side (at
/// least half a cell).
pub fn targets(
    boxes: &[BBox],
    g: usize,
    stride: f32,
    sigma: f32,
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let n = g * g;
    let mut heat = vec![0f32; n];
    let mut reg = vec![0f32; 4 * n];
    let mut weight = vec![0f32; n];
    let mut owner = vec![0f32; n];
    for b in boxes {
        let (cx, cy) = (
            b.cx() as f32 / stride,
            super::centernet::cy(b) as f32 / stride,
        );
        let (bw, bh) = (b.w as f32 / stride, b.h as f32 / stride);
        let (ix, iy) = ((cx as usize).min(g - 1), (cy as usize).min(g - 1));
        let (sx, sy) = ((bw * sigma).max(0.5), (bh * sigma).max(0.5));
        for y in 0..g {
            for x in 0..g {
                let (dx, dy) = (x as f32 - ix as f32, y as f32 - iy as f32);
                let v = (-(dx * dx / (2.0 * sx * sx) + dy * dy / (2.0 * sy * sy))).exp();
                let i = y * g + x;
                heat[i] = heat[i].max(v);
                if v >= 0.3 && v > owner[i] {
                    owner[i] = v;
                    weight[i] = 1.0;
                    reg[i] = cx - (x as f32 + 0.5);
                    reg[n + i] = cy - (y as f32 + 0.5);
                    reg[2 * n + i] = bw.max(0.05).ln();
                    reg[3 * n + i] = bh.max(0.05).ln();
                }
            }
        }
    }
    (heat, reg, weight)
}

/// The CenterNet loss of a batch: focal loss on objectness (cells whose target reaches
/// `positive` are positives) plus L1 regression near centres.
fn loss(
    out: Tensor<4>,
    heat: Tensor<4>,
    reg: Tensor<4>,
    weight: Tensor<4>,
    positive: f32,
) -> Tensor<1> {
    let [b, _, g, _] = out.dims();
    let logit = out.clone().narrow(1, 0, 1);
    let pred = out.narrow(1, 1, 4);
    let log_p = burn::tensor::activation::log_sigmoid(logit.clone());
    let log_q = burn::tensor::activation::log_sigmoid(logit.neg());
    let p = log_p.clone().exp();
    let pos = heat
        .clone()
        .greater_equal_elem(positive.clamp(0.05, 0.999))
        .float();
    let npos = pos.clone().sum().clamp_min(1.0);
    let neg = pos.clone().neg().add_scalar(1.0);
    let lpos = log_p.neg() * p.clone().neg().add_scalar(1.0).powi_scalar(2) * pos;
    let lneg = log_q.neg() * p.powi_scalar(2) * heat.neg().add_scalar(1.0).powi_scalar(4) * neg;
    let focal = (lpos.sum() + lneg.sum()) / npos;
    let w = weight.clone().expand([b, 4, g, g]);
    let l1 = ((pred - reg).abs() * w).sum() / weight.sum().clamp_min(1.0);
    focal + l1
}

fn batch_tensors(
    samples: &[&Sample],
    config: &HeadConfig,
    sigma: f32,
    device: &Device,
) -> [Tensor<4>; 4] {
    let g = config.grid();
    let stride = config.size as f32 / g as f32;
    let b = samples.len();
    let c = config.in_channels();
    let mut x = Vec::with_capacity(b * c * g * g);
    let (mut heat, mut reg, mut weight) = (Vec::new(), Vec::new(), Vec::new());
    for s in samples {
        x.extend(stack_maps(&s.maps).0);
        let (h, r, w) = targets(&s.boxes, g, stride, sigma);
        heat.extend(h);
        reg.extend(r);
        weight.extend(w);
    }
    let t =
        |v: Vec<f32>, ch: usize| Tensor::<4>::from_data(TensorData::new(v, [b, ch, g, g]), device);
    [t(x, c), t(heat, 1), t(reg, 4), t(weight, 1)]
}

const CACHE_MAGIC: &[u8; 8] = b"SBDETF1\n";

fn write_cache(path: &Path, key: &str, samples: &[Sample]) -> Result<(), PerceptionError> {
    let io = |e| PerceptionError::io(path, e);
    let mut f = BufWriter::new(std::fs::File::create(path).map_err(io)?);
    let mut put = |bytes: &[u8]| f.write_all(bytes).map_err(io);
    put(CACHE_MAGIC)?;
    put(&(key.len() as u64).to_le_bytes())?;
    put(key.as_bytes())?;
    put(&(samples.len() as u64).to_le_bytes())?;
    for s in samples {
        put(&(s.boxes.len() as u32).to_le_bytes())?;
        for b in &s.boxes {
            for v in [b.x, b.y, b.w, b.h] {
                put(&v.to_le_bytes())?;
            }
        }
        put(&(s.maps.len() as u32).to_le_bytes())?;
        for m in &s.maps {
            for v in [m.h, m.w, m.c] {
                put(&(v as u32).to_le_bytes())?;
            }
            let bytes: Vec<u8> = m.data.iter().flat_map(|v| v.to_le_bytes()).collect();
            put(&bytes)?;
        }
    }
    f.flush().map_err(io)
}

fn read_cache(path: &Path, key: &str) -> Result<Option<Vec<Sample>>, PerceptionError> {
    let Ok(file) = std::fs::File::open(path) else {
        return Ok(None);
    };
    let io = |e| PerceptionError::io(path, e);
    let mut f = BufReader::new(file);
    let u32_ = |f: &mut BufReader<std::fs::File>| -> Result<u32, PerceptionError> {
        let mut b = [0u8; 4];
        f.read_exact(&mut b).map_err(io)?;
        Ok(u32::from_le_bytes(b))
    };
    let mut head = [0u8; 16];
    if f.read_exact(&mut head).is_err() || &head[..8] != CACHE_MAGIC {
        return Ok(None);
    }
    let klen = u64::from_le_bytes(head[8..16].try_into().unwrap_or_default()) as usize;
    if klen > 1 << 20 {
        return Ok(None);
    }
    let mut k = vec![0u8; klen];
    f.read_exact(&mut k).map_err(io)?;
    if k != key.as_bytes() {
        return Ok(None);
    }
    let mut nb = [0u8; 8];
    f.read_exact(&mut nb).map_err(io)?;
    let n = u64::from_le_bytes(nb) as usize;
    let mut samples = Vec::with_capacity(n.min(1 << 20));
    for _ in 0..n {
        let nboxes = u32_(&mut f)? as usize;
        let mut boxes = Vec::with_capacity(nboxes.min(1024));
        for _ in 0..nboxes {
            let v = [u32_(&mut f)?, u32_(&mut f)?, u32_(&mut f)?, u32_(&mut f)?];
            boxes.push(BBox {
                x: v[0],
                y: v[1],
                w: v[2],
                h: v[3],
            });
        }
        let nmaps = u32_(&mut f)? as usize;
        let mut maps = Vec::with_capacity(nmaps.min(16));
        for _ in 0..nmaps {
            let (h, w, c) = (
                u32_(&mut f)? as usize,
                u32_(&mut f)? as usize,
                u32_(&mut f)? as usize,
            );
            let mut bytes = vec![0u8; h * w * c * 4];
            f.read_exact(&mut bytes).map_err(io)?;
            let data = bytes
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            maps.push(FeatureMap { h, w, c, data });
        }
        samples.push(Sample { maps, boxes });
    }
    Ok(Some(samples))
}

/// Backbone features of every training image and its augmented variants (over rayon's
/// threads, each image with its own seeded generator so the result does not depend on the
/// thread count).
fn extract(
    backbone: &Lite0Direct,
    images: &[&VocImage],
    config: &HeadConfig,
    opts: &DetectorTrainOptions,
) -> Result<Vec<Sample>, PerceptionError> {
    let done = std::sync::atomic::AtomicUsize::new(0);
    let per_image: Vec<Vec<Sample>> = images
        .par_iter()
        .enumerate()
        .map(|(k, im)| {
            let (img, boxes) = sized(im, config.size)?;
            let mut rng = Pcg64::seed_from_u64(opts.seed ^ (k as u64).wrapping_mul(0x9E37_79B9));
            let mut out = Vec::with_capacity(opts.variants.max(1) + opts.mosaic);
            for v in 0..opts.variants.max(1) {
                let (a, b) = if v == 0 {
                    (img.clone(), boxes.clone())
                } else {
                    augment(&img, &boxes, &mut rng)
                };
                out.push(Sample {
                    maps: backbone.feature_maps(&a, &config.taps)?,
                    boxes: b,
                });
            }
            for _ in 0..opts.mosaic {
                let (a, b) = mosaic_of(images, k, (&img, &boxes), config.size, &mut rng)?;
                out.push(Sample {
                    maps: backbone.feature_maps(&a, &config.taps)?,
                    boxes: b,
                });
            }
            let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if d.is_multiple_of(100) {
                tracing::info!(images = d, of = images.len(), "backbone features");
            }
            Ok(out)
        })
        .collect::<Result<_, PerceptionError>>()?;
    Ok(per_image.into_iter().flatten().collect())
}

/// A mosaic of image `k` (already at `size`) and three other training images drawn by
/// `rng` (with replacement, never `k`), each augmented first, image `k` in a random quadrant;
/// with fewer than two images, four copies of image `k`.
fn mosaic_of(
    images: &[&VocImage],
    k: usize,
    own: (&RgbImage, &[BBox]),
    size: u32,
    rng: &mut Pcg64,
) -> Result<(RgbImage, Vec<BBox>), PerceptionError> {
    let slot = rng.random_range(0..4);
    let mut tiles: [(RgbImage, Vec<BBox>); 4] = Default::default();
    for (t, tile) in tiles.iter_mut().enumerate() {
        *tile = if t == slot || images.len() < 2 {
            augment(own.0, own.1, rng)
        } else {
            // another image than `k`
            let r = rng.random_range(0..images.len() - 1);
            let (img, boxes) = sized(images[if r >= k { r + 1 } else { r }], size)?;
            augment(&img, &boxes, rng)
        };
    }
    Ok(mosaic(tiles))
}

/// A training image and its boxes, decoded and brought to `size` ([`at_size`]).
fn sized(im: &VocImage, size: u32) -> Result<(RgbImage, Vec<BBox>), PerceptionError> {
    let boxes: Vec<BBox> = im.voc.objects.iter().map(|o| o.bbox).collect();
    Ok(at_size(load_rgb(&im.image)?, &boxes, size))
}

/// Output channels of EfficientNet-Lite0 block `b`.
pub fn lite0_channels(block: usize) -> usize {
    match block {
        0 => 16,
        1..=2 => 24,
        3..=4 => 40,
        5..=7 => 80,
        8..=10 => 112,
        11..=14 => 192,
        _ => 320,
    }
}

/// The split: (train, tune, validation) images.
pub fn split_by_class<'a>(
    all: &'a [VocImage],
    opts: &DetectorTrainOptions,
) -> (Vec<&'a VocImage>, Vec<&'a VocImage>, Vec<&'a VocImage>) {
    let (val, mut rest): (Vec<&VocImage>, Vec<&VocImage>) = all
        .iter()
        .partition(|i| opts.val_classes.contains(&i.class));
    let mut rng = Pcg64::seed_from_u64(opts.seed);
    rest.shuffle(&mut rng);
    let tune_n = rest.len() / 10;
    let tune = rest.split_off(rest.len() - tune_n);
    if let Some(l) = opts.limit {
        rest.truncate(l);
    }
    (rest, tune, val)
}

/// Trains the head on `samples`; returns it with one loss per step.
fn train_head(
    samples: &[Sample],
    config: &HeadConfig,
    opts: &DetectorTrainOptions,
) -> Result<(HeadNet, Vec<LossPoint>), PerceptionError> {
    let device = Device::flex().autodiff();
    device.seed(opts.seed);
    let mut net = HeadNet::new(config, &device);
    let mut optim = AdamConfig::new().init();
    let mut rng = Pcg64::seed_from_u64(opts.seed.wrapping_add(1));
    let batch = opts.batch.clamp(1, samples.len().max(1));
    let total = samples.len().div_ceil(batch) * opts.epochs.max(1);
    let mut order: Vec<usize> = (0..samples.len()).collect();
    let mut losses = Vec::with_capacity(total);
    let mut step = 0;
    for epoch in 0..opts.epochs.max(1) {
        order.shuffle(&mut rng);
        for chunk in order.chunks(batch) {
            let refs: Vec<&Sample> = chunk.iter().map(|&i| &samples[i]).collect();
            let [x, heat, reg, weight] = batch_tensors(&refs, config, opts.sigma, &device);
            let x = if opts.dropout > 0.0 {
                let keep = (1.0 - opts.dropout).clamp(0.05, 1.0);
                let mask = x.random_like(burn::tensor::Distribution::Bernoulli(keep));
                x * mask / keep
            } else {
                x
            };
            let l = loss(net.forward(x), heat, reg, weight, opts.positive);
            let value: f32 = l
                .clone()
                .into_data()
                .try_to_vec::<f32>()
                .ok()
                .and_then(|v| v.first().copied())
                .unwrap_or(f32::NAN);
            if !value.is_finite() {
                return Err(PerceptionError::Model(format!(
                    "detector loss diverged at step {step}"
                )));
            }
            let warm = (step as f64 / 50.0).min(1.0);
            let cos = 0.5 * (1.0 + (std::f64::consts::PI * step as f64 / total as f64).cos());
            let lr = opts.lr * warm * (0.02 + 0.98 * cos);
            let grads = GradientsParams::from_grads(l.backward(), &net);
            net = optim.step(lr, net, grads);
            losses.push(LossPoint {
                step,
                colour: true,
                loss: value,
            });
            step += 1;
        }
        let recent = &losses[losses.len().saturating_sub(samples.len().div_ceil(batch))..];
        let mean = recent.iter().map(|p| p.loss).sum::<f32>() / recent.len().max(1) as f32;
        tracing::info!(epoch, step, loss = mean, "detector head epoch");
    }
    Ok((net.valid(), losses))
}

/// Ground truth of images for [`evaluate`].
pub fn eval_images(images: &[&VocImage]) -> Vec<EvalImage> {
    images
        .iter()
        .map(|i| EvalImage {
            image: i.image.clone(),
            class: i.class.clone(),
            boxes: i.voc.objects.iter().map(|o| o.bbox).collect(),
        })
        .collect()
}

/// Trains the head on the VOC folder `data`, picks the threshold on the tune images and
/// writes `out` (safetensors), `<out>.json`, `<out>.loss.csv` and `<out>.loss.png`; `models`
/// holds the backbone.
pub fn train_detector_command(
    data: &Path,
    models: &Path,
    out: &Path,
    opts: &DetectorTrainOptions,
) -> Result<DetectorTrainSummary, PerceptionError> {
    let all = load_voc_dir(data)?;
    let (train, tune, val) = split_by_class(&all, opts);
    if train.is_empty() {
        return Err(PerceptionError::Dataset(format!(
            "{}: no training images outside the validation classes {:?}",
            data.display(),
            opts.val_classes
        )));
    }
    let mut config = HeadConfig {
        val_classes: opts.val_classes.clone(),
        taps: opts.taps.clone(),
        mid: opts.mid,
        layers: opts.layers,
        ..HeadConfig::default()
    };
    config.channels = config.taps.iter().map(|&t| lite0_channels(t)).collect();
    config.check()?;
    let backbone = Lite0Direct::load(&models.join(&config.backbone))?;
    let started = Instant::now();
    // the absolute path, so that `../data` and `/work/data` share a cache
    let key = format!(
        "{} n={} variants={} seed={} size={} taps={:?}{}",
        std::fs::canonicalize(data)
            .unwrap_or_else(|_| data.to_path_buf())
            .display(),
        train.len(),
        opts.variants,
        opts.seed,
        config.size,
        config.taps,
        // absent when off, so that caches written before mosaics existed still match
        if opts.mosaic > 0 {
            format!(" mosaic={}", opts.mosaic)
        } else {
            String::new()
        }
    );
    let cached = match &opts.cache {
        Some(p) => read_cache(p, &key)?,
        None => None,
    };
    let samples = match cached {
        Some(s) => s,
        None => {
            let s = extract(&backbone, &train, &config, opts)?;
            if let Some(p) = &opts.cache {
                write_cache(p, &key, &s)?;
            }
            s
        }
    };
    if let Some(s) = samples.first() {
        let got: Vec<usize> = s.maps.iter().map(|m| m.c).collect();
        if got != config.channels {
            return Err(PerceptionError::Model(format!(
                "feature maps of taps {:?} have {got:?} channels, expected {:?}",
                config.taps, config.channels
            )));
        }
    }
    let feature_secs = started.elapsed().as_secs_f64();
    tracing::info!(
        samples = samples.len(),
        secs = feature_secs,
        "features ready"
    );
    let head_started = Instant::now();
    let (net, losses) = train_head(&samples, &config, opts)?;
    let head_secs = head_started.elapsed().as_secs_f64();
    let mut det = CenterNetDetector::from_parts(out, backbone, &net, config.clone())?;
    let (threshold, tune_f1) = pick_threshold(&mut det, &tune)?;
    config.threshold = threshold;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| PerceptionError::io(dir, e))?;
    }
    net.save(out, &config)?;
    let csv = out.with_extension("loss.csv");
    let mut text = String::from("step,loss\n");
    for p in &losses {
        text.push_str(&format!("{},{}\n", p.step, p.loss));
    }
    std::fs::write(&csv, text).map_err(|e| PerceptionError::io(&csv, e))?;
    write_loss_png(&out.with_extension("loss.png"), &losses)?;
    let k = losses.len().min(20);
    let mean = |s: &[LossPoint]| s.iter().map(|p| p.loss).sum::<f32>() / s.len().max(1) as f32;
    Ok(DetectorTrainSummary {
        weights: out.to_path_buf(),
        images: [train.len(), tune.len(), val.len()],
        samples: samples.len(),
        steps: losses.len(),
        seconds: [feature_secs, head_secs],
        loss_first_last: [mean(&losses[..k]), mean(&losses[losses.len() - k..])],
        threshold,
        tune_f1,
    })
}

/// The threshold (0.15 to 0.8 by 0.05) with the best F1 at IoU 0.5 on `tune`.
fn pick_threshold(
    det: &mut CenterNetDetector,
    tune: &[&VocImage],
) -> Result<(f32, f64), PerceptionError> {
    if tune.is_empty() {
        return Ok((det.config().threshold, f64::NAN));
    }
    let gt = eval_images(tune);
    let report = evaluate(&*det, &gt)?;
    let mut best = (det.config().threshold, -1.0);
    for k in 0..=13 {
        let t = 0.15 + 0.05 * k as f32;
        let (r, p) = report.overall_at(t);
        let f1 = if r + p > 0.0 {
            2.0 * r * p / (r + p)
        } else {
            0.0
        };
        if f1 > best.1 {
            best = (t, f1);
        }
    }
    det.set_threshold(best.0);
    Ok(best)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_peak_at_the_centre_cell() {
        let b = BBox {
            x: 32,
            y: 48,
            w: 64,
            h: 32,
        }; // centre (64, 64) = cell (4, 4)
        let (heat, reg, w) = targets(&[b], 14, 16.0, 0.15);
        let n = 14 * 14;
        let i = 4 * 14 + 4;
        assert_eq!(heat[i], 1.0);
        assert_eq!(heat.iter().filter(|&&v| v >= 0.999).count(), 1);
        assert_eq!(w[i], 1.0);
        assert!((reg[i] - (-0.5)).abs() < 1e-6 && (reg[n + i] + 0.5).abs() < 1e-6);
        assert!((reg[2 * n + i] - 4f32.ln()).abs() < 1e-6);
        assert!((reg[3 * n + i] - 2f32.ln()).abs() < 1e-6);
        assert_eq!(w[0], 0.0);
    }

    #[test]
    fn a_wider_gaussian_gives_a_centre_region_of_positives() {
        // 96 px = 6 cells: sigma 0.05 stays at the half-cell floor (one cell reaches 0.5),
        // sigma 0.25 is 1.5 cells (the 3 x 3 cells around the centre reach it)
        let b = BBox {
            x: 32,
            y: 32,
            w: 96,
            h: 96,
        };
        let count = |sigma| {
            let (heat, _, _) = targets(&[b], 14, 16.0, sigma);
            heat.iter().filter(|&&v| v >= 0.5).count()
        };
        assert_eq!(count(0.05), 1);
        assert_eq!(count(0.25), 9);
    }

    #[test]
    fn augmentation_keeps_boxes_inside_the_image() {
        let img = RgbImage::from_fn(224, 224, |x, y| Rgb([(x % 256) as u8, (y % 256) as u8, 90]));
        let boxes = vec![
            BBox {
                x: 10,
                y: 20,
                w: 80,
                h: 150,
            },
            BBox {
                x: 120,
                y: 30,
                w: 90,
                h: 180,
            },
        ];
        let mut rng = Pcg64::seed_from_u64(3);
        for _ in 0..50 {
            let (a, b) = augment(&img, &boxes, &mut rng);
            assert_eq!(a.dimensions(), (224, 224));
            for bb in b {
                assert!(
                    bb.w > 0 && bb.h > 0 && bb.x + bb.w <= 224 && bb.y + bb.h <= 224,
                    "{bb:?}"
                );
            }
        }
    }

    #[test]
    fn a_mosaic_tiles_its_own_image_and_others_from_files() {
        let dir = tempfile::tempdir().unwrap();
        let one = |name: &str, v: u8, n: u32| {
            let path = dir.path().join(name);
            RgbImage::from_pixel(300, 200, Rgb([v, v, v]))
                .save(&path)
                .unwrap();
            let objects = (0..n)
                .map(|k| crate::perception::voc::VocObject {
                    class: "box".into(),
                    bbox: BBox {
                        x: 10 + 90 * k,
                        y: 30,
                        w: 80,
                        h: 140,
                    },
                })
                .collect();
            VocImage {
                image: path.clone(),
                annotation: path,
                class: "box".into(),
                voc: crate::perception::voc::VocAnnotation {
                    filename: name.into(),
                    width: 300,
                    height: 200,
                    objects,
                },
            }
        };
        let (a, b) = (one("a.png", 20, 1), one("b.png", 250, 3));
        let images = [&a, &b];
        let own = sized(&a, 224).unwrap();
        let mut rng = Pcg64::seed_from_u64(5);
        for _ in 0..10 {
            let (img, boxes) = mosaic_of(&images, 0, (&own.0, &own.1), 224, &mut rng).unwrap();
            assert_eq!(img.dimensions(), (224, 224));
            // the own image (dark) fills one quadrant and the other's (light) the other three,
            // up to the colour jitter, each with its boxes shrunk to half
            let dark = [(56, 56), (168, 56), (56, 168), (168, 168)]
                .iter()
                .filter(|&&(x, y)| img.get_pixel(x, y).0[0] < 120)
                .count();
            assert_eq!(dark, 1);
            assert!(!boxes.is_empty() && boxes.len() <= 1 + 3 * 3, "{boxes:?}");
            for bb in &boxes {
                assert!(bb.w >= 4 && bb.h >= 4 && bb.x + bb.w <= 224 && bb.y + bb.h <= 224);
                assert!(bb.w <= 112 && bb.h <= 112, "{bb:?}");
            }
        }
    }

    #[test]
    fn the_loss_falls_when_the_head_fits_one_batch() {
        let config = HeadConfig {
            channels: vec![4],
            taps: vec![10],
            mid: 8,
            ..HeadConfig::default()
        };
        let g = config.grid();
        let boxes = vec![BBox {
            x: 40,
            y: 40,
            w: 60,
            h: 90,
        }];
        let data: Vec<f32> = (0..g * g * 4)
            .map(|i| ((i * 7 % 13) as f32) / 13.0)
            .collect();
        let s = Sample {
            maps: vec![FeatureMap {
                h: g,
                w: g,
                c: 4,
                data,
            }],
            boxes,
        };
        let opts = DetectorTrainOptions {
            epochs: 60,
            batch: 1,
            lr: 1e-2,
            ..Default::default()
        };
        let (_, losses) = train_head(&[s], &config, &opts).unwrap();
        let (first, last) = (losses[0].loss, losses.last().unwrap().loss);
        assert!(last < 0.5 * first, "{first} -> {last}");
    }

    #[test]
    fn a_cache_round_trips_and_rejects_another_key() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.bin");
        let s = vec![Sample {
            maps: vec![FeatureMap {
                h: 1,
                w: 2,
                c: 1,
                data: vec![0.5, -1.0],
            }],
            boxes: vec![BBox {
                x: 1,
                y: 2,
                w: 3,
                h: 4,
            }],
        }];
        write_cache(&p, "k", &s).unwrap();
        let back = read_cache(&p, "k").unwrap().unwrap();
        assert_eq!(back[0].maps, s[0].maps);
        assert_eq!(back[0].boxes, s[0].boxes);
        assert!(read_cache(&p, "other").unwrap().is_none());
    }
}
