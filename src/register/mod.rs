//! Registration of one cloud onto another: point-to-plane ICP, used to correct the stereo →
//! laser calibration error (the laser cloud is the reference, as in the paper's section 2).
//!
//! # Examples
//!
//! Register a copy of a synthetic table scan that is off by 1 cm and 1° (as a stereo cloud off
//! by its calibration error) back onto the original. [`register`] estimates the target's local
//! planes itself when the cloud has no normals; the result maps source points into the target's
//! frame (metres, radians).
//!
//! ```
//! use graspsim::cloud::synthetic::synthetic_table_scene;
//! use graspsim::math::{Iso3, Vector3};
//! use graspsim::register::{IcpSettings, pose_distance, register};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let (target, _) = synthetic_table_scene(20_000, 9); // world frame, metres
//! let error = Iso3::new(Vector3::new(0.01, -0.005, 0.003), Vector3::z() * 1f64.to_radians());
//! let mut source = target.clone();
//! source.transform(&error);
//!
//! let result = register(&source, &target, &Iso3::identity(), &IcpSettings::default())?;
//! let (metres, radians) = pose_distance(&result.transform, &error.inverse());
//! assert!(metres < 0.001 && radians < 0.1f64.to_radians(), "{metres} m, {radians} rad");
//! assert!(result.rmse_m < 0.002); // about the scan's 1 mm noise
//! # Ok(())
//! # }
//! ```

pub mod icp;

pub use icp::{
    IcpError, IcpResult, IcpSettings, RobustKernel, icp_point_to_local_planes, icp_point_to_plane,
    pose_distance, register,
};
