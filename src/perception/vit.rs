//! The ViT encoders (burn, `flex` CPU backend): ViT-AE, ViT-CM and ViT-CM-DWT.
//!
//! Input: a crop resized to `size` x `size` (64 px by default: N = 16 patches of 16x16).
//! Patch embedding: one conv 3 -> `dim` channels with kernel = stride = 16, implemented as
//! patchify + linear (the same function: a conv whose kernel equals its stride is a linear map
//! of each patch).
//!
//! - **ViT-AE**: embedding + position embedding, one transformer encoder (`dim` = 128), a
//!   per-patch linear decoder to RGB. Latent (entangled) = all tokens, flattened.
//! - **ViT-CM**: the 128 channels split into 64 content + 64 colour. Content: position
//!   embedding + one transformer encoder. Colour: three encoders (R, G, B), no position
//!   embedding. Decoder: per-patch linear 64 -> 16x16 for one channel.
//! - **ViT-CM-DWT**: four content encoders (LL, LH, HL, HH bands of the gray image), each with
//!   its per-patch linear decoder 64 -> 8x8 band values; the bands of a patch go through the
//!   inverse Haar DWT ([`super::dwt`] conventions) back to the 16x16 patch.
//!
//! Colour embeddings modulate content embeddings by the Hadamard product. Training alternates
//! (see [`VitModel::loss`]): colour step = content detached, modulated by R, G and B, against
//! the RGB image; content step = content unmodulated, against the gray image. Every encoder:
//! 4 heads, FFN 2048, GELU, pre-norm, no dropout.
//!
//! Concept slices: colour = the mean over patches of `[f_R, f_G, f_B]` (colour encoders have
//! no position embedding, so their tokens are position-free); content = all content tokens
//! flattened (position matters for shape).
//!
//! May depend on: (inside perception) encoder, error; external crates burn, image, serde,
//! serde_json.

use std::path::Path;

use burn::module::{Module, Param};
use burn::nn::transformer::{
    TransformerEncoder, TransformerEncoderConfig, TransformerEncoderInput,
};
use burn::nn::{Initializer, Linear, LinearConfig};
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::{Device, Tensor, TensorData};
use image::RgbImage;
use serde::{Deserialize, Serialize};

use super::encoder::{prepare_crop, Concept, ConceptEmbedding, ConceptEncoder};
use super::error::PerceptionError;

/// Which architecture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// Plain ViT auto-encoder (entangled latent).
    VitAe,
    /// Concept mining: content + RGB colour encoders.
    VitCm,
    /// Concept mining with four DWT-band content encoders.
    VitCmDwt,
}

impl ModelKind {
    /// Kebab-case name (`vit-ae`, `vit-cm`, `vit-cm-dwt`).
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::VitAe => "vit-ae",
            ModelKind::VitCm => "vit-cm",
            ModelKind::VitCmDwt => "vit-cm-dwt",
        }
    }
}

impl std::str::FromStr for ModelKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "vit-ae" => Ok(ModelKind::VitAe),
            "vit-cm" => Ok(ModelKind::VitCm),
            "vit-cm-dwt" => Ok(ModelKind::VitCmDwt),
            _ => Err(format!("unknown model `{s}` (vit-ae, vit-cm, vit-cm-dwt)")),
        }
    }
}

/// Architecture hyper-parameters (saved next to the weights as JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VitConfig {
    /// Architecture.
    pub kind: ModelKind,
    /// Crop side in pixels (a multiple of `patch`).
    pub size: usize,
    /// Patch side (16).
    pub patch: usize,
    /// Patch-embedding channels (128; split 64 content + 64 colour).
    pub dim: usize,
    /// Attention heads (4).
    pub heads: usize,
    /// Feed-forward hidden size (2048).
    pub ff: usize,
    /// Transformer layers per encoder.
    pub depth: usize,
}

impl VitConfig {
    /// The architecture at 64 px.
    pub fn paper(kind: ModelKind) -> Self {
        VitConfig {
            kind,
            size: 64,
            patch: 16,
            dim: 128,
            heads: 4,
            ff: 2048,
            depth: 1,
        }
    }

    /// Patches per crop.
    pub fn tokens(&self) -> usize {
        (self.size / self.patch) * (self.size / self.patch)
    }

    fn check(&self) -> Result<(), PerceptionError> {
        let ok = self.patch >= 2
            && self.patch.is_multiple_of(2)
            && self.size >= self.patch
            && self.size.is_multiple_of(self.patch)
            && self.dim >= 2
            && self.dim.is_multiple_of(2)
            && self.heads >= 1
            && (self.dim / 2).is_multiple_of(self.heads)
            && self.depth >= 1
            && self.ff >= 1;
        if ok {
            Ok(())
        } else {
            Err(PerceptionError::Model(format!(
                "invalid architecture {self:?}"
            )))
        }
    }
}

/// The burn module (all three kinds; unused parts are empty vectors).
#[derive(Module, Debug)]
pub struct VitNet {
    embed: Linear,
    pos: Param<Tensor<3>>,
    content: Vec<TransformerEncoder>,
    colour: Vec<TransformerEncoder>,
    decoders: Vec<Linear>,
}

/// A batch prepared for the network: normalised patches and the two targets.
pub struct Batch {
    /// `[B, N, 3 * p * p]`, channel-major inside a patch, `(x - 0.5) / 0.25`.
    pub input: Tensor<3>,
    /// RGB target in `[0, 1]`, same layout as `input`.
    pub rgb: Tensor<3>,
    /// Gray target `[B, N, p * p]` in `[0, 1]`.
    pub gray: Tensor<3>,
}

/// Which half of the alternating schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Content detached, modulated by colour, RGB target (also ViT-AE's only phase).
    Colour,
    /// Content unmodulated, gray target.
    Content,
}

/// A model: config, network and the device it lives on.
#[derive(Debug)]
pub struct VitModel {
    /// Architecture.
    pub config: VitConfig,
    /// Network.
    pub net: VitNet,
    /// Device.
    pub device: Device,
}

fn encoder(d: usize, cfg: &VitConfig, device: &Device) -> TransformerEncoder {
    TransformerEncoderConfig::new(d, cfg.ff, cfg.heads, cfg.depth)
        .with_dropout(0.0)
        .with_norm_first(true)
        .init(device)
}

impl VitModel {
    /// A freshly initialised model (seed the device first for reproducibility).
    pub fn new(config: VitConfig, device: &Device) -> Result<Self, PerceptionError> {
        config.check()?;
        let p = config.patch;
        let n = config.tokens();
        let half = config.dim / 2;
        let (pos_dim, content, colour, decoders) = match config.kind {
            ModelKind::VitAe => (
                config.dim,
                vec![encoder(config.dim, &config, device)],
                vec![],
                vec![LinearConfig::new(config.dim, 3 * p * p).init(device)],
            ),
            ModelKind::VitCm => (
                half,
                vec![encoder(half, &config, device)],
                (0..3).map(|_| encoder(half, &config, device)).collect(),
                vec![LinearConfig::new(half, p * p).init(device)],
            ),
            ModelKind::VitCmDwt => (
                half,
                (0..4).map(|_| encoder(half, &config, device)).collect(),
                (0..3).map(|_| encoder(half, &config, device)).collect(),
                (0..4)
                    .map(|_| LinearConfig::new(half, (p / 2) * (p / 2)).init(device))
                    .collect(),
            ),
        };
        let net = VitNet {
            embed: LinearConfig::new(3 * p * p, config.dim).init(device),
            pos: Initializer::Normal {
                mean: 0.0,
                std: 0.02,
            }
            .init([1, n, pos_dim], device),
            content,
            colour,
            decoders,
        };
        Ok(VitModel {
            config,
            net,
            device: device.clone(),
        })
    }

    /// Patchifies crops (already `size` x `size`) into a batch on this model's device.
    pub fn batch(&self, crops: &[RgbImage], flip: &[bool]) -> Batch {
        let p = self.config.patch;
        let s = self.config.size;
        let g = s / p;
        let n = g * g;
        let b = crops.len();
        let mut rgb = vec![0f32; b * n * 3 * p * p];
        let mut gray = vec![0f32; b * n * p * p];
        let pp = p * p;
        self.patch_pixels(crops, flip, |patch, off, px| {
            let [r, gg, b] = px.map(|v| f32::from(v) / 255.0);
            let base = patch * 3 * pp + off;
            rgb[base] = r;
            rgb[base + pp] = gg;
            rgb[base + 2 * pp] = b;
            gray[patch * pp + off] = 0.299 * r + 0.587 * gg + 0.114 * b;
        });
        let input: Vec<f32> = rgb.iter().map(|v| (v - 0.5) * 4.0).collect();
        let dev = &self.device;
        Batch {
            input: Tensor::from_data(TensorData::new(input, [b, n, 3 * p * p]), dev),
            rgb: Tensor::from_data(TensorData::new(rgb, [b, n, 3 * p * p]), dev),
            gray: Tensor::from_data(TensorData::new(gray, [b, n, p * p]), dev),
        }
    }

    /// Content tokens (1 or 4 tensors `[B, N, 64]`, or the AE's `[B, N, 128]`) and colour
    /// tokens (3 tensors `[B, N, 64]`, none for the AE).
    fn features(&self, input: Tensor<3>) -> (Vec<Tensor<3>>, Vec<Tensor<3>>) {
        let e = self.net.embed.forward(input);
        let pos = self.net.pos.val();
        if self.config.kind == ModelKind::VitAe {
            let h = self.net.content[0].forward(TransformerEncoderInput::new(e + pos));
            return (vec![h], vec![]);
        }
        let half = self.config.dim / 2;
        let c_in = e.clone().narrow(2, 0, half) + pos;
        let k_in = e.narrow(2, half, half);
        let content = self
            .net
            .content
            .iter()
            .map(|enc| enc.forward(TransformerEncoderInput::new(c_in.clone())))
            .collect();
        let colour = self
            .net
            .colour
            .iter()
            .map(|enc| enc.forward(TransformerEncoderInput::new(k_in.clone())))
            .collect();
        (content, colour)
    }

    /// Decodes content tokens (possibly modulated) to one channel's patches `[B, N, p*p]`.
    fn decode(&self, feats: &[Tensor<3>]) -> Tensor<3> {
        match self.config.kind {
            ModelKind::VitAe | ModelKind::VitCm => self.net.decoders[0].forward(feats[0].clone()),
            ModelKind::VitCmDwt => {
                let [b, n, _] = feats[0].dims();
                let h = self.config.patch / 2;
                let bands: Vec<Tensor<4>> = self
                    .net
                    .decoders
                    .iter()
                    .zip(feats)
                    .map(|(d, f)| d.forward(f.clone()).reshape([b, n, h, h]))
                    .collect();
                let (ll, lh, hl, hh) = (&bands[0], &bands[1], &bands[2], &bands[3]);
                let a = (ll.clone() + lh.clone() + hl.clone() + hh.clone()).mul_scalar(0.5);
                let bb = (ll.clone() + lh.clone() - hl.clone() - hh.clone()).mul_scalar(0.5);
                let c = (ll.clone() - lh.clone() + hl.clone() - hh.clone()).mul_scalar(0.5);
                let d = (ll.clone() - lh.clone() - hl.clone() + hh.clone()).mul_scalar(0.5);
                let top: Tensor<5> = Tensor::stack(vec![a, bb], 4);
                let bot: Tensor<5> = Tensor::stack(vec![c, d], 4);
                let full: Tensor<6> = Tensor::stack(vec![top, bot], 3);
                full.reshape([b, n, 4 * h * h])
            }
        }
    }

    /// The reconstruction loss (MSE) of one phase of the alternating schedule.
    pub fn loss(&self, batch: &Batch, phase: Phase) -> Tensor<1> {
        let (content, colour) = self.features(batch.input.clone());
        if self.config.kind == ModelKind::VitAe {
            let rec = self.net.decoders[0].forward(content[0].clone());
            return (rec - batch.rgb.clone()).powi_scalar(2).mean();
        }
        match phase {
            Phase::Colour => {
                let [b, n, _] = content[0].dims();
                let pp = self.config.patch * self.config.patch;
                let channels: Vec<Tensor<3>> = colour
                    .iter()
                    .map(|k| {
                        let m: Vec<Tensor<3>> = content
                            .iter()
                            .map(|f| f.clone().detach() * k.clone())
                            .collect();
                        self.decode(&m)
                    })
                    .collect();
                let rec: Tensor<4> = Tensor::stack(channels, 2);
                let rec = rec.reshape([b, n, 3 * pp]);
                (rec - batch.rgb.clone()).powi_scalar(2).mean()
            }
            Phase::Content => {
                let rec = self.decode(&content);
                (rec - batch.gray.clone()).powi_scalar(2).mean()
            }
        }
    }

    /// The normalised input patches `[B, N, 3 p p]` only (inference needs no targets), built
    /// in one buffer per batch.
    pub fn input(&self, crops: &[RgbImage]) -> Tensor<3> {
        let p = self.config.patch;
        let s = self.config.size;
        let g = s / p;
        let n = g * g;
        let pp = p * p;
        let b = crops.len();
        let mut input = vec![-2f32; b * n * 3 * pp];
        self.patch_pixels(crops, &[], |patch, off, px| {
            let base = patch * 3 * pp + off;
            for (c, &v) in px.iter().enumerate() {
                // (v / 255 - 0.5) * 4
                input[base + c * pp] = f32::from(v) * (4.0 / 255.0) - 2.0;
            }
        });
        Tensor::from_data(TensorData::new(input, [b, n, 3 * pp]), &self.device)
    }

    /// Calls `f(patch, offset, rgb)` for every pixel of every crop at the model size (others
    /// are skipped: callers resize first): `patch` is the batch-wide patch index
    /// (`crop * N + patch row * G + patch column`), `offset` the pixel's place inside its
    /// patch (row-major). A crop whose `flip` entry is true is read mirrored left to right.
    fn patch_pixels(
        &self,
        crops: &[RgbImage],
        flip: &[bool],
        mut f: impl FnMut(usize, usize, [u8; 3]),
    ) {
        let p = self.config.patch;
        let s = self.config.size;
        let g = s / p;
        let n = g * g;
        for (bi, img) in crops.iter().enumerate() {
            let fl = flip.get(bi).copied().unwrap_or(false);
            let raw = img.as_raw();
            if raw.len() != s * s * 3 {
                continue; // not at the model size: left black
            }
            for y in 0..s {
                let row = &raw[y * s * 3..(y + 1) * s * 3];
                let (ty, oy) = (y / p, (y % p) * p);
                for x in 0..s {
                    let sx = if fl { s - 1 - x } else { x };
                    let px = [row[3 * sx], row[3 * sx + 1], row[3 * sx + 2]];
                    f(bi * n + ty * g + x / p, oy + x % p, px);
                }
            }
        }
    }

    /// The colour tokens only: for each crop, its `N` patch tokens `[f_R, f_G, f_B]` (`N x
    /// 3 * dim / 2` values, patch-major), from the patch embedding and the three colour
    /// encoders; no content encoder and no decoder. `None` for ViT-AE (its latent is
    /// entangled).
    pub fn colour_tokens(
        &self,
        crops: &[RgbImage],
    ) -> Result<Option<Vec<Vec<f32>>>, PerceptionError> {
        if self.config.kind == ModelKind::VitAe {
            return Ok(None);
        }
        if crops.is_empty() {
            return Ok(Some(Vec::new()));
        }
        let b = crops.len();
        let half = self.config.dim / 2;
        let e = self.net.embed.forward(self.input(crops));
        let k_in = e.narrow(2, half, half);
        let colour: Vec<Tensor<3>> = self
            .net
            .colour
            .iter()
            .map(|enc| enc.forward(TransformerEncoderInput::new(k_in.clone())))
            .collect();
        let k: Tensor<3> = Tensor::cat(colour, 2);
        Ok(Some(per_crop(readback(k)?, b)))
    }

    /// The colour slice only (mean over patches of the R, G, B colour tokens, see
    /// [`VitModel::colour_tokens`]). `None` for ViT-AE.
    pub fn embed_colour(
        &self,
        crops: &[RgbImage],
    ) -> Result<Option<Vec<Vec<f32>>>, PerceptionError> {
        let n = self.config.tokens();
        Ok(self
            .colour_tokens(crops)?
            .map(|t| t.iter().map(|v| mean_tokens(v, n)).collect()))
    }

    /// Per crop: the content slice (all content tokens, flattened) and the colour tokens
    /// (`N x 3 * dim / 2`, patch-major; empty for ViT-AE).
    pub fn embed_tokens(&self, crops: &[RgbImage]) -> Result<Vec<CropTokens>, PerceptionError> {
        if crops.is_empty() {
            return Ok(Vec::new());
        }
        let (content, colour) = self.features(self.input(crops));
        let b = crops.len();
        let content = per_crop(readback(Tensor::cat(content, 2))?, b);
        let colour = if colour.is_empty() {
            vec![Vec::new(); b]
        } else {
            per_crop(readback(Tensor::cat(colour, 2))?, b)
        };
        Ok(content.into_iter().zip(colour).collect())
    }

    /// Embeddings of crops already at `size` x `size`.
    pub fn embed(&self, crops: &[RgbImage]) -> Result<Vec<ConceptEmbedding>, PerceptionError> {
        let n = self.config.tokens();
        Ok(self
            .embed_tokens(crops)?
            .into_iter()
            .map(|(content, tokens)| ConceptEmbedding {
                // ViT-AE: the entangled latent in both parts
                colour: if tokens.is_empty() {
                    content.clone()
                } else {
                    mean_tokens(&tokens, n)
                },
                content,
            })
            .collect())
    }

    /// Writes the weights (safetensors) and the config (`<path>.json`).
    pub fn save(&self, path: &Path) -> Result<(), PerceptionError> {
        if let Some(dir) = path.parent()
            && !dir.as_os_str().is_empty()
        {
            std::fs::create_dir_all(dir).map_err(|e| PerceptionError::io(dir, e))?;
        }
        let mut store = SafetensorsStore::from_file(path)
            .overwrite(true)
            .metadata("shelfbot-model", self.config.kind.name());
        self.net
            .valid()
            .save_into(&mut store)
            .map_err(|e| PerceptionError::Model(format!("saving {}: {e:?}", path.display())))?;
        let cfg = config_path(path);
        let json = serde_json::to_string_pretty(&self.config)
            .map_err(|e| PerceptionError::Model(e.to_string()))?;
        std::fs::write(&cfg, json).map_err(|e| PerceptionError::io(&cfg, e))
    }

    /// Loads weights saved by [`VitModel::save`] onto `device`.
    pub fn load(path: &Path, device: &Device) -> Result<Self, PerceptionError> {
        let cfg = config_path(path);
        let text = std::fs::read_to_string(&cfg).map_err(|e| PerceptionError::io(&cfg, e))?;
        let config: VitConfig = serde_json::from_str(&text)
            .map_err(|e| PerceptionError::Model(format!("{}: {e}", cfg.display())))?;
        let mut model = VitModel::new(config, device)?;
        if !path.is_file() {
            return Err(PerceptionError::Model(format!(
                "no weights at {} (train them with `shelfbot perception train`)",
                path.display()
            )));
        }
        let mut store = SafetensorsStore::from_file(path);
        let result = model
            .net
            .load_from(&mut store)
            .map_err(|e| PerceptionError::Model(format!("loading {}: {e:?}", path.display())))?;
        if !result.missing.is_empty() {
            return Err(PerceptionError::Model(format!(
                "{}: missing tensors {:?}",
                path.display(),
                result.missing
            )));
        }
        Ok(model)
    }
}

/// One crop's content slice and colour tokens (see [`VitModel::embed_tokens`]).
pub type CropTokens = (Vec<f32>, Vec<f32>);

/// All values of a `[B, ...]` tensor, row-major.
fn readback<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>, PerceptionError> {
    t.into_data()
        .try_to_vec::<f32>()
        .map_err(|e| PerceptionError::Model(format!("tensor readback: {e:?}")))
}

/// Splits a batch's values into `b` equal rows.
fn per_crop(flat: Vec<f32>, b: usize) -> Vec<Vec<f32>> {
    let len = flat.len() / b.max(1);
    if len == 0 {
        return vec![Vec::new(); b];
    }
    flat.chunks_exact(len).map(<[f32]>::to_vec).collect()
}

/// The mean of `n` patch-major tokens.
fn mean_tokens(tokens: &[f32], n: usize) -> Vec<f32> {
    let d = tokens.len() / n.max(1);
    let mut m = vec![0f32; d];
    for t in tokens.chunks_exact(d.max(1)) {
        m.iter_mut().zip(t).for_each(|(a, x)| *a += x);
    }
    m.iter_mut().for_each(|a| *a /= n as f32);
    m
}

/// `models/x.safetensors` -> `models/x.json`.
pub fn config_path(weights: &Path) -> std::path::PathBuf {
    weights.with_extension("json")
}

/// A trained ViT as a [`ConceptEncoder`] (inference on the flex CPU device).
#[derive(Debug)]
pub struct VitEncoder {
    model: VitModel,
    name: String,
    /// Crops per forward pass.
    pub batch: usize,
}

impl VitEncoder {
    /// Wraps a model.
    pub fn new(model: VitModel) -> Self {
        let name = model.config.kind.name().to_string();
        VitEncoder {
            model,
            name,
            batch: 256,
        }
    }

    /// Loads `path` on the flex CPU device.
    pub fn load(path: &Path) -> Result<Self, PerceptionError> {
        Ok(Self::new(VitModel::load(path, &Device::flex())?))
    }

    /// The model.
    pub fn model(&self) -> &VitModel {
        &self.model
    }

    /// Crops resized to the model's input size.
    fn prepare(&self, crops: &[RgbImage]) -> Result<Vec<RgbImage>, PerceptionError> {
        let size = self.model.config.size as u32;
        crops.iter().map(|c| prepare_crop(c, size)).collect()
    }

    /// Per crop (any size; resized first): the content slice and the colour tokens
    /// ([`VitModel::embed_tokens`]).
    pub fn encode_tokens(&self, crops: &[RgbImage]) -> Result<Vec<CropTokens>, PerceptionError> {
        let prepared = self.prepare(crops)?;
        let mut out = Vec::with_capacity(crops.len());
        for chunk in prepared.chunks(self.batch.max(1)) {
            out.extend(self.model.embed_tokens(chunk)?);
        }
        Ok(out)
    }

    /// Per crop (any size; resized first): the colour tokens only
    /// ([`VitModel::colour_tokens`]). Errors for ViT-AE, which has none.
    pub fn colour_tokens(&self, crops: &[RgbImage]) -> Result<Vec<Vec<f32>>, PerceptionError> {
        let prepared = self.prepare(crops)?;
        let mut out = Vec::with_capacity(crops.len());
        for chunk in prepared.chunks(self.batch.max(1)) {
            out.extend(
                self.model
                    .colour_tokens(chunk)?
                    .ok_or_else(|| PerceptionError::Model("vit-ae has no colour tokens".into()))?,
            );
        }
        Ok(out)
    }
}

// The burn module holds tensors behind the dispatch device, which are Send + Sync.
impl ConceptEncoder for VitEncoder {
    fn name(&self) -> &str {
        &self.name
    }

    fn encode(&self, crops: &[RgbImage]) -> Result<Vec<ConceptEmbedding>, PerceptionError> {
        let prepared = self.prepare(crops)?;
        let mut out = Vec::with_capacity(crops.len());
        for chunk in prepared.chunks(self.batch.max(1)) {
            out.extend(self.model.embed(chunk)?);
        }
        Ok(out)
    }

    /// For [`Concept::Colour`], runs only the patch embedding and the colour encoders (the
    /// content part of each embedding is left empty); otherwise [`ConceptEncoder::encode`].
    fn encode_concept(
        &self,
        crops: &[RgbImage],
        concept: Concept,
    ) -> Result<Vec<ConceptEmbedding>, PerceptionError> {
        if concept != Concept::Colour || self.model.config.kind == ModelKind::VitAe {
            return self.encode(crops);
        }
        let prepared = self.prepare(crops)?;
        let mut out = Vec::with_capacity(crops.len());
        for chunk in prepared.chunks(self.batch.max(1)) {
            let colour = self.model.embed_colour(chunk)?.unwrap_or_default();
            out.extend(colour.into_iter().map(|colour| ConceptEmbedding {
                colour,
                content: Vec::new(),
            }));
        }
        Ok(out)
    }
}
