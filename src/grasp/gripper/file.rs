//! The gripper's TOML file (`models/grippers/NAME.toml`): what a URDF does not say (the TCP, the
//! joints that close the hand, force, friction, opening range, masses, the mount on the arm's
//! flange), read and checked. The URDF it names holds the shapes and the joints
//! ([`super::compile`] puts the two together).

use crate::error::{Error, Result};
use crate::validate::Check;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A pose given as URDF gives one: `xyz` in metres, `rpy` fixed-axis roll, pitch, yaw in radians.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Translation, metres.
    pub xyz: [f64; 3],
    /// Rotation: roll about x, pitch about y, yaw about z (fixed axes, applied in that order),
    /// radians.
    #[serde(default)]
    pub rpy: [f64; 3],
}

/// The tool centre point: a pose in one of the URDF's links. The hand frame is this pose: origin
/// at the TCP, +y the closing axis (the `thumb` finger at -y), +z the approach direction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TcpSpec {
    /// The link the pose is given in (the root link or a link fixed to it).
    pub link: String,
    /// Translation in that link, metres.
    pub xyz: [f64; 3],
    /// Rotation in that link (URDF rpy), radians.
    #[serde(default)]
    pub rpy: [f64; 3],
}

/// The two joints that close the hand (URDF joint names).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FingerJoints {
    /// The joint whose finger moves towards -y of the hand frame as the hand opens.
    pub thumb: String,
    /// The joint whose finger moves towards +y of the hand frame as the hand opens.
    pub index: String,
}

/// `models/grippers/NAME.toml` as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperFile {
    /// A name for reports.
    pub name: String,
    /// The URDF with the hand's links, joints and collision shapes, relative to this file's folder.
    pub urdf: String,
    /// Widest gap between the fingertip pads, metres.
    pub max_opening_m: f64,
    /// Force each finger holds an object with, newtons.
    pub grip_force_n: f64,
    /// Actuator force limit, newtons.
    pub max_grip_force_n: f64,
    /// Smallest controllable pinch force, newtons.
    pub min_grip_force_n: f64,
    /// Sliding friction coefficient of the fingers.
    pub finger_friction: f64,
    /// Mass of one finger, kg (spread over its collision shapes by volume).
    pub finger_mass_kg: f64,
    /// Mass of the hand without its fingers, kg (spread over its collision shapes by volume).
    pub palm_mass_kg: f64,
    /// The narrowest approach: the smallest extra opening beyond the planned width, metres.
    pub approach_clearance_m: f64,
    /// The joints that close the hand.
    pub fingers: FingerJoints,
    /// Links of the hand body whose shapes are the wrist (the others are the palm); default none.
    #[serde(default)]
    pub wrist_links: Vec<String>,
    /// The TCP, in one of the URDF's links.
    pub tcp: TcpSpec,
    /// The hand frame (TCP) in the arm's flange frame (+z out of the flange).
    pub mount: PoseSpec,
}

impl GripperFile {
    /// Checks every number through [`Check`]: finite, > 0 where a size, mass, force or friction,
    /// >= 0 where a length may vanish, force limits ordered, the opening at most half a metre.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `path` and the field.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let c = Check::new(path);
        if self.name.trim().is_empty() {
            return Err(c.fail("name", "a non-empty name for reports"));
        }
        if self.urdf.trim().is_empty() {
            return Err(c.fail("urdf", "the file name of the hand's URDF, relative to this file"));
        }
        c.positive("max_opening_m", self.max_opening_m)?;
        c.in_range("max_opening_m", self.max_opening_m, 0.0, 0.5)?; // a hand, not a crane
        c.positive("grip_force_n", self.grip_force_n)?;
        c.positive("max_grip_force_n", self.max_grip_force_n)?;
        c.positive("min_grip_force_n", self.min_grip_force_n)?;
        c.positive("finger_friction", self.finger_friction)?;
        c.positive("finger_mass_kg", self.finger_mass_kg)?;
        c.positive("palm_mass_kg", self.palm_mass_kg)?;
        c.non_negative("approach_clearance_m", self.approach_clearance_m)?;
        if self.fingers.thumb == self.fingers.index {
            return Err(c.fail("fingers.index", "a joint other than `fingers.thumb`"));
        }
        c.at("tcp").finite_all("xyz", &self.tcp.xyz)?;
        c.at("tcp").finite_all("rpy", &self.tcp.rpy)?;
        c.at("mount").finite_all("xyz", &self.mount.xyz)?;
        c.at("mount").finite_all("rpy", &self.mount.rpy)?;
        c.in_range(
            "mount.xyz",
            self.mount.xyz.iter().map(|v| v.abs()).fold(0.0, f64::max),
            0.0,
            0.5,
        )?;
        if !(self.min_grip_force_n <= self.grip_force_n && self.grip_force_n <= self.max_grip_force_n) {
            return Err(Error::invalid(
                path,
                "grip_force_n",
                format!(
                    "min_grip_force_n <= grip_force_n <= max_grip_force_n, found {} <= {} <= {}",
                    self.min_grip_force_n, self.grip_force_n, self.max_grip_force_n
                ),
            ));
        }
        Ok(())
    }
}
