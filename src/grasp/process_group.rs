//! External planner processes in process groups of their own, killed as a group.
//!
//! A planner may start children of its own (a shell script running `python3`, a server forking
//! workers). Each planner process is started as the leader of a new process group
//! (`setpgid(0, 0)` in the child, through `CommandExt::process_group(0)`), so graspsim can end
//! the planner and everything it started with one `kill(-pgid, SIGKILL)`: on a timeout, before
//! a restart after any failure, when the planner is dropped, and when graspsim itself exits or
//! is ended by SIGINT, SIGTERM or SIGHUP ([`kill_all`], called by the binary). SIGKILL cannot be
//! caught or ignored, so a planner that ignores SIGTERM ends as well.
//!
//! The live groups are kept in a fixed table of atomics ([`MAX_GROUPS`] slots), which a signal
//! handler may read (no lock, no allocation).

use std::process::{Child, Command};
use std::sync::atomic::{AtomicI32, Ordering};

/// How many planner process groups are tracked at once: each planning thread of each external
/// planner holds at most one process (threads are capped at 256), so 1024 leaves room for four
/// external planners in one campaign; a group beyond it is still killed by its own handle.
pub(crate) const MAX_GROUPS: usize = 1024;

/// The process group ids of the live planner processes (0: a free slot).
static GROUPS: [AtomicI32; MAX_GROUPS] = [const { AtomicI32::new(0) }; MAX_GROUPS];

/// A child process leading its own process group, registered for [`kill_all`]; killing or
/// dropping it kills the whole group.
#[derive(Debug)]
pub(crate) struct GroupChild {
    /// The child (its pid is the group's id).
    pub child: Child,
    /// Its slot in the table of live groups, if one was free.
    slot: Option<usize>,
}

/// Starts `cmd` as the leader of a new process group.
///
/// # Errors
/// The error of `Command::spawn`.
pub(crate) fn spawn_in_group(cmd: &mut Command) -> std::io::Result<GroupChild> {
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        cmd.process_group(0);
    }
    let child = cmd.spawn()?;
    let pgid = i32::try_from(child.id()).unwrap_or(0);
    let slot = (pgid > 0)
        .then(|| {
            GROUPS.iter().position(|s| {
                s.compare_exchange(0, pgid, Ordering::SeqCst, Ordering::SeqCst)
                    .is_ok()
            })
        })
        .flatten();
    Ok(GroupChild { child, slot })
}

impl GroupChild {
    /// Kills the group (SIGKILL to every process in it) and reaps the leader. Idempotent.
    pub(crate) fn kill(&mut self) {
        kill_group(self.child.id());
        let _ = self.child.kill();
        let _ = self.child.wait();
        if let Some(slot) = self.slot.take() {
            GROUPS[slot].store(0, Ordering::SeqCst);
        }
    }
}

impl Drop for GroupChild {
    fn drop(&mut self) {
        self.kill();
    }
}

/// SIGKILL to the process group `pgid` (nothing on platforms without process groups).
fn kill_group(pgid: u32) {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    if let Ok(pgid) = i32::try_from(pgid)
        && pgid > 1
    {
        // SAFETY: kill(2) with a negative pid signals that process group; no memory is touched.
        unsafe {
            libc::kill(-pgid, libc::SIGKILL);
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    let _ = pgid;
}

/// Kills every live planner process group. Async-signal-safe (atomics and `kill(2)` only), so a
/// signal handler may call it; the binary calls it on exit and on SIGINT, SIGTERM and SIGHUP.
pub fn kill_all() {
    for slot in &GROUPS {
        let pgid = slot.swap(0, Ordering::SeqCst);
        if pgid > 0 {
            kill_group(pgid as u32);
        }
    }
}

#[cfg(all(test, target_os = "linux", target_env = "gnu"))]
mod tests {
    use super::*;

    fn alive(pid: i32) -> bool {
        // SAFETY: signal 0 only checks that the process exists.
        unsafe { libc::kill(pid, 0) == 0 }
    }

    #[test]
    fn a_group_is_killed_with_its_children_even_when_they_ignore_sigterm() {
        let dir = tempfile::tempdir().unwrap();
        let pid_file = dir.path().join("child.pid");
        let script = format!("trap '' TERM; sleep 300 & echo $! > {}; wait", pid_file.display());
        let mut g = spawn_in_group(Command::new("sh").args(["-c", &script])).unwrap();
        let until = std::time::Instant::now() + std::time::Duration::from_secs(10);
        let grandchild = loop {
            if let Some(pid) = std::fs::read_to_string(&pid_file)
                .ok()
                .and_then(|t| t.trim().parse::<i32>().ok())
            {
                break pid;
            }
            assert!(
                std::time::Instant::now() < until,
                "the script did not start its child"
            );
            std::thread::sleep(std::time::Duration::from_millis(10));
        };
        assert!(alive(grandchild));
        g.kill();
        let until = std::time::Instant::now() + std::time::Duration::from_secs(5);
        while alive(grandchild) && std::time::Instant::now() < until {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        assert!(
            !alive(grandchild),
            "the planner's child {grandchild} outlived its group"
        );
    }
}
