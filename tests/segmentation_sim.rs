//! Stages 1-2 of the planner (pre-processing, table, segmentation) on the clouds the simulated
//! sensors really produce: four paper scenes (eight of the ten objects) sensed by the laser, by
//! stereo (with its calibration error) and by both (stereo registered onto the laser by ICP).
//!
//! Checked per scene and modality: the table is found where the sensor sees it (stereo, both),
//! with the campaign's settings and with the defaults; each object is exactly one segment (a dark
//! object may be missing from the laser cloud: that is a real sensor outcome); each segment lies
//! on its object's true footprint and spans most of its seen side; no segment is made of table or
//! background points; and the campaign's planner (`planner_for`) plans on the same objects, with
//! each centre c on its object's footprint.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

use graspsim::campaign::trial_runner::planner_for;
use graspsim::cloud::PointCloud;
use graspsim::cloud::preprocess::preprocess_full;
use graspsim::exec::robot_trial::TrialSettings;
use graspsim::exec::settle::settled_data;
use graspsim::grasp::planner::PlannerSettings;
use graspsim::math::{Point3, Vector3};
use graspsim::segment::{Plane, TableModel, segment};
use graspsim::sensor::Modality;
use graspsim::sensor::acquire::{SensorSettings, acquire, lab_stereo};
use graspsim::world::scene::Scene;
use graspsim::world::{Models, Shape};

/// An object's settled pose and footprint, world frame.
struct Truth {
    name: String,
    x: f64,
    y: f64,
    yaw: f64,
    /// Footprint half sizes along the object's x and y, metres (the radius twice when round).
    hx: f64,
    hy: f64,
    round: bool,
    /// Returns little red laser light: the laser cloud may miss it.
    dark: bool,
}

impl Truth {
    /// Coordinates of `p`'s top view in the object's frame.
    fn local(&self, p: &Point3) -> (f64, f64) {
        let (s, c) = self.yaw.sin_cos();
        let (dx, dy) = (p.x - self.x, p.y - self.y);
        (c * dx + s * dy, -s * dx + c * dy)
    }

    /// Top-view distance of `p` outside the footprint (0 inside), metres.
    fn outside(&self, p: &Point3) -> f64 {
        let (a, b) = self.local(p);
        if self.round {
            (a.hypot(b) - self.hx).max(0.0)
        } else {
            (a.abs() - self.hx).max(0.0).hypot((b.abs() - self.hy).max(0.0))
        }
    }
}

/// Senses `scene` (seed 1) with every modality, as `graspsim scan --seed 1` does.
fn sense(models: &Models, scene: &str) -> (Vec<Truth>, Vec<(Modality, PointCloud)>) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes/paper")
        .join(format!("{scene}.toml"));
    let scene = Scene::load(&path, &models.library, &models.world).expect("paper scene loads");
    let compiled = models.compile(&scene).expect("scene compiles");
    let settings = SensorSettings::default();
    let home = TrialSettings::default().home_q;
    let mut stereo = lab_stereo(models, &settings).expect("stereo pipeline");
    let calibration = models
        .world
        .draw_calibration_error(graspsim::campaign::seed::calibration_seed(1, &scene.name, 0));
    let mut truths = Vec::new();
    let mut clouds = Vec::new();
    for modality in Modality::ALL {
        let mut data = settled_data(&compiled, &home, 0.3).expect("scene settles");
        if truths.is_empty() {
            for (o, b) in scene.objects.iter().zip(&compiled.objects) {
                let pose = compiled.body_pose(&data, b.body);
                let x_axis = pose.rotation * Vector3::x();
                let half = o.spec.shape.half_extents();
                truths.push(Truth {
                    name: o.spec.name.clone(),
                    x: pose.translation.x,
                    y: pose.translation.y,
                    yaw: x_axis.y.atan2(x_axis.x),
                    hx: half.x,
                    hy: half.y,
                    round: matches!(o.spec.shape, Shape::Cylinder { .. } | Shape::Revolved { .. }),
                    dark: o.spec.optics.red_reflectance < 0.3,
                });
            }
        }
        let acq = acquire(
            models,
            &compiled,
            &mut data,
            modality,
            1,
            &calibration,
            &settings,
            &mut stereo,
            false,
        )
        .expect("acquisition runs");
        clouds.push((modality, acq.cloud));
    }
    (truths, clouds)
}

/// The planner settings of the campaign (`planner_for`): up hint +z; the laser gets the known
/// table z = 0, stereo and both detect it.
fn campaign_settings(modality: Modality) -> PlannerSettings {
    let mut s = PlannerSettings::default();
    s.segment.up_hint = Some(Vector3::z());
    s.segment.table = match modality {
        Modality::Laser => TableModel::Known(Plane {
            normal: Vector3::z(),
            offset: 0.0,
        }),
        Modality::Stereo | Modality::Both => TableModel::Detect,
    };
    s
}

/// How far a segment may stray from its footprint in the top view, metres: the laser is exact to
/// millimetres; stereo adds edge fattening of a few pixels and, alone, its calibration error (up
/// to about a centimetre at the table).
fn tolerance(modality: Modality) -> f64 {
    match modality {
        Modality::Laser => 0.006,
        Modality::Both => 0.012,
        Modality::Stereo => 0.018,
    }
}

/// The `q` quantile of `v` (sorts it).
fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Checks one segmentation against the truth; returns the segment sizes per object.
fn check_segments(
    label: &str,
    modality: Modality,
    points: &[Point3],
    objects: &[Vec<usize>],
    truths: &[Truth],
) -> Vec<usize> {
    let tol = tolerance(modality);
    let mut sizes = vec![0usize; truths.len()];
    let mut counts = vec![0usize; truths.len()];
    for (k, seg) in objects.iter().enumerate() {
        // The object this segment lies on: most of its points within the tolerance of the
        // footprint; a segment on no object is table or background.
        let near = |t: &Truth| seg.iter().filter(|&&i| t.outside(&points[i]) <= tol).count();
        let (best, on) = truths
            .iter()
            .enumerate()
            .map(|(j, t)| (j, near(t)))
            .max_by_key(|x| x.1)
            .expect("scenes have objects");
        let t = &truths[best];
        assert!(
            on * 100 >= seg.len() * 95,
            "{label}: segment {k} ({} points) lies on no object: {on} on {}",
            seg.len(),
            t.name
        );
        counts[best] += 1;
        sizes[best] = seg.len();
        // Its top-view extent (2nd to 98th percentile, a few fringe points aside) stays on the
        // footprint and spans most of the seen side: at least half of the wider side.
        let (mut a, mut b): (Vec<f64>, Vec<f64>) = seg.iter().map(|&i| t.local(&points[i])).unzip();
        let (a0, a1, b0, b1) = (
            quantile(&mut a, 0.02),
            quantile(&mut a, 0.98),
            quantile(&mut b, 0.02),
            quantile(&mut b, 0.98),
        );
        assert!(
            a0 >= -t.hx - tol && a1 <= t.hx + tol && b0 >= -t.hy - tol && b1 <= t.hy + tol,
            "{label}: {} spans a [{a0:.3}, {a1:.3}] b [{b0:.3}, {b1:.3}], footprint ±{:.3} x ±{:.3}",
            t.name,
            t.hx,
            t.hy
        );
        let (wide, span) = if t.hx >= t.hy {
            (t.hx, a1 - a0)
        } else {
            (t.hy, b1 - b0)
        };
        assert!(
            span >= wide,
            "{label}: {} spans only {span:.3} m of its {:.3} m side",
            t.name,
            2.0 * wide
        );
    }
    for (t, &c) in truths.iter().zip(&counts) {
        let allowed_missing = modality == Modality::Laser && t.dark;
        assert!(
            c == 1 || (c == 0 && allowed_missing),
            "{label}: {} is {c} segments (sizes per object {sizes:?})",
            t.name
        );
    }
    sizes
}

#[test]
fn paper_scenes_segment_into_their_objects_in_every_modality() {
    let models = Models::load_default().expect("shipped models load");
    let mut summary = Vec::new();
    for scene in ["s01", "s07", "s12", "s14"] {
        let (truths, clouds) = sense(&models, scene);
        for (modality, cloud) in &clouds {
            let label = format!("{scene} {}", modality.as_str());
            let settings = campaign_settings(*modality);
            let pre = preprocess_full(cloud, &settings.filter, &settings.smooth);
            let seg = segment(&pre.cloud, &settings.segment).expect("segmentation runs");
            if *modality != Modality::Laser {
                let t = seg.table.unwrap_or_else(|| panic!("{label}: no table"));
                assert!(t.normal.z > 1.5f64.to_radians().cos(), "{label}: table {t:?}");
                assert!(t.offset.abs() < 0.012, "{label}: table {t:?}");
            }
            let sizes = check_segments(&label, *modality, &pre.cloud.points, &seg.objects, &truths);
            summary.push(format!(
                "{label}: {} segments, sizes {sizes:?}",
                seg.objects.len()
            ));

            // The campaign's planner sees the same objects, each centre c on its footprint.
            let planner = planner_for("paper", *modality).expect("the paper planner exists");
            let plan = planner.plan(cloud, &models.gripper).expect("plans");
            assert_eq!(plan.objects.len(), seg.objects.len(), "{label}");
            assert_eq!(plan.table.is_some(), seg.table.is_some(), "{label}");
            for o in &plan.objects {
                let d = truths
                    .iter()
                    .map(|t| t.outside(&o.centre))
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    d <= tolerance(*modality),
                    "{label}: centre {:?} is {d:.3} m off",
                    o.centre
                );
            }

            // With the defaults (no up hint) the table that stereo sees is found all the same.
            if *modality != Modality::Laser {
                let defaults = PlannerSettings::default();
                let pre = preprocess_full(cloud, &defaults.filter, &defaults.smooth);
                let seg = segment(&pre.cloud, &defaults.segment).expect("segmentation runs");
                assert!(seg.table.is_some(), "{label}: no table without the up hint");
                check_segments(
                    &format!("{label} (defaults)"),
                    *modality,
                    &pre.cloud.points,
                    &seg.objects,
                    &truths,
                );
            }
        }
    }
    eprintln!("{}", summary.join("\n"));
}
