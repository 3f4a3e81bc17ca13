//! The perception error type.
//!
//! May depend on: (inside perception) outlier; external crates thiserror.

use std::path::PathBuf;
use thiserror::Error;

use super::outlier::OutlierError;

/// Everything that can go wrong in perception, with enough context to act on it.
#[derive(Debug, Error)]
pub enum PerceptionError {
    /// An image file could not be opened or decoded.
    #[error("cannot read image {path}: {message}")]
    ImageRead {
        /// The file.
        path: PathBuf,
        /// What the decoder said.
        message: String,
    },
    /// An image with no pixels.
    #[error("empty image ({width}x{height}): nothing to look at")]
    EmptyImage {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
    },
    /// A box that does not lie inside the image or has no area.
    #[error("box {index} ({x},{y},{w}x{h}) is empty or outside the {width}x{height} image")]
    BadBox {
        /// Index of the box in its row.
        index: usize,
        /// Left.
        x: u32,
        /// Top.
        y: u32,
        /// Width.
        w: u32,
        /// Height.
        h: u32,
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
    },
    /// A malformed dataset (list file, classes.csv, missing class).
    #[error("dataset: {0}")]
    Dataset(String),
    /// A shelf specification that cannot be rendered.
    #[error("shelf spec: {0}")]
    Spec(String),
    /// Model construction, weights or shapes.
    #[error("model: {0}")]
    Model(String),
    /// An ONNX detector model that cannot be loaded or run (bad file, wrong input or output
    /// shape, inference failure).
    #[error("ONNX detector {path}: {message}")]
    Onnx {
        /// The model file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// A product detector that cannot be had (unknown name, or a feature this build lacks).
    #[error("detector: {0}")]
    Detector(String),
    /// An outlier rule could not judge a row.
    #[error(transparent)]
    Outlier(#[from] OutlierError),
    /// File I/O.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
}

impl PerceptionError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        PerceptionError::Io {
            path: path.into(),
            source,
        }
    }
}
