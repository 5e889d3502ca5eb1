//! One acquisition of a scene from the rig's viewpoint: laser scan, stereo pair, or both fused by
//! ICP (the stereo cloud registered onto the laser cloud, as in the paper's Fig. 4).
//!
//! The stereo cloud is triangulated with the *calibrated* rig pose, which differs from the true
//! pose by the lab's calibration error (drawn per scene and repetition, see
//! [`crate::world::CalibrationErrorModel`]); ICP recovers that error when both sensors are used,
//! along the motions the two clouds (and the table plane the lab is calibrated to) constrain.
//!
//! # Frames
//! Every cloud is in the world frame *as the lab believes it*. [`Acquisition::cloud_frame_error`]
//! is the rigid motion `F` that takes a true world point to where the cloud puts it: identity for
//! the laser (the reference of the lab), `A = T·E·T⁻¹` for stereo (true rig pose `T`, calibration
//! error `E`), and for `both` the stereo part's residual `X·A` after ICP's applied correction `X`
//! (the laser part of the fused cloud stays exact).

use crate::cloud::PointCloud;
use crate::error::Error;
use crate::math::{Iso3, Point3};
use crate::register::icp::{IcpSettings, ReferencePlane, pose_distance, register};
use crate::sensor::Modality;
use crate::sensor::SensorError;
use crate::sensor::laser::{LaserScanner, LaserStats, PointTruth, RayFilter, scan};
use crate::sensor::noise::add_image_noise;
use crate::sensor::stereo::render::{RenderedView, render_views};
use crate::sensor::stereo::{
    DisparityMap, SgmSettings, StereoPipeline, StereoQuality, StereoRectification, stereo_quality,
    triangulated_source_pixels,
};
use crate::world::{CalibrationError, CompiledScene, Models};
use mujoco_rs::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Settings of the simulated sensors (defaults describe the lab's rig).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SensorSettings {
    /// Approximate number of laser rays over the table window.
    pub laser_rays: usize,
    /// Noise and return model of the laser (its pose and window are set from the lab).
    pub laser: LaserScanner,
    /// Camera sensor noise, grey levels (standard deviation).
    pub image_noise_grey: f64,
    /// Dense matching.
    pub sgm: SgmSettings,
    /// Nearest and farthest depth the stereo matcher searches, metres.
    pub stereo_depth_range_m: (f64, f64),
    /// Stereo registration onto the laser cloud (degenerate motions constrained, not rejected:
    /// see [`IcpSettings::constrain_degenerate`]).
    pub icp: IcpSettings,
    /// Largest correction ICP may make to the calibration, millimetres (at the table centre) and
    /// degrees, at `calibration_error_scale` 1 (the limit grows with a larger scale): a larger
    /// one means the clouds did not constrain the registration and is rejected; the clouds are
    /// then superimposed as calibrated.
    pub icp_max_correction: (f64, f64),
    /// Register against the table top (z = 0, the plane the lab's laser frame is calibrated to,
    /// which the planner of laser clouds is given too) besides the laser cloud: the stereo
    /// camera sees the table, the laser does not, and without it a scene whose laser cloud shows
    /// one face leaves three motions free. Default true.
    pub icp_table_reference: bool,
}

impl Default for SensorSettings {
    fn default() -> Self {
        SensorSettings {
            laser_rays: 300_000,
            laser: LaserScanner::default(),
            image_noise_grey: 1.5,
            sgm: SgmSettings::default(),
            stereo_depth_range_m: (0.45, 1.3),
            icp: IcpSettings {
                constrain_degenerate: true,
                ..IcpSettings::default()
            },
            icp_max_correction: (20.0, 2.0),
            icp_table_reference: true,
        }
    }
}

/// What the stereo step measured against MuJoCo's exact depth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StereoReport {
    /// Quality on object pixels (valid fraction, depth error median and 95th percentile, mm).
    pub quality: StereoQuality,
    /// Points triangulated.
    pub n_points: usize,
}

/// Whether ICP's correction was applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IcpStatus {
    /// Applied; every motion was constrained.
    Accepted,
    /// Applied along the constrained motions; the others (listed in the reason) kept the
    /// calibration as it was.
    Partial,
    /// Computed but implausibly large: not applied.
    Rejected,
    /// ICP could not run or finish (too few points or correspondences): not applied.
    Failed,
}

impl IcpStatus {
    /// The lowercase name (`accepted`, `partial`, `rejected`, `failed`).
    pub fn as_str(&self) -> &'static str {
        match self {
            IcpStatus::Accepted => "accepted",
            IcpStatus::Partial => "partial",
            IcpStatus::Rejected => "rejected",
            IcpStatus::Failed => "failed",
        }
    }
}

/// What ICP found, against the simulated truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IcpReport {
    /// Distance between the recovered and the true calibration correction, mm.
    pub translation_error_mm: f64,
    /// Angle between them, degrees.
    pub rotation_error_deg: f64,
    /// RMS point-to-plane residual, mm.
    pub rmse_mm: f64,
    /// The size of the calibration error ICP had to undo, mm and degrees.
    pub initial_error_mm: f64,
    /// See `initial_error_mm`.
    pub initial_error_deg: f64,
    /// Iterations run.
    pub iterations: usize,
    /// True when a correction was applied (status accepted or partial).
    pub accepted: bool,
    /// Whether and how the correction was applied.
    pub status: IcpStatus,
    /// Why not (fully) applied: the unobservable motions, the size of a rejected correction, or
    /// ICP's error; empty when accepted.
    pub reason: String,
    /// How far the stereo part of the fused cloud is still off after the applied correction: the
    /// displacement of the table centre (world origin) by the residual `X·A`, mm.
    pub residual_mm: f64,
    /// The residual's rotation angle, degrees.
    pub residual_deg: f64,
    /// How far the calibration error alone moves the table centre, `|A·0|`, mm (compare with
    /// `residual_mm`).
    pub calibration_shift_mm: f64,
    /// Smallest over largest eigenvalue of ICP's last normal equations (0 when ICP failed).
    pub conditioning: f64,
}

/// The images of a stereo acquisition (for `--images`).
#[derive(Debug, Clone)]
pub struct StereoImages {
    /// Left and right rendered views (after sensor noise).
    pub views: Vec<RenderedView>,
    /// Disparity map in the rectified left image.
    pub disparity: DisparityMap,
    /// Per unrectified left pixel: |stereo depth − true depth| in mm (NaN where no stereo depth or
    /// no surface).
    pub depth_error_mm: Vec<f32>,
}

/// The result of one acquisition.
#[derive(Debug, Clone)]
pub struct Acquisition {
    /// The cloud the planner gets, world frame (stereo with its calibration error unless fused).
    pub cloud: PointCloud,
    /// Laser statistics, when the laser was used.
    pub laser: Option<LaserStats>,
    /// Stereo quality, when the camera was used.
    pub stereo: Option<StereoReport>,
    /// Registration, for `both`.
    pub icp: Option<IcpReport>,
    /// The calibration error the stereo cloud was triangulated with, when the camera was used.
    pub calibration: Option<CalibrationError>,
    /// The rigid motion taking true world points to where the stereo cloud (before any ICP) puts
    /// them, `A = T·E·T⁻¹`, when the camera was used.
    pub stereo_frame_error: Option<Iso3>,
    /// The rigid motion taking true world points to where this acquisition's cloud puts them
    /// (see the module docs): identity for laser, `A` for stereo, the residual `X·A` of the
    /// stereo part for `both`.
    pub cloud_frame_error: Iso3,
    /// Images, when the camera was used and `keep_images` was asked for.
    pub images: Option<StereoImages>,
    /// Wall time of the acquisition, milliseconds.
    pub sense_ms: f64,
    /// Ground truth of the laser part of the cloud (its first points, in cloud order), when the
    /// laser was used: the geom id each point's ray hit, `None` for mixed pixels and spurious
    /// outliers (they lie on no surface). See [`crate::sensor::ground_truth`].
    pub laser_geoms: Option<Vec<Option<usize>>>,
    /// The stereo part of the cloud (after the laser part, in cloud order), when the camera was
    /// used: each point's source pixel in the left image (see
    /// `crate::sensor::stereo::triangulated_source_pixels`) and the true left camera frame
    /// (computer-vision convention, world) that rendered it.
    pub stereo_pixels: Option<(Vec<Option<usize>>, Iso3)>,
}

/// The laser scanner of the lab: pose and detection model from `models/world.toml`, window fitted
/// over the table region the objects may stand in (at the table and at 25 cm above it), ray steps
/// chosen for about `settings.laser_rays` rays.
///
/// # Errors
/// [`SensorError::Config`] naming the field of `models/world.toml` when the scanner cannot be
/// aimed at the table or its window cannot cover the placement region.
pub fn lab_laser(models: &Models, settings: &SensorSettings) -> Result<LaserScanner, SensorError> {
    let w = &models.world;
    let origin = Point3::from(w.laser.position_m);
    let target = Point3::from(w.laser.look_at_m);
    let mut scanner = settings.laser.clone();
    scanner.return_model = w.laser.return_model();
    scanner.pose = LaserScanner::look_at(origin, target).ok_or_else(|| {
        Error::invalid(
            models.dir.join("world.toml"),
            "laser.look_at_m",
            "a target not straight below the scanner",
        )
    })?;
    let p = &w.placement;
    let mut corners = Vec::new();
    for x in [p.x_m[0] - 0.05, p.x_m[1] + 0.05] {
        for y in [p.y_m[0] - 0.05, p.y_m[1] + 0.05] {
            for z in [0.0, 0.25] {
                corners.push(Point3::new(x, y, z));
            }
        }
    }
    scanner
        .fit_window(&corners, 1.0)
        .map_err(|e| Error::invalid(models.dir.join("world.toml"), "laser", e.to_string()))?;
    let pan = (scanner.pan_range_deg.1 - scanner.pan_range_deg.0).abs();
    let tilt = (scanner.tilt_range_deg.1 - scanner.tilt_range_deg.0).abs();
    let step = (pan * tilt / settings.laser_rays.max(1) as f64).sqrt();
    scanner.pan_step_deg = step;
    scanner.tilt_step_deg = step;
    Ok(scanner)
}

/// A stereo pipeline for the lab's rig, its search range set from `stereo_depth_range_m` (at least
/// 64 disparities, a multiple of 16).
///
/// # Errors
/// [`SensorError::Config`] when `models/world.toml`'s rig is invalid, [`SensorError::StereoSetup`]
/// when it cannot be rectified or the depth range and matcher settings give no search range.
pub fn lab_stereo(models: &Models, settings: &SensorSettings) -> Result<StereoPipeline, SensorError> {
    let rig = models.stereo_rig()?;
    let setup = |stage| {
        move |source| SensorError::StereoSetup {
            path: models.dir.join("world.toml"),
            stage,
            source,
        }
    };
    let rect = StereoRectification::from_rig(&rig).map_err(setup("rectification"))?;
    let (near, far) = settings.stereo_depth_range_m;
    let (min_d, n) = rect
        .disparity_search_range(near, far)
        .map_err(setup("disparity range"))?;
    let mut sgm = settings.sgm.clone();
    sgm.min_disparity = min_d;
    sgm.num_disparities = n.max(64).div_ceil(16) * 16;
    StereoPipeline::new(rig, sgm).map_err(setup("matcher"))
}

/// Senses the scene in `data` (call after the objects have settled).
///
/// `seed` drives every noise source; the same seed gives the same cloud. `calibration` is the
/// stereo rig's calibration error for this scene (see
/// [`crate::world::WorldConfig::draw_calibration_error`]; unused without the camera).
///
/// # Errors
/// A [`SensorError`] for a broken harness: a bad sensor file ([`SensorError::Config`]), laser
/// settings or optics out of range ([`SensorError::Laser`]), rendering unavailable
/// ([`SensorError::Render`]), images and stereo settings that disagree
/// ([`SensorError::Stereo`]). A scene where a sensor sees nothing is not an error: the cloud is
/// just small or empty.
///
/// # Examples
///
/// Scan scene s01 with the laser (ray casting in MuJoCo, headless) and plan on the cloud, as a
/// trial does. The laser does not see the blue table, so its planner is told the table plane
/// (z = 0, [`crate::campaign::trial_runner::planner_for`]).
///
/// ```
/// use graspsim::campaign::trial_runner::planner_for;
/// use graspsim::exec::robot_trial::TrialSettings;
/// use graspsim::exec::settle::settled_data;
/// use graspsim::sensor::Modality;
/// use graspsim::sensor::acquire::{SensorSettings, acquire, lab_stereo};
/// use graspsim::world::{Models, Scene};
/// use std::path::Path;
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let models = Models::load_default()?;
/// let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper/s01.toml");
/// let scene = Scene::load(&path, &models.library, &models.world)?;
/// let compiled = models.compile(&scene)?;
/// let mut data = settled_data(&compiled, &TrialSettings::default().home_q, 0.3)?;
///
/// let settings = SensorSettings { laser_rays: 100_000, ..SensorSettings::default() };
/// let mut stereo = lab_stereo(&models, &settings)?; // not used by the laser alone
/// let calibration = models.world.draw_calibration_error(1); // the stereo rig's; unused here
/// let seed = 7; // every noise source; the same seed gives the same cloud
/// let scan = acquire(&models, &compiled, &mut data, Modality::Laser, seed, &calibration,
///                    &settings, &mut stereo, false)?;
/// let stats = scan.laser.expect("the laser was used");
/// assert_eq!(stats.returns, scan.cloud.len());
/// // World frame, metres: what came back lies on the two objects (the blue table at z = 0
/// // returns nothing to the red laser), but for a few spurious outliers of the return model.
/// let off = scan.cloud.points.iter().filter(|p| p.z < -0.001 || p.z > 0.25).count();
/// assert!(off <= stats.outliers, "{off} points off the objects");
///
/// let plan = planner_for("paper", Modality::Laser).expect("shipped").plan(&scan.cloud, &models.gripper)?;
/// assert_eq!(plan.objects.len(), 2);
/// # Ok(())
/// # }
/// ```
///
/// Both sensors, the stereo cloud registered onto the laser cloud by ICP, the images kept.
/// Stereo renders its two images with MuJoCo's offscreen renderer (EGL), so `cargo test` only
/// compiles this example.
///
/// ```no_run
/// # use graspsim::exec::robot_trial::TrialSettings;
/// # use graspsim::exec::settle::settled_data;
/// # use graspsim::sensor::Modality;
/// # use graspsim::sensor::acquire::{SensorSettings, acquire, lab_stereo};
/// # use graspsim::world::{Models, Scene};
/// # use std::path::Path;
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// # let models = Models::load_default()?;
/// # let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper/s01.toml");
/// # let scene = Scene::load(&path, &models.library, &models.world)?;
/// # let compiled = models.compile(&scene)?;
/// # let mut data = settled_data(&compiled, &TrialSettings::default().home_q, 0.3)?;
/// let settings = SensorSettings::default();
/// let mut stereo = lab_stereo(&models, &settings)?;
/// // The calibration error a campaign of seed 2009 draws for s01's repetition 0.
/// let calibration = models.world.draw_calibration_error(
///     graspsim::campaign::seed::calibration_seed(2009, &scene.name, 0));
/// let fused = acquire(&models, &compiled, &mut data, Modality::Both, 7, &calibration,
///                     &settings, &mut stereo, true)?;
/// let icp = fused.icp.expect("both sensors: ICP ran");
/// // How far the stereo part is still off at the table centre, against the calibration error's shift.
/// println!("ICP {:?}: {:.1} of {:.1} mm left", icp.status, icp.residual_mm, icp.calibration_shift_mm);
/// let images = fused.images.expect("kept");
/// assert_eq!(images.views.len(), 2); // left and right
/// # Ok(())
/// # }
/// ```
#[allow(clippy::too_many_arguments)]
pub fn acquire(
    models: &Models,
    compiled: &CompiledScene,
    data: &mut MjData<&MjModel>,
    modality: Modality,
    seed: u64,
    calibration: &CalibrationError,
    settings: &SensorSettings,
    stereo: &mut StereoPipeline,
    keep_images: bool,
) -> Result<Acquisition, SensorError> {
    let scene = || compiled.scene.name.clone();
    let start = Instant::now();
    let want_laser = matches!(modality, Modality::Laser | Modality::Both);
    let want_stereo = matches!(modality, Modality::Stereo | Modality::Both);
    let laser = if want_laser {
        let scanner = lab_laser(models, settings)?;
        let scan = scan(
            data,
            &compiled.optics,
            &scanner,
            &RayFilter::default(),
            seed ^ 0x1a5e,
        )
        .map_err(|source| SensorError::Laser {
            scene: scene(),
            source,
        })?;
        Some(scan)
    } else {
        None
    };
    let mut images = None;
    let mut stereo_cloud = None;
    let mut stereo_report = None;
    let mut stereo_pixels = None;
    if want_stereo {
        let (w, h) = (models.world.stereo.width, models.world.stereo.height);
        let mut views = render_views(data, &["stereo_left", "stereo_right"], w, h).map_err(|source| {
            SensorError::Render {
                scene: scene(),
                source,
            }
        })?;
        for (i, v) in views.iter_mut().enumerate() {
            add_image_noise(
                &mut v.rgb,
                settings.image_noise_grey,
                seed.wrapping_add(i as u64 + 1),
            );
        }
        let calibrated = models.world.stereo_calibrated_pose(calibration);
        let (near, far) = settings.stereo_depth_range_m;
        let frame = stereo
            .process(&views[0].rgb, &views[1].rgb, &calibrated, far.max(near))
            .map_err(|source| SensorError::Stereo {
                scene: scene(),
                stage: "matching",
                source,
            })?;
        stereo_pixels = Some((
            triangulated_source_pixels(&frame.disparity, stereo.rectification(), far.max(near)),
            crate::sensor::stereo::mujoco_camera_frame(&views[0].camera_pose),
        ));
        let true_depth = &views[0].depth_m;
        let mask = object_pixel_mask(&views[0], &stereo.rig().intrinsics);
        let quality = stereo_quality(&frame.disparity, stereo.rectification(), true_depth, &mask).map_err(
            |source| SensorError::Stereo {
                scene: scene(),
                stage: "quality",
                source,
            },
        )?;
        stereo_report = Some(StereoReport {
            quality,
            n_points: frame.cloud.len(),
        });
        if keep_images {
            let depth_error_mm = depth_error_map(&frame.disparity, stereo.rectification(), true_depth);
            images = Some(StereoImages {
                views,
                disparity: frame.disparity.clone(),
                depth_error_mm,
            });
        }
        stereo_cloud = Some(frame.cloud);
    }
    let stereo_frame_error = want_stereo.then(|| models.world.stereo_world_error(calibration));
    let mut icp = None;
    let mut cloud_frame_error = stereo_frame_error.unwrap_or_else(Iso3::identity);
    let laser_geoms = laser.as_ref().map(|l| {
        l.geom
            .iter()
            .zip(&l.truth)
            .map(|(&g, t)| (*t == PointTruth::Surface).then_some(g))
            .collect()
    });
    let cloud = match (laser.as_ref(), stereo_cloud) {
        (Some(l), None) => l.cloud.clone(),
        (None, Some(s)) => s,
        (Some(l), Some(mut s)) => {
            let a = stereo_frame_error.unwrap_or_else(Iso3::identity);
            let scale = models.world.stereo.calibration_error_scale;
            let (report, applied) = fuse_registration(&s, &l.cloud, &a, scale, settings);
            s.transform(&applied);
            cloud_frame_error = applied * a;
            icp = Some(report);
            let mut merged = l.cloud.clone();
            merged.append(&s);
            merged.viewpoint = l.cloud.viewpoint;
            merged
        }
        (None, None) => PointCloud::default(),
    };
    Ok(Acquisition {
        cloud,
        laser: laser.map(|l| l.stats),
        stereo: stereo_report,
        icp,
        images,
        calibration: want_stereo.then_some(*calibration),
        stereo_frame_error,
        cloud_frame_error,
        sense_ms: start.elapsed().as_secs_f64() * 1000.0,
        laser_geoms,
        stereo_pixels,
    })
}

/// Registers the stereo cloud onto the laser cloud (and the table plane when
/// `icp_table_reference`) and decides what to apply. `a` is the stereo cloud's true frame error
/// (for the report only; ICP never sees it), `scale` the calibration error scale (widens the
/// plausibility limit). Returns the report and the correction applied (identity when rejected
/// or failed). On failure the clouds are superimposed with the calibration as it is, as the
/// paper's system would.
pub fn fuse_registration(
    stereo: &PointCloud,
    laser: &PointCloud,
    a: &Iso3,
    scale: f64,
    settings: &SensorSettings,
) -> (IcpReport, Iso3) {
    // The stereo cloud is off by A; ICP should find A⁻¹.
    let correction_truth = a.inverse();
    let (e0_t, e0_r) = pose_distance(&Iso3::identity(), &correction_truth);
    let mut icp_settings = settings.icp.clone();
    if settings.icp_table_reference {
        icp_settings.reference_planes.push(ReferencePlane {
            normal: crate::math::Vector3::z(),
            offset: 0.0,
        });
    }
    let outcome = register(stereo, laser, &Iso3::identity(), &icp_settings);
    let (applied, status, reason, rmse_mm, iterations, conditioning) = match outcome {
        Err(e) => (
            Iso3::identity(),
            IcpStatus::Failed,
            e.to_string(),
            f64::NAN,
            0,
            0.0,
        ),
        Ok(result) => {
            let (ct, cr) = pose_distance(&Iso3::identity(), &result.transform);
            let (max_mm, max_deg) = settings.icp_max_correction;
            let widen = scale.max(1.0);
            let (ct_mm, cr_deg) = (ct * 1000.0, cr.to_degrees());
            let (applied, status, reason) = if ct_mm > max_mm * widen || cr_deg > max_deg * widen {
                (
                    Iso3::identity(),
                    IcpStatus::Rejected,
                    format!(
                        "correction {ct_mm:.1} mm / {cr_deg:.2} deg exceeds the plausible {:.1} mm / {:.2} deg",
                        max_mm * widen,
                        max_deg * widen
                    ),
                )
            } else if result.unobservable.is_empty() {
                (result.transform, IcpStatus::Accepted, String::new())
            } else {
                let free: Vec<String> = result.unobservable.iter().map(|u| u.describe()).collect();
                (
                    result.transform,
                    IcpStatus::Partial,
                    format!("unobservable, left as calibrated: {}", free.join("; ")),
                )
            };
            (
                applied,
                status,
                reason,
                result.rmse_m * 1000.0,
                result.iterations,
                result.conditioning,
            )
        }
    };
    let (et, er) = pose_distance(&applied, &correction_truth);
    let residual = applied * a;
    let report = IcpReport {
        translation_error_mm: et * 1000.0,
        rotation_error_deg: er.to_degrees(),
        rmse_mm,
        initial_error_mm: e0_t * 1000.0,
        initial_error_deg: e0_r.to_degrees(),
        iterations,
        accepted: matches!(status, IcpStatus::Accepted | IcpStatus::Partial),
        status,
        reason,
        residual_mm: residual.translation.vector.norm() * 1000.0,
        residual_deg: residual.rotation.angle().to_degrees(),
        calibration_shift_mm: a.translation.vector.norm() * 1000.0,
        conditioning,
    };
    (report, applied)
}

/// Pixels of the (unrectified) left image that show an object: their true surface point (from
/// MuJoCo's exact depth along the optical axis) lies more than 3 mm above the table top and over
/// the table.
pub(crate) fn object_pixel_mask(
    view: &RenderedView,
    intrinsics: &crate::sensor::stereo::PinholeIntrinsics,
) -> Vec<bool> {
    let left = crate::sensor::stereo::mujoco_camera_frame(&view.camera_pose);
    let (w, h) = (intrinsics.width, intrinsics.height);
    let mut mask = vec![false; w * h];
    for v in 0..h {
        for u in 0..w {
            let z = view.depth_m[v * w + u];
            if !z.is_finite() {
                continue;
            }
            let p = left * Point3::from(intrinsics.ray(u as f64, v as f64) * z as f64);
            mask[v * w + u] = p.z > 0.003 && p.x.abs() < 0.4 && p.y.abs() < 0.4;
        }
    }
    mask
}

/// |stereo depth − true depth| per unrectified left pixel, mm (NaN where either is missing).
fn depth_error_map(disparity: &DisparityMap, rect: &StereoRectification, true_depth: &[f32]) -> Vec<f32> {
    let src = rect.source;
    let mut out = vec![f32::NAN; src.width * src.height];
    for v in 0..src.height {
        for u in 0..src.width {
            let z_true = true_depth[v * src.width + u];
            if !z_true.is_finite() {
                continue;
            }
            let Some(r) = rect.left_rectified_pixel(u as f64, v as f64) else {
                continue;
            };
            let (x, y) = (r.x.round(), r.y.round());
            if x < 0.0 || y < 0.0 {
                continue;
            }
            let Some(d) = disparity.get(x as usize, y as usize) else {
                continue;
            };
            if !d.is_finite() {
                continue;
            }
            // Depth along the rectified left axis, converted to the source camera's optical axis.
            let z_rect = rect.depth_from_disparity(d as f64);
            let ray_rect = rect.left.ray(r.x, r.y) * z_rect;
            let p_cam = rect.left_rect_to_cam * Point3::from(ray_rect);
            out[v * src.width + u] = ((p_cam.z - z_true as f64).abs() * 1000.0) as f32;
        }
    }
    out
}
