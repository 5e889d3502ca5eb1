//! [`segment`]: the table, the candidate object points on it, the mesh in the sensor's view, its
//! connected components and their merges, the components beyond the table's footprint, the split
//! of touching objects at their folds (the steps of the module docs of [`crate::segment`]), and
//! its result ([`Segmentation`]).

use crate::cloud::PointCloud;
use crate::cloud::grid::is_finite_point;
use crate::math::{Point3, Vector3};
use crate::segment::components::merge_close_components;
use crate::segment::settings::{invalid, unit_up_hint, validate};
use crate::segment::table::detect_table;
use crate::segment::{
    Plane, SegmentError, SegmentSettings, TableModel, TopView, connected_components, in_convex,
    merge_stacked, short_triangles, supported_by_higher, view_projection,
};
use crate::segment::{crease, no_table, outside_footprint};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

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
    /// What was removed and why (points of the segmented cloud).
    pub removed: RemovedCounts,
    /// Why the result may not be what was wanted: `code: sentence` strings (codes
    /// `no_support_plane`, `nothing_on_table`, `footprint_ignored`); empty when all went as
    /// expected.
    pub warnings: Vec<String>,
    /// Planes of [`TableModel::Detect`]'s search that passed the size tests (0 for the other
    /// table models).
    pub table_candidates: usize,
    /// The detected table's footprint: the convex hull of its occupied region in
    /// `TopView::new(table)` coordinates, metres; `None` for the other table models.
    pub footprint: Option<Vec<[f64; 2]>>,
}

/// Points of the segmented cloud that are not part of an object, by reason; every point is
/// counted once, in this order of precedence, and the counts and the objects' points add up to
/// the cloud's size.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RemovedCounts {
    /// Non-finite points.
    pub non_finite: usize,
    /// More than `table_margin_m` below the table: the floor, what is under the table, strays.
    pub below_table: usize,
    /// Within `table_margin_m` of the table plane (the table itself, anywhere on its plane).
    pub table: usize,
    /// Above the table, inliers of another large plane steeper than `table_max_tilt_rad` to it,
    /// most of whose inliers lie at the table's edge or beyond (a wall).
    pub other_planes: usize,
    /// Low points with no higher point near them in the top view (the support rule), on the table
    /// or, without one, on the cloud's base (`segment::no_table`).
    pub unsupported: usize,
    /// In components wholly beyond the table's footprint (walls, people, far-range clutter).
    pub outside_footprint: usize,
    /// In no triangle of the mesh, or in components smaller than `min_object_points`.
    pub small_components: usize,
}

/// Segments a (pre-processed) cloud into objects; see the module docs for the method.
///
/// Empty clouds, clouds of non-finite points and clouds that hold only the table give `Ok` with no
/// objects. Non-finite points are never part of an object.
///
/// # Errors
/// [`SegmentError::InvalidSettings`] when `max_edge_m` is not positive and finite,
/// `table_margin_m`, `support_height_m`, `support_radius_m` or `table_region_margin_m` is negative
/// or not finite, or a [`TableModel::Known`] plane is degenerate.
pub fn segment(cloud: &PointCloud, settings: &SegmentSettings) -> Result<Segmentation, SegmentError> {
    let start = Instant::now();
    validate(settings)?;
    let points = &cloud.points;
    let viewpoint = cloud.viewpoint.filter(is_finite_point);
    let up_hint = unit_up_hint(settings);
    let finite: Vec<usize> = (0..points.len())
        .into_par_iter()
        .with_min_len(8192)
        .filter(|&i| is_finite_point(&points[i]))
        .collect();

    let mut removed = RemovedCounts {
        non_finite: points.len() - finite.len(),
        ..Default::default()
    };
    let mut warnings = Vec::new();
    let mut table_candidates = 0;
    let (table, footprint, structure) = match settings.table {
        TableModel::None => (None, None, Vec::new()),
        TableModel::Known(p) => {
            let p = Plane::new(p.normal, p.offset).ok_or_else(|| {
                invalid(
                    "table",
                    format!("a plane with a non-zero finite normal, found {p:?}"),
                )
            })?;
            let p = match (viewpoint, up_hint) {
                (Some(v), _) => p.facing(&v),
                (None, Some(u)) if p.normal.dot(&u) < 0.0 => p.flipped(),
                _ => p,
            };
            (Some(p), None, Vec::new())
        }
        TableModel::Detect => {
            let search = detect_table(points, &finite, settings, viewpoint, up_hint);
            table_candidates = search.candidates;
            match search.table {
                Some((p, hull)) => (Some(p), Some(hull), search.structure),
                None => {
                    if !finite.is_empty() {
                        let base = no_table::up_is_vertical(up_hint.is_some(), viewpoint.is_some());
                        warnings.push(no_table::no_table_warning(
                            settings.table_min_fraction,
                            settings.table_min_extent_m,
                            search.candidates,
                            viewpoint.is_some(),
                            base.then_some(settings.support_height_m),
                        ));
                    }
                    (None, None, Vec::new())
                }
            }
        }
    };
    let up = table.map(|t| t.normal).or(up_hint).unwrap_or_else(|| {
        let centroid = centroid_of(points, &finite);
        viewpoint
            .zip(centroid)
            .and_then(|(v, c)| (v - c).try_normalize(1e-12))
            .unwrap_or_else(Vector3::z)
    });
    // Without a table and with a vertical up, the lowest point stands for the table the cloud
    // stood on: the support rule and the stacked merge hold on it (segment::no_table, rule c).
    let base = match table {
        None if no_table::up_is_vertical(up_hint.is_some(), viewpoint.is_some()) => {
            no_table::base_plane(points, &finite, up)
        }
        _ => None,
    };
    let candidates: Vec<usize> = match (&table, &base) {
        (Some(t), _) => objects_on_table(points, &finite, t, &structure, settings, &mut removed),
        (None, Some(b)) => {
            let kept = supported(points, finite.clone(), &TopView::new(*b), settings);
            removed.unsupported = finite.len() - kept.len();
            kept
        }
        (None, None) => finite.clone(),
    };
    let table_ms = ms_since(start);

    let mesh_start = Instant::now();
    let cand_points: Vec<Point3> = crate::cloud::point_cloud::gather(points, &candidates);
    let projection = view_projection(&cand_points, viewpoint, Some(up));
    let local = short_triangles(&cand_points, &projection, settings.max_edge_m);
    let mesh_ms = ms_since(mesh_start);

    let comp_start = Instant::now();
    let components = connected_components(cand_points.len(), &local);
    let small = settings.min_object_points.max(1).saturating_mul(10);
    // The fold split (segment::crease) needs each point's mesh component, before the merges.
    let fold_view = viewpoint.filter(|_| crease_rule_on(settings.crease_angle_rad));
    let mesh_of = fold_view.map(|_| mesh_component_of(cand_points.len(), &components));
    // Without a table or a viewpoint, every component and every point in no triangle joins what
    // lies within the edge in 3D (segment::no_table).
    let small = no_table::close_merge_limit(table.is_some(), viewpoint.is_some(), small);
    let components = if small == usize::MAX {
        no_table::with_loose_points(cand_points.len(), components)
    } else {
        components
    };
    let mut components = merge_close_components(&cand_points, components, small, settings.max_edge_m);
    // The stacked merge on the table, or on the base of a cloud without one; the footprint cut
    // only on a found table (`footprint` is `None` otherwise).
    if let Some(t) = table.as_ref().or(base.as_ref()) {
        let view = TopView::new(*t);
        let xy: Vec<[f64; 2]> = cand_points
            .par_iter()
            .with_min_len(8192)
            .map(|p| view.xy(p))
            .collect();
        components = merge_stacked(
            &xy,
            components,
            settings.stacked_overlap_fraction,
            settings.support_radius_m,
        );
        if let (Some(hull), Some(margin)) = (&footprint, settings.table_region_margin_m) {
            let before: usize = components.iter().map(Vec::len).sum();
            let (inside, beyond): (Vec<_>, Vec<_>) = components
                .into_iter()
                .partition(|c| c.iter().any(|&j| in_convex(hull, xy[j], margin)));
            // The footprint rule holds only when an object stands on the table
            // (segment::outside_footprint).
            let outside: usize = beyond.iter().map(Vec::len).sum();
            let min_size = settings.min_object_points.max(1);
            let on_table = inside.iter().filter(|c| c.len() >= min_size).count();
            if outside_footprint::footprint_rule_holds(on_table, outside) {
                components = inside;
                removed.outside_footprint = outside;
            } else {
                warnings.push(outside_footprint::footprint_warning(outside, before));
                components = inside.into_iter().chain(beyond).collect();
                components.sort_unstable_by_key(|c| c[0]);
            }
        }
    }
    if let (Some(v), Some(mesh_of)) = (fold_view, &mesh_of) {
        let normals = candidate_normals(cloud, &candidates, &cand_points, &v);
        components = crease::split_at_folds(
            &cand_points,
            &normals,
            &local,
            mesh_of,
            components,
            crease::FoldRule {
                min_piece: small,
                angle_rad: settings.crease_angle_rad,
                depth_m: settings.crease_depth_m,
            },
        );
    }
    let objects: Vec<Vec<usize>> = components
        .into_iter()
        .filter(|c| c.len() >= settings.min_object_points.max(1))
        .map(|c| c.into_iter().map(|j| candidates[j]).collect())
        .collect();
    let n_objects: usize = objects.iter().map(Vec::len).sum();
    // Candidates in no triangle and those of components below the size limit.
    removed.small_components = cand_points.len() - n_objects - removed.outside_footprint;
    if table.is_some() && objects.is_empty() && !finite.is_empty() {
        warnings.push(format!(
            "nothing_on_table: a table was found but no object of at least {} points stands on it \
             inside its footprint ({} points above it were removed: {} outside the footprint, {} \
             too low to be supported, {} in small fragments)",
            settings.min_object_points.max(1),
            candidates.len() + removed.unsupported + removed.other_planes,
            removed.outside_footprint,
            removed.unsupported,
            removed.small_components
        ));
    }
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
        removed,
        warnings,
        table_candidates,
        footprint,
    })
}

/// The candidate object points on `table` (indices into `points`, ascending): the finite points
/// more than `table_margin_m` above it that are no inlier of a wall (`structure`, ascending) and
/// are supported by higher points (see [`footprint::supported_by_higher`]). The others are
/// counted into `removed`.
///
/// [`footprint::supported_by_higher`]: crate::segment::footprint::supported_by_higher
fn objects_on_table(
    points: &[Point3],
    finite: &[usize],
    table: &Plane,
    structure: &[usize],
    settings: &SegmentSettings,
    removed: &mut RemovedCounts,
) -> Vec<usize> {
    let view = TopView::new(*table);
    // Point by point, so in parallel (rayon keeps the order).
    let above: Vec<usize> = finite
        .par_iter()
        .with_min_len(8192)
        .copied()
        .filter(|&i| view.height(&points[i]) > settings.table_margin_m)
        .collect();
    removed.below_table = finite
        .par_iter()
        .with_min_len(8192)
        .filter(|&&i| view.height(&points[i]) < -settings.table_margin_m)
        .count();
    removed.table = finite.len() - above.len() - removed.below_table;
    let above: Vec<usize> = if structure.is_empty() {
        above
    } else {
        let kept: Vec<usize> = above
            .par_iter()
            .with_min_len(8192)
            .copied()
            .filter(|i| structure.binary_search(i).is_err())
            .collect();
        removed.other_planes = above.len() - kept.len();
        kept
    };
    let n_above = above.len();
    let out = supported(points, above, &view, settings);
    removed.unsupported = n_above - out.len();
    out
}

/// The points `indices` of `points` (ascending) that the support rule keeps in `view` (the table's
/// or a base's top view): those at least `support_height_m` above its plane and the lower ones
/// with such a point within `support_radius_m` in the top view ([`supported_by_higher`]).
///
/// [`supported_by_higher`]: crate::segment::footprint::supported_by_higher
fn supported(
    points: &[Point3],
    indices: Vec<usize>,
    view: &TopView,
    settings: &SegmentSettings,
) -> Vec<usize> {
    let (xy, height): (Vec<[f64; 2]>, Vec<f64>) = indices
        .par_iter()
        .with_min_len(8192)
        .map(|&i| (view.xy(&points[i]), view.height(&points[i])))
        .unzip();
    let keep = supported_by_higher(&xy, &height, settings.support_height_m, settings.support_radius_m);
    indices
        .into_iter()
        .zip(keep)
        .filter_map(|(i, k)| k.then_some(i))
        .collect()
}

/// True when `crease_angle_rad` turns the fold split on: an angle in (0, π).
fn crease_rule_on(crease_angle_rad: f64) -> bool {
    crease_angle_rad > 0.0 && crease_angle_rad < std::f64::consts::PI
}

/// The mesh component of each of `n` points (`u32::MAX`: in none).
fn mesh_component_of(n: usize, components: &[Vec<usize>]) -> Vec<u32> {
    let mut of = vec![u32::MAX; n];
    for (c, comp) in components.iter().enumerate() {
        for &i in comp {
            of[i] = c as u32;
        }
    }
    of
}

/// The unit normals of the candidate points, turned toward `viewpoint`: the cloud's own (the
/// planner's smoothing sets them from its plane fits) when it has one per point, else the plane
/// fits of the smoothing's default radius on the candidates (`cloud::smooth`, points not moved).
fn candidate_normals(
    cloud: &PointCloud,
    candidates: &[usize],
    cand_points: &[Point3],
    viewpoint: &Point3,
) -> Vec<Vector3> {
    let normals = match &cloud.normals {
        Some(n) if n.len() == cloud.points.len() => crate::cloud::point_cloud::gather(n, candidates),
        _ => {
            let off = crate::cloud::smooth::SmoothSettings {
                radius_m: 0.0,
                ..Default::default()
            };
            crate::cloud::smooth::mls_smooth_with_normals(cand_points, &off, Some(*viewpoint)).1
        }
    };
    crease::toward_viewpoint(cand_points, &normals, viewpoint)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::test_clouds::{box_faces, cylinder_front, flat_grid};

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
                support_height_m: f64::NAN,
                ..Default::default()
            },
            SegmentSettings {
                support_radius_m: -0.001,
                ..Default::default()
            },
            SegmentSettings {
                table_region_margin_m: Some(f64::INFINITY),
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

    #[test]
    fn table_noise_patches_and_points_at_the_base_do_not_become_objects() {
        let mut pts = box_faces(0.0, 0.0, 0.02, 0.03, 0.1, 0.004);
        let n_box = pts.len();
        // A patch of matching noise a centimetre above the table, away from the box, and a strip
        // of table points smeared 8 mm high just in front of the box's base.
        pts.extend(
            flat_grid(15, 15, 0.004, 0.011)
                .into_iter()
                .map(|p| p + Vector3::new(0.1, 0.1, 0.0)),
        );
        pts.extend((0..15).map(|j| Point3::new(-0.03, -0.03 + j as f64 * 0.004, 0.008)));
        pts.extend((0..15).map(|j| Point3::new(-0.026, -0.03 + j as f64 * 0.004, 0.008)));
        let cloud = PointCloud {
            viewpoint: Some(Point3::new(-0.55, 0.02, 0.5)),
            ..PointCloud::from_points(pts)
        };
        let known = SegmentSettings {
            table: TableModel::Known(Plane {
                normal: Vector3::z(),
                offset: 0.0,
            }),
            ..Default::default()
        };
        let seg = segment(&cloud, &known).unwrap();
        assert_eq!(seg.objects.len(), 1);
        assert!(seg.objects[0].iter().all(|&i| i < n_box));
        // Without the support rule both become part of the scene's objects.
        let off = SegmentSettings {
            support_height_m: 0.0,
            ..known
        };
        let seg = segment(&cloud, &off).unwrap();
        assert_eq!(
            seg.objects.iter().flatten().filter(|&&i| i >= n_box).count(),
            225 + 30
        );
    }

    #[test]
    fn an_object_split_by_missing_returns_is_merged_over_the_table_only() {
        // The front of a bottle (radius 3 cm) without returns from 9 to 10.5 cm (a glossy band).
        let cloud = PointCloud {
            viewpoint: Some(Point3::new(-0.55, 0.02, 0.5)),
            ..PointCloud::from_points(cylinder_front(
                0.03,
                0.15,
                std::f64::consts::FRAC_PI_2,
                24,
                0.09..0.105,
            ))
        };
        let known = SegmentSettings {
            table: TableModel::Known(Plane {
                normal: Vector3::z(),
                offset: 0.0,
            }),
            ..Default::default()
        };
        assert_eq!(segment(&cloud, &known).unwrap().objects.len(), 1);
        let no_table = SegmentSettings {
            table: TableModel::None,
            ..Default::default()
        };
        assert_eq!(segment(&cloud, &no_table).unwrap().objects.len(), 2);
    }

    #[test]
    fn what_stands_beyond_the_seen_table_is_not_on_it() {
        // A 40 x 40 cm table (x, y in 0..0.4), a box standing on it at its far edge (half of it
        // beyond the last table row: the table behind it is hidden), and a wall 10 cm beyond the edge.
        let mut pts = flat_grid(100, 100, 0.004, 0.0);
        let n_table = pts.len();
        pts.extend(box_faces(0.4, 0.2, 0.03, 0.04, 0.1, 0.004));
        let n_box = pts.len();
        for j in 0..50 {
            for k in 0..30 {
                pts.push(Point3::new(0.5, 0.1 + j as f64 * 0.004, 0.01 + k as f64 * 0.004));
            }
        }
        let cloud = PointCloud {
            viewpoint: Some(Point3::new(-0.4, 0.2, 0.5)),
            ..PointCloud::from_points(pts)
        };
        let seg = segment(&cloud, &SegmentSettings::default()).unwrap();
        assert!(seg.table.is_some());
        assert_eq!(seg.objects.len(), 1);
        assert!(seg.objects[0].iter().all(|&i| (n_table..n_box).contains(&i)));
        let keep_all = SegmentSettings {
            table_region_margin_m: None,
            ..Default::default()
        };
        assert_eq!(segment(&cloud, &keep_all).unwrap().objects.len(), 2);
    }
}
