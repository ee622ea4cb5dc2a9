//! UsdGeomImageable's rules for what renders, applied over the top-down
//! traversal (which already leaves out inactive prims, prototypes and
//! abstract classes, and enters instanceable prims as instance proxies):
//! - `visibility = "invisible"` hides the prim and its whole subtree
//!   (`inherited`, the fallback, shows what the parent shows);
//! - `purpose` is the prim's own when authored, else its parent's (it is
//!   inherited); `default` and `render` render, `proxy` and `guide` do not,
//!   as a final-frame render delegate's render tags select.

use std::collections::HashMap;

use super::read::Reader;
use crate::error::Result;

/// What the traversal has seen so far.
#[derive(Default)]
pub struct Imageable {
    /// Roots of invisible subtrees.
    hidden: Vec<String>,
    /// The computed purpose of every prim seen whose purpose is not default.
    purposes: HashMap<String, String>,
}

fn parent(p: &str) -> &str {
    match p.rfind('/') {
        Some(0) | None => "/",
        Some(i) => &p[..i],
    }
}

impl Imageable {
    /// Whether prim `p` renders (prims come parents first).
    pub fn renders(&mut self, r: &Reader, p: &str) -> Result<bool> {
        let under = |h: &String| p.starts_with(h.as_str()) && p[h.len()..].starts_with('/');
        if self.hidden.iter().any(under) {
            return Ok(false);
        }
        if r.token(p, "visibility")?.as_deref() == Some("invisible") {
            self.hidden.push(p.to_string());
            return Ok(false);
        }
        let purpose = match r.token(p, "purpose")? {
            Some(own) => own,
            None => self
                .purposes
                .get(parent(p))
                .cloned()
                .unwrap_or_else(|| "default".into()),
        };
        let renders = matches!(purpose.as_str(), "default" | "render");
        if purpose != "default" {
            self.purposes.insert(p.to_string(), purpose);
        }
        Ok(renders)
    }
}
