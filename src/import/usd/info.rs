//! The text `murk info` prints for a USD stage: what `collect` found, one
//! line per prim and its fields.

use super::StageInfo;
use crate::scene::{EmissionKind, EmissionSettings};

/// A volume's emission model in one line: its kind and the keys it gives.
fn emission_text(e: Option<&EmissionSettings>) -> String {
    let Some(e) = e else {
        return "le x density".into();
    };
    let mut s = match e.kind {
        EmissionKind::Grid => "grid".to_string(),
        EmissionKind::Blackbody => "blackbody".to_string(),
    };
    let names = [("grid", &e.grid), ("intensity_grid", &e.intensity_grid)];
    for (k, v) in names {
        if let Some(v) = v {
            s += &format!(" {k} field:{v}");
        }
    }
    let numbers = [
        ("temperature", e.temperature),
        ("scale", e.scale),
        ("offset", e.offset),
        ("cutoff", e.cutoff),
        ("intensity", e.intensity),
    ];
    for (k, v) in numbers {
        if let Some(v) = v {
            s += &format!(" {k} {v}");
        }
    }
    if let Some(n) = e.normalize {
        s += &format!(" normalize {n}");
    }
    s
}

/// A world matrix as `transform.matrix` writes it: 16 numbers, row-major.
fn matrix_text(m: &[f64; 16]) -> String {
    let rows: Vec<String> = m
        .chunks(4)
        .map(|r| {
            let r: Vec<String> = r.iter().map(|x| format!("{x}")).collect();
            r.join(" ")
        })
        .collect();
    format!("[{}]", rows.join(", "))
}

/// The text `murk info` prints for a stage.
pub fn info_text(i: &StageInfo) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: USD stage, {} layer(s), upAxis {}, metersPerUnit {}, time codes {}..{} (reading {})",
        i.file,
        i.layers.len(),
        i.up_axis,
        i.meters_per_unit,
        i.start_time_code,
        i.end_time_code,
        i.time
    );
    for v in &i.volumes {
        let _ = writeln!(s, "volume {} ({})", v.path, v.murk.kind);
        let _ = writeln!(s, "  world {}", matrix_text(&v.world));
        for f in &v.fields {
            let file = f.file.as_ref().map_or("-".into(), |a| {
                format!("@{}@ -> {}", a.authored, a.resolved)
            });
            let _ = writeln!(
                s,
                "  field:{} ({}) {} grid {:?} file {file}",
                f.binding,
                f.role,
                f.path,
                f.field_name.as_deref().unwrap_or(&f.binding)
            );
        }
        let m = &v.murk;
        let _ = writeln!(
            s,
            "  sigma_a {:?} sigma_s {:?} le {} density_scale {}",
            m.sigma_a,
            m.sigma_s,
            m.le.map_or("(default)".into(), |l| format!("{l:?}")),
            m.density_scale
        );
        let _ = writeln!(s, "  emission {}", emission_text(m.emission.as_ref()));
        if let Some(l) = &v.material {
            let _ = writeln!(
                s,
                "  material {} (shader {} {})",
                l.material, l.shader, l.id
            );
        }
    }
    for m in &i.meshes {
        let _ = writeln!(
            s,
            "mesh {}: {} points, {} faces, {} triangles, {} {}",
            m.path,
            m.points,
            m.faces,
            m.triangles,
            m.material_kind,
            m.material.as_deref().unwrap_or("(no material)")
        );
    }
    for c in &i.cameras {
        let l = &c.lens;
        let _ = writeln!(
            s,
            "camera {}: {} focalLength {} aperture {} x {} clipping {:?}{} exposure {}",
            c.path,
            l.projection,
            l.focal_length,
            l.horizontal_aperture,
            l.vertical_aperture,
            l.clipping_range,
            if l.clipping_authored {
                ""
            } else {
                " (fallback, not clipped)"
            },
            l.exposure_stops()
                .map_or_else(|e| e, |x| format!("{x} stops"))
        );
        // Motion blur, only where the shutter is open.
        if l.shutter[1] > l.shutter[0] {
            let moving = match c.motion.len() {
                0 => "the camera does not move".to_string(),
                n => format!("the camera moves ({n} transform samples)"),
            };
            let _ = writeln!(
                s,
                "  shutter {:?} time codes from the frame: {moving}",
                l.shutter
            );
        }
    }
    for l in &i.lights {
        let _ = writeln!(
            s,
            "light {} ({}): {}",
            l.path,
            l.kind,
            serde_json::to_string(&l.light).unwrap_or_default()
        );
    }
    if let Some(rs) = &i.render_settings {
        let _ = writeln!(
            s,
            "render settings {}: resolution {:?}, camera {:?}",
            rs.path, rs.resolution, rs.camera
        );
    }
    if let Some(m) = &i.motion {
        s.push_str(&m.text());
    }
    for w in &i.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    for n in &i.reader_notes {
        let _ = writeln!(s, "note: {n}");
    }
    s
}
