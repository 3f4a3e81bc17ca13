//! The product detector chosen by name at run time: `classical` or `onnx`.
//!
//! [`Detector`] is what `shelfbot run`, `shelfbot kb` and `shelfbot perception detect` take
//! from `--detector`. It exists in every build; the `onnx` choice needs the `onnx` cargo
//! feature and says so in its error when the feature is off, so a command line or a caller
//! does not change with the build.
//!
//! May depend on: (inside perception) error, localise, onnx_detect, shelf; external crates
//! image.

use std::path::{Path, PathBuf};

use image::RgbImage;

use super::error::PerceptionError;
use super::localise::{classical_detect, ClassicalParams};
use super::shelf::BBox;

/// Detector names, in the order `--detector` lists them.
pub const DETECTORS: &[&str] = &["classical", "onnx"];

/// A product detector: finds product boxes in a shelf image, grouped in shelf rows (top
/// first, each row left to right).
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
}

impl Detector {
    /// The detector called `name` (`classical` or `onnx`; `model` is the ONNX file for
    /// `onnx`). Errors: an unknown name, or `onnx` in a build without the `onnx` feature.
    pub fn from_name(name: &str, model: &Path) -> Result<Self, PerceptionError> {
        match name {
            "classical" => Ok(Detector::Classical),
            "onnx" if cfg!(feature = "onnx") => Ok(Detector::Onnx {
                model: model.to_path_buf(),
            }),
            "onnx" => Err(onnx_disabled()),
            other => Err(PerceptionError::Detector(format!(
                "unknown detector `{other}` ({})",
                DETECTORS.join(", ")
            ))),
        }
    }

    /// `classical` or `onnx`.
    pub fn name(&self) -> &'static str {
        match self {
            Detector::Classical => "classical",
            Detector::Onnx { .. } => "onnx",
        }
    }

    /// Checks that the detector can run before any image arrives: loads the ONNX model (into
    /// the cache [`Self::detect`] uses); nothing to do for `classical`.
    pub fn prepare(&self) -> Result<(), PerceptionError> {
        match self {
            Detector::Classical => Ok(()),
            #[cfg(feature = "onnx")]
            Detector::Onnx { model } => super::onnx_detect::OnnxDetector::shared(model).map(|_| ()),
            #[cfg(not(feature = "onnx"))]
            Detector::Onnx { .. } => Err(onnx_disabled()),
        }
    }

    /// Product boxes in shelf rows, top first, each row left to right.
    ///
    /// Errors: an empty image; for `onnx`, a model that cannot be loaded or run, or a build
    /// without the `onnx` feature.
    pub fn detect(&self, image: &RgbImage) -> Result<Vec<Vec<BBox>>, PerceptionError> {
        match self {
            Detector::Classical => classical_detect(image, &ClassicalParams::default()),
            #[cfg(feature = "onnx")]
            Detector::Onnx { model } => {
                super::onnx_detect::OnnxDetector::shared(model)?.detect(image)
            }
            #[cfg(not(feature = "onnx"))]
            Detector::Onnx { .. } => Err(onnx_disabled()),
        }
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
            let available = *name == "classical" || cfg!(feature = "onnx");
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
        assert!(e.contains("yolo") && e.contains("classical, onnx"), "{e}");
    }

    #[test]
    fn empty_image_is_an_error_for_every_detector() {
        let empty = RgbImage::new(0, 0);
        assert!(Detector::Classical.detect(&empty).is_err());
        let onnx = Detector::Onnx {
            model: PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models/detector.onnx")),
        };
        assert!(onnx.detect(&empty).is_err());
    }
}
