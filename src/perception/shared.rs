//! Models loaded once per process and file version: while a file keeps its size and
//! modification time, every call returns the same loaded model (a robot that rescans rows
//! does not reload or re-optimise a network each time); a changed file is loaded again and
//! replaces the old entry.
//!
//! May depend on: (inside perception) error.

use std::any::{Any, TypeId};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::SystemTime;

use super::error::PerceptionError;

type Version = (u64, Option<SystemTime>);
type Entry = (Version, Arc<dyn Any + Send + Sync>);
type Cache = Mutex<HashMap<(TypeId, PathBuf), Entry>>;

/// The model of type `T` at `path`, loaded by `load` once per process and file version.
///
/// ```
/// use shelfbot::perception::shared::shared;
/// let dir = tempfile::tempdir().unwrap();
/// let p = dir.path().join("m.txt");
/// std::fs::write(&p, "hello").unwrap();
/// let read = |p: &std::path::Path| {
///     std::fs::read_to_string(p).map_err(|e| shelfbot::perception::PerceptionError::io(p, e))
/// };
/// let a = shared(&p, read).unwrap();
/// let b = shared(&p, read).unwrap();
/// assert!(std::sync::Arc::ptr_eq(&a, &b));
/// assert_eq!(a.as_str(), "hello");
/// ```
pub fn shared<T: Send + Sync + 'static>(
    path: &Path,
    load: impl FnOnce(&Path) -> Result<T, PerceptionError>,
) -> Result<Arc<T>, PerceptionError> {
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let meta = std::fs::metadata(path).map_err(|e| PerceptionError::io(path, e))?;
    let version = (meta.len(), meta.modified().ok());
    let cache = CACHE.get_or_init(Default::default);
    // a poisoned lock only means another thread panicked while inserting; the map is still
    // whole
    let lock = || cache.lock().unwrap_or_else(|p| p.into_inner());
    let key = (TypeId::of::<T>(), path.to_path_buf());
    if let Some((v, d)) = lock().get(&key)
        && *v == version
        && let Ok(t) = Arc::clone(d).downcast::<T>()
    {
        return Ok(t);
    }
    let d = Arc::new(load(path)?);
    let any: Arc<dyn Any + Send + Sync> = d.clone();
    lock().insert(key, (version, any));
    Ok(d)
}
