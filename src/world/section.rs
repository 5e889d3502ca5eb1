//! The optimal grasp of a mesh object, by one rule that is today's rule on the primitives: cut
//! the mesh at the optimal grasp height (`optimal_grasp.height_m`, as for every object) and take
//! the convex hull of that cross-section (the calliper hand closes on the outline). The grasp
//! centre is the hull's area centroid; the axis runs across the hull's narrowest width (the
//! normal of the hull edge with the least width, rotating callipers), and the faces run along
//! that edge, so the judge's face range is a quarter of the hull's extent along it (the central
//! half, as for a box). A cross-section whose narrowest width is within [`ROUND_TOLERANCE`] of
//! its widest is round: any horizontal axis through the centre is optimal, as for a cylinder,
//! and the needed opening is the widest width.
//!
//! On a box this gives the axis across the narrower side, the opening that side and the face
//! range a quarter of the longer side; on a cylinder any horizontal axis through its centre line
//! and the diameter: the primitives' rule (`ObjectSpec::optimal_grasp_local`,
//! `ObjectSpec::judge_range_rule`). Object frame, metres.

use crate::geometry::hull::convex_hull_2d;
use crate::math::{Point2, Point3, Vector3};

/// A cross-section is round when its narrowest width is at least (1 − this) times its widest:
/// 5 %, so a cylinder tessellated with 16 or more sides (1.9 % at 16) is round and a 60 × 57 mm
/// oval is not. Any opening within 5 % of another fits the same hand setting.
pub const ROUND_TOLERANCE: f64 = 0.05;

/// The optimal grasp of a cross-section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionGrasp {
    /// Centre of the grasp (the hull's centroid at the cut height), object frame, metres.
    pub centre: Point3,
    /// The optimal axis (horizontal, unit), `None` for a round cross-section.
    pub axis: Option<Vector3>,
    /// The opening needed: the narrowest width (the widest for a round one), metres.
    pub width_m: f64,
    /// The hull's extent along the faces (perpendicular to the axis; 0 when round), metres.
    pub face_extent_m: f64,
}

/// The points where the triangles cross the plane z = `height`.
fn section_points(vertices: &[Point3], faces: &[[u32; 3]], height: f64) -> Vec<Point2> {
    let mut out = Vec::new();
    for f in faces {
        for (a, b) in [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])] {
            let (p, q) = (vertices[a as usize], vertices[b as usize]);
            let (dp, dq) = (p.z - height, q.z - height);
            if dp == 0.0 {
                out.push(Point2::new(p.x, p.y));
            } else if dp * dq < 0.0 {
                let t = dp / (dp - dq);
                out.push(Point2::new(p.x + t * (q.x - p.x), p.y + t * (q.y - p.y)));
            }
        }
    }
    out
}

/// The optimal grasp of the mesh's cross-section at `height` (see the module docs); `None` when
/// the plane does not cut the mesh in an area.
pub fn section_grasp(vertices: &[Point3], faces: &[[u32; 3]], height: f64) -> Option<SectionGrasp> {
    let pts = section_points(vertices, faces, height);
    let hull: Vec<Point2> = convex_hull_2d(&pts).into_iter().map(|i| pts[i]).collect();
    if hull.len() < 3 {
        return None;
    }
    let n = hull.len();
    // Area centroid.
    let (mut area2, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (p, q) = (hull[i], hull[(i + 1) % n]);
        let c = p.x * q.y - q.x * p.y;
        area2 += c;
        cx += (p.x + q.x) * c;
        cy += (p.y + q.y) * c;
    }
    if area2.abs() < 1e-14 {
        return None;
    }
    let centre = Point3::new(cx / (3.0 * area2), cy / (3.0 * area2), height);
    // Narrowest width: over the hull's edges, the largest distance of a vertex from the edge's line.
    let mut best: Option<(f64, usize)> = None;
    for i in 0..n {
        let (p, q) = (hull[i], hull[(i + 1) % n]);
        let e = (q - p).normalize();
        let normal = nalgebra::Vector2::new(-e.y, e.x);
        let w = hull
            .iter()
            .map(|v| (v - p).dot(&normal).abs())
            .fold(0.0, f64::max);
        if best.is_none_or(|(bw, _)| w < bw) {
            best = Some((w, i));
        }
    }
    let (min_w, i) = best?;
    let widest = hull
        .iter()
        .enumerate()
        .flat_map(|(k, a)| hull[k + 1..].iter().map(move |b| (a - b).norm()))
        .fold(0.0, f64::max);
    if min_w >= (1.0 - ROUND_TOLERANCE) * widest {
        return Some(SectionGrasp {
            centre,
            axis: None,
            width_m: widest,
            face_extent_m: 0.0,
        });
    }
    let (p, q) = (hull[i], hull[(i + 1) % n]);
    let e = (q - p).normalize();
    let along: Vec<f64> = hull.iter().map(|v| v.coords.dot(&e)).collect();
    let extent =
        along.iter().cloned().fold(f64::MIN, f64::max) - along.iter().cloned().fold(f64::MAX, f64::min);
    // The axis sign-free; written with a non-negative x (then y) for a stable file output.
    let mut axis = Vector3::new(-e.y, e.x, 0.0);
    if axis.x < 0.0 || (axis.x == 0.0 && axis.y < 0.0) {
        axis = -axis;
    }
    Some(SectionGrasp {
        centre,
        axis: Some(axis),
        width_m: min_w,
        face_extent_m: extent,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::mesh::frustum;

    /// A closed box mesh with full extents `s`, bottom at z = 0.
    fn box_mesh(s: [f64; 3]) -> (Vec<Point3>, Vec<[u32; 3]>) {
        let (a, b) = (s[0] / 2.0, s[1] / 2.0);
        let v: Vec<Point3> = (0..8)
            .map(|i| {
                Point3::new(
                    if i & 1 == 0 { -a } else { a },
                    if i & 2 == 0 { -b } else { b },
                    if i & 4 == 0 { 0.0 } else { s[2] },
                )
            })
            .collect();
        let f = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        (v, f)
    }

    #[test]
    fn a_box_section_is_the_primitive_rule() {
        let (v, f) = box_mesh([0.062, 0.024, 0.088]);
        let g = section_grasp(&v, &f, 0.044).unwrap();
        assert!((g.width_m - 0.024).abs() < 1e-12);
        assert!((g.face_extent_m - 0.062).abs() < 1e-12);
        assert!((g.axis.unwrap() - Vector3::y()).norm() < 1e-12);
        assert!(g.centre.coords.xy().norm() < 1e-12);
    }

    #[test]
    fn a_tessellated_cylinder_is_round() {
        let m = frustum(0.0, 0.033, 0.165, 0.033, 64);
        let g = section_grasp(&m.vertices, &m.faces, 0.08).unwrap();
        assert!(g.axis.is_none());
        assert!((g.width_m - 0.066).abs() < 1e-4, "{}", g.width_m);
        assert!(g.centre.coords.xy().norm() < 1e-9);
    }

    #[test]
    fn no_section_above_the_mesh() {
        let (v, f) = box_mesh([0.05, 0.05, 0.05]);
        assert!(section_grasp(&v, &f, 0.06).is_none());
    }
}
