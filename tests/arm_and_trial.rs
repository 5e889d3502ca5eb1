//! The arm (URDF → kinematics → MJCF), IK, motion planning and whole grasp trials in MuJoCo on
//! scenes assembled here: the arm fragment + a table box with its top at z = 0 + free boxes.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

use graspsim::Error;
use graspsim::exec::Outcome;
use graspsim::exec::ik::{
    ArmIndex, IkFailure, IkSettings, SimData, pose_error_vector, solve_ik, solve_ik_indexed,
};
use graspsim::exec::motion::{CollisionChecker, PathKind, PathPlannerSettings, RobotIndex, plan_path};
use graspsim::exec::robot_trial::{Phase, TrialResult, TrialSettings, execute_grasp};
use graspsim::grasp::gripper::GripperSpec;
use graspsim::grasp::plan::{Grasp, InfeasibleReason};
use graspsim::math::{Iso3, Matrix3, Point3, UnitQuat, Vector3};
use graspsim::world::arm::{ArmModel, arm_mjcf};
use graspsim::world::physics::{ObjectContact, PhysicsSettings};
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use nalgebra::Rotation3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

const URDF: &str = include_str!("../models/arm.urdf");

/// A static table box whose top is the plane z = 0.
const TABLE: &str = "<geom name=\"table\" type=\"box\" pos=\"0.45 0 -0.02\" size=\"0.7 0.7 0.02\"/>";

fn scene(base: &Iso3, extra: &str) -> String {
    let m = arm_mjcf(&ArmModel::default_arm(), &GripperSpec::default_hand(), base);
    m.document(
        "arm_test",
        &PhysicsSettings::default().option_mjcf(),
        &format!("{TABLE}\n{extra}"),
    )
}

/// A free box resting on the table at (x, y): `width` along world y (the grasp axis), `depth` along x.
fn free_box(name: &str, x: f64, y: f64, width: f64, depth: f64, height: f64, mass: f64) -> String {
    format!(
        "<body name=\"{name}\" pos=\"{x} {y} {}\"><freejoint/><geom name=\"{name}_g\" type=\"box\" \
         size=\"{} {} {}\" mass=\"{mass}\" {}/></body>",
        height / 2.0,
        depth / 2.0,
        width / 2.0,
        height / 2.0,
        ObjectContact::default().geom_attrs()
    )
}

fn compile(xml: &str) -> MjModel {
    MjModel::from_xml_string(xml).unwrap_or_else(|e| panic!("scene compiles: {e:?}\n{xml}"))
}

/// A grasp from above at (x, 0, z): hand +z down, closing along world y.
fn top_grasp(x: f64, width: f64, z: f64) -> Grasp {
    let r = Matrix3::from_columns(&[-Vector3::x(), Vector3::y(), -Vector3::z()]);
    let rotation = UnitQuat::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Grasp {
        p1: Point3::new(x, -width / 2.0, z),
        p2: Point3::new(x, width / 2.0, z),
        axis: Vector3::y(),
        tcp: Iso3::from_parts(Vector3::new(x, 0.0, z).into(), rotation),
        roll_deg: 0.0,
        width_m: width,
        approach_opening_m: (width + 0.03).min(0.1),
        approach: -Vector3::z(),
        free_range_deg: None,
        centre_shift_m: 0.0,
        feasible: true,
        reason: None,
    }
}

fn set_arm(model: &MjModel, data: &mut SimData<'_>, q: &[f64; 7]) {
    for (i, v) in q.iter().enumerate() {
        let j = model
            .name_to_id(MjtObjBase::mjOBJ_JOINT, &format!("arm_j{}", i + 1))
            .expect("arm joint");
        data.qpos_mut()[model.jnt_qposadr()[j] as usize] = *v;
    }
}

fn random_q(arm: &ArmModel, rng: &mut ChaCha8Rng, fraction: f64) -> [f64; 7] {
    std::array::from_fn(|i| {
        let l = &arm.links[i];
        let mid = 0.5 * (l.lower + l.upper);
        mid + rng.random_range(-1.0..=1.0) * 0.5 * (l.upper - l.lower) * fraction
    })
}

fn site_iso(data: &SimData<'_>, model: &MjModel, name: &str) -> Iso3 {
    let id = model.name_to_id(MjtObjBase::mjOBJ_SITE, name).expect("site");
    graspsim::exec::ik::site_pose(data, id)
}

#[test]
fn urdf_forward_kinematics_matches_mujoco_flange_site() {
    let arm = ArmModel::load(&write_temp("arm.urdf", URDF).1).expect("shipped URDF loads from a file");
    let base = Iso3::translation(0.1, -0.2, 0.05) * UnitQuat::from_axis_angle(&Vector3::z_axis(), 0.3);
    let model = compile(&scene(&base, ""));
    // Masses come from the URDF and the gripper file; every robot geom is in group 1.
    let gripper = GripperSpec::default_hand();
    let mass = |body: &str| model.body_mass()[model.name_to_id(MjtObjBase::mjOBJ_BODY, body).expect("body")];
    for (i, link) in arm.links.iter().enumerate() {
        assert!((mass(&format!("arm_link{}", i + 1)) - link.inertial.mass).abs() < 1e-12);
    }
    assert!((mass("hand") - gripper.palm_mass_kg).abs() < 1e-12);
    assert!((mass("hand_thumb") - gripper.finger_mass_kg).abs() < 1e-12);
    let robot = RobotIndex::resolve(&model).unwrap();
    let groups = model.geom_group();
    assert_eq!(
        robot.robot_geom.iter().filter(|r| **r).count(),
        8 + 4,
        "8 link cylinders and 4 hand shapes"
    );
    for (g, is_robot) in robot.robot_geom.iter().enumerate() {
        assert_eq!(
            groups[g] == 1,
            *is_robot,
            "geom {g}: robot geoms and only they are in group 1"
        );
    }
    let mut data = MjData::new(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for k in 0..50 {
        let q = random_q(&arm, &mut rng, 1.0);
        set_arm(&model, &mut data, &q);
        data.kinematics();
        let fk = base * arm.forward_kinematics(&q);
        let site = site_iso(&data, &model, "arm_flange");
        let dp = (fk.translation.vector - site.translation.vector).norm();
        let da = (fk.rotation.inverse() * site.rotation).angle();
        assert!(dp < 1e-6, "config {k}: position differs by {dp:e} m");
        assert!(da < 1e-6, "config {k}: orientation differs by {da:e} rad");
        // The hand's `flange` site is the same frame; `tcp` lies on the flange axis.
        let hand_flange = site_iso(&data, &model, "flange");
        assert!((hand_flange.translation.vector - site.translation.vector).norm() < 1e-9);
        let tcp = site_iso(&data, &model, "tcp");
        let along = fk.inverse_transform_point(&Point3::from(tcp.translation.vector));
        assert!(
            along.x.abs() < 1e-9 && along.y.abs() < 1e-9 && along.z > 0.19,
            "tcp in flange frame {along:?}"
        );
    }
}

#[test]
fn ik_reaches_random_reachable_poses_within_limits() {
    let arm = ArmModel::default_arm();
    let model = compile(&scene(&Iso3::identity(), ""));
    let index = ArmIndex::resolve(&model).unwrap();
    let mut data = MjData::new(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let settings = IkSettings::default();
    let home = TrialSettings::default().home_q;
    for k in 0..10 {
        let q_true = random_q(&arm, &mut rng, 0.8);
        let target = index.tcp_pose_at(&mut data, &q_true);
        let q = solve_ik(&model, &mut data, &target, &home, &settings)
            .unwrap_or_else(|e| panic!("pose {k} (from q {q_true:?}) is reachable: {e}"));
        for (i, v) in q.iter().enumerate() {
            assert!(
                *v >= index.lower[i] && *v <= index.upper[i],
                "pose {k}: joint {i} outside its limits"
            );
        }
        let e = pose_error_vector(&index.tcp_pose_at(&mut data, &q), &target);
        assert!(
            e.fixed_rows::<3>(0).norm() <= 1e-3,
            "pose {k}: position error {}",
            e.fixed_rows::<3>(0).norm()
        );
        assert!(
            e.fixed_rows::<3>(3).norm() <= 1f64.to_radians(),
            "pose {k}: orientation error"
        );
    }
    // Out of reach: 2 m in front of the base.
    let far = Iso3::translation(2.0, 0.0, 0.3);
    let err = solve_ik_indexed(&index, &mut data, &far, &home, &settings).unwrap_err();
    assert!(
        matches!(err, IkFailure::NoConvergence { best_position_error_m, .. } if best_position_error_m > 0.5)
    );
    let nan = Iso3::translation(f64::NAN, 0.0, 0.0);
    assert_eq!(
        solve_ik_indexed(&index, &mut data, &nan, &home, &settings).unwrap_err(),
        IkFailure::NonFinite
    );
}

fn write_temp(name: &str, text: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, text).unwrap();
    (dir, path)
}

fn load_err(text: &str) -> (String, Error) {
    let (_dir, path) = write_temp("broken.urdf", text);
    let err = ArmModel::load(&path).expect_err("broken URDF is refused");
    (err.to_string(), err)
}

#[test]
fn broken_urdfs_give_errors_naming_file_element_and_expectation() {
    // A missing joint limit.
    let start = URDF
        .find("<limit lower=\"-2.9671\" upper=\"2.9671\" effort=\"60\"")
        .unwrap();
    let end = start + URDF[start..].find("/>").unwrap() + 2;
    let no_limit = format!("{}{}", &URDF[..start], &URDF[end..]);
    let (msg, err) = load_err(&no_limit);
    assert!(matches!(err, Error::Invalid { .. }));
    assert!(
        msg.contains("broken.urdf") && msg.contains("joint `arm_j3`.limit") && msg.contains("lower < upper"),
        "{msg}"
    );

    // Six revolute joints.
    let six = URDF.replacen(
        "<joint name=\"arm_j7\" type=\"revolute\">",
        "<joint name=\"arm_j7\" type=\"fixed\">",
        1,
    );
    let (msg, _) = load_err(&six);
    assert!(
        msg.contains("7 revolute joints") && msg.contains("found 6"),
        "{msg}"
    );

    // A joint whose parent link does not exist.
    let unknown = URDF.replacen("<parent link=\"arm_link3\"/>", "<parent link=\"arm_link33\"/>", 1);
    let (msg, _) = load_err(&unknown);
    assert!(
        msg.contains("joint `arm_j4`.parent") && msg.contains("arm_link33"),
        "{msg}"
    );

    // Not XML at all.
    let (msg, err) = load_err("this is { not xml");
    assert!(
        matches!(err, Error::Invalid { ref field, .. } if field == "robot"),
        "{msg}"
    );
    assert!(
        msg.contains("broken.urdf") && msg.contains("URDF document"),
        "{msg}"
    );

    // A moving link without mass.
    let start = URDF.find("<link name=\"arm_link5\">").unwrap();
    let inertial = start + URDF[start..].find("<inertial>").unwrap();
    let inertial_end = inertial + URDF[inertial..].find("</inertial>").unwrap() + "</inertial>".len();
    let massless = format!("{}{}", &URDF[..inertial], &URDF[inertial_end..]);
    let (msg, _) = load_err(&massless);
    assert!(
        msg.contains("link `arm_link5`.inertial.mass") && msg.contains("positive mass"),
        "{msg}"
    );

    // An inertia that is not physical (negative moment).
    let bad_inertia = URDF.replacen("izz=\"0.00054\"", "izz=\"-0.00054\"", 1);
    let (msg, _) = load_err(&bad_inertia);
    assert!(msg.contains("link `arm_link5`.inertial.inertia"), "{msg}");

    // A mesh instead of a primitive.
    let mesh = URDF.replacen(
        "<geometry><cylinder radius=\"0.03\" length=\"0.0765\"/></geometry>",
        "<geometry><mesh filename=\"forearm.stl\"/></geometry>",
        1,
    );
    let (msg, _) = load_err(&mesh);
    assert!(
        msg.contains("link `arm_link5`.collision[0].geometry") && msg.contains("primitive"),
        "{msg}"
    );

    // No flange.
    let start = URDF.find("<joint name=\"arm_flange_fixed\"").unwrap();
    let end = URDF.find("<link name=\"arm_flange\"/>").unwrap() + "<link name=\"arm_flange\"/>".len();
    let (msg, _) = load_err(&format!("{}{}", &URDF[..start], &URDF[end..]));
    assert!(
        msg.contains("link `arm_link7`") && msg.contains("flange"),
        "{msg}"
    );

    // A file that is not there.
    let err = ArmModel::load(Path::new("/nonexistent/arm.urdf")).unwrap_err();
    assert!(matches!(err, Error::Io { .. }) && err.to_string().contains("/nonexistent/arm.urdf"));
}

fn box_scene(width: f64, mass: f64) -> MjModel {
    compile(&scene(
        &Iso3::identity(),
        &free_box("box", 0.5, 0.0, width, 0.03, 0.10, mass),
    ))
}

fn short_hold() -> TrialSettings {
    TrialSettings {
        hold_time_s: 0.5,
        ..TrialSettings::default()
    }
}

#[test]
fn gripper_closes_on_boxes_and_stops_at_contact() {
    let gripper = GripperSpec::default_hand();
    for w in [0.03, 0.05, 0.07, 0.09] {
        let model = box_scene(w, 0.2);
        let r = execute_grasp(&model, &top_grasp(0.5, w, 0.06), "box", &gripper, &short_hold());
        assert_eq!(r.outcome, Outcome::Success, "w = {w}: {}", r.detail);
        let opening = r.grip_opening_m.expect("the close ran");
        assert!(
            (opening - w).abs() < 1e-3,
            "w = {w}: pads stopped {opening:.5} m apart"
        );
        let expected = (w + gripper.approach_clearance_m).min(gripper.max_opening_m);
        assert!((r.approach_opening_m - expected).abs() < 1e-12);
    }
}

/// A calliper grasp and its mirror (the hand turned 180° about the approach axis, thumb and index
/// swapped: the same grasp) both succeed, with and without the trial trying the flipped hand
/// itself (the arm's wrist twin reaches the other).
#[test]
fn a_grasp_and_its_mirror_both_succeed() {
    let gripper = GripperSpec::default_hand();
    let model = box_scene(0.05, 0.2);
    let planned = top_grasp(0.5, 0.05, 0.06);
    let mut mirror = planned.clone();
    mirror.tcp = planned.tcp * UnitQuat::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
    std::mem::swap(&mut mirror.p1, &mut mirror.p2);
    mirror.axis = -planned.axis;
    for try_flipped in [true, false] {
        let mut settings = short_hold();
        settings.motion.try_flipped_hand = try_flipped;
        for g in [&planned, &mirror] {
            let r = execute_grasp(&model, g, "box", &gripper, &settings);
            assert_eq!(
                r.outcome,
                Outcome::Success,
                "flipped tried: {try_flipped}: {}",
                r.detail
            );
        }
    }
}

/// The robot approaches with the opening the planner decided (fully open here), and a value the
/// planner could not have decided (narrower than width + clearance) falls back to the narrowest.
#[test]
fn the_approach_opens_as_the_plan_says() {
    let gripper = GripperSpec::default_hand();
    let model = box_scene(0.05, 0.2);
    let mut g = top_grasp(0.5, 0.05, 0.06);
    g.approach_opening_m = gripper.max_opening_m;
    let r = execute_grasp(&model, &g, "box", &gripper, &short_hold());
    assert_eq!(r.outcome, Outcome::Success, "{}", r.detail);
    assert!((r.approach_opening_m - gripper.max_opening_m).abs() < 1e-12);
    g.approach_opening_m = 0.051;
    let r = execute_grasp(&model, &g, "box", &gripper, &short_hold());
    assert!((r.approach_opening_m - (0.05 + gripper.approach_clearance_m)).abs() < 1e-12);
}

#[test]
fn a_box_wider_than_the_hand_is_refused_before_any_motion() {
    let gripper = GripperSpec::default_hand();
    let model = box_scene(0.12, 0.2);
    let settings = TrialSettings::default();
    let mut planned = top_grasp(0.5, 0.12, 0.06);
    planned.feasible = false;
    planned.reason = Some(InfeasibleReason::TooWide);
    let wide_but_marked_feasible = top_grasp(0.5, 0.12, 0.06);
    for g in [planned, wide_but_marked_feasible] {
        let r = execute_grasp(&model, &g, "box", &gripper, &settings);
        assert_eq!(r.outcome, Outcome::TooWide, "{}", r.detail);
        assert_eq!((r.steps, r.sim_time_s, r.phase), (0, 0.0, Phase::Plan));
        let index = ArmIndex::resolve(&model).unwrap();
        // The arm never moved: its coordinates are still the home configuration, nothing moves.
        for i in 0..7 {
            assert_eq!(r.final_qpos[index.qpos[i]], settings.home_q[i]);
        }
        assert!(r.final_qvel.iter().all(|v| *v == 0.0));
    }
}

fn full_trial(model: &MjModel, grasp: &Grasp) -> TrialResult {
    execute_grasp(
        model,
        grasp,
        "box",
        &GripperSpec::default_hand(),
        &TrialSettings::default(),
    )
}

#[test]
fn a_full_trial_on_a_box_succeeds_and_is_deterministic() {
    let model = box_scene(0.05, 0.2);
    let grasp = top_grasp(0.5, 0.05, 0.06);
    let a = full_trial(&model, &grasp);
    assert_eq!(a.outcome, Outcome::Success, "{}", a.detail);
    assert!(
        a.lift_height_m >= 0.08 && a.lift_height_m <= 0.11,
        "lift {}",
        a.lift_height_m
    );
    assert_eq!(a.path, Some(PathKind::Straight));
    let phases: Vec<Phase> = a.phase_end_s.iter().map(|p| p.0).collect();
    assert_eq!(
        phases,
        [
            Phase::Plan,
            Phase::Transit,
            Phase::Approach,
            Phase::Close,
            Phase::Lift,
            Phase::Hold
        ]
    );
    let hold = a.phase_end_s[5].1 - a.phase_end_s[4].1;
    assert!((hold - 5.0).abs() < 0.01, "hold lasted {hold} s");
    assert!(a.mj_step_ms > 0.0 && a.mj_step_ms <= a.wall_ms);
    // The box ends about 10 cm above its resting height (centre at 0.05 m).
    let body = model.name_to_id(MjtObjBase::mjOBJ_BODY, "box").unwrap();
    let adr = model.jnt_qposadr()[model.body_jntadr()[body] as usize] as usize;
    assert!(
        (a.final_qpos[adr + 2] - 0.15).abs() < 0.015,
        "box z {}",
        a.final_qpos[adr + 2]
    );

    // Same inputs, same everything, bit for bit.
    let b = full_trial(&model, &grasp);
    assert_eq!(a.outcome, b.outcome);
    assert_eq!(a.steps, b.steps);
    assert_eq!(
        a.final_qpos.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        b.final_qpos.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(
        a.final_qvel.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        b.final_qvel.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(a.lift_height_m.to_bits(), b.lift_height_m.to_bits());
}

#[test]
fn a_grasp_three_cm_off_the_object_misses() {
    let model = box_scene(0.05, 0.2);
    let r = execute_grasp(
        &model,
        &top_grasp(0.53, 0.05, 0.06),
        "box",
        &GripperSpec::default_hand(),
        &short_hold(),
    );
    assert_eq!(r.outcome, Outcome::Missed, "{}", r.detail);
    assert_eq!(r.phase, Phase::Close);
    assert!(r.grip_opening_m.unwrap() < 0.005, "the fingers closed on nothing");
}

#[test]
fn pads_landing_on_the_object_are_blocked_before_any_step() {
    // The plan claims 3 cm but the box is 8 cm wide along the closing axis: the hand opens to
    // 3 cm + the approach clearance (6 cm) and the pads would hit its top. The approach is
    // collision-checked when it is planned, so the trial ends before the first simulation step.
    let model = box_scene(0.08, 0.2);
    let r = execute_grasp(
        &model,
        &top_grasp(0.5, 0.03, 0.06),
        "box",
        &GripperSpec::default_hand(),
        &short_hold(),
    );
    assert_eq!(r.outcome, Outcome::PathBlocked, "{}", r.detail);
    assert_eq!(r.steps, 0, "no simulation step");
    assert!(
        r.detail.starts_with("approach:") && r.detail.contains("pad_") && r.detail.contains("box_g"),
        "{}",
        r.detail
    );
}

#[test]
fn a_planted_obstacle_on_the_approach_line_is_path_blocked_before_any_step() {
    // A thin static plate 2.5 cm above the box top, on the approach line of the top grasp but below
    // the pre-grasp pose (10 cm back): the pre-grasp and transit are free, the approach is not.
    let plate = "<geom name=\"plate\" type=\"box\" pos=\"0.5 0 0.125\" size=\"0.08 0.08 0.003\"/>";
    let model = compile(&scene(
        &Iso3::identity(),
        &format!("{plate}\n{}", free_box("box", 0.5, 0.0, 0.05, 0.03, 0.10, 0.2)),
    ));
    let mut s = short_hold();
    s.try_free_range = false;
    s.motion.try_flipped_hand = false;
    let r = execute_grasp(
        &model,
        &top_grasp(0.5, 0.05, 0.06),
        "box",
        &GripperSpec::default_hand(),
        &s,
    );
    assert_eq!(r.outcome, Outcome::PathBlocked, "{}", r.detail);
    assert_eq!(r.steps, 0, "no simulation step");
    assert!(r.detail.contains("plate"), "names the obstacle: {}", r.detail);
}

#[test]
fn unreachable_and_blocked_grasps_fail_before_moving() {
    let gripper = GripperSpec::default_hand();
    // 1.5 m away: no IK.
    let far = box_scene(0.05, 0.2);
    let r = execute_grasp(&far, &top_grasp(1.5, 0.05, 0.06), "box", &gripper, &short_hold());
    assert_eq!(r.outcome, Outcome::IkFailed, "{}", r.detail);
    assert_eq!(r.steps, 0);
    // A shelf right where the pre-grasp pose puts the hand: no collision-free path.
    let shelf = "<geom name=\"shelf\" type=\"box\" pos=\"0.5 0 0.16\" size=\"0.15 0.15 0.01\"/>";
    let model = compile(&scene(
        &Iso3::identity(),
        &format!("{shelf}\n{}", free_box("box", 0.5, 0.0, 0.05, 0.03, 0.10, 0.2)),
    ));
    let r = execute_grasp(
        &model,
        &top_grasp(0.5, 0.05, 0.06),
        "box",
        &gripper,
        &short_hold(),
    );
    assert_eq!(r.outcome, Outcome::PathBlocked, "{}", r.detail);
    assert!(r.detail.contains("shelf"), "{}", r.detail);
    assert_eq!(r.steps, 0);
    // A model without the target or without the arm is a harness failure, not a panic.
    let r = execute_grasp(
        &model,
        &top_grasp(0.5, 0.05, 0.06),
        "no_such_body",
        &gripper,
        &short_hold(),
    );
    assert_eq!(r.outcome, Outcome::Crashed);
    let bare = compile("<mujoco><worldbody><geom type=\"plane\" size=\"1 1 0.1\"/></worldbody></mujoco>");
    let r = execute_grasp(&bare, &top_grasp(0.5, 0.05, 0.06), "box", &gripper, &short_hold());
    assert_eq!(r.outcome, Outcome::Crashed);
    assert!(r.detail.contains("arm_j1"), "{}", r.detail);
}

#[test]
fn rrt_connect_finds_a_checked_path_around_a_pillar() {
    // A pillar in front of the base blocks the straight swing of the low, stretched arm from
    // one side to the other; the planner must go around or over it.
    let pillar = "<geom name=\"pillar\" type=\"box\" pos=\"0.45 0 0.25\" size=\"0.05 0.05 0.25\"/>";
    let model = compile(&scene(&Iso3::identity(), pillar));
    let robot = RobotIndex::resolve(&model).unwrap();
    let data = MjData::new(&model);
    let mut checker = CollisionChecker::new(&model, &robot, data.qpos());
    let start = [-1.0, 1.0, 0.0, 0.8, 0.0, 0.6, 0.0];
    let goal = [1.0, 1.0, 0.0, 0.8, 0.0, 0.6, 0.0];
    let settings = PathPlannerSettings::default();
    assert!(
        !checker.segment_free(&start, &goal, 0.05, settings.check_step_rad),
        "the straight swing hits the pillar"
    );
    let path = plan_path(
        &mut checker,
        &start,
        &goal,
        0.05,
        &robot.arm.lower,
        &robot.arm.upper,
        &settings,
    )
    .expect("a path exists");
    assert_eq!(path.kind, PathKind::Rrt);
    assert_eq!(path.waypoints[0], start);
    assert_eq!(*path.waypoints.last().unwrap(), goal);
    for w in path.waypoints.windows(2) {
        assert!(
            checker.segment_free(&w[0], &w[1], 0.05, settings.check_step_rad / 2.0),
            "segment collides"
        );
    }
    // The kinematic collision check agrees with a full mj_forward on the colliding swing.
    let mid = [0.0, 1.0, 0.0, 0.8, 0.0, 0.6, 0.0];
    let mut full = MjData::new(&model);
    set_arm(&model, &mut full, &mid);
    full.forward();
    assert_eq!(
        checker.collision(&mid, 0.05).is_some(),
        robot.robot_contact(&full).is_some()
    );
    assert!(robot.robot_contact(&full).is_some());
    // Same seed, same path.
    let again = plan_path(
        &mut checker,
        &start,
        &goal,
        0.05,
        &robot.arm.lower,
        &robot.arm.upper,
        &settings,
    )
    .unwrap();
    assert_eq!(path.waypoints, again.waypoints);
}

#[test]
fn a_broken_down_simulation_and_the_time_limits_end_the_trial() {
    let gripper = GripperSpec::default_hand();
    let grasp = top_grasp(0.5, 0.05, 0.06);
    // A 50 ms step: the fingers tunnel through the box and far past their stops.
    let coarse = PhysicsSettings {
        timestep_s: 0.05,
        ..PhysicsSettings::default()
    };
    let m = arm_mjcf(&ArmModel::default_arm(), &gripper, &Iso3::identity());
    let xml = m.document(
        "coarse",
        &coarse.option_mjcf(),
        &format!("{TABLE}\n{}", free_box("box", 0.5, 0.0, 0.05, 0.03, 0.10, 0.2)),
    );
    let r = execute_grasp(&compile(&xml), &grasp, "box", &gripper, &short_hold());
    assert_eq!(r.outcome, Outcome::SimUnstable, "{}", r.detail);
    assert!(r.detail.contains("beyond its range"), "{}", r.detail);

    let model = box_scene(0.05, 0.2);
    let no_wall_time = TrialSettings {
        wall_time_limit_s: 0.0,
        ..TrialSettings::default()
    };
    let r = execute_grasp(&model, &grasp, "box", &gripper, &no_wall_time);
    assert_eq!(r.outcome, Outcome::TimeLimit, "{}", r.detail);
    assert!(r.detail.contains("wall-clock"));
    let one_second = TrialSettings {
        sim_time_limit_s: 1.0,
        ..TrialSettings::default()
    };
    let r = execute_grasp(&model, &grasp, "box", &gripper, &one_second);
    assert_eq!(
        (r.outcome, r.phase),
        (Outcome::TimeLimit, Phase::Transit),
        "{}",
        r.detail
    );
    assert!(r.sim_time_s <= 1.0 + 0.003);
}

#[test]
fn the_grip_holds_up_to_the_coulomb_limit_and_slips_beyond() {
    // Two pads pressing with F and friction μ hold a weight up to 2 μ F.
    let gripper = GripperSpec::default_hand();
    let force = 10.0;
    let limit_kg = 2.0 * gripper.finger_friction * force / 9.81;
    let settings = TrialSettings {
        grip_force_n: Some(force),
        ..short_hold()
    };
    let grasp = top_grasp(0.5, 0.05, 0.06);
    let light = execute_grasp(
        &box_scene(0.05, 0.9 * limit_kg),
        &grasp,
        "box",
        &gripper,
        &settings,
    );
    assert_eq!(light.outcome, Outcome::Success, "{}", light.detail);
    let heavy = execute_grasp(
        &box_scene(0.05, 1.1 * limit_kg),
        &grasp,
        "box",
        &gripper,
        &settings,
    );
    assert_eq!(heavy.outcome, Outcome::SlippedWhileLifting, "{}", heavy.detail);
    assert!(
        heavy.lift_height_m < 0.01,
        "the heavy box stays on the table: {}",
        heavy.lift_height_m
    );
}

#[test]
fn tilted_grasps_are_reached_and_succeed() {
    // Rolled about the grasp axis toward the base (closing along y, 5 cm), and a grasp closing
    // along x (3 cm) rolled 45° to the side.
    let gripper = GripperSpec::default_hand();
    let model = box_scene(0.05, 0.2);
    for (yaw_deg, roll_deg, width) in [(0.0, -30.0f64, 0.05), (90.0, 45.0, 0.03)] {
        let mut g = top_grasp(0.5, width, 0.07);
        let yaw = UnitQuat::from_axis_angle(&Vector3::z_axis(), f64::to_radians(yaw_deg));
        let roll = UnitQuat::from_axis_angle(&(yaw * Vector3::y_axis()), roll_deg.to_radians());
        g.tcp.rotation = roll * yaw * g.tcp.rotation;
        g.axis = g.tcp.rotation * Vector3::y();
        g.approach = g.tcp.rotation * Vector3::z();
        let r = execute_grasp(&model, &g, "box", &gripper, &short_hold());
        assert_eq!(
            r.outcome,
            Outcome::Success,
            "yaw {yaw_deg} roll {roll_deg}: {}",
            r.detail
        );
        assert!((r.grip_opening_m.unwrap() - width).abs() < 1e-3);
    }
}

#[test]
fn a_trial_with_the_base_beside_the_table_succeeds() {
    // The lab layout: the base beside the table, turned so that the arm's x axis points at it.
    let base = Iso3::new(
        Vector3::new(0.04, 0.45, 0.0),
        Vector3::z() * (-90f64).to_radians(),
    );
    let body = free_box("box", 0.05, -0.05, 0.05, 0.03, 0.10, 0.2);
    let model = compile(&scene(&base, &body));
    let mut g = top_grasp(0.05, 0.05, 0.06);
    g.tcp.translation.vector.y = -0.05;
    let r = execute_grasp(&model, &g, "box", &GripperSpec::default_hand(), &short_hold());
    assert_eq!(r.outcome, Outcome::Success, "{}", r.detail);
}

#[test]
fn best_ik_meets_fk_on_random_reachable_poses() {
    // Targets from the forward kinematics of random configurations within 80 % of each range;
    // the redundancy-aware solver must reach at least 99 % within 1e-4 m and 1e-3 rad.
    let arm = ArmModel::default_arm();
    let model = compile(&scene(&Iso3::identity(), ""));
    let index = ArmIndex::resolve(&model).unwrap();
    let mut data = MjData::new(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let settings = IkSettings::default();
    let home = TrialSettings::default().home_q;
    let n = 200;
    let mut ok = 0;
    for _ in 0..n {
        let q_true = random_q(&arm, &mut rng, 0.8);
        let target = index.tcp_pose_at(&mut data, &q_true);
        if let Ok(sol) =
            graspsim::exec::ik::solve_ik_best(&index, &mut data, &target, &home, &settings, &mut |_| Ok(()))
        {
            let e = pose_error_vector(&index.tcp_pose_at(&mut data, &sol.q), &target);
            let within = (0..7).all(|i| sol.q[i] >= index.lower[i] && sol.q[i] <= index.upper[i]);
            if within && e.fixed_rows::<3>(0).norm() <= 1e-4 && e.fixed_rows::<3>(3).norm() <= 1e-3 {
                ok += 1;
            }
        }
    }
    assert!(ok * 100 >= 99 * n, "{ok} of {n} within tolerance");
}

#[test]
fn branch_twins_have_the_same_tcp_pose() {
    let arm = ArmModel::default_arm();
    let model = compile(&scene(&Iso3::identity(), ""));
    let index = ArmIndex::resolve(&model).unwrap();
    let mut data = MjData::new(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..10 {
        let q = random_q(&arm, &mut rng, 0.5);
        let p = index.tcp_pose_at(&mut data, &q);
        let twins = graspsim::exec::ik::branch_twins(&q);
        assert_eq!(twins.len(), 7);
        for t in twins {
            let e = pose_error_vector(&index.tcp_pose_at(&mut data, &t), &p);
            assert!(e.norm() < 1e-9, "twin {t:?} of {q:?}: {e:?}");
        }
    }
}

#[test]
fn ik_names_why_it_failed() {
    let model = compile(&scene(&Iso3::identity(), ""));
    let index = ArmIndex::resolve(&model).unwrap();
    let mut data = MjData::new(&model);
    let home = TrialSettings::default().home_q;
    let s = IkSettings::default();
    let far = Iso3::translation(2.0, 0.0, 0.3);
    let e =
        graspsim::exec::ik::solve_ik_best(&index, &mut data, &far, &home, &s, &mut |_| Ok(())).unwrap_err();
    assert!(
        matches!(
            e.reason(),
            Some(graspsim::exec::ik::IkReason::Unreachable | graspsim::exec::ik::IkReason::JointLimits)
        ),
        "{e}"
    );
    // A reachable pose whose every solution the check rejects as a self-collision.
    let target = index.tcp_pose_at(&mut data, &home);
    let e = graspsim::exec::ik::solve_ik_best(&index, &mut data, &target, &home, &s, &mut |_| {
        Err((
            graspsim::exec::ik::IkReason::SelfCollision,
            "arm_link1_c0 / arm_link3_c0".into(),
        ))
    })
    .unwrap_err();
    assert_eq!(e.reason(), Some(graspsim::exec::ik::IkReason::SelfCollision));
    assert!(e.to_string().starts_with("self_collision"), "{e}");
}

#[test]
fn the_reach_map_of_a_tiny_grid_is_deterministic() {
    let models = graspsim::world::Models::load_default().unwrap();
    let settings = graspsim::exec::reach::ReachSettings {
        cells: [2, 1],
        azimuths_deg: vec![0.0, 90.0],
        rolls_deg: vec![0.0, 90.0],
        ..Default::default()
    };
    let trial = TrialSettings::for_arm(&models.arm);
    let a = graspsim::exec::reach::reach_map(&models, &settings, &trial).unwrap();
    let b = graspsim::exec::reach::reach_map(&models, &settings, &trial).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.cells.len(), 2);
    assert!(a.cells.iter().all(|c| c.total == 4));
    let dir = tempfile::tempdir().unwrap();
    graspsim::report::reach_figure::write_reach(dir.path(), &a).unwrap();
    let json = std::fs::read_to_string(dir.path().join("reach.json")).unwrap();
    let back: graspsim::exec::reach::ReachMap = serde_json::from_str(&json).unwrap();
    assert_eq!(back.cells.len(), 2);
    assert!(dir.path().join("figures/reach.png").exists());
}

#[test]
fn the_view_check_sees_an_arm_on_the_table_and_not_one_far_away() {
    let home = TrialSettings::default().home_q;
    let view_at = |x: f64, y: f64| {
        let mut models = graspsim::world::Models::load_default().unwrap();
        models.world.arm.base_position_m = [x, y, 0.0];
        let scene = graspsim::world::Scene {
            name: "view".into(),
            objects: Vec::new(),
        };
        let compiled = models.compile(&scene).unwrap();
        let robot = RobotIndex::resolve(&compiled.model).unwrap();
        graspsim::exec::reach::arm_in_view(&models, &compiled.model, &robot, &home).unwrap()
    };
    let centre = view_at(0.03, 0.0);
    assert!(
        centre.laser > 0 && centre.left_camera > 0 && centre.right_camera > 0,
        "{centre:?}"
    );
    let far = view_at(3.0, 3.0);
    assert!(far.clear(), "{far:?}");
    assert_eq!(far.sampled, centre.sampled);
}
