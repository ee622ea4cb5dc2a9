//! One glTF mesh primitive → positions, normals and triangles, with every
//! accessor checked before the gltf crate reads it (its readers panic on
//! some types the schema allows, e.g. float indices).

use std::path::Path;

use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;

use crate::error::{Error, Result};

/// What a surface primitive holds, in file coordinates.
pub struct PrimitiveData {
    pub positions: Vec<[f32; 3]>,
    /// The file's normals when present, float VEC3, finite and one per vertex.
    pub normals: Option<Vec<[f32; 3]>>,
    pub triangles: Vec<[u32; 3]>,
}

/// Reads `prim` (`field` names it, e.g. `meshes[0].primitives[1]`). Points
/// and lines have no surface: None, with a warning.
pub fn read(
    path: &Path,
    buffers: &[gltf::buffer::Data],
    prim: &gltf::Primitive,
    field: &str,
    warn: &mut Vec<String>,
) -> Result<Option<PrimitiveData>> {
    let mode = prim.mode();
    if !matches!(
        mode,
        Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
    ) {
        warn.push(format!(
            "{}: {field}.mode: {mode:?} has no surface; skipped",
            path.display()
        ));
        return Ok(None);
    }
    let err = |f: String, msg: String| Error::invalid(path, f, msg);
    let pos_field = format!("{field}.attributes.POSITION");
    let Some(pa) = prim.get(&gltf::Semantic::Positions) else {
        return Err(err(pos_field, "missing".into()));
    };
    let pos_field = format!("{pos_field} (accessors[{}])", pa.index());
    if pa.data_type() != DataType::F32 || pa.dimensions() != Dimensions::Vec3 {
        return Err(err(
            pos_field,
            format!(
                "{:?} {:?}: murk reads float VEC3 positions (KHR_mesh_quantization is not read)",
                pa.data_type(),
                pa.dimensions()
            ),
        ));
    }
    let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
    let positions: Vec<[f32; 3]> = reader
        .read_positions()
        .ok_or_else(|| err(pos_field.clone(), "unreadable (no buffer view)".into()))?
        .collect();
    let n = positions.len();
    if n != pa.count() {
        return Err(err(pos_field, "accessor runs past its buffer".into()));
    }
    if positions.iter().flatten().any(|v| !v.is_finite()) {
        return Err(err(pos_field, "not finite".into()));
    }
    let flat: Vec<u32> = match prim.indices() {
        None => (0..n as u32).collect(),
        Some(ia) => {
            let ifield = format!("{field}.indices (accessors[{}])", ia.index());
            let int = matches!(ia.data_type(), DataType::U8 | DataType::U16 | DataType::U32);
            if !int || ia.dimensions() != Dimensions::Scalar {
                return Err(err(
                    ifield,
                    format!(
                        "{:?} {:?}: indices must be unsigned byte, short or int scalars",
                        ia.data_type(),
                        ia.dimensions()
                    ),
                ));
            }
            let ix: Vec<u32> = reader
                .read_indices()
                .ok_or_else(|| err(ifield.clone(), "unreadable (no buffer view)".into()))?
                .into_u32()
                .collect();
            if ix.len() != ia.count() {
                return Err(err(ifield, "accessor runs past its buffer".into()));
            }
            if let Some(bad) = ix.iter().find(|&&k| k as usize >= n) {
                return Err(err(
                    ifield,
                    format!("index {bad} out of range ({n} vertices)"),
                ));
            }
            ix
        }
    };
    let triangles = match mode {
        Mode::Triangles => {
            if !flat.len().is_multiple_of(3) {
                return Err(err(
                    format!("{field}.indices"),
                    format!("{} indices is not a multiple of 3", flat.len()),
                ));
            }
            flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
        }
        Mode::TriangleStrip => strip(&flat),
        _ => fan(&flat),
    };
    let normals = prim
        .get(&gltf::Semantic::Normals)
        .filter(|a| a.data_type() == DataType::F32 && a.dimensions() == Dimensions::Vec3)
        .and_then(|_| reader.read_normals())
        .map(|it| it.collect::<Vec<_>>())
        .filter(|ns| ns.len() == n && ns.iter().flatten().all(|v| v.is_finite()));
    Ok(Some(PrimitiveData {
        positions,
        normals,
        triangles,
    }))
}

/// TRIANGLE_STRIP (glTF 2.0 §3.7.2.1): pᵢ = {vᵢ, v_{i+(1+i%2)}, v_{i+(2−i%2)}},
/// which keeps every triangle's winding; triangles with a repeated vertex
/// (the joints of stitched strips) are dropped.
pub fn strip(v: &[u32]) -> Vec<[u32; 3]> {
    (0..v.len().saturating_sub(2))
        .map(|i| [v[i], v[i + 1 + i % 2], v[i + 2 - i % 2]])
        .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
        .collect()
}

/// TRIANGLE_FAN (glTF 2.0 §3.7.2.1): pᵢ = {v_{i+1}, v_{i+2}, v₀}.
pub fn fan(v: &[u32]) -> Vec<[u32; 3]> {
    (0..v.len().saturating_sub(2))
        .map(|i| [v[i + 1], v[i + 2], v[0]])
        .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strips_and_fans_keep_the_winding() {
        // A quad 0-1-2-3 counter-clockwise as a strip 0,1,3,2 and a fan 0,1,2,3.
        assert_eq!(strip(&[0, 1, 3, 2]), vec![[0, 1, 3], [1, 2, 3]]);
        assert_eq!(fan(&[0, 1, 2, 3]), vec![[1, 2, 0], [2, 3, 0]]);
        assert!(strip(&[0, 1]).is_empty() && fan(&[]).is_empty());
        // A degenerate joint between two strips drops out.
        assert_eq!(strip(&[0, 1, 2, 2, 3, 4, 5]).len(), 3);
    }
}
