//! The typed blackboard, keys, and node ports with `{key}` remapping.

use super::BtError;
use std::any::Any;
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::fmt;
use std::marker::PhantomData;
use std::rc::Rc;

/// A value that can live on the blackboard or be written literally in an XML port.
///
/// Types that have no text form use the default `from_port_str`, which refuses.
///
/// ```
/// use shelfbot::skills::bt::PortType;
/// assert_eq!(u32::from_port_str("7"), Ok(7));
/// assert_eq!(bool::from_port_str("true"), Ok(true));
/// #[derive(Clone)] struct Pose;
/// impl PortType for Pose {}
/// assert!(Pose::from_port_str("x").is_err());
/// ```
pub trait PortType: Clone + 'static {
    /// Parses the XML text form.
    fn from_port_str(s: &str) -> Result<Self, String> {
        let _ = s;
        Err("this type has no text form".into())
    }
}

macro_rules! port_from_str {
    ($($t:ty),*) => {$(
        impl PortType for $t {
            fn from_port_str(s: &str) -> Result<Self, String> {
                s.trim().parse::<$t>().map_err(|e| e.to_string())
            }
        }
    )*};
}
port_from_str!(i32, i64, u32, u64, usize, f32, f64);

impl PortType for bool {
    fn from_port_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "true" | "True" | "TRUE" | "1" => Ok(true),
            "false" | "False" | "FALSE" | "0" => Ok(false),
            other => Err(format!("`{other}` is not a boolean")),
        }
    }
}

impl PortType for std::time::Duration {
    /// Whole milliseconds (BT.CPP's `msec` ports).
    fn from_port_str(s: &str) -> Result<Self, String> {
        s.trim()
            .parse::<u64>()
            .map(std::time::Duration::from_millis)
            .map_err(|e| format!("milliseconds: {e}"))
    }
}

impl PortType for String {
    fn from_port_str(s: &str) -> Result<Self, String> {
        Ok(s.to_string())
    }
}

impl<T: PortType> PortType for Vec<T> {
    /// `;`-separated, as in BT.CPP.
    fn from_port_str(s: &str) -> Result<Self, String> {
        if s.trim().is_empty() {
            return Ok(Vec::new());
        }
        s.split(';').map(T::from_port_str).collect()
    }
}

impl<T: PortType> PortType for Option<T> {}

/// A typed blackboard key.
///
/// ```
/// use shelfbot::skills::bt::{Blackboard, Key};
/// const GOAL: Key<String> = Key::new("goal");
/// let bb = Blackboard::new();
/// bb.set(&GOAL, "aisle-3".to_string());
/// assert_eq!(bb.get(&GOAL).unwrap(), "aisle-3");
/// ```
pub struct Key<T> {
    name: &'static str,
    _t: PhantomData<fn() -> T>,
}

impl<T> Key<T> {
    /// A key named `name`.
    pub const fn new(name: &'static str) -> Self {
        Key {
            name,
            _t: PhantomData,
        }
    }
    /// The key's name.
    pub fn name(&self) -> &'static str {
        self.name
    }
}

impl<T> Clone for Key<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Key<T> {}

impl<T> fmt::Debug for Key<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Key({})", self.name)
    }
}

struct Entry {
    value: Box<dyn Any>,
    type_name: &'static str,
    /// The text form, for entries written from XML literals (converted on first typed read).
    text: Option<String>,
}

struct Inner {
    entries: RefCell<BTreeMap<String, Entry>>,
    parent: Option<Blackboard>,
    /// Local key → parent key (`{key}` remapping of a SubTree).
    remap: BTreeMap<String, String>,
    autoremap: bool,
}

/// A scoped key-value store shared by the nodes of one tree. A SubTree gets a child
/// blackboard whose remapped keys (and, with `_autoremap`, all keys) live in the parent.
///
/// ```
/// use shelfbot::skills::bt::Blackboard;
/// let parent = Blackboard::new();
/// parent.set_named("target", 4u32);
/// let child = parent.child([("item".to_string(), "target".to_string())].into(), false);
/// assert_eq!(child.get_named::<u32>("item").unwrap(), 4);
/// child.set_named("item", 5u32);
/// assert_eq!(parent.get_named::<u32>("target").unwrap(), 5);
/// ```
#[derive(Clone)]
pub struct Blackboard(Rc<Inner>);

impl Default for Blackboard {
    fn default() -> Self {
        Self::new()
    }
}

impl fmt::Debug for Blackboard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let keys: Vec<String> = self.0.entries.borrow().keys().cloned().collect();
        f.debug_struct("Blackboard")
            .field("keys", &keys)
            .field("remap", &self.0.remap)
            .finish()
    }
}

impl Blackboard {
    /// An empty root blackboard.
    pub fn new() -> Self {
        Blackboard(Rc::new(Inner {
            entries: RefCell::new(BTreeMap::new()),
            parent: None,
            remap: BTreeMap::new(),
            autoremap: false,
        }))
    }

    /// A child scope: keys in `remap` (local → parent) resolve in this blackboard's scope;
    /// with `autoremap` every key not set locally does too.
    pub fn child(&self, remap: BTreeMap<String, String>, autoremap: bool) -> Blackboard {
        Blackboard(Rc::new(Inner {
            entries: RefCell::new(BTreeMap::new()),
            parent: Some(self.clone()),
            remap,
            autoremap,
        }))
    }

    /// Where `key` lives: (blackboard, key name there).
    fn resolve(&self, key: &str) -> (Blackboard, String) {
        let mut bb = self.clone();
        let mut k = key.to_string();
        loop {
            let next = {
                let inner = &bb.0;
                match (&inner.parent, inner.remap.get(&k)) {
                    (Some(p), Some(pk)) => Some((p.clone(), pk.clone())),
                    (Some(p), None)
                        if inner.autoremap && !inner.entries.borrow().contains_key(&k) =>
                    {
                        Some((p.clone(), k.clone()))
                    }
                    _ => None,
                }
            };
            match next {
                Some((p, pk)) => {
                    bb = p;
                    k = pk;
                }
                None => return (bb, k),
            }
        }
    }

    /// Sets a typed key.
    pub fn set<T: PortType>(&self, key: &Key<T>, value: T) {
        self.set_named(key.name, value)
    }

    /// Reads a typed key.
    pub fn get<T: PortType>(&self, key: &Key<T>) -> Result<T, BtError> {
        self.get_named(key.name)
    }

    /// Sets a key by name.
    pub fn set_named<T: PortType>(&self, key: &str, value: T) {
        let (bb, k) = self.resolve(key);
        bb.0.entries.borrow_mut().insert(
            k,
            Entry {
                value: Box::new(value),
                type_name: std::any::type_name::<T>(),
                text: None,
            },
        );
    }

    /// Stores a text value (an XML literal) that typed reads convert with
    /// [`PortType::from_port_str`].
    pub fn set_text(&self, key: &str, text: &str) {
        let (bb, k) = self.resolve(key);
        bb.0.entries.borrow_mut().insert(
            k,
            Entry {
                value: Box::new(text.to_string()),
                type_name: std::any::type_name::<String>(),
                text: Some(text.to_string()),
            },
        );
    }

    /// Reads a key by name, as `T`.
    pub fn get_named<T: PortType>(&self, key: &str) -> Result<T, BtError> {
        let (bb, k) = self.resolve(key);
        let entries = bb.0.entries.borrow();
        let entry = entries
            .get(&k)
            .ok_or_else(|| BtError::MissingKey(key.to_string()))?;
        if let Some(v) = entry.value.downcast_ref::<T>() {
            return Ok(v.clone());
        }
        if let Some(text) = &entry.text {
            return T::from_port_str(text).map_err(|reason| BtError::BadPort {
                port: key.to_string(),
                value: text.clone(),
                ty: std::any::type_name::<T>(),
                reason,
            });
        }
        Err(BtError::KeyType {
            key: key.to_string(),
            expected: std::any::type_name::<T>(),
            found: entry.type_name,
        })
    }

    /// Whether `key` is set (in its resolved scope).
    pub fn contains(&self, key: &str) -> bool {
        let (bb, k) = self.resolve(key);

        bb.0.entries.borrow().contains_key(&k)
    }

    /// Removes `key`; returns whether it was set.
    pub fn remove(&self, key: &str) -> bool {
        let (bb, k) = self.resolve(key);

        bb.0.entries.borrow_mut().remove(&k).is_some()
    }

    /// The keys set locally in this scope, sorted.
    pub fn keys(&self) -> Vec<String> {
        self.0.entries.borrow().keys().cloned().collect()
    }
}

/// The ports of one node instance: raw attribute values (`literal` or `{key}`) and the
/// blackboard that `{key}` values refer to.
///
/// ```
/// use shelfbot::skills::bt::{Blackboard, Ports};
/// let bb = Blackboard::new();
/// bb.set_named("n", 3u32);
/// let ports = Ports::new([("count".into(), "{n}".into()), ("speed".into(), "0.5".into())].into(), bb.clone());
/// assert_eq!(ports.get::<u32>("count").unwrap(), 3);
/// assert_eq!(ports.get::<f64>("speed").unwrap(), 0.5);
/// ports.set("count", 9u32).unwrap();
/// assert_eq!(bb.get_named::<u32>("n").unwrap(), 9);
/// ```
#[derive(Clone, Debug, Default)]
pub struct Ports {
    raw: BTreeMap<String, String>,
    bb: Blackboard,
}

/// `{key}` → `Some(key)`; `{=}` → the port name itself.
fn key_of<'a>(port: &'a str, raw: &'a str) -> Option<&'a str> {
    let t = raw.trim();
    let inner = t.strip_prefix('{')?.strip_suffix('}')?;
    if inner == "=" {
        Some(port)
    } else {
        Some(inner)
    }
}

impl Ports {
    /// Ports over raw attribute values and a blackboard.
    pub fn new(raw: BTreeMap<String, String>, bb: Blackboard) -> Self {
        Ports { raw, bb }
    }

    /// The blackboard `{key}` ports refer to.
    pub fn blackboard(&self) -> &Blackboard {
        &self.bb
    }

    /// The raw attribute text of a port.
    pub fn raw(&self, port: &str) -> Option<&str> {
        self.raw.get(port).map(String::as_str)
    }

    /// The port names, sorted.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.raw.keys().map(String::as_str)
    }

    /// Reads an input port: a `{key}` is looked up on the blackboard, anything else is parsed.
    pub fn get<T: PortType>(&self, port: &str) -> Result<T, BtError> {
        let raw = self
            .raw
            .get(port)
            .ok_or_else(|| BtError::MissingPort(port.to_string()))?;
        self.value_of(port, raw)
    }

    /// Reads an input port, or `default` when the port is absent.
    pub fn get_or<T: PortType>(&self, port: &str, default: T) -> Result<T, BtError> {
        match self.raw.get(port) {
            None => Ok(default),
            Some(raw) => self.value_of(port, raw),
        }
    }

    fn value_of<T: PortType>(&self, port: &str, raw: &str) -> Result<T, BtError> {
        match key_of(port, raw) {
            Some(key) => self.bb.get_named(key),
            None => T::from_port_str(raw).map_err(|reason| BtError::BadPort {
                port: port.to_string(),
                value: raw.to_string(),
                ty: std::any::type_name::<T>(),
                reason,
            }),
        }
    }

    /// Writes an output port; its value must be a `{key}`.
    pub fn set<T: PortType>(&self, port: &str, value: T) -> Result<(), BtError> {
        let raw = self
            .raw
            .get(port)
            .ok_or_else(|| BtError::MissingPort(port.to_string()))?;
        let key = key_of(port, raw).ok_or_else(|| BtError::BadPort {
            port: port.to_string(),
            value: raw.clone(),
            ty: std::any::type_name::<T>(),
            reason: "an output port must name a blackboard key as {key}".into(),
        })?;
        self.bb.set_named(key, value);
        Ok(())
    }

    /// Evaluates a boolean expression used by `_skipIf`: `true`/`false`, `{key}` or `!{key}`.
    pub fn eval_bool(&self, raw: &str) -> Result<bool, BtError> {
        let t = raw.trim();
        if let Some(rest) = t.strip_prefix('!') {
            return self.eval_bool(rest).map(|b| !b);
        }
        self.value_of("_skipIf", t)
    }
}
