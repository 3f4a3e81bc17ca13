//! Helpers the integration tests share (`mod common;` in a test file): the binary under test,
//! the shared data folders, PDDL loading.
//!
//! Every test binary uses only some of them.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The `shelfbot` binary of this build, as an `assert_cmd` command.
pub fn shelfbot() -> assert_cmd::Command {
    assert_cmd::Command::cargo_bin("shelfbot").unwrap()
}

/// A folder of `../shared/data/` (or the folder the environment variable `var` names), if it
/// is there; tests that need it skip (with a line on stderr) when it is not.
pub fn shared_data(var: &str, sub: &str) -> Option<PathBuf> {
    let dir = std::env::var_os(var).map(PathBuf::from).unwrap_or_else(|| {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../shared/data")
            .join(sub)
    });
    if !dir.is_dir() {
        eprintln!("skipped: {} is not there (set {var})", dir.display());
    }
    dir.is_dir().then_some(dir)
}

/// The IPC benchmark domains (`../shared/data/pddl`, or `$SHELFBOT_PDDL_DATA`).
pub fn pddl_data() -> Option<PathBuf> {
    shared_data("SHELFBOT_PDDL_DATA", "pddl")
}

/// A domain and a problem file, parsed (panics with the parser's located error).
pub fn load_pddl(
    domain: impl AsRef<Path>,
    problem: impl AsRef<Path>,
) -> (
    shelfbot::planner::ast::Domain,
    shelfbot::planner::ast::Problem,
) {
    let (d, p) = (domain.as_ref(), problem.as_ref());
    let ds = std::fs::read_to_string(d).unwrap_or_else(|e| panic!("{}: {e}", d.display()));
    let ps = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    (
        shelfbot::planner::parse_domain(&ds, &d.display().to_string()).unwrap(),
        shelfbot::planner::parse_problem(&ps, &p.display().to_string()).unwrap(),
    )
}

/// The `shelfbot` binary of this build as a plain [`std::process::Command`], for tests that
/// spawn it and talk to it while it runs (signals, a mock controller beside a run).
pub fn shelfbot_process() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_shelfbot"))
}
