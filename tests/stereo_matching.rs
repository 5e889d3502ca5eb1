//! End-to-end dense stereo on synthetic pairs: analytic scenes are ray-cast here (no MuJoCo) into
//! the two verged cameras of the default rig (640x480, fovy 45°, baseline 0.12 m, toe-in ±4°),
//! then rectified, matched by SGM and triangulated, and compared with the analytic truth.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

use graspsim::math::{Iso3, Point3, Vector3};
use graspsim::sensor::stereo::{
    DisparityMap, PinholeIntrinsics, SgmSettings, StereoError, StereoPipeline, StereoRectification,
    StereoRig, Subpixel, compute_disparity, stereo_quality, triangulate,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

/// How a surface looks: grey level 0..1 as a function of the world point.
#[derive(Clone, Copy)]
enum Texture {
    /// Value noise on a 3D lattice of `cell_m` metres, grey levels `0.15..0.85`.
    Noise { cell_m: f64, seed: u64 },
    /// The same grey everywhere.
    Uniform(f64),
}

fn lattice(seed: u64, i: i64, j: i64, k: i64) -> f64 {
    // splitmix64 of the packed lattice coordinates.
    let mut z = seed
        ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (k as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

impl Texture {
    fn grey(&self, p: &Point3) -> f64 {
        match *self {
            Texture::Uniform(g) => g,
            Texture::Noise { cell_m, seed } => {
                let q = p.coords / cell_m;
                let (fi, fj, fk) = (q.x.floor(), q.y.floor(), q.z.floor());
                let (tx, ty, tz) = (q.x - fi, q.y - fj, q.z - fk);
                let (i, j, k) = (fi as i64, fj as i64, fk as i64);
                let mut v = 0.0;
                for (di, wx) in [(0, 1.0 - tx), (1, tx)] {
                    for (dj, wy) in [(0, 1.0 - ty), (1, ty)] {
                        for (dk, wz) in [(0, 1.0 - tz), (1, tz)] {
                            v += wx * wy * wz * lattice(seed, i + di, j + dj, k + dk);
                        }
                    }
                }
                0.15 + 0.7 * v
            }
        }
    }
}

#[derive(Clone, Copy)]
enum Shape {
    /// Infinite plane through `point` with normal `normal` (world).
    Plane { point: Point3, normal: Vector3 },
    /// Box with half extents `half` in the frame `pose` (box → world).
    Cuboid { pose: Iso3, half: Vector3 },
}

impl Shape {
    /// Ray parameter of the first hit in front of the origin.
    fn hit(&self, o: &Point3, dir: &Vector3) -> Option<f64> {
        match self {
            Shape::Plane { point, normal } => {
                let den = normal.dot(dir);
                if den.abs() < 1e-12 {
                    return None;
                }
                let t = normal.dot(&(point - o)) / den;
                (t > 1e-9).then_some(t)
            }
            Shape::Cuboid { pose, half } => {
                let (lo, ld) = (pose.inverse() * o, pose.rotation.inverse() * dir);
                let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
                for a in 0..3 {
                    if ld[a].abs() < 1e-15 {
                        if lo[a].abs() > half[a] {
                            return None;
                        }
                        continue;
                    }
                    let (ta, tb) = ((-half[a] - lo[a]) / ld[a], (half[a] - lo[a]) / ld[a]);
                    t0 = t0.max(ta.min(tb));
                    t1 = t1.min(ta.max(tb));
                }
                (t0 <= t1 && t0 > 1e-9).then_some(t0)
            }
        }
    }
}

struct Scene {
    surfaces: Vec<(Shape, Texture)>,
}

impl Scene {
    fn cast(&self, o: &Point3, dir: &Vector3) -> Option<(f64, Texture)> {
        self.surfaces
            .iter()
            .filter_map(|(s, t)| s.hit(o, dir).map(|d| (d, *t)))
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// Renders a grey image (2x2 supersampled, Gaussian sensor noise of `noise` grey levels)
    /// and the true depth along the optical axis (pixel centres; infinity for no hit).
    fn render(&self, pose: &Iso3, k: &PinholeIntrinsics, noise: f64, seed: u64) -> (Vec<u8>, Vec<f32>) {
        let o = pose * Point3::origin();
        let rows: Vec<(Vec<u8>, Vec<f32>)> = (0..k.height)
            .into_par_iter()
            .map(|v| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (v as u64) << 20);
                let normal = Normal::new(0.0, noise.max(1e-9)).unwrap();
                let mut grey = Vec::with_capacity(k.width);
                let mut depth = Vec::with_capacity(k.width);
                for u in 0..k.width {
                    let mut g = 0.0;
                    for (su, sv) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                        let dir = pose.rotation * k.ray(u as f64 + su, v as f64 + sv);
                        g += self
                            .cast(&o, &dir)
                            .map_or(0.0, |(t, tex)| tex.grey(&(o + dir * t)));
                    }
                    let n = if noise > 0.0 { normal.sample(&mut rng) } else { 0.0 };
                    grey.push((g / 4.0 * 255.0 + n).round().clamp(0.0, 255.0) as u8);
                    // The ray has unit z in the camera frame, so t is the depth along the axis.
                    let dir = pose.rotation * k.ray(u as f64, v as f64);
                    depth.push(self.cast(&o, &dir).map_or(f32::INFINITY, |(t, _)| t as f32));
                }
                (grey, depth)
            })
            .collect();
        let grey = rows.iter().flat_map(|r| r.0.iter().copied()).collect();
        let depth = rows.iter().flat_map(|r| r.1.iter().copied()).collect();
        (grey, depth)
    }
}

/// The default rig placed in the world like the lab's (looking down at the table).
fn rig() -> StereoRig {
    StereoRig {
        pose: Iso3::new(Vector3::new(-0.72, -0.02, 0.56), Vector3::new(-2.0, 0.3, -0.4)),
        ..Default::default()
    }
}

fn noise_texture(seed: u64) -> Texture {
    Texture::Noise { cell_m: 0.003, seed }
}

/// A plane `z_rig = z` (fronto-parallel to the rig) in world coordinates.
fn fronto_plane(rig: &StereoRig, z: f64) -> Shape {
    Shape::Plane {
        point: rig.pose * Point3::new(0.0, 0.0, z),
        normal: rig.pose.rotation * Vector3::z(),
    }
}

struct Rendered {
    left: Vec<u8>,
    right: Vec<u8>,
    left_depth: Vec<f32>,
}

fn render_pair(scene: &Scene, rig: &StereoRig, noise: f64) -> Rendered {
    let (left, left_depth) = scene.render(&rig.left_camera_pose(), &rig.intrinsics, noise, 11);
    let (right, _) = scene.render(&rig.right_camera_pose(), &rig.intrinsics, noise, 23);
    Rendered {
        left,
        right,
        left_depth,
    }
}

/// Per rectified left pixel: the true disparity and whether the right camera sees that point.
fn rectified_truth(scene: &Scene, rig: &StereoRig, rect: &StereoRectification) -> (Vec<f64>, Vec<bool>) {
    let pose = rig.pose * rect.left_rect_in_rig();
    let o = pose * Point3::origin();
    let right_centre = rig.right_camera_pose() * Point3::origin();
    let k = rect.left;
    let mut disp = vec![f64::NAN; k.pixel_count()];
    let mut visible = vec![false; k.pixel_count()];
    for v in 0..k.height {
        for u in 0..k.width {
            let dir = pose.rotation * k.ray(u as f64, v as f64);
            let Some((t, _)) = scene.cast(&o, &dir) else {
                continue;
            };
            let i = v * k.width + u;
            disp[i] = rect.disparity_from_depth(t);
            let p = o + dir * t;
            let to_p = p - right_centre;
            let dist = to_p.norm();
            visible[i] = scene
                .cast(&right_centre, &(to_p / dist))
                .is_some_and(|(tr, _)| tr > dist - 1e-4);
        }
    }
    (disp, visible)
}

fn median(mut v: Vec<f64>) -> f64 {
    assert!(!v.is_empty());
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Keeps the pixels of `mask` whose whole `(2r+1)²` neighbourhood is in `mask`.
fn erode(mask: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            x >= r
                && y >= r
                && x + r < w
                && y + r < h
                && (y - r..=y + r).all(|yy| (x - r..=x + r).all(|xx| mask[yy * w + xx]))
        })
        .collect()
}

/// The source pixels at least 24 pixels from the image border (where objects are; the border
/// has no census codes or no match in the other image).
fn inner_mask(rig: &StereoRig) -> Vec<bool> {
    let (w, h) = (rig.intrinsics.width, rig.intrinsics.height);
    (0..w * h)
        .map(|i| (24..w - 24).contains(&(i % w)) && (24..h - 24).contains(&(i / w)))
        .collect()
}

#[test]
fn textured_plane_at_one_metre_is_within_two_millimetres() {
    let rig = rig();
    let scene = Scene {
        surfaces: vec![(fronto_plane(&rig, 1.0), noise_texture(1))],
    };
    let img = render_pair(&scene, &rig, 1.0);
    let mut pipe = StereoPipeline::new(rig.clone(), SgmSettings::default()).unwrap();
    let disparity = pipe.match_gray(&img.left, &img.right).unwrap();
    let q = stereo_quality(
        &disparity,
        pipe.rectification(),
        &img.left_depth,
        &inner_mask(&rig),
    )
    .unwrap();
    assert!(q.valid_fraction > 0.9, "{q:?}");
    assert!(q.depth_error_mm_median < 2.0, "{q:?}");
    assert!(q.depth_error_mm_p95 < 8.0, "{q:?}");

    // The world points lie on the plane when triangulated through the true pose ...
    let cloud = triangulate(&disparity, None, &rig, &rig.pose, 3.0).unwrap();
    assert_eq!(cloud.len(), disparity.valid_count());
    let to_rig = rig.pose.inverse();
    let z_err = median(
        cloud
            .points
            .iter()
            .map(|p| ((to_rig * p).z - 1.0).abs())
            .collect(),
    );
    assert!(z_err < 0.002, "median |z - 1| = {z_err}");
    // ... and move with the calibration error when triangulated through a calibrated pose.
    let calibrated = rig.pose
        * Iso3::new(
            Vector3::new(0.004, -0.003, 0.0025),
            Vector3::new(0.007, -0.005, 0.004),
        );
    let shifted = triangulate(&disparity, None, &rig, &calibrated, 3.0).unwrap();
    let err = calibrated * rig.pose.inverse();
    for (a, b) in cloud.points.iter().zip(&shifted.points).step_by(501) {
        assert!((err * a - b).norm() < 1e-9);
    }
    let vp = shifted.viewpoint.unwrap();
    assert!((vp - calibrated * Point3::new(-0.06, 0.0, 0.0)).norm() < 1e-12);
}

#[test]
fn untextured_plane_leaves_mostly_holes() {
    let rig = rig();
    let mut pipe = StereoPipeline::new(rig.clone(), SgmSettings::default()).unwrap();
    let mask = inner_mask(&rig);
    let mut fractions = Vec::new();
    for tex in [noise_texture(2), Texture::Uniform(0.5)] {
        let scene = Scene {
            surfaces: vec![(fronto_plane(&rig, 1.0), tex)],
        };
        let img = render_pair(&scene, &rig, 1.0);
        let d = pipe.match_gray(&img.left, &img.right).unwrap();
        fractions.push(
            stereo_quality(&d, pipe.rectification(), &img.left_depth, &mask)
                .unwrap()
                .valid_fraction,
        );
    }
    assert!(fractions[0] > 0.9, "textured {fractions:?}");
    assert!(fractions[1] < 0.2, "untextured {fractions:?}");
}

#[test]
fn step_gives_both_depths_and_lr_check_removes_the_occluded_strip() {
    let rig = rig();
    // Background at 1.0 m, a box whose front face is at 0.85 m in front of it.
    let box_pose = rig.pose * Iso3::translation(0.02, 0.0, 0.9);
    let scene = Scene {
        surfaces: vec![
            (fronto_plane(&rig, 1.0), noise_texture(3)),
            (
                Shape::Cuboid {
                    pose: box_pose,
                    half: Vector3::new(0.08, 0.07, 0.05),
                },
                noise_texture(4),
            ),
        ],
    };
    let img = render_pair(&scene, &rig, 1.0);
    let rect = StereoRectification::from_rig(&rig).unwrap();
    let (truth, visible) = rectified_truth(&scene, &rig, &rect);
    let (w, h) = (rect.left.width, rect.left.height);
    let (d_box, d_bg) = (rect.disparity_from_depth(0.85), rect.disparity_from_depth(1.0));
    let on = |target: f64| -> Vec<bool> {
        truth
            .iter()
            .zip(&visible)
            .map(|(d, &v)| v && (d - target).abs() < 0.05)
            .collect()
    };
    let box_px = erode(&on(d_box), w, h, 4);
    let bg_px = erode(&on(d_bg), w, h, 4);
    let occluded: Vec<bool> = truth
        .iter()
        .zip(&visible)
        .map(|(d, &v)| !v && (d - d_bg).abs() < 0.05)
        .collect();
    let n_occ = occluded.iter().filter(|&&o| o).count();
    // The strip left of the box is about as wide as the disparity step (12 px) times the box's
    // height in the image (about 95 px).
    assert!(n_occ > 10 * 85 && n_occ < 14 * 105, "occluded pixels {n_occ}");

    let region_stats = |map: &DisparityMap, region: &[bool], z: f64| -> (f64, f64) {
        let mut errs = Vec::new();
        let mut total = 0;
        for (i, _) in region.iter().enumerate().filter(|(_, r)| **r) {
            total += 1;
            if let Some(d) = map.get(i % w, i / w) {
                errs.push((rect.depth_from_disparity(d as f64) - z).abs() * 1000.0);
            }
        }
        (
            errs.len() as f64 / total as f64,
            if errs.is_empty() { f64::NAN } else { median(errs) },
        )
    };
    let mut pipe = StereoPipeline::new(rig.clone(), SgmSettings::default()).unwrap();
    let map = pipe.match_gray(&img.left, &img.right).unwrap();
    let (box_valid, box_err) = region_stats(&map, &box_px, 0.85);
    let (bg_valid, bg_err) = region_stats(&map, &bg_px, 1.0);
    assert!(
        box_valid > 0.9 && box_err < 2.0,
        "box: valid {box_valid}, median error {box_err} mm"
    );
    assert!(
        bg_valid > 0.85 && bg_err < 2.0,
        "background: valid {bg_valid}, median error {bg_err} mm"
    );
    let (occ_valid, _) = region_stats(&map, &occluded, 1.0);
    assert!(occ_valid < 0.25, "occluded strip still {occ_valid} valid");

    // Without the left-right check most of the strip gets (wrong) disparities.
    let no_lr = SgmSettings {
        lr_check: false,
        ..Default::default()
    };
    let mut pipe = StereoPipeline::new(rig.clone(), no_lr).unwrap();
    let map = pipe.match_gray(&img.left, &img.right).unwrap();
    let (occ_valid_no_lr, _) = region_stats(&map, &occluded, 1.0);
    assert!(
        occ_valid_no_lr > 0.45 && occ_valid_no_lr > 3.0 * occ_valid,
        "without LR check {occ_valid_no_lr}, with {occ_valid}"
    );
}

#[test]
fn subpixel_refinement_beats_integer_disparities_on_a_slanted_plane() {
    let rig = rig();
    // A plane through z_rig = 1 turned 50° about the vertical: disparity changes along rows.
    let n_rig = Vector3::new(50f64.to_radians().sin(), 0.0, -50f64.to_radians().cos());
    let plane = Shape::Plane {
        point: rig.pose * Point3::new(0.0, 0.0, 1.0),
        normal: rig.pose.rotation * n_rig,
    };
    let scene = Scene {
        surfaces: vec![(plane, noise_texture(5))],
    };
    let img = render_pair(&scene, &rig, 1.0);
    let rect = StereoRectification::from_rig(&rig).unwrap();
    let (truth, _) = rectified_truth(&scene, &rig, &rect);
    let mut maps = Vec::new();
    for subpixel in [Subpixel::None, Subpixel::Parabola, Subpixel::Equiangular] {
        let settings = SgmSettings {
            subpixel,
            min_disparity: -56,
            num_disparities: 96,
            ..Default::default()
        };
        let mut pipe = StereoPipeline::new(rig.clone(), settings).unwrap();
        maps.push(pipe.match_gray(&img.left, &img.right).unwrap());
    }
    // Mean absolute disparity error over the pixels valid in all three maps.
    let mut errs = [0.0f64; 3];
    let mut n = 0;
    for (i, t) in truth.iter().enumerate() {
        let d: Vec<f32> = maps.iter().map(|m| m.data[i]).collect();
        if t.is_finite() && d.iter().all(|v| v.is_finite()) {
            n += 1;
            for (e, v) in errs.iter_mut().zip(&d) {
                *e += (*v as f64 - t).abs();
            }
        }
    }
    assert!(n > truth.len() / 2, "{n} pixels valid in all maps");
    let [int, parabola, equiangular] = errs.map(|e| e / n as f64);
    assert!(
        int > 0.2,
        "integer disparities are off by 0.25 px on average, found {int}"
    );
    assert!(parabola < 0.7 * int, "parabola {parabola} px vs integer {int} px");
    assert!(
        equiangular < 0.7 * int,
        "equiangular {equiangular} px vs integer {int} px"
    );
}

#[test]
fn bad_dimensions_and_buffers_are_errors_not_panics() {
    let rig = rig();
    let n = rig.intrinsics.pixel_count();
    let mut pipe = StereoPipeline::new(rig.clone(), SgmSettings::default()).unwrap();
    assert!(matches!(
        pipe.match_gray(&vec![0; n - 1], &vec![0; n]),
        Err(StereoError::BufferSize { .. })
    ));
    assert!(pipe.match_rgb(&vec![0; n], &vec![0; n]).is_err());
    assert!(
        pipe.process(&vec![0; 3 * n], &vec![0; 3 * n], &rig.pose, -1.0)
            .is_err()
    );
    let frame = pipe
        .process(&vec![90; 3 * n], &vec![90; 3 * n], &rig.pose, 3.0)
        .unwrap();
    assert_eq!(frame.cloud.len(), frame.disparity.valid_count());
    assert!(compute_disparity(&[0; 12], &[0; 12], 4, 4, &SgmSettings::default()).is_err());
    assert!(
        compute_disparity(
            &[0; 16],
            &[0; 16],
            4,
            4,
            &SgmSettings {
                p1: 9,
                p2: 3,
                ..Default::default()
            }
        )
        .is_err()
    );
    let wrong = DisparityMap::invalid(320, 240);
    assert!(triangulate(&wrong, None, &rig, &rig.pose, 3.0).is_err());
    assert!(
        StereoPipeline::new(
            StereoRig {
                baseline_m: -0.1,
                ..rig.clone()
            },
            SgmSettings::default()
        )
        .is_err()
    );
    assert!(PinholeIntrinsics::from_fovy(640, 0, 45.0).is_err());
}
