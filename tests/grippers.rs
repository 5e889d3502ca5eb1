//! The grippers as files (models/grippers/NAME.urdf + NAME.toml): the shipped three load, build a
//! scene that MuJoCo compiles, plan with `plan --gripper`; bad files are refused naming the file
//! and the field (exit 2); and the planner's collision model agrees with MuJoCo's collision
//! detection on sampled hand poses and openings.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) and the graspsim binary

use graspsim::grasp::GripperSpec;
use graspsim::grasp::collision::{HandModel, PrimitiveShape};
use graspsim::grasp::gripper::SHIPPED_GRIPPERS;
use graspsim::math::{Iso3, Point3, UnitQuat};
use graspsim::overrides::Overrides;
use graspsim::world::{Models, RobotIndex, Scene};
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use parry3d_f64::math::Vector as PVec;
use parry3d_f64::query::PointQuery;
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn models_dir() -> PathBuf {
    root().join("models")
}

fn graspsim(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_graspsim"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("runs")
}

#[test]
fn the_three_grippers_load_and_their_scenes_compile() {
    for name in SHIPPED_GRIPPERS {
        let g = GripperSpec::load_named(&models_dir(), name).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(g.name, name);
        // The whole robot with this hand in a paper scene, as a campaign builds it.
        let set = Overrides::parse(&[format!("world.arm.gripper={name}").as_str()]).unwrap();
        let models = Models::load_with(&models_dir(), &set).unwrap();
        assert_eq!(models.gripper, g);
        let scene = Scene::load(
            &root().join("scenes/paper/s01.toml"),
            &models.library,
            &models.world,
        )
        .unwrap();
        let mjcf = models.scene_mjcf(&scene).unwrap();
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("scene.xml"), &mjcf.xml).unwrap();
        for (file, bytes) in &mjcf.assets {
            std::fs::write(dir.path().join(file), bytes).unwrap();
        }
        let model =
            MjModel::from_xml(dir.path().join("scene.xml")).unwrap_or_else(|e| panic!("{name}: {e:?}"));
        let robot = RobotIndex::resolve(&model).unwrap();
        // The finger joints open to half the maximum opening each.
        for r in robot.finger_range {
            assert!((r[1] - g.max_opening_m / 2.0).abs() < 1e-12, "{name}: {r:?}");
        }
        // A mimic joint in the URDF is a MuJoCo equality constraint.
        let mimic = g.fingers.iter().any(|f| f.mimics_other);
        assert_eq!(mjcf.xml.contains("<equality>"), mimic, "{name}");
        assert_eq!(mimic, name != "ottobock_calliper", "{name}");
    }
}

#[test]
fn plan_takes_a_gripper_file() {
    let dir = tempfile::tempdir().unwrap();
    let real = root().join("tests/data/real/haf_grasping/table1_mult_obj_rcs_1428580506606673.pcd");
    for name in SHIPPED_GRIPPERS {
        let file = models_dir().join(format!("grippers/{name}.toml"));
        let out = format!("{name}.json");
        let o = graspsim(
            &[
                "plan",
                real.to_str().unwrap(),
                "--gripper",
                file.to_str().unwrap(),
                "--out",
                &out,
            ],
            dir.path(),
        );
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

#[test]
fn gripper_show_draws_each_shipped_hand_and_refuses_a_bad_file() {
    let dir = tempfile::tempdir().unwrap();
    for name in SHIPPED_GRIPPERS {
        let png = format!("{name}.png");
        let o = graspsim(&["gripper", "show", name, "--out", &png], dir.path());
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(text.contains(name) && text.contains("opening"), "{text}");
        let bytes = std::fs::read(dir.path().join(&png)).unwrap();
        assert!(
            bytes.starts_with(b"\x89PNG") && bytes.len() > 10_000,
            "{name}: {} bytes",
            bytes.len()
        );
    }
    // A file by path, default picture name.
    let file = models_dir().join("grippers/franka_hand.toml");
    let o = graspsim(&["gripper", "show", file.to_str().unwrap()], dir.path());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.path().join("franka_hand.png").is_file());
    // A bad file: exit 2 naming the file and the field.
    let bad = tempfile::tempdir().unwrap();
    let file = broken(bad.path(), false, "max_opening_m = 0.100", "max_opening_m = -0.1");
    let o = graspsim(&["gripper", "show", file.to_str().unwrap()], dir.path());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("ottobock_calliper.toml") && err.contains("max_opening_m"),
        "{err}"
    );
    // An unknown name.
    let o = graspsim(&["gripper", "show", "no_such_hand"], dir.path());
    assert_eq!(o.status.code(), Some(2));
}

/// A copy of the calliper's two files with one text replaced in one of them.
fn broken(dir: &Path, in_urdf: bool, from: &str, to: &str) -> PathBuf {
    let src = models_dir().join("grippers");
    let toml = std::fs::read_to_string(src.join("ottobock_calliper.toml")).unwrap();
    let urdf = std::fs::read_to_string(src.join("ottobock_calliper.urdf")).unwrap();
    let (toml, urdf) = if in_urdf {
        assert!(urdf.contains(from), "{from}");
        (toml, urdf.replacen(from, to, 1))
    } else {
        assert!(toml.contains(from), "{from}");
        (toml.replacen(from, to, 1), urdf)
    };
    std::fs::write(dir.join("ottobock_calliper.toml"), toml).unwrap();
    std::fs::write(dir.join("ottobock_calliper.urdf"), urdf).unwrap();
    dir.join("ottobock_calliper.toml")
}

#[test]
fn bad_gripper_files_are_refused_naming_the_file_and_the_field() {
    let cases: [(&str, bool, &str, &str, &[&str]); 6] = [
        (
            "a missing joint",
            false,
            "thumb = \"thumb\"",
            "thumb = \"no_such_joint\"",
            &["ottobock_calliper.toml", "`fingers.thumb`", "no_such_joint"],
        ),
        (
            "a negative stroke",
            true,
            "<limit lower=\"0\" upper=\"0.05\"",
            "<limit lower=\"0\" upper=\"-0.05\"",
            &["ottobock_calliper.urdf", "joint `thumb`.limit", "stroke"],
        ),
        (
            "a TCP outside the hand's reach",
            false,
            "xyz = [0.0, 0.0, 0.0]",
            "xyz = [0.0, 0.0, 0.2]",
            &["ottobock_calliper.toml", "`tcp.xyz`", "reach"],
        ),
        (
            "a mesh that does not exist",
            true,
            "<geometry><box size=\"0.08 0.13 0.07\"/></geometry>",
            "<geometry><mesh filename=\"meshes/palm.stl\"/></geometry>",
            &["ottobock_calliper.urdf", "mesh.filename", "palm.stl"],
        ),
        (
            "a revolute finger",
            true,
            "<joint name=\"thumb\" type=\"prismatic\">",
            "<joint name=\"thumb\" type=\"revolute\">",
            &["ottobock_calliper.toml", "`fingers.thumb`", "prismatic"],
        ),
        (
            "an axis that does not open",
            true,
            "<axis xyz=\"0 -1 0\"/>",
            "<axis xyz=\"0 0 1\"/>",
            &["ottobock_calliper.urdf", "joint `thumb`.axis"],
        ),
    ];
    let real = root().join("tests/data/real/haf_grasping/table1_mult_obj_rcs_1428580506606673.pcd");
    for (what, in_urdf, from, to, wants) in cases {
        let dir = tempfile::tempdir().unwrap();
        let file = broken(dir.path(), in_urdf, from, to);
        let e = GripperSpec::load(&file).unwrap_err().to_string();
        for w in wants {
            assert!(e.contains(w), "{what}: {w:?} not in {e}");
        }
        // The command line: exit 2 with the same message, no panic.
        let o = graspsim(
            &[
                "plan",
                real.to_str().unwrap(),
                "--gripper",
                file.to_str().unwrap(),
            ],
            dir.path(),
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert!(!err.contains("panicked"), "{what}: {err}");
        for w in wants {
            assert!(err.contains(w), "{what}: {w:?} not in {err}");
        }
    }
    // An unknown gripper name lists the shipped ones.
    let e = GripperSpec::load_named(&models_dir(), "no_such_hand")
        .unwrap_err()
        .to_string();
    assert!(e.contains("franka_hand") && e.contains("no_such_hand"), "{e}");
}

/// Signed distance of a hand-frame point from one primitive of the planner's hand model
/// (negative inside), metres.
fn signed_distance(shape: &PrimitiveShape, pose: &Iso3, p: &Point3) -> f64 {
    let l = pose.inverse() * p;
    let v = PVec::new(l.x, l.y, l.z);
    let from_projection = |proj: parry3d_f64::query::PointProjection| {
        let d = proj.point - v;
        let d = (d.x * d.x + d.y * d.y + d.z * d.z).sqrt();
        if proj.is_inside { -d } else { d }
    };
    match shape {
        PrimitiveShape::Cuboid(c) => from_projection(c.project_local_point(v, false)),
        PrimitiveShape::Cylinder(c) => from_projection(c.project_local_point(v, false)),
        PrimitiveShape::Ball(b) => (l.coords.norm()) - b.radius,
        PrimitiveShape::Capsule { half_height, radius } => {
            let y = l.y - l.y.clamp(-half_height, *half_height);
            (l.x * l.x + y * y + l.z * l.z).sqrt() - radius
        }
    }
}

/// The planner's hand model against MuJoCo's collision detection, on 12 000 sampled probe points
/// per gripper around the hand at random openings, the hand at an arbitrary pose in the world.
///
/// The probe: a MuJoCo sphere of 0.1 mm radius (a free body) at the point, touching the hand when
/// mj_collision reports a contact between it and a hand geom; the planner's answer: the point
/// inside one of the hand's primitives (`HandModel::new(gripper, opening, 0)`, no point margin).
/// Boundary: samples whose signed distance from the hand's surface is within 1 mm are left out
/// (there the probe's radius and MuJoCo's convex solver tolerances decide), and said so; every
/// other sample must agree, at least 10 000 of them, with both answers frequent.
#[test]
fn the_planner_and_mujoco_see_the_same_hand() {
    const SAMPLES: usize = 12_000;
    const BOUNDARY_M: f64 = 1e-3;
    const PROBE_M: f64 = 1e-4;
    for name in SHIPPED_GRIPPERS {
        let g = GripperSpec::load_named(&models_dir(), name).unwrap();
        let hand_pose = Iso3::from_parts(
            nalgebra::Translation3::new(0.1, -0.2, 0.7),
            UnitQuat::from_euler_angles(0.4, -1.1, 2.3),
        );
        let probe = format!(
            "<body name=\"probe\" pos=\"0 0 3\"><freejoint name=\"probe\"/><geom name=\"probe\" type=\"sphere\" \
             size=\"{PROBE_M}\" mass=\"0.01\" contype=\"1\" conaffinity=\"1\"/></body>"
        );
        let xml = graspsim::world::arm::hand_document(&g, &hand_pose, "<option gravity=\"0 0 0\"/>", &probe);
        let model = MjModel::from_xml_string(&xml).unwrap_or_else(|e| panic!("{name}: {e:?}\n{xml}"));
        let mut data = MjData::new(&model);
        let id = |ty, n: &str| model.name_to_id(ty, n).unwrap_or_else(|| panic!("{name}: {n}"));
        let probe_geom = id(MjtObjBase::mjOBJ_GEOM, "probe");
        let probe_qpos = model.jnt_qposadr()[id(MjtObjBase::mjOBJ_JOINT, "probe")] as usize;
        let finger_qpos: Vec<usize> = ["finger_thumb", "finger_index"]
            .iter()
            .map(|j| model.jnt_qposadr()[id(MjtObjBase::mjOBJ_JOINT, j)] as usize)
            .collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(27);
        let (mut touch, mut free, mut boundary) = (0usize, 0usize, 0usize);
        let mut disagreements = Vec::new();
        while touch + free < SAMPLES {
            let opening = rng.random_range(0.0..=g.max_opening_m);
            let hand = HandModel::new(&g, opening, 0.0);
            // A point in the box around one of the hand's primitives, 10 mm larger on each side.
            let s = &hand.solids[rng.random_range(0..hand.solids.len())];
            let p = Point3::new(
                rng.random_range(s.aabb_min.x - 0.01..s.aabb_max.x + 0.01),
                rng.random_range(s.aabb_min.y - 0.01..s.aabb_max.y + 0.01),
                rng.random_range(s.aabb_min.z - 0.01..s.aabb_max.z + 0.01),
            );
            let sd = hand
                .solids
                .iter()
                .map(|s| signed_distance(&s.shape, &s.pose, &p))
                .fold(f64::INFINITY, f64::min);
            if sd.abs() < BOUNDARY_M {
                boundary += 1;
                continue;
            }
            let planner = hand.solids.iter().any(|s| s.contains(&p));
            for &a in &finger_qpos {
                data.qpos_mut()[a] = opening / 2.0;
            }
            let w = hand_pose * p;
            data.qpos_mut()[probe_qpos..probe_qpos + 7].copy_from_slice(&[w.x, w.y, w.z, 1.0, 0.0, 0.0, 0.0]);
            data.kinematics();
            data.collision();
            let mujoco = data.contact().iter().any(|c| {
                (c.geom[0] as usize == probe_geom || c.geom[1] as usize == probe_geom) && c.dist < 0.0
            });
            if planner != mujoco {
                disagreements.push((opening, p, sd, planner, mujoco));
            }
            if planner {
                touch += 1;
            } else {
                free += 1;
            }
        }
        eprintln!(
            "{name}: {touch} touching, {free} free, {boundary} left out within {BOUNDARY_M} m of the surface, \
             {} disagreements",
            disagreements.len()
        );
        assert!(
            disagreements.is_empty(),
            "{name}: {:?}",
            &disagreements[..disagreements.len().min(5)]
        );
        assert!(
            touch > SAMPLES / 5 && free > SAMPLES / 5,
            "{name}: {touch} touch, {free} free"
        );
    }
}
