//! The simulation of one trial step by step: arm setpoints and finger command, the stability and
//! time checks after each `mj_step`, following a trajectory until the arm settles, contacts of the
//! robot, and the grasp state (pad contacts, the object's centre in the hand).

use crate::exec::ik::{DOF, SimData, site_pose};
use crate::exec::motion::{JointVec, RobotIndex, Trajectory, geom_pair_names};
use crate::exec::outcome::Outcome;
use crate::math::{Point3, Vector3};
use std::time::{Duration, Instant};

use super::{Phase, TrialSettings};

/// The end of a trial before success.
#[derive(Debug)]
pub(super) struct Stop {
    pub(super) outcome: Outcome,
    pub(super) detail: String,
}

pub(super) fn stop(outcome: Outcome, detail: impl Into<String>) -> Stop {
    Stop {
        outcome,
        detail: detail.into(),
    }
}

/// What the fingers do during a step.
#[derive(Debug, Clone, Copy)]
pub(super) enum Fingers {
    /// Servo to this pad opening, metres.
    Open(f64),
    /// Push both pads inward with this force, newtons.
    Grip(f64),
}

/// Contact and pose of the target relative to the hand.
#[derive(Debug, Clone, Copy)]
pub(super) struct GraspState {
    pub(super) touch: [bool; 2],
    /// Target centre of mass in the hand (tcp) frame, metres.
    pub(super) rel: Vector3,
    pub(super) opening: f64,
    /// Target centre of mass height, metres.
    pub(super) z: f64,
}

pub(super) struct Run<'m, 'a> {
    pub(super) data: SimData<'m>,
    pub(super) robot: &'a RobotIndex,
    pub(super) settings: &'a TrialSettings,
    pub(super) target_body: usize,
    pub(super) target_geom: Vec<bool>,
    pub(super) grip_max: f64,
    pub(super) steps: u64,
    pub(super) step_time: Duration,
    pub(super) deadline: Instant,
    pub(super) phases: Vec<(Phase, f64)>,
    pub(super) phase: Phase,
}

impl<'m> Run<'m, '_> {
    pub(super) fn dt(&self) -> f64 {
        self.data.model().opt().timestep
    }

    fn arm_q(&self) -> JointVec {
        self.robot.arm.read_q(&self.data)
    }

    pub(super) fn end_phase(&mut self) {
        self.phases.push((self.phase, self.data.time()));
    }

    /// One `mj_step` with the arm setpoints and finger command, then the stability and time checks.
    pub(super) fn step(&mut self, arm: &JointVec, fingers: Fingers) -> Result<(), Stop> {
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

    pub(super) fn no_robot_contact(&self) -> Result<(), Stop> {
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
    pub(super) fn follow(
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

    pub(super) fn grasp_state(&self) -> GraspState {
        let mut touch = [false; 2];
        for c in self.data.contact() {
            let (g1, g2) = (c.geom[0], c.geom[1]);
            if g1 < 0 || g2 < 0 {
                continue;
            }
            let (g1, g2) = (g1 as usize, g2 as usize);
            for (k, pads) in self.robot.pad_geoms.iter().enumerate() {
                if (pads.contains(&g1) && self.target_geom[g2])
                    || (pads.contains(&g2) && self.target_geom[g1])
                {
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

    pub(super) fn between_pads(&self, g: &GraspState) -> bool {
        g.rel.y.abs() <= 0.5 * g.opening + self.settings.between_pads_tolerance_m
    }
}
