//! The checks of a mesh read from a file, and the two repairs they make (both stated in
//! [`Repairs`] and in `graspsim object show`):
//!
//! * refused (an error naming the file): no triangles, a non-finite vertex or texture
//!   coordinate, a face naming a missing vertex, an open surface (an edge that belongs to an odd
//!   number of triangles: a hole or a dangling fin), an enclosed volume of zero;
//! * repaired: triangles of zero area (two corners at one position, or three in a line) are
//!   dropped, and a surface whose triangles all turn inward (negative enclosed volume) has every
//!   triangle's winding reversed;
//! * kept as they are: edges where four, six, ... triangles meet (two sheets touching along an
//!   edge, as scanned and decimated meshes have); the surface is still closed, so its volume and
//!   inside are defined. They are counted in [`Repairs::shared_edges`].
//!
//! Vertices are welded by exact position (the same coordinates bit for bit), so texture seams,
//! where an OBJ repeats a position with another texture coordinate, do not open the surface.

use super::RawMesh;
use crate::error::{Error, Result};
use crate::math::Point3;
use std::collections::HashMap;
use std::path::Path;

/// What the checks repaired or kept, per mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Repairs {
    /// Triangles of zero area dropped.
    pub degenerate_faces_dropped: usize,
    /// Whether every triangle's winding was reversed (the surface faced inward).
    pub winding_reversed: bool,
    /// Edges shared by four or more triangles (kept: the surface stays closed).
    pub shared_edges: usize,
}

/// A checked mesh: the triangles kept (into the raw positions), the welded solid (triangles into
/// the welded positions, `weld_positions[w]` = a raw position index of welded vertex `w`).
#[derive(Debug, Clone, PartialEq)]
pub struct Checked {
    /// Triangles kept, outward, into the raw positions.
    pub faces: Vec<[u32; 3]>,
    /// The same triangles into the welded vertices.
    pub solid_faces: Vec<[u32; 3]>,
    /// For each welded vertex, one raw position index.
    pub weld_positions: Vec<u32>,
    /// What was repaired.
    pub repairs: Repairs,
}

/// Volume enclosed by outward triangles (divergence theorem), m³ for metres; negative when they
/// face inward.
pub fn signed_volume(v: &[Point3], faces: &[[u32; 3]]) -> f64 {
    faces
        .iter()
        .map(|f| {
            let (a, b, c) = (v[f[0] as usize], v[f[1] as usize], v[f[2] as usize]);
            a.coords.dot(&b.coords.cross(&c.coords)) / 6.0
        })
        .sum()
}

/// Checks `raw` (read from `path`) as described in the module docs.
///
/// # Errors
/// [`Error::Invalid`] naming `path`, the offending element and what was expected.
pub fn check_mesh(path: &Path, raw: &RawMesh) -> Result<Checked> {
    if raw.faces.is_empty() || raw.positions.is_empty() {
        return Err(Error::invalid(
            path,
            "mesh",
            format!(
                "a closed triangle mesh, found {} vertices and {} faces",
                raw.positions.len(),
                raw.faces.len()
            ),
        ));
    }
    if let Some(i) = raw
        .positions
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))
    {
        return Err(Error::invalid(
            path,
            format!("vertex {}", i + 1),
            format!("finite coordinates, found {:?}", raw.positions[i]),
        ));
    }
    if let Some(i) = raw
        .texcoords
        .iter()
        .position(|t| !t.iter().all(|c| c.is_finite()))
    {
        return Err(Error::invalid(
            path,
            format!("texture coordinate {}", i + 1),
            format!("finite values, found {:?}", raw.texcoords[i]),
        ));
    }
    let n = raw.positions.len();
    if let Some((k, f)) = raw
        .faces
        .iter()
        .enumerate()
        .find(|(_, f)| f.iter().any(|&i| i as usize >= n))
    {
        return Err(Error::invalid(
            path,
            format!("face {}", k + 1),
            format!(
                "vertex indices 1..={n} (the file has {n} vertices), found {:?}",
                f.map(|i| i as u64 + 1)
            ),
        ));
    }
    // Weld by exact position.
    let mut by_bits: HashMap<[u64; 3], u32> = HashMap::new();
    let mut weld_positions = Vec::new();
    let weld: Vec<u32> = raw
        .positions
        .iter()
        .enumerate()
        .map(|(i, p)| {
            *by_bits.entry(p.map(f64::to_bits)).or_insert_with(|| {
                weld_positions.push(i as u32);
                (weld_positions.len() - 1) as u32
            })
        })
        .collect();
    let welded: Vec<Point3> = weld_positions
        .iter()
        .map(|&i| Point3::from(raw.positions[i as usize]))
        .collect();
    let mut repairs = Repairs::default();
    let mut faces = Vec::with_capacity(raw.faces.len());
    let mut solid_faces = Vec::with_capacity(raw.faces.len());
    for f in &raw.faces {
        let w = f.map(|i| weld[i as usize]);
        let (a, b, c) = (
            welded[w[0] as usize],
            welded[w[1] as usize],
            welded[w[2] as usize],
        );
        if w[0] == w[1]
            || w[1] == w[2]
            || w[0] == w[2]
            || (b - a).cross(&(c - a)) == nalgebra::Vector3::zeros()
        {
            repairs.degenerate_faces_dropped += 1;
            continue;
        }
        faces.push(*f);
        solid_faces.push(w);
    }
    if solid_faces.is_empty() {
        return Err(Error::invalid(
            path,
            "mesh",
            "triangles of non-zero area, found none",
        ));
    }
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    for f in &solid_faces {
        for (a, b) in [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])] {
            *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    let open = edges.values().filter(|&&c| c % 2 == 1).count();
    if open > 0 {
        return Err(Error::invalid(
            path,
            "mesh",
            format!(
                "a closed surface (every edge shared by an even number of triangles), found {open} of {} edges \
                 on an odd number (holes or loose triangles)",
                edges.len()
            ),
        ));
    }
    repairs.shared_edges = edges.values().filter(|&&c| c > 2).count();
    let volume = signed_volume(&welded, &solid_faces);
    let (lo, hi) = welded
        .iter()
        .fold((welded[0].coords, welded[0].coords), |(lo, hi), p| {
            (lo.inf(&p.coords), hi.sup(&p.coords))
        });
    let box_volume = (hi - lo).iter().product::<f64>();
    if !(volume.abs() > 1e-9 * box_volume && volume.abs() > 0.0) {
        return Err(Error::invalid(
            path,
            "mesh",
            format!(
                "a surface enclosing a volume, found an enclosed volume of {volume:e} (flat or self-cancelling)"
            ),
        ));
    }
    if volume < 0.0 {
        repairs.winding_reversed = true;
        for f in faces.iter_mut().chain(solid_faces.iter_mut()) {
            f.swap(1, 2);
        }
    }
    Ok(Checked {
        faces,
        solid_faces,
        weld_positions,
        repairs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit tetrahedron, outward.
    fn tetra() -> RawMesh {
        RawMesh {
            positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            faces: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
            ..Default::default()
        }
    }

    fn err(raw: &RawMesh) -> String {
        check_mesh(Path::new("m.obj"), raw).unwrap_err().to_string()
    }

    #[test]
    fn a_closed_tetrahedron_passes_unrepaired() {
        let c = check_mesh(Path::new("m.obj"), &tetra()).unwrap();
        assert_eq!(c.repairs, Repairs::default());
        let v: Vec<Point3> = tetra().positions.iter().map(|p| Point3::from(*p)).collect();
        assert!((signed_volume(&v, &c.solid_faces) - 1.0 / 6.0).abs() < 1e-12);
    }

    #[test]
    fn inward_winding_is_reversed_and_zero_area_faces_dropped() {
        let mut raw = tetra();
        for f in &mut raw.faces {
            f.swap(1, 2);
        }
        raw.faces.push([0, 0, 1]);
        let c = check_mesh(Path::new("m.obj"), &raw).unwrap();
        assert!(c.repairs.winding_reversed);
        assert_eq!(c.repairs.degenerate_faces_dropped, 1);
        assert_eq!(c.faces.len(), 4);
        let v: Vec<Point3> = raw.positions.iter().map(|p| Point3::from(*p)).collect();
        assert!(signed_volume(&v, &c.solid_faces) > 0.0);
    }

    #[test]
    fn bad_meshes_are_refused_naming_file_and_element() {
        assert!(err(&RawMesh::default()).contains("m.obj"));
        let mut nan = tetra();
        nan.positions[2][1] = f64::NAN;
        assert!(err(&nan).contains("vertex 3"), "{}", err(&nan));
        let mut missing = tetra();
        missing.faces[1] = [0, 1, 9];
        assert!(err(&missing).contains("face 2"), "{}", err(&missing));
        let mut open = tetra();
        open.faces.pop();
        assert!(err(&open).contains("closed surface"), "{}", err(&open));
    }

    #[test]
    fn seams_are_welded_and_shared_edges_kept() {
        // The tetrahedron with vertex 3 repeated (a texture seam): still closed.
        let mut raw = tetra();
        raw.positions.push([0.0, 0.0, 1.0]);
        raw.faces[3] = [1, 2, 4];
        let c = check_mesh(Path::new("m.obj"), &raw).unwrap();
        assert_eq!(c.weld_positions.len(), 4);
        // Two tetrahedra sharing the edge 0-3 (four triangles on it): closed, counted.
        let mut two = tetra();
        two.positions.extend([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]);
        two.faces.extend([[0, 5, 4], [0, 4, 3], [0, 3, 5], [4, 5, 3]]);
        let c = check_mesh(Path::new("m.obj"), &two).unwrap();
        assert_eq!(c.repairs.shared_edges, 1);
    }
}
