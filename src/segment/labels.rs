//! Per-point labels of a segmentation, one `u32` per point of the cloud the user gave (PCL's label
//! convention, as `graspsim plan --labels` writes them): `LABEL_NONE` (0) for a point removed
//! or invalid (non-finite, filtered out, below the table, beyond the objects), `LABEL_TABLE` (1)
//! for the supporting table, and `LABEL_FIRST_OBJECT` + k (2, 3, …) for the k-th object.
//!
//! Segmenters work on a pre-processed cloud (filtered, voxelised, smoothed), so the labels of its
//! points are carried back to the input (`transfer_labels`):
//! - an input point within the table margin of the table plane (either side), whose top view lies
//!   inside the table's region, is table: that is the band the planner removes as table;
//! - any other finite input point takes the object label of its nearest processed point when that
//!   lies within a radius, else 0. The radius is the caller's: for a voxel filter of edge `v` whose
//!   survivors are original points (graspsim's, see [`crate::cloud::filter`]), `√3·v` (the voxel's
//!   diagonal) reaches every input point from its own voxel's survivor.
//!
//! The table's region is the top-view convex hull of the processed points in the table band
//! (within `TableLabelling::margin_m` of the plane): coplanar points beyond what was seen of the
//! table are not table.

use crate::cloud::normals::PointIndex;
use crate::math::Point3;
use crate::segment::footprint::{TopView, convex_hull, in_convex};
use crate::segment::plane::Plane;
use rayon::prelude::*;

/// The label of a point removed by the segmentation, invalid, or (in a simulated scan's ground
/// truth) on no object or table (PCL's convention: 0 = unlabelled).
pub(crate) const LABEL_NONE: u32 = 0;
/// The label of the supporting table.
pub(crate) const LABEL_TABLE: u32 = 1;
/// The label of the first object; object `k` (0-based, in the segmenter's output order) is
/// `LABEL_FIRST_OBJECT + k`.
pub(crate) const LABEL_FIRST_OBJECT: u32 = 2;

/// How the table is labelled in [`transfer_labels`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TableLabelling {
    /// The table plane, normal up (cloud frame).
    pub plane: Plane,
    /// Points within this distance of the plane (either side) are in the table band, metres: the
    /// segmenter's own table margin.
    pub margin_m: f64,
}

/// The object label of every reference point: `LABEL_FIRST_OBJECT + k` for the points listed in
/// `objects[k]` (indices into a cloud of `n` points; out-of-range indices are ignored),
/// [`LABEL_NONE`] for the others. A point listed in two objects keeps the first.
pub(crate) fn object_labels(n: usize, objects: &[Vec<usize>]) -> Vec<u32> {
    let mut labels = vec![LABEL_NONE; n];
    for (k, members) in objects.iter().enumerate().rev() {
        let label = LABEL_FIRST_OBJECT.saturating_add(u32::try_from(k).unwrap_or(u32::MAX));
        for &i in members {
            if let Some(l) = labels.get_mut(i) {
                *l = label;
            }
        }
    }
    labels
}

/// Labels of the `input` points from the labels of the `reference` points (see the module docs):
/// the table band inside the table's region is [`LABEL_TABLE`] (when `table` is given); other
/// finite points take `reference_labels` of their nearest reference point within `radius_m`
/// (metres, inclusive) when that label is an object's, else [`LABEL_NONE`]; non-finite points
/// are [`LABEL_NONE`]. `reference_labels` has one entry per reference point (missing entries
/// count as removed). Parallel over the input on rayon's current pool; the result does not depend
/// on the thread count.
pub(crate) fn transfer_labels(
    input: &[Point3],
    reference: &[Point3],
    reference_labels: &[u32],
    table: Option<&TableLabelling>,
    radius_m: f64,
) -> Vec<u32> {
    let finite = |p: &Point3| p.coords.iter().all(|v| v.is_finite());
    let band = table.map(|t| {
        let view = TopView::new(t.plane);
        let margin = if t.margin_m.is_finite() {
            t.margin_m.max(0.0)
        } else {
            0.0
        };
        let xy: Vec<[f64; 2]> = reference
            .iter()
            .filter(|p| finite(p) && view.height(p).abs() <= margin)
            .map(|p| view.xy(p))
            .collect();
        (view, margin, convex_hull(&xy))
    });
    // The objects' points only: a point near the table next to an object takes the object's label
    // only when it is above the band.
    let members: Vec<usize> = (0..reference.len())
        .filter(|&i| reference_labels.get(i).is_some_and(|&l| l >= LABEL_FIRST_OBJECT))
        .collect();
    let member_points: Vec<Point3> = members.iter().map(|&i| reference[i]).collect();
    let index = PointIndex::new(&member_points).ok();
    input
        .par_iter()
        .with_min_len(4096)
        .map(|p| {
            if !finite(p) {
                return LABEL_NONE;
            }
            if let Some((view, margin, hull)) = &band
                && view.height(p).abs() <= *margin
            {
                return if in_convex(hull, view.xy(p), 0.0) {
                    LABEL_TABLE
                } else {
                    LABEL_NONE
                };
            }
            index
                .as_ref()
                .and_then(|ix| ix.nearest_within_radius(p, radius_m))
                .map_or(LABEL_NONE, |(j, _)| reference_labels[members[j]])
        })
        .collect()
}

/// Labels of a cloud's finite points (in order, as a segmenter given the cloud without its
/// non-finite points labelled them) spread back over all of `stored`'s points: each finite point
/// takes the next label, each non-finite point `LABEL_NONE`. Missing labels count as removed.
///
/// # Examples
///
/// The labels of a file's points, for a cloud read with its non-finite points in place
/// ([`crate::io::read_cloud_as_stored`]) and planned on without them:
///
/// ```
/// use graspsim::cloud::PointCloud;
/// use graspsim::math::Point3;
/// use graspsim::segment::labels::expand_to_stored;
///
/// let nan = Point3::new(f64::NAN, f64::NAN, f64::NAN);
/// // An organised 2 x 2 range image (metres) with one pixel without depth.
/// let stored = vec![
///     Point3::new(0.0, 0.0, 0.8),
///     nan,
///     Point3::new(0.01, 0.0, 0.8),
///     Point3::new(0.0, 0.01, 0.75),
/// ];
/// let mut finite = PointCloud::from_points(stored.clone());
/// finite.drop_non_finite();
/// let finite_labels = [1, 1, 2]; // what a segmenter said of the 3 finite points
/// assert_eq!(finite.len(), finite_labels.len());
/// assert_eq!(expand_to_stored(&stored, &finite_labels), [1, 0, 1, 2]);
/// ```
pub fn expand_to_stored(stored: &[Point3], finite_labels: &[u32]) -> Vec<u32> {
    let mut next = finite_labels.iter();
    stored
        .iter()
        .map(|p| {
            if p.coords.iter().all(|v| v.is_finite()) {
                next.next().copied().unwrap_or(LABEL_NONE)
            } else {
                LABEL_NONE
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vector3;

    #[test]
    fn expanded_labels_skip_non_finite_points() {
        let nan = Point3::new(f64::NAN, 0.0, 0.0);
        let stored = [Point3::origin(), nan, Point3::origin(), nan];
        assert_eq!(expand_to_stored(&stored, &[5, 6]), [5, 0, 6, 0]);
    }

    #[test]
    fn object_labels_number_objects_from_two() {
        let l = object_labels(6, &[vec![1, 2], vec![4, 9]]);
        assert_eq!(l, [0, 2, 2, 0, 3, 0]);
    }

    #[test]
    fn transfer_takes_nearest_object_within_radius_and_the_table_band() {
        let table = TableLabelling {
            plane: Plane::new(Vector3::z(), 0.0).unwrap(),
            margin_m: 0.005,
        };
        // Reference: a table patch over [0, 1]² and one object point at (0.5, 0.5, 0.05).
        let mut reference: Vec<Point3> = (0..11)
            .flat_map(|i| (0..11).map(move |j| Point3::new(i as f64 * 0.1, j as f64 * 0.1, 0.0)))
            .collect();
        reference.push(Point3::new(0.5, 0.5, 0.05));
        let mut labels = vec![LABEL_NONE; reference.len()];
        *labels.last_mut().unwrap() = LABEL_FIRST_OBJECT;
        let input = [
            Point3::new(0.5, 0.5, 0.052),    // next to the object point: object
            Point3::new(0.5, 0.5, 0.07),     // 2 cm away: beyond the 1 cm radius
            Point3::new(0.3, 0.3, 0.004),    // in the band, inside the hull: table
            Point3::new(0.3, 0.3, -0.004),   // below, within the band: table
            Point3::new(1.5, 0.3, 0.0),      // coplanar beyond the table: removed
            Point3::new(0.3, 0.3, -0.2),     // far below: removed
            Point3::new(f64::NAN, 0.0, 0.0), // invalid
        ];
        let l = transfer_labels(&input, &reference, &labels, Some(&table), 0.01);
        assert_eq!(l, [2, 0, 1, 1, 0, 0, 0]);
        // Without a table the band is not special.
        let l = transfer_labels(&input, &reference, &labels, None, 0.01);
        assert_eq!(l, [2, 0, 0, 0, 0, 0, 0]);
    }
}
