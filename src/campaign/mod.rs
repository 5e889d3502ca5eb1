//! Campaigns: a campaign file ([`spec`]) expands into trials with stable seeds ([`seed`]); the
//! [`runner`] runs them in parallel, ordered and resumable, into `trials.csv` ([`record`]);
//! `judge` compares grasp points with an object's optimal grasp (Table 2).
//!
//! The per-trial work (scene, sensing, planning, execution) is a closure passed to
//! [`run_campaign`], so this module never touches MuJoCo or the planner.

pub(crate) mod judge;
pub mod record;
pub mod runner;
pub mod seed;
pub mod spec;
mod trial_figures;
pub mod trial_runner;

pub use record::{TrialIdentity, TrialRecord};

pub use runner::{RunOptions, run_campaign, trials_path};

pub use spec::{
    CampaignSpec, JudgeSpec, MAX_TRIALS, Modality, OverrideTexts, RandomSpec, SceneRef, SectionSpec,
    SensitivityParameter, SensitivitySpec, TrialKind, TrialSpec, expand, expand_checked,
};
