//! The geometric filter of the planner's pre-processing (paper, Section 3: "the raw data points are
//! pre-processed with a geometrical filter ... to reduce noise and outliers").
//!
//! Filters return the indices of the surviving points, ascending, in the style of PCL; extracting
//! them is a separate step (`crate::cloud::PointCloud::select`), so one can trace which points
//! survived. Non-finite points never survive. [`filter`] composes, in this order: drop non-finite
//! points, crop to a box, voxel down-sampling, statistical outlier removal. Voxel down-sampling
//! comes before outlier removal because it is O(n) and shrinks a 200k-point scan to a few ten
//! thousand points, so the k-nearest-neighbour search of the outlier filter runs on far fewer
//! points; an isolated outlier stays isolated after down-sampling, so it is removed all the same.

use crate::cloud::PointCloud;
use crate::cloud::grid::{self, GatheredBlock, POINTS_PER_TASK, PointGrid, is_finite_point};
use crate::math::Point3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// An axis-aligned box in the cloud's frame, metres (`min` ≤ `max` per axis; a box with
/// `min > max` on some axis is empty).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    /// Lower corner, metres.
    pub min: Point3,
    /// Upper corner, metres.
    pub max: Point3,
}

impl Aabb {
    /// A box from its corners.
    pub fn new(min: Point3, max: Point3) -> Self {
        Aabb { min, max }
    }

    /// True when `p` lies inside the box or on its boundary (false for non-finite points and for
    /// boxes with NaN corners).
    #[inline]
    pub fn contains(&self, p: &Point3) -> bool {
        (0..3).all(|a| p[a] >= self.min[a] && p[a] <= self.max[a])
    }
}

/// Settings of the geometric filter ([`filter`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FilterSettings {
    /// Keep only points inside this box (cloud frame, metres). Default `None` (no crop).
    pub crop: Option<Aabb>,
    /// Voxel edge for down-sampling, metres; 0 (or any non-positive value) turns it off.
    /// Default 0.004 (4 mm: the 200k-point synthetic table scene becomes about 55k points, still
    /// dense enough for the 1 cm Delaunay edge threshold of [`crate::segment::SegmentSettings`];
    /// 3 mm gives 90k points and roughly doubles the time of the later stages).
    pub voxel_size_m: f64,
    /// Neighbours per point for statistical outlier removal; 0 turns it off. Default 8.
    pub outlier_k: usize,
    /// A point is an outlier when its mean neighbour distance exceeds the cloud's mean by more
    /// than this many standard deviations. Default 2.5.
    pub outlier_std_ratio: f64,
}

impl Default for FilterSettings {
    fn default() -> Self {
        FilterSettings {
            crop: None,
            voxel_size_m: 0.004,
            outlier_k: 8,
            outlier_std_ratio: 2.5,
        }
    }
}

/// Indices of the finite points, ascending.
pub(crate) fn finite_indices(points: &[Point3]) -> Vec<usize> {
    (0..points.len())
        .filter(|&i| is_finite_point(&points[i]))
        .collect()
}

/// Indices of the finite points inside `aabb` (boundary included), ascending.
pub(crate) fn crop_indices(points: &[Point3], aabb: &Aabb) -> Vec<usize> {
    (0..points.len()).filter(|&i| aabb.contains(&points[i])).collect()
}

/// Voxel-grid down-sampling: one representative per occupied voxel of edge `voxel_m` (voxels
/// aligned to the frame's origin), namely the point nearest the centroid of the voxel's points
/// (ties: the lower index; a voxel of two points keeps the lower; distances in single precision
/// inside the voxel), so the survivors are original, unmoved points. Indices ascending.
/// A non-positive or non-finite `voxel_m` turns the filter off (all finite points survive).
/// O(n): the voxel keys are radix-sorted.
pub fn voxel_downsample_indices(points: &[Point3], voxel_m: f64) -> Vec<usize> {
    if !(voxel_m.is_finite() && voxel_m > 0.0) {
        return finite_indices(points);
    }
    let mut keep = vec![false; points.len()];
    match grid::map_cell_groups(points, voxel_m, voxel_member_nearest_centroid) {
        Some(chosen) => {
            for &i in &chosen {
                keep[i as usize] = true;
            }
        }
        None => grid::for_each_cell_group(points, voxel_m, |group| {
            keep[voxel_representative(points, group) as usize] = true;
        }),
    }
    kept_indices(&keep)
}

/// The indices `i` with `keep[i]`, ascending. Without a branch per element (a kept voxel
/// representative is one point in several, at random: a branch mispredicts often).
fn kept_indices(keep: &[bool]) -> Vec<usize> {
    let mut out = vec![0usize; keep.iter().filter(|&&k| k).count()];
    let mut j = 0;
    for (i, &k) in keep.iter().enumerate() {
        // The last kept index writes the last slot; later writes land on it until a kept one.
        if j < out.len() {
            out[j] = i;
        }
        j += k as usize;
    }
    out
}

/// The index of the member of one voxel (`group`: its members, ascending index) nearest the
/// members' centroid, positions in cell units inside the voxel (ties: the lower index).
fn voxel_member_nearest_centroid(group: &[grid::CellMember]) -> u32 {
    if group.len() <= 2 {
        // Two points are equally far from their centroid: the tie goes to the lower index
        // (computing the distances would leave it to rounding).
        return group[0].index;
    }
    let mut sum = [0.0f64; 3];
    for m in group {
        for (s, &v) in sum.iter_mut().zip(&m.in_cell) {
            *s += v as f64;
        }
    }
    let inv = 1.0 / group.len() as f64;
    let centroid = sum.map(|s| (s * inv) as f32);
    let mut best = (f32::INFINITY, group[0].index);
    for m in group {
        let d: f32 = (0..3).map(|a| (m.in_cell[a] - centroid[a]).powi(2)).sum();
        if d < best.0 {
            best = (d, m.index);
        }
    }
    best.1
}

/// The point of a voxel's `group` (indices into `points`, ascending) nearest the group's centroid
/// (ties: the lower index).
fn voxel_representative(points: &[Point3], group: &[u32]) -> u32 {
    if group.len() <= 2 {
        // As in voxel_member_nearest_centroid: an exact tie, to the lower index.
        return group[0];
    }
    let first = points[group[0] as usize];
    let mut sum = nalgebra::Vector3::<f64>::zeros();
    for &i in group {
        sum += points[i as usize] - first;
    }
    let centroid = first + sum / group.len() as f64;
    let mut best = (f64::INFINITY, group[0]);
    for &i in group {
        let d = (points[i as usize] - centroid).norm_squared();
        if d < best.0 {
            best = (d, i);
        }
    }
    best.1
}

/// Statistical outlier removal as in PCL: for each finite point the mean distance to its `k`
/// nearest neighbours (itself excluded); points whose mean exceeds the mean over all points by more
/// than `std_ratio` sample standard deviations are removed. Returns the survivors, ascending.
///
/// Neighbours come from a [`PointGrid`] sized to hold about `k` points per cell. Each neighbour
/// distance is capped at two grid cells (several times the typical spacing): the distances of
/// every point with k neighbours closer than that are exact, and a point farther from the cloud
/// counts as exactly that far, which keeps a few far outliers from inflating the standard
/// deviation (PCL's uncapped version lets them). `k == 0`, a non-finite `std_ratio`, or at most `k`
/// finite points turn the filter off (all finite points survive).
#[cfg(test)]
pub(crate) fn statistical_outlier_indices(points: &[Point3], k: usize, std_ratio: f64) -> Vec<usize> {
    let finite = finite_indices(points);
    if k == 0 || !std_ratio.is_finite() || finite.len() <= k {
        return finite;
    }
    let Some(grid) = PointGrid::with_occupancy(points, k as f64) else {
        return finite;
    };
    sor_with_grid(points, &grid, finite, k, std_ratio)
}

/// [`statistical_outlier_indices`] with a given grid over `points`; `finite` lists the finite
/// points, ascending.
fn sor_with_grid(
    points: &[Point3],
    grid: &PointGrid,
    finite: Vec<usize>,
    k: usize,
    std_ratio: f64,
) -> Vec<usize> {
    let mean_dist = mean_knn_distances(points, grid, k, SOR_CAP_CELLS);
    let (mut sum, mut sum_sq) = (0.0, 0.0);
    for &i in &finite {
        sum += mean_dist[i];
        sum_sq += mean_dist[i] * mean_dist[i];
    }
    let n = finite.len() as f64;
    let mean = sum / n;
    let var = ((sum_sq - sum * sum / n) / (n - 1.0)).max(0.0);
    let limit = mean + std_ratio * var.sqrt();
    finite.into_iter().filter(|&i| mean_dist[i] <= limit).collect()
}

/// Neighbour distances of the outlier filter are capped at this many grid cells.
const SOR_CAP_CELLS: usize = 2;

/// Mean distance of every finite point to its `k` nearest other points, each distance capped at
/// `cap_cells` grid cells; NaN for non-finite points.
///
/// Batched per grid cell: the 3×3×3 block of a cell is looked up once for all its points; each
/// point's candidates within the radius that the block covers ([`PointGrid::block_radius`], one
/// to one and a half cells) are found by [`GatheredBlock::distances_within`] (single precision,
/// eight lanes at a time) and the k + 1 smallest kept (the point itself among them, at distance 0).
/// When fewer than k + 1 lie within that radius (the block no longer certifies the k-th distance)
/// the point's candidates come from the 5×5×5 block, which holds every point within the cap. Runs
/// on rayon's current pool, chunks of cells in parallel; the result does not depend on the thread
/// count.
fn mean_knn_distances(points: &[Point3], grid: &PointGrid, k: usize, cap_cells: usize) -> Vec<f64> {
    // Cells are independent: chunks of cells run in parallel, each writing the values of its own
    // slots (contiguous, in slot order) into its own part of `per_slot`, so the result does not
    // depend on the thread count.
    let mut per_slot = vec![f64::NAN; grid.len()];
    let parts = grid.chunk_parts(&mut per_slot, POINTS_PER_TASK);
    parts.into_par_iter().for_each(|(cells, _, part)| {
        let mut scratch = KnnScratch::new();
        let mut values = Vec::with_capacity(part.len());
        grid.for_each_block(cells, |c, block| {
            knn_means_of_cell(grid, c, block, k, cap_cells, &mut scratch, &mut values);
        });
        part.copy_from_slice(&values);
    });
    let mut out = vec![f64::NAN; points.len()];
    grid.scatter_to_input(&mut out, |s| per_slot[s]);
    out
}

/// Scratch buffers of one task of [`mean_knn_distances`].
struct KnnScratch {
    block: GatheredBlock,
    ring: Vec<std::ops::Range<usize>>,
    /// The 5×5×5 block of the cell, for the points whose k-th neighbour lies beyond the 3×3×3.
    wide: GatheredBlock,
    d2: Vec<f32>,
}

impl KnnScratch {
    fn new() -> Self {
        KnnScratch {
            block: GatheredBlock::default(),
            ring: Vec::with_capacity(25),
            wide: GatheredBlock::default(),
            d2: Vec::new(),
        }
    }
}

/// Appends to `values` the capped mean k-nearest distance of every point of cell `c` (whose
/// 3×3×3 block is `ranges`), in slot order (see [`mean_knn_distances`]).
fn knn_means_of_cell(
    grid: &PointGrid,
    c: usize,
    ranges: &[std::ops::Range<usize>],
    k: usize,
    cap_cells: usize,
    scratch: &mut KnnScratch,
    values: &mut Vec<f64>,
) {
    let pos = grid.slot_positions();
    let cell = grid.cell_m();
    let cap = cap_cells as f64 * cell;
    let KnnScratch {
        block,
        ring,
        wide,
        d2,
    } = scratch;
    grid.gather(ranges, block);
    let mut wide_ready = false;
    for s in grid.cell_slots(c) {
        // Candidates within the block's radius: if at least k + 1 (the point itself among them,
        // at distance 0), the k nearest are certified to be among them.
        let q = grid.offset_of(&pos[s]);
        let certified2 = grid.block_radius(q).powi(2) as f32;
        let m = block.distances_within(q, certified2, d2);
        if m > k {
            let (sum, _) = sum_sqrt_smallest(&mut d2[..m], k + 1);
            // All within the block, below the cap.
            values.push(sum / k as f64);
            continue;
        }
        // Sparse neighbourhood: every point within the cap (two cells) lies in the 5×5×5 block
        // around the cell, gathered once per cell when first needed; neighbours beyond the cap
        // (or missing) count as the cap.
        if !wide_ready {
            grid.cell_block(c, cap_cells, ring);
            grid.gather(ring, wide);
            wide_ready = true;
        }
        let m = wide.distances_within(q, (cap * cap) as f32, d2);
        let found = m.min(k + 1);
        let (sum, _) = sum_sqrt_smallest(&mut d2[..m], k + 1);
        let total = sum + (k + 1 - found) as f64 * cap;
        values.push(total / k as f64);
    }
}

/// Sum of the square roots of the `j` smallest values of `d2` (all of them when fewer) and the
/// largest of those values; may reorder `d2`.
fn sum_sqrt_smallest(d2: &mut [f32], j: usize) -> (f64, f32) {
    let j = j.min(d2.len());
    if j == 0 {
        return (0.0, 0.0);
    }
    let sum_sqrt = |head: &[f32]| head.iter().map(|&d| (d as f64).sqrt()).sum::<f64>();
    let head_of = |best: &[f32]| (sum_sqrt(&best[..j]), best[j - 1]);
    match j {
        0..=8 => head_of(&smallest_sorted::<8>(d2)),
        // k = 8 (the default) needs 9: its own size, a quarter less work than 12.
        9 => head_of(&smallest_sorted::<9>(d2)),
        10..=12 => head_of(&smallest_sorted::<12>(d2)),
        13..=16 => head_of(&smallest_sorted::<16>(d2)),
        _ => {
            d2.select_nth_unstable_by(j - 1, f32::total_cmp);
            let head = &d2[..j];
            (sum_sqrt(head), head.iter().copied().fold(0.0, f32::max))
        }
    }
}

/// The `N` smallest of `values` (finite or +inf), ascending; +inf fills the lanes beyond
/// `values.len()`.
///
/// Each value is inserted into the sorted array without a branch: every lane becomes the smaller
/// of itself and the larger of the value and its left neighbour, which shifts the larger entries
/// up by one and drops the largest. With `N` fixed the array lives in registers; the branchy
/// insertion sort it replaced spent most of its time on mispredicted loop exits and on
/// store-to-load round trips through its array (a fifth of the whole planner's time).
#[inline(always)]
fn smallest_sorted<const N: usize>(values: &[f32]) -> [f32; N] {
    let mut best = [f32::INFINITY; N];
    for &v in values {
        for i in (1..N).rev() {
            let shifted = if best[i - 1] > v { best[i - 1] } else { v };
            best[i] = if best[i] < shifted { best[i] } else { shifted };
        }
        best[0] = if best[0] < v { best[0] } else { v };
    }
    best
}

/// The whole geometric filter: finite points, then `crop_indices` (when `crop` is set), then
/// [`voxel_downsample_indices`], then `statistical_outlier_indices`. Returns indices into
/// `cloud.points` of the survivors, ascending. The same as `remove_outliers` after
/// `crop_and_downsample` (the planner runs the two halves with a step between them).
pub fn filter(cloud: &PointCloud, settings: &FilterSettings) -> Vec<usize> {
    let kept = crop_and_downsample(&cloud.points, settings);
    remove_outliers(&cloud.points, kept, settings)
}

/// The first half of [`filter`]: the finite points, cropped and voxel down-sampled as `settings`
/// say; indices into `points`, ascending.
pub(crate) fn crop_and_downsample(points: &[Point3], settings: &FilterSettings) -> Vec<usize> {
    let voxel = settings.voxel_size_m > 0.0 && settings.voxel_size_m.is_finite();
    let mut kept: Vec<usize> = match &settings.crop {
        Some(aabb) => crop_indices(points, aabb),
        // The voxel filter drops non-finite points itself: no separate pass over the cloud.
        None if voxel => Vec::new(),
        None => finite_indices(points),
    };
    if voxel {
        kept = if settings.crop.is_none() || kept.len() == points.len() {
            voxel_downsample_indices(points, settings.voxel_size_m)
        } else {
            let sub = crate::cloud::point_cloud::gather(points, &kept);
            voxel_downsample_indices(&sub, settings.voxel_size_m)
                .into_iter()
                .map(|j| kept[j])
                .collect()
        };
    }
    kept
}

/// The second half of [`filter`]: statistical outlier removal (`settings.outlier_k`,
/// `outlier_std_ratio`) over the points `kept` (finite, indices into `points`, ascending), its
/// grid sized from the voxel; the survivors, ascending.
pub(crate) fn remove_outliers(
    points: &[Point3],
    mut kept: Vec<usize>,
    settings: &FilterSettings,
) -> Vec<usize> {
    if settings.outlier_k > 0 && settings.outlier_std_ratio.is_finite() && kept.len() > settings.outlier_k {
        let sub = crate::cloud::point_cloud::gather(points, &kept);
        let k = settings.outlier_k;
        // After voxel down-sampling the spacing is known: surfaces hold about (cell / voxel)² × 1.5
        // points per cell (noise spreads a surface over more than one voxel layer), so the grid
        // needs no estimation pass. About k/2 points per cell: the k-th neighbour then still lies
        // within one cell for all but about 1% of the points, with half the candidates of k per cell.
        let grid = if settings.voxel_size_m > 0.0 && settings.voxel_size_m.is_finite() {
            PointGrid::new(&sub, settings.voxel_size_m * (k as f64 / 3.0).sqrt().max(1.0))
        } else {
            PointGrid::with_occupancy(&sub, k as f64)
        };
        if let Some(grid) = grid {
            let all: Vec<usize> = (0..sub.len()).collect();
            kept = sor_with_grid(&sub, &grid, all, k, settings.outlier_std_ratio)
                .into_iter()
                .map(|j| kept[j])
                .collect();
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn plane_with_outliers(seed: u64) -> (Vec<Point3>, Vec<usize>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut pts: Vec<Point3> = (0..100)
            .flat_map(|i| (0..100).map(move |j| (i, j)))
            .map(|(i, j)| {
                // Offsets keep the samples and the plane off voxel boundaries.
                let z = 0.0031 + rng.random_range(-0.0005..0.0005);
                Point3::new(0.0011 + i as f64 * 0.003, 0.0011 + j as f64 * 0.003, z)
            })
            .collect();
        let mut planted = Vec::new();
        for _ in 0..30 {
            planted.push(pts.len());
            pts.push(Point3::new(
                rng.random_range(0.0..0.3),
                rng.random_range(0.0..0.3),
                rng.random_range(0.03..0.3) * if rng.random_bool(0.5) { 1.0 } else { -1.0 },
            ));
        }
        (pts, planted)
    }

    #[test]
    fn crop_keeps_inside_and_boundary_only() {
        let pts = vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 1.0, 1.0),
            Point3::new(0.5, 2.0, 0.5),
            Point3::new(f64::NAN, 0.5, 0.5),
        ];
        let b = Aabb::new(Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 1.0, 1.0));
        assert_eq!(crop_indices(&pts, &b), vec![0, 1]);
    }

    #[test]
    fn voxel_keeps_one_point_nearest_centroid_per_voxel() {
        // Two voxels of 1 cm: three points in the first (centroid near index 1), one in the second.
        let pts = vec![
            Point3::new(0.001, 0.001, 0.001),
            Point3::new(0.004, 0.004, 0.004),
            Point3::new(0.008, 0.008, 0.008),
            Point3::new(0.015, 0.005, 0.005),
            Point3::new(f64::NAN, 0.0, 0.0),
        ];
        assert_eq!(voxel_downsample_indices(&pts, 0.01), vec![1, 3]);
        assert_eq!(voxel_downsample_indices(&pts, 0.0), vec![0, 1, 2, 3]);
        assert_eq!(voxel_downsample_indices(&pts, f64::NAN), vec![0, 1, 2, 3]);
    }

    #[test]
    fn voxel_records_choose_the_representatives_of_the_general_path() {
        // The fast path (positions carried through the sort, single precision inside the voxel)
        // against the general one (indices, double precision from the input), on a cloud far
        // from the origin as a moved scan is.
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for (offset, v) in [(0.0, 0.004), (1.3, 0.004), (-7.9, 0.01)] {
            // 20 points per voxel on average.
            let side = v * 200.0;
            let pts: Vec<Point3> = (0..40_000)
                .map(|_| {
                    Point3::new(
                        offset + rng.random_range(0.0..side),
                        offset * 0.5 + rng.random_range(0.0..side),
                        offset + rng.random_range(0.0..side * 0.25),
                    )
                })
                .collect();
            let mut general = vec![false; pts.len()];
            grid::for_each_cell_group(&pts, v, |g| {
                general[voxel_representative(&pts, g) as usize] = true
            });
            let general: Vec<usize> = (0..pts.len()).filter(|&i| general[i]).collect();
            let fast = voxel_downsample_indices(&pts, v);
            assert_eq!(fast.len(), general.len());
            let differ: Vec<_> = fast
                .iter()
                .zip(&general)
                .filter(|(a, b)| a != b)
                .take(5)
                .collect();
            assert!(differ.is_empty(), "offset {offset}: {differ:?}");
        }
    }

    #[test]
    fn voxel_output_has_one_point_per_occupied_voxel() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let pts: Vec<Point3> = (0..20_000)
            .map(|_| {
                Point3::new(
                    rng.random_range(-0.2..0.2),
                    rng.random_range(-0.2..0.2),
                    rng.random_range(0.0..0.05),
                )
            })
            .collect();
        let v = 0.01;
        let kept = voxel_downsample_indices(&pts, v);
        let key = |p: &Point3| {
            [
                (p.x / v).floor() as i64,
                (p.y / v).floor() as i64,
                (p.z / v).floor() as i64,
            ]
        };
        let occupied: std::collections::BTreeSet<_> = pts.iter().map(key).collect();
        let kept_keys: std::collections::BTreeSet<_> = kept.iter().map(|&i| key(&pts[i])).collect();
        assert_eq!(kept.len(), occupied.len());
        assert_eq!(kept_keys, occupied);
        assert!(kept.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn sor_removes_planted_outliers_and_keeps_the_plane() {
        let (pts, planted) = plane_with_outliers(5);
        let kept = statistical_outlier_indices(&pts, 8, 2.0);
        for i in &planted {
            assert!(kept.binary_search(i).is_err(), "outlier {i} survived");
        }
        let plane_kept = kept.iter().filter(|&&i| i < 10_000).count();
        assert!(plane_kept > 9_700, "kept only {plane_kept} of 10000 plane points");
    }

    #[test]
    fn sor_matches_brute_force_mean_distances() {
        let (pts, _) = plane_with_outliers(6);
        let pts = &pts[..]; // 10030 points
        let grid = PointGrid::with_occupancy(pts, 6.0).unwrap();
        let fast = mean_knn_distances(pts, &grid, 6, 1_000_000);
        for i in (0..pts.len()).step_by(211) {
            let mut d: Vec<f64> = (0..pts.len())
                .filter(|&j| j != i)
                .map(|j| (pts[j] - pts[i]).norm())
                .collect();
            d.sort_by(f64::total_cmp);
            let brute = d[..6].iter().sum::<f64>() / 6.0;
            assert!(
                (fast[i] - brute).abs() < 1e-7,
                "point {i}: {} vs {brute}",
                fast[i]
            );
        }
    }

    #[test]
    fn smallest_sums_match_sorting() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for len in [1usize, 5, 9, 12, 17, 40] {
            for keep in [1usize, 3, 8, 9, 10, 13, 20] {
                let v: Vec<f32> = (0..len).map(|_| rng.random_range(0.0..1.0)).collect();
                let mut sorted = v.clone();
                sorted.sort_by(f32::total_cmp);
                let j = keep.min(len);
                let expected: f64 = sorted[..j].iter().map(|&d| (d as f64).sqrt()).sum();
                let (sum, top) = sum_sqrt_smallest(&mut v.clone(), keep);
                assert!((sum - expected).abs() < 1e-9, "len {len} keep {keep}");
                assert_eq!(top, sorted[j - 1]);
            }
        }
    }

    #[test]
    fn sor_bad_input_does_not_panic() {
        assert!(statistical_outlier_indices(&[], 8, 1.0).is_empty());
        let one = [Point3::new(1.0, 2.0, 3.0)];
        assert_eq!(statistical_outlier_indices(&one, 8, 1.0), vec![0]);
        let nan = [Point3::new(f64::NAN, 0.0, 0.0), Point3::origin()];
        assert_eq!(statistical_outlier_indices(&nan, 0, 1.0), vec![1]);
        let same = vec![Point3::new(0.1, 0.1, 0.1); 50];
        assert_eq!(statistical_outlier_indices(&same, 4, 1.0).len(), 50);
    }

    #[test]
    fn filter_composes_crop_voxel_and_sor() {
        let (mut pts, planted) = plane_with_outliers(7);
        pts.push(Point3::new(5.0, 5.0, 0.0)); // outside the crop
        pts.push(Point3::new(f64::INFINITY, 0.0, 0.0));
        let cloud = PointCloud::from_points(pts.clone());
        let settings = FilterSettings {
            crop: Some(Aabb::new(
                Point3::new(-1.0, -1.0, -1.0),
                Point3::new(1.0, 1.0, 1.0),
            )),
            voxel_size_m: 0.006,
            outlier_k: 8,
            outlier_std_ratio: 2.0,
        };
        let kept = filter(&cloud, &settings);
        assert!(kept.windows(2).all(|w| w[0] < w[1]));
        assert!(!kept.contains(&(pts.len() - 1)) && !kept.contains(&(pts.len() - 2)));
        assert!(planted.iter().all(|i| !kept.contains(i)));
        // 3 mm samples in 6 mm voxels: about a quarter survive.
        assert!((2_300..2_700).contains(&kept.len()), "{}", kept.len());
    }

    #[test]
    fn settings_load_partially_from_toml() {
        let s: FilterSettings = toml::from_str("voxel_size_m = 0.005").unwrap();
        assert_eq!(s.voxel_size_m, 0.005);
        assert_eq!(s.outlier_k, FilterSettings::default().outlier_k);
    }
}
