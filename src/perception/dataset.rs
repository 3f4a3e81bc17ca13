//! Datasets in two layouts:
//! - the Grocery Store layout: `classes.csv` and list files of `path, fine_id, coarse_id`;
//! - the class-per-folder layout (the ImageFolder convention, e.g. the GroZi crops):
//!   `DIR/<class>/*.png|jpg`, classes in sorted folder order, each folder its own coarse class.
//!   Without list files every split is all images, except `train-fit` / `train-holdout`, which
//!   apply the held-out rule below to each class's files in sorted order.
//!
//! Splits: `train`, `val`, `test` (the list file `<split>.txt` in the dataset folder), any other
//! list file by path, and two derived from `train.txt` by a fixed rule:
//!
//! **Held-out rule.** Walk `train.txt` in file order and number the images of each fine class
//! 0, 1, 2, ...; image number `i` is *held out* when `i % 3 == 2`. `train-fit` (the other two
//! thirds) is what encoders are trained on; `train-holdout` (whole photos never seen in
//! training) is the tuning split for the decision rule. Nothing depends on image content.
//!
//! May depend on: (inside perception) encoder, error; external crates image, indicatif.

use std::collections::HashMap;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use image::RgbImage;
use indicatif::{ProgressBar, ProgressStyle};

use super::encoder::{load_rgb, prepare_crop};
use super::error::PerceptionError;

/// One labelled photo.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// Full path to the image.
    pub path: PathBuf,
    /// Fine class id.
    pub fine: u32,
    /// Coarse class id.
    pub coarse: u32,
}

/// A class from `classes.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassInfo {
    /// Fine class name.
    pub name: String,
    /// Fine id.
    pub fine: u32,
    /// Coarse class name.
    pub coarse_name: String,
    /// Coarse id.
    pub coarse: u32,
}

/// A dataset folder.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// The folder.
    pub root: PathBuf,
    /// Classes by fine id order of `classes.csv` (class-per-folder: sorted folder order).
    pub classes: Vec<ClassInfo>,
    /// Class-per-folder layout: every image, by class then file name (`None`: the Grocery
    /// Store layout).
    pub folders: Option<Vec<Entry>>,
}

fn is_image(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
}

/// Sorted entries of a folder (none when it cannot be read).
fn sorted_dir(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    v.sort();
    v
}

/// The class-per-folder layout of `root`: classes and images, or `None` when no sub-folder
/// holds an image.
fn class_folders(root: &Path) -> Option<(Vec<ClassInfo>, Vec<Entry>)> {
    let mut classes = Vec::new();
    let mut entries = Vec::new();
    for dir in sorted_dir(root).into_iter().filter(|p| p.is_dir()) {
        let images: Vec<PathBuf> = sorted_dir(&dir)
            .into_iter()
            .filter(|p| is_image(p))
            .collect();
        if images.is_empty() {
            continue;
        }
        let id = classes.len() as u32;
        let name = dir.file_name()?.to_string_lossy().to_string();
        classes.push(ClassInfo {
            name: name.clone(),
            fine: id,
            coarse_name: name,
            coarse: id,
        });
        entries.extend(images.into_iter().map(|path| Entry {
            path,
            fine: id,
            coarse: id,
        }));
    }
    (!classes.is_empty()).then_some((classes, entries))
}

/// Keeps the held-out (or the other) images of each class, numbered in list order.
fn held_out_part(all: Vec<Entry>, want_held: bool) -> Vec<Entry> {
    let mut seen: HashMap<u32, usize> = HashMap::new();
    all.into_iter()
        .filter(|e| {
            let c = seen.entry(e.fine).or_insert(0);
            let i = *c;
            *c += 1;
            held_out(i) == want_held
        })
        .collect()
}

/// Holds out image `i` (0-based, per fine class, in list order) of `train.txt` when true.
pub fn held_out(i: usize) -> bool {
    i % 3 == 2
}

impl Dataset {
    /// Reads `root/classes.csv` (a dataset without one is accepted: classes are then unnamed),
    /// or, when the folder has neither `classes.csv` nor `train.txt` but sub-folders with
    /// images, the class-per-folder layout.
    ///
    /// ```no_run
    /// use shelfbot::perception::dataset::Dataset;
    /// let grozi = Dataset::open(std::path::Path::new("../shared/data/grozi/products"))?;
    /// assert!(grozi.folders.is_some());
    /// let all = grozi.split("all")?; // no list files: every crop
    /// # Ok::<(), shelfbot::perception::PerceptionError>(())
    /// ```
    pub fn open(root: &Path) -> Result<Self, PerceptionError> {
        if !root.is_dir() {
            return Err(PerceptionError::Dataset(format!(
                "{} is not a folder",
                root.display()
            )));
        }
        if !root.join("classes.csv").exists()
            && !root.join("train.txt").exists()
            && let Some((classes, entries)) = class_folders(root)
        {
            return Ok(Dataset {
                root: root.to_path_buf(),
                classes,
                folders: Some(entries),
            });
        }
        let mut classes = Vec::new();
        let csv = root.join("classes.csv");
        if csv.exists() {
            let text = std::fs::read_to_string(&csv).map_err(|e| PerceptionError::io(&csv, e))?;
            for (n, line) in text.lines().enumerate().skip(1) {
                let f: Vec<&str> = line.split(',').map(str::trim).collect();
                if f.len() < 4 {
                    continue;
                }
                let parse = |s: &str| {
                    s.parse::<u32>().map_err(|_| {
                        PerceptionError::Dataset(format!(
                            "{}:{}: `{s}` is not a class id",
                            csv.display(),
                            n + 1
                        ))
                    })
                };
                classes.push(ClassInfo {
                    name: f[0].to_string(),
                    fine: parse(f[1])?,
                    coarse_name: f[2].to_string(),
                    coarse: parse(f[3])?,
                });
            }
        }
        Ok(Dataset {
            root: root.to_path_buf(),
            classes,
            folders: None,
        })
    }

    /// Reads a list file of `path, fine_id, coarse_id` lines (paths relative to the dataset).
    pub fn read_list(&self, list: &Path) -> Result<Vec<Entry>, PerceptionError> {
        let text = std::fs::read_to_string(list).map_err(|e| PerceptionError::io(list, e))?;
        let mut out = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() {
                continue;
            }
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            let bad = || {
                PerceptionError::Dataset(format!(
                    "{}:{}: expected `path, fine_id, coarse_id`, got `{line}`",
                    list.display(),
                    n + 1
                ))
            };
            if f.len() != 3 {
                return Err(bad());
            }
            out.push(Entry {
                path: self.root.join(f[0]),
                fine: f[1].parse().map_err(|_| bad())?,
                coarse: f[2].parse().map_err(|_| bad())?,
            });
        }
        Ok(out)
    }

    /// The entries of a split: `train`, `val`, `test`, `train-fit`, `train-holdout`, or a path
    /// to a list file.
    ///
    /// Class-per-folder layout: `train-fit` / `train-holdout` by the held-out rule, a list
    /// file `<name>.txt` when the folder has one, otherwise every image.
    pub fn split(&self, name: &str) -> Result<Vec<Entry>, PerceptionError> {
        if let Some(all) = &self.folders {
            return Ok(match name {
                "train-fit" | "train-holdout" => {
                    held_out_part(all.clone(), name == "train-holdout")
                }
                _ if self.root.join(format!("{name}.txt")).is_file() => {
                    self.read_list(&self.root.join(format!("{name}.txt")))?
                }
                _ => all.clone(),
            });
        }
        match name {
            "train-fit" | "train-holdout" => {
                let all = self.read_list(&self.root.join("train.txt"))?;
                Ok(held_out_part(all, name == "train-holdout"))
            }
            "train" | "val" | "test" => self.read_list(&self.root.join(format!("{name}.txt"))),
            other => {
                let p = PathBuf::from(other);
                let p = if p.is_absolute() || p.exists() {
                    p
                } else {
                    self.root.join(other)
                };
                self.read_list(&p)
            }
        }
    }

    /// Fine class id of a class name.
    pub fn class_id(&self, class: &str) -> Result<u32, PerceptionError> {
        self.classes
            .iter()
            .find(|c| c.name.eq_ignore_ascii_case(class))
            .map(|c| c.fine)
            .ok_or_else(|| {
                let source = if self.folders.is_some() {
                    "(no such class folder)"
                } else if self.classes.is_empty() {
                    "(the folder has no classes.csv)"
                } else {
                    "(not in classes.csv)"
                };
                PerceptionError::Dataset(format!(
                    "no class `{class}` in {} {source}",
                    self.root.display()
                ))
            })
    }

    /// A photo of `class` from `train.txt`, number `variant` modulo the class size.
    pub fn photo_of_class(&self, class: &str, variant: u64) -> Result<PathBuf, PerceptionError> {
        let id = self.class_id(class)?;
        let photos: Vec<Entry> = self
            .split("train")?
            .into_iter()
            .filter(|e| e.fine == id)
            .collect();
        if photos.is_empty() {
            return Err(PerceptionError::Dataset(format!(
                "class `{class}` has no photos in {} (train split)",
                self.root.display()
            )));
        }
        Ok(photos[(variant % photos.len() as u64) as usize]
            .path
            .clone())
    }
}

fn cache_key(entries: &[Entry], size: u32, centre: f64) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut feed = |b: &[u8]| {
        for &x in b {
            h = (h ^ u64::from(x)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    feed(&size.to_le_bytes());
    if centre < 1.0 {
        feed(&centre.to_le_bytes());
    }
    for e in entries {
        feed(e.path.to_string_lossy().as_bytes());
    }
    h
}

/// Loads and resizes every photo of `entries` to `size` x `size`, with a progress bar.
///
/// Decoded crops are cached in `$SHELFBOT_CACHE` (default `target/perception-cache`), keyed by
/// the list of paths and the size, so that repeated train/eval runs skip JPEG decoding.
pub fn load_crops(entries: &[Entry], size: u32) -> Result<Vec<RgbImage>, PerceptionError> {
    load_crops_centre(entries, size, 1.0)
}

/// The central `centre` x `centre` fraction of a photo (both sides; `1.0` or anything outside
/// `(0, 1)` keeps the whole photo). Never empty.
pub fn centre_crop(img: &RgbImage, centre: f64) -> RgbImage {
    if !(centre > 0.0 && centre < 1.0) {
        return img.clone();
    }
    let (w, h) = (img.width(), img.height());
    let cw = ((f64::from(w) * centre).round() as u32).clamp(1, w.max(1));
    let ch = ((f64::from(h) * centre).round() as u32).clamp(1, h.max(1));
    image::imageops::crop_imm(img, (w - cw) / 2, (h - ch) / 2, cw, ch).to_image()
}

/// [`load_crops`] of the central `centre` fraction of each photo (see [`centre_crop`]).
pub fn load_crops_centre(
    entries: &[Entry],
    size: u32,
    centre: f64,
) -> Result<Vec<RgbImage>, PerceptionError> {
    let dir = std::env::var_os("SHELFBOT_CACHE")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("target/perception-cache"));
    let file = dir.join(format!(
        "crops-{:016x}.bin",
        cache_key(entries, size, centre)
    ));
    let n = (size * size * 3) as usize;
    if let Ok(mut f) = std::fs::File::open(&file) {
        let mut buf = Vec::new();
        if f.read_to_end(&mut buf).is_ok() && buf.len() == n * entries.len() {
            return Ok(buf
                .chunks_exact(n)
                .filter_map(|c| RgbImage::from_raw(size, size, c.to_vec()))
                .collect());
        }
    }
    let pb = ProgressBar::new(entries.len() as u64);
    pb.set_style(
        ProgressStyle::with_template("decoding {bar:30} {pos}/{len} photos ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut out = Vec::with_capacity(entries.len());
    for e in entries {
        let photo = load_rgb(&e.path)?;
        out.push(prepare_crop(&centre_crop(&photo, centre), size)?);
        pb.inc(1);
    }
    pb.finish_and_clear();
    if std::fs::create_dir_all(&dir).is_ok()
        && let Ok(mut f) = std::fs::File::create(&file)
    {
        for c in &out {
            if f.write_all(c.as_raw()).is_err() {
                break;
            }
        }
    }
    Ok(out)
}
