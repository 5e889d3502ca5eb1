//! The 2.5D Delaunay mesh of the paper's segmentation (Section 4: "a 3D mesh generation, based on
//! the triangles, calculated by a DeLaunay triangulation").
//!
//! A single-view scan is a height field over the sensor's image: neighbouring samples are
//! neighbours in the image. So the points are projected into a 2D view and triangulated there
//! (spade's bulk loading), and the triangles are then judged in 3D: a triangle with an edge longer
//! than the threshold spans a depth jump (an occlusion boundary or the gap between two objects)
//! and is dropped ([`filter_long_edges`]); what stays connected is one surface. Only those short
//! triangles matter, so [`short_triangles`] triangulates groups of points that lie apart in the
//! image separately, in parallel, and keeps exactly the short triangles of the whole set's
//! triangulation (spade has no parallel triangulation; on two cores this cut the mesh stage by a
//! third or more on the clouds whose objects lie apart in the view).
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
use rayon::prelude::*;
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
    pub(crate) fn project(&self, p: &Point3) -> Option<[f64; 2]> {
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
pub(crate) fn view_plane_basis(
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
/// [`ViewProjection::Plane`] from `view_plane_basis`.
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
/// See `triangulate_indices`.
pub fn triangulate(points: &[Point3], projection: &ViewProjection) -> Vec<[usize; 3]> {
    let all: Vec<usize> = (0..points.len()).collect();
    triangulate_indices(points, &all, projection)
}

/// Delaunay triangles of the points `points[i]`, `i` in `indices`, triangulated in `projection`;
/// each triangle lists indices into `points`, counter-clockwise in the image. Points that cannot be
/// projected (non-finite, at the viewpoint, out-of-range indices) are left out. Points with the
/// same 2D image are merged (one of them is kept and the others are in no triangle). Fewer than
/// three points or all points on one line give no triangles.
pub(crate) fn triangulate_indices(
    points: &[Point3],
    indices: &[usize],
    projection: &ViewProjection,
) -> Vec<[usize; 3]> {
    let image = |i: usize| points.get(i).and_then(|p| image_of(projection, p));
    triangulate_images(indices.iter().map(|&i| (i, image(i))))
}

/// Delaunay triangles of the given `(index, image)` pairs (pairs without an image left out), as
/// [`triangulate_indices`] describes them.
fn triangulate_images(images: impl Iterator<Item = (usize, Option<[f64; 2]>)>) -> Vec<[usize; 3]> {
    let vertices: Vec<Vertex> = images
        .filter_map(|(index, im)| {
            im.map(|[x, y]| Vertex {
                pos: spade::Point2::new(x, y),
                index,
            })
        })
        .collect();
    if vertices.len() < 3 {
        return Vec::new();
    }
    // Every coordinate was validated by image_of, so bulk loading cannot fail; an error would
    // leave nothing to triangulate, which is what an empty result says.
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

/// The short Delaunay triangles of `points` in `projection`: the triangles whose three 3D edges are
/// at most `max_edge_m`, as `filter_long_edges(points, &triangulate(points, projection),
/// max_edge_m)` finds them (the same set for points in general position; listed in another
/// order), computed in parallel per group of points whose images lie apart.
///
/// The images are grouped by the connected occupied cells of a 2D grid whose cell is a gap
/// (`image_gap`) that no short edge spans, so points of different groups share no short
/// triangle. A short triangle of the whole set has an empty circumcircle, so it is a Delaunay
/// triangle of its group too. Conversely a short triangle of a group's triangulation belongs to the
/// whole set's exactly when no point of another group lies in its circumcircle: certain when the
/// circle's radius is below half the gap (every point in it is nearer than the gap to the
/// triangle's vertices), checked against the other groups' points otherwise, and the triangles
/// that fail (slivers along a group's hull, whose circles reach into a neighbour) are dropped. A
/// projection without a usable gap, or a single group, triangulates the whole set at once.
pub fn short_triangles(points: &[Point3], projection: &ViewProjection, max_edge_m: f64) -> Vec<[usize; 3]> {
    let images: Vec<Option<[f64; 2]>> = points
        .par_iter()
        .with_min_len(1024)
        .map(|p| image_of(projection, p))
        .collect();
    let short = |tris: Vec<[usize; 3]>| filter_long_edges(points, &tris, max_edge_m);
    let whole = || short(triangulate_images(images.iter().copied().enumerate()));
    let Some(cells) = (max_edge_m.is_finite() && max_edge_m > 0.0)
        .then(|| image_gap(points, &images, projection, max_edge_m))
        .flatten()
        .and_then(|gap| ImageCells::new(&images, gap))
        .filter(|c| c.n_groups > 1)
    else {
        return whole();
    };
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); cells.n_groups];
    for (i, &cell) in cells.cell_of_point.iter().enumerate() {
        if cell != NO_CELL {
            members[cells.group_of_cell[cell as usize] as usize].push(i);
        }
    }
    // Per group: its short triangles without those whose circle holds another group's point;
    // `None` when some circle cannot be judged (a triangle collinear in floating point).
    // Groups in parallel, the largest started first: their sizes differ a lot (one object's
    // points, a few stray ones), and the largest one's triangulation is the mesh's longest step.
    let sizes: Vec<usize> = members.iter().map(Vec::len).collect();
    let per_group: Vec<Option<Vec<[usize; 3]>>> = crate::pool::map_costliest_first(&sizes, |g| {
        let idx = &members[g];
        let tris = short(triangulate_images(idx.iter().map(|&i| (i, images[i]))));
        let mut kept = Vec::with_capacity(tris.len());
        for t in tris {
            let corners = t.map(|i| images[i].expect("triangulated points have images"));
            if cells.circle_holds_no_other_group(&images, corners, g as u32)? {
                kept.push(t);
            }
        }
        Some(kept)
    });
    match per_group.into_iter().collect::<Option<Vec<_>>>() {
        Some(groups) => groups.into_iter().flatten().collect(),
        None => whole(),
    }
}

/// The image of `p` as the triangulation sees it (values too small for spade flushed to zero), or
/// `None` when it is left out.
fn image_of(projection: &ViewProjection, p: &Point3) -> Option<[f64; 2]> {
    let [x, y] = projection.project(p)?;
    let (x, y) = (flush_tiny(x), flush_tiny(y));
    (spade::validate_coordinate(x).is_ok() && spade::validate_coordinate(y).is_ok()).then_some([x, y])
}

/// A distance in the image (projection units) such that two points whose images lie at least that
/// far apart are more than `max_edge_m` apart in 3D, or `None` when the projection gives no useful
/// bound.
///
/// Orthographic: images are never farther apart than the points, so the edge itself (with a 1 %
/// margin). Spherical, with ρ the smallest range from the viewpoint and c the smallest cosine of an
/// elevation: two unit directions whose images (azimuth, elevation) differ by Δa, Δe, δ in all,
/// have |d1 − d2|² = 4 sin²(Δe/2) + 4 cos e1 cos e2 sin²(Δa/2) ≥ 4c² (sin²(Δe/2) + sin²(Δa/2))
/// ≥ 4c² sin²(δ/2) (sin²(√t/2) is concave in t up to π², and every azimuth lies within ±π/2), so
/// their angle α ≥ 2 asin(c sin(δ/2)); two points on them are at least ρ sin α apart while
/// α ≤ π/2 (at least ρ beyond). So the gap 2 asin(sin(asin(e/ρ)/2) / c) for an edge e < ρ, with
/// a 1 % margin.
fn image_gap(
    points: &[Point3],
    images: &[Option<[f64; 2]>],
    projection: &ViewProjection,
    max_edge_m: f64,
) -> Option<f64> {
    match projection {
        ViewProjection::Plane { .. } => Some(max_edge_m * 1.01),
        ViewProjection::Spherical { viewpoint, .. } => {
            let (mut rho, mut c) = (f64::INFINITY, 1.0f64);
            for (p, im) in points.iter().zip(images) {
                let Some([az, el]) = im else { continue };
                if az.abs() >= std::f64::consts::FRAC_PI_2 {
                    return None;
                }
                rho = rho.min((p - viewpoint).norm());
                c = c.min(el.cos());
            }
            if !(rho.is_finite() && rho > max_edge_m && c > 0.05) {
                return None;
            }
            let s = ((max_edge_m / rho).asin() / 2.0).sin() / c;
            (s < 1.0).then(|| 1.01 * 2.0 * s.asin())
        }
    }
}

/// Marks a point without an image in [`ImageCells::cell_of_point`].
const NO_CELL: u32 = u32::MAX;

/// The occupied cells of a square grid over the images (dense: the gap is a few centimetres or
/// milliradians, the scene a few tens of gaps across), grouped by 8-connectivity: points in
/// different groups lie more than one cell side apart in the image.
struct ImageCells {
    /// Cell side, image units (the gap).
    side: f64,
    /// Lower corner of the grid, image units.
    origin: [f64; 2],
    /// Cells along x and y.
    dims: [usize; 2],
    /// Cell of each point (`x + y * dims[0]`), or [`NO_CELL`] for a point without an image.
    cell_of_point: Vec<u32>,
    /// Points of cell `c`: `cell_points[cell_start[c]..cell_start[c + 1]]`.
    cell_start: Vec<u32>,
    cell_points: Vec<u32>,
    /// Group of each cell (`u32::MAX` for an empty one).
    group_of_cell: Vec<u32>,
    n_groups: usize,
}

impl ImageCells {
    /// The cells of side `side` over `images`, or `None` when the grid would have far more
    /// cells than points (too fine a gap to be worth it).
    fn new(images: &[Option<[f64; 2]>], side: f64) -> Option<Self> {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for [x, y] in images.iter().flatten() {
            lo = [lo[0].min(*x), lo[1].min(*y)];
            hi = [hi[0].max(*x), hi[1].max(*y)];
        }
        let span = |a: usize| ((hi[a] - lo[a]) / side).floor();
        let (sx, sy) = (span(0), span(1));
        let limit = (4 * images.len()).max(4096) as f64;
        if !(sx.is_finite() && sy.is_finite() && (sx + 1.0) * (sy + 1.0) <= limit) {
            return None;
        }
        let dims = [sx as usize + 1, sy as usize + 1];
        let n_cells = dims[0] * dims[1];
        let cell_xy = |[x, y]: [f64; 2]| {
            let cx = (((x - lo[0]) / side) as usize).min(dims[0] - 1);
            let cy = (((y - lo[1]) / side) as usize).min(dims[1] - 1);
            (cx, cy)
        };
        let cell_of_point: Vec<u32> = images
            .iter()
            .map(|im| {
                im.map_or(NO_CELL, |im| {
                    let (cx, cy) = cell_xy(im);
                    (cx + cy * dims[0]) as u32
                })
            })
            .collect();
        // Points by cell (a counting sort).
        let mut cell_start = vec![0u32; n_cells + 1];
        for &c in cell_of_point.iter().filter(|&&c| c != NO_CELL) {
            cell_start[c as usize + 1] += 1;
        }
        for c in 0..n_cells {
            cell_start[c + 1] += cell_start[c];
        }
        let mut fill = cell_start.clone();
        let mut cell_points = vec![0u32; cell_start[n_cells] as usize];
        for (i, &c) in cell_of_point.iter().enumerate().filter(|(_, c)| **c != NO_CELL) {
            cell_points[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        // Flood fill in cell order.
        let occupied = |c: usize| cell_start[c + 1] > cell_start[c];
        let mut group_of_cell = vec![u32::MAX; n_cells];
        let mut n_groups = 0u32;
        let mut stack = Vec::new();
        for start in 0..n_cells {
            if !occupied(start) || group_of_cell[start] != u32::MAX {
                continue;
            }
            group_of_cell[start] = n_groups;
            stack.push(start);
            while let Some(c) = stack.pop() {
                let (cx, cy) = (c % dims[0], c / dims[0]);
                for ny in cy.saturating_sub(1)..=(cy + 1).min(dims[1] - 1) {
                    for nx in cx.saturating_sub(1)..=(cx + 1).min(dims[0] - 1) {
                        let nb = nx + ny * dims[0];
                        if occupied(nb) && group_of_cell[nb] == u32::MAX {
                            group_of_cell[nb] = n_groups;
                            stack.push(nb);
                        }
                    }
                }
            }
            n_groups += 1;
        }
        Some(ImageCells {
            side,
            origin: lo,
            dims,
            cell_of_point,
            cell_start,
            cell_points,
            group_of_cell,
            n_groups: n_groups as usize,
        })
    }

    /// Whether the circumcircle of the triangle `corners` (images) holds no point of a group other
    /// than `own` (points on the circle, to a rounding margin, count as inside; see
    /// [`short_triangles`]); `None` when the corners are collinear in floating point.
    fn circle_holds_no_other_group(
        &self,
        images: &[Option<[f64; 2]>],
        corners: [[f64; 2]; 3],
        own: u32,
    ) -> Option<bool> {
        let [a, b, c] = corners;
        let (bx, by, cx, cy) = (b[0] - a[0], b[1] - a[1], c[0] - a[0], c[1] - a[1]);
        let d = 2.0 * (bx * cy - by * cx);
        let (b2, c2) = (bx * bx + by * by, cx * cx + cy * cy);
        let (ux, uy) = ((cy * b2 - by * c2) / d, (bx * c2 - cx * b2) / d);
        let r2 = ux * ux + uy * uy;
        if !r2.is_finite() {
            // Collinear in floating point: no circle to judge by.
            return None;
        }
        if r2 < (0.5 * self.side * (1.0 - 1e-6)).powi(2) {
            return Some(true);
        }
        let centre = [a[0] + ux, a[1] + uy];
        let r = r2.sqrt() * (1.0 + 1e-9) + 1e-12;
        let range = |axis: usize| {
            let t = |v: f64| ((v - self.origin[axis]) / self.side).floor();
            let lo = t(centre[axis] - r).max(0.0);
            let hi = t(centre[axis] + r).min((self.dims[axis] - 1) as f64);
            lo as usize..=hi as usize
        };
        let (xs, ys) = (range(0), range(1));
        for y in ys {
            for x in xs.clone() {
                let cell = x + y * self.dims[0];
                let g = self.group_of_cell[cell];
                if g == own || g == u32::MAX {
                    continue;
                }
                let pts =
                    &self.cell_points[self.cell_start[cell] as usize..self.cell_start[cell + 1] as usize];
                let inside = pts.iter().any(|&i| {
                    images[i as usize]
                        .is_some_and(|[px, py]| (px - centre[0]).powi(2) + (py - centre[1]).powi(2) <= r * r)
                });
                if inside {
                    return Some(false);
                }
            }
        }
        Some(true)
    }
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

    /// Triangles as sorted vertex triples, sorted: the set a triangulation stands for.
    fn canonical(mut tris: Vec<[usize; 3]>) -> Vec<[usize; 3]> {
        for t in &mut tris {
            t.sort_unstable();
        }
        tris.sort_unstable();
        tris
    }

    /// Blobs of jittered samples (about 2 mm apart) on a wavy surface, their centres `spacing`
    /// apart along x and y.
    fn blobs(spacing: f64, seed: u64) -> Vec<Point3> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut pts = Vec::new();
        for bx in 0..3 {
            for by in 0..2 {
                let (cx, cy) = (bx as f64 * spacing, by as f64 * spacing);
                for i in 0..14 {
                    for j in 0..14 {
                        let x = cx + i as f64 * 0.002 + rng.random_range(-0.0006..0.0006);
                        let y = cy + j as f64 * 0.002 + rng.random_range(-0.0006..0.0006);
                        pts.push(Point3::new(
                            x,
                            y,
                            0.003 * (40.0 * x).sin() + 0.002 * (30.0 * y).cos(),
                        ));
                    }
                }
            }
        }
        pts
    }

    #[test]
    fn grouped_short_triangles_are_the_whole_sets() {
        let max_edge = 0.004;
        let plane = ViewProjection::Plane {
            u: Vector3::x(),
            v: Vector3::y(),
        };
        // Blobs 3.5 cm apart (gaps of about 9 mm: over two cells of the 4 mm gap, so separate groups, and
        // near enough that hull slivers' circles reach the neighbours), 2.65 cm apart (gaps below
        // the edge: one group), and the same seen from a viewpoint (spherical images).
        for (spacing, seed) in [(0.035, 1), (0.036, 2), (0.0265, 3)] {
            let pts = blobs(spacing, seed);
            let whole = canonical(filter_long_edges(&pts, &triangulate(&pts, &plane), max_edge));
            assert_eq!(
                canonical(short_triangles(&pts, &plane, max_edge)),
                whole,
                "spacing {spacing}"
            );
            let images: Vec<_> = pts.iter().map(|p| image_of(&plane, p)).collect();
            let gap = image_gap(&pts, &images, &plane, max_edge).unwrap();
            let cells = ImageCells::new(&images, gap).unwrap();
            if spacing < 0.028 {
                assert_eq!(cells.n_groups, 1);
            } else {
                assert_eq!(cells.n_groups, 6, "spacing {spacing}");
                // The per-group triangulations hold short triangles the whole set has not.
                let mut per_group = 0;
                for g in 0..6u32 {
                    let idx: Vec<usize> = (0..pts.len())
                        .filter(|&i| cells.group_of_cell[cells.cell_of_point[i] as usize] == g)
                        .collect();
                    per_group +=
                        filter_long_edges(&pts, &triangulate_indices(&pts, &idx, &plane), max_edge).len();
                }
                assert!(
                    per_group > whole.len(),
                    "no sliver was dropped: {per_group} vs {}",
                    whole.len()
                );
            }
            let viewpoint = Point3::new(0.03, 0.02, 0.5);
            let spherical = view_projection(&pts, Some(viewpoint), Some(Vector3::z()));
            assert!(matches!(spherical, ViewProjection::Spherical { .. }));
            let whole = canonical(filter_long_edges(&pts, &triangulate(&pts, &spherical), max_edge));
            assert_eq!(
                canonical(short_triangles(&pts, &spherical, max_edge)),
                whole,
                "spacing {spacing}"
            );
        }
        // Nothing to triangulate, or nothing short.
        assert!(short_triangles(&[], &plane, max_edge).is_empty());
        let nan = [Point3::new(f64::NAN, 0.0, 0.0); 4];
        assert!(short_triangles(&nan, &plane, max_edge).is_empty());
        let pts = blobs(0.03, 4);
        assert!(short_triangles(&pts, &plane, 0.0).is_empty());
        assert!(short_triangles(&pts, &plane, f64::NAN).is_empty());
    }

    #[test]
    fn image_gap_bounds_the_3d_distance() {
        // Any two points whose images are a gap apart are farther apart than the edge: from a
        // distant viewpoint, and from a near one that sees the points at steep elevations.
        use rand::{Rng, SeedableRng};
        let mut checked = 0;
        for (viewpoint, seed) in [
            (Point3::new(0.1, -0.4, 0.9), 9),
            (Point3::new(0.0, -0.1, 0.45), 10),
        ] {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let pts: Vec<Point3> = (0..400)
                .map(|_| {
                    Point3::new(
                        rng.random_range(-0.4..0.4),
                        rng.random_range(-0.3..0.5),
                        rng.random_range(0.0..0.3),
                    )
                })
                .collect();
            let projection = view_projection(&pts, Some(viewpoint), Some(Vector3::z()));
            let images: Vec<_> = pts.iter().map(|p| image_of(&projection, p)).collect();
            for edge in [0.005, 0.02, 0.1] {
                let Some(gap) = image_gap(&pts, &images, &projection, edge) else {
                    continue;
                };
                checked += 1;
                let mut closest = f64::INFINITY;
                for i in 0..pts.len() {
                    for j in 0..i {
                        let (a, b) = (images[i].unwrap(), images[j].unwrap());
                        if (a[0] - b[0]).hypot(a[1] - b[1]) >= gap {
                            closest = closest.min((pts[i] - pts[j]).norm());
                        }
                    }
                }
                assert!(
                    closest > edge,
                    "edge {edge}: a pair a gap apart is {closest} m apart"
                );
            }
        }
        assert!(checked >= 4, "only {checked} cases had a gap");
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
