//! The gripper: one description, read from `models/grippers/NAME.urdf` (links, joints, collision
//! shapes) and `NAME.toml` (TCP, the joints that close the hand, force, friction, opening range,
//! masses, the mount on the arm's flange), shared by the planner (collision checks) and MuJoCo
//! (bodies, joints, geoms, actuators).
//!
//! Hand frame: origin at the tool centre point (TCP, midway between the fingertip pads), +y the
//! closing axis (the `thumb` finger at -y, the `index` finger at +y), +z the approach direction,
//! +x = y × z. Metres throughout. The file format is described in docs/formats.md; the shipped
//! grippers are `ottobock_calliper` (the paper's hand, the default), `franka_hand` and
//! `robotiq_2f85`.

mod compile;
mod file;

pub use file::{FingerJoints, GripperFile, PoseSpec, TcpSpec};

use crate::error::{Error, Result};
use crate::math::{Iso3, Vector3};
use crate::validate::Check;
use std::path::{Path, PathBuf};

/// The names of the grippers shipped in `models/grippers/` (each a `NAME.urdf` + `NAME.toml`).
pub const SHIPPED_GRIPPERS: [&str; 3] = ["ottobock_calliper", "franka_hand", "robotiq_2f85"];

/// A gripper as the planner and the simulator use it: the TOML file's numbers and the URDF's
/// shapes, expressed in the hand frame.
#[derive(Debug, Clone, PartialEq)]
pub struct GripperSpec {
    /// A name for reports.
    pub name: String,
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
    /// Mass of one finger, kg.
    pub finger_mass_kg: f64,
    /// Mass of the hand without its fingers, kg.
    pub palm_mass_kg: f64,
    /// The narrowest approach: the smallest extra opening beyond the planned width, metres. The
    /// planner checks the hand fully open and, where the neighbours leave no room for that, at
    /// width + this (see `crate::grasp::collision::approach_openings`).
    pub approach_clearance_m: f64,
    /// The hand frame (TCP) in the arm's flange frame.
    pub mount: Iso3,
    /// The shapes that do not move with the fingers (palm, wrist), in the hand frame.
    pub body: Vec<HandShape>,
    /// The two fingers: `[thumb, index]`.
    pub fingers: [Finger; 2],
}

/// One finger: a prismatic joint and the shapes it carries.
#[derive(Debug, Clone, PartialEq)]
pub struct Finger {
    /// The URDF joint that moves it.
    pub joint: String,
    /// The finger's frame at joint value 0 (hand closed), in the hand frame.
    pub origin: Iso3,
    /// Unit axis of the joint in the finger's frame: positive joint values open the hand.
    pub axis: Vector3,
    /// The finger's collision shapes in its frame.
    pub shapes: Vec<HandShape>,
    /// True when the URDF couples this joint to the other finger's (a `<mimic>`, multiplier 1,
    /// offset 0): MuJoCo then holds the two joint values equal.
    pub mimics_other: bool,
}

/// One primitive of the hand (in the frame of the part that carries it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HandShape {
    /// A box: pose of its centre and half extents.
    Box {
        /// Which part of the hand this is.
        part: HandPart,
        /// Centre pose.
        pose: Iso3,
        /// Half extents, metres.
        half: Vector3,
    },
    /// A cylinder along its local z axis.
    Cylinder {
        /// Which part of the hand this is.
        part: HandPart,
        /// Centre pose.
        pose: Iso3,
        /// Radius, metres.
        radius: f64,
        /// Half length, metres.
        half_length: f64,
    },
    /// A sphere.
    Sphere {
        /// Which part of the hand this is.
        part: HandPart,
        /// Centre pose.
        pose: Iso3,
        /// Radius, metres.
        radius: f64,
    },
    /// A capsule along its local z axis: a cylinder of `half_length` with hemispherical caps.
    Capsule {
        /// Which part of the hand this is.
        part: HandPart,
        /// Centre pose.
        pose: Iso3,
        /// Radius, metres.
        radius: f64,
        /// Half length of the cylinder between the caps' centres, metres.
        half_length: f64,
    },
}

impl HandShape {
    /// The part of the hand the shape belongs to.
    pub fn part(&self) -> HandPart {
        match self {
            HandShape::Box { part, .. }
            | HandShape::Cylinder { part, .. }
            | HandShape::Sphere { part, .. }
            | HandShape::Capsule { part, .. } => *part,
        }
    }

    /// The pose of the shape's centre.
    pub fn pose(&self) -> Iso3 {
        match self {
            HandShape::Box { pose, .. }
            | HandShape::Cylinder { pose, .. }
            | HandShape::Sphere { pose, .. }
            | HandShape::Capsule { pose, .. } => *pose,
        }
    }

    /// The same shape at another pose.
    pub fn with_pose(mut self, new: Iso3) -> Self {
        match &mut self {
            HandShape::Box { pose, .. }
            | HandShape::Cylinder { pose, .. }
            | HandShape::Sphere { pose, .. }
            | HandShape::Capsule { pose, .. } => *pose = new,
        }
        self
    }

    /// Half extents of the shape in its own axes, metres.
    fn local_half(&self) -> Vector3 {
        match *self {
            HandShape::Box { half, .. } => half,
            HandShape::Cylinder {
                radius, half_length, ..
            } => Vector3::new(radius, radius, half_length),
            HandShape::Sphere { radius, .. } => Vector3::new(radius, radius, radius),
            HandShape::Capsule {
                radius, half_length, ..
            } => Vector3::new(radius, radius, half_length + radius),
        }
    }

    /// The axis-aligned box around the shape in the frame its pose is given in: centre and half
    /// extents, metres.
    pub fn aabb(&self) -> (Vector3, Vector3) {
        let pose = self.pose();
        let abs = pose.rotation.to_rotation_matrix().matrix().abs();
        (pose.translation.vector, abs * self.local_half())
    }
}

/// The parts of the hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HandPart {
    /// The finger at -y (the `thumb` joint's).
    Thumb,
    /// The finger at +y (the `index` joint's).
    Index,
    /// The hand body (the links not in `wrist_links`).
    Palm,
    /// The links named in `wrist_links`.
    Wrist,
}

/// Centre and half extents of the box around two boxes; one of them when they are equal (so the
/// box of two equal pads is the pad's, bit for bit).
fn union_box(a: (Vector3, Vector3), b: (Vector3, Vector3)) -> (Vector3, Vector3) {
    if a == b {
        return a;
    }
    let lo = (a.0 - a.1).inf(&(b.0 - b.1));
    let hi = (a.0 + a.1).sup(&(b.0 + b.1));
    ((lo + hi) / 2.0, (hi - lo) / 2.0)
}

impl GripperSpec {
    /// Reads a gripper: the TOML file at `path` and the URDF it names (beside it), checked and
    /// compiled into the hand frame.
    ///
    /// # Errors
    /// [`Error::Io`] when a file cannot be read, [`Error::Invalid`] naming the file and the field
    /// when a value is missing, unknown, non-finite or out of range, a joint is missing or of the
    /// wrong kind, a stroke is not positive, the TCP is not between the pads, or a mesh is named.
    ///
    /// # Examples
    ///
    /// ```
    /// use graspsim::grasp::GripperSpec;
    /// use std::path::Path;
    ///
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/grippers/ottobock_calliper.toml");
    /// let hand = GripperSpec::load(&path)?;
    /// assert_eq!(hand, GripperSpec::default_hand()); // the same files, compiled in
    ///
    /// // A file with a bad value is refused, naming the file and the field.
    /// let text = std::fs::read_to_string(&path)?.replace("max_opening_m = 0.100", "max_opening_m = -1");
    /// let urdf = path.with_extension("urdf");
    /// let err = GripperSpec::from_strs(Path::new("narrow.toml"), &text, &urdf, &std::fs::read_to_string(&urdf)?)
    ///     .unwrap_err();
    /// assert!(err.to_string().contains("max_opening_m"), "{err}");
    /// # Ok(())
    /// # }
    /// ```
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::error::read_text(path)?;
        let file: GripperFile = crate::error::parse_toml(path, &text)?;
        file.validate(path)?;
        Self::compile(path, &file)
    }

    /// Reads the gripper `name` of a models folder: `models_dir/grippers/NAME.toml` and the URDF
    /// it names (`NAME.urdf` for the shipped ones).
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the folder when `name` is not a plain name or there is no such
    /// gripper (the message lists the ones there are); otherwise as [`Self::load`].
    pub fn load_named(models_dir: &Path, name: &str) -> Result<Self> {
        Self::load(&Self::named_path(models_dir, name)?)
    }

    /// `models_dir/grippers/NAME.toml`, checked to exist.
    ///
    /// # Errors
    /// As [`Self::load_named`] before any file is read.
    pub fn named_path(models_dir: &Path, name: &str) -> Result<PathBuf> {
        let dir = models_dir.join("grippers");
        Check::new(&dir).plain_name("gripper", name)?;
        let path = dir.join(format!("{name}.toml"));
        if path.is_file() {
            return Ok(path);
        }
        let mut known: Vec<String> = std::fs::read_dir(&dir)
            .map(|it| {
                it.filter_map(|e| e.ok())
                    .filter_map(|e| {
                        let p = e.path();
                        (p.extension().is_some_and(|x| x == "toml"))
                            .then(|| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
                            .flatten()
                    })
                    .collect()
            })
            .unwrap_or_default();
        known.sort();
        Err(Error::invalid(
            &dir,
            "gripper",
            format!(
                "the name of a gripper in this folder (NAME.toml + its URDF): one of [{}], found `{name}`",
                known.join(", ")
            ),
        ))
    }

    /// Compiles a checked TOML file (at `path`, which locates its URDF) with its URDF.
    ///
    /// # Errors
    /// As [`Self::load`].
    pub fn compile(path: &Path, file: &GripperFile) -> Result<Self> {
        let urdf = Self::urdf_path(path, file);
        let text = crate::error::read_text(&urdf)?;
        compile::compile(path, file, &urdf, &text)
    }

    /// Parses, checks and compiles the two files' texts; the paths name the files in errors (and
    /// locate meshes).
    ///
    /// # Errors
    /// As [`Self::load`], less the I/O errors of the two files.
    pub fn from_strs(toml_path: &Path, toml_text: &str, urdf_path: &Path, urdf_text: &str) -> Result<Self> {
        let file: GripperFile = crate::error::parse_toml(toml_path, toml_text)?;
        file.validate(toml_path)?;
        compile::compile(toml_path, &file, urdf_path, urdf_text)
    }

    /// The URDF a gripper file names: its `urdf` field relative to the file's folder.
    pub fn urdf_path(toml_path: &Path, file: &GripperFile) -> PathBuf {
        toml_path.parent().unwrap_or(Path::new(".")).join(&file.urdf)
    }

    /// The default gripper, `models/grippers/ottobock_calliper` (compiled in, so the library works
    /// anywhere).
    ///
    /// # Examples
    ///
    /// ```
    /// use graspsim::grasp::{GripperSpec, HandPart, HandShape};
    ///
    /// let hand = GripperSpec::default_hand();
    /// assert_eq!(hand.max_opening_m, 0.100); // metres between the fingertip pads
    /// // The hand's collision shapes at 6 cm opening, in the hand frame (TCP at the origin, +y
    /// // the closing axis): the thumb pad lies at -y, the index pad at +y, 3 cm from the TCP plus
    /// // half a finger's thickness.
    /// let shapes = hand.shapes(0.06);
    /// let pad_y = |which: HandPart| shapes.iter().find_map(|s| match s {
    ///     HandShape::Box { part, pose, .. } if *part == which => Some(pose.translation.y),
    ///     _ => None,
    /// });
    /// let half = 0.03 + hand.finger_thickness_m() / 2.0;
    /// assert!((pad_y(HandPart::Thumb).unwrap() + half).abs() < 1e-9);
    /// assert!((pad_y(HandPart::Index).unwrap() - half).abs() < 1e-9);
    /// ```
    pub fn default_hand() -> Self {
        let toml = include_str!("../../../models/grippers/ottobock_calliper.toml");
        let urdf = include_str!("../../../models/grippers/ottobock_calliper.urdf");
        Self::from_strs(
            Path::new("models/grippers/ottobock_calliper.toml"),
            toml,
            Path::new("models/grippers/ottobock_calliper.urdf"),
            urdf,
        )
        .expect("the shipped gripper is valid")
    }

    /// Checks the numbers (as [`GripperFile::validate`]) and the hand: both fingers carry shapes,
    /// their pads close onto the TCP and the TCP lies within their reach. `path` names the TOML
    /// file in errors.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `path` and the field.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let c = Check::new(path);
        if self.name.trim().is_empty() {
            return Err(c.fail("name", "a non-empty name for reports"));
        }
        c.positive("max_opening_m", self.max_opening_m)?;
        c.in_range("max_opening_m", self.max_opening_m, 0.0, 0.5)?;
        c.positive("grip_force_n", self.grip_force_n)?;
        c.positive("max_grip_force_n", self.max_grip_force_n)?;
        c.positive("min_grip_force_n", self.min_grip_force_n)?;
        c.positive("finger_friction", self.finger_friction)?;
        c.positive("finger_mass_kg", self.finger_mass_kg)?;
        c.positive("palm_mass_kg", self.palm_mass_kg)?;
        c.non_negative("approach_clearance_m", self.approach_clearance_m)?;
        if !(self.min_grip_force_n <= self.grip_force_n && self.grip_force_n <= self.max_grip_force_n) {
            return Err(c.fail(
                "grip_force_n",
                format!(
                    "min_grip_force_n <= grip_force_n <= max_grip_force_n, found {} <= {} <= {}",
                    self.min_grip_force_n, self.grip_force_n, self.max_grip_force_n
                ),
            ));
        }
        compile::check_hand(path, self)
    }

    /// The frame of finger `k` (0 thumb, 1 index) in the hand frame with the pads `opening`
    /// metres apart (clamped to `0..=max_opening_m`; each joint at half of it).
    pub fn finger_frame(&self, k: usize, opening: f64) -> Iso3 {
        let q = opening.clamp(0.0, self.max_opening_m) / 2.0;
        let f = &self.fingers[k];
        f.origin * Iso3::translation(f.axis.x * q, f.axis.y * q, f.axis.z * q)
    }

    /// The hand's primitives in the hand frame with the pads' inner faces `opening` metres apart:
    /// the thumb's shapes, the index's, then the body's. `opening` is clamped to
    /// `0..=max_opening_m`.
    pub fn shapes(&self, opening: f64) -> Vec<HandShape> {
        let mut out = Vec::new();
        for k in 0..2 {
            let frame = self.finger_frame(k, opening);
            out.extend(
                self.fingers[k]
                    .shapes
                    .iter()
                    .map(|s| s.with_pose(frame * s.pose())),
            );
        }
        out.extend(self.body.iter().copied());
        out
    }

    /// The box around finger `k`'s shapes in the hand frame at `opening`: centre and half
    /// extents, metres.
    pub fn finger_box(&self, k: usize, opening: f64) -> (Vector3, Vector3) {
        let frame = self.finger_frame(k, opening);
        self.fingers[k]
            .shapes
            .iter()
            .map(|s| s.with_pose(frame * s.pose()).aabb())
            .reduce(union_box)
            .unwrap_or((Vector3::zeros(), Vector3::zeros()))
    }

    /// The region between the pads at `opening` (clamped): the box spanning both fingers' boxes in
    /// x and z and the gap `±opening/2` in y; centre and half extents in the hand frame, metres.
    pub fn closing_box(&self, opening: f64) -> (Vector3, Vector3) {
        let w = opening.clamp(0.0, self.max_opening_m);
        let (c, h) = union_box(self.finger_box(0, w), self.finger_box(1, w));
        (Vector3::new(c.x, 0.0, c.z), Vector3::new(h.x, w / 2.0, h.z))
    }

    /// Thickness of the thumb's finger along the closing axis, metres.
    pub fn finger_thickness_m(&self) -> f64 {
        2.0 * self.finger_box(0, 0.0).1.y
    }

    /// Depth of the fingers: the distance from the TCP back (along -z) to the nearest point of
    /// the hand body's box, metres.
    pub fn tcp_to_palm_m(&self) -> f64 {
        -self
            .body
            .iter()
            .map(|s| {
                let (c, h) = s.aabb();
                c.z + h.z
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The flange (the back of the mount) in the hand frame.
    pub fn flange_in_hand(&self) -> Iso3 {
        self.mount.inverse()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The former parametric calliper (models/gripper.toml before the gripper became a URDF):
    /// finger 20 x 12 mm, tips 12 mm past the TCP, palm front face 95 mm behind it, palm half
    /// extents 40/65/35 mm, wrist cylinder r 35 mm, half length 40 mm. Its shapes, computed as the
    /// former `GripperSpec::shapes` computed them.
    fn former_shapes(opening: f64) -> Vec<HandShape> {
        let (fw, ft, tip, depth) = (0.020_f64, 0.012_f64, 0.012_f64, 0.095_f64);
        let palm_half = [0.040, 0.065, 0.035];
        let (wr, wh) = (0.035, 0.040);
        let w = opening.clamp(0.0, 0.100);
        let pad_half = Vector3::new(fw / 2.0, ft / 2.0, (depth + tip) / 2.0);
        let pad_y = w / 2.0 + pad_half.y;
        let pad_z = (tip - depth) / 2.0;
        let palm_z = -depth - palm_half[2];
        let wrist_z = palm_z - palm_half[2] - wh;
        vec![
            HandShape::Box {
                part: HandPart::Thumb,
                pose: Iso3::translation(0.0, -pad_y, pad_z),
                half: pad_half,
            },
            HandShape::Box {
                part: HandPart::Index,
                pose: Iso3::translation(0.0, pad_y, pad_z),
                half: pad_half,
            },
            HandShape::Box {
                part: HandPart::Palm,
                pose: Iso3::translation(0.0, 0.0, palm_z),
                half: Vector3::from(palm_half),
            },
            HandShape::Cylinder {
                part: HandPart::Wrist,
                pose: Iso3::translation(0.0, 0.0, wrist_z),
                radius: wr,
                half_length: wh,
            },
        ]
    }

    #[test]
    fn the_calliper_is_the_former_model_bit_for_bit() {
        let g = GripperSpec::default_hand();
        for opening in [0.0, 0.013, 0.03, 0.0617, 0.1, 0.2] {
            let new = g.shapes(opening);
            let old = former_shapes(opening);
            assert_eq!(new.len(), old.len());
            for (a, b) in new.iter().zip(&old) {
                assert_eq!(a.part(), b.part(), "{opening}");
                assert_eq!(
                    a.pose().translation.vector,
                    b.pose().translation.vector,
                    "{opening}: {a:?}"
                );
                assert_eq!(a.pose().rotation.coords, b.pose().rotation.coords, "{opening}");
                assert_eq!(a.local_half(), b.local_half(), "{opening}");
            }
        }
        // The mount: the back of the wrist on the flange, as the former MJCF placed the hand.
        let wrist_back = (-0.095 - 0.035) - 0.035 - 0.040 - 0.040;
        assert_eq!(g.mount.translation.vector, Vector3::new(0.0, 0.0, -wrist_back));
        assert_eq!(g.mount.rotation, crate::math::UnitQuat::identity());
        // The closing region: the pads' width and length, at the pads' centre height.
        let (c, h) = g.closing_box(0.06);
        assert_eq!(c, Vector3::new(0.0, 0.0, (0.012 - 0.095) / 2.0));
        assert_eq!(h, Vector3::new(0.01, 0.03, (0.095 + 0.012) / 2.0));
        assert!((g.tcp_to_palm_m() - 0.095).abs() < 1e-12);
        assert!((g.finger_thickness_m() - 0.012).abs() < 1e-12);
    }

    #[test]
    fn bad_values_name_the_field() {
        let mut g = GripperSpec::default_hand();
        g.finger_friction = -1.0;
        let e = g.validate(Path::new("x.toml")).unwrap_err().to_string();
        assert!(e.contains("x.toml") && e.contains("finger_friction"), "{e}");
    }
}
