//! The fuzz entries: one function per reader, each feeding arbitrary bytes to graspsim's public
//! reader exactly as a file's contents would be fed. They only return; a panic (or a hang) is the
//! finding. The AFL harnesses in `src/bin/` call them, and graspsim's `tests/fuzz_corpus.rs`
//! includes this file (`#[path]`) to run every committed corpus and crash input through the same
//! functions without a fuzzer.

use std::path::Path;
use std::sync::OnceLock;

use graspsim::campaign::spec::CampaignSpec;
use graspsim::grasp::gripper::GripperSpec;
use graspsim::io::ReadOptions;
use graspsim::world::Models;
use graspsim::world::arm::ArmModel;
use graspsim::world::config::WorldConfig;
use graspsim::world::objects::ObjectSpec;
use graspsim::world::scene::Scene;

/// The readers that have a fuzz target, by target name (the folder names under `fuzz/corpus/`).
pub const TARGETS: [&str; 9] = [
    "pcd", "ply", "scene", "campaign", "models", "urdf", "obj", "stl", "ply_mesh",
];

/// Runs `data` through the reader of `target` (one of [`TARGETS`]); returns whether it was accepted.
///
/// # Panics
/// On an unknown target name, and wherever the reader under test panics (the finding).
pub fn run(target: &str, data: &[u8]) -> bool {
    match target {
        "pcd" => pcd(data),
        "ply" => ply(data),
        "scene" => scene(data),
        "campaign" => campaign(data),
        "models" => models(data),
        "urdf" => urdf(data),
        "obj" => mesh(data, "fuzz.obj"),
        "stl" => mesh(data, "fuzz.stl"),
        "ply_mesh" => mesh(data, "fuzz.ply"),
        other => panic!("no fuzz target `{other}`"),
    }
}

/// PCD bytes through `parse_pcd_with`, refusing and then dropping non-finite points.
pub fn pcd(data: &[u8]) -> bool {
    let path = Path::new("fuzz.pcd");
    let strict = graspsim::io::pcd::parse_pcd(data, path).is_ok();
    let lenient = graspsim::io::pcd::parse_pcd_with(
        data,
        path,
        &ReadOptions {
            drop_non_finite: true,
        },
    )
    .is_ok();
    strict || lenient
}

/// PLY bytes through `parse_ply_with`, refusing and then dropping non-finite points.
pub fn ply(data: &[u8]) -> bool {
    let path = Path::new("fuzz.ply");
    let strict = graspsim::io::ply::parse_ply(data, path).is_ok();
    let lenient = graspsim::io::ply::parse_ply_with(
        data,
        path,
        &ReadOptions {
            drop_non_finite: true,
        },
    )
    .is_ok();
    strict || lenient
}

/// The shipped models (objects, world, gripper, arm), read once: a scene is resolved against them.
fn shipped_models() -> &'static Models {
    static MODELS: OnceLock<Models> = OnceLock::new();
    MODELS.get_or_init(|| Models::load_default().expect("the shipped models load"))
}

/// Text as `read_text` gives it: non-UTF-8 is refused before any parser sees it.
fn text(data: &[u8]) -> Option<&str> {
    std::str::from_utf8(data).ok()
}

/// A scene file's text through `Scene::from_toml_str` against the shipped models.
pub fn scene(data: &[u8]) -> bool {
    let Some(text) = text(data) else { return false };
    let models = shipped_models();
    Scene::from_toml_str(
        Path::new("scenes/fuzz.toml"),
        text,
        &models.library,
        &models.world,
    )
    .is_ok()
}

/// A campaign file's text through `CampaignSpec::from_toml_str` (parse and whole validation).
pub fn campaign(data: &[u8]) -> bool {
    let Some(text) = text(data) else { return false };
    CampaignSpec::from_toml_str(Path::new("scenes/fuzz.toml"), text).is_ok()
}

/// One TOML text through each models/ reader: `world.toml`, a gripper's `NAME.toml` (with the
/// shipped calliper's URDF) and an object file.
pub fn models(data: &[u8]) -> bool {
    let Some(text) = text(data) else { return false };
    let world = WorldConfig::from_toml_str(Path::new("models/world.toml"), text).is_ok();
    let urdf = include_str!("../../models/grippers/ottobock_calliper.urdf");
    let gripper = GripperSpec::from_strs(
        Path::new("models/grippers/fuzz.toml"),
        text,
        Path::new("models/grippers/ottobock_calliper.urdf"),
        urdf,
    )
    .is_ok();
    let object = ObjectSpec::from_toml_str(Path::new("models/objects/fuzz.toml"), text).is_ok();
    world || gripper || object
}

/// An arm URDF's text through `ArmModel::from_urdf_str` (urdf-rs, then graspsim's chain checks).
pub fn urdf(data: &[u8]) -> bool {
    let Some(text) = text(data) else { return false };
    ArmModel::from_urdf_str(Path::new("models/arm.urdf"), text).is_ok()
}

/// The MTL an OBJ under fuzzing refers to (any `mtllib` name reads these bytes).
const FUZZ_MTL: &[u8] = b"newmtl m\nKd 1 1 1\nmap_Kd m.png\n";

/// Mesh bytes (OBJ, or binary/ASCII STL, by `name`'s extension) through graspsim's mesh reader
/// (`parse_mesh`) and its checks (`check_mesh`); an OBJ's MTL reads [`FUZZ_MTL`].
pub fn mesh(data: &[u8], name: &str) -> bool {
    use graspsim::world::mesh_file::{check::check_mesh, parse_mesh};
    let path = Path::new(name);
    let read = |_: &Path| -> graspsim::error::Result<Vec<u8>> { Ok(FUZZ_MTL.to_vec()) };
    match parse_mesh(data, path, &read) {
        Ok(raw) => check_mesh(path, &raw).is_ok(),
        Err(_) => false,
    }
}
