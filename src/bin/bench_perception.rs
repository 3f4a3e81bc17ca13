//! Crops per second for each concept encoder on this machine.
//!
//! `cargo run --release --bin bench_perception -- [--crops N] [--models DIR] [--sizes 64,96,128,160,224]`
//!
//! `efficientnet-lite0` is timed at every input side of `--sizes`; every encoder gets the crops
//! `--batch` at a time (default 8, one shelf row; the pipeline's scan passes a whole shelf).
//! (threads: burn's flex backend uses rayon's global pool, `RAYON_NUM_THREADS=2` pins it.)
//!
//! The crops are 64x96 procedural packages (resized to the encoders' 64x64 input inside
//! `encode`, which is timed too); each encoder gets one warm-up call, then the best of three
//! timed calls over all crops is reported, for `encode` (every concept slice) and for
//! `encode_concept(Colour)` (only what the colour rule needs: the ViT-CM(-DWT) colour path
//! skips the content encoders).

use std::path::PathBuf;
use std::time::Instant;

use shelfbot::perception::{
    load_encoder_sized, render_shelf, Appearance, Concept, RowSpec, ShelfSpec, SlotSpec, ENCODERS,
};

fn main() -> anyhow::Result<()> {
    let mut crops_n = 240usize;
    let mut models = PathBuf::from("models");
    let mut sizes: Vec<u32> = vec![64, 96, 128, 160, 224];
    let mut batch = 8usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--crops" => crops_n = args.next().and_then(|v| v.parse().ok()).unwrap_or(crops_n),
            "--models" => models = args.next().map(PathBuf::from).unwrap_or(models),
            "--batch" => {
                batch = args
                    .next()
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(batch)
                    .max(1)
            }
            "--sizes" => {
                sizes = args
                    .next()
                    .map(|v| v.split(',').filter_map(|x| x.trim().parse().ok()).collect())
                    .unwrap_or(sizes)
            }
            other => {
                anyhow::bail!(
                    "unknown argument `{other}` (--crops N, --models DIR, --sizes LIST, --batch N)"
                )
            }
        }
    }
    // One shelf with 8 items per row; crop every box.
    let rows = (0..crops_n.div_ceil(8))
        .map(|r| RowSpec {
            slots: (0..8)
                .map(|s| SlotSpec {
                    item_id: format!("r{r}s{s}"),
                    appearance: Appearance::Procedural {
                        group: format!("g{}", (r + s) % 5),
                        colour: [(40 * r % 256) as u8, (70 * s % 256) as u8, 120],
                    },
                })
                .collect(),
        })
        .collect();
    let shelf = render_shelf(&ShelfSpec::new(rows))?;
    let crops: Vec<image::RgbImage> = shelf
        .rows
        .iter()
        .flat_map(|r| r.boxes.iter())
        .take(crops_n)
        .map(|b| {
            image::imageops::crop_imm(&shelf.image, b.bbox.x, b.bbox.y, b.bbox.w, b.bbox.h)
                .to_image()
        })
        .collect();
    println!("batch: {batch} crops per encode call");
    println!(
        "threads: {} (RAYON_NUM_THREADS={})",
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "unset".into())
    );
    println!("| encoder | crops | all concepts: best of 3 (s) | crops/s | colour only: best of 3 (s) | crops/s |");
    println!("|---|---|---|---|---|---|");
    let configs: Vec<(String, Option<u32>)> = ENCODERS
        .iter()
        .flat_map(|name| {
            if *name == "efficientnet-lite0" {
                sizes.iter().map(|&s| (name.to_string(), Some(s))).collect()
            } else {
                vec![(name.to_string(), None)]
            }
        })
        .collect();
    for (name, size) in configs {
        let enc = match load_encoder_sized(&name, &models, size) {
            Ok(e) => e,
            Err(e) => {
                eprintln!("skipping {name}: {e}");
                continue;
            }
        };
        let name = match size {
            Some(s) => format!("{name} @ {s} px"),
            None => name,
        };
        let time = |colour_only: bool| -> anyhow::Result<f64> {
            let run = |c: &[image::RgbImage]| {
                if colour_only {
                    enc.encode_concept(c, Concept::Colour)
                } else {
                    enc.encode(c)
                }
            };
            run(&crops[..crops.len().min(16)])?;
            let mut best = f64::MAX;
            for _ in 0..3 {
                let t = Instant::now();
                let mut e = Vec::with_capacity(crops.len());
                for row in crops.chunks(batch) {
                    e.extend(run(row)?);
                }
                best = best.min(t.elapsed().as_secs_f64());
                anyhow::ensure!(
                    e.len() == crops.len(),
                    "encoder returned {} embeddings",
                    e.len()
                );
            }
            Ok(best)
        };
        let all = time(false)?;
        let colour = time(true)?;
        println!(
            "| {name} | {} | {all:.3} | {:.0} | {colour:.3} | {:.0} |",
            crops.len(),
            crops.len() as f64 / all,
            crops.len() as f64 / colour
        );
    }
    Ok(())
}
