//! The scenario YAML schema. Unknown keys are rejected; every id keeps its source location so
//! that cross-reference errors (an unknown item in a slot, a duplicate id) name a line.

use crate::world::Orientation;
use schemars::JsonSchema;
use serde::Deserialize;
use serde_saphyr::Spanned;

/// A located string (an id or a reference to one).
pub type Id = Spanned<String>;

/// A whole scenario file.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Short name; the default output folder is `out/<name>`.
    pub name: String,
    /// What the scenario shows.
    #[serde(default)]
    pub description: String,
    /// The anomaly-type package (a folder with domain.pddl, trees/ and anomalies.yaml),
    /// relative to the scenario file (default: the built-in store package, `domains/store/`,
    /// compiled into the binary). `package:` is another name for it.
    #[serde(default, alias = "package")]
    pub domain: Option<String>,
    /// Seed for everything random in the run (appearance noise, rendering).
    #[serde(default)]
    pub seed: u64,
    /// The store map.
    pub map: MapSpec,
    /// Product groups: what they look like (prior store knowledge says where they belong).
    pub groups: Vec<GroupSpec>,
    /// Shelves with rows and slots.
    pub shelves: Vec<ShelfSpec>,
    /// Items by id.
    pub items: Vec<ItemSpec>,
    /// The robot (give `robot:` or `robots:`; with `robots:` it is the first of the list).
    #[serde(default = "unset_robot")]
    pub robot: RobotSpec,
    /// Several robots sharing the store (`shelfbot fleet`): each with its own id and start.
    /// `shelfbot run` drives the first.
    #[serde(default)]
    pub robots: Vec<RobotSpec>,
    /// The backroom buffer.
    pub buffer: BufferSpec,
    /// What to do with the anomalies found.
    #[serde(default)]
    pub goal: GoalSpec,
    /// Where items must end up for the run to count as a success.
    #[serde(default)]
    pub expect: Vec<ExpectSpec>,
    /// Faults the (mock) robot and store inject during the run.
    #[serde(default)]
    pub faults: Vec<FaultSpec>,
    /// How the robot plans: the time budget of each planning call, and whether only a proven
    /// optimal plan will do.
    #[serde(default)]
    pub planning: PlanningSpec,
}

/// `planning:`: the budget of every planning call of the run (the first plan and every
/// replan).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PlanningSpec {
    /// Seconds for grounding and search together (default 2). The anytime search returns the
    /// best plan found within it.
    #[serde(default = "default_budget")]
    pub budget_s: f64,
    /// Only an optimal plan (A* with LM-cut) will do; without one within the budget the run
    /// ends unsuccessfully, naming the budget (default false: anytime search).
    #[serde(default)]
    pub optimal: bool,
}

fn default_budget() -> f64 {
    2.0
}

impl Default for PlanningSpec {
    fn default() -> Self {
        PlanningSpec {
            budget_s: default_budget(),
            optimal: false,
        }
    }
}

/// The store map: an occupancy grid drawn with characters.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MapSpec {
    /// Metres per cell.
    pub resolution: f64,
    /// Rows of the grid, top (y = max) first: `.` free floor, `#` wall, `S` shelf.
    pub grid: Vec<String>,
}

/// A product group.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GroupSpec {
    /// Group id (a PDDL object of type `product-group`).
    #[schemars(with = "String")]
    pub id: Id,
    /// Package colour, 0-255 RGB.
    pub colour: [u8; 3],
    /// Optional class name of the Grocery Store dataset, for rendering real crops.
    #[serde(default)]
    pub class: Option<String>,
}

/// One shelf: a unit of rows facing an aisle.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ShelfSpec {
    /// Shelf id.
    #[schemars(with = "String")]
    pub id: Id,
    /// World position (metres) of the shelf front's left end.
    pub origin: [f64; 2],
    /// Direction the shelf front faces: `north`, `south`, `east` or `west`.
    pub facing: Facing,
    /// Width of one slot along the shelf (metres).
    #[serde(default = "default_slot_width")]
    pub slot_width: f64,
    /// Depth of the boards (metres).
    #[serde(default = "default_depth")]
    pub depth: f64,
    /// Rows, bottom first.
    pub rows: Vec<RowSpec>,
}

fn default_slot_width() -> f64 {
    0.1
}

fn default_depth() -> f64 {
    0.3
}

/// Which way a shelf front faces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Facing {
    /// +y.
    North,
    /// -y.
    South,
    /// +x.
    East,
    /// -x.
    West,
}

/// One shelf row: a board at a height with slots.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RowSpec {
    /// Row id (a PDDL object of type `shelf-row`).
    #[schemars(with = "String")]
    pub id: Id,
    /// Board height above the floor (metres).
    pub height: f64,
    /// The product group this row is meant for (prior store knowledge), if any.
    #[serde(default)]
    #[schemars(with = "Option<String>")]
    pub group: Option<Id>,
    /// Slot contents left to right: an item id, or `~` for an empty slot.
    #[schemars(with = "Vec<Option<String>>")]
    pub slots: Vec<Option<Id>>,
}

/// An item on the shelves.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ItemSpec {
    /// Item id (a PDDL object of type `item`).
    #[schemars(with = "String")]
    pub id: Id,
    /// The product group it is (ground truth: perception never reads it).
    #[schemars(with = "String")]
    pub group: Id,
    /// Package size (width, depth, height) in metres, standing upright.
    #[serde(default = "default_item_size")]
    pub size: [f64; 3],
    /// How it stands (ground truth: perception sees it only in the image).
    #[serde(default)]
    pub orientation: Orientation,
}

fn default_item_size() -> [f64; 3] {
    [0.07, 0.07, 0.15]
}

/// The robot's id and start.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Robot id (a PDDL object of type `robot`).
    #[serde(default = "default_robot")]
    pub id: String,
    /// Start position (metres, world frame).
    pub start: [f64; 2],
}

fn default_robot() -> String {
    "robot".into()
}

/// `robot:` left out: a start no file can give (NaN), replaced by `robots:`'s first entry or
/// reported as missing by the loader.
fn unset_robot() -> RobotSpec {
    RobotSpec {
        id: default_robot(),
        start: [f64::NAN; 2],
    }
}

impl RobotSpec {
    /// Whether this is the placeholder of a file without `robot:`.
    pub fn is_unset(&self) -> bool {
        self.start.iter().any(|v| v.is_nan())
    }
}

impl ScenarioFile {
    /// Every robot of the store: `robots:` or, without it, the one `robot:`.
    pub fn all_robots(&self) -> Vec<RobotSpec> {
        if self.robots.is_empty() {
            vec![self.robot.clone()]
        } else {
            self.robots.clone()
        }
    }
}

/// The backroom buffer: a table where misplaced items can be dropped off.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BufferSpec {
    /// Buffer id (a PDDL object of type `location`).
    #[serde(default = "default_buffer")]
    pub id: String,
    /// Where the robot stands to use it (metres, world frame).
    pub position: [f64; 2],
    /// Centre of the table top (metres, world frame).
    pub table: [f64; 2],
    /// Table height (metres).
    #[serde(default = "default_table")]
    pub height: f64,
    /// Items on the table at the start: the backroom stock for restocking.
    #[serde(default)]
    #[schemars(with = "Vec<String>")]
    pub stock: Vec<Id>,
}

fn default_buffer() -> String {
    "buffer".into()
}

fn default_table() -> f64 {
    0.7
}

/// What to do with a flagged item.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Policy {
    /// Take it to the backroom buffer (the paper's demo).
    #[default]
    Buffer,
    /// Take it to a row of its own product group when the store knows one, else the buffer.
    GroupRow,
}

/// The `goal:` section.
#[derive(Debug, Clone, Default, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GoalSpec {
    /// Where flagged items go.
    #[serde(default)]
    pub policy: Policy,
}

/// One `expect:` entry: an item must end at a location (a row id or the buffer id).
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ExpectSpec {
    /// The item.
    #[schemars(with = "String")]
    pub item: Id,
    /// Row id, buffer id, or a product group id: then any row meant for that group will do
    /// (a store with several rows of a group puts a stray item back on whichever row it looks
    /// closest to).
    #[schemars(with = "String")]
    pub at: Id,
    /// How it must stand there (default: not checked).
    #[serde(default)]
    pub orientation: Option<Orientation>,
}

/// One injected fault (`faults:`), honoured by the in-process mock.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(
    deny_unknown_fields,
    rename_all = "kebab-case",
    rename_all_fields = "kebab-case"
)]
pub enum FaultSpec {
    /// The gripper closes on nothing on grasp attempt `attempt` (1-based) of `item`.
    GraspSlip {
        /// The item.
        #[schemars(with = "String")]
        item: Id,
        /// Which attempt at it slips (1-based).
        #[serde(default = "one")]
        attempt: usize,
    },
    /// Map cell (column, row from the bottom) becomes blocked (a customer, a trolley) when
    /// plan action number `from_action` (1-based, counted over the whole run) starts.
    BlockedCell {
        /// Cell: column and row (row 0 at the bottom of the map).
        #[schemars(with = "[usize; 2]")]
        cell: Spanned<[usize; 2]>,
        /// The action (1-based) from which it is blocked.
        #[serde(default = "one")]
        from_action: usize,
    },
    /// The arm goes into a protective stop `after` seconds into plan action `action`
    /// (1-based, counted over the whole run).
    ProtectiveStop {
        /// The action (1-based).
        #[schemars(with = "usize")]
        action: Spanned<usize>,
        /// Seconds into it.
        #[serde(default)]
        after: f64,
    },
    /// The robot connection drops at simulated time `time` (seconds) for `calls` calls.
    ConnectionDrop {
        /// Simulated time (s).
        time: f64,
        /// How many robot calls fail before it is back.
        #[serde(default = "three")]
        calls: usize,
    },
    /// The item is not in its slot, although the store's records (the KB) say it is: gone from
    /// the start (`from-action: 0`, the default: perception does not see it either), or taken
    /// away (by a customer) when plan action number `from-action` (1-based) starts, after
    /// perception saw it.
    MissingItem {
        /// The item.
        #[schemars(with = "String")]
        item: Id,
        /// 0: missing from the start; N: vanishes when action N starts.
        #[serde(default)]
        from_action: usize,
    },
}

fn one() -> usize {
    1
}

fn three() -> usize {
    3
}
