//! The EfficientNet-Lite0 weights file and layer list, shared by both implementations.
//!
//! Owns the architecture's shape table ([`layers`]: stem, the 16 MBConv blocks, head), the
//! reader of `models/efficientnet-lite0.safetensors` (f16 or f32 tensors as f32) and the
//! checked take of one layer's weight and bias. TensorFlow `SAME` padding ([`same_pad`]) is
//! here too: both implementations pad alike.
//!
//! May depend on: (inside perception) error; external crates burn, serde_json.

use std::collections::BTreeMap;
use std::path::Path;

use burn::tensor::f16;

use crate::perception::error::PerceptionError;

/// Width of the pooled features.
pub const FEATURES: usize = 1280;
/// ImageNet classes of the classifier.
pub const CLASSES: usize = 1000;
/// Channels of the stem convolution.
pub const STEM: usize = 32;
/// The committed weights, relative to the models folder.
pub const WEIGHTS_FILE: &str = "efficientnet-lite0.safetensors";
/// (kernel, stride, expand ratio, output channels, repeats) of the seven stages.
const STAGES: [(usize, usize, usize, usize, usize); 7] = [
    (3, 1, 1, 16, 1),
    (3, 2, 6, 24, 2),
    (5, 2, 6, 40, 2),
    (3, 2, 6, 80, 3),
    (5, 1, 6, 112, 3),
    (5, 2, 6, 192, 4),
    (3, 1, 6, 320, 1),
];

/// One convolution of the network: tensor name prefix and shape.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConvSpec {
    /// Tensor name prefix (`stem`, `blocks.3.expand`, ...): `<name>.weight`, `<name>.bias`.
    pub name: String,
    /// Output channels.
    pub cout: usize,
    /// Input channels.
    pub cin: usize,
    /// Square kernel side.
    pub kernel: usize,
    /// Stride.
    pub stride: usize,
    /// Groups (`cin` for a depthwise convolution, else 1).
    pub groups: usize,
}

impl ConvSpec {
    fn new(name: String, [cout, cin, kernel, stride, groups]: [usize; 5]) -> Self {
        ConvSpec {
            name,
            cout,
            cin,
            kernel,
            stride,
            groups,
        }
    }

    /// The weight's shape, `[cout, cin / groups, k, k]`.
    pub fn weight_shape(&self) -> [usize; 4] {
        [self.cout, self.cin / self.groups, self.kernel, self.kernel]
    }
}

/// One MBConv block: optional 1x1 expansion, depthwise k x k, 1x1 projection.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BlockSpec {
    /// The expansion (absent in the first block, whose ratio is 1).
    pub expand: Option<ConvSpec>,
    /// The depthwise convolution.
    pub depthwise: ConvSpec,
    /// The linear projection (no activation).
    pub project: ConvSpec,
    /// Whether the block's input is added to its output.
    pub residual: bool,
}

/// The network's convolutions in order: stem, blocks, head.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layers {
    /// 3x3 / 2, 3 -> 32.
    pub stem: ConvSpec,
    /// The 16 MBConv blocks.
    pub blocks: Vec<BlockSpec>,
    /// 1x1, 320 -> 1280.
    pub head: ConvSpec,
}

/// The layer table of EfficientNet-Lite0.
pub fn layers() -> Layers {
    let mut blocks = Vec::new();
    let mut cin = STEM;
    for (k, s, e, cout, r) in STAGES {
        for j in 0..r {
            let i = blocks.len();
            let stride = if j == 0 { s } else { 1 };
            let mid = cin * e;
            let name = |part: &str| format!("blocks.{i}.{part}");
            blocks.push(BlockSpec {
                expand: (e != 1).then(|| ConvSpec::new(name("expand"), [mid, cin, 1, 1, 1])),
                depthwise: ConvSpec::new(name("depthwise"), [mid, mid, k, stride, mid]),
                project: ConvSpec::new(name("project"), [cout, mid, 1, 1, 1]),
                residual: stride == 1 && cin == cout,
            });
            cin = cout;
        }
    }
    Layers {
        stem: ConvSpec::new("stem".into(), [STEM, 3, 3, 2, 1]),
        blocks,
        head: ConvSpec::new("head".into(), [FEATURES, cin, 1, 1, 1]),
    }
}

/// TensorFlow `SAME` padding of one axis: (before, after) for input length `i`.
pub fn same_pad(i: usize, kernel: usize, stride: usize) -> (usize, usize) {
    let out = i.div_ceil(stride);
    let total = ((out.max(1) - 1) * stride + kernel).saturating_sub(i);
    (total / 2, total - total / 2)
}

/// A safetensors file's tensors as f32 values with their shapes.
pub struct RawTensors(BTreeMap<String, (Vec<usize>, Vec<f32>)>);

fn bad(path: &Path, what: &str) -> PerceptionError {
    PerceptionError::Model(format!("{}: {what}", path.display()))
}

/// One header entry's shape and byte range.
fn entry(
    path: &Path,
    name: &str,
    info: &serde_json::Value,
) -> Result<(Vec<usize>, usize, usize), PerceptionError> {
    let shape: Vec<usize> = info["shape"]
        .as_array()
        .ok_or_else(|| bad(path, &format!("{name}: no shape")))?
        .iter()
        .map(|v| v.as_u64().map(|x| x as usize))
        .collect::<Option<_>>()
        .ok_or_else(|| bad(path, &format!("{name}: bad shape")))?;
    let offsets: Vec<usize> = info["data_offsets"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|v| v.as_u64().map(|x| x as usize))
                .collect()
        })
        .unwrap_or_default();
    let [start, end] = offsets[..] else {
        return Err(bad(path, &format!("{name}: bad data_offsets")));
    };
    Ok((shape, start, end))
}

/// Decodes little-endian F16 or F32 bytes.
fn decode(raw: &[u8], dtype: Option<&str>) -> Result<Vec<f32>, String> {
    match dtype {
        Some("F16") => Ok(raw
            .chunks_exact(2)
            .map(|c| f16::from_bits(u16::from_le_bytes([c[0], c[1]])).to_f32())
            .collect()),
        Some("F32") => Ok(raw
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()),
        other => Err(format!("unsupported dtype {other:?}")),
    }
}

impl RawTensors {
    /// Reads every tensor of a safetensors file (dtype F16 or F32) as f32.
    pub fn read(path: &Path) -> Result<Self, PerceptionError> {
        let bytes = std::fs::read(path).map_err(|e| PerceptionError::io(path, e))?;
        let head_len = bytes
            .get(..8)
            .map(|b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])) as usize)
            .ok_or_else(|| bad(path, "shorter than a safetensors header"))?;
        let data_start = 8usize
            .checked_add(head_len)
            .filter(|&e| e <= bytes.len())
            .ok_or_else(|| bad(path, "header length past the end of the file"))?;
        let header: serde_json::Map<String, serde_json::Value> =
            serde_json::from_slice(&bytes[8..data_start]).map_err(|e| bad(path, &e.to_string()))?;
        let data = &bytes[data_start..];
        let mut out = BTreeMap::new();
        for (name, info) in header {
            if name == "__metadata__" {
                continue;
            }
            let (shape, start, end) = entry(path, &name, &info)?;
            let raw = data
                .get(start..end)
                .ok_or_else(|| bad(path, &format!("{name}: data past the end of the file")))?;
            let values = decode(raw, info["dtype"].as_str())
                .map_err(|e| bad(path, &format!("{name}: {e}")))?;
            if values.len() != shape.iter().product::<usize>() {
                return Err(bad(
                    path,
                    &format!("{name}: {} values for shape {shape:?}", values.len()),
                ));
            }
            out.insert(name, (shape, values));
        }
        Ok(RawTensors(out))
    }

    /// Takes the tensor `name`, which must have `shape`.
    pub fn take(&mut self, name: &str, shape: &[usize]) -> Result<Vec<f32>, PerceptionError> {
        let (s, v) = self.0.remove(name).ok_or_else(|| {
            PerceptionError::Model(format!("EfficientNet-Lite0 weights: no `{name}`"))
        })?;
        if s != shape {
            return Err(PerceptionError::Model(format!(
                "EfficientNet-Lite0 weights: `{name}` has shape {s:?}, expected {shape:?}"
            )));
        }
        Ok(v)
    }

    /// Takes a convolution's weight (`[cout, cin / groups, k, k]`) and bias (`[cout]`).
    pub fn take_conv(&mut self, spec: &ConvSpec) -> Result<(Vec<f32>, Vec<f32>), PerceptionError> {
        let w = self.take(&format!("{}.weight", spec.name), &spec.weight_shape())?;
        let b = self.take(&format!("{}.bias", spec.name), &[spec.cout])?;
        Ok((w, b))
    }

    /// Errors if a tensor was left untaken (the file is not this network).
    pub fn finish(self) -> Result<(), PerceptionError> {
        match self.0.keys().next() {
            Some(extra) => Err(PerceptionError::Model(format!(
                "EfficientNet-Lite0 weights: unexpected tensor `{extra}`"
            ))),
            None => Ok(()),
        }
    }
}
