//! Every results folder is one experiment (issue 28): fingerprints that refuse mixing, complete
//! or labelled-partial reports, locks, no panic or hang on the cases the issue lists, external
//! planners in their own process group, and models found without the clone. Every case runs
//! graspsim as a child process killed after a bound, so a hang fails instead of blocking.
#![cfg(feature = "sim")] // needs the graspsim binary

mod common;
use common::cli::{ok, refused, stderr, stdout};
use common::results::{read_json, write_json};
use common::{copy_tree, root};

use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

/// graspsim in `cwd`, `env` added, failing the test when it still runs after `limit_s` seconds.
fn graspsim_env(args: &[&str], cwd: &Path, env: &[(&str, &str)], limit_s: u64) -> Output {
    common::cli::graspsim_limited(args, cwd, env, Duration::from_secs(limit_s))
}

/// graspsim in `cwd`, failing the test when it still runs after 120 s.
fn graspsim(args: &[&str], cwd: &Path) -> Output {
    graspsim_env(args, cwd, &[], 120)
}

/// A two-trial campaign (laser grasp points of scene s06) in `d/two.toml` and the shipped models
/// copied to `d/models` (so a test may change one).
fn setup(d: &Path) {
    std::fs::write(
        d.join("two.toml"),
        format!(
            "name = \"two\"\nseed = 3\nscenes = [\"{}\"]\n[points]\nmodalities = [\"laser\"]\nplanners = [\"paper\"]\n",
            root().join("scenes/paper/s06.toml").display()
        ),
    )
    .unwrap();
    copy_tree(&root().join("models"), &d.join("models"));
}

/// `campaign --campaign CAMPAIGN --models models --out OUT` plus `extra`, in `d`.
fn run_in(d: &Path, campaign: &str, out: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "campaign",
        "--campaign",
        campaign,
        "--models",
        "models",
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    graspsim(&args, d)
}

/// [`run_in`] with `two.toml`.
fn run_two(d: &Path, out: &str, extra: &[&str]) -> Output {
    run_in(d, "two.toml", out, extra)
}

/// Keeps the header and the first row of `res/trials.csv`: an interrupted run.
fn interrupt(d: &Path, res: &str) {
    let path = d.join(res).join("trials.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let kept: Vec<&str> = text.lines().take(2).collect();
    std::fs::write(&path, format!("{}\n", kept.join("\n"))).unwrap();
}

#[test]
fn a_resume_across_a_changed_override_model_file_or_campaign_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    setup(d);
    ok(&run_two(d, "res", &[]));
    let run = read_json(&d.join("res/run.json"));
    assert_eq!(run["fingerprint"]["seed"], 3, "{run}");
    assert!(
        run["fingerprint"]["models"]["grippers/ottobock_calliper.toml"].is_string(),
        "{run}"
    );
    assert!(
        run["fingerprint"]["models_source"]
            .as_str()
            .unwrap()
            .contains("--models")
    );
    assert_eq!(run["parts"].as_array().unwrap().len(), 1);
    assert_eq!(run["planned_trials"].as_str().unwrap().len(), 16);
    let full = std::fs::read_to_string(d.join("res/trials.csv")).unwrap();

    interrupt(d, "res");
    let o = run_two(d, "res", &["--resume", "--set", "gripper.finger_friction*=0.7"]);
    refused(&o, &["run.json", "fingerprint", "--set overrides", "--force"]);

    let gripper = d.join("models/grippers/ottobock_calliper.toml");
    let original = std::fs::read_to_string(&gripper).unwrap();
    std::fs::write(&gripper, format!("{original}\n# an edit\n")).unwrap();
    let o = run_two(d, "res", &["--resume"]);
    refused(&o, &["models file grippers/ottobock_calliper.toml"]);
    std::fs::write(&gripper, &original).unwrap();

    let campaign = std::fs::read_to_string(d.join("two.toml")).unwrap();
    std::fs::write(d.join("two.toml"), format!("# edited\n{campaign}")).unwrap();
    let o = run_two(d, "res", &["--resume"]);
    refused(&o, &["the campaign file differs"]);
    std::fs::write(d.join("two.toml"), &campaign).unwrap();

    let o = run_two(d, "res", &["--resume", "--seed", "4"]);
    refused(&o, &["the seed differs (3 vs 4)"]);

    // The same experiment resumes, and gives the rows of the uninterrupted run.
    let o = run_two(d, "res", &["--resume"]);
    ok(&o);
    // The columns up to sim_time_s (before `detail` and the timing columns).
    let strip_timing = |t: &str| -> Vec<String> {
        t.lines()
            .map(|l| l.splitn(27, ',').take(26).collect::<Vec<_>>().join(","))
            .collect()
    };
    assert_eq!(
        strip_timing(&std::fs::read_to_string(d.join("res/trials.csv")).unwrap()),
        strip_timing(&full)
    );
    assert_eq!(
        read_json(&d.join("res/run.json"))["parts"]
            .as_array()
            .unwrap()
            .len(),
        2
    );

    // A folder of an older graspsim (no fingerprint) cannot be resumed: its experiment is unknown.
    let mut run = read_json(&d.join("res/run.json"));
    run.as_object_mut().unwrap().remove("fingerprint");
    write_json(&d.join("res/run.json"), &run);
    interrupt(d, "res");
    let o = run_two(d, "res", &["--resume"]);
    refused(&o, &["run.json", "fingerprint", "unknown", "--force"]);
    // --force starts over.
    ok(&run_two(d, "res", &["--force"]));
}

#[test]
fn a_report_of_rows_from_another_experiment_or_campaign_is_refused_and_partial_is_labelled() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    setup(d);
    ok(&run_two(d, "res", &[]));
    let run_path = d.join("res/run.json");
    let run = read_json(&run_path);
    ok(&graspsim(&["report", "res"], d));

    // A part of the folder ran with another model file, override or campaign file.
    for (field, value, words) in [
        ("models", None, "models file grippers/ottobock_calliper.toml"),
        (
            "overrides",
            Some(serde_json::json!(["gripper.finger_friction*=0.7"])),
            "--set overrides",
        ),
        (
            "campaign_sha256",
            Some(serde_json::json!("00".repeat(32))),
            "campaign file differs",
        ),
    ] {
        let mut changed = run.clone();
        let part = &mut changed["parts"][0];
        match value {
            Some(v) => part[field] = v,
            None => part["models"]["grippers/ottobock_calliper.toml"] = serde_json::json!("11".repeat(32)),
        }
        write_json(&run_path, &changed);
        let o = graspsim(&["report", "res"], d);
        refused(&o, &["run.json", "parts[0]", words]);
    }
    write_json(&run_path, &run);

    let trials = d.join("res/trials.csv");
    let text = std::fs::read_to_string(&trials).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // A header alone, and a missing row: refused, unless --partial, which labels the report.
    std::fs::write(&trials, format!("{}\n", lines[0])).unwrap();
    refused(
        &graspsim(&["report", "res"], d),
        &["trials.csv", "rows", "--partial"],
    );
    std::fs::write(&trials, format!("{}\n{}\n", lines[0], lines[1])).unwrap();
    refused(
        &graspsim(&["report", "res"], d),
        &["a row for each of the 2 planned trials, found 1", "--resume"],
    );
    ok(&graspsim(&["report", "res", "--partial"], d));
    let md = std::fs::read_to_string(d.join("res/report.md")).unwrap();
    assert!(md.matches("*partial: 1 of 2 trials*").count() >= 3, "{md}");

    // A row of another campaign (another scene under the same trial number) and a trial beyond
    // the plan: refused even with --partial.
    let with = |line: &str, column: usize, value: &str| {
        let mut cells: Vec<&str> = line.splitn(9, ',').collect(); // the identity columns, then the rest
        cells[column] = value;
        cells.join(",")
    };
    let foreign = with(lines[2], 3, "Koala"); // the object column
    assert_ne!(foreign, lines[2]);
    std::fs::write(&trials, format!("{}\n{}\n{foreign}\n", lines[0], lines[1])).unwrap();
    refused(
        &graspsim(&["report", "res", "--partial"], d),
        &["line 3", "a row of another campaign"],
    );
    let extra = with(lines[2], 0, "7");
    std::fs::write(&trials, format!("{}\n{}\n{extra}\n", lines[0], lines[1])).unwrap();
    refused(&graspsim(&["report", "res", "--partial"], d), &["found trial 7"]);
}

#[test]
fn a_resume_runs_again_a_row_no_finished_trial_can_have() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    setup(d);
    ok(&run_two(d, "res", &[]));
    let trials = d.join("res/trials.csv");
    let text = std::fs::read_to_string(&trials).unwrap();
    let lines: Vec<String> = text.lines().map(str::to_string).collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let mut nan: Vec<String> = lines[1].split(',').map(str::to_string).collect();
    nan[col("centre_error_mm")] = "NaN".into();
    let mut unknown: Vec<String> = lines[2].split(',').map(str::to_string).collect();
    unknown[col("outcome")] = "exploded".into();
    std::fs::write(
        &trials,
        format!("{}\n{}\n{}\n", lines[0], nan.join(","), unknown.join(",")),
    )
    .unwrap();
    let o = run_two(d, "res", &["--resume"]);
    ok(&o);
    let e = stderr(&o);
    assert!(
        e.contains("non-finite `centre_error_mm`") && e.contains("`exploded`"),
        "{e}"
    );
    let now = std::fs::read_to_string(&trials).unwrap();
    assert!(!now.contains("NaN") && !now.contains("exploded"), "{now}");
    assert_eq!(now.lines().count(), 3, "{now}");
}

#[test]
fn check_and_baseline_across_a_changed_override_model_file_or_campaign_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    setup(d);
    ok(&run_two(d, "a", &[]));
    ok(&run_two(d, "same", &[]));
    ok(&run_two(d, "set", &["--set", "gripper.finger_friction*=0.7"]));
    let gripper = d.join("models/grippers/ottobock_calliper.toml");
    let original = std::fs::read_to_string(&gripper).unwrap();
    std::fs::write(&gripper, format!("{original}\n# an edit\n")).unwrap();
    ok(&run_two(d, "model", &[]));
    std::fs::write(&gripper, &original).unwrap();
    let campaign = std::fs::read_to_string(d.join("two.toml")).unwrap();
    std::fs::write(
        d.join("other.toml"),
        format!("# another campaign file\n{campaign}"),
    )
    .unwrap();
    ok(&graspsim(
        &[
            "campaign",
            "--campaign",
            "other.toml",
            "--models",
            "models",
            "--out",
            "other",
        ],
        d,
    ));

    let o = graspsim(&["check", "same", "--baseline", "a", "--exact"], d);
    ok(&o);
    assert!(stdout(&o).starts_with("same experiment\n"), "{}", stdout(&o));
    for (run, words) in [
        (
            "set",
            "same campaign, other configuration: the --set overrides differ",
        ),
        (
            "model",
            "same campaign, other configuration: the models file grippers/ottobock_calliper.toml differs",
        ),
        ("other", "different campaigns: the campaign file differs"),
    ] {
        let o = graspsim(&["check", run, "--baseline", "a"], d);
        refused(&o, &["fingerprint", words, "--across"]);
        let o = graspsim(&["check", run, "--baseline", "a", "--across"], d);
        assert!(o.status.code() != Some(2), "{}", stderr(&o));
        assert!(stdout(&o).starts_with(words), "{}", stdout(&o));
    }

    ok(&graspsim(
        &["baseline", "a", "--reason", "first", "--out", "base"],
        d,
    ));
    for (run, words) in [
        ("set", "--set overrides"),
        ("model", "models file grippers/ottobock_calliper.toml"),
        ("other", "campaign file differs"),
    ] {
        let o = graspsim(&["baseline", run, "--reason", "r", "--out", "base"], d);
        refused(&o, &["fingerprint", words, "--force"]);
    }
    ok(&graspsim(
        &["baseline", "same", "--reason", "again", "--out", "base"],
        d,
    ));
    ok(&graspsim(
        &[
            "baseline",
            "set",
            "--reason",
            "on purpose",
            "--out",
            "base",
            "--force",
        ],
        d,
    ));
    let meta = read_json(&d.join("base/run.json"));
    assert_eq!(meta["baseline_reason"], "on purpose");
}

/// `merge` compares the shards' fingerprints as `--resume` does: a shard run with another `--set`,
/// a changed models file or an edited campaign file is refused, naming the shard and the part.
/// The merge of matching shards (one scene each) is one experiment with the single run (`check
/// --exact`), and it, like each shard, passes `report`'s completeness check (a shard records the
/// whole campaign's planned trials; before, `report` refused both).
#[test]
fn a_merge_across_a_changed_override_model_file_or_campaign_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    setup(d);
    let campaign = format!(
        "name = \"pair\"\nseed = 3\nscenes = [\"{}\", \"{}\"]\n[points]\nmodalities = [\"laser\"]\nplanners = [\"paper\"]\n",
        root().join("scenes/paper/s06.toml").display(),
        root().join("scenes/paper/s03.toml").display()
    );
    std::fs::write(d.join("pair.toml"), &campaign).unwrap();
    let run = |out: &str, extra: &[&str]| run_in(d, "pair.toml", out, extra);
    ok(&run("single", &[]));
    ok(&run("s1", &["--shard", "1/2"]));
    ok(&run("s2", &["--shard", "2/2"]));
    ok(&run(
        "s2set",
        &["--shard", "2/2", "--set", "gripper.finger_friction*=0.7"],
    ));
    let gripper = d.join("models/grippers/ottobock_calliper.toml");
    let original = std::fs::read_to_string(&gripper).unwrap();
    std::fs::write(&gripper, format!("{original}\n# an edit\n")).unwrap();
    ok(&run("s2model", &["--shard", "2/2"]));
    std::fs::write(&gripper, &original).unwrap();
    std::fs::write(d.join("pair.toml"), format!("# edited\n{campaign}")).unwrap();
    ok(&run("s2campaign", &["--shard", "2/2"]));
    std::fs::write(d.join("pair.toml"), &campaign).unwrap();

    for (shard, words) in [
        (
            "s2set",
            "same campaign, other configuration: the --set overrides differ",
        ),
        (
            "s2model",
            "same campaign, other configuration: the models file grippers/ottobock_calliper.toml differs",
        ),
        ("s2campaign", "different campaigns: the campaign file differs"),
    ] {
        let o = graspsim(&["merge", "m", "s1", shard], d);
        refused(&o, &[&format!("{shard}/run.json"), "fingerprint", words]);
        assert!(!d.join("m/trials.csv").exists(), "{shard}: nothing written");
    }
    // A shard of a graspsim before fingerprints is refused too.
    std::fs::create_dir(d.join("old")).unwrap();
    std::fs::copy(d.join("s2/trials.csv"), d.join("old/trials.csv")).unwrap();
    let mut meta = read_json(&d.join("s2/run.json"));
    meta.as_object_mut().unwrap().remove("fingerprint");
    write_json(&d.join("old/run.json"), &meta);
    refused(
        &graspsim(&["merge", "m", "s1", "old"], d),
        &["old/run.json", "fingerprint", "found none"],
    );

    ok(&graspsim(&["merge", "m", "s2", "s1"], d));
    let o = graspsim(&["check", "m", "--baseline", "single", "--exact"], d);
    ok(&o);
    assert!(stdout(&o).starts_with("same experiment\n"), "{}", stdout(&o));
    let merged = read_json(&d.join("m/run.json"));
    let single = read_json(&d.join("single/run.json"));
    assert_eq!(merged["planned_trials"], single["planned_trials"]);
    assert_eq!(merged["parts"].as_array().unwrap().len(), 2, "{merged}");
    for folder in ["m", "s1", "s2"] {
        ok(&graspsim(&["report", folder], d));
    }
    let shard = read_json(&d.join("s1/run.json"));
    assert_eq!(shard["planned_trials"], single["planned_trials"]);
    assert!(shard["shard_trials"].as_u64().unwrap() < single["trial_count"].as_u64().unwrap());
}

#[test]
fn baseline_refuses_a_folder_a_campaign_holds_and_the_lock_clears_stale_temporaries() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    setup(d);
    ok(&run_two(d, "a", &[]));
    std::fs::create_dir(d.join("base")).unwrap();
    let lock = graspsim::campaign::runner::DirLock::acquire(&d.join("base")).unwrap();
    let o = graspsim(&["baseline", "a", "--reason", "r", "--out", "base"], d);
    refused(
        &o,
        &[".graspsim.lock", &format!("process {}", std::process::id())],
    );
    assert!(!d.join("base/trials.csv").exists());
    drop(lock);
    // A killed writer's temporary files go when the next run takes the lock.
    std::fs::write(d.join("a/summary.json.999999999.tmp"), "torn").unwrap();
    std::fs::write(d.join("a/figures/table2.png.999999999.tmp"), "torn").unwrap();
    std::fs::write(d.join("a/keep.tmp"), "not ours").unwrap();
    ok(&graspsim(&["report", "a"], d));
    assert!(!d.join("a/summary.json.999999999.tmp").exists());
    assert!(!d.join("a/figures/table2.png.999999999.tmp").exists());
    assert!(d.join("a/keep.tmp").exists());
}

#[test]
fn check_refuses_a_summary_of_another_campaign_beside_the_rows_unknown_keys_and_huge_counts() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    setup(d);
    ok(&run_two(d, "a", &[]));
    ok(&run_two(d, "b", &[]));
    // b's summary replaced by another campaign's (the committed baseline): checked unpaired
    // against a summary alone, its counts do not count b's rows.
    std::fs::copy(
        root().join("results/baseline/summary.json"),
        d.join("b/summary.json"),
    )
    .unwrap();
    std::fs::copy(root().join("results/baseline/summary.json"), d.join("alone.json")).unwrap();
    let o = graspsim(&["check", "b", "--baseline", "alone.json", "--across"], d);
    refused(&o, &["b/summary.json", "the count of the trials.csv beside it"]);

    let mut s = read_json(&d.join("alone.json"));
    s["counts"]["table9.bogus"] = serde_json::json!({"k": 1, "n": 2});
    write_json(&d.join("bogus.json"), &s);
    let o = graspsim(&["check", "a", "--baseline", "bogus.json", "--across"], d);
    refused(&o, &["bogus.json", "counts.table9.bogus", "documented"]);

    // A count of 10^18 trials: refused at once, before any loop over it.
    let mut s = read_json(&d.join("alone.json"));
    s["counts"]["table3.overall"] =
        serde_json::json!({"k": 500_000_000_000_000_000u64, "n": 1_000_000_000_000_000_000u64});
    s["table3"]["overall"] = serde_json::json!(0.5);
    write_json(&d.join("huge.json"), &s);
    let started = std::time::Instant::now();
    let o = graspsim_env(&["check", "a", "--baseline", "huge.json", "--across"], d, &[], 20);
    refused(&o, &["huge.json", "counts.table3.overall", "n ≤ 1000000"]);
    assert!(started.elapsed() < Duration::from_secs(20));
}

#[test]
fn durations_beyond_a_week_or_not_finite_are_refused_naming_the_option_or_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    setup(d);
    graspsim::io::write_cloud(
        &d.join("c.pcd"),
        &graspsim::cloud::PointCloud::from_points(vec![graspsim::math::Point3::new(0.0, 0.0, 0.5); 10]),
        graspsim::io::Encoding::Binary,
    )
    .unwrap();
    for bad in ["1e20", "2e19", "inf", "NaN", "604801"] {
        let o = graspsim(&["plan", "c.pcd", "--planner-timeout-s", bad], d);
        refused(&o, &["--planner-timeout-s", "604800"]);
        let o = run_two(d, "res", &["--trial-timeout-s", bad]);
        refused(&o, &["--trial-timeout-s", "604800"]);
    }
    let campaign = std::fs::read_to_string(d.join("two.toml"))
        .unwrap()
        .replace("planners = [\"paper\"]", "planners = [\"ext\"]");
    for bad in ["1e20", "604801.0", "0.0"] {
        std::fs::write(
            d.join("ext.toml"),
            format!("{campaign}[planners.ext]\ncommand = [\"true\"]\ntimeout_s = {bad}\n"),
        )
        .unwrap();
        let o = graspsim(&["campaign", "--campaign", "ext.toml", "--out", "ext"], d);
        refused(&o, &["ext.toml", "planners.ext.timeout_s", "604800"]);
    }
}

/// A finite cloud whose values span 1e-40 .. 1e38 around a real table and box: the table
/// search's raster overflowed (index out of bounds in src/segment/table.rs). Stated result: a
/// plan (exit 0); the extreme points share the edge cells of the table search and never reach
/// an object.
#[test]
fn a_finite_cloud_spanning_1e_minus_40_to_1e38_gives_a_plan() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut points = Vec::new();
    for i in 0..60 {
        for j in 0..60 {
            points.push(graspsim::math::Point3::new(
                -0.3 + i as f64 * 0.01,
                -0.3 + j as f64 * 0.01,
                0.0,
            ));
        }
    }
    for i in 0..10 {
        for j in 0..10 {
            for k in 0..10 {
                points.push(graspsim::math::Point3::new(
                    -0.03 + i as f64 * 0.006,
                    -0.03 + j as f64 * 0.006,
                    0.01 + k as f64 * 0.01,
                ));
            }
        }
    }
    for (x, y, z) in [
        (1e38, 1e38, 0.0),
        (-1e38, -1e38, 0.0),
        (1e-40, 1e38, 1e-40),
        (-1e38, 1e-40, 1e38),
        (1e30, -1e30, -1e38),
    ] {
        for _ in 0..30 {
            points.push(graspsim::math::Point3::new(x, y, z));
        }
    }
    let mut cloud = graspsim::cloud::PointCloud::from_points(points);
    cloud.viewpoint = Some(graspsim::math::Point3::new(0.0, -0.8, 0.8));
    graspsim::io::write_cloud(&d.join("wide.pcd"), &cloud, graspsim::io::Encoding::Binary).unwrap();
    let o = graspsim(&["plan", "wide.pcd", "--out", "plan.json"], d);
    ok(&o);
    assert!(d.join("plan.json").exists());
}

#[test]
fn a_full_stdout_exits_2_and_a_closed_pipe_ends_by_sigpipe() {
    use std::os::unix::process::ExitStatusExt;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    setup(d);
    ok(&run_two(d, "a", &[]));
    let wait = |mut child: std::process::Child| {
        let start = std::time::Instant::now();
        loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            assert!(start.elapsed() < Duration::from_secs(60), "still running");
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
    let err = std::fs::File::create(d.join("err.txt")).unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_graspsim"))
        .args(["check", "a", "--baseline", "a"])
        .current_dir(d)
        .stdout(full)
        .stderr(err)
        .spawn()
        .unwrap();
    let status = wait(child);
    let e = std::fs::read_to_string(d.join("err.txt")).unwrap();
    assert_eq!(status.code(), Some(2), "{e}");
    assert!(
        e.contains("writing to standard output") && !e.contains("panicked"),
        "{e}"
    );

    let mut child = Command::new(env!("CARGO_BIN_EXE_graspsim"))
        .args(["check", "a", "--baseline", "a"])
        .current_dir(d)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader is gone before graspsim writes
    let status = wait(child);
    assert_eq!(status.signal(), Some(libc::SIGPIPE), "{status:?}");
}

fn alive(pid: i32) -> bool {
    // SAFETY: signal 0 only checks that the process exists.
    unsafe { libc::kill(pid, 0) == 0 }
}

/// An external planner that starts a child and ignores SIGTERM, and never replies: after
/// graspsim gives up on it (the reply timeout) and exits, neither is left running.
#[test]
fn an_external_planner_that_forks_and_ignores_sigterm_leaves_nothing_running() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    graspsim::io::write_cloud(
        &d.join("c.pcd"),
        &graspsim::cloud::PointCloud::from_points(vec![graspsim::math::Point3::new(0.0, 0.0, 0.5); 10]),
        graspsim::io::Encoding::Binary,
    )
    .unwrap();
    std::fs::write(
        d.join("p.sh"),
        "trap '' TERM\nsleep 300 </dev/null >/dev/null 2>&1 &\necho $! > child.pid\necho $$ > self.pid\nwhile true; do sleep 1; done\n",
    )
    .unwrap();
    let o = graspsim_env(
        &[
            "plan",
            "c.pcd",
            "--planner",
            "exec:sh p.sh",
            "--planner-timeout-s",
            "2",
        ],
        d,
        &[],
        60,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let pid = |f: &str| {
        std::fs::read_to_string(d.join(f))
            .unwrap()
            .trim()
            .parse::<i32>()
            .unwrap()
    };
    let (child, planner) = (pid("child.pid"), pid("self.pid"));
    let start = std::time::Instant::now();
    while (alive(child) || alive(planner)) && start.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let left = (alive(child), alive(planner));
    for p in [child, planner] {
        // SAFETY: ends what the test's planner started, if it is still there.
        unsafe { libc::kill(p, libc::SIGKILL) };
    }
    assert_eq!(
        left,
        (false, false),
        "the planner's child or the planner outlived graspsim"
    );
}

#[test]
fn external_commands_are_printed_before_the_first_trial_and_no_external_refuses_them() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    setup(d);
    let campaign = std::fs::read_to_string(d.join("two.toml"))
        .unwrap()
        .replace("planners = [\"paper\"]", "planners = [\"ext\"]");
    std::fs::write(
        d.join("ext.toml"),
        format!("{campaign}[planners.ext]\ncommand = [\"sh\", \"./gone.sh\"]\ntimeout_s = 5\n"),
    )
    .unwrap();
    std::fs::write(d.join("gone.sh"), "exit 3\n").unwrap();
    let o = graspsim(
        &[
            "campaign",
            "--campaign",
            "ext.toml",
            "--out",
            "ext",
            "--no-external",
        ],
        d,
    );
    refused(&o, &["ext.toml", "planners", "--no-external", "[planners.ext]"]);
    assert!(!d.join("ext/trials.csv").exists());
    let o = graspsim(&["campaign", "--campaign", "ext.toml", "--out", "ext"], d);
    ok(&o);
    let e = stderr(&o);
    let line = e
        .lines()
        .find(|l| l.starts_with("external planner `ext` will run: /"))
        .unwrap_or_else(|| panic!("{e}"));
    assert!(line.ends_with("/sh ") || line.contains("/sh "), "{line}");
    assert!(line.contains("gone.sh"), "{line}");
}

#[test]
fn the_binary_alone_runs_the_paper_campaign_from_exported_models_and_the_embedded_one() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir_all(d.join("bin")).unwrap();
    std::fs::create_dir_all(d.join("work")).unwrap();
    let exe = d.join("bin/graspsim");
    std::fs::copy(env!("CARGO_BIN_EXE_graspsim"), &exe).unwrap();
    let home = d.join("home");
    let home = home.to_str().unwrap();
    let work = d.join("work");
    let run = |args: &[&str], env: &[(&str, &str)]| {
        common::output_within(
            Command::new(&exe)
                .args(args)
                .current_dir(&work)
                .env_remove("GRASPSIM_MODELS")
                .env_remove("XDG_CACHE_HOME")
                .env("HOME", home)
                .envs(env.iter().copied()),
            Duration::from_secs(300),
        )
        .expect("finishes")
    };
    // One scene of the paper's twenty keeps the test short; the campaign is the paper's.
    let one = "campaign.scenes=[\"paper/s01.toml\"]";
    ok(&run(&["models", "export", "m"], &[]));
    assert!(work.join("m/grippers/ottobock_calliper.toml").exists() && work.join("m/objects").is_dir());
    refused(&run(&["models", "export", "m"], &[]), &["m/", "already"]);
    ok(&run(&["scenes", "export", "s"], &[]));
    assert!(work.join("s/paper.toml").exists() && work.join("s/paper/s20.toml").exists());
    let o = run(
        &[
            "campaign",
            "--campaign",
            "s/paper.toml",
            "--models",
            "m",
            "--out",
            "exported",
            "--set",
            one,
        ],
        &[],
    );
    ok(&o);
    let meta = read_json(&work.join("exported/run.json"));
    assert_eq!(meta["fingerprint"]["models_source"], "--models m");
    // No clone in reach, no campaign named: the embedded paper campaign on the embedded models,
    // the same experiment as the exported copy (but for where the files came from).
    let o = run(&["campaign", "--out", "embedded", "--set", one], &[]);
    ok(&o);
    assert!(stderr(&o).contains("embedded"), "{}", stderr(&o));
    let meta2 = read_json(&work.join("embedded/run.json"));
    assert!(
        meta2["fingerprint"]["models_source"]
            .as_str()
            .unwrap()
            .starts_with("embedded")
    );
    assert_eq!(meta["fingerprint"]["models"], meta2["fingerprint"]["models"]);
    assert_eq!(
        std::fs::read_to_string(work.join("exported/trials.csv"))
            .unwrap()
            .lines()
            .count(),
        std::fs::read_to_string(work.join("embedded/trials.csv"))
            .unwrap()
            .lines()
            .count()
    );
    // GRASPSIM_MODELS is used when set, and recorded.
    let o = run(
        &[
            "campaign",
            "--campaign",
            "s/paper.toml",
            "--out",
            "env",
            "--set",
            one,
        ],
        &[("GRASPSIM_MODELS", "m")],
    );
    ok(&o);
    assert_eq!(
        read_json(&work.join("env/run.json"))["fingerprint"]["models_source"],
        "GRASPSIM_MODELS=m"
    );
}
