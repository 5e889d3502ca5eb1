//! The convex-decomposition cache (issue 24): building the five YCB scenes (scenes/ycb/alone_*)
//! with an empty cache (VHACD runs for each mesh) and again, from freshly loaded models, with the
//! cache warm (the parts read from disk). Prints both times (wall clock and the process's CPU
//! time, which the other work on a shared machine does not inflate), their ratio, and where the
//! warm build's time goes (the MJCF, with the parts read from the cache; MuJoCo's compile of it),
//! beside the compile of a paper scene of two primitives for scale; the figures are in
//! docs/performance.md. Run: `cargo bench --bench mesh_cache`.

use graspsim::world::{Models, Scene, load_mjcf};
use std::path::Path;
use std::time::Instant;

/// The process's CPU time (all threads), seconds.
fn cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_PROCESS_CPUTIME_ID is supported on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_PROCESS_CPUTIME_ID)");
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// (wall, CPU) seconds of `f`.
fn timed(f: impl FnOnce()) -> (f64, f64) {
    let (t, c) = (Instant::now(), cpu_s());
    f();
    (t.elapsed().as_secs_f64(), cpu_s() - c)
}

/// Freshly loaded models with the cache `cache`, and the five YCB scenes.
fn load(cache: &Path) -> (Models, Vec<Scene>) {
    let mut models = Models::load_default().expect("the shipped models load");
    models.mesh_cache = Some(cache.to_path_buf());
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scenes: Vec<Scene> = (1..=5)
        .map(|i| {
            let path = root.join(format!("scenes/ycb/alone_{i}.toml"));
            Scene::load(&path, &models.library, &models.world).expect("the YCB scene loads")
        })
        .collect();
    (models, scenes)
}

/// (wall, CPU) seconds of the five scene builds from freshly loaded models.
fn build_all(cache: &Path) -> (f64, f64) {
    let (models, scenes) = load(cache);
    timed(|| {
        for scene in &scenes {
            models.compile(scene).expect("the YCB scene compiles");
        }
    })
}

fn main() {
    let cache = tempfile::tempdir().expect("a temporary cache folder");
    let (cold, cold_cpu) = build_all(cache.path());
    let (warm, warm_cpu) = build_all(cache.path());
    println!(
        "five YCB scene builds: cold cache {cold:.3} s ({cold_cpu:.3} s CPU), warm cache {warm:.3} s \
         ({warm_cpu:.3} s CPU); warm / cold = {:.1} % wall, {:.1} % CPU",
        100.0 * warm / cold,
        100.0 * warm_cpu / cold_cpu
    );
    // The warm build in its two steps, from freshly loaded models again.
    let (models, scenes) = load(cache.path());
    let mut mjcfs = Vec::new();
    let (mjcf, mjcf_cpu) = timed(|| {
        for scene in &scenes {
            mjcfs.push(models.scene_mjcf(scene).expect("the YCB scene's MJCF"));
        }
    });
    let (mujoco, mujoco_cpu) = timed(|| {
        for m in &mjcfs {
            load_mjcf(m).expect("MuJoCo compiles it");
        }
    });
    let (again, again_cpu) = timed(|| {
        for scene in &scenes {
            models.scene_mjcf(scene).expect("the YCB scene's MJCF");
        }
    });
    println!(
        "  warm, by step: MJCF (parts from the cache) {mjcf:.3} s ({mjcf_cpu:.3} s CPU), MuJoCo's compile \
         {mujoco:.3} s ({mujoco_cpu:.3} s CPU); the MJCF again, same models {again:.3} s ({again_cpu:.3} s CPU)"
    );
    let models = Models::load_default().expect("the shipped models load");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper/s01.toml");
    let scene = Scene::load(&path, &models.library, &models.world).expect("the paper scene loads");
    let (paper, paper_cpu) = timed(|| {
        for _ in 0..5 {
            models.compile(&scene).expect("the paper scene compiles");
        }
    });
    println!("  five compiles of scenes/paper/s01 (two primitives): {paper:.3} s ({paper_cpu:.3} s CPU)");
}
