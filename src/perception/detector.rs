//! The product detectors behind one interface, [`ProductDetector`], and the detector chosen
//! by name at run time ([`Detector`]): `classical`, `onnx` or `centernet`.
//!
//! - `classical` ([`ClassicalParams`]): background subtraction and connected components, for
//!   rendered shelves (what `shelfbot run` uses: 100 % recall on its renderings).
//! - `onnx` (`onnx_detect::OnnxDetector`, feature `onnx`): a per-pixel objectness network
//!   trained on renderings.
//! - `centernet` ([`CenterNetDetector`]): the class-agnostic head on EfficientNet-Lite0
//!   trained on real photos (`perception detect`'s default).
//!
//! [`Detector`] exists in every build; the `onnx` choice needs the `onnx` cargo feature and
//! says so in its error when the feature is off, so a command line or a caller does not
//! change with the build. Loaded models are kept once per process and file version
//! ([`super::shared::shared`]).
//!
//! May depend on: (inside perception) centernet, error, localise, onnx_detect, shared, shelf;
//! external crates image.

use std::path::{Path, PathBuf};

use image::RgbImage;

pub use super::centernet::ScoredBox;
use super::centernet::{rows_from_boxes, CenterNetDetector};
use super::error::PerceptionError;
use super::localise::{classical_detect, ClassicalParams};
use super::shelf::BBox;

/// Detector names, in the order `--detector` lists them.
pub const DETECTORS: &[&str] = &["classical", "onnx", "centernet"];

/// What every product detector does: scored candidate boxes, and products in shelf rows.
///
/// ```
/// use shelfbot::perception::detector::ProductDetector;
/// use shelfbot::perception::localise::ClassicalParams;
/// use shelfbot::perception::{render_shelf, Appearance, RowSpec, ShelfSpec, SlotSpec};
/// let slots = (0..4)
///     .map(|i| SlotSpec {
///         item_id: format!("c{i}"),
///         appearance: Appearance::Procedural { group: "cereal".into(), colour: [200, 40, 30] },
///     })
///     .collect();
/// let shelf = render_shelf(&ShelfSpec::new(vec![RowSpec { slots }])).unwrap();
/// let det: &dyn ProductDetector = &ClassicalParams::default();
/// assert_eq!(det.name(), "classical");
/// assert_eq!(det.candidates(&shelf.image).unwrap().len(), 4);
/// assert_eq!(det.detect(&shelf.image).unwrap()[0].len(), 4);
/// ```
pub trait ProductDetector: Send + Sync {
    /// `classical`, `onnx` or `centernet`.
    fn name(&self) -> &str;

    /// Every candidate box with its score, highest first, in pixels of `image` (detectors
    /// without a score give 1 for each of their boxes). Errors: an empty image; for a model,
    /// one that cannot run.
    fn candidates(&self, image: &RgbImage) -> Result<Vec<ScoredBox>, PerceptionError>;

    /// The score from which a candidate is a detection.
    fn threshold(&self) -> f32 {
        0.5
    }

    /// Products in shelf rows, top first, each row left to right: by default the candidates
    /// at or above [`ProductDetector::threshold`] grouped by [`rows_from_boxes`].
    fn detect(&self, image: &RgbImage) -> Result<Vec<Vec<BBox>>, PerceptionError> {
        let t = self.threshold();
        Ok(rows_from_boxes(
            self.candidates(image)?
                .into_iter()
                .filter(|b| b.score >= t)
                .map(|b| b.bbox)
                .collect(),
        ))
    }
}

/// Boxes of a row-finding detector, each scored 1.
fn unscored(rows: Vec<Vec<BBox>>) -> Vec<ScoredBox> {
    rows.into_iter()
        .flatten()
        .map(|bbox| ScoredBox { bbox, score: 1.0 })
        .collect()
}

impl ProductDetector for ClassicalParams {
    fn name(&self) -> &str {
        "classical"
    }

    fn candidates(&self, image: &RgbImage) -> Result<Vec<ScoredBox>, PerceptionError> {
        Ok(unscored(classical_detect(image, self)?))
    }

    /// The classical rows (projection profile), not the centre clustering.
    fn detect(&self, image: &RgbImage) -> Result<Vec<Vec<BBox>>, PerceptionError> {
        classical_detect(image, self)
    }
}

#[cfg(feature = "onnx")]
impl ProductDetector for super::onnx_detect::OnnxDetector {
    fn name(&self) -> &str {
        "onnx"
    }

    fn candidates(&self, image: &RgbImage) -> Result<Vec<ScoredBox>, PerceptionError> {
        Ok(unscored(super::onnx_detect::OnnxDetector::detect(
            self, image,
        )?))
    }

    fn detect(&self, image: &RgbImage) -> Result<Vec<Vec<BBox>>, PerceptionError> {
        super::onnx_detect::OnnxDetector::detect(self, image)
    }
}

impl ProductDetector for CenterNetDetector {
    fn name(&self) -> &str {
        "centernet"
    }

    fn candidates(&self, image: &RgbImage) -> Result<Vec<ScoredBox>, PerceptionError> {
        CenterNetDetector::candidates(self, image)
    }

    fn threshold(&self) -> f32 {
        self.config().threshold
    }
}

/// A product detector chosen by name: finds product boxes in a shelf image, grouped in shelf
/// rows (top first, each row left to right).
///
/// ```
/// use shelfbot::perception::{render_shelf, Appearance, Detector, RowSpec, ShelfSpec, SlotSpec};
/// let slots = (0..5)
///     .map(|i| SlotSpec {
///         item_id: format!("c{i}"),
///         appearance: Appearance::Procedural { group: "cereal".into(), colour: [200, 40, 30] },
///     })
///     .collect();
/// let shelf = render_shelf(&ShelfSpec::new(vec![RowSpec { slots }])).unwrap();
/// let det = Detector::from_name("classical", "models/detector.onnx".as_ref()).unwrap();
/// assert_eq!(det.name(), "classical");
/// let rows = det.detect(&shelf.image).unwrap();
/// assert_eq!(rows[0].len(), 5);
/// // `onnx` needs the `onnx` feature; without it the error says how to get it
/// let onnx = Detector::from_name("onnx", "models/detector.onnx".as_ref());
/// assert_eq!(onnx.is_ok(), cfg!(feature = "onnx"));
/// let real = Detector::from_name("centernet", "models/product-detector.safetensors".as_ref());
/// assert_eq!(real.unwrap().name(), "centernet");
/// assert!(Detector::from_name("yolo", "x.onnx".as_ref()).is_err());
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Detector {
    /// Background subtraction and connected components ([`classical_detect`], default
    /// parameters).
    #[default]
    Classical,
    /// The ONNX objectness network in `model` (`onnx_detect::OnnxDetector`, feature `onnx`);
    /// the model is loaded once per process and file version.
    Onnx {
        /// The `.onnx` file.
        model: PathBuf,
    },
    /// The product detector for real photos ([`CenterNetDetector`]) with the head at `model`
    /// (e.g. [`CenterNetDetector::default_path`]); loaded once per process and file version.
    CenterNet {
        /// The head's `.safetensors` file (its `.json` config beside it).
        model: PathBuf,
    },
}

impl Detector {
    /// The detector called `name` (`classical`, `onnx` or `centernet`; `model` is the ONNX
    /// file for `onnx`, the head file for `centernet`). Errors: an unknown name, or `onnx` in
    /// a build without the `onnx` feature.
    pub fn from_name(name: &str, model: &Path) -> Result<Self, PerceptionError> {
        match name {
            "classical" => Ok(Detector::Classical),
            "onnx" if cfg!(feature = "onnx") => Ok(Detector::Onnx {
                model: model.to_path_buf(),
            }),
            "onnx" => Err(onnx_disabled()),
            "centernet" => Ok(Detector::CenterNet {
                model: model.to_path_buf(),
            }),
            other => Err(PerceptionError::Detector(format!(
                "unknown detector `{other}` ({})",
                DETECTORS.join(", ")
            ))),
        }
    }

    /// `classical`, `onnx` or `centernet`.
    pub fn name(&self) -> &'static str {
        match self {
            Detector::Classical => "classical",
            Detector::Onnx { .. } => "onnx",
            Detector::CenterNet { .. } => "centernet",
        }
    }

    /// The loaded detector behind the name (models loaded once per process and file
    /// version). Errors: a model that cannot be loaded; `onnx` without the `onnx` feature.
    pub fn load(&self) -> Result<std::sync::Arc<dyn ProductDetector>, PerceptionError> {
        match self {
            Detector::Classical => Ok(std::sync::Arc::new(ClassicalParams::default())),
            #[cfg(feature = "onnx")]
            Detector::Onnx { model } => Ok(super::onnx_detect::OnnxDetector::shared(model)?),
            #[cfg(not(feature = "onnx"))]
            Detector::Onnx { .. } => Err(onnx_disabled()),
            Detector::CenterNet { model } => {
                Ok(super::shared::shared(model, CenterNetDetector::load)?)
            }
        }
    }

    /// Checks that the detector can run before any image arrives: loads its model (into the
    /// cache [`Self::detect`] uses); nothing to do for `classical`.
    pub fn prepare(&self) -> Result<(), PerceptionError> {
        self.load().map(|_| ())
    }

    /// Product boxes in shelf rows, top first, each row left to right.
    ///
    /// Errors: an empty image; for a model, one that cannot be loaded or run; `onnx` in a
    /// build without the `onnx` feature.
    pub fn detect(&self, image: &RgbImage) -> Result<Vec<Vec<BBox>>, PerceptionError> {
        self.load()?.detect(image)
    }
}

/// The error for `onnx` in a build without the `onnx` feature.
pub(crate) fn onnx_disabled() -> PerceptionError {
    PerceptionError::Detector(
        "`onnx` needs the `onnx` feature, and this shelfbot was built without it \
         (build with `cargo build --release --features onnx`)"
            .into(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for name in DETECTORS {
            let available = *name != "onnx" || cfg!(feature = "onnx");
            match Detector::from_name(name, Path::new("models/detector.onnx")) {
                Ok(d) => {
                    assert!(available, "{name}");
                    assert_eq!(d.name(), *name);
                }
                Err(e) => {
                    assert!(!available, "{name}: {e}");
                    assert!(e.to_string().contains("--features onnx"), "{e}");
                }
            }
        }
        let e = Detector::from_name("yolo", Path::new("x"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("yolo") && e.contains("classical, onnx, centernet"),
            "{e}"
        );
    }

    #[test]
    fn empty_image_is_an_error_for_every_detector() {
        let empty = RgbImage::new(0, 0);
        assert!(Detector::Classical.detect(&empty).is_err());
        let onnx = Detector::Onnx {
            model: PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models/detector.onnx")),
        };
        assert!(onnx.detect(&empty).is_err());
        let real = Detector::CenterNet {
            model: CenterNetDetector::default_path(),
        };
        assert!(real.detect(&empty).is_err());
    }
}
