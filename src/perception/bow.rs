//! Soft bag-of-words pooling of the ViT-CM colour tokens: shelfbot's extension of Co-AD.
//!
//! The paper's colour slice is one vector per crop; ours was the mean of the 16 patch tokens
//! `[f_R, f_G, f_B]`. A mean keeps the average colour and loses which colours occur, so two
//! packages with the same average look alike. The pooled slice here keeps the distribution:
//!
//! 1. A **codebook** of `k` colour words is fitted without labels: k-means (k-means++ seeding,
//!    Lloyd iterations) on the colour tokens of the training photos ([`ColourCodebook::fit`],
//!    `shelfbot perception codebook`).
//! 2. Each token of a crop is softly assigned to the words, with weights proportional to
//!    `exp(-(d_j^2 - min_i d_i^2) / T)`, where `d_j` is the token's distance to word `j` and the
//!    temperature `T` is `tau` times the median squared token-word distance on the training
//!    tokens.
//! 3. The crop's colour slice is the square root of the mean assignment over its tokens
//!    (unit L2 norm; Euclidean distance = Hellinger distance of the word histograms times
//!    sqrt 2).
//!
//! [`BowEncoder`] wraps a [`VitEncoder`] and a codebook as the encoders `vit-cm-bow` and
//! `vit-cm-dwt-bow` (content slice unchanged).
//!
//! May depend on: (inside perception) encoder, error, vit; external crates image, rand,
//! rand_pcg, serde, serde_json.

use std::path::{Path, PathBuf};

use image::RgbImage;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

use super::encoder::{Concept, ConceptEmbedding, ConceptEncoder};
use super::error::PerceptionError;
use super::vit::VitEncoder;

/// The codebook file of a model: `models/vit-cm.codebook.json` for `vit-cm`.
pub fn codebook_path(models: &Path, model: &str) -> PathBuf {
    models.join(format!("{model}.codebook.json"))
}

/// Colour words and the temperature of the soft assignment.
///
/// ```
/// use shelfbot::perception::bow::ColourCodebook;
/// // 2-d tokens around two colours
/// let tokens: Vec<f32> = (0..40)
///     .flat_map(|i| if i % 2 == 0 { [0.0, 0.1 * (i % 3) as f32] } else { [5.0, 5.0] })
///     .collect();
/// let cb = ColourCodebook::fit(&tokens, 2, 2, 0.1, 7).unwrap();
/// assert_eq!(cb.k(), 2);
/// // a crop whose four tokens are all near one word
/// let pooled = cb.pool(&[5.0, 5.0, 5.1, 4.9, 5.0, 5.0, 4.9, 5.1]).unwrap();
/// assert_eq!(pooled.len(), 2);
/// assert!(pooled.iter().any(|&v| v > 0.99));
/// let norm: f32 = pooled.iter().map(|v| v * v).sum();
/// assert!((norm - 1.0).abs() < 1e-5);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ColourCodebook {
    /// The model whose colour tokens were clustered (`vit-cm`, `vit-cm-dwt`); informative.
    pub model: String,
    /// Token dimension.
    pub dim: usize,
    /// `k x dim` word centres, row-major.
    pub centres: Vec<f32>,
    /// `tau`: the temperature relative to the median squared token-word distance.
    pub tau: f32,
    /// The median squared distance between a training token and a word.
    pub median_sq_dist: f32,
}

/// k-means++ seeding, then Lloyd iterations until no point changes word (at most `iters`).
/// `points` holds `n x dim` values. A word that loses all its points restarts at the point
/// farthest from its word. Returns the `k x dim` centres and the number of iterations run.
fn kmeans(points: &[f32], dim: usize, k: usize, iters: usize, seed: u64) -> (Vec<f32>, usize) {
    let n = points.len() / dim;
    let row = |i: usize| &points[i * dim..(i + 1) * dim];
    let sq = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f32>();
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut centres: Vec<f32> = row(rng.random_range(0..n)).to_vec();
    let mut best: Vec<f32> = (0..n).map(|i| sq(row(i), &centres[..dim])).collect();
    while centres.len() < k * dim {
        let total: f64 = best.iter().map(|&d| f64::from(d)).sum();
        let pick = if total > 0.0 {
            let mut r = rng.random_range(0.0..total);
            let mut pick = n - 1;
            for (i, &d) in best.iter().enumerate() {
                r -= f64::from(d);
                if r <= 0.0 {
                    pick = i;
                    break;
                }
            }
            pick
        } else {
            rng.random_range(0..n)
        };
        let c = row(pick).to_vec();
        for (i, b) in best.iter_mut().enumerate() {
            *b = b.min(sq(row(i), &c));
        }
        centres.extend(c);
    }
    let mut assign = vec![usize::MAX; n];
    let mut rounds = 0;
    for _ in 0..iters {
        rounds += 1;
        let mut changed = false;
        let mut dist = vec![0f32; n];
        for (i, (a, di)) in assign.iter_mut().zip(dist.iter_mut()).enumerate() {
            let (j, d) = (0..k)
                .map(|j| (j, sq(row(i), &centres[j * dim..(j + 1) * dim])))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap_or((0, 0.0));
            changed |= *a != j;
            *a = j;
            *di = d;
        }
        if !changed {
            break;
        }
        let mut sums = vec![0f64; k * dim];
        let mut counts = vec![0usize; k];
        for (i, &j) in assign.iter().enumerate() {
            counts[j] += 1;
            for (s, &x) in sums[j * dim..(j + 1) * dim].iter_mut().zip(row(i)) {
                *s += f64::from(x);
            }
        }
        for j in 0..k {
            if counts[j] == 0 {
                let far = (0..n)
                    .max_by(|&a, &b| dist[a].total_cmp(&dist[b]))
                    .unwrap_or(0);
                centres[j * dim..(j + 1) * dim].copy_from_slice(row(far));
                dist[far] = 0.0;
                continue;
            }
            for (c, s) in centres[j * dim..(j + 1) * dim]
                .iter_mut()
                .zip(&sums[j * dim..(j + 1) * dim])
            {
                *c = (*s / counts[j] as f64) as f32;
            }
        }
    }
    (centres, rounds)
}

impl ColourCodebook {
    /// Fits `k` words to `tokens` (`n x dim` values, `n >= k`) by k-means with `seed`, and
    /// the temperature `tau x` the median squared token-word distance.
    ///
    /// Errors: no tokens, `dim` or `k` zero, fewer tokens than words, a non-finite value,
    /// `tau` not positive.
    pub fn fit(
        tokens: &[f32],
        dim: usize,
        k: usize,
        tau: f32,
        seed: u64,
    ) -> Result<Self, PerceptionError> {
        let bad = |m: String| Err(PerceptionError::Model(format!("colour codebook: {m}")));
        if dim == 0 || k == 0 || !tokens.len().is_multiple_of(dim) {
            return bad(format!(
                "{} values are not whole tokens of dimension {dim} (k = {k})",
                tokens.len()
            ));
        }
        let n = tokens.len() / dim;
        if n < k {
            return bad(format!("{n} tokens for {k} words"));
        }
        if !(tau.is_finite() && tau > 0.0) {
            return bad(format!("tau {tau} must be a positive number"));
        }
        if tokens.iter().any(|v| !v.is_finite()) {
            return bad("a token value is not finite".into());
        }
        let (centres, _) = kmeans(tokens, dim, k, 100, seed);
        let mut d: Vec<f32> = tokens
            .chunks_exact(dim)
            .flat_map(|t| {
                centres
                    .chunks_exact(dim)
                    .map(move |c| t.iter().zip(c).map(|(x, y)| (x - y) * (x - y)).sum())
            })
            .collect();
        let mid = d.len() / 2;
        let (_, median, _) = d.select_nth_unstable_by(mid, f32::total_cmp);
        let median_sq_dist = if *median > 0.0 { *median } else { 1.0 };
        Ok(ColourCodebook {
            model: String::new(),
            dim,
            centres,
            tau,
            median_sq_dist,
        })
    }

    /// Number of words.
    pub fn k(&self) -> usize {
        self.centres.len() / self.dim.max(1)
    }

    fn check(&self) -> Result<(), String> {
        if self.dim == 0 || self.centres.is_empty() || !self.centres.len().is_multiple_of(self.dim)
        {
            return Err(format!(
                "{} centre values are not whole words of dimension {}",
                self.centres.len(),
                self.dim
            ));
        }
        let positive = |v: f32| v.is_finite() && v > 0.0;
        if !positive(self.tau) || !positive(self.median_sq_dist) {
            return Err(format!(
                "temperature tau {} x {} must be positive",
                self.tau, self.median_sq_dist
            ));
        }
        if self.centres.iter().any(|v| !v.is_finite()) {
            return Err("a centre value is not finite".into());
        }
        Ok(())
    }

    /// Pools one crop's tokens (`n x dim` values, `n >= 1`) to the square roots of its mean
    /// soft word assignment (`k` values, unit L2 norm).
    pub fn pool(&self, tokens: &[f32]) -> Result<Vec<f32>, PerceptionError> {
        let dim = self.dim;
        if dim == 0 || tokens.is_empty() || !tokens.len().is_multiple_of(dim) {
            return Err(PerceptionError::Model(format!(
                "colour codebook: {} values are not tokens of dimension {dim}",
                tokens.len()
            )));
        }
        let k = self.k();
        let temp = self.tau * self.median_sq_dist;
        let mut hist = vec![0f32; k];
        let mut d = vec![0f32; k];
        let n = tokens.len() / dim;
        for t in tokens.chunks_exact(dim) {
            for (dj, c) in d.iter_mut().zip(self.centres.chunks_exact(dim)) {
                *dj = t.iter().zip(c).map(|(x, y)| (x - y) * (x - y)).sum();
            }
            let m = d.iter().copied().fold(f32::INFINITY, f32::min);
            // the distances become the weights in place (no allocation per token)
            d.iter_mut().for_each(|dj| *dj = (-(*dj - m) / temp).exp());
            let total: f32 = d.iter().sum();
            for (h, wj) in hist.iter_mut().zip(&d) {
                *h += wj / total;
            }
        }
        Ok(hist.into_iter().map(|h| (h / n as f32).sqrt()).collect())
    }

    /// Reads a codebook written by [`ColourCodebook::save`]. Errors name the file (and the
    /// line and column of a JSON error).
    pub fn load(path: &Path) -> Result<Self, PerceptionError> {
        let text = std::fs::read_to_string(path).map_err(|e| PerceptionError::io(path, e))?;
        let cb: ColourCodebook = serde_json::from_str(&text).map_err(|e| {
            PerceptionError::Model(format!("colour codebook {}: {e}", path.display()))
        })?;
        cb.check().map_err(|m| {
            PerceptionError::Model(format!("colour codebook {}: {m}", path.display()))
        })?;
        Ok(cb)
    }

    /// Writes the codebook as JSON.
    pub fn save(&self, path: &Path) -> Result<(), PerceptionError> {
        let json =
            serde_json::to_string(self).map_err(|e| PerceptionError::Model(e.to_string()))?;
        std::fs::write(path, json).map_err(|e| PerceptionError::io(path, e))
    }
}

/// A ViT-CM(-DWT) whose colour slice is the soft bag of colour words ([`ColourCodebook`]);
/// the content slice is the ViT's.
#[derive(Debug)]
pub struct BowEncoder {
    vit: VitEncoder,
    codebook: ColourCodebook,
    name: String,
}

impl BowEncoder {
    /// Combines a ViT-CM(-DWT) and a codebook of its colour tokens. Errors: a ViT-AE (no
    /// colour tokens), or a codebook of another token dimension.
    pub fn new(vit: VitEncoder, codebook: ColourCodebook) -> Result<Self, PerceptionError> {
        let cfg = &vit.model().config;
        if cfg.kind == super::vit::ModelKind::VitAe {
            return Err(PerceptionError::Model(
                "vit-ae has no colour tokens to pool".into(),
            ));
        }
        let dim = 3 * cfg.dim / 2;
        if codebook.dim != dim {
            return Err(PerceptionError::Model(format!(
                "colour codebook of dimension {} for {} colour tokens of dimension {dim}",
                codebook.dim,
                cfg.kind.name()
            )));
        }
        let name = format!("{}-bow", cfg.kind.name());
        Ok(BowEncoder {
            vit,
            codebook,
            name,
        })
    }

    /// Loads `models/<model>.safetensors` and `models/<model>.codebook.json`.
    pub fn load(models: &Path, model: &str) -> Result<Self, PerceptionError> {
        let vit = VitEncoder::load(&models.join(format!("{model}.safetensors")))?;
        Self::new(vit, ColourCodebook::load(&codebook_path(models, model))?)
    }

    /// The codebook.
    pub fn codebook(&self) -> &ColourCodebook {
        &self.codebook
    }
}

impl ConceptEncoder for BowEncoder {
    fn name(&self) -> &str {
        &self.name
    }

    fn encode(&self, crops: &[RgbImage]) -> Result<Vec<ConceptEmbedding>, PerceptionError> {
        self.vit
            .encode_tokens(crops)?
            .into_iter()
            .map(|(content, tokens)| {
                Ok(ConceptEmbedding {
                    colour: self.codebook.pool(&tokens)?,
                    content,
                })
            })
            .collect()
    }

    /// For [`Concept::Colour`], runs only the colour path of the ViT.
    fn encode_concept(
        &self,
        crops: &[RgbImage],
        concept: Concept,
    ) -> Result<Vec<ConceptEmbedding>, PerceptionError> {
        if concept != Concept::Colour {
            return self.encode(crops);
        }
        self.vit
            .colour_tokens(crops)?
            .iter()
            .map(|t| {
                Ok(ConceptEmbedding {
                    colour: self.codebook.pool(t)?,
                    content: Vec::new(),
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blobs() -> Vec<f32> {
        // three well-separated 3-d blobs of 30 points each
        let mut rng = Pcg64::seed_from_u64(3);
        let centres = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 10.0]];
        (0..90)
            .flat_map(|i| {
                let c = centres[i % 3];
                let noise: [f32; 3] = [
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                ];
                [c[0] + noise[0], c[1] + noise[1], c[2] + noise[2]]
            })
            .collect()
    }

    #[test]
    fn kmeans_finds_separated_blobs_and_is_seeded() {
        let pts = blobs();
        let (c, rounds) = kmeans(&pts, 3, 3, 100, 1);
        assert!(rounds < 100, "converged");
        for truth in [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 10.0]] {
            let nearest = c
                .chunks_exact(3)
                .map(|w| {
                    w.iter()
                        .zip(truth)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f32>()
                })
                .fold(f32::INFINITY, f32::min);
            assert!(
                nearest < 0.5,
                "a word near {truth:?} (squared distance {nearest})"
            );
        }
        assert_eq!(kmeans(&pts, 3, 3, 100, 1).0, c, "same seed, same words");
    }

    #[test]
    fn pooling_is_a_unit_hellinger_vector_that_tells_blobs_apart() {
        let pts = blobs();
        let cb = ColourCodebook::fit(&pts, 3, 3, 0.1, 1).unwrap();
        // a crop of tokens from blob 0 and one from blob 1
        let a: Vec<f32> = pts.chunks_exact(9).flat_map(|c| c[..3].to_vec()).collect();
        let b: Vec<f32> = pts.chunks_exact(9).flat_map(|c| c[3..6].to_vec()).collect();
        let (pa, pb) = (cb.pool(&a).unwrap(), cb.pool(&b).unwrap());
        for p in [&pa, &pb] {
            let norm: f32 = p.iter().map(|v| v * v).sum();
            assert!((norm - 1.0).abs() < 1e-5);
            assert!(p.iter().all(|&v| v >= 0.0));
        }
        let d: f32 = pa
            .iter()
            .zip(&pb)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f32>()
            .sqrt();
        assert!(d > 1.3, "different blobs are far apart: {d}");
        let a2: Vec<f32> = a.iter().rev().copied().collect::<Vec<_>>();
        // token order does not matter (reverse whole tokens, not values)
        let mut rev = Vec::new();
        for t in a2.chunks_exact(3) {
            rev.extend(t.iter().rev());
        }
        let p2 = cb.pool(&rev).unwrap();
        assert!(pa.iter().zip(&p2).all(|(x, y)| (x - y).abs() < 1e-6));
    }

    #[test]
    fn bad_inputs_are_errors() {
        let pts = blobs();
        assert!(
            ColourCodebook::fit(&pts, 3, 200, 0.1, 1).is_err(),
            "more words than tokens"
        );
        assert!(ColourCodebook::fit(&pts, 0, 3, 0.1, 1).is_err());
        assert!(
            ColourCodebook::fit(&pts[..7], 3, 2, 0.1, 1).is_err(),
            "partial token"
        );
        assert!(ColourCodebook::fit(&pts, 3, 3, 0.0, 1).is_err(), "tau 0");
        let mut nan = pts.clone();
        nan[4] = f32::NAN;
        assert!(ColourCodebook::fit(&nan, 3, 3, 0.1, 1).is_err());
        let cb = ColourCodebook::fit(&pts, 3, 3, 0.1, 1).unwrap();
        assert!(cb.pool(&[]).is_err());
        assert!(cb.pool(&[1.0, 2.0]).is_err());
    }

    #[test]
    fn save_load_round_trip_and_file_errors() {
        let dir = tempfile::tempdir().unwrap();
        let mut cb = ColourCodebook::fit(&blobs(), 3, 3, 0.1, 1).unwrap();
        cb.model = "test".into();
        let p = dir.path().join("cb.json");
        cb.save(&p).unwrap();
        assert_eq!(ColourCodebook::load(&p).unwrap(), cb);
        std::fs::write(
            &p,
            "{\"model\": \"x\",\n \"dim\": 3,\n \"centres\": [1, 2,]}",
        )
        .unwrap();
        let e = ColourCodebook::load(&p).unwrap_err().to_string();
        assert!(e.contains("cb.json") && e.contains("line 3"), "{e}");
        std::fs::write(
            &p,
            r#"{"model": "x", "dim": 3, "centres": [1, 2], "tau": 0.1, "median_sq_dist": 1}"#,
        )
        .unwrap();
        let e = ColourCodebook::load(&p).unwrap_err().to_string();
        assert!(e.contains("not whole words"), "{e}");
        let e = ColourCodebook::load(&dir.path().join("none.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("none.json"), "{e}");
    }
}
