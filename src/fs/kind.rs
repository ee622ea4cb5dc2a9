//! What a file is, by its extension (any case): the one place that maps
//! `.vdb`, `.usdz`, `.toml` … to a kind, so every command dispatches alike.

use std::path::Path;

/// The flavour of a USD stage, as its extension names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UsdFormat {
    /// `.usd`: either encoding, told by its first bytes.
    Usd,
    /// `.usda`: text.
    Usda,
    /// `.usdc`: crate (binary).
    Usdc,
    /// `.usdz`: a zip package.
    Usdz,
}

/// A file's kind, from its extension.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FileKind {
    /// OpenVDB `.vdb`.
    Vdb,
    /// NanoVDB `.nvdb`.
    NanoVdb,
    /// A raw `f32` voxel dump `.raw` (with a `.raw.json` sidecar).
    Raw,
    /// glTF text `.gltf`.
    Gltf,
    /// glTF binary `.glb`.
    Glb,
    /// Wavefront `.obj`.
    Obj,
    /// A USD stage.
    Usd(UsdFormat),
    /// A murk scene file `.toml`.
    Toml,
    /// OpenEXR `.exr`.
    Exr,
    /// Anything else: its lowercase extension ("" for none).
    Other(String),
}

impl FileKind {
    /// The kind of `path`, by its extension (any case).
    pub fn of(path: &Path) -> FileKind {
        let ext = extension(path);
        match ext.as_str() {
            "vdb" => FileKind::Vdb,
            "nvdb" => FileKind::NanoVdb,
            "raw" => FileKind::Raw,
            "gltf" => FileKind::Gltf,
            "glb" => FileKind::Glb,
            "obj" => FileKind::Obj,
            "usd" => FileKind::Usd(UsdFormat::Usd),
            "usda" => FileKind::Usd(UsdFormat::Usda),
            "usdc" => FileKind::Usd(UsdFormat::Usdc),
            "usdz" => FileKind::Usd(UsdFormat::Usdz),
            "toml" => FileKind::Toml,
            "exr" => FileKind::Exr,
            _ => FileKind::Other(ext),
        }
    }

    /// The lowercase extension this kind is read from (what messages name).
    pub fn extension(&self) -> &str {
        match self {
            FileKind::Vdb => "vdb",
            FileKind::NanoVdb => "nvdb",
            FileKind::Raw => "raw",
            FileKind::Gltf => "gltf",
            FileKind::Glb => "glb",
            FileKind::Obj => "obj",
            FileKind::Usd(UsdFormat::Usd) => "usd",
            FileKind::Usd(UsdFormat::Usda) => "usda",
            FileKind::Usd(UsdFormat::Usdc) => "usdc",
            FileKind::Usd(UsdFormat::Usdz) => "usdz",
            FileKind::Toml => "toml",
            FileKind::Exr => "exr",
            FileKind::Other(e) => e,
        }
    }

    /// `.usd`, `.usda`, `.usdc` or `.usdz`.
    pub fn is_usd(&self) -> bool {
        matches!(self, FileKind::Usd(_))
    }

    /// A grid file: `.vdb` or `.nvdb`.
    pub fn is_grid(&self) -> bool {
        matches!(self, FileKind::Vdb | FileKind::NanoVdb)
    }

    /// A glTF file, text or binary.
    pub fn is_gltf(&self) -> bool {
        matches!(self, FileKind::Gltf | FileKind::Glb)
    }
}

/// The lowercase extension of `path` ("" for none).
pub fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_by_extension_in_any_case() {
        assert_eq!(FileKind::of(Path::new("a/b.VDB")), FileKind::Vdb);
        assert_eq!(FileKind::of(Path::new("x.nvdb")), FileKind::NanoVdb);
        assert_eq!(
            FileKind::of(Path::new("s.UsdZ")),
            FileKind::Usd(UsdFormat::Usdz)
        );
        assert_eq!(
            FileKind::of(Path::new("noext")),
            FileKind::Other(String::new())
        );
        let k = FileKind::of(Path::new("m.Ply"));
        assert_eq!((k.extension(), k.is_usd()), ("ply", false));
        for e in [
            "vdb", "nvdb", "raw", "gltf", "glb", "obj", "usd", "usda", "usdc", "usdz", "toml",
            "exr",
        ] {
            let p = format!("f.{e}");
            let k = FileKind::of(Path::new(&p));
            assert!(!matches!(k, FileKind::Other(_)), "{e}");
            assert_eq!(k.extension(), e);
        }
    }
}
