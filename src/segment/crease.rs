//! Touching objects split where the surface folds (issue 25, item 3).
//!
//! The paper separates objects at the mesh's long edges: a depth jump between two objects is a
//! triangle longer than `max_edge_m` in 3D, and what stays connected is one object. Two objects
//! that touch leave no jump where they touch: a box standing on a box, a box pushed against a
//! taller one, two cans side by side. Their seen surfaces meet in a **concave fold**, which the
//! surface of a single convex object (a box, a cylinder, a bottle) never has: on its own, such an
//! object folds only convexly (its edges) or not at all.
//!
//! The criterion is a normal-based one on the mesh. With the normals turned toward the sensor
//! (the smoothing's plane fits, `cloud::smooth`), two surface points `a`, `b` of a convex surface
//! each lie behind the other's tangent plane, `(b − a) · n_a ≤ 0` and `(a − b) · n_b ≤ 0`; at a
//! concave fold both lie in front, and where a face is seen behind the edge of another (the
//! fold's own face hidden, e.g. the side of a box standing on a larger box) one does. A pair
//! **folds** when its normals are more than `crease_angle_rad` apart and one of the two lies more
//! than `crease_depth_m` in front of the other's tangent plane. A point is a **fold point** when
//! two points of its closed 1-ring in the mesh (the point and its neighbours) fold. An object
//! whose mesh, without the triangles at fold points, falls apart into two or more pieces of at
//! least `10 × min_object_points` points each (the size below which the segmentation treats a
//! component as a fragment of its neighbour) is split: each such piece is an object, and every
//! other point of the object (the fold's own band, small pieces, the parts the earlier merges
//! joined to it) goes with the piece of the nearest point in 3D.
//!
//! Why the 1-ring and why 45°. The normals come from the smoothing's plane fits (radius 8 mm,
//! weighted like a Gaussian of 4 mm), which keep a fold sharp but turn the normals of the points
//! within 2–4 mm of it part of the way: across a right-angle fold (a box on a box, a face
//! against a face) the 90° turn is spread over two or three mesh edges, none of which need turn
//! by more than 30°, so a test on single edges misses folds (found on the synthetic scans of
//! tests/crease.rs). The 1-ring spans two edges (8–14 mm at 4 mm voxels), wider than that band:
//! the ring of a point in it holds both faces, whose normals differ by the fold's full turn. A
//! plane's normal, fitted to the 10–12 voxels within 8 mm with the Kinect's depth noise (1.5 mm at
//! 1 m, Khoshelham and Oude Elberink, Sensors 12(2), 2012) or a laser's (1 mm), scatters by about
//! 10° (σ of the fitted slope ≈ 0.12 σ_z per mm with these weights), so two normals differ by
//! about 15°: 45° is three of those and half the turn of a right-angle fold. Smooth surfaces turn
//! less over a ring: a cylinder of 3 cm radius by about 25° over 13 mm (and convexly), a concave
//! bowl of 5 cm radius by 15°. Noise beyond 45° is scattered, and a split needs a closed line of
//! fold points between two large pieces, so one object stays one.
//!
//! Why 3 mm in front. The sign of `(b − a) · n_a` is noise for points near a convex edge (a
//! point on the edge and one a voxel below it, 1–1.5 mm of depth noise each): without a margin
//! the convex edges of a single box fold along their whole length (found on the synthetic scans
//! of tests/crease.rs, the top of a box cut from its front). 3 mm is twice the Kinect's random
//! depth error at 1 m (1.5 mm, the source above) and three times a laser's; across a fold the
//! points of a ring lie 4–14 mm apart, so those beyond a voxel from the fold lie 3–10 mm in front
//! of each other's planes.
//!
//! What it does not split: touching objects whose seen faces continue each other without a fold
//! (two boxes side by side with their fronts and tops flush) — a 2.5D view holds no geometric
//! cue there. The rule needs the sensor's viewpoint: without one the side of a surface the sensor
//! saw is not known (a vertical face has no up side), and the mesh was not triangulated in the
//! sensor's view.

use crate::cloud::normals::PointIndex;
use crate::math::{Point3, Vector3};
use crate::segment::connected_components;
use rayon::prelude::*;

/// True when `n` is a unit normal (the smoothing's fits are; a zero normal is undefined).
#[inline]
fn defined(n: &Vector3) -> bool {
    (n.norm_squared() - 1.0).abs() < 1e-3
}

/// True when the surface points `pa` (unit normal `na`) and `pb` (`nb`), normals turned toward
/// the sensor, meet in a fold that is not convex: their normals differ by more than the angle
/// whose cosine is `cos_max`, and one of them lies more than `depth_m` in front of the other's
/// tangent plane (on a convex surface each lies behind the other's). At a concave fold both lie
/// in front; where a face is seen behind the edge of another (the fold's own face hidden), one.
#[inline]
fn non_convex_fold(pa: &Point3, na: &Vector3, pb: &Point3, nb: &Vector3, cos_max: f64, depth_m: f64) -> bool {
    let d = pb - pa;
    defined(na) && defined(nb) && na.dot(nb) < cos_max && (d.dot(na) > depth_m || -d.dot(nb) > depth_m)
}

/// The fold points of the mesh: points `p` of which two points of the closed 1-ring (`p` and its
/// mesh neighbours) meet in a fold that is not convex ([`non_convex_fold`], angle cosine
/// `cos_max`, in front by `depth_m`). The ring spans two edges (8–14 mm at 4 mm voxels), wider than the band over which
/// the smoothing's fits turn the normals across a fold, so the ring of a point in that band holds
/// both faces. Only points with an edge that turns by more than half the angle can be fold points
/// (the turn of a pair is at most the sum of its two turns through `p`), so only those rings are
/// built. `false` for points in no triangle.
fn fold_points(
    points: &[Point3],
    normals: &[Vector3],
    triangles: &[[usize; 3]],
    cos_max: f64,
    depth_m: f64,
) -> Vec<bool> {
    let n = points.len();
    let cos_half = ((cos_max.clamp(-1.0, 1.0).acos()) / 2.0).cos();
    let turns = |a: usize, b: usize| normals[a].dot(&normals[b]) < cos_half;
    let turning: Vec<bool> = triangles
        .par_iter()
        .with_min_len(8192)
        .map(|t| turns(t[0], t[1]) || turns(t[1], t[2]) || turns(t[2], t[0]))
        .collect();
    // Suspects: vertices of an edge that turns by more than half the angle.
    let mut slot = vec![u32::MAX; n];
    let mut suspects: Vec<usize> = Vec::new();
    for (t, _) in triangles.iter().zip(&turning).filter(|(_, f)| **f) {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if turns(a, b) {
                for v in [a, b] {
                    if slot[v] == u32::MAX {
                        slot[v] = suspects.len() as u32;
                        suspects.push(v);
                    }
                }
            }
        }
    }
    let mut fold = vec![false; n];
    if suspects.is_empty() {
        return fold;
    }
    // The suspects' rings (with repeats), counted then filled.
    let mut start = vec![0u32; suspects.len() + 1];
    for t in triangles {
        for &v in t {
            if slot[v] != u32::MAX {
                start[slot[v] as usize + 1] += 2;
            }
        }
    }
    for s in 1..start.len() {
        start[s] += start[s - 1];
    }
    let mut fill = start.clone();
    let mut ring = vec![0u32; start[suspects.len()] as usize];
    for t in triangles {
        for k in 0..3 {
            let s = slot[t[k]];
            if s != u32::MAX {
                let f = &mut fill[s as usize];
                ring[*f as usize] = t[(k + 1) % 3] as u32;
                ring[*f as usize + 1] = t[(k + 2) % 3] as u32;
                *f += 2;
            }
        }
    }
    let flagged: Vec<bool> = suspects
        .par_iter()
        .enumerate()
        .map(|(s, &p)| {
            let mut r: Vec<usize> = ring[start[s] as usize..start[s + 1] as usize]
                .iter()
                .map(|&q| q as usize)
                .collect();
            r.push(p);
            r.sort_unstable();
            r.dedup();
            r.iter().enumerate().any(|(k, &a)| {
                r[k + 1..].iter().any(|&b| {
                    non_convex_fold(&points[a], &normals[a], &points[b], &normals[b], cos_max, depth_m)
                })
            })
        })
        .collect();
    for (&p, f) in suspects.iter().zip(flagged) {
        fold[p] = f;
    }
    fold
}

/// The normals of `points` turned toward `viewpoint` (a normal is a line; its side is where the
/// sensor saw the surface from).
pub(crate) fn toward_viewpoint(points: &[Point3], normals: &[Vector3], viewpoint: &Point3) -> Vec<Vector3> {
    points
        .par_iter()
        .zip(normals.par_iter())
        .with_min_len(8192)
        .map(|(p, n)| if n.dot(&(viewpoint - p)) < 0.0 { -n } else { *n })
        .collect()
}

/// The fold rule's values: the smallest piece an object is split into (points), the angle
/// between two normals beyond which a pair can fold (radians) and how far in front of the
/// other's tangent plane one of them must lie (metres); see the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FoldRule {
    /// Fewest points of a piece that becomes an object.
    pub(crate) min_piece: usize,
    /// `crease_angle_rad`; outside (0, π) the rule is off.
    pub(crate) angle_rad: f64,
    /// `crease_depth_m`.
    pub(crate) depth_m: f64,
}

/// `objects` with every object split at its concave folds (see the module docs).
///
/// `points` and `normals` (unit, toward the sensor) are the segmented points; `triangles` the
/// mesh (short triangles, indices into `points`); `mesh_of[i]` the mesh component of point `i`
/// (`u32::MAX`: in none); `objects` lists of point indices, each a union of mesh components and
/// points of none. A piece is a connected set of the mesh without its fold triangles; a mesh
/// component whose pieces of at least `rule.min_piece` points number two or more has folds, and an
/// object holding such a component is split into those pieces, its other points going with the
/// piece of the nearest point. `rule.angle_rad` outside (0, π) returns `objects` unchanged.
/// Each object of the result is ascending; the objects are ordered by their smallest index.
pub(crate) fn split_at_folds(
    points: &[Point3],
    normals: &[Vector3],
    triangles: &[[usize; 3]],
    mesh_of: &[u32],
    objects: Vec<Vec<usize>>,
    rule: FoldRule,
) -> Vec<Vec<usize>> {
    let FoldRule {
        min_piece,
        angle_rad: crease_angle_rad,
        depth_m: crease_depth_m,
    } = rule;
    if !(crease_angle_rad > 0.0 && crease_angle_rad < std::f64::consts::PI) || normals.len() != points.len() {
        return objects;
    }
    let fold = fold_points(points, normals, triangles, crease_angle_rad.cos(), crease_depth_m);
    // Only mesh components with a fold point can fall apart.
    let n_mesh = mesh_of
        .iter()
        .filter(|&&m| m != u32::MAX)
        .max()
        .map_or(0, |&m| m as usize + 1);
    let mut folded = vec![false; n_mesh];
    for (i, _) in fold.iter().enumerate().filter(|(_, f)| **f) {
        if let Some(&m) = mesh_of.get(i).filter(|&&m| m != u32::MAX) {
            folded[m as usize] = true;
        }
    }
    if !folded.iter().any(|&f| f) {
        return objects;
    }
    let in_folded = |i: usize| {
        mesh_of
            .get(i)
            .is_some_and(|&m| m != u32::MAX && folded[m as usize])
    };
    let flat: Vec<[usize; 3]> = triangles
        .iter()
        .filter(|t| in_folded(t[0]) && !t.iter().any(|&v| fold[v]))
        .copied()
        .collect();
    // The large pieces of the folded mesh components, and how many each component has.
    let pieces: Vec<Vec<usize>> = connected_components(points.len(), &flat)
        .into_iter()
        .filter(|p| p.len() >= min_piece.max(1))
        .collect();
    let mut large = vec![0usize; n_mesh];
    for p in &pieces {
        large[mesh_of[p[0]] as usize] += 1;
    }
    let mut piece_of = vec![u32::MAX; points.len()];
    for (k, p) in pieces.iter().enumerate() {
        if large[mesh_of[p[0]] as usize] >= 2 {
            for &i in p {
                piece_of[i] = k as u32;
            }
        }
    }
    let mut out: Vec<Vec<usize>> = Vec::with_capacity(objects.len());
    for object in objects {
        let mut seeds: Vec<u32> = object
            .iter()
            .map(|&i| piece_of[i])
            .filter(|&k| k != u32::MAX)
            .collect();
        seeds.sort_unstable();
        seeds.dedup();
        if seeds.len() < 2 {
            out.push(object);
            continue;
        }
        out.extend(split_object(points, &object, &piece_of, &seeds));
    }
    for o in &mut out {
        o.sort_unstable();
    }
    out.sort_unstable_by_key(|o| o[0]);
    out
}

/// `object` split into one part per piece of `seeds`: the points of a piece (`piece_of`) are its
/// part, every other point joins the part of its nearest piece point in 3D (ties: the first
/// found). Parts in the order of `seeds`.
fn split_object(points: &[Point3], object: &[usize], piece_of: &[u32], seeds: &[u32]) -> Vec<Vec<usize>> {
    let seed_points: Vec<usize> = object
        .iter()
        .copied()
        .filter(|&i| piece_of[i] != u32::MAX)
        .collect();
    let part_of = |k: u32| seeds.binary_search(&k).unwrap_or(0);
    let mut parts: Vec<Vec<usize>> = vec![Vec::new(); seeds.len()];
    let gathered: Vec<Point3> = crate::cloud::point_cloud::gather(points, &seed_points);
    let index = PointIndex::new(&gathered).ok();
    for &i in object {
        let k = if piece_of[i] != u32::MAX {
            piece_of[i]
        } else {
            match index
                .as_ref()
                .and_then(|ix| ix.nearest_within_radius(&points[i], f64::INFINITY))
            {
                Some((j, _)) => piece_of[seed_points[j]],
                None => seeds[0],
            }
        };
        parts[part_of(k)].push(i);
    }
    parts.retain(|p| !p.is_empty());
    parts
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default `crease_depth_m`.
    const D: f64 = 0.003;

    fn rule(min_piece: usize, angle_rad: f64) -> FoldRule {
        FoldRule {
            min_piece,
            angle_rad,
            depth_m: D,
        }
    }

    #[test]
    fn convex_folds_are_told_from_concave_and_hidden_ones() {
        let cos45 = 45f64.to_radians().cos();
        let up = Vector3::z();
        let front = -Vector3::y();
        // The top of a lower box (normal up) in front of a face rising behind it (normal toward
        // the sensor at -y): concave, both ways round.
        let a = Point3::new(0.0, -0.004, 0.1);
        let b = Point3::new(0.0, 0.0, 0.104);
        assert!(non_convex_fold(&a, &up, &b, &front, cos45, D));
        assert!(non_convex_fold(&b, &front, &a, &up, cos45, D));
        // A box's own edge: its front face below its top: convex.
        let c = Point3::new(0.0, -0.004, 0.096);
        let d = Point3::new(0.0, 0.0, 0.1);
        assert!(!non_convex_fold(&c, &front, &d, &up, cos45, D));
        assert!(!non_convex_fold(&d, &up, &c, &front, cos45, D));
        // A front face's edge above a top seen behind it (the fold's face hidden): not convex.
        let e = Point3::new(0.0, -0.02, 0.105);
        let f = Point3::new(0.004, -0.016, 0.1);
        assert!(non_convex_fold(&e, &front, &f, &up, cos45, D));
        // A turn of 40° is below the angle; undefined normals never fold.
        let tilted = (up + front * 40f64.to_radians().tan()).normalize();
        assert!(!non_convex_fold(&a, &up, &b, &tilted, cos45, D));
        assert!(!non_convex_fold(&a, &Vector3::zeros(), &b, &front, cos45, D));
    }

    /// An L of two strips meeting at a right angle along x: the floor z = 0, y in [-0.1, 0], and
    /// the wall y = 0, z in (0, 0.1], every 4 mm, triangulated row by row; normals toward a sensor
    /// at (0, -1, 1) (concave) or, negated, toward one inside the corner's back (convex).
    fn concave_l() -> (Vec<Point3>, Vec<Vector3>, Vec<[usize; 3]>) {
        let (nx, ny) = (20usize, 25usize);
        let mut pts = Vec::new();
        let mut nrm = Vec::new();
        for r in 0..2 * ny + 1 {
            for i in 0..nx {
                let x = i as f64 * 0.004;
                if r <= ny {
                    pts.push(Point3::new(x, -0.1 + r as f64 * 0.004, 0.0));
                    nrm.push(Vector3::z());
                } else {
                    pts.push(Point3::new(x, 0.0, (r - ny) as f64 * 0.004));
                    nrm.push(-Vector3::y());
                }
            }
        }
        let mut tris = Vec::new();
        for r in 0..2 * ny {
            for i in 0..nx - 1 {
                let (p, q) = (r * nx + i, (r + 1) * nx + i);
                tris.push([p, p + 1, q]);
                tris.push([p + 1, q + 1, q]);
            }
        }
        (pts, nrm, tris)
    }

    #[test]
    fn a_concave_l_splits_into_its_two_strips_and_a_convex_one_does_not() {
        let (pts, nrm, tris) = concave_l();
        let angle = 45f64.to_radians();
        let all: Vec<usize> = (0..pts.len()).collect();
        let mesh_of = vec![0u32; pts.len()];
        let split = split_at_folds(&pts, &nrm, &tris, &mesh_of, vec![all.clone()], rule(100, angle));
        assert_eq!(split.len(), 2);
        // Every floor point on one side, every wall point on the other (the corner row, z = 0
        // and y = 0, counts as floor).
        for part in &split {
            let walls = part.iter().filter(|&&i| pts[i].z > 0.0).count();
            assert!(walls == 0 || walls == part.len(), "{walls} of {}", part.len());
        }
        assert_eq!(split.iter().map(Vec::len).sum::<usize>(), pts.len());
        // The same L seen from the other side (normals flipped): a convex edge, one object.
        let flipped: Vec<Vector3> = nrm.iter().map(|n| -n).collect();
        let one = split_at_folds(
            &pts,
            &flipped,
            &tris,
            &mesh_of,
            vec![all.clone()],
            rule(100, angle),
        );
        assert_eq!(one, vec![all.clone()]);
        // Pieces smaller than the minimum, or the rule off: one object.
        assert_eq!(
            split_at_folds(&pts, &nrm, &tris, &mesh_of, vec![all.clone()], rule(600, angle)),
            vec![all.clone()]
        );
        assert_eq!(
            split_at_folds(
                &pts,
                &nrm,
                &tris,
                &mesh_of,
                vec![all.clone()],
                rule(100, std::f64::consts::PI)
            ),
            vec![all]
        );
    }

    #[test]
    fn fold_points_are_the_band_along_the_fold() {
        let (pts, nrm, tris) = concave_l();
        let fold = fold_points(&pts, &nrm, &tris, 45f64.to_radians().cos(), D);
        for (i, p) in pts.iter().enumerate() {
            // The corner row and the wall row above it: their rings hold both faces.
            let near = p.y > -0.001 && p.z < 0.0041;
            assert_eq!(fold[i], near, "{p:?}");
        }
    }

    #[test]
    fn normals_turn_toward_the_viewpoint() {
        let p = [Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 0.0, 0.0)];
        let n = [-Vector3::z(), Vector3::z()];
        let t = toward_viewpoint(&p, &n, &Point3::new(0.0, 0.0, 1.0));
        assert_eq!(t, vec![Vector3::z(), Vector3::z()]);
    }
}
