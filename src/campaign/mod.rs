//! Campaigns: a campaign file ([`spec`]) expands into trials with stable seeds ([`seed`]); the
//! [`runner`] runs them in parallel, ordered and resumable, into `trials.csv` ([`record`]);
//! `judge` compares grasp points with an object's optimal grasp (Table 2).
//!
//! The per-trial work (scene, sensing, planning, execution) is a closure passed to
//! [`run_campaign`], so this module never touches MuJoCo or the planner.
//!
//! # Examples
//!
//! A campaign file expands into trials without running anything (here with the scene files
//! answered by a closure; [`expand_checked`] reads them against the models instead):
//!
//! ```
//! use graspsim::campaign::{CampaignSpec, Modality, TrialKind, expand};
//! use std::path::Path;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let text = r#"
//!     name = "small"
//!     seed = 5
//!     scenes = ["paper/s01.toml", "paper/s02.toml"]   # relative to the campaign file
//!     [points]
//!     modalities = ["laser", "both"]
//!     planners = ["paper", "centroid_axis"]
//!     [robot]
//!     modalities = ["both"]
//! "#;
//! let path = Path::new("scenes/small.toml");
//! let spec = CampaignSpec::from_toml_str(path, text)?;
//! let objects = |_: &Path| Ok(vec!["Dextro".to_string(), "Yippi".to_string()]);
//! let trials = expand(&spec, path, &objects)?;
//! // 2 scenes x 2 objects x (2 modalities x 2 planners + 1 robot trial with planner `paper`).
//! assert_eq!(trials.len(), 2 * 2 * (2 * 2 + 1));
//! assert_eq!((trials[0].kind, trials[0].modality, trials[0].planner.as_str()),
//!            (TrialKind::GraspPoints, Modality::Laser, "paper"));
//! assert_eq!(trials.last().map(|t| t.kind), Some(TrialKind::Robot));
//! assert!(trials.iter().enumerate().all(|(i, t)| t.trial == i)); // numbered in order
//! # Ok(())
//! # }
//! ```
//!
//! Trials as a campaign runs them ([`trial_runner::TrialRunner::run`]: compile the scene,
//! sense, plan, judge the grasp points, and for a robot trial approach, close, lift 10 cm and
//! hold 5 s in MuJoCo). Scene s01 of the paper with the laser, headless; the runner senses and
//! plans each (scene, modality) once for all its trials.
//!
//! ```
//! use graspsim::campaign::trial_runner::TrialRunner;
//! use graspsim::campaign::{CampaignSpec, TrialKind, expand_checked};
//! use graspsim::exec::Outcome;
//! use graspsim::world::Models;
//! use std::path::Path;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let models = Models::load_default()?;
//! // Scene paths are relative to the campaign file's folder: here `scenes/`.
//! let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/one_scene.toml");
//! let text = r#"
//!     name = "one_scene"
//!     seed = 2009
//!     scenes = ["paper/s01.toml"]
//!     [points]
//!     modalities = ["laser"]
//!     [robot]
//!     modalities = ["laser"]
//! "#;
//! let spec = CampaignSpec::from_toml_str(&path, text)?;
//! let trials = expand_checked(&spec, &path, &models)?;
//! assert_eq!(trials.len(), 4); // (grasp points, robot) x (Dextro, Yippi)
//!
//! let runner = TrialRunner::new(&models, &trials);
//! let points = runner.run(&trials[0]); // a row of trials.csv; never panics
//! assert_eq!((points.kind, points.object.as_str()), (TrialKind::GraspPoints, "Dextro"));
//! assert!(points.points_ok, "{points:?}"); // on Dextro's optimal grasp (Table 2)
//! // Across the 24 mm thin box (metres).
//! assert!((points.width_m.unwrap() - 0.024).abs() < 0.01, "{:?}", points.width_m);
//!
//! let robot = runner.run(&trials[2]);
//! assert_eq!((robot.kind, robot.object.as_str()), (TrialKind::Robot, "Dextro"));
//! assert_eq!(robot.outcome, Outcome::Success, "{}", robot.detail); // lifted and held (Table 3)
//! assert!(robot.lift_height_m.unwrap() > 0.09);
//! # Ok(())
//! # }
//! ```

pub(crate) mod error;
pub(crate) mod explain;
pub mod fingerprint;
pub mod grippers;
pub(crate) mod judge;
pub mod record;
pub mod runner;
pub mod seed;
pub mod shard;
pub mod spec;
mod trial_figures;
pub mod trial_runner;

pub use error::CampaignError;
pub use record::{TrialIdentity, TrialRecord};

pub use runner::{RunOptions, run_campaign, trials_path};
pub use shard::Shard;

pub use spec::{
    CampaignSpec, JudgeSpec, MAX_TRIALS, Modality, OverrideTexts, PlannerDef, PlannerVariant, RandomSpec,
    SceneRef, SectionSpec, SensitivityParameter, SensitivitySpec, TrialKind, TrialSpec, expand,
    expand_checked,
};
