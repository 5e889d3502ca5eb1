//! Step 4 of stage 3: the hull edge nearest to the centre (Equ. 2), counted only where it lies on
//! seen surface, which gives p1.

use crate::geometry::hull::cross2;
use crate::grasp::points::PointsSettings;
use crate::math::{Point2, Vector2};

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
}
