//! CI's regression gate: the paper's campaign (scenes/paper.toml) runs and is checked trial by
//! trial against the committed baseline (results/baseline/) with `graspsim check --exact`: any
//! success lost fails, and the trials that changed are printed; and the
//! same seed gives the same trials.csv whatever the thread count; the campaign draws its figures.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

mod common;

use common::cli::graspsim;
use common::results::without_timings;
use common::root;
use std::path::Path;

#[test]
fn the_paper_campaign_does_not_regress_against_the_baseline() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("paper");
    let campaign = root().join("scenes/paper.toml");
    let o = common::cli::campaign(&campaign, &out, &root(), &[]);
    assert!(o.status.success(), "{}", common::cli::stderr(&o));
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
    outcome_tables_agree_with_table_2(&out);
}

/// The `(k, n)` of a report cell `rate [lo, hi] (k/n)`.
fn count_of(cell: &str) -> Option<(u64, u64)> {
    let inner = cell.trim().rsplit_once('(')?.1.strip_suffix(')')?;
    let (k, n) = inner.split_once('/')?;
    Some((k.parse().ok()?, n.parse().ok()?))
}

/// The cells of the table rows (`| ... |` lines) of the report section that starts with `heading`.
fn section_rows(report: &str, heading: &str) -> Vec<Vec<String>> {
    let start = report
        .find(heading)
        .unwrap_or_else(|| panic!("no section {heading}"));
    let body = &report[start + heading.len()..];
    let end = body.find("\n#").unwrap_or(body.len());
    body[..end]
        .lines()
        .filter(|l| l.starts_with('|') && !l.starts_with("|---"))
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect()
        })
        .collect()
}

/// report.md's grasp-points outcome table and its Table 2 say the same per object and modality
/// (planner `paper`): `on_optimal_grasp` of the trials is Table 2's k/n; no grasp-points row of
/// trials.csv says `success`.
fn outcome_tables_agree_with_table_2(out: &Path) {
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    let table2 = section_rows(&report, "## Table 2: grasp points");
    let outcomes = section_rows(&report, "### Grasp-points trials");
    let header = &outcomes[0];
    let col = |name: &str| header.iter().position(|h| h == name);
    let (on, trials) = (
        col("on_optimal_grasp").expect("an on_optimal_grasp column"),
        col("Trials").unwrap(),
    );
    let mut compared = 0;
    for row in table2.iter().skip(1).filter(|r| !r[1].contains("Overall")) {
        for (i, modality) in ["laser", "stereo", "both"].iter().enumerate() {
            let expected = count_of(&row[2 + 2 * i]).unwrap_or_else(|| panic!("a count in {row:?}"));
            let line = outcomes
                .iter()
                .find(|r| r[0] == row[1] && r[1] == "`paper`" && r[2] == *modality)
                .unwrap_or_else(|| panic!("an outcome row for {} {modality}", row[1]));
            let got = (
                line[on].parse::<u64>().unwrap(),
                line[trials].parse::<u64>().unwrap(),
            );
            assert_eq!(got, expected, "{} {modality}: outcome table vs Table 2", row[1]);
            compared += 1;
        }
    }
    assert_eq!(compared, 30, "ten objects x three modalities");
    let mut reader = csv::Reader::from_path(out.join("trials.csv")).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(str::to_string).collect();
    let (kind, outcome) = (
        header.iter().position(|h| h == "kind").unwrap(),
        header.iter().position(|h| h == "outcome").unwrap(),
    );
    for r in reader.records() {
        let r = r.unwrap();
        assert!(!(&r[kind] == "grasp_points" && &r[outcome] == "success"), "{r:?}");
    }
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
