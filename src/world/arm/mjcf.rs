//! The arm with the calliper hand as an MJCF fragment (bodies, joints, actuators, sites, geoms,
//! default classes; see the naming contract in the [`arm`](super) module docs), with the drive
//! parameters that the URDF does not carry.

use super::inertia::{combine_inertia, shape_inertia, shape_volume};
use super::{ARM_DOF, ArmModel, LinkInertial, LinkShape};
use crate::grasp::gripper::{GripperSpec, HandPart, HandShape};
use crate::math::{Iso3, Matrix3, Vector3};
use crate::world::physics::PadContact;
use std::fmt::Write as _;

/// Drive parameters that the URDF does not carry, per joint (index 0 = `arm_j1`).
///
/// Defaults: reflected rotor inertia (`armature`) of the PowerCube harmonic drives, and position
/// gains tuned for the 2 ms step of [`crate::world::physics::PhysicsSettings`] with implicit
/// damping: `kp` (N m/rad) sets a stiffness whose natural frequency stays below ~80 rad/s
/// (ω·dt < 0.2) for the smallest joint inertia; `kv` (N m s/rad) gives roughly critical damping
/// at the typical inertia of each joint.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub(crate) struct ArmDrive {
    /// Reflected rotor inertia, kg m². Default 0.4, 0.4, 0.2, 0.2, 0.08, 0.08, 0.04.
    pub armature: [f64; ARM_DOF],
    /// Position gain, N m/rad. Default 2500, 2500, 1500, 1500, 400, 400, 150.
    pub kp: [f64; ARM_DOF],
    /// Velocity gain, N m s/rad. Default 120, 120, 55, 65, 15, 15, 5.
    pub kv: [f64; ARM_DOF],
    /// Viscous damping of each finger slide, N s/m (limits the closing speed to force/damping).
    /// Default 100 (0.4 m/s at 40 N).
    pub finger_damping: f64,
    /// Reflected inertia of each finger's motor and gear at the fingertip, kg. Default 0.1. It
    /// also sets how hard the pad contact is: MuJoCo scales contact stiffness with the effective
    /// mass at the contact, so a heavier finger penetrates less under the same grip force.
    pub finger_armature: f64,
    /// Apply gravity compensation to the arm and hand bodies (`gravcomp="1"`), as the modules'
    /// controller does. Default true.
    pub gravity_compensation: bool,
}

impl Default for ArmDrive {
    fn default() -> Self {
        ArmDrive {
            armature: [0.4, 0.4, 0.2, 0.2, 0.08, 0.08, 0.04],
            kp: [2500.0, 2500.0, 1500.0, 1500.0, 400.0, 400.0, 150.0],
            kv: [120.0, 120.0, 55.0, 65.0, 15.0, 15.0, 5.0],
            finger_damping: 100.0,
            finger_armature: 0.1,
            gravity_compensation: true,
        }
    }
}

/// The arm as MJCF text, to be put into a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmMjcf {
    /// The body tree rooted at `arm_base`; goes inside `<worldbody>`.
    pub worldbody: String,
    /// The nine actuators; goes inside `<actuator>`.
    pub actuators: String,
    /// `<exclude>` elements; goes inside `<contact>`.
    pub contact_excludes: String,
    /// Default classes `graspsim_robot` and `graspsim_pad`; goes inside the top-level `<default>`.
    pub defaults: String,
    /// The compiler settings the fragment assumes; goes at the top of `<mujoco>`.
    pub compiler: String,
}

impl ArmMjcf {
    /// A complete MJCF document: the arm plus `extra_worldbody` (table, objects, lights) with the
    /// given `<option>` element (e.g. [`crate::world::physics::PhysicsSettings::option_mjcf`]);
    /// `model_name` is any text (escaped here), `option` and `extra_worldbody` are MJCF as is.
    pub fn document(&self, model_name: &str, option: &str, extra_worldbody: &str) -> String {
        let model_name = crate::world::mjcf::xml_attribute(model_name);
        format!(
            "<mujoco model=\"{model_name}\">\n{compiler}\n{option}\n<default>\n{defaults}</default>\n\
             <worldbody>\n{extra_worldbody}\n{arm}</worldbody>\n<contact>\n{excl}</contact>\n\
             <actuator>\n{act}</actuator>\n</mujoco>\n",
            compiler = self.compiler,
            defaults = self.defaults,
            arm = self.worldbody,
            excl = self.contact_excludes,
            act = self.actuators,
        )
    }
}

fn v3(v: &Vector3) -> String {
    format!("{} {} {}", v.x, v.y, v.z)
}

fn pose_attrs(p: &Iso3) -> String {
    let q = p.rotation;
    format!(
        "pos=\"{}\" quat=\"{} {} {} {}\"",
        v3(&p.translation.vector),
        q.w,
        q.i,
        q.j,
        q.k
    )
}

/// MJCF `fullinertia` (ixx iyy izz ixy ixz iyz) of a symmetric tensor.
fn fullinertia(i: &Matrix3) -> String {
    format!(
        "{} {} {} {} {} {}",
        i[(0, 0)],
        i[(1, 1)],
        i[(2, 2)],
        i[(0, 1)],
        i[(0, 2)],
        i[(1, 2)]
    )
}

fn inertial_xml(out: &mut String, indent: &str, inertial: &LinkInertial) {
    let i = inertial.inertia_in_link_axes();
    let _ = writeln!(
        out,
        "{indent}<inertial pos=\"{}\" mass=\"{}\" fullinertia=\"{}\"/>",
        v3(&inertial.frame.translation.vector),
        inertial.mass,
        fullinertia(&i)
    );
}

fn shape_xml(out: &mut String, indent: &str, name: &str, shape: &LinkShape) {
    let (ty, size, pose) = match shape {
        LinkShape::Box { pose, half } => ("box", v3(half), pose),
        LinkShape::Cylinder {
            pose,
            radius,
            half_length,
        } => ("cylinder", format!("{radius} {half_length}"), pose),
        LinkShape::Capsule {
            pose,
            radius,
            half_length,
        } => ("capsule", format!("{radius} {half_length}"), pose),
        LinkShape::Sphere { pose, radius } => ("sphere", format!("{radius}"), pose),
    };
    let _ = writeln!(
        out,
        "{indent}<geom name=\"{name}\" type=\"{ty}\" size=\"{size}\" {}/>",
        pose_attrs(pose)
    );
}

fn hand_geom_xml(out: &mut String, indent: &str, name: &str, class: &str, shape: &HandShape) {
    let (ty, size, pose) = match shape {
        HandShape::Box { pose, half, .. } => ("box", v3(half), pose),
        HandShape::Cylinder {
            pose,
            radius,
            half_length,
            ..
        } => ("cylinder", format!("{radius} {half_length}"), pose),
    };
    let _ = writeln!(
        out,
        "{indent}<geom name=\"{name}\" class=\"{class}\" type=\"{ty}\" size=\"{size}\" {}/>",
        pose_attrs(pose)
    );
}

/// The arm with the hand as MJCF, the base fixed at `base` (world frame), with the default drive
/// parameters (`ArmDrive::default`) and pad contact (`PadContact::default`).
pub fn arm_mjcf(arm: &ArmModel, gripper: &GripperSpec, base: &Iso3) -> ArmMjcf {
    arm_mjcf_with(arm, gripper, base, &ArmDrive::default(), &PadContact::default())
}

/// [`arm_mjcf`] with explicit drive and pad contact parameters.
pub(crate) fn arm_mjcf_with(
    arm: &ArmModel,
    gripper: &GripperSpec,
    base: &Iso3,
    drive: &ArmDrive,
    pad: &PadContact,
) -> ArmMjcf {
    let gravcomp = if drive.gravity_compensation {
        " gravcomp=\"1\""
    } else {
        ""
    };
    let mut wb = String::new();
    let _ = writeln!(
        wb,
        "<body name=\"arm_base\" childclass=\"graspsim_robot\" {}>",
        pose_attrs(base)
    );
    if let Some(inertial) = &arm.base_inertial {
        inertial_xml(&mut wb, "  ", inertial);
    }
    for (k, s) in arm.base_shapes.iter().enumerate() {
        shape_xml(&mut wb, "  ", &format!("arm_base_c{k}"), s);
    }
    let mut indent = String::from("  ");
    for (i, link) in arm.links.iter().enumerate() {
        let n = i + 1;
        let _ = writeln!(
            wb,
            "{indent}<body name=\"arm_link{n}\" {}{gravcomp}>",
            pose_attrs(&link.origin)
        );
        let inner = format!("{indent}  ");
        inertial_xml(&mut wb, &inner, &link.inertial);
        let _ = writeln!(
            wb,
            "{inner}<joint name=\"arm_j{n}\" type=\"hinge\" pos=\"0 0 0\" axis=\"{}\" limited=\"true\" \
             range=\"{} {}\" damping=\"{}\" frictionloss=\"{}\" armature=\"{}\"/>",
            v3(&link.axis),
            link.lower,
            link.upper,
            link.damping,
            link.friction,
            drive.armature[i]
        );
        for (k, s) in link.shapes.iter().enumerate() {
            shape_xml(&mut wb, &inner, &format!("arm_link{n}_c{k}"), s);
        }
        indent = inner;
    }
    // The flange and the hand on the last link.
    let _ = writeln!(
        wb,
        "{indent}<site name=\"arm_flange\" {} size=\"0.01\"/>",
        pose_attrs(&arm.flange)
    );
    let shapes = gripper.shapes(0.0);
    let wrist_back = gripper.wrist_centre_z() - gripper.wrist_half_length_m;
    let hand_pose = arm.flange * Iso3::translation(0.0, 0.0, -wrist_back);
    let _ = writeln!(
        wb,
        "{indent}<body name=\"hand\" {}{gravcomp}>",
        pose_attrs(&hand_pose)
    );
    let hi = format!("{indent}  ");
    let part_of = |shape: &HandShape| match shape {
        HandShape::Box { part, .. } | HandShape::Cylinder { part, .. } => *part,
    };
    let shape = |part: HandPart| {
        shapes
            .iter()
            .find(|s| part_of(s) == part)
            .expect("shapes() has every part")
    };
    let (thumb, index, palm, wrist) = (
        shape(HandPart::Thumb),
        shape(HandPart::Index),
        shape(HandPart::Palm),
        shape(HandPart::Wrist),
    );
    let palm_and_wrist = [palm, wrist];
    let volume: f64 = palm_and_wrist.iter().map(|s| shape_volume(s)).sum();
    let parts: Vec<(f64, Vector3, Matrix3)> = palm_and_wrist
        .iter()
        .map(|s| {
            let m = gripper.palm_mass_kg * shape_volume(s) / volume;
            let (c, i) = shape_inertia(s, m);
            (m, c, i)
        })
        .collect();
    let (m, c, i) = combine_inertia(&parts);
    let _ = writeln!(
        wb,
        "{hi}<inertial pos=\"{}\" mass=\"{m}\" fullinertia=\"{}\"/>",
        v3(&c),
        fullinertia(&i)
    );
    let _ = writeln!(wb, "{hi}<site name=\"tcp\" pos=\"0 0 0\" size=\"0.005\"/>");
    let _ = writeln!(
        wb,
        "{hi}<site name=\"flange\" pos=\"0 0 {wrist_back}\" size=\"0.01\"/>"
    );
    hand_geom_xml(&mut wb, &hi, "hand_palm", "graspsim_robot", palm);
    hand_geom_xml(&mut wb, &hi, "hand_wrist", "graspsim_robot", wrist);
    let half_open = gripper.max_opening_m / 2.0;
    for (finger, shape, axis) in [("thumb", thumb, "0 -1 0"), ("index", index, "0 1 0")] {
        let _ = writeln!(wb, "{hi}<body name=\"hand_{finger}\" pos=\"0 0 0\"{gravcomp}>");
        let fi = format!("{hi}  ");
        let (c, inertia) = shape_inertia(shape, gripper.finger_mass_kg);
        let _ = writeln!(
            wb,
            "{fi}<inertial pos=\"{}\" mass=\"{}\" fullinertia=\"{}\"/>",
            v3(&c),
            gripper.finger_mass_kg,
            fullinertia(&inertia)
        );
        let _ = writeln!(
            wb,
            "{fi}<joint name=\"finger_{finger}\" type=\"slide\" pos=\"0 0 0\" axis=\"{axis}\" limited=\"true\" \
             range=\"0 {half_open}\" damping=\"{}\" armature=\"{}\"/>",
            drive.finger_damping, drive.finger_armature
        );
        hand_geom_xml(&mut wb, &fi, &format!("pad_{finger}"), "graspsim_pad", shape);
        let _ = writeln!(wb, "{hi}</body>");
    }
    let _ = writeln!(wb, "{indent}</body>");
    for _ in 0..ARM_DOF {
        indent.truncate(indent.len() - 2);
        let _ = writeln!(wb, "{indent}</body>");
    }
    let _ = writeln!(wb, "</body>");

    let mut act = String::new();
    for (i, link) in arm.links.iter().enumerate() {
        let n = i + 1;
        let _ = writeln!(
            act,
            "<position name=\"arm_a{n}\" joint=\"arm_j{n}\" kp=\"{}\" kv=\"{}\" ctrllimited=\"true\" \
             ctrlrange=\"{} {}\" forcelimited=\"true\" forcerange=\"{} {}\"/>",
            drive.kp[i], drive.kv[i], link.lower, link.upper, -link.effort, link.effort
        );
    }
    let f = gripper.max_grip_force_n;
    for finger in ["thumb", "index"] {
        let _ = writeln!(
            act,
            "<motor name=\"grip_{finger}\" joint=\"finger_{finger}\" gear=\"-1\" ctrllimited=\"true\" \
             ctrlrange=\"{} {f}\" forcelimited=\"true\" forcerange=\"{} {f}\"/>",
            -f, -f
        );
    }

    let contact_excludes = "<exclude body1=\"arm_base\" body2=\"arm_link1\"/>\n".to_string();
    let defaults = format!(
        "<default class=\"graspsim_robot\">\n  <geom group=\"1\" contype=\"1\" conaffinity=\"1\" condim=\"3\" \
         friction=\"0.8 0.005 0.0001\" rgba=\"0.62 0.64 0.68 1\"/>\n  <site group=\"1\" rgba=\"1 0.4 0 1\"/>\n  \
         <joint group=\"1\"/>\n  <default class=\"graspsim_pad\">\n    <geom condim=\"{}\" priority=\"1\" \
         friction=\"{} {} {}\" solref=\"{} {}\" solimp=\"{} {} {} {} {}\" rgba=\"0.15 0.15 0.15 1\"/>\n  \
         </default>\n</default>\n",
        pad.condim,
        gripper.finger_friction,
        pad.torsional_friction_m,
        pad.rolling_friction_m,
        pad.solref[0],
        pad.solref[1],
        pad.solimp[0],
        pad.solimp[1],
        pad.solimp[2],
        pad.solimp[3],
        pad.solimp[4],
    );
    ArmMjcf {
        worldbody: wb,
        actuators: act,
        contact_excludes,
        defaults,
        compiler: "<compiler angle=\"radian\" autolimits=\"true\"/>".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fragment_names_the_contract() {
        let arm = ArmModel::default_arm();
        let m = arm_mjcf(&arm, &GripperSpec::default_hand(), &Iso3::identity());
        for name in [
            "\"arm_j1\"",
            "\"arm_j7\"",
            "\"hand\"",
            "\"tcp\"",
            "\"flange\"",
            "\"arm_flange\"",
            "\"finger_thumb\"",
            "\"finger_index\"",
            "\"pad_thumb\"",
            "\"pad_index\"",
        ] {
            assert!(m.worldbody.contains(name), "{name}");
        }
        for name in ["\"arm_a1\"", "\"arm_a7\"", "\"grip_thumb\"", "\"grip_index\""] {
            assert!(m.actuators.contains(name), "{name}");
        }
    }
}
