//! `graspsim gripper show`: a gripper's numbers printed and its hand drawn (front and side view,
//! open and closed, TCP and approach axis, collision shapes outlined).

use anyhow::Result;
use graspsim::grasp::GripperSpec;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The gripper `which` names: a file (a path ending in `.toml`, or one that exists) or the name
/// of a gripper in `models_dir/grippers/`.
///
/// # Errors
/// The gripper does not load (the message names the file and the field).
pub fn load_gripper(models_dir: &Path, which: &str) -> Result<GripperSpec> {
    let path = Path::new(which);
    if which.ends_with(".toml") || path.is_file() {
        Ok(GripperSpec::load(path)?)
    } else {
        Ok(GripperSpec::load_named(models_dir, which)?)
    }
}

/// A few lines describing `g`: opening, forces, friction, fingers, shapes, depth.
fn summary(g: &GripperSpec) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "gripper {}", g.name);
    let _ = writeln!(
        t,
        "  opening 0 .. {:.1} mm, narrowest approach width + {:.1} mm",
        g.max_opening_m * 1e3,
        g.approach_clearance_m * 1e3
    );
    let _ = writeln!(
        t,
        "  grip force {} N (controllable {} .. {} N), finger friction {}",
        g.grip_force_n, g.min_grip_force_n, g.max_grip_force_n, g.finger_friction
    );
    for (side, f) in ["thumb (-y)", "index (+y)"].iter().zip(&g.fingers) {
        let _ = writeln!(
            t,
            "  {side}: joint `{}`, {} collision shape(s){}",
            f.joint,
            f.shapes.len(),
            if f.mimics_other {
                ", mimics the other finger"
            } else {
                ""
            }
        );
    }
    let _ = writeln!(
        t,
        "  hand body: {} collision shape(s), {:.1} mm behind the TCP; TCP {:.1} mm in front of the flange",
        g.body.len(),
        g.tcp_to_palm_m() * 1e3,
        g.mount.translation.vector.norm() * 1e3
    );
    t
}

/// `graspsim gripper show`: prints the gripper's summary and draws it into `out` (default
/// `NAME.png` in the current folder).
///
/// # Errors
/// The gripper does not load, or the picture cannot be written.
pub fn gripper_show(models_dir: &Path, which: &str, out: Option<&Path>) -> Result<()> {
    let g = load_gripper(models_dir, which)?;
    let out = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(format!("{}.png", g.name)));
    graspsim::plan_figure::hand::draw_gripper_figure(&g, &out)?;
    super::stdout(&format!("{}  figure: {}\n", summary(&g), out.display()))
}
