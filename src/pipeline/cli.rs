//! `shelfbot run` and `shelfbot kb`.

use super::{Event, RunOptions};
use crate::scenario::Scenario;
use anyhow::Context;
use clap::Args;
use std::path::PathBuf;

/// `shelfbot run SCENARIO [--out DIR] [--driver mock|rtde://HOST]`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scenario YAML.
    pub scenario: PathBuf,
    /// Where to write `report.json` (default `out/<scenario name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The robot backend: `mock` (in-process kinematic mock).
    #[arg(long, default_value = "mock")]
    pub driver: String,
}

/// `shelfbot kb SCENARIO --emit-problem`.
#[derive(Debug, Args)]
pub struct KbArgs {
    /// The scenario YAML.
    pub scenario: PathBuf,
    /// Print the PDDL problem the KB produces.
    #[arg(long)]
    pub emit_problem: bool,
}

fn print_event(e: &Event) {
    match e {
        Event::StageStarted(s) => println!("== {s}"),
        Event::StageFinished(s, ms) => println!("   {s} done in {ms:.1} ms"),
        Event::Anomaly(a) => println!(
            "   anomaly: {} in {} ({}, slot {}, score {:.3}){}",
            a.item.as_deref().unwrap_or("vacant row"),
            a.row,
            serde_json::to_value(a.kind)
                .ok()
                .and_then(|v| v.as_str().map(String::from))
                .unwrap_or_default(),
            a.slot,
            a.score,
            a.belongs_to
                .as_ref()
                .map(|r| format!(", looks like row {r}"))
                .unwrap_or_default()
        ),
        Event::Correction(c) => println!(
            "   goal: {} from {} to {} ({})",
            c.item, c.from, c.to, c.reason
        ),
        Event::Plan(steps, cost) => {
            println!("   plan ({} actions, cost {cost}):", steps.len());
            for (k, s) in steps.iter().enumerate() {
                println!("     {k:>2}. {s}");
            }
        }
        Event::Executed(a) => println!(
            "   [{}] {} {} ({:.1} s): {}",
            a.index, a.action, a.status, a.duration_s, a.detail
        ),
    }
}

/// Runs `run`; returns the process exit code (0 only when `expect:` holds).
pub fn run(args: &RunArgs) -> anyhow::Result<u8> {
    if args.driver != "mock" {
        anyhow::bail!(
            "driver `{}` is not available yet; use `--driver mock`",
            args.driver
        );
    }
    let scenario = Scenario::load(&args.scenario)?;
    println!(
        "scenario {}: {}",
        scenario.spec.name, scenario.spec.description
    );
    let report = super::run(&scenario, &RunOptions::default(), &mut print_event)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&scenario.spec.name));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let path = out.join("report.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", path.display()))?;
    if let Some(img) = report.perception.annotated_image() {
        let png = out.join("shelf.png");
        img.save(&png)
            .with_context(|| format!("writing {}", png.display()))?;
        println!("shelf image: {}", png.display());
    }
    for e in &report.expect {
        println!(
            "   expect {} at {}: {}",
            e.item,
            e.expected,
            if e.ok { "ok" } else { "NOT MET" }
        );
    }
    println!("report: {}", path.display());
    if report.success {
        println!("success");
        Ok(0)
    } else {
        println!(
            "FAILED: {}",
            report.reason.as_deref().unwrap_or("expectations not met")
        );
        Ok(1)
    }
}

/// Runs `kb`; returns the process exit code.
pub fn kb(args: &KbArgs) -> anyhow::Result<u8> {
    let scenario = Scenario::load(&args.scenario)?;
    let domain_path = scenario.domain_path();
    let text = std::fs::read_to_string(&domain_path)
        .with_context(|| format!("reading {}", domain_path.display()))?;
    let domain = crate::planner::parse_domain(&text, &domain_path.display().to_string())?;
    let perception = super::perceive::perceive(&scenario);
    let mut kb = super::knowledge::store_kb(&domain, &scenario)?;
    super::knowledge::add_goal(&mut kb, &scenario, &perception)?;
    let name = scenario.spec.name.replace(['_', ' '], "-");
    if args.emit_problem {
        print!("{}", kb.emit_problem(&name));
    } else {
        for (o, t) in kb.objects() {
            println!("{o} - {t}");
        }
        for f in kb.facts() {
            println!("{f}");
        }
        for g in kb.goal() {
            println!("goal {g}");
        }
    }
    Ok(0)
}
