//! `shelfbot scenario generate`: a solvable store of any size with anomalies of the four
//! kinds, written as scenario YAML with `expect:` entries, for benchmarks and tests.
//!
//! The store is a grid of single-sided shelves facing south, in lines with a 1.5 m aisle in
//! front of each, a free corridor at both ends of every aisle, and the backroom buffer in the
//! bottom right corner. Rows are given product groups in turn (well-separated package colours);
//! every row keeps [`Store::free`] empty slots so that stray items can go home. Anomalies each
//! take a row of their own:
//! - misplaced: one item of a group of a distant colour in the row; expected on a row of its
//!   group (`at:` names the group, since perception picks the nearest of its rows),
//! - out-of-stock: an empty row, its group's stock in the backroom; expected on that row,
//! - fallen: one item lying; expected upright in its row,
//! - shuffled: two items of another group in the row; expected on a row of their group.
//!
//! A group takes in at most `free` stray items, so every home row has room.

use rand::seq::{IndexedRandom, SliceRandom};
use rand::{Rng, SeedableRng};
use std::fmt::Write;

/// The size and contents of a generated store (also the flags of `shelfbot scenario
/// generate`).
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct Store {
    /// Shelves (each one shelf unit of `rows` rows).
    #[arg(long, default_value_t = 2)]
    pub shelves: usize,
    /// Rows per shelf (1 to 4).
    #[arg(long, default_value_t = 2)]
    pub rows: usize,
    /// Slots per row (4 to 14: the arm reaches 0.65 m to each side of the shelf's middle).
    #[arg(long, default_value_t = 10)]
    pub slots: usize,
    /// Empty slots left in every row (0 to `slots` - 3): room for items that go home.
    #[arg(long, default_value_t = 2)]
    pub free: usize,
    /// Anomalies, mixed over the four kinds in turn (one row each).
    #[arg(long, default_value_t = 4)]
    pub anomalies: usize,
    /// Seed of every random choice (the same seed gives the same file).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Robots (more than 1: a `robots:` list for `shelfbot fleet`, `bot1`, `bot2`, ...,
    /// starting along the bottom aisle).
    #[arg(long, default_value_t = 1)]
    pub robots: usize,
}

impl Default for Store {
    fn default() -> Self {
        Store {
            shelves: 2,
            rows: 2,
            slots: 10,
            free: 2,
            anomalies: 4,
            seed: 1,
            robots: 1,
        }
    }
}

/// The `robot:` block, or with several robots a `robots:` list: `bot1`, `bot2`, ... every
/// metre along the bottom aisle (y = 0.75), on to the next lane up before the buffer's stand
/// at `stand_x`.
fn robots_yaml(n: usize, stand_x: f64) -> String {
    if n <= 1 {
        return "robot:\n  id: bot\n  start: [0.75, 0.75]\n".into();
    }
    let per_lane = (((stand_x - 1.0 - 0.75) / 1.0).floor() as usize + 1).max(1);
    let mut out = String::from("robots:\n");
    for k in 0..n {
        let (x, y) = (
            0.75 + (k % per_lane) as f64,
            0.75 + 0.5 * (k / per_lane) as f64,
        );
        let _ = writeln!(out, "  - {{ id: bot{}, start: [{x:.2}, {y:.2}] }}", k + 1);
    }
    out
}

/// Why a store cannot be generated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("scenario generate: {0}")]
pub struct GenerateError(pub String);

/// The most slots a generated row has: a shelf of 14 slots of 0.1 m is 1.4 m long, and the
/// arm, at the shelf's stand point in the middle, reaches the end slots of every row
/// (longer shelves need the base to move along them, which the skills do not do).
pub const MAX_SLOTS: usize = 14;

/// Package colours far apart in RGB.
const PALETTE: &[(&str, [u8; 3])] = &[
    ("juice", [236, 140, 30]),
    ("milk", [40, 90, 200]),
    ("cereal", [60, 170, 70]),
    ("soup", [200, 40, 50]),
    ("tea", [140, 60, 180]),
    ("pasta", [230, 210, 40]),
    ("soap", [40, 190, 200]),
    ("candy", [230, 110, 170]),
    ("coffee", [120, 80, 40]),
];

/// The four anomaly kinds, in the order the generator mixes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Misplaced,
    OutOfStock,
    Fallen,
    Shuffled,
}

const KINDS: [Kind; 4] = [
    Kind::Misplaced,
    Kind::OutOfStock,
    Kind::Fallen,
    Kind::Shuffled,
];

/// One row as generated: its group and its slots (item ids).
struct Row {
    id: String,
    group: usize,
    slots: Vec<Option<String>>,
}

/// What the generator has decided so far.
struct Plan {
    rows: Vec<Row>,
    /// Item id -> (group, lying).
    items: Vec<(String, usize, bool)>,
    stock: Vec<String>,
    expect: Vec<String>,
    /// Stray items each group takes in so far.
    incoming: Vec<usize>,
    /// Items made so far (for unique ids).
    next: usize,
}

impl Plan {
    /// Puts a new item into a slot of row `r`, taking out the item that stood there.
    fn replace(&mut self, r: usize, slot: usize, group: usize, lying: bool) -> String {
        if let Some(old) = self.rows[r].slots[slot].take() {
            self.items.retain(|(id, _, _)| *id != old);
        }
        let id = self.new_item(group, lying);
        self.rows[r].slots[slot] = Some(id.clone());
        id
    }

    fn new_item(&mut self, group: usize, lying: bool) -> String {
        self.next += 1;
        let id = format!("{}{}", PALETTE[group].0, self.next);
        self.items.push((id.clone(), group, lying));
        id
    }
}

fn colour_distance(a: usize, b: usize) -> f64 {
    let (p, q) = (PALETTE[a].1, PALETTE[b].1);
    p.iter()
        .zip(&q)
        .map(|(x, y)| (f64::from(*x) - f64::from(*y)).powi(2))
        .sum::<f64>()
        .sqrt()
}

impl Store {
    fn check(&self) -> Result<(), GenerateError> {
        let bad = |m: String| Err(GenerateError(m));
        if self.shelves == 0 || self.shelves > 400 {
            return bad(format!("--shelves {}: 1 to 400", self.shelves));
        }
        if !(1..=4).contains(&self.rows) {
            return bad(format!("--rows {}: 1 to 4 rows per shelf", self.rows));
        }
        if !(4..=MAX_SLOTS).contains(&self.slots) {
            return bad(format!(
                "--slots {}: 4 to {MAX_SLOTS} slots per row (the base stands at the middle of a shelf, and the arm reaches 0.65 m to each side)",
                self.slots
            ));
        }
        if self.free + 3 > self.slots {
            return bad(format!(
                "--free {}: a row of {} slots needs at least 3 products for perception",
                self.free, self.slots
            ));
        }
        let rows = self.shelves * self.rows;
        if self.anomalies > rows {
            return bad(format!(
                "--anomalies {}: a store of {rows} rows holds at most {rows} (one row each)",
                self.anomalies
            ));
        }
        Ok(())
    }

    /// The scenario YAML of this store.
    ///
    /// ```
    /// use shelfbot::scenario::{generate::Store, Scenario};
    /// let yaml = Store { shelves: 2, rows: 2, slots: 10, free: 2, anomalies: 3, seed: 7, robots: 1 }
    ///     .generate()
    ///     .unwrap();
    /// let s = Scenario::from_str(&yaml, "store.yaml".as_ref()).unwrap();
    /// assert_eq!(s.world.rows.len(), 4);
    /// assert!(s.spec.expect.len() >= 3);
    /// ```
    pub fn generate(&self) -> Result<String, GenerateError> {
        self.check()?;
        if !(1..=8).contains(&self.robots) {
            return Err(GenerateError(format!(
                "--robots {}: 1 to 8 robots",
                self.robots
            )));
        }
        let mut rng = rand_pcg::Pcg64::seed_from_u64(self.seed);
        let mut plan = self.clean_rows();
        let mut anomaly_rows: Vec<usize> = (0..plan.rows.len()).collect();
        anomaly_rows.shuffle(&mut rng);
        let groups = plan.incoming.len();
        let mut placed = 0;
        for &r in &anomaly_rows {
            if placed == self.anomalies {
                break;
            }
            // the kinds in turn; a row that cannot take the next kind takes the one after
            let fits = (0..KINDS.len()).any(|k| {
                let kind = KINDS[(placed + k + self.seed as usize) % KINDS.len()];
                self.place(kind, r, groups, &mut plan, &mut rng)
            });
            if fits {
                placed += 1;
            }
        }
        if placed < self.anomalies {
            return Err(GenerateError(format!(
                "could place only {placed} of {} anomalies in this store (too few groups or free slots)",
                self.anomalies
            )));
        }
        Ok(self.yaml(&plan, placed))
    }

    fn clean_rows(&self) -> Plan {
        let n = self.shelves * self.rows;
        // at least two rows per group where the store has them, so that a group keeps a row
        // with products when another of its rows is out of stock
        let groups = (n / 2).clamp(1, PALETTE.len());
        let mut plan = Plan {
            rows: Vec::with_capacity(n),
            items: Vec::new(),
            stock: Vec::new(),
            expect: Vec::new(),
            incoming: vec![0; groups],
            next: 0,
        };
        for r in 0..n {
            let group = r % groups;
            let mut slots = Vec::with_capacity(self.slots);
            for s in 0..self.slots {
                slots.push((s < self.slots - self.free).then(|| plan.new_item(group, false)));
            }
            plan.rows.push(Row {
                id: format!("s{}-r{}", r / self.rows + 1, r % self.rows + 1),
                group,
                slots,
            });
        }
        plan
    }

    /// Puts one anomaly of `kind` into row `r`; false when it does not fit.
    fn place(
        &self,
        kind: Kind,
        r: usize,
        groups: usize,
        plan: &mut Plan,
        rng: &mut impl Rng,
    ) -> bool {
        let own = plan.rows[r].group;
        let far: Vec<usize> = (0..groups)
            .filter(|&g| g != own && colour_distance(g, own) > 150.0)
            .collect();
        let filled = self.slots - self.free;
        match kind {
            Kind::Misplaced | Kind::Shuffled => {
                let n = if kind == Kind::Misplaced { 1 } else { 2 };
                // enough of the row's own products around the strays for the row rules:
                // three beside a misplaced item, four beside a shuffled pair
                if filled < n + 3 + usize::from(kind == Kind::Shuffled) {
                    return false;
                }
                let Some(&g) = far
                    .iter()
                    .filter(|&&g| plan.incoming[g] + n <= self.free)
                    .collect::<Vec<_>>()
                    .choose(rng)
                    .copied()
                else {
                    return false;
                };
                plan.incoming[g] += n;
                let mut at: Vec<usize> = (0..filled).collect();
                at.shuffle(rng);
                for &slot in at.iter().take(n) {
                    let id = plan.replace(r, slot, g, false);
                    plan.expect
                        .push(format!("{{ item: {id}, at: {} }}", PALETTE[g].0));
                }
            }
            Kind::OutOfStock => {
                // one backroom stock per group, so the restock is unambiguous, and the group
                // keeps a row with products (where its strays go home)
                let stocked = plan
                    .stock
                    .iter()
                    .any(|i| plan.items.iter().any(|(id, g, _)| id == i && *g == own));
                let other_rows = plan.rows.iter().enumerate().any(|(k, row)| {
                    k != r && row.group == own && row.slots.iter().any(Option::is_some)
                });
                if stocked || !other_rows || plan.stock.len() + 2 > 8 {
                    return false;
                }
                let gone: Vec<String> = plan.rows[r]
                    .slots
                    .iter_mut()
                    .filter_map(Option::take)
                    .collect();
                plan.items.retain(|(id, _, _)| !gone.contains(id));
                for _ in 0..2 {
                    let id = plan.new_item(own, false);
                    plan.expect
                        .push(format!("{{ item: {id}, at: {} }}", plan.rows[r].id));
                    plan.stock.push(id);
                }
            }
            Kind::Fallen => {
                let slot = rng.random_range(0..filled);
                let id = plan.replace(r, slot, own, true);
                plan.expect.push(format!(
                    "{{ item: {id}, at: {}, orientation: upright }}",
                    plan.rows[r].id
                ));
            }
        }
        true
    }

    /// Cells of one shelf along its line, and shelves per line.
    fn geometry(&self) -> (usize, usize) {
        let cells = (self.slots as f64 * 0.1 / 0.5).ceil() as usize;
        let per_line = (self.shelves as f64).sqrt().ceil().max(1.0) as usize;
        (cells, per_line)
    }

    /// Where shelf `s` stands: its first grid column and its grid row (from the bottom).
    fn place_of(&self, s: usize) -> (usize, usize) {
        let (cells, per_line) = self.geometry();
        (2 + (s % per_line) * (cells + 1), 4 + 4 * (s / per_line))
    }

    /// The map: walls around, the shelves' cells, the buffer table in the bottom right corner.
    fn grid(&self) -> Vec<Vec<char>> {
        let (cells, per_line) = self.geometry();
        let lines = self.shelves.div_ceil(per_line);
        // wall, corridor, shelves with a gap after each, corridor, buffer table, wall
        let width = 1 + 1 + per_line * (cells + 1) + 3 + 1;
        let height = 4 * lines + 2;
        let mut grid = vec![vec!['.'; width]; height];
        for (y, row) in grid.iter_mut().enumerate() {
            for (x, c) in row.iter_mut().enumerate() {
                if x == 0 || y == 0 || x == width - 1 || y == height - 1 {
                    *c = '#';
                }
            }
        }
        for s in 0..self.shelves {
            let (x0, y_cell) = self.place_of(s);
            for c in &mut grid[height - 1 - y_cell][x0..x0 + cells] {
                *c = 'S';
            }
        }
        grid[height - 2][width - 2] = 'S';
        grid
    }

    fn shelves_yaml(&self, plan: &Plan, out: &mut String) {
        out.push_str("shelves:\n");
        let step = if self.rows > 1 {
            (0.65f64 / (self.rows - 1) as f64).min(0.3)
        } else {
            0.0
        };
        for s in 0..self.shelves {
            let (x0, y_cell) = self.place_of(s);
            let _ = writeln!(
                out,
                "  - id: s{}\n    origin: [{:.1}, {:.1}]\n    facing: south\n    rows:",
                s + 1,
                x0 as f64 * 0.5,
                y_cell as f64 * 0.5
            );
            for k in 0..self.rows {
                let row = &plan.rows[s * self.rows + k];
                let slots: Vec<&str> = row
                    .slots
                    .iter()
                    .map(|x| x.as_deref().unwrap_or("~"))
                    .collect();
                let _ = writeln!(
                    out,
                    "      - id: {}\n        height: {:.2}\n        group: {}\n        slots: [{}]",
                    row.id,
                    0.35 + step * k as f64,
                    PALETTE[row.group].0,
                    slots.join(", ")
                );
            }
        }
    }

    fn yaml(&self, plan: &Plan, anomalies: usize) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "# Generated by `shelfbot scenario generate --shelves {} --rows {} --slots {} --free {} --anomalies {} --seed {}`.",
            self.shelves, self.rows, self.slots, self.free, self.anomalies, self.seed
        );
        let _ = writeln!(
            out,
            "name: store_{}x{}x{}_{anomalies}a_seed{}\ndescription: Generated store, {} shelves of {} rows of {} slots, {} items, {anomalies} anomalies.\nseed: {}",
            self.shelves, self.rows, self.slots, self.seed,
            self.shelves, self.rows, self.slots, plan.items.len(), self.seed
        );
        let grid = self.grid();
        out.push_str("map:\n  resolution: 0.5\n  grid:\n");
        for row in &grid {
            let _ = writeln!(out, "    - \"{}\"", row.iter().collect::<String>());
        }
        out.push_str("groups:\n");
        for (name, c) in PALETTE.iter().take(plan.incoming.len()) {
            let _ = writeln!(
                out,
                "  - {{ id: {name}, colour: [{}, {}, {}] }}",
                c[0], c[1], c[2]
            );
        }
        self.shelves_yaml(plan, &mut out);
        out.push_str("items:\n");
        for (id, g, lying) in &plan.items {
            let o = if *lying { ", orientation: lying" } else { "" };
            let _ = writeln!(out, "  - {{ id: {id}, group: {}{o} }}", PALETTE[*g].0);
        }
        // the buffer table in the bottom right corner, the base 0.55 m to its left
        let width = grid.first().map_or(0, Vec::len);
        let table = [(width - 2) as f64 * 0.5 + 0.25, 0.75];
        out.push_str(&robots_yaml(self.robots, table[0] - 0.55));
        let _ = writeln!(
            out,
            "buffer:\n  id: backroom\n  position: [{:.2}, {:.2}]\n  table: [{:.2}, {:.2}]\n  height: 0.7\n  stock: [{}]",
            table[0] - 0.55,
            table[1],
            table[0],
            table[1],
            plan.stock.join(", ")
        );
        out.push_str("goal:\n  policy: group-row\n");
        out.push_str(if plan.expect.is_empty() {
            "expect: []\n"
        } else {
            "expect:\n"
        });
        for e in &plan.expect {
            let _ = writeln!(out, "  - {e}");
        }
        out
    }
}
