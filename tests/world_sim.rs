//! The simulated world in MuJoCo: every paper scene compiles, its objects settle on the table and
//! stay put while the arm holds its home pose; the generated MJCF opens from disk with its assets.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

use graspsim::exec::settle::settled_data;
use graspsim::exec::trial::TrialSettings;
use graspsim::world::{Models, Scene};
use std::path::PathBuf;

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
        let mut data = settled_data(&compiled.model, &home, 0.5).unwrap();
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
    for entry in ["gripper.toml", "world.toml"] {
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
