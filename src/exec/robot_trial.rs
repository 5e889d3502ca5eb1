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

use crate::exec::ik::{DOF, IkReason, SimData, site_pose, solve_ik_best};
use crate::exec::motion::{
    CollisionChecker, JointVec, MotionFailure, MotionSettings, PathKind, RobotIndex, Trajectory, blocked,
    cartesian_chain, check_chain, geom_mask, geom_pair_names, plan_path, pre_grasp_pose, subtree_mask,
};
use crate::exec::outcome::Outcome;
use crate::grasp::gripper::GripperSpec;
use crate::grasp::plan::{Grasp, InfeasibleReason};
use crate::math::{Iso3, Point3, UnitQuat, Vector3};
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// Settings of a trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrialSettings {
    /// Start configuration of the arm, radians. Default (0, 0.3, 0, 1.3, 0, 1.5, 0): elbow up,
    /// hand pointing down about 0.3 m above the base plane and 0.38 m in front of the base. The
    /// scans are taken with the arm here; [`crate::exec::reach::arm_in_view`] counts what of it the
    /// sensors' view volumes contain.
    pub home_q: [f64; DOF],
    /// Also try the other rolls of the planner's collision-free range when the planned pose is
    /// out of the arm's reach or its path is blocked. Default true.
    pub try_free_range: bool,
    /// IK, pre-grasp, approach, lift and path planning.
    pub motion: MotionSettings,
    /// Peak joint speed of transit motions as a fraction of the URDF `velocity`. Default 0.4.
    pub joint_speed_fraction: f64,
    /// Rated joint speeds, rad/s (the URDF's `velocity`; the MuJoCo model does not carry them, see
    /// [`TrialSettings::for_arm`]). Default 1.2, 1.2, 1.5, 1.5, 2, 2, 2 (`models/arm.urdf`).
    pub joint_speed_limits: [f64; DOF],
    /// Shortest transit segment, seconds. Default 0.3.
    pub min_segment_s: f64,
    /// Peak tcp speed of the approach, m/s. Default 0.08.
    pub approach_speed_mps: f64,
    /// Peak tcp speed of the lift, m/s. Default 0.08.
    pub lift_speed_mps: f64,
    /// Hold time after the lift, simulated seconds. Default 5.
    pub hold_time_s: f64,
    /// Smallest rise of the object for a success, metres. Default 0.08.
    pub success_min_lift_m: f64,
    /// Arm at rest: every joint within this of its setpoint, radians. Default 0.002.
    pub settle_tolerance_rad: f64,
    /// Arm at rest: every joint slower than this, rad/s. Default 0.02.
    pub settle_speed_radps: f64,
    /// Longest wait for the arm to come to rest after a motion, seconds. Default 1.0.
    pub settle_timeout_s: f64,
    /// Grip force of each finger, newtons; `None` uses the gripper's `grip_force_n`. Default None.
    pub grip_force_n: Option<f64>,
    /// Fingers at rest: both slower than this, m/s. Default 0.002.
    pub close_still_mps: f64,
    /// ... for this long, seconds. Default 0.05.
    pub close_still_time_s: f64,
    /// Longest close, seconds. Default 1.5.
    pub close_timeout_s: f64,
    /// Stiffness of the finger opening servo (on the force motors) while the hand is open, N/m.
    /// Default 1000.
    pub finger_kp_n_per_m: f64,
    /// Slack of "between the pads": |y of the object's centre in the hand| ≤ opening/2 + this,
    /// metres. Default 0.005.
    pub between_pads_tolerance_m: f64,
    /// Largest motion of the object relative to the hand after the lift began, metres. Default 0.02.
    pub slip_distance_m: f64,
    /// Longest time a pad may lose contact with the object, seconds. Default 0.05.
    pub contact_loss_time_s: f64,
    /// Losing the object this early in the lift counts as missed, seconds. Default 0.2.
    pub lift_start_s: f64,
    /// Wall-clock limit of the whole trial, seconds. Default 60.
    pub wall_time_limit_s: f64,
    /// Simulated-time limit of the whole trial, seconds. Default 60.
    pub sim_time_limit_s: f64,
    /// A robot joint further than this beyond its range (radians or metres) means the simulation
    /// broke down (e.g. a finger tunnelled through the object). Default 0.02.
    pub limit_violation_tolerance: f64,
    /// Keyframe of the model to start from (e.g. objects already settled), before the arm is put
    /// at home. Default None (the model's default pose).
    pub keyframe: Option<usize>,
}

impl Default for TrialSettings {
    fn default() -> Self {
        TrialSettings {
            home_q: [0.0, 0.3, 0.0, 1.3, 0.0, 1.5, 0.0],
            try_free_range: true,
            motion: MotionSettings::default(),
            joint_speed_fraction: 0.4,
            joint_speed_limits: [1.2, 1.2, 1.5, 1.5, 2.0, 2.0, 2.0],
            min_segment_s: 0.3,
            approach_speed_mps: 0.08,
            lift_speed_mps: 0.08,
            hold_time_s: 5.0,
            success_min_lift_m: 0.08,
            settle_tolerance_rad: 0.002,
            settle_speed_radps: 0.02,
            settle_timeout_s: 1.0,
            grip_force_n: None,
            close_still_mps: 0.002,
            close_still_time_s: 0.05,
            close_timeout_s: 1.5,
            finger_kp_n_per_m: 1000.0,
            between_pads_tolerance_m: 0.005,
            slip_distance_m: 0.02,
            contact_loss_time_s: 0.05,
            lift_start_s: 0.2,
            wall_time_limit_s: 60.0,
            sim_time_limit_s: 60.0,
            limit_violation_tolerance: 0.02,
            keyframe: None,
        }
    }
}

impl TrialSettings {
    /// The defaults with the joint speed limits of `arm` (its URDF `velocity`).
    pub fn for_arm(arm: &crate::world::arm::ArmModel) -> Self {
        TrialSettings {
            joint_speed_limits: arm.velocity_limits(),
            ..TrialSettings::default()
        }
    }
}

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

/// The end of a trial before success.
#[derive(Debug)]
struct Stop {
    outcome: Outcome,
    detail: String,
}

fn stop(outcome: Outcome, detail: impl Into<String>) -> Stop {
    Stop {
        outcome,
        detail: detail.into(),
    }
}

/// What the fingers do during a step.
#[derive(Debug, Clone, Copy)]
enum Fingers {
    /// Servo to this pad opening, metres.
    Open(f64),
    /// Push both pads inward with this force, newtons.
    Grip(f64),
}

/// Contact and pose of the target relative to the hand.
#[derive(Debug, Clone, Copy)]
struct GraspState {
    touch: [bool; 2],
    /// Target centre of mass in the hand (tcp) frame, metres.
    rel: Vector3,
    opening: f64,
    /// Target centre of mass height, metres.
    z: f64,
}

/// The grasp plan turned into motion: everything computed (and collision-checked) before the
/// first simulation step.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Motion {
    /// Home to pre-grasp, joint waypoints (radians).
    pub transit: Vec<JointVec>,
    /// How the transit was found.
    pub kind: PathKind,
    /// Pre-grasp to grasp, one configuration per Cartesian waypoint.
    pub approach: Vec<JointVec>,
    /// Grasp to lifted, one configuration per Cartesian waypoint.
    pub lift: Vec<JointVec>,
    /// True for the hand turned 180° about its approach axis.
    pub flipped: bool,
    /// Length of the approach, metres.
    pub approach_length: f64,
    /// Height of the lift, metres.
    pub lift_length: f64,
}

struct Run<'m, 'a> {
    data: SimData<'m>,
    robot: &'a RobotIndex,
    settings: &'a TrialSettings,
    target_body: usize,
    target_geom: Vec<bool>,
    grip_max: f64,
    steps: u64,
    step_time: Duration,
    deadline: Instant,
    phases: Vec<(Phase, f64)>,
    phase: Phase,
}

impl<'m> Run<'m, '_> {
    fn dt(&self) -> f64 {
        self.data.model().opt().timestep
    }

    fn arm_q(&self) -> JointVec {
        self.robot.arm.read_q(&self.data)
    }

    fn end_phase(&mut self) {
        self.phases.push((self.phase, self.data.time()));
    }

    /// One `mj_step` with the arm setpoints and finger command, then the stability and time checks.
    fn step(&mut self, arm: &JointVec, fingers: Fingers) -> Result<(), Stop> {
        let finger_q = [
            self.data.qpos()[self.robot.finger_qpos[0]],
            self.data.qpos()[self.robot.finger_qpos[1]],
        ];
        let kp = self.settings.finger_kp_n_per_m;
        let max = self.grip_max;
        let ctrl = self.data.ctrl_mut();
        for i in 0..DOF {
            ctrl[self.robot.arm_actuators[i]] = arm[i];
        }
        for k in 0..2 {
            // gear −1: positive ctrl closes, i.e. pushes the opening coordinate down.
            ctrl[self.robot.finger_actuators[k]] = match fingers {
                Fingers::Open(opening) => (-kp * (0.5 * opening - finger_q[k])).clamp(-max, max),
                Fingers::Grip(force) => force.clamp(-max, max),
            };
        }
        let t0 = Instant::now();
        self.data.step();
        self.step_time += t0.elapsed();
        self.steps += 1;
        self.check_stable()?;
        if self.steps.is_multiple_of(50) && Instant::now() > self.deadline {
            return Err(stop(
                Outcome::TimeLimit,
                format!(
                    "wall-clock limit of {} s reached in {:?}",
                    self.settings.wall_time_limit_s, self.phase
                ),
            ));
        }
        if self.data.time() > self.settings.sim_time_limit_s {
            return Err(stop(
                Outcome::TimeLimit,
                format!(
                    "simulated-time limit of {} s reached in {:?}",
                    self.settings.sim_time_limit_s, self.phase
                ),
            ));
        }
        Ok(())
    }

    fn check_stable(&self) -> Result<(), Stop> {
        for (kind, w) in self.data.warning().iter().enumerate() {
            if w.number > 0 {
                return Err(stop(
                    Outcome::SimUnstable,
                    format!(
                        "MuJoCo warning type {kind} raised {} times (last info {}) in {:?}",
                        w.number, w.lastinfo, self.phase
                    ),
                ));
            }
        }
        if !self
            .data
            .qpos()
            .iter()
            .chain(self.data.qacc())
            .all(|v| v.is_finite())
        {
            return Err(stop(
                Outcome::SimUnstable,
                format!("non-finite qpos/qacc in {:?}", self.phase),
            ));
        }
        if let Some((joint, over)) = self
            .robot
            .limit_violation(&self.data, self.settings.limit_violation_tolerance)
        {
            return Err(stop(
                Outcome::SimUnstable,
                format!("joint {joint} {over:.4} beyond its range in {:?}", self.phase),
            ));
        }
        Ok(())
    }

    fn no_robot_contact(&self) -> Result<(), Stop> {
        match self.robot.robot_contact(&self.data) {
            Some(pair) => Err(stop(
                Outcome::CollisionOnApproach,
                format!(
                    "contact {} in {:?} at t = {:.3} s",
                    geom_pair_names(self.data.model(), pair),
                    self.phase,
                    self.data.time()
                ),
            )),
            None => Ok(()),
        }
    }

    fn settled(&self, target: &JointVec) -> bool {
        let q = self.arm_q();
        let qvel = self.data.qvel();
        (0..DOF).all(|i| {
            (q[i] - target[i]).abs() < self.settings.settle_tolerance_rad
                && qvel[self.robot.arm.dof[i]].abs() < self.settings.settle_speed_radps
        })
    }

    /// Follows a trajectory and then waits (bounded) for the arm to settle at its end; `monitor`
    /// runs after every step.
    fn follow(
        &mut self,
        traj: &Trajectory,
        fingers: Fingers,
        monitor: &mut dyn FnMut(&Self, f64) -> Result<(), Stop>,
    ) -> Result<(), Stop> {
        let dt = self.dt();
        let n = (traj.duration() / dt).ceil() as u64;
        for k in 1..=n {
            let t = k as f64 * dt;
            self.step(&traj.sample(t), fingers)?;
            monitor(self, t)?;
        }
        let end = traj.end();
        let settle_steps = (self.settings.settle_timeout_s / dt).ceil() as u64;
        for k in 1..=settle_steps {
            if self.settled(&end) {
                break;
            }
            self.step(&end, fingers)?;
            monitor(self, (n + k) as f64 * dt)?;
        }
        Ok(())
    }

    fn grasp_state(&self) -> GraspState {
        let mut touch = [false; 2];
        for c in self.data.contact() {
            let (g1, g2) = (c.geom[0], c.geom[1]);
            if g1 < 0 || g2 < 0 {
                continue;
            }
            let (g1, g2) = (g1 as usize, g2 as usize);
            for (k, &pad) in self.robot.pad_geoms.iter().enumerate() {
                if (g1 == pad && self.target_geom[g2]) || (g2 == pad && self.target_geom[g1]) {
                    touch[k] = true;
                }
            }
        }
        let tcp = site_pose(&self.data, self.robot.arm.tcp_site);
        let c = self.data.xipos()[self.target_body];
        let com = Point3::new(c[0], c[1], c[2]);
        GraspState {
            touch,
            rel: tcp.inverse_transform_point(&com).coords,
            opening: self.robot.opening(&self.data),
            z: c[2],
        }
    }

    fn between_pads(&self, g: &GraspState) -> bool {
        g.rel.y.abs() <= 0.5 * g.opening + self.settings.between_pads_tolerance_m
    }
}

/// Watches the object during lift and hold.
struct HoldWatch {
    rel0: Vector3,
    lost_since: Option<f64>,
}

impl HoldWatch {
    /// `Some(reason)` when the object is lost now.
    fn check(&mut self, run: &Run<'_, '_>) -> Option<String> {
        let t = run.data.time();
        let g = run.grasp_state();
        let drift = (g.rel - self.rel0).norm();
        if drift > run.settings.slip_distance_m {
            return Some(format!("object moved {drift:.3} m relative to the hand"));
        }
        if !run.between_pads(&g) {
            return Some(format!(
                "object centre {:.3} m off the closing axis centre, opening {:.3} m",
                g.rel.y, g.opening
            ));
        }
        if g.touch[0] && g.touch[1] {
            self.lost_since = None;
        } else {
            let since = *self.lost_since.get_or_insert(t);
            if t - since > run.settings.contact_loss_time_s {
                let which = if g.touch[0] { "index" } else { "thumb" };
                return Some(format!("{which} pad lost contact for {:.3} s", t - since));
            }
        }
        None
    }
}

/// The hand poses (tcp, world frame) to try, in order, with whether each is the flipped hand: the planned pose, then (when `try_free_range`) the other rolls
/// of the planner's collision-free range about the grasp axis (hand y), nearest first, in the
/// planner's step; each also turned 180° about the approach axis when `try_flipped_hand` (the
/// calliper is symmetric). The planner does not know the arm, as in the paper, where a path
/// planner brought the hand to the pose: the first pose the arm can reach on a free path is taken.
pub(crate) fn hand_variants(grasp: &Grasp, s: &TrialSettings) -> Vec<(Iso3, bool)> {
    let mut rolls = vec![0.0f64];
    if s.try_free_range
        && let Some((lo, hi)) = grasp.free_range_deg
    {
        let step = 5.0;
        let mut k = 1;
        loop {
            let mut any = false;
            for d in [k as f64 * step, -(k as f64) * step] {
                let r = grasp.roll_deg + d;
                if r >= lo - 1e-9 && r <= hi + 1e-9 {
                    rolls.push(d);
                    any = true;
                }
            }
            if !any {
                break;
            }
            k += 1;
        }
    }
    let flip = UnitQuat::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
    let mut out = Vec::new();
    for d in rolls {
        let tcp = grasp.tcp * UnitQuat::from_axis_angle(&Vector3::y_axis(), d.to_radians());
        out.push((tcp, false));
        if s.motion.try_flipped_hand {
            out.push((tcp * flip, true));
        }
    }
    out
}

fn infeasible_outcome(grasp: &Grasp, gripper: &GripperSpec) -> Option<(Outcome, String)> {
    if !grasp.feasible {
        let outcome = match grasp.reason {
            Some(InfeasibleReason::TooWide) => Outcome::TooWide,
            _ => Outcome::NoFeasibleGrasp,
        };
        let why = grasp.reason.map_or("unspecified", |r| r.as_str());
        return Some((outcome, format!("plan marked infeasible ({why})")));
    }
    if !(grasp.width_m.is_finite() && grasp.width_m >= 0.0) {
        return Some((
            Outcome::NoFeasibleGrasp,
            format!("plan width {} is not a width", grasp.width_m),
        ));
    }
    if grasp.width_m > gripper.max_opening_m {
        return Some((
            Outcome::TooWide,
            format!(
                "width {:.4} m exceeds the maximum opening {:.4} m",
                grasp.width_m, gripper.max_opening_m
            ),
        ));
    }
    let finite = grasp
        .tcp
        .translation
        .vector
        .iter()
        .chain(grasp.tcp.rotation.coords.iter())
        .all(|v| v.is_finite());
    if !finite {
        return Some((Outcome::NoFeasibleGrasp, "plan tcp pose is not finite".into()));
    }
    None
}

/// The pad opening while the hand approaches, metres: the plan's `approach_opening_m` (fully
/// open unless the planner's collision model found no room), or, when that is not a usable value,
/// the planned width plus the gripper's approach clearance (at most its maximum opening). The one
/// place the approach opening is decided.
pub(crate) fn approach_opening(grasp: &Grasp, gripper: &GripperSpec) -> f64 {
    let narrowest = (grasp.width_m + gripper.approach_clearance_m).min(gripper.max_opening_m);
    let planned = grasp.approach_opening_m;
    // The planner's opening (fully open unless the neighbours leave no room); a value that is not
    // finite or outside [narrowest, max] is not one the planner's collision model decided.
    if planned.is_finite() && planned >= narrowest - 1e-9 && planned <= gripper.max_opening_m + 1e-9 {
        planned.min(gripper.max_opening_m)
    } else {
        narrowest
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

/// Plans the whole motion for one hand orientation before any simulation step: IK for the
/// pre-grasp pose (several seeds, collision-checked, the cheapest by
/// [`crate::exec::ik::solution_cost`]), the straight approach and lift chains, and the transit from
/// home; the approach (hand open at `opening`), the close (pads from `opening` to the planned
/// `width`, the target ignored), the lift (pads at `width`, target ignored: it moves with the
/// hand) and the transit are all collision-checked against the scene, the table and the robot.
#[allow(clippy::too_many_arguments)]
pub(crate) fn plan_variant(
    robot: &RobotIndex,
    scratch: &mut SimData<'_>,
    checker: &mut CollisionChecker<'_>,
    tcp: &Iso3,
    opening: f64,
    width: f64,
    target_geom: &[bool],
    s: &TrialSettings,
) -> Result<Motion, MotionFailure> {
    let m = &s.motion;
    let step = m.path_planner.check_step_rad;
    let pre = pre_grasp_pose(tcp, m.pre_grasp_distance_m);
    let sol = {
        let mut accept = |q: &JointVec| match checker.collision(q, opening) {
            None => Ok(()),
            Some(pair) => {
                let reason = if checker.robot().is_self_contact(pair) {
                    IkReason::SelfCollision
                } else {
                    IkReason::CollidesWithScene
                };
                Err((reason, geom_pair_names(checker.model(), pair)))
            }
        };
        solve_ik_best(&robot.arm, scratch, &pre, &s.home_q, &m.ik, &mut accept).map_err(|e| {
            MotionFailure::Ik {
                stage: "pre-grasp".into(),
                collision: matches!(
                    e.reason(),
                    Some(IkReason::SelfCollision | IkReason::CollidesWithScene)
                ),
                reason: e.to_string(),
            }
        })?
    };
    let approach = cartesian_chain(&robot.arm, scratch, &sol.q, &pre, tcp, m, "approach")?;
    check_chain(checker, &approach, opening, None, step, "approach")?;
    let q_grasp = approach[approach.len() - 1];
    let closed = width.min(opening);
    if let Some((_, pair)) =
        checker.segment_collision(&q_grasp, &q_grasp, (opening, closed), step, Some(target_geom))
    {
        return Err(blocked(checker, "close", 0, pair));
    }
    let lifted = Iso3::from_parts(
        (tcp.translation.vector + Vector3::z() * m.lift_height_m).into(),
        tcp.rotation,
    );
    let lift = cartesian_chain(&robot.arm, scratch, &q_grasp, tcp, &lifted, m, "lift")?;
    check_chain(checker, &lift, closed, Some(target_geom), step, "lift")?;
    let path = plan_path(
        checker,
        &s.home_q,
        &sol.q,
        opening,
        &robot.arm.lower,
        &robot.arm.upper,
        &m.path_planner,
    )?;
    Ok(Motion {
        transit: path.waypoints,
        kind: path.kind,
        approach,
        lift,
        flipped: false,
        approach_length: m.pre_grasp_distance_m,
        lift_length: m.lift_height_m,
    })
}

/// Runs one grasp trial of `plan_grasp` on the body `target_body` of `model` (a scene with the
/// arm of [`crate::world::arm::arm_mjcf`]). The model is shared; the trial makes its own `MjData`.
/// Never panics on bad input: a model without the arm or the target ends as
/// [`Outcome::Crashed`] with the reason in `detail`.
pub fn execute_grasp(
    model: &MjModel,
    plan_grasp: &Grasp,
    target_body: &str,
    gripper: &GripperSpec,
    settings: &TrialSettings,
) -> TrialResult {
    let started = Instant::now();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        run_trial(model, plan_grasp, target_body, gripper, settings, started)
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
    grasp: &Grasp,
    target_body: &str,
    gripper: &GripperSpec,
    s: &TrialSettings,
    started: Instant,
) -> TrialResult {
    let robot = match RobotIndex::resolve(model) {
        Ok(r) => r,
        Err(e) => return bare_result(Outcome::Crashed, e, started, &[], &[]),
    };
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
    let mut checker = CollisionChecker::new(model, &robot, data.qpos());
    let variants = hand_variants(grasp, s);
    let mut failures = Vec::new();
    let mut motion = None;
    for (tcp, flipped) in &variants {
        match plan_variant(
            &robot,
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
        robot: &robot,
        settings: s,
        target_body: target,
        target_geom,
        grip_max,
        steps: 0,
        step_time: Duration::ZERO,
        deadline: started + Duration::from_secs_f64(s.wall_time_limit_s.max(0.0)),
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

fn simulate(
    run: &mut Run<'_, '_>,
    motion: &Motion,
    opening: f64,
    grip_force: f64,
    lift_height: &mut f64,
    grip_opening: &mut Option<f64>,
    pre_lift_qpos: &mut Option<Vec<f64>>,
) -> Result<String, Stop> {
    let s = run.settings;
    let vmax = s.joint_speed_limits;
    let open = Fingers::Open(opening);

    // Transit and approach: nothing may touch the robot.
    run.end_phase();
    run.phase = Phase::Transit;
    let transit = Trajectory::stop_at_knots(
        motion.transit.clone(),
        &vmax,
        s.joint_speed_fraction,
        s.min_segment_s,
    );
    run.no_robot_contact()?;
    run.follow(&transit, open, &mut |r, _| r.no_robot_contact())?;
    run.end_phase();
    run.phase = Phase::Approach;
    let approach = Trajectory::through_knots(
        motion.approach.clone(),
        1.875 * motion.approach_length / s.approach_speed_mps.max(1e-6),
        &vmax,
        s.joint_speed_fraction,
    );
    run.follow(&approach, open, &mut |r, _| r.no_robot_contact())?;
    run.end_phase();

    // Close with force control until both fingers stop.
    run.phase = Phase::Close;
    let q_grasp = approach.end();
    let dt = run.dt();
    let grip = Fingers::Grip(grip_force);
    let mut still = 0.0;
    let mut t = 0.0;
    while t < s.close_timeout_s {
        run.step(&q_grasp, grip)?;
        t += dt;
        let v = run.robot.finger_dof.map(|d| run.data.qvel()[d].abs());
        still = if v[0] < s.close_still_mps && v[1] < s.close_still_mps {
            still + dt
        } else {
            0.0
        };
        if still >= s.close_still_time_s {
            break;
        }
    }
    let g = run.grasp_state();
    *grip_opening = Some(g.opening);
    *pre_lift_qpos = Some(run.data.qpos().to_vec());
    run.end_phase();
    if !(g.touch[0] && g.touch[1] && run.between_pads(&g)) {
        return Err(stop(
            Outcome::Missed,
            format!(
                "after closing: thumb contact {}, index contact {}, opening {:.4} m, object centre at \
                 y = {:.4} m in the hand",
                g.touch[0], g.touch[1], g.opening, g.rel.y
            ),
        ));
    }

    // Lift.
    run.phase = Phase::Lift;
    let z0 = g.z;
    let mut watch = HoldWatch {
        rel0: g.rel,
        lost_since: None,
    };
    let lift = Trajectory::through_knots(
        motion.lift.clone(),
        1.875 * motion.lift_length / s.lift_speed_mps.max(1e-6),
        &vmax,
        s.joint_speed_fraction,
    );
    let lift_start = s.lift_start_s;
    run.follow(&lift, grip, &mut |r, t| match watch.check(r) {
        Some(why) if t <= lift_start => {
            Err(stop(Outcome::Missed, format!("at the start of the lift: {why}")))
        }
        Some(why) => Err(stop(Outcome::SlippedWhileLifting, why)),
        None => Ok(()),
    })
    .inspect_err(|_| *lift_height = run_height(run, z0))?;
    *lift_height = run_height(run, z0);
    run.end_phase();
    if *lift_height < s.success_min_lift_m {
        return Err(stop(
            Outcome::SlippedWhileLifting,
            format!(
                "object rose only {:.4} m of {:.4} m",
                *lift_height, s.success_min_lift_m
            ),
        ));
    }

    // Hold.
    run.phase = Phase::Hold;
    let q_hold = lift.end();
    let n = (s.hold_time_s / dt).ceil() as u64;
    for k in 1..=n {
        run.step(&q_hold, grip)?;
        if let Some(why) = watch.check(run) {
            *lift_height = run_height(run, z0);
            return Err(stop(
                Outcome::DroppedWhileHolding,
                format!("{why} after {:.2} s of hold", k as f64 * dt),
            ));
        }
    }
    *lift_height = run_height(run, z0);
    let g = run.grasp_state();
    if !(g.touch[0] && g.touch[1] && run.between_pads(&g)) {
        return Err(stop(
            Outcome::DroppedWhileHolding,
            "object not between the pads at the end of the hold",
        ));
    }
    if *lift_height < s.success_min_lift_m {
        return Err(stop(
            Outcome::DroppedWhileHolding,
            format!(
                "object sank to {:.4} m above its start during the hold",
                *lift_height
            ),
        ));
    }
    Ok(format!(
        "held {:.1} s at {:.4} m above the start, grip opening {:.4} m",
        s.hold_time_s,
        *lift_height,
        grip_opening.unwrap_or(0.0)
    ))
}

fn run_height(run: &Run<'_, '_>, z0: f64) -> f64 {
    run.data.xipos()[run.target_body][2] - z0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Point3;

    fn grasp(width: f64, feasible: bool, reason: Option<InfeasibleReason>) -> Grasp {
        Grasp {
            p1: Point3::new(0.5, -width / 2.0, 0.05),
            p2: Point3::new(0.5, width / 2.0, 0.05),
            axis: Vector3::y(),
            tcp: Iso3::translation(0.5, 0.0, 0.05),
            roll_deg: 0.0,
            width_m: width,
            approach_opening_m: (width + 0.03).min(0.1),
            approach: -Vector3::z(),
            free_range_deg: None,
            centre_shift_m: 0.0,
            feasible,
            reason,
        }
    }

    #[test]
    fn infeasible_plans_map_to_their_outcomes() {
        let g = GripperSpec::default_hand();
        assert_eq!(infeasible_outcome(&grasp(0.05, true, None), &g), None);
        assert_eq!(
            infeasible_outcome(&grasp(0.12, true, None), &g).unwrap().0,
            Outcome::TooWide
        );
        assert_eq!(
            infeasible_outcome(&grasp(0.12, false, Some(InfeasibleReason::TooWide)), &g)
                .unwrap()
                .0,
            Outcome::TooWide
        );
        assert_eq!(
            infeasible_outcome(
                &grasp(0.05, false, Some(InfeasibleReason::NoCollisionFreePose)),
                &g
            )
            .unwrap()
            .0,
            Outcome::NoFeasibleGrasp
        );
        assert_eq!(
            infeasible_outcome(&grasp(f64::NAN, true, None), &g).unwrap().0,
            Outcome::NoFeasibleGrasp
        );
    }

    #[test]
    fn default_speed_limits_are_the_shipped_urdf_ones() {
        let arm = crate::world::arm::ArmModel::default_arm();
        assert_eq!(TrialSettings::default().joint_speed_limits, arm.velocity_limits());
        assert_eq!(
            TrialSettings::for_arm(&arm).joint_speed_limits,
            arm.velocity_limits()
        );
    }

    #[test]
    fn partial_settings_keep_defaults() {
        let s: TrialSettings = toml::from_str("hold_time_s = 2.0\n[motion]\nlift_height_m = 0.05").unwrap();
        assert_eq!(s.hold_time_s, 2.0);
        assert_eq!(s.motion.lift_height_m, 0.05);
        assert_eq!(s.success_min_lift_m, 0.08);
    }
}
