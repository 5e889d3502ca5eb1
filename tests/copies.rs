//! Many copies of one object in one scene (issue 17 item 5) and the simulator's ground-truth labels
//! (`graspsim scan --labels`, issue 16 item 3): twelve objects, four copies each of three library
//! objects, through `graspsim scene`, `graspsim scan` and a small campaign; and the paper
//! campaign's trial identities and seeds unchanged by instance naming.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

mod common;

use common::root;
use graspsim::campaign::{CampaignSpec, expand};
use graspsim::world::{Models, ObjectSpec, Scene};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn scene_path() -> PathBuf {
    root().join("scenes/clutter/copies12.toml")
}

/// graspsim in the repository's root.
fn graspsim(args: &[&str]) -> std::process::Output {
    common::cli::graspsim(args, &root())
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn models() -> Models {
    Models::load_default().unwrap()
}

/// Reads a binary `x y z label` PCD as graspsim writes it: points and labels.
fn read_labelled(path: &Path) -> (Vec<[f32; 3]>, Vec<u32>) {
    let bytes = std::fs::read(path).unwrap();
    let marker = b"DATA binary\n";
    let start = bytes.windows(marker.len()).position(|w| w == marker).unwrap() + marker.len();
    let header = String::from_utf8_lossy(&bytes[..start]);
    assert!(
        header.contains("FIELDS x y z label\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\n"),
        "{header}"
    );
    let n: usize = header
        .lines()
        .find_map(|l| l.strip_prefix("POINTS "))
        .unwrap()
        .parse()
        .unwrap();
    let data = &bytes[start..];
    assert_eq!(data.len(), 16 * n, "16 bytes per point, nothing after");
    let f = |i: usize| f32::from_le_bytes(data[i..i + 4].try_into().unwrap());
    let points = (0..n)
        .map(|k| [f(16 * k), f(16 * k + 4), f(16 * k + 8)])
        .collect();
    let labels = (0..n)
        .map(|k| u32::from_le_bytes(data[16 * k + 12..16 * k + 16].try_into().unwrap()))
        .collect();
    (points, labels)
}

#[test]
fn twelve_objects_with_copies_compile_with_unique_names_and_shared_assets() {
    let m = models();
    let scene = Scene::load(&scene_path(), &m.library, &m.world).unwrap();
    assert_eq!(scene.objects.len(), 12);
    let names = scene.instance_names();
    let unique: BTreeSet<&String> = names.iter().collect();
    assert_eq!(unique.len(), 12, "{names:?}");
    for kind in ["Dextro", "Smoothie", "Exotic"] {
        let copies: Vec<&String> = names
            .iter()
            .filter(|n| graspsim::world::scene::object_kind(n) == kind)
            .collect();
        assert_eq!(
            copies,
            [
                kind.to_string(),
                format!("{kind}#2"),
                format!("{kind}#3"),
                format!("{kind}#4")
            ]
            .iter()
            .collect::<Vec<_>>()
        );
    }
    let compiled = m.compile(&scene).unwrap();
    // One body per instance, and every object geom's role is its own instance.
    assert_eq!(compiled.objects.len(), 12);
    let roles = compiled.geom_roles();
    for (i, body) in compiled.objects.iter().enumerate() {
        assert_eq!(body.name, names[i]);
        assert!(roles.contains(&graspsim::world::GeomRole::Object(i)));
    }
    assert!(roles.contains(&graspsim::world::GeomRole::Table));

    let dir = tempfile::tempdir().unwrap();
    let xml_path = dir.path().join("scene.xml");
    let o = graspsim(&["scene", s(&scene_path()), "--mjcf", s(&xml_path)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let xml = std::fs::read_to_string(&xml_path).unwrap();
    assert_eq!(xml.matches("<body name=\"obj_").count(), 12);
    assert!(xml.contains("<body name=\"obj_Dextro#4\"") && xml.contains("name=\"obj_Smoothie#3_free\""));
    // Assets once per kind: the table's texture and one per library object.
    assert_eq!(xml.matches("<texture ").count(), 4, "{xml}");
    assert_eq!(xml.matches("<material name=\"mat_Dextro\"").count(), 1);
    for png in ["table.png", "Dextro.png", "Smoothie.png", "Exotic.png"] {
        assert!(dir.path().join(png).is_file(), "{png}");
    }
}

#[test]
fn scan_labels_every_point_with_its_instance() {
    let m = models();
    let scene = Scene::load(&scene_path(), &m.library, &m.world).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for sensor in ["laser", "both"] {
        let cloud = dir.path().join(format!("{sensor}.pcd"));
        let labels = dir.path().join(format!("{sensor}_labels.pcd"));
        let o = graspsim(&[
            "scan",
            s(&scene_path()),
            "--sensor",
            sensor,
            "--out",
            s(&cloud),
            "--labels",
            s(&labels),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let meta: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(cloud.with_extension("json")).unwrap()).unwrap();
        assert_eq!(meta["labels"]["objects"][11], "Exotic#4", "{meta}");
        let (points, labels) = read_labelled(&labels);
        let plain = graspsim::io::read_cloud(&cloud).unwrap();
        assert_eq!(points.len(), plain.len());
        for (p, q) in points.iter().zip(&plain.points) {
            assert_eq!(*p, [q.x as f32, q.y as f32, q.z as f32]);
        }
        let mut count: BTreeMap<u32, usize> = BTreeMap::new();
        let (mut inside, mut outside, mut flat, mut raised) = (0usize, 0usize, 0usize, 0usize);
        for (p, &l) in points.iter().zip(&labels) {
            *count.entry(l).or_default() += 1;
            match l {
                0 => {}
                1 => {
                    if p[2].abs() < 0.01 {
                        flat += 1
                    } else {
                        raised += 1
                    }
                }
                l => {
                    let o = &scene.objects[(l - 2) as usize];
                    let t = o.pose.translation.vector;
                    let reach = o.spec.shape.half_extents().xy().norm() + 0.01;
                    let d = ((p[0] as f64 - t.x).powi(2) + (p[1] as f64 - t.y).powi(2)).sqrt();
                    if d <= reach && (p[2] as f64) < o.spec.shape.half_extents().z * 2.0 + 0.01 {
                        inside += 1
                    } else {
                        outside += 1
                    }
                }
            }
        }
        // Every instance is seen and labelled 2..13; nothing beyond.
        for l in 2..14 {
            assert!(
                count.get(&l).copied().unwrap_or(0) > 100,
                "{sensor}: label {l}: {count:?}"
            );
        }
        assert!(count.keys().all(|&l| l < 14), "{count:?}");
        if sensor == "laser" {
            // The laser's points lie where their ray's geom is (the table is blue: the red laser
            // sees almost none of it).
            assert_eq!(outside, 0, "{sensor}: {count:?}");
        } else {
            // Stereo points carry their left pixel's geom; a wrong match may lie off it.
            assert!(
                outside * 100 <= inside,
                "{sensor}: {outside} of {inside} off their object"
            );
            assert!(
                flat > 10_000 && raised * 20 <= flat,
                "{sensor}: table {flat} flat, {raised} off"
            );
        }
    }
    // A labels file must be PCD.
    let o = graspsim(&[
        "scan",
        s(&scene_path()),
        "--sensor",
        "laser",
        "--out",
        s(&dir.path().join("c.pcd")),
        "--labels",
        s(&dir.path().join("l.ply")),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--labels"));
}

#[test]
fn a_campaign_runs_every_copy_as_its_own_target() {
    let dir = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink(root().join("scenes/clutter"), dir.path().join("clutter")).unwrap();
    let campaign = dir.path().join("copies.toml");
    std::fs::write(
        &campaign,
        "name = \"copies\"\nseed = 2009\nscenes = [\"clutter/copies12.toml\"]\n\
         [points]\nmodalities = [\"laser\"]\nplanners = [\"paper\"]\n\
         [robot]\nmodalities = [\"both\"]\nplanners = [\"paper\"]\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = graspsim(&[
        "campaign",
        "--campaign",
        s(&campaign),
        "--out",
        s(&out),
        "--threads",
        "2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut reader = csv::Reader::from_path(out.join("trials.csv")).unwrap();
    let headers = reader.headers().unwrap().clone();
    let col = |name: &str| headers.iter().position(|h| h == name).unwrap();
    let (kind, object, outcome, seed) = (col("kind"), col("object"), col("outcome"), col("seed"));
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 24);
    let m = models();
    let scene = Scene::load(&scene_path(), &m.library, &m.world).unwrap();
    for k in ["grasp_points", "robot"] {
        let objects: Vec<&str> = rows
            .iter()
            .filter(|r| &r[kind] == k)
            .map(|r| &r[object])
            .collect();
        assert_eq!(objects, scene.instance_names(), "{k}");
    }
    // No trial crashed, and the sensing seed is the scene's (shared by all copies), as for any
    // two objects of one scene.
    assert!(rows.iter().all(|r| &r[outcome] != "crashed"), "{rows:?}");
    let seeds: BTreeSet<&str> = rows
        .iter()
        .filter(|r| &r[kind] == "robot")
        .map(|r| &r[seed])
        .collect();
    assert_eq!(seeds.len(), 1);
    // The execution seeds differ per copy (they derive from the instance name).
    let spec = CampaignSpec::load(&campaign).unwrap();
    let trials = expand(&spec, &campaign, &|p: &Path| {
        Ok(Scene::load(p, &m.library, &m.world)?.instance_names())
    })
    .unwrap();
    let exec: BTreeSet<u64> = trials.iter().map(|t| t.exec_seed).collect();
    assert_eq!(exec.len(), 24);
    // The per-object rates pool the copies of one library object.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["counts"]["table3.per_object.Dextro"]["n"], 4, "{summary}");
    assert_eq!(summary["counts"]["table2.per_object.Smoothie.laser"]["n"], 4);
    assert!(summary["counts"].get("table3.per_object.Dextro#2").is_none());
}

#[test]
fn one_copy_per_object_keeps_the_paper_campaigns_identities_and_seeds() {
    let m = models();
    let path = root().join("scenes/paper.toml");
    let spec = CampaignSpec::load(&path).unwrap();
    let trials = expand(&spec, &path, &|p: &Path| {
        Ok(Scene::load(p, &m.library, &m.world)?.instance_names())
    })
    .unwrap();
    let mut reader = csv::Reader::from_path(root().join("results/baseline/trials.csv")).unwrap();
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), trials.len());
    for (t, r) in trials.iter().zip(&rows) {
        let identity = [
            t.trial.to_string(),
            t.kind.to_string(),
            t.scene_name.clone(),
            t.object.clone(),
            t.modality.as_str().to_string(),
            t.planner.clone(),
            t.repetition.to_string(),
            t.seed.to_string(),
        ];
        let row: Vec<&str> = r.iter().take(8).collect();
        assert_eq!(row, identity.iter().map(String::as_str).collect::<Vec<_>>());
    }
}

#[test]
fn library_names_that_would_need_escaping_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("models/objects/dextro.toml")).unwrap();
    for bad in ["Dex\\\"tro", "Dex<tro", "Dextro#2", "Dex tro", "Dex&tro"] {
        let path = dir.path().join("bad.toml");
        std::fs::write(
            &path,
            text.replacen("name = \"Dextro\"", &format!("name = \"{bad}\""), 1),
        )
        .unwrap();
        let e = ObjectSpec::load(&path).unwrap_err().to_string();
        assert!(e.contains("`name`") && e.contains("ASCII letters"), "{bad}: {e}");
    }
}
