//! One robot grasp trial (plan, transit, approach, close, lift, 5 s hold) on a single box.
//!
//! Besides criterion's wall time per trial, prints simulated seconds per wall second and the
//! share of the trial's time spent outside `mj_step` (the harness: IK, collision checks, RRT,
//! setpoints, contact monitoring); the target is a harness share under 20 %.

use criterion::{Criterion, criterion_group, criterion_main};
use graspsim::exec::Outcome;
use graspsim::exec::robot_trial::{TrialSettings, execute_grasp};
use graspsim::grasp::gripper::GripperSpec;
use graspsim::grasp::plan::Grasp;
use graspsim::math::{Iso3, Matrix3, Point3, UnitQuat, Vector3};
use graspsim::world::arm::{ArmModel, arm_mjcf};
use graspsim::world::physics::{ObjectContact, PhysicsSettings};
use mujoco_rs::prelude::MjModel;
use nalgebra::Rotation3;
use std::hint::black_box;
use std::time::Duration;

fn scene() -> MjModel {
    let m = arm_mjcf(
        &ArmModel::default_arm(),
        &GripperSpec::default_hand(),
        &Iso3::identity(),
    );
    let obj = ObjectContact::default().geom_attrs();
    let extra = format!(
        "<geom name=\"table\" type=\"box\" pos=\"0.45 0 -0.02\" size=\"0.7 0.7 0.02\"/>\n\
         <body name=\"box\" pos=\"0.5 0 0.05\"><freejoint/><geom name=\"box_g\" type=\"box\" \
         size=\"0.015 0.025 0.05\" mass=\"0.2\" {obj}/></body>"
    );
    MjModel::from_xml_string(&m.document("bench", &PhysicsSettings::default().option_mjcf(), &extra))
        .expect("bench scene compiles")
}

fn grasp() -> Grasp {
    let r = Matrix3::from_columns(&[-Vector3::x(), Vector3::y(), -Vector3::z()]);
    let rotation = UnitQuat::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Grasp {
        p1: Point3::new(0.5, -0.025, 0.06),
        p2: Point3::new(0.5, 0.025, 0.06),
        axis: Vector3::y(),
        tcp: Iso3::from_parts(Vector3::new(0.5, 0.0, 0.06).into(), rotation),
        roll_deg: 0.0,
        width_m: 0.05,
        approach_opening_m: 0.08,
        approach: -Vector3::z(),
        free_range_deg: None,
        centre_shift_m: 0.0,
        feasible: true,
        reason: None,
    }
}

fn bench_trial(c: &mut Criterion) {
    let model = scene();
    let gripper = GripperSpec::default_hand();
    let settings = TrialSettings::default();
    let g = grasp();
    // Breakdown over a few trials (median by wall time).
    let mut runs: Vec<_> = (0..5)
        .map(|_| execute_grasp(&model, &g, "box", &gripper, &settings))
        .collect();
    assert!(
        runs.iter().all(|r| r.outcome == Outcome::Success),
        "{}",
        runs[0].detail
    );
    runs.sort_by(|a, b| a.wall_ms.total_cmp(&b.wall_ms));
    let r = &runs[runs.len() / 2];
    println!(
        "trial breakdown (median of 5): {:.2} s simulated in {:.1} ms wall = {:.1} simulated s per wall s; \
         {} steps, mj_step {:.1} ms ({:.1} us/step), harness {:.1} ms = {:.1} % (planning {:.1} ms, {} collision checks)",
        r.sim_time_s,
        r.wall_ms,
        r.sim_time_s / (r.wall_ms * 1e-3),
        r.steps,
        r.mj_step_ms,
        r.mj_step_ms * 1e3 / r.steps as f64,
        r.wall_ms - r.mj_step_ms,
        100.0 * r.harness_share(),
        r.plan_ms,
        r.collision_checks
    );
    c.bench_function("trial/box_top_grasp_5s_hold", |b| {
        b.iter(|| black_box(execute_grasp(&model, black_box(&g), "box", &gripper, &settings)))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(Duration::from_secs(8));
    targets = bench_trial
}
criterion_main!(benches);
