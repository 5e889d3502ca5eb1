//! Helpers shared by integration tests (each test binary that needs them declares `mod common;`).

use graspsim::cloud::PointCloud;
use std::path::{Path, PathBuf};

/// The real haf_grasping table scene with several objects (robot frame, table near z = 0), read
/// with its non-finite points dropped. `shared/` lies beside the crate in the work tree and in CI's
/// clone; a scratch crate that builds these tests from elsewhere falls back to `/work/shared`.
#[allow(dead_code)] // Not every test binary that declares `mod common;` reads it.
pub fn real_table_cloud() -> PointCloud {
    let name = "data/real/haf_grasping/table1_mult_obj_rcs_1428580506606673.pcd";
    let beside = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared").join(name);
    let path = if beside.exists() {
        beside
    } else {
        PathBuf::from("/work/shared").join(name)
    };
    graspsim::io::read_cloud_with(
        &path,
        &graspsim::io::ReadOptions {
            drop_non_finite: true,
        },
    )
    .expect("the real haf_grasping cloud in ../shared/data")
}

/// Runs `cmd` (stdin closed, stdout and stderr captured) and returns its output, or `None` when it
/// still ran after `limit` (it is then killed and reaped). The pipes are drained while it runs, so
/// a child that writes more than a pipe holds cannot block on a full pipe and look like a hang.
#[allow(dead_code)] // Not every test binary that declares `mod common;` runs child processes.
pub fn output_within(
    cmd: &mut std::process::Command,
    limit: std::time::Duration,
) -> Option<std::process::Output> {
    use std::io::Read;
    use std::process::Stdio;
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starts");
    let drain = |mut pipe: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            let _ = pipe.read_to_end(&mut bytes);
            bytes
        })
    };
    let out = drain(Box::new(child.stdout.take().expect("piped")));
    let err = drain(Box::new(child.stderr.take().expect("piped")));
    let start = std::time::Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("waits") {
            break Some(status);
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let (stdout, stderr) = (out.join().expect("stdout"), err.join().expect("stderr"));
    status.map(|status| std::process::Output {
        status,
        stdout,
        stderr,
    })
}
