//! Building the [`World`] from a scenario file: the occupancy grid, the shelf rows with their
//! slot positions, the items where they stand, and the named locations the planner moves
//! between. The types live in [`crate::world`]; this file only reads the YAML into them.

use super::schema::{BufferSpec, Facing, FaultSpec, GroupSpec, ItemSpec, ScenarioFile, ShelfSpec};
use crate::world::{
    Location, LocationKind, Orientation, RowWorld, World, WorldItem, STANDOFF, STOCK_REACH,
};
use serde_saphyr::Location as YamlLocation;
use std::collections::BTreeMap;

/// A build error: where in the file (when known) and what.
pub(super) type BuildError = (Option<YamlLocation>, String);

/// The scenario's groups and items by id.
struct Catalogue<'a> {
    spec: &'a ScenarioFile,
    groups: BTreeMap<&'a str, &'a GroupSpec>,
    items: BTreeMap<&'a str, &'a ItemSpec>,
}

impl<'a> Catalogue<'a> {
    fn new(spec: &'a ScenarioFile) -> Self {
        Catalogue {
            spec,
            groups: spec
                .groups
                .iter()
                .map(|g| (g.id.value.as_str(), g))
                .collect(),
            items: spec
                .items
                .iter()
                .map(|i| (i.id.value.as_str(), i))
                .collect(),
        }
    }

    /// The world item for `id` with its bottom centre at `position` (`None`: no such item).
    fn item(&self, id: &str, position: [f64; 3]) -> Option<WorldItem> {
        self.items
            .get(id)
            .map(|i| world_item(self.spec, &self.groups, i, position))
    }
}

/// The world of scenario file `spec`: the grid, the shelves, the buffer and the start, in
/// that order, then a check that the base can stand at every location.
pub(super) fn build(spec: &ScenarioFile) -> Result<World, BuildError> {
    let resolution = spec.map.resolution;
    if !(resolution.is_finite() && resolution > 0.0) {
        return Err((
            None,
            format!("map.resolution must be > 0, got {resolution}"),
        ));
    }
    let (width, height, occupied) = occupancy(&spec.map.grid)?;
    let catalogue = Catalogue::new(spec);
    let mut world = World {
        width,
        height,
        resolution,
        occupied,
        buffer_table: [
            spec.buffer.table[0],
            spec.buffer.table[1],
            spec.buffer.height,
        ],
        buffer_id: spec.buffer.id.clone(),
        ..World::default()
    };
    for shelf in &spec.shelves {
        add_shelf(&mut world, &catalogue, shelf)?;
    }
    sort_items_in_file_order(&mut world, spec);
    add_buffer(&mut world, &catalogue, &spec.buffer);
    for robot in spec.all_robots() {
        let start_id = format!("{}-start", robot.id);
        world.locations.insert(
            start_id.clone(),
            Location {
                id: start_id,
                kind: LocationKind::Start,
                stand: [robot.start[0], robot.start[1], 0.0],
            },
        );
    }
    check_stands(&world)?;
    Ok(world)
}

/// The occupancy grid of `map.grid` (first line at the top): width, height, cells row-major
/// with y = 0 at the bottom.
fn occupancy(grid: &[String]) -> Result<(usize, usize, Vec<bool>), BuildError> {
    let height = grid.len();
    let width = grid.iter().map(|r| r.chars().count()).max().unwrap_or(0);
    if width == 0 || height == 0 {
        return Err((None, "map.grid is empty".into()));
    }
    let mut occupied = vec![false; width * height];
    for (r, line) in grid.iter().enumerate() {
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
    Ok((width, height, occupied))
}

fn facing_vec(f: Facing) -> [f64; 2] {
    match f {
        Facing::North => [0.0, 1.0],
        Facing::South => [0.0, -1.0],
        Facing::East => [1.0, 0.0],
        Facing::West => [-1.0, 0.0],
    }
}

/// One shelf's rows, their items and their (shared) location.
fn add_shelf(world: &mut World, cat: &Catalogue, shelf: &ShelfSpec) -> Result<(), BuildError> {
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
        for (slot, id) in slots.iter().zip(&row.slots) {
            if let Some(item) = id.as_ref().and_then(|id| cat.item(&id.value, *slot)) {
                world.items.push(item);
            }
        }
        world.locations.insert(
            row.id.value.clone(),
            Location {
                id: row.id.value.clone(),
                kind: LocationKind::Row,
                stand,
            },
        );
        world.rows.push(RowWorld {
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
    Ok(())
}

/// Items in file order (the order of `items:`), not slot order.
fn sort_items_in_file_order(world: &mut World, spec: &ScenarioFile) {
    let order: BTreeMap<&str, usize> = spec
        .items
        .iter()
        .enumerate()
        .map(|(k, i)| (i.id.value.as_str(), k))
        .collect();
    world
        .items
        .sort_by_key(|i| order.get(i.id.as_str()).copied().unwrap_or(usize::MAX));
}

/// The buffer's location and its backroom stock. The stock stands in a line across the arm's
/// reach, 0.7 m from where the base stands, 0.1 m apart (the drop-off spots are nearer,
/// 0.55 m out).
fn add_buffer(world: &mut World, cat: &Catalogue, b: &BufferSpec) {
    let n_stock = b.stock.len();
    let (dx, dy) = (b.table[0] - b.position[0], b.table[1] - b.position[1]);
    let n = dx.hypot(dy).max(1e-9);
    let (ux, uy) = (dx / n, dy / n);
    for (k, id) in b.stock.iter().enumerate() {
        let side = (k as f64 - (n_stock as f64 - 1.0) / 2.0) * 0.1;
        let p = [
            b.position[0] + ux * STOCK_REACH - uy * side,
            b.position[1] + uy * STOCK_REACH + ux * side,
            b.height,
        ];
        if let Some(item) = cat.item(&id.value, p) {
            world.items.push(item);
        }
    }
    world.locations.insert(
        b.id.clone(),
        Location {
            id: b.id.clone(),
            kind: LocationKind::Buffer,
            stand: [b.position[0], b.position[1], dy.atan2(dx)],
        },
    );
}

/// Every location's stand point is free floor.
fn check_stands(world: &World) -> Result<(), BuildError> {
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
    Ok(())
}

fn world_item(
    spec: &ScenarioFile,
    groups: &BTreeMap<&str, &GroupSpec>,
    item: &ItemSpec,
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
