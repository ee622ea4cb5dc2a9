//! Grids kept across the frames of one `murk render --frames` process: a
//! grid whose file did not change between frames (same canonical path,
//! grid name, size, modification time and inode) is decoded once. Off
//! unless a frame range turns it on, so a single render reads exactly as
//! before. The scene hash still covers every frame's files: the hash of a
//! file is memoised by the same key and the hash state it started from
//! (FNV-1a is sequential, so that pair fixes the result).
//!
//! Between frames `retain_used` drops what the last frame did not read: the
//! cache holds one frame's grids, never the sequence's.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::error::Result;
use crate::import::grid_read::GridRead;
use crate::volume::SparseVec3Grid;

/// A file as it is now: its grids are the same while this is.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct FileKey {
    path: PathBuf,
    len: u64,
    modified: Option<std::time::SystemTime>,
    inode: Option<(u64, u64)>,
}

impl FileKey {
    /// None when the file cannot be looked at (then nothing is cached and
    /// the reader reports the problem).
    pub fn of(path: &Path) -> Option<FileKey> {
        let path = path.canonicalize().ok()?;
        let m = std::fs::metadata(&path).ok()?;
        Some(FileKey {
            len: m.len(),
            modified: m.modified().ok(),
            inode: crate::fs::read::file_id(&m),
            path,
        })
    }
}

#[derive(Clone)]
enum Entry {
    Float(GridRead),
    Vec3(SparseVec3Grid),
    Hash(u64),
}

/// What a key names: a float or vec3 grid (by requested name) or a hash
/// from a start state.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
enum What {
    Float(Option<String>),
    Vec3(Option<String>),
    Hash(u64),
}

#[derive(Default)]
struct Cache {
    on: bool,
    entries: HashMap<(FileKey, What), (Entry, bool)>,
    stats: CacheStats,
}

/// Grids decoded and reused since the cache was turned on (`--stats`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CacheStats {
    pub loaded: u64,
    pub reused: u64,
}

static CACHE: Mutex<Option<Cache>> = Mutex::new(None);

fn with<T>(f: impl FnOnce(&mut Cache) -> T) -> T {
    let mut g = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    f(g.get_or_insert_with(Cache::default))
}

/// Turn the cache on (a frame range) or off (and empty it).
pub fn enable(on: bool) {
    with(|c| {
        c.on = on;
        if !on {
            c.entries.clear();
        }
    });
}

pub fn stats() -> CacheStats {
    with(|c| c.stats)
}

/// Forget every entry the frame since the last call did not use.
pub fn retain_used() {
    with(|c| {
        c.entries.retain(|_, (_, used)| *used);
        for (_, used) in c.entries.values_mut() {
            *used = false;
        }
    });
}

fn lookup(key: &(FileKey, What)) -> Option<Entry> {
    with(|c| {
        let (e, used) = c.entries.get_mut(key)?;
        *used = true;
        Some(e.clone())
    })
}

fn store(key: (FileKey, What), e: Entry) {
    with(|c| {
        c.entries.insert(key, (e, true));
    })
}

fn key(path: &Path, what: What) -> Option<(FileKey, What)> {
    if !with(|c| c.on) {
        return None;
    }
    Some((FileKey::of(path)?, what))
}

/// `load` the grid `what` names from `path`, or the same grid decoded
/// earlier in this frame range (`wrap`/`unwrap` between it and an entry).
fn grid<T: Clone>(
    path: &Path,
    what: What,
    wrap: fn(T) -> Entry,
    unwrap: fn(Entry) -> Option<T>,
    load: impl FnOnce() -> Result<T>,
) -> Result<T> {
    let Some(k) = key(path, what) else {
        return load();
    };
    if let Some(g) = lookup(&k).and_then(unwrap) {
        with(|c| c.stats.reused += 1);
        return Ok(g);
    }
    let g = load()?;
    with(|c| c.stats.loaded += 1);
    store(k, wrap(g.clone()));
    Ok(g)
}

/// `load` the float grid `name` of `path` (with its name and provenance),
/// or the same grid decoded earlier in this frame range.
pub fn density(
    path: &Path,
    name: Option<&str>,
    load: impl FnOnce() -> Result<GridRead>,
) -> Result<GridRead> {
    let unwrap = |e| match e {
        Entry::Float(g) => Some(g),
        _ => None,
    };
    let what = What::Float(name.map(str::to_string));
    grid(path, what, Entry::Float, unwrap, load)
}

/// As `density`, for a vec3 grid.
pub fn vec3_grid(
    path: &Path,
    name: Option<&str>,
    load: impl FnOnce() -> Result<SparseVec3Grid>,
) -> Result<SparseVec3Grid> {
    let unwrap = |e| match e {
        Entry::Vec3(g) => Some(g),
        _ => None,
    };
    let what = What::Vec3(name.map(str::to_string));
    grid(path, what, Entry::Vec3, unwrap, load)
}

/// Fold `path`'s bytes into `hash` with `fold`, or the state the same
/// file gave from the same start before.
pub fn hashed(
    path: &Path,
    hash: &mut u64,
    fold: impl FnOnce(&mut u64) -> Result<()>,
) -> Result<()> {
    let Some(k) = key(path, What::Hash(*hash)) else {
        return fold(hash);
    };
    if let Some(Entry::Hash(h)) = lookup(&k) {
        *hash = h;
        return Ok(());
    }
    fold(hash)?;
    store(k, Entry::Hash(*hash));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::sparse::SparseGridBuilder;

    fn grid(v: f32) -> GridRead {
        let mut b = SparseGridBuilder::new();
        b.set([0, 0, 0], v);
        GridRead {
            grid: b.build(glam::Affine3A::IDENTITY),
            name: "density".into(),
            provenance: Default::default(),
        }
    }

    /// One test owns the process-wide cache (the other tests of the crate
    /// never turn it on).
    #[test]
    fn same_file_decodes_once_and_a_changed_one_again() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.vdb"), dir.path().join("b.vdb"));
        std::fs::write(&a, b"aaaa").unwrap();
        std::fs::write(&b, b"bbbb").unwrap();
        let loads = std::cell::Cell::new(0);
        let get = |p: &Path, v: f32| {
            density(p, Some("density"), || {
                loads.set(loads.get() + 1);
                Ok(grid(v))
            })
            .unwrap()
            .grid
        };
        // Off: every call loads.
        get(&a, 1.0);
        get(&a, 1.0);
        assert_eq!(loads.get(), 2);
        enable(true);
        let before = stats();
        assert_eq!(get(&a, 1.0).voxel(0, 0, 0), 1.0);
        assert_eq!(get(&a, 2.0).voxel(0, 0, 0), 1.0, "the cached grid");
        get(&b, 3.0);
        assert_eq!(loads.get(), 4);
        let s = stats();
        assert_eq!((s.loaded - before.loaded, s.reused - before.reused), (2, 1));
        // Another grid name of the same file is another entry.
        density(&a, Some("heat"), || Ok(grid(5.0))).unwrap();
        // A frame that reads only `a`: `b` is forgotten.
        retain_used();
        get(&a, 1.0);
        retain_used();
        get(&b, 3.0);
        assert_eq!(loads.get(), 5);
        // A rewritten file (new size) is read again.
        std::fs::write(&a, b"aaaaaaaa").unwrap();
        assert_eq!(get(&a, 7.0).voxel(0, 0, 0), 7.0);
        // Hashes: memoised per start state.
        let folds = std::cell::Cell::new(0);
        let fold = |h: &mut u64| {
            folds.set(folds.get() + 1);
            *h = h.wrapping_mul(31).wrapping_add(7);
            Ok(())
        };
        let (mut h1, mut h2, mut h3) = (1u64, 1u64, 2u64);
        hashed(&a, &mut h1, fold).unwrap();
        hashed(&a, &mut h2, fold).unwrap();
        hashed(&a, &mut h3, fold).unwrap();
        assert_eq!((h1, h2, folds.get()), (38, 38, 2));
        assert_eq!(h3, 69);
        enable(false);
        get(&a, 8.0);
        assert_eq!(loads.get(), 7);
    }
}
