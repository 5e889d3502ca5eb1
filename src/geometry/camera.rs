//! Stereo rig geometry: pinhole intrinsics, the verged (toe-in) camera pair and its frames.
//!
//! # Conventions
//!
//! * **Camera frame (computer-vision convention)**: origin at the centre of projection, +x to the
//!   right in the image, +y down in the image, +z forward along the optical axis. A pose
//!   "camera → world" maps camera-frame points to world points (`p_world = pose * p_cam`).
//! * **Pixels**: images are row-major with row 0 at the *top*; pixel `(i, j)` is column `i`, row
//!   `j`, and its centre has the continuous image coordinates `(u, v) = (i, j)`. A camera point
//!   `(x, y, z)`, `z > 0`, projects to `u = fx·x/z + cx`, `v = fy·y/z + cy`. (MuJoCo's
//!   `mjr_readPixels` returns rows bottom-up: the renderer flips them before handing images here.)
//! * **Rig frame**: origin midway between the two camera centres, +x from the left camera toward
//!   the right camera, +y down, +z forward (the bisector of the two optical axes). The left
//!   camera centre is at `(-b/2, 0, 0)`, the right one at `(+b/2, 0, 0)` (`b` = baseline).
//! * **Toe-in**: each camera is turned by `toe_in` about its own vertical (y) axis toward the
//!   other camera, so the optical axes converge in front of the rig: the left camera's axis is
//!   `(sin t, 0, cos t)` in the rig frame, the right camera's `(-sin t, 0, cos t)`. They cross at
//!   `z = (b/2)/tan t` (0.86 m for the default 0.12 m baseline and 4°): the paper's "-4° and +4°".
//! * **MuJoCo cameras** look along their −z axis with +y up: [`mujoco_camera_frame`] converts a
//!   CV camera pose into the pose a MuJoCo camera must have to see the same image.

use crate::math::{Iso3, Matrix3, Point2, Point3, UnitQuat, Vector3};
use serde::{Deserialize, Serialize};

/// What can go wrong in the stereo processing: inconsistent buffers or bad settings (a programming
/// or configuration error, never a property of the scene).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StereoError {
    /// An image or mask buffer has the wrong length.
    #[error("{what}: expected {expected} elements, found {found}")]
    BufferSize {
        /// Which buffer.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        found: usize,
    },
    /// Image dimensions that cannot be processed.
    #[error("image of {width}x{height} pixels: {reason}")]
    Dimensions {
        /// Width, pixels.
        width: usize,
        /// Height, pixels.
        height: usize,
        /// Why.
        reason: String,
    },
    /// A setting (rig, intrinsics, matcher) out of its range.
    #[error("setting `{field}`: expected {expected}")]
    Setting {
        /// The field.
        field: &'static str,
        /// What was expected, and what was found.
        expected: String,
    },
}

impl StereoError {
    /// Shorthand for [`StereoError::Setting`].
    pub(crate) fn setting(field: &'static str, expected: impl Into<String>) -> Self {
        StereoError::Setting {
            field,
            expected: expected.into(),
        }
    }
}

/// Pinhole intrinsics of an undistorted camera, in pixels (see the module docs for the pixel
/// convention: pixel centres at integer coordinates, row 0 at the top).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PinholeIntrinsics {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point, column coordinate, pixels.
    pub cx: f64,
    /// Principal point, row coordinate, pixels.
    pub cy: f64,
}

impl PinholeIntrinsics {
    /// The intrinsics of a MuJoCo camera: vertical field of view `fovy_deg` (degrees, the full
    /// angle from the top edge of the top row to the bottom edge of the bottom row, as MuJoCo's
    /// `fovy`), square pixels and the principal point at the image centre
    /// (`cx = (width - 1)/2`, `cy = (height - 1)/2` in the pixel-centre convention).
    ///
    /// # Errors
    /// [`StereoError::Setting`] when a dimension is zero or `fovy_deg` is not in (0, 180).
    pub fn from_fovy(width: usize, height: usize, fovy_deg: f64) -> Result<Self, StereoError> {
        if !(fovy_deg.is_finite() && fovy_deg > 0.0 && fovy_deg < 180.0) {
            return Err(StereoError::setting(
                "fovy_deg",
                format!("degrees in (0, 180), found {fovy_deg}"),
            ));
        }
        let fy = height as f64 / 2.0 / (fovy_deg.to_radians() / 2.0).tan();
        let k = PinholeIntrinsics {
            width,
            height,
            fx: fy,
            fy,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
        };
        k.validate()?;
        Ok(k)
    }

    /// Checks that the image is non-empty and the focal lengths and principal point are finite
    /// (focal lengths positive).
    ///
    /// # Errors
    /// [`StereoError::Setting`] naming the offending field.
    pub fn validate(&self) -> Result<(), StereoError> {
        if self.width == 0 || self.height == 0 || self.width > 1 << 15 || self.height > 1 << 15 {
            return Err(StereoError::setting(
                "width/height",
                format!("1..=32768 pixels each, found {}x{}", self.width, self.height),
            ));
        }
        for (field, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(StereoError::setting(
                    field,
                    format!("a positive focal length in pixels, found {v}"),
                ));
            }
        }
        for (field, v) in [("cx", self.cx), ("cy", self.cy)] {
            if !v.is_finite() {
                return Err(StereoError::setting(
                    field,
                    format!("a finite pixel coordinate, found {v}"),
                ));
            }
        }
        Ok(())
    }

    /// Number of pixels (`width * height`).
    pub fn pixel_count(&self) -> usize {
        self.width * self.height
    }

    /// The camera matrix `K` (maps camera-frame directions to homogeneous pixel coordinates).
    pub(crate) fn matrix(&self) -> Matrix3 {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Projects a camera-frame point (metres) to continuous pixel coordinates; `None` when the
    /// point is not in front of the camera (`z <= 0`). The result may lie outside the image.
    pub(crate) fn project(&self, p: &Point3) -> Option<Point2> {
        (p.z > 0.0).then(|| Point2::new(self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }

    /// The camera-frame ray direction through the continuous pixel `(u, v)`, scaled so that its
    /// z component is 1 (so `ray(u, v) * z` is the point at depth `z` along the optical axis).
    pub fn ray(&self, u: f64, v: f64) -> Vector3 {
        Vector3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0)
    }
}

/// A verged stereo camera pair: two identical pinhole cameras `baseline_m` apart, each turned by
/// `toe_in_deg` toward the other about its vertical axis (frames in the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StereoRig {
    /// Intrinsics shared by both cameras (default: 640x480, fovy 45°, so fx = fy ≈ 579.4 px).
    pub intrinsics: PinholeIntrinsics,
    /// Distance between the two camera centres, metres (default 0.12).
    pub baseline_m: f64,
    /// Rotation of each camera toward the other about its vertical axis, degrees (default 4,
    /// the paper's ±4°; 0 gives a parallel rig).
    pub toe_in_deg: f64,
    /// Rig frame → world (default: identity, i.e. the rig frame is the world frame).
    pub pose: Iso3,
}

impl Default for StereoRig {
    fn default() -> Self {
        let fy = 240.0 / (22.5f64.to_radians()).tan();
        StereoRig {
            intrinsics: PinholeIntrinsics {
                width: 640,
                height: 480,
                fx: fy,
                fy,
                cx: 319.5,
                cy: 239.5,
            },
            baseline_m: 0.12,
            toe_in_deg: 4.0,
            pose: Iso3::identity(),
        }
    }
}

impl StereoRig {
    /// Checks intrinsics, a positive finite baseline and a toe-in in [0, 45) degrees.
    ///
    /// # Errors
    /// [`StereoError::Setting`] naming the offending field.
    pub fn validate(&self) -> Result<(), StereoError> {
        self.intrinsics.validate()?;
        if !(self.baseline_m.is_finite() && self.baseline_m > 0.0) {
            return Err(StereoError::setting(
                "baseline_m",
                format!("a positive distance, found {}", self.baseline_m),
            ));
        }
        if !(self.toe_in_deg.is_finite() && (0.0..45.0).contains(&self.toe_in_deg)) {
            return Err(StereoError::setting(
                "toe_in_deg",
                format!("degrees in [0, 45), found {}", self.toe_in_deg),
            ));
        }
        Ok(())
    }

    /// The toe-in angle, radians.
    pub(crate) fn toe_in(&self) -> f64 {
        self.toe_in_deg.to_radians()
    }

    /// Left camera frame → rig frame: centre `(-b/2, 0, 0)`, turned by `+toe_in` about the rig's
    /// y axis (its optical axis leans toward +x, i.e. toward the right camera).
    pub(crate) fn left_in_rig(&self) -> Iso3 {
        Iso3::from_parts(
            Vector3::new(-self.baseline_m / 2.0, 0.0, 0.0).into(),
            UnitQuat::from_axis_angle(&Vector3::y_axis(), self.toe_in()),
        )
    }

    /// Right camera frame → rig frame: centre `(+b/2, 0, 0)`, turned by `-toe_in` about y.
    pub(crate) fn right_in_rig(&self) -> Iso3 {
        Iso3::from_parts(
            Vector3::new(self.baseline_m / 2.0, 0.0, 0.0).into(),
            UnitQuat::from_axis_angle(&Vector3::y_axis(), -self.toe_in()),
        )
    }

    /// Left camera frame → world (CV camera convention: x right, y down, z forward).
    pub fn left_camera_pose(&self) -> Iso3 {
        self.pose * self.left_in_rig()
    }

    /// Right camera frame → world (CV camera convention: x right, y down, z forward).
    pub fn right_camera_pose(&self) -> Iso3 {
        self.pose * self.right_in_rig()
    }

    /// The distance in front of the rig (rig z, metres) where the two optical axes cross;
    /// infinite for a parallel rig.
    #[cfg(test)]
    pub(crate) fn convergence_distance_m(&self) -> f64 {
        let t = self.toe_in().tan();
        if t > 0.0 {
            self.baseline_m / 2.0 / t
        } else {
            f64::INFINITY
        }
    }
}

/// Converts a camera → world pose in the CV convention (x right, y down, looking along +z) into
/// the pose of a MuJoCo camera that renders the same image (x right, y up, looking along −z):
/// a rotation by 180° about the camera's x axis, `cv_pose * Rx(π)`. The camera centre is kept.
pub(crate) fn mujoco_camera_frame(cv_pose: &Iso3) -> Iso3 {
    cv_pose * Iso3::rotation(Vector3::x() * std::f64::consts::PI)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_fovy_matches_mujoco_convention() {
        let k = PinholeIntrinsics::from_fovy(640, 480, 45.0).unwrap();
        // The top edge of the top row (v = -0.5) is at half the field of view above the axis.
        let up = k.ray(k.cx, -0.5);
        assert!((up.y.atan2(up.z).to_degrees() + 22.5).abs() < 1e-9);
        assert_eq!(k.fx, k.fy);
        assert_eq!((k.cx, k.cy), (319.5, 239.5));
        assert_eq!(k, StereoRig::default().intrinsics);
        assert!(PinholeIntrinsics::from_fovy(640, 480, 0.0).is_err());
        assert!(PinholeIntrinsics::from_fovy(640, 480, 180.0).is_err());
        assert!(PinholeIntrinsics::from_fovy(0, 480, 45.0).is_err());
        assert!(PinholeIntrinsics::from_fovy(640, 480, f64::NAN).is_err());
    }

    #[test]
    fn project_and_ray_are_inverse() {
        let k = PinholeIntrinsics::from_fovy(320, 240, 60.0).unwrap();
        let p = Point3::new(0.1, -0.05, 0.8);
        let uv = k.project(&p).unwrap();
        let back = k.ray(uv.x, uv.y) * p.z;
        assert!((back - p.coords).norm() < 1e-12);
        assert!(k.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
        let h = k.matrix() * p.coords;
        assert!((h.x / h.z - uv.x).abs() < 1e-12 && (h.y / h.z - uv.y).abs() < 1e-12);
    }

    #[test]
    fn cameras_converge_toward_each_other() {
        let rig = StereoRig {
            pose: Iso3::new(Vector3::new(1.0, 2.0, 3.0), Vector3::new(0.3, -0.2, 0.1)),
            ..Default::default()
        };
        rig.validate().unwrap();
        let l = rig.left_in_rig();
        let r = rig.right_in_rig();
        assert!((l.translation.vector - Vector3::new(-0.06, 0.0, 0.0)).norm() < 1e-12);
        assert!((r.translation.vector - Vector3::new(0.06, 0.0, 0.0)).norm() < 1e-12);
        let (al, ar) = (l.rotation * Vector3::z(), r.rotation * Vector3::z());
        assert!(
            al.x > 0.0 && ar.x < 0.0,
            "left looks right-ward, right looks left-ward"
        );
        assert!((al.x.asin().to_degrees() - 4.0).abs() < 1e-9);
        // Both optical axes pass through the convergence point.
        let zc = rig.convergence_distance_m();
        let c = Point3::new(0.0, 0.0, zc);
        for cam in [l, r] {
            let pc = cam.inverse() * c;
            assert!(pc.x.abs() < 1e-12 && pc.y.abs() < 1e-12 && pc.z > 0.0);
        }
        // The world poses are the rig pose composed with the in-rig poses.
        let pw = rig.left_camera_pose() * Point3::origin();
        assert!((pw - rig.pose * Point3::new(-0.06, 0.0, 0.0)).norm() < 1e-12);
        assert!(
            (rig.right_camera_pose() * Point3::origin() - rig.pose * Point3::new(0.06, 0.0, 0.0)).norm()
                < 1e-12
        );
    }

    #[test]
    fn mujoco_frame_looks_along_minus_z_with_y_up() {
        let cv = Iso3::new(Vector3::new(0.5, -0.2, 1.0), Vector3::new(0.2, 0.4, -0.7));
        let mj = mujoco_camera_frame(&cv);
        assert!((mj.translation.vector - cv.translation.vector).norm() < 1e-12);
        let (fwd_cv, fwd_mj) = (cv.rotation * Vector3::z(), mj.rotation * -Vector3::z());
        assert!((fwd_cv - fwd_mj).norm() < 1e-12);
        let (down_cv, up_mj) = (cv.rotation * Vector3::y(), mj.rotation * Vector3::y());
        assert!((down_cv + up_mj).norm() < 1e-12);
        assert!(((cv.rotation * Vector3::x()) - (mj.rotation * Vector3::x())).norm() < 1e-12);
    }

    #[test]
    fn bad_rigs_are_rejected() {
        for rig in [
            StereoRig {
                baseline_m: 0.0,
                ..Default::default()
            },
            StereoRig {
                baseline_m: f64::NAN,
                ..Default::default()
            },
            StereoRig {
                toe_in_deg: -1.0,
                ..Default::default()
            },
            StereoRig {
                toe_in_deg: 50.0,
                ..Default::default()
            },
        ] {
            assert!(rig.validate().is_err());
        }
        assert!(
            StereoRig {
                toe_in_deg: 0.0,
                ..Default::default()
            }
            .convergence_distance_m()
            .is_infinite()
        );
    }

    #[test]
    fn partial_config_loads_with_defaults() {
        let rig: StereoRig = serde_json::from_str(r#"{"baseline_m": 0.2}"#).unwrap();
        assert_eq!(rig.baseline_m, 0.2);
        assert_eq!(rig.toe_in_deg, 4.0);
    }
}
