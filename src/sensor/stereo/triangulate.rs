//! Disparities → depths → world points, the quality of a disparity map against a true depth
//! image, and the whole chain from two rendered images to a point cloud ([`StereoPipeline`]).
//!
//! Depth is along the optical axis of the *rectified* left camera (parallel to the rig's z axis,
//! centre at the left camera centre): `z = fx·b / (d + disparity_offset_px)`
//! (see `super::rectify`). World points go through a *calibrated* rig pose that the caller
//! passes (the pose the system believes, which may differ from the true rig pose by a calibration
//! error); the rig's internal geometry (baseline, toe-in, intrinsics) is taken as known.

use super::StereoError;
use super::matching::{DisparityMap, SgmMatcher, SgmSettings};
use super::rectify::{RectifiedImage, RectifyMap, StereoRectification, rgb_to_gray};
use crate::cloud::{PointCloud, PointSource};
use crate::geometry::camera::StereoRig;
use crate::math::{Iso3, Point3};

fn check_map(disparity: &DisparityMap, rect: &StereoRectification) -> Result<(), StereoError> {
    let (w, h) = (rect.left.width, rect.left.height);
    if disparity.width != w || disparity.height != h {
        return Err(StereoError::Dimensions {
            width: disparity.width,
            height: disparity.height,
            reason: format!("the disparity map must match the rig's {w}x{h} images"),
        });
    }
    if disparity.data.len() != w * h {
        return Err(StereoError::BufferSize {
            what: "disparity map",
            expected: w * h,
            found: disparity.data.len(),
        });
    }
    Ok(())
}

/// The depth map of a disparity map, pixel by pixel [`StereoRectification::depth_from_disparity`]
/// (metres along the rectified left optical axis, row-major in rectified left pixels, NaN where
/// the disparity is invalid or implies a point at or beyond infinity).
///
/// # Errors
/// [`StereoError::Dimensions`] / [`StereoError::BufferSize`] when the map does not match the
/// rectification's image size.
#[cfg(test)]
pub(crate) fn depth_map_from_disparity(
    disparity: &DisparityMap,
    rect: &StereoRectification,
) -> Result<Vec<f32>, StereoError> {
    check_map(disparity, rect)?;
    Ok(disparity
        .data
        .iter()
        .map(|&d| rect.depth_from_disparity(d as f64) as f32)
        .collect())
}

/// The true disparity map of the rectified left image from a true depth image of the *source*
/// (unrectified) left camera: `depth` holds, per source pixel, the distance along that camera's
/// optical axis in metres (MuJoCo's linearised depth); values that are not finite and positive
/// mean "no surface". Each rectified pixel takes the depth where it samples the source image
/// (inverse depth interpolated bilinearly between the four source pixels around it when all have
/// a surface within 1 % of each other, which is exact on planes; else the nearest pixel's); pixels that sample outside or where there is no surface are
/// NaN.
///
/// # Errors
/// [`StereoError::BufferSize`] when `depth` is not `width * height` long.
#[cfg(test)]
pub(crate) fn disparity_map_from_source_depth(
    depth: &[f32],
    rect: &StereoRectification,
) -> Result<DisparityMap, StereoError> {
    let src = rect.source;
    if depth.len() != src.pixel_count() {
        return Err(StereoError::BufferSize {
            what: "depth image",
            expected: src.pixel_count(),
            found: depth.len(),
        });
    }
    let (w, h) = (rect.left.width, rect.left.height);
    let mut map = DisparityMap::invalid(w, h);
    for v in 0..h {
        for u in 0..w {
            let Some(s) = rect.left_source_pixel(u as f64, v as f64) else {
                continue;
            };
            let Some(z) = sample_depth(depth, src.width, src.height, s.x, s.y) else {
                continue;
            };
            // The point on the ray through the exact source position, at the sampled depth.
            let p_cam = Point3::from(src.ray(s.x, s.y) * z);
            let z_rect = rect.left_cam_to_rect(&p_cam).z;
            map.data[v * w + u] = rect.disparity_from_depth(z_rect) as f32;
        }
    }
    Ok(map)
}

/// A depth image sampled at a continuous position: bilinear in inverse depth where the four neighbours are
/// surfaces within 1 % of each other, else the nearest pixel; `None` outside or without surface.
#[cfg(test)]
fn sample_depth(depth: &[f32], width: usize, height: usize, x: f64, y: f64) -> Option<f64> {
    if !(x > -0.5 && y > -0.5 && x < width as f64 - 0.5 && y < height as f64 - 0.5) {
        return None;
    }
    let surface = |xx: usize, yy: usize| -> Option<f64> {
        let z = depth[yy * width + xx] as f64;
        (z.is_finite() && z > 0.0).then_some(z)
    };
    let (x0, y0) = (x.max(0.0).floor() as usize, y.max(0.0).floor() as usize);
    let (x1, y1) = ((x0 + 1).min(width - 1), (y0 + 1).min(height - 1));
    if let [Some(a), Some(b), Some(c), Some(d)] =
        [surface(x0, y0), surface(x1, y0), surface(x0, y1), surface(x1, y1)]
    {
        let (lo, hi) = (a.min(b).min(c).min(d), a.max(b).max(c).max(d));
        if hi <= lo * 1.01 {
            // Inverse depth is affine in pixel coordinates on a plane: interpolate that.
            let (fx, fy) = ((x - x0 as f64).clamp(0.0, 1.0), (y - y0 as f64).clamp(0.0, 1.0));
            let inv = |z: f64| 1.0 / z;
            let top = inv(a) * (1.0 - fx) + inv(b) * fx;
            let bottom = inv(c) * (1.0 - fx) + inv(d) * fx;
            return Some(1.0 / (top * (1.0 - fy) + bottom * fy));
        }
    }
    surface(
        (x.round() as usize).min(width - 1),
        (y.round() as usize).min(height - 1),
    )
}

/// The world point of rectified left pixel `(u, v)` with disparity `d`, or `None` when invalid or
/// deeper than `max_depth_m`.
fn pixel_point(
    rect: &StereoRectification,
    to_world: &Iso3,
    u: usize,
    v: usize,
    d: f32,
    max_depth_m: f64,
) -> Option<Point3> {
    let z = rect.depth_from_disparity(d as f64);
    (z.is_finite() && z <= max_depth_m)
        .then(|| to_world * Point3::from(rect.left.ray(u as f64, v as f64) * z))
}

/// Bilinear RGB sample of an interleaved image at a continuous position inside it.
fn sample_rgb(rgb: &[u8], width: usize, height: usize, x: f64, y: f64) -> Option<[u8; 3]> {
    if !(x >= 0.0 && y >= 0.0 && x <= (width - 1) as f64 && y <= (height - 1) as f64) {
        return None;
    }
    let x0 = (x.floor() as usize).min(width.saturating_sub(2));
    let y0 = (y.floor() as usize).min(height.saturating_sub(2));
    let (x1, y1) = ((x0 + 1).min(width - 1), (y0 + 1).min(height - 1));
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let px = |xx: usize, yy: usize, c: usize| rgb[(yy * width + xx) * 3 + c] as f64;
    let mut out = [0u8; 3];
    for (c, o) in out.iter_mut().enumerate() {
        let top = px(x0, y0, c) * (1.0 - fx) + px(x1, y0, c) * fx;
        let bottom = px(x0, y1, c) * (1.0 - fx) + px(x1, y1, c) * fx;
        *o = (top * (1.0 - fy) + bottom * fy).round().clamp(0.0, 255.0) as u8;
    }
    Some(out)
}

/// Checks the inputs shared by [`triangulate`] and [`triangulate_organised`] and returns the
/// rectification.
fn triangulation_inputs(
    disparity: &DisparityMap,
    rgb_left: Option<&[u8]>,
    rig: &StereoRig,
    max_depth_m: f64,
) -> Result<StereoRectification, StereoError> {
    let rect = StereoRectification::from_rig(rig)?;
    check_map(disparity, &rect)?;
    if let Some(rgb) = rgb_left {
        let expected = rect.source.pixel_count() * 3;
        if rgb.len() != expected {
            return Err(StereoError::BufferSize {
                what: "left RGB image",
                expected,
                found: rgb.len(),
            });
        }
    }
    if max_depth_m.is_nan() || max_depth_m <= 0.0 {
        return Err(StereoError::setting(
            "max_depth_m",
            format!("a positive depth in metres, found {max_depth_m}"),
        ));
    }
    Ok(rect)
}

/// Visits every rectified left pixel `(index, point, colour)`, the point `None` where invalid or
/// deeper than `max_depth_m`, the colour `None` without `rgb_left` or for an invalid point.
fn for_each_pixel(
    disparity: &DisparityMap,
    rgb_left: Option<&[u8]>,
    rect: &StereoRectification,
    to_world: &Iso3,
    max_depth_m: f64,
    mut visit: impl FnMut(usize, Option<Point3>, Option<[u8; 3]>),
) {
    let w = disparity.width;
    for (i, &d) in disparity.data.iter().enumerate() {
        let (u, v) = (i % w, i / w);
        let p = pixel_point(rect, to_world, u, v, d, max_depth_m);
        let colour = match (p, rgb_left) {
            (Some(_), Some(rgb)) => Some(
                rect.left_source_pixel(u as f64, v as f64)
                    .and_then(|s| sample_rgb(rgb, rect.source.width, rect.source.height, s.x, s.y))
                    .unwrap_or([0, 0, 0]),
            ),
            _ => None,
        };
        visit(i, p, colour);
    }
}

/// Triangulates a disparity map of the rectified left image into an organised world-frame cloud
/// of `width × height` points (row-major over rectified left pixels) in which invalid pixels and
/// pixels deeper than `max_depth_m` (metres along the rectified axis) are NaN points with black
/// colour. `calibrated_pose` (rig frame → world) replaces `rig.pose`; `rgb_left` is the
/// *unrectified* left image as rendered (`3 * width * height` bytes), sampled bilinearly where
/// each rectified pixel looks. The viewpoint is the left camera centre; `sources` are all
/// [`PointSource::Stereo`]. `drop_non_finite` on the result gives [`triangulate`]'s cloud.
///
/// # Errors
/// [`StereoError`] for an invalid rig, mismatched sizes or a non-positive `max_depth_m`.
#[cfg(test)]
pub(crate) fn triangulate_organised(
    disparity: &DisparityMap,
    rgb_left: Option<&[u8]>,
    rig: &StereoRig,
    calibrated_pose: &Iso3,
    max_depth_m: f64,
) -> Result<PointCloud, StereoError> {
    let rect = triangulation_inputs(disparity, rgb_left, rig, max_depth_m)?;
    let n = disparity.data.len();
    let to_world = calibrated_pose * rect.left_rect_in_rig();
    let nan = Point3::new(f64::NAN, f64::NAN, f64::NAN);
    let mut points = vec![nan; n];
    let mut colors = rgb_left.map(|_| vec![[0u8; 3]; n]);
    for_each_pixel(disparity, rgb_left, &rect, &to_world, max_depth_m, |i, p, c| {
        if let Some(p) = p {
            points[i] = p;
        }
        if let (Some(c), Some(cols)) = (c, colors.as_mut()) {
            cols[i] = c;
        }
    });
    Ok(PointCloud {
        points,
        colors,
        normals: None,
        sources: Some(vec![PointSource::Stereo; n]),
        width: disparity.width,
        height: disparity.height,
        viewpoint: Some(to_world * Point3::origin()),
    })
}

/// The source (unrectified, as rendered) left-image pixel of each point of [`triangulate`]'s cloud,
/// in the cloud's order: `Some(v·width + u)` of the source pixel nearest to where the point's
/// rectified pixel samples the source image (where its colour comes from), `None` when that
/// position lies outside the source image. A point is in the cloud exactly when its disparity
/// gives a finite depth no deeper than `max_depth_m`, whatever the rig pose, so this needs only
/// the rectification.
pub(crate) fn triangulated_source_pixels(
    disparity: &DisparityMap,
    rect: &StereoRectification,
    max_depth_m: f64,
) -> Vec<Option<usize>> {
    let w = disparity.width;
    let (sw, sh) = (rect.source.width, rect.source.height);
    disparity
        .data
        .iter()
        .enumerate()
        .filter(|&(i, &d)| pixel_point(rect, &Iso3::identity(), i % w, i / w, d, max_depth_m).is_some())
        .map(|(i, _)| {
            let s = rect.left_source_pixel((i % w) as f64, (i / w) as f64)?;
            let (x, y) = (s.x.round(), s.y.round());
            (x >= 0.0 && y >= 0.0 && x < sw as f64 && y < sh as f64).then(|| y as usize * sw + x as usize)
        })
        .collect()
}

/// Triangulates a disparity map into a world-frame cloud of the valid pixels only (unorganised:
/// `height == 1`, points in row-major order of their rectified left pixels). Frames, colours and
/// attributes as in `triangulate_organised`, whose cloud with the non-finite points dropped is
/// this one.
///
/// # Errors
/// [`StereoError`] for an invalid rig, mismatched sizes or a non-positive `max_depth_m`.
pub fn triangulate(
    disparity: &DisparityMap,
    rgb_left: Option<&[u8]>,
    rig: &StereoRig,
    calibrated_pose: &Iso3,
    max_depth_m: f64,
) -> Result<PointCloud, StereoError> {
    let rect = triangulation_inputs(disparity, rgb_left, rig, max_depth_m)?;
    let to_world = calibrated_pose * rect.left_rect_in_rig();
    let capacity = disparity.valid_count();
    let mut points = Vec::with_capacity(capacity);
    let mut colors = rgb_left.map(|_| Vec::with_capacity(capacity));
    for_each_pixel(disparity, rgb_left, &rect, &to_world, max_depth_m, |_, p, c| {
        if let Some(p) = p {
            points.push(p);
            if let (Some(c), Some(cols)) = (c, colors.as_mut()) {
                cols.push(c);
            }
        }
    });
    let n = points.len();
    Ok(PointCloud {
        points,
        colors,
        normals: None,
        sources: Some(vec![PointSource::Stereo; n]),
        width: n,
        height: 1,
        viewpoint: Some(to_world * Point3::origin()),
    })
}

/// How well a disparity map reproduces the true depth over a set of object pixels.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StereoQuality {
    /// Masked pixels with a true surface (the denominator of `valid_fraction`).
    pub pixels: usize,
    /// Fraction of those pixels with a valid disparity (0 when `pixels` is 0).
    pub valid_fraction: f64,
    /// Median absolute depth error over the valid pixels, millimetres (NaN when none).
    pub depth_error_mm_median: f64,
    /// 95th percentile (nearest rank) of the absolute depth error, millimetres (NaN when none).
    pub depth_error_mm_p95: f64,
}

/// The disparity at a continuous rectified position: bilinear between the four neighbours when
/// all are valid and within one pixel of each other, else the nearest pixel's value.
fn sample_disparity(map: &DisparityMap, x: f64, y: f64) -> Option<f64> {
    if !(x >= 0.0 && y >= 0.0 && x <= (map.width - 1) as f64 && y <= (map.height - 1) as f64) {
        return None;
    }
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(map.width - 1), (y0 + 1).min(map.height - 1));
    let q = [map.get(x0, y0), map.get(x1, y0), map.get(x0, y1), map.get(x1, y1)];
    if let [Some(a), Some(b), Some(c), Some(d)] = q {
        let (lo, hi) = (a.min(b).min(c).min(d), a.max(b).max(c).max(d));
        if hi - lo <= 1.0 {
            let (fx, fy) = (x - x0 as f64, y - y0 as f64);
            let top = a as f64 * (1.0 - fx) + b as f64 * fx;
            let bottom = c as f64 * (1.0 - fx) + d as f64 * fx;
            return Some(top * (1.0 - fy) + bottom * fy);
        }
    }
    map.get(x.round() as usize, y.round() as usize).map(f64::from)
}

/// Compares a disparity map (rectified left image) with the true depth image of the source
/// (unrectified) left camera over the pixels where `mask` (source pixels) is true. `true_depth`
/// is the distance along the source left camera's optical axis in metres, MuJoCo's convention;
/// pixels without a finite positive depth are skipped. Each masked pixel is mapped into the
/// rectified image, its disparity sampled ([`DisparityMap`] bilinear where smooth), and the
/// error is the absolute difference of depths along the rectified left optical axis.
///
/// # Errors
/// [`StereoError::BufferSize`] / [`StereoError::Dimensions`] for mismatched sizes.
pub fn stereo_quality(
    disparity: &DisparityMap,
    rect: &StereoRectification,
    true_depth: &[f32],
    mask: &[bool],
) -> Result<StereoQuality, StereoError> {
    check_map(disparity, rect)?;
    let src = rect.source;
    for (what, len) in [
        ("true depth image", true_depth.len()),
        ("object mask", mask.len()),
    ] {
        if len != src.pixel_count() {
            return Err(StereoError::BufferSize {
                what,
                expected: src.pixel_count(),
                found: len,
            });
        }
    }
    let mut pixels = 0;
    let mut errors = Vec::new();
    for (i, (&z, &m)) in true_depth.iter().zip(mask).enumerate() {
        let z = z as f64;
        if !(m && z.is_finite() && z > 0.0) {
            continue;
        }
        pixels += 1;
        let (u, v) = ((i % src.width) as f64, (i / src.width) as f64);
        let p_rect = rect.left_cam_to_rect(&Point3::from(src.ray(u, v) * z));
        let Some(uv) = rect.left.project(&p_rect) else {
            continue;
        };
        let Some(d) = sample_disparity(disparity, uv.x, uv.y) else {
            continue;
        };
        let z_est = rect.depth_from_disparity(d);
        if z_est.is_finite() {
            errors.push((z_est - p_rect.z).abs() * 1000.0);
        }
    }
    errors.sort_by(f64::total_cmp);
    let rank = |q: f64| -> f64 {
        if errors.is_empty() {
            return f64::NAN;
        }
        let k = ((q * errors.len() as f64).ceil() as usize).clamp(1, errors.len());
        errors[k - 1]
    };
    Ok(StereoQuality {
        pixels,
        valid_fraction: if pixels == 0 {
            0.0
        } else {
            errors.len() as f64 / pixels as f64
        },
        depth_error_mm_median: rank(0.5),
        depth_error_mm_p95: rank(0.95),
    })
}

/// The output of [`StereoPipeline::process`].
#[derive(Debug, Clone)]
pub struct StereoFrame {
    /// Disparities of the rectified left image.
    pub disparity: DisparityMap,
    /// The valid points in the world frame (through the calibrated pose), coloured from the left
    /// image, unorganised (see [`triangulate`]).
    pub cloud: PointCloud,
}

/// The whole stereo chain for one rig, with the rectification maps and the matcher's buffers kept
/// between frames: RGB pair → grey → rectified pair → SGM disparities → world points.
#[derive(Debug, Clone)]
pub struct StereoPipeline {
    rig: StereoRig,
    rect: StereoRectification,
    left_map: RectifyMap,
    right_map: RectifyMap,
    matcher: SgmMatcher,
}

impl StereoPipeline {
    /// A pipeline for `rig` with the matcher `settings`.
    ///
    /// # Errors
    /// [`StereoError::Setting`] for an invalid rig or settings.
    pub fn new(rig: StereoRig, settings: SgmSettings) -> Result<Self, StereoError> {
        let rect = StereoRectification::from_rig(&rig)?;
        Ok(StereoPipeline {
            left_map: rect.left_map()?,
            right_map: rect.right_map()?,
            matcher: SgmMatcher::new(settings)?,
            rig,
            rect,
        })
    }

    /// The rig.
    pub fn rig(&self) -> &StereoRig {
        &self.rig
    }

    /// The rectification of the rig.
    pub fn rectification(&self) -> &StereoRectification {
        &self.rect
    }

    /// Rectifies a grey pair (source images, `width * height` bytes each).
    ///
    /// # Errors
    /// [`StereoError::BufferSize`] for wrong buffer lengths.
    pub fn rectify_gray(
        &self,
        left: &[u8],
        right: &[u8],
    ) -> Result<(RectifiedImage, RectifiedImage), StereoError> {
        Ok((self.left_map.apply_gray(left)?, self.right_map.apply_gray(right)?))
    }

    /// Disparities from a grey source pair: rectification, then SGM on the valid pixels.
    ///
    /// # Errors
    /// [`StereoError::BufferSize`] for wrong buffer lengths.
    pub fn match_gray(&mut self, left: &[u8], right: &[u8]) -> Result<DisparityMap, StereoError> {
        let (l, r) = self.rectify_gray(left, right)?;
        self.matcher.compute_masked(
            &l.data,
            &r.data,
            Some(&l.valid),
            Some(&r.valid),
            l.width,
            l.height,
        )
    }

    /// Disparities from an RGB source pair (`3 * width * height` bytes each, as rendered).
    ///
    /// # Errors
    /// [`StereoError::BufferSize`] for wrong buffer lengths.
    pub fn match_rgb(&mut self, left_rgb: &[u8], right_rgb: &[u8]) -> Result<DisparityMap, StereoError> {
        let k = self.rig.intrinsics;
        let left = rgb_to_gray(left_rgb, k.width, k.height)?;
        let right = rgb_to_gray(right_rgb, k.width, k.height)?;
        self.match_gray(&left, &right)
    }

    /// The whole chain on an RGB pair: disparities and the coloured world cloud through
    /// `calibrated_pose` (rig frame → world), without points deeper than `max_depth_m`.
    ///
    /// # Errors
    /// [`StereoError`] for wrong buffer lengths or a non-positive `max_depth_m`.
    pub fn process(
        &mut self,
        left_rgb: &[u8],
        right_rgb: &[u8],
        calibrated_pose: &Iso3,
        max_depth_m: f64,
    ) -> Result<StereoFrame, StereoError> {
        let disparity = self.match_rgb(left_rgb, right_rgb)?;
        let cloud = triangulate(
            &disparity,
            Some(left_rgb),
            &self.rig,
            calibrated_pose,
            max_depth_m,
        )?;
        Ok(StereoFrame { disparity, cloud })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vector3;

    #[test]
    fn constant_disparity_triangulates_to_a_fronto_parallel_plane() {
        let rig = StereoRig::default();
        let rect = StereoRectification::from_rig(&rig).unwrap();
        let (w, h) = (640, 480);
        let d = rect.disparity_from_depth(1.25) as f32;
        let mut map = DisparityMap {
            width: w,
            height: h,
            data: vec![d; w * h],
        };
        map.data[0] = f32::NAN;
        let pose = Iso3::new(Vector3::new(0.3, -0.1, 0.9), Vector3::new(0.2, -0.5, 0.1));
        let cloud = triangulate(&map, None, &rig, &pose, 3.0).unwrap();
        assert_eq!(cloud.len(), w * h - 1);
        assert_eq!(cloud.sources.as_ref().unwrap()[0], PointSource::Stereo);
        let to_rig = pose.inverse();
        for p in cloud.points.iter().step_by(997) {
            assert!(((to_rig * p).z - 1.25).abs() < 1e-6, "f32 disparities");
        }
        let vp = cloud.viewpoint.unwrap();
        assert!((to_rig * vp - Point3::new(-0.06, 0.0, 0.0)).norm() < 1e-12);
        // The pixel at the rectified principal point lies on the rectified left axis.
        let i = 240 * w + 279;
        let u = rect.left.cx;
        let org = triangulate_organised(&map, None, &rig, &pose, 3.0).unwrap();
        let p = to_rig * org.points[i];
        assert!((p.x - (-0.06 + (279.0 - u) / rect.left.fx * 1.25)).abs() < 1e-6);
        assert!(org.points[0].x.is_nan() && org.is_organised());
        let mut dropped = org.clone();
        dropped.drop_non_finite();
        assert_eq!(
            dropped, cloud,
            "triangulate == triangulate_organised without the NaN points"
        );
        // Too deep is dropped.
        assert_eq!(triangulate(&map, None, &rig, &pose, 1.0).unwrap().len(), 0);
        let depth = depth_map_from_disparity(&map, &rect).unwrap();
        assert!(depth[0].is_nan() && (depth[1] - 1.25).abs() < 1e-5);
    }

    #[test]
    fn colours_come_from_where_the_rectified_pixel_looks() {
        let rig = StereoRig::default();
        let rect = StereoRectification::from_rig(&rig).unwrap();
        let (w, h) = (640, 480);
        // Red encodes the source column / 3, green the row / 2.
        let mut rgb = vec![0u8; w * h * 3];
        for (i, px) in rgb.chunks_exact_mut(3).enumerate() {
            px[0] = ((i % w) / 3) as u8;
            px[1] = ((i / w) / 2) as u8;
            px[2] = 200;
        }
        let map = DisparityMap {
            width: w,
            height: h,
            data: vec![-10.0; w * h],
        };
        let cloud = triangulate_organised(&map, Some(&rgb), &rig, &Iso3::identity(), 5.0).unwrap();
        let cols = cloud.colors.unwrap();
        let (u, v) = (400usize, 100usize);
        let s = rect.left_source_pixel(u as f64, v as f64).unwrap();
        let c = cols[v * w + u];
        assert!((c[0] as f64 - s.x / 3.0).abs() <= 1.0, "{c:?} vs {s:?}");
        assert!((c[1] as f64 - s.y / 2.0).abs() <= 1.0);
        assert_eq!(c[2], 200);
        assert!(triangulate(&map, Some(&rgb[3..]), &rig, &Iso3::identity(), 5.0).is_err());
        assert!(triangulate(&map, None, &rig, &Iso3::identity(), 0.0).is_err());
        let small = DisparityMap::invalid(64, 48);
        assert!(triangulate(&small, None, &rig, &Iso3::identity(), 5.0).is_err());
    }

    #[test]
    fn true_disparity_gives_zero_quality_error() {
        let rig = StereoRig::default();
        let rect = StereoRectification::from_rig(&rig).unwrap();
        let k = rect.source;
        // A plane z_rig = 1.1 seen by the source left camera: depth along its own axis.
        let cam = rig.left_in_rig();
        let depth: Vec<f32> = (0..k.pixel_count())
            .map(|i| {
                let ray_rig = cam.rotation * k.ray((i % k.width) as f64, (i / k.width) as f64);
                let t = (1.1 - cam.translation.z) / ray_rig.z;
                t as f32
            })
            .collect();
        let truth = disparity_map_from_source_depth(&depth, &rect).unwrap();
        let expected = rect.disparity_from_depth(1.1) as f32;
        let valid: Vec<f32> = truth.data.iter().copied().filter(|d| !d.is_nan()).collect();
        assert!(valid.len() > k.pixel_count() * 9 / 10);
        // Exact inside the image; the half-pixel rim outside the outer pixel centres is nearest-
        // neighbour and a few thousandths of a pixel off.
        let worst = valid.iter().map(|d| (d - expected).abs()).fold(0.0, f32::max);
        assert!(worst < 5e-3, "worst {worst}");
        let off = valid.iter().filter(|d| (*d - expected).abs() > 1e-4).count();
        assert!(off < valid.len() / 200, "{off} pixels off by more than 1e-4 px");
        let mask = vec![true; k.pixel_count()];
        let q = stereo_quality(&truth, &rect, &depth, &mask).unwrap();
        assert!(q.valid_fraction > 0.95, "{q:?}");
        assert!(q.depth_error_mm_p95 < 0.05, "{q:?}");
        let none = stereo_quality(&DisparityMap::invalid(k.width, k.height), &rect, &depth, &mask).unwrap();
        assert_eq!(none.valid_fraction, 0.0);
        assert!(none.depth_error_mm_median.is_nan());
        assert!(stereo_quality(&truth, &rect, &depth[1..], &mask).is_err());
        assert!(disparity_map_from_source_depth(&depth[1..], &rect).is_err());
    }
}
