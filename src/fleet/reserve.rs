//! The reservation table: which robot holds which grid cell and which row, in robot time.
//!
//! A robot asks for the cells its base will sweep on a drive (and the row at its goal). The
//! grant is refused while another robot holds one of them ([`Grant::Held`]: it plans around
//! them or waits); otherwise it starts at the robot's time or, when one of the cells was last
//! released later than that (by a robot whose clock is ahead), at that release (the robot
//! waits, in robot time). A grant releases what the robot held before, except the cells of the
//! new drive: a robot always holds the cell it stands in. So no two robots ever hold a cell or
//! a row over overlapping robot times, whatever the order the requests come in, in wall time.
//!
//! May depend on: nothing in the crate.

use std::collections::{BTreeMap, BTreeSet};

/// A grid cell `(x, y)`.
pub type Cell = (usize, usize);

/// One held resource: a cell or a row.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Resource {
    /// A grid cell.
    Cell(Cell),
    /// A shelf row.
    Row(String),
}

/// A lease over robot time, as the report's timeline lists them.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Lease {
    /// Robot id.
    pub robot: String,
    /// Robot time it starts (s).
    pub t_start: f64,
    /// Robot time it ended (s; `None` while held).
    pub t_end: Option<f64>,
    /// The cells (the drive's and, once there, the one the robot stands in).
    pub cells: Vec<Cell>,
    /// The row worked at the goal, if any.
    pub row: Option<String>,
}

/// What a request gets.
#[derive(Debug, Clone, PartialEq)]
pub enum Grant {
    /// Granted from this robot time.
    Go(f64),
    /// Held by other robots: these cells (and whether the row is too).
    Held(Vec<Cell>),
}

#[derive(Debug, Clone, Default)]
struct Slot {
    holder: Option<String>,
    free_from: f64,
}

/// The table of every cell and row held, with the history of leases.
///
/// ```
/// use shelfbot::fleet::reserve::{Grant, Reservations};
/// let mut r = Reservations::default();
/// r.place("a", (0, 0), 0.0);
/// r.place("b", (5, 0), 0.0);
/// assert_eq!(r.request("a", 1.0, &[(0, 0), (1, 0)], None), Grant::Go(1.0));
/// // b wants (0, 0), which a holds
/// assert_eq!(r.request("b", 0.5, &[(5, 0), (0, 0)], None), Grant::Held(vec![(0, 0)]));
/// // a drives on from (1, 0) at its time 4 s: (0, 0) is released then
/// assert_eq!(r.request("a", 4.0, &[(1, 0), (2, 0)], None), Grant::Go(4.0));
/// // b gets (0, 0) only from 4 s of robot time
/// assert_eq!(r.request("b", 0.5, &[(5, 0), (0, 0)], None), Grant::Go(4.0));
/// ```
#[derive(Debug, Clone, Default)]
pub struct Reservations {
    slots: BTreeMap<Resource, Slot>,
    /// Every lease, in grant order.
    pub leases: Vec<Lease>,
    /// Index of each robot's open lease.
    open: BTreeMap<String, usize>,
}

impl Reservations {
    /// `robot` stands in `cell` from robot time `t` (its start).
    pub fn place(&mut self, robot: &str, cell: Cell, t: f64) {
        let slot = self.slots.entry(Resource::Cell(cell)).or_default();
        slot.holder = Some(robot.to_string());
        self.leases.push(Lease {
            robot: robot.to_string(),
            t_start: t,
            t_end: None,
            cells: vec![cell],
            row: None,
        });
        self.open.insert(robot.to_string(), self.leases.len() - 1);
    }

    /// Who holds `r`, if anyone.
    pub fn holder(&self, r: &Resource) -> Option<&str> {
        self.slots.get(r).and_then(|s| s.holder.as_deref())
    }

    /// `robot` asks, at its robot time `t`, for `cells` (the one it stands in first) and the
    /// `row` at its goal. Asking means it stands still in `cells[0]` and has done with the row
    /// it stood at: whatever else it held (the cells of its last drive, that row) is released
    /// at `t` first, granted or not — a robot that waits must not keep a row, or the cells it
    /// drove through, from the others (two robots each waiting for the other's row would never
    /// move).
    pub fn request(&mut self, robot: &str, t: f64, cells: &[Cell], row: Option<&str>) -> Grant {
        if let Some(&here) = cells.first() {
            self.settle(robot, t, here, row);
        }
        let wanted: Vec<Resource> = cells
            .iter()
            .map(|&c| Resource::Cell(c))
            .chain(row.map(|r| Resource::Row(r.to_string())))
            .collect();
        let mut held = Vec::new();
        let mut row_held = false;
        let mut at = t;
        for w in &wanted {
            let Some(slot) = self.slots.get(w) else {
                continue;
            };
            match &slot.holder {
                Some(h) if h != robot => match w {
                    Resource::Cell(c) => held.push(*c),
                    Resource::Row(_) => row_held = true,
                },
                Some(_) => {}
                None => at = at.max(slot.free_from),
            }
        }
        if !held.is_empty() || row_held {
            return Grant::Held(held);
        }
        self.release(robot, t, &wanted);
        for w in wanted {
            let slot = self.slots.entry(w).or_default();
            slot.holder = Some(robot.to_string());
        }
        self.leases.push(Lease {
            robot: robot.to_string(),
            t_start: at,
            t_end: None,
            cells: cells.to_vec(),
            row: row.map(String::from),
        });
        self.open.insert(robot.to_string(), self.leases.len() - 1);
        Grant::Go(at)
    }

    /// Releases, at robot time `t`, what `robot` holds except `keep`.
    fn release(&mut self, robot: &str, t: f64, keep: &[Resource]) {
        for (r, slot) in self.slots.iter_mut() {
            if slot.holder.as_deref() == Some(robot) && !keep.contains(r) {
                slot.holder = None;
                slot.free_from = slot.free_from.max(t);
            }
        }
        if let Some(i) = self.open.remove(robot) {
            self.leases[i].t_end = Some(t);
        }
    }

    /// `robot` has ended a drive at robot time `t` standing in `cell`: the drive's other cells
    /// are freed then; it keeps `cell` and the row it drove to.
    pub fn arrived(&mut self, robot: &str, t: f64, cell: Cell) {
        let row = self
            .open
            .get(robot)
            .and_then(|&i| self.leases[i].row.clone());
        let mut keep = vec![Resource::Cell(cell)];
        keep.extend(row.clone().map(Resource::Row));
        self.release(robot, t, &keep);
        for k in &keep {
            self.slots.entry(k.clone()).or_default().holder = Some(robot.to_string());
        }
        self.leases.push(Lease {
            robot: robot.to_string(),
            t_start: t,
            t_end: None,
            cells: vec![cell],
            row,
        });
        self.open.insert(robot.to_string(), self.leases.len() - 1);
    }

    /// `robot`, driving, has left `cells` for good at robot time `t`: they are free from
    /// then (cells it does not hold are ignored). Its open lease is closed at `t` and a new
    /// one holds what it still has.
    pub fn passed(&mut self, robot: &str, t: f64, cells: &[Cell]) {
        let mut freed = false;
        for &c in cells {
            if let Some(slot) = self.slots.get_mut(&Resource::Cell(c))
                && slot.holder.as_deref() == Some(robot)
            {
                slot.holder = None;
                slot.free_from = slot.free_from.max(t);
                freed = true;
            }
        }
        let Some(&i) = self.open.get(robot).filter(|_| freed) else {
            return;
        };
        let old = self.leases[i].clone();
        self.leases[i].t_end = Some(t.max(old.t_start));
        self.leases.push(Lease {
            robot: robot.to_string(),
            t_start: t.max(old.t_start),
            t_end: None,
            cells: old
                .cells
                .into_iter()
                .filter(|c| !cells.contains(c))
                .collect(),
            row: old.row,
        });
        self.open.insert(robot.to_string(), self.leases.len() - 1);
    }

    /// `robot` stands still in `here` at `t` and asks to drive to `row` (if any): it keeps
    /// `here` (and `row`, when it is the row it stands at) and frees the rest then. A no-op
    /// when it holds nothing else (a robot polls while it waits).
    fn settle(&mut self, robot: &str, t: f64, here: Cell, row: Option<&str>) {
        let mut keep = vec![Resource::Cell(here)];
        keep.extend(row.map(|r| Resource::Row(r.to_string())));
        let extra = self
            .slots
            .iter()
            .any(|(r, s)| s.holder.as_deref() == Some(robot) && !keep.contains(r));
        if !extra {
            return;
        }
        let kept_row = row.filter(|r| self.holder(&Resource::Row(r.to_string())) == Some(robot));
        self.release(robot, t, &keep);
        self.slots.entry(Resource::Cell(here)).or_default().holder = Some(robot.to_string());
        self.leases.push(Lease {
            robot: robot.to_string(),
            t_start: t,
            t_end: None,
            cells: vec![here],
            row: kept_row.map(String::from),
        });
        self.open.insert(robot.to_string(), self.leases.len() - 1);
    }

    /// A robot is gone (dead or partitioned) at robot time `t`: everything it held is freed,
    /// except the cell its body still stands in (`stays`), which stays its for good.
    pub fn drop_robot(&mut self, robot: &str, t: f64, stays: Option<Cell>) {
        let keep: Vec<Resource> = stays.map(Resource::Cell).into_iter().collect();
        self.release(robot, t, &keep);
        if let Some(c) = stays {
            self.slots.entry(Resource::Cell(c)).or_default().holder = Some(robot.to_string());
        }
    }

    /// Closes the open leases at the end of the run, each at its robot's final time.
    pub fn close(&mut self, end: &BTreeMap<String, f64>) {
        for (robot, i) in std::mem::take(&mut self.open) {
            let t = end.get(&robot).copied().unwrap_or(self.leases[i].t_start);
            self.leases[i].t_end = Some(t.max(self.leases[i].t_start));
        }
    }

    /// Cells held by robots other than `robot`.
    pub fn held_by_others(&self, robot: &str) -> BTreeSet<Cell> {
        self.slots
            .iter()
            .filter_map(|(r, s)| match (r, &s.holder) {
                (Resource::Cell(c), Some(h)) if h != robot => Some(*c),
                _ => None,
            })
            .collect()
    }
}

/// A cycle through `start` in the wait-for graph `waits` (robot -> the robots holding cells
/// it waits for; robots not in `waits` count as not waiting): the robots in order, each
/// waiting for the next, the last for `start`.
///
/// ```
/// use shelfbot::fleet::reserve::wait_cycle;
/// use std::collections::BTreeMap;
/// let w = |v: &[(&str, &[&str])]| -> BTreeMap<String, Vec<String>> {
///     v.iter().map(|(a, b)| (a.to_string(), b.iter().map(|s| s.to_string()).collect())).collect()
/// };
/// let waits = w(&[("a", &["b"]), ("b", &["c"]), ("c", &["a"]), ("d", &["a"])]);
/// assert_eq!(wait_cycle(&waits, "a").unwrap(), ["a", "b", "c"]);
/// assert_eq!(wait_cycle(&waits, "d"), None); // d waits, but nobody waits for d
/// ```
pub fn wait_cycle(waits: &BTreeMap<String, Vec<String>>, start: &str) -> Option<Vec<String>> {
    fn walk(
        waits: &BTreeMap<String, Vec<String>>,
        start: &str,
        at: &str,
        path: &mut Vec<String>,
        seen: &mut BTreeSet<String>,
    ) -> bool {
        for next in waits.get(at).into_iter().flatten() {
            if next == start {
                return true;
            }
            if !waits.contains_key(next) || !seen.insert(next.clone()) {
                continue;
            }
            path.push(next.clone());
            if walk(waits, start, next, path, seen) {
                return true;
            }
            path.pop();
        }
        false
    }
    let mut path = vec![start.to_string()];
    walk(waits, start, start, &mut path, &mut BTreeSet::new()).then_some(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn asking_to_drive_frees_the_row_and_the_last_drive_s_cells() {
        let mut r = Reservations::default();
        r.place("a", (0, 0), 0.0);
        r.place("b", (5, 0), 0.0);
        assert_eq!(
            r.request("a", 1.0, &[(0, 0), (1, 0), (2, 0)], Some("s1")),
            Grant::Go(1.0)
        );
        assert_eq!(
            r.request("b", 1.0, &[(5, 0), (4, 0), (3, 0)], Some("s2")),
            Grant::Go(1.0)
        );
        // a waits at (2, 0) for b's (3, 0); it no longer works s1, nor holds (0, 0)
        assert_eq!(
            r.request("a", 6.0, &[(2, 0), (3, 0)], Some("s2")),
            Grant::Held(vec![(3, 0)])
        );
        assert_eq!(r.holder(&Resource::Row("s1".into())), None);
        assert_eq!(r.holder(&Resource::Cell((0, 0))), None);
        assert_eq!(r.holder(&Resource::Cell((2, 0))), Some("a"));
        // so b, waiting in turn for s1, gets it from a's time 6
        assert_eq!(
            r.request("b", 4.0, &[(3, 0), (4, 0)], Some("s1")),
            Grant::Go(6.0)
        );
        // polling while it waits adds no lease
        let n = r.leases.len();
        assert_eq!(
            r.request("a", 6.5, &[(2, 0), (3, 0)], None),
            Grant::Held(vec![(3, 0)])
        );
        assert_eq!(r.leases.len(), n);
    }

    #[test]
    fn cells_left_behind_on_a_drive_are_free_from_then() {
        let mut r = Reservations::default();
        r.place("a", (0, 0), 0.0);
        assert_eq!(
            r.request("a", 1.0, &[(0, 0), (1, 0), (2, 0), (3, 0)], None),
            Grant::Go(1.0)
        );
        r.passed("a", 2.5, &[(0, 0), (1, 0), (7, 7)]);
        assert_eq!(r.holder(&Resource::Cell((0, 0))), None);
        assert_eq!(r.holder(&Resource::Cell((2, 0))), Some("a"));
        // b may cross (1, 0) from a's 2.5 s on, not (2, 0)
        assert_eq!(r.request("b", 1.0, &[(1, 1), (1, 0)], None), Grant::Go(2.5));
        assert_eq!(
            r.request("b", 3.0, &[(1, 0), (2, 0)], None),
            Grant::Held(vec![(2, 0)])
        );
        let open: Vec<&Lease> = r.leases.iter().filter(|l| l.robot == "a").collect();
        assert_eq!(open.len(), 3);
        assert_eq!(open[1].t_end, Some(2.5));
        assert_eq!(open[2].cells, [(2, 0), (3, 0)]);
    }

    #[test]
    fn a_wait_cycle_is_found_only_through_its_members() {
        let w: BTreeMap<String, Vec<String>> = [
            ("a", vec!["b"]),
            ("b", vec!["x", "a"]),
            ("x", vec![]),
            ("d", vec!["a"]),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.into_iter().map(String::from).collect()))
        .collect();
        assert_eq!(wait_cycle(&w, "b").unwrap(), ["b", "a"]);
        assert_eq!(wait_cycle(&w, "x"), None);
        assert_eq!(wait_cycle(&w, "d"), None);
        // a dead robot (not in the graph) closes no cycle
        let mut w2 = w.clone();
        w2.remove("b");
        assert_eq!(wait_cycle(&w2, "a"), None);
    }

    #[test]
    fn a_row_is_worked_by_one_robot_at_a_time() {
        let mut r = Reservations::default();
        r.place("a", (0, 0), 0.0);
        r.place("b", (9, 0), 0.0);
        assert_eq!(
            r.request("a", 1.0, &[(0, 0), (1, 0)], Some("s1")),
            Grant::Go(1.0)
        );
        assert_eq!(
            r.request("b", 1.0, &[(9, 0), (8, 0)], Some("s1")),
            Grant::Held(vec![])
        );
        // a leaves s1 at its time 10: b may work it from 10
        assert_eq!(
            r.request("a", 10.0, &[(1, 0), (2, 0)], None),
            Grant::Go(10.0)
        );
        assert_eq!(
            r.request("b", 3.0, &[(9, 0), (8, 0)], Some("s1")),
            Grant::Go(10.0)
        );
    }

    #[test]
    fn an_arrival_frees_the_drive_but_the_cell_and_row() {
        let mut r = Reservations::default();
        r.place("a", (0, 0), 0.0);
        assert_eq!(
            r.request("a", 1.0, &[(0, 0), (1, 0), (2, 0)], Some("s1")),
            Grant::Go(1.0)
        );
        r.arrived("a", 3.0, (2, 0));
        assert_eq!(r.holder(&Resource::Cell((0, 0))), None);
        assert_eq!(r.holder(&Resource::Cell((2, 0))), Some("a"));
        assert_eq!(r.holder(&Resource::Row("s1".into())), Some("a"));
        assert_eq!(r.request("b", 0.0, &[(1, 0)], None), Grant::Go(3.0));
    }

    #[test]
    fn a_dead_robot_keeps_its_cell_and_frees_the_rest() {
        let mut r = Reservations::default();
        r.place("a", (0, 0), 0.0);
        assert_eq!(
            r.request("a", 1.0, &[(0, 0), (1, 0)], Some("s1")),
            Grant::Go(1.0)
        );
        r.drop_robot("a", 2.0, Some((1, 0)));
        assert_eq!(r.holder(&Resource::Cell((1, 0))), Some("a"));
        assert_eq!(r.holder(&Resource::Cell((0, 0))), None);
        assert_eq!(r.holder(&Resource::Row("s1".into())), None);
        assert_eq!(r.request("b", 0.0, &[(0, 0)], Some("s1")), Grant::Go(2.0));
    }

    #[test]
    fn no_two_leases_on_a_cell_overlap() {
        // many robots, random requests: the leases of each cell never overlap in robot time
        use rand::{Rng, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let mut r = Reservations::default();
        let robots = ["a", "b", "c"];
        let mut clock = [0.0f64; 3];
        for (k, id) in robots.iter().enumerate() {
            r.place(id, (k * 3, 0), 0.0);
        }
        let mut at: [Cell; 3] = [(0, 0), (3, 0), (6, 0)];
        for _ in 0..500 {
            let k = rng.random_range(0..3);
            clock[k] += rng.random_range(0.0..3.0);
            let to: Cell = (rng.random_range(0..8), rng.random_range(0..2));
            let cells = vec![at[k], to];
            if let Grant::Go(t) = r.request(robots[k], clock[k], &cells, None) {
                clock[k] = t + 1.0;
                at[k] = to;
            }
        }
        let end: BTreeMap<String, f64> = robots
            .iter()
            .zip(clock)
            .map(|(id, t)| (id.to_string(), t + 1.0))
            .collect();
        r.close(&end);
        for (i, a) in r.leases.iter().enumerate() {
            for b in &r.leases[i + 1..] {
                if a.robot == b.robot || !a.cells.iter().any(|c| b.cells.contains(c)) {
                    continue;
                }
                let (ae, be) = (a.t_end.unwrap(), b.t_end.unwrap());
                assert!(
                    ae <= b.t_start + 1e-9 || be <= a.t_start + 1e-9,
                    "{a:?} overlaps {b:?}"
                );
            }
        }
    }
}
