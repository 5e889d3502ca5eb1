//! MuJoCo's messages, where users see them: warnings go to stderr and into the running trial's
//! record, errors end the process with graspsim's message and exit code 2, and nothing is ever
//! written to `MUJOCO_LOG.TXT`.
//!
//! [`install`] registers one log handler with MuJoCo (through mujoco-rs's
//! [`mujoco_rs::logging::set_log_handler`], which replaces MuJoCo's own handler and with it the
//! log file). A warning is printed as `MuJoCo warning: <text>` and kept in a per-thread list that
//! [`take_warnings`] empties: the campaign runner empties it before a trial and reads it after,
//! which counts the warnings MuJoCo gives on the trial's own thread (the `mj_warnings` column).
//!
//! MuJoCo must not continue after an error (its state is undefined once `mju_error` fires), and a
//! panic cannot cross its C frames, so an error cannot become a Rust `Err`: the handler prints
//! `graspsim: error: MuJoCo: <text>` and exits with code 2, the code of every other harness
//! error, instead of MuJoCo's exit code 1 and its log file. Model compile errors do not come this
//! way: MuJoCo returns those to [`crate::world::load_mjcf`], which gives an [`crate::Error`].

use mujoco_rs::wrappers::mj_logging::{MjLogMessage, MjtLogLevel};
use std::cell::RefCell;
use std::sync::Once;

static INSTALLED: Once = Once::new();

thread_local! {
    /// MuJoCo's warnings on this thread since the last [`take_warnings`].
    static WARNINGS: RefCell<Vec<String>> = const { RefCell::new(Vec::new()) };
}

/// Installs graspsim's MuJoCo message handler (once per process; later calls do nothing). Call
/// it before any thread uses MuJoCo: `main` does, and [`crate::world::load_mjcf`] does for
/// library users.
pub fn install() {
    INSTALLED.call_once(|| {
        // SAFETY: called once, before the first model is loaded on any thread (the `Once` makes
        // later callers wait); `handler` is thread-safe (thread-local state and stderr only).
        unsafe { mujoco_rs::logging::set_log_handler(handler) };
    });
}

/// The text of a message: `func: subject` and the body on one line.
fn text(message: &MjLogMessage) -> String {
    let mut parts = Vec::new();
    if let Some(f) = message.func().filter(|f| !f.is_empty()) {
        parts.push(format!("{f}:"));
    }
    parts.push(message.subject().to_string());
    if let Some(b) = message.body().filter(|b| !b.is_empty()) {
        parts.push(b.to_string());
    }
    crate::error::short_detail(&parts.join(" "))
}

fn handler(message: &MjLogMessage) {
    use std::io::Write as _;
    match message.level() {
        MjtLogLevel::mjLOG_ERROR => {
            // Written, not printed: a failed write to stderr must not panic inside MuJoCo's callback.
            let _ = writeln!(std::io::stderr(), "graspsim: error: MuJoCo: {}", text(message));
            std::process::exit(2);
        }
        MjtLogLevel::mjLOG_WARNING => {
            let text = text(message);
            let _ = writeln!(std::io::stderr(), "MuJoCo warning: {text}");
            WARNINGS.with(|w| w.borrow_mut().push(text));
        }
        // Info and debug messages (every topic is enabled by mujoco-rs) are not for users.
        _ => {}
    }
}

/// The MuJoCo warnings given on this thread since the last call, oldest first (the list is
/// emptied).
pub fn take_warnings() -> Vec<String> {
    WARNINGS.with(|w| std::mem::take(&mut *w.borrow_mut()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_warning_is_kept_for_this_thread_only() {
        install();
        let _ = take_warnings();
        mujoco_rs::wrappers::mj_logging::log_warning("test warning 17");
        let other = std::thread::spawn(take_warnings).join().unwrap();
        assert!(other.is_empty(), "{other:?}");
        let mine = take_warnings();
        assert_eq!(mine.len(), 1, "{mine:?}");
        assert!(mine[0].contains("test warning 17"), "{mine:?}");
        assert!(take_warnings().is_empty());
    }
}
