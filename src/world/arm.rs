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
//!   `pad_thumb`, `pad_index` (exactly [`GripperSpec::shapes`]); all robot geoms and sites in
//!   group 1 (the laser ignores group 1).
//! * the fragment needs `<compiler angle="radian"/>` ([`ArmMjcf::compiler`]); orientations are
//!   written as quaternions, joint ranges in radians.

use crate::error::{Error, Result};
use crate::grasp::gripper::{GripperSpec, HandPart, HandShape};
use crate::math::{Iso3, Matrix3, UnitQuat, Vector3};
use crate::validate::Check;
use crate::world::physics::PadContact;
use nalgebra::{Translation3, Unit};
use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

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
        let text = include_str!("../../models/arm.urdf");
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

/// URDF rpy (fixed axes x, y, z) and xyz to a pose.
fn urdf_pose(p: &urdf_rs::Pose) -> Iso3 {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Iso3::from_parts(Translation3::new(x, y, z), UnitQuat::from_euler_angles(r, pi, ya))
}

/// The pose of a URDF `<origin>` named `field`, with every number of `xyz` and `rpy` finite.
fn finite_pose(path: &Path, field: &str, p: &urdf_rs::Pose) -> Result<Iso3> {
    let c = Check::new(path).at(field);
    c.finite_all("xyz", &p.xyz.0)?;
    c.finite_all("rpy", &p.rpy.0)?;
    Ok(urdf_pose(p))
}

fn convert_inertial(path: &Path, link: &str, inertial: &urdf_rs::Inertial) -> Result<LinkInertial> {
    let mass = inertial.mass.value;
    if !(mass.is_finite() && mass > 0.0) {
        return Err(Error::invalid(
            path,
            format!("link `{link}`.inertial.mass"),
            format!("a positive mass in kg (a missing <inertial> reads as 0), found {mass}"),
        ));
    }
    let i = &inertial.inertia;
    let m = Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz);
    let eig = m.symmetric_eigenvalues();
    let (a, b, c) = (eig[0], eig[1], eig[2]);
    let valid = m.iter().all(|v| v.is_finite())
        && a > 0.0
        && b > 0.0
        && c > 0.0
        && a + b >= c * (1.0 - 1e-9)
        && a + c >= b * (1.0 - 1e-9)
        && b + c >= a * (1.0 - 1e-9);
    if !valid {
        return Err(Error::invalid(
            path,
            format!("link `{link}`.inertial.inertia"),
            format!(
                "a positive definite inertia tensor whose principal moments obey the triangle \
                 inequality, found principal moments {a:e}, {b:e}, {c:e}"
            ),
        ));
    }
    let frame = finite_pose(path, &format!("link `{link}`.inertial.origin"), &inertial.origin)?;
    Ok(LinkInertial {
        mass,
        frame,
        inertia: m,
    })
}

fn convert_shapes(path: &Path, link: &urdf_rs::Link) -> Result<Vec<LinkShape>> {
    let mut shapes = Vec::with_capacity(link.collision.len());
    for (k, c) in link.collision.iter().enumerate() {
        let field = format!("link `{}`.collision[{k}]", link.name);
        let pose = finite_pose(path, &format!("{field}.origin"), &c.origin)?;
        let positive = |v: f64, what: &str| -> Result<f64> {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(Error::invalid(
                    path,
                    format!("{field}.geometry"),
                    format!("a positive {what}, found {v}"),
                ))
            }
        };
        let shape = match &c.geometry {
            urdf_rs::Geometry::Box { size } => LinkShape::Box {
                pose,
                half: Vector3::new(
                    positive(size.0[0], "box size")? / 2.0,
                    positive(size.0[1], "box size")? / 2.0,
                    positive(size.0[2], "box size")? / 2.0,
                ),
            },
            urdf_rs::Geometry::Cylinder { radius, length } => LinkShape::Cylinder {
                pose,
                radius: positive(*radius, "radius")?,
                half_length: positive(*length, "length")? / 2.0,
            },
            urdf_rs::Geometry::Capsule { radius, length } => LinkShape::Capsule {
                pose,
                radius: positive(*radius, "radius")?,
                half_length: positive(*length, "length")? / 2.0,
            },
            urdf_rs::Geometry::Sphere { radius } => LinkShape::Sphere {
                pose,
                radius: positive(*radius, "radius")?,
            },
            _ => {
                return Err(Error::invalid(
                    path,
                    format!("{field}.geometry"),
                    "a primitive collision shape (box, cylinder, capsule or sphere)",
                ));
            }
        };
        shapes.push(shape);
    }
    Ok(shapes)
}

fn convert_joint(path: &Path, j: &urdf_rs::Joint, child: &urdf_rs::Link) -> Result<ArmLink> {
    let field = |f: &str| format!("joint `{}`.{f}", j.name);
    let origin = finite_pose(path, &field("origin"), &j.origin)?;
    let axis = Vector3::from(j.axis.xyz.0);
    if !(axis.iter().all(|v| v.is_finite()) && axis.norm() > 1e-9) {
        return Err(Error::invalid(
            path,
            field("axis"),
            format!("a non-zero finite axis, found {axis:?}"),
        ));
    }
    let l = &j.limit;
    let limit_ok = l.lower.is_finite()
        && l.upper.is_finite()
        && l.lower < l.upper
        && l.effort.is_finite()
        && l.effort > 0.0
        && l.velocity.is_finite()
        && l.velocity > 0.0;
    if !limit_ok {
        return Err(Error::invalid(
            path,
            field("limit"),
            format!(
                "a <limit> with finite lower < upper (radians), effort > 0 and velocity > 0 \
                 (a missing <limit> reads as all zeros), found lower {} upper {} effort {} velocity {}",
                l.lower, l.upper, l.effort, l.velocity
            ),
        ));
    }
    if l.upper - l.lower > 4.0 * std::f64::consts::PI {
        return Err(Error::invalid(
            path,
            field("limit"),
            "a range of at most 4π radians",
        ));
    }
    let (damping, friction) = j
        .dynamics
        .as_ref()
        .map_or((0.0, 0.0), |d| (d.damping, d.friction));
    if !(damping.is_finite() && damping >= 0.0 && friction.is_finite() && friction >= 0.0) {
        return Err(Error::invalid(
            path,
            field("dynamics"),
            "non-negative finite damping and friction",
        ));
    }
    Ok(ArmLink {
        link_name: child.name.clone(),
        joint_name: j.name.clone(),
        origin,
        axis: Unit::new_normalize(axis),
        lower: l.lower,
        upper: l.upper,
        effort: l.effort,
        velocity: l.velocity,
        damping,
        friction,
        inertial: convert_inertial(path, &child.name, &child.inertial)?,
        shapes: convert_shapes(path, child)?,
    })
}

/// Validates the chain and converts it.
fn build_arm(path: &Path, robot: &urdf_rs::Robot) -> Result<ArmModel> {
    let mut links: HashMap<&str, &urdf_rs::Link> = HashMap::new();
    for l in &robot.links {
        if links.insert(l.name.as_str(), l).is_some() {
            return Err(Error::invalid(
                path,
                format!("link `{}`", l.name),
                "a unique link name",
            ));
        }
    }
    let revolute = robot
        .joints
        .iter()
        .filter(|j| j.joint_type == urdf_rs::JointType::Revolute)
        .count();
    if revolute != ARM_DOF {
        return Err(Error::invalid(
            path,
            "robot.joint",
            format!("{ARM_DOF} revolute joints (the arm's chain), found {revolute}"),
        ));
    }
    let mut child_of: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    let mut by_parent: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    for j in &robot.joints {
        match j.joint_type {
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Fixed => {}
            _ => {
                return Err(Error::invalid(
                    path,
                    format!("joint `{}`.type", j.name),
                    format!(
                        "revolute (arm joints) or fixed (the flange), found {:?}",
                        j.joint_type
                    ),
                ));
            }
        }
        for (end, name) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains_key(name.as_str()) {
                return Err(Error::invalid(
                    path,
                    format!("joint `{}`.{end}", j.name),
                    format!("a link defined in the file, found unknown link `{name}`"),
                ));
            }
        }
        if child_of.insert(j.child.link.as_str(), j).is_some() {
            return Err(Error::invalid(
                path,
                format!("joint `{}`.child", j.name),
                format!("link `{}` to be the child of only one joint", j.child.link),
            ));
        }
        by_parent.entry(j.parent.link.as_str()).or_default().push(j);
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !child_of.contains_key(n))
        .collect();
    let [root] = roots.as_slice() else {
        return Err(Error::invalid(
            path,
            "robot.link",
            format!("exactly one root link (a link that is no joint's child), found {roots:?}"),
        ));
    };
    let root = *root;
    let base_link = links[root];

    let mut arm_links = Vec::with_capacity(ARM_DOF);
    let mut current = root;
    let mut visited: HashSet<&str> = HashSet::from([root]);
    let mut flange: Option<(&str, Iso3)> = None;
    while let Some(children) = by_parent.get(current) {
        let [joint] = children.as_slice() else {
            return Err(Error::invalid(
                path,
                format!("link `{current}`"),
                format!(
                    "a serial chain (one joint per link), found {} joints on this link",
                    children.len()
                ),
            ));
        };
        let child = links[joint.child.link.as_str()];
        if !visited.insert(child.name.as_str()) {
            return Err(Error::invalid(
                path,
                format!("joint `{}`", joint.name),
                "a chain without loops",
            ));
        }
        match joint.joint_type {
            urdf_rs::JointType::Revolute => {
                if flange.is_some() {
                    return Err(Error::invalid(
                        path,
                        format!("joint `{}`", joint.name),
                        "the fixed flange joint to be the last joint of the chain",
                    ));
                }
                arm_links.push(convert_joint(path, joint, child)?);
            }
            _ => {
                if arm_links.len() != ARM_DOF || flange.is_some() {
                    return Err(Error::invalid(
                        path,
                        format!("joint `{}`", joint.name),
                        format!(
                            "a fixed joint only after the {ARM_DOF} revolute joints, as the flange \
                             (found after {})",
                            arm_links.len()
                        ),
                    ));
                }
                let pose = finite_pose(path, &format!("joint `{}`.origin", joint.name), &joint.origin)?;
                flange = Some((child.name.as_str(), pose));
            }
        }
        current = child.name.as_str();
    }
    if visited.len() != robot.links.len() {
        let stray: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !visited.contains(n))
            .collect();
        return Err(Error::invalid(
            path,
            "robot.link",
            format!("every link on the one chain, not on it: {stray:?}"),
        ));
    }
    if arm_links.len() != ARM_DOF {
        return Err(Error::invalid(
            path,
            "robot.joint",
            format!(
                "{ARM_DOF} revolute joints in one chain from `{root}`, found {}",
                arm_links.len()
            ),
        ));
    }
    let Some((flange_name, flange)) = flange else {
        return Err(Error::invalid(
            path,
            format!("link `{}`", arm_links[ARM_DOF - 1].link_name),
            "a fixed joint from the last arm link to a flange link (the tool mounting frame)",
        ));
    };
    let flange_link = links[flange_name];
    if flange_link.inertial.mass.value != 0.0 || !flange_link.collision.is_empty() {
        return Err(Error::invalid(
            path,
            format!("link `{flange_name}`"),
            "a flange link without mass and collision geometry (it is only a frame; the hand mounts there)",
        ));
    }
    let base_inertial = if base_link.inertial.mass.value > 0.0 {
        Some(convert_inertial(path, root, &base_link.inertial)?)
    } else {
        None
    };
    Ok(ArmModel {
        source: path.to_path_buf(),
        name: robot.name.clone(),
        base_name: root.to_string(),
        base_inertial,
        base_shapes: convert_shapes(path, base_link)?,
        links: arm_links,
        flange_name: flange_name.to_string(),
        flange,
    })
}

// ---------------------------------------------------------------------------------------------
// MJCF
// ---------------------------------------------------------------------------------------------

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

/// Mass properties of a solid box (half extents) about its centre, in its own axes.
fn box_inertia(mass: f64, half: &Vector3) -> Matrix3 {
    let (a, b, c) = (2.0 * half.x, 2.0 * half.y, 2.0 * half.z);
    Matrix3::from_diagonal(&Vector3::new(
        mass * (b * b + c * c) / 12.0,
        mass * (a * a + c * c) / 12.0,
        mass * (a * a + b * b) / 12.0,
    ))
}

/// Mass properties of a solid cylinder along z about its centre.
fn cylinder_inertia(mass: f64, radius: f64, half_length: f64) -> Matrix3 {
    let l = 2.0 * half_length;
    let t = mass * (3.0 * radius * radius + l * l) / 12.0;
    Matrix3::from_diagonal(&Vector3::new(t, t, mass * radius * radius / 2.0))
}

/// Combines point-mass-distributed parts (mass, centre, inertia about the centre in the body axes)
/// into one inertial about the common centre (parallel axis theorem).
fn combine_inertia(parts: &[(f64, Vector3, Matrix3)]) -> (f64, Vector3, Matrix3) {
    let mass: f64 = parts.iter().map(|p| p.0).sum();
    let com = parts.iter().fold(Vector3::zeros(), |acc, p| acc + p.1 * p.0) / mass;
    let inertia = parts.iter().fold(Matrix3::zeros(), |acc, (m, c, i)| {
        let d = c - com;
        acc + i + (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * *m
    });
    (mass, com, inertia)
}

fn shape_volume(shape: &HandShape) -> f64 {
    match shape {
        HandShape::Box { half, .. } => 8.0 * half.x * half.y * half.z,
        HandShape::Cylinder {
            radius, half_length, ..
        } => std::f64::consts::PI * radius * radius * 2.0 * half_length,
    }
}

fn shape_inertia(shape: &HandShape, mass: f64) -> (Vector3, Matrix3) {
    let (pose, local) = match shape {
        HandShape::Box { pose, half, .. } => (pose, box_inertia(mass, half)),
        HandShape::Cylinder {
            pose,
            radius,
            half_length,
            ..
        } => (pose, cylinder_inertia(mass, *radius, *half_length)),
    };
    let r = pose.rotation.to_rotation_matrix();
    (
        pose.translation.vector,
        r.matrix() * local * r.matrix().transpose(),
    )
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

    #[test]
    fn combined_inertia_of_two_points_follows_parallel_axes() {
        let parts = [
            (1.0, Vector3::new(-1.0, 0.0, 0.0), Matrix3::zeros()),
            (1.0, Vector3::new(1.0, 0.0, 0.0), Matrix3::zeros()),
        ];
        let (m, c, i) = combine_inertia(&parts);
        assert_eq!(m, 2.0);
        assert!(c.norm() < 1e-15);
        assert!(
            (i[(1, 1)] - 2.0).abs() < 1e-12 && (i[(2, 2)] - 2.0).abs() < 1e-12 && i[(0, 0)].abs() < 1e-12
        );
    }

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
