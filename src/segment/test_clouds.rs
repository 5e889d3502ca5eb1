//! Clouds of the segmentation's unit tests: a flat grid, the seen faces of a box, the front of a
//! cylinder.

use crate::math::Point3;

pub(super) fn flat_grid(nx: usize, ny: usize, spacing: f64, z: f64) -> Vec<Point3> {
    (0..nx * ny)
        .map(|k| Point3::new((k / ny) as f64 * spacing, (k % ny) as f64 * spacing, z))
        .collect()
}

/// Points on the faces of an upright box (centre `(cx, cy)`, half sizes `hx`, `hy`, height
/// `h`, axis-aligned) that face a viewpoint at -x and above: the top and the -x face, sampled
/// every `step` metres.
pub(super) fn box_faces(cx: f64, cy: f64, hx: f64, hy: f64, h: f64, step: f64) -> Vec<Point3> {
    let mut pts = Vec::new();
    let n = |len: f64| (len / step).round() as usize;
    for i in 0..=n(2.0 * hx) {
        for j in 0..=n(2.0 * hy) {
            pts.push(Point3::new(
                cx - hx + i as f64 * step,
                cy - hy + j as f64 * step,
                h,
            ));
        }
    }
    for j in 0..=n(2.0 * hy) {
        for k in 0..n(h) {
            pts.push(Point3::new(cx - hx, cy - hy + j as f64 * step, k as f64 * step));
        }
    }
    pts
}

/// The front of an upright cylinder (radius `r`, from 6 mm to `h` high) seen from -x, within
/// `half_angle` (radians) of the viewing direction, sampled every 3.5 mm in height and at `n`
/// angles, leaving out heights in `gap`.
pub(super) fn cylinder_front(
    r: f64,
    h: f64,
    half_angle: f64,
    n: usize,
    gap: std::ops::Range<f64>,
) -> Vec<Point3> {
    let mut pts = Vec::new();
    for k in 0..((h - 0.006) / 0.0035) as usize {
        let z = 0.006 + k as f64 * 0.0035;
        if gap.contains(&z) {
            continue;
        }
        for a in 0..n {
            let t = std::f64::consts::PI + half_angle * (2.0 * a as f64 / (n - 1) as f64 - 1.0);
            pts.push(Point3::new(r * t.cos(), r * t.sin(), z));
        }
    }
    pts
}
