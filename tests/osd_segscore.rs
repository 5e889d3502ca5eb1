//! The segmentation score on the eight labelled OSD scenes of tests/data/real/osd (Object
//! Segmentation Database, TU Wien ACIN; Richtsfeld et al., IROS 2012): for the paper planner's
//! segmentation and the classic baseline, the labels are one per point of the file, survive a
//! write/read round trip, and score within range. docs/segmentation.md's table comes from
//! `graspsim segscore` on the same files (docs/segmentation.md).

use graspsim::cloud::PointCloud;
use graspsim::grasp::GripperSpec;
use graspsim::grasp::planner::{GraspPlanner, PaperPlanner};
use graspsim::math::Point3;
use graspsim::report::segscore::{ScoreSettings, ScoreSummary, osd_truth, score_labels};
use graspsim::segment::baseline::{BaselineSettings, baseline_segment};
use graspsim::segment::labels::expand_to_stored;
use std::path::PathBuf;

const SCENES: [&str; 8] = [
    "learn0", "learn8", "learn17", "learn20", "learn25", "learn29", "learn33", "learn40",
];

/// The eight labelled scenes shipped in tests/data/real/osd (missing data fails the test).
fn osd_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/real/osd");
    assert!(
        dir.join("learn0.pcd").exists(),
        "{} is missing: the repository ships its test data",
        dir.display()
    );
    dir
}

fn finite(stored: &PointCloud) -> PointCloud {
    let mut c = stored.clone();
    c.drop_non_finite();
    c
}

#[test]
fn osd_scenes_score_for_both_segmenters_and_labels_round_trip() {
    let dir = osd_dir();
    let gripper = GripperSpec::default_hand();
    let settings = ScoreSettings::default();
    let (mut paper, mut baseline) = (Vec::new(), Vec::new());
    for name in SCENES {
        let path = dir.join(format!("{name}.pcd"));
        let (stored, raw) = graspsim::io::read_labelled_cloud(&path).unwrap();
        assert_eq!(
            (stored.width, stored.height, raw.len()),
            (640, 480, 307_200),
            "{name}"
        );
        let truth = osd_truth(&raw).unwrap();
        assert!(truth.iter().any(|&t| t >= 2), "{name} has labelled objects");
        // Organised, in the camera's optical frame, with PCL's default VIEWPOINT: read with the
        // sensor at the frame's origin (PointCloud::sensor_origin).
        assert_eq!(stored.viewpoint, Some(Point3::origin()), "{name}");
        let cloud = finite(&stored);
        let (plan, segments) = PaperPlanner::default()
            .plan_with_segments(&cloud, &gripper)
            .unwrap();
        let p = expand_to_stored(&stored.points, &segments.unwrap().labels(&cloud));
        let b = expand_to_stored(
            &stored.points,
            &baseline_segment(&cloud, &BaselineSettings::default()).labels,
        );
        for (labels, max) in [(&p, 1 + plan.objects.len() as u32), (&b, u32::MAX)] {
            assert_eq!(labels.len(), stored.len(), "{name}: one label per point");
            assert!(labels.iter().all(|&l| l <= max), "{name}");
            assert!(
                stored
                    .points
                    .iter()
                    .zip(labels.iter())
                    .all(|(q, &l)| q.x.is_finite() || l == 0),
                "{name}: invalid points are 0"
            );
        }
        // Written and read back unchanged.
        let file = tempfile::NamedTempFile::with_suffix(".pcd").unwrap();
        graspsim::io::write_labelled_cloud(file.path(), &stored, &p).unwrap();
        let (back, read) = graspsim::io::read_labelled_cloud(file.path()).unwrap();
        assert_eq!(read, p, "{name}");
        assert_eq!((back.width, back.height), (640, 480));
        for (labels, out) in [(&p, &mut paper), (&b, &mut baseline)] {
            let s = score_labels(labels, &truth, &settings).unwrap();
            for o in &s.objects {
                for v in [o.precision, o.recall, o.f1, o.iou] {
                    assert!((0.0..=1.0).contains(&v), "{name}: {o:?}");
                }
                assert!(o.iou <= o.f1 + 1e-12, "{name}: IoU never exceeds F1");
            }
            assert!((0.0..=1.0).contains(&s.weighted_overlap));
            out.push(s);
        }
    }
    // Every object of every scene is found by both (F1 > 0), and on the plain box scenes
    // (learn0, learn8) each object is its own segment.
    for scores in [&paper, &baseline] {
        assert!(scores.iter().flat_map(|s| &s.objects).all(|o| o.f1 > 0.0));
        for s in &scores[..2] {
            assert_eq!((s.over_segmented, s.under_segmented), (0, 0), "{s:?}");
        }
    }
    let (sp, sb) = (ScoreSummary::of(&paper), ScoreSummary::of(&baseline));
    assert_eq!((sp.objects, sb.objects), (20, 20));
    // Issue 16's bar, per category (two scenes each, in SCENES order): the paper's segmentation
    // at least the baseline's mean per-object F1 everywhere, and at least 0.9 on the boxes and
    // the cylinders (stacked and occluded scenes merge touching objects in both; docs/segmentation.md).
    for (k, category) in ["boxes", "stacked", "occluded", "cylinders"].iter().enumerate() {
        let (p, b) = (
            ScoreSummary::of(&paper[2 * k..2 * k + 2]),
            ScoreSummary::of(&baseline[2 * k..2 * k + 2]),
        );
        assert!(
            p.mean_f1 >= b.mean_f1,
            "{category}: paper {} < baseline {}",
            p.mean_f1,
            b.mean_f1
        );
        if matches!(*category, "boxes" | "cylinders") {
            assert!(p.mean_f1 >= 0.9, "{category}: paper F1 {}", p.mean_f1);
        }
    }
    eprintln!("paper {sp:?}\nbaseline {sb:?}");
}
