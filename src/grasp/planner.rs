//! The planners: the paper's (filter → smooth → segment → grasp points → rotation sweep) and a
//! simple baseline on the same front end, behind one trait so campaigns can compare them on the
//! same trials.
//!
//! Bad input never panics. An empty cloud, or one whose points are all non-finite, or one with
//! only a table, gives a plan with no objects (that is a plan outcome: "nothing to grasp").
//! [`PlanError`] is for what is not a plan outcome: invalid settings, an invalid gripper, or a
//! segmentation that could not run.

use crate::cloud::PointCloud;
use crate::cloud::filter::FilterSettings;
use crate::cloud::filter::{crop_and_downsample, remove_outliers};
use crate::cloud::preprocess::smooth_cloud;
use crate::cloud::smooth::SmoothSettings;
use crate::cloud::spacing::median_spacing;
use crate::grasp::collision::{HandModel, ObstacleSet, approach_openings, hand_collides};
use crate::grasp::gripper::GripperSpec;
use crate::grasp::plan::{
    FrontEndReport, Grasp, GraspPlan, InfeasibleReason, ObjectPlan, PlaneRecord, StageTimings,
};
use crate::grasp::points::{GraspPoints, ObjectSlabs, PointsSettings, table_aligned_bbox};
use crate::grasp::pose::{AxisFrame, PlannerHands, PoseSettings, SweepResult, sweep, widest_free_opening};
use crate::math::{Iso3, Matrix3, Point3, Vector2, Vector3, any_orthogonal};
use crate::pool::map_costliest_first;
use crate::segment::plane::Plane;
use crate::segment::{SegmentError, SegmentSettings, Segmentation, segment, table_neighbourhood};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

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

/// The label transfer radius of [`PlanSegments::label_radius_m`] for these settings.
fn label_radius(settings: &PlannerSettings) -> f64 {
    let v = settings.filter.voxel_size_m;
    if v.is_finite() && v > 0.0 {
        v * 3f64.sqrt()
    } else {
        settings.segment.max_edge_m / 2.0
    }
}

/// Settings of the whole planner; every part has documented defaults and a partial file loads.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct PlannerSettings {
    /// Stage 1: the geometric filter.
    pub filter: FilterSettings,
    /// Stage 1: smoothing.
    pub smooth: SmoothSettings,
    /// Stage 2: table and objects.
    pub segment: SegmentSettings,
    /// Stage 3: grasp points.
    pub points: PointsSettings,
    /// Stage 4: rotation sweep (its `collision` part is used by stage 3's check too).
    pub pose: PoseSettings,
    /// Stages 1-2: how the neighbourhood lengths follow the cloud's point spacing.
    pub density: DensitySettings,
    /// Scheduling only: whether the pool's idle workers are kept spinning during a plan (off by
    /// default; the plan is the same either way).
    pub workers: WorkerSettings,
}

/// How a plan treats the workers of rayon's current pool that have no work at a given moment.
/// Scheduling only: the plan is bit-identical with any of these settings.
///
/// By default (`keep_awake` false) nothing spins: between the plan's parallel loops rayon parks
/// the idle workers on its own condition variable and wakes them for the next loop, so a core
/// that does no work for the plan uses no CPU (tests/no_spin.rs checks it with the threads' CPU
/// clocks). With `keep_awake` the plan runs one keeper job per other worker of the pool (at most
/// 63) that spins looking for the plan's work instead (`pool::with_workers_awake`), which saves
/// the wake-ups between the loops. Measured on a 2-core VM (docs/performance.md, "Keeping workers awake"): the cost
/// is every other core of the pool busy while the plan runs (20 plans on an 8-thread pool, kept
/// awake: 2.99x the CPU the same plans need on one thread, against 1.18x by default, and with
/// more threads than cores the plans took 4x as long) and the application's own rayon
/// jobs on those workers held up by up to `max_ms`; the gain (`cargo bench --bench plan_files`,
/// median `overall`) was within the noise of a shared VM (HAF 73 vs 62 ms, stereo s01 80 vs 90
/// ms, off vs on), formerly up to a quarter of a HAF plan on a busy host whose idle virtual CPUs
/// were slow to come back. Worth it only for a pool that belongs to the planner alone, on cores
/// that have nothing else to do.
///
/// A keeper never spins long: one that has found no job for `idle_us` returns to rayon, whose own
/// sleep parks the worker (no spinning) until rayon has work for it, and none runs longer than
/// `max_ms`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct WorkerSettings {
    /// Keep the pool's other workers spinning for the plan's work. Default false.
    pub keep_awake: bool,
    /// A keeper that has found no job for this long returns and its worker parks, microseconds,
    /// 1 to 25 000. Default 1000 (`pool::KEEPER_IDLE`).
    pub idle_us: u64,
    /// The longest a keeper runs, milliseconds, 1 to 1000. Default 25 (`pool::KEEPER_MAX`).
    pub max_ms: u64,
}

impl Default for WorkerSettings {
    fn default() -> Self {
        WorkerSettings {
            keep_awake: false,
            idle_us: crate::pool::KEEPER_IDLE.as_micros() as u64,
            max_ms: crate::pool::KEEPER_MAX.as_millis() as u64,
        }
    }
}

impl WorkerSettings {
    /// Checks the bounds; names the bad field.
    fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(1..=25_000).contains(&self.idle_us) {
            return Err((
                "idle_us",
                format!("microseconds from 1 to 25000, found {}", self.idle_us),
            ));
        }
        if !(1..=1000).contains(&self.max_ms) {
            return Err((
                "max_ms",
                format!("milliseconds from 1 to 1000, found {}", self.max_ms),
            ));
        }
        Ok(())
    }

    /// The keepers' bounds when `keep_awake` is on, `None` when off.
    fn keep(&self) -> Option<crate::pool::KeepAwake> {
        self.keep_awake.then(|| crate::pool::KeepAwake {
            idle: std::time::Duration::from_micros(self.idle_us),
            max: std::time::Duration::from_millis(self.max_ms),
        })
    }
}

/// How the front end follows the cloud's point spacing.
///
/// The defaults of [`SmoothSettings`] and [`SegmentSettings`] suit clouds voxelised at 4 mm (the
/// filter's default voxel), whose points lie 4-7 mm apart. After the filter the front end measures
/// the median nearest-neighbour distance `s` (`median_spacing`, on a deterministic sample); when
/// `s` exceeds `reference_spacing_m` (a cloud coarser than the voxel, which the voxel filter
/// cannot thin to the reference), the lengths tied to the sample spacing grow by
/// `k = min(s, max_spacing_m) / reference_spacing_m`: the smoothing radius, the Delaunay edge cut
/// (`segment.max_edge_m`), the support rule's top-view radius (`segment.support_radius_m`) and
/// the table's occupied-region cell (`segment.table_cell_m`); the smallest object
/// (`segment.min_object_points`, a count over an area) shrinks by `k²` (at least 8 points).
/// Clouds at most as coarse as the reference (every cloud the voxel filter thins, the paper's
/// simulated clouds among them) keep the settings exactly as given. Noise-tied lengths (table
/// margins, RANSAC threshold, support height) do not change. Spacings outside
/// `[min_spacing_m, max_spacing_m]` (1 mm to 1 cm) are outside what the planner is meant for and
/// give a warning in the plan (`too_dense`, `too_sparse`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DensitySettings {
    /// Scale the lengths with the measured spacing. Default true.
    pub adapt: bool,
    /// The spacing the other settings' defaults are meant for, metres. Default 0.004 (the voxel).
    pub reference_spacing_m: f64,
    /// Below this spacing the plan warns `too_dense`, metres. Default 0.001.
    pub min_spacing_m: f64,
    /// Above this spacing the plan warns `too_sparse` and lengths are scaled as for this spacing,
    /// metres. Default 0.01.
    pub max_spacing_m: f64,
    /// Points sampled for the spacing (0: all). Default 2000.
    pub samples: usize,
}

impl Default for DensitySettings {
    fn default() -> Self {
        DensitySettings {
            adapt: true,
            reference_spacing_m: 0.004,
            min_spacing_m: 0.001,
            max_spacing_m: 0.01,
            samples: 2000,
        }
    }
}

impl DensitySettings {
    /// Checks the lengths; names the bad field.
    fn validate(&self) -> Result<(), (&'static str, String)> {
        for (field, v) in [
            ("reference_spacing_m", self.reference_spacing_m),
            ("min_spacing_m", self.min_spacing_m),
            ("max_spacing_m", self.max_spacing_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((field, format!("a positive length in metres, found {v}")));
            }
        }
        if self.min_spacing_m > self.max_spacing_m {
            return Err((
                "max_spacing_m",
                format!(
                    "at least min_spacing_m ({}), found {}",
                    self.min_spacing_m, self.max_spacing_m
                ),
            ));
        }
        Ok(())
    }
}

/// The settings `settings` gives for a cloud of measured `spacing` (see [`DensitySettings`]):
/// the smoothing and segmentation settings to use, the scale and the warnings.
pub(crate) fn density_scaled(
    settings: &PlannerSettings,
    spacing: Option<f64>,
) -> (SmoothSettings, SegmentSettings, f64, Vec<String>) {
    let d = &settings.density;
    let (mut smooth, mut seg) = (settings.smooth, settings.segment);
    let mut warnings = Vec::new();
    let mm = |v: f64| v * 1e3;
    match spacing {
        None => warnings.push(
            "no_spacing: the point spacing could not be measured (fewer than two points with a \
             neighbour within 10 cm); the settings are used as given"
                .to_string(),
        ),
        Some(s) if s > d.max_spacing_m => warnings.push(format!(
            "too_sparse: the median point spacing is {:.1} mm, beyond the {:.0} mm the planner is \
             meant for; lengths were scaled as for {:.0} mm and objects may break up or be missed",
            mm(s),
            mm(d.max_spacing_m),
            mm(d.max_spacing_m)
        )),
        Some(s) if s < d.min_spacing_m => warnings.push(format!(
            "too_dense: the median point spacing after the filter is {:.2} mm, below the {:.0} mm \
             the planner is meant for (is the voxel filter off?); the settings are used as given",
            mm(s),
            mm(d.min_spacing_m)
        )),
        _ => {}
    }
    let k = match spacing {
        Some(s) if d.adapt => (s.min(d.max_spacing_m) / d.reference_spacing_m).max(1.0),
        _ => 1.0,
    };
    if k > 1.0 {
        if smooth.enabled() {
            smooth.radius_m *= k;
        }
        seg.max_edge_m *= k;
        seg.support_radius_m *= k;
        seg.table_cell_m *= k;
        seg.min_object_points = ((seg.min_object_points as f64 / (k * k)).ceil() as usize)
            .max(8)
            .min(seg.min_object_points);
    }
    (smooth, seg, k, warnings)
}

impl PlannerSettings {
    /// Checks the planner's own parts (stages 3-4); names the bad field.
    ///
    /// # Errors
    /// [`PlanError::InvalidSettings`].
    pub fn validate(&self) -> Result<(), PlanError> {
        let wrap = |prefix: &str, (field, expected): (&str, String)| PlanError::InvalidSettings {
            field: format!("{prefix}.{field}"),
            expected,
        };
        self.points.validate().map_err(|e| wrap("points", e))?;
        self.density.validate().map_err(|e| wrap("density", e))?;
        self.workers.validate().map_err(|e| wrap("workers", e))?;
        self.pose.validate().map_err(|e| {
            let prefix = if self.pose.collision.validate().is_err() {
                "pose.collision"
            } else {
                "pose"
            };
            wrap(prefix, e)
        })
    }
}

/// The front end shared by the planners: stages 1-2 with their times.
struct FrontEnd {
    cloud: PointCloud,
    kept: Vec<usize>,
    segmentation: Option<Segmentation>,
    objects: Vec<Vec<Point3>>,
    timings: StageTimings,
    report: FrontEndReport,
}

impl FrontEnd {
    /// The table plane (when found or given) and the unit up direction (+z without a
    /// segmentation or a usable up).
    fn table_and_up(&self) -> (Option<Plane>, Vector3) {
        let (table, up) = match &self.segmentation {
            Some(seg) => (seg.table, seg.up),
            None => (None, Vector3::z()),
        };
        (table, up.try_normalize(1e-12).unwrap_or_else(Vector3::z))
    }

    /// What was segmented, with the objects in the order `order` (`order[k]`: the front end's
    /// object that became the plan's object k).
    fn into_segments(self, order: &[usize], settings: &PlannerSettings) -> PlanSegments {
        let (table, _) = self.table_and_up();
        let mut found = self.segmentation.map(|s| s.objects).unwrap_or_default();
        let objects = order
            .iter()
            .map(|&j| found.get_mut(j).map(std::mem::take).unwrap_or_default())
            .collect();
        PlanSegments {
            processed: self.cloud,
            kept: self.kept,
            objects,
            table,
            table_margin_m: settings.segment.table_margin_m,
            label_radius_m: label_radius(settings),
        }
    }
}

fn ms_since(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// What both planners do first: the inputs checked, then stages 1 and 2 and the objects' points.
fn front_end(
    cloud: &PointCloud,
    settings: &PlannerSettings,
    gripper: &GripperSpec,
) -> Result<FrontEnd, PlanError> {
    check_inputs(settings, gripper)?;
    let t0 = Instant::now();
    let viewpoint = cloud.sensor_origin();
    let voxels = crop_and_downsample(&cloud.points, &settings.filter);
    // A room's floor and walls are set aside before the outlier filter (see
    // `SegmentSettings::neighbourhood_crop_fraction`); a table scene keeps every voxel.
    let voxels_in = voxels.len();
    let voxels = match table_neighbourhood(
        &crate::cloud::point_cloud::gather(&cloud.points, &voxels),
        viewpoint,
        settings.filter.voxel_size_m,
        &settings.segment,
    ) {
        Some(near) => near.into_iter().map(|j| voxels[j]).collect(),
        None => voxels,
    };
    let away_from_table = voxels_in - voxels.len();
    let kept = remove_outliers(&cloud.points, voxels, &settings.filter);
    let mut pre = cloud.select(&kept);
    pre.viewpoint = viewpoint;
    let spacing = median_spacing(&pre.points, settings.density.samples);
    let filter_ms = ms_since(t0);
    let (smooth, seg_settings, scale, mut warnings) = density_scaled(settings, spacing);
    let t1 = Instant::now();
    smooth_cloud(&mut pre, &smooth, viewpoint);
    let mut timings = StageTimings {
        filter: filter_ms,
        smooth: ms_since(t1),
        ..Default::default()
    };
    let mut report = FrontEndReport {
        points_in: cloud.points.len(),
        points_filtered: pre.points.len(),
        points_away_from_table: away_from_table,
        viewpoint,
        spacing_m: spacing,
        scale,
        voxel_size_m: settings.filter.voxel_size_m,
        smooth_radius_m: smooth.radius_m,
        max_edge_m: seg_settings.max_edge_m,
        support_radius_m: seg_settings.support_radius_m,
        table_cell_m: seg_settings.table_cell_m,
        min_object_points: seg_settings.min_object_points,
        ..Default::default()
    };
    if !pre.points.iter().any(|p| p.coords.iter().all(|v| v.is_finite())) {
        report.removed.non_finite = pre.points.len();
        report.warnings = vec![format!(
            "no_points: none of the cloud's {} points is finite and survived the filter",
            cloud.points.len()
        )];
        return Ok(FrontEnd {
            cloud: pre,
            kept,
            segmentation: None,
            objects: Vec::new(),
            timings,
            report,
        });
    }
    let seg = segment(&pre, &seg_settings)?;
    timings.mesh = seg.mesh_ms;
    timings.segmentation = seg.segmentation_ms;
    report.table_candidates = seg.table_candidates;
    report.removed = seg.removed;
    warnings.extend(seg.warnings.iter().cloned());
    report.warnings = warnings;
    let objects = seg
        .objects
        .iter()
        .map(|idx| {
            idx.iter()
                .filter_map(|&i| pre.points.get(i).copied())
                .filter(|p| p.coords.iter().all(|v| v.is_finite()))
                .collect()
        })
        .collect();
    Ok(FrontEnd {
        cloud: pre,
        kept,
        segmentation: Some(seg),
        objects,
        timings,
        report,
    })
}

fn check_inputs(settings: &PlannerSettings, gripper: &GripperSpec) -> Result<(), PlanError> {
    settings.validate()?;
    gripper
        .validate(Path::new("<gripper>"))
        .map_err(|e| PlanError::InvalidGripper(e.to_string()))
}

fn record(p: &Plane) -> PlaneRecord {
    PlaneRecord {
        normal: p.normal,
        offset: p.offset,
    }
}

/// Puts the objects in a deterministic order — by distance of the centre to the cloud's viewpoint
/// when known, else by x, then y, then z — and numbers them 0, 1, ….
pub(crate) fn order_objects(objects: Vec<ObjectPlan>, viewpoint: Option<Point3>) -> Vec<ObjectPlan> {
    let order = object_order(&objects, viewpoint);
    apply_order(objects, &order)
}

/// The order of [`order_objects`]: `order[k]` is the index in `objects` of the object that comes
/// k-th (a stable sort, so ties keep their input order).
fn object_order(objects: &[ObjectPlan], viewpoint: Option<Point3>) -> Vec<usize> {
    let key = |o: &ObjectPlan| match viewpoint {
        Some(v) => [(o.centre - v).norm(), o.centre.x, o.centre.y, o.centre.z],
        None => [o.centre.x, o.centre.y, o.centre.z, 0.0],
    };
    let keys: Vec<[f64; 4]> = objects.iter().map(key).collect();
    let mut order: Vec<usize> = (0..objects.len()).collect();
    order.sort_by(|&a, &b| {
        keys[a]
            .iter()
            .zip(keys[b].iter())
            .map(|(x, y)| x.total_cmp(y))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    order
}

/// `objects` in `order` (from [`object_order`]), numbered 0, 1, ….
fn apply_order(objects: Vec<ObjectPlan>, order: &[usize]) -> Vec<ObjectPlan> {
    let mut slots: Vec<Option<ObjectPlan>> = objects.into_iter().map(Some).collect();
    order
        .iter()
        .filter_map(|&j| slots[j].take())
        .enumerate()
        .map(|(i, mut o)| {
            o.id = i;
            o
        })
        .collect()
}

/// The paper's planner (Richtsfeld & Vincze): stages 1-4, each timed into [`StageTimings`]:
/// `filter`, `smooth`, `mesh`, `segmentation` as the front end reports them; `grasp_points` for
/// all objects' stage 3 (including building the voxel obstacle set both stages share);
/// `grasp_angle` for all sweeps; `overall` for the whole call. Runs on rayon's current pool
/// (pre-processing by chunks of cells, stages 3-4 by object); the plan does not depend on the
/// number of threads. No thread spins for it unless `settings.workers.keep_awake` is set
/// ([`WorkerSettings`]): idle workers are parked by rayon between the plan's parallel loops.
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
fn narrowest_opening(gripper: &GripperSpec, width: f64) -> f64 {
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
fn degenerate_pose(at: &Point3, axis: &Vector3, up: &Vector3) -> Iso3 {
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
            timings.overall = ms_since(start);
            let plan = GraspPlan {
                objects,
                table: table.as_ref().map(record),
                timings_ms: timings,
                front_end: fe.report.clone(),
            };
            Ok((plan, Some(fe.into_segments(&order, s))))
        })
    }
}

/// A simple baseline on the same front end: the TCP at the centroid of the object's points, the
/// closing axis perpendicular to the principal axis of the top view (the narrow way), approach from
/// above (roll 0), the width the points' extent along the closing axis. The same too-wide rule; the
/// collision check (table, the object, the other objects) at that one pose decides feasibility.
/// Threads as for [`PaperPlanner`]: rayon's current pool, no spinning unless
/// `settings.workers.keep_awake`.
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

fn xyz(p: &[f64]) -> serde_json::Value {
    serde_json::Value::from(p.to_vec())
}

fn quat_wxyz(q: &nalgebra::UnitQuaternion<f64>) -> serde_json::Value {
    xyz(&[q.w, q.i, q.j, q.k])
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

/// The plan as `PLAN.json`: points and vectors as `[x, y, z]` arrays, poses as
/// `{"position": [x, y, z], "quaternion_wxyz": [w, x, y, z], "rotation_matrix": [[row], ...]}`
/// (nalgebra's own serde writes quaternions as `[x, y, z, w]`, which MuJoCo users misread), angles
/// in degrees, lengths in metres. Keys: `objects[{id, n_points, centre, bbox, top_plane, hull,
/// grasp{p1, p2, axis, tcp, roll_deg, width_m, approach_opening_m, approach, free_range_deg, centre_shift_m, feasible,
/// reason}}]`, `table{normal, offset}` (or null), `timings_ms{filter, smooth, mesh, segmentation,
/// grasp_points, grasp_angle, overall}`; from the front end ([`FrontEndReport`]):
/// `density{spacing_m (or null), scale, voxel_size_m, smooth_radius_m, max_edge_m,
/// support_radius_m, table_cell_m, min_object_points}`, `points{input, filtered}`,
/// `viewpoint` (the sensor position used, `PointCloud::sensor_origin`), `table_candidates`, `removed{filter, away_from_table, non_finite, below_table, table, other_planes, unsupported,
/// outside_footprint, small_components}` (point counts: `filter` and `away_from_table` (a room's
/// floor and walls set aside before the outlier filter) of the input, the others of the filtered
/// cloud) and `warnings` (an array of `"code: sentence"` strings, empty when all went as
/// expected; codes `no_points`, `no_spacing`, `too_sparse`, `too_dense`, `no_support_plane`,
/// `nothing_on_table`).
pub fn plan_to_json(plan: &GraspPlan) -> serde_json::Value {
    use serde_json::json;
    let pose = |iso: &Iso3| {
        let m: Matrix3 = *iso.rotation.to_rotation_matrix().matrix();
        let rows: Vec<serde_json::Value> = (0..3).map(|r| xyz(&[m[(r, 0)], m[(r, 1)], m[(r, 2)]])).collect();
        json!({
            "position": xyz(iso.translation.vector.as_slice()),
            "quaternion_wxyz": quat_wxyz(&iso.rotation),
            "rotation_matrix": rows,
        })
    };
    let plane = |p: &PlaneRecord| json!({ "normal": xyz(p.normal.as_slice()), "offset": p.offset });
    let objects: Vec<serde_json::Value> = plan
        .objects
        .iter()
        .map(|o| {
            let g = &o.grasp;
            json!({
                "id": o.id,
                "n_points": o.n_points,
                "centre": xyz(o.centre.coords.as_slice()),
                "bbox": {
                    "centre": xyz(o.bbox.centre.coords.as_slice()),
                    "half_extents": xyz(o.bbox.half_extents.as_slice()),
                    "quaternion_wxyz": quat_wxyz(&o.bbox.rotation),
                },
                "top_plane": o.top_plane.as_ref().map(plane),
                "hull": o.hull.iter().map(|p| xyz(p.coords.as_slice())).collect::<Vec<_>>(),
                "grasp": {
                    "p1": xyz(g.p1.coords.as_slice()),
                    "p2": xyz(g.p2.coords.as_slice()),
                    "axis": xyz(g.axis.as_slice()),
                    "tcp": pose(&g.tcp),
                    "roll_deg": g.roll_deg,
                    "width_m": g.width_m,
                    "approach_opening_m": g.approach_opening_m,
                    "approach": xyz(g.approach.as_slice()),
                    "free_range_deg": g.free_range_deg.map(|(a, b)| vec![a, b]),
                    "centre_shift_m": g.centre_shift_m,
                    "feasible": g.feasible,
                    "reason": g.reason.map(|r| r.as_str()),
                },
            })
        })
        .collect();
    let t = &plan.timings_ms;
    let f = &plan.front_end;
    let r = &f.removed;
    json!({
        "warnings": f.warnings,
        "objects": objects,
        "table": plan.table.as_ref().map(plane),
        "timings_ms": {
            "filter": t.filter,
            "smooth": t.smooth,
            "mesh": t.mesh,
            "segmentation": t.segmentation,
            "grasp_points": t.grasp_points,
            "grasp_angle": t.grasp_angle,
            "overall": t.overall,
        },
        "density": {
            "spacing_m": f.spacing_m,
            "scale": f.scale,
            "voxel_size_m": f.voxel_size_m,
            "smooth_radius_m": f.smooth_radius_m,
            "max_edge_m": f.max_edge_m,
            "support_radius_m": f.support_radius_m,
            "table_cell_m": f.table_cell_m,
            "min_object_points": f.min_object_points,
        },
        "points": { "input": f.points_in, "filtered": f.points_filtered },
        "viewpoint": f.viewpoint.map(|v| [v.x, v.y, v.z]),
        "table_candidates": f.table_candidates,
        "removed": {
            "filter": f.points_in.saturating_sub(f.points_filtered + f.points_away_from_table),
            "away_from_table": f.points_away_from_table,
            "non_finite": r.non_finite,
            "below_table": r.below_table,
            "table": r.table,
            "other_planes": r.other_planes,
            "unsupported": r.unsupported,
            "outside_footprint": r.outside_footprint,
            "small_components": r.small_components,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn bad_settings_and_gripper_are_errors() {
        let mut s = PlannerSettings::default();
        s.pose.collision.voxel_m = -1.0;
        let e = PaperPlanner::new(s)
            .plan(&PointCloud::default(), &GripperSpec::default_hand())
            .unwrap_err();
        assert!(e.to_string().contains("pose.collision.voxel_m"), "{e}");
        let mut g = GripperSpec::default_hand();
        g.max_opening_m = f64::NAN;
        let e = PaperPlanner::default()
            .plan(&PointCloud::default(), &g)
            .unwrap_err();
        assert!(matches!(e, PlanError::InvalidGripper(_)), "{e}");
    }

    #[test]
    fn worker_settings_default_off_load_partially_and_are_checked() {
        let w = WorkerSettings::default();
        assert!(!w.keep_awake && w.keep().is_none());
        let s: PlannerSettings = toml::from_str("[workers]\nkeep_awake = true\n").unwrap();
        assert!(s.workers.keep_awake);
        assert_eq!((s.workers.idle_us, s.workers.max_ms), (w.idle_us, w.max_ms));
        assert_eq!(s.workers.keep(), Some(crate::pool::KeepAwake::default()));
        for (idle_us, max_ms, field) in [
            (0, 25, "workers.idle_us"),
            (1000, 0, "workers.max_ms"),
            (1000, 5000, "workers.max_ms"),
        ] {
            let bad = PlannerSettings {
                workers: WorkerSettings {
                    keep_awake: true,
                    idle_us,
                    max_ms,
                },
                ..Default::default()
            };
            let e = PaperPlanner::new(bad)
                .plan(&PointCloud::default(), &GripperSpec::default_hand())
                .unwrap_err();
            assert!(e.to_string().contains(field), "{e}");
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

    #[test]
    fn centroid_contacts_cross_the_narrow_way() {
        let pts: Vec<Point3> = (0..50)
            .flat_map(|i| (0..10).map(move |j| Point3::new(i as f64 * 0.002, j as f64 * 0.002, 0.05)))
            .collect();
        let (p1, p2) = centroid_axis_contacts(&pts, &Vector3::z()).unwrap();
        let d = p2 - p1;
        assert!(d.x.abs() < 1e-9 && (d.norm() - 0.018).abs() < 1e-9, "{d:?}");
    }

    #[test]
    fn json_has_the_documented_keys() {
        let plan = GraspPlan {
            objects: vec![],
            table: None,
            timings_ms: StageTimings::default(),
            front_end: FrontEndReport::default(),
        };
        let v = plan_to_json(&plan);
        for k in [
            "filter",
            "smooth",
            "mesh",
            "segmentation",
            "grasp_points",
            "grasp_angle",
            "overall",
        ] {
            assert!(v["timings_ms"][k].is_number(), "{k}");
        }
        assert!(v["objects"].as_array().unwrap().is_empty());
        assert!(v["table"].is_null());
        assert!(v["warnings"].as_array().unwrap().is_empty());
        for k in [
            "below_table",
            "table",
            "other_planes",
            "outside_footprint",
            "filter",
        ] {
            assert!(v["removed"][k].is_number(), "{k}");
        }
        assert!(v["density"]["spacing_m"].is_null() && v["density"]["max_edge_m"].is_number());
    }

    #[test]
    fn density_scaling_is_a_no_op_up_to_the_reference_and_warns_outside_the_range() {
        let s = PlannerSettings::default();
        for spacing in [0.0015, 0.003, 0.004] {
            let (smooth, seg, k, w) = density_scaled(&s, Some(spacing));
            assert_eq!((smooth, seg, k), (s.smooth, s.segment, 1.0));
            assert!(w.is_empty(), "{w:?}");
        }
        let (smooth, seg, k, w) = density_scaled(&s, Some(0.008));
        assert!((k - 2.0).abs() < 1e-12 && w.is_empty());
        assert!((seg.max_edge_m - 0.02).abs() < 1e-12);
        assert!((smooth.radius_m - 0.016).abs() < 1e-12);
        assert!((seg.support_radius_m - 0.01).abs() < 1e-12);
        assert_eq!(seg.min_object_points, 10);
        let (_, seg, k, w) = density_scaled(&s, Some(0.03));
        assert!((k - 2.5).abs() < 1e-12 && (seg.max_edge_m - 0.025).abs() < 1e-12);
        assert!(w[0].starts_with("too_sparse:"), "{w:?}");
        assert!(density_scaled(&s, Some(0.0005)).3[0].starts_with("too_dense:"));
        assert!(density_scaled(&s, None).3[0].starts_with("no_spacing:"));
        let off = PlannerSettings {
            density: DensitySettings {
                adapt: false,
                ..Default::default()
            },
            ..Default::default()
        };
        assert_eq!(density_scaled(&off, Some(0.008)).2, 1.0);
        let mut bad = PlannerSettings::default();
        bad.density.max_spacing_m = 0.0005;
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("density.max_spacing_m")
        );
    }
}
