//! Rectification of the verged stereo pair into a parallel (row-aligned) pair.
//!
//! The two cameras of a [`StereoRig`] differ from a parallel rig with the same intrinsics only by
//! a rotation of `±toe_in` about their vertical axes, so each image is rectified by a homography:
//! a rectified pixel `p'` samples the source image at `H p'` with `H = K R K'⁻¹`, where `K` are the
//! source intrinsics, `K'` the rectified intrinsics and `R` the rotation from the rectified camera
//! frame to the source camera frame (the toe-in undone).
//!
//! The rectified camera frames are parallel to the rig frame (x toward the right camera, y down,
//! z forward) with their centres at the true camera centres `(∓b/2, 0, 0)`. Both rectified images
//! keep the source size and focal lengths; their principal points are shifted horizontally
//! (`cx' = cx ∓ fx·tan(toe_in)`, left/right) so that each rectified image still shows the source
//! camera's field of view (the source image centre stays at the rectified image centre) instead of
//! losing a 40-pixel strip on the outer side. The price is a constant disparity offset: for a
//! point at depth `z` (rectified frame), `u'_left - u'_right = fx·b/z - (cx'_right - cx'_left)`,
//! so depth is `z = fx·b / (d + disparity_offset_px)` ([`StereoRectification::depth_from_disparity`]).
//!
//! Rectified pixels whose source position falls outside the source image (where bilinear sampling
//! would need pixels that do not exist) are marked invalid in [`RectifiedImage::valid`]; the
//! matcher ignores them.

use super::StereoError;
use crate::geometry::camera::{PinholeIntrinsics, StereoRig};
use crate::math::{Iso3, Matrix3, Point2, Point3, Vector3};

/// The rectified geometry of a [`StereoRig`]: intrinsics and rotations of the two rectified
/// cameras (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct StereoRectification {
    /// Intrinsics of both source (unrectified) cameras.
    pub source: PinholeIntrinsics,
    /// Intrinsics of the rectified left image (same size and focal lengths as the source,
    /// `cx' = cx - fx·tan(toe_in)`).
    pub left: PinholeIntrinsics,
    /// Intrinsics of the rectified right image (`cx' = cx + fx·tan(toe_in)`).
    pub right: PinholeIntrinsics,
    /// Rotation from the rectified left camera frame to the source left camera frame.
    pub left_rect_to_cam: Matrix3,
    /// Rotation from the rectified right camera frame to the source right camera frame.
    pub right_rect_to_cam: Matrix3,
    /// Baseline, metres.
    pub baseline_m: f64,
}

impl StereoRectification {
    /// The rectification of `rig`.
    ///
    /// # Errors
    /// [`StereoError::Setting`] when the rig is invalid ([`StereoRig::validate`]).
    pub fn from_rig(rig: &StereoRig) -> Result<Self, StereoError> {
        rig.validate()?;
        let k = rig.intrinsics;
        let shift = k.fx * rig.toe_in().tan();
        // Camera → rig rotations; rectified frames are rig-aligned, so rect → cam is the inverse.
        let left_rect_to_cam = rig
            .left_in_rig()
            .rotation
            .inverse()
            .to_rotation_matrix()
            .into_inner();
        let right_rect_to_cam = rig
            .right_in_rig()
            .rotation
            .inverse()
            .to_rotation_matrix()
            .into_inner();
        Ok(StereoRectification {
            source: k,
            left: PinholeIntrinsics {
                cx: k.cx - shift,
                ..k
            },
            right: PinholeIntrinsics {
                cx: k.cx + shift,
                ..k
            },
            left_rect_to_cam,
            right_rect_to_cam,
            baseline_m: rig.baseline_m,
        })
    }

    /// The constant added to a rectified disparity before triangulating, pixels
    /// (`cx'_right - cx'_left = 2·fx·tan(toe_in)`; 81.0 px for the default rig).
    pub(crate) fn disparity_offset_px(&self) -> f64 {
        self.right.cx - self.left.cx
    }

    /// Depth along the rectified optical axis (metres) of a rectified disparity `d` (pixels,
    /// `u'_left - u'_right`); NaN when `d` is NaN or the point would lie at or behind infinity
    /// (`d + offset <= 0`).
    pub fn depth_from_disparity(&self, d: f64) -> f64 {
        let den = d + self.disparity_offset_px();
        if den > 0.0 {
            self.left.fx * self.baseline_m / den
        } else {
            f64::NAN
        }
    }

    /// The rectified disparity (pixels) of a point at depth `z_m` along the rectified optical
    /// axis (the inverse of [`Self::depth_from_disparity`]); NaN for a non-positive depth.
    pub fn disparity_from_depth(&self, z_m: f64) -> f64 {
        if z_m > 0.0 {
            self.left.fx * self.baseline_m / z_m - self.disparity_offset_px()
        } else {
            f64::NAN
        }
    }

    /// The matcher's disparity search range `(min_disparity, num_disparities)` that covers depths
    /// from `z_near_m` to `z_far_m` (metres along the rectified axis), rounded outward.
    ///
    /// # Errors
    /// [`StereoError::Setting`] unless `0 < z_near_m < z_far_m` (`z_far_m` may be infinite).
    pub(crate) fn disparity_search_range(
        &self,
        z_near_m: f64,
        z_far_m: f64,
    ) -> Result<(i32, usize), StereoError> {
        if !(z_near_m.is_finite() && z_near_m > 0.0 && z_far_m > z_near_m) {
            return Err(StereoError::setting(
                "depth range",
                format!("0 < z_near < z_far metres, found {z_near_m}..{z_far_m}"),
            ));
        }
        let hi = self.disparity_from_depth(z_near_m).ceil();
        let lo = if z_far_m.is_finite() {
            self.disparity_from_depth(z_far_m).floor()
        } else {
            (-self.disparity_offset_px()).floor()
        };
        Ok((lo as i32, (hi - lo) as usize + 1))
    }

    /// Rectified left camera frame → rig frame (identity rotation, centre `(-b/2, 0, 0)`).
    pub fn left_rect_in_rig(&self) -> Iso3 {
        Iso3::translation(-self.baseline_m / 2.0, 0.0, 0.0)
    }

    /// Rectified right camera frame → rig frame (identity rotation, centre `(+b/2, 0, 0)`).
    #[cfg(test)]
    pub(crate) fn right_rect_in_rig(&self) -> Iso3 {
        Iso3::translation(self.baseline_m / 2.0, 0.0, 0.0)
    }

    /// The source-image position (continuous pixels, possibly outside the image) seen by the
    /// rectified left pixel `(u, v)`.
    pub(crate) fn left_source_pixel(&self, u: f64, v: f64) -> Option<Point2> {
        map_pixel(&self.source, &self.left, &self.left_rect_to_cam, u, v)
    }

    /// The rectified-left position (continuous pixels, possibly outside the image) of the source
    /// left pixel `(u, v)`.
    pub(crate) fn left_rectified_pixel(&self, u: f64, v: f64) -> Option<Point2> {
        map_pixel(&self.left, &self.source, &self.left_rect_to_cam.transpose(), u, v)
    }

    /// Converts a point from the source left camera frame to the rectified left camera frame.
    pub(crate) fn left_cam_to_rect(&self, p: &Point3) -> Point3 {
        Point3::from(self.left_rect_to_cam.transpose() * p.coords)
    }

    /// The resampling map for the left image.
    ///
    /// # Errors
    /// See [`RectifyMap::new`].
    pub(crate) fn left_map(&self) -> Result<RectifyMap, StereoError> {
        RectifyMap::new(&self.source, &self.left, &self.left_rect_to_cam)
    }

    /// The resampling map for the right image.
    ///
    /// # Errors
    /// See [`RectifyMap::new`].
    pub(crate) fn right_map(&self) -> Result<RectifyMap, StereoError> {
        RectifyMap::new(&self.source, &self.right, &self.right_rect_to_cam)
    }
}

/// The homography `H = K_source · R · K_target⁻¹` mapping homogeneous target pixels to source
/// pixels, for a target camera whose frame is rotated by `target_to_source` relative to the source
/// camera (same centre).
pub(crate) fn homography(
    source: &PinholeIntrinsics,
    target: &PinholeIntrinsics,
    target_to_source: &Matrix3,
) -> Matrix3 {
    let kt_inv = Matrix3::new(
        1.0 / target.fx,
        0.0,
        -target.cx / target.fx,
        0.0,
        1.0 / target.fy,
        -target.cy / target.fy,
        0.0,
        0.0,
        1.0,
    );
    source.matrix() * target_to_source * kt_inv
}

fn map_pixel(
    source: &PinholeIntrinsics,
    target: &PinholeIntrinsics,
    target_to_source: &Matrix3,
    u: f64,
    v: f64,
) -> Option<Point2> {
    let ray = target_to_source * target.ray(u, v);
    source.project(&Point3::from(ray))
}

/// A rectified (or otherwise resampled) image with its validity mask.
#[derive(Debug, Clone, PartialEq)]
pub struct RectifiedImage {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Channels per pixel (1 = grey, 3 = RGB).
    pub channels: usize,
    /// Row-major interleaved samples, `width * height * channels` bytes (0 where invalid).
    pub data: Vec<u8>,
    /// Per pixel: true when the source position lies inside the source image.
    pub valid: Vec<bool>,
}

/// Sentinel source index of an invalid target pixel.
const INVALID_INDEX: u32 = u32::MAX;
/// Bilinear weights are fixed point with this many steps per pixel.
const WEIGHT_ONE: u32 = 256;

/// A precomputed bilinear resampling map (one entry per target pixel): compute it once per rig and
/// apply it to every frame ([`Self::apply_gray`], [`Self::apply_rgb`]).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RectifyMap {
    width: usize,
    height: usize,
    source_width: usize,
    source_height: usize,
    /// Per target pixel: index of the top-left source pixel of the bilinear footprint.
    index: Vec<u32>,
    /// Per target pixel: fixed-point horizontal and vertical weights of the right/bottom pixels.
    weights: Vec<[u16; 2]>,
}

impl RectifyMap {
    /// The map that renders the `target` camera (rotated by `target_to_source` relative to the
    /// `source` camera, same centre) from the `source` image. A target pixel is valid when its
    /// source position `(x, y)` satisfies `0 <= x <= width-1` and `0 <= y <= height-1`.
    ///
    /// # Errors
    /// [`StereoError::Setting`] when either intrinsics is invalid or the source is smaller than
    /// 2x2 pixels.
    pub(crate) fn new(
        source: &PinholeIntrinsics,
        target: &PinholeIntrinsics,
        target_to_source: &Matrix3,
    ) -> Result<Self, StereoError> {
        source.validate()?;
        target.validate()?;
        if source.width < 2 || source.height < 2 {
            return Err(StereoError::setting(
                "width/height",
                "a source image of at least 2x2 pixels",
            ));
        }
        if !target_to_source.iter().all(|v| v.is_finite()) {
            return Err(StereoError::setting("rotation", "a finite rotation matrix"));
        }
        let h = homography(source, target, target_to_source);
        let (sw, sh) = (source.width, source.height);
        let n = target.pixel_count();
        let mut index = vec![INVALID_INDEX; n];
        let mut weights = vec![[0u16; 2]; n];
        let (xmax, ymax) = ((sw - 1) as f64, (sh - 1) as f64);
        for v in 0..target.height {
            // The homogeneous source position is affine in u along a row.
            let row = h * Vector3::new(0.0, v as f64, 1.0);
            let du = h.column(0).into_owned();
            for u in 0..target.width {
                let p = row + du * u as f64;
                if p.z <= 0.0 {
                    continue;
                }
                let (x, y) = (p.x / p.z, p.y / p.z);
                if !(x >= 0.0 && x <= xmax && y >= 0.0 && y <= ymax) {
                    continue;
                }
                let x0 = (x.floor() as usize).min(sw - 2);
                let y0 = (y.floor() as usize).min(sh - 2);
                let wx = ((x - x0 as f64) * WEIGHT_ONE as f64).round() as u16;
                let wy = ((y - y0 as f64) * WEIGHT_ONE as f64).round() as u16;
                let t = v * target.width + u;
                index[t] = (y0 * sw + x0) as u32;
                weights[t] = [wx, wy];
            }
        }
        Ok(RectifyMap {
            width: target.width,
            height: target.height,
            source_width: sw,
            source_height: sh,
            index,
            weights,
        })
    }

    /// The validity mask of the target image (true where the source position is inside).
    pub(crate) fn valid_mask(&self) -> Vec<bool> {
        self.index.iter().map(|&i| i != INVALID_INDEX).collect()
    }

    /// Resamples a grey image (`source_width * source_height` bytes, row 0 at the top).
    ///
    /// # Errors
    /// [`StereoError::BufferSize`] when the buffer has the wrong length.
    pub(crate) fn apply_gray(&self, source: &[u8]) -> Result<RectifiedImage, StereoError> {
        self.apply::<1>(source)
    }

    /// Resamples an interleaved RGB image (`3 * source_width * source_height` bytes).
    ///
    /// # Errors
    /// [`StereoError::BufferSize`] when the buffer has the wrong length.
    #[cfg(test)]
    pub(crate) fn apply_rgb(&self, source: &[u8]) -> Result<RectifiedImage, StereoError> {
        self.apply::<3>(source)
    }

    fn apply<const C: usize>(&self, source: &[u8]) -> Result<RectifiedImage, StereoError> {
        let expected = self.source_width * self.source_height * C;
        if source.len() != expected {
            return Err(StereoError::BufferSize {
                what: "source image",
                expected,
                found: source.len(),
            });
        }
        let sw = self.source_width;
        let mut data = vec![0u8; self.width * self.height * C];
        for ((out, &i), &[wx, wy]) in data.chunks_exact_mut(C).zip(&self.index).zip(&self.weights) {
            if i == INVALID_INDEX {
                continue;
            }
            let i = i as usize;
            let (wx, wy) = (wx as u32, wy as u32);
            for (c, o) in out.iter_mut().enumerate() {
                let a = source[i * C + c] as u32;
                let b = source[(i + 1) * C + c] as u32;
                let cc = source[(i + sw) * C + c] as u32;
                let d = source[(i + sw + 1) * C + c] as u32;
                let top = a * (WEIGHT_ONE - wx) + b * wx;
                let bottom = cc * (WEIGHT_ONE - wx) + d * wx;
                let val = top * (WEIGHT_ONE - wy) + bottom * wy;
                *o = ((val + WEIGHT_ONE * WEIGHT_ONE / 2) / (WEIGHT_ONE * WEIGHT_ONE)) as u8;
            }
        }
        Ok(RectifiedImage {
            width: self.width,
            height: self.height,
            channels: C,
            data,
            valid: self.valid_mask(),
        })
    }
}

/// Resamples `image` (`width * height * channels` bytes, `channels` 1 or 3, taken by the
/// `source` camera) into the view of the `target` camera rotated by `target_to_source` relative to
/// the source camera. Builds a [`RectifyMap`] each call: keep the map for repeated frames.
///
/// # Errors
/// [`StereoError::Setting`] for invalid intrinsics or channel count, [`StereoError::BufferSize`]
/// when the image buffer does not match `source`.
#[cfg(test)]
pub(crate) fn rectify(
    image: &[u8],
    channels: usize,
    source: &PinholeIntrinsics,
    target: &PinholeIntrinsics,
    target_to_source: &Matrix3,
) -> Result<RectifiedImage, StereoError> {
    let map = RectifyMap::new(source, target, target_to_source)?;
    match channels {
        1 => map.apply_gray(image),
        3 => map.apply_rgb(image),
        _ => Err(StereoError::setting(
            "channels",
            format!("1 (grey) or 3 (RGB), found {channels}"),
        )),
    }
}

/// Converts interleaved RGB (`3 * width * height` bytes) to grey with the ITU-R BT.601 luma
/// weights (0.299, 0.587, 0.114), rounded.
///
/// # Errors
/// [`StereoError::BufferSize`] when the buffer has the wrong length.
pub(crate) fn rgb_to_gray(rgb: &[u8], width: usize, height: usize) -> Result<Vec<u8>, StereoError> {
    let expected = width * height * 3;
    if rgb.len() != expected {
        return Err(StereoError::BufferSize {
            what: "RGB image",
            expected,
            found: rgb.len(),
        });
    }
    Ok(super::render::to_gray(rgb))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn rect() -> StereoRectification {
        StereoRectification::from_rig(&StereoRig::default()).unwrap()
    }

    proptest! {
        #[test]
        fn rectified_rows_align_and_disparity_gives_depth(
            x in -0.4f64..0.4, y in -0.3f64..0.3, z in 0.5f64..2.5,
        ) {
            let rig = StereoRig::default();
            let r = rect();
            let p_rig = Point3::new(x, y, z);
            let pl = r.left_rect_in_rig().inverse() * p_rig;
            let pr = r.right_rect_in_rig().inverse() * p_rig;
            let (ul, ur) = (r.left.project(&pl).unwrap(), r.right.project(&pr).unwrap());
            prop_assert!((ul.y - ur.y).abs() < 1e-9, "same row");
            let d = ul.x - ur.x;
            prop_assert!((r.depth_from_disparity(d) - z).abs() < 1e-9);
            prop_assert!((r.disparity_from_depth(z) - d).abs() < 1e-9);
            // The rectified pixel samples the source pixel where the true camera sees the point.
            let src = r.left_source_pixel(ul.x, ul.y).unwrap();
            let cam = rig.left_in_rig().inverse() * p_rig;
            let direct = rig.intrinsics.project(&cam).unwrap();
            prop_assert!((src - direct).norm() < 1e-7);
            let back = r.left_rectified_pixel(src.x, src.y).unwrap();
            prop_assert!((back - ul).norm() < 1e-7);
            prop_assert!((r.left_cam_to_rect(&cam) - pl).norm() < 1e-12);
        }
    }

    #[test]
    fn principal_points_keep_the_view_centred() {
        let r = rect();
        let c = r.source;
        let src = r.left_source_pixel(c.cx, c.cy).unwrap();
        assert!((src.x - c.cx).abs() < 1e-9 && (src.y - c.cy).abs() < 1e-9);
        let off = 2.0 * c.fx * 4f64.to_radians().tan();
        assert!((r.disparity_offset_px() - off).abs() < 1e-9);
        assert!(r.depth_from_disparity(-off - 1.0).is_nan());
        let (lo, n) = r.disparity_search_range(0.7, 2.0).unwrap();
        assert!(r.disparity_from_depth(2.0) >= lo as f64);
        assert!(r.disparity_from_depth(0.7) <= (lo + n as i32 - 1) as f64);
        assert!(r.disparity_search_range(1.0, 0.5).is_err());
        assert!(r.disparity_search_range(0.5, f64::INFINITY).is_ok());
    }

    #[test]
    fn identity_map_copies_the_image() {
        let k = PinholeIntrinsics::from_fovy(40, 30, 50.0).unwrap();
        let img: Vec<u8> = (0..40 * 30).map(|i| (i * 7 % 251) as u8).collect();
        let out = rectify(&img, 1, &k, &k, &Matrix3::identity()).unwrap();
        assert_eq!(out.data, img);
        assert!(out.valid.iter().all(|&v| v));
        let rgb: Vec<u8> = (0..40 * 30 * 3).map(|i| (i * 13 % 256) as u8).collect();
        assert_eq!(rectify(&rgb, 3, &k, &k, &Matrix3::identity()).unwrap().data, rgb);
    }

    #[test]
    fn bilinear_sampling_reproduces_a_linear_ramp() {
        let r = rect();
        let k = r.source;
        let ramp = |x: f64, y: f64| 20.0 + x * 0.3 + y * 0.1;
        let img: Vec<u8> = (0..k.pixel_count())
            .map(|i| ramp((i % k.width) as f64, (i / k.width) as f64).round() as u8)
            .collect();
        let map = r.left_map().unwrap();
        let out = map.apply_gray(&img).unwrap();
        let mut checked = 0;
        for v in (0..k.height).step_by(7) {
            for u in (0..k.width).step_by(5) {
                let i = v * k.width + u;
                if !out.valid[i] {
                    continue;
                }
                let s = r.left_source_pixel(u as f64, v as f64).unwrap();
                assert!(
                    (out.data[i] as f64 - ramp(s.x, s.y)).abs() <= 1.01,
                    "pixel ({u}, {v})"
                );
                checked += 1;
            }
        }
        assert!(checked > 5000);
        // The outer strip and corners that see outside the source are invalid, most is valid.
        let valid = out.valid.iter().filter(|&&v| v).count() as f64 / out.valid.len() as f64;
        assert!(valid > 0.97 && valid < 1.0, "valid fraction {valid}");
    }

    #[test]
    fn bad_buffers_are_errors() {
        let r = rect();
        let map = r.right_map().unwrap();
        assert!(matches!(
            map.apply_gray(&[0u8; 10]),
            Err(StereoError::BufferSize { .. })
        ));
        assert!(map.apply_rgb(&vec![0u8; 640 * 480]).is_err());
        let k = r.source;
        assert!(rectify(&vec![0u8; 640 * 480 * 2], 2, &k, &k, &Matrix3::identity()).is_err());
        let tiny = PinholeIntrinsics {
            width: 1,
            height: 1,
            ..k
        };
        assert!(RectifyMap::new(&tiny, &k, &Matrix3::identity()).is_err());
        assert!(rgb_to_gray(&[1, 2], 1, 1).is_err());
        assert_eq!(
            rgb_to_gray(&[255, 255, 255, 0, 0, 0], 2, 1).unwrap(),
            vec![255, 0]
        );
    }
}
