//! Measuring a product detector on annotated images: recall and precision at IoU 0.5 at the
//! detector's threshold, average precision (VOC all-point interpolation) at IoU 0.5 and
//! averaged over IoU 0.5:0.95, per image class and overall, and the detection speed.
//!
//! Matching: per image, detections highest score first, each to the unmatched ground-truth
//! box it overlaps most (IoU at least the threshold); the rest are false positives. The
//! detectors are class-agnostic ("a product"), so the class of a row is the class of the
//! image (its folder), not of a box.
//!
//! May depend on: (inside perception) centernet, detector, encoder, error, shelf; external
//! crates image, rayon, serde.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use super::centernet::{CenterNetDetector, Prepared};
use super::detector::{ProductDetector, ScoredBox};
use super::encoder::load_rgb;
use super::error::PerceptionError;
use super::shelf::BBox;

/// One annotated image.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalImage {
    /// The image file.
    pub image: PathBuf,
    /// Its class (the row of the table it counts in).
    pub class: String,
    /// Ground-truth boxes.
    pub boxes: Vec<BBox>,
}

/// One image's ground truth and candidates.
#[derive(Debug, Clone, Serialize)]
struct Seen {
    image: PathBuf,
    class: String,
    gt: Vec<BBox>,
    dets: Vec<ScoredBox>,
}

/// The detections of one detector on a set of images.
#[derive(Debug, Clone)]
pub struct DetectionRun {
    /// Detector name.
    pub detector: String,
    /// Its threshold.
    pub threshold: f32,
    /// Wall seconds spent detecting (images already decoded).
    pub seconds: f64,
    seen: Vec<Seen>,
}

/// One row of the table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectionRow {
    /// Class, or `all`.
    pub class: String,
    /// Images.
    pub images: usize,
    /// Ground-truth boxes.
    pub objects: usize,
    /// Recall at IoU 0.5 and the threshold.
    pub recall: f64,
    /// Precision at IoU 0.5 and the threshold.
    pub precision: f64,
    /// AP at IoU 0.5.
    pub ap50: f64,
    /// AP averaged over IoU 0.5, 0.55, ..., 0.95.
    pub ap50_95: f64,
}

/// Greedy matching of one image: per detection (in the given order) whether it is a true
/// positive.
fn matches(gt: &[BBox], dets: &[&ScoredBox], iou: f64) -> Vec<bool> {
    let mut used = vec![false; gt.len()];
    dets.iter()
        .map(|d| {
            let best = gt
                .iter()
                .enumerate()
                .filter(|(i, _)| !used[*i])
                .map(|(i, g)| (i, g.iou(&d.bbox)))
                .filter(|(_, v)| *v >= iou)
                .max_by(|a, b| a.1.total_cmp(&b.1));
            match best {
                Some((i, _)) => {
                    used[i] = true;
                    true
                }
                None => false,
            }
        })
        .collect()
}

/// VOC all-point interpolated AP of pooled `(score, true positive)` pairs over `objects`
/// ground-truth boxes.
///
/// ```
/// use shelfbot::perception::detector_eval::average_precision;
/// assert_eq!(average_precision(vec![(0.9, true), (0.8, true)], 2), 1.0);
/// assert_eq!(average_precision(vec![(0.9, true)], 2), 0.5);
/// assert_eq!(average_precision(vec![], 0), 0.0);
/// ```
pub fn average_precision(mut scored: Vec<(f32, bool)>, objects: usize) -> f64 {
    if objects == 0 {
        return 0.0;
    }
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (mut tp, mut fp) = (0usize, 0usize);
    let mut points: Vec<(f64, f64)> = Vec::with_capacity(scored.len());
    for (_, t) in scored {
        if t {
            tp += 1;
        } else {
            fp += 1;
        }
        points.push((tp as f64 / objects as f64, tp as f64 / (tp + fp) as f64));
    }
    // precision envelope (running maximum from the end), then the area under the recall steps
    for i in (0..points.len().saturating_sub(1)).rev() {
        points[i].1 = points[i].1.max(points[i + 1].1);
    }
    let mut ap = 0.0;
    let mut prev_r = 0.0;
    for (r, p) in points {
        ap += (r - prev_r) * p;
        prev_r = r;
    }
    ap
}

impl DetectionRun {
    /// (objects, true positives, detections) at IoU 0.5 and `threshold`.
    fn counts(seen: &[&Seen], threshold: f32) -> (usize, usize, usize) {
        let objects: usize = seen.iter().map(|s| s.gt.len()).sum();
        let (mut tp, mut found) = (0, 0);
        for s in seen {
            let kept: Vec<&ScoredBox> = s.dets.iter().filter(|d| d.score >= threshold).collect();
            found += kept.len();
            tp += matches(&s.gt, &kept, 0.5).iter().filter(|&&m| m).count();
        }
        (objects, tp, found)
    }

    fn row(&self, class: &str, seen: &[&Seen]) -> DetectionRow {
        let (objects, tp, found) = Self::counts(seen, self.threshold);
        let ap_at = |iou: f64| {
            let mut pooled = Vec::new();
            for s in seen {
                let all: Vec<&ScoredBox> = s.dets.iter().collect();
                let m = matches(&s.gt, &all, iou);
                pooled.extend(all.iter().zip(m).map(|(d, t)| (d.score, t)));
            }
            average_precision(pooled, objects)
        };
        let ap50 = ap_at(0.5);
        let ap50_95 = (0..10).map(|k| ap_at(0.5 + 0.05 * k as f64)).sum::<f64>() / 10.0;
        DetectionRow {
            class: class.to_string(),
            images: seen.len(),
            objects,
            recall: if objects == 0 {
                0.0
            } else {
                tp as f64 / objects as f64
            },
            precision: if found == 0 {
                0.0
            } else {
                tp as f64 / found as f64
            },
            ap50,
            ap50_95,
        }
    }

    /// One row per image class (sorted), then `all`.
    pub fn rows(&self) -> Vec<DetectionRow> {
        let mut by_class: BTreeMap<&str, Vec<&Seen>> = BTreeMap::new();
        for s in &self.seen {
            by_class.entry(s.class.as_str()).or_default().push(s);
        }
        let mut rows: Vec<DetectionRow> = by_class.iter().map(|(c, s)| self.row(c, s)).collect();
        rows.push(self.row("all", &self.seen.iter().collect::<Vec<_>>()));
        rows
    }

    /// Overall (recall, precision) at IoU 0.5 if the threshold were `t`.
    pub fn overall_at(&self, t: f32) -> (f64, f64) {
        let (objects, tp, found) = Self::counts(&self.seen.iter().collect::<Vec<_>>(), t);
        let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        (ratio(tp, objects), ratio(tp, found))
    }

    /// Images per second.
    pub fn images_per_second(&self) -> f64 {
        self.seen.len() as f64 / self.seconds.max(1e-9)
    }

    /// Every image's file, class, ground truth and candidates (highest score first) as
    /// JSON, for looking at the errors.
    pub fn dump_json(&self) -> serde_json::Value {
        serde_json::to_value(&self.seen).unwrap_or(serde_json::Value::Null)
    }

    /// Images measured.
    pub fn len(&self) -> usize {
        self.seen.len()
    }

    /// Whether no image was measured.
    pub fn is_empty(&self) -> bool {
        self.seen.is_empty()
    }
}

/// Runs `detector` on every image (decoded first, then detected over rayon's threads and
/// timed) and keeps the candidates for [`DetectionRun::rows`].
///
/// Errors: an image that cannot be read (named), a detector failure.
pub fn evaluate(
    detector: &dyn ProductDetector,
    images: &[EvalImage],
) -> Result<DetectionRun, PerceptionError> {
    let decoded = images
        .par_iter()
        .map(|i| load_rgb(&i.image))
        .collect::<Result<Vec<_>, _>>()?;
    let started = Instant::now();
    let dets = decoded
        .par_iter()
        .map(|img| detector.candidates(img))
        .collect::<Result<Vec<_>, _>>()?;
    let seconds = started.elapsed().as_secs_f64();
    Ok(run_of(
        detector.name(),
        detector.threshold(),
        seconds,
        images,
        dets,
    ))
}

/// [`evaluate`] for the `centernet` detector from backbone features already computed
/// ([`CenterNetDetector::prepare`], one per image, in order): only the head and the decoding
/// run, so the speed it reports is not the detector's.
///
/// Errors: a count that does not match the images, features of another input side.
pub fn evaluate_prepared(
    detector: &CenterNetDetector,
    images: &[EvalImage],
    prepared: &[Prepared],
) -> Result<DetectionRun, PerceptionError> {
    if prepared.len() != images.len() {
        return Err(PerceptionError::Detector(format!(
            "{} prepared feature sets for {} images",
            prepared.len(),
            images.len()
        )));
    }
    let started = Instant::now();
    let dets = prepared
        .par_iter()
        .map(|p| detector.candidates_prepared(p))
        .collect::<Result<Vec<_>, _>>()?;
    let seconds = started.elapsed().as_secs_f64();
    Ok(run_of(
        "centernet",
        detector.config().threshold,
        seconds,
        images,
        dets,
    ))
}

/// A run's record: each image with its ground truth and its candidates.
fn run_of(
    detector: &str,
    threshold: f32,
    seconds: f64,
    images: &[EvalImage],
    dets: Vec<Vec<ScoredBox>>,
) -> DetectionRun {
    DetectionRun {
        detector: detector.to_string(),
        threshold,
        seconds,
        seen: images
            .iter()
            .zip(dets)
            .map(|(i, dets)| Seen {
                image: i.image.clone(),
                class: i.class.clone(),
                gt: i.boxes.clone(),
                dets,
            })
            .collect(),
    }
}

const PREPARED_MAGIC: &[u8; 8] = b"SBDETP1\n";

/// Backbone features of `images` for `detector` (plain and mirrored), read from `cache` when
/// it holds the same images at the same input side and taps, else computed and written there.
///
/// Errors: an image that cannot be read, a file that cannot be written.
pub fn prepared_features(
    detector: &CenterNetDetector,
    images: &[EvalImage],
    cache: &std::path::Path,
) -> Result<Vec<Prepared>, PerceptionError> {
    let c = detector.config();
    let mut key = format!("side={} taps={:?}", c.input_side(), c.taps);
    for i in images {
        key.push('\n');
        key.push_str(&i.image.to_string_lossy());
    }
    if let Some(p) = read_prepared(cache, &key)? {
        return Ok(p);
    }
    let prepared = images
        .par_iter()
        .map(|i| detector.prepare(&load_rgb(&i.image)?, true))
        .collect::<Result<Vec<_>, _>>()?;
    write_prepared(cache, &key, &prepared)?;
    Ok(prepared)
}

fn write_prepared(
    path: &std::path::Path,
    key: &str,
    prepared: &[Prepared],
) -> Result<(), PerceptionError> {
    use std::io::Write;
    let io = |e| PerceptionError::io(path, e);
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
    let mut put = |bytes: &[u8]| f.write_all(bytes).map_err(io);
    let floats = |v: &[f32]| -> Vec<u8> { v.iter().flat_map(|x| x.to_le_bytes()).collect() };
    put(PREPARED_MAGIC)?;
    put(&(key.len() as u64).to_le_bytes())?;
    put(key.as_bytes())?;
    put(&(prepared.len() as u64).to_le_bytes())?;
    for p in prepared {
        for v in [p.width, p.height, p.side, p.h as u32, p.w as u32] {
            put(&v.to_le_bytes())?;
        }
        put(&(p.plain.len() as u64).to_le_bytes())?;
        put(&floats(&p.plain))?;
        let m = p.mirrored.as_deref().unwrap_or(&[]);
        put(&(m.len() as u64).to_le_bytes())?;
        put(&floats(m))?;
    }
    f.flush().map_err(io)
}

fn read_prepared(
    path: &std::path::Path,
    key: &str,
) -> Result<Option<Vec<Prepared>>, PerceptionError> {
    use std::io::Read;
    let Ok(file) = std::fs::File::open(path) else {
        return Ok(None);
    };
    let io = |e| PerceptionError::io(path, e);
    let mut f = std::io::BufReader::new(file);
    let u64_ = |f: &mut std::io::BufReader<std::fs::File>| -> Result<u64, PerceptionError> {
        let mut b = [0u8; 8];
        f.read_exact(&mut b).map_err(io)?;
        Ok(u64::from_le_bytes(b))
    };
    let mut magic = [0u8; 8];
    if f.read_exact(&mut magic).is_err() || &magic != PREPARED_MAGIC {
        return Ok(None);
    }
    let klen = u64_(&mut f)? as usize;
    if klen > 64 << 20 {
        return Ok(None);
    }
    let mut k = vec![0u8; klen];
    f.read_exact(&mut k).map_err(io)?;
    if k != key.as_bytes() {
        return Ok(None);
    }
    let n = u64_(&mut f)? as usize;
    let mut out = Vec::with_capacity(n.min(1 << 16));
    let floats = |f: &mut std::io::BufReader<std::fs::File>, len: usize| {
        let mut bytes = vec![0u8; len * 4];
        f.read_exact(&mut bytes).map_err(io)?;
        Ok::<Vec<f32>, PerceptionError>(
            bytes
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect(),
        )
    };
    for _ in 0..n {
        let mut v = [0u32; 5];
        for x in &mut v {
            let mut b = [0u8; 4];
            f.read_exact(&mut b).map_err(io)?;
            *x = u32::from_le_bytes(b);
        }
        let len = u64_(&mut f)? as usize;
        let plain = floats(&mut f, len)?;
        let len = u64_(&mut f)? as usize;
        let m = floats(&mut f, len)?;
        out.push(Prepared {
            width: v[0],
            height: v[1],
            side: v[2],
            h: v[3] as usize,
            w: v[4] as usize,
            plain,
            mirrored: (!m.is_empty()).then_some(m),
        });
    }
    Ok(Some(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b(x: u32) -> BBox {
        BBox {
            x,
            y: 0,
            w: 20,
            h: 20,
        }
    }

    #[test]
    fn prepared_features_round_trip_and_a_new_key_misses() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f.bin");
        let prepared = vec![
            Prepared {
                width: 300,
                height: 200,
                side: 224,
                h: 1,
                w: 2,
                plain: vec![0.5, -1.0],
                mirrored: Some(vec![-1.0, 0.5]),
            },
            Prepared {
                width: 1,
                height: 1,
                side: 224,
                h: 1,
                w: 1,
                plain: vec![2.0],
                mirrored: None,
            },
        ];
        write_prepared(&p, "k", &prepared).unwrap();
        assert_eq!(read_prepared(&p, "k").unwrap().unwrap(), prepared);
        assert!(read_prepared(&p, "other").unwrap().is_none());
        assert!(read_prepared(&dir.path().join("none"), "k")
            .unwrap()
            .is_none());
    }

    #[test]
    fn counts_and_ap_of_a_known_case() {
        let run = DetectionRun {
            detector: "t".into(),
            threshold: 0.5,
            seconds: 1.0,
            seen: vec![Seen {
                image: PathBuf::from("a.jpg"),
                class: "a".into(),
                gt: vec![b(0), b(50)],
                dets: vec![
                    ScoredBox {
                        bbox: b(1),
                        score: 0.9,
                    },
                    ScoredBox {
                        bbox: b(100),
                        score: 0.8,
                    },
                    ScoredBox {
                        bbox: b(2),
                        score: 0.7,
                    }, // duplicate of the first: a false positive
                    ScoredBox {
                        bbox: b(50),
                        score: 0.3,
                    }, // below the threshold
                ],
            }],
        };
        let rows = run.rows();
        let all = rows.last().unwrap();
        assert_eq!((all.objects, all.images), (2, 1));
        assert!((all.recall - 0.5).abs() < 1e-9);
        assert!((all.precision - 1.0 / 3.0).abs() < 1e-9);
        // recall 0.5 at precision 1, then recall 1 at precision 2/4
        assert!((all.ap50 - (0.5 + 0.5 * 0.5)).abs() < 1e-9, "{}", all.ap50);
        assert!(all.ap50_95 <= all.ap50);
        assert_eq!(run.overall_at(0.2), (1.0, 0.5));
    }
}
