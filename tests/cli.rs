//! The command line end to end: every subcommand on small inputs, and bad input.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

mod common;

use common::cli::{graspsim, stderr};
use common::results::read_json as json;
use common::root;
use std::collections::BTreeMap;

#[test]
fn scene_scan_and_plan() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = root().join("scenes/paper/s06.toml");
    let scene = scene.to_str().unwrap();
    let o = graspsim(&["scene", scene, "--mjcf", "out/s06.xml"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::read_to_string(d.join("out/s06.xml"))
            .unwrap()
            .contains("<mujoco")
    );
    assert!(d.join("out/table.png").exists());

    let o = graspsim(
        &[
            "scan",
            scene,
            "--sensor",
            "both",
            "--out",
            "c/both.pcd",
            "--images",
            "img",
            "--seed",
            "3",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let meta = json(&d.join("c/both.json"));
    assert_eq!(meta["sensor"], "both");
    assert_eq!(meta["seed"], 3);
    let n = meta["n_points"].as_u64().unwrap() as usize;
    let cloud = graspsim::io::read_cloud(&d.join("c/both.pcd")).unwrap();
    assert_eq!(cloud.len(), n, "n_points is what the file holds");
    for key in ["valid_fraction", "depth_error_mm_median", "depth_error_mm_p95"] {
        assert!(meta["stereo"][key].is_number(), "stereo.{key}");
    }
    for key in ["translation_error_mm", "rotation_error_deg", "rmse_mm"] {
        assert!(meta["icp"][key].is_number(), "icp.{key}");
    }
    // The drawn calibration error and what ICP left of it, consistent with the frame errors.
    // (Whether ICP reduces it depends on the draw and the scene; tests/icp.rs checks accuracy.)
    let icp = &meta["icp"];
    assert!(
        ["accepted", "partial", "rejected", "failed"].contains(&icp["status"].as_str().unwrap()),
        "{icp}"
    );
    assert!(meta["calibration"]["component"].is_string());
    let norm = |v: &serde_json::Value| -> f64 {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap().powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let shift = meta["calibration"]["shift_mm"].as_f64().unwrap();
    assert!((norm(&meta["stereo_frame_error"]["translation_mm"]) - shift).abs() < 1e-9);
    assert!((icp["calibration_shift_mm"].as_f64().unwrap() - shift).abs() < 1e-9);
    let residual = icp["residual_mm"].as_f64().unwrap();
    assert!((norm(&meta["cloud_frame_error"]["translation_mm"]) - residual).abs() < 1e-9);
    for img in ["left.png", "right.png", "disparity.png", "depth_error.png"] {
        assert!(d.join("img").join(img).exists(), "{img}");
    }

    let o = graspsim(
        &["plan", "c/both.pcd", "--out", "plan.json", "--figure", "plan.png"],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let plan = json(&d.join("plan.json"));
    for key in common::TABLE1_STEPS {
        assert!(plan["timings_ms"][key].is_number(), "timings_ms.{key}");
    }
    assert!(!plan["objects"].as_array().unwrap().is_empty());
    assert!(d.join("plan.png").exists());
}

#[test]
fn plan_works_on_a_real_cloud() {
    let dir = tempfile::tempdir().unwrap();
    let real = root().join("tests/data/real/haf_grasping/table1_mult_obj_rcs_1428580506606673.pcd");
    assert!(real.exists(), "{} is shipped", real.display());
    let o = graspsim(&["plan", real.to_str().unwrap(), "--out", "p.json"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let plan = json(&dir.path().join("p.json"));
    assert!(
        !plan["objects"].as_array().unwrap().is_empty(),
        "objects found on the real table scene"
    );
}

#[test]
fn plan_writes_labels_that_read_back_and_score() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let osd = root().join("tests/data/real/osd/learn0.pcd");
    assert!(osd.exists(), "{} is shipped", osd.display());
    let o = graspsim(
        &[
            "plan",
            osd.to_str().unwrap(),
            "--out",
            "p.json",
            "--labels",
            "l.pcd",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let plan = json(&d.join("p.json"));
    let n_objects = plan["objects"].as_array().unwrap().len() as u32;
    let (cloud, labels) = graspsim::io::read_labelled_cloud(&d.join("l.pcd")).unwrap();
    // One label per point of the file (640 x 480, NaN pixels in place, labelled 0).
    assert_eq!((cloud.width, cloud.height, labels.len()), (640, 480, 307_200));
    assert!(labels.iter().all(|&l| l <= 1 + n_objects));
    for (p, &l) in cloud.points.iter().zip(&labels) {
        assert!(p.x.is_finite() || l == 0);
    }
    assert!(labels.contains(&1), "the table is labelled");
    for k in 0..n_objects {
        let n = labels.iter().filter(|&&l| l == 2 + k).count();
        assert!(n > 0, "object {k} has labelled points");
    }
    // The labels score against the file's own ground truth.
    let o = graspsim(
        &[
            "segscore",
            osd.to_str().unwrap(),
            "--pred",
            "l.pcd",
            "--truth-labels",
            "osd",
            "--out",
            "s.json",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let s = json(&d.join("s.json"));
    let f1 = s["runs"][0]["score"]["mean_f1"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&f1), "{f1}");
    // A labels file that is not PCD, and an external planner, are refused before the work.
    let o = graspsim(&["plan", osd.to_str().unwrap(), "--labels", "l.ply"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("l.ply"), "{}", stderr(&o));
    let o = graspsim(
        &[
            "plan",
            osd.to_str().unwrap(),
            "--labels",
            "l.pcd",
            "--planner",
            "exec:true",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--labels"), "{}", stderr(&o));
    // Ground truth without a label field is a clear error.
    let real = root().join("tests/data/real/haf_grasping/pcd1.pcd");
    assert!(real.exists(), "{} is shipped", real.display());
    let o = graspsim(&["segscore", real.to_str().unwrap(), "--pred", "l.pcd"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("label"), "{}", stderr(&o));
}

#[test]
fn segscore_scores_labels_made_elsewhere_and_summarises_by_category() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let osd = root().join("tests/data/real/osd");
    let (a, b) = (osd.join("learn0.pcd"), osd.join("learn8.pcd"));
    assert!(a.exists() && b.exists(), "{} is shipped", osd.display());
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    // The crate's baseline, its labels kept; then the same labels scored as made elsewhere.
    let o = graspsim(
        &[
            "segscore",
            a,
            b,
            "--truth-labels",
            "osd",
            "--segmenter",
            "baseline",
            "--labels-dir",
            "L",
            "--out",
            "one.json",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for s in ["learn0", "learn8"] {
        std::fs::rename(
            d.join(format!("L/{s}.baseline.pcd")),
            d.join(format!("L/{s}.elsewhere.pcd")),
        )
        .unwrap();
    }
    let o = graspsim(
        &[
            "segscore",
            a,
            b,
            "--truth-labels",
            "osd",
            "--segmenter",
            "baseline",
            "--pred-from",
            "elsewhere=L",
            "--category",
            "first=learn0",
            "--category",
            "both=learn0,learn8",
            "--out",
            "two.json",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (one, two) = (json(&d.join("one.json")), json(&d.join("two.json")));
    // The labels read back score as the run that wrote them.
    assert_eq!(two["summary"]["elsewhere"], one["summary"]["baseline"]);
    assert_eq!(two["summary"]["baseline"], one["summary"]["baseline"]);
    // A category of all scenes is the pooled summary; one of the first scene is its own score.
    let both = &two["categories"]["both"]["summary"];
    assert_eq!(both["baseline"], two["summary"]["baseline"]);
    let first = &two["categories"]["first"]["summary"]["elsewhere"];
    let run0 = two["runs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["segmenter"] == "elsewhere" && r["scene"].as_str().unwrap().ends_with("learn0.pcd"))
        .unwrap();
    assert_eq!(first["scenes"], 1);
    assert_eq!(first["mean_f1"], run0["score"]["mean_f1"]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("| first | 1 |"), "{stdout}");
    // Clear errors: an unknown scene, a name given twice, a labels file that is not there.
    for (args, says) in [
        (vec!["--category", "x=learn99"], "learn99"),
        (vec!["--category", "x=learn0", "--category", "x=learn8"], "twice"),
        (vec!["--category", "=learn0"], "NAME=VALUE"),
        (vec!["--pred-from", "baseline=L"], "already"),
        (vec!["--pred-from", "nothing=L"], "nothing"),
    ] {
        let mut all = vec![
            "segscore",
            a,
            b,
            "--truth-labels",
            "osd",
            "--segmenter",
            "baseline",
        ];
        all.extend(args);
        let o = graspsim(&all, d);
        assert_eq!(o.status.code(), Some(2), "{all:?}");
        assert!(stderr(&o).contains(says), "{all:?}: {}", stderr(&o));
    }
}

#[test]
fn campaign_report_and_check() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let spec = format!(
        "name = \"mini\"\nseed = 5\nscenes = [\"{}\"]\n[points]\nmodalities = [\"laser\"]\nplanners = [\"paper\"]\n[robot]\nmodalities = [\"both\"]\nplanners = [\"paper\"]\n",
        root().join("scenes/paper/s06.toml").display()
    );
    std::fs::write(d.join("mini.toml"), spec).unwrap();
    let o = graspsim(
        &[
            "campaign",
            "--campaign",
            "mini.toml",
            "--out",
            "res",
            "--threads",
            "2",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let trials = std::fs::read_to_string(d.join("res/trials.csv")).unwrap();
    assert_eq!(
        trials.lines().count(),
        1 + 4,
        "header + 2 objects x (points + robot)"
    );
    let summary = json(&d.join("res/summary.json"));
    for key in ["table1", "table2", "table3", "trials", "seed", "version"] {
        assert!(!summary[key].is_null(), "summary.{key}");
    }
    assert!(d.join("res/report.md").exists() && d.join("res/figures/table3.png").exists());

    std::fs::remove_file(d.join("res/report.md")).unwrap();
    let o = graspsim(&["report", "res"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::read_to_string(d.join("res/report.md"))
            .unwrap()
            .contains("Table 3")
    );

    let o = graspsim(&["check", "res", "--baseline", "res/summary.json", "--exact"], d);
    // The first line says which experiments are compared (issue 28), the second how.
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("same experiment\npaired comparison"));
    assert_eq!(
        o.status.code(),
        Some(0),
        "a run passes against itself: {}",
        String::from_utf8_lossy(&o.stdout)
    );
    // A baseline where every robot grasp succeeded: the current rates cannot all pass against it
    // unless they are all perfect too.
    let mut perfect = summary.clone();
    let all_success = summary["table3"]["overall"].as_f64().unwrap() >= 1.0;
    for (_, v) in perfect["table3"]["per_object"].as_object_mut().unwrap() {
        *v = serde_json::json!(1.0);
    }
    perfect["table3"]["overall"] = serde_json::json!(1.0);
    if !perfect["table3"]["overall_without_too_large"].is_null() {
        perfect["table3"]["overall_without_too_large"] = serde_json::json!(1.0);
    }
    for (key, count) in perfect["counts"].as_object_mut().unwrap() {
        if key.starts_with("table3") {
            count["k"] = count["n"].clone();
        }
    }
    std::fs::write(d.join("perfect.json"), serde_json::to_string(&perfect).unwrap()).unwrap();
    // Beside perfect.json there is no trials.csv: an unpaired comparison, whose --exact mode fails
    // on any lower rate.
    let o = graspsim(&["check", "res", "--baseline", "perfect.json", "--exact"], d);
    assert!(String::from_utf8_lossy(&o.stdout).contains("NOT the same trials"));
    if !all_success {
        assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stdout));
    }
}

#[test]
fn bad_input_is_a_clear_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = graspsim(&["scene", "nowhere.toml", "--mjcf", "x.xml"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("nowhere.toml"), "{}", stderr(&o));

    std::fs::write(
        d.join("bad.toml"),
        "[[objects]]\nname = \"Teapot\"\nx_m = 0.0\ny_m = 0.0\n",
    )
    .unwrap();
    let o = graspsim(&["scan", "bad.toml", "--sensor", "laser", "--out", "c.ply"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("bad.toml") && stderr(&o).contains("Teapot"),
        "{}",
        stderr(&o)
    );

    std::fs::write(
        d.join("broken.ply"),
        "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nend_header\n1\n",
    )
    .unwrap();
    let o = graspsim(&["plan", "broken.ply"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("broken.ply"), "{}", stderr(&o));

    let o = graspsim(&["campaign", "--trial-timeout-s=-3", "--out", "x"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--trial-timeout-s"), "{}", stderr(&o));

    let o = graspsim(&["check", "nowhere", "--baseline", "none.json"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
}

#[test]
fn planner_variants_run_beside_the_built_ins_and_their_keys_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scenes = ["s01", "s06"]
        .map(|s| {
            format!(
                "{:?}",
                root()
                    .join(format!("scenes/paper/{s}.toml"))
                    .display()
                    .to_string()
            )
        })
        .join(", ");
    // A variant equal to the default (require_supported_edges is off by default), once in the file
    // and once more through --set: the same trials as the built-in, outcome and grasp.
    let spec = format!(
        "name = \"variants\"\nseed = 5\nscenes = [{scenes}]\n[points]\nmodalities = [\"laser\", \"both\"]\n\
         planners = [\"paper\", \"same\"]\n[planners.same]\nbuiltin = \"paper\"\n\
         settings = {{ \"points.require_supported_edges\" = false }}\n"
    );
    std::fs::write(d.join("v.toml"), &spec).unwrap();
    let o = graspsim(
        &[
            "campaign",
            "--campaign",
            "v.toml",
            "--out",
            "res",
            "--set",
            "planners.same.settings.points.require_supported_edges=false",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(d.join("res/trials.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (planner, trial) = (col("planner"), col("trial"));
    let mut rows: BTreeMap<(String, String), Vec<String>> = BTreeMap::new();
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let kept: Vec<String> = cells
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != planner && *i != trial && !header[*i].ends_with("_ms"))
            .map(|(_, c)| c.to_string())
            .collect();
        rows.insert((cells[planner].to_string(), kept.join(",")), vec![]);
    }
    let of = |p: &str| -> Vec<String> {
        rows.keys()
            .filter(|(q, _)| q == p)
            .map(|(_, r)| r.clone())
            .collect()
    };
    assert_eq!(
        of("paper").len(),
        2 * 2 * 2,
        "2 scenes x 2 objects x 2 modalities"
    );
    assert_eq!(
        of("paper"),
        of("same"),
        "the variant equal to the default is the built-in"
    );

    // An unknown key exits 2 naming it, in the file or through --set.
    let bad = spec.replace(
        "points.require_supported_edges\" = false",
        "points.no_such_setting\" = 1",
    );
    std::fs::write(d.join("bad.toml"), bad).unwrap();
    let o = graspsim(&["campaign", "--campaign", "bad.toml", "--out", "bad"], d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("planners.same.settings.points.no_such_setting"),
        "{}",
        stderr(&o)
    );
    let o = graspsim(
        &[
            "campaign",
            "--campaign",
            "v.toml",
            "--out",
            "bad2",
            "--set",
            "planners.same.settings.pose.no_such_setting=2",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("pose.no_such_setting"), "{}", stderr(&o));
    assert!(!d.join("bad/trials.csv").exists() && !d.join("bad2/trials.csv").exists());
}

#[test]
fn plan_planner_setting_changes_the_plan_and_refuses_unknown_keys() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let real = root().join("tests/data/real/haf_grasping/table1_mult_obj_rcs_1428580506606673.pcd");
    let real = real.to_str().unwrap();
    let o = graspsim(&["plan", real, "--out", "a.json"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = graspsim(
        &[
            "plan",
            real,
            "--out",
            "b.json",
            "--planner-setting",
            "points.slab_thickness_m=0.03",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (json(&d.join("a.json")), json(&d.join("b.json")));
    assert_ne!(
        a["objects"], b["objects"],
        "a thicker cutting slab moves the grasp points"
    );
    let o = graspsim(
        &["plan", real, "--planner-setting", "points.slab_thicknes_m=0.03"],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("points.slab_thicknes_m"), "{}", stderr(&o));
}
