//! `shelfbot check-package DIR`: every problem of an anomaly-type package, `file:line:col`,
//! exit 0 (valid) or 1, like `shelfbot check`.
//!
//! May depend on: the package module; external crates clap, anyhow.

use clap::Args;
use std::path::PathBuf;

/// `shelfbot check-package DIR`.
#[derive(Debug, Args)]
pub struct CheckPackageArgs {
    /// The package folder (domain.pddl, trees/, anomalies.yaml).
    pub dir: PathBuf,
}

/// Runs `check-package`: prints every problem (stderr) and a summary (stdout); returns the
/// exit code, 0 when the package is valid, 1 otherwise.
pub fn check_package(args: &CheckPackageArgs) -> anyhow::Result<u8> {
    let problems = super::Package::check(&args.dir);
    for p in &problems {
        eprintln!("{p}");
    }
    if problems.is_empty() {
        let p = super::Package::load(&args.dir)?;
        let types: Vec<&str> = p.types.iter().map(|t| t.name.as_str()).collect();
        println!(
            "{}: ok ({} actions with trees; anomaly types: {})",
            args.dir.display(),
            p.domain.actions.len(),
            types.join(", ")
        );
        Ok(0)
    } else {
        println!("{}: {} problem(s)", args.dir.display(), problems.len());
        Ok(1)
    }
}
