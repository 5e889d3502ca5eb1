//! Campaigns: a campaign file ([`spec`]) expands into trials with stable seeds ([`seed`]); the
//! [`runner`] runs them in parallel, ordered and resumable, into `trials.csv` ([`record`]);
//! [`judge`](mod@judge) compares grasp points with an object's optimal grasp (Table 2).
//!
//! The per-trial work (scene, sensing, planning, execution) is a closure passed to
//! [`run_campaign`], so this module never touches MuJoCo or the planner.

pub mod judge;
pub mod record;
pub mod runner;
pub mod seed;
pub mod spec;
pub mod trial_runner;

pub use judge::{JudgeError, JudgeTolerances, Judgement, OptimalAxis, OptimalGrasp, judge, try_judge};
pub use record::{TrialIdentity, TrialRecord, TrialsFile, grasp_points_outcome, read_trials};
pub use runner::{RunOptions, TRIALS_FILE, run_campaign, trials_path};
pub use spec::{
    CampaignSpec, JudgeSpec, MAX_TRIALS, Modality, OverrideTexts, RandomSpec, SceneRef, SectionSpec,
    SensitivityParameter, SensitivitySpec, TrialKind, TrialSpec, expand, expand_checked,
};
