//! The regression gate, proven on deliberately degraded planners: a subset of the paper campaign
//! (four scenes, planner `paper`) runs with the paper planner and with three degraded versions of
//! it (grasp points moved 20 mm; the rotation sweep replaced by roll 0; the opening check removed),
//! and `graspsim check` (exact and default) must fail each degraded run against the unchanged one
//! and pass the unchanged planner run again. `graspsim baseline` accepts a run with its reason.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

mod common;

use common::root;
use graspsim::campaign::trial_runner::{PlannerFactory, TrialRunner, planner_settings_for};
use graspsim::campaign::{CampaignSpec, RunOptions, expand, run_campaign};
use graspsim::cloud::PointCloud;
use graspsim::grasp::GripperSpec;
use graspsim::grasp::plan::GraspPlan;
use graspsim::grasp::planner::{GraspPlanner, PlanError, planner_by_name};
use graspsim::math::Vector3;
use graspsim::report::check::{Comparison, Mode, Run, check};
use graspsim::sensor::Modality;
use graspsim::world::{Models, Scene};
use std::path::Path;
use std::sync::Arc;

/// How a degraded planner differs from the paper planner.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Degradation {
    /// Both grasp points (and the hand) moved 20 mm horizontally, across the grasp axis.
    Shift20mm,
    /// The rotation sweep replaced by roll 0 (approach from above only).
    Roll0,
    /// The gripper's opening check removed: planned as if the hand opened 0.5 m (the largest
    /// opening a gripper file may state), executed by the real hand.
    NoOpeningCheck,
}

/// The paper planner, degraded.
struct Degraded {
    inner: Box<dyn GraspPlanner>,
    how: Degradation,
}

impl GraspPlanner for Degraded {
    fn name(&self) -> &str {
        "paper"
    }

    fn plan(&self, cloud: &PointCloud, gripper: &GripperSpec) -> Result<GraspPlan, PlanError> {
        match self.how {
            Degradation::NoOpeningCheck => {
                let mut wide = gripper.clone();
                wide.max_opening_m = 0.5;
                self.inner.plan(cloud, &wide)
            }
            Degradation::Roll0 => self.inner.plan(cloud, gripper),
            Degradation::Shift20mm => {
                let mut plan = self.inner.plan(cloud, gripper)?;
                for o in &mut plan.objects {
                    let g = &mut o.grasp;
                    let across = g.axis.cross(&Vector3::z());
                    let dir = if across.norm() > 1e-6 {
                        across.normalize()
                    } else {
                        Vector3::x()
                    };
                    let d = 0.020 * dir;
                    g.p1 += d;
                    g.p2 += d;
                    g.tcp.translation.vector += d;
                }
                Ok(plan)
            }
        }
    }
}

/// The planner factory of a run: the campaign's own (`None`) or the paper planner degraded.
fn factory(how: Option<Degradation>) -> Arc<PlannerFactory> {
    Arc::new(move |name: &str, modality: Modality| {
        let mut settings = planner_settings_for(modality);
        if how == Some(Degradation::Roll0) {
            settings.pose.roll_min_deg = 0.0;
            settings.pose.roll_max_deg = 0.0;
        }
        let inner = planner_by_name(name, settings)?;
        Some(match how {
            None => inner,
            Some(how) => Box::new(Degraded { inner, how }) as Box<dyn GraspPlanner>,
        })
    })
}

/// Runs the campaign file `campaign` with `how` into `out` and writes its report (run.json with
/// the campaign hash, as `graspsim campaign` writes it).
fn run(models: &'static Models, campaign: &Path, how: Option<Degradation>, out: &Path) {
    let spec = CampaignSpec::load(campaign).unwrap();
    let scene_objects = |path: &Path| -> graspsim::Result<Vec<String>> {
        let scene = Scene::load(path, &models.library, &models.world)?;
        Ok(scene.objects.iter().map(|o| o.instance.clone()).collect())
    };
    let trials = expand(&spec, campaign, &scene_objects).unwrap();
    let runner = Arc::new(
        TrialRunner::new(models, &trials)
            .with_judge(spec.judge.clone())
            .with_planner_factory(factory(how)),
    );
    runner.prepare(&trials, 2);
    let run_trial = {
        let runner = runner.clone();
        Arc::new(move |t: &graspsim::campaign::TrialSpec| runner.run(t))
    };
    let opts = RunOptions {
        threads: 2,
        ..RunOptions::default()
    };
    let records = run_campaign(&trials, run_trial, out, &opts).unwrap();
    let mut meta = graspsim::report::RunMeta::new(&spec.name, spec.seed, 2, &format!("test {how:?}"));
    meta.campaign_hash = Some(graspsim::report::campaign_hash(
        &std::fs::read(campaign).unwrap(),
        &[],
    ));
    meta.trial_count = Some(trials.len() as u64);
    graspsim::report::write_report(out, &records, &meta).unwrap();
}

/// graspsim in the repository's root.
fn graspsim(args: &[&str]) -> std::process::Output {
    common::cli::graspsim(args, &root())
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn the_gate_fails_degraded_planners_and_passes_the_unchanged_one() {
    let dir = tempfile::tempdir().unwrap();
    // Four scenes of the paper campaign, each object a target, the paper planner only: scenes
    // where the removed opening check loses lifts and the 20 mm shift loses grasp points; s02 is
    // a scene whose six grasp-points trials all succeed.
    // The scenes are named as in the paper campaign (`paper/s01`, ...), through a link to
    // scenes/paper beside the campaign file: a trial's seeds derive from its scene's name, so the
    // test sees the paper campaign's clouds wherever the checkout lies.
    std::os::unix::fs::symlink(root().join("scenes/paper"), dir.path().join("paper")).unwrap();
    let scenes = ["s01", "s02", "s14", "s19"].map(|n| format!("\"paper/{n}.toml\""));
    let campaign = dir.path().join("gate.toml");
    std::fs::write(
        &campaign,
        format!(
            "name = \"gate\"\nseed = 2009\nscenes = [{}]\n[points]\nmodalities = [\"laser\", \"stereo\", \"both\"]\nplanners = [\"paper\"]\n[robot]\nmodalities = [\"both\"]\nplanners = [\"paper\"]\n",
            scenes.join(", ")
        ),
    )
    .unwrap();
    let models: &'static Models = Box::leak(Box::new(
        Models::load(&graspsim::world::default_models_dir()).unwrap(),
    ));

    let base = dir.path().join("base");
    run(models, &campaign, None, &base);
    let again = dir.path().join("again");
    run(models, &campaign, None, &again);
    let base_run = Run::load(&base).unwrap();
    for mode in [Mode::Exact, Mode::Default] {
        let r = check(&Run::load(&again).unwrap(), &base_run, mode).unwrap();
        assert_eq!(r.comparison, Comparison::Paired);
        assert!(r.passed() && r.changes.is_empty(), "{mode:?}: {r:?}");
    }
    let o = graspsim(&["check", s(&again), "--baseline", s(&base), "--exact"]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stdout));

    let mut report = String::new();
    for how in [
        Degradation::Shift20mm,
        Degradation::Roll0,
        Degradation::NoOpeningCheck,
    ] {
        let out = dir.path().join(format!("{how:?}"));
        run(models, &campaign, Some(how), &out);
        let current = Run::load(&out).unwrap();
        let exact = check(&current, &base_run, Mode::Exact).unwrap();
        let default = check(&current, &base_run, Mode::Default).unwrap();
        assert_eq!(exact.comparison, Comparison::Paired);
        let lost = exact.changes.iter().filter(|c| c.lost).count();
        report.push_str(&format!(
            "{how:?}: {lost} successes lost, exact {}, default {}\n",
            if exact.passed() { "passes" } else { "fails" },
            if default.passed() { "passes" } else { "fails" }
        ));
        if how == Degradation::Roll0 {
            // With the real hand's 95 mm deep fingers roll 0 (from above) is free wherever the
            // sweep chose another roll in these scenes (and in all 20 paper scenes), and the
            // lifts still succeed: the degradation changes the poses, not a result, so no gate
            // can see it here. Nothing may be reported lost that was not.
            assert_eq!(lost, 0, "{report}");
            continue;
        }
        assert!(!exact.passed(), "{how:?} passes --exact\n{report}");
        assert!(!default.passed(), "{how:?} passes the default check");
        // The CLI prints the trials that changed and exits 1.
        let o = graspsim(&[
            "check",
            s(&out),
            "--baseline",
            s(&base.join("summary.json")),
            "--exact",
        ]);
        let text = String::from_utf8_lossy(&o.stdout);
        assert_eq!(o.status.code(), Some(1), "{how:?}: {text}");
        assert!(
            text.contains("paired comparison") && text.contains("LOST"),
            "{text}"
        );
    }
    eprintln!("{report}");

    // Accepting a run on purpose: its files and the reason land in the baseline directory.
    let accepted = dir.path().join("accepted");
    let o = graspsim(&[
        "baseline",
        s(&again),
        "--reason",
        "the test's own run",
        "--out",
        s(&accepted),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let meta = graspsim::report::read_run_meta(&accepted).unwrap();
    assert_eq!(meta.baseline_reason.as_deref(), Some("the test's own run"));
    assert!(meta.campaign_hash.is_some() && accepted.join("trials.csv").exists());
    let o = graspsim(&["check", s(&base), "--baseline", s(&accepted), "--exact"]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stdout));
    // A malformed baseline: exit 2 naming the key.
    let mut summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(accepted.join("summary.json")).unwrap()).unwrap();
    // A documented rate that is not its k/n (raised to 100 %, or dropped to 0 where it is 100 %).
    let rate = summary["table3"]["overall"].as_f64().unwrap();
    summary["table3"]["overall"] = serde_json::json!(if rate < 1.0 { 1.0 } else { 0.0 });
    std::fs::write(accepted.join("summary.json"), summary.to_string()).unwrap();
    let o = graspsim(&["check", s(&base), "--baseline", s(&accepted)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("table3.overall"), "{err}");
}

#[test]
fn the_gate_catches_roll_0_in_clutter() {
    // The paper's scenes cannot show the roll-0 degradation (see above); the clutter campaign
    // (scenes/clutter.toml: two rows of objects 40 mm apart) can: there a neighbour stands within
    // the palm's reach and the rotation sweep turns the hand away from it. The committed
    // results/clutter is the baseline, as CI's `check --exact` uses results/baseline.
    let campaign = root().join("scenes/clutter.toml");
    let baseline = root().join("results/clutter");
    let models: &'static Models = Box::leak(Box::new(
        Models::load(&graspsim::world::default_models_dir()).unwrap(),
    ));
    let dir = tempfile::tempdir().unwrap();
    let base_run = Run::load(&baseline).unwrap();

    let same = dir.path().join("same");
    run(models, &campaign, None, &same);
    let r = check(&Run::load(&same).unwrap(), &base_run, Mode::Exact).unwrap();
    assert_eq!(r.comparison, Comparison::Paired);
    assert!(r.passed() && r.changes.is_empty(), "{r:?}");

    let roll0 = dir.path().join("roll0");
    run(models, &campaign, Some(Degradation::Roll0), &roll0);
    let exact = check(&Run::load(&roll0).unwrap(), &base_run, Mode::Exact).unwrap();
    assert_eq!(exact.comparison, Comparison::Paired);
    let lost: Vec<_> = exact.changes.iter().filter(|c| c.lost).collect();
    eprintln!("roll 0 in clutter: {} successes lost: {lost:?}", lost.len());
    assert!(!exact.passed() && !lost.is_empty(), "{exact:?}");
    let o = graspsim(&["check", s(&roll0), "--baseline", s(&baseline), "--exact"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{text}");
    assert!(
        text.contains("paired comparison") && text.contains("LOST"),
        "{text}"
    );
    let o = graspsim(&["check", s(&same), "--baseline", s(&baseline), "--exact"]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stdout));
}
