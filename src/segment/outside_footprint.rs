//! The footprint rule's guard: what stands beyond a table's seen region is
//! dropped only while it is the lesser part of the scene.
//!
//! [`segment`](super::segment) drops components wholly beyond the detected table's footprint
//! (the convex hull of its largest occupied region): clutter beyond the table's edge, a wall, a
//! person. Objects standing on a table hide only part of it, but they stand on it: at least one
//! object touches its seen region. When no object does and something stands above the plane
//! beyond it, the region is not where the objects stand (the fringe of a table removed before
//! planning, a patch of a table seen in part), the footprint says nothing about what is clutter,
//! and the rule would drop every point above the plane: the components are then kept, and a
//! warning says so ([`footprint_warning`]). With an object on the seen table the rule applies as
//! before (a wall beyond the table goes, however large).
//!
//! An object here is a component of at least `min_object_points` (what [`segment`](super::segment)
//! keeps), so that a few noise points on the table do not count as one; no other length or count
//! enters the rule.

/// Whether the footprint rule may drop the components wholly beyond the footprint:
/// `objects_inside` components of at least `min_object_points` touch it, `outside` points lie in
/// the components beyond it. True when an object stands on the seen table or nothing lies beyond.
pub(crate) fn footprint_rule_holds(objects_inside: usize, outside: usize) -> bool {
    objects_inside > 0 || outside == 0
}

/// The `footprint_ignored` warning: the footprint rule was not applied.
pub(crate) fn footprint_warning(outside: usize, total: usize) -> String {
    format!(
        "footprint_ignored: no object stands on the table's seen region and {outside} of the {total} \
         points above the table lie beyond it: the region was taken as not the table's extent (its \
         table removed but for a fringe, seen in part) and those parts were kept as objects"
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::PointCloud;
    use crate::math::Point3;
    use crate::segment::{SegmentSettings, segment};

    #[test]
    fn an_object_beside_a_small_seen_table_patch_is_kept() {
        // A 24 x 24 cm patch of table (z = 0, x and y in 0..0.24 at 4 mm: what is left of a table
        // removed but for a fringe) and a 10 x 10 x 12 cm box standing on the same plane 6 cm
        // beyond its edge: everything above the plane lies beyond the footprint.
        let mut pts: Vec<Point3> = (0..60)
            .flat_map(|i| (0..60).map(move |j| Point3::new(i as f64 * 0.004, j as f64 * 0.004, 0.0)))
            .collect();
        let n_table = pts.len();
        let (x0, y0, s) = (0.30, 0.07, 0.004);
        for i in 0..=25 {
            for j in 0..=25 {
                pts.push(Point3::new(x0 + i as f64 * s, y0 + j as f64 * s, 0.12));
            }
            for k in 2..30 {
                // The side facing the viewpoint (x = x0) and the two sides along x.
                pts.push(Point3::new(x0, y0 + i as f64 * s, k as f64 * s));
                pts.push(Point3::new(x0 + i as f64 * s, y0, k as f64 * s));
                pts.push(Point3::new(x0 + i as f64 * s, y0 + 0.1, k as f64 * s));
            }
        }
        let cloud = PointCloud {
            viewpoint: Some(Point3::new(-0.3, 0.12, 0.6)),
            ..PointCloud::from_points(pts)
        };
        let seg = segment(&cloud, &SegmentSettings::default()).unwrap();
        assert!(seg.table.is_some_and(|t| t.normal.z > 0.99), "{:?}", seg.table);
        assert_eq!(seg.objects.len(), 1, "{:?}", seg.warnings);
        assert!(seg.objects[0].iter().all(|&i| i >= n_table));
        assert_eq!(seg.removed.outside_footprint, 0);
        assert!(
            seg.warnings.iter().any(|w| w.starts_with("footprint_ignored:")),
            "{:?}",
            seg.warnings
        );
    }

    #[test]
    fn the_rule_holds_while_an_object_stands_on_the_seen_table() {
        assert!(footprint_rule_holds(0, 0));
        assert!(footprint_rule_holds(1, 10_000));
        assert!(!footprint_rule_holds(0, 10));
        assert!(footprint_warning(6, 10).starts_with("footprint_ignored: no object"));
    }
}
