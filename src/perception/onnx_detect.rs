//! Product localisation by an ONNX objectness network, run with `tract-onnx` (pure Rust).
//!
//! The model takes the shelf image as one `1 x 3 x H x W` tensor (RGB scaled to `[0, 1]`,
//! `H` and `W` free) and returns a `1 x 1 x H' x W'` map of per-pixel product probabilities
//! (`H' x W'` = the input size, or smaller for a strided network: the map is stretched back
//! to the image by nearest neighbour). Decoding: threshold the map, then shelf rows by
//! projection profile and products by connected components, with the classical detector's
//! code ([`super::localise::rows_from_mask`]).
//!
//! The committed model `models/detector.onnx` is the project's own: a 3x3 conv and two 1x1
//! convs (16 channels, ReLU, sigmoid) trained by `scripts/make_onnx_detector.py` on shelves
//! rendered by shelfbot (see `models/README.md`). Any ONNX model with that input and output
//! contract can replace it.
//!
//! May depend on: (inside perception) encoder, error, localise, shared, shelf; external crates image,
//! tract_onnx.

use std::path::{Path, PathBuf};

use image::RgbImage;
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;

use super::encoder::check_nonempty;
use super::error::PerceptionError;
use super::localise::rows_from_mask;
use super::shelf::BBox;

/// The committed detector of this crate (`models/detector.onnx`).
pub fn default_model_path() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models/detector.onnx"))
}

/// Decoding parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnnxParams {
    /// A pixel is foreground when its objectness is at least this.
    pub threshold: f32,
    /// Minimum product width and height in pixels (as [`super::localise::ClassicalParams`]).
    pub min_side: u32,
}

impl Default for OnnxParams {
    fn default() -> Self {
        OnnxParams {
            threshold: 0.5,
            min_side: 8,
        }
    }
}

type Plan = Arc<TypedRunnableModel>;

/// A loaded ONNX objectness detector.
///
/// ```
/// use shelfbot::perception::onnx_detect::{default_model_path, OnnxDetector};
/// use shelfbot::perception::{render_shelf, Appearance, RowSpec, ShelfSpec, SlotSpec};
/// let slots = (0..5)
///     .map(|i| SlotSpec {
///         item_id: format!("j{i}"),
///         appearance: Appearance::Procedural { group: "juice".into(), colour: [236, 140, 30] },
///     })
///     .collect();
/// let shelf = render_shelf(&ShelfSpec::new(vec![RowSpec { slots }])).unwrap();
/// let det = OnnxDetector::load(&default_model_path()).unwrap();
/// let rows = det.detect(&shelf.image).unwrap();
/// assert_eq!(rows.len(), 1);
/// assert_eq!(rows[0].len(), 5);
/// assert!(rows[0][2].iou(&shelf.rows[0].boxes[2].bbox) >= 0.5);
/// ```
#[derive(Debug, Clone)]
pub struct OnnxDetector {
    path: PathBuf,
    plan: Plan,
    params: OnnxParams,
}

impl OnnxDetector {
    /// Loads and checks the model at `path`: it must parse as ONNX, have one input of shape
    /// `1 x 3 x H x W` (fixed or symbolic `H`, `W`) and one output. Errors name the file.
    pub fn load(path: &Path) -> Result<Self, PerceptionError> {
        Self::load_with(path, OnnxParams::default())
    }

    /// The detector at `path` with the default parameters, loaded once per process and file
    /// version: while the file keeps its size and modification time, every call returns the
    /// same loaded model (`Localisation::Onnx` and `Detector::Onnx` use this, so a robot that
    /// rescans rows does not re-optimise the network each time). A changed file is loaded
    /// again and replaces the old entry.
    ///
    /// ```
    /// use shelfbot::perception::onnx_detect::{default_model_path, OnnxDetector};
    /// let a = OnnxDetector::shared(&default_model_path()).unwrap();
    /// let b = OnnxDetector::shared(&default_model_path()).unwrap();
    /// assert!(std::sync::Arc::ptr_eq(&a, &b));
    /// ```
    pub fn shared(path: &Path) -> Result<Arc<Self>, PerceptionError> {
        super::shared::shared(path, Self::load)
    }

    /// [`OnnxDetector::load`] with decoding parameters.
    pub fn load_with(path: &Path, params: OnnxParams) -> Result<Self, PerceptionError> {
        let bad = |message: String| PerceptionError::Onnx {
            path: path.to_path_buf(),
            message,
        };
        if !(params.threshold > 0.0 && params.threshold < 1.0) {
            return Err(bad(format!(
                "threshold {} outside (0, 1)",
                params.threshold
            )));
        }
        let bytes = std::fs::read(path).map_err(|e| PerceptionError::io(path, e))?;
        let model = onnx()
            .model_for_read(&mut bytes.as_slice())
            .map_err(|e| bad(format!("not a loadable ONNX model: {e:#}")))?;
        let inputs = model.inputs.len();
        let outputs = model.outputs.len();
        if inputs != 1 || outputs != 1 {
            return Err(bad(format!(
                "{inputs} inputs and {outputs} outputs; the detector needs one image input \
                 (1x3xHxW) and one objectness output"
            )));
        }
        let fact = model
            .input_fact(0)
            .map_err(|e| bad(format!("input: {e:#}")))?;
        let declared = fact.format_dt_shape();
        let rank_ok = fact.shape.rank().concretize().is_none_or(|r| r == 4);
        let dim_ok = |i: usize, want: i64| {
            fact.shape
                .dim(i)
                .and_then(|d| d.concretize())
                .and_then(|d| d.to_i64().ok())
                .is_none_or(|d| d == want)
        };
        if !(rank_ok && dim_ok(0, 1) && dim_ok(1, 3)) {
            return Err(bad(format!(
                "input is {declared}; the detector needs 1x3xHxW (one RGB image)"
            )));
        }
        let h = model.sym("height");
        let w = model.sym("width");
        let shape: TVec<TDim> = tvec![1.into(), 3.into(), h.into(), w.into()];
        let plan = model
            .with_input_fact(0, f32::fact(shape).into())
            .and_then(|m| m.into_optimized())
            .and_then(|m| m.into_runnable())
            .map_err(|e| {
                bad(format!(
                    "cannot run with a 1x3xHxW input ({declared}): {e:#}"
                ))
            })?;
        tracing::debug!(path = %path.display(), "ONNX detector loaded");
        Ok(OnnxDetector {
            path: path.to_path_buf(),
            plan,
            params,
        })
    }

    /// The model file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The decoding parameters.
    pub fn params(&self) -> OnnxParams {
        self.params
    }

    fn error(&self, message: String) -> PerceptionError {
        PerceptionError::Onnx {
            path: self.path.clone(),
            message,
        }
    }

    /// The objectness map at image resolution (row-major, `width x height` values in
    /// `[0, 1]`).
    pub fn objectness(&self, img: &RgbImage) -> Result<Vec<f32>, PerceptionError> {
        check_nonempty(img)?;
        let (w, h) = (img.width() as usize, img.height() as usize);
        let mut data = vec![0f32; 3 * w * h];
        for (i, p) in img.as_raw().chunks_exact(3).enumerate() {
            for c in 0..3 {
                data[c * w * h + i] = f32::from(p[c]) / 255.0;
            }
        }
        let input = Tensor::from_shape(&[1, 3, h, w], &data)
            .map_err(|e| self.error(format!("input tensor: {e:#}")))?;
        let out = self
            .plan
            .run(tvec![input.into_tvalue()])
            .map_err(|e| self.error(format!("inference on a {w}x{h} image: {e:#}")))?;
        let map = out
            .first()
            .ok_or_else(|| self.error("no output".into()))?
            .to_plain_array_view::<f32>()
            .map_err(|e| self.error(format!("output: {e:#}")))?;
        let shape = map.shape().to_vec();
        let (oh, ow) = match shape[..] {
            [1, 1, oh, ow] if oh > 0 && ow > 0 && oh <= h && ow <= w => (oh, ow),
            _ => {
                return Err(self.error(format!(
                    "output shape {shape:?} for a {w}x{h} image; the detector needs \
                     1x1xH'xW' with H' <= {h}, W' <= {w}"
                )))
            }
        };
        let flat: Vec<f32> = map.iter().copied().collect();
        // Nearest neighbour from the output grid back to the image.
        let xs: Vec<usize> = (0..w).map(|x| (x * ow / w).min(ow - 1)).collect();
        let mut full = Vec::with_capacity(w * h);
        for y in 0..h {
            let row = &flat[(y * oh / h).min(oh - 1) * ow..][..ow];
            full.extend(xs.iter().map(|&x| row[x]));
        }
        Ok(full)
    }

    /// The thresholded foreground mask at image resolution (row-major, `true` = product).
    pub fn foreground_mask(&self, img: &RgbImage) -> Result<Vec<bool>, PerceptionError> {
        let t = self.params.threshold;
        Ok(self.objectness(img)?.into_iter().map(|p| p >= t).collect())
    }

    /// Finds products, grouped in shelf rows (top first, each left to right), as
    /// [`super::localise::classical_detect`] does.
    pub fn detect(&self, img: &RgbImage) -> Result<Vec<Vec<BBox>>, PerceptionError> {
        let mask = self.foreground_mask(img)?;
        Ok(rows_from_mask(
            &mask,
            img.width() as usize,
            img.height() as usize,
            self.params.min_side,
        ))
    }
}
