//! Training the ViT encoders: alternating colour/content steps, Adam, MSE; loss CSV and PNG.
//!
//! May depend on: (inside perception) dataset, error, vit; external crates burn, image,
//! indicatif, rand, rand_pcg, serde, tracing.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor};
use image::{Rgb, RgbImage};
use indicatif::{ProgressBar, ProgressStyle};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::Serialize;

use super::dataset::{load_crops, Dataset};
use super::error::PerceptionError;
use super::vit::{ModelKind, Phase, VitConfig, VitModel};

/// One logged step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LossPoint {
    /// Step number (0-based).
    pub step: usize,
    /// `true` for a colour step (and every ViT-AE step), `false` for a content step.
    pub colour: bool,
    /// MSE.
    pub loss: f32,
}

/// Training options.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// Epochs over the training crops.
    pub epochs: usize,
    /// Crops per step.
    pub batch: usize,
    /// Adam learning rate (the paper: 1e-4).
    pub lr: f64,
    /// Seed for initialisation, shuffling and flips.
    pub seed: u64,
    /// Stop after this many steps (for tests and time-boxed runs).
    pub max_steps: Option<usize>,
    /// Show a progress bar.
    pub progress: bool,
}

impl Default for TrainOptions {
    fn default() -> Self {
        TrainOptions {
            epochs: 10,
            batch: 16,
            lr: 1e-4,
            seed: 1,
            max_steps: None,
            progress: true,
        }
    }
}

/// Trains `config` from scratch on crops already at `config.size`; returns the model (on an
/// autodiff flex device) and the loss of every step. Steps alternate colour / content phases
/// (ViT-AE has only the RGB phase).
pub fn train_on_crops(
    config: VitConfig,
    crops: &[RgbImage],
    opts: &TrainOptions,
) -> Result<(VitModel, Vec<LossPoint>), PerceptionError> {
    if crops.is_empty() {
        return Err(PerceptionError::Dataset("no training crops".into()));
    }
    let device = Device::flex().autodiff();
    device.seed(opts.seed);
    let model = VitModel::new(config, &device)?;
    let VitModel {
        config,
        mut net,
        device,
    } = model;
    let mut optim = AdamConfig::new().init();
    let mut rng = Pcg64::seed_from_u64(opts.seed);
    let batch = opts.batch.clamp(1, crops.len());
    let mut total = crops.len().div_ceil(batch) * opts.epochs.max(1);
    if let Some(m) = opts.max_steps {
        total = total.min(m);
    }
    let pb = progress_bar(total, opts.progress);
    let mut losses = Vec::with_capacity(total);
    let mut order: Vec<usize> = (0..crops.len()).collect();
    let mut step = 0;
    let started = Instant::now();
    'outer: for _epoch in 0..opts.epochs.max(1) {
        order.shuffle(&mut rng);
        for chunk in order.chunks(batch) {
            if step >= total {
                break 'outer;
            }
            let imgs: Vec<RgbImage> = chunk.iter().map(|&i| crops[i].clone()).collect();
            let flips: Vec<bool> = chunk.iter().map(|_| rng.random::<bool>()).collect();
            let m = VitModel {
                config: config.clone(),
                net,
                device: device.clone(),
            };
            let b = m.batch(&imgs, &flips);
            let phase = phase_of(config.kind, step);
            let loss = m.loss(&b, phase);
            let value = finite_value(&loss, step)?;
            let grads = GradientsParams::from_grads(loss.backward(), &m.net);
            net = optim.step(opts.lr, m.net, grads);
            losses.push(LossPoint {
                step,
                colour: phase == Phase::Colour,
                loss: value,
            });
            if step % 10 == 0 {
                pb.set_message(format!("loss {value:.4}"));
                tracing::debug!(step, loss = value, ?phase, "train step");
            }
            pb.inc(1);
            step += 1;
        }
    }
    pb.finish_and_clear();
    tracing::info!(
        steps = step,
        secs = started.elapsed().as_secs_f64(),
        "training done"
    );
    Ok((
        VitModel {
            config,
            net,
            device,
        },
        losses,
    ))
}

/// The training progress bar (hidden unless `show`).
fn progress_bar(total: usize, show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(total as u64);
    pb.set_style(
        ProgressStyle::with_template(
            "training {bar:30} {pos}/{len} steps  {msg}  ({elapsed} / eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb
}

/// Colour steps on even steps (every step for ViT-AE), content steps on odd ones.
fn phase_of(kind: ModelKind, step: usize) -> Phase {
    if kind == ModelKind::VitAe || step.is_multiple_of(2) {
        Phase::Colour
    } else {
        Phase::Content
    }
}

/// A loss tensor's value; an error if it cannot be read or is not finite.
fn finite_value(loss: &Tensor<1>, step: usize) -> Result<f32, PerceptionError> {
    let value = loss
        .clone()
        .into_data()
        .try_to_vec::<f32>()
        .map_err(|e| PerceptionError::Model(format!("loss readback: {e:?}")))?
        .first()
        .copied()
        .unwrap_or(f32::NAN);
    if !value.is_finite() {
        return Err(PerceptionError::Model(format!(
            "loss diverged at step {step}"
        )));
    }
    Ok(value)
}

/// What `shelfbot perception train` did.
#[derive(Debug, Clone, Serialize)]
pub struct TrainSummary {
    /// Weights file.
    pub weights: PathBuf,
    /// Loss CSV.
    pub csv: PathBuf,
    /// Loss plot.
    pub png: PathBuf,
    /// Steps run.
    pub steps: usize,
    /// Training crops.
    pub crops: usize,
    /// Wall time in seconds.
    pub seconds: f64,
    /// Mean loss of the first and last 20 steps of each phase: `[colour_first, colour_last,
    /// content_first, content_last]`.
    pub loss_first_last: [f32; 4],
}

fn mean_first_last(l: &[LossPoint], colour: bool) -> (f32, f32) {
    let v: Vec<f32> = l
        .iter()
        .filter(|p| p.colour == colour)
        .map(|p| p.loss)
        .collect();
    if v.is_empty() {
        return (f32::NAN, f32::NAN);
    }
    let k = v.len().min(20);
    let m = |s: &[f32]| s.iter().sum::<f32>() / s.len() as f32;
    (m(&v[..k]), m(&v[v.len() - k..]))
}

/// Loads `split` of the dataset (optionally the first `limit` photos of a seeded shuffle),
/// trains, and writes the weights, `<out>.json`, `<out>.loss.csv` and `<out>.loss.png`.
pub fn train_command(
    data: &Path,
    split: &str,
    limit: Option<usize>,
    config: VitConfig,
    out: &Path,
    opts: &TrainOptions,
) -> Result<TrainSummary, PerceptionError> {
    let started = Instant::now();
    let ds = Dataset::open(data)?;
    let mut entries = ds.split(split)?;
    if let Some(n) = limit {
        let mut rng = Pcg64::seed_from_u64(opts.seed);
        entries.shuffle(&mut rng);
        entries.truncate(n);
    }
    let crops = load_crops(&entries, config.size as u32)?;
    let (model, losses) = train_on_crops(config, &crops, opts)?;
    model.save(out)?;
    let csv = out.with_extension("loss.csv");
    let mut f = std::fs::File::create(&csv).map_err(|e| PerceptionError::io(&csv, e))?;
    let mut text = String::from("step,phase,loss\n");
    for p in &losses {
        text.push_str(&format!(
            "{},{},{}\n",
            p.step,
            if p.colour { "colour" } else { "content" },
            p.loss
        ));
    }
    f.write_all(text.as_bytes())
        .map_err(|e| PerceptionError::io(&csv, e))?;
    let png = out.with_extension("loss.png");
    write_loss_png(&png, &losses)?;
    let (a, b) = mean_first_last(&losses, true);
    let (c, d) = mean_first_last(&losses, false);
    Ok(TrainSummary {
        weights: out.to_path_buf(),
        csv,
        png,
        steps: losses.len(),
        crops: crops.len(),
        seconds: started.elapsed().as_secs_f64(),
        loss_first_last: [a, b, c, d],
    })
}

/// A loss plot (log scale, colour steps red, content steps blue, 20-step moving averages,
/// light grid at powers of ten) as a PNG.
pub fn write_loss_png(path: &Path, losses: &[LossPoint]) -> Result<(), PerceptionError> {
    let (w, h) = (720u32, 360u32);
    let (l, r, t, b) = (40u32, 10u32, 10u32, 30u32);
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    let vals: Vec<f32> = losses.iter().map(|p| p.loss.max(1e-6)).collect();
    let (lo, hi) = vals
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    let (lo, hi) = if lo < hi {
        (lo.log10(), hi.log10())
    } else {
        (-3.0, 0.0)
    };
    let n = losses.len().max(2) as f32;
    let to_xy = |i: f32, v: f32| {
        let x = l as f32 + (w - l - r) as f32 * i / (n - 1.0);
        let y = t as f32 + (h - t - b) as f32 * (1.0 - (v.log10() - lo) / (hi - lo).max(1e-6));
        (x, y)
    };
    for d in (lo.floor() as i32)..=(hi.ceil() as i32) {
        let (_, y) = to_xy(0.0, 10f32.powi(d));
        if y >= t as f32 && y < (h - b) as f32 {
            for x in l..w - r {
                img.put_pixel(x, y as u32, Rgb([225, 225, 225]));
            }
        }
    }
    for x in l..w - r {
        img.put_pixel(x, h - b, Rgb([0, 0, 0]));
    }
    for y in t..=h - b {
        img.put_pixel(l, y, Rgb([0, 0, 0]));
    }
    for (colour, rgb) in [(true, [200u8, 30, 30]), (false, [30, 60, 200])] {
        let pts: Vec<(usize, f32)> = losses
            .iter()
            .filter(|p| p.colour == colour)
            .map(|p| (p.step, p.loss.max(1e-6)))
            .collect();
        let mut prev: Option<(f32, f32)> = None;
        for i in 0..pts.len() {
            let k0 = i.saturating_sub(19);
            let avg = pts[k0..=i].iter().map(|p| p.1).sum::<f32>() / (i - k0 + 1) as f32;
            let (x, y) = to_xy(pts[i].0 as f32, avg);
            if let Some((px, py)) = prev {
                let steps = ((x - px).abs().max((y - py).abs()) as usize).max(1);
                for s in 0..=steps {
                    let f = s as f32 / steps as f32;
                    let (qx, qy) = (px + (x - px) * f, py + (y - py) * f);
                    if qx >= 0.0 && qy >= 0.0 && (qx as u32) < w && (qy as u32) < h {
                        img.put_pixel(qx as u32, qy as u32, Rgb(rgb));
                    }
                }
            }
            prev = Some((x, y));
        }
    }
    img.save(path).map_err(|e| PerceptionError::ImageRead {
        path: path.to_path_buf(),
        message: format!("writing PNG: {e}"),
    })
}
