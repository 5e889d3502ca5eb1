//! The paper's campaign as a benchmark (target: at most 60 s wall time on 2 cores, release):
//! runs `scenes/paper.toml` into a temporary directory with all cores and prints wall time,
//! trials per second, simulated seconds per wall second of the robot trials, and the share of a
//! robot trial's time spent in `mj_step` (the rest is the harness: control, checks, IK, planning
//! of the motion; target under 20 %).
//!
//! `cargo bench --bench campaign` (a plain `main`, no criterion: one run takes tens of seconds).

use graspsim::campaign::trial_runner::TrialRunner;
use graspsim::campaign::{CampaignSpec, RunOptions, TrialKind, expand, run_campaign};
use graspsim::world::{Models, Scene};
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    graspsim::heap::keep_freed_memory();
    let models: &'static Models = Box::leak(Box::new(Models::load_default().expect("models")));
    let spec_path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/paper.toml");
    let spec = CampaignSpec::load(&spec_path).expect("campaign");
    let names = |p: &std::path::Path| -> graspsim::Result<Vec<String>> {
        Ok(Scene::load(p, &models.library, &models.world)?
            .objects
            .iter()
            .map(|o| o.instance.clone())
            .collect())
    };
    let trials = expand(&spec, &spec_path, &names).expect("expand");
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let out = tempfile::tempdir().expect("temp dir");
    let started = Instant::now();
    let runner = std::sync::Arc::new(TrialRunner::new(models, &trials));
    runner.prepare(&trials, threads);
    let prepared_s = started.elapsed().as_secs_f64();
    let run = {
        let runner = runner.clone();
        std::sync::Arc::new(move |t: &graspsim::campaign::TrialSpec| runner.run(t))
    };
    let options = RunOptions {
        threads,
        ..RunOptions::default()
    };
    let records = run_campaign(&trials, run, out.path(), &options).expect("campaign");
    let wall_s = started.elapsed().as_secs_f64();
    let robot: Vec<_> = records
        .iter()
        .filter(|r| r.kind == TrialKind::Robot && r.exec_ms.is_some())
        .collect();
    let sim_s: f64 = robot.iter().filter_map(|r| r.sim_time_s).sum();
    let exec_ms: f64 = robot.iter().filter_map(|r| r.exec_ms).sum();
    let step_ms: f64 = robot.iter().filter_map(|r| r.mj_step_ms).sum();
    println!("paper campaign: {} trials on {threads} threads", records.len());
    println!("  wall time            {wall_s:.1} s (sensing and planning {prepared_s:.1} s)");
    println!("  trials per second    {:.1}", records.len() as f64 / wall_s);
    println!(
        "  robot trials         {} executed, {sim_s:.1} simulated s in {:.1} s of their own wall time",
        robot.len(),
        exec_ms / 1e3
    );
    if exec_ms > 0.0 {
        println!(
            "  sim s per wall s     {:.1} (per robot trial, one core)",
            sim_s / (exec_ms / 1e3)
        );
        println!(
            "  mj_step share        {:.1} % (harness {:.1} %)",
            100.0 * step_ms / exec_ms,
            100.0 * (1.0 - step_ms / exec_ms)
        );
    }
}
