//! Step 4 of stage 3: the hull line nearest to the centre (Equ. 2), which gives p1; with the
//! departures of [`pick_edge`] switched on, the nearest edge segment, on seen surface, inner side
//! first.

use crate::geometry::hull::cross2;
use crate::grasp::points::PointsSettings;
use crate::math::{Point2, Vector2};

/// The hull edge chosen by [`pick_edge`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EdgePick {
    /// Index of the edge's first vertex in the hull (the edge runs to the next vertex).
    pub edge: usize,
    /// Distance of the centre from the edge's line (Equ. 2's altitude) or, with
    /// `edge_distance_to_segment`, from the segment; metres.
    pub d: f64,
    /// Foot of the perpendicular from the centre on the edge's line (on the segment: clamped to
    /// it, with `edge_distance_to_segment`).
    pub foot: Point2,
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

/// One hull edge as [`pick_edge`] measures it (2D coordinates of the cutting plane, centre at the
/// origin, metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EdgeMeasure {
    /// Index of the edge's first vertex in the hull (the edge runs to the next vertex).
    pub edge: usize,
    /// The edge's first vertex.
    pub a: Point2,
    /// The edge's second vertex.
    pub b: Point2,
    /// Equ. 2: the altitude d = |v × w| / |v| of the centre over the edge's line, metres.
    pub line_distance_m: f64,
    /// Foot of the perpendicular from the centre on the edge's line.
    pub line_foot: Point2,
    /// Distance of the centre from the edge segment (the altitude when the foot lies on the edge,
    /// else the distance to the nearer end), metres.
    pub segment_distance_m: f64,
    /// The nearest point of the segment to the centre (the line's foot clamped to the edge).
    pub segment_foot: Point2,
    /// Whether the centre lies on the edge's inner side (counter-clockwise hull: on its left).
    pub inner: bool,
}

impl EdgeMeasure {
    /// The distance and the foot of the rule `settings` chooses: to the segment with
    /// `edge_distance_to_segment`, else Equ. 2's altitude to the line.
    pub(crate) fn used(&self, settings: &PointsSettings) -> (f64, Point2) {
        if settings.edge_distance_to_segment {
            (self.segment_distance_m, self.segment_foot)
        } else {
            (self.line_distance_m, self.line_foot)
        }
    }
}

/// Every edge of `hull` (of non-zero length) measured from the centre (the 2D origin), in hull
/// order.
pub(crate) fn measure_edges(hull: &[Point2]) -> Vec<EdgeMeasure> {
    let c = Point2::origin();
    let mut edges = Vec::with_capacity(hull.len());
    if hull.len() < 2 {
        return edges;
    }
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
        let line_foot = a + v * t_raw;
        let segment_foot = a + v * t;
        let line_distance_m = cross.abs() / len; // Equ. 2
        let segment_distance_m = if t == t_raw {
            line_distance_m
        } else {
            (segment_foot - c).norm()
        };
        edges.push(EdgeMeasure {
            edge: i,
            a,
            b,
            line_distance_m,
            line_foot,
            segment_distance_m,
            segment_foot,
            inner: cross2(&a, &b, &c) >= 0.0,
        });
    }
    edges
}

/// Whether `e` lies on seen surface by the support points and tolerances of `settings`
/// ([`edge_is_supported`]).
pub(crate) fn is_supported(e: &EdgeMeasure, support: &[Point2], settings: &PointsSettings) -> bool {
    edge_is_supported(
        &e.a,
        &e.b,
        support,
        settings.edge_support_tol_m,
        settings.edge_support_gap_m,
        settings.edge_support_gap_fraction,
    )
}

/// Picks the hull edge nearest to the centre (the 2D origin). By default this is the paper's rule
/// (Sec. 4, Equ. 2): of every hull line, the one with the shortest normal distance d = |v × w| /
/// |v| (v the edge direction, w the vector from the edge's start to the centre) to c, and p1 is
/// the foot of that normal on the line. Three departures from that text, each off by default and
/// switched on by its own setting (docs/fidelity.md):
/// - `edge_distance_to_segment`: the distance to the edge *segment* (the altitude when the foot
///   lies on the edge, else the distance to the nearer end) and p1 the segment's nearest point;
///   with the centre inside the hull both give the same edge and foot, with the centre outside (a
///   hull of the seen side only) the line of a short edge far to the side can pass close to c;
/// - `require_supported_edges`: only edges lying on seen surface count, the nearest such edge
///   first (falling back to every edge when none is supported);
/// - `prefer_inner_edges`: edges with the centre on their inner side before the others (within
///   the supported edges when both are on).
///
/// With both of the last two on, the tiers are: supported inner edges; supported edges; inner
/// edges; all edges; the first non-empty tier's nearest edge wins. Ties go to the lower edge
/// index. `None` when the hull has fewer than two distinct vertices. `EdgePick::d` is the
/// distance used.
pub(crate) fn pick_edge(hull: &[Point2], support: &[Point2], settings: &PointsSettings) -> Option<EdgePick> {
    // Every edge's distance and side first; support (the costly test, a pass over the band's
    // points) is asked only of the candidates in order of distance, until a tier is decided.
    let mut edges: Vec<(EdgePick, EdgeMeasure)> = measure_edges(hull)
        .into_iter()
        .map(|m| {
            let (d, foot) = m.used(settings);
            (
                EdgePick {
                    edge: m.edge,
                    d,
                    foot,
                },
                m,
            )
        })
        .collect();
    // Nearest first, ties to the lower edge index (as a scan keeping the first minimum would).
    edges.sort_by(|x, y| x.0.d.total_cmp(&y.0.d).then(x.0.edge.cmp(&y.0.edge)));
    let inner_first = settings.prefer_inner_edges;
    if settings.require_supported_edges {
        // The nearest supported (inner, when preferred) edge; then the nearest supported edge (an
        // inner one would have been found first, so only the others are asked).
        let mut outer_supported = None;
        for (pick, m) in &edges {
            if is_supported(m, support, settings) {
                if m.inner || !inner_first {
                    return Some(*pick);
                }
                outer_supported.get_or_insert(*pick);
            }
        }
        if outer_supported.is_some() {
            return outer_supported;
        }
    }
    // The nearest inner edge (when preferred); the nearest edge.
    edges
        .iter()
        .find(|e| inner_first && e.1.inner)
        .or(edges.first())
        .map(|e| e.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::hull::convex_hull_2d;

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
        let s = PointsSettings {
            require_supported_edges: true,
            ..Default::default()
        };
        let pick = pick_edge(&hull, &slab, &s).unwrap();
        // The narrower dimension (60 mm, along x) is across the face at x = -0.03.
        assert!((pick.d - 0.03).abs() < 1e-9, "d = {}", pick.d);
        assert!((pick.foot - p2(-0.03, 0.0)).norm() < 1e-9);
        // Without the support rule (the default, the paper's every hull line) the hypotenuse
        // (through the centre) wins.
        assert!(pick_edge(&hull, &slab, &PointsSettings::default()).unwrap().d < 1e-9);
    }

    #[test]
    fn equ2_altitude() {
        // Edge from (1, -1) to (1, 1); centre at the origin: altitude 1.
        let hull = vec![p2(1.0, -1.0), p2(1.0, 1.0), p2(-1.0, 1.0), p2(-1.0, -1.0)];
        let s = PointsSettings::default();
        let pick = pick_edge(&hull, &hull, &s).unwrap();
        assert!((pick.d - 1.0).abs() < 1e-12);
        assert!(pick_edge(&hull[..1], &hull, &s).is_none());
    }

    #[test]
    fn line_and_segment_distances_differ_only_with_the_centre_outside() {
        // A sliver of a face behind the centre (y from 0.02 to 0.0245), its right end edge slanted
        // so that its line passes 2 mm from c while its points are 36 mm and more from it (its
        // nearer end (0.03, 0.02) is 36.1 mm away).
        let hull = vec![
            p2(-0.03, 0.02),
            p2(0.03, 0.02),
            p2(0.036, 0.0245),
            p2(-0.03, 0.024),
        ];
        let line = PointsSettings::default();
        let segment = PointsSettings {
            edge_distance_to_segment: true,
            ..Default::default()
        };
        let m = measure_edges(&hull);
        assert_eq!(m.len(), 4);
        let slanted = &m[1];
        assert!((slanted.line_distance_m - 0.002).abs() < 1e-9, "{slanted:?}");
        assert!((slanted.segment_distance_m - 0.03f64.hypot(0.02)).abs() < 1e-9);
        // The paper's rule takes the slanted end's line; the segment rule the near face.
        let by_line = pick_edge(&hull, &hull, &line).unwrap();
        assert_eq!(by_line.edge, 1, "{by_line:?}");
        assert!((by_line.d - slanted.line_distance_m).abs() < 1e-12);
        let by_segment = pick_edge(&hull, &hull, &segment).unwrap();
        assert_eq!(by_segment.edge, 0, "{by_segment:?}");
        assert!((by_segment.d - 0.02).abs() < 1e-12);
        // With the centre inside, both agree (and the foot lies on the edge).
        let square = vec![p2(1.0, -1.0), p2(1.0, 1.0), p2(-1.0, 1.0), p2(-1.2, -1.0)];
        assert_eq!(
            pick_edge(&square, &square, &line),
            pick_edge(&square, &square, &segment)
        );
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
                let d = if t == t_raw || !s.edge_distance_to_segment {
                    (v.x * w.y - v.y * w.x).abs() / len
                } else {
                    (a + v * t).coords.norm()
                };
                let inner = cross2(&a, &b, &Point2::origin()) >= 0.0;
                let pi = s.prefer_inner_edges;
                let sup = s.require_supported_edges
                    && edge_is_supported(
                        &a,
                        &b,
                        support,
                        s.edge_support_tol_m,
                        s.edge_support_gap_m,
                        s.edge_support_gap_fraction,
                    );
                for (k, in_tier) in [sup && (inner || !pi), sup, pi && inner, true].iter().enumerate() {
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
                prefer_inner_edges: case % 3 != 0,
                edge_distance_to_segment: case % 5 != 0,
                ..PointsSettings::default()
            };
            let got = pick_edge(&hull, &support, &s).map(|p| (p.edge, p.d));
            assert_eq!(got, tiered(&hull, &support, &s), "case {case}");
        }
    }
}
