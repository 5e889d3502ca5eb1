//! The simulated stereo camera's processing: two images from cameras verged by ±4° (the paper's
//! Sec. 2) → rectification → dense stereo (semi-global matching, census cost) → points.
//!
//! Pure Rust on image buffers; rendering the two images is done elsewhere. The pieces, in order:
//! `crate::geometry::camera` (intrinsics, camera frames, MuJoCo camera frame conversion, the
//! settings error, re-exported here), `rectify` (homography
//! per image), `matching` (SGM), [`mod@triangulate`] (disparity → world points, quality against a
//! true depth image, and the whole chain in [`StereoPipeline`]).

pub(crate) mod matching;
pub(crate) mod rectify;
pub mod render;
pub mod triangulate;

pub(crate) use crate::geometry::camera::mujoco_camera_frame;
pub use crate::geometry::camera::{PinholeIntrinsics, StereoError, StereoRig};
pub use matching::{DisparityMap, SgmPaths, SgmSettings, Subpixel, compute_disparity};

pub use rectify::{RectifiedImage, StereoRectification};

pub use render::{RenderError, RenderedView, ViewRenderer, render_views, to_gray};
pub(crate) use triangulate::triangulated_source_pixels;
pub use triangulate::{StereoFrame, StereoPipeline, StereoQuality, stereo_quality, triangulate};
