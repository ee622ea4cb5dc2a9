//! The resolver the stage is composed with: openusd's default resolver,
//! except that every layer it opens (the root, sublayers, references,
//! payloads, clips) must be a regular file inside the asset root, so a
//! composition arc can neither read outside the root nor block on a FIFO
//! or /dev/zero (docs/user/cli.md#inputs-outputs-and-limits).

use std::io;
use std::path::Path;
use std::time::SystemTime;

use openusd::ar::{self, Asset, AssetInfo, DefaultResolver, ResolvedPath, Resolver};

use crate::import::assets::AssetRoot;

pub struct RootedResolver {
    inner: DefaultResolver,
    root: AssetRoot,
}

impl RootedResolver {
    pub fn new(root: AssetRoot) -> RootedResolver {
        RootedResolver {
            inner: DefaultResolver::new(),
            root,
        }
    }

    /// The refusal of the file holding `resolved` (a package's own file for
    /// `pkg.usdz[inner]`), if any, as one line naming the layer.
    fn refusal(&self, resolved: &str) -> Option<String> {
        let file = match ar::split_package_relative_path_outer(resolved) {
            Some((package, _)) if ar::is_package_relative_path(resolved) => package,
            _ => resolved.to_string(),
        };
        let checked = self
            .root
            .resolve(Path::new(""), Path::new(&file), Path::new(""), "layer")
            .and_then(|p| crate::fs::regular_file(&p));
        match checked {
            Err(e) => Some(format!("@{file}@: {e}")),
            Ok(len) if len > crate::limits::MAX_BINARY_BYTES => Some(format!(
                "@{file}@ is {len} bytes, more than the {} murk reads",
                crate::limits::MAX_BINARY_BYTES
            )),
            Ok(_) => None,
        }
    }
}

impl Resolver for RootedResolver {
    fn create_identifier(&self, asset_path: &str, anchor: Option<&ResolvedPath>) -> String {
        self.inner.create_identifier(asset_path, anchor)
    }

    fn resolve(&self, asset_path: &str) -> Option<ResolvedPath> {
        // The default resolver opens a package to look inside it: check the
        // package first, so a FIFO named x.usdz cannot block here.
        if ar::is_package_relative_path(asset_path) && self.refusal(asset_path).is_some() {
            return None;
        }
        self.inner.resolve(asset_path)
    }

    fn resolve_for_new_asset(&self, asset_path: &str) -> Option<ResolvedPath> {
        self.inner.resolve_for_new_asset(asset_path)
    }

    fn open_asset(&self, resolved_path: &ResolvedPath) -> io::Result<Box<dyn Asset>> {
        if let Some(why) = self.refusal(&resolved_path.to_string_lossy()) {
            return Err(io::Error::other(why));
        }
        self.inner.open_asset(resolved_path)
    }

    fn get_extension<'a>(&self, asset_path: &'a str) -> &'a str {
        self.inner.get_extension(asset_path)
    }

    fn get_asset_info(&self, asset_path: &str, resolved_path: &ResolvedPath) -> AssetInfo {
        self.inner.get_asset_info(asset_path, resolved_path)
    }

    fn get_modification_timestamp(
        &self,
        asset_path: &str,
        resolved_path: &ResolvedPath,
    ) -> Option<SystemTime> {
        self.inner
            .get_modification_timestamp(asset_path, resolved_path)
    }

    fn identity(&self) -> String {
        self.inner.identity()
    }
}
