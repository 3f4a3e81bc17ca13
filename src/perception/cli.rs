//! `shelfbot perception train | eval | detect`.

use clap::Subcommand;

/// Perception subcommands.
#[derive(Debug, Subcommand)]
pub enum PerceptionCommand {
    /// Train a concept encoder.
    Train,
    /// Print the paper's table on a split.
    Eval,
    /// Detect products and the anomaly in one shelf image.
    Detect,
}

/// Runs a perception subcommand; returns the process exit code.
pub fn run(_cmd: &PerceptionCommand) -> anyhow::Result<u8> {
    anyhow::bail!("shelfbot perception: not built yet")
}
