//! The subcommands' work: thin wrappers that read files, call the library and write results.
//!
//! One file per subcommand family; `main.rs` parses the arguments and calls these.

mod campaign;
mod explain;
mod object;
mod plan;
mod reach;
mod scan;
mod segscore;

pub use campaign::{CampaignArgs, baseline, campaign, check, merge, report, trial_timeout};
pub use explain::{ExplainArgs, explain};
pub use object::{object_import, object_show};
pub use plan::plan;
pub use reach::reach;
pub use scan::{scan, scene};
pub use segscore::{SegscoreArgs, segscore};
