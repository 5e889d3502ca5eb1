//! The paper's planner ([`PaperPlanner`]): the front end, then stage 3 (grasp points) and stage 4
//! (the rotation sweep) for every object, assembled into the plan.

use crate::cloud::PointCloud;
use crate::grasp::collision::ObstacleSet;
use crate::grasp::gripper::GripperSpec;
use crate::grasp::plan::{Grasp, GraspPlan, InfeasibleReason, ObjectPlan};
use crate::grasp::planner::front_end::{apply_order, front_end, ms_since, object_order, record};
use crate::grasp::planner::{GraspPlanner, PlanError, PlanSegments, PlannerSettings};
use crate::grasp::points::{GraspPoints, ObjectSlabs, PointsTrace};
use crate::grasp::pose::{AxisFrame, PlannerHands, SweepResult, sweep, widest_free_opening};
use crate::math::{Iso3, Point3, Vector3, any_orthogonal};
use crate::pool::map_costliest_first;
use crate::segment::plane::Plane;
use std::time::Instant;

/// The paper's planner (Richtsfeld & Vincze): stages 1-4, each timed into [`StageTimings`]:
/// `filter`, `smooth`, `mesh`, `segmentation` as the front end reports them; `grasp_points` for
/// all objects' stage 3 (including building the voxel obstacle set both stages share);
/// `grasp_angle` for all sweeps; `overall` for the whole call. Runs on rayon's current pool
/// (pre-processing by chunks of cells, stages 3-4 by object); the plan does not depend on the
/// number of threads. No thread spins for it unless `settings.workers.keep_awake` is set
/// ([`WorkerSettings`]): idle workers are parked by rayon between the plan's parallel loops.
///
/// [`StageTimings`]: crate::grasp::plan::StageTimings
/// [`WorkerSettings`]: crate::grasp::planner::WorkerSettings
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PaperPlanner {
    /// All settings.
    pub settings: PlannerSettings,
}

impl PaperPlanner {
    /// A planner with these settings.
    pub fn new(settings: PlannerSettings) -> Self {
        PaperPlanner { settings }
    }
}

/// Assembles the [`Grasp`] from stage 3 and (when it ran) the sweep.
fn grasp_from(gp: &GraspPoints, sweep: Option<&SweepResult>, up: &Vector3, gripper: &GripperSpec) -> Grasp {
    let (tcp, roll_deg, free_range_deg) = match sweep {
        Some(s) => (s.tcp, s.roll_deg.unwrap_or(0.0), s.free_range_deg),
        None => {
            let tcp = AxisFrame::new(&gp.p1, &gp.p2, up)
                .map(|f| f.hand_pose(0.0))
                .unwrap_or_else(|| degenerate_pose(&gp.p1, &gp.axis, up));
            (tcp, 0.0, None)
        }
    };
    let reason = gp.reason.or(match sweep {
        Some(s) if s.roll_deg.is_none() => Some(InfeasibleReason::NoCollisionFreePose),
        _ => None,
    });
    Grasp {
        p1: gp.p1,
        p2: gp.p2,
        axis: gp.axis,
        tcp,
        roll_deg,
        width_m: gp.width_m,
        approach_opening_m: sweep
            .and_then(|s| s.opening_m)
            .unwrap_or_else(|| narrowest_opening(gripper, gp.width_m)),
        approach: tcp.rotation * Vector3::z(),
        free_range_deg,
        centre_shift_m: gp.centre_shift_m,
        feasible: reason.is_none(),
        reason,
    }
}

/// The narrowest approach opening for a grasp `width` metres wide: width + the gripper's approach
/// clearance, at most its maximum opening (0 for a width that is not finite).
pub(super) fn narrowest_opening(gripper: &GripperSpec, width: f64) -> f64 {
    if width.is_finite() {
        (width.max(0.0) + gripper.approach_clearance_m).min(gripper.max_opening_m)
    } else {
        0.0
    }
}

/// The sweep's result with its approach opening widened to the widest free opening at the chosen
/// roll (1 mm steps down from fully open) when the hand did not fit fully open there.
#[allow(clippy::too_many_arguments)]
fn widen_opening(
    mut result: SweepResult,
    frame: &AxisFrame,
    gripper: &GripperSpec,
    collision: &crate::grasp::collision::CollisionSettings,
    obstacles: &ObstacleSet,
    own: Option<u32>,
    table: Option<&Plane>,
) -> SweepResult {
    if let (Some(roll), Some(o)) = (result.roll_deg, result.opening_m)
        && o < gripper.max_opening_m - 1e-9
    {
        result.opening_m = Some(widest_free_opening(
            gripper,
            collision,
            frame,
            roll.to_radians(),
            obstacles,
            own,
            table,
            (o, gripper.max_opening_m, 0.001),
        ));
    }
    result
}

/// A hand pose from above at `at` with closing axis `axis` (used when p1 = p2).
pub(super) fn degenerate_pose(at: &Point3, axis: &Vector3, up: &Vector3) -> Iso3 {
    let a = axis.try_normalize(1e-12).unwrap_or_else(|| any_orthogonal(up));
    let other = Point3::from(at.coords + a * 1e-3);
    AxisFrame::new(at, &other, up)
        .map(|f| f.at(*at).hand_pose(0.0))
        .unwrap_or_else(Iso3::identity)
}

impl GraspPlanner for PaperPlanner {
    fn name(&self) -> &str {
        "paper"
    }

    fn plan(&self, cloud: &PointCloud, gripper: &GripperSpec) -> Result<GraspPlan, PlanError> {
        self.plan_with_segments(cloud, gripper).map(|(plan, _)| plan)
    }

    fn plan_with_segments(
        &self,
        cloud: &PointCloud,
        gripper: &GripperSpec,
    ) -> Result<(GraspPlan, Option<PlanSegments>), PlanError> {
        self.plan_inner(cloud, gripper, false)
            .map(|(plan, segments, _)| (plan, segments))
    }
}

/// A plan, its segments and stage 3 of every object step by step, in the plan's object order
/// (what [`PaperPlanner::plan_traced`] returns; the traces are empty when not asked for).
pub type TracedPlan = (GraspPlan, Option<PlanSegments>, Vec<Option<PointsTrace>>);

impl PaperPlanner {
    /// The plan and segments of [`GraspPlanner::plan_with_segments`] (the same plan) with stage 3
    /// of every object step by step, in the plan's object order ([`PointsTrace`]: the slab that gave the reported points,
    /// its hull and edges with their distances, the edge picked, the gripper check's rolls);
    /// `None` for an object whose points had no bounding box. For explaining one plan: the traces
    /// cost a second pass over each object's reported slab.
    ///
    /// # Errors
    /// As [`GraspPlanner::plan`].
    pub fn plan_traced(&self, cloud: &PointCloud, gripper: &GripperSpec) -> Result<TracedPlan, PlanError> {
        self.plan_inner(cloud, gripper, true)
    }

    fn plan_inner(
        &self,
        cloud: &PointCloud,
        gripper: &GripperSpec,
        trace: bool,
    ) -> Result<TracedPlan, PlanError> {
        let start = Instant::now();
        // Inside rayon's current pool, so the serial parts run on a worker and each parallel loop
        // starts on the thread that reaches it (from outside, every loop would be handed to the
        // pool and this thread woken again after it); only when asked (`workers.keep_awake`) are
        // the pool's other workers kept looking for work instead of parked between the loops.
        crate::pool::in_pool(self.settings.workers.keep(), || {
            let s = &self.settings;
            let fe = front_end(cloud, s, gripper)?;
            let mut timings = fe.timings;
            let (table, up) = fe.table_and_up();

            let t3 = Instant::now();
            let collision = &s.pose.collision;
            // The scene's obstacle set is built while the objects' boxes, top planes and height
            // orders are computed (they need no obstacles); then the slabs and gripper checks.
            // Objects in parallel (rayon's current pool), the largest started first; results are
            // collected in object order.
            let sizes: Vec<usize> = fe.objects.iter().map(Vec::len).collect();
            let (obstacles, slabs) = rayon::join(
                || {
                    ObstacleSet::new(
                        fe.objects
                            .iter()
                            .enumerate()
                            .map(|(j, p)| (j as u32, p.as_slice())),
                        collision,
                    )
                },
                || {
                    map_costliest_first(&sizes, |j| {
                        ObjectSlabs::new(&fe.objects[j], &up, table.as_ref(), &s.points)
                    })
                },
            );
            let points: Vec<GraspPoints> = map_costliest_first(&sizes, |j| match &slabs[j] {
                Ok(slabs) => slabs.grasp_points(
                    table.as_ref(),
                    gripper,
                    &s.points,
                    collision,
                    &obstacles,
                    Some(j as u32),
                ),
                Err(degenerate) => (**degenerate).clone(),
            });
            timings.grasp_points = ms_since(t3);
            let mut traces: Vec<Option<PointsTrace>> = if trace {
                (0..points.len())
                    .map(|j| {
                        slabs[j].as_ref().ok().map(|sl| {
                            sl.trace(
                                &points[j],
                                table.as_ref(),
                                gripper,
                                &s.points,
                                collision,
                                &obstacles,
                                Some(j as u32),
                            )
                        })
                    })
                    .collect()
            } else {
                Vec::new()
            };

            let t4 = Instant::now();
            // Only feasible objects are swept: the others cost nothing.
            let sweep_sizes: Vec<usize> = points
                .iter()
                .zip(&sizes)
                .map(|(gp, &n)| if gp.reason.is_some() { 0 } else { n })
                .collect();
            let sweeps: Vec<Option<SweepResult>> = map_costliest_first(&sweep_sizes, |j| {
                let gp = &points[j];
                if gp.reason.is_some() {
                    return None;
                }
                let frame = AxisFrame::new(&gp.p1, &gp.p2, &up)?;
                let hands = PlannerHands::new(gripper, gp.width_m, collision);
                let own = Some(j as u32);
                let result = sweep(&frame, &hands, &obstacles, own, table.as_ref(), &s.pose);
                Some(widen_opening(
                    result,
                    &frame,
                    gripper,
                    collision,
                    &obstacles,
                    own,
                    table.as_ref(),
                ))
            });
            timings.grasp_angle = ms_since(t4);

            let objects: Vec<ObjectPlan> = points
                .iter()
                .zip(&sweeps)
                .zip(&fe.objects)
                .map(|((gp, sw), pts)| ObjectPlan {
                    id: 0,
                    n_points: pts.len(),
                    centre: gp.centre,
                    bbox: gp.bbox,
                    top_plane: gp.top_plane.as_ref().map(record),
                    hull: gp.hull.clone(),
                    grasp: grasp_from(gp, sw.as_ref(), &up, gripper),
                })
                .collect();
            let order = object_order(&objects, fe.cloud.viewpoint);
            let objects = apply_order(objects, &order);
            if trace {
                let mut slots: Vec<Option<Option<PointsTrace>>> = traces.into_iter().map(Some).collect();
                traces = order
                    .iter()
                    .filter_map(|&j| slots.get_mut(j).and_then(Option::take))
                    .collect();
            }
            timings.overall = ms_since(start);
            let plan = GraspPlan {
                objects,
                table: table.as_ref().map(record),
                timings_ms: timings,
                front_end: fe.report.clone(),
            };
            Ok((plan, Some(fe.into_segments(&order, s)), traces))
        })
    }
}
