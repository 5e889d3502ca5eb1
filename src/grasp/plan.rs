//! The planner's output: plain data, serialised as `PLAN.json` ([`plan_to_json`]) by `graspsim plan`.
//!
//! Points and poses are in the frame of the input cloud (the world frame for simulated clouds),
//! metres; angles in files are degrees and named `*_deg`.

use crate::math::{Iso3, Matrix3, Point3, Vector3};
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

fn xyz(p: &[f64]) -> serde_json::Value {
    serde_json::Value::from(p.to_vec())
}

fn quat_wxyz(q: &nalgebra::UnitQuaternion<f64>) -> serde_json::Value {
    xyz(&[q.w, q.i, q.j, q.k])
}

/// The plan as `PLAN.json`: points and vectors as `[x, y, z]` arrays, poses as
/// `{"position": [x, y, z], "quaternion_wxyz": [w, x, y, z], "rotation_matrix": [[row], ...]}`
/// (nalgebra's own serde writes quaternions as `[x, y, z, w]`, which MuJoCo users misread), angles
/// in degrees, lengths in metres. Keys: `objects[{id, n_points, centre, bbox, top_plane, hull,
/// grasp{p1, p2, axis, tcp, roll_deg, width_m, approach_opening_m, approach, free_range_deg, centre_shift_m, feasible,
/// reason}}]`, `table{normal, offset}` (or null), `timings_ms{filter, smooth, mesh, segmentation,
/// grasp_points, grasp_angle, overall}`; from the front end ([`FrontEndReport`]):
/// `density{spacing_m (or null), scale, voxel_size_m, smooth_radius_m, max_edge_m,
/// support_radius_m, table_cell_m, min_object_points}`, `points{input, filtered}`,
/// `viewpoint` (the sensor position used, `PointCloud::sensor_origin`), `table_candidates`, `removed{filter, away_from_table, non_finite, below_table, table, other_planes, unsupported,
/// outside_footprint, small_components}` (point counts: `filter` and `away_from_table` (a room's
/// floor and walls set aside before the outlier filter) of the input, the others of the filtered
/// cloud) and `warnings` (an array of `"code: sentence"` strings, empty when all went as
/// expected; codes `no_points`, `no_spacing`, `too_sparse`, `too_dense`, `no_support_plane`,
/// `nothing_on_table`).
pub fn plan_to_json(plan: &GraspPlan) -> serde_json::Value {
    use serde_json::json;
    let pose = |iso: &Iso3| {
        let m: Matrix3 = *iso.rotation.to_rotation_matrix().matrix();
        let rows: Vec<serde_json::Value> = (0..3).map(|r| xyz(&[m[(r, 0)], m[(r, 1)], m[(r, 2)]])).collect();
        json!({
            "position": xyz(iso.translation.vector.as_slice()),
            "quaternion_wxyz": quat_wxyz(&iso.rotation),
            "rotation_matrix": rows,
        })
    };
    let plane = |p: &PlaneRecord| json!({ "normal": xyz(p.normal.as_slice()), "offset": p.offset });
    let objects: Vec<serde_json::Value> = plan
        .objects
        .iter()
        .map(|o| {
            let g = &o.grasp;
            json!({
                "id": o.id,
                "n_points": o.n_points,
                "centre": xyz(o.centre.coords.as_slice()),
                "bbox": {
                    "centre": xyz(o.bbox.centre.coords.as_slice()),
                    "half_extents": xyz(o.bbox.half_extents.as_slice()),
                    "quaternion_wxyz": quat_wxyz(&o.bbox.rotation),
                },
                "top_plane": o.top_plane.as_ref().map(plane),
                "hull": o.hull.iter().map(|p| xyz(p.coords.as_slice())).collect::<Vec<_>>(),
                "grasp": {
                    "p1": xyz(g.p1.coords.as_slice()),
                    "p2": xyz(g.p2.coords.as_slice()),
                    "axis": xyz(g.axis.as_slice()),
                    "tcp": pose(&g.tcp),
                    "roll_deg": g.roll_deg,
                    "width_m": g.width_m,
                    "approach_opening_m": g.approach_opening_m,
                    "approach": xyz(g.approach.as_slice()),
                    "free_range_deg": g.free_range_deg.map(|(a, b)| vec![a, b]),
                    "centre_shift_m": g.centre_shift_m,
                    "feasible": g.feasible,
                    "reason": g.reason.map(|r| r.as_str()),
                },
            })
        })
        .collect();
    let t = &plan.timings_ms;
    let f = &plan.front_end;
    let r = &f.removed;
    json!({
        "warnings": f.warnings,
        "objects": objects,
        "table": plan.table.as_ref().map(plane),
        "timings_ms": {
            "filter": t.filter,
            "smooth": t.smooth,
            "mesh": t.mesh,
            "segmentation": t.segmentation,
            "grasp_points": t.grasp_points,
            "grasp_angle": t.grasp_angle,
            "overall": t.overall,
        },
        "density": {
            "spacing_m": f.spacing_m,
            "scale": f.scale,
            "voxel_size_m": f.voxel_size_m,
            "smooth_radius_m": f.smooth_radius_m,
            "max_edge_m": f.max_edge_m,
            "support_radius_m": f.support_radius_m,
            "table_cell_m": f.table_cell_m,
            "min_object_points": f.min_object_points,
        },
        "points": { "input": f.points_in, "filtered": f.points_filtered },
        "viewpoint": f.viewpoint.map(|v| [v.x, v.y, v.z]),
        "table_candidates": f.table_candidates,
        "removed": {
            "filter": f.points_in.saturating_sub(f.points_filtered + f.points_away_from_table),
            "away_from_table": f.points_away_from_table,
            "non_finite": r.non_finite,
            "below_table": r.below_table,
            "table": r.table,
            "other_planes": r.other_planes,
            "unsupported": r.unsupported,
            "outside_footprint": r.outside_footprint,
            "small_components": r.small_components,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_has_the_documented_keys() {
        let plan = GraspPlan {
            objects: vec![],
            table: None,
            timings_ms: StageTimings::default(),
            front_end: FrontEndReport::default(),
        };
        let v = plan_to_json(&plan);
        for k in [
            "filter",
            "smooth",
            "mesh",
            "segmentation",
            "grasp_points",
            "grasp_angle",
            "overall",
        ] {
            assert!(v["timings_ms"][k].is_number(), "{k}");
        }
        assert!(v["objects"].as_array().unwrap().is_empty());
        assert!(v["table"].is_null());
        assert!(v["warnings"].as_array().unwrap().is_empty());
        for k in [
            "below_table",
            "table",
            "other_planes",
            "outside_footprint",
            "filter",
        ] {
            assert!(v["removed"][k].is_number(), "{k}");
        }
        assert!(v["density"]["spacing_m"].is_null() && v["density"]["max_edge_m"].is_number());
    }
}
