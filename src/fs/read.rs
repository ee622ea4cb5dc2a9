//! Reading inputs: regular files only (never a FIFO or a device such as
//! /dev/zero), of a size checked before reading, each remembered so no
//! output may replace it.

use std::io::Read;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The size of `path`, refused unless it is a regular file (after symlinks).
/// Every input murk reads passes here, so it is remembered as one no output
/// may replace (`refuse_overwriting_inputs`).
pub fn regular_file(path: &Path) -> Result<u64> {
    let m = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !m.is_file() {
        let what = if m.is_dir() {
            "a folder"
        } else {
            "not a regular file (a device, FIFO or socket)"
        };
        return Err(Error::invalid(path, "file", format!("is {what}")));
    }
    if !GUARD_INPUTS.load(std::sync::atomic::Ordering::Relaxed) {
        return Ok(m.len());
    }
    let id = (file_id(&m), path.canonicalize().ok());
    let mut read = INPUTS.lock().unwrap_or_else(|e| e.into_inner());
    if !read.iter().any(|(i, _)| *i == id.0 && id.0.is_some()) {
        read.push((id.0, path.to_path_buf()));
        if let Some(c) = id.1 {
            read.push((None, c));
        }
    }
    Ok(m.len())
}

/// Set by the CLI (one command per process); a library caller choosing its
/// own paths may read a file and later rewrite it.
static GUARD_INPUTS: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// From now on, remember every input read and refuse outputs over them.
pub fn guard_inputs() {
    GUARD_INPUTS.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// Files read by this process: (device, inode) where known, and the path.
type Inputs = Vec<(Option<(u64, u64)>, PathBuf)>;
static INPUTS: std::sync::Mutex<Inputs> = std::sync::Mutex::new(Vec::new());

/// (device, inode) of a file, where the platform has them.
#[cfg(unix)]
pub(crate) fn file_id(m: &std::fs::Metadata) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    Some((m.dev(), m.ino()))
}

#[cfg(not(unix))]
pub(crate) fn file_id(_: &std::fs::Metadata) -> Option<(u64, u64)> {
    None
}

/// Refuse writing `out` over any file this process has read (the top-level
/// input or an asset it names: a mesh, a grid, a layer), by inode or by
/// canonical path. Every output's temp file is made through here, so no
/// command can replace its own input, whatever the path spelling.
pub fn refuse_overwriting_inputs(out: &Path) -> Result<()> {
    let Ok(o) = std::fs::metadata(out) else {
        return Ok(()); // a new file overwrites nothing
    };
    let (oid, ocanon) = (file_id(&o), out.canonicalize().ok());
    let read = INPUTS.lock().unwrap_or_else(|e| e.into_inner());
    let hit = read.iter().find(|(id, p)| {
        (id.is_some() && *id == oid) || (id.is_none() && Some(p) == ocanon.as_ref())
    });
    match hit {
        Some((_, p)) => Err(Error::invalid(
            out,
            "output",
            format!("is the input {}; write elsewhere", p.display()),
        )),
        None => Ok(()),
    }
}

/// Open a regular file for streaming.
pub fn open(path: &Path) -> Result<std::fs::File> {
    regular_file(path)?;
    std::fs::File::open(path).map_err(|e| Error::io(path, e))
}

/// Read a regular file whole, refusing one over `cap` bytes before reading.
pub fn read_capped(path: &Path, cap: u64) -> Result<Vec<u8>> {
    let len = regular_file(path)?;
    if len > cap {
        return Err(Error::invalid(
            path,
            "file",
            format!("is {len} bytes, more than the {cap} murk reads whole"),
        ));
    }
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut bytes = Vec::with_capacity(len as usize);
    // `take`: a file growing while read still stops at the cap.
    f.take(cap)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    Ok(bytes)
}

/// A text input read whole (capped at `limits::MAX_TEXT_BYTES`).
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = read_capped(path, crate::limits::MAX_TEXT_BYTES)?;
    String::from_utf8(bytes).map_err(|e| {
        Error::invalid(
            path,
            "file",
            format!("is not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
        )
    })
}

/// Fold a referenced file's bytes into the scene hash.
pub fn hash_file(hash: &mut u64, path: &Path) -> Result<()> {
    read_hashed(hash, path).map(|_| ())
}

/// Read a referenced file once: its bytes, folded into the scene hash too.
pub fn read_hashed(hash: &mut u64, path: &Path) -> Result<Vec<u8>> {
    let bytes = read_capped(path, crate::limits::MAX_BINARY_BYTES)?;
    *hash = crate::scene::fnv1a(*hash, &bytes);
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn special_and_oversized_files_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a.raw"), b"x").unwrap();
        assert!(regular_file(Path::new("/dev/zero")).is_err());
        assert!(read_capped(&dir.path().join("a.raw"), 0).is_err());
    }
}
