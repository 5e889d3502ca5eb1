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

use std::sync::OnceLock;

use nalgebra::{Matrix6, SymmetricEigen, Translation3, Vector6};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::cloud::PointCloud;
use crate::cloud::normals::{IndexError, LocalPlane, NormalSettings, PointIndex, local_plane_at};
use crate::math::{Iso3, Point3, UnitQuat, Vector3};

/// Correspondences per chunk of the parallel reduction (fixed so sums do not depend on threads).
const CHUNK: usize = 512;
/// Smallest/largest eigenvalue ratio of the normalised 6x6 system below which the problem counts
/// as degenerate (some motion is not constrained by the correspondences).
const DEGENERATE_RATIO: f64 = 1e-10;
/// Consistency constant of the median absolute deviation for Gaussian residuals.
const MAD_TO_SIGMA: f64 = 1.4826;
/// Fewest correspondences that can determine six degrees of freedom.
const MIN_DOF: usize = 6;

/// Robust weight function applied to point-to-plane residuals divided by the robust scale.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum RobustKernel {
    /// Plain least squares: every kept correspondence has weight 1.
    None,
    /// Huber: weight 1 up to `k` robust scales, `k / u` beyond (`u` = |r| / scale).
    Huber {
        /// Threshold in robust scales (1.345 is the usual 95 %-efficiency choice).
        k: f64,
    },
    /// Tukey's biweight: `(1 - (u / c)²)²` below `c` robust scales, 0 beyond.
    Tukey {
        /// Cut-off in robust scales (4.685 is the usual 95 %-efficiency choice).
        c: f64,
    },
}

impl Default for RobustKernel {
    /// Tukey with `c = 4.685`.
    fn default() -> Self {
        RobustKernel::Tukey { c: 4.685 }
    }
}

impl RobustKernel {
    /// The weight of a residual of `u` robust scales (`u >= 0`), in `[0, 1]`.
    pub(crate) fn weight(&self, u: f64) -> f64 {
        match *self {
            RobustKernel::None => 1.0,
            RobustKernel::Huber { k } => {
                if u <= k {
                    1.0
                } else {
                    k / u
                }
            }
            RobustKernel::Tukey { c } => {
                if u < c {
                    let t = 1.0 - (u / c) * (u / c);
                    t * t
                } else {
                    0.0
                }
            }
        }
    }
}

/// Settings of [`icp_point_to_plane`], [`icp_point_to_local_planes`] and [`register`]. Every
/// field has a default, and a partial
/// config (TOML/JSON) fills the rest from [`Default`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct IcpSettings {
    /// Iteration limit. Default 30.
    pub max_iterations: usize,
    /// Correspondence distance of the first iteration, metres: the largest initial misalignment
    /// that can be recovered. Default 0.05.
    pub max_correspondence_m: f64,
    /// Correspondence distance the schedule shrinks to, metres (a few noise sigmas). Default 0.005.
    pub final_correspondence_m: f64,
    /// Factor applied to the correspondence distance after each iteration, in (0, 1]. Default 0.5.
    pub correspondence_shrink: f64,
    /// Fraction of the correspondences kept each iteration, the closest ones, in (0, 1]. Default 0.9.
    pub trim_fraction: f64,
    /// Robust kernel on the point-to-plane residuals. Default Tukey, c = 4.685.
    pub kernel: RobustKernel,
    /// Floor of the robust residual scale, metres (keeps the kernel from collapsing on noise-free
    /// data). Default 0.0005.
    pub min_kernel_scale_m: f64,
    /// Source points used per iteration, drawn at random (seeded) once; 0 uses all. Default 6000.
    pub source_sample: usize,
    /// Fewest correspondences an iteration needs (at least 6); also the fewest points each cloud
    /// needs. Default 50.
    pub min_correspondences: usize,
    /// Convergence: a step moving the samples' centroid less than this, metres. Default 3e-5.
    pub translation_tolerance_m: f64,
    /// Convergence: a step rotating less than this, radians. Default 3e-5 (0.0017°).
    pub rotation_tolerance_rad: f64,
    /// Seed of the source subsample. Default 0.
    pub seed: u64,
    /// While the correspondence distance is above its final value, pair samples with approximate
    /// nearest neighbours (the closest point of the kd-tree leaf the sample falls in: several
    /// times cheaper, and enough for the coarse steps); exact ones always at the final distance,
    /// where convergence is decided. Default true.
    pub approximate_coarse: bool,
    /// Normal estimation for the target in [`register`] (when the target has no normals).
    pub normals: NormalSettings,
    /// What to do when the correspondences leave some motion unconstrained (a single plane seen,
    /// for example): `false` (default) fails with [`IcpError::Degenerate`]; `true` solves each
    /// step only along the constrained directions, leaves the others as they were (the initial
    /// transform's), and lists them in [`IcpResult::unobservable`].
    pub constrain_degenerate: bool,
    /// With `constrain_degenerate`: an eigen-direction of the normalised 6x6 normal equations
    /// whose eigenvalue is below this fraction of the largest counts as unobservable. A plane
    /// whose noisy normals scatter by θ constrains sliding along it with a ratio of about θ²/2
    /// (0.004 for 5°): below 0.01 a direction rests on noise, not on structure. Default 0.01.
    pub observability_ratio: f64,
    /// Surfaces known in the target frame besides the target cloud (for the lab: the table top,
    /// which the laser does not see but the lab is calibrated to). A source sample pairs with
    /// the nearest of its nearest target point and these planes, within the correspondence
    /// distance. Default none.
    pub reference_planes: Vec<ReferencePlane>,
}

/// An infinite plane `normal · p = offset` known in the target frame (metres).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReferencePlane {
    /// Unit normal, target frame.
    pub normal: Vector3,
    /// Offset along the normal, metres.
    pub offset: f64,
}

/// A rigid motion the correspondences did not constrain (an eigen-direction of the normal
/// equations below [`IcpSettings::observability_ratio`]), in the target frame: the unit 6-vector
/// `(rotation · r, translation)` split in its parts, `r` the samples' RMS radius about their
/// centroid (so that both parts are lengths).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Unobservable {
    /// Rotation part (radians per unit motion, times the RMS radius), target frame.
    pub rotation: Vector3,
    /// Translation part (metres per unit motion), target frame.
    pub translation: Vector3,
    /// Its eigenvalue over the largest, in [0, observability_ratio).
    pub ratio: f64,
}

impl Unobservable {
    /// "translation along (x, y, z)" or "rotation about (x, y, z)", whichever part dominates,
    /// the direction normalised and its sign fixed (largest component positive).
    pub fn describe(&self) -> String {
        let (what, v) = if self.rotation.norm() >= self.translation.norm() {
            ("rotation about", self.rotation)
        } else {
            ("translation along", self.translation)
        };
        let mut d = v.normalize();
        let largest = d
            .iter()
            .copied()
            .fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
        if largest < 0.0 {
            d = -d;
        }
        // Components that print as zero are written without a sign.
        let c = |v: f64| if v.abs() < 0.005 { 0.0 } else { v };
        format!("{what} ({:.2}, {:.2}, {:.2})", c(d.x), c(d.y), c(d.z))
    }
}

impl Default for IcpSettings {
    fn default() -> Self {
        IcpSettings {
            max_iterations: 30,
            max_correspondence_m: 0.05,
            final_correspondence_m: 0.005,
            correspondence_shrink: 0.5,
            trim_fraction: 0.9,
            kernel: RobustKernel::default(),
            min_kernel_scale_m: 0.0005,
            source_sample: 6000,
            min_correspondences: 50,
            translation_tolerance_m: 3e-5,
            rotation_tolerance_rad: 3e-5,
            seed: 0,
            approximate_coarse: true,
            normals: NormalSettings::default(),
            constrain_degenerate: false,
            observability_ratio: 0.01,
            reference_planes: Vec::new(),
        }
    }
}

/// What ICP found.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IcpResult {
    /// Maps source points into the target frame (`p_target = transform * p_source`).
    pub transform: Iso3,
    /// RMS point-to-plane residual of the kept correspondences of the last iteration, metres
    /// (measured before that iteration's step, which is below the tolerances when converged).
    pub rmse_m: f64,
    /// Iterations run.
    pub iterations: usize,
    /// True when a step fell below both tolerances at the final correspondence distance; false
    /// when the iteration limit was reached first.
    pub converged: bool,
    /// Kept correspondences with non-zero robust weight over the source points sampled, last
    /// iteration, in [0, 1].
    pub inlier_fraction: f64,
    /// Kept correspondences with non-zero robust weight, last iteration.
    pub correspondences: usize,
    /// Smallest over largest eigenvalue of the normalised 6x6 normal equations, last iteration,
    /// in (0, 1]: near 0, some motion (for example sliding along a single plane) is barely
    /// constrained by the scene.
    pub conditioning: f64,
    /// With [`IcpSettings::constrain_degenerate`]: the motions the last iteration could not
    /// constrain and left as they were; empty when all six were constrained.
    pub unobservable: Vec<Unobservable>,
}

/// Why ICP could not run or finish. Never a panic.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IcpError {
    /// A cloud has fewer points than [`IcpSettings::min_correspondences`].
    #[error("{cloud} cloud has {found} points; at least {needed} are needed")]
    TooFewPoints {
        /// "source" or "target".
        cloud: &'static str,
        /// Points found.
        found: usize,
        /// Points needed.
        needed: usize,
    },
    /// A coordinate, normal or the initial transform is NaN or infinite.
    #[error("{what} {index} is not finite")]
    NonFinite {
        /// What was checked ("source point", "target point", "target normal", "target plane",
        /// "initial transform").
        what: &'static str,
        /// Its index (0 for the transform).
        index: usize,
    },
    /// `target_normals` (or planes) does not have one entry per target point.
    #[error("target has {points} points but {normals} normals")]
    NormalCountMismatch {
        /// Target points.
        points: usize,
        /// Normals given.
        normals: usize,
    },
    /// An iteration found too few usable correspondences (clouds too far apart or not overlapping,
    /// or target normals all zero).
    #[error(
        "iteration {iteration}: {found} usable correspondences within {distance_m} m; at least {needed} are needed"
    )]
    TooFewCorrespondences {
        /// 1-based iteration.
        iteration: usize,
        /// Correspondences found.
        found: usize,
        /// Correspondences needed.
        needed: usize,
        /// Correspondence distance of that iteration, metres.
        distance_m: f64,
    },
    /// The correspondences do not constrain all six degrees of freedom (for example a single
    /// plane, which leaves sliding and spinning in it free).
    #[error(
        "iteration {iteration}: the scene does not constrain all six degrees of freedom (conditioning {conditioning:e})"
    )]
    Degenerate {
        /// 1-based iteration.
        iteration: usize,
        /// Smallest/largest eigenvalue of the normalised normal equations.
        conditioning: f64,
    },
    /// A setting is out of range.
    #[error("setting `{field}`: {expected}")]
    InvalidSettings {
        /// The field name in [`IcpSettings`].
        field: &'static str,
        /// What is expected.
        expected: &'static str,
    },
    /// The target kd-tree could not be built.
    #[error(transparent)]
    Index(#[from] IndexError),
}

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

/// One source sample paired with its nearest target point.
#[derive(Debug, Clone, Copy)]
struct Pair {
    /// The source sample mapped by the current transform (target frame).
    p: Point3,
    /// A point of the target plane of the nearest target point (the point itself, or its
    /// neighbourhood centroid).
    q: Point3,
    /// The plane's unit normal.
    n: Vector3,
    /// Squared distance |p - q|², m².
    dist2: f64,
    /// Paired with a reference plane rather than a target point.
    reference: bool,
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

/// `transform` with the components of its motion relative to `initial` along the `free`
/// (orthonormal, normalised) directions removed, to first order: the relative motion about
/// `centroid` is written as the 6-vector `(ω · length, t)`, projected, and rebuilt.
fn without_motions(
    transform: &Iso3,
    initial: &Iso3,
    free: &[Unobservable],
    (centroid, length): (Vector3, f64),
) -> Iso3 {
    let relative = transform * initial.inverse();
    let c = Point3::from(centroid);
    let omega = relative.rotation.scaled_axis() * length;
    let t = relative * c - c;
    let mut delta = Vector6::new(omega.x, omega.y, omega.z, t.x, t.y, t.z);
    for u in free {
        let v = Vector6::new(
            u.rotation.x,
            u.rotation.y,
            u.rotation.z,
            u.translation.x,
            u.translation.y,
            u.translation.z,
        );
        delta -= v * v.dot(&delta);
    }
    let rotation = UnitQuat::from_scaled_axis(Vector3::new(delta[0], delta[1], delta[2]) / length);
    let shift = Vector3::new(delta[3], delta[4], delta[5]);
    let motion = Iso3::from_parts(
        Translation3::from(c.coords + shift - rotation * c.coords),
        rotation,
    );
    let mut out = motion * initial;
    out.rotation.renormalize();
    out
}

/// Sorted indices of `min(sample, n)` distinct source points drawn with a seeded RNG (all when
/// `sample` is 0 or at least `n`).
fn sample_indices(n: usize, sample: usize, seed: u64) -> Vec<usize> {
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
struct Track {
    /// Where the sample was then (target frame).
    position: Point3,
    /// An upper bound of its nearest-neighbour distance there, metres (infinite when unknown).
    bound: f64,
}

impl Track {
    /// Nothing known yet.
    const UNKNOWN: Track = Track {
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
fn find_pairs<F>(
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
fn trim(pairs: Vec<Pair>, fraction: f64) -> Vec<Pair> {
    let keep = ((fraction * pairs.len() as f64).ceil() as usize).clamp(1, pairs.len().max(1));
    if keep >= pairs.len() {
        return pairs;
    }
    let mut d2: Vec<f64> = pairs.iter().map(|c| c.dist2).collect();
    let (_, &mut threshold, _) = d2.select_nth_unstable_by(keep - 1, f64::total_cmp);
    pairs.into_iter().filter(|c| c.dist2 <= threshold).collect()
}

/// 1.4826 · median |r| (0 for no residuals).
fn robust_scale(residuals: &[f64]) -> f64 {
    if residuals.is_empty() {
        return 0.0;
    }
    let mut abs: Vec<f64> = residuals.iter().map(|r| r.abs()).collect();
    let mid = abs.len() / 2;
    let (_, &mut median, _) = abs.select_nth_unstable_by(mid, f64::total_cmp);
    MAD_TO_SIGMA * median
}

/// One Gauss-Newton step.
struct Step {
    /// The rigid motion to compose on the left of the current transform.
    motion: Iso3,
    /// How far it moves the samples' centroid, metres.
    translation_m: f64,
    /// Its rotation angle, radians.
    rotation_rad: f64,
    /// Conditioning of the normalised normal equations.
    conditioning: f64,
    /// The directions left out (only when constraining degenerate problems).
    unobservable: Vec<Unobservable>,
    /// The pairs' centroid the step was solved about, target frame.
    centroid: Vector3,
    /// The pairs' RMS radius about it (the rotation scale), metres.
    length: f64,
}

/// Solves the weighted, linearised point-to-plane problem about the pairs' centroid `c`:
/// `p' = c + R(ω)(p - c) + t`, residual `r + ((p - c) × n) · ω + n · t`, with `ω` scaled by the
/// pairs' RMS radius so the 6x6 system is dimensionless. Err carries the conditioning when the
/// system is degenerate. With `constrain = Some(ratio)`, a degenerate system is solved in the
/// span of the eigen-directions whose eigenvalue is at least `ratio` times the largest (the
/// minimum-norm step: nothing moves along the others, which are returned), and only a system
/// with no constrained direction at all is an error.
fn solve_step(
    pairs: &[Pair],
    residuals: &[f64],
    weights: &[f64],
    constrain: Option<f64>,
) -> Result<Step, f64> {
    let count = pairs.len() as f64;
    let centroid = pairs.iter().fold(Vector3::zeros(), |acc, c| acc + c.p.coords) / count;
    let radius2 = pairs
        .iter()
        .map(|c| (c.p.coords - centroid).norm_squared())
        .sum::<f64>()
        / count;
    let length = radius2.sqrt().max(f64::MIN_POSITIVE);
    let partial: Vec<(Matrix6<f64>, Vector6<f64>)> = pairs
        .par_chunks(CHUNK)
        .zip(residuals.par_chunks(CHUNK))
        .zip(weights.par_chunks(CHUNK))
        .map(|((pairs, residuals), weights)| {
            let mut a = Matrix6::zeros();
            let mut b = Vector6::zeros();
            for ((c, &r), &w) in pairs.iter().zip(residuals).zip(weights) {
                if w == 0.0 {
                    continue;
                }
                let arm = (c.p.coords - centroid).cross(&c.n) / length;
                let j = Vector6::new(arm.x, arm.y, arm.z, c.n.x, c.n.y, c.n.z);
                a += (w * j) * j.transpose();
                b += (w * r) * j;
            }
            (a, b)
        })
        .collect();
    let (a, b) = partial
        .iter()
        .fold((Matrix6::zeros(), Vector6::zeros()), |(sa, sb), (a, b)| {
            (sa + a, sb + b)
        });
    let eigen = SymmetricEigen::new(a);
    let eigenvalues = eigen.eigenvalues;
    let (lo, hi) = eigenvalues
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), &e| (lo.min(e), hi.max(e)));
    let conditioning = if hi > 0.0 && hi.is_finite() {
        (lo / hi).max(0.0)
    } else {
        0.0
    };
    let mut unobservable = Vec::new();
    let x = match constrain {
        Some(ratio) if conditioning.is_nan() || conditioning < ratio => {
            if !(hi > 0.0 && hi.is_finite()) {
                return Err(conditioning);
            }
            let mut x = Vector6::zeros();
            for (i, &e) in eigenvalues.iter().enumerate() {
                let v = eigen.eigenvectors.column(i);
                if e >= ratio * hi {
                    x += v * (v.dot(&(-b)) / e);
                } else {
                    unobservable.push(Unobservable {
                        rotation: Vector3::new(v[0], v[1], v[2]),
                        translation: Vector3::new(v[3], v[4], v[5]),
                        ratio: (e / hi).max(0.0),
                    });
                }
            }
            x
        }
        _ => {
            if conditioning.is_nan() || conditioning < DEGENERATE_RATIO {
                return Err(conditioning);
            }
            a.cholesky().ok_or(conditioning)?.solve(&(-b))
        }
    };
    let omega = Vector3::new(x[0], x[1], x[2]) / length;
    let t = Vector3::new(x[3], x[4], x[5]);
    let rotation = UnitQuat::from_scaled_axis(omega);
    let c = Point3::from(centroid);
    let motion = Iso3::from_parts(Translation3::from(c.coords + t - rotation * c.coords), rotation);
    Ok(Step {
        motion,
        translation_m: t.norm(),
        rotation_rad: omega.norm(),
        conditioning,
        unobservable,
        centroid,
        length,
    })
}

fn check_inputs(
    source: &[Point3],
    target: &[Point3],
    initial: &Iso3,
    s: &IcpSettings,
) -> Result<(), IcpError> {
    validate_settings(s)?;
    for (cloud, points) in [("source", source), ("target", target)] {
        if points.len() < s.min_correspondences {
            return Err(IcpError::TooFewPoints {
                cloud,
                found: points.len(),
                needed: s.min_correspondences,
            });
        }
        let what = if cloud == "source" {
            "source point"
        } else {
            "target point"
        };
        if let Some(index) = points
            .iter()
            .position(|p| !p.coords.iter().all(|v| v.is_finite()))
        {
            return Err(IcpError::NonFinite { what, index });
        }
    }
    let finite = initial
        .translation
        .vector
        .iter()
        .chain(initial.rotation.coords.iter())
        .all(|v| v.is_finite());
    if !finite {
        return Err(IcpError::NonFinite {
            what: "initial transform",
            index: 0,
        });
    }
    Ok(())
}

fn check_normals(target: &[Point3], normals: &[Vector3]) -> Result<(), IcpError> {
    if normals.len() != target.len() {
        return Err(IcpError::NormalCountMismatch {
            points: target.len(),
            normals: normals.len(),
        });
    }
    match normals.iter().position(|n| !n.iter().all(|v| v.is_finite())) {
        Some(index) => Err(IcpError::NonFinite {
            what: "target normal",
            index,
        }),
        None => Ok(()),
    }
}

fn check_planes(target: &[Point3], planes: &[LocalPlane]) -> Result<(), IcpError> {
    if planes.len() != target.len() {
        return Err(IcpError::NormalCountMismatch {
            points: target.len(),
            normals: planes.len(),
        });
    }
    let finite = |p: &LocalPlane| {
        p.normal
            .iter()
            .chain(p.centroid.coords.iter())
            .all(|v| v.is_finite())
    };
    match planes.iter().position(|p| !finite(p)) {
        Some(index) => Err(IcpError::NonFinite {
            what: "target plane",
            index,
        }),
        None => Ok(()),
    }
}

fn validate_settings(s: &IcpSettings) -> Result<(), IcpError> {
    let bad = |field, expected| Err(IcpError::InvalidSettings { field, expected });
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if s.max_iterations == 0 {
        return bad("max_iterations", "at least 1");
    }
    if !positive(s.final_correspondence_m) {
        return bad("final_correspondence_m", "a finite distance > 0");
    }
    if !positive(s.max_correspondence_m) || s.max_correspondence_m < s.final_correspondence_m {
        return bad(
            "max_correspondence_m",
            "a finite distance >= final_correspondence_m",
        );
    }
    if !(positive(s.correspondence_shrink) && s.correspondence_shrink <= 1.0) {
        return bad("correspondence_shrink", "a factor in (0, 1]");
    }
    if !(positive(s.trim_fraction) && s.trim_fraction <= 1.0) {
        return bad("trim_fraction", "a fraction in (0, 1]");
    }
    let kernel_ok = match s.kernel {
        RobustKernel::None => true,
        RobustKernel::Huber { k } => positive(k),
        RobustKernel::Tukey { c } => positive(c),
    };
    if !kernel_ok {
        return bad("kernel", "a finite tuning constant > 0");
    }
    if !positive(s.min_kernel_scale_m) {
        return bad("min_kernel_scale_m", "a finite distance > 0");
    }
    if s.min_correspondences < MIN_DOF {
        return bad("min_correspondences", "at least 6");
    }
    if s.source_sample != 0 && s.source_sample < s.min_correspondences {
        return bad("source_sample", "0 (all points) or at least min_correspondences");
    }
    if !(s.translation_tolerance_m.is_finite() && s.translation_tolerance_m >= 0.0) {
        return bad("translation_tolerance_m", "a finite distance >= 0");
    }
    if !(s.rotation_tolerance_rad.is_finite() && s.rotation_tolerance_rad >= 0.0) {
        return bad("rotation_tolerance_rad", "a finite angle >= 0");
    }
    if !(s.observability_ratio.is_finite() && (0.0..1.0).contains(&s.observability_ratio)) {
        return bad("observability_ratio", "a fraction in [0, 1)");
    }
    let plane_ok = |r: &ReferencePlane| {
        r.offset.is_finite() && r.normal.iter().all(|v| v.is_finite()) && (r.normal.norm() - 1.0).abs() < 1e-6
    };
    if !s.reference_planes.iter().all(plane_ok) {
        return bad("reference_planes", "unit normals and finite offsets");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::deg;

    /// Three faces of a box corner plus a tilted facet, sampled on grids: noise-free and fully
    /// constrained.
    fn corner() -> (Vec<Point3>, Vec<Vector3>) {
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
    fn pose_distance_is_analytic() {
        let a = Iso3::new(Vector3::new(1.0, 2.0, 3.0), Vector3::z() * 0.3);
        let b = Iso3::new(Vector3::new(1.0, 2.0, 3.5), Vector3::z() * 0.1);
        let (t, r) = pose_distance(&a, &b);
        assert!((t - 0.5).abs() < 1e-12);
        assert!((r - 0.2).abs() < 1e-12);
        assert_eq!(pose_distance(&a, &a), (0.0, 0.0));
    }

    #[test]
    fn kernels_weigh_as_documented() {
        assert_eq!(RobustKernel::None.weight(100.0), 1.0);
        let huber = RobustKernel::Huber { k: 1.345 };
        assert_eq!(huber.weight(1.0), 1.0);
        assert!((huber.weight(2.69) - 0.5).abs() < 1e-12);
        let tukey = RobustKernel::Tukey { c: 4.0 };
        assert_eq!(tukey.weight(0.0), 1.0);
        assert!((tukey.weight(2.0) - 0.5625).abs() < 1e-12);
        assert_eq!(tukey.weight(4.0), 0.0);
        assert_eq!(tukey.weight(9.0), 0.0);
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

    #[test]
    fn bad_settings_and_inputs_are_errors() {
        let (target, normals) = corner();
        let id = Iso3::identity();
        let run = |s: &IcpSettings| icp_point_to_plane(&target, &target, &normals, &id, s);
        let field = |r: Result<IcpResult, IcpError>| match r {
            Err(IcpError::InvalidSettings { field, .. }) => field,
            other => panic!("expected InvalidSettings, got {other:?}"),
        };
        let d = IcpSettings::default();
        assert_eq!(
            field(run(&IcpSettings {
                max_iterations: 0,
                ..d.clone()
            })),
            "max_iterations"
        );
        assert_eq!(
            field(run(&IcpSettings {
                trim_fraction: 0.0,
                ..d.clone()
            })),
            "trim_fraction"
        );
        assert_eq!(
            field(run(&IcpSettings {
                final_correspondence_m: f64::NAN,
                ..d.clone()
            })),
            "final_correspondence_m"
        );
        assert_eq!(
            field(run(&IcpSettings {
                max_correspondence_m: 0.001,
                ..d.clone()
            })),
            "max_correspondence_m"
        );
        assert_eq!(
            field(run(&IcpSettings {
                kernel: RobustKernel::Tukey { c: -1.0 },
                ..d.clone()
            })),
            "kernel"
        );
        assert_eq!(
            field(run(&IcpSettings {
                min_correspondences: 3,
                ..d.clone()
            })),
            "min_correspondences"
        );
        assert_eq!(
            field(run(&IcpSettings {
                source_sample: 10,
                ..d.clone()
            })),
            "source_sample"
        );
        let bad_initial = Iso3::translation(f64::NAN, 0.0, 0.0);
        assert_eq!(
            icp_point_to_plane(&target, &target, &normals, &bad_initial, &d),
            Err(IcpError::NonFinite {
                what: "initial transform",
                index: 0
            })
        );
        assert_eq!(
            icp_point_to_plane(&target, &target, &normals[1..], &id, &d),
            Err(IcpError::NormalCountMismatch {
                points: target.len(),
                normals: target.len() - 1
            })
        );
    }

    #[test]
    fn partial_toml_config_loads_with_defaults() {
        let s: IcpSettings =
            toml::from_str("max_iterations = 7\nkernel = { type = \"huber\", k = 2.0 }\n").unwrap();
        assert_eq!(s.max_iterations, 7);
        assert_eq!(s.kernel, RobustKernel::Huber { k: 2.0 });
        assert_eq!(s.trim_fraction, IcpSettings::default().trim_fraction);
        let s: IcpSettings = toml::from_str("[normals]\nk = 8\n").unwrap();
        assert_eq!(s.normals.k, 8);
        assert_eq!(s.normals.max_radius_m, NormalSettings::default().max_radius_m);
    }
}
