//! Crops per second for each concept encoder on this machine.
//!
//! `cargo run --release --bin bench_perception -- [--crops N] [--models DIR] [--batch N]
//! [--sizes 64,96,128,160,224] [--forward 1,8] [--impl burn,direct] [--encoders LIST]`
//!
//! Every encoder gets the crops `--batch` at a time (default 8, one shelf row; the pipeline's
//! scan passes a whole shelf: `--batch 48`). `efficientnet-lite0` is timed at every input side
//! of `--sizes`, with each implementation of `--impl` (`direct`: the default one, channels
//! last on sgemm; `burn`: burn's flex backend) and each forward-pass size of `--forward`
//! (crops per network call inside one encode call). Threads: rayon's global pool,
//! `RAYON_NUM_THREADS=2` pins it. The load average is printed before and after, and each
//! Lite0 row gets its speed against the burn row of the same size and forward batch (so list
//! `burn` first).
//!
//! The crops are 64x96 procedural packages (resized to the encoder's input inside `encode`,
//! which is timed too); each encoder gets one warm-up call, then the best of three timed calls
//! over all crops is reported (and crops per CPU-second over the three, a figure that the
//! machine's other load changes less than wall time), for `encode` (every concept slice) and for
//! `encode_concept(Colour)` (only what the colour rule needs: the ViT-CM(-DWT) colour path
//! skips the content encoders).

use std::path::{Path, PathBuf};
use std::time::Instant;

use shelfbot::perception::efficientnet::{Lite0Impl, LiteEncoder};
use shelfbot::perception::{
    load_encoder, render_shelf, Appearance, Concept, ConceptEncoder, RowSpec, ShelfSpec, SlotSpec,
    ENCODERS,
};

/// The command line.
struct Args {
    crops: usize,
    models: PathBuf,
    sizes: Vec<u32>,
    batch: usize,
    forward: Vec<usize>,
    impls: Vec<Lite0Impl>,
    encoders: Vec<String>,
}

fn list<T: std::str::FromStr>(v: Option<String>, what: &str) -> anyhow::Result<Vec<T>> {
    let v = v.ok_or_else(|| anyhow::anyhow!("{what} needs a value"))?;
    v.split(',')
        .map(|x| {
            x.trim()
                .parse()
                .map_err(|_| anyhow::anyhow!("{what}: bad item `{x}`"))
        })
        .collect()
}

fn parse_impl(s: &str) -> anyhow::Result<Lite0Impl> {
    match s {
        "direct" => Ok(Lite0Impl::Direct),
        "burn" => Ok(Lite0Impl::Burn),
        other => anyhow::bail!("--impl: `{other}` is neither direct nor burn"),
    }
}

fn parse_args() -> anyhow::Result<Args> {
    let mut a = Args {
        crops: 240,
        models: PathBuf::from("models"),
        sizes: vec![64, 96, 128, 160, 224],
        batch: 8,
        forward: vec![8],
        impls: vec![Lite0Impl::Burn, Lite0Impl::Direct],
        encoders: ENCODERS.iter().map(|s| s.to_string()).collect(),
    };
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        match flag.as_str() {
            "--crops" => a.crops = list(args.next(), "--crops")?[0],
            "--models" => a.models = args.next().map(PathBuf::from).unwrap_or(a.models),
            "--batch" => a.batch = list::<usize>(args.next(), "--batch")?[0].max(1),
            "--sizes" => a.sizes = list(args.next(), "--sizes")?,
            "--forward" => a.forward = list(args.next(), "--forward")?,
            "--encoders" => a.encoders = list(args.next(), "--encoders")?,
            "--impl" => {
                a.impls = list::<String>(args.next(), "--impl")?
                    .iter()
                    .map(|s| parse_impl(s))
                    .collect::<anyhow::Result<_>>()?
            }
            other => anyhow::bail!(
                "unknown argument `{other}` (--crops N, --models DIR, --batch N, --sizes LIST, \
                 --forward LIST, --impl LIST, --encoders LIST)"
            ),
        }
    }
    Ok(a)
}

/// `n` crops of procedural packages, cut from a rendered shelf of 8 items per row.
fn bench_crops(n: usize) -> anyhow::Result<Vec<image::RgbImage>> {
    let rows = (0..n.div_ceil(8))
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
    Ok(shelf
        .rows
        .iter()
        .flat_map(|r| r.boxes.iter())
        .take(n)
        .map(|b| {
            image::imageops::crop_imm(&shelf.image, b.bbox.x, b.bbox.y, b.bbox.w, b.bbox.h)
                .to_image()
        })
        .collect())
}

/// One row of the table: an encoder and how it was built.
struct Config {
    label: String,
    lite: Option<(u32, Lite0Impl, usize)>,
    encoder: Box<dyn ConceptEncoder>,
}

/// Every encoder of `--encoders`; Lite0 once per size x implementation x forward batch.
fn configs(a: &Args) -> Vec<Config> {
    let mut out = Vec::new();
    for name in &a.encoders {
        if name != "efficientnet-lite0" {
            match load_encoder(name, &a.models) {
                Ok(encoder) => out.push(Config {
                    label: name.clone(),
                    lite: None,
                    encoder,
                }),
                Err(e) => eprintln!("skipping {name}: {e}"),
            }
            continue;
        }
        for &size in &a.sizes {
            for &imp in &a.impls {
                for &fw in &a.forward {
                    match LiteEncoder::load_with(&a.models, size, imp, fw) {
                        Ok(enc) => out.push(Config {
                            label: format!("{name} {} @ {size} px, forward {fw}", imp.name()),
                            lite: Some((size, imp, fw)),
                            encoder: Box::new(enc),
                        }),
                        Err(e) => eprintln!("skipping {name} @ {size}: {e}"),
                    }
                }
            }
        }
    }
    out
}

/// This process's CPU time (user + system, all threads) in seconds, from `/proc/self/stat`
/// (0 where it cannot be read).
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // fields after the `(comm)`: state is field 3, utime 14 and stime 15 (clock ticks, 100/s)
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<f64> = rest
        .split_whitespace()
        .skip(11)
        .take(2)
        .filter_map(|v| v.parse().ok())
        .collect();
    f.iter().sum::<f64>() / 100.0
}

/// One timing: best wall time of three passes, and the CPU seconds of all three.
struct Timing {
    wall: f64,
    cpu: f64,
}

/// Best of three timed passes over `crops`, `batch` crops per call, after one warm-up call.
fn time(
    enc: &dyn ConceptEncoder,
    crops: &[image::RgbImage],
    batch: usize,
    colour_only: bool,
) -> anyhow::Result<Timing> {
    let run = |c: &[image::RgbImage]| {
        if colour_only {
            enc.encode_concept(c, Concept::Colour)
        } else {
            enc.encode(c)
        }
    };
    run(&crops[..crops.len().min(batch)])?;
    let cpu0 = cpu_seconds();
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
    Ok(Timing {
        wall: best,
        cpu: (cpu_seconds() - cpu0) / 3.0,
    })
}

fn load_average() -> String {
    std::fs::read_to_string(Path::new("/proc/loadavg"))
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

fn main() -> anyhow::Result<()> {
    let a = parse_args()?;
    let crops = bench_crops(a.crops)?;
    println!("batch: {} crops per encode call", a.batch);
    println!(
        "threads: {} (RAYON_NUM_THREADS={}); load average before: {}",
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "unset".into()),
        load_average()
    );
    println!("| encoder | crops | all concepts: best of 3 (s) | crops/s | crops per CPU-s | colour only: best of 3 (s) | crops/s | vs burn |");
    println!("|---|---|---|---|---|---|---|---|");
    let mut burn_speed = std::collections::HashMap::new();
    for c in configs(&a) {
        let all = time(c.encoder.as_ref(), &crops, a.batch, false)?;
        let colour = time(c.encoder.as_ref(), &crops, a.batch, true)?;
        let n = crops.len() as f64;
        let speed = n / all.wall;
        let ratio = match c.lite {
            Some((size, Lite0Impl::Burn, fw)) => {
                burn_speed.insert((size, fw), speed);
                "1.00".to_string()
            }
            Some((size, _, fw)) => burn_speed
                .get(&(size, fw))
                .map_or("-".into(), |b| format!("{:.2}", speed / b)),
            None => "-".into(),
        };
        println!(
            "| {} | {n} | {:.3} | {speed:.0} | {:.0} | {:.3} | {:.0} | {ratio} |",
            c.label,
            all.wall,
            n / all.cpu.max(1e-9),
            colour.wall,
            n / colour.wall
        );
    }
    println!("load average after: {}", load_average());
    Ok(())
}
