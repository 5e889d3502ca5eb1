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
//! 2. **Return model** (`EchoModel`, [`LaserReturnModel`]): the light a surface sends back is
//!    a Lambertian part `ρ·(1−transparency)·(1−specularity)·cos θ` plus a mirror part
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

use mujoco_rs::prelude::MjData;
use mujoco_rs::wrappers::mj_model::traits::ModelType;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::cloud::{PointCloud, PointSource};
use crate::math::{Iso3, Point3, Vector3};
use crate::sensor::noise;
use crate::world::optics::{LaserReturnModel, SurfaceOptics};

/// The largest number of rays one scan may cast (2^24, far above any useful grid).
pub(crate) const MAX_RAYS: usize = 1 << 24;

/// Mixed-pixel ("veil") settings: what the scanner reports where its beam straddles a depth edge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MixedPixelSettings {
    /// Whether mixed pixels are simulated. Default `true`.
    pub enabled: bool,
    /// A returned ray is at a depth edge when the range of one of its four grid neighbours
    /// (that also returned) differs by more than this, metres. Default 0.02 m.
    pub jump_m: f64,
    /// Probability that a ray at a depth edge reports a mixed range, 0..1. Default 0.3.
    pub probability: f64,
}

impl Default for MixedPixelSettings {
    fn default() -> Self {
        MixedPixelSettings {
            enabled: true,
            jump_m: 0.02,
            probability: 0.3,
        }
    }
}

/// The pan/tilt laser range scanner: where it stands, which rays it casts, how it measures.
///
/// **Scanner frame**: x forward (the ray at pan 0°, tilt 0°), y left, z up; `pose` maps it into
/// the world. A ray at pan `p` and tilt `t` has the direction `(cos t·cos p, cos t·sin p, sin t)`
/// in the scanner frame: positive pan turns left (towards +y), positive tilt looks up.
///
/// **Grid**: the rays form an organised grid laid out like an image seen from the scanner:
/// column `c` has pan `pan_range_deg.1 − c·pan_step_deg` (column 0 is the leftmost), row `r` has
/// tilt `tilt_range_deg.1 − r·tilt_step_deg` (row 0 is the top); there are
/// `floor((max − min)/step) + 1` columns and rows. Ray `row·width + col` is cell (row, col).
///
/// **Default**: a scanner 0.9 m behind and 0.6 m above the table centre (the world origin),
/// pitched down 33.7° to look at it, pan ±30° and tilt ±25° at 0.1° steps: 601 × 501 = 301 101
/// rays, about 1.9 mm apart on the table centre 1.08 m away. The world replaces pose and window
/// with its own rig ([`LaserScanner::look_at`], [`LaserScanner::fit_window`] on the table corners).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LaserScanner {
    /// Scanner frame → world frame.
    pub pose: Iso3,
    /// Pan window (min, max), degrees, within −180..180. Default (−30, 30).
    pub pan_range_deg: (f64, f64),
    /// Tilt window (min, max), degrees, within −90..90. Default (−25, 25).
    pub tilt_range_deg: (f64, f64),
    /// Angle between neighbouring columns, degrees, > 0. Default 0.1.
    pub pan_step_deg: f64,
    /// Angle between neighbouring rows, degrees, > 0. Default 0.1.
    pub tilt_step_deg: f64,
    /// Constant part of the range noise σ, metres (Gaussian along the ray). Default 0.0005.
    pub range_noise_sigma_m: f64,
    /// Part of the range noise σ that grows with range, metres per metre. Default 0.0005
    /// (σ = 1 mm at 1 m).
    pub range_noise_per_m: f64,
    /// How received power becomes a detection (threshold, spread, reference range, reflectance
    /// scale); the lab sets it from models/world.toml `[laser]`. Default
    /// [`LaserReturnModel::default`].
    pub return_model: LaserReturnModel,
    /// Farthest range measured, metres, > 0; farther hits are no return. Default 4.0.
    pub max_range_m: f64,
    /// Probability that a returned ray reports a spurious range (dust, multipath), uniformly
    /// between 20 % and 95 % of the true range: a lone point in front of the surface, 0..1.
    /// Default 0.0005.
    pub outlier_fraction: f64,
    /// Mixed pixels at depth edges.
    pub mixed_pixel: MixedPixelSettings,
}

impl Default for LaserScanner {
    fn default() -> Self {
        let pitch_down = (0.6f64).atan2(0.9);
        LaserScanner {
            // A positive rotation about y turns the forward axis x down towards −z.
            pose: Iso3::new(Vector3::new(-0.9, 0.0, 0.6), Vector3::y() * pitch_down),
            pan_range_deg: (-30.0, 30.0),
            tilt_range_deg: (-25.0, 25.0),
            pan_step_deg: 0.1,
            tilt_step_deg: 0.1,
            range_noise_sigma_m: 0.0005,
            range_noise_per_m: 0.0005,
            return_model: LaserReturnModel::default(),
            max_range_m: 4.0,
            outlier_fraction: 0.0005,
            mixed_pixel: MixedPixelSettings::default(),
        }
    }
}

/// Which geoms the laser can see.
///
/// MuJoCo's ray casting skips a geom when its group is switched off here, when it belongs to
/// `body_exclude`, when it is static (on the world body or welded to it) and `include_static`
/// is false, or when it is fully transparent (rgba alpha 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RayFilter {
    /// Per geom group 0..5: non-zero = visible to the laser. Default `[1, 0, 1, 0, 0, 0]`: the
    /// scene (groups 0 and 2) is seen, the robot (group 1) and groups 3..5 are not.
    pub geomgroup: [u8; 6],
    /// Whether static geoms (the table, walls) are seen. Default `true`.
    pub include_static: bool,
    /// A body whose geoms are not seen (for example the scanner's own housing). Default none.
    pub body_exclude: Option<usize>,
}

impl Default for RayFilter {
    fn default() -> Self {
        RayFilter {
            geomgroup: [1, 0, 1, 0, 0, 0],
            include_static: true,
            body_exclude: None,
        }
    }
}

/// Why a scan could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LaserError {
    /// A scanner setting is out of range.
    #[error("laser setting `{field}`: expected {expected}")]
    InvalidSetting {
        /// The field of [`LaserScanner`] (dotted for nested settings).
        field: &'static str,
        /// What was expected, and what was found.
        expected: String,
    },
    /// The optics table does not cover every geom of the model.
    #[error("surface optics: {got} entries for a model with {ngeom} geoms (one per geom id expected)")]
    OpticsLength {
        /// Entries given.
        got: usize,
        /// Geoms in the model.
        ngeom: usize,
    },
    /// One geom's optics are out of range.
    #[error("surface optics of geom {geom}: field `{field}`: expected {expected}")]
    InvalidOptics {
        /// The geom id.
        geom: usize,
        /// The field of [`SurfaceOptics`].
        field: &'static str,
        /// What was expected.
        expected: &'static str,
    },
    /// [`RayFilter::body_exclude`] names no body of the model.
    #[error("ray filter: body_exclude {body} is not a body of the model ({nbody} bodies)")]
    BodyOutOfRange {
        /// The body id given.
        body: usize,
        /// Bodies in the model.
        nbody: usize,
    },
    /// [`LaserScanner::fit_window`] got a point it cannot aim at.
    #[error("laser window: point {index} at {point:?} is not in front of the scanner (scanner-frame x ≤ 0)")]
    PointBehind {
        /// Index of the point.
        index: usize,
        /// The point, world frame.
        point: [f64; 3],
    },
    /// [`LaserScanner::fit_window`] got no points.
    #[error("laser window: no points to cover")]
    NoPoints,
    /// A grid given to `mix_edges` does not have `width·height` cells.
    #[error("range grid: {cells} cells for a {width}x{height} grid")]
    GridMismatch {
        /// Cells given.
        cells: usize,
        /// Grid width.
        width: usize,
        /// Grid height.
        height: usize,
    },
}

impl LaserError {
    /// The crate error for a scanner configured in the file `path` whose settings sit under the
    /// table `section` (for example `"laser"`): a bad setting names `section.field`.
    #[cfg(test)]
    pub(crate) fn into_error(self, path: &std::path::Path, section: &str) -> crate::Error {
        match self {
            LaserError::InvalidSetting { field, expected } => {
                crate::Error::invalid(path, format!("{section}.{field}"), expected)
            }
            other => crate::Error::Mujoco(other.to_string()),
        }
    }
}

fn invalid(field: &'static str, expected: impl Into<String>) -> LaserError {
    LaserError::InvalidSetting {
        field,
        expected: expected.into(),
    }
}

/// Number of grid lines from `min` to `max` (inclusive) at `step`.
fn line_count(range: (f64, f64), step: f64) -> usize {
    ((range.1 - range.0) / step + 1e-9).floor() as usize + 1
}

impl LaserScanner {
    /// Checks every setting; the error names the first bad field and what was expected.
    pub fn validate(&self) -> Result<(), LaserError> {
        let finite = |v: f64| v.is_finite();
        let t = &self.pose.translation.vector;
        let q = self.pose.rotation.quaternion();
        if !(t.iter().all(|v| finite(*v)) && q.coords.iter().all(|v| finite(*v))) {
            return Err(invalid("pose", "finite numbers"));
        }
        let window = |field, r: (f64, f64), limit: f64| {
            if r.0.is_finite() && r.1.is_finite() && r.0 <= r.1 && r.0 >= -limit && r.1 <= limit {
                Ok(())
            } else {
                Err(invalid(
                    field,
                    format!("(min, max) with -{limit} <= min <= max <= {limit}, found {r:?}"),
                ))
            }
        };
        window("pan_range_deg", self.pan_range_deg, 180.0)?;
        window("tilt_range_deg", self.tilt_range_deg, 90.0)?;
        for (field, step) in [
            ("pan_step_deg", self.pan_step_deg),
            ("tilt_step_deg", self.tilt_step_deg),
        ] {
            if !(step.is_finite() && step > 0.0) {
                return Err(invalid(
                    field,
                    format!("a positive number of degrees, found {step}"),
                ));
            }
        }
        let rays = line_count(self.pan_range_deg, self.pan_step_deg)
            .saturating_mul(line_count(self.tilt_range_deg, self.tilt_step_deg));
        if rays > MAX_RAYS {
            return Err(invalid(
                "pan_step_deg",
                format!("at most {MAX_RAYS} rays in all, the grid has {rays}"),
            ));
        }
        if let Err((field, expected)) = self.return_model.check() {
            let dotted = match field {
                "detection_threshold" => "return_model.detection_threshold",
                "detection_spread_ln" => "return_model.detection_spread_ln",
                "reference_range_m" => "return_model.reference_range_m",
                _ => "return_model.reflectance_scale",
            };
            return Err(invalid(dotted, expected));
        }
        let non_negative = [
            ("range_noise_sigma_m", self.range_noise_sigma_m),
            ("range_noise_per_m", self.range_noise_per_m),
        ];
        for (field, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(field, format!("a number >= 0, found {v}")));
            }
        }
        if !(self.max_range_m.is_finite() && self.max_range_m > 0.0) {
            return Err(invalid(
                "max_range_m",
                format!("a positive distance, found {}", self.max_range_m),
            ));
        }
        let unit = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        if !unit(self.outlier_fraction) {
            return Err(invalid(
                "outlier_fraction",
                format!("a number in 0..1, found {}", self.outlier_fraction),
            ));
        }
        let mixed = &self.mixed_pixel;
        if !unit(mixed.probability) {
            return Err(invalid(
                "mixed_pixel.probability",
                format!("a number in 0..1, found {}", mixed.probability),
            ));
        }
        if !(mixed.jump_m.is_finite() && mixed.jump_m > 0.0) {
            return Err(invalid(
                "mixed_pixel.jump_m",
                format!("a positive distance, found {}", mixed.jump_m),
            ));
        }
        Ok(())
    }

    /// Grid size `(width, height)` = (columns along pan, rows along tilt). Meaningful for
    /// settings that pass [`LaserScanner::validate`].
    pub fn grid_shape(&self) -> (usize, usize) {
        (
            line_count(self.pan_range_deg, self.pan_step_deg),
            line_count(self.tilt_range_deg, self.tilt_step_deg),
        )
    }

    /// Number of rays of one scan.
    pub fn ray_count(&self) -> usize {
        let (w, h) = self.grid_shape();
        w * h
    }

    /// Pan and tilt of grid cell (`row`, `col`), radians (see the grid convention above).
    pub(crate) fn ray_angles(&self, row: usize, col: usize) -> (f64, f64) {
        let pan = self.pan_range_deg.1 - col as f64 * self.pan_step_deg;
        let tilt = self.tilt_range_deg.1 - row as f64 * self.tilt_step_deg;
        (pan.to_radians(), tilt.to_radians())
    }

    /// Unit direction of the ray at `pan`, `tilt` (radians) in the scanner frame.
    #[cfg(test)]
    pub(crate) fn direction_local(pan: f64, tilt: f64) -> Vector3 {
        let (sp, cp) = pan.sin_cos();
        let (st, ct) = tilt.sin_cos();
        Vector3::new(ct * cp, ct * sp, st)
    }

    /// The scanner origin (where all rays start), world frame, metres.
    pub fn origin(&self) -> Point3 {
        Point3::from(self.pose.translation.vector)
    }

    /// A scanner pose at `origin` whose forward axis points at `target` and whose left axis is
    /// horizontal (no roll). `None` when `target` is at `origin` or straight above or below it.
    pub fn look_at(origin: Point3, target: Point3) -> Option<Iso3> {
        let forward = target - origin;
        let horizontal = forward.x.hypot(forward.y);
        if !(horizontal > 1e-12 && forward.z.is_finite()) {
            return None;
        }
        let yaw = forward.y.atan2(forward.x);
        let pitch_down = (-forward.z).atan2(horizontal);
        let rotation = crate::math::UnitQuat::from_axis_angle(&Vector3::z_axis(), yaw)
            * crate::math::UnitQuat::from_axis_angle(&Vector3::y_axis(), pitch_down);
        Some(Iso3::from_parts(origin.coords.into(), rotation))
    }

    /// Sets the pan and tilt windows to the smallest ones that cover `points` (world frame, for
    /// example the table corners and the corners of the space above it) from the current pose,
    /// widened by `margin_deg` on every side and clipped to the valid ranges. Steps are kept.
    ///
    /// # Errors
    /// [`LaserError::NoPoints`] for an empty slice, [`LaserError::PointBehind`] for a point that
    /// is not in front of the scanner (scanner-frame x ≤ 0) or not finite, and
    /// [`LaserError::InvalidSetting`] for a negative or non-finite margin.
    pub fn fit_window(&mut self, points: &[Point3], margin_deg: f64) -> Result<(), LaserError> {
        if !(margin_deg.is_finite() && margin_deg >= 0.0) {
            return Err(invalid("margin_deg", format!("degrees >= 0, found {margin_deg}")));
        }
        if points.is_empty() {
            return Err(LaserError::NoPoints);
        }
        let inverse = self.pose.inverse();
        let (mut pan, mut tilt) = (
            (f64::INFINITY, f64::NEG_INFINITY),
            (f64::INFINITY, f64::NEG_INFINITY),
        );
        for (index, p) in points.iter().enumerate() {
            let local = inverse * p;
            if !(local.x > 0.0 && local.coords.iter().all(|v| v.is_finite())) {
                return Err(LaserError::PointBehind {
                    index,
                    point: [p.x, p.y, p.z],
                });
            }
            let a = local.y.atan2(local.x).to_degrees();
            let t = local.z.atan2(local.x.hypot(local.y)).to_degrees();
            pan = (pan.0.min(a), pan.1.max(a));
            tilt = (tilt.0.min(t), tilt.1.max(t));
        }
        self.pan_range_deg = ((pan.0 - margin_deg).max(-180.0), (pan.1 + margin_deg).min(180.0));
        self.tilt_range_deg = ((tilt.0 - margin_deg).max(-90.0), (tilt.1 + margin_deg).min(90.0));
        Ok(())
    }

    /// World-frame unit directions of all rays, in grid order (row-major).
    pub fn ray_directions(&self) -> Vec<[f64; 3]> {
        let (w, h) = self.grid_shape();
        let m = *self.pose.rotation.to_rotation_matrix().matrix();
        let pans: Vec<(f64, f64)> = (0..w).map(|c| self.ray_angles(0, c).0.sin_cos()).collect();
        let mut out = Vec::with_capacity(w * h);
        for row in 0..h {
            let (st, ct) = self.ray_angles(row, 0).1.sin_cos();
            for &(sp, cp) in &pans {
                let d = m * Vector3::new(ct * cp, ct * sp, st);
                out.push([d.x, d.y, d.z]);
            }
        }
        out
    }
}

/// The light a surface returns to the scanner at the reference range, as fractions of the
/// emitted light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Echo {
    /// Lambertian part.
    pub diffuse: f64,
    /// Mirror part (largest at normal incidence, falling smoothly with the incidence angle).
    pub specular: f64,
}

impl Echo {
    /// Total returned intensity.
    pub(crate) fn total(&self) -> f64 {
        self.diffuse + self.specular
    }
}

/// The return model of one surface, prepared for fast evaluation (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EchoModel {
    /// `ρ·(1−transparency)·(1−specularity)` with `ρ` the red reflectance times the reflectance
    /// scale (clamped to 0..1): the diffuse return at normal incidence and the reference range.
    pub diffuse_gain: f64,
    /// `(1−transparency)·specularity`: the mirror return at normal incidence.
    pub specular_gain: f64,
    /// `ln 2 / tan²(lobe)`: the mirror part is `specular_gain·exp(−tan²θ·lobe_rate)`; infinite
    /// for a zero lobe (no mirror return).
    pub lobe_rate: f64,
}

impl EchoModel {
    /// The model of a surface with these optics (assumed to pass [`SurfaceOptics::check`]; a
    /// label band is not looked at: pass [`SurfaceOptics::at_height`]'s result for a hit) under
    /// the lab's return model (its reflectance scale).
    pub(crate) fn new(optics: &SurfaceOptics, returns: &LaserReturnModel) -> Self {
        let kept = 1.0 - optics.transparency;
        let tan_lobe = optics.specular_lobe_deg.to_radians().tan();
        EchoModel {
            diffuse_gain: returns.scaled_reflectance(optics.red_reflectance)
                * kept
                * (1.0 - optics.specularity),
            specular_gain: kept * optics.specularity,
            lobe_rate: if tan_lobe > 0.0 {
                std::f64::consts::LN_2 / (tan_lobe * tan_lobe)
            } else {
                f64::INFINITY
            },
        }
    }

    /// The echo at the reference range at an incidence whose cosine (between the ray and the
    /// surface normal, sign ignored) is `cos_incidence`.
    pub(crate) fn echo(&self, cos_incidence: f64) -> Echo {
        let c = cos_incidence.abs().min(1.0);
        let specular = if self.specular_gain > 0.0 && c > 0.0 && self.lobe_rate.is_finite() {
            let tan2 = (1.0 - c * c).max(0.0) / (c * c);
            self.specular_gain * (-tan2 * self.lobe_rate).exp()
        } else {
            0.0
        };
        Echo {
            diffuse: self.diffuse_gain * c,
            specular,
        }
    }

    /// Received power (fraction of the emitted power, relative to a target at the reference
    /// range) at incidence cosine `cos_incidence` and range `range_m` (metres).
    pub(crate) fn received_power(&self, cos_incidence: f64, range_m: f64, returns: &LaserReturnModel) -> f64 {
        self.echo(cos_incidence).total() * returns.range_gain(range_m)
    }

    /// Probability that the ray is detected, 0..1.
    pub(crate) fn detection_probability(
        &self,
        cos_incidence: f64,
        range_m: f64,
        returns: &LaserReturnModel,
    ) -> f64 {
        returns.detection_probability(self.received_power(cos_incidence, range_m, returns))
    }

    /// What the scanner makes of this echo for a ray whose uniform draw (0..1) is `draw`: it
    /// returns when `draw` is below the detection probability. A lost ray is counted as lost to
    /// the mirror (`DroppedSpecular`) when the surface's mirror part would have been detected at
    /// least half the time at normal incidence at this range, and as lost dark otherwise.
    pub(crate) fn outcome(
        &self,
        cos_incidence: f64,
        range_m: f64,
        draw: f64,
        returns: &LaserReturnModel,
    ) -> RayOutcome {
        if draw < self.detection_probability(cos_incidence, range_m, returns) {
            RayOutcome::Returned
        } else if self.specular_gain * returns.range_gain(range_m) >= returns.detection_threshold {
            RayOutcome::DroppedSpecular
        } else {
            RayOutcome::DroppedDark
        }
    }
}

/// The uniform number (0..1) that decides whether ray `ray` of a scan with seed `seed` is
/// detected: a hash of the two alone (SplitMix64 finaliser, see [`noise::derive_seed`]), so a
/// ray's fate depends on nothing else: not on other rays, the order of evaluation or threads.
pub(crate) fn detection_draw(seed: u64, ray: usize) -> f64 {
    let bits = noise::derive_seed(noise::derive_seed(seed, DETECTION_TAG), ray as u64);
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Tag of the detection draws in [`noise::derive_seed`] (ASCII "laserdet"), apart from the
/// sequential streams of [`noise`].
const DETECTION_TAG: u64 = 0x6c61_7365_7264_6574;

/// What became of one ray.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum RayOutcome {
    /// Hit nothing the scanner sees within range.
    NoHit,
    /// Came back: the ray is a point of the cloud.
    Returned,
    /// Hit a surface that absorbs or transmits too much red light (blue, black, clear) and was
    /// not detected.
    DroppedDark,
    /// Hit a glossy surface whose mirror return would have been seen near normal incidence but
    /// was mirrored away at this incidence, and was not detected.
    DroppedSpecular,
}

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

/// Replaces, at depth edges, returned ranges by mixed ranges, in place; returns the cells that
/// were mixed, in increasing order.
///
/// `ranges` is a row-major `width × height` grid of true ranges in metres; a non-finite entry
/// (NaN) is a ray that did not return. A cell is at a depth edge when one of its four neighbours
/// returned with a range that differs by more than `settings.jump_m`; such a cell becomes, with
/// probability `settings.probability`, a range `r + u·(r_n − r)` with `u` uniform in 0..1 and
/// `r_n` the neighbour's range of largest jump: the beam footprint straddled both surfaces.
/// Neighbours that did not return (the blue table) add nothing to the echo, so they make no
/// mixed pixels. Decisions use the unmixed ranges, so the result does not depend on the visiting
/// order. Does nothing when mixing is disabled.
///
/// # Errors
/// [`LaserError::GridMismatch`] when `ranges.len() != width·height`.
pub(crate) fn mix_edges<R: Rng + ?Sized>(
    ranges: &mut [f64],
    width: usize,
    height: usize,
    settings: &MixedPixelSettings,
    rng: &mut R,
) -> Result<Vec<usize>, LaserError> {
    if width.checked_mul(height) != Some(ranges.len()) {
        return Err(LaserError::GridMismatch {
            cells: ranges.len(),
            width,
            height,
        });
    }
    if !settings.enabled || settings.probability <= 0.0 {
        return Ok(Vec::new());
    }
    // Changes are collected first and applied after the pass, so every decision sees true ranges.
    let mut changes: Vec<(usize, f64)> = Vec::new();
    for row in 0..height {
        for col in 0..width {
            let i = row * width + col;
            let r = ranges[i];
            if !r.is_finite() {
                continue;
            }
            let mut best = f64::NAN;
            let mut largest = settings.jump_m;
            let mut consider = |j: usize| {
                let jump = (ranges[j] - r).abs();
                // NaN (no return) compares false and is skipped.
                if jump > largest {
                    largest = jump;
                    best = ranges[j];
                }
            };
            if col > 0 {
                consider(i - 1);
            }
            if col + 1 < width {
                consider(i + 1);
            }
            if row > 0 {
                consider(i - width);
            }
            if row + 1 < height {
                consider(i + width);
            }
            if best.is_finite() && rng.random::<f64>() < settings.probability {
                let u: f64 = rng.random();
                changes.push((i, r + u * (best - r)));
            }
        }
    }
    let mut mixed = Vec::with_capacity(changes.len());
    for (i, r) in changes {
        ranges[i] = r;
        mixed.push(i);
    }
    Ok(mixed)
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

/// What [`multi_ray`] found for each ray: the geom hit (-1 for none), the distance along the unit
/// direction (metres, -1 for none) and the surface normal at the hit (world frame).
pub(crate) struct RayHits {
    pub geom: Vec<i32>,
    pub distance: Vec<f64>,
    pub normals: Vec<[f64; 3]>,
}

/// Casts one ray per unit direction (world frame) from `origin` with MuJoCo's `mj_multiRay`, up
/// to `cutoff_m` metres, seeing what `filter` lets through. The one place graspsim calls
/// `mj_multiRay` (the laser scan and the stereo ground-truth labels).
///
/// # Panics
/// When there are more than [`MAX_RAYS`] directions (callers bound their ray counts first).
pub(crate) fn multi_ray<M: ModelType>(
    data: &mut MjData<M>,
    origin: [f64; 3],
    directions: &[[f64; 3]],
    filter: &RayFilter,
    cutoff_m: f64,
) -> RayHits {
    let n = directions.len();
    assert!(n <= MAX_RAYS, "multi_ray: {n} rays, at most {MAX_RAYS}");
    let mut hits = RayHits {
        geom: vec![-1; n],
        distance: vec![-1.0; n],
        normals: vec![[0.0; 3]; n],
    };
    if n == 0 {
        return hits;
    }
    let model_ptr: *const mujoco_rs::mujoco_c::mjModel = data.model().ffi();
    // SAFETY: `data.ffi_mut()` is only used to hand MuJoCo its own data pointer; mj_multiRay
    // touches nothing but its scratch stack there. The model pointer comes from the same `data`
    // and stays valid while `data` is borrowed. `directions` and `normals` hold `n` rows of 3
    // numbers, `geom` and `distance` `n` entries, as mj_multiRay reads and writes; `n` is at most
    // MAX_RAYS (asserted), far below i32::MAX; `body_exclude` is below nbody (RayFilter's
    // contract); `geomgroup` has mjNGROUP = 6 entries.
    unsafe {
        let data_ptr: *mut mujoco_rs::mujoco_c::mjData = data.ffi_mut();
        mujoco_rs::mujoco_c::mj_multiRay(
            model_ptr,
            data_ptr,
            &origin,
            directions.as_ptr().cast::<f64>(),
            filter.geomgroup.as_ptr(),
            filter.include_static,
            filter.body_exclude.map_or(-1, |b| b as i32),
            hits.geom.as_mut_ptr(),
            hits.distance.as_mut_ptr(),
            hits.normals.as_mut_ptr().cast::<f64>(),
            n as i32,
            cutoff_m,
        );
    }
    hits
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use std::path::Path;

    fn optics(r: f64, s: f64, lobe: f64, t: f64) -> SurfaceOptics {
        SurfaceOptics {
            red_reflectance: r,
            specularity: s,
            specular_lobe_deg: lobe,
            transparency: t,
            label: None,
        }
    }

    #[test]
    fn default_is_valid_and_has_about_300k_rays() {
        let s = LaserScanner::default();
        s.validate().unwrap();
        assert_eq!(s.grid_shape(), (601, 501));
        assert_eq!(s.ray_count(), 301_101);
        // The centre ray points at the table centre (the world origin).
        let d = s.pose.rotation * LaserScanner::direction_local(0.0, 0.0);
        let to_centre = (Point3::origin() - s.origin()).normalize();
        assert!((d - to_centre).norm() < 1e-12);
    }

    #[test]
    fn angles_follow_the_frame_convention() {
        let d = |p: f64, t: f64| LaserScanner::direction_local(p.to_radians(), t.to_radians());
        assert!((d(0.0, 0.0) - Vector3::x()).norm() < 1e-12);
        assert!(
            (d(90.0, 0.0) - Vector3::y()).norm() < 1e-12,
            "positive pan turns left"
        );
        assert!(
            (d(0.0, 90.0) - Vector3::z()).norm() < 1e-12,
            "positive tilt looks up"
        );
        let s = LaserScanner {
            pan_range_deg: (-10.0, 20.0),
            tilt_range_deg: (-5.0, 5.0),
            ..Default::default()
        };
        let (w, h) = s.grid_shape();
        assert_eq!((w, h), (301, 101));
        let (p0, t0) = s.ray_angles(0, 0);
        assert!((p0 - 20f64.to_radians()).abs() < 1e-12 && (t0 - 5f64.to_radians()).abs() < 1e-12);
        let (p1, t1) = s.ray_angles(h - 1, w - 1);
        assert!((p1 + 10f64.to_radians()).abs() < 1e-9 && (t1 + 5f64.to_radians()).abs() < 1e-9);
        let dirs = s.ray_directions();
        assert_eq!(dirs.len(), w * h);
        let expect = s.pose.rotation * LaserScanner::direction_local(p1, t1);
        let got = dirs[(h - 1) * w + w - 1];
        assert!((Vector3::new(got[0], got[1], got[2]) - expect).norm() < 1e-12);
    }

    #[test]
    fn bad_settings_name_the_field() {
        let field_of = |s: LaserScanner| match s.validate() {
            Err(LaserError::InvalidSetting { field, .. }) => field,
            other => panic!("expected an invalid setting, got {other:?}"),
        };
        assert_eq!(
            field_of(LaserScanner {
                pan_step_deg: 0.0,
                ..Default::default()
            }),
            "pan_step_deg"
        );
        assert_eq!(
            field_of(LaserScanner {
                tilt_range_deg: (10.0, -10.0),
                ..Default::default()
            }),
            "tilt_range_deg"
        );
        assert_eq!(
            field_of(LaserScanner {
                pan_range_deg: (-200.0, 0.0),
                ..Default::default()
            }),
            "pan_range_deg"
        );
        assert_eq!(
            field_of(LaserScanner {
                return_model: LaserReturnModel {
                    detection_spread_ln: f64::NAN,
                    ..Default::default()
                },
                ..Default::default()
            }),
            "return_model.detection_spread_ln"
        );
        assert_eq!(
            field_of(LaserScanner {
                max_range_m: 0.0,
                ..Default::default()
            }),
            "max_range_m"
        );
        assert_eq!(
            field_of(LaserScanner {
                outlier_fraction: 1.5,
                ..Default::default()
            }),
            "outlier_fraction"
        );
        assert_eq!(
            field_of(LaserScanner {
                pan_step_deg: 1e-4,
                ..Default::default()
            }),
            "pan_step_deg"
        );
        let mixed = MixedPixelSettings {
            probability: -0.1,
            ..Default::default()
        };
        assert_eq!(
            field_of(LaserScanner {
                mixed_pixel: mixed,
                ..Default::default()
            }),
            "mixed_pixel.probability"
        );
        let e = LaserError::InvalidSetting {
            field: "outlier_fraction",
            expected: "x".into(),
        };
        let msg = e.into_error(Path::new("scene.toml"), "laser").to_string();
        assert!(
            msg.contains("scene.toml") && msg.contains("laser.outlier_fraction"),
            "{msg}"
        );
    }

    #[test]
    fn partial_config_loads_and_round_trips() {
        let s: LaserScanner = toml::from_str("outlier_fraction = 0.2\n[mixed_pixel]\nenabled = false\n[return_model]\nreflectance_scale = 1.3\n").unwrap();
        assert_eq!(s.outlier_fraction, 0.2);
        assert_eq!(s.return_model.reflectance_scale, 1.3);
        assert_eq!(
            s.return_model.detection_threshold,
            LaserReturnModel::default().detection_threshold
        );
        assert!(!s.mixed_pixel.enabled);
        assert_eq!(s.mixed_pixel.jump_m, MixedPixelSettings::default().jump_m);
        assert_eq!(s.pan_step_deg, LaserScanner::default().pan_step_deg);
        let text = toml::to_string(&LaserScanner::default()).unwrap();
        let back: LaserScanner = toml::from_str(&text).unwrap();
        assert!(
            (back.pose.translation.vector - LaserScanner::default().pose.translation.vector).norm() < 1e-12
        );
        assert!(
            toml::from_str::<LaserScanner>("pan_stepp_deg = 1.0").is_err(),
            "unknown fields are refused"
        );
    }

    /// The hard-threshold limit (spread 0) at the reference range: the former model's cases.
    fn hard() -> LaserReturnModel {
        LaserReturnModel {
            detection_spread_ln: 0.0,
            ..Default::default()
        }
    }

    #[test]
    fn echo_model_matches_the_formula() {
        let r = LaserReturnModel::default();
        let at_ref = r.reference_range_m;
        let matte = EchoModel::new(&optics(0.7, 0.0, 0.0, 0.0), &r);
        assert!((matte.echo(1.0).total() - 0.7).abs() < 1e-12);
        assert!((matte.echo(0.5).total() - 0.35).abs() < 1e-12);
        assert!(
            (matte.echo(-0.5).total() - 0.35).abs() < 1e-12,
            "the normal's sign does not matter"
        );
        // Inverse-square range law.
        assert!((matte.received_power(0.5, 2.0 * at_ref, &r) - 0.35 / 4.0).abs() < 1e-12);
        assert_eq!(matte.outcome(0.5, at_ref, 0.999, &hard()), RayOutcome::Returned);
        assert_eq!(matte.outcome(0.1, at_ref, 0.0, &hard()), RayOutcome::DroppedDark);

        let blue = EchoModel::new(&SurfaceOptics::INVISIBLE_TO_LASER, &r);
        assert_eq!(blue.outcome(1.0, at_ref, 0.0, &hard()), RayOutcome::DroppedDark);
        assert!(
            blue.detection_probability(1.0, at_ref, &r) < 1e-4,
            "the blue table is ~4σ below"
        );

        let glossy = EchoModel::new(&optics(0.7, 0.9, 10.0, 0.0), &r);
        assert!((glossy.diffuse_gain - 0.07).abs() < 1e-12);
        // The lobe: full at normal incidence, half at its half-width, smoothly less beyond.
        assert!((glossy.echo(1.0).specular - 0.9).abs() < 1e-12);
        let at = |deg: f64| glossy.echo(deg.to_radians().cos()).specular;
        assert!((at(10.0) - 0.45).abs() < 1e-9, "{}", at(10.0));
        assert!(at(5.0) > 0.45 && at(15.0) < 0.45 && at(15.0) > 0.0);
        assert!(at(40.0) < 1e-6 && at(60.0) < 1e-20);
        assert_eq!(glossy.outcome(1.0, at_ref, 0.999, &hard()), RayOutcome::Returned);
        assert_eq!(
            glossy.outcome(30f64.to_radians().cos(), at_ref, 0.0, &hard()),
            RayOutcome::DroppedSpecular
        );

        let clear = EchoModel::new(&optics(0.8, 0.0, 0.0, 0.95), &r);
        assert!((clear.echo(1.0).total() - 0.04).abs() < 1e-12);
        assert_eq!(clear.outcome(1.0, at_ref, 0.0, &hard()), RayOutcome::DroppedDark);

        let no_lobe = EchoModel::new(&optics(0.0, 1.0, 0.0, 0.0), &r);
        assert_eq!(no_lobe.echo(1.0).specular, 0.0, "a zero lobe never mirrors back");

        // The reflectance scale multiplies the red reflectance, clamped to 1.
        let scaled = LaserReturnModel {
            reflectance_scale: 1.3,
            ..r
        };
        assert!((EchoModel::new(&optics(0.5, 0.0, 0.0, 0.0), &scaled).diffuse_gain - 0.65).abs() < 1e-12);
        assert_eq!(
            EchoModel::new(&optics(0.9, 0.0, 0.0, 0.0), &scaled).diffuse_gain,
            1.0
        );
    }

    #[test]
    fn detection_draws_are_uniform_and_per_ray() {
        let draws: Vec<f64> = (0..20_000).map(|i| detection_draw(7, i)).collect();
        assert!(draws.iter().all(|u| (0.0..1.0).contains(u)));
        let mean = draws.iter().sum::<f64>() / draws.len() as f64;
        assert!((mean - 0.5).abs() < 0.01, "mean {mean}");
        let below = draws.iter().filter(|&&u| u < 0.1).count() as f64 / draws.len() as f64;
        assert!((below - 0.1).abs() < 0.01, "{below}");
        assert_eq!(
            detection_draw(7, 123),
            draws[123],
            "a pure function of seed and ray"
        );
        assert_ne!(detection_draw(8, 123), draws[123]);
    }

    proptest! {
        /// The return probability of a surface falls smoothly with incidence and range: it never
        /// rises when the ray turns away from the normal or the range grows.
        #[test]
        fn detection_never_rises_with_incidence_or_range(
            rho in 0.0f64..1.0, spec in 0.0f64..1.0, lobe in 0.0f64..30.0, t in 0.0f64..1.0,
            c in 0.0f64..1.0, dc in 0.0f64..0.1, range in 0.2f64..3.0, dr in 0.0f64..0.5,
        ) {
            let r = LaserReturnModel::default();
            let m = EchoModel::new(&optics(rho, spec, lobe, t), &r);
            let here = m.detection_probability((c + dc).min(1.0), range, &r);
            prop_assert!(m.detection_probability(c, range, &r) <= here + 1e-12);
            prop_assert!(m.detection_probability((c + dc).min(1.0), range + dr, &r) <= here + 1e-12);
        }
    }

    #[test]
    fn look_at_aims_the_forward_axis() {
        let origin = Point3::new(0.3, -1.0, 0.8);
        let target = Point3::new(0.1, 0.2, 0.0);
        let pose = LaserScanner::look_at(origin, target).unwrap();
        let forward = pose.rotation * Vector3::x();
        assert!((forward - (target - origin).normalize()).norm() < 1e-12);
        assert!(
            (pose.rotation * Vector3::y()).z.abs() < 1e-12,
            "no roll: the left axis is horizontal"
        );
        assert!((pose.rotation * Vector3::z()).z > 0.0, "up stays up");
        assert!(LaserScanner::look_at(origin, origin + Vector3::z()).is_none());
        assert!(LaserScanner::look_at(origin, origin).is_none());
    }

    #[test]
    fn fit_window_refuses_bad_input() {
        let mut s = LaserScanner::default();
        assert_eq!(s.fit_window(&[], 1.0), Err(LaserError::NoPoints));
        let behind = s.origin() - s.pose.rotation * Vector3::x();
        assert!(matches!(
            s.fit_window(&[behind], 1.0),
            Err(LaserError::PointBehind { index: 0, .. })
        ));
        assert!(s.fit_window(&[Point3::origin()], -1.0).is_err());
    }

    proptest! {
        #[test]
        fn fitted_window_covers_the_points(
            pts in proptest::collection::vec((-0.5f64..0.5, -0.4f64..0.4, 0.0f64..0.3), 1..20),
            margin in 0.0f64..3.0,
        ) {
            let mut s = LaserScanner::default();
            let points: Vec<Point3> = pts.iter().map(|&(x, y, z)| Point3::new(x, y, z)).collect();
            s.fit_window(&points, margin).unwrap();
            s.validate().unwrap();
            let inverse = s.pose.inverse();
            for p in &points {
                let l = inverse * p;
                let pan = l.y.atan2(l.x).to_degrees();
                let tilt = l.z.atan2(l.x.hypot(l.y)).to_degrees();
                prop_assert!(pan >= s.pan_range_deg.0 + margin - 1e-9 && pan <= s.pan_range_deg.1 - margin + 1e-9);
                prop_assert!(tilt >= s.tilt_range_deg.0 + margin - 1e-9 && tilt <= s.tilt_range_deg.1 - margin + 1e-9);
            }
        }

        #[test]
        fn mixed_ranges_lie_between_the_two_surfaces(seed in 0u64..1000, p in 0.0f64..=1.0) {
            let (w, h, original) = square_on_background();
            let mut grid = original.clone();
            let settings = MixedPixelSettings { enabled: true, jump_m: 0.1, probability: p };
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mixed = mix_edges(&mut grid, w, h, &settings, &mut rng).unwrap();
            prop_assert!(mixed.windows(2).all(|m| m[0] < m[1]));
            for i in 0..w * h {
                if mixed.contains(&i) {
                    prop_assert!((1.0..=2.0).contains(&grid[i]));
                } else {
                    prop_assert!(grid[i] == original[i] || (grid[i].is_nan() && original[i].is_nan()));
                }
                if original[i].is_nan() {
                    prop_assert!(!mixed.contains(&i) && grid[i].is_nan());
                }
            }
            // Only cells next to the square's border can be mixed.
            let near_edge = |i: usize| {
                let (r, c) = ((i / w) as i64, (i % w) as i64);
                (2..=6).contains(&r) && (3..=8).contains(&c)
            };
            prop_assert!(mixed.iter().all(|&i| near_edge(i)));
        }
    }

    /// A near 3 x 4 square (range 1 m) on a far background (2 m), with a column of no returns.
    fn square_on_background() -> (usize, usize, Vec<f64>) {
        let (w, h) = (12, 9);
        let grid = (0..w * h)
            .map(|i| {
                let (r, c) = (i / w, i % w);
                if (3..6).contains(&r) && (4..8).contains(&c) {
                    1.0
                } else if c == 0 {
                    f64::NAN
                } else {
                    2.0
                }
            })
            .collect();
        (w, h, grid)
    }

    #[test]
    fn every_edge_cell_mixes_at_probability_one() {
        let (w, h, mut grid) = square_on_background();
        let settings = MixedPixelSettings {
            enabled: true,
            jump_m: 0.1,
            probability: 1.0,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let mixed = mix_edges(&mut grid, w, h, &settings, &mut rng).unwrap();
        // The square's 10 border cells and the 14 background cells touching it.
        assert_eq!(mixed.len(), 10 + 14);
    }

    #[test]
    fn mixing_is_off_when_disabled_and_checks_the_grid() {
        let mut grid = vec![1.0, 2.0, 1.0, 2.0];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let off = MixedPixelSettings {
            enabled: false,
            ..Default::default()
        };
        assert!(mix_edges(&mut grid, 2, 2, &off, &mut rng).unwrap().is_empty());
        assert_eq!(grid, vec![1.0, 2.0, 1.0, 2.0]);
        assert!(matches!(
            mix_edges(&mut grid, 3, 2, &MixedPixelSettings::default(), &mut rng),
            Err(LaserError::GridMismatch {
                cells: 4,
                width: 3,
                height: 2
            })
        ));
    }
}
