//! Peak memory of the paper planner at 1M points (target ≤ 300 MB): generates
//! `synthetic_table_scene(1_000_000, 1)`, plans it once on one thread and prints the process's
//! peak resident set (VmHWM from /proc/self/status, Linux) before and after planning.
//!
//! `cargo bench --bench planner_memory` (a plain `main`, no criterion).

use graspsim::cloud::synthetic::synthetic_table_scene;
use graspsim::grasp::GripperSpec;
use graspsim::grasp::planner::{GraspPlanner, PaperPlanner};

/// A field of /proc/self/status in MB, when readable.
fn status_mb(field: &str) -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = text.lines().find(|l| l.starts_with(field))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn main() {
    // `cargo bench` passes `--bench`; nothing to parse.
    let n = 1_000_000;
    let (cloud, _) = synthetic_table_scene(n, 1);
    let before = status_mb("VmHWM:");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    let plan = pool
        .install(|| PaperPlanner::default().plan(&cloud, &GripperSpec::default_hand()))
        .expect("plans");
    let after = status_mb("VmHWM:");
    let fmt = |v: Option<f64>| {
        v.map(|m| format!("{m:.1} MB"))
            .unwrap_or_else(|| "unknown".into())
    };
    println!(
        "planner_memory: {n} points, {} objects, overall {:.1} ms; peak RSS after generating the cloud {}, \
         after planning {} (target <= 300 MB)",
        plan.objects.len(),
        plan.timings_ms.overall,
        fmt(before),
        fmt(after)
    );
}
