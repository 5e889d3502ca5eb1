//! The robot arm: `models/arm.urdf` read and validated, forward kinematics, and the MJCF fragment
//! of the arm with the calliper hand.
//!
//! One source of truth: the URDF. [`ArmModel::load`] reads it with urdf-rs and checks that it is a
//! chain of exactly seven revolute joints (with limits, masses and inertias) ending in a fixed
//! joint to the flange link. [`ArmModel::forward_kinematics`] is pure Rust (nalgebra) on the URDF's
//! origins and axes; [`arm_mjcf`] turns the same data into MuJoCo bodies, so the kinematics the
//! planner and the tests compute agree with what MuJoCo simulates.
//!
//! # MJCF conventions (the names the scene, the campaign and the trial rely on)
//! * bodies `arm_base` (fixed at the `base` pose), `arm_link1` .. `arm_link7`, `hand`,
//!   `hand_thumb`, `hand_index`; hinge joints `arm_j1` .. `arm_j7` in chain order (whatever the
//!   URDF calls them); slide joints `finger_thumb`, `finger_index` whose qpos is the half-opening
//!   (each pad's inner face at ∓qpos along hand y; range 0 ..= max_opening/2).
//! * position actuators `arm_a1` .. `arm_a7` (ctrl = joint angle setpoint in radians, ctrlrange =
//!   joint limits, forcerange = ±URDF effort); force actuators `grip_thumb`, `grip_index`
//!   (motors, gear −1 on the opening coordinate, so **positive ctrl closes** with ctrl newtons;
//!   ctrlrange and forcerange ±max_grip_force).
//! * sites `arm_flange` (URDF flange frame, on `arm_link7`), `flange` (the same point, on the
//!   hand), `tcp` (the hand frame of [`crate::grasp::gripper`]: origin midway between the pads,
//!   +y closing axis, +z approach).
//! * geoms: `arm_base_c0`, `arm_link{i}_c{k}` (URDF collision shapes), `hand_palm`, `hand_wrist`,
//!   `pad_thumb`, `pad_index` (exactly
//!   [`GripperSpec::shapes`](crate::grasp::gripper::GripperSpec::shapes)); all robot geoms and
//!   sites in group 1 (the laser ignores group 1).
//! * the fragment needs `<compiler angle="radian"/>` ([`ArmMjcf::compiler`]); orientations are
//!   written as quaternions, joint ranges in radians.
//!
//! The code, by concern:
//! - this file: the arm's types ([`ArmModel`], [`ArmLink`], [`LinkInertial`], [`LinkShape`]) and
//!   forward kinematics;
//! - `urdf`: reading the URDF, checking the chain and converting joints, inertials and collision
//!   shapes;
//! - `mjcf`: the MJCF fragment of the arm with the hand ([`arm_mjcf`], [`ArmMjcf`]) and the drive
//!   parameters the URDF does not carry;
//! - `inertia`: the mass properties of the hand's solid parts.

mod inertia;
mod mjcf;
mod urdf;

use crate::error::{Error, Result};
use crate::math::{Iso3, Matrix3, UnitQuat, Vector3};
use nalgebra::Unit;
use std::path::{Path, PathBuf};

use urdf::build_arm;

pub use mjcf::{ArmMjcf, arm_mjcf, hand_document};

/// Number of arm joints.
pub(crate) const ARM_DOF: usize = 7;

/// Mass properties of a link, from the URDF's `<inertial>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkInertial {
    /// Mass, kg.
    pub mass: f64,
    /// Frame of the inertia tensor (origin at the centre of mass) in the link frame.
    pub frame: Iso3,
    /// Inertia tensor about the centre of mass in `frame`, kg m².
    pub inertia: Matrix3,
}

impl LinkInertial {
    /// The inertia tensor expressed in the link frame's axes (still about the centre of mass).
    pub(crate) fn inertia_in_link_axes(&self) -> Matrix3 {
        let r = self.frame.rotation.to_rotation_matrix();
        r.matrix() * self.inertia * r.matrix().transpose()
    }
}

/// A primitive collision shape of a link, in the link frame (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkShape {
    /// A box with half extents.
    Box {
        /// Centre pose in the link frame.
        pose: Iso3,
        /// Half extents.
        half: Vector3,
    },
    /// A cylinder along its local z.
    Cylinder {
        /// Centre pose in the link frame.
        pose: Iso3,
        /// Radius.
        radius: f64,
        /// Half length.
        half_length: f64,
    },
    /// A capsule along its local z (half length of the cylindrical part).
    Capsule {
        /// Centre pose in the link frame.
        pose: Iso3,
        /// Radius.
        radius: f64,
        /// Half length of the cylinder between the caps.
        half_length: f64,
    },
    /// A sphere.
    Sphere {
        /// Centre pose in the link frame.
        pose: Iso3,
        /// Radius.
        radius: f64,
    },
}

/// One moving link with the revolute joint that moves it.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmLink {
    /// The URDF link name.
    pub link_name: String,
    /// The URDF joint name.
    pub joint_name: String,
    /// Pose of the joint frame (= this link's frame at q = 0) in the parent link's frame.
    pub origin: Iso3,
    /// Unit joint axis in this link's frame.
    pub axis: Unit<Vector3>,
    /// Lower joint limit, radians.
    pub lower: f64,
    /// Upper joint limit, radians.
    pub upper: f64,
    /// Rated joint torque (URDF `effort`), N m.
    pub effort: f64,
    /// Rated joint speed (URDF `velocity`), rad/s.
    pub velocity: f64,
    /// Viscous joint damping (URDF `<dynamics damping>`), N m s/rad.
    pub damping: f64,
    /// Coulomb joint friction (URDF `<dynamics friction>`), N m.
    pub friction: f64,
    /// Mass properties.
    pub inertial: LinkInertial,
    /// Collision primitives.
    pub shapes: Vec<LinkShape>,
}

/// The validated arm: a fixed base link, seven revolute links in a chain, a flange frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmModel {
    /// The file it was read from (for messages).
    pub source: PathBuf,
    /// The URDF robot name.
    pub name: String,
    /// The URDF name of the root (base) link.
    pub base_name: String,
    /// Mass properties of the base link, when it has any (it does not move).
    pub base_inertial: Option<LinkInertial>,
    /// Collision primitives of the base link, base frame.
    pub base_shapes: Vec<LinkShape>,
    /// The seven moving links, base to tip.
    pub links: Vec<ArmLink>,
    /// The URDF name of the flange link.
    pub flange_name: String,
    /// Flange frame in the frame of the last link.
    pub flange: Iso3,
}

impl ArmModel {
    /// Reads and validates an arm URDF.
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be read; [`Error::Invalid`] naming the file, the element
    /// (`joint \`name\`.limit`, `link \`name\`.inertial.mass`, ...) and what was expected when the
    /// text is not URDF, the joints do not form one chain of seven revolute joints ending in a fixed
    /// flange joint, a limit, mass or inertia is missing or implausible, or a collision shape is not
    /// a primitive.
    pub fn load(path: &Path) -> Result<ArmModel> {
        let text = crate::error::read_text(path)?;
        Self::from_urdf_str(path, &text)
    }

    /// The arm shipped in `models/arm.urdf` (compiled in, so the library works anywhere).
    ///
    /// # Panics
    /// Never for the shipped file (a unit test loads it).
    pub fn default_arm() -> ArmModel {
        let text = include_str!("../../../models/arm.urdf");
        Self::from_urdf_str(Path::new("models/arm.urdf"), text).expect("shipped arm URDF is valid")
    }

    /// Parses and validates URDF text; `path` only names the source in errors.
    ///
    /// # Errors
    /// As [`ArmModel::load`].
    pub fn from_urdf_str(path: &Path, text: &str) -> Result<ArmModel> {
        let robot = urdf_rs::read_from_string(text)
            .map_err(|e| Error::invalid(path, "robot", format!("a URDF document (XML with <robot>): {e}")))?;
        build_arm(path, &robot)
    }

    /// Rated joint speeds, rad/s.
    pub(crate) fn velocity_limits(&self) -> [f64; ARM_DOF] {
        std::array::from_fn(|i| self.links[i].velocity)
    }

    /// Poses of the seven link frames in the base frame for joint angles `q` (radians).
    pub(crate) fn link_poses(&self, q: &[f64; ARM_DOF]) -> [Iso3; ARM_DOF] {
        let mut pose = Iso3::identity();
        std::array::from_fn(|i| {
            let link = &self.links[i];
            pose = pose * link.origin * UnitQuat::from_axis_angle(&link.axis, q[i]);
            pose
        })
    }

    /// Flange pose in the base frame for joint angles `q` (radians): the product of the URDF joint
    /// origins and axis rotations, then the fixed flange joint.
    pub fn forward_kinematics(&self, q: &[f64; ARM_DOF]) -> Iso3 {
        self.link_poses(q)[ARM_DOF - 1] * self.flange
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_arm_loads_with_seven_joints_and_lwa3_lengths() {
        let arm = ArmModel::default_arm();
        assert_eq!(arm.links.len(), 7);
        let up = arm.forward_kinematics(&[0.0; 7]);
        // 0.02 + 0.28 + 0.328 + 0.2765 + 0.1055 straight up.
        assert!((up.translation.vector - Vector3::new(0.0, 0.0, 1.01)).norm() < 1e-12);
        assert!(
            arm.links
                .iter()
                .all(|l| l.inertial.mass > 0.0 && l.lower < l.upper)
        );
        let axes: Vec<Vector3> = arm.links.iter().map(|l| l.axis.into_inner()).collect();
        for (i, a) in axes.iter().enumerate() {
            let expected = if i % 2 == 0 { Vector3::z() } else { Vector3::y() };
            assert!((a - expected).norm() < 1e-12, "joint {i} axis {a:?}");
        }
    }

    #[test]
    fn fk_of_a_shoulder_pitch_rotates_the_arm_forward() {
        let arm = ArmModel::default_arm();
        let mut q = [0.0; 7];
        q[1] = std::f64::consts::FRAC_PI_2;
        let p = arm.forward_kinematics(&q).translation.vector;
        // Shoulder at 0.30, the rest (0.71 m) horizontal along +x.
        assert!((p - Vector3::new(0.71, 0.0, 0.30)).norm() < 1e-12, "{p:?}");
    }
}
