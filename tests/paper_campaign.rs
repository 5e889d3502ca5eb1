//! CI's regression gate: the paper's campaign (scenes/paper.toml) runs and is checked trial by
//! trial against the committed baseline (results/baseline/) with `graspsim check --exact`: any
//! success lost fails, and the trials that changed are printed; and the
//! same seed gives the same trials.csv whatever the thread count; the campaign draws its figures.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

use std::path::{Path, PathBuf};
use std::process::Command;

fn graspsim(args: &[&str], cwd: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_graspsim"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("runs")
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// trials.csv without the `*_ms` columns (the only ones allowed to differ between runs).
fn without_timings(path: &Path) -> Vec<Vec<String>> {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(str::to_string).collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !header[i].ends_with("_ms"))
        .collect();
    let mut rows = vec![keep.iter().map(|&i| header[i].clone()).collect()];
    for r in reader.records() {
        let r = r.unwrap();
        rows.push(keep.iter().map(|&i| r[i].to_string()).collect());
    }
    rows
}

#[test]
fn the_paper_campaign_does_not_regress_against_the_baseline() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("paper");
    let campaign = root().join("scenes/paper.toml");
    let o = graspsim(
        &[
            "campaign",
            "--campaign",
            campaign.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &root(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The pictures of the first robot trials: plan, camera image, and (for those that reached the
    // close) the gripper at the object before lifting, each a real image (not one flat colour).
    let figures = out.join("figures");
    let mut kinds = std::collections::BTreeMap::<&str, usize>::new();
    for entry in std::fs::read_dir(&figures).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        for kind in ["_plan.png", "_camera.png", "_pre_lift.png"] {
            if name.ends_with(kind) {
                *kinds.entry(kind).or_default() += 1;
                let img = image::open(&path).unwrap().to_rgb8();
                let first = img.get_pixel(0, 0);
                assert!(img.pixels().any(|p| p != first), "{name} is one flat colour");
            }
        }
    }
    assert_eq!(kinds.get("_plan.png"), Some(&4), "{kinds:?}");
    assert_eq!(kinds.get("_camera.png"), Some(&4), "{kinds:?}");
    assert!(kinds.get("_pre_lift.png").is_some_and(|&n| n >= 2), "{kinds:?}");
    let baseline = root().join("results/baseline");
    let o = graspsim(
        &[
            "check",
            out.to_str().unwrap(),
            "--baseline",
            baseline.to_str().unwrap(),
            "--exact",
        ],
        &root(),
    );
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(0),
        "regression against the baseline (accept a change on purpose with `graspsim baseline DIR \
         --reason ...`):\n{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // The committed baseline is the same campaign: the comparison is paired, trial by trial. The
    // first line says which experiments are compared (issue 28): the same one (maybe under
    // another build), or unknown for a baseline written before fingerprints.
    let mut lines = text.lines();
    let first = lines.next().unwrap_or_default();
    assert!(
        first.starts_with("same experiment") || first.starts_with("unknown experiment"),
        "{text}"
    );
    assert!(
        lines.next().unwrap_or_default().starts_with("paired comparison"),
        "{text}"
    );
}

#[test]
fn the_same_seed_gives_the_same_trials_for_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let spec = format!(
        "name = \"threads\"\nseed = 11\nscenes = [\"{}\", \"{}\"]\n[points]\nmodalities = [\"laser\", \"stereo\", \"both\"]\nplanners = [\"paper\", \"centroid_axis\"]\n[robot]\nmodalities = [\"both\"]\nplanners = [\"paper\"]\n",
        root().join("scenes/paper/s03.toml").display(),
        root().join("scenes/paper/s14.toml").display()
    );
    std::fs::write(dir.path().join("t.toml"), spec).unwrap();
    for threads in ["1", "2"] {
        let o = graspsim(
            &[
                "campaign",
                "--campaign",
                "t.toml",
                "--out",
                threads,
                "--threads",
                threads,
            ],
            dir.path(),
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let one = without_timings(&dir.path().join("1/trials.csv"));
    let two = without_timings(&dir.path().join("2/trials.csv"));
    assert_eq!(one.len(), 1 + 2 * 2 * 3 * 2 + 2 * 2);
    assert_eq!(one, two);
}
