//! The planner on cloud files, in one process and warm, as the Open3D side of the peer benchmark
//! (benches/open3d_peer.py) times its steps: `cargo bench --bench plan_files -- CLOUD...`.
//!
//! Per file: the cloud is read once (not timed, non-finite points dropped as `graspsim plan`
//! does), the default paper planner runs once to warm up and then `RUNS` times (environment,
//! default 5) on rayon's default pool (all cores unless `RAYON_NUM_THREADS` is set). One JSON
//! object per file goes to stdout: the median of each Table 1 stage and of `overall`
//! (milliseconds, the planner's own `timings_ms`), the fastest run of the main stages (`best`, less
//! sensitive to other load on the machine), the number of objects, points and threads.
//! `KEEP_AWAKE=1` plans with `workers.keep_awake` on (the pool's idle workers spin for the plan;
//! `KEEP_AWAKE_IDLE_US` sets `workers.idle_us`), for docs/performance.md ("Keeping workers awake").
//! Without files it plans the real haf_grasping table scene from ../shared/data when present.
//!
//! `cargo bench --bench plan_files -- rooms` plans instead the synthetic rooms of
//! tests/segmentation_rooms.rs (issue 16: the floor in view, a camera-frame cloud with a wall, far
//! patches, a 1 cm cloud), each beside the synthetic five-object table scene with as many finite
//! points (`synthetic_table_scene`, the paper-like scene the planner is tuned on), so the planner's
//! time on a room can be compared with its time on a table scene of the same size.

use std::path::PathBuf;

use graspsim::cloud::PointCloud;
use graspsim::cloud::synthetic::{
    RoomSettings, SyntheticObject, SyntheticSettings, SyntheticShape, five_objects, room_camera_cloud,
    synthetic_room_scan, synthetic_scene, synthetic_table_scene,
};
use graspsim::grasp::GripperSpec;
use graspsim::grasp::planner::{GraspPlanner, PaperPlanner, PlannerSettings};
use graspsim::io::{ReadOptions, read_cloud_with};
use graspsim::math::{Point3, Vector3};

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
    let rooms = std::env::args().skip(1).any(|a| a == "rooms");
    files.retain(|f| f.as_os_str() != "rooms");
    if files.is_empty() && !rooms {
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
    let gripper_path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/grippers/ottobock_calliper.toml");
    let gripper = GripperSpec::load(&gripper_path).unwrap_or_else(|e| {
        eprintln!("plan_files: {e}");
        std::process::exit(1)
    });
    let mut settings = PlannerSettings::default();
    settings.workers.keep_awake = std::env::var("KEEP_AWAKE").is_ok_and(|v| v == "1");
    if let Ok(v) = std::env::var("KEEP_AWAKE_IDLE_US") {
        settings.workers.idle_us = v.parse().unwrap_or_else(|_| {
            eprintln!("plan_files: KEEP_AWAKE_IDLE_US: expected microseconds, found `{v}`");
            std::process::exit(2)
        });
    }
    let planner = PaperPlanner::new(settings.clone());
    let options = ReadOptions {
        drop_non_finite: true,
    };
    let mut clouds: Vec<(String, PointCloud)> = Vec::new();
    for file in &files {
        match read_cloud_with(file, &options) {
            Ok(c) => clouds.push((file.display().to_string(), c)),
            Err(e) => {
                eprintln!("plan_files: {e}");
                std::process::exit(1)
            }
        }
    }
    if rooms {
        for (name, cloud) in room_clouds() {
            let finite = cloud
                .points
                .iter()
                .filter(|p| p.coords.iter().all(|v| v.is_finite()))
                .count();
            let (reference, _) = synthetic_table_scene(finite, 1);
            clouds.push((name.clone(), cloud));
            clouds.push((format!("table scene, {finite} points (for {name})"), reference));
        }
    }
    for (file, cloud) in &clouds {
        let plan_once = || {
            planner.plan(cloud, &gripper).unwrap_or_else(|e| {
                eprintln!("plan_files: planning on {file}: {e}");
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
            "cloud": file,
            "keep_awake": settings.workers.keep_awake,
            "idle_us": settings.workers.idle_us,
            "points": cloud.points.len(),
            "objects": warm.objects.len(),
            "warnings": warm.front_end.warnings,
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

/// The synthetic rooms of tests/segmentation_rooms.rs (the same settings and seeds).
fn room_clouds() -> Vec<(String, PointCloud)> {
    let cyl = |name: &str, r: f64, hh: f64, x: f64, y: f64| {
        SyntheticObject::standing(
            name,
            SyntheticShape::Cylinder {
                radius: r,
                half_height: hh,
            },
            x,
            y,
            0.0,
        )
    };
    let boxed = |name: &str, h: Vector3, x: f64, y: f64, yaw: f64| {
        SyntheticObject::standing(name, SyntheticShape::Box { half_extents: h }, x, y, yaw)
    };
    let floor = RoomSettings {
        viewpoint: Point3::new(0.0, -1.0, 0.9),
        target: Point3::origin(),
        fov_rad: [1.4, 1.1],
        width: 500,
        height: 400,
        ..Default::default()
    };
    let wall = RoomSettings {
        viewpoint: Point3::new(0.0, -0.9, 0.55),
        target: Point3::new(0.0, 0.1, 0.0),
        table_half_extents: [0.6, 0.4],
        wall_y: Some(0.42),
        ..Default::default()
    };
    let mut patches = vec![(Point3::new(0.1, 1.9, 0.0), 0.2)];
    for k in 0..6 {
        let k = k as f64;
        patches.push((
            Point3::new(-0.5 + 0.2 * k, 1.1 + 0.1 * k, 0.05 + 0.02 * (k % 3.0)),
            0.08,
        ));
    }
    let far = RoomSettings {
        viewpoint: Point3::new(0.0, -0.9, 0.6),
        target: Point3::new(0.0, 0.1, 0.0),
        table_half_extents: [0.5, 0.35],
        floor_z: None,
        patches,
        ..Default::default()
    };
    let wall_objects = vec![
        cyl("mug", 0.04, 0.05, 0.08, 0.1),
        boxed("box", Vector3::new(0.04, 0.03, 0.06), -0.2, -0.05, 0.4),
    ];
    let far_objects = vec![
        cyl("can", 0.035, 0.06, 0.1, 0.0),
        boxed("carton", Vector3::new(0.05, 0.03, 0.08), -0.15, 0.1, -0.3),
    ];
    let coarse = SyntheticSettings {
        outlier_fraction: 0.0,
        ..Default::default()
    };
    vec![
        (
            "room: floor in view, 200k".to_string(),
            synthetic_room_scan(&five_objects(3), &floor, 3),
        ),
        (
            "room: wall behind, camera frame".to_string(),
            room_camera_cloud(&synthetic_room_scan(&wall_objects, &wall, 5), &wall, false),
        ),
        (
            "room: far patches, camera frame".to_string(),
            room_camera_cloud(&synthetic_room_scan(&far_objects, &far, 9), &far, false),
        ),
        (
            "1 cm cloud".to_string(),
            synthetic_scene(3_800, &five_objects(4), &coarse, 4),
        ),
    ]
}
