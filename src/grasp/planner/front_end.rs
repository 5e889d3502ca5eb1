//! The front end both built-in planners share: the inputs checked, stages 1 and 2 (filter, table
//! neighbourhood, outliers, spacing, smoothing, segmentation) with their times and report, and the
//! deterministic order of the planned objects.

use crate::cloud::PointCloud;
use crate::cloud::filter::{crop_and_downsample, remove_outliers};
use crate::cloud::preprocess::smooth_cloud;
use crate::cloud::spacing::median_spacing;
use crate::grasp::gripper::GripperSpec;
use crate::grasp::plan::{FrontEndReport, ObjectPlan, PlaneRecord, StageTimings};
use crate::grasp::planner::settings::{PlannerSettings, density_scaled};
use crate::grasp::planner::{PlanError, PlanSegments};
use crate::math::{Point3, Vector3};
use crate::segment::plane::Plane;
use crate::segment::{Segmentation, segment, table_neighbourhood};
use std::path::Path;
use std::time::Instant;

/// The label transfer radius of [`PlanSegments::label_radius_m`] for these settings.
fn label_radius(settings: &PlannerSettings) -> f64 {
    let v = settings.filter.voxel_size_m;
    if v.is_finite() && v > 0.0 {
        v * 3f64.sqrt()
    } else {
        settings.segment.max_edge_m / 2.0
    }
}

/// The front end shared by the planners: stages 1-2 with their times.
pub(super) struct FrontEnd {
    pub(super) cloud: PointCloud,
    kept: Vec<usize>,
    segmentation: Option<Segmentation>,
    pub(super) objects: Vec<Vec<Point3>>,
    pub(super) timings: StageTimings,
    pub(super) report: FrontEndReport,
}

impl FrontEnd {
    /// The table plane (when found or given) and the unit up direction (+z without a
    /// segmentation or a usable up).
    pub(super) fn table_and_up(&self) -> (Option<Plane>, Vector3) {
        let (table, up) = match &self.segmentation {
            Some(seg) => (seg.table, seg.up),
            None => (None, Vector3::z()),
        };
        (table, up.try_normalize(1e-12).unwrap_or_else(Vector3::z))
    }

    /// What was segmented, with the objects in the order `order` (`order[k]`: the front end's
    /// object that became the plan's object k).
    pub(super) fn into_segments(self, order: &[usize], settings: &PlannerSettings) -> PlanSegments {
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

pub(super) fn ms_since(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// What both planners do first: the inputs checked, then stages 1 and 2 and the objects' points.
pub(super) fn front_end(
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

pub(super) fn record(p: &Plane) -> PlaneRecord {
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
pub(super) fn object_order(objects: &[ObjectPlan], viewpoint: Option<Point3>) -> Vec<usize> {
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
pub(super) fn apply_order(objects: Vec<ObjectPlan>, order: &[usize]) -> Vec<ObjectPlan> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::planner::{GraspPlanner, PaperPlanner};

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
}
