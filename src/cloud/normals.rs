//! Surface normals by principal component analysis of each point's k nearest neighbours, and
//! `PointIndex`, the kd-tree over a cloud that normal estimation and ICP share.
//!
//! The normal of a point is the eigenvector of the smallest eigenvalue of the covariance of its
//! neighbourhood (the point itself plus up to `k - 1` others within `max_radius_m`). Normals are
//! unit vectors in the cloud's frame.
//!
//! **Fallback:** a point whose normal is undefined gets the zero vector. That happens when the
//! point is not finite, when fewer than `MIN_NEIGHBOURS` points lie in its neighbourhood, or
//! when the neighbourhood is collinear or coincident (the two smallest eigenvalues vanish next to
//! the largest). Consumers (the grasp planner, ICP) must skip zero normals.
//!
//! **Orientation:** with a viewpoint, every normal points toward it (`n · (viewpoint - p) >= 0`),
//! which for a 2.5D cloud means out of the surface toward the sensor. Without one, normals point
//! into the upper half space (`n.z >= 0`, world up), ties broken toward `+y` and then `+x`, so the
//! result is still deterministic.
//!
//! Estimation runs in parallel with rayon; each normal depends only on its own index, so the
//! result does not depend on the number of threads.

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::SymmetricEigen;
use rayon::prelude::*;

use crate::math::{Matrix3, Point3, UnitQuat, Vector3};

/// Fewest points (the query point included) from which a normal is estimated.
pub(crate) const MIN_NEIGHBOURS: usize = 3;

/// Subtrees at least this large are built in parallel (kiddo builds the same tree either way).
const PARALLEL_BUILD_MIN_POINTS: usize = 8192;

/// Relative size (against the largest eigenvalue) below which the middle eigenvalue of a
/// neighbourhood's covariance counts as zero: the neighbourhood is a line or a single spot.
const COLLINEAR_RATIO: f64 = 1e-12;

/// Settings of [`estimate_normals`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct NormalSettings {
    /// Neighbourhood size, the point itself included. Default 16. Values below
    /// `MIN_NEIGHBOURS` give zero normals everywhere.
    pub k: usize,
    /// Neighbours farther than this are ignored, metres. Default 0.02 (2 cm). A negative or NaN
    /// radius finds no neighbours (all normals zero).
    pub max_radius_m: f64,
}

impl Default for NormalSettings {
    fn default() -> Self {
        NormalSettings {
            k: 16,
            max_radius_m: 0.02,
        }
    }
}

/// Why a `PointIndex` could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IndexError {
    /// The kd-tree stores `u32` item indices.
    #[error("{found} points do not fit a kd-tree with 32-bit indices (at most {max})")]
    TooManyPoints {
        /// Points offered.
        found: usize,
        /// The largest supported count.
        max: usize,
    },
    /// The kd-tree library refused the points.
    #[error("kd-tree construction failed: {0}")]
    Construction(String),
}

/// A kd-tree (kiddo `ImmutableKdTree`, squared euclidean metric) over the finite points of a
/// slice, built once and queried many times. Indices it returns refer to the original slice;
/// non-finite points are left out of the tree and never returned.
///
/// The tree splits its cells on x, y, z in turn. A 2.5D scan is mostly thin surfaces (a table
/// top), and cells split across the thin direction make every query near the surface visit both
/// halves; so the points are stored rotated (distances do not change) such that the cloud's
/// thinnest principal direction lies along the cell diagonal (1, 1, 1)/√3, where every split cuts
/// the surface. On the table-top scenes of the tests this makes nearest-neighbour queries 2-4x
/// faster.
pub(crate) struct PointIndex {
    /// `None` when the slice has no finite point.
    tree: Option<ImmutableKdTree<f64, 3>>,
    /// Tree item → index in the original slice.
    original: Vec<u32>,
    /// Rotation applied to points and queries before they meet the tree.
    frame: Matrix3,
}

impl std::fmt::Debug for PointIndex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PointIndex").field("len", &self.len()).finish()
    }
}

impl PointIndex {
    /// Builds the index over the finite points of `points` (metres, any frame).
    ///
    /// # Errors
    /// [`IndexError::TooManyPoints`] beyond `u32::MAX` points; [`IndexError::Construction`] if the
    /// kd-tree library fails.
    pub(crate) fn new(points: &[Point3]) -> Result<PointIndex, IndexError> {
        if points.len() > u32::MAX as usize {
            return Err(IndexError::TooManyPoints {
                found: points.len(),
                max: u32::MAX as usize,
            });
        }
        let original: Vec<u32> = (0..points.len())
            .filter(|&i| is_finite(&points[i]))
            .map(|i| i as u32)
            .collect();
        let frame = diagonal_frame(original.iter().map(|&i| &points[i as usize]));
        let coords: Vec<[f64; 3]> = original
            .iter()
            .map(|&i| rotated(&frame, &points[i as usize]))
            .collect();
        let tree = if coords.is_empty() {
            None
        } else {
            let tree = ImmutableKdTree::<f64, 3>::builder()
                .with_parallel_construction_threshold(PARALLEL_BUILD_MIN_POINTS)
                .build_from_slice(&coords)
                .map_err(|e| IndexError::Construction(e.to_string()))?;
            Some(tree)
        };
        Ok(PointIndex {
            tree,
            original,
            frame,
        })
    }

    /// Number of indexed (finite) points.
    pub(crate) fn len(&self) -> usize {
        self.original.len()
    }

    /// The nearest indexed point to `query`: `(index in the original slice, squared distance m²)`,
    /// or `None` when the index is empty or `query` is not finite.
    #[cfg(test)]
    pub(crate) fn nearest(&self, query: &Point3) -> Option<(usize, f64)> {
        let tree = self.tree.as_ref()?;
        if !is_finite(query) {
            return None;
        }
        let hit = tree
            .query(&rotated(&self.frame, query))
            .nearest_one::<SquaredEuclidean<f64>>()
            .execute();
        Some((self.original[hit.item as usize] as usize, hit.distance))
    }

    /// An approximate nearest indexed point to `query`: the closest point of the kd-tree leaf
    /// that `query` falls in, `(index in the original slice, squared distance m²)`; `None` when
    /// the index is empty or `query` is not finite. Never closer than [`Self::nearest`], often
    /// the same, several times cheaper.
    pub(crate) fn approx_nearest(&self, query: &Point3) -> Option<(usize, f64)> {
        let tree = self.tree.as_ref()?;
        if !is_finite(query) {
            return None;
        }
        let hit = tree
            .query(&rotated(&self.frame, query))
            .nearest_one::<SquaredEuclidean<f64>>()
            .approx()
            .execute();
        Some((self.original[hit.item as usize] as usize, hit.distance))
    }

    /// The nearest indexed point to `query` if one lies within `radius_m` (inclusive):
    /// `(index in the original slice, squared distance m²)`. Cheaper than [`Self::nearest`] for
    /// queries far from every point, whose search the radius cuts short.
    pub(crate) fn nearest_within_radius(&self, query: &Point3, radius_m: f64) -> Option<(usize, f64)> {
        let tree = self.tree.as_ref()?;
        if !is_finite(query) || radius_m.is_nan() || radius_m < 0.0 {
            return None;
        }
        let hits = tree
            .query(&rotated(&self.frame, query))
            .nearest_n::<SquaredEuclidean<f64>>(NonZeroUsize::MIN)
            .within(radius_m * radius_m)
            .execute();
        hits.first()
            .map(|h| (self.original[h.item as usize] as usize, h.distance))
    }

    /// Clears `out` and fills it with the original indices of up to `k` indexed points within
    /// `radius_m` of `query` (inclusive), nearest first. Nothing is found for a non-finite query.
    pub(crate) fn nearest_within(&self, query: &Point3, k: usize, radius_m: f64, out: &mut Vec<usize>) {
        out.clear();
        let (Some(tree), Some(k)) = (self.tree.as_ref(), NonZeroUsize::new(k)) else {
            return;
        };
        if !is_finite(query) || radius_m.is_nan() || radius_m < 0.0 {
            return;
        }
        let hits = tree
            .query(&rotated(&self.frame, query))
            .nearest_n::<SquaredEuclidean<f64>>(k)
            .within(radius_m * radius_m)
            .execute();
        out.extend(hits.iter().map(|h| self.original[h.item as usize] as usize));
    }
}

/// A plane fitted to a point's neighbourhood (see the [module documentation](self)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalPlane {
    /// Unit normal, oriented as in [`estimate_normals`]; the zero vector where undefined.
    pub normal: Vector3,
    /// Centroid of the neighbourhood, metres, same frame as the points (the point itself where the
    /// normal is zero). The plane through it averages the points' noise, so it is a better
    /// reference for point-to-plane distances than the noisy point.
    pub centroid: Point3,
}

/// Estimates one normal per point (same order as `points`), as described in the
/// [module documentation](self): unit vectors, oriented toward `viewpoint` when given, and the
/// zero vector where the neighbourhood does not define a plane.
///
/// Never panics; an empty slice gives an empty vector.
pub fn estimate_normals(
    points: &[Point3],
    settings: &NormalSettings,
    viewpoint: Option<Point3>,
) -> Vec<Vector3> {
    estimate_local_planes(points, settings, viewpoint)
        .into_iter()
        .map(|p| p.normal)
        .collect()
}

/// The local plane (normal and neighbourhood centroid) of every point, same order as `points`;
/// normals exactly as [`estimate_normals`] gives them.
pub fn estimate_local_planes(
    points: &[Point3],
    settings: &NormalSettings,
    viewpoint: Option<Point3>,
) -> Vec<LocalPlane> {
    match PointIndex::new(points) {
        Ok(index) => estimate_local_planes_indexed(points, &index, settings, viewpoint),
        // More than u32::MAX points: no tree, no neighbourhoods.
        Err(_) => points
            .iter()
            .map(|&p| LocalPlane {
                normal: Vector3::zeros(),
                centroid: p,
            })
            .collect(),
    }
}

/// [`estimate_local_planes`] with a prebuilt index of the same `points`.
pub(crate) fn estimate_local_planes_indexed(
    points: &[Point3],
    index: &PointIndex,
    settings: &NormalSettings,
    viewpoint: Option<Point3>,
) -> Vec<LocalPlane> {
    (0..points.len())
        .into_par_iter()
        .map_init(
            || Vec::with_capacity(settings.k),
            |neighbours, i| local_plane_at(points, index, i, settings, viewpoint, neighbours),
        )
        .collect()
}

/// The local plane of point `i` alone, exactly as [`estimate_local_planes_indexed`] gives it
/// (`index` is built over `points`; `neighbours` is scratch space). For callers that need the
/// planes of only some points.
///
/// # Panics
/// When `i` is out of range (a programming error).
pub(crate) fn local_plane_at(
    points: &[Point3],
    index: &PointIndex,
    i: usize,
    settings: &NormalSettings,
    viewpoint: Option<Point3>,
    neighbours: &mut Vec<usize>,
) -> LocalPlane {
    let p = &points[i];
    let undefined = LocalPlane {
        normal: Vector3::zeros(),
        centroid: *p,
    };
    if settings.k < MIN_NEIGHBOURS || !is_finite(p) {
        return undefined;
    }
    index.nearest_within(p, settings.k, settings.max_radius_m, neighbours);
    match pca_plane(neighbours.iter().map(|&j| &points[j])) {
        Some(plane) => LocalPlane {
            normal: orient(plane.normal, p, viewpoint.filter(is_finite)),
            ..plane
        },
        None => undefined,
    }
}

/// The PCA plane (unit normal of arbitrary sign, centroid) of a neighbourhood, or `None` when it
/// has fewer than [`MIN_NEIGHBOURS`] points or is collinear/coincident.
pub(crate) fn pca_plane<'a>(neighbours: impl Iterator<Item = &'a Point3> + Clone) -> Option<LocalPlane> {
    let mut n = 0usize;
    let mut sum = Vector3::zeros();
    for p in neighbours.clone() {
        sum += p.coords;
        n += 1;
    }
    if n < MIN_NEIGHBOURS {
        return None;
    }
    let mean = sum / n as f64;
    let mut cov = Matrix3::zeros();
    for p in neighbours {
        let d = p.coords - mean;
        cov += d * d.transpose();
    }
    pca_normal(&cov).map(|normal| LocalPlane {
        normal,
        centroid: Point3::from(mean),
    })
}

/// The PCA normal of a neighbourhood from its covariance `cov`: the unit eigenvector of the
/// smallest eigenvalue (nalgebra's symmetric eigen-decomposition), or `None` when `cov` is not
/// finite or (numerically) of rank below 2, i.e. the points are collinear. Not
/// [`crate::cloud::smooth::smallest_eigenvector`], the smoothing's closed-form solver on a packed
/// matrix, which refuses a smallest eigenvalue that is not unique instead: the two differ in which
/// neighbourhoods they refuse and in the last bits, so each stage keeps its own.
fn pca_normal(cov: &Matrix3) -> Option<Vector3> {
    if !cov.iter().all(|v| v.is_finite()) {
        return None;
    }
    let eig = SymmetricEigen::new(*cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let (mid, max) = (eig.eigenvalues[order[1]], eig.eigenvalues[order[2]]);
    if max <= 0.0 || mid <= COLLINEAR_RATIO * max {
        return None;
    }
    let v = eig.eigenvectors.column(order[0]).into_owned();
    let norm = v.norm();
    (norm > 0.0 && norm.is_finite()).then(|| v / norm)
}

/// Flips `n` toward the viewpoint, or into the canonical hemisphere without one.
fn orient(n: Vector3, p: &Point3, viewpoint: Option<Point3>) -> Vector3 {
    let flip = match viewpoint {
        Some(v) => n.dot(&(v - p)) < 0.0,
        None => {
            // z first, then y, then x decide; exact zeros fall through to the next axis.
            let key = if n.z != 0.0 {
                n.z
            } else if n.y != 0.0 {
                n.y
            } else {
                n.x
            };
            key < 0.0
        }
    };
    if flip { -n } else { n }
}

/// `frame * p` as the tree's coordinate array.
fn rotated(frame: &Matrix3, p: &Point3) -> [f64; 3] {
    let q = frame * p.coords;
    [q.x, q.y, q.z]
}

/// The rotation taking the thinnest principal direction of `points` onto (1, 1, 1)/√3 (identity
/// when the points do not define one). Sums run in order, so the result is deterministic.
fn diagonal_frame<'a>(points: impl Iterator<Item = &'a Point3> + Clone) -> Matrix3 {
    let diagonal = Vector3::repeat(1.0).normalize();
    let Some(thin) = pca_plane(points).map(|plane| plane.normal) else {
        return Matrix3::identity();
    };
    let thin = if thin.dot(&diagonal) < 0.0 { -thin } else { thin };
    UnitQuat::rotation_between(&thin, &diagonal)
        .map_or(Matrix3::identity(), |r| r.to_rotation_matrix().into_inner())
}

fn is_finite(p: &Point3) -> bool {
    p.x.is_finite() && p.y.is_finite() && p.z.is_finite()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn angle(a: &Vector3, b: &Vector3) -> f64 {
        a.dot(b).clamp(-1.0, 1.0).acos()
    }

    #[test]
    fn tilted_plane_gets_its_analytic_normal_toward_the_viewpoint() {
        // Plane through (0.1, 0.2, 0.3) with normal n, sampled on a jittered grid.
        let n = Vector3::new(0.3, -0.5, 1.0).normalize();
        let u = crate::math::any_orthogonal(&n);
        let v = n.cross(&u);
        let origin = Point3::new(0.1, 0.2, 0.3);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut points = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                let a = i as f64 * 0.005 + rng.random_range(-0.001..0.001);
                let b = j as f64 * 0.005 + rng.random_range(-0.001..0.001);
                points.push(origin + u * a + v * b);
            }
        }
        // Viewpoint on the negative side: every normal must point to -n.
        let viewpoint = origin - n * 1.0;
        let normals = estimate_normals(&points, &NormalSettings::default(), Some(viewpoint));
        assert_eq!(normals.len(), points.len());
        for m in &normals {
            assert!(angle(m, &-n) < 1e-9, "normal {m:?} is not -n");
        }
    }

    #[test]
    fn sphere_normals_are_radial() {
        let centre = Point3::new(0.2, -0.1, 0.5);
        let radius = 0.05;
        // Fibonacci sphere: near-uniform, deterministic.
        let count = 4000;
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let points: Vec<Point3> = (0..count)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / count as f64;
                let r = (1.0 - z * z).sqrt();
                let phi = golden * i as f64;
                centre + Vector3::new(r * phi.cos(), r * phi.sin(), z) * radius
            })
            .collect();
        let normals = estimate_normals(
            &points,
            &NormalSettings {
                k: 10,
                max_radius_m: 0.02,
            },
            Some(centre),
        );
        // Toward the centre (viewpoint inside): the inward radial direction.
        let errors: Vec<f64> = points
            .iter()
            .zip(&normals)
            .map(|(p, m)| angle(m, &(centre - p).normalize()))
            .collect();
        let worst = errors.iter().fold(0.0f64, |a, &b| a.max(b));
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        // PCA gives the radial direction at the neighbourhood's centroid, which on this 2.8 mm
        // lattice sits up to ~1 mm from the point itself: 1 mm / 50 mm ≈ 1.1°.
        assert!(
            worst < 2f64.to_radians(),
            "worst deviation {}°",
            worst.to_degrees()
        );
        assert!(mean < 1f64.to_radians(), "mean deviation {}°", mean.to_degrees());
    }

    #[test]
    fn without_viewpoint_normals_point_up() {
        let points: Vec<Point3> = (0..100)
            .map(|i| Point3::new((i % 10) as f64 * 0.01, (i / 10) as f64 * 0.01, 0.0))
            .collect();
        for m in estimate_normals(&points, &NormalSettings::default(), None) {
            assert_eq!(m, Vector3::z());
        }
    }

    #[test]
    fn degenerate_neighbourhoods_give_zero_normals() {
        // A line, a single repeated point, isolated points, a NaN, and k too small.
        let line: Vec<Point3> = (0..50).map(|i| Point3::new(i as f64 * 0.001, 0.0, 0.0)).collect();
        assert!(
            estimate_normals(&line, &NormalSettings::default(), None)
                .iter()
                .all(|n| *n == Vector3::zeros())
        );
        let same = vec![Point3::new(1.0, 2.0, 3.0); 40];
        assert!(
            estimate_normals(&same, &NormalSettings::default(), None)
                .iter()
                .all(|n| *n == Vector3::zeros())
        );
        let sparse: Vec<Point3> = (0..10)
            .map(|i| Point3::new(i as f64, 0.0, (i * i) as f64))
            .collect();
        assert!(
            estimate_normals(&sparse, &NormalSettings::default(), None)
                .iter()
                .all(|n| *n == Vector3::zeros())
        );
        let mut plane: Vec<Point3> = (0..100)
            .map(|i| Point3::new((i % 10) as f64 * 0.01, (i / 10) as f64 * 0.01, 0.0))
            .collect();
        plane[5] = Point3::new(f64::NAN, 0.0, 0.0);
        let normals = estimate_normals(&plane, &NormalSettings::default(), None);
        assert_eq!(normals[5], Vector3::zeros());
        assert_eq!(normals[6], Vector3::z());
        let tiny_k = NormalSettings {
            k: 2,
            ..Default::default()
        };
        assert!(
            estimate_normals(&plane, &tiny_k, None)
                .iter()
                .all(|n| *n == Vector3::zeros())
        );
        assert!(estimate_normals(&[], &NormalSettings::default(), None).is_empty());
    }

    /// A jittered paraboloid patch z = 2(x² + y²) around the origin: curved, no equidistant ties.
    fn patch(seed: u64) -> Vec<Point3> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..900)
            .map(|i| {
                let x = (i % 30) as f64 * 0.004 - 0.06 + rng.random_range(-0.001..0.001);
                let y = (i / 30) as f64 * 0.004 - 0.06 + rng.random_range(-0.001..0.001);
                Point3::new(x, y, 2.0 * (x * x + y * y))
            })
            .collect()
    }

    #[test]
    fn local_plane_centroids_average_the_noise() {
        // A plane z = 0 with σ = 1 mm noise: the centroids of 16 neighbours sit ~4x closer to it.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let normal = rand_distr::Normal::new(0.0, 0.001).unwrap();
        let points: Vec<Point3> = (0..2500)
            .map(|i| {
                let z = rand_distr::Distribution::sample(&normal, &mut rng);
                Point3::new((i % 50) as f64 * 0.004, (i / 50) as f64 * 0.004, z)
            })
            .collect();
        let planes = estimate_local_planes(
            &points,
            &NormalSettings::default(),
            Some(Point3::new(0.1, 0.1, 1.0)),
        );
        let rms = |v: &mut dyn Iterator<Item = f64>| {
            let (s, n) = v.fold((0.0, 0usize), |(s, n), z| (s + z * z, n + 1));
            (s / n as f64).sqrt()
        };
        let raw = rms(&mut points.iter().map(|p| p.z));
        let centred = rms(&mut planes.iter().map(|p| p.centroid.z));
        assert!(centred < raw / 3.0, "centroid rms {centred} vs point rms {raw}");
        assert!(
            planes.iter().all(|p| p.normal.z > 0.9),
            "normals toward the viewpoint above"
        );
        let normals = estimate_normals(
            &points,
            &NormalSettings::default(),
            Some(Point3::new(0.1, 0.1, 1.0)),
        );
        assert!(planes.iter().zip(&normals).all(|(p, n)| p.normal == *n));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig {
            cases: 24,
            rng_seed: proptest::test_runner::RngSeed::Fixed(5),
            failure_persistence: None,
            ..Default::default()
        })]

        /// Moving the cloud and viewpoint rigidly rotates the normals with them.
        #[test]
        fn normals_follow_rigid_motions(
            axis_angle in proptest::array::uniform3(-3.0f64..3.0),
            shift in proptest::array::uniform3(-2.0f64..2.0),
        ) {
            let motion = crate::math::Iso3::new(Vector3::from(shift), Vector3::from(axis_angle));
            let points = patch(1);
            let viewpoint = Point3::new(0.02, -0.03, 0.5);
            let settings = NormalSettings::default();
            let before = estimate_normals(&points, &settings, Some(viewpoint));
            let moved: Vec<Point3> = points.iter().map(|p| motion * p).collect();
            let after = estimate_normals(&moved, &settings, Some(motion * viewpoint));
            for (b, a) in before.iter().zip(&after) {
                proptest::prop_assert!(b.norm() > 0.5, "patch normals are defined");
                proptest::prop_assert!((motion.rotation * b - a).norm() < 1e-9, "{b:?} moved is not {a:?}");
            }
        }
    }

    #[test]
    fn index_skips_non_finite_points_and_maps_back() {
        let points = vec![
            Point3::new(f64::NAN, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, f64::INFINITY, 0.0),
            Point3::new(2.0, 0.0, 0.0),
        ];
        let index = PointIndex::new(&points).unwrap();
        assert_eq!(index.len(), 2);
        let (i, d2) = index.nearest(&Point3::new(1.9, 0.0, 0.0)).unwrap();
        assert_eq!(i, 3);
        assert!((d2 - 0.01).abs() < 1e-12);
        let mut out = Vec::new();
        index.nearest_within(&Point3::origin(), 5, 1.5, &mut out);
        assert_eq!(out, vec![1]);
        assert_eq!(
            index
                .nearest_within_radius(&Point3::new(1.4, 0.0, 0.0), 0.5)
                .map(|h| h.0),
            Some(1)
        );
        assert_eq!(
            index.nearest_within_radius(&Point3::new(1.5, 0.3, 0.0), 0.5),
            None
        );
        assert_eq!(
            index.approx_nearest(&Point3::new(2.2, 0.0, 0.0)).map(|h| h.0),
            Some(3)
        );
        assert_eq!(index.nearest(&Point3::new(f64::NAN, 0.0, 0.0)), None);
        assert_eq!(index.approx_nearest(&Point3::new(0.0, f64::NAN, 0.0)), None);
        assert!(PointIndex::new(&[]).unwrap().nearest(&Point3::origin()).is_none());
    }
}
