//! # scenario: the scenario YAML, loaded into a world
//!
//! Owns the scenario schema ([`schema`]: store map, shelves, rows, slots, items, robot start,
//! buffer, goal, `faults:`, `expect:`), loading with located errors (line and column; unknown
//! keys and wrong types rejected by the YAML layer, dangling or duplicate ids by
//! [`Scenario::load`]), building the [`World`] (the types live in [`crate::world`]) and the
//! store generator ([`generate`]).
//!
//! May depend on: world.
//!
//! YAML is read with `serde-saphyr`: `serde_yaml` is deprecated upstream, and serde-saphyr is
//! maintained, panic-free on bad input and reports every error with line, column and a snippet.

pub mod cli;
pub mod generate;
pub mod schema;
mod world;

use crate::world::World;

pub use schema::*;

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why a scenario could not be loaded.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// YAML syntax, an unknown key or a wrong type (the message includes line, column and a
    /// snippet).
    #[error("{path}:{line}:{column}: {message}")]
    Yaml {
        /// The file.
        path: PathBuf,
        /// 1-based line (0 when unknown).
        line: u64,
        /// 1-based column (0 when unknown).
        column: u64,
        /// The parser's report.
        message: String,
    },
    /// A well-formed file that does not make sense (dangling reference, duplicate id, ...).
    #[error("{path}:{line}:{column}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// 1-based column.
        column: u64,
        /// What is wrong.
        message: String,
    },
}

impl ScenarioError {
    /// The 1-based line the error points at, when known.
    pub fn line(&self) -> Option<u64> {
        match self {
            ScenarioError::Yaml { line, .. } | ScenarioError::Invalid { line, .. } => {
                (*line > 0).then_some(*line)
            }
            ScenarioError::Io { .. } => None,
        }
    }
}

/// A loaded, cross-checked scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Where it was read from.
    pub path: PathBuf,
    /// The file as written.
    pub spec: ScenarioFile,
    /// The geometry derived from it.
    pub world: World,
}

impl Scenario {
    /// Reads and checks a scenario file.
    ///
    /// ```
    /// let s = shelfbot::scenario::Scenario::load("scenarios/misplaced_item.yaml").unwrap();
    /// assert!(s.world.rows.len() >= 2);
    /// ```
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref().to_path_buf();
        let text = std::fs::read_to_string(&path).map_err(|source| ScenarioError::Io {
            path: path.clone(),
            source,
        })?;
        Self::from_str(&text, &path)
    }

    /// Parses and checks scenario text; `path` is used in messages and to resolve `domain:`.
    pub fn from_str(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        let mut spec: ScenarioFile = serde_saphyr::from_str(text).map_err(|e| {
            let (line, column) = e
                .location()
                .map(|l| (l.line(), l.column()))
                .unwrap_or((0, 0));
            let mut message = e.to_string();
            if let Some(k) = key_at(text, line, column)
                && !message.contains(&format!("`{k}`"))
            {
                message = format!("key `{k}`: {message}");
            }
            ScenarioError::Yaml {
                path: path.to_path_buf(),
                line,
                column,
                message,
            }
        })?;
        let with_key = |e: ScenarioError| match e {
            ScenarioError::Invalid {
                path,
                line,
                column,
                message,
            } if line > 0 => {
                let message = match key_at(text, line, column) {
                    Some(k) if !message.starts_with("key `") => format!("key `{k}`: {message}"),
                    _ => message,
                };
                ScenarioError::Invalid {
                    path,
                    line,
                    column,
                    message,
                }
            }
            other => other,
        };
        check_robots(&mut spec, path, text)?;
        check(&spec, path).map_err(with_key)?;
        check_planning(&spec, path, text)?;
        let world = world::build(&spec)
            .map_err(|(loc, message)| ScenarioError::Invalid {
                path: path.to_path_buf(),
                line: loc.map_or(0, |l| l.line()),
                column: loc.map_or(0, |l| l.column()),
                message,
            })
            .map_err(with_key)?;
        Ok(Scenario {
            path: path.to_path_buf(),
            spec,
            world,
        })
    }

    /// The store as one robot of a fleet sees it: `robot:` is that robot (its id and start),
    /// the world as `world` says it is now (items where they stand). `None` for an id that is
    /// not in `robots:`.
    ///
    /// ```
    /// let s = shelfbot::scenario::Scenario::load("scenarios/fleet_three_robots.yaml").unwrap();
    /// let b = s.for_robot("bot2", s.world.clone()).unwrap();
    /// assert_eq!(b.spec.robot.id, "bot2");
    /// assert!(s.for_robot("nobody", s.world.clone()).is_none());
    /// ```
    pub fn for_robot(&self, id: &str, world: World) -> Option<Scenario> {
        let robot = self.spec.all_robots().into_iter().find(|r| r.id == id)?;
        let mut spec = self.spec.clone();
        spec.robot = robot;
        Some(Scenario {
            path: self.path.clone(),
            spec,
            world,
        })
    }
}

fn invalid<T>(path: &Path, id: &serde_saphyr::Spanned<T>, message: String) -> ScenarioError {
    ScenarioError::Invalid {
        path: path.to_path_buf(),
        line: id.referenced.line(),
        column: id.referenced.column(),
        message,
    }
}

/// `robot:` or `robots:` (not both, not neither); robot ids valid and unique; with `robots:`,
/// `robot:` becomes its first entry.
fn check_robots(spec: &mut ScenarioFile, path: &Path, text: &str) -> Result<(), ScenarioError> {
    let at = |key: &str| {
        text.lines()
            .enumerate()
            .find_map(|(i, l)| l.starts_with(key).then_some((i as u64 + 1, 1)))
            .unwrap_or((1, 1))
    };
    let err = |(line, column): (u64, u64), message: String| ScenarioError::Invalid {
        path: path.to_path_buf(),
        line,
        column,
        message,
    };
    match (spec.robot.is_unset(), spec.robots.is_empty()) {
        (true, true) => return Err(err((1, 1), "missing `robot:` (or `robots:`)".into())),
        (false, false) => {
            return Err(err(
                at("robots:"),
                "give `robot:` or `robots:`, not both".into(),
            ))
        }
        (true, false) => spec.robot = spec.robots[0].clone(),
        (false, true) => {}
    }
    let mut seen = HashSet::new();
    for r in spec.all_robots() {
        if !is_pddl_name(&r.id) {
            return Err(err(
                at("robot"),
                format!("robot id `{}` is not a valid name (letters, digits, `-` and `_`, starting with a letter)", r.id),
            ));
        }
        if !seen.insert(r.id.clone()) {
            return Err(err(at("robots:"), format!("duplicate robot id `{}`", r.id)));
        }
        if r.start.iter().any(|v| !v.is_finite()) {
            return Err(err(
                at("robot"),
                format!("robot `{}`: start must be two numbers", r.id),
            ));
        }
    }
    Ok(())
}

/// `planning.budget_s` must be a positive number of seconds.
fn check_planning(spec: &ScenarioFile, path: &Path, text: &str) -> Result<(), ScenarioError> {
    let b = spec.planning.budget_s;
    if b.is_finite() && b > 0.0 && b <= 86_400.0 {
        return Ok(());
    }
    let (line, column) = text
        .lines()
        .enumerate()
        .find_map(|(i, l)| l.find("budget_s").map(|c| (i as u64 + 1, c as u64 + 1)))
        .unwrap_or((0, 0));
    Err(ScenarioError::Invalid {
        path: path.to_path_buf(),
        line,
        column,
        message: format!(
            "key `planning.budget_s`: {b} is not a planning budget (seconds, more than 0, at most a day)"
        ),
    })
}

/// Cross-reference checks: every id unique, every reference resolves, every item in one slot.
fn check(spec: &ScenarioFile, path: &Path) -> Result<(), ScenarioError> {
    check_ids(spec, path)?;
    let known = Known::new(spec);
    check_item_groups(spec, path, &known)?;
    check_placement(spec, path, &known)?;
    check_faults(spec, path, &known)?;
    check_expect(spec, path, &known)
}

/// The ids a scenario declares, by kind.
struct Known<'a> {
    groups: HashSet<&'a str>,
    items: HashSet<&'a str>,
    rows: HashSet<&'a str>,
}

impl<'a> Known<'a> {
    fn new(spec: &'a ScenarioFile) -> Self {
        Known {
            groups: spec.groups.iter().map(|g| g.id.value.as_str()).collect(),
            items: spec.items.iter().map(|i| i.id.value.as_str()).collect(),
            rows: spec
                .shelves
                .iter()
                .flat_map(|s| s.rows.iter().map(|r| r.id.value.as_str()))
                .collect(),
        }
    }
}

/// Every group, shelf, row and item id is a valid PDDL name, declared once.
fn check_ids(spec: &ScenarioFile, path: &Path) -> Result<(), ScenarioError> {
    let mut ids: HashSet<String> = HashSet::new();
    let mut declare = |id: &Id, what: &str| -> Result<(), ScenarioError> {
        if !is_pddl_name(&id.value) {
            return Err(invalid(
                path,
                id,
                format!(
                    "{what} id `{}` is not a valid name (letters, digits, `-` and `_`, starting with a letter)",
                    id.value
                ),
            ));
        }
        if !ids.insert(id.value.clone()) {
            return Err(invalid(
                path,
                id,
                format!("duplicate id `{}` ({what})", id.value),
            ));
        }
        Ok(())
    };
    for g in &spec.groups {
        declare(&g.id, "group")?;
    }
    for s in &spec.shelves {
        declare(&s.id, "shelf")?;
        for r in &s.rows {
            declare(&r.id, "row")?;
        }
    }
    for i in &spec.items {
        declare(&i.id, "item")?;
    }
    Ok(())
}

/// Every item's group exists.
fn check_item_groups(spec: &ScenarioFile, path: &Path, known: &Known) -> Result<(), ScenarioError> {
    for i in &spec.items {
        if !known.groups.contains(i.group.value.as_str()) {
            return Err(invalid(
                path,
                &i.group,
                format!("item `{}`: unknown group `{}`", i.id.value, i.group.value),
            ));
        }
    }
    Ok(())
}

/// Every row's group exists, and every item stands in exactly one place: one slot or the
/// buffer's stock.
fn check_placement(spec: &ScenarioFile, path: &Path, known: &Known) -> Result<(), ScenarioError> {
    let mut placed: HashSet<&str> = HashSet::new();
    for r in spec.shelves.iter().flat_map(|s| &s.rows) {
        if let Some(g) = &r.group
            && !known.groups.contains(g.value.as_str())
        {
            return Err(invalid(
                path,
                g,
                format!("row `{}`: unknown group `{}`", r.id.value, g.value),
            ));
        }
        for slot in r.slots.iter().flatten() {
            if !known.items.contains(slot.value.as_str()) {
                return Err(invalid(
                    path,
                    slot,
                    format!("row `{}`: unknown item `{}`", r.id.value, slot.value),
                ));
            }
            if !placed.insert(slot.value.as_str()) {
                return Err(invalid(
                    path,
                    slot,
                    format!("item `{}` is in two slots", slot.value),
                ));
            }
        }
    }
    for id in &spec.buffer.stock {
        if !known.items.contains(id.value.as_str()) {
            return Err(invalid(
                path,
                id,
                format!("buffer.stock: unknown item `{}`", id.value),
            ));
        }
        if !placed.insert(id.value.as_str()) {
            return Err(invalid(
                path,
                id,
                format!(
                    "item `{}` is both in a slot and in the buffer's stock",
                    id.value
                ),
            ));
        }
    }
    match spec
        .items
        .iter()
        .find(|i| !placed.contains(i.id.value.as_str()))
    {
        Some(i) => Err(invalid(
            path,
            &i.id,
            format!(
                "item `{}` is in no slot and not in the buffer's stock",
                i.id.value
            ),
        )),
        None => Ok(()),
    }
}

/// Every fault names a known item, a cell on the map, an action number from 1.
fn check_faults(spec: &ScenarioFile, path: &Path, known: &Known) -> Result<(), ScenarioError> {
    let width = spec
        .map
        .grid
        .iter()
        .map(|r| r.chars().count())
        .max()
        .unwrap_or(0);
    let height = spec.map.grid.len();
    #[allow(clippy::collapsible_match)]
    for f in &spec.faults {
        match f {
            FaultSpec::GraspSlip { item, .. } | FaultSpec::MissingItem { item, .. } => {
                if !known.items.contains(item.value.as_str()) {
                    return Err(invalid(
                        path,
                        item,
                        format!("faults: unknown item `{}`", item.value),
                    ));
                }
            }
            FaultSpec::BlockedCell { cell, .. } => {
                if cell.value[0] >= width || cell.value[1] >= height {
                    return Err(invalid(
                        path,
                        cell,
                        format!(
                            "faults: blocked cell {:?} is outside the {width}x{height} map",
                            cell.value
                        ),
                    ));
                }
            }
            FaultSpec::ProtectiveStop { action, .. } if action.value == 0 => {
                return Err(invalid(
                    path,
                    action,
                    "faults: protective-stop action numbers start at 1".into(),
                ));
            }
            _ => {}
        }
    }
    Ok(())
}

/// Every `expect:` entry names a known item and a row, a product group or the buffer.
fn check_expect(spec: &ScenarioFile, path: &Path, known: &Known) -> Result<(), ScenarioError> {
    for e in &spec.expect {
        if !known.items.contains(e.item.value.as_str()) {
            return Err(invalid(
                path,
                &e.item,
                format!("expect: unknown item `{}`", e.item.value),
            ));
        }
        let at = e.at.value.as_str();
        if !known.rows.contains(at) && !known.groups.contains(at) && at != spec.buffer.id {
            return Err(invalid(
                path,
                &e.at,
                format!(
                    "expect: `{}` is neither a row, a product group nor the buffer `{}`",
                    e.at.value, spec.buffer.id
                ),
            ));
        }
    }
    Ok(())
}

/// The YAML key that sets the value at `line`:`column` (1-based): the last `key:` before the
/// column on that line (flow mappings hold several), else the nearest key above (for a list
/// item or a flow sequence).
pub fn key_at(text: &str, line: u64, column: u64) -> Option<String> {
    fn keys(l: &str) -> Vec<String> {
        let mut out = Vec::new();
        let b = l.as_bytes();
        for (i, &c) in b.iter().enumerate() {
            if c != b':' {
                continue;
            }
            let mut j = i;
            while j > 0
                && (b[j - 1].is_ascii_alphanumeric() || b[j - 1] == b'_' || b[j - 1] == b'-')
            {
                j -= 1;
            }
            if j < i && (j == 0 || matches!(b[j - 1], b' ' | b'{' | b',' | b'"')) {
                out.push(l[j..i].to_string());
            }
        }
        out
    }
    let lines: Vec<&str> = text.lines().collect();
    let last = (line as usize).min(lines.len());
    if last == 0 {
        return None;
    }
    let here = lines[last - 1];
    let upto: String = here
        .chars()
        .take((column as usize).saturating_sub(1))
        .collect();
    let code = |l: &str| l.split(" #").next().unwrap_or("").to_string();
    if let Some(k) = keys(&code(&upto)).pop() {
        return Some(k);
    }
    for l in lines[..last].iter().rev() {
        if l.trim_start().starts_with('#') {
            continue;
        }
        if let Some(k) = keys(&code(l)).into_iter().next() {
            return Some(k);
        }
    }
    None
}

/// A valid PDDL name: a letter, then letters, digits, `-` or `_`.
pub fn is_pddl_name(s: &str) -> bool {
    let mut c = s.chars();
    c.next().is_some_and(|f| f.is_ascii_alphabetic())
        && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '-' || ch == '_')
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = include_str!("../../scenarios/misplaced_item.yaml");

    fn load(text: &str) -> Result<Scenario, ScenarioError> {
        Scenario::from_str(text, Path::new("test.yaml"))
    }

    #[test]
    fn example_scenario_loads() {
        let s = load(GOOD).unwrap();
        assert_eq!(s.world.rows.len(), 2);
        assert!(s.world.items.len() >= 10);
    }

    #[test]
    fn unknown_key_is_an_error_with_its_line() {
        let bad = GOOD.replacen("seed:", "colour: red\nseed:", 1);
        let line = bad.lines().position(|l| l.starts_with("colour:")).unwrap() as u64 + 1;
        let e = load(&bad).unwrap_err();
        assert_eq!(e.line(), Some(line), "{e}");
        assert!(e.to_string().contains("unknown field `colour`"), "{e}");
    }

    #[test]
    fn wrong_type_is_an_error_with_its_line() {
        let bad = GOOD.replacen("resolution: 0.5", "resolution: wide", 1);
        let line = bad
            .lines()
            .position(|l| l.contains("resolution: wide"))
            .unwrap() as u64
            + 1;
        let e = load(&bad).unwrap_err();
        assert_eq!(e.line(), Some(line), "{e}");
    }

    #[test]
    fn dangling_item_reference_names_line_and_item() {
        let bad = GOOD.replacen("[j1,", "[nosuch,", 1);
        let line = bad.lines().position(|l| l.contains("nosuch")).unwrap() as u64 + 1;
        let e = load(&bad).unwrap_err();
        assert_eq!(e.line(), Some(line), "{e}");
        assert!(e.to_string().contains("unknown item `nosuch`"), "{e}");
    }

    #[test]
    fn names_are_checked() {
        assert!(is_pddl_name("row-a_1"));
        assert!(!is_pddl_name("1row"));
        assert!(!is_pddl_name("row a"));
        assert!(!is_pddl_name(""));
    }
}
