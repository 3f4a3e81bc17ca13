//! The no-training baselines: colour histograms (colour) and a gradient-orientation histogram
//! (content).
//!
//! - [`ColourHistogram`] (`colour-histogram`): one histogram per RGB channel, the issue's
//!   baseline.
//! - [`JointHistogram`] (`joint-histogram`): one histogram over RGB cells (8 x 8 x 8 by
//!   default), stored as the square roots of the bin fractions, so that the Euclidean distance
//!   of two embeddings is the Hellinger distance of their histograms (times sqrt 2).
//!
//! May depend on: (inside perception) encoder, error; external crates image.

use image::RgbImage;

use super::encoder::{prepare_crop, ConceptEmbedding, ConceptEncoder};
use super::error::PerceptionError;

/// Colour: `bins` bins per RGB channel, each channel's histogram normalised to sum 1.
/// Content: a 4x4-cell, 9-orientation histogram of gray-level gradients (HOG-like, no block
/// normalisation), L2-normalised, on the crop resized to 64x64.
#[derive(Debug, Clone)]
pub struct ColourHistogram {
    /// Bins per channel (16 in the issue's baseline).
    pub bins: usize,
}

impl Default for ColourHistogram {
    fn default() -> Self {
        ColourHistogram { bins: 16 }
    }
}

impl ColourHistogram {
    fn colour(&self, img: &RgbImage) -> Vec<f32> {
        let bins = self.bins.max(1);
        let mut h = vec![0f32; 3 * bins];
        for p in img.pixels() {
            for c in 0..3 {
                let b = (usize::from(p.0[c]) * bins) / 256;
                h[c * bins + b] += 1.0;
            }
        }
        let n = (img.width() * img.height()) as f32;
        h.iter_mut().for_each(|x| *x /= n);
        h
    }

    /// The content part both histogram encoders share.
    fn content(img: &RgbImage) -> Vec<f32> {
        const CELLS: usize = 4;
        const ORI: usize = 9;
        let (w, h) = (img.width() as usize, img.height() as usize);
        let gray: Vec<f32> = img
            .pixels()
            .map(|p| {
                0.299 * f32::from(p.0[0]) + 0.587 * f32::from(p.0[1]) + 0.114 * f32::from(p.0[2])
            })
            .collect();
        let mut hist = vec![0f32; CELLS * CELLS * ORI];
        for y in 1..h.saturating_sub(1) {
            for x in 1..w.saturating_sub(1) {
                let gx = gray[y * w + x + 1] - gray[y * w + x - 1];
                let gy = gray[(y + 1) * w + x] - gray[(y - 1) * w + x];
                let mag = (gx * gx + gy * gy).sqrt();
                if mag == 0.0 {
                    continue;
                }
                // Unsigned orientation in [0, pi).
                let mut a = gy.atan2(gx);
                if a < 0.0 {
                    a += std::f32::consts::PI;
                }
                let o = ((a / std::f32::consts::PI * ORI as f32) as usize).min(ORI - 1);
                let cy = (y * CELLS / h).min(CELLS - 1);
                let cx = (x * CELLS / w).min(CELLS - 1);
                hist[(cy * CELLS + cx) * ORI + o] += mag;
            }
        }
        let n = hist.iter().map(|x| x * x).sum::<f32>().sqrt();
        if n > 0.0 {
            hist.iter_mut().for_each(|x| *x /= n);
        }
        hist
    }
}

/// Both histogram encoders: each crop resized to 64x64, `colour` of it, and the shared
/// gradient-orientation content.
fn encode_with(
    crops: &[RgbImage],
    colour: impl Fn(&RgbImage) -> Vec<f32>,
) -> Result<Vec<ConceptEmbedding>, PerceptionError> {
    crops
        .iter()
        .map(|c| {
            let small = prepare_crop(c, 64)?;
            Ok(ConceptEmbedding {
                colour: colour(&small),
                content: ColourHistogram::content(&small),
            })
        })
        .collect()
}

impl ConceptEncoder for ColourHistogram {
    fn name(&self) -> &str {
        "colour-histogram"
    }

    fn encode(&self, crops: &[RgbImage]) -> Result<Vec<ConceptEmbedding>, PerceptionError> {
        encode_with(crops, |c| self.colour(c))
    }
}

/// Colour: the joint histogram of RGB cells, `bins` per channel (`bins^3` values), each the
/// square root of the fraction of the crop's pixels in that cell (unit L2 norm, so the
/// Euclidean distance is the Hellinger distance up to a factor sqrt 2). Content: as
/// [`ColourHistogram`]. Crops are resized to 64x64 first. No training.
///
/// A joint histogram keeps which colours occur together (a red-and-white label is not a pink
/// one); the per-channel histogram does not.
///
/// ```
/// use image::{Rgb, RgbImage};
/// use shelfbot::perception::{ConceptEncoder, JointHistogram};
/// let red = RgbImage::from_pixel(10, 10, Rgb([220, 10, 10]));
/// let e = JointHistogram::default().encode(&[red]).unwrap();
/// assert_eq!(e[0].colour.len(), 512);
/// // one cell holds every pixel: sqrt(1) = 1, all others 0
/// assert_eq!(e[0].colour.iter().filter(|&&v| v == 1.0).count(), 1);
/// assert_eq!(e[0].colour.iter().sum::<f32>(), 1.0);
/// ```
#[derive(Debug, Clone)]
pub struct JointHistogram {
    /// Cells per channel (8: 512 cells).
    pub bins: usize,
}

impl Default for JointHistogram {
    fn default() -> Self {
        JointHistogram { bins: 8 }
    }
}

impl JointHistogram {
    /// The colour slice of one crop alone (resized to 64x64 first, as in `encode`), without
    /// the content histogram.
    pub fn colour_of(&self, crop: &RgbImage) -> Result<Vec<f32>, PerceptionError> {
        Ok(self.colour(&prepare_crop(crop, 64)?))
    }

    fn colour(&self, img: &RgbImage) -> Vec<f32> {
        let bins = self.bins.clamp(1, 32);
        let mut h = vec![0f32; bins * bins * bins];
        for p in img.pixels() {
            let cell = |c: usize| (usize::from(p.0[c]) * bins) / 256;
            h[(cell(0) * bins + cell(1)) * bins + cell(2)] += 1.0;
        }
        let n = (img.width() * img.height()) as f32;
        h.iter_mut().for_each(|x| *x = (*x / n).sqrt());
        h
    }
}

impl ConceptEncoder for JointHistogram {
    fn name(&self) -> &str {
        "joint-histogram"
    }

    fn encode(&self, crops: &[RgbImage]) -> Result<Vec<ConceptEmbedding>, PerceptionError> {
        encode_with(crops, |c| self.colour(c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::encoder::Concept;
    use image::Rgb;

    #[test]
    fn histogram_separates_colours_and_rejects_empty() {
        let red = RgbImage::from_pixel(20, 30, Rgb([220, 10, 10]));
        let red2 = RgbImage::from_pixel(25, 30, Rgb([215, 12, 8]));
        let blue = RgbImage::from_pixel(20, 30, Rgb([10, 10, 220]));
        let e = ColourHistogram::default()
            .encode(&[red, red2, blue])
            .unwrap();
        assert_eq!(e[0].colour.len(), 48);
        let d = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f32>();
        assert!(d(&e[0].colour, &e[1].colour) < 1e-6);
        assert!(d(&e[0].colour, &e[2].colour) > 1.9);
        assert_eq!(e[0].slice(Concept::Both).len(), 48 + 144);
        let empty = RgbImage::new(0, 5);
        assert!(matches!(
            ColourHistogram::default().encode(&[empty]),
            Err(PerceptionError::EmptyImage { .. })
        ));
    }

    /// Two crops with the same per-channel histograms but different colour pairs: the
    /// per-channel histogram cannot tell them apart, the joint one can.
    #[test]
    fn joint_histogram_keeps_colour_pairs_and_is_hellinger() {
        let halves = |a: [u8; 3], b: [u8; 3]| {
            RgbImage::from_fn(64, 64, |x, _| Rgb(if x < 32 { a } else { b }))
        };
        // red + blue against magenta + black: R, G and B each take the same two values
        let rb = halves([220, 0, 0], [0, 0, 220]);
        let mk = halves([220, 0, 220], [0, 0, 0]);
        let marginal = ColourHistogram::default()
            .encode(&[rb.clone(), mk.clone()])
            .unwrap();
        assert_eq!(marginal[0].colour, marginal[1].colour);
        let joint = JointHistogram::default().encode(&[rb, mk]).unwrap();
        let (a, b) = (&joint[0].colour, &joint[1].colour);
        for v in [a, b] {
            let norm: f32 = v.iter().map(|x| x * x).sum();
            assert!((norm - 1.0).abs() < 1e-6, "unit norm, got {norm}");
        }
        // disjoint cells: Hellinger distance 1, Euclidean sqrt 2
        let d: f32 = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f32>()
            .sqrt();
        assert!((d - 2f32.sqrt()).abs() < 1e-6, "{d}");
        assert!(matches!(
            JointHistogram::default().encode(&[RgbImage::new(3, 0)]),
            Err(PerceptionError::EmptyImage { .. })
        ));
    }
}
