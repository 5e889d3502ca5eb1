//! Stages 1 and 2 of the planner on synthetic scans: pre-processing (filter, MLS) and
//! segmentation (table, Delaunay mesh, connected components).

mod common;

use graspsim::cloud::PointCloud;
use graspsim::cloud::filter::FilterSettings;
use graspsim::cloud::preprocess::{Preprocessed, preprocess_full};
use graspsim::cloud::smooth::SmoothSettings;
use graspsim::cloud::synthetic::{
    SyntheticObject, SyntheticSettings, SyntheticShape, five_objects, synthetic_scene, synthetic_table_scene,
};
use graspsim::math::{Iso3, Point3, Vector3};
use graspsim::segment::{Plane, SegmentSettings, Segmentation, TableModel, segment};

fn boxed(name: &str, hx: f64, hy: f64, hz: f64, x: f64, y: f64, yaw: f64) -> SyntheticObject {
    SyntheticObject::standing(
        name,
        SyntheticShape::Box {
            half_extents: Vector3::new(hx, hy, hz),
        },
        x,
        y,
        yaw,
    )
}

/// Filter + smooth with defaults, then segment with `settings`.
fn pipeline(cloud: &PointCloud, settings: &SegmentSettings) -> (Preprocessed, Segmentation) {
    let pre = preprocess_full(cloud, &FilterSettings::default(), &SmoothSettings::default());
    let seg = segment(&pre.cloud, settings).expect("segmentation runs");
    (pre, seg)
}

fn centroid(points: &[Point3], indices: &[usize]) -> Point3 {
    let sum: Vector3 = indices.iter().map(|&i| points[i].coords).sum();
    Point3::from(sum / indices.len() as f64)
}

/// Index of the ground-truth object whose surface is nearest to the segment's centroid.
fn nearest_object(objects: &[SyntheticObject], p: &Point3) -> (usize, f64) {
    objects
        .iter()
        .enumerate()
        .map(|(k, o)| (k, o.surface_distance(p)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap()
}

fn assert_partition(seg: &Segmentation, n: usize) {
    let mut seen = vec![false; n];
    for w in seg.objects.windows(2) {
        assert!(w[0][0] < w[1][0], "objects ordered by smallest index");
    }
    for o in &seg.objects {
        assert!(o.windows(2).all(|w| w[0] < w[1]));
        for &i in o {
            assert!(!seen[i], "point {i} in two objects");
            seen[i] = true;
        }
    }
}

#[test]
fn five_object_scene_gives_five_objects_matching_the_ground_truth() {
    let (cloud, objects) = synthetic_table_scene(120_000, 7);
    let (pre, seg) = pipeline(&cloud, &SegmentSettings::default());
    assert_partition(&seg, pre.cloud.len());
    let table = seg.table.expect("the visible table is detected");
    assert!(
        table.normal.z > 0.999 && table.offset.abs() < 0.002,
        "table {table:?}"
    );
    assert!((seg.up - table.normal).norm() < 1e-12);
    assert_eq!(
        seg.objects.len(),
        5,
        "sizes {:?}",
        seg.objects.iter().map(|o| o.len()).collect::<Vec<_>>()
    );
    let mut matched = [false; 5];
    for o in &seg.objects {
        let (k, _) = nearest_object(&objects, &centroid(&pre.cloud.points, o));
        assert!(!matched[k], "two segments on {}", objects[k].name);
        matched[k] = true;
        // Every point of the segment lies on that object (within noise).
        let worst = o
            .iter()
            .map(|&i| objects[k].surface_distance(&pre.cloud.points[i]).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 0.006,
            "{}: a point {worst} m off its surface",
            objects[k].name
        );
    }
    assert!(seg.mesh_ms >= 0.0 && seg.segmentation_ms >= 0.0);
}

#[test]
fn two_boxes_two_centimetres_apart_are_two_objects() {
    // Faces 2 cm apart along x, both facing the sensor.
    let objects = vec![
        boxed("left", 0.03, 0.03, 0.05, -0.05, 0.0, 0.0),
        boxed("right", 0.03, 0.03, 0.05, 0.03, 0.0, 0.0),
    ];
    let cloud = synthetic_scene(100_000, &objects, &SyntheticSettings::default(), 3);
    let (pre, seg) = pipeline(&cloud, &SegmentSettings::default());
    assert!(seg.table.is_some());
    assert_eq!(
        seg.objects.len(),
        2,
        "sizes {:?}",
        seg.objects.iter().map(|o| o.len()).collect::<Vec<_>>()
    );
    let xs: Vec<f64> = seg
        .objects
        .iter()
        .map(|o| centroid(&pre.cloud.points, o).x)
        .collect();
    assert!(
        xs.iter().any(|&x| x < -0.02) && xs.iter().any(|&x| x > 0.0),
        "centroids at x = {xs:?}"
    );
}

#[test]
fn a_hole_of_missing_data_does_not_split_a_box() {
    let b = boxed("box", 0.04, 0.04, 0.05, 0.0, 0.0, 0.0);
    let mut cloud = synthetic_scene(
        100_000,
        std::slice::from_ref(&b),
        &SyntheticSettings::default(),
        4,
    );
    // Remove a disc of 2 cm diameter from the middle of the front face (y = -0.04, facing the sensor).
    let centre = Point3::new(0.0, -0.04, 0.05);
    let before = cloud.len();
    cloud
        .points
        .retain(|p| !((p.y - centre.y).abs() < 0.004 && (p.xz() - centre.xz()).norm() < 0.01));
    cloud.width = cloud.points.len();
    assert!(
        before - cloud.len() > 40,
        "the hole removed {} points",
        before - cloud.len()
    );
    let (pre, seg) = pipeline(&cloud, &SegmentSettings::default());
    assert_eq!(
        seg.objects.len(),
        1,
        "sizes {:?}",
        seg.objects.iter().map(|o| o.len()).collect::<Vec<_>>()
    );
    // The hole is still a hole: no point of the object within it.
    let in_hole = seg.objects[0]
        .iter()
        .filter(|&&i| {
            let p = pre.cloud.points[i];
            (p.y - centre.y).abs() < 0.004 && (p.xz() - centre.xz()).norm() < 0.008
        })
        .count();
    assert_eq!(in_hole, 0);
}

#[test]
fn camera_frame_gives_the_same_segmentation() {
    let (world, _) = synthetic_table_scene(60_000, 11);
    // A camera frame: z forward along the view, y down, the table tilted in it; world -> camera.
    let vp = world.viewpoint.unwrap();
    let forward = (Point3::origin() - vp).normalize();
    let right = forward.cross(&Vector3::z()).normalize();
    let down = forward.cross(&right);
    let rot = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_rows(&[
        right.transpose(),
        down.transpose(),
        forward.transpose(),
    ]));
    let cam_from_world = Iso3::from_parts(nalgebra::Translation3::from(-(rot * vp.coords)), rot.into());
    let mut camera = world.clone();
    camera.transform(&cam_from_world);
    assert!(
        camera.viewpoint.unwrap().coords.norm() < 1e-9,
        "the sensor is the camera origin"
    );

    // Segmentation alone is frame-independent on identical points.
    let settings = SegmentSettings::default();
    let a = segment(&world, &settings).unwrap();
    let b = segment(&camera, &settings).unwrap();
    assert_eq!(a.objects.len(), 5);
    assert_eq!(a.objects.len(), b.objects.len());
    for (oa, ob) in a.objects.iter().zip(&b.objects) {
        let common = oa.iter().filter(|i| ob.binary_search(i).is_ok()).count();
        assert!(
            common as f64 >= 0.99 * oa.len().max(ob.len()) as f64,
            "{} vs {} points, {common} shared",
            oa.len(),
            ob.len()
        );
    }
    let (ta, tb) = (a.table.unwrap(), b.table.unwrap());
    assert!((cam_from_world.rotation * ta.normal - tb.normal).norm() < 1e-6);

    // The whole pipeline (voxels are frame-aligned, so the points differ slightly): the same objects.
    let (pa, sa) = pipeline(&world, &settings);
    let (pb, sb) = pipeline(&camera, &settings);
    assert_eq!(sa.objects.len(), sb.objects.len());
    let world_from_cam = cam_from_world.inverse();
    for (oa, ob) in sa.objects.iter().zip(&sb.objects) {
        let ca = centroid(&pa.cloud.points, oa);
        let cb = world_from_cam * centroid(&pb.cloud.points, ob);
        assert!((ca - cb).norm() < 0.008, "centroids {ca} vs {cb}");
        // A face cuts more voxels when it is oblique to the voxel axes.
        let ratio = oa.len() as f64 / ob.len() as f64;
        assert!((0.6..1.6).contains(&ratio), "sizes {} vs {}", oa.len(), ob.len());
    }
}

#[test]
fn outlier_filter_removes_the_planted_outliers() {
    let n = 100_000;
    let (cloud, objects) = synthetic_table_scene(n, 5);
    let n_out = (n as f64 * SyntheticSettings::default().outlier_fraction).round() as usize;
    // Outliers that happen to lie on a surface are not outliers.
    let on_surface =
        |p: &Point3| p.z.abs() < 0.004 || objects.iter().any(|o| o.surface_distance(p).abs() < 0.004);
    let planted: Vec<usize> = (n - n_out..n)
        .filter(|&i| !on_surface(&cloud.points[i]))
        .collect();
    assert!(planted.len() > n_out * 9 / 10);
    let pre = preprocess_full(&cloud, &FilterSettings::default(), &SmoothSettings::default());
    let survivors = planted
        .iter()
        .filter(|i| pre.kept.binary_search(i).is_ok())
        .count();
    assert!(
        survivors * 25 <= planted.len(),
        "{survivors} of {} planted outliers survived",
        planted.len()
    );
    // And the filter keeps the surfaces: few voxel representatives are lost to it.
    let voxels = graspsim::cloud::filter::voxel_downsample_indices(
        &cloud.points,
        FilterSettings::default().voxel_size_m,
    );
    assert!(
        pre.kept.len() as f64 > 0.97 * (voxels.len() - n_out) as f64,
        "{} of {}",
        pre.kept.len(),
        voxels.len()
    );
}

#[test]
fn smoothing_halves_the_noise_and_keeps_box_edges() {
    let b = boxed("box", 0.05, 0.05, 0.04, 0.0, 0.0, 0.3);
    let settings = SyntheticSettings {
        range_noise_m: 0.001,
        outlier_fraction: 0.0,
        ..Default::default()
    };
    let cloud = synthetic_scene(120_000, std::slice::from_ref(&b), &settings, 8);
    let filter_only = preprocess_full(
        &cloud,
        &FilterSettings::default(),
        &SmoothSettings {
            radius_m: 0.0,
            ..Default::default()
        },
    );
    let smoothed = preprocess_full(&cloud, &FilterSettings::default(), &SmoothSettings::default());
    assert_eq!(
        filter_only.kept, smoothed.kept,
        "smoothing does not change which points survive"
    );
    let rms = |pre: &Preprocessed, pick: &dyn Fn(&Point3) -> bool, dist: &dyn Fn(&Point3) -> f64| {
        let d: Vec<f64> = pre
            .cloud
            .points
            .iter()
            .filter(|p| pick(p))
            .map(|p| dist(p).powi(2))
            .collect();
        (d.iter().sum::<f64>() / d.len() as f64).sqrt()
    };
    // The table away from the box.
    let table =
        |p: &Point3| p.z.abs() < 0.006 && p.coords.xy().norm() > 0.12 && p.x.abs() < 0.35 && p.y.abs() < 0.25;
    let (before, after) = (
        rms(&filter_only, &table, &|p| p.z),
        rms(&smoothed, &table, &|p| p.z),
    );
    assert!(after < before / 2.0, "table rms {before} -> {after}");
    // The box surface, edges included: the smoothed points stay on it.
    let on_box = |p: &Point3| b.surface_distance(p).abs() < 0.006 && p.z > 0.008;
    let (before, after) = (
        rms(&filter_only, &on_box, &|p| b.surface_distance(p)),
        rms(&smoothed, &on_box, &|p| b.surface_distance(p)),
    );
    assert!(after < before / 1.5, "box rms {before} -> {after}");
    let near_top_edge = |p: &Point3| on_box(p) && p.z > 0.07;
    let worst = smoothed
        .cloud
        .points
        .iter()
        .filter(|p| near_top_edge(p))
        .map(|p| b.surface_distance(p).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 0.003,
        "a point near the top edge is {worst} m off the box"
    );
}

#[test]
fn laser_like_scan_without_table_with_known_or_detected_table() {
    // The paper's laser does not see the blue table: only the objects return points.
    let objects = five_objects(2);
    let settings = SyntheticSettings {
        table_visible: false,
        ..Default::default()
    };
    let cloud = synthetic_scene(80_000, &objects, &settings, 2);
    let known = SegmentSettings {
        table: TableModel::Known(Plane {
            normal: Vector3::z(),
            offset: 0.0,
        }),
        ..Default::default()
    };
    let (_, seg) = pipeline(&cloud, &known);
    assert_eq!(
        seg.objects.len(),
        5,
        "known table: {:?}",
        seg.objects.iter().map(|o| o.len()).collect::<Vec<_>>()
    );
    assert_eq!(seg.up, Vector3::z());
    // Detect finds no table (no plane has the other points on one side) and still five objects.
    let (pre, seg) = pipeline(&cloud, &SegmentSettings::default());
    assert!(
        seg.table.is_none(),
        "a box face was taken for the table: {:?}",
        seg.table
    );
    assert_eq!(
        seg.objects.len(),
        5,
        "detect: {:?}",
        seg.objects.iter().map(|o| o.len()).collect::<Vec<_>>()
    );
    assert!(
        seg.up
            .dot(&(cloud.viewpoint.unwrap() - centroid(&pre.cloud.points, &seg.objects[0])))
            > 0.0
    );
    // An up hint replaces the viewpoint direction.
    let hinted = SegmentSettings {
        up_hint: Some(Vector3::new(0.0, 0.0, 2.0)),
        ..Default::default()
    };
    assert_eq!(segment(&pre.cloud, &hinted).unwrap().up, Vector3::z());
}

#[test]
fn degenerate_clouds_are_fine() {
    let s = SegmentSettings::default();
    let empty = PointCloud::default();
    assert!(pipeline(&empty, &s).1.objects.is_empty());
    let one = PointCloud::from_points(vec![Point3::new(0.1, 0.2, 0.3)]);
    assert!(pipeline(&one, &s).1.objects.is_empty());
    let nan = PointCloud::from_points(vec![Point3::new(f64::NAN, 1.0, f64::INFINITY); 1000]);
    let (pre, seg) = pipeline(&nan, &s);
    assert!(pre.cloud.is_empty() && seg.objects.is_empty());
    // Only the table.
    let table_only = synthetic_scene(
        50_000,
        &[],
        &SyntheticSettings {
            outlier_fraction: 0.0,
            ..Default::default()
        },
        1,
    );
    let (_, seg) = pipeline(&table_only, &s);
    assert!(seg.table.is_some());
    assert!(
        seg.objects.is_empty(),
        "table only: {:?}",
        seg.objects.iter().map(|o| o.len()).collect::<Vec<_>>()
    );
    // NaN points mixed into a real scene change nothing.
    let (mut cloud, _) = synthetic_table_scene(40_000, 9);
    let clean = pipeline(&cloud, &s).1.objects.len();
    for i in (0..cloud.len()).step_by(97) {
        cloud.points[i] = Point3::new(f64::NAN, 0.0, 0.0);
    }
    assert_eq!(pipeline(&cloud, &s).1.objects.len(), clean);
}

#[test]
fn results_are_deterministic() {
    let (cloud, _) = synthetic_table_scene(50_000, 21);
    let (pa, a) = pipeline(&cloud, &SegmentSettings::default());
    let (pb, b) = pipeline(&cloud, &SegmentSettings::default());
    assert_eq!(pa.cloud, pb.cloud);
    assert_eq!(a.objects, b.objects);
    assert_eq!(a.table, b.table);
    assert_eq!(a.triangles, b.triangles);
}

/// Ten million points (a finely sampled table with two raised plateaus, NaNs and far outliers):
/// built directly rather than ray cast to keep the test short. The voxel filter brings it down
/// before anything else runs.
#[test]
fn ten_million_points_do_not_panic() {
    let side = 3163usize; // 3163² ≈ 10.0 M
    let spacing = 0.7 / side as f64;
    let mut points = Vec::with_capacity(side * side);
    for i in 0..side {
        for j in 0..side {
            let (x, y) = (-0.35 + i as f64 * spacing, -0.35 + j as f64 * spacing);
            let k = i * side + j;
            let z = if (x + 0.15).abs() < 0.05 && y.abs() < 0.05 {
                0.06
            } else if (x - 0.15).abs() < 0.04 && (y - 0.1).abs() < 0.04 {
                0.04
            } else {
                0.0
            } + ((k * 7919) % 1000) as f64 * 1e-6;
            points.push(match k % 100_003 {
                0 => Point3::new(f64::NAN, y, z),
                1 => Point3::new(x * 30.0, y * 30.0, 10.0),
                _ => Point3::new(x, y, z),
            });
        }
    }
    let mut cloud = PointCloud::from_points(points);
    assert!(cloud.len() >= 10_000_000);
    cloud.viewpoint = Some(Point3::new(0.0, -0.5, 0.8));
    let (pre, seg) = pipeline(&cloud, &SegmentSettings::default());
    assert!(pre.cloud.len() < 100_000, "voxels: {}", pre.cloud.len());
    assert!(seg.table.is_some());
    assert_eq!(
        seg.objects.len(),
        2,
        "plateaus: {:?}",
        seg.objects.iter().map(|o| o.len()).collect::<Vec<_>>()
    );
}

#[test]
fn grouped_triangulation_of_the_real_cloud_is_the_whole_ones() {
    use graspsim::segment::{filter_long_edges, short_triangles, triangulate, view_projection};
    let cloud = common::real_table_cloud();
    let (pre, _) = pipeline(&cloud, &SegmentSettings::default());
    // The objects above the table (near z = 0 in the robot frame), as the segmentation meshes them.
    let above: Vec<Point3> = pre.cloud.points.iter().copied().filter(|p| p.z > 0.01).collect();
    assert!(above.len() > 2000, "{} points above the table", above.len());
    let canonical = |mut tris: Vec<[usize; 3]>| {
        tris.iter_mut().for_each(|t| t.sort_unstable());
        tris.sort_unstable();
        tris
    };
    for viewpoint in [None, pre.cloud.viewpoint, Some(Point3::new(0.0, 0.0, 1.2))] {
        let projection = view_projection(&above, viewpoint, Some(Vector3::z()));
        for edge in [0.01, 0.02] {
            let whole = filter_long_edges(&above, &triangulate(&above, &projection), edge);
            assert!(!whole.is_empty());
            assert_eq!(
                canonical(short_triangles(&above, &projection, edge)),
                canonical(whole),
                "viewpoint {viewpoint:?}, edge {edge}"
            );
        }
    }
}
