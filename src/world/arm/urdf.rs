//! Reading the arm's URDF: one chain of seven revolute joints ending in a fixed flange joint, each
//! joint's origin, axis, limits and dynamics, each link's inertial and primitive collision shapes,
//! all checked and converted into an [`ArmModel`].

use super::{ARM_DOF, ArmLink, ArmModel, LinkInertial, LinkShape};
use crate::error::{Error, Result};
use crate::math::{Iso3, Matrix3, UnitQuat, Vector3};
use crate::validate::Check;
use nalgebra::{Translation3, Unit};
use std::collections::{HashMap, HashSet};
use std::path::Path;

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
pub(super) fn build_arm(path: &Path, robot: &urdf_rs::Robot) -> Result<ArmModel> {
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
