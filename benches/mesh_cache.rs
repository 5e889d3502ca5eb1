//! The convex-decomposition cache (issue 24): building the five YCB scenes (scenes/ycb/alone_*)
//! with an empty cache (VHACD runs for each mesh) and again, from freshly loaded models, with the
//! cache warm (the parts read from disk). Prints both times, their ratio, and where the warm
//! build's time goes (writing the MJCF, MuJoCo's compile of it), beside the compile of a paper
//! scene of two primitives for scale; the figures are in docs/performance.md.
//! Run: `cargo bench --bench mesh_cache`.

use graspsim::world::{Models, Scene, load_mjcf};
use std::path::Path;
use std::time::Instant;

/// Seconds of the five builds: (whole compile, of which the MJCF, of which MuJoCo's compile).
fn build_all(cache: &Path) -> (f64, f64, f64) {
    let mut models = Models::load_default().expect("the shipped models load");
    models.mesh_cache = Some(cache.to_path_buf());
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scenes: Vec<Scene> = (1..=5)
        .map(|i| {
            let path = root.join(format!("scenes/ycb/alone_{i}.toml"));
            Scene::load(&path, &models.library, &models.world).expect("the YCB scene loads")
        })
        .collect();
    let t = Instant::now();
    for scene in &scenes {
        models.compile(scene).expect("the YCB scene compiles");
    }
    let whole = t.elapsed().as_secs_f64();
    // The same builds again in their two steps (the parts are in memory now, as in a warm build).
    let (mut mjcf_s, mut mujoco_s) = (0.0, 0.0);
    for scene in &scenes {
        let t = Instant::now();
        let mjcf = models.scene_mjcf(scene).expect("the YCB scene's MJCF");
        mjcf_s += t.elapsed().as_secs_f64();
        let t = Instant::now();
        load_mjcf(&mjcf).expect("MuJoCo compiles it");
        mujoco_s += t.elapsed().as_secs_f64();
    }
    (whole, mjcf_s, mujoco_s)
}

/// Seconds of five compiles of the paper's scene s01 (two primitives, no mesh).
fn paper_scene() -> f64 {
    let models = Models::load_default().expect("the shipped models load");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper/s01.toml");
    let scene = Scene::load(&path, &models.library, &models.world).expect("the paper scene loads");
    let t = Instant::now();
    for _ in 0..5 {
        models.compile(&scene).expect("the paper scene compiles");
    }
    t.elapsed().as_secs_f64()
}

fn main() {
    let cache = tempfile::tempdir().expect("a temporary cache folder");
    let (cold, _, _) = build_all(cache.path());
    let (warm, mjcf, mujoco) = build_all(cache.path());
    println!(
        "five YCB scene builds: cold cache {cold:.3} s, warm cache {warm:.3} s, warm / cold = {:.1} %",
        100.0 * warm / cold
    );
    println!("  warm, by step: MJCF {mjcf:.3} s, MuJoCo's compile {mujoco:.3} s");
    println!("  five compiles of scenes/paper/s01 (two primitives): {:.3} s", paper_scene());
}
