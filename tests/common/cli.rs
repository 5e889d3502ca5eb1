//! Running the graspsim binary from a test: always a child process killed after a time limit, so a
//! hang fails the test instead of blocking the suite; and reading what it printed.
#![allow(dead_code)] // Each test binary compiles this module and uses only some of it.

use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

/// The time limit of [`graspsim`]: longer than any one command of the suite needs on two shared
/// cores (the paper campaign: minutes), short enough that a hang ends the test.
pub const LIMIT: Duration = Duration::from_secs(900);

/// Runs the graspsim binary with `args` in `cwd`, `env` added to its environment, stdin closed;
/// killed after `limit`: `None` then.
pub fn graspsim_within(args: &[&str], cwd: &Path, env: &[(&str, &str)], limit: Duration) -> Option<Output> {
    super::output_within(
        Command::new(env!("CARGO_BIN_EXE_graspsim"))
            .args(args)
            .current_dir(cwd)
            .envs(env.iter().copied()),
        limit,
    )
}

/// [`graspsim_within`], failing the test when it had to be killed.
pub fn graspsim_limited(args: &[&str], cwd: &Path, env: &[(&str, &str)], limit: Duration) -> Output {
    graspsim_within(args, cwd, env, limit)
        .unwrap_or_else(|| panic!("graspsim {args:?} still running after {limit:?}"))
}

/// [`graspsim_limited`] with no extra environment and [`LIMIT`].
pub fn graspsim(args: &[&str], cwd: &Path) -> Output {
    graspsim_limited(args, cwd, &[], LIMIT)
}

/// `graspsim campaign --campaign CAMPAIGN --out OUT` plus `extra`, in `cwd` (see [`graspsim`]).
pub fn campaign(campaign: &Path, out: &Path, cwd: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "campaign",
        "--campaign",
        campaign.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    graspsim(&args, cwd)
}

/// What it printed on stdout (lossy UTF-8).
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// What it printed on stderr (lossy UTF-8).
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// stdout, then stderr: all it printed.
pub fn text(o: &Output) -> String {
    format!("{}{}", stdout(o), stderr(o))
}

/// Asserts success (exit 0), showing all it printed otherwise.
pub fn ok(o: &Output) {
    assert!(o.status.success(), "{}", text(o));
}

/// Asserts a clear refusal: exit 2, every one of `words` in stderr, no panic; returns stderr.
pub fn refused(o: &Output, words: &[&str]) -> String {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "{}{e}", stdout(o));
    for w in words {
        assert!(e.contains(w), "expected `{w}` in: {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
    e
}
