//! # world: the store as the robot's stages share it
//!
//! The typed store world that the scenario loader builds and every later stage reads: the
//! occupancy grid, shelf rows with their slot positions, items with their ground truth, the
//! named locations the planner moves between, and how a package stands ([`Orientation`]).
//! It holds no YAML: [`crate::scenario`] builds a [`World`] from a scenario file.
//!
//! May depend on: nothing in the crate.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// How a package stands on the board.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Orientation {
    /// Upright, front to the aisle (as stocked).
    #[default]
    Upright,
    /// Fallen over sideways: its height lies along the row (a misalignment).
    Lying,
}

/// Distance from a shelf front (or table edge) at which the base stands (metres).
pub const STANDOFF: f64 = 0.45;

/// Distance from the buffer's stand point to its line of backroom stock (metres).
pub const STOCK_REACH: f64 = 0.7;

/// What a named location is.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum LocationKind {
    /// A shelf row.
    Row,
    /// The backroom buffer table.
    Buffer,
    /// The robot's start.
    Start,
}

/// A place the planner moves the robot between.
#[derive(Debug, Clone, Serialize)]
pub struct Location {
    /// PDDL object name.
    pub id: String,
    /// What it is.
    pub kind: LocationKind,
    /// Where the base stands (x, y, heading), world frame.
    pub stand: [f64; 3],
}

/// A shelf row in world coordinates.
#[derive(Debug, Clone, Serialize)]
pub struct RowWorld {
    /// Row id.
    pub id: String,
    /// Shelf id.
    pub shelf: String,
    /// Index of the row on its shelf (0 = bottom).
    pub index: usize,
    /// Board height (metres).
    pub height: f64,
    /// The group the row is meant for, if known.
    pub group: Option<String>,
    /// World centre of each slot on the board (z = board height).
    pub slots: Vec<[f64; 3]>,
    /// Item in each slot at the start.
    pub contents: Vec<Option<String>>,
    /// Unit vector the shelf front faces (x, y).
    pub facing: [f64; 2],
    /// Unit vector along the row, slot 0 to slot n-1 (x, y).
    pub along: [f64; 2],
    /// Slot width (metres).
    pub slot_width: f64,
    /// Board depth (metres).
    pub depth: f64,
}

/// An item with its ground truth.
#[derive(Debug, Clone, Serialize)]
pub struct WorldItem {
    /// Item id.
    pub id: String,
    /// True product group.
    pub group: String,
    /// Package colour.
    pub colour: [u8; 3],
    /// Optional dataset class for rendering.
    pub class: Option<String>,
    /// Size of its box as it stands at the start (w along the row, d, h): a lying package
    /// has its upright width and height swapped.
    pub size: [f64; 3],
    /// Its upright size (w, d, h).
    pub upright_size: [f64; 3],
    /// How it stands at the start.
    pub orientation: Orientation,
    /// Start position: centre of the package's bottom face, world frame.
    pub position: [f64; 3],
    /// Whether it is really there (a `missing-item` fault removes it from the store, not from
    /// the records).
    pub present: bool,
}

/// The geometry of a scenario.
#[derive(Debug, Clone, Default, Serialize)]
pub struct World {
    /// Grid width (cells).
    pub width: usize,
    /// Grid height (cells).
    pub height: usize,
    /// Metres per cell.
    pub resolution: f64,
    /// Occupancy, row-major with y = 0 at the bottom.
    pub occupied: Vec<bool>,
    /// Shelf rows, in file order.
    pub rows: Vec<RowWorld>,
    /// Items, in file order.
    pub items: Vec<WorldItem>,
    /// Named locations (rows, buffer, start) by id.
    pub locations: BTreeMap<String, Location>,
    /// The buffer table centre (x, y, top height).
    pub buffer_table: [f64; 3],
    /// The buffer's id.
    pub buffer_id: String,
}

impl World {
    /// Whether the cell under world point (x, y) is occupied (outside the map counts as occupied).
    pub fn is_occupied_at(&self, x: f64, y: f64) -> bool {
        if x < 0.0 || y < 0.0 {
            return true;
        }
        let (cx, cy) = (
            (x / self.resolution) as usize,
            (y / self.resolution) as usize,
        );
        cx >= self.width || cy >= self.height || self.occupied[cy * self.width + cx]
    }

    /// The row with this id.
    pub fn row(&self, id: &str) -> Option<&RowWorld> {
        self.rows.iter().find(|r| r.id == id)
    }

    /// The item with this id.
    pub fn item(&self, id: &str) -> Option<&WorldItem> {
        self.items.iter().find(|i| i.id == id)
    }

    /// The world as one row's camera view needs it: that row and the items in its slots
    /// only (no map, no other rows or locations), so that looking at one row costs what the
    /// row holds, not what the store holds. `None` for an unknown row.
    pub fn row_view(&self, row: &str) -> Option<World> {
        let r = self.row(row)?;
        let ids: std::collections::HashSet<&str> =
            r.contents.iter().flatten().map(String::as_str).collect();
        Some(World {
            width: 0,
            height: 0,
            resolution: self.resolution,
            occupied: Vec::new(),
            rows: vec![r.clone()],
            items: self
                .items
                .iter()
                .filter(|i| ids.contains(i.id.as_str()))
                .cloned()
                .collect(),
            locations: BTreeMap::new(),
            buffer_table: self.buffer_table,
            buffer_id: self.buffer_id.clone(),
        })
    }

    /// The location an item resting at `p` (bottom centre) is in: a row id, the buffer id, or
    /// `None` when it is on neither (on the floor, in the gripper, ...).
    pub fn locate(&self, p: [f64; 3]) -> Option<String> {
        for row in &self.rows {
            let (Some(first), Some(_)) = (row.slots.first(), row.slots.last()) else {
                continue;
            };
            let rel = [p[0] - first[0], p[1] - first[1]];
            let s = rel[0] * row.along[0] + rel[1] * row.along[1];
            let d = rel[0] * row.facing[0] + rel[1] * row.facing[1];
            let len = row.slots.len() as f64 * row.slot_width;
            let on_board = (p[2] - row.height).abs() < 0.03;
            if on_board
                && s >= -row.slot_width / 2.0 - 1e-9
                && s <= len - row.slot_width / 2.0 + 1e-9
                && d.abs() <= row.depth / 2.0 + 1e-9
            {
                return Some(row.id.clone());
            }
        }
        let t = self.buffer_table;
        if (p[2] - t[2]).abs() < 0.03 && (p[0] - t[0]).abs() <= 0.4 && (p[1] - t[1]).abs() <= 0.4 {
            return Some(self.buffer_id.clone());
        }
        None
    }

    /// The store with the items moved: `placements` gives an item's bottom centre (`None`: not
    /// in the store, e.g. in a gripper) and how it stands; the rows' contents follow (each item
    /// in its row's nearest slot). Items not named stay where they are.
    ///
    /// ```
    /// use shelfbot::world::{Orientation, World};
    /// let w = World::default();
    /// let moved = w.with_placements(&Default::default());
    /// assert!(moved.items.is_empty());
    /// ```
    pub fn with_placements(
        &self,
        placements: &BTreeMap<String, (Option<[f64; 3]>, Orientation)>,
    ) -> World {
        let mut w = self.clone();
        for it in &mut w.items {
            let Some((bottom, o)) = placements.get(&it.id) else {
                continue;
            };
            it.present = bottom.is_some();
            if let Some(b) = bottom {
                it.position = *b;
            }
            it.orientation = *o;
            let [uw, ud, uh] = it.upright_size;
            it.size = match o {
                Orientation::Upright => it.upright_size,
                Orientation::Lying => [uh, ud, uw],
            };
        }
        for row in &mut w.rows {
            row.contents = vec![None; row.slots.len()];
        }
        for it in w.items.clone().iter().filter(|i| i.present) {
            let p = it.position;
            let Some(loc) = self.locate(p) else { continue };
            let Some(row) = w.rows.iter_mut().find(|r| r.id == loc) else {
                continue;
            };
            let k = (0..row.slots.len()).min_by(|&a, &b| {
                let da = (row.slots[a][0] - p[0]).hypot(row.slots[a][1] - p[1]);
                let db = (row.slots[b][0] - p[0]).hypot(row.slots[b][1] - p[1]);
                da.total_cmp(&db)
            });
            if let Some(k) = k {
                row.contents[k] = Some(it.id.clone());
            }
        }
        w
    }

    /// Straight-line distance between the stand points of two locations (metres).
    pub fn distance(&self, a: &str, b: &str) -> Option<f64> {
        let (a, b) = (self.locations.get(a)?, self.locations.get(b)?);
        Some(((a.stand[0] - b.stand[0]).powi(2) + (a.stand[1] - b.stand[1]).powi(2)).sqrt())
    }
}

/// The location a fleet's robot stands at when a task begins away from its start
/// (`{robot}-here`): the task's start pose, and its start in the knowledge base.
///
/// ```
/// assert_eq!(shelfbot::world::here_location("bot2"), "bot2-here");
/// ```
pub fn here_location(robot: &str) -> String {
    format!("{robot}-here")
}
