//! Registration of one cloud onto another: point-to-plane ICP, used to correct the stereo →
//! laser calibration error (the laser cloud is the reference, as in the paper's section 2).

pub mod icp;

pub use icp::{
    IcpError, IcpResult, IcpSettings, RobustKernel, icp_point_to_local_planes, icp_point_to_plane,
    pose_distance, register,
};
