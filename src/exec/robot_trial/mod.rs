//! One grasp trial in MuJoCo: plan the motion, drive the arm to the pre-grasp pose and along the
//! approach, close the calliper with force control, lift, hold, and name the outcome.
//!
//! Phases and the failure each can end in (a trial ends in exactly one [`Outcome`], the first
//! failure, or [`Outcome::Success`]):
//! 1. **check** — an infeasible plan ends at once, before any motion: `too_wide` (the plan says so,
//!    or its width exceeds the hand's maximum opening) or `no_feasible_grasp`.
//! 2. **plan** — IK for the pre-grasp pose, the approach and the lift waypoints (`ik_failed`), then
//!    a collision-free transit path from home (`path_blocked`). Both hand orientations (as planned
//!    and turned 180° about the approach axis) are tried.
//! 3. **transit, approach** — the position actuators follow eased setpoints; the hand is held
//!    open at width + clearance. Any penetrating contact of a robot geom before the close ends the
//!    trial as `collision_on_approach`.
//! 4. **close** — both finger motors push with the grip force until the fingers stop (speed
//!    below [`TrialSettings::close_still_mps`] for [`TrialSettings::close_still_time_s`]). Both pads
//!    must touch the target with its centre of mass between them, else `missed`.
//! 5. **lift** — the tcp rises [`crate::exec::motion::MotionSettings::lift_height_m`] along world
//!    +z. Losing the object in the first [`TrialSettings::lift_start_s`] is `missed`, later
//!    `slipped_while_lifting` (also when it does not rise by [`TrialSettings::success_min_lift_m`]).
//! 6. **hold** — [`TrialSettings::hold_time_s`] of simulated time; losing it is
//!    `dropped_while_holding`. Success: still between the pads and at least `success_min_lift_m`
//!    above its height at the start of the lift.
//!
//! "Losing" the object: a pad without contact for longer than
//! [`TrialSettings::contact_loss_time_s`], the centre of mass no longer between the pads, or the
//! object moved more than [`TrialSettings::slip_distance_m`] relative to the hand since the lift
//! began. Throughout, MuJoCo warnings, non-finite state or a robot joint far beyond its range (a
//! finger tunnelled through the object) end the trial as `sim_unstable`, and the wall-clock and
//! simulated-time limits as `time_limit`.
//!
//! The code, by concern:
//! - this file: [`execute_grasp`] (start state, plan, simulate, [`TrialResult`]), the phases and
//!   the stage names of `detail`;
//! - `settings`: [`TrialSettings`];
//! - `plan`: the checks of the plan, the hand poses to try, the approach opening and the
//!   collision-checked motion of one hand pose, all before the first step;
//! - `run`: stepping the simulation (setpoints, finger command, stability and time limits),
//!   following trajectories, the grasp state;
//! - `phases`: transit, approach, close, lift and hold, and losing the object.

mod phases;
mod plan;
mod run;
mod settings;

use crate::exec::motion::{CollisionChecker, MotionFailure, PathKind, RobotIndex, geom_mask, subtree_mask};
use crate::exec::outcome::Outcome;
use crate::grasp::gripper::GripperSpec;
use crate::grasp::plan::Grasp;
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

use phases::simulate;
use plan::{approach_opening, hand_variants, infeasible_outcome};
use run::Run;

pub(crate) use plan::plan_variant;
pub use settings::TrialSettings;

/// The phases of a trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Plan checks, IK and path planning (no simulation).
    Plan,
    /// Home to pre-grasp.
    Transit,
    /// Pre-grasp to grasp.
    Approach,
    /// Fingers closing.
    Close,
    /// Lifting.
    Lift,
    /// Holding.
    Hold,
}

/// What a trial did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrialResult {
    /// The outcome: success or the first failure.
    pub outcome: Outcome,
    /// A sentence on why, with numbers.
    pub detail: String,
    /// The last phase entered.
    pub phase: Phase,
    /// Rise of the object's centre of mass since the start of the lift, metres (0 before).
    pub lift_height_m: f64,
    /// Pad opening when the fingers stopped closing, metres (`None` before the close).
    pub grip_opening_m: Option<f64>,
    /// Pad opening used for the approach (width + clearance, at most the maximum), metres.
    pub approach_opening_m: f64,
    /// How the transit path was found (`None` when planning did not get that far).
    pub path: Option<PathKind>,
    /// True when the hand was turned by 180° about its approach axis.
    pub hand_flipped: bool,
    /// Simulated time at the end of each phase that ran, seconds.
    pub phase_end_s: Vec<(Phase, f64)>,
    /// Simulated time, seconds.
    pub sim_time_s: f64,
    /// Number of `mj_step` calls.
    pub steps: u64,
    /// Wall-clock time spent inside `mj_step`, milliseconds.
    pub mj_step_ms: f64,
    /// Wall-clock time of the whole trial, milliseconds.
    pub wall_ms: f64,
    /// Planning time (IK, collision checks, RRT), milliseconds.
    pub plan_ms: f64,
    /// Collision checks made by the planner.
    pub collision_checks: u64,
    /// `qpos` when the fingers had stopped closing, just before the lift (the state of the
    /// picture of the gripper at the object); `None` when the trial ended before the close.
    pub pre_lift_qpos: Option<Vec<f64>>,
    /// `qpos` at the end of the trial.
    pub final_qpos: Vec<f64>,
    /// `qvel` at the end of the trial.
    pub final_qvel: Vec<f64>,
}

impl TrialResult {
    /// Share of the trial's wall time spent outside `mj_step` (0..1).
    pub fn harness_share(&self) -> f64 {
        if self.wall_ms > 0.0 {
            ((self.wall_ms - self.mj_step_ms) / self.wall_ms).clamp(0.0, 1.0)
        } else {
            0.0
        }
    }
}

/// The stage names of `detail` (`<stage>: <reason>`), in trial order.
pub(crate) const STAGES: [&str; 7] = ["plan", "ik", "transit", "approach", "close", "lift", "hold"];

/// The stage name of a simulated phase, as used at the start of `detail`.
pub(crate) fn phase_stage(phase: Phase) -> &'static str {
    match phase {
        Phase::Plan => "plan",
        Phase::Transit => "transit",
        Phase::Approach => "approach",
        Phase::Close => "close",
        Phase::Lift => "lift",
        Phase::Hold => "hold",
    }
}

/// Runs one grasp trial of `plan_grasp` on the body `target_body` of `model` (a scene with the
/// arm of [`crate::world::arm::arm_mjcf`]). The model is shared; the trial makes its own `MjData`.
/// Never panics on bad input: a model without the arm or the target ends as
/// [`Outcome::Crashed`] with the reason in `detail`.
///
/// This resolves the robot's names in `model` for the one call; a scene compiled by
/// [`crate::world::Models::compile`] has them resolved already: use [`execute_grasp_indexed`]
/// with [`crate::world::CompiledScene::robot`].
pub fn execute_grasp(
    model: &MjModel,
    plan_grasp: &Grasp,
    target_body: &str,
    gripper: &GripperSpec,
    settings: &TrialSettings,
) -> TrialResult {
    match RobotIndex::resolve(model) {
        Ok(robot) => execute_grasp_indexed(model, &robot, plan_grasp, target_body, gripper, settings),
        Err(e) => bare_result(Outcome::Crashed, format!("model: {e}"), Instant::now(), &[], &[]),
    }
}

/// [`execute_grasp`] with the robot already resolved in `model` (`robot` must be `model`'s index,
/// as [`crate::world::CompiledScene`] holds them).
pub fn execute_grasp_indexed(
    model: &MjModel,
    robot: &RobotIndex,
    plan_grasp: &Grasp,
    target_body: &str,
    gripper: &GripperSpec,
    settings: &TrialSettings,
) -> TrialResult {
    let started = Instant::now();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        run_trial(model, robot, plan_grasp, target_body, gripper, settings, started)
    }));
    match result {
        Ok(r) => r,
        Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            bare_result(
                Outcome::Crashed,
                format!("panic inside the trial: {msg}"),
                started,
                &[],
                &[],
            )
        }
    }
}

fn bare_result(
    outcome: Outcome,
    detail: String,
    started: Instant,
    qpos: &[f64],
    qvel: &[f64],
) -> TrialResult {
    TrialResult {
        outcome,
        detail,
        phase: Phase::Plan,
        lift_height_m: 0.0,
        grip_opening_m: None,
        approach_opening_m: 0.0,
        path: None,
        hand_flipped: false,
        phase_end_s: Vec::new(),
        sim_time_s: 0.0,
        steps: 0,
        mj_step_ms: 0.0,
        wall_ms: started.elapsed().as_secs_f64() * 1e3,
        plan_ms: started.elapsed().as_secs_f64() * 1e3,
        collision_checks: 0,
        pre_lift_qpos: None,
        final_qpos: qpos.to_vec(),
        final_qvel: qvel.to_vec(),
    }
}

fn run_trial(
    model: &MjModel,
    robot: &RobotIndex,
    grasp: &Grasp,
    target_body: &str,
    gripper: &GripperSpec,
    s: &TrialSettings,
    started: Instant,
) -> TrialResult {
    let Some(target) = model.name_to_id(MjtObjBase::mjOBJ_BODY, target_body) else {
        return bare_result(
            Outcome::Crashed,
            format!("model: no body `{target_body}`"),
            started,
            &[],
            &[],
        );
    };
    let mut data = MjData::new(model);
    if let Some(k) = s.keyframe
        && let Err(e) = data.reset_keyframe(k)
    {
        return bare_result(
            Outcome::Crashed,
            format!("model: keyframe {k}: {e:?}"),
            started,
            &[],
            &[],
        );
    }
    let opening = approach_opening(grasp, gripper);
    // Start state: arm at home, hand open, at rest.
    robot.arm.write_q(&mut data, &robot.arm.clamp(&s.home_q));
    robot.write_opening(&mut data, opening);
    data.forward();
    if let Some((outcome, detail)) = infeasible_outcome(grasp, gripper) {
        return bare_result(
            outcome,
            format!("plan: {detail}"),
            started,
            data.qpos(),
            data.qvel(),
        );
    }
    let target_geom = geom_mask(model, &subtree_mask(model, target));
    if !target_geom.iter().any(|&g| g) {
        return bare_result(
            Outcome::Crashed,
            format!("body `{target_body}` has no geoms"),
            started,
            data.qpos(),
            data.qvel(),
        );
    }

    // Plan everything before the first step.
    let mut scratch = MjData::new(model);
    let mut checker = CollisionChecker::new(model, robot, data.qpos());
    let variants = hand_variants(grasp, s);
    let mut failures = Vec::new();
    let mut motion = None;
    for (tcp, flipped) in &variants {
        match plan_variant(
            robot,
            &mut scratch,
            &mut checker,
            tcp,
            opening,
            grasp.width_m,
            &target_geom,
            s,
        ) {
            Ok(mut m) => {
                m.flipped = *flipped;
                motion = Some(m);
                break;
            }
            Err(e) => failures.push(e),
        }
    }
    let plan_ms = started.elapsed().as_secs_f64() * 1e3;
    let collision_checks = checker.checks;
    let Some(motion) = motion else {
        let (outcome, detail) = planning_failure(&failures);
        let mut r = bare_result(outcome, detail, started, data.qpos(), data.qvel());
        r.approach_opening_m = opening;
        r.plan_ms = plan_ms;
        r.collision_checks = collision_checks;
        return r;
    };

    let grip_max = gripper.max_grip_force_n;
    let mut run = Run {
        data,
        robot,
        settings: s,
        target_body: target,
        target_geom,
        grip_max,
        steps: 0,
        step_time: Duration::ZERO,
        // A limit beyond what an Instant can hold (or NaN) means no limit, never a panic.
        deadline: Duration::try_from_secs_f64(s.wall_time_limit_s.max(0.0))
            .ok()
            .and_then(|d| started.checked_add(d))
            .unwrap_or(started + Duration::from_secs(crate::validate::MAX_DURATION_S as u64)),
        phases: Vec::new(),
        phase: Phase::Plan,
    };
    let grip_force = s.grip_force_n.unwrap_or(gripper.grip_force_n);
    let mut lift_height = 0.0;
    let mut grip_opening = None;
    let mut pre_lift_qpos = None;
    let outcome = simulate(
        &mut run,
        &motion,
        opening,
        grip_force,
        &mut lift_height,
        &mut grip_opening,
        &mut pre_lift_qpos,
    );
    let (outcome, detail) = match outcome {
        Ok(detail) => (Outcome::Success, detail),
        Err(st) => (st.outcome, format!("{}: {}", phase_stage(run.phase), st.detail)),
    };
    run.end_phase();
    TrialResult {
        outcome,
        detail,
        phase: run.phase,
        lift_height_m: lift_height,
        grip_opening_m: grip_opening,
        approach_opening_m: opening,
        path: Some(motion.kind),
        hand_flipped: motion.flipped,
        phase_end_s: run.phases.clone(),
        sim_time_s: run.data.time(),
        steps: run.steps,
        mj_step_ms: run.step_time.as_secs_f64() * 1e3,
        wall_ms: started.elapsed().as_secs_f64() * 1e3,
        plan_ms,
        collision_checks,
        pre_lift_qpos,
        final_qpos: run.data.qpos().to_vec(),
        final_qvel: run.data.qvel().to_vec(),
    }
}

/// The outcome and `detail` when no hand pose could be planned: `path_blocked` when some pose was
/// reached but collides or its motion is blocked (its first such failure named), else `ik_failed`
/// (the planned pose's failure named), with the count of poses tried.
fn planning_failure(failures: &[MotionFailure]) -> (Outcome, String) {
    let blocked: Vec<&MotionFailure> = failures
        .iter()
        .filter(|f| {
            matches!(
                f,
                MotionFailure::Blocked(_) | MotionFailure::Ik { collision: true, .. }
            )
        })
        .collect();
    let n = failures.len();
    let ik = n - blocked.len();
    let tally = format!(
        "{n} hand poses tried: {ik} ik_failed, {} path_blocked",
        blocked.len()
    );
    match (blocked.first(), failures.first()) {
        (Some(b), _) => (Outcome::PathBlocked, format!("{b} ({tally})")),
        (None, Some(f)) => (Outcome::IkFailed, format!("{f} ({tally})")),
        (None, None) => (Outcome::IkFailed, "ik: no hand pose to try".into()),
    }
}
