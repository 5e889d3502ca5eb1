//! Planes and RANSAC plane fitting (Fischler & Bolles 1981), used for the table (here) and for the
//! objects' top surfaces (in [`crate::grasp`]).

use crate::cloud::grid::is_finite_point;
use crate::math::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The plane `normal · p = offset` (unit normal, offset in metres, in the cloud's frame).
///
/// # Examples
///
/// ```
/// use graspsim::math::{Point3, Vector3};
/// use graspsim::segment::Plane;
///
/// // A table top 75 cm above the floor, given with an unnormalised normal: scaled together.
/// let table = Plane::new(Vector3::new(0.0, 0.0, 2.0), 1.5).unwrap();
/// assert_eq!((table.normal, table.offset), (Vector3::z(), 0.75));
/// // Signed distances in metres, positive on the side the normal points to (up).
/// assert!((table.signed_distance(&Point3::new(0.3, -0.2, 0.80)) - 0.05).abs() < 1e-12);
/// assert!(table.flipped().signed_distance(&Point3::new(0.0, 0.0, 0.80)) < 0.0);
///
/// // The least-squares plane of points on it (the normal's sign is arbitrary).
/// let points: Vec<Point3> = (0..100)
///     .map(|i| Point3::new((i % 10) as f64 * 0.02, (i / 10) as f64 * 0.02, 0.75))
///     .collect();
/// let fit = Plane::from_points_least_squares(&points).unwrap();
/// assert!(fit.normal.z.abs() > 1.0 - 1e-9);
/// assert!(points.iter().all(|p| fit.signed_distance(p).abs() < 1e-9));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vector3,
    /// Offset d, metres: the signed distance of the frame's origin is `-d`.
    pub offset: f64,
}

impl Plane {
    /// The plane `normal · p = offset` with `normal` normalised (the offset is scaled with it);
    /// `None` when the normal is zero or anything is non-finite.
    pub fn new(normal: Vector3, offset: f64) -> Option<Plane> {
        let len = normal.norm();
        (len > 1e-12 && len.is_finite() && offset.is_finite()).then(|| Plane {
            normal: normal / len,
            offset: offset / len,
        })
    }

    /// The plane through `point` with the given normal (normalised); `None` when degenerate.
    pub(crate) fn from_point_normal(point: &Point3, normal: &Vector3) -> Option<Plane> {
        let n = normal.try_normalize(1e-12)?;
        Plane::new(n, n.dot(&point.coords))
    }

    /// The plane through three points (normal along `(b - a) × (c - a)`); `None` when they are
    /// (nearly) collinear.
    pub(crate) fn from_three_points(a: &Point3, b: &Point3, c: &Point3) -> Option<Plane> {
        let n = (b - a).cross(&(c - a));
        let scale = (b - a).norm_squared().max((c - a).norm_squared());
        let area2 = n.norm_squared();
        if area2.is_nan() || area2 <= 1e-18 * scale * scale {
            return None;
        }
        Plane::from_point_normal(a, &n)
    }

    /// Signed distance of `p` from the plane, metres (positive on the side the normal points to).
    #[inline]
    pub fn signed_distance(&self, p: &Point3) -> f64 {
        self.normal.dot(&p.coords) - self.offset
    }

    /// The orthogonal projection of `p` onto the plane.
    #[cfg(test)]
    pub(crate) fn project(&self, p: &Point3) -> Point3 {
        p - self.normal * self.signed_distance(p)
    }

    /// The same plane with the normal reversed.
    pub fn flipped(&self) -> Plane {
        Plane {
            normal: -self.normal,
            offset: -self.offset,
        }
    }

    /// The plane with its normal turned toward `p` (unchanged when `p` lies on it).
    pub(crate) fn facing(&self, p: &Point3) -> Plane {
        if self.signed_distance(p) < 0.0 {
            self.flipped()
        } else {
            *self
        }
    }

    /// Total least-squares plane (PCA: through the centroid, normal along the smallest principal
    /// axis) of the finite points; `None` with fewer than three finite points or when they are
    /// collinear. The normal's sign is arbitrary.
    pub fn from_points_least_squares(points: &[Point3]) -> Option<Plane> {
        least_squares(points.iter().filter(|p| is_finite_point(p)))
    }
}

/// PCA plane of the points yielded by `iter` (all finite).
fn least_squares<'a>(iter: impl Iterator<Item = &'a Point3> + Clone) -> Option<Plane> {
    let mut n = 0usize;
    let mut first = None;
    let mut sum = Vector3::zeros();
    for p in iter.clone() {
        let f = *first.get_or_insert(*p);
        sum += p - f;
        n += 1;
    }
    let first = first?;
    if n < 3 {
        return None;
    }
    let centroid = first + sum / n as f64;
    // The six distinct sums of the covariance, each in point order (as `d * dᵀ` summed as
    // matrices gives them, at a third of the cost).
    let mut c = [0.0f64; 6];
    for p in iter {
        let d = p - centroid;
        let (x, y, z) = (d.x, d.y, d.z);
        c[0] += x * x;
        c[1] += x * y;
        c[2] += x * z;
        c[3] += y * y;
        c[4] += y * z;
        c[5] += z * z;
    }
    let mut cov = nalgebra::Matrix3::new(c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5]);
    cov /= n as f64;
    let eig = nalgebra::SymmetricEigen::new(cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let (l0, l1) = (eig.eigenvalues[order[0]], eig.eigenvalues[order[1]]);
    let spread = eig.eigenvalues.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if spread.is_nan() || spread <= 0.0 || (l1 - l0) <= 1e-12 * spread {
        return None;
    }
    let normal = eig.eigenvectors.column(order[0]).into_owned();
    Plane::from_point_normal(&centroid, &normal)
}

/// Settings of `fit_plane_ransac`.
///
/// # Examples
///
/// The segmentation finds the table with these settings ([`crate::segment::SegmentSettings`]'s
/// `ransac`, for [`crate::segment::TableModel::Detect`]): here with a 3 mm inlier threshold and
/// its own seed, on a synthetic scan of five objects on a table (world frame, metres). The table
/// is the plane z = 0, its normal turned up toward the sensor.
///
/// ```
/// use graspsim::cloud::synthetic::synthetic_table_scene;
/// use graspsim::segment::{RansacSettings, SegmentSettings, segment};
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let (cloud, truth) = synthetic_table_scene(20_000, 5);
/// let settings = SegmentSettings {
///     ransac: RansacSettings { distance_threshold_m: 0.003, seed: 11, ..RansacSettings::default() },
///     ..SegmentSettings::default()
/// };
/// let found = segment(&cloud, &settings)?;
/// let table = found.table.expect("the table is seen");
/// assert!(table.normal.z > 0.999 && table.offset.abs() < 0.002);
/// assert_eq!(found.objects.len(), truth.len());
/// # Ok(())
/// # }
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RansacSettings {
    /// A point is an inlier when its distance to the plane is at most this, metres. Default 0.005.
    pub distance_threshold_m: f64,
    /// Most hypotheses tried. Default 200.
    pub max_iterations: usize,
    /// Fewest inliers for a plane to be returned (at least 3 are always needed). Default 50.
    pub min_inliers: usize,
    /// Seed of the hypothesis sampler (ChaCha8); equal inputs and seeds give equal results.
    /// Default 0.
    pub seed: u64,
    /// When set, only planes whose normal is within the angle (radians) of the axis (either sign)
    /// are accepted; the axis need not be unit length (a zero axis turns the constraint off).
    /// Default `None`.
    pub normal_constraint: Option<(Vector3, f64)>,
    /// Stop early once a hypothesis with this probability of being outlier-free was seen
    /// (the standard `log(1 - p) / log(1 - w³)` bound). Default 0.999.
    pub confidence: f64,
    /// Hypotheses are scored on at most this many points (a fixed seeded sample) to keep the cost
    /// bounded; the final inliers are taken from all points. 0 means all. Default 4000.
    pub max_scored_points: usize,
}

impl Default for RansacSettings {
    fn default() -> Self {
        RansacSettings {
            distance_threshold_m: 0.005,
            max_iterations: 200,
            min_inliers: 50,
            seed: 0,
            normal_constraint: None,
            confidence: 0.999,
            max_scored_points: 4000,
        }
    }
}

/// A plane found by RANSAC and its inliers.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PlaneFit {
    /// The plane, refined by least squares on the inliers (normal sign arbitrary).
    pub plane: Plane,
    /// Indices (into the input slice) of the points within the distance threshold, ascending.
    pub inliers: Vec<usize>,
}

/// The dominant plane of the finite points: seeded RANSAC over three-point hypotheses, scored on a
/// fixed sample, refined twice by least squares on the inliers. `None` when no plane with
/// `min_inliers` inliers (and within the normal constraint) was found, or the input has fewer than
/// three finite points or a non-positive threshold.
pub(crate) fn fit_plane_ransac(points: &[Point3], settings: &RansacSettings) -> Option<PlaneFit> {
    let all: Vec<usize> = (0..points.len()).collect();
    fit_plane_ransac_subset(points, &all, settings)
}

/// [`fit_plane_ransac`] restricted to `points[i]` for `i` in `indices` (out-of-range indices are
/// ignored); the inliers index into `points`.
pub(crate) fn fit_plane_ransac_subset(
    points: &[Point3],
    indices: &[usize],
    settings: &RansacSettings,
) -> Option<PlaneFit> {
    let thr = settings.distance_threshold_m;
    if !(thr.is_finite() && thr > 0.0) {
        return None;
    }
    let pool: Vec<usize> = indices
        .par_iter()
        .with_min_len(8192)
        .copied()
        .filter(|&i| i < points.len() && is_finite_point(&points[i]))
        .collect();
    if pool.len() < 3 {
        return None;
    }
    let constraint = settings.normal_constraint.and_then(|(axis, angle)| {
        let a = axis.try_normalize(1e-12)?;
        angle
            .is_finite()
            .then_some((a, angle.clamp(0.0, std::f64::consts::FRAC_PI_2).cos()))
    });
    let accepts = |p: &Plane| constraint.is_none_or(|(a, cos_max)| p.normal.dot(&a).abs() >= cos_max - 1e-12);
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    let scored: Vec<Point3> = if settings.max_scored_points > 0 && pool.len() > settings.max_scored_points {
        rand::seq::index::sample(&mut rng, pool.len(), settings.max_scored_points)
            .into_iter()
            .map(|j| points[pool[j]])
            .collect()
    } else {
        pool.iter().map(|&i| points[i]).collect()
    };
    // The scored points as coordinate columns: the count below runs over them without
    // branches, which the compiler vectorises (the same arithmetic as `signed_distance`).
    let (sx, sy, sz): (Vec<f64>, Vec<f64>, Vec<f64>) = (
        scored.iter().map(|p| p.x).collect(),
        scored.iter().map(|p| p.y).collect(),
        scored.iter().map(|p| p.z).collect(),
    );
    let count = |p: &Plane| -> usize {
        let (nx, ny, nz, d) = (p.normal.x, p.normal.y, p.normal.z, p.offset);
        sx.iter()
            .zip(&sy)
            .zip(&sz)
            .map(|((&x, &y), &z)| ((nx * x + ny * y + nz * z - d).abs() <= thr) as usize)
            .sum()
    };

    // Hypotheses are drawn in order, as one sequential loop would draw them, and scored in
    // batches in parallel; the scores are then taken in order with the sequential rule (the
    // first strictly better one wins, the adaptive bound stops the loop), so the result does not
    // depend on the thread count. Hypotheses drawn beyond the stop are discarded.
    let batch = (4 * rayon::current_num_threads()).max(8);
    let mut best: Option<(usize, Plane)> = None;
    let mut needed = settings.max_iterations;
    let log_fail = (1.0 - settings.confidence.clamp(0.0, 1.0 - 1e-12)).ln();
    let mut it = 0;
    while it < needed {
        let hypotheses: Vec<Option<Plane>> = (0..batch.min(needed - it))
            .map(|_| {
                let a = rng.random_range(0..pool.len());
                let b = rng.random_range(0..pool.len());
                let c = rng.random_range(0..pool.len());
                if a == b || b == c || a == c {
                    return None;
                }
                Plane::from_three_points(&points[pool[a]], &points[pool[b]], &points[pool[c]])
                    .filter(|h| accepts(h))
            })
            .collect();
        let scores: Vec<Option<(usize, Plane)>> =
            hypotheses.par_iter().map(|h| h.map(|h| (count(&h), h))).collect();
        for score in scores {
            if it >= needed {
                break;
            }
            it += 1;
            let Some((n, h)) = score else {
                continue;
            };
            if best.is_none_or(|(bn, _)| n > bn) {
                best = Some((n, h));
                let w = n as f64 / scored.len() as f64;
                let miss = 1.0 - w * w * w;
                if miss <= 0.0 {
                    needed = it;
                } else if miss < 1.0 {
                    let k = log_fail / miss.ln();
                    if k.is_finite() && k >= 0.0 {
                        needed = needed.min(k.ceil() as usize);
                    }
                }
            }
        }
    }
    let (_, mut plane) = best?;
    // In parallel over the whole pool; rayon's collect keeps the pool's order.
    let inliers_of = |p: &Plane| -> Vec<usize> {
        pool.par_iter()
            .with_min_len(8192)
            .copied()
            .filter(|&i| p.signed_distance(&points[i]).abs() <= thr)
            .collect()
    };
    let mut inliers = inliers_of(&plane);
    for _ in 0..2 {
        let Some(refined) = least_squares(inliers.iter().map(|&i| &points[i])) else {
            break;
        };
        if !accepts(&refined) {
            break;
        }
        let next = inliers_of(&refined);
        // The refit is the better plane of these inliers (a three-point hypothesis can be tilted
        // by half a degree and still hold a whole table within the threshold); it may lose a few
        // inliers at the band's edges, or the stray points that only the tilted band held, but
        // not most of them.
        if 2 * next.len() < inliers.len() {
            break;
        }
        plane = refined;
        inliers = next;
    }
    inliers.sort_unstable();
    inliers.dedup();
    (inliers.len() >= settings.min_inliers.max(3)).then_some(PlaneFit { plane, inliers })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::Rng;
    use rand_distr::{Distribution, Normal};

    /// Points on a random plane (noise `sigma`) plus uniform outliers in a cube.
    fn plane_scene(
        normal: Vector3,
        offset: f64,
        n_in: usize,
        n_out: usize,
        sigma: f64,
        seed: u64,
    ) -> Vec<Point3> {
        let plane = Plane::new(normal, offset).unwrap();
        let u = crate::math::any_orthogonal(&plane.normal);
        let v = plane.normal.cross(&u);
        let origin = Point3::from(plane.normal * plane.offset);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, sigma.max(1e-12)).unwrap();
        let mut pts = Vec::new();
        for _ in 0..n_in {
            let (a, b) = (rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5));
            pts.push(origin + u * a + v * b + plane.normal * noise.sample(&mut rng));
        }
        for _ in 0..n_out {
            pts.push(
                origin
                    + Vector3::new(
                        rng.random_range(-0.5..0.5),
                        rng.random_range(-0.5..0.5),
                        rng.random_range(-0.5..0.5),
                    ),
            );
        }
        pts
    }

    #[test]
    fn basic_geometry() {
        let p = Plane::new(Vector3::new(0.0, 0.0, 2.0), 2.0).unwrap();
        assert_eq!(p.offset, 1.0);
        assert!((p.signed_distance(&Point3::new(3.0, 4.0, 3.0)) - 2.0).abs() < 1e-12);
        assert_eq!(p.project(&Point3::new(3.0, 4.0, 3.0)), Point3::new(3.0, 4.0, 1.0));
        assert_eq!(p.facing(&Point3::origin()).normal, -Vector3::z());
        assert!(Plane::new(Vector3::zeros(), 1.0).is_none());
        assert!(
            Plane::from_three_points(
                &Point3::origin(),
                &Point3::new(1.0, 0.0, 0.0),
                &Point3::new(2.0, 0.0, 0.0)
            )
            .is_none()
        );
    }

    #[test]
    fn least_squares_recovers_an_exact_plane_and_rejects_lines() {
        let pts = plane_scene(Vector3::new(1.0, 2.0, 3.0), 0.4, 100, 0, 0.0, 1);
        let p = Plane::from_points_least_squares(&pts).unwrap();
        let truth = Plane::new(Vector3::new(1.0, 2.0, 3.0), 0.4).unwrap();
        assert!(p.normal.dot(&truth.normal).abs() > 1.0 - 1e-12);
        assert!(pts.iter().all(|q| p.signed_distance(q).abs() < 1e-9));
        let line: Vec<Point3> = (0..10)
            .map(|i| Point3::new(i as f64, 2.0 * i as f64, 0.0))
            .collect();
        assert!(Plane::from_points_least_squares(&line).is_none());
        assert!(Plane::from_points_least_squares(&line[..2]).is_none());
    }

    #[test]
    fn ransac_bad_input() {
        let s = RansacSettings {
            min_inliers: 3,
            ..Default::default()
        };
        assert!(fit_plane_ransac(&[], &s).is_none());
        assert!(fit_plane_ransac(&[Point3::origin(); 2], &s).is_none());
        assert!(fit_plane_ransac(&[Point3::new(f64::NAN, 0.0, 0.0); 10], &s).is_none());
        let same = vec![Point3::new(1.0, 1.0, 1.0); 20];
        assert!(fit_plane_ransac(&same, &s).is_none());
        let pts = plane_scene(Vector3::z(), 0.0, 200, 0, 0.0, 2);
        assert!(
            fit_plane_ransac(
                &pts,
                &RansacSettings {
                    distance_threshold_m: 0.0,
                    ..s
                }
            )
            .is_none()
        );
        assert!(fit_plane_ransac_subset(&pts, &[0, 1, 5000], &s).is_none());
    }

    #[test]
    fn normal_constraint_skips_the_dominant_plane() {
        // A large wall (normal x) and a smaller floor (normal z).
        let mut pts = plane_scene(Vector3::x(), 0.0, 3000, 0, 0.0005, 3);
        pts.extend(plane_scene(Vector3::z(), -0.6, 1000, 0, 0.0005, 4));
        let free = fit_plane_ransac(&pts, &RansacSettings::default()).unwrap();
        assert!(free.plane.normal.x.abs() > 0.99);
        let s = RansacSettings {
            normal_constraint: Some((Vector3::z(), 0.2)),
            ..Default::default()
        };
        let floor = fit_plane_ransac(&pts, &s).unwrap();
        assert!(floor.plane.normal.z.abs() > 0.99);
        assert!(floor.inliers.iter().all(|&i| i >= 3000));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        #[test]
        fn ransac_recovers_plane_with_outliers(
            nx in -1.0f64..1.0, ny in -1.0f64..1.0, nz in -1.0f64..1.0,
            offset in -1.0f64..1.0, seed in 0u64..1000, frac_out in 0.0f64..0.4,
        ) {
            let normal = Vector3::new(nx, ny, nz);
            prop_assume!(normal.norm() > 0.2);
            let n_out = (1500.0 * frac_out) as usize;
            let pts = plane_scene(normal, offset, 1500, n_out, 0.001, seed);
            let s = RansacSettings { seed, ..Default::default() };
            let fit = fit_plane_ransac(&pts, &s).unwrap();
            let truth = Plane::new(normal, offset).unwrap();
            prop_assert!(fit.plane.normal.dot(&truth.normal).abs() > 0.999);
            let sign = fit.plane.normal.dot(&truth.normal).signum();
            prop_assert!((fit.plane.offset * sign - truth.offset).abs() < 0.002);
            prop_assert!((fit.plane.normal.norm() - 1.0).abs() < 1e-9);
            for &i in &fit.inliers {
                prop_assert!(fit.plane.signed_distance(&pts[i]).abs() <= s.distance_threshold_m);
            }
            let true_inliers = fit.inliers.iter().filter(|&&i| i < 1500).count();
            prop_assert!(true_inliers >= 1490, "only {} true inliers", true_inliers);
            // Deterministic for equal input.
            prop_assert_eq!(fit_plane_ransac(&pts, &s), Some(fit));
        }
    }
}
