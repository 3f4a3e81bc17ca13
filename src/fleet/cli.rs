//! `shelfbot fleet` and `shelfbot agent`. Without the `fleet` cargo feature both exist and
//! say how to build them.

use clap::Args;
use std::path::PathBuf;

/// `shelfbot fleet SCENARIO --listen tcp/127.0.0.1:7447 --out DIR`.
#[derive(Debug, Args)]
pub struct FleetArgs {
    /// The scenario YAML (`robots:` lists the fleet).
    pub scenario: PathBuf,
    /// Zenoh endpoint the coordinator listens on (agents `--connect` to it).
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
    pub listen: String,
    /// Where `report.json` goes (default `out/fleet-<scenario name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Seconds without a heartbeat after which an agent counts as dead (wall time).
    #[arg(long, default_value_t = 3.0)]
    pub heartbeat_timeout: f64,
    /// Seconds to wait for every agent to connect.
    #[arg(long, default_value_t = 60.0)]
    pub start_timeout: f64,
    /// How the goals are split: `auction` (sequential, on the estimated finishing time) or
    /// `round-robin` (bundle k to robot k mod n; a shorter makespan in one measurement, but a
    /// stand deadlock in the CI test, docs/fleet.md).
    #[arg(long, default_value = "auction")]
    pub split: String,
    /// Store name in the key expressions (`shelfbot/<store>/...`).
    #[arg(long, default_value = "store")]
    pub store: String,
}

/// `shelfbot agent --id ROBOT --connect tcp/127.0.0.1:7447 --driver mock|rtde://HOST`.
#[derive(Debug, Args)]
pub struct AgentArgs {
    /// Robot id (one of the scenario's `robots:`).
    #[arg(long)]
    pub id: String,
    /// The coordinator's endpoint.
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
    pub connect: String,
    /// This robot's driver: `mock` or `rtde://HOST[:PORT]`.
    #[arg(long, default_value = "mock")]
    pub driver: String,
    /// Store name in the key expressions.
    #[arg(long, default_value = "store")]
    pub store: String,
    /// Where this robot's journals go (default `out/agent-<id>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Seconds of coordinator silence after which the robot stops acting (half of it).
    #[arg(long, default_value_t = 3.0)]
    pub heartbeat_timeout: f64,
    /// Seconds to wait for the first task.
    #[arg(long, default_value_t = 120.0)]
    pub wait: f64,
    /// Seconds of coordinator silence, once the run has started, after which the agent gives
    /// up and exits (3); until then it stands fenced, waiting for a restarted coordinator.
    #[arg(long, default_value_t = 60.0)]
    pub rejoin: f64,
    /// Test option: after N actions drop every message in and out (a network partition),
    /// without exiting.
    #[arg(long, value_name = "N")]
    pub drop_after_actions: Option<usize>,
}

fn seconds(what: &str, s: f64) -> anyhow::Result<std::time::Duration> {
    if !(s.is_finite() && s > 0.0 && s < 86_400.0) {
        anyhow::bail!("--{what} {s}: a number of seconds, more than 0");
    }
    Ok(std::time::Duration::from_secs_f64(s))
}

/// `shelfbot fleet`: exit 0 when every `expect:` entry holds, 2 when the run ended
/// unsuccessfully, 1 on bad input.
#[cfg(feature = "fleet")]
pub fn fleet(a: &FleetArgs) -> anyhow::Result<u8> {
    use super::coordinator::{run, CoordinatorOptions};
    use super::split::Method;
    let method = match a.split.as_str() {
        "auction" => Method::Auction,
        "round-robin" => Method::RoundRobin,
        other => anyhow::bail!("--split {other}: use `auction` or `round-robin`"),
    };
    let name = crate::scenario::Scenario::load(&a.scenario)?.spec.name;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("out/fleet-{name}")));
    let report = run(&CoordinatorOptions {
        scenario: a.scenario.clone(),
        listen: a.listen.clone(),
        out: out.clone(),
        heartbeat_timeout: seconds("heartbeat-timeout", a.heartbeat_timeout)?,
        start_timeout: seconds("start-timeout", a.start_timeout)?,
        method,
        store: a.store.clone(),
    })?;
    println!(
        "fleet {}: {} robots, makespan {:.1} s (robot time), {} failures, {} reassignments; {}",
        report.scenario,
        report.robots.len(),
        report.makespan_s,
        report.failures.len(),
        report.reassignments.len(),
        if report.success { "success" } else { "FAILED" }
    );
    if let Some(r) = &report.reason {
        println!("  {r}");
    }
    println!("  report: {}", out.join("report.json").display());
    Ok(if report.success { 0 } else { 2 })
}

/// `shelfbot agent`: exit 0 when the fleet succeeded, 2 when it did not, 3 when the robot was
/// fenced off (no coordinator), 1 on bad input or a refused id.
#[cfg(feature = "fleet")]
pub fn agent(a: &AgentArgs) -> anyhow::Result<u8> {
    use super::agent::{run, AgentEnd, AgentOptions};
    let driver: crate::pipeline::DriverSpec =
        a.driver.parse().map_err(|e: String| anyhow::anyhow!(e))?;
    let end = run(&AgentOptions {
        id: a.id.clone(),
        connect: a.connect.clone(),
        driver,
        store: a.store.clone(),
        out: a
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("out/agent-{}", a.id))),
        heartbeat_timeout: seconds("heartbeat-timeout", a.heartbeat_timeout)?,
        wait: seconds("wait", a.wait)?,
        rejoin: seconds("rejoin", a.rejoin)?,
        drop_after_actions: a.drop_after_actions,
    })?;
    match end {
        AgentEnd::Finished { success } => Ok(if success { 0 } else { 2 }),
        AgentEnd::Rejected(why) => anyhow::bail!("the coordinator refused this robot: {why}"),
        AgentEnd::Fenced(why) => {
            eprintln!("agent {}: stopped acting: {why}", a.id);
            Ok(3)
        }
    }
}

#[cfg(not(feature = "fleet"))]
const NO_FEATURE: &str = "this shelfbot was built without the `fleet` feature: \
     build it with `cargo build --release --features fleet`";

/// `shelfbot fleet` without the `fleet` feature: says how to get it.
#[cfg(not(feature = "fleet"))]
pub fn fleet(a: &FleetArgs) -> anyhow::Result<u8> {
    let _ = seconds("heartbeat-timeout", a.heartbeat_timeout)?;
    anyhow::bail!(NO_FEATURE)
}

/// `shelfbot agent` without the `fleet` feature: says how to get it.
#[cfg(not(feature = "fleet"))]
pub fn agent(a: &AgentArgs) -> anyhow::Result<u8> {
    let _ = seconds("heartbeat-timeout", a.heartbeat_timeout)?;
    anyhow::bail!(NO_FEATURE)
}
