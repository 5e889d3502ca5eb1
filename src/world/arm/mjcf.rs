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
    /// `<joint>` couplings of mimicking finger joints; goes inside `<equality>` (empty when the
    /// fingers move independently).
    pub equality: String,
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
        HandShape::Sphere { pose, radius, .. } => ("sphere", format!("{radius}"), pose),
        HandShape::Capsule {
            pose,
            radius,
            half_length,
            ..
        } => ("capsule", format!("{radius} {half_length}"), pose),
    };
    let _ = writeln!(
        out,
        "{indent}<geom name=\"{name}\" class=\"{class}\" type=\"{ty}\" size=\"{size}\" {}/>",
        pose_attrs(pose)
    );
}

/// The names of the hand's geoms: the body's shapes (`hand_palm`, `hand_wrist` for the first of
/// each part, then `hand_palm_1`, ...), and each finger's (`pad_thumb`, `pad_index`, then
/// `pad_thumb_1`, ...).
fn geom_names(shapes: &[HandShape], prefix: impl Fn(&HandShape) -> &'static str) -> Vec<String> {
    let mut seen: std::collections::HashMap<&str, usize> = std::collections::HashMap::new();
    shapes
        .iter()
        .map(|s| {
            let p = prefix(s);
            let n = seen.entry(p).or_insert(0);
            let name = if *n == 0 {
                p.to_string()
            } else {
                format!("{p}_{n}")
            };
            *n += 1;
            name
        })
        .collect()
}

/// Mass, centre and inertia of `mass` spread over `shapes` by volume (the shapes' frame).
fn spread_mass(shapes: &[HandShape], mass: f64) -> (f64, Vector3, Matrix3) {
    if let [one] = shapes {
        let (c, i) = shape_inertia(one, mass);
        return (mass, c, i);
    }
    let volume: f64 = shapes.iter().map(shape_volume).sum();
    let parts: Vec<(f64, Vector3, Matrix3)> = shapes
        .iter()
        .map(|s| {
            let m = mass * shape_volume(s) / volume;
            let (c, i) = shape_inertia(s, m);
            (m, c, i)
        })
        .collect();
    combine_inertia(&parts)
}

/// The hand's body tree at `hand_pose` (the hand frame, TCP at its origin, in the parent body's
/// frame): the `hand` body with the body's geoms and the `tcp` and `flange` sites, and one body
/// per finger with its slide joint (`finger_thumb`, `finger_index`, range 0 to half the maximum
/// opening) and its pad geoms. Masses from the gripper file, spread over the shapes by volume.
fn hand_bodies(
    gripper: &GripperSpec,
    hand_pose: &Iso3,
    indent: &str,
    gravcomp: &str,
    drive: &ArmDrive,
) -> String {
    let mut wb = String::new();
    let _ = writeln!(
        wb,
        "{indent}<body name=\"hand\" {}{gravcomp}>",
        pose_attrs(hand_pose)
    );
    let hi = format!("{indent}  ");
    let (m, c, i) = spread_mass(&gripper.body, gripper.palm_mass_kg);
    let _ = writeln!(
        wb,
        "{hi}<inertial pos=\"{}\" mass=\"{m}\" fullinertia=\"{}\"/>",
        v3(&c),
        fullinertia(&i)
    );
    let _ = writeln!(wb, "{hi}<site name=\"tcp\" pos=\"0 0 0\" size=\"0.005\"/>");
    let flange = gripper.flange_in_hand();
    if flange.rotation == crate::math::UnitQuat::identity() {
        let _ = writeln!(
            wb,
            "{hi}<site name=\"flange\" pos=\"{}\" size=\"0.01\"/>",
            v3(&flange.translation.vector)
        );
    } else {
        let _ = writeln!(
            wb,
            "{hi}<site name=\"flange\" {} size=\"0.01\"/>",
            pose_attrs(&flange)
        );
    }
    let names = geom_names(&gripper.body, |s| {
        if s.part() == HandPart::Wrist {
            "hand_wrist"
        } else {
            "hand_palm"
        }
    });
    for (s, name) in gripper.body.iter().zip(&names) {
        hand_geom_xml(&mut wb, &hi, name, "graspsim_robot", s);
    }
    let half_open = gripper.max_opening_m / 2.0;
    for (finger, f) in ["thumb", "index"].into_iter().zip(&gripper.fingers) {
        let _ = writeln!(
            wb,
            "{hi}<body name=\"hand_{finger}\" {}{gravcomp}>",
            pose_attrs(&f.origin)
        );
        let fi = format!("{hi}  ");
        let (mass, c, inertia) = spread_mass(&f.shapes, gripper.finger_mass_kg);
        let _ = writeln!(
            wb,
            "{fi}<inertial pos=\"{}\" mass=\"{}\" fullinertia=\"{}\"/>",
            v3(&c),
            mass,
            fullinertia(&inertia)
        );
        let _ = writeln!(
            wb,
            "{fi}<joint name=\"finger_{finger}\" type=\"slide\" pos=\"0 0 0\" axis=\"{}\" limited=\"true\" \
             range=\"0 {half_open}\" damping=\"{}\" armature=\"{}\"/>",
            v3(&f.axis),
            drive.finger_damping,
            drive.finger_armature
        );
        let pad = if finger == "thumb" {
            "pad_thumb"
        } else {
            "pad_index"
        };
        let names = geom_names(&f.shapes, |_| pad);
        for (s, name) in f.shapes.iter().zip(&names) {
            hand_geom_xml(&mut wb, &fi, name, "graspsim_pad", s);
        }
        let _ = writeln!(wb, "{hi}</body>");
    }
    let _ = writeln!(wb, "{indent}</body>");
    wb
}

/// MuJoCo equality constraints for mimic joints: a finger that mimics the other holds the same
/// joint value (empty when the fingers move independently).
fn finger_equality(gripper: &GripperSpec) -> String {
    let mut out = String::new();
    for (k, (me, other)) in [("thumb", "index"), ("index", "thumb")].into_iter().enumerate() {
        if gripper.fingers[k].mimics_other {
            let _ = writeln!(
                out,
                "<joint name=\"finger_mimic\" joint1=\"finger_{me}\" joint2=\"finger_{other}\" polycoef=\"0 1 0 0 0\"/>"
            );
            break;
        }
    }
    out
}

/// A document with the hand alone at `hand_pose` (world frame, no arm, no gravity compensation)
/// and `extra_worldbody`: what a test of the hand's geometry compiles (the fingers at their
/// joints, the pads' default class, no actuators). `option` as in [`ArmMjcf::document`].
pub fn hand_document(gripper: &GripperSpec, hand_pose: &Iso3, option: &str, extra_worldbody: &str) -> String {
    let arm = arm_mjcf(&super::ArmModel::default_arm(), gripper, &Iso3::identity());
    let hand = hand_bodies(gripper, hand_pose, "", "", &ArmDrive::default());
    let equality = finger_equality(gripper);
    let equality = if equality.is_empty() {
        String::new()
    } else {
        format!("<equality>\n{equality}</equality>\n")
    };
    format!(
        "<mujoco model=\"hand\">\n{}\n{option}\n<default>\n{}</default>\n<worldbody>\n{extra_worldbody}\n{hand}</worldbody>\n{equality}</mujoco>\n",
        arm.compiler, arm.defaults
    )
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
    let wb_hand = hand_bodies(gripper, &(arm.flange * gripper.mount), &indent, gravcomp, drive);
    wb.push_str(&wb_hand);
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
    let equality = finger_equality(gripper);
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
        equality,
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
