//! Touching objects split where the surface folds (issue 25 item 3, `segment::crease`), on
//! ray-cast synthetic scans with analytic answers: two boxes touching side by side and a box
//! stacked on a box are two objects each, at a laser's depth noise (1 mm) and a Kinect's at 1 m
//! (1.5 mm); a box alone and a cylinder alone stay one object at those noises, from two
//! viewpoints (at 3 mm, twice the noise `crease_depth_m` is made for, a box seen from the side
//! comes apart at a convex edge: the rule's limit, docs/segmentation.md). Each pair test also checks that the rule is what splits it (off,
//! `crease_angle_rad = π`, the pair is one object).

use graspsim::cloud::PointCloud;
use graspsim::cloud::filter::FilterSettings;
use graspsim::cloud::preprocess::preprocess_full;
use graspsim::cloud::smooth::SmoothSettings;
use graspsim::cloud::synthetic::{SyntheticObject, SyntheticSettings, SyntheticShape, synthetic_scene};
use graspsim::math::{Iso3, Point3, Vector3};
use graspsim::segment::{SegmentSettings, segment};

fn cuboid(name: &str, half: [f64; 3], centre: [f64; 3]) -> SyntheticObject {
    SyntheticObject {
        name: name.to_string(),
        shape: SyntheticShape::Box {
            half_extents: Vector3::from(half),
        },
        pose: Iso3::translation(centre[0], centre[1], centre[2]),
    }
}

fn scan(objects: &[SyntheticObject], viewpoint: Point3, noise_m: f64, seed: u64) -> PointCloud {
    let settings = SyntheticSettings {
        viewpoint,
        table_half_extents: [0.2, 0.15],
        range_noise_m: noise_m,
        outlier_fraction: 0.0,
        ..SyntheticSettings::default()
    };
    synthetic_scene(80_000, objects, &settings, seed)
}

/// The planner's pre-processing (4 mm voxels, MLS smoothing with its normals) and segmentation;
/// for each segmented object, how many of its points lie on each true object (nearest surface
/// within 5 mm; others are not counted).
fn segment_and_count(
    cloud: &PointCloud,
    objects: &[SyntheticObject],
    settings: &SegmentSettings,
) -> Vec<Vec<usize>> {
    let pre = preprocess_full(cloud, &FilterSettings::default(), &SmoothSettings::default());
    assert!(pre.cloud.normals.is_some(), "the smoothing sets the normals");
    let seg = segment(&pre.cloud, settings).expect("segmentation runs");
    seg.objects
        .iter()
        .map(|o| {
            let mut counts = vec![0; objects.len()];
            for &i in o {
                let p = pre.cloud.points[i];
                let (k, d) = objects
                    .iter()
                    .map(|g| g.surface_distance(&p).abs())
                    .enumerate()
                    .fold((0, f64::INFINITY), |b, (k, d)| if d < b.1 { (k, d) } else { b });
                if d < 0.005 {
                    counts[k] += 1;
                }
            }
            counts
        })
        .collect()
}

/// Each segment is one true object's (at least 95 % of its points on it), and the segments are
/// of different objects, one per true object.
fn assert_one_segment_per_object(counts: &[Vec<usize>], what: &str) {
    assert_eq!(counts.len(), counts[0].len(), "{what}: segments {counts:?}");
    let mut owners: Vec<usize> = counts
        .iter()
        .map(|c| {
            let total: usize = c.iter().sum();
            let (k, &best) = c.iter().enumerate().max_by_key(|(_, n)| **n).unwrap();
            assert!(
                best * 100 >= total * 95,
                "{what}: a segment of mixed objects {c:?}"
            );
            k
        })
        .collect();
    owners.sort_unstable();
    owners.dedup();
    assert_eq!(
        owners.len(),
        counts.len(),
        "{what}: two segments of one object {counts:?}"
    );
}

fn crease_off() -> SegmentSettings {
    SegmentSettings {
        crease_angle_rad: std::f64::consts::PI,
        ..SegmentSettings::default()
    }
}

#[test]
fn two_boxes_touching_side_by_side_are_two_objects() {
    // A tall box (x in [-0.08, 0], front at y = -0.03, 12 cm high) and a lower one against its
    // side (x in [0, 0.07], front 2 cm further back, 7 cm high), seen from the right: the lower
    // box's front and top meet the tall box's side in concave folds, with no depth jump.
    let objects = [
        cuboid("tall", [0.04, 0.03, 0.06], [-0.04, 0.0, 0.06]),
        cuboid("low", [0.035, 0.04, 0.035], [0.035, 0.03, 0.035]),
    ];
    for (noise, seed) in [(0.001, 1), (0.0015, 2)] {
        let cloud = scan(&objects, Point3::new(0.35, -0.5, 0.6), noise, seed);
        let counts = segment_and_count(&cloud, &objects, &SegmentSettings::default());
        assert_one_segment_per_object(&counts, &format!("side by side, noise {noise}"));
    }
    let cloud = scan(&objects, Point3::new(0.35, -0.5, 0.6), 0.001, 1);
    let off = segment_and_count(&cloud, &objects, &crease_off());
    assert_eq!(off.len(), 1, "without the rule the two touch: {off:?}");
}

#[test]
fn a_box_stacked_on_a_box_is_two_objects() {
    // A lower box (12 x 10 x 6 cm) and a smaller one standing on it, set back so that the
    // lower box's top is seen in front of it: the upper box's front rises from that top.
    let objects = [
        cuboid("lower", [0.06, 0.05, 0.03], [0.0, 0.0, 0.03]),
        cuboid("upper", [0.04, 0.03, 0.04], [0.0, 0.015, 0.10]),
    ];
    for (noise, seed) in [(0.001, 3), (0.0015, 4)] {
        let cloud = scan(&objects, Point3::new(0.0, -0.6, 0.7), noise, seed);
        let counts = segment_and_count(&cloud, &objects, &SegmentSettings::default());
        assert_one_segment_per_object(&counts, &format!("stacked, noise {noise}"));
    }
    let cloud = scan(&objects, Point3::new(0.0, -0.6, 0.7), 0.001, 3);
    let off = segment_and_count(&cloud, &objects, &crease_off());
    assert_eq!(off.len(), 1, "without the rule the two touch: {off:?}");
}

#[test]
fn a_box_alone_and_a_cylinder_alone_stay_one_object() {
    let cylinder = SyntheticObject::standing(
        "can",
        SyntheticShape::Cylinder {
            radius: 0.035,
            half_height: 0.06,
        },
        0.0,
        0.0,
        0.0,
    );
    let cases = [
        (cuboid("box", [0.05, 0.035, 0.08], [0.0, 0.0, 0.08]), "box"),
        (cylinder, "cylinder"),
    ];
    for (object, what) in cases {
        for (k, viewpoint) in [Point3::new(0.0, -0.6, 0.7), Point3::new(0.35, -0.5, 0.6)]
            .into_iter()
            .enumerate()
        {
            for (noise, seed) in [(0.001, 5), (0.0015, 6)] {
                let objects = [object.clone()];
                let cloud = scan(&objects, viewpoint, noise, seed + k as u64);
                let counts = segment_and_count(&cloud, &objects, &SegmentSettings::default());
                assert_eq!(
                    counts.len(),
                    1,
                    "{what} from {viewpoint:?}, noise {noise}: {counts:?}"
                );
            }
        }
    }
}

#[test]
fn a_nan_crease_angle_is_an_error_naming_the_field() {
    let cloud = PointCloud::from_points(vec![Point3::new(0.0, 0.0, 0.0); 3]);
    let s = SegmentSettings {
        crease_angle_rad: f64::NAN,
        ..SegmentSettings::default()
    };
    let e = segment(&cloud, &s).unwrap_err().to_string();
    assert!(e.contains("crease_angle_rad"), "{e}");
}
