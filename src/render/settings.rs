//! Per-render settings that are not part of the scene (CLI flags): samples,
//! seed, crop and the pixel window they select.

use crate::error::{Error, Result};

/// Per-render settings that are not part of the scene (CLI flags).
#[derive(Clone, Debug)]
pub struct RenderSettings {
    pub spp: u32,
    pub seed: u64,
    /// pbrt's cropwindow: fractions `[x0, x1, y0, y1]` of the frame.
    pub crop: Option<[f32; 4]>,
    /// Pixel window override (farm tiles), `[x0, x1, y0, y1]`.
    pub window: Option<[u32; 4]>,
}

impl RenderSettings {
    pub fn validate(&self) -> Result<()> {
        if self.spp == 0 {
            return Err(Error::setting("spp", "must be at least 1"));
        }
        if self.spp > crate::limits::MAX_SPP {
            return Err(Error::setting(
                "spp",
                format!("{} is more than {}", self.spp, crate::limits::MAX_SPP),
            ));
        }
        if let Some(c) = self.crop {
            let ok = c.iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v))
                && c[0] < c[1]
                && c[2] < c[3];
            if !ok {
                return Err(Error::setting(
                    "crop",
                    format!("needs 0 <= x0 < x1 <= 1 and 0 <= y0 < y1 <= 1, got {c:?}"),
                ));
            }
        }
        Ok(())
    }
}

impl RenderSettings {
    /// The pixel window of this render of a `width`×`height` frame.
    pub fn window(&self, width: u32, height: u32) -> [u32; 4] {
        match (self.window, self.crop) {
            (Some(w), _) => w,
            (None, Some(c)) => crop_window(width, height, c),
            (None, None) => [0, width, 0, height],
        }
    }

    /// `validate`, and the render's total camera samples (spp × window
    /// pixels) within `limits::MAX_SAMPLES`.
    pub fn validate_frame(&self, width: u32, height: u32) -> Result<()> {
        self.validate()?;
        let [x0, x1, y0, y1] = self.window(width, height);
        let pixels = (x1.saturating_sub(x0)) as u64 * (y1.saturating_sub(y0)) as u64;
        let samples = pixels * self.spp as u64;
        if samples > crate::limits::MAX_SAMPLES {
            return Err(Error::setting(
                "spp",
                format!(
                    "{} spp × {pixels} pixels is {samples} camera samples, more than 2^40",
                    self.spp
                ),
            ));
        }
        Ok(())
    }
}

/// The pixel window of a crop, as pbrt-v2's Film computes it.
pub fn crop_window(width: u32, height: u32, crop: [f32; 4]) -> [u32; 4] {
    let x0 = (width as f32 * crop[0]).ceil() as u32;
    let x1 = ((width as f32 * crop[1]).ceil() as u32)
        .max(x0 + 1)
        .min(width);
    let y0 = (height as f32 * crop[2]).ceil() as u32;
    let y1 = ((height as f32 * crop[3]).ceil() as u32)
        .max(y0 + 1)
        .min(height);
    [x0.min(width - 1), x1, y0.min(height - 1), y1]
}
