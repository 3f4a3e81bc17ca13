//! Images per second of each product detector on real 224 x 224 photos.
//!
//! `cargo run --release --bin bench_detector -- [--images N] [--data DIR] [--threads 1,2]
//! [--centernet HEAD[,HEAD...]]`
//!
//! The images are the first `N` (default 48) of a Pascal VOC folder (default
//! `../shared/data/freiburg-boxes`; without it, the photos of `tests/fixtures/real-shelf`
//! repeated), decoded before timing. Each detector (`classical`, `centernet`, and `onnx` in a
//! build with the `onnx` feature) gets one warm-up image, then every image once per thread
//! count of `--threads` (a rayon pool of that size, images spread over it); the best of two
//! passes is reported, with the speed against `classical` at the same thread count. The load
//! average is printed before and after: the machine is shared. `--centernet` names the
//! `centernet` heads to time (default: the committed one), so heads can be compared in one run.

use std::path::{Path, PathBuf};
use std::time::Instant;

use image::RgbImage;
use rayon::prelude::*;
use shelfbot::perception::detector::ProductDetector;
use shelfbot::perception::voc::load_voc_dir;
use shelfbot::perception::Detector;

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".into())
}

fn images(data: &Path, n: usize) -> anyhow::Result<Vec<RgbImage>> {
    let root = env!("CARGO_MANIFEST_DIR");
    let dir = if data.is_dir() {
        data.to_path_buf()
    } else {
        PathBuf::from(root).join("tests/fixtures/real-shelf")
    };
    let all = load_voc_dir(&dir)?;
    anyhow::ensure!(!all.is_empty(), "{}: no images", dir.display());
    let mut out = Vec::with_capacity(n);
    for i in all.iter().cycle().take(n) {
        let img = image::open(&i.image)?.to_rgb8();
        out.push(img);
    }
    println!("{} images from {}", out.len(), dir.display());
    Ok(out)
}

fn time(det: &dyn ProductDetector, imgs: &[RgbImage], threads: usize) -> anyhow::Result<f64> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    det.candidates(&imgs[0])?;
    let mut best = f64::INFINITY;
    for _ in 0..2 {
        let t = Instant::now();
        pool.install(|| {
            imgs.par_iter()
                .map(|i| det.candidates(i).map(|_| ()))
                .collect::<Result<Vec<_>, _>>()
        })?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok(imgs.len() as f64 / best)
}

fn main() -> anyhow::Result<()> {
    let mut n = 48;
    let mut data = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/freiburg-boxes"
    ));
    let mut threads = vec![1, 2];
    let models = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models"));
    let mut heads = vec![models.join("product-detector.safetensors")];
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || {
            args.next()
                .ok_or_else(|| anyhow::anyhow!("{a} needs a value"))
        };
        match a.as_str() {
            "--images" => n = value()?.parse()?,
            "--data" => data = PathBuf::from(value()?),
            "--threads" => {
                threads = value()?
                    .split(',')
                    .map(|t| t.trim().parse())
                    .collect::<Result<_, _>>()?
            }
            "--centernet" => heads = value()?.split(',').map(PathBuf::from).collect(),
            other => {
                anyhow::bail!(
                    "unknown argument `{other}` (--images N, --data DIR, --threads 1,2, \
                     --centernet HEAD[,HEAD])"
                )
            }
        }
    }
    anyhow::ensure!(n > 0, "--images must be positive");
    let imgs = images(&data, n)?;
    let mut names: Vec<(&str, PathBuf)> = vec![("classical", PathBuf::new())];
    for h in &heads {
        names.push(("centernet", h.clone()));
    }
    if cfg!(feature = "onnx") {
        names.push(("onnx", models.join("detector.onnx")));
    }
    println!("load average before: {}", load_average());
    println!("| detector | threads | images/s | vs classical |\n|---|---|---|---|");
    for &t in &threads {
        let mut base = None;
        for (name, model) in &names {
            let det = Detector::from_name(name, model)?.load()?;
            let ips = time(det.as_ref(), &imgs, t)?;
            let b = *base.get_or_insert(ips);
            let label = if *name == "centernet" && heads.len() > 1 {
                format!("centernet ({})", model.display())
            } else {
                name.to_string()
            };
            println!("| {label} | {t} | {ips:.1} | {:.2}x |", ips / b);
        }
    }
    println!("load average after: {}", load_average());
    Ok(())
}
