//! Lat-long environment maps: an OpenEXR file's R, G, B (or Y) channels as
//! the texels of an `[[light]] kind = "environment"` map.

use std::io::Cursor;
use std::path::Path;

use exr::prelude::*;

use crate::error::{Error, Result};
use crate::scene::EnvImage;

/// Read `path` (its bytes also go into the scene hash). `field` names the
/// light's `map` key in errors.
pub fn load_envmap(path: &Path, field: &str, hash: &mut u64) -> Result<EnvImage> {
    let bytes = crate::fs::read_hashed(hash, path)?;
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .map_err(|e| match e {
            exr::error::Error::Io(io) => Error::io(path, io),
            other => Error::invalid(path, field, other.to_string()),
        })?;
    let Some(layer) = image.layer_data.first() else {
        return Err(Error::invalid(path, field, "holds no image"));
    };
    let (w, h) = (layer.size.x(), layer.size.y());
    if w == 0 || h == 0 {
        return Err(Error::invalid(path, field, "is empty"));
    }
    let find = |name: &str| {
        layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.eq(name))
            .map(|c| c.sample_data.values_as_f32().collect::<Vec<f32>>())
    };
    let planes = match (find("R"), find("G"), find("B"), find("Y")) {
        (Some(r), Some(g), Some(b), _) => [r, g, b],
        (_, _, _, Some(y)) => [y.clone(), y.clone(), y],
        _ => {
            let names: Vec<String> = layer
                .channel_data
                .list
                .iter()
                .map(|c| c.name.to_string())
                .collect();
            return Err(Error::invalid(
                path,
                field,
                format!("needs R, G, B (or Y) channels, found {names:?}"),
            ));
        }
    };
    let mut texels = Vec::with_capacity(w * h);
    let [r, g, b] = &planes;
    for (k, ((r, g), b)) in r.iter().zip(g).zip(b).enumerate() {
        let t = [*r, *g, *b];
        if t.iter().any(|v| !v.is_finite() || *v < 0.0) {
            return Err(Error::invalid(
                path,
                field,
                format!(
                    "pixel ({}, {}) is {t:?} (radiance must be finite and >= 0)",
                    k % w,
                    k / w
                ),
            ));
        }
        texels.push(t);
    }
    Ok(EnvImage {
        width: w as u32,
        height: h as u32,
        texels,
    })
}
