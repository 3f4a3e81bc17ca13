//! The `ConceptEncoder` trait: product crops in, embeddings with named concept slices out.
//!
//! May depend on: (inside perception) error; external crates image, serde.

use std::path::Path;

use image::{imageops::FilterType, RgbImage};
use serde::{Deserialize, Serialize};

use super::error::PerceptionError;

/// Which part of a concept embedding an outlier rule looks at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Concept {
    /// Colour features only.
    #[default]
    Colour,
    /// Content (shape and texture) features only.
    Content,
    /// Both, each part scaled to unit L2 norm and concatenated.
    Both,
    /// Content at unit L2 norm concatenated with colour at [`MIXED_COLOUR_WEIGHT`] times unit
    /// norm (a pretrained content concept with a lighter colour concept).
    Mixed,
}

/// The weight of the colour part in [`Concept::Mixed`].
pub const MIXED_COLOUR_WEIGHT: f32 = 0.5;

impl Concept {
    /// All three, in table order.
    pub const ALL: [Concept; 3] = [Concept::Colour, Concept::Content, Concept::Both];

    /// Lower-case name (`colour`, `content`, `both`).
    pub fn name(self) -> &'static str {
        match self {
            Concept::Colour => "colour",
            Concept::Content => "content",
            Concept::Both => "both",
            Concept::Mixed => "mixed",
        }
    }
}

impl std::str::FromStr for Concept {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "colour" | "color" => Ok(Concept::Colour),
            "content" | "shape" => Ok(Concept::Content),
            "both" => Ok(Concept::Both),
            "mixed" => Ok(Concept::Mixed),
            _ => Err(format!(
                "unknown concept `{s}` (colour, content, both, mixed)"
            )),
        }
    }
}

/// One crop's embedding, split into its concept parts.
///
/// Encoders with an entangled latent (ViT-AE) put the same vector in both parts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConceptEmbedding {
    /// Colour features.
    pub colour: Vec<f32>,
    /// Content (shape/texture) features.
    pub content: Vec<f32>,
}

fn unit(v: &[f32]) -> impl Iterator<Item = f32> + '_ {
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    let s = if n > 0.0 { 1.0 / n } else { 0.0 };
    v.iter().map(move |x| x * s)
}

impl ConceptEmbedding {
    /// The features of one concept; `Both` is the concatenation of the unit-normalised parts
    /// (so neither part dominates by scale).
    pub fn slice(&self, concept: Concept) -> Vec<f32> {
        match concept {
            Concept::Colour => self.colour.clone(),
            Concept::Content => self.content.clone(),
            Concept::Both => {
                if self.colour == self.content {
                    return self.colour.clone();
                }
                unit(&self.colour).chain(unit(&self.content)).collect()
            }
            Concept::Mixed => unit(&self.content)
                .chain(unit(&self.colour).map(|x| x * MIXED_COLOUR_WEIGHT))
                .collect(),
        }
    }
}

/// Crops in, one [`ConceptEmbedding`] per crop out, in order.
///
/// A minimal encoder (the mean colour as the colour concept, the crop's aspect ratio as the
/// content), used through the trait as the rules use every encoder:
///
/// ```
/// use image::{Rgb, RgbImage};
/// use shelfbot::perception::{Concept, ConceptEmbedding, ConceptEncoder, PerceptionError};
///
/// struct MeanColour;
///
/// impl ConceptEncoder for MeanColour {
///     fn name(&self) -> &str {
///         "mean-colour"
///     }
///     fn encode(&self, crops: &[RgbImage]) -> Result<Vec<ConceptEmbedding>, PerceptionError> {
///         crops
///             .iter()
///             .map(|c| {
///                 shelfbot::perception::encoder::check_nonempty(c)?;
///                 let n = (c.width() * c.height()) as f32;
///                 let mut mean = [0f32; 3];
///                 for p in c.pixels() {
///                     for (m, v) in mean.iter_mut().zip(p.0) {
///                         *m += f32::from(v) / 255.0 / n;
///                     }
///                 }
///                 Ok(ConceptEmbedding {
///                     colour: mean.to_vec(),
///                     content: vec![c.width() as f32 / c.height() as f32],
///                 })
///             })
///             .collect()
///     }
/// }
///
/// let enc: Box<dyn ConceptEncoder> = Box::new(MeanColour);
/// let red = RgbImage::from_pixel(4, 8, Rgb([255, 0, 0]));
/// let e = enc.encode(&[red])?;
/// assert_eq!(e[0].slice(Concept::Colour), vec![1.0, 0.0, 0.0]);
/// assert_eq!(e[0].slice(Concept::Content), vec![0.5]);
/// assert_eq!(enc.input_size(), 64); // the default
/// assert!(enc.encode(&[RgbImage::new(0, 0)]).is_err());
/// # Ok::<(), PerceptionError>(())
/// ```
pub trait ConceptEncoder: Send + Sync {
    /// Short name for tables and logs, e.g. `colour-histogram`, `vit-cm-dwt`.
    fn name(&self) -> &str;
    /// The crop side the encoder works at (crops of another size are resized); callers that
    /// decode photos can decode straight to it.
    fn input_size(&self) -> u32 {
        64
    }
    /// Encodes a batch of crops. Empty crops are an error, never a panic.
    fn encode(&self, crops: &[RgbImage]) -> Result<Vec<ConceptEmbedding>, PerceptionError>;

    /// Encodes only what `concept` needs: an encoder may skip the other part (leaving it
    /// empty), e.g. the ViT-CM(-DWT) colour slice needs no content encoder. The default is
    /// [`ConceptEncoder::encode`]. `slice(concept)` of the result equals that of `encode`.
    fn encode_concept(
        &self,
        crops: &[RgbImage],
        concept: Concept,
    ) -> Result<Vec<ConceptEmbedding>, PerceptionError> {
        let _ = concept;
        self.encode(crops)
    }
}

/// Rejects an image without pixels.
pub fn check_nonempty(img: &RgbImage) -> Result<(), PerceptionError> {
    if img.width() == 0 || img.height() == 0 {
        return Err(PerceptionError::EmptyImage {
            width: img.width(),
            height: img.height(),
        });
    }
    Ok(())
}

/// Resizes a crop to `size` x `size` (aspect ratio is not kept: every product fills the input).
pub fn prepare_crop(img: &RgbImage, size: u32) -> Result<RgbImage, PerceptionError> {
    check_nonempty(img)?;
    if img.width() == size && img.height() == size {
        return Ok(img.clone());
    }
    Ok(image::imageops::resize(
        img,
        size,
        size,
        FilterType::Triangle,
    ))
}

/// Opens an image file as RGB, with the path in the error.
pub fn load_rgb(path: &Path) -> Result<RgbImage, PerceptionError> {
    let img = image::open(path).map_err(|e| PerceptionError::ImageRead {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let rgb = img.to_rgb8();
    if rgb.width() == 0 || rgb.height() == 0 {
        return Err(PerceptionError::EmptyImage {
            width: rgb.width(),
            height: rgb.height(),
        });
    }
    Ok(rgb)
}
