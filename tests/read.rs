//! Results a user reads right the first time (issue 30): PLAN.json's documented keys, `plan
//! --viewpoint`, trial identity whatever the spelling of a scene's path, loud failures of an
//! external planner, a planner script beside the campaign file, a square box's two optimal axes
//! and `[random]` with one object.

mod common;

use common::root;
use serde_json::Value;
use std::collections::BTreeSet;

/// The dotted key paths of a JSON value (`[]` for each element of an array of objects; a value
/// that is not an object, or an array of non-objects, is a leaf), over every element.
fn key_paths(v: &Value, prefix: &str, out: &mut BTreeSet<String>) {
    match v {
        Value::Object(map) => {
            for (k, child) in map {
                let path = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                key_paths(child, &path, out);
            }
        }
        Value::Array(items) if items.iter().any(Value::is_object) => {
            for item in items {
                key_paths(item, &format!("{prefix}[]"), out);
            }
        }
        _ => {
            out.insert(prefix.to_string());
        }
    }
}

/// The `plan-keys` block of docs/formats.md.
fn documented_plan_keys() -> BTreeSet<String> {
    let text = std::fs::read_to_string(root().join("docs/formats.md")).unwrap();
    let start = text
        .find("```plan-keys\n")
        .expect("a plan-keys block in docs/formats.md");
    let block = &text[start + "```plan-keys\n".len()..];
    let end = block.find("```").expect("the block's end");
    block[..end]
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(str::to_string)
        .collect()
}

#[test]
fn plan_json_keys_are_the_documented_list() {
    use graspsim::grasp::planner::{PlannerSettings, plan_to_json, planner_by_name};
    let gripper =
        graspsim::grasp::GripperSpec::load(&root().join("models/grippers/ottobock_calliper.toml")).unwrap();
    let (cloud, _) = graspsim::cloud::synthetic::synthetic_table_scene(20_000, 3);
    let planner = planner_by_name("paper", PlannerSettings::default()).unwrap();
    let plan = planner.plan(&cloud, &gripper).unwrap();
    assert!(!plan.objects.is_empty() && plan.table.is_some());
    let mut written = BTreeSet::new();
    key_paths(&plan_to_json(&plan), "", &mut written);
    // A null optional value (a flat object's top plane) is one leaf; its documented children
    // stand for it.
    let documented = documented_plan_keys();
    let undocumented: Vec<&String> = written
        .iter()
        .filter(|k| !documented.contains(*k) && !documented.iter().any(|d| d.starts_with(&format!("{k}."))))
        .collect();
    assert!(
        undocumented.is_empty(),
        "written but not in docs/formats.md: {undocumented:?}"
    );
    let unwritten: Vec<&String> = documented.iter().filter(|d| !written.contains(*d)).collect();
    assert!(unwritten.is_empty(), "documented but not written: {unwritten:?}");
}

#[cfg(feature = "sim")]
mod sim {
    use super::root;
    use graspsim::campaign::{CampaignSpec, TrialSpec, expand};
    use std::path::Path;

    use crate::common::cli::graspsim;

    fn rows(path: &Path) -> Vec<std::collections::BTreeMap<String, String>> {
        let mut reader = csv::Reader::from_path(path).unwrap();
        let header: Vec<String> = reader.headers().unwrap().iter().map(str::to_string).collect();
        reader
            .records()
            .map(|r| {
                header
                    .iter()
                    .cloned()
                    .zip(r.unwrap().iter().map(str::to_string))
                    .filter(|(k, _)| !k.ends_with("_ms"))
                    .collect()
            })
            .collect()
    }

    fn expand_file(dir: &Path, name: &str, text: &str) -> Vec<TrialSpec> {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let spec = CampaignSpec::load(&path).unwrap();
        expand(&spec, &path, &|_| Ok(vec!["Dextro".into(), "Yippi".into()])).unwrap()
    }

    const SECTIONS: &str = "[points]\nmodalities = [\"laser\", \"stereo\"]\nplanners = [\"paper\"]\n";

    #[test]
    fn a_scene_named_relatively_absolutely_or_roundabout_is_one_identity() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::create_dir(d.join("sub")).unwrap();
        std::fs::write(d.join("sub/s01.toml"), "").unwrap();
        let abs = d.join("sub/s01.toml");
        let spellings = [
            "sub/s01.toml".to_string(),
            "./sub/../sub/s01.toml".to_string(),
            abs.display().to_string(),
        ];
        let trials: Vec<Vec<TrialSpec>> = spellings
            .iter()
            .enumerate()
            .map(|(i, s)| {
                expand_file(
                    d,
                    &format!("c{i}.toml"),
                    &format!("name = \"c\"\nseed = 9\nscenes = [\"{s}\"]\n{SECTIONS}"),
                )
            })
            .collect();
        assert_eq!(trials[0][0].scene_name, "sub/s01");
        assert_eq!(trials[0], trials[1]);
        assert_eq!(trials[0], trials[2]);
        // A scene outside the campaign's folder is named by the way there.
        std::fs::create_dir(d.join("camp")).unwrap();
        let outside = expand_file(
            &d.join("camp"),
            "c.toml",
            &format!(
                "name = \"c\"\nseed = 9\nscenes = [\"{}\"]\n{SECTIONS}",
                abs.display()
            ),
        );
        assert_eq!(outside[0].scene_name, "../sub/s01");
    }

    #[test]
    fn the_same_scene_by_relative_and_absolute_path_runs_identical_trials() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::copy(root().join("scenes/paper/s01.toml"), d.join("s01.toml")).unwrap();
        let laser = "[points]\nmodalities = [\"laser\"]\nplanners = [\"paper\"]\n";
        let abs = d.join("s01.toml");
        let mut results = Vec::new();
        for (name, scene) in [
            ("rel", "s01.toml".to_string()),
            ("abs", abs.display().to_string()),
        ] {
            let campaign = d.join(format!("{name}.toml"));
            std::fs::write(
                &campaign,
                format!("name = \"x\"\nseed = 4\nscenes = [\"{scene}\"]\n{laser}"),
            )
            .unwrap();
            let out = d.join(format!("res-{name}"));
            let o = crate::common::cli::campaign(&campaign, &out, &root(), &[]);
            assert!(o.status.success(), "{}", crate::common::cli::stderr(&o));
            results.push(rows(&out.join("trials.csv")));
        }
        assert_eq!(results[0].len(), 2);
        assert_eq!(results[0][0]["scene"], "s01");
        assert_eq!(results[0], results[1]);
    }

    #[test]
    fn a_planner_that_cannot_start_is_loud_and_a_script_beside_the_campaign_runs() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let scene = root().join("scenes/paper/s01.toml");
        std::fs::copy(root().join("examples/planners/centroid.py"), d.join("planner.py")).unwrap();
        let campaign = d.join("ext.toml");
        std::fs::write(
            &campaign,
            format!(
                "name = \"ext\"\nseed = 5\nscenes = [\"{}\"]\n[points]\nmodalities = [\"laser\"]\n\
                 planners = [\"beside\", \"missing\"]\n\
                 [planners.beside]\ncommand = [\"python3\", \"planner.py\"]\n\
                 [planners.missing]\ncommand = [\"python3\", \"xplanner.py\"]\n",
                scene.display()
            ),
        )
        .unwrap();
        // Run from another folder: planner.py is found beside the campaign file.
        let run = |strict: bool, out: &str| {
            let out = d.join(out);
            let extra: &[&str] = if strict { &["--strict"] } else { &[] };
            (crate::common::cli::campaign(&campaign, &out, &root(), extra), out)
        };
        let (o, out) = run(false, "loose");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{stderr}");
        assert!(stderr.contains("planner `beside`: 2 trials:"), "{stderr}");
        let warning = stderr
            .lines()
            .find(|l| l.starts_with("warning: planner `missing`"))
            .unwrap_or_else(|| panic!("a warning naming the planner: {stderr}"));
        assert!(
            warning.contains("2 of 2 trials") && warning.contains("planner_error"),
            "{warning}"
        );
        assert!(!stderr.contains("warning: planner `beside`"), "{stderr}");
        let report = std::fs::read_to_string(out.join("report.md")).unwrap();
        let first_section = report.find("## ").unwrap();
        assert!(
            report[first_section..].starts_with("## Warning: failing planners"),
            "{report}"
        );
        for r in rows(&out.join("trials.csv")) {
            match r["planner"].as_str() {
                "beside" => assert!(
                    ["on_optimal_grasp", "off_optimal_grasp"].contains(&r["outcome"].as_str()),
                    "{r:?}"
                ),
                _ => assert_eq!(r["outcome"], "planner_error", "{r:?}"),
            }
        }
        let (o, _) = run(true, "strict");
        assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stderr).contains("warning: planner `missing`"));
    }

    #[test]
    fn a_square_box_has_two_optimal_axes_and_the_papers_objects_one() {
        let square =
            graspsim::world::objects::ObjectSpec::load(&root().join("tests/data/objects/square_box.toml"))
                .unwrap();
        let axes = square.optimal_axes_local();
        assert_eq!(axes.len(), 2, "{axes:?}");
        assert!(axes[0].dot(&axes[1]).abs() < 1e-12);
        for entry in std::fs::read_dir(root().join("models/objects")).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "toml") {
                continue; // meshes/: the mesh objects' files
            }
            let object = graspsim::world::objects::ObjectSpec::load(&path).unwrap();
            let axes = object.optimal_axes_local();
            assert!(axes.len() <= 1, "{}: {axes:?}", path.display());
            assert_eq!(axes.first().copied(), object.optimal_grasp_local().axis);
        }
    }

    #[test]
    fn random_placements_of_one_object_stand_alone() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("one.toml");
        std::fs::write(
            &path,
            "name = \"one\"\nseed = 2\n[points]\nmodalities = [\"laser\"]\nplanners = [\"paper\"]\n\
             [random]\nobjects = [\"Dextro\"]\nplacements_per_object = 3\n",
        )
        .unwrap();
        let spec = CampaignSpec::load(&path).unwrap();
        let trials = expand(&spec, &path, &|_| Ok(Vec::new())).unwrap();
        assert_eq!(trials.len(), 3);
        for t in &trials {
            match &t.scene {
                graspsim::campaign::SceneRef::Random { neighbours, .. } => assert!(neighbours.is_empty()),
                other => panic!("{other:?}"),
            }
        }
        // Asking for a neighbour that cannot exist stays an error naming the field.
        std::fs::write(
            &path,
            "name = \"one\"\nseed = 2\n[points]\n[random]\nobjects = [\"Dextro\"]\nneighbours = 1\n",
        )
        .unwrap();
        let err = CampaignSpec::load(&path).unwrap_err().to_string();
        assert!(err.contains("random.neighbours"), "{err}");
    }

    #[test]
    fn plan_takes_a_viewpoint_for_a_cloud_without_one() {
        let dir = tempfile::tempdir().unwrap();
        let (mut cloud, _) = graspsim::cloud::synthetic::synthetic_table_scene(20_000, 5);
        cloud.viewpoint = None;
        let ply = dir.path().join("scene.ply");
        graspsim::io::write_cloud(&ply, &cloud, graspsim::io::Encoding::Binary).unwrap();
        let out = dir.path().join("plan.json");
        let o = graspsim(
            &[
                "plan",
                ply.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--viewpoint",
                "0",
                "-0.6",
                "0.7",
            ],
            &root(),
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let plan: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        assert_eq!(plan["viewpoint"], serde_json::json!([0.0, -0.6, 0.7]));
        let o = graspsim(
            &["plan", ply.to_str().unwrap(), "--viewpoint", "0", "nan", "1"],
            &root(),
        );
        assert_eq!(o.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&o.stderr).contains("--viewpoint"));
    }
}
