//! Writing outputs: never over an input, never half-written (a temp file
//! beside the output, renamed into place when complete).

use std::io::Write;
use std::path::Path;

use super::read::refuse_overwriting_inputs;
use crate::error::{Error, Result};

/// Write `bytes` to a temporary file beside `path` and rename it into place,
/// so a failed write never leaves a half-written file under the final name.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// `write_atomic` of what `fill` writes, streamed through a buffer (an
/// output as large as the data it encodes is never held twice).
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let tmp = temp_file_beside(path)?;
    let mut w = std::io::BufWriter::new(tmp);
    fill(&mut w)
        .and_then(|()| w.flush())
        .map_err(|e| Error::io(path, e))?;
    let tmp = w
        .into_inner()
        .map_err(|e| Error::io(path, e.into_error()))?;
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

/// A temporary file beside `path` for an output that is renamed into place when
/// complete. tempfile creates 0600 files; outputs are for other users and
/// farm nodes too, so they get the usual 0644 (before the umask).
/// Created in the output's own folder, so the final rename stays on one
/// file system and is atomic.
pub fn temp_file_beside(path: &Path) -> Result<tempfile::NamedTempFile> {
    refuse_overwriting_inputs(path)?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut b = tempfile::Builder::new();
    b.prefix(".murk-").suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o644));
    }
    b.tempfile_in(dir).map_err(|e| Error::io(path, e))
}

/// Refuse writing `out` when it is one of `inputs` (the same file by
/// canonical path, or by device and inode through another name), or any
/// file read so far (the assets of an already loaded scene).
pub fn refuse_overwrite(out: &Path, inputs: &[&Path]) -> Result<()> {
    let Ok(o) = std::fs::metadata(out) else {
        return Ok(()); // a new file overwrites nothing
    };
    refuse_overwriting_inputs(out)?;
    for i in inputs {
        let same = match (out.canonicalize(), i.canonicalize()) {
            (Ok(a), Ok(b)) if a == b => true,
            _ => same_inode(&o, i),
        };
        if same {
            return Err(Error::invalid(
                out,
                "output",
                format!("is the input {}; write elsewhere", i.display()),
            ));
        }
    }
    Ok(())
}

#[cfg(unix)]
fn same_inode(o: &std::fs::Metadata, i: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(i).is_ok_and(|m| m.dev() == o.dev() && m.ino() == o.ino())
}

#[cfg(not(unix))]
fn same_inode(_: &std::fs::Metadata, _: &Path) -> bool {
    false
}

/// Refuse an output path whose extension is not one of `exts` (lowercase).
pub fn check_extension(out: &Path, exts: &[&str], what: &str) -> Result<()> {
    let ext = super::kind::extension(out);
    if exts.contains(&ext.as_str()) {
        return Ok(());
    }
    let want: Vec<String> = exts.iter().map(|e| format!(".{e}")).collect();
    Err(Error::invalid(
        out,
        "output",
        format!("{what} writes {}, not {:?}", want.join(" or "), ext),
    ))
}

/// Fail before rendering when the output folder does not exist.
pub fn check_output_dir(out: &std::path::Path) -> Result<()> {
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => std::path::Path::new("."),
    };
    if !dir.is_dir() {
        return Err(Error::io(
            out,
            std::io::Error::new(std::io::ErrorKind::NotFound, "output folder does not exist"),
        ));
    }
    Ok(())
}
