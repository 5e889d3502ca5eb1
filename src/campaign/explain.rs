//! One trial re-created for explaining it ([`TrialRunner::explain`], `graspsim explain`): the
//! trial run again as the campaign ran it (same scene, seeds, sensing and planner, so the same
//! cloud and plan), and beside its record everything that decided it: the object's optimal grasp
//! and the judge's verdict broken down, the object's points in the cloud by sensor, and for the
//! paper's planner stage 3 step by step ([`crate::grasp::points::PointsTrace`]).

use crate::campaign::CampaignError;
use crate::campaign::judge::{Judgement, OptimalAxis, OptimalGrasp, judge, judge_best};
use crate::campaign::record::TrialRecord;
use crate::campaign::spec::TrialSpec;
use crate::campaign::trial_runner::{TrialRunner, match_object};
use crate::cloud::point_cloud::PointSource;
use crate::grasp::plan::GraspPlan;
use crate::grasp::planner::PaperPlanner;
use crate::grasp::points::PointsTrace;
use crate::math::{Iso3, Point3};
use crate::sensor::Modality;

/// What decided one trial (cloud frame: the world's for laser and fused clouds, the stereo
/// cloud's calibrated frame for stereo; metres).
#[derive(Debug, Clone)]
pub(crate) struct TrialExplanation {
    /// The trial.
    pub spec: TrialSpec,
    /// Its record as re-created now.
    pub record: TrialRecord,
    /// The plan, or why there is none (a planner's error message).
    pub plan: Result<GraspPlan, String>,
    /// Index of the target object in `plan.objects`, when the segmentation found it.
    pub object: Option<usize>,
    /// The object's optimal grasp in the judged frame (its range and tolerances).
    pub optimal: OptimalGrasp,
    /// The judge's verdict on the planned points, when there are any.
    pub judgement: Option<Judgement>,
    /// The target object's points (input points of its segment), with their sensor.
    pub object_points: Vec<(Point3, PointSource)>,
    /// Every point of the cloud with its sensor (an even subsample beyond [`MAX_CLOUD_POINTS`]).
    pub cloud_points: Vec<(Point3, PointSource)>,
    /// Stage 3 of the target object step by step (the paper's planner and its variants only).
    pub trace: Option<PointsTrace>,
}

/// At most this many cloud points are kept for the picture.
pub(crate) const MAX_CLOUD_POINTS: usize = 200_000;

impl TrialRunner<'_> {
    /// Re-creates `spec` (one trial of the campaign this runner was made for) and what decided it:
    /// see [`TrialExplanation`]. The record is made as the campaign runner makes a row
    /// ([`TrialRunner::run`] with MuJoCo's warnings counted, sanitised; a robot trial runs the
    /// robot again).
    ///
    /// # Errors
    /// [`CampaignError`]: the trial's harness failed (scene, sensing, a built-in planner).
    pub(crate) fn explain(&self, spec: &TrialSpec) -> Result<TrialExplanation, CampaignError> {
        let record = crate::campaign::runner::run_one(spec, &|s| self.run(s));
        // The scene's cache as the run above left it (made anew if that was its last trial:
        // sensing and planning are deterministic, so it holds the same clouds and plans).
        let cache = self.cache(spec, false)?;
        let compiled = self.scene(&cache, spec)?;
        let sensed = self.sensed(&cache, spec, &compiled)?;
        let plan = match self.plan_or_error(&cache, spec, &sensed) {
            Ok(p) => Ok((*p).clone()),
            Err(CampaignError::PlannerFailed { detail, .. }) => Err(detail),
            Err(e) => return Err(e),
        };
        let target = compiled
            .scene
            .object(&spec.object)
            .ok_or_else(|| CampaignError::NoObject {
                scene: spec.scene_name.clone(),
                object: spec.object.clone(),
            })?;
        let frame = match spec.modality {
            Modality::Stereo => sensed.acquisition.cloud_frame_error,
            Modality::Laser | Modality::Both => Iso3::identity(),
        };
        // Every equally good optimal grasp (a square box has two); the one shown is the one the
        // trial's judgement used (the first when no object was matched).
        let optimals = self.optimal_grasps(&compiled, target, &spec.object, &frame)?;
        let mut optimal = *optimals.first().ok_or_else(|| CampaignError::NoOptimalGrasp {
            scene: compiled.scene.name.clone(),
            object: spec.object.clone(),
        })?;
        let cloud = &sensed.cloud;
        let source = |i: usize| {
            cloud
                .sources
                .as_ref()
                .and_then(|s| s.get(i).copied())
                .unwrap_or(PointSource::Unknown)
        };
        let stride = cloud.points.len().div_ceil(MAX_CLOUD_POINTS).max(1);
        let cloud_points = (0..cloud.points.len())
            .step_by(stride)
            .map(|i| (cloud.points[i], source(i)))
            .collect();
        let mut object = None;
        let mut judgement = None;
        let mut object_points = Vec::new();
        let mut trace = None;
        if let Ok(plan) = &plan {
            object = match_object(&plan.objects, &compiled.scene, &spec.object)
                .and_then(|o| plan.objects.iter().position(|p| std::ptr::eq(p, o)));
            if let Some(k) = object {
                let g = &plan.objects[k].grasp;
                judgement = judge_best(&g.p1, &g.p2, &optimals);
                if let Some(j) = judgement
                    && let Some(o) = optimals.iter().find(|o| judge(&g.p1, &g.p2, o) == j)
                {
                    optimal = *o;
                }
            }
            if let Some(Ok((builtin, settings))) = self.builtin_settings(spec)
                && let Some(k) = object
            {
                let gripper = &self.gripper_of(spec)?;
                let (segments, traced) = if builtin == "paper" {
                    match PaperPlanner::new(settings).plan_traced(cloud, gripper) {
                        Ok((p, segments, traces)) => (segments, Some((p, traces))),
                        Err(_) => (None, None),
                    }
                } else {
                    let segments = crate::grasp::planner::planner_by_name(&builtin, settings)
                        .and_then(|p| p.plan_with_segments(cloud, gripper).ok())
                        .and_then(|(_, s)| s);
                    (segments, None)
                };
                if let Some(indices) = segments.as_ref().and_then(|s| s.objects.get(k).map(|o| (s, o))) {
                    let (segments, indices) = indices;
                    object_points = indices
                        .iter()
                        .filter_map(|&i| segments.kept.get(i).copied())
                        .filter_map(|i| cloud.points.get(i).map(|p| (*p, source(i))))
                        .collect();
                }
                // The traced plan is the campaign's plan (the trace is computed beside it); only
                // then does the trace explain this trial's points.
                if let Some((traced_plan, traces)) = traced
                    && traced_plan.objects == plan.objects
                {
                    trace = traces.into_iter().nth(k).flatten();
                }
            }
        }
        Ok(TrialExplanation {
            spec: spec.clone(),
            record,
            plan,
            object,
            optimal,
            judgement,
            object_points,
            cloud_points,
            trace,
        })
    }
}

/// The optimal axis of `optimal` as a unit vector, when it is one line (a box); `None` for a body
/// of revolution (every line through its axis).
pub(crate) fn fixed_axis(optimal: &OptimalGrasp) -> Option<crate::math::Vector3> {
    match optimal.axis_kind {
        OptimalAxis::Fixed(a) => a.try_normalize(1e-12),
        OptimalAxis::AnyHorizontalThroughAxis { .. } => None,
    }
}
