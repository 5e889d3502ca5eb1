//! Stage 3: grasp points by the paper's convex-hull method (Sec. 4, Equ. 1 and 2).
//!
//! For one object's points and the up direction (the table normal):
//! 1. the table-aligned bounding box (z = up, x/y the minimum-area rectangle of the top view's
//!    convex hull) and its centre c;
//! 2. the top surface: a RANSAC plane among the object's upper points whose normal is within
//!    [`PointsSettings::top_max_angle_deg`] of up; without one the table normal is used;
//! 3. the points in a thin slab through c parallel to the top plane, and their planar convex hull
//!    (Equ. 1);
//! 4. for each hull edge the altitude d = |v × w| / |v| (Equ. 2) of c over the edge's line; the
//!    line with the smallest d gives p1 (the foot of the perpendicular from c on it) and
//!    p2 = 2c − p1 (the mirror image through c: the unseen back side);
//! 5. the gripper check of a "potential lateral and above grasp" with the 3D hand model against
//!    the object's own points and the table: the pair passes when the hand fits at any roll about
//!    the grasp axis from one lateral approach through "from above" to the other
//!    ([`PointsSettings::check_rolls_deg`]); only when it fits at none, c moves toward the top
//!    surface along the top normal in 1 mm steps until the check passes (at most up to the top
//!    plane), the shift is recorded.
//!
//! Additions to the paper, documented where they act (docs/fidelity.md lists them with their
//! settings): three rules of step 4 that depart from Equ. 2's every hull line, each off by default
//! (`pick_edge`: [`PointsSettings::require_supported_edges`], a hull edge only counts when it lies
//! on seen surface; [`PointsSettings::prefer_inner_edges`], edges with c on their inner side
//! first; [`PointsSettings::edge_distance_to_segment`], the distance to the edge segment instead
//! of its line); the top plane is refitted on a thin band
//! ([`PointsSettings::top_refine_band_m`]); and stray extreme points do not stretch the box
//! (`trimmed_range`). The gripper check uses the same collision model and the same openings as the
//! sweep of stage 4 ([`crate::grasp::pose::PlannerHands`]), so the two stages agree on every pose.
//!
//! A width beyond the gripper's maximum opening gives `TooWide` with the points still reported (the
//! paper's object 6, Manner). Frames: everything is in the cloud frame, metres.

mod bbox;
mod edge;
mod settings;
mod slabs;
mod top_plane;
mod trace;

pub(crate) use bbox::table_aligned_bbox;
pub use settings::PointsSettings;
pub(crate) use slabs::ObjectSlabs;
pub use slabs::{grasp_points, grasp_points_with};
pub use trace::{EdgeRule, EdgeTrace, PointsTrace, SlabTrace};

use crate::grasp::plan::{BoundingBox, InfeasibleReason};
use crate::math::{Point3, Vector3};
use crate::segment::plane::Plane;

/// What stage 3 found for one object (cloud frame, metres).
#[derive(Debug, Clone, PartialEq)]
pub struct GraspPoints {
    /// Table-aligned bounding box.
    pub bbox: BoundingBox,
    /// Its centre c (before any shift).
    pub centre: Point3,
    /// The top plane found by RANSAC (normal toward up), if any.
    pub top_plane: Option<Plane>,
    /// Normal of the cutting plane (the top plane's, or up); also the shift direction.
    pub cut_normal: Vector3,
    /// Convex hull of the slab that gave the reported points (empty when none did).
    pub hull: Vec<Point3>,
    /// First grasp point (on the seen side).
    pub p1: Point3,
    /// Second grasp point, 2c' − p1 with c' the (shifted) centre.
    pub p2: Point3,
    /// Unit vector from p1 to p2 (any horizontal direction when p1 = p2).
    pub axis: Vector3,
    /// |p2 − p1|, the opening the object needs.
    pub width_m: f64,
    /// Shift of the centre toward the top before the gripper check passed.
    pub centre_shift_m: f64,
    /// The roll (degrees) at which the gripper check passed.
    pub check_roll_deg: Option<f64>,
    /// Points in the slab that gave the reported points.
    pub n_slab_points: usize,
    /// `None` when the gripper check passed; otherwise why not.
    pub reason: Option<InfeasibleReason>,
}
