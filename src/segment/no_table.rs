//! Clouds with no table in them, or whose table was removed before planning.
//!
//! The paper's mesh separates objects at its long edges: triangulated in the sensor's view, a
//! triangle whose 3D edge is long spans a depth jump between objects. That needs a view in which
//! the triangulation follows the seen surface: the sensor's (a known viewpoint) or, on a table,
//! the table's top view (the paper's laser looked down on its table). A cloud with neither — an
//! object cut out of a scan with its table removed, or an object held up with no table — is
//! triangulated along a guessed up direction (+z, or from the points' centroid), in which the side
//! faces collapse: their triangles are long in 3D although their points are dense, and one object
//! falls apart into several components.
//!
//! Rule a: **without a table and without a viewpoint, the mesh's cuts are not evidence of a
//! depth jump, and components that come within `max_edge_m` of each other in 3D are one
//! object** (every component, not only the small ones that [`segment`](super::segment) joins
//! always, and every point in no short triangle as a component of its own, [`with_loose_points`]). `max_edge_m` is the same length that separates objects in the mesh: it exceeds the
//! sample spacing on an object (4 mm voxels: 4–7 mm between neighbours) and stays below the gaps
//! between objects, so two objects a gap apart stay two and a single object stays one. A
//! residual fringe of the removed table touches its object and joins it; a fringe left alone
//! beyond the gap is its own component, kept or dropped by the size rule as any other.
//!
//! Rule c, the base: **without a table, where the up direction is a vertical (given as
//! `up_hint`, or the cloud frame's +z assumed when there is no viewpoint either), the cloud's
//! lowest point along up stands for the table it stood on** ([`base_plane`]): whatever stood on a
//! table lies above it, and a table removed by the user was cut at or below the lowest point
//! left. The two table rules that need only a top view and heights then hold as on a found table
//! (module docs of [`crate::segment`]), with their own values and arguments: the support rule
//! (`support_height_m`, `support_radius_m`: a point less than 15 mm above the base is kept only
//! where the object rises above it, so the removed table's fringe, patches of its noise left above
//! the cut, goes, and the foot of an object's side stays) and the stacked merge
//! (`stacked_overlap_fraction`: parts one above the other in the top view are one object whose
//! middle the sensor missed, as on a table; gaps of missing returns wider than the mesh's edge
//! then no longer split an object, whatever their width). Nothing else of a table is assumed:
//! no points are removed as the table's own (its level is not known, only bounded), and there is
//! no footprint. A stray point below the rest lowers the base, and the support rule then keeps
//! more points, never fewer. With a viewpoint and no hint the fallback up is the direction to the viewpoint,
//! along which "below" means "behind", so the base is not used: the mesh in the sensor's view
//! separates the objects.
//!
//! The planner says what it assumed in PLAN.json `warnings` ([`no_table_warning`]).

use crate::math::{Point3, Vector3};
use crate::segment::Plane;

/// True when the up direction of a cloud without a table is a vertical: given (`has_up_hint`),
/// or the cloud frame's +z, assumed when there is no viewpoint (`has_viewpoint` false). With a
/// viewpoint and no hint it is the direction from the points to the sensor, not a vertical.
pub(crate) fn up_is_vertical(has_up_hint: bool, has_viewpoint: bool) -> bool {
    has_up_hint || !has_viewpoint
}

/// The base of a cloud without a table: the plane with unit normal `up` through the lowest of the
/// points `indices` of `points` along it (heights above it are `>= 0`); `None` for no points or a
/// non-finite `up`. Rule c of the module docs.
pub(crate) fn base_plane(points: &[Point3], indices: &[usize], up: Vector3) -> Option<Plane> {
    let lowest = indices
        .iter()
        .map(|&i| up.dot(&points[i].coords))
        .min_by(f64::total_cmp)?;
    Plane::new(up, lowest)
}

/// The size below which [`segment`](super::segment) joins a component to any other that comes
/// within `max_edge_m` of it in 3D: `small_limit` (its usual rule for the fragments of grazing
/// faces) when the mesh was triangulated in a view that follows the surface (a table was found
/// or the sensor's viewpoint is known), else every component (`usize::MAX`).
pub(crate) fn close_merge_limit(has_table: bool, has_viewpoint: bool, small_limit: usize) -> usize {
    if has_table || has_viewpoint {
        small_limit
    } else {
        usize::MAX
    }
}

/// `components` (each ascending, ordered by smallest index) with every point of `0..n` that is in
/// none of them added as a component of its own, in the same order. Without a view that follows
/// the surface, a point in no short triangle (a side face collapsed in the guessed top view) is
/// not thereby apart from its neighbours: it joins whatever lies within `max_edge_m` of it in
/// 3D, as the components do.
pub(crate) fn with_loose_points(n: usize, components: Vec<Vec<usize>>) -> Vec<Vec<usize>> {
    let mut listed = vec![false; n];
    for &i in components.iter().flatten() {
        listed[i] = true;
    }
    let mut all: Vec<Vec<usize>> = components;
    all.extend((0..n).filter(|&i| !listed[i]).map(|i| vec![i]));
    all.sort_unstable_by_key(|c| c[0]);
    all
}

/// The `no_support_plane` warning: what was searched for, and what the planner then assumed
/// (`has_viewpoint`: whether the mesh was triangulated in the sensor's view).
///
/// `base_support_m`: with rule c (the base, [`base_plane`]), the support height; `None` without it.
pub(crate) fn no_table_warning(
    min_fraction: f64,
    min_extent_m: f64,
    candidates: usize,
    has_viewpoint: bool,
    base_support_m: Option<f64>,
) -> String {
    let how = if has_viewpoint {
        "objects were separated by the mesh in the sensor's view"
    } else {
        "with no viewpoint either, parts closer than the mesh's edge length in 3D were taken as one object"
    };
    let base = match base_support_m {
        Some(h) => format!(
            "; the lowest point along up was taken as the level of the removed table: points less \
             than {:.0} mm above it were kept only below higher points, and parts one above the \
             other were taken as one object",
            1e3 * h
        ),
        None => String::new(),
    };
    format!(
        "no_support_plane: no plane holding {:.0} % of the points, {min_extent_m:.2} m across in every \
         direction and with (almost) nothing below it inside its footprint was found ({candidates} \
         candidate planes); assumed a cloud with no table or with its table removed: every point was \
         taken as a candidate object point, and {how}{base}",
        100.0 * min_fraction
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::PointCloud;
    use crate::math::{Point3, Vector3};
    use crate::segment::{SegmentSettings, TableModel, segment};

    /// The top (z = h) and the four sides of a box of half sides `hx`, `hy` centred at (cx, cy),
    /// from z = 0 to h, sampled every `step` metres: a box cut out of a scan with its table removed.
    fn box_shell(cx: f64, cy: f64, hx: f64, hy: f64, h: f64, step: f64) -> Vec<Point3> {
        let n = |len: f64| (len / step).round() as usize;
        let (nx, ny, nz) = (n(2.0 * hx), n(2.0 * hy), n(h));
        let mut p = Vec::new();
        for i in 0..=nx {
            let x = cx - hx + i as f64 * step;
            for j in 0..=ny {
                p.push(Point3::new(x, cy - hy + j as f64 * step, h));
            }
            for k in 0..nz {
                p.push(Point3::new(x, cy - hy, k as f64 * step));
                p.push(Point3::new(x, cy + hy, k as f64 * step));
            }
        }
        for j in 1..ny {
            let y = cy - hy + j as f64 * step;
            for k in 0..nz {
                p.push(Point3::new(cx - hx, y, k as f64 * step));
                p.push(Point3::new(cx + hx, y, k as f64 * step));
            }
        }
        p
    }

    fn objects(points: Vec<Point3>) -> (usize, Vec<String>) {
        // No viewpoint, no table: the mesh is made in the guessed top view (+z).
        let cloud = PointCloud::from_points(points);
        assert_eq!(cloud.viewpoint, None);
        let seg = segment(&cloud, &SegmentSettings::default()).unwrap();
        assert!(seg.table.is_none());
        (seg.objects.len(), seg.warnings)
    }

    #[test]
    fn a_lone_box_is_one_object_and_two_boxes_a_gap_apart_are_two() {
        // A 6 x 4 x 10 cm box at 4 mm, no table, no viewpoint (the real clouds of
        // tests/real_single_objects.rs are where the top-view mesh alone splits an object).
        let one = box_shell(0.0, 0.0, 0.03, 0.02, 0.1, 0.004);
        let (n, warnings) = objects(one.clone());
        assert_eq!(n, 1);
        assert!(
            warnings
                .iter()
                .any(|w| w.starts_with("no_support_plane:") && w.contains("table removed")),
            "{warnings:?}"
        );
        // A second box 3 cm beside it (a gap three times the edge length): two objects.
        let mut two = one;
        two.extend(box_shell(0.09, 0.0, 0.03, 0.02, 0.1, 0.004));
        assert_eq!(objects(two).0, 2);
    }

    #[test]
    fn with_a_viewpoint_or_without_a_table_model_the_rule_is_the_same_cloud_rule() {
        // TableModel::None asks for no table: the same assumption, the same rule.
        let cloud = PointCloud::from_points(box_shell(0.0, 0.0, 0.03, 0.02, 0.1, 0.004));
        let settings = SegmentSettings {
            table: TableModel::None,
            ..Default::default()
        };
        assert_eq!(segment(&cloud, &settings).unwrap().objects.len(), 1);
    }

    #[test]
    fn on_the_base_parts_one_above_the_other_are_one_object_and_the_fringe_goes() {
        // A 6 x 4 x 20 cm box whose sides have no returns from 8 to 10 cm (a band of missing
        // returns twice the mesh's edge wide), and a 4 x 4 cm patch of a removed table's fringe
        // 5 mm above the box's foot, 4 cm beside it: no table, no viewpoint.
        let banded: Vec<Point3> = box_shell(0.0, 0.0, 0.03, 0.02, 0.2, 0.004)
            .into_iter()
            .filter(|p| !(0.078..0.1).contains(&p.z))
            .collect();
        let n_box = banded.len();
        let mut pts = banded;
        for i in 0..10 {
            for j in 0..10 {
                pts.push(Point3::new(
                    0.07 + i as f64 * 0.004,
                    -0.02 + j as f64 * 0.004,
                    0.005,
                ));
            }
        }
        let cloud = PointCloud::from_points(pts.clone());
        let seg = segment(&cloud, &SegmentSettings::default()).unwrap();
        assert_eq!(seg.objects.len(), 1);
        assert_eq!(seg.objects[0], (0..n_box).collect::<Vec<_>>());
        assert_eq!(seg.removed.unsupported, 100);
        assert!(
            seg.warnings.iter().any(|w| w.contains("lowest point along up")),
            "{:?}",
            seg.warnings
        );
        // The base is the up hint's too (the cloud turned upside down, the hint pointing down).
        let flipped = PointCloud::from_points(pts.iter().map(|p| Point3::new(p.x, p.y, -p.z)).collect());
        let hinted = SegmentSettings {
            up_hint: Some(-Vector3::z()),
            ..Default::default()
        };
        let seg = segment(&flipped, &hinted).unwrap();
        assert_eq!(seg.objects, vec![(0..n_box).collect::<Vec<_>>()]);
        // Without the base (the support rule and the stacked merge off), rule a alone: the two
        // parts of the box and the fringe.
        let off = SegmentSettings {
            support_height_m: 0.0,
            stacked_overlap_fraction: 0.0,
            ..Default::default()
        };
        assert_eq!(segment(&cloud, &off).unwrap().objects.len(), 3);
    }

    #[test]
    fn the_base_is_the_lowest_point_along_up_and_only_a_vertical_up_has_one() {
        let pts = [
            Point3::new(0.0, 0.0, 0.3),
            Point3::new(1.0, 0.0, 0.1),
            Point3::new(0.0, 5.0, 0.2),
        ];
        let b = base_plane(&pts, &[0, 1, 2], Vector3::z()).unwrap();
        assert_eq!((b.normal, b.offset), (Vector3::z(), 0.1));
        assert_eq!(b.signed_distance(&pts[0]), 0.3 - 0.1);
        let b = base_plane(&pts, &[0, 2], -Vector3::z()).unwrap();
        assert_eq!(b.offset, -0.3);
        assert!(base_plane(&pts, &[], Vector3::z()).is_none());
        assert!(up_is_vertical(true, true) && up_is_vertical(true, false) && up_is_vertical(false, false));
        assert!(!up_is_vertical(false, true));
    }

    #[test]
    fn loose_points_become_components_in_order() {
        let c = with_loose_points(6, vec![vec![1, 2], vec![4]]);
        assert_eq!(c, vec![vec![0], vec![1, 2], vec![3], vec![4], vec![5]]);
        assert!(with_loose_points(0, Vec::new()).is_empty());
    }

    #[test]
    fn every_component_merges_only_without_a_view() {
        assert_eq!(close_merge_limit(true, false, 400), 400);
        assert_eq!(close_merge_limit(false, true, 400), 400);
        assert_eq!(close_merge_limit(true, true, 400), 400);
        assert_eq!(close_merge_limit(false, false, 400), usize::MAX);
    }

    #[test]
    fn the_warning_keeps_its_code_and_says_the_assumption() {
        let w = no_table_warning(0.15, 0.15, 0, false, Some(0.015));
        assert!(w.starts_with("no_support_plane: "), "{w}");
        assert!(w.contains("no table or with its table removed"), "{w}");
        assert!(w.contains("one object"), "{w}");
        assert!(w.contains("15 mm above it"), "{w}");
        let w = no_table_warning(0.15, 0.15, 2, true, None);
        assert!(w.contains("sensor's view") && !w.contains("lowest point"), "{w}");
    }
}
