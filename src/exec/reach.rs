//! Where the arm reaches: the reachability map of the placement region and the check that the arm
//! at home stays out of the sensors' view.
//!
//! **Approach directions.** The planner's sweep returns a horizontal grasp axis of any azimuth and
//! a roll about it in −90..90° (roll 0: the hand comes from above; ±90°: from the side), and the
//! execution may also turn the hand 180° about its approach axis (the same calliper grasp). A
//! direction is one (axis azimuth, roll) pair of [`ReachSettings`]; it counts as reachable in a
//! cell when the trial's own planner (`crate::exec::robot_trial::plan_variant`: collision-checked IK
//! for the pre-grasp pose, approach, close, lift and transit from home) plans it for the hand as
//! given or flipped, on the empty table, at the cell's centre and [`ReachSettings::grasp_height_m`].
//!
//! **View.** Points sampled on the surface of every robot geom at the home configuration must lie
//! outside the laser's fitted pan/tilt window and outside both stereo images (no occlusion is
//! assumed: a point in the view volume counts as seen).

use crate::error::Result;
use crate::exec::motion::{CollisionChecker, RobotIndex};
use crate::exec::robot_trial::{TrialSettings, plan_variant};
use crate::math::{Iso3, Matrix3, Point3, UnitQuat, Vector3};
use crate::world::{Models, Scene};
use mujoco_rs::prelude::{MjData, MjModel};
use mujoco_rs::wrappers::mj_model::MjtGeomBase as MjtGeom;
use nalgebra::Rotation3;
use serde::{Deserialize, Serialize};

/// The grid and directions of a reachability map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReachSettings {
    /// Cells along x and y over the `[placement]` region. Default 8 × 9 (about 5 cm cells).
    pub cells: [usize; 2],
    /// Height of the tcp above the table, metres. Default 0.06: the grasp points of the paper's
    /// objects (10-20 cm tall boxes, cups and bottles, Fig. 5) lie at about half their height or
    /// below, and 6 cm keeps a lateral hand's palm (half width 4 cm) clear of the table.
    pub grasp_height_m: f64,
    /// Grasp axis azimuths, degrees (an axis and its reverse are the same calliper axis, so
    /// 0..180 covers all). Default 0, 30, .., 150.
    pub azimuths_deg: Vec<f64>,
    /// Rolls about the grasp axis, degrees (the planner's sweep range −90..90). Default
    /// −90, −60, −30, 0, 30, 60, 90.
    pub rolls_deg: Vec<f64>,
    /// Planned width of the nominal grasp, metres. Default 0.05 (mid-range of the paper's objects,
    /// half the hand's 100 mm opening).
    pub width_m: f64,
}

impl Default for ReachSettings {
    fn default() -> Self {
        ReachSettings {
            cells: [8, 9],
            grasp_height_m: 0.06,
            azimuths_deg: (0..6).map(|k| k as f64 * 30.0).collect(),
            rolls_deg: vec![-90.0, -60.0, -30.0, 0.0, 30.0, 60.0, 90.0],
            width_m: 0.05,
        }
    }
}

/// One cell of the map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReachCell {
    /// Cell centre, world x, metres.
    pub x_m: f64,
    /// Cell centre, world y, metres.
    pub y_m: f64,
    /// Directions planned (hand as given or flipped).
    pub reachable: usize,
    /// Directions tried.
    pub total: usize,
    /// `reachable / total`.
    pub fraction: f64,
    /// Per direction (azimuth-major, then roll), whether it was planned.
    pub ok: Vec<bool>,
}

/// Points of the arm at home inside a sensor's view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ViewCheck {
    /// Surface points sampled on the robot's geoms.
    pub sampled: usize,
    /// Of those, inside the laser's pan/tilt window.
    pub laser: usize,
    /// ... inside the left camera's image.
    pub left_camera: usize,
    /// ... inside the right camera's image.
    pub right_camera: usize,
}

impl ViewCheck {
    /// True when no sensor sees any part of the arm.
    pub fn clear(&self) -> bool {
        self.laser == 0 && self.left_camera == 0 && self.right_camera == 0
    }
}

/// The reachability map (written as `reach.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReachMap {
    /// Arm base position, world, metres.
    pub base_position_m: [f64; 3],
    /// Arm base yaw, degrees.
    pub base_yaw_deg: f64,
    /// The settings used.
    pub settings: ReachSettings,
    /// Cells, x-major (row = x index).
    pub cells: Vec<ReachCell>,
    /// Smallest cell fraction.
    pub min_fraction: f64,
    /// Mean cell fraction.
    pub mean_fraction: f64,
    /// The arm at home against the sensors' views.
    pub view: ViewCheck,
}

/// The tcp pose (world frame) of a grasp at `p` whose closing axis (hand y) is horizontal at
/// `azimuth` (radians from world x) and whose approach (hand z) is straight down turned by `roll`
/// (radians) about that axis: roll 0 from above, ±π/2 horizontal.
pub(crate) fn direction_pose(p: Point3, azimuth: f64, roll: f64) -> Iso3 {
    let y = Vector3::new(azimuth.cos(), azimuth.sin(), 0.0);
    let z = -Vector3::z();
    let x = y.cross(&z);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Iso3::from_parts(p.coords.into(), UnitQuat::from_rotation_matrix(&r))
        * UnitQuat::from_axis_angle(&Vector3::y_axis(), roll)
}

/// The reachability map of `models`' placement region for the arm where `models/world.toml` puts
/// it, planned with `trial`'s motion settings. Deterministic (every planner is seeded).
///
/// # Errors
/// The empty scene does not compile or lacks the robot.
pub fn reach_map(models: &Models, settings: &ReachSettings, trial: &TrialSettings) -> Result<ReachMap> {
    let scene = Scene {
        name: "reach".into(),
        objects: Vec::new(),
    };
    let compiled = models.compile(&scene)?;
    let model = &compiled.model;
    let robot = &compiled.robot;
    let mut data = MjData::new(model);
    robot.arm.write_q(&mut data, &robot.arm.clamp(&trial.home_q));
    data.forward();
    let mut checker = CollisionChecker::new(model, robot, data.qpos());
    let mut scratch = MjData::new(model);
    let no_target = vec![false; model.ffi().ngeom as usize];
    let width = settings.width_m.min(models.gripper.max_opening_m);
    let opening = (width + models.gripper.approach_clearance_m).min(models.gripper.max_opening_m);
    let p = &models.world.placement;
    let [nx, ny] = settings.cells;
    let flip = UnitQuat::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
    let mut cells = Vec::new();
    for ix in 0..nx {
        for iy in 0..ny {
            let x = p.x_m[0] + (ix as f64 + 0.5) * (p.x_m[1] - p.x_m[0]) / nx.max(1) as f64;
            let y = p.y_m[0] + (iy as f64 + 0.5) * (p.y_m[1] - p.y_m[0]) / ny.max(1) as f64;
            let at = Point3::new(x, y, settings.grasp_height_m);
            let mut ok = Vec::new();
            for a in &settings.azimuths_deg {
                for r in &settings.rolls_deg {
                    let tcp = direction_pose(at, a.to_radians(), r.to_radians());
                    let planned = [tcp, tcp * flip].iter().any(|t| {
                        plan_variant(
                            robot,
                            &mut scratch,
                            &mut checker,
                            t,
                            opening,
                            width,
                            &no_target,
                            trial,
                        )
                        .is_ok()
                    });
                    ok.push(planned);
                }
            }
            let reachable = ok.iter().filter(|o| **o).count();
            let total = ok.len();
            cells.push(ReachCell {
                x_m: x,
                y_m: y,
                reachable,
                total,
                fraction: if total > 0 {
                    reachable as f64 / total as f64
                } else {
                    0.0
                },
                ok,
            });
        }
    }
    let min_fraction = cells.iter().map(|c| c.fraction).fold(f64::INFINITY, f64::min);
    let mean_fraction = cells.iter().map(|c| c.fraction).sum::<f64>() / cells.len().max(1) as f64;
    let view = arm_in_view(models, model, robot, &trial.home_q)?;
    Ok(ReachMap {
        base_position_m: models.world.arm.base_position_m,
        base_yaw_deg: models.world.arm.base_yaw_deg,
        settings: settings.clone(),
        cells,
        min_fraction: if min_fraction.is_finite() {
            min_fraction
        } else {
            0.0
        },
        mean_fraction,
        view,
    })
}

/// Surface points of every robot geom (cylinders, boxes, spheres, capsules) in `data`'s current
/// kinematics, world frame: rings of 16 points at 5 heights on cylinders and capsules, the 26
/// boundary points of a 3 × 3 × 3 grid on boxes, 14 points on spheres.
pub(crate) fn robot_surface_points(
    model: &MjModel,
    data: &MjData<&MjModel>,
    robot: &RobotIndex,
) -> Vec<Point3> {
    let mut out = Vec::new();
    let types = model.geom_type();
    let sizes = model.geom_size();
    for (g, is_robot) in robot.robot_geom.iter().enumerate() {
        if !is_robot {
            continue;
        }
        let p = data.geom_xpos()[g];
        let m = data.geom_xmat()[g];
        let r = Matrix3::from_row_slice(&m);
        let c = Vector3::new(p[0], p[1], p[2]);
        let s = sizes[g];
        let mut local = Vec::new();
        match types[g] {
            MjtGeom::mjGEOM_CYLINDER | MjtGeom::mjGEOM_CAPSULE => {
                for k in 0..5 {
                    let z = -s[1] + 2.0 * s[1] * k as f64 / 4.0;
                    for j in 0..16 {
                        let a = j as f64 * std::f64::consts::TAU / 16.0;
                        local.push(Vector3::new(s[0] * a.cos(), s[0] * a.sin(), z));
                    }
                }
            }
            MjtGeom::mjGEOM_BOX => {
                for i in -1..=1 {
                    for j in -1..=1 {
                        for k in -1..=1 {
                            if i != 0 || j != 0 || k != 0 {
                                local.push(Vector3::new(i as f64 * s[0], j as f64 * s[1], k as f64 * s[2]));
                            }
                        }
                    }
                }
            }
            _ => {
                for d in [Vector3::x(), Vector3::y(), Vector3::z()] {
                    local.push(d * s[0]);
                    local.push(-d * s[0]);
                }
                for i in [-1.0, 1.0] {
                    for j in [-1.0, 1.0] {
                        for k in [-1.0, 1.0] {
                            local.push(Vector3::new(i, j, k) * (s[0] / 3f64.sqrt()));
                        }
                    }
                }
            }
        }
        out.extend(local.into_iter().map(|l| Point3::from(c + r * l)));
    }
    out
}

/// How many surface points of the robot at configuration `home` lie in the laser's fitted window
/// and in each stereo image ([`crate::sensor::acquire::lab_laser`], [`Models::stereo_rig`]).
///
/// # Errors
/// An unusable sensor rig in `world.toml`.
pub fn arm_in_view(
    models: &Models,
    model: &MjModel,
    robot: &RobotIndex,
    home: &[f64; 7],
) -> Result<ViewCheck> {
    let mut data = MjData::new(model);
    robot.arm.write_q(&mut data, &robot.arm.clamp(home));
    data.kinematics();
    let points = robot_surface_points(model, &data, robot);
    let laser =
        crate::sensor::acquire::lab_laser(models, &crate::sensor::acquire::SensorSettings::default())?;
    let rig = models.stereo_rig()?;
    let inv_laser = laser.pose.inverse();
    let (pan, tilt) = (laser.pan_range_deg, laser.tilt_range_deg);
    let in_laser = |p: &Point3| {
        let l = inv_laser * p;
        let pa = l.y.atan2(l.x).to_degrees();
        let ti = l.z.atan2(l.x.hypot(l.y)).to_degrees();
        l.x > 0.0 && pa >= pan.0 && pa <= pan.1 && ti >= tilt.0 && ti <= tilt.1
    };
    let intr = &rig.intrinsics;
    let in_camera = |pose: &Iso3, p: &Point3| {
        intr.project(&(pose.inverse() * p)).is_some_and(|uv| {
            uv.x >= 0.0 && uv.y >= 0.0 && uv.x < intr.width as f64 && uv.y < intr.height as f64
        })
    };
    let (left, right) = (rig.left_camera_pose(), rig.right_camera_pose());
    Ok(ViewCheck {
        sampled: points.len(),
        laser: points.iter().filter(|p| in_laser(p)).count(),
        left_camera: points.iter().filter(|p| in_camera(&left, p)).count(),
        right_camera: points.iter().filter(|p| in_camera(&right, p)).count(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn direction_poses_point_down_at_roll_zero_and_sideways_at_ninety() {
        let p = Point3::new(0.1, 0.2, 0.06);
        let a = 0.7f64;
        let top = direction_pose(p, a, 0.0);
        assert!((top.rotation * Vector3::z() + Vector3::z()).norm() < 1e-12);
        let axis = Vector3::new(a.cos(), a.sin(), 0.0);
        let side = direction_pose(p, a, std::f64::consts::FRAC_PI_2);
        let approach = side.rotation * Vector3::z();
        assert!(approach.z.abs() < 1e-12, "horizontal approach: {approach:?}");
        assert!(
            approach.dot(&axis).abs() < 1e-12,
            "perpendicular to the grasp axis"
        );
        assert!(
            (side.rotation * Vector3::y() - axis).norm() < 1e-12,
            "closing axis kept"
        );
        assert_eq!(side.translation.vector, p.coords);
    }
}
