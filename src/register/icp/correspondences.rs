//! The correspondences of each iteration: the seeded source sample, its nearest-neighbour pairs
//! (tracked between iterations), the trimming of the farthest pairs and the residuals' robust
//! scale.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::ReferencePlane;
use crate::cloud::normals::PointIndex;
use crate::math::{Iso3, Point3, Vector3};

/// Consistency constant of the median absolute deviation for Gaussian residuals.
const MAD_TO_SIGMA: f64 = 1.4826;

/// One source sample paired with its nearest target point.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pair {
    /// The source sample mapped by the current transform (target frame).
    pub(super) p: Point3,
    /// A point of the target plane of the nearest target point (the point itself, or its
    /// neighbourhood centroid).
    pub(super) q: Point3,
    /// The plane's unit normal.
    pub(super) n: Vector3,
    /// Squared distance |p - q|², m².
    pub(super) dist2: f64,
    /// Paired with a reference plane rather than a target point.
    pub(super) reference: bool,
}

/// Sorted indices of `min(sample, n)` distinct source points drawn with a seeded RNG (all when
/// `sample` is 0 or at least `n`).
pub(super) fn sample_indices(n: usize, sample: usize, seed: u64) -> Vec<usize> {
    if sample == 0 || sample >= n {
        return (0..n).collect();
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut picked = rand::seq::index::sample(&mut rng, n, sample).into_vec();
    picked.sort_unstable();
    picked
}

/// What the last search learnt about one source sample.
#[derive(Debug, Clone, Copy)]
pub(super) struct Track {
    /// Where the sample was then (target frame).
    position: Point3,
    /// An upper bound of its nearest-neighbour distance there, metres (infinite when unknown).
    bound: f64,
}

impl Track {
    /// Nothing known yet.
    pub(super) const UNKNOWN: Track = Track {
        position: Point3::new(0.0, 0.0, 0.0),
        bound: f64::INFINITY,
    };
}

/// Nearest-neighbour pairs of the source `samples` (source frame) mapped by `transform`, within
/// `distance`, whose target normal is non-zero, in sample order (a reference plane replaces the
/// nearest target point when it is nearer);
/// approximate nearest neighbours unless `exact`. `tracks` (one per sample) bound each exact
/// search: the point found last time is at most `bound + |moved|` away, so the search radius
/// shrinks to that without changing the result; they are updated for the next call.
#[allow(clippy::too_many_arguments)]
pub(super) fn find_pairs<F>(
    samples: &[Point3],
    tracks: &mut [Track],
    transform: &Iso3,
    index: &PointIndex,
    plane: &F,
    references: &[ReferencePlane],
    distance: f64,
    exact: bool,
) -> Vec<Pair>
where
    F: Fn(usize) -> (Point3, Vector3) + Sync,
{
    let found: Vec<Option<Pair>> = samples
        .par_iter()
        .zip(tracks.par_iter_mut())
        .map(|(s, track)| {
            let p = transform * s;
            let hit = if exact {
                // Relative slack so that rounding never puts last time's point outside.
                let reach = (track.bound + (p - track.position).norm()) * (1.0 + 1e-9);
                index.nearest_within_radius(&p, reach.min(distance))
            } else {
                index.approx_nearest(&p)
            };
            *track = Track {
                position: p,
                bound: hit.map_or(f64::INFINITY, |(_, d2)| d2.sqrt()),
            };
            let from_cloud = hit
                .filter(|&(_, d2)| d2 <= distance * distance)
                .and_then(|(j, dist2)| {
                    let (q, n) = plane(j);
                    (n != Vector3::zeros()).then_some(Pair {
                        p,
                        q,
                        n,
                        dist2,
                        reference: false,
                    })
                });
            let from_reference = references
                .iter()
                .map(|r| {
                    let d = r.normal.dot(&p.coords) - r.offset;
                    Pair {
                        p,
                        q: p - r.normal * d,
                        n: r.normal,
                        dist2: d * d,
                        reference: true,
                    }
                })
                .filter(|c| c.dist2 <= distance * distance)
                .min_by(|a, b| a.dist2.total_cmp(&b.dist2));
            match (from_cloud, from_reference) {
                (Some(c), Some(r)) => Some(if r.dist2 < c.dist2 { r } else { c }),
                (c, r) => c.or(r),
            }
        })
        .collect();
    found.into_iter().flatten().collect()
}

/// Keeps the closest `ceil(fraction · len)` pairs (all pairs tied with the last one too), in
/// their original order.
pub(super) fn trim(pairs: Vec<Pair>, fraction: f64) -> Vec<Pair> {
    let keep = ((fraction * pairs.len() as f64).ceil() as usize).clamp(1, pairs.len().max(1));
    if keep >= pairs.len() {
        return pairs;
    }
    let mut d2: Vec<f64> = pairs.iter().map(|c| c.dist2).collect();
    let (_, &mut threshold, _) = d2.select_nth_unstable_by(keep - 1, f64::total_cmp);
    pairs.into_iter().filter(|c| c.dist2 <= threshold).collect()
}

/// 1.4826 · median |r| (0 for no residuals).
pub(super) fn robust_scale(residuals: &[f64]) -> f64 {
    if residuals.is_empty() {
        return 0.0;
    }
    let mut abs: Vec<f64> = residuals.iter().map(|r| r.abs()).collect();
    let mid = abs.len() / 2;
    let (_, &mut median, _) = abs.select_nth_unstable_by(mid, f64::total_cmp);
    MAD_TO_SIGMA * median
}

#[cfg(test)]
mod tests {
    use super::super::tests::corner;
    use super::*;

    #[test]
    fn tracked_searches_find_the_same_pairs_as_fresh_ones() {
        let (target, normals) = corner();
        let index = PointIndex::new(&target).unwrap();
        let source: Vec<Point3> = target
            .iter()
            .map(|p| p + Vector3::new(0.0021, -0.0013, 0.0032))
            .collect();
        let samples: Vec<Point3> = source.iter().step_by(3).copied().collect();
        let plane = |j: usize| (target[j], normals[j]);
        let mut tracks = vec![Track::UNKNOWN; samples.len()];
        let mut motion = Iso3::identity();
        let nudge = Iso3::new(
            Vector3::new(-0.0005, 0.0002, -0.0007),
            Vector3::new(0.001, -0.002, 0.0005),
        );
        for step in 0..6 {
            // The first pass is approximate, as in the coarse phase; its bounds must still hold.
            let exact = step > 0;
            let tracked = find_pairs(&samples, &mut tracks, &motion, &index, &plane, &[], 0.01, exact);
            let mut unknown = vec![Track::UNKNOWN; samples.len()];
            let fresh = find_pairs(&samples, &mut unknown, &motion, &index, &plane, &[], 0.01, exact);
            assert_eq!(tracked.len(), fresh.len());
            // Every sample is within 1 cm of the corner; the approximate pass misses some.
            assert!(tracked.len() == samples.len() || !exact && tracked.len() > samples.len() / 4);
            for (a, b) in tracked.iter().zip(&fresh) {
                assert_eq!((a.p, a.q, a.n, a.dist2), (b.p, b.q, b.n, b.dist2));
            }
            motion = nudge * motion;
        }
    }

    #[test]
    fn trimming_keeps_the_closest_in_order() {
        let pair = |d: f64| Pair {
            p: Point3::origin(),
            q: Point3::origin(),
            n: Vector3::z(),
            dist2: d,
            reference: false,
        };
        let pairs: Vec<Pair> = [5.0, 1.0, 4.0, 2.0, 3.0].into_iter().map(pair).collect();
        let kept: Vec<f64> = trim(pairs.clone(), 0.6).iter().map(|c| c.dist2).collect();
        assert_eq!(kept, vec![1.0, 2.0, 3.0]);
        assert_eq!(trim(pairs, 1.0).len(), 5);
    }

    #[test]
    fn robust_scale_ignores_outliers() {
        let mut r = vec![0.001, -0.001, 0.001, -0.001, 0.001];
        r.extend([1.0, -5.0]);
        assert!((robust_scale(&r) - MAD_TO_SIGMA * 0.001).abs() < 1e-15);
        assert_eq!(robust_scale(&[]), 0.0);
    }

    #[test]
    fn sampling_is_seeded_sorted_and_distinct() {
        let a = sample_indices(1000, 100, 7);
        assert_eq!(a, sample_indices(1000, 100, 7));
        assert_ne!(a, sample_indices(1000, 100, 8));
        assert!(a.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(sample_indices(10, 0, 1), (0..10).collect::<Vec<_>>());
        assert_eq!(sample_indices(10, 50, 1).len(), 10);
    }
}
