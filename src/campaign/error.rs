//! The campaign layer's error: a harness failure of one trial (its scene, its sensing, its
//! planner, its figures), naming the trial's scene, modality, repetition or planner.
//!
//! What happens *in* a trial is an [`crate::exec::Outcome`]; a `CampaignError` of a trial is
//! recorded as the outcome `crashed` with this message in `detail` (the campaign goes on). The
//! runner's caches keep each error, so it is `Clone`: the lower layers' errors are shared in an
//! [`Arc`].

use crate::exec::ExecError;
use crate::sensor::{Modality, SensorError};
use std::path::PathBuf;
use std::sync::Arc;

/// Why a trial's harness failed.
#[derive(Debug, Clone, thiserror::Error)]
pub enum CampaignError {
    /// The trial is not one of those the runner was made for.
    #[error(
        "trial {trial} (scene `{scene}`) not known to this runner: make the TrialRunner from the \
         same expanded trials"
    )]
    UnknownTrial {
        /// The trial's index.
        trial: usize,
        /// Its scene.
        scene: String,
    },
    /// The trial's scene could not be loaded, placed or compiled.
    #[error("scene `{scene}`: {source}")]
    Scene {
        /// The scene's name.
        scene: String,
        /// The loader's or compiler's error (file, field, expectation).
        #[source]
        source: Arc<crate::Error>,
    },
    /// The scene did not settle.
    #[error("{source}")]
    Settle {
        /// The settling error (it names the scene and what to check).
        #[source]
        source: ExecError,
    },
    /// The acquisition failed.
    #[error("sensing scene `{scene}` ({modality}, repetition {repetition}): {source}")]
    Sensing {
        /// The scene's name.
        scene: String,
        /// The modality.
        modality: Modality,
        /// The repetition.
        repetition: u32,
        /// The sensors' error.
        #[source]
        source: Arc<SensorError>,
    },
    /// The campaign names a planner that neither graspsim nor `[planners.NAME]` provides.
    #[error(
        "unknown planner `{planner}` (known: {known}): name a built-in planner or add [planners.{planner}]"
    )]
    UnknownPlanner {
        /// The name given.
        planner: String,
        /// The built-in names, comma-separated.
        known: String,
    },
    /// A planner variant's `settings` do not apply to its built-in planner's settings (checked
    /// when the campaign file is read; this is the same check at the trial).
    #[error(
        "planner variant `{planner}`: settings.{key}: expected {expected}; fix [planners.{planner}] settings"
    )]
    PlannerVariant {
        /// The variant's name.
        planner: String,
        /// The dotted settings key.
        key: String,
        /// What the key expects.
        expected: String,
    },
    /// A built-in planner rejected the cloud (a broken harness: planning failures of the scene
    /// are part of the plan, not errors).
    #[error("planner `{planner}`: {source}")]
    Planner {
        /// The planner's name.
        planner: String,
        /// The planner's error.
        #[source]
        source: Arc<crate::grasp::planner::PlanError>,
    },
    /// The trial's object is not in its scene.
    #[error(
        "scene {scene} has no object {object}: the trial's `object` must be one of the scene's instance names"
    )]
    NoObject {
        /// The scene's name.
        scene: String,
        /// The object asked for.
        object: String,
    },
    /// The object has no optimal grasp to judge against.
    #[error("no optimal grasp for {object} in scene {scene}: its object file needs an [optimal_grasp] table")]
    NoOptimalGrasp {
        /// The scene's name.
        scene: String,
        /// The object.
        object: String,
    },
    /// An external planner failed on the trial's cloud (in a trial that is the outcome
    /// `planner_error`; only the figures, which need a plan, report it as an error).
    #[error("planner `{planner}` failed: {detail}")]
    PlannerFailed {
        /// The planner's name.
        planner: String,
        /// Its failure, as the trial's `detail` records it.
        detail: String,
    },
    /// The trial's gripper (`[robot] grippers`) could not be read (checked when the campaign is
    /// expanded; this is the same read at the trial), or its scene not compiled with it.
    #[error("gripper `{gripper}`: {source}")]
    Gripper {
        /// The gripper's name.
        gripper: String,
        /// The loader's or compiler's error (file, field, expectation).
        #[source]
        source: Arc<crate::Error>,
    },
    /// A figure of the trial could not be drawn or written.
    #[error("figure {path}: {source}")]
    Figure {
        /// The figure file (or its directory).
        path: PathBuf,
        /// What went wrong (rendering, writing).
        #[source]
        source: Arc<crate::Error>,
    },
    /// The state a trial recorded does not fit the scene's model (a bug: report it).
    #[error("pre-lift state has {found} coordinates, the model {expected}")]
    StateSize {
        /// Coordinates recorded.
        found: usize,
        /// Coordinates of the model (`nq`).
        expected: usize,
    },
}

impl From<CampaignError> for crate::Error {
    fn from(e: CampaignError) -> Self {
        crate::Error::simulator(e)
    }
}
