//! Table-plane geometry of the segmentation: the top view of points on a table (coordinates in the
//! table plane and heights above it), convex hulls in that view, the support rule for points near
//! the table and the merging of components that lie one above the other.
//!
//! Objects stand on the table, and a single view sees their sides from above at an angle, so in
//! the top view an object covers its footprint and nothing else does: a point just above the table
//! belongs to an object only when the object rises above it ([`supported_by_higher`]), and two
//! components of which one lies above the other in the top view are parts of one object split by
//! missing data ([`merge_stacked`]).

use crate::cloud::grid::PointGrid;
use crate::geometry::hull::convex_hull_2d;
use crate::math::{Point2, Point3, Vector3, any_orthogonal};
use crate::segment::plane::Plane;
use rayon::prelude::*;

/// Top-view coordinates: `xy` in the table plane (metres, along two orthonormal axes of the plane)
/// and `height` above it (signed distance, metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TopView {
    /// The table plane (unit normal pointing up).
    pub plane: Plane,
    /// First in-plane axis (unit).
    pub e1: Vector3,
    /// Second in-plane axis (unit, `e1 × e2 = normal`).
    pub e2: Vector3,
}

impl TopView {
    /// The top view of `plane` (its normal taken as up).
    pub(crate) fn new(plane: Plane) -> TopView {
        let e1 = any_orthogonal(&plane.normal);
        let e2 = plane.normal.cross(&e1);
        TopView { plane, e1, e2 }
    }

    /// In-plane coordinates of `p`, metres.
    #[inline]
    pub(crate) fn xy(&self, p: &Point3) -> [f64; 2] {
        [self.e1.dot(&p.coords), self.e2.dot(&p.coords)]
    }

    /// Height of `p` above the plane, metres (negative below).
    #[inline]
    pub(crate) fn height(&self, p: &Point3) -> f64 {
        self.plane.signed_distance(p)
    }
}

/// Twice the signed area of the triangle (o, a, b): positive when counter-clockwise.
#[inline]
fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// The convex hull of the finite points, counter-clockwise from the vertex with the smallest x
/// (then y), without collinear vertices: [`crate::geometry::hull::convex_hull_2d`]'s vertices (Andrew's
/// monotone chain after dropping the points clearly inside the extreme octagon, O(n log n)).
/// Fewer than three distinct points give the distinct points (0–2); collinear input gives its two
/// end points.
pub(crate) fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let pts: Vec<Point2> = points.iter().map(|p| Point2::new(p[0], p[1])).collect();
    convex_hull_2d(&pts).into_iter().map(|i| points[i]).collect()
}

/// An approximate [`convex_hull`] for large point sets, in linear time: the points are binned into
/// rows of height `row_m` along the second coordinate, and the hull is taken of each row's
/// leftmost and rightmost point. Every input point lies within `row_m` of the result (a point that
/// is not extreme in its row lies between two that are, at most one row height away from the
/// segment joining them). A non-positive or non-finite `row_m` gives the exact hull.
pub(crate) fn convex_hull_of_rows(points: &[[f64; 2]], row_m: f64) -> Vec<[f64; 2]> {
    let finite = |p: &&[f64; 2]| p[0].is_finite() && p[1].is_finite();
    let Some(y0) = points.iter().filter(finite).map(|p| p[1]).min_by(f64::total_cmp) else {
        return Vec::new();
    };
    let y1 = points.iter().filter(finite).map(|p| p[1]).fold(y0, f64::max);
    let rows = ((y1 - y0) / row_m).floor();
    if !(row_m > 0.0 && rows.is_finite()) || rows > points.len() as f64 {
        return convex_hull(points);
    }
    let mut ends: Vec<Option<([f64; 2], [f64; 2])>> = vec![None; rows as usize + 1];
    for p in points.iter().filter(finite) {
        let r = (((p[1] - y0) / row_m) as usize).min(ends.len() - 1);
        let e = ends[r].get_or_insert((*p, *p));
        if p[0] < e.0[0] {
            e.0 = *p;
        }
        if p[0] > e.1[0] {
            e.1 = *p;
        }
    }
    let extremes: Vec<[f64; 2]> = ends.into_iter().flatten().flat_map(|(a, b)| [a, b]).collect();
    convex_hull(&extremes)
}

/// True when `p` lies inside the convex polygon `hull` (counter-clockwise, as from
/// [`convex_hull`]) or within `margin_m` outside of each of its edge lines. Hulls of one or two
/// points are treated as a point or a segment with the margin as radius; an empty hull contains
/// nothing.
pub(crate) fn in_convex(hull: &[[f64; 2]], p: [f64; 2], margin_m: f64) -> bool {
    match hull.len() {
        0 => false,
        1 => (p[0] - hull[0][0]).hypot(p[1] - hull[0][1]) <= margin_m,
        2 => segment_distance(p, hull[0], hull[1]) <= margin_m,
        n => (0..n).all(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % n]);
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            len == 0.0 || cross(a, b, p) >= -margin_m * len
        }),
    }
}

/// A convex polygon (counter-clockwise, as from [`convex_hull`]) with its edge lengths computed
/// once, for testing many points against it: [`Self::contains`] gives exactly what
/// [`in_convex`] gives (the same arithmetic), without a square root per edge and point.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ConvexRegion {
    hull: Vec<[f64; 2]>,
    /// `|hull[i + 1] - hull[i]|` (cyclic), metres.
    edge_len: Vec<f64>,
}

impl ConvexRegion {
    /// The region of `hull` (counter-clockwise, as from [`convex_hull`]).
    pub(crate) fn new(hull: Vec<[f64; 2]>) -> ConvexRegion {
        let n = hull.len();
        let edge_len = (0..n)
            .map(|i| {
                let (a, b) = (hull[i], hull[(i + 1) % n]);
                (b[0] - a[0]).hypot(b[1] - a[1])
            })
            .collect();
        ConvexRegion { hull, edge_len }
    }

    /// The polygon's vertices.
    pub(crate) fn hull(&self) -> &[[f64; 2]] {
        &self.hull
    }

    /// The polygon's vertices, taken out.
    pub(crate) fn into_hull(self) -> Vec<[f64; 2]> {
        self.hull
    }

    /// [`in_convex`]`(hull, p, margin_m)`.
    #[inline]
    pub(crate) fn contains(&self, p: [f64; 2], margin_m: f64) -> bool {
        let hull = &self.hull;
        match hull.len() {
            0..=2 => in_convex(hull, p, margin_m),
            n => (0..n).all(|i| {
                let (a, b) = (hull[i], hull[(i + 1) % n]);
                let len = self.edge_len[i];
                len == 0.0 || cross(a, b, p) >= -margin_m * len
            }),
        }
    }
}

fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let len2 = d[0] * d[0] + d[1] * d[1];
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * d[0]).hypot(p[1] - a[1] - t * d[1])
}

/// For each point (top-view `xy` and `height`, equal lengths): true when it is at least
/// `support_height_m` high, or when some point at least that high lies within `radius_m` of it in
/// the top view. Non-finite entries are false. A non-positive `support_height_m` keeps every finite
/// point; a non-positive `radius_m` keeps only the high points.
///
/// This is the support rule of [`crate::segment::segment`]: noise and mismatches of a sensor that
/// sees the table leave patches a centimetre or two above it, and smoothing and matching smear
/// table points up an object's base; neither has an object rising above it.
pub(crate) fn supported_by_higher(
    xy: &[[f64; 2]],
    height: &[f64],
    support_height_m: f64,
    radius_m: f64,
) -> Vec<bool> {
    let n = xy.len().min(height.len());
    let finite = |i: usize| xy[i][0].is_finite() && xy[i][1].is_finite() && height[i].is_finite();
    if support_height_m.is_nan() || support_height_m <= 0.0 {
        return (0..n).map(finite).collect();
    }
    let high: Vec<bool> = (0..n)
        .map(|i| finite(i) && height[i] >= support_height_m)
        .collect();
    if !(radius_m > 0.0 && radius_m.is_finite() && high.iter().any(|&h| h)) {
        return high;
    }
    let high_pts: Vec<Point3> = (0..n)
        .filter(|&i| high[i])
        .map(|i| Point3::new(xy[i][0], xy[i][1], 0.0))
        .collect();
    let Some(grid) = PointGrid::new(&high_pts, radius_m) else {
        return high;
    };
    // The low points' queries in parallel (rayon keeps the order).
    (0..n)
        .into_par_iter()
        .with_min_len(1024)
        .map_init(Vec::new, |ranges, i| {
            high[i] || (finite(i) && grid.any_within(&Point3::new(xy[i][0], xy[i][1], 0.0), radius_m, ranges))
        })
        .collect()
}

/// Merges components that lie one above the other in the top view: when at least
/// `overlap_fraction` of the points of the smaller of two components fall inside the convex hull of
/// the larger one's top view (within `margin_m`), or the other way round, they become one
/// (transitively). `xy[i]` is the top view of point `i`; components list point indices. Components
/// stay sorted by their smallest index, each ascending. A non-positive or NaN `overlap_fraction`
/// or one above 1 leaves the components as they are.
///
/// Objects on a table do not stand on one another in the scenes this planner is for, so two such
/// components are one object whose middle the sensor missed (a glossy band of a bottle, a label
/// the laser does not return): together they give the object's true height and centre.
pub(crate) fn merge_stacked(
    xy: &[[f64; 2]],
    components: Vec<Vec<usize>>,
    overlap_fraction: f64,
    margin_m: f64,
) -> Vec<Vec<usize>> {
    let n_comp = components.len();
    if n_comp < 2 || !(overlap_fraction > 0.0 && overlap_fraction <= 1.0) {
        return components;
    }
    let hulls: Vec<Vec<[f64; 2]>> = components
        .par_iter()
        .map(|c| convex_hull(&c.iter().filter_map(|&i| xy.get(i).copied()).collect::<Vec<_>>()))
        .collect();
    let boxes: Vec<[f64; 4]> = hulls
        .iter()
        .map(|h| {
            h.iter().fold(
                [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY],
                |b, p| [b[0].min(p[0]), b[1].max(p[0]), b[2].min(p[1]), b[3].max(p[1])],
            )
        })
        .collect();
    let mut groups = super::components::UnionFind::new(n_comp);
    for a in 0..n_comp {
        for b in a + 1..n_comp {
            let (ba, bb) = (boxes[a], boxes[b]);
            if ba[0] > bb[1] + margin_m
                || bb[0] > ba[1] + margin_m
                || ba[2] > bb[3] + margin_m
                || bb[2] > ba[3] + margin_m
            {
                continue;
            }
            let inside = |pts: &[usize], hull: &[[f64; 2]]| {
                pts.iter()
                    .filter(|&&i| xy.get(i).is_some_and(|&p| in_convex(hull, p, margin_m)))
                    .count()
            };
            let (small, large) = if components[a].len() <= components[b].len() {
                (a, b)
            } else {
                (b, a)
            };
            let need = (overlap_fraction * components[small].len() as f64).ceil() as usize;
            if inside(&components[small], &hulls[large]) >= need.max(1) {
                groups.union(a as u32, b as u32);
            }
        }
    }
    groups.merge(components)
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        #[test]
        fn a_convex_region_contains_what_in_convex_contains(
            pts in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 1..40),
            queries in proptest::collection::vec((-1.5f64..1.5, -1.5f64..1.5), 1..40),
            margin in -0.2f64..0.2,
        ) {
            let xy: Vec<[f64; 2]> = pts.iter().map(|&(x, y)| [x, y]).collect();
            let hull = convex_hull(&xy);
            let region = ConvexRegion::new(hull.clone());
            for &(x, y) in queries.iter().chain(&pts) {
                proptest::prop_assert_eq!(region.contains([x, y], margin), in_convex(&hull, [x, y], margin));
            }
        }
    }
    use proptest::prelude::*;

    #[test]
    fn hull_of_a_square_with_interior_and_collinear_points() {
        let pts = [
            [0.0, 0.0],
            [1.0, 0.0],
            [0.5, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
            [0.5, 0.5],
            [0.2, 0.7],
            [f64::NAN, 3.0],
        ];
        let h = convex_hull(&pts);
        assert_eq!(h, vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
        assert!(in_convex(&h, [0.5, 0.5], 0.0));
        assert!(in_convex(&h, [1.05, 0.5], 0.06));
        assert!(!in_convex(&h, [1.05, 0.5], 0.04));
        assert!(convex_hull(&[]).is_empty());
        assert_eq!(convex_hull(&[[1.0, 1.0], [1.0, 1.0]]), vec![[1.0, 1.0]]);
        let line = convex_hull(&[[0.0, 0.0], [2.0, 2.0], [1.0, 1.0]]);
        assert_eq!(line, vec![[0.0, 0.0], [2.0, 2.0]]);
        assert!(in_convex(&line, [1.0, 1.1], 0.2) && !in_convex(&line, [3.0, 3.0], 0.2));
        assert!(!in_convex(&[], [0.0, 0.0], 1.0));
        assert_eq!(convex_hull_of_rows(&pts, 0.1), h);
        assert_eq!(convex_hull_of_rows(&pts, 0.0), h);
        assert!(convex_hull_of_rows(&[[f64::NAN, 0.0]], 0.1).is_empty());
    }

    #[test]
    fn low_points_need_a_higher_point_above_them() {
        let xy = [
            [0.0, 0.0],
            [0.003, 0.0],
            [0.02, 0.0],
            [0.05, 0.0],
            [f64::NAN, 0.0],
        ];
        let height = [0.05, 0.005, 0.01, 0.03, 0.0];
        assert_eq!(
            supported_by_higher(&xy, &height, 0.02, 0.005),
            vec![true, true, false, true, false]
        );
        assert_eq!(
            supported_by_higher(&xy, &height, 0.0, 0.005),
            vec![true, true, true, true, false]
        );
        assert_eq!(
            supported_by_higher(&xy, &height, 0.02, 0.0),
            vec![true, false, false, true, false]
        );
        // No high point at all: only low points, none supported.
        assert_eq!(
            supported_by_higher(&xy[1..3], &height[1..3], 0.02, 0.1),
            vec![false, false]
        );
    }

    #[test]
    fn components_above_one_another_merge_and_side_by_side_do_not() {
        // 0: a 4 x 4 cm square patch (points 0..25); 1: a ring segment above it (25..35);
        // 2: a patch 2 cm beside it (35..60).
        let mut xy = Vec::new();
        for i in 0..5 {
            for j in 0..5 {
                xy.push([i as f64 * 0.01, j as f64 * 0.01]);
            }
        }
        for k in 0..10 {
            xy.push([0.005 + k as f64 * 0.003, 0.02]);
        }
        for i in 0..5 {
            for j in 0..5 {
                xy.push([0.06 + i as f64 * 0.01, j as f64 * 0.01]);
            }
        }
        let comps = vec![
            (0..25).collect(),
            (25..35).collect(),
            (35..60).collect::<Vec<usize>>(),
        ];
        let merged = merge_stacked(&xy, comps.clone(), 0.5, 0.003);
        assert_eq!(merged, vec![(0..35).collect::<Vec<_>>(), (35..60).collect()]);
        assert_eq!(merge_stacked(&xy, comps.clone(), 0.0, 0.003), comps);
        assert_eq!(merge_stacked(&xy, comps.clone(), 1.5, 0.003), comps);
    }

    proptest! {
        #[test]
        fn row_hull_is_within_a_row_of_every_point(
            pts in prop::collection::vec(prop::array::uniform2(-1.0f64..1.0), 1..200),
            row in 0.01f64..0.5,
        ) {
            let h = convex_hull_of_rows(&pts, row);
            let exact = convex_hull(&pts);
            for p in &pts {
                prop_assert!(in_convex(&h, *p, row + 1e-9));
            }
            // Its vertices are input points, so it lies inside the exact hull.
            for v in &h {
                prop_assert!(in_convex(&exact, *v, 1e-9));
            }
        }

        #[test]
        fn hull_contains_every_point(pts in prop::collection::vec(prop::array::uniform2(-1.0f64..1.0), 0..60)) {
            let h = convex_hull(&pts);
            for p in &pts {
                prop_assert!(in_convex(&h, *p, 1e-9));
            }
            // Counter-clockwise and strictly convex.
            if h.len() >= 3 {
                for i in 0..h.len() {
                    let (a, b, c) = (h[i], h[(i + 1) % h.len()], h[(i + 2) % h.len()]);
                    prop_assert!(cross(a, b, c) > 0.0);
                }
            }
        }
    }
}
