//! The convex-decomposition cache (issue 24): building the five YCB scenes (scenes/ycb/alone_*)
//! with an empty cache (VHACD runs for each mesh) and again, from freshly loaded models, with the
//! cache warm (the parts read from disk). Prints both times and their ratio; the figure is in
//! docs/performance.md. Run: `cargo bench --bench mesh_cache`.

use graspsim::world::{Models, Scene};
use std::path::Path;
use std::time::Instant;

fn build_all(cache: &Path) -> f64 {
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
    t.elapsed().as_secs_f64()
}

fn main() {
    let cache = tempfile::tempdir().expect("a temporary cache folder");
    let cold = build_all(cache.path());
    let warm = build_all(cache.path());
    println!(
        "five YCB scene builds: cold cache {cold:.2} s, warm cache {warm:.2} s, warm / cold = {:.1} %",
        100.0 * warm / cold
    );
}
