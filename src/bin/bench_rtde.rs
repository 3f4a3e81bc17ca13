//! Benchmark: `mock-ur` and the native RTDE client at 500 Hz on loopback.
//!
//! Starts the mock in-process on free ports, subscribes through the native client's
//! connection layer to the variables a control loop reads (timestamp, actual_q, actual_qd,
//! actual_TCP_pose, robot/safety mode, runtime_state, three output registers), and records the
//! arrival time of every data package for `--seconds`. Prints the achieved rate and the
//! period jitter (|arrival interval - 1/rate|) p50 / p99 / max as a Markdown table.
//!
//! `cargo run --release --bin bench_rtde -- [--seconds 10] [--rate 500]`

use shelfbot::drivers::mock_ur::{MockUr, MockUrConfig};
use shelfbot::drivers::rtde::client::RtdeConnection;
use shelfbot::drivers::rtde::package::Reply;
use std::time::{Duration, Instant};

fn arg(name: &str, default: f64) -> f64 {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn pct(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn main() -> anyhow::Result<()> {
    let seconds = arg("--seconds", 10.0);
    let rate = arg("--rate", 500.0);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let (intervals, stamps, n, elapsed) = rt.block_on(async {
        let cfg = MockUrConfig {
            rate,
            ..MockUrConfig::ephemeral()
        };
        let m = MockUr::spawn(&cfg).await?;
        let mut c =
            RtdeConnection::connect(&m.addrs.rtde.to_string(), Duration::from_secs(2)).await?;
        c.setup_outputs(
            rate,
            &[
                "timestamp",
                "actual_q",
                "actual_qd",
                "actual_TCP_pose",
                "robot_mode",
                "safety_mode",
                "runtime_state",
                "output_int_register_0",
                "output_int_register_1",
                "output_int_register_2",
            ],
        )
        .await?;
        c.start().await?;
        let (mut reader, _writer) = c.split();
        // Warm up for half a second.
        let warm = Instant::now();
        while warm.elapsed() < Duration::from_millis(500) {
            reader.read_package().await?;
        }
        let mut arrivals = Vec::with_capacity((seconds * rate * 1.1) as usize);
        let mut stamps = Vec::with_capacity(arrivals.capacity());
        let start = Instant::now();
        while start.elapsed().as_secs_f64() < seconds {
            if let Some(Reply::Data(d)) = reader.read_reply().await? {
                arrivals.push(Instant::now());
                if let Some(b) = d.payload.get(..8) {
                    let mut a = [0u8; 8];
                    a.copy_from_slice(b);
                    stamps.push(f64::from_be_bytes(a));
                }
            }
        }
        let elapsed = start.elapsed().as_secs_f64();
        m.shutdown().await;
        let intervals: Vec<f64> = arrivals
            .windows(2)
            .map(|w| (w[1] - w[0]).as_secs_f64())
            .collect();
        Ok::<_, anyhow::Error>((intervals, stamps, arrivals.len(), elapsed))
    })?;
    let period = 1.0 / rate;
    let mut jitter: Vec<f64> = intervals.iter().map(|i| (i - period).abs() * 1e3).collect();
    jitter.sort_by(f64::total_cmp);
    let missed: usize = stamps
        .windows(2)
        .map(|w| (((w[1] - w[0]) / period).round() as usize).saturating_sub(1))
        .sum();
    println!("| metric | value |");
    println!("|---|---|");
    println!("| target rate | {rate:.0} Hz |");
    println!(
        "| achieved rate | {:.1} Hz ({n} packages in {elapsed:.2} s) |",
        n as f64 / elapsed
    );
    println!("| controller cycles missed by the client | {missed} |");
    println!("| period jitter p50 | {:.3} ms |", pct(&jitter, 0.5));
    println!("| period jitter p99 | {:.3} ms |", pct(&jitter, 0.99));
    println!(
        "| period jitter max | {:.3} ms |",
        jitter.last().copied().unwrap_or(f64::NAN)
    );
    Ok(())
}
