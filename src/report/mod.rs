//! # report: the run's record and its renderings
//!
//! Owns the [`Report`] type that `report.json` serialises (and the records of each stage in
//! it), and `report.html`, written by `shelfbot run` next to `report.json`: the shelf image with
//! the detected boxes and the flagged item, the per-item outlier scores as box plots, the
//! store map with the base's path, joint positions and velocities over time, and the plan
//! with each action's status, the failures and the replans. Everything is inline (SVG plots,
//! the PNG as a data URI): the page needs no network.
//!
//! May depend on: world (the map), perception (anomaly and score types), planner (search
//! statistics), skills (executed actions, failures, replans, the motion trace type).

// HTML is written line by line; a trailing `\n` per element keeps the page readable.
#![allow(clippy::write_with_newline)]

pub mod plots;
mod record;
#[cfg(feature = "rerun")]
pub mod rerun_log;

use crate::world::World;
use base64::Engine;
pub use record::{
    BadLine, Correction, ExecutedAction, ExpectResult, Perception, PlanningRecord, Report, Resumed,
};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Escapes text for HTML.
///
/// ```
/// assert_eq!(shelfbot::report::escape("<a & b>"), "&lt;a &amp; b&gt;");
/// ```
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

const STYLE: &str = "body{font-family:sans-serif;margin:24px;max-width:1300px;color:#222}\
h1{margin-bottom:4px}h2{border-bottom:1px solid #ccc;padding-bottom:3px;margin-top:28px}\
table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:3px 8px;\
font-size:14px;text-align:left}th{background:#f0f0f0}.ok{color:#1a7f37;font-weight:bold}\
.bad{color:#c62828;font-weight:bold}.plot{overflow-x:auto}img.shelf{max-width:100%;\
border:1px solid #ccc}code{font-size:13px}";

/// The HTML page of a run: `world` is the store the run was in (for the map), `description`
/// the scenario's, `shelf_png` the rendered shelf with boxes (PNG bytes), if any.
///
/// ```no_run
/// let s = shelfbot::scenario::Scenario::load("scenarios/misplaced_item.yaml").unwrap();
/// let r = shelfbot::pipeline::run(&s, &Default::default(), &mut |_| {}).unwrap();
/// let page = shelfbot::report::html(&r, &s.world, &s.spec.description, None);
/// assert!(page.contains("<svg"));
/// ```
pub fn html(report: &Report, world: &World, description: &str, shelf_png: Option<&[u8]>) -> String {
    let mut h = String::new();
    outcome_section(&mut h, report, description);
    perception_section(&mut h, report, shelf_png);
    decision_section(&mut h, report);
    execution_section(&mut h, report, world);
    expect_section(&mut h, report);
    h.push_str("</body></html>\n");
    h
}

/// The page head, the outcome, a resumption, the driver and the stage times.
fn outcome_section(h: &mut String, report: &Report, description: &str) {
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>shelfbot: {}</title><style>{STYLE}</style></head><body>\n",
        escape(&report.scenario)
    );
    let _ = write!(
        h,
        "<h1>{}</h1><p>{}</p><p id=\"outcome\" class=\"{}\">{}</p>",
        escape(&report.scenario),
        escape(description),
        if report.success { "ok" } else { "bad" },
        if report.success {
            "success".to_string()
        } else {
            format!(
                "FAILED: {}",
                escape(report.reason.as_deref().unwrap_or("expectations not met"))
            )
        }
    );
    if let Some(r) = &report.resumed {
        let _ = write!(
            h,
            "<p id=\"resumed\">resumed ({} time{}) after {} actions{}{}; plan from there: {} actions</p>",
            r.times,
            if r.times == 1 { "" } else { "s" },
            r.after_actions,
            r.previous_interruption
                .as_ref()
                .map(|s| format!(", stopped by {}", escape(s)))
                .unwrap_or_default(),
            if r.uncertain.is_empty() {
                String::new()
            } else {
                format!("; re-observed after {}", escape(&r.uncertain.join(", ")))
            },
            r.plan.len()
        );
    }
    let _ = write!(
        h,
        "<p>driver <code>{}</code>; plan cost {}; ",
        escape(&report.driver),
        report.plan_cost
    );
    for (k, v) in &report.stages_ms {
        let _ = write!(h, "{} {:.1} ms; ", escape(k), v);
    }
    h.push_str("</p>\n");
}

/// What the robot saw: the shelf image, the perception configuration, the anomalies and the
/// outlier scores per row.
fn perception_section(h: &mut String, report: &Report, shelf_png: Option<&[u8]>) {
    h.push_str("<h2>What the robot saw</h2>\n");
    match shelf_png {
        Some(png) => {
            let _ = write!(
                h,
                "<img id=\"shelf\" class=\"shelf\" alt=\"rendered shelf with detected boxes, flagged in red\" src=\"data:image/png;base64,{}\">\n",
                base64::engine::general_purpose::STANDARD.encode(png)
            );
        }
        None => h.push_str("<p>(no shelf image was written for this run)</p>\n"),
    }
    let p = &report.perception;
    let _ = write!(
        h,
        "<p id=\"perception-config\">products found by the <code>{}</code> detector, embedded by <code>{}</code>{}</p>\n",
        escape(&p.detector),
        escape(if p.encoder.is_empty() { "-" } else { &p.encoder }),
        p.error
            .as_deref()
            .map(|e| format!("; perception failed: {}", escape(e)))
            .unwrap_or_default()
    );
    h.push_str("<table id=\"anomalies\"><tr><th>kind</th><th>row</th><th>slot</th><th>item</th><th>score</th><th>belongs to</th><th>why</th></tr>");
    for a in &report.anomalies {
        let kind = &a.kind;
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.3}</td><td>{}</td><td>{}</td></tr>",
            escape(kind),
            escape(&a.row),
            a.slot,
            escape(a.item.as_deref().unwrap_or("-")),
            a.score,
            escape(a.belongs_to.as_deref().unwrap_or("-")),
            escape(&a.reason)
        );
    }
    h.push_str("</table>\n");
    let rows: Vec<plots::RowScores<'_>> = report
        .perception
        .rows
        .iter()
        .filter_map(|r| {
            r.report.as_ref().map(|rep| plots::RowScores {
                row: &r.row,
                items: &r.items,
                report: rep,
            })
        })
        .collect();
    let _ = write!(
        h,
        "<h3>Outlier scores per row</h3><div class=\"plot\" id=\"scores\">{}</div>\n",
        plots::scores_svg(&rows)
    );
}

/// What it decided: the corrections and the plan.
fn decision_section(h: &mut String, report: &Report) {
    h.push_str("<h2>What it decided</h2><table id=\"corrections\"><tr><th>item</th><th>from</th><th>to</th><th>why</th></tr>");
    for c in &report.corrections {
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(&c.item),
            escape(&c.from),
            escape(&c.to),
            escape(&c.reason)
        );
    }
    h.push_str("</table>\n<h3>Plan</h3><ol id=\"plan\">");
    for s in &report.plan {
        let _ = write!(h, "<li><code>{}</code></li>", escape(s));
    }
    h.push_str("</ol>\n");
}

/// What it did: the executed actions, the failures, the replans, the notes and the motion.
fn execution_section(h: &mut String, report: &Report, world: &World) {
    h.push_str("<h2>What it did</h2><table id=\"executed\"><tr><th>plan</th><th>#</th><th>action</th><th>status</th><th>time (s)</th><th>detail</th></tr>");
    for a in &report.executed {
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td><td><code>{}</code></td><td class=\"{}\">{}</td><td>{:.1}</td><td>{}</td></tr>",
            a.plan,
            a.index,
            escape(&a.action),
            if a.status == "success" { "ok" } else { "bad" },
            escape(&a.status),
            a.duration_s,
            escape(&a.detail)
        );
    }
    h.push_str("</table>\n");
    if !report.failures.is_empty() {
        h.push_str("<h3>Failures</h3><table id=\"failures\"><tr><th>plan</th><th>action</th><th>kind</th><th>detail</th><th>learnt</th></tr>");
        for f in &report.failures {
            let kind = serde_json::to_value(f.kind)
                .ok()
                .and_then(|v| v.as_str().map(String::from))
                .unwrap_or_default();
            let _ = write!(
                h,
                "<tr><td>{}</td><td><code>{}</code></td><td class=\"bad\">{}</td><td>{}</td><td><code>{}</code></td></tr>",
                f.plan,
                escape(&f.action),
                escape(&kind),
                escape(&f.detail),
                escape(&f.learnt.join(" "))
            );
        }
        h.push_str("</table>\n");
    }
    for r in &report.replans {
        let _ = write!(
            h,
            "<h3>Replan {} (after failure {}, cost {})</h3><ol class=\"replan\">",
            r.plan,
            r.after_failure + 1,
            r.cost + 0.0
        );
        for s in &r.steps {
            let _ = write!(h, "<li><code>{}</code></li>", escape(s));
        }
        h.push_str("</ol>\n");
    }
    for n in &report.notes {
        let _ = write!(h, "<p class=\"bad\">note: {}</p>", escape(n));
    }
    let _ = write!(
        h,
        "<h3>Base path</h3><div class=\"plot\" id=\"map\">{}</div>\n<h3>Arm motion</h3><div class=\"plot\" id=\"joints\">{}</div>\n",
        plots::map_svg(world, &report.trace),
        plots::joints_svg(&report.trace)
    );
}

/// The `expect:` checks and what the knowledge base learnt.
fn expect_section(h: &mut String, report: &Report) {
    h.push_str("<h2>Expectations</h2><table id=\"expect\"><tr><th>item</th><th>expected</th><th>found</th><th></th></tr>");
    for e in &report.expect {
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td class=\"{}\">{}</td></tr>",
            escape(&e.item),
            escape(&e.expected),
            escape(e.found.as_deref().unwrap_or("-")),
            if e.ok { "ok" } else { "bad" },
            if e.ok { "ok" } else { "NOT MET" }
        );
    }
    h.push_str("</table>\n");
    if !report.observations.is_empty() {
        let _ = write!(
            h,
            "<details><summary>{} observations learnt by the knowledge base</summary><p><code>{}</code></p></details>\n",
            report.observations.len(),
            escape(&report.observations.join(" "))
        );
    }
}

/// Writes `dir/report.html` (the shelf image is read from `dir/shelf.png` when present).
pub fn write(
    dir: &Path,
    report: &Report,
    world: &World,
    description: &str,
) -> std::io::Result<PathBuf> {
    let png = std::fs::read(dir.join("shelf.png")).ok();
    let path = dir.join("report.html");
    std::fs::write(&path, html(report, world, description, png.as_deref()))?;
    Ok(path)
}
