//! The no-training baseline: colour histogram (colour) and gradient-orientation histogram
//! (content).

use image::RgbImage;

use super::encoder::{prepare_crop, ConceptEmbedding, ConceptEncoder};
use super::error::PerceptionError;

/// Colour: `bins` bins per RGB channel, each channel's histogram normalised to sum 1.
/// Content: a 4x4-cell, 9-orientation histogram of gray-level gradients (HOG-like, no block
/// normalisation), L2-normalised, on the crop resized to 64x64.
#[derive(Debug, Clone)]
pub struct ColourHistogram {
    /// Bins per channel (16 in the baseline).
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

impl ConceptEncoder for ColourHistogram {
    fn name(&self) -> &str {
        "colour-histogram"
    }

    fn encode(&self, crops: &[RgbImage]) -> Result<Vec<ConceptEmbedding>, PerceptionError> {
        crops
            .iter()
            .map(|c| {
                let small = prepare_crop(c, 64)?;
                Ok(ConceptEmbedding {
                    colour: self.colour(&small),
                    content: Self::content(&small),
                })
            })
            .collect()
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
}
