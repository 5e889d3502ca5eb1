//! The fixed lab: table, arm base, sensor rig (`models/world.toml`).

use crate::error::Result;
use crate::math::{Iso3, Point3, UnitQuat, Vector3};
use crate::validate::Check;
use crate::world::optics::LaserReturnModel;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The blue table (top at z = 0, centred on the world origin).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableConfig {
    /// Extents of the top along x and y, metres.
    pub size_m: [f64; 2],
    /// Thickness of the top, metres.
    pub thickness_m: f64,
    /// Length of the legs below the top, metres.
    pub leg_height_m: f64,
    /// Colour, RGB 0..1.
    pub rgb: [f64; 3],
    /// Sliding friction.
    pub friction: f64,
    /// Contrast of its faint texture, 0..1.
    pub texture_contrast: f64,
    /// Rendered gloss, 0..1.
    pub specular: f64,
}

/// The region where objects may stand (in reach and view), world frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlacementConfig {
    /// Allowed x range of an object's footprint, metres.
    pub x_m: [f64; 2],
    /// Allowed y range of an object's footprint, metres.
    pub y_m: [f64; 2],
    /// Smallest gap between two footprints, metres.
    pub min_gap_m: f64,
}

/// Where the arm stands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmPlacement {
    /// URDF file, relative to the models directory.
    pub urdf: String,
    /// The gripper on the flange: the name of a gripper in the models directory's `grippers/`
    /// (`NAME.toml` and the URDF it names).
    pub gripper: String,
    /// Base origin in the world, metres.
    pub base_position_m: [f64; 3],
    /// Rotation of the base about z, degrees.
    pub base_yaw_deg: f64,
}

/// The laser scanner's origin, its central ray and its detection model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaserConfig {
    /// Scanner origin, world, metres.
    pub position_m: [f64; 3],
    /// Point the 0/0 pan/tilt ray goes through, world, metres.
    pub look_at_m: [f64; 3],
    /// Received power (fraction of the emitted power at `reference_range_m`) detected half the
    /// time, > 0 (see [`LaserReturnModel`]).
    pub detection_threshold: f64,
    /// Standard deviation of the natural log of the received power from spot to spot, ≥ 0.
    pub detection_spread_ln: f64,
    /// Range at which the received power of a surface is `ρ·cos θ`, metres, > 0.
    pub reference_range_m: f64,
    /// Factor on every surface's red reflectance (clamped to 0..1), ≥ 0; 1 = the object files'.
    pub reflectance_scale: f64,
}

impl LaserConfig {
    /// The laser's detection model from these settings.
    pub fn return_model(&self) -> LaserReturnModel {
        LaserReturnModel {
            detection_threshold: self.detection_threshold,
            detection_spread_ln: self.detection_spread_ln,
            reference_range_m: self.reference_range_m,
            reflectance_scale: self.reflectance_scale,
        }
    }
}

/// The stereo camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StereoConfig {
    /// Midpoint between the cameras, world, metres.
    pub position_m: [f64; 3],
    /// Point the rig's optical axis goes through, world, metres.
    pub look_at_m: [f64; 3],
    /// Distance between the camera centres, metres.
    pub baseline_m: f64,
    /// Each camera's rotation toward the other about its vertical axis, degrees.
    pub toe_in_deg: f64,
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Vertical field of view, degrees.
    pub fovy_deg: f64,
    /// Factor on every sigma of [`StereoConfig::calibration_error`] (1 as calibrated; the
    /// sensitivity study varies it; 0 gives a perfect calibration). Default 1.
    #[serde(default = "one")]
    pub calibration_error_scale: f64,
    /// The distribution the calibration error is drawn from, per scene and repetition.
    pub calibration_error: CalibrationErrorModel,
}

fn one() -> f64 {
    1.0
}

/// The stereo rig's calibration error as a two-component mixture (Sec. 2 of the paper: good
/// "most of the time", misaligned "in some cases", Fig. 3). A draw picks the bad component with
/// probability `bad_probability`, then draws the three rig-frame translation components and the
/// three rotation-vector components independently from N(0, σ²) with that component's σ (times
/// the scale).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationErrorModel {
    /// σ per translation axis of the good component, millimetres.
    pub good_translation_sigma_mm: f64,
    /// σ per rotation-vector axis of the good component, degrees.
    pub good_rotation_sigma_deg: f64,
    /// Probability of the bad component, in [0, 1].
    pub bad_probability: f64,
    /// σ per translation axis of the bad component, millimetres.
    pub bad_translation_sigma_mm: f64,
    /// σ per rotation-vector axis of the bad component, degrees.
    pub bad_rotation_sigma_deg: f64,
}

/// Which component of [`CalibrationErrorModel`] a calibration error was drawn from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CalibrationComponent {
    /// The calibration's usual accuracy.
    Good,
    /// A misaligned calibration (Fig. 3).
    Bad,
}

/// One drawn calibration error `E` of the stereo rig: the triangulation believes the rig is at
/// `T·E` when it is at `T` (rig frame, computer-vision convention).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CalibrationError {
    /// Translation of `E`, rig frame, millimetres.
    pub translation_mm: [f64; 3],
    /// Rotation vector of `E`, rig frame, degrees.
    pub rotation_deg: [f64; 3],
    /// The mixture component it was drawn from.
    pub component: CalibrationComponent,
}

impl CalibrationError {
    /// `E` as a rigid transform (metres, radians).
    pub(crate) fn iso(&self) -> Iso3 {
        Iso3::new(
            Vector3::from(self.translation_mm) / 1000.0,
            Vector3::from(self.rotation_deg).map(f64::to_radians),
        )
    }

    /// Length of the translation, millimetres.
    pub fn translation_norm_mm(&self) -> f64 {
        Vector3::from(self.translation_mm).norm()
    }

    /// Rotation angle, degrees.
    pub fn rotation_angle_deg(&self) -> f64 {
        Vector3::from(self.rotation_deg).norm()
    }
}

impl CalibrationErrorModel {
    /// Checks that every σ is finite and >= 0 and the probability lies in [0, 1]; `prefix` is
    /// the TOML path of the section (for the error's field name).
    ///
    /// # Errors
    /// [`crate::Error::Invalid`] naming `path` and the field.
    pub fn validate(&self, path: &Path, prefix: &str) -> Result<()> {
        let c = Check::new(path).at(prefix);
        c.non_negative("good_translation_sigma_mm", self.good_translation_sigma_mm)?;
        c.non_negative("good_rotation_sigma_deg", self.good_rotation_sigma_deg)?;
        c.fraction("bad_probability", self.bad_probability)?;
        c.non_negative("bad_translation_sigma_mm", self.bad_translation_sigma_mm)?;
        c.non_negative("bad_rotation_sigma_deg", self.bad_rotation_sigma_deg)?;
        Ok(())
    }

    /// Draws one calibration error from the mixture with every σ times `scale`, from `seed`
    /// alone (ChaCha8: the same seed gives the same error on any machine and thread).
    pub fn sample(&self, scale: f64, seed: u64) -> CalibrationError {
        use rand::{Rng, SeedableRng};
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let bad = rng.random::<f64>() < self.bad_probability;
        let (sigma_t, sigma_r) = if bad {
            (self.bad_translation_sigma_mm, self.bad_rotation_sigma_deg)
        } else {
            (self.good_translation_sigma_mm, self.good_rotation_sigma_deg)
        };
        let mut draw = |sigma: f64| -> [f64; 3] {
            std::array::from_fn(|_| {
                let z: f64 = StandardNormal.sample(&mut rng);
                z * sigma * scale
            })
        };
        let translation_mm = draw(sigma_t);
        let rotation_deg = draw(sigma_r);
        CalibrationError {
            translation_mm,
            rotation_deg,
            component: if bad {
                CalibrationComponent::Bad
            } else {
                CalibrationComponent::Good
            },
        }
    }
}

/// The whole fixed lab.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldConfig {
    /// Table.
    pub table: TableConfig,
    /// Placement region.
    pub placement: PlacementConfig,
    /// Arm base.
    pub arm: ArmPlacement,
    /// Laser scanner.
    pub laser: LaserConfig,
    /// Stereo camera.
    pub stereo: StereoConfig,
    /// The camera of the figures (not a sensor); defaults when the section is absent.
    #[serde(default)]
    pub figure_camera: FigureCameraConfig,
}

/// A camera that only the figures look through (the picture of the gripper at the object before
/// lifting): it is not a sensor and nothing in a trial depends on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FigureCameraConfig {
    /// Camera centre, world, metres. Default (0.55, -0.50, 0.42): in front of the table and to
    /// the right of the sensors, so it sees the objects' far sides and the arm behind them.
    pub position_m: [f64; 3],
    /// Point the optical axis goes through, world, metres. Default (0.03, 0.02, 0.04).
    pub look_at_m: [f64; 3],
    /// Vertical field of view, degrees (the image has the stereo cameras' size). Default 38.
    pub fovy_deg: f64,
}

impl Default for FigureCameraConfig {
    fn default() -> Self {
        FigureCameraConfig {
            position_m: [0.55, -0.50, 0.42],
            look_at_m: [0.03, 0.02, 0.04],
            fovy_deg: 38.0,
        }
    }
}

impl FigureCameraConfig {
    /// The camera frame in the world, computer-vision convention (x right, y down, z forward along
    /// the optical axis, x horizontal); `None` when the camera looks straight up or down or at
    /// its own position.
    pub(crate) fn cv_pose(&self) -> Option<Iso3> {
        let position = Point3::from(self.position_m);
        let forward = (Point3::from(self.look_at_m) - position).try_normalize(1e-9)?;
        let right = forward.cross(&Vector3::z()).try_normalize(1e-9)?;
        let down = forward.cross(&right);
        let rot = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[
            right, down, forward,
        ]));
        Some(Iso3::from_parts(
            position.into(),
            UnitQuat::from_rotation_matrix(&rot),
        ))
    }
}

/// Checks a sensor's `position_m` and `look_at_m` (in the section of `c`): finite, and the
/// direction from one to the other long enough to normalise and not vertical, so that
/// [`look_at_x_forward`] and [`look_at_cv`] give a frame.
fn aimed(c: &Check<'_>, position: [f64; 3], look_at: [f64; 3]) -> Result<()> {
    c.finite_all("position_m", &position)?;
    c.finite_all("look_at_m", &look_at)?;
    let d = Vector3::from(look_at) - Vector3::from(position);
    let horizontal = d.x.hypot(d.y);
    if !(horizontal > 1e-6 * d.norm().max(1e-9) && d.norm() > 1e-6) {
        return Err(c.fail(
            "look_at_m",
            format!(
                "a point at least 1 µm from position_m and not straight above or below it, found {look_at:?} \
                 from {position:?}"
            ),
        ));
    }
    Ok(())
}

/// A pose at `position` whose +x axis points at `target` with +z as close to world up as possible
/// (the frame of a scanner or of a computer-vision rig turned so that its forward axis is x).
pub(crate) fn look_at_x_forward(position: Point3, target: Point3) -> Iso3 {
    let x = (target - position).normalize();
    let y = Vector3::z().cross(&x).normalize();
    let z = x.cross(&y);
    let rot = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, z]));
    Iso3::from_parts(position.into(), UnitQuat::from_rotation_matrix(&rot))
}

/// A computer-vision camera/rig pose at `position` looking at `target`: +z forward, +x right,
/// +y down (image rows), with the horizon level.
pub(crate) fn look_at_cv(position: Point3, target: Point3) -> Iso3 {
    let z = (target - position).normalize();
    let x = z.cross(&Vector3::z()).normalize();
    let y = z.cross(&x);
    let rot = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, z]));
    Iso3::from_parts(position.into(), UnitQuat::from_rotation_matrix(&rot))
}

impl WorldConfig {
    /// Reads and validates the world file.
    ///
    /// # Errors
    /// [`crate::Error::Io`] or [`crate::Error::Invalid`] naming the file and the field.
    pub fn load(path: &Path) -> Result<WorldConfig> {
        let text = crate::error::read_text(path)?;
        Self::from_toml_str(path, &text)
    }

    /// Parses and validates the file's text; `path` only names the file in errors. [`Self::load`] is this
    /// on the file's contents.
    ///
    /// # Errors
    /// As [`Self::load`], less the I/O errors.
    pub fn from_toml_str(path: &Path, text: &str) -> Result<WorldConfig> {
        let cfg: WorldConfig = crate::error::parse_toml(path, text)?;
        cfg.validate(path)?;
        Ok(cfg)
    }

    /// Checks every number of the file through [`Check`]: finite everywhere; sizes, frictions and
    /// the stereo baseline > 0; colours, contrasts and gloss in [0, 1]; fields of view in
    /// (0, 180) degrees; the placement region an increasing range on the table; each sensor aimed
    /// at a point away from itself and not straight up or down; the calibration error model's
    /// σ >= 0 and probability in [0, 1].
    ///
    /// # Errors
    /// [`crate::Error::Invalid`] naming `path` and the dotted field.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let c = Check::new(path);
        let t = &self.table;
        let table = c.at("table");
        table.positive_all("size_m", &t.size_m)?;
        table.positive("thickness_m", t.thickness_m)?;
        table.positive("leg_height_m", t.leg_height_m)?;
        table.colour("rgb", &t.rgb)?;
        table.positive("friction", t.friction)?;
        table.fraction("texture_contrast", t.texture_contrast)?;
        table.fraction("specular", t.specular)?;

        let p = &self.placement;
        let placement = c.at("placement");
        placement.finite_all("x_m", &p.x_m)?;
        placement.finite_all("y_m", &p.y_m)?;
        placement.non_negative("min_gap_m", p.min_gap_m)?;
        let (hx, hy) = (t.size_m[0] / 2.0, t.size_m[1] / 2.0);
        if !(p.x_m[0] < p.x_m[1] && p.x_m[0] >= -hx && p.x_m[1] <= hx) {
            return Err(placement.fail(
                "x_m",
                format!(
                    "an increasing range within the table [{}, {hx}], found {:?}",
                    -hx, p.x_m
                ),
            ));
        }
        if !(p.y_m[0] < p.y_m[1] && p.y_m[0] >= -hy && p.y_m[1] <= hy) {
            return Err(placement.fail(
                "y_m",
                format!(
                    "an increasing range within the table [{}, {hy}], found {:?}",
                    -hy, p.y_m
                ),
            ));
        }

        let arm = c.at("arm");
        if self.arm.urdf.trim().is_empty() {
            return Err(arm.fail("urdf", "a URDF file name relative to the models directory"));
        }
        arm.plain_name("gripper", &self.arm.gripper)?;
        arm.finite_all("base_position_m", &self.arm.base_position_m)?;
        arm.in_range("base_yaw_deg", self.arm.base_yaw_deg, -360.0, 360.0)?;

        let laser = c.at("laser");
        aimed(&laser, self.laser.position_m, self.laser.look_at_m)?;
        if let Err((field, expected)) = self.laser.return_model().check() {
            return Err(laser.fail(field, format!("expected {expected}")));
        }

        let s = &self.stereo;
        let stereo = c.at("stereo");
        aimed(&stereo, s.position_m, s.look_at_m)?;
        stereo.positive("baseline_m", s.baseline_m)?;
        stereo.in_range("toe_in_deg", s.toe_in_deg, 0.0, 30.0)?;
        stereo.count("width", s.width as u64, 16, 4096)?;
        stereo.count("height", s.height as u64, 16, 4096)?;
        stereo.inside("fovy_deg", s.fovy_deg, 0.0, 180.0)?;
        stereo.non_negative("calibration_error_scale", s.calibration_error_scale)?;
        s.calibration_error.validate(path, "stereo.calibration_error")?;

        let f = &self.figure_camera;
        let figure = c.at("figure_camera");
        figure.finite_all("position_m", &f.position_m)?;
        figure.finite_all("look_at_m", &f.look_at_m)?;
        figure.inside("fovy_deg", f.fovy_deg, 0.0, 180.0)?;
        if f.cv_pose().is_none() {
            return Err(figure.fail(
                "look_at_m",
                "a point away from figure_camera.position_m and not straight above or below it",
            ));
        }
        Ok(())
    }

    /// The laser scanner's frame in the world: origin at the scanner, +x the 0/0 ray, +z up-ish.
    pub(crate) fn laser_pose(&self) -> Iso3 {
        look_at_x_forward(
            Point3::from(self.laser.position_m),
            Point3::from(self.laser.look_at_m),
        )
    }

    /// The stereo rig's true frame in the world (computer-vision convention: +z forward,
    /// +x toward the right camera, +y down).
    pub(crate) fn stereo_rig_pose(&self) -> Iso3 {
        look_at_cv(
            Point3::from(self.stereo.position_m),
            Point3::from(self.stereo.look_at_m),
        )
    }

    /// The rig pose the stereo triangulation believes under the calibration error `error`: the
    /// true pose `T` composed with `E` in the rig frame, `T·E`.
    pub(crate) fn stereo_calibrated_pose(&self, error: &CalibrationError) -> Iso3 {
        self.stereo_rig_pose() * error.iso()
    }

    /// Where the calibration error `error` moves true world points in the stereo cloud:
    /// `A = T·E·T⁻¹` (a stereo point that truly is at `p` appears at `A·p`).
    pub(crate) fn stereo_world_error(&self, error: &CalibrationError) -> Iso3 {
        let t = self.stereo_rig_pose();
        t * error.iso() * t.inverse()
    }

    /// The calibration error of one scene and repetition, drawn from
    /// [`StereoConfig::calibration_error`] with [`StereoConfig::calibration_error_scale`] from
    /// `seed` (see [`crate::campaign::seed::calibration_seed`]).
    pub fn draw_calibration_error(&self, seed: u64) -> CalibrationError {
        self.stereo
            .calibration_error
            .sample(self.stereo.calibration_error_scale, seed)
    }

    /// The arm base pose in the world.
    pub(crate) fn arm_base_pose(&self) -> Iso3 {
        let a = &self.arm;
        Iso3::new(
            Vector3::from(a.base_position_m),
            Vector3::z() * a.base_yaw_deg.to_radians(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figure_camera_looks_at_its_target_with_a_level_x_axis() {
        let cam = FigureCameraConfig::default();
        let pose = cam.cv_pose().unwrap();
        let forward = pose.rotation * Vector3::z();
        let to_target = (Point3::from(cam.look_at_m) - Point3::from(cam.position_m)).normalize();
        assert!((forward - to_target).norm() < 1e-12);
        let right = pose.rotation * Vector3::x();
        assert!(right.z.abs() < 1e-12, "x axis horizontal");
        let down = pose.rotation * Vector3::y();
        assert!(down.z < 0.0, "image y points down in the world");
        let straight_down = FigureCameraConfig {
            look_at_m: [0.55, -0.50, 0.0],
            ..cam
        };
        assert!(straight_down.cv_pose().is_none());
    }

    fn model() -> CalibrationErrorModel {
        CalibrationErrorModel {
            good_translation_sigma_mm: 1.0,
            good_rotation_sigma_deg: 0.1,
            bad_probability: 0.2,
            bad_translation_sigma_mm: 3.5,
            bad_rotation_sigma_deg: 0.35,
        }
    }

    #[test]
    fn calibration_draws_are_deterministic_and_scale_exactly() {
        let m = model();
        for seed in 0..50 {
            let a = m.sample(1.0, seed);
            assert_eq!(a, m.sample(1.0, seed));
            // The scale multiplies every σ, so the same stream gives an exactly scaled draw.
            let b = m.sample(2.0, seed);
            assert_eq!(a.component, b.component);
            for k in 0..3 {
                assert_eq!(b.translation_mm[k], 2.0 * a.translation_mm[k]);
                assert_eq!(b.rotation_deg[k], 2.0 * a.rotation_deg[k]);
            }
            let none = m.sample(0.0, seed);
            assert_eq!(none.translation_norm_mm(), 0.0);
            assert_eq!(none.rotation_angle_deg(), 0.0);
        }
        assert_ne!(m.sample(1.0, 1), m.sample(1.0, 2));
    }

    #[test]
    fn calibration_draws_have_the_stated_component_frequency_and_sigmas() {
        let m = model();
        let n = 20_000u64;
        let draws: Vec<CalibrationError> = (0..n).map(|seed| m.sample(1.0, seed)).collect();
        let bad: Vec<&CalibrationError> = draws
            .iter()
            .filter(|d| d.component == CalibrationComponent::Bad)
            .collect();
        let good: Vec<&CalibrationError> = draws
            .iter()
            .filter(|d| d.component == CalibrationComponent::Good)
            .collect();
        // Binomial(20000, 0.2): σ = 57 draws; five σ either side.
        let expected = 0.2 * n as f64;
        assert!(
            (bad.len() as f64 - expected).abs() < 5.0 * 56.6,
            "{} bad draws",
            bad.len()
        );
        // The per-axis spread of each component (RMS over its draws and axes) within 3 %.
        let rms = |set: &[&CalibrationError], f: fn(&CalibrationError) -> [f64; 3]| -> f64 {
            let sum: f64 = set.iter().flat_map(|d| f(d)).map(|v| v * v).sum();
            (sum / (3 * set.len()) as f64).sqrt()
        };
        for (set, sigma_t, sigma_r) in [(&good, 1.0, 0.1), (&bad, 3.5, 0.35)] {
            let t = rms(set, |d| d.translation_mm);
            let r = rms(set, |d| d.rotation_deg);
            assert!(
                (t / sigma_t - 1.0).abs() < 0.03,
                "translation rms {t} vs σ {sigma_t}"
            );
            assert!(
                (r / sigma_r - 1.0).abs() < 0.03,
                "rotation rms {r} vs σ {sigma_r}"
            );
        }
    }

    #[test]
    fn bad_calibration_models_name_their_field() {
        let path = Path::new("world.toml");
        let mut m = model();
        m.bad_probability = 1.5;
        let err = m
            .validate(path, "stereo.calibration_error")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("world.toml") && err.contains("stereo.calibration_error.bad_probability"),
            "{err}"
        );
        let mut m = model();
        m.good_rotation_sigma_deg = -0.1;
        let err = m
            .validate(path, "stereo.calibration_error")
            .unwrap_err()
            .to_string();
        assert!(err.contains("good_rotation_sigma_deg"), "{err}");
    }

    #[test]
    fn the_stereo_world_error_conjugates_the_rig_frame_error() {
        let text = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/world.toml"),
        )
        .unwrap();
        let world: WorldConfig = toml::from_str(&text).unwrap();
        world.validate(Path::new("world.toml")).unwrap();
        assert_eq!(world.stereo.calibration_error_scale, 1.0);
        let e = world.draw_calibration_error(7);
        let a = world.stereo_world_error(&e);
        // A point seen in the rig frame lands at T·E·p; its true place is T·p; A maps one to the other.
        let p_rig = Point3::new(0.02, -0.03, 0.7);
        let truth = world.stereo_rig_pose() * p_rig;
        let believed = world.stereo_calibrated_pose(&e) * p_rig;
        assert!((a * truth - believed).norm() < 1e-12);
    }

    #[test]
    fn look_at_frames_point_where_asked() {
        let p = Point3::new(-0.7, 0.0, 0.6);
        let t = Point3::new(0.0, 0.0, 0.0);
        let f = look_at_x_forward(p, t);
        let fwd = f.rotation * Vector3::x();
        assert!((fwd - (t - p).normalize()).norm() < 1e-12);
        let c = look_at_cv(p, t);
        assert!(((c.rotation * Vector3::z()) - (t - p).normalize()).norm() < 1e-12);
        assert!((c.rotation * Vector3::x()).z.abs() < 1e-12, "horizon level");
        assert!((c.rotation * Vector3::y()).z < 0.0, "image y points down");
    }
}
