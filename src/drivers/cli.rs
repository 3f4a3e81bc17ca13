//! `shelfbot mock-ur`.

use clap::Args;

/// `shelfbot mock-ur [--host 127.0.0.1] [--rate 500]`.
#[derive(Debug, Args)]
pub struct MockUrArgs {
    /// Address to bind (loopback by default).
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// Publishing rate in Hz.
    #[arg(long, default_value_t = 500.0)]
    pub rate: f64,
}

/// Runs the mock UR5e until ctrl-c; returns the process exit code.
pub fn mock_ur(_args: &MockUrArgs) -> anyhow::Result<u8> {
    anyhow::bail!("shelfbot mock-ur: not built yet")
}
