//! RTDE packages (protocol version 2): framing and every message type, both directions.
//!
//! A package is `uint16 size` (big-endian, including the 3-byte header), `uint8 type`, then
//! the payload. The same type byte carries a different payload from client to controller
//! ([`Request`]) than back ([`Reply`]), so each direction has its own enum; both are encoded
//! and decoded here, by the native client and by `mock-ur` alike. Decoding is total: any byte
//! string gives a package or a [`ProtocolError`], never a panic.

use super::ProtocolError;

/// Header length: size (2) + type (1).
pub const HEADER_LEN: usize = 3;
/// The protocol version this implementation speaks.
pub const PROTOCOL_VERSION: u16 = 2;

/// Package type bytes.
pub mod kind {
    /// `V`: request protocol version.
    pub const REQUEST_PROTOCOL_VERSION: u8 = b'V';
    /// `v`: get URControl version.
    pub const GET_URCONTROL_VERSION: u8 = b'v';
    /// `M`: text message.
    pub const TEXT_MESSAGE: u8 = b'M';
    /// `U`: data package.
    pub const DATA_PACKAGE: u8 = b'U';
    /// `O`: control package setup outputs.
    pub const SETUP_OUTPUTS: u8 = b'O';
    /// `I`: control package setup inputs.
    pub const SETUP_INPUTS: u8 = b'I';
    /// `S`: control package start.
    pub const START: u8 = b'S';
    /// `P`: control package pause.
    pub const PAUSE: u8 = b'P';
}

/// Text message severity (protocol v2 `warning_level`).
pub mod level {
    /// Exception.
    pub const EXCEPTION: u8 = 0;
    /// Error.
    pub const ERROR: u8 = 1;
    /// Warning.
    pub const WARNING: u8 = 2;
    /// Info.
    pub const INFO: u8 = 3;
}

/// A package from client to controller.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// `V`: `uint16 version`.
    RequestProtocolVersion {
        /// Requested version.
        version: u16,
    },
    /// `v`: empty.
    GetUrControlVersion,
    /// `M`: a text message for the controller log.
    TextMessage(TextMessage),
    /// `O`: `double frequency` + comma-separated names (a trailing comma is allowed).
    SetupOutputs {
        /// Output frequency (Hz).
        frequency: f64,
        /// Variable names.
        names: Vec<String>,
    },
    /// `I`: comma-separated names.
    SetupInputs {
        /// Variable names.
        names: Vec<String>,
    },
    /// `S`: empty.
    Start,
    /// `P`: empty.
    Pause,
    /// `U`: `uint8 recipe_id` + fields.
    Data(DataPackage),
}

/// A package from controller to client.
#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    /// `V`: `uint8 accepted`.
    ProtocolVersion {
        /// Whether the version was accepted.
        accepted: bool,
    },
    /// `v`: four `uint32`.
    UrControlVersion {
        /// Major.
        major: u32,
        /// Minor.
        minor: u32,
        /// Bugfix.
        bugfix: u32,
        /// Build.
        build: u32,
    },
    /// `M`.
    TextMessage(TextMessage),
    /// `O`: `uint8 recipe_id` + comma-separated types (`NOT_FOUND` for unknown names).
    SetupOutputs {
        /// Recipe id (0 when the setup failed).
        recipe_id: u8,
        /// One type name per requested variable.
        types: Vec<String>,
    },
    /// `I`: `uint8 recipe_id` + comma-separated types (`NOT_FOUND`, `IN_USE`).
    SetupInputs {
        /// Recipe id (0 when the setup failed).
        recipe_id: u8,
        /// One type name per requested variable.
        types: Vec<String>,
    },
    /// `S`: `uint8 accepted`.
    Start {
        /// Whether synchronisation started.
        accepted: bool,
    },
    /// `P`: `uint8 accepted`.
    Pause {
        /// Whether synchronisation paused.
        accepted: bool,
    },
    /// `U`: `uint8 recipe_id` + fields.
    Data(DataPackage),
}

/// A text message (protocol v2 layout: length-prefixed message and source, then a level).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TextMessage {
    /// The message.
    pub message: String,
    /// Who sent it.
    pub source: String,
    /// Severity, see [`level`].
    pub level: u8,
}

/// A data package: recipe id and raw fields (decode them with the recipe's types,
/// [`super::value::decode_values`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DataPackage {
    /// Recipe id.
    pub recipe_id: u8,
    /// Encoded fields.
    pub payload: Vec<u8>,
}

/// Whether `buf` starts with a whole package: `Ok(Some(len))` if so, `Ok(None)` if more bytes
/// are needed, an error if the header is impossible. Allocates nothing.
pub fn check(buf: &[u8]) -> Result<Option<usize>, ProtocolError> {
    let Some(h) = buf.get(..HEADER_LEN) else {
        return Ok(None);
    };
    let size = usize::from(u16::from_be_bytes([h[0], h[1]]));
    if size < HEADER_LEN {
        return Err(ProtocolError::BadSize { size });
    }
    Ok((buf.len() >= size).then_some(size))
}

/// Appends one whole data package (header, recipe id, `values` encoded) to `out`, reusing its
/// capacity: the controller's per-cycle path allocates nothing once `out` has grown. On an
/// error (more than 65535 bytes) `out` is left as it was.
///
/// ```
/// use shelfbot::drivers::rtde::package::{data_fields, encode_data_into, DataPackage, Reply};
/// use shelfbot::drivers::rtde::value::Value;
/// let mut out = Vec::new();
/// encode_data_into(2, [Value::I32(7), Value::Double(0.5)], &mut out).unwrap();
/// let want = Reply::Data(DataPackage { recipe_id: 2, payload: [7i32.to_be_bytes().as_slice(), &0.5f64.to_be_bytes()].concat() });
/// assert_eq!(out, want.encode().unwrap());
/// assert_eq!(data_fields(&out).unwrap(), Some((2, &out[4..])));
/// ```
pub fn encode_data_into(
    recipe_id: u8,
    values: impl IntoIterator<Item = super::value::Value>,
    out: &mut Vec<u8>,
) -> Result<(), ProtocolError> {
    let at = out.len();
    out.extend_from_slice(&[0, 0, kind::DATA_PACKAGE, recipe_id]);
    for v in values {
        v.encode(out);
    }
    let size = out.len() - at;
    match u16::try_from(size) {
        Ok(n) => {
            out[at..at + 2].copy_from_slice(&n.to_be_bytes());
            Ok(())
        }
        Err(_) => {
            out.truncate(at);
            Err(ProtocolError::TooLong { size })
        }
    }
}

/// The recipe id and the encoded fields of a data package, borrowed from the whole package
/// `pkg` (header included); `Ok(None)` for any other package type. Allocates nothing.
pub fn data_fields(pkg: &[u8]) -> Result<Option<(u8, &[u8])>, ProtocolError> {
    let (k, p) = split(pkg)?;
    if k != kind::DATA_PACKAGE {
        return Ok(None);
    }
    match p.split_first() {
        Some((&id, rest)) => Ok(Some((id, rest))),
        None => Err(ProtocolError::Truncated {
            what: "data package",
            need: 1,
            have: 0,
        }),
    }
}

fn frame(kind: u8, payload: &[u8]) -> Result<Vec<u8>, ProtocolError> {
    let size = HEADER_LEN + payload.len();
    let size16 = u16::try_from(size).map_err(|_| ProtocolError::TooLong { size })?;
    let mut out = Vec::with_capacity(size);
    out.extend_from_slice(&size16.to_be_bytes());
    out.push(kind);
    out.extend_from_slice(payload);
    Ok(out)
}

/// Splits a whole package into type byte and payload, checking the size field.
fn split(pkg: &[u8]) -> Result<(u8, &[u8]), ProtocolError> {
    match check(pkg)? {
        Some(n) if n == pkg.len() => Ok((pkg[2], &pkg[HEADER_LEN..])),
        Some(n) => Err(ProtocolError::TrailingBytes { n: pkg.len() - n }),
        None => Err(ProtocolError::Truncated {
            what: "package",
            need: declared(pkg),
            have: pkg.len(),
        }),
    }
}

fn declared(pkg: &[u8]) -> usize {
    match pkg {
        [a, b, ..] => usize::from(u16::from_be_bytes([*a, *b])),
        _ => HEADER_LEN,
    }
}

fn names_payload(names: &[String]) -> Result<Vec<u8>, ProtocolError> {
    let mut s = String::new();
    for (i, n) in names.iter().enumerate() {
        if n.is_empty() || n.contains(',') {
            return Err(ProtocolError::BadName(n.clone()));
        }
        if i > 0 {
            s.push(',');
        }
        s.push_str(n);
    }
    Ok(s.into_bytes())
}

/// Parses a comma-separated list; empty entries (a trailing comma, as ur_rtde sends) are
/// dropped.
fn parse_names(b: &[u8]) -> Result<Vec<String>, ProtocolError> {
    let s = std::str::from_utf8(b).map_err(|_| ProtocolError::BadUtf8)?;
    Ok(s.split(',')
        .map(str::trim)
        .filter(|n| !n.is_empty())
        .map(str::to_string)
        .collect())
}

fn exact<const N: usize>(what: &'static str, b: &[u8]) -> Result<[u8; N], ProtocolError> {
    if b.len() < N {
        return Err(ProtocolError::Truncated {
            what,
            need: N,
            have: b.len(),
        });
    }
    if b.len() > N {
        return Err(ProtocolError::TrailingBytes { n: b.len() - N });
    }
    let mut a = [0u8; N];
    a.copy_from_slice(b);
    Ok(a)
}

fn empty(b: &[u8]) -> Result<(), ProtocolError> {
    if b.is_empty() {
        Ok(())
    } else {
        Err(ProtocolError::TrailingBytes { n: b.len() })
    }
}

fn bool_byte(b: &[u8]) -> Result<bool, ProtocolError> {
    match exact::<1>("accepted flag", b)?[0] {
        0 => Ok(false),
        1 => Ok(true),
        o => Err(ProtocolError::BadBool(o)),
    }
}

impl TextMessage {
    fn encode(&self) -> Result<Vec<u8>, ProtocolError> {
        let m = self.message.as_bytes();
        let s = self.source.as_bytes();
        let ml = u8::try_from(m.len()).map_err(|_| ProtocolError::TooLong { size: m.len() })?;
        let sl = u8::try_from(s.len()).map_err(|_| ProtocolError::TooLong { size: s.len() })?;
        let mut out = Vec::with_capacity(m.len() + s.len() + 3);
        out.push(ml);
        out.extend_from_slice(m);
        out.push(sl);
        out.extend_from_slice(s);
        out.push(self.level);
        Ok(out)
    }

    fn decode(b: &[u8]) -> Result<Self, ProtocolError> {
        let trunc = |have| ProtocolError::Truncated {
            what: "text message",
            need: 3,
            have,
        };
        let (&ml, rest) = b.split_first().ok_or(trunc(0))?;
        let ml = usize::from(ml);
        let m = rest.get(..ml).ok_or(trunc(b.len()))?;
        let rest = &rest[ml..];
        let (&sl, rest) = rest.split_first().ok_or(trunc(b.len()))?;
        let sl = usize::from(sl);
        let s = rest.get(..sl).ok_or(trunc(b.len()))?;
        let rest = &rest[sl..];
        let level = exact::<1>("text message level", rest)?[0];
        Ok(Self {
            message: String::from_utf8(m.to_vec()).map_err(|_| ProtocolError::BadUtf8)?,
            source: String::from_utf8(s.to_vec()).map_err(|_| ProtocolError::BadUtf8)?,
            level,
        })
    }
}

impl DataPackage {
    fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(1 + self.payload.len());
        out.push(self.recipe_id);
        out.extend_from_slice(&self.payload);
        out
    }

    fn decode(b: &[u8]) -> Result<Self, ProtocolError> {
        let (&recipe_id, rest) = b.split_first().ok_or(ProtocolError::Truncated {
            what: "data package",
            need: 1,
            have: 0,
        })?;
        Ok(Self {
            recipe_id,
            payload: rest.to_vec(),
        })
    }
}

impl Request {
    /// Encodes a whole package (header included).
    pub fn encode(&self) -> Result<Vec<u8>, ProtocolError> {
        match self {
            Self::RequestProtocolVersion { version } => {
                frame(kind::REQUEST_PROTOCOL_VERSION, &version.to_be_bytes())
            }
            Self::GetUrControlVersion => frame(kind::GET_URCONTROL_VERSION, &[]),
            Self::TextMessage(m) => frame(kind::TEXT_MESSAGE, &m.encode()?),
            Self::SetupOutputs { frequency, names } => {
                let mut p = frequency.to_be_bytes().to_vec();
                p.extend_from_slice(&names_payload(names)?);
                frame(kind::SETUP_OUTPUTS, &p)
            }
            Self::SetupInputs { names } => frame(kind::SETUP_INPUTS, &names_payload(names)?),
            Self::Start => frame(kind::START, &[]),
            Self::Pause => frame(kind::PAUSE, &[]),
            Self::Data(d) => frame(kind::DATA_PACKAGE, &d.encode()),
        }
    }

    /// Decodes one whole package (exactly `pkg`, header included).
    pub fn decode(pkg: &[u8]) -> Result<Self, ProtocolError> {
        let (k, p) = split(pkg)?;
        Ok(match k {
            kind::REQUEST_PROTOCOL_VERSION => Self::RequestProtocolVersion {
                version: u16::from_be_bytes(exact("protocol version", p)?),
            },
            kind::GET_URCONTROL_VERSION => {
                empty(p)?;
                Self::GetUrControlVersion
            }
            kind::TEXT_MESSAGE => Self::TextMessage(TextMessage::decode(p)?),
            kind::SETUP_OUTPUTS => {
                let f = p.get(..8).ok_or(ProtocolError::Truncated {
                    what: "output frequency",
                    need: 8,
                    have: p.len(),
                })?;
                let frequency = f64::from_be_bytes(exact("output frequency", f)?);
                Self::SetupOutputs {
                    frequency,
                    names: parse_names(&p[8..])?,
                }
            }
            kind::SETUP_INPUTS => Self::SetupInputs {
                names: parse_names(p)?,
            },
            kind::START => {
                empty(p)?;
                Self::Start
            }
            kind::PAUSE => {
                empty(p)?;
                Self::Pause
            }
            kind::DATA_PACKAGE => Self::Data(DataPackage::decode(p)?),
            other => return Err(ProtocolError::UnknownType(other)),
        })
    }
}

impl Reply {
    /// Encodes a whole package (header included).
    pub fn encode(&self) -> Result<Vec<u8>, ProtocolError> {
        match self {
            Self::ProtocolVersion { accepted } => {
                frame(kind::REQUEST_PROTOCOL_VERSION, &[u8::from(*accepted)])
            }
            Self::UrControlVersion {
                major,
                minor,
                bugfix,
                build,
            } => {
                let mut p = Vec::with_capacity(16);
                for v in [major, minor, bugfix, build] {
                    p.extend_from_slice(&v.to_be_bytes());
                }
                frame(kind::GET_URCONTROL_VERSION, &p)
            }
            Self::TextMessage(m) => frame(kind::TEXT_MESSAGE, &m.encode()?),
            Self::SetupOutputs { recipe_id, types } | Self::SetupInputs { recipe_id, types } => {
                let mut p = vec![*recipe_id];
                p.extend_from_slice(types.join(",").as_bytes());
                let k = if matches!(self, Self::SetupOutputs { .. }) {
                    kind::SETUP_OUTPUTS
                } else {
                    kind::SETUP_INPUTS
                };
                frame(k, &p)
            }
            Self::Start { accepted } => frame(kind::START, &[u8::from(*accepted)]),
            Self::Pause { accepted } => frame(kind::PAUSE, &[u8::from(*accepted)]),
            Self::Data(d) => frame(kind::DATA_PACKAGE, &d.encode()),
        }
    }

    /// Decodes one whole package (exactly `pkg`, header included).
    pub fn decode(pkg: &[u8]) -> Result<Self, ProtocolError> {
        let (k, p) = split(pkg)?;
        Ok(match k {
            kind::REQUEST_PROTOCOL_VERSION => Self::ProtocolVersion {
                accepted: bool_byte(p)?,
            },
            kind::GET_URCONTROL_VERSION => {
                let b: [u8; 16] = exact("controller version", p)?;
                let u = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
                Self::UrControlVersion {
                    major: u(0),
                    minor: u(4),
                    bugfix: u(8),
                    build: u(12),
                }
            }
            kind::TEXT_MESSAGE => Self::TextMessage(TextMessage::decode(p)?),
            kind::SETUP_OUTPUTS | kind::SETUP_INPUTS => {
                let (&recipe_id, rest) = p.split_first().ok_or(ProtocolError::Truncated {
                    what: "setup reply",
                    need: 1,
                    have: 0,
                })?;
                let types = parse_names(rest)?;
                if k == kind::SETUP_OUTPUTS {
                    Self::SetupOutputs { recipe_id, types }
                } else {
                    Self::SetupInputs { recipe_id, types }
                }
            }
            kind::START => Self::Start {
                accepted: bool_byte(p)?,
            },
            kind::PAUSE => Self::Pause {
                accepted: bool_byte(p)?,
            },
            kind::DATA_PACKAGE => Self::Data(DataPackage::decode(p)?),
            other => return Err(ProtocolError::UnknownType(other)),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_into_appends_and_refuses_oversize_without_a_trace() {
        use super::super::value::Value;
        let mut out = b"xy".to_vec();
        encode_data_into(3, [Value::U8(9), Value::Bool(true)], &mut out).unwrap();
        assert_eq!(out, [b'x', b'y', 0, 6, b'U', 3, 9, 1]);
        assert_eq!(data_fields(&out[2..]).unwrap(), Some((3, &[9u8, 1][..])));
        let before = out.clone();
        let big = std::iter::repeat_n(Value::Vector6d([0.0; 6]), 1400);
        assert!(matches!(
            encode_data_into(1, big, &mut out),
            Err(ProtocolError::TooLong { .. })
        ));
        assert_eq!(out, before);
        assert_eq!(
            data_fields(&Request::Start.encode().unwrap()).unwrap(),
            None
        );
        assert!(data_fields(&[0, 3, b'U']).is_err());
        assert!(data_fields(&[0, 9, b'U', 1]).is_err());
    }

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    fn requests() -> Vec<Request> {
        vec![
            Request::RequestProtocolVersion { version: 2 },
            Request::GetUrControlVersion,
            Request::TextMessage(TextMessage {
                message: "hi".into(),
                source: "shelfbot".into(),
                level: level::INFO,
            }),
            Request::SetupOutputs {
                frequency: 500.0,
                names: names(&["timestamp", "actual_q"]),
            },
            Request::SetupInputs {
                names: names(&["input_int_register_0"]),
            },
            Request::Start,
            Request::Pause,
            Request::Data(DataPackage {
                recipe_id: 3,
                payload: vec![0, 0, 0, 7],
            }),
        ]
    }

    fn replies() -> Vec<Reply> {
        vec![
            Reply::ProtocolVersion { accepted: true },
            Reply::UrControlVersion {
                major: 5,
                minor: 11,
                bugfix: 1,
                build: 108318,
            },
            Reply::TextMessage(TextMessage {
                message: "x".into(),
                source: "URControl".into(),
                level: level::ERROR,
            }),
            Reply::SetupOutputs {
                recipe_id: 1,
                types: names(&["DOUBLE", "VECTOR6D"]),
            },
            Reply::SetupInputs {
                recipe_id: 2,
                types: names(&["INT32", "IN_USE"]),
            },
            Reply::Start { accepted: true },
            Reply::Pause { accepted: false },
            Reply::Data(DataPackage {
                recipe_id: 1,
                payload: vec![1, 2, 3],
            }),
        ]
    }

    #[test]
    fn requests_round_trip() {
        for r in requests() {
            let b = r.encode().unwrap();
            assert_eq!(check(&b).unwrap(), Some(b.len()));
            assert_eq!(Request::decode(&b).unwrap(), r, "{b:?}");
        }
    }

    #[test]
    fn replies_round_trip() {
        for r in replies() {
            let b = r.encode().unwrap();
            assert_eq!(Reply::decode(&b).unwrap(), r, "{b:?}");
        }
    }

    #[test]
    fn exact_bytes_of_known_packages() {
        assert_eq!(
            Request::RequestProtocolVersion { version: 2 }
                .encode()
                .unwrap(),
            [0, 5, b'V', 0, 2]
        );
        assert_eq!(Request::Start.encode().unwrap(), [0, 3, b'S']);
        let o = Request::SetupOutputs {
            frequency: 1.0,
            names: names(&["a", "b"]),
        }
        .encode()
        .unwrap();
        assert_eq!(
            o,
            [0, 14, b'O', 0x3f, 0xf0, 0, 0, 0, 0, 0, 0, b'a', b',', b'b']
        );
    }

    #[test]
    fn trailing_comma_is_accepted() {
        let mut p = 500f64.to_be_bytes().to_vec();
        p.extend_from_slice(b"timestamp,actual_q,");
        let pkg = frame(kind::SETUP_OUTPUTS, &p).unwrap();
        assert_eq!(
            Request::decode(&pkg).unwrap(),
            Request::SetupOutputs {
                frequency: 500.0,
                names: names(&["timestamp", "actual_q"])
            }
        );
    }

    #[test]
    fn framing_errors() {
        assert_eq!(check(&[0]).unwrap(), None);
        assert_eq!(check(&[0, 5, b'V', 0]).unwrap(), None);
        assert!(matches!(
            check(&[0, 2, b'V']),
            Err(ProtocolError::BadSize { size: 2 })
        ));
        assert!(matches!(
            Request::decode(&[0, 3, b'Z']),
            Err(ProtocolError::UnknownType(b'Z'))
        ));
        assert!(matches!(
            Request::decode(&[0, 4, b'S', 0]),
            Err(ProtocolError::TrailingBytes { n: 1 })
        ));
        assert!(matches!(
            Request::decode(&[0, 4, b'V', 0]),
            Err(ProtocolError::Truncated { .. })
        ));
        assert!(matches!(
            Reply::decode(&[0, 4, b'S', 9]),
            Err(ProtocolError::BadBool(9))
        ));
        assert!(matches!(
            Request::decode(&[0, 6, b'V', 0, 2]),
            Err(ProtocolError::Truncated { .. })
        ));
        let long = Request::SetupInputs {
            names: vec!["x".repeat(70_000)],
        };
        assert!(matches!(long.encode(), Err(ProtocolError::TooLong { .. })));
        assert!(matches!(
            Request::SetupInputs {
                names: names(&["a,b"])
            }
            .encode(),
            Err(ProtocolError::BadName(_))
        ));
    }

    #[test]
    fn no_byte_string_panics() {
        // Deterministic exhaustive-ish sweep over short strings (the fuzz target goes further).
        let mut seed = 0x1234_5678_u64;
        for len in 0..40usize {
            for _ in 0..300 {
                let mut b = Vec::with_capacity(len);
                for _ in 0..len {
                    seed ^= seed << 13;
                    seed ^= seed >> 7;
                    seed ^= seed << 17;
                    b.push((seed >> 24) as u8);
                }
                if len >= 3 {
                    b[0] = 0;
                    b[1] = len as u8;
                    b[2] = b"VvMUOISP"[(seed % 8) as usize];
                }
                let _ = check(&b);
                let _ = Request::decode(&b);
                let _ = Reply::decode(&b);
            }
        }
    }
}
