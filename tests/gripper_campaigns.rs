//! Gripper comparisons (`[robot] grippers`): the same robot trials run with three grippers of
//! different openings (the default hand and the two test fixtures of tests/data/grippers/, the
//! default hand with a 45 mm and a 140 mm opening) on two of the paper's scenes.
//!
//! From the trials, not hard-coded: a robot trial ends `too_wide` exactly when its planned width
//! exceeds its gripper's opening; every object wider than a gripper's opening (its optimal grasp
//! width) is refused by that hand before any motion (`too_wide`, or `no_feasible_grasp` with
//! reason `no_gripper_fit`: the paper's rule plans a short chord of a round body, and the open
//! hand does not fit around the body), some object is so for the narrow gripper, and none of
//! those is refused by the wide one. The rows are identical
//! whatever the thread count or the sharding (`merge` of two shards gives the single run's rows,
//! `check --exact` passes), a changed outcome of one gripper is found by `check` under that
//! gripper's rate, and an unknown gripper exits 2 naming the campaign file, the key and the
//! grippers that exist.
#![cfg(feature = "sim")] // needs the simulator and the graspsim binary

use graspsim::campaign::TrialRecord;
use graspsim::exec::Outcome;
use graspsim::grasp::GripperSpec;
use graspsim::report::check::Run;
use graspsim::report::grippers::hand_refused;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn graspsim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_graspsim"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("runs")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn ok(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what}: {:?}\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let path = entry.unwrap().path();
        let target = to.join(path.file_name().unwrap());
        if path.is_dir() {
            copy_dir(&path, &target);
        } else {
            std::fs::copy(&path, &target).unwrap();
        }
    }
}

/// A models folder in `dir`: the repository's models with the two test grippers as
/// `grippers/narrow_test.toml` and `grippers/wide_test.toml`.
fn models_with_test_grippers(dir: &Path) -> PathBuf {
    let models = dir.join("models");
    copy_dir(&root().join("models"), &models);
    std::fs::create_dir_all(models.join("grippers")).unwrap();
    for name in ["narrow_test", "wide_test"] {
        std::fs::copy(
            root().join(format!("tests/data/grippers/{name}.toml")),
            models.join(format!("grippers/{name}.toml")),
        )
        .unwrap();
    }
    models
}

/// The opening of every gripper the campaign names, read from the gripper files.
fn openings(models: &Path) -> BTreeMap<String, f64> {
    let default = GripperSpec::load(&models.join("grippers/ottobock_calliper.toml")).unwrap();
    let mut out = BTreeMap::from([(default.name.clone(), default.max_opening_m)]);
    for name in ["narrow_test", "wide_test"] {
        let g = GripperSpec::load(&models.join(format!("grippers/{name}.toml"))).unwrap();
        assert_eq!(g.name, name);
        out.insert(g.name, g.max_opening_m);
    }
    out
}

fn campaign(models: &Path, out: &Path, extra: &[&str]) -> Output {
    let campaign = root().join("tests/data/gripper_comparison.toml");
    let mut args = vec![
        "--models",
        s(models),
        "campaign",
        "--campaign",
        s(&campaign),
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    graspsim(&args)
}

fn records(dir: &Path) -> Vec<TrialRecord> {
    Run::load(dir).unwrap().records.expect("trials.csv")
}

/// `trials.csv` without its timing columns.
fn without_timings(path: &Path) -> String {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header = reader.headers().unwrap().clone();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !header[i].ends_with("_ms"))
        .collect();
    let mut out = csv::Writer::from_writer(Vec::new());
    out.write_record(keep.iter().map(|&i| &header[i])).unwrap();
    for row in reader.records() {
        let row = row.unwrap();
        out.write_record(keep.iter().map(|&i| &row[i])).unwrap();
    }
    String::from_utf8(out.into_inner().unwrap()).unwrap()
}

/// The identity of a trial without its gripper: what the grippers' trials share.
type Twin = (String, String, String, String, u32);

fn twin(r: &TrialRecord) -> Twin {
    (
        r.scene.clone(),
        r.object.clone(),
        r.modality.to_string(),
        r.planner.clone(),
        r.repetition,
    )
}

#[test]
fn grippers_run_on_identical_trials_and_too_wide_follows_the_openings() {
    let dir = tempfile::tempdir().unwrap();
    let models = models_with_test_grippers(dir.path());
    let open = openings(&models);
    let (narrow, wide) = (open["narrow_test"], open["wide_test"]);
    assert!(narrow < open["ottobock_calliper"] && open["ottobock_calliper"] < wide);

    let two = dir.path().join("two");
    ok(&campaign(&models, &two, &["--threads", "2"]), "campaign");
    let rows = records(&two);
    // 2 scenes x 2 objects x 3 grippers, every row naming its gripper; the column after planner.
    assert_eq!(rows.len(), 12);
    let header = std::fs::read_to_string(two.join("trials.csv")).unwrap();
    assert!(
        header.starts_with("trial,kind,scene,object,modality,planner,gripper,repetition,seed,"),
        "{}",
        header.lines().next().unwrap()
    );
    let mut by_twin: BTreeMap<Twin, BTreeMap<String, &TrialRecord>> = BTreeMap::new();
    for r in &rows {
        let g = r.gripper.clone().expect("every robot row names its gripper");
        assert!(r.outcome != Outcome::Crashed, "{}: {}", r.identity(), r.detail);
        by_twin.entry(twin(r)).or_default().insert(g, r);
    }
    assert_eq!(by_twin.len(), 4);
    for per in by_twin.values() {
        assert_eq!(per.len(), 3);
        // The same sensing seed for every gripper of a trial.
        let seeds: Vec<u64> = per.values().map(|r| r.seed).collect();
        assert!(seeds.windows(2).all(|w| w[0] == w[1]), "{seeds:?}");
    }

    // `too_wide` exactly when the planned contact pair is wider than that gripper's opening.
    for r in &rows {
        let opening = open[r.gripper.as_deref().unwrap()];
        if let Some(w) = r.width_m {
            assert_eq!(
                r.outcome == Outcome::TooWide,
                w > opening,
                "{}: width {w} m, opening {opening} m, outcome {}",
                r.identity(),
                r.outcome.as_str()
            );
        }
    }
    // An object wider than a gripper's opening (its optimal grasp width, from its object file)
    // is refused by that hand before any motion; by the wide gripper, which opens wider than
    // every such object, it is not.
    let library = graspsim::world::objects::ObjectLibrary::load_dir(&models.join("objects")).unwrap();
    let width = |object: &str| library.get(object).unwrap().optimal_grasp_local().width_m;
    let mut too_wide_for_narrow: Vec<&Twin> = Vec::new();
    for (t, per) in &by_twin {
        for (g, r) in per {
            if width(&t.1) > open[g] {
                assert!(
                    hand_refused(r),
                    "{}: {} m wide, opening {} m, outcome {} ({:?})",
                    r.identity(),
                    width(&t.1),
                    open[g],
                    r.outcome.as_str(),
                    r.reason
                );
                if g == "narrow_test" {
                    too_wide_for_narrow.push(t);
                }
            }
        }
    }
    assert!(
        !too_wide_for_narrow.is_empty(),
        "an object wider than {narrow} m is in the scenes"
    );
    for t in &too_wide_for_narrow {
        let w = &by_twin[*t]["wide_test"];
        assert!(width(&t.1) <= wide);
        assert!(!hand_refused(w), "{}: {}", w.identity(), w.outcome.as_str());
    }

    // The summary and the report carry the per-gripper numbers and the paired tests.
    let summary = Run::load(&two).unwrap().summary;
    let narrow_objects = &summary.grippers["narrow_test"].no_fit_objects;
    for t in &too_wide_for_narrow {
        assert!(narrow_objects.contains(&t.1), "{narrow_objects:?}");
    }
    assert!(summary.grippers["wide_test"].no_fit_objects.is_empty());
    assert_eq!(summary.gripper_pairs.len(), 3);
    for p in &summary.gripper_pairs {
        assert_eq!(p.n, 4, "{p:?}");
        let only_a = by_twin
            .values()
            .filter(|per| per[&p.a].outcome == Outcome::Success && per[&p.b].outcome != Outcome::Success)
            .count() as u64;
        assert_eq!(p.only_a, only_a, "{p:?}");
        assert!((0.0..=1.0).contains(&p.p));
    }
    let held = rows
        .iter()
        .filter(|r| r.gripper.as_deref() == Some("narrow_test") && r.outcome == Outcome::Success)
        .count() as u64;
    assert_eq!(summary.counts["grippers.narrow_test.table3_overall"].k, held);
    // Table 3 is the first gripper's: one trial per (scene, object).
    assert_eq!(summary.counts["table3.overall"].n, 4);
    let report = std::fs::read_to_string(two.join("report.md")).unwrap();
    for heading in [
        "## Grippers compared on the same trials",
        "### Table 3 per gripper",
        "### Per object and gripper",
        "### Paired tests between grippers (exact McNemar)",
    ] {
        assert!(report.contains(heading), "{heading}");
    }

    // One thread gives the same rows; so do two shards merged.
    let one = dir.path().join("one");
    ok(
        &campaign(&models, &one, &["--threads", "1"]),
        "campaign, 1 thread",
    );
    let reference = without_timings(&two.join("trials.csv"));
    assert_eq!(without_timings(&one.join("trials.csv")), reference);
    let (s1, s2, merged) = (
        dir.path().join("s1"),
        dir.path().join("s2"),
        dir.path().join("merged"),
    );
    ok(
        &campaign(&models, &s1, &["--threads", "1", "--shard", "1/2"]),
        "shard 1",
    );
    ok(
        &campaign(&models, &s2, &["--threads", "2", "--shard", "2/2"]),
        "shard 2",
    );
    assert_eq!(records(&s1).len() + records(&s2).len(), 12);
    ok(
        &graspsim(&["--models", s(&models), "merge", s(&merged), s(&s1), s(&s2)]),
        "merge",
    );
    assert_eq!(without_timings(&merged.join("trials.csv")), reference);
    ok(
        &graspsim(&["check", s(&merged), "--baseline", s(&two), "--exact"]),
        "check of the merged run",
    );

    // A success lost by one gripper fails `check` under that gripper's rate, and only there.
    let changed = dir.path().join("changed");
    copy_dir(&two, &changed);
    let csv_path = changed.join("trials.csv");
    let text = std::fs::read_to_string(&csv_path).unwrap();
    let lost = rows
        .iter()
        .find(|r| r.gripper.as_deref() == Some("wide_test") && r.outcome == Outcome::Success)
        .expect("the wide gripper holds an object");
    let prefix = format!("{},", lost.trial);
    let edited: Vec<String> = text
        .lines()
        .map(|l| {
            if l.starts_with(&prefix) {
                l.replacen(",success,", ",missed,", 1)
            } else {
                l.to_string()
            }
        })
        .collect();
    std::fs::write(&csv_path, edited.join("\n") + "\n").unwrap();
    ok(&graspsim(&["report", s(&changed)]), "report of the changed run");
    let out = graspsim(&["check", s(&changed), "--baseline", s(&two), "--exact"]);
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("gripper wide_test"), "{text}");
    let failing: Vec<&str> = text.lines().filter(|l| l.starts_with("FAIL")).collect();
    assert!(
        failing
            .iter()
            .any(|l| l.contains("grippers.wide_test.table3_overall")),
        "{text}"
    );
    // Only the wide gripper's rates: Table 3 (the first gripper's) and the others stand.
    assert!(
        failing.iter().all(|l| l.contains("grippers.wide_test.")),
        "{text}"
    );
}

#[test]
fn an_unknown_gripper_exits_2_naming_the_campaign_the_key_and_the_grippers() {
    let dir = tempfile::tempdir().unwrap();
    let models = models_with_test_grippers(dir.path());
    let text = std::fs::read_to_string(root().join("tests/data/gripper_comparison.toml"))
        .unwrap()
        .replace("\"wide_test\"]", "\"no_such_hand\"]")
        .replace("../../scenes/", &format!("{}/", root().join("scenes").display()));
    let file = dir.path().join("bad.toml");
    std::fs::write(&file, text).unwrap();
    let out = graspsim(&[
        "--models",
        s(&models),
        "campaign",
        "--campaign",
        s(&file),
        "--out",
        s(&dir.path().join("out")),
    ]);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    for needle in [
        "bad.toml",
        "robot.grippers[2]",
        "no_such_hand",
        "ottobock_calliper, franka_hand, narrow_test, robotiq_2f85, wide_test",
    ] {
        assert!(err.contains(needle), "{needle}: {err}");
    }
}

#[test]
fn the_gripper_campaign_holds_the_paper_scenes_and_the_random_placements_with_three_grippers() {
    use graspsim::campaign::{CampaignSpec, SceneRef, TrialKind, expand};
    let models = graspsim::world::Models::load_default().unwrap();
    let scene_objects = |p: &Path| -> graspsim::Result<Vec<String>> {
        let scene = graspsim::world::Scene::load(p, &models.library, &models.world)?;
        Ok(scene.instance_names())
    };
    let load = |name: &str| {
        let path = root().join("scenes").join(name);
        let spec = CampaignSpec::load(&path).unwrap();
        expand(&spec, &path, &scene_objects).unwrap()
    };
    let trials = load("grippers.toml");
    assert!(trials.iter().all(|t| t.kind == TrialKind::Robot));
    let mut per_gripper: BTreeMap<String, usize> = BTreeMap::new();
    for t in &trials {
        *per_gripper.entry(t.gripper.clone().unwrap()).or_default() += 1;
    }
    assert_eq!(
        per_gripper.keys().collect::<Vec<_>>(),
        ["franka_hand", "ottobock_calliper", "robotiq_2f85"]
    );
    assert!(per_gripper.values().all(|&n| n >= 250), "{per_gripper:?}");
    // The random placements are scenes/random.toml's, the scene files scenes/paper.toml's.
    let placements = |trials: &[graspsim::campaign::TrialSpec]| -> BTreeMap<String, SceneRef> {
        trials
            .iter()
            .filter(|t| matches!(t.scene, SceneRef::Random { .. }))
            .map(|t| (t.scene_name.clone(), t.scene.clone()))
            .collect()
    };
    let random = placements(&load("random.toml"));
    assert_eq!(random.len(), 250);
    assert_eq!(placements(&trials), random);
    let files = |trials: &[graspsim::campaign::TrialSpec]| -> std::collections::BTreeSet<String> {
        trials
            .iter()
            .filter(|t| matches!(t.scene, SceneRef::File(_)))
            .map(|t| format!("{} {}", t.scene_name, t.object))
            .collect()
    };
    assert_eq!(files(&trials), files(&load("paper.toml")));
    // Every (scene, object) has one trial per gripper, with the same seeds.
    let mut seeds: BTreeMap<(String, String), Vec<(u64, u64)>> = BTreeMap::new();
    for t in &trials {
        seeds
            .entry((t.scene_name.clone(), t.object.clone()))
            .or_default()
            .push((t.seed, t.exec_seed));
    }
    assert!(
        seeds
            .values()
            .all(|v| v.len() == 3 && v.iter().all(|s| *s == v[0]))
    );
}
