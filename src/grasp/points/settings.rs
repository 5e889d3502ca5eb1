//! The settings of stage 3 ([`PointsSettings`]) and their checks.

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
    /// A departure from the paper (off by default: the paper takes "the shortest normal distance
    /// d_min of the convex hull lines" over every hull line): only hull edges lying on seen surface
    /// count, the nearest of them first (see `edge_is_supported` and `pick_edge`).
    pub require_supported_edges: bool,
    /// A departure from the paper (off by default: the paper gives no order among the hull lines):
    /// edges with the centre on their inner side are taken before the others (see `pick_edge`).
    pub prefer_inner_edges: bool,
    /// A departure from the paper (off by default: Equ. 2 is the altitude of c over the hull
    /// *line*, and p1 the foot of that normal): the distance to the edge *segment* (the nearer end
    /// when the foot falls outside it), and p1 the segment's nearest point (see `pick_edge`).
    pub edge_distance_to_segment: bool,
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
            require_supported_edges: false,
            prefer_inner_edges: false,
            edge_distance_to_segment: false,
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
