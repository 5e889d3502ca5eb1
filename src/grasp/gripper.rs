//! The calliper gripper model shared by the planner (collision checks) and MuJoCo (geoms).
//!
//! Hand frame: origin at the tool centre point (TCP, midway between the fingertips), +y the
//! closing axis (thumb pad at -y, index pad at +y), +z the approach direction, +x = y × z.
//! Metres throughout. See `models/gripper.toml` for the numbers and where they come from.

use crate::error::{Error, Result};
use crate::math::{Iso3, Vector3};
use crate::validate::Check;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The gripper's geometry and force limits, as read from `models/gripper.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperSpec {
    /// A name for reports.
    pub name: String,
    /// Widest gap between the fingertip pads, metres.
    pub max_opening_m: f64,
    /// Force used to hold an object, newtons.
    pub grip_force_n: f64,
    /// Actuator force limit, newtons.
    pub max_grip_force_n: f64,
    /// Smallest controllable pinch force, newtons.
    pub min_grip_force_n: f64,
    /// Sliding friction coefficient of the fingertip pads.
    pub finger_friction: f64,
    /// Mass of one finger, kg.
    pub finger_mass_kg: f64,
    /// Mass of the palm (with wrist), kg.
    pub palm_mass_kg: f64,
    /// The narrowest approach: the smallest extra opening beyond the planned width, metres. The
    /// planner checks the hand fully open and, where the neighbours leave no room for that, at
    /// width + this (see `crate::grasp::collision::approach_openings`).
    pub approach_clearance_m: f64,
    /// Width of a finger (hand x), metres.
    pub finger_width_m: f64,
    /// Thickness of a finger (hand y), metres.
    pub finger_thickness_m: f64,
    /// How far the fingertips reach past the TCP along +z, metres.
    pub tip_beyond_tcp_m: f64,
    /// Distance from the TCP back to the palm's front face along −z (the depth of the fingers),
    /// metres.
    pub tcp_to_palm_m: f64,
    /// Half extents of the palm box, metres.
    pub palm_half: [f64; 3],
    /// Radius of the wrist cylinder, metres.
    pub wrist_radius_m: f64,
    /// Half length of the wrist cylinder, metres.
    pub wrist_half_length_m: f64,
}

/// One primitive of the hand in the hand frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HandShape {
    /// A box: pose of its centre in the hand frame and half extents.
    Box {
        /// Which part of the hand this is.
        part: HandPart,
        /// Centre pose in the hand frame.
        pose: Iso3,
        /// Half extents, metres.
        half: Vector3,
    },
    /// A cylinder along its local z axis.
    Cylinder {
        /// Which part of the hand this is.
        part: HandPart,
        /// Centre pose in the hand frame.
        pose: Iso3,
        /// Radius, metres.
        radius: f64,
        /// Half length, metres.
        half_length: f64,
    },
}

/// The parts of the hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HandPart {
    /// Thumb fingertip pad (at -y).
    Thumb,
    /// Index fingertip pad (at +y).
    Index,
    /// Palm.
    Palm,
    /// Wrist.
    Wrist,
}

impl GripperSpec {
    /// Reads and validates a gripper file.
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be read, [`Error::Invalid`] naming the field when a value
    /// is missing, unknown, non-finite or out of range.
    ///
    /// # Examples
    ///
    /// ```
    /// use graspsim::grasp::GripperSpec;
    /// use std::path::Path;
    ///
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/gripper.toml");
    /// let hand = GripperSpec::load(&path)?;
    /// assert_eq!(hand, GripperSpec::default_hand()); // the same file, compiled in
    ///
    /// // A file with a bad value is refused, naming the file and the field.
    /// let text = std::fs::read_to_string(&path)?.replace("max_opening_m = 0.100", "max_opening_m = -1");
    /// let err = GripperSpec::from_toml_str(Path::new("narrow.toml"), &text).unwrap_err();
    /// assert!(err.to_string().contains("max_opening_m"), "{err}");
    /// # Ok(())
    /// # }
    /// ```
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::error::read_text(path)?;
        Self::from_toml_str(path, &text)
    }

    /// Parses and validates the file's text; `path` only names the file in errors. [`Self::load`] is this
    /// on the file's contents.
    ///
    /// # Errors
    /// As [`Self::load`], less the I/O errors.
    pub fn from_toml_str(path: &Path, text: &str) -> Result<Self> {
        let spec: GripperSpec = crate::error::parse_toml(path, text)?;
        spec.validate(path)?;
        Ok(spec)
    }

    /// The gripper shipped in `models/gripper.toml` (compiled in, so the library works anywhere).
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
    /// let half = 0.03 + hand.finger_thickness_m / 2.0;
    /// assert!((pad_y(HandPart::Thumb).unwrap() + half).abs() < 1e-9);
    /// assert!((pad_y(HandPart::Index).unwrap() - half).abs() < 1e-9);
    /// ```
    pub fn default_hand() -> Self {
        let text = include_str!("../../models/gripper.toml");
        let path = Path::new("models/gripper.toml");
        let spec: GripperSpec = crate::error::parse_toml(path, text).expect("shipped gripper parses");
        spec.validate(path).expect("shipped gripper is valid");
        spec
    }

    /// Checks every number through [`Check`]: finite, > 0 where a size, mass, force or friction,
    /// >= 0 where a length may vanish, force limits ordered, the hand no larger than half a metre.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `path` and the field.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let c = Check::new(path);
        if self.name.trim().is_empty() {
            return Err(c.fail("name", "a non-empty name for reports"));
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
        c.positive("finger_width_m", self.finger_width_m)?;
        c.positive("finger_thickness_m", self.finger_thickness_m)?;
        c.non_negative("tip_beyond_tcp_m", self.tip_beyond_tcp_m)?;
        c.positive("tcp_to_palm_m", self.tcp_to_palm_m)?;
        c.in_range("tcp_to_palm_m", self.tcp_to_palm_m, 0.0, 0.5)?; // a hand, not a crane
        c.positive_all("palm_half", &self.palm_half)?;
        c.positive("wrist_radius_m", self.wrist_radius_m)?;
        c.positive("wrist_half_length_m", self.wrist_half_length_m)?;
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

    /// Half extents of one finger box (x, y = thickness, z = length from the palm to the tip),
    /// metres.
    pub(crate) fn finger_half(&self) -> Vector3 {
        Vector3::new(
            self.finger_width_m / 2.0,
            self.finger_thickness_m / 2.0,
            (self.tcp_to_palm_m + self.tip_beyond_tcp_m) / 2.0,
        )
    }

    /// Centre of a finger along z in the hand frame, metres.
    pub(crate) fn pad_centre_z(&self) -> f64 {
        (self.tip_beyond_tcp_m - self.tcp_to_palm_m) / 2.0
    }

    /// Centre of the palm along z in the hand frame, metres: its front face at −`tcp_to_palm_m`.
    pub(crate) fn palm_centre_z(&self) -> f64 {
        -self.tcp_to_palm_m - self.palm_half[2]
    }

    /// Centre of the wrist cylinder along z in the hand frame.
    pub(crate) fn wrist_centre_z(&self) -> f64 {
        self.palm_centre_z() - self.palm_half[2] - self.wrist_half_length_m
    }

    /// Length of the hand from the pads' front faces to the back of the wrist, metres.
    #[cfg(test)]
    pub(crate) fn hand_length(&self) -> f64 {
        self.tip_beyond_tcp_m - (self.wrist_centre_z() - self.wrist_half_length_m)
    }

    /// The hand's primitives in the hand frame with the pads' inner faces `opening` metres apart.
    /// `opening` is clamped to `0..=max_opening_m`.
    pub fn shapes(&self, opening: f64) -> Vec<HandShape> {
        let w = opening.clamp(0.0, self.max_opening_m);
        let pad_half = self.finger_half();
        let pad_y = w / 2.0 + pad_half.y;
        let pad_z = self.pad_centre_z();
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
                pose: Iso3::translation(0.0, 0.0, self.palm_centre_z()),
                half: Vector3::from(self.palm_half),
            },
            HandShape::Cylinder {
                part: HandPart::Wrist,
                pose: Iso3::translation(0.0, 0.0, self.wrist_centre_z()),
                radius: self.wrist_radius_m,
                half_length: self.wrist_half_length_m,
            },
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_hand_is_valid_and_stacks_along_minus_z() {
        let g = GripperSpec::default_hand();
        assert!((g.max_opening_m - 0.10).abs() < 1e-12);
        assert!(g.palm_centre_z() < g.pad_centre_z());
        assert!(g.wrist_centre_z() < g.palm_centre_z());
        // The fingers end at the palm's front face, tcp_to_palm_m behind the TCP.
        let f = g.finger_half();
        assert!((g.pad_centre_z() - f.z + g.tcp_to_palm_m).abs() < 1e-12);
        assert!((g.pad_centre_z() + f.z - g.tip_beyond_tcp_m).abs() < 1e-12);
        assert!((g.palm_centre_z() + g.palm_half[2] + g.tcp_to_palm_m).abs() < 1e-12);
        let shapes = g.shapes(0.06);
        match shapes[1] {
            HandShape::Box { pose, half, .. } => {
                let inner = pose.translation.vector.y - half.y;
                assert!((inner - 0.03).abs() < 1e-12, "index pad inner face at +w/2");
            }
            _ => panic!("index pad is a box"),
        }
    }

    #[test]
    fn bad_values_name_the_field() {
        let mut g = GripperSpec::default_hand();
        g.finger_thickness_m = -1.0;
        let e = g.validate(Path::new("x.toml")).unwrap_err().to_string();
        assert!(e.contains("x.toml") && e.contains("finger_thickness_m"), "{e}");
    }
}
