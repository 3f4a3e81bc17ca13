//! The `shelfbot` command line: one binary, one subcommand per stage.

use clap::{Parser, Subcommand};
use shelfbot::{drivers, fleet, package, perception, pipeline, planner, scenario, skills};
use std::process::ExitCode;

/// shelfbot: keep a retail store in order with a mobile manipulator.
#[derive(Debug, Parser)]
#[command(name = "shelfbot", version, about)]
struct Cli {
    /// Log filter (tracing `EnvFilter` syntax), e.g. `info` or `shelfbot=debug`.
    #[arg(long, global = true, env = "SHELFBOT_LOG", default_value = "warn")]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a scenario end to end: perception, KB, planning, execution; writes report.json.
    Run(pipeline::cli::RunArgs),
    /// Scenario files: validate them, print their JSON Schema.
    #[command(subcommand)]
    Scenario(scenario::cli::ScenarioCommand),
    /// Build the knowledge base of a scenario (and print its PDDL problem).
    Kb(pipeline::cli::KbArgs),
    /// Check a PDDL domain (and problem): errors and warnings with file:line:col.
    Check(planner::cli::CheckArgs),
    /// Check an anomaly-type package (domain.pddl, trees/, anomalies.yaml): every problem
    /// with file:line:col; exit 0 when valid, 1 otherwise.
    CheckPackage(package::cli::CheckPackageArgs),
    /// Plan for a PDDL domain and problem.
    Plan(planner::cli::PlanArgs),
    /// Validate a plan against a domain and problem.
    Validate(planner::cli::ValidateArgs),
    /// Co-AD perception: train, evaluate, detect.
    #[command(subcommand)]
    Perception(perception::cli::PerceptionCommand),
    /// UR5e inverse kinematics: JSON lines `{"pose":[x,y,z,rx,ry,rz]}` on stdin.
    Ik,
    /// UR5e forward kinematics: JSON lines `{"q":[...]}` on stdin.
    Fk,
    /// Jerk-limited trajectory durations: JSON lines on stdin.
    Traj,
    /// A kinematic UR5e behind the real RTDE, dashboard and script interfaces.
    MockUr(drivers::cli::MockUrArgs),
    /// Coordinate several robots over Zenoh (cargo feature `fleet`): perception, the goal
    /// split, reservations, fault handling; writes DIR/report.json.
    Fleet(fleet::cli::FleetArgs),
    /// One robot of a fleet over Zenoh (cargo feature `fleet`), with its own driver.
    Agent(fleet::cli::AgentArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // zenoh warns on every failed connection attempt (an agent started before its coordinator
    // retries every half second): errors only from it unless the filter names it
    let log = if cli.log.contains("zenoh") {
        cli.log.clone()
    } else {
        format!("{},zenoh=error", cli.log)
    };
    let filter = tracing_subscriber::EnvFilter::try_new(&log)
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    let result = match &cli.command {
        Command::Run(a) => pipeline::cli::run(a),
        Command::Kb(a) => pipeline::cli::kb(a),
        Command::Scenario(c) => scenario::cli::run(c),
        Command::Check(a) => planner::cli::check(a),
        Command::CheckPackage(a) => package::cli::check_package(a),
        Command::Plan(a) => planner::cli::plan(a),
        Command::Validate(a) => planner::cli::validate(a),
        Command::Perception(c) => perception::cli::run(c),
        Command::Ik => skills::motion::cli::ik(),
        Command::Fk => skills::motion::cli::fk(),
        Command::Traj => skills::motion::cli::traj(),
        Command::MockUr(a) => drivers::cli::mock_ur(a),
        Command::Fleet(a) => fleet::cli::fleet(a),
        Command::Agent(a) => fleet::cli::agent(a),
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!("error: {e:?}");
            ExitCode::from(1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_is_well_formed() {
        Cli::command().debug_assert();
    }
}
