//! One RTDE client connection of `mock-ur`: exactly one reply per request, nothing before the
//! start reply, then data packages at each output recipe's frequency.

use super::controller::{OutVar, Snapshot};
use super::Shared;
use crate::drivers::rtde::connection::{PackageReader, PackageWriter};
use crate::drivers::rtde::package::{
    encode_data_into, level, DataPackage, Reply, Request, TextMessage, PROTOCOL_VERSION,
};
use crate::drivers::rtde::value::{decode_values, VarType};
use crate::drivers::rtde::{vars, ProtocolError};
use crate::drivers::Error;
use std::sync::Arc;
use tokio::net::TcpStream;
use tokio::sync::{broadcast, watch};

/// The controller version the mock reports (PolyScope 5.11.1).
pub const CONTROLLER_VERSION: (u32, u32, u32, u32) = (5, 11, 1, 108318);

#[derive(Debug)]
struct OutRecipe {
    id: u8,
    every: u64,
    vars: Vec<(OutVar, VarType)>,
}

#[derive(Debug)]
struct InRecipe {
    id: u8,
    names: Vec<String>,
    types: Vec<VarType>,
}

struct Conn {
    id: u64,
    shared: Arc<Shared>,
    outputs: Vec<OutRecipe>,
    inputs: Vec<InRecipe>,
    started: bool,
    buf: Vec<u8>,
}

/// Serves one connection until EOF, an error, a dropped-connections fault or shutdown.
pub async fn serve(
    sock: TcpStream,
    shared: Arc<Shared>,
    mut stop: watch::Receiver<bool>,
) -> Result<(), Error> {
    let (r, w) = sock.into_split();
    let mut reader = PackageReader::new(r);
    let mut writer = PackageWriter::new(w);
    let mut snaps = shared.snaps.subscribe();
    let mut drops = shared.drops.subscribe();
    drops.borrow_and_update();
    let mut c = Conn {
        id: shared.conn_id(),
        shared,
        outputs: Vec::new(),
        inputs: Vec::new(),
        started: false,
        buf: Vec::with_capacity(4096),
    };
    let result = loop {
        tokio::select! {
            pkg = reader.read_package() => match pkg {
                Ok(Some(p)) => {
                    if let Some(reply) = c.handle(&p)
                        && let Err(e) = writer.write_reply(&reply).await {
                            break Err(e);
                        }
                }
                Ok(None) => break Ok(()),
                Err(e) => break Err(e),
            },
            snap = snaps.recv(), if c.started => match snap {
                Ok(s) => {
                    if let Err(e) = c.publish(&s, &mut writer).await {
                        break Err(e);
                    }
                }
                Err(broadcast::error::RecvError::Lagged(n)) => {
                    tracing::trace!(n, "mock-ur: rtde client lagging; cycles skipped");
                }
                Err(broadcast::error::RecvError::Closed) => break Ok(()),
            },
            _ = drops.changed() => {
                tracing::info!(conn = c.id, "mock-ur: dropping rtde connection (fault)");
                break Ok(());
            }
            _ = stop.changed() => break Ok(()),
        }
    };
    c.shared.release_inputs(c.id);
    result
}

impl Conn {
    /// The reply to one package (`None` for data packages, which get none).
    fn handle(&mut self, pkg: &[u8]) -> Option<Reply> {
        let req = match Request::decode(pkg) {
            Ok(r) => r,
            Err(e) => {
                tracing::debug!(conn = self.id, cause = %e, "mock-ur: bad rtde package");
                return Some(text(level::ERROR, &format!("bad package: {e}")));
            }
        };
        Some(match req {
            Request::RequestProtocolVersion { version } => Reply::ProtocolVersion {
                accepted: version == PROTOCOL_VERSION,
            },
            Request::GetUrControlVersion => {
                let (major, minor, bugfix, build) = CONTROLLER_VERSION;
                Reply::UrControlVersion {
                    major,
                    minor,
                    bugfix,
                    build,
                }
            }
            Request::TextMessage(m) => {
                tracing::info!(source = %m.source, "mock-ur: client says: {}", m.message);
                return None;
            }
            Request::SetupOutputs { frequency, names } => self.setup_outputs(frequency, &names),
            Request::SetupInputs { names } => self.setup_inputs(&names),
            Request::Start => {
                self.started = true;
                Reply::Start { accepted: true }
            }
            Request::Pause => {
                self.started = false;
                Reply::Pause { accepted: true }
            }
            Request::Data(d) => {
                if let Err(e) = self.apply(&d) {
                    tracing::debug!(conn = self.id, cause = %e, "mock-ur: input data package ignored");
                }
                return None;
            }
        })
    }

    fn setup_outputs(&mut self, frequency: f64, names: &[String]) -> Reply {
        let rate = self.shared.rate;
        let mut types = Vec::with_capacity(names.len());
        let mut resolved = Vec::with_capacity(names.len());
        let mut ok = !names.is_empty();
        for n in names {
            match OutVar::resolve(n) {
                Some((v, t)) => {
                    types.push(t.name().to_string());
                    resolved.push((v, t));
                }
                None => {
                    types.push("NOT_FOUND".into());
                    ok = false;
                }
            }
        }
        if !(frequency.is_finite() && frequency > 0.0 && frequency <= rate)
            || self.outputs.len() >= 255
        {
            ok = false;
        }
        if !ok {
            return Reply::SetupOutputs {
                recipe_id: 0,
                types,
            };
        }
        let id = (self.outputs.len() + 1) as u8;
        let every = (rate / frequency).round().max(1.0) as u64;
        self.outputs.push(OutRecipe {
            id,
            every,
            vars: resolved,
        });
        Reply::SetupOutputs {
            recipe_id: id,
            types,
        }
    }

    fn setup_inputs(&mut self, names: &[String]) -> Reply {
        let owners = self
            .shared
            .input_owners
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        let mut types = Vec::with_capacity(names.len());
        let mut tys = Vec::with_capacity(names.len());
        let mut ok = !names.is_empty();
        for n in names {
            match vars::inputs().get(n) {
                None => {
                    types.push("NOT_FOUND".to_string());
                    ok = false;
                }
                Some(_) if owners.get(n).is_some_and(|&o| o != self.id) => {
                    types.push("IN_USE".to_string());
                    ok = false;
                }
                Some(t) => {
                    types.push(t.name().to_string());
                    tys.push(t);
                }
            }
        }
        drop(owners);
        if !ok || self.inputs.len() >= 255 {
            return Reply::SetupInputs {
                recipe_id: 0,
                types,
            };
        }
        let mut owners = self
            .shared
            .input_owners
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        for n in names {
            owners.insert(n.clone(), self.id);
        }
        drop(owners);
        let id = (self.inputs.len() + 1) as u8;
        self.inputs.push(InRecipe {
            id,
            names: names.to_vec(),
            types: tys,
        });
        Reply::SetupInputs {
            recipe_id: id,
            types,
        }
    }

    fn apply(&mut self, d: &DataPackage) -> Result<(), ProtocolError> {
        let r = self
            .inputs
            .iter()
            .find(|r| r.id == d.recipe_id)
            .ok_or(ProtocolError::UnknownRecipe(d.recipe_id))?;
        let values = decode_values(&r.types, &d.payload)?;
        self.shared.ctl().write_inputs(&r.names, &values);
        Ok(())
    }

    async fn publish(
        &mut self,
        s: &Snapshot,
        w: &mut PackageWriter<tokio::net::tcp::OwnedWriteHalf>,
    ) -> Result<(), Error> {
        // Read the data faults now, not when the snapshot was taken: a gap injected while
        // snapshots wait in the broadcast queue suppresses them too.
        let (gap_until, every) = {
            let c = self.shared.ctl();
            (c.data.gap_until, c.data.every.max(1))
        };
        if s.time < gap_until || !s.tick.is_multiple_of(every) {
            return Ok(());
        }
        // One write per cycle for all due recipes, encoded into a reused buffer.
        self.buf.clear();
        for r in &self.outputs {
            if !s.tick.is_multiple_of(r.every) {
                continue;
            }
            encode_data_into(
                r.id,
                r.vars.iter().map(|&(v, t)| s.value(v, t)),
                &mut self.buf,
            )?;
        }
        if !self.buf.is_empty() {
            let b = std::mem::take(&mut self.buf);
            let r = w.write_bytes(&b).await;
            self.buf = b;
            r?;
        }
        Ok(())
    }
}

fn text(lvl: u8, msg: &str) -> Reply {
    let mut m = msg.to_string();
    m.truncate(250);
    Reply::TextMessage(TextMessage {
        message: m,
        source: "URControl".into(),
        level: lvl,
    })
}
