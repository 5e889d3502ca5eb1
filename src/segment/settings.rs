//! The segmentation's settings ([`SegmentSettings`], [`TableModel`]), their checks and the error
//! [`segment`](crate::segment::segment) gives for settings out of range.

use crate::math::Vector3;
use crate::segment::plane::{Plane, RansacSettings};
use serde::{Deserialize, Serialize};

/// Where the supporting table is.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TableModel {
    /// Find it with RANSAC (clouds that see the table). The default.
    #[default]
    Detect,
    /// A known plane (cloud frame), e.g. from calibration. Its normal is turned toward the
    /// viewpoint when known, else toward `up_hint` when given, else used as given (so give it
    /// pointing up, toward the objects).
    Known(Plane),
    /// No table: every point is a candidate object point, as when none is found; the rules of
    /// `segment::no_table` for such clouds hold (with a vertical up, the support rule and the
    /// stacked merge on the cloud's lowest point).
    None,
}

/// Settings of [`segment`]. Defaults suit a table scene voxelised at 3–4 mm, seen by a laser
/// (millimetre noise) or by stereo (noise of a few millimetres, more at the far end of the table,
/// a calibration off by a few millimetres and half a degree).
///
/// [`segment`]: crate::segment::segment
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SegmentSettings {
    /// Where the table is. Default [`TableModel::Detect`].
    pub table: TableModel,
    /// RANSAC for [`TableModel::Detect`]. Default [`RansacSettings::default`] (5 mm threshold).
    pub ransac: RansacSettings,
    /// Points less than this far above the table (and all points below it) are removed, metres.
    /// Default 0.006 (three times the stereo noise at 0.8 m).
    pub table_margin_m: f64,
    /// Points lower than this above the table are kept only when the object rises above them: some
    /// point at least this high must lie within `support_radius_m` of them in the top view (see
    /// `footprint::supported_by_higher`). This removes the patches that stereo noise and
    /// mismatches leave a centimetre or two above the table, and table points that matching and
    /// smoothing smear up an object's base; objects must therefore rise at least this high.
    /// 0 turns the rule off. Metres; default 0.015.
    pub support_height_m: f64,
    /// Top-view radius of the support rule, metres. It must exceed the scatter of a vertical face's
    /// samples in the top view (noise along the view ray) and stays small, because it is also how
    /// far table points in front of a face survive. Default 0.005.
    pub support_radius_m: f64,
    /// Components none of whose points lies within this distance of the convex hull of a detected
    /// table's inliers in the top view are dropped: what stands beyond the table's edge (walls,
    /// people, the robot) is not on it. Metres; `None` keeps them. Whole components are judged,
    /// not points, because an object hides the table behind it: one at the far edge of the seen
    /// table reaches beyond the hull. Not used for [`TableModel::Known`], whose extent is not
    /// known. Default `Some(0.02)`.
    pub table_region_margin_m: Option<f64>,
    /// Triangles with a 3D edge longer than this are dropped, metres. It must exceed the sample
    /// spacing on the objects (4 mm voxels: 4–7 mm between neighbours) and stay below the gaps that
    /// separate objects. Default 0.01.
    pub max_edge_m: f64,
    /// Components with fewer points are dropped (noise, stray table patches). Default 40.
    pub min_object_points: usize,
    /// With a table, two components one above the other in the top view are one object (see
    /// `footprint::merge_stacked`): they merge when at least this fraction of the smaller one's
    /// points lie inside the larger one's top-view hull (within `support_radius_m`). A value
    /// outside (0, 1] turns merging off. Default 0.5.
    pub stacked_overlap_fraction: f64,
    /// Touching objects are split where their seen surface folds (`segment::crease`): a point
    /// is on a fold when two points of its mesh 1-ring fail the convex test with normals more
    /// than this angle apart, radians. Three times the scatter of two fitted normals on a plane
    /// (about 15° with the smoothing's 8 mm fits and 1–1.5 mm depth noise) and half the turn of a
    /// right-angle fold. Needs the sensor's viewpoint. A value outside (0, π) turns the rule off.
    /// Default 0.785 (45°).
    pub crease_angle_rad: f64,
    /// With `crease_angle_rad`: a pair of points folds only when one lies more than this in
    /// front of the other's tangent plane (on a convex surface each lies behind the other's),
    /// metres. Twice the Kinect's random depth error at 1 m (1.5 mm, Khoshelham and Oude
    /// Elberink 2012), three times a laser's: below it the sign is noise at a convex edge.
    /// Default 0.003.
    pub crease_depth_m: f64,
    /// The table's up direction when known in advance (cloud frame, need not be unit); it
    /// constrains the table search and orients the view. Default `None`.
    pub up_hint: Option<Vector3>,
    /// With an up hint and no `ransac.normal_constraint`, the table normal must lie within this
    /// angle of the hint, radians. Default 0.44 (25°).
    pub table_max_tilt_rad: f64,
    /// A table candidate must hold at least this fraction of the finite points. Default 0.15.
    pub table_min_fraction: f64,
    /// A table candidate's inliers must spread at least this far in every direction of its plane,
    /// metres: the side of a uniformly filled square with the same smallest second moment
    /// (`sqrt(12 λ_min)` of the inliers' in-plane covariance). A table seen by a sensor is tens of
    /// centimetres across, while an object face (the largest plane of a laser scan that cannot see
    /// the table) is a few centimetres to 15 cm, and a strip of a cylinder is narrower still.
    /// Default 0.15.
    pub table_min_extent_m: f64,
    /// The support test of a table candidate counts only points farther than this from it, metres:
    /// far enough that the noise tails of the table itself (stereo: a few millimetres, up to a
    /// centimetre at the far end) do not count, near enough that the faces of a box whose top or
    /// front face is the candidate do. Default 0.015.
    pub table_side_margin_m: f64,
    /// A candidate is rejected when the points inside its footprint and less than
    /// `table_min_extent_m` below it (beyond the side margin) outnumber the points above it and
    /// exceed this fraction of its inliers: the faces of a box below its top are about as large as
    /// the top, while what a sensor sees just under a table's edge (its apron, mismatches) is small
    /// against the table, and the floor seen under a table lies deeper. Default 0.25.
    pub table_below_fraction: f64,
    /// Planes tried as the table (each plane's inliers are set aside before the next search; the
    /// search stops at the first plane smaller than `table_min_fraction`, or at 32 candidates).
    /// Default 4: the table, the floor, a wall or two.
    pub table_attempts: usize,
    /// Cell of the table's occupied region, metres: the candidate's inliers are binned into cells
    /// of this side in its plane, and its footprint is the convex hull of the inliers of the
    /// largest 8-connected set of occupied cells, so that points far away that happen to lie on
    /// the same plane (the floor seen at the far end of a room, a patch of noise, another table)
    /// do not widen it. It must exceed the gaps in a seen table (the spacing of its samples and
    /// the shadows of thin objects) and stay below the gaps between a table and what lies beyond
    /// it. Default 0.02.
    pub table_cell_m: f64,
    /// Before the outlier filter, the planner looks for the table on a sample of the cloud
    /// (`NEIGHBOURHOOD_SAMPLE` points) and, when at least this fraction of the points lies
    /// away from it (beyond `neighbourhood_margin_m` of its footprint, or deeper than
    /// `table_min_extent_m` below it: the floor of a room, walls, far-range clutter), keeps only
    /// the table's neighbourhood (`table_neighbourhood`), so that the filter, the smoothing and
    /// the segmentation work on the table and what stands on it. A value outside (0, 1] turns the
    /// crop off. Default 0.25: a scene of a table seen from above (the paper's) keeps nearly all
    /// its points near the table and is never cropped.
    pub neighbourhood_crop_fraction: f64,
    /// How far beyond the coarse table's footprint (top view) the neighbourhood reaches, metres.
    /// An object standing at the far edge of the seen table hides the table behind it, so it
    /// reaches beyond the footprint by up to its own depth: the hand (100 mm opening) holds objects
    /// at most 10 cm across their grasp axis, and 0.3 m covers their length along it with room to
    /// spare (the paper's objects are at most about 25 cm long). Default 0.3.
    pub neighbourhood_margin_m: f64,
}

impl Default for SegmentSettings {
    fn default() -> Self {
        SegmentSettings {
            table: TableModel::Detect,
            ransac: RansacSettings::default(),
            table_margin_m: 0.006,
            support_height_m: 0.015,
            support_radius_m: 0.005,
            table_region_margin_m: Some(0.02),
            max_edge_m: 0.01,
            min_object_points: 40,
            stacked_overlap_fraction: 0.5,
            crease_angle_rad: 45f64.to_radians(),
            crease_depth_m: 0.003,
            up_hint: None,
            table_max_tilt_rad: 25f64.to_radians(),
            table_min_fraction: 0.15,
            table_min_extent_m: 0.15,
            table_side_margin_m: 0.015,
            table_below_fraction: 0.25,
            table_attempts: 4,
            table_cell_m: 0.02,
            neighbourhood_crop_fraction: 0.25,
            neighbourhood_margin_m: 0.3,
        }
    }
}

/// Why [`segment`] could not run.
///
/// [`segment`]: crate::segment::segment
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SegmentError {
    /// A setting is out of range.
    #[error("segment settings: field `{field}`: {expected}")]
    InvalidSettings {
        /// The field.
        field: &'static str,
        /// What was expected, and what was found.
        expected: String,
    },
}

pub(super) fn invalid(field: &'static str, expected: String) -> SegmentError {
    SegmentError::InvalidSettings { field, expected }
}

/// The settings' up hint as a unit vector, when it is finite and not zero.
pub(super) fn unit_up_hint(settings: &SegmentSettings) -> Option<Vector3> {
    settings
        .up_hint
        .and_then(|u| u.try_normalize(1e-12))
        .filter(|u| u.iter().all(|x| x.is_finite()))
}

pub(super) fn validate(settings: &SegmentSettings) -> Result<(), SegmentError> {
    if !(settings.max_edge_m.is_finite() && settings.max_edge_m > 0.0) {
        return Err(invalid(
            "max_edge_m",
            format!("a positive length in metres, found {}", settings.max_edge_m),
        ));
    }
    if settings.crease_angle_rad.is_nan() {
        return Err(invalid(
            "crease_angle_rad",
            "an angle in radians (outside (0, π) turns the rule off), found NaN".to_string(),
        ));
    }
    let lengths = [
        ("table_margin_m", settings.table_margin_m),
        ("support_height_m", settings.support_height_m),
        ("support_radius_m", settings.support_radius_m),
        (
            "table_region_margin_m",
            settings.table_region_margin_m.unwrap_or(0.0),
        ),
        ("neighbourhood_margin_m", settings.neighbourhood_margin_m),
        ("crease_depth_m", settings.crease_depth_m),
    ];
    for (field, v) in lengths {
        if !(v.is_finite() && v >= 0.0) {
            return Err(invalid(field, format!("a length >= 0 m, found {v}")));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_load_partially_from_toml() {
        let s: SegmentSettings = toml::from_str("max_edge_m = 0.012\n[ransac]\nseed = 7\n").unwrap();
        assert_eq!(s.max_edge_m, 0.012);
        assert_eq!(s.ransac.seed, 7);
        assert_eq!(
            s.ransac.distance_threshold_m,
            RansacSettings::default().distance_threshold_m
        );
        assert_eq!(s.table, TableModel::Detect);
        let k: SegmentSettings =
            toml::from_str("table = { known = { normal = [0.0, 0.0, 1.0], offset = 0.02 } }").unwrap();
        assert_eq!(
            k.table,
            TableModel::Known(Plane {
                normal: Vector3::z(),
                offset: 0.02
            })
        );
        let n: SegmentSettings = toml::from_str("table = \"none\"").unwrap();
        assert_eq!(n.table, TableModel::None);
    }
}
