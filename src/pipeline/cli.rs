//! `shelfbot run` and `shelfbot kb`.

use super::{Event, RunOptions};
use crate::perception::cli::DetectorArgs;
use crate::perception::Detector;
use crate::scenario::Scenario;
use anyhow::Context;
use clap::Args;
use std::path::{Path, PathBuf};

/// `shelfbot run SCENARIO [--out DIR] [--driver mock|rtde://HOST] [--detector classical|onnx|centernet]`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scenario YAML.
    pub scenario: PathBuf,
    /// Where to write `report.json` (default `out/<scenario name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The robot: `mock` (the in-process kinematic mock, honours every `faults:` entry), or
    /// `rtde://HOST[:PORT]` (a UR controller or `shelfbot mock-ur` over RTDE; only the world
    /// faults, `blocked-cell` and `missing-item`, apply there).
    #[arg(long, default_value = "mock")]
    pub driver: String,
    /// Also log the run to a rerun recording (`.rrd`; needs the `rerun` cargo feature).
    #[arg(long, value_name = "FILE.rrd")]
    pub rerun: Option<PathBuf>,
    /// Product localisation of the perception stage and of the row scans.
    #[command(flatten)]
    pub localise: DetectorArgs,
    /// Carry on the interrupted run whose journal is `DIR/journal.jsonl` (`--out DIR`): from
    /// the state after its last finished action, re-observing what is uncertain.
    #[arg(long)]
    pub resume: bool,
}

/// `shelfbot kb SCENARIO --emit-problem`.
#[derive(Debug, Args)]
pub struct KbArgs {
    /// The scenario YAML.
    pub scenario: PathBuf,
    /// Print the PDDL problem the KB produces (the whole store).
    #[arg(long)]
    pub emit_problem: bool,
    /// With --emit-problem: the problem the planner gets, over the goal-relevant objects only
    /// (the items a goal names, the rows they are on or go to, the buffer, the robot).
    #[arg(long, requires = "emit_problem")]
    pub relevant: bool,
    /// Product localisation of the perception stage.
    #[command(flatten)]
    pub localise: DetectorArgs,
}

/// Live progress: a bar over the plan's actions (on a terminal) and one line per event (always,
/// printed above the bar).
struct Progress {
    bar: indicatif::ProgressBar,
}

impl Progress {
    fn new() -> Self {
        let bar = indicatif::ProgressBar::new_spinner();
        bar.enable_steady_tick(std::time::Duration::from_millis(120));
        Progress { bar }
    }

    fn on(&self, e: &Event) {
        match e {
            Event::StageStarted(s) => self.bar.set_message(s.to_string()),
            Event::Plan(steps, _) => {
                self.bar.set_style(
                    indicatif::ProgressStyle::with_template(
                        "{spinner} {msg:12} [{bar:30}] {pos}/{len} actions",
                    )
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                    .progress_chars("=> "),
                );
                self.bar.set_length(steps.len() as u64);
            }
            Event::Executed(_) => self.bar.inc(1),
            Event::Replan(r) => {
                let pos = self.bar.position();
                self.bar.set_length(pos + r.steps.len() as u64);
            }
            _ => {}
        }
        self.bar.suspend(|| print_event(e));
    }
}

fn print_event(e: &Event) {
    match e {
        Event::StageStarted(s) => println!("== {s}"),
        Event::StageFinished(s, ms) => println!("   {s} done in {ms:.1} ms"),
        Event::Anomaly(a) => println!(
            "   anomaly: {} in {} ({}, slot {}, score {:.3}){}",
            a.item.as_deref().unwrap_or("empty slots"),
            a.row,
            a.kind,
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
            "   [{}.{}] {} {} ({:.1} s){}",
            a.plan,
            a.index,
            a.action,
            a.status,
            a.duration_s,
            if a.detail.is_empty() {
                String::new()
            } else {
                format!(": {}", a.detail)
            }
        ),
        Event::Failure(f) => println!(
            "   failure ({}): {}{}",
            serde_json::to_value(f.kind)
                .ok()
                .and_then(|v| v.as_str().map(String::from))
                .unwrap_or_default(),
            f.detail,
            if f.learnt.is_empty() {
                String::new()
            } else {
                format!("; learnt {}", f.learnt.join(" "))
            }
        ),
        Event::Planned(p) => println!("   {}", planning_line(p)),
        Event::Snapshot(_) => {}
        Event::Replan(r) => {
            println!(
                "   replan {} ({} actions, cost {}; {}):",
                r.plan,
                r.steps.len(),
                r.cost + 0.0,
                planning_line(&super::PlanningRecord::new(r.plan, r.found, &r.search, 0.0))
            );
            for (k, s) in r.steps.iter().enumerate() {
                println!("     {k:>2}. {s}");
            }
        }
    }
}

/// One planning call in words: time, costs, improvements, optimality, task size.
fn planning_line(p: &super::PlanningRecord) -> String {
    let budget = if p.budget_s > 0.0 {
        format!(" of {} s", p.budget_s)
    } else {
        String::new()
    };
    if !p.found {
        return format!("no plan in {:.0} ms{budget}", p.time_ms);
    }
    format!(
        "planned in {:.0} ms{budget}: first cost {}, final cost {} after {} improvement{}, optimality {}; {} ground operators",
        p.time_ms,
        p.first_cost,
        p.final_cost,
        p.improvements,
        if p.improvements == 1 { "" } else { "s" },
        if p.proven_optimal { "proven" } else { "not proven" },
        p.ground_ops
    )
}

/// The detector of `--detector`, its model loaded, so that a bad choice fails before the run.
fn prepared_detector(args: &DetectorArgs) -> anyhow::Result<Detector> {
    let d = args.detector()?;
    d.prepare()
        .with_context(|| format!("--detector {}", d.name()))?;
    Ok(d)
}

/// Runs `run`; returns the process exit code (0 only when `expect:` holds).
pub fn run(args: &RunArgs) -> anyhow::Result<u8> {
    let driver: super::DriverSpec = args.driver.parse().map_err(anyhow::Error::msg)?;
    if args.rerun.is_some() && !cfg!(feature = "rerun") {
        anyhow::bail!(
            "--rerun needs shelfbot built with the `rerun` feature: cargo run --release --features rerun -- run ..."
        );
    }
    let detector = prepared_detector(&args.localise)?;
    let scenario = Scenario::load(&args.scenario)?;
    println!(
        "scenario {}: {}",
        scenario.spec.name, scenario.spec.description
    );
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&scenario.spec.name));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let journal_path = out.join(super::journal::FILE_NAME);
    let resume = if args.resume {
        Some(resume_from(&journal_path, &scenario, &driver)?)
    } else {
        None
    };
    let interrupt = crate::skills::exec::Interrupt::default();
    let raised = interrupt.clone();
    crate::signals::watch(move |s| raised.raise(s.name()), stop_command(&driver))
        .context("installing the SIGINT/SIGTERM handlers")?;
    let options = RunOptions {
        driver,
        detector,
        interrupt,
        journal: Some(journal_path),
        resume,
        ..RunOptions::default()
    };
    let progress = Progress::new();
    let report = super::run(&scenario, &options, &mut |e| progress.on(e));
    progress.bar.finish_and_clear();
    let report = report?;
    let (path, html) = write_outputs(&out, &report, &scenario)?;
    #[cfg(feature = "rerun")]
    if let Some(rrd) = &args.rerun {
        write_rerun(rrd, &out, &report, &scenario)?;
    }
    print_outcome(args, &out, &report, &path, &html)
}

/// The interrupted run whose journal is `journal_path`, with a note when it drove another
/// robot.
fn resume_from(
    journal_path: &Path,
    scenario: &Scenario,
    driver: &super::DriverSpec,
) -> anyhow::Result<super::ResumePoint> {
    let r = resume_point(journal_path, scenario)?;
    let now = super::driver_name(driver);
    if r.driver != now {
        println!(
            "   note: the interrupted run drove {}, this one drives {now}",
            r.driver
        );
    }
    Ok(r)
}

/// Writes `report.json`, `shelf.png` and `report.html` into `out`; returns the paths of the
/// JSON and the HTML.
fn write_outputs(
    out: &Path,
    report: &super::Report,
    scenario: &Scenario,
) -> anyhow::Result<(PathBuf, PathBuf)> {
    let path = out.join("report.json");
    super::journal::write_atomic(&path, serde_json::to_string_pretty(report)?.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    // The rendered shelf with the detected boxes (flagged in red); report.html embeds it.
    if let Some(img) = report.perception.annotated_image() {
        let png = out.join("shelf.png");
        img.save(&png)
            .with_context(|| format!("writing {}", png.display()))?;
        println!("shelf image: {}", png.display());
    }
    let html = crate::report::write(out, report, &scenario.world, &scenario.spec.description)
        .with_context(|| format!("writing {}", out.join("report.html").display()))?;
    Ok((path, html))
}

/// Writes the run to the rerun recording `rrd`, with the shelf image written into `out`.
#[cfg(feature = "rerun")]
fn write_rerun(
    rrd: &Path,
    out: &Path,
    report: &super::Report,
    scenario: &Scenario,
) -> anyhow::Result<()> {
    let png = std::fs::read(out.join("shelf.png")).ok();
    crate::report::rerun_log::write_rrd(rrd, report, &scenario.world, png.as_deref())
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", rrd.display()))?;
    println!("rerun recording: {}", rrd.display());
    Ok(())
}

/// Prints the notes, the `expect:` checks and the outcome; returns the exit code.
fn print_outcome(
    args: &RunArgs,
    out: &Path,
    report: &super::Report,
    path: &Path,
    html: &Path,
) -> anyhow::Result<u8> {
    for n in &report.notes {
        println!("   note: {n}");
    }
    for e in &report.expect {
        println!(
            "   expect {} at {}: {}",
            e.item,
            e.expected,
            if e.ok { "ok" } else { "NOT MET" }
        );
    }
    println!("report: {} and {}", path.display(), html.display());
    if let Some(why) = &report.interrupted {
        println!(
            "INTERRUPTED: {}; carry on with: shelfbot run {} --out {} --resume",
            report.reason.as_deref().unwrap_or(why),
            args.scenario.display(),
            out.display()
        );
        return Ok(crate::signals::Signal::from_name(why).map_or(1, |s| s.exit_code()));
    }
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

/// The interrupted run in `path`, checked against `scenario`; says where it resumes.
fn resume_point(path: &std::path::Path, scenario: &Scenario) -> anyhow::Result<super::ResumePoint> {
    let r = super::ResumePoint::load(path, scenario)?;
    if let Some(bad) = &r.info.journal_problem {
        println!(
            "   journal {}: {bad}; resuming from the lines before it",
            path.display()
        );
    }
    println!(
        "   resuming after {} finished actions{}{}",
        r.executed.len(),
        r.info
            .previous_interruption
            .as_ref()
            .map(|s| format!(" (stopped by {s})"))
            .unwrap_or_default(),
        if r.info.uncertain.is_empty() {
            String::new()
        } else {
            format!("; re-observing after {}", r.info.uncertain.join(", "))
        }
    );
    Ok(r)
}

/// What a second signal sends before the process exits: a dashboard `stop` to a UR controller
/// (at most half a second); nothing for the in-process mock, which ends with the process.
fn stop_command(driver: &super::DriverSpec) -> impl FnOnce() + Send + 'static + use<> {
    let target = match driver {
        super::DriverSpec::Rtde {
            host,
            dashboard_port,
            ..
        } => Some(format!("{host}:{dashboard_port}")),
        super::DriverSpec::Mock => None,
    };
    move || {
        let Some(addr) = target else { return };
        let Ok(rt) = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
        else {
            return;
        };
        let limit = std::time::Duration::from_millis(500);
        let stopped = rt.block_on(async {
            tokio::time::timeout(limit, async {
                let mut d = crate::drivers::dashboard::Dashboard::connect(&addr, limit).await?;
                d.stop().await
            })
            .await
        });
        match stopped {
            Ok(Ok(())) => eprintln!("stop sent to the controller's dashboard at {addr}"),
            Ok(Err(e)) => eprintln!("the stop to the dashboard at {addr} failed: {e}"),
            Err(_) => eprintln!("the dashboard at {addr} did not answer the stop in time"),
        }
    }
}

/// Runs `kb`; returns the process exit code.
pub fn kb(args: &KbArgs) -> anyhow::Result<u8> {
    let scenario = Scenario::load(&args.scenario)?;
    let package = super::scenario_package(&scenario)?;
    let domain = &package.domain;
    let opts = super::perceive::PerceiveOptions {
        detector: prepared_detector(&args.localise)?,
        detections: package.detections(),
        ..Default::default()
    };
    let perception = super::perceive::perceive_or_report(&scenario, &opts);
    let mut kb = super::knowledge::store_kb(domain, &scenario)?;
    super::knowledge::add_goal(&mut kb, &scenario, &perception, &package)?;
    let name = scenario.spec.name.replace(['_', ' '], "-");
    if args.emit_problem && args.relevant {
        use crate::skills::exec::KnowledgeStore;
        let knowledge = super::knowledge::StoreKnowledge::new(kb, domain, &scenario, &name);
        print!("{}", crate::planner::print_problem(&knowledge.problem()));
    } else if args.emit_problem {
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
