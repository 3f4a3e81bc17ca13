//! # link: one RTDE connection that reconnects
//!
//! Owns [`Link`], the connection every native interface sits on: it sets the output and input
//! recipes up, keeps the latest data package, and runs a background task that reads the data
//! stream and, when the connection drops, reconnects with doubling backoff (50 ms to 1 s) and
//! sets the same recipes up again. [`LinkHandle`] stops the task when dropped.
//!
//! May depend on: the drivers' RTDE protocol ([`crate::drivers::rtde`]), `net` and errors.

use super::{Received, RtdeConfig};
use crate::drivers::net::Backoff;
use crate::drivers::rtde::client::{InputRecipe, OutputRecipe, RtdeConnection};
use crate::drivers::rtde::connection::{PackageReader, PackageWriter};
use crate::drivers::rtde::package::{data_fields, Reply};
use crate::drivers::rtde::value::{decode_values_into, Value};
use crate::drivers::Error;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::net::tcp::{OwnedReadHalf, OwnedWriteHalf};
use tokio::sync::watch;

#[derive(Debug)]
pub(super) struct Writer {
    w: PackageWriter<OwnedWriteHalf>,
    inputs: Vec<InputRecipe>,
}

#[derive(Debug)]
pub(super) struct Link {
    pub(super) cfg: RtdeConfig,
    outputs: Vec<String>,
    inputs: Vec<Vec<String>>,
    latest: Mutex<Received>,
    updates: watch::Sender<u64>,
    pub(super) connected: AtomicBool,
    pub(super) reconnects: AtomicU64,
    writer: tokio::sync::Mutex<Option<Writer>>,
    pub(super) stop: watch::Sender<bool>,
}

async fn open(link: &Link) -> Result<(OutputRecipe, PackageReader<OwnedReadHalf>, Writer), Error> {
    let cfg = &link.cfg;
    let mut c = RtdeConnection::connect(&cfg.addr(cfg.rtde_port), cfg.timeout).await?;
    let names: Vec<&str> = link.outputs.iter().map(String::as_str).collect();
    let out = c.setup_outputs(cfg.frequency, &names).await?;
    let mut inputs = Vec::new();
    for r in &link.inputs {
        let names: Vec<&str> = r.iter().map(String::as_str).collect();
        inputs.push(c.setup_inputs(&names).await?);
    }
    c.start().await?;
    let (reader, w) = c.split();
    Ok((out, reader, Writer { w, inputs }))
}

impl Link {
    pub(super) async fn start(
        cfg: &RtdeConfig,
        outputs: &[&str],
        inputs: &[&[&str]],
    ) -> Result<Arc<Link>, Error> {
        let (updates, _) = watch::channel(0);
        let (stop, _) = watch::channel(false);
        let link = Arc::new(Link {
            cfg: cfg.clone(),
            outputs: outputs.iter().map(|s| s.to_string()).collect(),
            inputs: inputs
                .iter()
                .map(|r| r.iter().map(|s| s.to_string()).collect())
                .collect(),
            latest: Mutex::new(Received::default()),
            updates,
            connected: AtomicBool::new(false),
            reconnects: AtomicU64::new(0),
            writer: tokio::sync::Mutex::new(None),
            stop,
        });
        let (recipe, reader, writer) = open(&link).await?;
        *link.writer.lock().await = Some(writer);
        link.connected.store(true, Ordering::SeqCst);
        tokio::spawn(reader_task(link.clone(), recipe, reader));
        // Wait for the first package.
        link.wait_update(cfg.timeout).await?;
        Ok(link)
    }

    pub(super) fn latest(&self) -> Received {
        self.latest
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    pub(super) async fn wait_update(&self, timeout: Duration) -> Result<Received, Error> {
        let mut rx = self.updates.subscribe();
        rx.borrow_and_update();
        match tokio::time::timeout(timeout, rx.changed()).await {
            Ok(Ok(())) => Ok(self.latest()),
            Ok(Err(_)) => Err(Error::Disconnected {
                reason: "rtde stream ended".into(),
            }),
            Err(_) => Err(Error::Timeout {
                operation: "rtde data package".into(),
                after: timeout,
            }),
        }
    }

    /// Waits until `pred` holds for the latest package.
    pub(super) async fn wait_for(
        &self,
        what: &str,
        timeout: Duration,
        mut pred: impl FnMut(&Received) -> bool,
    ) -> Result<Received, Error> {
        let deadline = tokio::time::Instant::now() + timeout;
        let mut rx = self.updates.subscribe();
        loop {
            let r = self.latest();
            if pred(&r) {
                return Ok(r);
            }
            match tokio::time::timeout_at(deadline, rx.changed()).await {
                Ok(Ok(())) => {}
                Ok(Err(_)) => {
                    return Err(Error::Disconnected {
                        reason: "rtde stream ended".into(),
                    })
                }
                Err(_) => {
                    return Err(Error::Timeout {
                        operation: what.to_string(),
                        after: timeout,
                    })
                }
            }
        }
    }

    pub(super) async fn send(&self, recipe: usize, values: &[Value]) -> Result<(), Error> {
        let t = self.cfg.timeout;
        let mut g = tokio::time::timeout(t, self.writer.lock())
            .await
            .map_err(|_| Error::Timeout {
                operation: "rtde writer".into(),
                after: t,
            })?;
        let w = g.as_mut().ok_or_else(|| Error::Disconnected {
            reason: "rtde connection down (reconnecting)".into(),
        })?;
        let r = w.inputs.get(recipe).ok_or(Error::InvalidArgument {
            name: "recipe",
            value: recipe as f64,
        })?;
        let pkg = r.package(values)?;
        match tokio::time::timeout(t, w.w.write_bytes(&pkg)).await {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => {
                *g = None;
                Err(Error::Disconnected {
                    reason: format!("rtde write: {e}"),
                })
            }
            Err(_) => Err(Error::Timeout {
                operation: "rtde write".into(),
                after: t,
            }),
        }
    }
}

/// Why the data stream ended.
enum Ended {
    /// The link was told to stop.
    Stopped,
    /// The connection failed (the cause).
    Lost(String),
}

/// The background task: reads the data stream into `link.latest` and, when the connection is
/// lost, reconnects (if configured) and goes on with the new recipe.
async fn reader_task(
    link: Arc<Link>,
    mut recipe: OutputRecipe,
    mut reader: PackageReader<OwnedReadHalf>,
) {
    let mut stop = link.stop.subscribe();
    let mut values = Vec::with_capacity(recipe.types.len());
    loop {
        let why = match read_until_lost(&link, &recipe, &mut reader, &mut values, &mut stop).await {
            Ended::Stopped => return,
            Ended::Lost(why) => why,
        };
        link.connected.store(false, Ordering::SeqCst);
        *link.writer.lock().await = None;
        tracing::warn!(cause = %why, "rtde: connection lost");
        if !link.cfg.reconnect {
            return;
        }
        match reconnect(&link, &mut stop).await {
            Some((r, rd)) => (recipe, reader) = (r, rd),
            None => return,
        }
    }
}

/// Reads packages until the stream fails or the link stops.
async fn read_until_lost(
    link: &Link,
    recipe: &OutputRecipe,
    reader: &mut PackageReader<OwnedReadHalf>,
    values: &mut Vec<Value>,
    stop: &mut watch::Receiver<bool>,
) -> Ended {
    loop {
        // The data path borrows the package from the read buffer and decodes into
        // `values`: no allocation per package once the map holds every name.
        let pkg = tokio::select! {
            p = reader.read_package_ref() => p,
            _ = stop.changed() => return Ended::Stopped,
        };
        let bytes = match pkg {
            Ok(Some(b)) => b,
            Ok(None) => return Ended::Lost("controller closed the connection".to_string()),
            Err(e) => return Ended::Lost(e.to_string()),
        };
        match data_fields(bytes) {
            Ok(Some((id, fields))) if id == recipe.id => {
                match decode_values_into(&recipe.types, fields, values) {
                    Ok(()) => link.publish(recipe, values),
                    Err(e) => tracing::trace!(cause = %e, "rtde: data package skipped"),
                }
            }
            Ok(Some((id, _))) => tracing::trace!(id, "rtde: data package of another recipe"),
            Ok(None) => match Reply::decode(bytes) {
                Ok(Reply::TextMessage(m)) => {
                    tracing::info!(source = %m.source, "rtde: controller says: {}", m.message)
                }
                Ok(other) => {
                    tracing::trace!(?other, "rtde: unexpected package in the data stream")
                }
                Err(e) => return Ended::Lost(e.to_string()),
            },
            Err(e) => return Ended::Lost(e.to_string()),
        }
    }
}

/// Reconnects with doubling backoff until it succeeds (`None` when the link stops first).
async fn reconnect(
    link: &Link,
    stop: &mut watch::Receiver<bool>,
) -> Option<(OutputRecipe, PackageReader<OwnedReadHalf>)> {
    let mut backoff = Backoff::new(Duration::from_millis(50), Duration::from_secs(1));
    loop {
        tokio::select! {
            _ = tokio::time::sleep(backoff.next_delay()) => {}
            _ = stop.changed() => return None,
        }
        match open(link).await {
            Ok((r, rd, w)) => {
                *link.writer.lock().await = Some(w);
                link.connected.store(true, Ordering::SeqCst);
                link.reconnects.fetch_add(1, Ordering::SeqCst);
                tracing::info!("rtde: reconnected");
                return Some((r, rd));
            }
            Err(e) => {
                tracing::debug!(cause = %e, "rtde: reconnect failed");
            }
        }
    }
}

impl Link {
    /// Stores a decoded data package as the latest and wakes the waiters.
    fn publish(&self, recipe: &OutputRecipe, values: &[Value]) {
        let mut l = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        for (n, &v) in recipe.names.iter().zip(values) {
            if n == "timestamp" {
                l.timestamp = v.as_f64().unwrap_or(0.0);
            }
            match l.values.get_mut(n.as_str()) {
                Some(slot) => *slot = v,
                None => {
                    l.values.insert(n.clone(), v);
                }
            }
        }
        l.packages += 1;
        drop(l);
        self.updates.send_modify(|n| *n += 1);
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        let _ = self.stop.send(true);
    }
}

/// A handle whose drop stops the background task.
#[derive(Debug)]
pub(super) struct LinkHandle(pub(super) Arc<Link>);

impl Drop for LinkHandle {
    fn drop(&mut self) {
        let _ = self.0.stop.send(true);
    }
}
