//! Where an input may be read from: for a file another file names (a grid,
//! a mesh, a glTF buffer, an OBJ mtllib), inside the asset root: by default
//! the top-level input's own folder and everything under it, widened with
//! `--asset-root DIR`. Reading itself (regular files, size caps) is `crate::fs`.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
pub use crate::fs::{
    check_extension, guard_inputs, open, read_capped, read_text, refuse_overwrite,
    refuse_overwriting_inputs, regular_file,
};

/// The folders assets may be read from (canonical paths); none: anywhere.
#[derive(Clone, Debug)]
pub struct AssetRoot {
    dirs: Vec<PathBuf>,
}

impl AssetRoot {
    /// No containment (the library's `parse_scene`/`load_scene`, whose
    /// caller chose the files): only URIs and special files are refused.
    pub fn any() -> AssetRoot {
        AssetRoot { dirs: Vec::new() }
    }

    /// The folder `dir` alone.
    pub fn new(dir: &Path) -> Result<AssetRoot> {
        Ok(AssetRoot {
            dirs: vec![canonical_dir(dir)?],
        })
    }

    /// The default root of a top-level input: its own folder and everything
    /// under it (`../`, absolute paths and `file://` elsewhere are refused
    /// unless `--asset-root` widens the root).
    pub fn of_input(input: &Path) -> Result<AssetRoot> {
        Ok(AssetRoot {
            dirs: vec![canonical_dir(parent(input))?],
        })
    }

    /// Also allow assets under `dir` (`--asset-root DIR`).
    pub fn widen(&mut self, dir: &Path) -> Result<()> {
        self.dirs.push(canonical_dir(dir)?);
        Ok(())
    }

    /// The path of an asset `p` named by field `field` of `file`, relative
    /// to `base` when not absolute; refused when it is a URI, does not exist,
    /// is not a regular file or lies (after symlinks) outside the root.
    /// An empty `file` makes the error a setting error, for the caller to
    /// attach its file (`Error::in_file`).
    pub fn resolve(&self, base: &Path, p: &Path, file: &Path, field: &str) -> Result<PathBuf> {
        let err = |msg: String| {
            if file.as_os_str().is_empty() {
                Error::setting(field, msg)
            } else {
                Error::invalid(file, field, msg)
            }
        };
        let text = p.to_string_lossy();
        if text.contains("://") || text.starts_with("file:") {
            return Err(err(format!(
                "{text:?} is a URI; give a path inside the asset root"
            )));
        }
        let joined = if p.is_absolute() {
            p.to_path_buf()
        } else {
            base.join(p)
        };
        let real = joined
            .canonicalize()
            .map_err(|e| err(format!("{}: {e}", joined.display())))?;
        if !self.dirs.is_empty() && !self.dirs.iter().any(|d| real.starts_with(d)) {
            return Err(err(format!(
                "{} is outside the asset root {} (widen it with --asset-root DIR)",
                p.display(),
                self.describe()
            )));
        }
        regular_file(&joined)?;
        Ok(joined)
    }

    fn describe(&self) -> String {
        self.dirs
            .iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

fn parent(p: &Path) -> &Path {
    match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

fn canonical_dir(dir: &Path) -> Result<PathBuf> {
    let d = dir.canonicalize().map_err(|e| Error::io(dir, e))?;
    if !d.is_dir() {
        return Err(Error::invalid(dir, "asset root", "is not a folder"));
    }
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn root_refuses_escapes_and_special_files() {
        let dir = tempfile::tempdir().unwrap();
        let sub = dir.path().join("show");
        std::fs::create_dir(&sub).unwrap();
        std::fs::write(sub.join("a.raw"), b"x").unwrap();
        std::fs::write(dir.path().join("secret"), b"x").unwrap();
        let root = AssetRoot::new(&sub).unwrap();
        let f = sub.join("s.toml");
        assert!(root.resolve(&sub, Path::new("a.raw"), &f, "k").is_ok());
        for bad in [
            "../secret",
            "/etc/passwd",
            "file:///etc/passwd",
            "/dev/zero",
        ] {
            let e = root
                .resolve(&sub, Path::new(bad), &f, "volume[0].density.raw")
                .unwrap_err()
                .to_string();
            assert!(e.contains("volume[0].density.raw"), "{bad}: {e}");
        }
        let mut wide = root.clone();
        wide.widen(dir.path()).unwrap();
        assert!(wide.resolve(&sub, Path::new("../secret"), &f, "k").is_ok());
    }
}
