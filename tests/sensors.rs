//! The simulated sensors on small MJCF scenes written here: the laser's returns, noise, missing
//! data and mixed pixels; the renderer's colours, depth, row order, reuse and threads.
//!
//! The render tests need EGL (CI installs libegl1 libegl-mesa0 libgl1-mesa-dri); without it they
//! fail with a message that says so.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

use graspsim::math::{Iso3, Point3, Vector3};
use graspsim::sensor::laser::{LaserError, LaserScanner, MixedPixelSettings, PointTruth, RayFilter, scan};
use graspsim::sensor::stereo::render::{
    RenderError, RenderedView, ViewRenderer, camera_id, gpu_fingerprint, render_views,
    thread_renderer_contexts,
};
use graspsim::world::optics::{LabelBand, LaserReturnModel, SurfaceOptics};
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};

const MATTE_RED: SurfaceOptics = SurfaceOptics {
    red_reflectance: 0.7,
    specularity: 0.0,
    specular_lobe_deg: 0.0,
    transparency: 0.0,
    label: None,
};
const MATTE_WHITE: SurfaceOptics = SurfaceOptics {
    red_reflectance: 0.8,
    specularity: 0.0,
    specular_lobe_deg: 0.0,
    transparency: 0.0,
    label: None,
};
const GLOSSY: SurfaceOptics = SurfaceOptics {
    red_reflectance: 0.7,
    specularity: 0.9,
    specular_lobe_deg: 10.0,
    transparency: 0.0,
    label: None,
};

/// A scene: the blue table (top at z = 0, group 0), optional extra world geoms, and one free box
/// (group 2) centred at `BOX_POS`, turned 25° about z, half sizes `BOX_HALF`.
const BOX_POS: [f64; 3] = [0.05, 0.02, 0.06];
const BOX_HALF: [f64; 3] = [0.04, 0.03, 0.06];
const BOX_YAW_DEG: f64 = 25.0;

fn box_scene(extra: &str) -> String {
    format!(
        r#"<mujoco>
  <visual><quality offsamples="0"/><global offwidth="320" offheight="240"/></visual>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1" castshadow="false"/>
    <geom name="table" type="box" size="0.5 0.4 0.01" pos="0 0 -0.01" rgba="0.1 0.2 0.8 1" group="0"/>
    {extra}
    <body name="box" pos="{} {} {}" euler="0 0 {BOX_YAW_DEG}">
      <freejoint/>
      <geom name="box" type="box" size="{} {} {}" rgba="0.9 0.1 0.1 1" group="2"/>
    </body>
  </worldbody>
</mujoco>"#,
        BOX_POS[0], BOX_POS[1], BOX_POS[2], BOX_HALF[0], BOX_HALF[1], BOX_HALF[2]
    )
}

/// A matte wall just behind the box (its front face at x = 0.19), so that the box's top edge
/// stands out against it from the scanner (the sides stand out against the blue table).
const WALL: &str = r#"<geom name="wall" type="box" size="0.01 0.4 0.3" pos="0.2 0 0.3" group="0"/>"#;

fn load(xml: &str) -> MjModel {
    MjModel::from_xml_string(xml).unwrap_or_else(|e| panic!("test scene does not compile: {e:?}"))
}

fn geom(model: &MjModel, name: &str) -> usize {
    model
        .name_to_id(MjtObjBase::mjOBJ_GEOM, name)
        .unwrap_or_else(|| panic!("no geom {name}"))
}

/// Optics per geom id: the named geoms get theirs, the rest are invisible to the laser.
fn optics(model: &MjModel, named: &[(&str, SurfaceOptics)]) -> Vec<SurfaceOptics> {
    let mut o = vec![SurfaceOptics::INVISIBLE_TO_LASER; model.ngeom() as usize];
    for (name, optics) in named {
        o[geom(model, name)] = *optics;
    }
    o
}

/// A scanner without noise, outliers or mixed pixels, with the hard-threshold limit of the
/// detection model (spread 0), aimed at the table from the default pose, at `step_deg` over the
/// window that covers `points`.
fn exact_scanner(points: &[Point3], step_deg: f64) -> LaserScanner {
    let mut s = LaserScanner {
        return_model: LaserReturnModel {
            detection_spread_ln: 0.0,
            ..Default::default()
        },
        pan_step_deg: step_deg,
        tilt_step_deg: step_deg,
        range_noise_sigma_m: 0.0,
        range_noise_per_m: 0.0,
        outlier_fraction: 0.0,
        mixed_pixel: MixedPixelSettings {
            enabled: false,
            ..Default::default()
        },
        ..Default::default()
    };
    s.fit_window(points, 1.0).unwrap();
    s
}

fn table_corners() -> Vec<Point3> {
    let mut c = Vec::new();
    for (x, y) in [(-0.5, -0.4), (0.5, -0.4), (-0.5, 0.4), (0.5, 0.4)] {
        c.push(Point3::new(x, y, 0.0));
        c.push(Point3::new(x, y, 0.2));
    }
    c
}

fn box_pose() -> Iso3 {
    Iso3::new(Vector3::from(BOX_POS), Vector3::z() * BOX_YAW_DEG.to_radians())
}

/// Distance from `p` to the surface of the box, and the outward normal of the nearest face.
fn box_surface(p: &Point3) -> (f64, Vector3) {
    let pose = box_pose();
    let l = pose.inverse() * p;
    let h = Vector3::from(BOX_HALF);
    // The face whose plane is nearest.
    let (axis, gap) = (0..3)
        .map(|i| (i, (l[i].abs() - h[i]).abs()))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    let outside = Vector3::new(
        (l.x.abs() - h.x).max(0.0),
        (l.y.abs() - h.y).max(0.0),
        (l.z.abs() - h.z).max(0.0),
    );
    let distance = if outside.norm() > 0.0 { outside.norm() } else { gap };
    let mut n = Vector3::zeros();
    n[axis] = l[axis].signum();
    (distance, pose.rotation * n)
}

#[test]
fn laser_sees_the_box_and_not_the_blue_table() {
    let model = load(&box_scene(""));
    let mut data = MjData::new(&model);
    data.forward();
    let optics = optics(
        &model,
        &[("box", MATTE_RED), ("table", SurfaceOptics::INVISIBLE_TO_LASER)],
    );
    let scanner = exact_scanner(&table_corners(), 0.25);
    let s = scan(&mut data, &optics, &scanner, &RayFilter::default(), 1).unwrap();

    let box_id = geom(&model, "box");
    assert!(s.stats.returns > 500, "the box is seen: {:?}", s.stats);
    assert!(
        s.stats.dropped_dark > 10 * s.stats.returns,
        "the table swallows its rays: {:?}",
        s.stats
    );
    assert_eq!(s.stats.rays, scanner.ray_count());
    assert_eq!(
        s.stats.rays,
        s.stats.no_hit + s.stats.dropped_dark + s.stats.dropped_specular + s.stats.returns
    );
    assert_eq!(s.cloud.len(), s.stats.returns);
    assert!(s.geom.iter().all(|&g| g == box_id), "only the box returns");
    assert_eq!(s.cloud.viewpoint, Some(scanner.origin()));
    assert!(s.cloud.sources.as_ref().is_some_and(|v| v.len() == s.cloud.len()));
    let origin = scanner.origin();
    for (i, p) in s.cloud.points.iter().enumerate() {
        let (distance, normal) = box_surface(p);
        assert!(distance < 1e-6, "point {p} is {distance} m off the box");
        // MuJoCo's normal, through the intensity, equals the analytic face normal; the
        // intensity falls with the square of the range.
        let d = (p - origin).normalize();
        let range_gain = (scanner.return_model.reference_range_m / (p - origin).norm()).powi(2);
        let expected = 0.7 * d.dot(&normal).abs() * range_gain;
        assert!(
            (f64::from(s.intensity[i]) - expected).abs() < 1e-5,
            "intensity {} vs {expected}",
            s.intensity[i]
        );
        assert!(f64::from(s.intensity[i]) >= scanner.return_model.detection_threshold * (1.0 - 1e-6));
    }
    // The organised grid: ray indices are increasing and each names the ray through its point.
    assert!(s.ray_index.windows(2).all(|w| w[0] < w[1]));
    let dirs = scanner.ray_directions();
    for (p, &i) in s.cloud.points.iter().zip(&s.ray_index) {
        let d = Vector3::from(dirs[i]);
        assert!((p - origin).normalize().cross(&d).norm() < 1e-9);
    }

    // Now with range noise: the same rays return, and the range errors are Gaussian with the
    // configured σ = σ0 + k·range.
    let noisy = LaserScanner {
        range_noise_sigma_m: 0.002,
        range_noise_per_m: 0.001,
        ..scanner.clone()
    };
    let n = scan(&mut data, &optics, &noisy, &RayFilter::default(), 1).unwrap();
    assert_eq!(n.ray_index, s.ray_index);
    let z: Vec<f64> = s
        .cloud
        .points
        .iter()
        .zip(&n.cloud.points)
        .map(|(exact, measured)| {
            let r = (exact - origin).norm();
            ((measured - origin).norm() - r) / (0.002 + 0.001 * r)
        })
        .collect();
    let count = z.len() as f64;
    let mean = z.iter().sum::<f64>() / count;
    let std = (z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / count).sqrt();
    let within_3 = z.iter().filter(|v| v.abs() <= 3.0).count() as f64 / count;
    assert!(mean.abs() < 0.1, "mean error {mean} σ");
    assert!((std - 1.0).abs() < 0.06, "error spread {std} σ");
    assert!(within_3 > 0.99, "{within_3} within 3σ");
    assert!(z.iter().all(|v| v.abs() < 6.0));
    // A noisy point is never farther from the box than its range error.
    for (p, zi) in n.cloud.points.iter().zip(&z) {
        let r = (p - origin).norm();
        assert!(box_surface(p).0 <= zi.abs() * (0.002 + 0.001 * r) + 1e-6);
    }
}

#[test]
fn glossy_surfaces_return_only_near_normal_incidence() {
    // Two spheres beside the box (not behind it), radius 6 cm, resting on the table.
    let sphere = |name: &str, y: f64| {
        format!(
            r#"<geom name="{name}" type="sphere" size="0.06" pos="-0.1 {y} 0.06" rgba="0.8 0.8 0.8 1" group="2"/>"#
        )
    };
    let xml = box_scene(&format!("{}{}", sphere("glossy", -0.2), sphere("matte", 0.2)));
    let model = load(&xml);
    let mut data = MjData::new(&model);
    data.forward();
    let optics = optics(
        &model,
        &[("glossy", GLOSSY), ("matte", MATTE_WHITE), ("box", MATTE_RED)],
    );
    let around = |y: f64| -> Vec<Point3> {
        let mut c = Vec::new();
        for dx in [-0.07, 0.07] {
            for dy in [-0.07, 0.07] {
                for z in [-0.01, 0.13] {
                    c.push(Point3::new(-0.1 + dx, y + dy, z));
                }
            }
        }
        c
    };
    let (glossy_id, matte_id) = (geom(&model, "glossy"), geom(&model, "matte"));
    let mut incidences = |y: f64, id: usize| -> (Vec<f64>, graspsim::sensor::LaserStats) {
        let scanner = exact_scanner(&around(y), 0.1);
        let s = scan(&mut data, &optics, &scanner, &RayFilter::default(), 3).unwrap();
        let centre = Point3::new(-0.1, y, 0.06);
        let angles = s
            .cloud
            .points
            .iter()
            .zip(&s.geom)
            .filter(|(_, g)| **g == id)
            .map(|(p, _)| {
                assert!(
                    ((p - centre).norm() - 0.06).abs() < 1e-6,
                    "the point lies on the sphere"
                );
                let normal = (p - centre).normalize();
                let view = (scanner.origin() - p).normalize();
                normal.dot(&view).clamp(-1.0, 1.0).acos().to_degrees()
            })
            .collect();
        (angles, s.stats)
    };
    let (glossy, glossy_stats) = incidences(-0.2, glossy_id);
    assert!(
        glossy.len() >= 20,
        "the glint near normal incidence is seen: {} points",
        glossy.len()
    );
    // The lobe falls smoothly: 0.9·exp(−ln 2·tan²θ/tan²10°) plus the 0.07·cos θ diffuse part
    // reaches the threshold (0.08 at 1 m; the sphere's near side is 0.93-1.0 m away) at 22-26°:
    // beyond the lobe's half-width, not at it.
    let worst = glossy.iter().cloned().fold(0.0, f64::max);
    assert!(
        worst < 28.0 && worst > 1.5 * GLOSSY.specular_lobe_deg,
        "the last glossy return at {worst}° incidence"
    );
    assert!(
        glossy_stats.dropped_specular > 3 * glossy.len(),
        "most of the sphere is mirrored away"
    );

    let (matte, matte_stats) = incidences(0.2, matte_id);
    // Seen up to about 84° incidence, against about 25° for the glint: sin²84° / sin²25° ≈ 5.5
    // times the points.
    assert!(
        matte.len() > 4 * glossy.len(),
        "the matte sphere is seen nearly whole: {} vs {} points",
        matte.len(),
        glossy.len()
    );
    assert!(matte.iter().cloned().fold(0.0, f64::max) > 70.0);
    assert_eq!(matte_stats.dropped_specular, 0);
}

#[test]
fn mesh_normals_are_the_face_normals() {
    // A wedge whose slope, normal (−1, 0, 1)/√2, faces the scanner behind and above it.
    let wedge = r#"<geom name="wedge" type="mesh" mesh="wedge" pos="-0.3 0.1 0" rgba="1 1 1 1" group="2"/>"#;
    let xml = box_scene(wedge).replace(
        "<worldbody>",
        r#"<asset><mesh name="wedge" vertex="0 0 0  0.1 0 0  0 0.1 0  0.1 0.1 0  0.1 0 0.1  0.1 0.1 0.1"/></asset>
  <worldbody>"#,
    );
    let model = load(&xml);
    let mut data = MjData::new(&model);
    data.forward();
    let optics = optics(&model, &[("wedge", MATTE_WHITE)]);
    let scanner = exact_scanner(&table_corners(), 0.2);
    let s = scan(&mut data, &optics, &scanner, &RayFilter::default(), 1).unwrap();
    let wedge_id = geom(&model, "wedge");
    // Its five faces: the slope, the two triangular sides, the back and the bottom.
    let faces = [
        Vector3::new(-1.0, 0.0, 1.0).normalize(),
        -Vector3::y(),
        Vector3::y(),
        Vector3::x(),
        -Vector3::z(),
    ];
    let mut on_slope = 0;
    for ((p, g), i) in s.cloud.points.iter().zip(&s.geom).zip(&s.intensity) {
        if *g != wedge_id {
            continue;
        }
        let d = (p - scanner.origin()).normalize();
        let range_gain = (scanner.return_model.reference_range_m / (p - scanner.origin()).norm()).powi(2);
        let measured = f64::from(*i) / (0.8 * range_gain);
        let face = faces
            .iter()
            .position(|n| (d.dot(n).abs() - measured).abs() < 1e-5);
        assert!(
            face.is_some(),
            "a wedge point with cos(incidence) {measured} fits no face normal"
        );
        on_slope += usize::from(face == Some(0));
    }
    assert!(on_slope > 100, "the slope is seen: {on_slope} points");
}

#[test]
fn scans_are_deterministic_in_the_seed() {
    let model = load(&box_scene(WALL));
    let mut data = MjData::new(&model);
    data.forward();
    let optics = optics(&model, &[("box", MATTE_RED), ("wall", MATTE_WHITE)]);
    let mut scanner = LaserScanner {
        pan_step_deg: 0.3,
        tilt_step_deg: 0.3,
        outlier_fraction: 0.01,
        ..Default::default()
    };
    scanner.fit_window(&table_corners(), 1.0).unwrap();
    let a = scan(&mut data, &optics, &scanner, &RayFilter::default(), 5).unwrap();
    let b = scan(&mut data, &optics, &scanner, &RayFilter::default(), 5).unwrap();
    let c = scan(&mut data, &optics, &scanner, &RayFilter::default(), 6).unwrap();
    assert_eq!(a, b);
    assert!(a.stats.outliers > 0 && a.stats.mixed_pixels > 0, "{:?}", a.stats);
    assert_ne!(a.cloud.points, c.cloud.points);
    assert_ne!(a.ray_index, c.ray_index, "the detection draws follow the seed");
    // Outliers lie in front of the surface their ray hit.
    let exact = scan(
        &mut data,
        &optics,
        &LaserScanner {
            outlier_fraction: 0.0,
            mixed_pixel: MixedPixelSettings {
                enabled: false,
                ..scanner.mixed_pixel
            },
            ..scanner.clone()
        },
        &RayFilter::default(),
        5,
    )
    .unwrap();
    let origin = scanner.origin();
    for (i, t) in a.truth.iter().enumerate() {
        if *t == PointTruth::Outlier {
            let k = exact.ray_index.binary_search(&a.ray_index[i]).unwrap();
            let (r, r_true) = (
                (a.cloud.points[i] - origin).norm(),
                (exact.cloud.points[k] - origin).norm(),
            );
            assert!(
                r < 0.96 * r_true + 0.01 && r > 0.19 * r_true - 0.01,
                "outlier at {r} for a surface at {r_true}"
            );
        }
    }
}

#[test]
fn mixed_pixels_make_a_veil_between_foreground_and_background() {
    let model = load(&box_scene(WALL));
    let mut data = MjData::new(&model);
    data.forward();
    let optics = optics(&model, &[("box", MATTE_RED), ("wall", MATTE_WHITE)]);
    let near_box: Vec<Point3> = [(-0.05, -0.1), (0.2, -0.1), (-0.05, 0.1), (0.2, 0.1)]
        .iter()
        .flat_map(|&(x, y)| [Point3::new(x, y, 0.0), Point3::new(x, y, 0.2)])
        .collect();
    let clean = exact_scanner(&near_box, 0.1);
    let (box_id, wall_id) = (geom(&model, "box"), geom(&model, "wall"));
    let wall_distance = |p: &Point3| (p.x - 0.19).abs();

    let s = scan(&mut data, &optics, &clean, &RayFilter::default(), 2).unwrap();
    assert_eq!(s.stats.mixed_pixels, 0);
    for (p, g) in s.cloud.points.iter().zip(&s.geom) {
        let d = if *g == box_id {
            box_surface(p).0
        } else {
            wall_distance(p)
        };
        assert!(*g == box_id || *g == wall_id);
        assert!(d < 1e-6, "without mixed pixels every point is on a surface");
    }

    let veiled = LaserScanner {
        mixed_pixel: MixedPixelSettings {
            enabled: true,
            jump_m: 0.02,
            probability: 1.0,
        },
        ..clean.clone()
    };
    let v = scan(&mut data, &optics, &veiled, &RayFilter::default(), 2).unwrap();
    assert_eq!(
        v.ray_index, s.ray_index,
        "mixing moves points, it neither adds nor removes rays"
    );
    let mixed: Vec<&Point3> = v
        .cloud
        .points
        .iter()
        .zip(&v.truth)
        .filter(|(_, t)| **t == PointTruth::MixedPixel)
        .map(|(p, _)| p)
        .collect();
    assert_eq!(mixed.len(), v.stats.mixed_pixels);
    assert!(
        mixed.len() > 50,
        "the box outline against the wall makes a veil: {}",
        mixed.len()
    );
    let in_mid_air = mixed
        .iter()
        .filter(|p| box_surface(p).0 > 0.005 && wall_distance(p) > 0.005)
        .count();
    assert!(
        in_mid_air > mixed.len() / 2,
        "{in_mid_air} of {} mixed points float in mid-air",
        mixed.len()
    );
    // Points that are not mixed are untouched.
    for ((p, q), t) in v.cloud.points.iter().zip(&s.cloud.points).zip(&v.truth) {
        if *t == PointTruth::Surface {
            assert_eq!(p, q);
        }
    }
}

#[test]
fn robot_geoms_and_excluded_bodies_are_not_seen() {
    // A "robot arm" plate in group 1 right in front of the box.
    let model = load(&box_scene(
        r#"<geom name="arm" type="box" size="0.01 0.2 0.2" pos="-0.1 0 0.1" group="1"/>"#,
    ));
    let mut data = MjData::new(&model);
    data.forward();
    let arm_id = geom(&model, "arm");
    let box_id = geom(&model, "box");
    let optics = optics(&model, &[("box", MATTE_RED), ("arm", SurfaceOptics::ROBOT)]);
    let scanner = exact_scanner(&table_corners(), 0.3);

    let hidden = scan(&mut data, &optics, &scanner, &RayFilter::default(), 1).unwrap();
    assert!(!hidden.geom.contains(&arm_id));
    assert!(hidden.geom.iter().filter(|&&g| g == box_id).count() > 100);

    let all_groups = RayFilter {
        geomgroup: [1; 6],
        ..Default::default()
    };
    let seen = scan(&mut data, &optics, &scanner, &all_groups, 1).unwrap();
    assert!(seen.geom.contains(&arm_id), "with group 1 on the arm is seen");
    assert!(
        seen.geom.iter().filter(|&&g| g == box_id).count()
            < hidden.geom.iter().filter(|&&g| g == box_id).count(),
        "and it shadows part of the box"
    );

    let box_body = model.name_to_id(MjtObjBase::mjOBJ_BODY, "box").unwrap();
    let no_box = RayFilter {
        body_exclude: Some(box_body),
        ..Default::default()
    };
    let s = scan(&mut data, &optics, &scanner, &no_box, 1).unwrap();
    assert_eq!(
        s.stats.returns, 0,
        "with the box body excluded only the blue table is left"
    );
}

#[test]
fn bad_scan_input_is_an_error() {
    let model = load(&box_scene(""));
    let mut data = MjData::new(&model);
    data.forward();
    let scanner = exact_scanner(&table_corners(), 1.0);
    let short = vec![MATTE_RED; 1];
    assert_eq!(
        scan(&mut data, &short, &scanner, &RayFilter::default(), 0).unwrap_err(),
        LaserError::OpticsLength { got: 1, ngeom: 2 }
    );
    let mut bad = optics(&model, &[("box", MATTE_RED)]);
    bad[1].specularity = 2.0;
    assert!(matches!(
        scan(&mut data, &bad, &scanner, &RayFilter::default(), 0),
        Err(LaserError::InvalidOptics {
            geom: 1,
            field: "specularity",
            ..
        })
    ));
    let good = optics(&model, &[("box", MATTE_RED)]);
    let far_body = RayFilter {
        body_exclude: Some(99),
        ..Default::default()
    };
    assert!(matches!(
        scan(&mut data, &good, &scanner, &far_body, 0),
        Err(LaserError::BodyOutOfRange { body: 99, .. })
    ));
    let broken = LaserScanner {
        tilt_step_deg: -1.0,
        ..scanner
    };
    assert!(matches!(
        scan(&mut data, &good, &broken, &RayFilter::default(), 0),
        Err(LaserError::InvalidSetting {
            field: "tilt_step_deg",
            ..
        })
    ));
}

/// Rays of `scanner` that meet the top face (z = `BOX_POS.z + BOX_HALF.z`) of the box from above,
/// with their range and cos(incidence), found analytically.
fn rays_on_box_top(scanner: &LaserScanner) -> Vec<(usize, f64, f64)> {
    let top = BOX_POS[2] + BOX_HALF[2];
    let origin = scanner.origin();
    let inverse = box_pose().inverse();
    let mut out = Vec::new();
    for (i, d) in scanner.ray_directions().iter().enumerate() {
        if d[2] >= 0.0 {
            continue;
        }
        let t = (top - origin.z) / d[2];
        let hit = origin + Vector3::from(*d) * t;
        let l = inverse * hit;
        // Keep clear of the edges, where the ray may meet a side face first.
        if l.x.abs() < BOX_HALF[0] - 0.002 && l.y.abs() < BOX_HALF[1] - 0.002 {
            out.push((i, t, -d[2]));
        }
    }
    out
}

#[test]
fn a_surface_near_the_threshold_is_lost_gradually_not_at_once() {
    // A dark box whose top, seen at about 56° incidence, returns about the threshold power: under
    // the smooth model some of its rays return, as many as the per-ray probabilities add up to.
    let model = load(&box_scene(""));
    let mut data = MjData::new(&model);
    data.forward();
    let mut scanner = exact_scanner(&table_corners(), 0.1);
    scanner.return_model = LaserReturnModel::default();
    let top_rays = rays_on_box_top(&scanner);
    let returns = scanner.return_model;
    let cos_mean = top_rays.iter().map(|r| r.2).sum::<f64>() / top_rays.len() as f64;
    let range_mean = top_rays.iter().map(|r| r.1).sum::<f64>() / top_rays.len() as f64;
    // ρ chosen so that the top's mean received power is the threshold.
    let rho = returns.detection_threshold / (cos_mean * returns.range_gain(range_mean));
    let dark = SurfaceOptics {
        red_reflectance: rho,
        ..MATTE_RED
    };
    let optics = optics(&model, &[("box", dark)]);
    let expected: f64 = top_rays
        .iter()
        .map(|&(_, t, c)| returns.detection_probability(rho * c * returns.range_gain(t)))
        .sum();
    let variance: f64 = top_rays
        .iter()
        .map(|&(_, t, c)| {
            let p = returns.detection_probability(rho * c * returns.range_gain(t));
            p * (1.0 - p)
        })
        .sum();
    let box_id = geom(&model, "box");
    let mut counts = Vec::new();
    for seed in [1, 2] {
        let s = scan(&mut data, &optics, &scanner, &RayFilter::default(), seed).unwrap();
        let on_top = top_rays
            .iter()
            .filter(|(i, ..)| s.ray_index.binary_search(i).is_ok_and(|k| s.geom[k] == box_id))
            .count() as f64;
        assert!(
            (on_top - expected).abs() < 4.0 * variance.sqrt() + 1.0,
            "{on_top} top returns, expected {expected:.1} ± {:.1}",
            variance.sqrt()
        );
        counts.push(on_top);
    }
    let n = top_rays.len() as f64;
    assert!(n > 200.0, "{n} rays on the top");
    assert!(
        counts.iter().all(|&c| c > 0.2 * n && c < 0.8 * n),
        "{counts:?} of {n}: partly seen"
    );
    // The hard threshold, for comparison, keeps all or nothing of rays of one power.
    let hard = exact_scanner(&table_corners(), 0.1);
    let bright = optics_with_box(&model, rho * 1.5);
    let s = scan(&mut data, &bright, &hard, &RayFilter::default(), 1).unwrap();
    let on_top = top_rays
        .iter()
        .filter(|(i, ..)| s.ray_index.binary_search(i).is_ok())
        .count();
    assert_eq!(
        on_top,
        top_rays.len(),
        "1.5 x the threshold: all of it under the hard limit"
    );
}

fn optics_with_box(model: &MjModel, rho: f64) -> Vec<SurfaceOptics> {
    optics(
        model,
        &[(
            "box",
            SurfaceOptics {
                red_reflectance: rho,
                ..MATTE_RED
            },
        )],
    )
}

#[test]
fn a_clear_bottle_is_seen_on_its_label_band_only() {
    // A clear upright cylinder (radius 33 mm, 165 mm tall) with a label from 45 to 115 mm, its body
    // frame at the bottom (as the world builds objects), the geom centred above it. The body is
    // lifted 0.2 m and turned, so the band's heights must be read in the body frame.
    let xml = box_scene(
        r#"<body name="bottle" pos="-0.1 -0.15 0.2" euler="0 0 40"><geom name="bottle" type="cylinder" size="0.033 0.0825" pos="0 0 0.0825" group="2"/></body>"#,
    );
    let model = load(&xml);
    let mut data = MjData::new(&model);
    data.forward();
    let band = LabelBand {
        z_range_m: [0.045, 0.115],
        red_reflectance: 0.6,
        specularity: 0.2,
        specular_lobe_deg: 10.0,
        transparency: 0.0,
    };
    let bottle = SurfaceOptics {
        red_reflectance: 0.0,
        specularity: 1.0,
        specular_lobe_deg: 3.0,
        transparency: 0.9,
        label: Some(band),
    };
    let optics = optics(&model, &[("bottle", bottle)]);
    let around: Vec<Point3> = [(-0.15, -0.2), (-0.05, -0.2), (-0.15, -0.1), (-0.05, -0.1)]
        .iter()
        .flat_map(|&(x, y)| [Point3::new(x, y, 0.19), Point3::new(x, y, 0.38)])
        .collect();
    let mut scanner = exact_scanner(&around, 0.1);
    scanner.return_model = LaserReturnModel::default();
    let s = scan(&mut data, &optics, &scanner, &RayFilter::default(), 9).unwrap();
    let id = geom(&model, "bottle");
    let heights: Vec<f64> = s
        .cloud
        .points
        .iter()
        .zip(&s.geom)
        .filter(|(_, g)| **g == id)
        .map(|(p, _)| p.z - 0.2)
        .collect();
    let on_band = heights.iter().filter(|&&z| (0.045..=0.115).contains(&z)).count();
    assert!(on_band > 300, "the label returns: {on_band} points");
    assert!(
        heights.len() - on_band <= on_band / 50,
        "the clear body hardly returns: {} points off the band, {on_band} on it",
        heights.len() - on_band
    );
    // The same bottle without its label: the clear body alone is (almost) invisible.
    let bare = SurfaceOptics {
        label: None,
        ..bottle
    };
    let plain = self::optics(&model, &[("bottle", bare)]);
    let b = scan(&mut data, &plain, &scanner, &RayFilter::default(), 9).unwrap();
    let seen = b.geom.iter().filter(|&&g| g == id).count();
    assert!(seen <= on_band / 50, "{seen} points on the bare clear bottle");
}

// ---------------------------------------------------------------------------------------------
// Rendering

/// A camera 1 m above the table looking straight down (MuJoCo cameras look along their −z; with
/// no rotation, image right = world +x and image up = world +y), a red box (top at z = 0.1)
/// under it and a green marker towards +y.
fn render_scene(box_half: f64) -> String {
    format!(
        r#"<mujoco>
  <visual>
    <quality offsamples="0"/><global offwidth="320" offheight="240"/>
    <headlight ambient="0.2 0.2 0.2" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" castshadow="false" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <geom name="table" type="box" size="0.5 0.4 0.01" pos="0 0 -0.01" rgba="0.1 0.2 0.8 1"/>
    <geom name="marker" type="box" size="0.03 0.03 0.01" pos="0 0.15 0.01" rgba="0.1 0.9 0.1 1"/>
    <body name="box" pos="0 0 0.05"><geom type="box" size="{box_half} {box_half} 0.05" rgba="0.9 0.1 0.1 1"/></body>
    <camera name="down" pos="0 0 1" fovy="45"/>
    <camera name="stereo_left" pos="-0.04 -0.6 0.6" xyaxes="1 0 0 0 0.7071 0.7071" fovy="45"/>
  </worldbody>
</mujoco>"#
    )
}

fn must<T>(r: Result<T, RenderError>) -> T {
    r.unwrap_or_else(|e| panic!("rendering failed: {e}"))
}

fn is_red(c: [u8; 3]) -> bool {
    let [r, g, b] = c.map(u16::from);
    r > 80 && r > 2 * g && r > 2 * b
}

fn is_green(c: [u8; 3]) -> bool {
    let [r, g, b] = c.map(u16::from);
    g > 80 && g > 2 * r && g > 2 * b
}

fn is_blue(c: [u8; 3]) -> bool {
    let [r, g, b] = c.map(u16::from);
    b > 2 * r && b > g
}

#[test]
fn render_shows_the_red_box_at_the_right_depth_and_upright() {
    let model = load(&render_scene(0.05));
    let mut data = MjData::new(&model);
    data.forward();
    let views = must(render_views(&mut data, &["down"], 320, 240));
    let v: &RenderedView = &views[0];
    assert_eq!(
        (v.width, v.height, v.rgb.len(), v.depth_m.len()),
        (320, 240, 320 * 240 * 3, 320 * 240)
    );
    assert_eq!(v.camera_id, camera_id(&model, "down").unwrap());
    assert!((v.fovy_rad - 45f64.to_radians()).abs() < 1e-12);
    assert!((v.camera_pose.translation.vector - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-12);

    let centre = v.rgb_at(160, 120).unwrap();
    assert!(is_red(centre), "the box is red in the middle: {centre:?}");
    // Depth along the optical axis: the box top is 0.9 m below the camera, over its whole face.
    for (x, y) in [(160, 120), (159, 119), (150, 130)] {
        let d = f64::from(v.depth_at(x, y).unwrap());
        assert!((d - 0.9).abs() < 1e-3, "depth {d} at ({x}, {y})");
    }
    // The table top (z = 0) beside the box.
    let table = f64::from(v.depth_at(60, 120).unwrap());
    assert!((table - 1.0).abs() < 1e-3, "table depth {table}");
    assert!(is_blue(v.rgb_at(60, 120).unwrap()));
    // Beyond the table's edge nothing is seen.
    assert!(v.depth_at(0, 0).unwrap().is_infinite());

    // Row 0 is the top of the picture: the marker at world +y (image up) is in the upper half.
    // Half the view at the marker's height spans tan(22.5°)·0.98 m = 0.406 m over 120 rows.
    let marker_row = (120.0 - 0.15 / (22.5f64.to_radians().tan() * 0.98) * 120.0).round() as usize;
    assert!(
        is_green(v.rgb_at(160, marker_row).unwrap()),
        "marker at row {marker_row}"
    );
    assert!(
        is_blue(v.rgb_at(160, 240 - marker_row).unwrap()),
        "the mirrored row is table"
    );

    let gray = v.gray();
    assert_eq!(gray.len(), 320 * 240);
}

#[test]
fn renderers_are_reused_and_rebuilt_only_for_new_content() {
    let model = load(&render_scene(0.05));
    let mut data = MjData::new(&model);
    data.forward();
    let first = must(render_views(&mut data, &["down", "stereo_left"], 320, 240));
    let again = must(render_views(&mut data, &["down", "stereo_left"], 320, 240));
    assert_eq!(first, again, "rendering is deterministic");
    assert_eq!(thread_renderer_contexts(), 1, "the thread's renderer is reused");
    assert_ne!(first[0].rgb, first[1].rgb, "two cameras, two pictures");

    // A second model with the same content reuses the context; a model with other meshes does not.
    let mesh_scene = |v: f64| {
        render_scene(0.05).replace(
            "<worldbody>",
            &format!(
                r#"<asset><mesh name="m" vertex="0 0 0  {v} 0 0  0 {v} 0  0 0 {v}"/></asset>
  <worldbody><geom type="mesh" mesh="m" pos="0.2 -0.2 0" rgba="1 1 0 1"/>"#
            ),
        )
    };
    let (a, a_again, b) = (
        load(&mesh_scene(0.1)),
        load(&mesh_scene(0.1)),
        load(&mesh_scene(0.15)),
    );
    assert_eq!(gpu_fingerprint(&a), gpu_fingerprint(&a_again));
    assert_ne!(gpu_fingerprint(&a), gpu_fingerprint(&b));
    let mut r = must(ViewRenderer::new(160, 120));
    let down = camera_id(&a, "down").unwrap();
    for (m, contexts) in [(&a, 1), (&a_again, 1), (&b, 2), (&a, 3)] {
        let mut d = MjData::new(m);
        d.forward();
        must(r.render(&mut d, &[down]));
        assert_eq!(r.contexts_created(), contexts);
    }
    // The same scene with another extent (MuJoCo's model size statistic) has other clipping
    // planes to linearise the depth with: the renderer must be rebuilt, or the depth would be wrong.
    let (small, large) = (
        load(&render_scene(0.05)),
        load(&render_scene(0.05).replace("<worldbody>", r#"<statistic extent="5"/><worldbody>"#)),
    );
    assert_ne!(small.stat().extent, large.stat().extent);
    let mut r = must(ViewRenderer::new(160, 120));
    for (m, contexts) in [(&small, 1), (&large, 2)] {
        let mut d = MjData::new(m);
        d.forward();
        let v = must(r.render(&mut d, &[down]));
        assert_eq!(r.contexts_created(), contexts);
        let z = f64::from(v[0].depth_at(80, 60).unwrap());
        assert!((z - 0.9).abs() < 1e-3, "box top at {z} m");
    }
}

#[test]
fn renders_run_in_two_threads_at_once() {
    let model = load(&render_scene(0.05));
    let barrier = std::sync::Barrier::new(2);
    let images: Vec<Vec<RenderedView>> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..2)
            .map(|_| {
                s.spawn(|| {
                    let mut data = MjData::new(&model);
                    data.forward();
                    barrier.wait();
                    let mut last = Vec::new();
                    for _ in 0..3 {
                        last = must(render_views(&mut data, &["down", "stereo_left"], 320, 240));
                    }
                    assert_eq!(thread_renderer_contexts(), 1);
                    last
                })
            })
            .collect();
        workers
            .into_iter()
            .map(|w| w.join().expect("render thread panicked"))
            .collect()
    });
    assert_eq!(images[0], images[1], "both threads render the same pictures");
    assert!(is_red(images[0][0].rgb_at(160, 120).unwrap()));
}

#[test]
fn bad_render_requests_are_errors() {
    let model = load(&render_scene(0.05));
    let mut data = MjData::new(&model);
    data.forward();
    assert_eq!(
        render_views(&mut data, &["down"], 640, 480).unwrap_err(),
        RenderError::TooLarge {
            width: 640,
            height: 480,
            offwidth: 320,
            offheight: 240
        }
    );
    assert_eq!(
        render_views(&mut data, &["nowhere"], 320, 240).unwrap_err(),
        RenderError::UnknownCamera("nowhere".into())
    );
    let mut r = must(ViewRenderer::new(32, 24));
    assert_eq!(
        r.render(&mut data, &[7]).unwrap_err(),
        RenderError::CameraOutOfRange { id: 7, ncam: 2 }
    );
    assert!(render_views(&mut data, &["down"], 0, 240).is_err());
}
