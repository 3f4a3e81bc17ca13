//! `shelfbot mock-ur`.
//!
//! May depend on: [`crate::drivers::mock_ur`], [`crate::signals`] (shutdown on SIGINT/SIGTERM).

use super::mock_ur::{MockUr, MockUrConfig, ServerFault};
use clap::Args;
use std::time::Duration;

/// `shelfbot mock-ur [--host 127.0.0.1] [--rate 500]`: a kinematic UR5e behind RTDE (30004),
/// the dashboard server (29999) and the script ports (30001-30003).
#[derive(Debug, Args)]
pub struct MockUrArgs {
    /// Address to bind. Loopback by default; any other address needs --allow-remote.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// Let the mock bind a non-loopback address (anyone on that network can drive it).
    #[arg(long)]
    pub allow_remote: bool,
    /// Controller cycle and publishing rate in Hz.
    #[arg(long, default_value_t = 500.0)]
    pub rate: f64,
    /// RTDE port.
    #[arg(long, default_value_t = 30004)]
    pub rtde_port: u16,
    /// Dashboard port.
    #[arg(long, default_value_t = 29999)]
    pub dashboard_port: u16,
    /// First script port; the three script ports are this and the next two (30001-30003).
    #[arg(long, default_value_t = 30001)]
    pub script_port: u16,
    /// Start powered off (needs `power on` and `brake release` on the dashboard).
    #[arg(long)]
    pub powered_off: bool,
    /// Run the controller cycle thread on SCHED_FIFO at this priority (1-99; needs
    /// CAP_SYS_NICE, else a warning and the normal scheduler).
    #[arg(long, value_name = "PRIO")]
    pub rt_priority: Option<i32>,
    /// Fault: a protective stop this many seconds after start.
    #[arg(long, value_name = "SECS")]
    pub fault_protective_stop_after: Option<f64>,
    /// Fault: drop every connection this many seconds after start.
    #[arg(long, value_name = "SECS")]
    pub fault_drop_after: Option<f64>,
    /// Fault: stop sending data packages for 500 ms, this many seconds after start.
    #[arg(long, value_name = "SECS")]
    pub fault_data_gap_after: Option<f64>,
    /// Fault: publish only every Nth cycle (slow data) from the start.
    #[arg(long, value_name = "N")]
    pub fault_slow_data: Option<u64>,
}

impl MockUrArgs {
    /// The server configuration.
    pub fn config(&self) -> anyhow::Result<MockUrConfig> {
        let loopback = self.host == "localhost"
            || self
                .host
                .parse::<std::net::IpAddr>()
                .is_ok_and(|ip| ip.is_loopback());
        if !loopback && !self.allow_remote {
            anyhow::bail!(
                "mock-ur: refusing to bind {} without --allow-remote (loopback only by default)",
                self.host
            );
        }
        let s = self.script_port;
        Ok(MockUrConfig {
            host: self.host.clone(),
            rtde_port: self.rtde_port,
            dashboard_port: self.dashboard_port,
            script_ports: if s == 0 {
                vec![0, 0, 0]
            } else {
                vec![s, s.saturating_add(1), s.saturating_add(2)]
            },
            rate: self.rate,
            powered_off: self.powered_off,
            rt_priority: self.rt_priority,
            ..MockUrConfig::default()
        })
    }
}

/// Runs the mock UR5e until SIGINT (ctrl-c) or SIGTERM; returns the process exit code (130 or
/// 143: stopped by that signal).
pub fn mock_ur(args: &MockUrArgs) -> anyhow::Result<u8> {
    let config = args.config()?;
    let prio = config.rt_priority;
    // With --rt-priority the connection tasks' workers run on SCHED_FIFO too, so a data
    // package leaves within microseconds of its cycle.
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .on_thread_start(move || {
            if let Some(p) = prio
                && let Err(e) = super::rt::set_realtime_priority(p)
            {
                tracing::warn!(cause = %e, "mock-ur: no real-time priority for a worker");
            }
        })
        .build()?;
    let code = rt.block_on(async {
        let m = MockUr::bind(&config).await?;
        let a = m.addrs().clone();
        let shared = m.shared();
        eprintln!(
            "mock-ur: RTDE {} dashboard {} script {} at {} Hz (ctrl-c to stop)",
            a.rtde,
            a.dashboard,
            a.script
                .iter()
                .map(|s| s.port().to_string())
                .collect::<Vec<_>>()
                .join(","),
            config.rate
        );
        if let Some(n) = args.fault_slow_data {
            shared.inject(ServerFault::SlowData(n));
        }
        let timed = |after: Option<f64>, f: ServerFault| {
            let shared = shared.clone();
            after.filter(|s| s.is_finite() && *s >= 0.0).map(|s| {
                tokio::spawn(async move {
                    tokio::time::sleep(Duration::from_secs_f64(s)).await;
                    shared.inject(f);
                })
            })
        };
        let _t1 = timed(
            args.fault_protective_stop_after,
            ServerFault::ProtectiveStop,
        );
        let _t2 = timed(args.fault_drop_after, ServerFault::DropConnections);
        let _t3 = timed(
            args.fault_data_gap_after,
            ServerFault::DataGap(Duration::from_millis(500)),
        );
        let (tx, rx) = tokio::sync::oneshot::channel();
        m.run(async move {
            let s = crate::signals::first().await;
            let _ = tx.send(s);
        })
        .await?;
        let code = match rx.await {
            Ok(Ok(s)) => {
                eprintln!("mock-ur: {}: stopped", s.name());
                s.exit_code()
            }
            Ok(Err(e)) => anyhow::bail!("mock-ur: no signal handlers: {e}"),
            Err(_) => 0,
        };
        Ok::<u8, anyhow::Error>(code)
    })?;
    Ok(code)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct T {
        #[command(flatten)]
        a: MockUrArgs,
    }

    #[test]
    fn loopback_by_default_and_remote_needs_a_flag() {
        let t = T::try_parse_from(["x"]).unwrap();
        assert_eq!(t.a.config().unwrap().host, "127.0.0.1");
        assert_eq!(
            t.a.config().unwrap().script_ports,
            vec![30001, 30002, 30003]
        );
        let t = T::try_parse_from(["x", "--host", "0.0.0.0"]).unwrap();
        assert!(t.a.config().is_err());
        let t = T::try_parse_from(["x", "--host", "0.0.0.0", "--allow-remote"]).unwrap();
        assert!(t.a.config().is_ok());
    }
}
