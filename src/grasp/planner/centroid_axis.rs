//! The baseline planner ([`CentroidAxisPlanner`]): the front end, then for every object a grasp
//! through the centroid of its points across the narrow way of its top view
//! ([`centroid_axis_contacts`]), checked for collisions at that one pose.

use crate::cloud::PointCloud;
use crate::grasp::collision::{HandModel, ObstacleSet, approach_openings, hand_collides};
use crate::grasp::gripper::GripperSpec;
use crate::grasp::plan::{Grasp, GraspPlan, InfeasibleReason, ObjectPlan};
use crate::grasp::planner::front_end::{apply_order, front_end, ms_since, object_order, record};
use crate::grasp::planner::paper::{degenerate_pose, narrowest_opening};
use crate::grasp::planner::{GraspPlanner, PlanError, PlanSegments, PlannerSettings};
use crate::grasp::points::table_aligned_bbox;
use crate::grasp::pose::AxisFrame;
use crate::math::{Point3, Vector2, Vector3, any_orthogonal};
use std::time::Instant;

/// A simple baseline on the same front end: the TCP at the centroid of the object's points, the
/// closing axis perpendicular to the principal axis of the top view (the narrow way), approach from
/// above (roll 0), the width the points' extent along the closing axis. The same too-wide rule; the
/// collision check (table, the object, the other objects) at that one pose decides feasibility.
/// Threads as for [`PaperPlanner`]: rayon's current pool, no spinning unless
/// `settings.workers.keep_awake`.
///
/// [`PaperPlanner`]: crate::grasp::planner::PaperPlanner
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CentroidAxisPlanner {
    /// All settings (stages 1-2 as for the paper's planner; `points` gives the bounding box options,
    /// `pose.collision` the collision model).
    pub settings: PlannerSettings,
}

impl CentroidAxisPlanner {
    /// A planner with these settings.
    pub fn new(settings: PlannerSettings) -> Self {
        CentroidAxisPlanner { settings }
    }
}

/// The baseline's contacts for one object: (p1, p2) symmetric about the centroid along the top
/// view's minor principal direction, `None` for no points. Cloud frame, metres.
pub(crate) fn centroid_axis_contacts(points: &[Point3], up: &Vector3) -> Option<(Point3, Point3)> {
    if points.is_empty() {
        return None;
    }
    let up = up.try_normalize(1e-12).unwrap_or_else(Vector3::z);
    let e1 = any_orthogonal(&up);
    let e2 = up.cross(&e1);
    let m = points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / points.len() as f64;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let q = p.coords - m;
        let (x, y) = (e1.dot(&q), e2.dot(&q));
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
    }
    // Major axis angle of the 2x2 covariance; the grasp runs along the minor axis.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let minor = Vector2::new(-theta.sin(), theta.cos());
    let g = e1 * minor.x + e2 * minor.y;
    let (lo, hi) = points
        .iter()
        .map(|p| g.dot(&(p.coords - m)))
        .fold((f64::MAX, f64::MIN), |(a, b), t| (a.min(t), b.max(t)));
    let half = (hi - lo) / 2.0;
    Some((Point3::from(m - g * half), Point3::from(m + g * half)))
}

impl GraspPlanner for CentroidAxisPlanner {
    fn name(&self) -> &str {
        "centroid_axis"
    }

    fn plan(&self, cloud: &PointCloud, gripper: &GripperSpec) -> Result<GraspPlan, PlanError> {
        self.plan_with_segments(cloud, gripper).map(|(plan, _)| plan)
    }

    fn plan_with_segments(
        &self,
        cloud: &PointCloud,
        gripper: &GripperSpec,
    ) -> Result<(GraspPlan, Option<PlanSegments>), PlanError> {
        let start = Instant::now();
        // In the pool, as the paper's planner.
        crate::pool::in_pool(self.settings.workers.keep(), || {
            let s = &self.settings;
            let fe = front_end(cloud, s, gripper)?;
            let mut timings = fe.timings;
            let (table, up) = fe.table_and_up();
            let collision = &s.pose.collision;

            let t3 = Instant::now();
            let obstacles = ObstacleSet::new(
                fe.objects
                    .iter()
                    .enumerate()
                    .map(|(j, p)| (j as u32, p.as_slice())),
                collision,
            );
            let contacts: Vec<Option<(Point3, Point3)>> = fe
                .objects
                .iter()
                .map(|pts| centroid_axis_contacts(pts, &up))
                .collect();
            timings.grasp_points = ms_since(t3);

            let t4 = Instant::now();
            let mut objects = Vec::with_capacity(fe.objects.len());
            // The front end's object of each planned object (objects without a box are skipped).
            let mut source = Vec::with_capacity(fe.objects.len());
            for (j, (pts, c)) in fe.objects.iter().zip(&contacts).enumerate() {
                let Some(bbox) = table_aligned_bbox(pts, &up, table.as_ref(), &s.points) else {
                    continue;
                };
                let (p1, p2) = c.unwrap_or((bbox.centre, bbox.centre));
                let width = (p2 - p1).norm();
                let frame = AxisFrame::new(&p1, &p2, &up);
                let tcp = match &frame {
                    Some(f) => f.hand_pose(0.0),
                    None => degenerate_pose(&p1, &any_orthogonal(&up), &up),
                };
                // The hand fully open, else at the narrowest approach (as the paper planner's stages).
                let fitting = approach_openings(gripper, width).into_iter().find(|&o| {
                    let hand = HandModel::for_checks(gripper, o, collision);
                    !hand_collides(&hand, &tcp, &obstacles, Some(j as u32), table.as_ref(), collision)
                });
                let reason = if frame.is_none() {
                    Some(InfeasibleReason::DegenerateObject)
                } else if width > gripper.max_opening_m {
                    Some(InfeasibleReason::TooWide)
                } else {
                    fitting.is_none().then_some(InfeasibleReason::NoCollisionFreePose)
                };
                let axis = frame
                    .map(|f| f.axis)
                    .unwrap_or_else(|| tcp.rotation * Vector3::y());
                source.push(j);
                objects.push(ObjectPlan {
                    id: 0,
                    n_points: pts.len(),
                    centre: bbox.centre,
                    bbox,
                    top_plane: None,
                    hull: Vec::new(),
                    grasp: Grasp {
                        p1,
                        p2,
                        axis,
                        tcp,
                        roll_deg: 0.0,
                        width_m: width,
                        approach_opening_m: fitting.unwrap_or_else(|| narrowest_opening(gripper, width)),
                        approach: tcp.rotation * Vector3::z(),
                        free_range_deg: reason.is_none().then_some((0.0, 0.0)),
                        centre_shift_m: 0.0,
                        feasible: reason.is_none(),
                        reason,
                    },
                });
            }
            timings.grasp_angle = ms_since(t4);
            let order = object_order(&objects, fe.cloud.viewpoint);
            let objects = apply_order(objects, &order);
            timings.overall = ms_since(start);
            let plan = GraspPlan {
                objects,
                table: table.as_ref().map(record),
                timings_ms: timings,
                front_end: fe.report.clone(),
            };
            let order: Vec<usize> = order.iter().map(|&k| source[k]).collect();
            Ok((plan, Some(fe.into_segments(&order, s))))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centroid_contacts_cross_the_narrow_way() {
        let pts: Vec<Point3> = (0..50)
            .flat_map(|i| (0..10).map(move |j| Point3::new(i as f64 * 0.002, j as f64 * 0.002, 0.05)))
            .collect();
        let (p1, p2) = centroid_axis_contacts(&pts, &Vector3::z()).unwrap();
        let d = p2 - p1;
        assert!(d.x.abs() < 1e-9 && (d.norm() - 0.018).abs() < 1e-9, "{d:?}");
    }
}
