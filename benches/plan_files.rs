//! The planner on cloud files, in one process and warm, as the Open3D side of the peer benchmark
//! (benches/open3d_peer.py) times its steps: `cargo bench --bench plan_files -- CLOUD...`.
//!
//! Per file: the cloud is read once (not timed, non-finite points dropped as `graspsim plan`
//! does), the default paper planner runs once to warm up and then `RUNS` times (environment,
//! default 5) on rayon's default pool (all cores unless `RAYON_NUM_THREADS` is set). One JSON
//! object per file goes to stdout: the median of each Table 1 stage and of `overall`
//! (milliseconds, the planner's own `timings_ms`), the fastest run of the main stages (`best`, less
//! sensitive to other load on the machine), the number of objects, points and threads.
//! Without files it plans the real haf_grasping table scene from ../shared/data when present.

use std::path::PathBuf;

use graspsim::grasp::GripperSpec;
use graspsim::grasp::planner::{GraspPlanner, PaperPlanner};
use graspsim::io::{ReadOptions, read_cloud_with};

const DEFAULT_CLOUD: &str = "../shared/data/real/haf_grasping/table1_mult_obj_rcs_1428580506606673.pcd";

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() {
    graspsim::heap::keep_freed_memory();
    let runs: usize = match std::env::var("RUNS") {
        Ok(s) => s.parse().ok().filter(|&n| n > 0).unwrap_or_else(|| {
            eprintln!("plan_files: RUNS: expected a positive integer, found `{s}`");
            std::process::exit(2)
        }),
        Err(_) => 5,
    };
    // cargo bench passes `--bench` to harness-less benches; anything starting with `-` is skipped.
    let mut files: Vec<PathBuf> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .map(PathBuf::from)
        .collect();
    if files.is_empty() {
        let default = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(DEFAULT_CLOUD);
        if !default.exists() {
            eprintln!(
                "plan_files: no cloud files given and {} not found",
                default.display()
            );
            return;
        }
        files.push(default);
    }
    let gripper_path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/gripper.toml");
    let gripper = GripperSpec::load(&gripper_path).unwrap_or_else(|e| {
        eprintln!("plan_files: {e}");
        std::process::exit(1)
    });
    let planner = PaperPlanner::default();
    let options = ReadOptions {
        drop_non_finite: true,
    };
    for file in &files {
        let cloud = match read_cloud_with(file, &options) {
            Ok(c) => c,
            Err(e) => {
                eprintln!("plan_files: {e}");
                std::process::exit(1)
            }
        };
        let plan_once = || {
            planner.plan(&cloud, &gripper).unwrap_or_else(|e| {
                eprintln!("plan_files: planning on {}: {e}", file.display());
                std::process::exit(1)
            })
        };
        let warm = plan_once();
        let plans: Vec<_> = (0..runs).map(|_| plan_once()).collect();
        let stage = |f: fn(&graspsim::grasp::StageTimings) -> f64| {
            median(plans.iter().map(|p| f(&p.timings_ms)).collect())
        };
        let best = |f: fn(&graspsim::grasp::StageTimings) -> f64| {
            plans
                .iter()
                .map(|p| f(&p.timings_ms))
                .fold(f64::INFINITY, f64::min)
        };
        let row = serde_json::json!({
            "cloud": file.display().to_string(),
            "points": cloud.points.len(),
            "objects": warm.objects.len(),
            "threads": rayon::current_num_threads(),
            "runs": runs,
            "filter": stage(|t| t.filter),
            "smooth": stage(|t| t.smooth),
            "mesh": stage(|t| t.mesh),
            "segmentation": stage(|t| t.segmentation),
            "grasp_points": stage(|t| t.grasp_points),
            "grasp_angle": stage(|t| t.grasp_angle),
            "overall": stage(|t| t.overall),
            "best": {
                "filter": best(|t| t.filter),
                "smooth": best(|t| t.smooth),
                "grasp_points": best(|t| t.grasp_points),
                "overall": best(|t| t.overall),
            },
        });
        println!("{row}");
    }
}
