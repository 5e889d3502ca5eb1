//! Ground-truth labels of a simulated cloud, from MuJoCo's geom ids: which object each point of an
//! [`Acquisition`]'s cloud belongs to, so a segmentation of a simulated cloud can be scored.
//!
//! # Convention (PCL's `label` field)
//! `0` nothing: an invalid point, a laser mixed pixel or spurious outlier, a point of the robot or
//! of no geom; `1` the table; `2 + i` the scene's object `i` in scene order (the instance order of
//! [`crate::world::Scene::objects`]). See [`crate::world::GeomRole::label`].
//!
//! # Where each point's geom comes from
//! * **Laser**: the geom the point's ray hit (MuJoCo's `mj_multiRay` reports it), except mixed
//!   pixels and outliers, which lie on no surface and get 0.
//! * **Stereo**: the geom seen by the point's pixel in the *left* camera, found by casting the
//!   pixel's ray from the true left camera centre through the pixel centre against the geoms the
//!   camera renders (groups 0-2). A point is labelled by the pixel it was triangulated from, not by
//!   where it lies: a point whose disparity is wrong (a bad match at an occlusion edge, a
//!   textureless patch) carries the label of what its left pixel shows although it may lie off that
//!   surface, in front of or behind it. This is the honest reading of "ground truth" for a
//!   correspondence-based sensor: the label says what the point was meant to measure.
//!
//! The fused (`both`) cloud is the laser points followed by the (registered) stereo points, and
//! its labels follow the same order.

use crate::math::Vector3;
use crate::sensor::acquire::Acquisition;
use crate::sensor::laser::{RayFilter, multi_ray};
use crate::sensor::stereo::PinholeIntrinsics;
use crate::world::{CompiledScene, LABEL_NONE};
use mujoco_rs::prelude::MjData;
use mujoco_rs::wrappers::mj_model::traits::ModelType;

/// Geom groups the stereo cameras render (objects 0, robot 1, table 2), as the renderer draws.
const CAMERA_GEOMGROUP: [u8; 6] = [1, 1, 1, 0, 0, 0];
/// Farthest surface a camera ray is cast to, metres (the renderer's far plane, `zfar` in the MJCF).
const CAMERA_CUTOFF_M: f64 = 20.0;

/// Why labels could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LabelError {
    /// The acquisition's ground truth does not cover its cloud.
    #[error("ground truth for {truth} points, the cloud has {cloud}")]
    Mismatch {
        /// Points the ground truth covers.
        truth: usize,
        /// Points of the cloud.
        cloud: usize,
    },
    /// A source pixel outside the camera's image.
    #[error("stereo pixel {pixel} outside the {width}x{height} image")]
    PixelOutOfRange {
        /// The pixel index.
        pixel: usize,
        /// Image width, pixels.
        width: usize,
        /// Image height, pixels.
        height: usize,
    },
}

/// The label of every point of `acq.cloud` (see the module docs), one per point in cloud order.
///
/// `data` must hold the state the acquisition was sensed in (sensing does not step it);
/// `intrinsics` are the stereo cameras' (from [`crate::world::Models::stereo_rig`]).
///
/// # Errors
/// [`LabelError`] when the acquisition's ground truth does not match its cloud.
pub fn point_labels<M: ModelType>(
    acq: &Acquisition,
    compiled: &CompiledScene,
    data: &mut MjData<M>,
    intrinsics: &PinholeIntrinsics,
) -> Result<Vec<u32>, LabelError> {
    let geom_labels = compiled.geom_labels();
    let of_geom = |g: Option<usize>| g.and_then(|g| geom_labels.get(g).copied()).unwrap_or(LABEL_NONE);
    let mut labels: Vec<u32> = acq.laser_geoms.iter().flatten().map(|&g| of_geom(g)).collect();
    if let Some((pixels, camera)) = &acq.stereo_pixels {
        let geoms = pixel_geoms(pixels, camera, intrinsics, data)?;
        labels.extend(geoms.into_iter().map(of_geom));
    }
    if labels.len() != acq.cloud.len() {
        return Err(LabelError::Mismatch {
            truth: labels.len(),
            cloud: acq.cloud.len(),
        });
    }
    Ok(labels)
}

/// The geom each pixel's ray from the camera centre hits first (`None`: no pixel, or nothing hit).
fn pixel_geoms<M: ModelType>(
    pixels: &[Option<usize>],
    camera: &crate::math::Iso3,
    intrinsics: &PinholeIntrinsics,
    data: &mut MjData<M>,
) -> Result<Vec<Option<usize>>, LabelError> {
    let (w, h) = (intrinsics.width, intrinsics.height);
    let cast: Vec<usize> = pixels.iter().flatten().copied().collect();
    let mut directions = Vec::with_capacity(cast.len());
    for &p in &cast {
        if p >= w * h {
            return Err(LabelError::PixelOutOfRange {
                pixel: p,
                width: w,
                height: h,
            });
        }
        let d: Vector3 = (camera.rotation * intrinsics.ray((p % w) as f64, (p / w) as f64)).normalize();
        directions.push([d.x, d.y, d.z]);
    }
    let o = camera.translation.vector;
    let filter = RayFilter {
        geomgroup: CAMERA_GEOMGROUP,
        include_static: true,
        body_exclude: None,
    };
    let geom = multi_ray(data, [o.x, o.y, o.z], &directions, &filter, CAMERA_CUTOFF_M).geom;
    let mut hits = geom.into_iter().map(|g| usize::try_from(g).ok());
    Ok(pixels
        .iter()
        .map(|p| p.and_then(|_| hits.next().flatten()))
        .collect())
}
