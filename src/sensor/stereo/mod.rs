//! The simulated stereo camera's processing: two images from cameras verged by ±4° (the paper's
//! Sec. 2) → rectification → dense stereo (semi-global matching, census cost) → points.
//!
//! Pure Rust on image buffers; rendering the two images is done elsewhere. The pieces, in order:
//! [`rig`] (intrinsics, camera frames, MuJoCo camera frame conversion), [`mod@rectify`] (homography
//! per image), [`matching`] (SGM), [`mod@triangulate`] (disparity → world points, quality against a
//! true depth image, and the whole chain in [`StereoPipeline`]).

pub mod matching;
pub mod rectify;
pub mod render;
pub mod rig;
pub mod triangulate;

pub use matching::{
    Census, DisparityMap, SgmMatcher, SgmPaths, SgmSettings, Subpixel, census_transform, compute_disparity,
    compute_disparity_masked, remove_speckles,
};
pub use rectify::{RectifiedImage, RectifyMap, StereoRectification, homography, rectify, rgb_to_gray};
pub use render::{RenderError, RenderedView, ViewRenderer, render_views, to_gray};
pub use rig::{PinholeIntrinsics, StereoRig, mujoco_camera_frame};
pub use triangulate::{
    StereoFrame, StereoPipeline, StereoQuality, depth_map_from_disparity, disparity_map_from_source_depth,
    stereo_quality, triangulate, triangulate_organised, triangulated_source_pixels,
};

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
    pub fn setting(field: &'static str, expected: impl Into<String>) -> Self {
        StereoError::Setting {
            field,
            expected: expected.into(),
        }
    }
}
