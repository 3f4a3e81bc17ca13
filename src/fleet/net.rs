//! The Zenoh side: opening sessions on explicit TCP endpoints (no multicast scouting), and
//! putting and decoding the fleet's messages.
//!
//! May depend on: fleet::messages.

use super::messages::{decode, encode};
use super::FleetError;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use zenoh::Wait;

/// How a process joins.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The coordinator: a router listening on the endpoint.
    Router,
    /// An agent: a client of the router.
    Client,
}

/// A session with message counters.
#[derive(Clone)]
pub struct Net {
    /// The Zenoh session.
    pub session: zenoh::Session,
    /// Messages put or replied.
    pub sent: Arc<AtomicU64>,
    /// Messages received.
    pub received: Arc<AtomicU64>,
}

/// Checks an endpoint: `tcp/HOST:PORT`.
pub fn check_endpoint(ep: &str) -> Result<(), FleetError> {
    let rest = ep.strip_prefix("tcp/").ok_or_else(|| {
        FleetError::Usage(format!(
            "endpoint `{ep}`: use `tcp/HOST:PORT` (only TCP is built in)"
        ))
    })?;
    let (host, port) = rest
        .rsplit_once(':')
        .ok_or_else(|| FleetError::Usage(format!("endpoint `{ep}`: no port")))?;
    if host.is_empty() || port.parse::<u16>().is_err() {
        return Err(FleetError::Usage(format!(
            "endpoint `{ep}`: bad host or port"
        )));
    }
    Ok(())
}

/// Opens a session: a router listening on `endpoint`, or a client connecting to it.
pub fn open(role: Role, endpoint: &str) -> Result<Net, FleetError> {
    check_endpoint(endpoint)?;
    let z = |e: zenoh::Error| FleetError::Zenoh(e.to_string());
    let mut c = zenoh::Config::default();
    let (mode, key) = match role {
        Role::Router => ("\"router\"", "listen/endpoints"),
        Role::Client => ("\"client\"", "connect/endpoints"),
    };
    c.insert_json5("mode", mode).map_err(z)?;
    c.insert_json5(key, &format!("[\"{endpoint}\"]"))
        .map_err(z)?;
    c.insert_json5("scouting/multicast/enabled", "false")
        .map_err(z)?;
    if role == Role::Router {
        // no other listener than the one asked for
        c.insert_json5("connect/endpoints", "[]").map_err(z)?;
    }
    let session = zenoh::open(c)
        .wait()
        .map_err(|e| FleetError::Zenoh(format!("{endpoint}: {e}")))?;
    Ok(Net {
        session,
        sent: Arc::default(),
        received: Arc::default(),
    })
}

impl Net {
    /// Puts `msg` on `key` (JSON); a failure is logged, not fatal (the peer may be gone).
    pub fn put<T: Serialize>(&self, key: &str, msg: &T) {
        self.sent.fetch_add(1, Ordering::Relaxed);
        if let Err(e) = self.session.put(key, encode(msg)).wait() {
            tracing::warn!(key, error = %e, "zenoh put failed");
        }
    }

    /// Decodes a received payload, counting it; a bad one is logged and dropped.
    pub fn read<T: for<'de> Deserialize<'de>>(&self, key: &str, bytes: &[u8]) -> Option<T> {
        self.received.fetch_add(1, Ordering::Relaxed);
        match decode(bytes) {
            Ok(m) => Some(m),
            Err(e) => {
                tracing::warn!(key, error = %e, "message dropped");
                None
            }
        }
    }

    /// Asks `key` with `msg` and decodes the first reply within `timeout`.
    pub fn ask<Q: Serialize, R: for<'de> Deserialize<'de>>(
        &self,
        key: &str,
        msg: &Q,
        timeout: std::time::Duration,
    ) -> Option<R> {
        self.sent.fetch_add(1, Ordering::Relaxed);
        let replies = self
            .session
            .get(key)
            .payload(encode(msg))
            .timeout(timeout)
            .wait()
            .ok()?;
        let reply = replies.recv().ok()?;
        let sample = reply.result().ok()?;
        self.read(key, &sample.payload().to_bytes())
    }
}
