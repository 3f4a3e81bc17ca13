//! Connection plumbing shared by the dashboard client, the RTDE client, the script upload and
//! the reconnect loops: a timeout wrapper that names what ran out, a TCP connect with a timeout
//! (and `TCP_NODELAY`, since every protocol here is small request/reply packages), and a
//! doubling backoff.
//!
//! May depend on: the drivers' errors.

use super::Error;
use std::future::Future;
use std::time::Duration;
use tokio::net::TcpStream;

/// Runs `f` with a time limit; [`Error::Timeout`] names `what` when it runs out.
pub(crate) async fn timed<T>(
    what: &str,
    after: Duration,
    f: impl Future<Output = Result<T, Error>>,
) -> Result<T, Error> {
    tokio::time::timeout(after, f)
        .await
        .map_err(|_| Error::Timeout {
            operation: what.to_string(),
            after,
        })?
}

/// Connects to `addr` within `timeout` with `TCP_NODELAY` set. A refused or failed connect is
/// [`Error::Disconnected`] naming `service` and the address; running out of time is
/// [`Error::Timeout`] (`"<service> connect"`).
pub(crate) async fn connect(
    service: &str,
    addr: &str,
    timeout: Duration,
) -> Result<TcpStream, Error> {
    let stream = timed(&format!("{service} connect"), timeout, async {
        TcpStream::connect(addr)
            .await
            .map_err(|e| Error::Disconnected {
                reason: format!("{service} {addr}: {e}"),
            })
    })
    .await?;
    stream.set_nodelay(true)?;
    Ok(stream)
}

/// A doubling backoff between `first` and `max`.
#[derive(Debug, Clone)]
pub(crate) struct Backoff {
    first: Duration,
    max: Duration,
    next: Duration,
}

impl Backoff {
    /// Starts at `first`, doubles up to `max`.
    pub(crate) fn new(first: Duration, max: Duration) -> Self {
        Self {
            first,
            max,
            next: first,
        }
    }

    /// The delay to wait now; the following one is twice as long (at most `max`).
    pub(crate) fn next_delay(&mut self) -> Duration {
        let d = self.next;
        self.next = (self.next * 2).min(self.max);
        d
    }

    /// Back to `first` (after a success).
    pub(crate) fn reset(&mut self) {
        self.next = self.first;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_doubles_caps_and_resets() {
        let mut b = Backoff::new(Duration::from_millis(50), Duration::from_millis(300));
        let got: Vec<u128> = (0..5).map(|_| b.next_delay().as_millis()).collect();
        assert_eq!(got, [50, 100, 200, 300, 300]);
        b.reset();
        assert_eq!(b.next_delay(), Duration::from_millis(50));
    }

    #[tokio::test]
    async fn timed_names_the_operation() {
        let r: Result<(), Error> = timed("a slow thing", Duration::from_millis(10), async {
            tokio::time::sleep(Duration::from_secs(5)).await;
            Ok(())
        })
        .await;
        match r {
            Err(Error::Timeout { operation, after }) => {
                assert_eq!(operation, "a slow thing");
                assert_eq!(after, Duration::from_millis(10));
            }
            other => panic!("expected a timeout, got {other:?}"),
        }
    }

    #[tokio::test]
    async fn connect_refused_is_disconnected_and_names_the_service() {
        // A port that was just free: bind, read the port, drop the listener.
        let port = {
            let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
            l.local_addr().unwrap().port()
        };
        let addr = format!("127.0.0.1:{port}");
        match connect("dashboard", &addr, Duration::from_secs(2)).await {
            Err(Error::Disconnected { reason }) => {
                assert!(
                    reason.starts_with(&format!("dashboard {addr}: ")),
                    "{reason}"
                );
            }
            other => panic!("expected disconnected, got {other:?}"),
        }
        let l = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = l.local_addr().unwrap().to_string();
        let s = connect("rtde", &addr, Duration::from_secs(2))
            .await
            .unwrap();
        assert!(s.nodelay().unwrap());
    }
}
