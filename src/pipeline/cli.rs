//! `shelfbot run` and `shelfbot kb`.

use clap::Args;
use std::path::PathBuf;

/// `shelfbot run SCENARIO [--out DIR] [--driver mock|rtde://HOST]`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scenario YAML.
    pub scenario: PathBuf,
    /// Where to write `report.json` (default `out/<scenario name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The robot backend: `mock` (in-process) or `rtde://HOST`.
    #[arg(long, default_value = "mock")]
    pub driver: String,
}

/// `shelfbot kb SCENARIO --emit-problem`.
#[derive(Debug, Args)]
pub struct KbArgs {
    /// The scenario YAML.
    pub scenario: PathBuf,
    /// Print the PDDL problem the KB produces.
    #[arg(long)]
    pub emit_problem: bool,
}

/// Runs `run`; returns the process exit code.
pub fn run(_args: &RunArgs) -> anyhow::Result<u8> {
    anyhow::bail!("shelfbot run: not built yet")
}

/// Runs `kb`; returns the process exit code.
pub fn kb(_args: &KbArgs) -> anyhow::Result<u8> {
    anyhow::bail!("shelfbot kb: not built yet")
}
