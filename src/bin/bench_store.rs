//! Store scale: the whole pipeline (`shelfbot run` on the in-process mock) on generated
//! stores from 30 to about 2,000 items.
//!
//! `cargo run --release --bin bench_store -- [--sizes small|all] [--reference SECONDS]
//! [--seed N] [--budget S]` prints one row per store: items, rows, anomalies, grounded
//! operators of the first planning call, the wall time of each stage, the first and final
//! plan cost, the longest planning call against its budget, replans, success and the whole
//! run's wall time; then how each stage's time grows with the number of items (the slope of
//! log time over log items between the smallest and the largest store). `--reference S` also
//! runs A* with LM-cut for up to S seconds on the first planning task and reports the final
//! cost against it (the plan-quality figure of docs/benchmarks.md; 300 there).

use shelfbot::pipeline::{self, RunOptions};
use shelfbot::planner::{PlanOutcome, Planner, PlannerConfig};
use shelfbot::scenario::generate::Store;
use shelfbot::scenario::Scenario;
use shelfbot::skills::exec::KnowledgeStore;
use std::time::{Duration, Instant};

/// (shelves, rows per shelf, slots per row, anomalies).
const SIZES: &[(usize, usize, usize, usize)] = &[
    (2, 3, 7, 3),
    (6, 3, 12, 5),
    (12, 3, 14, 8),
    (24, 3, 14, 10),
    (56, 3, 14, 20),
];

struct Row {
    items: usize,
    rows: usize,
    anomalies: usize,
    ground_ops: usize,
    stages: [f64; 4],
    first: f64,
    last: f64,
    max_plan_ms: f64,
    replans: usize,
    success: bool,
    wall_s: f64,
    reference: Option<(f64, bool)>,
}

fn main() -> anyhow::Result<()> {
    let mut sizes = SIZES.to_vec();
    let mut reference: Option<f64> = None;
    let mut seed = 1u64;
    let mut budget = 2.0f64;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = |name: &str| {
            args.next()
                .ok_or_else(|| anyhow::anyhow!("{name} takes a value"))
        };
        match a.as_str() {
            "--sizes" => match value("--sizes")?.as_str() {
                "small" => sizes.truncate(3),
                "all" => {}
                other => anyhow::bail!("--sizes {other}: small or all"),
            },
            "--reference" => reference = Some(value("--reference")?.parse()?),
            "--seed" => seed = value("--seed")?.parse()?,
            "--budget" => budget = value("--budget")?.parse()?,
            other => anyhow::bail!(
                "unknown argument `{other}` (--sizes small|all, --reference S, --seed N, --budget S)"
            ),
        }
    }
    let dir = tempfile_dir()?;
    let mut rows = Vec::new();
    for &(shelves, r, slots, anomalies) in &sizes {
        let store = Store {
            shelves,
            rows: r,
            slots,
            free: 2,
            anomalies,
            seed,
            robots: 1,
        };
        let path = dir.join(format!("store-{shelves}x{r}x{slots}.yaml"));
        std::fs::write(&path, store.generate()?)?;
        let row = measure(&path, budget, reference)?;
        eprintln!(
            "{} items: {:.1} s, {}",
            row.items,
            row.wall_s,
            if row.success { "success" } else { "FAILED" }
        );
        rows.push(row);
    }
    print_table(&rows, budget, reference);
    Ok(())
}

fn tempfile_dir() -> anyhow::Result<std::path::PathBuf> {
    let d = std::env::temp_dir().join(format!("shelfbot-bench-store-{}", std::process::id()));
    std::fs::create_dir_all(&d)?;
    Ok(d)
}

fn measure(path: &std::path::Path, budget: f64, reference: Option<f64>) -> anyhow::Result<Row> {
    let t0 = Instant::now();
    let s = Scenario::load(path)?;
    let mut options = RunOptions::default();
    let mut spec = s.spec.planning;
    spec.budget_s = budget;
    options.planner = Some(pipeline::planner_config(&spec));
    let report = pipeline::run(&s, &options, &mut |_| {})?;
    let wall_s = t0.elapsed().as_secs_f64();
    let stage = |k: &str| report.stages_ms.get(k).copied().unwrap_or(0.0);
    let first = report.planning.first();
    let reference = match reference {
        Some(limit) => reference_cost(&s, limit)?,
        None => None,
    };
    Ok(Row {
        items: s.world.items.len(),
        rows: s.world.rows.len(),
        anomalies: report.anomalies.len(),
        ground_ops: first.map_or(0, |p| p.ground_ops),
        stages: [
            stage("perception"),
            stage("knowledge"),
            stage("planning"),
            stage("execution"),
        ],
        first: first.map_or(0.0, |p| p.first_cost),
        last: first.map_or(0.0, |p| p.final_cost),
        max_plan_ms: report
            .planning
            .iter()
            .map(|p| p.time_ms)
            .fold(0.0, f64::max),
        replans: report.replans.len(),
        success: report.success,
        wall_s,
        reference,
    })
}

/// A* with LM-cut for up to `limit` seconds on the first planning task: (cost, proven).
fn reference_cost(s: &Scenario, limit: f64) -> anyhow::Result<Option<(f64, bool)>> {
    let package = pipeline::scenario_package(s)?;
    let domain = package.domain.clone();
    let perception = pipeline::perceive::perceive(s);
    let mut kb = pipeline::knowledge::store_kb(&domain, s)?;
    pipeline::knowledge::add_goal(&mut kb, s, &perception, &package)?;
    let knowledge = pipeline::knowledge::StoreKnowledge::new(kb, &domain, s, "reference");
    let config = PlannerConfig {
        timeout: Some(Duration::from_secs_f64(limit)),
        ..PlannerConfig::astar("lmcut")
    };
    let r = Planner::new(config).plan(&domain, &knowledge.problem())?;
    Ok(match r.outcome {
        PlanOutcome::Found(p) => Some((p.cost, true)),
        _ => None,
    })
}

/// The slope of log(y) over log(x) between the first and the last point.
fn growth(x: &[f64], y: &[f64]) -> String {
    match (x.first(), x.last(), y.first(), y.last()) {
        (Some(&x0), Some(&x1), Some(&y0), Some(&y1)) if x1 > x0 && y0 > 0.0 && y1 > 0.0 => {
            format!("{:.2}", (y1 / y0).ln() / (x1 / x0).ln())
        }
        _ => "-".into(),
    }
}

fn print_table(rows: &[Row], budget: f64, reference: Option<f64>) {
    let profile = if cfg!(debug_assertions) {
        "dev/test build (crate opt-level 0)"
    } else {
        "release build"
    };
    println!(
        "store scale, {profile}, planning budget {budget} s, {} thread(s) available",
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    println!("| items | rows | anomalies | ground ops | perception s | knowledge ms | planning s | execution s | first cost | final cost | longest plan call s | replans | success | run s |{}", if reference.is_some() { " A*+LM-cut cost | final / A* |" } else { "" });
    println!(
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|{}",
        if reference.is_some() { "---|---|" } else { "" }
    );
    for r in rows {
        let refcol = match (reference, r.reference) {
            (Some(_), Some((c, _))) => format!(" {c} | {:.3} |", r.last / c),
            (Some(l), None) => format!(" none in {l} s | - |"),
            (None, _) => String::new(),
        };
        println!(
            "| {} | {} | {} | {} | {:.2} | {:.1} | {:.2} | {:.2} | {} | {} | {:.2} | {} | {} | {:.1} |{refcol}",
            r.items,
            r.rows,
            r.anomalies,
            r.ground_ops,
            r.stages[0] / 1e3,
            r.stages[1],
            r.stages[2] / 1e3,
            r.stages[3] / 1e3,
            r.first,
            r.last,
            r.max_plan_ms / 1e3,
            r.replans,
            if r.success { "yes" } else { "NO" },
            r.wall_s
        );
    }
    let items: Vec<f64> = rows.iter().map(|r| r.items as f64).collect();
    println!(
        "\ngrowth with the number of items (log-log slope, smallest to largest store; 1 = linear):"
    );
    for (k, name) in ["perception", "knowledge", "planning", "execution"]
        .iter()
        .enumerate()
    {
        let t: Vec<f64> = rows.iter().map(|r| r.stages[k]).collect();
        println!("- {name}: {}", growth(&items, &t));
    }
    let wall: Vec<f64> = rows.iter().map(|r| r.wall_s).collect();
    println!("- whole run: {}", growth(&items, &wall));
}
