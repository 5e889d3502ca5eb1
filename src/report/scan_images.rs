//! The pictures of a stereo acquisition (`graspsim scan --images DIR`): the two rendered views,
//! the disparity map and the depth-error map, as PNG.

use crate::error::{Error, Result};
use crate::sensor::acquire::StereoImages;
use std::path::Path;

/// Writes `left.png`, `right.png`, `disparity.png` (rectified left image; invalid black, near
/// bright) and `depth_error.png` (unrectified left image; 0 mm black .. 10 mm and more white,
/// no depth blue) into `dir`.
pub fn write_scan_images(dir: &Path, images: &StereoImages) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    for (view, name) in images.views.iter().zip(["left.png", "right.png"]) {
        save_rgb(&dir.join(name), view.width, view.height, &view.rgb)?;
    }
    let d = &images.disparity;
    let valid: Vec<f32> = d.data.iter().copied().filter(|v| v.is_finite()).collect();
    let (lo, hi) = valid
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    let span = if hi > lo { hi - lo } else { 1.0 };
    let mut rgb = Vec::with_capacity(d.data.len() * 3);
    for &v in &d.data {
        if v.is_finite() {
            let t = ((v - lo) / span).clamp(0.0, 1.0);
            rgb.extend_from_slice(&heat(t));
        } else {
            rgb.extend_from_slice(&[0, 0, 0]);
        }
    }
    save_rgb(&dir.join("disparity.png"), d.width, d.height, &rgb)?;
    let (w, h) = (images.views[0].width, images.views[0].height);
    let mut err = Vec::with_capacity(w * h * 3);
    for &e in &images.depth_error_mm {
        if e.is_finite() {
            let g = ((e / 10.0).clamp(0.0, 1.0) * 255.0) as u8;
            err.extend_from_slice(&[g, g, g]);
        } else {
            err.extend_from_slice(&[0, 0, 90]);
        }
    }
    save_rgb(&dir.join("depth_error.png"), w, h, &err)
}

/// A black-red-yellow-white ramp for t in 0..1.
fn heat(t: f32) -> [u8; 3] {
    let r = (t * 3.0).clamp(0.0, 1.0);
    let g = (t * 3.0 - 1.0).clamp(0.0, 1.0);
    let b = (t * 3.0 - 2.0).clamp(0.0, 1.0);
    [(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8]
}

fn save_rgb(path: &Path, width: usize, height: usize, rgb: &[u8]) -> Result<()> {
    image::save_buffer(
        path,
        rgb,
        width as u32,
        height as u32,
        image::ExtendedColorType::Rgb8,
    )
    .map_err(|e| Error::invalid(path, "image", e.to_string()))
}
