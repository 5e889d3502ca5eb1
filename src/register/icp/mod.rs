//! Point-to-plane ICP: aligns a source cloud (the stereo cloud) to a target cloud with normals
//! (the laser cloud, the paper's reference), correcting the calibration error between the two
//! sensors (Richtsfeld & Vincze, section 2, Fig. 3 and 4).
//!
//! Each iteration
//! 1. maps a seeded random subsample of the source through the current transform,
//! 2. pairs every sample with its nearest target point (kd-tree built once; approximate while
//!    the distance is still shrinking, exact after) if that lies within the current
//!    correspondence distance and has a non-zero normal,
//! 3. keeps the `trim_fraction` closest pairs (trimmed ICP: partial overlap, outliers),
//! 4. weights the point-to-plane residuals `r = (p - q) · n` with a robust kernel whose scale is
//!    the residuals' own robust spread (1.4826 · median |r|, floored at `min_kernel_scale_m`),
//! 5. solves the linearised (small-angle) weighted least squares problem, 6x6 normal equations by
//!    Cholesky, about the samples' centroid with rotations scaled by their RMS radius,
//! 6. composes the exact rotation of the solved axis-angle step onto the transform (so the
//!    transform stays a rigid motion), and shrinks the correspondence distance geometrically
//!    from `max_correspondence_m` to `final_correspondence_m`.
//!
//! It stops, converged, at the first step smaller than both tolerances once the distance has
//! reached its final value.
//!
//! Correspondence search and the normal equations run in parallel with rayon, but results are
//! gathered by index and the sums are formed per fixed-size chunk and added in chunk order, so the
//! result is bitwise the same for any number of threads.
//!
//! The code, by concern:
//! - this file: the entry points ([`icp_point_to_plane`], [`icp_point_to_local_planes`],
//!   [`register`]), [`pose_distance`] and the iteration loop (trimming, weighting, acceptance);
//! - `settings`: [`IcpSettings`], [`RobustKernel`], [`ReferencePlane`];
//! - `result`: [`IcpResult`], [`Unobservable`], [`IcpError`];
//! - `checks`: the settings' ranges and the inputs' sizes and finiteness, checked before the loop;
//! - `correspondences`: the seeded source sample, the nearest-neighbour pairs, trimming and the
//!   robust scale;
//! - `solve`: the point-to-plane Gauss-Newton step, its conditioning and the unobservable
//!   motions taken back out.

mod checks;
mod correspondences;
mod result;
mod settings;
mod solve;

use std::sync::OnceLock;

use crate::cloud::PointCloud;
use crate::cloud::normals::{LocalPlane, PointIndex, local_plane_at};
use crate::math::{Iso3, Point3, Vector3};
use checks::{check_inputs, check_normals, check_planes};
use correspondences::{Pair, Track, find_pairs, robust_scale, sample_indices, trim};
use solve::{solve_step, without_motions};

pub use result::{IcpError, IcpResult, Unobservable};
pub use settings::{IcpSettings, ReferencePlane, RobustKernel};

/// Aligns `source` to `target` (metres, each in its own frame) by point-to-plane ICP, starting
/// from `initial` (source → target). `target_normals` has one entry per target point; zero
/// normals are skipped (see [`crate::cloud::normals`]), their sign does not matter.
///
/// Returns the transform mapping source points into the target frame and fit statistics.
///
/// On noisy targets prefer [`icp_point_to_local_planes`] (or [`register`]): the nearest noisy
/// target point tends to lie on the sample's side of the surface, which shrinks the residuals
/// and slows convergence (about 14 instead of 8 iterations on the 1 mm noise test scene; both
/// reach the same accuracy).
///
/// # Errors
/// See [`IcpError`]: bad settings, too few or non-finite points/normals/transform, too few
/// correspondences in some iteration, or a degenerate (under-constrained) scene.
pub fn icp_point_to_plane(
    source: &[Point3],
    target: &[Point3],
    target_normals: &[Vector3],
    initial: &Iso3,
    settings: &IcpSettings,
) -> Result<IcpResult, IcpError> {
    check_inputs(source, target, initial, settings)?;
    check_normals(target, target_normals)?;
    let index = PointIndex::new(target)?;
    run(
        source,
        &index,
        |j| (target[j], target_normals[j]),
        initial,
        settings,
    )
}

/// [`icp_point_to_plane`] with the residual measured to each target point's fitted local plane
/// (through its neighbourhood centroid, see [`crate::cloud::normals::estimate_local_planes`])
/// rather than through the noisy point itself: `r = (p - centroid) · normal`. Correspondences
/// are still found among the target points. On noisy targets this converges in fewer
/// iterations. `target_planes` has one entry per target point.
///
/// # Errors
/// As [`icp_point_to_plane`].
pub fn icp_point_to_local_planes(
    source: &[Point3],
    target: &[Point3],
    target_planes: &[LocalPlane],
    initial: &Iso3,
    settings: &IcpSettings,
) -> Result<IcpResult, IcpError> {
    check_inputs(source, target, initial, settings)?;
    check_planes(target, target_planes)?;
    let index = PointIndex::new(target)?;
    run(
        source,
        &index,
        |j| (target_planes[j].centroid, target_planes[j].normal),
        initial,
        settings,
    )
}

/// ICP on clouds. When `target.normals` has one normal per point, this is
/// [`icp_point_to_plane`] with them; otherwise it is [`icp_point_to_local_planes`] with the
/// target's local planes estimated with `settings.normals` (oriented toward `target.viewpoint`),
/// computed only for the target points that correspondences reach (same values, a fraction of
/// the cost). The target kd-tree is built once for both steps.
///
/// # Errors
/// As [`icp_point_to_plane`].
pub fn register(
    source: &PointCloud,
    target: &PointCloud,
    initial: &Iso3,
    settings: &IcpSettings,
) -> Result<IcpResult, IcpError> {
    check_inputs(&source.points, &target.points, initial, settings)?;
    let index = PointIndex::new(&target.points)?;
    let points = &target.points;
    match &target.normals {
        Some(normals) if normals.len() == target.len() => {
            check_normals(points, normals)?;
            run(
                &source.points,
                &index,
                |j| (points[j], normals[j]),
                initial,
                settings,
            )
        }
        _ => {
            // Only the target points that some correspondence reaches need a plane: compute each
            // on first use. A plane depends on its index alone, so this gives exactly the planes
            // of estimate_local_planes, whatever the thread count.
            let planes: Vec<OnceLock<LocalPlane>> = (0..points.len()).map(|_| OnceLock::new()).collect();
            let plane = |j: usize| {
                let p = planes[j].get_or_init(|| {
                    let mut neighbours = Vec::with_capacity(settings.normals.k);
                    local_plane_at(
                        points,
                        &index,
                        j,
                        &settings.normals,
                        target.viewpoint,
                        &mut neighbours,
                    )
                });
                (p.centroid, p.normal)
            };
            run(&source.points, &index, plane, initial, settings)
        }
    }
}

/// The two scalar distances between an estimated pose and the true one: translation (metres,
/// `|t_est - t_true|`) and rotation (radians in [0, π], the angle of `R_est R_trueᵀ`).
pub fn pose_distance(estimated: &Iso3, truth: &Iso3) -> (f64, f64) {
    let translation = (estimated.translation.vector - truth.translation.vector).norm();
    let rotation = estimated.rotation.angle_to(&truth.rotation);
    (translation, rotation)
}
/// The ICP loop; `plane(j)` gives a point on and the normal of the plane of target point `j`.
fn run<F>(
    source: &[Point3],
    index: &PointIndex,
    plane: F,
    initial: &Iso3,
    settings: &IcpSettings,
) -> Result<IcpResult, IcpError>
where
    F: Fn(usize) -> (Point3, Vector3) + Sync,
{
    let samples: Vec<Point3> = sample_indices(source.len(), settings.source_sample, settings.seed)
        .into_iter()
        .map(|i| source[i])
        .collect();
    let mut tracks = vec![Track::UNKNOWN; samples.len()];
    let needed = settings.min_correspondences;
    let mut transform = *initial;
    let mut distance = settings.max_correspondence_m.max(settings.final_correspondence_m);
    let mut result: Option<IcpResult> = None;
    let mut last_frame = (Vector3::zeros(), 1.0);
    for iteration in 1..=settings.max_iterations {
        let at_final = distance <= settings.final_correspondence_m;
        let exact = at_final || !settings.approximate_coarse;
        let pairs = find_pairs(
            &samples,
            &mut tracks,
            &transform,
            index,
            &plane,
            &settings.reference_planes,
            distance,
            exact,
        );
        let too_few = |found| IcpError::TooFewCorrespondences {
            iteration,
            found,
            needed,
            distance_m: distance,
        };
        if pairs.len() < needed {
            return Err(too_few(pairs.len()));
        }
        // Pairs with the target cloud and with reference planes are trimmed apart (the planes'
        // pairs are near by construction and would crowd out the cloud's), and the planes' total
        // weight is capped at the cloud's, so that a large seen table cannot drown the objects'
        // constraints (sliding, turning) in its own.
        let (cloud, references): (Vec<Pair>, Vec<Pair>) = pairs.into_iter().partition(|c| !c.reference);
        let mut pairs = trim(cloud, settings.trim_fraction);
        if !references.is_empty() {
            pairs.extend(trim(references, settings.trim_fraction));
        }
        let residuals: Vec<f64> = pairs.iter().map(|c| (c.p - c.q).dot(&c.n)).collect();
        let scale = robust_scale(&residuals).max(settings.min_kernel_scale_m);
        let mut weights: Vec<f64> = residuals
            .iter()
            .map(|r| settings.kernel.weight(r.abs() / scale))
            .collect();
        let total = |reference: bool| -> f64 {
            pairs
                .iter()
                .zip(&weights)
                .filter(|(c, _)| c.reference == reference)
                .map(|(_, w)| w)
                .sum()
        };
        let (w_cloud, w_reference) = (total(false), total(true));
        if w_reference > w_cloud {
            let factor = w_cloud / w_reference;
            for (c, w) in pairs.iter().zip(weights.iter_mut()) {
                if c.reference {
                    *w *= factor;
                }
            }
        }
        let inliers = weights.iter().filter(|&&w| w > 0.0).count();
        if inliers < needed {
            return Err(too_few(inliers));
        }
        let rmse_m = (residuals.iter().map(|r| r * r).sum::<f64>() / residuals.len() as f64).sqrt();
        let constrain = settings
            .constrain_degenerate
            .then_some(settings.observability_ratio);
        let step = solve_step(&pairs, &residuals, &weights, constrain).map_err(|conditioning| {
            IcpError::Degenerate {
                iteration,
                conditioning,
            }
        })?;
        transform = step.motion * transform;
        transform.rotation.renormalize();
        last_frame = (step.centroid, step.length);
        let small = step.translation_m < settings.translation_tolerance_m
            && step.rotation_rad < settings.rotation_tolerance_rad;
        let converged = small && at_final;
        result = Some(IcpResult {
            transform,
            rmse_m,
            iterations: iteration,
            converged,
            inlier_fraction: inliers as f64 / samples.len() as f64,
            correspondences: inliers,
            conditioning: step.conditioning,
            unobservable: step.unobservable,
        });
        if converged {
            break;
        }
        distance = (distance * settings.correspondence_shrink).max(settings.final_correspondence_m);
    }
    // Earlier, coarser iterations may have moved along a motion the final correspondences do
    // not constrain: take that part back out, so that it really stays as `initial` had it.
    if let Some(r) = result.as_mut()
        && !r.unobservable.is_empty()
    {
        r.transform = without_motions(&r.transform, initial, &r.unobservable, last_frame);
    }
    // max_iterations >= 1 is validated, so at least one iteration ran.
    result.ok_or(IcpError::InvalidSettings {
        field: "max_iterations",
        expected: "at least 1",
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::deg;

    /// Three faces of a box corner plus a tilted facet, sampled on grids: noise-free and fully
    /// constrained.
    pub(super) fn corner() -> (Vec<Point3>, Vec<Vector3>) {
        let mut points = Vec::new();
        let mut normals = Vec::new();
        for i in 0..30 {
            for j in 0..30 {
                let (a, b) = (i as f64 * 0.01, j as f64 * 0.01);
                points.push(Point3::new(a, b, 0.0));
                normals.push(Vector3::z());
                points.push(Point3::new(a, 0.0, b + 0.01));
                normals.push(Vector3::y());
                points.push(Point3::new(0.0, a + 0.01, b + 0.01));
                normals.push(Vector3::x());
            }
        }
        (points, normals)
    }

    #[test]
    fn recovers_a_rigid_motion_exactly_on_noise_free_corner() {
        let (target, normals) = corner();
        let truth = Iso3::new(
            Vector3::new(0.01, -0.005, 0.008),
            Vector3::new(0.3, -0.5, 1.0).normalize() * deg(3.0),
        );
        let source: Vec<Point3> = target.iter().map(|p| truth.inverse() * p).collect();
        let settings = IcpSettings {
            source_sample: 0,
            trim_fraction: 1.0,
            ..Default::default()
        };
        let result = icp_point_to_plane(&source, &target, &normals, &Iso3::identity(), &settings).unwrap();
        let (dt, dr) = pose_distance(&result.transform, &truth);
        assert!(result.converged);
        assert!(
            dt < 1e-6 && dr < 1e-6,
            "error {dt} m, {dr} rad after {} iterations",
            result.iterations
        );
        assert!(result.rmse_m < 1e-5);
        assert!(result.conditioning > 0.0 && result.conditioning <= 1.0);
    }

    #[test]
    fn pose_distance_is_analytic() {
        let a = Iso3::new(Vector3::new(1.0, 2.0, 3.0), Vector3::z() * 0.3);
        let b = Iso3::new(Vector3::new(1.0, 2.0, 3.5), Vector3::z() * 0.1);
        let (t, r) = pose_distance(&a, &b);
        assert!((t - 0.5).abs() < 1e-12);
        assert!((r - 0.2).abs() < 1e-12);
        assert_eq!(pose_distance(&a, &a), (0.0, 0.0));
    }
}
