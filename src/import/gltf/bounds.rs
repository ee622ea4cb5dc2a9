//! Object indices and byte ranges of a glTF, checked on its JSON before the
//! gltf crate sees them. The crate reads an index as `u32` (4294967296
//! wraps to 0: a silent wrong mesh), indexes `accessors` unchecked in its
//! validator (a panic), and reads elements through a stride shorter than
//! the element (a panic); each is refused here, naming the field.
//!
//! What "wraps at 2³²" covers (docs/user/cli.md#gltf-files):
//! - an object index (`accessors`, `bufferViews`, `nodes`, … as glTF's
//!   `glTFid`) must name an existing object; one ≥ 2³² would wrap;
//! - an accessor's `count` must be below 2³² (murk's vertex indices and the
//!   crate's sparse counter are 32-bit);
//! - every byte range (a view's offset + length, an accessor's offset +
//!   (count − 1)·stride + element size, a sparse accessor's indices and
//!   values) is summed in checked 64-bit arithmetic and must end inside
//!   what holds it.
//!
//! glTF 2.0 §3.6.2 (buffers and views) and §3.6.2.4 (data alignment: the
//! columns of a matrix of 1- or 2-byte components start on 4-byte boundaries).

use std::path::Path;

use serde_json::Value;

use crate::error::{Error, Result};

/// Every object index of the document names an existing object.
pub fn check_indices(path: &Path, root: &Value) -> Result<()> {
    let ix = Indices { path, root };
    ix.one(root.get("scene"), "scene".into(), "scenes")?;
    for (i, s) in ix.each("scenes") {
        ix.list(s.get("nodes"), &format!("scenes[{i}].nodes"), "nodes")?;
    }
    for (i, n) in ix.each("nodes") {
        let f = |k: &str| format!("nodes[{i}].{k}");
        ix.list(n.get("children"), &f("children"), "nodes")?;
        for (k, target) in [("mesh", "meshes"), ("camera", "cameras"), ("skin", "skins")] {
            ix.one(n.get(k), f(k), target)?;
        }
        let light = n.pointer("/extensions/KHR_lights_punctual/light");
        let lights = root
            .pointer("/extensions/KHR_lights_punctual/lights")
            .and_then(Value::as_array)
            .map_or(0, Vec::len);
        ix.within(
            light,
            f("extensions.KHR_lights_punctual.light"),
            "KHR_lights_punctual lights",
            lights,
        )?;
    }
    for (i, m) in ix.each("meshes") {
        let prims = m.get("primitives").and_then(Value::as_array);
        for (j, p) in prims.into_iter().flatten().enumerate() {
            let f = format!("meshes[{i}].primitives[{j}]");
            ix.values(p.get("attributes"), &format!("{f}.attributes"), "accessors")?;
            ix.one(p.get("indices"), format!("{f}.indices"), "accessors")?;
            ix.one(p.get("material"), format!("{f}.material"), "materials")?;
            let targets = p.get("targets").and_then(Value::as_array);
            for (t, tv) in targets.into_iter().flatten().enumerate() {
                ix.values(Some(tv), &format!("{f}.targets[{t}]"), "accessors")?;
            }
        }
    }
    for (i, a) in ix.each("accessors") {
        ix.one(
            a.get("bufferView"),
            format!("accessors[{i}].bufferView"),
            "bufferViews",
        )?;
        for part in ["indices", "values"] {
            let v = a.pointer(&format!("/sparse/{part}/bufferView"));
            let f = format!("accessors[{i}].sparse.{part}.bufferView");
            ix.one(v, f, "bufferViews")?;
        }
    }
    for (i, v) in ix.each("bufferViews") {
        ix.one(
            v.get("buffer"),
            format!("bufferViews[{i}].buffer"),
            "buffers",
        )?;
    }
    for (i, im) in ix.each("images") {
        ix.one(
            im.get("bufferView"),
            format!("images[{i}].bufferView"),
            "bufferViews",
        )?;
    }
    for (i, t) in ix.each("textures") {
        ix.one(
            t.get("sampler"),
            format!("textures[{i}].sampler"),
            "samplers",
        )?;
        ix.one(t.get("source"), format!("textures[{i}].source"), "images")?;
    }
    for (i, s) in ix.each("skins") {
        let f = |k: &str| format!("skins[{i}].{k}");
        ix.one(
            s.get("inverseBindMatrices"),
            f("inverseBindMatrices"),
            "accessors",
        )?;
        ix.one(s.get("skeleton"), f("skeleton"), "nodes")?;
        ix.list(s.get("joints"), &f("joints"), "nodes")?;
    }
    for (i, a) in ix.each("animations") {
        let samplers = a.get("samplers").and_then(Value::as_array);
        let n = samplers.map_or(0, Vec::len);
        for (j, s) in samplers.into_iter().flatten().enumerate() {
            for k in ["input", "output"] {
                let f = format!("animations[{i}].samplers[{j}].{k}");
                ix.one(s.get(k), f, "accessors")?;
            }
        }
        let channels = a.get("channels").and_then(Value::as_array);
        for (j, c) in channels.into_iter().flatten().enumerate() {
            let f = format!("animations[{i}].channels[{j}]");
            ix.within(c.get("sampler"), format!("{f}.sampler"), "samplers", n)?;
            ix.one(
                c.pointer("/target/node"),
                format!("{f}.target.node"),
                "nodes",
            )?;
        }
    }
    for (i, m) in ix.each("materials") {
        ix.textures(m, &format!("materials[{i}]"))?;
    }
    Ok(())
}

struct Indices<'a> {
    path: &'a Path,
    root: &'a Value,
}

impl Indices<'_> {
    fn each(&self, key: &str) -> impl Iterator<Item = (usize, &Value)> {
        self.root
            .get(key)
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
            .enumerate()
    }

    fn one(&self, v: Option<&Value>, field: String, target: &str) -> Result<()> {
        let n = self
            .root
            .get(target)
            .and_then(Value::as_array)
            .map_or(0, Vec::len);
        self.within(v, field, target, n)
    }

    /// `v`, when an integer, is below `n` (any other type is serde's error).
    fn within(&self, v: Option<&Value>, field: String, target: &str, n: usize) -> Result<()> {
        let Some(i) = v.and_then(Value::as_u64) else {
            return Ok(());
        };
        if i < n as u64 {
            return Ok(());
        }
        let wrap = if i > u32::MAX as u64 {
            format!(
                "; the gltf crate would read it as {} (it wraps at 2³²)",
                i as u32
            )
        } else {
            String::new()
        };
        Err(Error::invalid(
            self.path,
            field,
            format!("{i} is not an index of {target} (the file has {n}){wrap}"),
        ))
    }

    fn list(&self, v: Option<&Value>, field: &str, target: &str) -> Result<()> {
        let items = v.and_then(Value::as_array);
        for (j, x) in items.into_iter().flatten().enumerate() {
            self.one(Some(x), format!("{field}[{j}]"), target)?;
        }
        Ok(())
    }

    /// The values of an object (a primitive's `attributes`, a morph target).
    fn values(&self, v: Option<&Value>, field: &str, target: &str) -> Result<()> {
        let items = v.and_then(Value::as_object);
        for (k, x) in items.into_iter().flatten() {
            self.one(Some(x), format!("{field}.{k}"), target)?;
        }
        Ok(())
    }

    /// Every texture reference (`…Texture: { index }`) inside a material,
    /// its extensions included; `extras` are the author's, not glTF's.
    fn textures(&self, v: &Value, field: &str) -> Result<()> {
        let Some(map) = v.as_object() else {
            return Ok(());
        };
        for (k, x) in map {
            if k == "extras" {
                continue;
            }
            let f = format!("{field}.{k}");
            if k.ends_with("Texture") {
                self.one(x.get("index"), format!("{f}.index"), "textures")?;
            } else if x.is_object() {
                self.textures(x, &f)?;
            }
        }
        Ok(())
    }
}

/// Bytes of one component of glTF `componentType` (None: not a glTF type,
/// which the crate's validator names).
fn component_bytes(t: u64) -> Option<u64> {
    match t {
        5120 | 5121 => Some(1),
        5122 | 5123 => Some(2),
        5125 | 5126 => Some(4),
        _ => None,
    }
}

/// Bytes of one element of `type` with `c`-byte components (§3.6.2.4).
fn element_bytes(kind: &str, c: u64) -> Option<u64> {
    let column = |rows: u64| (rows * c).next_multiple_of(4);
    Some(match kind {
        "SCALAR" => c,
        "VEC2" => 2 * c,
        "VEC3" => 3 * c,
        "VEC4" => 4 * c,
        "MAT2" => 2 * column(2),
        "MAT3" => 3 * column(3),
        "MAT4" => 4 * column(4),
        _ => return None,
    })
}

fn u64_at(v: &Value, key: &str) -> u64 {
    v.get(key).and_then(Value::as_u64).unwrap_or(0)
}

/// Every buffer view inside its buffer, and every accessor (and sparse
/// part) inside its view, with a stride no shorter than its element; run
/// after `check_indices`, so every index here names an object.
pub fn check_ranges(path: &Path, root: &Value) -> Result<()> {
    let list = |k: &str| root.get(k).and_then(Value::as_array).map_or(&[][..], |v| v);
    let (buffers, views) = (list("buffers"), list("bufferViews"));
    let bad = |field: String, msg: String| Err(Error::invalid(path, field, msg));
    for (i, v) in views.iter().enumerate() {
        let (off, len) = (u64_at(v, "byteOffset"), u64_at(v, "byteLength"));
        let b = u64_at(v, "buffer") as usize;
        let Some(buffer) = buffers.get(b) else {
            continue;
        };
        let blen = u64_at(buffer, "byteLength");
        if off.checked_add(len).is_none_or(|end| end > blen) {
            return bad(
                format!("bufferViews[{i}].byteLength"),
                format!("{len} bytes at offset {off} overrun buffers[{b}] (byteLength {blen})"),
            );
        }
    }
    // A view given to an accessor: its length and stride.
    let view = |field: String, v: u64, user: &str| -> Result<Option<(u64, Option<u64>)>> {
        let Some(view) = views.get(v as usize) else {
            return Ok(None);
        };
        let len = u64_at(view, "byteLength");
        if len == 0 {
            return Err(Error::invalid(
                path,
                field,
                format!(
                    "bufferViews[{v}] has byteLength 0, but {user} reads from it \
                     (a buffer view holds at least 1 byte)"
                ),
            ));
        }
        Ok(Some((len, view.get("byteStride").and_then(Value::as_u64))))
    };
    for (k, a) in list("accessors").iter().enumerate() {
        let f = |key: &str| format!("accessors[{k}].{key}");
        let c = u64_at(a, "count");
        let comp = component_bytes(u64_at(a, "componentType"));
        let kind = a.get("type").and_then(Value::as_str).unwrap_or_default();
        let Some(e) = comp.and_then(|c| element_bytes(kind, c)) else {
            continue;
        };
        if c == 0 {
            return bad(f("count"), "0 (glTF requires at least 1 element)".into());
        }
        if c > u32::MAX as u64 {
            return bad(
                f("count"),
                format!("{c} elements: 32-bit vertex indices address at most 2³² − 1"),
            );
        }
        if c * e > crate::limits::MAX_BINARY_BYTES {
            return bad(
                f("count"),
                format!(
                    "{c} elements of {e} bytes ({:.1} GB) is more than murk reads ({} GB)",
                    (c * e) as f64 / 1e9,
                    crate::limits::MAX_BINARY_BYTES as f64 / 1e9
                ),
            );
        }
        let user = format!("accessors[{k}]");
        if let Some(v) = a.get("bufferView").and_then(Value::as_u64) {
            if let Some((len, stride)) = view(f("bufferView"), v, &user)? {
                if let Some(s) = stride.filter(|&s| s < e) {
                    return bad(
                        format!("bufferViews[{v}].byteStride"),
                        format!("{s} bytes is shorter than the {e}-byte elements of {user}"),
                    );
                }
                let off = u64_at(a, "byteOffset");
                let span = (c - 1)
                    .checked_mul(stride.unwrap_or(e))
                    .and_then(|x| x.checked_add(e))
                    .and_then(|x| x.checked_add(off));
                if span.is_none_or(|end| end > len) {
                    let by = stride.map_or(String::new(), |s| format!(" (stride {s})"));
                    return bad(
                        f("count"),
                        format!(
                            "{c} elements of {e} bytes{by} at offset {off} overrun \
                             bufferViews[{v}] (byteLength {len})"
                        ),
                    );
                }
            }
        }
        let Some(sparse) = a.get("sparse") else {
            continue;
        };
        let sc = u64_at(sparse, "count");
        if sc == 0 || sc > c {
            return bad(
                f("sparse.count"),
                format!("{sc} must be in 1..={c} (the accessor's count)"),
            );
        }
        let is = sparse
            .pointer("/indices/componentType")
            .and_then(Value::as_u64)
            .and_then(component_bytes);
        for (part, size) in [("indices", is), ("values", Some(e))] {
            let (Some(p), Some(size)) = (sparse.get(part), size) else {
                continue;
            };
            let Some(v) = p.get("bufferView").and_then(Value::as_u64) else {
                continue;
            };
            let field = f(&format!("sparse.{part}.bufferView"));
            let Some((len, _)) = view(field, v, &format!("{user}.sparse.{part}"))? else {
                continue;
            };
            let off = u64_at(p, "byteOffset");
            if (sc * size).checked_add(off).is_none_or(|end| end > len) {
                return bad(
                    f(&format!("sparse.{part}")),
                    format!(
                        "{sc} elements of {size} bytes at offset {off} overrun \
                         bufferViews[{v}] (byteLength {len})"
                    ),
                );
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn element_sizes_pad_matrix_columns() {
        assert_eq!(element_bytes("VEC3", 4), Some(12));
        assert_eq!(element_bytes("MAT2", 1), Some(8));
        assert_eq!(element_bytes("MAT3", 1), Some(12));
        assert_eq!(element_bytes("MAT3", 2), Some(24));
        assert_eq!(element_bytes("MAT4", 4), Some(64));
        assert_eq!(element_bytes("VEC5", 4), None);
    }
}
