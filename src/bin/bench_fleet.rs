//! The fleet: makespan (robot time) of generated stores with 1, 2 and 4 robots, the sequential
//! auction against round-robin, and Zenoh's message rate and round-trip latency on loopback.
//!
//! `cargo run --features fleet --bin bench_fleet -- [--quick] [--seed N]` runs a coordinator
//! and its agents as threads of this process (the same code as `shelfbot fleet` / `agent`,
//! over Zenoh on 127.0.0.1) and prints one table per part. `--quick`: one store, no
//! round-robin runs; `--zenoh-only`: the message rate and latency only.

// the fleet's errors carry their context (as the pipeline's do)
#![allow(clippy::result_large_err)]

use shelfbot::fleet::agent::{self, AgentOptions};
use shelfbot::fleet::coordinator::{self, CoordinatorOptions};
use shelfbot::fleet::split::Method;
use shelfbot::scenario::generate::Store;
use std::time::{Duration, Instant};
use zenoh::Wait;

fn free_port() -> anyhow::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// One fleet run: (makespan s, estimate s, success, wall s).
fn fleet_run(
    yaml: &str,
    robots: usize,
    method: Method,
    dir: &std::path::Path,
) -> anyhow::Result<(f64, f64, bool, f64)> {
    let path = dir.join(format!("store-{robots}-{method:?}.yaml"));
    std::fs::write(&path, yaml)?;
    let ep = format!("tcp/127.0.0.1:{}", free_port()?);
    let opts = CoordinatorOptions {
        scenario: path,
        listen: ep.clone(),
        out: dir.join(format!("out-{robots}-{method:?}")),
        heartbeat_timeout: Duration::from_secs(5),
        start_timeout: Duration::from_secs(120),
        method,
        store: "bench".into(),
    };
    let t = Instant::now();
    let c = std::thread::spawn(move || coordinator::run(&opts));
    let ids: Vec<String> = if robots == 1 {
        vec!["bot".into()]
    } else {
        (1..=robots).map(|k| format!("bot{k}")).collect()
    };
    let agents: Vec<_> = ids
        .into_iter()
        .map(|id| {
            let o = AgentOptions {
                out: dir.join(format!("agent-{id}-{robots}-{method:?}")),
                id,
                connect: ep.clone(),
                driver: shelfbot::pipeline::DriverSpec::Mock,
                store: "bench".into(),
                heartbeat_timeout: Duration::from_secs(5),
                wait: Duration::from_secs(120),
                rejoin: std::time::Duration::from_secs(60),
                drop_after_actions: None,
            };
            std::thread::spawn(move || agent::run(&o))
        })
        .collect();
    let report = c
        .join()
        .map_err(|_| anyhow::anyhow!("coordinator panicked"))??;
    for a in agents {
        let _ = a.join();
    }
    Ok((
        report.makespan_s,
        report.split.estimate_s,
        report.success,
        t.elapsed().as_secs_f64(),
    ))
}

fn makespans(seed: u64, quick: bool, dir: &std::path::Path) -> anyhow::Result<()> {
    let stores: &[(usize, usize)] = if quick {
        &[(6, 10)]
    } else {
        &[(4, 6), (6, 10)]
    };
    println!("| store | anomalies | robots | split | makespan (s) | vs 1 robot | estimate (s) | success | wall (s) |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for &(shelves, anomalies) in stores {
        let mut one = 0.0;
        for robots in [1, 2, 4] {
            let methods: &[Method] = if quick || robots == 1 {
                &[Method::Auction]
            } else {
                &[Method::Auction, Method::RoundRobin]
            };
            for &m in methods {
                let yaml = Store {
                    shelves,
                    rows: 2,
                    slots: 8,
                    free: 2,
                    anomalies,
                    seed,
                    robots,
                }
                .generate()?;
                let (ms, est, ok, wall) = fleet_run(&yaml, robots, m, dir)?;
                if robots == 1 {
                    one = ms;
                }
                println!(
                    "| {shelves}x2x8 | {anomalies} | {robots} | {m:?} | {ms:.1} | {:.2} | {est:.1} | {ok} | {wall:.1} |",
                    ms / one.max(1e-9)
                );
            }
        }
    }
    Ok(())
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 - 1.0) * p).round() as usize]
}

/// Round trips (query and reply, like a drive reservation) and one-way puts (like heartbeats)
/// between a router and a client on loopback.
fn zenoh_rates() -> anyhow::Result<()> {
    let ep = format!("tcp/127.0.0.1:{}", free_port()?);
    let mut rc = zenoh::Config::default();
    let z = |e: zenoh::Error| anyhow::anyhow!("{e}");
    rc.insert_json5("mode", "\"router\"").map_err(z)?;
    rc.insert_json5("listen/endpoints", &format!("[\"{ep}\"]"))
        .map_err(z)?;
    rc.insert_json5("scouting/multicast/enabled", "false")
        .map_err(z)?;
    let router = zenoh::open(rc).wait().map_err(z)?;
    let mut cc = zenoh::Config::default();
    cc.insert_json5("mode", "\"client\"").map_err(z)?;
    cc.insert_json5("connect/endpoints", &format!("[\"{ep}\"]"))
        .map_err(z)?;
    cc.insert_json5("scouting/multicast/enabled", "false")
        .map_err(z)?;
    let client = zenoh::open(cc).wait().map_err(z)?;
    let q = router
        .declare_queryable("bench/reserve/*")
        .wait()
        .map_err(z)?;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = stop.clone();
    let server = std::thread::spawn(move || {
        while !flag.load(std::sync::atomic::Ordering::Relaxed) {
            if let Ok(Some(query)) = q.recv_timeout(Duration::from_millis(50)) {
                let _ = query
                    .reply(query.key_expr().clone(), r#"{"kind":"wait","v":1}"#)
                    .wait();
            }
        }
    });
    std::thread::sleep(Duration::from_millis(500));
    let payload = r#"{"v":1,"robot":"bot2","time":37.2,"cells":[[3,1],[3,2],[4,2]],"goal":"s2-r1","row":"s2-r1"}"#;
    let mut rtt = Vec::new();
    for _ in 0..2000 {
        let t = Instant::now();
        let replies = client
            .get("bench/reserve/bot2")
            .payload(payload)
            .wait()
            .map_err(z)?;
        if replies.recv().is_ok() {
            rtt.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = server.join();
    let sub = router
        .declare_subscriber("bench/robot/*/heartbeat")
        .wait()
        .map_err(z)?;
    std::thread::sleep(Duration::from_millis(300));
    let beat = r#"{"v":1,"robot":"bot1","seq":42,"time":118.3,"base":[2.25,1.45,1.57],"task":1,"status":"busy"}"#;
    let n = 20_000;
    let t = Instant::now();
    for _ in 0..n {
        client
            .put("bench/robot/bot1/heartbeat", beat)
            .wait()
            .map_err(z)?;
    }
    let mut got = 0;
    while got < n {
        match sub.recv_timeout(Duration::from_secs(2)) {
            Ok(Some(_)) => got += 1,
            _ => break,
        }
    }
    let secs = t.elapsed().as_secs_f64();
    println!("| measure | value |\n|---|---|");
    println!(
        "| reservation round trip p50 (ms) | {:.3} |",
        percentile(&mut rtt, 0.5)
    );
    println!(
        "| reservation round trip p99 (ms) | {:.3} |",
        percentile(&mut rtt, 0.99)
    );
    println!(
        "| round trips per second (one client, sequential) | {:.0} |",
        rtt.len() as f64 / (rtt.iter().sum::<f64>() / 1e3)
    );
    println!("| heartbeats put and received | {got} of {n} |");
    println!(
        "| heartbeat rate, client to router (msg/s) | {:.0} |",
        got as f64 / secs
    );
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let mut quick = false;
    let mut zenoh_only = false;
    let mut seed = 3u64;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--quick" => quick = true,
            "--zenoh-only" => zenoh_only = true,
            "--seed" => {
                seed = args
                    .next()
                    .ok_or_else(|| anyhow::anyhow!("--seed N"))?
                    .parse()?
            }
            other => anyhow::bail!("unknown argument {other} (--quick, --zenoh-only, --seed N)"),
        }
    }
    let dir = tempfile_dir()?;
    println!("## Zenoh on loopback (router + client, JSON payloads)\n");
    zenoh_rates()?;
    if zenoh_only {
        return Ok(());
    }
    println!("\n## Makespan (robot time), coordinator and agents as threads, mock drivers\n");
    makespans(seed, quick, &dir)?;
    Ok(())
}

fn tempfile_dir() -> anyhow::Result<std::path::PathBuf> {
    let d = std::env::temp_dir().join(format!("bench_fleet-{}", std::process::id()));
    std::fs::create_dir_all(&d)?;
    Ok(d)
}
