//! Time of the pipeline's perception stage (render + classical detection + encoding + the four
//! anomaly rules) per scenario.
//!
//! `cargo run --release --bin bench_scene -- [--runs N] [SCENARIO.yaml ...]` (default: every
//! `scenarios/*.yaml`, 5 runs each). Prints one row per scenario: image size, boxes, anomalies,
//! and the best and median wall time of `perceive` over the runs (after one warm-up call).

use std::time::Instant;

use shelfbot::pipeline::perceive::perceive;
use shelfbot::scenario::Scenario;

fn main() -> anyhow::Result<()> {
    let mut runs = 5usize;
    let mut files = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--runs" => {
                runs = args
                    .next()
                    .and_then(|v| v.parse().ok())
                    .filter(|&n: &usize| n > 0)
                    .ok_or_else(|| anyhow::anyhow!("--runs takes a positive number"))?
            }
            f if f.ends_with(".yaml") => files.push(f.to_string()),
            other => anyhow::bail!("unknown argument `{other}` (--runs N, SCENARIO.yaml ...)"),
        }
    }
    if files.is_empty() {
        let mut v: Vec<String> = std::fs::read_dir("scenarios")?
            .filter_map(|e| e.ok())
            .map(|e| e.path().display().to_string())
            .filter(|p| p.ends_with(".yaml"))
            .collect();
        v.sort();
        files = v;
    }
    let profile = if cfg!(debug_assertions) {
        "dev/test (crate opt-level 0, deps 2)"
    } else {
        "release"
    };
    println!("perception stage, {profile}, {runs} runs after one warm-up");
    println!(
        "| scenario | image | boxes | anomalies | encoder | best ms | median ms |\n|---|---|---|---|---|---|---|"
    );
    for f in &files {
        let s = Scenario::load(f)?;
        let p = perceive(&s);
        if let Some(e) = &p.error {
            anyhow::bail!("{f}: {e}");
        }
        let mut t = Vec::with_capacity(runs);
        for _ in 0..runs {
            let t0 = Instant::now();
            let q = perceive(&s);
            t.push(t0.elapsed().as_secs_f64() * 1e3);
            std::hint::black_box(q);
        }
        t.sort_by(f64::total_cmp);
        let (w, h) = p.image.as_ref().map_or((0, 0), |i| i.dimensions());
        println!(
            "| {} | {w}x{h} | {} | {} | {} | {:.0} | {:.0} |",
            s.spec.name,
            p.rows.iter().map(|r| r.boxes.len()).sum::<usize>(),
            p.anomalies.len(),
            p.encoder,
            t[0],
            t[t.len() / 2]
        );
    }
    Ok(())
}
