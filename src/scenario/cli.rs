//! `shelfbot scenario validate FILE...`, `shelfbot scenario schema` and `shelfbot scenario generate`.

use super::{schema::ScenarioFile, Scenario};
use clap::Subcommand;
use std::path::PathBuf;

/// Scenario files: check them, or print their JSON Schema.
#[derive(Debug, Subcommand)]
pub enum ScenarioCommand {
    /// Check scenario files (syntax, keys, types, references, geometry); exit 1 on any error,
    /// each reported as `file:line:col: message` with the key at fault.
    Validate {
        /// Scenario YAML files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Print the JSON Schema of scenario files (generated from the Rust types).
    Schema,
    /// Print a solvable generated store (scenario YAML with `expect:`): shelves of rows of
    /// slots, with anomalies of the four kinds mixed (misplaced, out-of-stock with backroom
    /// stock, fallen, shuffled).
    Generate(super::generate::Store),
}

/// The JSON Schema of a scenario file, pretty-printed.
///
/// ```
/// let s = shelfbot::scenario::cli::schema_json();
/// let v: serde_json::Value = serde_json::from_str(&s).unwrap();
/// assert!(v["properties"]["shelves"].is_object());
/// ```
pub fn schema_json() -> String {
    let schema = schemars::schema_for!(ScenarioFile);
    serde_json::to_string_pretty(&schema).unwrap_or_default() + "\n"
}

/// Runs a `scenario` subcommand; returns the exit code.
pub fn run(cmd: &ScenarioCommand) -> anyhow::Result<u8> {
    match cmd {
        ScenarioCommand::Schema => {
            print!("{}", schema_json());
            Ok(0)
        }
        ScenarioCommand::Generate(store) => {
            print!("{}", store.generate()?);
            Ok(0)
        }
        ScenarioCommand::Validate { files } => {
            let mut bad = 0;
            for f in files {
                match Scenario::load(f) {
                    Ok(s) => println!(
                        "{}: ok ({} rows, {} items, {} faults, {} expectations)",
                        f.display(),
                        s.world.rows.len(),
                        s.world.items.len(),
                        s.spec.faults.len(),
                        s.spec.expect.len()
                    ),
                    Err(e) => {
                        bad += 1;
                        println!("{e}");
                    }
                }
            }
            Ok(u8::from(bad > 0))
        }
    }
}
