//! The report's plots as SVG strings (plotters' SVG backend): per-row outlier scores as box
//! plots, the store map with the base's path, joint positions and velocities over time.

use crate::perception::outlier::OutlierReport;
use crate::skills::store::TraceSample;
use crate::world::World;
use plotters::prelude::*;

/// Plot failures are drawing errors of the SVG backend (they do not happen for in-memory
/// strings, but are reported rather than unwrapped).
type PlotResult = Result<(), Box<dyn std::error::Error>>;

const JOINT_COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// One row's scores for [`scores_svg`].
pub struct RowScores<'a> {
    /// Row id.
    pub row: &'a str,
    /// Item ids in score order.
    pub items: &'a [String],
    /// The outlier rule's report.
    pub report: &'a OutlierReport,
}

/// Per-row box plots of the items' outlier scores, like the paper's figure: the box spans
/// Q1..Q3, the dashed red line is the flagging threshold, flagged items are red and named.
pub fn scores_svg(rows: &[RowScores<'_>]) -> String {
    let mut svg = String::new();
    let width = 260 * rows.len().max(1) as u32;
    let r: PlotResult = (|| {
        let root = SVGBackend::with_string(&mut svg, (width, 320)).into_drawing_area();
        root.fill(&WHITE)?;
        let panels = root.split_evenly((1, rows.len().max(1)));
        for (panel, row) in panels.iter().zip(rows) {
            score_panel(panel, row)?;
        }
        root.present()?;
        Ok(())
    })();
    if r.is_err() {
        tracing::warn!("score plot failed: {r:?}");
    }
    svg
}

/// One row's panel of [`scores_svg`]: the box, the median, the threshold, the items.
fn score_panel(
    panel: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    row: &RowScores<'_>,
) -> PlotResult {
    let rep = row.report;
    let top = rep
        .scores
        .iter()
        .copied()
        .fold(rep.threshold, f64::max)
        .max(1e-9)
        * 1.15;
    let mut chart = ChartBuilder::on(panel)
        .caption(format!("row {}", row.row), ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(24)
        .y_label_area_size(44)
        .build_cartesian_2d(-1.0f64..1.0, 0.0f64..top)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .disable_x_axis()
        .y_desc("score")
        .draw()?;
    let mut sorted = rep.scores.clone();
    sorted.sort_by(f64::total_cmp);
    let median = crate::perception::outlier::quantile_sorted(&sorted, 0.5);
    chart.draw_series(std::iter::once(Rectangle::new(
        [(-0.35, rep.q1), (0.35, rep.q3)],
        RGBColor(200, 220, 240).filled(),
    )))?;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(-0.35, rep.q1), (0.35, rep.q3)],
        BLACK.stroke_width(1),
    )))?;
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(-0.35, median), (0.35, median)],
        BLACK.stroke_width(2),
    )))?;
    chart.draw_series(
        (0..20)
            .map(|k| {
                let a = -0.9 + k as f64 * 0.09;
                PathElement::new(
                    vec![(a, rep.threshold), (a + 0.05, rep.threshold)],
                    RED.stroke_width(2),
                )
            })
            .collect::<Vec<_>>(),
    )?;
    let n = rep.scores.len().max(1) as f64;
    for (k, s) in rep.scores.iter().enumerate() {
        let x = -0.6 + 1.2 * (k as f64 + 0.5) / n;
        let flagged = rep.flagged.contains(&k);
        let style = if flagged {
            RED.filled()
        } else {
            BLACK.filled()
        };
        chart.draw_series(std::iter::once(Circle::new((x, *s), 4, style)))?;
        if flagged {
            let name = row.items.get(k).map_or("?", String::as_str);
            chart.draw_series(std::iter::once(Text::new(
                name.to_string(),
                (x + 0.05, *s),
                ("sans-serif", 13).into_font().color(&RED),
            )))?;
        }
    }
    Ok(())
}

/// The store map (free floor white, shelves and walls grey), the locations where the base
/// stands, and the base's path over the run (blue; start green, end red).
pub fn map_svg(world: &World, trace: &[TraceSample]) -> String {
    let mut svg = String::new();
    let (w, h) = (
        world.width as f64 * world.resolution,
        world.height as f64 * world.resolution,
    );
    let px = 70.0;
    let size = ((w * px) as u32 + 60, (h * px) as u32 + 50);
    let r: PlotResult = (|| {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption("store map and base path", ("sans-serif", 16))
            .margin(6)
            .x_label_area_size(20)
            .y_label_area_size(30)
            .build_cartesian_2d(0.0..w, 0.0..h)?;
        chart.configure_mesh().disable_mesh().draw()?;
        let res = world.resolution;
        chart.draw_series((0..world.height).flat_map(|y| {
            (0..world.width)
                .filter(move |x| world.occupied[y * world.width + x])
                .map(move |x| {
                    Rectangle::new(
                        [
                            (x as f64 * res, y as f64 * res),
                            ((x + 1) as f64 * res, (y + 1) as f64 * res),
                        ],
                        RGBColor(170, 170, 170).filled(),
                    )
                })
        }))?;
        for loc in world.locations.values() {
            chart.draw_series(std::iter::once(Circle::new(
                (loc.stand[0], loc.stand[1]),
                3,
                BLACK.filled(),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                loc.id.clone(),
                (loc.stand[0] + 0.05, loc.stand[1] + 0.05),
                ("sans-serif", 11),
            )))?;
        }
        if let (Some(first), Some(last)) = (trace.first(), trace.last()) {
            chart.draw_series(LineSeries::new(
                trace.iter().map(|s| (s.base[0], s.base[1])),
                BLUE.stroke_width(2),
            ))?;
            chart.draw_series([
                Circle::new((first.base[0], first.base[1]), 5, GREEN.filled()),
                Circle::new((last.base[0], last.base[1]), 5, RED.filled()),
            ])?;
        }
        root.present()?;
        Ok(())
    })();
    if r.is_err() {
        tracing::warn!("map plot failed: {r:?}");
    }
    svg
}

/// Joint positions (top) and velocities (bottom) over robot time.
pub fn joints_svg(trace: &[TraceSample]) -> String {
    let mut svg = String::new();
    let r: PlotResult = (|| {
        let root = SVGBackend::with_string(&mut svg, (900, 520)).into_drawing_area();
        root.fill(&WHITE)?;
        let (a, b) = root.split_vertically(260);
        let t1 = trace.last().map_or(1.0, |s| s.t).max(1e-3);
        let t0 = trace.first().map_or(0.0, |s| s.t).min(t1 - 1e-3);
        for (area, vel) in [(&a, false), (&b, true)] {
            let get = |s: &TraceSample, j: usize| if vel { s.qd[j] } else { s.q[j] };
            let (lo, hi) = trace.iter().fold((f64::MAX, f64::MIN), |(lo, hi), s| {
                (0..6).fold((lo, hi), |(l, h), j| (l.min(get(s, j)), h.max(get(s, j))))
            });
            let (lo, hi) = if lo < hi { (lo, hi) } else { (-1.0, 1.0) };
            let pad = (hi - lo) * 0.05 + 1e-3;
            let mut chart = ChartBuilder::on(area)
                .caption(
                    if vel {
                        "joint velocities (rad/s)"
                    } else {
                        "joint positions (rad)"
                    },
                    ("sans-serif", 15),
                )
                .margin(6)
                .x_label_area_size(24)
                .y_label_area_size(44)
                .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))?;
            chart.configure_mesh().x_desc("t (s)").draw()?;
            for (j, colour) in JOINT_COLOURS.iter().enumerate() {
                chart
                    .draw_series(LineSeries::new(
                        trace.iter().map(|s| (s.t, get(s, j))),
                        colour.stroke_width(1),
                    ))?
                    .label(format!("q{}", j + 1))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 14, y)], colour.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()?;
        }
        root.present()?;
        Ok(())
    })();
    if r.is_err() {
        tracing::warn!("joint plot failed: {r:?}");
    }
    svg
}
