//! Campaign files (`scenes/*.toml`) and their expansion into a stable, ordered list of trials.
//!
//! ```toml
//! name = "paper"
//! seed = 2009
//! description = "..."
//! scenes = ["paper/s01.toml", "paper/s02.toml"]   # relative to the campaign file
//!
//! [points]          # Table 2: grasp points judged against each object's optimal grasp
//! modalities = ["laser", "stereo", "both"]
//! planners = ["paper", "centroid_axis"]
//! repetitions = 1
//!
//! [robot]           # Table 3: lift-and-hold on the robot
//! modalities = ["both"]
//! planners = ["paper", "centroid_axis"]
//!
//! [random]          # optional: seeded random placements
//! objects = ["Dextro", "Yippi"]
//! placements_per_object = 25
//! neighbours = 1
//!
//! [notes]           # optional: why the simulation differs from the paper, per object
//! Yippi = "strongly curved surface"
//!
//! [planners.centroid_py]   # optional: an external planner (docs/planner-protocol.md), used by
//! command = ["python3", "../examples/planners/centroid.py"]   # name in `planners = [...]`
//! timeout_s = 30           # seconds per reply (default 30)
//! env = { CENTROID_MIN_POINTS = "30" }   # extra environment (default none)
//! ```
//!
//! A relative argument of an external planner's `command` that contains a `/` or names a file
//! beside the campaign file is resolved against the campaign file's folder (see
//! [`CampaignSpec::external_planners`]); other arguments are passed as written.
//!
//! Every object of an explicit scene file is a target (one trial per object); a random scene has
//! one target and `neighbours` other objects beside it.

mod expansion;
mod file;

pub use crate::sensor::Modality;
pub use expansion::{SceneRef, TrialKind, TrialSpec, expand, expand_checked};
pub(crate) use file::NOTES_OVERALL;
pub use file::{
    CampaignSpec, JudgeSpec, MAX_TRIALS, OverrideTexts, PAPER_YAW_DEG, PlannerDef, PlannerVariant,
    RandomSpec, SectionSpec, SensitivityParameter, SensitivitySpec,
};
