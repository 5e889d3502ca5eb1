//! External planners (docs/planner-protocol.md): the Python examples through the protocol, every
//! failure mode becoming an error (then `planner_error` in a campaign) with the process restarted,
//! and a one-scene campaign with the Python planner beside `paper`.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

mod common;

use common::cli::graspsim;
use common::results::csv_rows;
use common::root;
use graspsim::cloud::PointCloud;
use graspsim::grasp::GripperSpec;
use graspsim::grasp::external::{ExternalPlanner, ExternalSpec, PlanContext};
use graspsim::grasp::plan::PlaneRecord;
use graspsim::math::{Point3, Vector3};
use std::collections::BTreeMap;
use std::path::Path;

fn example(name: &str) -> String {
    root().join("examples/planners").join(name).display().to_string()
}

/// A 30 cm table at z = 0 (5 mm grid) with a 4 × 6 × 8 cm box standing at (0.05, 0, 0), its top
/// and its −y face seen (5 mm grid), the sensor at (0, −0.6, 0.5).
fn box_on_table() -> PointCloud {
    let mut pts = Vec::new();
    for i in -30..=30 {
        for j in -30..=30 {
            let (x, y) = (i as f64 * 0.005, j as f64 * 0.005);
            if !((0.03..=0.07).contains(&x) && (-0.03..=0.03).contains(&y)) {
                pts.push(Point3::new(x, y, 0.0));
            }
        }
    }
    for i in 0..=8 {
        for j in 0..=12 {
            pts.push(Point3::new(
                0.03 + i as f64 * 0.005,
                -0.03 + j as f64 * 0.005,
                0.08,
            ));
        }
        for k in 1..16 {
            pts.push(Point3::new(0.03 + i as f64 * 0.005, -0.03, k as f64 * 0.005));
        }
    }
    let mut cloud = PointCloud::from_points(pts);
    cloud.viewpoint = Some(Point3::new(0.0, -0.6, 0.5));
    cloud
}

fn table() -> PlanContext {
    PlanContext {
        table: Some(PlaneRecord {
            normal: Vector3::z(),
            offset: 0.0,
        }),
    }
}

fn faulty(mode: &str, after: u32, timeout_s: f64) -> ExternalPlanner {
    let spec = ExternalSpec {
        command: vec!["python3".into(), example("faulty.py")],
        timeout_s,
        env: BTreeMap::from([
            ("FAULTY_MODE".to_string(), mode.to_string()),
            ("FAULTY_AFTER".to_string(), after.to_string()),
        ]),
    };
    ExternalPlanner::new(mode, spec).unwrap()
}

#[test]
fn centroid_example_grasps_the_box_across_its_narrow_side() {
    let spec = ExternalSpec::new(vec!["python3".into(), example("centroid.py")]);
    let planner = ExternalPlanner::new("centroid_py", spec).unwrap();
    let g = GripperSpec::default_hand();
    for context in [table(), PlanContext::default()] {
        let plan = planner.plan_in(&box_on_table(), &g, &context).unwrap();
        assert_eq!(plan.objects.len(), 1, "{plan:?}");
        let o = &plan.objects[0];
        // The box is 4 cm along x and 6 cm along y: the grasp closes along x, 4 cm wide, at the
        // box's centre (mid height), from above.
        let grasp = &o.grasp;
        assert!((grasp.width_m - 0.04).abs() < 1e-6, "{}", grasp.width_m);
        assert!(grasp.axis.x.abs() > 0.999, "{:?}", grasp.axis);
        assert!(
            (o.centre - Point3::new(0.05, 0.0, 0.04)).norm() < 0.006,
            "{:?}",
            o.centre
        );
        assert!((grasp.approach - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9);
        assert!(grasp.feasible);
        let clearance = (grasp.width_m + g.approach_clearance_m).min(g.max_opening_m);
        assert!((grasp.approach_opening_m - clearance).abs() < 1e-12);
        assert_eq!(plan.table, context.table);
    }
}

#[test]
fn every_failure_mode_is_an_error_and_the_next_request_is_answered() {
    let g = GripperSpec::default_hand();
    let cloud = box_on_table();
    let cases = [
        ("exit", "closed its stdout"),
        ("hang", "no reply within 3 s"),
        ("garbage", "malformed JSON"),
        ("nan", "NaN"),
        ("version", "protocol 2"),
        ("range", "outside the cloud"),
        ("error", "failing on purpose"),
    ];
    for (mode, reason) in cases {
        // Each process answers its first request and fails the second; a fresh process answers
        // the third.
        // Short enough for the hang, long enough for Python's start on a busy machine.
        let planner = faulty(mode, 1, if mode == "hang" { 3.0 } else { 30.0 });
        assert_eq!(
            planner.plan_in(&cloud, &g, &table()).unwrap().objects.len(),
            1,
            "{mode}"
        );
        let e = planner.plan_in(&cloud, &g, &table()).unwrap_err();
        assert!(e.reason.contains(reason), "{mode}: {e}");
        assert!(
            e.stderr
                .iter()
                .any(|l| l.contains("failing request 2 on purpose")),
            "{mode}: the planner's stderr is kept: {e}"
        );
        let again = planner.plan_in(&cloud, &g, &table());
        assert_eq!(
            again.unwrap().objects.len(),
            1,
            "{mode}: restarted after the failure"
        );
    }
}

#[test]
fn a_missing_program_is_an_error_not_a_panic() {
    let spec = ExternalSpec::new(vec!["/nonexistent/planner".into()]);
    let planner = ExternalPlanner::new("x", spec).unwrap();
    let e = planner
        .plan_in(
            &box_on_table(),
            &GripperSpec::default_hand(),
            &PlanContext::default(),
        )
        .unwrap_err();
    assert!(e.reason.contains("could not start"), "{e}");
}

#[test]
fn campaign_with_python_and_faulty_planners_beside_paper() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let faulty_py = example("faulty.py");
    let mut spec = format!(
        "name = \"ext\"\nseed = 5\nscenes = [\"{}\"]\n[points]\nmodalities = [\"laser\"]\n\
         planners = [\"exit\", \"hang\", \"garbage\", \"nan\", \"version\", \"centroid_py\", \"paper\"]\n\
         [robot]\nmodalities = [\"laser\"]\nplanners = [\"centroid_py\"]\n\
         [planners.centroid_py]\ncommand = [\"python3\", \"planners/centroid.py\"]\n",
        root().join("scenes/paper/s06.toml").display()
    );
    for mode in ["exit", "hang", "garbage", "nan", "version"] {
        spec += &format!(
            "[planners.{mode}]\ncommand = [\"python3\", \"{faulty_py}\"]\ntimeout_s = {}\nenv = {{ FAULTY_MODE = \"{mode}\" }}\n",
            if mode == "hang" { 3 } else { 30 }
        );
    }
    // The relative command resolves against the campaign file's folder.
    std::fs::create_dir(d.join("planners")).unwrap();
    std::fs::copy(example("centroid.py"), d.join("planners/centroid.py")).unwrap();
    std::fs::write(d.join("ext.toml"), spec).unwrap();
    let o = graspsim(
        &[
            "campaign",
            "--campaign",
            "ext.toml",
            "--out",
            "res",
            "--threads",
            "2",
        ],
        d,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = csv_rows(&d.join("res/trials.csv"));
    // Two objects × seven planners (points) + two objects × centroid_py (robot): no trial lost.
    assert_eq!(rows.len(), 2 * 7 + 2);
    for r in rows.iter() {
        let planner = r["planner"].as_str();
        match planner {
            "exit" | "hang" | "garbage" | "nan" | "version" => {
                assert_eq!(r["outcome"], "planner_error", "{r:?}");
                assert!(
                    r["detail"].contains("stderr: faulty.py: failing"),
                    "stderr in detail: {r:?}"
                );
            }
            "centroid_py" => {
                assert_ne!(r["outcome"], "planner_error", "{r:?}");
                assert_ne!(r["outcome"], "crashed", "{r:?}");
                assert!(!r["p1_x"].is_empty() && !r["centre_error_mm"].is_empty(), "{r:?}");
                if r["kind"] == "grasp_points" {
                    assert!(
                        ["on_optimal_grasp", "off_optimal_grasp"].contains(&r["outcome"].as_str()),
                        "both objects found and grasped: {r:?}"
                    );
                }
            }
            "paper" => assert!(
                !["planner_error", "crashed"].contains(&r["outcome"].as_str()),
                "{r:?}"
            ),
            other => panic!("unexpected planner {other}"),
        }
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("res/summary.json")).unwrap()).unwrap();
    assert!(
        summary["planners"]["centroid_py"].is_object(),
        "{}",
        summary["planners"]
    );
    assert_eq!(
        summary["outcomes"]["grasp_points"]["exit"]["planner_error"], 2,
        "{}",
        summary["outcomes"]
    );
    let report = std::fs::read_to_string(d.join("res/report.md")).unwrap();
    let comparison = &report[report
        .find("## Planner comparison")
        .expect("a planner comparison")..];
    assert!(comparison.contains("centroid_py") && comparison.contains("paper"));
    // One thread gives the same rows (timing columns aside): the Python planner is deterministic
    // and every failure is the same failure.
    let o = graspsim(
        &[
            "campaign",
            "--campaign",
            "ext.toml",
            "--out",
            "res1",
            "--threads",
            "1",
        ],
        d,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let strip = |rows: Vec<BTreeMap<String, String>>| -> Vec<BTreeMap<String, String>> {
        rows.into_iter()
            .map(|r| {
                r.into_iter()
                    .filter(|(k, _)| !graspsim::campaign::record::is_timing_column(k))
                    .collect()
            })
            .collect()
    };
    assert_eq!(strip(csv_rows(&d.join("res1/trials.csv"))), strip(rows));
    // No cloud file is left behind in the user's folders.
    let mut left: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    left.sort();
    assert_eq!(left, ["ext.toml", "planners", "res", "res1"]);
}

#[test]
fn plan_command_runs_an_exec_planner_and_reports_its_failure() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    graspsim::io::write_cloud(&d.join("c.pcd"), &box_on_table(), graspsim::io::Encoding::Binary).unwrap();
    let centroid = format!("exec:python3 {}", example("centroid.py"));
    let o = graspsim(&["plan", "c.pcd", "--out", "p.json", "--planner", &centroid], d);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("p.json")).unwrap()).unwrap();
    assert_eq!(plan["objects"].as_array().unwrap().len(), 1);
    // The unquoted form: the planner's words as separate arguments.
    let faulty_py = example("faulty.py");
    let o = graspsim(
        &[
            "plan",
            "c.pcd",
            "--planner-timeout-s",
            "3",
            "--planner",
            "exec:python3",
            &faulty_py,
            "hang",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no reply within 3 s") && err.contains("failing request 1"),
        "{err}"
    );
}

#[test]
fn schema_names_every_key_graspsim_sends() {
    let schema: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("docs/planner-protocol.schema.json")).unwrap(),
    )
    .unwrap();
    let keys = |v: &serde_json::Value| -> Vec<String> {
        let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        k.sort();
        k
    };
    let required = |v: &serde_json::Value| -> Vec<String> {
        let mut k: Vec<String> = v["required"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap().to_string())
            .collect();
        k.sort();
        k
    };
    let request = graspsim::grasp::external::request_json(
        1,
        Path::new("/tmp/c.pcd"),
        Some(Point3::new(0.0, -0.5, 0.5)),
        None,
        &GripperSpec::default_hand(),
    );
    let def = &schema["$defs"]["request"];
    assert_eq!(keys(&request), required(def));
    assert_eq!(keys(&def["properties"]), required(def));
    let gripper = &def["properties"]["gripper"];
    assert_eq!(keys(&request["gripper"]), required(gripper));
    for shape in request["gripper"]["shapes_open"].as_array().unwrap() {
        for k in keys(shape) {
            assert!(
                gripper["properties"]["shapes_open"]["items"]["properties"][&k].is_object(),
                "{k}"
            );
        }
    }
    let object = &schema["$defs"]["object"]["properties"];
    assert_eq!(
        keys(object),
        ["approach", "centre", "p1", "p2", "roll_deg", "score"]
    );
}
