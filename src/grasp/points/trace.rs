//! What stage 3 computed for one object, step by step ([`PointsTrace`]): the box centre, the
//! cutting slab that gave the reported points, its hull, every hull edge with its distances, the
//! edge picked and the gripper check's rolls. Made on request (`graspsim explain`), never by the
//! planner itself; the plan is the same with or without it.

use crate::grasp::plan::BoundingBox;
use crate::grasp::points::PointsSettings;
use crate::math::{Point3, Vector3};
use crate::segment::plane::Plane;
use serde::Serialize;

/// The edge rule of `pick_edge` a trace was made with: which of its departures from Equ. 2 were
/// on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct EdgeRule {
    /// `points.edge_distance_to_segment`: distance to the edge segment, not the line.
    pub edge_distance_to_segment: bool,
    /// `points.require_supported_edges`: only edges on seen surface count.
    pub require_supported_edges: bool,
    /// `points.prefer_inner_edges`: edges with c on their inner side first.
    pub prefer_inner_edges: bool,
}

impl EdgeRule {
    /// The rule of `settings`.
    pub fn of(settings: &PointsSettings) -> Self {
        EdgeRule {
            edge_distance_to_segment: settings.edge_distance_to_segment,
            require_supported_edges: settings.require_supported_edges,
            prefer_inner_edges: settings.prefer_inner_edges,
        }
    }

    /// `paper (every hull line, Equ. 2)` when every departure is off, else the departures on.
    pub fn describe(&self) -> String {
        let mut on = Vec::new();
        if self.edge_distance_to_segment {
            on.push("distance to the segment");
        }
        if self.require_supported_edges {
            on.push("supported edges only");
        }
        if self.prefer_inner_edges {
            on.push("inner edges first");
        }
        if on.is_empty() {
            "the paper's (every hull line, Equ. 2's altitude)".into()
        } else {
            format!("with departures: {}", on.join(", "))
        }
    }
}

/// One hull edge of the traced slab (cloud frame, metres).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EdgeTrace {
    /// Index of the edge's first vertex in the hull.
    pub edge: usize,
    /// First vertex.
    pub a: Point3,
    /// Second vertex.
    pub b: Point3,
    /// Equ. 2: the altitude of the (shifted) centre over the edge's line.
    pub line_distance_m: f64,
    /// Distance of the centre from the edge segment.
    pub segment_distance_m: f64,
    /// The distance the rule used (one of the two).
    pub used_distance_m: f64,
    /// The foot of the rule's distance: p1 if this edge is picked.
    pub foot: Point3,
    /// Whether the centre lies on the edge's inner side.
    pub inner: bool,
    /// Whether the edge lies on seen surface (`edge_is_supported`; asked of every edge here).
    pub supported: bool,
}

/// The cutting slab that gave the reported points.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SlabTrace {
    /// Shift of the centre toward the top, metres.
    pub shift_m: f64,
    /// The shifted centre c' (c itself at shift 0).
    pub shifted_centre: Point3,
    /// The slab's points (cloud frame).
    pub slab: Vec<Point3>,
    /// Their convex hull (Equ. 1).
    pub hull: Vec<Point3>,
    /// Every hull edge, nearest first by the distance the rule uses.
    pub edges: Vec<EdgeTrace>,
    /// The edge `pick_edge` chose (its `edge` index), if any.
    pub picked: Option<usize>,
    /// The gripper check at the reported pair: every check roll (degrees, in the order tried) and
    /// whether the hand fits there.
    pub rolls: Vec<(f64, bool)>,
}

/// Stage 3 of one object, step by step (cloud frame, metres).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PointsTrace {
    /// The box centre c.
    pub centre: Point3,
    /// The cutting normal (the top plane's, or up).
    pub cut_normal: Vector3,
    /// The top plane, if RANSAC found one.
    pub top_plane: Option<Plane>,
    /// The table-aligned bounding box.
    pub bbox: BoundingBox,
    /// The edge rule used.
    pub settings_rule: EdgeRule,
    /// The slab that gave the reported points (`None`: no slab held enough points).
    pub slab: Option<SlabTrace>,
}
