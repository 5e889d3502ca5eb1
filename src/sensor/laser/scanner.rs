//! The scanner's settings: where it stands, its window and steps, its noise, return model and
//! mixed pixels ([`LaserScanner`]), their validation, and why a scan could not be made
//! ([`LaserError`]).

use serde::{Deserialize, Serialize};

use super::grid::line_count;
use super::rays::MAX_RAYS;
use crate::math::{Iso3, Vector3};
use crate::world::optics::LaserReturnModel;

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
        /// The field of [`SurfaceOptics`](crate::world::optics::SurfaceOptics).
        field: &'static str,
        /// What was expected.
        expected: &'static str,
    },
    /// [`RayFilter::body_exclude`](super::RayFilter::body_exclude) names no body of the
    /// model.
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
            other => crate::Error::simulator(other),
        }
    }
}

pub(super) fn invalid(field: &'static str, expected: impl Into<String>) -> LaserError {
    LaserError::InvalidSetting {
        field,
        expected: expected.into(),
    }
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Point3;
    use std::path::Path;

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
}
