//! The subcommands' work: thin wrappers that read files, call the library and write results.
//!
//! One file per subcommand family; `main.rs` parses the arguments and calls these.

mod campaign;
mod explain;
mod gripper;
mod object;
mod plan;
mod reach;
mod scan;
mod segscore;

pub use campaign::{CampaignArgs, baseline, campaign, check, merge, report, trial_timeout};
pub use explain::{ExplainArgs, explain};
pub use gripper::{gripper_show, load_gripper};
pub use object::{object_import, object_show};
pub use plan::plan;
pub use reach::reach;
pub use scan::{scan, scene};
pub use segscore::{SegscoreArgs, segscore};

/// Writes `text` to standard output and flushes it.
///
/// A closed pipe (`graspsim check … | head -1`) ends the process the way the SIGPIPE convention
/// says (killed by SIGPIPE, which shells report as 141), as `cat` or `grep` do; graspsim itself
/// ignores SIGPIPE (Rust's default) so that a planner process that dies surfaces as an error of
/// that planner, so the signal is raised here. Any other failure (`/dev/full`: no space left) is
/// an error naming standard output (exit 2).
///
/// # Errors
/// Any write or flush failure but a closed pipe.
pub fn stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => die_of_sigpipe(),
        Err(e) => Err(anyhow::Error::new(e).context("writing to standard output")),
    }
}

/// Ends the process by SIGPIPE (its default action restored first).
fn die_of_sigpipe() -> ! {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: restoring a signal's default action and raising it; no handler runs.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        libc::raise(libc::SIGPIPE);
    }
    std::process::exit(141)
}
