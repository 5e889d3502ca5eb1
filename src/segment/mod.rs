//! Stage 2 of the planner: range image segmentation (paper, Section 4).
//!
//! [`segment`] removes the supporting table, triangulates the remaining points in the sensor's
//! view ([`delaunay`]), drops triangles with long 3D edges (depth jumps between objects) and
//! returns each connected set of triangles ([`components`]) as one object. One step goes beyond
//! the paper: small components (fewer than ten times `min_object_points`) that come within
//! `max_edge_m` of another component in 3D are joined to it, because a face seen at a grazing
//! angle is compressed in the image and its image-space triangles can be too long in 3D even
//! though its points are close to the rest of its object.
//!
//! The table: the paper's laser could not see the blue table, and its system knew the table plane
//! from calibration; the simulation likewise knows its table (z = 0 in the world frame) and passes
//! it as [`TableModel::Known`]. Clouds that see the table (stereo, real scans) use
//! [`TableModel::Detect`]: RANSAC finds the dominant plane ([`plane`]), which is accepted as the
//! table only when it is large and (almost) all points off it lie on one side of it — the
//! viewpoint's side when the viewpoint is known — which a box face with other objects on both
//! sides does not satisfy. Everything works in any frame (a camera frame with z forward and a
//! tilted table included): no axis is assumed unless given as `up_hint`.

pub mod components;
pub mod delaunay;
pub mod plane;

pub use components::connected_components;
pub use delaunay::{
    ViewProjection, filter_long_edges, triangulate, triangulate_indices, view_plane_basis, view_projection,
};
pub use plane::{Plane, PlaneFit, RansacSettings, fit_plane_ransac, fit_plane_ransac_subset};

use crate::cloud::PointCloud;
use crate::cloud::grid::is_finite_point;
use crate::math::{Point3, Vector3};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Where the supporting table is.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TableModel {
    /// Find it with RANSAC (clouds that see the table). The default.
    #[default]
    Detect,
    /// A known plane (cloud frame), e.g. from calibration. Its normal is turned toward the
    /// viewpoint when known, else toward `up_hint` when given, else used as given (so give it
    /// pointing up, toward the objects).
    Known(Plane),
    /// No table: every point is a candidate object point.
    None,
}

/// Settings of [`segment`]. Defaults suit a table scene voxelised at 3–4 mm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SegmentSettings {
    /// Where the table is. Default [`TableModel::Detect`].
    pub table: TableModel,
    /// RANSAC for [`TableModel::Detect`]. Default [`RansacSettings::default`] (5 mm threshold).
    pub ransac: RansacSettings,
    /// Points less than this far above the table (and all points below it) are removed, metres.
    /// Default 0.006.
    pub table_margin_m: f64,
    /// Triangles with a 3D edge longer than this are dropped, metres. It must exceed the sample
    /// spacing on the objects (4 mm voxels: 4–7 mm between neighbours) and stay below the gaps that
    /// separate objects. Default 0.01.
    pub max_edge_m: f64,
    /// Components with fewer points are dropped (noise, stray table patches). Default 40.
    pub min_object_points: usize,
    /// The table's up direction when known in advance (cloud frame, need not be unit); it
    /// constrains the table search and orients the view. Default `None`.
    pub up_hint: Option<Vector3>,
    /// With an up hint and no `ransac.normal_constraint`, the table normal must lie within this
    /// angle of the hint, radians. Default 0.44 (25°).
    pub table_max_tilt_rad: f64,
    /// A table candidate must hold at least this fraction of the finite points. Default 0.15.
    pub table_min_fraction: f64,
    /// Of the points farther than `table_margin_m` from a table candidate, at least this fraction
    /// must lie on its upper side. Default 0.95.
    pub table_side_fraction: f64,
    /// Planes tried as the table before giving up (each rejected plane's inliers are set aside
    /// before the next search). Default 3.
    pub table_attempts: usize,
}

impl Default for SegmentSettings {
    fn default() -> Self {
        SegmentSettings {
            table: TableModel::Detect,
            ransac: RansacSettings::default(),
            table_margin_m: 0.006,
            max_edge_m: 0.01,
            min_object_points: 40,
            up_hint: None,
            table_max_tilt_rad: 25f64.to_radians(),
            table_min_fraction: 0.15,
            table_side_fraction: 0.95,
            table_attempts: 3,
        }
    }
}

/// The result of [`segment`].
#[derive(Debug, Clone, PartialEq)]
pub struct Segmentation {
    /// The table plane (cloud frame), normal pointing up toward the objects / viewpoint; `None`
    /// when none was found or [`TableModel::None`] was asked for.
    pub table: Option<Plane>,
    /// Unit up direction of the scene: the table normal; without a table the up hint, else the
    /// unit direction from the points' centroid to the viewpoint, else +z of the cloud frame.
    pub up: Vector3,
    /// One entry per object: indices into `cloud.points`, ascending; objects ordered by their
    /// smallest index.
    pub objects: Vec<Vec<usize>>,
    /// The mesh after the long-edge filter (indices into `cloud.points`), for figures.
    pub triangles: Vec<[usize; 3]>,
    /// Time to build the mesh (projection, Delaunay, long-edge filter), milliseconds.
    pub mesh_ms: f64,
    /// Time of everything else (table, components), milliseconds.
    pub segmentation_ms: f64,
}

/// Why [`segment`] could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SegmentError {
    /// A setting is out of range.
    #[error("segment settings: field `{field}`: {expected}")]
    InvalidSettings {
        /// The field.
        field: &'static str,
        /// What was expected, and what was found.
        expected: String,
    },
}

fn invalid(field: &'static str, expected: String) -> SegmentError {
    SegmentError::InvalidSettings { field, expected }
}

/// Segments a (pre-processed) cloud into objects; see the module docs for the method.
///
/// Empty clouds, clouds of non-finite points and clouds that hold only the table give `Ok` with no
/// objects. Non-finite points are never part of an object.
///
/// # Errors
/// [`SegmentError::InvalidSettings`] when `max_edge_m` is not positive and finite,
/// `table_margin_m` is negative or not finite, or a [`TableModel::Known`] plane is degenerate.
pub fn segment(cloud: &PointCloud, settings: &SegmentSettings) -> Result<Segmentation, SegmentError> {
    let start = Instant::now();
    if !(settings.max_edge_m.is_finite() && settings.max_edge_m > 0.0) {
        return Err(invalid(
            "max_edge_m",
            format!("a positive length in metres, found {}", settings.max_edge_m),
        ));
    }
    if !(settings.table_margin_m.is_finite() && settings.table_margin_m >= 0.0) {
        return Err(invalid(
            "table_margin_m",
            format!("a length >= 0 m, found {}", settings.table_margin_m),
        ));
    }
    let points = &cloud.points;
    let viewpoint = cloud.viewpoint.filter(is_finite_point);
    let up_hint = settings
        .up_hint
        .and_then(|u| u.try_normalize(1e-12))
        .filter(|u| u.iter().all(|x| x.is_finite()));
    let finite: Vec<usize> = (0..points.len())
        .filter(|&i| is_finite_point(&points[i]))
        .collect();

    let table = match settings.table {
        TableModel::None => None,
        TableModel::Known(p) => {
            let p = Plane::new(p.normal, p.offset).ok_or_else(|| {
                invalid(
                    "table",
                    format!("a plane with a non-zero finite normal, found {p:?}"),
                )
            })?;
            Some(match (viewpoint, up_hint) {
                (Some(v), _) => p.facing(&v),
                (None, Some(u)) if p.normal.dot(&u) < 0.0 => p.flipped(),
                _ => p,
            })
        }
        TableModel::Detect => detect_table(points, &finite, settings, viewpoint, up_hint),
    };
    let candidates: Vec<usize> = match &table {
        Some(t) => finite
            .iter()
            .copied()
            .filter(|&i| t.signed_distance(&points[i]) > settings.table_margin_m)
            .collect(),
        None => finite.clone(),
    };
    let up = table.map(|t| t.normal).or(up_hint).unwrap_or_else(|| {
        let centroid = centroid_of(points, &finite);
        viewpoint
            .zip(centroid)
            .and_then(|(v, c)| (v - c).try_normalize(1e-12))
            .unwrap_or_else(Vector3::z)
    });
    let table_ms = ms_since(start);

    let mesh_start = Instant::now();
    let cand_points: Vec<Point3> = candidates.iter().map(|&i| points[i]).collect();
    let projection = view_projection(&cand_points, viewpoint, Some(up));
    let local = triangulate(&cand_points, &projection);
    let local = filter_long_edges(&cand_points, &local, settings.max_edge_m);
    let mesh_ms = ms_since(mesh_start);

    let comp_start = Instant::now();
    let components = connected_components(cand_points.len(), &local);
    let small = settings.min_object_points.max(1).saturating_mul(10);
    let components = merge_close_components(&cand_points, components, small, settings.max_edge_m);
    let objects: Vec<Vec<usize>> = components
        .into_iter()
        .filter(|c| c.len() >= settings.min_object_points.max(1))
        .map(|c| c.into_iter().map(|j| candidates[j]).collect())
        .collect();
    let triangles = local
        .iter()
        .map(|t| [candidates[t[0]], candidates[t[1]], candidates[t[2]]])
        .collect();
    let segmentation_ms = table_ms + ms_since(comp_start);
    Ok(Segmentation {
        table,
        up,
        objects,
        triangles,
        mesh_ms,
        segmentation_ms,
    })
}

/// Merges every component with fewer than `small_limit` points into each other component that
/// comes within `max_edge_m` of it in 3D (transitively). Components stay sorted by their smallest
/// index, each sorted ascending.
///
/// A face seen at a grazing angle is compressed in the sensor's image, so its image-space
/// Delaunay triangles are long in 3D and the long-edge filter can cut it off its object although
/// its points lie within the edge threshold of the object's other faces. This restores the 3D
/// proximity that the mesh misses; a gap wider than `max_edge_m` still separates objects. Only
/// small components are checked, so the cost stays a small fraction of the mesh.
fn merge_close_components(
    points: &[Point3],
    components: Vec<Vec<usize>>,
    small_limit: usize,
    max_edge_m: f64,
) -> Vec<Vec<usize>> {
    let n_comp = components.len();
    if n_comp < 2 || components.iter().all(|c| c.len() >= small_limit) {
        return components;
    }
    let mut label = vec![usize::MAX; points.len()];
    for (c, comp) in components.iter().enumerate() {
        for &i in comp {
            label[i] = c;
        }
    }
    let members: Vec<usize> = components.iter().flatten().copied().collect();
    let member_points: Vec<Point3> = members.iter().map(|&i| points[i]).collect();
    let Some(grid) = crate::cloud::grid::PointGrid::new(&member_points, max_edge_m) else {
        return components;
    };
    let mut parent: Vec<usize> = (0..n_comp).collect();
    fn root(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    let mut near = Vec::new();
    for (c, comp) in components
        .iter()
        .enumerate()
        .filter(|(_, comp)| comp.len() < small_limit)
    {
        for &i in comp {
            grid.radius_neighbours(&points[i], max_edge_m, &mut near);
            for &j in &near {
                let other = label[members[j]];
                if other != c {
                    let (ra, rb) = (root(&mut parent, c), root(&mut parent, other));
                    if ra != rb {
                        parent[ra.max(rb)] = ra.min(rb);
                    }
                }
            }
        }
    }
    let mut merged: Vec<Vec<usize>> = vec![Vec::new(); n_comp];
    for (c, comp) in components.into_iter().enumerate() {
        let r = root(&mut parent, c);
        merged[r].extend(comp);
    }
    let mut out: Vec<Vec<usize>> = merged.into_iter().filter(|c| !c.is_empty()).collect();
    for c in &mut out {
        c.sort_unstable();
    }
    out.sort_by_key(|c| c[0]);
    out
}

/// Milliseconds since `t`.
fn ms_since(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn centroid_of(points: &[Point3], indices: &[usize]) -> Option<Point3> {
    let first = points[*indices.first()?];
    let sum: Vector3 = indices.iter().map(|&i| points[i] - first).sum();
    Some(first + sum / indices.len() as f64)
}

/// The table plane, oriented up, or `None` (see the module docs).
fn detect_table(
    points: &[Point3],
    finite: &[usize],
    settings: &SegmentSettings,
    viewpoint: Option<Point3>,
    up_hint: Option<Vector3>,
) -> Option<Plane> {
    let mut ransac = settings.ransac;
    if ransac.normal_constraint.is_none()
        && let Some(u) = up_hint
    {
        ransac.normal_constraint = Some((u, settings.table_max_tilt_rad));
    }
    let min_size = ((settings.table_min_fraction.clamp(0.0, 1.0) * finite.len() as f64).ceil() as usize)
        .max(ransac.min_inliers)
        .max(3);
    let margin = settings.table_margin_m;
    let mut pool = finite.to_vec();
    for attempt in 0..settings.table_attempts {
        ransac.seed = settings.ransac.seed.wrapping_add(attempt as u64);
        let fit = fit_plane_ransac_subset(points, &pool, &ransac)?;
        if fit.inliers.len() < min_size {
            return None;
        }
        let plane = fit.plane;
        let (mut above, mut below) = (0usize, 0usize);
        for &i in finite {
            let d = plane.signed_distance(&points[i]);
            if d > margin {
                above += 1;
            } else if d < -margin {
                below += 1;
            }
        }
        // The side that must hold (almost) all off-plane points: the viewpoint's, else the up
        // hint's, else the majority side.
        let up_side = match (viewpoint, up_hint) {
            (Some(v), _) => plane.signed_distance(&v) >= 0.0,
            (None, Some(u)) => plane.normal.dot(&u) >= 0.0,
            (None, None) => above >= below,
        };
        let (on_side, off_side) = if up_side { (above, below) } else { (below, above) };
        let total = on_side + off_side;
        if total == 0 || on_side as f64 >= settings.table_side_fraction * total as f64 {
            return Some(if up_side { plane } else { plane.flipped() });
        }
        let inliers = fit.inliers;
        pool.retain(|i| inliers.binary_search(i).is_err());
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat_grid(nx: usize, ny: usize, spacing: f64, z: f64) -> Vec<Point3> {
        (0..nx * ny)
            .map(|k| Point3::new((k / ny) as f64 * spacing, (k % ny) as f64 * spacing, z))
            .collect()
    }

    #[test]
    fn degenerate_clouds_give_no_objects() {
        let s = SegmentSettings::default();
        let empty = segment(&PointCloud::default(), &s).unwrap();
        assert!(empty.objects.is_empty() && empty.table.is_none());
        assert_eq!(empty.up, Vector3::z());
        let one = segment(&PointCloud::from_points(vec![Point3::new(1.0, 2.0, 3.0)]), &s).unwrap();
        assert!(one.objects.is_empty());
        let nan = PointCloud::from_points(vec![Point3::new(f64::NAN, 0.0, 0.0); 100]);
        assert!(segment(&nan, &s).unwrap().objects.is_empty());
        // Only a table, seen from above.
        let mut table = PointCloud::from_points(flat_grid(60, 60, 0.004, 0.0));
        table.viewpoint = Some(Point3::new(0.1, -0.5, 0.6));
        let seg = segment(&table, &s).unwrap();
        assert!(seg.objects.is_empty());
        let t = seg.table.unwrap();
        assert!(t.normal.z > 0.999 && t.offset.abs() < 1e-9);
    }

    #[test]
    fn small_components_near_an_object_are_merged_into_it() {
        // Component 0: a 10 x 10 patch; 1: a sliver 5 mm beside it; 2: a sliver 3 cm away.
        let mut pts = flat_grid(10, 10, 0.004, 0.0);
        let patch: Vec<usize> = (0..pts.len()).collect();
        let near: Vec<usize> = (pts.len()..pts.len() + 3).collect();
        pts.extend((0..3).map(|i| Point3::new(0.041, i as f64 * 0.004, 0.0)));
        let far: Vec<usize> = (pts.len()..pts.len() + 3).collect();
        pts.extend((0..3).map(|i| Point3::new(0.066, i as f64 * 0.004, 0.0)));
        let merged = merge_close_components(&pts, vec![patch.clone(), near.clone(), far.clone()], 10, 0.01);
        let mut joined = patch.clone();
        joined.extend(&near);
        assert_eq!(merged, vec![joined, far.clone()]);
        // Components at least `small_limit` large are not checked.
        assert_eq!(
            merge_close_components(&pts, vec![patch.clone(), near.clone()], 3, 0.01).len(),
            2
        );
        assert!(merge_close_components(&pts, vec![], 10, 0.01).is_empty());
    }

    #[test]
    fn settings_load_partially_from_toml() {
        let s: SegmentSettings = toml::from_str("max_edge_m = 0.012\n[ransac]\nseed = 7\n").unwrap();
        assert_eq!(s.max_edge_m, 0.012);
        assert_eq!(s.ransac.seed, 7);
        assert_eq!(
            s.ransac.distance_threshold_m,
            RansacSettings::default().distance_threshold_m
        );
        assert_eq!(s.table, TableModel::Detect);
        let k: SegmentSettings =
            toml::from_str("table = { known = { normal = [0.0, 0.0, 1.0], offset = 0.02 } }").unwrap();
        assert_eq!(
            k.table,
            TableModel::Known(Plane {
                normal: Vector3::z(),
                offset: 0.02
            })
        );
        let n: SegmentSettings = toml::from_str("table = \"none\"").unwrap();
        assert_eq!(n.table, TableModel::None);
    }

    #[test]
    fn invalid_settings_are_errors() {
        let cloud = PointCloud::from_points(flat_grid(5, 5, 0.004, 0.0));
        for s in [
            SegmentSettings {
                max_edge_m: 0.0,
                ..Default::default()
            },
            SegmentSettings {
                max_edge_m: f64::NAN,
                ..Default::default()
            },
            SegmentSettings {
                table_margin_m: -1.0,
                ..Default::default()
            },
            SegmentSettings {
                table: TableModel::Known(Plane {
                    normal: Vector3::zeros(),
                    offset: 0.0,
                }),
                ..Default::default()
            },
        ] {
            assert!(matches!(
                segment(&cloud, &s),
                Err(SegmentError::InvalidSettings { .. })
            ));
        }
    }

    #[test]
    fn without_table_one_flat_patch_is_one_object_and_up_follows_the_viewpoint() {
        let mut cloud = PointCloud::from_points(flat_grid(20, 20, 0.004, 0.05));
        cloud.viewpoint = Some(Point3::new(0.04, 0.04, 1.05));
        let s = SegmentSettings {
            table: TableModel::None,
            ..Default::default()
        };
        let seg = segment(&cloud, &s).unwrap();
        assert_eq!(seg.objects.len(), 1);
        assert_eq!(seg.objects[0].len(), 400);
        assert!((seg.up - Vector3::z()).norm() < 0.01);
    }

    #[test]
    fn known_table_is_oriented_and_removes_points_near_it() {
        let mut pts = flat_grid(30, 30, 0.004, 0.0);
        pts.extend(flat_grid(10, 10, 0.004, 0.003)); // within the margin
        let n_low = pts.len();
        pts.extend(flat_grid(10, 10, 0.004, 0.05));
        let cloud = PointCloud {
            viewpoint: Some(Point3::new(0.0, 0.0, 1.0)),
            ..PointCloud::from_points(pts)
        };
        let s = SegmentSettings {
            table: TableModel::Known(Plane {
                normal: -Vector3::z(),
                offset: 0.0,
            }),
            min_object_points: 10,
            ..Default::default()
        };
        let seg = segment(&cloud, &s).unwrap();
        assert_eq!(seg.table.unwrap().normal, Vector3::z());
        assert_eq!(seg.objects, vec![(n_low..n_low + 100).collect::<Vec<_>>()]);
    }
}
