//! The simulated pan/tilt laser range scanner: rays cast into the MuJoCo scene.
//!
//! The paper's scanner is a red-light laser on a pan/tilt unit. It measures very precisely where
//! it gets light back, and nothing where it does not: the blue table, dark and transparent
//! objects absorb or pass the red light, glossy objects mirror it away unless the beam meets
//! them near normal incidence (the missing data of the paper's Fig. 6). This module models that:
//!
//! 1. **Rays.** One ray per cell of an organised pan × tilt grid, all cast in one
//!    `mj_multiRay` call from the scanner origin (MuJoCo gives the geom id, the distance and the
//!    surface normal of each hit). Geoms are filtered by group ([`RayFilter`]): the world puts
//!    the robot in group 1, which the scanner does not see.
//! 2. **Return model** (`EchoModel`,
//!    [`LaserReturnModel`](crate::world::optics::LaserReturnModel)): the light a surface sends
//!    back is a Lambertian part `ρ·(1−transparency)·(1−specularity)·cos θ` plus a mirror part
//!    `(1−transparency)·specularity·exp(−ln 2·tan²θ/tan²θ_lobe)` that falls smoothly away from
//!    normal incidence (half at the surface's `specular_lobe_deg`), times the inverse-square
//!    range factor `(R_ref/R)²`; `ρ` is the red reflectance times the lab's
//!    `reflectance_scale`. The ray returns with probability `Φ(ln(P/P₅₀)/σ)` of that received
//!    power `P` (a threshold detector whose signal fluctuates log-normally), drawn from a
//!    uniform number seeded by the scan seed and the ray's grid index alone, so each ray's fate
//!    does not depend on any other ray or on the order of evaluation. A surface may have a
//!    label band ([`crate::world::optics::LabelBand`]): where the hit lies between the band's
//!    heights in the geom's body frame, the band's optics apply. The ray stops at the first
//!    surface it meets, transparent or not (no see-through).
//! 3. **Mixed pixels** (`mix_edges`): at depth edges the beam footprint straddles a near and a
//!    far surface and real scanners report a range in between, a "veil" of points in mid-air.
//! 4. **Outliers**: a small fraction of returns report a spurious range in front of the surface.
//! 5. **Range noise**: Gaussian along the ray, σ = `range_noise_sigma_m + range_noise_per_m·range`.
//!
//! Occlusion shadows follow from the geometry: the scanner and the cameras stand at different
//! places, so each sees behind objects where the other does not.
//!
//! Surface normals come from MuJoCo itself: MuJoCo 3.17's `mj_multiRay` returns the normal at
//! each hit, analytic for the primitive geoms (plane, sphere, capsule, ellipsoid, cylinder, box)
//! and the normal of the hit triangle for meshes, so no finite differences over neighbouring
//! rays are needed. The tests check these normals against analytic ones (box faces, spheres,
//! the faces of a mesh wedge).
//!
//! All randomness is seeded ([`crate::sensor::noise`]); a scan is a pure function of the MuJoCo
//! state, the settings and the seed.
//!
//! The code, by concern:
//! - this file: [`scan`] (rays → returns → mixed pixels, outliers, range noise → [`LaserScan`]);
//! - `scanner`: the scanner's settings ([`LaserScanner`], [`MixedPixelSettings`]), their
//!   validation and [`LaserError`];
//! - `grid`: the pan × tilt grid of rays, their directions, aiming the scanner and fitting its
//!   window;
//! - `rays`: [`RayFilter`] and the one `mj_multiRay` call;
//! - `echo`: the return model (the echo of a surface, the per-ray detection draw, what became of
//!   a ray);
//! - `mixed`: the mixed pixels at depth edges.

mod echo;
mod grid;
mod mixed;
mod rays;
mod scanner;

use mujoco_rs::prelude::MjData;
use mujoco_rs::wrappers::mj_model::traits::ModelType;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::cloud::{PointCloud, PointSource};
use crate::math::{Point3, Vector3};
use crate::sensor::noise;
use crate::world::optics::SurfaceOptics;
use echo::{EchoModel, RayOutcome, detection_draw};
use mixed::mix_edges;
use rays::RayHits;

pub use rays::RayFilter;
pub(crate) use rays::multi_ray;
pub use scanner::{LaserError, LaserScanner, MixedPixelSettings};

/// What a point of the cloud is, in truth (simulation ground truth, not a sensor output).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PointTruth {
    /// A measurement of the surface the ray hit (with range noise).
    Surface,
    /// A mixed pixel: a range between the hit surface and a neighbouring ray's surface.
    MixedPixel,
    /// A spurious return in front of the hit surface.
    Outlier,
}

/// Counts of one scan. `rays = no_hit + dropped_dark + dropped_specular + returns` and
/// `hits = rays − no_hit`; `mixed_pixels` and `outliers` are among `returns`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LaserStats {
    /// Rays cast.
    pub rays: usize,
    /// Rays that hit a visible geom within range.
    pub hits: usize,
    /// Rays that came back (points in the cloud).
    pub returns: usize,
    /// Rays that hit nothing within range.
    pub no_hit: usize,
    /// Rays lost on dark, blue or transparent surfaces.
    pub dropped_dark: usize,
    /// Rays lost on glossy surfaces away from normal incidence.
    pub dropped_specular: usize,
    /// Returns that are mixed pixels.
    pub mixed_pixels: usize,
    /// Returns that are spurious outliers.
    pub outliers: usize,
}

/// The result of one scan.
///
/// The cloud holds only the rays that returned, in grid order, as an unorganised cloud in the
/// world frame (`sources` = laser, `viewpoint` = scanner origin; no colours, no normals).
/// `ray_index[i]` is the grid cell (`row·grid_width + col`) of point `i`, which recovers the
/// organised pan × tilt image without invalid entries in the cloud.
#[derive(Debug, Clone, PartialEq)]
pub struct LaserScan {
    /// The measured points, world frame, metres.
    pub cloud: PointCloud,
    /// Grid cell of each point.
    pub ray_index: Vec<usize>,
    /// Received power of each point's ray (fraction of the emitted light relative to a target at
    /// the reference range, inverse-square law applied; see `EchoModel::received_power`).
    pub intensity: Vec<f32>,
    /// Ground truth: the MuJoCo geom id each point's ray hit.
    pub geom: Vec<usize>,
    /// Ground truth: what each point is.
    pub truth: Vec<PointTruth>,
    /// Grid columns (along pan).
    pub grid_width: usize,
    /// Grid rows (along tilt).
    pub grid_height: usize,
    /// Counts.
    pub stats: LaserStats,
}

/// Scans the scene in `data` with `scanner`.
///
/// `data` must hold current kinematics (`mj_forward` or `mj_kinematics` after the last change of
/// `qpos`); it is taken mutably only because `mj_multiRay` works in MuJoCo's scratch stack of
/// `data` (the simulation state is not changed). `optics[g]` are the optics of geom id `g`
/// (at least `ngeom` entries). `filter` chooses the geoms the laser sees. The result is a pure
/// function of the state, the settings and `rng_seed`.
///
/// # Errors
/// Invalid scanner settings, an optics table that is too short or holds a value out of range, or
/// a `body_exclude` that is not a body of the model.
pub fn scan<M: ModelType>(
    data: &mut MjData<M>,
    optics: &[SurfaceOptics],
    scanner: &LaserScanner,
    filter: &RayFilter,
    rng_seed: u64,
) -> Result<LaserScan, LaserError> {
    scanner.validate()?;
    let (ngeom, nbody) = {
        let model = data.model();
        (model.ngeom() as usize, model.nbody() as usize)
    };
    if optics.len() < ngeom {
        return Err(LaserError::OpticsLength {
            got: optics.len(),
            ngeom,
        });
    }
    for (geom, o) in optics.iter().enumerate().take(ngeom) {
        o.check().map_err(|(field, expected)| LaserError::InvalidOptics {
            geom,
            field,
            expected,
        })?;
    }
    if let Some(body) = filter.body_exclude
        && body >= nbody
    {
        return Err(LaserError::BodyOutOfRange { body, nbody });
    }
    let returns = &scanner.return_model;
    let echo_models: Vec<EchoModel> = optics[..ngeom]
        .iter()
        .map(|o| EchoModel::new(o, returns))
        .collect();
    // Geoms with a label band: the band's model and the geom's body, whose frame is the object
    // frame the band's heights are given in.
    let labels: Vec<Option<(EchoModel, usize)>> = {
        let model = data.model();
        let body_of = model.geom_bodyid();
        optics[..ngeom]
            .iter()
            .enumerate()
            .map(|(g, o)| {
                o.label
                    .map(|band| (EchoModel::new(&band.surface(), returns), body_of[g] as usize))
            })
            .collect()
    };

    let (width, height) = scanner.grid_shape();
    let nray = width * height;
    let origin = scanner.origin();
    // Per-ray buffers, laid out as mj_multiRay reads and writes them.
    let directions = scanner.ray_directions();
    let pnt = [origin.x, origin.y, origin.z];
    let RayHits {
        geom,
        distance: mut range,
        normals,
    } = multi_ray(data, pnt, &directions, filter, scanner.max_range_m);

    // Classify every ray; afterwards `range` holds the true range of the rays that returned and
    // NaN elsewhere.
    let mut stats = LaserStats {
        rays: nray,
        ..Default::default()
    };
    // The received power of each ray that returned (the points' intensity).
    let mut power = vec![0.0f32; nray];
    for i in 0..nray {
        let (g, dist) = (geom[i], range[i]);
        range[i] = f64::NAN;
        if g < 0 || g as usize >= ngeom || !(dist >= 0.0 && dist <= scanner.max_range_m) {
            stats.no_hit += 1;
            continue;
        }
        stats.hits += 1;
        let g = g as usize;
        let model = match &labels[g] {
            Some((band, body)) => {
                let d = &directions[i];
                let hit = origin + Vector3::new(d[0], d[1], d[2]) * dist;
                if optics[g]
                    .label
                    .is_some_and(|l| l.contains(height_in_body(data, *body, &hit)))
                {
                    band
                } else {
                    &echo_models[g]
                }
            }
            None => &echo_models[g],
        };
        let cos = cos_incidence(&directions[i], &normals[i]);
        match model.outcome(cos, dist, detection_draw(rng_seed, i), returns) {
            RayOutcome::Returned => {
                range[i] = dist;
                power[i] = model.received_power(cos, dist, returns) as f32;
            }
            RayOutcome::DroppedSpecular => stats.dropped_specular += 1,
            _ => stats.dropped_dark += 1,
        }
    }

    let mut mixed_rng = noise::seeded_rng(rng_seed, noise::STREAM_LASER_MIXED);
    let mixed = mix_edges(&mut range, width, height, &scanner.mixed_pixel, &mut mixed_rng)?;
    let mut outlier_rng = noise::seeded_rng(rng_seed, noise::STREAM_LASER_OUTLIER);
    let mut range_rng = noise::seeded_rng(rng_seed, noise::STREAM_LASER_RANGE);

    let returned = range.iter().filter(|r| r.is_finite()).count();
    let mut points = Vec::with_capacity(returned);
    let mut ray_index = Vec::with_capacity(returned);
    let mut intensity = Vec::with_capacity(returned);
    let mut point_geom = Vec::with_capacity(returned);
    let mut truth = Vec::with_capacity(returned);
    let mut next_mixed = mixed.iter().peekable();
    for (i, &true_range) in range.iter().enumerate() {
        if !true_range.is_finite() {
            continue;
        }
        let is_mixed = next_mixed.next_if_eq(&&i).is_some();
        let mut r = true_range;
        // Every returned ray draws from each stream, so one ray's fate does not shift the
        // random numbers of the others.
        let outlier_draw: f64 = outlier_rng.random();
        let outlier_depth: f64 = outlier_rng.random_range(0.2..0.95);
        let kind = if is_mixed {
            stats.mixed_pixels += 1;
            PointTruth::MixedPixel
        } else if outlier_draw < scanner.outlier_fraction {
            stats.outliers += 1;
            r *= outlier_depth;
            PointTruth::Outlier
        } else {
            PointTruth::Surface
        };
        let sigma = noise::range_sigma(scanner.range_noise_sigma_m, scanner.range_noise_per_m, r);
        // A range cannot be negative: noise that would push it behind the scanner is clipped.
        let measured = (r + noise::gaussian(&mut range_rng, sigma)).max(0.0);
        let d = directions[i];
        let g = geom[i] as usize;
        points.push(origin + Vector3::new(d[0], d[1], d[2]) * measured);
        ray_index.push(i);
        intensity.push(power[i]);
        point_geom.push(g);
        truth.push(kind);
    }
    stats.returns = points.len();

    let n = points.len();
    let cloud = PointCloud {
        points,
        sources: Some(vec![PointSource::Laser; n]),
        width: n,
        height: 1,
        viewpoint: Some(origin),
        ..Default::default()
    };
    Ok(LaserScan {
        cloud,
        ray_index,
        intensity,
        geom: point_geom,
        truth,
        grid_width: width,
        grid_height: height,
        stats,
    })
}

/// Height of the world point `p` in the frame of body `body` (its z coordinate there, metres), from
/// the body's current pose in `data`.
fn height_in_body<M: ModelType>(data: &MjData<M>, body: usize, p: &Point3) -> f64 {
    let x = data.xpos()[body];
    let m = data.xmat()[body];
    // xmat is row-major body → world; the body z axis in the world is its third column.
    let v = [p.x - x[0], p.y - x[1], p.z - x[2]];
    m[2] * v[0] + m[5] * v[1] + m[8] * v[2]
}

/// Cosine of the incidence angle between a unit ray direction and a surface normal (sign
/// ignored). MuJoCo reports a normal for every geom type; should one be missing (zero), the ray
/// counts as meeting the surface head-on rather than being lost.
fn cos_incidence(d: &[f64; 3], n: &[f64; 3]) -> f64 {
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    if len > 0.5 {
        ((d[0] * n[0] + d[1] * n[1] + d[2] * n[2]) / len).abs()
    } else {
        1.0
    }
}
