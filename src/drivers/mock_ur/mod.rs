//! # mock_ur: a kinematic UR5e behind the real interfaces
//!
//! RTDE on 30004 ([`rtde_server`]), the dashboard server on 29999 ([`dashboard_server`]) and
//! the script ports 30001-30003 ([`script_server`]), all backed by one emulated
//! [`controller::Controller`] stepped by a dedicated cycle thread at `rate` Hz. Every port is
//! configurable (0 picks a free one, for tests); the server binds loopback unless told
//! otherwise. [`MockUr::run`] takes the shutdown future as a parameter (mini-redis style): ctrl-c
//! in the binary, a oneshot in tests; the cycle thread stops on the same signal.

pub mod controller;
pub mod dashboard_server;
pub mod rtde_server;
pub mod script_server;

use crate::drivers::net::Backoff;
use controller::{Controller, Snapshot};
use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use tokio::net::TcpListener;
use tokio::sync::{broadcast, watch};

/// Where and how fast the mock runs.
#[derive(Debug, Clone)]
pub struct MockUrConfig {
    /// Address to bind.
    pub host: String,
    /// RTDE port (30004 on a controller).
    pub rtde_port: u16,
    /// Dashboard port (29999).
    pub dashboard_port: u16,
    /// Script ports (primary 30001, secondary 30002, real-time 30003).
    pub script_ports: Vec<u16>,
    /// Controller cycle rate (Hz); 500 for e-series.
    pub rate: f64,
    /// Start with the robot powered off (needs `power on` and `brake release`).
    pub powered_off: bool,
    /// Seconds after a protective stop before `unlock protective stop` works (5 on a real
    /// controller; tests shorten it).
    pub unlock_delay: f64,
    /// Run the cycle thread on `SCHED_FIFO` at this priority (1-99; ur_rtde's `rt_priority`
    /// does the same for its threads). Needs `CAP_SYS_NICE`; without it the mock logs a
    /// warning and runs on the normal scheduler. `None`: normal scheduler.
    pub rt_priority: Option<i32>,
}

impl Default for MockUrConfig {
    fn default() -> Self {
        Self {
            host: "127.0.0.1".into(),
            rtde_port: 30004,
            dashboard_port: 29999,
            script_ports: vec![30001, 30002, 30003],
            rate: 500.0,
            powered_off: false,
            unlock_delay: controller::UNLOCK_DELAY,
            rt_priority: None,
        }
    }
}

impl MockUrConfig {
    /// Every port 0 (free ports picked by the OS), loopback: for tests.
    pub fn ephemeral() -> Self {
        Self {
            rtde_port: 0,
            dashboard_port: 0,
            script_ports: vec![0, 0, 0],
            ..Self::default()
        }
    }
}

/// Faults injected from outside (API, CLI, the mock-only dashboard commands).
#[derive(Debug, Clone, PartialEq)]
pub enum ServerFault {
    /// Close every client connection now (clients see a dropped connection).
    DropConnections,
    /// A protective stop now.
    ProtectiveStop,
    /// No data packages for this long (controller time).
    DataGap(Duration),
    /// Publish only every `n`th cycle from now on (slow data); 1 restores.
    SlowData(u64),
}

/// State shared by the cycle thread and every connection.
#[derive(Debug)]
pub struct Shared {
    ctl: Mutex<Controller>,
    snaps: broadcast::Sender<Arc<Snapshot>>,
    drops: watch::Sender<u64>,
    /// Input variable name -> owning connection id.
    input_owners: Mutex<HashMap<String, u64>>,
    next_conn: AtomicU64,
    rate: f64,
    rt_priority: Option<i32>,
    cycles: Mutex<CycleStats>,
}

/// How late the cycle thread started each controller cycle (after its absolute deadline):
/// a histogram in 10 us bins up to 20 ms (later ones in the last bin) and the maximum.
/// Updated every cycle without allocating; read it with [`Shared::cycle_stats`].
#[derive(Debug, Clone)]
pub struct CycleStats {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles skipped after falling more than 10 periods behind.
    pub skipped: u64,
    /// Latest start after a deadline.
    pub max_late: Duration,
    bins: Box<[u32; CycleStats::BINS]>,
}

impl CycleStats {
    const BIN: Duration = Duration::from_micros(10);
    const BINS: usize = 2000;

    fn new() -> Self {
        Self {
            cycles: 0,
            skipped: 0,
            max_late: Duration::ZERO,
            bins: Box::new([0; Self::BINS]),
        }
    }

    fn record(&mut self, late: Duration) {
        self.cycles += 1;
        self.max_late = self.max_late.max(late);
        let i = (late.as_nanos() / Self::BIN.as_nanos()).min(Self::BINS as u128 - 1) as usize;
        self.bins[i] = self.bins[i].saturating_add(1);
    }

    /// The lateness below which a fraction `p` (0-1) of the cycles started, to the bin's upper
    /// edge (10 us resolution); zero before the first cycle.
    pub fn percentile(&self, p: f64) -> Duration {
        let total: u64 = self.bins.iter().map(|&n| u64::from(n)).sum();
        if total == 0 {
            return Duration::ZERO;
        }
        let want = ((total as f64) * p.clamp(0.0, 1.0)).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        for (i, &n) in self.bins.iter().enumerate() {
            seen += u64::from(n);
            if seen >= want {
                return Self::BIN * (i as u32 + 1);
            }
        }
        self.max_late
    }
}

impl Shared {
    /// Locks the controller (never held across an await).
    pub fn ctl(&self) -> MutexGuard<'_, Controller> {
        self.ctl.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Applies a fault.
    pub fn inject(&self, fault: ServerFault) {
        tracing::info!(?fault, "mock-ur: fault injected");
        match fault {
            ServerFault::DropConnections => {
                self.drops.send_modify(|n| *n += 1);
            }
            ServerFault::ProtectiveStop => self.ctl().protective_stop(),
            ServerFault::DataGap(d) => {
                let mut c = self.ctl();
                c.data.gap_until = c.time() + d.as_secs_f64();
            }
            ServerFault::SlowData(n) => self.ctl().data.every = n.max(1),
        }
    }

    /// The cycle thread's lateness so far.
    pub fn cycle_stats(&self) -> CycleStats {
        self.cycles
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// Forgets the lateness so far (a benchmark's warm-up).
    pub fn reset_cycle_stats(&self) {
        *self.cycles.lock().unwrap_or_else(|e| e.into_inner()) = CycleStats::new();
    }

    fn conn_id(&self) -> u64 {
        self.next_conn.fetch_add(1, Ordering::Relaxed) + 1
    }

    fn release_inputs(&self, conn: u64) {
        self.input_owners
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|_, o| *o != conn);
    }
}

/// The bound addresses of a running mock.
#[derive(Debug, Clone)]
pub struct MockUrAddrs {
    /// RTDE.
    pub rtde: SocketAddr,
    /// Dashboard.
    pub dashboard: SocketAddr,
    /// Script ports, in the configured order.
    pub script: Vec<SocketAddr>,
}

/// A running mock UR5e.
#[derive(Debug)]
pub struct MockUr {
    addrs: MockUrAddrs,
    shared: Arc<Shared>,
    listeners: Option<Listeners>,
}

#[derive(Debug)]
struct Listeners {
    rtde: TcpListener,
    dashboard: TcpListener,
    script: Vec<TcpListener>,
}

impl MockUr {
    /// Binds every port (no task runs yet). A non-loopback host logs a warning.
    pub async fn bind(config: &MockUrConfig) -> Result<Self, crate::drivers::Error> {
        let host = config.host.as_str();
        let loopback = host == "localhost"
            || host
                .parse::<std::net::IpAddr>()
                .is_ok_and(|ip| ip.is_loopback());
        if !loopback {
            tracing::warn!(
                host,
                "mock-ur: binding a non-loopback address; anyone on the network can drive it"
            );
        }
        if !(config.rate.is_finite() && config.rate >= 1.0 && config.rate <= 10_000.0) {
            return Err(crate::drivers::Error::InvalidArgument {
                name: "rate",
                value: config.rate,
            });
        }
        let bind = |p: u16| {
            let h = host.to_string();
            async move { TcpListener::bind((h.as_str(), p)).await }
        };
        let rtde = bind(config.rtde_port).await?;
        let dashboard = bind(config.dashboard_port).await?;
        let mut script = Vec::new();
        for &p in &config.script_ports {
            script.push(bind(p).await?);
        }
        let addrs = MockUrAddrs {
            rtde: rtde.local_addr()?,
            dashboard: dashboard.local_addr()?,
            script: script
                .iter()
                .map(|l| l.local_addr())
                .collect::<Result<_, _>>()?,
        };
        let mut ctl = Controller::new();
        if config.powered_off {
            ctl.set_powered_off();
        }
        ctl.unlock_delay = config.unlock_delay;
        let (snaps, _) = broadcast::channel(64);
        let (drops, _) = watch::channel(0);
        let shared = Arc::new(Shared {
            ctl: Mutex::new(ctl),
            snaps,
            drops,
            input_owners: Mutex::new(HashMap::new()),
            next_conn: AtomicU64::new(0),
            rate: config.rate,
            rt_priority: config.rt_priority,
            cycles: Mutex::new(CycleStats::new()),
        });
        Ok(Self {
            addrs,
            shared,
            listeners: Some(Listeners {
                rtde,
                dashboard,
                script,
            }),
        })
    }

    /// The bound addresses.
    pub fn addrs(&self) -> &MockUrAddrs {
        &self.addrs
    }

    /// The shared state (fault injection, inspection in tests).
    pub fn shared(&self) -> Arc<Shared> {
        self.shared.clone()
    }

    /// Serves until `shutdown` completes: the cycle thread, the accept loops and every
    /// connection stop on it.
    pub async fn run(
        mut self,
        shutdown: impl std::future::Future<Output = ()>,
    ) -> Result<(), crate::drivers::Error> {
        let Some(l) = self.listeners.take() else {
            return Ok(());
        };
        let (stop_tx, stop_rx) = watch::channel(false);
        let stop_flag = Arc::new(AtomicBool::new(false));
        let cycle = {
            let shared = self.shared.clone();
            let flag = stop_flag.clone();
            std::thread::Builder::new()
                .name("mock-ur-cycle".into())
                .spawn(move || cycle_thread(shared, flag))?
        };
        let mut tasks = tokio::task::JoinSet::new();
        tasks.spawn(accept_loop(
            l.rtde,
            self.shared.clone(),
            stop_rx.clone(),
            Service::Rtde,
        ));
        tasks.spawn(accept_loop(
            l.dashboard,
            self.shared.clone(),
            stop_rx.clone(),
            Service::Dashboard,
        ));
        for s in l.script {
            tasks.spawn(accept_loop(
                s,
                self.shared.clone(),
                stop_rx.clone(),
                Service::Script,
            ));
        }
        tracing::info!(rtde = %self.addrs.rtde, dashboard = %self.addrs.dashboard, "mock-ur: serving");
        shutdown.await;
        tracing::info!("mock-ur: shutting down");
        let _ = stop_tx.send(true);
        stop_flag.store(true, Ordering::Relaxed);
        while tasks.join_next().await.is_some() {}
        let _ = tokio::task::spawn_blocking(move || cycle.join()).await;
        Ok(())
    }

    /// Binds and spawns on the current runtime; returns the addresses, the shared state and a
    /// sender that shuts it down (dropping the sender also shuts it down).
    pub async fn spawn(config: &MockUrConfig) -> Result<RunningMockUr, crate::drivers::Error> {
        let m = Self::bind(config).await?;
        let addrs = m.addrs.clone();
        let shared = m.shared();
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let task = tokio::spawn(m.run(async move {
            let _ = rx.await;
        }));
        Ok(RunningMockUr {
            addrs,
            shared,
            stop: Some(tx),
            task: Some(task),
        })
    }
}

/// A mock spawned with [`MockUr::spawn`].
#[derive(Debug)]
pub struct RunningMockUr {
    /// Bound addresses.
    pub addrs: MockUrAddrs,
    /// Shared state.
    pub shared: Arc<Shared>,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    task: Option<tokio::task::JoinHandle<Result<(), crate::drivers::Error>>>,
}

impl RunningMockUr {
    /// Shuts down and waits for every task.
    pub async fn shutdown(mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        if let Some(t) = self.task.take() {
            let _ = t.await;
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum Service {
    Rtde,
    Dashboard,
    Script,
}

async fn accept_loop(
    listener: TcpListener,
    shared: Arc<Shared>,
    mut stop: watch::Receiver<bool>,
    service: Service,
) {
    let mut conns = tokio::task::JoinSet::new();
    let mut backoff = Backoff::new(Duration::from_millis(1), Duration::from_secs(1));
    loop {
        tokio::select! {
            r = listener.accept() => match r {
                Ok((sock, peer)) => {
                    backoff.reset();
                    let _ = sock.set_nodelay(true);
                    let shared = shared.clone();
                    let stop = stop.clone();
                    tracing::debug!(%peer, ?service, "mock-ur: accepted");
                    conns.spawn(async move {
                        let r = match service {
                            Service::Rtde => rtde_server::serve(sock, shared, stop).await,
                            Service::Dashboard => dashboard_server::serve(sock, shared, stop).await,
                            Service::Script => script_server::serve(sock, shared, stop).await,
                        };
                        if let Err(e) = r {
                            tracing::debug!(%peer, ?service, cause = %e, "mock-ur: connection ended");
                        }
                    });
                }
                Err(e) => {
                    tracing::warn!(cause = %e, "mock-ur: accept failed; retrying");
                    tokio::time::sleep(backoff.next_delay()).await;
                }
            },
            _ = stop.changed() => break,
            Some(_) = conns.join_next(), if !conns.is_empty() => {}
        }
    }
    conns.shutdown().await;
}

/// The controller cycle: steps the controller every `1/rate` s on absolute deadlines and
/// broadcasts a snapshot. Sleeps to 200 us before each deadline and spins the rest, so the
/// period jitter stays far below a millisecond; optionally on `SCHED_FIFO`
/// ([`MockUrConfig::rt_priority`]). Records its lateness ([`CycleStats`]) and allocates one
/// `Arc` per cycle. Logs nothing above trace inside the loop.
fn cycle_thread(shared: Arc<Shared>, stop: Arc<AtomicBool>) {
    const SPIN: Duration = Duration::from_micros(200);
    if let Some(p) = shared.rt_priority {
        match crate::drivers::rt::set_realtime_priority(p) {
            Ok(()) => tracing::info!(priority = p, "mock-ur: cycle thread on SCHED_FIFO"),
            Err(e) => {
                tracing::warn!(cause = %e, "mock-ur: no real-time priority for the cycle thread")
            }
        }
    }
    let period = Duration::from_secs_f64(1.0 / shared.rate);
    let dt = period.as_secs_f64();
    let mut next = Instant::now() + period;
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        let mut skipped = 0;
        if next > now {
            let left = next - now;
            if left > SPIN {
                std::thread::sleep(left - SPIN);
            }
            while Instant::now() < next {
                std::hint::spin_loop();
            }
        } else if now - next > period * 10 {
            // Far behind (suspended?): skip the missed cycles rather than bursting.
            tracing::trace!("mock-ur: cycle overrun, resynchronising");
            skipped = ((now - next).as_secs_f64() / dt) as u64;
            next = now;
        }
        let late = Instant::now().saturating_duration_since(next);
        next += period;
        let snap = Arc::new(shared.ctl().step(dt));
        let _ = shared.snaps.send(snap);
        let mut st = shared.cycles.lock().unwrap_or_else(|e| e.into_inner());
        st.skipped += skipped;
        st.record(late);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cycle_stats_percentiles_to_the_bin_edge() {
        let mut s = CycleStats::new();
        assert_eq!(s.percentile(0.99), Duration::ZERO);
        for _ in 0..98 {
            s.record(Duration::from_micros(3));
        }
        s.record(Duration::from_micros(55));
        s.record(Duration::from_secs(1));
        assert_eq!(s.cycles, 100);
        assert_eq!(s.percentile(0.5), Duration::from_micros(10));
        assert_eq!(s.percentile(0.99), Duration::from_micros(60));
        assert_eq!(s.percentile(1.0), Duration::from_millis(20));
        assert_eq!(s.max_late, Duration::from_secs(1));
    }
}
