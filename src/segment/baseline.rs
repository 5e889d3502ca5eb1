//! A classic baseline segmenter, as PCL's tutorial "Euclidean Cluster Extraction"
//! (pointclouds.org, `cluster_extraction.cpp`) does it: voxel-grid down-sampling, RANSAC removal of
//! the largest planes, then Euclidean clustering of what remains. It is here to be scored beside
//! the paper's segmentation ([`crate::segment::segment`]) on the same clouds
//! (`graspsim segscore`, docs/segmentation.md); the planner never uses it.
//!
//! Steps, with the tutorial's values and how they are scaled here:
//! 1. Voxel grid: the tutorial's leaf is 1 cm. Here the leaf is the planner's voxel (4 mm,
//!    [`crate::cloud::filter::FilterSettings::voxel_size_m`]) so both segmenters see the same
//!    resolution, and every length and count below is the tutorial's scaled with the leaf: lengths
//!    by `leaf / 1 cm` = 0.4, point counts by the area ratio `(1 cm / leaf)²` = 6.25 (a surface
//!    holds that many more voxels). The survivors are original points (graspsim's voxel filter),
//!    where PCL's VoxelGrid keeps centroids.
//! 2. Planes: RANSAC (the tutorial: 100 iterations, 2 cm threshold → 8 mm) extracts the largest
//!    plane and removes its inliers while more than 30 % of the voxels remain (the tutorial's loop
//!    condition). The first plane is the table (label 1); later ones are removed (label 0).
//! 3. Euclidean clustering: two remaining points closer than the cluster tolerance (tutorial 2 cm
//!    → 8 mm) are in one cluster (kd-tree radius search, breadth first, as PCL's
//!    `extractEuclideanClusters`); clusters of 100-25000 points (tutorial, also the defaults of
//!    `pcl_cluster_extraction`) → 625-156250 voxels are kept, largest first (PCL's order).
//! 4. Labels: as the planner's (`crate::segment::labels::transfer_labels`): the table band
//!    (within the plane threshold) inside the table's seen region is 1, other input points take
//!    the cluster of their nearest voxel within the voxel diagonal.

use crate::cloud::PointCloud;
use crate::cloud::filter::voxel_downsample_indices;
use crate::math::Point3;
use crate::segment::labels::{TableLabelling, object_labels, transfer_labels};
use crate::segment::plane::{Plane, RansacSettings, fit_plane_ransac_subset};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use serde::{Deserialize, Serialize};

/// Settings of [`baseline_segment`]; defaults are PCL's tutorial values scaled to a 4 mm leaf (see
/// the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BaselineSettings {
    /// Voxel-grid leaf, metres; non-positive: no down-sampling. Default 0.004 (the planner's voxel).
    pub leaf_m: f64,
    /// RANSAC inlier distance of a plane, metres. Default 0.008 (tutorial 0.02 at a 1 cm leaf).
    pub plane_threshold_m: f64,
    /// RANSAC hypotheses per plane. Default 100 (tutorial).
    pub plane_iterations: usize,
    /// Planes are extracted while more than this fraction of the voxels remains. Default 0.3
    /// (tutorial).
    pub remaining_fraction: f64,
    /// Cluster tolerance, metres. Default 0.008 (tutorial 0.02 at a 1 cm leaf).
    pub cluster_tolerance_m: f64,
    /// Smallest cluster kept, voxels. Default 625 (tutorial 100 at a 1 cm leaf).
    pub min_cluster_points: usize,
    /// Largest cluster kept, voxels. Default 156250 (tutorial 25000 at a 1 cm leaf).
    pub max_cluster_points: usize,
    /// Seed of RANSAC's sampler. Default 0.
    pub seed: u64,
}

impl Default for BaselineSettings {
    fn default() -> Self {
        BaselineSettings {
            leaf_m: 0.004,
            plane_threshold_m: 0.008,
            plane_iterations: 100,
            remaining_fraction: 0.3,
            cluster_tolerance_m: 0.008,
            min_cluster_points: 625,
            max_cluster_points: 156_250,
            seed: 0,
        }
    }
}

/// What [`baseline_segment`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct BaselineSegmentation {
    /// One label per input point: 0 removed or invalid, 1 the first (largest) plane, 2 + k the
    /// k-th cluster (largest first).
    pub labels: Vec<u32>,
    /// The first plane (the table) when one was found; normal sign as RANSAC fitted it.
    pub table: Option<Plane>,
    /// Planes extracted (the table included).
    pub planes: usize,
    /// Clusters kept.
    pub clusters: usize,
}

/// Segments `cloud` (any frame, metres) as PCL's tutorial does (see the module docs). Non-finite
/// points are label 0. Deterministic for a given seed.
///
/// # Examples
///
/// ```
/// use graspsim::cloud::synthetic::synthetic_table_scene;
/// use graspsim::segment::baseline::{BaselineSettings, baseline_segment};
///
/// // Five objects on a table, world frame (z up, metres), 60 000 points.
/// let (cloud, truth) = synthetic_table_scene(60_000, 2);
/// let found = baseline_segment(&cloud, &BaselineSettings::default());
/// assert_eq!(found.labels.len(), cloud.len()); // one label per input point
/// assert_eq!(found.clusters, truth.len()); // label 2 + k: the k-th largest cluster
/// let table = found.table.expect("the largest plane is the table");
/// assert!(table.normal.z.abs() > 0.999); // RANSAC's sign: either way up
/// assert!(found.labels.iter().filter(|&&l| l == 1).count() > cloud.len() / 2);
/// ```
pub fn baseline_segment(cloud: &PointCloud, settings: &BaselineSettings) -> BaselineSegmentation {
    let points = &cloud.points;
    let voxels = voxel_downsample_indices(points, settings.leaf_m);
    let n_voxels = voxels.len();
    let mut remaining = voxels.clone();
    let ransac = RansacSettings {
        distance_threshold_m: settings.plane_threshold_m,
        max_iterations: settings.plane_iterations,
        min_inliers: 3,
        seed: settings.seed,
        ..RansacSettings::default()
    };
    let mut table = None;
    let mut planes = 0usize;
    while remaining.len() as f64 > settings.remaining_fraction * n_voxels as f64 && remaining.len() >= 3 {
        let mut r = ransac;
        r.seed = settings.seed.wrapping_add(planes as u64);
        let Some(fit) = fit_plane_ransac_subset(points, &remaining, &r) else {
            break;
        };
        if fit.inliers.is_empty() {
            break;
        }
        if table.is_none() {
            table = Some(fit.plane);
        }
        planes += 1;
        remaining.retain(|i| fit.inliers.binary_search(i).is_err());
    }
    let clusters = euclidean_clusters(points, &remaining, settings);
    // Reference points for the label transfer: the voxels (original input points).
    let reference: Vec<Point3> = voxels.iter().map(|&i| points[i]).collect();
    let position: std::collections::HashMap<usize, usize> =
        voxels.iter().enumerate().map(|(k, &i)| (i, k)).collect();
    let objects: Vec<Vec<usize>> = clusters
        .iter()
        .map(|c| c.iter().map(|i| position[i]).collect())
        .collect();
    let reference_labels = object_labels(reference.len(), &objects);
    let band = table.map(|plane| TableLabelling {
        plane,
        margin_m: settings.plane_threshold_m,
    });
    let radius = if settings.leaf_m.is_finite() && settings.leaf_m > 0.0 {
        settings.leaf_m * 3f64.sqrt()
    } else {
        settings.cluster_tolerance_m / 2.0
    };
    let labels = transfer_labels(points, &reference, &reference_labels, band.as_ref(), radius);
    BaselineSegmentation {
        labels,
        table,
        planes,
        clusters: clusters.len(),
    }
}

/// Euclidean clusters of `points[indices]` (indices into `points`): connected sets under "closer
/// than `cluster_tolerance_m`", sized within the settings' bounds, largest first (ties: smallest
/// index first); each cluster's indices ascending.
pub(crate) fn euclidean_clusters(
    points: &[Point3],
    indices: &[usize],
    settings: &BaselineSettings,
) -> Vec<Vec<usize>> {
    let members: Vec<usize> = indices
        .iter()
        .copied()
        .filter(|&i| points[i].coords.iter().all(|v| v.is_finite()))
        .collect();
    if members.is_empty() {
        return Vec::new();
    }
    let coords: Vec<[f64; 3]> = members
        .iter()
        .map(|&i| [points[i].x, points[i].y, points[i].z])
        .collect();
    let Ok(tree) = ImmutableKdTree::<f64, 3>::builder().build_from_slice(&coords) else {
        return Vec::new();
    };
    let tol = settings.cluster_tolerance_m;
    let r2 = if tol.is_finite() && tol > 0.0 {
        tol * tol
    } else {
        0.0
    };
    let mut seen = vec![false; members.len()];
    let mut clusters = Vec::new();
    let mut queue = Vec::new();
    for start in 0..members.len() {
        if seen[start] {
            continue;
        }
        seen[start] = true;
        queue.clear();
        queue.push(start);
        let mut head = 0;
        while head < queue.len() {
            let q = coords[queue[head]];
            head += 1;
            let hits = tree
                .query(&q)
                .within::<SquaredEuclidean<f64>>(r2)
                .unsorted()
                .execute();
            for h in hits {
                let k = h.item as usize;
                if !seen[k] {
                    seen[k] = true;
                    queue.push(k);
                }
            }
        }
        if (settings.min_cluster_points..=settings.max_cluster_points).contains(&queue.len()) {
            let mut c: Vec<usize> = queue.iter().map(|&k| members[k]).collect();
            c.sort_unstable();
            clusters.push(c);
        }
    }
    clusters.sort_by(|a: &Vec<usize>, b: &Vec<usize>| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
    clusters
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 0.6 m square table of 4 mm spacing at z = 0 and two 8 cm cubes' tops and sides.
    fn two_boxes() -> PointCloud {
        let mut pts = Vec::new();
        let s = 0.004;
        for i in 0..150 {
            for j in 0..150 {
                pts.push(Point3::new(i as f64 * s, j as f64 * s, 0.0));
            }
        }
        for &x0 in &[0.1, 0.35] {
            for i in 0..20 {
                for j in 0..20 {
                    pts.push(Point3::new(x0 + i as f64 * s, 0.2 + j as f64 * s, 0.08));
                    // The front face (y = 0.2), from 1 cm up.
                    let z = 0.01 + j as f64 * 0.0035;
                    pts.push(Point3::new(x0 + i as f64 * s, 0.2, z));
                }
            }
        }
        PointCloud::from_points(pts)
    }

    #[test]
    fn two_separate_boxes_are_two_clusters_on_the_table() {
        let cloud = two_boxes();
        let settings = BaselineSettings {
            min_cluster_points: 100,
            ..Default::default()
        };
        let seg = baseline_segment(&cloud, &settings);
        assert_eq!(seg.clusters, 2, "{seg:?}");
        assert_eq!(seg.labels.len(), cloud.len());
        assert!(seg.labels[..22_500].iter().all(|&l| l == 1));
        let first = seg.labels[22_500];
        let second = seg.labels[22_500 + 2 * 400];
        assert!(first >= 2 && second >= 2 && first != second);
        assert!(seg.labels[22_500..22_500 + 800].iter().all(|&l| l == first));
    }

    #[test]
    fn clusters_join_within_the_tolerance_only() {
        let pts: Vec<Point3> = (0..10)
            .map(|i| Point3::new(i as f64 * 0.005, 0.0, 0.0))
            .chain((0..5).map(|i| Point3::new(1.0 + i as f64 * 0.005, 0.0, 0.0)))
            .collect();
        let idx: Vec<usize> = (0..pts.len()).collect();
        let s = BaselineSettings {
            cluster_tolerance_m: 0.006,
            min_cluster_points: 3,
            max_cluster_points: 8,
            ..Default::default()
        };
        // The 10-point run is above the largest size: only the 5-point run is kept.
        assert_eq!(
            euclidean_clusters(&pts, &idx, &s),
            vec![(10..15).collect::<Vec<_>>()]
        );
        let s = BaselineSettings {
            max_cluster_points: 100,
            ..s
        };
        let c = euclidean_clusters(&pts, &idx, &s);
        assert_eq!(c.len(), 2);
        assert_eq!(c[0], (0..10).collect::<Vec<_>>());
    }
}
