//! EfficientNet-Lite0 in burn's `flex` backend (NCHW, burn's `conv2d` for every convolution,
//! ReLU6 and residual adds as tensor ops): the first implementation, kept as the benchmark's
//! peer and a second check of the direct pass (see the parent module for the network, its
//! weights and the `SAME` padding both follow).
//!
//! Owns [`EfficientNetLite0`]: loading the layer table's tensors onto a burn device, the
//! forward pass, the pooled features and the ImageNet logits.
//!
//! May depend on: (inside perception) efficientnet::weights, error; external crates burn,
//! image.

use std::path::Path;

use burn::tensor::module::conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Tensor, TensorData};
use image::RgbImage;

use super::weights::{layers, same_pad, ConvSpec, RawTensors, CLASSES, FEATURES};
use crate::perception::error::PerceptionError;

/// One convolution with its folded batch norm.
#[derive(Debug, Clone)]
struct Conv {
    weight: Tensor<4>,
    bias: Tensor<1>,
    kernel: usize,
    stride: usize,
    groups: usize,
}

impl Conv {
    /// Applies the convolution with TensorFlow `SAME` padding.
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let [_, _, h, w] = x.dims();
        let pad = |i: usize| same_pad(i, self.kernel, self.stride);
        let options = ConvOptions::new_with_padding(
            [self.stride, self.stride],
            [pad(h), pad(w)],
            [1, 1],
            self.groups,
        );
        conv2d(x, self.weight.clone(), Some(self.bias.clone()), options)
    }
}

/// One MBConv block.
#[derive(Debug, Clone)]
struct Block {
    expand: Option<Conv>,
    depthwise: Conv,
    project: Conv,
    residual: bool,
}

fn relu6(x: Tensor<4>) -> Tensor<4> {
    x.clamp(0.0, 6.0)
}

/// EfficientNet-Lite0 with its weights on a device.
#[derive(Debug, Clone)]
pub struct EfficientNetLite0 {
    stem: Conv,
    blocks: Vec<Block>,
    head: Conv,
    fc_weight: Tensor<2>,
    fc_bias: Tensor<1>,
    device: Device,
}

/// A tensor of `shape` from flat values.
fn tensor<const D: usize>(v: Vec<f32>, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(v, shape), device)
}

/// Takes one convolution's folded weights onto the device.
fn take_conv(
    raw: &mut RawTensors,
    spec: &ConvSpec,
    device: &Device,
) -> Result<Conv, PerceptionError> {
    let (w, b) = raw.take_conv(spec)?;
    Ok(Conv {
        weight: tensor(w, spec.weight_shape(), device),
        bias: tensor(b, [spec.cout], device),
        kernel: spec.kernel,
        stride: spec.stride,
        groups: spec.groups,
    })
}

impl EfficientNetLite0 {
    /// Loads the converted weights (`models/efficientnet-lite0.safetensors`).
    ///
    /// ```no_run
    /// use shelfbot::perception::efficientnet::EfficientNetLite0;
    /// let net = EfficientNetLite0::load(std::path::Path::new("models/efficientnet-lite0.safetensors"))?;
    /// # Ok::<(), shelfbot::perception::PerceptionError>(())
    /// ```
    pub fn load(path: &Path) -> Result<Self, PerceptionError> {
        let device = Device::flex();
        let mut raw = RawTensors::read(path)?;
        let spec = layers();
        let stem = take_conv(&mut raw, &spec.stem, &device)?;
        let blocks = spec
            .blocks
            .iter()
            .map(|b| {
                Ok(Block {
                    expand: match &b.expand {
                        Some(e) => Some(take_conv(&mut raw, e, &device)?),
                        None => None,
                    },
                    depthwise: take_conv(&mut raw, &b.depthwise, &device)?,
                    project: take_conv(&mut raw, &b.project, &device)?,
                    residual: b.residual,
                })
            })
            .collect::<Result<Vec<_>, PerceptionError>>()?;
        let head = take_conv(&mut raw, &spec.head, &device)?;
        let fc_weight = tensor(
            raw.take("fc.weight", &[CLASSES, FEATURES])?,
            [CLASSES, FEATURES],
            &device,
        );
        let fc_bias = tensor(raw.take("fc.bias", &[CLASSES])?, [CLASSES], &device);
        raw.finish()?;
        Ok(EfficientNetLite0 {
            stem,
            blocks,
            head,
            fc_weight: fc_weight.transpose(),
            fc_bias,
            device,
        })
    }

    /// The network input of square crops of one size: `[B, 3, S, S]`, `(x - 127) / 128`.
    fn input(&self, crops: &[RgbImage]) -> Result<Tensor<4>, PerceptionError> {
        let s = crops.first().map_or(0, RgbImage::width) as usize;
        let plane = s * s;
        let mut v = vec![0f32; crops.len() * 3 * plane];
        for (b, c) in crops.iter().enumerate() {
            if c.width() as usize != s || c.height() as usize != s {
                return Err(PerceptionError::Model(format!(
                    "EfficientNet-Lite0: crops of one batch must share one square size ({s} px), got {}x{}",
                    c.width(),
                    c.height()
                )));
            }
            let base = b * 3 * plane;
            for (p, px) in c.pixels().enumerate() {
                for ch in 0..3 {
                    v[base + ch * plane + p] = (f32::from(px.0[ch]) - 127.0) / 128.0;
                }
            }
        }
        Ok(Tensor::from_data(
            TensorData::new(v, [crops.len(), 3, s, s]),
            &self.device,
        ))
    }

    fn pooled(&self, x: Tensor<4>) -> Tensor<2> {
        let mut x = relu6(self.stem.forward(x));
        for b in &self.blocks {
            let mut y = x.clone();
            if let Some(e) = &b.expand {
                y = relu6(e.forward(y));
            }
            y = relu6(b.depthwise.forward(y));
            y = b.project.forward(y);
            x = if b.residual { y + x } else { y };
        }
        let x = relu6(self.head.forward(x));
        let [n, c, h, w] = x.dims();
        x.reshape([n, c, h * w]).mean_dim(2).reshape([n, c])
    }

    /// The 1280 pooled features of each crop (square crops of one size, at least 32 px).
    pub fn features(&self, crops: &[RgbImage]) -> Result<Vec<Vec<f32>>, PerceptionError> {
        if crops.is_empty() {
            return Ok(Vec::new());
        }
        let x = self.input(crops)?;
        rows(self.pooled(x), crops.len())
    }

    /// ImageNet logits (1000 per crop) of square crops of one size.
    pub fn logits(&self, crops: &[RgbImage]) -> Result<Vec<Vec<f32>>, PerceptionError> {
        if crops.is_empty() {
            return Ok(Vec::new());
        }
        let f = self.pooled(self.input(crops)?);
        let l = f.matmul(self.fc_weight.clone()) + self.fc_bias.clone().unsqueeze::<2>();
        rows(l, crops.len())
    }
}

fn rows(t: Tensor<2>, n: usize) -> Result<Vec<Vec<f32>>, PerceptionError> {
    let flat = t
        .into_data()
        .try_to_vec::<f32>()
        .map_err(|e| PerceptionError::Model(format!("tensor readback: {e:?}")))?;
    let len = flat.len() / n.max(1);
    Ok(flat.chunks_exact(len.max(1)).map(<[f32]>::to_vec).collect())
}
