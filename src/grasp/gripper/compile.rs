//! The gripper's URDF and TOML file put together: the URDF's tree walked from its root link with
//! the fingers closed, every link's collision shapes expressed in the hand frame (the TCP of the
//! TOML file) or, for the two finger joints' subtrees, in the finger's frame; then the hand is
//! checked (prismatic fingers that open along ∓y, a positive stroke from 0 (closed), pads
//! that close onto the TCP, the TCP within the pads' reach).

use super::{Finger, GripperFile, GripperSpec, HandPart, HandShape};
use crate::error::{Error, Result};
use crate::math::{Iso3, UnitQuat, Vector3};
use crate::validate::Check;
use nalgebra::Translation3;
use std::collections::HashMap;
use std::path::Path;

/// How far (metres) a closed pad's inner face may lie from the TCP plane, and the TCP outside a
/// pad's extent: URDF numbers are written to a tenth of a millimetre.
const FIT_TOLERANCE_M: f64 = 1e-4;

/// URDF rpy (fixed axes x, y, z) and xyz to a pose.
fn pose_of(xyz: [f64; 3], rpy: [f64; 3]) -> Iso3 {
    Iso3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuat::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

/// The pose of a URDF `<origin>` named `field`, every number finite.
fn finite_pose(path: &Path, field: &str, p: &urdf_rs::Pose) -> Result<Iso3> {
    let c = Check::new(path).at(field);
    c.finite_all("xyz", &p.xyz.0)?;
    c.finite_all("rpy", &p.rpy.0)?;
    Ok(pose_of(p.xyz.0, p.rpy.0))
}

/// A link's collision shapes at `frame` (the link's pose in the frame the shapes are wanted in).
fn link_shapes(
    urdf: &Path,
    link: &urdf_rs::Link,
    frame: Option<&Iso3>,
    part: HandPart,
) -> Result<Vec<HandShape>> {
    let mut out = Vec::with_capacity(link.collision.len());
    for (k, c) in link.collision.iter().enumerate() {
        let field = format!("link `{}`.collision[{k}]", link.name);
        let origin = finite_pose(urdf, &format!("{field}.origin"), &c.origin)?;
        // No multiplication by an identity frame: the shapes of the frame's own link are its
        // origins as written, bit for bit.
        let pose = match frame {
            Some(f) => f * origin,
            None => origin,
        };
        let positive = |v: f64, what: &str| -> Result<f64> {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(Error::invalid(
                    urdf,
                    format!("{field}.geometry"),
                    format!("a positive {what} in metres, found {v}"),
                ))
            }
        };
        let shape = match &c.geometry {
            urdf_rs::Geometry::Box { size } => HandShape::Box {
                part,
                pose,
                half: Vector3::new(
                    positive(size.0[0], "box size")? / 2.0,
                    positive(size.0[1], "box size")? / 2.0,
                    positive(size.0[2], "box size")? / 2.0,
                ),
            },
            urdf_rs::Geometry::Cylinder { radius, length } => HandShape::Cylinder {
                part,
                pose,
                radius: positive(*radius, "radius")?,
                half_length: positive(*length, "length")? / 2.0,
            },
            urdf_rs::Geometry::Capsule { radius, length } => HandShape::Capsule {
                part,
                pose,
                radius: positive(*radius, "radius")?,
                half_length: positive(*length, "length")? / 2.0,
            },
            urdf_rs::Geometry::Sphere { radius } => HandShape::Sphere {
                part,
                pose,
                radius: positive(*radius, "radius")?,
            },
            urdf_rs::Geometry::Mesh { filename, .. } => {
                let file = urdf.parent().unwrap_or(Path::new(".")).join(filename);
                let field = format!("{field}.geometry.mesh.filename");
                if !file.is_file() {
                    return Err(Error::invalid(
                        urdf,
                        field,
                        format!(
                            "a mesh file relative to the URDF's folder, found no file at {}",
                            file.display()
                        ),
                    ));
                }
                return Err(Error::invalid(
                    urdf,
                    field,
                    "a primitive collision shape (box, cylinder, capsule or sphere): mesh collision \
                     shapes of a gripper are not supported yet",
                ));
            }
        };
        out.push(shape);
    }
    Ok(out)
}

/// Compiles the checked TOML `file` (at `path`) with the URDF text (at `urdf`).
pub(super) fn compile(path: &Path, file: &GripperFile, urdf: &Path, text: &str) -> Result<GripperSpec> {
    let robot = urdf_rs::read_from_string(text)
        .map_err(|e| Error::invalid(urdf, "robot", format!("a URDF robot description ({e})")))?;
    let links: HashMap<&str, &urdf_rs::Link> = robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    let joint_names: Vec<&str> = robot.joints.iter().map(|j| j.name.as_str()).collect();
    let finger_joint = |field: &str, name: &str| -> Result<&urdf_rs::Joint> {
        let j = robot.joints.iter().find(|j| j.name == name).ok_or_else(|| {
            Error::invalid(
                path,
                field,
                format!(
                    "a joint of {}: it has none named `{name}` (its joints: {})",
                    urdf.display(),
                    joint_names.join(", ")
                ),
            )
        })?;
        if !matches!(j.joint_type, urdf_rs::JointType::Prismatic) {
            return Err(Error::invalid(
                path,
                field,
                format!(
                    "a prismatic joint (parallel fingers), found `{name}` of type {:?} (revolute \
                     fingers are not supported yet)",
                    j.joint_type
                ),
            ));
        }
        Ok(j)
    };
    let thumb = finger_joint("fingers.thumb", &file.fingers.thumb)?;
    let index = finger_joint("fingers.index", &file.fingers.index)?;
    for j in &robot.joints {
        let finger = j.name == thumb.name || j.name == index.name;
        if !finger && !matches!(j.joint_type, urdf_rs::JointType::Fixed) {
            return Err(Error::invalid(
                urdf,
                format!("joint `{}`.type", j.name),
                format!(
                    "fixed: only the two finger joints of {} move, found {:?}",
                    path.display(),
                    j.joint_type
                ),
            ));
        }
        for (end, name) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains_key(name.as_str()) {
                return Err(Error::invalid(
                    urdf,
                    format!("joint `{}`.{end}", j.name),
                    format!("a link of the URDF, found `{name}`"),
                ));
            }
        }
    }
    // The root: the one link that is no joint's child.
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !robot.joints.iter().any(|j| j.child.link == *l))
        .collect();
    let [root] = roots[..] else {
        return Err(Error::invalid(
            urdf,
            "robot",
            format!(
                "one tree of links with one root, found roots [{}]",
                roots.join(", ")
            ),
        ));
    };
    // Poses at joint value 0: the body's links in the root frame, each finger's links in the
    // frame of its joint's child link. `None` stands for the identity (kept apart so that the
    // shapes of a link at the identity are their origins as written).
    let mut body: Vec<(&str, Option<Iso3>)> = vec![(root, None)];
    let mut finger_links: [Vec<(&str, Option<Iso3>)>; 2] = [Vec::new(), Vec::new()];
    let mut finger_origin: [Option<Iso3>; 2] = [None, None];
    let mut k = 0;
    while k < body.len() {
        let (name, pose) = body[k];
        for j in robot.joints.iter().filter(|j| j.parent.link == name) {
            let origin = finite_pose(urdf, &format!("joint `{}`.origin", j.name), &j.origin)?;
            let child = pose.map_or(origin, |p| p * origin);
            if body.iter().any(|(l, _)| *l == j.child.link) {
                return Err(Error::invalid(
                    urdf,
                    format!("joint `{}`.child", j.name),
                    "a link not yet in the tree (no loops)",
                ));
            }
            if j.name == thumb.name || j.name == index.name {
                let f = usize::from(j.name == index.name);
                finger_origin[f] = Some(child);
                finger_links[f] = subtree(urdf, &robot, &j.child.link)?;
            } else {
                body.push((j.child.link.as_str(), Some(child)));
            }
        }
        k += 1;
    }
    let c = Check::new(path);
    for w in &file.wrist_links {
        if !body.iter().any(|(l, _)| l == w) {
            return Err(c.fail(
                "wrist_links",
                format!("links of the hand body of {}, found `{w}`", urdf.display()),
            ));
        }
    }
    let tcp_link = body.iter().find(|(l, _)| *l == file.tcp.link).ok_or_else(|| {
        c.fail(
            "tcp.link",
            format!(
                "a link of the hand body of {} (not a finger's), found `{}`",
                urdf.display(),
                file.tcp.link
            ),
        )
    })?;
    let tcp_in_root = {
        let t = pose_of(file.tcp.xyz, file.tcp.rpy);
        tcp_link.1.map_or(t, |p| p * t)
    };
    let identity = tcp_in_root == Iso3::identity();
    let to_hand = tcp_in_root.inverse();
    let in_hand = |p: Option<Iso3>| -> Option<Iso3> {
        match (identity, p) {
            (true, p) => p,
            (false, None) => Some(to_hand),
            (false, Some(p)) => Some(to_hand * p),
        }
    };
    let mut body_shapes = Vec::new();
    for (name, pose) in &body {
        let part = if file.wrist_links.iter().any(|w| w == name) {
            HandPart::Wrist
        } else {
            HandPart::Palm
        };
        body_shapes.extend(link_shapes(urdf, links[name], in_hand(*pose).as_ref(), part)?);
    }
    let mut fingers = Vec::with_capacity(2);
    for (f, j) in [thumb, index].into_iter().enumerate() {
        let part = if f == 0 { HandPart::Thumb } else { HandPart::Index };
        let mut shapes = Vec::new();
        for (name, pose) in &finger_links[f] {
            shapes.extend(link_shapes(urdf, links[name], pose.as_ref(), part)?);
        }
        let field = |s: &str| format!("joint `{}`.{s}", j.name);
        let a = Vector3::from(j.axis.xyz.0);
        if !(a.iter().all(|v| v.is_finite()) && a.norm() > 1e-9) {
            return Err(Error::invalid(
                urdf,
                field("axis"),
                format!("a non-zero axis, found {a:?}"),
            ));
        }
        let (lo, hi) = (j.limit.lower, j.limit.upper);
        if !(lo.is_finite() && hi.is_finite() && hi > lo) {
            return Err(Error::invalid(
                urdf,
                field("limit"),
                format!("a positive stroke (upper > lower, metres), found lower {lo}, upper {hi}"),
            ));
        }
        if lo > 0.0 {
            return Err(Error::invalid(
                urdf,
                field("limit"),
                format!("a range from 0 (closed, the pads at the TCP) or below, found lower {lo}"),
            ));
        }
        let mimics_other = match &j.mimic {
            None => false,
            Some(m) => {
                let other = if f == 0 { &index.name } else { &thumb.name };
                let (mul, off) = (m.multiplier.unwrap_or(1.0), m.offset.unwrap_or(0.0));
                if &m.joint != other || (mul - 1.0).abs() > 1e-9 || off.abs() > 1e-9 {
                    return Err(Error::invalid(
                        urdf,
                        field("mimic"),
                        format!(
                            "a mimic of `{other}` with multiplier 1 and offset 0 (both fingers at half \
                             the opening), found `{}` x {mul} + {off}",
                            m.joint
                        ),
                    ));
                }
                true
            }
        };
        let origin = in_hand(finger_origin[f]).unwrap_or_else(Iso3::identity);
        fingers.push(Finger {
            joint: j.name.clone(),
            origin,
            axis: a / a.norm(),
            shapes,
            mimics_other,
        });
    }
    let [thumb_finger, index_finger]: [Finger; 2] = fingers.try_into().expect("two fingers");
    let spec = GripperSpec {
        name: file.name.clone(),
        max_opening_m: file.max_opening_m,
        grip_force_n: file.grip_force_n,
        max_grip_force_n: file.max_grip_force_n,
        min_grip_force_n: file.min_grip_force_n,
        finger_friction: file.finger_friction,
        finger_mass_kg: file.finger_mass_kg,
        palm_mass_kg: file.palm_mass_kg,
        approach_clearance_m: file.approach_clearance_m,
        mount: pose_of(file.mount.xyz, file.mount.rpy) * tcp_in_root,
        body: body_shapes,
        fingers: [thumb_finger, index_finger],
    };
    check_axes(urdf, &spec)?;
    spec.validate(path)?;
    Ok(spec)
}

/// The links under `child` (itself first) with their poses relative to it (`None`: itself).
fn subtree<'a>(
    urdf: &Path,
    robot: &'a urdf_rs::Robot,
    child: &'a str,
) -> Result<Vec<(&'a str, Option<Iso3>)>> {
    let mut out: Vec<(&str, Option<Iso3>)> = vec![(child, None)];
    let mut k = 0;
    while k < out.len() {
        let (name, pose) = out[k];
        for j in robot.joints.iter().filter(|j| j.parent.link == name) {
            let origin = finite_pose(urdf, &format!("joint `{}`.origin", j.name), &j.origin)?;
            if !matches!(j.joint_type, urdf_rs::JointType::Fixed) {
                return Err(Error::invalid(
                    urdf,
                    format!("joint `{}`.type", j.name),
                    "fixed: a finger's links are rigid (one joint per finger)",
                ));
            }
            out.push((j.child.link.as_str(), Some(pose.map_or(origin, |p| p * origin))));
        }
        k += 1;
    }
    Ok(out)
}

/// Each finger opens along the closing axis: the thumb towards -y, the index towards +y.
fn check_axes(urdf: &Path, g: &GripperSpec) -> Result<()> {
    for (k, want) in [(0, -1.0), (1, 1.0)] {
        let f = &g.fingers[k];
        let a = f.origin.rotation * f.axis;
        if (a - Vector3::new(0.0, want, 0.0)).norm() > 1e-6 {
            return Err(Error::invalid(
                urdf,
                format!("joint `{}`.axis", f.joint),
                format!(
                    "an axis that opens the finger along {} y of the hand frame (the TCP's), found \
                     ({:.4}, {:.4}, {:.4}) there",
                    if want < 0.0 { "-" } else { "+" },
                    a.x,
                    a.y,
                    a.z
                ),
            ));
        }
    }
    Ok(())
}

/// The hand's geometry: each finger carries shapes, its pads close onto the TCP plane (y = 0 at
/// joint value 0) and the TCP lies within their extent in x and z; the hand body has shapes.
pub(super) fn check_hand(path: &Path, g: &GripperSpec) -> Result<()> {
    let c = Check::new(path);
    if g.body.is_empty() {
        return Err(c.fail(
            "urdf",
            "a hand body (the links that do not move) with collision shapes",
        ));
    }
    for (k, field) in [(0, "fingers.thumb"), (1, "fingers.index")] {
        if g.fingers[k].shapes.is_empty() {
            return Err(c.fail(
                field,
                format!(
                    "a joint whose finger has collision shapes (`{}` has none)",
                    g.fingers[k].joint
                ),
            ));
        }
        let (centre, half) = g.finger_box(k, 0.0);
        let inner = if k == 0 {
            centre.y + half.y
        } else {
            centre.y - half.y
        };
        if inner.abs() > FIT_TOLERANCE_M {
            return Err(c.fail(
                field,
                format!(
                    "a finger whose pad closes onto the TCP (its inner face at y = 0 with the joint at 0), \
                     found it at y = {inner:.4} m"
                ),
            ));
        }
        let out_x = centre.x.abs() > half.x + FIT_TOLERANCE_M;
        let out_z = centre.z.abs() > half.z + FIT_TOLERANCE_M;
        if out_x || out_z {
            return Err(c.fail(
                "tcp.xyz",
                format!(
                    "a TCP within the fingers' reach (between the pads), but finger `{}` spans x {:.4} .. {:.4}, \
                     z {:.4} .. {:.4} m in the TCP's frame",
                    g.fingers[k].joint,
                    centre.x - half.x,
                    centre.x + half.x,
                    centre.z - half.z,
                    centre.z + half.z
                ),
            ));
        }
    }
    Ok(())
}
