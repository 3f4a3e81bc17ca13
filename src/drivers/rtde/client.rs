//! The client side of one RTDE connection: negotiation, recipe setup, start/pause, with a
//! timeout on every exchange. The high-level interfaces ([`crate::drivers::native`]) build on it.

use super::connection::{PackageReader, PackageWriter};
use super::package::{DataPackage, Reply, Request, PROTOCOL_VERSION};
use super::value::{decode_values, encode_values, Value, VarType};
use super::ProtocolError;
use crate::drivers::net::{connect, timed};
use crate::drivers::Error;
use std::time::Duration;
use tokio::net::tcp::{OwnedReadHalf, OwnedWriteHalf};

/// An output recipe the controller accepted.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputRecipe {
    /// Recipe id.
    pub id: u8,
    /// Variable names.
    pub names: Vec<String>,
    /// Their types.
    pub types: Vec<VarType>,
}

/// An input recipe the controller accepted.
#[derive(Debug, Clone, PartialEq)]
pub struct InputRecipe {
    /// Recipe id.
    pub id: u8,
    /// Variable names.
    pub names: Vec<String>,
    /// Their types.
    pub types: Vec<VarType>,
}

impl InputRecipe {
    /// Encodes a data package for this recipe; `values` must match the types.
    pub fn package(&self, values: &[Value]) -> Result<Vec<u8>, Error> {
        if values.len() != self.types.len()
            || values
                .iter()
                .zip(&self.types)
                .any(|(v, t)| v.var_type() != *t)
        {
            return Err(Error::Protocol(ProtocolError::Unexpected {
                expected: "values matching the input recipe",
                got: format!("{values:?}"),
            }));
        }
        let mut payload = Vec::new();
        encode_values(values, &mut payload);
        Ok(Request::Data(DataPackage {
            recipe_id: self.id,
            payload,
        })
        .encode()?)
    }
}

/// One RTDE connection during setup (before it is split into a reader and a writer).
#[derive(Debug)]
pub struct RtdeConnection {
    reader: PackageReader<OwnedReadHalf>,
    writer: PackageWriter<OwnedWriteHalf>,
    timeout: Duration,
}

impl RtdeConnection {
    /// Connects and negotiates protocol version 2.
    pub async fn connect(addr: &str, timeout: Duration) -> Result<Self, Error> {
        let stream = connect("rtde", addr, timeout).await?;
        let (r, w) = stream.into_split();
        let mut c = Self {
            reader: PackageReader::new(r),
            writer: PackageWriter::new(w),
            timeout,
        };
        match c
            .request(&Request::RequestProtocolVersion {
                version: PROTOCOL_VERSION,
            })
            .await?
        {
            Reply::ProtocolVersion { accepted: true } => Ok(c),
            r => Err(Error::Rejected {
                command: "request protocol version 2".into(),
                reply: format!("{r:?}"),
            }),
        }
    }

    /// Sends a request and reads its one reply.
    pub async fn request(&mut self, req: &Request) -> Result<Reply, Error> {
        let t = self.timeout;
        let (reader, writer) = (&mut self.reader, &mut self.writer);
        timed("rtde request", t, async move {
            writer.write_request(req).await?;
            loop {
                match reader.read_reply().await? {
                    None => {
                        return Err(Error::Disconnected {
                            reason: "controller closed the rtde connection".into(),
                        })
                    }
                    // Data packages of an earlier start may still be in flight after a pause.
                    Some(Reply::Data(_)) => continue,
                    Some(r) => return Ok(r),
                }
            }
        })
        .await
    }

    /// The controller version `(major, minor, bugfix, build)`.
    pub async fn controller_version(&mut self) -> Result<(u32, u32, u32, u32), Error> {
        match self.request(&Request::GetUrControlVersion).await? {
            Reply::UrControlVersion {
                major,
                minor,
                bugfix,
                build,
            } => Ok((major, minor, bugfix, build)),
            r => Err(unexpected("controller version", &r)),
        }
    }

    /// Sets up an output recipe.
    pub async fn setup_outputs(
        &mut self,
        frequency: f64,
        names: &[&str],
    ) -> Result<OutputRecipe, Error> {
        let names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
        match self
            .request(&Request::SetupOutputs {
                frequency,
                names: names.clone(),
            })
            .await?
        {
            Reply::SetupOutputs { recipe_id, types } => {
                let types = parse_types(&names, &types, "setup outputs")?;
                if recipe_id == 0 {
                    return Err(Error::Rejected {
                        command: "setup outputs".into(),
                        reply: format!("recipe id 0 at {frequency} Hz"),
                    });
                }
                Ok(OutputRecipe {
                    id: recipe_id,
                    names,
                    types,
                })
            }
            r => Err(unexpected("setup outputs reply", &r)),
        }
    }

    /// Sets up an input recipe.
    pub async fn setup_inputs(&mut self, names: &[&str]) -> Result<InputRecipe, Error> {
        let names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
        match self
            .request(&Request::SetupInputs {
                names: names.clone(),
            })
            .await?
        {
            Reply::SetupInputs { recipe_id, types } => {
                let types = parse_types(&names, &types, "setup inputs")?;
                if recipe_id == 0 {
                    return Err(Error::Rejected {
                        command: "setup inputs".into(),
                        reply: "recipe id 0".into(),
                    });
                }
                Ok(InputRecipe {
                    id: recipe_id,
                    names,
                    types,
                })
            }
            r => Err(unexpected("setup inputs reply", &r)),
        }
    }

    /// Starts synchronisation.
    pub async fn start(&mut self) -> Result<(), Error> {
        match self.request(&Request::Start).await? {
            Reply::Start { accepted: true } => Ok(()),
            r => Err(Error::Rejected {
                command: "start".into(),
                reply: format!("{r:?}"),
            }),
        }
    }

    /// Pauses synchronisation.
    pub async fn pause(&mut self) -> Result<(), Error> {
        match self.request(&Request::Pause).await? {
            Reply::Pause { accepted: true } => Ok(()),
            r => Err(Error::Rejected {
                command: "pause".into(),
                reply: format!("{r:?}"),
            }),
        }
    }

    /// Splits into the data stream reader and the writer.
    pub fn split(self) -> (PackageReader<OwnedReadHalf>, PackageWriter<OwnedWriteHalf>) {
        (self.reader, self.writer)
    }
}

fn unexpected(expected: &'static str, got: &Reply) -> Error {
    Error::Protocol(ProtocolError::Unexpected {
        expected,
        got: format!("{got:?}"),
    })
}

fn parse_types(names: &[String], types: &[String], what: &str) -> Result<Vec<VarType>, Error> {
    let mut out = Vec::with_capacity(types.len());
    for (i, t) in types.iter().enumerate() {
        match VarType::from_name(t) {
            Some(v) => out.push(v),
            None => {
                let name = names.get(i).map(String::as_str).unwrap_or("?");
                return Err(Error::Rejected {
                    command: what.to_string(),
                    reply: format!("{name}: {t}"),
                });
            }
        }
    }
    if out.len() != names.len() {
        return Err(Error::Rejected {
            command: what.to_string(),
            reply: format!("{} types for {} names", out.len(), names.len()),
        });
    }
    Ok(out)
}

/// Decodes a data package of an output recipe.
pub fn decode_data(recipe: &OutputRecipe, d: &DataPackage) -> Result<Vec<Value>, Error> {
    if d.recipe_id != recipe.id {
        return Err(Error::Protocol(ProtocolError::UnknownRecipe(d.recipe_id)));
    }
    Ok(decode_values(&recipe.types, &d.payload)?)
}
