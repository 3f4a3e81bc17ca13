//! # rtde: UR's Real-Time Data Exchange, protocol version 2
//!
//! TCP port 30004, big-endian. Layout, one concern per file:
//! - [`value`]: field types (`DOUBLE`, `VECTOR6D`, ...) and values.
//! - [`package`]: framing ([`package::check`]) and every package type, both directions.
//! - [`vars`]: the controller's variable table (outputs and inputs with their types).
//! - [`connection`]: buffered package I/O over a tokio stream (clean EOF vs torn frame).
//!
//! Decoding is pure and total: any byte string gives a value or a [`ProtocolError`].

pub mod client;
pub mod connection;
pub mod package;
pub mod value;
pub mod vars;

/// Why bytes are not a valid RTDE package.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProtocolError {
    /// The header's size field is below the header length.
    #[error("rtde: package size {size} is below the 3-byte header")]
    BadSize {
        /// The size field.
        size: usize,
    },
    /// An encoded package would not fit the 16-bit size field.
    #[error("rtde: package of {size} bytes does not fit a 16-bit size")]
    TooLong {
        /// The size.
        size: usize,
    },
    /// The package type byte is not one of V v M U O I S P.
    #[error("rtde: unknown package type 0x{0:02x}")]
    UnknownType(u8),
    /// Fewer bytes than a field needs.
    #[error("rtde: truncated {what}: need {need} bytes, have {have}")]
    Truncated {
        /// What was being read.
        what: &'static str,
        /// Bytes needed.
        need: usize,
        /// Bytes present.
        have: usize,
    },
    /// Bytes left over after the last field.
    #[error("rtde: {n} trailing bytes")]
    TrailingBytes {
        /// How many.
        n: usize,
    },
    /// A boolean byte that is neither 0 nor 1.
    #[error("rtde: bad boolean byte {0}")]
    BadBool(u8),
    /// Text that is not UTF-8.
    #[error("rtde: text is not UTF-8")]
    BadUtf8,
    /// A variable name that cannot be sent (empty or with a comma).
    #[error("rtde: bad variable name {0:?}")]
    BadName(String),
    /// The peer closed the connection in the middle of a package.
    #[error("rtde: connection closed inside a package")]
    TornFrame,
    /// A reply of the wrong type.
    #[error("rtde: unexpected package: expected {expected}, got {got}")]
    Unexpected {
        /// Expected type.
        expected: &'static str,
        /// What came.
        got: String,
    },
    /// A data package for a recipe that does not exist.
    #[error("rtde: unknown recipe id {0}")]
    UnknownRecipe(u8),
}
