//! # package: anomaly types as packages of files
//!
//! An anomaly-type package is a folder: `domain.pddl` (the PDDL domain), `trees/*.xml` (one
//! BehaviorTree.CPP v4 tree per PDDL action, its ports bound to the action's parameters by
//! name, plus any shared subtrees) and `anomalies.yaml`, which maps each anomaly type to a
//! detection rule of perception's library (with its parameters) and a goal template in PDDL
//! syntax over the domain (see [`VARIABLES`] for what a template may name), plus the facts to
//! retract. [`Package::load`] reads and checks one against its domain; every problem is a
//! [`Problem`] with its file, line and column ([`Package::check`] lists them all, what
//! `shelfbot check-package` prints). The built-in package, `domains/store/`, is compiled into
//! the binary ([`Package::builtin`]), so `shelfbot run` works from any folder.
//!
//! The Rust keeps the rules ([`crate::perception::scan`]), the nodes
//! ([`crate::skills::store::STORE_NODES`]) and the engine; the list of types is data.
//!
//! ```
//! let p = shelfbot::package::Package::builtin().unwrap();
//! assert!(p.anomaly_type("misaligned").is_some());
//! assert!(p.trees.iter().any(|(f, _)| f.ends_with("trees/realign.xml")));
//! ```
//!
//! May depend on: planner (the PDDL parser, its checks and AST), perception (the detection
//! rules), skills (the node registry and the tree loader); external crates serde,
//! serde-saphyr, roxmltree, thiserror.

mod check;
pub mod cli;
mod templates;

pub use check::STORE_FACTS;
pub use templates::{AnomalyType, Binding, VARIABLES};

use crate::perception::scan::Detection;
use crate::planner::ast::Domain;
use std::path::{Path, PathBuf};

/// One problem found in a package: file, 1-based line and column, message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{file}:{line}:{column}: {message}")]
pub struct Problem {
    /// The file (as given: the package folder joined with the file's name).
    pub file: String,
    /// 1-based line (1 when unknown).
    pub line: usize,
    /// 1-based column (1 when unknown).
    pub column: usize,
    /// What is wrong.
    pub message: String,
}

impl Problem {
    /// A problem at `file:line:column`.
    pub fn new(file: &str, line: usize, column: usize, message: impl Into<String>) -> Self {
        Problem {
            file: file.to_string(),
            line: line.max(1),
            column: column.max(1),
            message: message.into(),
        }
    }
}

/// Why a package could not be loaded: every problem found, in file order.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}", .0.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n"))]
pub struct PackageError(pub Vec<Problem>);

/// The files of a package: the folder's name for messages and `(name in the folder, text)`
/// for `domain.pddl`, `anomalies.yaml` and each `trees/*.xml` (sorted).
#[derive(Debug, Clone, Default)]
pub struct Sources {
    /// The folder, as messages name it.
    pub dir: String,
    /// `(relative path, text)` of every file.
    pub files: Vec<(String, String)>,
}

/// The built-in package `domains/store/`, as compiled in.
const BUILTIN: &[(&str, &str)] = &[
    (
        "domain.pddl",
        include_str!("../../domains/store/domain.pddl"),
    ),
    (
        "anomalies.yaml",
        include_str!("../../domains/store/anomalies.yaml"),
    ),
    (
        "trees/move.xml",
        include_str!("../../domains/store/trees/move.xml"),
    ),
    (
        "trees/pick-up.xml",
        include_str!("../../domains/store/trees/pick-up.xml"),
    ),
    (
        "trees/place-and-confirm.xml",
        include_str!("../../domains/store/trees/place-and-confirm.xml"),
    ),
    (
        "trees/put-down.xml",
        include_str!("../../domains/store/trees/put-down.xml"),
    ),
    (
        "trees/realign.xml",
        include_str!("../../domains/store/trees/realign.xml"),
    ),
];

impl Sources {
    /// The built-in package's files (`domains/store/`, compiled in).
    pub fn builtin() -> Self {
        Sources {
            dir: "domains/store".into(),
            files: BUILTIN
                .iter()
                .map(|(n, t)| (n.to_string(), t.to_string()))
                .collect(),
        }
    }

    /// Reads a package folder: `domain.pddl`, `anomalies.yaml` and `trees/*.xml`. A missing
    /// or unreadable file is a problem (the others are still read).
    pub fn read(dir: &Path) -> Result<Self, PackageError> {
        let label = dir.display().to_string();
        let mut out = Sources {
            dir: label.clone(),
            files: Vec::new(),
        };
        let mut problems = Vec::new();
        if !dir.is_dir() {
            let m = "not a package folder (domain.pddl, trees/, anomalies.yaml)";
            return Err(PackageError(vec![Problem::new(&label, 1, 1, m)]));
        }
        let mut names = vec!["domain.pddl".to_string(), "anomalies.yaml".to_string()];
        match std::fs::read_dir(dir.join("trees")) {
            Ok(entries) => {
                let mut trees: Vec<String> = entries
                    .filter_map(|e| e.ok())
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| n.ends_with(".xml"))
                    .map(|n| format!("trees/{n}"))
                    .collect();
                trees.sort();
                names.extend(trees);
            }
            Err(e) => problems.push(Problem::new(&out.file("trees"), 1, 1, e.to_string())),
        }
        for n in names {
            match std::fs::read(dir.join(&n)) {
                Ok(b) => out
                    .files
                    .push((n, String::from_utf8_lossy(&b).into_owned())),
                Err(e) => problems.push(Problem::new(&out.file(&n), 1, 1, e.to_string())),
            }
        }
        if problems.is_empty() {
            Ok(out)
        } else {
            Err(PackageError(problems))
        }
    }

    /// The text of file `name` (`domain.pddl`, `trees/move.xml`), if there.
    pub fn text(&self, name: &str) -> Option<&str> {
        self.files
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, t)| t.as_str())
    }

    /// How messages name file `name` of the package.
    pub fn file(&self, name: &str) -> String {
        Path::new(&self.dir).join(name).display().to_string()
    }
}

/// A loaded, checked package.
#[derive(Debug, Clone)]
pub struct Package {
    /// The folder it was read from (`domains/store` for the built-in one).
    pub dir: String,
    /// The PDDL domain.
    pub domain: Domain,
    /// `(file, XML)` of every tree file.
    pub trees: Vec<(String, String)>,
    /// The anomaly types, in file order.
    pub types: Vec<AnomalyType>,
}

impl Package {
    /// The built-in package (`domains/store/`, compiled into the binary).
    pub fn builtin() -> Result<Self, PackageError> {
        Self::from_sources(&Sources::builtin())
    }

    /// Reads and checks the package in folder `dir`.
    ///
    /// ```
    /// let p = shelfbot::package::Package::load("domains/store".as_ref()).unwrap();
    /// assert_eq!(p.anomaly_type("gap").unwrap().rule.rule(),
    ///     shelfbot::perception::scan::DetectionRule::Gaps);
    /// let e = shelfbot::package::Package::load("no/such/dir".as_ref()).unwrap_err();
    /// assert!(e.to_string().starts_with("no/such/dir:1:1: "));
    /// ```
    pub fn load(dir: &Path) -> Result<Self, PackageError> {
        Self::from_sources(&Sources::read(dir)?)
    }

    /// The package a scenario names (`domain:`, a folder relative to the scenario file), or
    /// the built-in one.
    pub fn for_scenario(scenario_path: &Path, domain: Option<&str>) -> Result<Self, PackageError> {
        match domain {
            Some(d) => Self::load(&package_dir(scenario_path, d)),
            None => Self::builtin(),
        }
    }

    /// Checks `sources` and builds the package: every problem, or the package.
    pub fn from_sources(sources: &Sources) -> Result<Self, PackageError> {
        let (package, problems) = check::check(sources);
        match package {
            Some(p) if problems.is_empty() => Ok(p),
            _ => Err(PackageError(problems)),
        }
    }

    /// Every problem of the package in `dir` (empty: it is valid).
    pub fn check(dir: &Path) -> Vec<Problem> {
        match Sources::read(dir) {
            Ok(s) => check::check(&s).1,
            Err(e) => e.0,
        }
    }

    /// The anomaly type called `name`.
    pub fn anomaly_type(&self, name: &str) -> Option<&AnomalyType> {
        self.types.iter().find(|t| t.name == name)
    }

    /// What perception must look for: each type's rule under the type's name.
    pub fn detections(&self) -> Vec<Detection> {
        self.types
            .iter()
            .map(|t| Detection::new(&t.name, t.rule))
            .collect()
    }
}

/// The folder a scenario's `domain:` names, relative to the scenario file.
pub fn package_dir(scenario_path: &Path, domain: &str) -> PathBuf {
    scenario_path
        .parent()
        .unwrap_or_else(|| Path::new("."))
        .join(domain)
}

#[cfg(test)]
mod tests;
