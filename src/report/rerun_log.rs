//! The run as a rerun recording (`shelfbot run --rerun FILE.rrd`, feature `rerun`): the shelf
//! image, the anomalies, the plan, the store map, and the base and arm over robot time.

use super::Report;
use crate::world::World;
use std::path::Path;

/// Writes the run to `path` (an `.rrd` file for the rerun viewer, 0.36).
pub fn write_rrd(
    path: &Path,
    report: &Report,
    world: &World,
    shelf_png: Option<&[u8]>,
) -> Result<(), Box<dyn std::error::Error>> {
    let rec = rerun::RecordingStreamBuilder::new("shelfbot").save(path)?;
    if let Some(png) = shelf_png {
        rec.log_static(
            "perception/shelf",
            &rerun::EncodedImage::from_file_contents(png.to_vec()),
        )?;
    }
    for a in &report.anomalies {
        rec.log_static(
            "perception/anomalies",
            &rerun::TextLog::new(format!(
                "{:?} {} in {} (slot {}, score {:.3}): {}",
                a.kind,
                a.item.as_deref().unwrap_or("vacant row"),
                a.row,
                a.slot,
                a.score,
                a.reason
            )),
        )?;
    }
    let mut plan = report.plan.join("\n");
    for r in &report.replans {
        plan.push_str(&format!("\n\nreplan {}:\n{}", r.plan, r.steps.join("\n")));
    }
    rec.log_static("plan", &rerun::TextDocument::new(plan))?;
    let w = world;
    let cells: Vec<[f32; 3]> = (0..w.height)
        .flat_map(|y| (0..w.width).map(move |x| (x, y)))
        .filter(|(x, y)| w.occupied[y * w.width + x])
        .map(|(x, y)| {
            [
                ((x as f64 + 0.5) * w.resolution) as f32,
                ((y as f64 + 0.5) * w.resolution) as f32,
                0.0,
            ]
        })
        .collect();
    rec.log_static(
        "store/map",
        &rerun::Points3D::new(cells)
            .with_radii([(w.resolution / 2.0) as f32])
            .with_colors([rerun::Color::from_rgb(150, 150, 150)]),
    )?;
    let (ids, stands): (Vec<String>, Vec<[f32; 3]>) = w
        .locations
        .values()
        .map(|l| (l.id.clone(), [l.stand[0] as f32, l.stand[1] as f32, 0.0]))
        .unzip();
    rec.log_static(
        "store/locations",
        &rerun::Points3D::new(stands).with_labels(ids),
    )?;
    let path_pts: Vec<[f32; 3]> = report
        .trace
        .iter()
        .map(|s| [s.base[0] as f32, s.base[1] as f32, 0.0])
        .collect();
    rec.log_static("store/base_path", &rerun::LineStrips3D::new([path_pts]))?;
    for s in &report.trace {
        rec.set_duration_secs("robot_time", s.t);
        rec.log(
            "store/base",
            &rerun::Points3D::new([[s.base[0] as f32, s.base[1] as f32, 0.0]]).with_radii([0.1]),
        )?;
        for j in 0..6 {
            rec.log(format!("arm/q/{}", j + 1), &rerun::Scalars::single(s.q[j]))?;
            rec.log(
                format!("arm/qd/{}", j + 1),
                &rerun::Scalars::single(s.qd[j]),
            )?;
        }
    }
    rec.flush_blocking()?;
    Ok(())
}
