//! # nav: base navigation on a 2D occupancy grid
//!
//! [`OccupancyGrid`] is a plain struct the scenario module can fill (row-major cells, `true` =
//! occupied, cell (0, 0) at the world origin, x to the right, y along the rows);
//! [`OccupancyGrid::from_chars`] reads the scenario's character maps ('.' free, '#' shelf or
//! wall, any other character a named free point). [`OccupancyGrid::inflate`] grows obstacles by
//! the robot radius, [`plan_path`] runs A* (`pathfinding`, 8-connected, no corner cutting, costs
//! in millimetres) on the inflated grid, [`smooth_path`] shortcuts it by line of sight,
//! [`follow_path`] drives a kinematic unicycle base along it (pure pursuit), and
//! [`base_placement`] finds where the base must stand so the arm can reach a shelf row.
//!
//! ```
//! use shelfbot::skills::motion::nav::*;
//! let (grid, points) = OccupancyGrid::from_chars("\
//! A....\n\
//! .###.\n\
//! ....B", 0.5).unwrap();
//! let (a, b) = (points["A"], points["B"]);
//! let path = plan_path(&grid, a, b).unwrap();
//! assert_eq!(path.first(), Some(&a));
//! assert_eq!(path.last(), Some(&b));
//! // Around the wall: 4 straight steps and 2 diagonal ones, 5 cells plus the start, either way.
//! assert_eq!(path.len(), 7);
//! ```
//!
//! May depend on: [`crate::kinematics`], [`crate::math`], the motion error.

use super::error::MotionError;
use crate::kinematics::{ur5e, JointLimits};
use crate::math::{Pose, Vector3};
use nalgebra::{Rotation3, UnitQuaternion};
use std::collections::BTreeMap;

/// A grid cell `(x, y)`.
pub type Cell = (usize, usize);

/// A 2D occupancy grid.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct OccupancyGrid {
    /// Cells along x.
    pub width: usize,
    /// Cells along y.
    pub height: usize,
    /// Cell size (m).
    pub resolution: f64,
    /// Row-major occupancy, index `y * width + x`; `true` = occupied.
    pub cells: Vec<bool>,
}

impl OccupancyGrid {
    /// Builds a grid, checking that `cells` has `width * height` entries.
    pub fn new(
        width: usize,
        height: usize,
        resolution: f64,
        cells: Vec<bool>,
    ) -> Result<Self, MotionError> {
        let g = Self {
            width,
            height,
            resolution,
            cells,
        };
        g.validate()?;
        Ok(g)
    }

    fn validate(&self) -> Result<(), MotionError> {
        if self.cells.len() != self.width * self.height {
            return Err(MotionError::InvalidMap {
                what: format!(
                    "{} cells for a {} x {} grid",
                    self.cells.len(),
                    self.width,
                    self.height
                ),
            });
        }
        if !(self.resolution.is_finite() && self.resolution > 0.0) {
            return Err(MotionError::InvalidMap {
                what: format!("resolution {} m", self.resolution),
            });
        }
        Ok(())
    }

    /// Parses a character map: line `y` (first line = row 0), column `x`; '.' free, '#'
    /// occupied, any other non-space character a named free point (returned by name).
    pub fn from_chars(
        text: &str,
        resolution: f64,
    ) -> Result<(Self, BTreeMap<String, Cell>), MotionError> {
        let lines: Vec<&str> = text
            .lines()
            .map(|l| l.trim_end())
            .filter(|l| !l.is_empty())
            .collect();
        let height = lines.len();
        let width = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0);
        if width == 0 {
            return Err(MotionError::InvalidMap {
                what: "empty map".into(),
            });
        }
        let mut cells = vec![false; width * height];
        let mut points = BTreeMap::new();
        for (y, l) in lines.iter().enumerate() {
            let n = l.chars().count();
            if n != width {
                return Err(MotionError::InvalidMap {
                    what: format!("line {} has {n} cells, expected {width}", y + 1),
                });
            }
            for (x, c) in l.chars().enumerate() {
                match c {
                    '.' => {}
                    '#' => cells[y * width + x] = true,
                    c if c.is_whitespace() => {
                        return Err(MotionError::InvalidMap {
                            what: format!("blank cell at line {}, column {}", y + 1, x + 1),
                        })
                    }
                    c => {
                        if points.insert(c.to_string(), (x, y)).is_some() {
                            return Err(MotionError::InvalidMap {
                                what: format!("point {c:?} appears twice"),
                            });
                        }
                    }
                }
            }
        }
        Ok((Self::new(width, height, resolution, cells)?, points))
    }

    /// Whether a cell is occupied (outside the grid counts as occupied).
    pub fn occupied(&self, x: i64, y: i64) -> bool {
        if x < 0 || y < 0 || x as usize >= self.width || y as usize >= self.height {
            return true;
        }
        self.cells[y as usize * self.width + x as usize]
    }

    /// World coordinates (m) of a cell's centre.
    pub fn cell_center(&self, c: Cell) -> (f64, f64) {
        (
            (c.0 as f64 + 0.5) * self.resolution,
            (c.1 as f64 + 0.5) * self.resolution,
        )
    }

    /// The cell containing a world point, if inside the grid.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<Cell> {
        let cx = (x / self.resolution).floor();
        let cy = (y / self.resolution).floor();
        (cx >= 0.0 && cy >= 0.0 && (cx as usize) < self.width && (cy as usize) < self.height)
            .then_some((cx as usize, cy as usize))
    }

    /// Whether the world point lies in a free cell.
    pub fn free_at(&self, x: f64, y: f64) -> bool {
        self.cell_of(x, y)
            .map(|(cx, cy)| !self.cells[cy * self.width + cx])
            .unwrap_or(false)
    }

    /// Obstacles grown by `radius` (m): a cell becomes occupied when an occupied cell's centre
    /// lies within `radius` of its centre.
    pub fn inflate(&self, radius: f64) -> OccupancyGrid {
        let r = (radius / self.resolution).ceil() as i64;
        let r2 = (radius / self.resolution).powi(2);
        let mut out = self.clone();
        for y in 0..self.height as i64 {
            for x in 0..self.width as i64 {
                if !self.occupied(x, y) {
                    continue;
                }
                for dy in -r..=r {
                    for dx in -r..=r {
                        if (dx * dx + dy * dy) as f64 <= r2 + 1e-9 {
                            let (nx, ny) = (x + dx, y + dy);
                            if nx >= 0
                                && ny >= 0
                                && (nx as usize) < self.width
                                && (ny as usize) < self.height
                            {
                                out.cells[ny as usize * self.width + nx as usize] = true;
                            }
                        }
                    }
                }
            }
        }
        out
    }

    /// Whether the straight segment between two world points crosses only free cells (sampled at
    /// a quarter cell).
    pub fn segment_free(&self, a: (f64, f64), b: (f64, f64)) -> bool {
        let d = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let n = ((d / (self.resolution * 0.25)).ceil() as usize).max(1);
        (0..=n).all(|i| {
            let s = i as f64 / n as f64;
            self.free_at(a.0 + s * (b.0 - a.0), a.1 + s * (b.1 - a.1))
        })
    }
}

/// A* from `start` to `goal` on `grid` (pass the inflated grid), 8-connected without cutting
/// corners; returns the cells from start to goal.
pub fn plan_path(grid: &OccupancyGrid, start: Cell, goal: Cell) -> Result<Vec<Cell>, MotionError> {
    grid.validate()?;
    for (name, c) in [("start", start), ("goal", goal)] {
        if grid.occupied(c.0 as i64, c.1 as i64) {
            return Err(MotionError::InvalidMap {
                what: format!("{name} cell {c:?} is occupied or outside the map"),
            });
        }
    }
    let step = (grid.resolution * 1000.0).round().max(1.0) as u64;
    let diag = (grid.resolution * 1000.0 * std::f64::consts::SQRT_2)
        .round()
        .max(1.0) as u64;
    let h = |c: &Cell| {
        let dx = (c.0 as i64 - goal.0 as i64).unsigned_abs();
        let dy = (c.1 as i64 - goal.1 as i64).unsigned_abs();
        let (lo, hi) = (dx.min(dy), dx.max(dy));
        // Octile distance, rounded down so that it stays admissible.
        lo * diag + (hi - lo) * step
    };
    let succ = |c: &Cell| {
        let (x, y) = (c.0 as i64, c.1 as i64);
        let mut v = Vec::with_capacity(8);
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                if (dx, dy) == (0, 0) || grid.occupied(x + dx, y + dy) {
                    continue;
                }
                if dx != 0 && dy != 0 && (grid.occupied(x + dx, y) || grid.occupied(x, y + dy)) {
                    continue;
                }
                let cost = if dx != 0 && dy != 0 { diag } else { step };
                v.push((((x + dx) as usize, (y + dy) as usize), cost));
            }
        }
        v
    };
    pathfinding::directed::astar::astar(&start, succ, h, |c| *c == goal)
        .map(|(p, _)| p)
        .ok_or(MotionError::NoPath {
            from: start,
            to: goal,
        })
}

/// Shortcuts a cell path by line of sight on `grid`: returns world waypoints (cell centres),
/// first and last kept.
pub fn smooth_path(grid: &OccupancyGrid, path: &[Cell]) -> Vec<(f64, f64)> {
    let pts: Vec<(f64, f64)> = path.iter().map(|c| grid.cell_center(*c)).collect();
    if pts.len() <= 2 {
        return pts;
    }
    let mut out = vec![pts[0]];
    let mut i = 0;
    while i < pts.len() - 1 {
        let mut j = pts.len() - 1;
        while j > i + 1 && !grid.segment_free(pts[i], pts[j]) {
            j -= 1;
        }
        out.push(pts[j]);
        i = j;
    }
    out
}

/// A planar base pose (m, rad).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BasePose {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading (rad, from +x).
    pub theta: f64,
}

/// Limits and gains of the kinematic base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseLimits {
    /// Forward speed (m/s).
    pub max_speed: f64,
    /// Turn rate (rad/s).
    pub max_turn_rate: f64,
    /// Pure-pursuit look-ahead distance (m).
    pub lookahead: f64,
    /// Arrival tolerance (m).
    pub goal_tolerance: f64,
    /// Heading error above which the base turns in place (rad).
    pub turn_in_place: f64,
    /// Simulation step (s).
    pub dt: f64,
    /// Give up after this much simulated time (s).
    pub timeout: f64,
}

impl Default for BaseLimits {
    /// 0.5 m/s, 1 rad/s, 0.3 m look-ahead, 2 cm tolerance, turn in place above 45 deg, 20 ms, 600 s.
    fn default() -> Self {
        Self {
            max_speed: 0.5,
            max_turn_rate: 1.0,
            lookahead: 0.3,
            goal_tolerance: 0.02,
            turn_in_place: std::f64::consts::FRAC_PI_4,
            dt: 0.02,
            timeout: 600.0,
        }
    }
}

/// Drives a unicycle base from `start` along `waypoints` (pure pursuit on the polyline),
/// returning `(t, pose)` samples; the last is within `goal_tolerance` of the last waypoint.
pub fn follow_path(
    waypoints: &[(f64, f64)],
    start: BasePose,
    limits: &BaseLimits,
) -> Result<Vec<(f64, BasePose)>, MotionError> {
    let Some(&goal) = waypoints.last() else {
        return Err(MotionError::InvalidInput {
            what: "empty path".into(),
        });
    };
    if !(limits.dt > 0.0 && limits.max_speed > 0.0 && limits.max_turn_rate > 0.0) {
        return Err(MotionError::InvalidInput {
            what: "base limits must be positive".into(),
        });
    }
    let mut pose = start;
    let mut t = 0.0;
    let mut out = vec![(t, pose)];
    let mut seg = 0usize;
    while t < limits.timeout {
        let dg = ((goal.0 - pose.x).powi(2) + (goal.1 - pose.y).powi(2)).sqrt();
        if dg <= limits.goal_tolerance {
            return Ok(out);
        }
        // Advance the segment index past waypoints that are already close.
        while seg + 1 < waypoints.len() {
            let w = waypoints[seg];
            if ((w.0 - pose.x).powi(2) + (w.1 - pose.y).powi(2)).sqrt() < limits.lookahead {
                seg += 1;
            } else {
                break;
            }
        }
        let target = if dg < limits.lookahead {
            goal
        } else {
            waypoints[seg]
        };
        let heading = (target.1 - pose.y).atan2(target.0 - pose.x);
        let err = crate::math::wrap_angle(heading - pose.theta);
        let omega = (err / limits.dt).clamp(-limits.max_turn_rate, limits.max_turn_rate);
        let v = if err.abs() > limits.turn_in_place {
            0.0
        } else {
            let dist = ((target.0 - pose.x).powi(2) + (target.1 - pose.y).powi(2)).sqrt();
            (limits.max_speed * err.cos())
                .min(dg / limits.dt)
                .min(dist / limits.dt)
                .max(0.0)
        };
        pose.theta = crate::math::wrap_angle(pose.theta + omega * limits.dt);
        pose.x += v * pose.theta.cos() * limits.dt;
        pose.y += v * pose.theta.sin() * limits.dt;
        t += limits.dt;
        out.push((t, pose));
    }
    Err(MotionError::NoPath {
        from: (start.x.max(0.0) as usize, start.y.max(0.0) as usize),
        to: (goal.0.max(0.0) as usize, goal.1.max(0.0) as usize),
    })
}

/// A shelf row to reach, in world (map) coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowTarget {
    /// Point on the shelf's front face, centre of the row section (m).
    pub x: f64,
    /// See `x`.
    pub y: f64,
    /// Height of the item centre above the floor (m).
    pub z: f64,
    /// Direction the shelf face looks into the aisle (rad, from +x).
    pub face_normal: f64,
    /// How far behind the face the item centre is (m).
    pub depth: f64,
}

/// How the arm sits on the base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmMount {
    /// Arm base height above the floor (m).
    pub height: f64,
    /// Arm base ahead of the base centre (m).
    pub forward: f64,
    /// Tool centre point offset from the flange along the tool axis (m).
    pub tcp_offset: f64,
}

impl Default for ArmMount {
    /// Arm base 0.6 m above the floor, 0.2 m ahead of the base centre, TCP 0.15 m.
    fn default() -> Self {
        Self {
            height: 0.6,
            forward: 0.2,
            tcp_offset: 0.15,
        }
    }
}

/// A base placement: where to stand, and the item pose as the arm sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BasePlacement {
    /// Base pose in the map.
    pub base: BasePose,
    /// The item centre in the arm base frame (x into the shelf, z up), for [`super::grasp`].
    pub item_in_arm: Pose,
    /// Lateral offset from the row centre that was chosen (m).
    pub lateral: f64,
    /// Distance from the arm base to the shelf face (m).
    pub standoff: f64,
}

/// Finds where the base must stand, facing the shelf, for the arm to reach `row` with a front
/// grasp (grasp and 0.12 m pre-grasp both IK-feasible), on a free cell of `inflated`.
/// Standoffs from 0.30 to 0.70 m and lateral offsets up to +-0.2 m are tried, preferring no
/// lateral offset and the standoff nearest 0.45 m.
pub fn base_placement(
    inflated: &OccupancyGrid,
    row: &RowTarget,
    mount: &ArmMount,
) -> Result<BasePlacement, MotionError> {
    inflated.validate()?;
    let n = Vector3::new(row.face_normal.cos(), row.face_normal.sin(), 0.0);
    let side = Vector3::new(-n.y, n.x, 0.0);
    let heading = crate::math::wrap_angle(row.face_normal + std::f64::consts::PI);
    let mut cands: Vec<(f64, f64)> = Vec::new();
    for li in [0.0, 0.1, -0.1, 0.2, -0.2] {
        for k in 0..=8 {
            let standoff = 0.30 + 0.05 * k as f64;
            cands.push((li, standoff));
        }
    }
    cands.sort_by(|a, b| {
        (a.0.abs(), (a.1 - 0.45).abs())
            .partial_cmp(&(b.0.abs(), (b.1 - 0.45).abs()))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let limits = JointLimits::default();
    let mut reasons = 0usize;
    for (lateral, standoff) in cands {
        // The arm base stands `standoff` in front of the face; the base centre `forward` behind.
        let arm_xy = Vector3::new(row.x, row.y, 0.0) + n * standoff + side * lateral;
        let base_xy = arm_xy + n * mount.forward;
        if !inflated.free_at(base_xy.x, base_xy.y) {
            reasons += 1;
            continue;
        }
        // Item in the arm frame: ahead by standoff + depth, sideways by -lateral.
        let item_in_arm = Pose::translation(standoff + row.depth, -lateral, row.z - mount.height);
        let tcp_rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[
            -Vector3::z(),
            Vector3::y(),
            Vector3::x(),
        ]));
        let tcp = Pose::from_parts(item_in_arm.translation, tcp_rot);
        let flange = tcp * Pose::translation(0.0, 0.0, -mount.tcp_offset);
        let pre = tcp * Pose::translation(0.0, 0.0, -mount.tcp_offset - 0.12);
        let seed = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0];
        if ur5e::ik_with_limits(&flange, &seed, &limits).is_empty()
            || ur5e::ik_with_limits(&pre, &seed, &limits).is_empty()
        {
            reasons += 1;
            continue;
        }
        return Ok(BasePlacement {
            base: BasePose {
                x: base_xy.x,
                y: base_xy.y,
                theta: heading,
            },
            item_in_arm,
            lateral,
            standoff,
        });
    }
    Err(MotionError::NoBasePlacement {
        target: format!("row at ({:.2}, {:.2}, {:.2}) m", row.x, row.y, row.z),
        reason: format!("all {reasons} candidate stances are blocked or out of reach"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_maps_are_rejected() {
        assert!(OccupancyGrid::from_chars("..\n...", 0.1).is_err());
        assert!(OccupancyGrid::from_chars("", 0.1).is_err());
        assert!(OccupancyGrid::from_chars("AA", 0.1).is_err());
        assert!(OccupancyGrid::new(2, 2, 0.1, vec![false; 3]).is_err());
        assert!(OccupancyGrid::new(2, 2, 0.0, vec![false; 4]).is_err());
    }

    #[test]
    fn blocked_goal_has_no_path() {
        let (g, p) = OccupancyGrid::from_chars("A.#.\n..#B\n..#.", 0.1).unwrap();
        let e = plan_path(&g, p["A"], p["B"]).unwrap_err();
        assert!(matches!(e, MotionError::NoPath { .. }));
    }

    #[test]
    fn inflation_grows_by_radius() {
        let (g, _) = OccupancyGrid::from_chars(".....\n.....\n..#..\n.....\n.....", 0.1).unwrap();
        let i = g.inflate(0.1);
        assert_eq!(i.cells.iter().filter(|c| **c).count(), 5); // plus shape
        let i = g.inflate(0.15);
        assert_eq!(i.cells.iter().filter(|c| **c).count(), 9);
    }
}
