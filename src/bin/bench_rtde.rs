//! Benchmark: `mock-ur` and the native RTDE client at 500 Hz on loopback.
//!
//! Starts the mock in-process on free ports, subscribes through the native client's
//! connection layer to the variables a control loop reads (timestamp, actual_q, actual_qd,
//! actual_TCP_pose, robot/safety mode, runtime_state, three output registers), and records the
//! arrival time of every data package for `--seconds`. Prints the achieved rate and the
//! period jitter (|arrival interval - 1/rate|) p50 / p99 / max as a Markdown table, with the
//! mock's own cycle lateness (how late its cycle thread started each cycle) and the machine's
//! load average at the start.
//!
//! `--rt-priority N` puts the mock's cycle thread and the client's receive thread (this
//! program's main thread) on `SCHED_FIFO` at N, as ur_rtde's `rt_priority` does; it needs
//! `CAP_SYS_NICE` and falls back to the normal scheduler with a warning.
//!
//! `cargo run --release --bin bench_rtde -- [--seconds 10] [--rate 500] [--rt-priority 80]`
//!
//! May depend on: the library's `drivers` (mock-ur, the RTDE protocol, the native variable lists).

use shelfbot::drivers::mock_ur::{CycleStats, MockUr, MockUrConfig, Shared};
use shelfbot::drivers::native::STATE_VARIABLES;
use shelfbot::drivers::rtde::client::RtdeConnection;
use shelfbot::drivers::rtde::package::data_fields;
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

/// What one run measured on the client side.
struct Measured {
    intervals: Vec<f64>,
    stamps: Vec<f64>,
    packages: usize,
    elapsed: f64,
    cycles: CycleStats,
}

/// Puts this thread on `SCHED_FIFO` at `rt_priority` where asked; says which scheduler it got.
fn client_scheduler(rt_priority: Option<i32>) -> String {
    match rt_priority {
        None => "normal scheduler".to_string(),
        Some(p) => match shelfbot::drivers::rt::set_realtime_priority(p) {
            Ok(()) => format!("SCHED_FIFO {p}"),
            Err(e) => {
                eprintln!("bench_rtde: no real-time priority for the client: {e}");
                "normal scheduler (SCHED_FIFO refused)".to_string()
            }
        },
    }
}

/// Subscribes to what a control loop reads, warms up for half a second, then records every
/// data package's arrival for `seconds`.
async fn measure(rtde_addr: &str, m: &Shared, rate: f64, seconds: f64) -> anyhow::Result<Measured> {
    let mut c = RtdeConnection::connect(rtde_addr, Duration::from_secs(2)).await?;
    let mut vars = STATE_VARIABLES.to_vec();
    vars.extend([
        "output_int_register_0",
        "output_int_register_1",
        "output_int_register_2",
    ]);
    c.setup_outputs(rate, &vars).await?;
    c.start().await?;
    let (mut reader, _writer) = c.split();
    let warm = Instant::now();
    while warm.elapsed() < Duration::from_millis(500) {
        reader.read_package_ref().await?;
    }
    m.reset_cycle_stats();
    let mut arrivals = Vec::with_capacity((seconds * rate * 1.1) as usize);
    let mut stamps = Vec::with_capacity(arrivals.capacity());
    let start = Instant::now();
    while start.elapsed().as_secs_f64() < seconds {
        let Some(pkg) = reader.read_package_ref().await? else {
            anyhow::bail!("mock-ur closed the connection");
        };
        if let Some((_, fields)) = data_fields(pkg)? {
            arrivals.push(Instant::now());
            if let Some(b) = fields.get(..8) {
                let mut a = [0u8; 8];
                a.copy_from_slice(b);
                stamps.push(f64::from_be_bytes(a));
            }
        }
    }
    let elapsed = start.elapsed().as_secs_f64();
    let cycles = m.cycle_stats();
    let intervals = arrivals
        .windows(2)
        .map(|w| (w[1] - w[0]).as_secs_f64())
        .collect();
    Ok(Measured {
        intervals,
        stamps,
        packages: arrivals.len(),
        elapsed,
        cycles,
    })
}

/// The Markdown table.
fn print_table(load: &str, client_sched: &str, rate: f64, r: &Measured) {
    let period = 1.0 / rate;
    let mut jitter: Vec<f64> = r
        .intervals
        .iter()
        .map(|i| (i - period).abs() * 1e3)
        .collect();
    jitter.sort_by(f64::total_cmp);
    let missed: usize = r
        .stamps
        .windows(2)
        .map(|w| (((w[1] - w[0]) / period).round() as usize).saturating_sub(1))
        .sum();
    let (n, elapsed) = (r.packages, r.elapsed);
    println!("| metric | value |");
    println!("|---|---|");
    println!("| load average at start (1/5/15 min) | {load} |");
    println!("| client receive thread | {client_sched} |");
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
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let c = &r.cycles;
    println!(
        "| mock cycle lateness p50 / p99 / max | {:.3} / {:.3} / {:.3} ms ({} cycles, {} skipped) |",
        ms(c.percentile(0.5)),
        ms(c.percentile(0.99)),
        ms(c.max_late),
        c.cycles,
        c.skipped
    );
}

fn main() -> anyhow::Result<()> {
    let seconds = arg("--seconds", 10.0);
    let rate = arg("--rate", 500.0);
    let rt_priority = match arg("--rt-priority", 0.0) as i32 {
        0 => None,
        p => Some(p),
    };
    let load = std::fs::read_to_string("/proc/loadavg")
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into());
    let client_sched = client_scheduler(rt_priority);
    // The mock on a runtime of its own (its connection tasks on two workers, on SCHED_FIFO
    // with --rt-priority); the client on this thread's single-threaded runtime, which drives
    // its own socket readiness, as a client's dedicated receive thread would.
    let mock_rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .on_thread_start(move || {
            if let Some(p) = rt_priority {
                let _ = shelfbot::drivers::rt::set_realtime_priority(p);
            }
        })
        .build()?;
    let cfg = MockUrConfig {
        rate,
        rt_priority,
        ..MockUrConfig::ephemeral()
    };
    let m = mock_rt.block_on(MockUr::spawn(&cfg))?;
    let client_rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let rtde_addr = m.addrs.rtde.to_string();
    let measured = client_rt.block_on(measure(&rtde_addr, &m.shared, rate, seconds));
    mock_rt.block_on(m.shutdown());
    print_table(&load, &client_sched, rate, &measured?);
    Ok(())
}
