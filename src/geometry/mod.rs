//! Pure geometry shared by several layers, below all of them: the planar convex hull and its
//! minimum-area rectangle ([`hull`]: the planner's grasp points, the segmentation's top views and
//! the plan figure) and the camera models (`camera`, with `sim`: pinhole intrinsics, the verged stereo rig,
//! CV ↔ MuJoCo camera frames; used by the world's MJCF cameras and the stereo processing).
//!
//! Depends on [`crate::math`] only.

#[cfg(feature = "sim")]
pub(crate) mod camera;
pub mod hull;
