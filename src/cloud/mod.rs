//! Point clouds and the planner's pre-processing: geometric filter, smoothing (MLS), normals,
//! the spatial grid they share, and a synthetic table-scene generator for tests and benchmarks.

pub mod filter;
pub(crate) mod grid;
pub mod normals;
pub(crate) mod point_cloud;
pub mod preprocess;
pub mod smooth;
pub(crate) mod spacing;
pub mod synthetic;

pub use point_cloud::{PointCloud, PointSource};
