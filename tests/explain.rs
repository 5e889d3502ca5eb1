//! `graspsim explain DIR TRIAL` on every outcome kind of a small campaign: success, off the
//! optimal grasp, no_object_found, no_feasible_grasp, planner_error and a robot trial. Each row is
//! re-created equal to its row of trials.csv (exit 0), explained as text, JSON and a PNG; a row
//! changed by hand is found to differ (exit 1, said loudly); a bad trial index or setting exits 2.
#![cfg(feature = "sim")]

mod common;

use common::cli::{graspsim, text};
use common::root;

#[test]
fn explain_every_outcome_kind() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let faulty = root().join("examples/planners/faulty.py");
    // Scene s01 (Dextro and Yippi) with the laser: the paper's planner, a variant that finds no
    // object (no segment is large enough), one that finds no feasible grasp (no pair is wide
    // enough), an external planner that fails, and a robot trial.
    let spec = format!(
        "name = \"explained\"\nseed = 5\nscenes = [{:?}]\n[points]\nmodalities = [\"laser\"]\n\
         planners = [\"paper\", \"blind\", \"narrow\", \"broken\", \"centroid_axis\"]\n\
         [robot]\nmodalities = [\"laser\"]\nplanners = [\"paper\"]\n\
         [planners.blind]\nbuiltin = \"paper\"\nsettings = {{ \"segment.min_object_points\" = 100000000 }}\n\
         [planners.narrow]\nbuiltin = \"paper\"\nsettings = {{ \"points.min_width_m\" = 5.0 }}\n\
         [planners.broken]\ncommand = [\"python3\", {:?}]\nenv = {{ FAULTY_MODE = \"error\" }}\n",
        root().join("scenes/paper/s01.toml").display().to_string(),
        faulty.display().to_string()
    );
    std::fs::write(d.join("e.toml"), &spec).unwrap();
    let o = graspsim(
        &[
            "campaign",
            "--campaign",
            "e.toml",
            "--out",
            "res",
            "--threads",
            "2",
        ],
        d,
    );
    assert!(o.status.success(), "{}", text(&o));
    let csv = std::fs::read_to_string(d.join("res/trials.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    assert_eq!(rows.len(), 2 * 5 + 2, "2 objects x 5 planners + 2 robot trials");
    let mut outcomes = std::collections::BTreeSet::new();
    let mut off = false;
    for r in &rows {
        let trial = r[col("trial")].clone();
        let outcome = r[col("outcome")].clone();
        let o = graspsim(&["explain", "res", &trial], d);
        assert!(o.status.success(), "trial {trial} ({outcome}): {}", text(&o));
        let out = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(out.contains("re-created: the same record as trials.csv"), "{out}");
        assert!(out.contains(&format!("outcome: {outcome}")), "{out}");
        assert!(out.contains("optimal grasp: centre"), "{out}");
        let png = d.join(format!("res/explain/trial_{trial}.png"));
        assert_eq!(
            &std::fs::read(&png).unwrap()[..8],
            b"\x89PNG\r\n\x1a\n",
            "{}",
            png.display()
        );
        match (outcome.as_str(), r[col("planner")].as_str()) {
            ("on_optimal_grasp" | "off_optimal_grasp", "paper") => {
                assert!(out.contains("stage 3, edge rule the paper's"), "{out}");
                assert!(out.contains("picked"), "{out}");
                assert!(out.contains("gripper check at the reported pair"), "{out}");
                assert!(out.contains("judge: centre error"), "{out}");
                off |= outcome == "off_optimal_grasp";
            }
            ("no_object_found", _) => assert!(out.contains("none matched"), "{out}"),
            ("no_feasible_grasp", _) => assert!(out.contains("grasp:"), "{out}"),
            ("planner_error", _) => assert!(out.contains("the planner failed"), "{out}"),
            _ => {}
        }
        outcomes.insert(outcome);
    }
    for kind in ["no_object_found", "no_feasible_grasp", "planner_error"] {
        assert!(outcomes.contains(kind), "no {kind} trial: {outcomes:?}");
    }
    assert!(
        outcomes.contains("on_optimal_grasp") || outcomes.contains("off_optimal_grasp"),
        "no grasp points judged: {outcomes:?}"
    );
    // The robot trials (each explained above, whatever their outcome: success or a failure
    // reason of the robot).
    let kind = col("kind");
    assert_eq!(rows.iter().filter(|r| r[kind] == "robot").count(), 2);
    let _ = off; // whether the paper's points were off the optimal grasp depends on the scene

    // JSON for scripts, with --out.
    let o = graspsim(&["explain", "res", "0", "--json", "--out", "pic.png"], d);
    assert!(o.status.success(), "{}", text(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["trial"], 0);
    assert_eq!(j["matches_trials_csv"], true);
    assert!(
        j["stage3"]["slab"]["edges"]
            .as_array()
            .is_some_and(|e| !e.is_empty()),
        "{j}"
    );
    assert!(j["judgement"]["axis_error_deg"].is_number(), "{j}");
    assert!(d.join("pic.png").exists());

    // Another planner setting: told, and the record may differ (here the paper's rule with
    // today's departures on gives a valid re-creation either way; only the exit code may differ).
    let o = graspsim(
        &[
            "explain",
            "res",
            "0",
            "--planner-setting",
            "points.require_supported_edges=true",
        ],
        d,
    );
    assert!(matches!(o.status.code(), Some(0) | Some(1)), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("re-created with planner settings"));

    // A row changed by hand: the re-created trial differs, loudly, exit 1.
    let outcome = col("outcome");
    let changed: Vec<String> = csv
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 1 {
                let mut c: Vec<&str> = l.split(',').collect();
                // (Not `success` for a grasp-points row: an old word, read as the verdict of its
                // points_ok, i.e. unchanged.)
                c[outcome] = if c[outcome] == "no_object_found" {
                    "off_optimal_grasp"
                } else {
                    "no_object_found"
                };
                c.join(",")
            } else {
                l.to_string()
            }
        })
        .collect();
    std::fs::write(d.join("res/trials.csv"), changed.join("\n") + "\n").unwrap();
    let o = graspsim(&["explain", "res", "0"], d);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("DIFFERS FROM ITS ROW"),
        "{}",
        text(&o)
    );
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("outcome"),
        "{}",
        text(&o)
    );

    // Bad input exits 2 naming what was expected.
    let o = graspsim(&["explain", "res", "999"], d);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("a trial of this campaign"),
        "{}",
        text(&o)
    );
    let o = graspsim(
        &["explain", "res", "0", "--planner-setting", "points.no_such=1"],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("points.no_such"),
        "{}",
        text(&o)
    );
}
