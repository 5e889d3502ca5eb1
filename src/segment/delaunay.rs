//! The 2.5D Delaunay mesh of the paper's segmentation (Section 4: "a 3D mesh generation, based on
//! the triangles, calculated by a DeLaunay triangulation").
//!
//! A single-view scan is a height field over the sensor's image: neighbouring samples are
//! neighbours in the image. So the points are projected into a 2D view and triangulated there
//! (spade's bulk loading), and the triangles are then judged in 3D: a triangle with an edge longer
//! than the threshold spans a depth jump (an occlusion boundary or the gap between two objects)
//! and is dropped ([`filter_long_edges`]); what stays connected is one surface.
//!
//! The view ([`ViewProjection`]): when the viewpoint (sensor origin) is known the points are
//! mapped to their spherical angles (azimuth, elevation) as seen from it, in a frame whose forward
//! axis is the mean viewing direction. That is exactly the image of a pan/tilt laser or of a camera
//! (up to a monotone warp), so a sample is never hidden behind another one in the projection, even
//! for wide fields of view where an orthographic view would fold steep surfaces. Without a
//! viewpoint the points are projected orthographically along the up hint (a table scene seen from
//! above), or along the smallest principal axis of the points.

use crate::cloud::grid::is_finite_point;
use crate::math::{Point3, Vector3, any_orthogonal};
use spade::{DelaunayTriangulation, HasPosition, Triangulation};

/// How 3D points are mapped to the 2D domain of the triangulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ViewProjection {
    /// Orthographic: `(u · p, v · p)` for orthonormal `u`, `v` (metres).
    Plane {
        /// First axis of the image plane (unit).
        u: Vector3,
        /// Second axis of the image plane (unit, orthogonal to `u`).
        v: Vector3,
    },
    /// Spherical angles (radians) of `p - viewpoint` in the orthonormal frame
    /// (`right`, `up`, `forward`): azimuth `atan2(d·right, d·forward)`, elevation
    /// `atan2(d·up, |(d·forward, d·right)|)`.
    Spherical {
        /// Sensor origin, metres, cloud frame.
        viewpoint: Point3,
        /// Mean viewing direction (unit).
        forward: Vector3,
        /// Image x axis (unit).
        right: Vector3,
        /// Image y axis (unit).
        up: Vector3,
    },
}

impl ViewProjection {
    /// The 2D image of `p`; `None` for non-finite points or points at the viewpoint.
    #[inline]
    pub fn project(&self, p: &Point3) -> Option<[f64; 2]> {
        if !is_finite_point(p) {
            return None;
        }
        match self {
            ViewProjection::Plane { u, v } => Some([u.dot(&p.coords), v.dot(&p.coords)]),
            ViewProjection::Spherical {
                viewpoint,
                forward,
                right,
                up,
            } => {
                let d = p - viewpoint;
                let (f, r, u) = (d.dot(forward), d.dot(right), d.dot(up));
                let horiz = f.hypot(r);
                (horiz > 0.0 || u != 0.0).then(|| [r.atan2(f), u.atan2(horiz)])
            }
        }
    }
}

/// Mean unit direction from `viewpoint` to the finite points, if defined.
fn mean_view_direction(points: &[Point3], viewpoint: &Point3) -> Option<Vector3> {
    let mut sum = Vector3::zeros();
    for p in points.iter().filter(|p| is_finite_point(p)) {
        if let Some(d) = (p - viewpoint).try_normalize(1e-12) {
            sum += d;
        }
    }
    sum.try_normalize(1e-12)
}

/// Normal of the dominant plane of the finite points (smallest principal axis), if defined.
fn principal_normal(points: &[Point3]) -> Option<Vector3> {
    crate::segment::plane::Plane::from_points_least_squares(points).map(|p| p.normal)
}

/// The axes (u, v) of an orthographic image plane for a 2.5D triangulation: perpendicular to the
/// mean viewing direction when `viewpoint` is known, else perpendicular to `up_hint`, else to the
/// points' smallest principal axis, else the xy plane. `u`, `v` are unit and orthogonal, and
/// `u × v` points back toward the viewer (or along the up hint / principal axis).
pub fn view_plane_basis(
    points: &[Point3],
    viewpoint: Option<Point3>,
    up_hint: Option<Vector3>,
) -> (Vector3, Vector3) {
    let toward_viewer = viewpoint
        .filter(is_finite_point)
        .and_then(|vp| mean_view_direction(points, &vp))
        .map(|d| -d)
        .or_else(|| {
            up_hint
                .and_then(|u| u.try_normalize(1e-12))
                .filter(|u| u.iter().all(|x| x.is_finite()))
        })
        .or_else(|| principal_normal(points))
        .unwrap_or_else(Vector3::z);
    let u = any_orthogonal(&toward_viewer);
    let v = toward_viewer.cross(&u);
    (u, v)
}

/// The projection used by [`crate::segment::segment`]: [`ViewProjection::Spherical`] around the
/// viewpoint when it is known (image x roughly horizontal when `up_hint` is given), else
/// [`ViewProjection::Plane`] from [`view_plane_basis`].
pub fn view_projection(
    points: &[Point3],
    viewpoint: Option<Point3>,
    up_hint: Option<Vector3>,
) -> ViewProjection {
    if let Some(vp) = viewpoint.filter(is_finite_point)
        && let Some(forward) = mean_view_direction(points, &vp)
    {
        let up_ref = up_hint
            .and_then(|u| u.try_normalize(1e-12))
            .filter(|u| u.cross(&forward).norm() > 1e-3)
            .unwrap_or_else(|| any_orthogonal(&forward));
        let right = forward.cross(&up_ref).normalize();
        let up = right.cross(&forward);
        return ViewProjection::Spherical {
            viewpoint: vp,
            forward,
            right,
            up,
        };
    }
    let (u, v) = view_plane_basis(points, None, up_hint);
    ViewProjection::Plane { u, v }
}

/// A triangulation vertex: its 2D image and the index of its 3D point.
#[derive(Debug, Clone, Copy)]
struct Vertex {
    pos: spade::Point2<f64>,
    index: usize,
}

impl HasPosition for Vertex {
    type Scalar = f64;
    fn position(&self) -> spade::Point2<f64> {
        self.pos
    }
}

/// Delaunay triangles (indices into `points`) of all points, triangulated in `projection`.
/// See [`triangulate_indices`].
pub fn triangulate(points: &[Point3], projection: &ViewProjection) -> Vec<[usize; 3]> {
    let all: Vec<usize> = (0..points.len()).collect();
    triangulate_indices(points, &all, projection)
}

/// Delaunay triangles of the points `points[i]`, `i` in `indices`, triangulated in `projection`;
/// each triangle lists indices into `points`, counter-clockwise in the image. Points that cannot be
/// projected (non-finite, at the viewpoint, out-of-range indices) are left out. Points with the
/// same 2D image are merged (one of them is kept and the others are in no triangle). Fewer than
/// three points or all points on one line give no triangles.
pub fn triangulate_indices(
    points: &[Point3],
    indices: &[usize],
    projection: &ViewProjection,
) -> Vec<[usize; 3]> {
    let mut vertices = Vec::with_capacity(indices.len());
    for &i in indices {
        let Some(p) = points.get(i) else { continue };
        let Some([x, y]) = projection.project(p) else {
            continue;
        };
        let (x, y) = (flush_tiny(x), flush_tiny(y));
        let pos = spade::Point2::new(x, y);
        if spade::validate_coordinate(x).is_ok() && spade::validate_coordinate(y).is_ok() {
            vertices.push(Vertex { pos, index: i });
        }
    }
    if vertices.len() < 3 {
        return Vec::new();
    }
    // Every coordinate was validated above, so bulk loading cannot fail; an error would leave
    // nothing to triangulate, which is what an empty result says.
    let Ok(tri) = DelaunayTriangulation::<Vertex>::bulk_load(vertices) else {
        return Vec::new();
    };
    tri.inner_faces()
        .map(|f| {
            let [a, b, c] = f.vertices();
            [a.data().index, b.data().index, c.data().index]
        })
        .collect()
}

/// Sets values spade would reject as too small (below 2⁻¹⁴², subnormal range) to zero.
#[inline]
fn flush_tiny(x: f64) -> f64 {
    if x.abs() < spade::MIN_ALLOWED_VALUE {
        0.0
    } else {
        x
    }
}

/// The triangles whose three 3D edges are all at most `max_edge_m` long (metres). Triangles with
/// out-of-range or non-finite vertices are dropped; a non-positive or NaN threshold drops all.
pub fn filter_long_edges(points: &[Point3], triangles: &[[usize; 3]], max_edge_m: f64) -> Vec<[usize; 3]> {
    let max2 = max_edge_m * max_edge_m;
    if max_edge_m.is_nan() || max_edge_m <= 0.0 {
        return Vec::new();
    }
    triangles
        .iter()
        .copied()
        .filter(|t| {
            let (Some(a), Some(b), Some(c)) = (points.get(t[0]), points.get(t[1]), points.get(t[2])) else {
                return false;
            };
            (a - b).norm_squared() <= max2 && (b - c).norm_squared() <= max2 && (c - a).norm_squared() <= max2
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize, spacing: f64) -> Vec<Point3> {
        (0..n * n)
            .map(|k| Point3::new((k / n) as f64 * spacing, (k % n) as f64 * spacing, 0.0))
            .collect()
    }

    #[test]
    fn grid_triangulates_into_two_triangles_per_square() {
        let pts = grid(10, 0.003);
        let proj = ViewProjection::Plane {
            u: Vector3::x(),
            v: Vector3::y(),
        };
        let tris = triangulate(&pts, &proj);
        assert_eq!(tris.len(), 2 * 9 * 9);
        assert_eq!(filter_long_edges(&pts, &tris, 0.0043).len(), tris.len());
        assert!(filter_long_edges(&pts, &tris, 0.0035).len() < tris.len());
    }

    #[test]
    fn spherical_projection_sees_a_steep_wall_and_a_floor() {
        // A floor and a wall seen from the front and above: the orthographic view from above would
        // fold the wall onto a line; the spherical view keeps both triangulated.
        let mut pts = Vec::new();
        for i in 0..20 {
            for j in 0..20 {
                pts.push(Point3::new(i as f64 * 0.005, j as f64 * 0.005, 0.0));
                pts.push(Point3::new(i as f64 * 0.005, 0.1, j as f64 * 0.005));
            }
        }
        let proj = view_projection(&pts, Some(Point3::new(0.05, -0.5, 0.5)), Some(Vector3::z()));
        let ViewProjection::Spherical {
            right, up, forward, ..
        } = proj
        else {
            panic!("expected spherical")
        };
        assert!(
            (right.cross(&up) + forward).norm() < 1e-12,
            "right-handed: right × up = -forward"
        );
        let tris = filter_long_edges(&pts, &triangulate(&pts, &proj), 0.0075);
        let mut used = vec![false; pts.len()];
        for t in &tris {
            for &i in t {
                used[i] = true;
            }
        }
        assert!(used.iter().filter(|u| **u).count() > pts.len() * 9 / 10);
    }

    #[test]
    fn basis_is_orthonormal_and_faces_viewer() {
        let pts = grid(5, 0.01);
        let (u, v) = view_plane_basis(&pts, Some(Point3::new(0.02, 0.02, 1.0)), None);
        assert!(u.dot(&v).abs() < 1e-12 && (u.norm() - 1.0).abs() < 1e-12 && (v.norm() - 1.0).abs() < 1e-12);
        assert!(u.cross(&v).z > 0.99);
        let (u, v) = view_plane_basis(&pts, None, Some(Vector3::new(0.0, 0.0, -3.0)));
        assert!(u.cross(&v).z < -0.99);
        let (u, v) = view_plane_basis(&pts, None, None);
        assert!(u.cross(&v).z.abs() > 0.99);
        let (u, v) = view_plane_basis(&[], None, None);
        assert!(u.cross(&v).z > 0.99);
    }

    #[test]
    fn duplicates_and_degenerate_input_do_not_panic() {
        let proj = ViewProjection::Plane {
            u: Vector3::x(),
            v: Vector3::y(),
        };
        let mut pts = grid(4, 0.01);
        pts.extend(grid(4, 0.01)); // every 2D position twice
        pts.push(Point3::new(f64::NAN, 0.0, 0.0));
        pts.push(Point3::new(1e-300, 1e-300, 0.0));
        let tris = triangulate(&pts, &proj);
        assert!(!tris.is_empty());
        assert!(tris.iter().flatten().all(|&i| i < pts.len() && i != 32));
        assert!(triangulate(&pts[..2], &proj).is_empty());
        let line: Vec<Point3> = (0..10).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect();
        assert!(triangulate(&line, &proj).is_empty());
        assert!(triangulate_indices(&pts, &[0, 1, 999], &proj).is_empty());
        let sph = view_projection(&pts, Some(Point3::origin()), None);
        assert_eq!(sph.project(&Point3::origin()), None);
        assert!(filter_long_edges(&pts, &[[0, 1, 999]], 1.0).is_empty());
        assert!(filter_long_edges(&pts, &tris, f64::NAN).is_empty());
    }
}
