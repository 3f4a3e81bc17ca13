//! Haar level-1 2-D discrete wavelet transform, forward and inverse, exact to rounding.
//!
//! For each 2x2 block `[[a, b], [c, d]]` (row-major, `a` top-left):
//!
//! | band | PyWavelets `dwt2` name | value |
//! |------|------------------------|-------|
//! | LL   | `cA` (approximation)   | `(a + b + c + d) / 2` |
//! | LH   | `cH` (horizontal detail) | `(a + b - c - d) / 2` |
//! | HL   | `cV` (vertical detail) | `(a - b + c - d) / 2` |
//! | HH   | `cD` (diagonal detail) | `(a - b - c + d) / 2` |
//!
//! The band names follow `pytorch_wavelets` (the IDWT module the paper cites), whose
//! `(LH, HL, HH)` order is PyWavelets' `(cH, cV, cD)`. The transform is orthonormal, so an L2
//! loss on the image equals the L2 loss on the bands. Values are checked against PyWavelets in
//! `tests/perception_dwt.rs` (fixture written by `scripts/perception_dwt_fixture.py`).
//!
//! May depend on: (inside perception) error; external crates none.

use super::error::PerceptionError;

/// The four level-1 bands of a `2h x 2w` image, each `h x w`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct HaarBands {
    /// Band width (half the image width).
    pub width: usize,
    /// Band height (half the image height).
    pub height: usize,
    /// Approximation (PyWavelets `cA`).
    pub ll: Vec<f32>,
    /// Horizontal detail (PyWavelets `cH`).
    pub lh: Vec<f32>,
    /// Vertical detail (PyWavelets `cV`).
    pub hl: Vec<f32>,
    /// Diagonal detail (PyWavelets `cD`).
    pub hh: Vec<f32>,
}

/// Forward transform of a row-major `height x width` image; both sides must be even and
/// positive.
pub fn haar_dwt2(x: &[f32], width: usize, height: usize) -> Result<HaarBands, PerceptionError> {
    if width == 0 || height == 0 || !width.is_multiple_of(2) || !height.is_multiple_of(2) {
        return Err(PerceptionError::Model(format!(
            "Haar DWT needs even, positive sides, got {width}x{height}"
        )));
    }
    if x.len() != width * height {
        return Err(PerceptionError::Model(format!(
            "Haar DWT: {} values for a {width}x{height} image",
            x.len()
        )));
    }
    let (bw, bh) = (width / 2, height / 2);
    let mut b = HaarBands {
        width: bw,
        height: bh,
        ll: vec![0.0; bw * bh],
        lh: vec![0.0; bw * bh],
        hl: vec![0.0; bw * bh],
        hh: vec![0.0; bw * bh],
    };
    for i in 0..bh {
        for j in 0..bw {
            let a = x[(2 * i) * width + 2 * j];
            let bb = x[(2 * i) * width + 2 * j + 1];
            let c = x[(2 * i + 1) * width + 2 * j];
            let d = x[(2 * i + 1) * width + 2 * j + 1];
            let k = i * bw + j;
            b.ll[k] = 0.5 * (a + bb + c + d);
            b.lh[k] = 0.5 * (a + bb - c - d);
            b.hl[k] = 0.5 * (a - bb + c - d);
            b.hh[k] = 0.5 * (a - bb - c + d);
        }
    }
    Ok(b)
}

/// Inverse transform: the `2h x 2w` image, row-major.
pub fn haar_idwt2(b: &HaarBands) -> Result<Vec<f32>, PerceptionError> {
    let n = b.width * b.height;
    if [b.ll.len(), b.lh.len(), b.hl.len(), b.hh.len()]
        .iter()
        .any(|&l| l != n)
    {
        return Err(PerceptionError::Model(
            "Haar IDWT: bands of different sizes".into(),
        ));
    }
    let w = 2 * b.width;
    let mut x = vec![0.0; 4 * n];
    for i in 0..b.height {
        for j in 0..b.width {
            let k = i * b.width + j;
            let (ll, lh, hl, hh) = (b.ll[k], b.lh[k], b.hl[k], b.hh[k]);
            x[(2 * i) * w + 2 * j] = 0.5 * (ll + lh + hl + hh);
            x[(2 * i) * w + 2 * j + 1] = 0.5 * (ll + lh - hl - hh);
            x[(2 * i + 1) * w + 2 * j] = 0.5 * (ll - lh + hl - hh);
            x[(2 * i + 1) * w + 2 * j + 1] = 0.5 * (ll - lh - hl + hh);
        }
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_reconstructs_exactly_and_odd_sides_are_errors() {
        let x: Vec<f32> = (0..48)
            .map(|i| ((i * 37) % 11) as f32 / 7.0 - 0.5)
            .collect();
        let b = haar_dwt2(&x, 8, 6).unwrap();
        let y = haar_idwt2(&b).unwrap();
        let err = x
            .iter()
            .zip(&y)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f32::max);
        assert!(err < 1e-6, "max error {err}");
        assert!(haar_dwt2(&x, 7, 6).is_err());
        assert!(haar_dwt2(&x[..10], 8, 6).is_err());
    }
}
