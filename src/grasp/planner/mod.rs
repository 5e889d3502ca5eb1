//! The planners: the paper's (filter → smooth → segment → grasp points → rotation sweep) and a
//! simple baseline on the same front end, behind one trait so campaigns can compare them on the
//! same trials.
//!
//! Bad input never panics. An empty cloud, or one whose points are all non-finite, or one with
//! only a table, gives a plan with no objects (that is a plan outcome: "nothing to grasp").
//! [`PlanError`] is for what is not a plan outcome: invalid settings, an invalid gripper, or a
//! segmentation that could not run.

mod centroid_axis;
mod front_end;
mod paper;
mod settings;

pub use crate::grasp::plan::plan_to_json;
pub use centroid_axis::CentroidAxisPlanner;
pub(crate) use front_end::order_objects;
pub use paper::{PaperPlanner, TracedPlan};
pub use settings::{DensitySettings, PlannerSettings, WorkerSettings, dotted_settings};

use crate::cloud::PointCloud;
use crate::grasp::gripper::GripperSpec;
use crate::grasp::plan::GraspPlan;
use crate::math::Point3;
use crate::segment::SegmentError;
use crate::segment::plane::Plane;

/// Why a planner could not produce a plan (not a plan outcome such as "too wide").
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// A settings value is out of range.
    #[error("planner settings: field `{field}`: {expected}")]
    InvalidSettings {
        /// Dotted path of the field, e.g. `points.slab_thickness_m`.
        field: String,
        /// What was expected, and what was found.
        expected: String,
    },
    /// The gripper model is invalid.
    #[error("gripper: {0}")]
    InvalidGripper(String),
    /// The segmentation failed.
    #[error("segmentation: {0}")]
    Segment(#[from] SegmentError),
    /// An external planner process failed (see [`crate::grasp::external`]): the reason and the
    /// first lines of its stderr.
    #[error("external planner: {0}")]
    External(String),
}

/// A grasp planner: a cloud and a gripper in, a plan out.
pub trait GraspPlanner: Send + Sync {
    /// A short name for reports and CSV files.
    fn name(&self) -> &str;

    /// Plans a grasp for every object found in `cloud` (any frame; the plan is in the same frame).
    ///
    /// Threads: the built-in planners run the whole plan on rayon's current pool (the pool of the
    /// `ThreadPool::install` the call is in, else rayon's global pool, the caller blocked until
    /// the plan returns) and use no other threads. They never busy-wait: a worker with nothing to
    /// do for the plan is parked by rayon, unless the caller asks for the idle workers to be kept
    /// spinning ([`WorkerSettings::keep_awake`], off by default).
    ///
    /// # Errors
    /// [`PlanError`] for invalid settings or gripper, or a failed segmentation.
    fn plan(&self, cloud: &PointCloud, gripper: &GripperSpec) -> Result<GraspPlan, PlanError>;

    /// [`GraspPlanner::plan`] and, for planners whose segmentation is known (the built-in ones),
    /// what it segmented ([`PlanSegments`], from which [`PlanSegments::labels`] gives per-point
    /// labels). The plan is the one `plan` gives. The default (external planners) gives `None`.
    ///
    /// # Errors
    /// As [`GraspPlanner::plan`].
    fn plan_with_segments(
        &self,
        cloud: &PointCloud,
        gripper: &GripperSpec,
    ) -> Result<(GraspPlan, Option<PlanSegments>), PlanError> {
        Ok((self.plan(cloud, gripper)?, None))
    }
}

/// What a built-in planner segmented: the pre-processed cloud of its front end and, in the plan's
/// object order, each object's points in it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanSegments {
    /// The pre-processed cloud (filtered, down-sampled, smoothed) the segmentation ran on.
    pub processed: PointCloud,
    /// For each processed point, the index of the input point it came from (the voxel filter
    /// keeps original points; smoothing then moves them).
    pub kept: Vec<usize>,
    /// `objects[k]`: indices into `processed` of the points of the plan's object `k`
    /// (`GraspPlan::objects[k]`), ascending.
    pub objects: Vec<Vec<usize>>,
    /// The table plane (cloud frame, normal up) when found or given.
    pub table: Option<Plane>,
    /// The segmentation's table margin (points this close to the table are table), metres.
    pub table_margin_m: f64,
    /// The radius within which an input point takes the label of its nearest processed object
    /// point, metres: the voxel's diagonal `√3 · voxel_size_m` (every input point lies within it
    /// of its own voxel's survivor), or without a voxel filter half the mesh's edge cut
    /// `max_edge_m / 2` (the points are then the input's own, moved only by the smoothing).
    pub label_radius_m: f64,
}

impl PlanSegments {
    /// One label per point of `input`, which must be the cloud given to the planner (`kept`
    /// indexes it): 0 removed or invalid, 1 the table, 2 + k the plan's object k (see
    /// [`crate::segment::labels`] for how processed labels reach the input points). For a file
    /// read with its non-finite points in place, spread these over its points with
    /// [`crate::segment::labels::expand_to_stored`].
    pub fn labels(&self, input: &PointCloud) -> Vec<u32> {
        use crate::segment::labels::{TableLabelling, object_labels, transfer_labels};
        // The input positions of the processed points: the labels are carried from the points the
        // voxel filter kept, where they were before smoothing moved them.
        let reference: Vec<Point3> = self
            .kept
            .iter()
            .zip(&self.processed.points)
            .map(|(&i, p)| input.points.get(i).copied().unwrap_or(*p))
            .collect();
        let labels = object_labels(reference.len(), &self.objects);
        let table = self.table.map(|plane| TableLabelling {
            plane,
            margin_m: self.table_margin_m,
        });
        transfer_labels(
            &input.points,
            &reference,
            &labels,
            table.as_ref(),
            self.label_radius_m,
        )
    }
}

/// The names of the planners shipped with graspsim (as used in campaign files and `graspsim plan`).
pub const PLANNER_NAMES: [&str; 2] = ["paper", "centroid_axis"];

/// A shipped planner by name (see [`PLANNER_NAMES`]) with the given settings; `None` for an
/// unknown name.
pub fn planner_by_name(name: &str, settings: PlannerSettings) -> Option<Box<dyn GraspPlanner>> {
    match name {
        "paper" => Some(Box::new(PaperPlanner::new(settings))),
        "centroid_axis" => Some(Box::new(CentroidAxisPlanner::new(settings))),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::plan::StageTimings;

    #[test]
    fn empty_and_non_finite_clouds_plan_nothing() {
        let g = GripperSpec::default_hand();
        for planner in [
            &PaperPlanner::default() as &dyn GraspPlanner,
            &CentroidAxisPlanner::default(),
        ] {
            let plan = planner.plan(&PointCloud::default(), &g).unwrap();
            assert!(plan.objects.is_empty());
            let nan = PointCloud::from_points(vec![Point3::new(f64::NAN, 0.0, 0.0); 10]);
            assert!(planner.plan(&nan, &g).unwrap().objects.is_empty());
        }
    }

    #[test]
    fn keeping_workers_awake_does_not_change_the_plan() {
        let (cloud, _) = crate::cloud::synthetic::synthetic_table_scene(20_000, 3);
        let g = GripperSpec::default_hand();
        let mut on = PlannerSettings::default();
        on.workers.keep_awake = true;
        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        for name in PLANNER_NAMES {
            let plan = |s: &PlannerSettings| {
                let p = planner_by_name(name, s.clone()).unwrap();
                let (mut plan, seg) = pool.install(|| p.plan_with_segments(&cloud, &g)).unwrap();
                plan.timings_ms = StageTimings::default();
                (plan, seg)
            };
            let (off_plan, off_seg) = plan(&PlannerSettings::default());
            assert!(!off_plan.objects.is_empty(), "{name}");
            let (on_plan, on_seg) = plan(&on);
            // Debug prints every f64 exactly (shortest round-trip form), so this is bit for bit.
            assert_eq!(format!("{off_plan:?}"), format!("{on_plan:?}"), "{name}");
            assert_eq!(format!("{off_seg:?}"), format!("{on_seg:?}"), "{name}");
        }
    }
}
