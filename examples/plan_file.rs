//! Plans grasps on a point-cloud file with the library alone (builds without the `sim` feature):
//! `cargo run --release --no-default-features --example plan_file -- CLOUD.pcd [GRIPPER.toml]`.
use graspsim::grasp::GripperSpec;
use graspsim::grasp::planner::{GraspPlanner, PaperPlanner};
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cloud_path = args
        .first()
        .ok_or("usage: plan_file CLOUD.pcd|.ply [GRIPPER.toml]")?;
    let cloud = graspsim::io::read_cloud(Path::new(cloud_path))?;
    let gripper = match args.get(1) {
        Some(path) => GripperSpec::load(Path::new(path))?,
        None => GripperSpec::default_hand(), // the shipped models/grippers/ottobock_calliper
    };
    let plan = PaperPlanner::default().plan(&cloud, &gripper)?;
    for object in &plan.objects {
        let g = &object.grasp;
        println!(
            "object {}: p1 {:.3?} p2 {:.3?} width {:.1} mm feasible {} ({:?})",
            object.id,
            g.p1.coords.as_slice(),
            g.p2.coords.as_slice(),
            g.width_m * 1e3,
            g.feasible,
            g.reason
        );
    }
    Ok(())
}
