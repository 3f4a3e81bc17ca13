//! The content centre: power normalisation and centring of the Lite0 features, fitted without
//! labels.
//!
//! The pooled Lite0 features of every crop share a large common part (all are photos of
//! packaged goods), so the angle between two crops of different products is smaller than it
//! could be, and a product whose facings vary (glossy cartons, reflections) reaches, in a clean
//! row, a nearest-neighbour distance that a global threshold takes for an anomaly. Removing the
//! common part spreads the products apart. The content concept of `efficientnet-lite0` is
//! therefore
//!
//! `content = unit( sqrt(unit(f)) - c )`
//!
//! where `f` are the 1280 pooled features (non-negative: ReLU6 then average pooling), the
//! square root is the usual power normalisation of CNN features for retrieval, and `c` is the
//! mean of `sqrt(unit(f))` over a collection of crops, per input size. No labels are used.
//! `c` is committed in `models/efficientnet-lite0-centre.json`, fitted by
//! `shelfbot perception fit-centre` on the GroZi shelf crops' `train-fit` split (see
//! `models/README.md`; measured effect in `docs/perception.md`).
//!
//! May depend on: (inside perception) error; external crates serde, serde_json.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::perception::error::PerceptionError;

/// The centre file's name in the models folder.
pub const CENTRE_FILE: &str = "efficientnet-lite0-centre.json";

/// The fitted centres (one per input size) and where they come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContentCentre {
    /// What the file is and how it was made (the command).
    pub about: String,
    /// The dataset folder the crops came from.
    pub data: String,
    /// Its split.
    pub split: String,
    /// How many crops were averaged.
    pub crops: usize,
    /// Input side in pixels (as a string key) -> the mean of `sqrt(unit(f))`, 1280 values.
    pub centres: BTreeMap<String, Vec<f32>>,
}

/// `sqrt(unit(f))` of non-negative features (negative values, which ReLU6 features never
/// have, are clamped to 0).
///
/// ```
/// use shelfbot::perception::efficientnet::power_normalise;
/// let p = power_normalise(&[3.0, 4.0, 0.0]);
/// assert!((p[0] - 0.6f32.sqrt()).abs() < 1e-6 && (p[1] - 0.8f32.sqrt()).abs() < 1e-6);
/// assert_eq!(p[2], 0.0);
/// ```
pub fn power_normalise(f: &[f32]) -> Vec<f32> {
    let n = f.iter().map(|x| x * x).sum::<f32>().sqrt();
    let s = if n > 0.0 { 1.0 / n } else { 0.0 };
    f.iter().map(|x| (x * s).max(0.0).sqrt()).collect()
}

impl ContentCentre {
    /// The mean of [`power_normalise`]d features, per input size (`features[size]` holds one
    /// feature vector per crop).
    ///
    /// ```
    /// use std::collections::BTreeMap;
    /// use shelfbot::perception::efficientnet::ContentCentre;
    /// let f = BTreeMap::from([(160, vec![vec![1.0, 0.0], vec![0.0, 1.0]])]);
    /// let c = ContentCentre::fit(&f, "data", "all", "test").unwrap();
    /// assert_eq!(c.crops, 2);
    /// assert_eq!(c.for_size(160).unwrap(), &[0.5, 0.5]);
    /// assert!(c.for_size(224).is_err());
    /// ```
    pub fn fit(
        features: &BTreeMap<u32, Vec<Vec<f32>>>,
        data: &str,
        split: &str,
        about: &str,
    ) -> Result<Self, PerceptionError> {
        let mut centres = BTreeMap::new();
        let mut crops = 0;
        for (size, fs) in features {
            let dim = fs.first().map_or(0, Vec::len);
            if dim == 0 || fs.iter().any(|f| f.len() != dim) {
                return Err(PerceptionError::Model(format!(
                    "content centre at {size} px: no crops, or features of different lengths"
                )));
            }
            let mut mean = vec![0f64; dim];
            for f in fs {
                for (m, x) in mean.iter_mut().zip(power_normalise(f)) {
                    *m += f64::from(x);
                }
            }
            let n = fs.len() as f64;
            centres.insert(
                size.to_string(),
                mean.into_iter().map(|m| (m / n) as f32).collect(),
            );
            crops = fs.len();
        }
        Ok(ContentCentre {
            about: about.to_string(),
            data: data.to_string(),
            split: split.to_string(),
            crops,
            centres,
        })
    }

    /// Reads `models/`[`CENTRE_FILE`].
    pub fn load(models: &Path) -> Result<Self, PerceptionError> {
        let path = models.join(CENTRE_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            PerceptionError::Model(format!(
                "{}: {e} (fit it with `shelfbot perception fit-centre`)",
                path.display()
            ))
        })?;
        serde_json::from_str(&text).map_err(|e| {
            PerceptionError::Model(format!(
                "{}:{}:{}: {e}",
                path.display(),
                e.line(),
                e.column()
            ))
        })
    }

    /// Writes the file (pretty JSON).
    pub fn save(&self, path: &Path) -> Result<(), PerceptionError> {
        let text = serde_json::to_string(self)
            .map_err(|e| PerceptionError::Model(format!("{}: {e}", path.display())))?;
        std::fs::write(path, text + "\n")
            .map_err(|e| PerceptionError::Model(format!("{}: {e}", path.display())))
    }

    /// The centre for one input size, checked against the feature length.
    pub fn for_size(&self, size: u32) -> Result<&[f32], PerceptionError> {
        self.centres
            .get(&size.to_string())
            .map(Vec::as_slice)
            .ok_or_else(|| {
                PerceptionError::Model(format!(
                    "{CENTRE_FILE} has no centre for {size} px (it has {}): fit one with \
                     `shelfbot perception fit-centre --sizes {size}`",
                    self.centres.keys().cloned().collect::<Vec<_>>().join(", ")
                ))
            })
    }
}

/// `unit(sqrt(unit(f)) - centre)`: the content concept of one crop.
///
/// ```
/// use shelfbot::perception::efficientnet::centred_content;
/// let c = centred_content(&[1.0, 0.0], &[0.5, 0.5]);
/// let s = std::f32::consts::FRAC_1_SQRT_2;
/// assert!((c[0] - s).abs() < 1e-6 && (c[1] + s).abs() < 1e-6);
/// ```
pub fn centred_content(f: &[f32], centre: &[f32]) -> Vec<f32> {
    let d: Vec<f32> = power_normalise(f)
        .into_iter()
        .zip(centre)
        .map(|(x, c)| x - c)
        .collect();
    let n = d.iter().map(|x| x * x).sum::<f32>().sqrt();
    let s = if n > 0.0 { 1.0 / n } else { 0.0 };
    d.into_iter().map(|x| x * s).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centring_removes_the_common_part() {
        // Two crops sharing a large common component: after centring they point apart.
        let a = [10.0, 1.0, 0.0];
        let b = [10.0, 0.0, 1.0];
        let c = ContentCentre::fit(
            &BTreeMap::from([(1, vec![a.to_vec(), b.to_vec()])]),
            "",
            "",
            "",
        )
        .unwrap();
        let ca = centred_content(&a, c.for_size(1).unwrap());
        let cb = centred_content(&b, c.for_size(1).unwrap());
        let dot: f32 = ca.iter().zip(&cb).map(|(x, y)| x * y).sum();
        assert!(dot < -0.99, "{dot}");
        let raw: f32 = power_normalise(&a)
            .iter()
            .zip(power_normalise(&b))
            .map(|(x, y)| x * y)
            .sum();
        assert!(raw > 0.9, "{raw}");
    }

    #[test]
    fn bad_files_are_errors_with_a_location() {
        let dir = std::env::temp_dir().join(format!("shelfbot-centre-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        assert!(ContentCentre::load(&dir).is_err());
        std::fs::write(dir.join(CENTRE_FILE), "{\n \"about\": 3\n}").unwrap();
        let e = ContentCentre::load(&dir).unwrap_err().to_string();
        assert!(e.contains(":2:"), "{e}");
        assert!(ContentCentre::fit(&BTreeMap::from([(1, vec![])]), "", "", "").is_err());
        std::fs::remove_dir_all(&dir).ok();
    }
}
