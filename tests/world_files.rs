//! Scene and model files: the shipped ones load, bad ones give clear errors that name the file,
//! the field and what was expected — never a panic.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

mod common;

use common::root;
use graspsim::world::config::WorldConfig;
use graspsim::world::objects::{ObjectLibrary, ObjectSpec};
use graspsim::world::scene::{Scene, polygon_gap, world_footprint};
use std::path::Path;

fn library() -> ObjectLibrary {
    ObjectLibrary::load_dir(&root().join("models/objects")).expect("shipped objects load")
}

fn world() -> WorldConfig {
    WorldConfig::load(&root().join("models/world.toml")).expect("shipped world loads")
}

fn scene_from(text: &str) -> Result<Scene, String> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad_scene.toml");
    std::fs::write(&path, text).unwrap();
    Scene::load(&path, &library(), &world()).map_err(|e| e.to_string())
}

#[test]
fn the_library_has_the_papers_ten_objects_and_only_manner_is_too_wide() {
    let lib = library();
    // The paper's objects are numbered 1..10; the shipped mesh objects (YCB) 100 and above.
    let names: Vec<String> = lib
        .names_by_number()
        .into_iter()
        .filter(|n| lib.get(n).unwrap().number <= 10)
        .collect();
    assert_eq!(
        names,
        [
            "Dextro", "Yippi", "Snickers", "Cafemio", "Exotic", "Manner", "Maroni", "Cappy", "Smoothie",
            "Koala"
        ]
    );
    let hand = graspsim::grasp::GripperSpec::default_hand();
    for name in &names {
        let g = lib.get(name).unwrap().optimal_grasp_local();
        let fits = g.width_m + hand.approach_clearance_m <= hand.max_opening_m;
        assert_eq!(fits, name != "Manner", "{name}: width {} m", g.width_m);
    }
}

#[test]
fn paper_scenes_pair_each_object_four_times_with_different_neighbours() {
    let lib = library();
    let w = world();
    let mut neighbours: std::collections::BTreeMap<String, Vec<String>> = Default::default();
    let mut n = 0;
    for entry in std::fs::read_dir(root().join("scenes/paper")).unwrap() {
        let path = entry.unwrap().path();
        let scene = Scene::load(&path, &lib, &w).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(scene.objects.len(), 2, "{}", path.display());
        let (a, b) = (&scene.objects[0].spec.name, &scene.objects[1].spec.name);
        neighbours.entry(a.clone()).or_default().push(b.clone());
        neighbours.entry(b.clone()).or_default().push(a.clone());
        let gap = polygon_gap(
            &world_footprint(&scene.objects[0]),
            &world_footprint(&scene.objects[1]),
        );
        assert!(gap >= w.placement.min_gap_m);
        n += 1;
    }
    assert_eq!(n, 20);
    assert_eq!(neighbours.len(), 10);
    for (name, list) in neighbours {
        let mut unique = list.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(list.len(), 4, "{name} appears {} times", list.len());
        assert_eq!(unique.len(), 4, "{name} has a repeated neighbour: {list:?}");
    }
}

#[test]
fn random_placement_is_seeded_and_valid() {
    let (lib, w) = (library(), world());
    let names = vec!["Manner".to_string(), "Cappy".to_string()];
    let any = graspsim::world::scene::PlacementDistribution {
        yaw_deg: [-90.0, 90.0],
        x_m: None,
        y_m: None,
    };
    let a = Scene::random("r", &names, 11, &any, &lib, &w).unwrap();
    let b = Scene::random("r", &names, 11, &any, &lib, &w).unwrap();
    let c = Scene::random("r", &names, 12, &any, &lib, &w).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    // The yaw range and the region are kept; a fixed yaw is that yaw.
    let narrow = graspsim::world::scene::PlacementDistribution {
        yaw_deg: [55.0, 125.0],
        x_m: Some([-0.05, 0.1]),
        y_m: None,
    };
    for seed in 0..20 {
        let s = Scene::random("r", &names, seed, &narrow, &lib, &w).unwrap();
        for o in &s.objects {
            let yaw = o.yaw.to_degrees();
            assert!((55.0..125.0).contains(&yaw), "{yaw}");
            let x = o.pose.translation.vector.x;
            assert!((-0.05..0.1).contains(&x), "{x}");
        }
    }
    let fixed = graspsim::world::scene::PlacementDistribution {
        yaw_deg: [90.0, 90.0],
        ..narrow
    };
    let s = Scene::random("r", &names, 3, &fixed, &lib, &w).unwrap();
    assert!(s.objects.iter().all(|o| (o.yaw.to_degrees() - 90.0).abs() < 1e-9));
    for (bad, field) in [
        ([100.0, 50.0], "random.yaw_deg"),
        ([-200.0, 50.0], "random.yaw_deg"),
        ([f64::NAN, 50.0], "random.yaw_deg"),
    ] {
        let d = graspsim::world::scene::PlacementDistribution { yaw_deg: bad, ..any };
        let err = Scene::random("r", &names, 3, &d, &lib, &w)
            .unwrap_err()
            .to_string();
        assert!(err.contains(&format!("`{field}`")), "{err}");
    }
    let d = graspsim::world::scene::PlacementDistribution {
        x_m: Some([-5.0, 0.1]),
        ..any
    };
    let err = Scene::random("r", &names, 3, &d, &lib, &w)
        .unwrap_err()
        .to_string();
    assert!(err.contains("`random.x_m`"), "{err}");
}

fn expect_error(text: &str, needles: &[&str]) {
    let err = scene_from(text).expect_err("a bad scene must be rejected");
    assert!(err.contains("bad_scene.toml"), "names the file: {err}");
    for n in needles {
        assert!(err.contains(n), "error `{err}` should mention `{n}`");
    }
}

#[test]
fn bad_scenes_give_clear_errors() {
    expect_error(
        "[[objects]]\nname = \"Teapot\"\nx_m = 0.0\ny_m = 0.0\n",
        &["objects[0].name", "Teapot", "Dextro"],
    );
    expect_error(
        "[[objects]]\nname = \"Dextro\"\nx_m = 0.0\ny_m = 0.0\ncolour = 3\n",
        &["colour"],
    );
    expect_error(
        "[[objects]]\nname = \"Dextro\"\nx_m = 0.9\ny_m = 0.0\n",
        &["objects[0]", "off the table"],
    );
    expect_error(
        "[[objects]]\nname = \"Dextro\"\nx_m = 0.0\ny_m = 0.0\n[[objects]]\nname = \"Koala\"\nx_m = 0.01\ny_m = 0.01\n",
        &["objects[1]", "must not touch"],
    );
    expect_error("[[objects]]\nname = \"Dextro\"\ny_m = 0.0\n", &["x_m"]);
    expect_error("name = \"empty\"\n", &["objects"]);
    expect_error("[[objects]\nname = ", &["line"]);
}

fn object_error(edit: impl Fn(&str) -> String) -> String {
    let text = std::fs::read_to_string(root().join("models/objects/dextro.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken_object.toml");
    std::fs::write(&path, edit(&text)).unwrap();
    ObjectSpec::load(&path)
        .expect_err("a broken object must be rejected")
        .to_string()
}

#[test]
fn bad_object_files_name_the_field() {
    let e = object_error(|t| {
        t.replace(
            "size_m = [0.062, 0.024, 0.088]",
            "size_m = [0.062, -0.024, 0.088]",
        )
    });
    assert!(
        e.contains("broken_object.toml") && e.contains("shape.size_m[1]") && e.contains("positive"),
        "{e}"
    );
    let e = object_error(|t| t.replace("red_reflectance = 0.75", "red_reflectance = 1.75"));
    assert!(e.contains("optics.red_reflectance"), "{e}");
    let e = object_error(|t| t.replace("mass_kg = 0.052", "mass = 0.052"));
    assert!(e.contains("mass"), "{e}");
    let e = object_error(|t| t.replace("height_m = 0.044", "height_m = 0.5"));
    assert!(e.contains("optimal_grasp.height_m"), "{e}");
    let e = object_error(|t| t.replace("kind = \"box\"", "kind = \"torus\""));
    assert!(e.contains("torus") || e.contains("kind"), "{e}");
}

#[test]
fn missing_files_are_named() {
    let e = WorldConfig::load(Path::new("/nonexistent/world.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/world.toml"), "{e}");
}

#[test]
fn a_bad_figure_camera_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("models/world.toml")).unwrap();
    let path = dir.path().join("world.toml");
    std::fs::write(&path, text.replace("fovy_deg = 38.0", "fovy_deg = 0.0")).unwrap();
    let e = WorldConfig::load(&path).unwrap_err().to_string();
    assert!(
        e.contains("figure_camera.fovy_deg") && e.contains("world.toml"),
        "{e}"
    );
    std::fs::write(
        &path,
        text.replace(
            "look_at_m = [0.03, 0.02, 0.04]",
            "look_at_m = [0.55, -0.50, 0.42]",
        ),
    )
    .unwrap();
    let e = WorldConfig::load(&path).unwrap_err().to_string();
    assert!(e.contains("figure_camera.look_at_m"), "{e}");
    // Without the section the defaults hold.
    let start = text.find("[figure_camera]").unwrap();
    std::fs::write(&path, &text[..start]).unwrap();
    let w = WorldConfig::load(&path).unwrap();
    assert_eq!(
        w.figure_camera,
        graspsim::world::config::FigureCameraConfig::default()
    );
}

/// Every shipped object states its judge range, and the stated range is the one rule's
/// (`ObjectSpec::judge_range_rule`): the central half of the height about the optimal height and
/// of the faces, so no object has a range of its own making.
#[test]
fn shipped_judge_ranges_follow_the_one_rule() {
    let models = graspsim::world::Models::load_default().unwrap();
    for name in models.library.names_by_number() {
        let o = models.library.get(&name).unwrap();
        let g = &o.optimal_grasp;
        let stated = (
            g.height_range_m.expect("height_range_m stated"),
            g.face_half_range_m.expect("face_half_range_m stated"),
        );
        let (rule_range, rule_face) = o.judge_range_rule();
        assert!(
            (stated.0[0] - rule_range[0]).abs() < 1e-6
                && (stated.0[1] - rule_range[1]).abs() < 1e-6
                && (stated.1 - rule_face).abs() < 1e-6,
            "{name}: file {stated:?}, rule {:?}",
            (rule_range, rule_face)
        );
        assert!(rule_range[0] < g.height_m && g.height_m < rule_range[1]);
    }
}
