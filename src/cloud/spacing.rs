//! The point spacing of a cloud: the median distance from a point to its nearest neighbour,
//! measured on a deterministic sample. The planner derives its neighbourhood radii from it (see
//! [`crate::grasp::planner::DensitySettings`]).

use crate::cloud::grid::{PointGrid, is_finite_point};
use crate::math::Point3;
use rayon::prelude::*;

/// Nearest neighbours farther than this are not looked for, metres: a point with none within it
/// is isolated (an outlier), not a sample of a surface, and does not count.
pub(crate) const SPACING_SEARCH_RADIUS_M: f64 = 0.1;

/// The median nearest-neighbour distance of the finite points, metres, over a sample of at most
/// `max_samples` of them (every `k`-th finite point in index order, so the same cloud always gives
/// the same value; 0 means all). Duplicated points (distance 0) count as 0. `None` when fewer than
/// two finite points have a neighbour within [`SPACING_SEARCH_RADIUS_M`].
///
/// Batched per grid cell of 1 cm, as the outlier filter's neighbour loop: each cell's 3×3×3 block
/// is looked up once for all its sampled points, and a point's nearest other point found in the
/// block is certified when it lies within the radius the block covers
/// ([`PointGrid::block_radius`]); only the others (no neighbour within about a centimetre) are
/// looked up ring by ring ([`PointGrid::nearest_k`]). The distances are the same f64 values a
/// 2-nearest query per point gives (the tests compare the two), at a fraction of the lookups.
pub(crate) fn median_spacing(points: &[Point3], max_samples: usize) -> Option<f64> {
    let (sample, stride) = spacing_sample(points, max_samples)?;
    let mut sampled = vec![false; points.len()];
    for &i in &sample {
        sampled[i] = true;
    }
    let grid = PointGrid::new(points, 0.01)?;
    let pos = grid.slot_positions();
    let index = grid.slot_indices();
    // About a hundred sampled points per task at the default sample of a 30k-point cloud.
    let per_task = (POINTS_PER_TASK * stride).max(POINTS_PER_TASK);
    let mut d: Vec<f64> = grid
        .cell_chunks(per_task)
        .into_par_iter()
        .flat_map_iter(|cells| {
            let mut out = Vec::new();
            let mut near = Vec::new();
            grid.for_each_block(cells, |c, block| {
                for s in grid.cell_slots(c) {
                    let i = index[s] as usize;
                    if !sampled[i] {
                        continue;
                    }
                    let p = &points[i];
                    let nearest2 = block
                        .iter()
                        .flat_map(|r| r.clone())
                        .filter(|&t| t != s)
                        .map(|t| squared_distance(&pos[t], p))
                        .fold(f64::INFINITY, f64::min);
                    let certified = grid.block_radius(grid.offset_of(&pos[s])).powi(2);
                    if nearest2 <= certified {
                        out.push(nearest2.max(0.0).sqrt());
                        continue;
                    }
                    // The point itself is its own nearest (distance 0): the second is its
                    // neighbour.
                    grid.nearest_k(p, 2, SPACING_SEARCH_RADIUS_M, &mut near);
                    if let Some(&(d2, _)) = near.iter().find(|&&(_, j)| j != i) {
                        out.push(d2.max(0.0).sqrt());
                    }
                }
            });
            out
        })
        .collect();
    median_of(&mut d)
}

/// The sample of [`median_spacing`]: every `k`-th finite point in index order, at most
/// `max_samples` of them (0: all), and `k`; `None` for fewer than two finite points.
fn spacing_sample(points: &[Point3], max_samples: usize) -> Option<(Vec<usize>, usize)> {
    let finite: Vec<usize> = (0..points.len())
        .filter(|&i| is_finite_point(&points[i]))
        .collect();
    if finite.len() < 2 {
        return None;
    }
    let stride = if max_samples == 0 {
        1
    } else {
        finite.len().div_ceil(max_samples).max(1)
    };
    Some((finite.into_iter().step_by(stride).collect(), stride))
}

/// The median of `d` (the upper one of an even count; reorders `d`); `None` for fewer than two.
fn median_of(d: &mut [f64]) -> Option<f64> {
    if d.len() < 2 {
        return None;
    }
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*m)
}

/// Sampled points per parallel task of [`median_spacing`], before the stride.
const POINTS_PER_TASK: usize = 128;

/// `|a - p|²`, m², in the order of the grid's own distance (x, y, z terms summed left to right).
#[inline]
fn squared_distance(a: &[f64; 3], p: &Point3) -> f64 {
    let (dx, dy, dz) = (a[0] - p.x, a[1] - p.y, a[2] - p.z);
    dx * dx + dy * dy + dz * dz
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The direct method: one 2-nearest query per sampled point.
    fn median_spacing_reference(points: &[Point3], max_samples: usize) -> Option<f64> {
        let (sample, _) = spacing_sample(points, max_samples)?;
        let grid = PointGrid::new(points, 0.01)?;
        let mut out = Vec::new();
        let mut d: Vec<f64> = sample
            .iter()
            .filter_map(|&i| {
                grid.nearest_k(&points[i], 2, SPACING_SEARCH_RADIUS_M, &mut out);
                out.iter()
                    .find(|&&(_, j)| j != i)
                    .map(|&(d2, _)| d2.max(0.0).sqrt())
            })
            .collect();
        median_of(&mut d)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Clustered and scattered points at spacings from sub-millimetre to several centimetres
        /// (so both the block and the ring fallback decide), duplicates included.
        #[test]
        fn batched_spacing_equals_the_direct_queries(
            pts in prop::collection::vec((-0.3f64..0.3, -0.3f64..0.3, -0.05f64..0.05), 2..600),
            scale in prop::sample::select(vec![0.01, 0.1, 1.0]),
            dup in 0usize..20,
            samples in prop::sample::select(vec![0usize, 7, 100]),
        ) {
            let mut points: Vec<Point3> =
                pts.iter().map(|&(x, y, z)| Point3::new(x * scale, y * scale, z * scale)).collect();
            for k in 0..dup.min(points.len()) {
                let p = points[k * 7 % points.len()];
                points.push(p);
            }
            points.push(Point3::new(f64::NAN, 0.0, 0.0));
            prop_assert_eq!(median_spacing(&points, samples), median_spacing_reference(&points, samples));
        }
    }

    fn grid(n: usize, step: f64) -> Vec<Point3> {
        (0..n * n)
            .map(|k| Point3::new((k / n) as f64 * step, (k % n) as f64 * step, 0.0))
            .collect()
    }

    #[test]
    fn spacing_of_regular_grids() {
        for step in [0.001, 0.004, 0.01, 0.02] {
            let s = median_spacing(&grid(60, step), 500).unwrap();
            assert!((s - step).abs() < 1e-9, "{step}: {s}");
        }
    }

    #[test]
    fn isolated_and_degenerate_inputs() {
        assert_eq!(median_spacing(&[], 10), None);
        assert_eq!(median_spacing(&[Point3::origin()], 10), None);
        // Two points 0.5 m apart: beyond the search radius.
        assert_eq!(
            median_spacing(&[Point3::origin(), Point3::new(0.5, 0.0, 0.0)], 10),
            None
        );
        let mut pts = grid(20, 0.005);
        pts.push(Point3::new(f64::NAN, 0.0, 0.0));
        assert!((median_spacing(&pts, 0).unwrap() - 0.005).abs() < 1e-9);
    }

    #[test]
    fn the_sample_is_deterministic() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let pts: Vec<Point3> = (0..20_000)
            .map(|_| Point3::new(rng.random_range(0.0..0.5), rng.random_range(0.0..0.5), 0.0))
            .collect();
        let a = median_spacing(&pts, 1000).unwrap();
        let b = median_spacing(&pts, 1000).unwrap();
        assert_eq!(a, b);
        // Random points of density n/A: median nearest distance sqrt(ln 2 / (π ρ)) ≈ 1.7 mm.
        let expected = (2f64.ln() / (std::f64::consts::PI * 20_000.0 / 0.25)).sqrt();
        assert!((a / expected - 1.0).abs() < 0.15, "{a} vs {expected}");
    }
}
