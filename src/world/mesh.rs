//! Triangle meshes for the curved objects (revolved bottles, superellipsoid bags), generated from
//! the shape parameters and written inline into the MJCF.

use crate::math::Point3;

/// A closed triangle mesh (counter-clockwise faces seen from outside), metres, object frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct TriMesh {
    /// Vertices.
    pub vertices: Vec<Point3>,
    /// Faces as vertex index triples.
    pub faces: Vec<[u32; 3]>,
}

impl TriMesh {
    /// The MJCF `vertex` attribute (space-separated coordinates).
    pub(crate) fn vertex_attr(&self) -> String {
        let mut s = String::with_capacity(self.vertices.len() * 30);
        for v in &self.vertices {
            s.push_str(&format!("{:.6} {:.6} {:.6} ", v.x, v.y, v.z));
        }
        s.trim_end().to_string()
    }

    /// The MJCF `face` attribute.
    pub(crate) fn face_attr(&self) -> String {
        self.faces
            .iter()
            .map(|f| format!("{} {} {}", f[0], f[1], f[2]))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// One closed convex frustum between two rings of a revolved profile (z0 < z1), `segments` around.
pub(crate) fn frustum(z0: f64, r0: f64, z1: f64, r1: f64, segments: usize) -> TriMesh {
    let n = segments.max(3);
    let mut vertices = Vec::with_capacity(2 * n + 2);
    for (z, r) in [(z0, r0), (z1, r1)] {
        for i in 0..n {
            let t = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
            vertices.push(Point3::new(r * t.cos(), r * t.sin(), z));
        }
    }
    vertices.push(Point3::new(0.0, 0.0, z0));
    vertices.push(Point3::new(0.0, 0.0, z1));
    let (bottom, top) = ((2 * n) as u32, (2 * n + 1) as u32);
    let mut faces = Vec::with_capacity(4 * n);
    for i in 0..n {
        let j = (i + 1) % n;
        let (a, b, c, d) = (i as u32, j as u32, (n + j) as u32, (n + i) as u32);
        faces.push([a, b, c]);
        faces.push([a, c, d]);
        faces.push([bottom, b, a]);
        faces.push([top, d, c]);
    }
    TriMesh { vertices, faces }
}

/// The convex frusta of a revolved profile, bottom to top.
pub(crate) fn revolved_frusta(profile: &[[f64; 2]], segments: usize) -> Vec<TriMesh> {
    profile
        .windows(2)
        .map(|w| frustum(w[0][0], w[0][1], w[1][0], w[1][1], segments))
        .collect()
}

/// A superellipsoid with full extents `size` and exponent `e`, bottom at z = 0, as a UV sphere
/// with `nu` segments around and `nv` rings.
pub(crate) fn superellipsoid(size: [f64; 3], e: f64, nu: usize, nv: usize) -> TriMesh {
    let (a, b, c) = (size[0] / 2.0, size[1] / 2.0, size[2] / 2.0);
    let p = 2.0 / e;
    let sp = |v: f64, k: f64| v.signum() * v.abs().powf(k);
    let mut vertices = vec![Point3::new(0.0, 0.0, 0.0)];
    for j in 1..nv {
        let v = -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * j as f64 / nv as f64;
        for i in 0..nu {
            let u = 2.0 * std::f64::consts::PI * i as f64 / nu as f64;
            let x = a * sp(v.cos(), p) * sp(u.cos(), p);
            let y = b * sp(v.cos(), p) * sp(u.sin(), p);
            let z = c * sp(v.sin(), p) + c;
            vertices.push(Point3::new(x, y, z));
        }
    }
    vertices.push(Point3::new(0.0, 0.0, 2.0 * c));
    let top = (vertices.len() - 1) as u32;
    let ring = |j: usize, i: usize| (1 + (j - 1) * nu + i % nu) as u32;
    let mut faces = Vec::new();
    for i in 0..nu {
        faces.push([0, ring(1, i + 1), ring(1, i)]);
        faces.push([top, ring(nv - 1, i), ring(nv - 1, i + 1)]);
    }
    for j in 1..nv - 1 {
        for i in 0..nu {
            faces.push([ring(j, i), ring(j, i + 1), ring(j + 1, i + 1)]);
            faces.push([ring(j, i), ring(j + 1, i + 1), ring(j + 1, i)]);
        }
    }
    TriMesh { vertices, faces }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Volume by the divergence theorem: positive for outward (counter-clockwise) faces.
    fn volume(m: &TriMesh) -> f64 {
        m.faces
            .iter()
            .map(|f| {
                let (a, b, c) = (
                    m.vertices[f[0] as usize],
                    m.vertices[f[1] as usize],
                    m.vertices[f[2] as usize],
                );
                a.coords.dot(&b.coords.cross(&c.coords)) / 6.0
            })
            .sum()
    }

    #[test]
    fn frustum_volume_matches_formula() {
        let m = frustum(0.0, 0.03, 0.1, 0.02, 256);
        let exact = std::f64::consts::PI * 0.1 / 3.0 * (0.03f64.powi(2) + 0.03 * 0.02 + 0.02f64.powi(2));
        assert!(
            (volume(&m) - exact).abs() / exact < 1e-3,
            "{} vs {exact}",
            volume(&m)
        );
    }

    #[test]
    fn superellipsoid_with_exponent_two_is_an_ellipsoid() {
        let m = superellipsoid([0.1, 0.06, 0.12], 2.0, 128, 64);
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.05 * 0.03 * 0.06;
        assert!(
            (volume(&m) - exact).abs() / exact < 2e-3,
            "{} vs {exact}",
            volume(&m)
        );
        let zmax = m.vertices.iter().map(|v| v.z).fold(0.0, f64::max);
        assert!((zmax - 0.12).abs() < 1e-12);
    }
}
