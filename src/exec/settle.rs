//! The scene at rest before a trial: the arm holds its home pose while the objects settle on the
//! table. The sensors look at this state.

use crate::exec::ExecError;
use crate::exec::ik::{DOF, SimData};
use crate::world::CompiledScene;
use mujoco_rs::prelude::*;

/// A fresh `MjData` of `scene`'s model with the arm at `home_q` (position servos holding it, hand
/// open) after `seconds` of simulated settling. The robot's ids come from the scene's index
/// ([`CompiledScene::robot`], resolved when it was compiled).
///
/// # Errors
/// [`ExecError::SettleNonFinite`] or [`ExecError::SettleWarnings`] when the simulation is
/// unstable (non-finite state or MuJoCo warnings) while settling.
pub fn settled_data<'s>(
    scene: &'s CompiledScene,
    home_q: &[f64; DOF],
    seconds: f64,
) -> Result<SimData<'s>, ExecError> {
    let model = &scene.model;
    let robot = &scene.robot;
    let arm = &robot.arm;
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
        return Err(ExecError::SettleNonFinite {
            scene: scene.scene.name.clone(),
        });
    }
    let warnings: i32 = data.warning().iter().map(|w| w.number).sum();
    if warnings > 0 {
        return Err(ExecError::SettleWarnings {
            scene: scene.scene.name.clone(),
            warnings,
        });
    }
    data.forward();
    Ok(data)
}
