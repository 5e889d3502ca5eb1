//! The simulated phases of a trial in order: transit, approach, close, lift and hold, each ending
//! the trial at its first failure; and watching the object for loss during lift and hold.

use crate::exec::motion::Trajectory;
use crate::exec::outcome::Outcome;
use crate::math::Vector3;

use super::Phase;
use super::plan::Motion;
use super::run::{Fingers, Run, Stop, stop};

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

pub(super) fn simulate(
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
