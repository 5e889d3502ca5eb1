//! The planner's output: plain data, serialised as `PLAN.json` by `graspsim plan`.
//!
//! Points and poses are in the frame of the input cloud (the world frame for simulated clouds),
//! metres; angles in files are degrees and named `*_deg`.

use crate::math::{Iso3, Point3, Vector3};
use serde::{Deserialize, Serialize};

/// Why a grasp is not feasible.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InfeasibleReason {
    /// The needed opening exceeds the gripper's maximum (the paper's Manner).
    TooWide,
    /// No collision-free roll angle about the grasp axis exists.
    NoCollisionFreePose,
    /// The cutting-plane slab held too few points for a hull (degenerate object).
    DegenerateObject,
    /// Shifting the centre toward the top found no pair that passes the gripper check.
    NoGripperFit,
}

impl InfeasibleReason {
    /// The snake_case name used in files.
    pub fn as_str(&self) -> &'static str {
        match self {
            InfeasibleReason::TooWide => "too_wide",
            InfeasibleReason::NoCollisionFreePose => "no_collision_free_pose",
            InfeasibleReason::DegenerateObject => "degenerate_object",
            InfeasibleReason::NoGripperFit => "no_gripper_fit",
        }
    }
}

/// An axis-aligned box in the table-aligned object frame, reported in the cloud frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoundingBox {
    /// Centre of the box, cloud frame, metres.
    pub centre: Point3,
    /// Half extents along the box axes, metres.
    pub half_extents: Vector3,
    /// Orientation of the box axes in the cloud frame (box z = table up).
    pub rotation: nalgebra::UnitQuaternion<f64>,
}

/// The grasp found for one object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grasp {
    /// First contact point (on the seen side), metres.
    pub p1: Point3,
    /// Second contact point (mirrored through the centre), metres.
    pub p2: Point3,
    /// Unit vector from p1 to p2.
    pub axis: Vector3,
    /// Tool-centre-point pose: hand frame (see [`crate::grasp::gripper`]) in the cloud frame.
    pub tcp: Iso3,
    /// Roll about the grasp axis chosen by the sweep, degrees (0 = approach from above).
    pub roll_deg: f64,
    /// Distance between p1 and p2, metres (the needed opening).
    pub width_m: f64,
    /// The opening the hand approaches with, metres: fully open unless the neighbours leave no
    /// room, then the widest opening the planner's collision model finds free at the chosen roll
    /// (at least the width plus the gripper's approach clearance).
    pub approach_opening_m: f64,
    /// Unit approach direction of the hand (hand +z) in the cloud frame.
    pub approach: Vector3,
    /// The largest collision-free roll range found, degrees (start, end); empty when none.
    pub free_range_deg: Option<(f64, f64)>,
    /// How far the centre was shifted toward the top surface before the gripper fit, metres.
    pub centre_shift_m: f64,
    /// True when the hand can execute it.
    pub feasible: bool,
    /// Why not, when not feasible.
    pub reason: Option<InfeasibleReason>,
}

/// One segmented object and its grasp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectPlan {
    /// Index of the object in the segmentation (0-based, ordered by distance of the centre to the
    /// cloud's viewpoint or by x when none).
    pub id: usize,
    /// Points in the segment.
    pub n_points: usize,
    /// Bounding-box centre c, metres.
    pub centre: Point3,
    /// Table-aligned bounding box.
    pub bbox: BoundingBox,
    /// Top plane found by RANSAC (unit normal, offset d with n·p = d), if any.
    pub top_plane: Option<PlaneRecord>,
    /// The convex hull of the cutting-plane points, metres (for figures).
    pub hull: Vec<Point3>,
    /// The grasp.
    pub grasp: Grasp,
}

/// A plane `normal · p = offset` (unit normal, metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlaneRecord {
    /// Unit normal.
    pub normal: Vector3,
    /// Offset d, metres.
    pub offset: f64,
}

/// Time spent in each stage, milliseconds; the keys are the rows of the paper's Table 1.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimings {
    /// Geometric filter (crop, outlier removal).
    pub filter: f64,
    /// Smoothing (MLS).
    pub smooth: f64,
    /// Delaunay mesh generation.
    pub mesh: f64,
    /// Connected components, table removal.
    pub segmentation: f64,
    /// Grasp point detection for all objects.
    pub grasp_points: f64,
    /// Rotation sweep for all objects.
    pub grasp_angle: f64,
    /// Whole planner.
    pub overall: f64,
}

/// The planner's result for one cloud.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspPlan {
    /// The objects found, each with its grasp.
    pub objects: Vec<ObjectPlan>,
    /// The supporting plane (found by RANSAC, or given), if any.
    pub table: Option<PlaneRecord>,
    /// Stage timings, milliseconds.
    pub timings_ms: StageTimings,
    /// What the front end measured, derived and removed, and its warnings (empty for plans that
    /// did not come from graspsim's front end, e.g. an external planner's).
    #[serde(default)]
    pub front_end: FrontEndReport,
}

/// The front end's account of a plan (stages 1-2): the cloud's measured point spacing and the
/// lengths derived from it (see [`crate::grasp::planner::DensitySettings`]), what was removed and
/// why, and warnings.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FrontEndReport {
    /// Points of the input cloud.
    pub points_in: usize,
    /// Points after the geometric filter (the points segmented).
    pub points_filtered: usize,
    /// Down-sampled points set aside before the outlier filter as away from the table (a room's
    /// floor and walls; see `crate::segment::table_neighbourhood`); 0 when the cloud was not
    /// cropped. Part of `points_in - points_filtered`.
    #[serde(default)]
    pub points_away_from_table: usize,
    /// The viewpoint the planner used (cloud frame, metres): the cloud's own, or for an organised
    /// cloud without one the frame's origin (see `crate::cloud::PointCloud::sensor_origin`);
    /// `None` when neither.
    #[serde(default)]
    pub viewpoint: Option<crate::math::Point3>,
    /// Median nearest-neighbour distance of the filtered cloud, metres; `None` when it could not
    /// be measured (fewer than two points with a neighbour within 10 cm).
    pub spacing_m: Option<f64>,
    /// The factor the spacing-tied lengths were scaled by (1 for clouds at most as coarse as the
    /// reference spacing).
    pub scale: f64,
    /// Voxel edge of the filter, metres (as set; not scaled).
    pub voxel_size_m: f64,
    /// Smoothing radius used, metres.
    pub smooth_radius_m: f64,
    /// Delaunay edge cut used, metres.
    pub max_edge_m: f64,
    /// Top-view radius of the support rule used, metres.
    pub support_radius_m: f64,
    /// Cell of the table's occupied region used, metres.
    pub table_cell_m: f64,
    /// Smallest object used, points.
    pub min_object_points: usize,
    /// Table candidates found (planes that passed the size tests).
    pub table_candidates: usize,
    /// Points of the filtered cloud that are in no object, by reason.
    pub removed: crate::segment::RemovedCounts,
    /// `code: sentence` strings saying why the plan may not be what was wanted (codes:
    /// `no_points`, `no_spacing`, `too_sparse`, `too_dense`, `no_support_plane`,
    /// `nothing_on_table`); empty when all went as expected.
    pub warnings: Vec<String>,
}
