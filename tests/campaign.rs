//! Campaigns and reports without MuJoCo: expansion, seeds, the parallel resumable runner with
//! fake trials, summaries, the baseline check and the report files.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

mod common;

use graspsim::campaign::{
    CampaignSpec, Modality, RunOptions, SceneRef, TrialKind, TrialRecord, TrialSpec, expand, run_campaign,
    trials_path,
};
use graspsim::exec::Outcome;
use graspsim::report::check::{Comparison, Mode, Run, check, render_text};
use graspsim::report::{self, Count, RunMeta, Summary, wilson};
use graspsim::{Error, Result};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The repository's `scenes/` folder, found from this file's path (works wherever the test is built).
fn scenes_dir() -> PathBuf {
    Path::new(file!()).parent().unwrap().join("../scenes")
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// Fake scene reader: `a.toml` holds X and Y, `b.toml` holds Z.
fn fake_objects(path: &Path) -> Result<Vec<String>> {
    match path.file_name().and_then(|n| n.to_str()) {
        Some("a.toml") => Ok(vec!["X".into(), "Y".into()]),
        Some("b.toml") => Ok(vec!["Z".into()]),
        _ => Err(Error::invalid(path, "objects", "a known fake scene")),
    }
}

const SMALL: &str = r#"
name = "small"
seed = 7
scenes = ["sub/a.toml", "sub/b.toml"]
[points]
modalities = ["laser", "both"]
planners = ["paper", "centroid_axis"]
repetitions = 2
[robot]
planners = ["paper"]
"#;

fn small_trials(dir: &Path) -> Vec<TrialSpec> {
    let path = write(dir, "small.toml", SMALL);
    let spec = CampaignSpec::load(&path).unwrap();
    expand(&spec, &path, &fake_objects).unwrap()
}

#[test]
fn small_spec_expands_in_a_stable_order() {
    let dir = tempfile::tempdir().unwrap();
    let trials = small_trials(dir.path());
    // Points: 3 objects × 2 modalities × 2 planners × 2 repetitions; robot: 3 × both × paper × 1.
    assert_eq!(trials.len(), 24 + 3);
    for (i, t) in trials.iter().enumerate() {
        assert_eq!(t.trial, i);
    }
    assert!(trials[..24].iter().all(|t| t.kind == TrialKind::GraspPoints));
    assert!(
        trials[24..]
            .iter()
            .all(|t| t.kind == TrialKind::Robot && t.modality == Modality::Both)
    );
    // Scene files are resolved against the campaign file's folder and named as written.
    assert_eq!(trials[0].scene, SceneRef::File(dir.path().join("sub/a.toml")));
    assert_eq!(trials[0].scene_name, "sub/a");
    let first: Vec<(String, Modality, String, u32)> = trials[..4]
        .iter()
        .map(|t| (t.object.clone(), t.modality, t.planner.clone(), t.repetition))
        .collect();
    assert_eq!(
        first,
        vec![
            ("X".into(), Modality::Laser, "paper".into(), 0),
            ("X".into(), Modality::Laser, "paper".into(), 1),
            ("X".into(), Modality::Laser, "centroid_axis".into(), 0),
            ("X".into(), Modality::Laser, "centroid_axis".into(), 1),
        ]
    );
    assert_eq!(trials, small_trials(dir.path()), "expansion is deterministic");
}

#[test]
fn scene_reader_errors_and_bad_scenes_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "c.toml",
        "name = \"c\"\nseed = 1\nscenes = [\"nope.toml\"]\n[robot]\n",
    );
    let spec = CampaignSpec::load(&path).unwrap();
    let err = expand(&spec, &path, &fake_objects).unwrap_err().to_string();
    assert!(err.contains("nope.toml"), "{err}");
    let twice = |_: &Path| -> Result<Vec<String>> { Ok(vec!["A".into(), "A".into()]) };
    let err = expand(&spec, &path, &twice).unwrap_err().to_string();
    assert!(err.contains("twice"), "{err}");
    let err = CampaignSpec::load(&dir.path().join("missing.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing.toml"), "{err}");
}

#[test]
fn paper_campaign_has_the_papers_trial_counts() {
    let path = scenes_dir().join("paper.toml");
    let spec = CampaignSpec::load(&path).unwrap();
    assert_eq!(spec.scenes.len(), 20);
    let two = |p: &Path| -> Result<Vec<String>> {
        let stem = p.file_stem().unwrap().to_string_lossy().into_owned();
        Ok(vec![format!("{stem}-a"), format!("{stem}-b")])
    };
    let trials = expand(&spec, &path, &two).unwrap();
    let points = trials.iter().filter(|t| t.kind == TrialKind::GraspPoints).count();
    let robot = trials.iter().filter(|t| t.kind == TrialKind::Robot).count();
    assert_eq!(points, 40 * 3 * 2);
    assert_eq!(robot, 40 * 2);
    assert_eq!(trials.len(), 320);
    match &trials[0].scene {
        SceneRef::File(p) => assert!(p.ends_with("paper/s01.toml"), "{p:?}"),
        other => panic!("expected a scene file, got {other:?}"),
    }
}

#[test]
fn random_campaign_places_every_object_25_times_beside_one_neighbour() {
    let path = scenes_dir().join("random.toml");
    let spec = CampaignSpec::load(&path).unwrap();
    // The paper's setting, objects facing the sensors, is the default and what the file says.
    let random = spec.random.as_ref().unwrap();
    assert_eq!(random.yaw_deg, graspsim::campaign::spec::PAPER_YAW_DEG);
    assert_eq!(random.yaw_deg, graspsim::campaign::RandomSpec::default().yaw_deg);
    let any = CampaignSpec::load(&scenes_dir().join("random_any_yaw.toml")).unwrap();
    assert_eq!(any.random.as_ref().unwrap().yaw_deg, [-90.0, 90.0]);
    assert_eq!(any.seed, spec.seed);
    let never = |p: &Path| -> Result<Vec<String>> { Err(Error::invalid(p, "objects", "no scene files")) };
    let trials = expand(&spec, &path, &never).unwrap();
    // 10 objects × 25 placements = 250 scenes; points 3 modalities × 2 planners, robot 1 × 2.
    assert_eq!(trials.len(), 250 * (6 + 2));
    let mut per_object: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for t in &trials {
        let SceneRef::Random {
            target, neighbours, ..
        } = &t.scene
        else {
            panic!("random scene expected")
        };
        assert_eq!(target, &t.object);
        assert_eq!(neighbours.len(), 1);
        assert_ne!(&neighbours[0], target);
        per_object
            .entry(t.object.clone())
            .or_default()
            .insert(t.scene_name.clone());
    }
    assert_eq!(per_object.len(), 10);
    assert!(per_object.values().all(|scenes| scenes.len() == 25));
    // Placements differ from each other and are the same on every expansion.
    let seeds: BTreeSet<u64> = trials
        .iter()
        .map(|t| match &t.scene {
            SceneRef::Random { placement_seed, .. } => *placement_seed,
            SceneRef::File(_) => unreachable!(),
        })
        .collect();
    assert_eq!(seeds.len(), 250);
    assert_eq!(trials, expand(&spec, &path, &never).unwrap());
}

#[test]
fn seeds_depend_on_scene_modality_and_repetition_only() {
    let dir = tempfile::tempdir().unwrap();
    let trials = small_trials(dir.path());
    let mut by_key: BTreeMap<(String, Modality, u32), BTreeSet<u64>> = BTreeMap::new();
    for t in &trials {
        by_key
            .entry((t.scene_name.clone(), t.modality, t.repetition))
            .or_default()
            .insert(t.seed);
    }
    // Every planner, object and kind of one (scene, modality, repetition) shares one sensing seed…
    assert!(by_key.values().all(|s| s.len() == 1), "{by_key:?}");
    // …and different keys get different seeds.
    let distinct: BTreeSet<u64> = by_key.values().flatten().copied().collect();
    assert_eq!(distinct.len(), by_key.len());
    // Execution seeds do not depend on the planner either.
    for t in &trials {
        for u in &trials {
            if (t.kind, &t.scene_name, &t.object, t.modality, t.repetition)
                == (u.kind, &u.scene_name, &u.object, u.modality, u.repetition)
            {
                assert_eq!(t.exec_seed, u.exec_seed);
            }
        }
    }
    // Another campaign seed changes every seed.
    let path = write(dir.path(), "other.toml", &SMALL.replace("seed = 7", "seed = 8"));
    let other = expand(&CampaignSpec::load(&path).unwrap(), &path, &fake_objects).unwrap();
    assert!(trials.iter().zip(&other).all(|(a, b)| a.seed != b.seed));
}

/// The trial that panics in the fake runs.
const PANICKING_TRIAL: usize = 5;

/// A fake trial: results from the seed alone, a short pseudo-random sleep to shuffle the completion
/// order, and one panic.
fn fake_trial(spec: &TrialSpec) -> TrialRecord {
    let h = graspsim::campaign::seed::splitmix64(spec.seed ^ spec.exec_seed ^ spec.planner.len() as u64);
    std::thread::sleep(Duration::from_micros(h % 3000));
    if spec.trial == PANICKING_TRIAL {
        panic!("fake trial {} exploded", spec.trial);
    }
    let outcome = [
        Outcome::Success,
        Outcome::Missed,
        Outcome::TooWide,
        Outcome::SlippedWhileLifting,
    ][(h % 4) as usize];
    let mut r = TrialRecord::new(spec, outcome);
    r.points_ok = !h.is_multiple_of(3);
    let x = (h % 1000) as f64 / 7000.0;
    r.p1_x = Some(x);
    r.p1_y = Some(-x / 3.0);
    r.p1_z = Some(0.05);
    r.p2_x = Some(x + 0.06);
    r.p2_y = Some(x / 3.0);
    r.p2_z = Some(0.05);
    r.width_m = Some(0.06 + x / 100.0);
    r.centre_error_mm = Some((h % 97) as f64 / 9.0);
    r.axis_error_deg = Some(f64::NAN); // sanitised to an empty cell
    r.plan_ms = Some(h as f64 / 1e15); // a timing: allowed to differ, here it does not matter
    r.detail = format!("fake\nwith a newline {}", h % 10);
    r
}

/// The CSV text without the `*_ms` columns.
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

fn opts(threads: usize, resume: bool) -> RunOptions {
    RunOptions {
        threads,
        resume,
        progress: false,
        trial_timeout: Some(Duration::from_secs(60)),
    }
}

#[test]
fn a_hung_trial_becomes_time_limit_and_the_campaign_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let trials = small_trials(dir.path());
    let out = dir.path().join("hung");
    // Trial 3 never ends (it waits on a channel nobody sends to); the others are quick.
    let (_keep_open, never) = std::sync::mpsc::channel::<()>();
    let never = Mutex::new(never);
    let hanging = move |spec: &TrialSpec| {
        if spec.trial == 3 {
            let _ = never.lock().unwrap().recv();
        }
        fake_trial(spec)
    };
    let options = RunOptions {
        trial_timeout: Some(Duration::from_millis(300)),
        ..opts(2, false)
    };
    let started = std::time::Instant::now();
    let records = run_campaign(&trials, Arc::new(hanging), &out, &options).unwrap();
    assert!(
        started.elapsed() < Duration::from_secs(20),
        "the campaign did not wait for the hung trial"
    );
    assert_eq!(records.len(), trials.len());
    assert!(records.iter().enumerate().all(|(i, r)| r.trial == i));
    assert_eq!(records[3].outcome, Outcome::TimeLimit);
    assert!(records[3].detail.contains("abandoned"), "{}", records[3].detail);
    assert_eq!(
        records.iter().filter(|r| r.outcome == Outcome::TimeLimit).count(),
        1
    );
    // Every other trial ran as without the hang; the file holds one row per trial.
    let reference = reference_run(&trials, &dir.path().join("ref"));
    let got = without_timings(&trials_path(&out));
    let differing: Vec<(&str, &str)> = got
        .lines()
        .zip(reference.lines())
        .filter(|(a, b)| a != b)
        .collect();
    assert_eq!(differing.len(), 1, "{differing:?}");
    assert!(differing[0].0.starts_with("3,"), "{differing:?}");
}

#[test]
fn runs_with_one_and_two_threads_give_the_same_trials_csv() {
    let dir = tempfile::tempdir().unwrap();
    let trials = small_trials(dir.path());
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    let r1 = run_campaign(&trials, Arc::new(fake_trial), &one, &opts(1, false)).unwrap();
    let r2 = run_campaign(&trials, Arc::new(fake_trial), &two, &opts(2, false)).unwrap();
    let (c1, c2) = (
        without_timings(&trials_path(&one)),
        without_timings(&trials_path(&two)),
    );
    assert_eq!(c1, c2);
    assert_eq!(
        c1.lines().count(),
        trials.len() + 1,
        "one line per trial plus the header"
    );
    assert!(
        c1.lines()
            .next()
            .unwrap()
            .starts_with("trial,kind,scene,object,modality,planner,repetition,seed,outcome")
    );
    // Returned in trial order, the panic became `crashed` and the campaign went on.
    assert!(r1.iter().enumerate().all(|(i, r)| r.trial == i));
    assert_eq!(r1.len(), trials.len());
    let crashed: Vec<&TrialRecord> = r2.iter().filter(|r| r.outcome == Outcome::Crashed).collect();
    assert_eq!(crashed.len(), 1);
    assert_eq!(crashed[0].trial, PANICKING_TRIAL);
    assert!(
        crashed[0].detail.contains("fake trial 5 exploded"),
        "{}",
        crashed[0].detail
    );
    assert!(crashed[0].p1_x.is_none() && !crashed[0].points_ok);
    // Sanitised: NaN became an empty cell, the detail is one line; the runner set trial_ms.
    assert!(
        r1.iter()
            .all(|r| r.axis_error_deg.is_none() && !r.detail.contains('\n') && r.trial_ms > 0.0)
    );
    assert!(!c1.contains("NaN"));
}

/// Runs the fake trials into `dir` with 2 threads and returns the final CSV without timings.
fn reference_run(trials: &[TrialSpec], dir: &Path) -> String {
    run_campaign(trials, Arc::new(fake_trial), dir, &opts(2, false)).unwrap();
    without_timings(&trials_path(dir))
}

#[test]
fn resume_after_a_kill_completes_without_duplicates_or_loss() {
    let dir = tempfile::tempdir().unwrap();
    let trials = small_trials(dir.path());
    let reference = reference_run(&trials, &dir.path().join("ref"));

    // Build what a killed run leaves: some rows in completion order, the last one cut mid-line.
    let out = dir.path().join("killed");
    std::fs::create_dir_all(&out).unwrap();
    let full = std::fs::read_to_string(trials_path(&dir.path().join("ref"))).unwrap();
    let mut lines: Vec<&str> = full.lines().collect();
    let header = lines.remove(0);
    let picked = [9usize, 2, 17, 0, 11, 4, 20];
    let mut text = format!("{header}\n");
    for &i in &picked {
        text.push_str(lines[i]);
        text.push('\n');
    }
    let cut = &lines[13][..lines[13].len() / 2];
    text.push_str(cut);
    std::fs::write(trials_path(&out), &text).unwrap();

    let ran = Arc::new(Mutex::new(Vec::new()));
    let counting = {
        let ran = ran.clone();
        move |spec: &TrialSpec| {
            ran.lock().unwrap().push(spec.trial);
            fake_trial(spec)
        }
    };
    let records = run_campaign(&trials, Arc::new(counting), &out, &opts(2, true)).unwrap();
    let mut ran = ran.lock().unwrap().clone();
    ran.sort_unstable();
    let expected: Vec<usize> = (0..trials.len()).filter(|i| !picked.contains(i)).collect();
    assert_eq!(
        ran, expected,
        "exactly the missing trials ran (the cut one included), each once"
    );
    assert_eq!(records.len(), trials.len());
    assert_eq!(without_timings(&trials_path(&out)), reference);

    // Resuming a complete file runs nothing.
    let calls = Arc::new(AtomicUsize::new(0));
    let never = {
        let calls = calls.clone();
        move |spec: &TrialSpec| {
            calls.fetch_add(1, Ordering::SeqCst);
            fake_trial(spec)
        }
    };
    run_campaign(&trials, Arc::new(never), &out, &opts(2, true)).unwrap();
    assert_eq!(calls.load(Ordering::SeqCst), 0);
    assert_eq!(without_timings(&trials_path(&out)), reference);
}

#[test]
fn resume_refuses_another_campaigns_file() {
    let dir = tempfile::tempdir().unwrap();
    let trials = small_trials(dir.path());
    let out = dir.path().join("run");
    reference_run(&trials, &out);
    let path = write(dir.path(), "other.toml", &SMALL.replace("seed = 7", "seed = 8"));
    let other = expand(&CampaignSpec::load(&path).unwrap(), &path, &fake_objects).unwrap();
    let err = run_campaign(&other, Arc::new(fake_trial), &out, &opts(1, true))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("trials.csv") && err.contains("another campaign"),
        "{err}"
    );
    // A file with another header is refused too.
    std::fs::write(trials_path(&out), "a,b,c\n1,2,3\n").unwrap();
    let err = run_campaign(&trials, Arc::new(fake_trial), &out, &opts(1, true))
        .unwrap_err()
        .to_string();
    assert!(err.contains("header"), "{err}");
    // Without --resume the old file is simply replaced.
    run_campaign(&trials, Arc::new(fake_trial), &out, &opts(1, false)).unwrap();
    assert_eq!(
        without_timings(&trials_path(&out)).lines().count(),
        trials.len() + 1
    );
}

/// A hand-made record for the summary tests.
fn rec(
    trial: usize,
    kind: TrialKind,
    object: &str,
    modality: Modality,
    planner: &str,
    outcome: Outcome,
    ok: bool,
) -> TrialRecord {
    let spec = TrialSpec {
        trial,
        kind,
        scene: SceneRef::File(PathBuf::from("s.toml")),
        scene_name: format!("s{trial}"),
        object: object.into(),
        modality,
        planner: planner.into(),
        repetition: 0,
        seed: trial as u64,
        exec_seed: 0,
        calibration_seed: 0,
        gripper: None,
    };
    let mut r = TrialRecord::new(&spec, outcome);
    r.points_ok = ok;
    r
}

/// Dextro: laser 3/4, stereo 4/4, both 2/4 points (paper planner), robot 3/4; Manner: robot all
/// too wide, both 4/4 points; centroid_axis: Dextro both 1/4 points, robot 1/4.
fn hand_made() -> Vec<TrialRecord> {
    use Modality::*;
    use TrialKind::*;
    let mut v = Vec::new();
    let mut push = |kind, object: &str, m, planner: &str, outcome, ok| {
        let n = v.len();
        v.push(rec(n, kind, object, m, planner, outcome, ok));
    };
    for i in 0..4 {
        push(GraspPoints, "Dextro", Laser, "paper", Outcome::Success, i < 3);
        push(GraspPoints, "Dextro", Stereo, "paper", Outcome::Success, true);
        push(
            GraspPoints,
            "Dextro",
            Both,
            "paper",
            if i == 0 {
                Outcome::NoObjectFound
            } else {
                Outcome::Success
            },
            i >= 2,
        );
        push(GraspPoints, "Manner", Both, "paper", Outcome::Success, true);
        push(
            GraspPoints,
            "Dextro",
            Both,
            "centroid_axis",
            Outcome::Success,
            i == 0,
        );
        push(
            Robot,
            "Dextro",
            Both,
            "paper",
            if i < 3 { Outcome::Success } else { Outcome::Missed },
            false,
        );
        push(Robot, "Manner", Both, "paper", Outcome::TooWide, false);
        push(
            Robot,
            "Dextro",
            Both,
            "centroid_axis",
            if i == 0 { Outcome::Success } else { Outcome::Missed },
            false,
        );
    }
    // Timings on the paper/both grasp-points rows: filter 1, 2, 3 (one row without), overall 10, 20, 30.
    let mut t = 0;
    for r in v.iter_mut() {
        if r.kind == GraspPoints
            && r.planner == "paper"
            && r.modality == Both
            && r.object == "Dextro"
            && t < 3
        {
            t += 1;
            r.filter_ms = Some(t as f64);
            r.plan_ms = Some(10.0 * t as f64);
        }
    }
    v
}

fn meta() -> RunMeta {
    let mut m = RunMeta::new("hand", 2009, 2, "graspsim campaign --campaign hand.toml");
    m.explanations.insert(
        "Dextro".into(),
        "the simulated Dextro box is shinier than the real one".into(),
    );
    m
}

#[test]
fn summary_numbers_of_a_hand_made_record_set() {
    let records = hand_made();
    let s = Summary::from_records(&records, &meta());
    assert_eq!(s.trials, 32);
    assert_eq!(s.seed, Some(2009));
    let dextro = &s.table2.per_object["Dextro"];
    assert_eq!(
        (dextro.laser, dextro.stereo, dextro.both),
        (Some(0.75), Some(1.0), Some(0.5))
    );
    assert_eq!(s.table2.per_object["Manner"].laser, None);
    assert_eq!(s.table2.overall.both, Some(6.0 / 8.0));
    assert_eq!(s.table2.overall.laser, Some(0.75));
    assert_eq!(s.counts["table2.per_object.Dextro.laser"], Count { k: 3, n: 4 });
    assert_eq!(s.counts["table2.per_object.Manner.laser"], Count { k: 0, n: 0 });
    assert_eq!(s.table3.per_object["Dextro"], Some(0.75));
    assert_eq!(s.table3.per_object["Manner"], Some(0.0));
    assert_eq!(s.table3.overall, Some(3.0 / 8.0));
    assert_eq!(s.table3.too_large_objects, vec!["Manner".to_string()]);
    assert_eq!(s.table3.overall_without_too_large, Some(0.75));
    assert_eq!(s.table1.filter, Some(2.0));
    assert_eq!(s.table1.overall, Some(20.0));
    assert_eq!(s.table1.mesh, None);
    assert_eq!(s.table1_trials, 3);
    let ca = &s.planners["centroid_axis"];
    assert_eq!(ca.table2_overall.both, Some(0.25));
    assert_eq!(ca.table3_overall, Some(0.25));
    assert_eq!(s.planners["paper"].table3_overall_without_too_large, Some(0.75));
    assert_eq!(s.outcomes["robot"]["paper"]["too_wide"], 4);
    assert_eq!(s.outcomes["grasp_points"]["paper"]["no_object_found"], 1);
    assert_eq!(s.version, env!("CARGO_PKG_VERSION"));
}

#[test]
fn wilson_interval_of_8_out_of_10() {
    let (lo, hi) = wilson(8, 10).unwrap();
    assert_eq!(
        (format!("{lo:.3}"), format!("{hi:.3}")),
        ("0.490".into(), "0.943".into())
    );
}

/// A check side made of hand-made rows: its summary, a run.json naming campaign `hash`, the rows.
fn side(records: Vec<TrialRecord>, hash: &str) -> Run {
    let mut m = meta();
    m.campaign_hash = Some(hash.into());
    Run {
        summary: Summary::from_records(&records, &m),
        summary_path: PathBuf::from("summary.json"),
        meta: m,
        records: Some(records),
    }
}

fn lose(records: &mut [TrialRecord], object: &str, modality: Modality, how_many: usize) {
    for r in records
        .iter_mut()
        .filter(|r| {
            r.object == object && r.modality == modality && r.kind == TrialKind::GraspPoints && r.points_ok
        })
        .take(how_many)
    {
        r.points_ok = false;
    }
}

#[test]
fn paired_check_lists_lost_trials_and_fails_exact_and_small_n() {
    let base = side(hand_made(), "h");
    let same = check(&base, &base, Mode::Exact).unwrap();
    assert_eq!(same.comparison, Comparison::Paired);
    assert!(same.passed() && same.changes.is_empty());
    assert!(same.rates.iter().all(|r| r.discordant == Some((0, 0))));
    // Rates with n = 0 are not compared.
    assert!(
        !same
            .rates
            .iter()
            .any(|r| r.key == "table2.per_object.Manner.laser")
    );

    // One Dextro laser success lost (3/4 → 2/4): n = 4 ≤ 10, so both modes fail; the trial is listed.
    let mut worse = hand_made();
    lose(&mut worse, "Dextro", Modality::Laser, 1);
    let current = side(worse, "h");
    for mode in [Mode::Exact, Mode::Default] {
        let r = check(&current, &base, mode).unwrap();
        assert!(!r.passed(), "{mode:?}");
        let dextro = r
            .rates
            .iter()
            .find(|x| x.key == "table2.per_object.Dextro.laser")
            .unwrap();
        assert_eq!(dextro.discordant, Some((1, 0)));
        assert!((dextro.p - 0.5).abs() < 1e-12 && dextro.fails);
        assert_eq!(r.changes.len(), 1);
        assert!(r.changes[0].lost && r.changes[0].object == "Dextro");
        assert!(render_text(&r).contains("LOST"));
    }

    // Gains never fail, and are listed after losses.
    let mut mixed = hand_made();
    lose(&mut mixed, "Dextro", Modality::Laser, 1);
    if let Some(r) = mixed
        .iter_mut()
        .find(|r| r.kind == TrialKind::GraspPoints && !r.points_ok && r.modality == Modality::Both)
    {
        r.points_ok = true;
    }
    let r = check(&side(mixed, "h"), &base, Mode::Exact).unwrap();
    assert!(r.changes.len() == 2 && r.changes[0].lost && !r.changes[1].lost);
    let mut better = hand_made();
    for r in better.iter_mut().filter(|r| r.kind == TrialKind::GraspPoints) {
        r.points_ok = true;
    }
    let r = check(&side(better, "h"), &base, Mode::Exact).unwrap();
    assert!(r.passed() && !r.changes.is_empty() && r.changes.iter().all(|c| !c.lost));
}

#[test]
fn another_campaign_falls_back_to_fishers_test() {
    let base = side(hand_made(), "h");
    let mut worse = hand_made();
    lose(&mut worse, "Dextro", Modality::Stereo, 4);
    let r = check(&side(worse.clone(), "other"), &base, Mode::Default).unwrap();
    assert!(matches!(r.comparison, Comparison::Unpaired(ref why) if why.contains("campaign")));
    // 4/4 → 0/4: Fisher p = 1/70 < 0.025.
    let d = r
        .rates
        .iter()
        .find(|x| x.key == "table2.per_object.Dextro.stereo")
        .unwrap();
    assert!((d.p - 1.0 / 70.0).abs() < 1e-12 && d.fails && d.discordant.is_none());
    // 3/4 → 2/4 is not significant unpaired, but the exact mode fails on any lower rate.
    let mut slightly = hand_made();
    lose(&mut slightly, "Dextro", Modality::Laser, 1);
    assert!(
        check(&side(slightly.clone(), "other"), &base, Mode::Default)
            .unwrap()
            .passed()
    );
    assert!(
        !check(&side(slightly, "other"), &base, Mode::Exact)
            .unwrap()
            .passed()
    );
    // Another seed is not the same trials either.
    let mut other_seed = side(hand_made(), "h");
    other_seed.meta.seed = Some(1);
    assert!(matches!(
        check(&other_seed, &base, Mode::Exact).unwrap().comparison,
        Comparison::Unpaired(_)
    ));
}

#[test]
fn a_malformed_baseline_is_an_error_naming_the_key() {
    let base = side(hand_made(), "h");
    let current = side(hand_made(), "h");
    let bad = |edit: &dyn Fn(&mut Summary)| {
        let mut b = base.clone();
        edit(&mut b.summary);
        check(&current, &b, Mode::Default).unwrap_err().to_string()
    };
    // A documented rate raised to 100 % disagrees with its count.
    let e = bad(&|s| s.table3.overall = Some(1.0));
    assert!(e.contains("table3.overall") && e.contains("k/n"), "{e}");
    let e = bad(&|s| s.table2.overall.laser = Some(1.5));
    assert!(e.contains("table2.overall.laser") && e.contains("[0, 1]"), "{e}");
    let e = bad(&|s| {
        s.counts
            .insert("table3.per_object.Dextro".into(), Count { k: 5, n: 4 });
    });
    assert!(
        e.contains("counts.table3.per_object.Dextro") && e.contains("k ≤ n"),
        "{e}"
    );
    let e = bad(&|s| {
        s.counts.remove("table3.overall");
    });
    assert!(e.contains("table3.overall") && e.contains("count"), "{e}");
    // Counts that trials.csv does not give.
    let e = bad(&|s| {
        s.counts.insert("table3.overall".into(), Count { k: 4, n: 8 });
        s.table3.overall = Some(0.5);
    });
    assert!(
        e.contains("counts.table3.overall") && e.contains("trials.csv"),
        "{e}"
    );
    // A key missing from the current run fails.
    let mut missing = side(hand_made(), "other");
    missing.summary.counts.remove("table3.per_object.Dextro");
    missing.summary.table3.per_object.remove("Dextro");
    let r = check(&missing, &base, Mode::Default).unwrap();
    let d = r
        .rates
        .iter()
        .find(|x| x.key == "table3.per_object.Dextro")
        .unwrap();
    assert!(d.fails && d.current.is_none());
}

fn is_png(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{path:?}");
    let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png).unwrap();
    (img.width(), img.height())
}

#[test]
fn report_files_are_written_and_rebuilt_from_trials_csv() {
    let dir = tempfile::tempdir().unwrap();
    let records = hand_made();
    graspsim::campaign::record::write_trials_atomic(&trials_path(dir.path()), &records).unwrap();
    let summary = report::write_report(dir.path(), &records, &meta()).unwrap();

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap()).unwrap();
    for key in common::TABLE1_STEPS {
        assert!(json["table1"].get(key).is_some(), "table1.{key}");
    }
    for m in ["laser", "stereo", "both"] {
        assert!(
            json["table2"]["per_object"]["Dextro"][m].is_number(),
            "table2.per_object.Dextro.{m}"
        );
        assert!(json["table2"]["overall"].get(m).is_some(), "table2.overall.{m}");
    }
    assert_eq!(json["table2"]["per_object"]["Dextro"]["laser"], 0.75);
    assert_eq!(json["table3"]["per_object"]["Dextro"], 0.75);
    assert_eq!(json["table3"]["overall"], 0.375);
    assert_eq!(json["table3"]["overall_without_too_large"], 0.75);
    assert_eq!(json["trials"], 32);
    assert_eq!(json["seed"], 2009);
    assert_eq!(json["version"], env!("CARGO_PKG_VERSION"));
    assert!(json["planners"]["centroid_axis"]["table3_overall"].is_number());
    assert!(json["counts"]["table3.overall"]["n"] == 8);

    let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    for needle in [
        "## Table 1",
        "## Table 2",
        "## Table 3",
        "| Dextro |",
        "75 % [30, 95] (3/4)",
        "## Planner comparison",
        "## Outcomes per object, planner and modality",
        "## Where the simulation disagrees with the paper",
        "the simulated Dextro box is shinier",
        "graspsim campaign --campaign hand.toml",
        "seed:     2009",
        "figures/table2.png",
    ] {
        assert!(md.contains(needle), "report.md lacks {needle:?}:\n{md}");
    }
    // Dextro both 2/4: the paper's 100 % lies above the interval [15, 85].
    assert!(
        md.contains("- **Dextro**: the simulated Dextro box is shinier than the real one\n"),
        "{md}"
    );
    assert!(
        md.contains("\n  - Table 2, both: simulation 50 % [15, 85] (2/4), paper 100 %.\n"),
        "{md}"
    );

    for (file, _) in graspsim::report::figures::FIGURES {
        let (w, h) = is_png(&dir.path().join("figures").join(file));
        assert!(w >= 800 && h >= 400, "{file}: {w}×{h}");
    }

    // Rebuilding from trials.csv (and run.json) gives the same summary and report.
    std::fs::remove_file(dir.path().join("summary.json")).unwrap();
    std::fs::remove_file(dir.path().join("report.md")).unwrap();
    let rebuilt = report::rebuild_report(dir.path()).unwrap();
    assert_eq!(rebuilt, summary);
    assert_eq!(std::fs::read_to_string(dir.path().join("report.md")).unwrap(), md);
    assert_eq!(Summary::load(&dir.path().join("summary.json")).unwrap(), summary);
}

#[test]
fn campaign_to_report_end_to_end_with_fake_trials() {
    let dir = tempfile::tempdir().unwrap();
    let trials = small_trials(dir.path());
    let out = dir.path().join("out");
    let records = run_campaign(&trials, Arc::new(fake_trial), &out, &opts(2, false)).unwrap();
    let summary = report::write_report(&out, &records, &meta()).unwrap();
    assert_eq!(summary.trials as usize, trials.len());
    assert_eq!(summary.outcomes["grasp_points"]["paper"].get("crashed"), Some(&1));
    let rebuilt = report::rebuild_report(&out).unwrap();
    // Only the timing means may differ (they do not here: rebuilt from the same rows).
    assert_eq!(rebuilt, summary);
    let err = report::rebuild_report(&dir.path().join("nowhere"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("trials.csv"), "{err}");
}

#[test]
fn planners_are_compared_with_paper_on_the_same_trials() {
    // Each round of hand_made() (8 rows) is one scene, so the planners' rows pair up.
    let mut records = hand_made();
    for (i, r) in records.iter_mut().enumerate() {
        r.scene = format!("x{}", i / 8);
    }
    let rows = graspsim::report::check::planner_pairs(&records);
    assert_eq!(rows.len(), 2, "{rows:?}");
    let t2 = rows.iter().find(|r| r.family == "table2_overall.both").unwrap();
    // Dextro both: paper right in rounds 2, 3; centroid_axis in round 0.
    assert_eq!(
        (t2.planner.as_str(), t2.n, t2.only_paper, t2.only_other),
        ("centroid_axis", 4, 2, 1)
    );
    assert!((t2.p_worse - 0.5).abs() < 1e-12 && (t2.p_better - 0.875).abs() < 1e-12);
    let t3 = rows.iter().find(|r| r.family == "table3_overall").unwrap();
    assert_eq!((t3.n, t3.only_paper, t3.only_other), (4, 2, 0));
    assert!((t3.p_worse - 0.25).abs() < 1e-12 && t3.p_better == 1.0);
    let md = graspsim::report::check::render_planner_pairs_markdown(&records);
    assert!(
        md.contains("| centroid_axis | table3_overall | 4 | 2 | 0 | 0.2500 | 1.0000 |"),
        "{md}"
    );
}
