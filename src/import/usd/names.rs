//! Names checked before openusd traverses a stage. 0.6's paths go wrong on
//! names that are not identifiers (both found by the fuzz campaign): a prim
//! `def Xform "a}"` recurses until the stack overflows, and an xformOpOrder
//! entry `"xfor}Op:translate"` loops forever looking for its parent. So prim
//! names, property names and xformOpOrder entries are refused first, naming
//! the layer and the prim or property.

use openusd::{sdf, usd};

use crate::error::{Error, Result};
use crate::limits::MAX_USD_DEPTH;

/// Prims visited at most per layer: the walk is bounded like any read.
const MAX_PRIMS: usize = 1 << 24;

/// USD's identifier rule: a letter or `_`, then letters, digits or `_`.
fn is_identifier(name: &str) -> bool {
    let mut c = name.chars();
    c.next().is_some_and(|f| f.is_alphabetic() || f == '_')
        && c.all(|x| x.is_alphanumeric() || x == '_')
}

/// A property name: identifiers joined by `:` (`xformOp:translate`).
fn is_namespaced(name: &str) -> bool {
    name.split(':').all(is_identifier)
}

/// An xformOpOrder entry: an op name, inverted or not, or the reset token.
fn is_xform_op(op: &str) -> bool {
    op == "!resetXformStack!" || is_namespaced(op.strip_prefix("!invert!").unwrap_or(op))
}

/// The properties of prim spec `p` of `layer` and its xformOpOrder entries.
fn check_properties(layer: &openusd::sdf::Layer, id: &str, p: &str) -> Result<()> {
    let bad = |field: String, what: &str| {
        Error::invalid(
            id,
            crate::error::one_line(&field),
            format!("is not a valid {what} (identifiers of letters, digits and _, joined by :)"),
        )
    };
    let props = layer
        .prim(sdf::Path::from(p))
        .and_then(|s| s.property_children())
        .unwrap_or_default();
    for n in &props {
        if !is_namespaced(n.as_str()) {
            return Err(bad(format!("{p}.{}", n.as_str()), "property name"));
        }
    }
    let order = layer.attribute(sdf::Path::from(format!("{p}.xformOpOrder").as_str()));
    if let Some(sdf::Value::TokenVec(ops)) = order.and_then(|a| a.default()) {
        if let Some(op) = ops.iter().find(|o| !is_xform_op(o.as_str())) {
            return Err(bad(
                format!("{p}.xformOpOrder: {:?}", op.as_str()),
                "transform op",
            ));
        }
    }
    Ok(())
}

/// Every prim name, property name and xformOpOrder entry authored in every
/// layer of `stage` is an identifier (namespaced where USD allows).
pub fn check_prim_names(stage: &usd::Stage) -> Result<()> {
    for id in stage.layer_identifiers() {
        let Some(layer) = stage.layer(&id) else {
            continue;
        };
        let mut todo: Vec<(String, usize)> = Vec::new();
        let roots = layer
            .pseudo_root()
            .and_then(|r| r.prim_children())
            .unwrap_or_default();
        let push = |parent: &str,
                    depth: usize,
                    names: Vec<openusd::tf::Token>,
                    todo: &mut Vec<(String, usize)>| {
            if depth > MAX_USD_DEPTH && !names.is_empty() {
                // A text layer stops at the parser's own bound; a binary one here.
                let shown: String = parent.chars().take(60).collect();
                return Err(Error::invalid(
                    &id,
                    "prims",
                    format!(
                        "{}…: prims nest more than {MAX_USD_DEPTH} deep, murk's limit \
                         (limits::MAX_USD_DEPTH)",
                        crate::error::one_line(&shown)
                    ),
                ));
            }
            for n in names {
                if !is_identifier(n.as_str()) {
                    return Err(Error::invalid(
                        &id,
                        format!("{parent}/{}", crate::error::one_line(n.as_str())),
                        "is not a valid prim name (a letter or _, then letters, digits or _)",
                    ));
                }
                todo.push((format!("{parent}/{}", n.as_str()), depth + 1));
            }
            Ok(())
        };
        push("", 0, roots, &mut todo)?;
        let mut seen = 0usize;
        while let Some((p, depth)) = todo.pop() {
            seen += 1;
            if seen > MAX_PRIMS {
                return Err(Error::invalid(
                    &id,
                    "prims",
                    format!("more than {MAX_PRIMS}"),
                ));
            }
            check_properties(&layer, &id, &p)?;
            let kids = layer
                .prim(sdf::Path::from(p.as_str()))
                .and_then(|s| s.prim_children())
                .unwrap_or_default();
            push(&p, depth, kids, &mut todo)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn identifiers() {
        for ok in ["World", "_a1", "ke_y", "é"] {
            assert!(super::is_identifier(ok), "{ok}");
        }
        for bad in ["", "ke}", "1a", "a b", "a/b", "a.b"] {
            assert!(!super::is_identifier(bad), "{bad}");
        }
        for ok in [
            "xformOp:translate",
            "!invert!xformOp:rotateXYZ:pivot",
            "!resetXformStack!",
        ] {
            assert!(super::is_xform_op(ok), "{ok}");
        }
        for bad in ["xfor}Op:translate", "xformOp:", "!invert!", "a::b"] {
            assert!(!super::is_xform_op(bad), "{bad}");
        }
    }
}
