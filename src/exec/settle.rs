//! The scene at rest before a trial: the arm holds its home pose while the objects settle on the
//! table. The sensors look at this state.

use crate::exec::ik::{ArmIndex, DOF, SimData};
use crate::exec::motion::RobotIndex;
use mujoco_rs::prelude::*;

/// A fresh `MjData` with the arm at `home_q` (position servos holding it, hand open) after
/// `seconds` of simulated settling.
///
/// # Errors
/// The model lacks the arm's names, or the simulation is unstable (MuJoCo warnings or non-finite
/// state) while settling.
pub fn settled_data<'m>(
    model: &'m MjModel,
    home_q: &[f64; DOF],
    seconds: f64,
) -> Result<SimData<'m>, String> {
    let robot = RobotIndex::resolve(model)?;
    let arm: &ArmIndex = &robot.arm;
    let mut data = MjData::new(model);
    let home = arm.clamp(home_q);
    arm.write_q(&mut data, &home);
    data.forward();
    let steps = (seconds / model.opt().timestep).ceil().max(0.0) as usize;
    for _ in 0..steps {
        let ctrl = data.ctrl_mut();
        for i in 0..DOF {
            ctrl[robot.arm_actuators[i]] = home[i];
        }
        for k in 0..2 {
            ctrl[robot.finger_actuators[k]] = 0.0;
        }
        data.step();
    }
    if data
        .qpos()
        .iter()
        .chain(data.qvel().iter())
        .any(|v| !v.is_finite())
    {
        return Err("simulation unstable while settling (non-finite state)".into());
    }
    let warnings: i32 = data.warning().iter().map(|w| w.number).sum();
    if warnings > 0 {
        return Err(format!(
            "simulation unstable while settling ({warnings} MuJoCo warnings)"
        ));
    }
    data.forward();
    Ok(data)
}
