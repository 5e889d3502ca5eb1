//! The settings of a trial: home pose, motion, speeds, the close, the lift and hold, the limits.

use crate::exec::ik::DOF;
use crate::exec::motion::MotionSettings;
use serde::{Deserialize, Serialize};

/// Settings of a trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrialSettings {
    /// Start configuration of the arm, radians. Default (0, 0.3, 0, 1.3, 0, 1.5, 0): elbow up,
    /// hand pointing down about 0.3 m above the base plane and 0.38 m in front of the base. The
    /// scans are taken with the arm here; [`crate::exec::reach::arm_in_view`] counts what of it the
    /// sensors' view volumes contain.
    pub home_q: [f64; DOF],
    /// Also try the other rolls of the planner's collision-free range when the planned pose is
    /// out of the arm's reach or its path is blocked. Default true.
    pub try_free_range: bool,
    /// IK, pre-grasp, approach, lift and path planning.
    pub motion: MotionSettings,
    /// Peak joint speed of transit motions as a fraction of the URDF `velocity`. Default 0.4.
    pub joint_speed_fraction: f64,
    /// Rated joint speeds, rad/s (the URDF's `velocity`; the MuJoCo model does not carry them, see
    /// [`TrialSettings::for_arm`]). Default 1.2, 1.2, 1.5, 1.5, 2, 2, 2 (`models/arm.urdf`).
    pub joint_speed_limits: [f64; DOF],
    /// Shortest transit segment, seconds. Default 0.3.
    pub min_segment_s: f64,
    /// Peak tcp speed of the approach, m/s. Default 0.08.
    pub approach_speed_mps: f64,
    /// Peak tcp speed of the lift, m/s. Default 0.08.
    pub lift_speed_mps: f64,
    /// Hold time after the lift, simulated seconds. Default 5.
    pub hold_time_s: f64,
    /// Smallest rise of the object for a success, metres. Default 0.08.
    pub success_min_lift_m: f64,
    /// Arm at rest: every joint within this of its setpoint, radians. Default 0.002.
    pub settle_tolerance_rad: f64,
    /// Arm at rest: every joint slower than this, rad/s. Default 0.02.
    pub settle_speed_radps: f64,
    /// Longest wait for the arm to come to rest after a motion, seconds. Default 1.0.
    pub settle_timeout_s: f64,
    /// Grip force of each finger, newtons; `None` uses the gripper's `grip_force_n`. Default None.
    pub grip_force_n: Option<f64>,
    /// Fingers at rest: both slower than this, m/s. Default 0.002.
    pub close_still_mps: f64,
    /// ... for this long, seconds. Default 0.05.
    pub close_still_time_s: f64,
    /// Longest close, seconds. Default 1.5.
    pub close_timeout_s: f64,
    /// Stiffness of the finger opening servo (on the force motors) while the hand is open, N/m.
    /// Default 1000.
    pub finger_kp_n_per_m: f64,
    /// Slack of "between the pads": |y of the object's centre in the hand| ≤ opening/2 + this,
    /// metres. Default 0.005.
    pub between_pads_tolerance_m: f64,
    /// Largest motion of the object relative to the hand after the lift began, metres. Default 0.02.
    pub slip_distance_m: f64,
    /// Longest time a pad may lose contact with the object, seconds. Default 0.05.
    pub contact_loss_time_s: f64,
    /// Losing the object this early in the lift counts as missed, seconds. Default 0.2.
    pub lift_start_s: f64,
    /// Wall-clock limit of the whole trial, seconds. Default 60.
    pub wall_time_limit_s: f64,
    /// Simulated-time limit of the whole trial, seconds. Default 60.
    pub sim_time_limit_s: f64,
    /// A robot joint further than this beyond its range (radians or metres) means the simulation
    /// broke down (e.g. a finger tunnelled through the object). Default 0.02.
    pub limit_violation_tolerance: f64,
    /// Keyframe of the model to start from (e.g. objects already settled), before the arm is put
    /// at home. Default None (the model's default pose).
    pub keyframe: Option<usize>,
}

impl Default for TrialSettings {
    fn default() -> Self {
        TrialSettings {
            home_q: [0.0, 0.3, 0.0, 1.3, 0.0, 1.5, 0.0],
            try_free_range: true,
            motion: MotionSettings::default(),
            joint_speed_fraction: 0.4,
            joint_speed_limits: [1.2, 1.2, 1.5, 1.5, 2.0, 2.0, 2.0],
            min_segment_s: 0.3,
            approach_speed_mps: 0.08,
            lift_speed_mps: 0.08,
            hold_time_s: 5.0,
            success_min_lift_m: 0.08,
            settle_tolerance_rad: 0.002,
            settle_speed_radps: 0.02,
            settle_timeout_s: 1.0,
            grip_force_n: None,
            close_still_mps: 0.002,
            close_still_time_s: 0.05,
            close_timeout_s: 1.5,
            finger_kp_n_per_m: 1000.0,
            between_pads_tolerance_m: 0.005,
            slip_distance_m: 0.02,
            contact_loss_time_s: 0.05,
            lift_start_s: 0.2,
            wall_time_limit_s: 60.0,
            sim_time_limit_s: 60.0,
            limit_violation_tolerance: 0.02,
            keyframe: None,
        }
    }
}

impl TrialSettings {
    /// The defaults with the joint speed limits of `arm` (its URDF `velocity`).
    pub fn for_arm(arm: &crate::world::arm::ArmModel) -> Self {
        TrialSettings {
            joint_speed_limits: arm.velocity_limits(),
            ..TrialSettings::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_speed_limits_are_the_shipped_urdf_ones() {
        let arm = crate::world::arm::ArmModel::default_arm();
        assert_eq!(TrialSettings::default().joint_speed_limits, arm.velocity_limits());
        assert_eq!(
            TrialSettings::for_arm(&arm).joint_speed_limits,
            arm.velocity_limits()
        );
    }

    #[test]
    fn partial_settings_keep_defaults() {
        let s: TrialSettings = toml::from_str("hold_time_s = 2.0\n[motion]\nlift_height_m = 0.05").unwrap();
        assert_eq!(s.hold_time_s, 2.0);
        assert_eq!(s.motion.lift_height_m, 0.05);
        assert_eq!(s.success_min_lift_m, 0.08);
    }
}
