//! The simulated stereo camera's processing: two images from cameras verged by ±4° (the paper's
//! Sec. 2) → rectification → dense stereo (semi-global matching, census cost) → points.
//!
//! Pure Rust on image buffers; rendering the two images is done elsewhere. The pieces, in order:
//! [`crate::geometry::camera`] (intrinsics, camera frames, MuJoCo camera frame conversion, the
//! settings error, re-exported here), [`mod@rectify`] (homography
//! per image), [`matching`] (SGM), [`mod@triangulate`] (disparity → world points, quality against a
//! true depth image, and the whole chain in [`StereoPipeline`]).

pub mod matching;
pub mod rectify;
pub mod render;
pub mod triangulate;

pub use crate::geometry::camera::{PinholeIntrinsics, StereoError, StereoRig, mujoco_camera_frame};
pub use matching::{
    Census, DisparityMap, SgmMatcher, SgmPaths, SgmSettings, Subpixel, census_transform, compute_disparity,
    compute_disparity_masked, remove_speckles,
};
pub use rectify::{RectifiedImage, RectifyMap, StereoRectification, homography, rectify, rgb_to_gray};
pub use render::{RenderError, RenderedView, ViewRenderer, render_views, to_gray};
pub use triangulate::{
    StereoFrame, StereoPipeline, StereoQuality, depth_map_from_disparity, disparity_map_from_source_depth,
    stereo_quality, triangulate, triangulate_organised, triangulated_source_pixels,
};
