//! `shelfbot ik`, `shelfbot fk`, `shelfbot traj`: JSON lines in, JSON lines out.

/// Runs `ik` on stdin/stdout; returns the process exit code.
pub fn ik() -> anyhow::Result<u8> {
    anyhow::bail!("shelfbot ik: not built yet")
}

/// Runs `fk` on stdin/stdout; returns the process exit code.
pub fn fk() -> anyhow::Result<u8> {
    anyhow::bail!("shelfbot fk: not built yet")
}

/// Runs `traj` on stdin/stdout; returns the process exit code.
pub fn traj() -> anyhow::Result<u8> {
    anyhow::bail!("shelfbot traj: not built yet")
}
