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
//!    edge with the smallest d gives p1 (the foot of the perpendicular from c, clamped to the
//!    edge) and p2 = 2c − p1 (the mirror image through c: the unseen back side);
//! 5. the gripper check of a "potential lateral and above grasp" with the 3D hand model against
//!    the object's own points and the table: the pair passes when the hand fits at any roll about
//!    the grasp axis from one lateral approach through "from above" to the other
//!    ([`PointsSettings::check_rolls_deg`]); only when it fits at none, c moves toward the top
//!    surface along the top normal in 1 mm steps until the check passes (at most up to the top
//!    plane), the shift is recorded.
//!
//! Additions to the paper, needed for single-view data and documented where they act: a hull edge
//! only counts when it lies on seen surface ([`PointsSettings::require_supported_edges`]; the hull
//! of the visible half of a box, an L in the slab, or of a cylinder, an arc, closes with a chord
//! across the unseen side that runs through or near c, and would always win); an edge whose foot
//! of the perpendicular falls outside it is as far as its nearer end (`pick_edge`); the top plane
//! is refitted on a thin band ([`PointsSettings::top_refine_band_m`]); and stray extreme points do
//! not stretch the box (`trimmed_range`). The gripper check uses the same collision model and the
//! same openings as the sweep of stage 4 ([`crate::grasp::pose::PlannerHands`]), so the two stages
//! agree on every pose.
//!
//! A width beyond the gripper's maximum opening gives `TooWide` with the points still reported (the
//! paper's object 6, Manner). Frames: everything is in the cloud frame, metres.

use crate::geometry::hull::{convex_hull_2d, cross2, min_area_rectangle};
use crate::grasp::collision::{CollisionSettings, ObstacleSet};
use crate::grasp::gripper::GripperSpec;
use crate::grasp::plan::{BoundingBox, InfeasibleReason};
use crate::grasp::pose::{AxisFrame, OpeningsChecker, PlannerHands};
use crate::math::{Matrix3, Point2, Point3, UnitQuat, Vector2, Vector3, any_orthogonal};
use crate::segment::plane::{Plane, RansacSettings, fit_plane_ransac};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Settings of stage 3.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PointsSettings {
    /// Thickness of the cutting slab through c, metres (default 0.004: thick enough to hold a
    /// ring of points at 1-2 mm sampling, thin against the objects' curvature).
    pub slab_thickness_m: f64,
    /// Step of the centre shift toward the top, metres (default 0.001, as in the paper).
    pub shift_step_m: f64,
    /// Points within this distance below the object's highest point are the candidates for the
    /// top plane, metres (default 0.015).
    pub top_band_m: f64,
    /// Largest angle between the top plane's normal and up, degrees (default 20).
    pub top_max_angle_deg: f64,
    /// RANSAC inlier distance for the top plane, metres (default 0.003).
    pub top_distance_threshold_m: f64,
    /// After RANSAC the top plane is refitted (three times, least squares) to the upper points
    /// within this distance of it, metres (default 0.0015). The thinner band keeps the strip of
    /// side wall just below the rim out of the fit, which otherwise tilts the plane toward the
    /// viewer by 2-3° (and a shift of c along that normal then drifts sideways).
    pub top_refine_band_m: f64,
    /// RANSAC iterations for the top plane (default 200).
    pub top_iterations: usize,
    /// The top plane needs at least this fraction of the upper-band points as inliers (default 0.25).
    pub top_min_inlier_fraction: f64,
    /// ... and at least this many inliers (default 20).
    pub top_min_inliers: usize,
    /// At most this many upper-band points go into RANSAC (an even subsample; default 1000).
    pub top_max_points: usize,
    /// RANSAC seed (default 0x5EED).
    pub seed: u64,
    /// A slab with fewer points gives no hull at this height (default 5).
    pub min_slab_points: usize,
    /// Only hull edges lying on seen surface count (default true; see `edge_is_supported`).
    pub require_supported_edges: bool,
    /// Points within this distance of an edge's line support it, metres (default 0.003) ...
    pub edge_support_tol_m: f64,
    /// ... taken from a band of this thickness around the cutting plane, metres (default 0.012;
    /// never thinner than the slab).
    pub edge_support_band_m: f64,
    /// An edge is on seen surface when its supporting points leave no gap longer than this along
    /// it, metres (default 0.010) ...
    pub edge_support_gap_m: f64,
    /// ... or than this fraction of the edge's length, whichever is longer (default 0.4): a face
    /// seen at a slant is sampled sparsely, while a chord across the unseen side has one gap as
    /// long as itself.
    pub edge_support_gap_fraction: f64,
    /// Rolls about the grasp axis tried by the gripper check, degrees (roll 0: the hand from above,
    /// ±90: the two lateral approaches; see [`crate::grasp::pose`]); the check passes when the hand
    /// at any of them is free of the object's own points and of the table. Default −90..=90 in
    /// 5° steps, the rolls the sweep of stage 4 tries. This is how this crate reads the paper's
    /// "we check a potential lateral and above grasp ... with a simplified 3D model of the hand":
    /// the pair of points is accepted when the hand fits laterally *or* from above (or at any roll
    /// between), and the centre moves toward the top only when it fits at none of them. Checking
    /// from above alone (`[0.0]`) would shift the grasp of every object taller than the fingers
    /// (about 5 cm from the fingertip to the palm) far above the centre, although the lateral
    /// grasp at the centre fits; and a roll that the table forbids is no "potential" grasp.
    pub check_rolls_deg: Vec<f64>,
    /// The bounding box ignores up to this many stray extreme points per side (default 5) ...
    pub bbox_trim_points: usize,
    /// ... those separated from the rest by a gap wider than this, metres (default 0.003).
    pub bbox_outlier_gap_m: f64,
    /// Extend the box down to the table when the object's lowest point is near it: the table
    /// margin of the segmentation cuts off the object's foot (default true).
    pub extend_bbox_to_table: bool,
    /// ... when the gap between the lowest point and the table is at most this, metres (default 0.03).
    pub bbox_table_gap_max_m: f64,
    /// At most this many centre shifts are tried (default 1000, i.e. 1 m at 1 mm).
    pub max_shifts: usize,
    /// A pair of points narrower than this is no grasp, metres (default 0.004). When a view sees
    /// only one face of an object (a laser often sees just the front of a box), the bounding box
    /// has no depth, c lies on the seen face, the nearest hull edge passes through c and the
    /// mirror image of p1 is p1 itself: the symmetry assumption has nothing to mirror. Such a
    /// slab is skipped (and an object with nothing else is `DegenerateObject`) instead of giving
    /// a "feasible" grasp of a few tenths of a millimetre that closes on nothing.
    pub min_width_m: f64,
}

/// −90, −85, …, 90 degrees: the default rolls of the gripper check (the sweep's rolls).
fn default_check_rolls_deg() -> Vec<f64> {
    (0..=36).map(|k| -90.0 + 5.0 * k as f64).collect()
}

impl Default for PointsSettings {
    fn default() -> Self {
        PointsSettings {
            slab_thickness_m: 0.004,
            shift_step_m: 0.001,
            top_band_m: 0.015,
            top_max_angle_deg: 20.0,
            top_distance_threshold_m: 0.003,
            top_refine_band_m: 0.0015,
            top_iterations: 200,
            top_min_inlier_fraction: 0.25,
            top_min_inliers: 20,
            top_max_points: 1000,
            seed: 0x5EED,
            min_slab_points: 5,
            require_supported_edges: true,
            edge_support_tol_m: 0.003,
            edge_support_band_m: 0.012,
            edge_support_gap_m: 0.010,
            edge_support_gap_fraction: 0.4,
            check_rolls_deg: default_check_rolls_deg(),
            bbox_trim_points: 5,
            bbox_outlier_gap_m: 0.003,
            extend_bbox_to_table: true,
            bbox_table_gap_max_m: 0.03,
            max_shifts: 1000,
            min_width_m: 0.004,
        }
    }
}

impl PointsSettings {
    /// Checks the numbers; names the bad field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        for (field, v) in [
            ("slab_thickness_m", self.slab_thickness_m),
            ("shift_step_m", self.shift_step_m),
            ("top_band_m", self.top_band_m),
            ("top_distance_threshold_m", self.top_distance_threshold_m),
            ("top_refine_band_m", self.top_refine_band_m),
            ("edge_support_tol_m", self.edge_support_tol_m),
            ("edge_support_band_m", self.edge_support_band_m),
            ("edge_support_gap_m", self.edge_support_gap_m),
            ("bbox_outlier_gap_m", self.bbox_outlier_gap_m),
            ("min_width_m", self.min_width_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((field, format!("a positive finite length in metres, found {v}")));
            }
        }
        for (field, v) in [("bbox_table_gap_max_m", self.bbox_table_gap_max_m)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((
                    field,
                    format!("a non-negative finite length in metres, found {v}"),
                ));
            }
        }
        if !(self.top_max_angle_deg.is_finite() && (0.0..=90.0).contains(&self.top_max_angle_deg)) {
            return Err((
                "top_max_angle_deg",
                format!("an angle in 0..=90, found {}", self.top_max_angle_deg),
            ));
        }
        if !(0.0..1.0).contains(&self.edge_support_gap_fraction) {
            return Err((
                "edge_support_gap_fraction",
                format!("a fraction in 0..1, found {}", self.edge_support_gap_fraction),
            ));
        }
        if !(0.0..=1.0).contains(&self.top_min_inlier_fraction) {
            return Err((
                "top_min_inlier_fraction",
                format!("a fraction in 0..=1, found {}", self.top_min_inlier_fraction),
            ));
        }
        if self.check_rolls_deg.is_empty() || self.check_rolls_deg.iter().any(|r| !r.is_finite()) {
            return Err(("check_rolls_deg", "at least one finite angle in degrees".into()));
        }
        Ok(())
    }
}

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

/// The hull edge chosen by [`pick_edge`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EdgePick {
    /// Index of the edge's first vertex in the hull (the edge runs to the next vertex).
    pub edge: usize,
    /// Distance of the centre from the edge (Equ. 2's altitude when the foot lies on it), metres.
    pub d: f64,
    /// Foot of the perpendicular from the centre on the edge, clamped to the edge.
    pub foot: Point2,
}

/// An orthonormal basis (e1, e2) of the plane perpendicular to unit `n`, with e1 × e2 = n.
fn plane_basis(n: &Vector3) -> (Vector3, Vector3) {
    let e1 = any_orthogonal(n);
    (e1, n.cross(&e1))
}

/// The range of `values` without stray extremes: from each end, at most `max_trim` values are
/// dropped, namely all those before the innermost gap wider than `gap` among the outermost
/// `max_trim + 1` values. A surface's extreme samples lie close together (noise is a millimetre);
/// a stray point stands apart. Returns (min, max) of what is left; (inf, -inf) for no value.
pub(crate) fn trimmed_range(mut values: Vec<f64>, max_trim: usize, gap: f64) -> (f64, f64) {
    values.retain(|v| v.is_finite());
    let n = values.len();
    if n == 0 {
        return (f64::INFINITY, f64::NEG_INFINITY);
    }
    let k = max_trim.min(n.saturating_sub(1) / 2);
    // Only the outermost k + 1 values at each end are looked at: put them in place (two
    // selections, O(n)) and sort just those, instead of sorting everything.
    if n > 2 * (k + 1) + 16 {
        values.select_nth_unstable_by(k, f64::total_cmp);
        values[..=k].sort_unstable_by(f64::total_cmp);
        values[k + 1..].select_nth_unstable_by(n - 2 * k - 2, f64::total_cmp);
        values[n - 1 - k..].sort_unstable_by(f64::total_cmp);
    } else {
        values.sort_unstable_by(f64::total_cmp);
    }
    let lo = (1..=k)
        .rev()
        .find(|&i| values[i] - values[i - 1] > gap)
        .unwrap_or(0);
    let hi = (1..=k)
        .rev()
        .find(|&i| values[n - i] - values[n - 1 - i] > gap)
        .map(|i| n - 1 - i)
        .unwrap_or(n - 1);
    (values[lo], values[hi])
}

/// The table-aligned bounding box of `points`: z along `up`, x/y the sides of the minimum-area
/// rectangle around the top view's convex hull (x the longer side).
///
/// Stray points that survived the filter next to an object would stretch the box and move c by
/// half their distance, so along both rectangle axes and along up up to
/// `settings.bbox_trim_points` extreme points per side that stand more than
/// `settings.bbox_outlier_gap_m` apart from the rest are ignored (see [`trimmed_range`]). With `settings.extend_bbox_to_table` and a table, the
/// bottom goes down to the table when the lowest point is within `settings.bbox_table_gap_max_m`
/// of it. `None` when no point is finite.
pub(crate) fn table_aligned_bbox(
    points: &[Point3],
    up: &Vector3,
    table: Option<&Plane>,
    settings: &PointsSettings,
) -> Option<BoundingBox> {
    let up = up.try_normalize(1e-12).unwrap_or_else(Vector3::z);
    let (e1, e2) = plane_basis(&up);
    let finite = points.iter().filter(|p| p.coords.iter().all(|v| v.is_finite()));
    let (mut top_view, mut heights): (Vec<Point2>, Vec<f64>) = finite
        .map(|p| {
            (
                Point2::new(e1.dot(&p.coords), e2.dot(&p.coords)),
                up.dot(&p.coords),
            )
        })
        .unzip();
    let rect_of = |pts: &[Point2]| {
        let hull: Vec<Point2> = convex_hull_2d(pts).into_iter().map(|i| pts[i]).collect();
        min_area_rectangle(&hull)
    };
    let first = rect_of(&top_view)?;
    let (max_trim, gap) = (settings.bbox_trim_points, settings.bbox_outlier_gap_m);
    if max_trim > 0 {
        let (u, v) = (first.u, first.v());
        let ((ulo, uhi), (vlo, vhi)) = (
            trimmed_range(top_view.iter().map(|p| u.dot(&p.coords)).collect(), max_trim, gap),
            trimmed_range(top_view.iter().map(|p| v.dot(&p.coords)).collect(), max_trim, gap),
        );
        let (zlo, zhi) = trimmed_range(heights.clone(), max_trim, gap);
        let keep: Vec<usize> = (0..top_view.len())
            .filter(|&i| {
                let (a, b, z) = (u.dot(&top_view[i].coords), v.dot(&top_view[i].coords), heights[i]);
                a >= ulo && a <= uhi && b >= vlo && b <= vhi && z >= zlo && z <= zhi
            })
            .collect();
        top_view = keep.iter().map(|&i| top_view[i]).collect();
        heights = keep.iter().map(|&i| heights[i]).collect();
    }
    let rect = rect_of(&top_view)?;
    let zmax = heights.iter().copied().fold(f64::MIN, f64::max);
    let mut zmin = heights.iter().copied().fold(f64::MAX, f64::min);
    if settings.extend_bbox_to_table
        && let Some(t) = table
    {
        // Height of the table plane under the rectangle's centre.
        let nz = t.normal.dot(&up);
        if nz.abs() > 1e-6 {
            let horizontal = e1 * rect.centre.x + e2 * rect.centre.y;
            let z_table = (t.offset - t.normal.dot(&horizontal)) / nz;
            if z_table < zmin && zmin - z_table <= settings.bbox_table_gap_max_m {
                zmin = z_table;
            }
        }
    }
    let (u, v) = (rect.u, rect.v());
    let bx = e1 * u.x + e2 * u.y;
    let by = e1 * v.x + e2 * v.y;
    let centre = Point3::from(e1 * rect.centre.x + e2 * rect.centre.y + up * (zmin + zmax) / 2.0);
    let rotation = UnitQuat::from_matrix(&Matrix3::from_columns(&[bx, by, up]));
    Some(BoundingBox {
        centre,
        half_extents: Vector3::new(rect.half_u, rect.half_v, (zmax - zmin) / 2.0),
        rotation,
    })
}

/// The top surface: a RANSAC plane among the points within `settings.top_band_m` of the highest
/// one (along `up`) whose normal is within `settings.top_max_angle_deg` of up, with enough inliers,
/// refitted to the points within `settings.top_refine_band_m` of it. The normal points along up.
pub(crate) fn fit_top_plane(points: &[Point3], up: &Vector3, settings: &PointsSettings) -> Option<Plane> {
    let up = up.try_normalize(1e-12)?;
    let zmax = points.iter().map(|p| up.dot(&p.coords)).fold(f64::MIN, f64::max);
    let upper: Vec<Point3> = points
        .iter()
        .filter(|p| up.dot(&p.coords) >= zmax - settings.top_band_m)
        .copied()
        .collect();
    let stride = upper.len().div_ceil(settings.top_max_points.max(3)).max(1);
    let sample: Vec<Point3> = upper.iter().step_by(stride).copied().collect();
    if sample.len() < 3 {
        return None;
    }
    let max_angle = settings.top_max_angle_deg.to_radians();
    let min_inliers = settings
        .top_min_inliers
        .max((settings.top_min_inlier_fraction * sample.len() as f64).ceil() as usize);
    let ransac = RansacSettings {
        distance_threshold_m: settings.top_distance_threshold_m,
        max_iterations: settings.top_iterations,
        min_inliers,
        seed: settings.seed,
        normal_constraint: Some((up, max_angle)),
        ..RansacSettings::default()
    };
    let fit = fit_plane_ransac(&sample, &ransac)?;
    let orient = |p: Plane| {
        if p.normal.dot(&up) < 0.0 {
            Plane {
                normal: -p.normal,
                offset: -p.offset,
            }
        } else {
            p
        }
    };
    let mut plane = orient(fit.plane);
    for _ in 0..3 {
        let near: Vec<Point3> = upper
            .iter()
            .filter(|p| plane.signed_distance(p).abs() <= settings.top_refine_band_m)
            .copied()
            .collect();
        match Plane::from_points_least_squares(&near) {
            Some(p) => plane = orient(p),
            None => break,
        }
    }
    let ok =
        plane.normal.dot(&up).clamp(-1.0, 1.0).acos() <= max_angle + 1e-9 && fit.inliers.len() >= min_inliers;
    ok.then_some(plane)
}

/// Whether the hull edge a → b (counter-clockwise hull, so its inside is on the left) lies on seen
/// surface: the points of `support` (the band around the cutting plane, in its 2D coordinates)
/// within `tol` of its line, projected on the edge, leave no gap longer
/// than `max_gap` or `gap_fraction` of the edge's length, whichever is longer (the edge's ends
/// count as covered by its own vertices).
pub(crate) fn edge_is_supported(
    a: &Point2,
    b: &Point2,
    support: &[Point2],
    tol: f64,
    max_gap: f64,
    gap_fraction: f64,
) -> bool {
    let e = b - a;
    let len = e.norm();
    let max_gap = max_gap.max(gap_fraction * len);
    if len <= max_gap {
        return true;
    }
    let dir = e / len;
    let inward = Vector2::new(-dir.y, dir.x);
    let mut ts: Vec<f64> = support
        .iter()
        .filter_map(|q| {
            let w = q - a;
            let (t, h) = (dir.dot(&w), inward.dot(&w));
            (t >= 0.0 && t <= len && h >= -tol && h <= tol).then_some(t)
        })
        .collect();
    ts.push(0.0);
    ts.push(len);
    ts.sort_unstable_by(f64::total_cmp);
    ts.windows(2).all(|w| w[1] - w[0] <= max_gap)
}

/// Picks the hull edge nearest to the centre (the 2D origin). The distance of an edge is the
/// altitude of Equ. 2, d = |v × w| / |v| (v the edge direction, w the vector from the edge's start
/// to the centre), when the foot of the perpendicular lies on the edge, and the distance to the
/// nearer end otherwise: with the centre inside the hull both agree on the nearest edge; with the
/// centre outside (a hull of the seen side only) the line of a short edge far to the side could
/// pass close to c while its points are far from it.
///
/// Edges are taken in tiers and the first non-empty tier wins: supported edges with the centre on
/// their inner side; then supported edges; then (or always, when `require_supported_edges` is
/// false) edges with the centre on their inner side; then all edges. `None` when the hull has
/// fewer than two distinct vertices. `EdgePick::d` is the distance used.
pub(crate) fn pick_edge(hull: &[Point2], support: &[Point2], settings: &PointsSettings) -> Option<EdgePick> {
    if hull.len() < 2 {
        return None;
    }
    let c = Point2::origin();
    // Every edge's distance and side first; support (the costly test, a pass over the band's
    // points) is asked only of the candidates in order of distance, until a tier is decided.
    let mut edges: Vec<(EdgePick, bool, Point2, Point2)> = Vec::with_capacity(hull.len());
    for i in 0..hull.len() {
        let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
        let v = b - a;
        let len = v.norm();
        if len <= 1e-12 {
            continue;
        }
        let w = c - a;
        let cross = v.x * w.y - v.y * w.x;
        let t_raw = v.dot(&w) / (len * len);
        let t = t_raw.clamp(0.0, 1.0);
        let foot = a + v * t;
        let d = if t == t_raw {
            cross.abs() / len
        } else {
            (foot - c).norm()
        }; // Equ. 2 on the edge
        let inner = cross2(&a, &b, &c) >= 0.0;
        edges.push((EdgePick { edge: i, d, foot }, inner, a, b));
    }
    // Nearest first, ties to the lower edge index (as a scan keeping the first minimum would).
    edges.sort_by(|x, y| x.0.d.total_cmp(&y.0.d).then(x.0.edge.cmp(&y.0.edge)));
    let supported = |a: &Point2, b: &Point2| {
        edge_is_supported(
            a,
            b,
            support,
            settings.edge_support_tol_m,
            settings.edge_support_gap_m,
            settings.edge_support_gap_fraction,
        )
    };
    if settings.require_supported_edges {
        // Tier 1: the nearest supported inner edge; tier 2: the nearest supported edge (an inner
        // one would have been found in tier 1, so only the others are asked).
        let mut outer_supported = None;
        for (pick, inner, a, b) in &edges {
            if supported(a, b) {
                if *inner {
                    return Some(*pick);
                }
                outer_supported.get_or_insert(*pick);
            }
        }
        if outer_supported.is_some() {
            return outer_supported;
        }
    }
    // Tier 3: the nearest inner edge; tier 4: the nearest edge.
    edges.iter().find(|e| e.1).or(edges.first()).map(|e| e.0)
}

/// Everything stage 3 needs to know about the hand and its checks.
struct Checker<'a> {
    gripper: &'a GripperSpec,
    collision: &'a CollisionSettings,
    /// The grasped object's voxel points, none foreign (the other objects are stage 4's: the check
    /// asks whether the points allow a grasp of this object at all, not whether the scene allows
    /// it).
    own_points: Vec<(Point3, bool)>,
    /// The table, when known: a roll whose hand reaches into it is no potential grasp.
    table: Option<Plane>,
    up: Vector3,
    /// The check rolls in the order they are tried: nearest to "from above" (0°) first.
    rolls: Vec<f64>,
}

impl Checker<'_> {
    /// The first check roll (degrees) at which the hand fits the object's own points and the
    /// table, if any (the rolls are tried nearest to "from above" first).
    fn fits(&self, p1: &Point3, p2: &Point3, width: f64) -> Option<f64> {
        if width > self.gripper.max_opening_m {
            return None;
        }
        let frame = AxisFrame::new(p1, p2, &self.up)?;
        // The hand at the same openings and with the same collision model as the sweep of stage 4
        // (one model for both stages); the points are put in the axis frame once, each roll is
        // then a 2D rotation per point.
        let hands = PlannerHands::new(self.gripper, width, self.collision);
        let checker = OpeningsChecker::from_points(
            &hands,
            frame,
            &self.own_points,
            self.table.as_ref(),
            self.collision,
        );
        // The rolls alternate sides (0, -5, 5, -10, ...): one hint per side.
        let (mut below, mut above) = (Vec::new(), Vec::new());
        self.rolls.iter().copied().find(|r| {
            let recent = if *r < 0.0 { &mut below } else { &mut above };
            checker.fit_hinted(r.to_radians(), recent).is_some()
        })
    }
}

/// Stage 3 for one object whose points are also in `obstacles` under the label `own` (as the
/// planner does it: one obstacle set for the whole scene). See the module docs for the method.
/// The same as `ObjectSlabs::new` then `ObjectSlabs::grasp_points`.
#[allow(clippy::too_many_arguments)]
pub fn grasp_points_with(
    points: &[Point3],
    up: &Vector3,
    table: Option<&Plane>,
    gripper: &GripperSpec,
    settings: &PointsSettings,
    collision: &CollisionSettings,
    obstacles: &ObstacleSet,
    own: Option<u32>,
) -> GraspPoints {
    match ObjectSlabs::new(points, up, table, settings) {
        Ok(slabs) => slabs.grasp_points(table, gripper, settings, collision, obstacles, own),
        Err(degenerate) => *degenerate,
    }
}

/// The part of stage 3 for one object that needs no obstacles (steps 1 and 2 of the module docs,
/// and the points ordered by height over the centre for the slabs of step 3), so that the planner
/// can compute it while the scene's obstacle set is built.
#[derive(Debug, Clone)]
pub(crate) struct ObjectSlabs {
    /// Up, unit length (cloud frame).
    up: Vector3,
    bbox: BoundingBox,
    /// The box centre c, cloud frame, metres.
    centre: Point3,
    top_plane: Option<Plane>,
    /// The cutting normal n (the top plane's, else up) and an in-plane basis.
    n: Vector3,
    e1: Vector3,
    e2: Vector3,
    /// Height above c along n (metres) and in-plane coordinates of every finite point, ascending
    /// in height.
    rows: Vec<(f64, Point2)>,
    /// Distance from c to the top along n, metres (at least 0 when used).
    top_dist: f64,
}

impl ObjectSlabs {
    /// Steps 1 and 2 for `points` (cloud frame, metres) with `up` (any length; +z when zero or not
    /// finite). `Err` holds the degenerate result when the points have no bounding box (none
    /// finite).
    pub(crate) fn new(
        points: &[Point3],
        up: &Vector3,
        table: Option<&Plane>,
        settings: &PointsSettings,
    ) -> Result<ObjectSlabs, Box<GraspPoints>> {
        let up = up
            .try_normalize(1e-12)
            .filter(|u| u.iter().all(|v| v.is_finite()))
            .unwrap_or_else(Vector3::z);
        let finite: Vec<Point3> = points
            .iter()
            .filter(|p| p.coords.iter().all(|v| v.is_finite()))
            .copied()
            .collect();
        let Some(bbox) = table_aligned_bbox(&finite, &up, table, settings) else {
            return Err(Box::new(degenerate(
                Point3::origin(),
                &up,
                None,
                up,
                empty_bbox(),
            )));
        };
        let c = bbox.centre;
        let top_plane = fit_top_plane(&finite, &up, settings);
        let n = top_plane.map(|t| t.normal).unwrap_or(up);
        let (e1, e2) = plane_basis(&n);
        // Height above c along n and in-plane coordinates of every point, sorted by height so that
        // each slab is a contiguous range.
        let mut rows: Vec<(f64, Point2)> = finite
            .iter()
            .map(|p| {
                let q = p - c;
                (n.dot(&q), Point2::new(e1.dot(&q), e2.dot(&q)))
            })
            .collect();
        rows.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        let top_dist = match &top_plane {
            Some(t) => -t.signed_distance(&c),
            None => rows.last().map(|r| r.0).unwrap_or(0.0),
        };
        Ok(ObjectSlabs {
            up,
            bbox,
            centre: c,
            top_plane,
            n,
            e1,
            e2,
            rows,
            top_dist,
        })
    }

    /// Steps 3 to 5 (the slabs, their hulls and edges, the gripper checks and the centre shifts)
    /// for the object, whose points are also in `obstacles` under the label `own`; `table` and
    /// `settings` as given to [`ObjectSlabs::new`].
    pub(crate) fn grasp_points(
        &self,
        table: Option<&Plane>,
        gripper: &GripperSpec,
        settings: &PointsSettings,
        collision: &CollisionSettings,
        obstacles: &ObstacleSet,
        own: Option<u32>,
    ) -> GraspPoints {
        let ObjectSlabs {
            up,
            bbox,
            centre: c,
            top_plane,
            n,
            e1,
            e2,
            ref rows,
            top_dist,
        } = *self;
        let step = settings.shift_step_m;
        let n_shifts = ((top_dist.max(0.0) / step + 1e-9).floor() as usize).min(settings.max_shifts);
        let half = settings.slab_thickness_m / 2.0;
        let checker = Checker {
            gripper,
            collision,
            own_points: obstacles
                .points()
                .iter()
                .zip(obstacles.labels())
                .filter(|(_, l)| Some(**l) == own)
                .map(|(p, _)| (*p, false))
                .collect(),
            table: table.copied(),
            up,
            rolls: {
                let mut rolls = settings.check_rolls_deg.clone();
                rolls.sort_by(|a, b| a.abs().total_cmp(&b.abs()).then(a.total_cmp(b)));
                rolls
            },
        };
        // One centre shift: the slab, its hull, the edge, the pair and the hand check (None when
        // the slab is too thin or gives no usable edge).
        let at_shift = |k: usize| -> Option<GraspPoints> {
            let s = k as f64 * step;
            let lo = rows.partition_point(|r| r.0 < s - half);
            let hi = rows.partition_point(|r| r.0 <= s + half);
            if hi - lo < settings.min_slab_points.max(2) {
                return None;
            }
            let slab: Vec<Point2> = rows[lo..hi].iter().map(|r| r.1).collect();
            let hull: Vec<Point2> = convex_hull_2d(&slab).into_iter().map(|i| slab[i]).collect();
            // Whether an edge lies on seen surface is judged on a thicker band than the slab: a face
            // seen at a slant is sampled in sparse rows that a thin slab may catch only in part.
            let band = settings.edge_support_band_m.max(settings.slab_thickness_m) / 2.0;
            let (blo, bhi) = (
                rows.partition_point(|r| r.0 < s - band),
                rows.partition_point(|r| r.0 <= s + band),
            );
            let support: Vec<Point2> = rows[blo..bhi].iter().map(|r| r.1).collect();
            let pick = pick_edge(&hull, &support, settings)?;
            let ck = c + n * s;
            let p1 = ck + e1 * pick.foot.x + e2 * pick.foot.y;
            let p2 = Point3::from(ck.coords * 2.0 - p1.coords);
            let width = (p2 - p1).norm();
            if width < settings.min_width_m {
                return None;
            }
            let fit = checker.fits(&p1, &p2, width);
            Some(GraspPoints {
                bbox,
                centre: c,
                top_plane,
                cut_normal: n,
                hull: hull.iter().map(|h| ck + e1 * h.x + e2 * h.y).collect(),
                p1,
                p2,
                axis: (p2 - p1) / width,
                width_m: width,
                centre_shift_m: s,
                check_roll_deg: fit,
                n_slab_points: slab.len(),
                reason: None,
            })
        };
        // The shifts are tried in order, in batches run in parallel; the first that fits wins, so
        // the answer does not depend on the thread count. The first batch has one shift per thread
        // (most objects fit at once); later ones double in size up to four shifts per thread: an
        // object that needs many shifts (or fits at none, as a too wide one) pays for a few
        // synchronisations instead of one per thread's worth of shifts, and a batch computes fewer
        // than four shifts per thread beyond the winner. (Unbounded doubling computed up to as many
        // shifts beyond the winner as before it: on the paper's scene 5, 92 shifts where 57 decide.)
        let threads = rayon::current_num_threads().max(1);
        let mut batch = threads;
        let mut first: Option<GraspPoints> = None;
        let mut k0 = 0;
        while k0 <= n_shifts {
            let k1 = (k0 + batch).min(n_shifts + 1);
            batch = (batch * 2).min(4 * threads);
            let results: Vec<Option<GraspPoints>> = (k0..k1).into_par_iter().map(at_shift).collect();
            for result in results.into_iter().flatten() {
                if result.check_roll_deg.is_some() {
                    return result;
                }
                if first.is_none() {
                    first = Some(result);
                }
            }
            k0 = k1;
        }
        match first {
            Some(mut g) => {
                g.reason = Some(if g.width_m > gripper.max_opening_m {
                    InfeasibleReason::TooWide
                } else {
                    InfeasibleReason::NoGripperFit
                });
                g
            }
            None => degenerate(c, &up, top_plane, n, bbox),
        }
    }
}

/// Stage 3 for a lone object: builds the object's own obstacle set, then [`grasp_points_with`].
pub fn grasp_points(
    points: &[Point3],
    up: &Vector3,
    table: Option<&Plane>,
    gripper: &GripperSpec,
    settings: &PointsSettings,
    collision: &CollisionSettings,
) -> GraspPoints {
    let obstacles = ObstacleSet::new([(0u32, points)], collision);
    grasp_points_with(
        points,
        up,
        table,
        gripper,
        settings,
        collision,
        &obstacles,
        Some(0),
    )
}

fn empty_bbox() -> BoundingBox {
    BoundingBox {
        centre: Point3::origin(),
        half_extents: Vector3::zeros(),
        rotation: UnitQuat::identity(),
    }
}

fn degenerate(
    c: Point3,
    up: &Vector3,
    top_plane: Option<Plane>,
    n: Vector3,
    bbox: BoundingBox,
) -> GraspPoints {
    GraspPoints {
        bbox,
        centre: c,
        top_plane,
        cut_normal: n,
        hull: Vec::new(),
        p1: c,
        p2: c,
        axis: any_orthogonal(up),
        width_m: 0.0,
        centre_shift_m: 0.0,
        check_roll_deg: None,
        n_slab_points: 0,
        reason: Some(InfeasibleReason::DegenerateObject),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p2(x: f64, y: f64) -> Point2 {
        Point2::new(x, y)
    }

    /// Dense points on the visible L of a 60 × 100 mm rectangle centred at the origin.
    fn l_shape() -> Vec<Point2> {
        let mut v = Vec::new();
        for i in 0..=60 {
            v.push(p2(-0.03 + i as f64 * 0.001, -0.05));
        }
        for i in 0..=100 {
            v.push(p2(-0.03, -0.05 + i as f64 * 0.001));
        }
        v
    }

    #[test]
    fn chord_across_the_unseen_side_is_not_an_edge() {
        let slab = l_shape();
        let hull: Vec<Point2> = convex_hull_2d(&slab).into_iter().map(|i| slab[i]).collect();
        assert_eq!(hull.len(), 3);
        let s = PointsSettings::default();
        let pick = pick_edge(&hull, &slab, &s).unwrap();
        // The narrower dimension (60 mm, along x) is across the face at x = -0.03.
        assert!((pick.d - 0.03).abs() < 1e-9, "d = {}", pick.d);
        assert!((pick.foot - p2(-0.03, 0.0)).norm() < 1e-9);
        // Without the support rule the hypotenuse (through the centre) wins, as in a literal reading.
        let literal = PointsSettings {
            require_supported_edges: false,
            ..Default::default()
        };
        assert!(pick_edge(&hull, &slab, &literal).unwrap().d < 1e-9);
    }

    #[test]
    fn equ2_altitude() {
        // Edge from (1, -1) to (1, 1); centre at the origin: altitude 1.
        let hull = vec![p2(1.0, -1.0), p2(1.0, 1.0), p2(-1.0, 1.0), p2(-1.0, -1.0)];
        let s = PointsSettings {
            require_supported_edges: false,
            ..Default::default()
        };
        let pick = pick_edge(&hull, &hull, &s).unwrap();
        assert!((pick.d - 1.0).abs() < 1e-12);
        assert!(pick_edge(&hull[..1], &hull, &s).is_none());
    }

    #[test]
    fn bbox_of_rotated_box_points() {
        let yaw = 0.4f64;
        let rot = UnitQuat::from_axis_angle(&Vector3::z_axis(), yaw);
        let pts: Vec<Point3> = (0..=10)
            .flat_map(|i| (0..=10).flat_map(move |j| (0..=10).map(move |k| (i, j, k))))
            .map(|(i, j, k)| {
                let local = Vector3::new(
                    -0.05 + 0.01 * i as f64,
                    -0.02 + 0.004 * j as f64,
                    0.01 + 0.009 * k as f64,
                );
                Point3::from(rot * local + Vector3::new(0.3, -0.1, 0.0))
            })
            .collect();
        let table = Plane {
            normal: Vector3::z(),
            offset: 0.0,
        };
        let s = PointsSettings::default();
        let b = table_aligned_bbox(&pts, &Vector3::z(), Some(&table), &s).unwrap();
        assert!(
            (b.half_extents - Vector3::new(0.05, 0.02, 0.05)).norm() < 1e-9,
            "{:?}",
            b.half_extents
        );
        assert!(
            (b.centre - Point3::new(0.3, -0.1, 0.05)).norm() < 1e-9,
            "extended to the table"
        );
        let bx = b.rotation * Vector3::x();
        assert!(bx.dot(&(rot * Vector3::x())).abs() > 1.0 - 1e-9);
        let flat = PointsSettings {
            extend_bbox_to_table: false,
            ..Default::default()
        };
        let unextended = table_aligned_bbox(&pts, &Vector3::z(), Some(&table), &flat).unwrap();
        assert!((unextended.centre.z - 0.055).abs() < 1e-9);
        assert!(table_aligned_bbox(&[], &Vector3::z(), None, &s).is_none());
        // Stray points beside the box are trimmed away.
        let mut stray = pts.clone();
        stray.extend([
            Point3::new(0.5, 0.0, 0.05),
            Point3::new(0.3, -0.3, 0.2),
            Point3::new(0.2, 0.1, 0.0),
        ]);
        let t = table_aligned_bbox(&stray, &Vector3::z(), Some(&table), &s).unwrap();
        assert!((t.half_extents - b.half_extents).norm() < 1e-9 && (t.centre - b.centre).norm() < 1e-9);
    }

    #[test]
    fn trimming_drops_only_stray_extremes() {
        let dense: Vec<f64> = (0..100).map(|i| i as f64 * 0.001).collect();
        assert_eq!(trimmed_range(dense.clone(), 5, 0.003), (0.0, 0.099));
        let mut stray = dense.clone();
        stray.extend([0.2, 0.21, -0.05]);
        assert_eq!(trimmed_range(stray, 5, 0.003), (0.0, 0.099));
        let mut too_many = dense;
        too_many.extend([0.2, 0.201, 0.202, 0.203, 0.204, 0.205]);
        assert_eq!(
            trimmed_range(too_many, 5, 0.003).1,
            0.205,
            "more strays than max_trim stay"
        );
        assert_eq!(
            trimmed_range(vec![], 5, 0.003),
            (f64::INFINITY, f64::NEG_INFINITY)
        );
        assert_eq!(trimmed_range(vec![1.0, f64::NAN, 5.0], 5, 0.003), (1.0, 5.0));
    }

    #[test]
    fn lazy_support_tests_pick_the_edge_of_the_tiered_scan() {
        use rand::{Rng, SeedableRng};
        // The reference: every edge's support tested, the first non-empty tier's nearest edge.
        fn tiered(hull: &[Point2], support: &[Point2], s: &PointsSettings) -> Option<(usize, f64)> {
            let mut best: [Option<(usize, f64)>; 4] = [None; 4];
            for i in 0..hull.len() {
                let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
                let (v, w) = (b - a, -a.coords);
                let len = v.norm();
                if len <= 1e-12 {
                    continue;
                }
                let t_raw = v.dot(&w) / (len * len);
                let t = t_raw.clamp(0.0, 1.0);
                let d = if t == t_raw {
                    (v.x * w.y - v.y * w.x).abs() / len
                } else {
                    (a + v * t).coords.norm()
                };
                let inner = cross2(&a, &b, &Point2::origin()) >= 0.0;
                let sup = s.require_supported_edges
                    && edge_is_supported(
                        &a,
                        &b,
                        support,
                        s.edge_support_tol_m,
                        s.edge_support_gap_m,
                        s.edge_support_gap_fraction,
                    );
                for (k, in_tier) in [sup && inner, sup, inner, true].iter().enumerate() {
                    if *in_tier && best[k].is_none_or(|b| d < b.1) {
                        best[k] = Some((i, d));
                    }
                }
            }
            best.into_iter().flatten().next()
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        for case in 0..400 {
            let centre = Point2::new(rng.random_range(-0.03..0.03), rng.random_range(-0.03..0.03));
            let pts: Vec<Point2> = (0..rng.random_range(3..80))
                .map(|_| {
                    Point2::new(rng.random_range(-0.05..0.05), rng.random_range(-0.03..0.04)) - centre.coords
                })
                .collect();
            let hull: Vec<Point2> = convex_hull_2d(&pts).into_iter().map(|i| pts[i]).collect();
            // Support on a random part of the points, so that some edges lack it.
            let support: Vec<Point2> = pts.iter().copied().filter(|_| rng.random_bool(0.5)).collect();
            let s = PointsSettings {
                require_supported_edges: case % 4 != 0,
                ..PointsSettings::default()
            };
            let got = pick_edge(&hull, &support, &s).map(|p| (p.edge, p.d));
            assert_eq!(got, tiered(&hull, &support, &s), "case {case}");
        }
    }

    #[test]
    fn trimming_by_selection_matches_trimming_a_sorted_copy() {
        use rand::{Rng, SeedableRng};
        // The reference: the same rule on a fully sorted copy.
        let reference = |mut v: Vec<f64>, max_trim: usize, gap: f64| {
            v.sort_by(f64::total_cmp);
            let n = v.len();
            let k = max_trim.min((n - 1) / 2);
            let lo = (1..=k).rev().find(|&i| v[i] - v[i - 1] > gap).unwrap_or(0);
            let hi = (1..=k)
                .rev()
                .find(|&i| v[n - i] - v[n - 1 - i] > gap)
                .map_or(n - 1, |i| n - 1 - i);
            (v[lo], v[hi])
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        for case in 0..300 {
            let n = rng.random_range(1..400);
            let v: Vec<f64> = (0..n)
                .map(|_| {
                    let x: f64 = rng.random_range(0.0..0.1);
                    if rng.random_bool(0.03) {
                        x * 4.0 - 0.15
                    } else {
                        (x * 1000.0).round() / 1000.0
                    }
                })
                .collect();
            let max_trim = rng.random_range(0..8);
            assert_eq!(
                trimmed_range(v.clone(), max_trim, 0.003),
                reference(v, max_trim, 0.003),
                "case {case}"
            );
        }
    }

    #[test]
    fn settings_validation_names_fields() {
        assert!(PointsSettings::default().validate().is_ok());
        let s = PointsSettings {
            slab_thickness_m: -1.0,
            ..Default::default()
        };
        assert_eq!(s.validate().unwrap_err().0, "slab_thickness_m");
        let s = PointsSettings {
            check_rolls_deg: vec![],
            ..Default::default()
        };
        assert_eq!(s.validate().unwrap_err().0, "check_rolls_deg");
    }

    /// Points on the surface of an upright box of half extents `h` standing on the table at `c`,
    /// turned by `yaw` about z, every `step` metres.
    fn box_surface(c: Point2, h: Vector3, yaw: f64, step: f64) -> Vec<Point3> {
        let (sy, cy) = yaw.sin_cos();
        let n = |half: f64| ((2.0 * half / step).ceil() as usize).max(1);
        let mut out = Vec::new();
        let mut push = |x: f64, y: f64, z: f64| {
            out.push(Point3::new(c.x + cy * x - sy * y, c.y + sy * x + cy * y, z));
        };
        let (nx, ny, nz) = (n(h.x), n(h.y), n(h.z));
        for i in 0..=nx {
            for j in 0..=ny {
                let (x, y) = (
                    -h.x + 2.0 * h.x * i as f64 / nx as f64,
                    -h.y + 2.0 * h.y * j as f64 / ny as f64,
                );
                push(x, y, 2.0 * h.z);
            }
            for k in 0..=nz {
                let (x, z) = (
                    -h.x + 2.0 * h.x * i as f64 / nx as f64,
                    2.0 * h.z * k as f64 / nz as f64,
                );
                push(x, -h.y, z);
                push(x, h.y, z);
            }
        }
        for j in 0..=ny {
            for k in 0..=nz {
                let (y, z) = (
                    -h.y + 2.0 * h.y * j as f64 / ny as f64,
                    2.0 * h.z * k as f64 / nz as f64,
                );
                push(-h.x, y, z);
                push(h.x, y, z);
            }
        }
        out
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        /// Stage 3's gripper check and stage 4's sweep are one collision model: for the object's
        /// own points and the table, a roll passes the check exactly when the sweep finds it free.
        #[test]
        fn gripper_check_and_sweep_agree_on_every_roll(
            hx in 0.01f64..0.06, hy in 0.01f64..0.05, hz in 0.02f64..0.09,
            yaw in -3.2f64..3.2, height in 0.1f64..0.95, shift in -0.02f64..0.02,
            axis_turn in -0.3f64..0.3,
        ) {
            use crate::grasp::collision::ObstacleSet;
            use crate::grasp::pose::{PlannerHands, PoseSettings, sweep};
            let gripper = GripperSpec::default_hand();
            let collision = CollisionSettings::default();
            let pts = box_surface(Point2::new(0.1, 0.0), Vector3::new(hx, hy, hz), yaw, 0.004);
            let obstacles = ObstacleSet::new([(0u32, pts.as_slice())], &collision);
            let table = Plane { normal: Vector3::z(), offset: 0.0 };
            // A grasp across the box's y extent (turned a little), at some height, off-centre.
            let (sy, cy) = (yaw + axis_turn).sin_cos();
            let across = Vector3::new(-sy, cy, 0.0);
            let centre = Point3::new(0.1 + shift * cy, shift * sy, 2.0 * hz * height);
            let p1 = centre - across * hy;
            let p2 = centre + across * hy;
            let width = 2.0 * hy;
            let pose = PoseSettings::default();
            let frame = AxisFrame::new(&p1, &p2, &Vector3::z()).unwrap();
            let hands = PlannerHands::new(&gripper, width, &collision);
            let swept = sweep(&frame, &hands, &obstacles, Some(0), Some(&table), &pose);
            for (roll, free) in swept.rolls_deg.iter().zip(&swept.free) {
                let checker = Checker {
                    gripper: &gripper,
                    collision: &collision,
                    own_points: obstacles.points().iter().map(|p| (*p, false)).collect(),
                    table: Some(table),
                    up: Vector3::z(),
                    rolls: vec![*roll],
                };
                proptest::prop_assert_eq!(checker.fits(&p1, &p2, width).is_some(), *free, "roll {}", roll);
            }
        }
    }
}
