//! Errors of the behaviour-tree engine.

use std::fmt;

/// A position in a tree's XML text (1-based line and column) with the source name.
///
/// ```
/// use shelfbot::skills::bt::Location;
/// let l = Location { source: "t.xml".into(), line: 3, column: 7 };
/// assert_eq!(l.to_string(), "t.xml:3:7");
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Location {
    /// File name or other label of the XML text.
    pub source: String,
    /// 1-based line.
    pub line: u32,
    /// 1-based column.
    pub column: u32,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.source, self.line, self.column)
    }
}

/// Everything that can go wrong loading, building or ticking a tree.
#[derive(Debug, thiserror::Error)]
pub enum BtError {
    /// The XML text is not well-formed.
    #[error("{at}: malformed XML: {message}")]
    Xml {
        /// Where.
        at: Location,
        /// What the XML parser said.
        message: String,
    },
    /// The XML is well-formed but not a valid BT.CPP v4 tree.
    #[error("{at}: {message}")]
    Invalid {
        /// Where.
        at: Location,
        /// What is wrong.
        message: String,
    },
    /// A node ID that no builder is registered for.
    #[error("{at}: unknown node `{id}`")]
    UnknownNode {
        /// Where.
        at: Location,
        /// The node ID.
        id: String,
    },
    /// A tree ID that was never registered.
    #[error("unknown tree `{0}`")]
    UnknownTree(String),
    /// A port that the node needs is absent.
    #[error("missing port `{0}`")]
    MissingPort(String),
    /// A port value that cannot be converted to the requested type.
    #[error("port `{port}`: cannot read `{value}` as {ty}: {reason}")]
    BadPort {
        /// Port name.
        port: String,
        /// Raw value.
        value: String,
        /// Requested type.
        ty: &'static str,
        /// Why.
        reason: String,
    },
    /// A blackboard entry that is not there.
    #[error("blackboard key `{0}` is not set")]
    MissingKey(String),
    /// A blackboard entry of another type than requested.
    #[error("blackboard key `{key}` holds {found}, not {expected}")]
    KeyType {
        /// The key.
        key: String,
        /// The type requested.
        expected: &'static str,
        /// The type stored.
        found: &'static str,
    },
    /// A broken engine contract (a synchronous node returning RUNNING, two running children
    /// in a reactive node, re-entrant ticks).
    #[error("behaviour-tree logic error: {0}")]
    Logic(String),
    /// A node failed in a way that is not a plain FAILURE (driver error etc.).
    #[error("node `{node}`: {message}")]
    Node {
        /// Node name.
        node: String,
        /// What happened.
        message: String,
    },
}
