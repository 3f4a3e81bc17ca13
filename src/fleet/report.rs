//! The fleet's `report.json`: success, the makespan in robot time, the split, every failure
//! and reassignment, and a timeline per robot — the cells it stood in and the rows it worked,
//! over robot time — which [`conflicts`] checks: no two robots in one cell, or at one row, at
//! the same time.
//!
//! May depend on: report (the `expect:` results, corrections), fleet::reserve.

use super::reserve::{Cell, Lease};
use crate::report::{Correction, ExpectResult};
use serde::Serialize;
use std::collections::BTreeMap;

/// The report of a fleet run.
#[derive(Debug, Clone, Serialize)]
pub struct FleetReport {
    /// Scenario name.
    pub scenario: String,
    /// Every `expect:` entry holds and no robot's goals were left undone.
    pub success: bool,
    /// Why not, if not.
    pub reason: Option<String>,
    /// Robot time (s) at which the last robot finished.
    pub makespan_s: f64,
    /// How the goals were split (`auction` or `round-robin`) and the estimate it made.
    pub split: SplitRecord,
    /// What perception found wrong and where each item goes.
    pub corrections: Vec<Correction>,
    /// Robots that failed (heartbeat timeout, never connected, a failed share).
    pub failures: Vec<FleetFailure>,
    /// Goals moved from one robot to another.
    pub reassignments: Vec<Reassignment>,
    /// Each `expect:` entry against where the items ended.
    pub expect: Vec<ExpectResult>,
    /// Per robot, in id order.
    pub robots: Vec<RobotTimeline>,
    /// Every lease the coordinator granted (robot time).
    pub leases: Vec<Lease>,
    /// Cell or row shared by two robots at once, in words (empty: none).
    pub conflicts: Vec<String>,
    /// Zenoh traffic of the coordinator.
    pub messages: MessageStats,
    /// Wall time of the run (s).
    pub wall_s: f64,
}

/// The goal split.
#[derive(Debug, Clone, Serialize)]
pub struct SplitRecord {
    /// `auction` or `round-robin`.
    pub method: String,
    /// Estimated makespan (s of robot time).
    pub estimate_s: f64,
    /// Robot -> goal facts, as first given out.
    pub shares: BTreeMap<String, Vec<String>>,
}

/// A robot that failed.
#[derive(Debug, Clone, Serialize)]
pub struct FleetFailure {
    /// Robot id.
    pub robot: String,
    /// `heartbeat-timeout`, `never-connected` or `share-failed`.
    pub kind: String,
    /// Its robot time when it was last heard of (s).
    pub time: f64,
    /// Details.
    pub detail: String,
}

/// Goals given to another robot.
#[derive(Debug, Clone, Serialize)]
pub struct Reassignment {
    /// The robot that had them.
    pub from: String,
    /// The robot that got them.
    pub to: String,
    /// The goal facts.
    pub goals: Vec<String>,
    /// The task number they became on `to`.
    pub task: u32,
}

/// Message counts.
#[derive(Debug, Clone, Default, Serialize)]
pub struct MessageStats {
    /// Messages received.
    pub received: u64,
    /// Messages sent (puts and replies).
    pub sent: u64,
}

/// One robot's run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RobotTimeline {
    /// Robot id.
    pub id: String,
    /// `finished`, `failed` or `never-connected`.
    pub status: String,
    /// Robot time of its last report (s).
    pub end_s: f64,
    /// Executed actions with their robot times.
    pub actions: Vec<TimedAction>,
    /// `(t_start, t_end, cell, row)`: the cell its base was in, and the row it held then.
    pub spans: Vec<Span>,
}

/// One action.
#[derive(Debug, Clone, Serialize)]
pub struct TimedAction {
    /// Task number.
    pub task: u32,
    /// `(action args)`.
    pub action: String,
    /// Whether it succeeded.
    pub ok: bool,
    /// Robot time it started (s).
    pub t_start: f64,
    /// Robot time it ended (s).
    pub t_end: f64,
}

/// A stretch of robot time spent in one cell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Span {
    /// Start (s, robot time).
    pub t_start: f64,
    /// End (s).
    pub t_end: f64,
    /// The grid cell of the base.
    pub cell: Cell,
    /// The row the robot held a lease on then, if any.
    pub row: Option<String>,
}

/// The spans of a base track `[t, x, y]` on a grid of `resolution` metres: each sample's cell
/// from its time to the next sample's, merged while the cell stays the same; the row is the
/// one the robot's lease covering that time names.
///
/// ```
/// use shelfbot::fleet::report::spans;
/// let track = [[0.0, 0.2, 0.2], [1.0, 0.3, 0.2], [2.0, 0.7, 0.2], [3.0, 0.7, 0.2]];
/// let s = spans(&track, 0.5, "a", &[]);
/// assert_eq!(s.len(), 2);
/// assert_eq!((s[0].t_start, s[0].t_end, s[0].cell), (0.0, 2.0, (0, 0)));
/// assert_eq!((s[1].t_start, s[1].t_end, s[1].cell), (2.0, 3.0, (1, 0)));
/// ```
pub fn spans(track: &[[f64; 3]], resolution: f64, robot: &str, leases: &[Lease]) -> Vec<Span> {
    let cell = |p: &[f64; 3]| ((p[1] / resolution) as usize, (p[2] / resolution) as usize);
    let mut out: Vec<Span> = Vec::new();
    for (k, p) in track.iter().enumerate() {
        let end = track.get(k + 1).map_or(p[0], |n| n[0]);
        let c = cell(p);
        match out.last_mut() {
            Some(s) if s.cell == c => s.t_end = end,
            _ => out.push(Span {
                t_start: p[0],
                t_end: end,
                cell: c,
                row: None,
            }),
        }
    }
    for s in &mut out {
        s.row = leases
            .iter()
            .filter(|l| l.robot == robot && l.row.is_some())
            .find(|l| {
                l.cells.last() == Some(&s.cell)
                    && l.t_start <= s.t_start + 1e-9
                    && l.t_end.is_none_or(|e| e >= s.t_end - 1e-9)
            })
            .and_then(|l| l.row.clone());
    }
    out
}

/// Every time two robots share a cell (from their spans) or a row (from the leases) over
/// overlapping robot time (by more than `slack` seconds, the trace's sampling), in words.
pub fn conflicts(robots: &[RobotTimeline], leases: &[Lease], slack: f64) -> Vec<String> {
    let mut out = Vec::new();
    for (i, a) in robots.iter().enumerate() {
        for b in &robots[i + 1..] {
            for sa in &a.spans {
                for sb in b.spans.iter().filter(|sb| sb.cell == sa.cell) {
                    let overlap = sa.t_end.min(sb.t_end) - sa.t_start.max(sb.t_start);
                    if overlap > slack {
                        out.push(format!(
                            "{} and {} both in cell {:?} over {:.2}..{:.2} s",
                            a.id,
                            b.id,
                            sa.cell,
                            sa.t_start.max(sb.t_start),
                            sa.t_end.min(sb.t_end)
                        ));
                    }
                }
            }
        }
    }
    for (i, a) in leases.iter().enumerate() {
        for b in &leases[i + 1..] {
            if a.robot == b.robot || a.row.is_none() || a.row != b.row {
                continue;
            }
            let (ae, be) = (
                a.t_end.unwrap_or(f64::INFINITY),
                b.t_end.unwrap_or(f64::INFINITY),
            );
            if ae.min(be) - a.t_start.max(b.t_start) > 1e-9 {
                out.push(format!(
                    "{} and {} both at row {} over {:.2}..{:.2} s",
                    a.robot,
                    b.robot,
                    a.row.as_deref().unwrap_or(""),
                    a.t_start.max(b.t_start),
                    ae.min(be)
                ));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_robots_in_one_cell_at_once_are_a_conflict() {
        let a = RobotTimeline {
            id: "a".into(),
            spans: spans(&[[0.0, 0.2, 0.2], [5.0, 0.2, 0.2]], 0.5, "a", &[]),
            ..Default::default()
        };
        let mut b = RobotTimeline {
            id: "b".into(),
            spans: spans(&[[4.0, 0.3, 0.3], [6.0, 0.3, 0.3]], 0.5, "b", &[]),
            ..Default::default()
        };
        assert_eq!(conflicts(&[a.clone(), b.clone()], &[], 0.2).len(), 1);
        b.spans = spans(&[[5.0, 0.3, 0.3], [6.0, 0.3, 0.3]], 0.5, "b", &[]);
        assert!(conflicts(&[a, b], &[], 0.2).is_empty());
    }
}
