//! The HAF single-object clouds (tests/data/real/haf_grasping; TU Wien, BSD): objects cut out of
//! table scans with their table removed but for a fringe, no viewpoint. The plan says what it
//! assumed (issue 25 rule a, `segment::no_table`), the mug is one object, and its grasp points lie
//! on the cloud. pcd1, pcd2 and pcd3 are not yet in the list: after the voxel filter their
//! objects have gaps wider than the mesh's edge (missing returns), and they come out as 2, 2 and
//! 4 parts; joining parts one above the other without a table is issue 25's open part.

mod common;

use graspsim::grasp::GripperSpec;
use graspsim::grasp::planner::{GraspPlanner, PaperPlanner};
use graspsim::io::{ReadOptions, read_cloud_with};
use graspsim::math::Point3;

/// The distance from `p` to the nearest point of `points`, metres.
fn distance_to(points: &[Point3], p: &Point3) -> f64 {
    points
        .iter()
        .map(|q| (q - p).norm())
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn the_mug_without_its_table_is_one_object_with_grasp_points_on_it() {
    for name in ["plastic_mug2"] {
        let path = common::real_data(&format!("haf_grasping/{name}.pcd"));
        let cloud = read_cloud_with(
            &path,
            &ReadOptions {
                drop_non_finite: true,
            },
        )
        .unwrap();
        // With the edge rule before issue 23 (supported edges, inner first, distance to the
        // segment): its contact lies on a seen face. The paper's rule, the default, may take the
        // chord across the unseen back, whose foot lies off the cloud (docs/fidelity.md).
        let mut settings = graspsim::grasp::planner::PlannerSettings::default();
        settings.points.require_supported_edges = true;
        settings.points.prefer_inner_edges = true;
        settings.points.edge_distance_to_segment = true;
        let plan = PaperPlanner::new(settings)
            .plan(&cloud, &GripperSpec::default_hand())
            .unwrap();
        assert_eq!(plan.objects.len(), 1, "{name}: {:?}", plan.front_end.warnings);
        assert!(
            plan.front_end
                .warnings
                .iter()
                .any(|w| w.starts_with("no_support_plane:") && w.contains("table removed")),
            "{name}: says what it assumed: {:?}",
            plan.front_end.warnings
        );
        let o = &plan.objects[0];
        // Most of the object's points after the filter are in it (the fringe joins it).
        assert!(
            o.n_points * 10 >= plan.front_end.points_filtered * 8,
            "{name}: {} of {} points",
            o.n_points,
            plan.front_end.points_filtered
        );
        let g = &o.grasp;
        assert!(g.feasible, "{name}: {:?}", g.reason);
        // The first contact is on a seen face: within a voxel diagonal and the smoothing's
        // displacement (1 cm) of a point of the cloud; its mirror inside the cloud's box.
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
}
