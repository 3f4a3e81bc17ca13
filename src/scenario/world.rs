//! The world model derived from a scenario: grid, shelf rows with slot positions, items, and
//! the named locations the planner moves between.

use super::schema::{Facing, FaultSpec, Orientation, ScenarioFile};
use serde::Serialize;
use serde_saphyr::Location as YamlLocation;
use std::collections::BTreeMap;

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

type BuildError = (Option<YamlLocation>, String);

fn facing_vec(f: Facing) -> [f64; 2] {
    match f {
        Facing::North => [0.0, 1.0],
        Facing::South => [0.0, -1.0],
        Facing::East => [1.0, 0.0],
        Facing::West => [-1.0, 0.0],
    }
}

fn world_item(
    spec: &ScenarioFile,
    groups: &BTreeMap<&str, &super::schema::GroupSpec>,
    item: &super::schema::ItemSpec,
    position: [f64; 3],
) -> WorldItem {
    let g = groups.get(item.group.value.as_str());
    let [w, d, h] = item.size;
    let missing = spec
        .faults
        .iter()
        .any(|f| matches!(f, FaultSpec::MissingItem { item: i, from_action: 0 } if i.value == item.id.value));
    WorldItem {
        id: item.id.value.clone(),
        group: item.group.value.clone(),
        colour: g.map_or([128, 128, 128], |g| g.colour),
        class: g.and_then(|g| g.class.clone()),
        size: match item.orientation {
            Orientation::Upright => [w, d, h],
            Orientation::Lying => [h, d, w],
        },
        upright_size: [w, d, h],
        orientation: item.orientation,
        position,
        present: !missing,
    }
}

impl World {
    pub(super) fn build(spec: &ScenarioFile) -> Result<World, BuildError> {
        let res = spec.map.resolution;
        if !(res.is_finite() && res > 0.0) {
            return Err((None, format!("map.resolution must be > 0, got {res}")));
        }
        let height = spec.map.grid.len();
        let width = spec
            .map
            .grid
            .iter()
            .map(|r| r.chars().count())
            .max()
            .unwrap_or(0);
        if width == 0 || height == 0 {
            return Err((None, "map.grid is empty".into()));
        }
        let mut occupied = vec![false; width * height];
        for (r, line) in spec.map.grid.iter().enumerate() {
            let y = height - 1 - r;
            for (x, c) in line.chars().enumerate() {
                occupied[y * width + x] = match c {
                    '.' | ' ' => false,
                    '#' | 'S' => true,
                    other => {
                        return Err((
                            None,
                            format!(
                                "map.grid row {}: unknown cell `{other}` (use `.`, `#` or `S`)",
                                r + 1
                            ),
                        ))
                    }
                };
            }
        }
        let groups: BTreeMap<&str, &super::schema::GroupSpec> = spec
            .groups
            .iter()
            .map(|g| (g.id.value.as_str(), g))
            .collect();
        let mut rows = Vec::new();
        let mut items = Vec::new();
        let mut locations = BTreeMap::new();
        let item_spec: BTreeMap<&str, &super::schema::ItemSpec> = spec
            .items
            .iter()
            .map(|i| (i.id.value.as_str(), i))
            .collect();
        for shelf in &spec.shelves {
            let facing = facing_vec(shelf.facing);
            // Slots run left to right as seen from the aisle.
            let along = [-facing[1], facing[0]];
            let n_slots = shelf.rows.iter().map(|r| r.slots.len()).max().unwrap_or(0);
            let length = n_slots as f64 * shelf.slot_width;
            let front_centre = [
                shelf.origin[0] + along[0] * length / 2.0,
                shelf.origin[1] + along[1] * length / 2.0,
            ];
            let stand = [
                front_centre[0] + facing[0] * STANDOFF,
                front_centre[1] + facing[1] * STANDOFF,
                (-facing[1]).atan2(-facing[0]),
            ];
            for (index, row) in shelf.rows.iter().enumerate() {
                if !(row.height.is_finite() && row.height >= 0.0) {
                    return Err((
                        Some(row.id.referenced),
                        format!("row `{}`: height must be >= 0", row.id.value),
                    ));
                }
                let slots: Vec<[f64; 3]> = (0..row.slots.len())
                    .map(|k| {
                        let s = (k as f64 + 0.5) * shelf.slot_width;
                        [
                            shelf.origin[0] + along[0] * s - facing[0] * shelf.depth / 2.0,
                            shelf.origin[1] + along[1] * s - facing[1] * shelf.depth / 2.0,
                            row.height,
                        ]
                    })
                    .collect();
                for (k, slot) in row.slots.iter().enumerate() {
                    if let Some(id) = slot {
                        let Some(spec_item) = item_spec.get(id.value.as_str()) else {
                            continue;
                        };
                        items.push(world_item(spec, &groups, spec_item, slots[k]));
                    }
                }
                locations.insert(
                    row.id.value.clone(),
                    Location {
                        id: row.id.value.clone(),
                        kind: LocationKind::Row,
                        stand,
                    },
                );
                rows.push(RowWorld {
                    id: row.id.value.clone(),
                    shelf: shelf.id.value.clone(),
                    index,
                    height: row.height,
                    group: row.group.as_ref().map(|g| g.value.clone()),
                    slots,
                    contents: row
                        .slots
                        .iter()
                        .map(|s| s.as_ref().map(|i| i.value.clone()))
                        .collect(),
                    facing,
                    along,
                    slot_width: shelf.slot_width,
                    depth: shelf.depth,
                });
            }
        }
        // Items in file order (the order of `items:`), not slot order.
        let order: BTreeMap<&str, usize> = spec
            .items
            .iter()
            .enumerate()
            .map(|(k, i)| (i.id.value.as_str(), k))
            .collect();
        items.sort_by_key(|i| order.get(i.id.as_str()).copied().unwrap_or(usize::MAX));
        let b = &spec.buffer;
        // Backroom stock stands in a line across the arm's reach, 0.7 m from where the base
        // stands, 0.1 m apart (the drop-off spots are nearer, 0.55 m out).
        let n_stock = b.stock.len();
        let (dx, dy) = (b.table[0] - b.position[0], b.table[1] - b.position[1]);
        let n = dx.hypot(dy).max(1e-9);
        let (ux, uy) = (dx / n, dy / n);
        for (k, id) in b.stock.iter().enumerate() {
            if let Some(spec_item) = item_spec.get(id.value.as_str()) {
                let side = (k as f64 - (n_stock as f64 - 1.0) / 2.0) * 0.1;
                let p = [
                    b.position[0] + ux * STOCK_REACH - uy * side,
                    b.position[1] + uy * STOCK_REACH + ux * side,
                    b.height,
                ];
                items.push(world_item(spec, &groups, spec_item, p));
            }
        }
        let to_table = [b.table[0] - b.position[0], b.table[1] - b.position[1]];
        locations.insert(
            b.id.clone(),
            Location {
                id: b.id.clone(),
                kind: LocationKind::Buffer,
                stand: [b.position[0], b.position[1], to_table[1].atan2(to_table[0])],
            },
        );
        let start_id = format!("{}-start", spec.robot.id);
        locations.insert(
            start_id.clone(),
            Location {
                id: start_id,
                kind: LocationKind::Start,
                stand: [spec.robot.start[0], spec.robot.start[1], 0.0],
            },
        );
        let world = World {
            width,
            height,
            resolution: res,
            occupied,
            rows,
            items,
            locations,
            buffer_table: [b.table[0], b.table[1], b.height],
            buffer_id: b.id.clone(),
        };
        for loc in world.locations.values() {
            if world.is_occupied_at(loc.stand[0], loc.stand[1]) {
                return Err((
                    None,
                    format!(
                        "location `{}`: the base would stand at ({:.2}, {:.2}), which is not free floor",
                        loc.id, loc.stand[0], loc.stand[1]
                    ),
                ));
            }
        }
        Ok(world)
    }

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

    /// Straight-line distance between the stand points of two locations (metres).
    pub fn distance(&self, a: &str, b: &str) -> Option<f64> {
        let (a, b) = (self.locations.get(a)?, self.locations.get(b)?);
        Some(((a.stand[0] - b.stand[0]).powi(2) + (a.stand[1] - b.stand[1]).powi(2)).sqrt())
    }
}
