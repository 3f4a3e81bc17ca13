//! The script ports (30001-30003): accept URScript text; a program is taken as complete when
//! the sender pauses for 50 ms or closes the connection.

use super::Shared;
use crate::drivers::Error;
use std::sync::Arc;
use std::time::Duration;
use tokio::io::AsyncReadExt;
use tokio::net::TcpStream;
use tokio::sync::watch;

/// Serves one script connection.
pub async fn serve(
    mut sock: TcpStream,
    shared: Arc<Shared>,
    mut stop: watch::Receiver<bool>,
) -> Result<(), Error> {
    let mut drops = shared.drops.subscribe();
    drops.borrow_and_update();
    let mut text: Vec<u8> = Vec::new();
    let mut chunk = vec![0u8; 16 * 1024];
    loop {
        let idle = tokio::time::sleep(Duration::from_millis(50));
        tokio::select! {
            r = sock.read(&mut chunk) => {
                let n = r?;
                if n == 0 {
                    deliver(&shared, &mut text);
                    return Ok(());
                }
                text.extend_from_slice(&chunk[..n]);
                if text.len() > 4 * 1024 * 1024 {
                    tracing::warn!("mock-ur: script over 4 MiB dropped");
                    text.clear();
                }
            }
            _ = idle, if !text.is_empty() => deliver(&shared, &mut text),
            _ = drops.changed() => return Ok(()),
            _ = stop.changed() => return Ok(()),
        }
    }
}

fn deliver(shared: &Shared, text: &mut Vec<u8>) {
    if text.is_empty() {
        return;
    }
    let s = String::from_utf8_lossy(text).into_owned();
    text.clear();
    shared.ctl().load_script(&s);
}
