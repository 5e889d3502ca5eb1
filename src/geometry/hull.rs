//! Planar convex hull (the paper's Equ. 1) and the minimum-area enclosing rectangle of a hull.
//!
//! Written by hand: parry3d-f64 only exposes a 3D hull (`transformation::convex_hull`); its 2D
//! `convex_hull2_idx` is crate-private in the 3D build and asserts (panics) on fewer than two
//! distinct points or collinear input, which cutting-plane slabs of real clouds produce. Andrew's
//! monotone chain is short, exact in what it returns (indices of input points) and never panics.
//!
//! Coordinates are metres in some plane's own 2D frame (see [`crate::math::Point2`]).

use crate::math::{Point2, Vector2};

/// Removes from `order` (indices of finite points) those strictly inside the octagon of the
/// extreme points in the directions of the axes and diagonals (Akl and Toussaint's heuristic):
/// they cannot be hull vertices, and most points of an object's top view or slab are such, so the
/// sort that follows handles a fraction of them. Points within a rounding margin of the octagon's
/// edges are kept, so the hull is the same as without the filter. Small inputs are left as they
/// are.
fn drop_interior_points(points: &[Point2], order: &mut Vec<usize>) {
    if order.len() < 64 {
        return;
    }
    // Directions counter-clockwise: their extreme points follow the hull counter-clockwise.
    const DIRS: [[f64; 2]; 8] = [
        [1.0, 0.0],
        [1.0, 1.0],
        [0.0, 1.0],
        [-1.0, 1.0],
        [-1.0, 0.0],
        [-1.0, -1.0],
        [0.0, -1.0],
        [1.0, -1.0],
    ];
    let mut best = [(f64::NEG_INFINITY, order[0]); 8];
    for &i in order.iter() {
        let p = &points[i];
        for (b, d) in best.iter_mut().zip(&DIRS) {
            let v = d[0] * p.x + d[1] * p.y;
            if v > b.0 {
                *b = (v, i);
            }
        }
    }
    let mut octagon: Vec<Point2> = Vec::with_capacity(8);
    for (_, i) in best {
        if octagon.last() != Some(&points[i]) {
            octagon.push(points[i]);
        }
    }
    while octagon.len() > 1 && octagon.first() == octagon.last() {
        octagon.pop();
    }
    // best[0], [2], [4], [6]: the largest x and y, the smallest x and y.
    let extent = (best[0].0 + best[4].0).max(best[2].0 + best[6].0);
    // cross2 is twice an area: a point within about 1e-9 of the extent from an edge is kept.
    let margin = 1e-9 * extent * extent;
    let n = octagon.len();
    if n < 3 || !(margin.is_finite() && margin > 0.0) {
        return;
    }
    order.retain(|&i| {
        let p = &points[i];
        !(0..n).all(|e| cross2(&octagon[e], &octagon[(e + 1) % n], p) > margin)
    });
}

/// Twice the signed area of the triangle (o, a, b): positive when o → a → b turns
/// counter-clockwise, zero when collinear.
pub fn cross2(o: &Point2, a: &Point2, b: &Point2) -> f64 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

/// The convex hull of `points` as indices into `points`, counter-clockwise, without repeated or
/// collinear vertices, starting at the vertex with the smallest x (then smallest y).
///
/// Points with a non-finite coordinate are ignored. Degenerate inputs give short answers instead
/// of errors: no finite point → empty; all points equal → one index; all points collinear →
/// the two extreme points. Runs in O(n log n).
pub fn convex_hull_2d(points: &[Point2]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len())
        .filter(|&i| points[i].x.is_finite() && points[i].y.is_finite())
        .collect();
    drop_interior_points(points, &mut order);
    monotone_chain(points, order)
}

/// Andrew's monotone chain over the points `order` lists (finite ones), as [`convex_hull_2d`]
/// returns it.
fn monotone_chain(points: &[Point2], mut order: Vec<usize>) -> Vec<usize> {
    order.sort_unstable_by(|&a, &b| {
        let (pa, pb) = (&points[a], &points[b]);
        pa.x.total_cmp(&pb.x).then(pa.y.total_cmp(&pb.y)).then(a.cmp(&b))
    });
    order.dedup_by(|a, b| points[*a] == points[*b]);
    if order.len() <= 2 {
        return order;
    }
    // Lower chain left to right, then upper chain right to left; a vertex is popped while the
    // last turn is not strictly counter-clockwise (this drops collinear points too).
    let mut hull: Vec<usize> = Vec::with_capacity(order.len() + 1);
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &usize>> = if pass == 0 {
            Box::new(order.iter())
        } else {
            Box::new(order.iter().rev())
        };
        for &i in iter {
            while hull.len() >= start + 2
                && cross2(
                    &points[hull[hull.len() - 2]],
                    &points[hull[hull.len() - 1]],
                    &points[i],
                ) <= 0.0
            {
                hull.pop();
            }
            hull.push(i);
        }
        // The last point of each chain is the first of the next one.
        hull.pop();
    }
    if hull.len() == 2 && points[hull[0]] == points[hull[1]] {
        hull.truncate(1);
    }
    hull
}

/// A rectangle in the plane: centre, unit direction `u` of its first side, half lengths along `u`
/// and along `v = perp(u)` (u rotated +90°), metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rect2 {
    /// Centre.
    pub centre: Point2,
    /// Unit direction of the first side.
    pub u: Vector2,
    /// Half length along `u` (always ≥ `half_v`).
    pub half_u: f64,
    /// Half length along `v`.
    pub half_v: f64,
}

impl Rect2 {
    /// The second side's unit direction, `u` rotated by +90°.
    pub(crate) fn v(&self) -> Vector2 {
        Vector2::new(-self.u.y, self.u.x)
    }

    /// Area, square metres.
    #[cfg(test)]
    pub(crate) fn area(&self) -> f64 {
        4.0 * self.half_u * self.half_v
    }
}

/// The minimum-area rectangle enclosing a convex polygon (one of its sides is collinear with a
/// hull edge, so each edge direction is tried: O(h²) for h hull vertices, which is small).
///
/// `hull` is the polygon's vertices in order (as from [`convex_hull_2d`]). The returned `u` is the
/// longer side (`half_u ≥ half_v`). One vertex gives a zero-size rectangle along x; two give a
/// zero-width rectangle along the segment; no vertex gives `None`.
pub(crate) fn min_area_rectangle(hull: &[Point2]) -> Option<Rect2> {
    match hull.len() {
        0 => return None,
        1 => {
            return Some(Rect2 {
                centre: hull[0],
                u: Vector2::x(),
                half_u: 0.0,
                half_v: 0.0,
            });
        }
        _ => {}
    }
    let mut best: Option<(f64, Rect2)> = None;
    for i in 0..hull.len() {
        let e = hull[(i + 1) % hull.len()] - hull[i];
        let len = e.norm();
        if len <= 0.0 || !len.is_finite() {
            continue;
        }
        let u = e / len;
        let v = Vector2::new(-u.y, u.x);
        let (mut umin, mut umax, mut vmin, mut vmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in hull {
            let (a, b) = (u.dot(&p.coords), v.dot(&p.coords));
            umin = umin.min(a);
            umax = umax.max(a);
            vmin = vmin.min(b);
            vmax = vmax.max(b);
        }
        let area = (umax - umin) * (vmax - vmin);
        if best.as_ref().is_none_or(|(a, _)| area < *a - 1e-15) {
            let centre = Point2::from(u * (umin + umax) / 2.0 + v * (vmin + vmax) / 2.0);
            let (hu, hv) = ((umax - umin) / 2.0, (vmax - vmin) / 2.0);
            let rect = if hu >= hv {
                Rect2 {
                    centre,
                    u,
                    half_u: hu,
                    half_v: hv,
                }
            } else {
                Rect2 {
                    centre,
                    u: v,
                    half_u: hv,
                    half_v: hu,
                }
            };
            best = Some((area, rect));
        }
    }
    best.map(|(_, r)| r)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point2 {
        Point2::new(x, y)
    }

    #[test]
    fn square_with_inner_and_collinear_points() {
        let pts = vec![
            p(0.0, 0.0),
            p(1.0, 0.0),
            p(1.0, 1.0),
            p(0.0, 1.0),
            p(0.5, 0.5),
            p(0.5, 0.0),
            p(1.0, 0.5),
        ];
        let h = convex_hull_2d(&pts);
        assert_eq!(h, vec![0, 1, 2, 3]);
    }

    #[test]
    fn interior_filter_keeps_the_hull() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for case in 0..200 {
            let n = rng.random_range(60..600);
            let pts: Vec<Point2> = (0..n)
                .map(|_| match case % 3 {
                    // Continuous, on a coarse lattice (collinear and repeated points), in a disc.
                    0 => p(rng.random_range(-1.0..1.0), rng.random_range(-0.2..0.3)),
                    1 => p(
                        rng.random_range(0..6) as f64 * 0.01,
                        rng.random_range(0..4) as f64 * 0.01,
                    ),
                    _ => {
                        let (r, t) = (
                            rng.random_range(0.0f64..1.0).sqrt(),
                            rng.random_range(0.0..6.3f64),
                        );
                        p(3.0 + r * t.cos(), -2.0 + r * t.sin())
                    }
                })
                .collect();
            let all: Vec<usize> = (0..pts.len()).collect();
            assert_eq!(convex_hull_2d(&pts), monotone_chain(&pts, all), "case {case}");
        }
    }

    #[test]
    fn degenerate_inputs_do_not_panic() {
        assert!(convex_hull_2d(&[]).is_empty());
        assert_eq!(convex_hull_2d(&[p(1.0, 2.0)]), vec![0]);
        assert_eq!(convex_hull_2d(&[p(1.0, 2.0), p(1.0, 2.0), p(1.0, 2.0)]).len(), 1);
        assert_eq!(
            convex_hull_2d(&[p(0.0, 0.0), p(2.0, 2.0), p(1.0, 1.0)]),
            vec![0, 1]
        );
        assert_eq!(
            convex_hull_2d(&[p(f64::NAN, 0.0), p(0.0, 0.0), p(1.0, 0.0), p(0.0, 1.0)]),
            vec![1, 2, 3]
        );
    }

    #[test]
    fn rectangle_of_a_rotated_box() {
        let a = 0.3f64;
        let (c, s) = (a.cos(), a.sin());
        let corners: Vec<Point2> = [(-2.0, -1.0), (2.0, -1.0), (2.0, 1.0), (-2.0, 1.0)]
            .iter()
            .map(|&(x, y)| p(5.0 + c * x - s * y, -3.0 + s * x + c * y))
            .collect();
        let r = min_area_rectangle(&corners).unwrap();
        assert!((r.half_u - 2.0).abs() < 1e-12 && (r.half_v - 1.0).abs() < 1e-12);
        assert!((r.centre - p(5.0, -3.0)).norm() < 1e-12);
        assert!((r.u.x.abs() - c).abs() < 1e-12, "long side along the box's x");
        assert!((r.area() - 8.0).abs() < 1e-12);
    }
}
