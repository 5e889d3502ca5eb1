//! Helpers shared by integration tests (each test binary that needs them declares `mod common;`,
//! and compiles this folder on its own: an item one binary leaves unused is allowed to be dead).
//! `cli` runs the graspsim binary (a child process with a time limit) and reads its output,
//! `results` reads results folders; both need the `sim` feature (the binary, the csv reader).

#[cfg(feature = "sim")]
pub mod cli;
#[cfg(feature = "sim")]
pub mod results;

use graspsim::cloud::PointCloud;
use std::path::{Path, PathBuf};

/// The planner's steps as Table 1 of the paper times them: the keys of a plan's `timings_ms`
/// and of summary.json's `table1`.
#[allow(dead_code)] // Not every test binary that declares `mod common;` checks timings.
pub const TABLE1_STEPS: [&str; 7] = [
    "filter",
    "smooth",
    "mesh",
    "segmentation",
    "grasp_points",
    "grasp_angle",
    "overall",
];

/// The repository's root (the crate's manifest folder): where `scenes/`, `models/`, `results/`
/// and `tests/data/` are.
#[allow(dead_code)] // Not every test binary that declares `mod common;` reads repository files.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Copies the folder `from` into `to` (created if needed), subfolders included.
#[allow(dead_code)] // Not every test binary that declares `mod common;` copies folders.
pub fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let path = entry.unwrap().path();
        let target = to.join(path.file_name().unwrap());
        if path.is_dir() {
            copy_tree(&path, &target);
        } else {
            std::fs::copy(&path, &target).unwrap();
        }
    }
}

/// A file of the real test data in `tests/data/real/` (see its README for origin and licence).
/// Missing data fails the test that asked for it: the repository ships every file its tests read.
#[allow(dead_code)] // Not every test binary that declares `mod common;` reads real data.
pub fn real_data(relative: &str) -> PathBuf {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/real")
        .join(relative);
    assert!(
        path.exists(),
        "{} is missing: the repository ships its test data in tests/data/real",
        path.display()
    );
    path
}

/// The real haf_grasping table scene with several objects (robot frame, table near z = 0), read
/// with its non-finite points dropped.
#[allow(dead_code)] // Not every test binary that declares `mod common;` reads it.
pub fn real_table_cloud() -> PointCloud {
    let path = real_data("haf_grasping/table1_mult_obj_rcs_1428580506606673.pcd");
    graspsim::io::read_cloud_with(
        &path,
        &graspsim::io::ReadOptions {
            drop_non_finite: true,
        },
    )
    .expect("the real haf_grasping cloud in tests/data/real")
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
