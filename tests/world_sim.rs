//! The simulated world in MuJoCo: every paper scene compiles, its objects settle on the table and
//! stay put while the arm holds its home pose; the generated MJCF opens from disk with its assets;
//! names with XML's markup characters reach MuJoCo exactly as given.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

mod common;

use common::copy_tree;
use graspsim::exec::robot_trial::TrialSettings;
use graspsim::exec::settle::settled_data;
use graspsim::world::{Models, Scene, Shape};
use mujoco_rs::prelude::{MjModel, MjtObjBase};
use std::path::{Path, PathBuf};

fn paper_scenes() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/paper");
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}

#[test]
fn paper_scenes_settle_and_stay_put_while_the_arm_holds_home() {
    let models = Models::load_default().expect("shipped models load");
    let home = TrialSettings::default().home_q;
    for path in paper_scenes() {
        let scene = Scene::load(&path, &models.library, &models.world).unwrap();
        let compiled = models
            .compile(&scene)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut data = settled_data(&compiled, &home, 0.5).unwrap();
        let before: Vec<_> = compiled
            .objects
            .iter()
            .map(|o| compiled.body_pose(&data, o.body))
            .collect();
        for (obj, pose) in scene.objects.iter().zip(&before) {
            // Settling moved nothing by more than a millimetre from where the scene put it.
            let placed = obj.pose.translation.vector;
            let now = pose.translation.vector;
            let lift = obj.spec.shape.half_extents().z;
            let settled_dz = now.z - placed.z;
            assert!(
                (now.xy() - placed.xy()).norm() < 1e-3,
                "{}: {} slid {:.2} mm while settling",
                path.display(),
                obj.spec.name,
                (now.xy() - placed.xy()).norm() * 1e3
            );
            assert!(
                settled_dz > -1e-3 && settled_dz < 2.0 * lift + 1e-3,
                "{}: {} at z {}",
                path.display(),
                obj.spec.name,
                now.z
            );
        }
        // One more second: drift under 1 mm, no interpenetration beyond MuJoCo's soft-contact depth.
        let steps = (1.0 / compiled.model.opt().timestep).round() as usize;
        let ctrl: Vec<f64> = data.ctrl().to_vec();
        for _ in 0..steps {
            data.ctrl_mut().copy_from_slice(&ctrl);
            data.step();
        }
        for (i, o) in compiled.objects.iter().enumerate() {
            let after = compiled.body_pose(&data, o.body);
            let drift = (after.translation.vector - before[i].translation.vector).norm();
            assert!(
                drift < 1e-3,
                "{}: {} drifted {:.3} mm in 1 s",
                path.display(),
                o.name,
                drift * 1e3
            );
            let tilt = after.rotation.angle_to(&before[i].rotation);
            assert!(tilt < 0.01, "{}: {} turned {tilt} rad", path.display(), o.name);
        }
        for c in data.contact().iter() {
            assert!(
                c.dist > -2e-3,
                "{}: contact penetrates {:.2} mm",
                path.display(),
                -c.dist * 1e3
            );
        }
        let warnings: i32 = data.warning().iter().map(|w| w.number).sum();
        assert_eq!(warnings, 0, "{}: MuJoCo warnings", path.display());
    }
}

#[test]
fn the_generated_mjcf_loads_from_disk_with_its_assets() {
    let models = Models::load_default().unwrap();
    let scene = Scene::load(&paper_scenes()[0], &models.library, &models.world).unwrap();
    let mjcf = models.scene_mjcf(&scene).unwrap();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("scene.xml"), &mjcf.xml).unwrap();
    for (name, bytes) in &mjcf.assets {
        std::fs::write(dir.path().join(name), bytes).unwrap();
    }
    let model =
        mujoco_rs::prelude::MjModel::from_xml(dir.path().join("scene.xml")).expect("MuJoCo opens the file");
    assert!(model.ngeom() > 10);
    for name in ["stereo_left", "stereo_right"] {
        assert!(
            model
                .name_to_id(mujoco_rs::prelude::MjtObjBase::mjOBJ_CAMERA, name)
                .is_some(),
            "{name}"
        );
    }
}

#[test]
fn a_broken_arm_urdf_in_a_models_directory_is_named() {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models");
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("grippers")).unwrap();
    for entry in [
        "grippers/ottobock_calliper.toml",
        "grippers/ottobock_calliper.urdf",
        "world.toml",
    ] {
        std::fs::copy(src.join(entry), dir.path().join(entry)).unwrap();
    }
    std::fs::create_dir(dir.path().join("objects")).unwrap();
    std::fs::copy(
        src.join("objects/dextro.toml"),
        dir.path().join("objects/dextro.toml"),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("arm.urdf"),
        "<robot name=\"x\"><link name=\"a\"/>",
    )
    .unwrap();
    let err = Models::load(dir.path())
        .expect_err("a broken URDF is rejected")
        .to_string();
    assert!(err.contains("arm.urdf"), "{err}");
}

/// The model's name: MuJoCo keeps it first in the names blob.
fn model_name(model: &MjModel) -> String {
    let names: Vec<u8> = model.names().iter().map(|&c| c as u8).collect();
    let end = names.iter().position(|&c| c == 0).unwrap_or(names.len());
    String::from_utf8(names[..end].to_vec()).unwrap()
}

/// The id of `name` of kind `kind`, which must exist.
fn id(model: &MjModel, kind: MjtObjBase, name: &str) -> usize {
    model
        .name_to_id(kind, name)
        .unwrap_or_else(|| panic!("no {kind:?} named {name:?}"))
}

/// Library objects, instances and the scene named (through the library API, which does not
/// restrict names as the object files do) with `<`, `&`, `"`, `'` and `>`: the scene compiles, and
/// MuJoCo finds every body, geom, texture, material and mesh under the name as given, with the
/// geoms' references to their material and mesh resolved.
#[test]
fn names_with_markup_characters_round_trip_through_mujocos_loader() {
    let models = Models::load_default().unwrap();
    let mut scene = Scene::load(&paper_scenes()[0], &models.library, &models.world).unwrap();
    let kinds: Vec<&str> = scene.objects.iter().map(|o| o.spec.name.as_str()).collect();
    assert_eq!(kinds, ["Dextro", "Yippi"], "s01: a box and a revolved object");
    scene.name = r#"scene <&"'> one"#.to_string();
    for (o, name) in scene
        .objects
        .iter_mut()
        .zip([r#"Dex<&"'>tro"#, r#"Y&ippi's "<cup>""#])
    {
        o.spec.name = name.to_string();
        o.instance = format!("{name}#2");
    }
    let compiled = models.compile(&scene).expect("the scene compiles");
    let model = &compiled.model;
    assert_eq!(model_name(model), format!("graspsim_{}", scene.name));
    for (o, body) in scene.objects.iter().zip(&compiled.objects) {
        let (kind, instance) = (&o.spec.name, &o.instance);
        assert_eq!(
            body.body,
            id(model, MjtObjBase::mjOBJ_BODY, &format!("obj_{instance}"))
        );
        id(model, MjtObjBase::mjOBJ_JOINT, &format!("obj_{instance}_free"));
        let material = id(model, MjtObjBase::mjOBJ_MATERIAL, &format!("mat_{kind}"));
        let texture = id(model, MjtObjBase::mjOBJ_TEXTURE, &format!("tex_{kind}"));
        assert!(model.mat_texid()[material].contains(&(texture as i32)), "{kind}");
        let (geom, mesh) = if matches!(o.spec.shape, Shape::Revolved { .. }) {
            (format!("obj_{instance}_0"), Some(format!("mesh_{kind}_0")))
        } else {
            (format!("obj_{instance}"), None)
        };
        let geom = id(model, MjtObjBase::mjOBJ_GEOM, &geom);
        assert_eq!(model.geom_matid()[geom], material as i32, "{geom}");
        assert_eq!(model.geom_bodyid()[geom], body.body as i32, "{geom}");
        if let Some(mesh) = mesh {
            assert_eq!(
                model.geom_dataid()[geom],
                id(model, MjtObjBase::mjOBJ_MESH, &mesh) as i32
            );
        }
    }
}

/// Copies the shipped models into `to`.
fn copy_models(to: &Path) {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models");
    std::fs::create_dir_all(to.join("objects")).unwrap();
    std::fs::create_dir_all(to.join("grippers")).unwrap();
    for entry in [
        "arm.urdf",
        "grippers/ottobock_calliper.toml",
        "grippers/ottobock_calliper.urdf",
        "world.toml",
    ] {
        std::fs::copy(src.join(entry), to.join(entry)).unwrap();
    }
    copy_tree(&src.join("objects"), &to.join("objects"));
}

/// What file input lets through: a models folder and a scene folder with `&` and `'` in their
/// names, and a scene file without a `name`, whose name is then its file stem with `<`, `&`, `"`
/// and `'`: the scene loads, compiles, and the model carries that name.
#[test]
fn a_scene_named_by_a_file_with_markup_characters_compiles_under_that_name() {
    let dir = tempfile::tempdir().unwrap();
    let models_dir = dir.path().join("mo&d'els");
    copy_models(&models_dir);
    let models = Models::load(&models_dir).expect("models load from a folder with & and '");
    let scenes = dir.path().join("sc&enes'");
    std::fs::create_dir(&scenes).unwrap();
    let text = std::fs::read_to_string(&paper_scenes()[0]).unwrap();
    let unnamed: String = text
        .lines()
        .filter(|l| !l.starts_with("name = \"s01\""))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(unnamed, text, "the scene's own name is removed");
    let path = scenes.join(r#"it's <a> & "b".toml"#);
    std::fs::write(&path, unnamed).unwrap();
    let scene = Scene::load(&path, &models.library, &models.world).unwrap();
    assert_eq!(scene.name, r#"it's <a> & "b""#);
    let compiled = models.compile(&scene).expect("the scene compiles");
    assert_eq!(model_name(&compiled.model), format!("graspsim_{}", scene.name));
    assert_eq!(compiled.objects.len(), 2);
}
