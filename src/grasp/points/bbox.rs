//! Step 1 of stage 3: the table-aligned bounding box of an object's points (the minimum-area
//! rectangle of the top view's convex hull, stray extreme points trimmed) and its centre c.

use crate::geometry::hull::{convex_hull_2d, min_area_rectangle};
use crate::grasp::plan::BoundingBox;
use crate::grasp::points::PointsSettings;
use crate::math::{Matrix3, Point2, Point3, UnitQuat, Vector3, any_orthogonal};
use crate::segment::plane::Plane;

/// An orthonormal basis (e1, e2) of the plane perpendicular to unit `n`, with e1 × e2 = n.
pub(super) fn plane_basis(n: &Vector3) -> (Vector3, Vector3) {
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
