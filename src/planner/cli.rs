//! `shelfbot check`, `shelfbot plan`, `shelfbot validate`.

use clap::Args;
use std::path::PathBuf;

/// `shelfbot check DOMAIN [PROBLEM]`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The domain file.
    pub domain: PathBuf,
    /// An optional problem file.
    pub problem: Option<PathBuf>,
}

/// `shelfbot plan DOMAIN PROBLEM`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// The domain file.
    pub domain: PathBuf,
    /// The problem file.
    pub problem: PathBuf,
}

/// `shelfbot validate DOMAIN PROBLEM PLAN`.
#[derive(Debug, Args)]
pub struct ValidateArgs {
    /// The domain file.
    pub domain: PathBuf,
    /// The problem file.
    pub problem: PathBuf,
    /// The plan file (IPC format).
    pub plan: PathBuf,
}

/// Runs `check`; returns the process exit code.
pub fn check(_args: &CheckArgs) -> anyhow::Result<u8> {
    anyhow::bail!("shelfbot check: not built yet")
}

/// Runs `plan`; returns the process exit code.
pub fn plan(_args: &PlanArgs) -> anyhow::Result<u8> {
    anyhow::bail!("shelfbot plan: not built yet")
}

/// Runs `validate`; returns the process exit code.
pub fn validate(_args: &ValidateArgs) -> anyhow::Result<u8> {
    anyhow::bail!("shelfbot validate: not built yet")
}
