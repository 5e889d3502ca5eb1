//! Stage 2 of the planner: range image segmentation (paper, Section 4).
//!
//! [`segment`] removes the supporting table, triangulates the remaining points in the sensor's
//! view (`delaunay`), drops triangles with long 3D edges (depth jumps between objects) and
//! returns each connected set of triangles (`components`) as one object. Steps beyond the paper,
//! for the clouds real sensors give:
//! - Small components (fewer than ten times `min_object_points`) that come within `max_edge_m` of
//!   another component in 3D are joined to it: a face seen at a grazing angle is compressed in the
//!   image, so its image-space triangles can be too long in 3D although its points are close to
//!   the rest of its object.
//! - Points just above the table belong to an object only where the object rises above them
//!   (`footprint::supported_by_higher`): stereo noise and mismatches leave patches a centimetre
//!   or two above the table, and matching and smoothing smear table points up an object's base,
//!   which would widen its bounding box and move its centre.
//! - With a table, components one above the other in the top view are one object whose middle the
//!   sensor missed (`footprint::merge_stacked`), and components wholly beyond the table's seen
//!   region are not on it.
//!
//! The table: the paper's laser could not see the blue table, and its system knew the table plane
//! from calibration; the simulation likewise knows its table (z = 0 in the world frame) and passes
//! it as [`TableModel::Known`]. Clouds that see the table (stereo, real scans) use
//! [`TableModel::Detect`], which finds the plane that supports the objects — one rule for every
//! cloud, in any frame (world z-up, a robot frame, a camera's optical frame with z forward and
//! y down), with or without a viewpoint, with or without `up_hint`:
//! 1. **Candidates.** RANSAC ([`plane`]) finds up to `table_attempts` planes, each one's inliers
//!    set aside before the next. A plane is a candidate when it holds `table_min_fraction` of
//!    the finite points and its inliers spread at least `table_min_extent_m` in every direction
//!    (no object face does; a table, a floor and a wall do). With an up hint only planes within
//!    `table_max_tilt_rad` of it are sought.
//! 2. **Footprint.** A candidate's footprint is the convex hull, in its own plane, of the inliers
//!    of its largest 8-connected set of occupied `table_cell_m` cells, so coplanar points far
//!    away (another surface at the table's height, noise) do not widen it.
//! 3. **Up.** A candidate's normal points to the viewpoint when known, else along the up hint,
//!    else to the side holding more of the points inside its footprint (the points of no
//!    candidate first, so that a floor seen under the table does not turn it over).
//! 4. **Rejection.** A candidate is rejected when the points inside its footprint (within
//!    `table_region_margin_m`) and less than
//!    `table_min_extent_m` below it outnumber those above and exceed `table_below_fraction` of
//!    its inliers: the top of a large box, with its front face below it. Points outside the
//!    footprint (the floor beyond the table's edge, a wall behind it) and points deeper below
//!    (the floor seen under the table) are no evidence against a candidate.
//! 5. **Support.** Every point of no candidate that lies above an accepted candidate, inside its
//!    footprint (within `table_region_margin_m`) and beyond `table_side_margin_m`, is evidence for
//!    the nearest such candidate beneath it: objects stand on the table, not on the floor
//!    0.75 m further down, nor on a wall they are in front of. **The table is the accepted
//!    candidate with the most evidence** (ties: the one found first, the larger).
//!
//! With the table found, the objects are what stands on it inside its footprint: points more
//! than `table_margin_m` below it (the floor) are removed, as are its own plane's points, the
//! inliers of the other accepted candidates that are steeper than `table_max_tilt_rad` to it and
//! lie mostly at its footprint's edge or beyond (walls; a large face of an object standing on the
//! table lies inside), low points the support rule rejects, and components wholly beyond the footprint
//! (far-range clutter, what stands beyond the table); [`Segmentation::removed`] counts each
//! ([`RemovedCounts`]), and [`Segmentation::warnings`] says when no table was found or nothing
//! stands on it.

pub mod baseline;
pub(crate) mod components;
pub(crate) mod delaunay;
pub(crate) mod footprint;
pub mod labels;
pub(crate) mod no_table;
pub(crate) mod outside_footprint;
pub mod plane;

pub(crate) use components::connected_components;
pub use delaunay::{ViewProjection, filter_long_edges, short_triangles, triangulate, view_projection};

pub(crate) use footprint::{TopView, convex_hull_of_rows, in_convex, merge_stacked, supported_by_higher};
pub(crate) use plane::fit_plane_ransac_subset;
pub use plane::{Plane, RansacSettings};

use crate::cloud::PointCloud;
use crate::cloud::grid::is_finite_point;
use crate::math::{Point3, Vector3};
use footprint::ConvexRegion;
use rayon::prelude::*;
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

/// Settings of [`segment`]. Defaults suit a table scene voxelised at 3–4 mm, seen by a laser
/// (millimetre noise) or by stereo (noise of a few millimetres, more at the far end of the table,
/// a calibration off by a few millimetres and half a degree).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SegmentSettings {
    /// Where the table is. Default [`TableModel::Detect`].
    pub table: TableModel,
    /// RANSAC for [`TableModel::Detect`]. Default [`RansacSettings::default`] (5 mm threshold).
    pub ransac: RansacSettings,
    /// Points less than this far above the table (and all points below it) are removed, metres.
    /// Default 0.006 (three times the stereo noise at 0.8 m).
    pub table_margin_m: f64,
    /// Points lower than this above the table are kept only when the object rises above them: some
    /// point at least this high must lie within `support_radius_m` of them in the top view (see
    /// `footprint::supported_by_higher`). This removes the patches that stereo noise and
    /// mismatches leave a centimetre or two above the table, and table points that matching and
    /// smoothing smear up an object's base; objects must therefore rise at least this high.
    /// 0 turns the rule off. Metres; default 0.015.
    pub support_height_m: f64,
    /// Top-view radius of the support rule, metres. It must exceed the scatter of a vertical face's
    /// samples in the top view (noise along the view ray) and stays small, because it is also how
    /// far table points in front of a face survive. Default 0.005.
    pub support_radius_m: f64,
    /// Components none of whose points lies within this distance of the convex hull of a detected
    /// table's inliers in the top view are dropped: what stands beyond the table's edge (walls,
    /// people, the robot) is not on it. Metres; `None` keeps them. Whole components are judged,
    /// not points, because an object hides the table behind it: one at the far edge of the seen
    /// table reaches beyond the hull. Not used for [`TableModel::Known`], whose extent is not
    /// known. Default `Some(0.02)`.
    pub table_region_margin_m: Option<f64>,
    /// Triangles with a 3D edge longer than this are dropped, metres. It must exceed the sample
    /// spacing on the objects (4 mm voxels: 4–7 mm between neighbours) and stay below the gaps that
    /// separate objects. Default 0.01.
    pub max_edge_m: f64,
    /// Components with fewer points are dropped (noise, stray table patches). Default 40.
    pub min_object_points: usize,
    /// With a table, two components one above the other in the top view are one object (see
    /// `footprint::merge_stacked`): they merge when at least this fraction of the smaller one's
    /// points lie inside the larger one's top-view hull (within `support_radius_m`). A value
    /// outside (0, 1] turns merging off. Default 0.5.
    pub stacked_overlap_fraction: f64,
    /// The table's up direction when known in advance (cloud frame, need not be unit); it
    /// constrains the table search and orients the view. Default `None`.
    pub up_hint: Option<Vector3>,
    /// With an up hint and no `ransac.normal_constraint`, the table normal must lie within this
    /// angle of the hint, radians. Default 0.44 (25°).
    pub table_max_tilt_rad: f64,
    /// A table candidate must hold at least this fraction of the finite points. Default 0.15.
    pub table_min_fraction: f64,
    /// A table candidate's inliers must spread at least this far in every direction of its plane,
    /// metres: the side of a uniformly filled square with the same smallest second moment
    /// (`sqrt(12 λ_min)` of the inliers' in-plane covariance). A table seen by a sensor is tens of
    /// centimetres across, while an object face (the largest plane of a laser scan that cannot see
    /// the table) is a few centimetres to 15 cm, and a strip of a cylinder is narrower still.
    /// Default 0.15.
    pub table_min_extent_m: f64,
    /// The support test of a table candidate counts only points farther than this from it, metres:
    /// far enough that the noise tails of the table itself (stereo: a few millimetres, up to a
    /// centimetre at the far end) do not count, near enough that the faces of a box whose top or
    /// front face is the candidate do. Default 0.015.
    pub table_side_margin_m: f64,
    /// A candidate is rejected when the points inside its footprint and less than
    /// `table_min_extent_m` below it (beyond the side margin) outnumber the points above it and
    /// exceed this fraction of its inliers: the faces of a box below its top are about as large as
    /// the top, while what a sensor sees just under a table's edge (its apron, mismatches) is small
    /// against the table, and the floor seen under a table lies deeper. Default 0.25.
    pub table_below_fraction: f64,
    /// Planes tried as the table (each plane's inliers are set aside before the next search; the
    /// search stops at the first plane smaller than `table_min_fraction`, or at 32 candidates).
    /// Default 4: the table, the floor, a wall or two.
    pub table_attempts: usize,
    /// Cell of the table's occupied region, metres: the candidate's inliers are binned into cells
    /// of this side in its plane, and its footprint is the convex hull of the inliers of the
    /// largest 8-connected set of occupied cells, so that points far away that happen to lie on
    /// the same plane (the floor seen at the far end of a room, a patch of noise, another table)
    /// do not widen it. It must exceed the gaps in a seen table (the spacing of its samples and
    /// the shadows of thin objects) and stay below the gaps between a table and what lies beyond
    /// it. Default 0.02.
    pub table_cell_m: f64,
    /// Before the outlier filter, the planner looks for the table on a sample of the cloud
    /// (`NEIGHBOURHOOD_SAMPLE` points) and, when at least this fraction of the points lies
    /// away from it (beyond `neighbourhood_margin_m` of its footprint, or deeper than
    /// `table_min_extent_m` below it: the floor of a room, walls, far-range clutter), keeps only
    /// the table's neighbourhood (`table_neighbourhood`), so that the filter, the smoothing and
    /// the segmentation work on the table and what stands on it. A value outside (0, 1] turns the
    /// crop off. Default 0.25: a scene of a table seen from above (the paper's) keeps nearly all
    /// its points near the table and is never cropped.
    pub neighbourhood_crop_fraction: f64,
    /// How far beyond the coarse table's footprint (top view) the neighbourhood reaches, metres.
    /// An object standing at the far edge of the seen table hides the table behind it, so it
    /// reaches beyond the footprint by up to its own depth: the hand (100 mm opening) holds objects
    /// at most 10 cm across their grasp axis, and 0.3 m covers their length along it with room to
    /// spare (the paper's objects are at most about 25 cm long). Default 0.3.
    pub neighbourhood_margin_m: f64,
}

impl Default for SegmentSettings {
    fn default() -> Self {
        SegmentSettings {
            table: TableModel::Detect,
            ransac: RansacSettings::default(),
            table_margin_m: 0.006,
            support_height_m: 0.015,
            support_radius_m: 0.005,
            table_region_margin_m: Some(0.02),
            max_edge_m: 0.01,
            min_object_points: 40,
            stacked_overlap_fraction: 0.5,
            up_hint: None,
            table_max_tilt_rad: 25f64.to_radians(),
            table_min_fraction: 0.15,
            table_min_extent_m: 0.15,
            table_side_margin_m: 0.015,
            table_below_fraction: 0.25,
            table_attempts: 4,
            table_cell_m: 0.02,
            neighbourhood_crop_fraction: 0.25,
            neighbourhood_margin_m: 0.3,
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
    /// What was removed and why (points of the segmented cloud).
    pub removed: RemovedCounts,
    /// Why the result may not be what was wanted: `code: sentence` strings (codes
    /// `no_support_plane`, `nothing_on_table`, `footprint_ignored`); empty when all went as expected.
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
    /// Low points with no higher point near them in the top view (the support rule).
    pub unsupported: usize,
    /// In components wholly beyond the table's footprint (walls, people, far-range clutter).
    pub outside_footprint: usize,
    /// In no triangle of the mesh, or in components smaller than `min_object_points`.
    pub small_components: usize,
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
                        // Issue 25 rule a (segment::no_table).
                        warnings.push(no_table::no_table_warning(
                            settings.table_min_fraction,
                            settings.table_min_extent_m,
                            search.candidates,
                            viewpoint.is_some(),
                        ));
                    }
                    (None, None, Vec::new())
                }
            }
        }
    };
    let candidates: Vec<usize> = match &table {
        Some(t) => objects_on_table(points, &finite, t, &structure, settings, &mut removed),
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
    let cand_points: Vec<Point3> = crate::cloud::point_cloud::gather(points, &candidates);
    let projection = view_projection(&cand_points, viewpoint, Some(up));
    let local = short_triangles(&cand_points, &projection, settings.max_edge_m);
    let mesh_ms = ms_since(mesh_start);

    let comp_start = Instant::now();
    let components = connected_components(cand_points.len(), &local);
    let small = settings.min_object_points.max(1).saturating_mul(10);
    // Issue 25 rule a (segment::no_table): without a table or a viewpoint, every component and
    // every point in no triangle joins what lies within the edge in 3D.
    let small = no_table::close_merge_limit(table.is_some(), viewpoint.is_some(), small);
    let components = if small == usize::MAX {
        no_table::with_loose_points(cand_points.len(), components)
    } else {
        components
    };
    let mut components = merge_close_components(&cand_points, components, small, settings.max_edge_m);
    if let Some(t) = &table {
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
            // Issue 25 rule b (segment::outside_footprint): not when no object is on the table.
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

/// The settings' up hint as a unit vector, when it is finite and not zero.
fn unit_up_hint(settings: &SegmentSettings) -> Option<Vector3> {
    settings
        .up_hint
        .and_then(|u| u.try_normalize(1e-12))
        .filter(|u| u.iter().all(|x| x.is_finite()))
}

/// The points near the supporting table (indices into `points`, ascending) when at least
/// `settings.neighbourhood_crop_fraction` of the finite points lie away from it; `None` when they
/// do not, when no table is found, or for a table model other than [`TableModel::Detect`].
///
/// The table is searched by [`segment`]'s support rule on a sample of the cloud (every k-th finite
/// point, at most [`NEIGHBOURHOOD_SAMPLE`]; after the voxel filter the points are spread evenly
/// over the seen surfaces, and so is the sample), with the occupied-region cell at least twice
/// the sample's spacing (`spacing_m × sqrt(k)` for a cloud of point spacing `spacing_m`, the voxel
/// edge after the voxel filter; the sample's measured median spacing when `spacing_m` is not
/// positive). The table's neighbourhood is every finite point within
/// `neighbourhood_margin_m` of its footprint in the top view and at most `table_min_extent_m`
/// below it (the depth of the support test's band: the faces of a box below its top and a table's
/// apron stay, the floor of a room goes). Whether enough lies away is decided on the sample, so a
/// table scene costs the search on the sample only. `viewpoint`: the sensor position, if known
/// (orients the table as in [`segment`]).
///
/// The planner calls it before the outlier filter, whose statistics and neighbour searches would
/// otherwise run over the floor and walls of a room; the segmentation then runs on the cropped
/// cloud as on any other.
pub(crate) fn table_neighbourhood(
    points: &[Point3],
    viewpoint: Option<Point3>,
    spacing_m: f64,
    settings: &SegmentSettings,
) -> Option<Vec<usize>> {
    let fraction = settings.neighbourhood_crop_fraction;
    let margin = settings.neighbourhood_margin_m;
    if settings.table != TableModel::Detect
        || !(fraction > 0.0 && fraction <= 1.0)
        || !(margin.is_finite() && margin >= 0.0)
    {
        return None;
    }
    let finite: Vec<usize> = (0..points.len())
        .into_par_iter()
        .with_min_len(8192)
        .filter(|&i| is_finite_point(&points[i]))
        .collect();
    let stride = finite.len().div_ceil(NEIGHBOURHOOD_SAMPLE).max(1);
    let sample: Vec<Point3> = finite.iter().step_by(stride).map(|&i| points[i]).collect();
    let spacing = if spacing_m.is_finite() && spacing_m > 0.0 {
        spacing_m * (stride as f64).sqrt()
    } else {
        crate::cloud::spacing::median_spacing(&sample, 0)?
    };
    let mut sample_settings = *settings;
    sample_settings.table_cell_m = settings.table_cell_m.max(2.0 * spacing);
    let all: Vec<usize> = (0..sample.len()).collect();
    let viewpoint = viewpoint.filter(is_finite_point);
    let search = detect_table(&sample, &all, &sample_settings, viewpoint, unit_up_hint(settings));
    let (table, hull) = search.table?;
    let view = TopView::new(table);
    let region = ConvexRegion::new(hull);
    let depth = settings.table_min_extent_m.max(0.0);
    let near = |p: &Point3| view.height(p) >= -depth && region.contains(view.xy(p), margin);
    let away = sample.iter().filter(|p| !near(p)).count();
    if (away as f64) < fraction * sample.len() as f64 {
        return None;
    }
    Some(
        finite
            .into_par_iter()
            .with_min_len(8192)
            .filter(|&i| near(&points[i]))
            .collect(),
    )
}

/// Points of the sample on which [`table_neighbourhood`] looks for the table: a 1 m² table filling
/// the view keeps a sample about every 2 cm (one in 5 cm²), which finds its footprint to a few
/// centimetres against a margin of 30 cm, and the search on so few points costs a fraction of a
/// millisecond.
pub(crate) const NEIGHBOURHOOD_SAMPLE: usize = 2048;

fn validate(settings: &SegmentSettings) -> Result<(), SegmentError> {
    if !(settings.max_edge_m.is_finite() && settings.max_edge_m > 0.0) {
        return Err(invalid(
            "max_edge_m",
            format!("a positive length in metres, found {}", settings.max_edge_m),
        ));
    }
    let lengths = [
        ("table_margin_m", settings.table_margin_m),
        ("support_height_m", settings.support_height_m),
        ("support_radius_m", settings.support_radius_m),
        (
            "table_region_margin_m",
            settings.table_region_margin_m.unwrap_or(0.0),
        ),
        ("neighbourhood_margin_m", settings.neighbourhood_margin_m),
    ];
    for (field, v) in lengths {
        if !(v.is_finite() && v >= 0.0) {
            return Err(invalid(field, format!("a length >= 0 m, found {v}")));
        }
    }
    Ok(())
}

/// The candidate object points on `table` (indices into `points`, ascending): the finite points
/// more than `table_margin_m` above it that are no inlier of a wall (`structure`, ascending) and
/// are supported by higher points (see [`footprint::supported_by_higher`]). The others are
/// counted into `removed`.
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
    let (xy, height): (Vec<[f64; 2]>, Vec<f64>) = above
        .par_iter()
        .with_min_len(8192)
        .map(|&i| (view.xy(&points[i]), view.height(&points[i])))
        .unzip();
    let keep = supported_by_higher(&xy, &height, settings.support_height_m, settings.support_radius_m);
    let out: Vec<usize> = above
        .into_iter()
        .zip(keep)
        .filter_map(|(i, k)| k.then_some(i))
        .collect();
    removed.unsupported = xy.len() - out.len();
    out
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
    let member_points: Vec<Point3> = crate::cloud::point_cloud::gather(points, &members);
    let Some(grid) = crate::cloud::grid::PointGrid::new(&member_points, max_edge_m) else {
        return components;
    };
    // Cells of the edge's size: every point within the edge of a point lies in the 3×3×3 block of
    // its cell. Chunks of cells in parallel, each listing the (small component, other component)
    // pairs that come within the edge; the unions after (the merged groups do not depend on
    // their order).
    let pos = grid.slot_positions();
    let comp_of_slot: Vec<u32> = grid
        .slot_indices()
        .par_iter()
        .with_min_len(8192)
        .map(|&m| label[members[m as usize]] as u32)
        .collect();
    let is_small: Vec<bool> = components.iter().map(|c| c.len() < small_limit).collect();
    let r2 = max_edge_m * max_edge_m;
    let pairs: Vec<Vec<(u32, u32)>> = grid
        .cell_chunks(crate::cloud::grid::POINTS_PER_TASK)
        .into_par_iter()
        .map(|cells| {
            let mut pairs = Vec::new();
            grid.for_each_block(cells, |c, ranges| {
                for s_q in grid.cell_slots(c) {
                    let own = comp_of_slot[s_q];
                    if !is_small[own as usize] {
                        continue;
                    }
                    let q = Point3::from(pos[s_q]);
                    for s in ranges.iter().flat_map(|r| r.clone()) {
                        let other = comp_of_slot[s];
                        // Neighbouring points repeat the same pair: only a change is listed.
                        if other != own
                            && pairs.last() != Some(&(own, other))
                            && crate::cloud::grid::dist2(&pos[s], &q) <= r2
                        {
                            pairs.push((own, other));
                        }
                    }
                }
            });
            pairs.sort_unstable();
            pairs.dedup();
            pairs
        })
        .collect();
    let mut groups = components::UnionFind::new(n_comp);
    for (own, other) in pairs.into_iter().flatten() {
        groups.union(own, other);
    }
    groups.merge(components)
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

/// Points the support passes of [`detect_table`] test at most (a deterministic sample).
const SUPPORT_SAMPLE: usize = 16_384;

/// What [`detect_table`] found.
struct TableSearch {
    /// The table (oriented up) and its footprint hull in `TopView::new(table)`.
    table: Option<(Plane, Vec<[f64; 2]>)>,
    /// Inliers of the other accepted candidates steeper than `table_max_tilt_rad` to the table
    /// (walls), ascending.
    structure: Vec<usize>,
    /// Planes that passed the size tests.
    candidates: usize,
}

/// A plane that passed the size tests of [`detect_table`].
struct Candidate {
    /// As RANSAC gave it (normal sign arbitrary).
    plane: Plane,
    view: TopView,
    inliers: Vec<usize>,
    /// The inliers of the largest connected occupied region.
    region: Vec<usize>,
    /// Convex hull of `region` in `view`.
    hull: ConvexRegion,
    /// Bounding box of `hull` grown by the margin: `[x0, x1, y0, y1]`.
    bounds: [f64; 4],
}

impl Candidate {
    /// The height of `p` above the (unoriented) plane when `p` lies inside the footprint
    /// (within `margin`), else `None`.
    #[inline]
    fn height_inside(&self, p: &Point3, margin: f64) -> Option<f64> {
        let [x, y] = self.view.xy(p);
        let b = &self.bounds;
        (x >= b[0] && x <= b[1] && y >= b[2] && y <= b[3] && self.hull.contains([x, y], margin))
            .then(|| self.view.height(p))
    }
}

/// The supporting table, found by the support rule of the module docs: RANSAC planes (up to
/// `table_attempts`) that hold `table_min_fraction` of the points and spread `table_min_extent_m`
/// in every direction are candidates; each is oriented (toward the viewpoint, else the up hint,
/// else toward the side with more points inside its footprint) and rejected when what lies just
/// below it inside its footprint outnumbers what lies above and is large against it
/// (`table_below_fraction`); every other point inside an
/// accepted candidate's footprint and above it is evidence for the nearest such candidate beneath
/// it; the table is the accepted candidate with the most evidence (ties: the one found first, the
/// larger).
fn detect_table(
    points: &[Point3],
    finite: &[usize],
    settings: &SegmentSettings,
    viewpoint: Option<Point3>,
    up_hint: Option<Vector3>,
) -> TableSearch {
    let mut ransac = settings.ransac;
    if ransac.normal_constraint.is_none()
        && let Some(u) = up_hint
    {
        ransac.normal_constraint = Some((u, settings.table_max_tilt_rad));
    }
    let min_size = ((settings.table_min_fraction.clamp(0.0, 1.0) * finite.len() as f64).ceil() as usize)
        .max(ransac.min_inliers)
        .max(3);
    let margin = if settings.table_side_margin_m.is_finite() {
        settings.table_side_margin_m.max(0.0)
    } else {
        settings.table_margin_m
    };
    let region_margin = settings.table_region_margin_m.unwrap_or(0.0);
    let mut pool = finite.to_vec();
    let mut cands: Vec<Candidate> = Vec::new();
    for attempt in 0..settings.table_attempts {
        if pool.len() < min_size || cands.len() == 32 {
            break;
        }
        ransac.seed = settings.ransac.seed.wrapping_add(attempt as u64);
        let Some(fit) = fit_plane_ransac_subset(points, &pool, &ransac) else {
            break;
        };
        if fit.inliers.len() < min_size {
            break;
        }
        let inliers = fit.inliers;
        pool = without_sorted(&pool, &inliers);
        if in_plane_extent(points, &inliers, &fit.plane) < settings.table_min_extent_m {
            continue;
        }
        let view = TopView::new(fit.plane);
        let region = occupied_region(points, &view, &inliers, settings.table_cell_m);
        let hull = ConvexRegion::new(region_hull(points, &view, &region));
        let bounds = hull.hull().iter().fold(
            [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY],
            |b, p| {
                [
                    b[0].min(p[0] - region_margin),
                    b[1].max(p[0] + region_margin),
                    b[2].min(p[1] - region_margin),
                    b[3].max(p[1] + region_margin),
                ]
            },
        );
        cands.push(Candidate {
            plane: fit.plane,
            view,
            inliers,
            region,
            hull,
            bounds,
        });
    }
    let n = cands.len();
    if n == 0 {
        return TableSearch {
            table: None,
            structure: Vec::new(),
            candidates: 0,
        };
    }
    // Which candidates each point is an inlier of (bit k: candidate k; at most 32 candidates).
    let mut inlier_of = vec![0u32; points.len()];
    for (k, c) in cands.iter().enumerate() {
        for &i in &c.inliers {
            inlier_of[i] |= 1 << k;
        }
    }
    // Pass 1: per candidate, the points inside its footprint (within the margin: a box's front
    // face lies on its top's edge in the top view) on either side beyond the side margin and less
    // than the band deep (the floor seen beyond or under a table lies deeper), its own inliers
    // left out; the same
    // for the points of no candidate (the orientation's first choice, unaffected by the floor
    // or a wall). Counts are exact in any order, so in parallel.
    let band = settings.table_min_extent_m.max(margin);
    // The passes test a deterministic sample of the points (every `stride`-th, at most
    // `SUPPORT_SAMPLE` of them): the counts are compared with each other and with the inliers
    // scaled by the stride, which a sample of this size decides as the whole cloud does.
    let stride = finite.len().div_ceil(SUPPORT_SAMPLE).max(1);
    let sample: Vec<usize> = finite.iter().copied().step_by(stride).collect();
    let sides: Vec<[usize; 4]> = sample
        .par_iter()
        .with_min_len(4096)
        .fold(
            || vec![[0usize; 4]; n],
            |mut acc, &i| {
                for (k, c) in cands.iter().enumerate() {
                    if inlier_of[i] & (1 << k) != 0 {
                        continue;
                    }
                    if let Some(h) = c.height_inside(&points[i], region_margin)
                        && h.abs() > margin
                        && h.abs() < band
                    {
                        let side = (h < 0.0) as usize;
                        acc[k][side] += 1;
                        if inlier_of[i] == 0 {
                            acc[k][2 + side] += 1;
                        }
                    }
                }
                acc
            },
        )
        .reduce(
            || vec![[0usize; 4]; n],
            |mut a, b| {
                for (x, y) in a.iter_mut().zip(b) {
                    for (u, v) in x.iter_mut().zip(y) {
                        *u += v;
                    }
                }
                a
            },
        );
    // The points that are evidence: those of no candidate.
    let others: Vec<usize> = sample.iter().copied().filter(|&i| inlier_of[i] == 0).collect();
    // Orientation (+1: the normal as fitted is up) and acceptance.
    let sign: Vec<f64> = cands
        .iter()
        .zip(&sides)
        .map(|(c, s)| {
            let up = match (viewpoint, up_hint) {
                (Some(v), _) => c.plane.signed_distance(&v) >= 0.0,
                (None, Some(u)) => c.plane.normal.dot(&u) >= 0.0,
                // The majority of the points of no candidate, else of all points.
                (None, None) if s[2] != s[3] => s[2] > s[3],
                (None, None) => s[0] >= s[1],
            };
            if up { 1.0 } else { -1.0 }
        })
        .collect();
    let accepted: Vec<bool> = (0..n)
        .map(|k| {
            let (above, below) = if sign[k] > 0.0 {
                (sides[k][0], sides[k][1])
            } else {
                (sides[k][1], sides[k][0])
            };
            below <= above
                || (below * stride) as f64 <= settings.table_below_fraction * cands[k].inliers.len() as f64
        })
        .collect();
    // Pass 2: each point above an accepted candidate inside its footprint is evidence for the
    // nearest such candidate beneath it.
    // With one accepted candidate the evidence decides nothing: not counted.
    let n_accepted = accepted.iter().filter(|&&a| a).count();
    let evidence: Vec<usize> = if n_accepted < 2 {
        vec![0; n]
    } else {
        others
            .par_iter()
            .with_min_len(4096)
            .fold(
                || vec![0usize; n],
                |mut acc, &i| {
                    let mut best: Option<(usize, f64)> = None;
                    for (k, c) in cands.iter().enumerate().filter(|(k, _)| accepted[*k]) {
                        if let Some(h) = c.height_inside(&points[i], region_margin).map(|h| h * sign[k])
                            && h > margin
                            && best.is_none_or(|(_, b)| h < b)
                        {
                            best = Some((k, h));
                        }
                    }
                    if let Some((k, _)) = best {
                        acc[k] += 1;
                    }
                    acc
                },
            )
            .reduce(
                || vec![0usize; n],
                |mut a, b| {
                    for (x, y) in a.iter_mut().zip(b) {
                        *x += y;
                    }
                    a
                },
            )
    };

    // The most evidence; ties to the candidate found first.
    let Some(best) = (0..n)
        .filter(|&k| accepted[k])
        .fold(None, |b: Option<usize>, k| match b {
            Some(j) if evidence[j] >= evidence[k] => Some(j),
            _ => Some(k),
        })
    else {
        return TableSearch {
            table: None,
            structure: Vec::new(),
            candidates: n,
        };
    };
    let table = if sign[best] > 0.0 {
        cands[best].plane
    } else {
        cands[best].plane.flipped()
    };
    let view = TopView::new(table);
    // The candidate's hull is in its own view: the table's when the normal was kept.
    let hull = if sign[best] > 0.0 {
        std::mem::replace(&mut cands[best].hull, ConvexRegion::new(Vec::new())).into_hull()
    } else {
        region_hull(points, &view, &cands[best].region)
    };
    // Walls: the other accepted candidates steeper than the tilt limit to the table whose inliers
    // mostly lie at its edge or beyond (not `region_margin` inside its footprint); a large face
    // of an object standing on the table lies inside.
    let cos_tilt = settings
        .table_max_tilt_rad
        .clamp(0.0, std::f64::consts::FRAC_PI_2)
        .cos();
    let mut structure: Vec<usize> = (0..n)
        .filter(|&k| k != best && accepted[k] && cands[k].plane.normal.dot(&table.normal).abs() < cos_tilt)
        .filter(|&k| {
            let inside = cands[k]
                .inliers
                .iter()
                .filter(|&&i| in_convex(&hull, view.xy(&points[i]), -region_margin))
                .count();
            2 * inside < cands[k].inliers.len()
        })
        .flat_map(|k| cands[k].inliers.iter().copied())
        .collect();
    structure.sort_unstable();
    structure.dedup();
    TableSearch {
        table: Some((table, hull)),
        structure,
        candidates: n,
    }
}

/// `sorted` without the entries of `remove` (both ascending), in one merge pass.
fn without_sorted(sorted: &[usize], remove: &[usize]) -> Vec<usize> {
    let mut out = Vec::with_capacity(sorted.len().saturating_sub(remove.len()));
    let mut r = remove.iter().peekable();
    for &i in sorted {
        while r.next_if(|&&j| j < i).is_some() {}
        if r.peek() != Some(&&i) {
            out.push(i);
        }
    }
    out
}

/// The inliers (ascending) of the largest 8-connected set of occupied cells of side `cell_m` in
/// the plane of `view` (ties: the set holding the smallest index). A non-positive or non-finite
/// cell keeps all inliers.
///
/// The cells are labelled on a dense raster of the inliers' bounding box when it holds at most a
/// few cells per inlier (a table or a floor seen by one sensor: its samples fill their box), else
/// on the sorted list of occupied cells ([`occupied_region_sparse`], the reference the tests
/// compare against); both give the same set.
fn occupied_region(points: &[Point3], view: &TopView, inliers: &[usize], cell_m: f64) -> Vec<usize> {
    if !(cell_m.is_finite() && cell_m > 0.0) || inliers.is_empty() {
        return inliers.to_vec();
    }
    let keys = cell_keys(points, view, inliers, cell_m);
    let (mut x0, mut x1, mut y0, mut y1) = (i64::MAX, i64::MIN, i64::MAX, i64::MIN);
    for &(x, y) in &keys {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    let width = (x1 - x0 + 1) as u128;
    let cells = width * (y1 - y0 + 1) as u128;
    if cells > (DENSE_CELLS_PER_INLIER * inliers.len()) as u128 + 4096 {
        return occupied_region_sparse(inliers, &keys);
    }
    let (w, n) = (width as usize, cells as usize);
    let at = |&(x, y): &(i64, i64)| (y - y0) as usize * w + (x - x0) as usize;
    // 0: empty; u32::MAX: occupied, not yet labelled; else the set's label (1, 2, ...).
    const OCCUPIED: u32 = u32::MAX;
    let mut label = vec![0u32; n];
    for k in &keys {
        label[at(k)] = OCCUPIED;
    }
    let h = n / w;
    let mut next = 0u32;
    let mut stack = Vec::new();
    for start in 0..n {
        if label[start] != OCCUPIED {
            continue;
        }
        next += 1;
        label[start] = next;
        stack.push(start);
        while let Some(c) = stack.pop() {
            let (cx, cy) = (c % w, c / w);
            for ny in cy.saturating_sub(1)..=(cy + 1).min(h - 1) {
                for nx in cx.saturating_sub(1)..=(cx + 1).min(w - 1) {
                    let m = ny * w + nx;
                    if label[m] == OCCUPIED {
                        label[m] = next;
                        stack.push(m);
                    }
                }
            }
        }
    }
    let cell_set: Vec<u32> = keys.iter().map(|k| label[at(k)]).collect();
    let best = largest_set(&cell_set, next as usize + 1);
    inliers
        .iter()
        .zip(&cell_set)
        .filter(|&(_, &c)| c == best)
        .map(|(&i, _)| i)
        .collect()
}

/// A dense raster of [`occupied_region`] may hold this many cells per inlier (plus a constant);
/// beyond it the sparse labelling is cheaper.
const DENSE_CELLS_PER_INLIER: usize = 8;

/// The cell of each inlier in the plane of `view`.
fn cell_keys(points: &[Point3], view: &TopView, inliers: &[usize], cell_m: f64) -> Vec<(i64, i64)> {
    inliers
        .par_iter()
        .with_min_len(8192)
        .map(|&i| {
            let [x, y] = view.xy(&points[i]);
            ((x / cell_m).floor() as i64, (y / cell_m).floor() as i64)
        })
        .collect()
}

/// The set (of `sets` labels, `set_of[k]` for the k-th inlier) holding the most inliers; ties: the
/// set whose first inlier comes first.
fn largest_set(set_of: &[u32], sets: usize) -> u32 {
    let mut count = vec![0usize; sets];
    for &c in set_of {
        count[c as usize] += 1;
    }
    let mut best: Option<u32> = None;
    for &c in set_of {
        if best.is_none_or(|b| count[c as usize] > count[b as usize]) {
            best = Some(c);
        }
    }
    best.unwrap_or(0)
}

/// [`occupied_region`] on the sorted list of occupied cells (`keys`: the cell of each inlier).
fn occupied_region_sparse(inliers: &[usize], keys: &[(i64, i64)]) -> Vec<usize> {
    let mut cells = keys.to_vec();
    cells.sort_unstable();
    cells.dedup();
    let mut groups = components::UnionFind::new(cells.len());
    for (a, &(cx, cy)) in cells.iter().enumerate() {
        // The four neighbours after this cell in sorted order (the others union from their side).
        for (dx, dy) in [(0, 1), (1, -1), (1, 0), (1, 1)] {
            if let Ok(b) = cells.binary_search(&(cx + dx, cy + dy)) {
                groups.union(a as u32, b as u32);
            }
        }
    }
    let root: Vec<u32> = (0..cells.len() as u32).map(|c| groups.find(c)).collect();
    let set_of: Vec<u32> = keys
        .iter()
        .map(|k| root[cells.binary_search(k).unwrap_or(0)])
        .collect();
    let best = largest_set(&set_of, cells.len());
    inliers
        .iter()
        .zip(&set_of)
        .filter(|&(_, &c)| c == best)
        .map(|(&i, _)| i)
        .collect()
}

/// The footprint of a table region in `view`: the convex hull of its points, approximated with
/// rows of 5 mm (at most 5 mm smaller than the exact hull, for a pass over the points instead of
/// a sort).
fn region_hull(points: &[Point3], view: &TopView, region: &[usize]) -> Vec<[f64; 2]> {
    let xy: Vec<[f64; 2]> = region.iter().map(|&i| view.xy(&points[i])).collect();
    convex_hull_of_rows(&xy, 0.005)
}

/// The smallest spread of `points[i]`, `i` in `indices`, within `plane`: `sqrt(12 λ_min)` of their
/// in-plane covariance (the side of the square with that second moment), metres; 0 for fewer than
/// two points.
fn in_plane_extent(points: &[Point3], indices: &[usize], plane: &Plane) -> f64 {
    let view = TopView::new(*plane);
    let Some(&first) = indices.first() else {
        return 0.0;
    };
    let o = view.xy(&points[first]);
    let (mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &i in indices {
        let [x, y] = view.xy(&points[i]);
        let (x, y) = (x - o[0], y - o[1]);
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
    }
    let n = indices.len() as f64;
    let (mx, my) = (sx / n, sy / n);
    let (a, b, c) = (sxx / n - mx * mx, sxy / n - mx * my, syy / n - my * my);
    let lambda_min = (a + c) / 2.0 - (((a - c) / 2.0).powi(2) + b * b).sqrt();
    (12.0 * lambda_min.max(0.0)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat_grid(nx: usize, ny: usize, spacing: f64, z: f64) -> Vec<Point3> {
        (0..nx * ny)
            .map(|k| Point3::new((k / ny) as f64 * spacing, (k % ny) as f64 * spacing, z))
            .collect()
    }

    /// Points on the faces of an upright box (centre `(cx, cy)`, half sizes `hx`, `hy`, height
    /// `h`, axis-aligned) that face a viewpoint at -x and above: the top and the -x face, sampled
    /// every `step` metres.
    fn box_faces(cx: f64, cy: f64, hx: f64, hy: f64, h: f64, step: f64) -> Vec<Point3> {
        let mut pts = Vec::new();
        let n = |len: f64| (len / step).round() as usize;
        for i in 0..=n(2.0 * hx) {
            for j in 0..=n(2.0 * hy) {
                pts.push(Point3::new(
                    cx - hx + i as f64 * step,
                    cy - hy + j as f64 * step,
                    h,
                ));
            }
        }
        for j in 0..=n(2.0 * hy) {
            for k in 0..n(h) {
                pts.push(Point3::new(cx - hx, cy - hy + j as f64 * step, k as f64 * step));
            }
        }
        pts
    }

    /// A 60 x 60 cm table of 4 mm samples with stereo-like noise: Gaussian (2 mm) plus 1 % of
    /// mismatches up to 1.2 cm off on either side, tilted by about 0.5 degrees and raised by 5 mm.
    fn noisy_table(seed: u64) -> (Vec<Point3>, Plane) {
        use rand::{Rng, SeedableRng};
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, 0.002).unwrap();
        let truth = Plane::new(Vector3::new(0.008, -0.006, 1.0), 0.005).unwrap();
        let pts = (0..150 * 150)
            .map(|k| {
                let (x, y) = (-0.3 + (k / 150) as f64 * 0.004, -0.3 + (k % 150) as f64 * 0.004);
                let e = if rng.random_bool(0.01) {
                    rng.random_range(-0.012..0.012)
                } else {
                    noise.sample(&mut rng)
                };
                let on = Point3::new(x, y, 0.0);
                let z = (truth.offset - truth.normal.x * x - truth.normal.y * y) / truth.normal.z;
                Point3::new(on.x, on.y, z) + truth.normal * e
            })
            .collect();
        (pts, truth)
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
    fn close_component_merge_matches_all_pairs() {
        // Random clumps, split into components of random sizes; the reference unites every small
        // component with every component that has a point within the edge of one of its points.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        for trial in 0..4 {
            let pts: Vec<Point3> = (0..900)
                .map(|_| {
                    Point3::new(
                        rng.random_range(0.0..0.3),
                        rng.random_range(0.0..0.2),
                        rng.random_range(0.0..0.05),
                    )
                })
                .collect();
            let mut order: Vec<usize> = (0..pts.len()).collect();
            order.sort_by(|&a, &b| pts[a].x.total_cmp(&pts[b].x));
            let mut components = Vec::new();
            let mut rest = order.as_slice();
            while !rest.is_empty() {
                let n = rng.random_range(1..60).min(rest.len());
                let mut c = rest[..n].to_vec();
                c.sort_unstable();
                components.push(c);
                rest = &rest[n..];
            }
            components.sort_by_key(|c| c[0]);
            let (small, edge) = (20, 0.012);
            let mut reference = components::UnionFind::new(components.len());
            for (a, ca) in components.iter().enumerate().filter(|(_, c)| c.len() < small) {
                for (b, cb) in components.iter().enumerate() {
                    let near = ca
                        .iter()
                        .any(|&i| cb.iter().any(|&j| (pts[i] - pts[j]).norm() <= edge));
                    if a != b && near {
                        reference.union(a as u32, b as u32);
                    }
                }
            }
            let expected = reference.merge(components.clone());
            assert_eq!(
                merge_close_components(&pts, components, small, edge),
                expected,
                "trial {trial}"
            );
        }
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
    fn a_noisy_tilted_stereo_table_is_found_with_and_without_up_hint() {
        // Two small boxes on the table: few object points against the table's noise tails, which
        // made the side test with a 6 mm margin reject the table.
        let (mut pts, truth) = noisy_table(4);
        let n_table = pts.len();
        for (cx, cy) in [(-0.02, -0.06), (0.04, 0.11)] {
            let lift = truth.offset + 0.002;
            pts.extend(
                box_faces(cx, cy, 0.012, 0.03, 0.09, 0.004)
                    .into_iter()
                    .map(|p| p + Vector3::z() * lift),
            );
        }
        let cloud = PointCloud {
            viewpoint: Some(Point3::new(-0.55, 0.02, 0.45)),
            ..PointCloud::from_points(pts)
        };
        for up_hint in [None, Some(Vector3::z())] {
            let s = SegmentSettings {
                up_hint,
                ..Default::default()
            };
            let seg = segment(&cloud, &s).unwrap();
            let table = seg.table.expect("the table is found");
            assert!(
                table.normal.dot(&truth.normal) > (0.2f64).to_radians().cos(),
                "{table:?}"
            );
            assert!((table.offset - truth.offset).abs() < 0.001, "{table:?}");
            assert_eq!(
                seg.objects.len(),
                2,
                "{:?}",
                seg.objects.iter().map(Vec::len).collect::<Vec<_>>()
            );
            // No table point is part of an object.
            assert!(seg.objects.iter().flatten().all(|&i| i >= n_table));
        }
    }

    /// The front of an upright cylinder (radius `r`, from 6 mm to `h` high) seen from -x, within
    /// `half_angle` (radians) of the viewing direction, sampled every 3.5 mm in height and at `n`
    /// angles, leaving out heights in `gap`.
    fn cylinder_front(r: f64, h: f64, half_angle: f64, n: usize, gap: std::ops::Range<f64>) -> Vec<Point3> {
        let mut pts = Vec::new();
        for k in 0..((h - 0.006) / 0.0035) as usize {
            let z = 0.006 + k as f64 * 0.0035;
            if gap.contains(&z) {
                continue;
            }
            for a in 0..n {
                let t = std::f64::consts::PI + half_angle * (2.0 * a as f64 / (n - 1) as f64 - 1.0);
                pts.push(Point3::new(r * t.cos(), r * t.sin(), z));
            }
        }
        pts
    }

    #[test]
    fn an_object_is_not_taken_for_the_table() {
        // Laser scans that cannot see the table: a box, whose largest plane is its front face, and
        // a glossy bottle that returns only the middle of its front (±35°), whose largest "plane"
        // is a strip across it with nothing off it beyond the side margin.
        let vp = Some(Point3::new(-0.55, 0.02, 0.5));
        let box_cloud = PointCloud {
            viewpoint: vp,
            ..PointCloud::from_points(box_faces(0.0, 0.0, 0.02, 0.06, 0.12, 0.003))
        };
        let bottle = PointCloud {
            viewpoint: vp,
            ..PointCloud::from_points(cylinder_front(0.032, 0.15, 35f64.to_radians(), 16, 0.0..0.0))
        };
        for cloud in [&box_cloud, &bottle] {
            let seg = segment(cloud, &SegmentSettings::default()).unwrap();
            assert!(seg.table.is_none(), "{:?}", seg.table);
            assert_eq!(seg.objects.len(), 1);
            // All but a few samples at the silhouette, seen edge-on.
            assert!(
                seg.objects[0].len() * 100 >= cloud.len() * 98,
                "{}",
                seg.objects[0].len()
            );
        }
        // The side test alone does not reject the bottle's strip; its extent does.
        let no_extent = SegmentSettings {
            table_min_extent_m: 0.0,
            ..Default::default()
        };
        assert!(segment(&bottle, &no_extent).unwrap().table.is_some());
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

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        #[test]
        fn the_dense_occupied_region_equals_the_sparse_one(
            pts in proptest::collection::vec((-0.5f64..0.5, -0.5f64..0.5), 1..400),
            cell in proptest::sample::select(vec![0.01, 0.02, 0.05, 0.2]),
        ) {
            let points: Vec<Point3> = pts.iter().map(|&(x, y)| Point3::new(x, y, 0.0)).collect();
            let view = TopView::new(Plane::new(Vector3::z(), 0.0).unwrap());
            let inliers: Vec<usize> = (0..points.len()).collect();
            let keys = cell_keys(&points, &view, &inliers, cell);
            proptest::prop_assert_eq!(
                occupied_region(&points, &view, &inliers, cell),
                occupied_region_sparse(&inliers, &keys)
            );
        }
    }

    #[test]
    fn removing_sorted_indices() {
        assert_eq!(without_sorted(&[1, 3, 4, 7, 9], &[0, 3, 7, 8, 10]), vec![1, 4, 9]);
        assert_eq!(without_sorted(&[], &[1]), Vec::<usize>::new());
        assert_eq!(without_sorted(&[2, 5], &[]), vec![2, 5]);
    }

    #[test]
    fn the_occupied_region_leaves_out_far_coplanar_patches() {
        // A 40 x 40 cm table and a 10 x 10 cm patch on its plane 1 m away: the footprint is the
        // table's alone; a gap of less than a cell does not split it.
        let mut pts = flat_grid(100, 100, 0.004, 0.0);
        let n_table = pts.len();
        pts.extend(
            flat_grid(25, 25, 0.004, 0.0)
                .into_iter()
                .map(|p| p + Vector3::new(1.4, 0.0, 0.0)),
        );
        let view = TopView::new(Plane {
            normal: Vector3::z(),
            offset: 0.0,
        });
        let all: Vec<usize> = (0..pts.len()).collect();
        assert_eq!(
            occupied_region(&pts, &view, &all, 0.02),
            (0..n_table).collect::<Vec<_>>()
        );
        let with_gap: Vec<usize> = (0..n_table).filter(|&i| (pts[i].x - 0.2).abs() > 0.006).collect();
        assert_eq!(occupied_region(&pts, &view, &with_gap, 0.02), with_gap);
        assert_eq!(occupied_region(&pts, &view, &all, 0.0), all);
    }

    #[test]
    fn a_box_top_with_its_front_below_it_is_no_table_but_a_bare_table_is() {
        // A 20 x 20 cm box top (wide enough for the extent test) 10 cm high, with its front face
        // below it, seen from above: rejected. The same top alone (a bare table) is accepted.
        let top = flat_grid(51, 51, 0.004, 0.1);
        let mut pts = top.clone();
        for j in 0..51 {
            for k in 0..20 {
                pts.push(Point3::new(-0.001, j as f64 * 0.004, 0.02 + k as f64 * 0.004));
            }
        }
        let vp = Some(Point3::new(-0.5, 0.1, 0.8));
        let s = SegmentSettings::default();
        let boxed = PointCloud {
            viewpoint: vp,
            ..PointCloud::from_points(pts)
        };
        let seg = segment(&boxed, &s).unwrap();
        assert!(seg.table.is_none(), "{:?}", seg.table);
        assert!(seg.warnings.iter().any(|w| w.starts_with("no_support_plane:")));
        let bare = PointCloud {
            viewpoint: vp,
            ..PointCloud::from_points(top)
        };
        let seg = segment(&bare, &s).unwrap();
        assert!(seg.table.is_some());
        assert!(seg.warnings.iter().any(|w| w.starts_with("nothing_on_table:")));
    }

    #[test]
    fn extent_of_a_square_and_a_strip() {
        let plane = Plane {
            normal: Vector3::z(),
            offset: 0.0,
        };
        let square = flat_grid(51, 51, 0.004, 0.0);
        let all: Vec<usize> = (0..square.len()).collect();
        let e = in_plane_extent(&square, &all, &plane);
        assert!((e - 0.204).abs() < 0.005, "{e}");
        let strip = flat_grid(51, 5, 0.004, 0.0);
        let all: Vec<usize> = (0..strip.len()).collect();
        assert!(in_plane_extent(&strip, &all, &plane) < 0.02);
        assert_eq!(in_plane_extent(&strip, &[], &plane), 0.0);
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
