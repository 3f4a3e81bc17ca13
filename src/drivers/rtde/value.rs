//! RTDE data types and values, and the big-endian encoding of a data package's fields.

use super::ProtocolError;
use std::fmt;

/// An RTDE field type, as named in setup replies (`DOUBLE`, `VECTOR6D`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VarType {
    /// `BOOL`: one byte, 0 or 1.
    Bool,
    /// `UINT8`.
    U8,
    /// `UINT32`.
    U32,
    /// `UINT64`.
    U64,
    /// `INT32`.
    I32,
    /// `DOUBLE`.
    Double,
    /// `VECTOR3D`: three doubles.
    Vector3d,
    /// `VECTOR6D`: six doubles.
    Vector6d,
    /// `VECTOR6INT32`.
    Vector6Int32,
    /// `VECTOR6UINT32`.
    Vector6Uint32,
}

impl VarType {
    /// Every type.
    pub const ALL: [VarType; 10] = [
        Self::Bool,
        Self::U8,
        Self::U32,
        Self::U64,
        Self::I32,
        Self::Double,
        Self::Vector3d,
        Self::Vector6d,
        Self::Vector6Int32,
        Self::Vector6Uint32,
    ];

    /// The protocol's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Bool => "BOOL",
            Self::U8 => "UINT8",
            Self::U32 => "UINT32",
            Self::U64 => "UINT64",
            Self::I32 => "INT32",
            Self::Double => "DOUBLE",
            Self::Vector3d => "VECTOR3D",
            Self::Vector6d => "VECTOR6D",
            Self::Vector6Int32 => "VECTOR6INT32",
            Self::Vector6Uint32 => "VECTOR6UINT32",
        }
    }

    /// Parses a protocol name.
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == s)
    }

    /// Encoded size in bytes.
    pub fn size(self) -> usize {
        match self {
            Self::Bool | Self::U8 => 1,
            Self::U32 | Self::I32 => 4,
            Self::U64 | Self::Double => 8,
            Self::Vector3d => 24,
            Self::Vector6d => 48,
            Self::Vector6Int32 | Self::Vector6Uint32 => 24,
        }
    }

    /// The zero value of this type.
    pub fn zero(self) -> Value {
        match self {
            Self::Bool => Value::Bool(false),
            Self::U8 => Value::U8(0),
            Self::U32 => Value::U32(0),
            Self::U64 => Value::U64(0),
            Self::I32 => Value::I32(0),
            Self::Double => Value::Double(0.0),
            Self::Vector3d => Value::Vector3d([0.0; 3]),
            Self::Vector6d => Value::Vector6d([0.0; 6]),
            Self::Vector6Int32 => Value::Vector6Int32([0; 6]),
            Self::Vector6Uint32 => Value::Vector6Uint32([0; 6]),
        }
    }
}

impl fmt::Display for VarType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One field value of a data package.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// `BOOL`.
    Bool(bool),
    /// `UINT8`.
    U8(u8),
    /// `UINT32`.
    U32(u32),
    /// `UINT64`.
    U64(u64),
    /// `INT32`.
    I32(i32),
    /// `DOUBLE`.
    Double(f64),
    /// `VECTOR3D`.
    Vector3d([f64; 3]),
    /// `VECTOR6D`.
    Vector6d([f64; 6]),
    /// `VECTOR6INT32`.
    Vector6Int32([i32; 6]),
    /// `VECTOR6UINT32`.
    Vector6Uint32([u32; 6]),
}

impl Value {
    /// This value's type.
    pub fn var_type(&self) -> VarType {
        match self {
            Self::Bool(_) => VarType::Bool,
            Self::U8(_) => VarType::U8,
            Self::U32(_) => VarType::U32,
            Self::U64(_) => VarType::U64,
            Self::I32(_) => VarType::I32,
            Self::Double(_) => VarType::Double,
            Self::Vector3d(_) => VarType::Vector3d,
            Self::Vector6d(_) => VarType::Vector6d,
            Self::Vector6Int32(_) => VarType::Vector6Int32,
            Self::Vector6Uint32(_) => VarType::Vector6Uint32,
        }
    }

    /// Appends the big-endian encoding.
    pub fn encode(&self, out: &mut Vec<u8>) {
        match self {
            Self::Bool(b) => out.push(u8::from(*b)),
            Self::U8(v) => out.push(*v),
            Self::U32(v) => out.extend_from_slice(&v.to_be_bytes()),
            Self::U64(v) => out.extend_from_slice(&v.to_be_bytes()),
            Self::I32(v) => out.extend_from_slice(&v.to_be_bytes()),
            Self::Double(v) => out.extend_from_slice(&v.to_be_bytes()),
            Self::Vector3d(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Self::Vector6d(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Self::Vector6Int32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Self::Vector6Uint32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
        }
    }

    /// Decodes one value of type `t` from the front of `buf`; returns it and the bytes used.
    pub fn decode(t: VarType, buf: &[u8]) -> Result<(Value, usize), ProtocolError> {
        let n = t.size();
        let b = buf.get(..n).ok_or(ProtocolError::Truncated {
            what: "data field",
            need: n,
            have: buf.len(),
        })?;
        let mut c = Cursor { b, at: 0 };
        let v = match t {
            VarType::Bool => match c.u8() {
                0 => Value::Bool(false),
                1 => Value::Bool(true),
                o => return Err(ProtocolError::BadBool(o)),
            },
            VarType::U8 => Value::U8(c.u8()),
            VarType::U32 => Value::U32(c.u32()),
            VarType::U64 => Value::U64(c.u64()),
            VarType::I32 => Value::I32(c.u32() as i32),
            VarType::Double => Value::Double(c.f64()),
            VarType::Vector3d => Value::Vector3d([c.f64(), c.f64(), c.f64()]),
            VarType::Vector6d => {
                Value::Vector6d([c.f64(), c.f64(), c.f64(), c.f64(), c.f64(), c.f64()])
            }
            VarType::Vector6Int32 => Value::Vector6Int32(std::array::from_fn(|_| c.u32() as i32)),
            VarType::Vector6Uint32 => Value::Vector6Uint32(std::array::from_fn(|_| c.u32())),
        };
        Ok((v, n))
    }

    /// As a double (doubles, integers and bools).
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Self::Double(v) => Some(v),
            Self::I32(v) => Some(v.into()),
            Self::U32(v) => Some(v.into()),
            Self::U8(v) => Some(v.into()),
            Self::U64(v) => Some(v as f64),
            Self::Bool(b) => Some(if b { 1.0 } else { 0.0 }),
            _ => None,
        }
    }

    /// As an i64 (integers and bools).
    pub fn as_i64(&self) -> Option<i64> {
        match *self {
            Self::I32(v) => Some(v.into()),
            Self::U32(v) => Some(v.into()),
            Self::U8(v) => Some(v.into()),
            Self::U64(v) => i64::try_from(v).ok(),
            Self::Bool(b) => Some(b.into()),
            _ => None,
        }
    }

    /// As six doubles.
    pub fn as_vec6(&self) -> Option<[f64; 6]> {
        match *self {
            Self::Vector6d(v) => Some(v),
            _ => None,
        }
    }
}

/// A cursor over a slice whose length was checked beforehand.
struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
}

impl Cursor<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        if let Some(s) = self.b.get(self.at..self.at + N) {
            out.copy_from_slice(s);
        }
        self.at += N;
        out
    }
    fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    fn u32(&mut self) -> u32 {
        u32::from_be_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_be_bytes(self.take())
    }
    fn f64(&mut self) -> f64 {
        f64::from_be_bytes(self.take())
    }
}

/// Encodes the values of a data package (without recipe id).
pub fn encode_values(values: &[Value], out: &mut Vec<u8>) {
    for v in values {
        v.encode(out);
    }
}

/// Decodes a data package's fields by the recipe's types; the payload must be used exactly.
pub fn decode_values(types: &[VarType], payload: &[u8]) -> Result<Vec<Value>, ProtocolError> {
    let mut out = Vec::with_capacity(types.len());
    decode_values_into(types, payload, &mut out)?;
    Ok(out)
}

/// [`decode_values`] into a reused vector (cleared first; a receive loop allocates nothing once
/// it has grown). On an error `out` holds the fields decoded before it.
pub fn decode_values_into(
    types: &[VarType],
    payload: &[u8],
    out: &mut Vec<Value>,
) -> Result<(), ProtocolError> {
    out.clear();
    let mut at = 0;
    for &t in types {
        let rest = payload.get(at..).unwrap_or(&[]);
        let (v, n) = Value::decode(t, rest)?;
        out.push(v);
        at += n;
    }
    if at != payload.len() {
        return Err(ProtocolError::TrailingBytes {
            n: payload.len() - at,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_type_round_trips() {
        let vals = [
            Value::Bool(true),
            Value::U8(200),
            Value::U32(0xdead_beef),
            Value::U64(u64::MAX - 3),
            Value::I32(-42),
            Value::Double(-1.25e-3),
            Value::Vector3d([1.0, -2.0, 3.5]),
            Value::Vector6d([0.1, 0.2, 0.3, 0.4, 0.5, -0.6]),
            Value::Vector6Int32([-1, 2, -3, 4, -5, 6]),
            Value::Vector6Uint32([1, 2, 3, 4, 5, u32::MAX]),
        ];
        let types: Vec<_> = vals.iter().map(Value::var_type).collect();
        let mut buf = Vec::new();
        encode_values(&vals, &mut buf);
        assert_eq!(buf.len(), types.iter().map(|t| t.size()).sum::<usize>());
        assert_eq!(decode_values(&types, &buf).unwrap(), vals);
        for t in VarType::ALL {
            assert_eq!(VarType::from_name(t.name()), Some(t));
        }
    }

    #[test]
    fn big_endian_layout() {
        let mut buf = Vec::new();
        Value::I32(1).encode(&mut buf);
        Value::Double(1.0).encode(&mut buf);
        assert_eq!(buf, [0, 0, 0, 1, 0x3f, 0xf0, 0, 0, 0, 0, 0, 0]);
    }

    #[test]
    fn short_long_and_bad_payloads_are_errors() {
        let t = [VarType::Double, VarType::I32];
        assert!(matches!(
            decode_values(&t, &[0; 11]),
            Err(ProtocolError::Truncated {
                need: 4,
                have: 3,
                ..
            })
        ));
        assert!(matches!(
            decode_values(&t, &[0; 13]),
            Err(ProtocolError::TrailingBytes { n: 1 })
        ));
        assert!(matches!(
            decode_values(&[VarType::Bool], &[2]),
            Err(ProtocolError::BadBool(2))
        ));
    }
}
