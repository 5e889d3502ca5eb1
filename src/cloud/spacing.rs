//! The point spacing of a cloud: the median distance from a point to its nearest neighbour,
//! measured on a deterministic sample. The planner derives its neighbourhood radii from it (see
//! [`crate::grasp::planner::DensitySettings`]).

use crate::cloud::grid::{PointGrid, is_finite_point};
use crate::math::Point3;
use rayon::prelude::*;

/// Nearest neighbours farther than this are not looked for, metres: a point with none within it
/// is isolated (an outlier), not a sample of a surface, and does not count.
pub const SPACING_SEARCH_RADIUS_M: f64 = 0.1;

/// The median nearest-neighbour distance of the finite points, metres, over a sample of at most
/// `max_samples` of them (every `k`-th finite point in index order, so the same cloud always gives
/// the same value; 0 means all). Duplicated points (distance 0) count as 0. `None` when fewer than
/// two finite points have a neighbour within [`SPACING_SEARCH_RADIUS_M`].
pub fn median_spacing(points: &[Point3], max_samples: usize) -> Option<f64> {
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
    // Cells of 1 cm: a 2-nearest query visits the query's ring of cells outward until the bound.
    let grid = PointGrid::new(points, 0.01)?;
    let mut d: Vec<f64> = finite
        .par_iter()
        .step_by(stride)
        .map_init(Vec::new, |out, &i| {
            // The point itself is its own nearest (distance 0): the second is its neighbour.
            grid.nearest_k(&points[i], 2, SPACING_SEARCH_RADIUS_M, out);
            out.iter()
                .find(|&&(_, j)| j != i)
                .map(|&(d2, _)| d2.max(0.0).sqrt())
        })
        .flatten()
        .collect();
    if d.len() < 2 {
        return None;
    }
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*m)
}

#[cfg(test)]
mod tests {
    use super::*;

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
