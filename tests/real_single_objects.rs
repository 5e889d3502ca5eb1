//! The HAF single-object clouds (tests/data/real/haf_grasping; TU Wien, BSD): objects cut out of
//! table scans with their table removed but for a fringe, no viewpoint. The plan says what it
//! assumed (`segment::no_table`), and its grasp points lie on the cloud. pcd1, pcd2 and
//! plastic_mug2 are one object each: rule a (without a table or a viewpoint, parts within the
//! mesh's edge in 3D are one object) joins the mug's fringe to it; rule c (the cloud's lowest point
//! as the removed table's level) drops the fringe patches of pcd2 that stand alone (the support
//! rule) and joins the parts of pcd1 that a band of missing returns, wider than the edge, leaves
//! one above the other (the stacked merge). pcd3 holds, besides its box, a surface 7 cm away that
//! rises 6 cm from the fringe in the corner where the cloud was cut out: a second thing, which no
//! rule that holds for every cloud takes for part of the box, so it plans two objects; the box
//! is the larger, with its grasp points on the cloud.

mod common;

use graspsim::cloud::PointCloud;
use graspsim::grasp::GripperSpec;
use graspsim::grasp::plan::{GraspPlan, ObjectPlan};
use graspsim::grasp::planner::{GraspPlanner, PaperPlanner, PlanSegments};
use graspsim::io::{ReadOptions, read_cloud_with};
use graspsim::math::Point3;

/// The distance from `p` to the nearest point of `points`, metres.
fn distance_to(points: &[Point3], p: &Point3) -> f64 {
    points
        .iter()
        .map(|q| (q - p).norm())
        .fold(f64::INFINITY, f64::min)
}

/// The HAF cloud `name`, read as `graspsim plan` reads it (non-finite points dropped).
fn haf_cloud(name: &str) -> PointCloud {
    let path = common::real_data(&format!("haf_grasping/{name}.pcd"));
    read_cloud_with(
        &path,
        &ReadOptions {
            drop_non_finite: true,
        },
    )
    .unwrap()
}

/// The plan of `cloud` and what it segmented. With the edge rule before issue 23 (supported
/// edges, inner first, distance to the segment): its contact lies on a seen face. The paper's
/// rule, the default, may take the chord across the unseen back, whose foot lies off the cloud
/// (docs/fidelity.md).
fn plan_of(cloud: &PointCloud) -> (GraspPlan, PlanSegments) {
    let mut settings = graspsim::grasp::planner::PlannerSettings::default();
    settings.points.require_supported_edges = true;
    settings.points.prefer_inner_edges = true;
    settings.points.edge_distance_to_segment = true;
    let (plan, segments) = PaperPlanner::new(settings)
        .plan_with_segments(cloud, &GripperSpec::default_hand())
        .unwrap();
    (
        plan,
        segments.expect("the paper planner reports its segmentation"),
    )
}

/// The plan says it assumed a cloud without its table and took the lowest point for its level.
fn assert_says_what_it_assumed(name: &str, plan: &GraspPlan) {
    assert!(
        plan.front_end
            .warnings
            .iter()
            .any(|w| w.starts_with("no_support_plane:")
                && w.contains("table removed")
                && w.contains("lowest point along up")),
        "{name}: says what it assumed: {:?}",
        plan.front_end.warnings
    );
}

/// Object `o` of `plan` has a feasible grasp whose first contact is on a seen face of `cloud`:
/// within a voxel diagonal and the smoothing's displacement (1 cm) of a point of the cloud; both
/// contacts inside the cloud's box (within 1 cm).
fn assert_grasp_on_cloud(name: &str, cloud: &PointCloud, o: &ObjectPlan) {
    let g = &o.grasp;
    assert!(g.feasible, "{name}: {:?}", g.reason);
    let d1 = distance_to(&cloud.points, &g.p1);
    assert!(d1 <= 0.01, "{name}: p1 {d1} m off the cloud");
    let (lo, hi) = cloud.points.iter().fold(
        (
            Point3::from([f64::INFINITY; 3]),
            Point3::from([f64::NEG_INFINITY; 3]),
        ),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    );
    for p in [g.p1, g.p2] {
        for k in 0..3 {
            assert!(
                p[k] >= lo[k] - 0.01 && p[k] <= hi[k] + 0.01,
                "{name}: {p:?} outside the cloud's box {lo:?}..{hi:?}"
            );
        }
    }
}

#[test]
fn each_single_object_without_its_table_is_one_object_with_grasp_points_on_it() {
    for name in ["pcd1", "pcd2", "plastic_mug2"] {
        let cloud = haf_cloud(name);
        let (plan, _) = plan_of(&cloud);
        assert_eq!(plan.objects.len(), 1, "{name}: {:?}", plan.front_end.warnings);
        assert_says_what_it_assumed(name, &plan);
        let o = &plan.objects[0];
        // Most of the object's points after the filter are in it (the fringe that touches it
        // joins it; the fringe patches that stand alone are the rest).
        assert!(
            o.n_points * 10 >= plan.front_end.points_filtered * 8,
            "{name}: {} of {} points",
            o.n_points,
            plan.front_end.points_filtered
        );
        assert_grasp_on_cloud(name, &cloud, o);
    }
}

#[test]
fn pcd3_is_its_box_and_a_second_surface_in_the_corner_where_it_was_cut_out() {
    let name = "pcd3";
    let cloud = haf_cloud(name);
    let (plan, segments) = plan_of(&cloud);
    assert_says_what_it_assumed(name, &plan);
    assert_eq!(plan.objects.len(), 2, "{name}: {:?}", plan.front_end.warnings);
    let sizes: Vec<usize> = segments.objects.iter().map(Vec::len).collect();
    let (big, small) = if sizes[0] >= sizes[1] { (0, 1) } else { (1, 0) };
    // The two lie far apart: more than five times the mesh's edge (1 cm) at their closest.
    let pts = &segments.processed.points;
    let gap = segments.objects[small]
        .iter()
        .map(|&i| {
            segments.objects[big]
                .iter()
                .map(|&j| (pts[i] - pts[j]).norm())
                .fold(f64::INFINITY, f64::min)
        })
        .fold(f64::INFINITY, f64::min);
    assert!(gap > 0.05, "{name}: the parts {gap} m apart");
    assert_grasp_on_cloud(name, &cloud, &plan.objects[big]);
}
